"""EUROCAE ED-269 UAS zone documents (JSON)."""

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
from bvlos.io.zones.times import ed269_schedule

try:  # optional: schema validation of ED-269 documents
    from uas_standards.eurocae_ed269 import ED269Schema
except ImportError:  # pragma: no cover - the package is a declared dependency
    ED269Schema = None  # type: ignore[assignment,misc]


ED269_POLYGONS = {"POLYGON": "Polygon", "MULTIPOLYGON": "MultiPolygon"}


def looks_ed269(doc: Any) -> bool:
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


def parse_ed269(doc: Any, log_: ZoneLog) -> gpd.GeoDataFrame:
    if ED269Schema is not None and isinstance(doc, dict):
        try:
            ED269Schema.from_dict(doc)
        except Exception as exc:  # ImplicitDict raises ValueError, also KeyError/TypeError on odd input
            schema_warning(log_, "ED-269", str(exc).splitlines()[0][:200])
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
        schedule = ed269_schedule(log_, label, zone)
        for j, vol in enumerate(volumes):
            where = f"{label} volume {j}"
            if not isinstance(vol, dict):
                log_.problem(f"{where}: must be an object with horizontalProjection and limits")
                continue
            hp: Any = vol.get("horizontalProjection")
            kind = str(hp.get("type", "")).strip().upper() if isinstance(hp, dict) else ""
            geom: BaseGeometry | None
            if kind == "CIRCLE":
                geom = zone_circle(log_, where, hp.get("center", hp.get("centre")), hp.get("radius"))
            elif kind in ED269_POLYGONS:
                geom = zone_shape(log_, where, {"type": ED269_POLYGONS[kind], "coordinates": hp.get("coordinates")})
            else:
                log_.problem(f"{where}: horizontalProjection must be a Polygon or a Circle, got {hp!r:.80}")
                geom = None
            limits = vertical_limits(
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
            records.append(zone_record(log_, name, kind_value, limits, ident, "ED-269", schedule))
            geoms.append(geom)
    return zone_frame(records, repair_geometries(log_, geoms))
