"""Sun events and local time at a WGS 84 position: the time zone, ED-318's BMCT/SR/SS/EECT and schedule times.

The base of zone schedules (issue 24): a zone's schedule names clock times (ED-269 ``startTime``/``endTime``,
ED-318 ``startTime``/``endTime``) and sun events (ED-318 ``startEvent``/``endEvent``); this module turns both,
for a position and a local date, into timezone-aware UTC datetimes.

- [`time_zone`][bvlos.suntime.time_zone]: the IANA time zone of a position (``timezonefinder``, its data built
  from the OpenStreetMap time zone boundaries; the tz database from ``tzdata`` through ``zoneinfo``). At sea it
  is the nautical zone ``Etc/GMT±n`` of the longitude ([`nautical_time_zone`][bvlos.suntime.nautical_time_zone]).
- [`sun_events`][bvlos.suntime.sun_events]: BMCT (begin of morning civil twilight, the sun's centre rising
  through 6° below the horizon), SR (sunrise), SS (sunset) and EECT (end of evening civil twilight) of a local
  date, with ``astral`` (NOAA's solar equations; refraction included; the observer at elevation 0).
- [`parse_schedule_time`][bvlos.suntime.parse_schedule_time] and
  [`ScheduleTime.at`][bvlos.suntime.ScheduleTime.at]: a time ``HH:MM[:SS[.f]]`` with an optional ``Z`` or
  ``±hh:mm`` / ``±hhmm`` offset on a local date; without an offset it is the zone's local time, daylight
  saving included.

The events of a local date
--------------------------
The events of the local date ``D`` are those of the solar day around the sun's transit (solar noon) on ``D``:
the rising events (BMCT, SR) before that noon and the setting events (SS, EECT) after it, even when a setting
falls after local midnight (north of about 65° in summer). So ``BMCT <= SR <= noon <= SS <= EECT`` always.

Where the sun does not cross an event's angle on that solar day (``astral`` raises ``ValueError``), the events
are defined by their limits, so that they stay ordered and a period bounded by them means what it should:

- **Always above** the angle (midnight sun for SR/SS; the white nights, no civil darkness, for BMCT/EECT): the
  rising event is the solar midnight before the noon (noon - 12 h) and the setting event the solar midnight
  after it (noon + 12 h). A period SR -> SS lasts the whole solar day (the periods of consecutive days join);
  a night period SS -> next SR is empty.
- **Never above** the angle (polar night for SR/SS; no civil twilight at all for BMCT/EECT): the rising and the
  setting event are both the solar noon. A period SR -> SS is empty (never active); a night period SS -> next
  SR lasts the whole day.

Both are the limits of the events as the days pass into the polar case (the day shrinks to its noon; the night
to its midnight), so the events never jump. Which case applies is decided by the sun's geometric elevation at
the noon and at the midnight after it (against -0.833° for SR/SS, -6° for BMCT/EECT); where ``astral``, whose
refraction puts the angle a few hundredths of a degree elsewhere, finds no crossing although the sun grazes the
angle, the nearer of the two (noon or midnight) decides. [`SunEvents.daylight`][bvlos.suntime.SunEvents.daylight] and
[`SunEvents.twilight`][bvlos.suntime.SunEvents.twilight] say which case applied.

Local clock times
-----------------
A time with ``Z`` or an offset is that instant on the date ``D`` read in its own offset (``01:00Z`` on
2026-12-24 is 2026-12-24T01:00Z, whatever the zone's local date is then). A time without one is the zone's wall
clock on ``D`` (``zoneinfo``). A wall-clock reading that does not exist (the spring-forward gap) or exists twice
(the autumn fold) means two instants; [`ScheduleTime.at`][bvlos.suntime.ScheduleTime.at] takes the earlier one,
or the later one with ``later=True``: a schedule period takes the earlier for its start and the later for its
end, so it covers every instant its clock times can mean (a restriction read on the safe side). ``24:00`` is the
end of the day (00:00 of ``D + 1``).

Notes
-----
The time zone finder is built once per process (about 1 s, its data memory-mapped); a lookup then costs tens of
microseconds. Sun events cost about 0.1 ms per position and date and are cached.
"""

from __future__ import annotations

import datetime as dt
import enum
import math
import re
from dataclasses import dataclass
from functools import lru_cache
from typing import TYPE_CHECKING
from zoneinfo import ZoneInfo, ZoneInfoNotFoundError

from bvlos.errors import InputError

if TYPE_CHECKING:
    from astral import Observer
    from timezonefinder import TimezoneFinder

UTC = dt.UTC

CIVIL_DEPRESSION_DEG = 6.0
"""The sun's depression below the horizon at BMCT and EECT, degrees (civil twilight, ED-318)."""

SUNRISE_DEPRESSION_DEG = 0.833
"""The depression of the sun's centre at SR and SS as the polar cases test it, degrees (the apparent radius
plus the horizon's refraction); ``astral`` computes the events themselves with its own refraction model."""

EVENT_NAMES = ("BMCT", "SR", "SS", "EECT")
"""The ED-318 sun events (``CodeDaylightEventType``), in their order within a day."""


class SunCase(enum.Enum):
    """How the sun stands to an event's angle on a solar day (see the module notes)."""

    CROSSES = "crosses"
    """It rises through the angle before the noon and sets through it after: the events are the crossings."""
    ALWAYS_ABOVE = "always_above"
    """It stays above the angle all day (midnight sun, white nights): the events are the solar midnights."""
    NEVER_ABOVE = "never_above"
    """It stays below the angle all day (polar night): both events are the solar noon."""


@dataclass(frozen=True)
class SunEvents:
    """The sun events of a local date at a position, each a timezone-aware UTC datetime.

    ``bmct <= sr <= noon <= ss <= eect``; see the module notes for the polar cases.
    """

    bmct: dt.datetime
    """Begin of morning civil twilight: the sun's centre rises through 6° below the horizon."""
    sr: dt.datetime
    """Sunrise: the sun's upper limb rises through the horizon (refraction included)."""
    ss: dt.datetime
    """Sunset: the sun's upper limb sets through the horizon."""
    eect: dt.datetime
    """End of evening civil twilight: the sun's centre sets through 6° below the horizon."""
    noon: dt.datetime
    """The solar noon of the local date (the sun's upper transit), to the second."""
    daylight: SunCase
    """Which case gave SR and SS."""
    twilight: SunCase
    """Which case gave BMCT and EECT."""

    def event(self, name: str) -> dt.datetime:
        """The event named by its ED-318 code: ``"BMCT"``, ``"SR"``, ``"SS"`` or ``"EECT"``.

        Raises
        ------
        ValueError
            ``name`` is none of them (a reader checks the codes first, with the file and the zone named).
        """
        if name not in EVENT_NAMES:
            raise ValueError(f"unknown sun event {name!r}: one of {', '.join(EVENT_NAMES)}")
        return getattr(self, name.lower())


# --- time zones -------------------------------------------------------------------------------------------------


def _check_position(lat: float, lon: float) -> None:
    if not (math.isfinite(lat) and math.isfinite(lon) and -90.0 <= lat <= 90.0 and -180.0 <= lon <= 180.0):
        raise InputError(
            f"position lat = {lat}, lon = {lon} is not a WGS 84 position: give a latitude in [-90, 90] and a "
            "longitude in [-180, 180] degrees"
        )


@lru_cache(maxsize=1)
def _finder() -> TimezoneFinder:
    from timezonefinder import TimezoneFinder  # noqa: PLC0415 (about 1 s to build: only when a zone is looked up)

    return TimezoneFinder()


def nautical_time_zone(lon: float) -> ZoneInfo:
    """The nautical time zone of a longitude: ``Etc/GMT±n`` with the offset ``round(lon / 15)`` hours.

    The tz database's sign is POSIX's, the opposite of the offset: 30° W (UTC-2) is ``Etc/GMT+2``, 45° E (UTC+3)
    ``Etc/GMT-3``; a longitude halfway between two zones goes to the one away from Greenwich (7.5° E: UTC+1).

    Parameters
    ----------
    lon : float
        Longitude, degrees east, in [-180, 180].
    """
    _check_position(0.0, lon)
    hours = int(math.copysign(math.floor(abs(lon) / 15.0 + 0.5), lon))
    return ZoneInfo("Etc/GMT" if hours == 0 else f"Etc/GMT{-hours:+d}")


@lru_cache(maxsize=4096)
def time_zone(lat: float, lon: float) -> ZoneInfo:
    """The IANA time zone of a WGS 84 position.

    ``timezonefinder``'s ``timezone_at``: the zone whose boundary (OpenStreetMap's, as timezonefinder ships
    them) holds the position. At sea, where no land zone is, that data itself holds the nautical zones
    ``Etc/GMT±n``; a position it has no zone for at all also gets
    [`nautical_time_zone`][bvlos.suntime.nautical_time_zone] of its longitude.

    Parameters
    ----------
    lat, lon : float
        Latitude and longitude, degrees (WGS 84).

    Raises
    ------
    InputError
        The position is not a WGS 84 position.
    """
    _check_position(lat, lon)
    name = _finder().timezone_at(lng=lon, lat=lat)
    if name is None:
        return nautical_time_zone(lon)
    try:
        return ZoneInfo(name)
    except ZoneInfoNotFoundError:  # a zone newer than the installed tz database
        return nautical_time_zone(lon)


# --- sun events -------------------------------------------------------------------------------------------------


def _solar_noon(observer: Observer, day: dt.date, zone: dt.tzinfo) -> dt.datetime:
    """The sun's transit on the local date ``day``: of the transits of the UTC dates around it, the one nearest
    local 12:00 (astral's ``noon`` takes its date as a UTC date)."""
    from astral.sun import noon  # noqa: PLC0415

    local_noon = dt.datetime.combine(day, dt.time(12), tzinfo=zone).astimezone(UTC)
    candidates = [noon(observer, day + dt.timedelta(days=k)) for k in (-1, 0, 1)]
    return min(candidates, key=lambda n: abs(n - local_noon))


def _crossings(
    observer: Observer, noon: dt.datetime, depression: float | None
) -> tuple[dt.datetime, dt.datetime, SunCase]:
    """The rising and setting through an angle (``depression`` degrees below the horizon; ``None``: sunrise and
    sunset) of the solar day around ``noon``, or their polar limits."""
    from astral.sun import dawn, dusk, elevation, sunrise, sunset  # noqa: PLC0415

    # the day's apparent solar time: noon reads 12:00, the solar day is one calendar date
    solar = dt.timezone(dt.datetime.combine(noon.date(), dt.time(12), tzinfo=UTC) - noon)
    date = noon.astimezone(solar).date()
    try:
        if depression is None:
            rise, set_ = sunrise(observer, date, tzinfo=solar), sunset(observer, date, tzinfo=solar)
        else:
            rise = dawn(observer, date, depression=depression, tzinfo=solar)
            set_ = dusk(observer, date, depression=depression, tzinfo=solar)
        rise, set_ = rise.astimezone(UTC), set_.astimezone(UTC)
        if rise <= noon <= set_:
            return rise, set_, SunCase.CROSSES
    except ValueError:  # astral: the sun does not reach the angle on that date
        pass
    # how far above the angle the sun is at its noon and at the midnight after, degrees (geometric)
    angle = SUNRISE_DEPRESSION_DEG if depression is None else depression
    midnight = noon + dt.timedelta(hours=12)
    above_noon = elevation(observer, noon, with_refraction=False) + angle
    above_midnight = elevation(observer, midnight, with_refraction=False) + angle
    # a crossing astral does not find (its refraction puts the angle a little elsewhere) grazes the angle at the
    # noon or the midnight: the nearer one decides, so the events stay continuous from day to day
    if above_noon <= 0.0 or (above_midnight < 0.0 and above_noon < -above_midnight):
        return noon, noon, SunCase.NEVER_ABOVE
    return noon - dt.timedelta(hours=12), midnight, SunCase.ALWAYS_ABOVE


@lru_cache(maxsize=65536)
def _sun_events(lat: float, lon: float, day: dt.date, zone: dt.tzinfo) -> SunEvents:
    from astral import Observer  # noqa: PLC0415

    observer = Observer(latitude=lat, longitude=lon, elevation=0.0)
    noon = _solar_noon(observer, day, zone)
    sr, ss, daylight = _crossings(observer, noon, None)
    bmct, eect, twilight = _crossings(observer, noon, CIVIL_DEPRESSION_DEG)
    # the two angles are computed apart; keep the documented order where a polar limit meets a crossing
    bmct, eect = min(bmct, sr), max(eect, ss)
    return SunEvents(bmct=bmct, sr=sr, ss=ss, eect=eect, noon=noon, daylight=daylight, twilight=twilight)


def sun_events(lat: float, lon: float, day: dt.date, zone: dt.tzinfo | None = None) -> SunEvents:
    """The ED-318 sun events BMCT, SR, SS and EECT of the local date ``day`` at a position.

    The events of the solar day around the sun's transit on ``day`` (``astral``, the observer at elevation 0);
    the polar cases as the module notes define them: sun always above an event's angle, the events are the solar
    midnights around the noon (noon ∓ 12 h); never above it, both are the noon.

    Parameters
    ----------
    lat, lon : float
        Latitude and longitude, degrees (WGS 84).
    day : datetime.date
        The local date (a date, not a datetime).
    zone : datetime.tzinfo, optional
        The time zone ``day`` is a date of; default [`time_zone`][bvlos.suntime.time_zone] of the position.

    Returns
    -------
    SunEvents
        The events as timezone-aware UTC datetimes, with the case that gave them.

    Raises
    ------
    InputError
        The position is not a WGS 84 position.
    """
    if isinstance(day, dt.datetime) or not isinstance(day, dt.date):
        raise TypeError(f"day must be a datetime.date, not {type(day).__name__}")
    _check_position(lat, lon)
    return _sun_events(float(lat), float(lon), day, time_zone(lat, lon) if zone is None else zone)


# --- schedule times ---------------------------------------------------------------------------------------------

_TIME = re.compile(
    r"(?P<h>\d{2}):(?P<m>\d{2})(?::(?P<s>\d{2})(?:\.(?P<f>\d{1,6}))?)?"
    r"(?:(?P<z>[Zz])|(?P<sign>[+-])(?P<oh>\d{2}):?(?P<om>\d{2}))?"
)


@dataclass(frozen=True)
class ScheduleTime:
    """A schedule's clock time: the time of day and its UTC offset, if it names one."""

    clock: dt.timedelta
    """The time since the day's 00:00, in [0, 24 h] (24 h: ``24:00``, the end of the day)."""
    offset: dt.timedelta | None
    """The UTC offset it names (``Z``: zero), or ``None``: the zone's local time."""

    def at(self, day: dt.date, zone: dt.tzinfo, *, later: bool = False) -> dt.datetime:
        """This time on the local date ``day`` in ``zone``, as a timezone-aware UTC datetime.

        With an offset, the instant ``day`` + ``clock`` in that offset (``zone`` unused). Without, the wall clock
        of ``zone`` (daylight saving included); a reading in a gap or a fold (two instants) gives the earlier
        instant, or the later one with ``later=True``.

        Parameters
        ----------
        day : datetime.date
            The local date.
        zone : datetime.tzinfo
            The zone's time zone (a ``zoneinfo.ZoneInfo``, e.g. from [`time_zone`][bvlos.suntime.time_zone]).
        later : bool
            Of the two instants a gap or fold reading means, take the later (a period's end) instead of the
            earlier (its start).
        """
        midnight = dt.datetime.combine(day, dt.time(0))
        if self.offset is not None:
            return (midnight + self.clock).replace(tzinfo=dt.timezone(self.offset)).astimezone(UTC)
        wall = midnight + self.clock
        first = wall.replace(tzinfo=zone, fold=0).astimezone(UTC)
        second = wall.replace(tzinfo=zone, fold=1).astimezone(UTC)
        return max(first, second) if later else min(first, second)


def parse_schedule_time(text: str, where: str = "schedule time") -> ScheduleTime:
    """Read a schedule's clock time: ``HH:MM``, ``HH:MM:SS`` or ``HH:MM:SS.f`` (up to 6 decimals), then ``Z``,
    ``±hh:mm``, ``±hhmm`` or nothing (the zone's local time).

    ``17:00Z``, ``17:00+0200`` and ``17:00:00.00+02:00`` are all read. ``24:00`` (and ``24:00:00``) is the end
    of the day; offsets up to ±18:00.

    Parameters
    ----------
    text : str
        The time as written in the zone file.
    where : str
        What the time is, named first in the error (``"ed318.json: zone EFP50: startTime"``).

    Raises
    ------
    InputError
        The text is not such a time, or an hour, minute, second or offset is out of range.
    """
    form = "HH:MM[:SS[.f]] with an optional Z, ±hh:mm or ±hhmm offset, e.g. 17:00Z or 17:00:00+02:00"
    match = _TIME.fullmatch(text.strip()) if isinstance(text, str) else None
    if match is None:
        raise InputError(f"{where} = {text!r} is not a time: write {form}")
    h, m, s = int(match["h"]), int(match["m"]), int(match["s"] or 0)
    micro = int((match["f"] or "0").ljust(6, "0"))
    if m > 59 or s > 59 or h > 24 or (h == 24 and (m or s or micro)):
        raise InputError(f"{where} = {text!r} is out of range: hours 00-23 (or 24:00), minutes and seconds 00-59")
    offset: dt.timedelta | None = None
    if match["z"]:
        offset = dt.timedelta(0)
    elif match["sign"]:
        oh, om = int(match["oh"]), int(match["om"])
        if om > 59 or oh * 60 + om > 18 * 60:
            raise InputError(f"{where} = {text!r} has an offset out of range: at most ±18:00, minutes 00-59")
        offset = (1 if match["sign"] == "+" else -1) * dt.timedelta(hours=oh, minutes=om)
    return ScheduleTime(clock=dt.timedelta(hours=h, minutes=m, seconds=s, microseconds=micro), offset=offset)


def schedule_time_utc(text: str, day: dt.date, zone: dt.tzinfo, *, later: bool = False) -> dt.datetime:
    """[`parse_schedule_time`][bvlos.suntime.parse_schedule_time] then
    [`ScheduleTime.at`][bvlos.suntime.ScheduleTime.at]: the UTC instant of a schedule's clock time on a local
    date in ``zone``.

    Raises
    ------
    InputError
        ``text`` is not a schedule time.
    """
    return parse_schedule_time(text).at(day, zone, later=later)
