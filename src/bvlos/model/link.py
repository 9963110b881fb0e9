"""Link reliability of the wireless infrastructure layer, paper preset ([model §3][model-link]).

A drone in cell ``c = (x_c, y_c, z_c)`` and a tower at ground cell ``(x_t, y_t)`` (level 1):

- ``d_G = ℓ·sqrt(Δx² + Δy²)``, ``d_S = ℓ·sqrt(Δx² + Δy² + (z_c-1)²)``, metres;
- ``θ = degrees(atan2(z_c·ℓ, d_G))``;
- ``P_LoS = 1 / (1 + α·exp(-β(θ - α)))`` (Al-Hourani et al. 2014, θ in degrees);
- ``P_norm = (ℓ / max(d_S, ℓ))²``;
- ``L = P_LoS · P_norm``;
- visible when ``|Δx| ≤ z_c`` and ``|Δy| ≤ z_c``.
"""

from __future__ import annotations

import math

import numba
import numpy as np
from numpy.typing import ArrayLike, NDArray

from bvlos.config.parameters import ENVIRONMENTS
from bvlos.threads import PARALLEL_KERNELS

#: Al-Hourani S-curve parameters (α, β) by environment.


def los_probability(theta_deg: ArrayLike, alpha: float, beta: float) -> NDArray[np.float64]:
    """P_LoS of elevation angles ``theta_deg`` (degrees, 90 = straight above)."""
    theta = np.asarray(theta_deg, dtype=float)
    return 1.0 / (1.0 + alpha * np.exp(-beta * (theta - alpha)))


def elevation_angle(ground_distance: ArrayLike, altitude: ArrayLike) -> NDArray[np.float64]:
    """θ = degrees(atan2(altitude, ground_distance)), both in metres."""
    return np.degrees(np.arctan2(np.asarray(altitude, dtype=float), np.asarray(ground_distance, dtype=float)))


def normalised_power(slant_distance: ArrayLike, cell_size: float) -> NDArray[np.float64]:
    """Normalised Friis power ``(ℓ / max(d_S, ℓ))²``; 1 at the tower's own position."""
    d = np.maximum(np.asarray(slant_distance, dtype=float), cell_size)
    return (cell_size / d) ** 2


def link_reliability(
    dx: ArrayLike, dy: ArrayLike, level: ArrayLike, cell_size: float, environment: str = "urban"
) -> NDArray[np.float64]:
    """L(c, t) for cell offsets ``dx = x_c - x_t``, ``dy = y_c - y_t`` (cells) at levels ``level``.

    Returns float64 in [0, 1], broadcast over the inputs.
    """
    alpha, beta = ENVIRONMENTS[environment]
    dx, dy, z = (np.asarray(a, dtype=float) for a in (dx, dy, level))
    d_ground = cell_size * np.hypot(dx, dy)
    d_slant = cell_size * np.sqrt(dx**2 + dy**2 + (z - 1.0) ** 2)
    theta = elevation_angle(d_ground, z * cell_size)
    return los_probability(theta, alpha, beta) * normalised_power(d_slant, cell_size)


def visible_pairs(
    free: NDArray[np.bool_], tower_col: ArrayLike, tower_row: ArrayLike
) -> tuple[NDArray[np.int64], NDArray[np.int64]]:
    """Every (free cell, visible tower) pair under the paper's square rule.

    Parameters
    ----------
    free
        bool, shape (h, m, n): the free cubes.
    tower_col, tower_row
        int, shape (T,): ground cells of the towers (may lie outside the box).

    Returns
    -------
    cell, tower
        int64, shape (P,): flat cell index ``(z-1)·m·n + y·n + x`` and tower index, sorted by
        cell then tower.

    Notes
    -----
    One vectorised pass per level: ``Σ_z (1+2z)²·T`` candidates in all.
    """
    h, m, n = free.shape
    tc = np.asarray(tower_col, dtype=np.int64)
    tr = np.asarray(tower_row, dtype=np.int64)
    t_index = np.arange(tc.size, dtype=np.int64)
    cells, towers = [], []
    for z in range(1, h + 1):
        offsets = np.arange(-z, z + 1, dtype=np.int64)
        x = (tc[:, None, None] + offsets[None, None, :]).repeat(offsets.size, axis=1)
        y = (tr[:, None, None] + offsets[None, :, None]).repeat(offsets.size, axis=2)
        t = np.broadcast_to(t_index[:, None, None], x.shape)
        inside = (x >= 0) & (x < n) & (y >= 0) & (y < m)
        x, y, t = x[inside], y[inside], t[inside]
        keep = free[z - 1, y, x]
        cells.append((z - 1) * m * n + y[keep] * n + x[keep])
        towers.append(t[keep])
    cell = np.concatenate(cells) if cells else np.zeros(0, np.int64)
    tower = np.concatenate(towers) if towers else np.zeros(0, np.int64)
    order = np.lexsort((tower, cell))
    return cell[order], tower[order]


def visible_links(
    free: NDArray[np.bool_],
    tower_col: ArrayLike,
    tower_row: ArrayLike,
    cell_size: float,
    environment: str = "urban",
) -> tuple[NDArray[np.int64], NDArray[np.int32], NDArray[np.float64]]:
    """The pairs of [`visible_pairs`][bvlos.model.link.visible_pairs] grouped by cube, with their L
    ([`link_reliability`][bvlos.model.link.link_reliability]).

    Parameters
    ----------
    free
        bool, shape (h, m, n): the free cubes.
    tower_col, tower_row
        int, shape (T,): ground cells of the towers (may lie outside the box).
    cell_size
        ℓ, metres.
    environment
        the Al-Hourani environment of ``P_LoS``.

    Returns
    -------
    indptr
        int64, shape (h·m·n + 1,): the pairs of flat cube ``c`` are ``indptr[c]:indptr[c+1]``.
    tower
        int32, shape (P,): tower index of each pair, increasing within a cube.
    link
        float64, shape (P,): L(c, t) of each pair.

    Notes
    -----
    Compiled (numba), two passes over the ``Σ_z (1+2z)²·T`` candidates (count, then fill): no
    sort and no temporary per candidate. Equal to ``visible_pairs`` + ``link_reliability`` to
    rounding (the same formula, scalar maths).
    """
    free = np.ascontiguousarray(free, dtype=np.bool_)
    if free.ndim != 3:
        raise ValueError(f"free must be a bool array of shape (h, m, n), not {free.shape}")
    tc = np.ascontiguousarray(tower_col, dtype=np.int64)
    tr = np.ascontiguousarray(tower_row, dtype=np.int64)
    if tc.shape != tr.shape or tc.ndim != 1:
        raise ValueError(f"tower_col and tower_row must be 1-D arrays of one length, not {tc.shape} and {tr.shape}")
    if tc.size >= 2**31 - 1:
        raise ValueError(f"at most 2**31 - 2 towers, not {tc.size:,}")
    alpha, beta = ENVIRONMENTS[environment]
    h, m, n = free.shape
    with PARALLEL_KERNELS:
        counts = _count_visible(free, tc, tr)
    indptr = np.zeros(h * m * n + 1, dtype=np.int64)
    np.cumsum(counts, out=indptr[1:])
    tower = np.empty(int(indptr[-1]), dtype=np.int32)
    link = np.empty(int(indptr[-1]), dtype=np.float64)
    with PARALLEL_KERNELS:
        _fill_visible(free, tc, tr, float(cell_size), float(alpha), float(beta), indptr, tower, link)
    return indptr, tower, link


@numba.njit(cache=True, parallel=True)
def _count_visible(free, tc, tr):
    """Per flat cube, the towers of its visibility square (levels in parallel: their cubes are apart)."""
    h, m, n = free.shape
    counts = np.zeros(h * m * n, dtype=np.int64)
    for z in numba.prange(1, h + 1):
        for t in range(tc.size):
            for y in range(max(0, tr[t] - z), min(m, tr[t] + z + 1)):
                base = ((z - 1) * m + y) * n
                for x in range(max(0, tc[t] - z), min(n, tc[t] + z + 1)):
                    if free[z - 1, y, x]:
                        counts[base + x] += 1
    return counts


@numba.njit(cache=True, parallel=True)
def _fill_visible(free, tc, tr, ell, alpha, beta, indptr, tower, link):
    """Fill the pairs, towers in index order within a cube, with L ([model §3][model-link]); levels in parallel."""
    h, m, n = free.shape
    cursor = indptr[:-1].copy()
    for z in numba.prange(1, h + 1):
        for t in range(tc.size):
            for y in range(max(0, tr[t] - z), min(m, tr[t] + z + 1)):
                base = ((z - 1) * m + y) * n
                dy = float(y - tr[t])
                for x in range(max(0, tc[t] - z), min(n, tc[t] + z + 1)):
                    if not free[z - 1, y, x]:
                        continue
                    dx = float(x - tc[t])
                    d_ground = ell * math.hypot(dx, dy)
                    d_slant = ell * math.sqrt(dx * dx + dy * dy + (z - 1.0) ** 2)
                    theta = math.degrees(math.atan2(z * ell, d_ground))
                    p_los = 1.0 / (1.0 + alpha * math.exp(-beta * (theta - alpha)))
                    p_norm = (ell / max(d_slant, ell)) ** 2
                    k = cursor[base + x]
                    cursor[base + x] = k + 1
                    tower[k] = t
                    link[k] = p_los * p_norm
