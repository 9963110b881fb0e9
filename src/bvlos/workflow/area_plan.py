"""The whole job as one call: [`plan_area`][bvlos.workflow.area_plan.plan_area] reads an area's sources, builds its
layers, towers and graph, solves every mission, and returns an [`AreaPlan`][bvlos.workflow.area_plan.AreaPlan];
[`bvlos.write_outputs`][bvlos.export.outputs.write_outputs] writes it.
[`build_area_layers`][bvlos.workflow.area_plan.build_area_layers] stops before the graph (the layers, towers, pairs and
coverage). [`plan_area`][bvlos.workflow.area_plan.plan_area] is three parts in a row, which
[`bvlos.workflow.batch`][bvlos.workflow.batch] runs as Dask tasks of their own:
[`build_plan_stages`][bvlos.workflow.area_plan.build_plan_stages] (read to graph),
[`plan_missions`][bvlos.workflow.area_plan.plan_missions] (search, fly, assess: any subset of the missions, e.g. one
[`start_groups`][bvlos.workflow.area_plan.start_groups] group) and
[`assemble_plan`][bvlos.workflow.area_plan.assemble_plan].

Progress. Both take ``progress``, a callable ``progress(stage, done, total)``
([`Progress`][bvlos.workflow.area_plan.Progress]): it is called with ``done = 0`` when a stage starts, ``done = total``
when it ends, and in between for stages made of steps (``search``: missions solved). Stages, in order:
[`PROGRESS_STAGES`][bvlos.workflow.area_plan.PROGRESS_STAGES]. The library never prints; the command line turns the
calls into progress bars on a terminal.
"""

from __future__ import annotations

import datetime as dt
import logging
import time
from collections.abc import Callable, Iterator, Mapping, Sequence
from contextlib import contextmanager
from dataclasses import dataclass, field, replace
from pathlib import Path

import numpy as np
from numpy.typing import NDArray

from bvlos.config.area import Area
from bvlos.errors import NOTICE, InputError
from bvlos.faults import fault_point
from bvlos.grid import Grid
from bvlos.ingest.layers import Layers
from bvlos.ingest.terrain import Terrain
from bvlos.ingest.towers import Towers
from bvlos.io.area import read_area
from bvlos.limits import read_memory_limit
from bvlos.plan.carry import SearchCarry
from bvlos.plan.cubetowers import CubeTowers
from bvlos.plan.intent import Intent, mission_intent
from bvlos.plan.opvolume import margins
from bvlos.plan.search import ImplicitGraph
from bvlos.tiling import Window
from bvlos.workflow.cache import StageCache, array_digest
from bvlos.workflow.deconflict import Conflict, intent_conflicts, plan_deconflicted
from bvlos.workflow.estimate import check_memory, estimate_memory, kernel_cache
from bvlos.workflow.flight import fly_missions
from bvlos.workflow.inputs import Inputs
from bvlos.workflow.missions import (
    MissionEnds,
    MissionResult,
    build_area_search,
    check_missions,
    group_by_start,
    solve_missions,
    with_departures,
)
from bvlos.workflow.risk import assess_results
from bvlos.workflow.stage_runner import AreaStages, reused_search, search_key, store_search
from bvlos.workflow.tile_pairs import supports_tiles
from bvlos.workflow.timing import TimedZoneSet, timed_zone_set

log = logging.getLogger(__name__)

#: ``progress(stage, done, total)``: see the module docstring.
Progress = Callable[[str, int, int], None]

#: The stages `plan_area` reports, with what they do (``write`` is `bvlos.write_outputs`'s).
PROGRESS_STAGES = {
    "corridors": "missions planned in their corridors",
    "read": "reading the sources",
    "layers": "rasterising the layers",
    "towers": "towers",
    "pairs": "cube-tower pairs and links",
    "graph": "dependability graph",
    "search": "route search",
    "fly": "flying and verifying the routes",
    "write": "writing the outputs",
}
#: The stages of an `AreaLayers` (`build_area_layers`), the first of `PROGRESS_STAGES`.
LAYER_STAGES = ("read", "layers", "towers", "pairs")


@dataclass(frozen=True)
class Coverage:
    """What the towers give each cube.

    Attributes
    ----------
    link
        float32 (h, m, n): best link reliability over the cube's towers, 0 without one.
    towers
        uint16 (h, m, n): number of towers the cube can use.
    """

    link: NDArray[np.float32]
    towers: NDArray[np.uint16]


@dataclass(frozen=True)
class AreaLayers:
    """What [`build_area_layers`][bvlos.workflow.area_plan.build_area_layers] computed for one area, everything up to
    the graph (``bvlos layers``); an [`AreaPlan`][bvlos.workflow.area_plan.AreaPlan] holds one as its
    [`area_layers`][bvlos.workflow.area_plan.AreaPlan.area_layers].
    [`bvlos.write_outputs`][bvlos.export.outputs.write_outputs] writes the layer outputs of this part, of a plan or not.

    Attributes
    ----------
    area
        the validated area file.
    inputs
        the sources as read (zones, buildings, tower rows, population).
    layers
        obstacles, no-fly cubes, population, ground risk and free cubes on the grid.
    towers
        the towers serving the box.
    cube_towers
        the towers each cube sees (the (cube, tower) pairs with L and P_HSR).
    coverage
        best link and usable tower count per cube.
    timings
        seconds per stage (``read``, ``layers``, ``towers``, ``pairs``).
    cache_hits
        with a stage cache: stage name -> True when reused, False when built (see
        [`bvlos.workflow.cache`][bvlos.workflow.cache], whose stages are all of this part); empty without one.
    """

    area: Area
    inputs: Inputs
    layers: Layers
    towers: Towers
    cube_towers: CubeTowers
    coverage: Coverage
    timings: dict[str, float] = field(default_factory=dict, compare=False)
    cache_hits: dict[str, bool] = field(default_factory=dict, compare=False)

    @property
    def grid(self) -> Grid:
        return self.area.grid

    @property
    def terrain(self) -> Terrain | None:
        """The ground the layers stand on ([`Terrain`][bvlos.ingest.terrain.Terrain]), None over flat ground."""
        return self.layers.terrain

    @property
    def area_layers(self) -> AreaLayers:
        """Itself: the layers part, as [`AreaPlan.area_layers`][bvlos.workflow.area_plan.AreaPlan.area_layers] is a
        plan's."""
        return self

    @property
    def planning(self) -> Planning | None:
        """None: nothing was planned (a plan's is [`AreaPlan.planning`][bvlos.workflow.area_plan.AreaPlan.planning])."""
        return None


@dataclass(frozen=True)
class Planning:
    """What planning adds to an area's layers: the graph and one result per mission.

    Attributes
    ----------
    search
        the implicit dependability graph the missions were solved on
        ([`bvlos.build_area_graph`][bvlos.workflow.missions.build_area_graph] builds the explicit CSR graph, with equal
        routes).
    results
        one [`MissionResult`][bvlos.plan.results.MissionResult] per mission, in the area file's order.
    intents
        the operational intent of each mission with status ``ok`` ([`bvlos.plan.intent`][bvlos.plan.intent]), None
        for the others, in the same order (empty: not built).
    conflicts
        the pairs of intents that meet in 4D (planned without deconfliction; with it, the conflicting missions have
        the status ``conflict`` instead).
    """

    search: ImplicitGraph
    results: tuple[MissionResult, ...]
    intents: tuple[Intent | None, ...] = ()
    conflicts: tuple[Conflict, ...] = ()

    @property
    def all_routed(self) -> bool:
        """Whether every mission has a route that passed verification (status ``ok``)."""
        return all(r.status == "ok" for r in self.results)


@dataclass(frozen=True)
class AreaPlan:
    """Everything [`plan_area`][bvlos.workflow.area_plan.plan_area] computed for one area: its layers part and its
    planning part.

    The attributes of both parts read as the plan's own: ``plan.grid``, ``plan.area``, ``plan.inputs``,
    ``plan.layers``, ``plan.terrain``, ``plan.towers``, ``plan.cube_towers``, ``plan.coverage`` and
    ``plan.cache_hits`` are those of `area_layers`; ``plan.search``, ``plan.results`` and ``plan.all_routed`` those
    of `planning`.

    Attributes
    ----------
    area_layers
        the area file, sources, layers, towers, pairs and coverage
        ([`AreaLayers`][bvlos.workflow.area_plan.AreaLayers]).
    planning
        the graph the missions were solved on and one result per mission
        ([`Planning`][bvlos.workflow.area_plan.Planning]).
    timings
        seconds per stage of the whole run (``read``, ``layers``, ``towers``, ``pairs``, ``graph``, ``search``,
        ``fly``).
    """

    area_layers: AreaLayers
    planning: Planning
    timings: dict[str, float] = field(default_factory=dict, compare=False)

    @property
    def area(self) -> Area:
        return self.area_layers.area

    @property
    def grid(self) -> Grid:
        return self.area_layers.grid

    @property
    def terrain(self) -> Terrain | None:
        """The ground the plan was made over, None over flat ground (that of
        [`AreaLayers.terrain`][bvlos.workflow.area_plan.AreaLayers.terrain])."""
        return self.area_layers.terrain

    @property
    def inputs(self) -> Inputs:
        return self.area_layers.inputs

    @property
    def layers(self) -> Layers:
        return self.area_layers.layers

    @property
    def towers(self) -> Towers:
        return self.area_layers.towers

    @property
    def cube_towers(self) -> CubeTowers:
        return self.area_layers.cube_towers

    @property
    def coverage(self) -> Coverage:
        return self.area_layers.coverage

    @property
    def cache_hits(self) -> dict[str, bool]:
        return self.area_layers.cache_hits

    @property
    def search(self) -> ImplicitGraph:
        return self.planning.search

    @property
    def results(self) -> tuple[MissionResult, ...]:
        return self.planning.results

    @property
    def all_routed(self) -> bool:
        """Whether every mission has a route that passed verification (status ``ok``)."""
        return self.planning.all_routed


@contextmanager
def _timed(timings: dict[str, float], stage: str, progress: Progress | None = None) -> Iterator[None]:
    fault_point(f"stage:{stage}")
    if progress is not None:
        progress(stage, 0, 1)
    t0 = time.perf_counter()
    yield
    timings[stage] = time.perf_counter() - t0
    if progress is not None:
        progress(stage, 1, 1)


def _sources_and_layers(
    stages: AreaStages, timings: dict[str, float], progress: Progress | None
) -> tuple[Inputs, Layers, Towers]:
    """read_inputs, build_layers and build_towers, each reused from the cache when its inputs are unchanged
    ([`bvlos.workflow.cache`][bvlos.workflow.cache]); without a cache, the plain calls."""
    with _timed(timings, "read", progress):
        inputs = stages.read_inputs()
    with _timed(timings, "layers", progress):
        layers = stages.build_layers(inputs)
    with _timed(timings, "towers", progress):
        towers = stages.build_towers(inputs)
    return inputs, layers, towers


def build_area_layers(
    area: Area | str | Path, *, progress: Progress | None = None, max_memory_bytes: int | None = None
) -> AreaLayers:
    """The layers, towers, pairs and coverage of an area, without planning (no graph, no missions solved or
    checked).

    Parameters
    ----------
    area
        an [`Area`][bvlos.config.area.Area], or the path of an area file (TOML).
    progress
        called as ``progress(stage, done, total)`` (module docstring), or None.
    max_memory_bytes
        as for [`plan_area`][bvlos.workflow.area_plan.plan_area].

    Raises
    ------
    InputError
        a bad area file or data source, or a box larger than the memory limit.
    """
    if not isinstance(area, Area):
        area = read_area(area)
    check_memory(area, estimate_memory(area), max_memory_bytes, "grid")
    _compile_notice(area)
    timings: dict[str, float] = {}
    stages = AreaStages(area, None)
    with read_memory_limit(max_memory_bytes):  # the rasters read are held to the same limit
        inputs, layers, towers = _sources_and_layers(stages, timings, progress)
    check_memory(area, estimate_memory(area, layers.free, towers.col, towers.row), max_memory_bytes, "towers")
    with _timed(timings, "pairs", progress):
        cube_towers = stages.build_area_pairs(layers, towers)
    log.info("layers of %s: %s", area.name, ", ".join(f"{k} {v:.2f} s" for k, v in timings.items()))
    return AreaLayers(
        area=area, inputs=inputs, layers=layers, towers=towers, cube_towers=cube_towers,
        coverage=Coverage(*cube_towers.best_links()), timings=timings, cache_hits=stages.hits,
    )  # fmt: skip


#: The modules of the kernels every plan calls (the search), and those of each link model (the pairs stage).
def _compile_notice(area: Area) -> None:
    """The one-line notice that this run compiles numba kernels (once per machine): most of a first run's time
    ([`kernel_cache`][bvlos.workflow.estimate.kernel_cache], what ``bvlos info`` reports too)."""
    kernels = kernel_cache(area)
    if kernels.missing:
        log.log(
            NOTICE,
            "first run on this machine: compiling the numba kernels of %s (about %.0f s on an idle machine, once; "
            "numba caches them for the next runs)",
            ", ".join(kernels.missing), kernels.seconds,
        )  # fmt: skip


def plan_area(
    area: Area | str | Path,
    *,
    progress: Progress | None = None,
    max_memory_bytes: int | None = None,
    cache: StageCache | str | Path | None = None,
    at: dt.datetime | None = None,
    deconflict: bool = False,
    search: str | None = None,
) -> AreaPlan:
    """Plan every mission of an area.

    Parameters
    ----------
    area
        an [`Area`][bvlos.config.area.Area], or the path of an area file (TOML).
    progress
        called as ``progress(stage, done, total)`` (module docstring), or None.
    max_memory_bytes
        refuse a plan whose estimated memory ([`bvlos.workflow.estimate`][bvlos.workflow.estimate]) exceeds this; None:
        the memory available on the machine.
    cache
        a [`StageCache`][bvlos.workflow.cache.StageCache] or its folder (e.g. ``build/cache/stages``):
        the read, layer, tower and pair stages whose inputs are unchanged are reused from it, the
        others built and stored. None (default): everything is built.
    at
        the departure of every mission (an aware datetime; ``bvlos route --at``), instead of each mission's own
        ``departure``; None: their own (a mission without one flies at no known time: every timed zone active).
    deconflict
        plan the missions one after another in priority order, each keeping clear of the operational intents of
        those before it ([`bvlos.workflow.deconflict`][bvlos.workflow.deconflict]; ``bvlos route --deconflict``);
        False: each alone, and every pair of intents that meets in 4D is reported (``plan.planning.conflicts``).
    search
        ``[search] method`` for this run (``bvlos route --search``): ``astar`` or ``dijkstra``, or ``auto`` (A*);
        None: the area file's ([`bvlos.config.search`][bvlos.config.search]). A box planned in corridors (``corridor``,
        or ``auto`` above [`CORRIDOR_CUBES`][bvlos.workflow.area_plan.CORRIDOR_CUBES] cubes) is
        [`bvlos.plan_region`][bvlos.workflow.corridor.plan_region]'s.

    Returns
    -------
    AreaPlan
        layers, towers, graph, one result per mission (a route or the reason there is none) and
        the coverage; write it with [`bvlos.write_outputs`][bvlos.export.outputs.write_outputs].

    Raises
    ------
    InputError
        a bad area file or data source, a mission end outside the box, in an obstacle or a no-fly zone
        (every problem in one message), or a plan larger than the memory limit (checked before the layers
        and again before the graph are built).
    """
    if not isinstance(area, Area):
        area = read_area(area)
    if search is not None:
        area = replace(area, search=replace(area.search, method=search))
    if search_method(area) == "corridor":
        h, m, n = area.grid.shape3d
        raise InputError(
            f"{area.path}: [search] method = {area.search.method!r} plans this box of {h * m * n:,} cubes in "
            'corridors: call bvlos.plan_region (bvlos route does), or give method = "astar" to plan the whole box'
        )
    stages = build_plan_stages(area, progress=progress, max_memory_bytes=max_memory_bytes, cache=cache, at=at)
    timings = dict(stages.timings)
    if deconflict:
        results, intents = deconflict_missions(stages, progress=progress, timings=timings)
        plan = assemble_plan(stages, results, timings=timings, intents=intents, conflicts=())
    else:
        results = plan_missions(stages, progress=progress, timings=timings)
        plan = assemble_plan(stages, results, timings=timings)
    log.info("planned %s: %s", plan.area.name, ", ".join(f"{k} {v:.2f} s" for k, v in timings.items()))
    return plan


#: ``[search] method = "auto"`` plans a box of more cubes than this in corridors
#: ([`bvlos.workflow.corridor`][bvlos.workflow.corridor]): the 10 km box at 10 m has 12 M, a 40 × 30 km region 144 M.
CORRIDOR_CUBES = 50_000_000


def search_method(area: Area) -> str:
    """The area's search method with ``auto`` decided: ``corridor`` above
    [`CORRIDOR_CUBES`][bvlos.workflow.area_plan.CORRIDOR_CUBES] cubes, else ``astar``."""
    method = area.search.method
    if method != "auto":
        return method
    h, m, n = area.grid.shape3d
    return "corridor" if h * m * n > CORRIDOR_CUBES else "astar"


# ------------------------------------------------------------------------------ plan_area in three parts
# (bvlos.workflow.batch runs them as Dask tasks of their own: the stages once, each start group apart, one writer)
@dataclass(frozen=True)
class PlanStages:
    """What [`plan_area`][bvlos.workflow.area_plan.plan_area] builds before it solves a mission: everything every
    mission's search reads.

    Attributes
    ----------
    area, inputs, layers, towers, cube_towers, search
        as in [`AreaPlan`][bvlos.workflow.area_plan.AreaPlan].
    ends
        the checked ends of every mission, in the area file's order.
    timed_zones
        the area's timed zones with their cubes ([`bvlos.workflow.timing`][bvlos.workflow.timing]), None without.
    at
        the departure of every mission (``plan_area(at=...)``), or None: each mission's own.
    timings
        seconds of the stages ``read`` to ``graph``.
    cache_hits
        as [`AreaPlan.cache_hits`][bvlos.workflow.area_plan.AreaPlan.cache_hits].
    store, graph_key
        the stage store the stages came from and the key of ``search``
        ([`AreaStages.graph_key`][bvlos.workflow.stage_runner.AreaStages.graph_key]), under which the missions'
        searches are stored; None without a store. A copy with another ``search`` graph must set ``graph_key`` to
        None.
    """

    area: Area
    inputs: Inputs
    layers: Layers
    towers: Towers
    cube_towers: CubeTowers
    search: ImplicitGraph
    ends: tuple[MissionEnds, ...]
    timed_zones: TimedZoneSet | None = None
    at: dt.datetime | None = None
    timings: dict[str, float] = field(default_factory=dict, compare=False)
    cache_hits: dict[str, bool] = field(default_factory=dict, compare=False)
    store: StageCache | None = field(default=None, compare=False, repr=False)
    graph_key: str | None = field(default=None, compare=False)


def build_plan_stages(
    area: Area | str | Path,
    *,
    progress: Progress | None = None,
    max_memory_bytes: int | None = None,
    cache: StageCache | str | Path | None = None,
    at: dt.datetime | None = None,
    corridor: NDArray[np.bool_] | None = None,
    antennas: Mapping[tuple[float, float, str], float] | None = None,
    pair_tiles: Sequence[Window] | None = None,
) -> PlanStages:
    """The stages ``read`` to ``graph`` of [`plan_area`][bvlos.workflow.area_plan.plan_area] (same parameters and
    errors), the missions checked.

    ``corridor``: bool (m, n), the ground cells of the box the pairs, the graph and the search may use (a region's
    corridor, [`bvlos.workflow.corridor`][bvlos.workflow.corridor]); the cubes of the others are blocked once the
    missions are checked. None: the whole box. ``antennas``: the antenna height (metres) of towers by (x, y of their
    ground cell's centre in the CRS, carrier name), which they take before the pairs are built (a region's towers,
    their rooftops known beyond the window); None: the rooftop rule on this box's obstacles. ``pair_tiles``: windows
    of the box's cells (not overlapping) whose pairs are built and cached one by one
    ([`AreaStages.build_tile_pairs`][bvlos.workflow.stage_runner.AreaStages.build_tile_pairs]: a region's corridor
    tiles, which ``corridor`` must cover), where the link model allows it
    ([`supports_tiles`][bvlos.workflow.tile_pairs.supports_tiles]); the cubes of no tile get no pairs. None: the box's
    pairs at once.

    With a ``cache`` whose entries are all present, every array of the result is a read-only memory map
    of the cache's ``.npy`` files: processes of one machine that load the same area share those pages.
    """
    if not isinstance(area, Area):
        area = read_area(area)
    check_memory(area, estimate_memory(area), max_memory_bytes, "grid")
    _compile_notice(area)
    timings: dict[str, float] = {}
    stages = AreaStages(area, cache)
    with read_memory_limit(max_memory_bytes):  # the rasters read are held to the same limit
        inputs, layers, towers = _sources_and_layers(stages, timings, progress)
    ends = check_missions(area, layers)
    if corridor is not None:
        if corridor.shape != area.grid.shape:
            raise ValueError(f"the corridor must have the box's ground shape {area.grid.shape}, not {corridor.shape}")
        layers = replace(layers, free=layers.free & corridor[None])
    check_memory(area, estimate_memory(area, layers.free, towers.col, towers.row), max_memory_bytes, "towers")
    digest = None
    if antennas is not None:
        towers, digest = with_antennas(towers, area.grid, antennas)
    with _timed(timings, "pairs", progress):
        if pair_tiles is not None and supports_tiles(area, layers):
            cube_towers = stages.build_tile_pairs(layers, towers, pair_tiles)
        else:
            cube_towers = stages.build_area_pairs(layers, towers, antenna_digest=digest)
    with _timed(timings, "graph", progress):
        search = build_area_search(area, layers, cube_towers)
    return PlanStages(
        area=area, inputs=inputs, layers=layers, towers=towers, cube_towers=cube_towers, search=search,
        ends=tuple(ends), timed_zones=timed_zone_set(inputs.zones, layers), at=at, timings=timings,
        cache_hits=stages.hits, store=stages.cache, graph_key=stages.graph_key(layers),
    )  # fmt: skip


def with_antennas(towers: Towers, grid: Grid, antennas: Mapping[tuple[float, float, str], float]) -> tuple[Towers, str]:
    """The towers with the antenna heights of ``antennas`` (keyed as
    [`build_plan_stages`][bvlos.workflow.area_plan.build_plan_stages] says) in ``height_m`` where it has them, and the
    digest of the heights."""
    x, y = grid.centre_of(towers.col, towers.row)
    names = towers.table["carrier_name"].astype(str).tolist()
    given = np.full(len(towers), np.nan)
    if "height_m" in towers.table:
        given = towers.table["height_m"].to_numpy(dtype=float)
    keys = zip(np.round(x, 3).tolist(), np.round(y, 3).tolist(), names, given.tolist(), strict=True)
    heights = np.array([antennas.get((a, b, c), g) for a, b, c, g in keys], dtype=np.float64)
    table = towers.table.copy()
    table["height_m"] = heights
    return replace(towers, table=table), array_digest(heights)


def start_groups(stages: PlanStages) -> list[tuple[int, ...]]:
    """Indices of the missions (into ``area.missions``) that share a start cube, one tuple per distinct start, in
    the order of their first mission: the searches of [`solve_missions`][bvlos.workflow.missions.solve_missions]."""
    return [tuple(g) for g in group_by_start(stages.area.grid, stages.ends)]


def plan_missions(
    stages: PlanStages,
    missions: Sequence[int] | None = None,
    *,
    progress: Progress | None = None,
    timings: dict[str, float] | None = None,
    threads: int | None = None,
) -> list[MissionResult]:
    """Solve, fly and assess the given missions on the stages: the ``search`` and ``fly`` stages of
    [`plan_area`][bvlos.workflow.area_plan.plan_area]
    ([`search_missions`][bvlos.workflow.area_plan.search_missions], then
    [`fly_searched`][bvlos.workflow.area_plan.fly_searched]).

    Parameters
    ----------
    stages
        from [`build_plan_stages`][bvlos.workflow.area_plan.build_plan_stages]; only read.
    missions
        indices into ``stages.area.missions`` (default: all). Each mission's result depends on that
        mission alone, so solving a [`start_groups`][bvlos.workflow.area_plan.start_groups] group apart gives its
        missions' results of the whole.
    progress
        as for [`plan_area`][bvlos.workflow.area_plan.plan_area] (``search``: missions solved, then ``fly``).
    timings
        when given, the seconds of ``search`` and ``fly`` are added to it.
    threads
        searches at once (``workers`` of [`solve_missions`][bvlos.workflow.missions.solve_missions]; default: the
        cores); the results do not depend on it.

    Returns
    -------
    list of MissionResult
        in the order of ``missions``.
    """
    searched = search_missions(stages, missions, progress=progress, timings=timings, threads=threads)
    return fly_searched(stages, searched, missions, progress=progress, timings=timings)


def _picked_ends(stages: PlanStages, missions: Sequence[int] | None) -> list[MissionEnds]:
    picked = range(len(stages.ends)) if missions is None else missions
    ends = []
    for i in picked:
        if not 0 <= int(i) < len(stages.ends):
            raise ValueError(f"mission index {i} out of range for {len(stages.ends)} missions")
        ends.append(stages.ends[int(i)])
    return ends


def search_missions(
    stages: PlanStages,
    missions: Sequence[int] | None = None,
    *,
    progress: Progress | None = None,
    timings: dict[str, float] | None = None,
    threads: int | None = None,
    carry: SearchCarry | None = None,
) -> list[MissionResult]:
    """The ``search`` stage of [`plan_missions`][bvlos.workflow.area_plan.plan_missions] (same parameters): each
    mission's cell path, not yet flown. It runs compiled searches and numpy only, no stage builds, so a region
    ([`bvlos.workflow.corridor`][bvlos.workflow.corridor]) runs it on a thread of its own while it builds the next
    mission's stages. ``carry``: a mission's A* carried over from a smaller graph
    ([`solve_missions`][bvlos.workflow.missions.solve_missions]).

    With a stage store and no timed zones, the results are stored under
    [`search_key`][bvlos.workflow.stage_runner.search_key] and reused when the same search comes again (its report
    then says ``reused``, and a carry is left as it was)."""
    area = stages.area
    ends = _picked_ends(stages, missions)
    spent: dict[str, float] = {}
    with _timed(spent, "search"):
        steps = None if progress is None else (lambda done: progress("search", done, len(ends)))
        if steps is not None:
            steps(0)
        store, key = stages.store, None
        if store is not None and stages.graph_key is not None and stages.timed_zones is None:
            key = search_key(stages.graph_key, area, ends)
        stored = None if store is None or key is None else reused_search(store, key, area, ends)
        if stored is not None:
            results = with_departures(area, stored, stages.at)
        else:
            ground = None if stages.layers.terrain is None else stages.layers.terrain.high
            results = solve_missions(
                area, stages.search, ends, progress=steps, workers=threads, zones=stages.timed_zones, at=stages.at,
                ground=ground, carry=carry,
            )  # fmt: skip
            if store is not None and key is not None:
                store_search(store, key, results)
        if steps is not None:
            steps(len(ends))
    _add_timings(timings, spent)
    return results


def fly_searched(
    stages: PlanStages,
    searched: list[MissionResult],
    missions: Sequence[int] | None = None,
    *,
    progress: Progress | None = None,
    timings: dict[str, float] | None = None,
) -> list[MissionResult]:
    """The ``fly`` stage of [`plan_missions`][bvlos.workflow.area_plan.plan_missions]: the results of
    [`search_missions`][bvlos.workflow.area_plan.search_missions] (for the same ``missions``) flown and assessed."""
    ends = _picked_ends(stages, missions)
    spent: dict[str, float] = {}
    with _timed(spent, "fly", progress):
        flown = fly_missions(
            stages.area, stages.inputs, stages.layers, stages.cube_towers, searched, ends, stages.timed_zones
        )
        results = assess_results(stages.area, stages.layers, flown)
    _add_timings(timings, spent)
    return results


def _add_timings(timings: dict[str, float] | None, spent: dict[str, float]) -> None:
    if timings is not None:
        for k, v in spent.items():
            timings[k] = timings.get(k, 0.0) + v


def intent_margins(area: Area) -> tuple[float, float]:
    """The half-width and the vertical margin of a mission's intent, metres: its operational volume (flight
    geography and contingency volume, [`bvlos.plan.opvolume.margins`][bvlos.plan.opvolume.margins]): laterally
    ``fte + nse`` and the contingency distance, vertically the vertical contingency."""
    e, c, _, v = margins(area.aircraft, area.utm)
    return e + c, v


def mission_intents(area: Area, results: Sequence[MissionResult]) -> list[Intent | None]:
    """The operational intent of each mission with status ``ok`` ([`mission_intent`][bvlos.plan.intent.mission_intent]
    with [`intent_margins`][bvlos.workflow.area_plan.intent_margins] and ``[utm]``'s time buffer and vertex limit),
    None for the others."""
    lateral, vertical = intent_margins(area)
    utm = area.utm
    return [
        mission_intent(r, area.grid, lateral_m=lateral, vertical_m=vertical, time_buffer_s=utm.time_buffer_s,
                       max_vertices=utm.max_vertices, drone=area.drone)
        if r.status == "ok" else None
        for r in results
    ]  # fmt: skip


def deconflict_missions(
    stages: PlanStages, *, progress: Progress | None = None, timings: dict[str, float] | None = None
) -> tuple[list[MissionResult], list[Intent | None]]:
    """Every mission planned in priority order against the intents of those before it
    ([`plan_deconflicted`][bvlos.workflow.deconflict.plan_deconflicted]); the results and intents in the area
    file's order."""
    area = stages.area
    lateral, vertical = intent_margins(area)

    def plan_one(i: int, zones: TimedZoneSet | None) -> MissionResult:
        (result,) = plan_missions(replace(stages, timed_zones=zones), [i], progress=progress, timings=timings)
        return result

    def intent_of(result: MissionResult) -> Intent | None:
        return mission_intents(area, [result])[0]

    return plan_deconflicted(
        len(stages.ends), [m.priority for m in area.missions], plan_one, intent_of, stages.timed_zones, stages.layers,
        grow_m=max(lateral - area.flight.zone_buffer_m, 0.0), vertical_m=vertical, time_buffer_s=area.utm.time_buffer_s,
        buffer_m=area.flight.zone_buffer_m,
    )  # fmt: skip


def assemble_plan(
    stages: PlanStages,
    results: Sequence[MissionResult],
    *,
    timings: dict[str, float] | None = None,
    cache_hits: dict[str, bool] | None = None,
    intents: Sequence[Intent | None] | None = None,
    conflicts: Sequence[Conflict] | None = None,
) -> AreaPlan:
    """The [`AreaPlan`][bvlos.workflow.area_plan.AreaPlan] of the stages and one result per mission, in the area file's
    order.

    ``timings`` and ``cache_hits`` default to the stages' (pass the ones of the run that built them); ``intents`` and
    ``conflicts`` as [`Planning`][bvlos.workflow.area_plan.Planning]'s, by default built from the results: every ok
    route's intent, and the pairs of intents with times that meet in 4D (each a warning line; intents without
    times, of missions without a departure, would meet wherever they share space: not reported).
    """
    if len(results) != len(stages.ends):
        raise ValueError(f"{len(results)} results for {len(stages.ends)} missions")
    run_timings = dict(stages.timings if timings is None else timings)
    area_layers = AreaLayers(
        area=stages.area, inputs=stages.inputs, layers=stages.layers, towers=stages.towers,
        cube_towers=stages.cube_towers, coverage=Coverage(*stages.cube_towers.best_links()),
        timings={k: v for k, v in run_timings.items() if k in LAYER_STAGES},
        cache_hits=dict(stages.cache_hits if cache_hits is None else cache_hits),
    )  # fmt: skip
    if intents is None:
        intents = mission_intents(stages.area, results)
    if conflicts is None:
        timed = [(r.mission.name, i) for r, i in zip(results, intents, strict=True) if i is not None and i.timed]
        conflicts = intent_conflicts(timed)
        for c in conflicts:
            log.warning("%s (plan with --deconflict to keep them apart; conflicts.csv)", c)
    planning = Planning(
        search=stages.search, results=tuple(results), intents=tuple(intents), conflicts=tuple(conflicts)
    )
    return AreaPlan(area_layers, planning, timings=run_timings)
