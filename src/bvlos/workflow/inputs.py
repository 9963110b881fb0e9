"""Read every source an area file names: OSM (file or Overpass), tower rows, zones, population.

The raw readers of [`bvlos.io`][bvlos.io] return tables as the files hold them; this stage calls them as
the area file says and applies the per-record ingest rules (obstacle heights and footprints, OSM
telecom sites as tower rows, the zone rules), so that [`bvlos.workflow.layers`][bvlos.workflow.layers] gets tables ready
to rasterise.
"""

from __future__ import annotations

import logging
import warnings
from dataclasses import dataclass
from pathlib import Path

import geopandas as gpd
import numpy as np
import pandas as pd
import shapely
from rasterio.features import rasterize

from bvlos.config.area import OSM, OVERPASS, Area, is_osm_file
from bvlos.errors import CoverageWarning, DataWarning, InputError
from bvlos.grid import WGS84, Grid
from bvlos.ingest.nofly import apply_zone_rules
from bvlos.ingest.obstacles import obstacles_from_features
from bvlos.ingest.terrain import Terrain
from bvlos.ingest.towers import OSM_CELL_COLUMNS, cells_from_osm
from bvlos.io.opencellid import read_opencellid
from bvlos.io.osm import OsmFeatures, read_osm
from bvlos.io.overpass import read_overpass
from bvlos.io.population import read_population
from bvlos.io.vector import read_vector
from bvlos.io.zones import read_zones
from bvlos.io.zones.osm import read_osm_zones
from bvlos.raster import Raster
from bvlos.workflow.terrain import TOWER_MARGIN_M, read_terrain

log = logging.getLogger(__name__)

#: Margins (metres) around the box: buildings and obstacles, downloads, OSM-derived zones.
BUILDING_MARGIN_M, DOWNLOAD_MARGIN_M, ZONE_MARGIN_M = 50.0, 500.0, 2000.0


@dataclass(frozen=True)
class Inputs:
    """The sources of an area as read, not yet on the grid.

    Attributes
    ----------
    tower_rows
        tower source rows (OpenCelliD cells and OSM telecom sites), unfiltered, WGS 84.
    buildings
        building footprints with OSM tag columns, or with a ``height`` column (vector files).
    obstacles
        non-building obstacles with ``height`` (metres) and ``kind``, or None.
    zones
        no-fly zone volumes ([`bvlos.io.zones.ZONE_COLUMNS`][bvlos.io.zones.ZONE_COLUMNS]), WGS 84, or None.
    population
        a count raster, count polygons, or None.
    terrain
        the ground under the grid from ``[terrain]`` (read over the box plus the towers' reach, at most
        [`TOWER_MARGIN_M`][bvlos.workflow.terrain.TOWER_MARGIN_M]), or None: flat ground.
    """

    tower_rows: pd.DataFrame
    buildings: gpd.GeoDataFrame | None = None
    obstacles: gpd.GeoDataFrame | None = None
    zones: gpd.GeoDataFrame | None = None
    population: Raster | gpd.GeoDataFrame | None = None
    terrain: Terrain | None = None


def vector_building_margin_m(area: Area) -> float:
    """Metres around the box within which a vector buildings file (GeoPackage, FlatGeobuf, Shapefile, GeoJSON) is
    read: ``BUILDING_MARGIN_M`` (50 m), or more when the footprints are buffered
    by a wider ``[flight] horizontal_clearance_m`` (plus a cell), so that every footprint whose buffer reaches a cell
    of the box is read."""
    return max(BUILDING_MARGIN_M, area.flight.horizontal_clearance_m + area.grid.cell_size)


def _grown(bounds: tuple[float, float, float, float], margin: float) -> tuple[float, float, float, float]:
    return (bounds[0] - margin, bounds[1] - margin, bounds[2] + margin, bounds[3] + margin)


def _clip(gdf: gpd.GeoDataFrame, bbox: tuple[float, float, float, float]) -> gpd.GeoDataFrame:
    if gdf.empty:
        return gdf
    return gdf[gdf.intersects(shapely.box(*bbox))].reset_index(drop=True)


def ingest_osm(raw: OsmFeatures, area: Area) -> OsmFeatures:
    """Obstacle features with heights and footprints, telecom-site features as tower source rows."""
    opts = area.obstacles
    obstacles = obstacles_from_features(
        raw.obstacles, line_buffer_m=opts.line_buffer_m, node_buffer_m=opts.node_buffer_m
    )
    return OsmFeatures(
        buildings=raw.buildings, obstacles=obstacles, telecom=cells_from_osm(raw.telecom)[OSM_CELL_COLUMNS]
    )


def read_osm_source(area: Area) -> OsmFeatures | None:
    """Buildings, obstacles and telecom sites of the buildings' OSM source (file or Overpass), ingested."""
    source, opts = area.sources.osm_source, area.obstacles
    if source is None:
        return None
    if source == OVERPASS:
        return ingest_osm(read_overpass(area.grid.bbox_wgs84(DOWNLOAD_MARGIN_M), area.sources.cache_folder), area)
    assert isinstance(source, Path)
    # telecom sites up to the towers' reach still serve the box; buildings and obstacles are clipped after
    margin = BUILDING_MARGIN_M
    if OSM in area.sources.towers:
        margin = max(margin, area.tower_reach * area.grid.cell_size)
    bbox = area.grid.bbox_wgs84(margin) if margin < 1e6 else None
    raw = read_osm(source, bbox, obstacles=opts.osm_obstacles, partial_ways=opts.partial_ways)
    return ingest_osm(raw, area)


def cells_outside(grid: Grid, extent: tuple[float, float, float, float]) -> int:
    """Ground cells of the box whose centre lies outside a WGS 84 ``(west, south, east, north)`` extent."""
    ring = shapely.segmentize(shapely.box(*extent), max(extent[2] - extent[0], extent[3] - extent[1]) / 64)
    lon, lat = np.asarray(ring.exterior.coords).T
    x, y = grid.from_lonlat(lon, lat)
    inside = rasterize(
        [(shapely.Polygon(np.column_stack([x, y])), 1)], out_shape=grid.shape, transform=grid.transform, fill=0,
        dtype="uint8",
    )  # fmt: skip
    return int(inside.size - np.count_nonzero(inside))


def warn_beyond_extent(grid: Grid, extent: tuple[float, float, float, float] | None, source: str, how: str) -> None:
    """A [`CoverageWarning`][bvlos.errors.CoverageWarning] when the box reaches beyond what a source covers."""
    if extent is None:
        return
    outside = cells_outside(grid, extent)
    if outside:
        total = grid.width * grid.height
        warnings.warn(
            f"{source}: {outside:,} of the box's {total:,} ground cells ({100 * outside / total:.1f} %) lie beyond the "
            f"extract's {how} {[round(v, 6) for v in extent]}: no building or obstacle is known there, which is not "
            f"the same as none; use an extract that covers the box {[round(v, 6) for v in grid.bbox_wgs84()]}",
            CoverageWarning,
            stacklevel=3,
        )


def read_tower_rows(area: Area, osm: OsmFeatures | None) -> pd.DataFrame:
    """Every tower source row: OpenCelliD files, OSM files' telecom sites, and ``"osm"``."""
    frames = []
    for source in area.sources.towers:
        if source == OSM:
            assert osm is not None  # area.py checks that an OSM source exists
            frames.append(osm.telecom)
        elif isinstance(source, Path) and is_osm_file(source):
            frames.append(cells_from_osm(read_osm(source, buildings=False, obstacles=False).telecom)[OSM_CELL_COLUMNS])
        else:
            assert isinstance(source, Path)
            frames.append(read_opencellid(source))
    nonempty = [f for f in frames if len(f)]
    if not nonempty:
        names = ", ".join(str(s) for s in area.sources.towers)
        raise InputError(f"{area.path}: sources.towers ({names}) hold no tower rows; add an OpenCelliD file")
    return pd.concat(nonempty, ignore_index=True)


def read_zone_sources(area: Area) -> gpd.GeoDataFrame | None:
    """Every no-fly zone volume: zone files, and OSM-derived zones when asked for."""
    src = area.sources
    rules = area.zone_rules
    frames = [
        apply_zone_rules(
            read_zones(p, kind_column=rules.kind_column, time_columns=(rules.start_column, rules.end_column)),
            rules,
            source=str(p),
        )
        for p in src.no_fly
    ]
    if src.no_fly_osm is not None:
        osm_file = src.osm_source if src.no_fly_osm == OSM else src.no_fly_osm
        if not isinstance(osm_file, Path):
            raise InputError(f"{area.path}: sources.no_fly_osm = true needs an OSM file, not 'overpass'; name one")
        bbox = area.grid.bbox_wgs84(ZONE_MARGIN_M)
        frames.append(read_osm_zones(osm_file, area.zone_rules.osm_buffer_m, bbox=bbox))
    if not frames:
        return None
    return gpd.GeoDataFrame(pd.concat(frames, ignore_index=True), crs=WGS84)


def _overlaps(population: Raster | gpd.GeoDataFrame, area: Area) -> bool:
    if isinstance(population, Raster):
        return population.values.size > 0
    box = shapely.box(*area.grid.raster_bounds)
    return bool(population.to_crs(area.grid.crs).intersects(box).any())


def check_box_near_towers(area: Area, rows: pd.DataFrame) -> None:
    """The box must lie within reach of some tower row: a box placed wrong (a bbox with latitude first, bounds
    in degrees) is reported as such here, before any other source is blamed for not overlapping it."""
    grid, reach = area.grid, area.tower_reach
    lon, lat = rows["lon"].to_numpy(dtype=float), rows["lat"].to_numpy(dtype=float)
    if not len(lon):
        return
    col, row = grid.cell_of(*grid.from_lonlat(lon, lat))
    near = (col >= -reach) & (col < grid.width + reach) & (row >= -reach) & (row < grid.height + reach)
    if near.any():
        return
    w, s, e, n = grid.bbox_wgs84()
    cx, cy = (w + e) / 2, (s + n) / 2
    extent = (float(lon.min()), float(lat.min()), float(lon.max()), float(lat.max()))
    hint = "; check the box and the tower files"
    if extent[0] <= cy <= extent[2] and extent[1] <= cx <= extent[3]:
        hint = (
            f"; the box looks swapped (latitude first): bbox is [west, south, east, north], e.g. "
            f"[{s:.5f}, {w:.5f}, {n:.5f}, {e:.5f}]"
        )
    raise InputError(
        f"{area.path}: none of the {len(lon):,} tower rows of sources.towers lies in or within {reach} cells of the "
        f"box (centre lon {cx:.5f}, lat {cy:.5f}); the rows lie within lon {extent[0]:.4f}..{extent[2]:.4f}, lat "
        f"{extent[1]:.4f}..{extent[3]:.4f}{hint}"
    )


def read_inputs(area: Area) -> Inputs:
    """Read every source the area file names (the tower rows first: they place the box)."""
    src, grid = area.sources, area.grid
    terrain = read_terrain(area, margin_m=min(area.tower_reach * grid.cell_size, TOWER_MARGIN_M))
    osm = read_osm_source(area)
    tower_rows = read_tower_rows(area, osm)
    check_box_near_towers(area, tower_rows)
    buildings = obstacles = None
    if osm is not None:
        # what was left out is logged once, where it is read (bvlos.io.osm) and placed (bvlos.workflow.layers)
        if isinstance(src.buildings, Path):
            how = "bounding box (its header)" if osm.buildings.attrs.get("extent_from") == "header" else "node extent"
            warn_beyond_extent(grid, osm.buildings.attrs.get("extent"), src.buildings.name, how)
        bbox = grid.bbox_wgs84(BUILDING_MARGIN_M)
        buildings = _clip(osm.buildings, bbox)
        obstacles = _clip(osm.obstacles, bbox) if area.obstacles.osm_obstacles else None
    elif isinstance(src.buildings, Path):
        # only the features within the margin of the box are read (by the file's spatial index where it has one)
        bounds = _grown(grid.raster_bounds, vector_building_margin_m(area))
        buildings = read_vector(src.buildings, "buildings", bounds=bounds, bounds_crs=grid.crs)
        if "height" not in buildings and len(buildings):
            columns = ", ".join(str(c) for c in buildings.columns if c != buildings.geometry.name)
            raise InputError(f"{src.buildings}: buildings file has no 'height' column (metres); columns are {columns}")
    if buildings is not None and buildings.empty:
        warnings.warn(f"{src.buildings}: no building lies in the box; the obstacle layer is empty", DataWarning, 2)
    population = None
    if isinstance(src.population, Path):
        opts = area.population
        population = read_population(
            src.population, band=opts.band, column=opts.column, bounds=grid.raster_bounds, bounds_crs=grid.crs
        )
        if not _overlaps(population, area):
            raise InputError(
                f"{src.population}: the population source does not overlap the box "
                f"{[round(v, 5) for v in grid.bbox_wgs84()]} (WGS 84); check its extent and CRS"
            )
    return Inputs(
        tower_rows=tower_rows,
        buildings=buildings,
        obstacles=obstacles,
        zones=read_zone_sources(area),
        population=population,
        terrain=terrain,
    )
