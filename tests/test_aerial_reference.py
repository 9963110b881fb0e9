"""The independent 3GPP aerial reference (tests/aerial_reference.py) and the synthetic layout it runs on
(pipeline/scripts/aerial_layout.py), against values worked out by hand."""

from __future__ import annotations

import csv
import math
import tomllib

import numpy as np
import pytest

import bvlos
from aerial_reference import (
    CENTRE_XY,
    NOISE_DBM,
    TX_RE_DBM,
    array_factor_db,
    best_pair_map,
    best_server_stats,
    element_gain_dbi,
    hexagon_cells,
    in_central_hexagon,
    layout,
    los_probability,
    nearest_site,
    pair_reliability,
    path_loss_db,
    sample_positions,
    sector_gain_dbi,
    shadow_sigma_db,
    site_positions,
    write_area,
)

LG2 = 20.0 * math.log10(2.0)  # 20 log10(fc / 1 GHz) at 2 GHz = 6.020600


# --------------------------------------------------------------------------- propagation


def test_issue_vectors() -> None:
    # UMa-AV h = 100 m, d3D = 520 m, 2.6 GHz: 28 + 22 log10 520 + 20 log10 2.6 and
    # -17.5 + (46 - 7 log10 100) log10 520 + 20 log10(40 pi 2.6 / 3)
    assert float(path_loss_db(500.0, 520.0, 100.0, True, 2.6)) == pytest.approx(96.0515, abs=1e-4)
    assert float(path_loss_db(500.0, 520.0, 100.0, False, 2.6)) == pytest.approx(110.1533, abs=1e-4)
    assert float(los_probability(500.0, 50.0)) == pytest.approx(0.888749, abs=1e-6)
    assert float(shadow_sigma_db(100.0, True)) == pytest.approx(2.398190, abs=1e-6)
    assert float(shadow_sigma_db(100.0, False)) == 6.0


def test_terrestrial_uma_below_22_5_m() -> None:
    # h = 1.5 m, d2D = 100 m: d3D = hypot(100, 23.5) = 102.724145; below the breakpoint
    # d'BP = 4 (25 - 1)(1.5 - 1) 2e9 / 3e8 = 320 m: PL1 = 28 + 22 log10 d3D + 6.0206 = 78.277396
    assert float(path_loss_db(100.0, math.hypot(100.0, 23.5), 1.5, True)) == pytest.approx(78.277396, abs=1e-5)
    # NLoS: max(PL_LoS, 13.54 + 39.08 log10 d3D + 6.0206 - 0.6 (1.5 - 1.5)) = 98.176763
    assert float(path_loss_db(100.0, math.hypot(100.0, 23.5), 1.5, False)) == pytest.approx(98.176763, abs=1e-5)
    # beyond the breakpoint, d2D = 500 m: 28 + 40 log10 500.551945 + 6.0206 - 9 log10(320^2 + 23.5^2) = 96.884843
    assert float(path_loss_db(500.0, math.hypot(500.0, 23.5), 1.5, True)) == pytest.approx(96.884843, abs=1e-5)
    # 38.901 P_LOS at 1.5 m (C' = 0): 18/d + exp(-d/63)(1 - 18/d); 1 within 18 m
    d = 100.0
    assert float(los_probability(d, 1.5)) == pytest.approx(0.18 + math.exp(-d / 63.0) * 0.82, abs=1e-12)
    assert float(los_probability(15.0, 1.5)) == 1.0
    # 4 / 6 dB below 22.5 m; above 100 m every link is in line of sight
    assert float(shadow_sigma_db(10.0, True)) == 4.0 and float(shadow_sigma_db(10.0, False)) == 6.0
    assert np.all(los_probability(np.array([300.0, 1200.0]), 120.0) == 1.0)


# --------------------------------------------------------------------------- antenna


def test_element_pattern() -> None:
    assert float(element_gain_dbi(0.0, 90.0)) == 8.0  # boresight
    assert float(element_gain_dbi(65.0, 90.0)) == pytest.approx(-4.0)  # 8 - 12
    assert float(element_gain_dbi(-65.0, 90.0)) == pytest.approx(-4.0)
    assert float(element_gain_dbi(65.0, 155.0)) == pytest.approx(-16.0)  # 8 - 12 - 12
    assert float(element_gain_dbi(180.0, 90.0)) == pytest.approx(-22.0)  # back lobe: 8 - 30
    assert float(element_gain_dbi(90.0, 170.0)) == pytest.approx(-22.0)  # 23.0 + 18.2 capped at 30
    assert float(element_gain_dbi(330.0, 90.0)) == pytest.approx(8.0 - 12.0 * (30.0 / 65.0) ** 2)  # wraps to -30


def test_array_factor() -> None:
    # steered 12 deg below the horizon: 10 log10 N there
    assert float(array_factor_db(102.0)) == pytest.approx(10.0, abs=1e-12)
    # at the horizon psi = pi (cos 90 - cos 102) = 0.653147: 10 log10(sin^2(5 psi) / sin^2(psi / 2) / 10)
    assert float(array_factor_db(90.0)) == pytest.approx(-18.259605, abs=1e-5)
    # the first null, psi = 2 pi / N: cos(theta) = cos(102 deg) + 0.2
    null = math.degrees(math.acos(math.cos(math.radians(102.0)) + 0.2))
    assert float(array_factor_db(null)) < -100.0
    # the same as the explicit sum over the elements
    theta = np.linspace(0.0, 180.0, 181)
    psi = np.pi * (np.cos(np.radians(theta)) - np.cos(np.radians(102.0)))
    ref = 10 * np.log10(np.abs(np.exp(1j * np.multiply.outer(psi, np.arange(10))).sum(-1)) ** 2 / 10)
    assert np.allclose(array_factor_db(theta), ref, atol=1e-9)
    # sector = element + array: the main lobe 8 - 12 (12/65)^2 + 10 = 17.591006 dBi
    assert float(sector_gain_dbi(0.0, 102.0)) == pytest.approx(17.591006, abs=1e-6)


# --------------------------------------------------------------------------- geometry


def test_hexagon_membership() -> None:
    # edges 250 m away across bearings 30, 90, 150 deg (toward the neighbours); corners north and south at 288.7 m
    assert in_central_hexagon(0.0, 0.0)
    assert in_central_hexagon(250.0, 0.0) and not in_central_hexagon(250.5, 0.0)
    assert in_central_hexagon(0.0, 288.6) and not in_central_hexagon(0.0, 289.0)
    assert in_central_hexagon(0.0, -288.6) and not in_central_hexagon(0.0, -289.0)
    edge = (250.0 * math.sin(math.radians(30.0)), 250.0 * math.cos(math.radians(30.0)))
    assert in_central_hexagon(*edge) and not in_central_hexagon(edge[0] * 1.01, edge[1] * 1.01)
    # the area: (sqrt(3)/2) ISD^2 = 216 506 m^2 of the 500 m x 577.35 m bounding box = 3/4
    rng = np.random.default_rng(0)
    p = rng.uniform((-250.0, -500.0 / math.sqrt(3.0)), (250.0, 500.0 / math.sqrt(3.0)), (40000, 2))
    assert np.mean(in_central_hexagon(p[:, 0], p[:, 1])) == pytest.approx(0.75, abs=0.01)
    drops = sample_positions(5000, rng)
    assert drops.shape == (5000, 2)
    assert np.all(in_central_hexagon(drops[:, 0], drops[:, 1])) and np.all(np.hypot(*drops.T) > 35.0)


def test_layout_geometry() -> None:
    xy = site_positions()
    assert xy.shape == (19, 2) and np.all(xy[0] == 0.0)
    r = np.hypot(xy[:, 0], xy[:, 1])
    assert np.allclose(r[1:7], 500.0)
    assert np.allclose(sorted(r[7:]), [500.0 * math.sqrt(3.0)] * 6 + [1000.0] * 6)
    # the first ring at bearings 30, 90, ..., 330: the sector boresights (30, 150, 270) point at neighbours
    bearings = np.degrees(np.arctan2(xy[1:7, 0], xy[1:7, 1])) % 360.0
    assert np.allclose(bearings, [30.0, 90.0, 150.0, 210.0, 270.0, 330.0])
    d = np.hypot(*(xy[:, None, :] - xy[None, :, :]).transpose(2, 0, 1))
    assert d[~np.eye(19, dtype=bool)].min() == pytest.approx(500.0)
    # every site's cell centre: the site rounded to 10 m
    snapped = site_positions(snap_m=10.0)
    assert np.max(np.abs(snapped - xy)) <= 5.0
    assert snapped[1].tolist() == [250.0, 430.0]


def test_written_area(tmp_path) -> None:
    area_file = write_area(tmp_path / "g")
    with (tmp_path / "g" / "towers.csv").open() as f:
        rows = list(csv.DictReader(f))
    assert len(rows) == 57
    assert list(rows[0])[-4:] == ["azimuth_deg", "downtilt_deg", "height_m", "power_dbm"]
    assert [float(r["azimuth_deg"]) for r in rows[:3]] == [30.0, 150.0, 270.0]
    assert len({(r["lon"], r["lat"]) for r in rows}) == 19  # three sectors per site, one position
    assert {(r["height_m"], r["power_dbm"], r["downtilt_deg"], r["net"]) for r in rows} == {("25", "46", "12", "91")}
    # back in UTM 35N: the sites 500 m apart around the central site at CENTRE_XY (7-decimal lon/lat: ~1 cm)
    from pyproj import Transformer

    x, y = Transformer.from_crs("EPSG:4326", "EPSG:32635", always_xy=True).transform(
        [float(r["lon"]) for r in rows[::3]], [float(r["lat"]) for r in rows[::3]]
    )
    assert np.allclose(np.column_stack([x, y]) - CENTRE_XY, site_positions(), atol=0.05)
    cfg = tomllib.loads(area_file.read_text())
    assert cfg["link"] == {"model": "3gpp", "scenario": "UMa-AV", "interference_load": 1, "array_elements": 10,
                           "downtilt_deg": 12, "rx_gain_dbi": 0, "losses_db": 0}  # fmt: skip
    lte = cfg["radio"]["LTE"]
    assert lte["frequency_mhz"] == 2000 and lte["tx_power_dbm"] == 46
    assert lte["reference_offset_db"] == pytest.approx(10 * math.log10(600), abs=1e-4)
    assert lte["noise_dbm"] == pytest.approx(-174 + 10 * math.log10(15e3) + 9, abs=1e-4)
    assert TX_RE_DBM == pytest.approx(46 - 10 * math.log10(600)) and NOISE_DBM == pytest.approx(-123.2391, abs=1e-4)
    # the same area under today's physical model reads; its grid has the central site at a cell centre
    area = bvlos.read_area(write_area(tmp_path / "p", model="physical"))
    grid = area.grid
    assert grid.levels == 12 and grid.cell_size == 10.0
    exact = site_positions() + CENTRE_XY
    cx, cy = grid.centre_of(*grid.cell_of(exact[:, 0], exact[:, 1]))
    assert np.allclose(np.column_stack([cx, cy]) - CENTRE_XY, site_positions(snap_m=10.0))
    corners = [(0.0, 288.7), (250.0, 144.3), (250.0, -144.3), (0.0, -288.7), (-250.0, 0.0)]
    xmin, ymin, xmax, ymax = layout.BOUNDS
    assert all(xmin < CENTRE_XY[0] + a < xmax and ymin < CENTRE_XY[1] + b < ymax for a, b in corners)


# --------------------------------------------------------------------------- the Monte-Carlo


def test_best_server_figures() -> None:
    # the issue's quoted figures (+8.5 dB, P(<0) 0.09 at 1.5 m; -5.5 dB, 0.97 at 100 m) within the draw noise
    # of 4000 drops (the module docstring has the table at 200 000)
    low = best_server_stats(1.5, 4000, seed=3)
    assert low["median_sinr_db"] == pytest.approx(8.66, abs=0.7)
    assert low["p_below_0db"] == pytest.approx(0.09, abs=0.025)
    high = best_server_stats(100.0, 4000, seed=3)
    assert high["median_sinr_db"] == pytest.approx(-5.55, abs=0.3)
    assert high["p_below_0db"] > 0.95
    assert high["far_share"] == pytest.approx(0.5, abs=0.05)  # served by side lobes of far sites


def test_pair_without_interference_is_the_link_budget() -> None:
    # (0, 200) at 120 m, served by the central site: its 30 deg sector (phi = -30 deg), every link in line of sight.
    # theta = 90 + atan2(25 - 120, 200) = 64.592282 deg; element 8 - 12(30/65)^2 - 12(25.407718/65)^2 = 3.610266;
    # array psi = pi (cos theta - cos 102 deg): -13.718573 dB; PL = 28 + 22 log10 hypot(200, 95) + 6.0206 = 85.615194;
    # SNR = 46 - 27.781513 + 3.610266 - 13.718573 - 85.615194 + 123.239087 = 45.734074 dB, shadowed with
    # sigma = 4.64 exp(-0.0066 * 120) = 2.101632 dB
    snr, sigma = 45.734074, 2.101632
    rel, med = pair_reliability(0.0, 200.0, 120.0, 0, threshold_db=snr, n_draws=20000, seed=1, load=0.0)
    assert med == pytest.approx(snr, abs=0.05)
    assert rel == pytest.approx(0.5, abs=0.015)
    rel, _ = pair_reliability(0.0, 200.0, 120.0, 0, threshold_db=snr - sigma, n_draws=20000, seed=1, load=0.0)
    assert rel == pytest.approx(0.841345, abs=0.01)  # Phi(1)


def test_pair_reliability_under_interference() -> None:
    # near the central mast on its 30 deg boresight at 1.5 m the central site is a sure server; a far site is not
    x, y = 100.0 * math.sin(math.radians(30.0)), 100.0 * math.cos(math.radians(30.0))
    rel, med = pair_reliability(x, y, 1.5, 0, threshold_db=-6.0, n_draws=4000, seed=2)
    assert rel > 0.99 and med > 10.0
    rel_far, med_far = pair_reliability(x, y, 1.5, 12, threshold_db=-6.0, n_draws=4000, seed=2)
    assert rel_far < 0.01 and med_far < -20.0
    # full load costs SINR: interference only lowers it, the same draws (seed) with and without
    _, quiet = pair_reliability(x, y, 100.0, 0, n_draws=4000, seed=2, load=0.0)
    _, busy = pair_reliability(x, y, 100.0, 0, n_draws=4000, seed=2, load=1.0)
    assert busy < quiet - 30.0


def test_best_pair_map_and_site_numbering() -> None:
    cells = hexagon_cells()
    assert np.all(in_central_hexagon(cells[:, 0], cells[:, 1])) and np.all(np.hypot(*cells.T) > 35.0)
    assert np.all(cells % 10.0 == 0.0)
    assert len(cells) == pytest.approx(216506.0 / 100.0, rel=0.03)  # (sqrt(3)/2) ISD^2 in 10 m cells
    # site 1 the first ring at bearing 30 deg; the second ring from 7 at bearing 0 in 30 deg steps: 13 at 180 deg
    assert nearest_site([0.0, 250.0, 10.0], [0.0, 430.0, -990.0]).tolist() == [0, 1, 13]
    # a cell on the 30 deg boresight 100 m out at 10 m: the central site; the map's reliability and median are
    # pair_reliability's (other draws: within the Monte-Carlo noise of 2000 draws)
    got = best_pair_map(10.0, -6.0, n_draws=2000, seed=4, cells=[[50.0, 90.0], [240.0, -280.0 / 2.0]])
    assert got["site"][0] == 0
    for i in range(2):
        (x, y), s = got["xy"][i], int(got["site"][i])
        rel, med = pair_reliability(x, y, 10.0, s, -6.0, n_draws=2000, seed=5)
        assert got["reliability"][i] == pytest.approx(rel, abs=0.04)
        assert got["median_sinr_db"][i] == pytest.approx(med, abs=0.5)
