"""Small geometry helpers: circles as polygons and buffers in metres on WGS 84 data (in the local UTM
zone), and shapely geometries as GeoJSON-like mappings for rasterio."""

from __future__ import annotations

import math
from collections.abc import Sequence
from typing import Any

import geopandas as gpd
import numpy as np
import shapely
from numpy.typing import NDArray
from pyproj import CRS, Transformer
from shapely.geometry import Polygon
from shapely.geometry.base import BaseGeometry

from bvlos.grid import WGS84, utm_crs

CIRCLE_SEGMENTS = 64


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


def geojson_shapes(geoms: NDArray[np.object_] | Sequence[BaseGeometry]) -> list[dict[str, Any]]:
    """GeoJSON-like mappings of shapely geometries, for `rasterio.features.rasterize`.

    Equal to ``[g.__geo_interface__ for g in geoms]`` for what rasterio reads, but polygons are
    converted in bulk (their ring coordinates as float64 (k, 2) arrays), about ten times faster:
    at city scale (10⁵–10⁶ building footprints) ``__geo_interface__`` is most of the rasterising time.
    Other geometry types use ``__geo_interface__``.
    """
    geoms = np.asarray(geoms, dtype=object)
    out: list[dict[str, Any]] = [{}] * len(geoms)
    kind = shapely.get_type_id(geoms)
    poly = np.flatnonzero(kind == shapely.GeometryType.POLYGON)
    rings, ring_of = shapely.get_rings(geoms[poly], return_index=True)
    coords, coord_of = shapely.get_coordinates(rings, return_index=True)
    ring_coords = np.split(coords, np.flatnonzero(np.diff(coord_of)) + 1) if coords.size else []
    starts = np.flatnonzero(np.diff(ring_of, prepend=-1))  # the first ring of each polygon with rings
    ends = np.append(starts[1:], ring_of.size) if starts.size else starts
    for first, end in zip(starts.tolist(), ends.tolist(), strict=True):
        out[int(poly[ring_of[first]])] = {"type": "Polygon", "coordinates": ring_coords[first:end]}
    for i in np.flatnonzero(kind != shapely.GeometryType.POLYGON).tolist() + [
        int(i) for i in poly[np.setdiff1d(np.arange(poly.size), ring_of)]
    ]:  # other types, and polygons without rings (empty)
        out[i] = geoms[i].__geo_interface__
    return out


def _unwrap(ring: NDArray[np.float64]) -> NDArray[np.float64] | None:
    """The ring (n, 2+) with its longitudes made continuous (a jump of more than 180° between neighbours is a crossing
    of the antimeridian: ∓360° from there on); None when the ring does not close again (it circles a pole)."""
    lon = ring[:, 0]
    step = np.diff(lon)
    shift = np.concatenate([[0.0], np.cumsum(np.where(step > 180, -360.0, np.where(step < -180, 360.0, 0.0)))])
    if shift[-1] != 0:
        return None
    out = ring.copy()
    out[:, 0] = lon + shift
    return out


def crosses_antimeridian(geom: BaseGeometry) -> bool:
    """Whether a WGS 84 polygon or multipolygon has a ring whose neighbouring longitudes jump by more than 180°: a
    shape across the antimeridian written in [-180, 180] whole, which every other tool reads as one around the
    globe."""
    polygons = getattr(geom, "geoms", [geom])
    for poly in polygons:
        if not isinstance(poly, Polygon) or poly.is_empty:
            continue
        for ring in (poly.exterior, *poly.interiors):
            if (np.abs(np.diff(np.asarray(ring.coords)[:, 0])) > 180).any():
                return True
    return False


def split_antimeridian(geom: BaseGeometry) -> BaseGeometry:
    """A WGS 84 polygon or multipolygon that crosses the antimeridian, cut there: a MultiPolygon whose parts each lie
    within [-180, 180] (RFC 7946 §3.1.9), the parts east of it at -180, those west at 180; any other geometry as it
    is.

    A crossing is a ring whose neighbouring longitudes jump by more than 180°
    ([`crosses_antimeridian`][bvlos.geometry.crosses_antimeridian]); each polygon is unwrapped (its longitudes made
    continuous, beyond ±180), cut by the meridian and its parts moved back by 360°. A ring that circles a pole (its
    longitudes do not close) is left as it is.
    """
    if not crosses_antimeridian(geom):
        return geom
    parts: list[Polygon] = []
    for poly in getattr(geom, "geoms", [geom]):
        exterior = _unwrap(np.asarray(poly.exterior.coords))
        if exterior is None:
            return geom
        holes = []
        for ring in poly.interiors:
            hole = _unwrap(np.asarray(ring.coords))
            if hole is None:
                return geom
            # the hole on the side of the exterior it lies in
            hole[:, 0] += 360.0 * np.round((exterior[:, 0].mean() - hole[:, 0].mean()) / 360.0)
            holes.append(hole)
        whole = shapely.make_valid(Polygon(exterior, holes))
        for offset in (-360.0, 0.0, 360.0):  # the world west of -180, the world, east of 180
            piece = shapely.clip_by_rect(whole, -180.0 - offset, -90.0, 180.0 - offset, 90.0)
            piece = shapely.transform(piece, lambda c, dx=offset: c + np.array([dx, 0.0]))
            parts.extend(p for p in getattr(piece, "geoms", [piece]) if isinstance(p, Polygon) and not p.is_empty)
    return shapely.MultiPolygon(parts)
