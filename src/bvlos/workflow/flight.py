"""Fly each route: the flown line (smoothed or not, with take-off and landing) and its verification
against the original vector inputs ([model §9][model-flight]).

Under the paper preset the flown line is the cell path itself (every cell centre), with no take-off
or landing; it is still verified, with the paper's clearances. A route whose flown line fails is
kept with ``status = "rejected"`` and the violations; it gets no ground-control plan.

The plan of an ``ok`` route flies what the route does not have: under the paper preset the climb from the ground at
the start and the descent to the ground at the goal ([`uploaded_line`][bvlos.workflow.flight.uploaded_line]). Those
legs are checked too ([`plan_violations`][bvlos.workflow.flight.plan_violations]); what they hit is reported
(``MissionResult.plan_violations``, a warning per mission) but leaves the route's status alone.
"""

from __future__ import annotations

import logging
from collections.abc import Callable, Sequence
from dataclasses import replace
from typing import Protocol

import geopandas as gpd
import numpy as np
import pandas as pd
import shapely
from numpy.typing import ArrayLike, NDArray

from bvlos.config.area import Area
from bvlos.grid import Grid
from bvlos.ingest.layers import Layers
from bvlos.ingest.nofly import levels_blocked
from bvlos.ingest.terrain import Terrain
from bvlos.ingest.timedzones import timed_mask
from bvlos.plan.cubetowers import CubeTowers
from bvlos.plan.flight import CRUISE, LANDING, TAKEOFF, Column, FlownLine, flown_line, over_terrain, with_ground_ends
from bvlos.plan.graph import DependabilityGraph
from bvlos.plan.legs import SINR_FIGURES, cube_profile, profile_sinr
from bvlos.plan.results import MissionResult
from bvlos.plan.smoothing import LineCost, cell_centres, flyable, leg_valid, line_cost, smooth_path, turning_points
from bvlos.plan.terrainline import SAMPLES_PER_CELL, follow_terrain, touched_cubes
from bvlos.plan.timing import TimedZones, ZonePass, check_timed_zones, dense_times, merge_passes
from bvlos.plan.verify import TOLERANCE_M, Violation, Volumes, build_volumes, terrain_violations, verify_line
from bvlos.workflow.inputs import Inputs
from bvlos.workflow.layers import GUESSED_SHARE_WARNING, cruise_ceiling_m, guessed_share
from bvlos.workflow.missions import MissionEnds
from bvlos.workflow.timing import TimedZoneSet, mission_free

log = logging.getLogger(__name__)


def cube_towers_of(graph: DependabilityGraph) -> CubeTowers:
    """The towers each cube of the graph sees, with their links and P_HSR."""
    return CubeTowers.from_pairs(
        graph.shape3d, graph.cells[graph.pair_cell_vertex], graph.pair_tower, graph.link, graph.handover_success
    )


def verification_volumes(
    area: Area,
    inputs: Inputs,
    layers: Layers,
    *,
    amsl: bool = False,
    obstacles: bool = True,
    timed: bool | None = None,
) -> Volumes:
    """The obstacle and zone volumes the flown lines are checked against, with the area's clearances;
    ``obstacles=False``: the zones alone. ``timed``: None, every zone (each then blocks always); False, the permanent
    ones; True, the timed zones alone (no obstacles), row i timed zone i of
    [`timed_zones`][bvlos.ingest.timedzones.timed_zones], to check at the line's times.

    ``amsl`` (over terrain): the obstacles alone, their tops and floors in metres AMSL (each standing on the ground
    of [`bvlos.workflow.layers.footprint_bases`][bvlos.workflow.layers.footprint_bases]), for the line in AMSL."""
    zones = inputs.zones
    if zones is not None and len(zones):
        if timed is not None:
            zones = zones[timed_mask(zones) == timed].reset_index(drop=True)
        zones = zones[zones.geometry.notna() & ~zones.geometry.is_empty]
    obstacles = obstacles and not timed
    table = layers.obstacle_table
    if table is None or not obstacles:
        table = gpd.GeoDataFrame({"height": np.zeros(0)}, geometry=[], crs=area.grid.crs)
    if amsl:
        zones = None
        if len(table) and "base_amsl_m" in table:
            base = table["base_amsl_m"].to_numpy(dtype=float)
            table = table.assign(height=table["height"].to_numpy(dtype=float) + base)
            if "min_height" in table:
                floor = pd.to_numeric(table["min_height"], errors="coerce").to_numpy(dtype=float)
                table = table.assign(min_height=np.where(floor > 0, floor + base, np.nan))
    return build_volumes(
        table, zones, crs=area.grid.crs, horizontal_clearance_m=area.flight.horizontal_clearance_m,
        clearance_m=area.clearance_m, zone_buffer_m=area.flight.zone_buffer_m,
    )  # fmt: skip


def _above_terrain(
    line: Flown, grid: Grid, terrain: Terrain
) -> tuple[NDArray[np.float64], NDArray[np.int64], NDArray[np.int64], NDArray[np.float64]]:
    """A line over terrain above the DEM surface as flown: every cruise leg cut at
    [`bvlos.plan.terrainline.SAMPLES_PER_CELL`][bvlos.plan.terrainline.SAMPLES_PER_CELL] points per cell of run, each
    point's altitude the AMSL line's minus the terrain under it. Returns the points (k', 3), the kind of each leg
    (k'-1,), the leg of ``line`` each comes from (k'-1,) and the ground under each point (k',), metres AMSL."""
    assert line.amsl is not None and line.ground_amsl is not None
    p, amsl = line.points, line.amsl
    pts, kinds, owner = [np.array([[p[0, 0], p[0, 1], amsl[0] - line.ground_amsl[0]]])], [], []
    bases = [line.ground_amsl[:1]]
    for i, kind in enumerate(line.leg_kind):
        a, b = p[i], p[i + 1]
        run = float(np.hypot(*(b[:2] - a[:2]))) / grid.cell_size
        pieces = max(1, int(np.ceil(run * SAMPLES_PER_CELL))) if kind == CRUISE else 1
        t = np.linspace(0.0, 1.0, pieces + 1)[1:]
        xy = a[None, :2] + t[:, None] * (b[None, :2] - a[None, :2])
        alt = amsl[i] + t * (amsl[i + 1] - amsl[i])
        base = terrain.ground_at(xy[:, 0], xy[:, 1], grid.crs) if kind == CRUISE else line.ground_amsl[i + 1 : i + 2]
        pts.append(np.column_stack([xy, alt - base]))
        bases.append(np.broadcast_to(base, (pieces,)))
        kinds += [kind] * pieces
        owner += [i] * pieces
    return np.vstack(pts), np.array(kinds, dtype=np.int64), np.array(owner, dtype=np.int64), np.concatenate(bases)


def _coverage_over_terrain(
    mission: str, line: Flown, grid: Grid, ground: NDArray[np.float64], covered: Callable[..., NDArray[np.bool_]]
) -> list[Violation]:
    """Coverage of the line as flown over terrain: points every ℓ/4 of every leg (AMSL straight), each in the cube of
    its column at its altitude above that column's ground (``ground``, (m, n)); one violation per leg with
    uncovered points, by their length."""
    assert line.amsl is not None
    p, amsl = line.points, line.amsl
    out = []
    for i in range(len(p) - 1):
        length = float(np.hypot(np.hypot(*(p[i + 1, :2] - p[i, :2])), amsl[i + 1] - amsl[i]))
        k = max(1, int(np.ceil(length / (grid.cell_size / 4))))
        t = np.linspace(0.0, 1.0, k + 1)
        xy = p[i, :2][None] + t[:, None] * (p[i + 1, :2] - p[i, :2])[None]
        col, row = grid.cell_of(xy[:, 0], xy[:, 1])
        base = ground[np.clip(row, 0, grid.height - 1), np.clip(col, 0, grid.width - 1)]
        if line.leg_kind[i] != CRUISE:  # the take-off and landing columns are measured as the line has them
            base = np.interp(t, [0, 1], line.ground_amsl[i : i + 2]) if line.ground_amsl is not None else base
        ok = np.asarray(covered(np.column_stack([xy, amsl[i] + t * (amsl[i + 1] - amsl[i]) - base])), dtype=bool)
        if not ok.all():
            first = int(np.flatnonzero(~ok)[0])
            x, y = float(xy[first, 0]), float(xy[first, 1])
            lon, lat = grid.to_lonlat(x, y)
            out.append(Violation(
                mission=mission, leg=i, what="coverage", detail="leaves the towers' coverage",
                by_how_much=float((~ok).sum()) * length / k, how="uncovered", x=x, y=y,
                altitude_m=float(amsl[i] + t[first] * (amsl[i + 1] - amsl[i])), lon=float(lon), lat=float(lat),
            ))  # fmt: skip
    return out


def _over_terrain_violations(
    mission: str, line: Flown, amsl_volumes: Volumes | None, terrain: Terrain, area: Area, tolerance_m: float
) -> list[Violation]:
    """The obstacles in AMSL and the terrain under every cruise leg, sampled at the DEM's resolution."""
    assert line.amsl is not None and amsl_volumes is not None
    kinds = line.leg_kind
    pts = np.column_stack([line.points[:, :2], line.amsl])
    grid = area.grid
    found = verify_line(
        mission, pts, amsl_volumes,
        takeoff_legs=tuple(np.flatnonzero(kinds == TAKEOFF).tolist()),
        landing_legs=tuple(np.flatnonzero(kinds == LANDING).tolist()), tolerance_m=tolerance_m,
    )  # fmt: skip
    step = min(grid.cell_size / 4, terrain.resolution_m / 2)
    found += terrain_violations(
        mission, pts, lambda x, y: terrain.ground_at(x, y, grid.crs), np.flatnonzero(kinds == CRUISE),
        clearance_m=area.flight.min_altitude_m, sample_m=step, crs=grid.crs, tolerance_m=tolerance_m,
    )  # fmt: skip
    return found


def coverage_test(
    grid: Grid, towers: CubeTowers, columns: list[Column | None], *, nudge: float = 1e-7
) -> Callable[[NDArray[np.float64]], NDArray[np.bool_]]:
    """``covered(points)`` for verification: the cube of each point sees a tower; the take-off and
    landing columns (below their cruise level) are exempt. A point within ``nudge`` (cube units, on
    each axis) of a covered cube counts as covered."""
    covered = towers.covered()
    h, m, n = grid.shape3d

    ell, (xmin, _, _, ymax) = grid.cell_size, grid.bounds
    nudges = np.array([[dx, dy, dz] for dx in (-1, 1) for dy in (-1, 1) for dz in (-1, 1)], dtype=float) * nudge

    def test(points: NDArray[np.float64]) -> NDArray[np.bool_]:
        p = np.asarray(points, dtype=float)
        u = np.column_stack([(p[:, 0] - xmin) / ell, (ymax - p[:, 1]) / ell, p[:, 2] / ell + 0.5])
        ok = np.zeros(len(p), dtype=bool)
        # a point on a cube's face, edge or corner is covered when any cube it touches is
        for d in nudges:
            col, row, z = np.floor(u + d).astype(np.int64).T
            inside = (col >= 0) & (col < n) & (row >= 0) & (row < m) & (z >= 1) & (z <= h)
            ok[inside] |= covered[z[inside] - 1, row[inside], col[inside]]
            for c in columns:
                if c is not None:
                    ok |= (col == c.x) & (row == c.y) & (z <= c.level)
        return ok

    return test


def fly_route(area: Area, layers: Layers, towers: CubeTowers, result: MissionResult, ends: MissionEnds) -> FlownLine:
    """The flown line of a routed mission; over terrain its legs straight in AMSL
    ([`bvlos.plan.terrainline`][bvlos.plan.terrainline]) and its altitudes measured from the ground
    ([`bvlos.plan.flight.over_terrain`][bvlos.plan.flight.over_terrain])."""
    assert result.route is not None
    flight, objective = area.flight, area.objective
    cells = result.route.cells
    safeness = 1.0 - layers.risk
    if flight.smoothing:
        # string pulling spends half the tolerance, so that merging short legs has room left
        smoothed = smooth_path(
            cells, towers, safeness, layers.free, objective, smoothing_tolerance=flight.smoothing_tolerance / 2
        )
        budget = (1.0 + flight.smoothing_tolerance) * smoothed.cell_path.weighted_cost * (1 + 1e-9)
        waypoints, cost = merge_short_legs(
            smoothed.waypoints, smoothed.flown, flyable(layers.free, towers), budget,
            lambda wp: line_cost(wp, towers, safeness, objective),
        )  # fmt: skip
    else:
        keep = turning_points(cells) if flight.operational else np.arange(len(cells))
        waypoints = cell_centres(cells[keep])
        cost = line_cost(waypoints, towers, safeness, objective)
    terrain, grid = layers.terrain, area.grid
    if terrain is None:
        return flown_line(waypoints, cost, grid, takeoff=ends.takeoff, landing=ends.landing)
    min_w = flight.min_altitude_m / grid.cell_size
    followed = follow_terrain(waypoints, cells, terrain.high, flyable(layers.free, towers), grid.cell_size, min_w)
    # scored along the cubes the AMSL legs fly through, with their lengths as flown (the legs' and the score's agree)
    touched = touched_cubes(followed, terrain.high, grid.cell_size)
    waypoints, cost = followed, line_cost(followed, towers, safeness, objective, touched=touched)
    line = flown_line(waypoints, cost, grid, takeoff=ends.takeoff, landing=ends.landing)
    start, goal = line.points[0], line.points[-1]
    ground = terrain.ground_at([start[0], goal[0]], [start[1], goal[1]], grid.crs)
    return over_terrain(line, terrain.high, grid, float(ground[0]), float(ground[1]))


#: Cruise legs shorter than this many cells are merged into their neighbours where the line allows it.
MIN_LEG_CELLS = 2.0


def merge_short_legs(
    waypoints: NDArray[np.float64],
    cost: LineCost,
    allowed: NDArray[np.bool_],
    budget: float,
    score: Callable[[NDArray[np.float64]], LineCost],
) -> tuple[NDArray[np.float64], LineCost]:
    """Drop waypoints next to a leg shorter than [`MIN_LEG_CELLS`][bvlos.workflow.flight.MIN_LEG_CELLS] cells while the
    leg that replaces the two is valid (every cube it touches ``allowed``) and the line still scores at most ``budget``.

    Waypoints are in cube units (float (j, 3)); the shortest legs are tried first.
    """
    wp = np.asarray(waypoints, dtype=float)
    while len(wp) > 2:
        legs = np.linalg.norm(np.diff(wp, axis=0), axis=1)
        short = np.minimum(legs[:-1], legs[1:])  # the shorter leg beside each interior waypoint
        for i in np.argsort(short, kind="stable") + 1:
            if short[i - 1] >= MIN_LEG_CELLS:
                return wp, cost
            if leg_valid(wp[i - 1], wp[i + 1], allowed):
                candidate = np.delete(wp, i, axis=0)
                c = score(candidate)
                if c.weighted_cost <= budget:
                    wp, cost = candidate, c
                    break
        else:
            return wp, cost
    return wp, cost


class Flown(Protocol):
    """A flown line as [`check_flight`][bvlos.workflow.flight.check_flight] reads it
    ([`bvlos.plan.flight.FlownLine`][bvlos.plan.flight.FlownLine] is one, and so is a line read from a file)."""

    @property
    def points(self) -> NDArray[np.float64]: ...
    @property
    def leg_kind(self) -> NDArray[np.int64]: ...
    @property
    def ground_amsl(self) -> NDArray[np.float64] | None: ...
    @property
    def amsl(self) -> NDArray[np.float64] | None: ...


def flight_volumes(area: Area, inputs: Inputs, layers: Layers) -> tuple[Volumes, Volumes | None]:
    """The volumes [`check_flight`][bvlos.workflow.flight.check_flight] takes: over flat ground the obstacles and
    zones, and None; over terrain the zones (checked above the ground) and the obstacles in AMSL."""
    if layers.terrain is None:
        return verification_volumes(area, inputs, layers), None
    return (
        verification_volumes(area, inputs, layers, obstacles=False),
        verification_volumes(area, inputs, layers, amsl=True),
    )


def fence_shapes(volumes: Volumes, grid: Grid) -> tuple[NDArray[np.object_], list[str]]:
    """The zone shapes of ``volumes`` (as read, unbuffered) that block every level of the grid, the ones the
    geofence covers ([`bvlos.ingest.nofly.every_level_mask`][bvlos.ingest.nofly.every_level_mask]'s rule), and their
    labels."""
    lower, upper = np.nan_to_num(volumes.lower, nan=-np.inf), np.nan_to_num(volumes.upper, nan=np.inf)
    idx = [i for i in range(len(volumes.zones)) if levels_blocked(float(lower[i]), float(upper[i]), grid).all()]
    return volumes.zones[idx], [str(volumes.zone_labels[i]) for i in idx]


def check_flight(
    area: Area,
    layers: Layers,
    towers: CubeTowers,
    volumes: tuple[Volumes, Volumes | None],
    mission: str,
    line: Flown,
    columns: list[Column | None],
    flight_time_min: float,
    *,
    tolerance_m: float = TOLERANCE_M,
    nudge: float = 1e-7,
    times_s: ArrayLike | None = None,
    timed: TimedZones | None = None,
    time_buffer_s: float = 0.0,
    passes: list[ZonePass] | None = None,
) -> list[Violation]:
    """Every violation of a flown line: [`bvlos.plan.verify.verify_line`][bvlos.plan.verify.verify_line] over flat
    ground (under the operational preset with the geofence's zones of
    [`fence_shapes`][bvlos.workflow.flight.fence_shapes] kept at the drone's braking distance, and the ceiling less
    ``ceiling_margin_m``); over terrain (``layers.terrain``, the line with its ground) the obstacles in AMSL, the zones
    and the ceiling on the line above the DEM surface as flown, the coverage cube by cube along the AMSL legs and the
    DEM under every cruise leg ([`bvlos.plan.verify.terrain_violations`][bvlos.plan.verify.terrain_violations]).

    ``volumes``: from [`flight_volumes`][bvlos.workflow.flight.flight_volumes]; ``columns``: the take-off and landing
    columns (exempt from coverage); ``nudge``: as [`coverage_test`][bvlos.workflow.flight.coverage_test]'s.

    ``timed`` (with ``times_s``, float64 (k,): the time of each point of ``line``, seconds from the departure): the
    timed zones, checked at the line's times with ``time_buffer_s``
    ([`check_timed_zones`][bvlos.plan.timing.check_timed_zones]; over terrain on the line above the DEM surface, each
    point's time linear along its leg); they must not be in ``volumes`` too (there they block always). The crossings
    of inactive zones are appended to ``passes`` when it is given, one per leg of ``line`` and zone."""
    terrain, grid, flight, drone = layers.terrain, area.grid, area.flight, area.drone
    zone_volumes, amsl_volumes = volumes
    if terrain is not None and line.amsl is None:
        raise ValueError(f"mission '{mission}': a line over terrain needs its ground (ground_amsl)")
    points, kinds, owner, dense_ground = (
        (line.points, line.leg_kind, None, None) if terrain is None else _above_terrain(line, grid, terrain)
    )
    covered = coverage_test(grid, towers, columns, nudge=nudge)
    fence, fence_labels = fence_shapes(zone_volumes, grid) if flight.operational else (np.empty(0, object), [])
    violations = verify_line(
        mission, points, zone_volumes, fence=fence, fence_labels=fence_labels,
        braking_distance_m=area.aircraft.braking_distance_m if flight.operational else 0.0,
        takeoff_legs=tuple(np.flatnonzero(kinds == TAKEOFF).tolist()),
        landing_legs=tuple(np.flatnonzero(kinds == LANDING).tolist()),
        min_altitude_m=flight.min_altitude_m if flight.min_altitude_m > 0 and terrain is None else None,
        ceiling_m=cruise_ceiling_m(grid, flight.ceiling_margin_m),
        flight_time_min=flight_time_min, endurance_min=drone.endurance_min,
        covered=covered if terrain is None else None,
        sample_m=grid.cell_size / 4, tolerance_m=tolerance_m, ground_amsl=dense_ground,
    )  # fmt: skip
    if timed is not None:
        if times_s is None:
            raise ValueError(f"mission '{mission}': the timed zones need the line's times (times_s)")
        dense_t = times_s if owner is None else dense_times(line.points, times_s, points, owner)
        found, crossed = check_timed_zones(
            mission, points, dense_t, timed, buffer_s=time_buffer_s, ground_amsl=dense_ground, tolerance_m=tolerance_m
        )
        violations += found
        if passes is not None:
            passes += crossed if owner is None else merge_passes(crossed, owner)
    if owner is not None:
        violations = [v if v.leg is None else replace(v, leg=int(owner[v.leg])) for v in violations]
    if terrain is not None:
        violations += _over_terrain_violations(mission, line, amsl_volumes, terrain, area, tolerance_m)
        violations += _coverage_over_terrain(mission, line, grid, terrain.high, covered)
    return violations


def uploaded_line(area: Area, layers: Layers, line: FlownLine) -> FlownLine:
    """The line the exported plan of ``line`` flies: [`with_ground_ends`][bvlos.plan.flight.with_ground_ends] with a
    landing when ``[flight] end = "land"``, over terrain from and to the DEM's ground at the first and last point."""
    ground: list[float | None] = [None, None]
    terrain = layers.terrain
    if terrain is not None and line.ground_amsl is not None:
        ends = line.points[[0, -1]]
        ground = [float(g) for g in terrain.ground_at(ends[:, 0], ends[:, 1], area.grid.crs)]
    return with_ground_ends(
        line, land=area.flight.end == "land", takeoff_ground_amsl=ground[0], landing_ground_amsl=ground[1]
    )


#: How the violations of the legs a plan adds to its route ([`uploaded_line`][bvlos.workflow.flight.uploaded_line])
#: begin, by the leg's kind.
ADDED_LEG_TEXT = {
    TAKEOFF: "the uploaded plan's take-off from the ground at the start (not part of the route)",
    LANDING: "the uploaded plan's landing on the ground at the goal (not part of the route)",
}


def plan_violations(
    area: Area,
    layers: Layers,
    towers: CubeTowers,
    volumes: tuple[Volumes, Volumes | None],
    mission: str,
    line: FlownLine,
    uploaded: FlownLine,
    found: Sequence[Violation],
) -> list[Violation]:
    """The violations of what the exported plan flies beyond ``line`` (the route's flown line, whose violations are
    ``found``): the legs [`uploaded_line`][bvlos.workflow.flight.uploaded_line] added, checked as take-off and landing
    legs are (the bare obstacles; their columns exempt from coverage), and a flight time the added legs take beyond
    the endurance. Their ``leg`` is None (the route has no such leg) and ``detail`` says which of the plan's legs it
    is."""
    if uploaded is line:
        return []
    grid, drone = area.grid, area.drone
    added = set()
    if uploaded.leg_kind[0] == TAKEOFF and not (line.leg_kind.size and line.leg_kind[0] == TAKEOFF):
        added.add(0)
    if uploaded.leg_kind[-1] == LANDING and not (line.leg_kind.size and line.leg_kind[-1] == LANDING):
        added.add(len(uploaded.leg_kind) - 1)
    columns: list[Column | None] = [None, None]  # the added columns, exempt from coverage below their cruise level
    k = len(uploaded.points)
    for side, leg, i, top in ((0, 0, 0, 1), (1, k - 2, k - 1, k - 2)):
        if leg in added:
            col, row = grid.cell_of(uploaded.points[i, 0], uploaded.points[i, 1])
            level = int(grid.level_of(uploaded.points[top, 2]))
            columns[side] = Column(x=int(col), y=int(row), surface_m=0.0, level=level)
    seconds = uploaded.flight_time_s(drone.cruise_speed_mps, drone.climb_speed_mps, drone.descent_speed_mps)
    checked = check_flight(area, layers, towers, volumes, mission, uploaded, columns, seconds / 60.0)
    route_whole = {v.what for v in found if v.leg is None}  # whole-flight findings the route already has
    out = []
    for v in checked:
        if v.leg in added:
            out.append(replace(v, leg=None, detail=f"{ADDED_LEG_TEXT[int(uploaded.leg_kind[v.leg])]}: {v.detail}"))
        elif v.leg is None and v.what not in route_whole:
            out.append(replace(v, detail=f"the uploaded plan, with its take-off and landing: {v.detail}"))
    return out


def _split_volumes(
    area: Area, inputs: Inputs, layers: Layers, zones: TimedZoneSet | None
) -> tuple[Volumes, Volumes | None, Volumes | None]:
    """[`flight_volumes`][bvlos.workflow.flight.flight_volumes] of the permanent zones, and the volumes of the timed
    ones (None without), checked at the line's times."""
    if zones is None or inputs.zones is None:
        return (*flight_volumes(area, inputs, layers), None)
    permanent = replace(inputs, zones=inputs.zones[~timed_mask(inputs.zones)])
    timed = verification_volumes(area, replace(inputs, zones=zones.zones), layers, obstacles=False)
    return (*flight_volumes(area, permanent, layers), timed)


def _timed_zones(timed_volumes: Volumes | None, result: MissionResult) -> TimedZones | None:
    """The timed zones of a mission's check: their volumes with the mission's active intervals (every zone active
    over the whole window without a departure)."""
    if timed_volumes is None or result.time is None:
        return None
    return TimedZones.of_rows(timed_volumes, list(result.time.intervals), result.time.departure)


def _fly_and_check(
    area: Area,
    flying: Layers,
    layers: Layers,
    towers: CubeTowers,
    volumes: tuple[Volumes, Volumes | None],
    result: MissionResult,
    ends: MissionEnds,
    timed: TimedZones | None,
) -> tuple[FlownLine, NDArray[np.float64], list[ZonePass], list[Violation]]:
    """A mission's flown line (smoothed in ``flying``), its times, the timed zones it passes while inactive and its
    violations. A smoothed line flies shorter than the cube path the time-aware search timed, so it may reach a timed
    zone before it closes: then the cell path, whose times the search planned, is flown if it holds."""
    drone = area.drone

    def fly(how: Area) -> tuple[FlownLine, NDArray[np.float64], list[ZonePass], list[Violation]]:
        line = fly_route(how, flying, towers, result, ends)
        times = line.times_s(drone.cruise_speed_mps, drone.climb_speed_mps, drone.descent_speed_mps)
        passes: list[ZonePass] = []
        found = check_flight(
            area, layers, towers, volumes, result.mission.name, line, [ends.takeoff, ends.landing],
            float(times[-1]) / 60.0, times_s=None if timed is None else times, timed=timed,
            time_buffer_s=area.flight.zone_time_buffer_s, passes=passes,
        )  # fmt: skip
        return line, times, passes, found

    flown = fly(area)
    if flown[3] and timed is not None and area.flight.smoothing:
        unsmoothed = fly(replace(area, flight=replace(area.flight, smoothing=False)))
        if not unsmoothed[3]:
            log.info("mission '%s': the smoothed line would meet a timed zone while active (%s); flown as the cell "
                     "path, whose times the search planned", result.mission.name, flown[3][0])  # fmt: skip
            return unsmoothed
    return flown


def fly_missions(
    area: Area,
    inputs: Inputs,
    layers: Layers,
    towers: CubeTowers,
    results: list[MissionResult],
    ends: list[MissionEnds],
    zones: TimedZoneSet | None = None,
) -> list[MissionResult]:
    """Every routed mission with its flown line and the violations found (none: ``ok``); when the pairs carry a
    median SINR (``towers.sinr_db``), every mission with its ``sinr`` figures
    ([`bvlos.plan.legs.profile_sinr`][bvlos.plan.legs.profile_sinr]; None values without a route).

    With timed ``zones`` a line is smoothed only through cubes no timed zone covers while active in its window
    (but its own route's, [`mission_free`][bvlos.workflow.timing.mission_free])."""
    if towers.sinr_db is not None:  # the figures' keys on every mission, null without a line
        results = [r if r.route is not None else replace(r, sinr=dict.fromkeys(SINR_FIGURES)) for r in results]
    if not any(r.route is not None for r in results):
        return results
    volumes, amsl_volumes, timed_volumes = _split_volumes(area, inputs, layers, zones)
    drone = area.drone
    out = []
    for result, e in zip(results, ends, strict=True):
        if result.route is None:
            out.append(result)
            continue
        if e.landing is not None and result.goal != e.goal:  # landed from the level the search ended at
            e = replace(e, goal=result.goal, landing=replace(e.landing, level=int(result.goal[2])))
        line, times, passes, violations = _fly_and_check(
            area, mission_free(layers, zones, result.time, result.route), layers, towers, (volumes, amsl_volumes),
            result, e, _timed_zones(timed_volumes, result),
        )  # fmt: skip
        for p in passes:
            log.info("%s", p)
        if result.time is not None:
            result = replace(result, time_s=times, zone_passes=tuple(passes))
        if violations:
            log.warning("mission '%s' rejected: %s", result.mission.name, "; ".join(map(str, violations[:3])))
        uploaded = uploaded_line(area, layers, line)
        in_plan = (  # a rejected route gets no plan
            [] if violations
            else plan_violations(area, layers, towers, (volumes, amsl_volumes), result.mission.name, line, uploaded, [])
        )  # fmt: skip
        if in_plan:
            log.warning(
                "%s%s; the route stays ok (its plan flies legs the route has not)", in_plan[0],
                f" (and {len(in_plan) - 1} more, in routes.geojson's violations)" if len(in_plan) > 1 else "",
            )  # fmt: skip
        reason = "; ".join(map(str, violations)) if violations else None
        track = shapely.LineString(line.points[:, :2]) if len(line.points) > 1 else shapely.Point(line.points[0, :2])
        under = guessed_share(layers.obstacle_table, track, area.flight.horizontal_clearance_m)
        share = under[1] / under[0] if under[0] else 0.0
        if share > GUESSED_SHARE_WARNING:
            log.warning(
                "mission '%s': %s of the %s obstacles under the route (%.0f %%) have a guessed height (type_default "
                "or default); [flight] unknown_height_margin_m = %g m is added to them", result.mission.name,
                f"{under[1]:,}", f"{under[0]:,}", 100 * share, area.flight.unknown_height_margin_m,
            )  # fmt: skip
        sinr = None
        if towers.sinr_db is not None:
            sinr = profile_sinr(cube_profile(line, towers, None, area.grid.cell_size), drone.cruise_speed_mps)
        out.append(replace(
            result, flown=line, violations=tuple(violations), reason=reason, guessed_heights=under,
            uploaded=None if uploaded is line else uploaded, plan_violations=tuple(in_plan), sinr=sinr,
        ))  # fmt: skip
    return out
