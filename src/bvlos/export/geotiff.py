"""Write layers as GeoTIFFs on the box grid."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import rasterio
from numpy.typing import NDArray

from bvlos.grid import Grid


def write_layer(
    path: Path,
    values: NDArray[np.generic],
    grid: Grid,
    *,
    nodata: float | None = None,
    descriptions: list[str] | None = None,
    units: str | None = None,
) -> None:
    """Write a (m, n) or (bands, m, n) array as a deflate-compressed GeoTIFF with the grid's CRS and transform;
    ``descriptions`` name the bands, ``units`` is every band's unit."""
    arr = values[None] if values.ndim == 2 else values
    if arr.shape[1:] != grid.shape:
        raise ValueError(f"layer shape {arr.shape[1:]} is not the grid's {grid.shape}")
    profile = {
        "driver": "GTiff",
        "width": grid.width,
        "height": grid.height,
        "count": arr.shape[0],
        "dtype": arr.dtype.name,
        "crs": grid.crs.to_wkt(),
        "transform": grid.transform,
        "compress": "deflate",
        "nodata": nodata,
    }
    with rasterio.open(path, "w", **profile) as dst:
        dst.write(arr)
        for i, text in enumerate(descriptions or [], start=1):
            dst.set_band_description(i, text)
        if units is not None:
            for i in range(1, arr.shape[0] + 1):
                dst.set_band_unit(i, units)
