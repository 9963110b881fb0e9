"""``bvlos verify`` (bvlos.workflow.verify, bvlos.io.flightfiles): written files checked against the area.

The area is conftest.py's small one (20 x 20 cells of 10 m, towers along row 3, a 25 m building over cells
(5..6, 5..6) with its footprint at 51..69 m east and south of the north-west corner, a no-fly zone over cells
(16..19, 15..19)) under the operational preset with a 20 m minimum altitude, so that a cruise at 20 m passes beside
the building. Hand-made routes are written files edited in place; every expected number is worked out below.
"""

from __future__ import annotations

import json
import math
import random
import re
from pathlib import Path

import numpy as np
import pytest

from bvlos.cli import main
from bvlos.errors import InputError
from bvlos.export.outputs import write_outputs
from bvlos.io.flightfiles import PlannedItem, PlannedMission
from bvlos.plan.flight import CRUISE, LANDING, TAKEOFF
from bvlos.workflow.area_plan import plan_area
from bvlos.workflow.verify import (
    cell_path_vertices,
    line_from_plan,
    read_flown_lines,
    verification_context,
    verify_file,
)
from conftest import SMALL_X0, SMALL_Y1, TO_LONLAT, cell_lonlat, write_small_area

FLIGHT = '[flight]\npreset = "operational"\nmin_altitude_m = 20\n'
MISSION = ("along-row-3", (3, 3, 20.0), (13, 3, 20.0))


def lonlat(east: float, south: float) -> tuple[float, float]:
    """WGS 84 of a point ``east`` metres east of the area's west edge and ``south`` metres south of its north edge."""
    lon, lat = TO_LONLAT.transform(SMALL_X0 + east, SMALL_Y1 - south)
    return float(lon), float(lat)


@pytest.fixture(scope="module")
def written(tmp_path_factory):
    """The small area, its plan and outputs, and its verification context, built once."""
    folder = tmp_path_factory.mktemp("small")
    area_file = write_small_area(folder / "src", [MISSION], FLIGHT)
    plan = plan_area(area_file)
    assert [r.status for r in plan.results] == ["ok"]
    write_outputs(plan, folder / "out")
    return area_file, folder / "out", plan, verification_context(area_file)


def edited(path: Path, tmp_path: Path, change) -> Path:
    """A copy of a written file with ``change`` applied (to its JSON, or to its list of text rows)."""
    text = path.read_text()
    if path.suffix == ".waypoints":
        rows = [line.split("\t") for line in text.splitlines()]
        change(rows)
        text = "\n".join("\t".join(r) for r in rows) + "\n"
    else:
        doc = json.loads(text)
        change(doc)
        text = json.dumps(doc)
    out = tmp_path / path.name
    out.write_text(text)
    return out


def run_verify(area: Path, files: list[Path], capsys) -> tuple[int, list[str]]:
    code = main(["-q", "verify", str(area), *map(str, files)])
    return code, capsys.readouterr().out.splitlines()


# --- what bvlos route wrote holds -------------------------------------------------------------------


def test_written_files_hold(written, capsys):
    area, out, _, _ = written
    files = [out / "routes.geojson", out / "plans" / "along-row-3.plan", out / "plans" / "along-row-3.waypoints"]
    code, lines = run_verify(area, files, capsys)
    assert code == 0 and lines == [f"{f}: 1 line(s), all hold" for f in files]


def test_plan_line_is_the_flown_line(written):
    """The line read back from the .plan and the .waypoints is the route's flown line without the split points."""
    _, out, plan, context = written
    line = plan.results[0].flown
    expected = line.points[line.waypoint]
    for name in ("along-row-3.plan", "along-row-3.waypoints"):
        (read,) = read_flown_lines(out / "plans" / name, context.grid)
        assert read.mission == "along-row-3"
        np.testing.assert_allclose(read.points, expected, atol=2e-3)
        assert read.leg_kind.tolist() == [TAKEOFF, CRUISE, LANDING]


def test_cell_path_vertices_are_the_solvers(written):
    _, _, plan, context = written
    route = plan.results[0].route
    vertices, problem = cell_path_vertices(context.graph, context.grid, route.cells, route.towers)
    assert problem is None and vertices.tolist() == route.vertices.tolist()
    _, problem = cell_path_vertices(context.graph, context.grid, route.cells, np.full_like(route.towers, 99))
    assert problem == f"cell {route.cells[0].tolist()} does not see tower 99"


# --- hand-made routes that fail ------------------------------------------------------------------------


def corner_cut_points() -> list[tuple[float, float]]:
    """A detour whose middle leg passes the building's north-west corner (51, 51) at 3 m: the line east + south =
    97.76 lies (102 - 97.76) / √2 = 3.0 m from it, outside the footprint (east + south ≥ 102 there), 2 m inside the
    5 m horizontal clearance. The other legs keep ≥ 11 m from the footprint."""
    return [lonlat(40.0, 57.76), lonlat(57.76, 40.0)]


def test_plan_cutting_a_building_corner(written, tmp_path, capsys):
    area, out, _, _ = written
    a, b = corner_cut_points()

    def change(doc):
        items = doc["mission"]["items"]
        wp = items[2]
        detour = []
        for lon, lat in (a, b):
            item = json.loads(json.dumps(wp))
            item["params"][4:6] = [lat, lon]
            detour.append(item)
        items[2:2] = detour
        for i, item in enumerate(items):
            item["doJumpId"] = i + 1

    bad = edited(out / "plans" / "along-row-3.plan", tmp_path, change)
    code, lines = run_verify(area, [bad], capsys)
    assert code == 1
    # points: home 0, take-off top 1, A 2, B 3, the goal 4, the ground 5: the corner is cut on leg 2 (A -> B)
    (corner,) = [x for x in lines if ": obstacle: " in x]
    assert re.search(
        r"mission 'along-row-3' leg 2: enters obstacle #0 \(top 25\.0 m \+ 5\.0 m sideways\) at 20\.0 m", corner
    )
    assert re.search(r", 2\.0 m too close sideways, at 24\.\d+ E 60\.\d+ N$", corner), corner


def test_geojson_cutting_a_building_corner(written, tmp_path):
    area, out, _, context = written
    a, b = corner_cut_points()

    def change(doc):
        props = doc["features"][0]["properties"]
        coords = doc["features"][0]["geometry"]["coordinates"]
        coords[2:2] = [[a[0], a[1], 20.0], [b[0], b[1], 20.0]]
        props["leg_kinds"][1:1] = ["cruise", "cruise"]
        props["waypoint"][2:2] = [1, 1]

    violations = verify_file(area, edited(out / "routes.geojson", tmp_path, change), context=context)
    obstacle = [v for v in violations if v.what == "obstacle"]
    assert [(v.leg, v.how, v.subject) for v in obstacle] == [(2, "too close sideways", "obstacle #0")]
    assert obstacle[0].by_how_much == pytest.approx(2.0, abs=0.01)
    assert any(v.what == "dependability" for v in violations)  # the detour changes the flown dependability


def test_waypoints_entering_the_no_fly_zone(written, tmp_path, capsys):
    area, out, _, _ = written
    lon, lat = cell_lonlat(18, 17)  # inside the zone (cells 16.2..19.5 x 15.2..19.5)

    def change(rows):
        for row in (3, 4):  # the waypoint above the goal and the land
            rows[row][8:10] = [f"{lat:.8f}", f"{lon:.8f}"]

    bad = edited(out / "plans" / "along-row-3.waypoints", tmp_path, change)
    code, lines = run_verify(area, [bad], capsys)
    assert code == 1
    zone = [x for x in lines if ": zone: " in x]
    # home 0, take-off top 1, the waypoint in the zone 2, the ground 3: legs 1 (into it) and 2 (landing in it)
    assert [re.search(r"leg (\d+):", x).group(1) for x in zone] == ["1", "2"]
    assert all("mission 'along-row-3'" in x and "enters zone 'zone' (ground to unlimited, 40.0 m buffer)" in x
               for x in zone)  # fmt: skip


def test_geojson_below_the_minimum_altitude(written, tmp_path, capsys):
    area, out, _, _ = written

    def change(doc):
        coords = doc["features"][0]["geometry"]["coordinates"]
        for c in coords[1:-1]:
            c[2] = 10.0  # the cruise points, 10 m under the 20 m minimum

    code, lines = run_verify(area, [edited(out / "routes.geojson", tmp_path, change)], capsys)
    assert code == 1
    low = [x for x in lines if ": altitude: " in x]
    n_cruise = len(json.loads((out / "routes.geojson").read_text())["features"][0]["properties"]["leg_kinds"]) - 2
    assert len(low) == n_cruise and all("below the minimum altitude 20.0 m, 10.0 m too low" in x for x in low)
    assert "mission 'along-row-3' leg 1: flies at 10.0 m above ground" in low[0]


@pytest.mark.parametrize(
    ("name", "factor", "fails"),
    [("flown_dependability", 1 + 1e-4, True), ("flown_dependability", 1 + 1e-7, False), ("dependability", 0.99, True),
     ("ground_safeness", 1.001, True), ("handovers", None, True), ("flown_handovers", None, True),
     ("flown_link_reliability", 0.99, True), ("flown_ground_safeness", 1.001, True),
     ("flown_handover_success", 0.5, True)],
)  # fmt: skip
def test_geojson_misreporting_a_dependability(written, tmp_path, name, factor, fails):
    area, out, _, context = written

    def change(doc):
        props = doc["features"][0]["properties"]
        props[name] = props[name] + 1 if factor is None else props[name] * factor

    violations = verify_file(area, edited(out / "routes.geojson", tmp_path, change), context=context)
    if not fails:
        assert violations == []
        return
    (v,) = violations
    assert (v.mission, v.leg, v.what, v.unit) == ("along-row-3", None, "dependability", "relative")
    assert str(v).startswith(f"mission 'along-row-3': reports {name} = ")
    if factor is not None:
        assert v.by_how_much == pytest.approx(abs(factor - 1), rel=1e-3)


# --- reading plans -----------------------------------------------------------------------------------


def item(command: int, frame: int, *params: float, index: int = 1) -> PlannedItem:
    p = np.array(list(params) + [0.0] * (7 - len(params)), dtype=float)
    return PlannedItem(command=command, frame=frame, params=p, index=index)


def test_plan_from_a_roof_to_a_roof(written):
    grid = written[3].grid
    (lon0, lat0), (lon1, lat1) = cell_lonlat(3, 3), cell_lonlat(9, 3)
    nan = math.nan
    planned = PlannedMission(
        name="m", home=(lat0, lon0, 999.0), metadata={"home_altitude_m": 20.0},  # the metadata wins
        items=(item(22, 3, 0, 0, 0, nan, lat0, lon0, 15.0), item(178, 2, 1, 12, -1),
               item(16, 3, 0, 0, 0, nan, lat1, lon1, 25.0), item(21, 3, 0, 0, 0, nan, 0.0, 0.0, -5.0)),
    )  # fmt: skip
    line = line_from_plan(planned, grid, "plan")
    # home on the 20 m roof, up 15 m to 35 m, to (9, 3) at 45 m, down to 15 m (a roof 5 m lower than home)
    x0, y0 = grid.centre_of(3, 3)
    x1, y1 = grid.centre_of(9, 3)
    np.testing.assert_allclose(line.points, [[x0, y0, 20], [x0, y0, 35], [x1, y1, 45], [x1, y1, 15]], atol=1e-6)
    assert line.leg_kind.tolist() == [TAKEOFF, CRUISE, LANDING]


def test_plan_land_elsewhere_flies_there_first_and_rtl_ends_the_line(written):
    grid = written[3].grid
    (lon0, lat0), (lon1, lat1) = cell_lonlat(3, 3), cell_lonlat(9, 3)
    planned = PlannedMission(
        name="m",
        home=(lat0, lon0, 0.0),
        items=(item(22, 3, 0, 0, 0, 0, 0, 0, 30.0), item(21, 3, 0, 0, 0, 0, lat1, lon1, 0.0)),
    )
    line = line_from_plan(planned, grid, "plan")
    assert line.points[:, 2].tolist() == [0.0, 30.0, 30.0, 0.0]
    assert line.leg_kind.tolist() == [TAKEOFF, CRUISE, LANDING]
    rtl = PlannedMission(
        name="m",
        home=(lat0, lon0, 0.0),
        items=(item(22, 3, 0, 0, 0, 0, 0, 0, 30.0), item(20, 2), item(16, 3, 0, 0, 0, 0, lat1, lon1, 9)),
    )
    assert line_from_plan(rtl, grid, "plan").points[:, 2].tolist() == [0.0, 30.0]


@pytest.mark.parametrize(
    ("items", "message"),
    [((item(16, 10, 0, 0, 0, 0, 60.17, 24.93, 30.0),), r"mission item 1 \(command 16\): frame 10; bvlos checks"),
     ((item(16, 0, 0, 0, 0, 0, 60.17, 24.93, 30.0), item(16, 3, 0, 0, 0, 0, 60.18, 24.93, 30.0)),
      r"x\.plan: items in frames \[0, 3\]; one plan mixes absolute and relative altitudes"),
     ((item(84, 3),), r"x\.plan: mission item 1: command 84 \(MAV_CMD_NAV_VTOL_TAKEOFF\) is not checked by bvlos; "),
     ((item(178, 2, 1, 12),), r"no item that moves the drone")],
)  # fmt: skip
def test_plan_that_cannot_be_followed(written, items, message):
    planned = PlannedMission(name="m", home=(60.17, 24.93, 0.0), items=items, path=Path("x.plan"))
    with pytest.raises(InputError, match=message):
        line_from_plan(planned, written[3].grid, "plan")


@pytest.mark.parametrize(
    ("name", "text", "message"),
    [("a.plan", '{"fileType": "Plan", "mission": {"items": []}}', r"a\.plan: mission\.plannedHomePosition must be"),
     ("a.plan", "{not json", r"a\.plan: neither JSON .* nor a QGC WPL 110 file"),
     ("a.waypoints", "QGC WPL 110\n0\t1\t0\t16\t0\t0\t0\t0\t60.1\t24.9\t0\n", r"a\.waypoints line 2: 11 fields"),
     ("a.geojson", '{"type": "FeatureCollection", "features": [{"type": "Feature", "properties": {"mission": "x"},'
      ' "geometry": {"type": "LineString", "coordinates": [[24.9, 60.1], [24.91, 60.1]]}}]}',
      r"feature 0 \(mission 'x'\): a flown line needs ≥ 2 positions \[lon, lat, altitude\]"),
     ("a.plan", '{"fileType": "Plan", "mission": {"plannedHomePosition": [60.1, 24.9, 0], "items": '
      '[{"type": "ComplexItem"}]}}', r"mission item 1 is a 'ComplexItem' item")],
)  # fmt: skip
def test_bad_file_exits_2_with_one_line(written, tmp_path, capsys, name, text, message):
    path = tmp_path / name
    path.write_text(text)
    code = main(["verify", str(written[0]), str(path)])
    err = capsys.readouterr().err
    assert code == 2 and err.count("\n") == 1 and re.search(message, err), err


# --- every route bvlos route writes passes ---------------------------------------------------------------


def test_every_written_route_passes_verify(tmp_path, capsys):
    """Random boxes (ceiling, vertical clearance), missions and [flight] settings on the small area: every ok
    route's files pass `bvlos verify`.

    Mission ends lie in rows 1..3 (the covered band along the towers, clear of the building and the zone with
    their clearances) at 20, 30 or 40 m.
    """
    rng = random.Random(8)
    checked = 0
    for trial in range(8):
        ceiling, clearance = rng.choice([40, 60]), rng.choice([0, 5])
        settings = {
            "horizontal_clearance_m": rng.choice([2, 5]), "zone_buffer_m": rng.choice([0, 10]),
            "min_altitude_m": rng.choice([20, 30]), "smoothing": rng.choice(["true", "false"]),
            "corner_cutting": rng.choice(["true", "false"]), "end": rng.choice(['"land"', '"rtl"', '"loiter"']),
        }  # fmt: skip
        flight = '[flight]\npreset = "operational"\n' + "".join(f"{k} = {v}\n" for k, v in settings.items())
        missions = []
        for i in range(3):
            a, b = rng.sample([(c, r) for c in range(1, 16) for r in range(1, 4)], 2)
            missions.append((f"m{i}", (*a, float(rng.choice([20, 30, 40]))), (*b, float(rng.choice([20, 30, 40])))))
        area = write_small_area(tmp_path / f"t{trial}", missions, flight)
        text = area.read_text()
        assert "ceiling_m = 40\n" in text
        area.write_text(text.replace("ceiling_m = 40\n", f"ceiling_m = {ceiling}\nclearance_m = {clearance}\n"))
        out = tmp_path / f"t{trial}" / "out"
        code = main(["-q", "route", str(area), "--out", str(out)])
        capsys.readouterr()
        features = json.loads((out / "routes.geojson").read_text())["features"]
        ok = [f for f in features if f["properties"]["status"] == "ok"]
        assert code == (0 if len(ok) == len(features) else 1)
        plans = sorted((out / "plans").glob("*.plan")) + sorted((out / "plans").glob("*.waypoints"))
        assert len(plans) == 2 * len(ok)
        if not ok:
            continue
        # the GeoJSON's ok features (a rejected one fails by design), the plans and waypoint lists
        only_ok = out / "ok.geojson"
        only_ok.write_text(json.dumps({"type": "FeatureCollection", "features": ok}))
        code, lines = run_verify(area, [only_ok, *plans], capsys)
        assert code == 0, (settings, lines)
        checked += len(ok)
    assert checked >= 12
