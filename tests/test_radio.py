"""The physical link model (bvlos.model.radio): Friis, the link budget, the paper reduction.

Expected numbers are worked out by hand in the comments (c = 299 792 458 m/s); none is computed with bvlos.
"""

from __future__ import annotations

import math

import numpy as np
import pandas as pd
import pytest

from bvlos.config.parameters import ENVIRONMENTS, RADIO_PROFILES, PhysicalLink, RadioProfile
from bvlos.errors import InputError
from bvlos.model.link import link_reliability, visible_pairs
from bvlos.model.pairs import candidate_pairs
from bvlos.model.propagation import (
    free_space_path_loss_db,
    friis_received_power_dbm,
    itu_los_probability,
    path_loss_db,
    vertical_pattern_db,
)
from bvlos.model.radio import physical_link
from bvlos.model.transmitters import Transmitters, sector_azimuths, transmitters_from_radio


# -- Friis and path loss --------------------------------------------------------------------------------------
def test_friis_lte_macro_at_one_kilometre() -> None:
    # λ = c / 1800 MHz = 0.166551 m; FSPL = 20·log10(4π·1000 / 0.166551) = 20·log10(75450.1) = 97.5532 dB;
    # P_r = 46 dBm + 15 dBi - 97.5532 dB = -36.5532 dBm.
    assert float(free_space_path_loss_db(1000.0, 1800.0)) == pytest.approx(97.5532, abs=1e-4)
    assert float(friis_received_power_dbm(1000.0, 1800.0, 46.0, 15.0)) == pytest.approx(-36.5532, abs=1e-4)


def test_friis_gsm_with_gains_and_losses() -> None:
    # λ = c / 900 MHz = 0.333103 m; FSPL(100 m) = 20·log10(4π·100 / 0.333103) = 71.5326 dB;
    # P_r = 43 + 15 + 2 (drone antenna) - 3 (losses) - 71.5326 = -14.5326 dBm.
    got = friis_received_power_dbm(100.0, 900.0, 43.0, 15.0, rx_gain_dbi=2.0, losses_db=3.0)
    assert float(got) == pytest.approx(-14.5326, abs=1e-4)


def test_close_in_path_loss() -> None:
    # FSPL(1 m) at 1800 MHz = 20·log10(4π / 0.166551) = 37.5532 dB; n = 3 at 100 m adds 30·log10(100) = 60 dB,
    # 97.5532 dB, the free-space loss at 1 km; n = 2 is free space at every distance.
    assert float(path_loss_db(100.0, 1800.0, exponent=3.0)) == pytest.approx(97.5532, abs=1e-4)
    d = np.array([1.0, 7.0, 250.0, 4000.0])
    np.testing.assert_allclose(path_loss_db(d, 1800.0), free_space_path_loss_db(d, 1800.0), rtol=0, atol=1e-9)
    # below the 1 m reference distance the loss stays at FSPL(1 m)
    assert float(path_loss_db(0.0, 1800.0)) == pytest.approx(37.5532, abs=1e-4)


def test_vertical_pattern() -> None:
    # main lobe on the tilt: 0 dB; half a beamwidth off (5° of 10°): 12·0.5² = 3 dB down;
    # 30° above the horizon: 12·(36/10)² = 155.5 -> the 20 dB side-lobe floor.
    phi = np.array([6.0, 11.0, 1.0, -30.0])
    got = vertical_pattern_db(phi, downtilt_deg=6.0, beamwidth_deg=10.0, side_lobe_db=20.0)
    np.testing.assert_allclose(got, [0.0, -3.0, -3.0, -20.0], atol=1e-12)


# -- radio profiles and transmitters -------------------------------------------------------------------------------
def test_profiles_cite_typical_values() -> None:
    lte = RADIO_PROFILES["LTE"]
    assert (lte.tx_power_dbm, lte.antenna_gain_dbi, lte.frequency_mhz, lte.antenna_height_m) == (46, 15, 1800, 30)
    # RSRP is per resource element: 20 MHz = 100 RB x 12 subcarriers, 10·log10(1200) = 30.79 dB
    assert lte.reference_offset_db == pytest.approx(30.79, abs=0.01)
    # thermal noise in 15 kHz with a 9 dB noise figure: -174 + 41.76 + 9 = -123.2 dBm
    assert lte.noise_dbm == pytest.approx(-123.2, abs=0.05)
    assert (RADIO_PROFILES["GSM"].frequency_mhz, RADIO_PROFILES["UMTS"].frequency_mhz) == (900, 2100)
    assert (RADIO_PROFILES["NR"].tx_power_dbm, RADIO_PROFILES["NR"].antenna_gain_dbi) == (46, 17)
    assert RADIO_PROFILES["NR"].antenna_height_m == 25


def test_transmitters_from_radio() -> None:
    tx = transmitters_from_radio(["GSM,LTE", "UMTS", "", "nr", "WiMAX", "GSM"])
    # a merged tower takes LTE first; empty and unknown types fall back to LTE
    assert tx.radio == ("LTE", "UMTS", "LTE", "NR", "LTE", "GSM")
    np.testing.assert_array_equal(tx.tx_power_dbm, [46, 43, 46, 46, 46, 43])
    np.testing.assert_array_equal(tx.frequency_mhz, [1800, 2100, 1800, 3500, 1800, 900])
    # towers on one carrier frequency interfere by default (carrier = frequency in kHz)
    np.testing.assert_array_equal(tx.carrier, [1800000, 2100000, 1800000, 3500000, 1800000, 900000])
    assert len(tx.with_antenna_height(12.0)) == 6 and np.all(tx.with_antenna_height(12.0).antenna_height_m == 12)


def test_missing_radio_values_take_the_default_profile() -> None:
    # None, NaN and pandas' NA are all "no radio type" (the LTE default), in a list and in a pandas column
    column = pd.Series([pd.NA, None, "GSM", "UMTS,GSM"], dtype="string")
    for values in ([None, float("nan"), "gsm", "UMTS,GSM"], column):
        tx = transmitters_from_radio(values)
        assert tx.radio == ("LTE", "LTE", "GSM", "UMTS")
        np.testing.assert_array_equal(tx.frequency_mhz, [1800, 1800, 900, 2100])
    assert transmitters_from_radio([]).radio == () and len(transmitters_from_radio([])) == 0


def test_sector_azimuths_pad_with_nan_and_none_without_sectors() -> None:
    np.testing.assert_array_equal(
        sector_azimuths([[], None, float("nan"), [10, 20], (90.0,)]),
        [[np.nan, np.nan], [np.nan, np.nan], [np.nan, np.nan], [10.0, 20.0], [90.0, np.nan]],
    )
    assert sector_azimuths([[], None, float("nan")]) is None and sector_azimuths([]) is None


def test_bad_parameters_are_reported() -> None:
    with pytest.raises(InputError, match=r"visibility = 'circle' is not one of 'sensitivity', 'square'"):
        PhysicalLink(visibility="circle")
    with pytest.raises(InputError, match=r"max_towers = 0 must be a whole number ≥ 1"):
        PhysicalLink(max_towers=0)
    with pytest.raises(InputError, match=r"reliability = 'best'.*scale_db = -1"):
        PhysicalLink(reliability="best", scale_db=-1.0)
    with pytest.raises(InputError, match=r"frequency_mhz = 0.0 must be a positive number of MHz"):
        RadioProfile(46.0, 15.0, 0.0, 30.0)
    with pytest.raises(InputError, match=r"itu_buildings"):
        PhysicalLink(itu_buildings=(1.5, 300.0, 20.0))


# -- the link budget of a pair ----------------------------------------------------------------------------------
def _one_pair(model: PhysicalLink, clear: bool | None = True):
    # a 10 m grid one row high, 101 columns, 12 levels; an LTE tower at column 0 with its antenna at 30 m;
    # the drone at column 100 on level 12 (120 m)
    tx = transmitters_from_radio(["LTE"]).with_antenna_height(30.0)
    cell = np.array([11 * 101 + 100])
    return physical_link(
        (12, 1, 101), cell, np.array([0]), [0], [0], tx, 10.0, model, clear=None if clear is None else [clear]
    )


def test_link_budget_by_hand() -> None:
    # d_G = 1000 m, Δh = 120 - 30 = 90 m, d_S = sqrt(1000² + 90²) = 1004.0418 m;
    # FSPL(d_S) = 97.5532 + 20·log10(1.0040418) = 97.5883 dB;
    # RSRP without pattern or losses: 46 - 30.7918 + 15 - 97.5883 = -67.3801 dBm.
    bare = PhysicalLink(antenna_pattern="none", losses_db=0.0, excess_loss="none", line_of_sight="obstacles")
    got = _one_pair(bare)
    assert got.power_los_dbm[0] == pytest.approx(-67.3801, abs=1e-4)
    assert got.power_nlos_dbm[0] == got.power_los_dbm[0]
    # the pattern: the drone is atan(90/1000) = 5.1428° above the antenna's horizon, depression -5.1428°,
    # A_V = -12·((-5.1428 - 6)/10)² = -14.8993 dB; 2 dB losses; urban excess loss 1 dB (LoS) and 20 dB (NLoS):
    # P_LoS = -67.3801 - 14.8993 - 2 - 1 = -85.2794 dBm, P_NLoS = -104.2794 dBm.
    full = PhysicalLink(line_of_sight="obstacles")
    got = _one_pair(full)
    assert got.power_los_dbm[0] == pytest.approx(-85.2794, abs=1e-4)
    assert got.power_nlos_dbm[0] == pytest.approx(-104.2794, abs=1e-4)
    # the ray is clear: P_LoS = 1, P̄_r = P_LoS power, and visible (≥ -100 dBm within 5 km);
    # shadowing reliability Φ((-85.2794 + 100 - 3)/4) = Φ(2.9301) = 0.998306
    assert got.p_los[0] == 1.0 and got.power_dbm[0] == got.power_los_dbm[0] and got.usable[0]
    assert got.link[0] == pytest.approx(0.998306, abs=1e-6)
    # blocked: the NLoS power, -104.28 dBm, below the sensitivity
    blocked = _one_pair(full, clear=False)
    assert blocked.p_los[0] == 0.0 and blocked.power_dbm[0] == pytest.approx(-104.2794, abs=1e-4)
    assert not blocked.usable[0]
    # out of range
    assert not _one_pair(PhysicalLink(line_of_sight="obstacles", max_range_m=900.0)).usable[0]


@pytest.mark.parametrize("pattern", ["3gpp", "none"])
def test_elevation_reference_of_the_s_curve(pattern: str) -> None:
    # the pair of test_link_budget_by_hand under the urban S-curve (a, b) = (9.61, 0.16):
    # "ground": θ = atan2(120, 1000) = 6.8428°, P_LoS = 1/(1 + 9.61·exp(-0.16·(6.8428 - 9.61))) = 0.062646;
    # "antenna": θ = atan2(120 - 30, 1000) = 5.1428°, P_LoS = 0.048450. The pattern does not change P_LoS.
    for reference, want in (("ground", 0.062646), ("antenna", 0.048450)):
        model = PhysicalLink(line_of_sight="al_hourani", elevation_reference=reference, antenna_pattern=pattern)
        got = _one_pair(model, clear=None)
        assert got.p_los[0] == pytest.approx(want, abs=1e-6)
        # P̄_r is the P_LoS-weighted dB average of the two states
        mix = want * got.power_los_dbm[0] + (1 - want) * got.power_nlos_dbm[0]
        assert got.power_dbm[0] == pytest.approx(mix, abs=1e-5)


def test_obstacles_model_needs_clear_flags() -> None:
    with pytest.raises(ValueError, match=r'line_of_sight = "obstacles" needs clear='):
        _one_pair(PhysicalLink(line_of_sight="obstacles"), clear=None)


def test_itu_p1410_by_hand() -> None:
    # urban (α, β, γ) = (0.3, 500, 15): sqrt(α·β) = 12.247 buildings per km of path.
    # 50 m: N = floor(0.61) = 0, P_LoS = 1;
    # 100 m: N = 1, the ray at the midpoint; both ends at 30 m: 1 - exp(-30²/(2·15²)) = 1 - e⁻² = 0.864665;
    # 250 m: N = 3, all at 30 m: 0.864665³ = 0.646462;
    # 100 m from 30 m down to 10 m: midpoint at 20 m, 1 - exp(-400/450) = 0.588888.
    got = itu_los_probability(np.array([50.0, 100.0, 250.0]), 30.0, 30.0, 0.3, 500.0, 15.0)
    np.testing.assert_allclose(got, [1.0, 0.864665, 0.646462], atol=1e-6)
    got = itu_los_probability(np.array([100.0, 100.0]), np.array([30.0, 10.0]), np.array([10.0, 30.0]), 0.3, 500, 15)
    np.testing.assert_allclose(got, [0.588888, 0.588888], atol=1e-6)  # symmetric in the two ends
    # higher drones see further
    far = itu_los_probability(np.full(4, 1500.0), 30.0, np.array([10.0, 40.0, 80.0, 120.0]), 0.3, 500.0, 15.0)
    assert np.all(np.diff(far) > 0)


@pytest.mark.parametrize("reliability", ["shadowing", "logistic"])
def test_reliability_increases_with_power(reliability: str) -> None:
    # 41 towers in one ground cell, transmit powers from 0 to 80 dBm, seen from one cube; L must increase
    powers = np.linspace(0.0, 80.0, 41)
    profiles = [RadioProfile(p, 15.0, 1800.0, 30.0, 30.79) for p in powers]
    tx = Transmitters.from_profiles(profiles)
    model = PhysicalLink(reliability=reliability, line_of_sight="obstacles")
    cell = np.full(41, 5 * 60 + 40)  # level 1, cell (40, 0) of a 60-wide row: 400 m from the towers
    tower = np.arange(41)
    got = physical_link((3, 1, 60), cell, tower, np.zeros(41), np.zeros(41), tx, 10.0, model, clear=np.ones(41, bool))
    assert np.all(np.diff(got.link) >= 0) and got.link[-1] > got.link[0]
    assert np.all((got.link >= 0) & (got.link <= 1))


# -- the paper preset ------------------------------------------------------------------------------------------
@pytest.mark.parametrize("environment", list(ENVIRONMENTS))
def test_reduces_to_the_paper_preset(environment: str) -> None:
    rng = np.random.default_rng(sum(map(ord, environment)))
    model = PhysicalLink.paper(environment)
    for _ in range(6):
        h, m, n = (int(v) for v in rng.integers([1, 3, 3], [6, 22, 22]))
        free = rng.random((h, m, n)) > 0.25
        n_towers = int(rng.integers(1, 9))
        tc, tr = rng.integers(-4, n + 4, n_towers), rng.integers(-4, m + 4, n_towers)
        cell_size = float(rng.choice([10.0, 5.0, 7.3]))
        cell, tower = visible_pairs(free, tc, tr)
        tx = Transmitters.paper(n_towers, cell_size)
        pairs = candidate_pairs(free, tc, tr, tx, cell_size, model)
        np.testing.assert_array_equal(pairs.cell, cell)
        np.testing.assert_array_equal(pairs.tower, tower)
        x, y, z = cell % n, (cell // n) % m, cell // (m * n) + 1
        want = link_reliability(x - tc[tower], y - tr[tower], z, cell_size, environment)
        got = physical_link((h, m, n), cell, tower, tc, tr, tx, cell_size, model)
        np.testing.assert_allclose(got.link, want, rtol=1e-12, atol=0)
        if cell_size == 10.0:  # d_S = ℓ·sqrt(Δx² + Δy² + ((zℓ - ℓ)/ℓ)²) is then the paper's to the bit
            np.testing.assert_array_equal(got.link, want)
        assert got.usable.all()


def test_physical_model_reaches_beyond_the_paper_square() -> None:
    # one LTE tower in the middle of a 500 m x 500 m box: the paper's square at level 1 holds 3 x 3 cells,
    # the physical model serves every cube of the box (all within 5 km, RSRP far above -100 dBm)
    free = np.ones((3, 50, 50), dtype=bool)
    paper = candidate_pairs(free, [25], [25], Transmitters.paper(1, 10.0), 10.0, PhysicalLink.paper())
    assert np.sum(paper.cell < 2500) == 9
    physical = candidate_pairs(free, [25], [25], transmitters_from_radio(["LTE"]), 10.0, PhysicalLink())
    assert len(physical) == 3 * 2500


def test_every_call_is_vectorised_with_python_scalars() -> None:
    # the dBm functions broadcast arrays of distances against scalar radio values
    got = friis_received_power_dbm(np.array([1000.0, 2000.0]), 1800.0, 46.0, 15.0)
    # doubling the distance costs 20·log10(2) = 6.0206 dB
    assert got[0] - got[1] == pytest.approx(6.0206, abs=1e-4)
    assert math.isclose(float(free_space_path_loss_db(2000.0, 1800.0)), 97.5532 + 6.0206, abs_tol=1e-3)
