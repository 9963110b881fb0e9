"""The uploaded file is what is verified (issue 22, item 3).

A paper-preset route starts and ends in the air (the start and goal cubes), but its drone stands on the ground at home:
the exported plan takes off from there (``NAV_TAKEOFF``) and lands at the goal (``NAV_LAND``); ``bvlos route`` checks
that climb and descent and lists what they hit in the route's ``violations`` (the status stays the route's), and
``bvlos verify`` flies a plan from home on the ground, never from its first waypoint.

The small area (tests/conftest.py): 10 m cells, a building 25 m tall over x 51..69 m, y 51..69 m below the top edge
(ground cells 5..6 × 5..6), towers along row 3. The mission starts at the centre of cell (5, 5), 40 m up: 4 m inside
the building's footprint, so the take-off climbs through the building from the ground; it ends at cell (13, 3) on
open ground.
"""

from __future__ import annotations

import json
import logging
import math
from pathlib import Path

import numpy as np
import pytest

from bvlos.cli import main
from bvlos.config.flight import Flight, flight_from_dict
from bvlos.io.flightfiles import PlannedItem
from bvlos.plan.autopilot import Speeds, fly
from bvlos.plan.flight import CRUISE, LANDING, TAKEOFF, FlownLine, with_ground_ends
from conftest import ROOT, cell_lonlat, write_small_area

MISSION = ("from-the-roof", (5, 5, 40.0), (13, 3, 20.0))
#: What the take-off climbs through: the building's footprint begins 4 m from the start cell's centre.
TAKEOFF_HIT = (
    "mission 'from-the-roof': the uploaded plan's take-off from the ground at the start (not part of the route): "
    "enters obstacle #0 (top 25.0 m) at 0.0 m above ground, 4.0 m too close sideways"
)


@pytest.fixture(scope="module")
def routed(tmp_path_factory: pytest.TempPathFactory) -> tuple[Path, Path, str]:
    """The small area routed under the paper preset (no [flight]): the area file, the output folder, the warnings."""
    folder = tmp_path_factory.mktemp("paper")
    area = write_small_area(folder / "area", [MISSION])
    warned: list[str] = []
    handler = logging.Handler(logging.WARNING)
    handler.emit = lambda record: warned.append(record.getMessage())  # type: ignore[method-assign]
    logger = logging.getLogger("bvlos")
    logger.addHandler(handler)
    try:
        assert main(["route", str(area), "--out", str(folder / "out")]) == 0
    finally:
        logger.removeHandler(handler)
    return area, folder / "out", "\n".join(warned)


def test_a_paper_plan_takes_off_from_the_ground_and_lands_on_it(routed):
    area, out, _ = routed
    plan = json.loads((out / "plans" / "from-the-roof.plan").read_text())
    items = plan["mission"]["items"]
    commands = [i["command"] for i in items]
    assert commands[:2] == [22, 178] and commands[-1] == 21 and set(commands[2:-1]) == {16}
    lon0, lat0 = cell_lonlat(5, 5)
    lon1, lat1 = cell_lonlat(13, 3)
    home = plan["mission"]["plannedHomePosition"]
    assert home == pytest.approx([lat0, lon0, 0.0], abs=1e-7)  # on the ground at the start cell's centre
    takeoff, land = items[0], items[-1]
    assert takeoff["params"][4:6] == pytest.approx([lat0, lon0], abs=1e-7)
    assert takeoff["frame"] == 3 and takeoff["Altitude"] == 40.0  # straight up to the start cube
    assert land["params"][4:6] == pytest.approx([lat1, lon1], abs=1e-7)
    assert land["frame"] == 3 and land["Altitude"] == 0.0  # down to the ground at the goal
    meta = plan["bvlos"]
    assert meta["added_legs"] == ["take-off", "landing"]
    assert meta["violations"][0].startswith(TAKEOFF_HIT)
    rows = [r.split("\t") for r in (out / "plans" / "from-the-roof.waypoints").read_text().splitlines()[1:]]
    assert [int(r[3]) for r in rows[:3]] == [16, 22, 178] and int(rows[-1][3]) == 21  # row 0 home, then the items
    assert float(rows[1][10]) == 40.0 and float(rows[-1][10]) == 0.0


def test_route_reports_the_climb_through_the_building_and_stays_ok(routed):
    _, out, err = routed
    (feature,) = json.loads((out / "routes.geojson").read_text())["features"]
    props = feature["properties"]
    assert props["status"] == "ok" and props["reason"] is None
    assert len(props["violations"]) == 1 and props["violations"][0].startswith(TAKEOFF_HIT)
    # the route itself is the paper's: it starts in the air at the start cube, with no take-off leg
    assert props["leg_kinds"][0] == "cruise" and feature["geometry"]["coordinates"][0][2] == 40.0
    warned = [line for line in err.splitlines() if "uploaded plan's take-off" in line]
    assert len(warned) == 1 and warned[0].endswith("; the route stays ok (its plan flies legs the route has not)")
    csv = (out / "summary.csv").read_text()
    assert "from-the-roof,ok" in csv.replace('"', "")


def test_verify_reports_the_climb_of_the_written_plans(routed, capsys):
    area, out, _ = routed
    files = [str(out / "plans" / f"from-the-roof.{ext}") for ext in ("plan", "waypoints")]
    capsys.readouterr()
    assert main(["verify", str(area), *files]) == 1
    lines = [x for x in capsys.readouterr().out.splitlines() if "leg 0" in x]
    assert len(lines) == 2  # one per file
    for line in lines:
        assert "obstacle: mission 'from-the-roof' leg 0: enters obstacle #0 (top 25.0 m) at 0.0 m above ground, " \
               "4.0 m too close sideways" in line  # fmt: skip


def test_a_hand_made_plan_without_takeoff_is_checked_from_home_on_the_ground(routed, tmp_path, capsys, caplog):
    """The written plan with its NAV_TAKEOFF removed: its first move is the next cell's waypoint, at 30 m (above the
    building's 25 m). Before, the verifier dropped home and checked the plan from that waypoint (all held); now the
    vehicle climbs straight up at home to 30 m first (as PX4 inserts the take-off), through the building."""
    area, out, _ = routed
    plan = json.loads((out / "plans" / "from-the-roof.plan").read_text())
    items = plan["mission"]["items"][1:]  # DO_CHANGE_SPEED first, then the waypoints
    for n, item in enumerate(items, start=1):
        item["doJumpId"] = n
    plan["mission"]["items"] = items
    path = tmp_path / "no-takeoff.plan"
    path.write_text(json.dumps(plan))
    first = items[1]
    assert first["command"] == 16 and first["Altitude"] == 30.0
    assert first["params"][4:6] != pytest.approx(plan["mission"]["plannedHomePosition"][:2], abs=1e-6)
    capsys.readouterr()
    assert main(["verify", str(area), str(path)]) == 1
    captured = capsys.readouterr()
    assert (f"{path}: mission 'from-the-roof' has no NAV_TAKEOFF before mission item 2: checked from home on the "
            "ground, straight up to that item's altitude first") in caplog.text  # fmt: skip
    assert "leg 0: enters obstacle #0 (top 25.0 m) at 0.0 m above ground, 4.0 m too close sideways" in captured.out


# --- helsinki-paper: the sample area under the paper preset -------------------------------------------------------

#: Measured on helsinki-paper before the plans took off (commit 6318d21): the paper preset's routes must not change.
HELSINKI_PAPER = {
    "railway-station-to-market-square": dict(
        cells=67, first=[32, 84, 8], last=[84, 117, 8], dependability=3.046883384164083e-109,
        log10_flown_dependability=-175.7417924052597, handovers=6, length_m=1038.84, flight_time_s=86.6,
    ),
    "kamppi-to-kaisaniemi": dict(
        cells=140, first=[4, 116, 8], last=[84, 7, 8], dependability=1.170430393851055e-203,
        log10_flown_dependability=-323.610215832044, handovers=11, length_m=2163.29, flight_time_s=180.3,
    ),
    "south-harbour-to-north": dict(
        cells=155, first=[57, 161, 6], last=[65, 7, 10], dependability=1.216742951197083e-217,
        log10_flown_dependability=-347.242500634424, handovers=14, length_m=2379.17, flight_time_s=198.3,
    ),
}  # fmt: skip


@pytest.mark.slow
def test_helsinki_paper_plans_take_off_and_verify_reports_the_railway_station(tmp_path, capsys):
    area = ROOT / "pipeline" / "areas" / "helsinki-paper.toml"
    out = tmp_path / "run"
    assert main(["route", str(area), "--out", str(out)]) == 0
    features = json.loads((out / "routes.geojson").read_text())["features"]
    assert [f["properties"]["mission"] for f in features] == list(HELSINKI_PAPER)
    for f in features:
        p, want = f["properties"], HELSINKI_PAPER[f["properties"]["mission"]]
        assert p["status"] == "ok"
        assert len(p["cells"]) == want["cells"] and p["cells"][0] == want["first"] and p["cells"][-1] == want["last"]
        assert p["dependability"] == pytest.approx(want["dependability"], rel=1e-12)
        assert p["log10_flown_dependability"] == pytest.approx(want["log10_flown_dependability"], rel=1e-12)
        assert (p["handovers"], p["length_m"], p["flight_time_s"]) == (
            want["handovers"], want["length_m"], want["flight_time_s"]
        )  # fmt: skip
        assert p["violations"] and all("the uploaded plan's" in v for v in p["violations"])
        plan = json.loads((out / "plans" / f"{p['mission']}.plan").read_text())
        commands = [i["command"] for i in plan["mission"]["items"]]
        assert commands[0] == 22 and commands[-1] == 21
    station = features[0]["properties"]["violations"][0]
    assert station.startswith(
        "mission 'railway-station-to-market-square': the uploaded plan's take-off from the ground at the start (not "
        "part of the route): enters building way/122595198 'Helsingin päärautatieasema' (top 15.0 m) at 0.0 m above "
        "ground"
    )
    capsys.readouterr()
    plans = sorted(str(p) for p in (out / "plans").iterdir() if p.suffix in (".plan", ".waypoints"))
    assert len(plans) == 6
    assert main(["verify", str(area), *plans]) == 1
    text = capsys.readouterr().out
    for p in plans:
        assert f"{p}: 1 line(s), all hold" not in text
    assert text.count("leg 0: enters building way/122595198 'Helsingin päärautatieasema' (top 15.0 m)") == 2


# --- units ------------------------------------------------------------------------------------------------------


def test_paper_preset_ends_with_a_landing_and_end_is_not_an_operational_rule():
    assert Flight().end == "land" and not Flight().operational
    assert not flight_from_dict({"end": "none"}).operational  # still the paper's route, only the plan's last item
    assert flight_from_dict({"preset": "operational"}).end == "land"


COST = object()  # the cruise line's score: carried over untouched


def _line(ground: np.ndarray | None) -> FlownLine:
    return FlownLine(
        points=np.array([[0.0, 0.0, 40.0], [10.0, 0.0, 40.0], [20.0, 0.0, 30.0]]), waypoint=np.ones(3, bool),
        leg_kind=np.array([CRUISE, CRUISE]), leg_tower=np.array([4, 5]), home_altitude_m=0.0,
        landing_altitude_m=0.0, cost=COST, ground_amsl=ground,
    )  # fmt: skip


def test_with_ground_ends_adds_the_climb_and_the_descent():
    line = _line(None)
    up = with_ground_ends(line, land=True)
    np.testing.assert_array_equal(up.points, [[0, 0, 0], [0, 0, 40], [10, 0, 40], [20, 0, 30], [20, 0, 0]])
    np.testing.assert_array_equal(up.leg_kind, [TAKEOFF, CRUISE, CRUISE, LANDING])
    np.testing.assert_array_equal(up.leg_tower, [4, 4, 5, 5])
    assert up.waypoint.all() and up.cost is line.cost and up.ground_amsl is None
    assert up.length_m == 40 + 10 + math.hypot(10, 10) + 30
    only_up = with_ground_ends(line, land=False)  # [flight] end = "rtl", "loiter" or "none": no landing leg
    np.testing.assert_array_equal(only_up.leg_kind, [TAKEOFF, CRUISE, CRUISE])
    assert with_ground_ends(up, land=True) is up  # a line with both is what its plan flies


def test_with_ground_ends_over_terrain_starts_on_the_dem_ground():
    line = _line(np.array([12.0, 12.0, 15.0]))  # the cells' highest ground, metres AMSL
    up = with_ground_ends(line, land=True, takeoff_ground_amsl=10.5, landing_ground_amsl=14.0)
    np.testing.assert_array_equal(up.ground_amsl, [10.5, 12.0, 12.0, 15.0, 14.0])
    np.testing.assert_array_equal(up.amsl, [10.5, 52.0, 52.0, 45.0, 14.0])  # from the terrain up to the cube
    with pytest.raises(ValueError, match="needs the ground"):
        with_ground_ends(line, land=True)


def _item(index: int, command: int, lat: float, lon: float, alt: float) -> PlannedItem:
    return PlannedItem(index=index, command=command, frame=3, params=(0.0, 0.0, 0.0, math.nan, lat, lon, alt))


def test_autopilot_flies_a_mission_without_takeoff_from_the_ground():
    """Items in degrees read as metres (to_xy = identity): a waypoint 30 m east at 20 m, then one further east."""
    items = [_item(1, 16, 0.0, 30.0, 20.0), _item(2, 16, 0.0, 60.0, 20.0)]
    flown = fly(items, home=(0.0, 0.0, 0.0), to_xy=lambda lon, lat: (lon, lat), altitude=lambda a: a,
                speeds=Speeds(10.0, 2.0, 1.0), where=lambda item: f"item {item.index}")  # fmt: skip
    np.testing.assert_array_equal(flown.points, [[0, 0, 0], [0, 0, 20], [30, 0, 20], [60, 0, 20]])
    np.testing.assert_array_equal(flown.kinds, [TAKEOFF, CRUISE, CRUISE])
    np.testing.assert_allclose(flown.leg_s, [10.0, 3.0, 3.0])  # 20 m at the climb speed 2 m/s
    assert flown.inserted_takeoff == 1
    with_takeoff = fly([_item(1, 22, 0.0, 0.0, 20.0), *items], home=(0.0, 0.0, 0.0), to_xy=lambda lon, lat: (lon, lat),
                       altitude=lambda a: a, speeds=Speeds(10.0, 2.0, 1.0), where=str)  # fmt: skip
    np.testing.assert_array_equal(with_takeoff.points, flown.points)
    assert with_takeoff.inserted_takeoff is None


def test_over_terrain_a_plan_without_columns_takes_off_from_the_dem_ground(tmp_path):
    """The operational preset over a plane tilted 20 % up to the east, its take-off and landing columns turned off: the
    plan's added climb starts on the DEM's ground under the start (0.2 m per metre east), not on the cell's highest
    ground the cruise altitudes are measured from; nothing stands there, so nothing is reported."""
    import bvlos
    from test_terrain_planning import X0, plane, write_area

    area = write_area(tmp_path, plane, [("up", (25, 100), (375, 100))], objective="takeoff = false\nlanding = false")
    (result,) = bvlos.plan_area(area).results
    assert result.status == "ok" and result.plan_violations == ()
    flown, up = result.flown, result.uploaded
    assert flown.leg_kind[0] == CRUISE and flown.leg_kind[-1] == CRUISE  # the route has no columns
    assert up.leg_kind[0] == TAKEOFF and up.leg_kind[-1] == LANDING
    np.testing.assert_array_equal(up.points[1:-1], flown.points)
    for i in (0, -1):
        assert up.points[i, 2] == 0.0
        assert up.amsl[i] == pytest.approx(float(plane(up.points[i, 0] - X0, 0)), abs=0.05)
