"""What an autopilot flies through a mission's items: the line, its legs' times and the waits, for ``bvlos verify``.

A mission's items ([`PlannedItem`][bvlos.io.flightfiles.PlannedItem]) are run as an autopilot runs them (ArduPilot
and PX4 agree on every command below): ``DO_JUMP`` is unrolled, the ``DO_CHANGE_*`` commands change the state the
following legs are flown in, and every loiter is flown as its circle. A command that is not in
[`ACCEPTED`][bvlos.plan.autopilot.ACCEPTED] is refused by name (an [`InputError`][bvlos.errors.InputError]), never
skipped: bvlos cannot say a plan is safe when it does not know what an item makes the vehicle do.

From the ground
    The vehicle starts at home, on the ground (or the roof) it stands on: home is never dropped. A mission whose
    first move is not a ``NAV_TAKEOFF`` is flown as PX4 flies it from the ground (it inserts a take-off): straight up
    at home to the altitude of the first item with a position (or of a ``DO_CHANGE_ALTITUDE`` before it), a
    ``TAKEOFF`` leg, then on to that item. ArduPilot refuses to start such a mission on the ground (``Auto: Missing
    Takeoff Cmd``); either way the climb from the ground is what the plan asks for, and it is checked
    ([`AutopilotLine.inserted_takeoff`][bvlos.plan.autopilot.AutopilotLine.inserted_takeoff] says it was inserted).

Conventions
    Positions are ``(x, y)`` in the caller's projected CRS (metres, ``to_xy`` converts the items' degrees) and
    altitudes in the caller's frame (``h0`` + an item's relative altitude, or an item's absolute altitude when
    ``absolute``). A point is ``(x, y, altitude)``; leg ``i`` joins point ``i`` and ``i + 1``. Times are seconds.
    A circle of radius ``r`` is flown as the polygon of ``n`` points circumscribed about it (its edges lie
    outside the circle by at most [`CIRCLE_TOLERANCE_M`][bvlos.plan.autopilot.CIRCLE_TOLERANCE_M]), from the
    centre out to the circle, once round in the item's direction (``r > 0`` clockwise) and back to the centre.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Iterator, Sequence
from dataclasses import dataclass, field

import numpy as np
from numpy.typing import NDArray

from bvlos.errors import InputError
from bvlos.io.flightfiles import PlannedItem
from bvlos.plan.flight import CRUISE, LANDING, TAKEOFF

#: MAVLink command numbers bvlos models.
NAV_WAYPOINT, NAV_LOITER_UNLIM, NAV_LOITER_TURNS, NAV_LOITER_TIME = 16, 17, 18, 19
NAV_RETURN_TO_LAUNCH, NAV_LAND, NAV_TAKEOFF, NAV_LOITER_TO_ALT = 20, 21, 22, 31
NAV_ROI, NAV_DELAY = 80, 93
DO_JUMP, DO_CHANGE_SPEED, DO_CHANGE_ALTITUDE = 177, 178, 186

#: The commands bvlos checks, with what each means to the check (docs/cli.md shows this table).
ACCEPTED: dict[int, str] = {
    NAV_WAYPOINT: "a straight leg to its position (lat, lon and altitude required); param1 hold time counted; "
    "a pass radius (param3) other than 0 is refused",
    NAV_LOITER_UNLIM: "to its position, then its circle (param3 radius; 0: a multirotor hovers there); ends the line",
    NAV_LOITER_TURNS: "to its position, then its circle (param3 radius, required) for param1 turns at the speed",
    NAV_LOITER_TIME: "to its position, then its circle (param3 radius; 0: a multirotor hovers) for param1 s",
    NAV_RETURN_TO_LAUNCH: "ends the line (the autopilot's return path is not checked)",
    NAV_LAND: "to its position at the current altitude, then straight down to its altitude; ends the line",
    NAV_TAKEOFF: "straight up from where the vehicle is to its altitude (then to its position, if another)",
    NAV_LOITER_TO_ALT: "to its position at the current altitude, then its circle (param2 radius; 0: a multirotor "
    "climbs or descends there) swept through every altitude from the current one to its own",
    NAV_ROI: "points the camera or nose: no move",
    NAV_DELAY: "waits param1 s where the vehicle is (time of day, param1 = -1, is refused)",
    112: "CONDITION_DELAY: delays the next DO command, not the flight: no move",
    114: "CONDITION_DISTANCE: delays the next DO command: no move",
    115: "CONDITION_YAW: turns the nose: no move",
    DO_JUMP: "unrolled: to the item whose number is param1, param2 more times (-1, forever, is refused); "
    "counters are not reset, as ArduPilot and PX4 do",
    DO_CHANGE_SPEED: "param1 0/1 (air/ground speed) sets the cruise speed, 2 the climb and 3 the descent speed "
    "to param2 m/s (-1: no change, -2: the drone's); the flight time uses it",
    DO_CHANGE_ALTITUDE: "climbs or descends where the vehicle is to param1 (frame param2, the plan's own frame) "
    "and holds it to the next item with a position, reached at that altitude before its own",
    195: "DO_SET_ROI_LOCATION: points the camera: no move",
    197: "DO_SET_ROI_NONE: no move",
    201: "DO_SET_ROI: points the camera: no move",
    202: "DO_DIGICAM_CONFIGURE: camera: no move",
    203: "DO_DIGICAM_CONTROL: camera: no move",
    204: "DO_MOUNT_CONFIGURE: gimbal: no move",
    205: "DO_MOUNT_CONTROL: gimbal: no move",
    206: "DO_SET_CAM_TRIGG_DIST: camera: no move",
    214: "DO_SET_CAM_TRIGG_INTERVAL: camera: no move",
    1000: "DO_GIMBAL_MANAGER_PITCHYAW: gimbal: no move",
    2000: "IMAGE_START_CAPTURE: camera: no move",
    2001: "IMAGE_STOP_CAPTURE: camera: no move",
    2500: "VIDEO_START_CAPTURE: camera: no move",
    2501: "VIDEO_STOP_CAPTURE: camera: no move",
}

#: ``MAV_CMD`` names of the commands modelled and of common ones refused (others: pymavlink's, when installed).
COMMAND_NAMES: dict[int, str] = {
    16: "NAV_WAYPOINT", 17: "NAV_LOITER_UNLIM", 18: "NAV_LOITER_TURNS", 19: "NAV_LOITER_TIME",
    20: "NAV_RETURN_TO_LAUNCH", 21: "NAV_LAND", 22: "NAV_TAKEOFF", 31: "NAV_LOITER_TO_ALT", 80: "NAV_ROI",
    82: "NAV_SPLINE_WAYPOINT", 84: "NAV_VTOL_TAKEOFF", 85: "NAV_VTOL_LAND", 92: "NAV_GUIDED_ENABLE",
    93: "NAV_DELAY", 112: "CONDITION_DELAY", 114: "CONDITION_DISTANCE", 115: "CONDITION_YAW",
    176: "DO_SET_MODE", 177: "DO_JUMP", 178: "DO_CHANGE_SPEED", 179: "DO_SET_HOME", 181: "DO_SET_RELAY",
    183: "DO_SET_SERVO", 186: "DO_CHANGE_ALTITUDE", 189: "DO_LAND_START", 195: "DO_SET_ROI_LOCATION",
    197: "DO_SET_ROI_NONE", 201: "DO_SET_ROI", 202: "DO_DIGICAM_CONFIGURE", 203: "DO_DIGICAM_CONTROL",
    204: "DO_MOUNT_CONFIGURE", 205: "DO_MOUNT_CONTROL", 206: "DO_SET_CAM_TRIGG_DIST",
    214: "DO_SET_CAM_TRIGG_INTERVAL", 1000: "DO_GIMBAL_MANAGER_PITCHYAW", 2000: "IMAGE_START_CAPTURE",
    2001: "IMAGE_STOP_CAPTURE", 2500: "VIDEO_START_CAPTURE", 2501: "VIDEO_STOP_CAPTURE",
}  # fmt: skip

#: Items run after unrolling the jumps beyond which a plan is refused.
MAX_UNROLLED_ITEMS = 100_000
#: Loiter radii beyond this (metres) are refused.
MAX_LOITER_RADIUS_M = 5_000.0
#: How far (metres) a circle's polygon may lie outside the circle; its points are at most this far apart on a
#: climbing or descending circle (LOITER_TO_ALT's sweep) divided by the tolerance below.
CIRCLE_TOLERANCE_M = 0.05
#: The largest distance between two points of a swept circle (LOITER_TO_ALT), metres.
SWEEP_SPACING_M = 5.0
#: MAV_FRAME of items without a position.
MAV_FRAME_MISSION = 2
#: Commands whose params 5..7 are a position the vehicle flies to.
POSITIONED = frozenset({NAV_WAYPOINT, NAV_LOITER_UNLIM, NAV_LOITER_TURNS, NAV_LOITER_TIME, NAV_LAND, NAV_TAKEOFF,
                        NAV_LOITER_TO_ALT})  # fmt: skip


def command_name(command: int) -> str:
    """``MAV_CMD_<name>`` of a command number (bvlos's table, else pymavlink's when it is installed)."""
    if command in COMMAND_NAMES:
        return f"MAV_CMD_{COMMAND_NAMES[command]}"
    try:
        from pymavlink.dialects.v20 import common  # optional: bvlos does not depend on pymavlink
    except ImportError:  # pragma: no cover - pymavlink is a test dependency
        return "unknown to bvlos"
    entry = common.enums["MAV_CMD"].get(command)
    return entry.name if entry is not None and not entry.name.endswith("ENUM_END") else "not a MAV_CMD"


@dataclass
class Speeds:
    """Speeds the legs are timed with, m/s: cruise (horizontal legs), climb and descent (vertical ones)."""

    cruise: float
    climb: float
    descent: float


@dataclass
class AutopilotLine:
    """The line flown through a mission's items.

    Attributes
    ----------
    points
        float64 (k, 3): ``x, y`` (the caller's CRS) and the altitude (the caller's frame); point 0 where the
        vehicle starts (home).
    kinds
        int64 (k - 1,): ``TAKEOFF``, ``CRUISE`` or ``LANDING`` per leg.
    leg_s
        float64 (k - 1,): each leg's flight time, seconds, at the plan's speeds.
    wait_s
        Seconds spent still or circling beyond the legs' times (holds, delays, loiter times).
    end
        What ends the line ("landing", "return to launch", "unlimited loiter") or None (the last item).
    inserted_takeoff
        The item (its ``index``) whose altitude the vehicle climbed to straight up from home because the mission has
        no ``NAV_TAKEOFF`` before it (module docstring), or None.
    """

    points: NDArray[np.float64]
    kinds: NDArray[np.int64]
    leg_s: NDArray[np.float64]
    wait_s: float
    end: str | None
    inserted_takeoff: int | None = None


@dataclass
class _Flight:
    """The vehicle's state while the items run."""

    where: Callable[[PlannedItem], str]
    speeds: Speeds
    default: Speeds
    points: list[tuple[float, float, float]]
    kinds: list[int] = field(default_factory=list)
    leg_s: list[float] = field(default_factory=list)
    wait_s: float = 0.0
    held: float | None = None  # a DO_CHANGE_ALTITUDE held to the next item with a position
    airborne: bool = False  # False until the first climb from home (a take-off, or the one inserted before a move)
    inserted: int | None = None  # the item a take-off was inserted for

    def lift_off(self, alt: float, item: PlannedItem | None = None) -> None:
        """Leave the ground: straight up at home to ``alt`` (when above it), a take-off leg; ``item``: the item the
        climb is inserted for (None: a ``NAV_TAKEOFF``)."""
        if self.airborne:
            return
        self.airborne = True
        x, y, here = self.here
        if alt > here:
            self.to(x, y, alt, TAKEOFF)
            self.inserted = None if item is None else item.index

    @property
    def here(self) -> tuple[float, float, float]:
        return self.points[-1]

    def leg_time(self, a: tuple[float, float, float], b: tuple[float, float, float], kind: int) -> float:
        flat = math.hypot(b[0] - a[0], b[1] - a[1])
        rise = b[2] - a[2]
        if kind == TAKEOFF or (flat < 1e-6 and rise > 0):
            return abs(rise) / self.speeds.climb
        if kind == LANDING or flat < 1e-6:
            return abs(rise) / self.speeds.descent
        return math.hypot(flat, rise) / self.speeds.cruise

    def to(self, x: float, y: float, alt: float, kind: int = CRUISE) -> None:
        a, b = self.here, (x, y, alt)
        if math.hypot(b[0] - a[0], b[1] - a[1]) < 1e-6 and abs(b[2] - a[2]) < 1e-9:
            return
        self.leg_s.append(self.leg_time(a, b, kind))
        self.points.append(b)
        self.kinds.append(kind)

    def group_time(self, start: int, seconds: float) -> None:
        """Make the legs from ``start`` on take ``seconds`` in all, at least their flying time (the rest waits)."""
        flown = sum(self.leg_s[start:])
        self.wait_s += max(0.0, seconds - flown)


def _fail(where: str, what: str) -> InputError:
    return InputError(f"{where}: {what}")


def _finite(item: PlannedItem, k: int, where: str, name: str) -> float:
    value = float(item.params[k - 1])
    if not math.isfinite(value):
        raise _fail(where, f"param{k} ({name}) is {value}; bvlos needs a number")
    return value


def unrolled(items: Sequence[PlannedItem], where: Callable[[PlannedItem], str]) -> Iterator[PlannedItem]:
    """The items in the order an autopilot runs them: every ``DO_JUMP`` followed its repeat count (param2) of times,
    to the item numbered param1 (an item's ``jump_id``), its counter never reset.

    Raises
    ------
    InputError
        A jump forever (-1) or to no item, a count not whole, or more than
        [`MAX_UNROLLED_ITEMS`][bvlos.plan.autopilot.MAX_UNROLLED_ITEMS] items run.
    """
    position = {item.jump_id: i for i, item in reversed(list(enumerate(items)))}
    done: dict[int, int] = {}
    i = run = 0
    while i < len(items):
        item = items[i]
        run += 1
        if run > MAX_UNROLLED_ITEMS:
            raise _fail(
                where(item), f"the jumps unroll to more than {MAX_UNROLLED_ITEMS:,} items; bvlos checks no more"
            )
        if item.command != DO_JUMP:
            yield item
            i += 1
            continue
        target = _finite(item, 1, where(item), "the item to jump to")
        repeat = _finite(item, 2, where(item), "the repeat count")
        if repeat == -1:
            raise _fail(where(item), "a DO_JUMP repeated forever (param2 = -1) never ends; bvlos cannot check it")
        if repeat < 0 or repeat != int(repeat) or target != int(target) or int(target) not in position:
            raise _fail(where(item), f"a DO_JUMP to item {target:g}, {repeat:g} times: no such item or not a whole "
                        "count ≥ 0")  # fmt: skip
        if done.get(i, 0) < repeat:
            done[i] = done.get(i, 0) + 1
            i = position[int(target)]
        else:
            i += 1


def circle(centre: tuple[float, float], radius: float, alt: float, spacing: float | None = None) -> NDArray:
    """float64 (n + 1, 3): the closed polygon circumscribed about a circle (``radius`` > 0 clockwise, < 0
    counter-clockwise, metres) at ``alt``, starting due east; points at most ``spacing`` metres apart if given."""
    r = abs(radius)
    n = math.ceil(math.pi / math.acos(1.0 / (1.0 + CIRCLE_TOLERANCE_M / r)))
    if spacing is not None:
        n = max(n, math.ceil(2 * math.pi * r / spacing))
    n = min(max(n, 16), 4096)
    big = r / math.cos(math.pi / n)
    turn = -1.0 if radius > 0 else 1.0  # clockwise: the angle decreases
    angle = turn * np.linspace(0.0, 2 * math.pi, n + 1)
    angle[-1] = 0.0
    return np.column_stack([centre[0] + big * np.cos(angle), centre[1] + big * np.sin(angle), np.full(n + 1, alt)])


def _radius(item: PlannedItem, k: int, where: str, *, multirotor: bool, required: bool) -> float:
    radius = _finite(item, k, where, "the loiter radius")
    if abs(radius) > MAX_LOITER_RADIUS_M:
        raise _fail(where, f"a loiter radius of {radius:g} m; bvlos checks up to {MAX_LOITER_RADIUS_M:g} m")
    if radius == 0 and (required or not multirotor):
        raise _fail(where, f"loiter radius (param{k}) 0 is the autopilot's default (ArduPilot WP_LOITER_RAD, PX4 "
                    "NAV_LOITER_RAD), which bvlos does not know; give the radius")  # fmt: skip
    return radius


def _fly_circle(f: _Flight, radius: float, alt: float, seconds: float | None) -> None:
    """Out from the centre (where the vehicle is), once round, back; ``seconds``: the time spent there in all."""
    x, y, _ = f.here
    start = len(f.leg_s)
    if radius != 0:
        for px, py, pa in circle((x, y), radius, alt):
            f.to(float(px), float(py), float(pa))
        f.to(x, y, alt)
    if seconds is not None:
        f.group_time(start, seconds)


def _sweep(f: _Flight, radius: float, low_first: float, other: float) -> None:
    """A circle swept through every altitude between ``low_first`` and ``other``: at each point of it, up or down
    to the other altitude and on at that one (LOITER_TO_ALT's spiral, at any number of turns, lies in it)."""
    x, y, _ = f.here
    ring = circle((x, y), radius, low_first, spacing=SWEEP_SPACING_M)
    alts = (low_first, other)
    f.to(float(ring[0, 0]), float(ring[0, 1]), low_first)
    side = 0
    for px, py, _ in ring[1:]:
        f.to(f.here[0], f.here[1], alts[1 - side])
        side = 1 - side
        f.to(float(px), float(py), alts[side])
    f.to(f.here[0], f.here[1], other)
    f.to(x, y, other)


def _target(item: PlannedItem, where: str, to_xy: Callable[[float, float], tuple[float, float]],
            here: tuple[float, float, float], may_stay: bool) -> tuple[float, float]:  # fmt: skip
    """The item's position: its lat, lon (both 0: where the vehicle is, as ArduPilot reads it; NaN too for a
    take-off or landing, ``may_stay``)."""
    lat, lon = float(item.params[4]), float(item.params[5])
    if (lat == 0 and lon == 0) or (may_stay and math.isnan(lat) and math.isnan(lon)):
        return here[0], here[1]
    if not (math.isfinite(lat) and math.isfinite(lon)):
        raise _fail(where, f"latitude {lat}, longitude {lon}: the item has no position")
    return to_xy(lon, lat)


def _positioned(f: _Flight, item: PlannedItem, where: str, to_xy: Callable[[float, float], tuple[float, float]],
                altitude: Callable[[float], float], multirotor: bool) -> str | None:  # fmt: skip
    """Fly one item with a position; what ends the line there, if it does."""
    cmd = item.command
    value = float(item.params[6])
    if not math.isfinite(value):
        raise _fail(where, f"altitude (param7) {'null' if math.isnan(value) else value}; bvlos needs a number "
                    "(null is not 0)")  # fmt: skip
    alt = altitude(value)
    tx, ty = _target(item, where, to_xy, f.here, cmd in (NAV_TAKEOFF, NAV_LAND))
    if cmd != NAV_TAKEOFF:
        f.lift_off(alt, item)  # no NAV_TAKEOFF first: the climb from the ground at home (module docstring)
    cx, cy, calt = f.here
    if f.held is not None and cmd != NAV_TAKEOFF:
        calt = f.held
        f.to(tx, ty, calt)
    f.held = None
    if cmd == NAV_TAKEOFF:
        f.airborne = True
        f.to(cx, cy, alt, TAKEOFF)
        f.to(tx, ty, alt)
        return None
    if cmd == NAV_LAND:
        f.to(tx, ty, calt)
        f.to(tx, ty, alt, LANDING)
        return "landing"
    if cmd == NAV_LOITER_TO_ALT:
        f.to(tx, ty, calt)
        radius = _radius(item, 2, where, multirotor=multirotor, required=False)
        if radius == 0:
            f.to(tx, ty, alt)
        else:
            _sweep(f, radius, calt, alt)
        return None
    f.to(tx, ty, alt)
    if cmd == NAV_WAYPOINT:
        hold = _finite(item, 1, where, "the hold time")
        if _finite(item, 3, where, "the pass radius") != 0:
            raise _fail(where, "a pass radius (param3) other than 0 flies beside the waypoint; bvlos checks waypoints "
                        "flown through")  # fmt: skip
        if hold < 0:
            raise _fail(where, f"a hold time of {hold:g} s")
        f.wait_s += hold
        return None
    if cmd == NAV_LOITER_TIME:
        seconds = _finite(item, 1, where, "the loiter time")
        if seconds < 0:
            raise _fail(where, f"a loiter time of {seconds:g} s")
        _fly_circle(f, _radius(item, 3, where, multirotor=multirotor, required=False), alt, seconds)
        return None
    if cmd == NAV_LOITER_TURNS:
        turns = _finite(item, 1, where, "the turns")
        if turns < 0:
            raise _fail(where, f"{turns:g} turns")
        radius = _radius(item, 3, where, multirotor=multirotor, required=True)
        _fly_circle(f, radius, alt, turns * 2 * math.pi * abs(radius) / f.speeds.cruise)
        return None
    _fly_circle(f, _radius(item, 3, where, multirotor=multirotor, required=False), alt, None)  # LOITER_UNLIM
    return "unlimited loiter"


def _change_speed(f: _Flight, item: PlannedItem, where: str) -> None:
    kind = _finite(item, 1, where, "the speed type")
    speed = _finite(item, 2, where, "the speed")
    names = {0.0: "cruise", 1.0: "cruise", 2.0: "climb", 3.0: "descent"}
    if kind not in names:
        raise _fail(where, f"speed type {kind:g}; bvlos knows 0 (air), 1 (ground), 2 (climb), 3 (descent)")
    if speed == -1:
        return
    if speed == -2:
        speed = getattr(f.default, names[kind])
    if not speed > 0:
        raise _fail(where, f"a speed of {speed:g} m/s; bvlos needs a positive speed (or -1, -2)")
    setattr(f.speeds, names[kind], speed)


def fly(
    items: Sequence[PlannedItem],
    *,
    home: tuple[float, float, float],
    to_xy: Callable[[float, float], tuple[float, float]],
    altitude: Callable[[float], float],
    speeds: Speeds,
    where: Callable[[PlannedItem], str],
    multirotor: bool = True,
    frames: frozenset[int] = frozenset(),
) -> AutopilotLine:
    """Run a mission's items from ``home`` (module docstring, [`ACCEPTED`][bvlos.plan.autopilot.ACCEPTED]).

    Parameters
    ----------
    items
        The mission items after home, in file order.
    home
        ``(x, y, altitude)`` where the vehicle starts.
    to_xy
        ``(lon, lat)`` degrees -> ``(x, y)`` metres.
    altitude
        An item's altitude (param7) -> the altitude of the line's points.
    speeds
        The drone's speeds (changed by ``DO_CHANGE_SPEED``; ``-2`` returns to these).
    where
        An item -> the start of its messages (the file and the item's number).
    multirotor
        Whether a loiter of radius 0 hovers (else it is refused: the autopilot's default radius is unknown).
    frames
        The frames a ``DO_CHANGE_ALTITUDE`` may give (the plan's own).

    Raises
    ------
    InputError
        A command not in [`ACCEPTED`][bvlos.plan.autopilot.ACCEPTED] ("command N (MAV_CMD_...) is not checked by
        bvlos"), or a parameter bvlos cannot follow; the message names the item.
    """
    default = Speeds(speeds.cruise, speeds.climb, speeds.descent)
    f = _Flight(where=where, speeds=Speeds(speeds.cruise, speeds.climb, speeds.descent), default=default,
                points=[home])  # fmt: skip
    end = None
    for item in unrolled(items, where):
        cmd, at = item.command, where(item)
        if cmd not in ACCEPTED:
            raise _fail(at, f"command {cmd} ({command_name(cmd)}) is not checked by bvlos; remove it, or check the "
                        "plan another way (bvlos checks the commands listed in docs/cli.md)")  # fmt: skip
        if cmd in POSITIONED:
            end = _positioned(f, item, at, to_xy, altitude, multirotor)
        elif cmd == NAV_RETURN_TO_LAUNCH:
            end = "return to launch"
        elif cmd == NAV_DELAY:
            delay = _finite(item, 1, at, "the delay")
            if delay < 0:
                raise _fail(at, "a NAV_DELAY until a time of day (param1 = -1); bvlos needs the delay in seconds")
            f.wait_s += delay
        elif cmd == DO_CHANGE_SPEED:
            _change_speed(f, item, at)
        elif cmd == DO_CHANGE_ALTITUDE:
            frame = _finite(item, 2, at, "the frame")
            if frame not in frames:
                raise _fail(at, f"a DO_CHANGE_ALTITUDE in frame {frame:g}; bvlos reads it in the plan's frame "
                            f"({', '.join(str(x) for x in sorted(frames))})")  # fmt: skip
            new = altitude(_finite(item, 1, at, "the altitude"))
            f.lift_off(new, item)
            f.to(f.here[0], f.here[1], new)
            f.held = new
        if end is not None:
            break
    return AutopilotLine(
        points=np.array(f.points, dtype=np.float64), kinds=np.array(f.kinds, dtype=np.int64),
        leg_s=np.array(f.leg_s, dtype=np.float64), wait_s=f.wait_s, end=end, inserted_takeoff=f.inserted,
    )  # fmt: skip
