"""Legal and operational margins of the operational preset (docs/model.md §9): the ceiling margin, the braking
distance kept from the geofence, and the landing column as the search's goal."""

from __future__ import annotations

from pathlib import Path

import geopandas as gpd
import numpy as np
import pytest
import shapely
from pyproj import CRS

import bvlos
from bvlos.config.drones import DRONE_PRESETS, braking_distance
from bvlos.config.flight import OPERATIONAL
from bvlos.io.area import read_area
from bvlos.plan.flight import CRUISE
from bvlos.plan.search import solve_implicit
from bvlos.plan.verify import build_volumes, verify_line
from bvlos.workflow.layers import cruise_ceiling_m, highest_cruise_level
from bvlos.workflow.missions import build_area_search, check_missions, landing_goals
from bvlos.workflow.stage_runner import AreaStages
from conftest import write_small_area

ROOT = Path(__file__).resolve().parents[1]
CRS_M = CRS.from_epsg(3067)


def test_braking_distance_by_hand():
    # v·t_r + v²/(2a): 12 m/s, 1 s, 4 m/s² -> 12 m before braking + 144 / 8 = 18 m braking
    assert braking_distance(12.0, 1.0, 4.0) == pytest.approx(30.0)
    paper = DRONE_PRESETS["paper"]
    assert paper.braking_distance_m == pytest.approx(30.0)
    # + GNSS 5 m + flight technical error 5 m: the operational zone buffer
    assert paper.contingency_distance_m == pytest.approx(40.0) == OPERATIONAL["zone_buffer_m"]


def _volumes(zone: shapely.Polygon):
    zones = gpd.GeoDataFrame({"name": ["Z"]}, geometry=[zone], crs=CRS_M)
    return build_volumes(None, zones, crs=CRS_M)


def test_verify_reports_a_line_within_the_braking_distance_of_the_fence():
    zone = shapely.box(100.0, 0.0, 200.0, 100.0)
    volumes = _volumes(zone)
    # a cruise leg 20 m west of the zone (x = 80), well outside it: 10 m inside the 30 m braking distance
    line = np.array([[80.0, -50.0, 0.0], [80.0, -50.0, 40.0], [80.0, 150.0, 40.0], [80.0, 150.0, 0.0]])
    found = verify_line("m", line, volumes, fence=[zone], fence_labels=["zone 'Z'"], braking_distance_m=30.0,
                        takeoff_legs=(0,), landing_legs=(-1,))  # fmt: skip
    fence = [v for v in found if v.what == "geofence"]
    assert [v.leg for v in fence] == [1]
    assert fence[0].by_how_much == pytest.approx(10.0) and fence[0].how == "too close sideways"
    assert "passes 20.0 m from zone 'Z' of the geofence, within the braking distance 30.0 m" in fence[0].detail
    assert fence[0].x == pytest.approx(80.0) and 0.0 <= fence[0].y <= 100.0
    assert not [v for v in found if v.what == "zone"]  # the zone itself is not entered
    # 35 m away keeps the braking distance; without a braking distance nothing is checked
    far = line + np.array([-15.0, 0.0, 0.0])
    assert not verify_line("m", far, volumes, fence=[zone], braking_distance_m=30.0)
    assert not verify_line("m", line, volumes, fence=[zone], braking_distance_m=0.0)


def test_verify_reports_a_line_above_the_ceiling_less_its_margin():
    volumes = _volumes(shapely.box(1e4, 1e4, 1e4 + 1, 1e4 + 1))
    line = np.array([[0.0, 0.0, 0.0], [0.0, 0.0, 120.0], [300.0, 0.0, 120.0], [300.0, 0.0, 0.0]])
    found = verify_line("m", line, volumes, ceiling_m=120.0 - 5.0, takeoff_legs=(0,), landing_legs=(-1,))
    assert [(v.what, v.leg, v.how) for v in found] == [("altitude", 1, "too high")]
    assert found[0].by_how_much == pytest.approx(5.0)
    assert "above the ceiling 115.0 m" in found[0].detail
    assert not verify_line("m", line, volumes, ceiling_m=120.0, takeoff_legs=(0,), landing_legs=(-1,))


@pytest.mark.parametrize("path", sorted((ROOT / "pipeline" / "areas").glob("*.toml")), ids=lambda p: p.stem)
def test_ceiling_margin_on_every_embedded_area(path):
    if "shared/data" in path.read_text() and not (ROOT.parent / "shared" / "data").is_dir():
        pytest.skip(f"{path.name} reads the real map data of ../shared/data beside the project, which is absent")
    area = read_area(path)
    flight, grid = area.flight, area.grid
    if flight.preset == "paper":
        assert flight.ceiling_margin_m == 0.0 and highest_cruise_level(grid, 0.0) == grid.levels  # paper: exact
        return
    assert flight.ceiling_margin_m >= 5.0
    top = highest_cruise_level(grid, flight.ceiling_margin_m)
    # the sample areas (120 m, ℓ = 10 m) fly no higher than 110 m: the top cube (115–125 m) is not a cruise cube
    assert top * grid.cell_size <= cruise_ceiling_m(grid, flight.ceiling_margin_m) < (top + 1) * grid.cell_size
    assert top < grid.levels


def _small(tmp_path, missions, extra=""):
    text = '[flight]\npreset = "operational"\nmin_altitude_m = 20\n' + extra
    return write_small_area(tmp_path / "src", missions, text)


def test_ceiling_margin_holds_on_the_synthetic_area(tmp_path):
    # ceiling 40 m, margin 5 m: cruise at most 35 m, so the 40 m asked is flown at 30 m
    plan = bvlos.plan_area(_small(tmp_path, [("top", (2, 3, 40.0), (14, 3, 40.0))]))
    (result,) = plan.results
    assert result.status == "ok", result.reason
    assert plan.layers.max_level == 3 and not plan.layers.free[3:].any()
    line = result.flown
    assert line is not None and result.start[2] == 3
    cruise = np.flatnonzero(line.leg_kind == CRUISE)
    assert line.points[np.r_[cruise, cruise + 1], 2].max() <= 35.0


def _stages(area_path):
    area = read_area(area_path)
    stages = AreaStages(area)
    inputs = stages.read_inputs()
    layers = stages.build_layers(inputs)
    towers = stages.build_area_pairs(layers, stages.build_towers(inputs))
    return area, layers, build_area_search(area, layers, towers)


def test_landing_column_is_the_goal(tmp_path):
    # no ceiling margin: the goal's 40 m is level 4; the cheapest cruise is lower (the towers stand at level 1)
    path = _small(tmp_path, [("down", (2, 3, 20.0), (14, 3, 40.0))], "ceiling_margin_m = 0\n")
    area, layers, search = _stages(path)
    (ends,) = check_missions(area, layers)
    grid = area.grid
    start, goal = int(grid.flat_index(*ends.start)), int(grid.flat_index(*ends.goal))
    # the old goal: the cube at the goal altitude, reached by climbing at the very end
    (old,) = solve_implicit(search, start, [goal])
    assert old is not None and old.cells[-1, 2] == 4 and old.cells[-2, 2] < 4
    # brute force: one search per level of the landing column, the best kept
    column = landing_goals(area, search, ends)
    assert sorted(int(f) // (grid.width * grid.height) + 1 for f in column) == [2, 3, 4]
    brute = min(r.weighted_cost for r in solve_implicit(search, start, column, unreachable="none") if r is not None)
    assert brute < old.weighted_cost
    (result,) = bvlos.plan_area(path).results
    assert result.status == "ok", result.reason
    route, line = result.route, result.flown
    assert route is not None and line is not None
    assert route.weighted_cost == pytest.approx(brute, rel=1e-12)
    assert result.goal[2] < 4 and route.cells[-1, 2] == result.goal[2]
    # no altitude change before the landing: the last cruise leg is level, the landing starts from it
    last = int(np.flatnonzero(line.leg_kind == CRUISE)[-1])
    assert line.points[last, 2] == line.points[last + 1, 2] == result.goal[2] * grid.cell_size
