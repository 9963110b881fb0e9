"""Batch runs: many areas, each planned and written into its own folder, one after the other or on Dask.

[`plan_batch`][bvlos.workflow.batch.plan_batch] plans every area file with
[`plan_area`][bvlos.workflow.area_plan.plan_area] (reusing unchanged stages from a
[`StageCache`][bvlos.workflow.cache.StageCache]), writes each plan into ``out_dir/<area name>/`` with the writer it is
given ([`bvlos.write_outputs`][bvlos.export.outputs.write_outputs]: this module sits below
[`bvlos.export`][bvlos.export] and does not import it), and ``out_dir/batch_summary.csv`` with one row per mission (or
one per area that failed: [`bvlos.workflow.outcomes`][bvlos.workflow.outcomes]). A failure never stops the batch: each
area ends as ``ok``, ``no_route``, ``rejected`` (a mission status of a later verification stage) or ``error`` with its
one-line reason.

Execution
---------
- serially in this process (``workers=1``, or when `distributed` is not installed);
- on a `distributed.LocalCluster` started for the batch (``workers=N``, default: as many as
  the machine has cores, at most one per area), one process per worker, one thread each;
- on an existing cluster (``scheduler="tcp://host:8786"`` or a `distributed.Client`); its
  workers need bvlos installed and the area files, their sources and ``out_dir`` at the same paths.

One area per task, placed on a machine by its memory estimate ([`bvlos.workflow.placement`][bvlos.workflow.placement]:
two large areas are never planned at once on one machine). The outputs are the same as a serial run's, byte
for byte (only the ``seconds`` column of the summary differs).

Missions as tasks of their own
------------------------------
On Dask with a stage cache, an area whose missions start from
[`MIN_START_GROUPS`][bvlos.workflow.batch.MIN_START_GROUPS] or more distinct cubes may run as several tasks
(``mission_tasks`` of [`plan_batch`][bvlos.workflow.batch.plan_batch]; by default when its starts × cubes reach
[`MIN_SEARCH_WORK`][bvlos.workflow.batch.MIN_SEARCH_WORK], the cluster has more than one worker thread and, when the
area starts, fewer areas wait than it has other threads): [`prepare_area`][bvlos.workflow.batch.prepare_area] builds or
reuses the stages into the cache; [`plan_start_group`][bvlos.workflow.batch.plan_start_group] tasks, each with whole
start groups ([`bundle`][bvlos.workflow.batch.bundle]: at most
[`TASKS_PER_THREAD`][bvlos.workflow.batch.TASKS_PER_THREAD] per worker thread of the machine), load them read-only
(memory maps: the workers of one machine share the pages) and solve, fly and assess their missions;
[`write_prepared`][bvlos.workflow.batch.write_prepared] (the area's one writer) assembles the plan in the area file's
order and writes it. All of them run on the machine the area was placed on: the first mission task in the area's own
slot, each further one at once only with a free slot and the graph part of the area's exact estimate within that
machine's budget. The outputs are those of [`plan_one`][bvlos.workflow.batch.plan_one], byte for byte.
"""

from __future__ import annotations

import importlib.util
import logging
import os
import secrets
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import TYPE_CHECKING, Any

from bvlos.errors import NOTICE, BvlosError, InputError
from bvlos.io.area import read_area
from bvlos.plan.results import MissionResult
from bvlos.workflow.area_plan import (
    AreaPlan,
    PlanStages,
    assemble_plan,
    build_plan_stages,
    plan_area,
    plan_missions,
    start_groups,
)
from bvlos.workflow.cache import StageCache, as_cache
from bvlos.workflow.estimate import estimate_memory, memory_estimate
from bvlos.workflow.outcomes import SUMMARY_NAME, AreaOutcome, BatchResult, failure_reason, outcome_of, write_summary
from bvlos.workflow.placement import MEMORY_FRACTION, MemoryPlanner, cluster_hosts, local_cluster_size

if TYPE_CHECKING:
    from distributed import Client

log = logging.getLogger(__name__)

#: Seconds to wait for the first worker of a cluster (and to reach its scheduler).
WORKER_TIMEOUT_S = 30
#: Distinct mission starts (searches) from which an area on Dask may run its missions as tasks (`plan_batch`).
MIN_START_GROUPS = 2
#: Searches × cubes from which an area is split by default: about 10 s of search at the ~0.5 µs per cube and start
#: measured on the sample Helsinki area (218,280 cubes, 3 starts: 0.35 s), against a few seconds of overhead (a
#: cluster, and each task loading the stages and rebuilding the search graph).
MIN_SEARCH_WORK = 20_000_000
#: Mission tasks per worker thread of the area's machine at most: starts are bundled into that many tasks.
TASKS_PER_THREAD = 2

#: ``write(plan, folder)``: writes one area's outputs (`bvlos.write_outputs`).
Writer = Callable[[AreaPlan, Path], object]
#: ``on_task(description, done, submitted)``: after each Dask task (`plan_batch`).
TaskProgress = Callable[[str, int, int], None]


# ------------------------------------------------------------------------------ one area
def plan_one(file: str, out_dir: str, cache: str | None, write: Writer) -> AreaOutcome:
    """Plan one area file and write it into ``out_dir/<name>/``; every failure becomes an ``error`` outcome.

    The task of [`plan_batch`][bvlos.workflow.batch.plan_batch] (serial and on Dask): arguments are plain strings and a
    module-level function, so that it pickles by reference.
    """
    t0 = time.perf_counter()
    name = None
    try:
        area = read_area(file)
        name = area.name
        outcome = _write_plan(plan_area(area, cache=cache), file, out_dir, write, t0)
    except Exception as exc:  # one area's failure, whatever it is, must not stop the batch
        outcome = _failed(exc, file, name, t0)
    return _logged(outcome)


# ------------------------------------------------------------------------------ one area as several tasks
@dataclass(frozen=True)
class PreparedArea:
    """An area whose stages [`prepare_area`][bvlos.workflow.batch.prepare_area] built into the stage cache, to be
    planned one start group per task.

    Attributes
    ----------
    file, name
        the area file and the area's name.
    groups
        mission indices per distinct start ([`start_groups`][bvlos.workflow.area_plan.start_groups]).
    cache_hits, timings
        of the stages as [`prepare_area`][bvlos.workflow.batch.prepare_area] built or reused them (the plan reports
        these).
    search_bytes
        bytes a start group's task needs beyond the shared, memory-mapped stages: the search graph's part of the
        area's exact estimate ([`graph_bytes`][bvlos.plan.estimate.MemoryEstimate.graph_bytes]).
    seconds
        wall time of [`prepare_area`][bvlos.workflow.batch.prepare_area].
    """

    file: str
    name: str
    groups: tuple[tuple[int, ...], ...]
    cache_hits: dict[str, bool]
    timings: dict[str, float]
    search_bytes: int
    seconds: float


@dataclass(frozen=True)
class GroupResult:
    """What [`plan_start_group`][bvlos.workflow.batch.plan_start_group] returns: the results of its missions, or the
    one-line error."""

    missions: tuple[int, ...]
    results: tuple[MissionResult, ...] = ()
    timings: dict[str, float] = field(default_factory=dict)
    error: str | None = None


def _write_plan(plan: AreaPlan, file: str, out_dir: str, write: Writer, t0: float, tasks: int = 0) -> AreaOutcome:
    write(plan, Path(out_dir) / plan.area.name)
    return replace(outcome_of(plan, file, time.perf_counter() - t0), mission_tasks=tasks)


def _logged(outcome: AreaOutcome) -> AreaOutcome:
    log.info("area %s: %s in %.1f s%s", outcome.name or outcome.file, outcome.status, outcome.seconds,
             f" ({outcome.reason})" if outcome.reason else "")  # fmt: skip
    return outcome


def _failed(exc: Exception, file: str, name: str | None, t0: float) -> AreaOutcome:
    if not isinstance(exc, BvlosError):
        log.exception("area %s failed", file)  # a bug: keep the traceback in the log
    return AreaOutcome(
        file=file, name=name, status="error", reason=failure_reason(exc), seconds=time.perf_counter() - t0
    )


def prepare_area(
    file: str, out_dir: str, cache: str, write: Writer, min_groups: int = MIN_START_GROUPS
) -> AreaOutcome | PreparedArea:
    """The first task of an area on Dask: its stages built into (or reused from) ``cache``, then either planned and
    written here (fewer than ``min_groups`` distinct starts, or a failure: an
    [`AreaOutcome`][bvlos.workflow.outcomes.AreaOutcome]) or left to one
    [`plan_start_group`][bvlos.workflow.batch.plan_start_group] task per start and a
    [`write_prepared`][bvlos.workflow.batch.write_prepared] task (a
    [`PreparedArea`][bvlos.workflow.batch.PreparedArea])."""
    t0 = time.perf_counter()
    name = None
    try:
        area = read_area(file)
        name = area.name
        stages = build_plan_stages(area, cache=cache)
        groups = start_groups(stages)
        if len(groups) < min_groups:
            timings = dict(stages.timings)
            results = plan_missions(stages, timings=timings)
            return _logged(_write_plan(assemble_plan(stages, results, timings=timings), file, out_dir, write, t0))
        layers, towers = stages.layers, stages.towers
        search_bytes = int(estimate_memory(area, layers.free, towers.col, towers.row).graph_bytes)
    except Exception as exc:  # one area's failure, whatever it is, must not stop the batch
        return _logged(_failed(exc, file, name, t0))
    log.info("area %s: %d missions from %d starts, planned as tasks of their own", name, len(stages.ends), len(groups))
    return PreparedArea(
        file=file, name=area.name, groups=tuple(groups), cache_hits=dict(stages.cache_hits),
        timings=dict(stages.timings), search_bytes=search_bytes, seconds=time.perf_counter() - t0,
    )  # fmt: skip


def _load_stages(file: str, cache: str) -> PlanStages:
    """The stages of an area from the cache [`prepare_area`][bvlos.workflow.batch.prepare_area] filled: read-only memory
    maps of its arrays
    (a stage missing from it, e.g. after a failed store, is built again, with the same result)."""
    return build_plan_stages(read_area(file), cache=cache)


def plan_start_group(file: str, cache: str, missions: tuple[int, ...]) -> GroupResult:
    """A mission task: the missions of one or more starts (indices into the area's missions, whole
    [`start_groups`][bvlos.workflow.area_plan.start_groups]) planned over the stages of ``cache``. Every failure becomes
    the
    result's ``error``."""
    try:
        stages = _load_stages(file, cache)
        timings: dict[str, float] = {}
        # one search at a time: the task holds one worker thread, and its siblings the others
        results = plan_missions(stages, missions, timings=timings, threads=1)
    except Exception as exc:  # reported by the area's writer
        if not isinstance(exc, BvlosError):
            log.exception("area %s, missions %s failed", file, list(missions))
        return GroupResult(missions=missions, error=failure_reason(exc))
    return GroupResult(missions=missions, results=tuple(results), timings=timings)


def write_prepared(
    prepared: PreparedArea, out_dir: str, cache: str, write: Writer, *groups: GroupResult
) -> AreaOutcome:
    """The last task of an area planned by start: the [`AreaPlan`][bvlos.workflow.area_plan.AreaPlan] of the stages and
    the groups' results in the
    area file's order, written into ``out_dir/<name>/`` (the area's only writer)."""
    t0 = time.perf_counter() - prepared.seconds
    try:
        errors = [g.error for g in groups if g.error is not None]
        if errors:
            raise _GroupError(errors[0])
        stages = _load_stages(prepared.file, cache)
        results: list[MissionResult | None] = [None] * len(stages.ends)
        timings = dict(prepared.timings)
        for g in groups:
            for i, r in zip(g.missions, g.results, strict=True):
                results[i] = r
            for k, v in g.timings.items():
                timings[k] = timings.get(k, 0.0) + v
        if any(r is None for r in results):
            raise RuntimeError(f"the start groups of {prepared.file} do not cover its missions")  # cannot happen
        plan = assemble_plan(
            stages, [r for r in results if r is not None], timings=timings, cache_hits=prepared.cache_hits
        )
        return _logged(_write_plan(plan, prepared.file, out_dir, write, t0, len(groups)))
    except Exception as exc:  # one area's failure, whatever it is, must not stop the batch
        return _logged(_failed(exc, prepared.file, prepared.name, t0))


class _GroupError(BvlosError):
    """A start group's task failed: its one-line error (already logged) is the area's."""


# ------------------------------------------------------------------------------ the batch
def dask_available() -> bool:
    """Whether `distributed` (the ``bvlos[dask]`` extra) is installed."""
    return importlib.util.find_spec("distributed") is not None


@dataclass
class _Task:
    index: int
    file: str
    name: str
    estimate: int
    starts: int = 1  # distinct mission start points: the most tasks its missions may run as
    cubes: int = 0


def _check(
    files: Sequence[str], out: Path | None = None, cache_root: str | None = None
) -> tuple[list[_Task], dict[int, AreaOutcome]]:
    """Read every area file: the ones to plan with their estimates, and the failures (unreadable, a name
    another file already has, a name that is the summary's, an output folder ``out/<name>`` that holds the stage
    cache, which the area's run would replace)."""
    tasks: list[_Task] = []
    failed: dict[int, AreaOutcome] = {}
    names: dict[str, str] = {}
    for i, file in enumerate(files):
        try:
            area = read_area(file)
        except Exception as exc:  # a bad area file is that area's error, not the batch's
            failed[i] = AreaOutcome(file=file, name=None, status="error", reason=failure_reason(exc))
            continue
        if area.name in names or area.name == SUMMARY_NAME:
            other = f"the summary file {SUMMARY_NAME}" if area.name == SUMMARY_NAME else names[area.name]
            reason = f"{file}: name '{area.name}' is already that of {other}; rename the area"
            failed[i] = AreaOutcome(file=file, name=area.name, status="error", reason=reason)
            continue
        if out is not None and cache_root is not None:
            folder = Path(os.path.abspath(out / area.name))
            root = Path(os.path.abspath(cache_root))
            if root == folder or folder in root.parents:
                reason = (
                    f"{file}: the area's output folder {out / area.name} holds the stage cache {cache_root}, which "
                    "its run would replace; rename the area or choose another --out or --cache"
                )
                failed[i] = AreaOutcome(file=file, name=area.name, status="error", reason=reason)
                continue
        names[area.name] = file
        starts = len({m.start for m in area.missions})
        h, m, n = area.grid.shape3d
        tasks.append(_Task(i, file, area.name, memory_estimate(area), max(starts, 1), h * m * n))
    return tasks, failed


def plan_batch(
    area_files: Sequence[str | Path],
    out_dir: str | Path,
    *,
    write: Writer,
    workers: int | None = None,
    scheduler: str | Client | None = None,
    cache: StageCache | str | Path | None = None,
    on_done: Callable[[AreaOutcome, int, int], None] | None = None,
    log_level: int | None = None,
    mission_tasks: bool | None = None,
    on_task: TaskProgress | None = None,
) -> BatchResult:
    """Plan every area file into ``out_dir/<name>/`` and write ``out_dir/batch_summary.csv``.

    Parameters
    ----------
    area_files
        area files (TOML). One that cannot be read, or whose name another file of the batch
        already has, is an ``error`` of its own.
    out_dir
        the batch folder.
    write
        ``write(plan, folder)`` for each area: [`bvlos.write_outputs`][bvlos.export.outputs.write_outputs].
    workers
        1: serially in this process. N > 1: a local Dask cluster of N worker processes (at most as many as
        tasks may run at once: one per area, or per start of an area that may run by start). None: as many as
        the machine has cores (serial when only one task could run: one area with one start, or without a
        cache; one core; or no Dask).
    scheduler
        the address of a running Dask scheduler, or a `distributed.Client`; ``workers`` is then
        not used.
    cache
        a [`StageCache`][bvlos.workflow.cache.StageCache] or its folder (every worker must reach it), or None.
    on_done
        ``on_done(outcome, done, total)`` after each area, in the order they finish (progress).
    log_level
        when given, the level of the ``bvlos`` loggers of worker processes, whose records are
        forwarded to this process's.
    mission_tasks
        on Dask with a ``cache``: whether an area with [`MIN_START_GROUPS`][bvlos.workflow.batch.MIN_START_GROUPS] or
        more distinct mission starts plans its missions in tasks of their own
        ([`prepare_area`][bvlos.workflow.batch.prepare_area],
        [`plan_start_group`][bvlos.workflow.batch.plan_start_group],
        [`write_prepared`][bvlos.workflow.batch.write_prepared]; module docstring). None (default): when its starts ×
        cubes reach [`MIN_SEARCH_WORK`][bvlos.workflow.batch.MIN_SEARCH_WORK], the cluster has more than one worker
        thread and fewer areas wait than it has other threads when the area starts; True: whenever the cluster has more
        than one thread; False: never (one task per area).
    on_task
        ``on_task(description, done, submitted)`` after each Dask task, in the order they finish (progress).

    Returns
    -------
    BatchResult
        the outcomes in the order of ``area_files``.

    Raises
    ------
    InputError
        ``scheduler`` is given but `distributed` is not installed, or is not an address
        ([`check_scheduler_address`][bvlos.workflow.batch.check_scheduler_address]); both before any area is read.
    ValueError
        ``workers`` < 1.
    """
    if workers is not None and workers < 1:
        raise ValueError(f"workers must be at least 1, not {workers}")
    if isinstance(scheduler, str):
        check_scheduler_address(scheduler)
    files = [str(f) for f in area_files]
    out = Path(out_dir)
    store = as_cache(cache)
    cache_root = None if store is None else str(store.root.resolve())
    tasks, failed = _check(files, out, cache_root)
    total = len(files)
    outcomes: dict[int, AreaOutcome] = {}

    def done(index: int, outcome: AreaOutcome) -> None:
        outcomes[index] = outcome
        if on_done is not None:
            on_done(outcome, len(outcomes), total)

    for index, outcome in sorted(failed.items()):  # the unreadable files, reported first
        done(index, outcome)
    cpus = os.cpu_count() or 1
    want = workers if workers is not None else cpus
    parallel = sum(_parallel(t, cache_root, mission_tasks) for t in tasks)
    if scheduler is None and (want == 1 or parallel <= 1 or not dask_available()):
        if want > 1 and parallel > 1:
            log.warning("batch: Dask is not installed (pip install 'bvlos[dask]'); planning the areas one by one")
        executor = "serial"
        for task in tasks:
            done(task.index, plan_one(task.file, str(out), cache_root, write))
    else:
        executor = _on_dask(
            tasks, str(out), cache_root, write, done, workers, scheduler, log_level, mission_tasks, on_task
        )
    areas = tuple(outcomes[i] for i in range(total))
    summary = out / SUMMARY_NAME
    write_summary(areas, summary)
    return BatchResult(areas=areas, summary=summary, executor=executor)


def _may_split(task: _Task, cache: str | None, mission_tasks: bool | None) -> bool:
    """Whether the area may run its missions as tasks of their own: a cache, several starts, and ``mission_tasks``
    True, or None and at least [`MIN_SEARCH_WORK`][bvlos.workflow.batch.MIN_SEARCH_WORK] searches × cubes."""
    if cache is None or mission_tasks is False or task.starts < MIN_START_GROUPS:
        return False
    return bool(mission_tasks) or task.starts * task.cubes >= MIN_SEARCH_WORK


def _parallel(task: _Task, cache: str | None, mission_tasks: bool | None) -> int:
    """The most Dask tasks an area may run at once: one per start when it may be split, else one."""
    return task.starts if _may_split(task, cache, mission_tasks) else 1


def bundle(groups: Sequence[tuple[int, ...]], tasks: int) -> list[tuple[int, ...]]:
    """The start groups in at most ``tasks`` contiguous bundles of nearly equal numbers of groups (searches), each
    bundle the missions of its groups in order: one mission task each.

    >>> bundle([(0, 3), (1,), (2,), (4,), (5,)], 2)
    [(0, 3, 1, 2), (4, 5)]
    """
    k = max(1, min(tasks, len(groups)))
    size, extra = divmod(len(groups), k)
    out, at = [], 0
    for i in range(k):
        step = size + (i < extra)
        out.append(tuple(m for g in groups[at : at + step] for m in g))
        at += step
    return out


# ------------------------------------------------------------------------------ on Dask
def check_scheduler_address(address: str) -> None:
    """Refuse a Dask scheduler address that is not one (``tcp://host:8786``, ``host:8786``, ``tls://[::1]:8786``).

    Raises
    ------
    InputError
        Dask is not installed, or the address has no port, a port outside 1..65535, or an unbracketed IPv6 host; one
        line naming ``--scheduler`` and the form expected. Reaching the scheduler is tried later, when the batch runs.
    """
    if not dask_available():
        raise InputError("--scheduler needs Dask: pip install 'bvlos[dask]'")
    from distributed.comm.addressing import parse_address, parse_host_port

    expected = "expected e.g. tcp://host:8786"
    try:
        _scheme, location = parse_address(address)
        _host, port = parse_host_port(location)
    except (ValueError, TypeError) as exc:
        raise InputError(f"--scheduler {address!r} is not a Dask scheduler address ({exc}); {expected}") from None
    if not 1 <= int(port) <= 65535:
        raise InputError(f"--scheduler {address!r}: port {port} is outside 1..65535; {expected}")


def _on_dask(
    tasks: list[_Task], out_dir: str, cache: str | None, write: Writer, done: Callable[[int, AreaOutcome], None],
    workers: int | None, scheduler: str | Client | None, log_level: int | None,
    mission_tasks: bool | None = None, on_task: TaskProgress | None = None,
) -> str:  # fmt: skip
    """Run the tasks on the given cluster, or on a local one sized from the machine; returns its description."""
    if not dask_available():
        raise InputError("--scheduler needs Dask: pip install 'bvlos[dask]'")
    from distributed import Client, LocalCluster

    if scheduler is not None and not isinstance(scheduler, str):
        _run_dask(scheduler, tasks, out_dir, cache, write, done, None, log_level, mission_tasks, on_task)
        return f"dask {scheduler.scheduler.address}"
    if scheduler is not None:
        try:
            client = Client(scheduler, timeout=WORKER_TIMEOUT_S)
        except (OSError, ValueError) as exc:
            raise InputError(
                f"--scheduler {scheduler}: cannot reach the Dask scheduler ({exc}); check the address"
            ) from None
        with client:
            log.log(NOTICE, "batch: Dask scheduler %s; %s", scheduler, _dashboard(client))  # shown by default
            _run_dask(client, tasks, out_dir, cache, write, done, None, log_level, mission_tasks, on_task)
        return f"dask {scheduler}"
    import psutil  # a dependency of distributed

    total_memory = int(psutil.virtual_memory().total)
    budget = total_memory * MEMORY_FRACTION
    n, per_worker = local_cluster_size(
        [t.estimate for t in tasks], workers, total_memory, os.cpu_count() or 1,
        parallel=sum(_parallel(t, cache, mission_tasks) for t in tasks),
    )  # fmt: skip
    # the scheduler's HTTP server always listens (dashboard_address=None still takes port 8787, and warns when
    # another cluster has it): a free port instead
    with (
        LocalCluster(n_workers=n, threads_per_worker=1, processes=True, memory_limit=per_worker,
                     dashboard_address=":0") as cluster,
        Client(cluster) as client,
    ):  # fmt: skip
        log.log(  # shown by default: the dashboard's link
            NOTICE, "batch: local Dask cluster of %d workers, %.1f GiB each, areas placed within %.1f GiB; %s", n,
            per_worker / 2**30, budget / 2**30, _dashboard(client),
        )  # fmt: skip
        _run_dask(client, tasks, out_dir, cache, write, done, budget, log_level, mission_tasks, on_task)
    return f"dask local {n} workers"


def _dashboard(client: Client) -> str:
    """Where to watch the batch's tasks: the dashboard's link (it needs bokeh, part of the ``bvlos[dask]`` extra)."""
    if importlib.util.find_spec("bokeh") is None:
        return "no dashboard (it needs bokeh: pip install 'bvlos[dask]')"
    return f"dashboard {client.dashboard_link}"


def _set_log_level(level: int) -> None:
    logging.getLogger("bvlos").setLevel(level)


#: The functions of the Dask tasks of a batch, by kind (the task keys' prefix after ``bvlos-``).
_TASK_FUNCTIONS: dict[str, Callable[..., Any]] = {
    "area": plan_one, "prepare": prepare_area, "group": plan_start_group, "write": write_prepared,
}  # fmt: skip


@dataclass
class _Split:
    """An area planned by start on Dask: its reservation on ``host`` and the mission tasks not yet submitted."""

    task: _Task
    host: str
    prepared: PreparedArea
    bundles: list[tuple[int, ...]]  # missions per task (`bundle`)
    starts: list[int]  # starts per task
    queue: list[int]  # tasks not yet submitted
    futures: list[Any] = field(default_factory=list)
    own_slot_free: bool = True  # the area's own slot (held from prepare_area to write_prepared)


class _DaskRun:
    """One batch on a Dask cluster: the tasks running (and where), the areas split by start, the progress.

    Bookkeeping around ``client.submit``: `_run_dask` starts the areas (`start_areas`) and the mission
    tasks (`submit_groups`) the machines have room for, waits, and hands each finished task to
    `finish`.
    """

    def __init__(
        self, client: Client, hosts: dict[str, tuple[float, int]], addresses: dict[str, list[str]], out_dir: str,
        cache: str | None, write: Writer, done: Callable[[int, AreaOutcome], None], mission_tasks: bool | None,
        on_task: TaskProgress | None,
    ) -> None:  # fmt: skip
        self.client, self.addresses = client, addresses
        self.out_dir, self.cache, self.write, self.done = out_dir, cache, write, done
        self.mission_tasks, self.on_task = mission_tasks, on_task
        self.planner = MemoryPlanner(hosts)
        self.slots = sum(s for _, s in hosts.values())
        self.token = secrets.token_hex(4)  # task keys unique to this batch, also on a cluster that ran one before
        # future -> (kind, area task, host, bytes it holds beyond its area's reservation, split state)
        self.running: dict[Any, tuple[str, _Task, str, float, _Split | None]] = {}
        self.group_of: dict[Any, int] = {}  # a group task's future -> its group
        self.started: dict[int, float] = {}  # area index -> when it was submitted
        self.splits: list[_Split] = []
        self.finished = 0  # tasks done
        self.submitted = 0  # tasks submitted

    def submit(
        self, kind: str, task: _Task, host: str, extra: float, split: _Split | None, key: str, *args: Any
    ) -> Any:
        """Submit a task of ``kind`` (`_TASK_FUNCTIONS`) to the workers of ``host``; returns its future."""
        fn = _TASK_FUNCTIONS[kind]
        task_key = f"bvlos-{kind}-{self.token}-{key}"
        workers = self.addresses[host]
        future: Any = self.client.submit(
            fn, *args, key=task_key, workers=workers, allow_other_workers=False, pure=False
        )
        self.running[future] = (kind, task, host, extra, split)
        self.submitted += 1
        return future

    def start_areas(self, pending: list[_Task]) -> None:
        """Submit each waiting area (largest first) that a machine has room for, and take it off ``pending``: whole,
        or its stages first when it is to run its missions as tasks of their own."""
        for task in list(pending):
            host = self.planner.place(task.estimate)
            if host is None:
                continue
            self.planner.start(host, task.estimate)
            pending.remove(task)
            self.started[task.index] = time.perf_counter()
            # one task per start when the cluster would otherwise leave workers idle (auto), or always (True)
            fill = self.mission_tasks or len(pending) < self.slots - 1
            kind = "prepare" if self.slots > 1 and _may_split(task, self.cache, self.mission_tasks) and fill else "area"
            self.submit(kind, task, host, 0.0, None, str(task.index), task.file, self.out_dir, self.cache, self.write)

    def submit_groups(self) -> None:
        """Submit the mission tasks of the split areas while their machines have room, and an area's writer once its
        last mission task is submitted (it waits for them)."""
        for split in self.splits:
            while split.queue:
                extra = self._reserve(split)
                if extra is None:
                    break
                g = split.queue.pop(0)
                future = self.submit(
                    "group", split.task, split.host, extra, split, f"{split.task.index}-{g}",
                    split.prepared.file, self.cache, split.bundles[g],
                )  # fmt: skip
                self.group_of[future] = g
                split.futures.append(future)
                if not split.queue:
                    self.submit("write", split.task, split.host, 0.0, split, str(split.task.index),
                                split.prepared, self.out_dir, self.cache, self.write, *split.futures)  # fmt: skip
        self.splits = [s for s in self.splits if s.queue]

    def _reserve(self, split: _Split) -> float | None:
        """Reserve room for the next mission task of ``split``: the bytes it holds beyond its area's reservation
        (0 in the area's own slot), or None when its machine has no room now."""
        if split.own_slot_free:
            split.own_slot_free = False
            return 0.0
        if self.planner.fits(split.host, split.prepared.search_bytes):
            extra = float(split.prepared.search_bytes)
            self.planner.start(split.host, extra)
            return extra
        return None

    def finish(self, future: Any) -> None:
        """Account for a finished task: free its room, record its area's outcome or split it, report progress."""
        kind, task, host, extra, owner = self.running.pop(future)
        self.finished += 1
        if kind == "group":
            assert owner is not None
            description = self._group_finished(future, task, host, extra, owner)
        else:
            description = self._area_task_finished(future, kind, task, host)
        if self.on_task is not None:
            self.on_task(description, self.finished, self.submitted)

    def _group_finished(self, future: Any, task: _Task, host: str, extra: float, owner: _Split) -> str:
        """Free a mission task's room; returns its description."""
        if extra:
            self.planner.finish(host, extra)
        else:
            owner.own_slot_free = True
        g = self.group_of.pop(future)
        starts = owner.starts[g]
        missions = ", ".join(str(i) for i in owner.bundles[g])
        return f"{task.name}: missions {missions} ({starts} start{'s' if starts > 1 else ''})"

    def _area_task_finished(self, future: Any, kind: str, task: _Task, host: str) -> str:
        """An area's task (whole, its stages, or its writer): the area split by start, or done and its room freed;
        returns its description."""
        try:
            outcome = future.result()
        except Exception as exc:  # the worker died (out of memory?) or the task was lost
            reason = f"Dask worker failed: {failure_reason(exc)}"
            outcome = AreaOutcome(task.file, task.name, "error", reason, memory_estimate=task.estimate)
        if isinstance(outcome, PreparedArea):
            groups = outcome.groups
            bundles = bundle(groups, TASKS_PER_THREAD * self.planner.slots[host])
            sizes = [len(b) for b in bundle([(1,)] * len(groups), len(bundles))]  # starts per bundle
            self.splits.append(_Split(task, host, outcome, bundles, sizes, list(range(len(bundles)))))
            return f"{task.name}: stages built or reused, {len(groups)} starts in {len(bundles)} tasks"
        self.planner.finish(host, task.estimate)
        if kind == "write":  # the area's wall time: from its first task to its writer's end
            outcome = replace(outcome, seconds=time.perf_counter() - self.started[task.index])
        self.done(task.index, outcome)
        return f"{task.name}: {outcome.status}"


def _wait_for_workers(client: Client) -> None:
    """Wait up to [`WORKER_TIMEOUT_S`][bvlos.workflow.batch.WORKER_TIMEOUT_S] for the cluster's first worker."""
    try:
        client.wait_for_workers(1, timeout=WORKER_TIMEOUT_S)
    except TimeoutError:
        raise InputError(
            f"the Dask scheduler {client.scheduler.address} has no worker after {WORKER_TIMEOUT_S} s; start some"
        ) from None


def _forward_logging(client: Client, log_level: int | None) -> None:
    """Workers in other processes: their bvlos records at ``log_level``, sent to this process's loggers."""
    if log_level is not None and os.getpid() not in client.run(os.getpid).values():
        client.run(_set_log_level, log_level)
        client.forward_logging("bvlos", level=log_level)


def _run_dask(
    client: Client, tasks: list[_Task], out_dir: str, cache: str | None, write: Writer,
    done: Callable[[int, AreaOutcome], None], budget: float | None, log_level: int | None,
    mission_tasks: bool | None = None, on_task: TaskProgress | None = None,
) -> None:  # fmt: skip
    """Plan the areas on ``client``'s cluster, each placed within its machine's budget (module docstring), and call
    ``done`` with each area's outcome as it finishes."""
    from distributed import wait

    _wait_for_workers(client)
    hosts, addresses = cluster_hosts(client, budget)
    _forward_logging(client, log_level)
    run = _DaskRun(client, hosts, addresses, out_dir, cache, write, done, mission_tasks, on_task)
    pending = sorted(tasks, key=lambda t: -t.estimate)  # the largest first; smaller ones fill in beside them
    while pending or run.running or run.splits:
        run.start_areas(pending)
        run.submit_groups()
        if not run.running:
            raise RuntimeError("MemoryPlanner placed no area on an idle cluster")  # cannot happen: a bug
        finished, _ = wait(list(run.running), return_when="FIRST_COMPLETED")
        for future in finished:
            run.finish(future)
