"""The weight sweep and its Pareto front (bvlos.workflow.pareto, bvlos.export.pareto, ``bvlos pareto``)."""

from __future__ import annotations

import itertools
import json
import math
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest

import bvlos
from bvlos.cli import main
from bvlos.config.parameters import Objective
from bvlos.plan.search import solve_explicit
from bvlos.workflow.missions import build_area_graph
from bvlos.workflow.pareto import (
    FACTORS,
    ParetoRoute,
    dominates,
    non_dominated,
    pareto_front,
    route_under,
    weight_grid,
)
from conftest import OK_MISSION, write_small_area


def assert_non_dominated(factors: list[dict]) -> None:
    """Pairwise: no route is at least as good in all four factors and better in one."""
    for a, b in itertools.permutations(factors, 2):
        at_least = (
            a["expected_fatalities"] <= b["expected_fatalities"]
            and a["link_reliability"] >= b["link_reliability"]
            and a["handovers"] <= b["handovers"]
            and a["length_m"] <= b["length_m"]
        )
        equal = all(a[k] == b[k] for k, _ in FACTORS)
        assert not (at_least and not equal), (a, b)


@pytest.fixture(scope="module")
def small_plan(tmp_path_factory: pytest.TempPathFactory) -> bvlos.AreaPlan:
    folder = tmp_path_factory.mktemp("pareto")
    return bvlos.plan_area(write_small_area(folder, [OK_MISSION], extra="[risk]\nmax_fatality_rate_per_hour = false\n"))


@pytest.fixture(scope="module")
def operational_plan(tmp_path_factory: pytest.TempPathFactory) -> bvlos.AreaPlan:
    """The small area under the operational flight preset: no corner cutting, flight costs per km and climb."""
    folder = tmp_path_factory.mktemp("pareto-operational")
    ok = ("along-row-3", (3, 2, 30.0), (13, 2, 30.0))  # ends with clear take-off and landing columns
    extra = '[flight]\npreset = "operational"\nmin_altitude_m = 0\nhorizontal_clearance_m = 0\n'
    return bvlos.plan_area(write_small_area(folder, [ok], extra=extra))


@pytest.mark.parametrize(
    "objective",
    [Objective(1e9, 1, 1), Objective(0, 1, 0), Objective(3, 0, 0.5), Objective(), Objective(1, 1, 1, 0.7, 0.2)],
)
@pytest.mark.parametrize("which", ["small_plan", "operational_plan"])
def test_route_under_a_setting_is_the_explicit_graphs(request, which: str, objective: Objective) -> None:
    """The sweep's search with a setting's weights finds the route of the explicit CSR graph built with them."""
    plan = request.getfixturevalue(which)
    result = plan.results[0]
    start, goal = (int(plan.grid.flat_index(*c)) for c in (result.start, result.goal))
    graph = build_area_graph(replace(plan.area, objective=objective), plan.layers, plan.cube_towers)
    (want,) = solve_explicit(graph, start, [goal])
    got = route_under(plan, objective, start, goal)
    np.testing.assert_array_equal(got.cells, want.cells)
    np.testing.assert_array_equal(got.towers, want.towers)
    assert got.weighted_cost == want.weighted_cost and got.dependability == want.dependability
    if which == "operational_plan":
        assert not plan.area.flight.corner_cutting and plan.area.objective.distance_per_km > 0


def test_route_under_the_area_objective_is_the_plans(operational_plan) -> None:
    plan, result = operational_plan, operational_plan.results[0]
    start, goal = (int(plan.grid.flat_index(*c)) for c in (result.start, result.goal))
    route = route_under(plan, plan.area.objective, start, goal)
    np.testing.assert_array_equal(route.cells, result.route.cells)


def test_weight_grid() -> None:
    grid = weight_grid(ground=(0.0, 10.0), communication=((1.0, 1.0), (0.0, 1.0)))
    assert grid == [
        Objective(0, 1, 1), Objective(0, 0, 1), Objective(10, 1, 1), Objective(10, 0, 1), Objective(10, 0, 0),
    ]  # fmt: skip
    assert len(weight_grid()) == 16 * 4 + 15  # k_GS in 0, 1 .. 1e14 × 4 pairs, and ground alone for 15 k_GS > 0


def _item(ef: float, lr: float, ho: int, length: float) -> ParetoRoute:
    factors = {"expected_fatalities": ef, "link_reliability": lr, "handovers": ho, "length_m": length}
    return ParetoRoute(result=None, factors=factors)  # type: ignore[arg-type]


def test_dominance_by_hand() -> None:
    a, b = _item(1e-9, 0.99, 3, 100.0), _item(2e-9, 0.98, 3, 120.0)
    assert dominates(a.factors, b.factors) and not dominates(b.factors, a.factors)
    c = _item(5e-10, 0.90, 5, 150.0)  # safer but worse in the rest: on the front with a
    d = _item(1e-9, 0.99, 3, 100.0)  # equal to a: neither dominates
    assert not dominates(a.factors, d.factors) and not dominates(d.factors, a.factors)
    front = non_dominated([a, b, c])
    assert [f.factors["expected_fatalities"] for f in front] == [5e-10, 1e-9]


def test_front_of_the_small_area(small_plan) -> None:
    front = pareto_front(small_plan, OK_MISSION[0])
    assert len(front) >= 1
    assert_non_dominated([f.factors for f in front])
    seen = set()
    for item in front:
        route = item.route
        assert item.factors["link_reliability"] == route.link_reliability
        assert item.factors["handovers"] == route.handovers
        assert item.weights  # every route carries the settings that found it
        key = route.cells.tobytes() + route.towers.tobytes()
        assert key not in seen
        seen.add(key)


def test_unknown_mission(small_plan) -> None:
    with pytest.raises(bvlos.InputError, match=r"no mission named 'nope' \(missions: 'along-row-3'\)"):
        pareto_front(small_plan, "nope")


def test_cli_pareto_writes_the_front(tmp_path: Path, capsys, monkeypatch) -> None:
    area = write_small_area(tmp_path / "src", [OK_MISSION], extra="[risk]\nmax_fatality_rate_per_hour = false\n")
    monkeypatch.chdir(tmp_path)
    assert main(["-q", "pareto", str(area), "--mission", OK_MISSION[0]]) == 0
    path = tmp_path / "build" / "small-pareto-along-row-3" / "pareto_along-row-3.geojson"
    data = json.loads(path.read_text())
    assert data["type"] == "FeatureCollection" and data["mission"] == OK_MISSION[0]
    assert [f["name"] for f in data["factors"]] == ["expected_fatalities", "link_reliability", "handovers", "length_m"]
    props = [f["properties"] for f in data["features"]]
    assert [p["rank"] for p in props] == list(range(len(props)))
    assert all(p["status"] == "ok" and p["weights"] for p in props)
    weights = {"ground_safeness", "link_reliability", "handover", "distance_per_km", "climb_per_100m"}
    assert set(props[0]["weights"][0]) == weights
    assert_non_dominated(props)
    assert (path.parent / "routes.geojson").exists()  # the folder stays one bvlos run
    for p in props:  # one name, one quantity: the flown line's factors are flown_*, the cell path's the paper's
        flown = [p[f"flown_{k}"] for k in ("ground_safeness", "link_reliability", "handover_success")]
        assert math.prod(flown) == pytest.approx(p["flown_dependability"], rel=1e-9)
        cell = [p[k] for k in ("ground_safeness", "link_reliability", "handover_success")]
        assert math.prod(cell) == pytest.approx(p["dependability"], rel=1e-9)


def test_cli_pareto_unknown_mission_exit_2(tmp_path: Path, capsys) -> None:
    area = write_small_area(tmp_path / "src", [OK_MISSION])
    assert main(["pareto", str(area), "--mission", "nope", "--out", str(tmp_path / "out")]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "no mission named 'nope'" in err
    assert not (tmp_path / "out").exists()
