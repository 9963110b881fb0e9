"""What every zone reader shares: the zone table's columns, vertical limits, geometry checks and the per-file log."""

from __future__ import annotations

import logging
import math
import warnings
from collections import Counter
from collections.abc import Mapping
from pathlib import Path
from typing import Any

import geopandas as gpd
import numpy as np
import pandas as pd
import shapely
from shapely.geometry import shape
from shapely.geometry.base import BaseGeometry

from bvlos.config.rules import BLOCKS, KIND, LOWER, LOWER_REF, SCHEDULE, UPPER, UPPER_REF, ZONE_COLUMNS
from bvlos.errors import DataWarning, GeometryRepairedWarning, InputError, VerticalReferenceWarning
from bvlos.geometry import circle_polygon
from bvlos.grid import WGS84

log = logging.getLogger(__name__)


#: Columns of every zone table, in order (plus ``geometry``).


#: Columns of a zone table as read, before the rules decide which zones block.
RAW_ZONE_COLUMNS = tuple(c for c in ZONE_COLUMNS if c != BLOCKS)


FOOT_M = 0.3048


#: Metres per unit of the ED-269 ``uomDimensions`` / ED-318 ``uom`` values (compared case-insensitively).
UNITS = {"M": 1.0, "FT": FOOT_M}


#: Vertical references read as above ground (``"AGL"`` in the zone table).
AGL_REFERENCES = ("AGL", "SFC", "GND")


#: Vertical references above a sea-level surface, with their name in the zone table: the geoid (``"AMSL"``, taken
#: as EGM96) or the WGS 84 ellipsoid (``"WGS84"``).
SEA_REFERENCES = {"AMSL": "AMSL", "MSL": "AMSL", "WGS84": "WGS84"}


MAX_LISTED = 6  # problems listed in one error message


# ------------------------------------------------------------------------------ helpers
class ZoneLog:
    """Problems (fatal, raised once) and counted recoverable issues of one file."""

    def __init__(self, path: Path) -> None:
        self.path = path
        self.problems: list[str] = []
        self.counts: Counter[str] = Counter()

    def problem(self, text: str) -> None:
        self.problems.append(text)

    def raise_if_any(self) -> None:
        if self.problems:
            shown = self.problems[:MAX_LISTED]
            more = len(self.problems) - len(shown)
            tail = f"; and {more} more problem(s)" if more else ""
            raise InputError(f"{self.path}: " + "; ".join(shown) + tail)

    def warn(self, key: str, text: str, category: type[DataWarning] = DataWarning) -> None:
        n = self.counts.get(key, 0)
        if n:
            warnings.warn(f"{self.path}: {n:,} {text}", category, stacklevel=4)


def number_or_none(value: Any) -> float | None:
    """float of a JSON number, NaN of null; None when it is not a number."""
    if value is None:
        return math.nan
    if isinstance(value, bool) or not isinstance(value, int | float):
        return None
    return float(value)


def vertical_limits(
    log_: ZoneLog,
    where: str,
    lower: Any,
    upper: Any,
    uom: Any,
    lower_ref: Any,
    upper_ref: Any,
    *,
    uom_key: str,
    ref_keys: tuple[str, str],
) -> tuple[float, float, str, str]:
    """(lower_m, upper_m, lower_ref, upper_ref) of one volume: metres (NaN = unlimited) above the reference,
    ``"AGL"``, ``"AMSL"`` or ``"WGS84"`` (an unlimited or unreferenced limit is ``"AGL"``)."""
    values = []
    for key, value in (("lower", lower), ("upper", upper)):
        v = number_or_none(value)
        if v is None or math.isinf(v):
            log_.problem(f"{where}: {key} limit {value!r} is not a number; give a number or null")
            v = math.nan
        values.append(v)
    lo, up = values
    if math.isnan(lo) and math.isnan(up):
        return lo, up, "AGL", "AGL"
    unit = str(uom).strip().upper() if uom is not None else None
    if unit is None:
        log_.problem(f'{where}: has vertical limits but no {uom_key}; add "{uom_key}": "M" or "FT"')
        return math.nan, math.nan, "AGL", "AGL"
    if unit not in UNITS:
        log_.problem(f"{where}: {uom_key} {uom!r} is not a known unit; use M (metres) or FT (feet)")
        return math.nan, math.nan, "AGL", "AGL"
    factor = UNITS[unit]
    refs = ["AGL", "AGL"]
    for i, (key, value, ref) in enumerate(((ref_keys[0], lo, lower_ref), (ref_keys[1], up, upper_ref))):
        if math.isnan(value):
            continue
        r = str(ref).strip().upper() if ref is not None else None
        if r is None:
            log_.counts["no_reference"] += 1
        elif r in SEA_REFERENCES:
            refs[i] = SEA_REFERENCES[r]
        elif r not in AGL_REFERENCES:
            log_.problem(f"{where}: {key} {ref!r} is not a known vertical reference; use AGL or AMSL")
    lo, up = lo * factor, up * factor
    if not (math.isnan(lo) or math.isnan(up)) and lo > up and refs[0] == refs[1]:
        log_.problem(f"{where}: lower limit {lo:g} m lies above the upper limit {up:g} m; swap them")
    return lo, up, refs[0], refs[1]


def check_lonlat(log_: ZoneLog, where: str, geom: BaseGeometry) -> bool:
    if geom.is_empty:
        log_.problem(f"{where}: the geometry is empty; give at least one ring of [lon, lat] points")
        return False
    x0, y0, x1, y1 = geom.bounds
    if not (-180 <= x0 <= x1 <= 180 and -90 <= y0 <= y1 <= 90):
        log_.problem(
            f"{where}: coordinates {[round(v, 4) for v in geom.bounds]} are not [lon, lat] degrees; "
            f"zones must be in WGS 84 with longitude first"
        )
        return False
    return True


def zone_shape(log_: ZoneLog, where: str, geometry: Mapping[str, Any]) -> BaseGeometry | None:
    try:
        geom = shapely.force_2d(shape({"type": geometry.get("type"), "coordinates": geometry.get("coordinates")}))
    except Exception as exc:  # shapely raises GeometryTypeError, ValueError, TypeError, IndexError ...
        log_.problem(
            f"{where}: cannot build a {geometry.get('type')!r} geometry ({type(exc).__name__}: {exc}); "
            f"give GeoJSON coordinates [[lon, lat], ...]"
        )
        return None
    return geom if check_lonlat(log_, where, geom) else None


def zone_circle(log_: ZoneLog, where: str, centre: Any, radius: Any) -> BaseGeometry | None:
    coords = [number_or_none(c) for c in centre[:2]] if isinstance(centre, list | tuple) and len(centre) >= 2 else []
    r = number_or_none(radius)
    if len(coords) != 2 or not all(c is not None and math.isfinite(c) for c in coords):
        log_.problem(f"{where}: circle centre {centre!r} must be [lon, lat]")
        return None
    if r is None or not (math.isfinite(r) and r > 0):
        log_.problem(f"{where}: circle radius {radius!r} must be a positive number of metres")
        return None
    lon, lat = float(centre[0]), float(centre[1])
    if not (-180 <= lon <= 180 and -90 <= lat <= 90):
        log_.problem(f"{where}: circle centre {list(centre)} is not [lon, lat] degrees")
        return None
    return circle_polygon(lon, lat, r)


def repair_geometries(log_: ZoneLog, geoms: list[BaseGeometry]) -> list[BaseGeometry]:
    arr = np.asarray(geoms, dtype=object)
    if not len(arr):
        return geoms
    bad = ~shapely.is_valid(arr)
    if bad.any():
        arr[bad] = shapely.make_valid(arr[bad])
        log_.counts["repaired"] += int(bad.sum())
    return list(arr)


def zone_frame(records: list[dict[str, Any]], geoms: list[BaseGeometry], crs: Any = WGS84) -> gpd.GeoDataFrame:
    frame = pd.DataFrame.from_records(records, columns=[c for c in ZONE_COLUMNS if c != BLOCKS])
    frame[LOWER] = frame[LOWER].astype(float)
    frame[UPPER] = frame[UPPER].astype(float)
    frame[SCHEDULE] = pd.Series([r.get(SCHEDULE) for r in records], index=frame.index, dtype=object)
    return gpd.GeoDataFrame(frame, geometry=gpd.GeoSeries(geoms, crs=crs) if geoms else [], crs=crs)


def finish_zones(gdf: gpd.GeoDataFrame, log_: ZoneLog, fmt: str) -> gpd.GeoDataFrame:
    """Raise the file's problems, warn its counted issues once each, and order the columns."""
    log_.raise_if_any()
    log_.warn(
        "no_reference",
        "zone limit(s) name no vertical reference; taken as above ground (AGL)",
        VerticalReferenceWarning,
    )
    log_.warn("repaired", "invalid zone geometr(y/ies) repaired with make_valid", GeometryRepairedWarning)
    log_.warn("dropped", "zone(s) with no geometry dropped", GeometryRepairedWarning)
    gdf = gdf[[*RAW_ZONE_COLUMNS, gdf.geometry.name]].reset_index(drop=True)
    # how many of them block follows, from bvlos.ingest.nofly
    log.debug("%s: %s zone volumes read (%s)", log_.path.name, f"{len(gdf):,}", fmt)
    return gdf


def schema_warning(log_: ZoneLog, standard: str, message: str, bad: int = 1) -> None:
    warnings.warn(
        f"{log_.path}: {bad:,} part(s) do not conform to the {standard} schema of uas-standards "
        f"(first: {message}); read leniently",
        DataWarning,
        stacklevel=4,
    )


def zone_record(
    log_: ZoneLog,
    name: Any,
    kind: Any,
    limits: tuple[float, float, str, str],
    ident: Any,
    fmt: str,
    schedule: str | None = None,
) -> dict[str, Any]:
    """One zone volume's row of [`ZONE_COLUMNS`][bvlos.config.rules.ZONE_COLUMNS] (all but geometry); ``limits`` as
    [`vertical_limits`][bvlos.io.zones.common.vertical_limits] returns them, ``schedule`` the JSON text of the
    zone's [`ZoneSchedule`][bvlos.schedules.ZoneSchedule] (None = always)."""
    lower, upper, lower_ref, upper_ref = limits
    return {"name": str(name), "source": log_.path.name, KIND: "" if kind is None else kind,
            LOWER: lower, UPPER: upper, LOWER_REF: lower_ref, UPPER_REF: upper_ref,
            "identifier": ident, "format": fmt, SCHEDULE: schedule}  # fmt: skip
