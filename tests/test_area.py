"""The area file: read_area (bvlos.io.area) and its validation (bvlos.area).

Each test writes a small TOML file and a tiny towers CSV into tmp_path (``sources.towers``
must name files that exist).
"""

from __future__ import annotations

import pickle
import re
from pathlib import Path

import pytest
from pyproj import CRS

import bvlos.config.parameters as parameters
import bvlos.config.parse as parse
from bvlos.config.area import Area, Mission
from bvlos.config.parameters import DroneProfile, Objective, PhysicalLink
from bvlos.errors import InputError, Problem, ProblemsError
from bvlos.io.area import read_area

TOWERS_CSV = (
    "radio,mcc,net,area,cell,unit,lon,lat,range,samples,changeable,created,updated,averageSignal\n"
    "LTE,244,91,1,1,0,24.94,60.17,1000,1,1,0,0,0\n"
)

# The smallest valid area: 100 m × 100 m in UTM 35N, ℓ = 10, one towers file.
HEAD = """\
name = "tiny"
bounds = [385000, 6671000, 385100, 6671100]
crs = "EPSG:32635"
cell_size_m = 10
"""
SOURCES = """\
[sources]
towers = ["towers.csv"]
"""


def write_area(folder: Path, head: str = HEAD, tables: str = SOURCES, name: str = "area.toml") -> Path:
    """Write ``towers.csv`` and the area file ``name`` (top-level keys, then tables)."""
    folder.mkdir(parents=True, exist_ok=True)
    (folder / "towers.csv").write_text(TOWERS_CSV, encoding="utf-8")
    path = folder / name
    path.write_text(head + "\n" + tables, encoding="utf-8")
    return path


def raises_naming(path: Path, key: str, text: str):
    """pytest.raises(InputError) whose message names the file, the key and a cause."""
    return pytest.raises(InputError, match=rf"^{re.escape(str(path.resolve()))}: .*key '{re.escape(key)}'?: {text}")


# ------------------------------------------------------------------------------ defaults
def test_minimal_area_defaults(tmp_path: Path) -> None:
    area = read_area(write_area(tmp_path))
    assert isinstance(area, Area)
    assert area.name == "tiny"
    # ceiling 120 m by default: h = floor(120 / 10) = 12
    assert area.grid.levels == 12
    assert area.grid.cell_size == 10.0
    assert (area.grid.width, area.grid.height) == (10, 10)
    assert area.clearance_m == 0.0
    assert area.environment == "urban"
    assert area.handover.success == 0.5
    assert area.objective == Objective(ground_safeness=1.0, link_reliability=1.0, handover=1.0)
    assert area.drone == DroneProfile(
        mass_kg=4.0,
        cruise_speed_mps=12.0,
        exposed_area_m2=0.8,
        failure_rate_per_hour=1e-3,
        sheltering=0.5,
    )
    assert area.missions == ()
    assert area.sources.buildings is None
    assert area.sources.no_fly == ()
    assert area.sources.population is None


def test_every_key_read(tmp_path: Path) -> None:
    (tmp_path / "zones.geojson").write_text("{}", encoding="utf-8")
    (tmp_path / "b.osm.pbf").write_bytes(b"")
    (tmp_path / "pop.tif").write_bytes(b"")
    head = HEAD + "ceiling_m = 60\nclearance_m = 2.5\n"
    tables = """\
[sources]
towers = "towers.csv"
buildings = "b.osm.pbf"
no_fly = ["zones.geojson"]
population = "pop.tif"

[link]
environment = "dense_urban"

[handover]
success = 0.9

[objective]
ground_safeness = 0
link_reliability = 2
handover = 0.5

[drone]
mass_kg = 2
cruise_speed_mps = 15
exposed_area_m2 = 0.5
failure_rate_per_hour = 1e-4
sheltering = 1

[[missions]]
name = "one"
start = [24.94, 60.17, 50]
goal = [24.95, 60.175, 80]
"""
    area = read_area(write_area(tmp_path, head, tables))
    assert area.grid.levels == 6  # floor(60 / 10)
    assert area.clearance_m == 2.5
    assert area.environment == "dense_urban"
    assert area.handover.success == 0.9
    assert area.objective == Objective(ground_safeness=0.0, link_reliability=2.0, handover=0.5)
    assert area.drone == DroneProfile(2.0, 15.0, 0.5, 1e-4, 1.0)
    assert area.missions == (Mission("one", (24.94, 60.17, 50.0), (24.95, 60.175, 80.0)),)
    # a single path string is accepted for towers
    assert [p.name for p in area.sources.towers] == ["towers.csv"]
    assert area.sources.buildings is not None and area.sources.buildings.name == "b.osm.pbf"
    assert [p.name for p in area.sources.no_fly] == ["zones.geojson"]
    assert area.sources.population is not None and area.sources.population.name == "pop.tif"


# ------------------------------------------------------------------------------ paths
def test_relative_paths_resolve_against_the_area_folder(tmp_path: Path, monkeypatch) -> None:
    # area in tmp/areas/, towers in tmp/data/, run from an unrelated folder
    (tmp_path / "data").mkdir()
    (tmp_path / "data" / "cells.csv").write_text(TOWERS_CSV, encoding="utf-8")
    path = write_area(tmp_path / "areas", tables='[sources]\ntowers = ["../data/cells.csv"]\n')
    elsewhere = tmp_path / "elsewhere"
    elsewhere.mkdir()
    monkeypatch.chdir(elsewhere)
    area = read_area(path)
    assert [p.resolve() for p in area.sources.towers] == [(tmp_path / "data" / "cells.csv").resolve()]


def test_relative_area_path(tmp_path: Path, monkeypatch) -> None:
    write_area(tmp_path)
    monkeypatch.chdir(tmp_path)
    area = read_area("area.toml")
    assert area.path == (tmp_path / "area.toml").resolve()
    assert area.sources.towers[0].resolve() == (tmp_path / "towers.csv").resolve()


def test_absolute_source_path(tmp_path: Path) -> None:
    other = tmp_path / "other"
    other.mkdir()
    (other / "t.csv").write_text(TOWERS_CSV, encoding="utf-8")
    path = write_area(tmp_path / "a", tables=f'[sources]\ntowers = ["{(other / "t.csv").as_posix()}"]\n')
    assert read_area(path).sources.towers == (other / "t.csv",)


# ------------------------------------------------------------------------------ bbox / bounds
def test_bounds_with_crs(tmp_path: Path) -> None:
    area = read_area(write_area(tmp_path))
    assert area.grid.crs == CRS.from_epsg(32635)
    assert area.grid.bounds == (385000.0, 6671000.0, 385100.0, 6671100.0)


def test_bbox_defaults_to_utm(tmp_path: Path) -> None:
    head = 'name = "tiny"\nbbox = [24.94, 60.17, 24.945, 60.172]\ncell_size_m = 10\n'
    area = read_area(write_area(tmp_path, head))
    assert area.grid.crs == CRS.from_epsg(32635)  # Helsinki: UTM 35N
    # 0.005° of longitude at 60.17° N ≈ 277 m, 0.002° of latitude ≈ 223 m
    assert 27 <= area.grid.width <= 30 and 22 <= area.grid.height <= 24


def test_bbox_with_crs(tmp_path: Path) -> None:
    head = 'name = "tiny"\nbbox = [24.94, 60.17, 24.945, 60.172]\ncrs = "EPSG:3067"\n'
    head += "cell_size_m = 10\n"
    assert read_area(write_area(tmp_path, head)).grid.crs == CRS.from_epsg(3067)


def test_bounds_without_crs(tmp_path: Path) -> None:
    path = write_area(tmp_path, 'name = "tiny"\nbounds = [0, 0, 100, 100]\ncell_size_m = 10\n')
    with raises_naming(path, "crs", "is required with 'bounds'"):
        read_area(path)


def test_both_bounds_and_bbox(tmp_path: Path) -> None:
    path = write_area(tmp_path, HEAD + "bbox = [24.94, 60.17, 24.945, 60.172]\n")
    with raises_naming(path, "bounds", "give exactly one of 'bounds' .* or 'bbox'"):
        read_area(path)


def test_neither_bounds_nor_bbox(tmp_path: Path) -> None:
    path = write_area(tmp_path, 'name = "tiny"\ncrs = "EPSG:32635"\ncell_size_m = 10\n')
    with raises_naming(path, "bounds", "give exactly one of"):
        read_area(path)


def test_geographic_crs_with_bounds(tmp_path: Path) -> None:
    head = 'name = "tiny"\nbounds = [24.9, 60.1, 25.0, 60.2]\ncrs = "EPSG:4326"\ncell_size_m = 10\n'
    path = write_area(tmp_path, head)
    with raises_naming(path, "bounds", "crs EPSG:4326 is not projected"):
        read_area(path)


def test_bad_bbox(tmp_path: Path) -> None:
    head = 'name = "tiny"\nbbox = [25.0, 60.17, 24.9, 60.2]\ncell_size_m = 10\n'  # west > east
    path = write_area(tmp_path, head)
    with raises_naming(path, "bbox", r"\[25\.0, 60\.17, 24\.9, 60\.2\] must be \[west, south, east, north\]"):
        read_area(path)


# ------------------------------------------------------------------------------ errors
def test_missing_area_file(tmp_path: Path) -> None:
    path = tmp_path / "nope.toml"
    with pytest.raises(InputError, match=rf"^{re.escape(str(path))}: area file not found"):
        read_area(path)


def test_invalid_toml(tmp_path: Path) -> None:
    path = tmp_path / "bad.toml"
    path.write_text('name = "tiny\n', encoding="utf-8")
    with pytest.raises(InputError, match=rf"^{re.escape(str(path))}: not valid TOML"):
        read_area(path)


def test_unknown_top_level_key(tmp_path: Path) -> None:
    path = write_area(tmp_path, HEAD + "colour = 'red'\n")
    with raises_naming(path, "colour", r"unknown key \(expected one of bbox, bounds,"):
        read_area(path)


def test_unknown_drone_key(tmp_path: Path) -> None:
    path = write_area(tmp_path, tables=SOURCES + "[drone]\nspeed = 3\n")
    expected = r"unknown key \(expected one of characteristic_dimension_m, .*cruise_speed_mps,"
    with raises_naming(path, "drone.speed", expected):
        read_area(path)


def test_missing_towers(tmp_path: Path) -> None:
    path = write_area(tmp_path, tables="")
    with raises_naming(path, "sources.towers", "is required"):
        read_area(path)


def test_missing_towers_file(tmp_path: Path) -> None:
    path = write_area(tmp_path, tables='[sources]\ntowers = ["towers.csv", "gone.csv"]\n')
    gone = str(tmp_path.resolve() / "gone.csv")
    with raises_naming(path, "sources.towers[1]", f"file {re.escape(gone)} does not exist"):
        read_area(path)


def test_missing_buildings_file(tmp_path: Path) -> None:
    path = write_area(tmp_path, tables=SOURCES + 'buildings = "city.osm.pbf"\n')
    with raises_naming(path, "sources.buildings", r"file .*city\.osm\.pbf does not exist"):
        read_area(path)


def test_bad_environment(tmp_path: Path) -> None:
    path = write_area(tmp_path, tables=SOURCES + '[link]\nenvironment = "rural"\n')
    with raises_naming(
        path,
        "link.environment",
        "'rural' is not one of suburban, urban, dense_urban, highrise_urban",
    ):
        read_area(path)


MISSION_OK = 'name = "{name}"\nstart = [24.94, 60.17, 50]\ngoal = [24.941, 60.171, 50]\n'


def test_mission_with_two_number_start(tmp_path: Path) -> None:
    tables = SOURCES + '[[missions]]\nname = "hop"\nstart = [24.94, 60.17]\ngoal = [24.941, 60.171, 50]\n'
    path = write_area(tmp_path, tables=tables)
    with raises_naming(path, "missions[0].start' (mission 'hop')", r"\[24\.94, 60\.17\] must be a list of 3 numbers"):
        read_area(path)


def test_mission_with_negative_altitude(tmp_path: Path) -> None:
    tables = SOURCES + '[[missions]]\nname = "hop"\nstart = [24.94, 60.17, 50]\ngoal = [24.941, 60.171, -1]\n'
    path = write_area(tmp_path, tables=tables)
    with raises_naming(
        path,
        "missions[0].goal' (mission 'hop')",
        r"\[24\.941, 60\.171, -1\.0\] must be \[lon, lat, altitude_m\] with altitude >= 0",
    ):
        read_area(path)


def test_duplicate_mission_names(tmp_path: Path) -> None:
    tables = (
        SOURCES + "[[missions]]\n" + MISSION_OK.format(name="hop") + "[[missions]]\n" + MISSION_OK.format(name="hop")
    )
    path = write_area(tmp_path, tables=tables)
    with raises_naming(path, "missions[1].name", "mission name 'hop' is used twice"):
        read_area(path)


@pytest.mark.parametrize("value", ["1.5", "-0.1"])
def test_handover_success_outside_unit_interval(tmp_path: Path, value: str) -> None:
    path = write_area(tmp_path, tables=SOURCES + f"[handover]\nsuccess = {value}\n")
    with raises_naming(path, "handover.success", rf"{re.escape(value)} must lie in \[0\.0, 1\.0\]"):
        read_area(path)


@pytest.mark.parametrize("value", ["0", "1"])
def test_handover_success_bounds_are_allowed(tmp_path: Path, value: str) -> None:
    path = write_area(tmp_path, tables=SOURCES + f"[handover]\nsuccess = {value}\n")
    assert read_area(path).handover.success == float(value)


def test_cell_size_required_and_positive(tmp_path: Path) -> None:
    head = HEAD.replace("cell_size_m = 10\n", "")
    path = write_area(tmp_path, head)
    with raises_naming(path, "cell_size_m", "is required"):
        read_area(path)
    path = write_area(tmp_path, HEAD.replace("cell_size_m = 10", "cell_size_m = 0"), name="zero.toml")
    with raises_naming(path, "cell_size_m", "0 must be greater than 0"):
        read_area(path)


def test_several_problems_in_one_message(tmp_path: Path) -> None:
    head = HEAD + "colour = 'red'\n"
    tables = SOURCES + '[link]\nenvironment = "rural"\n' + "[handover]\nsuccess = 2\n" + "[drone]\nspeed = 3\n"
    path = write_area(tmp_path, head, tables)
    with pytest.raises(InputError) as info:
        read_area(path)
    message = str(info.value)
    assert message.startswith(f"{path.resolve()}: ")
    for part in (
        "key 'colour'",
        "key 'link.environment'",
        "key 'handover.success'",
        "key 'drone.speed'",
    ):
        assert part in message
    # one line, problems separated by '; '
    assert "\n" not in message
    assert message.count("; ") == 3


# ------------------------------------------------------------------------------ problems placed by their key
def test_problems_error_keeps_each_problem_and_its_key() -> None:
    exc = ProblemsError("link model: ", [Problem("max_towers", "max_towers = 0 must be ..."), Problem("", "whole")])
    assert isinstance(exc, InputError) and isinstance(exc, ValueError)
    assert str(exc) == "link model: max_towers = 0 must be ...; whole"
    again = pickle.loads(pickle.dumps(exc))
    assert (type(again), str(again), again.problems) == (ProblemsError, str(exc), exc.problems)


def test_link_model_reports_each_problem_with_its_field() -> None:
    with pytest.raises(ProblemsError) as info:
        PhysicalLink(max_towers=0, margin_db=float("nan"), visibility="round")
    assert [problem.key for problem in info.value.problems] == ["visibility", "margin_db", "max_towers"]
    assert str(info.value).startswith("link model: visibility = 'round' is not one of 'sensitivity', 'square'; ")


def test_link_problem_goes_under_its_key_whatever_its_text(tmp_path: Path, monkeypatch) -> None:
    """The [link] key of a problem is its Problem's key: a text that reads as another key's problem and holds
    the separator stays whole under its own key (rewording a message cannot move it)."""
    text = "margin_db = 3 looks like another key's problem; and holds the separator"
    monkeypatch.setattr(parameters, "_number_problems", lambda link: [Problem("max_towers", text)])
    path = write_area(tmp_path, tables=SOURCES + '[link]\nmodel = "physical"\n')
    with pytest.raises(InputError) as info:
        read_area(path)
    assert str(info.value) == f"{path.resolve()}: key 'link.max_towers': {text}"


@pytest.mark.parametrize(
    ("head", "box_key"),
    [(HEAD, "bounds"), ('name = "tiny"\nbbox = [24.94, 60.17, 24.945, 60.172]\ncell_size_m = 10\n', "bbox")],
)
def test_box_problem_goes_under_its_key_whatever_its_text(tmp_path: Path, monkeypatch, head: str, box_key: str) -> None:
    """A CRS problem of the box goes under 'crs' or the box's key by its Problem's key, not by its words."""
    problems = [Problem("crs", "reworded: the CRS is to change"), Problem("bounds", "is not true to scale (the box)")]
    monkeypatch.setattr(parse, "crs_problems", lambda crs, bounds, cell_size: problems)
    path = write_area(tmp_path, head)
    with pytest.raises(InputError) as info:
        read_area(path)
    assert str(info.value) == (
        f"{path.resolve()}: key 'crs': reworded: the CRS is to change; key '{box_key}': is not true to scale (the box)"
    )
