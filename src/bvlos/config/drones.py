"""Drones (the area file's ``[drone]``): the profile the descent, critical-area and SORA models need; presets.

[`Drone`][bvlos.config.drones.Drone] is the full profile (mass, size, speeds, drag, glide, parachute, failure rate); the
paper's ground-risk model of [model §4][model-risk] keeps its own small
[`bvlos.config.parameters.DroneProfile`][bvlos.config.parameters.DroneProfile], and
[`Drone.to_profile`][bvlos.config.drones.Drone.to_profile] gives the equivalent one.
``DRONE_PRESETS["paper"].to_profile()`` is exactly ``DroneProfile()``, the worked example of [model §8][model-examples].

Sources of the presets (each also in [`DRONE_PRESETS`][bvlos.config.drones.DRONE_PRESETS]'s entry docstrings below):

- ``mavic3``: DJI Mavic 3 Classic, DJI's published specification (take-off weight 895 g; unfolded without
  propellers 347.5 × 283 × 107.7 mm; max horizontal speed 21 m/s, 19 m/s in EU regions; max flight time
  46 min measured at a constant 32.4 km/h). Diagonal 380.1 mm, 9.4-inch (239 mm) propellers, max ascent
  8 m/s and descent 6 m/s are DJI's figures as recalled here, not re-checked in this session.
- ``matrice30``: DJI Matrice 30, DJI's published specification (weight 3770 g, max take-off weight 3998 g;
  diagonal wheelbase 668 mm; 1671 propellers, i.e. 17 inch = 432 mm; max horizontal speed 23 m/s; max
  flight time 41 min). Max ascent 6 m/s and descent 5 m/s are DJI's figures as recalled, not re-checked.
- ``cw15``: JOUAV CW-15 VTOL fixed wing, JOUAV's published specification as recalled (not re-checked in
  this session: verify before operational use): max take-off weight 14.5 kg, wingspan 3.54 m, cruise
  61 km/h (17 m/s), endurance 180 min. Its maximum speed (25 m/s), glide ratio (12) and climb/descent
  rates are estimates for the class, not manufacturer figures.

Failure rates (per flight hour; no manufacturer publishes one):

- small multirotors, 1e-3 /h: the value the paper's worked example assumes ([model §8][model-examples]), and the order
  of the mishap rates of small military UAS in the US Office of the Secretary of Defense *UAV Reliability
  Study* (2003): RQ-2 Pioneer 334, RQ-5 Hunter 55 mishaps per 100,000 flight hours (3.3e-3 and 5.5e-4).
- a fixed wing, 3e-4 /h: the same study's RQ-1 Predator, 32 mishaps per 100,000 flight hours, as the order of
  a mature fixed-wing UAS. A small commercial VTOL fixed wing may well be worse; this is a class value.

Ballistic drag: JARUS SORA Annex F (and casex's ``AnnexFParms``) uses a drag coefficient of 0.8 for a
tumbling ballistic descent and frontal areas of 0.1 m² (1 m class) and 0.5 m² (3 m class); the presets'
frontal areas are estimates from the plan-form sizes above and say so.

Contingency distance ([`Drone.contingency_distance_m`][bvlos.config.drones.Drone.contingency_distance_m]): how far the
drone may still travel past a point once it must stop there, the braking distance at cruise speed
``d = v·t_r + v²/(2a)`` plus the GNSS and flight technical errors. The values of the presets are class values, not
manufacturer figures:

- ``reaction_time_s`` = 1 s for every preset: the time from a breach prediction or a command to full braking (the
  autopilot's detection, the command link and the controller's response), a round figure, not a measurement.
- ``max_deceleration_mps2`` = 4 m/s² for the multirotors: between PX4's multicopter defaults for the horizontal
  acceleration of automatic flight (``MPC_ACC_HOR`` = 3 m/s²) and its maximum (``MPC_ACC_HOR_MAX`` = 5 m/s²), as
  recalled, not re-checked in this session. A fixed wing cannot stop: 2.5 m/s² makes ``v²/(2a)`` (58 m at 17 m/s)
  about the radius of a 30° banked turn at that speed (``v²/(g·tan 30°)`` = 51 m), the way it turns away.
- ``gnss_error_m`` = 5 m (95 %, horizontal): a single-frequency multi-constellation receiver without RTK; the GPS
  Standard Positioning Service Performance Standard promises 9 m (95 %, global average) for GPS alone (as recalled).
- ``flight_technical_error_m`` = 5 m for the multirotors, 10 m for the fixed wing: how far the autopilot lets the
  drone stray from the planned line in gusts (class estimates).

For the ``paper`` drone (12 m/s): ``12·1 + 12²/(2·4)`` = 12 + 18 = 30 m of braking, plus 5 + 5 m: 40 m, the
operational preset's ``[flight] zone_buffer_m``.

Characteristic dimension follows SORA 2.5: the largest dimension, i.e. the wingspan of a fixed wing and the
tip-to-tip distance of a multirotor (diagonal wheelbase plus one propeller diameter).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, fields
from typing import Literal

from bvlos.config.parameters import DroneProfile
from bvlos.errors import InputError

#: Radius of a standard person seen from above, metres (JARUS Annex F; casex ``AnnexFParms.person_radius``).
PERSON_RADIUS_M = 0.3
#: Annex F's glide speed as a fraction of cruise speed (casex ``AnnexFParms.glide_reduce``).
GLIDE_SPEED_FRACTION = 0.65

DroneKind = Literal["multirotor", "fixed_wing"]


@dataclass(frozen=True)
class Drone:
    """A drone, as the descent, critical-area and SORA models see it.

    Attributes
    ----------
    name
        label for logs and reports.
    kind
        ``"multirotor"`` or ``"fixed_wing"``; a fixed wing needs ``glide_ratio``.
    mass_kg
        mass at the time of a crash (take-off mass), kg.
    characteristic_dimension_m
        largest dimension (SORA 2.5): wingspan, or tip-to-tip distance of a multirotor, metres. It is also the
        width of the critical area (casex ``AircraftSpecs.width``).
    cruise_speed_mps
        planned horizontal speed, m/s; the speed at the start of a descent.
    max_speed_mps
        maximum speed, m/s; the SORA iGRC column.
    failure_rate_per_hour
        failures leading to a crash per flight hour.
    drag_coefficient
        drag coefficient of a ballistic (uncontrolled) descent; Annex F uses 0.8.
    frontal_area_m2
        area the drag of a ballistic descent acts on, m².
    climb_speed_mps, descent_speed_mps
        maximum vertical speeds, m/s (positive numbers).
    endurance_min
        flight time on one battery or tank, minutes.
    glide_ratio
        horizontal distance per metre of height in an unpowered glide (fixed wing only; None otherwise).
    glide_speed_mps
        speed along the glide path, m/s; None means Annex F's ``0.65 × cruise speed``.
    parachute
        whether a parachute is fitted; then ``parachute_descent_speed_mps`` (the steady descent speed under
        canopy) is required and ``parachute_area_m2`` is informative.
    exposed_area_m2
        the paper model's exposed (lethal) area, m²; None means a disc of radius person radius + half the
        characteristic dimension, ``π·(0.3 + w/2)²``, the area a vertical impact can hit a standing person.
    reaction_time_s
        seconds from a breach prediction (or a command) to full braking.
    max_deceleration_mps2
        the horizontal deceleration of an emergency stop, m/s².
    gnss_error_m
        horizontal GNSS position error (95 %), metres.
    flight_technical_error_m
        how far the autopilot may stray from the planned line, metres.
    """

    name: str
    kind: DroneKind
    mass_kg: float
    characteristic_dimension_m: float
    cruise_speed_mps: float
    max_speed_mps: float
    failure_rate_per_hour: float
    drag_coefficient: float
    frontal_area_m2: float
    climb_speed_mps: float
    descent_speed_mps: float
    endurance_min: float
    glide_ratio: float | None = None
    glide_speed_mps: float | None = None
    parachute: bool = False
    parachute_descent_speed_mps: float | None = None
    parachute_area_m2: float | None = None
    exposed_area_m2: float | None = None
    reaction_time_s: float = 1.0
    max_deceleration_mps2: float = 4.0
    gnss_error_m: float = 5.0
    flight_technical_error_m: float = 5.0

    def __post_init__(self) -> None:
        problems: list[str] = []
        if self.kind not in ("multirotor", "fixed_wing"):
            problems.append(f"kind = {self.kind!r}: expected 'multirotor' or 'fixed_wing'")
        for f in fields(self):
            value = getattr(self, f.name)
            if f.name in ("name", "kind", "parachute") or value is None:
                continue
            if isinstance(value, bool) or not isinstance(value, int | float) or not math.isfinite(value):
                problems.append(f"{f.name} = {value!r}: expected a finite number")
            elif value <= 0 and f.name != "failure_rate_per_hour":
                problems.append(f"{f.name} = {value!r}: expected a positive number")
            elif value < 0:
                problems.append(f"{f.name} = {value!r}: expected a number >= 0")
        if self.kind == "fixed_wing" and self.glide_ratio is None:
            problems.append("glide_ratio is missing: a fixed wing needs one (horizontal metres per metre of height)")
        if self.parachute and self.parachute_descent_speed_mps is None:
            problems.append("parachute_descent_speed_mps is missing: parachute = true needs the descent speed")
        if isinstance(self.max_speed_mps, int | float) and isinstance(self.cruise_speed_mps, int | float):
            if self.max_speed_mps < self.cruise_speed_mps:
                problems.append(
                    f"max_speed_mps = {self.max_speed_mps} is below cruise_speed_mps = {self.cruise_speed_mps}"
                )
        if problems:
            raise InputError(f"drone {self.name!r}: " + "; ".join(problems))

    @property
    def effective_glide_speed_mps(self) -> float:
        """Glide speed, m/s: ``glide_speed_mps`` or Annex F's 0.65 × cruise speed."""
        if self.glide_speed_mps is not None:
            return self.glide_speed_mps
        return GLIDE_SPEED_FRACTION * self.cruise_speed_mps

    @property
    def effective_exposed_area_m2(self) -> float:
        """The paper model's exposed area, m²: ``exposed_area_m2`` or ``π·(0.3 + w/2)²``."""
        if self.exposed_area_m2 is not None:
            return self.exposed_area_m2
        return math.pi * (PERSON_RADIUS_M + self.characteristic_dimension_m / 2.0) ** 2

    @property
    def braking_distance_m(self) -> float:
        """Metres flown from a stop command at cruise speed to standstill:
        [`braking_distance`][bvlos.config.drones.braking_distance] of the cruise speed."""
        return braking_distance(self.cruise_speed_mps, self.reaction_time_s, self.max_deceleration_mps2)

    @property
    def contingency_distance_m(self) -> float:
        """Metres a route keeps from a geofence: the braking distance plus the GNSS and flight technical errors
        (module docstring)."""
        return self.braking_distance_m + self.gnss_error_m + self.flight_technical_error_m

    def to_profile(self, *, sheltering: float = 0.5) -> DroneProfile:
        """The equivalent profile for the paper's ground-risk model ([model §4][model-risk]).

        Parameters
        ----------
        sheltering
            Dalamagkidis' sheltering factor p_s in (0, 1]; 0.5 is the default of [model §4][model-risk].
        """
        if not 0.0 < sheltering <= 1.0:
            raise ValueError(f"sheltering = {sheltering!r}: expected a number in (0, 1]")
        return DroneProfile(
            mass_kg=self.mass_kg,
            cruise_speed_mps=self.cruise_speed_mps,
            exposed_area_m2=self.effective_exposed_area_m2,
            failure_rate_per_hour=self.failure_rate_per_hour,
            sheltering=sheltering,
        )


def braking_distance(speed_mps: float, reaction_time_s: float, deceleration_mps2: float) -> float:
    """The distance to stop from ``speed_mps``: ``v·t_r`` flown before braking starts, then ``v²/(2a)``, metres.

    >>> braking_distance(12.0, 1.0, 4.0)  # 12 m + 18 m
    30.0
    """
    return speed_mps * reaction_time_s + speed_mps**2 / (2.0 * deceleration_mps2)


#: Named presets. Keys are the names an area file's ``[drone] preset`` uses.
DRONE_PRESETS: dict[str, Drone] = {
    # The paper's worked example (docs/model.md §8): 4 kg, 12 m/s, exposed area 0.8 m², 1e-3 failures per hour.
    # The paper gives nothing else; the vertical speeds are bvlos's take-off and landing defaults
    # (DroneProfile: 3 and 2 m/s), the other fields those of the Matrice 30 class below.
    "paper": Drone(
        name="paper",
        kind="multirotor",
        mass_kg=4.0,
        characteristic_dimension_m=1.1,
        cruise_speed_mps=12.0,
        max_speed_mps=23.0,
        failure_rate_per_hour=1e-3,
        drag_coefficient=0.8,
        frontal_area_m2=0.15,
        climb_speed_mps=3.0,
        descent_speed_mps=2.0,
        endurance_min=41.0,
        exposed_area_m2=0.8,
    ),
    # DJI Mavic 3 Classic (0.9 kg quadcopter): DJI specification (895 g; 21 m/s; 46 min at 9 m/s = 32.4 km/h);
    # tip to tip 0.38 m diagonal + 0.24 m propeller = 0.62 m; cruise 9 m/s is the speed of DJI's endurance test;
    # frontal area 0.1 m² ≈ the unfolded plan form 347.5 × 283 mm (and Annex F's 1 m class); failure rate
    # 1e-3 /h (module docstring).
    "mavic3": Drone(
        name="DJI Mavic 3 class",
        kind="multirotor",
        mass_kg=0.895,
        characteristic_dimension_m=0.62,
        cruise_speed_mps=9.0,
        max_speed_mps=21.0,
        failure_rate_per_hour=1e-3,
        drag_coefficient=0.8,
        frontal_area_m2=0.1,
        climb_speed_mps=8.0,
        descent_speed_mps=6.0,
        endurance_min=46.0,
    ),
    # DJI Matrice 30 (4 kg quadcopter): DJI specification (max take-off 3998 g; 668 mm diagonal; 17-inch
    # propellers; 23 m/s; 41 min); tip to tip 0.668 + 0.432 = 1.10 m; cruise 12 m/s is a typical survey
    # speed (the paper's), not a DJI figure; frontal area 0.15 m² an estimate (body plus arms seen from above).
    "matrice30": Drone(
        name="DJI Matrice 30 class",
        kind="multirotor",
        mass_kg=3.998,
        characteristic_dimension_m=1.1,
        cruise_speed_mps=12.0,
        max_speed_mps=23.0,
        failure_rate_per_hour=1e-3,
        drag_coefficient=0.8,
        frontal_area_m2=0.15,
        climb_speed_mps=6.0,
        descent_speed_mps=5.0,
        endurance_min=41.0,
    ),
    # JOUAV CW-15 (15 kg VTOL fixed wing): JOUAV specification as recalled (14.5 kg MTOW, 3.54 m span, cruise
    # 17 m/s, 180 min); max speed 25 m/s, glide ratio 12, climb 3 m/s and descent 2 m/s (VTOL phases) are
    # class estimates; frontal area 0.5 m² is Annex F's 3 m class; failure rate 3e-4 /h (module docstring).
    "cw15": Drone(
        name="JOUAV CW-15 class",
        kind="fixed_wing",
        mass_kg=14.5,
        characteristic_dimension_m=3.54,
        cruise_speed_mps=17.0,
        max_speed_mps=25.0,
        failure_rate_per_hour=3e-4,
        drag_coefficient=0.8,
        frontal_area_m2=0.5,
        climb_speed_mps=3.0,
        descent_speed_mps=2.0,
        endurance_min=180.0,
        glide_ratio=12.0,
        max_deceleration_mps2=2.5,
        flight_technical_error_m=10.0,
    ),
}
