"""The Pareto front of one mission: the non-dominated routes over (expected fatalities, link reliability, handovers,
length) found by sweeping the objective weights of [model §5][model-graph] .

The three factors live on scales far apart (per cube, ``-ln P_GS`` is about 10⁻¹⁰ while ``-ln L`` is 10⁻³ to 10),
so one weight setting says little; the sweep runs Dijkstra under every setting of a grid (by default ``k_GS`` on a
log grid from 1 to 10¹⁴ and 0, against a few ``(k_LR, k_HSR)`` pairs) and keeps the routes no other route beats
on all four factors at once.

Only the graph's weights change between settings, never the layers nor the (cube, tower) pairs: each setting
rebuilds the implicit graph of [`bvlos.workflow.missions.build_area_search`][bvlos.workflow.missions.build_area_search]
(its per-pair weights, one ``log`` per pair) on the plan's ``cube_towers`` and runs one search
([`bvlos.plan.search.solve_implicit`][bvlos.plan.search.solve_implicit], the routes of the explicit graph of
[`bvlos.plan.graph.build_graph`][bvlos.plan.graph.build_graph] with the same weights).
"""

from __future__ import annotations

import logging
import math
from collections.abc import Iterator, Sequence
from contextlib import contextmanager
from dataclasses import dataclass, field, replace
from typing import Any

import numpy as np

from bvlos.config.parameters import Objective
from bvlos.errors import InputError, NoRouteError
from bvlos.plan.results import MissionResult
from bvlos.plan.route import Route
from bvlos.plan.search import solve_implicit, without_cubes
from bvlos.workflow.area_plan import AreaPlan
from bvlos.workflow.flight import fly_missions
from bvlos.workflow.missions import build_area_search, check_missions
from bvlos.workflow.risk import assess_results, flight_cells, paper_rate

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

    Expected fatalities are those of the flight along its flown line
    ([`bvlos.workflow.risk.flight_cells`][bvlos.workflow.risk.flight_cells]), over the plan's fatality-rate layer
    (``[risk]``), or the paper's R as a rate ([`bvlos.workflow.risk.paper_rate`][bvlos.workflow.risk.paper_rate])
    without one.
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


def route_under(plan: AreaPlan, objective: Objective, start_flat: int, goal_flat: int) -> Route:
    """The route of maximum weighted dependability from one cube to another under ``objective``: the plan's
    pairs, layers and flight rules, the implicit graph rebuilt with these weights. The front has no time: every
    timed zone blocks (as for a mission without a departure, [`bvlos.workflow.timing`][bvlos.workflow.timing]).

    Raises
    ------
    NoRouteError
        the ends see no tower, or nothing joins them.
    """
    search = build_area_search(replace(plan.area, objective=objective), plan.layers, plan.cube_towers)
    if plan.layers.timed is not None:
        search = without_cubes(search, plan.layers.timed[1])
    (route,) = solve_implicit(search, start_flat, [goal_flat])
    assert route is not None
    return route


class _BelowWarning(logging.Filter):
    """Lets warnings and errors through, nothing else."""

    def filter(self, record: logging.LogRecord) -> bool:
        return record.levelno >= logging.WARNING


@contextmanager
def _quiet(name: str) -> Iterator[None]:
    """Within the block, logger ``name`` logs warnings only: the sweep rebuilds the plan's graph under every
    setting, and its size, logged once by the plan, is not news 80 times over."""
    logger, quiet = logging.getLogger(name), _BelowWarning()
    logger.addFilter(quiet)
    try:
        yield
    finally:
        logger.removeFilter(quiet)


def pareto_front(plan: AreaPlan, mission: str, objectives: Sequence[Objective] | None = None) -> list[ParetoRoute]:
    """The non-dominated routes of ``mission`` over the weight settings ``objectives``
    ([`weight_grid`][bvlos.workflow.pareto.weight_grid]).

    One search per setting on the plan's pairs with that setting's weights
    ([`route_under`][bvlos.workflow.pareto.route_under]); every distinct route (cubes and towers) is then
    flown and verified as the plan's routes are
    ([`bvlos.workflow.flight.fly_missions`][bvlos.workflow.flight.fly_missions], smoothed under the setting that found
    it first, so the flown line keeps what the weights asked for) and measured
    ([`route_factors`][bvlos.workflow.pareto.route_factors]); routes that fail verification or ``[risk] max_igrc`` are
    left out, routes with equal factors are one (the first found). The settings take the area's flight costs
    (``distance_per_km``, ``climb_per_100m``).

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
    routes: dict[bytes, Route] = {}
    found_by: dict[bytes, list[Objective]] = {}
    with _quiet("bvlos.plan.search"):
        for objective in settings:
            route = route_under(plan, objective, start, goal)  # NoRouteError: the ends, not the weights
            path = route.cells.tobytes() + route.towers.tobytes()
            routes.setdefault(path, route)
            found_by.setdefault(path, []).append(objective)
    (ends,) = [e for e in check_missions(area, plan.layers) if e.mission.name == mission]
    flown = []
    for path, route in routes.items():
        flying = replace(area, objective=found_by[path][0])
        candidate = MissionResult(result.mission, result.start, result.goal, route=route)
        (item,) = fly_missions(flying, plan.inputs, plan.layers, plan.cube_towers, [candidate], [ends])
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
