"""The cellular link as an aerial modem sees it: the 3GPP aerial channel with interference (``[link] model = "3gpp"``).

For a drone in cube ``c`` (ground distance ``d_2D``, slant distance ``d_3D``, height ``h_UT = z·ℓ`` above its
ground) and a site ``t`` (antenna ``h_BS`` above its ground, carrier frequency ``f_c``), with the formulas of
[`bvlos.model.threegpp`][bvlos.model.threegpp] for the area's scenario (TR 36.777 Annex B over TR 38.901):

- **line of sight** with probability ``P_LoS(d_2D, h_UT)`` (Table B-1), independently per site;
- **received power** of the site's best sector in each state, a normal variable in dBm::

      S_LoS|NLoS = P_t - O_ref + G(φ, θ) + G_r - L_sys - PL_LoS|NLoS(d_3D),   σ = σ_SF,LoS|NLoS(h_UT)

  with ``G`` the 3GPP sector gain (element pattern in a vertical array of ``array_elements`` with electrical
  downtilt) of the sector that sees the cube best (``φ`` off its azimuth, ``θ`` the zenith angle from the
  antenna); a site without azimuths is taken to turn its best sector to the drone (``φ = 0``);
- **interference**: every other site of the same carrier within ``interference_range_m``, all its sectors, at
  full power times ``interference_load``; its power ``I_k`` is the mixture of the two states (log-normal
  shadowing, independent per site). The sum ``N + load·Σ I_k`` is replaced by the log-normal of the same mean
  and variance (Fenton-Wilkinson), ``N`` the thermal noise of the reference signal's bandwidth;
- **the serving site's other sectors** share its shadowing and line of sight, so they add a fixed fraction
  ``r = Σ_{s ≠ best} g_s / g_best`` of the signal: ``S / (N + load·(r·S + I)) ≥ γ`` exactly when
  ``S / (N + load·I) ≥ γ / (1 - γ·load·r)`` (never when ``γ·load·r ≥ 1``);
- **link reliability** ``L = P_LoS·Φ((μ_LoS - μ_I - γ'_dB)/√(σ_LoS² + σ_I²)) + (1 - P_LoS)·Φ(...NLoS)``,
  the probability that the SINR stays at or above ``γ = sinr_threshold_db + margin_db``, with the log-normal of the
  interference fitted once for each line-of-sight state of the strongest interferer (evaluated cube by cube) and
  the two mixed by its P_LoS: one log-normal for a sum of two-state interferers is too heavy-tailed low down. The
  pair's median SINR solves the same mixture for ``L = ½``. Cubes stay independent along a route, as under every
  model: an approximation, since shadowing is correlated over tens of metres.

A site serves a cube only within ``min(max_range_m, validity)`` (TR 36.777: 4 km UMa/UMi-AV, 10 km RMa-AV)
and when the expected power ``P̄ = P_LoS·S_LoS + (1 - P_LoS)·S_NLoS`` reaches ``sensitivity_dbm``; the
``max_towers`` of largest ``P̄`` are kept (ties: the lower tower index). Beyond the validity distance a site
still interferes, on the same formulas extrapolated, up to ``interference_range_m``.

Algorithm
---------
The ground is cut into tiles of ``TILE × TILE`` (8 × 8) cells, in parallel. For a tile, the sites within
``NEAR_M`` (200 m) of its rectangle are evaluated for every cube, and so are, per level, the ``2·max_towers`` other
sites of largest P̄ at the tile's centre (the candidate servers from afar). Every other site within
``interference_range_m`` comes from a lattice of points every ``TILE`` cells, holding the interference of all sites
(mean and variance, per level and carrier), less those evaluated cube by cube, bilinearly interpolated to each cube
(on a 1.2 km box of 60 sites: within 1 dB of the exact sum for every pair, 0.05 dB on average). A site without
azimuths on flat ground is read from tables of its transmitter class over a log-spaced distance grid (linear in ln
d); a site with azimuths, or any site over terrain near the cube, is evaluated exactly. The lattice is on flat
ground.

What is cut off
---------------
For every tile the power the sites beyond ``interference_range_m`` could add is bounded from above (every
one in line of sight in free space at its nearest distance to the tile, at the array's boresight gain, with
the mean of the largest shadowing); [`aerial_links`][bvlos.model.aerial.aerial_links] returns the largest
bound over the tiles relative to the noise and logs it.
"""

from __future__ import annotations

import logging
import math
from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass

import numba
import numpy as np
from numpy.typing import ArrayLike, NDArray

from bvlos.config.parameters import SCENARIO_RANGE_M, PhysicalLink
from bvlos.model.enumeration import obstacle_layer
from bvlos.model.radio import check_towers
from bvlos.model.strongest import CubeLinks, compact_slots, ray_altitude, ray_layout
from bvlos.model.terrain_link import LinkTerrain, terrain_altitude
from bvlos.model.threegpp import (
    SCENARIOS,
    array_factor_db,
    element_gain_dbi,
    los_probability,
    path_loss_los_db,
    path_loss_nlos_db,
    shadow_sigma_db,
)
from bvlos.model.transmitters import Transmitters
from bvlos.threads import PARALLEL_KERNELS

log = logging.getLogger(__name__)

#: Ground cells per side of a tile.
TILE = 8
#: Sites within this ground distance of a tile's rectangle are evaluated cube by cube, metres.
NEAR_M = 200.0
_A = math.log(10.0) / 10.0  # dB -> natural log units
_ITERATIONS = 12
#: Far sites promoted to exact candidate servers per tile and level, per kept tower.
_PROMOTE = 2
#: Points of the log-spaced distance grid of the far-field tables.
_GRID = 2048

# indices of the scalars of the parameter vector
_ELL, _CODE, _NEL, _SENS, _SERVE, _IRANGE, _LOAD, _RXG, _NEAR, _STEP, _FLAT, _VIEW, _N_PRM = range(13)


@dataclass(frozen=True)
class AerialLinks:
    """[`CubeLinks`][bvlos.model.strongest.CubeLinks] of the 3GPP model, with the per-pair median SINR.

    Attributes
    ----------
    links
        the pairs (tower, L = P(SINR ≥ threshold), expected RSRP ``P̄`` dBm), grouped by cube.
    sinr_db
        float32 (P,): median SINR of each pair, dB.
    omitted_db
        the largest bound, over the tiles, of the interference from sites beyond ``interference_range_m``,
        in dB relative to the noise (-inf when none is omitted).
    """

    links: CubeLinks
    sinr_db: NDArray[np.float32]
    omitted_db: float


@numba.njit(cache=True)
def _phi(x):
    """Standard normal CDF."""
    return 0.5 * math.erfc(-x / math.sqrt(2.0))


@numba.njit(cache=True)
def _wrap(angle):
    """Degrees into (-180, 180]."""
    a = (angle + 180.0) - 360.0 * math.floor((angle + 180.0) / 360.0)
    return a - 180.0


@numba.njit(cache=True)
def _gains(bearing, theta, az, n_az, tilt, n_el):
    """(best sector gain dBi, r = other sectors' gain over the best's, linear) toward a cube."""
    af = array_factor_db(theta, tilt, n_el)
    if n_az == 0:
        return element_gain_dbi(0.0, theta) + af, 0.0
    best = -1e300
    total = 0.0
    for s in range(n_az):
        g = element_gain_dbi(_wrap(bearing - az[s]), theta) + af
        total += 10.0 ** (g / 10.0)
        if g > best:
            best = g
    return best, max(total / 10.0 ** (best / 10.0) - 1.0, 0.0)


@numba.njit(cache=True)
def _site(code, d2d, dh, h_ut, h_bs, fc, base, bearing, az, n_az, tilt, n_el):
    """One site toward one cube: (P_LoS, S_LoS, S_NLoS dBm, σ_LoS, σ_NLoS dB, r, E[I], Var[I], E[I | LoS],
    E[I | NLoS]) with I the power of all its sectors, mW."""
    d3d = math.sqrt(d2d * d2d + dh * dh)
    theta = math.degrees(math.atan2(d2d, dh))
    g, r = _gains(bearing, theta, az, n_az, tilt, n_el)
    p = los_probability(code, d2d, h_ut)
    s_l = base + g - path_loss_los_db(code, d2d, d3d, h_bs, h_ut, fc)
    s_n = base + g - path_loss_nlos_db(code, d2d, d3d, h_bs, h_ut, fc)
    sig_l = shadow_sigma_db(code, True, d2d, d3d, h_bs, h_ut, fc)
    sig_n = shadow_sigma_db(code, False, d2d, d3d, h_bs, h_ut, fc)
    site = 10.0 * math.log10(1.0 + r)  # all the site's sectors over its best one
    u_l, u_n = _A * (s_l + site), _A * (s_n + site)
    v_l, v_n = (_A * sig_l) ** 2, (_A * sig_n) ** 2
    e_l, e_n = math.exp(u_l + v_l / 2.0), math.exp(u_n + v_n / 2.0)
    mean = p * e_l + (1.0 - p) * e_n
    second = p * e_l * e_l * math.exp(v_l) + (1.0 - p) * e_n * e_n * math.exp(v_n)
    return p, s_l, s_n, sig_l, sig_n, r, mean, max(second - mean * mean, 0.0), e_l, e_n


@numba.njit(cache=True)
def _lognormal_db(mean, var):
    """(median dB, σ dB) of the log-normal of that mean (mW) and variance (mW²): Fenton-Wilkinson."""
    s2 = math.log(1.0 + var / (mean * mean))
    return (math.log(mean) - s2 / 2.0) / _A, math.sqrt(s2) / _A


@numba.njit(cache=True)
def _mixture(w, m, sd, x):
    """P(SINR ≥ x) of a mixture of normal SINRs (dB): weights w, medians m, deviations sd (4,)."""
    total = 0.0
    for i in range(4):
        if w[i] > 0.0:
            total += w[i] * _phi((m[i] - x) / sd[i])
    return total


@numba.njit(cache=True)
def _median(w, m, sd):
    """The median of the mixture: Newton's method kept inside the bracket of the components' medians."""
    lo, hi, x = np.inf, -np.inf, 0.0
    for i in range(4):
        if w[i] > 0.0:
            lo, hi = min(lo, m[i]), max(hi, m[i])
            x += w[i] * m[i]
    for _ in range(_ITERATIONS):
        if hi - lo < 1e-9:
            return lo
        f = -0.5
        slope = 0.0
        for i in range(4):
            if w[i] > 0.0:
                u = (m[i] - x) / sd[i]
                f += w[i] * _phi(u)
                slope += w[i] * math.exp(-0.5 * u * u) / sd[i]
        if abs(f) < 1e-6:  # about 1e-4 dB
            break
        if f > 0.0:
            lo = x
        else:
            hi = x
        step = x + f / (slope * 0.3989422804014327) if slope > 0.0 else 0.5 * (lo + hi)
        x = step if lo < step < hi else 0.5 * (lo + hi)
    return x


@numba.njit(cache=True)
def pair_link(p, s_l, s_n, sig_l, sig_n, r, i_mean, i_var, threshold_db, load, q, e_lq, v_lq, e_nq, v_nq):
    """(L = P(SINR ≥ threshold), median SINR dB) of a serving pair (P_LoS p, S_LoS / S_NLoS dBm, σ dB, other
    sectors' ratio r) against interference plus noise of mean ``i_mean`` mW and variance ``i_var`` mW², conditioned
    on the line-of-sight state of its strongest interferer (P_LoS q, the mean and variance of its power in each
    state, already counted in ``i_mean``, ``i_var`` at their mixture); see the module docstring."""
    w = np.empty(4)
    m = np.empty(4)
    sd = np.empty(4)
    if 0.0 < q < 1.0:
        e_q = q * e_lq + (1.0 - q) * e_nq
        v_q = q * (v_lq + e_lq * e_lq) + (1.0 - q) * (v_nq + e_nq * e_nq) - e_q * e_q
        branches = 2
    else:
        branches = 1
    for b in range(2):
        if b >= branches:
            w[2 * b] = w[2 * b + 1] = 0.0
            continue
        if branches == 1:
            mu_i, sig_i = _lognormal_db(i_mean, i_var)
            wb = 1.0
        else:
            e_b, v_b, wb = (e_lq, v_lq, q) if b == 0 else (e_nq, v_nq, 1.0 - q)
            mean = max(i_mean + load * (e_b - e_q), 1e-300)
            var = max(i_var + load * load * (v_b - v_q), 0.0)
            mu_i, sig_i = _lognormal_db(mean, var)
        w[2 * b], w[2 * b + 1] = wb * p, wb * (1.0 - p)
        m[2 * b], m[2 * b + 1] = s_l - mu_i, s_n - mu_i
        sd[2 * b] = math.sqrt(sig_l * sig_l + sig_i * sig_i)
        sd[2 * b + 1] = math.sqrt(sig_n * sig_n + sig_i * sig_i)
    gamma = 10.0 ** (threshold_db / 10.0)
    den = 1.0 - gamma * load * r
    link = _mixture(w, m, sd, 10.0 * math.log10(gamma / den)) if den > 0.0 else 0.0
    x = _median(w, m, sd)
    # the serving site's other sectors: 1/SINR = 1/SINR_others + load·r
    return link, -10.0 * math.log10(10.0 ** (-x / 10.0) + load * r)


@numba.njit(cache=True)
def _offer(slot_t, slot_v, k, t, vals):
    """Keep tower t in the k slots (largest P̄ = ``vals[0]``, ties the lower tower) of one cube."""
    worst = -1
    for j in range(k):
        if slot_t[j] < 0:
            worst = j
            break
        if (
            worst < 0
            or slot_v[j, 0] < slot_v[worst, 0]
            or (slot_v[j, 0] == slot_v[worst, 0] and slot_t[j] > slot_t[worst])
        ):
            worst = j
    w_t = slot_t[worst]
    if w_t >= 0 and not (vals[0] > slot_v[worst, 0] or (vals[0] == slot_v[worst, 0] and t < w_t)):
        return
    slot_t[worst] = t
    for q in range(_NV):
        slot_v[worst, q] = vals[q]


@numba.njit(cache=True)
def _keep_strongest(top_t, top_v, t, vals):
    """Keep site t among the two of largest E[I] (``top_t`` (2,), ``top_v`` (2, values))."""
    if top_t[0] < 0 or vals[_MEAN] > top_v[0, _MEAN]:
        top_t[1] = top_t[0]
        top_v[1] = top_v[0]
        top_t[0] = t
        top_v[0] = vals
    elif top_t[1] < 0 or vals[_MEAN] > top_v[1, _MEAN]:
        top_t[1] = t
        top_v[1] = vals


# values of a (site, cube) in the tables and the slots
_PBAR, _P, _SL, _SN, _SIGL, _SIGN, _R, _MEAN, _VAR, _EL, _EN, _NV = range(12)


@numba.njit(cache=True)
def _exact(t, z, d2d, bearing, dh, prm, tx, az, n_az, vals):
    """The exact link budget of site t toward a cube of level z into ``vals``."""
    ell = prm[_ELL]
    p, s_l, s_n, sig_l, sig_n, r, mean, var, e_l, e_n = _site(
        int(prm[_CODE]), d2d, dh, z * ell, tx[t, 2], tx[t, 1], tx[t, 0] + prm[_RXG], bearing, az[t], n_az[t],
        tx[t, 3], int(prm[_NEL]),
    )  # fmt: skip
    vals[_PBAR], vals[_P], vals[_SL], vals[_SN] = p * s_l + (1.0 - p) * s_n, p, s_l, s_n
    vals[_SIGL], vals[_SIGN], vals[_R], vals[_MEAN], vals[_VAR] = sig_l, sig_n, r, mean, var
    vals[_EL], vals[_EN] = e_l, e_n


@numba.njit(cache=True)
def _table_index(d2d, grid_step, n_grid):
    """(bin, weight) of a ground distance on the log-spaced grid ``exp(j·grid_step)`` m of the tables."""
    u = math.log(max(d2d, 1.0)) / grid_step
    i = int(u)
    if i >= n_grid - 1:
        return n_grid - 2, 1.0
    return i, u - i


@numba.njit(cache=True)
def _lookup(tables, c, i, w, z, vals):
    """The values of a site of class c at bin (i, w), level z, into ``vals`` (linear in ln d)."""
    a = tables[c, i, z - 1]
    b = tables[c, i + 1, z - 1]
    for q in range(_NV):
        vals[q] = a[q] + w * (b[q] - a[q])


@numba.njit(cache=True, parallel=True)
def _tables(prm, classes, h, grid_step, n_grid):
    """(class, distance, level, value) tables of a site without azimuths on flat ground."""
    ell = prm[_ELL]
    out = np.empty((classes.shape[0], n_grid, h, _NV))
    empty = np.zeros(1)
    for i in numba.prange(classes.shape[0] * n_grid):
        c, j = i // n_grid, i % n_grid
        d2d = math.exp(j * grid_step)
        for z in range(1, h + 1):
            p, s_l, s_n, sig_l, sig_n, r, mean, var, e_l, e_n = _site(
                int(prm[_CODE]), d2d, z * ell - classes[c, 2], z * ell, classes[c, 2], classes[c, 1],
                classes[c, 0] + prm[_RXG], 0.0, empty, 0, classes[c, 3], int(prm[_NEL]),
            )  # fmt: skip
            v = out[c, j, z - 1]
            v[_PBAR], v[_P], v[_SL], v[_SN] = p * s_l + (1.0 - p) * s_n, p, s_l, s_n
            v[_SIGL], v[_SIGN], v[_R], v[_MEAN], v[_VAR] = sig_l, sig_n, r, mean, var
            v[_EL], v[_EN] = e_l, e_n
    return out


@numba.njit(cache=True)
def _values(t, z, px, py, gz, prm, tcol, trow, tx, az, n_az, tground, tclass, tables, vals, use_table):
    """Site t toward the point (px, py) (cells, ground ``gz`` m) at level z, into ``vals``; from the tables when
    ``use_table`` and the site has no azimuths, else exact. Returns d_2D (m)."""
    ell = prm[_ELL]
    ex, ny = ell * (px - tcol[t]), ell * (trow[t] - py)
    d2d = math.hypot(ex, ny)
    if use_table and n_az[t] == 0:
        i, w = _table_index(d2d, prm[_STEP], tables.shape[1])
        _lookup(tables, tclass[t], i, w, z, vals)
    else:
        dh = gz + z * ell - (tground[t] + tx[t, 2])
        _exact(t, z, d2d, math.degrees(math.atan2(ex, ny)), dh, prm, tx, az, n_az, vals)
    return d2d


@numba.njit(cache=True, parallel=True)
def _lattice(lat_x, lat_y, h, n_carriers, prm, tcol, trow, tx, az, n_az, tground, carrier, tclass, tables):
    """Interference of every site within ``interference_range_m`` at the lattice points (every ``TILE`` cells),
    on flat ground: (point, level, carrier) mean (mW) and variance (mW²)."""
    n_pts = lat_x.size
    mean = np.zeros((n_pts, h, n_carriers))
    var = np.zeros((n_pts, h, n_carriers))
    reach = prm[_IRANGE] / prm[_ELL]
    for q in numba.prange(n_pts):
        vals = np.empty(_NV)
        px, py = lat_x[q], lat_y[q]
        for t in range(tcol.size):
            d_cells = math.hypot(px - tcol[t], py - trow[t])
            if d_cells > reach:
                continue
            c = carrier[t]
            if n_az[t] == 0:
                i, w = _table_index(prm[_ELL] * d_cells, prm[_STEP], tables.shape[1])
                a, b = tables[tclass[t], i], tables[tclass[t], i + 1]
                for z in range(h):
                    mean[q, z, c] += a[z, _MEAN] + w * (b[z, _MEAN] - a[z, _MEAN])
                    var[q, z, c] += a[z, _VAR] + w * (b[z, _VAR] - a[z, _VAR])
            else:
                for z in range(1, h + 1):
                    _values(t, z, px, py, 0.0, prm, tcol, trow, tx, az, n_az, tground, tclass, tables, vals, True)
                    mean[q, z - 1, c] += vals[_MEAN]
                    var[q, z - 1, c] += vals[_VAR]
    return mean, var


@numba.njit(cache=True)
def _omitted(x0, x1, y0, y1, prm, tcol, trow, carrier, tx, n_carriers):
    """Bound on the power of the sites beyond ``interference_range_m`` of every corner of the tile, per carrier (mW):
    each in line of sight in free space at its nearest distance to the tile, at boresight, with the mean of the
    largest shadowing (8 dB)."""
    ell = prm[_ELL]
    omitted = np.zeros(n_carriers)
    reach = prm[_IRANGE] / ell
    gmax = 8.0 + 10.0 * math.log10(prm[_NEL])
    for t in range(tcol.size):
        far = True
        for cx in (x0, x1 + 1):
            for cy in (y0, y1 + 1):
                if math.hypot(cx - tcol[t], cy - trow[t]) <= reach:
                    far = False
        if far:
            ddx = max(x0 - tcol[t], 0, tcol[t] - x1)
            ddy = max(y0 - trow[t], 0, trow[t] - y1)
            d = max(ell * math.hypot(ddx, ddy), 1.0)
            fspl = 20.0 * math.log10(4.0 * math.pi * d / 0.3) + 20.0 * math.log10(tx[t, 1])
            omitted[carrier[t]] += math.exp(_A * (tx[t, 0] + prm[_RXG] + gmax - fspl) + (_A * 8.0) ** 2 / 2.0)
    return omitted


@numba.njit(cache=True)
def _cell(x, y, n, m, h, k, prm, free, tcol, trow, tx, az, n_az, ground, tground, carrier, noise, tclass, tables,
          near, n_near, promoted, s1, s2, out_count, out_tower, out_link, out_power, out_sinr, view):  # fmt: skip
    """The k serving candidates of every free cube of one ground cell, with their L and median SINR; ``s1``,
    ``s2`` (h, carriers) hold the far field's interference there (mean mW, variance mW²) and are added to."""
    g = y * n + x
    flat = prm[_FLAT] > 0.0
    slot_t = np.full((h, k), -1, dtype=np.int64)
    slot_v = np.zeros((h, k, _NV))
    vals = np.empty(_NV)
    n_car = s1.shape[1]
    top_t = np.full((h, n_car, 2), -1, dtype=np.int64)  # the two strongest interferers (by E[I]) evaluated here
    top_v = np.zeros((h, n_car, 2, _NV))
    for q in range(n_near + promoted.shape[1]):
        for z in range(1, h + 1):
            t = near[q] if q < n_near else promoted[z - 1, q - n_near]
            if t < 0 or not free[z - 1, g]:
                continue
            d2d = _values(t, z, x, y, ground[g], prm, tcol, trow, tx, az, n_az, tground, tclass, tables, vals, flat)
            if d2d <= prm[_IRANGE]:
                c = carrier[t]
                s1[z - 1, c] += vals[_MEAN]
                s2[z - 1, c] += vals[_VAR]
                _keep_strongest(top_t[z - 1, c], top_v[z - 1, c], t, vals)
            else:
                vals[_MEAN] = vals[_VAR] = vals[_EL] = vals[_EN] = 0.0
            if d2d <= prm[_SERVE] and vals[_PBAR] >= prm[_SENS]:
                _offer(slot_t[z - 1], slot_v[z - 1], k, t, vals)
    if prm[_VIEW] > 0.0:
        _viewshed_states(x, y, g, m, n, h, k, prm, tcol, trow, tx, ground, tground, slot_t, slot_v, view)
    load = prm[_LOAD]
    for z in range(1, h + 1):
        f = (z - 1) * m * n + g
        if not free[z - 1, g]:
            continue
        order = np.argsort(slot_t[z - 1])
        c = 0
        for j in order:
            t = slot_t[z - 1, j]
            if t < 0:
                continue
            v = slot_v[z - 1, j]
            car = carrier[t]
            i_mean = load * max(s1[z - 1, car] - v[_MEAN], 0.0) + noise[t, 0]
            i_var = load * load * max(s2[z - 1, car] - v[_VAR], 0.0)
            u = 0 if top_t[z - 1, car, 0] != t else 1  # the strongest interferer: not the server itself
            qv = top_v[z - 1, car, u]
            q = qv[_P] if top_t[z - 1, car, u] >= 0 else 0.0
            link, sinr = pair_link(
                v[_P], v[_SL], v[_SN], v[_SIGL], v[_SIGN], v[_R], i_mean, i_var, noise[t, 1], load, q, qv[_EL],
                qv[_EL] ** 2 * (math.exp((_A * qv[_SIGL]) ** 2) - 1.0), qv[_EN],
                qv[_EN] ** 2 * (math.exp((_A * qv[_SIGN]) ** 2) - 1.0),
            )  # fmt: skip
            out_tower[f * k + c] = t
            out_link[f * k + c] = link
            out_power[f * k + c] = v[_PBAR]
            out_sinr[f * k + c] = sinr
            c += 1
        out_count[f] = c


@numba.njit(cache=True)
def _viewshed_states(x, y, g, m, n, h, k, prm, tcol, trow, tx, ground, tground, slot_t, slot_v, view):
    """Under ``line_of_sight = "obstacles"``: each candidate server's line of sight from the ray of its antenna
    over the obstacle layer (and the terrain), once per (ground cell, tower), in place of Table B-1's probability."""
    padded, vs_radius, surface, pad = view
    ell = prm[_ELL]
    terrain = prm[_FLAT] == 0.0
    seen_t = np.full(h * k, -1, dtype=np.int64)
    seen_a = np.empty(h * k)
    n_seen = 0
    for z in range(1, h + 1):
        for j in range(k):
            t = slot_t[z - 1, j]
            if t < 0:
                continue
            a_min = np.nan
            for q in range(n_seen):
                if seen_t[q] == t:
                    a_min = seen_a[q]
            h_a = tx[t, 2] + (tground[t] if terrain else 0.0)
            if np.isnan(a_min):  # the lowest altitude the ray clears, over the obstacles then the terrain
                a_min = ray_altitude(padded, m, n, ell, tcol[t], trow[t], h_a, vs_radius[t], x, y, np.inf)
                if terrain:
                    a_min = max(a_min, terrain_altitude(surface, pad, tcol[t], trow[t], h_a, x, y, np.inf))
                seen_t[n_seen], seen_a[n_seen] = t, a_min
                n_seen += 1
            v = slot_v[z - 1, j]
            v[_P] = 1.0 if z * ell + (ground[g] if terrain else 0.0) >= a_min else 0.0
            v[_PBAR] = v[_P] * v[_SL] + (1.0 - v[_P]) * v[_SN]


@numba.njit(cache=True)
def _tile(x0, y0, n, m, h, k, prm, free, tcol, trow, tx, az, n_az, ground, tground, carrier, noise, n_carriers,
          tclass, tables, lat_mean, lat_var, lat_n, out_count, out_tower, out_link, out_power, out_sinr,
          view):  # fmt: skip
    """One tile: its near sites (within ``NEAR_M`` of its rectangle), its promoted far sites (the k of largest P̄ at
    its centre within serving range, per level), the far field at its corners without them, then its cells."""
    x1, y1 = min(x0 + TILE, n) - 1, min(y0 + TILE, m) - 1
    ell = prm[_ELL]
    cx, cy = 0.5 * (x0 + x1), 0.5 * (y0 + y1)
    near = np.empty(tcol.size, dtype=np.int64)
    n_near = 0
    best_p = np.full((h, _PROMOTE * k), -np.inf)
    promoted = np.full((h, _PROMOTE * k), -1, dtype=np.int64)
    vals = np.empty(_NV)
    for t in range(tcol.size):
        ddx = max(x0 - tcol[t], 0, tcol[t] - x1)
        ddy = max(y0 - trow[t], 0, trow[t] - y1)
        if ell * math.hypot(ddx, ddy) <= prm[_NEAR]:
            near[n_near] = t
            n_near += 1
            continue
        if ell * math.hypot(cx - tcol[t], cy - trow[t]) > prm[_SERVE] + 0.75 * TILE * ell:
            continue
        for z in range(1, h + 1):  # candidate servers: the k of largest P̄ at the centre
            _values(t, z, cx, cy, 0.0, prm, tcol, trow, tx, az, n_az, tground, tclass, tables, vals, True)
            j = np.argmin(best_p[z - 1])
            if vals[_PBAR] > best_p[z - 1, j]:
                best_p[z - 1, j] = vals[_PBAR]
                promoted[z - 1, j] = t
    # the far field at the 4 corners: the lattice less the near and promoted sites, as the lattice counted them
    i0, j0 = x0 // TILE, y0 // TILE
    fm = np.empty((4, h, n_carriers))
    fv = np.empty((4, h, n_carriers))
    reach = prm[_IRANGE] / ell
    for c in range(4):
        px, py = (i0 + c % 2) * TILE, (j0 + c // 2) * TILE
        point = (j0 + c // 2) * lat_n + i0 + c % 2
        fm[c] = lat_mean[point]
        fv[c] = lat_var[point]
        for z in range(1, h + 1):
            for q in range(n_near + promoted.shape[1]):
                t = near[q] if q < n_near else promoted[z - 1, q - n_near]
                if t < 0 or math.hypot(px - tcol[t], py - trow[t]) > reach:
                    continue
                _values(t, z, px, py, 0.0, prm, tcol, trow, tx, az, n_az, tground, tclass, tables, vals, True)
                fm[c, z - 1, carrier[t]] -= vals[_MEAN]
                fv[c, z - 1, carrier[t]] -= vals[_VAR]
    s1 = np.empty((h, n_carriers))
    s2 = np.empty((h, n_carriers))
    for y in range(y0, y1 + 1):
        for x in range(x0, x1 + 1):
            wx, wy = (x - i0 * TILE) / TILE, (y - j0 * TILE) / TILE
            w0, w1, w2, w3 = (1 - wx) * (1 - wy), wx * (1 - wy), (1 - wx) * wy, wx * wy
            for z in range(h):
                for c in range(n_carriers):
                    s1[z, c] = max(w0 * fm[0, z, c] + w1 * fm[1, z, c] + w2 * fm[2, z, c] + w3 * fm[3, z, c], 0.0)
                    s2[z, c] = max(w0 * fv[0, z, c] + w1 * fv[1, z, c] + w2 * fv[2, z, c] + w3 * fv[3, z, c], 0.0)
            _cell(x, y, n, m, h, k, prm, free, tcol, trow, tx, az, n_az, ground, tground, carrier, noise, tclass,
                  tables, near, n_near, promoted, s1, s2, out_count, out_tower, out_link, out_power, out_sinr,
                  view)  # fmt: skip


@numba.njit(cache=True, nogil=True)
def _run(first, step, n, m, h, k, prm, free, tcol, trow, tx, az, n_az, ground, tground, carrier, noise, n_carriers,
         tclass, tables, lat_mean, lat_var, lat_n, out_count, out_tower, out_link, out_power, out_sinr,
         view):  # fmt: skip
    """Tiles ``first, first + step, ...`` (one thread each ``first``, without the GIL: `_run_tiles`; a plain loop
    compiles faster than ``parallel=True``, as in `bvlos.model.strongest`); returns the largest omitted-interference
    bound over them, mW per mW of noise."""
    tiles_x = -(-n // TILE)
    n_tiles = tiles_x * (-(-m // TILE))
    worst = 0.0
    noise_min = noise[:, 0].min()
    for i in range(first, n_tiles, step):
        x0, y0 = (i % tiles_x) * TILE, (i // tiles_x) * TILE
        x1, y1 = min(x0 + TILE, n) - 1, min(y0 + TILE, m) - 1
        worst = max(worst, _omitted(x0, x1, y0, y1, prm, tcol, trow, carrier, tx, n_carriers).max() / noise_min)
        _tile(x0, y0, n, m, h, k, prm, free, tcol, trow, tx, az, n_az, ground, tground, carrier, noise, n_carriers,
              tclass, tables, lat_mean, lat_var, lat_n, out_count, out_tower, out_link, out_power, out_sinr,
              view)  # fmt: skip
    return worst


def _run_tiles(n: int, m: int, *args: object) -> float:
    """`_run` on ``numba.get_num_threads()`` threads (at most one per tile), the tiles interleaved; the largest
    bound of them."""
    threads = max(1, min(numba.get_num_threads(), -(-n // TILE) * (-(-m // TILE))))
    if threads == 1:
        return float(_run(0, 1, n, m, *args))
    with ThreadPoolExecutor(max_workers=threads, thread_name_prefix="bvlos-tiles") as pool:
        return max(float(w) for w in pool.map(lambda first: _run(first, threads, n, m, *args), range(threads)))


def _view(
    model: PhysicalLink,
    obstacles: NDArray[np.floating] | None,
    terrain: LinkTerrain | None,
    tc: NDArray[np.int64],
    tr: NDArray[np.int64],
    m: int,
    n: int,
) -> tuple[NDArray[np.float64], NDArray[np.int64], NDArray[np.float64], int]:
    """The arrays of the candidate servers' rays (as `bvlos.model.strongest` lays them out): the padded obstacle
    tops (m above ground, or m AMSL over terrain), each tower's ray radius, the DEM surface and its pad."""
    layer = obstacle_layer(model, obstacles, (m, n))
    if layer is None:
        return np.zeros(1), np.zeros(max(tc.size, 1), dtype=np.int64), np.zeros((1, 1)), 0
    padded, radius = ray_layout(layer, terrain, tc, tr)
    if terrain is None:
        return padded, radius, np.zeros((1, 1)), 0
    return padded, radius, np.ascontiguousarray(terrain.surface, dtype=float), int(terrain.pad)


def _sectors(transmitters: Transmitters) -> tuple[NDArray[np.float64], NDArray[np.int64]]:
    """(T, S) azimuths packed to the left and the count per site (0: no azimuth, the best sector)."""
    t = len(transmitters)
    if transmitters.azimuth_deg is None:
        return np.zeros((t, 1)), np.zeros(t, dtype=np.int64)
    az = np.sort(np.asarray(transmitters.azimuth_deg, dtype=float).reshape(t, -1), axis=1)  # NaN last
    count = np.isfinite(az).sum(axis=1).astype(np.int64)
    return np.nan_to_num(az[:, : max(int(count.max(initial=0)), 1)]), count


def aerial_links(
    free: NDArray[np.bool_],
    tower_col: ArrayLike,
    tower_row: ArrayLike,
    transmitters: Transmitters,
    cell_size: float,
    model: PhysicalLink,
    *,
    obstacles: NDArray[np.floating] | None = None,
    terrain: LinkTerrain | None = None,
) -> AerialLinks:
    """The ``model.max_towers`` serving candidates of every free cube under the 3GPP aerial model.

    Parameters
    ----------
    free
        bool (h, m, n): the free cubes.
    tower_col, tower_row
        int (T,): ground cells of the sites (may lie outside the box).
    transmitters
        the sites (T,): power, reference-signal offset, frequency, antenna height, noise and SINR threshold,
        carrier, and the optional sector azimuths and downtilts.
    cell_size
        ℓ, metres.
    model
        the link parameters; ``model.scenario`` must be set.
    obstacles
        float (m, n): obstacle tops, metres above ground; needed when ``model.line_of_sight = "obstacles"`` (the
        candidate servers' line of sight from their rays; the interferers keep Table B-1).
    terrain
        ground under the cubes and the sites (heights in the geometry, and under ``"obstacles"`` the rays tested
        against the DEM surface). None: flat ground.

    Returns
    -------
    AerialLinks
        the pairs grouped by cube (``link`` = P(SINR ≥ threshold), ``power_dbm`` = expected RSRP ``P̄``), the
        median SINR per pair and the bound on what the interference range leaves out.
    """
    if model.scenario is None:
        raise ValueError("aerial_links needs a model with a scenario (PhysicalLink.threegpp)")
    free = np.asarray(free, dtype=bool)
    h, m, n = free.shape
    tc, tr = check_towers(tower_col, tower_row, transmitters)
    k = int(model.max_towers or 8)
    n_cubes = h * m * n
    assert transmitters.carrier is not None
    _, carrier = np.unique(transmitters.carrier, return_inverse=True)
    carrier = carrier.reshape(-1).astype(np.int64)
    n_carriers = int(carrier.max(initial=-1)) + 1
    tilt = transmitters.downtilt_deg
    tilt = np.full(tc.size, model.downtilt_deg) if tilt is None else np.asarray(tilt, dtype=float)
    tilt = np.where(np.isfinite(tilt), tilt, model.downtilt_deg)
    tx = np.ascontiguousarray(
        np.column_stack(
            [
                transmitters.tx_power_dbm - transmitters.reference_offset_db,  # per reference-signal element
                transmitters.frequency_mhz / 1000.0,
                transmitters.antenna_height_m,
                tilt,
            ]
        ).reshape(tc.size, 4)
    )
    gamma = transmitters.sinr_threshold_db + model.margin_db
    noise = np.ascontiguousarray(np.column_stack([10.0 ** (transmitters.noise_dbm / 10.0), gamma]).reshape(-1, 2))
    az, n_az = _sectors(transmitters)
    if terrain is None:
        ground, tground = np.zeros(m * n), np.zeros(tc.size)
    else:
        ground = np.ascontiguousarray(terrain.ground, dtype=float).reshape(-1)
        tground = np.ascontiguousarray(terrain.tower_ground, dtype=float)
    view = _view(model, obstacles, terrain, tc, tr, m, n)
    prm = np.zeros(_N_PRM)
    prm[_VIEW] = 1.0 if model.line_of_sight == "obstacles" else 0.0
    prm[_ELL], prm[_CODE], prm[_NEL] = cell_size, SCENARIOS[model.scenario], model.array_elements
    serve = SCENARIO_RANGE_M[model.scenario]
    prm[_SENS], prm[_SERVE] = model.sensitivity_dbm, min(serve, model.max_range_m or serve)
    prm[_IRANGE], prm[_LOAD] = model.interference_range_m, model.interference_load
    prm[_RXG], prm[_NEAR] = model.rx_gain_dbi - model.losses_db, NEAR_M
    out_count = np.zeros(n_cubes, dtype=np.int32)
    out_tower = np.empty(n_cubes * k, dtype=np.int32)
    out_link = np.empty(n_cubes * k, dtype=np.float32)
    out_power = np.empty(n_cubes * k, dtype=np.float32)
    out_sinr = np.empty(n_cubes * k, dtype=np.float32)
    worst = 0.0
    if tc.size and n_cubes:
        classes, tclass = np.unique(tx, axis=0, return_inverse=True)
        tclass = tclass.reshape(-1).astype(np.int64)
        reach = model.interference_range_m + cell_size * (math.hypot(m, n) + np.abs(np.r_[tc, tr]).max())
        prm[_STEP] = math.log(reach) / (_GRID - 1)
        prm[_FLAT] = 1.0 if terrain is None else 0.0
        with PARALLEL_KERNELS:
            tables = _tables(prm, np.ascontiguousarray(classes), h, prm[_STEP], _GRID)
        lat_n = -(-n // TILE) + 1
        lat_y, lat_x = np.divmod(np.arange(lat_n * (-(-m // TILE) + 1)), lat_n)
        with PARALLEL_KERNELS:
            lat_mean, lat_var = _lattice(
                (lat_x * TILE).astype(float), (lat_y * TILE).astype(float), h, n_carriers, prm, tc, tr, tx, az, n_az,
                tground, carrier, tclass, tables,
            )  # fmt: skip
        worst = _run_tiles(
            n, m, h, k, prm, np.ascontiguousarray(free.reshape(h, m * n)), tc, tr, tx, az, n_az, ground, tground,
            carrier, noise, n_carriers, tclass, tables, lat_mean, lat_var, lat_n, out_count, out_tower, out_link,
            out_power, out_sinr, view,
        )  # fmt: skip
    indptr = compact_slots(out_count, k, out_tower, out_link, out_power, out_sinr, True)
    n_pairs = int(indptr[-1])
    for a in (out_tower, out_link, out_power, out_sinr):
        a.resize(n_pairs, refcheck=False)
    omitted_db = 10.0 * math.log10(worst) if worst > 0 else -math.inf
    log.info(
        "3gpp link (%s): %s (cube, tower) pairs over %s cubes from %s sites on %s carriers; interference beyond "
        "%g m left out: at most %.1f dB relative to the noise in any cube",
        model.scenario, f"{n_pairs:,}", f"{int(np.count_nonzero(out_count)):,}", f"{tc.size:,}", n_carriers,
        model.interference_range_m, omitted_db,
    )  # fmt: skip
    links = CubeLinks(
        shape3d=(h, m, n), indptr=indptr, tower=out_tower, link=out_link, power_dbm=out_power, clear=None,
        evaluations=0,
    )  # fmt: skip
    return AerialLinks(links=links, sinr_db=out_sinr, omitted_db=omitted_db)
