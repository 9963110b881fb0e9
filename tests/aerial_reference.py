"""An independent numpy reference of the 3GPP aerial downlink (TR 36.777 Annex B UMa-AV over TR 38.901 UMa) on the
synthetic 19-site layout of issue 23, for testing ``[link] model = "3gpp"`` against.

Written from the formulas in the issue text and the standards, not from bvlos: it imports nothing of bvlos
(the layout comes from ``pipeline/scripts/aerial_layout.py``, plain numpy / pyproj).

Model
-----
- Sites: 19 (ISD 500 m, 25 m masts, no wrap-around), 3 sectors each at 30°/150°/270°, 46 dBm per 10 MHz sector,
  carrier 2 GHz; powers per resource element (46 − 10·log10(600) dBm against the noise −174 + 10·log10(15 kHz)
  + 9 dB = −123.24 dBm), 0 dBi drone antenna, no losses, full load (every sector transmits).
- Line of sight: TR 38.901 Table 7.4.2-1 UMa for h ≤ 22.5 m, TR 36.777 Table B-1 UMa-AV above (1 above 100 m).
  Path loss: TR 38.901 Table 7.4.1-1 UMa for h ≤ 22.5 m (with the effective environment height h_E = 1 m, so
  d'_BP = 4 (h_BS − 1)(h − 1) f_c / c; NLoS = max(PL_LoS, PL'_NLoS)); TR 36.777 Table B-2 above (LoS
  28 + 22 log10 d3D + 20 log10 f_c; NLoS −17.5 + (46 − 7 log10 h) log10 d3D + 20 log10(40π f_c / 3), no max,
  as in the table). Shadow fading: 4 / 6 dB (TR 38.901 UMa) up to 22.5 m, then 4.64·exp(−0.0066 h) / 6 dB.
  No fast fading, no clamping (every distance here is under 1.3 km).
- Antenna: the 3GPP element (8 dBi, 65° beamwidths, 30 dB floor) plus a uniform vertical array of 10 elements at
  0.5 λ with 12° electrical downtilt, ``AF = |Σ_m exp(jπ m (cos θ − cos θ_tilt))|² / N`` (θ the zenith angle,
  θ_tilt = 90° + tilt; 10·log10 N at the steering angle), no mechanical tilt.
- Randomness: per drop, each SITE draws its line-of-sight state (Bernoulli P_LOS of its ground distance) and one
  shadowing value (normal, σ of that state); the three sectors of a site share both. Sites are independent.

Best-server figures (`best_server_stats`, 200 000 drops, seed 1, UEs uniform in the central hexagon more than
35 m from its mast; serving = the strongest sector including shadowing): median SINR, P(SINR < 0 dB), the share
served by a site more than one ISD away; the issue's quoted Monte-Carlo in brackets. A second seed moves the medians
by at most 0.02 dB.

======  ================  ===============  ==========
h (m)   median SINR (dB)  P(SINR < 0 dB)   far share
======  ================  ===============  ==========
1.5     +8.66 (+8.5)      0.090 (0.09)     0.031
10      +8.98             0.084            0.026
50      −1.30 (−1.2)      0.651 (0.64)     0.060
100     −5.55 (−5.5)      0.974 (0.97)     0.505 (half)
120     −6.03             0.991            0.351
300     −7.41 (−7.4)      1.000 (1.00)     0.688
======  ================  ===============  ==========

The issue's figures are reproduced (within 0.2 dB, 0.01) only with the 3GPP orientation of the layout: the
sector boresights pointing at neighbouring sites (see pipeline/scripts/aerial_layout.py). Regenerate the table
with ``python tests/aerial_reference.py [DROPS]``; tests/test_aerial_reference.py checks two rows at 4000 drops.

What ``layers/sinr.tif`` holds is not this distribution but, per cell, the median SINR of the cell's most reliable
pair (`best_pair_map`): no selection on the drawn shadowing, so lower, and not monotonic in height (the array's
side lobes move with the elevation):

(2000 draws, seed 0, the 2158 cell centres of `hexagon_cells`; threshold −6 dB; sites at their exact positions)

======  ===========================  ============  ==============  ==================
h (m)   median of the cells' SINR    mean L        median L        served by site 0
======  ===========================  ============  ==============  ==================
10      +7.31 dB                     0.882         0.930           0.912
50      −2.28 dB                     0.796         0.812           0.515
100     −7.10 dB                     0.426         0.335           0.479
120     −6.67 dB                     0.404         0.380           0.264
======  ===========================  ============  ==============  ==================

Every 10 m from 50 to 120 m (600 draws per cell, seed 0; the best-server median at 50 000 drops, seed 1):

==============================  =====  =====  =====  =====  =====  =====  =====  =====
h (m)                           50     60     70     80     90     100    110    120
==============================  =====  =====  =====  =====  =====  =====  =====  =====
median of the cells' SINR (dB)  −2.32  −4.34  −6.53  −7.76  −7.51  −7.05  −7.19  −6.66
mean L of the cells             0.796  0.681  0.487  0.399  0.430  0.427  0.374  0.404
best-server median SINR (dB)    −1.29  −2.93  −4.24  −4.91  −5.24  −5.54  −6.16  −6.03
==============================  =====  =====  =====  =====  =====  =====  =====  =====

So the per-cell median falls from 50 m to its lowest at 80 m and rises by about 1 dB to 120 m. It is the array:
with every link in line of sight and no shadowing, the median of the cells' best-pair SINR is −6.9, −6.7, −6.2 and
−5.3 dB at 100, 110, 120 and 150 m with 10 elements, but −2.5, −2.9, −3.3 and −4.4 dB with one element.
"""

from __future__ import annotations

import importlib.util
import math
import sys
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

ROOT = Path(__file__).resolve().parents[1]
_spec = importlib.util.spec_from_file_location("aerial_layout", ROOT / "pipeline" / "scripts" / "aerial_layout.py")
assert _spec is not None and _spec.loader is not None
layout = importlib.util.module_from_spec(_spec)
_spec.loader.exec_module(layout)

#: write the layout's area folder: ``write_area(folder, model="3gpp", mission=True) -> area file``
write_area = layout.write_area
site_positions = layout.site_positions
ISD_M: float = layout.ISD_M
MAST_M: float = layout.MAST_M
AZIMUTHS_DEG: tuple[float, ...] = layout.AZIMUTHS_DEG
FC_GHZ: float = layout.FREQUENCY_MHZ / 1000.0
TX_RE_DBM: float = layout.POWER_DBM - layout.REFERENCE_OFFSET_DB  # 18.2185 dBm per resource element
NOISE_DBM: float = layout.NOISE_DBM  # -123.2391 dBm per resource element
TILT_DEG: float = layout.DOWNTILT_DEG
N_ELEMENTS: int = layout.ARRAY_ELEMENTS
CENTRE_XY: tuple[float, float] = layout.CENTRE_XY
MIN_DISTANCE_M = 35.0
C_M_S = 3.0e8


# --------------------------------------------------------------------------- propagation (vectorised)


def los_probability(d2d: ArrayLike, h: float) -> NDArray[np.float64]:
    """P_LOS of UMa: TR 38.901 Table 7.4.2-1 for h ≤ 22.5 m, TR 36.777 Table B-1 UMa-AV above (1 above 100 m)."""
    d = np.asarray(d2d, dtype=np.float64)
    if h <= 22.5:
        c = 0.0 if h <= 13.0 else ((h - 13.0) / 10.0) ** 1.5
        p = (18.0 / d + np.exp(-d / 63.0) * (1.0 - 18.0 / d)) * (1.0 + c * 1.25 * (d / 100.0) ** 3 * np.exp(-d / 150.0))
        return np.where(d <= 18.0, 1.0, p)
    if h > 100.0:
        return np.ones_like(d)
    d1 = max(460.0 * math.log10(h) - 700.0, 18.0)
    p1 = 4300.0 * math.log10(h) - 3800.0
    return np.where(d <= d1, 1.0, d1 / d + np.exp(-d / p1) * (1.0 - d1 / d))


def path_loss_db(d2d: ArrayLike, d3d: ArrayLike, h: float, los: ArrayLike, fc_ghz: float = FC_GHZ,
                 h_bs: float = MAST_M) -> NDArray[np.float64]:  # fmt: skip
    """UMa / UMa-AV path loss, dB, of each link in line of sight (``los`` True) or not (see the module docstring)."""
    d2 = np.asarray(d2d, dtype=np.float64)
    d3 = np.asarray(d3d, dtype=np.float64)
    lf = 20.0 * math.log10(fc_ghz)
    if h <= 22.5:
        dbp = 4.0 * (h_bs - 1.0) * (h - 1.0) * fc_ghz * 1e9 / C_M_S
        pl1 = 28.0 + 22.0 * np.log10(d3) + lf
        pl2 = 28.0 + 40.0 * np.log10(d3) + lf - 9.0 * math.log10(dbp**2 + (h_bs - h) ** 2)
        pl_los = np.where(d2 <= dbp, pl1, pl2)
        pl_nlos = np.maximum(pl_los, 13.54 + 39.08 * np.log10(d3) + lf - 0.6 * (h - 1.5))
    else:
        pl_los = 28.0 + 22.0 * np.log10(d3) + lf
        pl_nlos = -17.5 + (46.0 - 7.0 * math.log10(h)) * np.log10(d3) + 20.0 * math.log10(40.0 * math.pi * fc_ghz / 3.0)
    return np.where(np.asarray(los, dtype=bool), pl_los, pl_nlos)


def shadow_sigma_db(h: float, los: ArrayLike) -> NDArray[np.float64]:
    """σ_SF, dB: TR 38.901 UMa 4 (LoS) / 6 (NLoS) up to 22.5 m, TR 36.777 Table B-3 UMa-AV above."""
    s_los = 4.0 if h <= 22.5 else 4.64 * math.exp(-0.0066 * h)
    return np.where(np.asarray(los, dtype=bool), s_los, 6.0)


# --------------------------------------------------------------------------- antenna


def element_gain_dbi(phi_deg: ArrayLike, theta_deg: ArrayLike) -> NDArray[np.float64]:
    """3GPP element, dBi: 8 − min(min(12(φ/65)², 30) + min(12((θ − 90)/65)², 30), 30); φ off boresight, θ zenith."""
    phi = (np.asarray(phi_deg, dtype=np.float64) + 180.0) % 360.0 - 180.0
    a_h = -np.minimum(12.0 * (phi / 65.0) ** 2, 30.0)
    a_v = -np.minimum(12.0 * ((np.asarray(theta_deg, dtype=np.float64) - 90.0) / 65.0) ** 2, 30.0)
    return 8.0 - np.minimum(-(a_h + a_v), 30.0)


def array_factor_db(theta_deg: ArrayLike, tilt_deg: float = TILT_DEG, n: int = N_ELEMENTS) -> NDArray[np.float64]:
    """Uniform vertical array at 0.5 λ steered ``tilt_deg`` below the horizon: 10·log10(|Σ e^{jπm(cosθ − cosθ_t)}|²/N)
    (10·log10 N at θ = 90° + tilt), dB; exact nulls give −300 dB."""
    theta = np.radians(np.asarray(theta_deg, dtype=np.float64))
    psi = np.pi * (np.cos(theta) - math.cos(math.radians(90.0 + tilt_deg)))
    half = np.sin(psi / 2.0)
    small = np.abs(half) < 1e-9
    # |Σ_{m<N} e^{jmψ}|² = sin²(Nψ/2) / sin²(ψ/2), N² at ψ = 0 (mod 2π)
    power = np.where(small, float(n * n), np.sin(n * psi / 2.0) ** 2 / np.where(small, 1.0, half) ** 2)
    return 10.0 * np.log10(np.maximum(power / n, 1e-30))


def sector_gain_dbi(phi_deg: ArrayLike, theta_deg: ArrayLike, tilt_deg: float = TILT_DEG,
                    n: int = N_ELEMENTS) -> NDArray[np.float64]:  # fmt: skip
    """Element plus array factor, dBi."""
    return element_gain_dbi(phi_deg, theta_deg) + array_factor_db(theta_deg, tilt_deg, n)


# --------------------------------------------------------------------------- geometry


def in_central_hexagon(x: ArrayLike, y: ArrayLike, isd_m: float = ISD_M) -> NDArray[np.bool_]:
    """Whether points (east, north metres from the central mast) lie in the central site's hexagon (closed):
    within ISD/2 of the mast along each neighbour direction (bearings 30°, 90°, 150°)."""
    x, y = np.asarray(x, dtype=np.float64), np.asarray(y, dtype=np.float64)
    inside = np.ones(np.broadcast(x, y).shape, dtype=bool)
    for b in (30.0, 90.0, 150.0):
        r = math.radians(b)
        inside &= np.abs(x * math.sin(r) + y * math.cos(r)) <= isd_m / 2.0 + 1e-9
    return inside


def sample_positions(n: int, rng: np.random.Generator, isd_m: float = ISD_M,
                     min_distance_m: float = MIN_DISTANCE_M) -> NDArray[np.float64]:  # fmt: skip
    """float64 (n, 2): uniform in the central hexagon, farther than ``min_distance_m`` from the mast."""
    out: list[NDArray[np.float64]] = []
    have = 0
    rx, ry = isd_m / 2.0, isd_m / math.sqrt(3.0)
    while have < n:
        p = rng.uniform((-rx, -ry), (rx, ry), (2 * (n - have) + 16, 2))
        p = p[in_central_hexagon(p[:, 0], p[:, 1], isd_m) & (np.hypot(p[:, 0], p[:, 1]) > min_distance_m)]
        out.append(p)
        have += len(p)
    return np.concatenate(out)[:n]


@dataclass(frozen=True)
class Links:
    """Deterministic part of every (position, site, sector) link.

    Attributes
    ----------
    d2d, p_los, pl_los, pl_nlos, sigma_los, sigma_nlos
        float64 (P, S): per position and site (metres, probability, dB).
    gain
        float64 (P, S, 3): sector gain toward the position, dBi.
    """

    d2d: NDArray[np.float64]
    p_los: NDArray[np.float64]
    pl_los: NDArray[np.float64]
    pl_nlos: NDArray[np.float64]
    sigma_los: float
    sigma_nlos: float
    gain: NDArray[np.float64]


def links(xy: ArrayLike, h: float, sites: ArrayLike | None = None, tilt_deg: float = TILT_DEG,
          n: int = N_ELEMENTS, fc_ghz: float = FC_GHZ) -> Links:  # fmt: skip
    """The deterministic link terms from every site to positions ``xy`` (P, 2) at height ``h`` (metres)."""
    p = np.atleast_2d(np.asarray(xy, dtype=np.float64))
    s = site_positions() if sites is None else np.asarray(sites, dtype=np.float64)
    dx = p[:, None, 0] - s[None, :, 0]
    dy = p[:, None, 1] - s[None, :, 1]
    d2 = np.hypot(dx, dy)
    d3 = np.hypot(d2, h - MAST_M)
    bearing = np.degrees(np.arctan2(dx, dy))
    theta = 90.0 + np.degrees(np.arctan2(MAST_M - h, d2))  # zenith angle at the mast; > 90 below the horizon
    az = np.asarray(AZIMUTHS_DEG)
    gain = sector_gain_dbi(bearing[..., None] - az, np.broadcast_to(theta[..., None], bearing.shape + (3,)),
                           tilt_deg, n)  # fmt: skip
    return Links(
        d2d=d2,
        p_los=los_probability(d2, h),
        pl_los=path_loss_db(d2, d3, h, True, fc_ghz),
        pl_nlos=path_loss_db(d2, d3, h, False, fc_ghz),
        sigma_los=float(shadow_sigma_db(h, True)),
        sigma_nlos=float(shadow_sigma_db(h, False)),
        gain=gain,
    )


def _site_loss_draws(lk: Links, rng: np.random.Generator, n_draws: int | None = None) -> NDArray[np.float64]:
    """Path loss plus shadowing, dB, one draw per site: (P, S) or, with ``n_draws``, (n_draws, P, S)."""
    shape = lk.d2d.shape if n_draws is None else (n_draws,) + lk.d2d.shape
    los = rng.random(shape) < lk.p_los
    z = rng.standard_normal(shape)
    return np.where(los, lk.pl_los + lk.sigma_los * z, lk.pl_nlos + lk.sigma_nlos * z)


# --------------------------------------------------------------------------- (a) best server


def best_server_stats(h: float, n_drops: int = 20000, seed: int = 1, load: float = 1.0,
                      tilt_deg: float = TILT_DEG, n: int = N_ELEMENTS) -> dict[str, float]:  # fmt: skip
    """Best-server downlink SINR over the central hexagon at height ``h`` (metres).

    One drop = one uniform position (> 35 m from the mast) and one draw of every site's LoS and shadowing; the
    serving sector is the strongest received one, every other sector interferes at ``load``.

    Returns
    -------
    dict
        ``median_sinr_db``, ``p_below_0db`` (P(SINR < 0 dB)), ``far_share`` (share served by a site more than one
        ISD from the position), ``p10_sinr_db``, ``p90_sinr_db``.
    """
    rng = np.random.default_rng(seed)
    xy = sample_positions(n_drops, rng)
    lk = links(xy, h, tilt_deg=tilt_deg, n=n)
    loss = _site_loss_draws(lk, rng)  # (P, S)
    rx_db = TX_RE_DBM + lk.gain - loss[..., None]  # (P, S, 3)
    rx = 10.0 ** (rx_db.reshape(len(xy), -1) / 10.0)
    best = np.argmax(rx, axis=1)
    sig = rx[np.arange(len(xy)), best]
    interference = load * (rx.sum(axis=1) - sig)
    sinr = 10.0 * np.log10(sig / (10.0 ** (NOISE_DBM / 10.0) + interference))
    far = lk.d2d[np.arange(len(xy)), best // 3] > ISD_M
    return {
        "median_sinr_db": float(np.median(sinr)),
        "p_below_0db": float(np.mean(sinr < 0.0)),
        "far_share": float(np.mean(far)),
        "p10_sinr_db": float(np.percentile(sinr, 10)),
        "p90_sinr_db": float(np.percentile(sinr, 90)),
    }


# --------------------------------------------------------------------------- (b) one cube-tower pair


def pair_sinr_draws(x: float, y: float, h: float, serving_site: int, n_draws: int = 20000, seed: int = 0,
                    load: float = 1.0, sites: ArrayLike | None = None, tilt_deg: float = TILT_DEG,
                    n: int = N_ELEMENTS, fc_ghz: float = FC_GHZ) -> NDArray[np.float64]:  # fmt: skip
    """SINR draws, dB (n_draws,), of a fixed position served by a fixed site.

    The serving sector is that site's best sector toward the position (by gain); the site's other sectors
    interfere under the same LoS state and shadowing as the serving one, every other site independently.

    Parameters
    ----------
    x, y
        The position, east and north metres from the central mast (a projected point minus ``CENTRE_XY``).
    h
        Height above ground, metres.
    serving_site
        Index into ``sites`` (default `site_positions`: 0 the central site).
    sites
        float (S, 2) site positions in the same frame; e.g. ``site_positions(snap_m=10)`` for the sites at their
        cells' centres as bvlos places towers.
    """
    s = site_positions() if sites is None else np.asarray(sites, dtype=np.float64)
    lk = links([[x, y]], h, s, tilt_deg, n, fc_ghz)
    rng = np.random.default_rng(seed)
    loss = _site_loss_draws(lk, rng, n_draws)[:, 0, :]  # (D, S)
    gain = lk.gain[0]  # (S, 3)
    k = int(np.argmax(gain[serving_site]))
    rx = 10.0 ** ((TX_RE_DBM + gain[None, :, :] - loss[:, :, None]) / 10.0)  # (D, S, 3)
    sig = rx[:, serving_site, k]
    interference = load * (rx.reshape(n_draws, -1).sum(axis=1) - sig)
    return np.asarray(10.0 * np.log10(sig / (10.0 ** (NOISE_DBM / 10.0) + interference)))


def pair_reliability(x: float, y: float, h: float, serving_site: int, threshold_db: float = layout.THRESHOLD_DB,
                     n_draws: int = 20000, seed: int = 0, **kw: object) -> tuple[float, float]:  # fmt: skip
    """(P(SINR ≥ threshold_db), median SINR dB) of the pair position–``serving_site``, from `pair_sinr_draws`
    (keywords ``load``, ``sites``, ``tilt_deg``, ``n``, ``fc_ghz`` passed on)."""
    sinr = pair_sinr_draws(x, y, h, serving_site, n_draws, seed, **kw)  # type: ignore[arg-type]
    return float(np.mean(sinr >= threshold_db)), float(np.median(sinr))


def hexagon_cells(cell_m: float = layout.CELL_M, min_distance_m: float = MIN_DISTANCE_M) -> NDArray[np.float64]:
    """float64 (C, 2): the centres of the area's cells (multiples of ``cell_m`` in the central site's frame) in the
    central hexagon and farther than ``min_distance_m`` from its mast."""
    k = np.arange(-40, 41) * cell_m
    x, y = (a.ravel() for a in np.meshgrid(k, k))
    keep = in_central_hexagon(x, y) & (np.hypot(x, y) > min_distance_m)
    return np.column_stack([x[keep], y[keep]])


def best_pair_map(h: float, threshold_db: float = layout.THRESHOLD_DB, n_draws: int = 2000, seed: int = 0,
                  cells: ArrayLike | None = None, load: float = 1.0, sites: ArrayLike | None = None,
                  chunk: int = 200) -> dict[str, NDArray[Any]]:  # fmt: skip
    """What ``layers/sinr.tif`` holds, by Monte-Carlo: per cell the pair (cell, site) of the highest reliability
    P(SINR ≥ threshold_db) over all 19 sites as serving site (`pair_sinr_draws`' model; ties: the higher median),
    and that pair's median SINR.

    Every candidate site of a cell is evaluated on the same ``n_draws`` draws of the sites' LoS and shadowing.

    Returns
    -------
    dict
        ``xy`` (C, 2) the cells (default `hexagon_cells`), ``reliability`` (C,), ``median_sinr_db`` (C,),
        ``site`` int64 (C,) the chosen serving site.
    """
    xy = hexagon_cells() if cells is None else np.atleast_2d(np.asarray(cells, dtype=np.float64))
    rng = np.random.default_rng(seed)
    rel, med = np.empty(len(xy)), np.empty(len(xy))
    best = np.empty(len(xy), dtype=np.int64)
    noise = 10.0 ** (NOISE_DBM / 10.0)
    for a in range(0, len(xy), chunk):
        lk = links(xy[a : a + chunk], h, sites)
        loss = _site_loss_draws(lk, rng, n_draws)  # (D, P, S)
        k = np.argmax(lk.gain, axis=2)  # (P, S): each site's best sector
        g_best = np.take_along_axis(lk.gain, k[..., None], axis=2)[..., 0]
        sig = 10.0 ** ((TX_RE_DBM + g_best[None] - loss) / 10.0)  # (D, P, S)
        total = (10.0 ** ((TX_RE_DBM + lk.gain[None] - loss[..., None]) / 10.0)).sum(axis=(2, 3))  # (D, P)
        sinr = 10.0 * np.log10(sig / (noise + load * (total[..., None] - sig)))
        r = np.mean(sinr >= threshold_db, axis=0)  # (P, S)
        m = np.median(sinr, axis=0)
        j = np.argmax(np.where(r == r.max(axis=1, keepdims=True), m, -np.inf), axis=1)  # max L, then max median
        sl = slice(a, a + len(j))
        rel[sl], med[sl], best[sl] = r[np.arange(len(j)), j], m[np.arange(len(j)), j], j
    return {"xy": xy, "reliability": rel, "median_sinr_db": med, "site": best}


def nearest_site(x: ArrayLike, y: ArrayLike) -> NDArray[np.int64]:
    """The site index (`site_positions`' numbering) nearest to points in the central site's frame: a bvlos tower's
    cell centre (minus ``CENTRE_XY``) to the ``serving_site`` of `pair_reliability`."""
    p = np.column_stack([np.ravel(x), np.ravel(y)]).astype(np.float64)
    d = np.hypot(*(p[:, None, :] - site_positions()[None, :, :]).transpose(2, 0, 1))
    return np.asarray(np.argmin(d, axis=1), dtype=np.int64)


def local_xy(x: ArrayLike, y: ArrayLike) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """Projected EPSG:32635 coordinates of the layout's area to the central site's frame (east, north metres)."""
    return np.asarray(x, dtype=np.float64) - CENTRE_XY[0], np.asarray(y, dtype=np.float64) - CENTRE_XY[1]


if __name__ == "__main__":  # the table of the module docstring
    drops = int(sys.argv[1]) if len(sys.argv) > 1 else 200000
    print("h_m  median_sinr_db  p_below_0db  far_share  p10  p90")
    for hh in (1.5, 10.0, 50.0, 100.0, 120.0, 300.0):
        r = best_server_stats(hh, drops, seed=1)
        print(f"{hh:5g}  {r['median_sinr_db']:+6.2f}  {r['p_below_0db']:.3f}  {r['far_share']:.3f}  "
              f"{r['p10_sinr_db']:+6.2f}  {r['p90_sinr_db']:+6.2f}")  # fmt: skip
