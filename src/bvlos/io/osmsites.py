"""Read the OSM features that bear on take-off and landing sites, near the sites only.

One pass over the file (pyosmium, with libosmium's multipolygon assembler) keeps the ways and areas that carry
one of the rules' tag keys ([`bvlos.config.tola`][bvlos.config.tola]) and touch one of the given windows: a
railway, a road, water, a footprint; nodes are left out. Ways come out as lines (the distance to a track or a
road is to its line), areas (closed ways of an area kind, multipolygon relations) as polygons; a closed way of an
area kind comes out as both, and its polygon is the nearer. Features that do not reach any window are never
turned into geometries, so what a check costs beyond the pass is what its windows hold.
"""

from __future__ import annotations

import logging
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import geopandas as gpd
import osmium
import pandas as pd
import shapely

from bvlos.grid import WGS84
from bvlos.io.osm import feed, objects

log = logging.getLogger(__name__)

#: Tags kept with every feature besides the rules' keys: what says a feature is underground or floating.
SITE_EXTRA_TAGS = ("tunnel", "location", "layer", "min_height", "name")
#: Columns of the table, before its geometry.
SITE_COLUMNS = ["osm_type", "osm_id", "tags"]

Bbox = tuple[float, float, float, float]


def _touches(bounds: Bbox, windows: Sequence[Bbox]) -> bool:
    w, s, e, n = bounds
    return any(w <= b[2] and e >= b[0] and s <= b[3] and n >= b[1] for b in windows)


class _SiteScan:
    def __init__(self, keys: Sequence[str], windows: Sequence[Bbox]) -> None:
        self.keys, self.windows = tuple(keys), list(windows)
        self.kept = (*self.keys, *SITE_EXTRA_TAGS)
        self.records: list[dict[str, object]] = []
        self.geoms: list[object] = []
        self.factory = osmium.geom.WKBFactory()

    def _record(self, osm_type: str, osm_id: int, tags: osmium.osm.TagList, geom: object) -> None:
        self.records.append(
            {"osm_type": osm_type, "osm_id": osm_id, "tags": {k: tags.get(k) for k in self.kept if k in tags}}
        )
        self.geoms.append(geom)

    def add(self, obj: Any) -> None:
        if isinstance(obj, osmium.osm.Area):
            try:
                geom = shapely.from_wkb(self.factory.create_multipolygon(obj))
            except RuntimeError:
                return
            if _touches(tuple(geom.bounds), self.windows):
                self._record("way" if obj.from_way() else "relation", obj.orig_id(), obj.tags, geom)
        elif isinstance(obj, osmium.osm.Way):
            coords = [(n.lon, n.lat) for n in obj.nodes if n.location.valid()]
            if len(coords) < 2:
                return
            xs, ys = zip(*coords, strict=True)
            if _touches((min(xs), min(ys), max(xs), max(ys)), self.windows):
                self._record("way", obj.id, obj.tags, shapely.LineString(coords))


def read_osm_site_features(path: Path, windows: Sequence[Bbox], keys: Sequence[str]) -> gpd.GeoDataFrame:
    """Ways and areas of ``path`` that carry one of ``keys`` and touch one of ``windows``.

    Parameters
    ----------
    path
        ``.osm.pbf``, ``.osm``, ``.osm.bz2`` or ``.osm.gz``.
    windows
        ``(west, south, east, north)`` boxes, WGS 84: a feature is kept when its bounding box meets one.
    keys
        the OSM tag keys of the rules.

    Returns
    -------
    geopandas.GeoDataFrame
        ``osm_type`` (``way`` / ``relation``), ``osm_id``, ``tags`` (a dict of the ``keys`` and
        [`SITE_EXTRA_TAGS`][bvlos.io.osmsites.SITE_EXTRA_TAGS] the feature has), LineString (ways) or
        MultiPolygon (areas) geometry, EPSG:4326.
    """
    scan = _SiteScan(keys, windows)
    if keys and windows:
        processor = objects(path, keys, areas=True, only=osmium.filter.EntityFilter(osmium.osm.WAY | osmium.osm.AREA))
        feed(processor, scan, path)
    frame = pd.DataFrame.from_records(scan.records, columns=SITE_COLUMNS)
    log.info("%s: %s features near %d take-off / landing site(s)", path.name, f"{len(frame):,}", len(windows))
    return gpd.GeoDataFrame(frame, geometry=scan.geoms if scan.geoms else [], crs=WGS84)
