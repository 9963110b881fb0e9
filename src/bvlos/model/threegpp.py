r"""3GPP aerial channel formulas: TR 36.777 Annex B (UMa-AV, UMi-AV, RMa-AV) over TR 38.901, and the 3GPP
sector antenna (element pattern in a uniform vertical array with electrical downtilt).

Every function is a numba ``@njit(cache=True)`` scalar function (float arguments, float result), callable from
other compiled kernels and from Python. The scenario is an int code, ``SCENARIOS[name]``. Distances and heights
in metres, the carrier frequency ``fc`` in GHz (in Hz only inside the breakpoint distances, as the standard
says), angles in degrees, losses and gains in dB.

Height regimes
--------------
The aerial formulas (TR 36.777 Tables B-1, B-2, B-3) apply above ``h_UT = 22.5 m`` (UMa-AV, UMi-AV) and
``h_UT = 10 m`` (RMa-AV); at and below these heights the terrestrial TR 38.901 formulas of the scenario (UMa,
UMi-Street Canyon, RMa: Tables 7.4.1-1 and 7.4.2-1) apply. The standards are continuous across these switch
heights only in the UMa LoS path loss below the breakpoint (``28.0 + 22 log10 d3D + 20 log10 fc`` on both
sides; the breakpoint is about 18 km at 22.5 m and 2.6 GHz), the UMa NLoS shadow fading (6 dB on both sides)
and, to 3e-4 dB, the UMa LoS shadow fading (4 dB against ``4.64 exp(-0.0066 x 22.5) = 3.9997``). Everything
else jumps, as the standards have it (at 2.6 GHz, d2D = 200 m, h_BS = 25 / 10 / 35 m for UMa / UMi / RMa):
the LoS probability (UMa 0.44 -> 0.91, UMi 0.09 -> 0.57, RMa 0.827 -> 0.835: ``exp(-(d2D - 10)/1000)``
against ``18/d2D + exp(-d2D/1000)(1 - 18/d2D)``), the NLoS path loss (UMa +8.1 dB, UMi +10.3 dB,
RMa +5.0 dB), the UMi and RMa LoS path loss (-0.2 dB, +4.2 dB), the UMi LoS / NLoS shadow fading
(4 -> 3.99, 7.82 -> 8 dB) and the RMa ones (4 -> 4.01, 8 -> 6 dB).

Choices (where the standards leave a parameter open or a value out of range)
-----------------------------------------------------------------------------
- ``h_UT`` is clamped to [1.5 m, 300 m] (the lowest terrestrial UE height, the highest aerial one): a drone
  above 300 m sees the 300 m channel. ``h_BS`` is taken as at least 1.5 m in the terrestrial formulas (they
  divide by it or take its logarithm).
- ``d3D`` is taken as at least 1 m (the formulas are logarithmic in it). ``d2D`` is not clamped: beyond the
  validity ranges (d2D <= 4 km for UMa/UMi-AV, 10 km for RMa-AV, 5 km / 10 km for the terrestrial ones) the
  formulas are extrapolated; the caller's interference cut-off bounds the distances used.
- UMa: the effective environment height ``h_E = 1 m`` (TR 38.901 draws it at random: 1 m with probability
  ``1/(1 + C(d2D, h_UT))``, which is 1 for ``h_UT <= 13 m``, else from {12, 15, ..., h_UT - 1.5} m; the fixed
  1 m keeps the formula deterministic and gives the longest breakpoint distance).
- RMa: the average building height ``h = 5 m`` and street width ``W = 20 m`` (TR 38.901 defaults).
- UMa-AV NLoS: TR 36.777 specifies ``-17.5 + (46 - 7 log10 h_UT) log10 d3D + 20 log10(40 pi fc / 3)`` for
  10 < h_UT <= 100 m; the same formula is used up to 300 m (above 100 m Table B-1 gives LoS, so NLoS there
  comes only from a viewshed). The standard takes no maximum with the LoS loss here, neither does this module
  (the NLoS loss is the larger one whenever ``log10 d3D > 13.06 / (24 - 7 log10 h_UT)``, i.e. beyond about
  9 m at 30 m height and 91 m at 300 m).
- The speed of light is the standard's ``c = 3.0e8 m/s``.

Formulas
--------
Line-of-sight probability ``P_LOS(d2D, h_UT)``:

- aerial (Table B-1): ``1`` for ``d2D <= d1``, else ``d1/d2D + exp(-d2D/p1)(1 - d1/d2D)`` with
  UMa-AV (22.5 < h <= 100 m) ``d1 = max(460 log10 h - 700, 18)``, ``p1 = 4300 log10 h - 3800``, 1 above 100 m;
  UMi-AV (22.5 < h <= 300 m) ``d1 = max(294.05 log10 h - 432.94, 18)``, ``p1 = 233.98 log10 h - 0.95``;
  RMa-AV (10 < h <= 40 m) ``d1 = max(1350.8 log10 h - 1602, 18)``, ``p1 = max(15021 log10 h - 16053, 1000)``,
  1 above 40 m.
- terrestrial (Table 7.4.2-1, outdoor): RMa ``1`` for ``d2D <= 10 m``, else ``exp(-(d2D - 10)/1000)``;
  UMi ``1`` for ``d2D <= 18 m``, else ``18/d2D + exp(-d2D/36)(1 - 18/d2D)``; UMa ``1`` for ``d2D <= 18 m``, else
  ``[18/d2D + exp(-d2D/63)(1 - 18/d2D)] (1 + C'(h) 5/4 (d2D/100)^3 exp(-d2D/150))`` with ``C'(h) = 0`` for
  ``h <= 13 m`` and ``((h - 13)/10)^1.5`` above.

Path loss (``PL_FS = 20 log10(40 pi d3D fc / 3)``):

- aerial (Table B-2): UMa-AV LoS ``28.0 + 22 log10 d3D + 20 log10 fc``, NLoS as above;
  UMi-AV LoS ``max(PL_FS, 30.9 + (22.25 - 0.5 log10 h) log10 d3D + 20 log10 fc)``,
  NLoS ``max(PL_LoS, 32.4 + (43.2 - 7.6 log10 h) log10 d3D + 20 log10 fc)``;
  RMa-AV LoS ``max(23.9 - 1.8 log10 h, 20) log10 d3D + 20 log10(40 pi fc / 3)``,
  NLoS ``max(PL_LoS, -12 + (35 - 5.3 log10 h) log10 d3D + 20 log10(40 pi fc / 3))``.
- terrestrial UMa (Table 7.4.1-1): ``d'BP = 4 h'BS h'UT fc[Hz] / c`` with ``h' = h - h_E``;
  LoS ``PL1 = 28.0 + 22 log10 d3D + 20 log10 fc`` for ``d2D <= d'BP``, else
  ``PL2 = 28.0 + 40 log10 d3D + 20 log10 fc - 9 log10(d'BP^2 + (h_BS - h_UT)^2)``;
  NLoS ``max(PL_LoS, 13.54 + 39.08 log10 d3D + 20 log10 fc - 0.6 (h_UT - 1.5))``.
- terrestrial UMi-Street Canyon: ``d'BP`` as UMa with ``h_E = 1 m``;
  LoS ``PL1 = 32.4 + 21 log10 d3D + 20 log10 fc``, ``PL2 = 32.4 + 40 log10 d3D + 20 log10 fc
  - 9.5 log10(d'BP^2 + (h_BS - h_UT)^2)``; NLoS ``max(PL_LoS, 35.3 log10 d3D + 22.4 + 21.3 log10 fc
  - 0.3 (h_UT - 1.5))``.
- terrestrial RMa: ``dBP = 2 pi h_BS h_UT fc[Hz] / c``; LoS ``PL1(d3D) = 20 log10(40 pi d3D fc / 3)
  + min(0.03 h^1.72, 10) log10 d3D - min(0.044 h^1.72, 14.77) + 0.002 log10(h) d3D`` for ``d2D <= dBP``, else
  ``PL2 = PL1(dBP) + 40 log10(d3D / dBP)``; NLoS ``max(PL_LoS, 161.04 - 7.1 log10 W + 7.5 log10 h
  - (24.37 - 3.7 (h/h_BS)^2) log10 h_BS + (43.42 - 3.1 log10 h_BS)(log10 d3D - 3) + 20 log10 fc
  - (3.2 (log10(11.75 h_UT))^2 - 4.97))``.

Shadow fading standard deviation ``sigma_SF``:

- aerial (Table B-3): UMa-AV LoS ``4.64 exp(-0.0066 h)``, NLoS 6; UMi-AV LoS ``max(5 exp(-0.01 h), 2)``,
  NLoS 8; RMa-AV LoS ``4.2 exp(-0.0046 h)``, NLoS 6.
- terrestrial: UMa LoS 4, NLoS 6; UMi LoS 4, NLoS 7.82; RMa LoS 4 (``d2D <= dBP``) or 6 (beyond), NLoS 8.

Antenna (TR 38.901 Table 7.3-1; ``theta`` the zenith angle, 90 deg = the horizon; ``phi`` the azimuth off the
sector's boresight):

- element ``A_H = -min(12 (phi/65)^2, 30)``, ``A_V = -min(12 ((theta - 90)/65)^2, 30)``,
  ``A = G_max - min(-(A_H + A_V), 30)`` with ``G_max = 8 dBi``;
- uniform vertical array of ``N`` elements, half-wavelength spacing, weights steering to the zenith angle
  ``theta_tilt = 90 + tilt`` (electrical downtilt ``tilt`` below the horizon):
  ``AF = |sum_{n=0}^{N-1} exp(j pi n (cos theta - cos theta_tilt))|^2 / N = sin^2(N psi/2) / (N sin^2(psi/2))``,
  ``psi = pi (cos theta - cos theta_tilt)``; ``AF = N`` at the tilt (boresight gain ``8 + 10 log10 N`` dBi).
  Where ``sin(psi/2)`` vanishes the closed form is 0/0 and its limit ``N`` is used; the array's nulls are
  returned as ``ARRAY_NULL_DB`` (a numerical floor, not a 3GPP parameter, so dB sums stay finite).
"""

from __future__ import annotations

import math

import numba

#: Scenario name -> int code passed to the functions.
SCENARIOS: dict[str, int] = {"UMa-AV": 0, "UMi-AV": 1, "RMa-AV": 2}

_UMA = 0
_UMI = 1
_RMA = 2

#: Speed of light used in the breakpoint distances, m/s (TR 38.901's ``c = 3.0e8``).
SPEED_OF_LIGHT = 3.0e8
#: Heights of the UE clamped to this range, metres.
MIN_UT_HEIGHT_M = 1.5
MAX_UT_HEIGHT_M = 300.0
#: Lowest 3D distance used, metres.
MIN_DISTANCE_M = 1.0
#: UMa/UMi effective environment height h_E, metres.
ENVIRONMENT_HEIGHT_M = 1.0
#: RMa average building height h and street width W, metres.
RMA_BUILDING_HEIGHT_M = 5.0
RMA_STREET_WIDTH_M = 20.0
#: Heights above which the aerial (TR 36.777) formulas apply: UMa/UMi, RMa; metres.
UMA_UMI_AERIAL_ABOVE_M = 22.5
RMA_AERIAL_ABOVE_M = 10.0
#: 3GPP element: maximum gain (dBi), 3 dB beamwidth (deg), front-back / side-lobe limit (dB).
ELEMENT_GAIN_DBI = 8.0
ELEMENT_BEAMWIDTH_DEG = 65.0
ELEMENT_FLOOR_DB = 30.0
#: Array factor returned at (and near) the nulls of the array, dB.
ARRAY_NULL_DB = -100.0

_RAD = math.pi / 180.0


# --------------------------------------------------------------------------- helpers


@numba.njit(cache=True)
def _ut_height(h_ut_m: float) -> float:
    h = h_ut_m if h_ut_m > MIN_UT_HEIGHT_M else MIN_UT_HEIGHT_M
    return h if h < MAX_UT_HEIGHT_M else MAX_UT_HEIGHT_M


@numba.njit(cache=True)
def _bs_height(h_bs_m: float) -> float:
    return h_bs_m if h_bs_m > MIN_UT_HEIGHT_M else MIN_UT_HEIGHT_M


@numba.njit(cache=True)
def _distance(d3d_m: float) -> float:
    return d3d_m if d3d_m > MIN_DISTANCE_M else MIN_DISTANCE_M


@numba.njit(cache=True)
def _check(code: int) -> None:
    if code != _UMA and code != _UMI and code != _RMA:
        raise ValueError("unknown 3GPP scenario code (use bvlos.model.threegpp.SCENARIOS)")


@numba.njit(cache=True)
def is_aerial(code: int, h_ut_m: float) -> bool:
    """Whether the TR 36.777 aerial formulas apply at UE height ``h_ut_m`` (m): above 22.5 m (UMa-AV, UMi-AV),
    10 m (RMa-AV); else the terrestrial TR 38.901 ones."""
    _check(code)
    if code == _RMA:
        return h_ut_m > RMA_AERIAL_ABOVE_M
    return h_ut_m > UMA_UMI_AERIAL_ABOVE_M


@numba.njit(cache=True)
def _los_d1_p1(d2d: float, d1: float, p1: float) -> float:
    if d2d <= d1:
        return 1.0
    return d1 / d2d + math.exp(-d2d / p1) * (1.0 - d1 / d2d)


@numba.njit(cache=True)
def _breakpoint_uma_umi(h_bs: float, h_ut: float, fc_ghz: float) -> float:
    """d'BP = 4 h'BS h'UT fc / c (fc in Hz), h' = h - h_E, metres."""
    return 4.0 * (h_bs - ENVIRONMENT_HEIGHT_M) * (h_ut - ENVIRONMENT_HEIGHT_M) * fc_ghz * 1e9 / SPEED_OF_LIGHT


@numba.njit(cache=True)
def _breakpoint_rma(h_bs: float, h_ut: float, fc_ghz: float) -> float:
    """dBP = 2 pi hBS hUT fc / c (fc in Hz), metres."""
    return 2.0 * math.pi * h_bs * h_ut * fc_ghz * 1e9 / SPEED_OF_LIGHT


@numba.njit(cache=True)
def _rma_pl1(d3d: float, fc_ghz: float) -> float:
    h = RMA_BUILDING_HEIGHT_M
    hp = h**1.72
    a = 0.03 * hp if 0.03 * hp < 10.0 else 10.0
    b = 0.044 * hp if 0.044 * hp < 14.77 else 14.77
    free = 20.0 * math.log10(40.0 * math.pi * d3d * fc_ghz / 3.0)
    return free + a * math.log10(d3d) - b + 0.002 * math.log10(h) * d3d


# --------------------------------------------------------------------------- line-of-sight probability


@numba.njit(cache=True)
def los_probability(code: int, d2d_m: float, h_ut_m: float) -> float:
    """Line-of-sight probability of a UE at ``d2d_m`` (m, horizontal) from the tower and ``h_ut_m`` (m) above
    the ground: TR 36.777 Table B-1 above the aerial switch height, TR 38.901 Table 7.4.2-1 (outdoor) below."""
    _check(code)
    h = _ut_height(h_ut_m)
    d = d2d_m
    lg = math.log10(h)
    if code == _UMA:
        if h > UMA_UMI_AERIAL_ABOVE_M:
            if h > 100.0:
                return 1.0
            d1 = 460.0 * lg - 700.0
            return _los_d1_p1(d, d1 if d1 > 18.0 else 18.0, 4300.0 * lg - 3800.0)
        if d <= 18.0:
            return 1.0
        c = 0.0 if h <= 13.0 else ((h - 13.0) / 10.0) ** 1.5
        base = 18.0 / d + math.exp(-d / 63.0) * (1.0 - 18.0 / d)
        return base * (1.0 + c * 1.25 * (d / 100.0) ** 3 * math.exp(-d / 150.0))
    if code == _UMI:
        if h > UMA_UMI_AERIAL_ABOVE_M:
            d1 = 294.05 * lg - 432.94
            return _los_d1_p1(d, d1 if d1 > 18.0 else 18.0, 233.98 * lg - 0.95)
        return _los_d1_p1(d, 18.0, 36.0)
    if h > RMA_AERIAL_ABOVE_M:
        if h > 40.0:
            return 1.0
        d1 = 1350.8 * lg - 1602.0
        p1 = 15021.0 * lg - 16053.0
        return _los_d1_p1(d, d1 if d1 > 18.0 else 18.0, p1 if p1 > 1000.0 else 1000.0)
    if d <= 10.0:
        return 1.0
    return math.exp(-(d - 10.0) / 1000.0)


# --------------------------------------------------------------------------- path loss


@numba.njit(cache=True)
def path_loss_los_db(code: int, d2d_m: float, d3d_m: float, h_bs_m: float, h_ut_m: float, fc_ghz: float) -> float:
    """Line-of-sight path loss (dB) at horizontal / 3D distances ``d2d_m`` / ``d3d_m`` (m), tower and UE heights
    ``h_bs_m`` / ``h_ut_m`` (m), carrier ``fc_ghz`` (GHz): TR 36.777 Table B-2 or TR 38.901 Table 7.4.1-1."""
    _check(code)
    h = _ut_height(h_ut_m)
    d3 = _distance(d3d_m)
    lf = 20.0 * math.log10(fc_ghz)
    if code == _UMA:
        if h > UMA_UMI_AERIAL_ABOVE_M:
            return 28.0 + 22.0 * math.log10(d3) + lf
        hb = _bs_height(h_bs_m)
        bp = _breakpoint_uma_umi(hb, h, fc_ghz)
        if d2d_m <= bp:
            return 28.0 + 22.0 * math.log10(d3) + lf
        return 28.0 + 40.0 * math.log10(d3) + lf - 9.0 * math.log10(bp * bp + (hb - h) ** 2)
    if code == _UMI:
        if h > UMA_UMI_AERIAL_ABOVE_M:
            fs = 20.0 * math.log10(40.0 * math.pi * d3 * fc_ghz / 3.0)
            pl = 30.9 + (22.25 - 0.5 * math.log10(h)) * math.log10(d3) + lf
            return pl if pl > fs else fs
        hb = _bs_height(h_bs_m)
        bp = _breakpoint_uma_umi(hb, h, fc_ghz)
        if d2d_m <= bp:
            return 32.4 + 21.0 * math.log10(d3) + lf
        return 32.4 + 40.0 * math.log10(d3) + lf - 9.5 * math.log10(bp * bp + (hb - h) ** 2)
    if h > RMA_AERIAL_ABOVE_M:
        slope = 23.9 - 1.8 * math.log10(h)
        slope = slope if slope > 20.0 else 20.0
        return slope * math.log10(d3) + 20.0 * math.log10(40.0 * math.pi * fc_ghz / 3.0)
    hb = _bs_height(h_bs_m)
    bp = _breakpoint_rma(hb, h, fc_ghz)
    if d2d_m <= bp:
        return _rma_pl1(d3, fc_ghz)
    return _rma_pl1(bp, fc_ghz) + 40.0 * math.log10(d3 / bp)


@numba.njit(cache=True)
def path_loss_nlos_db(code: int, d2d_m: float, d3d_m: float, h_bs_m: float, h_ut_m: float, fc_ghz: float) -> float:
    """Non-line-of-sight path loss (dB), arguments as
    [`path_loss_los_db`][bvlos.model.threegpp.path_loss_los_db]; the maximum with the LoS loss wherever the
    standard takes it (everywhere but UMa-AV)."""
    _check(code)
    h = _ut_height(h_ut_m)
    d3 = _distance(d3d_m)
    lg_d = math.log10(d3)
    lf = 20.0 * math.log10(fc_ghz)
    if code == _UMA and h > UMA_UMI_AERIAL_ABOVE_M:
        return -17.5 + (46.0 - 7.0 * math.log10(h)) * lg_d + 20.0 * math.log10(40.0 * math.pi * fc_ghz / 3.0)
    los = path_loss_los_db(code, d2d_m, d3d_m, h_bs_m, h_ut_m, fc_ghz)
    if code == _UMA:
        pl = 13.54 + 39.08 * lg_d + lf - 0.6 * (h - 1.5)
    elif code == _UMI:
        if h > UMA_UMI_AERIAL_ABOVE_M:
            pl = 32.4 + (43.2 - 7.6 * math.log10(h)) * lg_d + lf
        else:
            pl = 35.3 * lg_d + 22.4 + 21.3 * math.log10(fc_ghz) - 0.3 * (h - 1.5)
    elif h > RMA_AERIAL_ABOVE_M:
        pl = -12.0 + (35.0 - 5.3 * math.log10(h)) * lg_d + 20.0 * math.log10(40.0 * math.pi * fc_ghz / 3.0)
    else:
        hb = _bs_height(h_bs_m)
        bh = RMA_BUILDING_HEIGHT_M
        pl = (
            161.04
            - 7.1 * math.log10(RMA_STREET_WIDTH_M)
            + 7.5 * math.log10(bh)
            - (24.37 - 3.7 * (bh / hb) ** 2) * math.log10(hb)
            + (43.42 - 3.1 * math.log10(hb)) * (lg_d - 3.0)
            + lf
            - (3.2 * math.log10(11.75 * h) ** 2 - 4.97)
        )
    return pl if pl > los else los


# --------------------------------------------------------------------------- shadow fading


@numba.njit(cache=True)
def shadow_sigma_db(
    code: int, los: bool, d2d_m: float, d3d_m: float, h_bs_m: float, h_ut_m: float, fc_ghz: float
) -> float:
    """Shadow-fading standard deviation (dB) in LoS (``los``) or NLoS, other arguments as
    [`path_loss_los_db`][bvlos.model.threegpp.path_loss_los_db] (``d3d_m`` is not used; the RMa terrestrial LoS
    value depends on the breakpoint, hence ``d2d_m``, ``h_bs_m`` and ``fc_ghz``): TR 36.777 Table B-3 or
    TR 38.901 Table 7.4.1-1."""
    _check(code)
    h = _ut_height(h_ut_m)
    if code == _UMA:
        if h > UMA_UMI_AERIAL_ABOVE_M:
            return 4.64 * math.exp(-0.0066 * h) if los else 6.0
        return 4.0 if los else 6.0
    if code == _UMI:
        if h > UMA_UMI_AERIAL_ABOVE_M:
            if los:
                s = 5.0 * math.exp(-0.01 * h)
                return s if s > 2.0 else 2.0
            return 8.0
        return 4.0 if los else 7.82
    if h > RMA_AERIAL_ABOVE_M:
        return 4.2 * math.exp(-0.0046 * h) if los else 6.0
    if not los:
        return 8.0
    return 4.0 if d2d_m <= _breakpoint_rma(_bs_height(h_bs_m), h, fc_ghz) else 6.0


# --------------------------------------------------------------------------- antenna


@numba.njit(cache=True)
def element_gain_dbi(phi_deg: float, theta_deg: float) -> float:
    """Gain (dBi) of the 3GPP antenna element toward azimuth ``phi_deg`` off boresight (any value; wrapped to
    [-180, 180)) and zenith angle ``theta_deg`` (90 = the horizon): 8 dBi at boresight, 30 dB down at most."""
    phi = (phi_deg + 180.0) % 360.0 - 180.0
    a_h = 12.0 * (phi / ELEMENT_BEAMWIDTH_DEG) ** 2
    a_h = a_h if a_h < ELEMENT_FLOOR_DB else ELEMENT_FLOOR_DB
    a_v = 12.0 * ((theta_deg - 90.0) / ELEMENT_BEAMWIDTH_DEG) ** 2
    a_v = a_v if a_v < ELEMENT_FLOOR_DB else ELEMENT_FLOOR_DB
    att = a_h + a_v
    return ELEMENT_GAIN_DBI - (att if att < ELEMENT_FLOOR_DB else ELEMENT_FLOOR_DB)


@numba.njit(cache=True)
def array_factor_db(theta_deg: float, tilt_deg: float, n_elements: int) -> float:
    """Array factor (dB) of ``n_elements`` vertical elements at half-wavelength spacing steered to the zenith
    angle ``90 + tilt_deg`` (electrical downtilt below the horizon), toward zenith angle ``theta_deg``:
    ``10 log10 N`` at the tilt, ``ARRAY_NULL_DB`` at the nulls."""
    n = float(n_elements)
    psi = math.pi * (math.cos(theta_deg * _RAD) - math.cos((90.0 + tilt_deg) * _RAD))
    s = math.sin(0.5 * psi)
    if abs(s) < 1e-9:  # 0/0: the main lobe (or a grating lobe), limit N
        af = n
    else:
        num = math.sin(0.5 * n * psi)
        af = num * num / (n * s * s)
    floor = 10.0 ** (ARRAY_NULL_DB / 10.0)
    return 10.0 * math.log10(af) if af > floor else ARRAY_NULL_DB


@numba.njit(cache=True)
def sector_gain_dbi(phi_deg: float, theta_deg: float, tilt_deg: float, n_elements: int) -> float:
    """Gain (dBi) of a 3GPP sector antenna: [`element_gain_dbi`][bvlos.model.threegpp.element_gain_dbi] plus
    [`array_factor_db`][bvlos.model.threegpp.array_factor_db]."""
    return element_gain_dbi(phi_deg, theta_deg) + array_factor_db(theta_deg, tilt_deg, n_elements)
