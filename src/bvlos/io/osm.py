"""Read OSM extracts (``.osm.pbf``, ``.osm`` XML, ``.osm.bz2``/``.gz``) with pyosmium.

Three raw tables come out of one pass over the file (:func:`read_osm`; buildings alone from
:func:`read_osm_buildings`):

buildings
    areas tagged ``building`` or ``building:part``: closed ways and multipolygon relations,
    assembled by libosmium (inner rings are holes). Buildings mapped as nodes have no footprint
    and are left out (in Helsinki they are almost all ``building=entrance`` door nodes). A way
    that cannot be assembled (nodes missing because the extract cut it at its edge, or a
    self-intersecting ring) is dropped and counted, unless ``partial_ways=True``, which builds
    its footprint from the nodes the extract has (repaired with ``make_valid``).
obstacles
    non-building obstacles (towers, masts, chimneys, power lines, ...) as tagged features; the
    ingest stage gives them heights and footprints (:func:`bvlos.ingest.obstacles.obstacles_from_features`).
telecom
    mobile-network sites as tagged features; :func:`bvlos.ingest.towers.cells_from_osm` makes
    them tower source rows.

Each GeoDataFrame's ``attrs`` carries the counts of what was read and left out (also logged):
``attrs["tagged"]`` the OSM objects tagged ``building`` (``building nodes``, ``building ways``,
``building relations``) and parts (``part ways``, ``part relations``, parts that are not also
tagged ``building``); ``attrs["dropped"]`` the objects left out by reason.
"""

from __future__ import annotations

import logging
from collections import Counter
from collections.abc import Mapping
from dataclasses import dataclass
from pathlib import Path

import geopandas as gpd
import osmium
import pandas as pd
import shapely

from bvlos.errors import InputError
from bvlos.grid import WGS84
from bvlos.osmtags import LINE_KINDS, OBSTACLE_HEIGHTS, TELECOM_TAGS, is_telecom_site, match_kind

log = logging.getLogger(__name__)

#: Tags kept as columns of the buildings table.
BUILDING_TAGS = (
    "building",
    "building:part",
    "height",
    "building:height",
    "min_height",
    "building:levels",
    "roof:levels",
    "building:min_level",
    "name",
    "roof:height",
)
#: Columns of the buildings table, before its geometry.
BUILDING_COLUMNS = [*BUILDING_TAGS, "osm_type", "osm_id"]
#: Tags read from obstacle objects, besides the keys of their kinds.
OBSTACLE_TAGS = ("height", "diameter", "rotor:diameter", "location", "layer", "name", "building", "building:part")

Bbox = tuple[float, float, float, float]


@dataclass(frozen=True)
class OsmFeatures:
    """What one pass over an OSM file gives; tables not asked for are empty."""

    buildings: gpd.GeoDataFrame
    obstacles: gpd.GeoDataFrame
    telecom: pd.DataFrame


def empty_buildings() -> gpd.GeoDataFrame:
    """A buildings table with no rows (the columns of :func:`read_osm_buildings`)."""
    return gpd.GeoDataFrame(pd.DataFrame(columns=BUILDING_COLUMNS, dtype=object), geometry=[], crs=WGS84)


def _tags(tags: osmium.osm.TagList, keys: tuple[str, ...]) -> dict[str, object]:
    return {k: tags.get(k) for k in keys}


def _polygon(coords: list[tuple[float, float]]) -> shapely.Geometry | None:
    """A valid (multi)polygon from a ring of coordinates, or None."""
    if len(set(coords)) < 3:
        return None
    ring = coords if coords[0] == coords[-1] else [*coords, coords[0]]
    geom = shapely.make_valid(shapely.Polygon(ring))
    polys = shapely.get_parts(geom)
    polys = polys[shapely.get_type_id(polys) == 3]  # the polygons of a repaired ring
    return shapely.multipolygons(polys) if len(polys) else None


def _frame(records: list[dict[str, object]], geoms: list[object], columns: list[str]) -> gpd.GeoDataFrame:
    frame = pd.DataFrame.from_records(records, columns=columns)
    return gpd.GeoDataFrame(frame, geometry=geoms if geoms else [], crs=WGS84)


def _clip(gdf: gpd.GeoDataFrame, bbox: Bbox | None) -> gpd.GeoDataFrame:
    if bbox is not None and len(gdf):
        gdf = gdf[gdf.intersects(shapely.box(*bbox))]
    return gdf.reset_index(drop=True)


def _scan(
    path: Path,
    *,
    buildings: bool,
    kinds: Mapping[str, float] | None,
    telecom: bool,
    partial_ways: bool,
) -> tuple[gpd.GeoDataFrame, gpd.GeoDataFrame, gpd.GeoDataFrame]:
    """Raw tables of one pass: building areas, obstacle candidates and telecom candidates (EPSG:4326)."""
    keys: set[str] = set()
    if buildings:
        keys |= {"building", "building:part"}
    if kinds is not None:
        keys |= {k.partition("=")[0] for k in kinds}
    if telecom:
        keys |= {"telecom", "communication:mobile_phone", "man_made"}
    obstacle_columns = list(dict.fromkeys([*(k.partition("=")[0] for k in kinds or ()), *OBSTACLE_TAGS]))
    b_rec: list[dict[str, object]] = []
    b_wkb: list[str] = []  # hex WKB
    o_rec: list[dict[str, object]] = []
    o_geom: list[object] = []
    t_rec: list[dict[str, object]] = []
    t_geom: list[object] = []
    pending: dict[int, tuple[dict[str, object], list[tuple[float, float]], bool]] = {}  # ways awaiting an area
    assembled: set[int] = set()
    tagged: Counter[str] = Counter()
    dropped: Counter[str] = Counter()
    factory = osmium.geom.WKBFactory()
    processor = osmium.FileProcessor(str(path))
    processor = processor.with_areas() if (buildings or kinds is not None) else processor.with_locations()
    processor = processor.with_filter(osmium.filter.KeyFilter(*sorted(keys)))
    try:
        for obj in processor:
            tags = obj.tags
            is_building = buildings and ("building" in tags or "building:part" in tags)
            if isinstance(obj, osmium.osm.Area):
                if is_building:
                    try:
                        wkb = factory.create_multipolygon(obj)
                    except RuntimeError:
                        continue
                    rec = _tags(tags, BUILDING_TAGS)
                    rec["osm_type"] = "way" if obj.from_way() else "relation"
                    rec["osm_id"] = obj.orig_id()
                    if obj.from_way():
                        assembled.add(obj.orig_id())
                    b_rec.append(rec)
                    b_wkb.append(wkb)
                elif kinds is not None and not obj.from_way() and match_kind(tags.get, kinds):
                    try:
                        wkb = factory.create_multipolygon(obj)
                    except RuntimeError:
                        dropped["obstacle relations not assembled"] += 1
                        continue
                    rec = _tags(tags, tuple(obstacle_columns))
                    rec["osm_type"], rec["osm_id"] = "relation", obj.orig_id()
                    o_rec.append(rec)
                    o_geom.append(shapely.from_wkb(wkb))
                continue
            kind = match_kind(tags.get, kinds) if kinds is not None else None
            site = telecom and is_telecom_site(tags.get)
            if isinstance(obj, osmium.osm.Relation):
                if is_building:
                    tagged[("building" if "building" in tags else "part") + " relations"] += 1
                continue
            if isinstance(obj, osmium.osm.Node):
                if is_building:
                    tagged["building nodes" if "building" in tags else "part nodes"] += 1
                if not (kind or site):
                    continue
                geom: object = shapely.Point(obj.location.lon, obj.location.lat)
                osm_type = "node"
            elif isinstance(obj, osmium.osm.Way):
                coords = [(n.lon, n.lat) for n in obj.nodes if n.location.valid()]
                closed = len(obj.nodes) > 3 and obj.nodes[0].ref == obj.nodes[-1].ref
                if is_building:
                    tagged[("building" if "building" in tags else "part") + " ways"] += 1
                    if not closed:
                        dropped["open building ways"] += 1
                    else:
                        rec = _tags(tags, BUILDING_TAGS)
                        rec["osm_type"], rec["osm_id"] = "way", obj.id
                        pending[obj.id] = (rec, coords, len(coords) == len(obj.nodes))
                if not (kind or site):
                    continue
                if closed and kind not in LINE_KINDS and len(coords) == len(obj.nodes):
                    geom = _polygon(coords)
                elif len(coords) >= 2:
                    geom = shapely.LineString(coords)
                elif coords:
                    geom = shapely.Point(coords[0])
                else:
                    geom = None
                osm_type = "way"
            else:
                continue
            if kind:
                rec = _tags(tags, tuple(obstacle_columns))
                rec["osm_type"], rec["osm_id"] = osm_type, obj.id
                o_rec.append(rec)
                o_geom.append(geom)
            if site:
                rec = _tags(tags, TELECOM_TAGS)
                rec["osm_type"], rec["osm_id"] = osm_type, obj.id
                t_rec.append(rec)
                t_geom.append(geom)
    except RuntimeError as exc:
        raise InputError(
            f"{path}: cannot read the OSM file ({exc}); expected an .osm.pbf, .osm or .osm.bz2 extract"
        ) from None
    # building ways without an area: cut at the extract's edge (nodes missing), or invalid rings
    repaired: list[object] = []
    for wid, (rec, coords, complete) in pending.items():
        if wid in assembled:
            continue
        geom = _polygon(coords) if partial_ways else None
        if geom is None:
            dropped["invalid building ways" if complete else "incomplete building ways"] += 1
            continue
        b_rec.append(rec)
        repaired.append(geom)
    if buildings:
        if tagged["building nodes"]:
            dropped["building nodes"] = tagged["building nodes"]
        built = sum(1 for r in b_rec if r["osm_type"] == "relation")
        relations = tagged["building relations"] + tagged["part relations"]
        if relations > built:
            dropped["building relations not assembled"] = relations - built
    b_geoms = [*shapely.from_wkb(b_wkb), *repaired] if b_wkb else repaired
    bld = _frame(b_rec, b_geoms, BUILDING_COLUMNS)
    obs = _frame(o_rec, o_geom, [*obstacle_columns, "osm_type", "osm_id"])
    tel = _frame(t_rec, t_geom, [*TELECOM_TAGS, "osm_type", "osm_id"])
    bld.attrs["tagged"] = dict(tagged)
    bld.attrs["dropped"] = {k: v for k, v in dropped.items() if v}
    if partial_ways and repaired:
        bld.attrs["repaired"] = len(repaired)
    return bld, obs, tel


def read_osm(
    path: Path,
    bbox: Bbox | None = None,
    *,
    buildings: bool = True,
    obstacles: bool = True,
    telecom: bool = True,
    obstacle_kinds: Mapping[str, float] | None = None,
    partial_ways: bool = False,
) -> OsmFeatures:
    """Buildings, non-building obstacle features and telecom-site features of an OSM file, in one pass.

    Raw tables: tags as read, no heights or buffers (the ingest stage adds them:
    :func:`bvlos.ingest.obstacles.obstacles_from_features`, :func:`bvlos.ingest.towers.cells_from_osm`).

    Parameters
    ----------
    path
        ``.osm.pbf``, ``.osm``, ``.osm.bz2`` or ``.osm.gz``.
    bbox
        ``(west, south, east, north)``, WGS 84: keep only what intersects it.
    buildings, obstacles, telecom
        which tables to read (the others come back empty).
    obstacle_kinds
        the ``key=value`` obstacle kinds to read (the keys of a mapping of default heights);
        :data:`bvlos.osmtags.OBSTACLE_HEIGHTS` when None.
    partial_ways
        build buildings whose way the extract cut from the nodes it has, instead of dropping them.

    Returns
    -------
    OsmFeatures
        ``buildings`` as :func:`read_osm_buildings`; ``obstacles``: one row per object of an
        obstacle kind, its tags (:data:`OBSTACLE_TAGS` and the kinds' keys), ``osm_type``, ``osm_id``
        and its point, line or polygon geometry; ``telecom``: one row per telecom site
        (:data:`bvlos.osmtags.TELECOM_TAGS`, ``osm_type``, ``osm_id``, geometry). EPSG:4326.
    """
    kinds = (OBSTACLE_HEIGHTS if obstacle_kinds is None else obstacle_kinds) if obstacles else None
    bld, raw_obs, raw_tel = _scan(path, buildings=buildings, kinds=kinds, telecom=telecom, partial_ways=partial_ways)
    attrs = dict(bld.attrs)
    bld = _clip(bld, bbox) if buildings else empty_buildings()
    if buildings:
        bld.attrs.update(attrs)
        dropped = ", ".join(f"{n:,} {why}" for why, n in bld.attrs.get("dropped", {}).items())
        log.info(
            "%s: %s building areas read%s", path.name, f"{len(bld):,}", f" (left out: {dropped})" if dropped else ""
        )
    tel = _clip(raw_tel, bbox)
    if telecom:
        log.info("%s: %s telecom sites", path.name, f"{len(tel):,}")
    return OsmFeatures(buildings=bld, obstacles=_clip(raw_obs, bbox), telecom=tel)


def read_osm_buildings(path: Path, bbox: Bbox | None = None, *, partial_ways: bool = False) -> gpd.GeoDataFrame:
    """Building and building-part areas (closed ways and multipolygon relations), EPSG:4326.

    Parameters
    ----------
    path
        ``.osm.pbf``, ``.osm``, ``.osm.bz2`` or ``.osm.gz``.
    bbox
        ``(west, south, east, north)``, WGS 84: keep only areas that intersect it.
    partial_ways
        build ways the extract cut at its edge from the nodes it has (see the module docstring).

    Returns
    -------
    geopandas.GeoDataFrame
        columns :data:`BUILDING_TAGS` (tag text or None), ``osm_type`` (``way``/``relation``),
        ``osm_id``; MultiPolygon geometry (holes for inner rings). ``attrs`` as the module says.
    """
    return read_osm(path, bbox, obstacles=False, telecom=False, partial_ways=partial_ways).buildings
