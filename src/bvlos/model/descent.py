"""Descent after a failure, the critical (lethal) area of the impact, and where the impact falls.

The models follow ``casex`` (the JARUS WG-6 implementation of SORA Annex F, PyPI ``casex``), re-implemented
here with numpy broadcasting over every numeric argument; the tests hold them to casex 1.2.3 for scalar
inputs (casex's own array paths use ``np.float``, gone since numpy 1.24).

- [`ballistic_descent`][bvlos.model.descent.ballistic_descent]: casex
  ``BallisticDescent2ndOrderDragApproximation.compute_ballistic_distance``, the second-order drag approximation of la
  Cour-Harbo (2021). casex returns the impact angle in radians although its docstring says degrees; here it is degrees.
- [`vertical_fall`][bvlos.model.descent.vertical_fall]: the paper preset ([model §4][model-risk]): ``v_imp = sqrt(v² +
  2·g·a)``, the impact in the cell below.
- [`glide_descent`][bvlos.model.descent.glide_descent]: an unpowered glide at a fixed glide ratio and glide speed.
- [`parachute_descent`][bvlos.model.descent.parachute_descent]: a steady vertical descent under canopy.
- [`critical_area`][bvlos.model.descent.critical_area]: casex ``CriticalAreaModels.critical_area``. The JARUS model is
  casex 1.2.3's exactly (half-disc ends, 290 J lethal energy doubled for aircraft of 1 m or less, no slide for those,
  Annex F's obstacle reduction 0.6 for 1 m < width < 40 m). casex 1.2.3 dropped the RCC, RTI, FAA and NAWCAD models;
  they are casex 1.1.11's (the last release that had them).
- [`impact_kernel`][bvlos.model.descent.impact_kernel]: the spread of the impact point over ground cells around the cell
  below the failure.

Units: SI throughout (kg, m, s, m/s); angles in degrees, 90 = vertical impact; air density 1.225 kg/m³ and
g = 9.81 m/s² (casex ``constants``; the same g as [`bvlos.model.risk`][bvlos.model.risk]).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Literal

import numpy as np
from numpy.typing import ArrayLike, NDArray

from bvlos.config.drones import PERSON_RADIUS_M, Drone
from bvlos.config.risk import CRITICAL_AREA_MODELS
from bvlos.model.risk import G

#: Density of air at sea level, kg/m³ (casex ``constants.AIR_DENSITY``).
AIR_DENSITY = 1.225
#: Height above ground at which a descending aircraft can first hit a standing person, m (casex, Annex F).
PERSON_HEIGHT_M = 1.8
#: Lethal kinetic energy of Annex F, J (casex ``AnnexFParms.lethal_kinetic_energy``).
LETHAL_KINETIC_ENERGY_J = 290.0
#: Annex F's obstacle reduction of the critical area, for 1 m < width < 40 m.
OBSTACLE_REDUCTION_FACTOR = 0.6
#: Annex F's friction coefficient between a sliding aircraft and the ground.
ANNEX_F_FRICTION_COEFFICIENT = 0.65
#: casex ``AircraftSpecs`` defaults: friction coefficient and coefficient of restitution.
DEFAULT_FRICTION_COEFFICIENT = 0.6
DEFAULT_COEFFICIENT_OF_RESTITUTION = 0.7
#: NAWCAD's lethal kinetic energy, 54 ft·lb in J (casex ``Conversion.ftlb_to_J(54)``).
NAWCAD_LETHAL_KINETIC_ENERGY_J = 54 * 1.355818
#: FAA's ratio of secondary to primary debris field (FAA 2011, table 6-5 median; casex's default).
FAA_DEBRIS_RATIO = 4.36

#: Friction coefficients of casex ``FrictionCoefficients`` (aircraft material, ground): guidance only,
#: "drawn from a variety of sources of unconfirmed reliability" (casex). Combinations casex lacks are absent.
FRICTION_COEFFICIENTS: dict[tuple[str, str], float] = {
    ("glassfiber", "concrete"): 0.2,
    ("glassfiber", "grass"): 0.15,
    ("aluminum", "concrete"): 0.4,
    ("steel", "concrete"): 0.45,
    ("steel", "sand"): 0.2,
    ("steel", "soil"): 0.4,
    ("wood", "concrete"): 0.6,
    ("rubber", "concrete"): 0.7,
    ("rubber", "asphalt"): 0.9,
    ("rubber", "grass"): 0.35,
    ("rubber", "sand"): 0.5,
}

#: Energy density (MJ per litre, or per kg for batteries and gases) and mass density (kg/L) of fuels,
#: from casex ``ExplosionModels.TNT_equivalent_mass``; TNT is 4.184 MJ/kg.
FUELS: dict[str, tuple[float, float]] = {
    "gasoline": (46.4, 0.75),
    "diesel": (45.6, 0.83),
    "jeta1": (43.0, 0.80),
    "avgas": (44.7, 0.69),
    "methanol": (19.0, 0.79),
    "liquid_hydrogen": (142.0, 1.0),
    "liquid_butane": (27.8, 1.0),
    "life": (1.8, 1.0),
    "lion": (0.8, 1.0),
}
TNT_ENERGY_DENSITY_MJ_PER_KG = 4.184

CriticalAreaModel = Literal["RCC", "RTI", "FAA", "NAWCAD", "JARUS"]
DescentMode = Literal["ballistic", "glide", "parachute", "vertical"]


@dataclass(frozen=True)
class Descent:
    """Where and how a descent ends. Every field is float64 of the broadcast shape of the inputs.

    Attributes
    ----------
    time_s
        time from the failure to impact, s.
    distance_m
        horizontal distance from the failure point to the impact, m.
    impact_speed_mps
        speed at impact, m/s.
    impact_angle_deg
        angle of the velocity at impact below the horizontal, degrees (90 = vertical).
    velocity_x_mps, velocity_y_mps
        horizontal and (downward) vertical components of the impact velocity, m/s.
    """

    time_s: NDArray[np.float64]
    distance_m: NDArray[np.float64]
    impact_speed_mps: NDArray[np.float64]
    impact_angle_deg: NDArray[np.float64]
    velocity_x_mps: NDArray[np.float64]
    velocity_y_mps: NDArray[np.float64]


def _floats(*values: ArrayLike) -> list[NDArray[np.float64]]:
    arrays = np.broadcast_arrays(*[np.asarray(v, dtype=np.float64) for v in values])
    return [np.array(a, dtype=np.float64) for a in arrays]


def terminal_velocity(
    mass_kg: ArrayLike, drag_coefficient: ArrayLike, frontal_area_m2: ArrayLike
) -> NDArray[np.float64]:
    """Terminal velocity of a free fall, ``sqrt(2·m·g / (ρ·A·C_d))``, m/s (casex ``AircraftSpecs``)."""
    m, cd, area = _floats(mass_kg, drag_coefficient, frontal_area_m2)
    return np.sqrt(2.0 * m * G / AIR_DENSITY / area / cd)


def ballistic_descent(
    mass_kg: ArrayLike,
    drag_coefficient: ArrayLike,
    frontal_area_m2: ArrayLike,
    altitude_m: ArrayLike,
    velocity_x_mps: ArrayLike,
    velocity_down_mps: ArrayLike = 0.0,
) -> Descent:
    """Ballistic descent with quadratic drag (casex ``BallisticDescent2ndOrderDragApproximation``).

    Parameters
    ----------
    mass_kg, drag_coefficient, frontal_area_m2
        the aircraft (kg, -, m²); broadcast with the rest.
    altitude_m
        height above the impact ground at the failure, m.
    velocity_x_mps
        horizontal speed at the failure, m/s, ``>= 0``.
    velocity_down_mps
        vertical speed at the failure, m/s, positive downwards (negative while climbing); at most the
        horizontal speed and below the terminal velocity (casex's domain).

    Returns
    -------
    Descent
        float64 arrays of the broadcast shape.

    Raises
    ------
    ValueError
        for inputs outside casex's domain (negative horizontal speed, vertical speed above the horizontal
        one or above the terminal velocity, non-positive mass, drag or area, negative altitude).

    Notes
    -----
    The formulas are la Cour-Harbo's (2021) approximation as casex writes them: the horizontal motion has
    drag until the vertical speed overtakes the horizontal one (time ``t_c``), then follows the vertical
    motion's hyperbolic solution. Cost: a few dozen element-wise operations per input.
    """
    m, cd, area, alt, vx, vy = _floats(
        mass_kg, drag_coefficient, frontal_area_m2, altitude_m, velocity_x_mps, velocity_down_mps
    )
    if np.any(m <= 0) or np.any(cd <= 0) or np.any(area <= 0):
        raise ValueError("ballistic_descent: mass_kg, drag_coefficient and frontal_area_m2 must be positive")
    if np.any(alt < 0) or not np.all(np.isfinite(alt)):
        raise ValueError("ballistic_descent: altitude_m must be finite and >= 0")
    if np.any(vx < 0):
        raise ValueError("ballistic_descent: velocity_x_mps must be >= 0 (casex's domain)")
    if np.any(vx < vy):
        raise ValueError("ballistic_descent: velocity_down_mps must not exceed velocity_x_mps (casex's domain)")
    c = 0.5 * area * AIR_DENSITY * cd
    gamma = np.sqrt(m * G / c)
    if np.any(vy >= gamma):
        raise ValueError("ballistic_descent: velocity_down_mps must be below the terminal velocity")
    k = m / c  # the drag length m/c, metres

    vy_down0 = np.where(vy < 0, 0.0, vy)
    vy_up0 = np.where(vy >= 0, 0.0, vy)
    h_d = np.arctanh(vy_down0 / gamma)
    g_d = -0.5 * np.log(1.0 - vy_down0**2 / gamma**2)

    def x_before(t: NDArray[np.float64], v0: NDArray[np.float64]) -> NDArray[np.float64]:
        return k * np.log(1.0 + v0 * t / k)

    def vx_before(t: NDArray[np.float64], v0: NDArray[np.float64]) -> NDArray[np.float64]:
        return v0 / (1.0 + (t * v0) / k)

    def vy_down(t: NDArray[np.float64], hd: NDArray[np.float64]) -> NDArray[np.float64]:
        return gamma * np.tanh(G * t / gamma + hd)

    t_top = -gamma / G * np.arctan(vy_up0 / gamma)
    x1 = x_before(t_top, vx)
    t_c = (m * (G * t_top - gamma * h_d + vx * (1.0 + (h_d - G / gamma * t_top) ** 2))) / (
        m * G + vx * c * (G * t_top - gamma * h_d)
    )
    t_c = np.where(t_c < 0, np.inf, t_c)  # casex: the continued fraction can go haywire in extreme cases
    y_top = -0.5 * np.log(1.0 + vy_up0**2 / gamma**2) * k
    t_drop = gamma / G * (np.arccosh(np.exp((alt - y_top) / k + g_d)) - h_d)
    t_i = t_top + t_drop
    vx_top = vx_before(t_top, vx)
    x2 = x_before(np.minimum(t_i, t_c) - t_top, vx_top)
    vx_c = vx_before(t_c, vx)
    vy_c = np.minimum(gamma * 0.999, vy_down(t_c - t_top, h_d))
    h_dc = np.arctanh(vy_c / gamma)
    g_dc = -0.5 * np.log(1.0 - vy_c**2 / gamma**2)
    after = np.maximum(0.0, t_i - t_c)
    x3 = vx_c * np.exp(g_dc) * gamma / G * (np.arctan(np.sinh(G * after / gamma + h_dc)) - np.arcsin(vy_c / gamma))
    v_tx = np.where(
        t_i > t_c,
        vx_c * np.exp(g_dc) / np.cosh(G * (t_i - t_c) / gamma + h_dc),
        vx_before(t_i, vx),
    )
    v_ty = vy_down(t_i - t_top, h_d)
    return Descent(
        time_s=t_i,
        distance_m=x1 + x2 + x3,
        impact_speed_mps=np.sqrt(v_tx**2 + v_ty**2),
        impact_angle_deg=np.degrees(np.arctan2(v_ty, v_tx)),
        velocity_x_mps=v_tx,
        velocity_y_mps=v_ty,
    )


def vertical_fall(altitude_m: ArrayLike, speed_mps: ArrayLike) -> Descent:
    """The paper preset ([model §4][model-risk]): impact speed ``sqrt(v² + 2·g·a)``, the impact in the cell below.

    The impact speed is that of a drag-free fall from ``a`` metres starting at ``v`` m/s, exactly as
    [`bvlos.model.risk.fatality_probability`][bvlos.model.risk.fatality_probability] computes it; the time is that of
    the drag-free vertical fall, ``sqrt(2a/g)``; the horizontal distance is 0 by the paper's convention (the cell
    below); the angle is that of the drag-free velocity, ``atan2(sqrt(2ga), v)``.
    """
    a, v = _floats(altitude_m, speed_mps)
    if np.any(a < 0) or np.any(v < 0):
        raise ValueError("vertical_fall: altitude_m and speed_mps must be >= 0")
    v_down = np.sqrt(2.0 * G * a)
    return Descent(
        time_s=np.sqrt(2.0 * a / G),
        distance_m=np.zeros_like(a),
        impact_speed_mps=np.sqrt(v**2 + 2.0 * G * a),
        impact_angle_deg=np.degrees(np.arctan2(v_down, v)),
        velocity_x_mps=v.copy(),
        velocity_y_mps=v_down,
    )


def glide_descent(altitude_m: ArrayLike, glide_ratio: ArrayLike, glide_speed_mps: ArrayLike) -> Descent:
    """An unpowered glide: distance ``glide_ratio × altitude`` at the glide speed, angle ``atan(1/ratio)``.

    The speed along the path is the glide speed throughout (the glide is steady); its horizontal part is
    ``ratio / sqrt(ratio² + 1) × speed`` (casex ``horizontal_speed_from_ratio``) and the impact angle is
    casex's ``glide_angle_from_glide_ratio``.
    """
    a, ratio, v = _floats(altitude_m, glide_ratio, glide_speed_mps)
    if np.any(a < 0) or np.any(ratio <= 0) or np.any(v <= 0):
        raise ValueError("glide_descent: altitude_m must be >= 0, glide_ratio and glide_speed_mps positive")
    norm = np.sqrt(ratio**2 + 1.0)
    vx = ratio / norm * v
    vy = v / norm
    return Descent(
        time_s=a / vy,
        distance_m=ratio * a,
        impact_speed_mps=v.copy(),
        impact_angle_deg=np.degrees(np.arctan2(1.0, ratio)),
        velocity_x_mps=vx,
        velocity_y_mps=vy,
    )


def parachute_descent(altitude_m: ArrayLike, descent_speed_mps: ArrayLike) -> Descent:
    """A steady vertical descent under canopy at ``descent_speed_mps`` (no wind: add the drift in the kernel).

    The deployment (the fall before the canopy opens) is not modelled: a minimum altitude should cover it.
    """
    a, v = _floats(altitude_m, descent_speed_mps)
    if np.any(a < 0) or np.any(v <= 0):
        raise ValueError("parachute_descent: altitude_m must be >= 0 and descent_speed_mps positive")
    return Descent(
        time_s=a / v,
        distance_m=np.zeros_like(a),
        impact_speed_mps=v.copy(),
        impact_angle_deg=np.full_like(a, 90.0),
        velocity_x_mps=np.zeros_like(a),
        velocity_y_mps=v.copy(),
    )


def descent_of(drone: Drone, altitude_m: ArrayLike, *, mode: DescentMode | None = None) -> Descent:
    """The descent of ``drone`` failing at ``altitude_m`` in level flight at cruise speed.

    ``mode`` None picks the drone's own: ``"parachute"`` when one is fitted, ``"glide"`` for a fixed wing,
    ``"ballistic"`` otherwise. ``"vertical"`` is the paper preset.
    """
    if mode is None:
        mode = "parachute" if drone.parachute else ("glide" if drone.kind == "fixed_wing" else "ballistic")
    if mode == "ballistic":
        return ballistic_descent(
            drone.mass_kg, drone.drag_coefficient, drone.frontal_area_m2, altitude_m, drone.cruise_speed_mps, 0.0
        )
    if mode == "glide":
        if drone.glide_ratio is None:
            raise ValueError(f"descent_of: drone {drone.name!r} has no glide_ratio for mode 'glide'")
        return glide_descent(altitude_m, drone.glide_ratio, drone.effective_glide_speed_mps)
    if mode == "parachute":
        if drone.parachute_descent_speed_mps is None:
            raise ValueError(f"descent_of: drone {drone.name!r} has no parachute_descent_speed_mps")
        return parachute_descent(altitude_m, drone.parachute_descent_speed_mps)
    if mode == "vertical":
        return vertical_fall(altitude_m, drone.cruise_speed_mps)
    raise ValueError(f"descent_of: mode = {mode!r}: expected 'ballistic', 'glide', 'parachute' or 'vertical'")


# --------------------------------------------------------------------------- critical area


@dataclass(frozen=True)
class CriticalArea:
    """The critical area of one impact and its parts (casex ``critical_area``'s returns), float64 arrays.

    Attributes
    ----------
    area_m2
        the critical area: inert part + deflagration - their overlap, m².
    glide_area_m2, slide_area_m2
        the parts from the glide through person height and from the slide/skid after impact, m².
    inert_area_m2
        ``glide_area_m2 + slide_area_m2``.
    deflagration_area_m2
        fireball or thermal lethal area of the fuel, m² (0 without fuel).
    glide_distance_m
        horizontal distance over which the aircraft descends through person height (JARUS: after the
        obstacle reduction, as casex returns it), m.
    slide_distance_m
        lethal slide distance (JARUS, NAWCAD) or slide distance to rest (RCC, RTI), m; 0 for FAA.
    velocity_min_kill_mps
        speed below which the slide is no longer lethal (JARUS, NAWCAD; 0 otherwise), m/s.
    t_safe_s
        time from impact until the slide is no longer lethal (JARUS, NAWCAD; 0 otherwise), s.
    """

    area_m2: NDArray[np.float64]
    glide_area_m2: NDArray[np.float64]
    slide_area_m2: NDArray[np.float64]
    inert_area_m2: NDArray[np.float64]
    deflagration_area_m2: NDArray[np.float64]
    glide_distance_m: NDArray[np.float64]
    slide_distance_m: NDArray[np.float64]
    velocity_min_kill_mps: NDArray[np.float64]
    t_safe_s: NDArray[np.float64]


def coefficient_of_restitution_from_impact_angle(impact_angle_deg: ArrayLike) -> NDArray[np.float64]:
    """Annex F's coefficient of restitution: 0.8 at a 10° impact, 0.6 at 90°, linear between (and beyond).

    casex ``AnnexFParms.CoR_from_impact_angle`` with its default angles and values.
    """
    angle = np.asarray(impact_angle_deg, dtype=np.float64)
    return 0.8 + (angle - 10.0) * (0.6 - 0.8) / (90.0 - 10.0)


def tnt_equivalent_mass(fuel: str, quantity: ArrayLike) -> NDArray[np.float64]:
    """TNT mass of the same energy as ``quantity`` of ``fuel`` (litres; kg for batteries and gases), kg.

    ``fuel`` is a key of [`FUELS`][bvlos.model.descent.FUELS] (casex's table).
    """
    try:
        energy, density = FUELS[fuel]
    except KeyError:
        raise ValueError(f"tnt_equivalent_mass: fuel = {fuel!r}: expected one of {sorted(FUELS)}") from None
    return energy / TNT_ENERGY_DENSITY_MJ_PER_KG * density * np.asarray(quantity, dtype=np.float64)


def deflagration_area(tnt_mass_kg: ArrayLike) -> NDArray[np.float64]:
    """Lethal area of a deflagration, m²: the larger of the fireball and the 10 %-lethal thermal area.

    casex ``ExplosionModels.fireball_area`` and ``lethal_area_thermal(·, 0.1)`` (Ball 2012, pp. 61-62).
    """
    w = np.asarray(tnt_mass_kg, dtype=np.float64)
    fireball_m = 2.77 * np.power(w / 0.45359237, 0.36) / 0.45 * 0.3048
    thermal_m = -14.8 * np.power(w, 1.0 / 3.0) / np.log(-0.0005493 + 0.000232263 / 0.1)
    return np.maximum(math.pi * fireball_m**2, math.pi * thermal_m**2)


def _checked_glide_angle(angle: NDArray[np.float64]) -> NDArray[np.float64]:
    # casex check_glide_angle: angles above 90 are flipped to 180 - angle, angles below 1 become 1.
    if np.any(angle < 0) or np.any(angle > 180) or not np.all(np.isfinite(angle)):
        raise ValueError("critical_area: impact_angle_deg must be in [0, 180]")
    angle = np.where(angle > 90, 180.0 - angle, angle)
    return np.where(angle < 1, 1.0, angle)


def critical_area(
    width_m: ArrayLike,
    mass_kg: ArrayLike,
    impact_speed_mps: ArrayLike,
    impact_angle_deg: ArrayLike,
    *,
    model: CriticalAreaModel = "JARUS",
    length_m: ArrayLike | None = None,
    friction_coefficient: ArrayLike = DEFAULT_FRICTION_COEFFICIENT,
    coefficient_of_restitution: ArrayLike = DEFAULT_COEFFICIENT_OF_RESTITUTION,
    person_radius_m: float = PERSON_RADIUS_M,
    person_height_m: float = PERSON_HEIGHT_M,
    lethal_kinetic_energy_j: ArrayLike | None = None,
    obstacle_reduction: bool = True,
    tnt_mass_kg: ArrayLike = 0.0,
    overlap: ArrayLike = 0.0,
    debris_ratio: float = FAA_DEBRIS_RATIO,
) -> CriticalArea:
    """Critical (lethal) area of an impact, casex ``CriticalAreaModels.critical_area``, broadcast.

    Parameters
    ----------
    width_m
        width of the aircraft (characteristic dimension: wingspan, rotor tip to tip), m.
    mass_kg
        mass, kg.
    impact_speed_mps
        speed along the velocity at impact, m/s.
    impact_angle_deg
        impact angle below the horizontal, degrees in [0, 180] (above 90 read as 180 - angle; below 1 read
        as 1, as casex does).
    model
        ``"JARUS"`` (SORA Annex F, the default; casex 1.2.3), ``"RCC"``, ``"RTI"``, ``"FAA"``, ``"NAWCAD"``
        (casex 1.1.11).
    length_m
        length of the aircraft, m (RCC only); None means the width.
    friction_coefficient, coefficient_of_restitution
        of the slide after impact; defaults are casex ``AircraftSpecs``'s 0.6 and 0.7. Annex F itself uses
        [`ANNEX_F_FRICTION_COEFFICIENT`][bvlos.model.descent.ANNEX_F_FRICTION_COEFFICIENT] and
        [`coefficient_of_restitution_from_impact_angle`][bvlos.model.descent.coefficient_of_restitution_from_impact_angle].
    person_radius_m, person_height_m
        the standard person, 0.3 m and 1.8 m (casex, Annex F).
    lethal_kinetic_energy_j
        JARUS and NAWCAD: the energy below which a slide is not lethal, J. None is the model's default: JARUS
        290 J, doubled for a width of 1 m or less (Annex F Appendix A); NAWCAD 54 ft·lb = 73.2 J.
    obstacle_reduction
        JARUS: multiply the glide and slide areas (and the glide distance) by 0.6 for 1 m < width < 40 m.
    tnt_mass_kg
        TNT equivalent of the fuel on board, kg ([`tnt_equivalent_mass`][bvlos.model.descent.tnt_equivalent_mass]); 0
        means no deflagration.
    overlap
        fraction in [0, 1] of the smaller of the inert and deflagration areas that overlaps the other.
    debris_ratio
        FAA: ratio of the secondary to the primary debris field (F_A).

    Returns
    -------
    CriticalArea
        float64 arrays of the broadcast shape of the array arguments.

    Notes
    -----
    casex 1.2.3 raises the JARUS impact angle to at least 35° for a width of 1 m or less, but only after it
    has computed the glide distance and the horizontal speed from the given angle, so that concession
    changes nothing; it is left out here, with the same results. casex's FAA model divides by zero for a
    vertical (90°) impact; here the secondary-debris correction is 0 there.
    """
    if model not in CRITICAL_AREA_MODELS:
        raise ValueError(f"critical_area: model = {model!r}: expected one of {', '.join(CRITICAL_AREA_MODELS)}")
    w, m, v, angle_in, mu, cor, tnt, ovl = _floats(
        width_m, mass_kg, impact_speed_mps, impact_angle_deg, friction_coefficient,
        coefficient_of_restitution, tnt_mass_kg, overlap,
    )  # fmt: skip
    if np.any(w <= 0) or np.any(m <= 0) or np.any(v < 0) or np.any(mu <= 0) or np.any(cor < 0):
        raise ValueError(
            "critical_area: width_m, mass_kg and friction_coefficient must be positive; impact_speed_mps and "
            "coefficient_of_restitution >= 0"
        )
    if np.any(ovl < 0) or np.any(ovl > 1):
        raise ValueError("critical_area: overlap must be in [0, 1]")
    if np.any(tnt < 0):
        raise ValueError("critical_area: tnt_mass_kg must be >= 0")
    r = float(person_radius_m)
    angle = _checked_glide_angle(angle_in)
    v_h = np.abs(np.cos(np.radians(angle_in))) * v
    glide_distance = person_height_m / np.tan(np.radians(angle))
    zeros = np.zeros_like(w)
    slide_distance, v_min, t_safe = zeros, zeros, zeros
    acceleration = mu * G

    if model == "JARUS":
        if lethal_kinetic_energy_j is None:
            energy = np.where(w <= 1, 2.0 * LETHAL_KINETIC_ENERGY_J, LETHAL_KINETIC_ENERGY_J)
        else:
            energy = np.asarray(lethal_kinetic_energy_j, dtype=np.float64)
        v_min = np.sqrt(2.0 * energy / m) + zeros
        t_safe = np.maximum(0.0, (cor * v_h - v_min) / acceleration)
        slide_distance = cor * v_h * t_safe - 0.5 * acceleration * t_safe * t_safe
        circular_end = math.pi * (r + w / 2.0) ** 2 / 2.0
        glide_area = 2.0 * (r + w / 2.0) * glide_distance + circular_end
        slide_area = slide_distance * (2.0 * r + w) + circular_end
        small = w <= 1
        slide_distance = np.where(small, 0.0, slide_distance)
        slide_area = np.where(small, 0.0, slide_area)
        if obstacle_reduction:
            factor = np.where((w > 1) & (w < 40), OBSTACLE_REDUCTION_FACTOR, 1.0)
            glide_area = glide_area * factor
            slide_area = slide_area * factor
            glide_distance = glide_distance * factor
    elif model == "RCC":
        length = w if length_m is None else np.asarray(length_m, dtype=np.float64)
        slide_distance = v_h * v_h / 2.0 / mu / G
        glide_area = (length + glide_distance + 2.0 * r) * (w + 2.0 * r)
        slide_area = slide_distance * (w + 2.0 * r)
    elif model == "RTI":
        slide_distance = (cor * v_h) ** 2 / 2.0 / mu / G
        glide_area = 2.0 * (r + w / 2.0) * glide_distance + math.pi * (r + w / 2.0) ** 2
        slide_area = slide_distance * (2.0 * r + w)
    elif model == "FAA":
        r_d = r + w / 2.0
        r_ac = r + w / 2.0 * math.sqrt(debris_ratio)
        hs = person_height_m * np.sin(np.deg2rad(90.0 - angle_in))
        y2m = np.maximum(0.0, (2.0 * r_ac * hs) ** 2 - (r_ac**2 + hs**2 - r_d**2) ** 2)
        safe_hs = np.where(hs == 0, 1.0, hs)
        y2 = np.where(hs == 0, 0.0, np.sqrt(y2m) / (2.0 * safe_hs))
        a_c = 2.0 * y2 * hs
        a_c = a_c + (y2 * np.sqrt(r_d**2 - y2**2) + r_d**2 * np.arcsin(y2 / r_d))
        a_c = a_c - (y2 * np.sqrt(r_ac**2 - y2**2) + r_ac**2 * np.arcsin(y2 / r_ac))
        inert = math.pi * (r + w / 2.0 * math.sqrt(debris_ratio)) ** 2 + a_c
        glide_area = math.pi * (r + w / 2.0) ** 2 + zeros
        slide_area = inert - glide_area
    else:  # NAWCAD
        energy = np.asarray(
            NAWCAD_LETHAL_KINETIC_ENERGY_J if lethal_kinetic_energy_j is None else lethal_kinetic_energy_j,
            dtype=np.float64,
        )
        v_min = np.sqrt(2.0 * energy / m) + zeros
        t_safe = np.maximum(0.0, (v_h - v_min) / acceleration)
        slide_distance = v_h * t_safe - 0.5 * acceleration * t_safe * t_safe
        glide_area = glide_distance * (2.0 * r + w)
        slide_area = slide_distance * (2.0 * r + w)

    inert = glide_area + slide_area
    deflagration = deflagration_area(tnt) + zeros
    area = inert + deflagration - np.minimum(inert, deflagration) * ovl
    return CriticalArea(
        area_m2=area,
        glide_area_m2=glide_area + zeros,
        slide_area_m2=slide_area + zeros,
        inert_area_m2=inert,
        deflagration_area_m2=deflagration,
        glide_distance_m=glide_distance + zeros,
        slide_distance_m=slide_distance + zeros,
        velocity_min_kill_mps=v_min + zeros,
        t_safe_s=t_safe + zeros,
    )


# --------------------------------------------------------------------------- impact spread


def impact_kernel(
    distance_m: float,
    cell_size_m: float,
    *,
    heading_deg: float | None = None,
    heading_spread_deg: float = 180.0,
    wind_shift_m: tuple[float, float] = (0.0, 0.0),
    subcells: int = 8,
    headings: int | None = None,
) -> NDArray[np.float64]:
    """Where the impact falls: weights on the ground cells around the cell below the failure, summing to 1.

    The failure point is uniform over the cell below the drone; the drone then travels ``distance_m``
    horizontally along a heading that is uniform over all directions (``heading_deg`` None: the heading of
    a layer built before the route is known) or uniform over ``heading_deg ± heading_spread_deg``
    (degrees clockwise from north), and the wind moves the impact by ``wind_shift_m`` (east, north metres;
    e.g. the wind velocity times the descent time). The weights are a deterministic quadrature of that
    distribution: ``subcells × subcells`` failure points times ``headings`` directions, each impact binned
    into its cell.

    Parameters
    ----------
    distance_m
        horizontal distance of the descent (``Descent.distance_m`` at one altitude), m, ``>= 0``.
    cell_size_m
        ℓ, metres.
    headings
        directions in the quadrature; None picks ``max(36, 8·ceil(2π·distance/ℓ))``, some eight per cell
        of the ring.

    Returns
    -------
    float64, shape (2r+1, 2r+1)
        ``K[r + dy, r + dx]``: the probability that the impact falls ``dx`` columns east and ``dy`` rows
        south (raster rows) of the cell below the failure; ``K.sum() == 1`` to rounding. ``[[1.0]]`` for a
        descent with no horizontal travel and no wind.
    """
    if not (math.isfinite(distance_m) and distance_m >= 0):
        raise ValueError(f"impact_kernel: distance_m = {distance_m!r}: expected a finite number >= 0")
    if not (math.isfinite(cell_size_m) and cell_size_m > 0):
        raise ValueError(f"impact_kernel: cell_size_m = {cell_size_m!r}: expected a positive number")
    if subcells < 1:
        raise ValueError(f"impact_kernel: subcells = {subcells!r}: expected >= 1")
    n_dir = max(36, 8 * math.ceil(2 * math.pi * distance_m / cell_size_m)) if headings is None else headings
    if n_dir < 1:
        raise ValueError(f"impact_kernel: headings = {headings!r}: expected >= 1")
    j = (np.arange(n_dir) + 0.5) / n_dir
    if heading_deg is None:
        theta = np.radians(360.0 * j)
    else:
        if not 0.0 <= heading_spread_deg <= 180.0:
            raise ValueError(f"impact_kernel: heading_spread_deg = {heading_spread_deg!r}: expected [0, 180]")
        theta = np.radians(heading_deg + heading_spread_deg * (2.0 * j - 1.0))
    u = ((np.arange(subcells) + 0.5) / subcells - 0.5) * cell_size_m
    east0, north0 = np.meshgrid(u, u, indexing="xy")
    east = east0.reshape(-1, 1) + distance_m * np.sin(theta)[None, :] + wind_shift_m[0]
    north = north0.reshape(-1, 1) + distance_m * np.cos(theta)[None, :] + wind_shift_m[1]
    dx = np.floor(east / cell_size_m + 0.5).astype(np.int64).ravel()
    dy = -np.floor(north / cell_size_m + 0.5).astype(np.int64).ravel()
    r = int(max(np.abs(dx).max(), np.abs(dy).max()))
    side = 2 * r + 1
    counts = np.bincount((dy + r) * side + (dx + r), minlength=side * side).astype(np.float64)
    return (counts / dx.size).reshape(side, side)
