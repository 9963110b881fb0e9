"""Ground risk of the risk-map layer ([model §4][model-risk]).

``R = P_event · P_impact · P_fatality`` for the ground cell under a cube, at the cube's
nominal altitude ``a(z) = z·ℓ``; ground safeness ``P_GS = 1 - R``.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import ArrayLike, NDArray

from bvlos.config.parameters import DroneProfile

#: Gravity used for the impact speed, m/s² (docs/model.md's worked example: v_imp = 18.444 m/s).
G = 9.81
#: Dalamagkidis fatality model constants, joules.
ALPHA_F = 1e6
BETA_F = 100.0


def event_probability(cell_size: float, drone: DroneProfile) -> float:
    """P_event = 1 - exp(-λ_f·ℓ/v): a failure while crossing one cell."""
    rate_per_s = drone.failure_rate_per_hour / 3600.0
    return float(-np.expm1(-rate_per_s * cell_size / drone.cruise_speed_mps))


def impact_probability(density: ArrayLike, drone: DroneProfile) -> NDArray[np.float64]:
    """P_impact = 1 - exp(-ρ·A_exp) for densities ρ in residents per m²."""
    return -np.expm1(-np.asarray(density, dtype=float) * drone.exposed_area_m2)


def fatality_probability(altitude: ArrayLike, drone: DroneProfile) -> NDArray[np.float64]:
    """P_fatality (Dalamagkidis) for a fall from ``altitude`` metres at cruise speed."""
    v_imp2 = drone.cruise_speed_mps**2 + 2.0 * G * np.asarray(altitude, dtype=float)
    energy = 0.5 * drone.mass_kg * v_imp2
    return 1.0 / (1.0 + np.sqrt(ALPHA_F / BETA_F) * (BETA_F / energy) ** (1.0 / (4.0 * drone.sheltering)))


def ground_risk(
    residents: NDArray[np.floating], cell_size: float, levels: int, drone: DroneProfile
) -> NDArray[np.float64]:
    """R per cube.

    Parameters
    ----------
    residents
        float, shape (m, n): residents per ground cell.
    cell_size
        ℓ, metres.
    levels
        h.

    Returns
    -------
    float64, shape (h, m, n): band ``z-1`` is R at level z.
    """
    density = np.asarray(residents, dtype=float) / cell_size**2
    p_impact = impact_probability(density, drone)
    p_fatal = fatality_probability(np.arange(1, levels + 1) * cell_size, drone)
    return event_probability(cell_size, drone) * p_impact[None, :, :] * p_fatal[:, None, None]
