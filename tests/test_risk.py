"""Ground risk (docs/model.md §4) against the worked example of docs/model.md §8.

The example: 3 residents in a 10 m ground cell (ρ = 3 / 10² = 0.03 m⁻²), a drone of 4 kg at
12 m/s with an exposed area of 0.8 m², 10⁻³ failures per flight hour, sheltering 0.5. Every
expected number is copied from docs/model.md §8 or worked by hand in a comment.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from bvlos.config.parameters import DroneProfile
from bvlos.model.risk import (
    ALPHA_F,
    BETA_F,
    G,
    event_probability,
    fatality_probability,
    ground_risk,
    impact_probability,
)

CELL = 10.0
DRONE = DroneProfile(
    mass_kg=4.0,
    cruise_speed_mps=12.0,
    exposed_area_m2=0.8,
    failure_rate_per_hour=1e-3,
    sheltering=0.5,
)


def test_default_profile_is_the_worked_example() -> None:
    assert DroneProfile() == DRONE


def test_constants() -> None:
    # Dalamagkidis α_f = 10⁶ J, β_f = 100 J; g = 9.81 m/s² gives the example's v_imp
    assert ALPHA_F == 1e6
    assert BETA_F == 100.0
    assert G == 9.81


def test_event_probability() -> None:
    # 1 - exp(-(1e-3 / 3600 s⁻¹) · 10 m / 12 m/s) = 2.3148e-7
    assert event_probability(CELL, DRONE) == pytest.approx(2.3148e-7, abs=5e-12)


def test_impact_probability() -> None:
    # 1 - exp(-0.03 · 0.8) = 1 - exp(-0.024) = 0.023714
    assert impact_probability(0.03, DRONE) == pytest.approx(0.023714, abs=5e-7)


def test_impact_speed_and_energy_of_the_example() -> None:
    # docs/model.md §8 at z = 1 (a = 10 m): v_imp = sqrt(12² + 2·9.81·10) = sqrt(340.2) = 18.444 m/s,
    # E_imp = ½ · 4 · 340.2 = 680.4 J. The module has no function for them; this pins the
    # inputs fatality_probability combines (cruise speed, G, mass) to the example's numbers.
    v_imp = math.sqrt(DRONE.cruise_speed_mps**2 + 2 * G * 10.0)
    # sqrt(340.2) = 18.44451..., which docs/model.md prints truncated as 18.444: hence 1e-3
    assert v_imp == pytest.approx(18.444, abs=1e-3)
    assert 0.5 * DRONE.mass_kg * v_imp**2 == pytest.approx(680.4, abs=5e-2)


def test_fatality_probability_at_level_1() -> None:
    # E_imp = 680.4 J: 1 / (1 + sqrt(1e6/100) · (100/680.4)^(1/(4·0.5)))
    #   = 1 / (1 + 100 · sqrt(0.146972)) = 1 / (1 + 38.3370) = 0.025421
    assert fatality_probability(10.0, DRONE) == pytest.approx(0.025421, abs=5e-7)


def test_fatality_probability_on_the_ground() -> None:
    # a = 0: v_imp = 12 m/s, E_imp = ½·4·144 = 288 J;
    # 1 / (1 + 100·sqrt(100/288)) = 1 / (1 + 58.9256) = 0.016687
    assert fatality_probability(0.0, DRONE) == pytest.approx(0.016687, abs=5e-7)


def test_fatality_probability_grows_with_altitude() -> None:
    p = fatality_probability([0.0, 10.0, 30.0, 120.0], DRONE)
    assert np.all(np.diff(p) > 0)
    assert np.all((p > 0) & (p < 1))


def test_ground_risk_worked_example() -> None:
    residents = np.array([[3.0]])  # one ground cell, ρ = 0.03 m⁻²
    risk = ground_risk(residents, CELL, 3, DRONE)
    assert risk.shape == (3, 1, 1)
    assert risk.dtype == np.float64
    # z = 1: 2.3148e-7 · 0.023714 · 0.025421 = 1.3955e-10
    assert risk[0, 0, 0] == pytest.approx(1.3955e-10, abs=5e-15)
    # z = 3 (a = 30 m): 2.0238e-10 (docs/model.md §8)
    assert risk[2, 0, 0] == pytest.approx(2.0238e-10, abs=5e-15)
    # z = 2 lies between them
    assert risk[0, 0, 0] < risk[1, 0, 0] < risk[2, 0, 0]


def test_ground_risk_zero_population_is_zero() -> None:
    risk = ground_risk(np.zeros((2, 3)), CELL, 4, DRONE)
    assert risk.shape == (4, 2, 3)
    assert np.all(risk == 0.0)


def test_ground_risk_shape_and_cells() -> None:
    # shape (h, m, n); band z-1 is level z; each ground cell keeps its own value
    residents = np.array([[0.0, 3.0, 0.0], [0.0, 0.0, 3.0]])
    risk = ground_risk(residents, CELL, 5, DRONE)
    assert risk.shape == (5, 2, 3)
    assert np.all(risk[:, residents == 0] == 0.0)
    np.testing.assert_allclose(risk[0, 0, 1], 1.3955e-10, atol=5e-15)
    np.testing.assert_allclose(risk[0, 1, 2], 1.3955e-10, atol=5e-15)
    np.testing.assert_allclose(risk[2, 1, 2], 2.0238e-10, atol=5e-15)


def test_ground_risk_grows_with_residents() -> None:
    risk = ground_risk(np.array([[1.0, 3.0, 30.0, 300.0]]), CELL, 1, DRONE)
    assert np.all(np.diff(risk[0, 0]) > 0)
    assert np.all(risk < 1.0)
