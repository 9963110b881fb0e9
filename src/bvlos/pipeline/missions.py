"""Missions: their cells checked against the layers, the area's graph, and a route for each."""

from __future__ import annotations

import logging
from dataclasses import dataclass, replace
from typing import Any

import numpy as np
from numpy.typing import NDArray

from bvlos.config.area import Area, Mission
from bvlos.config.parameters import PhysicalLink
from bvlos.errors import InputError, NoRouteError
from bvlos.grid import Grid
from bvlos.ingest.towers import Towers
from bvlos.model.handover import handover_success
from bvlos.model.link import link_reliability, visible_pairs
from bvlos.model.pairs import candidate_pairs
from bvlos.model.radio import physical_link
from bvlos.model.transmitters import transmitters_from_radio
from bvlos.model.viewshed import antenna_heights, building_statistics_from_obstacles
from bvlos.pipeline.layers import Layers
from bvlos.plan.graph import DependabilityGraph, build_graph
from bvlos.plan.route import Route, solve_route

log = logging.getLogger(__name__)


@dataclass(frozen=True)
class MissionResult:
    """The outcome of one mission: a route, or the reason there is none."""

    mission: Mission
    start: tuple[int, int, int]
    goal: tuple[int, int, int]
    route: Route | None = None
    reason: str | None = None
    #: ground risk in real units (:func:`bvlos.pipeline.risk.route_risk`), with ``[risk]`` only
    risk: dict[str, Any] | None = None
    #: the route ``[risk] max_igrc`` turned away (``route`` is then None)
    rejected: Route | None = None

    @property
    def status(self) -> str:
        if self.route is not None:
            return "ok"
        return "rejected" if self.rejected is not None else "no_route"


def mission_cell(grid: Grid, point: tuple[float, float, float]) -> tuple[int, int, int]:
    """(x, y, z) of the cell of a (lon, lat, altitude) point; x, y may lie outside the box."""
    x, y = grid.from_lonlat(point[0], point[1])
    col, row = grid.cell_of(x, y)
    return int(col), int(row), int(grid.level_of(point[2]))


def over_budget(layers: Layers, cell: tuple[int, int, int]) -> bool:
    """Whether the risk budget (not an obstacle or zone) blocks the cube (x, y, z): a mission end there has no
    route (:func:`bvlos.pipeline.risk.assess_results` says why) rather than being bad input."""
    x, y, z = cell
    return layers.risk_blocked is not None and bool(layers.risk_blocked[z - 1, y, x])


def check_missions(area: Area, layers: Layers) -> list[tuple[Mission, tuple[int, int, int], tuple[int, int, int]]]:
    """Cells of every mission's ends; an end outside the box, in an obstacle or a no-fly zone is an error."""
    grid, problems, out = area.grid, [], []
    for mission in area.missions:
        ends = []
        for label, point in (("start", mission.start), ("goal", mission.goal)):
            x, y, z = mission_cell(grid, point)
            ends.append((x, y, z))
            where = f"mission '{mission.name}' {label} {list(point)}"
            if not grid.contains(x, y):
                problems.append(f"{where} lies outside the box")
            elif layers.nofly[z - 1, y, x]:
                problems.append(f"{where} lies in a no-fly zone at level {z}")
            elif not layers.free[z - 1, y, x] and not over_budget(layers, (x, y, z)):
                problems.append(
                    f"{where} lies in an obstacle ({layers.obstacles[y, x]:.1f} m tall) at level {z}; "
                    f"raise its altitude"
                )
        if ends[0] == ends[1]:
            problems.append(f"mission '{mission.name}': start and goal are the same cell {list(ends[0])}")
        out.append((mission, ends[0], ends[1]))
    if problems:
        raise InputError(f"{area.path}: " + "; ".join(problems))
    return out


def pair_links(area: Area, towers: Towers, cell: NDArray[np.int64], tower: NDArray[np.int64]) -> NDArray[np.float64]:
    """L(c, t) of (flat cell, tower) pairs under the paper preset."""
    grid = area.grid
    x, y, z = grid.unravel(cell).T
    return link_reliability(x - towers.col[tower], y - towers.row[tower], z, grid.cell_size, area.environment)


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


def build_area_graph(area: Area, layers: Layers, towers: Towers) -> DependabilityGraph:
    """The dependability graph of the area, under its link model."""
    grid = area.grid
    if area.link.model == "paper":
        cell, tower = visible_pairs(layers.free, towers.col, towers.row)
        link = pair_links(area, towers, cell, tower)
        p_hsr: float | NDArray[np.float64] = area.handover.success
    else:
        model, settings = physical_model(area, layers), area.link
        tx = transmitters_from_radio(
            towers.table["radio"], settings.profiles, preference=settings.preference, default=settings.default_radio
        )
        heights = antenna_heights(
            layers.obstacles, towers.col, towers.row, tx.antenna_height_m, settings.rooftop_mast_m
        )
        tx = tx.with_antenna_height(heights)
        pairs = candidate_pairs(
            layers.free, towers.col, towers.row, tx, grid.cell_size, model, obstacles=layers.obstacles
        )
        links = physical_link(
            grid.shape3d, pairs.cell, pairs.tower, towers.col, towers.row, tx, grid.cell_size, model,
            clear=pairs.clear, total_power_mw=pairs.total_power_mw,
        )  # fmt: skip
        keep = links.usable
        cell, tower, link = pairs.cell[keep], pairs.tower[keep], links.link[keep]
        p_hsr = handover_success(links.power_dbm[keep], model.sensitivity_dbm, area.handover)
        log.info(
            "physical link model: %s candidate pairs, %s usable (received power ≥ %g dBm)",
            f"{pairs.cell.size:,}", f"{int(keep.sum()):,}", model.sensitivity_dbm,
        )  # fmt: skip
    return build_graph(
        grid.shape3d, cell, tower, link, 1.0 - layers.risk, handover_success=p_hsr, objective=area.objective
    )


def solve_missions(
    area: Area, graph: DependabilityGraph, ends: list[tuple[Mission, tuple[int, int, int], tuple[int, int, int]]]
) -> list[MissionResult]:
    """Solve each checked mission on the area's graph."""
    grid, results = area.grid, []
    for mission, s, g in ends:
        try:
            route = solve_route(graph, int(grid.flat_index(*s)), int(grid.flat_index(*g)))
            results.append(MissionResult(mission, s, g, route=route))
        except NoRouteError as exc:
            results.append(MissionResult(mission, s, g, reason=str(exc)))
    return results
