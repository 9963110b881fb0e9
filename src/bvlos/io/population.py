"""Read a population source: a count raster or a vector grid of count polygons.

The kind is told by the file name: vector formats ([`VECTOR_SUFFIXES`][bvlos.io.population.VECTOR_SUFFIXES]) are read
with pyogrio, everything else with rasterio.
"""

from __future__ import annotations

import re
import warnings
from pathlib import Path

import geopandas as gpd
import pandas as pd
from pyproj import CRS

from bvlos.errors import DataWarning, InputError
from bvlos.io.raster import read_raster
from bvlos.io.vector import read_vector
from bvlos.raster import Raster

VECTOR_SUFFIXES = (".gpkg", ".geojson", ".json", ".shp", ".fgb", ".gml", ".kml", ".sqlite", ".geojsonl", ".geojsons")
#: Band descriptions that name a flag or quality band rather than counts.
_FLAG_BAND = re.compile(r"flag|confidential|quality|_CI\b", re.IGNORECASE)


def is_vector_file(path: Path) -> bool:
    """Whether ``path`` names a vector file (by its suffix, case-insensitive)."""
    return Path(path).name.lower().endswith(VECTOR_SUFFIXES)


def read_population(
    path: Path,
    *,
    band: int = 1,
    column: str = "population",
    bounds: tuple[float, float, float, float] | None = None,
    bounds_crs: CRS | str | None = None,
) -> Raster | gpd.GeoDataFrame:
    """Read residents per pixel (raster) or per polygon (vector) from ``path``.

    Parameters
    ----------
    path
        A GeoTIFF (or any raster GDAL reads) of residents per pixel, in any CRS; or a vector
        file (GPKG, GeoJSON, ...) of polygons with a count column.
    band
        Raster band holding the counts, 1-based (default 1: Eurostat's band 2 is a
        confidentiality flag). A band whose description names a flag gives a
        [`DataWarning`][bvlos.errors.DataWarning].
    column
        Count column of a vector file.
    bounds, bounds_crs
        Rasters only: read just the window over these bounds (see
        [`bvlos.io.raster.read_raster`][bvlos.io.raster.read_raster]).

    Returns
    -------
    Raster or GeoDataFrame
        The band (float64 values, transform, CRS, nodata), or the polygons with ``column``.

    Raises
    ------
    InputError
        The file cannot be read, has no CRS, lacks the band, or lacks ``column`` (the message names
        the file, the column and the columns present) or holds text in it.
    """
    path = Path(path)
    if is_vector_file(path):
        gdf = read_vector(path, "population grid")
        if column not in gdf.columns:
            present = ", ".join(str(c) for c in gdf.columns if c != gdf.geometry.name)
            raise InputError(
                f"{path}: population grid has no column {column!r}; its columns are {present or '(none)'}; "
                'name the count column with [population] column = "..."'
            )
        numbers = pd.to_numeric(gdf[column], errors="coerce")
        text = gdf[column].notna() & numbers.isna()
        if text.any():
            raise InputError(
                f"{path}: population column {column!r} holds {int(text.sum()):,} values that are not numbers, "
                f"such as {gdf[column][text].iloc[0]!r}"
            )
        return gdf
    raster = read_raster(path, band, "population raster", bounds=bounds, bounds_crs=bounds_crs)
    if raster.description and _FLAG_BAND.search(raster.description):
        warnings.warn(
            f"{path}: band {band} of the population raster is described as {raster.description!r}, "
            "which looks like a flag, not residents per pixel; set [population] band to the counts band",
            DataWarning,
            stacklevel=2,
        )
    return raster
