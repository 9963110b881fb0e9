"""A mission's departure time: a TOML offset datetime (``departure = 2026-12-24T10:00:00+02:00``), or the same as
RFC 3339 text (``--at 2026-12-24T08:00Z``).

A time must name its offset from UTC: a local datetime (``2026-12-24T10:00:00``) means a different instant in
every time zone, so it is refused rather than guessed, and so are a bare date and a bare time.
"""

from __future__ import annotations

import datetime as dt
from typing import Any

from bvlos.errors import InputError

#: How a departure is written, for the messages.
DEPARTURE_FORM = "an offset datetime such as 2026-12-24T10:00:00+02:00 or 2026-12-24T08:00:00Z"


def departure_time(value: Any, where: str = "departure") -> dt.datetime:
    """The aware datetime of a departure, as written (its own offset kept).

    Parameters
    ----------
    value
        a ``datetime.datetime`` with ``tzinfo`` (TOML's offset datetime) or RFC 3339 text with ``Z`` or ``±hh:mm``.
    where
        what the value is, named first in the error (``"missions[0].departure (mission 'a')"``, ``"--at"``).

    Raises
    ------
    InputError
        a local datetime without an offset, a bare date or time, or anything else.
    """
    if isinstance(value, str):
        text = value.strip()
        try:
            parsed = dt.datetime.fromisoformat(text[:-1] + "+00:00" if text[-1:] in "Zz" and text else text)
        except ValueError:
            raise InputError(f"{where}: {value!r} is not a time; write {DEPARTURE_FORM}") from None
        if "T" not in text.upper() and " " not in text:
            raise InputError(f"{where}: {value!r} is a date without a time; write {DEPARTURE_FORM}")
        value = parsed
    if isinstance(value, dt.datetime):
        if value.tzinfo is None or value.utcoffset() is None:
            raise InputError(
                f"{where}: {value.isoformat()} has no offset from UTC (a local time means a different instant in "
                f"every time zone); write {DEPARTURE_FORM}"
            )
        return value
    kind = "a date" if isinstance(value, dt.date) else "a time of day" if isinstance(value, dt.time) else "not a time"
    raise InputError(f"{where}: {value!r} is {kind}; write {DEPARTURE_FORM}")
