"""Rules of the ingest stages an area file sets: which tower rows to keep, and what each kind of zone blocks."""

from __future__ import annotations

import datetime as dt
import math
from collections.abc import Callable, Iterable, Mapping, Sequence
from dataclasses import dataclass
from functools import cached_property
from typing import Any, NamedTuple

import numpy as np
import pandas as pd

from bvlos.errors import InputError

#: Radio types OpenCelliD uses.
RADIOS = ("GSM", "UMTS", "LTE", "NR", "CDMA")


def _tuple(values: object, name: str, cast: Callable[[Any], object]) -> tuple[Any, ...]:
    if values is None:
        return ()
    if isinstance(values, str | int):
        values = [values]
    if not isinstance(values, Iterable):
        raise InputError(f"towers.{name} = {values!r}: expected a list")
    try:
        return tuple(cast(v) for v in values)
    except (TypeError, ValueError):
        raise InputError(f"towers.{name} = {values!r}: expected a list of {cast.__name__}") from None


def unix_day(day: dt.date) -> float:
    when = day if isinstance(day, dt.datetime) else dt.datetime(day.year, day.month, day.day)
    if when.tzinfo is None:
        when = when.replace(tzinfo=dt.UTC)
    return when.timestamp()


@dataclass(frozen=True)
class CellFilter:
    """Which source rows to keep; an empty criterion keeps every row.

    Attributes
    ----------
    radio
        radio types to keep (``GSM``, ``UMTS``, ``LTE``, ``NR``, ``CDMA``; case-insensitive).
    mcc
        mobile country codes to keep (244 = Finland).
    net
        mobile network codes (operators) to keep (in Finland 91 Telia, 5 Elisa, 12 DNA).
    min_samples
        keep rows with at least this many measurements (``samples``).
    updated_after
        keep rows last updated (``updated``, unix seconds) at or after 00:00 UTC of this date
        (a ``datetime.date``, ``datetime.datetime`` or ISO ``"YYYY-MM-DD"``).

    Notes
    -----
    A row whose value is missing passes that criterion: OSM telecom sites have no mcc, net,
    samples or update time, and often no radio, and are kept unless a known value fails.
    After construction ``radio``, ``mcc`` and ``net`` are tuples (radios upper-case) and
    ``updated_after`` a ``datetime.date`` or None.
    """

    radio: Sequence[str] = ()
    mcc: Sequence[int] = ()
    net: Sequence[int] = ()
    min_samples: int = 0
    updated_after: dt.date | str | None = None

    def __post_init__(self) -> None:
        radio = tuple(str(r).upper() for r in _tuple(self.radio, "radio", str))
        unknown = [r for r in radio if r not in RADIOS]
        if unknown:
            raise InputError(
                f"towers.radio = {list(radio)}: unknown radio {unknown[0]!r}; expected {', '.join(RADIOS)}"
            )
        object.__setattr__(self, "radio", radio)
        for name in ("mcc", "net"):
            codes = _tuple(getattr(self, name), name, int)
            if any(c < 0 for c in codes):  # type: ignore[operator]
                raise InputError(f"towers.{name} = {list(codes)}: codes must be non-negative integers")
            object.__setattr__(self, name, codes)
        if isinstance(self.min_samples, bool) or not isinstance(self.min_samples, int | np.integer):
            raise InputError(f"towers.min_samples = {self.min_samples!r}: expected a whole number")
        if self.min_samples < 0:
            raise InputError(f"towers.min_samples = {self.min_samples}: must be 0 or more")
        day = self.updated_after
        if isinstance(day, str):
            try:
                day = dt.date.fromisoformat(day)
            except ValueError:
                raise InputError(f"towers.updated_after = {day!r}: expected a date such as 2024-01-31") from None
            object.__setattr__(self, "updated_after", day)
        elif day is not None and not isinstance(day, dt.date):
            raise InputError(f"towers.updated_after = {day!r}: expected a date such as 2024-01-31")

    @property
    def active(self) -> bool:
        """Whether any criterion is set."""
        return bool(self.radio or self.mcc or self.net or self.min_samples or self.updated_after)


#: Columns of a zone table: vertical limits (metres above ground; NaN = unlimited), the raw kind, and whether it blocks.
LOWER, UPPER, KIND, BLOCKS = "lower_m", "upper_m", "kind", "blocks"
#: Columns of a zone table: the vertical reference of each limit, ``"AGL"``, ``"AMSL"`` (EGM96) or ``"WGS84"``
#: (the ellipsoid); a table without them (or a missing value) is AGL.
LOWER_REF, UPPER_REF = "lower_ref", "upper_ref"
#: The vertical references of a zone table, as [`bvlos.io.zones`][bvlos.io.zones] normalises them.
VERTICAL_REFERENCES = ("AGL", "AMSL", "WGS84")
#: Column of a zone table: when the zone applies, JSON text of a [`ZoneSchedule`][bvlos.schedules.ZoneSchedule]
#: (None = always); read, not yet used: every zone blocks always.
SCHEDULE = "schedule"
#: Columns of every zone table after the rules, in order (plus ``geometry``).
ZONE_COLUMNS = ("name", "source", KIND, BLOCKS, LOWER, UPPER, LOWER_REF, UPPER_REF, "identifier", "format", SCHEDULE)

#: Default rules by (normalised) kind: ``("block", None)``, ``("allow", None)`` or ``("ceiling", metres)``.
#: ED-269 restrictions / ED-318 types, then the Finnish AIP types of the dronemap files
#: (R prohibited, R2 prohibited except near obstacles, D danger area, L flight allowed up to 50 m).
DEFAULT_KIND_RULES: Mapping[str, tuple[str, float | None]] = {
    "PROHIBITED": ("block", None),
    "REQ_AUTHORISATION": ("block", None),  # also matches the ED-318 spelling REQ_AUTHORIZATION
    "CONDITIONAL": ("allow", None),
    "NO_RESTRICTION": ("allow", None),
    "USPACE": ("allow", None),  # ED-318 U-space airspace: flown with U-space services, not closed
    "R": ("block", None),
    "R2": ("block", None),
    "D": ("block", None),
    "L": ("ceiling", 50.0),
}

#: Kinds of OSM-derived zones and their default buffers, metres (see `bvlos.io.zones.read_osm_zones`).
#: ``hospital_helipad`` takes the ``helipad`` buffer when only that one is configured.
DEFAULT_OSM_BUFFERS: Mapping[str, float] = {
    "aerodrome": 1000.0,
    "heliport": 150.0,
    "helipad": 150.0,
    "hospital_helipad": 150.0,
    "military": 0.0,
    "prison": 50.0,
}

_RULE_KEYS = ("block", "allow", "ceiling_m", "kind_column", "unknown", "osm_buffers", "start_column", "end_column")
_UNKNOWN_CHOICES = ("block", "allow")


def normalise_kind(kind: object) -> str:
    """Upper-case, stripped kind with the ``AUTHORIZATION`` spelling folded into ``AUTHORISATION``."""
    return str(kind).strip().upper().replace("AUTHORIZATION", "AUTHORISATION")


def is_missing_kind(kind: object) -> bool:
    """Whether a kind cell is empty (None, NaN): the zone of a file without kinds, which blocks."""
    return kind is None or (isinstance(kind, float) and math.isnan(kind)) or kind is pd.NA


class Rule(NamedTuple):
    """What a kind of zone does: ``action`` is ``"block"``, ``"allow"`` or ``"ceiling"`` (block above ``ceiling_m``)."""

    action: str
    ceiling_m: float | None = None


def _is_number(value: object) -> bool:
    return isinstance(value, int | float) and not isinstance(value, bool) and math.isfinite(value)


def _kind_list(value: Any, key: str, problems: list[str]) -> tuple[str, ...]:
    if value is None:
        return ()
    if not isinstance(value, list | tuple | set | frozenset) or not all(
        isinstance(k, str) and k.strip() for k in value
    ):
        problems.append(f'key \'{key}\': {value!r} must be a list of zone kinds (strings), e.g. ["R", "PROHIBITED"]')
        return ()
    return tuple(value)


def _number_table(value: Any, key: str, problems: list[str], allowed: Iterable[str] | None = None) -> dict[str, float]:
    if value is None:
        return {}
    if isinstance(value, list | tuple):  # the normalised form: ((kind, metres), ...)
        try:
            value = dict(value)
        except (TypeError, ValueError):
            pass
    if not isinstance(value, Mapping):
        problems.append(f"key '{key}': {value!r} must be a table of kind = metres, e.g. {{ L = 50 }}")
        return {}
    allowed = tuple(allowed) if allowed is not None else None
    out: dict[str, float] = {}
    for k, v in value.items():
        if not isinstance(k, str) or not k.strip():
            problems.append(f"key '{key}': {k!r} is not a zone kind")
        elif allowed is not None and k not in allowed:
            problems.append(f"key '{key}.{k}': unknown kind; expected one of {', '.join(allowed)}")
        elif not _is_number(v) or v < 0:
            problems.append(f"key '{key}.{k}': {v!r} must be a number of metres >= 0")
        else:
            out[k] = float(v)
    return out


def _conflicts(block: Iterable[str], allow: Iterable[str], ceiling: Iterable[str]) -> list[str]:
    seen: dict[str, str] = {}
    problems = []
    for key, kinds in (("block", block), ("allow", allow), ("ceiling_m", ceiling)):
        for k in kinds:
            n = normalise_kind(k)
            if n in seen and seen[n] != key:
                problems.append(f"kind {k!r} is listed under both '{seen[n]}' and '{key}'; keep it in one")
            seen.setdefault(n, key)
    return problems


@dataclass(frozen=True)
class ZoneRules:
    """How a zone's kind decides whether, and from which height, it blocks.

    The fields are overrides layered on [`DEFAULT_KIND_RULES`][bvlos.config.rules.DEFAULT_KIND_RULES]: a kind named here
    takes this rule instead of its default. Kinds compare case-insensitively, and ``REQ_AUTHORIZATION``
    equals ``REQ_AUTHORISATION``.

    Parameters
    ----------
    block
        Kinds that block every level inside their vertical limits.
    allow
        Kinds that never block (their rows keep ``blocks = False``).
    ceiling_m
        ``(kind, metres)`` pairs (or a mapping): the kind is flown freely up to that height above
        ground and blocks above it, e.g. ``{"L": 50}``: the zone's ``lower_m`` becomes at least 50.
    kind_column
        Column of a plain vector file that holds the kind; default the first of ``type``,
        ``restriction``, ``kind`` the file has. A file with none of them blocks everywhere.
    unknown
        ``"block"`` (default, the safe choice) or ``"allow"``: what a kind with no rule does; each
        file's unknown kinds are counted in one [`DataWarning`][bvlos.errors.DataWarning].
    osm_buffers
        ``(kind, metres)`` overrides of [`DEFAULT_OSM_BUFFERS`][bvlos.config.rules.DEFAULT_OSM_BUFFERS] for OSM-derived
        zones.
    start_column, end_column
        Columns of a plain vector file that hold when each zone starts and ends to apply (RFC 3339); default
        ``start``/``end``, else ``timeBegin``/``timeEnd``. Naming one that the file lacks is an error.
    """

    block: tuple[str, ...] = ()
    allow: tuple[str, ...] = ()
    ceiling_m: tuple[tuple[str, float], ...] = ()
    kind_column: str | None = None
    unknown: str = "block"
    osm_buffers: tuple[tuple[str, float], ...] = ()
    start_column: str | None = None
    end_column: str | None = None

    def __post_init__(self) -> None:
        problems: list[str] = []
        block = _kind_list(self.block, "block", problems)
        allow = _kind_list(self.allow, "allow", problems)
        ceiling = _number_table(self.ceiling_m, "ceiling_m", problems)
        osm = _number_table(self.osm_buffers, "osm_buffers", problems, allowed=DEFAULT_OSM_BUFFERS)
        if self.unknown not in _UNKNOWN_CHOICES:
            problems.append(f"key 'unknown': {self.unknown!r} must be one of {', '.join(_UNKNOWN_CHOICES)}")
        for key in ("kind_column", "start_column", "end_column"):
            value = getattr(self, key)
            if value is not None and (not isinstance(value, str) or not value.strip()):
                problems.append(f"key '{key}': {value!r} must be a column name")
        problems += _conflicts(block, allow, ceiling)
        if problems:
            raise InputError("ZoneRules: " + "; ".join(problems))
        object.__setattr__(self, "block", block)
        object.__setattr__(self, "allow", allow)
        object.__setattr__(self, "ceiling_m", tuple(sorted(ceiling.items())))
        object.__setattr__(self, "osm_buffers", tuple(sorted(osm.items())))

    @classmethod
    def from_dict(cls, d: Mapping[str, Any], where: str) -> ZoneRules:
        """Rules from a ``[no_fly]`` TOML table.

        Keys: ``block = [...]``, ``allow = [...]``, ``ceiling_m = {L = 50}``, ``kind_column = "..."``,
        ``unknown = "block" | "allow"``, ``osm_buffers = {aerodrome = 1000, ...}`` (the
        ``[no_fly.osm_buffers]`` table). ``where`` names the table in messages (e.g.
        ``"areas/helsinki.toml [no_fly]"``); every problem is collected into one
        [`InputError`][bvlos.errors.InputError] that names the key.
        """
        if not isinstance(d, Mapping):
            raise InputError(f"{where}: must be a table of no-fly rules, got {d!r}")
        problems = [f"unknown key '{k}'; expected one of {', '.join(_RULE_KEYS)}" for k in d if k not in _RULE_KEYS]
        block = _kind_list(d.get("block"), "block", problems)
        allow = _kind_list(d.get("allow"), "allow", problems)
        ceiling = _number_table(d.get("ceiling_m"), "ceiling_m", problems)
        osm = _number_table(d.get("osm_buffers"), "osm_buffers", problems, allowed=DEFAULT_OSM_BUFFERS)
        columns: dict[str, str | None] = {}
        for key in ("kind_column", "start_column", "end_column"):
            value = d.get(key)
            if value is not None and (not isinstance(value, str) or not value.strip()):
                problems.append(f"key '{key}': {value!r} must be a column name (a string)")
                value = None
            columns[key] = value
        kind_column = columns["kind_column"]
        unknown = d.get("unknown", "block")
        if unknown not in _UNKNOWN_CHOICES:
            problems.append(f"key 'unknown': {unknown!r} must be one of {', '.join(map(repr, _UNKNOWN_CHOICES))}")
            unknown = "block"
        problems += _conflicts(block, allow, ceiling)
        if problems:
            raise InputError(f"{where}: " + "; ".join(problems))
        return cls(
            block=block,
            allow=allow,
            ceiling_m=tuple(ceiling.items()),
            kind_column=kind_column,
            start_column=columns["start_column"],
            end_column=columns["end_column"],
            unknown=unknown,
            osm_buffers=tuple(osm.items()),
        )

    def rule_of(self, kind: object) -> Rule | None:
        """The rule of a kind, or None when no rule names it."""
        return self._table.get(normalise_kind(kind))

    @cached_property
    def _table(self) -> dict[str, Rule]:
        table = {k: Rule(*v) for k, v in DEFAULT_KIND_RULES.items()}
        table.update({normalise_kind(k): Rule("block") for k in self.block})
        table.update({normalise_kind(k): Rule("allow") for k in self.allow})
        table.update({normalise_kind(k): Rule("ceiling", v) for k, v in self.ceiling_m})
        return table

    @property
    def osm_buffer_m(self) -> dict[str, float]:
        """Buffer of each OSM zone kind, metres: the defaults with this object's overrides."""
        return resolve_osm_buffers(dict(self.osm_buffers), "ZoneRules.osm_buffers")


def resolve_osm_buffers(buffers: Mapping[str, float] | None, where: str) -> dict[str, float]:
    """[`DEFAULT_OSM_BUFFERS`][bvlos.config.rules.DEFAULT_OSM_BUFFERS] updated by ``buffers`` (kind -> metres >= 0),
    checked.

    ``hospital_helipad`` follows ``helipad`` unless it is given itself.
    """
    problems: list[str] = []
    given = _number_table(buffers, "osm_buffers", problems, allowed=DEFAULT_OSM_BUFFERS)
    if problems:
        raise InputError(f"{where}: " + "; ".join(problems))
    out = dict(DEFAULT_OSM_BUFFERS)
    if "helipad" in given and "hospital_helipad" not in given:
        out["hospital_helipad"] = given["helipad"]
    out.update(given)
    return out
