"""The Pareto front of one mission: the non-dominated routes over (expected fatalities, link reliability, handovers,
length) found by sweeping the objective weights of MODEL.md §5 (issue 13).

The three factors live on scales far apart (per cube, ``-ln P_GS`` is about 10⁻¹⁰ while ``-ln L`` is 10⁻³ to 10),
so one weight setting says little; the sweep runs Dijkstra under every setting of a grid (by default ``k_GS`` on a
log grid from 1 to 10¹⁴ and 0, against a few ``(k_LR, k_HSR)`` pairs) and keeps the routes no other route beats
on all four factors at once.

Only the graph's weights change between settings, never the layers nor its structure: the edge weight is linear in
the weights, ``w = k_GS·a + k_LR·b + k_HSR·c``, and :func:`bvlos.plan.graph.build_graph` keeps the same edges
whatever the weights (an edge is left out only when its probability is 0). :class:`Reweighter` splits the plan's
graph into those three parts once and combines them per setting.
"""

from __future__ import annotations

import logging
import math
from collections.abc import Sequence
from dataclasses import dataclass, field, replace
from typing import Any

import numpy as np
import scipy.sparse as sp

from bvlos.config.parameters import Objective
from bvlos.errors import InputError, NoRouteError
from bvlos.pipeline.area_plan import AreaPlan
from bvlos.pipeline.flights import fly_missions
from bvlos.pipeline.missions import MissionResult, check_missions
from bvlos.pipeline.risk import assess_results, flight_cells, paper_rate
from bvlos.plan.graph import NEIGHBOUR_OFFSETS, DependabilityGraph, flight_costs
from bvlos.plan.route import Route, solve_route
from bvlos.plan.search import FlightRules

log = logging.getLogger(__name__)

#: Default sweep: k_GS = 0 and 10^0 .. 10^14, against these (k_LR, k_HSR); plus ground risk alone (1, 0, 0) ×
#: the same k_GS.
DEFAULT_GROUND_WEIGHTS: tuple[float, ...] = (0.0, *(10.0**e for e in range(15)))
DEFAULT_COMMUNICATION_WEIGHTS: tuple[tuple[float, float], ...] = ((1.0, 1.0), (1.0, 0.0), (0.0, 1.0), (1.0, 10.0))
#: The four factors of the front and whether each is minimised (True) or maximised (False).
FACTORS: tuple[tuple[str, bool], ...] = (
    ("expected_fatalities", True),
    ("link_reliability", False),
    ("handovers", True),
    ("length_m", True),
)


def weight_grid(
    ground: Sequence[float] = DEFAULT_GROUND_WEIGHTS,
    communication: Sequence[tuple[float, float]] = DEFAULT_COMMUNICATION_WEIGHTS,
) -> list[Objective]:
    """Every ``Objective(k_GS, k_LR, k_HSR)`` of ``ground × communication``, plus ground risk alone
    ``(k_GS, 0, 0)`` for each positive ``k_GS``; settings with every weight 0 are left out."""
    out = [Objective(k, lr, hsr) for k in ground for lr, hsr in communication if k or lr or hsr]
    out += [Objective(k, 0.0, 0.0) for k in ground if k > 0]
    return list(dict.fromkeys(out))


class Reweighter:
    """The graph of a plan under any objective weights, without rebuilding layers, pairs or edges.

    The edges of MODEL.md §5 are recognised by position in the CSR (module :mod:`bvlos.plan.graph`): the rows of
    the cell vertices hold the up edges (``-ln P_HSR`` of the target pair), the rows of the pair vertices the
    down edge (weight 0) and the moves (``-ln P_GS`` and ``-ln L`` of the target pair, plus the flight costs of
    MODEL.md §9 by the move's offset, :func:`bvlos.plan.graph.flight_costs`). Each setting's weights are then
    computed in the order :func:`~bvlos.plan.graph.build_graph` computes them, so they are the same bit for bit;
    which moves exist (corner cutting) does not depend on the weights.

    Parameters
    ----------
    graph
        the plan's graph (any weights).
    cell_size
        ℓ, metres; needed for settings with flight costs.

    Notes
    -----
    Memory: two float64 arrays and one int8 array of the edge count (about 270 MB for 16 million edges) and
    one float64 array of the up edges.
    """

    def __init__(self, graph: DependabilityGraph, cell_size: float | None = None) -> None:
        m, n_cells = graph.matrix, graph.n_cells
        up_end = int(m.indptr[n_cells])
        cols = m.indices.astype(np.int64)
        self.up_end, self.cell_size = up_end, cell_size
        with np.errstate(divide="ignore"):
            self.handover = -np.log(graph.handover_success[cols[:up_end] - n_cells])
            move = np.flatnonzero(cols >= n_cells)
            move = move[move >= up_end]
            dst = cols[move] - n_cells
            self.ground = np.zeros(m.nnz)
            self.link = np.zeros(m.nnz)
            self.ground[move] = -np.log(graph.safeness[graph.pair_cell[dst]])
            self.link[move] = -np.log(graph.link[dst])
        # the offset (index into NEIGHBOUR_OFFSETS) of every move, -1 elsewhere
        src = np.searchsorted(m.indptr, move, side="right") - 1 - n_cells
        h, rows, width = graph.shape3d
        flat = graph.cells[graph.pair_cell]  # per pair
        pz, py, px = ((flat // (rows * width)).astype(np.int32), ((flat // width) % rows).astype(np.int32),
                      (flat % width).astype(np.int32))  # fmt: skip
        del flat
        dz, dy, dx = pz[dst] - pz[src], py[dst] - py[src], px[dst] - px[src]
        del src, dst
        index = np.full(27, -1, dtype=np.int8)
        index[(NEIGHBOUR_OFFSETS[:, 0] + 1) * 9 + (NEIGHBOUR_OFFSETS[:, 1] + 1) * 3 + NEIGHBOUR_OFFSETS[:, 2] + 1] = (
            np.arange(len(NEIGHBOUR_OFFSETS))
        )
        self.offset = np.full(m.nnz, -1, dtype=np.int8)
        self.offset[move] = index[(dz + 1) * 9 + (dy + 1) * 3 + dx + 1]
        self.base = graph

    def graph(self, objective: Objective) -> DependabilityGraph:
        """The graph with edge weights ``k_GS·(-ln P_GS) + k_LR·(-ln L) + flight cost`` on moves and
        ``k_HSR·(-ln P_HSR)`` on up edges."""
        data = np.zeros_like(self.ground)
        if objective.ground_safeness:
            data += objective.ground_safeness * self.ground
        if objective.link_reliability:
            data += objective.link_reliability * self.link
        rules = FlightRules(distance_per_km=objective.distance_per_km, climb_per_100m=objective.climb_per_100m)
        flight = flight_costs(rules, self.cell_size)
        if flight is not None:
            moves = self.offset >= 0
            data[moves] += flight[self.offset[moves]]
        if objective.handover:
            data[: self.up_end] = objective.handover * self.handover
        m = self.base.matrix
        return replace(self.base, matrix=sp.csr_array((data, m.indices, m.indptr), shape=m.shape))


@dataclass(frozen=True)
class ParetoRoute:
    """One route of the front.

    Attributes
    ----------
    result
        the mission result of the route: cell path, flown line (verified: every route of the front is ``ok``),
        ground-risk numbers with ``[risk]``.
    factors
        ``expected_fatalities`` (of the flight), ``link_reliability`` (product), ``handovers``, ``length_m``
        (of the flown line), and ``ground_safeness``, ``handover_success``, ``dependability``,
        ``log10_dependability``, ``max_fatality_rate_per_hour``.
    weights
        every weight setting of the sweep that found this route.
    """

    result: MissionResult
    factors: dict[str, float]
    weights: tuple[Objective, ...] = field(default_factory=tuple)

    @property
    def route(self) -> Route:
        assert self.result.route is not None
        return self.result.route


def route_factors(plan: AreaPlan, result: MissionResult) -> dict[str, float]:
    """The factors of a flown route: the four of the front and the other products.

    Expected fatalities are those of the flight along its flown line (:func:`bvlos.pipeline.risk.flight_cells`),
    over the plan's fatality-rate layer (``[risk]``), or the paper's R as a rate
    (:func:`bvlos.pipeline.risk.paper_rate`) without one.
    """
    grid, layers, area, route = plan.grid, plan.layers, plan.area, result.route
    assert route is not None
    rate_layer = layers.risk_rate
    if rate_layer is None:
        rate_layer = paper_rate(layers.risk, grid.cell_size, area.drone)
    cells, seconds = flight_cells(route, area, result.flown)
    rate = rate_layer[cells[:, 2] - 1, cells[:, 1], cells[:, 0]]
    if result.flown is not None:
        length = result.flown.length_m
    else:
        length = float(np.linalg.norm(np.diff(route.cells.astype(float), axis=0), axis=1).sum() * grid.cell_size)
    return {
        "expected_fatalities": float(np.sum(rate * seconds) / 3600.0),
        "link_reliability": route.link_reliability,
        "handovers": int(route.handovers),
        "length_m": round(length, 2),
        "ground_safeness": route.ground_safeness,
        "handover_success": route.handover_success,
        "dependability": route.dependability,
        "log10_dependability": -route.cost / math.log(10.0),
        "max_fatality_rate_per_hour": float(rate.max()),
    }


def _key(factors: dict[str, float]) -> tuple[float, ...]:
    """The factors as a vector to minimise."""
    return tuple(float(factors[name]) if low else -float(factors[name]) for name, low in FACTORS)


def dominates(a: dict[str, Any], b: dict[str, Any]) -> bool:
    """Whether factors ``a`` are at least as good as ``b`` in all four and better in one."""
    ka, kb = _key(a), _key(b)
    return all(p <= q for p, q in zip(ka, kb, strict=True)) and ka != kb


def non_dominated(items: Sequence[ParetoRoute]) -> list[ParetoRoute]:
    """The routes no other route dominates, sorted by expected fatalities (then length)."""
    keep = [a for a in items if not any(dominates(b.factors, a.factors) for b in items if b is not a)]
    return sorted(keep, key=lambda r: (r.factors["expected_fatalities"], r.factors["length_m"]))


def mission_result(plan: AreaPlan, mission: str) -> MissionResult:
    """The plan's result of the mission named ``mission``."""
    for result in plan.results:
        if result.mission.name == mission:
            return result
    names = ", ".join(repr(r.mission.name) for r in plan.results) or "none"
    raise InputError(f"{plan.area.path}: no mission named {mission!r} (missions: {names})")


def pareto_front(plan: AreaPlan, mission: str, objectives: Sequence[Objective] | None = None) -> list[ParetoRoute]:
    """The non-dominated routes of ``mission`` over the weight settings ``objectives`` (:func:`weight_grid`).

    One Dijkstra per setting on the plan's graph, reweighted; every distinct route (cubes and towers) is then
    flown and verified as the plan's routes are (:func:`bvlos.pipeline.flights.fly_missions`, smoothed under
    the setting that found it first, so the flown line keeps what the weights asked for) and measured
    (:func:`route_factors`); routes that fail verification or ``[risk] max_igrc`` are left out, routes with
    equal factors are one (the first found). The settings take the area's flight costs (``distance_per_km``,
    ``climb_per_100m``).

    Raises
    ------
    InputError
        no mission of that name.
    NoRouteError
        no setting gives the mission a route (the ends see no tower, or nothing joins them), or no route found
        passes verification.
    """
    result = mission_result(plan, mission)
    grid, area = plan.grid, plan.area
    costs = {"distance_per_km": area.objective.distance_per_km, "climb_per_100m": area.objective.climb_per_100m}
    settings = [replace(o, **costs) for o in (weight_grid() if objectives is None else objectives)]
    start, goal = int(grid.flat_index(*result.start)), int(grid.flat_index(*result.goal))
    reweighter = Reweighter(plan.graph, grid.cell_size)
    routes: dict[bytes, Route] = {}
    found_by: dict[bytes, list[Objective]] = {}
    for objective in settings:
        route = solve_route(reweighter.graph(objective), start, goal)  # NoRouteError: the ends, not the weights
        path = route.cells.tobytes() + route.towers.tobytes()
        routes.setdefault(path, route)
        found_by.setdefault(path, []).append(objective)
    (ends,) = [e for e in check_missions(area, plan.layers) if e.mission.name == mission]
    flown = []
    for path, route in routes.items():
        flying = replace(area, objective=found_by[path][0])
        candidate = MissionResult(result.mission, result.start, result.goal, route=route)
        (item,) = fly_missions(flying, plan.inputs, plan.layers, plan.graph, [candidate], [ends])
        flown += assess_results(area, plan.layers, [item])
    found: dict[tuple[float, ...], ParetoRoute] = {}
    for path, item in zip(routes, flown, strict=True):
        if item.status != "ok":
            continue
        factors = route_factors(plan, item)
        key = _key(factors)
        if key not in found:
            found[key] = ParetoRoute(result=item, factors=factors)
        found[key] = replace(found[key], weights=(*found[key].weights, *found_by[path]))
    front = non_dominated(list(found.values()))
    n_ok = sum(item.status == "ok" for item in flown)
    log.info(
        "pareto front of '%s': %d weight settings, %d distinct routes, %d flown and verified (%d distinct factors), "
        "%d non-dominated",
        mission, len(settings), len(routes), n_ok, len(found), len(front),
    )  # fmt: skip
    if not front:
        raise NoRouteError(f"mission '{mission}': none of the {len(routes)} routes of the sweep passes verification")
    return front
