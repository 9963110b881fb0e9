"""The flown line (plan/flight.py) and the flight stage end to end on the small area (docs/model.md §9)."""

from __future__ import annotations

import json
import math

import numpy as np
import pytest
from pyproj import CRS

import bvlos
from bvlos.plan.flight import CRUISE, LANDING, TAKEOFF, Column, cube_to_grid, flown_line, self_crossings
from bvlos.plan.smoothing import LineCost
from conftest import SMALL_CELL, SMALL_X0, SMALL_Y1, write_small_area

GRID = bvlos.Grid.from_bounds([0.0, 0.0, 100.0, 50.0], CRS.from_epsg(3067), 10.0, 60.0)


def _cost(split_points: list[list[float]], split_legs: list[int], piece_towers: list[int]) -> LineCost:
    empty_i, empty_f = np.zeros(0, np.int64), np.zeros(0)
    return LineCost(
        weighted_cost=1.0, cost=1.0, dependability=math.exp(-1.0), ground_safeness=1.0, link_reliability=1.0,
        handover_success=1.0, handovers=len(split_legs), length=1.0, cubes=np.zeros((0, 3), np.int64),
        lengths=empty_f, cube_leg=empty_i, towers=empty_i, split_points=np.array(split_points, float).reshape(-1, 3),
        split_legs=np.array(split_legs, np.int64), piece_towers=np.array(piece_towers, np.int64),
    )  # fmt: skip


def test_cube_units_to_grid_coordinates():
    # u = x + ½ at a cell centre, v = y + ½ (rows run south from ymax = 50), w = z (level z flown at z·ℓ)
    np.testing.assert_allclose(cube_to_grid(np.array([[0.5, 0.5, 1.0], [9.5, 4.5, 3.0]]), GRID),
                               [[5.0, 45.0, 10.0], [95.0, 5.0, 30.0]])  # fmt: skip


def test_flown_line_inserts_split_points_and_gives_each_leg_its_tower():
    # waypoints at cells (0,0,3), (4,0,3), (4,4,3); the tower changes at u = 2 on leg 0 and at v = 3 on leg 1
    wp = np.array([[0.5, 0.5, 3.0], [4.5, 0.5, 3.0], [4.5, 4.5, 3.0]])
    cost = _cost([[4.5, 3.0, 3.0], [2.0, 0.5, 3.0]], [1, 0], [7, 8, 9])
    line = flown_line(wp, cost, GRID, takeoff=Column(0, 0, 0.0, 3), landing=Column(4, 4, 12.0, 3))
    # ground, climb to 30 m, split at x = 20, turn at (45, 45), split at y = 20, goal (45, 5), down to the 12 m roof
    np.testing.assert_allclose(line.points, [[5, 45, 0], [5, 45, 30], [20, 45, 30], [45, 45, 30], [45, 20, 30],
                                             [45, 5, 30], [45, 5, 12]])  # fmt: skip
    assert line.waypoint.tolist() == [True, True, False, True, False, True, True]
    assert line.leg_kind.tolist() == [TAKEOFF, CRUISE, CRUISE, CRUISE, CRUISE, LANDING]
    assert line.leg_tower.tolist() == [7, 7, 8, 8, 9, 9]
    assert line.home_altitude_m == 0.0 and line.landing_altitude_m == 12.0
    assert line.length_m == pytest.approx(30 + 40 + 40 + 18)
    assert line.cruise_climb_descent_m() == (0.0, 0.0)
    # 80 m at 10 m/s, 30 m up at 3 m/s, 18 m down at 2 m/s
    assert line.flight_time_s(10.0, 3.0, 2.0) == pytest.approx(8 + 10 + 9)
    assert line.n_waypoints == 5 and line.lowest_cruise_altitude_m == 30.0
    assert line.shortest_cruise_leg_m(inner=False) == pytest.approx(40.0)


def test_self_crossings_of_a_loop():
    loop = np.array([[0, 0, 30], [10, 0, 30], [10, 10, 30], [5, -5, 30]], float)
    assert self_crossings(loop) == 1
    assert self_crossings(np.array([[0, 0, 0], [0, 0, 30], [10, 0, 30], [10, 10, 30], [10, 10, 0]], float)) == 0


OPERATIONAL = '[flight]\npreset = "operational"\nmin_altitude_m = 20\nzone_buffer_m = 5\n'


def test_operational_route_takes_off_and_lands_on_the_ground(tmp_path, capsys):
    area = write_small_area(tmp_path / "src", [("row", (2, 3, 20.0), (14, 3, 20.0))], OPERATIONAL)
    plan = bvlos.plan_area(area)
    (result,) = plan.results
    assert result.status == "ok", result.reason
    line = result.flown
    assert line is not None
    assert line.leg_kind[0] == TAKEOFF and line.leg_kind[-1] == LANDING
    assert line.points[0, 2] == 0.0 and line.points[-1, 2] == 0.0
    assert line.lowest_cruise_altitude_m >= 20.0
    # smoothing: a straight row becomes one cruise leg (split where the tower changes)
    assert line.n_waypoints == 4
    out = tmp_path / "out"
    bvlos.write_outputs(plan, out)
    props = json.loads((out / "routes.geojson").read_text())["features"][0]["properties"]
    assert props["leg_kinds"][0] == "takeoff" and props["leg_kinds"][-1] == "landing"
    assert props["straight_line_m"] == pytest.approx(120.0, abs=0.01)
    assert props["length_m"] == pytest.approx(120.0 + 2 * 20.0, abs=0.01)
    # cruise at 12 m/s, 20 m up at 3 m/s and 20 m down at 2 m/s
    assert props["flight_time_s"] == pytest.approx(120 / 12 + 20 / 3 + 20 / 2, abs=0.1)
    assert props["flown_dependability"] > 0 and props["violations"] == []


def test_cruise_below_the_minimum_altitude_is_raised(tmp_path):
    area = write_small_area(tmp_path / "src", [("low", (2, 3, 10.0), (14, 3, 10.0))], OPERATIONAL)
    (result,) = bvlos.plan_area(area).results
    assert result.start[2] == 2 and result.goal[2] == 2  # 10 m asked, 20 m minimum: level 2
    assert result.flown is not None and result.flown.lowest_cruise_altitude_m == 20.0


def test_takeoff_next_to_a_building_names_its_height_and_the_nearest_clear_point(tmp_path):
    # the 25 m building covers cells (5..6, 5..6); cell (7, 5) lies within the 5 m horizontal clearance
    area = write_small_area(tmp_path / "src", [("wall", (7, 5, 30.0), (14, 3, 30.0))], OPERATIONAL)
    with pytest.raises(bvlos.InputError, match=r"take-off column is not clear: an obstacle 25\.0 m tall stands "
                       r"within the 5 m clearance; the nearest clear point is \[") as err:  # fmt: skip
        bvlos.plan_area(area)
    assert "start_on_roof" not in str(err.value)


def test_roof_takeoff(tmp_path):
    extra = OPERATIONAL.replace("min_altitude_m = 20", "min_altitude_m = 20\nhorizontal_clearance_m = 0")
    area = write_small_area(tmp_path / "src", [("roof", (5, 5, 40.0), (14, 3, 40.0))], extra)
    text = area.read_text().replace('name = "roof"', 'name = "roof"\nstart_on_roof = true')
    area.write_text(text)
    (result,) = bvlos.plan_area(area).results
    assert result.status == "ok", result.reason
    assert result.flown is not None and result.flown.home_altitude_m == 25.0 and result.flown.points[0, 2] == 25.0


def test_paper_preset_flies_the_cell_path(tmp_path):
    area = write_small_area(tmp_path / "src", [("row", (3, 3, 20.0), (13, 3, 20.0))])
    (result,) = bvlos.plan_area(area).results
    assert result.status == "ok" and result.flown is not None and result.route is not None
    # every cell centre is a waypoint, no take-off or landing
    wp = result.flown.points[result.flown.waypoint]
    x = SMALL_X0 + (result.route.cells[:, 0] + 0.5) * SMALL_CELL
    y = SMALL_Y1 - (result.route.cells[:, 1] + 0.5) * SMALL_CELL
    np.testing.assert_allclose(wp, np.column_stack([x, y, result.route.cells[:, 2] * SMALL_CELL]))
    assert (result.flown.leg_kind == CRUISE).all()
