"""Region planning, coarse to fine: each mission planned on the tiles of a corridor around a coarse route.

A region (say 40 × 30 km at 10 m: 144 M cubes) does not fit: the pairs of the whole box under the physical model
alone would take tens of GB. [`plan_region`][bvlos.workflow.corridor.plan_region] pays for the corridor
instead:

1. **Coarse plan.** The same area on a grid of ``[search] coarse_cell_m`` cells (4 × the fine cell, at least 40 m;
   the same sources, link model, objective and flight rules, so the same cost model on bigger cubes), every mission
   searched on it with A* ([`bvlos.plan.bound`][bvlos.plan.bound]) from the coarse cube nearest its start to the one
   nearest its goal that sees a tower. A mission the coarse grid cannot route gets the straight line as its coarse
   route.
2. **Corridor.** The tiles ([`bvlos.tiling`][bvlos.tiling], ``[search] tile_m``) that come within ``corridor_m`` of
   the coarse route (which runs from the mission's start to its goal). The mission's *window* is their span: a
   sub-grid of the fine grid on the same cell lattice, so its layers are the box's layers there.
3. **Fine plan.** The mission alone on ``replace(area, grid=window)`` with every cube outside the corridor's tiles
   blocked before the pairs are built: layers over the window, pairs, graph and A* over the corridor only, then the
   flight, its checks and the outputs as usual. Its stages go in the stage cache by their content (the window's
   inputs), so a second run of the same missions reuses them.
4. **Widening.** When the route comes within [`EDGE_CELLS`][bvlos.workflow.corridor.EDGE_CELLS] of the corridor's
   edge (not the box's edge), the tiles within [`WIDEN_REACH`][bvlos.workflow.corridor.WIDEN_REACH] × ``corridor_m``
   of the cells where it does are added ([`widened_tiles`][bvlos.workflow.corridor.widened_tiles]); when the
   corridor holds no route, it is doubled everywhere. The mission is then planned again, up to ``max_widenings``
   times. The pairs are built and cached tile by tile ([`bvlos.workflow.tile_pairs`][bvlos.workflow.tile_pairs]), so
   a widened corridor builds only the tiles it adds, and a second mission or a second run reuses every tile it
   shares.

The route is then the optimum *within the corridor*; the report ([`SearchReport`][bvlos.plan.results.SearchReport],
``routes.geojson``'s ``search`` properties) says so, with the corridor's width and window. docs/region.md gives the
gap to the whole-box optimum measured on boxes where both fit.
"""

from __future__ import annotations

import datetime as dt
import functools
import logging
import threading
import time
from collections.abc import Callable, Generator, Sequence
from concurrent.futures import FIRST_COMPLETED, Future, ThreadPoolExecutor, wait
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Any

import numpy as np
import shapely
from numpy.typing import NDArray
from scipy import ndimage

from bvlos.config.area import Area, Mission
from bvlos.errors import BvlosError, InputError
from bvlos.grid import Grid
from bvlos.ingest.towers import Towers
from bvlos.io.area import read_area
from bvlos.model.viewshed import building_statistics_from_obstacles
from bvlos.plan.carry import SearchCarry
from bvlos.plan.results import MissionResult, SearchReport
from bvlos.plan.search import ImplicitGraph, solve_implicit
from bvlos.tiling import Tiling, Window
from bvlos.workflow.area_plan import (
    AreaPlan,
    PlanStages,
    assemble_plan,
    build_plan_stages,
    fly_searched,
    search_missions,
)
from bvlos.workflow.cache import StageCache, area_settings, as_cache, stage_key
from bvlos.workflow.estimate import check_memory, estimate_memory
from bvlos.workflow.inputs import Inputs
from bvlos.workflow.layers import build_towers, obstacle_tops
from bvlos.workflow.missions import build_area_search, tower_antenna_heights
from bvlos.workflow.spill import spill
from bvlos.workflow.stage_runner import AreaStages

log = logging.getLogger(__name__)

Progress = Callable[[str, int, int], None]

#: One mission's fine plan: its final corridor, its plan and its timings.
_Planned = tuple["Corridor", AreaPlan, dict[str, float]]


@dataclass(frozen=True)
class Corridor:
    """One mission's corridor: the coarse route, the tiles and their window.

    Attributes
    ----------
    mission
        the mission.
    coarse_line
        the coarse route's plan view (x, y in the area's CRS), from start to goal.
    coarse_found
        whether the coarse grid routed the mission (else ``coarse_line`` is the straight line).
    half_width_m
        the corridor's half-width around ``coarse_line``, metres (doubled when a corridor held no route; a widening
        where the route touched the edge adds tiles and keeps it).
    tiles
        the corridor's tiles, (row, column) of the area's [`Tiling`][bvlos.tiling.Tiling].
    window
        the span of ``tiles`` on the fine grid.
    """

    mission: Mission
    coarse_line: shapely.LineString
    coarse_found: bool
    half_width_m: float
    tiles: tuple[tuple[int, int], ...]
    window: Window


@dataclass(frozen=True)
class CorridorPlan:
    """What [`plan_region`][bvlos.workflow.corridor.plan_region] computed: one fine plan per mission.

    Attributes
    ----------
    area
        the region's area file.
    tiling
        the tiles of the region's fine grid.
    corridors
        the final corridor of each mission, in the area file's order.
    plans
        the fine plan of each mission (an [`AreaPlan`][bvlos.workflow.area_plan.AreaPlan] over its window), same
        order, kept for the outputs: its search graph holds its sizes and towers only, its search tables released
        ([`released_graph`][bvlos.workflow.corridor.released_graph]).
    timings
        seconds of ``coarse`` and of each mission's fine plan (``fine.<mission>``), of each of its passes
        (``fine.<mission>.<widenings before it>``) and of their stages (``fine.<mission>.<pass>.<stage>``); with
        ``threads`` > 1 the missions' seconds overlap.
    threads
        the missions planned at once.
    """

    area: Area
    tiling: Tiling
    corridors: tuple[Corridor, ...]
    plans: tuple[AreaPlan, ...]
    timings: dict[str, float] = field(default_factory=dict, compare=False)
    threads: int = 1

    @property
    def results(self) -> tuple[MissionResult, ...]:
        """The result of every mission, in the area file's order."""
        return tuple(r for p in self.plans for r in p.results)

    @property
    def all_routed(self) -> bool:
        return all(r.status == "ok" for r in self.results)


def tiling_of(area: Area) -> Tiling:
    """The tiles of the area's grid: ``[search] tile_m`` rounded to whole cells (at least one)."""
    return Tiling(area.grid, max(1, round(area.search.tile_m / area.grid.cell_size)))


def coarse_area(area: Area) -> Area:
    """The area on the coarse grid (same bounds, CRS and ceiling; ``[search] coarse_cell_m`` cells), its missions
    kept, its searches A*; without the clearances around obstacles, the minimum altitude and the ceiling margin (a
    coarse cube holding an obstacle is blocked whole, so the guide errs on the open side)."""
    g = area.grid
    cell = area.search.coarse_cell(g.cell_size)
    ceiling = g.levels * g.cell_size
    if cell > ceiling:
        raise InputError(
            f"{area.path}: [search] coarse_cell_m = {cell:g} m is above the ceiling ({ceiling:g} m); give a smaller one"
        )
    grid = Grid.from_bounds(g.bounds, g.crs, cell, ceiling)
    # a guide, optimistic where the big cubes cut the fine ones: no clearance around obstacles, every level
    flight = replace(area.flight, horizontal_clearance_m=0.0, min_altitude_m=0.0, ceiling_margin_m=0.0)
    # a coarse move stands for cell / g.cell_size fine moves: its per-cube weights count that many times, so that
    # they weigh against the handovers (per event) and the flight costs (per metre) as the fine route's do
    ratio = cell / g.cell_size
    o = area.objective
    objective = replace(o, ground_safeness=o.ground_safeness * ratio, link_reliability=o.link_reliability * ratio)
    return replace(
        area, name=f"{area.name}-coarse", grid=grid, clearance_m=0.0, flight=flight, objective=objective,
        search=replace(area.search, method="astar"),
    )  # fmt: skip


def _nearest_covered(search: ImplicitGraph, grid: Grid, xyz: tuple[float, float, float]) -> int | None:
    """The flat index of the coarse cube nearest the point (x, y in the CRS, altitude in metres) that sees a tower,
    within two cells; None when there is none."""
    col, row = (int(v) for v in grid.cell_of(xyz[0], xyz[1]))
    z = int(grid.level_of(xyz[2]))
    indptr = search.towers.indptr
    best: tuple[float, int] | None = None
    for dz in (0, -1, 1):
        for dy in range(-2, 3):
            for dx in range(-2, 3):
                c, r, lv = col + dx, row + dy, z + dz
                if not (0 <= c < grid.width and 0 <= r < grid.height and 1 <= lv <= grid.levels):
                    continue
                f = int(grid.flat_index(c, r, lv))
                if indptr[f] < indptr[f + 1]:
                    d = dx * dx + dy * dy + dz * dz
                    if best is None or (d, f) < best:
                        best = (d, f)
    return None if best is None else best[1]


def region_links(area: Area, inputs: Inputs) -> tuple[dict[tuple[float, float, str], float] | None, Area]:
    """What a window's pairs take from the whole region: each tower's antenna height (the rooftop rule needs the
    obstacle of its ground cell, which may lie outside the window), keyed as
    [`build_plan_stages`][bvlos.workflow.area_plan.build_plan_stages]'s ``antennas``, and the area with the link
    model's fitted building statistics (``fit_s_curve``, ``fit_itu``) fitted on the region's obstacles and fixed.
    (None, area) under the paper preset."""
    if area.link.model == "paper" or area.link.physical is None:
        return None, area
    grid = area.grid
    obstacles = obstacle_tops(area, inputs)
    towers = build_towers(area, inputs)
    antenna = tower_antenna_heights(area, obstacles, towers)
    x, y = grid.centre_of(towers.col, towers.row)
    names = towers.table["carrier_name"].astype(str).tolist()
    keys = zip(np.round(x, 3).tolist(), np.round(y, 3).tolist(), names, strict=True)
    antennas = {k: float(h) for k, h in zip(keys, antenna.tolist(), strict=True)}
    link = area.link
    if link.fit_s_curve or link.fit_itu:
        stats = building_statistics_from_obstacles(obstacles, grid.cell_size)
        model = link.physical
        assert model is not None
        if link.fit_s_curve:
            model = replace(model, s_curve=stats.s_curve())
        if link.fit_itu:
            model = replace(model, itu_buildings=stats.itu_parameters())
        area = replace(area, link=replace(link, physical=model, fit_s_curve=False, fit_itu=False))
    return antennas, area


def coarse_routes(
    area: Area, cache: StageCache | str | Path | None, timings: dict[str, float], threads: int = 1
) -> tuple[list[tuple[shapely.LineString, bool]], Inputs]:
    """Per mission, its coarse route's plan view and whether the coarse grid found it (else the straight line); and
    the sources as read over the region. ``threads``: the coarse searches run at once (the same routes)."""
    t0 = time.perf_counter()
    coarse = coarse_area(area)
    stages = AreaStages(coarse, cache)
    inputs = stages.read_inputs()
    store = as_cache(cache)
    keys = [_coarse_key(coarse, m) for m in area.missions]
    known = [_remembered_line(store, k) for k in keys]
    if all(k is not None for k in known):  # every coarse route as last planned with these inputs
        timings["coarse"] = time.perf_counter() - t0
        log.info("coarse routes of %s reused from the stage store", area.name)
        return [k for k in known if k is not None], inputs
    layers = stages.build_layers(inputs)
    towers = stages.build_towers(inputs)
    pairs = stages.build_area_pairs(layers, towers)
    search = build_area_search(coarse, layers, pairs)
    grid, fine = coarse.grid, area.grid

    def coarse_route(m: Mission) -> tuple[shapely.LineString, bool]:
        (sx, sy), (gx, gy) = (fine.from_lonlat(p[0], p[1]) for p in (m.start, m.goal))
        ends = [(float(sx), float(sy), m.start[2]), (float(gx), float(gy), m.goal[2])]
        s, g = (_nearest_covered(search, grid, e) for e in ends)
        route = None
        if s is not None and g is not None and s != g:
            try:
                (route,) = solve_implicit(search, s, [g], astar=True, unreachable="none")
            except BvlosError as exc:
                log.debug("mission '%s': no coarse route (%s)", m.name, exc)
        if route is None:
            log.info("mission '%s': the coarse grid has no route; its corridor follows the straight line", m.name)
            return shapely.LineString([e[:2] for e in ends]), False
        x, y = grid.centre_of(route.cells[:, 0], route.cells[:, 1])
        return shapely.LineString([ends[0][:2], *zip(x.tolist(), y.tolist(), strict=True), ends[1][:2]]), True

    with ThreadPoolExecutor(max(1, threads), thread_name_prefix="bvlos-coarse") as pool:  # searches free the GIL
        out = list(pool.map(coarse_route, area.missions))
    if store is not None:
        for key, (line, found) in zip(keys, out, strict=True):
            store.put("corridor", key, {"line": shapely.to_wkb(line, hex=True), "found": found})
    timings["coarse"] = time.perf_counter() - t0
    log.info("coarse plan of %s (%g m cells): %.1f s", area.name, grid.cell_size, timings["coarse"])
    return out, inputs


def corridor_tiles(tiling: Tiling, line: shapely.LineString, half_width_m: float) -> tuple[tuple[int, int], ...]:
    """The tiles whose cells come within ``half_width_m`` of ``line`` (x, y in the grid's CRS)."""
    near = line.buffer(half_width_m)
    return tuple(t for t in tiling.tiles() if near.intersects(shapely.box(*tiling.bounds(tiling.cells(*t)))))


#: A route within this many cells of the corridor's inner edge touches it (the corridor is widened).
EDGE_CELLS = 2

#: A corridor is widened by the tiles within this many times ``corridor_m`` (or one tile's side, when wider) of the
#: cells where its route touched the edge. Measured on the region's ten missions (docs/region.md): at 1 × the 5 km
#: ``m01`` needed two widenings where one did at 2 ×, for the same route, and the 26 km ``m09`` ended, after its two,
#: 4.6 % dearer than at 2 ×.
WIDEN_REACH = 2.0


def edge_cells(tiling: Tiling, corridor: Corridor, cells: NDArray[np.int64]) -> NDArray[np.bool_]:
    """bool (k,): which of the route ``cells`` (x, y, z in the window) come within
    [`EDGE_CELLS`][bvlos.workflow.corridor.EDGE_CELLS] of the corridor's inner edge: next to a cell of the window
    outside the corridor's tiles (the box's own edge is not an edge of the corridor; the window's sides inside the box
    are)."""
    win, e = corridor.window, EDGE_CELLS
    m, n = tiling.grid.shape
    inside = np.pad(tiling.mask_of(corridor.tiles, win), e, constant_values=False)
    for side, at_box_edge in ((np.s_[:e, :], win.row0 == 0), (np.s_[-e:, :], win.row1 == m),
                              (np.s_[:, :e], win.col0 == 0), (np.s_[:, -e:], win.col1 == n)):  # fmt: skip
        if at_box_edge:
            inside[side] = True
    near = ndimage.binary_dilation(~inside, iterations=e) & inside  # the band along the corridor's edge
    return np.asarray(near[cells[:, 1] + e, cells[:, 0] + e], dtype=np.bool_)


def widened_tiles(
    tiling: Tiling, corridor: Corridor, touching: NDArray[np.int64], half_width_m: float
) -> tuple[tuple[int, int], ...]:
    """The corridor's tiles and those within ``half_width_m`` of the route cells ``touching`` its edge (x, y, z in the
    window), or of one tile when that is wider: the corridor widened where the route met its edge, in the tiling's
    order."""
    win = corridor.window
    x, y = tiling.grid.centre_of(touching[:, 0] + win.col0, touching[:, 1] + win.row0)
    reach = max(half_width_m, tiling.size * tiling.grid.cell_size)  # at least the tiles next to the touches
    near = shapely.MultiPoint(np.column_stack([x, y])).buffer(reach)
    added = {t for t in tiling.tiles() if near.intersects(shapely.box(*tiling.bounds(tiling.cells(*t))))}
    keep = set(corridor.tiles) | added
    return tuple(t for t in tiling.tiles() if t in keep)


def pair_windows(tiling: Tiling, tiles: Sequence[tuple[int, int]], window: Window) -> list[Window]:
    """The cells of each of ``tiles`` in the window ``window`` (the windows
    [`build_plan_stages`][bvlos.workflow.area_plan.build_plan_stages] builds the pairs on, one by one)."""
    out = []
    for i, j in tiles:
        c = tiling.cells(i, j)
        out.append(Window(c.row0 - window.row0, c.row1 - window.row0, c.col0 - window.col0, c.col1 - window.col0))
    return out


def tower_keys(towers: Towers, window: Window) -> NDArray[np.str_]:
    """(T,): a name of each of a window's towers that other windows of the region give it too (its ground cell in
    the region, its carrier and its source rows), for a search carried from one window to another
    ([`bvlos.plan.carry`][bvlos.plan.carry])."""
    table = towers.table
    return np.array(
        [
            f"{r + window.row0},{c + window.col0},{carrier},{'|'.join(map(str, ids))}"
            for r, c, carrier, ids in zip(
                towers.row.tolist(), towers.col.tolist(), table["carrier_name"], table["source_ids"], strict=True
            )
        ],
        dtype=str,
    )


def _mission_settings(area: Area, mission: Mission) -> dict[str, Any]:
    """The area's settings and sources (by content) with ``mission`` as its only mission, its name and path aside."""
    return area_settings(replace(area, missions=(mission,)), ("name", "path", "sources.attribution"))


def _coarse_key(coarse: Area, mission: Mission) -> str:
    """The key under which the stage store remembers a mission's coarse route: the coarse area's settings and
    sources (by content) and the mission."""
    return stage_key("corridor", coarse=_mission_settings(coarse, mission))


def _remembered_line(store: StageCache | None, key: str) -> tuple[shapely.LineString, bool] | None:
    """A coarse route and whether the coarse grid found it, as stored under ``key``, or None."""
    entry = None if store is None else store.load("corridor", key)
    if entry is None:
        return None
    try:
        line = shapely.from_wkb(entry.index["value"]["line"])
        found = bool(entry.index["value"]["found"])
    except (KeyError, TypeError, shapely.errors.ShapelyError):
        return None
    return (line, found) if isinstance(line, shapely.LineString) else None


def _corridor_key(area: Area, mission: Mission, line: shapely.LineString, at: dt.datetime | None) -> str:
    """The key under which the stage store remembers a mission's final corridor: the region's settings and sources
    (by content), the mission, its coarse route and the departure time."""
    return stage_key("corridor", settings=_mission_settings(area, mission), line=shapely.to_wkb(line, hex=True), at=at)


def _remembered(
    store: StageCache | None, key: str | None, tiling: Tiling
) -> tuple[tuple[tuple[int, int], ...], float, int] | None:
    """The tiles, half-width and widenings a mission's corridor ended with when it was last planned with these
    inputs (a widened corridor is then planned once, not widened again), or None."""
    if store is None or key is None:
        return None
    entry = store.load("corridor", key)
    if entry is None:
        return None
    rows, cols = tiling.shape
    value = entry.index["value"]
    try:
        tiles = tuple((int(i), int(j)) for i, j in value["tiles"] if 0 <= i < rows and 0 <= j < cols)
        half, widened = float(value["corridor_m"]), int(value["widened"])
    except (KeyError, TypeError, ValueError):
        return None
    return (tiles, half, widened) if tiles else None


def _fine_area(area: Area, mission: Mission, tiling: Tiling, window: Window) -> Area:
    """The area of one mission's window: its grid, that mission alone, searched with A* (the stage cache keys it
    by the window's content; the outputs put it in a folder of its own)."""
    return replace(area, grid=tiling.window(window), missions=(mission,), search=replace(area.search, method="astar"))


@dataclass(frozen=True)
class _Region:
    """What every mission's fine plan of a region shares."""

    area: Area
    tiling: Tiling
    antennas: dict[tuple[float, float, str], float] | None
    store: StageCache | None
    progress: Progress | None
    at: dt.datetime | None


#: A mission's fine plan as a generator: it yields each search to run (a call without arguments, its results sent
#: back) and returns the plan.
_Mission = Generator[Callable[[], list[MissionResult]], list[MissionResult], _Planned]


def _plan_mission(
    region: _Region, mission: Mission, line: shapely.LineString, found: bool, max_memory_bytes: int | None
) -> _Mission:
    """One mission's fine plan (module docstring, steps 2-4), its corridor, plan and timings: a generator that yields
    each pass's search ([`search_missions`][bvlos.workflow.area_plan.search_missions]) for
    [`interleave_searches`][bvlos.workflow.corridor.interleave_searches] to run on a thread."""
    area, tiling, antennas, store, progress, at = (
        region.area, region.tiling, region.antennas, region.store, region.progress, region.at
    )  # fmt: skip
    timings: dict[str, float] = {}
    half = area.search.corridor_m
    t0 = time.perf_counter()
    settled = 0
    reused = True  # every pass's search reused from the store
    memory = _corridor_key(area, mission, line, at) if store is not None else None
    tiles, half, before = _remembered(store, memory, tiling) or (corridor_tiles(tiling, line, half), half, 0)
    carry = SearchCarry()  # each widened pass's A* starts where the last one stopped (bvlos.plan.carry)
    stages: PlanStages | None = None
    for widened in range(area.search.max_widenings + 1):
        t_pass = time.perf_counter()
        window = tiling.span(tiles)
        corridor = Corridor(mission, line, found, half, tiles, window)
        fine = _fine_area(area, mission, tiling, window)
        log.info(
            "mission '%s': corridor of %d tiles (%.0f m either side of the %s route), window %d × %d cells",
            mission.name, len(tiles), half, "coarse" if found else "straight", *window.shape,
        )  # fmt: skip
        stages = build_plan_stages(
            fine, progress=progress, max_memory_bytes=max_memory_bytes, cache=store, at=at,
            corridor=tiling.mask_of(tiles, window), antennas=antennas,
            pair_tiles=pair_windows(tiling, tiles, window),
        )  # fmt: skip
        stage_times = dict(stages.timings)
        carry.offset, carry.tower_keys = (window.row0, window.col0), tower_keys(stages.towers, window)
        searched = yield functools.partial(
            search_missions, stages, progress=progress, timings=stage_times, carry=carry
        )  # fmt: skip
        if carry.resumed:
            log.info("mission '%s': the search went on from the last corridor's", mission.name)
        timings.update({f"fine.{mission.name}.{widened}.{stage}": s for stage, s in stage_times.items()})
        timings[f"fine.{mission.name}.{widened}"] = time.perf_counter() - t_pass
        result = searched[0]  # widened on the searched cells; only the last pass's route is flown
        settled += result.search.settled if result.search is not None else 0
        reused = reused and result.search is not None and result.search.reused
        touching = None if result.route is None else edge_cells(tiling, corridor, result.route.cells)
        last = widened == area.search.max_widenings or len(tiles) == tiling.shape[0] * tiling.shape[1]
        if (touching is not None and not touching.any()) or last:
            break
        if touching is None:  # no route in the corridor: twice as wide everywhere
            half *= 2
            tiles = corridor_tiles(tiling, line, half)
            log.info("mission '%s': no route in the corridor; widened to %.0f m", mission.name, half)
        else:  # the route met the edge: wider there
            assert result.route is not None
            tiles = widened_tiles(tiling, corridor, result.route.cells[touching], WIDEN_REACH * half)
            if len(tiles) == len(corridor.tiles):  # nothing left to add
                break
            log.info(
                "mission '%s': the route touches the corridor's edge in %d cells; %d tiles added there",
                mission.name, int(touching.sum()), len(tiles) - len(corridor.tiles),
            )  # fmt: skip
        # free the last window's layers and pairs before the next one's are built (the carry keeps its search)
        stages = None
    carry.kept = None  # the last search's labels: not needed any more
    assert stages is not None  # the loop ends on a pass's search
    t_fly = time.perf_counter()
    fly_times: dict[str, float] = {}
    results = fly_searched(stages, searched, progress=progress, timings=fly_times)
    stage_times.update(fly_times)
    timings.update({f"fine.{mission.name}.{widened}.{stage}": s for stage, s in fly_times.items()})
    timings[f"fine.{mission.name}.{widened}"] += time.perf_counter() - t_fly
    widened += before
    if store is not None and memory is not None:
        store.put("corridor", memory, {"tiles": [list(t) for t in tiles], "corridor_m": half, "widened": widened})
    at_edge = 0 if touching is None else int(touching.sum())
    if at_edge:
        log.warning(
            "mission '%s': after %d widening(s) the route still comes within %d cells of its corridor's edge in %d "
            "cells: a wider corridor may hold a cheaper route; raise [search] max_widenings or corridor_m",
            mission.name, widened, EDGE_CELLS, at_edge,
        )  # fmt: skip
    report = SearchReport(
        "corridor", settled, corridor_m=half, widened=widened, window=fine.grid.bounds, tiles=tiles,
        edge_cells=at_edge, reused=reused,
    )  # fmt: skip
    results = [replace(r, search=report) for r in results]
    plan = assemble_plan(stages, results, timings=stage_times)
    timings[f"fine.{mission.name}"] = time.perf_counter() - t0
    return corridor, plan, timings


#: Missions a region plans at once by default: one mission's A* (serial) runs while the next one's stages are built;
#: each holds its window (about 6 GB cold for the 38 km mission of docs/region.md).
DEFAULT_THREADS = 2


def released_graph(graph: ImplicitGraph) -> ImplicitGraph:
    """``graph`` without its search tables: ``safeness``, the ``col_*`` tables and the rank blocks become empty arrays
    of their dtypes; ``towers`` (shared with the plan's layers part), ``moves``, ``n_cells`` and so ``n_vertices``
    stay. What a region keeps of a mission's graph once the mission is planned: its outputs read only the sizes, and
    the tables are about half of a finished plan's memory (0.9 of 1.7 GB for the 24 km ``m07`` of docs/region.md),
    which [`spill`][bvlos.workflow.spill.spill] would otherwise write to disk. It cannot be searched; build the
    window's graph again for that ([`build_area_search`][bvlos.workflow.missions.build_area_search])."""

    def empty(a: NDArray[Any]) -> NDArray[Any]:
        return np.empty(0, dtype=a.dtype)

    return replace(
        graph, safeness=empty(graph.safeness), col_indptr=empty(graph.col_indptr),
        col_tower=empty(graph.col_tower), col_pair_cube=empty(graph.col_pair_cube), col_w_up=empty(graph.col_w_up),
        col_w_move=empty(graph.col_w_move), col_free=empty(graph.col_free), col_moves=empty(graph.col_moves),
        rank_block=empty(graph.rank_block),
    )  # fmt: skip


def _serialized(progress: Progress | None) -> Progress | None:
    """``progress`` called by one thread at a time."""
    if progress is None:
        return None
    lock = threading.Lock()

    def report(stage: str, done: int, total: int) -> None:
        with lock:
            progress(stage, done, total)

    return report


def _run_inline(mission: _Mission) -> _Planned:
    """A mission's generator run to its end, each search it yields run on this thread."""
    try:
        job = next(mission)
        while True:
            job = mission.send(job())
    except StopIteration as end:
        return end.value


def interleave_searches(
    missions: list[_Mission],
    threads: int,
    finish: Callable[[_Planned], _Planned],
    order: Sequence[int] | None = None,
) -> list[_Planned]:
    """Run the missions' generators (``_plan_mission``), at most ``threads`` of them begun and not finished: their
    code (stage builds, flights) on this thread, each search they yield on a pool thread, so that one mission's
    search runs while another's stages are built. Each plan goes through ``finish`` (on this thread) as it ends;
    returns them in the missions' order.

    ``order``: the indices of the missions in the order they are begun (default, and with one thread: theirs). A
    region begins its longest missions first, so that the last to finish are short ones and no long search runs
    alone at the end.

    Only the searches leave this thread: Python's warning filters, which the stage builds and the libraries they
    call change, are one per process. The first error ends the region (the searches running are waited for).
    """
    if threads <= 1:  # one at a time, each search on this thread
        return [finish(_run_inline(mission)) for mission in missions]
    planned: list[_Planned | None] = [None] * len(missions)
    waiting = list(range(len(missions)) if order is None else order)[::-1]
    running: dict[Future[list[MissionResult]], int] = {}
    with ThreadPoolExecutor(threads, thread_name_prefix="bvlos-region-search") as pool:

        def advance(k: int, sent: list[MissionResult] | None) -> None:  # to its next search, or to its end
            try:
                job = missions[k].send(sent)  # type: ignore[arg-type]  # None starts a generator
            except StopIteration as end:
                planned[k] = finish(end.value)
                return
            running[pool.submit(job)] = k

        try:
            while waiting or running:
                while waiting and len(running) < threads:
                    advance(waiting.pop(), None)
                if running:
                    ready, _ = wait(running, return_when=FIRST_COMPLETED)
                    for future in ready:
                        advance(running.pop(future), future.result())
        except BaseException:
            for future in running:
                future.cancel()
            for mission in missions:
                mission.close()
            raise
    return [p for p in planned if p is not None]


def plan_region(
    area: Area | str | Path,
    *,
    progress: Progress | None = None,
    max_memory_bytes: int | None = None,
    cache: StageCache | str | Path | None = None,
    at: dt.datetime | None = None,
    threads: int | None = None,
) -> CorridorPlan:
    """Plan every mission of a region coarse to fine (module docstring).

    Parameters and errors as [`plan_area`][bvlos.workflow.area_plan.plan_area]'s (without ``deconflict`` and
    ``search``: this is the ``corridor`` search); the memory limit is checked on the region's grid as
    [`plan_area`][bvlos.workflow.area_plan.plan_area] checks it before anything is read (a box whose layers alone
    would not fit is refused), and on each mission's window and corridor, each of the ``threads`` windows planned at
    once given its share of the limit.

    ``threads``: the missions planned at once (default [`DEFAULT_THREADS`][bvlos.workflow.corridor.DEFAULT_THREADS],
    at most one per mission), as many coarse searches at once. Their stages are built on the calling thread, one
    after the other, and their searches run on threads of their own, so that one mission's search runs while the next
    one's stages are built ([`interleave_searches`][bvlos.workflow.corridor.interleave_searches]); the routes are
    those of one at a time.
    With more than one mission, each finished plan's large arrays are moved into memory maps of temporary files
    ([`bvlos.workflow.spill`][bvlos.workflow.spill]) while the others are planned.
    """
    if not isinstance(area, Area):
        area = read_area(area)
    if threads is not None and threads < 1:
        raise InputError(f"threads must be at least 1, not {threads}")
    # the region's own layers are never built, but a box whose layers would not fit is refused as plan_area does
    check_memory(area, estimate_memory(area), max_memory_bytes, "grid")
    timings: dict[str, float] = {}
    tiling = tiling_of(area)
    store = as_cache(cache)
    n_threads = max(1, min(threads or DEFAULT_THREADS, len(area.missions)))
    lines, inputs = coarse_routes(area, store, timings, n_threads)
    antennas, area = region_links(area, inputs)
    del inputs
    share = None if max_memory_bytes is None else max_memory_bytes // n_threads
    region = _Region(area, tiling, antennas, store, _serialized(progress), at)
    finished = 0

    def mission_done(planned: _Planned) -> _Planned:
        nonlocal finished
        corridor, plan, mission_timings = planned
        plan = replace(plan, planning=replace(plan.planning, search=released_graph(plan.planning.search)))
        if len(area.missions) > 1:  # kept for the outputs while the next windows are planned: on disk, mapped
            plan = spill(plan)
        finished += 1
        if region.progress is not None:
            region.progress("corridors", finished, len(area.missions))
        return corridor, plan, mission_timings

    missions = [
        _plan_mission(region, m, line, found, share) for m, (line, found) in zip(area.missions, lines, strict=True)
    ]
    longest_first = sorted(range(len(lines)), key=lambda k: -lines[k][0].length)  # the searches' cost, roughly
    done = interleave_searches(missions, n_threads, mission_done, longest_first)
    for _, _, mission_timings in done:
        timings.update(mission_timings)
    return CorridorPlan(
        area, tiling, tuple(c for c, _, _ in done), tuple(p for _, p, _ in done), timings, threads=n_threads
    )
