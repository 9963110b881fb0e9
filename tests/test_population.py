"""The population layer (docs/model.md §2, §4): residents per ground cell from rasters, polygons and buildings.

Oracles, all independent of the code under test:

- same CRS, axis-aligned: the overlap of each pixel column and row with the box, in metres
  (separable), as in tests/test_realdata.py;
- any CRS: the pixel (or polygon) rings densified to 8 points per edge, transformed with pyproj
  into the grid's CRS and intersected with the box (or with each cell) by shapely;
- hand-computed values for the small aligned cases, written out below.
"""

from __future__ import annotations

import math
from pathlib import Path

import geopandas as gpd
import numpy as np
import pytest
import rasterio
import shapely
from pyproj import CRS, Transformer
from rasterio.transform import from_origin

from bvlos.errors import DataWarning, InputError
from bvlos.grid import Grid
from bvlos.ingest.heights import building_heights
from bvlos.ingest.population import (
    PopulationSummary,
    floor_area_from_buildings,
    population_from_floor_area,
    population_from_polygons,
    population_from_raster,
    population_from_source,
    refine_dasymetric,
)
from bvlos.io.osm import read_osm_buildings
from bvlos.io.population import read_population
from bvlos.io.raster import read_raster

UTM35 = CRS.from_epsg(32635)
WGS84 = CRS.from_epsg(4326)
X0, Y0 = 385000.0, 6671000.0  # central Helsinki, UTM 35N


# ------------------------------------------------------------------------------------ oracles
def pixel_rings(rows: np.ndarray, cols: np.ndarray, transform, src_crs: CRS, dst_crs: CRS, k: int = 8) -> np.ndarray:
    """Polygons of pixels (rows, cols) in ``dst_crs``, each edge densified to ``k`` points."""
    s = np.arange(k) / k
    u = np.concatenate([s, np.ones(k), 1 - s, np.zeros(k)])
    v = np.concatenate([np.zeros(k), s, np.ones(k), 1 - s])
    c, r = cols[:, None] + u[None, :], rows[:, None] + v[None, :]
    x = transform.a * c + transform.b * r + transform.c
    y = transform.d * c + transform.e * r + transform.f
    tx, ty = Transformer.from_crs(src_crs, dst_crs, always_xy=True).transform(x, y)
    return shapely.polygons(np.stack([tx, ty], axis=-1))


def overlap_total(counts: np.ndarray, transform, crs: CRS, grid: Grid) -> float:
    """Σ count · area(pixel ∩ box) / area(pixel), pixels as densified polygons in the grid's CRS."""
    rows, cols = np.nonzero(np.nan_to_num(counts) > 0)
    polys = pixel_rings(rows, cols, transform, crs, grid.crs)
    frac = shapely.area(shapely.intersection(polys, shapely.box(*grid.raster_bounds))) / shapely.area(polys)
    return float((counts[rows, cols] * frac).sum())


def separable_total(counts: np.ndarray, t, grid: Grid) -> float:
    """The same for an axis-aligned raster in the grid's own CRS: column and row overlaps in metres."""
    xmin, ymin, xmax, ymax = grid.raster_bounds
    px0 = t.c + np.arange(counts.shape[1]) * t.a
    py1 = t.f + np.arange(counts.shape[0]) * t.e
    ox = np.clip(np.minimum(px0 + t.a, xmax) - np.maximum(px0, xmin), 0, None) / t.a
    oy = np.clip(np.minimum(py1, ymax) - np.maximum(py1 + t.e, ymin), 0, None) / -t.e
    return float((counts * oy[:, None] * ox[None, :]).sum())


def per_cell(counts: np.ndarray, transform, crs: CRS, grid: Grid) -> np.ndarray:
    """Residents per cell by brute force: every cell box intersected with every pixel polygon (small cases)."""
    rows, cols = np.nonzero(counts > 0)
    polys = pixel_rings(rows, cols, transform, crs, grid.crs)
    density = counts[rows, cols] / shapely.area(polys)
    m, n = grid.shape
    xmin, _, _, ymax = grid.raster_bounds
    ell = grid.cell_size
    cx, cy = np.meshgrid(xmin + np.arange(n) * ell, ymax - np.arange(m) * ell)
    boxes = shapely.box(cx, cy - ell, cx + ell, cy)  # (m, n)
    inter = shapely.area(shapely.intersection(boxes[:, :, None], polys[None, None, :]))
    return (inter * density).sum(axis=2)


def write_tif(path: Path, bands: list[np.ndarray], transform, crs, nodata=None, descriptions=None) -> Path:
    with rasterio.open(
        path,
        "w",
        driver="GTiff",
        width=bands[0].shape[1],
        height=bands[0].shape[0],
        count=len(bands),
        dtype="float32",
        crs=crs,
        transform=transform,
        nodata=nodata,
    ) as dst:
        for i, b in enumerate(bands, start=1):
            dst.write(b.astype(np.float32), i)
            if descriptions:
                dst.set_band_description(i, descriptions[i - 1])
    return path


def worldpop_like(seed: int = 0) -> tuple[np.ndarray, object]:
    """A WorldPop-like raster: 3″ pixels (≈ 46 m × 93 m at 60° N), EPSG:4326, gamma counts, 20 % empty."""
    rng = np.random.default_rng(seed)
    counts = rng.gamma(0.5, 40.0, size=(60, 80))
    counts[rng.random(counts.shape) < 0.2] = 0.0
    return counts, from_origin(24.90, 60.20, 3 / 3600, 3 / 3600)


# ------------------------------------------------------------------------------------- rasters
def test_aligned_raster_cells_get_count_over_cells_per_pixel():
    """100 m pixels over 10 m cells, same CRS and origin: each cell holds count/100."""
    grid = Grid.from_bounds((X0, Y0, X0 + 200, Y0 + 200), UTM35, 10.0, 40.0)
    counts = np.array([[100.0, 0.0], [40.0, 8.0]])
    out, _ = population_from_raster(counts, from_origin(X0, Y0 + 200, 100, 100), UTM35, grid)
    assert out.dtype == np.float32 and out.shape == (20, 20)
    np.testing.assert_allclose(out[:10, :10], 1.0)
    np.testing.assert_allclose(out[:10, 10:], 0.0)
    np.testing.assert_allclose(out[10:, :10], 0.4)
    np.testing.assert_allclose(out[10:, 10:], 0.08, rtol=1e-6)
    assert out.sum() == pytest.approx(148.0)


def test_cells_larger_than_pixels_and_offset():
    """ℓ = 150 m over 100 m pixels shifted by 50 m: per cell, counts × overlap fractions by hand.

    Pixels (100 m) start at X0 - 50; cell 0 spans [X0, X0+150) = half of pixel 0 and all of pixel 1;
    cell 1 spans [X0+150, X0+300) = pixel 2 and half of pixel 3. Rows likewise.
    """
    grid = Grid.from_bounds((X0, Y0, X0 + 300, Y0 + 300), UTM35, 150.0, 150.0)
    counts = np.arange(1.0, 17.0).reshape(4, 4)  # 4 × 4 pixels
    t = from_origin(X0 - 50, Y0 + 350, 100, 100)
    out, _ = population_from_raster(counts, t, UTM35, grid)
    w = np.array([[0.5, 1.0, 0.0, 0.0], [0.0, 0.0, 1.0, 0.5]])  # overlap of pixel columns (and rows) with cells
    expected = w @ counts @ w.T
    np.testing.assert_allclose(out, expected, rtol=1e-6)


@pytest.mark.parametrize("ell", [10.0, 100.0, 250.0])
def test_worldpop_like_geographic_raster_total_and_cells(ell):
    """EPSG:4326 3″ raster onto a UTM box: total within 0.5 % of the polygon oracle (in fact ~1e-9)."""
    counts, t = worldpop_like()
    grid = Grid.from_bbox([24.91, 60.165, 24.95, 60.185], ell, 1000.0)
    out, summary = population_from_raster(counts, t, WGS84, grid)
    expected = overlap_total(counts, t, WGS84, grid)
    assert expected > 10_000
    assert out.sum(dtype=np.float64) == pytest.approx(expected, rel=0.005)
    assert out.sum(dtype=np.float64) == pytest.approx(expected, rel=1e-5)
    assert summary.source_total == pytest.approx(expected, rel=1e-6)
    assert abs(summary.difference_pct) < 1e-3


def test_per_cell_values_match_brute_force_intersection():
    """A rotated-looking case: pixels in EPSG:3067 (ETRS-TM35FIN) onto a UTM 35N box, ℓ = 30 m."""
    crs = CRS.from_epsg(3067)
    ex, ey = Transformer.from_crs(UTM35, crs, always_xy=True).transform(X0, Y0 + 240)
    t = from_origin(ex - 37, ey + 41, 70, 70)
    counts = np.random.default_rng(2).integers(0, 50, size=(6, 6)).astype(float)
    grid = Grid.from_bounds((X0, Y0, X0 + 240, Y0 + 240), UTM35, 30.0, 30.0)
    out, _ = population_from_raster(counts, t, crs, grid)
    np.testing.assert_allclose(out, per_cell(counts, t, crs, grid), rtol=1e-5, atol=1e-5)


def test_box_partly_outside_raster():
    """Only the overlap counts; cells beyond the raster hold 0."""
    grid = Grid.from_bounds((X0, Y0, X0 + 400, Y0 + 200), UTM35, 10.0, 40.0)
    counts = np.full((2, 2), 50.0)
    out, _ = population_from_raster(counts, from_origin(X0 - 100, Y0 + 200, 100, 100), UTM35, grid)
    assert out[:, 10:].sum() == 0
    assert out.sum() == pytest.approx(100.0)  # the east column of pixels lies in the box


def test_nodata_pixels_count_as_zero_and_are_counted():
    """-99999 (declared), NaN and negative values are nodata; only those overlapping the box are counted."""
    grid = Grid.from_bounds((X0, Y0, X0 + 300, Y0 + 100), UTM35, 10.0, 40.0)
    counts = np.array([[10.0, -99999.0, np.nan, -5.0, 7.0, -99999.0]])  # the last two lie east of the box
    t = from_origin(X0, Y0 + 100, 100, 100)
    out, summary = population_from_raster(counts, t, UTM35, grid, nodata=-99999.0)
    assert out.sum() == pytest.approx(10.0)
    assert summary.nodata_items == 2  # the -99999 and the NaN pixels over the box; -5 lies east of it
    assert summary.grid_total == pytest.approx(10.0) and summary.source_total == pytest.approx(10.0)
    assert (out[:, 10:] == 0).all()
    # with no nodata value declared, -99999 is nodata all the same, being negative
    out, summary = population_from_raster(counts, t, UTM35, grid)
    assert out.sum() == pytest.approx(10.0) and summary.nodata_items == 2


def test_raster_outside_box_gives_zeros():
    grid = Grid.from_bounds((X0, Y0, X0 + 100, Y0 + 100), UTM35, 10.0, 40.0)
    out, summary = population_from_raster(np.full((3, 3), 9.0), from_origin(X0 + 5000, Y0, 100, 100), UTM35, grid)
    assert out.shape == (10, 10) and out.sum() == 0
    assert summary.source_total == 0 and summary.difference_pct == 0 and summary.cells_with_residents == 0


def test_summary_message():
    s = PopulationSummary(source_total=1000.0, grid_total=1001.0, nodata_items=3, cells_with_residents=12)
    assert s.difference_pct == pytest.approx(0.1)
    text = str(s)
    for part in ("1,000 residents in the source", "1,001 on the grid", "+0.100 %", "3 nodata pixels", "12 cells"):
        assert part in text


# ------------------------------------------------------------------------------ reading files
def test_read_population_band_choice(tmp_path):
    """Eurostat layout: band 1 persons, band 2 flag; the default reads band 1, band 2 warns."""
    persons = np.array([[120.0, 0.0], [35.0, 4.0]])
    flag = np.array([[0.0, 0.0], [1.0, 1.0]])
    path = write_tif(
        tmp_path / "eurostat.tif",
        [persons, flag],
        from_origin(5130000, 4220000, 1000, 1000),
        "EPSG:3035",
        descriptions=["T: total population 2021 (persons per 1km cell)", "T_CI: 1 = value confidential/flagged"],
    )
    raster = read_population(path)
    np.testing.assert_array_equal(raster.values, persons)
    assert raster.band == 1 and raster.description.startswith("T: total")
    with pytest.warns(DataWarning, match=r"band 2 .*looks like a flag"):
        flagged = read_population(path, band=2)
    np.testing.assert_array_equal(flagged.values, flag)
    with pytest.raises(InputError, match=r"eurostat.tif: population raster has 2 band\(s\), band 3 does not exist"):
        read_population(path, band=3)


def test_read_raster_window_gives_same_layer(tmp_path):
    """Reading only the box's window (plus a pixel) gives the layer of the whole raster."""
    counts, t = worldpop_like(3)
    path = write_tif(tmp_path / "wp.tif", [counts], t, "EPSG:4326", nodata=-99999.0)
    grid = Grid.from_bbox([24.92, 60.17, 24.93, 60.18], 20.0, 100.0)
    whole = read_raster(path)
    part = read_raster(path, bounds=grid.raster_bounds, bounds_crs=grid.crs)
    assert part.values.size < whole.values.size / 10
    assert part.nodata == -99999.0
    a, _ = population_from_raster(whole.values, whole.transform, whole.crs, grid, whole.nodata)
    b, _ = population_from_raster(part.values, part.transform, part.crs, grid, part.nodata)
    np.testing.assert_allclose(a, b, rtol=1e-6)
    far = read_raster(path, bounds=(0.0, 0.0, 1.0, 1.0), bounds_crs="EPSG:4326")
    assert far.values.shape == (0, 0)
    assert population_from_raster(far.values, far.transform, far.crs, grid)[0].sum() == 0


def test_read_population_vector_missing_column(tmp_path):
    gdf = gpd.GeoDataFrame({"id": [1], "asukkaita": [5]}, geometry=[shapely.box(0, 0, 1, 1)], crs=WGS84)
    path = tmp_path / "grid.gpkg"
    gdf.to_file(path, engine="pyogrio")
    with pytest.raises(InputError, match=r"grid.gpkg: population grid has no column 'population'; .*id, asukkaita"):
        read_population(path)
    assert read_population(path, column="asukkaita")["asukkaita"].tolist() == [5]
    gdf.assign(asukkaita=["many"]).to_file(tmp_path / "text.geojson", engine="pyogrio")
    with pytest.raises(InputError, match=r"text.geojson: population column 'asukkaita' .*not numbers.*'many'"):
        read_population(tmp_path / "text.geojson", column="asukkaita")


# ------------------------------------------------------------------------------------ polygons
def test_polygons_allocated_by_area():
    """Two 30 m squares (90 and 9 residents) over 10 m cells, one offset by 5 m: counts per cell by hand."""
    grid = Grid.from_bounds((X0, Y0, X0 + 100, Y0 + 50), UTM35, 10.0, 40.0)
    top = Y0 + 50
    gdf = gpd.GeoDataFrame(
        {"population": [90.0, 9.0]},
        geometry=[shapely.box(X0, top - 30, X0 + 30, top), shapely.box(X0 + 55, top - 35, X0 + 85, top - 5)],
        crs=UTM35,
    )
    out, _ = population_from_polygons(gdf, grid)
    np.testing.assert_allclose(out[:3, :3], 10.0)  # 90 over 9 whole cells
    # the offset square: 9 residents over 900 m² = 0.01 per m²; cells fully inside take 1, edges 0.5, corners 0.25
    expected = np.zeros((4, 4))
    expected[1:3, 1:3] = 1.0
    expected[0, 1:3] = expected[3, 1:3] = expected[1:3, 0] = expected[1:3, 3] = 0.5
    expected[0, 0] = expected[0, 3] = expected[3, 0] = expected[3, 3] = 0.25
    np.testing.assert_allclose(out[0:4, 5:9], expected, atol=1e-6)
    assert out.sum() == pytest.approx(99.0)


def test_polygons_in_wgs84_match_brute_force_and_handle_nodata_and_overlaps():
    """Lon/lat squares onto a UTM box: per cell equals shapely's intersection of every cell with every polygon."""
    grid = Grid.from_bbox([24.940, 60.170, 24.946, 60.173], 25.0, 100.0)
    polys = [
        shapely.box(24.9395, 60.1695, 24.9425, 60.1715),
        shapely.box(24.9425, 60.1695, 24.9455, 60.1715),
        shapely.box(24.9410, 60.1705, 24.9440, 60.1735),  # overlaps the first two
        shapely.box(24.9440, 60.1715, 24.9470, 60.1740),
    ]
    gdf = gpd.GeoDataFrame({"population": [300.0, 120.0, 50.0, np.nan]}, geometry=polys, crs=WGS84)
    out, summary = population_from_polygons(gdf, grid)
    g = gdf.to_crs(grid.crs)
    m, n = grid.shape
    xmin, _, _, ymax = grid.raster_bounds
    cx, cy = np.meshgrid(xmin + np.arange(n) * 25.0, ymax - np.arange(m) * 25.0)
    boxes = shapely.box(cx, cy - 25.0, cx + 25.0, cy)
    geoms = g.geometry.to_numpy()[:3]
    inter = shapely.area(shapely.intersection(boxes[:, :, None], geoms[None, None, :]))
    expected = (inter * (gdf.population.to_numpy()[:3] / shapely.area(geoms))).sum(axis=2)
    np.testing.assert_allclose(out, expected, rtol=1e-5, atol=1e-4)
    assert summary.nodata_items == 1 and summary.items == "polygons"
    assert summary.grid_total == pytest.approx(summary.source_total, rel=1e-9)


def test_polygons_errors():
    grid = Grid.from_bounds((X0, Y0, X0 + 100, Y0 + 100), UTM35, 10.0, 40.0)
    gdf = gpd.GeoDataFrame({"pop": [1.0]}, geometry=[shapely.box(X0, Y0, X0 + 10, Y0 + 10)], crs=UTM35)
    with pytest.raises(InputError, match=r"no column 'population'; columns are pop, geometry"):
        population_from_polygons(gdf, grid)
    with pytest.raises(InputError, match=r"column 'pop' is not numeric.*'ten'"):
        population_from_polygons(gdf.assign(pop=["ten"]), grid, column="pop")
    points = gpd.GeoDataFrame({"pop": [1.0]}, geometry=[shapely.Point(X0 + 5, Y0 + 5)], crs=UTM35)
    with pytest.raises(InputError, match=r"1 geometries are not polygons"):
        population_from_polygons(points, grid, column="pop")
    with pytest.raises(InputError, match=r"no CRS"):
        population_from_polygons(gpd.GeoDataFrame({"pop": [1.0]}, geometry=[shapely.box(0, 0, 1, 1)]), grid, "pop")


# --------------------------------------------------------------------------------- floor area
def test_floor_area_from_buildings():
    """Footprints × levels per 10 m cell: a 15 m square at a 5 m offset covers 25/50/100 m² of cells."""
    grid = Grid.from_bounds((X0, Y0, X0 + 40, Y0 + 40), UTM35, 10.0, 40.0)
    top = Y0 + 40
    gdf = gpd.GeoDataFrame(
        {
            "building": ["apartments", "office", None, "House"],
            "building:part": [None, None, "yes", None],
            "building:levels": ["4", None, "9", None],
        },
        geometry=[
            shapely.box(X0 + 5, top - 20, X0 + 20, top - 5),  # 15 m square over cells (0..1, 0..1), 4 levels
            shapely.box(X0 + 20, top - 40, X0 + 40, top - 20),  # office: not residential
            shapely.box(X0 + 5, top - 20, X0 + 20, top - 5),  # a part: never counted twice
            shapely.box(X0 + 30, top - 10, X0 + 40, top),  # a 6 m house: 2 levels
        ],
        crs=UTM35,
    )
    heights = np.array([12.0, 30.0, 27.0, 6.0])
    fa = floor_area_from_buildings(gdf, heights, grid)
    expected = np.zeros((4, 4))
    expected[0, 0], expected[0, 1], expected[1, 0], expected[1, 1] = 25 * 4, 50 * 4, 50 * 4, 100 * 4
    expected[0, 3] = 100 * 2
    np.testing.assert_allclose(fa, expected, atol=1e-6)
    everything = floor_area_from_buildings(gdf, heights, grid, residential_types=None)
    assert everything.sum() == pytest.approx(expected.sum() + 400 * 10)  # the office: 30 m -> 10 levels
    with pytest.raises(ValueError, match=r"heights has shape \(2,\)"):
        floor_area_from_buildings(gdf, heights[:2], grid)


def test_population_from_floor_area():
    fa = np.array([[4000.0, 0.0], [40.0, 100.0]])
    np.testing.assert_allclose(population_from_floor_area(fa), [[100.0, 0.0], [1.0, 2.5]])
    np.testing.assert_allclose(population_from_floor_area(fa, m2_per_resident=20.0), [[200.0, 0.0], [2.0, 5.0]])
    with pytest.raises(InputError, match=r"m2_per_resident = 0.0 must be a positive"):
        population_from_floor_area(fa, 0.0)


# --------------------------------------------------------------------------------- dasymetric
def harbour_case() -> tuple[Grid, np.ndarray, object, gpd.GeoDataFrame]:
    """Two 1 km pixels side by side (UTM 35N, 100 m cells): the west one half sea, half land with 2 blocks.

    West pixel: 1,000 residents; its east half (x ≥ 500 m) is water. An apartment block of 20 × 20 m,
    3 levels (1,200 m²) in cell (1, 1) and a house of 10 × 10 m, 2 levels (200 m²) in cell (3, 7):
    857.142857 and 142.857143 residents. An office tower (not residential) takes none.
    East pixel: 50 residents and no building at all: spread by area, 0.5 per cell.
    """
    grid = Grid.from_bounds((X0, Y0, X0 + 2000, Y0 + 1000), UTM35, 100.0, 100.0)
    top = Y0 + 1000
    counts = np.array([[1000.0, 50.0]])
    t = from_origin(X0, top, 1000, 1000)
    gdf = gpd.GeoDataFrame(
        {"building": ["apartments", "house", "office"]},
        geometry=[
            shapely.box(X0 + 140, top - 160, X0 + 160, top - 140),
            shapely.box(X0 + 345, top - 755, X0 + 355, top - 745),
            shapely.box(X0 + 250, top - 300, X0 + 280, top - 270),
        ],
        crs=UTM35,
    )
    return grid, counts, t, gdf


def test_dasymetric_keeps_people_off_the_water():
    grid, counts, t, gdf = harbour_case()
    fa = floor_area_from_buildings(gdf, np.array([9.0, 6.0, 40.0]), grid)
    out, summary = refine_dasymetric(counts, t, UTM35, fa, grid)
    west, east = out[:, :10], out[:, 10:]
    assert west.sum() == pytest.approx(1000.0, rel=1e-6) and east.sum() == pytest.approx(50.0, rel=1e-6)
    assert west[:, 5:].sum() == 0  # the water half
    assert west[1, 1] == pytest.approx(1000 * 1200 / 1400) and west[7, 3] == pytest.approx(1000 * 200 / 1400)
    assert np.count_nonzero(west) == 2
    np.testing.assert_allclose(east, 0.5, rtol=1e-6)  # no floor area: by area
    assert (summary.fallback_items, summary.area_items) == (1, 1)
    assert "1 coarse pixels had no residential floor area (1 spread by area)" in str(summary)
    # the uniform layer does put people on the water
    assert population_from_raster(counts, t, UTM35, grid)[0][:, 5:10].sum() == pytest.approx(500.0)


def test_dasymetric_fallback_layer_and_partial_pixels():
    """A fallback floor area is used before the area; a pixel half outside the box keeps its share in the box."""
    grid, counts, t, gdf = harbour_case()
    fa = floor_area_from_buildings(gdf, np.array([9.0, 6.0, 40.0]), grid)
    other = np.zeros(grid.shape)
    other[4, 15] = 300.0
    out, summary = refine_dasymetric(counts, t, UTM35, fa, grid, fallback=other)
    assert out[4, 15] == pytest.approx(50.0) and out[:, 10:].sum() == pytest.approx(50.0)
    assert (summary.fallback_items, summary.area_items) == (1, 0)
    # shift the raster 500 m west: half of the west pixel, all its buildings, lies outside the box
    shifted = from_origin(X0 - 500, Y0 + 1000, 1000, 1000)
    out, _ = refine_dasymetric(counts, shifted, UTM35, fa, grid)
    assert out[:, :5].sum() == pytest.approx(500.0)  # the west pixel's half inside the box: no building there
    assert out[:, 5:15].sum() == pytest.approx(50.0 * 1000 / 1000)


def test_dasymetric_rejects_misaligned_floor_area():
    grid, counts, t, _ = harbour_case()
    with pytest.raises(ValueError, match=r"floor_area has shape \(3, 3\); the grid's layers have shape \(10, 20\)"):
        refine_dasymetric(counts, t, UTM35, np.zeros((3, 3)), grid)


def test_population_from_source_dispatch():
    grid, counts, t, gdf = harbour_case()
    fa = floor_area_from_buildings(gdf, np.array([9.0, 6.0, 40.0]), grid)

    class FakeRaster:  # the fields of bvlos.io.raster.Raster
        values, transform, crs, nodata = counts, t, UTM35, None

    raster_layer, s = population_from_source(FakeRaster(), grid)
    assert raster_layer.sum() == pytest.approx(1050.0) and s is not None
    refined, _ = population_from_source(FakeRaster(), grid, floor_area=fa)
    assert refined[:, 5:10].sum() == 0
    estimate, s = population_from_source(None, grid, floor_area=fa)
    assert s is None and estimate.sum() == pytest.approx(1400 / 40)
    empty, _ = population_from_source(None, grid)
    assert empty.shape == grid.shape and empty.sum() == 0
    cells = gpd.GeoDataFrame({"population": [7.0]}, geometry=[shapely.box(X0, Y0, X0 + 100, Y0 + 100)], crs=UTM35)
    poly, s = population_from_source(cells, grid)
    assert poly[9, 0] == pytest.approx(7.0) and s.items == "polygons"


# ---------------------------------------------------------------------------------- real data
LARGE_BBOX = [24.93018, 60.15916, 24.95841, 60.18411]  # the large Helsinki extract's bounds


def real_grid(crs: str | None, ell: float) -> Grid:
    return Grid.from_bbox(LARGE_BBOX, ell, 1000.0, crs=CRS.from_user_input(crs) if crs else None)


@pytest.mark.realdata
@pytest.mark.parametrize("crs", ["EPSG:3879", None], ids=["raster-crs", "utm"])
@pytest.mark.parametrize("ell", [10.0, 500.0])
def test_real_hsy_raster_total(real_data, crs, ell):
    """HSY 2015 250 m (EPSG:3879): residents on the grid = the pixels' residents over the box."""
    raster = read_population(real_data / "helsinki" / "population_hsy_2015_250m_epsg3879.tif")
    grid = real_grid(crs, ell)
    out, summary = population_from_raster(raster.values, raster.transform, raster.crs, grid)
    if crs == "EPSG:3879":
        expected = separable_total(raster.values, raster.transform, grid)
    else:
        expected = overlap_total(raster.values, raster.transform, raster.crs, grid)
    assert expected > 30_000
    assert out.sum(dtype=np.float64) == pytest.approx(expected, rel=0.005)
    assert summary.source_total == pytest.approx(expected, rel=0.005) and summary.nodata_items == 0


@pytest.mark.realdata
@pytest.mark.parametrize("crs", ["EPSG:3035", "EPSG:3879", None], ids=["raster-crs", "other-crs", "utm"])
@pytest.mark.parametrize("ell", [10.0, 500.0])
def test_real_eurostat_raster_total(real_data, crs, ell):
    """Eurostat 2021 1 km (EPSG:3035), band 1: 1 km pixels over 10 m cells and over 500 m cells."""
    path = real_data / "helsinki" / "population_eurostat_2021_1km_epsg3035.tif"
    raster = read_population(path)
    with rasterio.open(path) as src:
        persons = src.read(1).astype(float)
    np.testing.assert_array_equal(raster.values, persons)
    grid = real_grid(crs, ell)
    out, _ = population_from_raster(raster.values, raster.transform, raster.crs, grid)
    if crs == "EPSG:3035":
        expected = separable_total(persons, raster.transform, grid)
    else:
        expected = overlap_total(persons, raster.transform, raster.crs, grid)
    assert expected > 30_000
    assert out.sum(dtype=np.float64) == pytest.approx(expected, rel=0.005)


@pytest.mark.realdata
@pytest.mark.parametrize(
    ("folder", "bbox"),
    [("kotka", [26.93, 60.52, 26.97, 60.54]), ("monaco", [7.409205, 43.72335, 7.448637, 43.75169])],
)
def test_real_eurostat_clips(real_data, folder, bbox):
    """Kotka (Karhula extract's box) and Monaco (only the French side is in the grid): total over the overlap."""
    raster = read_population(real_data / folder / "population_eurostat_2021_1km_epsg3035.tif")
    grid = Grid.from_bbox(bbox, 20.0, 100.0)
    out, _ = population_from_raster(raster.values, raster.transform, raster.crs, grid)
    expected = overlap_total(raster.values, raster.transform, raster.crs, grid)
    assert expected > 1000
    assert out.sum(dtype=np.float64) == pytest.approx(expected, rel=0.005)


@pytest.mark.realdata
@pytest.mark.parametrize("ell", [10.0, 100.0])
def test_real_hsy_2020_polygons_total(real_data, ell):
    """The HSY 2020 vector grid (EPSG:4326): total = Σ population · area(cell ∩ box) / area(cell) (geopandas)."""
    gdf = read_population(real_data / "helsinki" / "population_hsy_2020_centre_250m.gpkg")
    assert gdf["population"].sum() == 71_724
    grid = real_grid(None, ell)
    out, _ = population_from_polygons(gdf, grid, column="population")
    g = gdf.to_crs(grid.crs)
    expected = float((g["population"] * g.intersection(shapely.box(*grid.raster_bounds)).area / g.area).sum())
    assert expected > 20_000
    assert out.sum(dtype=np.float64) == pytest.approx(expected, rel=0.005)


# A rectangle (west, south, east, north) of open water in the South Harbour (Eteläsatama), read off
# the extract's natural=coastline ways (land on their left): the shore runs north-west from
# (24.9578, 60.1622) to (24.9542, 60.1648), north along 24.954 to the Market Square quay (60.1667 -
# 60.1676), and Katajanokka's west shore lies north of 60.1667 at 24.9578. The rectangle's west
# edge is 65 m east of the shore and its north edge 55 m south of Katajanokka; no building is in it.
HARBOUR = (24.9562, 60.1642, 24.9582, 60.1662)


@pytest.mark.realdata
def test_real_dasymetric_helsinki_harbour_is_empty(real_data):
    """Eurostat 1 km + residential floor area of the large OSM extract: no one lives in the harbour."""
    buildings = read_osm_buildings(real_data / "helsinki" / "helsinki_centre_large.osm.pbf")
    heights, _ = building_heights(buildings)
    grid = real_grid(None, 10.0)
    raster = read_population(real_data / "helsinki" / "population_eurostat_2021_1km_epsg3035.tif")
    fa = floor_area_from_buildings(buildings, heights, grid)
    every = floor_area_from_buildings(buildings, heights, grid, residential_types=None)
    assert 0 < fa.sum() < every.sum()
    out, summary = refine_dasymetric(raster.values, raster.transform, raster.crs, fa, grid, fallback=every)
    uniform, _ = population_from_raster(raster.values, raster.transform, raster.crs, grid)
    x0, y0 = grid.from_lonlat(HARBOUR[0], HARBOUR[3])
    x1, y1 = grid.from_lonlat(HARBOUR[2], HARBOUR[1])
    (c0, r0), (c1, r1) = grid.cell_of(x0, y0), grid.cell_of(x1, y1)
    assert (c1 - c0) * (r1 - r0) > 150
    assert every[r0 : r1 + 1, c0 : c1 + 1].sum() == 0
    assert uniform[r0 : r1 + 1, c0 : c1 + 1].sum() > 50  # the uniform layer puts people on the water
    assert out[r0 : r1 + 1, c0 : c1 + 1].sum() == 0
    # residents only where there is floor area, and the total over the box kept
    assert (out[(fa == 0) & (every == 0)] == 0).all()
    expected = overlap_total(raster.values, raster.transform, raster.crs, grid)
    assert out.sum(dtype=np.float64) == pytest.approx(expected, rel=0.005)
    assert summary.area_items == 0
    # the OSM-only estimate at 40 m² per resident, for scale
    assert population_from_floor_area(fa).sum() == pytest.approx(fa.sum() / 40.0, rel=1e-6)
    assert math.isfinite(summary.difference_pct) and abs(summary.difference_pct) < 0.5


def test_dasymetric_with_uniform_floor_area_equals_the_uniform_layer():
    """Equal floor area in every cell spreads each pixel by area: the same layer as population_from_raster."""
    crs = CRS.from_epsg(3035)
    ex, ey = Transformer.from_crs(UTM35, crs, always_xy=True).transform(X0, Y0 + 3000)
    t = from_origin(ex - 420, ey + 380, 1000, 1000)
    counts = np.random.default_rng(4).integers(0, 3000, size=(5, 5)).astype(float)
    grid = Grid.from_bounds((X0, Y0, X0 + 3000, Y0 + 3000), UTM35, 50.0, 100.0)
    uniform, _ = population_from_raster(counts, t, crs, grid)
    refined, _ = refine_dasymetric(counts, t, crs, np.full(grid.shape, 123.0), grid)
    np.testing.assert_allclose(refined, uniform, rtol=1e-5, atol=1e-6)
