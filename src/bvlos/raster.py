"""One band of a raster in memory: the value type the raster readers return and the ingest stage takes."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray
from pyproj import CRS
from rasterio.transform import Affine


@dataclass(frozen=True)
class Raster:
    """One band of a raster file: values (rows, cols), transform, CRS and nodata.

    ``description`` is the band's description in the file, if any (e.g. Eurostat's
    ``"T: total population 2021 (persons per 1km cell)"``); ``band`` the band read (1-based).
    """

    values: NDArray[np.float64]
    transform: Affine
    crs: CRS
    nodata: float | None
    description: str | None = None
    band: int = 1
