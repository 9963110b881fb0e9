"""Operational intents (bvlos.plan.intent, bvlos.export.intents) and their check by ``bvlos verify``.

The routes are in UTM 35N metres relative to (X0, Y0) (Helsinki); every expected value is worked out by hand.
"""

from __future__ import annotations

import datetime as dt
import json
import logging
import math
from dataclasses import replace

import numpy as np
import pytest
from hypothesis import example, given, settings
from hypothesis import strategies as st
from implicitdict import ImplicitDict
from pyproj import CRS
from uas_standards.astm.f3548.v21 import api

from bvlos.cli import main
from bvlos.errors import InputError
from bvlos.export.intents import intent_document, read_intent, write_intents
from bvlos.export.outputs import write_outputs
from bvlos.grid import Grid
from bvlos.plan.intent import (
    EDGE_MARGIN_M,
    NO_DEPARTURE,
    NO_TERRAIN,
    Intent,
    build_intent,
    contains,
    intersections,
    mission_intent,
)
from bvlos.workflow.area_plan import plan_area
from conftest import OK_MISSION, write_small_area

X0, Y0 = 385000.0, 6672000.0
GRID = Grid(CRS.from_epsg(32635), (X0 - 5000, Y0 - 5000, X0 + 5000, Y0 + 5000), 10.0, 10)
T0 = dt.datetime(2026, 12, 24, 10, 0, tzinfo=dt.UTC)


def intent_of(xy, h, t, departure=T0, **kw) -> Intent:  # noqa: ANN001
    kw.setdefault("lateral_m", 10.0)
    kw.setdefault("vertical_m", 5.0)
    return build_intent(np.asarray(xy, dtype=float) + [X0, Y0], h, t, departure, GRID, mission="m", **kw)


def samples(xy, h, t, per_leg: int = 20):  # noqa: ANN001, ANN201
    """Points along every leg, ends included (exactly the given points: ``a + 1.0 * (b - a)`` can miss ``b`` in the
    last place), heights and times linear; in lon/lat, with POSIX times."""
    xy, h, t = np.asarray(xy, float) + [X0, Y0], np.asarray(h, float), np.asarray(t, float)
    f = np.linspace(0, 1, per_leg + 1)[:-1]

    def along(v: np.ndarray) -> np.ndarray:
        return np.concatenate([p for i in range(len(v) - 1) for p in (v[i] + np.multiply.outer(f, v[i + 1] - v[i]),
                                                                      v[i + 1 : i + 2])])  # fmt: skip

    px, ph, pt = along(xy), along(h), along(t)
    lon, lat = GRID.to_lonlat(px[:, 0], px[:, 1])
    return lon, lat, ph, T0.timestamp() + pt


# --- containment ---------------------------------------------------------------------------------


@st.composite
def routes(draw: st.DrawFn) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Up to 30 points, steps up to 400 m each way, heights 20..200 m, 0..120 s a leg; maybe vertical ends."""
    k = draw(st.integers(2, 30))
    steps = draw(st.lists(st.tuples(st.floats(-400, 400), st.floats(-400, 400)), min_size=k - 1, max_size=k - 1))
    xy = np.vstack([[0.0, 0.0], np.cumsum(np.asarray(steps), axis=0)])
    h = np.asarray(draw(st.lists(st.floats(20, 200), min_size=k, max_size=k)))
    dts = np.asarray(draw(st.lists(st.floats(0, 120), min_size=k - 1, max_size=k - 1)))
    t = np.concatenate([[0.0], np.cumsum(dts)])
    if draw(st.booleans()):  # a vertical take-off from the ground and a landing
        xy, h = np.vstack([xy[:1], xy, xy[-1:]]), np.concatenate([[0.0], h, [0.0]])
        t = np.concatenate([[-10.0], t, [t[-1] + draw(st.floats(0, 30))]])
    return xy, h, t


@settings(max_examples=40, deadline=None)
@given(routes(), st.floats(0, 50), st.floats(0, 20), st.sampled_from([0.0, 30.0]))
@example(  # found by hypothesis: (1, 500) at 20.4 m, the lowest of its volume, 5 m below it was outside (by 1e-14 m)
    route=(np.array([[0, 0], [0, 100], [1, 500], [1, 501], [1, 600], [1, 600], [1, 600]], dtype=float),
           np.array([20, 85, 20.4, 21, 20, 20, 20], dtype=float), np.zeros(7)),
    lateral=0.0, vertical=5.0, buffer=0.0,
)  # fmt: skip
@example(  # the leg's end sampled as given: 84.4 + 1.0 * (20.1 - 84.4) is 20.099999999999994, below the 20.1 m bound
    route=(np.array([[0.0, 0.0], [0.0, 100.0]]), np.array([84.4, 20.1]), np.array([0.0, 10.0])),
    lateral=0.0, vertical=0.0, buffer=0.0,
)  # fmt: skip
def test_every_point_of_the_flight_at_its_time_is_inside(route, lateral, vertical, buffer):
    xy, h, t = route
    intent = intent_of(xy, h, t, lateral_m=lateral, vertical_m=vertical, time_buffer_s=buffer)
    assert intent.fileable and intent.reason is None
    lon, lat, ph, pt = samples(xy, h, t)
    assert contains(intent, lon, lat, ph, pt).all()
    # and so is every point lateral_m from them, vertical_m above or below, time_buffer_s before or after
    rng = np.random.default_rng(len(lon))
    angle, sign = rng.uniform(0, 2 * np.pi, len(lon)), rng.choice([-1.0, 1.0], (2, len(lon)))
    x, y = GRID.from_lonlat(lon, lat)
    lon2, lat2 = GRID.to_lonlat(x + lateral * np.cos(angle), y + lateral * np.sin(angle))
    assert contains(intent, lon2, lat2, ph + sign[0] * vertical, pt + sign[1] * buffer).all()
    # the same points an hour later, or 1 m above the top margin, are outside
    assert not contains(intent, lon, lat, ph, pt + 3600 + buffer + 600).any()
    assert not contains(intent, lon, lat, np.full(len(ph), h.max() + vertical + 1.0), None).any()
    assert intent.vertices <= 10000
    # ... and so are they after a round trip through the ASTM types
    doc = json.loads(json.dumps(intent_document(intent)))
    details = ImplicitDict.parse({k: v for k, v in doc.items() if k != "bvlos"}, api.OperationalIntentDetails)
    assert len(details.volumes) == len(intent.volumes)


def test_a_straight_leg_by_hand():
    # 0 → 1200 m east in 120 s at 50 m: cut into 3 pieces of 400 m (≤ 500 m), 40 s each (≤ 60 s): 3 volumes
    intent = intent_of([[0, 0], [1200, 0]], [50, 50], [0, 120])
    assert [v.start for v in intent.volumes] == [T0 + dt.timedelta(seconds=s) for s in (-30, 10, 50)]
    assert [v.end for v in intent.volumes] == [T0 + dt.timedelta(seconds=s) for s in (70, 110, 150)]
    assert {(v.lower_w84_m, v.upper_w84_m) for v in intent.volumes} == {(45.0, 55.0)}
    # the lateral half-width: 10 m + the edge margin inside, 1 m beyond it outside
    lon, lat = GRID.to_lonlat(np.array([X0 + 600] * 2), np.array([Y0 + 10 + EDGE_MARGIN_M - 0.01, Y0 + 12.0]))
    at = [(T0 + dt.timedelta(seconds=60)).timestamp()] * 2
    assert contains(intent, lon, lat, [50, 50], at).tolist() == [True, False]


def test_a_given_point_is_in_its_volume_at_exactly_its_height():
    # 85 m -> 20.4 m -> 21 m: one volume (401 m, 41 s). 85 + 1.0 * (20.4 - 85) is 20.400000000000006 in floating
    # point: the lowest height is the given 20.4 m, 5 m below it 15.399999999999999, rounded outward to 15.39 m
    intent = intent_of([[0, 0], [0, 400], [0, 401]], [85, 20.4, 21], [0, 40, 41])
    assert [(v.lower_w84_m, v.upper_w84_m) for v in intent.volumes] == [(15.39, 90.0)]
    lon, lat = GRID.to_lonlat(np.array([X0]), np.array([Y0 + 400]))
    assert contains(intent, lon, lat, [20.4 - 5.0], [T0.timestamp() + 40]).tolist() == [True]


def test_the_vertex_limit_holds_on_2000_legs():
    rng = np.random.default_rng(1)
    steps = rng.uniform(-100, 100, size=(2000, 2))
    xy = np.vstack([[0, 0], np.cumsum(steps, axis=0)])
    h, t = rng.uniform(30, 120, 2001), np.arange(2001) * 8.0
    intent = intent_of(xy, h, t, max_vertices=10000)
    assert intent.vertices <= 10000
    lon, lat, ph, pt = samples(xy, h, t, per_leg=4)
    assert contains(intent, lon, lat, ph, pt).all()
    # a tiny budget still holds (the rectangles of the doubled segments), still containing the flight
    small = intent_of(xy, h, t, max_vertices=400)
    assert small.vertices <= 400
    assert contains(small, lon, lat, ph, pt).all()


def test_not_fileable_without_a_departure_or_over_flat_ground():
    no_time = intent_of([[0, 0], [100, 0]], [20, 20], [0, 10], departure=None)
    assert (no_time.fileable, no_time.reason) == (False, NO_DEPARTURE)
    assert {(v.start, v.end) for v in no_time.volumes} == {(None, None)}
    lon, lat = GRID.to_lonlat(np.array([X0 + 50]), np.array([Y0]))
    assert contains(no_time, lon, lat, [20], [1e9]).tolist() == [True]  # at any time
    flat = intent_of([[0, 0], [100, 0]], [20, 20], [0, 10], ellipsoidal=False)
    assert (flat.fileable, flat.reason) == (False, NO_TERRAIN)
    doc = intent_document(flat)
    assert doc["bvlos"] == {"mission": "m", "fileable": False, "reason": NO_TERRAIN}


# --- intersections ---------------------------------------------------------------------------------


def test_crossing_routes_intersect_at_the_same_time_only():
    # 400 m in 40 s: one segment each (≤ 500 m, ≤ 60 s)
    a = intent_of([[-200, 0], [200, 0]], [50, 50], [0, 40])  # east along y = 0
    b = intent_of([[0, -200], [0, 200]], [50, 50], [0, 40])  # north along x = 0, same time
    assert (len(a.volumes), len(b.volumes)) == (1, 1)
    assert intersections(a, b) == [(0, 0, T0 - dt.timedelta(seconds=30), T0 + dt.timedelta(seconds=70))]
    later = intent_of([[0, -200], [0, 200]], [50, 50], [0, 40], departure=T0 + dt.timedelta(minutes=2))
    assert intersections(a, later) == []  # 10:02 - 30 s = 10:01:30 after 10:01:10
    touching = intent_of([[0, -200], [0, 200]], [50, 50], [0, 40], departure=T0 + dt.timedelta(seconds=100))
    assert intersections(a, touching) == [(0, 0, T0 + dt.timedelta(seconds=70), T0 + dt.timedelta(seconds=70))]
    above = intent_of([[0, -200], [0, 200]], [61, 61], [0, 40])  # 56..66 m over 45..55 m
    assert intersections(a, above) == []
    parallel = intent_of([[-200, 22], [200, 22]], [50, 50], [0, 40])  # 22 m north: 2 x 10.5 m (+ rounding) apart
    assert intersections(a, parallel) == []
    no_time = intent_of([[0, -200], [0, 200]], [50, 50], [0, 40], departure=None)
    assert intersections(a, no_time) == [(0, 0, T0 - dt.timedelta(seconds=30), T0 + dt.timedelta(seconds=70))]


@settings(max_examples=20, deadline=None)
@given(routes(), routes(), st.integers(-300, 300))
def test_intersections_are_every_pair_that_meets_in_4d(ra, rb, shift_s):
    a = intent_of(*ra)
    b = intent_of(*rb, departure=T0 + dt.timedelta(seconds=shift_s))
    brute = []
    for i, u in enumerate(a.volumes):
        for j, v in enumerate(b.volumes):
            start, end = max(u.start, v.start), min(u.end, v.end)
            overlap = u.lower_w84_m <= v.upper_w84_m and v.lower_w84_m <= u.upper_w84_m and start <= end
            if overlap and u.polygon.intersects(v.polygon):
                brute.append((i, j, start, end))
    assert intersections(a, b) == brute
    assert sorted((j, i, s, e) for i, j, s, e in brute) == intersections(b, a)


# --- files ---------------------------------------------------------------------------------


def test_the_file_parses_back_into_the_astm_types_with_equal_volumes(tmp_path):
    intent = intent_of([[0, 0], [700, 300], [900, -100]], [40, 80, 60], [0, 50, 95])
    doc = intent_document(intent)
    assert doc["priority"] == 0 and doc["off_nominal_volumes"] == []
    v0 = doc["volumes"][0]
    assert v0["volume"]["altitude_lower"] == {"value": 35.0, "reference": "W84", "units": "M"}
    assert v0["time_start"] == {"value": "2026-12-24T09:59:30Z", "format": "RFC3339"}
    path = tmp_path / "m.json"
    path.write_text(json.dumps(doc))
    back = read_intent(path)
    assert (back.mission, back.fileable, back.reason) == ("m", True, None)
    assert len(back.volumes) == len(intent.volumes)
    for u, v in zip(back.volumes, intent.volumes, strict=True):
        assert (u.lower_w84_m, u.upper_w84_m, u.start, u.end) == (v.lower_w84_m, v.upper_w84_m, v.start, v.end)
        assert u.polygon.equals_exact(v.polygon, 0.0)


@pytest.mark.parametrize(
    ("text", "message"),
    [
        ("{", "cannot read the intent file"),
        ('{"volumes": 3}', "not an operational intent"),
        ('{"volumes": [{"volume": {"outline_circle": {}}}]}', "no outline_polygon"),
        ('{"volumes": [{"volume": {"outline_polygon": {"vertices": [{"lat": 1, "lng": 2}]}}}]}', "≥ 3 vertices"),
    ],
)
def test_a_bad_intent_file_is_one_error_line(tmp_path, text, message):
    path = tmp_path / "bad.json"
    path.write_text(text)
    with pytest.raises(InputError) as err:
        read_intent(path)
    assert message in str(err.value) and str(path) in str(err.value) and "\n" not in str(err.value)


@pytest.mark.parametrize(
    ("where", "key", "value", "message"),
    [
        ("volume.altitude_lower", "reference", "SFC", "'SFC' is not a valid AltitudeReference"),
        ("volume.altitude_upper", "units", "FT", "'FT' is not a valid AltitudeUnits"),
        ("volume.altitude_upper", "value", 0.0, "volumes[0]: altitude_upper 0.0 below altitude_lower 15.0"),
        ("volume.altitude_lower", "value", math.inf, "volumes[0] altitude_lower: inf is not a number"),
        ("time_start", "value", "2026-12-24T10:00:00", "time '2026-12-24T10:00:00' has no offset (write it with Z)"),
        ("time_end", "value", "2026-12-24T09:00:00Z", "time_start and time_end must both be there, the end not before"),
        ("volume.outline_polygon.vertices", 0, {"lat": 91.0, "lng": 24.0}, "lat in [-90, 90], lng in [-180, 180]"),
        ("volume.outline_polygon.vertices", 0, "x", "Expected to find dictionary data to populate LatLngPoint"),
    ],
)
def test_a_bad_volume_is_one_error_line(tmp_path, where, key, value, message):
    doc = intent_document(intent_of([[0, 0], [100, 0]], [20, 20], [0, 10]))
    node = doc["volumes"][0]
    for part in where.split("."):
        node = node[part]
    node[key] = value
    path = tmp_path / "m.json"
    path.write_text(json.dumps(doc))  # inf as Infinity, which Python's json reads back
    with pytest.raises(InputError) as err:
        read_intent(path)
    text = str(err.value)
    assert text.startswith(f"{path}: not a valid ASTM F3548 OperationalIntentDetails: ") and "\n" not in text
    assert message in text


# --- verify ---------------------------------------------------------------------------------


@pytest.fixture(scope="module")
def written(tmp_path_factory):
    """The small area's route along row 3, planned for 10:00 UTC, its outputs and intent (5 m sideways, 3 m up)."""
    folder = tmp_path_factory.mktemp("intents")
    area = write_small_area(folder / "src", [OK_MISSION])
    plan = plan_area(area, at=T0)
    (result,) = plan.results
    assert result.status == "ok" and result.departure == T0
    out = folder / "out"
    write_outputs(plan, out)
    intent = mission_intent(result, plan.area.grid, lateral_m=5.0, vertical_m=3.0)
    assert intent is not None
    assert (intent.fileable, intent.reason) == (False, NO_TERRAIN)  # the small area has no [terrain]
    (path,) = write_intents(out, [(result, intent)])
    assert path == out / "intents" / f"{OK_MISSION[0]}.json"
    return area, out


def test_verify_finds_the_intent_beside_the_routes_and_it_holds(written, capsys, caplog):
    area, out = written
    with caplog.at_level(logging.INFO, logger="bvlos"):
        assert main(["verify", str(area), str(out / "routes.geojson")]) == 0
    assert capsys.readouterr().out.splitlines() == [f"{out / 'routes.geojson'}: 1 line(s), all hold"]
    notice = f"{out / 'intents' / 'along-row-3.json'}: not fileable: {NO_TERRAIN}"  # a notice: the line holds
    assert notice in [r.getMessage() for r in caplog.records]


def test_a_moved_line_leaves_its_intent(written, tmp_path, capsys):
    area, out = written
    doc = json.loads((out / "routes.geojson").read_text())
    coords = doc["features"][0]["geometry"]["coordinates"]
    coords[2][1] += 20 / 111_000  # 20 m north, beyond the 5.5 m
    moved = tmp_path / "routes.geojson"
    moved.write_text(json.dumps(doc))
    given_intent = out / "intents" / "along-row-3.json"
    assert main(["-q", "verify", str(area), str(moved), str(given_intent)]) == 1
    found = [s for s in capsys.readouterr().out.splitlines() if f"{moved}: intent: " in s]
    assert found and all("leaves its intent" in s for s in found), found
    assert found[0].startswith(f"{moved}: intent: mission 'along-row-3' leg 1: leaves its intent {given_intent} at ")


def test_an_intersecting_intent_of_the_folder_is_a_conflict(written, tmp_path, capsys):
    area, out = written
    folder = tmp_path / "out"
    (folder / "intents").mkdir(parents=True)
    for name in ("routes.geojson",):
        (folder / name).write_bytes((out / name).read_bytes())
    doc = json.loads((out / "intents" / "along-row-3.json").read_text())
    (folder / "intents" / "along-row-3.json").write_text(json.dumps(doc))
    doc["bvlos"]["mission"] = "other"
    (folder / "intents" / "other.json").write_text(json.dumps(doc))
    assert main(["-q", "verify", str(area), str(folder / "routes.geojson")]) == 1
    (line,) = [s for s in capsys.readouterr().out.splitlines() if ": intent conflict: " in s]
    # one volume (≤ 500 m, ≤ 60 s): from the added take-off, 20 m / 3 m/s = 6.67 s before the departure, - 30 s,
    # floored: 09:59:23; to the added landing, 11.09 s + 20 m / 2 m/s + the take-off's 6.67 s (the plan's clock) +
    # 30 s = 57.8 s, ceiled: 10:00:58; 95 s = 1.6 min
    assert line == (f"{folder / 'routes.geojson'}: intent conflict: mission 'along-row-3': its intent intersects the "
                    f"intent of mission 'other' ({folder / 'intents' / 'other.json'}) from 2026-12-24T09:59:23Z to "
                    "2026-12-24T10:00:58Z: 1 volume pair(s), the first its volume 0 with volume 0, 1.6 min "
                    "overlapping")  # fmt: skip


def test_a_bad_intent_given_to_verify_is_exit_2(written, tmp_path, capsys):
    area, out = written
    bad = tmp_path / "bad.json"
    bad.write_text('{"volumes": [{"volume": {}}]}')
    assert main(["verify", str(area), str(out / "routes.geojson"), str(bad)]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and str(bad) in err[0]


def test_the_plans_added_take_off_and_landing_are_in_the_intent_without_a_time_buffer(tmp_path, capsys):
    """The paper preset's plan climbs from the ground before the flown line and its clock starts there: with no time
    buffer the intent still holds the plan (and the route), and without the added legs it would not."""
    area = write_small_area(tmp_path / "src", [OK_MISSION])
    plan = plan_area(area, at=T0)
    (result,) = plan.results
    assert result.uploaded is not None  # the paper preset adds the take-off and the landing
    out = tmp_path / "out"
    write_outputs(plan, out)
    intent = mission_intent(result, plan.area.grid, lateral_m=5.0, vertical_m=3.0, time_buffer_s=0.0)
    assert intent is not None
    assert min(v.lower_w84_m for v in intent.volumes) == -3.0  # from the ground (0 m) - 3 m
    write_intents(out, [(result, intent)])
    plan_file = out / "plans" / f"{OK_MISSION[0]}.plan"
    assert main(["-q", "verify", str(area), str(plan_file), str(out / "routes.geojson")]) == 0
    assert capsys.readouterr().out.splitlines()[-2:] == [f"{plan_file}: 1 line(s), all hold",
                                                         f"{out / 'routes.geojson'}: 1 line(s), all hold"]  # fmt: skip
    bare = replace(result, uploaded=None)  # the flown line alone: the plan's take-off column is outside
    write_intents(out, [(bare, mission_intent(bare, plan.area.grid, lateral_m=5.0, vertical_m=3.0))])
    assert main(["-q", "verify", str(area), str(plan_file)]) == 1
    found = [s for s in capsys.readouterr().out.splitlines() if ": intent: " in s]
    assert [s.split(": ")[2].split(" leg ")[1].split(":")[0] for s in found] == ["0", "11"]  # take-off, landing


@pytest.mark.realdata
def test_over_terrain_the_intent_is_fileable_and_holds(tmp_path, real_data, capsys):
    """Over the tilted plane of tests/test_terrain_planning.py (EGM96 DEM), the intent's heights are above the
    ellipsoid: fileable, and the plan and the route at their times lie in it."""
    from test_terrain_planning import plane, write_area

    area = write_area(tmp_path / "src", plane, [("up", (25, 100), (375, 100))])
    area.write_text(area.read_text().replace("[terrain]\n", f'[terrain]\ngeoid_grids = "{real_data / "geoid"}"\n'))
    plan = plan_area(area, at=T0)
    (result,) = plan.results
    assert result.status == "ok"
    out = tmp_path / "out"
    write_outputs(plan, out)
    intent = mission_intent(result, plan.area.grid, lateral_m=5.0, vertical_m=3.0, time_buffer_s=0.0)
    assert intent is not None and (intent.fileable, intent.reason) == (True, None)
    line = result.flown
    assert line is not None and line.amsl is not None
    # the undulation in Helsinki is about 17-18 m: the W84 heights are above the AMSL ones by that much
    assert min(v.lower_w84_m for v in intent.volumes) == pytest.approx(line.amsl.min() - 3 + 17.5, abs=1.5)
    write_intents(out, [(result, intent)])
    plan_file = out / "plans" / "up.plan"
    assert main(["-q", "verify", str(area), str(plan_file), str(out / "routes.geojson")]) == 0
    assert capsys.readouterr().out.splitlines() == [f"{plan_file}: 1 line(s), all hold",
                                                    f"{out / 'routes.geojson'}: 1 line(s), all hold"]  # fmt: skip
