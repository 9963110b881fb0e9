"""Ground risk in real units wired end to end (bvlos.workflow.risk): the rate layer, the budget, route numbers.

The small synthetic area of conftest.py: 20 × 20 cells of 10 m, 4 levels, 1.6 residents in every cell
(16,000 people/km²), one 25 m building over cells (5..6, 5..6), towers along row 3.
"""

from __future__ import annotations

import json
import logging
import math
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest
import rasterio

import bvlos
from bvlos.cli import main
from bvlos.config.risk import RiskSettings
from bvlos.model.descent import critical_area, descent_of
from bvlos.model.sora import building_coverage, fatality_probability_from_energy
from bvlos.workflow.risk import cell_seconds, fatality_rate_layer, line_samples, route_risk
from conftest import OK_MISSION, write_small_area


def small(tmp_path: Path, risk: str | None, missions=(OK_MISSION,)) -> Path:
    extra = "" if risk is None else "[risk]\n" + risk
    return write_small_area(tmp_path / "src", list(missions), extra=extra)


def test_without_risk_nothing_changes(tmp_path: Path) -> None:
    plan = bvlos.plan_area(small(tmp_path, None))
    assert plan.layers.risk_rate is None and plan.layers.risk_blocked is None
    assert plan.results[0].risk is None
    out = tmp_path / "out"
    bvlos.write_outputs(plan, out)
    assert not (out / "layers" / "risk_rate.tif").exists()
    props = json.loads((out / "routes.geojson").read_text())["features"][0]["properties"]
    assert "expected_fatalities" not in props and "igrc" not in props


def test_paper_model_keeps_the_paper_risk_and_turns_it_into_a_rate(tmp_path: Path) -> None:
    paper = bvlos.plan_area(small(tmp_path / "a", None))
    plan = bvlos.plan_area(small(tmp_path / "b", 'model = "paper"\nmax_fatality_rate_per_hour = false\n'))
    np.testing.assert_array_equal(plan.layers.risk, paper.layers.risk)  # docs/model.md §4 exactly
    np.testing.assert_array_equal(plan.layers.free, paper.layers.free)
    # rate = R · 3600·v/ℓ = R · 4320. By hand at z = 1 for 1.6 residents per cell (ρ = 0.016 m⁻²):
    # P_event = 1 - exp(-1e-3/3600 · 10/12) = 2.3148e-7, P_impact = 1 - exp(-0.016 · 0.8) = 0.0127184,
    # P_fatality = 0.025421 (docs/model.md §8), R = 7.4841e-11, rate = 3.2332e-7 per flight hour
    assert plan.layers.risk_rate[0, 10, 10] == pytest.approx(3.2332e-7, rel=2e-3)
    np.testing.assert_allclose(plan.layers.risk_rate, paper.layers.risk * 4320.0, rtol=1e-12)
    np.testing.assert_array_equal(plan.results[0].route.cells, paper.results[0].route.cells)


def test_building_coverage_by_hand() -> None:
    obstacles = np.zeros((5, 5))
    obstacles[0, 0] = 12.0
    beta = building_coverage(obstacles, 10.0, 10.0)  # r = 1 cell: 3 × 3 windows clipped at the edges
    assert beta[0, 0] == pytest.approx(1 / 4)  # window rows 0..1, cols 0..1
    assert beta[0, 1] == pytest.approx(1 / 6)  # rows 0..1, cols 0..2
    assert beta[1, 1] == pytest.approx(1 / 9)
    assert beta[2, 2] == 0.0 and beta[0, 2] == 0.0
    np.testing.assert_array_equal(building_coverage(obstacles, 10.0, 4.0), obstacles > 0)  # r = 0: the cell
    with pytest.raises(ValueError, match="obstacles must be 2-D"):
        building_coverage(np.zeros(3), 10.0, 10.0)


def test_rate_layer_conserves_the_population(tmp_path: Path) -> None:
    """Residents far from the edges, no buildings (β = 0, p_s = 0.25): Σ rate = λ · A_c · P_f · Σρ per level."""
    area = bvlos.read_area(small(tmp_path, ""))
    residents = np.zeros(area.grid.shape)
    residents[8:12, 9:11] = [[3.0, 1.0], [0.5, 2.0], [4.0, 0.0], [1.5, 2.5]]
    rate = fatality_rate_layer(area, residents, np.zeros(area.grid.shape))
    drone, levels = area.aircraft, area.grid.levels
    altitudes = 10.0 * np.arange(1, levels + 1)
    d = descent_of(drone, altitudes, mode="ballistic")
    a_c = critical_area(drone.characteristic_dimension_m, drone.mass_kg, d.impact_speed_mps, d.impact_angle_deg).area_m2
    p_f = fatality_probability_from_energy(0.5 * drone.mass_kg * d.impact_speed_mps**2, 0.25)
    expected = 1e-3 * a_c * p_f * (residents.sum() / 100.0)
    np.testing.assert_allclose(rate.sum(axis=(1, 2)), expected, rtol=1e-12)
    assert (d.distance_m > 10).all()  # the kernel spreads over more than the cell below


def test_ballistic_rate_layer_written_with_units(tmp_path: Path) -> None:
    area = small(tmp_path, "max_fatality_rate_per_hour = false\n")
    out = tmp_path / "out"
    assert main(["-q", "route", str(area), "--out", str(out)]) == 0
    plan = bvlos.plan_area(area)
    with rasterio.open(out / "layers" / "risk_rate.tif") as src:
        assert src.count == 4 and src.dtypes[0] == "float32"
        assert src.descriptions[1] == "level 2: 20 m, fatalities per flight hour"
        assert src.units == ("fatalities per flight hour",) * 4
        np.testing.assert_allclose(src.read(), plan.layers.risk_rate, rtol=1e-6)
    # the graph's risk is the same model per crossing: rate · ℓ/(3600·v)
    np.testing.assert_allclose(plan.layers.risk, plan.layers.risk_rate * 10.0 / (3600.0 * 12.0), rtol=1e-15)


def test_route_numbers_by_brute_force(tmp_path: Path) -> None:
    """Under the paper preset the flown line is the cell path: half of each leg in each of its two cubes."""
    plan = bvlos.plan_area(small(tmp_path, "max_fatality_rate_per_hour = false\n"))
    (result,) = plan.results
    cells, rate = result.route.cells, plan.layers.risk_rate
    expected, seconds = 0.0, 0.0
    for i, (x, y, z) in enumerate(cells.tolist()):
        legs = [math.dist(cells[j], cells[j + 1]) * 10.0 for j in (i - 1, i) if 0 <= j < len(cells) - 1]
        t = sum(legs) / 2.0 / 12.0  # half of each leg at 12 m/s
        expected += rate[z - 1, y, x] * t / 3600.0
        seconds += t
    risk = result.risk
    assert risk["expected_fatalities"] == pytest.approx(expected, rel=1e-12)
    assert risk["max_fatality_rate_per_hour"] == max(rate[z - 1, y, x] for x, y, z in cells.tolist())
    assert risk["max_population_density_per_km2"] == pytest.approx(16000.0, rel=1e-3)
    # the paper preset's drone: 1.1 m and 23 m/s is the 3 m / 35 m/s column; 16,000 /km² is the "< 50,000" row
    assert risk["igrc"] == 7
    np.testing.assert_allclose(cell_seconds(cells, 10.0, 12.0).sum(), seconds, rtol=1e-12)
    # the cell path and the flown line give the same numbers
    assert route_risk(result.route, plan.layers, plan.area) == pytest.approx(risk, rel=1e-12)
    _, sample_seconds = line_samples(result.flown, plan.grid, 12.0, 3.0, 2.0)
    assert sample_seconds.sum() == pytest.approx(result.flown.flight_time_s(12.0, 3.0, 2.0), rel=1e-12)


def test_take_off_and_landing_count_at_their_speeds(tmp_path: Path) -> None:
    """The operational preset: vertical take-off at 3 m/s and landing at 2 m/s, from and to the ground."""
    risk = 'max_fatality_rate_per_hour = false\n[flight]\npreset = "operational"\n'
    plan = bvlos.plan_area(small(tmp_path, risk))
    (result,) = plan.results
    line, rate = result.flown, plan.layers.risk_rate
    cells, seconds = line_samples(line, plan.grid, 12.0, 3.0, 2.0)
    assert seconds.sum() == pytest.approx(line.flight_time_s(12.0, 3.0, 2.0), rel=1e-12)
    # the take-off column from 0 m to the first cruise altitude at 3 m/s, in the cell of the start
    first_cruise = line.points[1, 2]
    takeoff = (cells[:, 0] == 3) & (cells[:, 1] == 3) & (np.arange(len(cells)) < len(cells) // 2)
    assert seconds[takeoff].sum() >= first_cruise / 3.0 - 1e-9
    expected = float((rate[cells[:, 2] - 1, cells[:, 1], cells[:, 0]] * seconds).sum() / 3600.0)
    assert result.risk["expected_fatalities"] == pytest.approx(expected, rel=1e-12)


def test_budget_blocks_cubes_and_the_route_keeps_within_it(tmp_path: Path, caplog) -> None:
    mission = ("detour", (3, 3, 20.0), (12, 3, 10.0))
    open_plan = bvlos.plan_area(small(tmp_path / "a", "max_fatality_rate_per_hour = false\n", [mission]))
    rate, free = open_plan.layers.risk_rate, open_plan.layers.free
    budget = 1.9e-6  # between the rates of this area (about 1e-6 at the north edge, 2.4e-6 in the open east)
    assert open_plan.results[0].risk["max_fatality_rate_per_hour"] > budget  # the open route crosses such cubes
    with caplog.at_level(logging.INFO, logger="bvlos"):
        plan = bvlos.plan_area(small(tmp_path / "b", f"max_fatality_rate_per_hour = {budget}\n", [mission]))
    blocked = free & (rate > budget)
    np.testing.assert_array_equal(plan.layers.risk_blocked, blocked)
    np.testing.assert_array_equal(plan.layers.free, free & ~blocked)
    n_blocked, n_free = int(blocked.sum()), int(free.sum())
    assert n_free == 1512  # 1,600 cubes less 8 in the building (levels 1, 2) and 80 in the zone (4 × 5 cells × 4)
    assert f"risk budget: {n_blocked:,} of 1,512 free cubes blocked (fatality rate above 1.9e-06" in caplog.text
    (result,) = plan.results
    assert result.status == "ok"
    assert result.risk["max_fatality_rate_per_hour"] <= budget
    assert all(rate[z - 1, y, x] <= budget for x, y, z in result.route.cells.tolist())
    assert result.risk["expected_fatalities"] < open_plan.results[0].risk["expected_fatalities"] * 1.5


def test_end_above_the_budget_says_so(tmp_path: Path, capsys) -> None:
    open_plan = bvlos.plan_area(small(tmp_path / "a", "max_fatality_rate_per_hour = false\n"))
    rate, free = open_plan.layers.risk_rate, open_plan.layers.free
    start_rate = rate[1, 3, 3]
    assert start_rate > 1e-6  # the default budget is below the start cube's rate
    area = small(tmp_path / "b", "")
    out = tmp_path / "out"
    assert main(["route", str(area), "--out", str(out)]) == 1
    stdout = capsys.readouterr().out
    assert f"mission 'along-row-3': no route: the start cube [3, 3, 2] has an expected {start_rate:.3g} fatalities" in (
        stdout
    )
    props = json.loads((out / "routes.geojson").read_text())["features"][0]["properties"]
    assert props["status"] == "no_route" and props["expected_fatalities"] is None
    n_blocked = int((free & (rate > 1e-6)).sum())
    assert f"max_fatality_rate_per_hour = 1e-06 blocks {n_blocked:,} of 1,512 free cubes" in props["reason"]


def test_max_igrc_keeps_the_footprint_off_dense_ground(tmp_path: Path, capsys) -> None:
    """16,000 people/km² everywhere is iGRC 7: under max_igrc = 6 every cube lies within the footprint's reach of such
    ground (docs/utm.md), so the planner finds no route and says why (a route's rejection: tests/test_opvolume.py).
    The reach: a flight at the top level 4 (40 m) has its CV top at 40 + 10 (margin) + 3·1 + 10 (vertical contingency)
    = 63 m, the 1:1 buffer; 5 + 5 (FTE + NSE) + 40 (contingency) + 63 = 113 m."""
    area = small(tmp_path, "max_fatality_rate_per_hour = false\nmax_igrc = 6\n")
    out = tmp_path / "out"
    assert main(["route", str(area), "--out", str(out)]) == 1
    stdout = capsys.readouterr().out
    assert (
        "mission 'along-row-3': no route: the start cube [3, 3, 2] lies within the footprint's reach of ground whose "
        "iGRC is above [risk] max_igrc = 6: [risk] max_igrc = 6 over the footprint (113 m around the line) blocks "
        "1,512 of 1,512 free cubes" in stdout
    )
    feature = json.loads((out / "routes.geojson").read_text())["features"][0]
    assert feature["properties"]["status"] == "no_route" and feature["properties"]["footprint_igrc"] is None
    plan = bvlos.plan_area(area)
    assert plan.layers.risk_blocked is not None and plan.layers.risk_blocked.sum() == 1512
    assert not plan.layers.free.any() and not plan.all_routed


def test_risk_settings_reach_the_layer(tmp_path: Path) -> None:
    """Wind moves the impact downwind: with an east wind (from 90°) the rate west of the population rises."""
    area = bvlos.read_area(small(tmp_path, ""))
    residents = np.zeros(area.grid.shape)
    residents[10, 10] = 5.0
    calm = fatality_rate_layer(area, residents, np.zeros(area.grid.shape))
    windy_area = replace(area, risk=RiskSettings(wind_speed_mps=8.0, wind_from_deg=90.0))
    windy = fatality_rate_layer(windy_area, residents, np.zeros(area.grid.shape))
    # a failure east of the people drifts west onto them: the rate's centroid moves east by wind × descent time
    cols = np.arange(area.grid.width)[None, :]
    t = float(descent_of(area.aircraft, 10.0, mode="ballistic").time_s)
    assert (calm[0] * cols).sum() / calm[0].sum() == pytest.approx(10.0, abs=0.02)
    assert (windy[0] * cols).sum() / windy[0].sum() == pytest.approx(10.0 + 8.0 * t / 10.0, abs=0.1)
    assert windy[0].sum() == pytest.approx(calm[0].sum(), rel=1e-12)  # nothing leaves the grid
