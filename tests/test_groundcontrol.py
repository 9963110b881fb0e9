"""Exports for ground-control software: QGroundControl .plan, MAVLink WPL 110, KML."""

from __future__ import annotations

import json
import xml.etree.ElementTree as ET

import geopandas as gpd
import numpy as np
import pytest
import shapely
from pyproj import CRS

from bvlos.cli import main
from bvlos.config.area import Mission
from bvlos.export.groundcontrol import (
    fence_polygons,
    file_stem,
    kml_document,
    qgc_plan,
    turning_points,
    wpl_text,
)
from bvlos.grid import Grid
from bvlos.pipeline.missions import MissionResult
from bvlos.plan.route import Route
from conftest import OK_MISSION, cell_lonlat, write_small_area

# the small area of conftest.py: 20 x 20 cells of 10 m from (385000, 6672000), UTM 35N, 4 levels
GRID = Grid.from_bounds([385000, 6672000, 385200, 6672200], CRS.from_epsg(32635), 10.0, 40.0)


def route_through(cells: list[tuple[int, int, int]]) -> Route:
    c = np.array(cells, dtype=np.int64)
    return Route(cells=c, towers=np.zeros(len(c), np.int64), dependability=0.25, cost=float(np.log(4)),
                 weighted_cost=float(np.log(4)), ground_safeness=1.0, link_reliability=0.5, handover_success=0.5,
                 handovers=0, vertices=np.zeros(0, np.int64))  # fmt: skip


# east 3 cells, climb one level, then north-east twice: turns at indices 3 and 4
CELLS = [(3, 3, 2), (4, 3, 2), (5, 3, 2), (6, 3, 2), (7, 3, 3), (8, 2, 3), (9, 1, 3)]


def test_turning_points():
    assert turning_points(np.array(CELLS)).tolist() == [0, 3, 4, 6]
    assert turning_points(np.array(CELLS[:2])).tolist() == [0, 1]
    assert turning_points(np.array([(1, 1, 1), (2, 2, 2), (3, 3, 3)])).tolist() == [0, 2]


def test_qgc_plan_items_in_lat_lon_order():
    plan = qgc_plan(route_through(CELLS), GRID, cruise_speed_mps=12.0)
    assert plan["fileType"] == "Plan" and plan["version"] == 1 and plan["mission"]["version"] == 2
    assert plan["mission"]["cruiseSpeed"] == 12.0
    items = plan["mission"]["items"]
    assert [i["command"] for i in items] == [22, 16, 16, 16]  # take-off, then the three later turning points
    assert [i["frame"] for i in items] == [3, 3, 3, 3]
    assert [i["params"][6] for i in items] == [20.0, 20.0, 30.0, 30.0]  # level 2 = 20 m, level 3 = 30 m
    # params 5 and 6 are lat, lon (not lon, lat), at cell centres
    for item, (x, y, _) in zip(items, [CELLS[0], CELLS[3], CELLS[4], CELLS[6]], strict=True):
        lon, lat = cell_lonlat(x, y)
        assert item["params"][4] == pytest.approx(lat, abs=1e-8) and item["params"][5] == pytest.approx(lon, abs=1e-8)
    home = plan["mission"]["plannedHomePosition"]
    assert home[:2] == [items[0]["params"][4], items[0]["params"][5]]
    assert [i["doJumpId"] for i in items] == [1, 2, 3, 4]


def test_wpl_110():
    lines = wpl_text(route_through(CELLS), GRID).splitlines()
    assert lines[0] == "QGC WPL 110"
    rows = [line.split("\t") for line in lines[1:]]
    assert all(len(r) == 12 for r in rows)
    assert [r[0] for r in rows] == ["0", "1", "2", "3", "4"]
    assert rows[0][1:4] == ["1", "0", "16"] and rows[0][10] == "0.00"  # home, absolute frame, on the ground
    assert [r[3] for r in rows[1:]] == ["22", "16", "16", "16"] and {r[2] for r in rows[1:]} == {"3"}
    lon, lat = cell_lonlat(9, 1)
    assert float(rows[-1][8]) == pytest.approx(lat, abs=1e-8) and float(rows[-1][9]) == pytest.approx(lon, abs=1e-8)
    assert rows[-1][10] == "30.00"


def test_kml_skips_missions_without_route():
    ok = MissionResult(Mission("a & b", (0, 0, 0), (0, 0, 0)), (3, 3, 2), (9, 1, 3), route=route_through(CELLS))
    none = MissionResult(Mission("none", (0, 0, 0), (0, 0, 0)), (3, 3, 2), (9, 1, 3), reason="no tower")
    root = ET.fromstring(kml_document([ok, none], GRID))
    ns = {"k": "http://www.opengis.net/kml/2.2"}
    (mark,) = root.findall(".//k:Placemark", ns)
    assert mark.find("k:name", ns).text == "a & b"
    assert mark.find(".//k:altitudeMode", ns).text == "relativeToGround"
    coords = [tuple(map(float, c.split(","))) for c in mark.find(".//k:coordinates", ns).text.split()]
    assert len(coords) == 4 and coords[0][2] == 20.0 and coords[-1][2] == 30.0


def test_fence_keeps_only_full_height_blocking_zones():
    box = shapely.box(*GRID.bbox_wgs84())
    inner = shapely.box(*shapely.affinity.scale(box, 0.5, 0.5).bounds)
    zones = gpd.GeoDataFrame(
        {"blocks": [True, True, False, True], "lower_m": [np.nan, 50.0, np.nan, 0.0],
         "upper_m": [np.nan, np.nan, np.nan, 1000.0]},
        geometry=[inner, inner, inner, box.buffer(0.01)], crs="EPSG:4326",
    )  # fmt: skip
    fence = fence_polygons(zones, GRID)
    # the first (every level) and the last (0-1000 m, clipped to the box); not the 50 m-up zone, not the allowed one
    assert len(fence) == 2
    assert fence[0].equals(inner) and fence[1].area == pytest.approx(box.area)


def test_file_stem():
    assert file_stem("Kamppi → Kaisaniemi #2") == "Kamppi_Kaisaniemi_2"
    assert file_stem("///") == "mission"


def test_cli_writes_plans(tmp_path, capsys):
    area = write_small_area(tmp_path / "src", [OK_MISSION, ("along row 3", (3, 3, 30.0), (13, 3, 30.0))])
    assert main(["-q", "route", str(area), "--out", str(tmp_path / "out")]) == 0
    plans = tmp_path / "out" / "plans"
    assert sorted(p.name for p in plans.iterdir()) == [
        "along-row-3.plan",
        "along-row-3.waypoints",
        "along_row_3.plan",
        "along_row_3.waypoints",
        "routes.kml",
    ]
    plan = json.loads((plans / "along-row-3.plan").read_text())
    # the small area's no-fly zone blocks every level: it is the geofence's exclusion polygon
    assert len(plan["geoFence"]["polygons"]) == 1 and plan["geoFence"]["polygons"][0]["inclusion"] is False
