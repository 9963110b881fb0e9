"""The box (docs/model.md §1): sizes, transform, cell <-> coordinates, levels, CRS choice, errors."""

from __future__ import annotations

import numpy as np
import pytest
from pyproj import CRS, Transformer
from rasterio.transform import Affine

from bvlos.errors import BvlosError, InputError
from bvlos.grid import Grid, utm_crs

UTM35 = CRS.from_epsg(32635)  # WGS 84 / UTM 35N, Helsinki's zone
# A box in central Helsinki, 105 m east-west by 40 m north-south.
XMIN, YMIN, XMAX, YMAX = 385000.0, 6671000.0, 385105.0, 6671040.0


@pytest.fixture
def grid() -> Grid:
    # ℓ = 10, ceiling 120 m: n = ceil(105/10) = 11, m = ceil(40/10) = 4, h = floor(120/10) = 12
    return Grid.from_bounds((XMIN, YMIN, XMAX, YMAX), UTM35, 10.0, 120.0)


# ------------------------------------------------------------------------------ sizes
def test_sizes(grid: Grid) -> None:
    assert grid.width == 11
    assert grid.height == 4
    assert grid.levels == 12
    assert grid.shape == (4, 11)
    assert grid.shape3d == (12, 4, 11)
    assert grid.cell_size == 10.0
    assert grid.crs == UTM35


@pytest.mark.parametrize(
    ("bounds", "cell", "ceiling", "n", "m", "h"),
    [
        # exact multiples: no extra column or row
        ((0.0, 0.0, 100.0, 40.0), 10.0, 120.0, 10, 4, 12),
        # a partial cell counts: ceil(100.5/10) = 11, ceil(40.1/10) = 5
        ((0.0, 0.0, 100.5, 40.1), 10.0, 120.0, 11, 5, 12),
        # a ceiling that is not a multiple rounds down: floor(125/10) = 12, floor(119.9/10) = 11
        ((0.0, 0.0, 100.0, 40.0), 10.0, 125.0, 10, 4, 12),
        ((0.0, 0.0, 100.0, 40.0), 10.0, 119.9, 10, 4, 11),
        # ℓ = 25: ceil(100/25) = 4, ceil(40/25) = 2, floor(120/25) = 4
        ((0.0, 0.0, 100.0, 40.0), 25.0, 120.0, 4, 2, 4),
        # the ceiling exactly one cell: one level
        ((0.0, 0.0, 30.0, 30.0), 30.0, 30.0, 1, 1, 1),
    ],
)
def test_sizes_ceil_and_floor(bounds, cell, ceiling, n, m, h) -> None:
    g = Grid.from_bounds(bounds, UTM35, cell, ceiling)
    assert (g.width, g.height, g.levels) == (n, m, h)


def test_transform_is_from_origin_at_north_west(grid: Grid) -> None:
    # from_origin(xmin, ymax, ℓ, ℓ) = Affine(ℓ, 0, xmin, 0, -ℓ, ymax)
    assert grid.transform == Affine(10.0, 0.0, 385000.0, 0.0, -10.0, 6671040.0)


def test_raster_bounds_cover_whole_cells(grid: Grid) -> None:
    # 11 columns of 10 m from 385000 reach 385110; 4 rows of 10 m down from 6671040 reach 6671000
    assert grid.raster_bounds == (385000.0, 6671000.0, 385110.0, 6671040.0)


# ------------------------------------------------------------------------------ coordinates
def test_cell_of_corners(grid: Grid) -> None:
    # north-west corner cell is (0, 0); the south-east corner is column 10, row 3
    col, row = grid.cell_of([XMIN + 0.1, XMAX - 0.1], [YMAX - 0.1, YMIN + 0.1])
    assert col.tolist() == [0, 10]
    assert row.tolist() == [0, 3]


def test_rows_run_south(grid: Grid) -> None:
    # moving 10 m south increases the row by one; 10 m east increases the column by one
    col, row = grid.cell_of([385015.0, 385015.0, 385025.0], [6671035.0, 6671025.0, 6671035.0])
    assert col.tolist() == [1, 1, 2]
    assert row.tolist() == [0, 1, 0]
    _, y = grid.centre_of([0, 0], [0, 1])
    assert y[0] > y[1]


def test_centre_of(grid: Grid) -> None:
    # cell (0, 0): (xmin + 5, ymax - 5); cell (10, 3): (xmin + 105, ymax - 35)
    x, y = grid.centre_of([0, 10], [0, 3])
    assert x.tolist() == [385005.0, 385105.0]
    assert y.tolist() == [6671035.0, 6671005.0]


def test_cell_of_centre_of_round_trip(grid: Grid) -> None:
    cols, rows = np.meshgrid(np.arange(grid.width), np.arange(grid.height))
    x, y = grid.centre_of(cols.ravel(), rows.ravel())
    col, row = grid.cell_of(x, y)
    assert col.tolist() == cols.ravel().tolist()
    assert row.tolist() == rows.ravel().tolist()


def test_cell_edges_belong_to_the_east_and_south_cell(grid: Grid) -> None:
    # x = xmin + 10 is the western edge of column 1; y = ymax - 10 the northern edge of row 1
    col, row = grid.cell_of([385010.0], [6671030.0])
    assert (col.tolist(), row.tolist()) == ([1], [1])


def test_cell_of_outside_the_box(grid: Grid) -> None:
    # points outside give cells outside; contains() says so
    # (x = 385115 is 115 m east of xmin: column 11, one past the last column 10)
    col, row = grid.cell_of([XMIN - 5.0, XMAX + 10.0], [YMAX + 5.0, YMIN - 5.0])
    assert col.tolist() == [-1, 11]
    assert row.tolist() == [-1, 4]
    assert grid.contains(col, row).tolist() == [False, False]
    assert grid.contains([0, 10], [0, 3]).tolist() == [True, True]


def test_lonlat_round_trip(grid: Grid) -> None:
    x, y = grid.centre_of([3], [2])
    lon, lat = grid.to_lonlat(x, y)
    # central Helsinki
    assert 24.9 < lon[0] < 25.0 and 60.1 < lat[0] < 60.2
    x2, y2 = grid.from_lonlat(lon, lat)
    np.testing.assert_allclose([x2[0], y2[0]], [x[0], y[0]], atol=1e-6)


# ------------------------------------------------------------------------------ levels
@pytest.mark.parametrize(
    ("altitude", "level"),
    [
        (0.0, 1),  # round(0) = 0, clamped up to 1
        (-5.0, 1),
        (4.9, 1),  # round(0.49) = 0 -> 1
        (10.0, 1),
        (14.9, 1),  # round(1.49) = 1
        (15.0, 2),  # halves round up: round(1.5) = 2
        (20.0, 2),
        (80.0, 8),
        (120.0, 12),
        (500.0, 12),  # above the ceiling: h
    ],
)
def test_level_of(grid: Grid, altitude: float, level: int) -> None:
    assert int(grid.level_of(altitude)) == level


def test_level_of_arrays_and_altitude_of(grid: Grid) -> None:
    assert grid.level_of([0.0, 15.0, 1000.0]).tolist() == [1, 2, 12]
    # nominal altitude a(z) = z·ℓ
    assert grid.altitude_of([1, 2, 12]).tolist() == [10.0, 20.0, 120.0]


# ------------------------------------------------------------------------------ CRS choice
@pytest.mark.parametrize(
    ("lon", "lat", "epsg"),
    [
        (24.94, 60.17, 32635),  # Helsinki: zone floor((24.94+180)/6)+1 = 35, north
        (-0.13, 51.51, 32630),  # London: zone 30
        (151.21, -33.87, 32756),  # Sydney: zone 56, south
        (-180.0, 0.0, 32601),  # western edge of zone 1; the equator counts as north
        (180.0, 10.0, 32660),  # the antimeridian stays in zone 60
    ],
)
def test_utm_crs(lon: float, lat: float, epsg: int) -> None:
    assert utm_crs(lon, lat) == CRS.from_epsg(epsg)


def test_from_bbox_defaults_to_utm_of_the_centre() -> None:
    bbox = (24.93, 60.16, 24.95, 60.18)
    g = Grid.from_bbox(bbox, 10.0, 120.0)
    assert g.crs == CRS.from_epsg(32635)
    # the grid's bounds contain the bbox's corners projected independently
    t = Transformer.from_crs(4326, 32635, always_xy=True)
    xs, ys = t.transform([24.93, 24.95, 24.93, 24.95], [60.16, 60.16, 60.18, 60.18])
    xmin, ymin, xmax, ymax = g.bounds
    assert xmin <= min(xs) + 1e-6 and xmax >= max(xs) - 1e-6
    assert ymin <= min(ys) + 1e-6 and ymax >= max(ys) - 1e-6
    # 0.02° of longitude at 60° N is about 1.11 km, 0.02° of latitude about 2.23 km; the box
    # is turned ~1.6° from grid north (25° E is 2° east of the zone's central meridian), so
    # its envelope is some 50 m wider: about 118 × 227 cells
    assert 110 <= g.width <= 125 and 220 <= g.height <= 230
    assert g.levels == 12


def test_from_bbox_with_a_named_crs() -> None:
    g = Grid.from_bbox((24.93, 60.16, 24.95, 60.18), 10.0, 120.0, crs=CRS.from_epsg(3067))
    assert g.crs == CRS.from_epsg(3067)  # ETRS-TM35FIN


# ------------------------------------------------------------------------------ errors
def test_geographic_crs_rejected() -> None:
    with pytest.raises(InputError, match=r"crs EPSG:4326 is not projected"):
        Grid.from_bounds((24.9, 60.1, 25.0, 60.2), CRS.from_epsg(4326), 10.0, 120.0)


def test_non_metre_crs_rejected() -> None:
    # NAD83 / California zone 5 (ftUS)
    with pytest.raises(InputError, match=r"US survey foot.*metres"):
        Grid.from_bounds((0.0, 0.0, 100.0, 100.0), CRS.from_epsg(2229), 10.0, 120.0)


@pytest.mark.parametrize(
    "bounds",
    [
        (10.0, 0.0, 0.0, 10.0),  # xmax < xmin
        (0.0, 10.0, 10.0, 10.0),  # ymax == ymin
        (0.0, 0.0, float("nan"), 10.0),
        (0.0, 0.0, float("inf"), 10.0),
    ],
)
def test_bad_bounds(bounds) -> None:
    with pytest.raises(InputError, match=r"bounds .* must be \[xmin, ymin, xmax, ymax\]"):
        Grid.from_bounds(bounds, UTM35, 10.0, 120.0)


def test_bounds_of_the_wrong_length() -> None:
    with pytest.raises(InputError, match=r"bounds \[0\.0, 0\.0, 10\.0\] must be 4 numbers"):
        Grid.from_bounds((0.0, 0.0, 10.0), UTM35, 10.0, 120.0)


@pytest.mark.parametrize("cell", [0.0, -10.0, float("nan"), float("inf")])
def test_non_positive_cell_size(cell: float) -> None:
    with pytest.raises(InputError, match=r"cell_size_m = .* must be a positive number of metres"):
        Grid.from_bounds((0.0, 0.0, 100.0, 100.0), UTM35, cell, 120.0)


def test_ceiling_below_one_cell() -> None:
    with pytest.raises(InputError, match=r"the ceiling gives 0 flight levels"):
        Grid.from_bounds((0.0, 0.0, 100.0, 100.0), UTM35, 10.0, 5.0)


def test_input_error_is_a_value_error() -> None:
    with pytest.raises(ValueError):
        Grid.from_bounds((0.0, 0.0, 100.0, 100.0), UTM35, 0.0, 120.0)
    assert issubclass(InputError, BvlosError)


def test_grid_is_frozen(grid: Grid) -> None:
    with pytest.raises(AttributeError):
        grid.cell_size = 5.0  # type: ignore[misc]
