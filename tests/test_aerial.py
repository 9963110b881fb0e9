"""The 3GPP aerial link (``[link] model = "3gpp"``, bvlos.model.aerial): hand values of the reliability, the
far field against an exact sum, carriers kept apart, and the synthetic 19-site layout of issue 23 against the
independent Monte-Carlo of tests/aerial_reference.py."""

from __future__ import annotations

import math
import warnings

import numpy as np
import pytest
from scipy.special import ndtr

import bvlos
import bvlos.model.aerial as aerial
from aerial_reference import (
    hexagon_cells,
    in_central_hexagon,
    local_xy,
    nearest_site,
    pair_reliability,
    site_positions,
    write_area,
)
from bvlos.cli import main
from bvlos.config.parameters import RADIO_PROFILES, PhysicalLink, RadioProfile
from bvlos.model.aerial import aerial_links, pair_link
from bvlos.model.transmitters import Transmitters

A = math.log(10.0) / 10.0


# --------------------------------------------------------------------------- the reliability of one pair, by hand


def test_pair_link_without_interference_spread_is_the_shadowing_of_the_signal():
    # S_LoS -70 dBm (σ 4 dB), interference + noise exactly 1e-9 mW (-90 dBm, no variance), threshold -6 dB:
    # L = Φ((-70 - (-90) - (-6)) / 4) = Φ(6.5); the median SINR is the median of S minus -90 dBm = 20 dB.
    link, sinr = pair_link(1.0, -70.0, -85.0, 4.0, 6.0, 0.0, 1e-9, 0.0, -6.0, 1.0, 0.0, 0.0, 0.0, 0.0, 0.0)
    assert link == pytest.approx(ndtr(6.5), abs=1e-12)
    assert sinr == pytest.approx(20.0, abs=1e-6)
    # NLoS only (p = 0): Φ((-85 + 90 + 6)/6) = Φ(11/6), median 5 dB
    link, sinr = pair_link(0.0, -70.0, -85.0, 4.0, 6.0, 0.0, 1e-9, 0.0, -6.0, 1.0, 0.0, 0.0, 0.0, 0.0, 0.0)
    assert link == pytest.approx(ndtr(11.0 / 6.0), abs=1e-12)
    assert sinr == pytest.approx(5.0, abs=1e-6)


def test_pair_link_mixes_the_two_states_and_solves_the_median():
    p = 0.3
    link, sinr = pair_link(p, -70.0, -85.0, 4.0, 6.0, 0.0, 1e-9, 0.0, -6.0, 1.0, 0.0, 0.0, 0.0, 0.0, 0.0)
    assert link == pytest.approx(p * ndtr(26.0 / 4.0) + (1 - p) * ndtr(11.0 / 6.0), abs=1e-12)
    # at the median x: p Φ((20 - x)/4) + (1 - p) Φ((5 - x)/6) = 1/2
    assert p * ndtr((20.0 - sinr) / 4.0) + (1 - p) * ndtr((5.0 - sinr) / 6.0) == pytest.approx(0.5, abs=1e-5)


def test_pair_link_fenton_wilkinson_fit_of_the_interference():
    # interference + noise of mean E = 1e-9 mW and variance V = 3e-18: σ² = ln(1 + V/E²) = ln 4, median ln E - σ²/2
    e, v = 1e-9, 3e-18
    s2 = math.log(4.0)
    mu_db = (math.log(e) - s2 / 2.0) / A  # -93.0103 dBm
    sig_db = math.sqrt(s2) / A  # 5.1132 dB
    link, sinr = pair_link(1.0, -70.0, -85.0, 4.0, 6.0, 0.0, e, v, -6.0, 1.0, 0.0, 0.0, 0.0, 0.0, 0.0)
    assert mu_db == pytest.approx(-93.0103, abs=1e-4)
    assert link == pytest.approx(ndtr((-70.0 - mu_db + 6.0) / math.hypot(4.0, sig_db)), abs=1e-12)
    assert sinr == pytest.approx(-70.0 - mu_db, abs=1e-4)


def test_pair_link_other_sectors_of_the_serving_site():
    # r = 0.5: SINR = S / (N + I + r·S): the threshold γ = 0.251 becomes γ/(1 - γ r) = 0.2885 (-5.398 dB);
    # the median 20 dB becomes -10 log10(10^-2 + 0.5) = 2.924 dB
    link, sinr = pair_link(1.0, -70.0, -85.0, 4.0, 6.0, 0.5, 1e-9, 0.0, -6.0, 1.0, 0.0, 0.0, 0.0, 0.0, 0.0)
    gamma = 10**-0.6
    assert link == pytest.approx(ndtr((20.0 - 10 * math.log10(gamma / (1 - gamma * 0.5))) / 4.0), abs=1e-12)
    assert sinr == pytest.approx(-10 * math.log10(0.01 + 0.5), abs=1e-4)
    # γ·load·r ≥ 1 (r = 4 at γ = 0.251): the own site alone keeps the SINR below the threshold
    link, _ = pair_link(1.0, -70.0, -85.0, 4.0, 6.0, 4.0, 1e-9, 0.0, -6.0, 1.0, 0.0, 0.0, 0.0, 0.0, 0.0)
    assert link == 0.0


def test_pair_link_conditions_on_the_strongest_interferer():
    # one interferer of P_LoS 0.4: LoS power exactly 1e-8 mW, NLoS 1e-10 (no shadowing), noise 1e-11:
    # with it the total mean is 0.4e-8 + 0.6e-10 + 1e-11, and each branch is a point mass
    q, e_l, e_n, noise = 0.4, 1e-8, 1e-10, 1e-11
    mean = q * e_l + (1 - q) * e_n + noise
    var = q * e_l**2 + (1 - q) * e_n**2 - (q * e_l + (1 - q) * e_n) ** 2
    link, _ = pair_link(1.0, -70.0, -85.0, 4.0, 6.0, 0.0, mean, var, -6.0, 1.0, q, e_l, 0.0, e_n, 0.0)
    i_los, i_nlos = 10 * math.log10(e_l + noise), 10 * math.log10(e_n + noise)
    expected = q * ndtr((-70.0 - i_los + 6.0) / 4.0) + (1 - q) * ndtr((-70.0 - i_nlos + 6.0) / 4.0)
    assert link == pytest.approx(expected, abs=1e-9)


# --------------------------------------------------------------------------- the kernel on small boxes

PROFILE = RadioProfile(46.0, 0.0, 2000.0, 25.0, 10 * math.log10(600), -174 + 10 * math.log10(15e3) + 9, -6.0)


def _random_sites(n_sites, size, seed, carriers=1):
    rng = np.random.default_rng(seed)
    cols, rows = rng.integers(-10, size + 10, n_sites), rng.integers(-10, size + 10, n_sites)
    tx = Transmitters.from_profiles([PROFILE] * n_sites)
    return cols, rows, tx.with_carrier(rng.integers(0, carriers, n_sites))


def test_far_field_matches_the_exact_sum(monkeypatch):
    # 60 sites over a 1.2 km box: the sites beyond NEAR_M of a tile come from the lattice; with NEAR_M past the
    # box every site is summed cube by cube. The two agree to a fraction of a dB.
    size, h = 120, 6
    cols, rows, tx = _random_sites(60, size, 5, carriers=2)
    free = np.ones((h, size, size), dtype=bool)
    model = PhysicalLink.threegpp("UMa-AV", max_towers=3, interference_load=1.0)
    tiled = aerial_links(free, cols, rows, tx, 10.0, model)
    monkeypatch.setattr(aerial, "NEAR_M", 1e7)
    exact = aerial_links(free, cols, rows, tx, 10.0, model)
    assert np.array_equal(tiled.links.indptr, exact.links.indptr)
    same = tiled.links.tower == exact.links.tower  # the candidate servers: nearly always the same
    assert same.mean() > 0.99
    error = np.abs(tiled.sinr_db[same] - exact.sinr_db[same])
    assert error.max() < 1.0 and error.mean() < 0.05  # dB
    assert np.abs(tiled.links.link[same] - exact.links.link[same]).max() < 0.03
    assert np.array_equal(tiled.links.power_dbm[same], exact.links.power_dbm[same])


def test_other_carriers_do_not_interfere():
    # two sites of operator A and one of operator B next to the cube: A's pairs are the same with or without B
    free = np.ones((3, 5, 5), dtype=bool)
    cols, rows = np.array([0, 4, 2]), np.array([0, 4, 0])
    tx = Transmitters.from_profiles([PROFILE] * 3)
    model = PhysicalLink.threegpp("UMa-AV", max_towers=3, interference_load=1.0)
    with_b = aerial_links(free, cols, rows, tx.with_carrier([1, 1, 2]), 10.0, model)
    without_b = aerial_links(free, cols[:2], rows[:2], Transmitters.from_profiles([PROFILE] * 2), 10.0, model)
    a = with_b.links.tower < 2
    assert np.array_equal(with_b.links.link[a], without_b.links.link)
    # on one carrier B interferes: A's reliability drops
    shared = aerial_links(free, cols, rows, tx.with_carrier([1, 1, 1]), 10.0, model)
    assert (shared.links.link[shared.links.tower < 2] < with_b.links.link[a]).all()


def test_cut_off_is_bounded_and_reported(caplog):
    # a site 9 km away is beyond interference_range_m = 5 km: left out, and the bound says how much it could add
    free = np.ones((2, 4, 4), dtype=bool)
    tx = Transmitters.from_profiles([PROFILE] * 2)
    model = PhysicalLink.threegpp("UMa-AV", max_towers=2)
    far = aerial_links(free, [0, 900], [0, 0], tx, 10.0, model)
    near_only = aerial_links(free, [0], [0], Transmitters.from_profiles([PROFILE]), 10.0, model)
    assert np.array_equal(far.links.link, near_only.links.link)
    # free space at 8.96 km, 2 GHz: 117.5 dB; + 18 dBi boresight, shadowing mean 8 dB: (A·8)²/2 → +7.37 dB
    power = 46 - 10 * math.log10(600) - 2.0 + 18.0 - (20 * math.log10(4 * math.pi * 8960 / 0.3) + 20 * math.log10(2))
    bound = power + (A * 8.0) ** 2 / 2 / A - PROFILE.noise_dbm
    assert far.omitted_db == pytest.approx(bound, abs=0.1)
    assert near_only.omitted_db == -math.inf


def test_serving_range_and_sensitivity():
    # a site beyond max_range_m serves no cube but still interferes
    free = np.ones((2, 3, 3), dtype=bool)
    model = PhysicalLink.threegpp("UMa-AV", max_towers=2, max_range_m=300.0)
    tx = Transmitters.from_profiles([PROFILE] * 2)
    res = aerial_links(free, [1, 50], [1, 1], tx, 10.0, model)
    assert set(res.links.tower.tolist()) == {0}
    alone = aerial_links(free, [1], [1], Transmitters.from_profiles([PROFILE]), 10.0, model)
    assert (res.sinr_db < alone.sinr_db).all()


def test_sectors_pick_the_best_and_the_others_interfere():
    # a 3-sector site toward a cube due east (bearing 90°): sectors 90/210/330 serve it from the 90° boresight;
    # one sector at 90° alone gives the same signal without its own other sectors' interference
    free = np.zeros((4, 1, 40), dtype=bool)
    free[:, 0, 30] = True
    three = Transmitters.from_profiles([PROFILE])
    three = Transmitters(
        **{k: getattr(three, k) for k in ("tx_power_dbm", "antenna_gain_dbi", "frequency_mhz", "antenna_height_m",
                                          "reference_offset_db", "noise_dbm", "sinr_threshold_db")},
        azimuth_deg=np.array([[90.0, 210.0, 330.0]]),
    )  # fmt: skip
    one = Transmitters(**{**three.__dict__, "azimuth_deg": np.array([[90.0]])})
    model = PhysicalLink.threegpp("UMa-AV", max_towers=1, interference_load=1.0)
    a = aerial_links(free, [0], [0], three, 10.0, model)
    b = aerial_links(free, [0], [0], one, 10.0, model)
    assert np.array_equal(a.links.power_dbm, b.links.power_dbm)
    assert (a.sinr_db < b.sinr_db).all()


# --------------------------------------------------------------------------- the synthetic 19-site layout


@pytest.fixture(scope="module")
def layout_pairs(tmp_path_factory):
    area = bvlos.read_area(write_area(tmp_path_factory.mktemp("aerial"), mission=False))
    with warnings.catch_warnings():  # open ground (no building in the box), no attribution: both expected here
        warnings.simplefilter("ignore")
        al = bvlos.build_area_layers(area)
    return area, al


def _cell_xy(area, x, y):
    cx, cy = area.grid.transform * (np.asarray(x) + 0.5, np.asarray(y) + 0.5)
    return local_xy(cx, cy)


@pytest.mark.parametrize("level", [1, 5, 10, 12])
def test_reliability_matches_monte_carlo(layout_pairs, level):
    area, al = layout_pairs
    ct = al.cube_towers
    h, m, n = area.grid.shape3d
    tx, ty = _cell_xy(area, al.towers.col, al.towers.row)
    site_of = nearest_site(tx, ty)
    rng = np.random.default_rng(level)
    checked = 0
    for _ in range(4):
        x, y = int(rng.integers(0, n)), int(rng.integers(0, m))
        lx, ly = _cell_xy(area, x, y)
        f = (level - 1) * m * n + y * n + x
        for j in range(ct.indptr[f], ct.indptr[f + 1]):
            mc, median = pair_reliability(
                float(lx), float(ly), 10.0 * level, int(site_of[ct.tower[j]]), n_draws=20000,
                sites=site_positions(snap_m=10),
            )  # fmt: skip
            assert ct.link[j] == pytest.approx(mc, abs=0.05)
            assert ct.sinr_db[j] == pytest.approx(median, abs=1.0)
            checked += 1
    assert checked >= 8


def test_sinr_layer_over_the_central_hexagon(layout_pairs):
    area, al = layout_pairs
    ct = al.cube_towers
    h, m, n = area.grid.shape3d
    best = ct.best_pair_values(ct.sinr_db).reshape(h, m, n)
    gx, gy = np.meshgrid(np.arange(n), np.arange(m))
    lx, ly = _cell_xy(area, gx, gy)
    inside = in_central_hexagon(lx, ly) & (np.hypot(lx, ly) > 35.0)
    assert inside.sum() == len(hexagon_cells())
    median = {z * 10: float(np.median(best[z - 1][inside])) for z in range(1, h + 1)}
    assert median[100] < 0.0
    assert median[120] < median[50]
    # the Monte-Carlo (best server, 3GPP calibration): -1.2 dB at 50 m, -5.5 dB at 100 m
    assert median[50] == pytest.approx(-1.2, abs=3.0)
    assert median[100] == pytest.approx(-5.5, abs=3.0)
    # tests/aerial_reference.py best_pair_map (2000 draws): +7.31, -2.28, -7.10, -6.67 dB at 10, 50, 100, 120 m
    for height, ref in ((10, 7.31), (50, -2.28), (100, -7.10), (120, -6.67)):
        assert median[height] == pytest.approx(ref, abs=0.6)


# --------------------------------------------------------------------------- the area file


def _area(tmp_path, link_lines):
    (tmp_path / "t.csv").write_text(
        "radio,mcc,net,area,cell,unit,lon,lat,range,samples,changeable,created,updated,averageSignal\n"
        "LTE,244,91,1,1,0,24.9990,60.1700,1000,5,1,1600000000,1600000000,0\n"
    )
    p = tmp_path / "a.toml"
    p.write_text(
        'name = "a"\ncrs = "EPSG:32635"\nbounds = [385000, 6670000, 385100, 6670100]\ncell_size_m = 10\n'
        f'ceiling_m = 30\n[sources]\ntowers = ["t.csv"]\n[link]\n{link_lines}\n'
    )
    return p


def test_memory_estimate_counts_the_sinr_of_each_pair(tmp_path):
    from bvlos.plan.estimate import BYTES_PER_PAIR_3GPP, BYTES_PER_PAIR_PHYSICAL
    from bvlos.workflow.estimate import estimate_memory

    free = np.ones((3, 10, 10), dtype=bool)
    physical = estimate_memory(bvlos.read_area(_area(tmp_path, 'model = "physical"')), free, [5], [5])
    threegpp = estimate_memory(bvlos.read_area(_area(tmp_path, 'model = "3gpp"')), free, [5], [5])
    assert (physical.per_pair_bytes, threegpp.per_pair_bytes) == (BYTES_PER_PAIR_PHYSICAL, BYTES_PER_PAIR_PHYSICAL + 4)
    assert BYTES_PER_PAIR_3GPP == BYTES_PER_PAIR_PHYSICAL + 4


def test_model_3gpp_defaults_by_environment(tmp_path):
    a = bvlos.read_area(_area(tmp_path, 'model = "3gpp"\nenvironment = "suburban"'))
    assert a.link.name == "3gpp" and a.link.physical.scenario == "RMa-AV"
    assert a.link.physical.downtilt_deg == 6.0 and a.link.physical.max_range_m == 10000.0
    b = bvlos.read_area(_area(tmp_path, 'model = "3gpp"\nscenario = "UMi-AV"\narray_elements = 8'))
    assert b.link.physical.scenario == "UMi-AV" and b.link.physical.array_elements == 8
    assert b.link.physical.margin_db == 0.0 and b.link.physical.line_of_sight == "3gpp"


@pytest.mark.parametrize(
    ("lines", "message"),
    [
        ('model = "3gpp"\nscenario = "UMb-AV"', "'UMb-AV' is not one of UMa-AV, UMi-AV, RMa-AV"),
        ('model = "3gpp"\npath_loss_exponent = 2.5', 'path_loss_exponent does not apply to model = "3gpp"'),
        ('model = "physical"\nreliability = "sinr"', 'replaced by model = "3gpp"'),
        ('model = "3gpp"\narray_elements = 0', "array_elements = 0 must be a whole number in 1..64"),
    ],
)
def test_model_3gpp_bad_keys_exit_2(tmp_path, capsys, lines, message):
    assert main(["route", str(_area(tmp_path, lines)), "--out", str(tmp_path / "out")]) == 2
    err = capsys.readouterr().err
    assert message in err and err.count("\n") == 1
    assert not (tmp_path / "out").exists()


def test_viewshed_line_of_sight_of_the_serving_pairs():
    # a site at x = 0 (25 m mast) and a 45 m wall at x = 20 (200 m): the ray to the cube at x = 40 (400 m) passes
    # the wall at 25 + (40 - 25)·200/400 = 32.5 m at 40 m height (blocked) and at 42.5 m at 60 m (blocked), 47.5 m at
    # 70 m (clear)
    free = np.ones((7, 1, 60), dtype=bool)
    wall = np.zeros((1, 60))
    wall[0, 20] = 45.0
    tx = Transmitters.from_profiles([PROFILE, PROFILE])
    stats = aerial_links(free, [0, 59], [0, 0], tx, 10.0, PhysicalLink.threegpp(max_towers=2), obstacles=wall)
    rays = aerial_links(
        free, [0, 59], [0, 0], tx, 10.0, PhysicalLink.threegpp(max_towers=2, line_of_sight="obstacles"),
        obstacles=wall,
    )  # fmt: skip

    def pair(res, z, tower):
        f = (z - 1) * 60 + 40
        s = slice(res.links.indptr[f], res.links.indptr[f + 1])
        i = list(res.links.tower[s]).index(tower)
        return res.links.power_dbm[s][i], res.links.link[s][i]

    for z in (4, 6):  # blocked: the NLoS state, below Table B-1's expected power
        assert pair(rays, z, 0)[0] < pair(stats, z, 0)[0] - 3.0
        assert pair(rays, z, 0)[1] < pair(stats, z, 0)[1]
    # clear (and tower 1 has no wall in between at all): the LoS state, above the expected power
    assert pair(rays, 7, 0)[0] > pair(stats, 7, 0)[0]
    assert pair(rays, 4, 1)[0] >= pair(stats, 4, 1)[0]
    with pytest.raises(ValueError, match="obstacle layer"):
        aerial_links(free, [0], [0], Transmitters.from_profiles([PROFILE]), 10.0,
                     PhysicalLink.threegpp(line_of_sight="obstacles"))  # fmt: skip


def test_default_profile_sites_plan_and_report(tmp_path):
    # OpenCelliD-like sites with no azimuths (the best sector toward the drone) at the LTE profile: pairs exist,
    # L in [0, 1], SINR finite
    free = np.ones((4, 30, 30), dtype=bool)
    rng = np.random.default_rng(2)
    tx = Transmitters.from_profiles([RADIO_PROFILES["LTE"]] * 12)
    res = aerial_links(free, rng.integers(0, 30, 12), rng.integers(0, 30, 12), tx, 10.0, PhysicalLink.threegpp())
    assert res.links.n_pairs > 0
    assert np.isfinite(res.sinr_db).all() and (res.links.link >= 0).all() and (res.links.link <= 1).all()
