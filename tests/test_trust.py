"""The catalogue of bad input: every class of input that was silently lost, crashed or got a wrong
message, with the message it gets now. Mostly end to end through ``bvlos route`` on the small synthetic area
of conftest.py (20 x 20 cells of 10 m, 4 levels, EPSG:32635)."""

from __future__ import annotations

import json
import logging
import re
import subprocess
import sys
import warnings
from pathlib import Path

import numpy as np
import pytest
import rasterio
import shapely
from pyproj import CRS

import bvlos
from bvlos.cli import main
from bvlos.config.parse import area_from_dict
from bvlos.errors import (
    BuildingNodeWarning,
    CoverageWarning,
    InputError,
    PartialFeatureWarning,
    ZoneNotPlacedWarning,
)
from bvlos.grid import Grid
from bvlos.io.osm import read_osm_buildings
from bvlos.model.link import visible_pairs
from bvlos.plan.estimate import BYTES_PER_CUBE, BYTES_PER_GROUND_CELL, FIXED_BYTES, count_pairs
from bvlos.workflow.estimate import available_memory, estimate_memory, parse_memory
from bvlos.workflow.inputs import cells_outside
from conftest import ROOT, SMALL_CRS, SMALL_X0, SMALL_Y0, SMALL_Y1, TO_LONLAT, cell_lonlat, write_small_area

OK = ("along-row-3", (3, 3, 20.0), (13, 3, 20.0))


def run(args: list[str], capsys: pytest.CaptureFixture[str]) -> tuple[int, str, str]:
    code = main(args)
    out, err = capsys.readouterr()
    return code, out, err


def refused(area: Path, capsys: pytest.CaptureFixture[str], message: str, *extra: str) -> str:
    """Exit 2, one ``bvlos: error:`` line matching ``message``, nothing written."""
    out = area.parent.parent / "out"
    code, _, stderr = run(["route", str(area), "--out", str(out), *extra], capsys)
    assert code == 2, stderr
    assert len(stderr.strip().splitlines()) == 1 and stderr.startswith("bvlos: error: "), stderr
    assert re.search(message, stderr), stderr
    assert not out.exists()
    return stderr


def zone_file(folder: Path, features: list[dict], crs: str | None = None) -> None:
    doc: dict = {"type": "FeatureCollection", "features": features}
    if crs:
        doc["crs"] = {"type": "name", "properties": {"name": crs}}
    (folder / "nofly.geojson").write_text(json.dumps(doc))


def feature(name: str, geometry: dict, **props: object) -> dict:
    return {"type": "Feature", "properties": {"name": name, **props}, "geometry": geometry}


def square(x0: float, y0: float, side: float) -> dict:
    ring = [[x0, y0], [x0 + side, y0], [x0 + side, y0 + side], [x0, y0 + side], [x0, y0]]
    return {"type": "Polygon", "coordinates": [ring]}


# ------------------------------------------------------------------------------ zones never vanish
def test_zone_file_in_metres_without_crs_is_refused(tmp_path, capsys):
    area = write_small_area(tmp_path / "src", [OK])
    zone_file(area.parent, [feature("harbour", square(SMALL_X0 + 20, SMALL_Y0 + 20, 50))])  # metres, no crs
    refused(
        area,
        capsys,
        r"nofly\.geojson: zone\(s\) 'harbour': coordinates \(first \[385020\.0, 6672020\.0, 385070\.0, 6672070\.0\]\) "
        r"look like metres, but the file's CRS is geographic .*RFC 7946: reproject it to EPSG:4326",
    )


def test_zone_file_in_metres_with_its_crs_is_read(tmp_path, capsys):
    area = write_small_area(tmp_path / "src", [OK])
    # x from 22 to 68 m east of the box's west edge: columns 2..6; y from 22 to 68 m north of its south edge
    # (row 0 is the northern one, the box is 200 m tall): rows 13..17
    zone_file(area.parent, [feature("harbour", square(SMALL_X0 + 22, SMALL_Y0 + 22, 46))], "EPSG:32635")
    code, _, _ = run(["route", str(area), "--out", str(tmp_path / "out")], capsys)
    assert code == 0
    with rasterio.open(tmp_path / "out" / "layers" / "nofly.tif") as src:
        nofly = src.read(1).astype(bool)
    want = np.zeros((20, 20), bool)
    want[13:18, 2:7] = True
    want[15:20, 16:20] = True  # the area's own zone was replaced; this is not it
    want[15:20, 16:20] = False
    assert (nofly == want).all()


def test_zone_at_longitude_500_is_refused(tmp_path, capsys):
    area = write_small_area(tmp_path / "src", [OK])
    zone_file(area.parent, [feature("far", square(500.0, 60.17, 0.01))])
    refused(
        area,
        capsys,
        r"zone\(s\) 'far': coordinates \(first \[500\.0, 60\.17, 500\.01, 60\.18\]\) lie outside "
        r"lon -180\.\.180, lat -90\.\.90",
    )


def test_point_zone_without_radius_is_refused_naming_it(tmp_path, capsys):
    area = write_small_area(tmp_path / "src", [OK])
    lon, lat = cell_lonlat(10, 10)
    zone_file(area.parent, [feature("helipad", {"type": "Point", "coordinates": [lon, lat]})])
    refused(
        area,
        capsys,
        r"zone\(s\) 'helipad' are Point features, which have no area; give polygons, or a "
        r"'radius_m' column",
    )


def test_point_zone_with_radius_is_a_circle(tmp_path, capsys):
    area = write_small_area(tmp_path / "src", [OK])
    lon, lat = cell_lonlat(10, 10)
    # 12 m around the centre of cell (10, 10): the cells within 1 of it in both directions (the nearest
    # point of (12, 10) is 15 m away, of (11, 11) 7.1 m)
    zone_file(area.parent, [feature("helipad", {"type": "Point", "coordinates": [lon, lat]}, radius_m=12)])
    code, _, _ = run(["route", str(area), "--out", str(tmp_path / "out")], capsys)
    assert code == 0
    with rasterio.open(tmp_path / "out" / "layers" / "nofly.tif") as src:
        nofly = src.read(1).astype(bool)
    assert nofly.sum() == 9 and nofly[9:12, 9:12].all()


def test_a_zone_burnt_into_no_cell_warns(monkeypatch):
    """The safety net: a blocking zone that reaches the box but marks no cell is a ZoneNotPlacedWarning."""
    import geopandas as gpd

    from bvlos.ingest import nofly

    grid = Grid.from_bounds([0, 0, 100, 100], CRS.from_epsg(32635), 10, 40)
    zones = gpd.GeoDataFrame({"name": ["lost"]}, geometry=[shapely.box(20, 20, 40, 40)], crs=grid.crs)
    monkeypatch.setattr(nofly, "rasterize", lambda *a, **k: np.zeros(grid.shape, np.uint8))
    with pytest.warns(ZoneNotPlacedWarning, match=r"1 no-fly zone\(s\) \('lost'\) reach the box but block none"):
        nofly.rasterize_nofly(zones, grid)


def test_a_zone_touching_the_box_from_outside_does_not_warn():
    import geopandas as gpd

    from bvlos.ingest.nofly import rasterize_nofly

    grid = Grid.from_bounds([0, 0, 100, 100], CRS.from_epsg(32635), 10, 40)
    zones = gpd.GeoDataFrame({"name": ["beside"]}, geometry=[shapely.box(100, 0, 150, 50)], crs=grid.crs)
    with warnings.catch_warnings():
        warnings.simplefilter("error", ZoneNotPlacedWarning)
        assert not rasterize_nofly(zones, grid).any()


# ------------------------------------------------------------------------------ OSM: the conservative reading
def _osm_xml(tmp_path: Path) -> Path:
    """A tiny extract in UTM 35N metres from (385000, 6672000), with a <bounds> header 100 m x 100 m:

    - node 1 ``building=kiosk`` at (50, 50): a building mapped as a node;
    - node 2 ``building=entrance`` at (20, 20): a door, not a building;
    - way 10 ``building=yes``: a 20 m square (60..80)², of which the extract lacks one corner node (cut);
    - way 11 ``building=house``: only 2 of its nodes in the extract, (10, 80) and (30, 80);
    - relation 20 ``type=multipolygon building=yes``: outer ways 21 (present: (10..40, 40..50) drawn as an open
      U of three sides) and 22 (missing from the extract).
    """
    from pyproj import Transformer

    t = Transformer.from_crs(SMALL_CRS, "EPSG:4326", always_xy=True)

    def ll(x: float, y: float) -> tuple[float, float]:
        lon, lat = t.transform(SMALL_X0 + x, SMALL_Y0 + y)
        return lat, lon

    nodes = {
        1: (50, 50),
        2: (20, 20),
        101: (60, 60),
        102: (80, 60),
        103: (80, 80),  # 104 (60, 80) missing
        111: (10, 80),
        112: (30, 80),
        121: (10, 40),
        122: (10, 50),
        123: (40, 50),
        124: (40, 40),
    }
    south, west = ll(0, 0)
    north, east = ll(100, 100)
    lines = [
        '<?xml version="1.0" encoding="UTF-8"?>',
        '<osm version="0.6" generator="test">',
        f'<bounds minlat="{south:.7f}" minlon="{west:.7f}" maxlat="{north:.7f}" maxlon="{east:.7f}"/>',
    ]
    tags = {1: {"building": "kiosk"}, 2: {"building": "entrance"}}
    for nid, (x, y) in nodes.items():
        lat, lon = ll(x, y)
        inner = "".join(f'<tag k="{k}" v="{v}"/>' for k, v in tags.get(nid, {}).items())
        lines.append(f'<node id="{nid}" version="1" lat="{lat:.7f}" lon="{lon:.7f}">{inner}</node>')
    ways = {
        10: ([101, 102, 103, 104, 101], {"building": "yes"}),
        11: ([111, 112, 113, 114, 111], {"building": "house"}),
        21: ([121, 122, 123, 124], {}),
    }
    for wid, (refs, wtags) in ways.items():
        body = "".join(f'<nd ref="{r}"/>' for r in refs) + "".join(f'<tag k="{k}" v="{v}"/>' for k, v in wtags.items())
        lines.append(f'<way id="{wid}" version="1">{body}</way>')
    lines.append(
        '<relation id="20" version="1"><member type="way" ref="21" role="outer"/>'
        '<member type="way" ref="22" role="outer"/><tag k="type" v="multipolygon"/>'
        '<tag k="building" v="yes"/></relation>'
    )
    lines.append("</osm>")
    path = tmp_path / "cut.osm"
    path.write_text("\n".join(lines))
    return path


def test_osm_keeps_what_the_extract_has(tmp_path):
    path = _osm_xml(tmp_path)
    with pytest.warns(PartialFeatureWarning, match=r"2 building way\(s\) cut .* and 1 multipolygon\(s\) assembled"):
        with pytest.warns(BuildingNodeWarning, match=r"1 building\(s\) mapped as a node given a 10 m square"):
            b = read_osm_buildings(path)
    got = dict(zip(zip(b["osm_type"], b["osm_id"], strict=True), b["footprint"], strict=True))
    assert got == {
        ("way", 10): "partial_way",
        ("way", 11): "partial_way",
        ("relation", 20): "partial_relation",
        ("node", 1): "node",
    }
    assert b.attrs["dropped"] == {"building=entrance nodes (not buildings)": 1}
    area = dict(zip(b["osm_id"], b.to_crs(SMALL_CRS).area, strict=True))
    assert area[10] == pytest.approx(200, rel=0.01)  # the three corners present: half the 20 m square
    assert area[11] == pytest.approx(20 * 10 + 2 * 5 * 10, rel=0.01)  # the 20 m wall grown 5 m: 30 m x 10 m
    assert area[20] == pytest.approx(30 * 10, rel=0.01)  # the U closed on itself: (10..40) x (40..50)
    assert area[1] == pytest.approx(100, rel=0.01)  # 10 m x 10 m
    header = b.attrs["extent"]
    assert b.attrs["extent_from"] == "header" and header[0] < header[2] and header[1] < header[3]


def test_osm_strict_reading_drops_and_counts(tmp_path):
    b = read_osm_buildings(_osm_xml(tmp_path), partial_ways=False)
    assert b.empty
    assert b.attrs["dropped"] == {
        "building nodes": 1,
        "building=entrance nodes (not buildings)": 1,
        "incomplete building ways": 2,
        "building relations not assembled": 1,
    }


def test_cells_outside_an_extent_by_brute_force():
    grid = Grid.from_bounds([SMALL_X0, SMALL_Y0, SMALL_X0 + 200, SMALL_Y1], CRS.from_epsg(32635), 10, 40)
    west, south = TO_LONLAT.transform(SMALL_X0 - 50, SMALL_Y0 - 50)
    east, north = TO_LONLAT.transform(SMALL_X0 + 95, SMALL_Y1 + 50)  # the meridian near x = 95 m
    col, row = np.meshgrid(np.arange(20), np.arange(20))
    lon, lat = grid.to_lonlat(*grid.centre_of(col.ravel(), row.ravel()))
    want = int(((lon < west) | (lon > east) | (lat < south) | (lat > north)).sum())
    assert 180 <= want <= 240  # about the eastern half
    assert cells_outside(grid, (west, south, east, north)) == want


def test_a_box_beyond_the_extract_warns(tmp_path, capsys):
    caplog_area = write_small_area(tmp_path / "src", [OK])
    osm = _osm_xml(caplog_area.parent)
    text = caplog_area.read_text().replace('buildings = "buildings.geojson"', f'buildings = "{osm.name}"')
    caplog_area.write_text(text)
    area = bvlos.read_area(caplog_area)
    with pytest.warns(
        CoverageWarning,
        match=r"cut\.osm: 3[0-9]{2} of the box's 400 ground cells .* lie beyond the "
        r"extract's bounding box \(its header\)",
    ):
        bvlos.read_inputs(area)


# ------------------------------------------------------------------------------ memory: refuse up front
def test_estimate_of_the_layers_by_hand():
    area = area_from_dict(
        {
            "name": "t",
            "crs": "EPSG:32635",
            "bounds": [385000, 6672000, 385200, 6672300],
            "cell_size_m": 10,
            "ceiling_m": 40,
            "sources": {"towers": [str(ROOT / "sample_data" / "helsinki" / "scenario_towers.csv")]},
        },
        ROOT / "t.toml",
    )
    est = estimate_memory(area)
    assert (est.cubes, est.ground_cells, est.pairs) == (4 * 30 * 20, 600, 0)
    assert est.total_bytes == FIXED_BYTES + 2400 * BYTES_PER_CUBE + 600 * BYTES_PER_GROUND_CELL


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_paper_pairs_counts_what_visible_pairs_builds(seed):
    rng = np.random.default_rng(seed)
    free = rng.random((5, 17, 23)) < 0.7
    col, row = rng.integers(-6, 29, 40), rng.integers(-6, 23, 40)  # some beyond the edges
    cell, _ = visible_pairs(free, col, row)
    assert count_pairs(free, col, row, "paper") == cell.size


@pytest.mark.parametrize(
    ("text", "size"),
    [("4G", 4 * 2**30), ("512M", 512 * 2**20), ("1.5GiB", 3 * 2**29), ("2000", 2000), ("10kb", 10240), (1e9, 10**9)],
)
def test_parse_memory(text, size):
    assert parse_memory(text) == size


@pytest.mark.parametrize("text", ["lots", "-1G", "0", "4X"])
def test_parse_memory_refuses(text):
    with pytest.raises(InputError, match=r"memory size .*"):
        parse_memory(text)


def test_available_memory_reads_meminfo(tmp_path):
    meminfo = tmp_path / "meminfo"
    meminfo.write_text("MemTotal:       24683540 kB\nMemFree:  100 kB\nMemAvailable:   2048 kB\n")
    assert available_memory(meminfo) == 2048 * 1024
    assert available_memory(tmp_path / "none") is None


@pytest.mark.parametrize(
    ("extra", "message"),
    [
        (
            "cell_size_m = 0.5\nceiling_m = 40",
            # 12.8 M cubes x 52 B + 160,000 ground cells x 100 B + 320 MiB fixed = 970.0 MiB; the arrays (650.0 MiB)
            # must shrink 650.0 / (512 - 320) = 3.386 times: 0.5 m x 3.386^(1/3) x 1.05 = 0.788 m
            r"the plan needs about 970 MiB, more than --max-memory \(512 MiB\): the box is 400 x 400 cells x 80 levels "
            r"of 0\.5 m = 12,800,000 cubes .*give cell_size_m above 0\.788 m",
        ),
        ("cell_size_m = 10\nceiling_m = 1e300", r"the box is 20 x 20 cells x 1e\+299 levels of 10 m = 4e\+301 cubes"),
        ("cell_size_m = 10\nceiling_m = 1e6", r"x 100,000 levels of 10 m = 40,000,000 cubes .*ceiling_m below"),
    ],
)
def test_a_box_too_large_is_refused_before_reading(tmp_path, capsys, extra, message):
    area = write_small_area(tmp_path / "src", [OK])
    text = area.read_text().replace("cell_size_m = 10.0\n", "").replace("ceiling_m = 40\n", extra + "\n")
    area.write_text(text)
    refused(area, capsys, message, "--max-memory", "512M")


def test_too_many_towers_are_refused_once_known(tmp_path, capsys):
    area = write_small_area(tmp_path / "src", [OK])
    rows = ["radio,mcc,net,area,cell,unit,lon,lat"]
    for c in range(20):
        for r in range(20):
            lon, lat = cell_lonlat(c, r)
            rows.append(f"LTE,244,91,1,{c * 20 + r},0,{lon:.8f},{lat:.8f}")
    (area.parent / "towers.csv").write_text("\n".join(rows) + "\n")
    refused(
        area,
        capsys,
        # 400 towers, one per ground cell: 51,972 pairs (as many as visible_pairs builds) x 48 B, one search's
        # 24 B x (at most 1,600 free cubes + 51,972 pairs), 114 KiB of layers, 320 MiB fixed: about 323.7 MiB
        # > 322 MiB > the 320.1 MiB known before the towers
        r"the plan needs about 32[34] MiB, more than --max-memory \(322 MiB\).* 51,972 cell-tower pairs .*"
        r"give fewer towers \(\[towers\] radio / net / min_samples filters\)",
        "--max-memory",
        "322M",
    )


def test_plan_area_takes_the_limit(tmp_path):
    area = write_small_area(tmp_path / "src", [OK])
    with pytest.raises(InputError, match=r"more than --max-memory \(1 MiB\)"):
        bvlos.plan_area(area, max_memory_bytes=2**20)
    assert bvlos.plan_area(area, max_memory_bytes=2**40).all_routed


def test_a_bad_max_memory_is_a_usage_error(tmp_path, capsys):
    area = write_small_area(tmp_path / "src", [OK])
    code, _, err = run(["route", str(area), "--out", str(tmp_path / "out"), "--max-memory", "lots"], capsys)
    assert code == 2 and "Invalid value for --max-memory: memory size 'lots'" in err


@pytest.mark.parametrize(
    ("bbox", "message"),
    [
        ("[19.0, 59.7, 31.6, 70.1]", r"the box is 70,[0-9]{3} x 117,[0-9]{3} cells x 12 levels"),  # all of Finland
        ("[-180, -90, 180, 90]", r"key 'bbox': the box is too large for one projected CRS"),  # the world
    ],
)
def test_finland_and_the_world(tmp_path, capsys, bbox, message):
    path = tmp_path / "src" / "big.toml"
    path.parent.mkdir()
    csv = ROOT / "sample_data" / "helsinki" / "scenario_towers.csv"
    path.write_text(f'name = "big"\nbbox = {bbox}\ncell_size_m = 10\n[sources]\ntowers = ["{csv}"]\n')
    refused(path, capsys, message, "--max-memory", "4G")


# ------------------------------------------------------------------------------ messages that say what is wrong
def test_an_altitude_of_1e20_flies_the_top_level(tmp_path, capsys):
    area = write_small_area(tmp_path / "src", [("high", (3, 3, 1e20), (13, 3, 20.0))])
    code, stdout, stderr = run(["route", str(area), "--out", str(tmp_path / "out")], capsys)
    assert code == 0, stderr
    routes = json.loads((tmp_path / "out" / "routes.geojson").read_text())
    assert routes["features"][0]["properties"]["cells"][0] == [3, 3, 4]  # clamped to h = 4


def test_level_of_huge_and_infinite_altitudes():
    grid = Grid.from_bounds([0, 0, 100, 100], CRS.from_epsg(32635), 10, 120)
    assert grid.level_of([1e20, 1e300, np.inf, -np.inf, -5.0]).tolist() == [12, 12, 12, 1, 1]


@pytest.mark.parametrize(
    ("crs", "ok"), [("EPSG:3857", False), ("EPSG:3067", True), ("EPSG:3879", True), ("EPSG:32635", True)]
)
def test_crs_off_scale_at_helsinki_is_refused(tmp_path, crs, ok):
    data = {
        "name": "h",
        "crs": crs,
        "bbox": [24.935, 60.164, 24.953, 60.179],
        "cell_size_m": 10,
        "sources": {"towers": [str(ROOT / "sample_data" / "helsinki" / "scenario_towers.csv")]},
    }
    if ok:
        assert area_from_dict(data, tmp_path / "h.toml").grid.crs == CRS.from_user_input(crs)
        return
    with pytest.raises(
        InputError,
        match=r"key 'crs': EPSG:3857 is not true to scale in the box: .* scale factor is "
        r"2\.01 .* a 10 m cell is 4\.97 m x 4\.97 m on the ground .* UTM zone "
        r"EPSG:32635",
    ):
        area_from_dict(data, tmp_path / "h.toml")


@pytest.mark.parametrize(
    ("geo", "message"),
    [
        (
            'crs = "EPSG:3067"\nbounds = [24.935, 60.164, 24.953, 60.179]',
            r"key 'bounds': the box centre lies at lon 22\.5[0-9]*, lat 0\.0[0-9]*, outside the area of use of "
            r"EPSG:3067 "
            r"\(Finland - onshore and offshore: lon 19\.08\.\.31\.59, lat 58\.84\.\.70\.09\); bounds are in the CRS's "
            r"metres \(give degrees as bbox",
        ),
        (
            'crs = "EPSG:3067"\nbbox = [60.164, 24.935, 60.179, 24.953]',
            r"key 'bbox': the box centre lies at lon 60\.17[0-9]*, lat 24\.94[0-9]*, outside the area of use of "
            r"EPSG:3067",
        ),
        (
            "bbox = [60.164, 24.935, 60.179, 24.953]",
            r"none of the 49 tower rows of sources\.towers lies in or within 12 cells of the box \(centre lon "
            r"60\.17[0-9]*, lat 24\.94[0-9]*\); the rows lie within lon 24\.9358\.\.24\.9532, .*the box looks swapped "
            r"\(latitude first\): bbox is \[west, south, east, north\]",
        ),
    ],
)
def test_a_box_in_the_wrong_place_is_named_first(tmp_path, capsys, geo, message):
    path = tmp_path / "src" / "w.toml"
    path.parent.mkdir()
    sample = ROOT / "sample_data" / "helsinki"
    path.write_text(
        f'name = "w"\n{geo}\ncell_size_m = 10\n[sources]\ntowers = ["{sample / "scenario_towers.csv"}"]\n'
        f'population = "{sample / "scenario_population.tif"}"\n'
    )
    stderr = refused(path, capsys, message)
    assert "population" not in stderr


def test_a_clearance_above_the_ceiling_is_named(tmp_path, capsys):
    area = write_small_area(tmp_path / "src", [OK], extra="clearance_m = 1e6")
    refused(
        area,
        capsys,
        r"key 'clearance_m': 1e\+06 m blocks every cube: it is added to every obstacle top and to "
        r"the bare ground, and the top level's cube starts at 35 m",
    )


def test_a_clearance_that_blocks_a_mission_end_is_named_as_the_cause(tmp_path, capsys):
    # the building of cells (5..6, 5..6) is 25 m tall; at level 4 (cube bottom 35 m) a clearance of 12 m blocks it
    area = write_small_area(tmp_path / "src", [("roof", (5, 5, 40.0), (13, 3, 20.0))], extra="clearance_m = 12")
    refused(
        area,
        capsys,
        r"mission 'roof' start .* is blocked at level 4 \(cube bottom 35 m\) by clearance_m = 12 m "
        r"added to the 25\.0 m obstacle top there; clearance_m is the cause: lower it below 10 m",
    )


def test_semicolon_decimal_comma_csv_is_read(tmp_path, capsys):
    area = write_small_area(tmp_path / "src", [OK])
    towers = area.parent / "towers.csv"
    lines = towers.read_text().splitlines()
    out = [lines[0].replace(",", ";")]
    for line in lines[1:]:
        v = line.split(",")
        v[6], v[7] = v[6].replace(".", ","), v[7].replace(".", ",")
        out.append(";".join(v))
    towers.write_text("\n".join(out) + "\n")
    code, stdout, _ = run(["route", str(area), "--out", str(tmp_path / "out")], capsys)
    assert code == 0 and re.search(r"^along-row-3\s+ok\s", stdout, re.M)  # its row of the route table


def test_an_unreadable_csv_says_what_it_found(tmp_path, capsys):
    area = write_small_area(tmp_path / "src", [OK])
    (area.parent / "towers.csv").write_text("radio;mcc;x;y\nLTE;244;24,1;60,2\n")
    refused(
        area,
        capsys,
        r"towers\.csv: OpenCelliD CSV lacks column\(s\) net, area, cell, lon, lat \(read as "
        r"semicolon-separated with decimal commas; columns found: radio, mcc, x, y\)",
    )


def test_a_csv_without_positions_says_how_it_was_read(tmp_path, capsys):
    area = write_small_area(tmp_path / "src", [OK])
    (area.parent / "towers.csv").write_text("a;b;c\n1;2;3\n")
    refused(
        area,
        capsys,
        r"none of the 2 rows has a valid lon/lat \(read as semicolon-separated, no header row; first "
        r"line 'a;b;c'\)",
    )


def test_a_directory_as_a_source_is_named(tmp_path, capsys):
    area = write_small_area(tmp_path / "src", [OK])
    (area.parent / "zones").mkdir()
    area.write_text(area.read_text().replace('no_fly = ["nofly.geojson"]', 'no_fly = ["zones"]'))
    refused(area, capsys, r"key 'sources\.no_fly\[0\]': .*src/zones is a directory, not a file; name the file inside")


def test_every_link_problem_under_its_key(tmp_path, capsys):
    tables = '[link]\nmodel = "physical"\nsensitivity_dbm = "low"\nmax_range_m = -5\nmargin_db = true\n'
    area = write_small_area(tmp_path / "src", [OK])
    area.write_text(area.read_text().replace("[sources]", tables + "[sources]"))
    stderr = refused(
        area,
        capsys,
        r"key 'link\.margin_db': True must be a number, not bool; key 'link\.sensitivity_dbm': "
        r"'low' must be a number, not str; key 'link\.max_range_m': max_range_m = -5 must be",
    )
    assert "key 'link':" not in stderr


def test_many_unknown_keys_make_one_short_line(tmp_path, capsys):
    area = write_small_area(tmp_path / "src", [OK])
    keys = "".join(f"junk{i:06d} = 1\n" for i in range(20_000))
    area.write_text(keys + area.read_text())
    stderr = refused(
        area, capsys, r"key 'junk000000': unknown key .*; and 19,995 more unknown key\(s\) in the top level"
    )
    assert len(stderr) < 3000


# ------------------------------------------------------------------------------ stderr: the error line only
def _process(args: list[str]) -> subprocess.CompletedProcess[str]:
    return subprocess.run([sys.executable, "-m", "bvlos.cli", *args], capture_output=True, text=True, check=False)


def test_quiet_leaves_only_the_error_line_and_default_ends_with_it(tmp_path):
    """The small area on the cut extract warns (cut buildings, a node, a box beyond the extract); a mission
    outside the box makes it exit 2."""
    area = write_small_area(tmp_path / "src", [OK, ("away", (3, 3, 20.0), (30, 3, 20.0))])
    osm = _osm_xml(area.parent)
    area.write_text(area.read_text().replace('buildings = "buildings.geojson"', f'buildings = "{osm.name}"'))
    quiet = _process(["-q", "route", str(area), "--out", str(tmp_path / "o")])
    assert quiet.returncode == 2
    assert (
        quiet.stderr.count("\n") == 1
        and quiet.stderr.startswith("bvlos: error: ")
        and "lies outside the box" in quiet.stderr
    )
    loud = _process(["route", str(area), "--out", str(tmp_path / "o")])
    lines = loud.stderr.strip().splitlines()
    assert loud.returncode == 2 and lines[-1] == quiet.stderr.strip()
    assert any(line.startswith("WARNING bvlos: ") and "cut by the extract's edge" in line for line in lines)
    assert any(line.startswith("WARNING bvlos: ") and "lie beyond the extract's bounding box" in line for line in lines)
    assert all(re.match(r"(INFO|WARNING) [\w.]+: |bvlos: error: ", line) for line in lines), lines


def test_library_warnings_go_through_the_log(tmp_path, caplog):
    """A warning of another library (here pyogrio/GDAL reading a GeoJSON) is a log line, not raw stderr."""
    from bvlos.cli import _log_warning

    with caplog.at_level(logging.WARNING, logger="bvlos"):
        _log_warning(UserWarning("GDAL says hello"), UserWarning, "x.py", 1)
    assert caplog.records[-1].getMessage() == "GDAL says hello"
