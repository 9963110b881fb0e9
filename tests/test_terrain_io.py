"""Reading DEMs: the real SRTM tile of Monaco and the NLS 10 m model of Helsinki (xyz.gz and its GeoTIFF twin),
synthetic files for exact windows and voids, and every bad input.

Expected heights are the data README's (spot heights of the places, 90 m or 10 m pixels) or read from the files
directly with rasterio / gzip in the test, never through the code under test.
"""

from __future__ import annotations

import gzip
import re
import zipfile
from pathlib import Path

import numpy as np
import pytest
import rasterio
from pyproj import CRS, Transformer
from rasterio.transform import from_origin

from bvlos.errors import InputError
from bvlos.io.terrain import Dem, read_dem

MONACO_BOX = (7.405, 43.724, 7.440, 43.752)
TO_3067 = Transformer.from_crs("EPSG:4326", "EPSG:3067", always_xy=True)


def _srtm(real_data: Path) -> Path:
    path = real_data / "monaco" / "srtm3_N43E007.hgt.zip"
    if not path.is_file():
        pytest.skip(f"{path} not found")
    return path


def _helsinki(real_data: Path, name: str) -> Path:
    path = real_data / "helsinki" / name
    if not path.is_file():
        pytest.skip(f"{path} not found")
    return path


def _at(dem: Dem, x: float, y: float) -> float:
    """The height of the pixel holding (x, y), in the DEM's CRS."""
    col, row = ~dem.transform * (x, y)
    return float(dem.heights[int(np.floor(row)), int(np.floor(col))])


def _write_tif(path: Path, values: np.ndarray, crs: str | None, transform, nodata: float | None) -> Path:
    profile = {"driver": "GTiff", "width": values.shape[1], "height": values.shape[0], "count": 1}
    profile |= {"dtype": values.dtype.name, "transform": transform, "nodata": nodata}
    if crs is not None:
        profile["crs"] = crs
    with rasterio.open(path, "w", **profile) as dst:
        dst.write(values, 1)
    return path


# --- SRTM -------------------------------------------------------------------------------------------------------


@pytest.mark.realdata
def test_srtm_tile_whole(real_data):
    dem = read_dem(_srtm(real_data))
    assert dem.heights.shape == (1201, 1201)
    assert dem.heights.dtype == np.float64
    assert dem.crs == CRS.from_epsg(4326)
    assert dem.resolution == pytest.approx((1 / 1200, 1 / 1200))
    # pixel-is-point: the transform maps the corners, half a pixel beyond the tile's 7..8 E, 43..44 N nodes
    half = 0.5 / 1200
    assert dem.bounds == pytest.approx((7 - half, 43 - half, 8 + half, 44 + half))
    assert dem.transform * (0.5, 0.5) == pytest.approx((7.0, 44.0))
    # the voids (-32768) are NaN, as many as the file holds
    with zipfile.ZipFile(_srtm(real_data)) as archive:
        raw = np.frombuffer(archive.read("N43E007.hgt"), dtype=">i2").reshape(1201, 1201)
    assert np.isnan(dem.heights).sum() == (raw == -32768).sum() > 0
    assert np.array_equal(dem.heights[raw != -32768], raw[raw != -32768].astype(np.float64))


@pytest.mark.realdata
@pytest.mark.parametrize(
    ("lon", "lat", "expected", "tolerance"),
    [
        (7.4230, 43.7350, 0.0, 2.0),  # Port Hercule, the water
        (7.4236, 43.7307, 57.0, 15.0),  # the Rocher: a 90 m pixel mixes the plateau (~60 m) and its cliffs
    ],
)
def test_srtm_heights_at_monaco_places(real_data, lon, lat, expected, tolerance):
    dem = read_dem(_srtm(real_data), window_lonlat=MONACO_BOX)
    assert _at(dem, lon, lat) == pytest.approx(expected, abs=tolerance)


@pytest.mark.realdata
def test_srtm_window_of_the_monaco_box(real_data):
    path = _srtm(real_data)
    dem = read_dem(path, window_lonlat=MONACO_BOX)
    full = read_dem(path)
    # the pixels covering the box, one more on each side: cols 485..529, rows 297..332 of the tile
    assert dem.heights.shape == (36, 45)
    assert np.array_equal(dem.heights, full.heights[297:333, 485:530])
    assert dem.transform == full.transform * rasterio.Affine.translation(485, 297)
    left, bottom, right, top = dem.bounds
    assert left < MONACO_BOX[0] and bottom < MONACO_BOX[1] and right > MONACO_BOX[2] and top > MONACO_BOX[3]
    # the heights of the nodes inside the box: -2 m (the shore) to 501 m (the slopes below La Turbie); the
    # margin reaches 535 m. (The data README's "513" is neither: 501 inside, 535 with the margin.)
    lon = dem.transform.c + (np.arange(45) + 0.5) * dem.transform.a
    lat = dem.transform.f + (np.arange(36) + 0.5) * dem.transform.e
    inside = ((lon >= MONACO_BOX[0]) & (lon <= MONACO_BOX[2]))[None, :] & (
        (lat >= MONACO_BOX[1]) & (lat <= MONACO_BOX[3])
    )[:, None]
    assert (np.nanmin(dem.heights[inside]), np.nanmax(dem.heights[inside])) == (-2.0, 501.0)
    assert (np.nanmin(dem.heights), np.nanmax(dem.heights)) == (-2.0, 535.0)
    assert not np.isnan(dem.heights).any()  # no voids in the Monaco box


@pytest.mark.realdata
def test_plain_hgt_reads_as_the_zip(real_data, tmp_path):
    with zipfile.ZipFile(_srtm(real_data)) as archive:
        archive.extract("N43E007.hgt", tmp_path)
    plain = read_dem(tmp_path / "N43E007.hgt", window_lonlat=MONACO_BOX)
    zipped = read_dem(_srtm(real_data), window_lonlat=MONACO_BOX)
    assert np.array_equal(plain.heights, zipped.heights)
    assert plain.transform == zipped.transform


# --- Helsinki, NLS 10 m -----------------------------------------------------------------------------------------


@pytest.mark.realdata
def test_xyz_gz_and_geotiff_twin_agree(real_data):
    xyz = read_dem(_helsinki(real_data, "nls_dem10m_L4133C_2013.xyz.gz"), crs="EPSG:3067")
    tif = read_dem(_helsinki(real_data, "nls_dem10m_L4133C_2013_epsg3067.tif"))
    assert xyz.heights.shape == tif.heights.shape == (602, 602)
    assert xyz.crs == tif.crs == CRS.from_epsg(3067)
    assert xyz.transform == tif.transform
    assert xyz.bounds == tif.bounds == (385995.0, 6665985.0, 392015.0, 6672005.0)
    assert xyz.resolution == (10.0, 10.0)
    assert np.array_equal(xyz.heights, tif.heights)
    # the first line of the xyz file, read by hand: the point (386000, 6672000) is the top-left pixel
    with gzip.open(xyz.path, "rt") as text:
        x, y, z = (float(v) for v in text.readline().split())
    assert (x, y) == (386000.0, 6672000.0)
    assert xyz.heights[0, 0] == pytest.approx(z, abs=1e-5)


@pytest.mark.realdata
@pytest.mark.parametrize("name", ["nls_dem10m_L4133C_2013.xyz.gz", "nls_dem10m_L4133C_2013_epsg3067.tif"])
@pytest.mark.parametrize(
    ("lon", "lat", "low", "high"),
    [
        (24.9525, 60.1675, 1.0, 3.5),  # Market Square, about 2 m
        (24.9536, 60.1617, 24.0, 32.0),  # Observatory Hill, 24-32 m
        (24.9750, 60.1550, 0.25, 0.26),  # the sea off Katajanokka: coded 0.25 m (0.252 here)
    ],
)
def test_helsinki_heights_at_places(real_data, name, lon, lat, low, high):
    dem = read_dem(_helsinki(real_data, name), crs="EPSG:3067", window_lonlat=(24.94, 60.15, 24.98, 60.17))
    height = _at(dem, *TO_3067.transform(lon, lat))
    assert low - 1e-5 <= height <= high + 1e-5


@pytest.mark.realdata
def test_window_in_a_projected_crs_covers_the_box(real_data):
    path = _helsinki(real_data, "nls_dem10m_L4133C_2013_epsg3067.tif")
    box = (24.95, 60.16, 24.96, 60.165)
    dem = read_dem(path, window_lonlat=box)
    full = read_dem(path)
    xs, ys = TO_3067.transform([box[0], box[2], box[0], box[2]], [box[1], box[1], box[3], box[3]])
    left, bottom, right, top = dem.bounds
    # one 10 m pixel of margin beyond every corner of the box
    assert left <= min(xs) - 10 and right >= max(xs) + 10 and bottom <= min(ys) - 10 and top >= max(ys) + 10
    assert right - left < (max(xs) - min(xs)) + 40 and top - bottom < (max(ys) - min(ys)) + 40
    col0, row0 = (round(v) for v in ~full.transform * (left, top))
    rows, cols = dem.heights.shape
    assert np.array_equal(dem.heights, full.heights[row0 : row0 + rows, col0 : col0 + cols])


# --- synthetic files --------------------------------------------------------------------------------------------


@pytest.fixture
def synthetic(tmp_path) -> Path:
    """20 x 30 pixels of 0.1 deg from (10 E, 50 N), EPSG:4326; height = 100 row + col; nodata -9999 at (3, 4),
    NaN at (7, 2)."""
    values = (100.0 * np.arange(20)[:, None] + np.arange(30)[None, :]).astype(np.float32)
    values[3, 4] = -9999.0
    values[7, 2] = np.nan
    return _write_tif(tmp_path / "synthetic.tif", values, "EPSG:4326", from_origin(10.0, 50.0, 0.1, 0.1), -9999.0)


def test_synthetic_geotiff_whole(synthetic):
    dem = read_dem(synthetic)
    assert dem.path == synthetic
    assert dem.heights.shape == (20, 30)
    assert dem.bounds == pytest.approx((10.0, 48.0, 13.0, 50.0))
    assert dem.resolution == pytest.approx((0.1, 0.1))
    assert np.isnan(dem.heights[3, 4]) and np.isnan(dem.heights[7, 2])
    assert np.isnan(dem.heights).sum() == 2
    assert dem.heights[5, 6] == 506.0


def test_synthetic_window_is_the_box_plus_one_pixel(synthetic):
    # the box spans cols 2.5..5.5 and rows 6.5..9.5: pixels 2..5 and 6..9, plus one: cols 1..6, rows 5..10
    dem = read_dem(synthetic, window_lonlat=(10.25, 49.05, 10.55, 49.35))
    expected = 100.0 * np.arange(5, 11)[:, None] + np.arange(1, 7)[None, :]
    expected[7 - 5, 2 - 1] = np.nan
    assert np.array_equal(dem.heights, expected, equal_nan=True)
    assert dem.bounds == pytest.approx((10.1, 48.9, 10.7, 49.5))
    assert dem.transform.c == pytest.approx(10.1) and dem.transform.f == pytest.approx(49.5)


def test_synthetic_window_is_clipped_at_the_edge(synthetic):
    dem = read_dem(synthetic, window_lonlat=(9.0, 49.75, 10.15, 51.0))
    # rows 0..3 (the box reaches row 2.5: pixels 0..2, plus one), cols 0..2 (to col 1.5: pixels 0..1, plus one)
    assert dem.heights.shape == (4, 3)
    assert dem.bounds == pytest.approx((10.0, 49.6, 10.3, 50.0))


def test_synthetic_xyz_needs_and_takes_a_crs(tmp_path):
    lines = [f"{500005 + 10 * c} {6700005 - 10 * r} {r * 10 + c}.5" for r in range(3) for c in range(4)]
    path = tmp_path / "tiny.xyz"
    path.write_text("\n".join(lines) + "\n")
    with pytest.raises(InputError, match=r"tiny\.xyz: the DEM has no CRS \(XYZ files hold none\); set crs = "):
        read_dem(path)
    dem = read_dem(path, crs="EPSG:3067")
    assert dem.crs == CRS.from_epsg(3067)
    assert dem.bounds == (500000.0, 6699980.0, 500040.0, 6700010.0)  # points at the pixel centres
    assert np.array_equal(
        dem.heights, np.array([[0.5, 1.5, 2.5, 3.5], [10.5, 11.5, 12.5, 13.5], [20.5, 21.5, 22.5, 23.5]])
    )


# --- errors -----------------------------------------------------------------------------------------------------


@pytest.mark.realdata
def test_xyz_gz_without_crs_is_an_error_naming_the_key(real_data):
    path = _helsinki(real_data, "nls_dem10m_L4133C_2013.xyz.gz")
    with pytest.raises(InputError, match=r"nls_dem10m_L4133C_2013\.xyz\.gz: the DEM has no CRS .*set crs = "):
        read_dem(path)


@pytest.mark.realdata
def test_conflicting_crs_is_an_error(real_data):
    with pytest.raises(
        InputError, match=r"srtm3_N43E007\.hgt\.zip: crs = 'EPSG:3067' differs from the file's own CRS EPSG:4326"
    ):
        read_dem(_srtm(real_data), crs="EPSG:3067")
    # the same CRS, said again, is fine
    assert read_dem(_srtm(real_data), crs="EPSG:4326", window_lonlat=MONACO_BOX).heights.shape == (36, 45)


def test_an_invalid_crs_is_an_error(synthetic):
    with pytest.raises(InputError, match=r"synthetic\.tif: crs = 'EPSG:99999999' is not a CRS"):
        read_dem(synthetic, crs="EPSG:99999999")


def test_a_geotiff_without_crs_is_an_error(tmp_path):
    path = _write_tif(tmp_path / "nocrs.tif", np.zeros((2, 2), np.float32), None, from_origin(0, 2, 1, 1), None)
    with pytest.raises(InputError, match=r"nocrs\.tif: the DEM has no CRS \(the file holds none\)"):
        read_dem(path)
    assert read_dem(path, crs="EPSG:3067").crs == CRS.from_epsg(3067)


@pytest.mark.parametrize("name", ["dem.asc", "dem.zip", "dem.gz", "dem"])
def test_unsupported_suffix(tmp_path, name):
    (tmp_path / name).write_bytes(b"0")
    with pytest.raises(InputError, match=r"not a DEM file bvlos reads; use one of \.tif, \.tiff, \.hgt, "):
        read_dem(tmp_path / name)


def test_missing_file(tmp_path):
    with pytest.raises(InputError, match=r"nowhere\.tif: DEM file does not exist; check the path"):
        read_dem(tmp_path / "nowhere.tif")


@pytest.mark.parametrize("name", ["broken.tif", "broken.xyz", "broken.xyz.gz", "broken.hgt"])
def test_unreadable_file(tmp_path, name):
    path = tmp_path / name
    path.write_bytes(b"this is not elevation data\n")
    with pytest.raises(InputError, match=re.escape(name) + r": cannot read the DEM \(") as info:
        read_dem(path)
    assert "\n" not in str(info.value)


def test_broken_zip(tmp_path):
    path = tmp_path / "N43E007.hgt.zip"
    path.write_bytes(b"not a zip")
    with pytest.raises(InputError, match=r"N43E007\.hgt\.zip: cannot read the zip file"):
        read_dem(path)
    with zipfile.ZipFile(tmp_path / "empty.hgt.zip", "w") as archive:
        archive.writestr("readme.txt", "no tile")
    with pytest.raises(InputError, match=r"empty\.hgt\.zip: holds 0 \.hgt files, not one"):
        read_dem(tmp_path / "empty.hgt.zip")


def test_window_outside_the_dem(synthetic):
    with pytest.raises(InputError, match=r"synthetic\.tif: the DEM \(bounds .*\) does not overlap window_lonlat"):
        read_dem(synthetic, window_lonlat=(20.0, 40.0, 21.0, 41.0))


def test_window_the_wrong_way_round(synthetic):
    with pytest.raises(InputError, match=r"window_lonlat = \(10\.5, 49\.0, 10\.2, 49\.5\) is not \(west, south"):
        read_dem(synthetic, window_lonlat=(10.5, 49.0, 10.2, 49.5))
