"""Line of sight against the obstacle layer, and the Al-Hourani S-curve fitted to real buildings.

Geometry
--------
Obstacles are prisms: ground cell ``(x, y)`` holds a flat-topped block of height ``H[y, x]`` metres over its
whole square. The antenna of a tower stands at the centre of its ground cell, ``h_t`` metres above ground
([`antenna_heights`][bvlos.model.viewshed.antenna_heights]: the radio profile's height, or a rooftop mast on the
building of its cell); the drone of cube ``(x, y, z)`` is at the cube centre's ground position at the nominal altitude
``a(z) = z·ℓ``. The ray between them is blocked when it passes through the inside of an obstacle of a cell strictly
between them: the tower's own cell is the mount and the drone's own cell lies below the drone (it is
free), so both are ignored. Along the ray at horizontal distance d the ray is at
``r(d) = h_t + (a - h_t)·d/D`` (D the ground distance to the drone), linear, so a cell crossed over
``(d_in, d_out)`` blocks exactly when ``H > r(d_in)`` or ``H > r(d_out)``, that is when
``a < h_t + D·σ`` with ``σ = (H - h_t)/d_in`` if ``H > h_t``, else ``(H - h_t)/d_out``. The
**minimum visible altitude** of a ground cell is ``A = h_t + D·max σ`` over the cells crossed before it
(``-inf`` when nothing is in between), and the drone has line of sight exactly when ``a ≥ A``.

Algorithm and its approximation
-------------------------------
Per tower, rays are cast from the antenna to the lattice points of the square of Chebyshev radius
``R = oversample·R_box`` around the tower, ``R_box`` reaching the farthest corner of the box, so the rays
depend only on the tower and the box (the same cell gets the same answer whichever other cells are asked
for). Each ray is walked exactly, column by column along its major axis (at most two cells per column;
corners touched at a single point are not crossed), with the entry and exit distance of every cell, and a
running maximum of σ gives A along the ray. A ground cell takes the ray through the lattice point nearest
to where its direction meets the square: that ray passes within ``½·c/R`` cells of its centre (c its
Chebyshev distance; ≤ ¼ cell with the default ``oversample = 2``), so it crosses the cell, and A is exact
for every cell whose centre lies on its ray: the cells on the axes and diagonals through the tower, and
every cell ``c·(p, q)/R`` for lattice points (p, q) of the square. For the others the obstacle profile is
that of a parallel ray shifted by less than ``½·c/R`` cells; they differ where one of the two rays clips
the corner of a cell the other misses. Against a dense-sampling oracle (tests/test_viewshed.py) the
answers agree for 99.7 % of (cell, level) pairs among rectangular buildings and 99.3 % on a field of
30 % random-height cells (``oversample = 1``: 99.5 % and 98.9 %; 3: 99.8 % and 99.5 %), and exactly on
the axes and diagonals. Cost per tower: the rays the cells asked for need, each walked as far as its
farthest cell, in vectorised passes of at most 2¹⁹ (ray, column) slots.

The Al-Hourani S-curve from building statistics
-----------------------------------------------
ITU-R P.1410 describes a built-up area by α (ratio of built-up to total land area), β (buildings per km²)
and γ (scale of the Rayleigh distribution of building heights, metres). Al-Hourani, Kandeepan and Lardner
(IEEE WCL 2014, "Optimal LAP altitude for maximum coverage", eq. 12 and Table I) fit the S-curve
``P_LoS = 1/(1 + a·exp(-b(θ - a)))`` to it with ``a, b = Σ_{i+j≤3} C_ij (α·β)^i γ^j``; the fit gives back
the four standard environments ((α, β, γ) = (0.1, 750, 8), (0.3, 500, 15), (0.5, 300, 20), (0.5, 300, 50)
-> (4.88, 0.43), (9.61, 0.16), (12.08, 0.11), (27.23, 0.08)), which tests/test_viewshed.py checks.
"""

from __future__ import annotations

import logging
import math
from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np
from numpy.typing import ArrayLike, NDArray

from bvlos.config.parameters import ROOFTOP_MAST_M
from bvlos.errors import InputError

if TYPE_CHECKING:
    import geopandas as gpd

log = logging.getLogger(__name__)

#: Height of an antenna mast above the roof of the building of its cell, metres.


def antenna_heights(
    obstacles: NDArray[np.floating],
    tower_col: ArrayLike,
    tower_row: ArrayLike,
    default_height_m: ArrayLike,
    rooftop_mast_m: float = ROOFTOP_MAST_M,
) -> NDArray[np.float64]:
    """Antenna height of every tower, metres above ground.

    A tower whose ground cell holds an obstacle is a rooftop site: its antenna stands ``rooftop_mast_m``
    above the obstacle top, unless its default height (a mast taller than the building) is higher. Towers
    outside the box, or on open ground, keep the default.

    Parameters
    ----------
    obstacles
        float (m, n): obstacle tops, metres.
    tower_col, tower_row
        int (T,): ground cells of the towers.
    default_height_m
        float, scalar or (T,): antenna heights of the towers' radio profiles, metres.
    rooftop_mast_m
        mast height on a roof, metres.

    Returns
    -------
    float64 (T,).
    """
    obstacles = np.asarray(obstacles, dtype=float)
    m, n = obstacles.shape
    col = np.asarray(tower_col, dtype=np.int64).reshape(-1)
    row = np.asarray(tower_row, dtype=np.int64).reshape(-1)
    height = np.broadcast_to(np.asarray(default_height_m, dtype=float), col.shape).copy()
    inside = (col >= 0) & (col < n) & (row >= 0) & (row < m)
    roof = np.zeros(col.shape)
    roof[inside] = obstacles[row[inside], col[inside]]
    on_roof = roof > 0
    height[on_roof] = np.maximum(height[on_roof], roof[on_roof] + rooftop_mast_m)
    if on_roof.any():
        log.info("%s of %s towers stand on a building (rooftop masts)", f"{on_roof.sum():,}", f"{col.size:,}")
    return height


def _box_radius(col: int, row: int, m: int, n: int) -> int:
    """Chebyshev distance from (col, row) to the farthest corner of the box."""
    return int(max(abs(col), abs(col - (n - 1)), abs(row), abs(row - (m - 1))))


def visible_altitude(
    obstacles: NDArray[np.floating],
    col: int,
    row: int,
    antenna_height_m: float,
    cell_size: float,
    target_col: ArrayLike,
    target_row: ArrayLike,
    *,
    oversample: int = 2,
) -> NDArray[np.float64]:
    """Minimum altitude at which a drone above each target ground cell sees the antenna of one tower.

    Parameters
    ----------
    obstacles
        float (m, n): obstacle tops, metres; cells outside the box count as open ground.
    col, row
        the tower's ground cell (may lie outside the box).
    antenna_height_m
        the antenna height above ground, metres.
    cell_size
        ℓ, metres.
    target_col, target_row
        int (N,): ground cells asked for.
    oversample
        rays per lattice step of the box's square (see the module docstring): more is more exact and slower.

    Returns
    -------
    float64 (N,): the altitude A, metres above ground; the drone at altitude ``a`` above the cell has line
    of sight when ``a ≥ A``. It may be negative (clear down to the ground) and is ``-inf`` when no cell lies
    in between (the tower's own cell and its 8 neighbours).

    Notes
    -----
    See the module docstring for the geometry, the ray casting and its approximation.
    """
    return Viewshed(obstacles, cell_size).visible_altitude(
        col, row, antenna_height_m, target_col, target_row, oversample=oversample
    )


class Viewshed:
    """The obstacle layer prepared for [`visible_altitude`][bvlos.model.viewshed.visible_altitude] calls (one per
    tower).

    Parameters
    ----------
    obstacles
        float (m, n): obstacle tops, metres.
    cell_size
        ℓ, metres.
    """

    def __init__(self, obstacles: NDArray[np.floating], cell_size: float) -> None:
        obstacles = np.asarray(obstacles, dtype=float)
        if obstacles.ndim != 2:
            raise ValueError(f"obstacles must be a 2D (m, n) layer; got shape {obstacles.shape}")
        self.shape = obstacles.shape
        self.cell_size = float(cell_size)
        m, n = obstacles.shape
        # a border of open ground (rays leave the box through it) and a last -inf entry for empty slots
        padded = np.zeros((m + 2) * (n + 2) + 1)
        padded[:-1].reshape(m + 2, n + 2)[1:-1, 1:-1] = obstacles
        padded[-1] = -np.inf
        self._padded = padded

    def visible_altitude(
        self,
        col: int,
        row: int,
        antenna_height_m: float,
        target_col: ArrayLike,
        target_row: ArrayLike,
        *,
        oversample: int = 2,
    ) -> NDArray[np.float64]:
        """[`visible_altitude`][bvlos.model.viewshed.visible_altitude] of one tower on this layer."""
        return _visible_altitude(
            self._padded, self.shape, self.cell_size, col, row, antenna_height_m, target_col, target_row, oversample
        )


def _visible_altitude(
    padded: NDArray[np.float64],
    shape: tuple[int, int],
    cell_size: float,
    col: int,
    row: int,
    antenna_height_m: float,
    target_col: ArrayLike,
    target_row: ArrayLike,
    oversample: int,
) -> NDArray[np.float64]:
    m, n = shape
    tx = np.asarray(target_col, dtype=np.int64).reshape(-1)
    ty = np.asarray(target_row, dtype=np.int64).reshape(-1)
    out = np.full(tx.shape, -np.inf)
    ox, oy = tx - col, ty - row
    cheb = np.maximum(np.abs(ox), np.abs(oy))
    sel = np.flatnonzero(cheb > 0)
    if sel.size == 0:
        return out
    ox, oy, cheb = ox[sel], oy[sel], cheb[sel]
    radius = max(_box_radius(col, row, m, n), int(cheb.max())) * int(oversample)
    h_a = float(antenna_height_m)

    # the ray of each target: the lattice point of the square nearest to where its direction meets it
    xmajor = np.abs(ox) >= np.abs(oy)
    major = np.where(xmajor, ox, oy)
    minor = np.where(xmajor, oy, ox)
    major_sign = np.sign(major)
    q = (2 * radius * minor + cheb) // (2 * cheb)  # round(R·minor/c), halves up
    key = (xmajor.astype(np.int64) * 2 + (major_sign > 0)) * (2 * radius + 1) + (q + radius)
    rays, ray_of = np.unique(key, return_inverse=True)
    ray_of = ray_of.reshape(-1)
    ray_q = (rays % (2 * radius + 1)) - radius
    ray_sign = np.where((rays // (2 * radius + 1)) % 2 == 1, 1, -1)
    ray_xmajor = (rays // (2 * radius + 1)) // 2 == 1
    reach = np.zeros(rays.size, dtype=np.int64)
    np.maximum.at(reach, ray_of, cheb)
    distance = cell_size * np.hypot(ox, oy)

    # rays in order of reach, in chunks of about _SLOTS (ray, column) slots; the targets of each chunk
    rank = np.empty(rays.size, dtype=np.int64)
    by_reach = np.argsort(reach, kind="stable")
    rank[by_reach] = np.arange(rays.size)
    targets = np.argsort(rank[ray_of], kind="stable")
    first = np.searchsorted(rank[ray_of][targets], np.arange(rays.size + 1))
    lo = 0
    while lo < rays.size:
        # as many rays as fit if all reached as far as the first; the last of them bounds the chunk's width
        width = int(reach[by_reach[min(lo + max(1, _SLOTS // int(reach[by_reach[lo]])), rays.size) - 1]])
        hi = min(rays.size, lo + max(1, _SLOTS // width))
        chunk = by_reach[lo:hi]
        tgt = targets[first[lo] : first[hi]]
        local = np.empty(rays.size, dtype=np.int64)
        local[chunk] = np.arange(chunk.size)
        best = _walk(
            padded, m, n, cell_size, col, row, h_a, radius,
            ray_q[chunk], ray_sign[chunk], ray_xmajor[chunk], reach[chunk],
            local[ray_of[tgt]], cheb[tgt], minor[tgt],
        )  # fmt: skip
        out[sel[tgt]] = np.where(
            np.isneginf(best), -np.inf, h_a + distance[tgt] * np.where(np.isneginf(best), 0.0, best)
        )
        lo = hi
    return out


#: (ray, column) slots per vectorised pass of the ray walk (bounds its temporary memory: ~20 bytes a slot).
_SLOTS = 1 << 19


def _walk(
    padded: NDArray[np.float64],
    m: int,
    n: int,
    cell_size: float,
    col: int,
    row: int,
    h_a: float,
    radius: int,
    ray_q: NDArray[np.int64],
    ray_sign: NDArray[np.int64],
    ray_xmajor: NDArray[np.bool_],
    reach: NDArray[np.int64],
    ray_of: NDArray[np.int64],
    cheb: NDArray[np.int64],
    minor: NDArray[np.int64],
) -> NDArray[np.float64]:
    """max σ over the cells before each target on its ray (-inf when none); see
    [`visible_altitude`][bvlos.model.viewshed.visible_altitude]."""
    n_cols = int(reach.max())
    # walk every ray column by column: cells A (entered first) and B of column i = 1..reach
    i = np.arange(1, n_cols + 1, dtype=np.int64)[None, :]
    aq = np.abs(ray_q)[:, None]
    q_sign = np.where(ray_q < 0, -1, 1)
    two_r = 2 * radius
    r_a = ((2 * i - 1) * aq + radius) // two_r
    r_b = -(-((2 * i + 1) * aq + radius) // two_r) - 1
    two = r_b != r_a
    within = i <= reach[:, None]
    major_x = np.where(ray_xmajor, ray_sign, 0)[:, None]
    major_y = np.where(ray_xmajor, 0, ray_sign)[:, None]
    minor_x = np.where(ray_xmajor, 0, q_sign)[:, None]
    minor_y = np.where(ray_xmajor, q_sign, 0)[:, None]

    def tops(r: NDArray[np.int64], valid: NDArray[np.bool_]) -> NDArray[np.float64]:
        gx = np.clip(col + major_x * i + minor_x * r, -1, n) + 1
        gy = np.clip(row + major_y * i + minor_y * r, -1, m) + 1
        return padded[np.where(valid, gy * (n + 2) + gx, padded.size - 1)]

    kappa = (cell_size * np.hypot(radius, ray_q) / radius)[:, None]  # metres per column
    u_cross = np.where(two, (r_a + 0.5) * radius / np.maximum(aq, 1), i + 0.5)
    s = np.empty((ray_q.size, n_cols, 2))
    rise = tops(r_a, within) - h_a
    s[:, :, 0] = rise / (kappa * np.where(rise > 0, i - 0.5, u_cross))
    rise = tops(r_b, within & two) - h_a
    s[:, :, 1] = rise / (kappa * np.where(rise > 0, u_cross, i + 0.5))
    slopes = s.reshape(ray_q.size, 2 * n_cols)
    before = np.empty_like(slopes)
    before[:, 0] = -np.inf
    np.maximum.accumulate(slopes[:, :-1], axis=1, out=before[:, 1:])

    # each target: the slot of its cell on its ray (B when it is the second cell of its column)
    col_t = cheb - 1
    w = minor * q_sign[ray_of]
    slot = ((w == r_b[ray_of, col_t]) & two[ray_of, col_t]).astype(np.int64)
    return before[ray_of, 2 * col_t + slot]


def line_of_sight(
    obstacles: NDArray[np.floating],
    shape3d: tuple[int, int, int],
    cell: ArrayLike,
    tower: ArrayLike,
    tower_col: ArrayLike,
    tower_row: ArrayLike,
    antenna_height_m: ArrayLike,
    cell_size: float,
) -> NDArray[np.bool_]:
    """Whether the ray from each pair's antenna to its cube centre clears the obstacle layer.

    Parameters
    ----------
    obstacles
        float (m, n): obstacle tops, metres.
    shape3d
        (h, m, n) of the box.
    cell, tower
        int (P,): flat cell index ``(z-1)·m·n + y·n + x`` and tower index of each pair.
    tower_col, tower_row
        int (T,): ground cells of the towers.
    antenna_height_m
        float, scalar or (T,): antenna heights, metres above ground
        ([`antenna_heights`][bvlos.model.viewshed.antenna_heights]).
    cell_size
        ℓ, metres.

    Returns
    -------
    bool (P,): ``a(z) ≥ A_t(x, y)`` ([`visible_altitude`][bvlos.model.viewshed.visible_altitude]).

    Notes
    -----
    One [`visible_altitude`][bvlos.model.viewshed.visible_altitude] per tower over the distinct ground cells of its
    pairs.
    """
    h, m, n = shape3d
    obstacles = np.asarray(obstacles, dtype=float)
    if obstacles.shape != (m, n):
        raise ValueError(f"obstacles have shape {obstacles.shape}; the box needs {(m, n)}")
    cell = np.asarray(cell, dtype=np.int64).reshape(-1)
    tower = np.asarray(tower, dtype=np.int64).reshape(-1)
    tc = np.asarray(tower_col, dtype=np.int64).reshape(-1)
    tr = np.asarray(tower_row, dtype=np.int64).reshape(-1)
    height = np.broadcast_to(np.asarray(antenna_height_m, dtype=float), tc.shape)
    out = np.zeros(cell.size, dtype=bool)
    if cell.size == 0:
        return out
    shed = Viewshed(obstacles, cell_size)
    order = np.argsort(tower, kind="stable")
    bounds = np.flatnonzero(np.r_[True, tower[order][1:] != tower[order][:-1], True])
    for lo, hi in zip(bounds[:-1], bounds[1:], strict=True):
        idx = order[lo:hi]
        t = int(tower[idx[0]])
        ground = cell[idx] % (m * n)
        altitude = (cell[idx] // (m * n) + 1) * cell_size
        uniq, inv = np.unique(ground, return_inverse=True)
        a_min = shed.visible_altitude(int(tc[t]), int(tr[t]), float(height[t]), uniq % n, uniq // n)
        out[idx] = altitude >= a_min[inv.reshape(-1)]
    return out


# -- the Al-Hourani S-curve from building statistics -----------------------------------------------------------

# Al-Hourani et al. 2014 Table I: a = Σ C_A[i][j]·(αβ)^i·γ^j, b likewise with C_B (i + j ≤ 3).
_C_A = np.array(
    [
        [9.34e-01, 2.30e-01, -2.25e-03, 1.86e-05],
        [1.97e-02, 2.44e-03, 6.58e-06, 0.0],
        [-1.24e-04, -3.34e-06, 0.0, 0.0],
        [2.73e-07, 0.0, 0.0, 0.0],
    ]
)
_C_B = np.array(
    [
        [1.17e00, -7.56e-02, 1.98e-03, -1.78e-05],
        [-5.79e-03, 1.81e-04, -1.65e-06, 0.0],
        [1.73e-05, -2.02e-07, 0.0, 0.0],
        [-2.00e-08, 0.0, 0.0, 0.0],
    ]
)

#: Domain over which the fit is used: α·β in [0, 250], γ in [0, 50] m; inputs are clipped to it (beyond it
#: the polynomial of b turns negative).
FIT_DOMAIN = {"alpha_beta": (0.0, 250.0), "gamma_m": (0.0, 50.0)}


def fit_al_hourani(built_up_ratio: float, buildings_per_km2: float, height_scale_m: float) -> tuple[float, float]:
    """S-curve (a, b) of ``P_LoS = 1/(1 + a·exp(-b(θ - a)))`` from ITU-R P.1410 building statistics.

    Parameters
    ----------
    built_up_ratio
        α, ratio of built-up to total land area, in [0, 1].
    buildings_per_km2
        β, mean number of buildings per km².
    height_scale_m
        γ, scale of the Rayleigh distribution of building heights, metres (mean height / sqrt(π/2);
        [`BuildingStatistics`][bvlos.model.viewshed.BuildingStatistics] estimates it).

    Returns
    -------
    (a, b) for [`bvlos.model.radio.PhysicalLink`][bvlos.config.parameters.PhysicalLink] ``s_curve``.

    Notes
    -----
    Al-Hourani, Kandeepan and Lardner 2014 (see the module docstring); α·β and γ are clipped to
    [`FIT_DOMAIN`][bvlos.model.viewshed.FIT_DOMAIN], which holds the four standard environments (α·β from 75 to 150, γ
    from 8 to 50 m).
    """
    alpha, beta, gamma = float(built_up_ratio), float(buildings_per_km2), float(height_scale_m)
    problems = []
    if not (0.0 <= alpha <= 1.0):
        problems.append(f"built_up_ratio = {alpha} must lie in [0, 1]")
    if not (beta >= 0 and math.isfinite(beta)):
        problems.append(f"buildings_per_km2 = {beta} must be a number ≥ 0")
    if not (gamma >= 0 and math.isfinite(gamma)):
        problems.append(f"height_scale_m = {gamma} must be a number of metres ≥ 0")
    if problems:
        raise InputError("building statistics: " + "; ".join(problems))
    ab_lo, ab_hi = FIT_DOMAIN["alpha_beta"]
    g_lo, g_hi = FIT_DOMAIN["gamma_m"]
    ab = min(max(alpha * beta, ab_lo), ab_hi)
    g = min(max(gamma, g_lo), g_hi)
    if ab != alpha * beta or g != gamma:
        log.warning(
            "building statistics α·β = %.1f, γ = %.1f m lie outside the Al-Hourani fit; clipped to %.1f, %.1f m",
            alpha * beta,
            gamma,
            ab,
            g,
        )
    powers_ab = ab ** np.arange(4)
    powers_g = g ** np.arange(4)
    a = float(powers_ab @ _C_A @ powers_g)
    b = float(powers_ab @ _C_B @ powers_g)
    return a, b


@dataclass(frozen=True)
class BuildingStatistics:
    """ITU-R P.1410 statistics of the buildings of an area.

    Attributes
    ----------
    built_up_ratio
        α, built-up land over total land area.
    buildings_per_km2
        β, buildings per km².
    mean_height_m
        mean building height, metres.
    height_scale_m
        γ, Rayleigh scale of the heights (maximum likelihood, ``sqrt(mean(h²)/2)``), metres.
    count
        number of buildings counted.
    """

    built_up_ratio: float
    buildings_per_km2: float
    mean_height_m: float
    height_scale_m: float
    count: int

    def s_curve(self) -> tuple[float, float]:
        """(a, b) of [`fit_al_hourani`][bvlos.model.viewshed.fit_al_hourani], for
        [`bvlos.model.radio.PhysicalLink`][bvlos.config.parameters.PhysicalLink] ``s_curve``."""
        return fit_al_hourani(self.built_up_ratio, self.buildings_per_km2, self.height_scale_m)

    def itu_parameters(self) -> tuple[float, float, float]:
        """(α, β, γ), for [`bvlos.model.radio.PhysicalLink`][bvlos.config.parameters.PhysicalLink] ``itu_buildings``."""
        return (self.built_up_ratio, self.buildings_per_km2, self.height_scale_m)


def _height_stats(heights: NDArray[np.float64]) -> tuple[float, float]:
    h = heights[np.isfinite(heights) & (heights > 0)]
    if h.size == 0:
        return 0.0, 0.0
    return float(h.mean()), float(np.sqrt(np.mean(h**2) / 2.0))


def building_statistics(
    buildings: gpd.GeoDataFrame, area_m2: float, height_column: str = "height"
) -> BuildingStatistics:
    """Statistics of building footprints over an area.

    Parameters
    ----------
    buildings
        footprints (polygons) in a metric CRS, with a numeric ``height_column`` (metres; missing or 0
        heights are left out of the height statistics, not of the count or the area).
    area_m2
        land area they were taken from (the box), m².
    height_column
        column of the heights.

    Notes
    -----
    The built-up ratio sums the footprint areas (overlapping footprints, e.g. ``building:part``, count
    twice; it is capped at 1).
    """
    if not (area_m2 > 0):
        raise InputError(f"area_m2 = {area_m2} must be a positive area")
    crs = buildings.crs
    if crs is not None and not crs.is_projected:
        raise InputError(f"buildings are in {crs.to_string()}; project them to a metric CRS first (to_crs)")
    footprint = float(buildings.geometry.area.sum()) if len(buildings) else 0.0
    heights = (
        np.asarray(buildings[height_column], dtype=float)
        if height_column in buildings and len(buildings)
        else np.zeros(0)
    )
    mean, scale = _height_stats(heights)
    return BuildingStatistics(
        built_up_ratio=min(footprint / area_m2, 1.0),
        buildings_per_km2=len(buildings) / (area_m2 / 1e6),
        mean_height_m=mean,
        height_scale_m=scale,
        count=int(len(buildings)),
    )


def building_statistics_from_obstacles(obstacles: NDArray[np.floating], cell_size: float) -> BuildingStatistics:
    """Statistics of the obstacle layer: each 8-connected group of obstacle cells counts as one building.

    Parameters
    ----------
    obstacles
        float (m, n): obstacle tops, metres.
    cell_size
        ℓ, metres.

    Notes
    -----
    Approximate: footprints rasterised with ``all_touched`` inflate the built-up ratio, and touching
    buildings merge into one (fewer, larger buildings); a building's height is its tallest cell.
    """
    from scipy import ndimage

    obstacles = np.asarray(obstacles, dtype=float)
    built = obstacles > 0
    labels, count = ndimage.label(built, structure=np.ones((3, 3), dtype=bool))
    tops = np.asarray(ndimage.maximum(obstacles, labels, index=np.arange(1, count + 1))) if count else np.zeros(0)
    area_m2 = obstacles.size * cell_size**2
    mean, scale = _height_stats(tops.astype(float))
    return BuildingStatistics(
        built_up_ratio=float(built.mean()) if built.size else 0.0,
        buildings_per_km2=count / (area_m2 / 1e6),
        mean_height_m=mean,
        height_scale_m=scale,
        count=int(count),
    )
