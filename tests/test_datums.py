"""Vertical datums: undulations from the real PROJ grids, round trips, and the errors (never N = 0).

Expected undulations are the issue's, measured independently of bvlos, and each is also checked against the
grid GeoTIFF read directly with rasterio and interpolated by hand (`_bilinear`), without the code under test.
"""

from __future__ import annotations

import os
import subprocess
import sys
import textwrap
from pathlib import Path

import numpy as np
import pytest
import rasterio
from pyproj import Transformer
from pyproj.exceptions import ProjError

from bvlos.datums import (
    AMSL_DATUM,
    DATUM_GRIDS,
    convert_heights,
    from_ellipsoidal,
    to_ellipsoidal,
    undulation,
    use_geoid_grids,
)
from bvlos.errors import InputError

ROOT = Path(__file__).resolve().parents[1]
MONACO = (7.42, 43.73)
HELSINKI = (24.94, 60.17)


@pytest.fixture
def geoid(real_data: Path) -> Path:
    folder = real_data / "geoid"
    if not folder.is_dir():
        pytest.skip(f"geoid grids not found in {folder}")
    use_geoid_grids(folder)
    return folder


def _bilinear(path: Path, lon: float, lat: float) -> float:
    """The grid value at (lon, lat), interpolated by hand between the four grid nodes around it.

    The PROJ grids are pixel-is-point (``AREA_OR_POINT=Point``): rasterio's transform maps pixel corners, the
    nodes sit at the pixel centres, half a pixel in.
    """
    with rasterio.open(path) as src:
        assert src.tags()["AREA_OR_POINT"] == "Point"
        values = src.read(1).astype(np.float64)
        col, row = ~src.transform * (lon, lat)
    col, row = col - 0.5, row - 0.5
    c0, r0 = int(np.floor(col)), int(np.floor(row))
    fc, fr = col - c0, row - r0
    square = values[r0 : r0 + 2, c0 : c0 + 2]
    weights = np.array([[(1 - fc) * (1 - fr), fc * (1 - fr)], [(1 - fc) * fr, fc * fr]])
    return float((square * weights).sum())


def test_the_datum_table():
    assert DATUM_GRIDS == {
        "egm96": "us_nga_egm96_15.tif",
        "n2000": "fi_nls_fin2005n00.tif",
        "ngf-ign69": "fr_ign_RAF20.tif",
        "ellipsoid": None,
    }
    assert AMSL_DATUM == "egm96"


@pytest.mark.realdata
@pytest.mark.parametrize(
    ("datum", "where", "expected"),
    [
        ("egm96", MONACO, 48.71),
        ("egm96", HELSINKI, 17.87),
        ("n2000", HELSINKI, 17.61),
        # The issue gives 48.89 for RAF20 "at Monaco"; at exactly (7.42, 43.73) both PROJ and the hand
        # interpolation of the grid give 48.827 (the grid rises ~1 cm per 100 m northward here; 48.89 is the
        # value about 700 m north). The value at the point itself is what is asserted.
        ("ngf-ign69", MONACO, 48.83),
    ],
)
def test_undulation_matches_the_issue_and_the_grid_read_by_hand(geoid, datum, where, expected):
    n = undulation(datum, *where)
    assert n.shape == ()
    assert n.dtype == np.float64
    assert float(n) == pytest.approx(expected, abs=0.05)
    grid = DATUM_GRIDS[datum]
    assert grid is not None
    assert float(n) == pytest.approx(_bilinear(geoid / grid, *where), abs=1e-4)


def test_ellipsoid_has_no_undulation_and_needs_no_grid():
    n = undulation("ellipsoid", [7.0, 8.0, 9.0], 45.0)
    assert n.shape == (3,)
    assert np.array_equal(n, np.zeros(3))


@pytest.mark.realdata
def test_undulation_broadcasts(geoid):
    lon = np.array([[24.90], [24.94], [24.98]])
    lat = np.array([60.15, 60.17])
    n = undulation("n2000", lon, lat)
    assert n.shape == (3, 2)
    for i in range(3):
        for j in range(2):
            assert n[i, j] == pytest.approx(float(undulation("n2000", lon[i, 0], lat[j])), abs=1e-12)


@pytest.mark.realdata
@pytest.mark.parametrize("datum", ["egm96", "n2000", "ellipsoid"])
def test_orthometric_to_ellipsoidal_and_back(geoid, datum):
    rng = np.random.default_rng(7)
    lon = rng.uniform(24.8, 25.1, 50)
    lat = rng.uniform(60.1, 60.3, 50)
    heights = rng.uniform(-5.0, 150.0, 50)
    h = to_ellipsoidal(datum, lon, lat, heights)
    assert h.dtype == np.float64
    assert np.allclose(h - heights, undulation(datum, lon, lat), atol=1e-9)
    assert np.allclose(from_ellipsoidal(datum, lon, lat, h), heights, atol=1e-3, rtol=0)


@pytest.mark.realdata
def test_egm96_to_n2000_and_back(geoid):
    lon, lat = np.array([24.90, 24.94, 25.00]), np.array([60.16, 60.17, 60.20])
    heights = np.array([0.0, 2.0, 31.5])
    n2000 = convert_heights(heights, lon, lat, "egm96", "n2000")
    # N2000's geoid lies ~0.27 m below EGM96's in Helsinki (17.61 vs 17.88 m above the ellipsoid)
    assert np.allclose(n2000 - heights, undulation("egm96", lon, lat) - undulation("n2000", lon, lat), atol=1e-9)
    assert np.all((n2000 - heights > 0.15) & (n2000 - heights < 0.40))
    assert np.allclose(convert_heights(n2000, lon, lat, "n2000", "egm96"), heights, atol=1e-3, rtol=0)


@pytest.mark.realdata
def test_convert_heights_broadcasts_a_scalar_height(geoid):
    out = convert_heights(10.0, [7.41, 7.42, 7.43], 43.73, "ngf-ign69", AMSL_DATUM)
    assert out.shape == (3,)
    assert np.allclose(
        out, 10.0 + undulation("ngf-ign69", [7.41, 7.42, 7.43], 43.73) - undulation("egm96", 7.42, 43.73), atol=0.02
    )


def test_unknown_datum_lists_the_known_ones():
    with pytest.raises(InputError, match=r"unknown vertical datum 'nn2000'; use one of egm96, n2000, ngf-ign69, "):
        undulation("nn2000", 24.94, 60.17)
    with pytest.raises(InputError, match="unknown vertical datum 'msl'"):
        convert_heights(0.0, 24.94, 60.17, "msl", "egm96")


def test_missing_geoid_folder(tmp_path):
    with pytest.raises(InputError, match=r"geoid_grids folder .*nowhere does not exist"):
        use_geoid_grids(tmp_path / "nowhere")


@pytest.mark.realdata
def test_a_point_outside_the_grid_is_an_error_never_zero(geoid):
    with pytest.raises(InputError, match=r"1 point\(s\) outside the grid fr_ign_RAF20\.tif of datum 'ngf-ign69'"):
        undulation("ngf-ign69", *HELSINKI)
    # one point out among points in: still an error, not a silent N = 0 (nor inf) for that one
    with pytest.raises(InputError, match=r"outside the grid fr_ign_RAF20\.tif .* lon 24\.940000, lat 60\.170000"):
        to_ellipsoidal("ngf-ign69", [7.42, 24.94], [43.73, 60.17], 0.0)
    with pytest.raises(InputError, match=r"outside the grid fi_nls_fin2005n00\.tif"):
        convert_heights(0.0, *MONACO, "egm96", "n2000")


def test_a_missing_grid_is_an_error_naming_the_file(tmp_path):
    """In a process of its own, with the network off and a data path holding no geoid grid: PROJ cannot find
    the grid anywhere, and the pipeline fails to build instead of falling back to N = 0."""
    empty = tmp_path / "no-grids"
    empty.mkdir()
    code = textwrap.dedent(
        f"""
        from bvlos.datums import undulation, use_geoid_grids
        from bvlos.errors import InputError
        use_geoid_grids({str(empty)!r})
        try:
            print("N =", undulation("egm96", 7.42, 43.73))
        except InputError as exc:
            print("InputError:", exc)
        """
    )
    env = {
        **os.environ,
        "PROJ_NETWORK": "OFF",
        "PROJ_USER_WRITABLE_DIRECTORY": str(tmp_path / "proj-user"),
        "PYTHONPATH": str(ROOT / "src"),
    }
    env.pop("PROJ_DATA", None)
    env.pop("PROJ_LIB", None)
    done = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, env=env, timeout=120)
    assert done.returncode == 0, done.stderr
    message = done.stdout.strip()
    assert message == (
        "InputError: geoid grid us_nga_egm96_15.tif not found on PROJ's data path; get it with "
        '`pyproj sync --file us_nga_egm96_15.tif` or set [terrain] geoid_grids = "<folder>" to a folder holding it'
    )
    assert "\n" not in message


@pytest.mark.realdata
def test_the_naive_crs_route_would_be_a_ballpark(geoid):
    """Why the explicit pipeline: the CRS route N2000 height -> WGS 84 ellipsoidal height finds no operation in
    this PROJ, even with the Finnish grid on the data path, and falls back to a ballpark with N = 0."""
    naive = Transformer.from_crs("EPSG:4326+3900", "EPSG:4979", always_xy=True)
    if "ballpark" not in naive.description:
        pytest.skip(f"this PROJ has an operation for N2000 heights: {naive.description}")
    assert naive.transform(*HELSINKI, 0.0)[2] == 0.0  # N = 0: 17.6 m wrong
    with pytest.raises(ProjError):
        Transformer.from_crs("EPSG:4326+3900", "EPSG:4979", always_xy=True, allow_ballpark=False)
    assert float(undulation("n2000", *HELSINKI)) == pytest.approx(17.61, abs=0.05)
