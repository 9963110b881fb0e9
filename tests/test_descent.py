"""Descent, critical area and impact kernel (model/descent.py), and the drone presets (model/drones.py).

The descent and the JARUS critical area are held to casex 1.2.3 (the JARUS WG-6 implementation of SORA
Annex F) over grids of scalar inputs, to 1e-6 relative; those tests skip when casex does not import. casex
1.2.3 has only the JARUS critical-area model: RCC, RTI, FAA and NAWCAD are casex 1.1.11's, checked here on
values worked by hand from its formulas (with g = 9.81; casex 1.1.11 itself used g = 9.82). Other expected
values are worked by hand in the comments.
"""

from __future__ import annotations

import contextlib
import itertools
import math
import warnings
from collections.abc import Iterator

import numpy as np
import pytest

from bvlos.config.parameters import DroneProfile
from bvlos.errors import InputError
from bvlos.model.descent import (
    ANNEX_F_FRICTION_COEFFICIENT,
    CRITICAL_AREA_MODELS,
    ballistic_descent,
    coefficient_of_restitution_from_impact_angle,
    critical_area,
    deflagration_area,
    descent_of,
    glide_descent,
    impact_kernel,
    parachute_descent,
    terminal_velocity,
    tnt_equivalent_mass,
    vertical_fall,
)
from bvlos.model.drones import DRONE_PRESETS, Drone


def _casex():
    return pytest.importorskip("casex", reason="casex (test extra: pip install casex descartes matplotlib)")


@contextlib.contextmanager
def _quiet() -> Iterator[None]:
    """casex warns about inputs it was not designed for (e.g. a mass below 1 kg): not ours to fail on."""
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        yield


# --------------------------------------------------------------------------- ballistic descent


def test_ballistic_descent_equals_casex_over_a_grid() -> None:
    casex = _casex()
    grid = itertools.product(
        [0.9, 4.0, 15.0, 50.0],  # mass, kg
        [0.5, 0.8, 1.2],  # drag coefficient
        [0.05, 0.1, 0.5],  # frontal area, m²
        [5.0, 30.0, 120.0, 500.0],  # altitude, m
        [0.0, 1.0, 12.0, 25.0],  # horizontal speed, m/s
        [-5.0, 0.0, 1.0, 3.0],  # vertical speed, m/s, positive down
    )
    cases, expected = [], []
    with _quiet():
        model = casex.BallisticDescent2ndOrderDragApproximation()
        for m, cd, area, alt, vx, vy in grid:
            if vx < vy:
                continue  # outside casex's domain
            aircraft = casex.AircraftSpecs(casex.enums.AircraftType.GENERIC, 1.0, m)
            aircraft.set_ballistic_drag_coefficient(cd)
            aircraft.set_ballistic_frontal_area(area)
            model.set_aircraft(aircraft)
            d, v, angle_rad, t = model.compute_ballistic_distance(alt, vx, vy)
            cases.append((m, cd, area, alt, vx, vy))
            expected.append((float(d), float(v), math.degrees(float(angle_rad)), float(t)))
    args = np.array(cases).T
    got = ballistic_descent(*args)
    want = np.array(expected).T
    assert len(cases) > 500
    np.testing.assert_allclose(got.distance_m, want[0], rtol=1e-6, atol=1e-9)
    np.testing.assert_allclose(got.impact_speed_mps, want[1], rtol=1e-6)
    np.testing.assert_allclose(got.impact_angle_deg, want[2], rtol=1e-6)
    np.testing.assert_allclose(got.time_s, want[3], rtol=1e-6)


def test_ballistic_vertical_fall_with_drag_is_the_closed_form() -> None:
    # From rest (vx = vy = 0) the fall has the closed form of quadratic drag: c = ½·A·ρ·Cd,
    # γ = sqrt(m g / c), t = γ/g·arccosh(exp(c·a/m)), v = sqrt(γ²·(1 - exp(-2c·a/m))).
    # m = 4 kg, Cd = 0.8, A = 0.15 m², a = 30 m: c = 0.0735, γ = 23.10579, t = 2.705322 s, v = 18.884091 m/s.
    d = ballistic_descent(4.0, 0.8, 0.15, 30.0, 0.0, 0.0)
    assert float(d.time_s) == pytest.approx(2.705322, abs=1e-6)
    assert float(d.impact_speed_mps) == pytest.approx(18.884091, abs=1e-6)
    assert float(d.distance_m) == 0.0
    assert float(d.impact_angle_deg) == pytest.approx(90.0)
    assert float(terminal_velocity(4.0, 0.8, 0.15)) == pytest.approx(23.10579, abs=1e-5)


def test_ballistic_descent_without_drag_tends_to_the_parabola() -> None:
    # Nearly no drag: time sqrt(2a/g), distance v·t, impact speed sqrt(v² + 2ga).
    # a = 45 m, v = 10 m/s: t = sqrt(90/9.81) = 3.028913 s, distance 30.28913 m, speed sqrt(100 + 882.9) = 31.35127
    d = ballistic_descent(10.0, 1e-7, 0.01, 45.0, 10.0)
    assert float(d.time_s) == pytest.approx(3.028913, rel=1e-5)
    assert float(d.distance_m) == pytest.approx(30.28913, rel=1e-5)
    assert float(d.impact_speed_mps) == pytest.approx(31.35127, rel=1e-5)


def test_ballistic_descent_broadcasts() -> None:
    d = ballistic_descent(4.0, 0.8, 0.15, np.array([[10.0, 20.0, 40.0]]), np.array([[5.0], [12.0]]))
    assert d.distance_m.shape == (2, 3)
    assert d.time_s.dtype == np.float64
    assert np.all(np.diff(d.distance_m, axis=1) > 0)  # higher: further
    assert np.all(np.diff(d.distance_m, axis=0) > 0)  # faster: further


@pytest.mark.parametrize(
    ("kwargs", "match"),
    [
        ({"velocity_x_mps": -1.0}, "velocity_x_mps must be >= 0"),
        ({"velocity_x_mps": 1.0, "velocity_down_mps": 2.0}, "must not exceed velocity_x_mps"),
        ({"velocity_x_mps": 50.0, "velocity_down_mps": 30.0}, "below the terminal velocity"),
        ({"velocity_x_mps": 1.0, "altitude_m": -1.0}, "altitude_m must be finite"),
        ({"velocity_x_mps": 1.0, "mass_kg": 0.0}, "must be positive"),
    ],
)
def test_ballistic_descent_rejects_inputs_outside_casex_domain(kwargs: dict, match: str) -> None:
    args = {"mass_kg": 4.0, "drag_coefficient": 0.8, "frontal_area_m2": 0.15, "altitude_m": 30.0} | kwargs
    with pytest.raises(ValueError, match=match):
        ballistic_descent(**args)


# --------------------------------------------------------------------------- other descents


def test_vertical_fall_is_the_paper_preset() -> None:
    # docs/model.md §8 at z = 1: v_imp = sqrt(12² + 2·9.81·10) = sqrt(340.2) = 18.444 m/s; E = ½·4·340.2 = 680.4 J
    d = vertical_fall(10.0, 12.0)
    assert float(d.impact_speed_mps) == pytest.approx(18.444, abs=1e-3)
    assert 0.5 * 4.0 * float(d.impact_speed_mps) ** 2 == pytest.approx(680.4, abs=1e-9)
    assert float(d.distance_m) == 0.0  # the cell below
    assert float(d.time_s) == pytest.approx(math.sqrt(20.0 / 9.81))
    # the drag-free velocity (12 horizontal, sqrt(196.2) = 14.007 down): atan2(14.007, 12) = 49.413°
    assert float(d.impact_angle_deg) == pytest.approx(49.413, abs=1e-3)


def test_glide_descent() -> None:
    # ratio 12 from 100 m at 11.05 m/s: 1200 m; angle atan(1/12) = 4.763642°; the path is 100·sqrt(145) m
    # long, flown at 11.05 m/s: 108.973707 s
    d = glide_descent(100.0, 12.0, 11.05)
    assert float(d.distance_m) == pytest.approx(1200.0)
    assert float(d.impact_angle_deg) == pytest.approx(4.763642, abs=1e-6)
    assert float(d.impact_speed_mps) == pytest.approx(11.05)
    assert float(d.time_s) == pytest.approx(108.973707, abs=1e-6)
    assert float(d.velocity_x_mps) ** 2 + float(d.velocity_y_mps) ** 2 == pytest.approx(11.05**2)


def test_parachute_descent() -> None:
    d = parachute_descent(60.0, 5.0)  # 60 m at 5 m/s: 12 s, straight down
    assert float(d.time_s) == 12.0
    assert float(d.impact_angle_deg) == 90.0
    assert float(d.distance_m) == 0.0


def test_descent_of_picks_the_drone_mode() -> None:
    quad, wing = DRONE_PRESETS["matrice30"], DRONE_PRESETS["cw15"]
    assert float(descent_of(wing, 50.0).distance_m) == pytest.approx(12.0 * 50.0)  # glide ratio 12
    assert float(descent_of(quad, 50.0).distance_m) == pytest.approx(
        float(ballistic_descent(3.998, 0.8, 0.15, 50.0, 12.0).distance_m)
    )
    assert float(descent_of(quad, 10.0, mode="vertical").impact_speed_mps) == pytest.approx(18.444, abs=1e-3)
    chute = Drone(**{**quad.__dict__, "parachute": True, "parachute_descent_speed_mps": 4.0})
    assert float(descent_of(chute, 40.0).time_s) == 10.0
    with pytest.raises(ValueError, match="has no glide_ratio"):
        descent_of(quad, 10.0, mode="glide")


# --------------------------------------------------------------------------- critical area


def test_jarus_critical_area_equals_casex_over_a_grid() -> None:
    casex = _casex()
    widths = [0.3, 0.62, 1.0, 1.1, 3.54, 8.0, 39.0, 40.0, 45.0]
    grid = list(
        itertools.product(
            widths,
            [0.9, 4.0, 15.0, 400.0],  # mass
            [3.0, 12.0, 25.0, 60.0],  # impact speed
            [1.0, 10.0, 35.0, 62.0, 89.5, 90.0],  # impact angle
            [0.4, 0.65],  # friction
            [0.6, 0.8],  # coefficient of restitution
            [0.0, 0.5],  # litres of gasoline
        )
    )
    expected = []
    with _quiet():
        model = casex.CriticalAreaModels()  # casex's person: radius 0.3 m, height 1.8 m
        for w, m, v, angle, mu, cor, fuel in grid:
            aircraft = casex.AircraftSpecs(casex.enums.AircraftType.GENERIC, w, m, casex.enums.FuelType.GASOLINE, fuel)
            aircraft.set_friction_coefficient(mu)
            aircraft.set_coefficient_of_restitution(cor)
            expected.append([float(x) for x in model.critical_area(aircraft, v, angle, 0.3)])
        tnt = [casex.ExplosionModels.TNT_equivalent_mass(casex.enums.FuelType.GASOLINE, g[-1]) for g in grid]
    w, m, v, angle, mu, cor, _ = np.array(grid).T
    got = critical_area(
        w, m, v, angle, friction_coefficient=mu, coefficient_of_restitution=cor, tnt_mass_kg=tnt, overlap=0.3
    )
    want = np.array(expected).T
    fields = [
        got.area_m2, got.glide_area_m2, got.slide_area_m2, got.inert_area_m2, got.deflagration_area_m2,
        got.glide_distance_m, got.slide_distance_m, got.velocity_min_kill_mps, got.t_safe_s,
    ]  # fmt: skip
    for name, ours, theirs in zip(
        "area glide slide inert deflagration gd sd vmin tsafe".split(), fields, want, strict=True
    ):
        np.testing.assert_allclose(ours, theirs, rtol=1e-6, atol=1e-12, err_msg=name)


def test_jarus_critical_area_worked_example() -> None:
    # w = 2 m, 10 kg, 20 m/s at 35°, friction 0.6, CoR 0.7; person 0.3 m radius, 1.8 m tall:
    # horizontal speed 20·cos 35° = 16.383041; glide distance 1.8 / tan 35° = 2.570666
    # lethal energy 290 J (w > 1 m): v_min = sqrt(2·290/10) = 7.615773; deceleration 0.6·9.81 = 5.886
    # t_safe = (0.7·16.383041 - 7.615773) / 5.886 = 0.654495 s
    # lethal slide = 11.468129·0.654495 - ½·5.886·0.654495² = 6.245156 m
    # half-disc end π·1.3²/2 = 2.654646; glide area 2·1.3·2.570666 + 2.654646 = 9.338378
    # slide area 6.245156·2.6 + 2.654646 = 18.892051; obstacle reduction 0.6 (1 < w < 40):
    # 5.603027 + 11.335231 = 16.938258 m²
    ca = critical_area(2.0, 10.0, 20.0, 35.0)
    assert float(ca.area_m2) == pytest.approx(16.938258, abs=1e-6)
    assert float(ca.glide_area_m2) == pytest.approx(5.603027, abs=1e-6)
    assert float(ca.slide_distance_m) == pytest.approx(6.245156, abs=1e-6)
    assert float(ca.t_safe_s) == pytest.approx(0.654495, abs=1e-6)
    assert float(ca.deflagration_area_m2) == 0.0
    # without obstacle reduction: 9.338378 + 18.892051 = 28.230429
    assert float(critical_area(2.0, 10.0, 20.0, 35.0, obstacle_reduction=False).area_m2) == pytest.approx(
        28.230429, abs=1e-6
    )


def test_jarus_small_drone_has_no_slide() -> None:
    # w = 0.62 m <= 1 m: no slide, no obstacle reduction; at 60° the glide distance is 1.8/tan 60° = 1.039230
    # and the area 2·0.61·1.039230 + π·0.61²/2 = 1.852355 m²
    ca = critical_area(0.62, 0.895, 12.0, 60.0)
    assert float(ca.slide_area_m2) == 0.0
    assert float(ca.area_m2) == pytest.approx(1.852355, abs=1e-6)


@pytest.mark.parametrize(
    ("model", "area"),
    [
        # w = 2 m, length 3 m, 10 kg, 20 m/s at 35°, friction 0.6, CoR 0.7, person 0.3 m / 1.8 m;
        # horizontal speed 16.383041 m/s, glide distance 2.570666 m (as in the JARUS example).
        # RCC: slide to rest 16.383041²/(2·0.6·9.81) = 22.800206 m;
        #   (3 + 2.570666 + 0.6)·2.6 + 22.800206·2.6 = 75.324269
        ("RCC", 75.324269),
        # RTI: slide (0.7·16.383041)²/(2·0.6·9.81) = 11.172101 m;
        #   2·1.3·2.570666 + π·1.3² + 11.172101·2.6 = 41.040487
        ("RTI", 41.040487),
        # NAWCAD: 73.214 J, v_min = 3.826596, t = (16.383041 - 3.826596)/5.886 = 2.133273 s,
        #   skid 21.556337 m; (2.570666 + 21.556337)·2.6 = 62.730208
        ("NAWCAD", 62.730208),
        # FAA (F_A = 4.36): r_D = 1.3, r_Ac = 0.3 + sqrt(4.36) = 2.388061, h_s = 1.8·sin 55° = 1.474474;
        #   y2m = (2·r_Ac·h_s)² - (r_Ac² + h_s² - r_D²)² = 11.315677, y2 = sqrt(y2m)/(2 h_s) = 1.140718,
        #   A'_C = 2·y2·h_s + [y2·sqrt(r_D²-y2²) + r_D²·asin(y2/r_D)] - [y2·sqrt(r_Ac²-y2²) + r_Ac²·asin(y2/r_Ac)],
        #   area π·r_Ac² + A'_C = 18.567146
        ("FAA", 18.567146),
    ],
)
def test_other_critical_area_models(model: str, area: float) -> None:
    ca = critical_area(2.0, 10.0, 20.0, 35.0, model=model, length_m=3.0)  # type: ignore[arg-type]
    assert float(ca.area_m2) == pytest.approx(area, abs=1e-6)


def test_faa_vertical_impact_is_finite() -> None:
    # casex's FAA divides by zero at 90°; here the secondary-debris correction is 0: area π·r_Ac²
    ca = critical_area(2.0, 10.0, 20.0, 90.0, model="FAA")
    assert float(ca.area_m2) == pytest.approx(math.pi * (0.3 + math.sqrt(4.36)) ** 2)


def test_critical_area_broadcasts_and_models_listed() -> None:
    assert CRITICAL_AREA_MODELS == ("RCC", "RTI", "FAA", "NAWCAD", "JARUS")
    ca = critical_area(np.array([0.5, 2.0, 10.0]), 10.0, np.array([[10.0], [30.0]]), 35.0)
    assert ca.area_m2.shape == (2, 3)
    assert np.all(ca.area_m2[1] >= ca.area_m2[0])


def test_critical_area_angles_flip_and_clamp() -> None:
    # casex: 145° reads as 35°; 0.5° as 1°
    a35 = float(critical_area(2.0, 10.0, 20.0, 35.0).glide_area_m2)
    assert float(critical_area(2.0, 10.0, 20.0, 145.0).glide_area_m2) == pytest.approx(a35)
    assert float(critical_area(2.0, 10.0, 20.0, 0.5).glide_distance_m) == pytest.approx(
        0.6 * 1.8 / math.tan(math.radians(1.0))
    )


@pytest.mark.parametrize(
    ("kwargs", "match"),
    [
        ({"model": "XYZ"}, "model = 'XYZ'"),
        ({"overlap": 1.5}, r"overlap must be in \[0, 1\]"),
        ({"impact_angle_deg": 200.0}, r"impact_angle_deg must be in \[0, 180\]"),
        ({"width_m": 0.0}, "must be positive"),
    ],
)
def test_critical_area_rejects_bad_inputs(kwargs: dict, match: str) -> None:
    args = {"width_m": 2.0, "mass_kg": 10.0, "impact_speed_mps": 20.0, "impact_angle_deg": 35.0} | kwargs
    with pytest.raises(ValueError, match=match):
        critical_area(**args)


def test_annex_f_helpers() -> None:
    # CoR: 0.8 at 10°, 0.6 at 90°, linear: 0.7 at 50°
    np.testing.assert_allclose(coefficient_of_restitution_from_impact_angle([10.0, 50.0, 90.0]), [0.8, 0.7, 0.6])
    assert ANNEX_F_FRICTION_COEFFICIENT == 0.65
    # 1 L of gasoline: 46.4/4.184 · 0.75 = 8.317399 kg TNT
    assert float(tnt_equivalent_mass("gasoline", 1.0)) == pytest.approx(8.317399, abs=1e-6)
    assert float(deflagration_area(0.0)) == 0.0
    with pytest.raises(ValueError, match="fuel = 'kerosene'"):
        tnt_equivalent_mass("kerosene", 1.0)


def test_deflagration_and_annex_f_cor_equal_casex() -> None:
    casex = _casex()
    for w in [0.1, 1.0, 8.3, 40.0]:
        fireball = casex.ExplosionModels.fireball_area(w)
        thermal = casex.ExplosionModels.lethal_area_thermal(w, 0.1)
        assert float(deflagration_area(w)) == pytest.approx(max(fireball, thermal), rel=1e-12)
    for angle in [10.0, 35.0, 62.0, 90.0]:
        cor = casex.AnnexFParms.CoR_from_impact_angle(angle)
        assert float(coefficient_of_restitution_from_impact_angle(angle)) == pytest.approx(cor, rel=1e-9)


# --------------------------------------------------------------------------- impact kernel


def test_kernel_of_a_vertical_descent_is_the_cell_below() -> None:
    k = impact_kernel(0.0, 10.0)
    assert k.shape == (1, 1)
    assert k[0, 0] == 1.0


def test_kernel_orientation_east_and_north() -> None:
    # exactly one cell east: every failure point of the cell lands in the next cell east, K[r, r+1]
    east = impact_kernel(10.0, 10.0, heading_deg=90.0, heading_spread_deg=0.0)
    assert east.shape == (3, 3)
    assert east[1, 2] == pytest.approx(1.0)
    # north is the row above (rows run south)
    north = impact_kernel(10.0, 10.0, heading_deg=0.0, heading_spread_deg=0.0)
    assert north[0, 1] == pytest.approx(1.0)


def test_kernel_wind_shift_of_half_a_cell() -> None:
    # no travel, wind 5 m east: half the failure points (those in the east half) cross into the next cell
    k = impact_kernel(0.0, 10.0, wind_shift_m=(5.0, 0.0))
    assert k.shape == (3, 3)
    assert k[1, 1] == pytest.approx(0.5)
    assert k[1, 2] == pytest.approx(0.5)


def test_kernel_uniform_headings_is_symmetric_and_normalised() -> None:
    for distance in [3.0, 15.0, 42.0, 130.0]:
        k = impact_kernel(distance, 10.0)
        assert k.sum() == pytest.approx(1.0, abs=1e-12)
        assert np.all(k >= 0)
        np.testing.assert_allclose(k, k.T, atol=1e-12)
        np.testing.assert_allclose(k, k[::-1, ::-1], atol=1e-12)
        # the mean distance of the impact cells from the origin cell is about the descent distance
        r = k.shape[0] // 2
        dy, dx = np.mgrid[-r : r + 1, -r : r + 1]
        assert float((k * np.hypot(dx, dy)).sum()) * 10.0 == pytest.approx(distance, rel=0.15, abs=2.0)


def test_kernel_heading_spread() -> None:
    k = impact_kernel(30.0, 10.0, heading_deg=90.0, heading_spread_deg=20.0)
    r = k.shape[0] // 2
    assert k[:, r + 1 :].sum() == pytest.approx(1.0)  # all east of the cell below
    with pytest.raises(ValueError, match="heading_spread_deg"):
        impact_kernel(30.0, 10.0, heading_deg=90.0, heading_spread_deg=200.0)
    with pytest.raises(ValueError, match="distance_m"):
        impact_kernel(-1.0, 10.0)


# --------------------------------------------------------------------------- drones


def test_paper_preset_is_the_paper_profile() -> None:
    assert DRONE_PRESETS["paper"].to_profile() == DroneProfile()


def test_presets_are_real_classes() -> None:
    assert set(DRONE_PRESETS) >= {"paper", "mavic3", "matrice30", "cw15"}
    mavic, m30, cw15 = DRONE_PRESETS["mavic3"], DRONE_PRESETS["matrice30"], DRONE_PRESETS["cw15"]
    assert mavic.mass_kg == pytest.approx(0.9, abs=0.01) and mavic.characteristic_dimension_m <= 1.0
    assert m30.mass_kg == pytest.approx(4.0, abs=0.1) and m30.kind == "multirotor"
    assert cw15.kind == "fixed_wing" and cw15.glide_ratio is not None
    assert cw15.mass_kg == pytest.approx(15.0, abs=0.6)
    for drone in DRONE_PRESETS.values():
        assert 1e-5 <= drone.failure_rate_per_hour <= 1e-2


def test_default_exposed_area_is_the_person_disc() -> None:
    # π·(0.3 + 0.62/2)² = π·0.61² = 1.168987 m²
    profile = DRONE_PRESETS["mavic3"].to_profile(sheltering=0.8)
    assert profile.exposed_area_m2 == pytest.approx(1.168987, abs=1e-6)
    assert profile.sheltering == 0.8
    with pytest.raises(ValueError, match="sheltering"):
        DRONE_PRESETS["mavic3"].to_profile(sheltering=0.0)


def test_drone_validation_names_every_problem() -> None:
    base = DRONE_PRESETS["matrice30"].__dict__
    with pytest.raises(InputError, match=r"mass_kg = -1.*glide_ratio is missing"):
        Drone(**{**base, "mass_kg": -1.0, "kind": "fixed_wing"})
    with pytest.raises(InputError, match="parachute_descent_speed_mps is missing"):
        Drone(**{**base, "parachute": True})
    with pytest.raises(InputError, match="below cruise_speed_mps"):
        Drone(**{**base, "max_speed_mps": 5.0})
    with pytest.raises(InputError, match="kind = 'blimp'"):
        Drone(**{**base, "kind": "blimp"})
