"""What the outputs say of time (issue 24): ``bvlos route --at`` on the small area with the weekday zone of
tests/test_time_planning.py, then what routes.geojson, the ``.plan``, manifest.json, zones.geojson and the profile
hold, and ``bvlos verify`` on the files written."""

from __future__ import annotations

import datetime as dt
import json
from pathlib import Path

import pytest

from bvlos.cli import main
from conftest import OK_MISSION, write_small_area
from test_time_planning import WEEKDAYS_10_11, ed269_zone_file


def write_timed_area(folder: Path) -> Path:
    area = write_small_area(folder, [OK_MISSION])
    ed269_zone_file(folder / "timed.json", WEEKDAYS_10_11)
    area.write_text(area.read_text().replace('no_fly = ["nofly.geojson"]', 'no_fly = ["timed.json"]'))
    return area


@pytest.fixture(scope="module")
def written(tmp_path_factory: pytest.TempPathFactory) -> tuple[Path, Path]:
    folder = tmp_path_factory.mktemp("outputs")
    area = write_timed_area(folder / "src")
    out = folder / "out"
    # 09:50 Helsinki time on Thursday 24 December: the zone opens at 10:00, after the flight
    assert main(["-q", "route", str(area), "--out", str(out), "--at", "2026-12-24T09:50:00+02:00", "--no-cache"]) == 0
    return area, out


def test_routes_carry_their_times(written: tuple[Path, Path]) -> None:
    _, out = written
    (feature,) = json.loads((out / "routes.geojson").read_text())["features"]
    p = feature["properties"]
    assert p["departure"] == "2026-12-24T09:50:00+02:00"
    times = p["time_s"]
    assert len(times) == len(feature["geometry"]["coordinates"]) and times[0] == 0.0
    assert times == sorted(times) and times[-1] == pytest.approx(p["flight_time_s"], abs=0.11)
    arrival = dt.datetime.fromisoformat(p["arrival"])
    assert arrival == dt.datetime(2026, 12, 24, 9, 50, tzinfo=dt.timezone(dt.timedelta(hours=2))) + dt.timedelta(
        seconds=round(times[-1])
    )
    assert p["time_note"] is None and p["wait_s"] == 0.0
    (crossing, *_) = p["zone_passes"]  # the straight route crosses the zone 10 minutes before it opens
    assert crossing["zone"] == "PROHIBITED 'test zone'" and crossing["next_activation"] == "2026-12-24T10:00:00+02:00"
    assert 590 < crossing["margin_s"] < 600
    assert p["validity"] == {
        "takeoff_from": "2026-12-24T09:49:00+02:00", "takeoff_until": "2026-12-24T09:51:00+02:00",
        "flight_until": (arrival + dt.timedelta(seconds=60)).isoformat(timespec="seconds"), "buffer_s": 60.0,
    }  # fmt: skip


def test_the_plan_and_the_manifest_carry_the_validity(written: tuple[Path, Path]) -> None:
    _, out = written
    routes = json.loads((out / "routes.geojson").read_text())["features"][0]["properties"]
    (plan_file,) = (out / "plans").glob("*.plan")
    meta = json.loads(plan_file.read_text())["bvlos"]
    assert meta["departure"] == routes["departure"] and meta["validity"] == routes["validity"]
    assert "not in the geofence" in meta["timed_zones_note"]
    assert json.loads(plan_file.read_text())["geoFence"]["polygons"] == []  # the only zone is timed: not fenced
    manifest = json.loads((out / "manifest.json").read_text())
    assert manifest["missions"]["along-row-3"] == {
        "status": "ok", "departure": routes["departure"], "arrival": routes["arrival"], "wait_s": 0.0,
        "validity": routes["validity"], "time_note": None,
    }  # fmt: skip


def test_zones_keep_their_schedule_and_active_intervals(written: tuple[Path, Path]) -> None:
    _, out = written
    (zone,) = json.loads((out / "zones.geojson").read_text())["features"]
    p = zone["properties"]
    assert p["timed"] is True
    schedule = json.loads(p["schedule"])
    assert schedule["periods"][0]["daily"][0]["start"] == "08:00Z"
    # the mission's window: 09:50 local to 2 h (no endurance) + 60 s later; active 10:00-11:00 local
    assert json.loads(p["active"]) == {"along-row-3": [["2026-12-24T08:00:00+00:00", "2026-12-24T09:00:00+00:00"]]}


def test_the_profile_is_drawn(written: tuple[Path, Path]) -> None:
    _, out = written
    assert (out / "profiles").is_dir() and any((out / "profiles").glob("*.png"))


def test_verify_reads_the_times_back(written: tuple[Path, Path], capsys: pytest.CaptureFixture[str]) -> None:
    area, out = written
    capsys.readouterr()
    assert main(["verify", str(area), str(out / "routes.geojson")]) == 0
    text = capsys.readouterr().out
    assert "zone pass" in text and "test zone" in text


def test_a_route_without_a_time_says_so(tmp_path: Path) -> None:
    area = write_timed_area(tmp_path / "src")
    assert main(["-q", "route", str(area), "--out", str(tmp_path / "o"), "--no-cache"]) == 0
    p = json.loads((tmp_path / "o" / "routes.geojson").read_text())["features"][0]["properties"]
    assert p["departure"] is None and p["validity"] is None and "every timed zone was taken as active" in p["time_note"]
    assert p["zone_passes"] == []


def test_verify_times_a_plan_from_its_departure(written: tuple[Path, Path], capsys: pytest.CaptureFixture[str]) -> None:
    """The ``.plan`` crosses the zone 10 minutes before it opens: timed from its ``bvlos.departure`` it holds; the same
    plan without that departure is checked with the zone always active, and fails."""
    area, out = written
    (plan_file,) = (out / "plans").glob("*.plan")
    capsys.readouterr()
    assert main(["verify", str(area), str(plan_file)]) == 0
    doc = json.loads(plan_file.read_text())
    del doc["bvlos"]["departure"]
    untimed = out.parent / "untimed.plan"
    untimed.write_text(json.dumps(doc))
    assert main(["verify", str(area), str(untimed)]) == 1
    assert "test zone" in capsys.readouterr().out


def test_the_summary_has_the_times(written: tuple[Path, Path]) -> None:
    import csv

    _, out = written
    (row,) = csv.DictReader((out / "summary.csv").read_text().splitlines())
    routes = json.loads((out / "routes.geojson").read_text())["features"][0]["properties"]
    assert (row["departure"], row["arrival"], row["wait_s"]) == (routes["departure"], routes["arrival"], "0.0")
    assert list(row)[-1] == "reason"
