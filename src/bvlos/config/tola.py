"""``[flight.tola_rules]``: where a drone may take off and land ([model §10.11][decision-tola]).

A rule is an OSM tag selector and a distance in metres: a take-off or landing site (TOLA) closer than the
distance to a feature the selector matches is refused. Selectors are ``key=value``, ``key=v1|v2|...`` or
``key=*`` (any value but ``no``); the features are OSM ways and multipolygons (lines: the distance to the line;
areas: 0 inside). A distance of 0 disables a rule. The area file's table is laid over
[`DEFAULT_TOLA_RULES`][bvlos.config.tola.DEFAULT_TOLA_RULES]: a key it names replaces the default of that key, a
new key adds a rule.
"""

from __future__ import annotations

import math
import re
from collections.abc import Callable, Mapping
from dataclasses import dataclass
from typing import Any

from bvlos.errors import Problem, raise_problems

#: The default rules, metres (docs/area-file.md ``[flight.tola_rules]`` gives the reason for each).
DEFAULT_TOLA_RULES: dict[str, float] = {
    # tracks, electrified or not: overhead contact lines (25 kV main line, 600 V tram), a train's swept envelope
    "railway=rail|light_rail|subway|narrow_gauge|tram|monorail|funicular|preserved": 15.0,
    "railway=platform": 5.0,
    "public_transport=platform": 5.0,
    "highway=platform": 5.0,
    "highway=motorway|trunk|primary|secondary|tertiary|unclassified|residential|service|living_street|busway"
    "|motorway_link|trunk_link|primary_link|secondary_link|tertiary_link": 5.0,
    "natural=water|coastline": 5.0,
    "waterway=*": 5.0,
    # footprints: inside, or within 1 m of the outline (the GNSS error of a take-off point)
    "building=*": 1.0,
    "building:part=*": 1.0,
    "man_made=canopy": 1.0,
    "amenity=shelter": 1.0,
    # floating obstacles (bridges, canopies, overhangs): under one, or within the operational horizontal clearance
    "min_height=*": 5.0,
}
#: Keys of the footprint rules a roof site (``start_on_roof`` / ``goal_on_roof``) does not break.
ROOF_KEYS = frozenset({"building", "building:part"})
#: Features ``tunnel=*`` (any value but ``no``) or ``location=underground`` do not bear on a site.
UNDERGROUND_VALUES = frozenset({"underground"})

_KEY_RE = re.compile(r"^[A-Za-z0-9_:.\-]+$")


@dataclass(frozen=True)
class TolaRule:
    """One take-off / landing site rule.

    Attributes
    ----------
    selector
        the area file's key: ``key=value``, ``key=v1|v2`` or ``key=*``.
    key
        the OSM tag key.
    values
        the values that match, or None: any value but ``no``.
    distance_m
        a site closer than this to a matching feature is refused, metres; 0: the rule is off.
    """

    selector: str
    key: str
    values: frozenset[str] | None
    distance_m: float

    def matches(self, get: Callable[[str], str | None]) -> bool:
        """Whether a feature's tags (``get(key)`` -> value or None) match the selector."""
        value = get(self.key)
        if value is None:
            return False
        if self.values is None:
            return value.strip().lower() not in ("no", "0", "")
        return value in self.values


def parse_selector(selector: str) -> tuple[str, frozenset[str] | None] | None:
    """``(key, values)`` of a selector (values None for ``key=*``), or None when it is not ``key=value[|value]``."""
    key, eq, rest = selector.partition("=")
    key = key.strip()
    if not eq or not _KEY_RE.match(key):
        return None
    if rest.strip() == "*":
        return key, None
    values = [v.strip() for v in rest.split("|")]
    if not values or any(not v or v == "*" for v in values):
        return None
    return key, frozenset(values)


def tola_rules_from_dict(table: Mapping[str, Any] | None = None) -> tuple[TolaRule, ...]:
    """The rules: the defaults with ``table`` (``[flight.tola_rules]``) laid over them.

    Raises [`ProblemsError`][bvlos.errors.ProblemsError] naming every bad key (a selector that is not
    ``key=value[|value]`` or ``key=*``, a distance that is not a number of metres ≥ 0).
    """
    merged: dict[str, object] = dict(DEFAULT_TOLA_RULES)
    problems = []
    if table is not None and not isinstance(table, Mapping):
        raise_problems("flight: ", [Problem("tola_rules", f"tola_rules = {table!r} must be a table of rules")])
    for selector, value in (table or {}).items():
        if parse_selector(str(selector)) is None:
            problems.append(
                Problem(
                    "tola_rules",
                    f"tola_rules key '{selector}' is not an OSM tag selector: write \"key=value\", "
                    f'"key=value1|value2" or "key=*"',
                )
            )
            continue
        if isinstance(value, bool) or not isinstance(value, int | float) or not (0 <= value < math.inf):
            problems.append(
                Problem(
                    "tola_rules",
                    f"tola_rules key '{selector}' = {value!r} must be a number of metres ≥ 0 (0 disables the rule)",
                )
            )
            continue
        merged[str(selector)] = float(value)
    raise_problems("flight: ", problems)
    rules = []
    for selector, distance in merged.items():
        parsed = parse_selector(selector)
        assert parsed is not None
        rules.append(TolaRule(selector, parsed[0], parsed[1], float(distance)))  # type: ignore[arg-type]
    return tuple(rules)


#: The default rules as [`TolaRule`][bvlos.config.tola.TolaRule]s.
DEFAULT_RULES = tola_rules_from_dict()


def active_rules(rules: tuple[TolaRule, ...]) -> tuple[TolaRule, ...]:
    """The rules that are on (distance > 0)."""
    return tuple(r for r in rules if r.distance_m > 0)


def rule_keys(rules: tuple[TolaRule, ...]) -> list[str]:
    """The OSM tag keys the rules that are on need, sorted (a file filter)."""
    return sorted({r.key for r in active_rules(rules)})
