"""Vertical frames of the written files: with a DEM (flown lines with ``ground_amsl``) and over flat ground.

The flown lines are the small area's, planned by bvlos, given a ground by hand: a slope rising 0.2 m per metre
east, ``ground(x) = 10 + 0.2 (x - x0)`` metres AMSL. Every expected value is worked out here without the code under
test: positions with the conftest's own pyproj transformer, the EGM96 undulation by bilinear interpolation of
PROJ's grid GeoTIFF read with rasterio (`egm96_by_hand`), the altitudes AMSL as altitude above ground plus
``ground(x)``. The ``.plan`` is checked against the rules QGroundControl's loader applies
(`check_qgc_plan`), the ``.waypoints`` through pymavlink.
"""

from __future__ import annotations

import dataclasses
import json
import math
import xml.etree.ElementTree as ET
from pathlib import Path
from typing import Any

import numpy as np
import pytest
import rasterio
from pymavlink import mavwp
from pyproj import Transformer

import bvlos
from bvlos.datums import use_geoid_grids
from bvlos.plan.flight import FlownLine
from bvlos.workflow.area_plan import AreaPlan
from conftest import OK_MISSION, SMALL_CRS, SMALL_X0, TO_LONLAT, with_ground, write_small_area

OPERATIONAL = '[flight]\npreset = "operational"\nzone_buffer_m = 10\n'  # the small area's dark corner stays outside
#: A mission of the small area without a route (tests/test_outputs.py).
NO_TOWER = ("to-the-dark-corner", (3, 3, 20.0), (18, 12, 20.0))
FROM_LONLAT = Transformer.from_crs("EPSG:4326", SMALL_CRS, always_xy=True)

#: QGroundControl's AltitudeFrame (QGroundControlQmlGlobal.h) and the MAV_FRAME each one is sent in
#: (SimpleMissionItem::_altitudeFrameChanged): relative 1 -> 3, absolute 2 -> 0, calculated above terrain 3 -> 0
#: (param7 = AMSLAltAboveTerrain), terrain 4 -> 10.
QGC_MODE_FRAMES = {1: {3}, 2: {0}, 3: {0}, 4: {10}}


def ground(x: np.ndarray | float) -> np.ndarray:
    """The hand-made terrain: metres AMSL, rising 0.2 m per metre east of the box's west edge."""
    return 10.0 + 0.2 * (np.asarray(x, dtype=float) - SMALL_X0)


@pytest.fixture(scope="module")
def geoid_grid() -> Path:
    from conftest import real_data_dir

    data = real_data_dir()
    folder = None if data is None else data / "geoid"
    if folder is None or not (folder / "us_nga_egm96_15.tif").is_file():
        pytest.skip("the EGM96 grid us_nga_egm96_15.tif is not in ../shared/data/geoid")
    use_geoid_grids(folder)
    return folder / "us_nga_egm96_15.tif"


def egm96_by_hand(grid_tif: Path, lon: float, lat: float) -> float:
    """EGM96 N at (lon, lat), metres: bilinear between the four nodes around the point of PROJ's grid GeoTIFF
    (pixel-is-point: the nodes are the pixel centres)."""
    with rasterio.open(grid_tif) as src:
        col, row = ~src.transform * (lon, lat)
        col, row = col - 0.5, row - 0.5
        c0, r0 = int(math.floor(col)), int(math.floor(row))
        window = rasterio.windows.Window(c0, r0, 2, 2)
        v = src.read(1, window=window).astype(float)
    fc, fr = col - c0, row - r0
    return float(v[0, 0] * (1 - fc) * (1 - fr) + v[0, 1] * fc * (1 - fr) + v[1, 0] * (1 - fc) * fr + v[1, 1] * fc * fr)


def on_slope(line: FlownLine) -> FlownLine:
    return with_ground(line, ground(line.points[:, 0]))


@pytest.fixture(scope="module")
def plans(tmp_path_factory: pytest.TempPathFactory) -> tuple[AreaPlan, AreaPlan]:
    """The small area planned (one mission with a route, one without), and the same plan with its flown lines on
    the slope."""
    base = tmp_path_factory.mktemp("frames")
    flat = bvlos.plan_area(write_small_area(base / "src", [OK_MISSION, NO_TOWER], extra=OPERATIONAL))
    results = tuple(
        dataclasses.replace(r, flown=None if r.flown is None else on_slope(r.flown)) for r in flat.planning.results
    )
    dem = dataclasses.replace(flat, planning=dataclasses.replace(flat.planning, results=results))
    return flat, dem


@pytest.fixture(scope="module")
def written(plans, geoid_grid, tmp_path_factory) -> tuple[Path, Path]:
    """Both plans written: (flat folder, DEM folder)."""
    flat, dem = plans
    base = tmp_path_factory.mktemp("frames_out")
    bvlos.write_outputs(flat, base / "flat")
    bvlos.write_outputs(dem, base / "dem")
    return base / "flat", base / "dem"


def read(path: Path) -> dict[str, Any]:
    return json.loads(path.read_text(encoding="utf-8"))


def the_line(plans) -> FlownLine:
    (line,) = [r.flown for r in plans[0].planning.results if r.flown is not None]
    return line


# --- GeoJSON -------------------------------------------------------------------------------------------


def test_flat_geojson_keeps_altitudes_above_ground_and_its_statement(written):
    flat, _ = written
    for name in ("routes", "segments", "points"):
        doc = read(flat / f"{name}.geojson")
        assert "the third coordinate is the altitude in metres above the ground" in doc["altitude"]
        assert "vertical_frame" not in doc
        for feat in doc["features"]:
            assert "altitude_agl_m" not in feat["properties"] and "altitude_amsl_m" not in feat["properties"]


def test_routes_geojson_with_a_dem_holds_ellipsoidal_heights(plans, written, geoid_grid):
    line = the_line(plans)
    doc = read(written[1] / "routes.geojson")
    assert doc["vertical_frame"] == {
        "coordinates": "WGS 84 ellipsoidal height", "units": "m", "amsl_datum": "EGM96",
        "geoid_grid": "us_nga_egm96_15.tif",
    }  # fmt: skip
    assert "WGS 84 ellipsoid (RFC 7946)" in doc["altitude"] and "EGM96" in doc["altitude"]
    (feat,) = [f for f in doc["features"] if f["geometry"] is not None]
    coords, props = feat["geometry"]["coordinates"], feat["properties"]
    assert len(coords) == len(line.points)
    agl = line.points[:, 2]
    amsl = agl + ground(line.points[:, 0])
    assert props["altitude_agl_m"] == pytest.approx(agl, abs=0.006)
    assert props["altitude_amsl_m"] == pytest.approx(amsl, abs=0.006)
    for (lon, lat, h), p, up in zip(coords, line.points, amsl, strict=True):
        elon, elat = TO_LONLAT.transform(p[0], p[1])
        assert (lon, lat) == (pytest.approx(elon, abs=1e-7), pytest.approx(elat, abs=1e-7))
        n = egm96_by_hand(geoid_grid, elon, elat)
        assert 17.8 < n < 18.0  # EGM96 in Helsinki: 17.9 m
        assert h == pytest.approx(up + n, abs=0.006)
    # the goal lies 100 m east of the start: 20 m higher ground, the same height above it
    assert props["altitude_amsl_m"][-1] - props["altitude_amsl_m"][0] == pytest.approx(
        20.0 + agl[-1] - agl[0], abs=0.011
    )


def test_segments_and_points_with_a_dem(plans, written, geoid_grid):
    line = the_line(plans)
    amsl = line.points[:, 2] + ground(line.points[:, 0])
    seg = read(written[1] / "segments.geojson")
    assert seg["vertical_frame"]["coordinates"] == "WGS 84 ellipsoidal height"
    assert len(seg["features"]) == len(line.points) - 1
    for i, feat in enumerate(seg["features"]):
        props = feat["properties"]
        assert props["altitude_agl_m"] == pytest.approx(line.points[i : i + 2, 2], abs=0.006)
        assert props["altitude_amsl_m"] == pytest.approx(amsl[i : i + 2], abs=0.006)
        assert props["altitude_m"] == pytest.approx(line.points[i, 2], abs=0.006)  # still above ground
        if not feat["geometry"]["coordinates"]:  # a vertical leg: no extent in plan view, its column in properties
            assert "column_lon" in props and line.points[i, 0] == line.points[i + 1, 0]
            continue
        for (lon, lat, h), up in zip(feat["geometry"]["coordinates"], amsl[i : i + 2], strict=True):
            assert h == pytest.approx(up + egm96_by_hand(geoid_grid, lon, lat), abs=0.006)
    pts = read(written[1] / "points.geojson")
    assert pts["vertical_frame"]["amsl_datum"] == "EGM96"
    routed = [f for f in pts["features"] if f["properties"]["mission"] == OK_MISSION[0]]
    start, goal = routed[0], routed[-1]
    assert (start["properties"]["kind"], goal["properties"]["kind"]) == ("start", "goal")
    for feat, i in ((start, 0), (goal, len(line.points) - 1)):
        props = feat["properties"]
        assert props["altitude_agl_m"] == pytest.approx(line.points[i, 2], abs=0.006)
        assert props["altitude_amsl_m"] == pytest.approx(amsl[i], abs=0.006)
        lon, lat, h = feat["geometry"]["coordinates"]
        assert h == pytest.approx(amsl[i] + egm96_by_hand(geoid_grid, lon, lat), abs=0.006)
    # a mission without a route and no terrain to stand its points on: no height, never a height above ground
    unrouted = [f for f in pts["features"] if f["properties"]["mission"] == NO_TOWER[0]]
    assert unrouted and all(len(f["geometry"]["coordinates"]) == 2 for f in unrouted)
    assert all(f["properties"]["altitude_amsl_m"] is None for f in unrouted)


def test_unrouted_points_stand_on_the_terrain(plans, geoid_grid):
    from bvlos.export.vectors import points_geojson, route_legs

    class Ground:  # the DEM surface as Terrain.ground_at gives it: 7 m AMSL everywhere
        def ground_at(self, x, y, crs):
            return np.full(np.shape(x), 7.0)

    _, dem = plans
    part = dem.area_layers
    results = list(dem.planning.results)
    legs = route_legs(results, part.cube_towers, 1.0 - part.layers.risk, part.grid.cell_size)
    ids = part.towers.table["tower_id"].to_numpy()
    doc = points_geojson(results, legs, part.grid, ids, Ground())
    for feat in (f for f in doc["features"] if f["properties"]["mission"] == NO_TOWER[0]):
        lon, lat, h = feat["geometry"]["coordinates"]
        agl = feat["properties"]["altitude_agl_m"]
        assert feat["properties"]["altitude_amsl_m"] == pytest.approx(agl + 7.0)
        assert h == pytest.approx(agl + 7.0 + egm96_by_hand(geoid_grid, lon, lat), abs=0.006)


def test_one_file_holds_one_vertical_frame(plans):
    from bvlos.export.geojson import routes_geojson

    flat, dem = plans
    mixed = [dem.planning.results[0], dataclasses.replace(dem.planning.results[0], flown=the_line(plans))]
    with pytest.raises(ValueError, match=r"1 of 2 flown lines have no ground_amsl; .* one vertical frame"):
        routes_geojson(mixed, flat.area_layers.grid, flat.area_layers.towers, flat.area.drone)


def test_verify_reads_the_altitudes_above_ground_of_a_dem_routes_geojson(plans, written):
    from bvlos.workflow.verify import read_flown_lines

    line = the_line(plans)
    lines = read_flown_lines(written[1] / "routes.geojson", plans[0].area_layers.grid)
    (read_back,) = [f for f in lines if f.mission == OK_MISSION[0]]
    assert read_back.points[:, 2] == pytest.approx(line.points[:, 2], abs=0.006)  # not the ellipsoidal heights


# --- QGroundControl .plan ------------------------------------------------------------------------------


def check_qgc_plan(doc: dict[str, Any]) -> None:
    """The rules QGroundControl's plan loader applies (PlanMasterController / MissionController::_loadJsonMissionFileV2,
    SimpleMissionItem::load, MissionItem::load; docs.qgroundcontrol.com "Plan File Format")."""
    assert doc["fileType"] == "Plan" and doc["version"] == 1 and isinstance(doc["groundStation"], str)
    mission = doc["mission"]
    assert mission["version"] == 2
    assert all(isinstance(mission[k], int) for k in ("firmwareType", "vehicleType", "globalPlanAltitudeMode"))
    assert all(isinstance(mission[k], int | float) for k in ("cruiseSpeed", "hoverSpeed"))
    home = mission["plannedHomePosition"]  # JsonHelper::loadGeoCoordinate, altitude required
    assert len(home) == 3 and all(isinstance(v, int | float) and math.isfinite(v) for v in home)
    assert mission["items"], "a plan holds at least one mission item"
    modes = set()
    for item in mission["items"]:
        assert item["type"] == "SimpleItem" and isinstance(item["autoContinue"], bool)
        assert isinstance(item["command"], int) and isinstance(item["frame"], int) and isinstance(item["doJumpId"], int)
        params = item["params"]
        assert len(params) == 7 and all(p is None or isinstance(p, int | float) for p in params)
        keys = {"AltitudeMode", "Altitude", "AMSLAltAboveTerrain"} & set(item)
        if not keys:
            assert item["frame"] == 2  # bvlos's items without a position: MAV_FRAME_MISSION
            continue
        assert len(keys) == 3, "SimpleItem::load: AltitudeMode, Altitude and AMSLAltAboveTerrain come together"
        mode, alt = item["AltitudeMode"], item["Altitude"]
        assert isinstance(mode, int) and isinstance(alt, int | float)
        assert item["AMSLAltAboveTerrain"] is None or isinstance(item["AMSLAltAboveTerrain"], int | float)
        assert item["frame"] in QGC_MODE_FRAMES[mode], (mode, item["frame"])
        if mode in (1, 2):  # not a terrain mode: the altitude sent is param7, which must be the item's Altitude
            assert params[6] is not None and math.isfinite(params[6]) and params[6] == alt
        modes.add(mode)
    if len(modes) == 1:
        assert mission["globalPlanAltitudeMode"] == modes.pop()


def test_plan_with_a_dem_is_absolute_amsl(plans, written):
    line = the_line(plans)
    (path,) = (written[1] / "plans").glob("*.plan")
    doc = read(path)
    check_qgc_plan(doc)
    mission, meta = doc["mission"], doc["bvlos"]
    assert mission["globalPlanAltitudeMode"] == 2
    home_amsl = line.home_altitude_m + float(ground(line.points[0, 0]))
    assert mission["plannedHomePosition"][2] == pytest.approx(home_amsl, abs=1e-3)
    assert meta["home_amsl_m"] == pytest.approx(home_amsl, abs=1e-3)
    assert meta["planned_home_altitude"] == "metres above mean sea level (EGM96)"
    assert "MAV_FRAME_GLOBAL (0)" in meta["altitude_frame"]
    positioned = [it for it in mission["items"] if "AltitudeMode" in it]
    assert positioned and all(it["frame"] == 0 and it["AltitudeMode"] == 2 for it in positioned)
    agl = meta["item_altitudes_agl_m"]
    assert len(agl) == len(mission["items"])
    for it, a in zip(mission["items"], agl, strict=True):
        if "AltitudeMode" not in it:
            assert a is None
            continue
        lat, lon = it["params"][4], it["params"][5]
        x, _ = FROM_LONLAT.transform(lon, lat)
        assert it["Altitude"] == pytest.approx(a + float(ground(x)), abs=2e-3)  # AMSL = AGL + the ground there
    take_off, land = mission["items"][0], mission["items"][-1]
    assert take_off["command"] == 22 and land["command"] == 21
    assert land["Altitude"] == pytest.approx(line.landing_altitude_m + float(ground(line.points[-1, 0])), abs=1e-3)


def test_flat_plan_is_relative_and_says_its_home_altitude_is_not_amsl(plans, written):
    (path,) = (written[0] / "plans").glob("*.plan")
    doc = read(path)
    check_qgc_plan(doc)
    mission, meta = doc["mission"], doc["bvlos"]
    assert mission["globalPlanAltitudeMode"] == 1
    assert all(it["frame"] == 3 for it in mission["items"] if "AltitudeMode" in it)
    assert mission["plannedHomePosition"][2] == the_line(plans).home_altitude_m
    assert (
        meta["planned_home_altitude"].startswith("metres above the ground (no DEM")
        and "not AMSL" in (meta["planned_home_altitude"])
    )
    assert "home_amsl_m" not in meta and "item_altitudes_agl_m" not in meta


def test_check_qgc_plan_catches_inconsistent_items(written):
    (path,) = (written[1] / "plans").glob("*.plan")
    doc = read(path)
    item = next(it for it in doc["mission"]["items"] if "AltitudeMode" in it)
    item["frame"] = 3  # absolute mode sent in the relative frame
    with pytest.raises(AssertionError):
        check_qgc_plan(doc)
    item["frame"], item["params"][6] = 0, item["Altitude"] + 1.0
    with pytest.raises(AssertionError):
        check_qgc_plan(doc)


# --- .waypoints and KML --------------------------------------------------------------------------------


def load_waypoints(path: Path) -> list[Any]:
    loader = mavwp.MAVWPLoader()
    loader.load(str(path))
    return [loader.wp(i) for i in range(loader.count())]


def test_waypoints_with_a_dem_are_absolute_and_home_is_amsl(plans, written):
    line = the_line(plans)
    (dem_path,) = (written[1] / "plans").glob("*.waypoints")
    (flat_path,) = (written[0] / "plans").glob("*.waypoints")
    dem, flat = load_waypoints(dem_path), load_waypoints(flat_path)
    assert [w.command for w in dem] == [w.command for w in flat]
    home = dem[0]
    assert home.seq == 0 and home.frame == 0
    assert home.z == pytest.approx(line.home_altitude_m + float(ground(line.points[0, 0])), abs=1e-3)
    assert flat[0].frame == 0 and flat[0].z == line.home_altitude_m  # flat: the home's height above ground
    for d, f in zip(dem[1:], flat[1:], strict=True):
        if f.frame == 2:  # no position
            assert d.frame == 2
            continue
        assert (f.frame, d.frame) == (3, 0)
        x, _ = FROM_LONLAT.transform(d.y, d.x)
        # the same point: relative to home over flat ground, AMSL over the slope
        assert d.z - float(ground(x)) == pytest.approx(f.z + line.home_altitude_m, abs=2e-3)


def test_kml_with_a_dem_is_absolute(plans, written):
    line = the_line(plans)
    ns = {"k": "http://www.opengis.net/kml/2.2"}
    for folder, mode, expected in (
        (written[0], "relativeToGround", line.points[:, 2]),
        (written[1], "absolute", line.points[:, 2] + ground(line.points[:, 0])),
    ):
        (mark,) = ET.parse(folder / "plans" / "routes.kml").getroot().findall(".//k:Placemark", ns)
        assert mark.find(".//k:altitudeMode", ns).text == mode
        coords = [tuple(map(float, c.split(","))) for c in mark.find(".//k:coordinates", ns).text.split()]
        assert [c[2] for c in coords] == pytest.approx(expected, abs=0.006)
