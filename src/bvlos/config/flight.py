"""``[flight]``: what flying needs on top of the paper's model ([model §9][model-flight]), as two presets.

``preset = "paper"`` (the default when ``[flight]`` is absent) is [model §1-8][model] exactly: no minimum
altitude, no clearances beyond ``clearance_m``, corner cutting allowed, the route from the start
cube to the goal cube, the cell path flown as it is. ``preset = "operational"`` is what an operator
would upload; every key can be overridden on top of either preset.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, fields, replace
from typing import Any

from bvlos.config.tola import DEFAULT_RULES, TolaRule, tola_rules_from_dict
from bvlos.errors import Problem, ProblemsError, raise_problems

#: How a flight ends: MAV_CMD_NAV_LAND at the goal (both presets; under the paper preset a descent from the goal cube
#: to the ground), return to launch, or loiter at the goal; "none" writes no end item (the drone stays at the last
#: waypoint: what the autopilot then does is its own setting).
ENDS = ("land", "rtl", "loiter", "none")


@dataclass(frozen=True)
class Flight:
    """The flight settings ([model §9][model-flight]).

    Attributes
    ----------
    preset
        ``"paper"`` or ``"operational"``: the defaults the other keys override.
    min_altitude_m
        cubes whose flight altitude z·ℓ is below this are blocked, except in the take-off and
        landing columns, metres above ground.
    horizontal_clearance_m
        obstacle footprints are buffered by this before rasterising, metres.
    zone_buffer_m
        no-fly zones are buffered by this before rasterising, metres; the operational default is the
        contingency distance of the default drone
        ([`Drone.contingency_distance_m`][bvlos.config.drones.Drone.contingency_distance_m]).
    ceiling_margin_m
        no cruise altitude above the area's ceiling minus this, metres: the cubes flown higher are blocked
        (the take-off and landing columns are below them).
    corner_cutting
        allow a move whose block {x, x+dx} × {y, y+dy} × {z, z+dz} holds a blocked cube.
    takeoff, landing
        the route starts with the vertical climb from the ground (or roof) below the start and ends
        with the descent to the ground (or roof) below the goal.
    smoothing
        fly fewer straight legs instead of the cell path ([`bvlos.plan.smoothing`][bvlos.plan.smoothing]).
    smoothing_tolerance
        a smoothed line may score this much (relative) worse than the cell path.
    end
        one of [`ENDS`][bvlos.config.flight.ENDS]: the last item of the exported plan.
    fence_max_vertices
        total vertices of the geofence polygons of an exported plan (PX4 keeps 64).
    fence_margin_m
        zones farther than this from a route are left out of its geofence, metres.
    world_obstacles
        the obstacles the world has: each obstacle blocks from its bottom (``min_height``, a bridge's deck) to its
        top, and canopies, shelters, bridges, contact lines, trees and woodland are obstacles
        ([`bvlos.osmtags.WORLD_OBSTACLE_HEIGHTS`][bvlos.osmtags.WORLD_OBSTACLE_HEIGHTS]); false: the paper's obstacles,
        each from the ground ([model §2][model-layers]).
    unknown_height_margin_m
        added to the top of every obstacle whose height is guessed (height source ``type_default`` or ``default``),
        metres; a guessed floating extent is also lowered by it.
    tola_rules
        where a take-off or landing site is refused ([`bvlos.config.tola`][bvlos.config.tola]); they apply when
        ``takeoff`` / ``landing`` are on.
    max_wait_min
        how long a mission with a departure time may hold on the ground at its start for a timed zone to close,
        minutes (0: it departs at its time or not at all).
    zone_time_buffer_s
        a timed zone counts as active from this many seconds before it opens to this many after it closes, seconds
        (the planned times' uncertainty: wind, a later take-off).
    """

    preset: str = "paper"
    min_altitude_m: float = 0.0
    horizontal_clearance_m: float = 0.0
    zone_buffer_m: float = 0.0
    ceiling_margin_m: float = 0.0
    corner_cutting: bool = True
    takeoff: bool = False
    landing: bool = False
    smoothing: bool = False
    smoothing_tolerance: float = 0.01
    end: str = "land"
    fence_max_vertices: int = 64
    fence_margin_m: float = 2000.0
    world_obstacles: bool = False
    unknown_height_margin_m: float = 0.0
    tola_rules: tuple[TolaRule, ...] = DEFAULT_RULES
    max_wait_min: float = 0.0
    zone_time_buffer_s: float = 60.0

    def __post_init__(self) -> None:
        problems = []
        if self.preset not in FLIGHT_PRESETS_NAMES:
            problems.append(_preset_problem(self.preset))
        for name in (
            "min_altitude_m", "horizontal_clearance_m", "zone_buffer_m", "ceiling_margin_m", "smoothing_tolerance",
            "unknown_height_margin_m", "max_wait_min", "zone_time_buffer_s",
        ):  # fmt: skip
            value = getattr(self, name)
            if isinstance(value, bool) or not isinstance(value, int | float) or not (0 <= value < math.inf):
                problems.append(Problem(name, f"{name} = {value!r} must be a number ≥ 0"))
        if self.fence_margin_m is not None and not (self.fence_margin_m > 0):
            problems.append(
                Problem("fence_margin_m", f"fence_margin_m = {self.fence_margin_m!r} must be a number of metres > 0")
            )
        for name in ("corner_cutting", "takeoff", "landing", "smoothing", "world_obstacles"):
            if not isinstance(getattr(self, name), bool):
                problems.append(Problem(name, f"{name} = {getattr(self, name)!r} must be true or false"))
        if self.end not in ENDS:
            problems.append(Problem("end", f"end = {self.end!r} is not one of {', '.join(map(repr, ENDS))}"))
        fmv = self.fence_max_vertices
        if isinstance(fmv, bool) or not isinstance(fmv, int) or fmv < 3:
            problems.append(Problem("fence_max_vertices", f"fence_max_vertices = {fmv!r} must be a whole number ≥ 3"))
        raise_problems("flight: ", problems)

    @property
    def operational(self) -> bool:
        """Whether any rule beyond the paper is on (then routes get the flight report); ``end`` is not one (it is only
        the exported plan's last item), nor are the time settings (they act only on timed zones)."""
        untimed = replace(self, end=Flight.end, max_wait_min=Flight.max_wait_min)
        return replace(untimed, zone_time_buffer_s=Flight.zone_time_buffer_s) != Flight()


FLIGHT_PRESETS_NAMES = ("paper", "operational")

#: The operational preset (docs/outputs.md "What the flight presets change" gives the reasons for each value).
OPERATIONAL = dict(
    preset="operational",
    min_altitude_m=30.0,
    horizontal_clearance_m=5.0,
    zone_buffer_m=40.0,  # the paper drone's contingency distance: 12 m/s braking (30 m) + GNSS (5 m) + FTE (5 m)
    ceiling_margin_m=5.0,  # the altitude hold and the barometer's drift below the legal ceiling
    corner_cutting=False,
    takeoff=True,
    landing=True,
    smoothing=True,
    smoothing_tolerance=0.01,
    end="land",
    fence_max_vertices=64,
    fence_margin_m=2000.0,
    world_obstacles=True,
    unknown_height_margin_m=10.0,
)


def _preset_problem(preset: object) -> Problem:
    return Problem("preset", f"preset = {preset!r} is not one of {', '.join(map(repr, FLIGHT_PRESETS_NAMES))}")


#: ``[objective]`` flight costs of each preset: weight per km flown, per 100 m climbed.
FLIGHT_COSTS = {"paper": (0.0, 0.0), "operational": (0.05, 0.3)}

#: Keys of ``[flight]``.
FLIGHT_KEYS = frozenset(f.name for f in fields(Flight))


def flight_from_dict(table: dict[str, Any]) -> Flight:
    """``[flight]`` on top of its preset; raises InputError naming every bad key."""
    preset = table.get("preset", "paper")
    if preset not in FLIGHT_PRESETS_NAMES:
        raise ProblemsError("flight: ", [_preset_problem(preset)])
    base = Flight(**OPERATIONAL) if preset == "operational" else Flight()  # type: ignore[arg-type]
    units = ("_m", "_min", "_s")
    values = {k: (float(v) if isinstance(v, int) and not isinstance(v, bool) and k.endswith(units) else v)
              for k, v in table.items() if k not in ("preset", "tola_rules")}  # fmt: skip
    problems: list[Problem] = []
    if "tola_rules" in table:
        try:
            values["tola_rules"] = tola_rules_from_dict(table["tola_rules"])
        except ProblemsError as exc:
            problems.extend(exc.problems)
    try:
        flight = replace(base, **values)  # type: ignore[arg-type]
    except ProblemsError as exc:
        problems = [*exc.problems, *problems]
    raise_problems("flight: ", problems)
    return flight
