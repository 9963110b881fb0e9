"""The time fields of no-fly zones (issue 24): ED-269 ``applicability``, ED-318 ``limitedApplicability`` and a plain
file's ``timeBegin``/``timeEnd``, read into [`ZoneSchedule`][bvlos.schedules.ZoneSchedule] (the ``schedule`` column)
and turned into UTC intervals by ``active_intervals``.

The documents are written here from the standards' fields, in the shapes of tests/test_zones.py. The sun and the
local time are stand-ins: the zone's local time is UTC+2 (Helsinki in winter), and the sun events are fixed local
times, BMCT 07:00, SR 08:00, SS 16:00, EECT 17:00, i.e. 05:00, 06:00, 14:00, 15:00 UTC. 2026-12-21 is a Monday.
"""

from __future__ import annotations

import datetime as dt
import json
from pathlib import Path
from typing import Any

import geopandas as gpd
import pytest
from pyproj import CRS, Transformer

from bvlos.cli import EXIT_INPUT, main
from bvlos.errors import DataWarning
from bvlos.grid import Grid
from bvlos.ingest.nofly import rasterize_nofly
from bvlos.ingest.timedzones import rasterize_timed_zones
from bvlos.io.zones import read_zones
from bvlos.schedules import ActivePeriod, DailyPeriod, DayTime, ZoneSchedule, schedule_of
from conftest import OK_MISSION, cell_lonlat, write_small_area
from readers import read_zones_ruled

UTC = dt.UTC
LOCAL = dt.timezone(dt.timedelta(hours=2))
SUN_LOCAL = {"BMCT": (7, 0), "SR": (8, 0), "SS": (16, 0), "EECT": (17, 0)}
LON, LAT = 24.94, 60.17


def local_to_utc(text: str, day: dt.date, lon: float, lat: float) -> dt.datetime:
    """Stand-in: the zone's local time is UTC+2 all year."""
    return dt.datetime.combine(day, dt.time.fromisoformat(text), tzinfo=LOCAL).astimezone(UTC)


def sun_events(lon: float, lat: float, day: dt.date) -> dict[str, dt.datetime | None]:
    return {k: dt.datetime.combine(day, dt.time(h, m), tzinfo=LOCAL).astimezone(UTC) for k, (h, m) in SUN_LOCAL.items()}


def polar_night(lon: float, lat: float, day: dt.date) -> dict[str, dt.datetime | None]:
    """Stand-in for a day without sunrise or twilight."""
    return dict.fromkeys(SUN_LOCAL)


def utc(text: str) -> dt.datetime:
    return dt.datetime.fromisoformat(text).replace(tzinfo=UTC)


# ------------------------------------------------------------------------------ documents
POLY = [[[24.93, 60.16], [24.95, 60.16], [24.95, 60.18], [24.93, 60.18], [24.93, 60.16]]]


def ed269_zone(ident: str, applicability: list[dict[str, Any]]) -> dict[str, Any]:
    volume = {
        "uomDimensions": "M",
        "lowerLimit": 0,
        "lowerVerticalReference": "AGL",
        "upperLimit": 120,
        "upperVerticalReference": "AGL",
        "horizontalProjection": {"type": "Polygon", "coordinates": POLY},
    }
    return {
        "identifier": ident,
        "country": "FIN",
        "name": ident,
        "type": "COMMON",
        "restriction": "PROHIBITED",
        "reason": ["OTHER"],
        "applicability": applicability,
        "zoneAuthority": [{"name": "Traficom", "purpose": "AUTHORIZATION"}],
        "geometry": [volume],
    }


def ed318_feature(ident: str, applicability: list[dict[str, Any]] | None) -> dict[str, Any]:
    props: dict[str, Any] = {
        "identifier": ident,
        "country": "FIN",
        "name": [{"text": ident, "lang": "en-GB"}],
        "type": "PROHIBITED",
        "variant": "COMMON",
        "zoneAuthority": [{"purpose": "AUTHORIZATION"}],
    }
    if applicability is not None:
        props["limitedApplicability"] = applicability
    layer = {"upper": 120, "upperReference": "AGL", "lower": 0, "lowerReference": "AGL", "uom": "m"}
    return {
        "type": "Feature",
        "id": ident,
        "properties": props,
        "geometry": {"type": "Polygon", "coordinates": POLY, "layer": layer},
    }


ED269_ZONES = [
    ed269_zone("PERM", [{"permanent": "YES"}]),
    ed269_zone(
        "DATED",
        [{"permanent": "NO", "startDateTime": "2026-12-21T10:00:00Z", "endDateTime": "2026-12-23T10:00:00+02:00"}],
    ),
    ed269_zone(
        "NIGHTMON",  # Monday 22:00 UTC to Tuesday 06:00 UTC, and every day 12:00-13:00 at +02:00 (10-11 UTC)
        [
            {
                "permanent": "NO",
                "schedule": [
                    {"day": ["MON"], "startTime": "22:00:00.00Z", "endTime": "06:00:00.00Z"},
                    {"day": ["ANY"], "startTime": "12:00:00.00+0200", "endTime": "13:00:00.00+0200"},
                ],
            }
        ],
    ),
    ed269_zone(  # local time (no offset): 09-17 local = 07-15 UTC at weekends
        "WEEKEND",
        [{"permanent": "NO", "schedule": [{"day": ["SAT", "SUN"], "startTime": "09:00", "endTime": "17:00"}]}],
    ),
]

ED318_FEATURES = [
    ed318_feature("ALWAYS", None),
    ed318_feature("DARK", [{"schedule": [{"day": ["ANY"], "startEvent": "SS", "endEvent": "SR"}]}]),
    ed318_feature(  # Monday and Wednesday of one week, 08:00 UTC to the end of evening civil twilight (15:00 UTC)
        "WEEK",
        [
            {
                "startDateTime": "2026-12-21T00:00:00Z",
                "endDateTime": "2026-12-28T00:00:00Z",
                "schedule": [{"day": ["MON", "WED"], "startTime": "08:00Z", "endEvent": "EECT"}],
            }
        ],
    ),
    ed318_feature(  # a dated window in local time (no offset): 10:00-12:00 local = 08:00-10:00 UTC
        "LOCALDATE", [{"startDateTime": "2026-12-24T10:00:00", "endDateTime": "2026-12-24T12:00:00"}]
    ),
    ed318_feature(  # Fridays from 20:00 local to the end of the local day (24:00): 18:00-22:00 UTC
        "EVENING", [{"schedule": [{"day": ["FRI"], "startTime": "20:00", "endTime": "24:00"}]}]
    ),
    ed318_feature(  # a time and an event for one bound: their union, from sunrise (06:00 UTC) to 10:00 UTC
        "EITHER", [{"schedule": [{"day": ["TUE"], "startTime": "09:00Z", "startEvent": "SR", "endTime": "10:00Z"}]}]
    ),
]


def write(tmp_path: Path, name: str, doc: Any) -> Path:
    path = tmp_path / name
    path.write_text(json.dumps(doc))
    return path


@pytest.fixture
def schedules(tmp_path: Path) -> dict[str, ZoneSchedule]:
    # a time without an offset is local time; ED269TimeType wants one: a deviation, read exactly, with a warning
    with pytest.warns(DataWarning, match=r"ED-269 schema.*features\[3\].*startTime.*'09:00'"):
        ed269 = read_zones_ruled(write(tmp_path, "ed269.json", {"title": "t", "features": ED269_ZONES}))
    ed318 = read_zones_ruled(
        write(tmp_path, "ed318.geojson", {"type": "FeatureCollection", "metadata": {}, "features": ED318_FEATURES})
    )
    out = {}
    for zones in (ed269, ed318):
        assert zones["blocks"].all()  # by their kind; when, the schedule says
        out.update({str(i): schedule_of(s) for i, s in zip(zones["identifier"], zones["schedule"], strict=True)})
    return out


CASES = [
    ("PERM", "2026-12-21T03:00", True),
    ("ALWAYS", "2030-01-01T00:00", True),
    ("DATED", "2026-12-21T09:59", False),
    ("DATED", "2026-12-21T10:00", True),
    ("DATED", "2026-12-23T07:59", True),
    ("DATED", "2026-12-23T08:00", False),  # 10:00+02:00
    ("NIGHTMON", "2026-12-21T21:59", False),
    ("NIGHTMON", "2026-12-21T22:00", True),
    ("NIGHTMON", "2026-12-22T05:59", True),  # Tuesday morning: the Monday period crosses midnight
    ("NIGHTMON", "2026-12-22T06:00", False),
    ("NIGHTMON", "2026-12-22T22:30", False),  # Tuesday night
    ("NIGHTMON", "2026-12-24T10:30", True),  # ANY day, 12:30+02:00
    ("NIGHTMON", "2026-12-24T11:00", False),
    ("WEEKEND", "2026-12-26T06:59", False),  # Saturday 08:59 local
    ("WEEKEND", "2026-12-26T07:00", True),
    ("WEEKEND", "2026-12-27T14:59", True),  # Sunday
    ("WEEKEND", "2026-12-28T10:00", False),  # Monday
    ("DARK", "2026-12-21T13:59", False),
    ("DARK", "2026-12-21T14:00", True),  # sunset 16:00 local
    ("DARK", "2026-12-22T05:59", True),
    ("DARK", "2026-12-22T06:00", False),  # the next sunrise
    ("WEEK", "2026-12-21T07:59", False),
    ("WEEK", "2026-12-21T08:00", True),
    ("WEEK", "2026-12-21T14:59", True),
    ("WEEK", "2026-12-21T15:00", False),  # EECT 17:00 local
    ("WEEK", "2026-12-22T10:00", False),  # Tuesday
    ("WEEK", "2026-12-23T12:00", True),  # Wednesday
    ("WEEK", "2026-12-28T12:00", False),  # a Monday after the dated window
    ("LOCALDATE", "2026-12-24T07:59", False),
    ("LOCALDATE", "2026-12-24T08:00", True),
    ("LOCALDATE", "2026-12-24T09:59", True),
    ("LOCALDATE", "2026-12-24T10:00", False),
    ("EVENING", "2026-12-25T17:59", False),
    ("EVENING", "2026-12-25T18:00", True),
    ("EVENING", "2026-12-25T21:59", True),
    ("EVENING", "2026-12-25T22:00", False),
    ("EVENING", "2026-12-24T19:00", False),  # Thursday
    ("EITHER", "2026-12-22T05:59", False),
    ("EITHER", "2026-12-22T06:00", True),  # sunrise, before the 09:00Z start time
    ("EITHER", "2026-12-22T09:59", True),
    ("EITHER", "2026-12-22T10:00", False),
    ("EITHER", "2026-12-21T07:00", False),  # Monday
]


@pytest.mark.parametrize(("ident", "when", "active"), CASES)
def test_active_or_not(schedules: dict[str, ZoneSchedule], ident: str, when: str, active: bool) -> None:
    t = utc(when)
    got = schedules[ident].active_intervals(
        t - dt.timedelta(days=1), t + dt.timedelta(days=1), local_to_utc, sun_events, LON, LAT
    )
    assert any(a <= t < b for a, b in got) == active, got


def test_intervals_are_merged_and_clipped(schedules: dict[str, ZoneSchedule]) -> None:
    got = schedules["DARK"].active_intervals(
        utc("2026-12-21T12:00"), utc("2026-12-23T12:00"), local_to_utc, sun_events, LON, LAT
    )
    assert got == [
        (utc("2026-12-21T14:00"), utc("2026-12-22T06:00")),
        (utc("2026-12-22T14:00"), utc("2026-12-23T06:00")),
    ]
    window = (utc("2026-12-21T00:00"), utc("2026-12-22T00:00"))
    assert schedules["PERM"].active_intervals(*window, local_to_utc, sun_events, LON, LAT) == [window]
    assert schedules["PERM"].permanent and schedules["ALWAYS"].permanent
    assert schedules["DATED"].active_intervals(*window, local_to_utc, sun_events, LON, LAT) == [
        (utc("2026-12-21T10:00"), window[1])
    ]


def test_a_sun_event_that_does_not_happen_widens_the_period_to_the_local_day() -> None:
    day_only = ZoneSchedule((ActivePeriod(daily=(DailyPeriod(("ANY",), DayTime(event="SR"), DayTime(event="SS")),)),))
    window = (utc("2026-12-21T00:00"), utc("2026-12-22T00:00"))
    assert day_only.active_intervals(*window, local_to_utc, sun_events, LON, LAT) == [
        (utc("2026-12-21T06:00"), utc("2026-12-21T14:00"))
    ]
    # no sunrise, no sunset: the whole local day (00:00+02:00 = 22:00 UTC the day before), the safe side
    assert day_only.active_intervals(*window, local_to_utc, polar_night, LON, LAT) == [window]


def test_schedule_json_round_trip(schedules: dict[str, ZoneSchedule]) -> None:
    for schedule in schedules.values():
        assert ZoneSchedule.from_json(schedule.to_json()) == schedule
    assert schedules["NIGHTMON"].to_dict()["periods"][0]["daily"][1] == {
        "days": ["ANY"],
        "start": "12:00+02:00",
        "end": "13:00+02:00",
    }
    assert schedules["WEEKEND"].to_dict()["periods"][0]["daily"][0]["start"] == "09:00"  # local time


def test_the_zone_table_keeps_its_schedules_through_parquet(tmp_path: Path) -> None:
    zones = read_zones_ruled(write(tmp_path, "ed269.json", {"features": ED269_ZONES[:3]}))
    zones.to_parquet(tmp_path / "z.parquet")  # as the stage cache stores read.zones
    back = gpd.read_parquet(tmp_path / "z.parquet")
    assert [schedule_of(v) for v in back["schedule"]] == [schedule_of(v) for v in zones["schedule"]]
    assert zones["schedule"].iloc[0] is None and schedule_of(back["schedule"].iloc[0]).permanent  # NaN from parquet


def test_a_timed_zone_is_not_in_the_nofly_layer_but_has_its_cubes(tmp_path: Path) -> None:
    zones = read_zones_ruled(write(tmp_path, "ed269.json", {"features": [ED269_ZONES[0], ED269_ZONES[1]]}))
    x, y = Transformer.from_crs("EPSG:4326", "EPSG:32635", always_xy=True).transform(LON, LAT)
    grid = Grid.from_bounds((x - 50, y - 50, x + 50, y + 50), CRS.from_epsg(32635), 10.0, 40.0)
    assert rasterize_nofly(zones, grid).all()  # PERM
    assert not rasterize_nofly(zones.iloc[[1]], grid).any()  # DATED: timed, left out
    assert rasterize_nofly(zones.iloc[[1]], grid, timed=True).all()
    cubes = rasterize_timed_zones(zones, grid)
    assert cubes is not None
    indptr, flat = cubes
    assert indptr.tolist() == [0, grid.levels * grid.height * grid.width]  # the one timed zone covers the box
    assert flat.tolist() == list(range(grid.levels * grid.height * grid.width))


# ------------------------------------------------------------------------------ deviations: read exactly, a warning
def test_deviations_are_read_with_a_warning(tmp_path: Path) -> None:
    zone = ed269_zone(
        "LOOSE", [{"permanent": "no", "schedule": [{"day": ["mon"], "startTime": "17:00+02:00", "endTime": "18:00Z"}]}]
    )
    with pytest.warns(DataWarning, match="do not conform to the ED-269 schema.*permanent: 'no'"):
        zones = read_zones_ruled(write(tmp_path, "loose.json", {"features": [zone]}))
    got = schedule_of(zones["schedule"].iloc[0])
    assert got == ZoneSchedule(
        (ActivePeriod(daily=(DailyPeriod(("MON",), DayTime(17 * 3600, 7200), DayTime(18 * 3600, 0)),)),)
    )


# ------------------------------------------------------------------------------ structural problems: exit 2
def _bad_ed269(schedule: dict[str, Any]) -> dict[str, Any]:
    return {"features": [ed269_zone("BAD1", [{"permanent": "NO", "schedule": [schedule]}])]}


def _bad_ed318(applicability: list[dict[str, Any]]) -> dict[str, Any]:
    return {"type": "FeatureCollection", "metadata": {}, "features": [ed318_feature("BAD2", applicability)]}


def _plain(props: dict[str, Any]) -> dict[str, Any]:
    corners = [cell_lonlat(c, r) for c, r in [(16.2, 15.2), (19.5, 15.2), (19.5, 19.5), (16.2, 19.5), (16.2, 15.2)]]
    geometry = {"type": "Polygon", "coordinates": [[list(p) for p in corners]]}
    return {"type": "FeatureCollection", "features": [{"type": "Feature", "properties": props, "geometry": geometry}]}


BAD = [
    (
        _bad_ed269({"day": ["MON"], "startTime": "25:99", "endTime": "18:00Z"}),
        "zone 0 (BAD1) applicability[0].schedule[0].startTime: '25:99' is not a time of day",
    ),
    (
        _bad_ed269({"day": ["MON"], "startTime": "08:00Z", "endTime": "soon"}),
        "zone 0 (BAD1) applicability[0].schedule[0].endTime: 'soon' is not a time",
    ),
    (
        _bad_ed269({"day": ["MONDAY"], "startTime": "08:00Z", "endTime": "18:00Z"}),
        "zone 0 (BAD1) applicability[0].schedule[0].day[0]: 'MONDAY' is not a valid WeekDateType; use MON",
    ),
    (
        {"features": [ed269_zone("BAD1", [{"permanent": "MAYBE"}])]},
        "zone 0 (BAD1) applicability[0].permanent: 'MAYBE' is not a valid YESNO",
    ),
    (
        _bad_ed318([{"schedule": [{"day": ["ANY"], "startEvent": "NOON", "endTime": "18:00Z"}]}]),
        "feature 0 (BAD2) limitedApplicability[0].schedule[0].startEvent: 'NOON' is not a valid CodeDaylightEventType",
    ),
    (
        _bad_ed318([{"schedule": [{"day": ["ANY"], "startTime": "08:00+25:00"}]}]),
        "feature 0 (BAD2) limitedApplicability[0].schedule[0].startTime: the offset '+25:00' of '08:00+25:00' is not",
    ),
    (
        _bad_ed318([{"startDateTime": "yesterday"}]),
        "feature 0 (BAD2) limitedApplicability[0].startDateTime: 'yesterday' is not an RFC 3339 date-time",
    ),
    (
        {"type": "FeatureCollection", "metadata": {}, "features": [{**ed318_feature("BAD3", None), "geometry": None}]},
        "feature 0 (BAD3): has no geometry",
    ),
    (
        _plain({"name": "fair", "timeBegin": "2026-12-24T10:00:00Z", "timeEnd": "someday"}),
        "zone 'fair': timeEnd: 'someday' is not an RFC 3339 date-time",
    ),
]


@pytest.mark.parametrize(("doc", "message"), BAD)
def test_structural_problems_exit_2_in_one_line(
    tmp_path: Path, capsys: pytest.CaptureFixture[str], doc: dict[str, Any], message: str
) -> None:
    area = write_small_area(tmp_path / "area", [OK_MISSION])
    (tmp_path / "area" / "nofly.geojson").write_text(json.dumps(doc))
    assert main(["-q", "layers", str(area), "--out", str(tmp_path / "out")]) == EXIT_INPUT
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1, err
    assert err[0].startswith("bvlos: error: ") and "nofly.geojson: " in err[0] and message in err[0], err[0]
    assert not (tmp_path / "out").exists()


# ------------------------------------------------------------------------------ plain files, real data
def test_plain_start_end(tmp_path: Path) -> None:
    doc = _plain({"name": "fair", "start": "2026-12-24T10:00:00+02:00", "end": ""})
    zones = read_zones_ruled(write(tmp_path, "fair.geojson", doc))
    assert schedule_of(zones["schedule"].iloc[0]) == ZoneSchedule((ActivePeriod(utc("2026-12-24T08:00"), None),))
    plain = read_zones_ruled(write(tmp_path, "plain.geojson", _plain({"name": "always"})))
    assert plain["schedule"].tolist() == [None]


def test_time_columns_named_in_no_fly(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    """``[no_fly] start_column`` / ``end_column`` name the columns of a plain file; a missing one is exit 2."""
    doc = _plain({"name": "fair", "valid_from": "2026-12-24T10:00:00+02:00", "valid_to": "2026-12-24T12:00:00Z"})
    path = write(tmp_path, "fair.geojson", doc)
    zones = read_zones(path, time_columns=("valid_from", "valid_to"))
    assert schedule_of(zones["schedule"].iloc[0]) == ZoneSchedule(
        (ActivePeriod(utc("2026-12-24T08:00"), utc("2026-12-24T12:00")),)
    )
    assert read_zones(path)["schedule"].tolist() == [None]  # not the default names: always
    area = write_small_area(tmp_path / "area", [OK_MISSION], extra='[no_fly]\nstart_column = "opens"\n')
    area.write_text(area.read_text().replace('no_fly = ["nofly.geojson"]', f'no_fly = ["{path}"]'))
    assert main(["route", str(area), "--out", str(tmp_path / "o")]) == EXIT_INPUT
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "start_column 'opens' is not a column of the file" in err[0], err


@pytest.mark.realdata
def test_finnish_temporary_zones_read_with_their_windows(real_data: Path) -> None:
    zones = read_zones_ruled(real_data / "finland" / "zones_temporary_2019.geojson")
    windows = {}
    for name, text in zip(zones["name"], zones["schedule"], strict=True):
        (period,) = schedule_of(text).periods
        windows[name] = (period.start, period.end)
    assert windows == {
        "EFR442": (utc("2019-06-17T05:00"), utc("2019-06-27T17:00")),
        "EFR444": (utc("2019-06-26T09:00"), utc("2019-07-01T21:00")),
        "EFR445": (utc("2019-06-20T09:00"), utc("2019-06-23T12:00")),
    }
    efr442 = schedule_of(zones["schedule"].iloc[0])
    got = efr442.active_intervals(utc("2019-06-27T00:00"), utc("2019-06-28T00:00"), local_to_utc, sun_events, 25, 60)
    assert got == [(utc("2019-06-27T00:00"), utc("2019-06-27T17:00"))]
