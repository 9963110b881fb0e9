"""bvlos.export.geotiff: descriptions, units and tags; Cloud-Optimised GeoTIFFs with overviews for large boxes."""

from __future__ import annotations

import hashlib
import subprocess
from pathlib import Path

import numpy as np
import pytest
import rasterio
from pyproj import CRS

from bvlos.export.geotiff import COG_MIN_SIDE, level_descriptions, level_tags, write_layer
from bvlos.grid import Grid

# 1100 x 40 cells of 10 m: wider than COG_MIN_SIDE (1024), so written as a COG
WIDE = Grid(CRS.from_epsg(3067), (385000.0, 6672000.0, 385000.0 + 11000.0, 6672400.0), 10.0, 3)
SMALL = Grid(CRS.from_epsg(3067), (385000.0, 6672000.0, 385200.0, 6672200.0), 10.0, 3)


def test_level_descriptions_and_tags():
    assert level_descriptions(SMALL) == ["level 1: 10 m", "level 2: 20 m", "level 3: 30 m"]
    assert level_tags(SMALL)[1] == {"level": "2", "altitude_m": "20", "bottom_m": "15", "top_m": "25"}


def test_large_box_is_a_cloud_optimised_geotiff(tmp_path: Path):
    assert max(WIDE.width, WIDE.height) > COG_MIN_SIDE
    values = np.random.default_rng(1).random(WIDE.shape3d).astype(np.float32)
    path = tmp_path / "risk.tif"
    write_layer(
        path, values, WIDE, descriptions=level_descriptions(WIDE), units="1", tags={"layer": "risk"},
        band_tags=level_tags(WIDE), resampling="average",
    )  # fmt: skip
    with rasterio.open(path) as src:
        assert src.tags(ns="IMAGE_STRUCTURE")["LAYOUT"] == "COG"
        assert src.overviews(1) == [2, 4]  # halvings until the overview fits one 512-cell tile: 550, 275
        assert src.block_shapes[0] == (512, 512)  # tiled
        assert list(src.descriptions) == level_descriptions(WIDE) and src.units == ("1", "1", "1")
        assert src.tags()["layer"] == "risk" and src.tags(2)["level"] == "2"
        np.testing.assert_array_equal(src.read(), values)
        assert src.crs.to_epsg() == 3067 and src.transform == WIDE.transform and src.nodata is None
    digest = hashlib.sha256(path.read_bytes()).hexdigest()
    write_layer(
        path, values, WIDE, descriptions=level_descriptions(WIDE), units="1", tags={"layer": "risk"},
        band_tags=level_tags(WIDE), resampling="average",
    )  # fmt: skip
    assert hashlib.sha256(path.read_bytes()).hexdigest() == digest  # the same bytes again


def test_gdal_validates_the_cog(tmp_path: Path):
    """GDAL's own COG validator, where the system python has it (Debian's python3-gdal)."""
    path = tmp_path / "mask.tif"
    write_layer(path, np.ones(WIDE.shape, np.uint8), WIDE, descriptions=["mask"], units="1")
    code = (
        "import sys; from osgeo_utils.samples.validate_cloud_optimized_geotiff import validate; "
        "errors, warnings, _ = validate(sys.argv[1]); print(errors); sys.exit(1 if errors else 0)"
    )
    try:
        proc = subprocess.run(["/usr/bin/python3", "-c", code, str(path)], capture_output=True, text=True, timeout=60)
    except FileNotFoundError:
        pytest.skip("/usr/bin/python3 not found")
    if "ModuleNotFoundError" in proc.stderr or "ImportError" in proc.stderr:
        pytest.skip("the system python has no osgeo_utils (apt-get install python3-gdal)")
    assert proc.returncode == 0, proc.stdout + proc.stderr


def test_small_box_is_a_plain_geotiff(tmp_path: Path):
    path = tmp_path / "obstacles.tif"
    write_layer(path, np.zeros(SMALL.shape, np.float32), SMALL, descriptions=["obstacle top"], units="m")
    with rasterio.open(path) as src:
        assert src.driver == "GTiff" and src.overviews(1) == []
        assert src.descriptions == ("obstacle top",) and src.units == ("m",)


def test_misuse_is_a_value_error(tmp_path: Path):
    with pytest.raises(ValueError, match="is not the grid's"):
        write_layer(tmp_path / "x.tif", np.zeros((3, 5, 5), np.uint8), SMALL)
    with pytest.raises(ValueError, match="descriptions has 2 entries for 3 band"):
        write_layer(tmp_path / "x.tif", np.zeros(SMALL.shape3d, np.uint8), SMALL, descriptions=["a", "b"])


def test_a_cog_is_the_cog_drivers_own_bytes(tmp_path: Path):
    """write_layer makes its COG by a copy from memory (which frees the GIL): the file is byte for byte the one
    GDAL's COG driver writes directly from the same array, descriptions, units, nodata and tags."""
    values = np.random.default_rng(2).random(WIDE.shape3d).astype(np.float32)
    values[0, :3, :5] = np.nan
    kwargs = dict(nodata=float("nan"), descriptions=level_descriptions(WIDE), units="dBm", tags={"layer": "rsrp"},
                  band_tags=level_tags(WIDE), resampling="average")  # fmt: skip
    path = tmp_path / "rsrp.tif"
    write_layer(path, values, WIDE, **kwargs)
    direct = tmp_path / "direct.tif"
    profile = dict(driver="COG", width=WIDE.width, height=WIDE.height, count=WIDE.levels, dtype="float32",
                   crs=WIDE.crs.to_wkt(), transform=WIDE.transform, compress="deflate", nodata=float("nan"),
                   blocksize=512, overview_resampling="average", bigtiff="if_safer")  # fmt: skip
    with rasterio.open(direct, "w", **profile) as dst:
        dst.write(values)
        for i, text in enumerate(level_descriptions(WIDE), start=1):
            dst.set_band_description(i, text)
        dst.units = ["dBm"] * WIDE.levels
        dst.update_tags(layer="rsrp")
        for i, band in enumerate(level_tags(WIDE), start=1):
            dst.update_tags(i, **band)
    assert path.read_bytes() == direct.read_bytes()
    with rasterio.open(path) as src:
        assert src.units == ("dBm",) * 3 and src.tags(3)["altitude_m"] == "30" and np.isnan(src.nodata)
        assert src.tags(ns="IMAGE_STRUCTURE")["LAYOUT"] == "COG"
