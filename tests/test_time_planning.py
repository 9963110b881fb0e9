"""Planning around timed zones (issue 24) on the small area: an ED-269 zone across the straight route, active on
weekdays 10:00-11:00 local (Helsinki, UTC+2 in December), blocks exactly when it is active, ± the 60 s buffer.

The mission flies along row 3 from ground cell (3, 3) to (13, 3) at 20 m; the zone covers ground cells 7..9 of
rows 0..5, so the straight route crosses it and the others go round it (rows 6 and below are free). At the
paper drone's 12 m/s the cruise from the start to the zone's first cell (col 7, 40 m) takes about 3.3 s; the
zone is left after about 6 s.
"""

from __future__ import annotations

import datetime as dt
import json
from dataclasses import replace
from pathlib import Path

import pytest

from bvlos.workflow.area_plan import build_plan_stages, plan_missions
from conftest import OK_MISSION, cell_lonlat, write_small_area

LOCAL = dt.timezone(dt.timedelta(hours=2))
ZONE_COLS, ZONE_ROWS = range(7, 10), range(0, 6)


def ed269_zone_file(path: Path, schedule: list[dict[str, object]] | None) -> Path:
    """One ED-269 zone over ground cells 7..9 × 0..5 of the small area (0 to 120 m AGL)."""
    corners = [cell_lonlat(c, r) for c, r in [(6.6, -0.4), (9.4, -0.4), (9.4, 5.4), (6.6, 5.4), (6.6, -0.4)]]
    applicability = [{"permanent": "YES"}] if schedule is None else [{"permanent": "NO", "schedule": schedule}]
    zone = {
        "identifier": "EFTEST", "country": "FIN", "name": "test zone", "type": "COMMON", "restriction": "PROHIBITED",
        "reason": ["OTHER"], "applicability": applicability,
        "zoneAuthority": [{"name": "Traficom", "purpose": "AUTHORIZATION"}],
        "geometry": [{
            "uomDimensions": "M", "lowerLimit": 0, "lowerVerticalReference": "AGL", "upperLimit": 120,
            "upperVerticalReference": "AGL",
            "horizontalProjection": {"type": "Polygon", "coordinates": [[list(p) for p in corners]]},
        }],
    }  # fmt: skip
    path.write_text(json.dumps({"title": "test", "features": [zone]}))
    return path


#: 10:00-11:00 Helsinki time in December, written in UTC as the ED-269 time type wants it
WEEKDAYS_10_11 = [{"day": ["MON", "TUE", "WED", "THU", "FRI"], "startTime": "08:00:00.00Z", "endTime": "09:00:00.00Z"}]


@pytest.fixture(scope="module")
def stages(tmp_path_factory: pytest.TempPathFactory):
    folder = tmp_path_factory.mktemp("timed")
    area = write_small_area(folder, [OK_MISSION])
    ed269_zone_file(folder / "timed.json", WEEKDAYS_10_11)
    area.write_text(area.read_text().replace('no_fly = ["nofly.geojson"]', 'no_fly = ["timed.json"]'))
    return build_plan_stages(area)


def crosses(result) -> bool:
    cells = result.route.cells
    return bool(any(int(x) in ZONE_COLS and int(y) in ZONE_ROWS for x, y, _ in cells))


def at(day: int, hh: int, mm: int, ss: int = 0) -> dt.datetime:
    return dt.datetime(2026, 12, day, hh, mm, ss, tzinfo=LOCAL)


CASES = [
    # (when, crosses the zone): 24 December 2026 is a Thursday, the 26th a Saturday
    (at(24, 9, 50), True),  # long before it opens
    (at(24, 9, 58, 50), True),  # leaves it about 6 s later, 64 s before it opens: past the 60 s buffer
    (at(24, 9, 59, 30), False),  # would be in it within 60 s of its opening
    (at(24, 10, 30), False),  # active
    (at(24, 10, 59, 30), False),  # closes at 11:00, but the buffer holds it 60 s longer
    (at(24, 11, 1, 5), True),  # closed more than 60 s before the drone arrives (3.3 s after take-off)
    (at(26, 10, 30), True),  # Saturday: the schedule is weekdays only
    (None, False),  # no departure: every timed zone is active
]


@pytest.mark.parametrize(("when", "through"), CASES)
def test_the_zone_blocks_exactly_when_active(stages, when: dt.datetime | None, through: bool) -> None:
    (result,) = plan_missions(replace(stages, at=when))
    assert result.status == "ok", result.reason
    assert crosses(result) is through
    assert result.departure == when
    if when is not None:
        assert result.arrival is not None and result.arrival > when
        assert result.time_s is not None and len(result.time_s) == len(result.flown.points)


def test_timed_zones_are_not_in_the_nofly_layer(stages) -> None:
    assert not stages.layers.nofly.any()
    assert stages.layers.free[:, 0:6, 7:10].any()  # their cubes stay free
    assert stages.timed_zones is not None and len(stages.timed_zones) == 1
    assert stages.layers.timed is not None and stages.layers.timed[1].size > 0


# ------------------------------------------------------------------------------ ED-318: from sunset to sunrise
def ed318_dark_file(path: Path) -> Path:
    """The same footprint as an ED-318 zone active from sunset to the next sunrise (the real sun of the small area,
    60.17° N: on 24 December 2026 sunrise 09:24 and sunset 15:15, Helsinki time)."""
    from test_zone_schedules import ed318_feature

    feature = ed318_feature("DARK", [{"schedule": [{"day": ["ANY"], "startEvent": "SS", "endEvent": "SR"}]}])
    corners = [cell_lonlat(c, r) for c, r in [(6.6, -0.4), (9.4, -0.4), (9.4, 5.4), (6.6, 5.4), (6.6, -0.4)]]
    feature["geometry"]["coordinates"] = [[list(p) for p in corners]]
    path.write_text(json.dumps({"type": "FeatureCollection", "metadata": {}, "features": [feature]}))
    return path


@pytest.fixture(scope="module")
def dark(tmp_path_factory: pytest.TempPathFactory):
    folder = tmp_path_factory.mktemp("dark")
    area = write_small_area(folder, [OK_MISSION])
    ed318_dark_file(folder / "dark.geojson")
    area.write_text(area.read_text().replace('no_fly = ["nofly.geojson"]', 'no_fly = ["dark.geojson"]'))
    return build_plan_stages(area)


@pytest.mark.parametrize(
    ("when", "through", "kind"),
    [
        (at(24, 12, 0), True, "ignored"),  # daylight, and the window (2 h) ends before the sunset
        (at(24, 16, 0), False, "always"),  # after the sunset: active until 09:24 the next day
        (at(24, 8, 30), False, "switching"),  # before the sunrise: active for the first minutes of the window
        (at(24, 9, 30), True, "ignored"),  # after the sunrise (+ 60 s): the window lies in daylight
    ],
)
def test_a_sun_event_zone(dark, when: dt.datetime, through: bool, kind: str) -> None:
    (result,) = plan_missions(replace(dark, at=when))
    assert result.status == "ok", result.reason
    assert crosses(result) is through
    t = result.time
    assert t is not None
    assert {"ignored": (t.always, t.switching) == ((), ()), "always": t.always == (0,),
            "switching": t.switching == (0,)}[kind]  # fmt: skip


def test_waiting_on_the_ground_for_the_zone_to_close(stages) -> None:
    """At 10:59:00 the zone (10:00-11:00) is active for another minute, and the buffer holds it a minute more: with
    ``max_wait_min = 5`` the drone holds 120 s on the ground and flies straight across; without, it goes round."""
    when = at(24, 10, 59)
    (direct,) = plan_missions(replace(stages, at=when))
    assert direct.status == "ok" and not crosses(direct) and direct.time.wait_s == 0.0
    area = stages.area
    waiting = replace(stages, at=when, area=replace(area, flight=replace(area.flight, max_wait_min=5.0)))
    (held,) = plan_missions(waiting)
    assert held.status == "ok" and crosses(held)
    assert held.time.wait_s == pytest.approx(120.0)  # the close at 11:00 plus the 60 s buffer
    assert held.departure == when + dt.timedelta(seconds=120)
    assert held.route.weighted_cost < direct.route.weighted_cost
