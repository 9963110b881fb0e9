"""Real-map ingestion through the area file and the CLI: every source kind, every layer, bad data.

The synthetic cases edit the small area of conftest.py; the real ones read ../shared/data.
"""

from __future__ import annotations

import json
import re

import numpy as np
import pytest
import rasterio

from bvlos.cli import main
from bvlos.io.area import read_area
from bvlos.workflow.inputs import read_inputs
from bvlos.workflow.layers import build_layers, build_towers
from conftest import OK_MISSION, write_small_area


def run(args, capsys):
    code = main(args)
    out, err = capsys.readouterr()
    return code, out, err


def replace(path, old, new):
    text = path.read_text()
    assert old in text
    path.write_text(text.replace(old, new))


# ---------------------------------------------------------------------------------------------- bad data
def test_population_polygons_without_the_column(tmp_path, capsys):
    area = write_small_area(tmp_path / "src", [OK_MISSION])
    (tmp_path / "src" / "pop.geojson").write_text(
        json.dumps(
            {
                "type": "FeatureCollection",
                "features": [
                    {
                        "type": "Feature",
                        "properties": {"residents": 10},
                        "geometry": {
                            "type": "Polygon",
                            "coordinates": [[[24.9, 60.1], [25.0, 60.1], [25.0, 60.2], [24.9, 60.1]]],
                        },
                    }
                ],
            }
        )
    )
    replace(area, 'population = "population.tif"', 'population = "pop.geojson"')
    code, _, err = run(["route", str(area), "--out", str(tmp_path / "out")], capsys)
    assert code == 2 and not (tmp_path / "out").exists()
    assert re.search(r"pop\.geojson: population grid has no column 'population'; its columns are residents", err)


def test_population_raster_elsewhere_is_an_error(tmp_path, capsys):
    area = write_small_area(tmp_path / "src", [OK_MISSION])
    with rasterio.open(
        tmp_path / "src" / "far.tif",
        "w",
        driver="GTiff",
        width=4,
        height=4,
        count=1,
        dtype="float32",
        crs="EPSG:3067",
        transform=rasterio.transform.from_origin(100000, 7000000, 100, 100),
    ) as dst:
        dst.write(np.ones((1, 4, 4), np.float32))
    replace(area, 'population = "population.tif"', 'population = "far.tif"')
    code, _, err = run(["route", str(area), "--out", str(tmp_path / "out")], capsys)
    assert code == 2 and "far.tif: the population source does not overlap the box" in err


def test_unreadable_raster(tmp_path, capsys):
    area = write_small_area(tmp_path / "src", [OK_MISSION])
    (tmp_path / "src" / "population.tif").write_bytes(b"not a tiff at all")
    code, _, err = run(["route", str(area), "--out", str(tmp_path / "out")], capsys)
    assert code == 2 and re.search(r"population\.tif: cannot read", err), err


def test_towers_all_out_of_reach(tmp_path, capsys):
    area = write_small_area(tmp_path / "src", [OK_MISSION])
    (tmp_path / "src" / "towers.csv").write_text(
        "radio,mcc,net,area,cell,unit,lon,lat,range,samples,changeable,created,updated,averageSignal\n"
        "LTE,244,91,1,1,0,25.5,60.5,1000,5,1,1,1,0\n"
    )
    code, _, err = run(["route", str(area), "--out", str(tmp_path / "out")], capsys)
    assert code == 2 and "none of the 1 tower rows of sources.towers lies in or within 4 cells of the box" in err


def test_tower_filter_keeps_only_the_named_radio(tmp_path, capsys):
    area = write_small_area(tmp_path / "src", [OK_MISSION], extra='[towers]\nradio = ["NR"]\n')
    code, _, err = run(["route", str(area), "--out", str(tmp_path / "out")], capsys)
    assert code == 2 and "none of the 3 tower rows" in err  # the three rows are LTE


def test_invalid_zone_geometry_is_repaired_and_counted(tmp_path, capsys, caplog):
    area = write_small_area(tmp_path / "src", [OK_MISSION])
    # a bow-tie (self-intersecting) zone over the south-east corner of the box
    (tmp_path / "src" / "nofly.geojson").write_text(
        json.dumps(
            {
                "type": "FeatureCollection",
                "features": [
                    {
                        "type": "Feature",
                        "properties": {"name": "bow"},
                        "geometry": {
                            "type": "Polygon",
                            "coordinates": [
                                [
                                    [24.9395, 60.1700],
                                    [24.9420, 60.1715],
                                    [24.9420, 60.1700],
                                    [24.9395, 60.1715],
                                    [24.9395, 60.1700],
                                ]
                            ],
                        },
                    }
                ],
            }
        )
    )
    with caplog.at_level("WARNING", logger="bvlos"):
        code, _, _ = run(["route", str(area), "--out", str(tmp_path / "out")], capsys)
    assert code == 0
    # logged as one warning line by the CLI, not raised
    (record,) = [r for r in caplog.records if "repaired" in r.getMessage()]
    assert record.levelname == "WARNING" and "nofly.geojson" in record.getMessage()


# ---------------------------------------------------------------------------------------------- real data
LARGE_BBOX = [24.93018, 60.15916, 24.95841, 60.18411]


def large_area(tmp_path, data, extra=""):
    h, f = data / "helsinki", data / "finland"
    text = f'''
name = "helsinki-large"
bbox = {LARGE_BBOX}
cell_size_m = 10
[sources]
buildings = "{h / "helsinki_centre_large.osm.pbf"}"
towers = ["{h / "opencellid_helsinki_region.csv"}", "osm"]
no_fly = ["{f / "zones_prohibited_restricted.geojson"}", "{f / "zones_controlled_airspace.geojson"}"]
no_fly_osm = true
population = "{h / "population_eurostat_2021_1km_epsg3035.tif"}"
[population]
band = 1
dasymetric = true
[towers]
radio = ["LTE"]
cluster_radius_m = 6
{extra}
'''
    path = tmp_path / "large.toml"
    path.write_text(text)
    return read_area(path)


@pytest.mark.realdata
def test_large_helsinki_every_source(tmp_path, real_data):
    area = large_area(tmp_path, real_data)
    inputs = read_inputs(area)
    # 1,669 building areas (1,368 ways + 130 relations + part-only areas, less what the extract cut)
    assert len(inputs.buildings) > 1500
    assert {"man_made=flagpole", "man_made=mast", "man_made=chimney"} <= set(inputs.obstacles["kind"])
    # the region file's 7,575 rows and the extract's 8 telecom nodes
    assert len(inputs.tower_rows) == 7575 + 8
    layers = build_layers(area, inputs)
    towers = build_towers(area, inputs)
    ids = [i for ids in towers.table["source_ids"] for i in ids]
    assert any(i.startswith("osm-") for i in ids)
    radios = set(",".join(towers.table["radio"]).split(","))
    assert "GSM" not in radios and "UMTS" not in radios  # [towers] radio = ["LTE"]
    # Hotelli Torni is tagged 70 m; two untagged-name building parts of the large extract 74 m
    assert layers.obstacles.max() == pytest.approx(74.0)
    torni = inputs.buildings[inputs.buildings["name"] == "Hotelli Torni"].to_crs(area.grid.crs).representative_point()
    c, r = area.grid.cell_of(torni.x, torni.y)
    assert layers.obstacles[r, c].max() == pytest.approx(70.0)
    # EFP50 Kruununhaka blocks every level of its cells; the military area (Kaartin kasarmi) too
    assert layers.nofly.all(axis=0).mean() > 0.05
    # dasymetric: residents only where buildings are; the sea south of the Market Square is empty
    g = area.grid
    x, y = g.from_lonlat(24.9570, 60.1620)
    col, row = g.cell_of(x, y)
    assert layers.population[row - 5 : row + 5, col - 5 : col + 5].sum() == 0
    assert layers.population.sum() > 10_000


@pytest.mark.realdata
def test_large_helsinki_route_end_to_end(tmp_path, real_data, capsys):
    mission = '[[missions]]\nname = "north-south"\nstart = [24.9449, 60.1713, 60]\ngoal = [24.9502, 60.1775, 60]\n'
    large_area(tmp_path, real_data, extra=mission)
    out = tmp_path / "out"
    code, stdout, _ = run(["-q", "route", str(tmp_path / "large.toml"), "--out", str(out)], capsys)
    assert code == 0, stdout
    for name in ("obstacles", "nofly", "nofly_levels", "population", "risk", "free"):
        with rasterio.open(out / "layers" / f"{name}.tif") as src:
            assert src.crs.to_epsg() == 32635 and src.transform.a == 10.0


def test_overpass_source_is_wired_with_the_box_and_the_cache_folder(tmp_path, monkeypatch, capsys):
    """sources.buildings = "overpass": the download covers the box (plus a margin) and is cached in
    sources.cache_folder; its buildings become obstacles like a file's (the download itself is
    tested offline in test_osm.py)."""
    import geopandas as gpd
    import pandas as pd
    import shapely

    import bvlos.workflow.inputs as sources
    from bvlos.io.osm import OsmFeatures, empty_buildings

    area_file = write_small_area(tmp_path / "src", [OK_MISSION])
    replace(area_file, 'buildings = "buildings.geojson"', 'buildings = "overpass"\ncache_folder = "cache"')
    area = read_area(area_file)
    calls = []

    def fake_read_overpass(bbox, cache_folder, **kwargs):
        calls.append((bbox, cache_folder))
        west, south, east, north = bbox
        lon, lat = (west + east) / 2, (south + north) / 2  # one 30 m tall building at the centre
        row = empty_buildings().reindex([0])
        row["building"], row["height"], row["osm_type"], row["osm_id"] = "yes", "30", "way", 1
        footprint = shapely.box(lon - 1e-4, lat - 5e-5, lon + 1e-4, lat + 5e-5)
        buildings = gpd.GeoDataFrame(row.drop(columns="geometry"), geometry=[footprint], crs="EPSG:4326")
        return OsmFeatures(buildings=buildings, obstacles=empty_buildings(), telecom=pd.DataFrame())

    monkeypatch.setattr(sources, "read_overpass", fake_read_overpass)
    inputs = read_inputs(area)
    ((bbox, cache),) = calls
    assert cache == tmp_path / "src" / "cache"
    w, s, e, n = area.grid.bbox_wgs84()
    assert bbox[0] < w and bbox[1] < s and bbox[2] > e and bbox[3] > n  # box plus a margin
    layers = build_layers(area, inputs)
    assert layers.obstacles.max() == 30.0
