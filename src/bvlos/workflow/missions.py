"""Missions: their cells checked against the layers, the area's graph, and a route for each."""

from __future__ import annotations

import datetime as dt
import logging
import os
from collections.abc import Callable, Sequence
from concurrent.futures import ThreadPoolExecutor, as_completed
from dataclasses import dataclass, replace
from pathlib import Path

import numpy as np
import pandas as pd
import shapely

from bvlos.config.area import Area, Mission
from bvlos.config.parameters import PhysicalLink
from bvlos.config.tola import active_rules, rule_keys
from bvlos.errors import InputError, NoRouteError
from bvlos.grid import Grid
from bvlos.ingest.layers import Layers
from bvlos.ingest.towers import Towers
from bvlos.io.osmsites import read_osm_site_features
from bvlos.limits import available_memory
from bvlos.model.aerial import aerial_links
from bvlos.model.handover import handover_success
from bvlos.model.link import visible_links
from bvlos.model.strongest import cube_links
from bvlos.model.terrain_link import link_terrain
from bvlos.model.transmitters import Transmitters, transmitters_from_towers
from bvlos.model.viewshed import antenna_heights, building_statistics_from_obstacles
from bvlos.plan.carry import SearchCarry
from bvlos.plan.cubetowers import CubeTowers
from bvlos.plan.flight import Column, column_blockers, nearest_clear_cell
from bvlos.plan.graph import DependabilityGraph, build_graph
from bvlos.plan.moves import FlightRules
from bvlos.plan.results import MissionResult, SearchReport
from bvlos.plan.route import Route
from bvlos.plan.search import ImplicitGraph, build_implicit_graph, solve_implicit, solve_implicit_to_set
from bvlos.plan.sites import SITE_WINDOW_M, SiteFeatures, acceptable_cells
from bvlos.workflow.layers import cruise_ceiling_m, lowest_cruise_level
from bvlos.workflow.timing import (
    TimedSearch,
    TimedZoneSet,
    best_in_time,
    mission_departure,
    mission_time,
    search_in_time,
    takeoff_seconds,
    uses_astar,
    wait_candidates,
    zone_labels,
)

log = logging.getLogger(__name__)


@dataclass(frozen=True)
class MissionEnds:
    """A mission's start and goal cubes (x, y, z), and its take-off and landing columns (or None)."""

    mission: Mission
    start: tuple[int, int, int]
    goal: tuple[int, int, int]
    takeoff: Column | None = None
    landing: Column | None = None


def mission_cell(grid: Grid, point: tuple[float, float, float]) -> tuple[int, int, int]:
    """(x, y, z) of the cell of a (lon, lat, altitude) point; x, y may lie outside the box."""
    x, y = grid.from_lonlat(point[0], point[1])
    col, row = grid.cell_of(x, y)
    return int(col), int(row), int(grid.level_of(point[2]))


def _obstacle_problem(area: Area, layers: Layers, where: str, x: int, y: int, z: int) -> str:
    """Why the cube (x, y, z) of a mission end is blocked: the obstacle itself, or the clearance added to it."""
    grid, clearance = area.grid, area.clearance_m
    clear = layers.clear_obstacles if layers.clear_obstacles is not None else layers.obstacles
    height = float(clear[y, x])
    bottom = (z - 0.5) * grid.cell_size
    if clearance > 0 and height <= bottom:
        return (
            f"{where} is blocked at level {z} (cube bottom {bottom:g} m) by clearance_m = {clearance:g} m added to "
            f"the {height:.1f} m obstacle top there; clearance_m is the cause: lower it below {bottom - height:g} m "
            f"or raise the altitude"
        )
    within = " within the horizontal clearance" if height > layers.obstacles[y, x] else ""
    return f"{where} lies in an obstacle ({height:.1f} m tall{within}) at level {z}; raise its altitude"


def read_site_features(area: Area) -> SiteFeatures | None:
    """The OSM features near the mission ends that take off or land, for the site rules of ``[flight.tola_rules]``
    ([`bvlos.plan.sites`][bvlos.plan.sites]): a square of [`SITE_WINDOW_M`][bvlos.plan.sites.SITE_WINDOW_M] either
    side of each end, read from the buildings' OSM file. None when no rule applies (no take-off or landing, every
    rule off) or the area has no OSM file (logged: the sites are then not checked)."""
    flight, grid = area.flight, area.grid
    if not (flight.takeoff or flight.landing) or not active_rules(flight.tola_rules):
        return None
    source = area.sources.osm_source
    if not isinstance(source, Path):
        log.warning(
            "the take-off and landing site rules need an OSM file as sources.buildings (not %s): sites not checked",
            source or "a vector file",
        )
        return None
    windows, lonlat = [], []
    for mission in area.missions:
        for on, point in ((flight.takeoff, mission.start), (flight.landing, mission.goal)):
            if not on:
                continue
            x, y = (float(v) for v in grid.from_lonlat(point[0], point[1]))
            w = (x - SITE_WINDOW_M, y - SITE_WINDOW_M, x + SITE_WINDOW_M, y + SITE_WINDOW_M)
            lon, lat = grid.to_lonlat(np.array([w[0], w[2], w[0], w[2]]), np.array([w[1], w[1], w[3], w[3]]))
            windows.append(w)
            lonlat.append((float(lon.min()), float(lat.min()), float(lon.max()), float(lat.max())))
    if not windows:
        return None
    frame = read_osm_site_features(source, lonlat, rule_keys(flight.tola_rules))
    return SiteFeatures.from_frame(frame, grid, flight.tola_rules, tuple(windows))


@dataclass
class _Sites:
    """The site features of an area and, once asked for, its acceptable cells."""

    features: SiteFeatures | None
    _acceptable: np.ndarray | None = None

    def acceptable(self, area: Area) -> np.ndarray | None:
        if self.features is None:
            return None
        if self._acceptable is None:
            self._acceptable = acceptable_cells(self.features, area.grid)
        return self._acceptable


def building_roof(layers: Layers, grid: Grid, x: int, y: int) -> float:
    """The tallest building top standing in ground cell (x, y), metres (0 = none): the roof a drone may take off
    from or land on. Other obstacles (a wire, a tree, a canopy) are not roofs. Without the obstacle table, the
    obstacle layer's top."""
    table = layers.obstacle_table
    if table is None:
        return float(layers.obstacles[y, x])
    if not len(table):
        return 0.0
    # the rows of the buildings source (an obstacle row has its kind), standing on the ground (no floating part)
    is_building = table["kind"].isna().to_numpy().copy() if "kind" in table else np.ones(len(table), dtype=bool)
    if "min_height" in table:
        is_building &= ~(pd.to_numeric(table["min_height"], errors="coerce").to_numpy(dtype=float) > 0)
    x0, _, _, y1 = grid.bounds
    cell = shapely.box(x0 + x * grid.cell_size, y1 - (y + 1) * grid.cell_size, x0 + (x + 1) * grid.cell_size,
                       y1 - y * grid.cell_size)  # fmt: skip
    hits = table.geometry.values[is_building]
    heights = table["height"].to_numpy(dtype=float)[is_building]
    touching = shapely.intersects(hits, cell)
    return float(heights[touching].max()) if touching.any() else 0.0


def _column(
    area: Area,
    layers: Layers,
    where: str,
    end: str,
    cube: tuple[int, int, int],
    on_roof: bool,
    point: tuple[float, float],
    sites: _Sites,
) -> tuple[Column | None, str | None]:
    """The take-off / landing column of a mission end, or the problem with it: what stands in the column, and
    every site rule the end breaks (at the mission's point or at its cell's centre, where the column stands)."""
    grid, x, y, z = area.grid, *cube
    what = "take-off" if end == "start" else "landing"
    clear = layers.clear_obstacles if layers.clear_obstacles is not None else layers.obstacles
    roof = building_roof(layers, grid, x, y)
    if on_roof and roof <= 0:
        return None, f"{where}: {what} on the roof, but no building stands in its cell; set {end}_on_roof = false"
    surface = roof if on_roof else 0.0
    obstacle, zone = column_blockers(x, y, z, surface, clear, layers.nofly)
    breaches = []
    if sites.features is not None:
        px, py = (float(v) for v in grid.from_lonlat(point[0], point[1]))
        cx, cy = (float(v) for v in grid.centre_of(x, y))
        breaches = sites.features.breaches(np.array([[px, py], [cx, cy]]), on_roof=on_roof, surface_m=surface)
    if not obstacle and not zone and not breaches:
        return Column(x=x, y=y, surface_m=surface, level=z), None
    causes = []
    if obstacle:
        causes.append(
            f"the {what} column is not clear: an obstacle {obstacle:.1f} m tall stands within the "
            f"{area.flight.horizontal_clearance_m:g} m clearance"
        )
    elif zone:
        causes.append(f"the {what} column is not clear: a no-fly zone covers it")
    if breaches:
        causes.append(
            f"the {what} site breaks {len(breaches)} take-off and landing rule(s) ([flight.tola_rules]): "
            + ", ".join(map(str, breaches))
        )
    acceptable = sites.acceptable(area)
    near = nearest_clear_cell(x, y, z, clear, layers.nofly, acceptable)
    what_point = "clear point" if acceptable is None else "clear point that passes the site rules"
    if near is None:
        hint = (
            "no ground cell of the box has a clear column"
            if acceptable is None
            else f"no ground cell within about {SITE_WINDOW_M:g} m has a clear column and passes the site rules"
        )
    else:
        lon, lat = grid.to_lonlat(*grid.centre_of(*near))
        hint = f"the nearest {what_point} is [{float(lon):.6f}, {float(lat):.6f}]"
    roof_hint = "" if on_roof or roof <= 0 else f" (or use the {roof:.1f} m roof: {end}_on_roof = true)"
    return None, f"{where}: {'; '.join(causes)}; {hint}{roof_hint}"


def cruise_top(area: Area, layers: Layers, x: int, y: int) -> int:
    """The highest cruise level of ground cell (x, y) under the ceiling less its margin: ``layers.max_level``, over
    terrain lowered by the cell's relief (as [`ceiling_blocked`][bvlos.workflow.layers.ceiling_blocked]); h when the
    layers have no ``max_level``."""
    grid = area.grid
    top = grid.levels if layers.max_level is None else layers.max_level
    terrain = layers.terrain
    if terrain is not None and grid.contains(x, y):
        relief = float(terrain.high[y, x] - terrain.low[y, x])
        limit = cruise_ceiling_m(grid, area.flight.ceiling_margin_m) - relief
        top = min(top, int(np.floor(limit / grid.cell_size + 1e-9)))
    return top


def over_budget(layers: Layers, cell: tuple[int, int, int]) -> bool:
    """Whether the risk budget (not an obstacle or zone) blocks the cube (x, y, z): a mission end there has no
    route ([`bvlos.workflow.risk.assess_results`][bvlos.workflow.risk.assess_results] says why) rather than being bad
    input."""
    x, y, z = cell
    return layers.risk_blocked is not None and bool(layers.risk_blocked[z - 1, y, x])


def check_missions(area: Area, layers: Layers, sites: SiteFeatures | None = None) -> list[MissionEnds]:
    """Cells of every mission's ends, and their take-off and landing columns.

    from bvlos.plan.search import ImplicitGraph, build_implicit_graph, solve_implicit, solve_implicit_to_set
    from bvlos.plan.sites import SITE_WINDOW_M, SiteFeatures, acceptable_cells
    """
    grid, flight, problems, out = area.grid, area.flight, [], []
    state = _Sites(sites if sites is not None else read_site_features(area))
    for mission in area.missions:
        cubes, columns = [], []
        for label, point in (("start", mission.start), ("goal", mission.goal)):
            x, y, z = mission_cell(grid, point)
            z = max(min(z, cruise_top(area, layers, x, y)), layers.min_level)
            cubes.append((x, y, z))
            where = f"mission '{mission.name}' {label} {list(point)}"
            column = None
            if not grid.contains(x, y):
                problems.append(f"{where} lies outside the box")
            elif layers.nofly[z - 1, y, x]:
                problems.append(f"{where} lies in a no-fly zone at level {z}")
            elif not layers.free[z - 1, y, x] and not over_budget(layers, (x, y, z)):
                problems.append(_obstacle_problem(area, layers, where, x, y, z))
            elif (flight.takeoff and label == "start") or (flight.landing and label == "goal"):
                what = "takeoff" if label == "start" else "landing"
                on_roof = mission.start_on_roof if label == "start" else mission.goal_on_roof
                column, problem = _column(area, layers, where, label, (x, y, z), on_roof, (point[0], point[1]), state)
                if problem:
                    problems.append(
                        problem.replace(f"the {'start' if label == 'start' else 'goal'} column", f"the {what} column")
                    )
            columns.append(column)
        if cubes[0] == cubes[1]:
            problems.append(f"mission '{mission.name}': start and goal are the same cell {list(cubes[0])}")
        out.append(MissionEnds(mission, cubes[0], cubes[1], takeoff=columns[0], landing=columns[1]))
    if problems:
        raise InputError(f"{area.path}: " + "; ".join(problems))
    return out


def physical_model(area: Area, layers: Layers) -> PhysicalLink:
    """The area's physical link model, with the S-curve / ITU parameters fitted from its buildings when asked."""
    model, link = area.link.physical, area.link
    assert model is not None
    if link.fit_s_curve or link.fit_itu:
        stats = building_statistics_from_obstacles(layers.obstacles, area.grid.cell_size)
        log.info("building statistics: %s", stats)
        if link.fit_s_curve:
            model = replace(model, s_curve=stats.s_curve())
        if link.fit_itu:
            model = replace(model, itu_buildings=stats.itu_parameters())
    return model


def tower_antenna_heights(area: Area, obstacles: np.ndarray, towers: Towers) -> np.ndarray:
    """float64 (T,): each tower's antenna height above its ground, metres: the height its sources give
    (``height_m``), else its radio profile's, raised onto the roof of an obstacle in its ground cell
    ([`antenna_heights`][bvlos.model.viewshed.antenna_heights]; ``obstacles``: float (m, n) tops of the box, a tower
    outside it keeps its profile's height)."""
    return _antenna_heights(area, obstacles, towers, area_transmitters(area, towers))


def area_transmitters(area: Area, towers: Towers) -> Transmitters:
    """The transmitters of the towers under the area's radio settings
    ([`transmitters_from_towers`][bvlos.model.transmitters.transmitters_from_towers]), their profiles' antenna
    heights."""
    settings = area.link
    return transmitters_from_towers(
        towers.table, settings.profiles, preference=settings.preference, default=settings.default_radio
    )


def _antenna_heights(area: Area, obstacles: np.ndarray, towers: Towers, tx: Transmitters) -> np.ndarray:
    """[`tower_antenna_heights`][bvlos.workflow.missions.tower_antenna_heights] given the towers' transmitters."""
    heights = antenna_heights(obstacles, towers.col, towers.row, tx.antenna_height_m, area.link.rooftop_mast_m)
    if "height_m" in towers.table:  # a height the sources give is the antenna's: no rooftop rule
        given = towers.table["height_m"].to_numpy(dtype=float)
        heights = np.where(np.isfinite(given), given, heights)
    return np.asarray(heights, dtype=np.float64)


def build_area_pairs(area: Area, layers: Layers, towers: Towers) -> CubeTowers:
    """The (free cube, usable tower) pairs of the area under its link model, with L and P_HSR, grouped by cube.

    Paper preset: every tower of the visibility square
    ([`bvlos.model.link.visible_links`][bvlos.model.link.visible_links]). Physical model: the ``max_towers`` strongest
    usable towers of every cube, nearest first ([`bvlos.model.strongest.cube_links`][bvlos.model.strongest.cube_links];
    its float32 links widened to float64), over the terrain when the layers have one
    ([`bvlos.model.terrain_link`][bvlos.model.terrain_link]), with each pair's received power ``power_dbm`` (RSRP,
    dBm). 3GPP model (``model.scenario``): the candidates of
    [`bvlos.model.aerial.aerial_links`][bvlos.model.aerial.aerial_links], L = P(SINR ≥ threshold), and each pair's
    median SINR ``sinr_db``. The transmitters come from the towers' table
    ([`transmitters_from_towers`][bvlos.model.transmitters.transmitters_from_towers]: profile by radio, the sources'
    power, height, carrier, sectors and downtilt); a tower without a given height gets the rooftop rule
    ([`antenna_heights`][bvlos.model.viewshed.antenna_heights]). Tower ids are int32.
    """
    grid = area.grid
    if area.link.model == "paper":
        indptr, tower, link = visible_links(layers.free, towers.col, towers.row, grid.cell_size, area.environment)
        p_hsr = np.full(tower.size, area.handover.success, dtype=np.float64)
        return CubeTowers(shape3d=grid.shape3d, indptr=indptr, tower=tower, link=link, handover_success=p_hsr)
    model = physical_model(area, layers)
    tx = area_transmitters(area, towers)
    tx = tx.with_antenna_height(_antenna_heights(area, layers.obstacles, towers, tx))
    terrain = None if layers.terrain is None else link_terrain(layers.terrain, grid, towers.col, towers.row)
    sinr = None
    if model.scenario is not None:
        aerial = aerial_links(
            layers.free, towers.col, towers.row, tx, grid.cell_size, model, obstacles=layers.obstacles, terrain=terrain
        )
        links, sinr = aerial.links, aerial.sinr_db
    else:
        links = cube_links(
            layers.free, towers.col, towers.row, tx, grid.cell_size, model, obstacles=layers.obstacles,
            terrain=terrain,
        )  # fmt: skip
    log.debug(  # the counts are bvlos.model.strongest's INFO line; this one adds the threshold
        "physical link model: %s usable (cube, tower) pairs (received power ≥ %g dBm), %s link budgets evaluated",
        f"{links.n_pairs:,}", model.sensitivity_dbm, f"{links.evaluations:,}",
    )  # fmt: skip
    p_hsr = handover_success(links.power_dbm, model.sensitivity_dbm, area.handover)
    return CubeTowers(
        shape3d=grid.shape3d, indptr=links.indptr, tower=links.tower.astype(np.int32, copy=False),
        link=links.link.astype(np.float64), handover_success=p_hsr,
        sinr_db=None if sinr is None else sinr.astype(np.float32, copy=False),
        power_dbm=links.power_dbm.astype(np.float32, copy=False),
    )  # fmt: skip


def sinr_thresholds(area: Area, towers: Towers) -> np.ndarray:
    """float64 (T,): the SINR threshold of each tower, dB: ``[radio.<RADIO>] sinr_threshold_db`` of the radio type the
    link model gives it
    ([`transmitters_from_towers`][bvlos.model.transmitters.transmitters_from_towers]), the threshold its pairs' L is
    the probability of reaching."""
    return np.asarray(area_transmitters(area, towers).sinr_threshold_db, dtype=np.float64)


def build_area_graph(area: Area, layers: Layers, towers: Towers | CubeTowers) -> DependabilityGraph:
    """The explicit CSR dependability graph of the area (the reference for small boxes and tests;
    [`build_area_search`][bvlos.workflow.missions.build_area_search] is what
    [`bvlos.plan_area`][bvlos.workflow.area_plan.plan_area] searches, with equal routes)."""
    ct = towers if isinstance(towers, CubeTowers) else build_area_pairs(area, layers, towers)
    cube = np.repeat(np.arange(ct.indptr.size - 1, dtype=np.int64), np.diff(ct.indptr))
    return build_graph(
        ct.shape3d, cube, ct.tower.astype(np.int64), ct.link, 1.0 - layers.risk, handover_success=ct.handover_success,
        objective=area.objective, free=layers.free, rules=flight_rules(area), cell_size=area.grid.cell_size,
        ground=None if layers.terrain is None else layers.terrain.high,
    )  # fmt: skip


def build_area_search(area: Area, layers: Layers, towers: CubeTowers) -> ImplicitGraph:
    """The implicit dependability graph of the area: memory proportional to the pairs, not the edges."""
    return build_implicit_graph(
        towers, 1.0 - layers.risk, layers.free, objective=area.objective, rules=flight_rules(area),
        cell_size=area.grid.cell_size, ground=None if layers.terrain is None else layers.terrain.high,
    )  # fmt: skip


def flight_rules(area: Area) -> FlightRules:
    """The search rules of the area's ``[flight]`` and ``[objective]`` ([model §9][model-flight])."""
    o = area.objective
    return FlightRules(
        corner_cutting=area.flight.corner_cutting, distance_per_km=o.distance_per_km, climb_per_100m=o.climb_per_100m
    )


def _carried(carry: SearchCarry | None, n_starts: int, astar: bool) -> SearchCarry | None:
    """``carry`` where it applies: one start's A*."""
    return carry if n_starts == 1 and astar else None


def solve_missions(
    area: Area,
    search: ImplicitGraph,
    ends: list[MissionEnds],
    *,
    progress: Callable[[int], None] | None = None,
    workers: int | None = None,
    zones: TimedZoneSet | None = None,
    at: dt.datetime | None = None,
    ground: np.ndarray | None = None,
    carry: SearchCarry | None = None,
) -> list[MissionResult]:
    """Solve each checked mission on the area's implicit graph; missions that share a start cube share
    one search (it stops once all their goals are settled). The cell paths;
    [`bvlos.workflow.flight`][bvlos.workflow.flight] flies them. ``progress(done)``, when given, is called after each
    search with the missions solved so far.

    The searches of different starts run in ``workers`` threads at once (the compiled searches
    release the GIL), by default as many as the machine has cores, fewer when their buffers
    ([`search_bytes`][bvlos.workflow.missions.search_bytes] each) would not fit in half the available memory. The
    results do not depend on the number of threads.

    With timed ``zones`` ([`bvlos.workflow.timing`][bvlos.workflow.timing]) each mission is searched alone for its
    departure (``at`` for all, else its own; ``ground``: the levels' ground over terrain, for the flight times).

    ``carry``: one mission's A* carried over from its search on a smaller graph ([`bvlos.plan.carry`][bvlos.plan.carry],
    a widened corridor); used when the missions have one start and A* searches without timed zones.
    """
    grid = area.grid
    columns = [landing_goals(area, search, e) for e in ends]
    results: list[MissionResult | None] = [None] * len(ends)
    if zones is not None:
        for i, e in enumerate(ends):
            results[i] = _solve_in_time(area, search, e, columns[i], zones, at, ground)
            if progress is not None:
                progress(i + 1)
        return [r for r in results if r is not None]
    groups = [
        (int(grid.flat_index(*ends[idx[0]].start)), idx, [g for i in idx for g in columns[i]])
        for idx in group_by_start(grid, ends)
    ]

    astar = uses_astar(area)
    method = "astar" if astar else "dijkstra"
    carry = _carried(carry, len(groups), astar)

    def run(start: int, goals: list[int], idx: list[int]) -> tuple[list[Route | None], str, int]:
        stats: dict[str, int] = {}
        try:
            if len(idx) == 1 and len(goals) > 1:  # one mission to a landing column: to the set
                found = solve_implicit_to_set(search, start, goals, astar=astar, stats=stats, carry=carry)
                routes: list[Route | None] = [None] * len(goals)
                if found is not None:
                    routes[found[0]] = found[1]
                return routes, "", stats.get("settled", 0)
            return (
                solve_implicit(search, start, goals, unreachable="none", astar=astar, stats=stats, carry=carry),
                "",
                stats.get("settled", 0),
            )
        except NoRouteError as exc:
            return [None] * len(goals), str(exc), stats.get("settled", 0)

    def record(idx: list[int], goals: list[int], routes: list[Route | None], why: str, settled: int) -> None:
        k = 0
        report = SearchReport(method, settled)
        for i in idx:
            e, mine = ends[i], columns[i]
            found = [(r.weighted_cost, -g, g, r) for g, r in zip(mine, routes[k : k + len(mine)], strict=True) if r]
            k += len(mine)
            if found:
                _, _, goal, route = min(found, key=lambda f: f[:3])  # the cheapest; on a tie the highest level
                n, m = grid.width, grid.height
                cube = (int(goal % n), int(goal // n % m), int(goal // (m * n) + 1))
                results[i] = MissionResult(e.mission, e.start, cube, route=route, search=report)
                continue
            reason = why or (
                "no tower is visible from the goal cell"
                if all(search.cell_vertex(g) is None for g in mine)
                else "no path of free cells with tower coverage joins the start and the goal"
            )
            results[i] = MissionResult(e.mission, e.start, e.goal, reason=reason, search=report)
        if progress is not None:
            progress(sum(r is not None for r in results))

    threads = search_threads(search, len(groups), workers)
    if threads <= 1:
        for start, idx, goals in groups:
            record(idx, goals, *run(start, goals, idx))
    else:
        log.info("%d searches, %d at a time", len(groups), threads)
        with ThreadPoolExecutor(max_workers=threads, thread_name_prefix="bvlos-search") as pool:
            futures = {pool.submit(run, start, goals, idx): (idx, goals) for start, idx, goals in groups}
            for future in as_completed(futures):
                idx, goals = futures[future]
                record(idx, goals, *future.result())
    return with_departures(area, [r for r in results if r is not None], at)


def with_departures(area: Area, results: list[MissionResult], at: dt.datetime | None) -> list[MissionResult]:
    """The results of an area without timed zones with their departure (``at`` for all, else each mission's own)
    when they have one."""
    if at is None and all(r.mission.departure is None for r in results):
        return results
    return [replace(r, time=mission_time(area, None, mission_departure(r.mission, at))) for r in results]


def _solve_in_time(
    area: Area,
    search: ImplicitGraph,
    ends: MissionEnds,
    goals: list[int],
    zones: TimedZoneSet,
    at: dt.datetime | None,
    ground: np.ndarray | None,
) -> MissionResult:
    """One mission searched for its departure against the timed zones, each ground wait tried
    ([`bvlos.workflow.timing`][bvlos.workflow.timing])."""
    grid, name = area.grid, ends.mission.name
    departure = mission_departure(ends.mission, at)
    start = int(grid.flat_index(*ends.start))
    t0 = takeoff_seconds(area, ends.takeoff, ends.start)
    searches = []
    for wait in wait_candidates(area, zones, departure):
        time = mission_time(area, zones, departure, wait)
        try:
            searches.append(search_in_time(area, search, start, goals, zones, time, start_time_s=t0, ground=ground))
        except NoRouteError as exc:
            searches.append(TimedSearch(None, -1, time))
            log.debug("mission '%s' (wait %.0f s): %s", name, wait, exc)
    best = best_in_time(searches)
    time = best.time
    report = SearchReport("astar" if uses_astar(area) else "dijkstra", sum(t.settled for t in searches))
    labels = zone_labels(zones.zones)
    if time.always:
        log.info("mission '%s': %s active over its whole flight window, blocked like permanent zones", name,
                 ", ".join(labels[i] for i in time.always))  # fmt: skip
    if best.refused:
        log.info(
            "mission '%s': the time-aware search refused %s move(s) into zones active at the drone's time (%s); the "
            "route never enters them, but may not be the cheapest for this departure (a dearer partial path that "
            "arrives at another time is not kept: bvlos.plan.timed)",
            name, f"{best.refused:,}", ", ".join(labels[i] for i in time.switching),
        )  # fmt: skip
    if time.wait_s > 0:
        log.info("mission '%s': holds %.0f s on the ground at its start for a timed zone to close", name, time.wait_s)
    if best.route is None:
        active = [labels[i] for i in (*time.always, *time.switching)]
        reason = "no path of free cells with tower coverage joins the start and the goal" + (
            f" while the timed zones {', '.join(active)} are active" if active else ""
        )
        return MissionResult(ends.mission, ends.start, ends.goal, reason=reason, time=time, search=report)
    x, y, z = (int(v) for v in grid.unravel(best.goal))
    return MissionResult(
        ends.mission, ends.start, (x, y, z), route=best.route, time=time, refused_moves=best.refused, search=report
    )


def landing_goals(area: Area, search: ImplicitGraph, ends: MissionEnds) -> list[int]:
    """The flat cube indices a mission's search may end in. With a landing column
    ([model §9][model-flight]) the goal altitude is a maximum: every cruise level of the goal cell from the lowest
    (``min_altitude_m``) up to the goal's (the column below it is clear up to there), highest first, that sees a
    tower and is not the start; otherwise the goal cube alone."""
    grid, (x, y, z) = area.grid, ends.goal
    if ends.landing is None:
        return [int(grid.flat_index(x, y, z))]
    start = int(grid.flat_index(*ends.start))
    low = lowest_cruise_level(grid, area.flight.min_altitude_m)
    column = [int(grid.flat_index(x, y, level)) for level in range(z, min(low, z) - 1, -1)]
    column = [f for f in column if f != start and search.cell_vertex(f) is not None]
    return column or [int(grid.flat_index(x, y, z))]


def group_by_start(grid: Grid, ends: Sequence[MissionEnds]) -> list[list[int]]:
    """Indices of the missions that share a start cube (one search each), one list per distinct start, in the
    order of their first mission."""
    groups: dict[int, list[int]] = {}
    for i, e in enumerate(ends):
        groups.setdefault(int(grid.flat_index(*e.start)), []).append(i)
    return list(groups.values())


def search_bytes(search: ImplicitGraph) -> int:
    """Bytes one search may write at most: an int64 distance label and an int32 predecessor per vertex, both ways
    (a search reaching a small part of the box writes about that part: [`bvlos.plan.labels`][bvlos.plan.labels])."""
    return 2 * 12 * (search.n_cubes + search.n_pairs)


def search_threads(search: ImplicitGraph, searches: int, workers: int | None = None) -> int:
    """How many searches to run at once: ``workers`` (default: the cores), at most ``searches``, and no
    more than fit in half the available memory
    ([`bvlos.limits.available_memory`][bvlos.limits.available_memory])."""
    if workers is not None and workers < 1:
        raise ValueError(f"workers must be at least 1, not {workers}")
    want = min(workers or os.cpu_count() or 1, searches)
    free = available_memory()
    if want > 1 and free is not None:
        want = max(1, min(want, int(0.5 * free // max(search_bytes(search), 1))))
    return want
