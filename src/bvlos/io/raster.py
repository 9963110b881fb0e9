"""Read rasters (population counts) with rasterio."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import rasterio
from pyproj import CRS
from rasterio.errors import RasterioIOError
from rasterio.warp import transform_bounds
from rasterio.windows import Window, from_bounds

from bvlos.errors import InputError
from bvlos.limits import check_read_bytes
from bvlos.raster import Raster


def _window(
    src: rasterio.io.DatasetReader, bounds: tuple[float, float, float, float], bounds_crs: CRS | str | None
) -> Window | None:
    """The window of ``src`` covering ``bounds`` (in ``bounds_crs``, default the raster's) plus one pixel."""
    if not src.transform.is_rectilinear:
        return None  # rotated rasters are read whole
    b = tuple(float(v) for v in bounds)
    if bounds_crs is not None and CRS.from_user_input(bounds_crs) != CRS.from_user_input(src.crs):
        b = transform_bounds(CRS.from_user_input(bounds_crs), src.crs, *b, densify_pts=21)
    win = from_bounds(*b, transform=src.transform)
    col0, row0 = int(np.floor(win.col_off)) - 1, int(np.floor(win.row_off)) - 1
    col1 = int(np.ceil(win.col_off + win.width)) + 1
    row1 = int(np.ceil(win.row_off + win.height)) + 1
    col0, row0 = max(col0, 0), max(row0, 0)
    col1, row1 = min(col1, src.width), min(row1, src.height)
    return Window(col0, row0, max(col1 - col0, 0), max(row1 - row0, 0))


def _pixel(src: rasterio.io.DatasetReader) -> str:
    """The pixel size of ``src`` for a message: ``0.02 x 0.02 m``."""
    unit = "m" if src.crs is not None and src.crs.is_projected else "°"
    return f"{abs(src.res[0]):.3g} x {abs(src.res[1]):.3g} {unit}"


def read_raster(
    path: Path,
    band: int = 1,
    what: str = "raster",
    *,
    bounds: tuple[float, float, float, float] | None = None,
    bounds_crs: CRS | str | None = None,
) -> Raster:
    """Read band ``band`` of the raster at ``path``; a raster with no CRS is an error.

    Parameters
    ----------
    path
        Any raster GDAL reads (GeoTIFF, VRT, ...).
    band
        1-based band number (Eurostat's census grid: 1 = persons, 2 = confidentiality flag).
    what
        Names the raster in error messages.
    bounds, bounds_crs
        Read only the window covering ``(xmin, ymin, xmax, ymax)`` in ``bounds_crs`` (default the
        raster's CRS), with one pixel of margin: a continent-wide WorldPop or GHS-POP file then
        costs only the box. A window outside the raster gives a (0, 0) array.

    Raises
    ------
    InputError
        no CRS, no such band, an unreadable file, or a window whose pixels would not fit the memory limit
        ([`bvlos.limits.check_read_bytes`][bvlos.limits.check_read_bytes]: ``--max-memory`` or the memory available),
        refused before it is read.

    Returns
    -------
    Raster
        ``values`` float64 (rows, cols) as stored (nodata not replaced), the window's transform.
    """
    try:
        with rasterio.open(path) as src:
            if src.crs is None:
                raise InputError(f"{path}: {what} has no CRS; assign one (gdal_edit.py -a_srs EPSG:...)")
            if not 1 <= band <= src.count:
                raise InputError(f"{path}: {what} has {src.count} band(s), band {band} does not exist")
            description = src.descriptions[band - 1]
            crs = CRS.from_user_input(src.crs)
            window = _window(src, bounds, bounds_crs) if bounds is not None else None
            shape = (src.height, src.width) if window is None else (int(window.height), int(window.width))
            check_read_bytes(
                path, what, shape, np.dtype(src.dtypes[band - 1]).itemsize + 8, _pixel(src),
                "resample it to coarser pixels first (gdalwarp -tr 100 100 -r sum keeps the counts)",
            )  # fmt: skip
            if window is None:
                values, transform = src.read(band), src.transform
            elif window.width == 0 or window.height == 0:
                values, transform = np.zeros((0, 0)), src.transform
            else:
                values, transform = src.read(band, window=window), src.window_transform(window)
            return Raster(values.astype(np.float64), transform, crs, src.nodata, description, band)
    except RasterioIOError as exc:
        raise InputError(f"{path}: cannot read {what} ({exc})") from None
