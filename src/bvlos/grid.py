"""The box: its CRS, transform and sizes, and the maths between cells and coordinates.

Conventions ([model §1][model-box]): columns ``x = 0..n-1`` run east, rows ``y = 0..m-1`` run south
from the northern edge (raster order, ``transform = from_origin(xmin, ymax, ℓ, ℓ)``), levels
``z = 1..h`` with ``h = floor(ceiling / ℓ)``. Level z is flown at ``z·ℓ`` metres above ground
and its cube spans ``[(z-½)ℓ, (z+½)ℓ)``. Arrays of the 3D box have shape ``(h, m, n)`` and
index ``[z-1, y, x]``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from functools import cached_property

import numpy as np
from numpy.typing import ArrayLike, NDArray
from pyproj import CRS, Transformer
from rasterio.transform import Affine, from_origin

from bvlos.errors import InputError, Problem

WGS84 = CRS.from_epsg(4326)


def utm_crs(lon: float, lat: float) -> CRS:
    """WGS 84 / UTM zone containing (lon, lat) (EPSG 326zz north, 327zz south)."""
    zone = min(int((lon + 180.0) // 6.0) + 1, 60)
    return CRS.from_epsg((32600 if lat >= 0 else 32700) + zone)


#: Largest accepted departure of a CRS's scale factor from 1 inside the box (1 %): beyond it a cell of ℓ CRS
#: metres is not ℓ metres on the ground.
MAX_SCALE_ERROR = 0.01

#: Degrees by which a box may lie outside its CRS's area of use before it is refused (UTM zones are used
#: a little beyond their 6° strip).
AREA_OF_USE_MARGIN_DEG = 2.0


def scale_factors(crs: CRS, lon: ArrayLike, lat: ArrayLike) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """(meridional, parallel) scale factors of a projected ``crs`` at WGS 84 points; NaN where undefined."""
    from pyproj import Proj

    lon_a, lat_a = np.asarray(lon, dtype=float), np.asarray(lat, dtype=float)
    try:
        f = Proj(crs).get_factors(lon_a, lat_a, errcheck=False)
    except Exception:  # pyproj raises ProjError / CRSError / RuntimeError for projections without factors
        nan = np.full(lon_a.shape, np.nan)
        return nan, nan.copy()
    return np.asarray(f.meridional_scale, dtype=float), np.asarray(f.parallel_scale, dtype=float)


def crs_problems(crs: CRS, bounds: tuple[float, float, float, float], cell_size: float) -> list[Problem]:
    """Why ``crs`` cannot carry a box over ``bounds`` (in ``crs``): outside its area of use, or not true to scale.

    Parameters
    ----------
    crs
        projected CRS in metres.
    bounds
        ``(xmin, ymin, xmax, ymax)`` in ``crs``.
    cell_size
        ℓ, metres, to give the real size of a cell in the message.

    Returns
    -------
    list of Problem
        empty when the box centre lies within [`AREA_OF_USE_MARGIN_DEG`][bvlos.grid.AREA_OF_USE_MARGIN_DEG] of the CRS's
        area of use and the scale factors at the centre and the corners lie within
        [`MAX_SCALE_ERROR`][bvlos.grid.MAX_SCALE_ERROR] of 1; else the
        problem, keyed ``"crs"`` when the CRS is not true to scale at the box centre (the CRS is to change) and
        ``"bounds"`` when the box is at fault (outside the area of use, too large, no position).
    """
    xmin, ymin, xmax, ymax = bounds
    to_wgs84 = Transformer.from_crs(crs, WGS84, always_xy=True)
    xs = np.array([(xmin + xmax) / 2, xmin, xmax, xmin, xmax])
    ys = np.array([(ymin + ymax) / 2, ymin, ymin, ymax, ymax])
    lon, lat = (np.asarray(v, dtype=float) for v in to_wgs84.transform(xs, ys, errcheck=False))
    name = crs.to_string()
    if not (np.isfinite(lon[0]) and np.isfinite(lat[0])):
        return [
            Problem(
                "bounds", f"the box centre {[xs[0], ys[0]]} has no WGS 84 position in {name}; check the bounds and crs"
            )
        ]
    where = f"the box centre lies at lon {lon[0]:.4f}, lat {lat[0]:.4f}"
    aou = crs.area_of_use
    if aou is not None:
        m = AREA_OF_USE_MARGIN_DEG
        if not (aou.west - m <= lon[0] <= aou.east + m and aou.south - m <= lat[0] <= aou.north + m):
            return [
                Problem(
                    "bounds",
                    f"{where}, outside the area of use of {name} ({aou.name.rstrip('.')}: lon {aou.west:g}.."
                    f"{aou.east:g}, lat {aou.south:g}..{aou.north:g}); bounds are in the CRS's metres (give degrees "
                    f"as bbox = [west, south, east, north], longitude first) or name the CRS of the place",
                )
            ]
    k_mer, k_par = scale_factors(crs, lon, lat)
    error = np.maximum(np.abs(k_mer - 1.0), np.abs(k_par - 1.0))
    if np.all(np.isfinite(error)) and error.max() <= MAX_SCALE_ERROR:
        return []
    utm = utm_crs(float(lon[0]), float(lat[0])).to_string()
    if np.isfinite(error[0]) and error[0] <= MAX_SCALE_ERROR:
        worst = float(np.nanmax(error)) if np.isfinite(error).any() else math.inf
        reach = f"reaches {1 + worst:.4g}" if math.isfinite(worst) else "is undefined"
        return [
            Problem(
                "bounds",
                f"the box is too large for one projected CRS: {name} is true to scale at its centre (lon "
                f"{lon[0]:.4f}, lat {lat[0]:.4f}) but its scale factor {reach} at the corners (more than "
                f"{100 * MAX_SCALE_ERROR:g} % off), so cells there are not {cell_size:g} m on the ground; plan a "
                f"smaller box (a few hundred km at most)",
            )
        ]
    km, kp = float(k_mer[0]), float(k_par[0])
    return [
        Problem(
            "crs",
            f"{name} is not true to scale in the box: at its centre (lon {lon[0]:.4f}, lat {lat[0]:.4f}) the scale "
            f"factor is {km:.4g} north-south and {kp:.4g} east-west, so a {cell_size:g} m cell is "
            f"{cell_size / kp:.3g} m x {cell_size / km:.3g} m on the ground (more than {100 * MAX_SCALE_ERROR:g} % "
            f"off); use a CRS true to scale there, e.g. its UTM zone {utm} (the default when crs is left out)",
        )
    ]
    return []


@dataclass(frozen=True)
class Grid:
    """A box of cubic cells of side ``cell_size`` metres in a projected metric CRS.

    Parameters
    ----------
    crs
        Projected CRS with metre units.
    bounds
        ``(xmin, ymin, xmax, ymax)`` in ``crs``; the grid starts at ``(xmin, ymax)`` and covers
        ``n = ceil((xmax-xmin)/ℓ)`` columns and ``m = ceil((ymax-ymin)/ℓ)`` rows.
    cell_size
        ℓ, metres.
    levels
        h, number of flight levels (``floor(ceiling_m / ℓ)``).
    """

    crs: CRS
    bounds: tuple[float, float, float, float]
    cell_size: float
    levels: int

    def __post_init__(self) -> None:
        if len(self.bounds) != 4:
            raise InputError(f"bounds {list(self.bounds)} must be 4 numbers [xmin, ymin, xmax, ymax]")
        xmin, ymin, xmax, ymax = self.bounds
        if not (math.isfinite(xmin + ymin + xmax + ymax) and xmax > xmin and ymax > ymin):
            raise InputError(
                f"bounds {list(self.bounds)} must be [xmin, ymin, xmax, ymax] with xmax > xmin and ymax > ymin"
            )
        if not (self.cell_size > 0 and math.isfinite(self.cell_size)):
            raise InputError(f"cell_size_m = {self.cell_size} must be a positive number of metres")
        if self.levels < 1:
            raise InputError(
                f"the ceiling gives {self.levels} flight levels; "
                f"it must be at least one cell_size_m ({self.cell_size} m)"
            )
        if not self.crs.is_projected:
            raise InputError(
                f"crs {self.crs.to_string()} is not projected; name a metric CRS such as a UTM zone (EPSG:326xx)"
            )
        unit = self.crs.axis_info[0].unit_name if self.crs.axis_info else ""
        if unit not in ("metre", "meter", "m"):
            raise InputError(f"crs {self.crs.to_string()} has units {unit!r}; bvlos needs a CRS in metres")

    @classmethod
    def from_bounds(cls, bounds: ArrayLike, crs: CRS, cell_size: float, ceiling: float) -> Grid:
        """Grid over ``bounds`` in ``crs`` with ``floor(ceiling/cell_size)`` levels."""
        b = tuple(float(v) for v in np.asarray(bounds, dtype=float).ravel())
        cell, top = float(cell_size), float(ceiling)
        # a bad cell size or ceiling gives 0 levels here and is reported by __post_init__
        levels = int(math.floor(top / cell + 1e-9)) if cell > 0 and math.isfinite(cell) and math.isfinite(top) else 0
        return cls(crs=crs, bounds=b, cell_size=cell, levels=levels)  # type: ignore[arg-type]

    @classmethod
    def from_bbox(cls, bbox: ArrayLike, cell_size: float, ceiling: float, crs: CRS | None = None) -> Grid:
        """Grid over the envelope of a WGS 84 ``bbox = (west, south, east, north)`` projected into ``crs``.

        ``crs`` defaults to the UTM zone of the bbox centre.
        """
        west, south, east, north = (float(v) for v in np.asarray(bbox, dtype=float).ravel())
        if crs is None:
            crs = utm_crs((west + east) / 2, (south + north) / 2)
        t = Transformer.from_crs(WGS84, crs, always_xy=True)
        bounds = t.transform_bounds(west, south, east, north, densify_pts=21)
        return cls.from_bounds(bounds, crs, cell_size, ceiling)

    # sizes -------------------------------------------------------------------------------
    @property
    def width(self) -> int:
        """n, number of columns."""
        return int(math.ceil((self.bounds[2] - self.bounds[0]) / self.cell_size - 1e-9))

    @property
    def height(self) -> int:
        """m, number of rows."""
        return int(math.ceil((self.bounds[3] - self.bounds[1]) / self.cell_size - 1e-9))

    @property
    def shape(self) -> tuple[int, int]:
        """(m, n), the shape of a 2D layer."""
        return (self.height, self.width)

    @property
    def shape3d(self) -> tuple[int, int, int]:
        """(h, m, n), the shape of a per-level array."""
        return (self.levels, self.height, self.width)

    @property
    def transform(self) -> Affine:
        """``from_origin(xmin, ymax, ℓ, ℓ)``."""
        return from_origin(self.bounds[0], self.bounds[3], self.cell_size, self.cell_size)

    @property
    def raster_bounds(self) -> tuple[float, float, float, float]:
        """Bounds of the whole cells, ``(xmin, ymax - m·ℓ, xmin + n·ℓ, ymax)``."""
        xmin, _, _, ymax = self.bounds
        return (xmin, ymax - self.height * self.cell_size, xmin + self.width * self.cell_size, ymax)

    # coordinates -------------------------------------------------------------------------
    def cell_of(self, x: ArrayLike, y: ArrayLike) -> tuple[NDArray[np.int64], NDArray[np.int64]]:
        """(col, row) of the ground cells containing points (x, y) in ``crs``; may lie outside the box."""
        col = np.floor((np.asarray(x, dtype=float) - self.bounds[0]) / self.cell_size).astype(np.int64)
        row = np.floor((self.bounds[3] - np.asarray(y, dtype=float)) / self.cell_size).astype(np.int64)
        return col, row

    def centre_of(self, col: ArrayLike, row: ArrayLike) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
        """(x, y) in ``crs`` of the centres of ground cells (col, row)."""
        x = self.bounds[0] + (np.asarray(col, dtype=float) + 0.5) * self.cell_size
        y = self.bounds[3] - (np.asarray(row, dtype=float) + 0.5) * self.cell_size
        return x, y

    def level_of(self, altitude: ArrayLike) -> NDArray[np.int64]:
        """Level ``clamp(round(altitude/ℓ), 1, h)`` of altitudes in metres above ground (halves round up)."""
        # clamp as floats first: a huge or infinite altitude must reach the top level, not overflow int64
        z = np.floor(np.asarray(altitude, dtype=float) / self.cell_size + 0.5)
        return np.clip(z, 1, self.levels).astype(np.int64)

    def altitude_of(self, level: ArrayLike) -> NDArray[np.float64]:
        """Nominal flight altitude ``z·ℓ`` of levels, metres above ground."""
        return np.asarray(level, dtype=float) * self.cell_size

    def flat_index(self, col: ArrayLike, row: ArrayLike, level: ArrayLike) -> NDArray[np.int64]:
        """Flat cube index ``(z-1)·m·n + y·n + x`` of cubes (col x, row y, level z from 1)."""
        m, n = self.height, self.width
        return (
            (np.asarray(level, dtype=np.int64) - 1) * (m * n)
            + np.asarray(row, dtype=np.int64) * n
            + np.asarray(col, dtype=np.int64)
        )

    def unravel(self, flat: ArrayLike) -> NDArray[np.int64]:
        """int64 (..., 3): (x, y, z) of flat cube indices, z from 1 (the inverse of `flat_index`)."""
        m, n = self.height, self.width
        f = np.asarray(flat, dtype=np.int64)
        return np.stack([f % n, (f // n) % m, f // (m * n) + 1], axis=-1)

    def contains(self, col: ArrayLike, row: ArrayLike) -> NDArray[np.bool_]:
        """Whether ground cells (col, row) lie in the box."""
        col, row = np.asarray(col), np.asarray(row)
        return (col >= 0) & (col < self.width) & (row >= 0) & (row < self.height)

    def bbox_wgs84(self, margin_m: float = 0.0) -> tuple[float, float, float, float]:
        """(west, south, east, north) in WGS 84 enclosing the whole cells, grown by ``margin_m`` metres."""
        xmin, ymin, xmax, ymax = self.raster_bounds
        w, s, e, n = self._to_wgs84.transform_bounds(
            xmin - margin_m, ymin - margin_m, xmax + margin_m, ymax + margin_m, densify_pts=21
        )
        return (float(w), float(s), float(e), float(n))

    @cached_property
    def _to_wgs84(self) -> Transformer:
        return Transformer.from_crs(self.crs, WGS84, always_xy=True)

    @cached_property
    def _from_wgs84(self) -> Transformer:
        return Transformer.from_crs(WGS84, self.crs, always_xy=True)

    def to_lonlat(self, x: ArrayLike, y: ArrayLike) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
        """WGS 84 (lon, lat) of points in ``crs``."""
        lon, lat = self._to_wgs84.transform(np.asarray(x, dtype=float), np.asarray(y, dtype=float))
        return np.asarray(lon), np.asarray(lat)

    def from_lonlat(self, lon: ArrayLike, lat: ArrayLike) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
        """Points in ``crs`` of WGS 84 (lon, lat)."""
        x, y = self._from_wgs84.transform(np.asarray(lon, dtype=float), np.asarray(lat, dtype=float))
        return np.asarray(x), np.asarray(y)
