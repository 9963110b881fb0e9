"""Flown lines for ground-control software: QGroundControl ``.plan`` files, MAVLink WPL 110 waypoint
lists and KML.

Every export is built from a route's **flown line** ([`FlownLine`][bvlos.plan.flight.FlownLine]), and only
for results with status ``ok``: a rejected route gets no plan.

Mission items (one list for the ``.plan`` and the ``.waypoints`` file)
    1. Home (``plannedHomePosition``; row 0 of the ``.waypoints``) at the start point, on the
       surface the drone stands on: the ground, or the roof (its altitude is then ``home_altitude_m``
       and the plan's metadata says so).
    2. ``MAV_CMD_NAV_TAKEOFF`` (22) at home, to the first cruise altitude. It covers the take-off
       column, so the column's top is not repeated as a waypoint. Without a take-off column (the
       paper preset, ``[flight] takeoff = false``) the plan takes off all the same, from the ground at
       the start's cell centre straight up to the start cube
       ([`MissionResult.uploaded`][bvlos.plan.results.MissionResult.uploaded]): that climb goes through
       whatever stands under the start (a building, when the start is inside one); bvlos checks it
       and lists what it hits in the route's ``violations`` and the plan's ``bvlos.violations``, but
       the route's status is its own (the paper preset reproduces the model).
    3. ``MAV_CMD_DO_CHANGE_SPEED`` (178; param1 = 1 ground speed, param2 = the drone's
       ``cruise_speed_mps``, param3 = -1 throttle unchanged) in ``MAV_FRAME_MISSION`` (2), no
       position: the speed the ground-risk model assumed.
    4. ``MAV_CMD_NAV_WAYPOINT`` (16) at every cruise waypoint after the take-off (tower split points
       are not waypoints), the last one above the goal.
    5. The end item of ``[flight] end``: ``land`` = ``MAV_CMD_NAV_LAND`` (21) at the goal, a
       vertical descent from the last waypoint; ``rtl`` = ``MAV_CMD_NAV_RETURN_TO_LAUNCH`` (20, the
       autopilot's return path, not planned nor verified by bvlos); ``loiter`` =
       ``MAV_CMD_NAV_LOITER_UNLIM`` (17) at the last waypoint; ``none`` writes none. ``land`` is the
       default of both presets; without a landing column (the paper preset) the descent from the goal
       cube to the ground below it is checked as the take-off above is.

Altitudes with a DEM (the flown line's ``ground_amsl``)
    Items with a position use ``MAV_FRAME_GLOBAL`` (0) and QGroundControl's ``AltitudeMode`` 2
    (absolute; ``globalPlanAltitudeMode`` 2): param7 = ``Altitude`` = the point's altitude above mean
    sea level (EGM96), the altitude bvlos planned and verified above the ground under it
    ([`FlownLine.amsl`][bvlos.plan.flight.FlownLine.amsl]); the land item is the goal's surface AMSL.
    ``plannedHomePosition`` is ``[lat, lon, AMSL]`` of the surface the drone takes off from (the terrain
    at the start, plus the roof's height for a roof take-off). Each item's altitude above ground is in
    the plan's ``bvlos`` metadata (``item_altitudes_agl_m``, one per item, null for items without a
    position), and row 0 of the ``.waypoints`` is home in frame 0 at that AMSL altitude.

Altitudes over flat ground (no DEM)
    Items with a position use ``MAV_FRAME_GLOBAL_RELATIVE_ALT`` (3): metres above home. bvlos plans
    altitudes above the ground of a box taken as flat, so an item's altitude is its altitude above
    ground minus the home altitude (a roof take-off at 20 m and a cruise at 60 m above ground write
    40 m). This is right only on flat ground: where the terrain rises or falls from home the drone
    flies that much lower or higher above it. The plan's metadata says so; terrain frames are not
    written. A landing on a roof at the goal writes the roof's altitude relative to home.
    bvlos knows no altitude above mean sea level then, but QGroundControl requires a home altitude
    (``plannedHomePosition``, read as AMSL) and the WPL format a number in row 0 (frame 0, AMSL):
    both hold the home's height above the ground (0, or the roof's height), the number ``bvlos
    verify`` reads back; the ``.plan``'s metadata says it is not AMSL (``planned_home_altitude``), and
    the vehicle's own home replaces it on upload. The relative items do not depend on it.

Yaw
    ``param4`` (yaw) of the take-off, waypoint, land and loiter items is NaN: keep the heading
    (0 would turn the nose north). QGroundControl writes a NaN parameter as JSON ``null`` and reads
    ``null`` back as NaN, so the ``.plan`` holds ``null``; the ``.waypoints`` file writes ``nan``,
    which pymavlink's ``mavwp`` loader and QGroundControl read as NaN.

Geofence (``.plan`` only)
    The zones that block every level, whole (not clipped at the box) and buffered by
    ``[flight] zone_buffer_m`` (the zones as the planner used them), within ``fence_margin_m`` of the
    route, simplified conservatively by [`bvlos.export.fence.build_fence`][bvlos.export.fence.build_fence] to at most
    ``fence_max_vertices`` vertices in total and at least the horizontal clearance (≥ 1 m) from the
    route, and the drone's braking distance at cruise speed under the operational preset (an autopilot with
    predictive geofencing must not find its stopping point inside the fence). A buffered zone that comes closer than
    that to the route is fenced unbuffered; a zone left
    out all the same (or for the vertex budget) is a [`FenceWarning`][bvlos.errors.FenceWarning].
"""

from __future__ import annotations

import json
import logging
import math
import warnings
from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any
from xml.sax.saxutils import escape

import geopandas as gpd
import numpy as np
import shapely
from numpy.typing import NDArray
from pyproj import Transformer

from bvlos.config.flight import Flight
from bvlos.config.parameters import DroneProfile
from bvlos.errors import FenceWarning
from bvlos.export.fence import BEYOND_MARGIN, OVER_BUDGET, WITHIN_CLEARANCE, Fence, build_fence
from bvlos.export.outdir import unique_stems
from bvlos.export.timeline import time_properties
from bvlos.geometry import split_antimeridian
from bvlos.grid import Grid
from bvlos.ingest.nofly import every_level_mask
from bvlos.plan.flight import LANDING, TAKEOFF, FlownLine
from bvlos.plan.results import MissionResult
from bvlos.plan.verify import volume_labels

log = logging.getLogger(__name__)

#: MAVLink commands used.
MAV_CMD_NAV_WAYPOINT, MAV_CMD_NAV_LOITER_UNLIM, MAV_CMD_NAV_RETURN_TO_LAUNCH = 16, 17, 20
MAV_CMD_NAV_LAND, MAV_CMD_NAV_TAKEOFF, MAV_CMD_DO_CHANGE_SPEED = 21, 22, 178
#: MAVLink frames used: absolute (AMSL; the home row of the WPL, every item with a DEM), mission (no position),
#: relative to home (over flat ground).
MAV_FRAME_GLOBAL, MAV_FRAME_MISSION, MAV_FRAME_GLOBAL_RELATIVE_ALT = 0, 2, 3
#: QGroundControl firmware and vehicle types: PX4, multirotor.
FIRMWARE_PX4, VEHICLE_MULTIROTOR = 12, 2
#: QGroundControl's altitude modes (``QGroundControlQmlGlobal::AltitudeFrame``): relative to launch (frame 3),
#: absolute AMSL (frame 0).
ALTITUDE_MODE_RELATIVE, ALTITUDE_MODE_ABSOLUTE = 1, 2
#: The QGroundControl altitude mode of each MAVLink frame bvlos writes an item with a position in.
ALTITUDE_MODES = {MAV_FRAME_GLOBAL_RELATIVE_ALT: ALTITUDE_MODE_RELATIVE, MAV_FRAME_GLOBAL: ALTITUDE_MODE_ABSOLUTE}
#: The least plan-view distance of a geofence polygon from the route, metres.
MIN_FENCE_CLEARANCE_M = 1.0
#: What the plan's metadata says about the altitude frame.
ALTITUDE_NOTE = (
    "altitudes are MAV_FRAME_GLOBAL_RELATIVE_ALT (3), metres above home; bvlos plans altitudes above the ground of "
    "a box taken as flat, so each is the altitude above ground minus the home altitude; this is right only on flat "
    "ground: where the terrain rises or falls from home, the drone flies that much lower or higher above it"
)
#: What the plan's metadata says about the altitude frame with a DEM.
ABSOLUTE_NOTE = (
    "altitudes are MAV_FRAME_GLOBAL (0), QGroundControl AltitudeMode 2 (absolute): metres above mean sea level "
    "(EGM96), each the altitude bvlos planned above the ground under the point plus that ground's height AMSL "
    "from the DEM; item_altitudes_agl_m holds the altitudes above ground"
)
#: What the plan's metadata says about plannedHomePosition's altitude over flat ground.
FLAT_HOME_NOTE = (
    "metres above the ground (no DEM: bvlos knows no altitude above mean sea level), not AMSL; QGroundControl "
    "requires the field and reads it as AMSL, so its AMSL figures are off by the ground's height; the items are "
    "relative to home and do not depend on it, and the vehicle's own home replaces it on upload"
)


@dataclass(frozen=True)
class MissionItem:
    """One MAVLink mission item.

    Attributes
    ----------
    command
        ``MAV_CMD`` number.
    frame
        ``MAV_FRAME`` of items with a position: 0 (absolute, with a DEM) or 3 (relative to home, over
        flat ground); 2 (mission) for the others.
    params
        The seven parameters; for items with a position param5/param6 are latitude/longitude
        (degrees, WGS 84) and param7 the altitude (frame 0: metres AMSL, EGM96; frame 3: metres above
        home). NaN = unset (the yaw).
    altitude_agl_m
        The item's altitude above the ground under it, metres; NaN for items without a position.
    """

    command: int
    frame: int
    params: tuple[float, float, float, float, float, float, float]
    altitude_agl_m: float = math.nan

    @property
    def has_position(self) -> bool:
        return self.frame != MAV_FRAME_MISSION


@dataclass(frozen=True)
class FlightPlan:
    """What a ``.plan`` / ``.waypoints`` file holds for one mission.

    Attributes
    ----------
    mission
        The mission's name.
    home
        ``(lat, lon, altitude)`` of home: degrees WGS 84, metres above ground (the roof's height
        for a roof take-off, else 0).
    home_amsl_m
        The surface home stands on, metres AMSL (EGM96: the terrain at the start plus the roof's
        height); None over flat ground.
    on_roof
        Whether home is on a roof.
    landing_altitude_m
        The surface at the goal, metres above ground.
    items
        The mission items after home.
    fence
        Exclusion polygons, WGS 84 (lon, lat).
    fence_left_out
        One line per zone near the route that is not in the fence, with the reason.
    end
        ``[flight] end``.
    added
        The vertical legs the plan flies that the route has not (``"take-off"``, ``"landing"``; the paper preset).
    violations
        What those legs hit (one line each; the route's status does not depend on them).
    time
        The mission's time: ``departure``, ``arrival``, ``validity`` and ``zone_passes``
        ([`bvlos.export.timeline`][bvlos.export.timeline]), or the note that it has none.
    """

    mission: str
    home: tuple[float, float, float]
    on_roof: bool
    landing_altitude_m: float
    items: tuple[MissionItem, ...]
    end: str
    fence: list[shapely.Polygon] = field(default_factory=list)
    fence_left_out: list[str] = field(default_factory=list)
    home_amsl_m: float | None = None
    added: tuple[str, ...] = ()
    violations: list[str] = field(default_factory=list)
    time: dict[str, Any] = field(default_factory=dict)

    @property
    def absolute(self) -> bool:
        """Whether the items are absolute (frame 0, AMSL): a plan over a DEM."""
        return self.home_amsl_m is not None


def _lat_lon(grid: Grid, point: NDArray[np.float64]) -> tuple[float, float]:
    lon, lat = grid.to_lonlat(point[0], point[1])
    return float(lat), float(lon)


def _positioned(command: int, lat: float, lon: float, alt: tuple[int, float, float]) -> MissionItem:
    frame, value, agl = alt
    return MissionItem(command, frame, (0.0, 0.0, 0.0, math.nan, lat, lon, value), agl)


def mission_items(line: FlownLine, grid: Grid, *, cruise_speed_mps: float, end: str) -> list[MissionItem]:
    """The mission items of a flown line (module docstring): take-off, speed, waypoints, end item.

    Items with a position are absolute (frame 0, metres AMSL) when the line has ``ground_amsl`` (a DEM), else
    relative to home (frame 3).

    Parameters
    ----------
    line
        The flown line (x, y in the grid's CRS, altitude above ground; ``ground_amsl`` or None).
    grid
        Its grid.
    cruise_speed_mps
        param2 of ``DO_CHANGE_SPEED``, m/s (> 0).
    end
        ``land``, ``rtl``, ``loiter`` or ``none``.
    """
    if not (cruise_speed_mps > 0 and math.isfinite(cruise_speed_mps)):
        raise ValueError(f"cruise_speed_mps = {cruise_speed_mps}; expected m/s > 0")
    if end not in ("land", "rtl", "loiter", "none"):
        raise ValueError(f"end = {end!r}; expected 'land', 'rtl', 'loiter' or 'none'")
    pts, kinds, home, ground = line.points, line.leg_kind, line.home_altitude_m, line.ground_amsl

    def alt(i: int) -> tuple[int, float, float]:  # (frame, param7, altitude above ground) of point i
        agl = float(pts[i, 2])
        if ground is None:
            return MAV_FRAME_GLOBAL_RELATIVE_ALT, agl - home, agl
        return MAV_FRAME_GLOBAL, agl + float(ground[i]), agl

    first = 1 if kinds.size and kinds[0] == TAKEOFF else 0  # the first cruise point
    last = len(pts) - 2 if kinds.size and kinds[-1] == LANDING else len(pts) - 1  # the last cruise point
    lat0, lon0 = _lat_lon(grid, pts[0])
    if first:
        items = [_positioned(MAV_CMD_NAV_TAKEOFF, lat0, lon0, alt(first))]
    else:  # a line without a take-off leg (flight_plan adds one: MissionResult.plan_line): starts at the start cube
        items = [_positioned(MAV_CMD_NAV_WAYPOINT, lat0, lon0, alt(0))]
    items.append(
        MissionItem(MAV_CMD_DO_CHANGE_SPEED, MAV_FRAME_MISSION, (1.0, float(cruise_speed_mps), -1.0, 0, 0, 0, 0))
    )
    for i in range(first + 1, last + 1):
        if line.waypoint[i]:
            lat, lon = _lat_lon(grid, pts[i])
            items.append(_positioned(MAV_CMD_NAV_WAYPOINT, lat, lon, alt(i)))
    if end == "land":
        lat, lon = _lat_lon(grid, pts[-1])
        land = line.landing_altitude_m
        where = (
            (MAV_FRAME_GLOBAL_RELATIVE_ALT, land - home, land) if ground is None
            else (MAV_FRAME_GLOBAL, land + float(ground[-1]), land)
        )  # fmt: skip
        items.append(_positioned(MAV_CMD_NAV_LAND, lat, lon, where))
    elif end == "rtl":
        items.append(MissionItem(MAV_CMD_NAV_RETURN_TO_LAUNCH, MAV_FRAME_MISSION, (0.0,) * 7))  # type: ignore[arg-type]
    elif end == "loiter":
        lat, lon = _lat_lon(grid, pts[last])
        items.append(_positioned(MAV_CMD_NAV_LOITER_UNLIM, lat, lon, alt(last)))
    return items


# ----------------------------------------------------------------------------------------------
# The geofence


@dataclass(frozen=True)
class FenceZones:
    """The zones a geofence may hold: those that block every level, in the grid's CRS.

    Attributes
    ----------
    raw, buffered
        object (q,): the zone shapes as read, and buffered by ``zone_buffer_m``.
    labels
        object (q,): their names in messages (``zone 'EFR12'``).
    """

    raw: NDArray[np.object_]
    buffered: NDArray[np.object_]
    labels: NDArray[np.object_]

    def __len__(self) -> int:
        return int(self.raw.size)


def fence_zones(
    zones: gpd.GeoDataFrame | None, grid: Grid, *, zone_buffer_m: float = 0.0, margin_m: float = 2000.0
) -> FenceZones:
    """The zones that block every level of the grid (``lower_m``/``upper_m`` over the whole flight band),
    whole, in the grid's CRS, within ``margin_m`` of the box (metres).

    Zones with vertical limits inside the flight band (e.g. blocked only above 50 m) are left out:
    an exclusion polygon forbids every height.
    """
    empty = np.empty(0, dtype=object)
    if zones is None or zones.empty:
        return FenceZones(empty, empty, empty)
    if zones.crs is None:
        raise ValueError("zones have no CRS; set one (GeoDataFrame.set_crs)")
    gdf = zones[every_level_mask(zones, grid)]
    if gdf.empty:
        return FenceZones(empty, empty, empty)
    if gdf.crs != grid.crs:
        xmin, ymin, xmax, ymax = grid.raster_bounds
        pad = margin_m + zone_buffer_m + grid.cell_size
        t = Transformer.from_crs(grid.crs, gdf.crs, always_xy=True)
        bounds = t.transform_bounds(xmin - pad, ymin - pad, xmax + pad, ymax + pad, densify_pts=21)
        if all(math.isfinite(b) for b in bounds):
            gdf = gdf.iloc[np.sort(gdf.sindex.query(shapely.box(*bounds), predicate="intersects"))]
        gdf = gdf.to_crs(grid.crs)
    raw = gdf.geometry.to_numpy()
    buffered = shapely.buffer(raw, zone_buffer_m, quad_segs=8) if zone_buffer_m > 0 else raw
    return FenceZones(raw=raw, buffered=buffered, labels=volume_labels(gdf, "zone"))


def _left_out_text(
    zones: FenceZones, zone: int, reason: str, distance_m: float, clearance_m: float, budget: int
) -> str:
    label = zones.labels[zone]
    if reason == WITHIN_CLEARANCE:
        why = f"the route passes {distance_m:.1f} m from it, within the {clearance_m:g} m fence clearance"
    elif reason == OVER_BUDGET:
        why = f"no vertices left of the {budget} the autopilot keeps (fence_max_vertices)"
    else:
        why = reason
    return f"{label} ({distance_m:.0f} m from the route): {why}"


def route_fence(
    zones: FenceZones, line: FlownLine, flight: Flight, *, mission: str = "", braking_distance_m: float = 0.0
) -> tuple[Fence, list[str]]:
    """The geofence of one flown line, and the zones near it left out (one line each, warned).

    The clearance is the largest of the horizontal clearance, ``braking_distance_m`` (the drone's braking distance at
    cruise speed, [`Drone.braking_distance_m`][bvlos.config.drones.Drone.braking_distance_m]: an autopilot that
    predicts its stopping point must not find it in the fence) and
    [`MIN_FENCE_CLEARANCE_M`][bvlos.export.groundcontrol.MIN_FENCE_CLEARANCE_M]; a buffered zone closer than that to the
    line is fenced as it was read (the buffer is the planner's margin, the zone itself is the limit).
    """
    xy = np.asarray(line.points[:, :2], dtype=float)
    clearance = max(float(flight.horizontal_clearance_m), float(braking_distance_m), MIN_FENCE_CLEARANCE_M)
    if len(zones) == 0:
        return Fence(polygons=[], zone=np.zeros(0, np.int64), left_out=[]), []
    route = shapely.linestrings(xy) if len(xy) > 1 else shapely.points(xy[0])
    near = shapely.distance(zones.buffered, route) < clearance
    shapes = np.where(near, zones.raw, zones.buffered)
    if near.any():
        log.info(
            "mission '%s': %d zone(s) fenced without the zone buffer (the route passes near it)", mission, near.sum()
        )
    fence = build_fence(
        list(shapes), [xy], clearance_m=clearance, margin_m=flight.fence_margin_m,
        max_vertices=flight.fence_max_vertices, mission=mission,
    )  # fmt: skip
    left = [
        _left_out_text(zones, lo.zone, lo.reason, lo.distance_m, clearance, flight.fence_max_vertices)
        for lo in fence.left_out
        if lo.reason != BEYOND_MARGIN
    ]
    for text in left:
        warnings.warn(f"mission '{mission}': geofence leaves out {text}", FenceWarning, stacklevel=2)
    return fence, left


def _to_wgs84(polygons: Sequence[shapely.Polygon], grid: Grid) -> list[shapely.Polygon]:
    """The fence polygons in WGS 84; one across the antimeridian as its parts cut at ±180, each a fence polygon of its
    own (a ground station reads a polygon's longitudes as plane coordinates)."""
    out: list[shapely.Polygon] = []
    for p in polygons:
        xy = np.asarray(p.exterior.coords)
        lon, lat = grid.to_lonlat(xy[:, 0], xy[:, 1])
        cut = split_antimeridian(shapely.Polygon(np.column_stack([lon, lat])))
        out.extend(cut.geoms if isinstance(cut, shapely.MultiPolygon) else [cut])
    return out


def flight_plan(
    result: MissionResult,
    grid: Grid,
    *,
    cruise_speed_mps: float,
    flight: Flight,
    zones: FenceZones | None = None,
    braking_distance_m: float = 0.0,
) -> FlightPlan:
    """The plan of one result with status ``ok`` (ValueError otherwise); ``braking_distance_m`` as
    [`route_fence`][bvlos.export.groundcontrol.route_fence]'s."""
    line = result.plan_line  # the flown line, with the take-off and landing the paper preset plans none of
    if result.status != "ok" or line is None:
        raise ValueError(f"mission '{result.mission.name}' has status {result.status}; only an ok route gets a plan")
    items = mission_items(line, grid, cruise_speed_mps=cruise_speed_mps, end=flight.end)
    fence, left = (
        route_fence(zones, line, flight, mission=result.mission.name, braking_distance_m=braking_distance_m)
        if zones is not None
        else (None, [])
    )
    lat0, lon0 = _lat_lon(grid, line.points[0])
    home_amsl = None if line.ground_amsl is None else float(line.ground_amsl[0]) + line.home_altitude_m
    return FlightPlan(
        mission=result.mission.name, home=(lat0, lon0, line.home_altitude_m), on_roof=line.home_altitude_m > 0,
        landing_altitude_m=line.landing_altitude_m, items=tuple(items), end=flight.end,
        fence=_to_wgs84(fence.polygons, grid) if fence is not None else [], fence_left_out=left,
        home_amsl_m=home_amsl, added=_added_legs(result), violations=[str(v) for v in result.plan_violations],
        time=_plan_time(result, flight.zone_time_buffer_s),
    )  # fmt: skip


def _plan_time(result: MissionResult, buffer_s: float) -> dict[str, Any]:
    """The ``.plan``'s time metadata: departure, arrival, validity window, zones passed while inactive; timed zones
    are never in its fence (a fence holds for the whole flight)."""
    props = time_properties(result, buffer_s)
    keep = ("departure", "arrival", "wait_s", "validity", "zone_passes", "time_note")
    return {k: props[k] for k in keep} | {"timed_zones_note": TIMED_FENCE_NOTE}


#: Why a plan's fence has no timed zone.
TIMED_FENCE_NOTE = (
    "timed zones (active only at times) are not in the geofence, which holds for the whole flight; the route keeps "
    "clear of them at their active times when it takes off within the validity window"
)


def _added_legs(result: MissionResult) -> tuple[str, ...]:
    """The vertical legs of the plan the route has not: ``take-off``, ``landing``."""
    plan, flown = result.uploaded, result.flown
    if plan is None or flown is None:
        return ()
    added = []
    if plan.leg_kind[0] == TAKEOFF and not (flown.leg_kind.size and flown.leg_kind[0] == TAKEOFF):
        added.append("take-off")
    if plan.leg_kind[-1] == LANDING and not (flown.leg_kind.size and flown.leg_kind[-1] == LANDING):
        added.append("landing")
    return tuple(added)


# ----------------------------------------------------------------------------------------------
# The files


def _json_number(value: float, digits: int) -> float | None:
    """A parameter for QGroundControl's JSON: NaN as null (as QGroundControl writes it)."""
    return None if math.isnan(value) else round(float(value), digits)


def _plan_item(seq: int, item: MissionItem) -> dict[str, Any]:
    p = item.params
    digits = (6, 6, 6, 6, 8, 8, 3) if item.has_position else (6,) * 7
    out: dict[str, Any] = {
        "type": "SimpleItem", "autoContinue": True, "command": item.command, "doJumpId": seq, "frame": item.frame,
        "params": [_json_number(v, d) for v, d in zip(p, digits, strict=True)],
    }  # fmt: skip
    if item.has_position:
        out.update(
            {"AMSLAltAboveTerrain": None, "Altitude": round(p[6], 3), "AltitudeMode": ALTITUDE_MODES[item.frame]}
        )
    return out


def qgc_plan(plan: FlightPlan, *, cruise_speed_mps: float) -> dict[str, Any]:
    """A QGroundControl ``.plan`` (JSON, ``fileType`` Plan version 1, mission version 2).

    The top-level ``bvlos`` object (QGroundControl ignores keys it does not know) holds the
    metadata: the mission, the altitude frame (with its flat-ground caveat over flat ground), what
    ``plannedHomePosition``'s altitude is, the home surface, the end item and the zones left out of the
    fence; with a DEM also the home's altitude AMSL and every item's altitude above ground.
    """
    lat0, lon0, home_alt = plan.home
    planned_home = home_alt if plan.home_amsl_m is None else plan.home_amsl_m
    polygons = [
        {"inclusion": False, "version": 1,
         "polygon": [[round(lat, 8), round(lon, 8)] for lon, lat in list(p.exterior.coords)[:-1]]}
        for p in plan.fence
    ]  # fmt: skip
    surface = "roof" if plan.on_roof else "ground"
    meta = {
        "generator": "bvlos",
        "mission": plan.mission,
        "altitude_frame": ABSOLUTE_NOTE if plan.absolute else ALTITUDE_NOTE,
        "planned_home_altitude": "metres above mean sea level (EGM96)" if plan.absolute else FLAT_HOME_NOTE,
        "home_surface": surface,
        "home_altitude_m": round(home_alt, 3),
        "home_note": (
            f"home is on the {surface} at the start point, {home_alt:g} m above ground; plannedHomePosition's "
            + (
                f"altitude is that surface's altitude above mean sea level (EGM96), {plan.home_amsl_m:.3f} m"
                if plan.home_amsl_m is not None
                else "altitude is that height above ground, not above mean sea level (the vehicle's own home "
                "replaces it)"
            )
        ),
        "landing_altitude_m": round(plan.landing_altitude_m, 3),
        "cruise_speed_mps": cruise_speed_mps,
        "end": plan.end,
        "fence_vertices": sum(len(p.exterior.coords) - 1 for p in plan.fence),
        "fence_left_out": list(plan.fence_left_out),
    }
    meta.update(plan.time)
    if plan.added:
        meta["added_legs"] = list(plan.added)
        meta["added_legs_note"] = (
            f"the route (the paper preset) has no {' nor '.join(plan.added)} column: this plan's "
            + " and ".join({"take-off": "take-off climbs straight up from the ground at home",
                            "landing": "landing descends straight down to the ground at the goal"}[a]
                           for a in plan.added)
            + ", through whatever stands there; violations lists what bvlos found on those legs"
        )  # fmt: skip
        meta["violations"] = list(plan.violations)
    if plan.home_amsl_m is not None:
        meta["home_amsl_m"] = round(plan.home_amsl_m, 3)
        meta["item_altitudes_agl_m"] = [
            round(it.altitude_agl_m, 3) if it.has_position else None for it in plan.items
        ]  # one per item of mission.items, in order
    return {
        "fileType": "Plan", "version": 1, "groundStation": "QGroundControl",
        "mission": {
            "version": 2, "firmwareType": FIRMWARE_PX4, "vehicleType": VEHICLE_MULTIROTOR,
            "cruiseSpeed": cruise_speed_mps, "hoverSpeed": cruise_speed_mps / 2,
            "globalPlanAltitudeMode": ALTITUDE_MODE_ABSOLUTE if plan.absolute else ALTITUDE_MODE_RELATIVE,
            "plannedHomePosition": [round(lat0, 8), round(lon0, 8), round(planned_home, 3)],
            "items": [_plan_item(i + 1, item) for i, item in enumerate(plan.items)],
        },
        "geoFence": {"version": 2, "polygons": polygons, "circles": []},
        "rallyPoints": {"version": 2, "points": []},
        "bvlos": meta,
    }  # fmt: skip


def _wpl_number(value: float, digits: int) -> str:
    return "nan" if math.isnan(value) else f"{value:.{digits}f}"


def wpl_text(plan: FlightPlan) -> str:
    """MAVLink ``QGC WPL 110`` text: row 0 is home (frame 0), then the mission items; NaN parameters are
    written ``nan``.

    With a DEM row 0's altitude is the home surface's altitude AMSL (EGM96), as the frame says, and the items
    are absolute too. Over flat ground it is the home's height above ground (0, or the roof's height): the
    format has no comment line to say so and requires a number (module docstring); the items are relative to
    home."""
    lat0, lon0, home_alt = plan.home
    home = home_alt if plan.home_amsl_m is None else plan.home_amsl_m
    rows = [(0, 1, MAV_FRAME_GLOBAL, MAV_CMD_NAV_WAYPOINT, (0.0, 0.0, 0.0, 0.0, lat0, lon0, home))]
    rows += [(i + 1, 0, it.frame, it.command, it.params) for i, it in enumerate(plan.items)]
    lines = ["QGC WPL 110"]
    for index, current, frame, command, p in rows:
        values = [_wpl_number(v, d) for v, d in zip(p, (6, 6, 6, 6, 8, 8, 3), strict=True)]
        lines.append("\t".join([str(index), str(current), str(frame), str(command), *values, "1"]))
    return "\n".join(lines) + "\n"


def kml_document(results: Sequence[MissionResult], grid: Grid) -> str:
    """KML with one ``LineString`` per ok route, every point of its flown line: ``absolute`` with the
    altitudes above mean sea level (EGM96; KML's absolute is above sea level) when the line has a DEM's
    ``ground_amsl``, else ``relativeToGround`` with the altitudes above ground."""
    marks = []
    for r in results:
        if r.status != "ok" or r.flown is None or r.route is None:
            continue
        pts, amsl = r.flown.points, r.flown.amsl
        mode, heights = ("relativeToGround", pts[:, 2]) if amsl is None else ("absolute", amsl)
        lon, lat = grid.to_lonlat(pts[:, 0], pts[:, 1])
        coords = " ".join(f"{a:.8f},{b:.8f},{c:.2f}" for a, b, c in zip(lon, lat, heights, strict=True))
        marks.append(
            f"<Placemark><name>{escape(r.mission.name)}</name>"
            f"<description>flown dependability {r.flown.cost.dependability:.6g}, "
            f"{r.flown.cost.handovers} handover(s)</description>"
            f"<LineString><altitudeMode>{mode}</altitudeMode><coordinates>{coords}</coordinates>"
            "</LineString></Placemark>"
        )
    return ('<?xml version="1.0" encoding="UTF-8"?>\n<kml xmlns="http://www.opengis.net/kml/2.2"><Document>'
            + "".join(marks) + "</Document></kml>\n")  # fmt: skip


def write_ground_control(
    folder: Path,
    results: Sequence[MissionResult],
    grid: Grid,
    drone: DroneProfile,
    flight: Flight,
    zones: FenceZones | None = None,
    braking_distance_m: float = 0.0,
) -> None:
    """Write ``<mission>.plan`` and ``<mission>.waypoints`` for every result with status ``ok``, and ``routes.kml``;
    ``braking_distance_m``: the least distance of the geofence from a route
    ([`route_fence`][bvlos.export.groundcontrol.route_fence])."""
    folder.mkdir(parents=True, exist_ok=True)
    stems = unique_stems(r.mission.name for r in results)  # safe at any length, distinct
    for r in results:
        if r.status != "ok" or r.flown is None:
            continue
        stem = stems[r.mission.name]
        plan = flight_plan(
            r, grid, cruise_speed_mps=drone.cruise_speed_mps, flight=flight, zones=zones,
            braking_distance_m=braking_distance_m,
        )  # fmt: skip
        text = json.dumps(qgc_plan(plan, cruise_speed_mps=drone.cruise_speed_mps), indent=1, allow_nan=False)
        (folder / f"{stem}.plan").write_text(text + "\n", encoding="utf-8")
        (folder / f"{stem}.waypoints").write_text(wpl_text(plan), encoding="utf-8")
    (folder / "routes.kml").write_text(kml_document(results, grid), encoding="utf-8")
