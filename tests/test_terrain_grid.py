"""The ground under the grid (bvlos.ingest.terrain): the highest and lowest terrain of each ground cell, worked out
by hand on synthetic DEMs, by brute force on the real SRTM tile of Monaco, and the errors for gaps and voids."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
import rasterio
import shapely
from pyproj import CRS, Transformer
from rasterio.transform import from_origin

from bvlos.datums import use_geoid_grids
from bvlos.errors import InputError
from bvlos.grid import Grid
from bvlos.ingest.terrain import terrain_on_grid
from bvlos.io.terrain import read_dem

UTM = CRS.from_epsg(32632)


def _write_dem(path: Path, heights: np.ndarray, west: float, north: float, res: float, nodata=None) -> Path:
    with rasterio.open(
        path, "w", driver="GTiff", width=heights.shape[1], height=heights.shape[0], count=1, dtype="float64",
        crs=UTM.to_wkt(), transform=from_origin(west, north, res, res), nodata=nodata,
    ) as dst:  # fmt: skip
        dst.write(heights, 1)
    return path


def _grid(west: float, south: float, east: float, north: float, cell: float = 10.0) -> Grid:
    return Grid(crs=UTM, bounds=(west, south, east, north), cell_size=cell, levels=4)


def test_tilted_plane_by_hand(tmp_path):
    # A 20 % plane z = 0.2·(x − 300000) on 10 m pixels whose corners are at multiples of 10 m: nodes at
    # x = 300005, 300015, ... A cell [x0, x0 + 10] touches the quads of the nodes x0 − 5 ... x0 + 15, so
    # low = 0.2·(x0 − 5 − 300000) and high = 0.2·(x0 + 15 − 300000), the same in every row.
    cols, rows = 40, 30
    x = 300000 + (np.arange(cols) + 0.5) * 10
    heights = np.tile(0.2 * (x - 300000), (rows, 1))
    dem = read_dem(_write_dem(tmp_path / "plane.tif", heights, 300000, 5000300, 10))
    grid = _grid(300050, 5000100, 300150, 5000200)
    terrain = terrain_on_grid(grid, [dem], ["egm96"])
    x0 = 300050 + np.arange(10) * 10.0
    assert terrain.high.shape == terrain.low.shape == (10, 10)
    np.testing.assert_allclose(terrain.low, np.tile(0.2 * (x0 - 5 - 300000), (10, 1)), atol=1e-9)
    np.testing.assert_allclose(terrain.high, np.tile(0.2 * (x0 + 15 - 300000), (10, 1)), atol=1e-9)


def test_cone_peak_is_the_high_of_its_cell_and_low_never_above_the_ground(tmp_path):
    # A cone hill of height 100 m and radius 200 m on 5 m nodes, cells of 20 m: every node inside a cell's
    # footprint is between low and high, and the summit node is the high of the cell holding it.
    res, size = 5.0, 120
    xc = 400000 + (np.arange(size) + 0.5) * res
    yc = 5000600 - (np.arange(size) + 0.5) * res
    xx, yy = np.meshgrid(xc, yc)
    peak = (400302.5, 5000297.5)  # a node
    heights = np.maximum(0.0, 100.0 * (1 - np.hypot(xx - peak[0], yy - peak[1]) / 200.0))
    dem = read_dem(_write_dem(tmp_path / "cone.tif", heights, 400000, 5000600, res))
    grid = _grid(400100, 5000100, 400500, 5000500, cell=20.0)
    terrain = terrain_on_grid(grid, [dem], ["egm96"])
    col, row = grid.cell_of(*peak)
    assert terrain.high[row, col] == pytest.approx(100.0)
    assert terrain.high.max() == pytest.approx(100.0)
    c, r = grid.cell_of(xx.ravel(), yy.ravel())
    inside = grid.contains(c, r)
    h = heights.ravel()[inside]
    assert np.all(terrain.low[r[inside], c[inside]] <= h) and np.all(terrain.high[r[inside], c[inside]] >= h)


def test_second_dem_fills_what_the_first_leaves(tmp_path):
    west = _write_dem(tmp_path / "west.tif", np.full((20, 10), 10.0), 300000, 5000200, 10)
    east = _write_dem(tmp_path / "east.tif", np.full((20, 20), 30.0), 300080, 5000200, 10)
    grid = _grid(300020, 5000020, 300180, 5000180)
    terrain = terrain_on_grid(grid, [read_dem(west), read_dem(east)], ["egm96", "egm96"])
    # west nodes end at x = 300095, so a quad of the first DEM lies inside it up to x = 300095: the cells
    # [300020, 300080] read only the first file; the cells east of 300100 only the second
    assert np.all(terrain.high[:, :6] == 10.0) and np.all(terrain.low[:, :6] == 10.0)
    assert np.all(terrain.high[:, 8:] == 30.0) and np.all(terrain.low[:, 8:] == 30.0)


def test_gap_and_void_are_errors_never_flat_ground(tmp_path):
    dem = read_dem(_write_dem(tmp_path / "small.tif", np.zeros((10, 10)), 300000, 5000100, 10))
    with pytest.raises(
        InputError, match=r"^terrain: \d+ of the box's 400 ground cells are not covered by .*small\.tif"
    ):
        terrain_on_grid(_grid(300000, 5000000, 300200, 5000200), [dem], ["egm96"])
    heights = np.zeros((20, 20))
    heights[10, 10] = -9999
    holed = read_dem(_write_dem(tmp_path / "holed.tif", heights, 300000, 5000200, 10, nodata=-9999))
    with pytest.raises(InputError, match=r"stand on voids of .*holed\.tif.*does not fill terrain"):
        terrain_on_grid(_grid(300020, 5000020, 300180, 5000180), [holed], ["egm96"])


@pytest.mark.realdata
def test_monaco_srtm_against_brute_force(real_data):
    use_geoid_grids(real_data / "geoid")
    grid = Grid.from_bbox((7.405, 43.724, 7.440, 43.752), cell_size=10.0, ceiling=120.0)
    dem = read_dem(real_data / "monaco" / "srtm3_N43E007.hgt.zip", window_lonlat=grid.bbox_wgs84(200.0))
    terrain = terrain_on_grid(grid, [dem], ["egm96"])
    assert terrain.high.shape == grid.shape and np.all(terrain.low <= terrain.high)
    assert terrain.low.min() == pytest.approx(-2.0, abs=0.5) and 490 < terrain.high.max() < 540
    # brute force: the quads (boxes between four neighbouring nodes, in degrees) that intersect each cell's
    # footprint transformed to WGS 84, their highest and lowest node
    to_ll = Transformer.from_crs(grid.crs, "EPSG:4326", always_xy=True)
    inv = ~dem.transform
    rng = np.random.default_rng(7)
    m, n = grid.shape
    for row, col in zip(rng.integers(0, m, 60), rng.integers(0, n, 60), strict=True):
        x0 = grid.bounds[0] + col * grid.cell_size
        y1 = grid.bounds[3] - row * grid.cell_size
        ring = [(x0, y1), (x0 + 10, y1), (x0 + 10, y1 - 10), (x0, y1 - 10)]
        cell = shapely.Polygon([to_ll.transform(x, y) for x, y in ring])
        us, vs = zip(*(inv * xy for xy in cell.exterior.coords), strict=True)
        his, los = [], []
        for c in range(int(np.floor(min(us) - 0.5)) - 1, int(np.floor(max(us) - 0.5)) + 2):
            for r in range(int(np.floor(min(vs) - 0.5)) - 1, int(np.floor(max(vs) - 0.5)) + 2):
                (qx0, qy0), (qx1, qy1) = dem.transform * (c + 0.5, r + 0.5), dem.transform * (c + 1.5, r + 1.5)
                if cell.intersects(shapely.box(min(qx0, qx1), min(qy0, qy1), max(qx0, qx1), max(qy0, qy1))):
                    quad = dem.heights[r : r + 2, c : c + 2]
                    his.append(quad.max())
                    los.append(quad.min())
        # SRTM is in EGM96 already: AMSL without conversion
        assert terrain.high[row, col] == max(his) and terrain.low[row, col] == min(los), (row, col)


@pytest.mark.realdata
def test_nls_dem_in_n2000_becomes_egm96(real_data):
    # Helsinki, inside the NLS sheet (Observatory Hill and the shore): N2000 heights sit on the fin2005n00 geoid,
    # 17.61 m above the ellipsoid, EGM96 at 17.88 m, so AMSL = H − 0.27 m
    use_geoid_grids(real_data / "geoid")
    grid = Grid.from_bbox((24.950, 60.158, 24.958, 60.163), cell_size=10.0, ceiling=120.0)
    dem = read_dem(real_data / "helsinki" / "nls_dem10m_L4133C_2013.xyz.gz", crs="EPSG:3067")
    as_n2000 = terrain_on_grid(grid, [dem], ["n2000"])
    as_is = terrain_on_grid(grid, [dem], ["egm96"])
    shift = as_n2000.high - as_is.high
    assert np.all(np.abs(shift + 0.267) < 0.02)
    assert 20 < as_n2000.high.max() < 33 and as_n2000.low.min() < 1.0  # the hill and the sea (coded 0.25)


@pytest.mark.realdata
def test_read_terrain_of_an_area_file(tmp_path, real_data):
    import bvlos

    monaco = real_data / "monaco"
    text = f"""
name = "monaco"
bbox = [7.405, 43.724, 7.440, 43.752]
cell_size_m = 10
ceiling_m = 120
[sources]
buildings = "{monaco / "monaco_2021.osm.pbf"}"
towers = ["{monaco / "opencellid_monaco.csv"}"]
[flight]
preset = "operational"
[terrain]
geoid_grids = "{real_data / "geoid"}"
[[terrain.dem]]
path = "{monaco / "srtm3_N43E007.hgt.zip"}"
datum = "egm96"
[[missions]]
name = "port-to-larvotto"
start = [7.4237, 43.7350, 60]
goal = [7.43317, 43.74704, 60]
"""
    path = tmp_path / "monaco.toml"
    path.write_text(text)
    terrain = bvlos.read_terrain(path)
    area = bvlos.read_area(path)
    assert isinstance(terrain, bvlos.Terrain) and terrain.high.shape == area.grid.shape
    assert terrain.sources == (str(monaco / "srtm3_N43E007.hgt.zip"),) and terrain.datums == ("egm96",)
    # the port (start) is at sea level, the box reaches the La Turbie slopes
    col, row = area.grid.cell_of(*area.grid.from_lonlat(7.4237, 43.7350))
    assert terrain.low[row, col] < 5 and terrain.high.max() > 490
    # the layers stand on that ground
    layers = bvlos.build_area_layers(path).layers
    assert layers.terrain is not None and np.array_equal(layers.terrain.high, terrain.high)
    # without [terrain] the ground stays flat: no terrain at all
    flat = tmp_path / "flat.toml"
    flat.write_text(text.split("[terrain]")[0] + text.split('datum = "egm96"\n')[1])
    assert bvlos.read_terrain(flat) is None
