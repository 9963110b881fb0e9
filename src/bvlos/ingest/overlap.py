"""Exact area of overlap of source pixels / polygons with grid cells, in the grid's CRS.

The population layer ([`bvlos.ingest.population`][bvlos.ingest.population]) spreads each source item's residents over
the cells in proportion to these areas. The result of every function here is an
[`Overlaps`][bvlos.ingest.overlap.Overlaps]: parallel arrays, one row per (ground cell, item) pair with a positive
overlap, the cell as the flat index ``y·n + x`` of the (m, n) ground grid and the area in m².

- Raster pixels ([`raster_items`][bvlos.ingest.overlap.raster_items]): a cell whose four corners fall in the same pixel
  takes ``ℓ²`` of it; every other cell is clipped exactly against the quadrilaterals of the pixels it touches (their
  corners transformed with pyproj, edges straight between them) by [`clip_area`][bvlos.ingest.overlap.clip_area]
  (vectorised Sutherland-Hodgman, numpy).
- Polygons ([`polygon_overlaps`][bvlos.ingest.overlap.polygon_overlaps]): a cell no polygon boundary passes within one
  cell of takes ``ℓ²`` of the polygon at its centre; the others are intersected exactly with shapely, via an STRtree.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import TypeVar

import numpy as np
import shapely
from numpy.typing import NDArray
from pyproj import CRS, Transformer
from rasterio.features import MergeAlg, rasterize
from rasterio.transform import Affine
from scipy.ndimage import binary_dilation

from bvlos.geometry import geojson_shapes
from bvlos.grid import Grid


@dataclass(frozen=True)
class Overlaps:
    """Intersections of source items with ground cells: parallel arrays, one row per (cell, item)."""

    cell: NDArray[np.int64]  # flat cell index y·n + x
    item: NDArray[np.int64]  # index of the source item
    area: NDArray[np.float64]  # m² in the grid's CRS


def _cell_boxes(grid: Grid, cells: NDArray[np.int64]) -> NDArray[np.object_]:
    n, ell = grid.width, grid.cell_size
    x0 = grid.bounds[0] + (cells % n) * ell
    y1 = grid.bounds[3] - (cells // n) * ell
    return shapely.box(x0, y1 - ell, x0 + ell, y1)


def _mixed_overlaps(grid: Grid, cells: NDArray[np.int64], geoms: NDArray[np.object_]) -> Overlaps:
    """Exact intersection areas of the cells ``cells`` with the polygons ``geoms`` (grid CRS)."""
    if cells.size == 0 or geoms.size == 0:
        empty = np.zeros(0, np.int64)
        return Overlaps(empty, empty, np.zeros(0))
    boxes = _cell_boxes(grid, cells)
    i, j = shapely.STRtree(geoms).query(boxes, predicate="intersects")
    area = shapely.area(shapely.intersection(boxes[i], geoms[j]))
    keep = area > 0
    return Overlaps(cells[i[keep]], j[keep].astype(np.int64), area[keep])


def sum_by(index: NDArray[np.int64], weights: NDArray[np.float64], size: int) -> NDArray[np.float64]:
    """``out[i] = Σ weights[index == i]``, float64 (size,)."""
    return np.bincount(index, weights=weights, minlength=size).astype(np.float64, copy=False)


def only_overlapping(geoms: NDArray[np.object_], keep: NDArray[np.bool_]) -> NDArray[np.object_]:
    """``geoms`` with None where not ``keep``."""
    out = np.full(geoms.size, None, dtype=object)
    out[keep] = geoms[keep]
    return out


def _concat(*parts: Overlaps) -> Overlaps:
    return Overlaps(
        np.concatenate([p.cell for p in parts]),
        np.concatenate([p.item for p in parts]),
        np.concatenate([p.area for p in parts]),
    )


def valid_counts(values: NDArray[np.floating], nodata: float | None) -> NDArray[np.bool_]:
    valid = np.isfinite(values) & (values >= 0)
    if nodata is not None and np.isfinite(nodata):
        valid &= values != nodata
    return valid


def select_overlaps(ov: Overlaps, keep: NDArray[np.bool_]) -> Overlaps:
    return Overlaps(ov.cell[keep], ov.item[keep], ov.area[keep])


# ---------------------------------------------------------------------------------------- rasters
#: Pairs clipped at once by `clip_area` (memory: about 2 kB per pair).
CHUNK = 200_000
#: Slack, in pixels, when finding the pixels a cell may touch (a corner this close to a pixel edge
#: makes the cell be intersected exactly with both pixels).
_EPS = 1e-6


def clip_area(
    px: NDArray[np.floating],
    py: NDArray[np.floating],
    xmin: NDArray[np.floating],
    ymin: NDArray[np.floating],
    xmax: NDArray[np.floating],
    ymax: NDArray[np.floating],
) -> NDArray[np.float64]:
    """Areas of polygons clipped by axis-aligned rectangles, one rectangle per polygon.

    Parameters
    ----------
    px, py
        float, shape (N, K): the K vertices of each polygon, in order (either orientation, not
        closed). Any simple polygon works; the rectangle is convex, which Sutherland-Hodgman needs.
    xmin, ymin, xmax, ymax
        float, shape (N,): the rectangles.

    Returns
    -------
    area
        float64, shape (N,), in the squared unit of the coordinates.

    Notes
    -----
    Vectorised Sutherland-Hodgman: four half-plane clips of fixed-width vertex arrays (short rows
    padded by repeating their last vertex), then the shoelace formula. Memory O(N·(K+4)).
    """
    # coordinates relative to each rectangle's corner: the shoelace on raw UTM coordinates
    # (x·y ≈ 10¹²) would lose about 10⁻³ m² to cancellation
    x0, y0 = np.asarray(xmin, dtype=np.float64)[:, None], np.asarray(ymin, dtype=np.float64)[:, None]
    x, y = np.asarray(px, dtype=np.float64) - x0, np.asarray(py, dtype=np.float64) - y0
    n = x.shape[0]
    zero = np.zeros((n, 1))
    for use_x, bound, above in (
        (True, zero, True),
        (True, np.asarray(xmax, dtype=np.float64)[:, None] - x0, False),
        (False, zero, True),
        (False, np.asarray(ymax, dtype=np.float64)[:, None] - y0, False),
    ):
        u = x if use_x else y
        b = bound
        inside = u >= b if above else u <= b
        xp, yp, up = np.roll(x, 1, axis=1), np.roll(y, 1, axis=1), np.roll(u, 1, axis=1)
        cross = inside != np.roll(inside, 1, axis=1)
        with np.errstate(invalid="ignore", divide="ignore"):
            t = np.where(cross, (b - up) / (u - up), 0.0)
        # each edge (previous vertex -> vertex) gives its crossing point, then the vertex if inside
        ok = np.stack([cross, inside], axis=2).reshape(n, -1)
        ox = np.stack([xp + t * (x - xp), x], axis=2).reshape(n, -1)
        oy = np.stack([yp + t * (y - yp), y], axis=2).reshape(n, -1)
        k = x.shape[1] + 1  # a convex clip adds at most one vertex
        dest = np.cumsum(ok, axis=1) - 1
        count = np.minimum(dest[:, -1] + 1, k)
        ok &= dest < k
        r, c = np.nonzero(ok)
        x, y = np.zeros((n, k)), np.zeros((n, k))
        x[r, dest[r, c]], y[r, dest[r, c]] = ox[r, c], oy[r, c]
        j = np.minimum(np.arange(k)[None, :], np.maximum(count - 1, 0)[:, None])
        x, y = np.take_along_axis(x, j, axis=1), np.take_along_axis(y, j, axis=1)
    return _shoelace(x, y)


def _shoelace(x: NDArray[np.float64], y: NDArray[np.float64]) -> NDArray[np.float64]:
    """Areas of polygons (N, K), taken relative to their first vertex to avoid cancellation."""
    x, y = x - x[:, :1], y - y[:, :1]
    return 0.5 * np.abs((x * np.roll(y, -1, axis=1) - np.roll(x, -1, axis=1) * y).sum(axis=1))


@dataclass(frozen=True)
class _RasterItems:
    """The pixels of a raster that matter (residents > 0, or nodata), as quadrilaterals in the grid's CRS."""

    counts: NDArray[np.float64]  # (k,) residents of each tracked pixel (0 for nodata ones)
    nodata: NDArray[np.bool_]  # (k,) whether the pixel is nodata
    qx: NDArray[np.float64]  # (k, 4) corners of the pixels, grid CRS
    qy: NDArray[np.float64]
    quad_area: NDArray[np.float64]  # (k,) their areas, m² (inf where degenerate)
    overlaps: Overlaps  # item = index into the k tracked pixels

    def box_total(self, grid: Grid) -> float:
        """``Σ count · area(pixel ∩ box) / area(pixel)``, clipping each pixel by the whole box."""
        use = np.flatnonzero((self.counts > 0) & np.isfinite(self.quad_area))
        if use.size == 0:
            return 0.0
        xmin, ymin, xmax, ymax = (np.full(use.size, v) for v in grid.raster_bounds)
        inside = clip_area(self.qx[use], self.qy[use], xmin, ymin, xmax, ymax)
        return float((self.counts[use] * inside / self.quad_area[use]).sum())


_Scalar = TypeVar("_Scalar", bound=np.generic)


def _corner_reduce(fn: np.ufunc, a: NDArray[_Scalar]) -> NDArray[_Scalar]:
    """``fn`` of each cell's four corners: shape (m + 1, n + 1) -> (m, n), the dtype of ``a`` (bool for the
    ``finite`` mask, float64 for the pixel coordinates)."""
    return fn(fn(a[:-1, :-1], a[:-1, 1:]), fn(a[1:, :-1], a[1:, 1:]))


def raster_items(
    counts: NDArray[np.floating], transform: Affine, crs: CRS, grid: Grid, nodata: float | None
) -> _RasterItems:
    """Pixels with residents or nodata, and their exact overlaps with the cells.

    A cell's four corners are mapped to fractional pixel coordinates; the pixels between their
    minimum and maximum are the ones the cell can touch (the map is affine at the scale of a cell).
    A cell touching one pixel takes ``ℓ²`` of it; the others are clipped exactly against the
    quadrilaterals of the pixels they touch ([`clip_area`][bvlos.ingest.overlap.clip_area]). Cells with a corner the
    transformation cannot map (outside the CRS's domain) are left empty.
    """
    values = np.asarray(counts, dtype=np.float64)
    if values.ndim != 2:
        raise ValueError(f"population counts must be a 2D array (rows, cols), got shape {values.shape}")
    rows, cols = values.shape
    m, n = grid.shape
    ell = grid.cell_size
    empty = np.zeros(0, np.int64)
    none = _RasterItems(
        np.zeros(0),
        np.zeros(0, bool),
        np.zeros((0, 4)),
        np.zeros((0, 4)),
        np.zeros(0),
        Overlaps(empty, empty, np.zeros(0)),
    )
    to_src = Transformer.from_crs(grid.crs, crs, always_xy=True)
    to_grid = Transformer.from_crs(crs, grid.crs, always_xy=True)
    inv = ~transform

    # the (m+1, n+1) cell corners in fractional pixel coordinates of the source
    xmin, _, _, ymax = grid.raster_bounds
    xs, ys = xmin + np.arange(n + 1) * ell, ymax - np.arange(m + 1) * ell
    cx, cy = np.meshgrid(xs, ys)
    sx, sy = to_src.transform(cx, cy, errcheck=False)
    fc = inv.a * sx + inv.b * sy + inv.c
    fr = inv.d * sx + inv.e * sy + inv.f
    finite = np.isfinite(fc) & np.isfinite(fr)
    if not finite.any() or rows == 0 or cols == 0:
        return none
    big = 2.0**40  # far outside any raster, and still exact as an integer
    fc, fr = np.clip(np.where(finite, fc, big), -big, big), np.clip(np.where(finite, fr, big), -big, big)
    cell_ok = _corner_reduce(np.logical_and, finite).ravel()
    if not cell_ok.any():
        return none
    c_lo = np.floor(_corner_reduce(np.minimum, fc) - _EPS).astype(np.int64).ravel()
    c_hi = np.floor(_corner_reduce(np.maximum, fc) + _EPS).astype(np.int64).ravel()
    r_lo = np.floor(_corner_reduce(np.minimum, fr) - _EPS).astype(np.int64).ravel()
    r_hi = np.floor(_corner_reduce(np.maximum, fr) + _EPS).astype(np.int64).ravel()

    # the window of pixels the grid touches
    c0, c1 = max(0, int(c_lo[cell_ok].min())), min(cols, int(c_hi[cell_ok].max()) + 1)
    r0, r1 = max(0, int(r_lo[cell_ok].min())), min(rows, int(r_hi[cell_ok].max()) + 1)
    if c1 <= c0 or r1 <= r0:
        return none
    window = values[r0:r1, c0:c1]
    h, w = window.shape
    valid = valid_counts(window, nodata)
    tracked = (valid & (window > 0)) | ~valid
    index = np.full((h, w), -1, np.int64)
    tr, tc = np.nonzero(tracked)
    index[tr, tc] = np.arange(tr.size)

    # quadrilaterals of the tracked pixels in the grid's CRS, from the (h+1, w+1) pixel corners
    gc, gr = np.meshgrid(np.arange(c0, c1 + 1, dtype=float), np.arange(r0, r1 + 1, dtype=float))
    px, py = to_grid.transform(
        transform.a * gc + transform.b * gr + transform.c,
        transform.d * gc + transform.e * gr + transform.f,
        errcheck=False,
    )
    ring_r = np.stack([tr, tr, tr + 1, tr + 1], axis=1)
    ring_c = np.stack([tc, tc + 1, tc + 1, tc], axis=1)
    qx, qy = px[ring_r, ring_c], py[ring_r, ring_c]
    quad_area = _shoelace(qx, qy)
    good = np.isfinite(quad_area) & (quad_area > 0)
    quad_area = np.where(good, quad_area, np.inf)

    # cells inside one pixel: the whole cell to it
    lo_c, hi_c = np.maximum(c_lo, c0) - c0, np.minimum(c_hi, c1 - 1) - c0
    lo_r, hi_r = np.maximum(r_lo, r0) - r0, np.minimum(r_hi, r1 - 1) - r0
    pure = cell_ok & (c_lo == c_hi) & (r_lo == r_hi)
    cells = np.flatnonzero(pure & (lo_c <= hi_c) & (lo_r <= hi_r))
    item = index[lo_r[cells], lo_c[cells]]
    keep = item >= 0
    keep[keep] = good[item[keep]]
    whole = Overlaps(cells[keep], item[keep], np.full(int(keep.sum()), ell * ell))

    # the other cells: every pixel in their range, clipped exactly
    mixed = np.flatnonzero(cell_ok & ~pure & (lo_c <= hi_c) & (lo_r <= hi_r))
    nc, nr = hi_c[mixed] - lo_c[mixed] + 1, hi_r[mixed] - lo_r[mixed] + 1
    per = nc * nr
    pair_cell = np.repeat(mixed, per)
    k = np.arange(int(per.sum())) - np.repeat(np.cumsum(per) - per, per)  # position inside the cell's range
    ncp = np.repeat(nc, per)
    pair_item = index[np.repeat(lo_r[mixed], per) + k // ncp, np.repeat(lo_c[mixed], per) + k % ncp]
    use = pair_item >= 0
    use[use] = good[pair_item[use]]
    pair_cell, pair_item = pair_cell[use], pair_item[use]
    area = np.empty(pair_cell.size)
    for s in range(0, pair_cell.size, CHUNK):
        pc, pi = pair_cell[s : s + CHUNK], pair_item[s : s + CHUNK]
        x0 = grid.bounds[0] + (pc % n) * ell
        y1 = grid.bounds[3] - (pc // n) * ell
        area[s : s + CHUNK] = clip_area(qx[pi], qy[pi], x0, y1 - ell, x0 + ell, y1)
    hit = area > 0
    return _RasterItems(
        counts=np.where(valid[tr, tc], window[tr, tc], 0.0),
        nodata=~valid[tr, tc],
        qx=qx,
        qy=qy,
        quad_area=quad_area,
        overlaps=_concat(whole, Overlaps(pair_cell[hit], pair_item[hit], area[hit])),
    )


# -------------------------------------------------------------------------------------- polygons
def polygon_overlaps(grid: Grid, geoms: NDArray[np.object_]) -> Overlaps:
    """Exact overlaps of polygons (grid CRS; None for none) with the cells.

    Cells no polygon boundary comes within one cell of lie wholly inside one polygon or none
    (found by rasterising the boundaries with ``all_touched`` and dilating); they take ``ℓ²`` of
    the polygon at their centre. Cells inside two polygons at once (overlaps), and all others,
    are intersected exactly.
    """
    m, n = grid.shape
    have = np.flatnonzero(~shapely.is_missing(geoms))
    if have.size == 0:
        empty = np.zeros(0, np.int64)
        return Overlaps(empty, empty, np.zeros(0))
    geoms_h = geoms[have]
    t = grid.transform
    edge = rasterize(
        ((b, 1) for b in shapely.boundary(geoms_h)),
        out_shape=(m, n),
        transform=t,
        fill=0,
        all_touched=True,
        dtype="uint8",
    ).astype(bool)
    mixed = binary_dilation(edge, structure=np.ones((3, 3), bool))
    shapes = geojson_shapes(geoms_h)
    label = rasterize(
        zip(shapes, np.arange(have.size, dtype=np.int32), strict=True),
        out_shape=(m, n),
        transform=t,
        fill=-1,
        all_touched=False,
        dtype="int32",
    )
    cover = rasterize(
        ((g, 1) for g in shapes),
        out_shape=(m, n),
        transform=t,
        fill=0,
        all_touched=False,
        merge_alg=MergeAlg.add,
        dtype="int32",
    )
    mixed |= cover > 1
    flat_label = label.ravel()
    whole_cells = np.flatnonzero(~mixed.ravel() & (flat_label >= 0))
    whole = Overlaps(
        whole_cells, have[flat_label[whole_cells]].astype(np.int64), np.full(whole_cells.size, grid.cell_size**2)
    )
    exact = _mixed_overlaps(grid, np.flatnonzero(mixed.ravel()), geoms_h)
    return _concat(whole, Overlaps(exact.cell, have[exact.item].astype(np.int64), exact.area))


def box_fraction(grid: Grid, geoms: NDArray[np.object_], areas: NDArray[np.float64]) -> NDArray[np.float64]:
    """``area(geom ∩ box) / area(geom)`` for each geometry (0 for missing ones)."""
    out = np.zeros(geoms.size)
    have = ~shapely.is_missing(geoms)
    if have.any():
        box = shapely.box(*grid.raster_bounds)
        out[have] = shapely.area(shapely.intersection(geoms[have], box)) / areas[have]
    return out
