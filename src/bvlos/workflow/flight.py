"""Fly each route: the flown line (smoothed or not, with take-off and landing) and its verification
against the original vector inputs ([model §9][model-flight]).

Under the paper preset the flown line is the cell path itself (every cell centre), with no take-off
or landing; it is still verified, with the paper's clearances. A route whose flown line fails is
kept with ``status = "rejected"`` and the violations; it gets no ground-control plan.
"""

from __future__ import annotations

import logging
from collections.abc import Callable
from dataclasses import replace

import geopandas as gpd
import numpy as np
from numpy.typing import NDArray

from bvlos.config.area import Area
from bvlos.grid import Grid
from bvlos.ingest.layers import Layers
from bvlos.plan.cubetowers import CubeTowers
from bvlos.plan.flight import LANDING, TAKEOFF, Column, FlownLine, flown_line
from bvlos.plan.graph import DependabilityGraph
from bvlos.plan.results import MissionResult
from bvlos.plan.smoothing import LineCost, cell_centres, flyable, leg_valid, line_cost, smooth_path, turning_points
from bvlos.plan.verify import Volumes, build_volumes, verify_line
from bvlos.workflow.inputs import Inputs
from bvlos.workflow.missions import MissionEnds

log = logging.getLogger(__name__)


def cube_towers_of(graph: DependabilityGraph) -> CubeTowers:
    """The towers each cube of the graph sees, with their links and P_HSR."""
    return CubeTowers.from_pairs(
        graph.shape3d, graph.cells[graph.pair_cell_vertex], graph.pair_tower, graph.link, graph.handover_success
    )


def verification_volumes(area: Area, inputs: Inputs, layers: Layers) -> Volumes:
    """The obstacle and zone volumes the flown lines are checked against, with the area's clearances."""
    zones = inputs.zones
    if zones is not None and len(zones):
        zones = zones[zones.geometry.notna() & ~zones.geometry.is_empty]
    table = layers.obstacle_table
    if table is None:
        table = gpd.GeoDataFrame({"height": np.zeros(0)}, geometry=[], crs=area.grid.crs)
    return build_volumes(
        table, zones, crs=area.grid.crs, horizontal_clearance_m=area.flight.horizontal_clearance_m,
        clearance_m=area.clearance_m, zone_buffer_m=area.flight.zone_buffer_m,
    )  # fmt: skip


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
    """The flown line of a routed mission."""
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
    return flown_line(waypoints, cost, area.grid, takeoff=ends.takeoff, landing=ends.landing)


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


def fly_missions(
    area: Area,
    inputs: Inputs,
    layers: Layers,
    towers: CubeTowers,
    results: list[MissionResult],
    ends: list[MissionEnds],
) -> list[MissionResult]:
    """Every routed mission with its flown line and the violations found (none: ``ok``)."""
    if not any(r.route is not None for r in results):
        return results
    volumes = verification_volumes(area, inputs, layers)
    flight, drone, grid = area.flight, area.drone, area.grid
    out = []
    for result, e in zip(results, ends, strict=True):
        if result.route is None:
            out.append(result)
            continue
        line = fly_route(area, layers, towers, result, e)
        kinds = line.leg_kind
        time_s = line.flight_time_s(drone.cruise_speed_mps, drone.climb_speed_mps, drone.descent_speed_mps)
        violations = verify_line(
            result.mission.name, line.points, volumes,
            takeoff_legs=tuple(np.flatnonzero(kinds == TAKEOFF).tolist()),
            landing_legs=tuple(np.flatnonzero(kinds == LANDING).tolist()),
            min_altitude_m=flight.min_altitude_m if flight.min_altitude_m > 0 else None,
            ceiling_m=grid.levels * grid.cell_size,
            flight_time_min=time_s / 60.0, endurance_min=drone.endurance_min,
            covered=coverage_test(grid, towers, [e.takeoff, e.landing]),
            sample_m=grid.cell_size / 4, ground_amsl=line.ground_amsl,
        )  # fmt: skip
        if violations:
            log.warning("mission '%s' rejected: %s", result.mission.name, "; ".join(map(str, violations[:3])))
        reason = "; ".join(map(str, violations)) if violations else None
        out.append(replace(result, flown=line, violations=tuple(violations), reason=reason))
    return out
