"""Read no-fly zones: EUROCAE ED-269 JSON, ED-318 GeoJSON, plain vector files, and OSM-derived zones.

Every reader returns a zone table in EPSG:4326 with one row per zone volume and the columns of
[`ZONE_COLUMNS`][bvlos.config.rules.ZONE_COLUMNS]:

``name``
    The zone's name (or identifier).
``source``
    The file name it came from.
``kind``
    The raw restriction/type: ED-269 ``restriction``, ED-318 ``type``, a plain file's ``type`` /
    ``restriction`` / ``kind`` column (or ``ZoneRules.kind_column``), or an OSM kind
    (``aerodrome``, ``heliport``, ``helipad``, ``hospital_helipad``, ``military``, ``prison``).
``blocks``
    bool, whether the zone blocks anything (from [`ZoneRules`][bvlos.config.rules.ZoneRules]).
``lower_m``, ``upper_m``
    float, metres above ``lower_ref`` / ``upper_ref``; NaN = unlimited below / above.
``lower_ref``, ``upper_ref``
    ``"AGL"``, ``"AMSL"`` or ``"WGS84"``, the vertical reference of each limit (an unlimited limit is AGL).
``identifier``
    ED-269/ED-318 ``identifier``, a plain file's ``id``, or ``way/123`` for OSM; may be None.
``format``
    ``"ED-269"``, ``"ED-318"``, ``"vector"`` or ``"OSM"``.
``schedule``
    when the zone applies: JSON text of a [`ZoneSchedule`][bvlos.schedules.ZoneSchedule], None = always (read
    with [`schedule_of`][bvlos.schedules.schedule_of]).

Heights
    Feet convert at 0.3048 m. Each limit keeps its vertical reference: ``AGL``, ``SFC``, ``GND`` and no reference
    (counted, one [`VerticalReferenceWarning`][bvlos.errors.VerticalReferenceWarning] per file) are ``"AGL"``;
    ``AMSL`` and ``MSL`` are ``"AMSL"`` (taken as EGM96); ``WGS84`` is ``"WGS84"`` (the ellipsoid). The readers do
    not place them: [`rasterize_nofly`][bvlos.ingest.nofly.rasterize_nofly] does, over the terrain cell by cell
    when it has one, and otherwise reads every limit as above ground, with a warning for AMSL/WGS84 limits.

Circles
    An ED-269 ``Circle`` (``center = [lon, lat]``, ``radius`` in metres, as InterUSS reads it) or an
    ED-318 ``Point`` with ``extent = {subType: Circle, radius}`` (metres) becomes a 64-gon in an
    azimuthal-equidistant CRS centred on it, circumscribed (its edges touch the circle), so the polygon
    contains the whole circle and over-states it by at most 0.12 % of the radius.

Validation
    ED-269 documents are checked against ``uas_standards.eurocae_ed269.ED269Schema``, ED-318 zones
    against ``uas_standards.eurocae_ed318`` (``UASZone``, ``VerticalLayer``, ``ExtentCircle``; that
    package's ``Geometry`` union cannot tell a Polygon from a Point, so geometries are checked
    here). A document that does not conform gives one DataWarning and is still read, leniently;
    values are always taken from the JSON itself (the ED-269 model turns a limit of 100.5 into 100).
    What the reader cannot use (a geometry, a unit, a reference it does not know) is collected and
    raised as one [`InputError`][bvlos.errors.InputError] naming the file, the zone and the fix.
    Invalid geometries are repaired with ``make_valid`` and counted.

Time
    Applicability periods (ED-269 ``applicability``, ED-318 ``limitedApplicability``, a plain file's
    ``start``/``end`` or ``timeBegin``/``timeEnd``) are read by [`bvlos.io.zones.times`][bvlos.io.zones.times] into
    the ``schedule`` column; a time, day, event or date that does not parse is a problem of the file. The planner
    does not use them yet: every zone is taken as active.
"""

from __future__ import annotations

from pathlib import Path

import geopandas as gpd

from bvlos.config.rules import KIND, ZONE_COLUMNS
from bvlos.errors import InputError
from bvlos.io.zones.common import RAW_ZONE_COLUMNS, ZoneLog, finish_zones
from bvlos.io.zones.ed269 import looks_ed269, parse_ed269
from bvlos.io.zones.ed318 import looks_ed318, parse_ed318
from bvlos.io.zones.osm import read_osm_zones
from bvlos.io.zones.plain import read_plain
from bvlos.limits import load_json


# ------------------------------------------------------------------------------ entry points
def _sniff_json(path: Path) -> bool:
    with path.open("rb") as f:
        head = f.read(512).lstrip(b"\xef\xbb\xbf \t\r\n")
    return head[:1] in (b"{", b"[")


def read_zones(
    path: Path | str,
    *,
    kind_column: str | None = None,
    time_columns: tuple[str | None, str | None] = (None, None),
) -> gpd.GeoDataFrame:
    """Read a no-fly zone file; the format is detected from its content.

    Parameters
    ----------
    path
        An ED-269 JSON document (an object whose ``features`` are UAS zone versions with a
        ``geometry`` list, or a bare list of them), an ED-318 GeoJSON FeatureCollection (geometries
        with ``layer``/``extent``, or properties with ``identifier`` and ``variant``/``zoneAuthority``),
        or any vector file pyogrio reads (GeoJSON, GPKG, ...) with optional ``lower_m``/``upper_m``
        columns (metres above ground) and a kind column (see [`ZoneRules`][bvlos.config.rules.ZoneRules]).
    kind_column
        the column of a plain vector file that holds each zone's kind; by default the first of
        `KIND_COLUMNS` the file has.
    time_columns
        the columns of a plain vector file that hold when each zone starts and ends to apply (``[no_fly]
        start_column``, ``end_column``); None: ``start``/``end``, else ``timeBegin``/``timeEnd``.

    Returns
    -------
    geopandas.GeoDataFrame
        EPSG:4326, one row per zone volume, columns [`RAW_ZONE_COLUMNS`][bvlos.io.zones.common.RAW_ZONE_COLUMNS] and
        ``geometry``; [`bvlos.ingest.nofly.apply_zone_rules`][bvlos.ingest.nofly.apply_zone_rules] decides which block
        (column ``blocks``).

    Raises
    ------
    InputError
        A missing or unreadable file, broken JSON, a file without a CRS, or zones the reader cannot
        use (all such problems of the file in one message).
    """
    path = Path(path)
    if not path.is_file():
        raise InputError(f"{path}: no such no-fly zone file; check the path in [sources] no_fly")
    log_ = ZoneLog(path)
    if _sniff_json(path):
        doc = load_json(path, "no-fly zone file")
        if looks_ed269(doc):
            return finish_zones(parse_ed269(doc, log_), log_, "ED-269")
        if looks_ed318(doc):
            return finish_zones(parse_ed318(doc, log_), log_, "ED-318")
        if isinstance(doc, dict) and "features" in doc and doc.get("type") != "FeatureCollection":
            raise InputError(
                f"{path}: JSON with 'features' but neither ED-269 (zones with a 'geometry' list) nor GeoJSON "
                f'("type": "FeatureCollection"); check the format'
            )
        if not (isinstance(doc, dict) and isinstance(doc.get("type"), str)):
            raise InputError(
                f"{path}: JSON is neither ED-269, ED-318 nor GeoJSON; give a FeatureCollection or an ED-269 document"
            )
    gdf, typed = read_plain(path, kind_column, log_, time_columns)
    if not typed:
        gdf[KIND] = None
    return finish_zones(gdf, log_, "vector")


__all__ = ["RAW_ZONE_COLUMNS", "ZONE_COLUMNS", "read_osm_zones", "read_zones"]
