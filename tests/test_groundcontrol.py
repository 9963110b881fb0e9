"""Exports for ground-control software (bvlos.export.groundcontrol): QGroundControl .plan, MAVLink WPL 110, KML,
all from the flown line.

The hand-made flown line, on the small area of conftest.py (20 x 20 cells of 10 m from (385000, 6672000), UTM 35N):
take-off column at cell (3, 3) from the ground (or a 20 m roof) to 30 m; cruise east to (8, 3) at 30 m with a tower
split point half way (not a waypoint); north-east to (10, 1) climbing to 40 m; the landing column at (10, 1) down to
the ground. Expected positions come from conftest.cell_lonlat (its own transformer), altitudes by hand.
"""

from __future__ import annotations

import json
import math
import re
import xml.etree.ElementTree as ET
from pathlib import Path

import geopandas as gpd
import numpy as np
import pytest
import shapely
from pymavlink import mavwp
from pyproj import CRS

from bvlos.cli import main
from bvlos.config.area import Mission
from bvlos.config.flight import OPERATIONAL, Flight
from bvlos.config.parameters import DroneProfile
from bvlos.errors import FenceWarning
from bvlos.export.groundcontrol import (
    FenceZones,
    fence_zones,
    flight_plan,
    kml_document,
    mission_items,
    qgc_plan,
    route_fence,
    wpl_text,
    write_ground_control,
)
from bvlos.grid import Grid
from bvlos.plan.flight import CRUISE, LANDING, TAKEOFF, FlownLine
from bvlos.plan.results import MissionResult
from bvlos.plan.route import Route
from bvlos.plan.smoothing import LineCost
from bvlos.plan.verify import Violation
from conftest import OK_MISSION, ROOT, SMALL_CELL, SMALL_X0, SMALL_Y1, cell_lonlat, write_small_area

GRID = Grid.from_bounds([385000, 6672000, 385200, 6672200], CRS.from_epsg(32635), 10.0, 40.0)
OPS = Flight(**OPERATIONAL)  # type: ignore[arg-type]
SPEED = 12.0


def centre(col: float, row: float) -> tuple[float, float]:
    return SMALL_X0 + (col + 0.5) * SMALL_CELL, SMALL_Y1 - (row + 0.5) * SMALL_CELL


def dummy_cost() -> LineCost:
    e = np.zeros(0)
    return LineCost(weighted_cost=1.0, cost=1.0, dependability=math.exp(-1.0), ground_safeness=1.0,
                    link_reliability=math.exp(-1.0), handover_success=1.0, handovers=1, length=1.0,
                    cubes=np.zeros((0, 3), np.int64), lengths=e, cube_leg=e.astype(np.int64),
                    towers=e.astype(np.int64), split_points=np.zeros((0, 3)), split_legs=e.astype(np.int64),
                    piece_towers=np.zeros(2, np.int64))  # fmt: skip


def flown(home: float = 0.0) -> FlownLine:
    (x3, y3), (x8, y8), (x10, y10) = centre(3, 3), centre(8, 3), centre(10, 1)
    points = np.array([
        [x3, y3, home], [x3, y3, 30.0],  # take-off column
        [(x3 + x8) / 2, y3, 30.0],  # tower split point
        [x8, y8, 30.0], [x10, y10, 40.0],  # cruise waypoints
        [x10, y10, 0.0],  # landing column
    ])  # fmt: skip
    return FlownLine(
        points=points, waypoint=np.array([True, True, False, True, True, True]),
        leg_kind=np.array([TAKEOFF, CRUISE, CRUISE, CRUISE, LANDING]), leg_tower=np.array([0, 0, 1, 1, 1]),
        home_altitude_m=home, landing_altitude_m=0.0, cost=dummy_cost(),
    )  # fmt: skip


def result(line: FlownLine, name: str = "a & b", violations: tuple[Violation, ...] = ()) -> MissionResult:
    cells = np.array([[3, 3, 3], [8, 3, 3], [10, 1, 4]], dtype=np.int64)
    route = Route(cells=cells, towers=np.zeros(3, np.int64), dependability=0.25, cost=math.log(4),
                  weighted_cost=math.log(4), ground_safeness=1.0, link_reliability=0.5, handover_success=0.5,
                  handovers=0, vertices=np.zeros(0, np.int64))  # fmt: skip
    mission = Mission(name, (0, 0, 0), (0, 0, 0))
    return MissionResult(mission, (3, 3, 3), (10, 1, 4), route=route, flown=line, violations=violations)


def latlon(item_params, col: float, row: float) -> None:
    lon, lat = cell_lonlat(col, row)
    assert item_params[4] == pytest.approx(lat, abs=1e-8) and item_params[5] == pytest.approx(lon, abs=1e-8)


# --- mission items -----------------------------------------------------------------------------------


def test_items_take_off_speed_waypoints_land():
    items = mission_items(flown(), GRID, cruise_speed_mps=SPEED, end="land")
    # take-off, speed, the two cruise waypoints after the column (not the split point, not the column's top), land
    assert [i.command for i in items] == [22, 178, 16, 16, 21]
    assert [i.frame for i in items] == [3, 2, 3, 3, 3]
    takeoff, speed, w1, w2, land = items
    latlon(takeoff.params, 3, 3)
    assert takeoff.params[6] == 30.0  # to the first cruise altitude
    assert speed.params == (1.0, SPEED, -1.0, 0, 0, 0, 0)  # ground speed, m/s, throttle unchanged, no position
    latlon(w1.params, 8, 3)
    latlon(w2.params, 10, 1)
    assert (w1.params[6], w2.params[6]) == (30.0, 40.0)
    latlon(land.params, 10, 1)
    assert land.params[6] == 0.0  # the ground at the goal, home on the ground
    for item in (takeoff, w1, w2, land):
        assert math.isnan(item.params[3])  # yaw: keep the heading


def test_roof_take_off_altitudes_are_relative_to_home():
    items = mission_items(flown(home=20.0), GRID, cruise_speed_mps=SPEED, end="land")
    # 30 m and 40 m above ground from a 20 m roof: 10 m and 20 m above home; landing on the ground: -20 m
    assert [i.params[6] for i in items if i.has_position] == [10.0, 10.0, 20.0, -20.0]


@pytest.mark.parametrize(("end", "last"), [("rtl", 20), ("loiter", 17), ("none", 16)])
def test_end_items(end, last):
    items = mission_items(flown(), GRID, cruise_speed_mps=SPEED, end=end)
    assert items[-1].command == last
    if end == "rtl":
        assert items[-1].frame == 2 and items[-1].params == (0.0,) * 7
    if end == "loiter":  # at the last waypoint, at its altitude
        latlon(items[-1].params, 10, 1)
        assert items[-1].params[6] == 40.0 and math.isnan(items[-1].params[3])
    assert len(items) == (4 if end == "none" else 5)


def test_bad_arguments():
    with pytest.raises(ValueError, match="cruise_speed_mps"):
        mission_items(flown(), GRID, cruise_speed_mps=0.0, end="land")
    with pytest.raises(ValueError, match="end = 'fly'"):
        mission_items(flown(), GRID, cruise_speed_mps=SPEED, end="fly")
    rejected = result(flown(), violations=(Violation("a", 0, "zone", "enters", 1.0, "too low"),))
    with pytest.raises(ValueError, match="status rejected"):
        flight_plan(rejected, GRID, cruise_speed_mps=SPEED, flight=OPS)


# --- the .plan, as QGroundControl reads it -------------------------------------------------------------


def zone_far_east() -> gpd.GeoDataFrame:
    """A zone over cells (16..19, 15..19) that reaches 300 m beyond the box's east edge (not clipped)."""
    x0, y0 = centre(15.7, 19.5)
    return gpd.GeoDataFrame({"name": ["East"]}, geometry=[shapely.box(x0, y0, x0 + 340, y0 + 45)], crs=GRID.crs)


def test_qgc_plan_structure(tmp_path):
    zones = fence_zones(zone_far_east(), GRID, zone_buffer_m=10.0)
    plan = flight_plan(result(flown()), GRID, cruise_speed_mps=SPEED, flight=OPS, zones=zones)
    text = json.dumps(qgc_plan(plan, cruise_speed_mps=SPEED), allow_nan=False)  # valid JSON, no NaN literal
    doc = json.loads(text)
    assert (doc["fileType"], doc["version"], doc["groundStation"]) == ("Plan", 1, "QGroundControl")
    mission = doc["mission"]
    assert mission["version"] == 2 and mission["cruiseSpeed"] == SPEED and mission["firmwareType"] == 12
    assert {"geoFence", "rallyPoints"} <= set(doc)
    # plannedHomePosition is [lat, lon, altitude] at the start
    home = mission["plannedHomePosition"]
    lon, lat = cell_lonlat(3, 3)
    assert len(home) == 3 and home[0] == pytest.approx(lat, abs=1e-8) and home[1] == pytest.approx(lon, abs=1e-8)
    items = mission["items"]
    assert [i["doJumpId"] for i in items] == list(range(1, len(items) + 1))
    for item in items:
        assert item["type"] == "SimpleItem" and item["autoContinue"] is True and len(item["params"]) == 7
        if item["command"] == 178:
            assert item["frame"] == 2 and item["params"][4:] == [0, 0, 0] and "Altitude" not in item
        else:
            assert item["frame"] == 3 and item["AltitudeMode"] == 1 and item["Altitude"] == item["params"][6]
            assert item["params"][3] is None  # NaN yaw as QGroundControl writes it
    # metadata: the relative frame is only right on flat ground, home on the ground
    meta = doc["bvlos"]
    assert "only on flat ground" in meta["altitude_frame"] and meta["home_surface"] == "ground"
    # the fence: the whole zone, buffered by 10 m, as one exclusion polygon of [lat, lon] vertices
    (poly,) = doc["geoFence"]["polygons"]
    assert poly["inclusion"] is False and 3 <= len(poly["polygon"]) <= 64
    ring = shapely.Polygon([(lon, lat) for lat, lon in poly["polygon"]])
    zone_wgs84 = zone_far_east().to_crs("EPSG:4326").geometry.iloc[0]
    assert ring.covers(zone_wgs84)
    assert ring.bounds[2] > GRID.bbox_wgs84()[2] + 0.004  # reaches far beyond the box: not clipped


def test_roof_home_in_plan_and_metadata():
    plan = flight_plan(result(flown(home=20.0)), GRID, cruise_speed_mps=SPEED, flight=OPS)
    doc = qgc_plan(plan, cruise_speed_mps=SPEED)
    assert doc["mission"]["plannedHomePosition"][2] == 20.0
    assert doc["bvlos"]["home_surface"] == "roof" and doc["bvlos"]["home_altitude_m"] == 20.0
    assert doc["geoFence"]["polygons"] == []


def test_waypoints_through_pymavlink(tmp_path):
    plan = flight_plan(result(flown()), GRID, cruise_speed_mps=SPEED, flight=OPS)
    path = tmp_path / "a.waypoints"
    path.write_text(wpl_text(plan))
    loader = mavwp.MAVWPLoader()
    assert loader.load(str(path)) == 6  # home + take-off, speed, 2 waypoints, land
    wps = [loader.wp(i) for i in range(loader.count())]
    assert [w.command for w in wps] == [16, 22, 178, 16, 16, 21]
    assert [w.frame for w in wps] == [0, 3, 2, 3, 3, 3]
    assert [w.seq for w in wps] == list(range(6))
    for w in (wps[1], wps[3], wps[4], wps[5]):
        assert math.isnan(w.param4)  # yaw NaN, not 0 (north)
    assert wps[0].param4 == 0.0 and wps[0].current == 1
    assert (wps[2].param1, wps[2].param2) == (1.0, SPEED)
    lon, lat = cell_lonlat(10, 1)
    assert wps[4].x == pytest.approx(lat, abs=1e-7) and wps[4].y == pytest.approx(lon, abs=1e-7) and wps[4].z == 40.0


def test_kml_of_ok_flown_lines_only():
    ok = result(flown(), name="a & b")
    rejected = result(flown(), name="bad", violations=(Violation("bad", 1, "zone", "enters", 1.0, "too low"),))
    none = MissionResult(Mission("none", (0, 0, 0), (0, 0, 0)), (3, 3, 2), (9, 1, 3), reason="no tower")
    root = ET.fromstring(kml_document([ok, rejected, none], GRID))
    ns = {"k": "http://www.opengis.net/kml/2.2"}
    (mark,) = root.findall(".//k:Placemark", ns)
    assert mark.find("k:name", ns).text == "a & b"
    assert mark.find(".//k:altitudeMode", ns).text == "relativeToGround"
    coords = [tuple(map(float, c.split(","))) for c in mark.find(".//k:coordinates", ns).text.split()]
    assert [c[2] for c in coords] == [0.0, 30.0, 30.0, 30.0, 40.0, 0.0]  # every point of the flown line


def test_rejected_route_gets_no_plan(tmp_path):
    ok = result(flown(), name="ok")
    bad = result(flown(), name="bad", violations=(Violation("bad", 1, "zone", "enters", 1.0, "too low"),))
    write_ground_control(tmp_path, [ok, bad], GRID, DroneProfile(), OPS)
    assert sorted(p.name for p in tmp_path.iterdir()) == ["ok.plan", "ok.waypoints", "routes.kml"]


# --- the geofence's zones ---------------------------------------------------------------------------


def test_fence_zones_keep_whole_zones_that_block_every_level():
    box = shapely.box(*GRID.bounds)
    inner = shapely.affinity.scale(box, 0.5, 0.5)
    wide = box.buffer(500.0)  # reaches far outside the box
    zones = gpd.GeoDataFrame(
        {"name": ["all", "high", "allowed", "band", "wide"], "blocks": [True, True, False, True, True],
         "lower_m": [np.nan, 50.0, np.nan, 0.0, np.nan], "upper_m": [np.nan, np.nan, np.nan, 1000.0, np.nan]},
        geometry=[inner, inner, inner, inner, wide], crs=GRID.crs,
    ).to_crs("EPSG:4326")  # fmt: skip
    out = fence_zones(zones, GRID, zone_buffer_m=10.0)
    # every level (ground to unlimited, or 0-1000 m over a 40 m ceiling); not the 50 m-up one, not the allowed one
    assert list(out.labels) == ["zone 'all'", "zone 'band'", "zone 'wide'"]
    assert out.raw[2].area == pytest.approx(wide.area, rel=1e-3)  # whole, not clipped at the box
    assert out.buffered[0].area == pytest.approx(inner.buffer(10.0, quad_segs=8).area, rel=1e-3)


def test_zone_near_the_route_is_fenced_unbuffered_and_a_zone_over_budget_warns():
    line = flown()
    y = line.points[0, 1]
    near = shapely.box(SMALL_X0 + 20, y - 30, SMALL_X0 + 120, y - 3)  # 3 m south of the cruise line
    far = shapely.box(SMALL_X0 + 20, y - 130, SMALL_X0 + 120, y - 100)
    zones = FenceZones(
        raw=np.array([near, far], dtype=object),
        buffered=np.array([near.buffer(10.0), far.buffer(10.0)], dtype=object),
        labels=np.array(["zone 'near'", "zone 'far'"], dtype=object),
    )
    fence, left = route_fence(zones, line, Flight(**{**OPERATIONAL, "horizontal_clearance_m": 2.0}), mission="m")
    assert left == [] and len(fence.polygons) == 2
    assert fence.polygons[0].equals(near)  # within the 2 m clearance once buffered: fenced as read
    assert fence.polygons[1].covers(far.buffer(10.0))  # far enough: buffered (by at most 4 vertices more)
    with pytest.warns(FenceWarning, match=r"zone 'near' \(3 m from the route\): .* within the 5 m fence clearance"):
        route_fence(zones, line, OPS, mission="m")  # 5 m: not even the zone as read keeps the clearance
    with pytest.warns(FenceWarning, match=r"mission 'm': geofence leaves out zone 'far' .*fence_max_vertices"):
        flight = Flight(**{**OPERATIONAL, "horizontal_clearance_m": 2.0, "fence_max_vertices": 4})
        fence, left = route_fence(zones, line, flight, mission="m")
    assert len(fence.polygons) == 1 and fence.vertices == 4 and len(left) == 1


# --- through the command line ------------------------------------------------------------------------


def test_cli_writes_plans_of_the_flown_line(tmp_path, capsys):
    flight = '[flight]\npreset = "operational"\nmin_altitude_m = 20\n'
    area = write_small_area(tmp_path / "src", [OK_MISSION, ("along row 3", (3, 3, 30.0), (13, 3, 30.0))], flight)
    assert main(["-q", "route", str(area), "--out", str(tmp_path / "out")]) == 0
    out = tmp_path / "out"
    plans = out / "plans"
    assert sorted(p.name for p in plans.iterdir()) == [
        "along-row-3.plan", "along-row-3.waypoints", "along_row_3.plan", "along_row_3.waypoints", "routes.kml",
    ]  # fmt: skip
    doc = json.loads((plans / "along-row-3.plan").read_text())
    feature = json.loads((out / "routes.geojson").read_text())["features"][0]
    coords = feature["geometry"]["coordinates"]
    items = doc["mission"]["items"]
    # home and take-off at the GeoJSON's first [lon, lat], the LAND at its last one
    assert doc["mission"]["plannedHomePosition"][:2] == pytest.approx([coords[0][1], coords[0][0]], abs=1e-7)
    assert [items[0]["params"][4], items[0]["params"][5]] == pytest.approx([coords[0][1], coords[0][0]], abs=1e-7)
    assert items[-1]["command"] == 21
    assert [items[-1]["params"][4], items[-1]["params"][5]] == pytest.approx([coords[-1][1], coords[-1][0]], abs=1e-7)
    # the small area's no-fly zone blocks every level: the geofence's exclusion polygon
    assert len(doc["geoFence"]["polygons"]) == 1 and doc["geoFence"]["polygons"][0]["inclusion"] is False


@pytest.fixture(scope="module")
def helsinki(tmp_path_factory) -> Path:
    out = tmp_path_factory.mktemp("helsinki") / "out"
    assert main(["-q", "route", str(ROOT / "pipeline" / "areas" / "helsinki.toml"), "--out", str(out)]) == 0
    return out


def test_helsinki_plans_change_speed_and_land_at_the_goal(helsinki):
    features = json.loads((helsinki / "routes.geojson").read_text())["features"]
    assert len(features) == 3
    for feature in features:
        name = feature["properties"]["mission"]
        doc = json.loads((helsinki / "plans" / f"{name}.plan").read_text())
        items = doc["mission"]["items"]
        commands = [i["command"] for i in items]
        assert commands[:2] == [22, 178] and commands[-1] == 21 and set(commands[2:-1]) == {16}
        assert items[1]["params"][:2] == [1.0, 12.0]  # ground speed, helsinki's cruise_speed_mps
        lon, lat, alt = feature["geometry"]["coordinates"][-1]
        assert alt == 0.0 and items[-1]["params"][4:6] == pytest.approx([lat, lon], abs=1e-7)
        # one waypoint per cruise waypoint of the flown line, minus the take-off column's top
        assert len(items) - 3 == feature["properties"]["n_waypoints"] - 3
        fence = doc["geoFence"]["polygons"]
        assert sum(len(p["polygon"]) for p in fence) <= 64 and all(p["inclusion"] is False for p in fence)


def test_helsinki_plans_pass_verify(helsinki, capsys):
    area = ROOT / "pipeline" / "areas" / "helsinki.toml"
    files = [helsinki / "routes.geojson", *sorted((helsinki / "plans").glob("*.plan")),
             *sorted((helsinki / "plans").glob("*.waypoints"))]  # fmt: skip
    assert main(["-q", "verify", str(area), *map(str, files)]) == 0
    out = capsys.readouterr().out
    assert len(re.findall(r"all hold", out)) == 7, out
