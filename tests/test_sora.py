"""SORA ground risk (model/sora.py): the iGRC table, Annex F's raw iGRC, fatality rates and their kernel.

The iGRC table below is written out by hand from JARUS SORA v2.5 Main Body (JAR-DEL-SRM-SORA-MB-2.5, 2024),
Table 2, with the note that a UA of at most 250 g and 25 m/s is iGRC 1. casex 1.2.3 carries the older
Annex F table; it is compared only where the two agree. Other expected values are worked by hand in the
comments, or are docs/model.md §8's worked example.
"""

from __future__ import annotations

import math
import warnings

import numpy as np
import pytest

from bvlos.errors import InputError
from bvlos.model.descent import impact_kernel
from bvlos.model.drones import DRONE_PRESETS
from bvlos.model.risk import ground_risk
from bvlos.model.sora import (
    IGRC_TABLE,
    expected_fatalities,
    fatality_probability_from_energy,
    fatality_rate_by_level,
    fatality_rate_per_hour,
    igrc,
    igrc_column,
    raw_igrc,
    sheltering_from_coverage,
)

# JARUS SORA v2.5 Main Body, Table 2 (2024). None: "not part of SORA".
#                       1 m/25 m/s  3 m/35 m/s  8 m/75 m/s  20 m/120 m/s  40 m/200 m/s
SORA_25_TABLE_2 = {
    "controlled ground area": (1, 1, 2, 3, 3),
    "< 5": (2, 3, 4, 5, 6),
    "< 50": (3, 4, 5, 6, 7),
    "< 500": (4, 5, 6, 7, 8),
    "< 5,000": (5, 6, 7, 8, 9),
    "< 50,000": (6, 7, 8, 9, 10),
    "> 50,000": (7, 8, None, None, None),
}
# One drone per column, at the column's limits (dimension m, speed m/s).
COLUMN_DRONES = [(1.0, 25.0), (3.0, 35.0), (8.0, 75.0), (20.0, 120.0), (40.0, 200.0)]
# A density inside each row (people/km²), and the controlled ground area as the flag.
ROW_DENSITIES = {"< 5": 2.0, "< 50": 30.0, "< 500": 499.0, "< 5,000": 1000.0, "< 50,000": 20000.0, "> 50,000": 8e4}


def test_table_is_sora_25_table_2() -> None:
    assert IGRC_TABLE == tuple(SORA_25_TABLE_2.values())


@pytest.mark.parametrize("column", range(5))
def test_igrc_every_cell_of_the_table(column: int) -> None:
    dim, speed = COLUMN_DRONES[column]
    assert igrc_column(dim, speed) == column
    assert int(igrc(dim, speed, 0.0, controlled_ground_area=True)) == SORA_25_TABLE_2["controlled ground area"][column]
    for label, density in ROW_DENSITIES.items():
        want = SORA_25_TABLE_2[label][column]
        if want is None:
            with pytest.raises(InputError, match="not part of SORA"):
                igrc(dim, speed, density)
        else:
            assert int(igrc(dim, speed, density)) == want, (label, column)


def test_column_takes_the_larger_of_dimension_and_speed() -> None:
    assert igrc_column(0.5, 25.0) == 0
    assert igrc_column(1.01, 10.0) == 1  # just over 1 m
    assert igrc_column(0.5, 25.5) == 1  # just over 25 m/s
    assert igrc_column(2.5, 80.0) == 3  # 3 m but 80 m/s: the 20 m / 120 m/s column
    assert igrc_column(39.0, 10.0) == 4


def test_density_boundaries_and_vectorised() -> None:
    # 1 m column: < 5 → 2, < 50 → 3, ... ; a boundary value belongs to the next row
    density = np.array([[0.0, 4.999, 5.0, 49.99], [50.0, 4999.0, 49_999.0, 50_000.0]])
    out = igrc(0.62, 21.0, density)
    assert out.dtype == np.int64
    assert out.shape == (2, 4)
    np.testing.assert_array_equal(out, [[2, 2, 3, 3], [4, 5, 6, 7]])
    controlled = np.array([[True, False, False, False], [False, False, False, True]])
    np.testing.assert_array_equal(
        igrc(0.62, 21.0, density, controlled_ground_area=controlled), [[1, 2, 3, 3], [4, 5, 6, 1]]
    )


def test_250_gram_note() -> None:
    # SORA 2.5: ≤ 250 g and ≤ 25 m/s is iGRC 1 whatever the density
    np.testing.assert_array_equal(igrc(0.25, 16.0, [3.0, 3000.0, 90_000.0], mass_kg=0.249), [1, 1, 1])
    np.testing.assert_array_equal(igrc(0.25, 16.0, [3.0, 3000.0], mass_kg=0.3), [2, 5])
    np.testing.assert_array_equal(igrc(0.25, 26.0, [3.0], mass_kg=0.249), [3])  # 26 m/s: 3 m column


@pytest.mark.parametrize(
    ("dim", "speed", "density", "match"),
    [
        (41.0, 100.0, 10.0, "outside SORA 2.5 Table 2"),
        (10.0, 201.0, 10.0, "outside SORA 2.5 Table 2"),
        (0.0, 10.0, 10.0, "must be positive numbers"),
        (1.0, 20.0, -1.0, "must be finite and >= 0"),
        (1.0, 20.0, math.nan, "must be finite and >= 0"),
        (5.0, 50.0, [10.0, 60_000.0, 70_000.0], r"2 cell\(s\) have 50,000 people/km² or more \(max 70,000\)"),
    ],
)
def test_igrc_errors(dim: float, speed: float, density: object, match: str) -> None:
    with pytest.raises(InputError, match=match):
        igrc(dim, speed, density)


def test_presets_igrc() -> None:
    # Mavic 3 (0.62 m, 21 m/s): 1 m column; Matrice 30 (1.1 m): 3 m column; CW-15 (3.54 m): 8 m column
    at_300 = {
        name: int(igrc(d.characteristic_dimension_m, d.max_speed_mps, 300.0)) for name, d in DRONE_PRESETS.items()
    }
    assert at_300["mavic3"] == 4
    assert at_300["matrice30"] == 5
    assert at_300["cw15"] == 6


def _casex_annex_f_igrc() -> dict[float, list[int]]:
    """casex 1.2.3's nominal Annex F iGRC table (``AnnexFTables.iGRC_tables``' procedure), by density."""
    casex = pytest.importorskip("casex", reason="casex (test extra: pip install casex descartes matplotlib)")
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        parms = casex.AnnexFParms()
        model = casex.CriticalAreaModels()
        angle = casex.AnnexFParms.scenario_angles[1]  # 35°
        aircraft = casex.AircraftSpecs(casex.enums.AircraftType.GENERIC, 1, 1)
        aircraft.set_friction_coefficient(parms.friction_coefficient)
        aircraft.set_coefficient_of_restitution(casex.AnnexFParms.CoR_from_impact_angle(angle))
        areas = []
        for col in parms.CA_parms:
            aircraft.set_mass(col.mass)
            aircraft.set_width(col.wingspan)
            areas.append(model.critical_area(aircraft, col.cruise_speed, angle)[0])
        table = {}
        for density in [0.25, 25, 250, 2500, 25000, 250000]:
            table[density] = [
                casex.AnnexFParms.iGRC(density, a, width=c.wingspan, use_conservative_compensation=True)[0]
                for a, c in zip(areas, parms.CA_parms, strict=True)
            ]
    return table


def test_sora_25_equals_casex_annex_f_where_they_agree() -> None:
    annex_f = _casex_annex_f_igrc()
    # casex's rows 25 … 25,000 people/km² are SORA 2.5's rows < 50 … < 50,000, all five columns
    for density, label in [(25, "< 50"), (250, "< 500"), (2500, "< 5,000"), (25000, "< 50,000")]:
        assert annex_f[density] == list(SORA_25_TABLE_2[label])
        for column, (dim, speed) in enumerate(COLUMN_DRONES):
            assert int(igrc(dim, speed, density)) == annex_f[density][column]
    # its 250,000 row is > 50,000 in the two columns SORA 2.5 keeps
    assert annex_f[250000][:2] == list(SORA_25_TABLE_2["> 50,000"][:2])
    # where they differ: the controlled ground area (casex 1, 2, 3, 4, 5; SORA 2.5 1, 1, 2, 3, 3)
    assert annex_f[0.25] == [1, 2, 3, 4, 5]
    assert annex_f[0.25][0] == SORA_25_TABLE_2["controlled ground area"][0]
    assert annex_f[0.25][1:] != list(SORA_25_TABLE_2["controlled ground area"][1:])


def test_raw_igrc_equals_casex() -> None:
    casex = pytest.importorskip("casex", reason="casex (test extra: pip install casex descartes matplotlib)")
    densities = [0.25, 3.0, 25.0, 400.0, 2500.0, 25000.0, 250000.0]
    areas = [2.0, 8.0, 85.0, 878.0, 8190.0]
    for comp in (False, True):
        cls, raw = raw_igrc(np.array(densities)[:, None], np.array(areas)[None, :], conservative_compensation=comp)
        for i, d in enumerate(densities):
            for j, a in enumerate(areas):
                want_cls, want_raw = casex.AnnexFParms.iGRC(d, a, use_conservative_compensation=comp)
                assert (int(cls[i, j]), float(raw[i, j])) == pytest.approx((want_cls, want_raw), abs=1e-9)


def test_raw_igrc_by_hand() -> None:
    # 250 people/km², 8 m²: 1 - log10(1e-6 / (250·1e-6·8)) = 1 - log10(1/2000) = 4.30103 → 4.3, class 5
    cls, raw = raw_igrc(250.0, 8.0)
    assert float(raw) == pytest.approx(4.3)
    assert int(cls) == 5


# --------------------------------------------------------------------------- fatality factors


def test_sheltering_from_coverage() -> None:
    np.testing.assert_allclose(sheltering_from_coverage([0.0, 1 / 3, 1.0]), [0.25, 0.5, 1.0])
    with pytest.raises(ValueError, match=r"coverage must be in \[0, 1\]"):
        sheltering_from_coverage(1.2)


def test_dalamagkidis_from_energy_is_the_paper_value() -> None:
    # docs/model.md §8: E = 680.4 J, p_s = 0.5 → P_fatality = 0.025421
    assert float(fatality_probability_from_energy(680.4, 0.5)) == pytest.approx(0.025421, abs=5e-7)
    # more shelter, lower fatality
    p = fatality_probability_from_energy(680.4, [0.25, 0.5, 1.0])
    assert np.all(np.diff(p) < 0)


# --------------------------------------------------------------------------- fatality rates


def test_rate_point_kernel_by_hand() -> None:
    # one cell of 3 residents in 10 m cells (0.03 /m²), A_c = 2 m², λ = 1e-3 /h, factor 0.1, kernel [[1]]:
    # rate = 1e-3 · 0.03 · 2 · 0.1 = 6e-6 per hour above that cell, 0 elsewhere
    density = np.zeros((3, 4))
    density[1, 2] = 0.03
    rate = fatality_rate_per_hour(density, 2.0, 1e-3, np.ones((1, 1)), fatality_factor=0.1)
    assert rate[1, 2] == pytest.approx(6e-6, rel=1e-12)
    assert np.count_nonzero(rate) == 1


def test_rate_kernel_direction() -> None:
    # the kernel of a descent one cell east: a failure one cell WEST of the people hits them
    density = np.zeros((5, 5))
    density[2, 3] = 0.01
    kernel = impact_kernel(10.0, 10.0, heading_deg=90.0, heading_spread_deg=0.0)
    rate = fatality_rate_per_hour(density, 1.0, 1.0, kernel)
    assert rate[2, 2] == pytest.approx(0.01)
    assert rate.sum() == pytest.approx(0.01)


@pytest.mark.parametrize("distance", [0.0, 12.0, 35.0, 400.0])  # 400 m: a ring of 588 cells, the FFT path
def test_kernel_conserves_the_population(distance: float) -> None:
    # population away from the edges (further than the kernel's radius): Σ rate = λ · A_c · Σ ρ·f exactly
    rng = np.random.default_rng(7)
    kernel = impact_kernel(distance, 10.0)
    pad = kernel.shape[0] // 2 + 1
    density = np.zeros((30 + 2 * pad, 40 + 2 * pad))
    density[pad:-pad, pad:-pad] = rng.uniform(0.0, 0.05, size=(30, 40))
    factor = np.zeros_like(density)
    factor[pad:-pad, pad:-pad] = rng.uniform(0.01, 1.0, size=(30, 40))
    rate = fatality_rate_per_hour(density, 3.5, 2e-4, kernel, fatality_factor=factor)
    direct = 2e-4 * 3.5 * float(np.sum(density * factor))
    assert float(rate.sum()) == pytest.approx(direct, rel=1e-12 if np.count_nonzero(kernel) <= 400 else 1e-9)
    assert np.all(rate >= 0)
    # and the flight over every cell for one hour each has the same expected fatalities
    ys, xs = np.nonzero(np.ones_like(density))
    assert expected_fatalities(rate, xs, ys, np.full(xs.size, 3600.0)) == pytest.approx(float(rate.sum()), rel=1e-12)


def test_expected_fatalities_by_hand() -> None:
    rate = np.array([[1e-6, 2e-6], [3e-6, 4e-6]])
    # 36 s over (x=1, y=0) and 72 s over (x=0, y=1), then 36 s over (1, 0) again:
    # (2e-6·36 + 3e-6·72 + 2e-6·36) / 3600 = (72e-6 + 216e-6 + 72e-6) / 3600 = 1e-7
    assert expected_fatalities(rate, [1, 0, 1], [0, 1, 0], [36.0, 72.0, 36.0]) == pytest.approx(1e-7, rel=1e-12)
    with pytest.raises(ValueError, match="outside the grid"):
        expected_fatalities(rate, [2], [0], [1.0])


@pytest.mark.parametrize(
    ("kernel", "match"),
    [(np.ones((2, 2)) / 4, "odd side"), (np.ones((3, 3)), "sum to 1")],
)
def test_rate_rejects_bad_kernels(kernel: np.ndarray, match: str) -> None:
    with pytest.raises(ValueError, match=match):
        fatality_rate_per_hour(np.zeros((3, 3)), 1.0, 1e-3, kernel)


# --------------------------------------------------------------------------- the paper preset


def test_paper_preset_still_gives_model_md_worked_example() -> None:
    # docs/model.md §8: 3 residents in a 10 m cell, 4 kg, 12 m/s, 0.8 m², 1e-3 /h, sheltering 0.5:
    # R = 1.3955e-10 at z = 1 and 2.0238e-10 at z = 3, from the preset's paper profile
    risk = ground_risk(np.array([[3.0]]), 10.0, 3, DRONE_PRESETS["paper"].to_profile())
    assert risk[0, 0, 0] == pytest.approx(1.3955e-10, abs=5e-15)
    assert risk[2, 0, 0] == pytest.approx(2.0238e-10, abs=5e-15)


def test_rate_of_the_paper_preset_is_the_linearised_paper_risk() -> None:
    # The same cell with the vertical fall, the paper's exposed area and Dalamagkidis at p_s = 0.5:
    # rate = λ·ρ·A·P_f = 1e-3 · 0.03 · 0.8 · 0.025421 per hour; over one cell crossing (10 m at 12 m/s)
    # that is 1e-3/3600 · 10/12 · 0.03 · 0.8 · 0.025421 = 1.41228e-10, the paper's R = 1.3955e-10 without the
    # exponentials: R = that · [P_event/(λt)] · [P_impact/(ρA)] = 1.41228e-10 · 0.99999988 · 0.98809 .
    rate = fatality_rate_by_level(
        np.array([[3.0]]), 10.0, 3, DRONE_PRESETS["paper"], descent="vertical", model="exposed"
    )
    assert rate.shape == (3, 1, 1)
    crossing = float(rate[0, 0, 0]) * (10.0 / 12.0) / 3600.0
    assert crossing == pytest.approx(1.41228e-10, abs=5e-15)
    p_impact_over_rho_a = -math.expm1(-0.024) / 0.024
    p_event_over_lambda_t = -math.expm1(-1e-3 / 3600 * 10 / 12) / (1e-3 / 3600 * 10 / 12)
    assert crossing * p_impact_over_rho_a * p_event_over_lambda_t == pytest.approx(1.3955e-10, abs=5e-15)


def test_rate_by_level_shapes_and_options() -> None:
    residents = np.zeros((20, 20))
    residents[8:12, 8:12] = 5.0
    coverage = np.full((20, 20), 0.4)
    for name in ("mavic3", "matrice30", "cw15"):
        rate = fatality_rate_by_level(residents, 10.0, 4, DRONE_PRESETS[name], coverage=coverage)
        assert rate.shape == (4, 20, 20)
        assert rate.dtype == np.float64
        assert np.all(rate >= 0)
        assert rate.max() > 0
    m30 = DRONE_PRESETS["matrice30"]
    jarus = fatality_rate_by_level(residents, 10.0, 2, m30, fatality="jarus")
    dal = fatality_rate_by_level(residents, 10.0, 2, m30, fatality="dalamagkidis")
    assert np.all(jarus >= dal)  # factor 1 bounds every probability
    # wind 2 m/s east moves the risk west (failures upwind of the people hit them)
    calm = fatality_rate_by_level(residents, 10.0, 3, m30, descent="vertical", model="exposed")
    windy = fatality_rate_by_level(residents, 10.0, 3, m30, descent="vertical", model="exposed", wind_mps=(4.0, 0.0))
    cols_calm = np.nonzero(calm[2].sum(axis=0))[0]
    cols_windy = np.nonzero(windy[2].sum(axis=0))[0]
    assert cols_windy.min() < cols_calm.min()
    with pytest.raises(ValueError, match="coverage shape"):
        fatality_rate_by_level(residents, 10.0, 2, m30, coverage=np.zeros((3, 3)))
