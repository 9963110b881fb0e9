"""Obstacle heights from OSM tags: buildings and building parts, and non-building obstacles.

Every height is the top of the object in metres above ground, the value the obstacle layer
keeps ([model §2][model-layers]: ``H`` is the tallest top per ground cell, so a part's ``min_height``
never lowers it).

Reading free-text values ([`parse_height`][bvlos.ingest.heights.parse_height])
    ``"12.13 m"``, ``"12.13"``, ``"12,5"`` (a comma is a decimal separator, never a thousands
    separator), ``"39 ft"``, ``"3'"`` and ``"39'6\\""`` (feet and inches), ``"7 metres"``; a list
    ``"10 m;12 m"`` gives its **largest** value (the conservative choice for an obstacle). Metres
    unless feet are named. Anything else (``"ca 20"``, ``"20-25"``, ``"12 m 3"``), a value that is
    not positive, or one above [`MAX_HEIGHT`][bvlos.ingest.heights.MAX_HEIGHT] m (a unit mistake) is no information
    (NaN). Level counts ([`parse_levels`][bvlos.ingest.heights.parse_levels]) read the same way, without units; 0 is
    allowed.

Buildings ([`building_heights`][bvlos.ingest.heights.building_heights]), first rule that applies, each building counted
under one:

1. ``height``, else ``building:height`` -> rule ``height``. When the value does not exceed
   the part's floor (``min_height``, else ``building:min_level`` ×
   [`METRES_PER_LEVEL`][bvlos.ingest.heights.METRES_PER_LEVEL]) it is read as the part's own height and added to the
   floor.
2. ``building:levels`` -> rule ``levels``: ``levels × 3 m`` plus the roof (``roof:height``,
   else ``roof:levels × 3 m``). Levels count from the ground (Simple 3D Buildings); when
   ``building:min_level`` is not below ``building:levels`` the levels are read as counted above
   it, ``(min_level + levels) × 3 m``.
3. a floor but no height or levels (a part resting on another) -> rule ``min_height``:
   ``floor + roof:height``, else ``floor + 3 m``.
4. the ``building`` value (else ``building:part``) in [`DEFAULT_HEIGHTS`][bvlos.ingest.heights.DEFAULT_HEIGHTS] ->
``type_default``;
5. [`DEFAULT_HEIGHT`][bvlos.ingest.heights.DEFAULT_HEIGHT] (10 m, three levels and a roof) -> ``default``.

A building whose outline is untagged keeps its default even where its parts are lower: the
layer keeps the tallest top per cell, so a taller part wins where it stands, and an outline
default over-states rather than under-states the obstacle.

Non-building obstacles ([`obstacle_heights`][bvlos.ingest.heights.obstacle_heights]): ``height`` when readable (rule
``height``), else the default of their kind in [`ALL_OBSTACLE_HEIGHTS`][bvlos.osmtags.ALL_OBSTACLE_HEIGHTS] (rule
``type_default``). A kind is the first of that table the object carries.

The rule is an obstacle's ``height_source``, one vocabulary for buildings and obstacles: ``height``, ``levels``,
``min_height`` (measured), ``type_default`` and ``default`` (guessed; [`GUESSED`][bvlos.ingest.heights.GUESSED]).

The obstacles the world has ([`obstacle_extents`][bvlos.ingest.heights.obstacle_extents]): each obstacle blocks from
a bottom to its top, metres above ground. The bottom is 0 (from the ground) except

- an object with ``min_height`` (canopies, shelters, anything but the paper's kinds of
  [`OBSTACLE_HEIGHTS`][bvlos.osmtags.OBSTACLE_HEIGHTS], which keep their top from the ground): from ``min_height``;
  its top is ``height`` (a
  value not above the floor is read as the object's own height and added to it, as for buildings), else
  ``min_height`` + [`FLOATING_ROOF_M`][bvlos.osmtags.FLOATING_ROOF_M] (rule ``min_height``);
- a bridge ([`BRIDGE_KINDS`][bvlos.osmtags.BRIDGE_KINDS]): its deck at ``height`` (rule ``height``), else at
  ``layer`` (at least 1) × [`METRES_PER_BRIDGE_LAYER`][bvlos.osmtags.METRES_PER_BRIDGE_LAYER] m (``type_default``),
  blocking from [`BRIDGE_DECK_M`][bvlos.osmtags.BRIDGE_DECK_M] below the deck to
  [`BRIDGE_TRAFFIC_M`][bvlos.osmtags.BRIDGE_TRAFFIC_M] above it.

Buildings' floors ([`building_floors`][bvlos.ingest.heights.building_floors]) are ``min_height``, else
``building:min_level`` × 3 m. The paper's model keeps every bottom at 0 ([model §2][model-layers]).
"""

from __future__ import annotations

import math
import re
from collections.abc import Mapping

import numpy as np
import pandas as pd
from numpy.typing import NDArray

from bvlos.osmtags import (
    ALL_OBSTACLE_HEIGHTS,
    BRIDGE_DECK_M,
    BRIDGE_KINDS,
    BRIDGE_TRAFFIC_M,
    FLOATING_ROOF_M,
    METRES_PER_BRIDGE_LAYER,
    OBSTACLE_HEIGHTS,
    kind_tags,
)

#: The height sources (rules) that are guesses rather than tags: ``[flight] unknown_height_margin_m`` is added to them.
GUESSED = frozenset({"type_default", "default"})
#: Metres per storey, for ``building:levels``, ``roof:levels`` and ``building:min_level``.
METRES_PER_LEVEL = 3.0
FEET = 0.3048
#: Height of a building with no height, levels or known type, metres.
DEFAULT_HEIGHT = 10.0
#: Tagged heights above this many metres are taken as unit mistakes (the tallest building is 828 m).
MAX_HEIGHT = 1000.0
#: Level counts above this are taken as mistakes.
MAX_LEVELS = 300.0

#: Default heights in metres by building type, for buildings with no height or level tags.
#: Typical heights of the type (storeys × 3 m + roof), rounded up where types vary.
DEFAULT_HEIGHTS: dict[str, float] = {
    # homes
    "house": 7.0,
    "detached": 7.0,
    "semidetached_house": 7.0,
    "terrace": 8.0,
    "bungalow": 4.0,
    "residential": 12.0,
    "apartments": 18.0,
    "dormitory": 15.0,
    "farm": 7.0,
    "houseboat": 4.0,
    "static_caravan": 3.0,
    "allotment_house": 3.0,
    # work and trade
    "hotel": 18.0,
    "office": 18.0,
    "commercial": 12.0,
    "retail": 8.0,
    "supermarket": 7.0,
    "industrial": 10.0,
    "manufacture": 10.0,
    "factory": 12.0,
    "warehouse": 9.0,
    "data_center": 12.0,
    "hangar": 12.0,
    "parking": 12.0,
    # public
    "public": 15.0,
    "civic": 15.0,
    "government": 15.0,
    "school": 12.0,
    "kindergarten": 6.0,
    "college": 15.0,
    "university": 15.0,
    "hospital": 18.0,
    "museum": 15.0,
    "fire_station": 10.0,
    "sports_hall": 10.0,
    "sports_centre": 12.0,
    "grandstand": 10.0,
    "stadium": 20.0,
    "train_station": 12.0,
    "transportation": 8.0,
    # worship
    "church": 20.0,
    "cathedral": 30.0,
    "chapel": 10.0,
    "mosque": 15.0,
    "synagogue": 15.0,
    "temple": 12.0,
    "shrine": 4.0,
    "bell_tower": 25.0,
    # tall structures mapped as buildings
    "tower": 30.0,
    "chimney": 40.0,
    "water_tower": 30.0,
    "silo": 20.0,
    "lighthouse": 20.0,
    "storage_tank": 10.0,
    # farm buildings
    "barn": 8.0,
    "farm_auxiliary": 6.0,
    "cowshed": 6.0,
    "stable": 5.0,
    "sty": 3.0,
    # small structures
    "garage": 3.0,
    "garages": 3.0,
    "carport": 3.0,
    "shed": 3.0,
    "hut": 3.0,
    "kiosk": 3.0,
    "cabin": 4.0,
    "boathouse": 4.0,
    "gatehouse": 5.0,
    "bunker": 3.0,
    "toilets": 3.0,
    "roof": 5.0,
    "pavilion": 4.0,
    "greenhouse": 3.0,
    "service": 4.0,
    "utility": 4.0,
    "transformer_tower": 10.0,
    "container": 3.0,
    "construction": 10.0,
    "bridge": 10.0,
    "ship": 10.0,
}

_FEET_UNITS = ("ft", "feet", "foot", "'")
_VALUE = re.compile(
    r"^\s*(?P<num>\d+(?:[.,]\d+)?|[.,]\d+)\s*(?P<unit>m|meters?|metres?|ft|feet|foot|')?\s*$",
    re.IGNORECASE,
)
_FEET_INCHES = re.compile(r"^\s*(?P<ft>\d+(?:[.,]\d+)?)\s*'\s*(?P<in>\d+(?:[.,]\d+)?)\s*(?:\"|''|in)?\s*$")
_LEVELS = re.compile(r"^\s*(?P<num>-?\d+(?:[.,]\d+)?)\s*$")


def _is_missing(text: object) -> bool:
    return text is None or (isinstance(text, float) and math.isnan(text)) or text is pd.NA


def _one_height(part: str) -> float:
    match = _VALUE.match(part)
    if match:
        value = float(match.group("num").replace(",", "."))
        unit = (match.group("unit") or "m").lower()
        return value * FEET if unit in _FEET_UNITS else value
    match = _FEET_INCHES.match(part)
    if match:
        feet = float(match.group("ft").replace(",", ".")) + float(match.group("in").replace(",", ".")) / 12.0
        return feet * FEET
    return math.nan


def parse_height(text: object) -> float:
    """Metres from a free-text OSM height (see the module docstring); NaN when unreadable.

    Parameters
    ----------
    text
        a tag value (``str``), or a number already in metres.

    Returns
    -------
    float
        metres, positive and at most [`MAX_HEIGHT`][bvlos.ingest.heights.MAX_HEIGHT], or NaN.
    """
    if _is_missing(text):
        return math.nan
    if isinstance(text, int | float | np.integer | np.floating):
        value = float(text)
    else:
        values = [_one_height(part) for part in str(text).split(";")]
        value = math.nan if any(math.isnan(v) for v in values) else max(values)
    return value if 0 < value <= MAX_HEIGHT else math.nan


def parse_levels(text: object) -> float:
    """A level count from ``building:levels``, ``roof:levels`` or ``building:min_level``.

    Decimal comma allowed, ``"2;3"`` gives 3; negative values (levels below ground) and
    unreadable text give NaN, as do counts above [`MAX_LEVELS`][bvlos.ingest.heights.MAX_LEVELS].
    """
    if _is_missing(text):
        return math.nan
    if isinstance(text, int | float | np.integer | np.floating):
        values = [float(text)]
    else:
        values = []
        for part in str(text).split(";"):
            match = _LEVELS.match(part)
            if not match:
                return math.nan
            values.append(float(match.group("num").replace(",", ".")))
    value = max(values)
    return value if 0 <= value <= MAX_LEVELS else math.nan


def _column(tags: pd.DataFrame, key: str) -> pd.Series:
    return tags[key] if key in tags else pd.Series(np.nan, index=tags.index, dtype=object)


def _heights(tags: pd.DataFrame, key: str) -> pd.Series:
    return _column(tags, key).map(parse_height).astype(float)


def _levels(tags: pd.DataFrame, key: str) -> pd.Series:
    return _column(tags, key).map(parse_levels).astype(float)


def building_heights(tags: pd.DataFrame) -> tuple[NDArray[np.float64], pd.Series]:
    """Heights in metres of buildings and building parts from their OSM tag columns.

    Parameters
    ----------
    tags
        one row per building (k rows); any of the columns ``height``, ``building:height``,
        ``min_height``, ``building:levels``, ``roof:levels``, ``roof:height``,
        ``building:min_level``, ``building``, ``building:part`` (free text, missing = None/NaN).

    Returns
    -------
    heights
        float64 (k,), metres above ground of each building's top.
    rule
        str (k,): the rule that gave each height (``height``, ``levels``, ``min_height``,
        ``type_default``, ``default``; see the module docstring).
    """
    tagged = _heights(tags, "height").fillna(_heights(tags, "building:height"))
    floor = _heights(tags, "min_height").fillna(_levels(tags, "building:min_level").clip(lower=0) * METRES_PER_LEVEL)
    floor = floor.fillna(0.0)
    tagged = tagged.where(tagged > floor, floor + tagged)

    levels = _levels(tags, "building:levels")
    min_level = _levels(tags, "building:min_level").fillna(0.0)
    levels = levels.where(levels > min_level, min_level + levels)
    roof = _heights(tags, "roof:height").fillna(_levels(tags, "roof:levels").fillna(0.0) * METRES_PER_LEVEL)
    by_levels = (levels * METRES_PER_LEVEL + roof).where(levels > 0)
    on_floor = (floor + _heights(tags, "roof:height").fillna(METRES_PER_LEVEL)).where(floor > 0)

    building = _column(tags, "building")
    kind = building.where(building.notna(), _column(tags, "building:part"))
    by_type = kind.map(DEFAULT_HEIGHTS).astype(float)

    out = tagged.copy()
    rule = pd.Series("height", index=tags.index, dtype=object)
    for values, name in ((by_levels, "levels"), (on_floor, "min_height"), (by_type, "type_default")):
        use = out.isna() & values.notna()
        out[use], rule[use] = values[use], name
    use = out.isna()
    out[use], rule[use] = DEFAULT_HEIGHT, "default"
    return out.to_numpy(dtype=float), rule


def building_floors(tags: pd.DataFrame) -> NDArray[np.float64]:
    """float64 (k,): the floor of each building part, metres above ground: ``min_height``, else ``building:min_level``
    × 3 m, else 0; a floor at or above the part's top (``heights``) is no floor."""
    floor = _heights(tags, "min_height").fillna(_levels(tags, "building:min_level").clip(lower=0) * METRES_PER_LEVEL)
    return floor.fillna(0.0).to_numpy(dtype=float)


def obstacle_kinds(tags: pd.DataFrame, kinds: Mapping[str, float] | None = None) -> pd.Series:
    """The kind (of ``kinds``, default [`ALL_OBSTACLE_HEIGHTS`][bvlos.osmtags.ALL_OBSTACLE_HEIGHTS]) of each row, or
    None: the first whose every tag the row carries."""
    kinds = ALL_OBSTACLE_HEIGHTS if kinds is None else kinds
    out = np.full(len(tags), None, dtype=object)
    for kind in kinds:
        match = np.asarray(pd.isna(out), dtype=bool)
        for key, value in kind_tags(kind):
            if key not in tags:
                match[:] = False
                break
            column = tags[key]
            hit = column.notna() if value == "*" else (column == value)
            match &= hit.to_numpy(dtype=bool, na_value=False)
        out[match] = kind
    return pd.Series(out, index=tags.index, dtype=object)


def obstacle_heights(
    tags: pd.DataFrame, kind: pd.Series, kinds: Mapping[str, float] | None = None
) -> tuple[NDArray[np.float64], pd.Series]:
    """Heights in metres of non-building obstacles: ``height`` tag, else the kind's default.

    Parameters
    ----------
    tags
        one row per obstacle (k rows), with a ``height`` column when tagged.
    kind
        str (k,): each row's ``key=value`` kind (see [`obstacle_kinds`][bvlos.ingest.heights.obstacle_kinds]).
    kinds
        default height in metres per kind; [`ALL_OBSTACLE_HEIGHTS`][bvlos.osmtags.ALL_OBSTACLE_HEIGHTS] when None.

    Returns
    -------
    heights
        float64 (k,), metres above ground (NaN for a row whose kind has no default).
    rule
        str (k,): ``height`` or ``type_default``.
    """
    kinds = ALL_OBSTACLE_HEIGHTS if kinds is None else kinds
    tagged = _heights(tags, "height")
    default = kind.map(dict(kinds)).astype(float)
    rule = pd.Series("height", index=tags.index, dtype=object).where(tagged.notna(), "type_default")
    return tagged.fillna(default).to_numpy(dtype=float), rule


def obstacle_extents(
    tags: pd.DataFrame, kind: pd.Series, kinds: Mapping[str, float] | None = None
) -> tuple[NDArray[np.float64], NDArray[np.float64], pd.Series]:
    """The vertical extent of non-building obstacles: bottom and top, metres above ground, and the rule of the top.

    [`obstacle_heights`][bvlos.ingest.heights.obstacle_heights], with floating objects (``min_height``) and bridge
    decks as the module docstring says.

    Returns
    -------
    tops, bottoms
        float64 (k,), metres above ground (NaN top: the kind has no default; bottom 0: from the ground).
    rule
        str (k,): ``height``, ``min_height`` or ``type_default``.
    """
    tops, rule = obstacle_heights(tags, kind, kinds)
    tagged = _heights(tags, "height").to_numpy(dtype=float)
    floor = _heights(tags, "min_height").fillna(0.0).to_numpy(dtype=float)
    bottoms = np.zeros(len(tags))
    # the paper's kinds keep the paper's reading (their top from the ground) in every preset
    floats = (floor > 0) & ~kind.isin(BRIDGE_KINDS).to_numpy() & ~kind.isin(list(OBSTACLE_HEIGHTS)).to_numpy()
    own = np.where(tagged > floor, tagged, floor + tagged)  # a height not above the floor is the object's own
    tops = np.where(floats, np.where(np.isfinite(tagged), own, floor + FLOATING_ROOF_M), tops)
    rule = rule.where(~(floats & ~np.isfinite(tagged)), "min_height")
    bottoms = np.where(floats, floor, bottoms)
    bridge = kind.isin(BRIDGE_KINDS).to_numpy()
    if bridge.any():
        layer = pd.to_numeric(_column(tags, "layer"), errors="coerce").fillna(1.0).clip(lower=1.0).to_numpy(float)
        deck = np.where(np.isfinite(tagged), tagged, layer * METRES_PER_BRIDGE_LAYER)
        tops = np.where(bridge, deck + BRIDGE_TRAFFIC_M, tops)
        bottoms = np.where(bridge, np.maximum(deck - BRIDGE_DECK_M, 0.0), bottoms)
    return np.asarray(tops, dtype=float), np.asarray(bottoms, dtype=float), rule
