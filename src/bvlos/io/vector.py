"""Read vector files (GeoJSON, GPKG, FlatGeobuf, Shapefile, any format pyogrio reads) into GeoDataFrames."""

from __future__ import annotations

import math
from pathlib import Path

import geopandas as gpd
import pyogrio
import shapely
from pyproj import CRS, Transformer

from bvlos.errors import InputError

#: Suffixes of formats whose GDAL driver parses the whole file when it opens it (no spatial index to use): read whole
#: and clipped in memory, rather than parsed twice (once for the CRS, once with the bbox).
PARSED_WHOLE = frozenset({".geojson", ".json"})


def _file_crs(path: Path, what: str) -> object:
    try:
        return pyogrio.read_info(path).get("crs")
    except Exception as exc:  # pyogrio raises DataSourceError, DataLayerError, ...
        raise InputError(f"{path}: cannot read {what} ({type(exc).__name__}: {exc})") from None


def _file_bbox(
    file_crs: object, bounds: tuple[float, float, float, float], bounds_crs: CRS | str | None
) -> tuple[float, float, float, float] | None:
    """``bounds`` (in ``bounds_crs``, default the file's CRS) as a box in the file's CRS, densified so that it encloses
    the curved edges of the transformed box; None (read the whole file) when the file has no CRS (reported by the
    caller) or the box does not transform to a finite, west-to-east box (one across the antimeridian)."""
    if file_crs is None:
        return None
    b = tuple(float(v) for v in bounds)
    if bounds_crs is not None:
        src, dst = CRS.from_user_input(bounds_crs), CRS.from_user_input(file_crs)
        if src != dst:
            to_file = Transformer.from_crs(src, dst, always_xy=True)
            b = tuple(to_file.transform_bounds(b[0], b[1], b[2], b[3], densify_pts=21))
    if not all(math.isfinite(v) for v in b) or b[0] > b[2] or b[1] > b[3]:
        return None
    return (b[0], b[1], b[2], b[3])


def read_vector(
    path: Path,
    what: str,
    *,
    bounds: tuple[float, float, float, float] | None = None,
    bounds_crs: CRS | str | None = None,
) -> gpd.GeoDataFrame:
    """Read a vector file; ``what`` names the source in error messages.

    Invalid geometries are repaired with ``make_valid``; a file with no CRS is an error.

    Parameters
    ----------
    path, what
        the file, and what it holds (``"buildings"``) for the messages.
    bounds, bounds_crs
        read only the features that intersect ``(xmin, ymin, xmax, ymax)`` in ``bounds_crs`` (default the file's CRS):
        the box is transformed into the file's CRS (its envelope, edges densified) and given to pyogrio as ``bbox``,
        so a file indexed spatially (GeoPackage, FlatGeobuf, a Shapefile with its ``.qix``) is read only there; a
        feature whose geometry, in the file's CRS, intersects that envelope is kept (its envelope, when GDAL is built
        without GEOS), so nothing within ``bounds`` is lost. A GeoJSON file (parsed whole by GDAL whatever is asked,
        [`PARSED_WHOLE`][bvlos.io.vector.PARSED_WHOLE]) is read whole and its features that intersect the envelope
        kept, repaired first. None: every feature.
    """
    in_memory = bounds is not None and path.suffix.lower() in PARSED_WHOLE
    bbox = None
    if bounds is not None and not in_memory:
        bbox = _file_bbox(_file_crs(path, what), bounds, bounds_crs)
    try:
        gdf = gpd.read_file(path, engine="pyogrio", bbox=bbox)
    except Exception as exc:  # pyogrio raises DataSourceError, DataLayerError, ...
        raise InputError(f"{path}: cannot read {what} ({type(exc).__name__}: {exc})") from None
    if gdf.crs is None:
        raise InputError(f"{path}: {what} has no CRS; set one (e.g. ogr2ogr -a_srs EPSG:4326)")
    if len(gdf):
        geoms = gdf.geometry.to_numpy()
        bad = ~shapely.is_valid(geoms) & ~shapely.is_missing(geoms)
        if bad.any():
            gdf.loc[bad, gdf.geometry.name] = shapely.make_valid(geoms[bad])
    if in_memory and bounds is not None and len(gdf):
        envelope = _file_bbox(gdf.crs, bounds, bounds_crs)
        if envelope is not None:
            gdf = gdf[gdf.intersects(shapely.box(*envelope))].reset_index(drop=True)
    return gdf
