"""Read no-fly zones: EUROCAE ED-269 JSON, ED-318 GeoJSON, plain vector files, and OSM-derived zones.

Every reader returns a zone table in EPSG:4326 with one row per zone volume and the columns of
:data:`ZONE_COLUMNS`:

``name``
    The zone's name (or identifier).
``source``
    The file name it came from.
``kind``
    The raw restriction/type: ED-269 ``restriction``, ED-318 ``type``, a plain file's ``type`` /
    ``restriction`` / ``kind`` column (or ``ZoneRules.kind_column``), or an OSM kind
    (``aerodrome``, ``heliport``, ``helipad``, ``hospital_helipad``, ``military``, ``prison``).
``blocks``
    bool, whether the zone blocks anything (from :class:`~bvlos.ingest.nofly.ZoneRules`).
``lower_m``, ``upper_m``
    float, metres above ground; NaN = unlimited below / above.
``identifier``
    ED-269/ED-318 ``identifier``, a plain file's ``id``, or ``way/123`` for OSM; may be None.
``format``
    ``"ED-269"``, ``"ED-318"``, ``"vector"`` or ``"OSM"``.

Heights
    Feet convert at 0.3048 m. bvlos has no terrain model, so limits referenced to mean sea level
    (``AMSL``) or to the ellipsoid (``WGS84``) are taken as heights above ground, with one counted
    :class:`~bvlos.errors.DataWarning` per file. That is exact at sea level; inland, an AMSL limit
    ``L`` really lies ``L - terrain`` above ground, so an upper limit is over-stated (more cubes
    blocked, the safe side) and a lower limit too (fewer cubes blocked). Give AGL limits to be exact.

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
    raised as one :class:`~bvlos.errors.InputError` naming the file, the zone and the fix.
    Invalid geometries are repaired with ``make_valid`` and counted.

Time
    Applicability periods (ED-269 ``applicability``, ED-318 ``limitedApplicability``, the Finnish
    ``timeBegin``/``timeEnd``) are not read: every zone is taken as active.
"""

from __future__ import annotations

import json
import logging
import math
import warnings
from collections import Counter
from collections.abc import Mapping
from pathlib import Path
from typing import Any

import geopandas as gpd
import numpy as np
import osmium
import pandas as pd
import shapely
from pyproj import CRS, Transformer
from shapely.geometry import Polygon, shape
from shapely.geometry.base import BaseGeometry

from bvlos.config.rules import BLOCKS, KIND, LOWER, UPPER, ZoneRules, resolve_osm_buffers
from bvlos.errors import DataWarning, InputError
from bvlos.grid import WGS84, utm_crs
from bvlos.ingest.nofly import apply_zone_rules

try:  # optional: schema validation of ED-269 / ED-318 documents
    from implicitdict import ImplicitDict
    from uas_standards.eurocae_ed269 import ED269Schema
    from uas_standards.eurocae_ed318 import DatasetMetadata, ExtentCircle, UASZone, VerticalLayer
except ImportError:  # pragma: no cover - the package is a declared dependency
    ED269Schema = None  # type: ignore[assignment,misc]

log = logging.getLogger(__name__)

#: Columns of every zone table, in order (plus ``geometry``).
ZONE_COLUMNS = ("name", "source", KIND, BLOCKS, LOWER, UPPER, "identifier", "format")
FOOT_M = 0.3048
CIRCLE_SEGMENTS = 64
#: Metres per unit of the ED-269 ``uomDimensions`` / ED-318 ``uom`` values (compared case-insensitively).
UNITS = {"M": 1.0, "FT": FOOT_M}
#: Vertical references: AGL is exact; the others are taken as AGL with a warning (no terrain model).
AGL_REFERENCES = ("AGL", "SFC", "GND")
SEA_REFERENCES = ("AMSL", "MSL", "WGS84")
#: Columns of a plain vector file that may hold the kind, tried in order.
KIND_COLUMNS = ("type", "restriction", "kind")
MAX_LISTED = 6  # problems listed in one error message
_ED269_POLYGONS = {"POLYGON": "Polygon", "MULTIPOLYGON": "MultiPolygon"}


# ------------------------------------------------------------------------------ helpers
class _Log:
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

    def warn(self, key: str, text: str) -> None:
        n = self.counts.get(key, 0)
        if n:
            warnings.warn(f"{self.path}: {n:,} {text}", DataWarning, stacklevel=4)


def circle_polygon(lon: float, lat: float, radius_m: float, segments: int = CIRCLE_SEGMENTS) -> Polygon:
    """A circle of ``radius_m`` metres around (lon, lat) as a WGS 84 polygon.

    The ``segments``-gon is built in an azimuthal-equidistant CRS centred on the circle and
    circumscribes it (vertices at ``radius / cos(π/segments)``), so it contains the whole circle.
    """
    aeqd = CRS.from_proj4(f"+proj=aeqd +lat_0={lat} +lon_0={lon} +x_0=0 +y_0=0 +datum=WGS84 +units=m +no_defs")
    to_wgs84 = Transformer.from_crs(aeqd, WGS84, always_xy=True)
    r = radius_m / math.cos(math.pi / segments)
    theta = np.arange(segments) * (2.0 * math.pi / segments)
    x, y = to_wgs84.transform(r * np.cos(theta), r * np.sin(theta))
    return Polygon(np.column_stack([x, y]))


def buffer_m(geoms: gpd.GeoSeries, distance_m: np.ndarray) -> gpd.GeoSeries:
    """Grow WGS 84 geometries by ``distance_m`` metres each (0 = unchanged), in their local UTM zone.

    Geometries are grouped by the UTM zone of their centroid, so each is buffered in a
    conformal metric CRS whatever the extent of the file; 16 segments per quarter circle.
    """
    out = geoms.copy()
    distance_m = np.asarray(distance_m, dtype=float)
    todo = distance_m > 0
    if not todo.any():
        return out
    centroids = shapely.centroid(geoms.to_numpy()[todo])
    zones = np.asarray([int(utm_crs(c.x, c.y).to_epsg() or 0) for c in centroids])  # 326zz / 327zz
    idx = np.flatnonzero(todo)
    for epsg in sorted(set(zones.tolist())):
        sel = idx[zones == epsg]
        part = gpd.GeoSeries(geoms.iloc[sel].to_numpy(), crs=geoms.crs).to_crs(epsg=epsg)
        grown = part.buffer(distance_m[sel], quad_segs=16).to_crs(geoms.crs)
        out.iloc[sel] = grown.to_numpy()
    return out


def _number(value: Any) -> float | None:
    """float of a JSON number, NaN of null; None when it is not a number."""
    if value is None:
        return math.nan
    if isinstance(value, bool) or not isinstance(value, int | float):
        return None
    return float(value)


def _limits(
    log_: _Log,
    where: str,
    lower: Any,
    upper: Any,
    uom: Any,
    lower_ref: Any,
    upper_ref: Any,
    *,
    uom_key: str,
    ref_keys: tuple[str, str],
) -> tuple[float, float]:
    """(lower_m, upper_m) metres above ground of one volume; NaN = unlimited."""
    values = []
    for key, value in (("lower", lower), ("upper", upper)):
        v = _number(value)
        if v is None or math.isinf(v):
            log_.problem(f"{where}: {key} limit {value!r} is not a number; give a number or null")
            v = math.nan
        values.append(v)
    lo, up = values
    if math.isnan(lo) and math.isnan(up):
        return lo, up
    unit = str(uom).strip().upper() if uom is not None else None
    if unit is None:
        log_.problem(f'{where}: has vertical limits but no {uom_key}; add "{uom_key}": "M" or "FT"')
        return math.nan, math.nan
    if unit not in UNITS:
        log_.problem(f"{where}: {uom_key} {uom!r} is not a known unit; use M (metres) or FT (feet)")
        return math.nan, math.nan
    factor = UNITS[unit]
    sea = False
    for key, value, ref in ((ref_keys[0], lo, lower_ref), (ref_keys[1], up, upper_ref)):
        if math.isnan(value):
            continue
        r = str(ref).strip().upper() if ref is not None else None
        if r is None:
            log_.counts["no_reference"] += 1
        elif r in SEA_REFERENCES:
            sea = True
        elif r not in AGL_REFERENCES:
            log_.problem(f"{where}: {key} {ref!r} is not a known vertical reference; use AGL or AMSL")
    if sea:
        log_.counts["sea"] += 1
    lo, up = lo * factor, up * factor
    if not (math.isnan(lo) or math.isnan(up)) and lo > up:
        log_.problem(f"{where}: lower limit {lo:g} m lies above the upper limit {up:g} m; swap them")
    return lo, up


def _check_lonlat(log_: _Log, where: str, geom: BaseGeometry) -> bool:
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


def _shape(log_: _Log, where: str, geometry: Mapping[str, Any]) -> BaseGeometry | None:
    try:
        geom = shapely.force_2d(shape({"type": geometry.get("type"), "coordinates": geometry.get("coordinates")}))
    except Exception as exc:  # shapely raises GeometryTypeError, ValueError, TypeError, IndexError ...
        log_.problem(
            f"{where}: cannot build a {geometry.get('type')!r} geometry ({type(exc).__name__}: {exc}); "
            f"give GeoJSON coordinates [[lon, lat], ...]"
        )
        return None
    return geom if _check_lonlat(log_, where, geom) else None


def _circle(log_: _Log, where: str, centre: Any, radius: Any) -> BaseGeometry | None:
    coords = [_number(c) for c in centre[:2]] if isinstance(centre, list | tuple) and len(centre) >= 2 else []
    r = _number(radius)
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


def _repair(log_: _Log, geoms: list[BaseGeometry]) -> list[BaseGeometry]:
    arr = np.asarray(geoms, dtype=object)
    if not len(arr):
        return geoms
    bad = ~shapely.is_valid(arr)
    if bad.any():
        arr[bad] = shapely.make_valid(arr[bad])
        log_.counts["repaired"] += int(bad.sum())
    return list(arr)


def _frame(records: list[dict[str, Any]], geoms: list[BaseGeometry], crs: Any = WGS84) -> gpd.GeoDataFrame:
    frame = pd.DataFrame.from_records(records, columns=[c for c in ZONE_COLUMNS if c != BLOCKS])
    frame[LOWER] = frame[LOWER].astype(float)
    frame[UPPER] = frame[UPPER].astype(float)
    return gpd.GeoDataFrame(frame, geometry=gpd.GeoSeries(geoms, crs=crs) if geoms else [], crs=crs)


def _finish(gdf: gpd.GeoDataFrame, rules: ZoneRules, log_: _Log, fmt: str) -> gpd.GeoDataFrame:
    log_.raise_if_any()
    log_.warn(
        "sea",
        "zone volume(s) have AMSL/WGS84 limits; with no terrain model they are taken as heights above ground "
        "(exact at sea level; inland a lower limit is taken too high); give AGL limits to be exact",
    )
    log_.warn("no_reference", "zone limit(s) name no vertical reference; taken as above ground (AGL)")
    log_.warn("repaired", "invalid zone geometr(y/ies) repaired with make_valid")
    log_.warn("dropped", "zone(s) with no geometry dropped")
    gdf = apply_zone_rules(gdf, rules, source=str(log_.path))
    gdf = gdf[[*ZONE_COLUMNS, gdf.geometry.name]].reset_index(drop=True)
    n_block = int(gdf[BLOCKS].sum())
    log.info("%s: %s zone volumes read (%s), %s blocking", log_.path.name, f"{len(gdf):,}", fmt, f"{n_block:,}")
    return gdf


def _schema_warning(log_: _Log, standard: str, message: str, bad: int = 1) -> None:
    warnings.warn(
        f"{log_.path}: {bad:,} part(s) do not conform to the {standard} schema of uas-standards "
        f"(first: {message}); read leniently",
        DataWarning,
        stacklevel=4,
    )


# ------------------------------------------------------------------------------ ED-269
def _record(log_: _Log, name: Any, kind: Any, lower: float, upper: float, ident: Any, fmt: str) -> dict[str, Any]:
    """One zone volume's row of :data:`ZONE_COLUMNS` (all but geometry)."""
    return {"name": str(name), "source": log_.path.name, KIND: "" if kind is None else kind,
            LOWER: lower, UPPER: upper, "identifier": ident, "format": fmt}  # fmt: skip


def _looks_ed269(doc: Any) -> bool:
    """An object with a ``features`` list of zone versions (or a bare list of them), not GeoJSON."""
    if isinstance(doc, dict):
        if doc.get("type") == "FeatureCollection" or not isinstance(doc.get("features"), list):
            return False
        zones = doc["features"]
        if not zones:
            return True
    elif isinstance(doc, list) and doc:
        zones = doc
    else:
        return False
    return all(isinstance(z, dict) for z in zones) and any(
        isinstance(z.get("geometry"), list) or "restriction" in z for z in zones
    )


def _parse_ed269(doc: Any, log_: _Log) -> gpd.GeoDataFrame:
    if ED269Schema is not None and isinstance(doc, dict):
        try:
            ED269Schema.from_dict(doc)
        except Exception as exc:  # ImplicitDict raises ValueError, also KeyError/TypeError on odd input
            _schema_warning(log_, "ED-269", str(exc).splitlines()[0][:200])
    zones: list[Any] = doc["features"] if isinstance(doc, dict) else doc
    records: list[dict[str, Any]] = []
    geoms: list[BaseGeometry] = []
    for i, zone in enumerate(zones):
        ident = zone.get("identifier")
        label = f"zone {i}" + (f" ({ident})" if ident else "")
        volumes = zone.get("geometry")
        if not isinstance(volumes, list) or not volumes:
            log_.problem(f"{label}: 'geometry' must be a non-empty list of airspace volumes")
            continue
        name = zone.get("name") or ident or label
        for j, vol in enumerate(volumes):
            where = f"{label} volume {j}"
            if not isinstance(vol, dict):
                log_.problem(f"{where}: must be an object with horizontalProjection and limits")
                continue
            hp: Any = vol.get("horizontalProjection")
            kind = str(hp.get("type", "")).strip().upper() if isinstance(hp, dict) else ""
            geom: BaseGeometry | None
            if kind == "CIRCLE":
                geom = _circle(log_, where, hp.get("center", hp.get("centre")), hp.get("radius"))
            elif kind in _ED269_POLYGONS:
                geom = _shape(log_, where, {"type": _ED269_POLYGONS[kind], "coordinates": hp.get("coordinates")})
            else:
                log_.problem(f"{where}: horizontalProjection must be a Polygon or a Circle, got {hp!r:.80}")
                geom = None
            lower, upper = _limits(
                log_,
                where,
                vol.get("lowerLimit"),
                vol.get("upperLimit"),
                vol.get("uomDimensions"),
                vol.get("lowerVerticalReference"),
                vol.get("upperVerticalReference"),
                uom_key="uomDimensions",
                ref_keys=("lowerVerticalReference", "upperVerticalReference"),
            )
            if geom is None:
                continue
            kind_value = zone.get("restriction")
            records.append(_record(log_, name, kind_value, lower, upper, ident, "ED-269"))
            geoms.append(geom)
    return _frame(records, _repair(log_, geoms))


# ------------------------------------------------------------------------------ ED-318
def _has_layer(geometry: Any) -> bool:
    if not isinstance(geometry, dict):
        return False
    if "layer" in geometry or "extent" in geometry:
        return True
    return any(_has_layer(g) for g in geometry.get("geometries") or [])


def _looks_ed318(doc: Any) -> bool:
    if not (isinstance(doc, dict) and doc.get("type") == "FeatureCollection" and isinstance(doc.get("features"), list)):
        return False
    for f in doc["features"]:
        if not isinstance(f, dict):
            continue
        props = f.get("properties") or {}
        if _has_layer(f.get("geometry")):
            return True
        if isinstance(props, dict) and "identifier" in props and ("variant" in props or "zoneAuthority" in props):
            return True
    return False


def _text(value: Any) -> str | None:
    """The text of an ED-318 TextShortType list (English first), or a plain string."""
    if isinstance(value, str):
        return value
    if isinstance(value, list):
        texts = [(t.get("lang") or "", t.get("text")) for t in value if isinstance(t, dict) and t.get("text")]
        for lang, text in texts:
            if str(lang).lower().startswith("en"):
                return str(text)
        return str(texts[0][1]) if texts else None
    return None


def _ed318_volumes(
    log_: _Log, where: str, geometry: Any, layer: Any = None
) -> list[tuple[BaseGeometry, dict[str, Any] | None]]:
    if not isinstance(geometry, dict):
        log_.problem(f"{where}: has no geometry; give a GeoJSON geometry")
        return []
    layer = geometry.get("layer", layer)
    gtype = geometry.get("type")
    if gtype == "GeometryCollection":
        out = []
        for k, member in enumerate(geometry.get("geometries") or []):
            out += _ed318_volumes(log_, f"{where} member {k}", member, layer)
        if not out:
            log_.problem(f"{where}: the GeometryCollection has no geometries")
        return out
    extent = geometry.get("extent")
    if gtype == "Point" and extent is not None:
        if not isinstance(extent, dict) or str(extent.get("subType", "")).upper() != "CIRCLE":
            log_.problem(f'{where}: extent {extent!r:.80} must be {{"subType": "Circle", "radius": metres}}')
            return []
        geom = _circle(log_, where, geometry.get("coordinates"), extent.get("radius"))
    else:
        geom = _shape(log_, where, geometry)
    return [] if geom is None else [(geom, layer if isinstance(layer, dict) else None)]


def _validate_ed318(doc: dict[str, Any], log_: _Log) -> None:
    if ED269Schema is None:
        return
    bad, first = 0, ""

    def check(value: Any, model: Any, where: str) -> None:
        nonlocal bad, first
        try:
            ImplicitDict.parse(value, model)
        except Exception as exc:  # ImplicitDict raises ValueError, also KeyError/TypeError on odd input
            bad += 1
            first = first or f"{where}: {str(exc).splitlines()[0][:160]}"

    def walk(geometry: Any, where: str) -> None:
        if not isinstance(geometry, dict):
            return
        if isinstance(geometry.get("layer"), dict):
            check(geometry["layer"], VerticalLayer, f"{where}.layer")
        if isinstance(geometry.get("extent"), dict):
            check(geometry["extent"], ExtentCircle, f"{where}.extent")
        for k, member in enumerate(geometry.get("geometries") or []):
            walk(member, f"{where}.geometries[{k}]")

    if "metadata" not in doc:
        bad, first = 1, "the FeatureCollection has no 'metadata'"
    elif isinstance(doc["metadata"], dict):
        check(doc["metadata"], DatasetMetadata, "metadata")
    for i, f in enumerate(doc["features"]):
        if isinstance(f, dict) and isinstance(f.get("properties"), dict):
            check(f["properties"], UASZone, f"features[{i}].properties")
            walk(f.get("geometry"), f"features[{i}].geometry")
    if bad:
        _schema_warning(log_, "ED-318", first, bad)


def _parse_ed318(doc: dict[str, Any], log_: _Log) -> gpd.GeoDataFrame:
    _validate_ed318(doc, log_)
    records: list[dict[str, Any]] = []
    geoms: list[BaseGeometry] = []
    for i, feature in enumerate(doc["features"]):
        props = feature.get("properties") if isinstance(feature, dict) else None
        if not isinstance(props, dict):
            log_.problem(f"feature {i}: has no properties; an ED-318 zone needs identifier and type")
            continue
        ident = props.get("identifier", feature.get("id"))
        label = f"feature {i}" + (f" ({ident})" if ident else "")
        name = _text(props.get("name")) or ident or label
        kind_value = props.get("type")
        for geom, layer in _ed318_volumes(log_, label, feature.get("geometry")):
            layer = layer or {}
            lower, upper = _limits(
                log_,
                label,
                layer.get("lower"),
                layer.get("upper"),
                layer.get("uom"),
                layer.get("lowerReference"),
                layer.get("upperReference"),
                uom_key="uom",
                ref_keys=("lowerReference", "upperReference"),
            )
            records.append(_record(log_, name, kind_value, lower, upper, ident, "ED-318"))
            geoms.append(geom)
    return _frame(records, _repair(log_, geoms))


# ------------------------------------------------------------------------------ plain vector files
def _pick_column(gdf: gpd.GeoDataFrame, names: tuple[str, ...]) -> str | None:
    lower = {str(c).lower(): c for c in gdf.columns if c != gdf.geometry.name}
    for name in names:
        if name in gdf.columns:
            return name
        if name.lower() in lower:
            return str(lower[name.lower()])
    return None


def _numeric_column(gdf: gpd.GeoDataFrame, column: str, log_: _Log) -> np.ndarray:
    if column not in gdf:
        return np.full(len(gdf), np.nan)
    raw = gdf[column]
    values = pd.to_numeric(raw, errors="coerce")
    bad = values.isna() & raw.notna() & (raw.astype(str).str.strip() != "")
    if bad.any():
        rows = ", ".join(map(str, np.flatnonzero(bad.to_numpy())[:5]))
        log_.problem(
            f"column '{column}' has values that are not numbers (rows {rows}); give metres above ground or leave empty"
        )
    return values.to_numpy(dtype=float)


def _read_plain(path: Path, rules: ZoneRules, log_: _Log) -> tuple[gpd.GeoDataFrame, bool]:
    """A vector file through pyogrio; returns the zone table and whether it has a kind column."""
    try:
        gdf = gpd.read_file(path, engine="pyogrio")
    except Exception as exc:  # pyogrio raises DataSourceError, DataLayerError, ...
        raise InputError(f"{path}: cannot read no-fly zones ({type(exc).__name__}: {exc})") from None
    if gdf.crs is None:
        raise InputError(f"{path}: no-fly zones have no CRS; set one (e.g. ogr2ogr -a_srs EPSG:4326)")
    missing = gdf.geometry.isna() | gdf.geometry.is_empty
    if missing.any():
        log_.counts["dropped"] += int(missing.sum())
        gdf = gdf[~missing.to_numpy()].reset_index(drop=True)
    kind_col = rules.kind_column
    if kind_col is not None and kind_col not in gdf:
        cols = ", ".join(str(c) for c in gdf.columns if c != gdf.geometry.name)
        raise InputError(f"{path}: kind_column '{kind_col}' is not a column of the file; columns are {cols}")
    kind_col = kind_col or _pick_column(gdf, KIND_COLUMNS)
    name_col = _pick_column(gdf, ("name",))
    id_col = _pick_column(gdf, ("id", "identifier"))
    lower = _numeric_column(gdf, LOWER, log_)
    upper = _numeric_column(gdf, UPPER, log_)
    inverted = np.flatnonzero(lower > upper)
    if len(inverted):
        log_.problem(f"rows {', '.join(map(str, inverted[:5]))} have lower_m above upper_m; swap them")
    n = len(gdf)
    if kind_col is not None:
        kinds = [("" if v is None or (isinstance(v, float) and math.isnan(v)) else v) for v in gdf[kind_col]]
    else:
        kinds = [None] * n
    ids = gdf[id_col].where(gdf[id_col].notna(), None).tolist() if id_col else [None] * n
    names = (
        [str(v) if v is not None and v == v else f"{path.name} #{i}" for i, v in enumerate(gdf[name_col])]
        if name_col
        else [str(v) if v is not None else f"{path.name} #{i}" for i, v in enumerate(ids)]
    )
    geoms = _repair(log_, list(gdf.geometry.to_numpy()))
    frame = pd.DataFrame(
        {
            "name": names,
            "source": path.name,
            KIND: kinds,
            LOWER: lower,
            UPPER: upper,
            "identifier": ids,
            "format": "vector",
        }
    )
    out = gpd.GeoDataFrame(frame, geometry=gpd.GeoSeries(geoms, crs=gdf.crs), crs=gdf.crs)
    return out.to_crs(WGS84), kind_col is not None


# ------------------------------------------------------------------------------ entry points
def _sniff_json(path: Path) -> bool:
    with path.open("rb") as f:
        head = f.read(512).lstrip(b"\xef\xbb\xbf \t\r\n")
    return head[:1] in (b"{", b"[")


def read_zones(path: Path | str, rules: ZoneRules | None = None) -> gpd.GeoDataFrame:
    """Read a no-fly zone file; the format is detected from its content.

    Parameters
    ----------
    path
        An ED-269 JSON document (an object whose ``features`` are UAS zone versions with a
        ``geometry`` list, or a bare list of them), an ED-318 GeoJSON FeatureCollection (geometries
        with ``layer``/``extent``, or properties with ``identifier`` and ``variant``/``zoneAuthority``),
        or any vector file pyogrio reads (GeoJSON, GPKG, ...) with optional ``lower_m``/``upper_m``
        columns (metres above ground) and a kind column (see :class:`~bvlos.ingest.nofly.ZoneRules`).
    rules
        Kind rules; default ``ZoneRules()``.

    Returns
    -------
    geopandas.GeoDataFrame
        EPSG:4326, one row per zone volume, columns :data:`ZONE_COLUMNS` and ``geometry``.

    Raises
    ------
    InputError
        A missing or unreadable file, broken JSON, a file without a CRS, or zones the reader cannot
        use (all such problems of the file in one message).
    """
    path = Path(path)
    rules = rules if rules is not None else ZoneRules()
    if not path.is_file():
        raise InputError(f"{path}: no such no-fly zone file; check the path in [sources] no_fly")
    log_ = _Log(path)
    if _sniff_json(path):
        try:
            doc = json.loads(path.read_text(encoding="utf-8-sig"))
        except json.JSONDecodeError as exc:
            raise InputError(
                f"{path}: not valid JSON ({exc.msg} at line {exc.lineno} column {exc.colno}); fix or re-export the file"
            ) from None
        except UnicodeDecodeError as exc:
            raise InputError(f"{path}: not UTF-8 text ({exc.reason}); save the JSON as UTF-8") from None
        if _looks_ed269(doc):
            return _finish(_parse_ed269(doc, log_), rules, log_, "ED-269")
        if _looks_ed318(doc):
            return _finish(_parse_ed318(doc, log_), rules, log_, "ED-318")
        if isinstance(doc, dict) and "features" in doc and doc.get("type") != "FeatureCollection":
            raise InputError(
                f"{path}: JSON with 'features' but neither ED-269 (zones with a 'geometry' list) nor GeoJSON "
                f'("type": "FeatureCollection"); check the format'
            )
        if not (isinstance(doc, dict) and isinstance(doc.get("type"), str)):
            raise InputError(
                f"{path}: JSON is neither ED-269, ED-318 nor GeoJSON; give a FeatureCollection or an ED-269 document"
            )
    gdf, typed = _read_plain(path, rules, log_)
    if not typed:
        gdf[KIND] = None
    return _finish(gdf, rules, log_, "vector")


# ------------------------------------------------------------------------------ OSM
#: Keys read from OSM for :func:`read_osm_zones`.
OSM_ZONE_KEYS = ("aeroway", "landuse", "military", "amenity", "healthcare")


def _osm_kind(tags: Any, is_area: bool) -> str | None:
    aeroway = tags.get("aeroway")
    if aeroway in ("aerodrome", "heliport", "helipad"):
        return str(aeroway)
    if is_area and (tags.get("landuse") == "military" or tags.get("military") not in (None, "no")):
        if tags.get("landuse") == "military" or not (tags.get("historic") or tags.get("disused")):
            return "military"
    if tags.get("amenity") == "prison":
        return "prison"
    return None


def _is_hospital(tags: Any) -> bool:
    return tags.get("amenity") == "hospital" or tags.get("healthcare") == "hospital"


def read_osm_zones(
    path: Path | str,
    buffers: Mapping[str, float] | None = None,
    *,
    bbox: tuple[float, float, float, float] | None = None,
) -> gpd.GeoDataFrame:
    """No-fly zones derived from an OSM extract (opt-in), each blocking every level.

    Kinds, from areas (closed ways, multipolygons) and, where noted, nodes:

    - ``aerodrome``: ``aeroway=aerodrome`` (areas and nodes);
    - ``heliport``: ``aeroway=heliport`` (areas and nodes);
    - ``helipad``: ``aeroway=helipad`` (areas and nodes);
    - ``hospital_helipad``: a helipad tagged ``amenity``/``healthcare=hospital`` or lying in a
      hospital area;
    - ``military``: areas with ``landuse=military``, or ``military=*`` that are not ``historic``
      or ``disused`` (old bunkers);
    - ``prison``: ``amenity=prison`` (areas and nodes).

    Parameters
    ----------
    path
        ``.osm.pbf`` / ``.osm`` file.
    buffers
        Metres to grow each kind by, over :data:`~bvlos.ingest.nofly.DEFAULT_OSM_BUFFERS`
        (aerodrome 1000, heliport 150, helipad 150, hospital_helipad = helipad, military 0,
        prison 50). Buffers are made in the local UTM zone.
    bbox
        ``(west, south, east, north)``: keep only zones (after buffering) that intersect it.

    Returns
    -------
    geopandas.GeoDataFrame
        EPSG:4326, columns :data:`ZONE_COLUMNS` (``blocks`` True, limits NaN, ``format = "OSM"``,
        ``identifier = "way/123"``) plus ``buffer_m``, and ``geometry``.
    """
    path = Path(path)
    dist = resolve_osm_buffers(buffers, f"{path}: OSM zone buffers")
    if not path.is_file():
        raise InputError(f"{path}: no such OSM file; check the path in [sources]")
    records: list[dict[str, Any]] = []
    wkbs: list[bytes | str] = []
    hospitals: list[bytes | str] = []
    factory = osmium.geom.WKBFactory()
    try:
        processor = osmium.FileProcessor(str(path)).with_areas().with_filter(osmium.filter.KeyFilter(*OSM_ZONE_KEYS))
        for obj in processor:
            if isinstance(obj, osmium.osm.Area):
                is_area = True
                osm_type, osm_id = ("way" if obj.from_way() else "relation"), obj.orig_id()
            elif isinstance(obj, osmium.osm.Node):
                is_area = False
                osm_type, osm_id = "node", obj.id
            else:  # ways and relations come again as areas when they are closed
                continue
            tags = obj.tags
            kind = _osm_kind(tags, is_area)
            hospital = _is_hospital(tags)
            if kind is None and not (hospital and is_area):
                continue
            try:
                wkb = (
                    factory.create_multipolygon(obj) if isinstance(obj, osmium.osm.Area) else factory.create_point(obj)
                )
            except RuntimeError:  # a broken ring or a node without a location
                continue
            if hospital and is_area:
                hospitals.append(wkb)
            if kind is None:
                continue
            if kind == "helipad" and hospital:
                kind = "hospital_helipad"
            records.append(
                {
                    "name": tags.get("name") or tags.get("name:en") or f"{kind} {osm_type}/{osm_id}",
                    "source": path.name,
                    KIND: kind,
                    LOWER: math.nan,
                    UPPER: math.nan,
                    "identifier": f"{osm_type}/{osm_id}",
                    "format": "OSM",
                }
            )
            wkbs.append(wkb)
    except RuntimeError as exc:
        raise InputError(f"{path}: cannot read the OSM file ({exc})") from None
    geoms = list(shapely.from_wkb(wkbs)) if wkbs else []
    gdf = _frame(records, geoms)
    gdf[BLOCKS] = True
    if len(gdf) and hospitals:
        in_hospital = shapely.intersects(gdf.geometry.to_numpy(), shapely.union_all(shapely.from_wkb(hospitals)))
        gdf.loc[(gdf[KIND] == "helipad").to_numpy() & in_hospital, KIND] = "hospital_helipad"
    gdf["buffer_m"] = gdf[KIND].map(dist).astype(float)
    if len(gdf):
        gdf = gdf.set_geometry(buffer_m(gdf.geometry, gdf["buffer_m"].to_numpy()))
    if bbox is not None and len(gdf):
        gdf = gdf[gdf.intersects(shapely.box(*bbox))]
    gdf = gdf[[*ZONE_COLUMNS, "buffer_m", gdf.geometry.name]].reset_index(drop=True)
    counts = gdf[KIND].value_counts()
    log.info(
        "%s: %s OSM no-fly zones (%s)",
        path.name,
        f"{len(gdf):,}",
        ", ".join(f"{n:,} {k}" for k, n in counts.items()) or "none",
    )
    return gdf
