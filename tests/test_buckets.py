"""Features bucketed into tiles (bvlos.ingest.buckets): which rows each tile's layers need, and that a tile's obstacle
layer built from its bucket alone is the window of the box's layer."""

from __future__ import annotations

from pathlib import Path

import geopandas as gpd
import numpy as np
import pytest
import shapely
from pyproj import CRS as PyprojCRS

from bvlos.grid import Grid
from bvlos.ingest.buckets import bucket_features
from bvlos.io.area import read_area
from bvlos.tiling import Tiling
from bvlos.workflow.inputs import read_inputs
from bvlos.workflow.layers import build_layers, build_obstacles

ROOT = Path(__file__).resolve().parents[1]
CRS = "EPSG:32635"
CRS_ = PyprojCRS.from_user_input(CRS)
X0, Y1 = 385000.0, 6672300.0  # the box's top-left corner; 40 x 30 cells of 10 m


def _grid(cols: int = 40, rows: int = 30) -> Grid:
    return Grid(crs=CRS_, bounds=(X0, Y1 - rows * 10.0, X0 + cols * 10.0, Y1), cell_size=10.0, levels=4)


def _cells(c0: float, r0: float, c1: float, r1: float) -> shapely.Geometry:
    """The rectangle over columns c0..c1 and rows r0..r1 (cell units from the top-left corner)."""
    return shapely.box(X0 + c0 * 10, Y1 - r1 * 10, X0 + c1 * 10, Y1 - r0 * 10)


def test_each_row_lands_in_the_tiles_it_touches() -> None:
    """Tiles of 10 x 10 cells: 3 x 4 tiles over the 40 x 30 box."""
    table = gpd.GeoDataFrame(
        {"height": [10.0, 20.0, 30.0, 40.0, 50.0]},
        geometry=[
            _cells(2.1, 2.1, 3.9, 3.9),  # 0: inside tile (0, 0)
            _cells(9.5, 9.5, 10.5, 10.5),  # 1: across the corner of tiles (0, 0), (0, 1), (1, 0), (1, 1)
            _cells(20.3, 4.0, 21.0, 5.0),  # 2: in tile (0, 2), 3 m east of tile (0, 1)
            _cells(500.0, 4.0, 501.0, 5.0),  # 3: 5 km east of the box
            None,  # 4: no geometry
        ],
        crs=CRS,
    )
    tiling = Tiling(_grid(), 10)
    plain = bucket_features(table, tiling)
    assert plain.sizes().tolist() == [[2, 1, 1, 0], [1, 1, 0, 0], [0, 0, 0, 0]]
    assert plain.rows(0, 0).tolist() == [0, 1] and plain.rows(0, 2).tolist() == [2]
    assert bucket_features(table.to_crs("EPSG:4326"), tiling).sizes().tolist() == plain.sizes().tolist()
    grown = bucket_features(table, tiling, margin_m=5.0)  # row 2 is within 5 m of tile (0, 1)
    assert grown.rows(0, 1).tolist() == [1, 2]
    assert grown.sizes().sum() == plain.sizes().sum() + 1
    haloed = bucket_features(table, tiling, halo=1)  # tile (0, 1) grown by a cell reaches column 21: row 2 again
    assert haloed.rows(0, 1).tolist() == [1, 2]
    assert haloed.rows(2, 0).tolist() == []  # rows 20..29: nothing there, halo or not
    with pytest.raises(ValueError, match="outside"):
        plain.rows(3, 0)


def test_a_tile_layer_from_its_bucket_is_the_window_of_the_box_layer() -> None:
    """400 random footprints (some across tile edges, some just outside the box), buffered by a 5 m clearance:
    every tile's H and clearance H from its bucket equal the box's, halo or not."""
    rng = np.random.default_rng(7)
    grid = _grid(64, 48)
    c0, r0 = rng.uniform(-2, 64, 400), rng.uniform(-2, 48, 400)
    w, h = rng.uniform(0.2, 3.5, 400), rng.uniform(0.2, 3.5, 400)
    table = gpd.GeoDataFrame(
        {"height": np.round(rng.uniform(5, 60, 400), 1)},
        geometry=[_cells(a, b, a + c, b + d) for a, b, c, d in zip(c0, r0, w, h, strict=True)],
        crs=CRS,
    )
    box_h = build_obstacles(table, grid)
    box_clear = build_obstacles(table, grid, buffer_m=5.0)
    for halo in (0, 2):
        tiling = Tiling(grid, 16)
        buckets = bucket_features(table, tiling, halo=halo, margin_m=5.0)
        assert buckets.sizes().sum() > 0
        for i, j in tiling.tiles():
            sub = table.iloc[buckets.rows(i, j)]
            tile_grid, win = tiling.grid_of(i, j, halo), tiling.cells(i, j, halo)
            assert np.array_equal(build_obstacles(sub, tile_grid), box_h[win.slices])
            assert np.array_equal(build_obstacles(sub, tile_grid, buffer_m=5.0), box_clear[win.slices])


def test_the_osm_buildings_of_an_area_bucketed() -> None:
    """The obstacle table of the embedded Helsinki area (its OSM extract read in one pass): every tile's layers from
    its bucket equal the box's (the operational preset's 5 m horizontal clearance)."""
    area = read_area(ROOT / "pipeline" / "areas" / "helsinki.toml")
    layers = build_layers(area, read_inputs(area))
    table = layers.obstacle_table
    assert table is not None and len(table) > 100
    clearance = area.flight.horizontal_clearance_m
    assert clearance == 5.0
    tiling = Tiling(area.grid, 32)
    buckets = bucket_features(table, tiling, margin_m=clearance)
    assert layers.clear_obstacles is not None
    for i, j in tiling.tiles():
        sub = table.iloc[buckets.rows(i, j)]
        tile_grid, win = tiling.grid_of(i, j), tiling.cells(i, j)
        assert np.array_equal(build_obstacles(sub, tile_grid), layers.obstacles[win.slices])
        assert np.array_equal(build_obstacles(sub, tile_grid, buffer_m=clearance), layers.clear_obstacles[win.slices])
