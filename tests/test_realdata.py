"""The planning core on the real Helsinki data (../shared/data or $BVLOS_REAL_DATA).

Small OSM extract (real buildings), the real OpenCelliD cells of the centre, the HSY 2015
population raster (EPSG:3879) and the real Finnish prohibited zones; once with the box in the
raster's CRS, once in the default UTM zone (the raster reprojected).
"""

from __future__ import annotations

import json

import numpy as np
import pytest
import rasterio

from bvlos.cli import main
from bvlos.io.area import read_area
from bvlos.workflow.inputs import read_inputs
from bvlos.workflow.layers import build_layers

pytestmark = pytest.mark.realdata

BBOX = [24.93518, 60.16416, 24.95341, 60.17911]  # the small extract's bounds


def write_area(folder, data, crs: str | None) -> object:
    h = data / "helsinki"
    text = "\n".join(
        [
            'name = "helsinki-real"',
            f'crs = "{crs}"' if crs else "",
            f"bbox = {BBOX}",
            "cell_size_m = 10",
            "[sources]",
            f'buildings = "{h / "helsinki_centre_small.osm.pbf"}"',
            f'towers = ["{h / "opencellid_helsinki_centre.csv"}"]',
            f'population = "{h / "population_hsy_2015_250m_epsg3879.tif"}"',
            f'no_fly = ["{data / "finland" / "zones_prohibited_restricted.geojson"}"]',
            # both ends at real OpenCelliD cell positions
            "[[missions]]",
            'name = "sw-to-ne"',
            "start = [24.9390, 60.1652, 100]",
            "goal = [24.9502, 60.1775, 100]",
            "[[missions]]",
            'name = "centre-to-ne"',
            "start = [24.9449, 60.1713, 60]",
            "goal = [24.9502, 60.1775, 60]",
        ]
    )
    path = folder / "area.toml"
    path.write_text(text + "\n")
    return path


@pytest.mark.parametrize("crs", ["EPSG:3879", None], ids=["raster-crs", "utm-reprojected"])
def test_real_helsinki_routes(tmp_path, real_data, crs, capsys):
    area_file = write_area(tmp_path, real_data, crs)
    out = tmp_path / "out"
    assert main(["-q", "route", str(area_file), "--out", str(out)]) == 0
    features = json.loads((out / "routes.geojson").read_text())["features"]
    assert [f["properties"]["status"] for f in features] == ["ok", "ok"]
    for f in features:
        p = f["properties"]
        assert 0 < p["dependability"] < 0.5
        assert p["ground_safeness"] < 1.0  # the HSY raster puts people under the route
        assert len(p["towers"]) == len(f["geometry"]["coordinates"]) - 1  # one per leg
    towers = json.loads((out / "towers.geojson").read_text())["features"]
    # 345 real cells, many sharing a 10 m cell, merge into fewer towers that keep every row id
    ids = [i for t in towers for i in t["properties"]["source_ids"]]
    assert len(towers) < len(ids) <= 345 and len(set(ids)) == len(ids)
    with rasterio.open(out / "layers" / "obstacles.tif") as src:
        obstacles = src.read(1)
    # Hotelli Torni is tagged 70 m, the tallest building of the extract
    assert obstacles.max() == pytest.approx(70.0)
    with rasterio.open(out / "layers" / "nofly.tif") as src:
        nofly = src.read(1)
    assert 0.02 < nofly.mean() < 0.5  # EFP50 Kruununhaka crosses the north-east of the box


def test_population_total_kept_in_raster_crs(tmp_path, real_data):
    """Residents on the 10 m grid sum to the HSY pixels' residents weighted by their overlap with the box."""
    area = read_area(write_area(tmp_path, real_data, "EPSG:3879"))
    layers = build_layers(area, read_inputs(area))
    with rasterio.open(real_data / "helsinki" / "population_hsy_2015_250m_epsg3879.tif") as src:
        counts, t = src.read(1).astype(float), src.transform
    # overlap, in metres, of each 250 m pixel column and row with the grid's whole cells (same CRS, axis-aligned)
    xmin, ymin, xmax, ymax = area.grid.raster_bounds
    px0 = t.c + np.arange(counts.shape[1]) * t.a
    py1 = t.f + np.arange(counts.shape[0]) * t.e
    ox = np.clip(np.minimum(px0 + t.a, xmax) - np.maximum(px0, xmin), 0, None) / t.a
    oy = np.clip(np.minimum(py1, ymax) - np.maximum(py1 + t.e, ymin), 0, None) / -t.e
    expected = float((counts * oy[:, None] * ox[None, :]).sum())
    assert expected > 1000
    assert layers.population.sum() == pytest.approx(expected, rel=0.005)
