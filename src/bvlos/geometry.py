"""Small geometry helpers in metres on WGS 84 data: circles as polygons, buffers in the local UTM zone."""

from __future__ import annotations

import math

import geopandas as gpd
import numpy as np
import shapely
from pyproj import CRS, Transformer
from shapely.geometry import Polygon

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
