"""``bvlos verify`` against hostile files: plans that model what the autopilot flies (jumps, loiters, speed and altitude
changes, waits), commands refused by name, non-finite numbers, unverifiable GeoJSON figures, and limits on what is
read.

The area is conftest.py's small one (20 x 20 cells of 10 m, towers along row 3, a 25 m building whose footprint
spans 51..69 m east and south of the north-west corner, a no-fly zone from 167 m east and 157 m south to the box's
edge, buffered 40 m) under the operational preset with a 20 m minimum altitude, as in test_verification.py.
"""

from __future__ import annotations

import dataclasses
import json
import math
import os
import re
from pathlib import Path

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from bvlos.cli import main
from bvlos.errors import InputError
from bvlos.export.outputs import write_outputs
from bvlos.io import flightfiles
from bvlos.io.flightfiles import PlannedItem, PlannedMission, read_flight_file
from bvlos.plan import autopilot
from bvlos.plan.autopilot import ACCEPTED, COMMAND_NAMES, Speeds, circle, command_name
from bvlos.plan.flight import CRUISE, LANDING, TAKEOFF
from bvlos.workflow.area_plan import plan_area
from bvlos.workflow.verify import line_from_plan, read_flown_lines, verification_context, verify_lines
from conftest import SMALL_X0, SMALL_Y1, TO_LONLAT, write_small_area

FLIGHT = '[flight]\npreset = "operational"\nmin_altitude_m = 20\n'
MISSION = ("along-row-3", (3, 3, 20.0), (13, 3, 20.0))
NAN = math.nan


def lonlat(east: float, south: float) -> tuple[float, float]:
    lon, lat = TO_LONLAT.transform(SMALL_X0 + east, SMALL_Y1 - south)
    return float(lon), float(lat)


@pytest.fixture(scope="module")
def written(tmp_path_factory):
    folder = tmp_path_factory.mktemp("hostile")
    area_file = write_small_area(folder / "src", [MISSION], FLIGHT)
    plan = plan_area(area_file)
    assert [r.status for r in plan.results] == ["ok"]
    write_outputs(plan, folder / "out")
    return area_file, folder / "out", verification_context(area_file)


def raw(command: int, *params: float | None, frame: int = 3) -> dict:
    p = list(params) + [0.0] * (7 - len(params))
    return {"type": "SimpleItem", "autoContinue": True, "command": command, "frame": frame, "params": p}


def wp(east: float, south: float, alt: float, command: int = 16, p1: float = 0.0, p3: float = 0.0) -> dict:
    lon, lat = lonlat(east, south)
    return raw(command, p1, 0.0, p3, None, lat, lon, alt)


def plan_doc(items: list[dict], home: tuple[float, float] = (35.0, 35.0), vehicle: int = 2) -> dict:
    for i, it in enumerate(items):
        it["doJumpId"] = i + 1
    lon, lat = lonlat(*home)
    return {"fileType": "Plan", "version": 1, "mission": {"plannedHomePosition": [lat, lon, 0.0], "items": items,
            "vehicleType": vehicle}, "bvlos": {"mission": "m", "home_altitude_m": 0.0}}  # fmt: skip


def takeoff(alt: float = 20.0) -> dict:
    return raw(22, 0, 0, 0, None, 0.0, 0.0, alt)


def write(tmp_path: Path, name: str, doc: dict | str) -> Path:
    path = tmp_path / name
    path.write_text(doc if isinstance(doc, str) else json.dumps(doc))
    return path


def check(written, path: Path) -> list:
    _, _, context = written
    return verify_lines(context, read_flown_lines(path, context.grid, context.area.drone))


def refused(written, path: Path, capsys) -> str:
    """The one line `bvlos verify` prints for a file it refuses (exit 2)."""
    code = main(["verify", str(written[0]), str(path)])
    err = capsys.readouterr().err
    assert code == 2 and err.count("\n") == 1, err
    return err.strip()


# --- DO_JUMP ------------------------------------------------------------------------------------------------------

# X (35, 35) at home, A (40, 57.76) 11 m west of the footprint, Y (40, 30), B (57.76, 40) 11 m north of it: the legs
# X -> A -> Y -> B keep clear; B -> A passes the footprint's corner (51, 51) at 3 m, 2 m inside the 5 m clearance
A, Y, B = (40.0, 57.76), (40.0, 30.0), (57.76, 40.0)


def test_jump_back_is_flown_and_checked_as_unrolled(written, tmp_path):
    items = [takeoff(), wp(*A, 20), wp(*Y, 20), wp(*B, 20)]
    straight = check(written, write(tmp_path, "straight.plan", plan_doc([*items, wp(*B, 0, command=21)])))
    assert not [v for v in straight if v.what == "obstacle"]
    jump = [*items, raw(177, 2, 1, frame=2), wp(*B, 0, command=21)]  # back to item 2 (A), once
    jumped = check(written, write(tmp_path, "jump.plan", plan_doc(jump)))
    unrolled = [*items, wp(*A, 20), wp(*Y, 20), wp(*B, 20), wp(*B, 0, command=21)]
    by_hand = check(written, write(tmp_path, "unrolled.plan", plan_doc(unrolled)))
    assert [str(v) for v in jumped] == [str(v) for v in by_hand]
    # points: home 0, take-off top 1, A 2, Y 3, B 4, A 5: leg 4 (B -> A) cuts the corner by 2 m
    (corner,) = [v for v in jumped if v.what == "obstacle"]
    assert corner.leg == 4 and corner.how == "too close sideways" and corner.by_how_much == pytest.approx(2.0, abs=0.01)


def test_jump_counts_and_limits(written, tmp_path, capsys):
    grid = written[2].grid
    items = [PlannedItem(22, 3, np.array([0, 0, 0, NAN, 0, 0, 20.0]), 1)]
    for i, (e, s) in enumerate([(35, 35), (85, 35)], start=2):
        lon, lat = lonlat(e, s)
        items.append(PlannedItem(16, 3, np.array([0, 0, 0, NAN, lat, lon, 20.0]), i))
    lon0, lat0 = lonlat(35, 35)

    def flown(jump: PlannedItem) -> list[float]:
        planned = PlannedMission("m", (lat0, lon0, 0.0), (*items, jump), path=Path("x.plan"))
        x = line_from_plan(planned, grid, "plan").points[:, 0] - SMALL_X0
        return np.round(x).tolist()

    assert flown(PlannedItem(177, 2, np.array([2, 2, 0, 0, 0, 0, 0.0]), 4)) == [35, 35, 85, 35, 85, 35, 85]
    assert flown(PlannedItem(177, 2, np.array([2, 0, 0, 0, 0, 0, 0.0]), 4)) == [35, 35, 85]  # 0 times: no jump
    for params, message in [([2, -1], r"mission item 4: a DO_JUMP repeated forever \(param2 = -1\) never ends"),
                            ([2, 1e6], r"mission item \d: the jumps unroll to more than 100,000 items"),
                            ([9, 1], r"mission item 4: a DO_JUMP to item 9, 1 times: no such item"),
                            ([2, 1.5], r"a DO_JUMP to item 2, 1.5 times")]:  # fmt: skip
        with pytest.raises(InputError, match=message):
            flown(PlannedItem(177, 2, np.array([*params, 0, 0, 0, 0, 0.0]), 4))


# --- DO_CHANGE_ALTITUDE, DO_CHANGE_SPEED, NAV_DELAY, loiters: the line and its time ------------------------------


def items_at(grid, *specs) -> tuple[PlannedItem, ...]:
    out = []
    for i, (command, frame, *params) in enumerate(specs, start=1):
        p = [float("nan") if v is None else float(v) for v in params] + [0.0] * (7 - len(params))
        out.append(PlannedItem(command, frame, np.array(p), i))
    return tuple(out)


def test_change_altitude_is_held_to_the_next_waypoint(written):
    grid = written[2].grid
    (lon0, lat0), (lon1, lat1) = lonlat(35, 35), lonlat(135, 35)
    planned = PlannedMission("m", (lat0, lon0, 0.0), items_at(
        grid, (22, 3, 0, 0, 0, None, 0, 0, 20), (16, 3, 0, 0, 0, None, lat1, lon1, 20), (186, 2, 5, 3),
        (16, 3, 0, 0, 0, None, lat0, lon0, 20),
    ))  # fmt: skip
    line = line_from_plan(planned, grid, "plan")
    pts = np.round(line.points - [SMALL_X0, SMALL_Y1, 0], 3)
    assert pts.tolist() == [[35, -35, 0], [35, -35, 20], [135, -35, 20], [135, -35, 5], [35, -35, 5], [35, -35, 20]]
    assert line.leg_kind.tolist() == [TAKEOFF, CRUISE, CRUISE, CRUISE, CRUISE]


def test_flight_time_uses_the_plans_speeds_and_waits(written):
    """Climb 2 m/s, cruise 10 m/s, descent 1 m/s: take-off 20 m (10 s), 100 m east (10 s), cruise speed 5 m/s, 100 m
    back (20 s), a 30 s delay, a 5 s hold, 2 turns of 10 m radius at 5 m/s (2·2π·10/5 = 25.13 s, the circle's
    flown legs, ≈ 16.6 s, included), descent speed 4 m/s and the landing from 20 m (5 s)."""
    grid = written[2].grid
    (lon0, lat0), (lon1, lat1) = lonlat(35, 35), lonlat(135, 35)
    planned = PlannedMission("m", (lat0, lon0, 0.0), items_at(
        grid, (22, 3, 0, 0, 0, None, 0, 0, 20), (16, 3, 0, 0, 0, None, lat1, lon1, 20), (178, 2, 1, 5, -1),
        (16, 3, 5, 0, 0, None, lat0, lon0, 20), (93, 2, 30, -1, -1, -1), (18, 3, 2, 0, 10, None, lat0, lon0, 20),
        (178, 2, 3, 4, -1), (21, 3, 0, 0, 0, None, 0, 0, 0),
    ))  # fmt: skip
    line = line_from_plan(planned, grid, "plan", Speeds(cruise=10.0, climb=2.0, descent=1.0))
    assert line.flight_time_s == pytest.approx(10 + 10 + 20 + 30 + 5 + 8 * math.pi + 5, abs=1e-3)
    assert line.leg_kind[0] == TAKEOFF and line.leg_kind[-1] == LANDING


@pytest.mark.parametrize("command", [19, 18])
def test_loiter_circle_entering_the_zone(written, tmp_path, command):
    """A loiter of 60 m radius at (85, 175), 42 m west of the zone's buffered edge (127 m east): its circle's
    eastmost point, 145 m east, is 22 m from the zone (167 m), 40 - 22 = 18 m inside the 40 m buffer. The same
    circle given as waypoints is checked the same; a multirotor's radius 0 hovers at the centre, clear."""
    items = [takeoff(), wp(85, 35, 20), wp(85, 175, 20, command=command, p1=60 if command == 19 else 1, p3=60.0)]
    loiter = check(written, write(tmp_path, "loiter.plan", plan_doc(items, home=(85, 35))))
    zones = [v for v in loiter if v.what == "zone"]  # one per leg of the circle in the buffer
    zone = max(zones, key=lambda v: v.by_how_much)
    assert zone.how == "too close sideways" and zone.by_how_much == pytest.approx(18.0, abs=0.05)
    ring = circle((SMALL_X0 + 85, SMALL_Y1 - 175), 60.0, 20.0)
    waypoints = [wp(85, 175, 20)] + [wp(x - SMALL_X0, SMALL_Y1 - y, 20) for x, y, _ in ring] + [wp(85, 175, 20)]
    as_waypoints = check(written, write(tmp_path, "ring.plan", plan_doc([*items[:2], *waypoints], home=(85, 35))))
    assert sorted({v.what for v in loiter}) == sorted({v.what for v in as_waypoints})
    assert [v.by_how_much for v in as_waypoints if v.what == "zone"] == pytest.approx([v.by_how_much for v in zones],
                                                                                       abs=1e-3)  # fmt: skip
    if command == 19:
        items[-1]["params"][2] = 0.0
        hover = check(written, write(tmp_path, "hover.plan", plan_doc(items, home=(85, 35))))
        assert not [v for v in hover if v.what == "zone"]


def test_circle_polygon():
    ring = circle((0.0, 0.0), 300.0, 7.0)
    n = len(ring) - 1
    assert np.allclose(ring[0], ring[-1]) and np.allclose(ring[:, 2], 7.0)
    r = np.hypot(ring[:, 0], ring[:, 1])
    assert r.min() >= 300.0 and r.max() == pytest.approx(300 / math.cos(math.pi / n))
    assert 300 / math.cos(math.pi / n) - 300 <= autopilot.CIRCLE_TOLERANCE_M  # the edges lie ≤ 5 cm outside
    # clockwise for a positive radius: from due east, the second point is south of the centre
    assert ring[1, 1] < 0 and circle((0.0, 0.0), -300.0, 7.0)[1, 1] > 0


@pytest.mark.parametrize(
    ("item", "message"),
    [(raw(18, 1, 0, 0, None, 60.1, 24.9, 20), r"loiter radius \(param3\) 0 is the autopilot's default"),
     (raw(19, 10, 0, 9000, None, 60.1, 24.9, 20), r"a loiter radius of 9000 m"),
     (raw(16, 0, 0, 30, None, 60.1, 24.9, 20), r"a pass radius \(param3\) other than 0"),
     (raw(93, -1, 12, 0, 0, frame=2), r"a NAV_DELAY until a time of day"),
     (raw(178, 1, 0, -1, frame=2), r"a speed of 0 m/s"),
     (raw(178, 7, 5, -1, frame=2), r"speed type 7"),
     (raw(186, 5, 10, frame=2), r"a DO_CHANGE_ALTITUDE in frame 10"),
     (raw(16, 0, 0, 0, None, 91.0, 24.9, 20), r"latitude 91, longitude 24.9 is not a position"),
     (raw(16, 0, 0, 0, None, 60.1, -181.0, 20), r"latitude 60.1, longitude -181 is not a position"),
     (raw(16, 0, 0, 0, None, None, None, 20), r"latitude nan, longitude nan: the item has no position"),
     (raw(16, 0, 0, 0, None, 60.1, 24.9, None), r"altitude \(param7\) null; bvlos needs a number \(null is not 0\)")],
)  # fmt: skip
def test_parameters_bvlos_cannot_follow(written, tmp_path, capsys, item, message):
    err = refused(written, write(tmp_path, "x.plan", plan_doc([takeoff(), item])), capsys)
    assert re.search(r"x\.plan: mission item 2: " + message, err), err


def test_fixed_wing_loiter_without_radius_is_refused(written, tmp_path, capsys):
    doc = plan_doc([takeoff(), wp(85, 35, 20, command=19, p1=30)], vehicle=1)
    err = refused(written, write(tmp_path, "x.plan", doc), capsys)
    assert "loiter radius (param3) 0 is the autopilot's default (ArduPilot WP_LOITER_RAD, PX4 NAV_LOITER_RAD)" in err


def test_endurance_counts_slow_speeds_and_waits(written, tmp_path):
    """The written plan flies ~100 m in ~20 s; with a 2 min endurance, a 0.5 m/s cruise (≥ 200 s) or a 3600 s
    delay or loiter breaks it."""
    _, out, context = written
    area = dataclasses.replace(context.area, drone=dataclasses.replace(context.area.drone, endurance_min=2.0))
    ctx = dataclasses.replace(context, area=area)
    doc = json.loads((out / "plans" / "along-row-3.plan").read_text())
    ok = verify_lines(ctx, read_flown_lines(out / "plans" / "along-row-3.plan", ctx.grid, area.drone))
    assert not [v for v in ok if v.what == "endurance"]

    def loiter(items: list) -> None:
        items[2].update(command=19, params=[3600, 0, 0, None, *items[2]["params"][4:]])

    for name, change in [("slow", lambda items: items.insert(2, raw(178, 1, 0.5, -1, frame=2))),
                         ("delay", lambda items: items.insert(2, raw(93, 3600, -1, -1, -1, frame=2))),
                         ("loiter", loiter)]:  # fmt: skip
        d = json.loads(json.dumps(doc))
        change(d["mission"]["items"])
        path = write(tmp_path, f"{name}.plan", d)
        (v,) = [v for v in verify_lines(ctx, read_flown_lines(path, ctx.grid, area.drone)) if v.what == "endurance"]
        assert v.by_how_much > 1.0, name


# --- commands refused by name ------------------------------------------------------------------------------------


@pytest.mark.parametrize(
    ("command", "name"),
    [(179, "MAV_CMD_DO_SET_HOME"), (82, "MAV_CMD_NAV_SPLINE_WAYPOINT"), (84, "MAV_CMD_NAV_VTOL_TAKEOFF"),
     (183, "MAV_CMD_DO_SET_SERVO"), (176, "MAV_CMD_DO_SET_MODE"), (92, "MAV_CMD_NAV_GUIDED_ENABLE"),
     (189, "MAV_CMD_DO_LAND_START"), (3000, "MAV_CMD_DO_VTOL_TRANSITION")],
)  # fmt: skip
def test_commands_not_modelled_are_refused_by_name(written, tmp_path, capsys, command, name):
    doc = plan_doc([takeoff(), raw(command, 0, 0, 0, 0, 0, 0, 0, frame=2), wp(85, 35, 20)])
    err = refused(written, write(tmp_path, "x.plan", doc), capsys)
    assert err.startswith(f"bvlos: error: {tmp_path / 'x.plan'}: mission item 2: command {command} ({name}) is not "
                          "checked by bvlos; "), err  # fmt: skip


def test_harmless_commands_change_nothing(written, tmp_path):
    base = [takeoff(), wp(85, 35, 20), wp(125, 35, 20)]
    plain = check(written, write(tmp_path, "plain.plan", plan_doc(base)))
    extra = [
        base[0],
        raw(203, frame=2),
        raw(206, 5, frame=2),
        raw(115, 90, frame=2),
        raw(112, 4, frame=2),
        base[1],
        raw(201, 0, 0, 0, 0, 60.17, 24.94, 0, frame=3),
        raw(80, frame=2),
        raw(2000, frame=2),
        base[2],
    ]
    assert [str(v) for v in check(written, write(tmp_path, "extra.plan", plan_doc(extra)))] == [str(v) for v in plain]


def test_command_names_are_mavlinks():
    common = pytest.importorskip("pymavlink.dialects.v20.common")
    for number, name in COMMAND_NAMES.items():
        assert common.enums["MAV_CMD"][number].name == f"MAV_CMD_{name}"
    assert set(ACCEPTED) <= set(COMMAND_NAMES)
    assert command_name(3000) == "MAV_CMD_DO_VTOL_TRANSITION"


# --- non-finite and out-of-range numbers ------------------------------------------------------------------------


@pytest.mark.parametrize(("text", "message"), [("1e999", r"the number 1e999 is not finite"),
                                               ("-1e999", r"the number -1e999 is not finite"),
                                               ("Infinity", r"the number Infinity is not finite"),
                                               ("NaN", r"the number NaN is not finite"),
                                               ("1" + "0" * 400, r"is not a finite number")])  # fmt: skip
def test_non_finite_numbers_in_a_plan(written, tmp_path, capsys, text, message):
    doc = json.dumps(plan_doc([takeoff(), wp(85, 35, 12345.5)])).replace("12345.5", text)
    assert re.search(message, refused(written, write(tmp_path, "x.plan", doc), capsys))


def test_non_finite_in_waypoints_and_home(written, tmp_path, capsys):
    _, out, _ = written
    rows = (out / "plans" / "along-row-3.waypoints").read_text().splitlines()
    fields = rows[3].split("\t")
    fields[10] = "inf"
    rows[3] = "\t".join(fields)
    err = refused(written, write(tmp_path, "x.waypoints", "\n".join(rows) + "\n"), capsys)
    assert re.search(r"x\.waypoints line 4: param7 is not finite", err), err
    doc = json.loads((out / "plans" / "along-row-3.plan").read_text())
    doc["mission"]["plannedHomePosition"][2] = None
    doc["bvlos"].pop("home_altitude_m")
    err = refused(written, write(tmp_path, "h.plan", doc), capsys)
    assert "the home altitude is nan (null?); bvlos needs a number (null is not 0)" in err


def test_non_finite_in_routes(written, tmp_path, capsys):
    _, out, _ = written
    text = (out / "routes.geojson").read_text()
    doc = json.loads(text)
    doc["features"][0]["geometry"]["coordinates"][1][2] = 12345.5
    err = refused(written, write(tmp_path, "r.geojson", json.dumps(doc).replace("12345.5", "1e999")), capsys)
    assert "r.geojson: the number 1e999 is not finite" in err
    doc["features"][0]["properties"]["altitude_agl_m"] = ["20"] * len(doc["features"][0]["geometry"]["coordinates"])
    err = refused(written, write(tmp_path, "r.geojson", doc), capsys)
    assert "r.geojson: feature 0 (mission 'along-row-3'): altitude_agl_m must be" in err
    del doc["features"][0]["properties"]["altitude_agl_m"]
    doc["features"][0]["geometry"]["coordinates"][1][1] = 95.0
    err = refused(written, write(tmp_path, "r.geojson", doc), capsys)
    assert "a position outside ±180° longitude, ±90° latitude" in err


# --- routes.geojson: figures that cannot be checked -------------------------------------------------------------


@pytest.mark.parametrize("forge", ["strings", "too large", "no cell path"])
def test_geojson_figures_that_cannot_be_checked(written, tmp_path, capsys, forge):
    area, out, _ = written
    doc = json.loads((out / "routes.geojson").read_text())
    props = doc["features"][0]["properties"]
    if forge == "strings":
        props["dependability"] = "0.999"
        expected = "dependability missing or not numbers"
    elif forge == "too large":
        props["handovers"] = 10**400  # an int no float holds
        expected = "handovers missing or not numbers"
    else:
        del props["cells"], props["cell_towers"]
        expected = "cells, cell_towers missing or not numbers"
    path = write(tmp_path, "r.geojson", doc)
    code = main(["-q", "verify", str(area), str(path)])
    lines = capsys.readouterr().out.splitlines()
    assert code == 1 and lines == [f"{path}: not checkable: mission 'along-row-3': not checkable: {expected}; bvlos "
                                   "checks a route's reported dependabilities only when all are there (as bvlos "
                                   "route writes them)"]  # fmt: skip


# --- limits on what is read -----------------------------------------------------------------------------------


def test_not_regular_files_are_refused_before_reading(written, tmp_path, capsys):
    fifo = tmp_path / "pipe.plan"
    os.mkfifo(fifo)
    assert refused(written, fifo, capsys).endswith("pipe.plan: a named pipe; bvlos verify reads regular files only")
    assert refused(written, Path("/dev/zero"), capsys) == (
        "bvlos: error: /dev/zero: a device; bvlos verify reads regular files only"
    )
    assert refused(written, tmp_path, capsys).endswith(": a folder; bvlos verify reads regular files only")


def test_too_large_files_are_refused(written, tmp_path, capsys):
    big = tmp_path / "big.plan"
    with open(big, "wb") as f:
        f.truncate(flightfiles.MAX_FILE_BYTES + 1)  # sparse: nothing is written
    assert refused(written, big, capsys).endswith(
        "big.plan: larger than 67,108,864 bytes; bvlos verify reads plans and routes up to that size"
    )


def test_item_and_depth_limits(tmp_path, monkeypatch):
    doc = plan_doc([takeoff()] + [wp(85, 35, 20)] * 20)
    path = write(tmp_path, "x.plan", doc)
    monkeypatch.setattr(flightfiles, "MAX_ITEMS", 10)
    with pytest.raises(InputError, match=r"x\.plan: 21 mission items; bvlos reads at most 10$"):
        read_flight_file(path)
    monkeypatch.undo()
    deep = write(tmp_path, "deep.plan", "[" * 100_000 + "]" * 100_000)
    with pytest.raises(InputError, match=r"deep\.plan: JSON nested 100,000 deep; bvlos reads at most 32 levels$"):
        read_flight_file(deep)
    # brackets inside strings do not count
    assert flightfiles.json_depth('{"a": "[[[[[\\"[[[", "b": [[1]]}') == 3


# --- property: a jump, a loiter or a delay is checked as its hand-unrolled equivalent ----------------------------

CELLS = st.tuples(st.integers(1, 15), st.integers(1, 8))


@settings(max_examples=25, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(
    cells=st.lists(CELLS, min_size=2, max_size=4),
    alts=st.lists(st.sampled_from([15.0, 20.0, 30.0]), min_size=4, max_size=4),
    kind=st.sampled_from(["jump", "loiter", "delay"]),
    at=st.integers(0, 3),
    repeat=st.integers(0, 2),
    radius=st.sampled_from([0.0, 15.0, -40.0]),
)
def test_inserted_item_is_checked_as_its_unrolled_equivalent(written, tmp_path, cells, alts, kind, at, repeat, radius):
    waypoints = [wp(c * 10 + 5.0, r * 10 + 5.0, alts[i]) for i, (c, r) in enumerate(cells)]
    at = at % len(waypoints)
    head = [takeoff()]
    if kind == "jump":  # after the last waypoint, back to waypoint `at` (item at + 2), `repeat` times
        items = [*head, *waypoints, raw(177, at + 2, repeat, frame=2)]
        unrolled = [*head, *waypoints, *(waypoints[at:] * repeat)]
    elif kind == "delay":
        items = [*head, *waypoints[: at + 1], raw(93, 20, -1, -1, -1, frame=2), *waypoints[at + 1 :]]
        unrolled = [*head, *waypoints]
    else:
        loiter = json.loads(json.dumps(waypoints[at]))
        loiter["command"], loiter["params"][0], loiter["params"][2] = 19, 10, radius
        items = [*head, *waypoints[:at], loiter, *waypoints[at + 1 :]]
        c, r = cells[at]
        centre = (SMALL_X0 + c * 10 + 5.0, SMALL_Y1 - r * 10 - 5.0)
        ring = (
            []
            if radius == 0
            else [wp(x - SMALL_X0, SMALL_Y1 - y, alts[at]) for x, y, _ in circle(centre, radius, alts[at])]
        )
        unrolled = [*head, *waypoints[: at + 1], *ring, *([waypoints[at]] if ring else []), *waypoints[at + 1 :]]
    start = (cells[0][0] * 10 + 5.0, cells[0][1] * 10 + 5.0)
    got = check(written, write(tmp_path, "p.plan", plan_doc(items, home=start)))
    want = check(written, write(tmp_path, "u.plan", plan_doc(unrolled, home=start)))
    assert sorted({v.what for v in got}) == sorted({v.what for v in want})
    if kind != "loiter":  # the same points: the same violations, to the letter (the area has no endurance)
        assert [str(v) for v in got] == [str(v) for v in want]


def test_loiter_to_altitude_sweeps_every_altitude_between(written):
    """LOITER_TO_ALT from 20 m to 40 m, radius 30 m at (85, 35): flown to the centre at 20 m, then at every point of
    the circle both 20 m and 40 m (points at most 5 m apart), back to the centre at 40 m."""
    grid = written[2].grid
    (lon0, lat0), (lon1, lat1) = lonlat(35, 35), lonlat(85, 35)
    planned = PlannedMission("m", (lat0, lon0, 0.0), items_at(
        grid, (22, 3, 0, 0, 0, None, 0, 0, 20), (31, 3, 0, 30, 0, 0, lat1, lon1, 40),
    ))  # fmt: skip
    pts = line_from_plan(planned, grid, "plan").points - [SMALL_X0 + 85, SMALL_Y1 - 35, 0]
    assert np.allclose(pts[2], [0, 0, 20], atol=1e-6) and np.allclose(pts[-1], [0, 0, 40], atol=1e-6)
    ring = pts[3:-1]
    r = np.hypot(ring[:, 0], ring[:, 1])
    assert r.min() >= 30 and r.max() <= 30.05 and set(np.round(ring[:, 2], 9)) == {20.0, 40.0}
    flat = np.hypot(*np.diff(ring[:, :2], axis=0).T)
    assert flat.max() <= autopilot.SWEEP_SPACING_M
    vertical = flat < 1e-9  # at every point of the circle, up or down between the two altitudes
    assert vertical.sum() >= 2 * math.pi * 30 / autopilot.SWEEP_SPACING_M


def test_docs_list_every_accepted_command():
    text = (Path(__file__).parents[1] / "docs" / "cli.md").read_text()
    table = text[text.index("| command | what it means to the check |") :].split("\n\n")[0]
    for number in ACCEPTED:
        assert re.search(rf"(\| |, ){number}[ ,]", table), number
