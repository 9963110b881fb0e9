"""The ``bvlos`` command line, a thin layer over [`bvlos.plan_area`][bvlos.workflow.area_plan.plan_area] and
[`bvlos.write_outputs`][bvlos.export.outputs.write_outputs].

``bvlos [-v|-q] route AREA_FILE [--out DIR] [--at TIME] [--deconflict] [--search METHOD] [--no-cache] [--cache DIR]
[-v|-q]``. Exit
status: 0 when every mission has a route, 1 when some have none (outputs still written), 2 on bad input (one line on
stderr, nothing written). ``--at`` is the departure of every mission; ``--deconflict`` plans them one after another,
each clear of the operational intents of those before it.
``route`` and ``batch`` reuse the unchanged stages from the stage cache (``--cache DIR``, default
``build/cache/stages`` or ``$BVLOS_STAGE_CACHE``; ``--no-cache`` neither reads nor writes it).

``bvlos batch AREA_FILE... [--out DIR] [--workers N] [--scheduler ADDRESS] [--[no-]mission-tasks] [--no-cache]
[--cache DIR]``: every area into ``DIR/<name>/`` and ``DIR/batch_summary.csv``; 0 when all are ok, 1 when some are
not, 2 on a bad command line. On Dask, the dashboard's link first, then one log line per finished task and area.
``bvlos cache clear [--cache DIR] [--downloads]``: the stage cache (and the Overpass downloads beside it).
``bvlos pareto AREA_FILE --mission NAME [--out DIR] [--export K ...]`` (default ``build/<name>-pareto-<mission>/``):
the route outputs, plus ``pareto_<mission>.geojson`` (in the QGIS project and the manifest), the
non-dominated routes of the mission over (expected fatalities, link reliability, handovers, length) found by
sweeping the objective weights, and with ``--export K`` the flight plan of front route K in ``pareto_plans/``.
Exit status 0 with a front, 1 when the mission has no route, 2 on bad input.

``bvlos [-v|-q] verify AREA_FILE ROUTES...``: 0 when every flown line of the files holds, 1 with one line per
violation on stdout, 2 on a bad area or file. ROUTES may hold ``intents/<mission>.json`` files; an intent given or
found beside a flight file is checked too (4D containment, no conflict with the folder's other intents).

``bvlos info AREA_FILE``: what planning the area will take (pairs, peak memory, time), from the area's sources and
layers (the plan's heavy stages not run); 0, or 2 on a bad area.

``bvlos [-v|-q] layers AREA_FILE [--out DIR] [--tile-cells N]`` (default ``build/<name>-layers/``): the layers only
(no graph, no routes): rasters, towers, zones, obstacles, the overview map, QGIS styles and project, manifest; with
``--tile-cells`` built and written tile by tile ([`bvlos.workflow.tiled`][bvlos.workflow.tiled]); 0, or 2 on bad
input.

A command replaces only an output folder that holds a run of its own kind and nothing else
([`bvlos.export.outdir`][bvlos.export.outdir]); it refuses any other before the work.

On a terminal, the stages of a run show as progress bars on stderr (rich); nothing when stderr is not a
terminal or with ``-q``. The library only calls the ``progress`` hook the CLI passes in.
"""

from __future__ import annotations

import logging
import os
import sys
import time
import warnings
from collections.abc import Callable, Iterator
from contextlib import contextmanager
from dataclasses import replace
from pathlib import Path
from typing import Any

import click

from bvlos._version import __version__
from bvlos.config.departure import departure_time
from bvlos.config.search import SEARCH_METHODS
from bvlos.errors import NOTICE, BvlosError, DataWarning, InputError, NoRouteError
from bvlos.export.corridors import write_region_outputs
from bvlos.export.intents import looks_like_intent, read_intent
from bvlos.export.outputs import prepare_out, write_outputs
from bvlos.export.pareto import PLANS_FOLDER, check_export, pareto_file_name, write_front_plans, write_pareto
from bvlos.export.summary import summary_rows, summary_table
from bvlos.io.area import read_area
from bvlos.io.overpass import clear_downloads
from bvlos.plan.intent import Intent
from bvlos.plan.timing import ZonePass
from bvlos.plan.verify import Violation
from bvlos.workflow.area_plan import (
    CORRIDOR_CUBES,
    PROGRESS_STAGES,
    AreaLayers,
    AreaPlan,
    Progress,
    build_area_layers,
    plan_area,
    search_method,
)
from bvlos.workflow.batch import dask_available, plan_batch
from bvlos.workflow.cache import DEFAULT_ROOT, StageCache
from bvlos.workflow.corridor import DEFAULT_THREADS, plan_region
from bvlos.workflow.estimate import area_estimate, parse_memory
from bvlos.workflow.outcomes import AreaOutcome, BatchResult
from bvlos.workflow.outcomes import summary_rows as batch_summary_rows
from bvlos.workflow.pareto import mission_result, pareto_front
from bvlos.workflow.tiled import TiledLayers, build_layers_tiled
from bvlos.workflow.verify import (
    FileLine,
    VerificationContext,
    intent_conflicts,
    intent_path_of,
    intent_violations,
    read_flown_lines,
    verification_context,
    verify_lines,
)

log = logging.getLogger("bvlos")

#: Exit status of bad input, as argparse and click use for a bad command line.
EXIT_INPUT = 2


def _log_warning(message: Warning | str, category: type[Warning], *args: object, **kwargs: object) -> None:
    """Recoverable data problems ([`DataWarning`][bvlos.errors.DataWarning] and others) as one log line each."""
    log.warning("%s", message)


def _set_verbosity(ctx: click.Context, param: click.Parameter, value: int) -> int:
    """``-v``/``-q`` on the group or on a subcommand add up; the last word wins when both are given."""
    if value:
        obj = ctx.find_root().ensure_object(dict)
        obj[param.name] = obj.get(param.name, 0) + value
    return value


def verbosity_options(f: Callable[..., Any]) -> Callable[..., Any]:
    """``-v/--verbose`` and ``-q/--quiet``, defined once and accepted before or after the subcommand."""
    f = click.option(
        "-q", "--quiet", count=True, expose_value=False, callback=_set_verbosity, help="Only the error line."
    )(f)
    return click.option(
        "-v", "--verbose", count=True, expose_value=False, callback=_set_verbosity,
        help="Log every stage (-v); and the details (-vv).",
    )(f)  # fmt: skip


#: The level of bvlos's loggers by the count of ``-v``: warnings and notices by default, the stages under ``-v``,
#: the details under ``-vv``.
VERBOSITY_LEVELS = (NOTICE, logging.INFO, logging.DEBUG)


def _configure_logging(ctx: click.Context) -> None:
    obj = ctx.find_root().ensure_object(dict)
    verbose, quiet = obj.get("verbose", 0), obj.get("quiet", 0)
    if verbose and quiet:
        raise click.UsageError("-v/--verbose and -q/--quiet are mutually exclusive")
    level = logging.ERROR if quiet else VERBOSITY_LEVELS[min(verbose, len(VERBOSITY_LEVELS) - 1)]
    logging.addLevelName(NOTICE, "NOTICE")
    handler = _StderrHandler()
    handler.setFormatter(_Formatter())
    logging.basicConfig(handlers=[handler])
    log.setLevel(level)
    # other libraries (rasterio, pyogrio, GDAL through them) log their warnings at the default level; under -q
    # nothing but bvlos's own error line may reach stderr
    logging.getLogger().setLevel(logging.CRITICAL if quiet else logging.WARNING)


class _Formatter(logging.Formatter):
    """``LEVEL logger: message``; a notice as ``bvlos: message`` (what a command says by default is no warning)."""

    def __init__(self) -> None:
        super().__init__("%(levelname)s %(name)s: %(message)s")

    def format(self, record: logging.LogRecord) -> str:
        if record.levelno == NOTICE:
            return f"bvlos: {record.getMessage()}"
        return super().format(record)


class _StderrHandler(logging.StreamHandler):  # type: ignore[type-arg]
    """Writes to whatever ``sys.stderr`` is at the time, so log lines go above the progress bars."""

    @property  # type: ignore[override]
    def stream(self) -> Any:
        return sys.stderr

    @stream.setter
    def stream(self, value: Any) -> None:  # StreamHandler.__init__ sets it
        pass


class _ProgressBars:
    """The ``progress(stage, done, total)`` hook as rich progress bars on stderr, one per stage."""

    def __init__(self) -> None:
        from rich.console import Console
        from rich.progress import BarColumn, MofNCompleteColumn, Progress, SpinnerColumn, TextColumn, TimeElapsedColumn

        self._bars = Progress(
            SpinnerColumn(finished_text="[green]✓"), TextColumn("{task.description}"), BarColumn(),
            MofNCompleteColumn(), TimeElapsedColumn(), console=Console(stderr=True),
        )  # fmt: skip
        self._tasks: dict[str, Any] = {}

    def __call__(self, stage: str, done: int, total: int) -> None:
        task = self._tasks.get(stage)
        if task is None:
            task = self._tasks[stage] = self._bars.add_task(PROGRESS_STAGES.get(stage, stage), total=total)
        self._bars.update(task, completed=done, total=total)

    def start(self) -> None:
        self._bars.start()

    def stop(self) -> None:
        self._bars.stop()


@contextmanager
def _progress(ctx: click.Context) -> Iterator[Progress | None]:
    """Progress bars when stderr is a terminal and ``-q`` is not given, else None."""
    quiet = ctx.find_root().ensure_object(dict).get("quiet", 0)
    if quiet or not sys.stderr.isatty():
        yield None
        return
    bars = _ProgressBars()
    bars.start()
    try:
        yield bars
    finally:
        bars.stop()


def _report(plan: AreaPlan) -> None:
    """The one-screen table of the missions, then the reason of each one without an ``ok`` route."""
    click.echo(summary_table(summary_rows(list(plan.results), plan.grid, plan.area.drone), risk=plan.area.risk))
    for r in plan.results:
        if r.status != "ok":
            click.echo(f"mission '{r.mission.name}': {r.status.replace('_', ' ')}: {r.reason}")


#: Environment variable naming the stage cache folder (the default of ``--cache``).
CACHE_ENV = "BVLOS_STAGE_CACHE"


def _cache_dir_option(f: Callable[..., Any]) -> Callable[..., Any]:
    return click.option(
        "--cache", "cache_dir", type=click.Path(path_type=Path, file_okay=False), default=DEFAULT_ROOT,
        envvar=CACHE_ENV, show_default=True, show_envvar=True, help="The stage cache folder.",
    )(f)  # fmt: skip


def cache_options(f: Callable[..., Any]) -> Callable[..., Any]:
    """``--no-cache`` and ``--cache DIR`` (default ``build/cache/stages``, or ``$BVLOS_STAGE_CACHE``)."""
    f = _cache_dir_option(f)
    return click.option("--no-cache", is_flag=True, help="Build every stage; neither read nor write the stage cache.")(
        f
    )


def _check_cache_outside(cache: Path | None, out: Path) -> None:
    """Refuse a stage cache inside the output folder, which every run replaces whole (before any work)."""
    if cache is None:
        return
    c, o = Path(os.path.abspath(cache)), Path(os.path.abspath(out))
    if c == o or o in c.parents:
        raise InputError(
            f"--cache {cache} lies inside the output folder {out}, which every run replaces whole; choose a cache "
            "folder outside it (the default is build/cache/stages)"
        )


def _log_reuse(plan: AreaPlan, cache_dir: Path | None) -> None:
    if cache_dir is not None:
        reused = [s for s, hit in plan.cache_hits.items() if hit]
        log.info("stage cache %s: reused %s", cache_dir, ", ".join(reused) if reused else "nothing (all built)")


@click.group(context_settings={"help_option_names": ["-h", "--help"]})
@click.version_option(__version__, prog_name="bvlos")
@verbosity_options
def cli() -> None:
    """Plan BVLoS drone routes of maximum dependability from real maps."""


@cli.command()
@click.argument("area_file", type=click.Path(path_type=Path))
@click.option("--out", type=click.Path(path_type=Path), help="Output folder (default build/<name>/).")
@click.option(
    "--max-memory",
    "max_memory",
    metavar="SIZE",
    help="Refuse a plan estimated to need more memory than SIZE (e.g. 4G, 512M); default: the available memory.",
)
@click.option(
    "--at",
    "at",
    metavar="TIME",
    help="The departure of every mission, an offset datetime (e.g. 2026-12-24T10:00:00+02:00); default: each "
    "mission's own departure, else none (every timed zone active).",
)
@click.option(
    "--deconflict",
    is_flag=True,
    help="Plan the missions one after another (priority order), each clear of the intents of those before it.",
)
@click.option(
    "--search",
    "search",
    type=click.Choice(SEARCH_METHODS),
    help="How routes are searched (default: the area file's [search] method, else auto): astar on the whole box, "
    "dijkstra (the plain search, for comparison), corridor (coarse to fine, for a region), auto (corridor above "
    f"{CORRIDOR_CUBES // 1_000_000} M cubes, else astar).",
)
@click.option(
    "--threads",
    "threads",
    type=click.IntRange(min=1),
    help=f"With the corridor search: the missions planned at once (default {DEFAULT_THREADS}), one's search "
    "running while the next one's stages are built; each holds its window in memory.",
)
@cache_options
@verbosity_options
@click.pass_context
def route(
    ctx: click.Context,
    area_file: Path,
    out: Path | None,
    max_memory: str | None,
    at: str | None,
    deconflict: bool,
    search: str | None,
    threads: int | None,
    no_cache: bool,
    cache_dir: Path,
) -> int:
    """Plan every mission of AREA_FILE (TOML, e.g. pipeline/areas/helsinki.toml) and write the outputs, reusing the
    stages (sources, layers, towers, pairs) whose inputs are unchanged from the stage cache."""
    _configure_logging(ctx)
    t0 = time.perf_counter()
    limit = None
    if max_memory is not None:
        try:
            limit = parse_memory(max_memory)
        except BvlosError as exc:
            raise click.BadParameter(str(exc), param_hint="--max-memory") from None
    departure = None if at is None else departure_time(at, "--at")  # an InputError: one line, exit 2
    area = read_area(area_file)
    if search is not None:
        area = replace(area, search=replace(area.search, method=search))
    out, run = prepare_out(out, area.name, "route")  # before the work, not after it
    cache = None if no_cache else cache_dir
    _check_cache_outside(cache, out)
    if search_method(area) == "corridor":
        if deconflict:
            raise click.UsageError("--deconflict is not available with the corridor search yet")
        with _progress(ctx) as progress:
            region = plan_region(area, progress=progress, max_memory_bytes=limit, cache=cache, at=departure,
                                 threads=threads)  # fmt: skip
            write_region_outputs(region, out, progress=progress, run=run)
        for fine in region.plans:
            _log_reuse(fine, cache)
            _report(fine)
        log.log(NOTICE, "wrote %s in %.1f s", out, time.perf_counter() - t0)
        return 0 if region.all_routed else 1
    with _progress(ctx) as progress:
        plan = plan_area(area, progress=progress, max_memory_bytes=limit, cache=cache, at=departure,
                         deconflict=deconflict)  # fmt: skip
        write_outputs(plan, out, progress=progress, run=run)
    _log_reuse(plan, cache)
    _report(plan)
    log.log(NOTICE, "wrote %s in %.1f s", out, time.perf_counter() - t0)
    return 0 if plan.all_routed else 1


@cli.command()
@click.argument("area_file", type=click.Path(path_type=Path))
@click.option("--out", type=click.Path(path_type=Path), help="Output folder (default build/<name>-layers/).")
@click.option(
    "--tile-cells", type=click.IntRange(min=1), default=None, metavar="N",
    help="Build and write the layers tile by tile, N × N ground cells each (one tile's memory; one COG per tile "
    "and a VRT per layer).",
)  # fmt: skip
@verbosity_options
@click.pass_context
def layers(ctx: click.Context, area_file: Path, out: Path | None, tile_cells: int | None) -> int:
    """Build the layers of AREA_FILE without planning (no graph, no routes) and write them with the towers, zones,
    obstacles, the overview map, the QGIS styles and project, and the manifest."""
    _configure_logging(ctx)
    t0 = time.perf_counter()
    area = read_area(area_file)
    out, run = prepare_out(out, area.name, "layers")  # before the work, not after it
    with _progress(ctx) as progress:
        if tile_cells is None:
            built: AreaLayers | TiledLayers = build_area_layers(area, progress=progress)
        else:
            built = build_layers_tiled(area, tile_cells, progress=progress)
        write_outputs(built, out, progress=progress, run=run)
    click.echo(f"layers of '{built.area.name}' written to {out}")
    log.info("wrote %s in %.1f s", out, time.perf_counter() - t0)
    return 0


@cli.command()
@click.argument("area_file", type=click.Path(path_type=Path))
@click.option("--mission", "mission", required=True, help="Name of the mission of AREA_FILE.")
@click.option("--out", type=click.Path(path_type=Path), help="Output folder (default build/<name>-pareto-<mission>/).")
@click.option(
    "--export", "export", type=click.IntRange(min=0), multiple=True, metavar="K",
    help=f"Also write the flight plan of front route K (rank K, 0 = fewest expected fatalities) into {PLANS_FOLDER}/; "
    "repeatable.",
)  # fmt: skip
@verbosity_options
@click.pass_context
def pareto(ctx: click.Context, area_file: Path, mission: str, out: Path | None, export: tuple[int, ...]) -> int:
    """Non-dominated routes of one mission over (expected fatalities, link reliability, handovers, length)."""
    _configure_logging(ctx)
    t0 = time.perf_counter()
    area = read_area(area_file)
    out, run = prepare_out(out, area.name, "pareto", mission)  # before the work, not after it
    with _progress(ctx) as progress:
        plan = plan_area(area, progress=progress)
    mission_result(plan, mission)  # an unknown name is bad input, before anything is written
    try:
        front = pareto_front(plan, mission)
    except NoRouteError as exc:
        write_outputs(plan, out, run=run)
        click.echo(f"mission '{mission}': no route: {exc}")
        return 1
    check_export(mission, front, export)  # before anything is written

    exported: list[Path] = []

    def extra(folder: Path) -> None:
        write_pareto(folder, plan, mission, front)
        exported.extend(out / p.relative_to(folder) for p in write_front_plans(folder, plan, mission, front, export))

    write_outputs(plan, out, run=run, extra=extra)
    path = out / pareto_file_name(mission)
    for i, item in enumerate(front):
        f = item.factors
        click.echo(
            f"{i}: expected fatalities {f['expected_fatalities']:.3g}, link reliability {f['link_reliability']:.6g}, "
            f"{f['handovers']} handover(s), {f['length_m']:.0f} m ({len(item.weights)} weight setting(s))"
        )
    for plan_file in exported:
        click.echo(f"plan written: {plan_file} (and its .waypoints)")
    log.log(NOTICE, "wrote %s (%d routes) in %.1f s", path, len(front), time.perf_counter() - t0)
    return 0


class _Intents:
    """The intent files of one ``verify`` run: those given, those found beside the flight files, read once."""

    def __init__(self, given: list[Path]) -> None:
        self.read: dict[Path, Intent] = {}
        self.by_mission: dict[str, Path] = {}
        self.folders: dict[Path, list[Path]] = {}
        for path in given:
            intent = self.get(path)
            self.by_mission[intent.mission or path.stem] = path
        self.used: set[Path] = set()
        self.told: set[Path] = set()

    def get(self, path: Path) -> Intent:
        if path not in self.read:
            self.read[path] = read_intent(path)
        return self.read[path]

    def of(self, flight_file: Path, mission: str) -> Path | None:
        """The intent of ``mission``: given, else the one of the output folder's ``intents/`` whose mission it is."""
        path = self.by_mission.get(mission)
        if path is not None:
            return path
        folder = intent_path_of(flight_file, mission).parent
        self.others(folder / f"{mission}.json")  # lists the folder's intent files, once a run
        return next((c for c in self.folders.get(folder, []) if self.get(c).mission == mission), None)

    def others(self, path: Path) -> dict[Path, Intent]:
        """The other intents of the folder of ``path`` (each file looked at once a run)."""
        if path.parent not in self.folders:
            self.folders[path.parent] = [p for p in sorted(path.parent.glob("*.json")) if looks_like_intent(p)]
        return {p: self.get(p) for p in self.folders[path.parent] if p.resolve() != path.resolve()}


def _intent_checks(context: VerificationContext, intents: _Intents, path: Path, line: FileLine) -> list[Violation]:
    """The intent of a line (given, or found beside its file): containment and conflicts; its not-fileable line."""
    where = intents.of(path, line.mission)
    if where is None:
        return []
    intents.used.add(where)
    intent = intents.get(where)
    if not intent.fileable and where not in intents.told:  # once a run
        intents.told.add(where)
        log.log(NOTICE, "%s: not fileable: %s", where, intent.reason)  # a notice: the lines still hold
    return intent_violations(context, line, intent, where) + intent_conflicts(line.mission, intent,
                                                                              intents.others(where))  # fmt: skip


@cli.command()
@click.argument("area_file", type=click.Path(path_type=Path))
@click.argument("routes", nargs=-1, required=True, type=click.Path(path_type=Path))
@verbosity_options
@click.pass_context
def verify(ctx: click.Context, area_file: Path, routes: tuple[Path, ...]) -> int:
    """Check the flown lines of ROUTES (routes.geojson, .plan or .waypoints files) against AREA_FILE's original
    vector inputs: obstacles with both clearances, no-fly zones, altitude bounds, coverage, endurance, and for
    routes.geojson the reported dependabilities; and against their operational intents (intents/<mission>.json
    files among ROUTES, or beside them in the same output folder): 4D containment and no conflict with the other
    intents of that folder."""
    _configure_logging(ctx)
    area = read_area(area_file)
    intents = _Intents([p for p in routes if looks_like_intent(p)])
    # every file read before the layers; a plan's legs timed at the area's drone speeds
    lines = {path: read_flown_lines(path, area.grid, area.drone) for path in routes if not looks_like_intent(path)}
    context = verification_context(area, [line for file_lines in lines.values() for line in file_lines])
    failed = False
    for path, file_lines in lines.items():
        passes: list[ZonePass] = []
        violations = verify_lines(context, file_lines, passes)
        for line in file_lines:
            violations += _intent_checks(context, intents, path, line)
        for v in violations:
            click.echo(f"{path}: {v.what}: {v}")
        for p in passes:
            click.echo(f"{path}: zone pass: {p}")
        if violations:
            failed = True
        else:
            click.echo(f"{path}: {len(file_lines)} line(s), all hold")
    for path in intents.by_mission.values():
        if path not in intents.used:
            click.echo(f"{path}: intent of mission '{intents.get(path).mission}': no flown line of that mission given")
            failed = True
    return 1 if failed else 0


@cli.command()
@click.argument("area_file", type=click.Path(path_type=Path))
@verbosity_options
@click.pass_context
def info(ctx: click.Context, area_file: Path) -> int:
    """Estimate the pairs, peak memory and time of planning AREA_FILE, without planning it (reads its sources and
    builds its layers to count the free cubes: a few seconds)."""
    _configure_logging(ctx)
    for line in area_estimate(area_file).lines():
        click.echo(line)
    return 0


# ------------------------------------------------------------------------------ batch and cache
def _batch_table(result: BatchResult) -> None:
    rows = batch_summary_rows(result.areas)
    width = max([len(r["area"] or r["area_file"]) for r in rows] + [4])
    mwidth = max([len(r["mission"]) for r in rows] + [7])
    for r in rows:
        if r["status"] == "ok" and r["dependability"]:
            detail = f"dependability {float(r['dependability']):.6g}, {r['cells']} cells, {r['handovers']} handover(s)"
        else:
            detail = r["reason"]
        click.echo(f"{r['area'] or r['area_file']:<{width}}  {r['mission']:<{mwidth}}  {r['status']:<8}  {detail}")
    counts = ", ".join(f"{n} {status}" for status, n in result.counts().items() if n)
    click.echo(f"{len(result.areas)} area(s): {counts}; summary {result.summary} ({result.executor})")


@cli.command()
@click.argument("area_files", nargs=-1, required=True, type=click.Path(path_type=Path, dir_okay=False))
@click.option(
    "--out", type=click.Path(path_type=Path, file_okay=False), default=Path("build"), show_default=True,
    help="Batch folder: <DIR>/<area>/ per area and <DIR>/batch_summary.csv.",
)  # fmt: skip
@click.option(
    "--workers", type=click.IntRange(min=1), default=None,
    help="Dask worker processes on this machine (default: one per core); 1 plans the areas one by one here.",
)  # fmt: skip
@click.option("--scheduler", metavar="ADDRESS", help="A running Dask scheduler, e.g. tcp://host:8786.")
@click.option(
    "--mission-tasks/--no-mission-tasks", default=None,
    help="On Dask: plan the missions of every area with several starts in tasks of their own over its cached stages, "
    "or never (default: for areas with enough search work, when workers would idle).",
)  # fmt: skip
@cache_options
@verbosity_options
@click.pass_context
def batch(
    ctx: click.Context, area_files: tuple[Path, ...], out: Path, workers: int | None, scheduler: str | None,
    mission_tasks: bool | None, no_cache: bool, cache_dir: Path,
) -> int:  # fmt: skip
    """Plan every AREA_FILE into DIR/<area>/, reusing unchanged stages, on Dask when it is installed."""
    _configure_logging(ctx)
    if dask_available() and log.getEffectiveLevel() > logging.DEBUG:
        import distributed  # noqa: F401  (its import sets its loggers' levels: quieten them after it)

        logging.getLogger("distributed").setLevel(logging.WARNING)  # Dask's INFO lines (cluster start...) with -v
    if scheduler is not None and workers is not None:
        raise click.UsageError("--workers and --scheduler exclude each other: the scheduler's cluster has its workers")

    def progress(outcome: AreaOutcome, done: int, total: int) -> None:
        tasks = f", {outcome.mission_tasks} mission tasks" if outcome.mission_tasks else ""
        log.log(NOTICE, "[%d/%d] %s: %s in %.1f s%s", done, total, outcome.name or outcome.file, outcome.status,
                 outcome.seconds, tasks)  # fmt: skip

    def task_progress(description: str, done: int, submitted: int) -> None:
        log.log(NOTICE, "Dask task %d/%d done: %s", done, submitted, description)  # a batch's progress, by default

    result = plan_batch(
        area_files, out, write=write_outputs, workers=workers, scheduler=scheduler,
        cache=None if no_cache else cache_dir, on_done=progress, log_level=log.getEffectiveLevel(),
        on_task=task_progress, mission_tasks=mission_tasks,
    )  # fmt: skip
    _batch_table(result)
    return 0 if result.all_ok else 1


@cli.group()
@verbosity_options
def cache() -> None:
    """The stage cache of `bvlos route` and `bvlos batch` (build/cache/stages/, or $BVLOS_STAGE_CACHE)."""


@cache.command()
@_cache_dir_option
@click.option(
    "--downloads", is_flag=True,
    help="Also remove the Overpass downloads bvlos recorded in the cache folder's parent (build/cache/).",
)  # fmt: skip
@verbosity_options
@click.pass_context
def clear(ctx: click.Context, cache_dir: Path, downloads: bool) -> int:
    """Remove every stored stage; the Overpass downloads stay unless --downloads."""
    _configure_logging(ctx)
    removed = StageCache(cache_dir).clear()
    click.echo(f"removed {removed} cached stage(s) from {cache_dir}")
    if downloads:
        click.echo(f"removed {clear_downloads(cache_dir.parent)} Overpass download(s) from {cache_dir.parent}")
    return 0


#: Exit status of an error bvlos did not foresee (a bug): one line, the traceback only with ``-v``.
EXIT_INTERNAL = 3


def _not_utf8(argv: list[str]) -> str | None:
    """The first argument (or ``$BVLOS_STAGE_CACHE``) that is not valid UTF-8, as a message; None when all are.

    Python hands such bytes over as lone surrogates; they cannot be written into the UTF-8 files bvlos writes
    (the manifest, GeoJSON, QGIS projects) nor given to GDAL, so they are refused before any work.
    """
    named = [(f"argument {i + 1}", a) for i, a in enumerate(argv)]
    named.append((f"${CACHE_ENV}", os.environ.get(CACHE_ENV, "")))
    for where, text in named:
        try:
            text.encode("utf-8")
        except UnicodeEncodeError:
            shown = os.fsencode(text)
            why = "rename the file or folder (bvlos writes paths into UTF-8 files)"
            return f"{where} {shown!r} is not valid UTF-8; {why}"
    return None


def main(argv: list[str] | None = None) -> int:
    """Run the command line; returns the exit status (0 ok, 1 some missions without a route or some lines that fail
    verification, 2 bad input, 3 an unforeseen error, 130 interrupted)."""
    args = sys.argv[1:] if argv is None else list(argv)
    problem = _not_utf8(args)
    if problem is not None:
        print(f"bvlos: error: {problem}", file=sys.stderr)
        return EXIT_INPUT
    try:
        with warnings.catch_warnings():
            # recoverable data problems are logged and counted, never raised, whatever the caller's filters
            warnings.simplefilter("always", DataWarning)
            warnings.showwarning = _log_warning
            status = cli.main(args=args, prog_name="bvlos", standalone_mode=False)
            return int(status or 0)
    except click.exceptions.Exit as exc:  # --help, --version
        return int(exc.exit_code)
    except click.ClickException as exc:
        exc.show()
        return EXIT_INPUT
    except click.exceptions.Abort:
        print("bvlos: interrupted", file=sys.stderr)
        return 130
    except BvlosError as exc:
        print(f"bvlos: error: {exc}", file=sys.stderr)
        return EXIT_INPUT
    except KeyboardInterrupt:
        print("bvlos: interrupted", file=sys.stderr)
        return 130
    except MemoryError:
        print("bvlos: error: out of memory; plan a smaller area, coarser cells or fewer missions, or use --max-memory "
              "to be refused early (bvlos info estimates the need)", file=sys.stderr)  # fmt: skip
        return EXIT_INPUT
    except RecursionError:
        print("bvlos: error: an input is nested too deeply to be read (a JSON or TOML file of thousands of levels?)",
              file=sys.stderr)  # fmt: skip
        return EXIT_INPUT
    except OSError as exc:  # the environment, not the input: disk full, permissions, a vanished file...
        where = f" ({os.fsdecode(exc.filename)!r})" if exc.filename is not None else ""
        print(f"bvlos: error: {exc.strerror or exc}{where}", file=sys.stderr)
        return EXIT_INPUT
    except Exception as exc:  # a bug: one line, the traceback under -v
        log.info("internal error", exc_info=True)
        print(f"bvlos: internal error: {exc.__class__.__name__}: {exc} (a bug in bvlos; please report it with the "
              "command and, from -v, the traceback)", file=sys.stderr)  # fmt: skip
        return EXIT_INTERNAL


if __name__ == "__main__":
    sys.exit(main())
