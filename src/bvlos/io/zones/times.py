"""The time fields of a zone: ED-269 ``applicability``, ED-318 ``limitedApplicability``, plain ``start``/``end``.

Each part is parsed with its ``uas-standards`` type (ED-269 ``ApplicableTimePeriod``, ED-318 ``TimePeriod``): the
days, ``permanent`` and the sun events come from the typed part, after the text has been normalised (upper case,
``±hh:mm`` offsets written ``±hhmm`` for ``ED269TimeType``, times without seconds given them). Clock times carry
their offset (``Z``, ``±hh:mm``, ``±hhmm``) or none (the zone's local time); ED-318's ``TimeType`` is a bare
string in ``uas-standards`` 4.4, so its times are parsed here by the same rule. A dated boundary (``startDateTime``,
RFC 3339) is read with ``StringBasedDateTime`` when it carries an offset and as local time when it does not.

A part that does not parse (a time, a day, an event, a date) is a problem of the file
([`ZoneLog`][bvlos.io.zones.common.ZoneLog]): one line naming the file, the zone and the field, exit 2.
"""

from __future__ import annotations

import datetime as dt
import math
import re
from typing import Any

import pandas as pd

from bvlos.io.zones.common import ZoneLog
from bvlos.schedules import ActivePeriod, DailyPeriod, DayTime, ZoneSchedule, split_offset

try:
    from implicitdict import ImplicitDict, StringBasedDateTime
    from uas_standards.eurocae_ed269 import ApplicableTimePeriod, ED269TimeType
    from uas_standards.eurocae_ed318 import TimePeriod
except ImportError:  # pragma: no cover - the package is a declared dependency
    ImplicitDict = None  # type: ignore[assignment,misc]

_CLOCK = re.compile(r"^(\d{2}):(\d{2})(?::(\d{2})(?:\.\d+)?)?$")
_OFFSET = re.compile(r"(Z|[+-]\d{2}:?\d{2})$", re.IGNORECASE)
_DATE_TIME = re.compile(r"^\d{4}-\d{2}-\d{2}[Tt ]\d")
HINT_TIME = "give hh:mm[:ss] followed by Z (UTC), ±hh:mm, or nothing (the zone's local time)"
#: What to give instead, by the uas-standards enumeration a value is not in.
HINTS = {
    "WeekDateType": "use MON, TUE, WED, THU, FRI, SAT, SUN or ANY",
    "CodeWeekDayType": "use MON, TUE, WED, THU, FRI, SAT, SUN or ANY",
    "CodeDaylightEventType": "use BMCT, SR, SS or EECT",
    "YESNO": "use YES or NO",
}


def _first_line(exc: Exception) -> str:
    return (str(exc).splitlines() or [type(exc).__name__])[0][:160]


def clock_time(text: Any) -> DayTime:
    """A clock time of an ED-269/ED-318 schedule; raises ValueError with the reason.

    ``hh:mm``, ``hh:mm:ss`` or ``hh:mm:ss.ff``, then ``Z``, ``±hh:mm``, ``±hhmm`` or nothing; ``24:00`` is the end
    of the day. With an offset the time goes through ``ED269TimeType`` (its offset normalised to ``±hhmm``).
    """
    if not isinstance(text, str):
        raise ValueError(f"{text!r} is not a time text")
    clock, offset = split_offset(text)
    m = _CLOCK.match(clock.strip())
    if m is None:
        raise ValueError(f"{text!r} is not a time")
    h, mi, s = int(m[1]), int(m[2]), int(m[3] or 0)
    if h == 24 and mi == 0 and s == 0:
        return DayTime(seconds=86400, offset_s=offset)
    if offset is None:
        if h > 23 or mi > 59 or s > 59:
            raise ValueError(f"{text!r} is not a time of day")
        return DayTime(seconds=h * 3600 + mi * 60 + s)
    sign = "+" if offset >= 0 else "-"
    oh, om = divmod(abs(offset) // 60, 60)
    zone = "Z" if offset == 0 else f"{sign}{oh:02d}{om:02d}"
    try:
        t = ED269TimeType(f"{h:02d}:{mi:02d}:{s:02d}.00{zone}").time
    except Exception as exc:  # arrow raises ParserError, datetime ValueError
        raise ValueError(f"{text!r} is not a time ({_first_line(exc)})") from None
    off = t.utcoffset()
    return DayTime(seconds=t.hour * 3600 + t.minute * 60 + t.second, offset_s=int(off.total_seconds()) if off else 0)


def date_time(text: Any) -> dt.datetime:
    """An RFC 3339 / ISO 8601 date-time: aware UTC when it carries an offset (through ``StringBasedDateTime``),
    naive (the zone's local time) when it does not. Raises ValueError."""
    if isinstance(text, pd.Timestamp | dt.datetime):
        value = pd.Timestamp(text).to_pydatetime()
        return value.astimezone(dt.UTC) if value.tzinfo is not None else value
    if not isinstance(text, str) or not text.strip():
        raise ValueError(f"{text!r} is not a date-time text")
    text = text.strip()
    try:
        if _DATE_TIME.match(text) and _OFFSET.search(text):
            return StringBasedDateTime(text).datetime.astimezone(dt.UTC)
        value = dt.datetime.fromisoformat(text)
        return value.astimezone(dt.UTC) if value.tzinfo is not None else value
    except Exception as exc:  # arrow ParserError, ValueError
        raise ValueError(f"{text!r} is not an RFC 3339 date-time ({_first_line(exc)})") from None


def _upper(value: Any) -> Any:
    return value.strip().upper() if isinstance(value, str) else value


def _normalised(part: dict[str, Any], time_placeholder: bool) -> dict[str, Any]:
    """A copy with enum texts upper-cased and, for ED-269, every time replaced by a form ``ED269TimeType`` takes
    (the times are read from the raw text by [`clock_time`][bvlos.io.zones.times.clock_time])."""
    out = {k: _upper(v) if k == "permanent" else v for k, v in part.items()}
    schedule = part.get("schedule")
    if isinstance(schedule, list):
        rows = []
        for row in schedule:
            if not isinstance(row, dict):
                rows.append(row)
                continue
            new = dict(row)
            if isinstance(row.get("day"), list):
                new["day"] = [_upper(d) for d in row["day"]]
            elif isinstance(row.get("day"), str):
                new["day"] = [_upper(row["day"])]
            for key in ("startEvent", "endEvent"):
                if key in row:
                    new[key] = _upper(row[key])
            if time_placeholder:
                for key in ("startTime", "endTime"):
                    if key in row:
                        new[key] = "00:00Z"
            rows.append(new)
        out["schedule"] = rows
    for key in ("startDateTime", "endDateTime"):
        raw = part.get(key)
        if isinstance(raw, str) and _DATE_TIME.match(raw.strip()) and not _OFFSET.search(raw.strip()):
            out[key] = raw.strip() + "Z"  # parsed for its form; the value is local time, read below
    return out


def _bound(log_: ZoneLog, where: str, row: dict[str, Any], typed: Any, side: str) -> list[DayTime]:
    """The bounds given for one side (``start`` / ``end``) of a daily period: its time, its event, or both (the
    period is then read as their union: the earliest start, the latest end)."""
    out = []
    if row.get(f"{side}Time") is not None:
        try:
            out.append(clock_time(row[f"{side}Time"]))
        except ValueError as exc:
            log_.problem(f"{where}.{side}Time: {exc}; {HINT_TIME}")
    event = typed.get(f"{side}Event")
    if event is not None:
        out.append(DayTime(event=str(getattr(event, "value", event))))
    if not out and row.get(f"{side}Time") is None:
        out.append(DayTime(seconds=0 if side == "start" else 86400))  # no bound: the whole local day
    return out


def _periods(log_: ZoneLog, where: str, part: dict[str, Any], model: Any, ed269: bool) -> list[ActivePeriod]:
    bounds: list[dt.datetime | None] = []
    for key in ("startDateTime", "endDateTime"):
        raw = part.get(key)
        try:
            bounds.append(None if raw is None else date_time(raw))
        except ValueError as exc:
            log_.problem(f"{where}.{key}: {exc}")
            return []
    try:
        typed = ImplicitDict.parse(_normalised(part, ed269), model)
    except Exception as exc:  # ImplicitDict raises ValueError, arrow ParserError, KeyError/TypeError
        msg = _first_line(exc)
        field = re.match(r"At ([\w\[\].]+): (.*)", msg)
        at, why = (f"{where}.{field[1]}", field[2]) if field else (where, msg)
        enum = re.search(r"is not a valid (\w+)", why)
        hint = HINTS.get(enum[1], "") if enum else ""
        log_.problem(f"{at}: {why}; {hint or 'see the zone time fields in docs/area-file.md'}")
        return []
    if ed269 and str(getattr(typed.permanent, "value", typed.permanent)) == "YES":
        return [ActivePeriod()]  # always: the caller makes the zone permanent
    daily: list[DailyPeriod] = []
    for k, (row, trow) in enumerate(zip(part.get("schedule") or [], typed.get("schedule") or [], strict=False)):
        w = f"{where}.schedule[{k}]"
        days = tuple(str(getattr(d, "value", d)) for d in trow.day)
        if not days:
            log_.problem(f"{w}.day: the list is empty; give MON … SUN or ANY")
            continue
        for start in _bound(log_, w, row, trow, "start"):
            for end in _bound(log_, w, row, trow, "end"):
                daily.append(DailyPeriod(days, start, end))
    if part.get("schedule") and not daily:
        return []  # its problems are logged
    return [ActivePeriod(bounds[0], bounds[1], tuple(daily))]


def _schedule(log_: ZoneLog, where: str, parts: Any, key: str, model: Any, ed269: bool) -> str | None:
    if parts is None or ImplicitDict is None:
        return None
    if not isinstance(parts, list):
        log_.problem(f"{where} {key}: must be a list of time periods, got {parts!r:.60}")
        return None
    periods: list[ActivePeriod] = []
    for i, part in enumerate(parts):
        if not isinstance(part, dict):
            log_.problem(f"{where} {key}[{i}]: must be an object, got {part!r:.60}")
            continue
        got = _periods(log_, f"{where} {key}[{i}]", part, model, ed269)
        if any(p == ActivePeriod() for p in got):
            return None  # one period applies always: the zone is permanent
        periods += got
    return ZoneSchedule(tuple(periods)).to_json() if periods else None


def ed269_schedule(log_: ZoneLog, where: str, zone: dict[str, Any]) -> str | None:
    """The ``schedule`` column value (JSON of a [`ZoneSchedule`][bvlos.schedules.ZoneSchedule], None = permanent)
    of an ED-269 zone version's ``applicability``; no applicability, or one ``permanent: YES`` period, is permanent."""
    return _schedule(log_, where, zone.get("applicability"), "applicability", ApplicableTimePeriod, True)


def ed318_schedule(log_: ZoneLog, where: str, props: dict[str, Any]) -> str | None:
    """The ``schedule`` column value of an ED-318 zone's ``limitedApplicability`` (none = permanent)."""
    return _schedule(log_, where, props.get("limitedApplicability"), "limitedApplicability", TimePeriod, False)


#: Pairs of plain-file columns read as a zone's dated window, tried in order.
PLAIN_TIME_COLUMNS = (("start", "end"), ("timeBegin", "timeEnd"))


def plain_schedules(
    log_: ZoneLog, frame: pd.DataFrame, names: list[str], columns: tuple[str | None, str | None] = (None, None)
) -> list[str | None]:
    """The ``schedule`` column of a plain vector file: one dated window per zone from its ``start``/``end`` or
    ``timeBegin``/``timeEnd`` values, or the ``columns`` named in ``[no_fly]`` (RFC 3339; an empty value leaves that
    side open; both empty = permanent)."""
    n = len(frame)
    if columns != (None, None):
        begin, end = columns  # a side not named has no bound
    else:
        for begin, end in PLAIN_TIME_COLUMNS:
            if begin in frame or end in frame:
                break
        else:
            return [None] * n
    out: list[str | None] = []
    for i in range(n):
        bounds: list[dt.datetime | None] = []
        for key in (begin, end):
            raw = frame[key].iloc[i] if key in frame else None
            if raw is None or (isinstance(raw, float) and math.isnan(raw)) or raw is pd.NaT or raw == "":
                bounds.append(None)
                continue
            try:
                bounds.append(date_time(raw))
            except ValueError as exc:
                log_.problem(f"zone {names[i]!r}: {key}: {exc}")
                bounds.append(None)
        has = bounds[0] is not None or bounds[1] is not None
        out.append(ZoneSchedule((ActivePeriod(bounds[0], bounds[1]),)).to_json() if has else None)
    return out
