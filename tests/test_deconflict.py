"""Strategic deconfliction (issue 25): two missions of one area that cross, with and without ``--deconflict``.

A 20 × 20 box of 10 m cells (ceiling 40 m), paper preset, towers every 3 cells (the paper's cone then covers
every cube at 20 m), nobody on the ground. Mission ``ew`` flies along row 10 from column 2 to 17, mission ``ns``
along column 10 from row 2 to 17, both at 20 m: they cross at (10, 10) about 6.7 s after their departure at 12 m/s.
"""

from __future__ import annotations

import csv
import datetime as dt
import json
from pathlib import Path

import pytest

import bvlos
from bvlos.cli import main
from bvlos.io.area import read_area
from bvlos.workflow.area_plan import intent_margins, mission_intents
from bvlos.workflow.deconflict import intent_zones, priority_order
from conftest import SMALL_CELL, SMALL_CRS, SMALL_SIDE, SMALL_X0, SMALL_Y0, SMALL_Y1, cell_lonlat

T0 = dt.datetime(2026, 12, 24, 10, 0, tzinfo=dt.UTC)


def write_area(folder: Path, ns_departure: dt.datetime = T0, extra: str = "", zones: str | None = None) -> Path:
    folder.mkdir(parents=True, exist_ok=True)
    rows = ["radio,mcc,net,area,cell,unit,lon,lat,range,samples,changeable,created,updated,averageSignal"]
    k = 0
    for c in range(1, 20, 3):
        for r in range(1, 20, 3):
            lon, lat = cell_lonlat(c, r)
            rows.append(f"LTE,244,91,1,{100 + k},0,{lon:.8f},{lat:.8f},1000,5,1,1600000000,1600000000,0")
            k += 1
    (folder / "towers.csv").write_text("\n".join(rows) + "\n")
    missions = []
    for name, (s, g), when in [("ew", ((2, 10), (17, 10)), T0), ("ns", ((10, 2), (10, 17)), ns_departure)]:
        a, b = cell_lonlat(*s), cell_lonlat(*g)
        missions += ["[[missions]]", f'name = "{name}"', f"start = [{a[0]:.8f}, {a[1]:.8f}, 20]",
                     f"goal = [{b[0]:.8f}, {b[1]:.8f}, 20]", f"departure = {when.isoformat()}"]  # fmt: skip
    lines = [
        'name = "crossing"', f'crs = "{SMALL_CRS}"',
        f"bounds = [{SMALL_X0}, {SMALL_Y0}, {SMALL_X0 + SMALL_SIDE}, {SMALL_Y1}]", f"cell_size_m = {SMALL_CELL}",
        "ceiling_m = 40", extra, "[sources]", 'towers = ["towers.csv"]',
        *([] if zones is None else [f'no_fly = ["{zones}"]']), *missions,
    ]  # fmt: skip
    path = folder / "crossing.toml"
    path.write_text("\n".join(lines) + "\n")
    return path


def crosses_row_10(route) -> bool:
    return any(int(y) == 10 and 4 <= int(x) <= 16 for x, y, _ in route.cells)


def test_without_deconfliction_the_crossing_is_reported(tmp_path: Path) -> None:
    area = write_area(tmp_path / "a")
    out = tmp_path / "out"
    assert main(["-q", "route", str(area), "--out", str(out), "--no-cache"]) == 0
    (row,) = csv.DictReader((out / "conflicts.csv").read_text().splitlines())
    assert (row["mission_a"], row["mission_b"]) == ("ew", "ns") and row["volumes_a"] == "0"
    assert (
        dt.datetime.fromisoformat(row["start"]) <= T0 + dt.timedelta(seconds=7) <= dt.datetime.fromisoformat(row["end"])
    )
    for name in ("ew", "ns"):  # both intents written, parsed back by the reader
        doc = json.loads((out / "intents" / f"{name}.json").read_text())
        assert doc["bvlos"]["fileable"] is False and "flat ground" in doc["bvlos"]["reason"]


def test_deconflicted_the_later_mission_yields(tmp_path: Path) -> None:
    plan = bvlos.plan_area(write_area(tmp_path / "a"), deconflict=True)
    ew, ns = plan.results
    assert ew.status == "ok" and not ew.conflicts
    assert ns.status == "conflict" and "INTENT 'mission ew, volume 0'" in ns.conflicts[0]
    assert plan.planning.intents[1] is None and not plan.planning.conflicts


def test_deconflicted_with_a_wait_the_later_mission_waits(tmp_path: Path) -> None:
    plan = bvlos.plan_area(write_area(tmp_path / "a", extra="[flight]\nmax_wait_min = 5"), deconflict=True)
    ew, ns = plan.results
    assert ew.status == ns.status == "ok"
    assert ns.time is not None and ns.time.wait_s > 0  # held until ew's volume (plus the buffers) has passed
    intent = plan.planning.intents[0]
    assert intent is not None
    end = max(v.end for v in intent.volumes)
    assert ns.departure >= end  # its own flight starts after ew's volume ends
    assert crosses_row_10(ns.route)


def test_at_different_times_both_fly_straight(tmp_path: Path) -> None:
    plan = bvlos.plan_area(write_area(tmp_path / "a", ns_departure=T0 + dt.timedelta(minutes=10)), deconflict=True)
    ew, ns = plan.results
    assert ew.status == ns.status == "ok" and crosses_row_10(ns.route)
    assert not bvlos.plan_area(
        write_area(tmp_path / "b", ns_departure=T0 + dt.timedelta(minutes=10))
    ).planning.conflicts


def test_priority_plans_first(tmp_path: Path) -> None:
    assert priority_order([0, 5, 0, 5]) == [1, 3, 0, 2]
    area = write_area(tmp_path / "a")
    area.write_text(area.read_text().replace('name = "ns"', 'name = "ns"\npriority = 1'))
    ew, ns = bvlos.plan_area(area, deconflict=True).results
    assert ns.status == "ok" and ew.status == "conflict"


def test_equals_planning_by_hand_with_the_first_intent_as_a_timed_zone(tmp_path: Path) -> None:
    """The deconflicted second mission (with a wait allowed) = the second mission alone in an area whose zone file
    holds the first mission's intent as timed zones."""
    extra = "[flight]\nmax_wait_min = 5"
    plan = bvlos.plan_area(write_area(tmp_path / "a", extra=extra), deconflict=True)
    area = read_area(write_area(tmp_path / "a", extra=extra))
    (ew_intent,) = mission_intents(area, [plan.results[0]])
    lateral, vertical = intent_margins(area)
    zones = intent_zones("ew", ew_intent, grow_m=lateral - area.flight.zone_buffer_m, vertical_m=vertical,
                         time_buffer_s=area.utm.time_buffer_s)  # fmt: skip
    (tmp_path / "b").mkdir()
    periods = [json.loads(v)["periods"][0] for v in zones["schedule"]]  # one dated window per volume
    plain = zones[["name", "kind", "lower_m", "upper_m", "geometry"]].assign(
        start=[p["start"] for p in periods], end=[p["end"] for p in periods]
    )
    plain.rename(columns={"kind": "type"}).to_file(tmp_path / "b" / "ew_intent.gpkg", driver="GPKG")
    by_hand = write_area(tmp_path / "b", extra=extra + '\n[no_fly]\nblock = ["INTENT"]', zones="ew_intent.gpkg")
    text = by_hand.read_text()
    start = text.index('[[missions]]\nname = "ew"')
    end = text.index("[[missions]]", start + 1)
    by_hand.write_text(text[:start] + text[end:])  # ns alone
    (alone,) = bvlos.plan_area(by_hand).results
    ns = plan.results[1]
    assert alone.status == ns.status == "ok"
    assert alone.time.wait_s == pytest.approx(ns.time.wait_s)
    assert alone.route.cells.tolist() == ns.route.cells.tolist()
    assert alone.route.weighted_cost == pytest.approx(ns.route.weighted_cost, rel=1e-12)
