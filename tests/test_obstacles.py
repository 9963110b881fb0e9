"""The obstacle and no-fly layers (docs/model.md §2) and OSM building heights.

ℓ = 10 m throughout, so the cube of level z spans [(z-½)·10, (z+½)·10):
level 1 [5, 15), level 2 [15, 25), level 3 [25, 35), level 4 [35, 45).
"""

from __future__ import annotations

import math

import geopandas as gpd
import numpy as np
import pandas as pd
import pytest
from pyproj import CRS
from shapely.geometry import LineString, box

from bvlos.grid import Grid
from bvlos.ingest.heights import building_heights, parse_height
from bvlos.ingest.nofly import levels_blocked, rasterize_nofly
from bvlos.ingest.obstacles import obstacle_blocked, rasterize_obstacles

UTM35 = CRS.from_epsg(32635)
X0, Y0 = 385000.0, 6671000.0  # south-west corner of the test boxes, central Helsinki


def make_grid(cols: int, rows: int, levels: int = 4) -> Grid:
    """``cols`` × ``rows`` cells of 10 m and ``levels`` levels; south-west corner (X0, Y0)."""
    return Grid.from_bounds((X0, Y0, X0 + 10 * cols, Y0 + 10 * rows), UTM35, 10.0, 10.0 * levels)


def cell_box(col: int, row: int, rows: int, inset: float = 1.0):
    """Ground square of cell (col, row) shrunk by ``inset`` metres; row 0 is the northern one."""
    top = Y0 + 10 * rows - 10 * row
    return box(X0 + 10 * col + inset, top - 10 + inset, X0 + 10 * col + 10 - inset, top - inset)


# ------------------------------------------------------------------------------ blocking
@pytest.mark.parametrize(
    ("height", "clearance", "levels"),
    [
        # H + clearance > (z-½)ℓ: bottoms 5, 15, 25, 35
        (0.0, 0.0, [False, False, False, False]),
        (5.0, 0.0, [False, False, False, False]),  # 5 > 5 is false: level 1 stays free
        (5.01, 0.0, [True, False, False, False]),
        (15.0, 0.0, [True, False, False, False]),  # 15 > 15 false
        (15.01, 0.0, [True, True, False, False]),
        (34.99, 0.0, [True, True, True, False]),
        (100.0, 0.0, [True, True, True, True]),
        # clearance shifts the top: 5 + 0.5 = 5.5 > 5; 4.5 + 0.5 = 5.0 is not > 5
        # (values exact in binary, so the comparison is exact)
        (5.0, 0.5, [True, False, False, False]),
        (4.5, 0.5, [False, False, False, False]),
        (10.0, 5.5, [True, True, False, False]),  # 15.5 > 15
        (0.0, 6.0, [True, False, False, False]),  # clearance alone blocks level 1 everywhere
    ],
)
def test_obstacle_blocked_at_level_boundaries(height: float, clearance: float, levels: list[bool]) -> None:
    grid = make_grid(1, 1)
    blocked = obstacle_blocked(np.array([[height]], dtype=np.float32), grid, clearance)
    assert blocked.shape == (4, 1, 1)
    assert blocked.dtype == bool
    assert blocked[:, 0, 0].tolist() == levels


def test_obstacle_blocked_per_cell() -> None:
    grid = make_grid(3, 1)
    h = np.array([[0.0, 12.0, 27.0]])
    blocked = obstacle_blocked(h, grid)
    # columns: 0 m blocks nothing; 12 m blocks level 1; 27 m blocks levels 1-3 (27 > 25)
    expected = np.array([
        [[False, True, True]],
        [[False, False, True]],
        [[False, False, True]],
        [[False, False, False]],
    ])  # fmt: skip
    np.testing.assert_array_equal(blocked, expected)


# ------------------------------------------------------------------------------ rasterize_obstacles
def test_rasterize_obstacles_tallest_wins() -> None:
    # 3 columns × 2 rows. A 30 m block over columns 0-1 of row 0 and a 12 m block over
    # columns 1-2 of row 0: cell (1, 0) is under both and keeps 30 m whatever the row order.
    grid = make_grid(3, 2)
    tall = box(X0 + 1, Y0 + 11, X0 + 19, Y0 + 19)
    low = box(X0 + 11, Y0 + 11, X0 + 29, Y0 + 19)
    expected = np.array([[30.0, 30.0, 12.0], [0.0, 0.0, 0.0]], dtype=np.float32)
    for order in ([tall, low], [low, tall]):
        heights = [30.0, 12.0] if order[0] is tall else [12.0, 30.0]
        gdf = gpd.GeoDataFrame({"height": heights}, geometry=order, crs=UTM35)
        h = rasterize_obstacles(gdf, grid)
        assert h.dtype == np.float64
        assert h.shape == (2, 3)
        np.testing.assert_array_equal(h, expected)


def test_rasterize_obstacles_all_touched() -> None:
    # A 0.5 m × 0.5 m hut in the north-east corner of cell (2, 1), far from its centre:
    # without all_touched it would burn nothing.
    grid = make_grid(3, 2)
    hut = box(X0 + 29, Y0 + 0.5, X0 + 29.5, Y0 + 1.0)  # row 1 is the southern row: y in [Y0, Y0+10)
    gdf = gpd.GeoDataFrame({"height": [4.0]}, geometry=[hut], crs=UTM35)
    expected = np.array([[0.0, 0.0, 0.0], [0.0, 0.0, 4.0]], dtype=np.float32)
    np.testing.assert_array_equal(rasterize_obstacles(gdf, grid), expected)


def test_rasterize_obstacles_footprint_across_cells_and_lines() -> None:
    # A 2 m × 2 m mast straddling the corner of the four cells (0,0),(1,0),(0,1),(1,1) counts in
    # all four; a wall (a line) along row 1 from column 1 to column 2 touches both cells.
    grid = make_grid(3, 2)
    mast = box(X0 + 9, Y0 + 9, X0 + 11, Y0 + 11)
    wall = LineString([(X0 + 13, Y0 + 5), (X0 + 27, Y0 + 5)])
    gdf = gpd.GeoDataFrame({"height": [25.0, 3.0]}, geometry=[mast, wall], crs=UTM35)
    expected = np.array([[25.0, 25.0, 0.0], [25.0, 25.0, 3.0]], dtype=np.float32)
    np.testing.assert_array_equal(rasterize_obstacles(gdf, grid), expected)


def test_rasterize_obstacles_custom_column_and_bad_heights() -> None:
    grid = make_grid(3, 1)
    geoms = [cell_box(0, 0, 1), cell_box(1, 0, 1), cell_box(2, 0, 1)]
    # NaN and non-positive heights are left out; the column name is an argument
    gdf = gpd.GeoDataFrame({"top": [np.nan, -2.0, 7.5]}, geometry=geoms, crs=UTM35)
    h = rasterize_obstacles(gdf, grid, height_column="top")
    np.testing.assert_array_equal(h, np.array([[0.0, 0.0, 7.5]], dtype=np.float32))


def test_rasterize_obstacles_reprojects() -> None:
    # the same footprint given in WGS 84 lands in the same cell
    grid = make_grid(3, 2)
    gdf = gpd.GeoDataFrame({"height": [9.0]}, geometry=[cell_box(1, 1, 2, inset=3.0)], crs=UTM35)
    h = rasterize_obstacles(gdf.to_crs(4326), grid)
    np.testing.assert_array_equal(h, np.array([[0.0, 0.0, 0.0], [0.0, 9.0, 0.0]], dtype=np.float32))


def test_rasterize_obstacles_empty() -> None:
    grid = make_grid(3, 2)
    empty = gpd.GeoDataFrame({"height": []}, geometry=[], crs=UTM35)
    h = rasterize_obstacles(empty, grid)
    assert h.shape == (2, 3) and h.dtype == np.float64 and not h.any()


# ------------------------------------------------------------------------------ no-fly
def test_rasterize_nofly_blocks_every_level() -> None:
    # 3 × 2 cells, 4 levels; a zone covering cell (0, 0) and touching (1, 0) by 0.5 m
    grid = make_grid(3, 2)
    zone = box(X0 + 1, Y0 + 11, X0 + 10.5, Y0 + 19)
    blocked = rasterize_nofly(gpd.GeoDataFrame(geometry=[zone], crs=UTM35), grid)
    assert blocked.shape == (4, 2, 3)
    assert blocked.dtype == bool
    footprint = np.array([[True, True, False], [False, False, False]])
    for z in range(4):
        np.testing.assert_array_equal(blocked[z], footprint)


def test_rasterize_nofly_empty() -> None:
    grid = make_grid(3, 2)
    blocked = rasterize_nofly(gpd.GeoDataFrame(geometry=[], crs=UTM35), grid)
    assert blocked.shape == (4, 2, 3) and not blocked.any()


@pytest.mark.parametrize(
    ("lower", "upper", "levels"),
    [
        # cubes [5,15) [15,25) [25,35) [35,45) against the closed interval [lower, upper]
        (20.0, 30.0, [False, True, True, False]),
        (0.0, 15.0, [True, True, False, False]),  # 15 is the bottom of level 2: it overlaps
        (0.0, 14.9, [True, False, False, False]),
        (25.0, 100.0, [False, False, True, True]),  # level 2's cube stops short of 25
        (24.9, 100.0, [False, True, True, True]),
        (0.0, 4.0, [False, False, False, False]),  # below level 1's cube
        (50.0, 80.0, [False, False, False, False]),  # above the ceiling
        (np.nan, 20.0, [True, True, False, False]),  # NaN lower: from the ground
        (30.0, np.nan, [False, False, True, True]),  # NaN upper: unlimited
        (np.nan, np.nan, [True, True, True, True]),
    ],
)
def test_rasterize_nofly_vertical_limits(lower: float, upper: float, levels: list[bool]) -> None:
    grid = make_grid(2, 1)
    gdf = gpd.GeoDataFrame({"lower_m": [lower], "upper_m": [upper]}, geometry=[cell_box(0, 0, 1)], crs=UTM35)
    blocked = rasterize_nofly(gdf, grid)
    assert blocked[:, 0, 0].tolist() == levels
    assert not blocked[:, 0, 1].any()  # the zone is only in column 0


def test_rasterize_nofly_mixed_zones() -> None:
    # column 0: an unlimited zone; column 1: a zone over [20, 30] (levels 2-3);
    # column 2: two zones, [0, 10] (level 1) and [40, 50] (level 4)
    grid = make_grid(3, 1)
    gdf = gpd.GeoDataFrame(
        {
            "lower_m": [np.nan, 20.0, 0.0, 40.0],
            "upper_m": [np.nan, 30.0, 10.0, 50.0],
        },
        geometry=[cell_box(0, 0, 1), cell_box(1, 0, 1), cell_box(2, 0, 1), cell_box(2, 0, 1)],
        crs=UTM35,
    )
    blocked = rasterize_nofly(gdf, grid)
    expected = np.array([
        [[True, False, True]],
        [[True, True, False]],
        [[True, True, False]],
        [[True, False, True]],
    ])  # fmt: skip
    np.testing.assert_array_equal(blocked, expected)


def test_levels_blocked() -> None:
    grid = make_grid(1, 1)
    # [15, 25] misses level 1's [5, 15) and touches the bottom of level 3's [25, 35)
    assert levels_blocked(15.0, 25.0, grid).tolist() == [False, True, True, False]
    assert levels_blocked(-math.inf, math.inf, grid).tolist() == [True] * 4


# ------------------------------------------------------------------------------ heights
@pytest.mark.parametrize(
    ("text", "metres"),
    [
        ("12.13 m", 12.13),
        ("12.13", 12.13),
        ("39 ft", 11.8872),  # 39 × 0.3048
        ("10'", 3.048),
        ("12,5", 12.5),  # decimal comma
        (" 7 metres ", 7.0),
        (8, 8.0),
        (3.5, 3.5),
    ],
)
def test_parse_height(text: object, metres: float) -> None:
    assert parse_height(text) == pytest.approx(metres, abs=1e-9)


@pytest.mark.parametrize("text", ["abc", "-3", "0", "", "12 m 3", "ten", None, np.nan])
def test_parse_height_unreadable_is_nan(text: object) -> None:
    assert math.isnan(parse_height(text))


def test_building_heights_rule_order() -> None:
    nan = np.nan
    tags = pd.DataFrame(
        {
            "height": ["20", nan, nan, nan, nan, nan, "abc", nan, nan, "-3"],
            "building:height": [nan, "9 m", nan, nan, nan, nan, nan, nan, nan, nan],
            "building:levels": ["5", nan, "4", "3", nan, nan, nan, nan, "0", nan],
            "roof:levels": [nan, nan, "1", nan, nan, nan, nan, nan, nan, nan],
            "building": [
                "house",
                "yes",
                "house",
                "yes",
                "house",
                "yes",
                "garage",
                nan,
                "yes",
                "apartments",
            ],
            "building:part": [nan, nan, nan, nan, nan, nan, nan, "apartments", nan, nan],
        }
    )
    heights, rule = building_heights(tags)
    expected = [
        (20.0, "height"),  # height beats levels (5 × 3 = 15) and the house default
        (9.0, "height"),  # building:height when height is missing
        (15.0, "levels"),  # (4 + 1 roof) × 3 m
        (9.0, "levels"),  # 3 × 3 m, no roof levels
        (7.0, "type_default"),  # house: 7 m in DEFAULT_HEIGHTS
        (10.0, "default"),  # building=yes has no type default: 10 m
        (3.0, "type_default"),  # unreadable height falls through to garage: 3 m
        (18.0, "type_default"),  # building:part=apartments: 18 m
        (10.0, "default"),  # 0 levels is no information
        (18.0, "type_default"),  # a negative height is no information: apartments 18 m
    ]
    assert heights.dtype == np.float64
    assert heights.tolist() == [h for h, _ in expected]
    assert rule.tolist() == [r for _, r in expected]


def test_building_heights_without_tag_columns() -> None:
    # only a building column: every row falls back to its type or the 10 m default
    tags = pd.DataFrame({"building": ["church", "yes", "shed"]})
    heights, rule = building_heights(tags)
    assert heights.tolist() == [20.0, 10.0, 3.0]
    assert rule.tolist() == ["type_default", "default", "type_default"]


def test_geojson_shapes_equal_the_geo_interface() -> None:
    # What rasterio reads of each mapping: the type and the ring / part coordinates.
    from shapely.geometry import LineString, MultiPolygon, Point, Polygon

    from bvlos.geometry import geojson_shapes

    hole = Polygon([(0, 0), (4, 0), (4, 4), (0, 4)], [[(1, 1), (2, 1), (2, 2)]])
    geoms = [
        Polygon([(0, 0), (1, 0), (1, 1)]), LineString([(0, 0), (2, 2)]), Polygon(), hole,
        MultiPolygon([Polygon([(5, 5), (6, 5), (6, 6)])]), Point(1, 2), Polygon([(9, 9), (9, 8), (8, 8)]),
    ]  # fmt: skip
    got = geojson_shapes(geoms)
    kinds = ["Polygon", "LineString", "Polygon", "Polygon", "MultiPolygon", "Point", "Polygon"]
    assert [g["type"] for g in got] == kinds
    assert [np.asarray(r).tolist() for r in got[3]["coordinates"]] == [
        [[0.0, 0.0], [4.0, 0.0], [4.0, 4.0], [0.0, 4.0], [0.0, 0.0]],
        [[1.0, 1.0], [2.0, 1.0], [2.0, 2.0], [1.0, 1.0]],
    ]
    assert [np.asarray(r).tolist() for r in got[6]["coordinates"]] == [[[9, 9], [9, 8], [8, 8], [9, 9]]]
    assert got[2]["coordinates"] == () and got[5] == Point(1, 2).__geo_interface__
    assert geojson_shapes([]) == []
