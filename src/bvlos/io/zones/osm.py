"""No-fly zones derived from an OSM extract: aerodromes, helipads, military areas, prisons (a second osmium pass)."""

from __future__ import annotations

import logging
import math
from collections.abc import Mapping
from pathlib import Path
from typing import Any

import geopandas as gpd
import osmium
import shapely

from bvlos.config.rules import BLOCKS, KIND, LOWER, LOWER_REF, UPPER, UPPER_REF, ZONE_COLUMNS, resolve_osm_buffers
from bvlos.errors import InputError
from bvlos.geometry import buffer_m
from bvlos.io.osm import objects
from bvlos.io.zones.common import zone_frame
from bvlos.limits import check_decompressed

log = logging.getLogger(__name__)


# ------------------------------------------------------------------------------ OSM
#: Keys read from OSM for `read_osm_zones`.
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
        Metres to grow each kind by, over [`DEFAULT_OSM_BUFFERS`][bvlos.config.rules.DEFAULT_OSM_BUFFERS]
        (aerodrome 1000, heliport 150, helipad 150, hospital_helipad = helipad, military 0,
        prison 50). Buffers are made in the local UTM zone.
    bbox
        ``(west, south, east, north)``: keep only zones (after buffering) that intersect it.

    Returns
    -------
    geopandas.GeoDataFrame
        EPSG:4326, columns [`ZONE_COLUMNS`][bvlos.config.rules.ZONE_COLUMNS] (``blocks`` True, limits NaN, ``format =
        "OSM"``,
        ``identifier = "way/123"``) plus ``buffer_m``, and ``geometry``.
    """
    path = Path(path)
    dist = resolve_osm_buffers(buffers, f"{path}: OSM zone buffers")
    if not path.is_file():
        raise InputError(f"{path}: no such OSM file; check the path in [sources]")
    check_decompressed(path, "OSM file")
    records: list[dict[str, Any]] = []
    wkbs: list[bytes | str] = []
    hospitals: list[bytes | str] = []
    factory = osmium.geom.WKBFactory()
    try:
        processor = objects(path, OSM_ZONE_KEYS, areas=True)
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
                    LOWER_REF: "AGL",
                    UPPER_REF: "AGL",
                    "identifier": f"{osm_type}/{osm_id}",
                    "format": "OSM",
                }
            )
            wkbs.append(wkb)
    except InputError:
        raise
    except (RuntimeError, ValueError) as exc:
        raise InputError(f"{path}: cannot read the OSM file ({exc})") from None
    geoms = list(shapely.from_wkb(wkbs)) if wkbs else []
    gdf = zone_frame(records, geoms)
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
