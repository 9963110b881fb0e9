"""Sun events and local time (bvlos.suntime): time zones, BMCT/SR/SS/EECT against an independent implementation
of NOAA's solar equations written here, the polar cases, and schedule clock times with daylight saving."""

from __future__ import annotations

import datetime as dt
from math import acos, asin, cos, degrees, radians, sin, tan
from zoneinfo import ZoneInfo

import pytest

from bvlos.errors import InputError
from bvlos.suntime import (
    SunCase,
    nautical_time_zone,
    parse_schedule_time,
    schedule_time_utc,
    sun_events,
    time_zone,
)

UTC = dt.UTC
HELSINKI = (60.17, 24.94)
MONACO = (43.73, 7.42)
UTSJOKI = (69.9, 27.0)
WINTER, SUMMER = dt.date(2026, 12, 21), dt.date(2026, 6, 21)
TWO_MINUTES = dt.timedelta(minutes=2)


# --- NOAA's solar equations (the NOAA solar calculator spreadsheet), written apart from astral --------------------

J2000 = dt.datetime(2000, 1, 1, 12, tzinfo=UTC)  # Julian day 2451545.0


def _noaa_sun(t: dt.datetime) -> tuple[float, float]:
    """The sun's declination (degrees) and the equation of time (minutes) at the instant ``t``."""
    jc = (t - J2000).total_seconds() / 86400.0 / 36525.0  # Julian century
    l0 = (280.46646 + jc * (36000.76983 + jc * 0.0003032)) % 360.0  # geometric mean longitude
    m = 357.52911 + jc * (35999.05029 - 0.0001537 * jc)  # geometric mean anomaly
    e = 0.016708634 - jc * (0.000042037 + 0.0000001267 * jc)  # eccentricity of the orbit
    centre = (
        sin(radians(m)) * (1.914602 - jc * (0.004817 + 0.000014 * jc))
        + sin(radians(2 * m)) * (0.019993 - 0.000101 * jc)
        + sin(radians(3 * m)) * 0.000289
    )
    omega = 125.04 - 1934.136 * jc
    apparent = l0 + centre - 0.00569 - 0.00478 * sin(radians(omega))  # apparent longitude
    mean_obliquity = 23 + (26 + (21.448 - jc * (46.815 + jc * (0.00059 - jc * 0.001813))) / 60) / 60
    obliquity = mean_obliquity + 0.00256 * cos(radians(omega))
    declination = degrees(asin(sin(radians(obliquity)) * sin(radians(apparent))))
    y = tan(radians(obliquity / 2)) ** 2
    eot = 4 * degrees(
        y * sin(2 * radians(l0))
        - 2 * e * sin(radians(m))
        + 4 * e * y * sin(radians(m)) * cos(2 * radians(l0))
        - 0.5 * y * y * sin(4 * radians(l0))
        - 1.25 * e * e * sin(2 * radians(m))
    )
    return declination, eot


def noaa(lat: float, lon: float, day: dt.date, zone: dt.tzinfo, zenith: float) -> tuple[object, dt.datetime, object]:
    """(rising, noon, setting) through ``zenith`` degrees on the local date ``day``, UTC; a rising or setting the
    sun never makes is ``"always"`` (the sun stays above) or ``"never"`` (it stays below). Each time is solved by
    evaluating the equations at the previous estimate (three rounds)."""
    utc_date = dt.datetime.combine(day, dt.time(12), tzinfo=zone).astimezone(UTC).date()
    midnight = dt.datetime.combine(utc_date, dt.time(0), tzinfo=UTC)
    noon = midnight + dt.timedelta(hours=12)
    for _ in range(3):
        noon = midnight + dt.timedelta(minutes=720 - 4 * lon - _noaa_sun(noon)[1])
    out: list[object] = []
    for sign in (-1, 1):
        t: object = noon
        for _ in range(3):
            assert isinstance(t, dt.datetime)
            declination, eot = _noaa_sun(t)
            x = cos(radians(zenith)) / (cos(radians(lat)) * cos(radians(declination))) - tan(radians(lat)) * tan(
                radians(declination)
            )
            if abs(x) > 1:
                t = "never" if x > 1 else "always"
                break
            t = midnight + dt.timedelta(minutes=720 - 4 * lon - eot + sign * 4 * degrees(acos(x)))
        out.append(t)
    return out[0], noon, out[1]


SUNRISE_ZENITH, CIVIL_ZENITH = 90.833, 96.0


# --- time zones ---------------------------------------------------------------------------------------------------


@pytest.mark.parametrize(
    ("position", "name"),
    [(HELSINKI, "Europe/Helsinki"), (MONACO, "Europe/Monaco"), (UTSJOKI, "Europe/Helsinki")],
)
def test_time_zone_of_a_position(position: tuple[float, float], name: str) -> None:
    assert time_zone(*position) == ZoneInfo(name)


def test_time_zone_at_sea_is_the_nautical_zone_of_the_longitude() -> None:
    # mid-Atlantic, 0° N 30° W: UTC-2, the tz database's Etc/GMT+2 (POSIX sign)
    assert time_zone(0.0, -30.0) == ZoneInfo("Etc/GMT+2") == nautical_time_zone(-30.0)
    assert dt.datetime(2026, 6, 21, 12, tzinfo=time_zone(0.0, -30.0)).utcoffset() == dt.timedelta(hours=-2)


@pytest.mark.parametrize(
    ("lon", "name"),
    [(0.0, "Etc/GMT"), (7.4, "Etc/GMT"), (7.5, "Etc/GMT-1"), (-7.5, "Etc/GMT+1"), (45.0, "Etc/GMT-3"),
     (-172.6, "Etc/GMT+12"), (180.0, "Etc/GMT-12"), (-180.0, "Etc/GMT+12")],
)  # fmt: skip
def test_nautical_time_zone(lon: float, name: str) -> None:
    assert nautical_time_zone(lon) == ZoneInfo(name)


@pytest.mark.parametrize(("lat", "lon"), [(91.0, 0.0), (0.0, 181.0), (float("nan"), 0.0)])
def test_a_position_out_of_range_is_an_input_error(lat: float, lon: float) -> None:
    with pytest.raises(InputError, match="is not a WGS 84 position"):
        time_zone(lat, lon)
    with pytest.raises(InputError, match="is not a WGS 84 position"):
        sun_events(lat, lon, WINTER)


# --- sun events against NOAA --------------------------------------------------------------------------------------


@pytest.mark.parametrize(("position", "day"), [(HELSINKI, WINTER), (HELSINKI, SUMMER), (MONACO, SUMMER)])
def test_sunrise_and_sunset_match_noaa_within_two_minutes(position: tuple[float, float], day: dt.date) -> None:
    events = sun_events(*position, day)
    rise, noon, set_ = noaa(*position, day, time_zone(*position), SUNRISE_ZENITH)
    assert isinstance(rise, dt.datetime) and isinstance(set_, dt.datetime)
    assert abs(events.sr - rise) < TWO_MINUTES
    assert abs(events.ss - set_) < TWO_MINUTES
    assert abs(events.noon - noon) < TWO_MINUTES
    assert events.daylight is SunCase.CROSSES and events.twilight is SunCase.CROSSES
    for moment in (events.bmct, events.sr, events.ss, events.eect, events.noon):
        assert moment.tzinfo is UTC


def test_helsinki_events_read_as_local_clock_times() -> None:
    # hand-checkable: Helsinki's shortest day 09:24-15:12 EET, its longest 03:54-22:50 EEST (±1 min)
    zone = ZoneInfo("Europe/Helsinki")
    winter, summer = sun_events(*HELSINKI, WINTER), sun_events(*HELSINKI, SUMMER)
    assert winter.sr.astimezone(zone).strftime("%H:%M") in {"09:23", "09:24", "09:25"}
    assert winter.ss.astimezone(zone).strftime("%H:%M") in {"15:11", "15:12", "15:13"}
    assert summer.sr.astimezone(zone).strftime("%H:%M") in {"03:53", "03:54", "03:55"}
    assert summer.ss.astimezone(zone).strftime("%H:%M") in {"22:48", "22:49", "22:50"}


@pytest.mark.parametrize(("position", "day"), [(HELSINKI, WINTER), (MONACO, SUMMER), (UTSJOKI, WINTER)])
def test_civil_twilight_matches_noaa_within_two_minutes(position: tuple[float, float], day: dt.date) -> None:
    events = sun_events(*position, day)
    begin, _, end = noaa(*position, day, time_zone(*position), CIVIL_ZENITH)
    assert isinstance(begin, dt.datetime) and isinstance(end, dt.datetime)
    assert abs(events.bmct - begin) < TWO_MINUTES
    assert abs(events.eect - end) < TWO_MINUTES
    assert events.twilight is SunCase.CROSSES


def test_helsinki_midsummer_twilight_grazes_minus_six_degrees() -> None:
    # the sun bottoms out at -6.4° at midnight: astral's 0.055° of refraction at -6° (20.774"/tan 6°), which
    # NOAA's 96° leaves out, moves BMCT and EECT by 3 min; with it, NOAA agrees to the second
    events = sun_events(*HELSINKI, SUMMER)
    zone = time_zone(*HELSINKI)
    begin, _, end = noaa(*HELSINKI, SUMMER, zone, CIVIL_ZENITH)
    assert isinstance(begin, dt.datetime) and isinstance(end, dt.datetime)
    assert dt.timedelta(minutes=2) < begin - events.bmct < dt.timedelta(minutes=4)
    assert dt.timedelta(minutes=2) < events.eect - end < dt.timedelta(minutes=4)
    begin, _, end = noaa(*HELSINKI, SUMMER, zone, 96.0 + 20.774 / tan(radians(6.0)) / 3600.0)
    assert isinstance(begin, dt.datetime) and isinstance(end, dt.datetime)
    assert abs(events.bmct - begin) < dt.timedelta(seconds=5)
    assert abs(events.eect - end) < dt.timedelta(seconds=5)
    # EECT falls after local midnight: it belongs to the solar day of 21 June all the same
    assert events.eect.astimezone(zone).date() == dt.date(2026, 6, 22)


# --- the polar cases ----------------------------------------------------------------------------------------------


def test_polar_night_sunrise_and_sunset_are_the_solar_noon() -> None:
    events = sun_events(*UTSJOKI, WINTER)
    rise, noon, set_ = noaa(*UTSJOKI, WINTER, time_zone(*UTSJOKI), SUNRISE_ZENITH)
    assert rise == set_ == "never"  # NOAA: the sun stays below the horizon all day
    assert events.daylight is SunCase.NEVER_ABOVE
    assert events.sr == events.ss == events.noon
    assert abs(events.noon - noon) < TWO_MINUTES
    # there is civil twilight around that noon (the sun reaches -3.3°)
    assert events.twilight is SunCase.CROSSES
    assert events.bmct < events.sr and events.ss < events.eect


def test_midnight_sun_events_are_the_solar_midnights() -> None:
    events = sun_events(*UTSJOKI, SUMMER)
    rise, noon, set_ = noaa(*UTSJOKI, SUMMER, time_zone(*UTSJOKI), SUNRISE_ZENITH)
    assert rise == set_ == "always"  # NOAA: the sun stays above the horizon all day
    twelve_hours = dt.timedelta(hours=12)
    assert events.daylight is SunCase.ALWAYS_ABOVE and events.twilight is SunCase.ALWAYS_ABOVE
    assert events.bmct == events.sr == events.noon - twelve_hours
    assert events.eect == events.ss == events.noon + twelve_hours
    assert abs(events.noon - noon) < TWO_MINUTES
    # the days join: this day's SS is the next day's SR (to the minute: the noon drifts by seconds a day)
    following = sun_events(*UTSJOKI, SUMMER + dt.timedelta(days=1))
    assert abs(following.sr - events.ss) < dt.timedelta(minutes=1)


@pytest.mark.parametrize("position", [HELSINKI, UTSJOKI, (-77.85, 166.67)])
def test_events_are_ordered_every_day_of_a_year(position: tuple[float, float]) -> None:
    # Helsinki (white nights), Utsjoki (both polar cases), McMurdo Station (south: the seasons swap)
    cases = set()
    for k in range(365):
        e = sun_events(*position, dt.date(2026, 1, 1) + dt.timedelta(days=k))
        assert e.bmct <= e.sr <= e.noon <= e.ss <= e.eect
        assert e.eect - e.bmct <= dt.timedelta(hours=24, seconds=1)
        cases.add(e.daylight)
    expected = {SunCase.CROSSES} if position == HELSINKI else set(SunCase)
    assert cases == expected


def test_event_by_name() -> None:
    events = sun_events(*MONACO, SUMMER)
    assert [events.event(n) for n in ("BMCT", "SR", "SS", "EECT")] == [events.bmct, events.sr, events.ss, events.eect]
    with pytest.raises(ValueError, match="unknown sun event 'NOON'"):
        events.event("NOON")
    with pytest.raises(TypeError):
        sun_events(*MONACO, dt.datetime(2026, 6, 21, 12))


# --- schedule times -----------------------------------------------------------------------------------------------


def test_local_time_follows_daylight_saving() -> None:
    zone = time_zone(*HELSINKI)
    assert schedule_time_utc("17:00", dt.date(2026, 1, 15), zone) == dt.datetime(2026, 1, 15, 15, tzinfo=UTC)
    assert schedule_time_utc("17:00", dt.date(2026, 7, 15), zone) == dt.datetime(2026, 7, 15, 14, tzinfo=UTC)


@pytest.mark.parametrize(
    ("text", "expected"),
    [
        ("17:00Z", dt.datetime(2026, 1, 15, 17, tzinfo=UTC)),
        ("17:00z", dt.datetime(2026, 1, 15, 17, tzinfo=UTC)),
        ("17:00+0200", dt.datetime(2026, 1, 15, 15, tzinfo=UTC)),
        ("17:00:00.00+02:00", dt.datetime(2026, 1, 15, 15, tzinfo=UTC)),
        ("17:00:30.5-05:30", dt.datetime(2026, 1, 15, 22, 30, 30, 500000, tzinfo=UTC)),
        ("00:00:00.00Z", dt.datetime(2026, 1, 15, tzinfo=UTC)),
        ("24:00Z", dt.datetime(2026, 1, 16, tzinfo=UTC)),
        ("24:00", dt.datetime(2026, 1, 15, 22, tzinfo=UTC)),  # Helsinki's midnight, EET
    ],
)
def test_schedule_times_with_and_without_offsets(text: str, expected: dt.datetime) -> None:
    # an offset names the instant whatever the zone; the date is read in that offset
    assert schedule_time_utc(text, dt.date(2026, 1, 15), time_zone(*HELSINKI)) == expected


def test_the_spring_gap_and_the_autumn_fold_resolve_to_the_widest_period() -> None:
    zone = ZoneInfo("Europe/Helsinki")
    # 29 March 2026: 03:00 EET -> 04:00 EEST, so 03:30 never shows: it is 00:30Z (EEST) or 01:30Z (EET)
    gap = parse_schedule_time("03:30")
    assert gap.at(dt.date(2026, 3, 29), zone) == dt.datetime(2026, 3, 29, 0, 30, tzinfo=UTC)
    assert gap.at(dt.date(2026, 3, 29), zone, later=True) == dt.datetime(2026, 3, 29, 1, 30, tzinfo=UTC)
    # 25 October 2026: 04:00 EEST -> 03:00 EET, so 03:30 shows twice: 00:30Z and 01:30Z
    fold = parse_schedule_time("03:30")
    assert fold.at(dt.date(2026, 10, 25), zone) == dt.datetime(2026, 10, 25, 0, 30, tzinfo=UTC)
    assert fold.at(dt.date(2026, 10, 25), zone, later=True) == dt.datetime(2026, 10, 25, 1, 30, tzinfo=UTC)
    # an ordinary time has one instant either way
    plain = parse_schedule_time("12:00")
    assert plain.at(dt.date(2026, 10, 25), zone) == plain.at(dt.date(2026, 10, 25), zone, later=True)


@pytest.mark.parametrize(
    ("text", "problem"),
    [
        ("17", "is not a time"),
        ("5:00", "is not a time"),
        ("17:00 +02:00", "is not a time"),
        ("17:00+2", "is not a time"),
        ("17:00:00.1234567Z", "is not a time"),
        ("17h00", "is not a time"),
        ("25:00", "is out of range"),
        ("24:30", "is out of range"),
        ("12:60", "is out of range"),
        ("12:00:60Z", "is out of range"),
        ("12:00+19:00", "offset out of range"),
        ("12:00+01:60", "offset out of range"),
    ],
)
def test_a_bad_schedule_time_is_one_input_error_naming_it(text: str, problem: str) -> None:
    with pytest.raises(InputError, match=problem) as raised:
        parse_schedule_time(text, where="ed318.json: zone EFP50: startTime")
    message = str(raised.value)
    assert message.startswith(f"ed318.json: zone EFP50: startTime = {text!r}")
    assert "\n" not in message
