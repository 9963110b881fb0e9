"""SORA ground risk: the intrinsic ground-risk class, and expected fatalities in real units.

**iGRC.** [`IGRC_TABLE`][bvlos.model.sora.IGRC_TABLE] is Table 2 of the JARUS SORA v2.5 Main Body
(JAR-DEL-SRM-SORA-MB-2.5, 2024), written out literally. Columns by maximum characteristic dimension *and* maximum speed
(the column is the first one whose dimension and speed both bound the aircraft's); rows by the maximum population
density of the operational area in people per km² (the controlled ground area, then ``< 5``, ``< 50``, ``< 500``,
``< 5,000``, ``< 50,000`` and ``> 50,000``); three cells of the last row are "not part of SORA". The note
to the table makes a UA of at most 250 g and at most 25 m/s iGRC 1 whatever the density.

casex 1.2.3 reproduces the older Annex F table (``AnnexFTables.iGRC_tables``, densities 0.25, 25, 250,
2,500, 25,000, 250,000 people/km²): its rows 25 … 25,000 equal SORA 2.5's rows ``< 50`` … ``< 50,000``, and
its 250,000 row equals ``> 50,000`` in the two columns SORA 2.5 keeps. They differ in the controlled ground
area (casex 1, 2, 3, 4, 5; SORA 2.5 1, 1, 2, 3, 3) and SORA 2.5's ``< 5`` row has no casex row.
[`raw_igrc`][bvlos.model.sora.raw_igrc] is Annex F's formula behind casex's table, for any critical area.

**Expected fatalities.** For a failure above ground cell c, the expected fatalities per flight hour are

``rate(c) = λ · Σ_k K[k] · ρ(c + k) · A_c · f(c + k)``

with λ the failures per flight hour, K the impact kernel of
[`bvlos.model.descent.impact_kernel`][bvlos.model.descent.impact_kernel] (weights summing to 1 on the cells around c), ρ
the population density (people per m²), A_c the critical area (m²) and f a per-cell fatality factor in [0, 1]: 1 when
A_c is already a lethal area (JARUS), or the Dalamagkidis probability of a fatality given a hit, with a sheltering
factor from the building coverage of the impact cell. A flight's expected fatalities are ``Σ rate(c) × hours spent above
c``.

**Sheltering from building coverage.** [`sheltering_from_coverage`][bvlos.model.sora.sheltering_from_coverage] maps the
fraction of the ground that buildings cover, β in [0, 1], linearly to Dalamagkidis' sheltering factor,
``p_s = 0.25 + 0.75·β``: open ground (β = 0) 0.25 (little shelter), built solid (β = 1) 1.0, and a
typical European urban block (β ≈ 1/3) gives the default of [model §4][model-risk] 0.5. The mapping is a modelling
choice, not from the literature; casex's ``obstacle_simulation`` instead estimates how much of the critical area
buildings cut off (Annex F keeps a fixed 0.6, which the JARUS critical area already includes).
"""

from __future__ import annotations

import logging
import math
from typing import Literal

import numpy as np
from numpy.typing import ArrayLike, NDArray

from bvlos.config.drones import Drone
from bvlos.errors import InputError
from bvlos.model.descent import (
    CriticalAreaModel,
    DescentMode,
    critical_area,
    descent_of,
    impact_kernel,
)
from bvlos.model.risk import ALPHA_F, BETA_F

log = logging.getLogger(__name__)

#: JARUS SORA v2.5 Main Body (JAR-DEL-SRM-SORA-MB-2.5, 2024), Table 2, column limits: maximum
#: characteristic dimension (m) and maximum speed (m/s) of the five columns.
IGRC_DIMENSION_LIMITS_M: tuple[float, ...] = (1.0, 3.0, 8.0, 20.0, 40.0)
IGRC_SPEED_LIMITS_MPS: tuple[float, ...] = (25.0, 35.0, 75.0, 120.0, 200.0)
#: The upper bounds (exclusive) of the density rows after the controlled ground area, people per km².
IGRC_DENSITY_LIMITS_PER_KM2: tuple[float, ...] = (5.0, 50.0, 500.0, 5_000.0, 50_000.0)
#: Table 2 itself; None is "not part of SORA".
IGRC_TABLE: tuple[tuple[int | None, ...], ...] = (
    #  1 m    3 m    8 m   20 m   40 m      max. characteristic dimension
    # 25 m/s 35 m/s 75 m/s 120 m/s 200 m/s  max. speed
    (1, 1, 2, 3, 3),  # controlled ground area
    (2, 3, 4, 5, 6),  # < 5 people/km²
    (3, 4, 5, 6, 7),  # < 50
    (4, 5, 6, 7, 8),  # < 500
    (5, 6, 7, 8, 9),  # < 5,000
    (6, 7, 8, 9, 10),  # < 50,000
    (7, 8, None, None, None),  # > 50,000
)
IGRC_ROW_LABELS: tuple[str, ...] = (
    "controlled ground area", "< 5", "< 50", "< 500", "< 5,000", "< 50,000", "> 50,000",
)  # fmt: skip
#: The note to Table 2: a UA of at most this mass and speed is iGRC 1.
IGRC_SMALL_MASS_KG = 0.25
IGRC_SMALL_SPEED_MPS = 25.0
#: Annex F's target level of safety, fatalities per flight hour (casex ``AnnexFParms.iGRC``).
TARGET_LEVEL_OF_SAFETY = 1e-6

FatalityFactor = Literal["dalamagkidis", "jarus"]
#: Kernels with more nonzero weights than this are applied by FFT convolution instead of shifted sums.
DIRECT_KERNEL_WEIGHTS = 400


def igrc_column(characteristic_dimension_m: float, max_speed_mps: float) -> int:
    """The column (0..4) of SORA 2.5 Table 2: the first whose dimension and speed limits both hold.

    Raises
    ------
    InputError
        when the aircraft is larger than 40 m or faster than 200 m/s (outside the table), or a value is not
        a positive number.
    """
    dim, speed = float(characteristic_dimension_m), float(max_speed_mps)
    if not (math.isfinite(dim) and dim > 0 and math.isfinite(speed) and speed > 0):
        raise InputError(
            f"iGRC: characteristic dimension {characteristic_dimension_m!r} m and max speed {max_speed_mps!r} m/s "
            "must be positive numbers"
        )
    if dim > IGRC_DIMENSION_LIMITS_M[-1] or speed > IGRC_SPEED_LIMITS_MPS[-1]:
        raise InputError(
            f"iGRC: a drone of {dim:g} m and {speed:g} m/s is outside SORA 2.5 Table 2 "
            f"(at most {IGRC_DIMENSION_LIMITS_M[-1]:g} m and {IGRC_SPEED_LIMITS_MPS[-1]:g} m/s)"
        )
    by_dim = int(np.searchsorted(IGRC_DIMENSION_LIMITS_M, dim, side="left"))
    by_speed = int(np.searchsorted(IGRC_SPEED_LIMITS_MPS, speed, side="left"))
    return max(by_dim, by_speed)


def igrc(
    characteristic_dimension_m: float,
    max_speed_mps: float,
    population_density_per_km2: ArrayLike,
    *,
    controlled_ground_area: ArrayLike = False,
    mass_kg: float | None = None,
) -> NDArray[np.int64]:
    """Intrinsic ground-risk class, SORA 2.5 Table 2, for every density.

    Parameters
    ----------
    characteristic_dimension_m, max_speed_mps
        the drone (m, m/s); they pick the column.
    population_density_per_km2
        people per km², any shape; ``< 5`` is the row for densities below 5, 5 itself is in ``< 50``, and so
        on; 50,000 and above is ``> 50,000``.
    controlled_ground_area
        bool, broadcast with the densities: where true the controlled-ground-area row is used.
    mass_kg
        the drone's mass; at most 0.25 kg with a max speed of at most 25 m/s gives iGRC 1 everywhere.

    Returns
    -------
    int64 array of the broadcast shape of the densities and ``controlled_ground_area``.

    Raises
    ------
    InputError
        drone outside the table (over 40 m or 200 m/s); a negative or non-finite density; a density of 50,000
        people/km² or more for a drone of the 8 m column or larger ("not part of SORA").
    """
    col = igrc_column(characteristic_dimension_m, max_speed_mps)
    density = np.asarray(population_density_per_km2, dtype=np.float64)
    controlled = np.asarray(controlled_ground_area, dtype=bool)
    density, controlled = np.broadcast_arrays(density, controlled)
    if not np.all(np.isfinite(density)) or np.any(density < 0):
        bad = density[~np.isfinite(density) | (density < 0)]
        raise InputError(f"iGRC: population densities must be finite and >= 0 people/km²; got {bad[:5].tolist()}")
    if mass_kg is not None and mass_kg <= IGRC_SMALL_MASS_KG and max_speed_mps <= IGRC_SMALL_SPEED_MPS:
        return np.ones(density.shape, dtype=np.int64)
    row = np.searchsorted(IGRC_DENSITY_LIMITS_PER_KM2, density, side="right") + 1
    row = np.where(controlled, 0, row)
    column = np.array([IGRC_TABLE[r][col] if IGRC_TABLE[r][col] is not None else -1 for r in range(7)])
    out = column[row].astype(np.int64)
    if np.any(out < 0):
        n = int(np.count_nonzero(out < 0))
        raise InputError(
            f"iGRC: {n:,} cell(s) have {IGRC_DENSITY_LIMITS_PER_KM2[-1]:,.0f} people/km² or more (max "
            f"{float(density[out < 0].max()):,.0f}); a drone of {characteristic_dimension_m:g} m and "
            f"{max_speed_mps:g} m/s is not part of SORA there (SORA 2.5 Table 2)"
        )
    return out


def raw_igrc(
    population_density_per_km2: ArrayLike,
    critical_area_m2: ArrayLike,
    *,
    target_level_of_safety: float = TARGET_LEVEL_OF_SAFETY,
    conservative_compensation: bool = False,
) -> tuple[NDArray[np.int64], NDArray[np.float64]]:
    """Annex F's iGRC from a density and a critical area (casex ``AnnexFParms.iGRC``), broadcast.

    ``raw = 1 - log10(TLOS / (ρ·10⁻⁶·A_c))``, less 0.3 with ``conservative_compensation``, rounded to one
    decimal; the class is ``ceil(raw)``.

    Returns
    -------
    (int64 array, float64 array)
        the class and the raw value, of the broadcast shape. Densities must be positive.
    """
    rho = np.asarray(population_density_per_km2, dtype=np.float64)
    area = np.asarray(critical_area_m2, dtype=np.float64)
    if np.any(rho <= 0) or np.any(area <= 0):
        raise ValueError("raw_igrc: population_density_per_km2 and critical_area_m2 must be positive")
    raw = 1.0 - np.log10(target_level_of_safety / (rho * 1e-6 * area))
    if conservative_compensation:
        raw = raw - 0.3
    raw = np.round(raw * 10.0) / 10.0
    return np.ceil(raw).astype(np.int64), raw


def sheltering_from_coverage(
    coverage: ArrayLike, *, open_ground: float = 0.25, full_cover: float = 1.0
) -> NDArray[np.float64]:
    """Dalamagkidis' sheltering factor from building coverage: ``open_ground + (full_cover - open_ground)·β``.

    Parameters
    ----------
    coverage
        β, the fraction of the ground (of the impact cell, or around it) covered by buildings, in [0, 1].

    Returns
    -------
    float64, the shape of ``coverage``: p_s in (0, 1]. β = 1/3 gives 0.5 with the defaults.
    """
    beta = np.asarray(coverage, dtype=np.float64)
    if np.any(~np.isfinite(beta)) or np.any(beta < 0) or np.any(beta > 1):
        raise ValueError("sheltering_from_coverage: coverage must be in [0, 1]")
    if not 0.0 < open_ground <= full_cover <= 1.0:
        raise ValueError("sheltering_from_coverage: need 0 < open_ground <= full_cover <= 1")
    return open_ground + (full_cover - open_ground) * beta


def fatality_probability_from_energy(impact_energy_j: ArrayLike, sheltering: ArrayLike) -> NDArray[np.float64]:
    """Dalamagkidis: ``1 / (1 + sqrt(α/β)·(β/E)^(1/(4·p_s)))``, α = 10⁶ J, β = 100 J ([model §4][model-risk]),
    broadcast."""
    energy = np.asarray(impact_energy_j, dtype=np.float64)
    p_s = np.asarray(sheltering, dtype=np.float64)
    if np.any(energy <= 0) or np.any(p_s <= 0) or np.any(p_s > 1):
        raise ValueError("fatality_probability_from_energy: energy must be positive and sheltering in (0, 1]")
    return 1.0 / (1.0 + np.sqrt(ALPHA_F / BETA_F) * (BETA_F / energy) ** (1.0 / (4.0 * p_s)))


def _correlate(field: NDArray[np.float64], kernel: NDArray[np.float64]) -> NDArray[np.float64]:
    """``out[y, x] = Σ K[r+dy, r+dx] · field[y+dy, x+dx]``, zero outside the grid.

    Shifted sums (exact) for kernels of up to [`DIRECT_KERNEL_WEIGHTS`][bvlos.model.sora.DIRECT_KERNEL_WEIGHTS] nonzero
    weights; an FFT convolution (relative error ~1e-12, clipped at 0) for larger rings.
    """
    m, n = field.shape
    r = kernel.shape[0] // 2
    ky, kx = np.nonzero(kernel)
    if ky.size > DIRECT_KERNEL_WEIGHTS:
        from scipy.signal import fftconvolve

        return np.maximum(fftconvolve(field, kernel[::-1, ::-1], mode="same"), 0.0)
    out = np.zeros((m, n), dtype=np.float64)
    for iy, ix in zip(ky.tolist(), kx.tolist(), strict=True):
        dy, dx = iy - r, ix - r
        if abs(dy) >= m or abs(dx) >= n:
            continue
        src_y, dst_y = slice(max(0, dy), m + min(0, dy)), slice(max(0, -dy), m - max(0, dy))
        src_x, dst_x = slice(max(0, dx), n + min(0, dx)), slice(max(0, -dx), n - max(0, dx))
        out[dst_y, dst_x] += kernel[iy, ix] * field[src_y, src_x]
    return out


def fatality_rate_per_hour(
    population_density_per_m2: ArrayLike,
    critical_area_m2: float,
    failure_rate_per_hour: float,
    kernel: ArrayLike,
    *,
    fatality_factor: ArrayLike = 1.0,
) -> NDArray[np.float64]:
    """Expected fatalities per flight hour for a drone above each ground cell.

    ``rate[y, x] = λ · Σ_k K[k] · (ρ · A_c · f)[(y, x) + k]``: the kernel spreads the impact of a failure above
    (x, y) over the cells around it; population outside the grid counts as 0.

    Parameters
    ----------
    population_density_per_m2
        float, shape (m, n): people per m² (residents of a cell / ℓ²).
    critical_area_m2
        A_c, m² ([`bvlos.model.descent.critical_area`][bvlos.model.descent.critical_area] at the descent's impact speed
        and angle).
    failure_rate_per_hour
        λ, failures per flight hour.
    kernel
        float, shape (2r+1, 2r+1), summing to 1
        ([`bvlos.model.descent.impact_kernel`][bvlos.model.descent.impact_kernel]).
    fatality_factor
        scalar or float shape (m, n) in [0, 1], at the impact cell: 1 when A_c is a lethal area (JARUS), or
        [`fatality_probability_from_energy`][bvlos.model.sora.fatality_probability_from_energy] with
        [`sheltering_from_coverage`][bvlos.model.sora.sheltering_from_coverage].

    Returns
    -------
    float64, shape (m, n): fatalities per flight hour.

    Notes
    -----
    Cost O(m·n·k) for k nonzero kernel weights (shifted array sums). With the population at least r cells
    from the edges, ``rate.sum() == λ·A_c·Σ(ρ·f)`` (the kernel conserves it).
    """
    rho = np.asarray(population_density_per_m2, dtype=np.float64)
    k = np.asarray(kernel, dtype=np.float64)
    if rho.ndim != 2:
        raise ValueError(f"fatality_rate_per_hour: population density must be 2-D (m, n); got shape {rho.shape}")
    if k.ndim != 2 or k.shape[0] != k.shape[1] or k.shape[0] % 2 != 1:
        raise ValueError(f"fatality_rate_per_hour: kernel must be square of odd side; got shape {k.shape}")
    if np.any(k < 0) or not math.isclose(float(k.sum()), 1.0, rel_tol=0, abs_tol=1e-9):
        raise ValueError(f"fatality_rate_per_hour: kernel weights must be >= 0 and sum to 1; sum {k.sum()!r}")
    if np.any(rho < 0) or not np.all(np.isfinite(rho)):
        raise ValueError("fatality_rate_per_hour: population density must be finite and >= 0")
    if critical_area_m2 < 0 or failure_rate_per_hour < 0:
        raise ValueError("fatality_rate_per_hour: critical_area_m2 and failure_rate_per_hour must be >= 0")
    f = np.broadcast_to(np.asarray(fatality_factor, dtype=np.float64), rho.shape)
    if np.any(f < 0) or np.any(f > 1):
        raise ValueError("fatality_rate_per_hour: fatality_factor must be in [0, 1]")
    return failure_rate_per_hour * _correlate(rho * critical_area_m2 * f, k)


def expected_fatalities(rate_per_hour: ArrayLike, x: ArrayLike, y: ArrayLike, seconds: ArrayLike) -> float:
    """Expected fatalities of a flight: ``Σ rate[y_i, x_i] · seconds_i / 3600``.

    Parameters
    ----------
    rate_per_hour
        float, shape (m, n) (one level of [`fatality_rate_by_level`][bvlos.model.sora.fatality_rate_by_level], or
        [`fatality_rate_per_hour`][bvlos.model.sora.fatality_rate_per_hour]).
    x, y
        int, shape (k,): columns and rows of the cells flown (a cell may repeat).
    seconds
        float, shape (k,): time spent above each, s.
    """
    rate = np.asarray(rate_per_hour, dtype=np.float64)
    xs, ys = np.asarray(x, dtype=np.int64), np.asarray(y, dtype=np.int64)
    t = np.asarray(seconds, dtype=np.float64)
    if rate.ndim != 2 or xs.shape != ys.shape or xs.shape != t.shape or xs.ndim != 1:
        raise ValueError("expected_fatalities: rate must be (m, n); x, y and seconds of one shape (k,)")
    m, n = rate.shape
    if np.any((xs < 0) | (xs >= n) | (ys < 0) | (ys >= m)):
        raise ValueError(f"expected_fatalities: a cell lies outside the grid of {n} x {m} cells")
    if np.any(t < 0):
        raise ValueError("expected_fatalities: seconds must be >= 0")
    return float(np.sum(rate[ys, xs] * t) / 3600.0)


def fatality_rate_by_level(
    residents: ArrayLike,
    cell_size: float,
    levels: int,
    drone: Drone,
    *,
    coverage: ArrayLike | None = None,
    descent: DescentMode | None = None,
    model: CriticalAreaModel | Literal["exposed"] = "JARUS",
    fatality: FatalityFactor = "dalamagkidis",
    heading_deg: float | None = None,
    heading_spread_deg: float = 180.0,
    wind_mps: tuple[float, float] = (0.0, 0.0),
) -> NDArray[np.float64]:
    """Expected fatalities per flight hour above every ground cell at every level z = 1..h (altitude z·ℓ).

    For each level: the drone's descent from ``z·ℓ`` metres
    ([`bvlos.model.descent.descent_of`][bvlos.model.descent.descent_of]), the
    critical area at its impact speed and angle (``model``; ``"exposed"`` is the paper's exposed area
    ``drone.effective_exposed_area_m2``), the impact kernel of its horizontal distance (headings as
    [`impact_kernel`][bvlos.model.descent.impact_kernel], the wind ``wind_mps`` (east, north) times the descent time),
    and the fatality factor: ``"dalamagkidis"`` is P_fatality at the impact energy with the sheltering of
    [`sheltering_from_coverage`][bvlos.model.sora.sheltering_from_coverage] (0.5 everywhere without ``coverage``),
    ``"jarus"`` is 1.

    Parameters
    ----------
    residents
        float, shape (m, n): residents per ground cell.
    coverage
        float, shape (m, n), building coverage fraction of each cell in [0, 1], or None.

    Returns
    -------
    float64, shape (h, m, n): band ``z-1`` is level z, fatalities per flight hour.
    """
    pop = np.asarray(residents, dtype=np.float64)
    if pop.ndim != 2:
        raise ValueError(f"fatality_rate_by_level: residents must be 2-D (m, n); got shape {pop.shape}")
    if levels < 1 or cell_size <= 0:
        raise ValueError("fatality_rate_by_level: levels must be >= 1 and cell_size positive")
    density = pop / cell_size**2
    sheltering = sheltering_from_coverage(coverage) if coverage is not None else np.full(pop.shape, 0.5)
    if sheltering.shape != pop.shape:
        raise ValueError(f"fatality_rate_by_level: coverage shape {sheltering.shape} != residents {pop.shape}")
    if fatality not in ("dalamagkidis", "jarus"):
        raise ValueError(f"fatality_rate_by_level: fatality = {fatality!r}: expected 'dalamagkidis' or 'jarus'")
    altitudes = np.arange(1, levels + 1, dtype=np.float64) * cell_size
    d = descent_of(drone, altitudes, mode=descent)
    if model == "exposed":
        areas = np.full(levels, drone.effective_exposed_area_m2)
    else:
        areas = critical_area(
            drone.characteristic_dimension_m, drone.mass_kg, d.impact_speed_mps, d.impact_angle_deg, model=model
        ).area_m2
    out = np.empty((levels, *pop.shape), dtype=np.float64)
    for i in range(levels):
        t = float(d.time_s[i])
        kernel = impact_kernel(
            float(d.distance_m[i]),
            cell_size,
            heading_deg=heading_deg,
            heading_spread_deg=heading_spread_deg,
            wind_shift_m=(wind_mps[0] * t, wind_mps[1] * t),
        )
        if fatality == "dalamagkidis":
            energy = 0.5 * drone.mass_kg * float(d.impact_speed_mps[i]) ** 2
            factor: NDArray[np.float64] | float = fatality_probability_from_energy(energy, sheltering)
        else:
            factor = 1.0
        out[i] = fatality_rate_per_hour(density, float(areas[i]), drone.failure_rate_per_hour, kernel,
                                        fatality_factor=factor)  # fmt: skip
    log.debug("fatality rates for %d levels of %d x %d cells (%s)", levels, pop.shape[1], pop.shape[0], drone.name)
    return out


def building_coverage(obstacles: ArrayLike, cell_size: float, radius_m: float) -> NDArray[np.float64]:
    """Fraction of the ground cells with an obstacle in the square window around each cell.

    The window is ``(2r+1) × (2r+1)`` cells, ``r = round(radius_m / ℓ)``, clipped at the grid's edges (the
    fraction is over the window's cells inside the grid). With the obstacle layer (tallest top per cell,
    rasterised ``all_touched``) this is the building coverage β that
    [`sheltering_from_coverage`][bvlos.model.sora.sheltering_from_coverage] maps to a sheltering factor; ``all_touched``
    counts a cell a footprint only touches, so β is an upper bound.

    Parameters
    ----------
    obstacles
        float, shape (m, n): obstacle top per ground cell, metres (0 = none).
    cell_size
        ℓ, metres.
    radius_m
        half-width of the window, metres, ``>= 0`` (0: the cell itself).

    Returns
    -------
    float64, shape (m, n), in [0, 1].
    """
    covered = np.asarray(obstacles, dtype=np.float64)
    if covered.ndim != 2:
        raise ValueError(f"building_coverage: obstacles must be 2-D (m, n); got shape {covered.shape}")
    if not (cell_size > 0 and math.isfinite(radius_m) and radius_m >= 0):
        raise ValueError("building_coverage: cell_size must be positive and radius_m a number >= 0")
    covered = (covered > 0).astype(np.float64)
    r = int(round(radius_m / cell_size))
    if r == 0:
        return covered
    m, n = covered.shape

    def box_sum(a: NDArray[np.float64]) -> NDArray[np.float64]:
        s = np.zeros((m + 1, n + 1))
        s[1:, 1:] = a.cumsum(axis=0).cumsum(axis=1)
        y0, y1 = np.clip(np.arange(m) - r, 0, m), np.clip(np.arange(m) + r + 1, 0, m)
        x0, x1 = np.clip(np.arange(n) - r, 0, n), np.clip(np.arange(n) + r + 1, 0, n)
        return s[y1][:, x1] - s[y0][:, x1] - s[y1][:, x0] + s[y0][:, x0]

    return np.clip(box_sum(covered) / box_sum(np.ones((m, n))), 0.0, 1.0)
