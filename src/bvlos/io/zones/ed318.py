"""EUROCAE ED-318 UAS zone GeoJSON."""

from __future__ import annotations

from typing import Any

import geopandas as gpd
from shapely.geometry.base import BaseGeometry

from bvlos.io.zones.common import (
    ZoneLog,
    repair_geometries,
    schema_warning,
    vertical_limits,
    zone_circle,
    zone_frame,
    zone_record,
    zone_shape,
)
from bvlos.io.zones.times import ed318_schedule

try:  # optional: schema validation of ED-318 documents
    from implicitdict import ImplicitDict
    from uas_standards.eurocae_ed318 import DatasetMetadata, ExtentCircle, UASZone, VerticalLayer
except ImportError:  # pragma: no cover - the package is a declared dependency
    UASZone = None  # type: ignore[assignment,misc]


# ------------------------------------------------------------------------------ ED-318
def _has_layer(geometry: Any) -> bool:
    if not isinstance(geometry, dict):
        return False
    if "layer" in geometry or "extent" in geometry:
        return True
    return any(_has_layer(g) for g in geometry.get("geometries") or [])


def looks_ed318(doc: Any) -> bool:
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
    log_: ZoneLog, where: str, geometry: Any, layer: Any = None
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
        geom = zone_circle(log_, where, geometry.get("coordinates"), extent.get("radius"))
    else:
        geom = zone_shape(log_, where, geometry)
    return [] if geom is None else [(geom, layer if isinstance(layer, dict) else None)]


def _validate_ed318(doc: dict[str, Any], log_: ZoneLog) -> None:
    if UASZone is None:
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
        schema_warning(log_, "ED-318", first, bad)


def parse_ed318(doc: dict[str, Any], log_: ZoneLog) -> gpd.GeoDataFrame:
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
        schedule = ed318_schedule(log_, label, props)
        for geom, layer in _ed318_volumes(log_, label, feature.get("geometry")):
            layer = layer or {}
            limits = vertical_limits(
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
            records.append(zone_record(log_, name, kind_value, limits, ident, "ED-318", schedule))
            geoms.append(geom)
    return zone_frame(records, repair_geometries(log_, geoms))
