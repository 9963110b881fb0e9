"""Features bucketed into the tiles of a region: which rows of a table each tile's layers need.

A region's obstacle table (buildings and obstacles, from one pass over an OSM file or a bounded read of a vector
file) is read once; a tile's layers are then built from the rows of its bucket alone, not from the whole table.
[`bucket_features`][bvlos.ingest.buckets.bucket_features] queries one spatial index (shapely's ``STRtree``) with every
tile's rectangle at once: a row is in the bucket of each tile whose rectangle (its cells grown by ``halo`` cells and
by ``margin_m`` metres, closed) its geometry intersects. A footprint across a tile edge is so in both tiles' buckets,
and a footprint within ``margin_m`` of a tile is in its bucket, so that with ``margin_m`` at least the buffer applied
before rasterising (``[flight] horizontal_clearance_m``) a tile's obstacle layer rasterised from its bucket is the
window of the box's layer ([`bvlos.tiling`][bvlos.tiling]: the tile's grid shares the box's cell lattice). Over
terrain the bases of footprints depend on the cells they touch
([`footprint_bases`][bvlos.workflow.layers.footprint_bases]): a footprint reaching beyond a tile's grid needs its base
from the box (or a halo that holds it).
"""

from __future__ import annotations

from dataclasses import dataclass

import geopandas as gpd
import numpy as np
import shapely
from numpy.typing import NDArray

from bvlos.tiling import Tiling


@dataclass(frozen=True)
class TileBuckets:
    """The rows of a table in each tile's bucket (compressed: tile ``t = i · columns + j`` holds
    ``index[indptr[t]:indptr[t + 1]]``, ascending).

    Attributes
    ----------
    tiling
        the tiles.
    halo, margin_m
        what each tile's rectangle was grown by: cells, then metres.
    indptr
        int64 (tiles + 1,): the start of each tile's rows in ``index``.
    index
        int64 (k,): row positions (``iloc``) of the table, tile by tile.
    """

    tiling: Tiling
    halo: int
    margin_m: float
    indptr: NDArray[np.int64]
    index: NDArray[np.int64]

    def rows(self, i: int, j: int) -> NDArray[np.int64]:
        """int64: the row positions of tile (i, j)'s bucket, ascending."""
        rows, cols = self.tiling.shape
        if not (0 <= i < rows and 0 <= j < cols):
            raise ValueError(f"tile ({i}, {j}) is outside the {rows} × {cols} tiles of the box")
        t = i * cols + j
        return self.index[self.indptr[t] : self.indptr[t + 1]]

    def sizes(self) -> NDArray[np.int64]:
        """int64 (tile rows, tile columns): the rows in each bucket."""
        return np.diff(self.indptr).reshape(self.tiling.shape)


def tile_rectangles(tiling: Tiling, halo: int = 0, margin_m: float = 0.0) -> NDArray[np.object_]:
    """The rectangle of every tile (row by row), in the grid's CRS: its cells grown by ``halo`` cells (clipped to the
    box), then by ``margin_m`` metres on every side."""
    boxes = []
    for i, j in tiling.tiles():
        xmin, ymin, xmax, ymax = tiling.grid_of(i, j, halo).raster_bounds
        boxes.append((xmin - margin_m, ymin - margin_m, xmax + margin_m, ymax + margin_m))
    b = np.asarray(boxes, dtype=float).reshape(-1, 4)
    return shapely.box(b[:, 0], b[:, 1], b[:, 2], b[:, 3])


def bucket_features(table: gpd.GeoDataFrame, tiling: Tiling, *, halo: int = 0, margin_m: float = 0.0) -> TileBuckets:
    """Bucket the rows of ``table`` into the tiles of ``tiling`` (module docstring).

    Parameters
    ----------
    table
        features with a CRS (reprojected to the grid's when it differs); rows without a geometry (None or empty)
        are in no bucket.
    tiling
        the tiles of the box.
    halo
        cells each tile is grown by (clipped to the box), as its layers are built.
    margin_m
        metres each tile's rectangle is grown by beyond that: at least the buffer the footprints get before they are
        rasterised.

    Returns
    -------
    TileBuckets
        every tile's rows.
    """
    if margin_m < 0 or halo < 0:
        raise ValueError(f"halo ({halo}) and margin_m ({margin_m}) must be ≥ 0")
    grid = tiling.grid
    if len(table) and table.crs is not None and table.crs != grid.crs:
        table = table.to_crs(grid.crs)
    n_tiles = int(np.prod(tiling.shape))
    geoms = np.asarray(table.geometry.to_numpy(), dtype=object) if len(table) else np.zeros(0, dtype=object)
    tree = shapely.STRtree(geoms)
    tile, row = tree.query(tile_rectangles(tiling, halo, margin_m), predicate="intersects")
    order = np.lexsort((row, tile))
    tile, row = tile[order].astype(np.int64), row[order].astype(np.int64)
    indptr = np.zeros(n_tiles + 1, dtype=np.int64)
    np.cumsum(np.bincount(tile, minlength=n_tiles), out=indptr[1:])
    return TileBuckets(tiling=tiling, halo=int(halo), margin_m=float(margin_m), indptr=indptr, index=row)
