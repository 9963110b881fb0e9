"""The terrain of an area: its ``[terrain]`` DEMs read over the box and turned into the ground under each cell.

[`read_terrain`][bvlos.workflow.terrain.read_terrain] puts the area's geoid grids on PROJ's data path, reads each
DEM over the box (plus a margin of two cells, so the quads at the box's edge are whole) and mosaics them in the
area file's order with [`bvlos.ingest.terrain.terrain_on_grid`][bvlos.ingest.terrain.terrain_on_grid]. Without
``[terrain]`` the ground is flat, as the paper's model has it, and the result is None.
"""

from __future__ import annotations

from pathlib import Path

from bvlos.config.area import Area
from bvlos.datums import use_geoid_grids
from bvlos.ingest.terrain import Terrain, terrain_on_grid
from bvlos.io.area import read_area
from bvlos.io.terrain import read_dem

#: How far beyond the box the DEMs are read at most, metres: the towers that serve the box stand there.
TOWER_MARGIN_M = 10_000.0


def read_terrain(area: Area | str | Path, *, margin_m: float = 0.0) -> Terrain | None:
    """The [`Terrain`][bvlos.ingest.terrain.Terrain] under ``area``'s grid (an [`Area`][bvlos.config.area.Area] or
    the path of an area file), or None when it has no ``[terrain]``. ``margin_m``: also read the DEMs this far
    beyond the box (what [`Terrain.ground_at`][bvlos.ingest.terrain.Terrain.ground_at] can sample), clipped to the
    files.

    Raises [`InputError`][bvlos.errors.InputError] (one line naming the file) for a DEM that cannot be read, a
    geoid grid that is missing or does not cover the box, and a box the DEMs leave uncovered or on voids.
    """
    if not isinstance(area, Area):
        area = read_area(area)
    settings = area.terrain
    if settings is None:
        return None
    if settings.geoid_grids is not None:
        use_geoid_grids(settings.geoid_grids)
    window = area.grid.bbox_wgs84(2 * area.grid.cell_size + margin_m)
    dems = [read_dem(dem.path, crs=dem.crs, window_lonlat=window) for dem in settings.dems]
    return terrain_on_grid(area.grid, dems, [dem.datum for dem in settings.dems])
