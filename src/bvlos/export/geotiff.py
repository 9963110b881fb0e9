"""Write layers as GeoTIFFs on the box grid, described for GIS users.

Every file has the grid's CRS and ``transform = from_origin(xmin, ymax, ℓ, ℓ)``, deflate compression,
a description and a unit on every band, and dataset tags (``layer``, ``units``, ``cell_size_m``,
``levels`` and what the values mean). Per-level rasters have one band per flight level: band z is
``level z: z·ℓ m`` with the band tags ``level``, ``altitude_m`` (z·ℓ) and ``bottom_m`` / ``top_m`` (the
cube's span ``[(z-½)ℓ, (z+½)ℓ)``).

Nodata is set only where a cube can have no value: ``sinr`` and ``rsrp`` (NaN, float32) where a cube has no usable
tower. Every other layer has a value that means something in every cell (0 m of obstacle, 0 residents, a mask's 0,
coverage 0 = no usable tower, which is a probability and not a gap), and sets none.

Large boxes (a side of more than [`COG_MIN_SIDE`][bvlos.export.geotiff.COG_MIN_SIDE] cells) are written as
Cloud-Optimised GeoTIFFs (GDAL's COG driver: 512 × 512 tiles, internal overviews halving down to one tile), so that QGIS
draws them quickly at any zoom; smaller ones as plain tiled-when-useful GeoTIFFs. Both write the
same bytes for the same arrays (no timestamp).
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

import numpy as np
import rasterio
import rasterio.shutil
from numpy.typing import NDArray
from rasterio.io import MemoryFile

from bvlos.grid import Grid

#: A raster with a side longer than this many cells is written as a Cloud-Optimised GeoTIFF with overviews.
COG_MIN_SIDE = 1024


def level_descriptions(grid: Grid) -> list[str]:
    """``level z: z·ℓ m`` for z = 1..h, the description of band z of a per-level raster."""
    return [f"level {z}: {z * grid.cell_size:g} m" for z in range(1, grid.levels + 1)]


def level_tags(grid: Grid) -> list[dict[str, str]]:
    """Band tags of a per-level raster: ``level``, ``altitude_m`` (z·ℓ), ``bottom_m`` and ``top_m`` of the cube."""
    ell = grid.cell_size
    return [
        {
            "level": str(z),
            "altitude_m": f"{z * ell:g}",
            "bottom_m": f"{(z - 0.5) * ell:g}",
            "top_m": f"{(z + 0.5) * ell:g}",
        }
        for z in range(1, grid.levels + 1)
    ]


def write_layer(
    path: Path,
    values: NDArray[np.generic],
    grid: Grid,
    *,
    nodata: float | None = None,
    descriptions: Sequence[str] | None = None,
    units: str | None = None,
    tags: Mapping[str, str] | None = None,
    band_tags: Sequence[Mapping[str, str]] | None = None,
    resampling: str = "nearest",
    cog_min_side: int = COG_MIN_SIDE,
) -> None:
    """Write a (m, n) or (bands, m, n) array as a deflate-compressed GeoTIFF with the grid's CRS and transform.

    Parameters
    ----------
    path
        the file to write.
    values
        (m, n) or (bands, m, n), any GDAL dtype; written as it is.
    grid
        the box: CRS, transform, (m, n).
    nodata
        the nodata value (NaN for the SINR and RSRP layers), or None (module docstring).
    descriptions
        one description per band (a single string for a one-band file).
    units
        the unit of every band (``"m"``, ``"residents"``, ``"1"`` for a probability...).
    tags, band_tags
        dataset tags, and one dict of tags per band.
    resampling
        how the overviews of a Cloud-Optimised GeoTIFF are computed (``"nearest"`` for masks and counts,
        ``"average"`` for continuous values).
    cog_min_side
        write a Cloud-Optimised GeoTIFF when the width or the height exceeds this many cells.

    Raises
    ------
    ValueError
        the array is not of the grid's shape, or ``descriptions`` / ``band_tags`` do not have one entry per band.
    """
    arr = values[None] if values.ndim == 2 else values
    if arr.ndim != 3 or arr.shape[1:] != grid.shape:
        raise ValueError(f"layer shape {arr.shape[1:]} is not the grid's {grid.shape}")
    count = arr.shape[0]
    for name, given in (("descriptions", descriptions), ("band_tags", band_tags)):
        if given is not None and len(given) != count:
            raise ValueError(f"{name} has {len(given)} entries for {count} band(s)")
    profile = {
        "width": grid.width,
        "height": grid.height,
        "count": count,
        "dtype": arr.dtype.name,
        "crs": grid.crs.to_wkt(),
        "transform": grid.transform,
        "compress": "deflate",
        "nodata": nodata,
    }

    def write_into(dst: Any) -> None:  # the array, then its descriptions, units and tags
        dst.write(arr)
        for i, text in enumerate(descriptions or [], start=1):
            dst.set_band_description(i, text)
        if units is not None:
            dst.units = [units] * count
        if tags:
            dst.update_tags(**tags)
        for i, band in enumerate(band_tags or [], start=1):
            dst.update_tags(i, **band)

    if max(grid.width, grid.height) > cog_min_side:
        # The COG driver does its work (the overviews, the compression) when its file is closed, and rasterio holds
        # the GIL there; its CreateCopy from a dataset in memory releases it (the same bytes), so a second thread
        # writing layers lets the calling thread run (bvlos.export.outputs).
        options = {"compress": "deflate", "blocksize": 512, "overview_resampling": resampling, "bigtiff": "if_safer"}
        mem_profile = {k: v for k, v in profile.items() if k != "compress"}
        with MemoryFile() as memory, memory.open(driver="MEM", **mem_profile) as mem:
            write_into(mem)
            rasterio.shutil.copy(mem, path, driver="COG", **options)
    else:
        with rasterio.open(path, "w", driver="GTiff", **profile) as dst:
            write_into(dst)
