"""Everything write_outputs writes: legs, points, zones, obstacles, rasters, pictures, manifest, summary; two runs
byte for byte; `bvlos layers`; progress. On the small synthetic area of conftest.py flown operationally, and on the
sample Helsinki area (whose long routes underflow to 0 in double precision)."""

from __future__ import annotations

import csv
import hashlib
import json
import math
import re
import tomllib
from pathlib import Path

import numpy as np
import pytest
import rasterio
import shapely
from matplotlib.image import imread
from pyproj import Transformer
from shapely.geometry import shape

import bvlos
from bvlos.cli import main
from conftest import OK_MISSION, ROOT, SMALL_CRS, write_small_area

HELSINKI = ROOT / "pipeline" / "areas" / "helsinki.toml"
NO_TOWER = ("to-the-dark-corner", (3, 3, 20.0), (18, 12, 20.0))
OPERATIONAL = '[flight]\npreset = "operational"\nzone_buffer_m = 10\n'  # the zone's geometry below is the 10 m buffer's
LN10 = math.log(10.0)


@pytest.fixture(scope="module")
def small(tmp_path_factory: pytest.TempPathFactory) -> tuple[Path, Path, Path, list[tuple[str, int, int]]]:
    """The small area flown operationally, planned and written twice: (area file, first run, second run, the
    progress calls of the first run)."""
    base = tmp_path_factory.mktemp("small")
    area = write_small_area(base / "src", [OK_MISSION, NO_TOWER], extra=OPERATIONAL)
    outs, calls = [], []
    for k in range(2):
        out = base / f"out{k}"
        hook = (lambda *a: calls.append(a)) if k == 0 else None
        bvlos.write_outputs(bvlos.plan_area(area, progress=hook), out, progress=hook)
        outs.append(out)
    return area, outs[0], outs[1], calls


@pytest.fixture(scope="module")
def helsinki(tmp_path_factory: pytest.TempPathFactory) -> Path:
    out = tmp_path_factory.mktemp("helsinki") / "out"
    bvlos.write_outputs(bvlos.plan_area(HELSINKI), out)
    return out


def read(path: Path) -> dict:
    return json.loads(path.read_text(encoding="utf-8"))


def log10_flown(props: dict) -> float:
    return props["log10_flown_dependability"]


def check_multiplies_back(out: Path) -> int:
    """Every route's legs multiply back to its flown dependability; returns how many routes underflow."""
    routes = {f["properties"]["mission"]: f["properties"] for f in read(out / "routes.geojson")["features"]}
    legs: dict[str, list[dict]] = {}
    for f in read(out / "segments.geojson")["features"]:
        legs.setdefault(f["properties"]["mission"], []).append(f["properties"])
    flown = {m for m, p in routes.items() if p["flown_dependability"] is not None and p["status"] != "no_route"}
    assert set(legs) == flown
    underflow = 0
    for mission, props in legs.items():
        route = routes[mission]
        assert [p["step"] for p in props] == list(range(len(route["towers"])))
        assert [p["tower_id"] for p in props] == route["towers"]
        assert [p["leg_kind"] for p in props] == route["leg_kinds"]
        ln = sum(math.log(p["p_gs"]) + math.log(p["p_lr"]) + math.log(p["p_hsr"]) for p in props)
        assert ln / LN10 == pytest.approx(log10_flown(route), rel=1e-9)
        assert props[-1]["log10_cumulative_dependability"] == pytest.approx(log10_flown(route), rel=1e-9)
        assert props[-1]["cumulative_dependability"] == pytest.approx(route["flown_dependability"], rel=1e-9)
        if route["flown_dependability"] > 0:
            product = math.prod(p["p_gs"] * p["p_lr"] * p["p_hsr"] for p in props)
            assert product == pytest.approx(route["flown_dependability"], rel=1e-9)
        else:
            underflow += 1
        # one attachment per leg that has one: the first cruise leg, then every change of tower
        assert sum(p["handover"] for p in props) == route["flown_handovers"] + 1
        first = next(i for i, p in enumerate(props) if p["leg_kind"] == "cruise")
        assert props[first]["handover"]
        for a, b in zip(props, props[1:], strict=False):
            if b["leg_kind"] == "cruise" and b["step"] > first:
                assert b["handover"] == (b["tower_id"] != a["tower_id"])
            assert b["distance_m"] == pytest.approx(a["distance_m"] + a["length_m"], abs=0.011)
        for p in props:
            if p["leg_kind"] != "cruise":
                assert (p["p_gs"], p["p_lr"], p["p_hsr"], p["handover"]) == (1.0, 1.0, 1.0, False)
        assert props[0]["distance_m"] == 0.0
        assert props[-1]["distance_m"] + props[-1]["length_m"] == pytest.approx(route["length_m"], abs=0.02)
    return underflow


def test_segments_multiply_back_to_the_flown_dependability(small, helsinki):
    _, out, _, _ = small
    assert check_multiplies_back(out) == 0
    assert check_multiplies_back(helsinki) >= 1  # a sample route underflows: compared in log space


def positions(geometry: dict) -> list[list[float]]:
    coords = geometry["coordinates"]
    if not coords:
        return []  # an empty LineString (a vertical leg of segments.geojson)
    if not isinstance(coords[0], list):
        return [coords]  # a Point
    while isinstance(coords[0][0], list):
        coords = [c for part in coords for c in part]
    return coords


@pytest.mark.parametrize("name", ["routes", "segments", "points", "towers", "zones", "obstacles"])
def test_geojson_is_rfc7946(small, name):
    _, out, _, _ = small
    fc = read(out / f"{name}.geojson")
    assert fc["type"] == "FeatureCollection" and "crs" not in fc
    if name in ("routes", "segments", "points"):
        assert "metres above the ground" in fc["altitude"]  # the altitude convention, a foreign member
    for f in fc["features"]:
        assert f["type"] == "Feature" and set(f) == {"type", "geometry", "properties"}
        if f["geometry"] is None:
            continue
        for p in positions(f["geometry"]):  # lon, lat near the box (towers may lie beyond it)
            assert 24.9 < p[0] < 25.0 and 60.1 < p[1] < 60.2 and len(p) in (2, 3)
        if f["geometry"]["type"] == "Polygon":  # exterior counter-clockwise, holes clockwise
            rings = f["geometry"]["coordinates"]
            assert shapely.LinearRing(rings[0]).is_ccw
            assert all(not shapely.LinearRing(r).is_ccw for r in rings[1:])
    # and geopandas (pyogrio, GDAL) reads every feature and property, as a user would
    import geopandas as gpd

    table = gpd.read_file(out / f"{name}.geojson")
    assert len(table) == len(fc["features"]) and table.crs.to_epsg() in (4326, 4979)  # 4979 for 3D positions
    if name == "routes":  # the per-position waypoint flags, 1/0 (a list of booleans made pyogrio fail)
        ok = fc["features"][0]["properties"]
        assert set(ok["waypoint"]) == {0, 1} or set(ok["waypoint"]) == {1}
        assert list(table["waypoint"].iloc[0]) == ok["waypoint"]


def test_points_zones_and_obstacles(small):
    _, out, _, _ = small
    points = [f["properties"] for f in read(out / "points.geojson")["features"]]
    routes = {f["properties"]["mission"]: f for f in read(out / "routes.geojson")["features"]}
    ok = routes["along-row-3"]
    kinds = [p["kind"] for p in points if p["mission"] == "along-row-3"]
    assert kinds == ["start"] + ["handover"] * ok["properties"]["flown_handovers"] + ["goal"]
    assert [p["kind"] for p in points if p["mission"] == NO_TOWER[0]] == ["start", "goal"]
    first = read(out / "points.geojson")["features"][0]["geometry"]["coordinates"]
    assert first == ok["geometry"]["coordinates"][0]  # the start is where the flown line starts (on the ground)
    assert first[2] == 0.0
    handovers = [p for p in points if p["kind"] == "handover"]
    assert all(p["tower_id"] != p["from_tower_id"] and p["p_hsr"] == 0.5 for p in handovers)

    (zone,) = read(out / "zones.geojson")["features"]
    props = zone["properties"]
    assert props["name"] == "zone" and props["buffer_m"] == 10.0 and props["levels"] == [1, 2, 3, 4]
    assert "lower_m" not in props and "upper_m" not in props  # no vertical limits: every level (left out, not null)
    # the conftest zone, about 33 m x 43 m, grown by the operational 10 m buffer:
    # 33·43 + 2·10·(33 + 43) + π·10² = 3253 m² (the buffer's arcs are 32-gons: 0.3 % less)
    to_grid = Transformer.from_crs("EPSG:4326", SMALL_CRS, always_xy=True)
    area = shapely.transform(shape(zone["geometry"]), lambda c: np.column_stack(to_grid.transform(c[:, 0], c[:, 1])))
    assert area.area == pytest.approx(3253, rel=0.01)

    (building,) = read(out / "obstacles.geojson")["features"]
    assert building["properties"]["height_m"] == 25.0
    footprint = shapely.transform(
        shape(building["geometry"]), lambda c: np.column_stack(to_grid.transform(c[:, 0], c[:, 1]))
    )
    assert footprint.area == pytest.approx(18 * 18, rel=1e-3)  # the 18 m x 18 m footprint of conftest.py


def test_rasters_have_units_descriptions_and_levels(small):
    _, out, _, _ = small
    expected_units = {"obstacles": "m", "population": "residents", "coverage_towers": "towers"}
    for tif in sorted((out / "layers").glob("*.tif")):
        with rasterio.open(tif) as src:
            assert src.nodata is None  # every cell has a value that means something
            assert src.crs.to_epsg() == 32635 and src.driver == "GTiff"
            assert all(d for d in src.descriptions) and all(u for u in src.units)
            assert src.units[0] == expected_units.get(tif.stem, "1")
            tags = src.tags()
            assert tags["layer"] == tif.stem and tags["cell_size_m"] == "10" and tags["values"]
            if src.count > 1:
                assert src.count == 4 and tags["levels"] == "4"
                assert list(src.descriptions) == ["level 1: 10 m", "level 2: 20 m", "level 3: 30 m", "level 4: 40 m"]
                assert src.tags(3) == {"level": "3", "altitude_m": "30", "bottom_m": "25", "top_m": "35"}
            assert src.overviews(1) == []  # a small box: a plain GeoTIFF


def not_black_nor_blank(path: Path) -> np.ndarray:
    img = imread(path)[:, :, :3]
    assert (img.max(axis=2) < 0.1).mean() < 0.05  # hardly any black
    rgb = (img * 255).astype(np.uint32)
    colours = np.unique(rgb[..., 0] << 16 | rgb[..., 1] << 8 | rgb[..., 2])
    assert colours.size > 50  # something is drawn
    return img


def test_pictures(small, helsinki):
    _, out, _, _ = small
    img = not_black_nor_blank(out / "overview.png")
    assert img.shape[0] > 500 and img.shape[1] > 700
    assert sorted(p.name for p in (out / "profiles").glob("*.png")) == ["along-row-3.png"]  # the flown route only
    not_black_nor_blank(out / "profiles" / "along-row-3.png")
    assert len(list((helsinki / "profiles").glob("*.png"))) == 3
    raw = (out / "overview.png").read_bytes()
    assert b"Software" not in raw and b"matplotlib" not in raw  # no version or date in the PNG metadata


def test_manifest_hashes_match_the_files(small):
    area_file, out, _, _ = small
    m = read(out / "manifest.json")
    files = {p.relative_to(out).as_posix() for p in out.rglob("*") if p.is_file()}
    assert set(m["outputs"]) == files - {"manifest.json", ".bvlos-output"}
    for rel, entry in m["outputs"].items():
        data = (out / rel).read_bytes()
        assert entry == {"size": len(data), "sha256": hashlib.sha256(data).hexdigest()}, rel
    assert m["bvlos"] == bvlos.__version__
    text = area_file.read_text(encoding="utf-8")
    assert m["area"]["content"] == text and m["area"]["sha256"] == hashlib.sha256(text.encode()).hexdigest()
    names = {Path(i["path"]).name: i for i in m["inputs"]}
    assert set(names) == {"towers.csv", "buildings.geojson", "nofly.geojson", "population.tif"}
    for name, entry in names.items():
        data = (area_file.parent / name).read_bytes()
        assert entry["size"] == len(data) and entry["sha256"] == hashlib.sha256(data).hexdigest()
    assert names["towers.csv"]["key"] == "sources.towers[0]"
    # effective settings: the operational preset filled in what the file does not say (zone_buffer_m is the file's)
    flight = m["settings"]["flight"]
    assert flight["preset"] == "operational" and flight["min_altitude_m"] == 30.0 and flight["zone_buffer_m"] == 10.0
    assert m["settings"]["drone"]["cruise_speed_mps"] == 12.0 and m["settings"]["objective"]["distance_per_km"] == 0.05
    assert [x["name"] for x in m["settings"]["missions"]] == ["along-row-3", NO_TOWER[0]]
    grid = m["grid"]
    assert grid["crs"] == "EPSG:32635" and grid["shape"] == [4, 20, 20] and grid["cell_size_m"] == 10.0
    assert grid["transform"] == [10.0, 0.0, 385000.0, 0.0, -10.0, 6672200.0]
    sizes = m["sizes"]
    assert (
        sizes["towers"] == 3 and sizes["pairs"] > 0 and sizes["graph_vertices"] == sizes["graph_cells"] + sizes["pairs"]
    )
    with rasterio.open(out / "layers" / "coverage_towers.tif") as src:
        assert sizes["max_towers_per_cube"] == int(src.read().max())
    stages = set(m["run"]["timings_s"])
    assert {"read", "layers", "towers", "pairs", "graph", "search", "fly", "write.maps"} <= stages
    tomllib.loads(m["area"]["content"])  # the content is the TOML text itself


def test_second_run_is_byte_identical_but_for_the_run_section(small):
    _, first, second, _ = small
    files = sorted(p.relative_to(first).as_posix() for p in first.rglob("*") if p.is_file())
    assert files == sorted(p.relative_to(second).as_posix() for p in second.rglob("*") if p.is_file())
    kinds = {Path(f).suffix for f in files}
    assert {".geojson", ".tif", ".png", ".qgs", ".qml", ".plan", ".waypoints", ".kml", ".csv", ".json"} <= kinds
    for rel in files:
        a, b = (first / rel).read_bytes(), (second / rel).read_bytes()
        if rel == "manifest.json":
            ma, mb = json.loads(a), json.loads(b)
            assert ma.pop("run") != mb.pop("run")  # the timings differ ...
            assert ma == mb  # ... and nothing else
        else:
            assert a == b, rel


def test_summary_csv(small):
    _, out, _, _ = small
    with (out / "summary.csv").open(newline="", encoding="utf-8") as f:
        rows = list(csv.DictReader(f))
    assert [r["mission"] for r in rows] == ["along-row-3", NO_TOWER[0]]
    routes = [f["properties"] for f in read(out / "routes.geojson")["features"]]
    ok, dark = rows
    assert ok["status"] == "ok" and float(ok["flown_dependability"]) == routes[0]["flown_dependability"]
    flown = (float(ok[f"flown_{k}"]) for k in ("ground_safeness", "link_reliability", "handover_success"))
    assert math.prod(flown) == pytest.approx(float(ok["flown_dependability"]), rel=1e-9)
    assert int(ok["flown_handovers"]) == routes[0]["flown_handovers"] and float(ok["length_m"]) == routes[0]["length_m"]
    link = float(ok["flown_link_reliability"])
    assert float(ok["log10_flown_link_reliability"]) == pytest.approx(math.log10(link), rel=1e-9)
    assert not {"ground_safeness", "link_reliability", "handover_success", "handovers"} & set(ok)  # cell path's
    assert dark["status"] == "no_route" and dark["flown_dependability"] == "" and "goal" in dark["reason"]
    assert int(ok["obstacles_under"]) == routes[0]["obstacles_under"]
    assert float(ok["guessed_height_share"]) == routes[0]["guessed_height_share"] and dark["guessed_height_share"] == ""


def test_route_prints_the_table_and_progress_bars_on_a_terminal(tmp_path, monkeypatch, capsys):
    """On a terminal the CLI draws bars on stderr (rich); stdout has the one-screen table."""
    import sys

    monkeypatch.setattr(sys.stderr, "isatty", lambda: True, raising=False)
    area = write_small_area(tmp_path / "src", [OK_MISSION, NO_TOWER])
    assert main(["route", str(area), "--out", str(tmp_path / "out")]) == 1
    out, err = capsys.readouterr()
    assert "reading the sources" in err and "route search" in err and "writing the outputs" in err
    lines = out.splitlines()
    head = (r"mission\s+status\s+dependability\s+link\s+ground risk\s+handover\s+handovers\s+length m\s+climb m"
            r"\s+time$")  # fmt: skip
    assert re.match(head, lines[0])
    assert re.match(r"along-row-3\s+ok\s+\d\.?\d*e-\d\d\s+\S+\s+\d\.?\d*e-\d\d\s+0\.125\s+2\s+", lines[2])
    assert re.match(rf"{NO_TOWER[0]}\s+no_route\s+-\s+-", lines[3])
    assert lines[4].startswith("dependability = link × handover × (1 − ground risk), all of the flown line")
    assert lines[5].startswith(f"mission '{NO_TOWER[0]}': no route: ") and len(lines) == 6


def test_layers_command_writes_layers_only(tmp_path, capsys):
    # a mission end in the building: `bvlos route` refuses it, `bvlos layers` never looks at missions
    area = write_small_area(tmp_path / "src", [("in-building", (5, 5, 10.0), (13, 3, 20.0))])
    out = tmp_path / "out"
    assert main(["layers", str(area), "--out", str(out)]) == 0
    stdout, stderr = capsys.readouterr()
    assert stdout == f"layers of 'small' written to {out}\n"
    assert "reading the sources" not in stderr and "━" not in stderr  # stderr is not a terminal: no progress
    names = {p.relative_to(out).as_posix() for p in out.rglob("*") if p.is_file() and p.suffix != ".qml"}
    assert names == {
        ".bvlos-output", "manifest.json", "overview.png", "project.qgs", "towers.geojson", "zones.geojson",
        "obstacles.geojson", *(f"layers/{k}.tif" for k in
                               ("obstacles", "nofly", "nofly_levels", "population", "risk", "free", "coverage",
                                "coverage_towers")),
    }  # fmt: skip
    m = read(out / "manifest.json")
    assert "graph_vertices" not in m["sizes"] and m["sizes"]["pairs"] > 0
    assert "graph" not in m["run"]["timings_s"] and "pairs" in m["run"]["timings_s"]
    # the coverage is the one planning computes
    plan = bvlos.plan_area(write_small_area(tmp_path / "again", [OK_MISSION]))
    with rasterio.open(out / "layers" / "coverage.tif") as src:
        np.testing.assert_array_equal(src.read(), plan.coverage.link)


def test_progress_hook_sees_every_stage(small):
    calls = small[3]
    stages = list(dict.fromkeys(c[0] for c in calls))
    assert stages == ["read", "layers", "towers", "pairs", "graph", "search", "fly", "write"]
    for stage in stages:
        mine = [c for c in calls if c[0] == stage]
        assert mine[0][1] == 0 and mine[-1][1] == mine[-1][2]  # starts at 0, ends complete
        assert [c[1] for c in mine] == sorted(c[1] for c in mine)
    search = [c for c in calls if c[0] == "search"]  # the two missions share a start: one search
    assert search[0] == ("search", 0, 2) and search[-1] == ("search", 2, 2)
    assert [c for c in calls if c[0] == "write"] == [("write", k, 7) for k in range(8)]


def test_pyqgis_opens_the_written_project(small):
    """The real output folder, opened by PyQGIS (skipped where the system python has no PyQGIS)."""
    from test_qgis import run_checker

    _, out, _, _ = small
    # 4 levels: the nearest to 60 m is 40 m, above the ceiling less its 5 m margin: the highest cruise level, 30 m
    report = run_checker(out, "--crs", "EPSG:32635", "--band", "3")
    layers = report["layers"]
    assert layers["segments.geojson"]["features"] == len(read(out / "segments.geojson")["features"])
    assert layers["obstacles.geojson"]["features"] == 1 and layers["zones.geojson"]["features"] == 1


def test_geojson_is_written_one_feature_per_line(tmp_path: Path) -> None:
    from bvlos.export.geojson import write_geojson

    features = [{"type": "Feature", "geometry": {"type": "Point", "coordinates": [24.9, 60.2, 30.5]},
                 "properties": {"label": f"building way/{i} 'Mäki'", "height_m": 12.5}} for i in range(3)]  # fmt: skip
    collection = {"type": "FeatureCollection", "name": "obstacles", "features": features}
    write_geojson(tmp_path / "a.geojson", collection)
    text = (tmp_path / "a.geojson").read_text(encoding="utf-8")
    assert json.loads(text) == collection
    lines = text.splitlines()
    assert lines[0] == '{"type": "FeatureCollection", "name": "obstacles", "features": ['
    assert [json.loads(line.rstrip(",")) for line in lines[1:-1]] == features and lines[-1] == "]}"
    write_geojson(tmp_path / "b.geojson", {"type": "FeatureCollection", "features": []})
    assert json.loads((tmp_path / "b.geojson").read_text()) == {"type": "FeatureCollection", "features": []}


def test_geometries_in_bulk_equal_one_at_a_time() -> None:
    from bvlos.export.vectors import _geometries, json_ready

    def one(g):  # shapely's own mapping of the rounded, counter-clockwise geometry
        if g is None or g.is_empty:
            return None
        g = shapely.orient_polygons(shapely.transform(g, lambda c: np.round(c, 7)), exterior_cw=False)
        return json_ready(shapely.geometry.mapping(g))

    cw = shapely.Polygon([(24.1, 60.1), (24.1, 60.2), (24.2, 60.2), (24.2, 60.1)])  # clockwise: turned round
    geoms = [cw, None, shapely.Polygon(), shapely.MultiPolygon([cw, shapely.box(25.0, 61.0, 25.1, 61.1)]),
             shapely.LineString([(24.123456789, 60.0, 10.0), (24.2, 60.1, 20.0)]), shapely.Point(24.0000000449, 60.5),
             cw.buffer(0.01)]  # fmt: skip
    bulk = _geometries(np.array(geoms, dtype=object))
    assert [json.dumps(b) for b in bulk] == [json.dumps(one(g)) for g in geoms]
    assert bulk[0]["coordinates"][0] == [[24.1, 60.1], [24.2, 60.1], [24.2, 60.2], [24.1, 60.2], [24.1, 60.1]]
    assert bulk[1] is None and bulk[2] is None and bulk[5] == {"type": "Point", "coordinates": [24.0, 60.5]}
    assert _geometries([]) == []
