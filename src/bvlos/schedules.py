"""When a no-fly zone applies: one small pure data type for every zone format, and its active intervals.

A [`ZoneSchedule`][bvlos.schedules.ZoneSchedule] is permanent (no periods: the zone always applies) or a union of
[`ActivePeriod`][bvlos.schedules.ActivePeriod] s: a dated window ``[start, end)`` (either side open), optionally
restricted to weekly [`DailyPeriod`][bvlos.schedules.DailyPeriod] s (days ``MON`` … ``SUN`` or ``ANY``, a start and
an end, each a clock time or a sun event). A clock time carries its offset from UTC (``Z`` = 0) or none: then it is
the zone's local time, daylight saving included, converted by the caller's ``local_to_utc``. A dated boundary
without an offset is local time as well.

The readers ([`bvlos.io.zones`][bvlos.io.zones]) build it from ED-269 ``applicability``, ED-318
``limitedApplicability`` and a plain file's ``start``/``end`` or ``timeBegin``/``timeEnd``; the zone table keeps it
as JSON text in its ``schedule`` column ([`to_json`][bvlos.schedules.ZoneSchedule.to_json], None = permanent).
Nothing here knows the sun or the time zones: [`active_intervals`][bvlos.schedules.ZoneSchedule.active_intervals]
takes them as two callables.
"""

from __future__ import annotations

import datetime as dt
import json
from collections.abc import Callable, Iterable, Mapping
from dataclasses import dataclass, field
from typing import Any

#: The days of a weekly period, Monday first (``datetime.date.weekday()`` order), and ``ANY``.
WEEKDAYS = ("MON", "TUE", "WED", "THU", "FRI", "SAT", "SUN")
ANY_DAY = "ANY"
#: The sun events of ED-318: begin of morning civil twilight, sunrise, sunset, end of evening civil twilight.
SUN_EVENTS = ("BMCT", "SR", "SS", "EECT")
DAY_S = 86400

#: ``local_to_utc(time_text, local_date, lon, lat) -> datetime``: the aware UTC instant of the local clock time
#: ``time_text`` (``"HH:MM"`` or ``"HH:MM:SS"``) on ``local_date`` at the position (the zone's IANA time zone).
LocalToUtc = Callable[[str, dt.date, float, float], dt.datetime]
#: ``sun_events(lon, lat, local_date) -> {event: aware UTC datetime or None}`` for the events of
#: [`SUN_EVENTS`][bvlos.schedules.SUN_EVENTS]; None = the event does not happen that day (polar day or night).
SunEvents = Callable[[float, float, dt.date], Mapping[str, dt.datetime | None]]
Interval = tuple[dt.datetime, dt.datetime]


@dataclass(frozen=True)
class DayTime:
    """One bound of a daily period: a clock time or a sun event.

    Attributes
    ----------
    seconds
        seconds after midnight, 0 … 86400 (``24:00`` = 86400, the end of the day); None for an event.
    offset_s
        the clock time's offset from UTC, seconds (``Z`` = 0, ``+02:00`` = 7200); None = the zone's local time.
    event
        ``"BMCT"``, ``"SR"``, ``"SS"`` or ``"EECT"``; None for a clock time.
    """

    seconds: int | None = None
    offset_s: int | None = None
    event: str | None = None

    def __post_init__(self) -> None:
        if (self.seconds is None) == (self.event is None):
            raise ValueError("a DayTime is a clock time or a sun event, exactly one of them")
        if self.event is not None and self.event not in SUN_EVENTS:
            raise ValueError(f"unknown sun event {self.event!r}; use one of {', '.join(SUN_EVENTS)}")
        if self.seconds is not None and not 0 <= self.seconds <= DAY_S:
            raise ValueError(f"seconds {self.seconds} after midnight is not within 0..86400")

    def text(self) -> str:
        """``"17:00Z"``, ``"17:00+02:00"``, ``"17:00"`` (local) or the event's name."""
        if self.event is not None:
            return self.event
        assert self.seconds is not None
        h, rest = divmod(self.seconds, 3600)
        m, s = divmod(rest, 60)
        clock = f"{h:02d}:{m:02d}" + (f":{s:02d}" if s else "")
        if self.offset_s is None:
            return clock
        if self.offset_s == 0:
            return clock + "Z"
        sign = "+" if self.offset_s > 0 else "-"
        oh, om = divmod(abs(self.offset_s) // 60, 60)
        return f"{clock}{sign}{oh:02d}:{om:02d}"

    def at(
        self, day: dt.date, lon: float, lat: float, local_to_utc: LocalToUtc, sun_events: SunEvents
    ) -> dt.datetime | None:
        """The UTC instant of this bound on ``day`` (the day of the bound's own frame: UTC or offset for a clock
        time with an offset, the local date otherwise); None for an event that does not happen that day."""
        if self.event is not None:
            when = sun_events(lon, lat, day).get(self.event)
            return None if when is None else _utc(when)
        assert self.seconds is not None
        if self.offset_s is not None:
            tz = dt.timezone(dt.timedelta(seconds=self.offset_s))
            start = dt.datetime.combine(day, dt.time(0), tzinfo=tz)
            return (start + dt.timedelta(seconds=self.seconds)).astimezone(dt.UTC)
        if self.seconds == DAY_S:
            return _utc(local_to_utc("00:00", day + dt.timedelta(days=1), lon, lat))
        h, rest = divmod(self.seconds, 3600)
        m, s = divmod(rest, 60)
        return _utc(local_to_utc(f"{h:02d}:{m:02d}" + (f":{s:02d}" if s else ""), day, lon, lat))


@dataclass(frozen=True)
class DailyPeriod:
    """A weekly period: on each of ``days`` from ``start`` to ``end``; an end at or before its start is on the next
    day (``22:00`` to ``06:00`` crosses midnight; equal bounds = 24 hours), except between two sun events in their
    order within a day (``SR`` to ``SS``), which never cross midnight (empty in the polar night, when they meet).

    Attributes
    ----------
    days
        ``WEEKDAYS`` names, or ``("ANY",)``: the days the period starts on.
    start, end
        [`DayTime`][bvlos.schedules.DayTime] bounds.
    """

    days: tuple[str, ...]
    start: DayTime
    end: DayTime

    def __post_init__(self) -> None:
        bad = [d for d in self.days if d not in (*WEEKDAYS, ANY_DAY)]
        if not self.days or bad:
            raise ValueError(f"days {list(self.days)} must be among {', '.join((*WEEKDAYS, ANY_DAY))}")

    def on(self, day: dt.date) -> bool:
        return ANY_DAY in self.days or WEEKDAYS[day.weekday()] in self.days

    def interval(
        self, day: dt.date, lon: float, lat: float, local_to_utc: LocalToUtc, sun_events: SunEvents
    ) -> Interval | None:
        """The UTC interval of the period started on ``day``; a sun event that does not happen widens it to the
        local day's bound on that side (the safe side: the zone applies longer)."""
        start = self.start.at(day, lon, lat, local_to_utc, sun_events)
        if start is None:
            start = _utc(local_to_utc("00:00", day, lon, lat))
        end = self.end.at(day, lon, lat, local_to_utc, sun_events)
        if end is None:
            end = _utc(local_to_utc("00:00", day + dt.timedelta(days=1), lon, lat))
        if self.start.event is not None and self.end.event is not None and _order(self.start) < _order(self.end):
            # events of one solar day in their order (SR -> SS): never past midnight; empty when they meet (the
            # polar night's SR = SS = noon)
            return (start, end) if end > start else None
        if end <= start:  # crosses midnight: the end falls on the next day
            nxt = self.end.at(day + dt.timedelta(days=1), lon, lat, local_to_utc, sun_events)
            end = nxt if nxt is not None and nxt > start else start + dt.timedelta(days=1)
        return start, end


@dataclass(frozen=True)
class ActivePeriod:
    """A dated window ``[start, end)`` (aware UTC datetimes; naive ones are the zone's local time; None = open),
    during which the zone applies always (``daily`` empty) or in its daily periods."""

    start: dt.datetime | None = None
    end: dt.datetime | None = None
    daily: tuple[DailyPeriod, ...] = ()


@dataclass(frozen=True)
class ZoneSchedule:
    """When a zone applies: always (``periods`` empty) or in the union of its periods."""

    periods: tuple[ActivePeriod, ...] = field(default=())

    @property
    def permanent(self) -> bool:
        return not self.periods

    def active_intervals(
        self,
        window_start_utc: dt.datetime,
        window_end_utc: dt.datetime,
        local_to_utc: LocalToUtc,
        sun_events: SunEvents,
        lon: float,
        lat: float,
    ) -> list[Interval]:
        """The UTC intervals ``[start, end)`` in which the zone applies within the window, sorted and merged.

        Parameters
        ----------
        window_start_utc, window_end_utc
            aware datetimes; the window ``[start, end)``.
        local_to_utc, sun_events
            the zone's local time and sun events (see [`LocalToUtc`][bvlos.schedules.LocalToUtc],
            [`SunEvents`][bvlos.schedules.SunEvents]).
        lon, lat
            the zone's position, degrees (e.g. its representative point).

        Returns
        -------
        list of (datetime, datetime)
            aware UTC, clipped to the window; a permanent zone gives the whole window.
        """
        w0, w1 = _utc(window_start_utc), _utc(window_end_utc)
        if w1 <= w0:
            return []
        if self.permanent:
            return [(w0, w1)]
        found: list[Interval] = []
        for period in self.periods:
            p0 = w0 if period.start is None else max(w0, self._instant(period.start, lon, lat, local_to_utc))
            p1 = w1 if period.end is None else min(w1, self._instant(period.end, lon, lat, local_to_utc))
            if p1 <= p0:
                continue
            if not period.daily:
                found.append((p0, p1))
                continue
            # a period started up to two days before the window may still run (an end on the next day, offsets)
            first, last = (p0 - dt.timedelta(days=2)).date(), (p1 + dt.timedelta(days=1)).date()
            for day in _days(first, last):
                for daily in period.daily:
                    if not daily.on(day):
                        continue
                    got = daily.interval(day, lon, lat, local_to_utc, sun_events)
                    if got is not None and got[1] > p0 and got[0] < p1:
                        found.append((max(got[0], p0), min(got[1], p1)))
        return _merge(found)

    @staticmethod
    def _instant(value: dt.datetime, lon: float, lat: float, local_to_utc: LocalToUtc) -> dt.datetime:
        if value.tzinfo is not None:
            return _utc(value)
        clock = value.strftime("%H:%M:%S" if value.second else "%H:%M")
        return _utc(local_to_utc(clock, value.date(), lon, lat)) + dt.timedelta(microseconds=value.microsecond)

    def to_dict(self) -> dict[str, Any]:
        """JSON-able form: ``{"permanent": true}`` or ``{"periods": [{"start", "end", "daily": [{"days", "start",
        "end"}]}]}`` (ISO 8601 datetimes, times as [`DayTime.text`][bvlos.schedules.DayTime.text])."""
        if self.permanent:
            return {"permanent": True}
        return {
            "periods": [
                {
                    "start": None if p.start is None else p.start.isoformat(),
                    "end": None if p.end is None else p.end.isoformat(),
                    "daily": [{"days": list(d.days), "start": d.start.text(), "end": d.end.text()} for d in p.daily],
                }
                for p in self.periods
            ]
        }

    def to_json(self) -> str | None:
        """The ``schedule`` column's text: compact JSON of [`to_dict`][bvlos.schedules.ZoneSchedule.to_dict], None
        for a permanent zone."""
        return None if self.permanent else json.dumps(self.to_dict(), separators=(",", ":"))

    @classmethod
    def from_json(cls, text: str | None) -> ZoneSchedule:
        """The schedule of a ``schedule`` column value (None, NaN or ``""`` = permanent)."""
        if not isinstance(text, str) or not text:
            return cls()
        data = json.loads(text)
        if data.get("permanent"):
            return cls()
        periods = []
        for p in data["periods"]:
            daily = tuple(
                DailyPeriod(tuple(d["days"]), parse_day_time(d["start"]), parse_day_time(d["end"])) for d in p["daily"]
            )
            start = None if p["start"] is None else dt.datetime.fromisoformat(p["start"])
            end = None if p["end"] is None else dt.datetime.fromisoformat(p["end"])
            periods.append(ActivePeriod(start, end, daily))
        return cls(tuple(periods))


def schedule_of(value: Any) -> ZoneSchedule:
    """The [`ZoneSchedule`][bvlos.schedules.ZoneSchedule] of a zone table's ``schedule`` value (None = permanent)."""
    return ZoneSchedule.from_json(value if isinstance(value, str) else None)


def parse_day_time(text: str) -> DayTime:
    """A [`DayTime`][bvlos.schedules.DayTime] of its [`text`][bvlos.schedules.DayTime.text] form (``"17:00Z"``,
    ``"17:00+02:00"``, ``"17:00"``, ``"SS"``); raises ValueError on anything else."""
    if text in SUN_EVENTS:
        return DayTime(event=text)
    clock, offset = split_offset(text)
    parts = clock.split(":")
    if not 2 <= len(parts) <= 3 or not all(p.isdigit() and len(p) == 2 for p in parts):
        raise ValueError(f"{text!r} is not hh:mm[:ss] with Z, ±hh:mm or no offset")
    h, m, s = (int(p) for p in (*parts, "00")[:3])
    if m > 59 or s > 59 or h > 24 or (h == 24 and (m or s)):
        raise ValueError(f"{text!r} is not a time of day (00:00 … 24:00)")
    return DayTime(seconds=h * 3600 + m * 60 + s, offset_s=offset)


def split_offset(text: str) -> tuple[str, int | None]:
    """(the clock part, the offset in seconds or None) of ``"hh:mm[:ss[.f]]"`` followed by ``Z``, ``±hh:mm``,
    ``±hhmm`` or nothing; fractions of a second are dropped. Raises ValueError on a malformed offset."""
    text = text.strip()
    if text[-1:] in ("Z", "z"):
        return text[:-1].split(".")[0], 0
    for sign in ("+", "-"):
        if sign in text:
            clock, _, off = text.rpartition(sign)
            digits = off.replace(":", "")
            if len(digits) != 4 or not digits.isdigit() or int(digits[:2]) > 14 or int(digits[2:]) > 59:
                raise ValueError(f"the offset '{sign}{off}' of {text!r} is not ±hh:mm")
            value = int(digits[:2]) * 3600 + int(digits[2:]) * 60
            return clock.split(".")[0], value if sign == "+" else -value
    return text.split(".")[0], None


def _order(bound: DayTime) -> int:
    """The place of a sun event in its day (BMCT 0 … EECT 3)."""
    return SUN_EVENTS.index(bound.event or "")


def _utc(value: dt.datetime) -> dt.datetime:
    if value.tzinfo is None:
        raise ValueError(f"{value.isoformat()} has no offset; give aware datetimes")
    return value.astimezone(dt.UTC)


def _days(first: dt.date, last: dt.date) -> Iterable[dt.date]:
    day = first
    while day <= last:
        yield day
        day += dt.timedelta(days=1)


def _merge(intervals: list[Interval]) -> list[Interval]:
    out: list[Interval] = []
    for a, b in sorted(intervals):
        if out and a <= out[-1][1]:
            out[-1] = (out[-1][0], max(out[-1][1], b))
        else:
            out.append((a, b))
    return out
