"""Read digital elevation models (DEMs): GeoTIFF, SRTM ``.hgt`` and GDAL XYZ files, as raw height tables.

[`read_dem`][bvlos.io.terrain.read_dem] returns a [`Dem`][bvlos.io.terrain.Dem]: the heights as the file holds
them (metres in the file's own vertical datum, voids as NaN), with the file's transform and horizontal CRS. It
does no grid logic (no resampling to a box, no datum conversion): that belongs to the callers, which convert the
heights with [`bvlos.datums`][bvlos.datums].

Formats, told apart by the file name's suffix:

- ``.tif`` / ``.tiff``: GeoTIFF or Cloud-Optimised GeoTIFF, any CRS.
- ``.hgt`` and ``.hgt.zip``: SRTM tiles (GDAL driver ``SRTMHGT``, EPSG:4326, voids −32768); the ``.hgt`` inside
  a zip is found by name and read in place (``zip://PATH!NAME.hgt``).
- ``.xyz`` and ``.xyz.gz``: GDAL "ASCII gridded XYZ" (``x y z`` per cell centre; gzip read through
  ``/vsigzip/``). XYZ has no CRS: the caller names it (``crs``).

Notes
-----
A window (``window_lonlat``) reads only the rows and columns covering it, except for XYZ files, which GDAL scans
whole to learn their size. Memory: 8 bytes per height read (and the file's own type while reading); a window
that would not fit the memory limit (``--max-memory``, else the memory available) is refused before it is read,
and a compressed DEM (``.xyz.gz``, ``.hgt.zip``) that decompresses beyond [`bvlos.limits`][bvlos.limits]' limit is
refused as a decompression bomb.
"""

from __future__ import annotations

import zipfile
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import rasterio
from affine import Affine
from numpy.typing import NDArray
from pyproj import CRS
from pyproj.exceptions import CRSError
from rasterio.errors import RasterioIOError
from rasterio.transform import array_bounds
from rasterio.warp import transform_bounds
from rasterio.windows import Window, from_bounds

from bvlos.errors import InputError
from bvlos.limits import check_decompressed, check_read_bytes

SRTM_VOID = -32768
"""The void value of SRTM tiles (int16)."""

SUFFIXES = (".tif", ".tiff", ".hgt", ".hgt.zip", ".xyz", ".xyz.gz")
"""The DEM file suffixes [`read_dem`][bvlos.io.terrain.read_dem] reads (case-insensitive)."""


@dataclass(frozen=True)
class Dem:
    """A DEM as read: heights on the file's own pixels.

    Attributes
    ----------
    path
        The file read.
    heights
        float64, shape (rows, cols), metres in the file's own vertical datum (SRTM: EGM96; NLS Finland: N60 or
        N2000), NaN at voids and at the file's nodata. Row 0 is the top (north) row.
    transform
        Maps (col, row) of pixel **corners** to CRS coordinates, as rasterio reports it; for pixel-is-point files
        (SRTM, XYZ) too, so the height of ``heights[r, c]`` belongs to the point ``transform * (c + 0.5, r + 0.5)``.
    crs
        The horizontal CRS of ``transform``.
    resolution
        (x, y) pixel size in CRS units, both positive.
    bounds
        (left, bottom, right, top) of the pixels read, in CRS units.
    """

    path: Path
    heights: NDArray[np.float64]
    transform: Affine
    crs: CRS
    resolution: tuple[float, float]
    bounds: tuple[float, float, float, float]


def _suffix(path: Path) -> str:
    """The supported suffix ``path`` ends with; an unsupported one is an error."""
    name = path.name.lower()
    for suffix in sorted(SUFFIXES, key=len, reverse=True):
        if name.endswith(suffix):
            return suffix
    raise InputError(f"{path}: not a DEM file bvlos reads; use one of {', '.join(SUFFIXES)}")


def _gdal_path(path: Path, suffix: str) -> str:
    """The name GDAL opens ``path`` by: the ``.hgt`` inside a zip, gzip through ``/vsigzip/``."""
    if suffix == ".xyz.gz":
        check_decompressed(path, "gzipped XYZ DEM")
        return f"/vsigzip/{path}"
    if suffix != ".hgt.zip":
        return str(path)
    try:
        with zipfile.ZipFile(path) as archive:
            names = [n for n in archive.namelist() if n.lower().endswith(".hgt")]
    except (OSError, zipfile.BadZipFile) as exc:
        raise InputError(f"{path}: cannot read the zip file ({exc}); download the SRTM tile again") from None
    if len(names) != 1:
        raise InputError(f"{path}: holds {len(names)} .hgt files, not one; use a zip of a single SRTM tile")
    check_decompressed(path, "zipped SRTM tile", member=names[0])
    return f"zip://{path}!{names[0]}"


def _crs(path: Path, suffix: str, file_crs: rasterio.crs.CRS | None, crs: str | None) -> CRS:
    """The DEM's horizontal CRS: the file's, or ``crs`` where the file has none; a conflict is an error."""
    given = None
    if crs is not None:
        try:
            given = CRS.from_user_input(crs)
        except CRSError:
            raise InputError(f'{path}: crs = {crs!r} is not a CRS; use e.g. crs = "EPSG:3067"') from None
    if file_crs is None:
        if given is None:
            fix = "XYZ files hold none" if suffix.startswith(".xyz") else "the file holds none"
            raise InputError(f'{path}: the DEM has no CRS ({fix}); set crs = "EPSG:..." for it')
        return given
    # by its authority code where it has one ("EPSG:3067"), as rasterio names it: the WKT that GDAL writes for
    # EPSG:3067 names the datum EUREF-FIN, pyproj's EPSG:3067 the ETRS89 ensemble, and the two never compare equal
    own = CRS.from_user_input(file_crs.to_string())
    if given is not None and not own.equals(given, ignore_axis_order=True):
        raise InputError(
            f"{path}: crs = {crs!r} differs from the file's own CRS {own.to_string()}; leave crs out for this file"
        )
    return own


def _window(
    path: Path, src: rasterio.io.DatasetReader, crs: CRS, window_lonlat: tuple[float, float, float, float]
) -> Window | None:
    """The pixels of ``src`` covering the WGS 84 box ``window_lonlat`` plus one pixel; ``None``: read all."""
    west, south, east, north = (float(v) for v in window_lonlat)
    if not (west < east and south < north):
        raise InputError(
            f"{path}: window_lonlat = {window_lonlat} is not (west, south, east, north) with west < east "
            "and south < north"
        )
    if not src.transform.is_rectilinear:
        return None  # a rotated DEM is read whole
    bounds = transform_bounds(CRS.from_epsg(4326), crs, west, south, east, north, densify_pts=21)
    win = from_bounds(*bounds, transform=src.transform)
    col0 = max(int(np.floor(win.col_off)) - 1, 0)
    row0 = max(int(np.floor(win.row_off)) - 1, 0)
    col1 = min(int(np.ceil(win.col_off + win.width)) + 1, src.width)
    row1 = min(int(np.ceil(win.row_off + win.height)) + 1, src.height)
    if col1 <= col0 or row1 <= row0:
        left, bottom, right, top = src.bounds
        raise InputError(
            f"{path}: the DEM (bounds {left:.6g}, {bottom:.6g}, {right:.6g}, {top:.6g} in {crs.to_string()}) does "
            f"not overlap window_lonlat = {window_lonlat}; use a DEM that covers the area"
        )
    return Window(col0, row0, col1 - col0, row1 - row0)


def read_dem(
    path: Path | str, *, crs: str | None = None, window_lonlat: tuple[float, float, float, float] | None = None
) -> Dem:
    """Read the DEM at ``path``: all of it, or the window covering ``window_lonlat``.

    Parameters
    ----------
    path
        A GeoTIFF (``.tif``, ``.tiff``), an SRTM tile (``.hgt``, ``.hgt.zip``) or a GDAL XYZ file (``.xyz``,
        ``.xyz.gz``).
    crs
        The horizontal CRS (anything pyproj reads, e.g. ``"EPSG:3067"``) of a file that has none, as XYZ files;
        for a file that has one it may be given only if it is the same.
    window_lonlat
        (west, south, east, north), WGS 84 degrees: read only the pixels covering this box, with one pixel of
        margin on each side (clipped to the file). A window the DEM does not overlap at all is an error.

    Returns
    -------
    Dem
        Heights float64 (rows, cols) in metres of the file's vertical datum, NaN at voids (SRTM −32768) and at
        the file's nodata; the transform, bounds and resolution of the pixels read.

    Raises
    ------
    InputError
        A missing, unreadable or unsupported file; no CRS (XYZ without ``crs``); a ``crs`` that conflicts with
        the file's; a window outside the DEM.
    """
    path = Path(path)
    suffix = _suffix(path)
    if not path.is_file():
        raise InputError(f"{path}: DEM file does not exist; check the path")
    try:
        with rasterio.open(_gdal_path(path, suffix)) as src:
            dem_crs = _crs(path, suffix, src.crs, crs)
            window = None if window_lonlat is None else _window(path, src, dem_crs, window_lonlat)
            shape = (src.height, src.width) if window is None else (int(window.height), int(window.width))
            unit = "m" if dem_crs.is_projected else "°"
            check_read_bytes(
                path, "DEM", shape, np.dtype(src.dtypes[0]).itemsize + 10,
                f"{abs(src.res[0]):.3g} x {abs(src.res[1]):.3g} {unit}",
                "resample it to coarser pixels first (gdalwarp -tr 10 10 -r average)",
            )  # fmt: skip
            raw = src.read(1, window=window, masked=False)
            transform = src.transform if window is None else src.window_transform(window)
            nodata = src.nodata
    except RasterioIOError as exc:
        detail = " ".join(str(exc).split())
        raise InputError(f"{path}: cannot read the DEM ({detail}); check the file is a {suffix} DEM") from None
    heights = raw.astype(np.float64)
    void = np.isnan(heights)
    if nodata is not None and not np.isnan(nodata):
        void |= heights == nodata
    if suffix in (".hgt", ".hgt.zip"):
        void |= raw == SRTM_VOID
    heights[void] = np.nan
    rows, cols = heights.shape
    west, south, east, north = array_bounds(rows, cols, transform)
    return Dem(
        path=path,
        heights=heights,
        transform=transform,
        crs=dem_crs,
        resolution=(abs(float(transform.a)), abs(float(transform.e))),
        bounds=(float(west), float(south), float(east), float(north)),
    )
