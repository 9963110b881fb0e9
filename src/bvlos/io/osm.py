"""Read OSM extracts (``.osm.pbf``, ``.osm`` XML, ``.osm.bz2``/``.gz``) with pyosmium.

Three raw tables come out of one pass over the file ([`read_osm`][bvlos.io.osm.read_osm]; buildings alone from
[`read_osm_buildings`][bvlos.io.osm.read_osm_buildings]):

buildings
    areas tagged ``building`` or ``building:part``: closed ways and multipolygon relations,
    assembled by libosmium (inner rings are holes). A building must never vanish because the
    extract cut it, so by default (``partial_ways=True``, the conservative reading) what the file
    has is kept: a way whose nodes the extract cut at its edge (or whose ring self-intersects) is
    closed from the nodes present (repaired with ``make_valid``), and a multipolygon relation
    libosmium cannot assemble (members missing) is assembled from the member ways present, each
    open outer or inner line closed on itself. A building mapped as a single node (``building=yes``,
    ``kiosk``, ...) becomes a square of [`BUILDING_NODE_SIZE_M`][bvlos.io.osm.BUILDING_NODE_SIZE_M] metres centred on
    it; nodes whose value is not a building ([`NOT_BUILDING_VALUES`][bvlos.io.osm.NOT_BUILDING_VALUES]: ``entrance`` and
    ``door`` nodes mark the doors of buildings mapped as areas, which is what most building nodes in Helsinki are;
    ``no``, ``demolished``, ...) are left out and counted. The column ``footprint`` says where each
    footprint came from ([`FOOTPRINTS`][bvlos.io.osm.FOOTPRINTS]). ``partial_ways=False`` drops cut ways and relations
    and building nodes instead (counted).
obstacles
    non-building obstacles (towers, masts, chimneys, power lines, ...) as tagged features; the
    ingest stage gives them heights and footprints
    ([`bvlos.ingest.obstacles.obstacles_from_features`][bvlos.ingest.obstacles.obstacles_from_features]).
telecom
    mobile-network sites as tagged features; [`bvlos.ingest.towers.cells_from_osm`][bvlos.ingest.towers.cells_from_osm]
    makes them tower source rows.

Each GeoDataFrame's ``attrs`` carries the counts of what was read and left out (also logged):
``attrs["tagged"]`` the OSM objects tagged ``building`` (``building nodes``, ``building ways``,
``building relations``) and parts (``part ways``, ``part relations``, parts that are not also
tagged ``building``); ``attrs["dropped"]`` the objects left out by reason; ``attrs["extent"]`` the
``(west, south, east, north)`` the file covers (its header's bounding box when it has one, else the
extent of the nodes read) and ``attrs["extent_from"]`` (``"header"`` or ``"nodes"``).
"""

from __future__ import annotations

import logging
import math
import warnings
from collections import Counter
from collections.abc import Iterator, Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import geopandas as gpd
import osmium
import pandas as pd
import shapely

from bvlos.errors import BuildingNodeWarning, InputError, PartialFeatureWarning
from bvlos.grid import WGS84
from bvlos.limits import check_decompressed
from bvlos.osmtags import (
    ALL_OBSTACLE_HEIGHTS,
    AREA_KINDS,
    LINE_KINDS,
    TELECOM_TAGS,
    is_telecom_site,
    kind_keys,
    kind_tags,
    match_kind,
)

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
#: Where a footprint came from (column ``footprint``): assembled by libosmium, a cut or invalid way closed from
#: the nodes present, a multipolygon assembled from the members present, a building node's default square.
FOOTPRINTS = ("area", "partial_way", "partial_relation", "node")
#: Columns of the buildings table, before its geometry.
BUILDING_COLUMNS = [*BUILDING_TAGS, "osm_type", "osm_id", "footprint"]
#: Side of the square footprint given to a building mapped as a node, metres (a kiosk, a small hut: one cell).
BUILDING_NODE_SIZE_M = 10.0
#: ``building=*`` values of nodes that are not buildings: doors of buildings mapped as areas, and buildings that
#: are gone or not built.
NOT_BUILDING_VALUES = frozenset({"entrance", "door", "no", "demolished", "razed", "destroyed", "removed", "proposed"})
#: Metres per degree of latitude (WGS 84 mean), for the small squares of building nodes.
_M_PER_DEG = 111_320.0
#: Tags read from obstacle objects, besides the keys of their kinds.
OBSTACLE_TAGS = (
    "height", "min_height", "diameter", "rotor:diameter", "diameter_crown", "location", "layer", "tunnel", "name",
    "building", "building:part",
)  # fmt: skip

#: Most vertices of an invalid ring (a cut way closed from its nodes, a self-intersecting way) repaired with
#: ``make_valid``, whose time grows as the square of the vertices for a ring that runs over itself (a way of 12,000
#: nodes took 80 s): a longer invalid ring becomes its convex hull, which holds every part of it (a footprint
#: over-stated, never lost) in time linear in its nodes. Valid rings of any length are kept as they are.
MAX_REPAIR_VERTICES = 100

#: Most nodes of a way (OSM's own limit, that of its API): a file with a longer way is refused.
MAX_WAY_NODES = 2_000

Bbox = tuple[float, float, float, float]


@dataclass(frozen=True)
class OsmFeatures:
    """What one pass over an OSM file gives; tables not asked for are empty."""

    buildings: gpd.GeoDataFrame
    obstacles: gpd.GeoDataFrame
    telecom: pd.DataFrame


def empty_buildings() -> gpd.GeoDataFrame:
    """A buildings table with no rows (the columns of [`read_osm_buildings`][bvlos.io.osm.read_osm_buildings])."""
    return gpd.GeoDataFrame(pd.DataFrame(columns=BUILDING_COLUMNS, dtype=object), geometry=[], crs=WGS84)


def _tags(tags: osmium.osm.TagList, keys: tuple[str, ...]) -> dict[str, object]:
    return {k: tags.get(k) for k in keys}


def _polygon(coords: list[tuple[float, float]]) -> shapely.Geometry | None:
    """A valid (multi)polygon from a ring of coordinates, or None: the ring itself when valid, else repaired with
    ``make_valid``; an invalid ring of more than [`MAX_REPAIR_VERTICES`][bvlos.io.osm.MAX_REPAIR_VERTICES] vertices
    becomes its convex hull (see there)."""
    if len(set(coords)) < 3:
        return None
    ring = coords if coords[0] == coords[-1] else [*coords, coords[0]]
    polygon = shapely.Polygon(ring)
    if shapely.is_valid(polygon):
        geom = polygon
    elif len(ring) > MAX_REPAIR_VERTICES:
        geom = shapely.convex_hull(polygon)
    else:
        geom = shapely.make_valid(polygon)
    polys = shapely.get_parts(geom)
    polys = polys[shapely.get_type_id(polys) == 3]  # the polygons of a repaired ring
    return shapely.multipolygons(polys) if len(polys) else None


def node_square(lon: float, lat: float, size_m: float = BUILDING_NODE_SIZE_M) -> shapely.Geometry:
    """A square of ``size_m`` metres centred on (lon, lat), as a WGS 84 MultiPolygon (the footprint of a
    building node; degrees from metres by the local scale, exact to well under 1 % for a 10 m square)."""
    half_lat = size_m / 2 / _M_PER_DEG
    half_lon = half_lat / max(math.cos(math.radians(lat)), 1e-6)
    return shapely.multipolygons([shapely.box(lon - half_lon, lat - half_lat, lon + half_lon, lat + half_lat)])


def _thin_footprint(coords: list[tuple[float, float]], size_m: float = BUILDING_NODE_SIZE_M) -> shapely.Geometry | None:
    """What is left of a cut way with fewer than 3 distinct nodes: its node(s) or wall segment grown by
    ``size_m / 2`` metres (square ends), as a WGS 84 MultiPolygon; None without a node."""
    pts = list(dict.fromkeys(coords))
    if not pts:
        return None
    if len(pts) == 1:
        return node_square(*pts[0], size_m)
    lat0 = sum(p[1] for p in pts) / len(pts)
    kx = _M_PER_DEG * max(math.cos(math.radians(lat0)), 1e-6)
    line = shapely.LineString([(x * kx, y * _M_PER_DEG) for x, y in pts])
    grown = shapely.buffer(line, size_m / 2, cap_style="square", join_style="mitre")
    ring = [(x / kx, y / _M_PER_DEG) for x, y in grown.exterior.coords]
    return shapely.multipolygons([shapely.Polygon(ring)])


def _rings(lines: list[list[tuple[float, float]]]) -> shapely.Geometry | None:
    """The area enclosed by member ways: lines merged end to end, each merged line closed on itself."""
    parts = [shapely.LineString(c) for c in lines if len(c) >= 2]
    if not parts:
        return None
    merged = shapely.line_merge(shapely.multilinestrings(parts))
    polys = [_polygon(list(line.coords)) for line in shapely.get_parts(merged)]
    polys = [p for p in polys if p is not None]
    return shapely.union_all(polys) if polys else None


def _partial_relations(
    path: Path, members: dict[int, tuple[dict[str, object], list[tuple[int, str]]]]
) -> list[tuple[dict[str, object], shapely.Geometry]]:
    """Multipolygons libosmium could not assemble, from the member ways the extract has (a second pass)."""
    way_ids = {ref for _, refs in members.values() for ref, _ in refs}
    coords: dict[int, list[tuple[float, float]]] = {}
    if way_ids:
        processor = (
            osmium.FileProcessor(str(path))
            .with_locations()
            .with_filter(osmium.filter.EntityFilter(osmium.osm.WAY))
            .with_filter(osmium.filter.IdFilter(way_ids))
        )
        for way in processor:
            if isinstance(way, osmium.osm.Way):
                coords[way.id] = [(n.lon, n.lat) for n in way.nodes if n.location.valid()]
    out = []
    for rec, refs in members.values():
        outer = _rings([coords[r] for r, role in refs if role != "inner" and r in coords])
        if outer is None:
            continue
        inner = _rings([coords[r] for r, role in refs if role == "inner" and r in coords])
        geom = outer if inner is None else shapely.difference(outer, inner)
        polys = shapely.get_parts(geom)
        polys = polys[shapely.get_type_id(polys) == 3]
        if len(polys):
            out.append((rec, shapely.multipolygons(polys)))
    return out


def _extent(path: Path, seen: list[float]) -> tuple[tuple[float, float, float, float] | None, str]:
    """The file's bounding box from its header, else the extent of the nodes read ``[w, s, e, n]``."""
    try:
        reader = osmium.io.Reader(str(path), osmium.osm.NOTHING)
        try:
            box = reader.header().box()
        finally:
            reader.close()
        if box.valid():
            bl, tr = box.bottom_left, box.top_right
            return (bl.lon, bl.lat, tr.lon, tr.lat), "header"
    except RuntimeError:
        pass
    if math.isfinite(seen[0]):
        return (seen[0], seen[1], seen[2], seen[3]), "nodes"
    return None, "nodes"


def _frame(records: list[dict[str, object]], geoms: list[object], columns: list[str]) -> gpd.GeoDataFrame:
    frame = pd.DataFrame.from_records(records, columns=columns)
    return gpd.GeoDataFrame(frame, geometry=geoms if geoms else [], crs=WGS84)


def _envelope(coords: list[tuple[float, float]]) -> tuple[float, float, float, float]:
    """(west, south, east, north) of coordinates (at least one)."""
    xs, ys = zip(*coords, strict=True)
    return min(xs), min(ys), max(xs), max(ys)


def _outside(bbox: Bbox, west: float, south: float, east: float, north: float) -> bool:
    """Whether an envelope lies wholly outside ``bbox`` (so nothing within it intersects the bbox)."""
    return east < bbox[0] or west > bbox[2] or north < bbox[1] or south > bbox[3]


def _clip(gdf: gpd.GeoDataFrame, bbox: Bbox | None) -> gpd.GeoDataFrame:
    if bbox is not None and len(gdf):
        gdf = gdf[gdf.intersects(shapely.box(*bbox))]
    return gdf.reset_index(drop=True)


class _Scan:
    """The tables of one pass over an OSM file, filled object by object: one handler per kind of object (areas,
    relations, nodes, ways), then `tables` assembles what is left (cut ways, partial multipolygons)."""

    def __init__(
        self,
        *,
        buildings: bool,
        kinds: Mapping[str, float] | None,
        telecom: bool,
        partial_ways: bool,
        bbox: Bbox | None = None,
    ) -> None:
        self.buildings, self.kinds, self.telecom, self.partial_ways = buildings, kinds, telecom, partial_ways
        self.bbox = bbox  # nodes and ways wholly outside it are not tested for obstacle kinds or telecom sites
        self.obstacle_columns = list(dict.fromkeys([*kind_keys(kinds or {}), *OBSTACLE_TAGS]))
        self.b_rec: list[dict[str, object]] = []
        self.b_wkb: list[str] = []  # hex WKB
        self.o_rec: list[dict[str, object]] = []
        self.o_geom: list[object] = []
        self.t_rec: list[dict[str, object]] = []
        self.t_geom: list[object] = []
        self.pending: dict[int, tuple[dict[str, object], list[tuple[float, float]], bool]] = {}  # ways awaiting an area
        self.assembled: set[int] = set()
        self.assembled_rel: set[int] = set()
        self.relations: dict[int, tuple[dict[str, object], list[tuple[int, str]]]] = {}  # multipolygons: way members
        self.nodes: list[tuple[dict[str, object], shapely.Geometry]] = []
        self.seen = [math.inf, math.inf, -math.inf, -math.inf]  # extent of the located nodes read
        self.tagged: Counter[str] = Counter()
        self.dropped: Counter[str] = Counter()
        self.factory = osmium.geom.WKBFactory()

    def keys(self) -> list[str]:
        """The tag keys an object must carry to be read at all (the file filter)."""
        keys: set[str] = set()
        if self.buildings:
            keys |= {"building", "building:part"}
        if self.kinds is not None:
            keys |= {kind_tags(k)[0][0] for k in self.kinds}  # a kind of several tags needs its first
        if self.telecom:
            keys |= {"telecom", "communication:mobile_phone", "man_made"}
        return sorted(keys)

    def add(self, obj: osmium.osm.OSMObject[Any] | osmium.osm.Changeset) -> None:
        """Read one object of the file (a changeset is ignored)."""
        tags = obj.tags
        is_building = self.buildings and ("building" in tags or "building:part" in tags)
        if isinstance(obj, osmium.osm.Area):
            self._area(obj, is_building)
            return
        if isinstance(obj, osmium.osm.Relation):
            if is_building:
                self._building_relation(obj)
            return
        if isinstance(obj, osmium.osm.Node):
            self._node(obj, is_building)
            loc = obj.location
            if self.bbox is not None and loc.valid() and _outside(self.bbox, loc.lon, loc.lat, loc.lon, loc.lat):
                return
            kind, site = self._kind_and_site(tags)
            if kind or site:
                self._feature(obj, "node", shapely.Point(loc.lon, loc.lat), kind, site)
        elif isinstance(obj, osmium.osm.Way):
            coords, closed = self._way(obj, is_building)
            if self.bbox is not None and (not coords or _outside(self.bbox, *_envelope(coords))):
                return  # no geometry, or none that reaches the bbox
            kind, site = self._kind_and_site(tags)
            if kind or site:
                self._feature(obj, "way", _way_geometry(coords, closed, kind, len(obj.nodes)), kind, site)

    def _kind_and_site(self, tags: osmium.osm.TagList) -> tuple[str | None, bool]:
        """The obstacle kind of an object's tags (or None) and whether it is a telecom site; the tags are copied into
        a dict once, so that testing every kind costs a dictionary lookup per key rather than a call into osmium."""
        get = {t.k: t.v for t in tags}.get
        kind = match_kind(get, self.kinds) if self.kinds is not None else None
        return kind, bool(self.telecom and is_telecom_site(get))

    def _area(self, obj: osmium.osm.Area, is_building: bool) -> None:
        """An area libosmium assembled: a building footprint, or an obstacle multipolygon relation."""
        tags = obj.tags
        if is_building:
            try:
                wkb = self.factory.create_multipolygon(obj)
            except RuntimeError:
                return
            rec = _tags(tags, BUILDING_TAGS)
            rec["osm_type"] = "way" if obj.from_way() else "relation"
            rec["osm_id"] = obj.orig_id()
            rec["footprint"] = "area"
            (self.assembled if obj.from_way() else self.assembled_rel).add(obj.orig_id())
            self.b_rec.append(rec)
            self.b_wkb.append(wkb)
        elif self.kinds is not None and not obj.from_way() and match_kind(tags.get, self.kinds):
            try:
                wkb = self.factory.create_multipolygon(obj)
            except RuntimeError:
                self.dropped["obstacle relations not assembled"] += 1
                return
            rec = _tags(tags, tuple(self.obstacle_columns))
            rec["osm_type"], rec["osm_id"] = "relation", obj.orig_id()
            self.o_rec.append(rec)
            self.o_geom.append(shapely.from_wkb(wkb))

    def _building_relation(self, obj: osmium.osm.Relation) -> None:
        """A building relation, counted; a multipolygon's way members kept in case libosmium cannot assemble it."""
        tags = obj.tags
        self.tagged[("building" if "building" in tags else "part") + " relations"] += 1
        if tags.get("type") in ("multipolygon", "boundary"):
            rec = _tags(tags, BUILDING_TAGS)
            rec["osm_type"], rec["osm_id"], rec["footprint"] = "relation", obj.id, "partial_relation"
            refs = [(m.ref, m.role) for m in obj.members if m.type == "w"]
            self.relations[obj.id] = (rec, refs)

    def _node(self, obj: osmium.osm.Node, is_building: bool) -> None:
        """A node: the extent read, and a building node's square (or the reason it is left out)."""
        if obj.location.valid():
            lon, lat = obj.location.lon, obj.location.lat
            seen = self.seen
            seen[:] = [min(seen[0], lon), min(seen[1], lat), max(seen[2], lon), max(seen[3], lat)]
        if not is_building:
            return
        tags = obj.tags
        self.tagged["building nodes" if "building" in tags else "part nodes"] += 1
        value = str(tags.get("building", "")).strip().lower()
        if "building" not in tags:
            self.dropped["building:part nodes"] += 1
        elif value in NOT_BUILDING_VALUES:
            self.dropped[f"building={value} nodes (not buildings)"] += 1
        elif not obj.location.valid():
            self.dropped["building nodes without a location"] += 1
        elif self.partial_ways:
            rec = _tags(tags, BUILDING_TAGS)
            rec["osm_type"], rec["osm_id"], rec["footprint"] = "node", obj.id, "node"
            self.nodes.append((rec, node_square(obj.location.lon, obj.location.lat)))
        else:
            self.dropped["building nodes"] += 1

    def _way(self, obj: osmium.osm.Way, is_building: bool) -> tuple[list[tuple[float, float]], bool]:
        """A way: the extent read, a closed building way kept until its area comes (or not); its located
        coordinates and whether it is closed."""
        coords = [(n.lon, n.lat) for n in obj.nodes if n.location.valid()]
        if coords:
            xs, ys = zip(*coords, strict=True)
            seen = self.seen
            seen[:] = [min(seen[0], *xs), min(seen[1], *ys), max(seen[2], *xs), max(seen[3], *ys)]
        closed = len(obj.nodes) > 3 and obj.nodes[0].ref == obj.nodes[-1].ref
        if is_building:
            tags = obj.tags
            self.tagged[("building" if "building" in tags else "part") + " ways"] += 1
            if not closed:
                self.dropped["open building ways"] += 1
            else:
                rec = _tags(tags, BUILDING_TAGS)
                rec["osm_type"], rec["osm_id"], rec["footprint"] = "way", obj.id, "partial_way"
                self.pending[obj.id] = (rec, coords, len(coords) == len(obj.nodes))
        return coords, closed

    def _feature(
        self, obj: osmium.osm.OSMObject[Any], osm_type: str, geom: object, kind: str | None, site: bool
    ) -> None:
        """A node or way of an obstacle kind, a telecom site, or both."""
        if kind:
            rec = _tags(obj.tags, tuple(self.obstacle_columns))
            rec["osm_type"], rec["osm_id"] = osm_type, obj.id
            self.o_rec.append(rec)
            self.o_geom.append(geom)
        if site:
            rec = _tags(obj.tags, TELECOM_TAGS)
            rec["osm_type"], rec["osm_id"] = osm_type, obj.id
            self.t_rec.append(rec)
            self.t_geom.append(geom)

    def _repaired_ways(self) -> list[object]:
        """Footprints of the building ways without an area (cut at the extract's edge: nodes missing, or invalid
        rings), their records added to the buildings'."""
        repaired: list[object] = []
        for wid, (rec, coords, complete) in self.pending.items():
            if wid in self.assembled:
                continue
            geom = (_polygon(coords) or (None if complete else _thin_footprint(coords))) if self.partial_ways else None
            if geom is None:
                self.dropped["invalid building ways" if complete else "incomplete building ways"] += 1
                continue
            self.b_rec.append(rec)
            repaired.append(geom)
        return repaired

    def tables(self, path: Path) -> tuple[gpd.GeoDataFrame, gpd.GeoDataFrame, gpd.GeoDataFrame]:
        """The buildings (with what was left to assemble), obstacle and telecom tables, once the pass is over."""
        repaired = self._repaired_ways()
        partial = {rid: v for rid, v in self.relations.items() if rid not in self.assembled_rel}
        rebuilt = _partial_relations(path, partial) if (self.buildings and self.partial_ways and partial) else []
        if self.buildings and len(partial) > len(rebuilt):
            self.dropped["building relations not assembled"] = len(partial) - len(rebuilt)
        b_rec = self.b_rec + [r for r, _ in rebuilt] + [r for r, _ in self.nodes]
        b_geoms = [
            *(shapely.from_wkb(self.b_wkb) if self.b_wkb else []),
            *repaired,
            *(g for _, g in rebuilt),
            *(g for _, g in self.nodes),
        ]
        bld = _frame(b_rec, b_geoms, BUILDING_COLUMNS)
        obs = _frame(self.o_rec, self.o_geom, [*self.obstacle_columns, "osm_type", "osm_id"])
        tel = _frame(self.t_rec, self.t_geom, [*TELECOM_TAGS, "osm_type", "osm_id"])
        bld.attrs["tagged"] = dict(self.tagged)
        bld.attrs["dropped"] = {k: v for k, v in self.dropped.items() if v}
        if self.partial_ways and repaired:
            bld.attrs["repaired"] = len(repaired)
        bld.attrs["extent"], bld.attrs["extent_from"] = _extent(path, self.seen)
        return bld, obs, tel


def _way_geometry(
    coords: list[tuple[float, float]], closed: bool, kind: str | None, n_nodes: int
) -> shapely.Geometry | None:
    """A feature way's geometry: a polygon when closed and whole (not a line kind; an area kind cut by the extract is
    closed from the nodes present), else its line or point."""
    if closed and kind not in LINE_KINDS and (len(coords) == n_nodes or kind in AREA_KINDS):
        polygon = _polygon(coords)
        if polygon is not None or len(coords) == n_nodes:
            return polygon
    if len(coords) >= 2:
        return shapely.LineString(coords)
    if coords:
        return shapely.Point(coords[0])
    return None


def _scan(
    path: Path,
    *,
    buildings: bool,
    kinds: Mapping[str, float] | None,
    telecom: bool,
    partial_ways: bool,
    bbox: Bbox | None = None,
) -> tuple[gpd.GeoDataFrame, gpd.GeoDataFrame, gpd.GeoDataFrame]:
    """Raw tables of one pass: building areas, obstacle candidates and telecom candidates (EPSG:4326); with ``bbox``
    the obstacle and telecom candidates are only those whose nodes' envelope reaches it (the caller clips exactly)."""
    scan = _Scan(buildings=buildings, kinds=kinds, telecom=telecom, partial_ways=partial_ways, bbox=bbox)
    feed(objects(path, scan.keys(), areas=buildings or kinds is not None), scan, path)
    return scan.tables(path)


class _WayLimit:
    """A handler that refuses a way of more than [`MAX_WAY_NODES`][bvlos.io.osm.MAX_WAY_NODES] nodes."""

    def __init__(self, path: Path) -> None:
        self.path = path

    def way(self, way: osmium.osm.Way) -> None:
        if len(way.nodes) > MAX_WAY_NODES:
            raise InputError(
                f"{self.path}: way {way.id} has {len(way.nodes):,} nodes, more than the {MAX_WAY_NODES:,} an OSM way "
                "can have; the file is not an OSM extract (export it again from OSM data)"
            )


def objects(path: Path, keys: Sequence[str], *, areas: bool, only: Any = None) -> Iterator[Any]:
    """The objects of an OSM file tagged with one of ``keys``, ways with node locations, and (``areas``) the areas
    libosmium assembles from closed ways and multipolygon relations: pyosmium's ``FileProcessor(path)
    .with_areas().with_filter(KeyFilter(*keys))`` (or ``.with_locations()``), with a way of more than
    [`MAX_WAY_NODES`][bvlos.io.osm.MAX_WAY_NODES] nodes refused before the area assembler sees it (its time grows
    faster than the way's nodes). ``only``: an ``osmium.filter.EntityFilter`` applied before the key filter."""
    name = str(path)
    filters = [*([] if only is None else [only]), osmium.filter.KeyFilter(*keys)]
    locations = osmium.NodeLocationsForWays(osmium.index.create_map("flex_mem"))
    locations.ignore_errors()
    handlers: list[Any] = [locations, _WayLimit(path)]
    buffered = None
    if areas:
        manager = osmium.area.AreaManager()
        with osmium.io.Reader(name, osmium.osm.RELATION) as reader:
            osmium.apply(reader, manager.first_pass_handler())
        buffered = osmium.BufferIterator(*filters)
        handlers.append(manager.second_pass_to_buffer(buffered))
    with osmium.io.Reader(name, osmium.osm.ALL) as reader:
        for obj in osmium.OsmFileIterator(reader, *handlers, *filters):
            yield obj
            if buffered:
                yield from buffered
    if buffered:
        yield from buffered


def read_osm(
    path: Path,
    bbox: Bbox | None = None,
    *,
    buildings: bool = True,
    obstacles: bool = True,
    telecom: bool = True,
    obstacle_kinds: Mapping[str, float] | None = None,
    partial_ways: bool = True,
) -> OsmFeatures:
    """Buildings, non-building obstacle features and telecom-site features of an OSM file, in one pass.

    Raw tables: tags as read, no heights or buffers (the ingest stage adds them:
    [`bvlos.ingest.obstacles.obstacles_from_features`][bvlos.ingest.obstacles.obstacles_from_features],
    [`bvlos.ingest.towers.cells_from_osm`][bvlos.ingest.towers.cells_from_osm]).

    Parameters
    ----------
    path
        ``.osm.pbf``, ``.osm``, ``.osm.bz2`` or ``.osm.gz``.
    bbox
        ``(west, south, east, north)``, WGS 84: keep only what intersects it.
    buildings, obstacles, telecom
        which tables to read (the others come back empty).
    obstacle_kinds
        the obstacle kinds to read (the keys of a mapping of default heights);
        [`bvlos.osmtags.ALL_OBSTACLE_HEIGHTS`][bvlos.osmtags.ALL_OBSTACLE_HEIGHTS] (the paper's and the world's) when
        None.
    partial_ways
        keep what the extract has (the default, see the module docstring): cut ways closed from the nodes
        present, multipolygons assembled from the members present, building nodes as squares; False drops them.

    Returns
    -------
    OsmFeatures
        ``buildings`` as [`read_osm_buildings`][bvlos.io.osm.read_osm_buildings]; ``obstacles``: one row per object of
        an obstacle kind, its tags ([`OBSTACLE_TAGS`][bvlos.io.osm.OBSTACLE_TAGS] and the kinds' keys), ``osm_type``,
        ``osm_id`` and its point, line or polygon geometry; ``telecom``: one row per telecom site
        ([`bvlos.osmtags.TELECOM_TAGS`][bvlos.osmtags.TELECOM_TAGS], ``osm_type``, ``osm_id``, geometry). EPSG:4326.
    """
    kinds = (ALL_OBSTACLE_HEIGHTS if obstacle_kinds is None else obstacle_kinds) if obstacles else None
    bld, raw_obs, raw_tel = _scan(
        path, buildings=buildings, kinds=kinds, telecom=telecom, partial_ways=partial_ways, bbox=bbox
    )
    attrs = dict(bld.attrs)
    bld = _clip(bld, bbox) if buildings else empty_buildings()
    if buildings:
        bld.attrs.update(attrs)
        dropped = ", ".join(f"{n:,} {why}" for why, n in bld.attrs.get("dropped", {}).items())
        log.info(
            "%s: %s building areas read%s", path.name, f"{len(bld):,}", f" (left out: {dropped})" if dropped else ""
        )
        warn_partial_buildings(bld, path.name)
    tel = _clip(raw_tel, bbox)
    if telecom:
        log.info("%s: %s telecom sites", path.name, f"{len(tel):,}")
    return OsmFeatures(buildings=bld, obstacles=_clip(raw_obs, bbox), telecom=tel)


def warn_partial_buildings(buildings: gpd.GeoDataFrame, source: str) -> None:
    """One counted warning per kind of footprint kept from partial data (the ``footprint`` column)."""
    if "footprint" not in buildings or buildings.empty:
        return
    counts = buildings["footprint"].value_counts()
    ways, rels, nodes = (int(counts.get(k, 0)) for k in ("partial_way", "partial_relation", "node"))
    if ways or rels:
        warnings.warn(
            f"{source}: {ways:,} building way(s) cut by the extract's edge (or invalid) closed from the nodes present"
            f" and {rels:,} multipolygon(s) assembled from the members present; use a larger extract to have them"
            f" whole",
            PartialFeatureWarning,
            stacklevel=3,
        )
    if nodes:
        warnings.warn(
            f"{source}: {nodes:,} building(s) mapped as a node given a {BUILDING_NODE_SIZE_M:g} m square footprint",
            BuildingNodeWarning,
            stacklevel=3,
        )


def read_osm_buildings(path: Path, bbox: Bbox | None = None, *, partial_ways: bool = True) -> gpd.GeoDataFrame:
    """Building and building-part areas (closed ways and multipolygon relations), EPSG:4326.

    Parameters
    ----------
    path
        ``.osm.pbf``, ``.osm``, ``.osm.bz2`` or ``.osm.gz``.
    bbox
        ``(west, south, east, north)``, WGS 84: keep only areas that intersect it.
    partial_ways
        keep what the extract has of cut ways, multipolygons and building nodes (see the module docstring).

    Returns
    -------
    geopandas.GeoDataFrame
        columns [`BUILDING_TAGS`][bvlos.io.osm.BUILDING_TAGS] (tag text or None), ``osm_type``
        (``node``/``way``/``relation``), ``osm_id``, ``footprint`` ([`FOOTPRINTS`][bvlos.io.osm.FOOTPRINTS]);
        MultiPolygon geometry (holes for inner rings). ``attrs`` as the module says.
    """
    return read_osm(path, bbox, obstacles=False, telecom=False, partial_ways=partial_ways).buildings


def feed(processor: Any, scan: Any, path: Path) -> None:
    """Give every object of an osmium ``processor`` over ``path`` to ``scan.add``; a file osmium cannot read is an
    [`InputError`][bvlos.errors.InputError] naming it, and so is a compressed file (``.osm.gz``, ``.osm.bz2``) that
    decompresses beyond [`bvlos.limits.check_decompressed`][bvlos.limits.check_decompressed]'s limit (a decompression
    bomb), checked as a counted stream before osmium reads it."""
    check_decompressed(path, "OSM file")
    try:
        for obj in processor:
            scan.add(obj)
    except InputError:
        raise
    except (RuntimeError, ValueError) as exc:  # ValueError: osmium's "OSM tag value is too long" and kin
        raise InputError(
            f"{path}: cannot read the OSM file ({exc}); expected an .osm.pbf, .osm or .osm.bz2 extract"
        ) from None
