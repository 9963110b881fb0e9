"""The area file's ``[drone]`` (presets and overrides) and ``[risk]`` (bvlos.config.parse, bvlos.config.risk)."""

from __future__ import annotations

import math
from dataclasses import replace
from pathlib import Path

import pytest

from bvlos.cli import main
from bvlos.config.drones import DRONE_PRESETS
from bvlos.config.parameters import DroneProfile
from bvlos.config.risk import RiskSettings
from bvlos.errors import InputError
from bvlos.io.area import read_area
from bvlos.model import drones as model_drones
from test_area import HEAD, SOURCES, raises_naming, write_area


def area_with(tmp_path: Path, tables: str):
    return read_area(write_area(tmp_path, tables=SOURCES + tables))


def test_without_drone_or_risk_the_paper_preset_holds(tmp_path: Path) -> None:
    area = area_with(tmp_path, "")
    assert area.risk is None
    assert area.aircraft == DRONE_PRESETS["paper"]
    assert area.drone == DroneProfile()  # docs/model.md §8: 4 kg, 12 m/s, 0.8 m², 1e-3 /h, sheltering 0.5


def test_model_drones_is_the_config_module() -> None:
    assert model_drones.Drone is DRONE_PRESETS["paper"].__class__
    assert model_drones.DRONE_PRESETS is DRONE_PRESETS


def test_preset_and_overrides(tmp_path: Path) -> None:
    area = area_with(tmp_path, '[drone]\npreset = "mavic3"\nfailure_rate_per_hour = 2e-4\nsheltering = 0.8\n')
    assert area.aircraft == replace(DRONE_PRESETS["mavic3"], failure_rate_per_hour=2e-4)
    # the paper view: the Mavic's exposed area is a disc of radius 0.3 + 0.62/2 = 0.61 m
    # and the preset's take-off and landing speeds and endurance (DJI: 8 and 6 m/s, 46 min)
    assert area.drone == DroneProfile(0.895, 9.0, math.pi * 0.61**2, 2e-4, 0.8, 8.0, 6.0, 46.0)


def test_every_field_is_overridable(tmp_path: Path) -> None:
    tables = """[drone]
preset = "cw15"
name = "my wing"
kind = "fixed_wing"
mass_kg = 12
characteristic_dimension_m = 3
cruise_speed_mps = 18
max_speed_mps = 26
drag_coefficient = 0.9
frontal_area_m2 = 0.4
climb_speed_mps = 2.5
descent_speed_mps = 1.5
endurance_min = 120
glide_ratio = 10
glide_speed_mps = 14
parachute = true
parachute_descent_speed_mps = 5
parachute_area_m2 = 3
exposed_area_m2 = 2
"""
    area = area_with(tmp_path, tables)
    a = area.aircraft
    assert (a.name, a.kind, a.mass_kg, a.characteristic_dimension_m, a.cruise_speed_mps, a.max_speed_mps) == (
        "my wing", "fixed_wing", 12.0, 3.0, 18.0, 26.0,
    )  # fmt: skip
    assert (a.drag_coefficient, a.frontal_area_m2, a.climb_speed_mps, a.descent_speed_mps, a.endurance_min) == (
        0.9, 0.4, 2.5, 1.5, 120.0,
    )  # fmt: skip
    assert (a.glide_ratio, a.glide_speed_mps, a.parachute, a.parachute_descent_speed_mps) == (10.0, 14.0, True, 5.0)
    assert (a.parachute_area_m2, a.exposed_area_m2, a.failure_rate_per_hour) == (3.0, 2.0, 3e-4)


def test_without_a_preset_the_flight_speeds_are_the_defaults(tmp_path: Path) -> None:
    area = area_with(tmp_path, "[drone]\nmass_kg = 2\nclimb_speed_mps = 4\n")
    assert (area.drone.climb_speed_mps, area.drone.descent_speed_mps, area.drone.endurance_min) == (4.0, 2.0, None)
    assert area.aircraft.climb_speed_mps == 4.0 and area.aircraft.descent_speed_mps == 2.0


def test_a_faster_cruise_raises_the_unset_max_speed(tmp_path: Path) -> None:
    # today's files set cruise_speed_mps alone; the paper preset's max speed (23 m/s) follows it up
    area = area_with(tmp_path, "[drone]\ncruise_speed_mps = 30\n")
    assert area.aircraft.max_speed_mps == 30.0 and area.drone.cruise_speed_mps == 30.0


def test_risk_defaults(tmp_path: Path) -> None:
    area = area_with(tmp_path, "[risk]\n")
    assert area.risk == RiskSettings()
    assert (area.risk.model, area.risk.critical_area, area.risk.fatality) == ("ballistic", "JARUS", "dalamagkidis")
    assert area.risk.max_fatality_rate_per_hour == 1e-6 and area.risk.max_igrc is None


def test_risk_keys(tmp_path: Path) -> None:
    tables = """[risk]
model = "vertical"
critical_area = "exposed"
fatality = "jarus"
wind_speed_mps = 5
wind_from_deg = 270
heading_deg = 90
heading_spread_deg = 30
sheltering_radius_m = 0
max_fatality_rate_per_hour = false
max_igrc = 6
"""
    risk = area_with(tmp_path, tables).risk
    assert risk == RiskSettings("vertical", "exposed", "jarus", 5.0, 270.0, 90.0, 30.0, 0.0, None, 6)
    east, north = risk.wind_mps  # a west wind blows towards the east
    assert east == pytest.approx(5.0) and north == pytest.approx(0.0, abs=1e-12)


@pytest.mark.parametrize(
    ("tables", "key", "text"),
    [
        ("[drone]\npreset = 'mavic4'\n", "drone.preset", "'mavic4' is not one of 'paper', 'mavic3', 'matrice30'"),
        ("[drone]\nwingspan = 3\n", "drone.wingspan", r"unknown key \(expected one of characteristic_dimension_m"),
        ("[drone]\nmass_kg = -1\n", "drone.mass_kg", "-1 must be greater than 0"),
        ("[drone]\nkind = 'blimp'\n", "drone", "drone 'paper': kind = 'blimp': expected 'multirotor'"),
        ("[drone]\nparachute = 'yes'\n", "drone.parachute", "'yes' must be true or false"),
        ("[drone]\nmax_speed_mps = 10\n", "drone", "drone 'paper': max_speed_mps = 10.0 is below cruise_speed_mps"),
        ("[risk]\nmodel = 'tumble'\n", "risk.model", "'tumble' is not one of 'ballistic', 'glide'"),
        ("[risk]\nmodel = 'glide'\n", "risk.model", "'glide' needs a glide ratio: set drone.glide_ratio"),
        ("[risk]\nmodel = 'parachute'\n", "risk.model", "'parachute' needs drone.parachute = true"),
        ("[risk]\ncritical_area = 'jarus'\n", "risk.critical_area", "'jarus' is not one of 'RCC'"),
        ("[risk]\nfatality = 'annex_f'\n", "risk.fatality", "'annex_f' is not one of 'dalamagkidis', 'jarus'"),
        ("[risk]\nmax_fatality_rate_per_hour = 0\n", "risk.max_fatality_rate_per_hour", "0 must be greater than 0"),
        ("[risk]\nmax_igrc = 11\n", "risk.max_igrc", "11 must be a whole number from 1 to 10"),
        ("[risk]\nmax_igrc = 5.5\n", "risk.max_igrc", "5.5 must be a whole number from 1 to 10"),
        ("[risk]\nheading_spread_deg = 200\n", "risk.heading_spread_deg", r"200 must lie in \[0.0, 180.0\]"),
        ("[risk]\nwind_speed_mps = -2\n", "risk.wind_speed_mps", r"-2 must lie in \[0.0, inf\]"),
        ("[risk]\nbudget = 1e-6\n", "risk.budget", r"unknown key \(expected one of critical_area, fatality"),
    ],
)
def test_bad_drone_and_risk_keys(tmp_path: Path, tables: str, key: str, text: str) -> None:
    path = write_area(tmp_path, tables=SOURCES + tables)
    with raises_naming(path, key, text):
        read_area(path)


def test_risk_must_be_a_table(tmp_path: Path) -> None:
    path = write_area(tmp_path, head=HEAD + "risk = 3\n")
    with raises_naming(path, "risk", "must be a table"):
        read_area(path)


def test_bad_risk_key_exits_2_with_one_line(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    path = write_area(tmp_path, tables=SOURCES + "[risk]\nmodel = 'tumble'\n[drone]\npreset = 'x'\n")
    assert main(["route", str(path), "--out", str(tmp_path / "out")]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "key 'risk.model'" in err and "key 'drone.preset'" in err
    assert not (tmp_path / "out").exists()


def test_risk_settings_reject_misuse() -> None:
    with pytest.raises(InputError, match=r"model = 'x' is not one of .*max_igrc = 0 must be a whole number"):
        RiskSettings(model="x", max_igrc=0)
