"""Link reliability of the wireless infrastructure layer, paper preset (MODEL.md §3).

A drone in cell ``c = (x_c, y_c, z_c)`` and a tower at ground cell ``(x_t, y_t)`` (level 1):

- ``d_G = ℓ·sqrt(Δx² + Δy²)``, ``d_S = ℓ·sqrt(Δx² + Δy² + (z_c-1)²)``, metres;
- ``θ = degrees(atan2(z_c·ℓ, d_G))``;
- ``P_LoS = 1 / (1 + α·exp(-β(θ - α)))`` (Al-Hourani et al. 2014, θ in degrees);
- ``P_norm = (ℓ / max(d_S, ℓ))²``;
- ``L = P_LoS · P_norm``;
- visible when ``|Δx| ≤ z_c`` and ``|Δy| ≤ z_c``.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import ArrayLike, NDArray

from bvlos.config.parameters import ENVIRONMENTS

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
