"""Times along a flown line and the check of a line against timed no-fly zones at its own times (plan/flight.py
``times_along``, plan/timing.py, ``bvlos verify`` on routes with ``departure`` and ``time_s``).

The zone of the hand-made cases is the square x 100..200, y -50..50 (EPSG:32635, metres); the line flies along
y = 0 at 1 m/s from x = 0 (times = x), so it is inside from t = 100 to t = 200 s.
"""

from __future__ import annotations

import datetime as dt
import json
import math
from pathlib import Path

import geopandas as gpd
import numpy as np
import pytest
import shapely

from bvlos.cli import main
from bvlos.export.outputs import write_outputs
from bvlos.plan.flight import CRUISE, LANDING, TAKEOFF, FlownLine, times_along
from bvlos.plan.smoothing import LineCost
from bvlos.plan.timing import TimedZones, ZonePass, check_timed_zones, dense_times, merge_passes
from bvlos.plan.verify import build_volumes, verify_line
from bvlos.workflow.area_plan import plan_area
from bvlos.workflow.flight import check_flight, flight_volumes
from bvlos.workflow.verify import read_flown_lines, verification_context, verify_lines
from conftest import SMALL_X0, SMALL_Y1, TO_LONLAT, write_small_area
from test_terrain_planning import X0, Y0, plane
from test_terrain_planning import write_area as write_terrain_area

CRS = "EPSG:32635"
T0 = dt.datetime(2026, 12, 24, 10, 0, tzinfo=dt.UTC)


def _cost() -> LineCost:
    empty_i, empty_f = np.zeros(0, np.int64), np.zeros(0)
    return LineCost(
        weighted_cost=1.0, cost=1.0, dependability=math.exp(-1.0), ground_safeness=1.0, link_reliability=1.0,
        handover_success=1.0, handovers=0, length=1.0, cubes=np.zeros((0, 3), np.int64), lengths=empty_f,
        cube_leg=empty_i, towers=empty_i, split_points=np.zeros((0, 3)), split_legs=empty_i, piece_towers=empty_i,
    )  # fmt: skip


def flown(points: list[list[float]], kinds: list[int], ground: list[float] | None = None) -> FlownLine:
    p = np.array(points, dtype=float)
    return FlownLine(
        points=p, waypoint=np.ones(len(p), bool), leg_kind=np.array(kinds, np.int64),
        leg_tower=np.zeros(len(kinds), np.int64), home_altitude_m=0.0, landing_altitude_m=0.0, cost=_cost(),
        ground_amsl=None if ground is None else np.array(ground, float),
    )  # fmt: skip


# ------------------------------------------------------------------------------ times along a line
def test_times_of_take_off_cruise_and_landing():
    # up 30 m at 3 m/s (10 s), 50 m (40 east, 30 north) and 60 m east at 10 m/s (5 s, 6 s), down 30 m at 2 m/s (15 s)
    line = flown([[0, 0, 0], [0, 0, 30], [40, 30, 30], [100, 30, 30], [100, 30, 0]], [TAKEOFF, CRUISE, CRUISE, LANDING])
    times = line.times_s(10.0, 3.0, 2.0)
    np.testing.assert_allclose(times, [0, 10, 15, 21, 36])
    assert times[-1] == line.flight_time_s(10.0, 3.0, 2.0)
    free = times_along(line.points, line.leg_kind, 10.0, 3.0, 2.0)
    assert free.tolist() == times.tolist()


def test_times_over_terrain_are_the_amsl_legs():
    # 20 m above ground 100 m AMSL, then 20 m above ground 140 m: 30 m east and 40 m up in AMSL, 50 m at 10 m/s
    line = flown([[0, 0, 20], [30, 0, 20]], [CRUISE], ground=[100.0, 140.0])
    np.testing.assert_allclose(line.times_s(10.0, 3.0, 2.0), [0, 5])


def test_times_refuse_shapes_and_speeds():
    with pytest.raises(ValueError, match="leg kinds"):
        times_along(np.zeros((3, 3)), [CRUISE], 10.0, 3.0, 2.0)
    with pytest.raises(ValueError, match="speeds"):
        times_along(np.zeros((2, 3)), [CRUISE], 0.0, 3.0, 2.0)


# ------------------------------------------------------------------------------ the check, by hand
def square(**limits: float) -> gpd.GeoDataFrame:
    return gpd.GeoDataFrame({"name": ["fair"], **{k: [v] for k, v in limits.items()}},
                            geometry=[shapely.box(100, -50, 200, 50)], crs=CRS)  # fmt: skip


def timed(intervals: list[list[float]], zones: gpd.GeoDataFrame | None = None, departure=None) -> TimedZones:
    volumes = build_volumes(None, square() if zones is None else zones, crs=CRS)
    return TimedZones(volumes, (np.array(intervals, float).reshape(-1, 2),), departure)


ACROSS = np.array([[0.0, 0.0, 20.0], [300.0, 0.0, 20.0]])
ACROSS_T = np.array([0.0, 300.0])


def test_active_during_the_pass_is_a_violation():
    found, passes = check_timed_zones("m", ACROSS, ACROSS_T, timed([[150, 160]]), buffer_s=60.0)
    assert passes == []
    (v,) = found
    assert (v.what, v.leg, v.subject, v.how) == ("zone", 0, "zone 'fair'", "too close sideways")
    assert v.detail == (
        "enters zone 'fair' (ground to unlimited) at 20.0 m above ground, from 100.0 s to 200.0 s after departure, "
        "while it is active from 150.0 s to 160.0 s after departure, 60 s buffer"
    )
    # the same as verify_line's zone violation, but the detail
    (static,) = verify_line("m", ACROSS, timed([[150, 160]]).volumes)
    assert v.detail.startswith(static.detail) and (v.by_how_much, v.x, v.y) == (static.by_how_much, static.x, static.y)


def test_closed_the_buffer_before_is_a_pass_with_its_margins():
    # closed at 40 s, exactly 60 s before the drone enters at 100 s; opens again at 300 s, 100 s after it leaves
    found, (p,) = check_timed_zones("m", ACROSS, ACROSS_T, timed([[0, 40], [300, 400]]), buffer_s=60.0)
    assert found == []
    assert p == ZonePass("m", 0, "zone 'fair'", 100.0, 200.0, 300.0, 100.0, 40.0, 60.0)
    assert str(p) == ("mission 'm' leg 0: crosses zone 'fair' from 100.0 s to 200.0 s after departure while it is "
                      "inactive; it closed 60.0 s before; it opens 100.0 s after")  # fmt: skip
    # a second later, it is active within the buffer
    found, passes = check_timed_zones("m", ACROSS, ACROSS_T, timed([[0, 41]]), buffer_s=60.0)
    assert len(found) == 1 and passes == []


def test_opening_within_the_buffer_after_is_a_violation():
    found, _ = check_timed_zones("m", ACROSS, ACROSS_T, timed([[260, 400]]), buffer_s=60.0)
    assert len(found) == 1 and "active from 260.0 s to 400.0 s" in found[0].detail
    found, (p,) = check_timed_zones("m", ACROSS, ACROSS_T, timed([[261, 400]]), buffer_s=60.0)
    assert found == [] and (p.next_activation_s, p.margin_s, p.previous_end_s, p.previous_margin_s) == (
        261.0,
        61.0,
        None,
        None,
    )


def test_clock_times_with_the_departure():
    found, _ = check_timed_zones("m", ACROSS, ACROSS_T, timed([[150, 160]], departure=T0))
    assert found[0].detail.endswith(
        "from 100.0 s to 200.0 s after departure (2026-12-24T10:01:40+00:00 to 2026-12-24T10:03:20+00:00), while it "
        "is active from 2026-12-24T10:02:30+00:00 to 2026-12-24T10:02:40+00:00"
    )


def test_a_leg_climbing_through_the_lower_limit_is_inside_above_it():
    # altitude x / 2 along the leg: the 60 m floor is reached at x = 120, so inside from t = 120 s to 200 s
    climbing = np.array([[0.0, 0.0, 0.0], [300.0, 0.0, 150.0]])
    _, (p,) = check_timed_zones("m", climbing, ACROSS_T, timed([], square(lower_m=60.0)))
    assert (p.t_in_s, p.t_out_s) == pytest.approx((120.0, 200.0))
    # straight up at x = 150 from the ground to 100 m in 50 s: above the 60 m floor from 30 s
    up = np.array([[150.0, 0.0, 0.0], [150.0, 0.0, 100.0]])
    _, (p,) = check_timed_zones("m", up, np.array([0.0, 50.0]), timed([], square(lower_m=60.0)))
    assert (p.t_in_s, p.t_out_s) == pytest.approx((30.0, 50.0))
    # under a 20..40 m zone: never inside
    low = np.array([[0.0, 0.0, 10.0], [300.0, 0.0, 10.0]])
    assert check_timed_zones("m", low, ACROSS_T, timed([[0, 1000]], square(lower_m=20.0, upper_m=40.0))) == ([], [])


def test_the_zone_buffer_widens_the_time_inside():
    zones = square()
    volumes = build_volumes(None, zones, crs=CRS, zone_buffer_m=10.0)
    _, (p,) = check_timed_zones("m", ACROSS, ACROSS_T, TimedZones(volumes, (np.zeros((0, 2)),)))
    assert (p.t_in_s, p.t_out_s) == pytest.approx((90.0, 210.0), abs=0.01)  # the circumscribed buffer: 3 mm more


def test_intervals_follow_the_rows_build_volumes_keeps():
    shapes = [shapely.box(0, -50, 50, 50), shapely.box(100, -50, 200, 50)]
    zones = gpd.GeoDataFrame({"name": ["off", "fair"], "blocks": [False, True]}, geometry=shapes, crs=CRS)
    volumes = build_volumes(None, zones, crs=CRS)
    t = TimedZones.of_rows(volumes, [np.array([[0, 1000.0]]), np.array([[150, 160.0]])])
    (v,), _ = check_timed_zones("m", ACROSS, ACROSS_T, t)
    assert "active from 150.0 s to 160.0 s" in v.detail
    with pytest.raises(ValueError, match="one per zone"):
        TimedZones(volumes, ())


def test_bad_times_are_refused():
    with pytest.raises(ValueError, match="times_s"):
        check_timed_zones("m", ACROSS, [300.0, 0.0], timed([]))
    with pytest.raises(ValueError, match="buffer_s"):
        check_timed_zones("m", ACROSS, ACROSS_T, timed([]), buffer_s=-1.0)


def test_a_cut_line_gets_its_legs_times_and_one_pass_per_leg():
    points = np.array([[0.0, 0.0, 20.0], [300.0, 0.0, 20.0]])
    dense = np.array([[0.0, 0.0, 20.0], [150.0, 0.0, 21.0], [300.0, 0.0, 20.0]])
    t = dense_times(points, [0.0, 300.0], dense, [0, 0])
    np.testing.assert_allclose(t, [0, 150, 300])
    _, passes = check_timed_zones("m", dense, t, timed([[400, 500]]))
    assert [(p.leg, p.t_in_s, p.t_out_s) for p in passes] == [(0, 100.0, 150.0), (1, 150.0, 200.0)]
    (p,) = merge_passes(passes, [0, 0])
    assert (p.leg, p.t_in_s, p.t_out_s, p.next_activation_s, p.margin_s) == (0, 100.0, 200.0, 400.0, 200.0)


# ------------------------------------------------------------------------------ bvlos verify with times
FLIGHT = '[flight]\npreset = "operational"\nmin_altitude_m = 20\nzone_buffer_m = 0\n'
MISSION = ("along-row-3", (3, 3, 20.0), (13, 3, 20.0))


def lonlat(east: float, south: float) -> list[float]:
    lon, lat = TO_LONLAT.transform(SMALL_X0 + east, SMALL_Y1 - south)
    return [float(lon), float(lat)]


@pytest.fixture(scope="module")
def planned(tmp_path_factory):
    """The small area's route along row 3 (x 35 → 135 m east at 20 m, split at 60 and 110 m east), and its zone file
    with a timed zone added across the route: 75..95 m east, 20..50 m south, from the ground, unlimited."""
    folder = tmp_path_factory.mktemp("timed")
    area = write_small_area(folder / "src", [MISSION], FLIGHT)
    plan = plan_area(area)
    assert [r.status for r in plan.results] == ["ok"]
    write_outputs(plan, folder / "out")
    doc = json.loads((folder / "out" / "routes.geojson").read_text())
    props = doc["features"][0]["properties"]
    assert props["leg_kinds"] == ["takeoff", "cruise", "cruise", "cruise", "landing"]
    return area, doc


def with_zone(area: Path, schedule: dict[str, str] | None) -> None:
    path = area.parent / "nofly.geojson"
    doc = json.loads(path.read_text())
    doc["features"] = doc["features"][:1]
    ring = [lonlat(e, s) for e, s in [(75, 20), (95, 20), (95, 50), (75, 50), (75, 20)]]
    props = {"name": "fair", **(schedule or {})}
    doc["features"].append({"type": "Feature", "properties": props, "geometry": {"type": "Polygon",
                            "coordinates": [ring]}})  # fmt: skip
    path.write_text(json.dumps(doc))


# time_s by hand: leg 2 (60 → 110 m east) from 20 s to 70 s, 1 s a metre: inside 75..95 m east from 35 s to 55 s
TIMES = [0.0, 10.0, 20.0, 70.0, 80.0, 90.0]


def routes(tmp_path: Path, doc: dict, departure: str | None, times: list[float] | None = TIMES) -> Path:
    doc = json.loads(json.dumps(doc))
    props = doc["features"][0]["properties"]
    if departure is not None:
        props["departure"] = departure
    if times is not None:
        props["time_s"] = times
    path = tmp_path / "routes.geojson"
    path.write_text(json.dumps(doc))
    return path


@pytest.mark.parametrize(
    ("start", "end", "passed"),
    [
        ("2026-12-24T10:00:40Z", "2026-12-24T10:00:50Z", False),  # active while the drone is inside
        ("2026-12-24T09:00:00Z", "2026-12-24T09:58:00Z", True),  # closed 155 s before it enters (buffer 60 s)
        ("2026-12-24T10:01:50Z", "2026-12-24T11:00:00Z", False),  # opens 55 s after it leaves: within the buffer
    ],
)
def test_verify_checks_the_timed_zone_at_the_routes_times(planned, tmp_path, capsys, start, end, passed):
    area, doc = planned
    with_zone(area, {"start": start, "end": end})
    path = routes(tmp_path, doc, "2026-12-24T12:00:00+02:00")
    status = main(["-q", "verify", str(area), str(path)])
    lines = capsys.readouterr().out.splitlines()
    out = [line for line in lines if line.startswith(f"{path}: zone")]
    assert status == (0 if passed else 1), lines  # timed zones are not in the layers: nothing else fails
    if passed:
        assert lines[-1] == f"{path}: 1 line(s), all hold"
        (line,) = out
        assert line == (f"{path}: zone pass: mission 'along-row-3' leg 2: crosses zone 'fair' from 35.0 s to 55.0 s "
                        "after departure (2026-12-24T12:00:35+02:00 to 2026-12-24T12:00:55+02:00) while it is "
                        "inactive; it closed 155.0 s before (at 2026-12-24T11:58:00+02:00)")  # fmt: skip
    else:
        (line,) = out
        assert line.startswith(
            f"{path}: zone: mission 'along-row-3' leg 2: enters zone 'fair' (ground to unlimited) "
            "at 20.0 m above ground, from 35.0 s to 55.0 s after departure"
        ), line
        assert "60 s buffer" in line


def test_passes_come_with_their_margins(planned, tmp_path):
    area, doc = planned
    with_zone(area, {"start": "2026-12-24T10:02:00Z", "end": "2026-12-24T10:10:00Z"})
    context = verification_context(area)
    path = routes(tmp_path, doc, "2026-12-24T10:00:00Z")
    passes: list[ZonePass] = []
    found = verify_lines(context, read_flown_lines(path, context.grid, context.area.drone), passes)
    assert [v for v in found if v.what == "zone"] == []
    (p,) = passes
    assert (p.leg, p.subject, p.previous_end_s) == (2, "zone 'fair'", None)
    assert (p.t_in_s, p.t_out_s, p.next_activation_s, p.margin_s) == pytest.approx((35, 55, 120, 65), abs=0.02)


def test_without_a_departure_the_timed_zone_is_always_active(planned, tmp_path, capsys, caplog):
    area, doc = planned
    with_zone(area, {"start": "2026-12-24T09:00:00Z", "end": "2026-12-24T09:58:00Z"})
    path = routes(tmp_path, doc, None, None)
    assert main(["verify", str(area), str(path)]) == 1
    captured = capsys.readouterr()
    (line,) = [line for line in captured.out.splitlines() if line.startswith(f"{path}: zone")]
    assert line.startswith(f"{path}: zone: mission 'along-row-3' leg 2: enters zone 'fair' (ground to unlimited) at "
                           "20.0 m above ground, ")  # fmt: skip
    assert "after departure" not in line
    notices = [n for n in caplog.messages if "departure" in n]
    assert notices == [f"{path}: mission 'along-row-3' without a departure (and time_s): the area's 1 timed "
                       "zone(s) checked as always active"]  # fmt: skip


def test_a_departure_without_time_s_is_timed_at_the_drones_speeds(planned, tmp_path):
    # up 20 m at 3 m/s, then 12 m/s: 75 m east is 40 m along, at 20/3 + 40/12 = 10 s; 95 m east at 11.67 s
    area, doc = planned
    with_zone(area, {"start": "2026-12-24T10:00:00Z", "end": "2026-12-24T10:00:09Z"})
    context = verification_context(area)
    passes: list[ZonePass] = []
    path = routes(tmp_path, doc, "2026-12-24T10:00:00Z", None)
    lines = read_flown_lines(path, context.grid, context.area.drone)
    assert lines[0].times_s is not None and lines[0].times_s[-1] == pytest.approx(25.0, abs=0.01)
    (v,) = [v for v in verify_lines(context, lines, passes) if v.what == "zone"]  # closed 1 s before: in the buffer
    assert v.what == "zone" and "from 10.0 s to 11.7 s after departure" in v.detail and passes == []


@pytest.mark.parametrize(
    ("departure", "times", "message"),
    [
        (None, TIMES, "time_s without a departure; add departure (RFC 3339"),
        ("2026-12-24T10:00:00", TIMES, "departure: 2026-12-24T10:00:00 has no offset from UTC"),
        ("2026-12-24T10:00:00Z", [0.0, 10.0, 5.0, 70.0, 80.0, 90.0], "time_s goes back from position 1 to 2"),
        ("2026-12-24T10:00:00Z", [0.0, 10.0], "time_s must be 6 numbers, one per position"),
    ],
)
def test_bad_times_in_a_route_file_are_one_error_line(planned, tmp_path, capsys, departure, times, message):
    area, doc = planned
    path = routes(tmp_path, doc, departure, times)
    assert main(["verify", str(area), str(path)]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and err[0].startswith("bvlos: error: ") and message in err[0], err
    assert f"{path}: feature 0 (mission 'along-row-3')" in err[0]


# ------------------------------------------------------------------------------ over terrain: the line cut
def test_over_terrain_the_cut_line_keeps_the_legs_times(tmp_path):
    plan = plan_area(write_terrain_area(tmp_path, plane, [("up", (25, 100), (375, 100))]))
    (result,) = plan.results
    line = result.flown
    assert line.ground_amsl is not None
    x = line.points[:, 0] - X0
    i = int(np.flatnonzero(x == 150.0)[0])  # the route runs east along y = 75 with points at 150, 200 and 250 m
    assert x[i + 1] == 200.0 and x[i + 2] == 250.0 and (line.points[i : i + 3, 1] == Y0 + 75).all()
    d = plan.area.drone
    times = line.times_s(d.cruise_speed_mps, d.climb_speed_mps, d.descent_speed_mps)
    # a zone from 160 to 230 m east: leg i inside from a fifth of it on, leg i + 1 up to three fifths of it
    t_in = times[i] + 0.2 * (times[i + 1] - times[i])
    t_out = times[i + 1] + 0.6 * (times[i + 2] - times[i + 1])
    zone = gpd.GeoDataFrame({"name": ["fair"]}, geometry=[shapely.box(X0 + 160, Y0, X0 + 230, Y0 + 200)], crs=CRS)
    volumes = flight_volumes(plan.area, plan.inputs, plan.layers)
    args = (plan.area, plan.layers, plan.cube_towers, volumes, "up", line, [None, None], times[-1] / 60)
    passes: list[ZonePass] = []
    idle = TimedZones(build_volumes(None, zone, crs=CRS), (np.array([[t_out + 61, 1e4]]),))
    found = check_flight(*args, times_s=times, timed=idle, time_buffer_s=60.0, passes=passes)
    assert [v for v in found if v.what == "zone"] == []
    assert [(p.leg, p.subject) for p in passes] == [(i, "zone 'fair'"), (i + 1, "zone 'fair'")]
    assert passes[0].t_in_s == pytest.approx(t_in, abs=1e-6) and passes[0].t_out_s == pytest.approx(times[i + 1])
    assert passes[1].t_out_s == pytest.approx(t_out, abs=1e-6)
    assert passes[1].margin_s == pytest.approx(61.0, abs=1e-6)
    busy = TimedZones(build_volumes(None, zone, crs=CRS), (np.array([[t_out + 59, 1e4]]),))
    found = check_flight(*args, times_s=times, timed=busy, time_buffer_s=60.0)
    assert {v.leg for v in found if v.what == "zone"} == {i + 1}
