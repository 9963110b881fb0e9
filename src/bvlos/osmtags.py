"""The OSM tag vocabulary bvlos reads: obstacle kinds with their default heights, and telecom sites.

Shared by the raw readers ([`bvlos.io.osm`][bvlos.io.osm], [`bvlos.io.overpass`][bvlos.io.overpass]), which keep the
objects these tags select, and the ingest stage ([`bvlos.ingest.obstacles`][bvlos.ingest.obstacles],
[`bvlos.ingest.towers`][bvlos.ingest.towers]), which turns them into layers.
"""

from __future__ import annotations

import functools
from collections.abc import Callable, Mapping

#: Default heights in metres of non-building obstacles by ``key=value``, for objects with no
#: readable ``height``. Order matters: an object takes the first kind it carries.
OBSTACLE_HEIGHTS: dict[str, float] = {
    "man_made=communications_tower": 100.0,
    "man_made=chimney": 40.0,
    "man_made=crane": 40.0,
    "man_made=mast": 30.0,
    "man_made=tower": 30.0,
    "man_made=water_tower": 30.0,
    "man_made=lighthouse": 20.0,
    "man_made=silo": 20.0,
    "man_made=storage_tank": 10.0,
    "man_made=flagpole": 10.0,
    "man_made=utility_pole": 10.0,
    "generator:source=wind": 150.0,  # wind turbine: hub plus blade
    "power=tower": 40.0,
    "power=portal": 15.0,
    "power=pole": 10.0,
    "power=catenary_mast": 8.0,
    "power=line": 20.0,
    "power=minor_line": 10.0,
    "aerialway=pylon": 15.0,
    "aerialway=cable_car": 15.0,
    "aerialway=gondola": 15.0,
    "aerialway=mixed_lift": 15.0,
    "aerialway=chair_lift": 10.0,
}
#: The obstacles the world has beyond [`OBSTACLE_HEIGHTS`][bvlos.osmtags.OBSTACLE_HEIGHTS], read under ``[flight]
#: world_obstacles`` (the operational preset): default tops in metres (rule ``type_default``), each with its real
#: vertical extent (see [`bvlos.ingest.heights`][bvlos.ingest.heights], "The obstacles the world has"). A kind is
#: ``key=value``, ``key=*`` (any value) or several joined by ``+`` (all of them). After the paper's kinds: an object
#: of both keeps the paper's kind.
WORLD_OBSTACLE_HEIGHTS: dict[str, float] = {
    # bridge decks (top: the deck plus what drives on it, see BRIDGE_TRAFFIC_M)
    "bridge=yes": 5.0,
    "bridge=viaduct": 5.0,
    "bridge=aqueduct": 5.0,
    "bridge=movable": 5.0,
    "bridge=cantilever": 5.0,
    "bridge=covered": 5.0,
    "man_made=bridge": 5.0,
    # roofs that float: canopies and shelters (a floor from min_height, else from the ground)
    "man_made=canopy": 5.0,
    "amenity=shelter": 3.0,
    # overhead contact lines: the catenary above the rail or the road
    "railway=rail+electrified=contact_line": 7.0,
    "railway=tram+electrified=contact_line": 7.0,
    "railway=light_rail+electrified=contact_line": 7.0,
    "railway=subway+electrified=contact_line": 7.0,
    "trolley_wire=yes": 7.0,
    # trees and woodland (Finland's mature spruce and pine stands reach 20-25 m)
    "natural=tree": 15.0,
    "natural=tree_row": 15.0,
    "natural=wood": 25.0,
    "landuse=forest": 25.0,
    # anything else that floats
    "min_height=*": 3.0,
}
#: Every kind read from OSM files: the paper's, then the world's.
ALL_OBSTACLE_HEIGHTS: dict[str, float] = {**OBSTACLE_HEIGHTS, **WORLD_OBSTACLE_HEIGHTS}
#: Bridge kinds: a deck at ``height`` (else ``layer`` ×
#: [`METRES_PER_BRIDGE_LAYER`][bvlos.osmtags.METRES_PER_BRIDGE_LAYER] m), blocking from
#: [`BRIDGE_DECK_M`][bvlos.osmtags.BRIDGE_DECK_M] below to [`BRIDGE_TRAFFIC_M`][bvlos.osmtags.BRIDGE_TRAFFIC_M] above.
BRIDGE_KINDS = frozenset(k for k in WORLD_OBSTACLE_HEIGHTS if k.startswith("bridge=") or k == "man_made=bridge")
#: Metres per OSM ``layer`` of a bridge deck without ``height`` (a road over a road clears about 4.5-5 m).
METRES_PER_BRIDGE_LAYER = 5.0
#: Depth of a bridge's structure below its deck, metres.
BRIDGE_DECK_M = 2.0
#: What stands on a bridge deck, metres: lorries (4 m) and, on rail bridges, the catenary (up to 7 m).
BRIDGE_TRAFFIC_M = 7.0
#: Height of a floating roof above its ``min_height`` when it has no ``height``, metres.
FLOATING_ROOF_M = 3.0
#: Radius of a tree's crown without ``diameter_crown``, metres (nodes and tree rows).
TREE_CROWN_RADIUS_M = 3.0
#: Kinds that are areas even when the extract cut their way: a cut closed way is closed from the nodes present.
AREA_KINDS = frozenset({"natural=wood", "landuse=forest"})
#: Kinds that are lines even when their way is closed; they are buffered by ``line_buffer_m`` (tree rows by
#: their crown radius).
LINE_KINDS = frozenset(
    {
        "power=line",
        "power=minor_line",
        "aerialway=cable_car",
        "aerialway=gondola",
        "aerialway=mixed_lift",
        "aerialway=chair_lift",
        "railway=rail+electrified=contact_line",
        "railway=tram+electrified=contact_line",
        "railway=light_rail+electrified=contact_line",
        "railway=subway+electrified=contact_line",
        "trolley_wire=yes",
        "natural=tree_row",
        *BRIDGE_KINDS - {"man_made=bridge"},
    }
)


@functools.cache
def kind_tags(kind: str) -> tuple[tuple[str, str], ...]:
    """The ``(key, value)`` conditions of a kind (``a=b+c=d``: both; value ``*``: any value); parsed once per kind
    (an OSM file's every object is tested against every kind)."""
    return tuple((key, value) for key, _, value in (part.partition("=") for part in kind.split("+")))


def kind_keys(kinds: Mapping[str, float]) -> list[str]:
    """Every tag key the kinds test, in order, once."""
    return list(dict.fromkeys(key for kind in kinds for key, _ in kind_tags(kind)))


def match_kind(get: Callable[[str], object], kinds: Mapping[str, float]) -> str | None:
    """The first kind of ``kinds`` whose every ``key=value`` an object carries, or None.

    ``get(key)`` returns the object's value for a key (None when absent), e.g. ``tags.get``.
    """
    for kind in kinds:
        if all((get(key) is not None) if value == "*" else get(key) == value for key, value in kind_tags(kind)):
            return kind
    return None


#: ``communication:*`` keys of OSM telecom sites and the radio each names.
OSM_RADIO_KEYS = {
    "communication:gsm": "GSM",
    "communication:umts": "UMTS",
    "communication:lte": "LTE",
    "communication:5g": "NR",
    "communication:nr": "NR",
}
#: Tags read from OSM telecom sites.
TELECOM_TAGS = (
    "telecom",
    "communication:mobile_phone",
    "man_made",
    "tower:type",
    *OSM_RADIO_KEYS,
    "operator",
    "height",
    "name",
)


def is_telecom_site(get: Callable[[str], object]) -> bool:
    """Whether an OSM object is a mobile-network site; ``get(key)`` returns its tag value or None.

    ``telecom=antenna|bts``, ``communication:mobile_phone`` other than ``no``, or
    ``man_made=mast|tower`` with ``tower:type=communication``.
    """
    mobile = get("communication:mobile_phone")
    return (
        get("telecom") in ("antenna", "bts")
        or (mobile is not None and mobile != "no")
        or (get("man_made") in ("mast", "tower") and get("tower:type") == "communication")
    )


# ------------------------------------------------------------------------------ filters
