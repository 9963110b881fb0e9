"""Square tiles of a grid's ground cells: the unit a region is built, cached and written in.

A [`Tiling`][bvlos.tiling.Tiling] cuts the (m, n) ground cells of a [`Grid`][bvlos.grid.Grid] into tiles of
``size × size`` cells from its top-left corner (the grid's origin ``(xmin, ymax)``); the last row and column of tiles
may be narrower. Tile ``(i, j)`` holds rows ``i·size .. (i+1)·size - 1`` and columns ``j·size .. (j+1)·size - 1``
(clipped to the box). Its [`grid`][bvlos.tiling.Tiling.grid] is a sub-grid with the same CRS, cell size and levels
whose cells are the box's own (bounds on the cell lattice), optionally grown by a halo of cells on every side; a
window of several tiles is [`window`][bvlos.tiling.Tiling.window]. So a layer computed on a tile's grid is a
window of the layer computed on the box.
"""

from __future__ import annotations

import math
from collections.abc import Iterable, Iterator
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from bvlos.grid import Grid


@dataclass(frozen=True)
class Window:
    """A rectangle of ground cells of a grid: rows ``row0 .. row1 - 1``, columns ``col0 .. col1 - 1``."""

    row0: int
    row1: int
    col0: int
    col1: int

    @property
    def shape(self) -> tuple[int, int]:
        """(rows, columns)."""
        return (self.row1 - self.row0, self.col1 - self.col0)

    @property
    def slices(self) -> tuple[slice, slice]:
        """The (row, column) slices of a 2D layer of the box that this window cuts out."""
        return slice(self.row0, self.row1), slice(self.col0, self.col1)

    def within(self, outer: Window) -> tuple[slice, slice]:
        """The (row, column) slices of this window inside a layer of the window ``outer`` (which contains it)."""
        return (
            slice(self.row0 - outer.row0, self.row1 - outer.row0),
            slice(self.col0 - outer.col0, self.col1 - outer.col0),
        )


@dataclass(frozen=True)
class Tiling:
    """The tiles of ``size × size`` ground cells of ``grid`` (module docstring).

    Attributes
    ----------
    grid
        the box.
    size
        cells per tile side (≥ 1).
    """

    grid: Grid
    size: int

    def __post_init__(self) -> None:
        if int(self.size) != self.size or self.size < 1:
            raise ValueError(f"a tile is at least one cell wide, not {self.size!r}")

    @property
    def shape(self) -> tuple[int, int]:
        """(tile rows, tile columns)."""
        m, n = self.grid.shape
        return (math.ceil(m / self.size), math.ceil(n / self.size))

    def tiles(self) -> Iterator[tuple[int, int]]:
        """Every tile (i, j), row by row."""
        rows, cols = self.shape
        for i in range(rows):
            for j in range(cols):
                yield (i, j)

    def cells(self, i: int, j: int, halo: int = 0) -> Window:
        """The ground cells of tile (i, j), grown by ``halo`` cells on every side, clipped to the box."""
        rows, cols = self.shape
        if not (0 <= i < rows and 0 <= j < cols):
            raise ValueError(f"tile ({i}, {j}) is outside the {rows} × {cols} tiles of the box")
        m, n = self.grid.shape
        s = self.size
        r0, r1 = max(0, i * s - halo), min(m, (i + 1) * s + halo)
        return Window(r0, r1, max(0, j * s - halo), min(n, (j + 1) * s + halo))

    def span(self, tiles: Iterable[tuple[int, int]], halo: int = 0) -> Window:
        """The smallest window holding every tile of ``tiles`` (each grown by ``halo`` cells), clipped to the box."""
        wins = [self.cells(i, j, halo) for i, j in tiles]
        if not wins:
            raise ValueError("no tiles")
        return Window(min(w.row0 for w in wins), max(w.row1 for w in wins), min(w.col0 for w in wins),
                      max(w.col1 for w in wins))  # fmt: skip

    def window(self, win: Window) -> Grid:
        """The sub-grid of the box over the cells of ``win`` (same CRS, cell size and levels)."""
        g = self.grid
        return Grid(crs=g.crs, bounds=self.bounds(win), cell_size=g.cell_size, levels=g.levels)

    def bounds(self, win: Window) -> tuple[float, float, float, float]:
        """``(xmin, ymin, xmax, ymax)`` of the cells of ``win`` in the grid's CRS."""
        xmin, _, _, ymax = self.grid.bounds
        ell = self.grid.cell_size
        return (xmin + win.col0 * ell, ymax - win.row1 * ell, xmin + win.col1 * ell, ymax - win.row0 * ell)

    def grid_of(self, i: int, j: int, halo: int = 0) -> Grid:
        """The sub-grid of tile (i, j), grown by ``halo`` cells ([`cells`][bvlos.tiling.Tiling.cells])."""
        return self.window(self.cells(i, j, halo))

    def tile_of(
        self, col: NDArray[np.integer], row: NDArray[np.integer]
    ) -> tuple[NDArray[np.int64], NDArray[np.int64]]:
        """(i, j) of the tiles holding ground cells (col, row) of the box."""
        s = self.size
        return np.asarray(row, dtype=np.int64) // s, np.asarray(col, dtype=np.int64) // s

    def mask_of(self, tiles: Iterable[tuple[int, int]], win: Window | None = None) -> NDArray[np.bool_]:
        """bool (rows, columns) of ``win`` (default: the box): True on the cells of ``tiles``."""
        m, n = self.grid.shape
        win = Window(0, m, 0, n) if win is None else win
        mask = np.zeros(win.shape, dtype=np.bool_)
        for i, j in tiles:
            c = self.cells(i, j)
            r0, r1 = max(c.row0, win.row0), min(c.row1, win.row1)
            c0, c1 = max(c.col0, win.col0), min(c.col1, win.col1)
            if r0 < r1 and c0 < c1:
                mask[r0 - win.row0 : r1 - win.row0, c0 - win.col0 : c1 - win.col0] = True
        return mask

    def name(self, i: int, j: int) -> str:
        """The file stem of tile (i, j): ``r<i>_c<j>``, zero-padded to the widest index."""
        rows, cols = self.shape
        return f"r{i:0{len(str(rows - 1))}d}_c{j:0{len(str(cols - 1))}d}"
