"""The terrain under the physical link model: antennas on the DEM ground, cubes on the terrain, rays over it.

With a [`Terrain`][bvlos.ingest.terrain.Terrain] the link geometry of a (cube, tower) pair uses absolute heights
(metres AMSL, EGM96):

- the cube ``(x, y, z)`` has its centre at ``ground[y, x] + z·ℓ`` (``ground = terrain.high``: the levels follow
  the terrain, [`Layers.ground`][bvlos.ingest.layers.Layers.ground]);
- the tower's antenna at ``tower_ground + h_t``: ``tower_ground`` the DEM surface at the tower's cell centre
  ([`Terrain.ground_at`][bvlos.ingest.terrain.Terrain.ground_at], bilinear), ``h_t`` its antenna height above
  that ground (rooftop masts included). A tower outside the DEMs stands on the lowest ground of the box
  (``terrain.low.min()``), counted in a [`CoverageWarning`][bvlos.errors.CoverageWarning]: a low antenna sees
  less over the terrain, so this errs towards fewer links, never more;
- so the height difference is ``Δh = (ground[y, x] + z·ℓ) - (tower_ground + h_t)``; the slant distance, the
  elevation angle and the vertical antenna pattern use it. The line-of-sight models that take terminal heights
  above the ground (ITU-R P.1410, the Al-Hourani S-curve with ``elevation_reference = "ground"``) keep the
  heights above each terminal's own ground (``z·ℓ`` and ``h_t``);
- the ray from the antenna to the cube centre is tested against the DEM surface: the surface is sampled at
  the cell centres of an extended grid (the box and the cells around it out to the farthest tower), at steps
  of at most half a cell along the ray, leaving out the tower's and the cube's own cells. Where the surface
  rises above the straight ray the pair is **terrain-obstructed** and received in the NLoS state
  (``P_LoS = 0``: the Al-Hourani NLoS excess loss stands for the diffraction; the model has no knife-edge
  term). Cells of the extended grid outside the DEMs do not obstruct (counted in a warning).

[`LinkTerrain`][bvlos.model.terrain_link.LinkTerrain] holds these arrays for
[`bvlos.model.strongest.cube_links`][bvlos.model.strongest.cube_links]; ``terrain_altitude`` is the numba kernel of
the ray test. Over flat ground (no terrain) none of this runs and the links are those of the paper's flat model
bit for bit.

Cost: one ray walk per (ground cell, tower) whose pair could enter a cube's ``max_towers`` in some level, of
``2·max(|Δx|, |Δy|)`` samples at most, stopped once the ray is blocked above the column's top level.
"""

from __future__ import annotations

import logging
import math
import warnings
from dataclasses import dataclass
from typing import Any, Protocol

import numba
import numpy as np
from numpy.typing import ArrayLike, NDArray

from bvlos.errors import CoverageWarning
from bvlos.grid import Grid

log = logging.getLogger(__name__)


class Terrain(Protocol):
    """The ground as [`link_terrain`][bvlos.model.terrain_link.link_terrain] reads it
    ([`bvlos.ingest.terrain.Terrain`][bvlos.ingest.terrain.Terrain] is one): per ground cell the highest and lowest
    terrain, float64 (m, n) metres AMSL, and the DEM surface at points."""

    @property
    def high(self) -> NDArray[np.float64]: ...
    @property
    def low(self) -> NDArray[np.float64]: ...
    def ground_at(self, x: ArrayLike, y: ArrayLike, crs: Any) -> NDArray[np.float64]: ...


@dataclass(frozen=True)
class LinkTerrain:
    """The terrain as the link kernels use it.

    Attributes
    ----------
    ground
        float64 (m, n): the ground each column's levels stand on, metres AMSL (``terrain.high``).
    tower_ground
        float64 (T,): the ground under each tower's antenna, metres AMSL.
    surface
        float64 (m + 2·pad, n + 2·pad): the DEM surface at the cell centres of the box grown by ``pad`` cells on
        every side, metres AMSL; -inf outside the DEMs (no obstruction).
    pad
        cells added on each side of the box.
    """

    ground: NDArray[np.float64]
    tower_ground: NDArray[np.float64]
    surface: NDArray[np.float64]
    pad: int


def link_terrain(terrain: Terrain, grid: Grid, tower_col: ArrayLike, tower_row: ArrayLike) -> LinkTerrain:
    """The [`LinkTerrain`][bvlos.model.terrain_link.LinkTerrain] of towers at ground cells ``tower_col, tower_row``
    (int (T,), may lie outside the box) over ``grid``.

    A tower outside the DEMs stands on ``terrain.low.min()`` and surface cells outside them do not obstruct; each
    is counted in a [`CoverageWarning`][bvlos.errors.CoverageWarning].
    """
    col = np.asarray(tower_col, dtype=np.int64).reshape(-1)
    row = np.asarray(tower_row, dtype=np.int64).reshape(-1)
    m, n = grid.shape
    if terrain.high.shape != (m, n):
        raise ValueError(f"terrain.high has shape {terrain.high.shape}, the grid {(m, n)}")
    pad = 0
    if col.size:
        pad = int(max(0, -col.min(), col.max() - (n - 1), -row.min(), row.max() - (m - 1)))
    tower_ground = terrain.ground_at(*grid.centre_of(col, row), grid.crs)
    lost = np.isnan(tower_ground)
    if lost.any():
        base = float(terrain.low.min())
        tower_ground[lost] = base
        warnings.warn(
            f"terrain: {int(lost.sum())} of {col.size} towers lie outside the DEMs; their antennas stand on the "
            f"lowest ground of the box ({base:.1f} m AMSL). Add a DEM covering them for their true ground",
            CoverageWarning,
            stacklevel=2,
        )
    cols = np.arange(-pad, n + pad)
    rows = np.arange(-pad, m + pad)
    surface = np.empty((rows.size, cols.size))
    step = max(1, (1 << 20) // max(cols.size, 1))
    for r0 in range(0, rows.size, step):  # chunks of rows: bounded memory for wide margins
        cc, rr = np.meshgrid(cols, rows[r0 : r0 + step])
        surface[r0 : r0 + step] = terrain.ground_at(*grid.centre_of(cc, rr), grid.crs)
    outside = np.isnan(surface)
    if outside.any():
        warnings.warn(
            f"terrain: {int(outside.sum()):,} of the {surface.size:,} ground cells that rays to the towers may cross "
            "lie outside the DEMs; the terrain there does not obstruct links",
            CoverageWarning,
            stacklevel=2,
        )
        surface[outside] = -np.inf
    ground = np.ascontiguousarray(terrain.high, dtype=float)
    log.info(
        "terrain under the links: towers on %.1f to %.1f m AMSL, ray surface over %s cells (%d around the box)",
        float(tower_ground.min()) if col.size else math.nan, float(tower_ground.max()) if col.size else math.nan,
        f"{surface.size:,}", pad,
    )  # fmt: skip
    return LinkTerrain(ground=ground, tower_ground=tower_ground, surface=surface, pad=pad)


@numba.njit(cache=True)
def terrain_altitude(surface, pad, tcol, trow, a_t, x, y, a_max):  # type: ignore[no-untyped-def]
    """The lowest altitude (m AMSL) at the centre of ground cell (x, y) that the ray from the antenna at (tcol, trow),
    ``a_t`` m AMSL, reaches over the terrain; -inf when nothing rises, +inf once it exceeds ``a_max``.

    ``surface`` float64 (rows, cols) as in [`LinkTerrain`][bvlos.model.terrain_link.LinkTerrain]. Samples at
    fractions i/K of the ray, K = 2·max(|Δx|, |Δy|), each read at the cell it falls in; the tower's and the target's
    cells are left out. A sample at ground distance d with surface s forces the target up to
    ``a_t + D·(s - a_t)/d`` (D the ground distance to the target).
    """
    dx = x - tcol
    dy = y - trow
    cheb = max(abs(dx), abs(dy))
    best = -np.inf
    if cheb <= 1:
        return best
    k = 2 * cheb
    rows, cols = surface.shape
    for i in range(1, k):
        s = i / k
        cx = int(math.floor(tcol + s * dx + 0.5))
        cy = int(math.floor(trow + s * dy + 0.5))
        if (cx == tcol and cy == trow) or (cx == x and cy == y):
            continue
        gx, gy = cx + pad, cy + pad
        if gx < 0 or gy < 0 or gx >= cols or gy >= rows:
            continue
        slope = (surface[gy, gx] - a_t) / s  # per unit of the full ground distance
        if slope > best:
            best = slope
            if a_t + best > a_max:
                return np.inf
    if np.isneginf(best):
        return best
    return a_t + best
