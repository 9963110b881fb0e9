"""QGIS styles and project: the XML written (everywhere), and real PyQGIS opening it (where the system has it)."""

from __future__ import annotations

import json
import os
import shutil
import subprocess
import sys
import xml.etree.ElementTree as ET
from pathlib import Path

import numpy as np
import pytest
import rasterio
from pyproj import CRS, Transformer
from rasterio.transform import from_origin

from bvlos.export.colour_ranges import (
    geometric_stops,
    linear_stops,
    present_layers,
    range_stops,
    tower_count_stops,
)
from bvlos.export.qgis import write_project, write_qgis, write_styles
from bvlos.export.styles import default_level, radio_colour
from bvlos.grid import Grid

CHECKER = Path(__file__).with_name("qgis_check.py")
SYSTEM_PYTHON = os.environ.get("BVLOS_QGIS_PYTHON", "/usr/bin/python3")  # the python that has PyQGIS

# The test area: EPSG:3067 (ETRS89 / TM35FIN), 20 x 20 cells of 10 m from (385000, 6672000), 12 levels (10..120 m).
# The level nearest 60 m is 6, so the per-level rasters must show band 6.
X0, Y1, CELL, N, H = 385000.0, 6672200.0, 10.0, 20, 12
GRID = Grid(CRS.from_epsg(3067), (X0, Y1 - N * CELL, X0 + N * CELL, Y1), CELL, H)
TO_LONLAT = Transformer.from_crs(3067, 4326, always_xy=True)


def lonlat(col: float, row: float) -> list[float]:
    lon, lat = TO_LONLAT.transform(X0 + (col + 0.5) * CELL, Y1 - (row + 0.5) * CELL)
    return [round(lon, 7), round(lat, 7)]


def corner(col: float, row: float) -> list[float]:
    lon, lat = TO_LONLAT.transform(X0 + col * CELL, Y1 - row * CELL)
    return [round(lon, 7), round(lat, 7)]


def write_tif(path: Path, arr: np.ndarray) -> None:
    arr = arr[None] if arr.ndim == 2 else arr
    profile = dict(driver="GTiff", width=N, height=N, count=arr.shape[0], dtype=arr.dtype.name)
    with rasterio.open(path, "w", crs="EPSG:3067", transform=from_origin(X0, Y1, CELL, CELL), **profile) as dst:
        dst.write(arr)


def per_level(band6_max: float, other_max: float, dtype: str) -> np.ndarray:
    """(12, 20, 20): a ramp 0..max along x in every band; band 6 peaks at ``band6_max``, the others at ``other_max``."""
    ramp = np.tile(np.linspace(0.0, 1.0, N), (N, 1))
    out = np.stack([ramp * (band6_max if z == 6 else other_max) for z in range(1, H + 1)])
    return out.astype(dtype)


def feature(geometry: dict | None, **props: object) -> dict:
    return {"type": "Feature", "geometry": geometry, "properties": props}


def write_fc(path: Path, features: list[dict]) -> None:
    path.write_text(json.dumps({"type": "FeatureCollection", "features": features}), encoding="utf-8")


def make_outputs(folder: Path, *, with_new: bool = True) -> Path:
    """A small output folder as ``bvlos route`` writes it, plus (``with_new``) segments, points and zones."""
    (folder / "layers").mkdir(parents=True)
    obstacles = np.zeros((N, N), np.float32)
    obstacles[5:7, 5:7] = 37.5  # tallest: 37.5 m -> stops 0, 10, 20, 30, 40 m
    write_tif(folder / "layers" / "obstacles.tif", obstacles)
    nofly = np.zeros((N, N), np.uint8)
    nofly[12:16, 12:16] = 1
    write_tif(folder / "layers" / "nofly.tif", nofly)
    write_tif(folder / "layers" / "nofly_levels.tif", np.repeat(nofly[None], H, axis=0))
    write_tif(folder / "layers" / "population.tif", per_level(48.0, 48.0, "float32")[0])
    write_tif(folder / "layers" / "risk.tif", per_level(3.2e-10, 9e-10, "float32"))
    write_tif(folder / "layers" / "free.tif", (1 - np.repeat(nofly[None], H, axis=0)).astype(np.uint8))
    write_tif(folder / "layers" / "coverage.tif", per_level(0.64, 0.9, "float32"))
    write_tif(folder / "layers" / "coverage_towers.tif", np.rint(per_level(3.0, 7.0, "float32")).astype(np.uint8))
    north = [[*lonlat(c, 2), 60.0] for c in range(2, 18)]
    south = [[*lonlat(c, 17), 60.0] for c in range(2, 18)]
    write_fc(
        folder / "routes.geojson",
        [
            feature({"type": "LineString", "coordinates": north}, mission="north", status="ok", dependability=0.31),
            feature({"type": "LineString", "coordinates": south}, mission="south", status="ok", dependability=0.12),
            feature(None, mission="blocked", status="no route", dependability=0.0),
        ],
    )
    write_fc(
        folder / "towers.geojson",
        [
            feature({"type": "Point", "coordinates": lonlat(3, 3)}, tower_id=1, radio="LTE"),
            feature({"type": "Point", "coordinates": lonlat(10, 3)}, tower_id=2, radio="GSM,LTE"),
            feature({"type": "Point", "coordinates": lonlat(16, 16)}, tower_id=3, radio="LTE"),
        ],
    )
    if with_new:
        legs = [
            (north[:8], 0.5, False, 1),
            (north[7:], 0.12, True, 2),
            (south[:8], 0.03, False, 3),
            (south[7:], 0.3, True, 2),
        ]
        write_fc(
            folder / "segments.geojson",
            [
                feature({"type": "LineString", "coordinates": c}, p_lr=p, link_min=p, handover=h, tower_id=t, mission=m)
                for (c, p, h, t), m in zip(legs, ["north", "north", "south", "south"], strict=True)
            ],
        )
        write_fc(
            folder / "points.geojson",
            [
                feature({"type": "Point", "coordinates": north[0][:2]}, kind="start", mission="north"),
                feature({"type": "Point", "coordinates": north[-1][:2]}, kind="goal", mission="north"),
                feature({"type": "Point", "coordinates": north[7][:2]}, kind="handover", mission="north"),
                feature({"type": "Point", "coordinates": south[0][:2]}, kind="start", mission="south"),
                feature({"type": "Point", "coordinates": south[-1][:2]}, kind="goal", mission="south"),
            ],
        )
        ring = [corner(12, 12), corner(16, 12), corner(16, 16), corner(12, 16), corner(12, 12)]  # the no-fly cells
        write_fc(
            folder / "zones.geojson",
            [
                feature(
                    {"type": "Polygon", "coordinates": [ring]},
                    name="Heliport",
                    kind="nofly",
                    lower_m=0,
                    upper_m=120,
                    applies="always",
                )
            ],
        )
        volumes = []  # nested rectangles around the north route, one per kind
        for i, kind in enumerate(("flight_geography", "contingency_volume", "ground_risk_buffer")):
            lo, hi = 1.5 - 0.5 * i, 2.5 + 0.5 * i
            box = [corner(lo, lo), corner(18 + i, lo), corner(18 + i, hi + 1), corner(lo, hi + 1), corner(lo, lo)]
            volumes.append(feature({"type": "Polygon", "coordinates": [box]}, mission="north", kind=kind))
        write_fc(folder / "volumes.geojson", volumes)
    return folder


def renderer_of(qml: Path) -> ET.Element:
    root = ET.parse(qml).getroot()
    assert root.tag == "qgis" and root.get("version", "").startswith("3.22")
    found = root.find("pipe/rasterrenderer")
    return found if found is not None else root.find("renderer-v2")


# ---------------------------------------------------------------------------------------------------------------
# pure parts


@pytest.mark.parametrize(
    ("levels", "cell", "expected"),
    [(12, 10.0, 6), (4, 10.0, 4), (8, 15.0, 4), (4, 25.0, 2), (5, 24.0, 2), (3, 100.0, 1), (24, 5.0, 12)],
)
def test_default_level_is_nearest_60m(levels: int, cell: float, expected: int) -> None:
    # 60/10 = 6; h = 4 caps at 4; 60/15 = 4; 60/25 = 2.4 -> 2; 60/24 = 2.5 ties 48 m / 72 m -> lower 2; 0.6 -> 1
    assert default_level(levels, cell) == expected


def test_default_level_rejects_misuse() -> None:
    with pytest.raises(ValueError, match="levels = 0 must be a positive integer"):
        default_level(0, 10.0)
    with pytest.raises(ValueError, match="cell_size = -1"):
        default_level(4, -1.0)


def test_stops() -> None:
    assert linear_stops(37.5) == [0.0, 10.0, 20.0, 30.0, 40.0]  # step 7.5 -> 10
    assert linear_stops(9.0) == [0.0, 2.0, 4.0, 6.0, 8.0, 10.0]  # step 1.8 -> 2
    assert geometric_stops(0.64) == [0.0, 0.02, 0.04, 0.08, 0.16, 0.32, 0.64]
    # 3.1e-10 / 32 = 9.6875e-12 -> 9.7e-12, / 16 = 1.9375e-11 -> 1.9e-11, 3.875e-11 -> 3.9e-11, 7.75e-11 -> 7.8e-11
    assert geometric_stops(3.1e-10) == [0.0, 9.7e-12, 1.9e-11, 3.9e-11, 7.8e-11, 1.6e-10, 3.1e-10]
    assert geometric_stops(np.float32(3.2e-10)) == [0.0, 1e-11, 2e-11, 4e-11, 8e-11, 1.6e-10, 3.2e-10]
    assert tower_count_stops(3) == ([0.0, 1.0, 2.0, 3.0], ["0 towers", "1 tower", "2 towers", "3 towers"])
    # 20 towers in at most 8 classes: uppers ceil(20k/8) = 3, 5, 8, 10, 13, 15, 18, 20
    stops, labels = tower_count_stops(20)
    assert stops == [0, 3, 5, 8, 10, 13, 15, 18, 20]
    assert labels[:3] == ["0 towers", "1–3 towers", "4–5 towers"] and labels[-1] == "19–20 towers"


def test_range_stops_span_the_data_in_round_steps() -> None:
    assert range_stops(40.0, 157.125) == [25.0, 50.0, 75.0, 100.0, 125.0, 150.0, 175.0]  # step 23.4 -> 25
    assert range_stops(-2.0, 513.0) == [-200.0, 0.0, 200.0, 400.0, 600.0]  # Monaco: step 103 -> 200
    assert range_stops(12.0, 18.0) == [12.0, 14.0, 16.0, 18.0]  # step 1.2 -> 2, both ends on a step
    assert range_stops(7.4, 7.4) == [7.0, 8.0]  # flat


def test_terrain_style_is_a_ramp_on_band_1_over_the_data(tmp_path: Path) -> None:
    out = make_outputs(tmp_path / "out", with_new=False)
    rows, cols = np.mgrid[0:N, 0:N]
    high = (12.0 + 0.3 * cols + 0.1 * rows).astype(np.float32)  # 12 .. 19.6 m AMSL
    write_tif(out / "layers" / "terrain.tif", np.stack([high, high - 1.5]))
    write_qgis(out, GRID)
    r = renderer_of(out / "layers" / "terrain.qml")
    assert (r.get("type"), r.get("band")) == ("singlebandpseudocolor", "1")
    assert (r.get("classificationMin"), r.get("classificationMax")) == ("12.0", "20.0")  # range_stops(12, 19.6): step 2
    items = r.findall("rastershader/colorrampshader/item")
    assert [i.get("label") for i in items] == ["12 m AMSL", "14 m AMSL", "16 m AMSL", "18 m AMSL", "20 m AMSL"]
    assert r.find("rasterTransparency/singleValuePixelList") is None  # 0 m AMSL is ground, not a gap
    project = ET.parse(out / "project.qgs").getroot()
    names = [e.get("name") for e in project.iter("layer-tree-group")]
    assert "Terrain" in names
    assert any(e.text == "./layers/terrain.tif" for e in project.iter("datasource"))


def test_radio_colour_takes_the_newest_generation() -> None:
    assert radio_colour("GSM,LTE") == radio_colour("LTE") != radio_colour("GSM")
    assert radio_colour("NR, LTE") == radio_colour("NR")
    assert radio_colour("something") == "#636363"


def test_styles_xml(tmp_path: Path) -> None:
    out = make_outputs(tmp_path / "out")
    written = write_styles(out, levels=H, cell_size=CELL)
    assert {p.relative_to(out).as_posix() for p in written} == {
        "points.qml", "segments.qml", "routes.qml", "towers.qml", "zones.qml", "volumes.qml",
        "layers/nofly.qml", "layers/obstacles.qml", "layers/coverage.qml", "layers/coverage_towers.qml",
        "layers/risk.qml", "layers/population.qml", "layers/free.qml", "layers/nofly_levels.qml",
    }  # fmt: skip

    cov = renderer_of(out / "layers" / "coverage.qml")
    assert (cov.get("type"), cov.get("band")) == ("singlebandpseudocolor", "6")
    items = cov.findall("rastershader/colorrampshader/item")
    # band 6 peaks at 0.64 (band 1 at 0.9): 0.64 / 2^k
    assert [float(i.get("value")) for i in items] == [0.0, 0.02, 0.04, 0.08, 0.16, 0.32, 0.64]
    assert items[0].get("label") == "0 (no link)" and items[-1].get("label") == "0.64"
    assert items[0].get("color") == "#bdbdbd"  # grey: no tower in sight
    assert cov.find("rasterTransparency/singleValuePixelList") is None  # 0 is shown, not transparent
    assert (float(cov.get("classificationMin")), float(cov.get("classificationMax"))) == (0.0, 0.64)

    risk = renderer_of(out / "layers" / "risk.qml")
    assert risk.get("band") == "6"
    labels = [i.get("label") for i in risk.findall("rastershader/colorrampshader/item")]
    assert labels[-1] == "3.2e-10 per crossing" and labels[0] == "0 per crossing"
    assert risk.find("rasterTransparency/singleValuePixelList/pixelListEntry").attrib == {
        "min": "0", "max": "0", "percentTransparent": "100",
    }  # fmt: skip

    obst = renderer_of(out / "layers" / "obstacles.qml")
    assert obst.get("band") == "1"
    assert [i.get("label") for i in obst.findall("rastershader/colorrampshader/item")] == [
        "0 m", "10 m", "20 m", "30 m", "40 m",
    ]  # fmt: skip
    pop = renderer_of(out / "layers" / "population.qml")
    assert pop.findall("rastershader/colorrampshader/item")[-1].get("label") == "48 residents"

    towers_per_cube = renderer_of(out / "layers" / "coverage_towers.qml")
    shader = towers_per_cube.find("rastershader/colorrampshader")
    assert shader.get("colorRampType") == "DISCRETE"
    assert [i.get("label") for i in shader.findall("item")] == ["0 towers", "1 tower", "2 towers", "3 towers"]

    free = renderer_of(out / "layers" / "free.qml")
    assert (free.get("type"), free.get("band")) == ("paletted", "6")
    entries = {e.get("value"): e for e in free.findall("colorPalette/paletteEntry")}
    assert entries["0"].get("alpha") == "0" and entries["1"].get("label") == "free cube at 60 m (level 6)"
    assert renderer_of(out / "layers" / "nofly.qml").get("band") == "1"

    routes = renderer_of(out / "routes.qml")
    assert (routes.get("type"), routes.get("attr")) == ("categorizedSymbol", "mission")
    assert [c.get("value") for c in routes.findall("categories/category")] == ["north", "south", "blocked"]
    assert len(routes.findall("symbols/symbol")) == 3
    towers = renderer_of(out / "towers.qml")
    assert [c.get("value") for c in towers.findall("categories/category")] == ["GSM,LTE", "LTE"]
    segs = renderer_of(out / "segments.qml")
    assert (segs.get("type"), segs.get("attr")) == ("graduatedSymbol", "link_min")
    # quintiles of link_min 0.03, 0.12, 0.3, 0.5 (linear between order statistics, at positions 0, 0.6, 1.2,
    # 1.8, 2.4, 3): 0.03, 0.03 + 0.6·0.09 = 0.084, 0.12 + 0.2·0.18 = 0.156, 0.12 + 0.8·0.18 = 0.264,
    # 0.3 + 0.4·0.2 = 0.38, 0.5
    bounds = [(float(r.get("lower")), float(r.get("upper"))) for r in segs.findall("ranges/range")]
    assert bounds == [(0.03, 0.084), (0.084, 0.156), (0.156, 0.264), (0.264, 0.38), (0.38, 0.5)]
    assert segs.find("ranges/range").get("label") == "lowest link 0.03 – 0.084"
    points = renderer_of(out / "points.qml")
    marks = {c.get("value"): c.get("symbol") for c in points.findall("categories/category")}
    assert set(marks) == {"start", "goal", "handover"}
    shapes = {s.get("name"): s.find("layer/Option/Option[@name='name']").get("value") for s in points.iter("symbol")}
    assert {k: shapes[v] for k, v in marks.items()} == {"start": "circle", "goal": "square", "handover": "diamond"}
    zones = renderer_of(out / "zones.qml")
    assert zones.get("type") == "categorizedSymbol" and zones.get("attr") == "applies"
    assert [c.get("value") for c in zones.findall("categories/category")] == ["always", "at times"]
    for symbol in zones.findall("symbols/symbol"):
        assert [la.get("class") for la in symbol.findall("layer")] == ["LinePatternFill", "SimpleFill"]
    volumes = renderer_of(out / "volumes.qml")
    assert volumes.get("type") == "categorizedSymbol" and volumes.get("attr") == "kind"
    kinds = ["flight_geography", "contingency_volume", "ground_risk_buffer"]
    assert [c.get("value") for c in volumes.findall("categories/category")] == kinds
    assert [float(s.get("alpha")) for s in volumes.findall("symbols/symbol")] == [0.35, 0.25, 0.2]


def test_styles_other_level_and_given_missions(tmp_path: Path) -> None:
    out = make_outputs(tmp_path / "out", with_new=False)
    write_styles(out, levels=H, cell_size=CELL, default_level=1, mission_names=["a", "b"])
    cov = renderer_of(out / "layers" / "coverage.qml")
    assert cov.get("band") == "1" and float(cov.get("classificationMax")) == 0.9  # band 1 peaks at 0.9
    assert [c.get("value") for c in renderer_of(out / "routes.qml").findall("categories/category")] == ["a", "b"]
    assert not (out / "segments.qml").exists()
    with pytest.raises(ValueError, match=r"default_level = 13 must be a level in 1\.\.12"):
        write_styles(out, levels=H, cell_size=CELL, default_level=13)


def test_project_xml(tmp_path: Path) -> None:
    out = make_outputs(tmp_path / "out", with_new=False)
    written = write_qgis(out, GRID, title="test area")
    assert written[-1] == out / "project.qgs" and len(written) == 11  # 10 styles and the project
    root = ET.parse(out / "project.qgs").getroot()
    assert root.tag == "qgis" and root.get("version", "").startswith("3.22")
    assert root.find("projectCrs/spatialrefsys/authid").text == "EPSG:3067"
    assert root.find("properties/Paths/Absolute").text == "false"
    sources = [m.find("datasource").text for m in root.findall("projectlayers/maplayer")]
    # only the files present (no segments, points, zones), in layers-panel order, relative
    assert sources == [
        "./routes.geojson", "./towers.geojson", "./layers/nofly.tif", "./layers/obstacles.tif",
        "./layers/coverage.tif", "./layers/coverage_towers.tif", "./layers/risk.tif", "./layers/population.tif",
        "./layers/free.tif", "./layers/nofly_levels.tif",
    ]  # fmt: skip
    tree = root.find("layer-tree-group")
    groups = {
        g.get("name"): [la.get("source") for la in g.iter("layer-tree-layer")] for g in tree.iter("layer-tree-group")
    }
    assert groups["Routes"] == ["./routes.geojson", "./towers.geojson"]
    assert groups["Zones & obstacles"] == ["./layers/nofly.tif", "./layers/obstacles.tif"]
    assert groups["Coverage"] == ["./layers/coverage.tif", "./layers/coverage_towers.tif"]
    assert [g.get("name") for g in tree.findall("layer-tree-group")] == ["Routes", "Zones & obstacles", "Layers"]
    cov = next(m for m in root.findall("projectlayers/maplayer") if m.find("datasource").text.endswith("coverage.tif"))
    assert cov.find("layername").text == "coverage — link reliability at 60 m (level 6)"
    assert cov.find("pipe/rasterrenderer").get("band") == "6"
    assert cov.find("srs/spatialrefsys/authid").text == "EPSG:3067"
    routes = root.find("projectlayers/maplayer")
    assert routes.get("geometry") == "Line" and routes.find("srs/spatialrefsys/authid").text == "EPSG:4326"
    # the box 385000..385200 x 6672000..6672200 widened by 5 % of 200 m = 10 m on each side
    view = root.find("ProjectViewSettings/DefaultViewExtent")
    assert [float(view.get(k)) for k in ("xmin", "ymin", "xmax", "ymax")] == [384990.0, 6671990.0, 385210.0, 6672210.0]


def test_project_names_the_level_its_styles_show(tmp_path: Path) -> None:
    out = make_outputs(tmp_path / "out", with_new=False)
    write_styles(out, levels=H, cell_size=CELL, default_level=2)
    write_project(out, crs=GRID.crs, extent=GRID.raster_bounds, levels=H, cell_size=CELL)  # its own default: 6
    names = [m.find("layername").text for m in ET.parse(out / "project.qgs").getroot().iter("maplayer")]
    assert "risk — ground risk per crossing at 20 m (level 2)" in names


def test_project_rejects_misuse(tmp_path: Path) -> None:
    out = make_outputs(tmp_path / "out", with_new=False)
    with pytest.raises(ValueError, match="must be the grid's projected CRS"):
        write_project(out, crs="EPSG:4326", extent=(0, 0, 1, 1), levels=H, cell_size=CELL)
    with pytest.raises(ValueError, match=r"extent \[1, 0, 0, 1\] must be"):
        write_project(out, crs=3067, extent=(1, 0, 0, 1), levels=H, cell_size=CELL)
    assert [i.key for i in present_layers(tmp_path)] == []


# ---------------------------------------------------------------------------------------------------------------
# real QGIS


def pyqgis_missing() -> str | None:
    """Why PyQGIS cannot run here, or None."""
    if not Path(SYSTEM_PYTHON).exists():
        return f"{SYSTEM_PYTHON} not found"
    probe = subprocess.run([SYSTEM_PYTHON, "-c", "import qgis.core"], capture_output=True, text=True, timeout=60)
    if probe.returncode != 0:
        last = (probe.stderr.strip().splitlines() or ["?"])[-1]
        return f"PyQGIS does not import in {SYSTEM_PYTHON} ({last}); apt-get install python3-qgis qgis-providers"
    return None


def run_checker(out: Path, *extra: str) -> dict:
    reason = pyqgis_missing()
    if reason:
        pytest.skip(reason)
    env = {k: v for k, v in os.environ.items() if k not in ("PYTHONPATH", "PYTHONHOME", "VIRTUAL_ENV")}
    env.update(QT_QPA_PLATFORM="offscreen", XDG_RUNTIME_DIR=str(out.parent / "xdg"))
    (out.parent / "xdg").mkdir(mode=0o700, exist_ok=True)
    proc = subprocess.run(
        [SYSTEM_PYTHON, str(CHECKER), str(out), *extra], capture_output=True, text=True, timeout=300, env=env
    )
    assert proc.stdout.strip(), f"checker printed nothing; stderr:\n{proc.stderr[-3000:]}"
    report = json.loads(proc.stdout)
    assert proc.returncode == 0 and report["ok"], json.dumps(report["failures"], indent=1)
    return report


def test_pyqgis_opens_the_project(tmp_path: Path) -> None:
    out = make_outputs(tmp_path / "out")
    write_qgis(out, GRID)
    report = run_checker(out, "--crs", "EPSG:3067", "--band", "6", "--render", str(tmp_path / "png"))
    assert report["layer_count"] == 14
    layers = report["layers"]
    assert layers["routes.geojson"]["features"] == 3
    assert layers["routes.geojson"]["style"]["categories"] == ["north", "south", "blocked"]
    assert layers["points.geojson"]["features"] == 5 and layers["segments.geojson"]["features"] == 4
    assert layers["layers/coverage.tif"]["style"]["band"] == 6
    assert layers["layers/coverage.tif"]["style"]["ramp_items"] == 7
    assert all(e["qml"]["loaded"] for e in layers.values())
    # shown when the project opens: the vectors and one raster, the obstacle heights; the other rasters unchecked
    assert report["checked"] == [
        "points.geojson", "routes.geojson", "segments.geojson", "towers.geojson", "volumes.geojson", "zones.geojson",
        "layers/obstacles.tif",
    ]  # fmt: skip
    # the initial view draws something and is not black
    assert report["renders"]["project"]["drawn"] > 0.01 and report["renders"]["project"]["black"] < 0.05
    # rendered, each leg has its class's colour (the checker fails otherwise): the legs of link_min 0.5 (the best
    # class, green), 0.3, 0.12 and 0.03 (the poorest, red) in four different colours
    legs = {leg["link_min"]: tuple(leg["colour"]) for leg in report["renders"]["leg_colours"]}
    assert set(legs) == {0.5, 0.3, 0.12, 0.03} and len(set(legs.values())) == 4
    assert legs[0.03] == (215, 25, 28) and legs[0.5] == (26, 152, 80)  # the ends of the ramp


def test_pyqgis_checker_fails_on_a_wrong_band(tmp_path: Path) -> None:
    out = make_outputs(tmp_path / "out", with_new=False)
    write_qgis(out, GRID, default_level=3)
    with pytest.raises(AssertionError, match="band 3, expected 6"):
        run_checker(out, "--band", "6")


def test_project_moves_with_its_folder(tmp_path: Path) -> None:
    out = make_outputs(tmp_path / "out", with_new=False)
    write_qgis(out, GRID)
    moved = tmp_path / "elsewhere" / "copy"
    shutil.copytree(out, moved)
    shutil.rmtree(out)
    run_checker(moved, "--crs", "EPSG:3067")


if __name__ == "__main__":  # build a folder to look at: python tests/test_qgis.py DIR
    folder = make_outputs(Path(sys.argv[1]))
    print(write_qgis(folder, GRID)[-1])


def test_footprints_show_how_sure_each_height_is() -> None:
    """obstacles.geojson's style: one category per height source present, measured in browns, guessed in orange
    (a type's default) and red (nothing known), in the vocabulary's order; an unknown source in grey."""
    from bvlos.export.styles import footprints_source_style

    style = footprints_source_style(["default", "height", "mystery", "type_default"])
    renderer = ET.fromstring(style.qml()).find("renderer-v2")
    assert (renderer.get("type"), renderer.get("attr")) == ("categorizedSymbol", "height_source")
    values = [c.get("value") for c in renderer.findall("categories/category")]
    assert values == ["height", "type_default", "default", "mystery"]
    colours = {}
    for cat in renderer.findall("categories/category"):
        symbol = renderer.find(f"symbols/symbol[@name='{cat.get('symbol')}']")
        colour = next(o.get("value") for o in symbol.iter("Option") if o.get("name") == "color")
        colours[cat.get("value")] = colour.split(",")[:3]
    assert colours["default"] == ["227", "26", "28"] and colours["type_default"] == ["253", "141", "60"]
    assert colours["mystery"] == ["150", "150", "150"]
