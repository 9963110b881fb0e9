"""Limits on what is read (bvlos.limits): hostile sources refused with one line, or read in linear time.

Each hostile file is built small in tmp_path; the limits that would need large files to reach are lowered with
monkeypatch (the code reads them at call time).
"""

from __future__ import annotations

import bz2
import gzip
import json
import re
import zipfile
from pathlib import Path

import numpy as np
import pytest
import rasterio
import shapely
from rasterio.transform import from_origin

import bvlos.limits
from bvlos.cli import main
from bvlos.errors import InputError
from bvlos.ingest.obstacles import obstacles_from_features
from bvlos.io.area import read_area
from bvlos.io.flightfiles import read_flight_file
from bvlos.io.opencellid import read_opencellid
from bvlos.io.osm import MAX_REPAIR_VERTICES, MAX_WAY_NODES, read_osm, read_osm_buildings
from bvlos.io.population import read_population
from bvlos.io.terrain import read_dem
from bvlos.io.zones import read_zones
from bvlos.limits import MAX_DEPTH, read_memory_limit
from conftest import OK_MISSION, SMALL_CRS, SMALL_X0, SMALL_Y1, write_small_area

HEAD = '<?xml version="1.0" encoding="UTF-8"?>\n<osm version="0.6" generator="test">\n'
TRIANGLE = (
    '<node id="1" lat="60.1" lon="24.9"/><node id="2" lat="60.2" lon="24.9"/><node id="3" lat="60.2" lon="25.0"/>\n'
)


def one_line(exc: pytest.ExceptionInfo[BaseException]) -> str:
    text = str(exc.value)
    assert "\n" not in text
    return text


def triangle_way(way_id: int, nodes: int) -> str:
    """A closed building way running ``nodes`` times round the same triangle (1, 2, 3): invalid, every edge doubled."""
    refs = "".join(f'<nd ref="{1 + i % 3}"/>' for i in range(nodes - 1)) + '<nd ref="1"/>'
    return f'<way id="{way_id}">{refs}<tag k="building" v="yes"/></way>\n'


def write_osm_gz(path: Path, body: str) -> Path:
    with gzip.open(path, "wb") as f:
        f.write((HEAD + body + "</osm>\n").encode())
    return path


# ------------------------------------------------------------------------------ 1. OSM in linear time
def test_a_way_longer_than_osm_allows_is_refused(tmp_path):
    # 12,000 nodes round a triangle: 80 s in make_valid before, and libosmium's assembler grows faster than linear
    path = write_osm_gz(tmp_path / "long.osm.gz", TRIANGLE + triangle_way(7, 12_000))
    with pytest.raises(InputError) as exc:
        read_osm_buildings(path)
    assert one_line(exc) == (
        f"{path}: way 7 has 12,000 nodes, more than the {MAX_WAY_NODES:,} an OSM way can have; the file is not an OSM "
        "extract (export it again from OSM data)"
    )


def test_a_long_invalid_ring_becomes_its_convex_hull(tmp_path, monkeypatch):
    # 1,999 nodes round the triangle: over MAX_REPAIR_VERTICES, so no make_valid (whose time grows as the square of
    # the nodes: 2 s for such a way before): its hull; a ring of MAX_REPAIR_VERTICES - 2 nodes is still repaired
    repaired: list[int] = []
    make_valid = shapely.make_valid

    def spy(geom, *args, **kwargs):
        repaired.append(int(shapely.get_num_coordinates(geom)))
        return make_valid(geom, *args, **kwargs)

    monkeypatch.setattr(shapely, "make_valid", spy)
    body = TRIANGLE + triangle_way(1, 1_999) + triangle_way(2, MAX_REPAIR_VERTICES - 2)
    with pytest.warns(UserWarning, match="closed from the nodes present"):
        bld = read_osm_buildings(write_osm_gz(tmp_path / "rings.osm.gz", body))
    assert repaired == [MAX_REPAIR_VERTICES - 2]
    assert list(bld["osm_id"]) == [1, 2]
    # both come out as the triangle (0.1 x 0.1 degrees / 2): hulled (way 1) or repaired by make_valid (way 2)
    assert [round(g.area, 12) for g in bld.geometry] == [0.005, 0.005]
    assert set(bld["footprint"]) == {"partial_way"}


def test_a_tag_value_too_long_is_an_input_error(tmp_path):
    # osmium raises ValueError ("OSM tag value is too long"), which escaped as a traceback before
    body = '<node id="1" lat="60.1" lon="24.9"><tag k="building" v="' + "a" * 2_000 + '"/></node>\n'
    path = write_osm_gz(tmp_path / "tag.osm.gz", body)
    with pytest.raises(InputError, match=r"tag\.osm\.gz: cannot read the OSM file \(OSM tag value is too long\)") as e:
        read_osm(path)
    one_line(e)


# ------------------------------------------------------------------------------ 3. decompression bombs
@pytest.fixture
def small_bomb_limit(monkeypatch):
    """Decompressed sizes above 1 MiB (and 100 x the file) refused, so that a bomb fits in a test."""
    monkeypatch.setattr(bvlos.limits, "MIN_DECOMPRESSED_LIMIT", 2**20)
    return 2**20


BLANKS = b" " * (3 * 2**20)  # 3 MiB: gzip makes some 3 KB of it


def test_osm_gz_and_bz2_bombs_are_refused(tmp_path, small_bomb_limit):
    for name, opener in (("bomb.osm.gz", gzip.open), ("bomb.osm.bz2", bz2.open)):
        path = tmp_path / name
        with opener(path, "wb") as f:
            f.write(HEAD.encode() + BLANKS + b"</osm>\n")
        with pytest.raises(InputError) as exc:
            read_osm(path)
        size = path.stat().st_size
        assert size * 100 < small_bomb_limit
        assert one_line(exc) == (
            f"{path}: the OSM file decompresses to more than 1 MiB (100 times its {bvlos.limits._size(size)}, at least "
            "1 MiB): refused as a decompression bomb; decompress it yourself if it is genuine"
        )


def test_a_compressed_file_within_the_ratio_is_read(tmp_path, small_bomb_limit):
    # 2 MiB of OSM text that compresses less than 100:1 (random-ish ids) is above 1 MiB but within 100 x the file
    nodes = "".join(
        f'<node id="{i}" lat="60.{i * 7919 % 100000:05d}" lon="24.{i * 104729 % 100000:05d}"/>\n'
        for i in range(1, 40_000)
    )
    path = write_osm_gz(tmp_path / "fine.osm.gz", nodes + '<node id="99999999" lat="60.1" lon="24.9">'
                        '<tag k="building" v="yes"/></node>\n')  # fmt: skip
    assert len(gzip.decompress(path.read_bytes())) > small_bomb_limit
    with pytest.warns(UserWarning, match="mapped as a node"):
        assert len(read_osm_buildings(path)) == 1


def test_opencellid_xyz_and_hgt_bombs_are_refused(tmp_path, small_bomb_limit):
    cells = tmp_path / "cells.csv.gz"
    with gzip.open(cells, "wb") as f:
        f.write(b"radio,mcc,net,area,cell,unit,lon,lat,range,samples,changeable,created,updated,averageSignal\n")
        f.write(b"LTE,244,91,1,1,0,24.9,60.1,1000,5,1,1600000000,1600000000,0\n" + b"\n" * len(BLANKS))
    xyz = tmp_path / "dem.xyz.gz"
    with gzip.open(xyz, "wb") as f:
        f.write(b"0 0 1\n" + BLANKS)
    hgt = tmp_path / "N60E024.hgt.zip"
    with zipfile.ZipFile(hgt, "w", zipfile.ZIP_DEFLATED) as z:
        z.writestr("N60E024.hgt", b"\0" * len(BLANKS))
    for path, read, what in (
        (cells, read_opencellid, "OpenCelliD file"),
        (xyz, lambda p: read_dem(p, crs="EPSG:3067"), "gzipped XYZ DEM"),
        (hgt, read_dem, "zipped SRTM tile"),
    ):
        with pytest.raises(InputError, match=re.escape(f"{path}: the {what} decompresses to more than 1 MiB")) as e:
            read(path)
        assert one_line(e).endswith("refused as a decompression bomb; decompress it yourself if it is genuine")


# ------------------------------------------------------------------------------ 2. rasters held to the memory limit
def write_fine_raster(
    path: Path, side_px: int, pixel_m: float, value: float = 0.0, crs: str = "EPSG:3067", top_left=(385000, 6672040)
) -> Path:
    """A deflated float32 GeoTIFF of ``side_px`` square pixels of ``pixel_m`` metres from ``top_left``: tiny on
    disk."""
    with rasterio.open(
        path, "w", driver="GTiff", width=side_px, height=side_px, count=1, dtype="float32", crs=crs,
        transform=from_origin(*top_left, pixel_m, pixel_m), compress="deflate", tiled=True,
        blockxsize=1024, blockysize=1024,
    ) as dst:  # fmt: skip
        dst.write(np.full((1, side_px, side_px), value, dtype=np.float32))
    return path


def test_a_population_window_over_the_limit_is_refused_before_reading(tmp_path):
    path = write_fine_raster(tmp_path / "pop2cm.tif", 2_000, 0.02)
    bounds = (385000.0, 6672000.0, 385040.0, 6672040.0)  # the whole raster: 2,000 x 2,000 pixels
    with read_memory_limit(10 * 2**20), pytest.raises(InputError) as exc:
        read_population(path, bounds=bounds, bounds_crs="EPSG:3067")
    assert one_line(exc) == (
        f"{path}: reading the population raster over the box needs 2,000 x 2,000 = 4,000,000 pixels of 0.02 x 0.02 m "
        "(45.8 MiB), more than --max-memory (10 MiB); resample it to coarser pixels first (gdalwarp -tr 100 100 -r sum "
        "keeps the counts), or raise --max-memory"
    )
    with read_memory_limit(50 * 2**20):  # 4e6 pixels x (4 + 8) bytes = 45.8 MiB fit
        assert read_population(path, bounds=bounds, bounds_crs="EPSG:3067").values.shape == (2_000, 2_000)


def test_a_dem_window_over_the_limit_is_refused_before_reading(tmp_path):
    path = write_fine_raster(tmp_path / "dem2cm.tif", 2_000, 0.02, 12.0)
    dem = read_dem(path)  # no limit set: the memory available, which holds it
    assert dem.heights.shape == (2_000, 2_000)
    with read_memory_limit(2**20), pytest.raises(InputError) as exc:
        read_dem(path)
    assert one_line(exc) == (
        f"{path}: reading the DEM over the box needs 2,000 x 2,000 = 4,000,000 pixels of 0.02 x 0.02 m (53.4 MiB), "
        "more than --max-memory (1 MiB); resample it to coarser pixels first (gdalwarp -tr 10 10 -r average), or raise "
        "--max-memory"
    )


def test_route_max_memory_covers_the_population_raster(tmp_path, capsys):
    # the small area's plan needs some 330 MiB; its population raster of 2 cm pixels 10,000 x 10,000 (1.1 GiB)
    area = write_small_area(tmp_path / "area", [OK_MISSION])
    (area.parent / "population.tif").unlink()
    write_fine_raster(area.parent / "population.tif", 10_000, 0.02, crs=SMALL_CRS, top_left=(SMALL_X0, SMALL_Y1))
    status = main(["route", str(area), "--out", str(tmp_path / "out"), "--max-memory", "600M", "--no-cache"])
    err = capsys.readouterr().err.strip().splitlines()
    assert status == 2
    assert err[-1].startswith(f"bvlos: error: {area.parent / 'population.tif'}: reading the population raster over")
    assert "more than --max-memory (600 MiB)" in err[-1]
    assert not (tmp_path / "out").exists()


# ------------------------------------------------------------------------------ 4. nesting and long integers
def test_deeply_nested_zone_files_are_refused(tmp_path):
    for name, text in (
        ("lists.json", "[" * 100_000 + "]" * 100_000),
        ("objects.json", '{"a":' * 100_000 + "1" + "}" * 100_000),
    ):
        (tmp_path / name).write_text(text)
        with pytest.raises(InputError) as exc:
            read_zones(tmp_path / name)
        assert one_line(exc) == (
            f"{tmp_path / name}: nested more than {MAX_DEPTH} levels deep (arrays or objects within each other); the "
            "no-fly zone file is not what bvlos reads"
        )
    # deep enough to parse, too deep to be a zone file: the key is named
    (tmp_path / "mid.json").write_text(
        '{"type": "FeatureCollection", "features": [], "x": ' + "[" * 100 + "]" * 100 + "}"
    )
    with pytest.raises(
        InputError, match=r"mid\.json: x\[0\]\[0\]\[0\]\[0\]\[0\]\[0\]\[0\]\.\.\. is nested more than 64"
    ):
        read_zones(tmp_path / "mid.json")


def test_long_integers_in_zone_files_name_the_key(tmp_path):
    for digits in (30, 5_000):  # beyond int64; beyond Python's int-str limit (ValueError before)
        doc = '{"type": "FeatureCollection", "features": [{"type": "Feature", "properties": {"upper": ' + "9" * digits
        (tmp_path / "z.json").write_text(doc + '}, "geometry": null}]}')
        with pytest.raises(InputError) as exc:
            read_zones(tmp_path / "z.json")
        assert one_line(exc) == (
            f"{tmp_path / 'z.json'}: features[0].properties.upper is an integer of {digits} digits, beyond the 64-bit "
            "integers bvlos reads; fix the no-fly zone file"
        )


def test_deep_and_long_toml_area_files_are_refused(tmp_path, capsys):
    deep = tmp_path / "deep.toml"
    deep.write_text("a = " + "[" * 100_000 + "]" * 100_000 + "\n")
    with pytest.raises(InputError, match=rf"deep\.toml: nested more than {MAX_DEPTH} levels deep") as exc:
        read_area(deep)
    one_line(exc)
    huge = tmp_path / "huge.toml"
    huge.write_text('name = "x"\n[grid]\ncell = ' + "9" * 5_000 + "\n")
    with pytest.raises(InputError) as exc:
        read_area(huge)
    assert one_line(exc) == (
        f"{huge}: line 3 (key cell) holds an integer of thousands of digits, beyond the 64-bit integers bvlos reads; "
        "fix the area file"
    )
    long = tmp_path / "long.toml"
    long.write_text('name = "x"\n[grid]\ncell = ' + "9" * 300 + "\n")
    with pytest.raises(InputError) as exc:
        read_area(long)
    assert one_line(exc) == (
        f"{long}: grid.cell is an integer of 300 digits, beyond the 64-bit integers bvlos reads; fix the area file"
    )
    # and through the CLI: one line, status 2
    assert main(["info", str(deep)]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and err[0].startswith(f"bvlos: error: {deep}: nested more than")


# ------------------------------------------------------------------------------ 5. files read whole
def test_json_and_toml_files_over_the_size_limit_are_refused(tmp_path, monkeypatch):
    monkeypatch.setattr(bvlos.limits, "MAX_JSON_BYTES", 1_000)
    monkeypatch.setattr(bvlos.limits, "MAX_AREA_FILE_BYTES", 500)
    zones = tmp_path / "zones.json"
    zones.write_text(json.dumps({"type": "FeatureCollection", "features": [], "pad": "x" * 1_000}))
    with pytest.raises(InputError) as exc:
        read_zones(zones)
    assert one_line(exc) == (
        f"{zones}: the no-fly zone file is 1.03 KiB, more than the 1000 B bvlos reads whole; split it or keep only the "
        "features over the area"
    )
    area = tmp_path / "area.toml"
    area.write_text('name = "x"\n# ' + "x" * 600 + "\n")
    with pytest.raises(InputError, match=r"area\.toml: the area file is 614 B, more than the 500 B bvlos reads whole"):
        read_area(area)


def test_a_long_line_over_itself_is_buffered_as_its_hull(tmp_path):
    # a power line of 301 nodes round the triangle: buffered as it is, it was the triangle's outline (0.6 s here,
    # 30 s at 2,000 nodes); as its hull it is the whole triangle grown by the buffer
    refs = "".join(f'<nd ref="{1 + i % 3}"/>' for i in range(301))
    body = TRIANGLE + f'<way id="5">{refs}<tag k="power" v="line"/></way>\n'
    raw = read_osm(write_osm_gz(tmp_path / "line.osm.gz", body), buildings=False, telecom=False)
    obstacles = obstacles_from_features(raw.obstacles, line_buffer_m=5.0, node_buffer_m=5.0)
    assert len(obstacles) == 1
    footprint = obstacles.geometry[0]
    triangle = shapely.Polygon([(24.9, 60.1), (24.9, 60.2), (25.0, 60.2)])
    assert footprint.contains(triangle.buffer(-1e-6))  # the triangle's inside is covered, not just its outline


def test_a_deep_flight_file_is_refused(tmp_path):
    path = tmp_path / "routes.geojson"
    path.write_text('{"type": "FeatureCollection", "features": ' + "[" * 100_000 + "]" * 100_000 + "}")
    with pytest.raises(InputError, match=r"routes\.geojson: JSON nested 100,001 deep; bvlos reads at most 32") as exc:
        read_flight_file(path)
    one_line(exc)
