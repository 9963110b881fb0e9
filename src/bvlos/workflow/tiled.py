"""The layers of a large box built tile by tile: ``bvlos layers --tile-cells N``.

[`build_layers_tiled`][bvlos.workflow.tiled.build_layers_tiled] reads the area's sources and its towers once, over the
box (vectors and the population raster: small), and returns a [`TiledLayers`][bvlos.workflow.tiled.TiledLayers] whose
[`tiles`][bvlos.workflow.tiled.TiledLayers.tiles] builds, one tile at a time, what
[`build_area_layers`][bvlos.workflow.area_plan.build_area_layers] builds for the box (layers, towers, cube-tower pairs,
coverage), on the tile's cells grown by a halo (``dataclasses.replace(area, grid=tiling.grid_of(i, j, halo))``). The
writer ([`bvlos.write_outputs`][bvlos.export.outputs.write_outputs]) crops the halo off, writes the tile's files and
drops the tile before the next is built: the memory is one tile's (plus the box's 2D ground layers the overview map is
drawn from, 13 bytes per ground cell).

**What a tile depends on beyond its cells**, and how each is kept equal to the box's layers there
([`layer_halo`][bvlos.workflow.tiled.layer_halo] is the halo):

- *Obstacles, zones, buildings*: rasterised per cell from the sources' geometries (footprints grown by the horizontal
  clearance, zones by ``zone_buffer_m``), so a sub-grid on the box's cell lattice gives the box's cells; the
  footprints are taken within the tile's grid plus the clearance and a cell. No halo.
- *Towers*: the box's towers (clustered, merged per cell and carrier once) within
  [`Area.tower_reach`][bvlos.config.area.Area.tower_reach] cells of the tile's grid, in the box's order, so a cube
  sees the towers it sees in the box. No halo. Under the physical models an antenna on a roof stands above the
  obstacle under the tower, which may lie outside the tile: the rooftop heights are taken once from the box's
  obstacle layer and given to every tile as the towers' own heights.
- *Rays to the towers* (``line_of_sight = "obstacles"``): a ray from a cube to a tower up to the tower reach away
  crosses the obstacles of the cells between: a halo of the tower reach. The statistical line-of-sight models
  (``itu_p1410``, ``al_hourani``, the paper's visibility square) read no obstacle: no halo.
- *Population*: cells of a count raster or of polygons are shared out over the grid cells they cover; with the
  dasymetric refinement (``[population] dasymetric``, or the OSM estimate) by the floor area of the whole source
  cell: a halo of the largest source cell. Without it, no halo.
- *Ground risk* (the paper's R): per cell. ``[risk]`` (sheltering radius, impact kernels, iGRC footprints) and
  ``[terrain]`` (footprint bases, the ground along the rays) are not tiled yet: refused with a one-line error.

Tests (``tests/test_tiled_layers.py``) check tiled == whole-box layers cell by cell for the paper preset and the
default physical model.
"""

from __future__ import annotations

import logging
import math
import time
from collections.abc import Iterator
from dataclasses import dataclass, field, replace
from pathlib import Path

import geopandas as gpd
import numpy as np
import shapely
from numpy.typing import NDArray

from bvlos.config.area import OSM, Area
from bvlos.errors import InputError
from bvlos.grid import Grid
from bvlos.ingest.towers import Towers
from bvlos.io.area import read_area
from bvlos.limits import read_memory_limit
from bvlos.osmtags import OBSTACLE_HEIGHTS
from bvlos.plan.cubetowers import CubeTowers
from bvlos.raster import Raster
from bvlos.tiling import Tiling, Window
from bvlos.workflow.area_plan import AreaLayers, Coverage, Progress
from bvlos.workflow.estimate import check_memory, estimate_memory
from bvlos.workflow.inputs import Inputs, read_inputs
from bvlos.workflow.layers import (
    build_layers,
    build_towers,
    building_heights_and_sources,
    obstacle_table,
    obstacle_tops,
)
from bvlos.workflow.missions import build_area_pairs, tower_antenna_heights
from bvlos.workflow.tile_pairs import tile_towers

log = logging.getLogger(__name__)


def _refuse(area: Area, what: str) -> None:
    raise InputError(
        f"{area.path}: {what} is not built tile by tile yet; build the layers of the whole box (no --tile-cells)"
    )


def check_tileable(area: Area) -> None:
    """Refuse (InputError, one line) an area whose layers are not built tile by tile yet: with ``[terrain]`` or
    ``[risk]`` (module docstring)."""
    if area.terrain is not None:
        _refuse(area, "an area with [terrain]")
    if area.risk is not None:
        _refuse(area, "an area with [risk]")
    if area.link.fit_s_curve or area.link.fit_itu:
        _refuse(area, "a link model fitted to the area's buildings ([link] fit_s_curve / fit_itu)")


def tile_reach(area: Area) -> int:
    """How many cells beyond a tile's grid its towers are taken from: the tower reach, and under a 3GPP scenario
    the interference range (the interferers of a cube); the box's towers are all within the tower reach of the box,
    so a tile's cubes see the box's towers and interferers."""
    reach = area.tower_reach
    physical = area.link.physical
    if area.link.model != "paper" and physical is not None and physical.scenario is not None:
        reach = max(reach, math.ceil(physical.interference_range_m / area.grid.cell_size) + 1)
    return int(reach)


def _largest_source_cell(population: Raster | gpd.GeoDataFrame | None, grid: Grid) -> float:
    """The largest side of a population source cell (a raster's pixel, a polygon's bounding box), metres in the
    grid's CRS (about: a raster in another CRS is measured by its pixel's corners)."""
    if population is None:
        return 0.0
    if isinstance(population, gpd.GeoDataFrame):
        if not len(population):
            return 0.0
        b = population.to_crs(grid.crs).geometry.bounds
        return float(np.max(np.maximum(b["maxx"] - b["minx"], b["maxy"] - b["miny"])))
    t = population.transform
    corners = shapely.box(t.c, t.f + t.e, t.c + t.a, t.f)
    box = gpd.GeoSeries([corners], crs=population.crs).to_crs(grid.crs).total_bounds
    return float(max(box[2] - box[0], box[3] - box[1]))


def layer_halo(area: Area, inputs: Inputs) -> int:
    """The halo (cells on every side of a tile) with which a tile's cropped layers equal the box's
    (module docstring): the largest of 0, the tower reach under ``line_of_sight = "obstacles"``, and the largest
    population source cell (plus one) with the dasymetric refinement."""
    halo = 0
    physical = area.link.physical
    if area.link.model != "paper" and physical is not None and physical.line_of_sight == "obstacles":
        halo = max(halo, area.tower_reach)
    if area.population.dasymetric or area.sources.population == OSM:
        halo = max(halo, math.ceil(_largest_source_cell(inputs.population, area.grid) / area.grid.cell_size) + 1)
    return int(halo)


def _clip_rows(frame: gpd.GeoDataFrame, grid: Grid, margin_m: float) -> NDArray[np.int64]:
    """The positions of the rows of ``frame`` whose geometry meets the grid's box grown by ``margin_m``, sorted."""
    if not len(frame):
        return np.zeros(0, np.int64)
    xmin, ymin, xmax, ymax = grid.raster_bounds
    box = shapely.box(xmin - margin_m, ymin - margin_m, xmax + margin_m, ymax + margin_m)
    if frame.crs is not None:
        box = gpd.GeoSeries([box], crs=grid.crs).to_crs(frame.crs).iloc[0]
    return np.sort(np.asarray(frame.sindex.query(box, predicate="intersects"), dtype=np.int64))


def _clip_frame(frame: gpd.GeoDataFrame | None, grid: Grid, margin_m: float) -> gpd.GeoDataFrame | None:
    """The rows of ``frame`` whose geometry meets the grid's box grown by ``margin_m``, in their order."""
    if frame is None or not len(frame):
        return frame
    return frame.iloc[_clip_rows(frame, grid, margin_m)]


def _tile_margin(area: Area, grid: Grid) -> float:
    """How far beyond a tile's grid its footprints are taken: the horizontal clearance and two cells, metres."""
    return area.flight.horizontal_clearance_m + 2 * grid.cell_size


def box_obstacle_rows(area: Area, inputs: Inputs, grid: Grid) -> NDArray[np.int64]:
    """The row of the box's obstacle table ([`obstacle_table`][bvlos.workflow.layers.obstacle_table] of ``inputs``,
    the box's sources) of each row of the obstacle table of the tile on ``grid``
    ([`tile_inputs`][bvlos.workflow.tiled.tile_inputs]): its buildings, then its other obstacles of a kind the
    preset places, each in the box's order. A tile's obstacles so keep the box's numbers (``obstacle #12``)."""
    margin = _tile_margin(area, grid)
    parts, offset = [], 0
    buildings = inputs.buildings
    if buildings is not None and len(buildings):
        parts.append(_clip_rows(buildings, grid, margin))
        offset = len(buildings)
    other = inputs.obstacles
    if other is not None and len(other):
        placed = np.ones(len(other), bool)
        if not area.flight.world_obstacles:
            placed = other["kind"].isin(list(OBSTACLE_HEIGHTS)).to_numpy()
        rank = np.cumsum(placed) - 1
        rows = _clip_rows(other, grid, margin)
        parts.append(offset + rank[rows[placed[rows]]])
    return np.concatenate(parts) if parts else np.zeros(0, np.int64)


def tile_inputs(area: Area, inputs: Inputs, grid: Grid) -> Inputs:
    """The sources a tile's layers read: the buildings, obstacles and population polygons that meet its grid (grown
    by the horizontal clearance and two cells), the rest as read."""
    margin = _tile_margin(area, grid)
    population = inputs.population
    if isinstance(population, gpd.GeoDataFrame):
        population = _clip_frame(population, grid, margin)
    return replace(
        inputs,
        buildings=_clip_frame(inputs.buildings, grid, margin),
        obstacles=_clip_frame(inputs.obstacles, grid, margin),
        population=population,
    )


def rooftop_towers(area: Area, inputs: Inputs, towers: Towers) -> Towers:
    """``towers`` with the antenna height of each tower in its table's ``height_m`` (the box's rooftop rule,
    [`antenna_heights`][bvlos.model.viewshed.antenna_heights] over the box's obstacle layer, where the sources give
    none), under the physical models; as they are under the paper preset."""
    settings = area.link
    if settings.model == "paper" or settings.physical is None or not len(towers):
        return towers
    out = towers.table.copy()
    out["height_m"] = tower_antenna_heights(area, obstacle_tops(area, inputs), towers)
    return replace(towers, table=out)


def no_pairs(area: Area, grid: Grid) -> CubeTowers:
    """The pairs of a grid no tower reaches: none (the fields the area's link model has, empty)."""
    h, m, n = grid.shape3d
    physical = area.link.model != "paper" and area.link.physical is not None
    scenario = physical and getattr(area.link.physical, "scenario", None) is not None
    empty32 = np.zeros(0, np.float32)
    return CubeTowers(
        shape3d=grid.shape3d, indptr=np.zeros(h * m * n + 1, np.int64), tower=np.zeros(0, np.int32),
        link=np.zeros(0), handover_success=np.zeros(0), sinr_db=empty32 if scenario else None,
        power_dbm=empty32 if physical else None,
    )  # fmt: skip


@dataclass(frozen=True)
class LayerTile:
    """One tile's layers, built on its cells grown by the halo.

    Attributes
    ----------
    i, j
        the tile ([`Tiling`][bvlos.tiling.Tiling]).
    cells
        the tile's cells in the box.
    window
        the cells its layers were built on (``cells`` grown by the halo, clipped to the box).
    part
        the layers, towers, pairs and coverage on ``window``'s grid.
    """

    i: int
    j: int
    cells: Window
    window: Window
    part: AreaLayers

    def crop(self, values: NDArray[np.generic]) -> NDArray[np.generic]:
        """The tile's cells of a (…, rows, columns) array of ``window``."""
        r, c = self.cells.within(self.window)
        return values[..., r, c]


@dataclass(frozen=True)
class TiledLayers:
    """The layers of a box, to be built tile by tile ([`tiles`][bvlos.workflow.tiled.TiledLayers.tiles]); what
    [`build_layers_tiled`][bvlos.workflow.tiled.build_layers_tiled] returns and
    [`bvlos.write_outputs`][bvlos.export.outputs.write_outputs] writes.

    Attributes
    ----------
    area
        the area (its grid the box).
    inputs
        the sources as read over the box.
    towers
        the towers serving the box.
    tiling
        the tiles.
    halo
        cells each tile is grown by ([`layer_halo`][bvlos.workflow.tiled.layer_halo]).
    pair_towers
        ``towers`` with the box's antenna heights ([`rooftop_towers`][bvlos.workflow.tiled.rooftop_towers]).
    timings
        seconds of ``read`` and ``towers``; [`tiles`][bvlos.workflow.tiled.TiledLayers.tiles] adds ``layers`` and
        ``pairs`` as it goes.
    """

    area: Area
    inputs: Inputs
    towers: Towers
    tiling: Tiling
    halo: int
    pair_towers: Towers
    timings: dict[str, float] = field(default_factory=dict, compare=False)
    cache_hits: dict[str, bool] = field(default_factory=dict, compare=False)

    @property
    def grid(self) -> Grid:
        return self.area.grid

    def obstacle_table(self) -> gpd.GeoDataFrame:
        """The box's obstacles ([`obstacle_table`][bvlos.workflow.layers.obstacle_table]: buildings and other
        obstacles with their heights), for ``obstacles.geojson``."""
        heights = sources = None
        buildings = self.inputs.buildings
        if buildings is not None and len(buildings):
            heights, sources = building_heights_and_sources(buildings)
        return obstacle_table(self.inputs, self.grid, heights, sources, self.area.flight)

    def build_tile(self, i: int, j: int) -> LayerTile:
        """Tile (i, j)'s layers, towers, pairs and coverage on its cells grown by the halo."""
        win = self.tiling.cells(i, j, self.halo)
        grid = self.tiling.window(win)
        area = replace(self.area, grid=grid, missions=())
        inputs = tile_inputs(area, self.inputs, grid)
        t0 = time.perf_counter()
        layers = build_layers(area, inputs)
        t1 = time.perf_counter()
        towers = tile_towers(self.pair_towers, win, tile_reach(self.area))
        pairs = build_area_pairs(area, layers, towers) if len(towers) else no_pairs(area, grid)
        t2 = time.perf_counter()
        self.timings["layers"] = self.timings.get("layers", 0.0) + t1 - t0
        self.timings["pairs"] = self.timings.get("pairs", 0.0) + t2 - t1
        part = AreaLayers(area=area, inputs=inputs, layers=layers, towers=towers, cube_towers=pairs,
                          coverage=Coverage(*pairs.best_links()))  # fmt: skip
        return LayerTile(i=i, j=j, cells=self.tiling.cells(i, j), window=win, part=part)

    def tiles(self, progress: Progress | None = None) -> Iterator[LayerTile]:
        """Every tile's layers, row by row, each built when asked for (drop it before asking for the next:
        [`build_tile`][bvlos.workflow.tiled.TiledLayers.build_tile]); ``progress("tiles", done, total)`` after each."""
        total = self.tiling.shape[0] * self.tiling.shape[1]
        if progress is not None:
            progress("tiles", 0, total)
        for done, (i, j) in enumerate(self.tiling.tiles(), start=1):
            yield self.build_tile(i, j)
            if progress is not None:
                progress("tiles", done, total)


def build_layers_tiled(
    area: Area | str | Path,
    tile_cells: int,
    halo_cells: int | None = None,
    *,
    progress: Progress | None = None,
    max_memory_bytes: int | None = None,
) -> TiledLayers:
    """The layers of an area to be built tile by tile (module docstring): the sources and the towers read now, the
    tiles built as [`TiledLayers.tiles`][bvlos.workflow.tiled.TiledLayers.tiles] is iterated.

    Parameters
    ----------
    area
        an [`Area`][bvlos.config.area.Area], or the path of an area file (TOML).
    tile_cells
        the side of a tile, ground cells (≥ 1).
    halo_cells
        cells each tile is grown by; None: [`layer_halo`][bvlos.workflow.tiled.layer_halo], with which the tiles
        equal the box's layers.
    progress
        ``progress(stage, done, total)`` for ``read`` and ``towers`` (and ``tiles`` as they are built).
    max_memory_bytes
        refuse a tile (with its halo) whose estimated memory exceeds this; None: the memory available.

    Raises
    ------
    InputError
        a bad area file or source, an area with ``[terrain]`` or ``[risk]``, ``tile_cells`` below 1, or a tile
        larger than the memory limit.
    """
    if not isinstance(area, Area):
        area = read_area(area)
    if int(tile_cells) != tile_cells or tile_cells < 1:
        raise InputError(f"--tile-cells {tile_cells!r}: a tile is a whole number of cells, at least 1")
    check_tileable(area)
    tiling = Tiling(area.grid, int(tile_cells))
    timings: dict[str, float] = {}
    t0 = time.perf_counter()
    if progress is not None:
        progress("read", 0, 1)
    with read_memory_limit(max_memory_bytes):
        inputs = read_inputs(area)
    timings["read"] = time.perf_counter() - t0
    if progress is not None:
        progress("read", 1, 1)
        progress("towers", 0, 1)
    t0 = time.perf_counter()
    towers = build_towers(area, inputs)
    pair_towers = rooftop_towers(area, inputs, towers)
    timings["towers"] = time.perf_counter() - t0
    if progress is not None:
        progress("towers", 1, 1)
    halo = layer_halo(area, inputs) if halo_cells is None else int(halo_cells)
    if halo < 0:
        raise InputError(f"halo_cells = {halo_cells!r}: a halo is 0 or more cells")
    biggest = tiling.window(tiling.cells(0, 0, halo))
    check_memory(area, estimate_memory(replace(area, grid=biggest, missions=())), max_memory_bytes, "grid")
    rows, cols = tiling.shape
    log.info("layers of %s in %d × %d tiles of %d cells, halo %d cells", area.name, rows, cols, tiling.size, halo)
    return TiledLayers(area=area, inputs=inputs, towers=towers, tiling=tiling, halo=halo, pair_towers=pair_towers,
                       timings=timings)  # fmt: skip
