"""The OSM tag vocabulary bvlos reads: obstacle kinds with their default heights, and telecom sites.

Shared by the raw readers ([`bvlos.io.osm`][bvlos.io.osm], [`bvlos.io.overpass`][bvlos.io.overpass]), which keep the
objects these tags select, and the ingest stage ([`bvlos.ingest.obstacles`][bvlos.ingest.obstacles],
[`bvlos.ingest.towers`][bvlos.ingest.towers]), which turns them into layers.
"""

from __future__ import annotations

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
#: Kinds that are lines even when their way is closed; they are buffered by ``line_buffer_m``.
LINE_KINDS = frozenset(
    {
        "power=line",
        "power=minor_line",
        "aerialway=cable_car",
        "aerialway=gondola",
        "aerialway=mixed_lift",
        "aerialway=chair_lift",
    }
)


def match_kind(get: Callable[[str], object], kinds: Mapping[str, float]) -> str | None:
    """The first ``key=value`` of ``kinds`` that an object carries, or None.

    ``get(key)`` returns the object's value for a key (None when absent), e.g. ``tags.get``.
    """
    for kind in kinds:
        key, _, value = kind.partition("=")
        if get(key) == value:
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
