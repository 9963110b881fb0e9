"""Oracles for the graph and route tests: docs/model.md §3 and §4 written out with ``math``, independently
of the code under test."""

from __future__ import annotations

import math

import numpy as np

ELL = 10.0
URBAN = (9.61, 0.16)  # Al-Hourani (alpha, beta), docs/model.md §3


def oracle_link(x: int, y: int, z: int, xt: int, yt: int, ell: float = ELL) -> float:
    """L(c, t) of docs/model.md §3, written independently with math."""
    alpha, beta = URBAN
    d_ground = ell * math.sqrt((x - xt) ** 2 + (y - yt) ** 2)
    d_slant = ell * math.sqrt((x - xt) ** 2 + (y - yt) ** 2 + (z - 1) ** 2)
    theta = math.degrees(math.atan2(z * ell, d_ground))
    p_los = 1.0 / (1.0 + alpha * math.exp(-beta * (theta - alpha)))
    p_norm = (ell / max(d_slant, ell)) ** 2
    return p_los * p_norm


def oracle_safeness(
    residents: np.ndarray,
    h: int,
    ell: float = ELL,
    mass: float = 4.0,
    speed: float = 12.0,
    area: float = 0.8,
    rate_per_hour: float = 1e-3,
    shelter: float = 0.5,
) -> np.ndarray:
    """P_GS = 1 - R of docs/model.md §4 for every cube, (h, m, n), written with math."""
    m, n = residents.shape
    p_event = 1.0 - math.exp(-(rate_per_hour / 3600.0) * ell / speed)
    out = np.ones((h, m, n))
    for z in range(1, h + 1):
        v_imp2 = speed**2 + 2 * 9.81 * z * ell
        energy = 0.5 * mass * v_imp2
        p_fatal = 1.0 / (1.0 + math.sqrt(1e6 / 100.0) * (100.0 / energy) ** (1.0 / (4 * shelter)))
        for y in range(m):
            for x in range(n):
                p_impact = 1.0 - math.exp(-(residents[y, x] / ell**2) * area)
                out[z - 1, y, x] = 1.0 - p_event * p_impact * p_fatal
    return out
