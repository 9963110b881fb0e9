"""The ground under the grid: per ground cell the highest and the lowest terrain, in metres AMSL (EGM96).

A DEM gives heights at its nodes (the pixel centres, [`bvlos.io.terrain.Dem`][bvlos.io.terrain.Dem]);
between nodes the ground is taken as any surface within the heights of the four nodes around it (bilinear
interpolation is one). So the highest ground a cell can stand on is the highest node of every DEM quad (four
neighbouring nodes) the cell touches, and the lowest the lowest of them: both conservative at the DEM's
resolution, whatever the cell size. Clearances, minimum altitudes and obstacle bases use ``high``; limits above
ground (``ceiling_m``, zone ceilings in AGL) use ``low``.

Touched quads are found by sampling each cell (its corners, edges and inside, in the grid's CRS) at a spacing of
at most half a DEM node spacing, and locating each sample in the DEM's CRS; for cells much smaller than the
nodes the corners alone decide. DEMs are taken in the order given: a sample is read from the first DEM whose
quad under it lies inside the file and has no void, so later DEMs fill what earlier ones leave. Heights are
converted to EGM96 ([`bvlos.datums.convert_heights`][bvlos.datums.convert_heights]) node by node, before the
maximum and minimum. Cost: one datum conversion per DEM node read, and ``k²`` samples per cell, ``k`` = 2ℓ over
the node spacing, at least 3; memory per chunk of rows.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Protocol

import numpy as np
from affine import Affine
from numpy.typing import ArrayLike, NDArray
from pyproj import CRS, Transformer

from bvlos.datums import AMSL_DATUM, convert_heights
from bvlos.errors import InputError
from bvlos.grid import Grid

#: Samples handled at once (bounds the memory of a chunk of rows: about 100 bytes per sample).
_CHUNK_SAMPLES = 1 << 22
_WGS84 = CRS.from_epsg(4326)


class Dem(Protocol):
    """A DEM as read ([`bvlos.io.terrain.Dem`][bvlos.io.terrain.Dem] is one): heights (rows, cols) in the file's
    datum, NaN at voids, on the pixels of ``transform`` (corners) in ``crs``, pixel size ``resolution``."""

    @property
    def path(self) -> Path: ...
    @property
    def heights(self) -> NDArray[np.float64]: ...
    @property
    def transform(self) -> Affine: ...
    @property
    def crs(self) -> CRS: ...
    @property
    def resolution(self) -> tuple[float, float]: ...
    @property
    def bounds(self) -> tuple[float, float, float, float]: ...


@dataclass(frozen=True)
class Terrain:
    """The ground as the planner uses it.

    Attributes
    ----------
    high, low
        float64 (m, n): the highest and lowest terrain under each ground cell, metres above the EGM96 geoid
        (AMSL in every bvlos output), row 0 the north row of the grid.
    sources
        The DEM files, in the order they were mosaicked.
    datums
        The vertical datum each DEM was read in.
    """

    high: NDArray[np.float64]
    low: NDArray[np.float64]
    sources: tuple[str, ...]
    datums: tuple[str, ...]
    surfaces: tuple[DemSurface, ...] = ()

    @property
    def resolution_m(self) -> float:
        """The finest node spacing of the DEMs, metres on the ground (inf without surfaces)."""
        return min((s.spacing_m for s in self.surfaces), default=math.inf)

    def ground_at(self, x: ArrayLike, y: ArrayLike, crs: CRS | str) -> NDArray[np.float64]:
        """The DEM surface at points ``x, y`` (in ``crs``), metres AMSL (EGM96): bilinear between the four nodes
        around each point, from the first DEM (in mosaic order) that has them; NaN where none has."""
        x = np.asarray(x, dtype=float)
        y = np.asarray(y, dtype=float)
        out = np.full(np.broadcast_shapes(x.shape, y.shape), np.nan)
        x, y = np.broadcast_to(x, out.shape), np.broadcast_to(y, out.shape)
        for surface in self.surfaces:
            todo = np.isnan(out)
            if not todo.any():
                break
            out[todo] = surface.sample(x[todo], y[todo], crs)
        return out


@dataclass(frozen=True)
class DemSurface:
    """One DEM's nodes in EGM96 over the part read (the box, plus the margin asked for), for sampling.

    Attributes
    ----------
    amsl
        float64 (rows, cols): node heights, metres AMSL (EGM96), NaN at voids.
    transform
        the DEM's transform (pixel corners; nodes at the pixel centres).
    crs_wkt
        the DEM's horizontal CRS.
    spacing_m
        the smaller node spacing, metres on the ground.
    """

    amsl: NDArray[np.float64]
    transform: Affine
    crs_wkt: str
    spacing_m: float

    def sample(self, x: NDArray[np.float64], y: NDArray[np.float64], crs: CRS | str) -> NDArray[np.float64]:
        """Bilinear heights at points ``x, y`` in ``crs``, NaN outside the nodes or next to a void."""
        dx, dy = Transformer.from_crs(CRS.from_user_input(crs), CRS.from_wkt(self.crs_wkt), always_xy=True).transform(
            x, y
        )
        u, v = ~self.transform * (np.asarray(dx, dtype=float), np.asarray(dy, dtype=float))
        u, v = np.asarray(u) - 0.5, np.asarray(v) - 0.5  # node coordinates
        c0, r0 = np.floor(u), np.floor(v)
        rows, cols = self.amsl.shape
        inside = (c0 >= 0) & (r0 >= 0) & (c0 + 1 < cols) & (r0 + 1 < rows)
        out = np.full(u.shape, np.nan)
        ci, ri = c0[inside].astype(np.intp), r0[inside].astype(np.intp)
        fu, fv = u[inside] - ci, v[inside] - ri
        a = self.amsl
        top = a[ri, ci] * (1 - fu) + a[ri, ci + 1] * fu
        bottom = a[ri + 1, ci] * (1 - fu) + a[ri + 1, ci + 1] * fu
        out[inside] = top * (1 - fv) + bottom * fv
        return out


@dataclass(frozen=True)
class _Nodes:
    """One DEM's node heights in EGM96 and the map from the grid's CRS to its fractional node coordinates."""

    dem: Dem
    amsl: NDArray[np.float64]  # (rows, cols), NaN at voids
    to_dem: Transformer  # grid CRS -> DEM CRS
    spacing_m: float  # the smaller node spacing, metres on the ground


def _node_spacing_m(dem: Dem) -> float:
    """The smaller of the DEM's two node spacings, in metres on the ground (at the DEM's centre for degrees)."""
    rx, ry = dem.resolution
    if dem.crs.is_geographic:
        lat = math.radians((dem.bounds[1] + dem.bounds[3]) / 2)
        return min(rx * 111_320.0 * math.cos(lat), ry * 110_574.0)
    return min(rx, ry)


def _nodes(dem: Dem, datum: str, grid: Grid) -> _Nodes:
    rows, cols = dem.heights.shape
    c, r = np.meshgrid(np.arange(cols) + 0.5, np.arange(rows) + 0.5)
    x, y = dem.transform * (c, r)
    lon, lat = Transformer.from_crs(dem.crs, _WGS84, always_xy=True).transform(x, y)
    valid = np.isfinite(dem.heights)
    amsl = np.full(dem.heights.shape, np.nan)
    if datum == AMSL_DATUM:  # exact: no round trip through the ellipsoid
        amsl[valid] = dem.heights[valid]
    elif valid.any():
        amsl[valid] = convert_heights(dem.heights[valid], lon[valid], lat[valid], datum, AMSL_DATUM)
    to_dem = Transformer.from_crs(grid.crs, dem.crs, always_xy=True)
    return _Nodes(dem, amsl, to_dem, _node_spacing_m(dem))


def _samples_per_side(cell_size: float, spacing_m: float) -> int:
    """k: samples along a cell side, at most half a node spacing apart, corners included."""
    return max(3, math.ceil(2.0 * cell_size / spacing_m) + 1)


def _quad_extremes(
    nodes: _Nodes, x: NDArray[np.float64], y: NDArray[np.float64]
) -> tuple[NDArray[np.float64], NDArray[np.float64], NDArray[np.bool_]]:
    """(highest, lowest) node of the DEM quad under each sample (grid CRS), NaN where outside the file or on a
    void, and whether the quad lies inside the file."""
    dx, dy = nodes.to_dem.transform(x, y)
    u, v = ~nodes.dem.transform * (dx, dy)
    c0 = np.floor(np.asarray(u) - 0.5)
    r0 = np.floor(np.asarray(v) - 0.5)
    rows, cols = nodes.amsl.shape
    inside = (c0 >= 0) & (r0 >= 0) & (c0 + 1 < cols) & (r0 + 1 < rows)
    hi = np.full(x.shape, np.nan)
    lo = np.full(x.shape, np.nan)
    ci, ri = c0[inside].astype(np.intp), r0[inside].astype(np.intp)
    corners = np.stack([nodes.amsl[ri, ci], nodes.amsl[ri, ci + 1], nodes.amsl[ri + 1, ci], nodes.amsl[ri + 1, ci + 1]])
    hi[inside] = corners.max(axis=0)  # NaN when any corner is a void
    lo[inside] = corners.min(axis=0)
    return hi, lo, inside


def terrain_on_grid(grid: Grid, dems: Sequence[Dem], datums: Sequence[str]) -> Terrain:
    """The [`Terrain`][bvlos.ingest.terrain.Terrain] of ``grid`` from DEMs (mosaicked in order) in their datums.

    Raises [`InputError`][bvlos.errors.InputError] naming the files when the DEMs leave part of the box
    uncovered or a void under it: bvlos never falls back to flat ground or fills terrain.
    """
    if not dems or len(dems) != len(datums):
        raise InputError("terrain: give one vertical datum per DEM file, and at least one DEM")
    all_nodes = [_nodes(dem, datum, grid) for dem, datum in zip(dems, datums, strict=True)]
    m, n = grid.shape
    k = max(_samples_per_side(grid.cell_size, nodes.spacing_m) for nodes in all_nodes)
    offsets = np.linspace(0.0, grid.cell_size, k)
    ox, oy = (a.ravel() for a in np.meshgrid(offsets, offsets))
    high = np.full((m, n), -np.inf)
    low = np.full((m, n), np.inf)
    missing = np.zeros((m, n), dtype=bool)
    void = np.zeros((m, n), dtype=bool)
    xmin, _, _, ymax = grid.bounds
    rows_per_chunk = max(1, _CHUNK_SAMPLES // (n * k * k))
    for r0 in range(0, m, rows_per_chunk):
        rows = np.arange(r0, min(m, r0 + rows_per_chunk))
        cx = xmin + np.arange(n) * grid.cell_size  # west edge of each column
        cy = ymax - (rows + 1) * grid.cell_size  # south edge of each row
        x = cx[None, :, None] + ox[None, None, :]
        y = cy[:, None, None] + oy[None, None, :]
        x, y = np.broadcast_arrays(x, y)
        hi = np.full(x.shape, np.nan)
        lo = np.full(x.shape, np.nan)
        seen_void = np.zeros(x.shape, dtype=bool)
        for nodes in all_nodes:
            todo = np.isnan(hi)
            if not todo.any():
                break
            h, low_, inside = _quad_extremes(nodes, x[todo], y[todo])
            seen_void[todo] |= np.isnan(h) & inside
            hi[todo], lo[todo] = h, low_
        bad = np.isnan(hi)
        void[rows] = (bad & seen_void).any(axis=2)
        missing[rows] = (bad & ~seen_void).any(axis=2)
        high[rows] = np.where(bad, -np.inf, hi).max(axis=2)
        low[rows] = np.where(bad, np.inf, lo).min(axis=2)
    _check_covered(grid, dems, missing, void)
    surfaces = tuple(
        DemSurface(nodes.amsl, nodes.dem.transform, nodes.dem.crs.to_wkt(), nodes.spacing_m) for nodes in all_nodes
    )
    return Terrain(high, low, tuple(str(d.path) for d in dems), tuple(datums), surfaces)


def _check_covered(grid: Grid, dems: Sequence[Dem], missing: NDArray, void: NDArray) -> None:
    files = ", ".join(str(d.path) for d in dems)
    for mask, what, fix in (
        (missing, "are not covered by", "add a DEM that covers the box, or shrink the box"),
        (void, "stand on voids of", "use a DEM without voids there (bvlos does not fill terrain)"),
    ):
        if mask.any():
            row, col = (int(i[0]) for i in np.nonzero(mask))
            lon, lat = grid.to_lonlat(*grid.centre_of(col, row))
            raise InputError(
                f"terrain: {int(mask.sum())} of the box's {mask.size} ground cells {what} {files} "
                f"(the first at lon {float(lon):.5f}, lat {float(lat):.5f}); {fix}"
            )
