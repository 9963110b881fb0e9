"""The population layer: residents per ground cell, from count rasters, count polygons or buildings.

Every source is a set of *items* (raster pixels or polygons) each holding a number of residents
spread uniformly over its ground area. An item's residents go to the box's cells in proportion to
the exact area of intersection of the item with each cell, measured in the grid's CRS:

- a cell lying wholly inside one item (its four corners fall in the same pixel, or no polygon
  boundary passes within one cell of it) takes ``ℓ²`` of that item;
- every other cell is intersected exactly with the items it touches: pixels as quadrilaterals
  (their corners transformed with pyproj, edges straight between them) clipped by the cell
  ([`bvlos.ingest.overlap.clip_area`][bvlos.ingest.overlap.clip_area], vectorised numpy); polygons with shapely, via an
  STRtree.

So the residents on the grid equal ``Σ count · area(item ∩ box) / area(item)`` up to rounding,
whatever the source's CRS and whether the cells are smaller or larger than the pixels (counts
are never averaged as densities through a resampler, which loses up to a few tenths of a percent
when ℓ approaches the pixel size and biases geographic pixels by the sphere-vs-ellipsoid area).

[`refine_dasymetric`][bvlos.ingest.population.refine_dasymetric] spreads each coarse pixel's residents over the
residential floor area inside it instead of uniformly (a 1 km census pixel must not put people in the harbour);
[`population_from_floor_area`][bvlos.ingest.population.population_from_floor_area] estimates residents from floor area
alone.

Nodata: pixels (or polygons) whose value is NaN, equals ``nodata`` or is negative hold no
residents; those that overlap the box are counted in the
[`PopulationSummary`][bvlos.ingest.population.PopulationSummary].
"""

from __future__ import annotations

import logging
from collections.abc import Iterable
from dataclasses import dataclass
from typing import TYPE_CHECKING

import geopandas as gpd
import numpy as np
import pandas as pd
import shapely
from numpy.typing import NDArray
from pyproj import CRS
from rasterio.transform import Affine

from bvlos.config.parameters import M2_PER_RESIDENT
from bvlos.errors import InputError
from bvlos.grid import Grid
from bvlos.ingest.heights import METRES_PER_LEVEL
from bvlos.ingest.overlap import (
    Overlaps,
    box_fraction,
    only_overlapping,
    polygon_overlaps,
    raster_items,
    select_overlaps,
    sum_by,
    valid_counts,
)

if TYPE_CHECKING:
    from bvlos.raster import Raster

log = logging.getLogger(__name__)

#: Floor area per resident, m² (Finland ≈ 40 m² per person; the EU average is similar).
#: OSM ``building=*`` values whose floor area houses residents.
RESIDENTIAL_TYPES: frozenset[str] = frozenset(
    {
        "residential",
        "apartments",
        "house",
        "detached",
        "semidetached_house",
        "terrace",
        "bungalow",
        "dormitory",
        "farm",
        "houseboat",
        "static_caravan",
    }
)


@dataclass(frozen=True)
class PopulationSummary:
    """What a population layer kept of its source, for the log.

    Attributes
    ----------
    source_total
        Residents of the source over its overlap with the box: ``Σ count · area(item ∩ box) /
        area(item)``, measured independently of the allocation to cells.
    grid_total
        Residents on the grid (sum of the layer).
    nodata_items
        Pixels (or polygons) overlapping the box whose value is nodata, NaN or negative (0 residents).
    cells_with_residents
        Ground cells holding more than 0 residents.
    fallback_items
        Dasymetric refinement only: coarse pixels with residents but no floor area in the box,
        spread by the fallback weights or by area.
    area_items
        Dasymetric refinement only: of those, the pixels spread uniformly by area.
    items
        What the source's items are, for the message: ``"pixels"`` or ``"polygons"``.
    """

    source_total: float
    grid_total: float
    nodata_items: int
    cells_with_residents: int
    fallback_items: int = 0
    area_items: int = 0
    items: str = "pixels"

    @property
    def difference_pct(self) -> float:
        """``100 · (grid_total - source_total) / source_total``; 0 when both are 0."""
        if self.source_total == 0:
            return 0.0 if self.grid_total == 0 else float("inf")
        return 100.0 * (self.grid_total - self.source_total) / self.source_total

    def __str__(self) -> str:
        text = (
            f"population: {self.source_total:,.0f} residents in the source over the box, "
            f"{self.grid_total:,.0f} on the grid ({self.difference_pct:+.3f} %), "
            f"{self.nodata_items:,} nodata {self.items}, {self.cells_with_residents:,} cells with residents"
        )
        if self.fallback_items:
            text += (
                f"; {self.fallback_items:,} coarse {self.items} had no residential floor area "
                f"({self.area_items:,} spread by area)"
            )
        return text


# ---------------------------------------------------------------------------------------- rasters
def _summary(
    grid: Grid,
    residents: NDArray[np.float64],
    source_total: float,
    nodata_items: int,
    fallback_items: int = 0,
    area_items: int = 0,
    items: str = "pixels",
) -> PopulationSummary:
    return PopulationSummary(
        source_total=float(source_total),
        grid_total=float(residents.sum()),
        nodata_items=int(nodata_items),
        cells_with_residents=int((residents > 0).sum()),
        fallback_items=int(fallback_items),
        area_items=int(area_items),
        items=items,
    )


def _nodata_overlapping(nodata: NDArray[np.bool_], ov: Overlaps) -> int:
    return int(np.unique(ov.item[nodata[ov.item]]).size) if ov.item.size else 0


def _spread(grid: Grid, ov: Overlaps, density: NDArray[np.float64]) -> NDArray[np.float64]:
    """Residents per cell, float64 (m, n): Σ density(item) · area(cell ∩ item)."""
    m, n = grid.shape
    return sum_by(ov.cell, density[ov.item] * ov.area, m * n).reshape(m, n)


def population_from_raster(
    counts: NDArray[np.floating],
    transform: Affine,
    crs: CRS,
    grid: Grid,
    nodata: float | None = None,
) -> tuple[NDArray[np.float32], PopulationSummary]:
    """Residents per ground cell from a raster of residents per pixel, in any CRS.

    Parameters
    ----------
    counts
        Residents per pixel (not densities), shape (rows, cols), any numeric dtype. NaN, negative
        values and ``nodata`` are nodata: 0 residents.
    transform, crs
        The raster's affine transform and CRS (projected or geographic, e.g. EPSG:3879, EPSG:3035,
        EPSG:4326).
    grid
        The box.
    nodata
        The raster's nodata value, if any.

    Returns
    -------
    residents
        float32, shape (m, n): residents in each ground cell (density ``ρ = residents / ℓ²``).
    summary
        [`PopulationSummary`][bvlos.ingest.population.PopulationSummary]: totals in and out, logged as one line.

    Notes
    -----
    A pixel's residents are spread over the cells by the exact area of their intersection with
    the pixel's quadrilateral in the grid's CRS (corners transformed with pyproj), so the total
    over the box equals ``Σ count · area(pixel ∩ box) / area(pixel)`` to rounding, for cells much
    smaller or larger than the pixels. Cost: one pyproj transform of the ``(m+1)(n+1)`` cell
    corners and of the pixel corners, plus one polygon clip ([`clip_area`][bvlos.ingest.overlap.clip_area], vectorised)
    per (cell, pixel) pair for the cells that straddle a pixel edge (all cells when ℓ ≥ the pixel
    size); pixels holding 0 are skipped.
    """
    items = raster_items(counts, transform, crs, grid, nodata)
    residents = _spread(grid, items.overlaps, items.counts / items.quad_area)
    source_total = items.box_total(grid)
    summary = _summary(grid, residents, source_total, _nodata_overlapping(items.nodata, items.overlaps))
    log.info("%s", summary)
    out = residents.astype(np.float32)
    return out, summary


# -------------------------------------------------------------------------------------- polygons
def _polygonal(geoms: NDArray[np.object_], what: str) -> NDArray[np.object_]:
    """Polygon parts of each geometry (None for empty or missing ones); lines or points are an error."""
    geoms = np.asarray(geoms, dtype=object)
    out = np.full(geoms.size, None, dtype=object)
    have = ~shapely.is_missing(geoms) & ~shapely.is_empty(geoms)
    kind = shapely.get_type_id(geoms)
    poly = have & np.isin(kind, (3, 6))  # Polygon, MultiPolygon
    out[poly] = geoms[poly]
    coll = have & (kind == 7)  # GeometryCollection (from make_valid): keep its polygons
    for i in np.flatnonzero(coll):
        parts = [p for p in shapely.get_parts(geoms[i]) if shapely.get_type_id(p) in (3, 6)]
        out[i] = shapely.union_all(parts) if parts else None
    other = have & ~poly & ~coll
    if other.any():
        names = sorted({str(t) for t in shapely.get_type_id(geoms[other])})
        raise InputError(
            f"{what}: {int(other.sum()):,} geometries are not polygons (type ids {', '.join(names)}); "
            "population grids and buildings must be polygons"
        )
    return out


def _in_grid_crs(gdf: gpd.GeoDataFrame, grid: Grid, what: str) -> NDArray[np.object_]:
    if gdf.crs is None:
        raise InputError(f"{what} has no CRS; set one (GeoDataFrame.set_crs) before rasterising")
    geo = gdf.geometry if CRS.from_user_input(gdf.crs) == grid.crs else gdf.geometry.to_crs(grid.crs)
    geoms = _polygonal(geo.to_numpy(), what)
    # only what can touch the box
    near = ~shapely.is_missing(geoms)
    near[near] = shapely.intersects(geoms[near], shapely.box(*grid.raster_bounds))
    return only_overlapping(geoms, near)


def population_from_polygons(
    gdf: gpd.GeoDataFrame,
    grid: Grid,
    column: str = "population",
    *,
    floor_area: NDArray[np.floating] | None = None,
    fallback: NDArray[np.floating] | None = None,
) -> tuple[NDArray[np.float32], PopulationSummary]:
    """Residents per ground cell from polygons holding a count each (a vector population grid).

    Parameters
    ----------
    gdf
        Polygons (any CRS, e.g. EPSG:4326) with a numeric ``column`` of residents per polygon.
        NaN or negative counts are nodata (0 residents). Polygons should not overlap; where they
        do, each still gives its own residents.
    grid
        The box.
    column
        Name of the count column.
    floor_area
        Optional residential floor area per cell, float (m, n), m²: each polygon's residents are
        then spread over it as by [`refine_dasymetric`][bvlos.ingest.population.refine_dasymetric] instead of by area.
    fallback
        Optional second floor-area layer, as in [`refine_dasymetric`][bvlos.ingest.population.refine_dasymetric].

    Returns
    -------
    residents
        float32, shape (m, n): residents per ground cell; the total over the box is
        ``Σ count · area(polygon ∩ box) / area(polygon)`` (areas in the grid's CRS).
    summary
        [`PopulationSummary`][bvlos.ingest.population.PopulationSummary]: totals in and out, logged as one line.

    Raises
    ------
    InputError
        ``column`` is missing or not numeric, the frame has no CRS, or a geometry is not a polygon.
    """
    if column not in gdf.columns:
        raise InputError(
            f"population polygons have no column {column!r}; columns are "
            f"{', '.join(map(str, gdf.columns))} (name the count column with [population] column = ...)"
        )
    values = pd.to_numeric(gdf[column], errors="coerce").to_numpy(dtype=float)
    text = gdf[column].notna().to_numpy() & ~np.isfinite(values)
    if text.any():
        raise InputError(
            f"population column {column!r} is not numeric: {int(text.sum()):,} values such as "
            f"{gdf[column][text].iloc[0]!r}"
        )
    geoms = _in_grid_crs(gdf, grid, "population polygons")
    valid = valid_counts(values, None)
    area = np.where(shapely.is_missing(geoms), np.inf, shapely.area(geoms))
    area = np.where(area > 0, area, np.inf)
    counts = np.where(valid, values, 0.0)
    use = counts > 0
    ov = polygon_overlaps(grid, only_overlapping(geoms, use | ~valid))
    nodata = int(np.unique(ov.item[~valid[ov.item]]).size)
    ov_res = select_overlaps(ov, use[ov.item])
    n_fallback = area_only = 0
    if floor_area is None:
        residents = _spread(grid, ov_res, counts / area)
    else:
        residents, n_fallback, area_only = _weighted(grid, ov_res, counts / area, floor_area, fallback)
    source_total = float((counts[use] * box_fraction(grid, geoms[use], area[use])).sum())
    summary = _summary(grid, residents, source_total, nodata, n_fallback, area_only, "polygons")
    log.info("%s", summary)
    out = residents.astype(np.float32)
    return out, summary


# ------------------------------------------------------------------------------------ dasymetric
def _check_layer(values: NDArray[np.floating], grid: Grid, name: str) -> NDArray[np.float64]:
    arr = np.asarray(values, dtype=np.float64)
    if arr.shape != grid.shape:
        raise ValueError(f"{name} has shape {arr.shape}; the grid's layers have shape {grid.shape} (m, n)")
    if not np.isfinite(arr).all() or (arr < 0).any():
        raise ValueError(f"{name} must be finite and non-negative (m² of floor area per cell)")
    return arr


def _weighted(
    grid: Grid,
    ov: Overlaps,
    density: NDArray[np.float64],
    floor_area: NDArray[np.floating],
    fallback: NDArray[np.floating] | None,
) -> tuple[NDArray[np.float64], int, int]:
    """Each item's residents in the box spread by floor area, then ``fallback``, then area."""
    m, n = grid.shape
    k = density.size
    weights = [_check_layer(floor_area, grid, "floor_area").ravel()]
    if fallback is not None:
        weights.append(_check_layer(fallback, grid, "fallback floor area").ravel())
    in_box = sum_by(ov.item, density[ov.item] * ov.area, k)  # residents per item
    share = np.zeros(ov.area.size)
    done = in_box <= 0
    fallback_items = 0
    for level, per_cell in enumerate(weights):
        w = ov.area * per_cell[ov.cell] / grid.cell_size**2  # floor area of the cell inside the item
        total = sum_by(ov.item, w, k)
        use = ~done & (total > 0)
        if level == 0:
            fallback_items = int((~done & ~use).sum())
        rows = use[ov.item]
        share[rows] = w[rows] / total[ov.item[rows]]
        done |= use
    rest = ~done  # residents but no floor area anywhere: by area
    rows = rest[ov.item]
    share[rows] = ov.area[rows] / in_box[ov.item[rows]] * density[ov.item[rows]]
    residents = sum_by(ov.cell, in_box[ov.item] * share, m * n).reshape(m, n)
    return residents, fallback_items, int(rest.sum())


def refine_dasymetric(
    coarse_counts: NDArray[np.floating],
    transform: Affine,
    crs: CRS,
    floor_area: NDArray[np.floating],
    grid: Grid,
    nodata: float | None = None,
    *,
    fallback: NDArray[np.floating] | None = None,
) -> tuple[NDArray[np.float32], PopulationSummary]:
    """Residents per ground cell, each coarse pixel's residents spread over the floor area inside it.

    Parameters
    ----------
    coarse_counts
        Residents per pixel of a coarse raster (e.g. the Eurostat 1 km grid, band 1), shape
        (rows, cols); NaN, negative and ``nodata`` values are 0 residents.
    transform, crs
        The coarse raster's transform and CRS.
    floor_area
        float, shape (m, n), m²: residential floor area in each ground cell (see
        [`floor_area_from_buildings`][bvlos.ingest.population.floor_area_from_buildings]).
    grid
        The box.
    nodata
        The raster's nodata value, if any.
    fallback
        Optional second floor-area layer (e.g. of all buildings), float (m, n), m², used for
        the coarse pixels that have residents but no ``floor_area`` inside the box.

    Returns
    -------
    residents
        float32, shape (m, n). A coarse pixel's residents inside the box,
        ``count · area(pixel ∩ box) / area(pixel)``, are kept exactly and go to the cells in
        proportion to ``floor_area[c] · area(c ∩ pixel) / ℓ²``. Pixels with residents but no floor
        area (nor ``fallback``) are spread by area, as
        [`population_from_raster`][bvlos.ingest.population.population_from_raster] does, and counted in the summary
        (``fallback_items``, ``area_items``).
    summary
        [`PopulationSummary`][bvlos.ingest.population.PopulationSummary]: totals in and out, logged as one line.
    """
    items = raster_items(coarse_counts, transform, crs, grid, nodata)
    residents, fallback_items, area_items = _weighted(
        grid, items.overlaps, items.counts / items.quad_area, floor_area, fallback
    )
    source_total = items.box_total(grid)
    summary = _summary(
        grid, residents, source_total, _nodata_overlapping(items.nodata, items.overlaps), fallback_items, area_items
    )
    log.info("%s", summary)
    out = residents.astype(np.float32)
    return out, summary


def floor_area_from_buildings(
    buildings_gdf: gpd.GeoDataFrame,
    heights: NDArray[np.floating],
    grid: Grid,
    residential_types: Iterable[str] | None = RESIDENTIAL_TYPES,
) -> NDArray[np.float64]:
    """Floor area per ground cell, m²: footprint area in the cell × number of levels, summed.

    Parameters
    ----------
    buildings_gdf
        Building footprints (any CRS), e.g. from [`bvlos.io.osm.read_osm_buildings`][bvlos.io.osm.read_osm_buildings],
        with a ``building`` column (the OSM tag) and optionally ``building:levels``. Rows with no
        ``building`` value (``building:part`` only) are left out so parts do not count twice.
    heights
        float (k,), metres, one per row (e.g.
        [`bvlos.ingest.heights.building_heights`][bvlos.ingest.heights.building_heights]).
    grid
        The box.
    residential_types
        ``building`` values to count (case-insensitive); ``None`` counts every building.

    Returns
    -------
    floor_area
        float64, shape (m, n), m² of floor area in each ground cell.

    Notes
    -----
    Levels are ``building:levels`` where tagged (a positive number), else
    ``max(1, round(height / METRES_PER_LEVEL))``. Footprint areas per cell are exact
    intersections (shapely) for the cells a footprint edge crosses, ``ℓ²`` for the cells inside.
    """
    m, n = grid.shape
    heights = np.asarray(heights, dtype=float)
    if heights.shape != (len(buildings_gdf),):
        raise ValueError(f"heights has shape {heights.shape}; expected one per building ({len(buildings_gdf)},)")
    if len(buildings_gdf) == 0:
        return np.zeros((m, n))
    if "building" in buildings_gdf.columns:
        kind = buildings_gdf["building"].astype("string").str.strip().str.lower()
        keep = kind.notna() & (kind != "no")
        if residential_types is not None:
            keep &= kind.isin({t.lower() for t in residential_types})
        keep = keep.fillna(False).to_numpy(dtype=bool)
    elif residential_types is None:
        keep = np.ones(len(buildings_gdf), bool)
    else:
        raise InputError(
            "buildings have no 'building' column to pick the residential ones; "
            f"columns are {', '.join(map(str, buildings_gdf.columns))} (or pass residential_types=None)"
        )
    levels = np.where(np.isfinite(heights), np.maximum(1.0, np.round(heights / METRES_PER_LEVEL)), 1.0)
    if "building:levels" in buildings_gdf.columns:
        text = buildings_gdf["building:levels"].astype("string").str.replace(",", ".", regex=False)
        tagged = pd.to_numeric(text, errors="coerce").to_numpy(dtype=float)
        levels = np.where(np.isfinite(tagged) & (tagged > 0), np.round(tagged), levels)
    geoms = _in_grid_crs(buildings_gdf, grid, "buildings")
    geoms = only_overlapping(geoms, keep)
    ov = polygon_overlaps(grid, geoms)
    return sum_by(ov.cell, ov.area * levels[ov.item], m * n).reshape(m, n)


def population_from_floor_area(
    floor_area: NDArray[np.floating], m2_per_resident: float = M2_PER_RESIDENT
) -> NDArray[np.float32]:
    """Residents per ground cell estimated from residential floor area alone (no population source).

    Parameters
    ----------
    floor_area
        float, shape (m, n), m² of residential floor area per cell
        ([`floor_area_from_buildings`][bvlos.ingest.population.floor_area_from_buildings]).
    m2_per_resident
        Floor area per resident, m² (default 40).

    Returns
    -------
    residents
        float32, shape (m, n): ``floor_area / m2_per_resident``.
    """
    if not (np.isfinite(m2_per_resident) and m2_per_resident > 0):
        raise InputError(f"m2_per_resident = {m2_per_resident} must be a positive number of m² per resident")
    arr = np.asarray(floor_area, dtype=np.float64)
    if not np.isfinite(arr).all() or (arr < 0).any():
        raise ValueError("floor_area must be finite and non-negative (m² of floor area per cell)")
    residents = arr / m2_per_resident
    log.info(
        "population: %s residents estimated from %s m² of residential floor area at %s m² each, %s cells",
        f"{residents.sum():,.0f}",
        f"{arr.sum():,.0f}",
        f"{m2_per_resident:g}",
        f"{int((residents > 0).sum()):,}",
    )
    return residents.astype(np.float32)


def population_from_source(
    source: Raster | gpd.GeoDataFrame | None,
    grid: Grid,
    *,
    column: str = "population",
    floor_area: NDArray[np.floating] | None = None,
    fallback: NDArray[np.floating] | None = None,
    m2_per_resident: float = M2_PER_RESIDENT,
) -> tuple[NDArray[np.float32], PopulationSummary | None]:
    """The population layer from whatever source an area names (for the pipeline).

    Parameters
    ----------
    source
        A count raster ([`bvlos.io.raster.Raster`][bvlos.raster.Raster], e.g. from
        [`bvlos.io.population.read_population`][bvlos.io.population.read_population]), count polygons (GeoDataFrame with
        ``column``), or ``None`` for an estimate from ``floor_area`` alone.
    grid
        The box.
    column
        Count column of polygon sources.
    floor_area
        float (m, n), m² of residential floor area per cell: with a source, the dasymetric
        refinement ([`refine_dasymetric`][bvlos.ingest.population.refine_dasymetric]); without one, the OSM-only
        estimate ([`population_from_floor_area`][bvlos.ingest.population.population_from_floor_area]).
    fallback
        Second floor-area layer for the refinement (see
        [`refine_dasymetric`][bvlos.ingest.population.refine_dasymetric]).
    m2_per_resident
        Floor area per resident for the OSM-only estimate, m².

    Returns
    -------
    residents
        float32, shape (m, n), residents per ground cell (zeros when there is no source and no
        floor area).
    summary
        The [`PopulationSummary`][bvlos.ingest.population.PopulationSummary], or ``None`` for the OSM-only estimate and
        no source.
    """
    if source is None:
        if floor_area is None:
            return np.zeros(grid.shape, np.float32), None
        return population_from_floor_area(floor_area, m2_per_resident), None
    if isinstance(source, gpd.GeoDataFrame):
        return population_from_polygons(source, grid, column, floor_area=floor_area, fallback=fallback)
    if floor_area is not None:
        return refine_dasymetric(
            source.values,
            source.transform,
            source.crs,
            floor_area,
            grid,
            source.nodata,
            fallback=fallback,
        )
    return population_from_raster(source.values, source.transform, source.crs, grid, source.nodata)
