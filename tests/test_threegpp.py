"""The 3GPP aerial channel formulas (bvlos.model.threegpp): TR 36.777 Annex B over TR 38.901, and the sector
antenna.

The issue's test vectors are checked to 1e-4 dB / 1e-6; every other expected number is worked out by hand in
the comments, with plain ``math`` in the test (the formulas retyped from the standards), never with bvlos.
"""

from __future__ import annotations

import math
from collections.abc import Callable

import numpy as np
import pytest

from bvlos.model.threegpp import (
    ARRAY_NULL_DB,
    SCENARIOS,
    array_factor_db,
    element_gain_dbi,
    is_aerial,
    los_probability,
    path_loss_los_db,
    path_loss_nlos_db,
    sector_gain_dbi,
    shadow_sigma_db,
)

UMA, UMI, RMA = SCENARIOS["UMa-AV"], SCENARIOS["UMi-AV"], SCENARIOS["RMa-AV"]
LG = math.log10


def test_scenario_codes() -> None:
    assert SCENARIOS == {"UMa-AV": 0, "UMi-AV": 1, "RMa-AV": 2}
    with pytest.raises(ValueError, match="scenario"):
        los_probability(7, 100.0, 50.0)


# -- the test vectors ----------------------------------------------------------------------------------
@pytest.mark.parametrize(
    ("code", "h", "d2d", "expected"),
    [(UMA, 50.0, 500.0, 0.888749), (RMA, 25.0, 800.0, 0.904100), (UMI, 100.0, 300.0, 0.771170)],
)
def test_los_probability_vectors(code: int, h: float, d2d: float, expected: float) -> None:
    assert los_probability(code, d2d, h) == pytest.approx(expected, abs=1e-6)


@pytest.mark.parametrize(
    ("code", "h", "d3d", "los", "nlos"),
    [
        (UMA, 100.0, 520.0, 96.0515, 110.1533),
        (RMA, 50.0, 1000.0, 103.2668, 106.7276),
        (UMI, 100.0, 200.0, 88.0964, 105.1283),
    ],
)
def test_path_loss_vectors(code: int, h: float, d3d: float, los: float, nlos: float) -> None:
    # The vectors give d3D; the aerial formulas use only d3D and h_UT (d2D and h_BS are irrelevant above the
    # switch height).
    assert path_loss_los_db(code, d3d, d3d, 25.0, h, 2.6) == pytest.approx(los, abs=1e-4)
    assert path_loss_nlos_db(code, d3d, d3d, 25.0, h, 2.6) == pytest.approx(nlos, abs=1e-4)


def test_shadow_fading_vector() -> None:
    assert shadow_sigma_db(UMA, True, 500.0, 520.0, 25.0, 100.0, 2.6) == pytest.approx(2.398190, abs=1e-6)


# -- our own vector at h = 200 m, by hand ---------------------------------------------------------------------
def test_own_vector_at_200_m() -> None:
    h, fc, h_bs = 200.0, 2.0, 25.0
    # log10(200) = 2.301030; 20 log10(2.0) = 6.020600; 40π·2.0/3 = 83.775804, 20 log10(83.775804) = 38.462372.
    lh = LG(h)
    assert lh == pytest.approx(2.301030, abs=1e-6)

    # UMi-AV LoS probability at d2D = 400 m (Table B-1, 22.5 < h <= 300 m):
    #   d1 = max(294.05·2.301030 - 432.94, 18) = max(676.6179 - 432.94, 18) = 243.6779 m
    #   p1 = 233.98·2.301030 - 0.95 = 538.3950 - 0.95 = 537.4450 m
    #   d1/d2D = 243.6779/400 = 0.609195; exp(-400/537.4450) = exp(-0.744263) = 0.475085
    #   P = 0.609195 + 0.475085·(1 - 0.609195) = 0.609195 + 0.475085·0.390805 = 0.609195 + 0.185665 = 0.794860
    d1 = max(294.05 * lh - 432.94, 18.0)
    p1 = 233.98 * lh - 0.95
    assert (d1, p1) == (pytest.approx(243.6779, abs=1e-4), pytest.approx(537.4450, abs=1e-4))
    p = d1 / 400.0 + math.exp(-400.0 / p1) * (1.0 - d1 / 400.0)
    assert p == pytest.approx(0.794860, abs=1e-6)
    assert los_probability(UMI, 400.0, h) == pytest.approx(p, abs=1e-9)
    # UMa-AV above 100 m and RMa-AV above 40 m: always LoS.
    assert los_probability(UMA, 400.0, h) == 1.0
    assert los_probability(RMA, 400.0, h) == 1.0

    # d2D = 300 m from a 25 m mast: d3D = sqrt(300² + 175²) = sqrt(90000 + 30625) = sqrt(120625) = 347.3111 m,
    # log10(347.3111) = 2.540719.
    d2d = 300.0
    d3d = math.sqrt(300.0**2 + 175.0**2)
    ld = LG(d3d)
    assert (d3d, ld) == (pytest.approx(347.3111, abs=1e-4), pytest.approx(2.540719, abs=1e-6))

    # UMa-AV LoS: 28.0 + 22·2.540719 + 6.020600 = 28.0 + 55.895811 + 6.020600 = 89.916411 dB
    uma_los = 28.0 + 22.0 * ld + 20.0 * LG(fc)
    assert uma_los == pytest.approx(89.916411, abs=1e-5)
    assert path_loss_los_db(UMA, d2d, d3d, h_bs, h, fc) == pytest.approx(uma_los, abs=1e-9)
    # UMa-AV NLoS: 46 - 7·2.301030 = 29.892790; -17.5 + 29.892790·2.540719 + 38.462372
    #   = -17.5 + 75.949170 + 38.462372 = 96.911542 dB
    uma_nlos = -17.5 + (46.0 - 7.0 * lh) * ld + 20.0 * LG(40.0 * math.pi * fc / 3.0)
    assert uma_nlos == pytest.approx(96.911542, abs=1e-5)
    assert path_loss_nlos_db(UMA, d2d, d3d, h_bs, h, fc) == pytest.approx(uma_nlos, abs=1e-9)

    # UMi-AV LoS: PL_FS = 20 log10(40π·347.3111·2.0/3) = 89.276745; 22.25 - 0.5·2.301030 = 21.099485;
    #   30.9 + 21.099485·2.540719 + 6.020600 = 30.9 + 53.607855 + 6.020600 = 90.528455 > PL_FS -> 90.528455 dB
    umi_fs = 20.0 * LG(40.0 * math.pi * d3d * fc / 3.0)
    umi_los = 30.9 + (22.25 - 0.5 * lh) * ld + 20.0 * LG(fc)
    assert (umi_fs, umi_los) == (pytest.approx(89.276745, abs=1e-5), pytest.approx(90.528455, abs=1e-5))
    assert path_loss_los_db(UMI, d2d, d3d, h_bs, h, fc) == pytest.approx(umi_los, abs=1e-9)
    # UMi-AV NLoS: 43.2 - 7.6·2.301030 = 25.712172; 32.4 + 25.712172·2.540719 + 6.020600 = 103.747995 dB
    umi_nlos = 32.4 + (43.2 - 7.6 * lh) * ld + 20.0 * LG(fc)
    assert umi_nlos == pytest.approx(103.747995, abs=1e-5)
    assert path_loss_nlos_db(UMI, d2d, d3d, h_bs, h, fc) == pytest.approx(umi_nlos, abs=1e-9)

    # RMa-AV LoS: 23.9 - 1.8·2.301030 = 19.758146 < 20, so the slope is 20:
    #   20·2.540719 + 38.462372 = 50.814373 + 38.462372 = 89.276745 dB (free space exactly)
    rma_los = 20.0 * ld + 20.0 * LG(40.0 * math.pi * fc / 3.0)
    assert rma_los == pytest.approx(89.276745, abs=1e-5)
    assert path_loss_los_db(RMA, d2d, d3d, h_bs, h, fc) == pytest.approx(rma_los, abs=1e-9)
    # RMa-AV NLoS: 35 - 5.3·2.301030 = 22.804541; -12 + 22.804541·2.540719 + 38.462372 = 84.402295 dB,
    #   below the LoS loss, so NLoS = max(89.276745, 84.402295) = 89.276745 dB
    rma_nlos = -12.0 + (35.0 - 5.3 * lh) * ld + 20.0 * LG(40.0 * math.pi * fc / 3.0)
    assert rma_nlos == pytest.approx(84.402295, abs=1e-5)
    assert path_loss_nlos_db(RMA, d2d, d3d, h_bs, h, fc) == pytest.approx(rma_los, abs=1e-9)

    # Shadow fading: UMa-AV LoS 4.64·exp(-0.0066·200) = 4.64·exp(-1.32) = 4.64·0.267135 = 1.239508 dB;
    #   UMi-AV LoS max(5·exp(-2), 2) = max(0.676676, 2) = 2 dB; RMa-AV LoS 4.2·exp(-0.92) = 4.2·0.398519
    #   = 1.673780 dB; NLoS 6 / 8 / 6 dB.
    assert shadow_sigma_db(UMA, True, d2d, d3d, h_bs, h, fc) == pytest.approx(1.239508, abs=1e-6)
    assert shadow_sigma_db(UMI, True, d2d, d3d, h_bs, h, fc) == 2.0
    assert shadow_sigma_db(RMA, True, d2d, d3d, h_bs, h, fc) == pytest.approx(1.673780, abs=1e-6)
    assert [shadow_sigma_db(c, False, d2d, d3d, h_bs, h, fc) for c in (UMA, UMI, RMA)] == [6.0, 8.0, 6.0]


def test_known_porting_bugs_are_avoided() -> None:
    # RMa-AV NLoS uses 20 log10(40π fc/3), not 4π: at h = 50 m, d3D = 1000 m, 2.6 GHz the 4π form would be
    # 20 dB lower (106.7276 - 20 = 86.73 < the LoS 103.2668, so the max would hide it as 103.2668).
    assert path_loss_nlos_db(RMA, 1000.0, 1000.0, 35.0, 50.0, 2.6) == pytest.approx(106.7276, abs=1e-4)
    # UMi-AV NLoS keeps log10 d3D: it grows with distance ((43.2 - 7.6·2)·log10 2 = 28.0·0.30103 = 8.43 dB per
    # doubling at 100 m).
    a = path_loss_nlos_db(UMI, 200.0, 200.0, 10.0, 100.0, 2.6)
    b = path_loss_nlos_db(UMI, 400.0, 400.0, 10.0, 100.0, 2.6)
    assert b - a == pytest.approx((43.2 - 7.6 * 2.0) * LG(2.0), abs=1e-9)
    # Terrestrial RMa: exp(-(d2D - 10)/1000), not /100 (see test_terrestrial_los_probability).


# -- the terrestrial TR 38.901 formulas, by hand ----------------------------------------------------------------
def test_terrestrial_los_probability() -> None:
    # RMa, h = 1.5 m, d2D = 510 m: exp(-(510 - 10)/1000) = exp(-0.5) = 0.606531 (the /100 bug: 0.006738).
    assert los_probability(RMA, 510.0, 1.5) == pytest.approx(0.606531, abs=1e-6)
    assert los_probability(RMA, 10.0, 1.5) == 1.0
    # UMi, d2D = 72 m: 18/72 + exp(-72/36)(1 - 18/72) = 0.25 + 0.135335·0.75 = 0.25 + 0.101501 = 0.351501.
    assert los_probability(UMI, 72.0, 10.0) == pytest.approx(0.351501, abs=1e-6)
    assert los_probability(UMI, 18.0, 10.0) == 1.0
    # UMa, h = 18 m, d2D = 150 m: C'(18) = (5/10)^1.5 = 0.353553;
    #   base = 18/150 + exp(-150/63)(1 - 0.12) = 0.12 + 0.092462·0.88 = 0.201367;
    #   factor = 1 + 0.353553·1.25·(1.5)³·exp(-1) = 1 + 0.353553·1.25·3.375·0.367879 = 1.548712;
    #   P = 0.201367·1.548712 = 0.311859.
    assert los_probability(UMA, 150.0, 18.0) == pytest.approx(0.311859, abs=1e-6)
    # UMa at h <= 13 m: C' = 0, the UMi form with 63 m: 18/150 + 0.092462·0.88 = 0.201367.
    assert los_probability(UMA, 150.0, 13.0) == pytest.approx(0.201367, abs=1e-6)


def test_terrestrial_uma_path_loss_beyond_the_breakpoint() -> None:
    # h_BS = 25 m, h_UT = 1.5 m, 2.6 GHz: d'BP = 4·24·0.5·2.6e9/3e8 = 416 m. d2D = 1000 m > d'BP:
    #   d3D = sqrt(1000² + 23.5²) = 1000.276087, log10 = 3.000120;
    #   PL2 = 28 + 40·3.000120 + 8.299467 - 9·log10(416² + 23.5²) = 28 + 120.004795 + 8.299467 - 9·5.239570
    #       = 109.148129 dB
    #   NLoS' = 13.54 + 39.08·3.000120 + 8.299467 - 0.6·0 = 139.084152 dB > PL2.
    d3d = math.hypot(1000.0, 23.5)
    assert path_loss_los_db(UMA, 1000.0, d3d, 25.0, 1.5, 2.6) == pytest.approx(109.148129, abs=1e-5)
    assert path_loss_nlos_db(UMA, 1000.0, d3d, 25.0, 1.5, 2.6) == pytest.approx(139.084152, abs=1e-5)
    # Below the breakpoint, d2D = 400 m: PL1 = 28 + 22 log10 d3D + 20 log10 fc.
    d3d = math.hypot(400.0, 23.5)
    assert path_loss_los_db(UMA, 400.0, d3d, 25.0, 1.5, 2.6) == pytest.approx(28 + 22 * LG(d3d) + 20 * LG(2.6))


def test_terrestrial_umi_path_loss() -> None:
    # h_BS = 10 m, h_UT = 1.5 m: d'BP = 4·9·0.5·2.6e9/3e8 = 156 m. d2D = 100 m: d3D = sqrt(100² + 8.5²)
    #   = 100.360600, log10 = 2.001563; PL1 = 32.4 + 21·2.001563 + 8.299467 = 82.732295 dB;
    #   NLoS' = 35.3·2.001563 + 22.4 + 21.3·log10 2.6 (= 8.838932) - 0 = 101.894115 dB.
    d3d = math.hypot(100.0, 8.5)
    assert path_loss_los_db(UMI, 100.0, d3d, 10.0, 1.5, 2.6) == pytest.approx(82.732295, abs=1e-5)
    assert path_loss_nlos_db(UMI, 100.0, d3d, 10.0, 1.5, 2.6) == pytest.approx(101.894115, abs=1e-5)
    # Beyond d'BP (d2D = 300 m): PL2 = 32.4 + 40 log10 d3D + 20 log10 fc - 9.5 log10(156² + 8.5²).
    d3d = math.hypot(300.0, 8.5)
    pl2 = 32.4 + 40 * LG(d3d) + 20 * LG(2.6) - 9.5 * LG(156.0**2 + 8.5**2)
    assert path_loss_los_db(UMI, 300.0, d3d, 10.0, 1.5, 2.6) == pytest.approx(pl2, abs=1e-9)


def test_terrestrial_rma_path_loss_and_shadowing() -> None:
    # h_BS = 35 m, h_UT = 1.5 m, 2.6 GHz: dBP = 2π·35·1.5·2.6e9/3e8 = 2858.849 m. Building height h = 5 m:
    #   5^1.72 = 15.930463; min(0.03·15.930463, 10) = 0.477914; min(0.044·15.930463, 14.77) = 0.700940;
    #   0.002·log10 5 = 0.002·0.698970.
    # d2D = 1000 m: d3D = sqrt(1000² + 33.5²) = 1000.560968, log10 = 3.000244;
    #   PL1 = 20 log10(40π·1000.560968·2.6/3) (= 100.746110) + 0.477914·3.000244 - 0.700940
    #       + 0.001398·1000.560968 = 100.746110 + 1.433858 - 0.700940 + 1.398724 = 102.877752 dB.
    d3d = math.hypot(1000.0, 33.5)
    assert path_loss_los_db(RMA, 1000.0, d3d, 35.0, 1.5, 2.6) == pytest.approx(102.877752, abs=1e-5)
    # NLoS' = 161.04 - 7.1 log10 20 (9.237313) + 7.5 log10 5 (5.242275) - (24.37 - 3.7(5/35)²) log10 35
    #   (37.512345) + (43.42 - 3.1 log10 35)(log10 d3D - 3) (38.633389·0.000244) + 8.299467
    #   - (3.2 (log10 17.625)² - 4.97) (-0.000919) = 127.842412 dB.
    assert path_loss_nlos_db(RMA, 1000.0, d3d, 35.0, 1.5, 2.6) == pytest.approx(127.842412, abs=1e-5)
    # d2D = 5000 m > dBP: PL1(dBP) = 114.812386; 40 log10(5000.112224/2858.849315) = 9.711539;
    #   PL2 = 124.523925 dB.
    d3d_far = math.hypot(5000.0, 33.5)
    assert path_loss_los_db(RMA, 5000.0, d3d_far, 35.0, 1.5, 2.6) == pytest.approx(124.523925, abs=1e-5)
    # sigma_SF: LoS 4 dB before dBP, 6 dB beyond; NLoS 8 dB.
    assert shadow_sigma_db(RMA, True, 1000.0, d3d, 35.0, 1.5, 2.6) == 4.0
    assert shadow_sigma_db(RMA, True, 5000.0, d3d_far, 35.0, 1.5, 2.6) == 6.0
    assert shadow_sigma_db(RMA, False, 1000.0, d3d, 35.0, 1.5, 2.6) == 8.0


def test_terrestrial_shadowing() -> None:
    assert [shadow_sigma_db(UMA, los, 100.0, 100.0, 25.0, 10.0, 2.6) for los in (True, False)] == [4.0, 6.0]
    assert [shadow_sigma_db(UMI, los, 100.0, 100.0, 10.0, 10.0, 2.6) for los in (True, False)] == [4.0, 7.82]


# -- switch heights and clamps -----------------------------------------------------------------------------------
def test_aerial_switch_heights() -> None:
    assert not is_aerial(UMA, 22.5) and is_aerial(UMA, 22.51)
    assert not is_aerial(UMI, 22.5) and is_aerial(UMI, 22.51)
    assert not is_aerial(RMA, 10.0) and is_aerial(RMA, 10.01)


@pytest.mark.parametrize("d2d", [50.0, 200.0, 1000.0, 3000.0])
def test_continuous_at_the_switch_where_the_standards_are(d2d: float) -> None:
    below, above = 22.5, 22.5 + 1e-7
    d3 = [math.hypot(d2d, 25.0 - h) for h in (below, above)]
    # UMa LoS path loss: 28.0 + 22 log10 d3D + 20 log10 fc on both sides (d'BP = 4·24·21.5·2.6e9/3e8 = 17888 m).
    los = [path_loss_los_db(UMA, d2d, d, 25.0, h, 2.6) for d, h in zip(d3, (below, above), strict=True)]
    assert los[1] == pytest.approx(los[0], abs=1e-6)
    # UMa shadow fading: NLoS 6 dB on both sides; LoS 4 dB against 4.64 exp(-0.0066·22.5) = 3.99969 dB.
    nlos_sf = [shadow_sigma_db(UMA, False, d2d, d, 25.0, h, 2.6) for d, h in zip(d3, (below, above), strict=True)]
    assert nlos_sf == [6.0, 6.0]
    los_sf = [shadow_sigma_db(UMA, True, d2d, d, 25.0, h, 2.6) for d, h in zip(d3, (below, above), strict=True)]
    assert los_sf[0] == 4.0 and los_sf[1] == pytest.approx(3.99969, abs=1e-5)


def test_jumps_at_the_switch_where_the_standards_have_them() -> None:
    # d2D = 200 m, 2.6 GHz (the module docstring's table).
    def jump(fn: Callable[..., float], code: int, h_bs: float, h: float) -> float:
        d3 = [math.hypot(200.0, h_bs - x) for x in (h, h + 1e-7)]
        return fn(code, 200.0, d3[1], h_bs, h + 1e-7, 2.6) - fn(code, 200.0, d3[0], h_bs, h, 2.6)

    assert los_probability(UMA, 200.0, 22.5 + 1e-7) - los_probability(UMA, 200.0, 22.5) == pytest.approx(0.47, abs=0.01)
    assert los_probability(UMI, 200.0, 22.5 + 1e-7) - los_probability(UMI, 200.0, 22.5) == pytest.approx(0.48, abs=0.01)
    # RMa at 10 m: exp(-190/1000) = 0.826959 -> 18/200 + exp(-0.2)(1 - 0.09) = 0.09 + 0.818731·0.91 = 0.835045.
    assert los_probability(RMA, 200.0, 10.0) == pytest.approx(0.826959, abs=1e-6)
    assert los_probability(RMA, 200.0, 10.0 + 1e-7) == pytest.approx(0.835045, abs=1e-6)
    assert jump(path_loss_nlos_db, UMA, 25.0, 22.5) == pytest.approx(8.1, abs=0.1)
    assert jump(path_loss_nlos_db, UMI, 10.0, 22.5) == pytest.approx(10.3, abs=0.1)
    assert jump(path_loss_nlos_db, RMA, 35.0, 10.0) == pytest.approx(5.0, abs=0.1)
    assert jump(path_loss_los_db, UMI, 10.0, 22.5) == pytest.approx(-0.2, abs=0.05)
    assert jump(path_loss_los_db, RMA, 35.0, 10.0) == pytest.approx(4.2, abs=0.1)


def test_clamps() -> None:
    # h_UT above 300 m is 300 m; below 1.5 m is 1.5 m; d3D below 1 m is 1 m.
    for code in (UMA, UMI, RMA):
        for fn in (path_loss_los_db, path_loss_nlos_db):
            assert fn(code, 900.0, 1000.0, 25.0, 500.0, 2.0) == fn(code, 900.0, 1000.0, 25.0, 300.0, 2.0)
            assert fn(code, 900.0, 1000.0, 25.0, 0.5, 2.0) == fn(code, 900.0, 1000.0, 25.0, 1.5, 2.0)
            assert fn(code, 0.0, 0.2, 25.0, 50.0, 2.0) == fn(code, 0.0, 1.0, 25.0, 50.0, 2.0)
        assert los_probability(code, 900.0, 1000.0) == los_probability(code, 900.0, 300.0)
    # At d3D = 1 m the UMa-AV LoS loss is 28.0 + 0 + 20 log10 2 = 34.020600 dB.
    assert path_loss_los_db(UMA, 0.0, 0.0, 25.0, 50.0, 2.0) == pytest.approx(34.020600, abs=1e-6)
    # UMa-AV NLoS at 300 m height follows the 10-100 m formula: 46 - 7 log10 300 = 28.660924.
    nlos = path_loss_nlos_db(UMA, 1000.0, 1000.0, 25.0, 300.0, 2.0)
    assert nlos == pytest.approx(-17.5 + (46 - 7 * LG(300.0)) * 3.0 + 20 * LG(40 * math.pi * 2.0 / 3), abs=1e-9)


# -- the antenna ----------------------------------------------------------------------------------------------
def test_element_pattern() -> None:
    assert element_gain_dbi(0.0, 90.0) == 8.0  # boresight
    # 12·(32.5/65)² = 3 dB down in each plane, 6 dB in both: 5, 5, 2 dBi.
    assert element_gain_dbi(32.5, 90.0) == pytest.approx(5.0)
    assert element_gain_dbi(-32.5, 90.0) == pytest.approx(5.0)
    assert element_gain_dbi(0.0, 90.0 + 32.5) == pytest.approx(5.0)
    assert element_gain_dbi(0.0, 90.0 - 32.5) == pytest.approx(5.0)
    assert element_gain_dbi(32.5, 122.5) == pytest.approx(2.0)
    # 30 dB floor: behind (A_H = -30), and 23.0 + 12.0 = 35 dB capped to 30 (phi 90, theta 155).
    assert element_gain_dbi(180.0, 90.0) == pytest.approx(-22.0)
    assert element_gain_dbi(90.0, 155.0) == pytest.approx(-22.0)
    assert element_gain_dbi(180.0, 0.0) == pytest.approx(-22.0)
    # Azimuths wrap: 350 = -10; 12·(10/65)² = 0.284024 dB down.
    assert element_gain_dbi(350.0, 90.0) == pytest.approx(8.0 - 0.284024, abs=1e-6)
    assert element_gain_dbi(-370.0, 90.0) == pytest.approx(8.0 - 0.284024, abs=1e-6)


def _direct_sum_db(theta: float, tilt: float, n: int) -> float:
    """The array factor from its definition, |Σ exp(jπ n (cos θ - cos θ_tilt))|² / N, in dB."""
    k = np.arange(n)
    psi = math.pi * (math.cos(math.radians(theta)) - math.cos(math.radians(90.0 + tilt)))
    return float(10.0 * np.log10(abs(np.exp(1j * psi * k).sum()) ** 2 / n))


def test_array_factor() -> None:
    # Boresight at the tilt: 10 log10 N (the 0/0 point of the closed form).
    assert array_factor_db(102.0, 12.0, 10) == pytest.approx(10.0, abs=1e-9)
    assert array_factor_db(96.0, 6.0, 8) == pytest.approx(10.0 * LG(8.0), abs=1e-9)
    assert array_factor_db(33.0, 12.0, 1) == pytest.approx(0.0, abs=1e-12)  # one element: no array gain
    # Tilt 0, N = 10, theta = 60: psi = π cos 60° = π/2; sin²(10π/4)/(10 sin²(π/4)) = 1/(10·0.5) = 0.2
    #   -> 10 log10 0.2 = -6.989700 dB.
    assert array_factor_db(60.0, 0.0, 10) == pytest.approx(-6.989700, abs=1e-6)
    # The first null above the main lobe: N psi/2 = π, cos θ = cos 102° + 2/10.
    null = math.degrees(math.acos(math.cos(math.radians(102.0)) + 0.2))
    assert null == pytest.approx(90.4533, abs=1e-4)
    assert array_factor_db(null, 12.0, 10) == ARRAY_NULL_DB
    assert array_factor_db(null + 0.5, 12.0, 10) > ARRAY_NULL_DB
    # A grating lobe (psi = 2π, also 0/0): tilt 90 steers to the nadir, theta = 0 is the zenith.
    assert array_factor_db(0.0, 90.0, 10) == pytest.approx(10.0, abs=1e-9)
    # The closed form equals the definition away from the nulls.
    for theta in (0.0, 30.0, 60.0, 85.0, 95.0, 101.9, 102.1, 120.0, 170.0):
        for tilt, n in ((12.0, 10), (6.0, 4), (0.0, 7), (-3.0, 16)):
            assert array_factor_db(theta, tilt, n) == pytest.approx(_direct_sum_db(theta, tilt, n), abs=1e-6)


def test_sector_gain() -> None:
    # Boresight of a 10-element array with 12° tilt: element 8 - 12·(12/65)² = 8 - 0.408994 = 7.591006 dBi,
    # plus 10 dB -> 17.591006 dBi.
    assert sector_gain_dbi(0.0, 102.0, 12.0, 10) == pytest.approx(17.591006, abs=1e-6)
    assert sector_gain_dbi(40.0, 60.0, 12.0, 10) == pytest.approx(
        element_gain_dbi(40.0, 60.0) + array_factor_db(60.0, 12.0, 10), abs=1e-12
    )
