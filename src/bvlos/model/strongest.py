"""The k strongest towers of every cube under the physical link model, nearest first, at city scale.

[`cube_links`][bvlos.model.strongest.cube_links] gives, for every free cube of an (h, m, n) box, the
``model.max_towers`` towers of largest expected received power ``P̄_r`` (ties: the lower tower index) among the usable
ones, with the link reliability L and ``P̄_r`` of each: the pairs of the exhaustive
[`bvlos.model.enumeration.enumerate_pairs`][bvlos.model.enumeration.enumerate_pairs] and the values of
[`bvlos.model.radio.physical_link`][bvlos.model.radio.physical_link], without visiting every (tower, cube) pair. It
chooses the kernel: the nearest-first ranking below where [`fast_path`][bvlos.model.strongest.fast_path] holds, else
every pair enumerated, then its link.

Algorithm
---------
The ground is cut into tiles of ``tile × tile`` cells (tiles run in parallel, on threads without the GIL). For each
tile the towers are taken in rings of ground distance ``d`` to the tile's rectangle (0-320 m, 320-640 m,
640-1280 m, ... from a grid-bucket index of the towers), each ring sorted by ``d``; each cube of the tile
takes the towers in that order, keeps its k best in place, and

- is done at the first tower whose ``B_z(d)`` is below the cube's k-th best (or the sensitivity):
  ``B_z(d)`` bounds the expected power of every transmitter at a ground distance ``≥ d`` from a cube of
  level z, so no later tower can enter;
- skips a tower whose own bound at its distance (the same bound for its transmitter alone, in bins of
  one cell) is below the k-th best, without evaluating its link budget.

The bounds are exact upper bounds, not estimates: for every distinct transmitter (EIRP, frequency,
antenna height) and ground-distance bin they take the path loss at the bin's nearest slant distance, the
vertical antenna pattern at the best depression angle within the bin, and the excess loss at the largest
P_LoS of any farther cube (the suffix maximum of the ITU-R P.1410 table over the building count, the
S-curve at the bin's largest elevation, 1 under the obstacle layer), plus 1e-6 dB for rounding. So the
pairs are those of the exhaustive enumeration; tests/test_strongest.py checks it on random boxes under
every line-of-sight model. The link budget of a pair is computed with the same operations as
[`bvlos.model.radio.received_power`][bvlos.model.radio.received_power] (ties stay ties).

Under ``line_of_sight = "obstacles"`` the viewshed of a (ground cell, tower) is computed only when some
level of the column could take the tower in one of its two states (LoS or NLoS power), by walking the
ray [`bvlos.model.viewshed.visible_altitude`][bvlos.model.viewshed.visible_altitude] uses for that cell (same rays, same
arithmetic, so the same answers; the walk stops once the ray is blocked above the ceiling).

Over terrain (``terrain=``, [`bvlos.model.terrain_link`][bvlos.model.terrain_link]) a pair's height difference
adds the cube's ground minus the tower's, and the bounds take the best over the range of that offset (from the
lowest to the highest ground of the box, per tower ground), so they stay exact upper bounds, only looser. A pair
that could enter is tested against the terrain once per (ground cell, tower), as under the obstacle layer; a
blocked ray puts it in the NLoS state, which only lowers its power, so the bounds still hold. With no terrain
every offset is 0.0 and the arithmetic is that of flat ground bit for bit.

Memory and cost
---------------
The result holds 12 bytes per pair (int32 tower, float32 L and P̄_r; 13 with the ``clear`` flags under
``"obstacles"``) plus 8 bytes per cube (``indptr``); while running, ``k`` slots per cube (the same 12-13
bytes each, shrunk in place into the result) and per tile a few hundred kB. The work is the link budgets
evaluated (``evaluations``): at 40 towers per km² with the default model a cube evaluates about 6.5 of them.
On the city-scale black box of ``pipeline/bench_city.py`` (1000 x 1000 x 12 cubes, 3,992 towers, k = 4) that
is 45.4 M pairs from 74 M budgets in 0.9 GB, where the exhaustive loop visits each tower's cubes within 5 km
(up to 9 M each). Under ``"obstacles"`` the bound must assume line of sight, and cubes low among buildings
evaluate 50-100 towers and walk their rays, so the gain over the exhaustive loop is much smaller. Models
outside the fast path (``max_towers = None`` and ``visibility = "square"``) take the exhaustive
[`enumerate_pairs`][bvlos.model.enumeration.enumerate_pairs] and [`physical_link`][bvlos.model.radio.physical_link].

Pair order
----------
Flat cube index ``(z-1)·m·n + y·n + x``; pairs sorted by cube, then tower, as
[`bvlos.plan.cubetowers.CubeTowers`][bvlos.plan.cubetowers.CubeTowers] and
[`bvlos.plan.graph.build_graph`][bvlos.plan.graph.build_graph] take them.
"""

from __future__ import annotations

import functools
import logging
import math
from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass

import numba
import numpy as np
from numpy.typing import ArrayLike, NDArray

from bvlos.config.parameters import PhysicalLink
from bvlos.errors import InputError
from bvlos.model.enumeration import enumerate_pairs, obstacle_layer
from bvlos.model.propagation import free_space_path_loss_db, itu_los_table
from bvlos.model.radio import check_towers, physical_link
from bvlos.model.terrain_link import LinkTerrain, terrain_altitude
from bvlos.model.transmitters import Transmitters

log = logging.getLogger(__name__)

#: dB added to the bound of the stopping rule, far above rounding errors (~1e-13 dB).
_GUARD_DB = 1e-6
#: Ground-distance radius of the first ring of towers, in cells.
_FIRST_RING_CELLS = 32
#: Rays per lattice step of the viewshed (`bvlos.model.viewshed.visible_altitude`'s default).
OVERSAMPLE = 2
_RAD2DEG = 180.0 / math.pi

# indices of the model scalars in the parameter vector of the kernels
(
    _ELL,
    _TEN_N,
    _ETA_L,
    _ETA_N,
    _SENS,
    _MIN_LOS,
    _MAX_RANGE,
    _PATTERN,
    _TILT,
    _BW,
    _SLA,
    _LOS,
    _ANT_REF,
    _SA,
    _SB,
    _CKM,
    _REL,
    _MARGIN,
    _SCALE,
    _SIG_L,
    _SIG_N,
    _TERRAIN,
    _N_PRM,
) = range(23)
_LOS_MODES = {"itu_p1410": 0, "al_hourani": 1, "obstacles": 2}
_REL_MODES = {"shadowing": 0, "logistic": 1, "normalised": 2}


@dataclass(frozen=True)
class CubeLinks:
    """The towers each cube uses, with their link, grouped by cube.

    Attributes
    ----------
    shape3d
        (h, m, n) of the box.
    indptr
        int64 (h·m·n + 1,): the pairs of cube ``f`` (flat index ``(z-1)·m·n + y·n + x``) are
        ``indptr[f]:indptr[f+1]``.
    tower
        int32 (P,): tower index of each pair, increasing within a cube.
    link
        float32 (P,): link reliability L of each pair, in [0, 1].
    power_dbm
        float32 (P,): expected received power ``P̄_r`` of each pair, dBm (for
        [`bvlos.model.handover.handover_success`][bvlos.model.handover.handover_success]).
    clear
        bool (P,): the ray from the antenna clears the obstacle layer, under ``line_of_sight =
        "obstacles"``; None otherwise.
    evaluations
        (cube, tower) link budgets evaluated (a measure of the work).
    """

    shape3d: tuple[int, int, int]
    indptr: NDArray[np.int64]
    tower: NDArray[np.int32]
    link: NDArray[np.float32]
    power_dbm: NDArray[np.float32]
    clear: NDArray[np.bool_] | None = None
    evaluations: int = 0

    @property
    def n_pairs(self) -> int:
        return int(self.tower.size)

    def cell(self) -> NDArray[np.int64]:
        """int64 (P,): flat cube index of each pair."""
        return np.repeat(np.arange(self.indptr.size - 1, dtype=np.int64), np.diff(self.indptr))

    @property
    def nbytes(self) -> int:
        arrays = (self.indptr, self.tower, self.link, self.power_dbm, self.clear)
        return int(sum(a.nbytes for a in arrays if a is not None))


def fast_path(model: PhysicalLink) -> bool:
    """Whether [`cube_links`][bvlos.model.strongest.cube_links] ranks towers nearest first for ``model`` (else it
    enumerates every pair)."""
    return model.max_towers is not None and model.visibility == "sensitivity"


# --------------------------------------------------------------------------- the link budget of one pair


@numba.njit(cache=True, inline="always")
def _budget(prm, g2, ground, alt, dh, gain, fspl0, itu, hg, z, clear):
    """(P_LoS, P_r,LoS, P_r,NLoS, P̄_r, d_S) of one pair, as
    [`bvlos.model.radio.received_power`][bvlos.model.radio.received_power]."""
    ell = prm[_ELL]
    slant = ell * math.sqrt(g2 + (dh / ell) ** 2)
    d = slant if slant > 1.0 else 1.0
    base = gain - (fspl0 + prm[_TEN_N] * math.log10(d / 1.0))
    angle = 0.0
    if prm[_PATTERN] > 0 or prm[_ANT_REF] > 0:
        angle = math.atan2(dh, ground) * _RAD2DEG
    if prm[_PATTERN] > 0:
        x = 12.0 * ((-angle - prm[_TILT]) / prm[_BW]) ** 2
        base = base + -(x if x < prm[_SLA] else prm[_SLA])
    p_l = base - prm[_ETA_L]
    p_n = base - prm[_ETA_N]
    los = prm[_LOS]
    if los == 0:
        p = itu[hg, z, int(math.floor(ground * prm[_CKM]))]
    elif los == 1:
        if prm[_ANT_REF] > 0:
            theta = abs(angle)
        else:
            theta = math.atan2(alt, ground) * _RAD2DEG
        a = prm[_SA]
        p = 1.0 / (1.0 + a * math.exp(-prm[_SB] * (theta - a)))
    else:
        p = 1.0
    if not clear:  # blocked by the obstacle layer or the terrain: the NLoS state
        p = 0.0
    power = p * p_l + (1.0 - p) * p_n
    return p, p_l, p_n, power, slant


@numba.njit(cache=True)
def _ndtr(x):
    return 0.5 * math.erfc(-x / math.sqrt(2.0))


@numba.njit(cache=True)
def _reliability(prm, p, p_l, p_n, slant):
    """L of one pair (``shadowing``, ``logistic`` or ``normalised``), as
    [`bvlos.model.radio.physical_link`][bvlos.model.radio.physical_link]."""
    rel = prm[_REL]
    if rel == 2:
        ell = prm[_ELL]
        d = slant if slant > ell else ell
        return p * (ell / d) ** 2
    margin = prm[_SENS] + prm[_MARGIN]
    if rel == 1:
        s = prm[_SCALE]
        return p / (1.0 + math.exp(-(p_l - margin) / s)) + (1.0 - p) / (1.0 + math.exp(-(p_n - margin) / s))
    return p * _ndtr((p_l - margin) / prm[_SIG_L]) + (1.0 - p) * _ndtr((p_n - margin) / prm[_SIG_N])


@numba.njit(cache=True)
def _usable(prm, p, power, ground):
    return power >= prm[_SENS] and p >= prm[_MIN_LOS] and ground <= prm[_MAX_RANGE]


# --------------------------------------------------------------------------- the viewshed of one pair


@numba.njit(cache=True)
def ray_altitude(padded, m, n, cell_size, col, row, h_a, radius, tx, ty, a_max):
    """[`bvlos.model.viewshed.visible_altitude`][bvlos.model.viewshed.visible_altitude] of one target cell (the same
    rays, the same arithmetic).

    ``radius`` is the Chebyshev radius of the square of ray ends (oversample × the box radius of the tower);
    the target's ray is walked from the tower to it, cells A and B of every column. The walk stops with
    +inf as soon as A exceeds ``a_max`` (A only grows along the walk).
    """
    ox, oy = tx - col, ty - row
    cheb = max(abs(ox), abs(oy))
    if cheb == 0:
        return -np.inf
    xmajor = abs(ox) >= abs(oy)
    major = ox if xmajor else oy
    minor = oy if xmajor else ox
    sign = 1 if major > 0 else -1
    q = (2 * radius * minor + cheb) // (2 * cheb)  # round(R·minor/c), halves up
    aq = abs(q)
    q_sign = -1 if q < 0 else 1
    two_r = 2 * radius
    mx, my = (sign, 0) if xmajor else (0, sign)
    nx_, ny_ = (0, q_sign) if xmajor else (q_sign, 0)
    kappa = cell_size * math.hypot(float(radius), float(q)) / radius
    w = minor * q_sign
    best = -np.inf
    stride = n + 2
    dist = cell_size * math.hypot(float(ox), float(oy))
    for i in range(1, cheb + 1):
        r_a = ((2 * i - 1) * aq + radius) // two_r
        r_b = -(-((2 * i + 1) * aq + radius) // two_r) - 1
        two = r_b != r_a
        u_cross = (r_a + 0.5) * radius / max(aq, 1) if two else i + 0.5
        gx = min(max(col + mx * i + nx_ * r_a, -1), n) + 1
        gy = min(max(row + my * i + ny_ * r_a, -1), m) + 1
        rise = padded[gy * stride + gx] - h_a
        s_a = rise / (kappa * ((i - 0.5) if rise > 0 else u_cross))
        s_b = -np.inf
        if two:
            gx = min(max(col + mx * i + nx_ * r_b, -1), n) + 1
            gy = min(max(row + my * i + ny_ * r_b, -1), m) + 1
            rise = padded[gy * stride + gx] - h_a
            s_b = rise / (kappa * (u_cross if rise > 0 else i + 0.5))
        if i == cheb:
            if two and w == r_b and s_a > best:  # the target is cell B: cell A of its column lies before it
                best = s_a
            break
        if s_a > best or s_b > best:
            best = max(best, s_a, s_b)
            if h_a + dist * best > a_max:
                return np.inf
    if np.isneginf(best):
        return -np.inf
    return h_a + dist * best


# --------------------------------------------------------------------------- the bound of the stopping rule


@numba.njit(cache=True)
def _bounds(prm, h, n_bins, bin_w, g_gain, g_fspl0, g_height, g_hgrp, g_off_lo, g_off_hi, itu_max, per_group):
    """Upper bounds of the expected power of a transmitter at a ground distance in [j·bin_w, (j+1)·bin_w).

    float64 (G, h, n_bins) per distinct transmitter when ``per_group``, else (1, h, n_bins): the maximum
    over them. The last bin reaches to infinity. Over terrain the height difference of a level is
    ``z·ℓ - h_g + δ`` for any ``δ`` in ``[g_off_lo, g_off_hi]`` (the cube's ground minus the tower's): the bounds
    take the best over that range (both 0 over flat ground).
    """
    out = np.full((g_gain.size if per_group else 1, h, n_bins), -np.inf)
    tilt = prm[_TILT]
    for z in range(h):
        alt = (z + 1) * prm[_ELL]
        for j in range(n_bins):
            d_lo = j * bin_w
            d_hi = np.inf if j == n_bins - 1 else (j + 1) * bin_w
            for g in range(g_gain.size):
                dh = alt - g_height[g]
                dh_lo = dh + g_off_lo[g]
                dh_hi = dh + g_off_hi[g]
                # the smallest |Δh| of the range: 0 when it changes sign
                ah = 0.0 if dh_lo <= 0.0 <= dh_hi else min(abs(dh_lo), abs(dh_hi))
                slant = math.sqrt(d_lo * d_lo + ah * ah)
                d = slant if slant > 1.0 else 1.0
                base = g_gain[g] - (g_fspl0[g] + prm[_TEN_N] * math.log10(d))
                if prm[_PATTERN] > 0:
                    # the depression angle is monotone in Δh and in the ground distance: extremes at the corners
                    phi_a = -math.atan2(dh_lo, d_lo) * _RAD2DEG
                    phi_b = -math.atan2(dh_lo, d_hi) * _RAD2DEG
                    phi_c = -math.atan2(dh_hi, d_lo) * _RAD2DEG
                    phi_d = -math.atan2(dh_hi, d_hi) * _RAD2DEG
                    lo, hi = min(phi_a, phi_b, phi_c, phi_d), max(phi_a, phi_b, phi_c, phi_d)
                    phi = min(max(tilt, lo), hi)
                    x = 12.0 * ((phi - tilt) / prm[_BW]) ** 2
                    base -= x if x < prm[_SLA] else prm[_SLA]
                los = prm[_LOS]
                if los == 0:
                    row = itu_max[g_hgrp[g], z]
                    p = row[min(int(math.floor(d_lo * prm[_CKM])), row.size - 1)]
                elif los == 1:
                    if prm[_ANT_REF] > 0:
                        theta = max(abs(math.atan2(dh_lo, d_lo) * _RAD2DEG), abs(math.atan2(dh_hi, d_lo) * _RAD2DEG))
                    else:
                        theta = math.atan2(alt, d_lo) * _RAD2DEG
                    a = prm[_SA]
                    p = 1.0 / (1.0 + a * math.exp(-prm[_SB] * (theta - a)))
                else:
                    p = 1.0
                value = base - min(prm[_ETA_N], p * prm[_ETA_L] + (1.0 - p) * prm[_ETA_N])
                gi = g if per_group else 0
                if value > out[gi, z, j]:
                    out[gi, z, j] = value
    return out


# --------------------------------------------------------------------------- one tile


@numba.njit(cache=True)
def _better(pa, ta, pb, tb):
    """Key order of the ranking: larger power first, then the lower tower."""
    return pa > pb or (pa == pb and ta < tb)


@numba.njit(cache=True)
def _ring(x0, x1, y0, y1, r_lo, r_hi, ell, tcol, trow, bptr, btower, bx0, by0, bsize, nbx, nby, lt, ld):
    """Towers whose ground distance to the tile's cells is in [r_lo, r_hi), sorted by it; returns their count."""
    if np.isinf(r_hi):
        cx0, cx1, cy0, cy1 = 0, nbx - 1, 0, nby - 1
    else:
        reach = int(math.ceil(r_hi / ell)) + 1
        cx0 = max(0, (x0 - reach - bx0) // bsize)
        cx1 = min(nbx - 1, (x1 + reach - bx0) // bsize)
        cy0 = max(0, (y0 - reach - by0) // bsize)
        cy1 = min(nby - 1, (y1 + reach - by0) // bsize)
    count = 0
    for by in range(cy0, cy1 + 1):
        for bx in range(cx0, cx1 + 1):
            b = by * nbx + bx
            for e in range(bptr[b], bptr[b + 1]):
                t = btower[e]
                dx = max(x0 - tcol[t], 0, tcol[t] - x1)
                dy = max(y0 - trow[t], 0, trow[t] - y1)
                d = ell * math.hypot(float(dx), float(dy))
                if d >= r_lo and d < r_hi:
                    lt[count] = t
                    ld[count] = d
                    count += 1
    order = np.argsort(ld[:count])
    lt[:count] = lt[:count][order]
    ld[:count] = ld[:count][order]
    return count


@numba.njit(cache=True, inline="always")
def _active_cubes(x0, y0, nx, nc, n, h, free):
    """The free cubes of the tile (bool (nc, h)), their count per ground cell (int64 (nc,)) and in all."""
    active = np.zeros((nc, h), dtype=np.bool_)
    cell_active = np.zeros(nc, dtype=np.int64)
    n_active = 0
    for c in range(nc):
        g = (y0 + c // nx) * n + x0 + c % nx
        for z in range(h):
            if free[z, g]:
                active[c, z] = True
                cell_active[c] += 1
                n_active += 1
    return active, cell_active, n_active


@numba.njit(cache=True, inline="always")
def _slots(nc, h, k, sens):
    """The k slots of every cube (c, z) of a tile, empty: (cnt, lim, bp, bt, b_los, b_pl, b_pn, b_sl, wp, wt, ws).

    ``cnt`` the towers kept; ``lim`` the power a tower must beat to enter (the sensitivity ``sens``, then the
    k-th best); per slot the expected power ``bp``, tower ``bt`` and budget (``b_los``, ``b_pl``, ``b_pn``,
    ``b_sl``: P_LoS, P_r,LoS, P_r,NLoS, d_S); the weakest kept (the k-th best once ``cnt`` = k): its power
    ``wp``, tower ``wt`` and slot ``ws``.
    """
    cnt = np.zeros((nc, h), dtype=np.int64)
    lim = np.full((nc, h), sens)
    bp = np.empty((nc, h, k))
    bt = np.empty((nc, h, k), dtype=np.int64)
    b_los = np.empty((nc, h, k))
    b_pl = np.empty((nc, h, k))
    b_pn = np.empty((nc, h, k))
    b_sl = np.empty((nc, h, k))
    wp = np.full((nc, h), -np.inf)
    wt = np.full((nc, h), -1, dtype=np.int64)
    ws = np.zeros((nc, h), dtype=np.int64)
    return cnt, lim, bp, bt, b_los, b_pl, b_pn, b_sl, wp, wt, ws


@numba.njit(cache=True)
def _weakest(bp, bt, c, z, k):
    """The slot of the weakest of the k towers kept by cube (c, z) (among equal powers, the highest tower)."""
    w = 0
    for q in range(1, k):
        if _better(bp[c, z, w], bt[c, z, w], bp[c, z, q], bt[c, z, q]):
            w = q
    return w


@numba.njit(cache=True, inline="always")
def _rays_clear(
    obstacles, use_terrain, a_min, t_min, target, padded, m, n, ell, tcol, trow, h_a, radius, x, y, top, surface, pad
):  # fmt: skip
    """(clear, a_min, t_min): whether the ray from the antenna (``h_a`` m, AMSL over terrain) to the cube centre at
    ``target`` clears the obstacle layer (its viewshed altitude ``a_min``) and the terrain (``t_min``), each computed
    when first needed (NaN until then) and returned for the other levels of the column."""
    clear = True
    if obstacles:
        if np.isnan(a_min):  # over terrain ``padded`` holds the obstacle tops in m AMSL
            a_min = ray_altitude(padded, m, n, ell, tcol, trow, h_a, radius, x, y, top)
        clear = target >= a_min
    if clear and use_terrain:
        if np.isnan(t_min):
            t_min = terrain_altitude(surface, pad, tcol, trow, h_a, x, y, top)
        clear = target >= t_min
    return clear, a_min, t_min


@numba.njit(cache=True, inline="always")
def _column(
    c, x, y, count, lt, ld, m, n, h, k, prm, tcol, trow, gain, fspl0, height, hgrp, itu, bstar, bin_w, tgrp, gb,
    gbin_w, padded, vs_radius, active, cell_active, slots, ter,
):  # fmt: skip
    """The cubes above ground cell c = (x, y) of the tile against the ``count`` towers of a ring, nearest first.

    Returns the link budgets evaluated and the cubes found done (no later tower can enter them). Inlined
    into `_tile` (at most 30 arguments: Python passes more as ``*args``, which numba cannot inline).
    ``ter`` = (ground (m·n,), tower ground (T,), surface (rows, cols), pad): the terrain, zeros over flat ground.
    """
    cnt, lim, bp, bt, b_los, b_pl, b_pn, b_sl, wp, wt, ws = slots
    ground_amsl, tower_ground, surface, pad = ter
    ell = prm[_ELL]
    max_range = prm[_MAX_RANGE]
    obstacles = prm[_LOS] == 2
    use_terrain = prm[_TERRAIN] > 0
    gc = ground_amsl[y * n + x]  # the ground of this column, m AMSL (0 over flat ground)
    top = gc + h * ell  # the column's top level, m AMSL
    n_gbins = gb.shape[1]
    n_bins = bstar.shape[0]
    evaluations = 0
    done = 0
    for j in range(count):
        t = lt[j]
        b = min(int(ld[j] * (1.0 - 1e-12) / bin_w), n_bins - 1)
        dx = float(x - tcol[t])
        dy = float(y - trow[t])
        ground = ell * math.hypot(dx, dy)
        in_range = ground <= max_range
        g2 = dx**2 + dy**2
        hg = hgrp[t]
        tg = tgrp[t]
        jb = min(int(ground / gbin_w), n_gbins - 1)
        a_min = np.nan  # the viewshed altitude A of this (ground cell, tower), when first needed
        t_min = np.nan  # the altitude the ray clears the terrain at, m AMSL, when first needed
        offset = gc - tower_ground[t]  # Δh = z·ℓ - h_t + offset (0 over flat ground)
        for z in range(h):
            if not active[c, z]:
                continue
            need = lim[c, z]
            if bstar[b, z] + _GUARD_DB < need:  # no tower from here on can enter: this cube is done
                active[c, z] = False
                cell_active[c] -= 1
                done += 1
                continue
            if not in_range or gb[tg, jb, z] < need:
                continue
            alt = (z + 1) * ell
            dh = (alt - height[t]) + offset
            evaluations += 1
            p, p_l, p_n, power, slant = _budget(prm, g2, ground, alt, dh, gain[t], fspl0[t], itu, hg, z, True)
            if obstacles or use_terrain:
                # the two states: as computed (line of sight with probability p; p = 1 under the obstacle layer) or
                # blocked (p = 0, power p_n); the rays decide only when one of them could enter
                full = cnt[c, z] == k
                in_a = _usable(prm, p, power, ground) and (not full or _better(power, t, wp[c, z], wt[c, z]))
                nlos_in = _usable(prm, 0.0, p_n, ground) and (not full or _better(p_n, t, wp[c, z], wt[c, z]))
                if not (in_a or nlos_in):
                    continue
                clear, a_min, t_min = _rays_clear(
                    obstacles, use_terrain, a_min, t_min, alt + gc, padded, m, n, ell, tcol[t], trow[t],
                    height[t] + tower_ground[t], vs_radius[t], x, y, top, surface, pad,
                )  # fmt: skip
                if not clear:
                    p, p_l, p_n, power, slant = _budget(prm, g2, ground, alt, dh, gain[t], fspl0[t], itu, hg, z, False)
            if not _usable(prm, p, power, ground):
                continue
            # keep the k best in place
            if cnt[c, z] < k:
                s = cnt[c, z]
                cnt[c, z] += 1
            elif _better(power, t, wp[c, z], wt[c, z]):
                s = ws[c, z]
            else:
                continue
            bp[c, z, s], bt[c, z, s] = power, t
            b_los[c, z, s], b_pl[c, z, s], b_pn[c, z, s], b_sl[c, z, s] = p, p_l, p_n, slant
            if cnt[c, z] == k:
                w = _weakest(bp, bt, c, z, k)
                ws[c, z], wp[c, z], wt[c, z] = w, bp[c, z, w], bt[c, z, w]
                lim[c, z] = max(lim[c, z], wp[c, z])
        if cell_active[c] == 0:
            break
    return evaluations, done


@numba.njit(cache=True)
def _write_tile(x0, y0, nx, nc, n, h, k, mn, prm, slots, out_count, out_tower, out_link, out_power, out_clear):
    """The kept towers of every cube of the tile, increasing, with their link, into the (cube, k) tables."""
    cnt, lim, bp, bt, b_los, b_pl, b_pn, b_sl, wp, wt, ws = slots
    obstacles = prm[_LOS] == 2
    for c in range(nc):
        g = (y0 + c // nx) * n + x0 + c % nx
        for z in range(h):
            f = z * mn + g
            q = cnt[c, z]
            out_count[f] = q
            for r in range(q):  # selection (k is small)
                s = -1
                for u in range(q):
                    if bt[c, z, u] >= 0 and (s < 0 or bt[c, z, u] < bt[c, z, s]):
                        s = u
                out_tower[f * k + r] = bt[c, z, s]
                out_power[f * k + r] = bp[c, z, s]
                out_link[f * k + r] = _reliability(prm, b_los[c, z, s], b_pl[c, z, s], b_pn[c, z, s], b_sl[c, z, s])
                if obstacles:
                    out_clear[f * k + r] = b_los[c, z, s] == 1.0
                bt[c, z, s] = -1


@numba.njit(cache=True)
def _tile(
    x0, y0, tile, n, m, h, k, free, prm, tcol, trow, gain, fspl0, height, hgrp, itu, bstar, bin_w, tgrp, gb,
    gbin_w, bptr, btower, bx0, by0, bsize, nbx, nby, max_d, padded, vs_radius,
    out_count, out_tower, out_link, out_power, out_clear, lt, ld, ter,
):  # fmt: skip
    """The k strongest towers of every cube of one tile; returns the link budgets evaluated.

    Per cube (c, z) of the tile, ``lim`` is the power a tower must beat to enter (the sensitivity, then
    the k-th best once k are kept); the cube is done at the first tower whose ``bstar`` bound falls below
    it, and a tower whose own ``gb`` bound is below it is skipped. Under the obstacle layer (line of sight
    mode 2) the viewshed of a (ground cell, tower) is computed when a level first needs it: when the
    tower could enter in one of the two states. The steps: the slots (`_slots`) and the free cubes
    (`_active_cubes`), then ring by ring of towers (`_ring`) the cubes of each ground cell
    (`_column`), then the kept towers written out (`_write_tile`). The first three are inlined
    (numba ``inline="always"``): the slot arrays stay local to this function, as the hot loop needs.
    """
    x1 = min(x0 + tile, n) - 1
    y1 = min(y0 + tile, m) - 1
    nx = x1 - x0 + 1
    nc = nx * (y1 - y0 + 1)
    ell = prm[_ELL]
    slots = _slots(nc, h, k, prm[_SENS])
    active, cell_active, n_active = _active_cubes(x0, y0, nx, nc, n, h, free)
    evaluations = 0
    r_lo, r_hi = 0.0, _FIRST_RING_CELLS * ell
    # the last ring ends just past max_d (no tower farther from the tile's cells reaches one of them): the towers beyond
    # the range are never listed
    last_hi = max_d * (1.0 + 1e-9) + 1e-6
    while n_active > 0:
        if r_hi >= last_hi:
            r_hi = last_hi
        count = _ring(x0, x1, y0, y1, r_lo, r_hi, ell, tcol, trow, bptr, btower, bx0, by0, bsize, nbx, nby, lt, ld)
        for c in range(nc):
            if cell_active[c] == 0:
                continue
            e, done = _column(
                c, x0 + c % nx, y0 + c // nx, count, lt, ld, m, n, h, k, prm, tcol, trow, gain, fspl0, height, hgrp,
                itu, bstar, bin_w, tgrp, gb, gbin_w, padded, vs_radius, active, cell_active, slots, ter,
            )  # fmt: skip
            evaluations += e
            n_active -= done
        if r_hi == last_hi:
            break
        r_lo, r_hi = r_hi, 2.0 * r_hi
    _write_tile(x0, y0, nx, nc, n, h, k, m * n, prm, slots, out_count, out_tower, out_link, out_power, out_clear)
    return evaluations


@numba.njit(cache=True, nogil=True)
def _run(
    first, step, tile, n, m, h, k, free, prm, tcol, trow, gain, fspl0, height, hgrp, itu, bstar, bin_w, tgrp, gb,
    gbin_w, bptr, btower, bx0, by0, bsize, nbx, nby, max_d, padded, vs_radius,
    out_count, out_tower, out_link, out_power, out_clear, ter,
):  # fmt: skip
    """Tiles ``first, first + step, ...`` (a tile writes only its own cubes); returns the link budgets evaluated.

    One thread runs each ``first`` of ``range(step)`` (`_run_tiles`), without the GIL: as parallel as numba's
    ``prange`` was, and compiled as a plain loop (with ``parallel=True`` this loop's own compilation took about 3.5
    times as long, about 4 s more of the physical model's first run on an idle machine; pipeline/bench_compile.py).
    """
    tiles_x = -(-n // tile)
    n_tiles = tiles_x * (-(-m // tile))
    evaluations = 0
    lt = np.empty(tcol.size, dtype=np.int64)  # scratch of `_tile`, per thread
    ld = np.empty(tcol.size)
    for i in range(first, n_tiles, step):
        evaluations += _tile(
            (i % tiles_x) * tile, (i // tiles_x) * tile, tile, n, m, h, k, free, prm, tcol, trow, gain, fspl0,
            height, hgrp, itu, bstar, bin_w, tgrp, gb, gbin_w, bptr, btower, bx0, by0, bsize, nbx, nby, max_d,
            padded, vs_radius, out_count, out_tower, out_link, out_power, out_clear, lt, ld, ter,
        )  # fmt: skip
    return evaluations


def _run_tiles(n_tiles: int, *args: object) -> int:
    """`_run` on ``numba.get_num_threads()`` threads (at most one per tile), the tiles interleaved (tile i on thread
    i mod threads: the dense tiles of a city centre spread over the threads); returns the link budgets evaluated."""
    threads = max(1, min(numba.get_num_threads(), n_tiles))
    if threads == 1:
        return int(_run(0, 1, *args))
    with ThreadPoolExecutor(max_workers=threads, thread_name_prefix="bvlos-tiles") as pool:
        return sum(int(e) for e in pool.map(lambda first: _run(first, threads, *args), range(threads)))


@numba.njit(cache=True)
def compact_slots(out_count, k, tower, link, power, clear, with_clear):
    """Move the filled slots of the (cube, k) tables to their fronts, in cube order; returns indptr. ``clear``: a
    fourth table moved with them when ``with_clear`` (the clear flags here, the SINR in `bvlos.model.aerial`)."""
    indptr = np.zeros(out_count.size + 1, dtype=np.int64)
    w = 0
    for f in range(out_count.size):
        for r in range(out_count[f]):
            tower[w] = tower[f * k + r]
            link[w] = link[f * k + r]
            power[w] = power[f * k + r]
            if with_clear:
                clear[w] = clear[f * k + r]
            w += 1
        indptr[f + 1] = w
    return indptr


# --------------------------------------------------------------------------- the driver


def ray_layout(
    obstacles: NDArray[np.float64], terrain: LinkTerrain | None, tc: NDArray[np.int64], tr: NDArray[np.int64]
) -> tuple[NDArray[np.float64], NDArray[np.int64]]:
    """The obstacle tops as [`ray_altitude`][bvlos.model.strongest.ray_altitude] walks them, and each tower's ray
    radius: float64 ((m + 2)·(n + 2) + 1,) with a border of open ground and a last -inf entry (as
    [`bvlos.model.viewshed.Viewshed`][bvlos.model.viewshed.Viewshed]), heights above ground, or over terrain the tops
    in m AMSL on the ground of their cell (-inf where none: the terrain has its own rays); int64 (T,)."""
    m, n = obstacles.shape
    padded = np.zeros((m + 2) * (n + 2) + 1)
    padded[:-1].reshape(m + 2, n + 2)[1:-1, 1:-1] = obstacles
    padded[-1] = -np.inf
    if terrain is not None:
        padded[:] = -np.inf
        padded[:-1].reshape(m + 2, n + 2)[1:-1, 1:-1] = np.where(obstacles > 0, terrain.ground + obstacles, -np.inf)
    box_radius = np.maximum.reduce([np.abs(tc), np.abs(tc - (n - 1)), np.abs(tr), np.abs(tr - (m - 1))])
    return padded, (box_radius * OVERSAMPLE).astype(np.int64)


def _parameters(model: PhysicalLink, cell_size: float) -> NDArray[np.float64]:
    prm = np.zeros(_N_PRM)
    prm[_ELL] = cell_size
    prm[_TEN_N] = 10.0 * model.path_loss_exponent
    prm[_ETA_L], prm[_ETA_N] = model.excess_db
    prm[_SENS] = model.sensitivity_dbm
    prm[_MIN_LOS] = model.min_los_probability
    prm[_MAX_RANGE] = np.inf if model.max_range_m is None else model.max_range_m
    prm[_PATTERN] = model.antenna_pattern == "3gpp"
    prm[_TILT], prm[_BW], prm[_SLA] = model.downtilt_deg, model.vertical_beamwidth_deg, model.side_lobe_db
    prm[_LOS] = _LOS_MODES[model.line_of_sight]
    prm[_ANT_REF] = model.elevation_reference == "antenna"
    prm[_SA], prm[_SB] = model.s_curve_ab
    alpha, beta, gamma = model.itu_abg
    prm[_CKM] = math.sqrt(alpha * beta) / 1000.0
    prm[_REL] = _REL_MODES.get(model.reliability, 0)
    prm[_MARGIN], prm[_SCALE] = model.margin_db, model.scale_db
    prm[_SIG_L], prm[_SIG_N] = model.shadowing_los_db, model.shadowing_nlos_db
    return prm


def _itu_tables(
    model: PhysicalLink, heights: NDArray[np.float64], h: int, cell_size: float, max_ground: float
) -> tuple[NDArray[np.float64], NDArray[np.float64], NDArray[np.int64]]:
    """ITU-R P.1410 P_LoS per (antenna height, level, building count), its suffix maximum over the count, and
    the height group of each tower; a (1, h, 1) table of ones when the model does not use it."""
    if model.line_of_sight != "itu_p1410":
        ones = np.ones((1, h, 1))
        return ones, ones, np.zeros(heights.size, dtype=np.int64)
    alpha, beta, gamma = model.itu_abg
    per_km = math.sqrt(alpha * beta)
    values, group = np.unique(heights, return_inverse=True)
    if per_km == 0 or gamma <= 0:
        ones = np.ones((values.size, h, 1))
        return ones, ones, group.reshape(-1).astype(np.int64)
    n_max = int(math.floor(max_ground * (per_km / 1000.0))) + 2
    table, suffix = _itu_table(tuple(values.tolist()), h, float(cell_size), n_max, float(gamma))
    return table.copy(), suffix.copy(), group.reshape(-1).astype(np.int64)


@functools.lru_cache(maxsize=64)
def _itu_table(
    heights: tuple[float, ...], h: int, cell_size: float, n_max: int, gamma: float
) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """The tables of `_itu_tables` for distinct antenna heights, remembered: the tiles of a region's window mostly
    share them (their callers get copies)."""
    h_tx = np.repeat(np.asarray(heights, dtype=float), h)
    h_rx = np.tile(np.arange(1, h + 1) * cell_size, len(heights))
    table = itu_los_table(h_tx, h_rx, n_max, gamma).reshape(len(heights), h, n_max + 1)
    suffix = np.maximum.accumulate(table[:, :, ::-1], axis=2)[:, :, ::-1]
    return np.ascontiguousarray(table), np.ascontiguousarray(suffix)


#: Entries of the per-transmitter bound table (float32); coarser distance bins beyond it.
_GROUP_TABLE = 1 << 23


def _bound_tables(prm, h, cell_size, max_d, gain, fspl0, height, hgrp, itu_max, tground, ground_range):  # type: ignore[no-untyped-def]
    """The bounds of the stopping rule and of the per-pair screen.

    ``tground`` float64 (T,): the ground under each antenna, m AMSL; ``ground_range`` (lowest, highest) ground of the
    box's columns, m AMSL (all zeros over flat ground).

    Returns ``bin_w``, ``bstar`` (float64 (n_bins, h): the largest power of any transmitter at a ground
    distance ≥ j·bin_w), the transmitter group of each tower (int64 (T,)), ``gb`` (float32 (G, n_g, h):
    the largest power of group g in each bin of ``gbin_w`` metres, rounded up) and ``gbin_w``.
    """
    keys = np.stack([gain, fspl0, height, hgrp.astype(float), tground], axis=1)
    uniq, tgrp = unique_rows(keys)
    off_lo = ground_range[0] - uniq[:, 4]
    off_hi = ground_range[1] - uniq[:, 4]
    g_args = (
        uniq[:, 0].copy(), uniq[:, 1].copy(), uniq[:, 2].copy(), uniq[:, 3].astype(np.int64), off_lo, off_hi, itu_max
    )  # fmt: skip
    bin_w = float(cell_size)
    n_bins = int(max_d / bin_w) + 2
    factor = max(1, math.ceil(uniq.shape[0] * h * n_bins / _GROUP_TABLE))
    gbin_w = bin_w * factor
    gb64 = _bounds(prm, h, int(max_d / gbin_w) + 2, gbin_w, *g_args, True)
    bstar = gb64.max(axis=0) if factor == 1 else _bounds(prm, h, n_bins, bin_w, *g_args, False)[0]
    bstar = np.ascontiguousarray(np.maximum.accumulate(bstar[:, ::-1], axis=1)[:, ::-1].T)  # (n_bins, h), ≥ j·bin_w
    gb = np.ascontiguousarray((gb64 + 1e-3).astype(np.float32).transpose(0, 2, 1))  # (G, n_g, h); +1e-3 dB
    # keeps it a bound in float32 (steps of ~1e-5 dB at these magnitudes)
    del gb64
    return bin_w, bstar, tgrp.reshape(-1).astype(np.int64), gb, gbin_w


def unique_rows(keys: NDArray[np.float64]) -> tuple[NDArray[np.float64], NDArray[np.int64]]:
    """The distinct rows of a float (N, K) array in lexicographic order, and the index of each row's among them:
    ``np.unique(keys, axis=0, return_inverse=True)``, by one ``lexsort`` (several times faster on a tile's towers)."""
    if keys.shape[0] == 0:
        return keys[:0].copy(), np.zeros(0, dtype=np.int64)
    order = np.lexsort(keys.T[::-1])
    ranked = keys[order]
    new = np.ones(keys.shape[0], dtype=bool)
    new[1:] = np.any(ranked[1:] != ranked[:-1], axis=1)
    inverse = np.empty(keys.shape[0], dtype=np.int64)
    inverse[order] = np.cumsum(new) - 1
    return ranked[new], inverse


def cube_links(
    free: NDArray[np.bool_],
    tower_col: ArrayLike,
    tower_row: ArrayLike,
    transmitters: Transmitters,
    cell_size: float,
    model: PhysicalLink = PhysicalLink(),  # noqa: B008 (a frozen dataclass, immutable)
    *,
    obstacles: NDArray[np.floating] | None = None,
    tile: int = 8,
    terrain: LinkTerrain | None = None,
) -> CubeLinks:
    """The ``model.max_towers`` strongest usable towers of every free cube, with their link reliability.

    Parameters
    ----------
    free
        bool, shape (h, m, n): the free cubes.
    tower_col, tower_row
        int (T,): ground cells of the towers (may lie outside the box).
    transmitters
        the transmitter of each tower (T,), antenna heights as used (rooftops included).
    cell_size
        ℓ, metres.
    model
        the link parameters.
    obstacles
        float (m, n): obstacle tops, metres; needed when ``model.line_of_sight = "obstacles"``.
    tile
        ground cells per side of a tile (the unit of work that shares one sorted tower list).
    terrain
        the terrain under the box and the towers ([`bvlos.model.terrain_link`][bvlos.model.terrain_link]): absolute
        heights in the geometry, rays tested against the terrain. None: flat ground. Only on the fast path
        (raises [`InputError`][bvlos.errors.InputError] otherwise).

    Returns
    -------
    CubeLinks
        the pairs of [`bvlos.model.pairs.candidate_pairs`][bvlos.model.pairs.candidate_pairs] with the L and ``P̄_r`` of
        [`bvlos.model.radio.physical_link`][bvlos.model.radio.physical_link] (float32), grouped by cube, towers
        increasing.

    Notes
    -----
    See the module docstring for the algorithm, its exactness, memory and cost. Where
    [`fast_path`][bvlos.model.strongest.fast_path] does not hold, every pair is enumerated
    ([`bvlos.model.enumeration.enumerate_pairs`][bvlos.model.enumeration.enumerate_pairs]), then its link computed
    ([`physical_link`][bvlos.model.radio.physical_link]).
    """
    free = np.asarray(free, dtype=bool)
    if free.ndim != 3:
        raise ValueError(f"free must be a (h, m, n) bool array, not shape {free.shape}")
    if model.scenario is not None:
        raise ValueError("a 3GPP model (scenario set) takes bvlos.model.aerial.aerial_links, not cube_links")
    h, m, n = free.shape
    tc, tr = check_towers(tower_col, tower_row, transmitters)
    layer = obstacle_layer(model, obstacles, (m, n))
    if not fast_path(model):
        if terrain is not None:
            raise InputError(
                "terrain: links over terrain need the nearest-first ranking of [link]: set max_towers and "
                f'visibility = "sensitivity" (got max_towers = {model.max_towers}, visibility = "{model.visibility}")'
            )
        return _enumerated_links(free, tc, tr, transmitters, cell_size, model, layer)
    if terrain is not None and (terrain.ground.shape != (m, n) or terrain.tower_ground.shape != tc.shape):
        raise ValueError(
            f"terrain: ground {terrain.ground.shape} and tower_ground {terrain.tower_ground.shape} for a box of "
            f"{(m, n)} ground cells and {tc.size} towers"
        )
    return _nearest_first(free, tc, tr, transmitters, cell_size, model, layer, tile, terrain)


def _nearest_first(
    free: NDArray[np.bool_],
    tc: NDArray[np.int64],
    tr: NDArray[np.int64],
    transmitters: Transmitters,
    cell_size: float,
    model: PhysicalLink,
    obstacles: NDArray[np.float64] | None,
    tile: int,
    terrain: LinkTerrain | None = None,
) -> CubeLinks:
    """The fast path of [`cube_links`][bvlos.model.strongest.cube_links], on checked inputs: the bound tables, the tower
    buckets, the tiles."""
    h, m, n = free.shape
    k = int(model.max_towers)  # type: ignore[arg-type]
    n_cubes = h * m * n
    if tc.size == 0 or n_cubes == 0:
        empty = np.zeros(0)
        return CubeLinks(
            (h, m, n), np.zeros(n_cubes + 1, np.int64), empty.astype(np.int32), empty.astype(np.float32),
            empty.astype(np.float32), np.zeros(0, bool) if model.line_of_sight == "obstacles" else None,
        )  # fmt: skip

    # transmitters: the gains and the free-space loss at 1 m as radio.received_power computes them
    eirp = transmitters.tx_power_dbm - transmitters.reference_offset_db + transmitters.antenna_gain_dbi
    gain = eirp + (model.rx_gain_dbi - model.losses_db)
    bands, band = np.unique(np.asarray(transmitters.frequency_mhz, dtype=float), return_inverse=True)
    # one scalar call per band, not one array call: each tower's loss keeps the bits of the scalar call it had
    fspl0 = np.array([free_space_path_loss_db(1.0, f) for f in bands], dtype=float)[band.reshape(-1)]
    height = np.ascontiguousarray(transmitters.antenna_height_m, dtype=float)
    far_x = np.maximum(np.abs(tc), np.abs(tc - (n - 1))).max()
    far_y = np.maximum(np.abs(tr), np.abs(tr - (m - 1))).max()
    max_ground = cell_size * math.hypot(float(far_x), float(far_y))
    max_d = max_ground if model.max_range_m is None else min(max_ground, float(model.max_range_m))
    itu, itu_max, hgrp = _itu_tables(model, height, h, cell_size, max_d)
    prm = _parameters(model, cell_size)
    if terrain is None:
        ground_amsl, tground = np.zeros(m * n), np.zeros(tc.size)
        surface, pad, ground_range = np.zeros((1, 1)), 0, (0.0, 0.0)
    else:
        prm[_TERRAIN] = 1.0
        ground_amsl = np.ascontiguousarray(terrain.ground, dtype=float).reshape(-1)
        tground = np.ascontiguousarray(terrain.tower_ground, dtype=float)
        surface, pad = np.ascontiguousarray(terrain.surface, dtype=float), int(terrain.pad)
        ground_range = (float(ground_amsl.min()), float(ground_amsl.max()))
    ter = (ground_amsl, tground, surface, pad)

    bin_w, bstar, tgrp, gb, gbin_w = _bound_tables(
        prm, h, cell_size, max_d, gain, fspl0, height, hgrp, itu_max, tground, ground_range
    )

    # grid buckets of the towers, one per tile
    bsize = int(tile)
    bx0, by0 = int(min(tc.min(), 0)), int(min(tr.min(), 0))
    nbx = int((max(tc.max(), n - 1) - bx0) // bsize + 1)
    nby = int((max(tr.max(), m - 1) - by0) // bsize + 1)
    bucket = ((tr - by0) // bsize) * nbx + (tc - bx0) // bsize
    btower = np.argsort(bucket, kind="stable").astype(np.int64)
    bptr = np.zeros(nbx * nby + 1, dtype=np.int64)
    np.cumsum(np.bincount(bucket, minlength=nbx * nby), out=bptr[1:])

    free2 = np.ascontiguousarray(free.reshape(h, m * n))
    use_obstacles = model.line_of_sight == "obstacles"
    if use_obstacles:
        assert obstacles is not None
        padded, vs_radius = ray_layout(obstacles, terrain, tc, tr)
    else:
        padded, vs_radius = np.zeros(1), np.zeros(1, dtype=np.int64)
    out_count = np.zeros(n_cubes, dtype=np.int32)
    out_tower = np.empty(n_cubes * k, dtype=np.int32)
    out_link = np.empty(n_cubes * k, dtype=np.float32)
    out_power = np.empty(n_cubes * k, dtype=np.float32)
    out_clear = np.zeros(n_cubes * k if use_obstacles else 1, dtype=bool)
    evaluations = _run_tiles(
        -(-n // tile) * (-(-m // tile)), tile, n, m, h, k, free2, prm, tc, tr, gain, fspl0, height, hgrp, itu, bstar,
        bin_w, tgrp, gb, gbin_w, bptr, btower, bx0, by0, bsize, nbx, nby, max_d, padded, vs_radius,
        out_count, out_tower, out_link, out_power, out_clear, ter,
    )  # fmt: skip
    indptr = compact_slots(out_count, k, out_tower, out_link, out_power, out_clear, use_obstacles)
    n_pairs = int(indptr[-1])
    for a in (out_tower, out_link, out_power) + ((out_clear,) if use_obstacles else ()):
        a.resize(n_pairs, refcheck=False)  # shrinks in place: no copy of the pairs
    log.info(
        "physical link pairs: %s (cube, tower) pairs over %s cubes from %s towers, %s link budgets evaluated",
        f"{n_pairs:,}", f"{int(np.count_nonzero(out_count)):,}", f"{tc.size:,}", f"{evaluations:,}",
    )  # fmt: skip
    return CubeLinks(
        shape3d=(h, m, n), indptr=indptr, tower=out_tower, link=out_link, power_dbm=out_power,
        clear=out_clear if use_obstacles else None, evaluations=int(evaluations),
    )  # fmt: skip


def _enumerated_links(
    free: NDArray[np.bool_],
    tc: NDArray[np.int64],
    tr: NDArray[np.int64],
    transmitters: Transmitters,
    cell_size: float,
    model: PhysicalLink,
    obstacles: NDArray[np.float64] | None,
) -> CubeLinks:
    """Models outside the fast path of [`cube_links`][bvlos.model.strongest.cube_links]: every pair enumerated, then its
    link."""
    h, m, n = free.shape
    pairs = enumerate_pairs(free, tc, tr, transmitters, cell_size, model, obstacles=obstacles)
    links = physical_link((h, m, n), pairs.cell, pairs.tower, tc, tr, transmitters, cell_size, model, clear=pairs.clear)
    keep = links.usable
    cell = pairs.cell[keep]
    indptr = np.zeros(h * m * n + 1, dtype=np.int64)
    np.cumsum(np.bincount(cell, minlength=h * m * n), out=indptr[1:])
    return CubeLinks(
        shape3d=(h, m, n),
        indptr=indptr,
        tower=pairs.tower[keep].astype(np.int32),
        link=links.link[keep].astype(np.float32),
        power_dbm=links.power_dbm[keep].astype(np.float32),
        clear=None if pairs.clear is None else pairs.clear[keep],
        evaluations=int(pairs.cell.size),
    )
