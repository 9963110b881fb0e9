"""Vertical datums: geoid undulations and the conversion of heights between datums and the WGS 84 ellipsoid.

A height above a geoid (orthometric, "above mean sea level") ``H`` and the height above the WGS 84 ellipsoid
``h`` differ by the geoid undulation ``N``, the height of the geoid above the ellipsoid: ``h = H + N``. Each
datum bvlos knows is one PROJ geoid grid ([`DATUM_GRIDS`][bvlos.datums.DATUM_GRIDS]); AMSL in every bvlos output
means EGM96 heights ([`AMSL_DATUM`][bvlos.datums.AMSL_DATUM]).

``N`` is read through an explicit PROJ pipeline over the named grid (``+proj=vgridshift +grids=NAME``), never
through a CRS-to-CRS search: for a compound CRS such as ``EPSG:4326+3900`` (N2000 height) the PROJ that installs
with pyproj may register no operation and silently fall back to a "ballpark" transformation, N = 0, a height
error of 17 m in Helsinki. An explicit pipeline either finds its grid or fails to build, and a point outside the
grid gives an infinite result, which is an error here, never N = 0.

The grids are PROJ's own files (PROJ-data); they are found on PROJ's data path, to which
[`use_geoid_grids`][bvlos.datums.use_geoid_grids] adds a folder. The grids' horizontal frames (EUREF-FIN,
RGF93) are taken as WGS 84: they differ by less than a metre, where N changes by well under a millimetre.

Notes
-----
One transformer per grid and data path is built and kept for the life of the process; a conversion costs one
bilinear grid interpolation per point.
"""

from __future__ import annotations

import os
from functools import lru_cache
from pathlib import Path

import numpy as np
from numpy.typing import ArrayLike, NDArray
from pyproj import Transformer, datadir
from pyproj.exceptions import ProjError

from bvlos.errors import InputError

DATUM_GRIDS: dict[str, str | None] = {
    "egm96": "us_nga_egm96_15.tif",
    "n2000": "fi_nls_fin2005n00.tif",
    "ngf-ign69": "fr_ign_RAF20.tif",
    "ellipsoid": None,
}
"""The vertical datums by name, each with the PROJ geoid grid of its undulation (``None``: the WGS 84
ellipsoid itself, N = 0): EGM96 (world), N2000 (Finland, FIN2005N00) and NGF-IGN69 (mainland France, RAF20)."""

AMSL_DATUM = "egm96"
"""The datum of every height bvlos writes as above mean sea level (AMSL): EGM96."""


def use_geoid_grids(folder: Path | str) -> None:
    """Add ``folder`` to PROJ's data path, so the geoid grids in it are found (``pyproj.datadir.append_data_dir``).

    Adding a folder already on the path does nothing.

    Raises
    ------
    InputError
        ``folder`` does not exist or is not a folder.
    """
    path = Path(folder).expanduser()
    if not path.is_dir():
        raise InputError(
            f"geoid_grids folder {path} does not exist; create it and put the geoid grids (e.g. "
            f"us_nga_egm96_15.tif) in it, or fix the path"
        )
    resolved = str(path.resolve())
    if resolved not in datadir.get_data_dir().split(os.pathsep):
        datadir.append_data_dir(resolved)


def _pipeline(grid: str) -> str:
    """The PROJ pipeline from WGS 84 lon/lat degrees and a height ``H`` above the grid's geoid to ``h = H + N``."""
    return (
        "+proj=pipeline +step +proj=unitconvert +xy_in=deg +xy_out=rad "
        f"+step +proj=vgridshift +grids={grid} +multiplier=1 "
        "+step +proj=unitconvert +xy_in=rad +xy_out=deg"
    )


@lru_cache(maxsize=32)
def _grid_transformer(grid: str, data_path: str) -> Transformer:
    """The transformer of ``grid`` for PROJ's data path ``data_path`` (part of the key: a new path, a new build)."""
    try:
        return Transformer.from_pipeline(_pipeline(grid))
    except ProjError:
        raise InputError(
            f"geoid grid {grid} not found on PROJ's data path; get it with `pyproj sync --file {grid}` or set "
            f'[terrain] geoid_grids = "<folder>" to a folder holding it'
        ) from None


def _transformer(datum: str) -> Transformer | None:
    """The transformer of ``datum``'s grid, ``None`` for the ellipsoid; an unknown datum is an error."""
    if datum not in DATUM_GRIDS:
        known = ", ".join(DATUM_GRIDS)
        raise InputError(f"unknown vertical datum {datum!r}; use one of {known}")
    grid = DATUM_GRIDS[datum]
    return None if grid is None else _grid_transformer(grid, datadir.get_data_dir())


def undulation(datum: str, lon: ArrayLike, lat: ArrayLike) -> NDArray[np.float64]:
    """The geoid undulation ``N`` of ``datum`` at WGS 84 ``lon``, ``lat`` (degrees).

    Parameters
    ----------
    datum
        A key of [`DATUM_GRIDS`][bvlos.datums.DATUM_GRIDS].
    lon, lat
        Degrees, any shapes that broadcast together.

    Returns
    -------
    NDArray[np.float64]
        ``N`` in metres, the height of the geoid above the WGS 84 ellipsoid, of the broadcast shape;
        0 for ``"ellipsoid"``.

    Raises
    ------
    InputError
        An unknown datum, a grid not found on PROJ's data path, or a point outside the grid's coverage.
    """
    lon_b, lat_b = np.broadcast_arrays(np.asarray(lon, dtype=np.float64), np.asarray(lat, dtype=np.float64))
    transformer = _transformer(datum)
    if transformer is None:
        return np.zeros(lon_b.shape, dtype=np.float64)
    x, y = np.ravel(lon_b), np.ravel(lat_b)
    _, _, n = transformer.transform(x, y, np.zeros(x.shape, dtype=np.float64))
    n = np.asarray(n, dtype=np.float64)
    bad = ~np.isfinite(n)
    if bad.any():
        first = int(np.flatnonzero(bad)[0])
        raise InputError(
            f"{int(bad.sum()):,} point(s) outside the grid {DATUM_GRIDS[datum]} of datum {datum!r}, the first at "
            f"lon {x[first]:.6f}, lat {y[first]:.6f}; use a datum whose grid covers the area"
        )
    return n.reshape(lon_b.shape)


def to_ellipsoidal(datum: str, lon: ArrayLike, lat: ArrayLike, height: ArrayLike) -> NDArray[np.float64]:
    """Heights above the WGS 84 ellipsoid, ``h = H + N``, of heights ``height`` (m) above ``datum``'s geoid.

    ``lon``, ``lat`` (WGS 84 degrees) and ``height`` broadcast together; the result has their broadcast shape.
    """
    h = np.asarray(height, dtype=np.float64)
    return np.asarray(h + undulation(datum, lon, lat), dtype=np.float64)


def from_ellipsoidal(datum: str, lon: ArrayLike, lat: ArrayLike, h: ArrayLike) -> NDArray[np.float64]:
    """Heights above ``datum``'s geoid, ``H = h − N``, of heights ``h`` (m) above the WGS 84 ellipsoid.

    ``lon``, ``lat`` (WGS 84 degrees) and ``h`` broadcast together; the result has their broadcast shape.
    """
    return np.asarray(np.asarray(h, dtype=np.float64) - undulation(datum, lon, lat), dtype=np.float64)


def convert_heights(
    heights: ArrayLike, lon: ArrayLike, lat: ArrayLike, source: str, target: str
) -> NDArray[np.float64]:
    """Heights (m) above datum ``source`` converted to heights above datum ``target``, through the ellipsoid.

    ``H_target = H_source + N_source − N_target`` at WGS 84 ``lon``, ``lat`` (degrees); all broadcast together,
    the result has their broadcast shape. Both grids must cover every point.
    """
    return from_ellipsoidal(target, lon, lat, to_ellipsoidal(source, lon, lat, heights))
