"""``bvlos verify``: the lines of written files checked against an area's original vector inputs.

The files are the ones a flight is drawn with or uploaded from ([`bvlos.io.flightfiles`][bvlos.io.flightfiles]):

``routes.geojson``
    Each feature's LineString is the flown line ``[lon, lat, altitude m above ground]`` (written
    with a DEM, ``[lon, lat, height above the WGS 84 ellipsoid]``, and the altitudes above ground are
    read from its ``altitude_agl_m`` property); its
    ``leg_kinds`` property names the take-off and landing legs (without it, a vertical first leg
    that climbs is the take-off and a vertical last leg that descends the landing) and
    ``waypoint`` which points are waypoints (the others are tower split points). The reported
    dependabilities are recomputed too (below).
``.plan`` (QGroundControl) and ``.waypoints`` (QGC WPL 110)
    The line the autopilot flies through the items from home ([`bvlos.plan.autopilot.fly`][bvlos.plan.autopilot.fly]),
    on the ground (or roof) at its altitude: a plan whose first move is not a ``NAV_TAKEOFF`` climbs straight up at
    home to the first item's altitude (as PX4 does; ArduPilot refuses to start it), checked as a take-off, with a
    warning; ``NAV_TAKEOFF`` straight up, ``NAV_WAYPOINT`` straight legs, ``NAV_LAND`` reached at the current altitude
    and straight down; ``DO_JUMP`` unrolled with its repeat count (forever, or beyond
    [`MAX_UNROLLED_ITEMS`][bvlos.plan.autopilot.MAX_UNROLLED_ITEMS], refused); ``DO_CHANGE_ALTITUDE`` a climb or
    descent held to the next item with a position; ``DO_CHANGE_SPEED``, holds, ``NAV_DELAY`` and loiter times in
    the flight time; ``NAV_LOITER_TIME`` / ``TURNS`` / ``UNLIM`` / ``TO_ALT`` as their circles (a polygon
    circumscribed about each, so the circle is checked against the volumes; radius 0 hovers for a multirotor and is
    refused for a fixed wing, and for ``LOITER_TURNS``). Camera, gimbal, ROI and ``CONDITION_*`` items move
    nothing. Every other command is refused by name ([`ACCEPTED`][bvlos.plan.autopilot.ACCEPTED] is the table,
    docs/cli.md shows it), never skipped. The line ends at ``NAV_LAND``, ``NAV_LOITER_UNLIM`` or
    ``NAV_RETURN_TO_LAUNCH`` (the autopilot's return path is not checked). Altitudes are relative to home (frames 3
    and 6) or all above mean sea level (0, 5); the home altitude above ground is the ``.plan``'s
    ``bvlos.home_altitude_m`` metadata, else the home position's altitude (``plannedHomePosition``, row 0 of a
    ``.waypoints``; null is refused), which bvlos writes as metres above ground: a plan QGroundControl re-saved may
    hold the home's altitude above mean sea level there, and must then be checked from bvlos's own file. An item
    that needs a position or an altitude and has none (null) is refused: null is not 0. Leg i joins point i and
    point i + 1 of that line (point 0 = home).
Timed zones
    A ``routes.geojson`` feature with ``departure`` (RFC 3339 text with its offset) and ``time_s`` (one number per
    position: seconds from the departure, not decreasing) is checked against the area's timed zones (a schedule that
    is not permanent) at those times ([`check_timed_zones`][bvlos.plan.timing.check_timed_zones], the area's
    ``[flight] zone_time_buffer_s``): a zone active while the drone is inside it (with the buffer) is a ``zone``
    violation, one crossed while inactive a [`ZonePass`][bvlos.plan.timing.ZonePass] (``bvlos verify`` prints it as
    a ``zone pass`` line). A feature with ``departure`` and no ``time_s`` is timed at the area's ``[drone]`` speeds.
    A ``.plan`` bvlos wrote for a departure (its ``bvlos.departure``) is timed as the autopilot flies its items, from
    that departure. A feature without ``departure``, a ``.plan`` without one and every ``.waypoints``, is checked with
    every timed zone always active, as before zones had times; a notice says so once per file.
Not checkable
    A GeoJSON feature whose reported figures are not all numbers, or which has no cell path (``cells``,
    ``cell_towers``), is one ``not checkable`` violation (exit status 1), never "all hold".

Checks ([`bvlos.plan.verify.verify_line`][bvlos.plan.verify.verify_line], with the area's clearances): no leg enters an
obstacle volume (footprint + horizontal clearance, top + vertical clearance; the take-off and landing legs
against the bare obstacles) or a zone volume (buffered by ``zone_buffer_m``); cruise altitudes within
``[min_altitude_m, ceiling]``; every point of a cruise leg in a cube that sees a tower (the take-off
and landing columns are exempt); the flight time within ``[drone] endurance_min``. For a GeoJSON
route the dependabilities are recomputed from the layers and compared at 1e-6 relative (violation
``dependability``): ``flown_dependability`` / ``log10_flown_dependability``, ``flown_ground_safeness``,
``flown_link_reliability``, ``flown_handover_success`` and ``flown_handovers`` by the length-weighted score of the
cruise waypoints
([`bvlos.plan.smoothing.line_cost`][bvlos.plan.smoothing.line_cost]), and ``dependability``, ``log10_dependability``,
``ground_safeness``, ``link_reliability``, ``handover_success`` and ``handovers`` of the cell path
(``cells`` with ``cell_towers``), whose every move must be an edge of the area's graph.

Tolerances
    The files round coordinates (1e-7° ≈ 1 cm in a GeoJSON, 1e-8° in a plan; altitudes to 1 cm
    and 1 mm), so limits hold within [`FILE_TOLERANCE_M`][bvlos.workflow.verify.FILE_TOLERANCE_M]; a cruise waypoint
    within [`SNAP_CUBES`][bvlos.workflow.verify.SNAP_CUBES] cube sides of a cube centre is read as that centre for the
    dependability (bvlos's waypoints are cube centres).
"""

from __future__ import annotations

import datetime as dt
import logging
import math
import re
from collections.abc import Iterable, Sequence
from dataclasses import dataclass, replace
from pathlib import Path
from typing import Any

import geopandas as gpd
import numpy as np
import pandas as pd
from numpy.typing import NDArray

from bvlos.config.area import Area
from bvlos.config.departure import departure_time
from bvlos.config.parameters import DroneProfile
from bvlos.datums import AMSL_DATUM, to_ellipsoidal
from bvlos.errors import NOTICE, InputError
from bvlos.grid import Grid
from bvlos.ingest.layers import Layers
from bvlos.ingest.timedzones import active_seconds, timed_mask, timed_zones
from bvlos.io.area import read_area
from bvlos.io.flightfiles import GEOJSON, PlannedMission, RouteFeature, read_flight_file
from bvlos.plan.autopilot import POSITIONED, Speeds, fly
from bvlos.plan.cubetowers import CubeTowers
from bvlos.plan.flight import CRUISE, LANDING, LEG_KINDS, TAKEOFF, Column, times_along
from bvlos.plan.graph import DependabilityGraph
from bvlos.plan.intent import Intent, contains, intersections
from bvlos.plan.route import route_from_vertices
from bvlos.plan.smoothing import LineCost, line_cost
from bvlos.plan.terrainline import touched_cubes
from bvlos.plan.timing import TimedZones, ZonePass
from bvlos.plan.verify import Violation, Volumes
from bvlos.tiling import Tiling, Window
from bvlos.workflow.flight import Flown, check_flight, cube_towers_of, flight_volumes, verification_volumes
from bvlos.workflow.inputs import Inputs, read_inputs
from bvlos.workflow.layers import build_layers, build_towers
from bvlos.workflow.missions import build_area_graph
from bvlos.workflow.tile_pairs import near_towers, tile_towers
from bvlos.workflow.tiled import (
    box_obstacle_rows,
    check_tileable,
    layer_halo,
    rooftop_towers,
    tile_inputs,
    tile_reach,
)

log = logging.getLogger(__name__)

#: Metres within which a limit counts as kept when checking a file (its rounding, with a margin).
FILE_TOLERANCE_M = 0.02
#: A cruise waypoint within this many cube sides of a cube centre (on every axis) is that centre.
SNAP_CUBES = 5e-3
#: Relative difference beyond which a reported dependability is a violation.
DEPENDABILITY_RTOL = 1e-6
#: Seconds before the departure and after the last point (beyond the time buffer) in which a timed zone's activations
#: are looked up, for the margins a [`ZonePass`][bvlos.plan.timing.ZonePass] reports.
MARGIN_WINDOW_S = 3600.0

#: Frames whose altitude is relative to home; absolute (above mean sea level).
_RELATIVE_FRAMES = {3, 6}
_ABSOLUTE_FRAMES = {0, 5}


@dataclass(frozen=True)
class FileLine:
    """A flown line read from a file.

    Attributes
    ----------
    mission
        The mission's name, for the messages.
    points
        float64 (k, 3): ``x, y`` in the grid's CRS (metres), altitude metres above ground.
    leg_kind
        int64 (k-1,): ``TAKEOFF``, ``CRUISE`` or ``LANDING``.
    waypoint
        bool (k,): the points that are waypoints (a GeoJSON's split points are not).
    properties
        The GeoJSON feature's properties (None for a plan).
    source
        The file, and the format (``geojson``, ``plan``, ``waypoints``).
    absolute
        float64 (k,): the altitudes above mean sea level (EGM96) the file gives (a ``routes.geojson``'s
        ``altitude_amsl_m``, a plan in ``MAV_FRAME_GLOBAL``), None when its altitudes are relative (to the ground,
        or to home).
    flight_time_s
        A plan's flight time, seconds: its legs at the plan's own speeds, its holds, delays and loiters; None for a
        GeoJSON route (its legs at the drone's speeds).
    departure
        A GeoJSON route's ``departure`` (an aware datetime), None when it has none (and for a plan).
    times_s
        float64 (k,): with ``departure``, the time of each point, seconds from it (the feature's ``time_s``, else its
        legs at the drone's speeds); None without.
    """

    mission: str
    points: NDArray[np.float64]
    leg_kind: NDArray[np.int64]
    waypoint: NDArray[np.bool_]
    properties: dict[str, Any] | None
    source: Path
    format: str
    absolute: NDArray[np.float64] | None = None
    flight_time_s: float | None = None
    departure: dt.datetime | None = None
    times_s: NDArray[np.float64] | None = None

    @property
    def ground_amsl(self) -> None:
        """None: a line as read is not yet placed on a ground ([`over_terrain`][bvlos.workflow.verify.over_terrain])."""
        return None

    @property
    def amsl(self) -> None:
        """None (see `ground_amsl`)."""
        return None

    @property
    def cruise_range(self) -> tuple[int, int]:
        """Indices of the first and last cruise points."""
        k = len(self.points)
        first = 1 if self.leg_kind.size and self.leg_kind[0] == TAKEOFF else 0
        last = k - 2 if self.leg_kind.size and self.leg_kind[-1] == LANDING else k - 1
        return first, max(first, last)


def _to_grid(grid: Grid, lon: Any, lat: Any) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    x, y = grid.from_lonlat(np.asarray(lon, dtype=float), np.asarray(lat, dtype=float))
    return np.asarray(x, dtype=float), np.asarray(y, dtype=float)


def _kinds_of(props: dict[str, Any], xyz: NDArray[np.float64]) -> NDArray[np.int64]:
    """Leg kinds from ``leg_kinds``, else inferred from vertical first / last legs."""
    k = len(xyz)
    named = props.get("leg_kinds")
    if isinstance(named, list) and len(named) == k - 1 and all(n in LEG_KINDS for n in named):
        return np.array([LEG_KINDS.index(n) for n in named], dtype=np.int64)
    kinds = np.full(k - 1, CRUISE, dtype=np.int64)
    flat = np.all(np.abs(np.diff(xyz[:, :2], axis=0)) < 1e-9, axis=1)
    if k >= 3 and flat[0] and xyz[1, 2] > xyz[0, 2]:
        kinds[0] = TAKEOFF
    if k >= 3 and flat[-1] and xyz[-2, 2] > xyz[-1, 2] and (k >= 4 or kinds[0] != TAKEOFF):
        kinds[-1] = LANDING
    return kinds


def _is_number(value: Any) -> bool:
    """A finite int or float (not a bool; an int too large for a float is not one)."""
    if isinstance(value, bool) or not isinstance(value, int | float):
        return False
    try:
        return math.isfinite(value)
    except OverflowError:
        return False


def _heights(props: dict[str, Any], key: str, k: int, feature: RouteFeature, path: Path) -> NDArray | None:
    """float64 (k,) of a per-position property (None when absent); present but not k finite numbers: InputError."""
    values = props.get(key)
    if values is None:
        return None
    if not (isinstance(values, list) and len(values) == k and all(_is_number(v) for v in values)):
        raise InputError(f"{path}: feature {feature.index} (mission '{feature.name}'): {key} must be {k} numbers, "
                         "one per position")  # fmt: skip
    return np.asarray(values, dtype=np.float64)


def _timing(
    feature: RouteFeature, path: Path, kinds: NDArray[np.int64], xyz: NDArray[np.float64], drone: DroneProfile | None
) -> tuple[dt.datetime | None, NDArray[np.float64] | None]:
    """A feature's ``departure`` and the time of each point (module docstring, *Timed zones*); (None, None) without a
    departure. ``xyz``: the points in one frame (AMSL when the file has it), for the times at the drone's speeds."""
    props, where = feature.properties, f"{path}: feature {feature.index} (mission '{feature.name}')"
    times = _heights(props, "time_s", len(xyz), feature, path)
    if props.get("departure") is None:
        if times is not None:
            raise InputError(f"{where}: time_s without a departure; add departure (RFC 3339, e.g. "
                             "2026-12-24T10:00:00+02:00) or remove time_s")  # fmt: skip
        return None, None
    departure = departure_time(props["departure"], f"{where}: departure")
    if times is None:
        d = drone or DroneProfile()
        return departure, times_along(xyz, kinds, d.cruise_speed_mps, d.climb_speed_mps, d.descent_speed_mps)
    if (np.diff(times) < 0).any():
        i = int(np.flatnonzero(np.diff(times) < 0)[0])
        raise InputError(f"{where}: time_s goes back from position {i} to {i + 1} ({times[i]:g} s to "
                         f"{times[i + 1]:g} s); times from the departure never decrease")  # fmt: skip
    return departure, times


def line_from_feature(feature: RouteFeature, grid: Grid, path: Path, drone: DroneProfile | None = None) -> FileLine:
    """The flown line of a ``routes.geojson`` feature.

    The altitudes above ground are the third coordinates, or the ``altitude_agl_m`` property (one per position)
    where there is one: a route written with a DEM has heights above the WGS 84 ellipsoid as coordinates. With a
    ``departure``, the times of its points (module docstring, *Timed zones*; without ``time_s`` at the ``drone``'s
    speeds, the default drone when None).
    """
    c = feature.coordinates
    x, y = _to_grid(grid, c[:, 0], c[:, 1])
    props = feature.properties
    agl = _heights(props, "altitude_agl_m", len(c), feature, path)
    points = np.column_stack([x, y, c[:, 2] if agl is None else agl])
    absolute = _heights(props, "altitude_amsl_m", len(c), feature, path)
    mask = props.get("waypoint")  # 1/0 per position (files written before December 2026: true/false)
    if isinstance(mask, list) and len(mask) == len(points) and all(b in (0, 1) for b in mask):
        waypoint = np.array(mask, dtype=bool)
    else:
        waypoint = np.ones(len(points), dtype=bool)
    kinds = _kinds_of(props, c)
    frame = points if absolute is None else np.column_stack([points[:, :2], absolute])
    departure, times = _timing(feature, path, kinds, frame, drone)
    return FileLine(feature.name, points, kinds, waypoint, props, path, GEOJSON, absolute, departure=departure,
                    times_s=times)  # fmt: skip


def _home_altitude(planned: PlannedMission) -> float:
    value = planned.metadata.get("home_altitude_m")
    if isinstance(value, int | float) and not isinstance(value, bool) and math.isfinite(value):
        return float(value)
    return float(planned.home[2])


def _plan_frames(planned: PlannedMission, path: Path) -> bool:
    """Whether the items with a position are all above mean sea level (frame 0); mixed frames, or a frame bvlos
    does not read, are an error."""
    frames = {item.frame for item in planned.items if item.command in POSITIONED}
    for item in planned.items:
        if item.command in POSITIONED and item.frame not in _RELATIVE_FRAMES | _ABSOLUTE_FRAMES:
            raise InputError(
                f"{path}: mission item {item.index} (command {item.command}): frame {item.frame}; bvlos checks "
                "altitudes relative to home (frame 3) or above mean sea level (frame 0), not above terrain the "
                "autopilot computes"
            )
    absolute = bool(frames) and frames <= _ABSOLUTE_FRAMES
    if frames & _ABSOLUTE_FRAMES and not absolute:
        raise InputError(f"{path}: items in frames {sorted(frames)}; one plan mixes absolute and relative altitudes")
    return absolute


def _finite_meta(planned: PlannedMission, key: str) -> float | None:
    value = planned.metadata.get(key)
    if isinstance(value, int | float) and not isinstance(value, bool) and math.isfinite(value):
        return float(value)
    return None


def line_from_plan(planned: PlannedMission, grid: Grid, fmt: str, speeds: Speeds | None = None) -> FileLine:
    """The line an autopilot flies through a plan's items (module docstring), timed at ``speeds`` (the drone's
    cruise, climb and descent speeds, m/s; default: bvlos's default drone) as the plan changes them.

    Raises
    ------
    InputError
        A command bvlos does not model, a parameter it cannot follow, no home altitude (null), or no move.
    """
    path = planned.path or Path(planned.name)
    absolute = _plan_frames(planned, path)
    key = "home_amsl_m" if absolute else "home_altitude_m"
    h0 = _finite_meta(planned, key)
    if h0 is None:
        h0 = float(planned.home[2])
        if not math.isfinite(h0):
            raise InputError(f"{path}: the home altitude is {h0} (null?); bvlos needs a number (null is not 0)")
    lat0, lon0, _ = planned.home
    x0, y0 = _to_grid(grid, lon0, lat0)
    if speeds is None:
        d = DroneProfile()
        speeds = Speeds(d.cruise_speed_mps, d.climb_speed_mps, d.descent_speed_mps)

    def to_xy(lon: float, lat: float) -> tuple[float, float]:
        x, y = _to_grid(grid, lon, lat)
        return float(x), float(y)

    def altitude(value: float) -> float:
        return value if absolute else h0 + value

    flown = fly(
        planned.items, home=(float(x0), float(y0), h0), to_xy=to_xy, altitude=altitude, speeds=speeds,
        where=lambda item: f"{path}: mission item {item.index}", multirotor=planned.vehicle_type != 1,
        frames=frozenset(_ABSOLUTE_FRAMES if absolute else _RELATIVE_FRAMES),
    )  # fmt: skip
    points, kinds, leg_s = flown.points, flown.kinds, flown.leg_s  # from home, on the ground: never dropped
    if flown.inserted_takeoff is not None:
        log.warning(
            "%s: mission '%s' has no NAV_TAKEOFF before mission item %d: checked from home on the ground, straight up "
            "to that item's altitude first (PX4 inserts this take-off; ArduPilot refuses to start the mission on the "
            "ground)", path, planned.name, flown.inserted_takeoff,
        )  # fmt: skip
    if len(points) < 2:
        raise InputError(f"{path}: the plan has no item that moves the drone (take-off, waypoint, land)")
    if flown.end is not None:
        log.info("mission '%s': the line ends at the %s; later items are not flown nor checked", planned.name,
                 flown.end)  # fmt: skip
    departure = None
    if isinstance(planned.metadata.get("departure"), str):  # a plan bvlos wrote for a time: timed as it is flown
        departure = departure_time(planned.metadata["departure"], f"{path}: bvlos.departure")
    return FileLine(
        mission=planned.name, points=points, leg_kind=kinds, waypoint=np.ones(len(points), dtype=bool),
        properties=None, source=path, format=fmt, absolute=points[:, 2].copy() if absolute else None,
        flight_time_s=float(leg_s.sum()) + flown.wait_s, departure=departure,
        times_s=None if departure is None else np.concatenate([[0.0], np.cumsum(leg_s)]),
    )  # fmt: skip


def read_flown_lines(path: str | Path, grid: Grid, drone: DroneProfile | None = None) -> list[FileLine]:
    """Every flown line of a ``routes.geojson``, ``.plan`` or ``.waypoints`` file, in the grid's CRS; a plan's
    legs timed at the ``drone``'s speeds (the area's ``[drone]``; None: the default drone) as the plan changes them.

    Raises
    ------
    InputError
        A file that is none of the three, or holds an item bvlos cannot follow.
    """
    p = Path(path)
    fmt, content = read_flight_file(p)
    if fmt == GEOJSON:
        assert isinstance(content, list)
        return [line_from_feature(f, grid, p, drone) for f in content]
    assert isinstance(content, PlannedMission)
    d = drone or DroneProfile()
    return [line_from_plan(content, grid, fmt, Speeds(d.cruise_speed_mps, d.climb_speed_mps, d.descent_speed_mps))]


# ----------------------------------------------------------------------------------------------
# The area


@dataclass(frozen=True, eq=False)
class VerificationContext:
    """What the lines of one area are checked against, built once for many files.

    Attributes
    ----------
    area
        The area file.
    layers
        Its layers (safeness = 1 - risk).
    graph
        Its dependability graph (the cell paths' moves and pairs).
    towers
        The towers each cube sees (coverage, the flown line's score).
    volumes
        The obstacle and zone volumes from the original vector inputs (over terrain: the zones).
    amsl_volumes
        Over terrain, the obstacle volumes in AMSL; None over flat ground
        ([`flight_volumes`][bvlos.workflow.flight.flight_volumes]).
    timed_zones
        The area's timed zones ([`bvlos.ingest.timedzones.timed_zones`][bvlos.ingest.timedzones.timed_zones]), None
        when it has none.
    untimed_volumes, timed_volumes
        With timed zones: ``volumes`` without them, and the timed zones' own volumes (for the lines with times).
    window
        The cells of the box the layers and the graph were built on (the tiles the lines touch, grown by the halo:
        [`verification_window`][bvlos.workflow.verify.verification_window]; ``area.grid`` is then its grid), or None:
        the whole box.
    tower_index
        With a window: int64 (T,), the window's index of each tower of the box (-1: out of reach of the window), to
        read a ``routes.geojson``'s ``cell_towers``; None without.
    box
        With a window: the whole box's grid (for the messages); None without.
    """

    area: Area
    layers: Layers
    graph: DependabilityGraph
    towers: CubeTowers
    volumes: Volumes
    amsl_volumes: Volumes | None = None
    timed_zones: gpd.GeoDataFrame | None = None
    untimed_volumes: Volumes | None = None
    timed_volumes: Volumes | None = None
    window: Window | None = None
    tower_index: NDArray[np.int64] | None = None
    box: Grid | None = None

    @property
    def grid(self) -> Grid:
        return self.area.grid


#: The side of the tiles ``bvlos verify`` builds, cells: it builds the span of the tiles its lines touch.
VERIFY_TILE_CELLS = 128
#: Cells added to the halo of the layers ([`layer_halo`][bvlos.workflow.tiled.layer_halo]) around the tiles verify
#: builds: the neighbours of a cell path's cells (corner cutting, the moves of the graph), and a margin.
VERIFY_MARGIN_CELLS = 2


def _line_cells(line: FileLine, grid: Grid) -> tuple[NDArray[np.int64], NDArray[np.int64]]:
    """(col, row) of every point of the line, and of the cells of its ``cells`` property (a GeoJSON route's cell
    path) when it has one that reads as integers."""
    cols, rows = grid.cell_of(line.points[:, 0], line.points[:, 1])
    cols, rows = np.asarray(cols, dtype=np.int64).ravel(), np.asarray(rows, dtype=np.int64).ravel()
    cells = (line.properties or {}).get("cells")
    if cells is not None:
        try:
            c = np.asarray(cells, dtype=np.int64).reshape(-1, 3)
        except (TypeError, ValueError):  # not checkable: dependability_violations says so
            c = np.zeros((0, 3), np.int64)
        cols, rows = np.r_[cols, c[:, 0]], np.r_[rows, c[:, 1]]
    return cols, rows


def verification_window(
    area: Area, lines: Iterable[FileLine], inputs: Inputs, *, tile_cells: int = VERIFY_TILE_CELLS
) -> Window | None:
    """The cells of the box ``bvlos verify`` builds for ``lines``: the span ([`Tiling.span`][bvlos.tiling.Tiling.span])
    of the tiles of ``tile_cells`` cells their points (and cell paths) lie in, grown by the layers' halo
    ([`layer_halo`][bvlos.workflow.tiled.layer_halo]) and
    [`VERIFY_MARGIN_CELLS`][bvlos.workflow.verify.VERIFY_MARGIN_CELLS]; on it the layers, the pairs and the graph
    equal the whole box's ([`bvlos.workflow.tiled`][bvlos.workflow.tiled]), so the verdicts are the same. None (build
    the whole box) when there is no line, a point lies outside the box, the area's layers are not built tile by
    tile ([`check_tileable`][bvlos.workflow.tiled.check_tileable]: with ``[terrain]``, ``[risk]`` or a fitted link
    model) or the window would be the box."""
    grid = area.grid
    try:
        check_tileable(area)
    except InputError:
        return None
    m, n = grid.shape
    cols, rows = [], []
    for line in lines:
        c, r = _line_cells(line, grid)
        cols.append(c)
        rows.append(r)
    if not cols:
        return None
    col, row = np.concatenate(cols), np.concatenate(rows)
    if not col.size or not ((col >= 0) & (col < n) & (row >= 0) & (row < m)).all():
        return None
    tiling = Tiling(grid, tile_cells)
    ti, tj = tiling.tile_of(col, row)
    tiles = set(zip(ti.tolist(), tj.tolist(), strict=True))
    win = tiling.span(tiles, layer_halo(area, inputs) + VERIFY_MARGIN_CELLS)
    return None if win.shape == (m, n) else win


def verification_context(
    area: Area | str | Path, lines: Sequence[FileLine] | None = None, *, tile_cells: int = VERIFY_TILE_CELLS
) -> VerificationContext:
    """Read an area's sources and build its layers, towers, graph and volumes (no mission is solved): with ``lines``,
    only on the tiles they touch ([`verification_window`][bvlos.workflow.verify.verification_window]), else on the
    whole box."""
    if not isinstance(area, Area):
        area = read_area(area)
    inputs = read_inputs(area)
    win = None if lines is None else verification_window(area, lines, inputs, tile_cells=tile_cells)
    tower_index, box = None, area.grid
    if win is None:
        layers = build_layers(area, inputs)
        graph = build_area_graph(area, layers, build_towers(area, inputs))
    else:
        box_towers = rooftop_towers(area, inputs, build_towers(area, inputs))
        reach = tile_reach(area)
        near = near_towers(box_towers, win, reach)
        tower_index = np.full(len(box_towers), -1, dtype=np.int64)
        tower_index[near] = np.arange(int(near.sum()))
        grid = Tiling(area.grid, 1).window(win)
        log.info("verify: the layers of %d × %d of the box's %d × %d cells (the tiles the lines touch)",
                 grid.width, grid.height, area.grid.width, area.grid.height)  # fmt: skip
        area = replace(area, grid=grid)
        rows = box_obstacle_rows(area, inputs, grid)
        inputs = tile_inputs(area, inputs, grid)
        layers = build_layers(area, inputs)
        table = layers.obstacle_table
        if table is not None and len(table) == len(rows):  # the box's numbers in the messages (obstacle #12)
            layers = replace(layers, obstacle_table=table.set_axis(pd.Index(rows)))
        graph = build_area_graph(area, layers, tile_towers(box_towers, win, reach))
    volumes, amsl_volumes = flight_volumes(area, inputs, layers)
    timed = timed_zones(inputs.zones)
    untimed = timed_volumes = None
    if timed is not None:
        assert inputs.zones is not None
        static = inputs.zones[~timed_mask(inputs.zones)]
        untimed = verification_volumes(area, replace(inputs, zones=static), layers, obstacles=layers.terrain is None)
        timed_volumes = verification_volumes(area, replace(inputs, zones=timed), layers, obstacles=False)
    return VerificationContext(
        area=area, layers=layers, graph=graph, towers=cube_towers_of(graph), volumes=volumes,
        amsl_volumes=amsl_volumes, timed_zones=timed, untimed_volumes=untimed, timed_volumes=timed_volumes,
        window=win, tower_index=tower_index, box=None if win is None else box,
    )  # fmt: skip


# ----------------------------------------------------------------------------------------------
# Dependabilities


def _cube_units(points: NDArray[np.float64], grid: Grid) -> NDArray[np.float64]:
    """Points in cube units ([`bvlos.plan.smoothing`][bvlos.plan.smoothing]), each coordinate snapped to a cube centre
    when within
    [`SNAP_CUBES`][bvlos.workflow.verify.SNAP_CUBES]."""
    xmin, _, _, ymax = grid.bounds
    ell = grid.cell_size
    uvw = np.column_stack([(points[:, 0] - xmin) / ell, (ymax - points[:, 1]) / ell, points[:, 2] / ell])
    centre = np.column_stack([np.floor(uvw[:, 0]) + 0.5, np.floor(uvw[:, 1]) + 0.5, np.round(uvw[:, 2])])
    return np.where(np.abs(uvw - centre) <= SNAP_CUBES, centre, uvw)


def _relative_gap(reported: float, recomputed: float) -> float:
    """|reported / recomputed - 1| from two natural logarithms (probabilities that may underflow)."""
    if reported == recomputed:
        return 0.0
    if not (math.isfinite(reported) and math.isfinite(recomputed)):
        return math.inf
    return abs(math.expm1(reported - recomputed))


def _mismatch(mission: str, name: str, reported: Any, recomputed: float, gap: float) -> Violation | None:
    if not gap > DEPENDABILITY_RTOL:
        return None
    detail = f"reports {name} = {reported:.9g}; recomputed from the layers: {recomputed:.9g}"
    return Violation(mission=mission, leg=None, what="dependability", detail=detail, by_how_much=gap, how="off",
                     unit="relative")  # fmt: skip


def _compare(
    mission: str, props: dict[str, Any], names: Sequence[tuple[str, str]], values: dict[str, float]
) -> list[Violation]:
    """Reported properties against recomputed values; ``names`` pairs each property with its kind:
    ``p`` probability, ``log10`` log10 of one, ``count`` a whole number."""
    out = []
    for name, kind in names:
        rep = props.get(name)
        if rep is None or isinstance(rep, bool) or not isinstance(rep, int | float):
            continue
        rec = values[name]
        if kind == "count":
            gap = abs(rep - rec) / max(abs(rec), 1.0)
        elif kind == "log10":
            gap = _relative_gap(float(rep) * math.log(10.0), rec * math.log(10.0))
        else:
            ln_rep = math.log(rep) if rep > 0 else -math.inf
            ln_rec = math.log(rec) if rec > 0 else -math.inf
            gap = 0.0 if rep == rec == 0 else _relative_gap(ln_rep, ln_rec)
        v = _mismatch(mission, name, rep, rec, gap)
        if v is not None:
            out.append(v)
    return out


def _flown_score(context: VerificationContext, line: FileLine) -> LineCost:
    first, last = line.cruise_range
    keep = np.zeros(len(line.points), dtype=bool)
    keep[first : last + 1] = line.waypoint[first : last + 1]
    keep[first] = keep[last] = True
    uvw = _cube_units(line.points[keep], context.grid)
    terrain = context.layers.terrain  # over terrain: the cubes of the AMSL legs, as the planner scores them
    touched = None if terrain is None else touched_cubes(uvw, terrain.high, context.grid.cell_size)
    try:
        return line_cost(uvw, context.towers, 1.0 - context.layers.risk, context.area.objective, touched=touched)
    except ValueError as exc:
        raise ValueError(_box_cubes(context, str(exc))) from None


_CUBE = re.compile(r"cube \[(-?\d+), (-?\d+), (-?\d+)\]")
_SHAPE = re.compile(r"\(n, m, h\) = \(\d+, \d+, \d+\)")


def _box_cubes(context: VerificationContext, text: str) -> str:
    """A message about cubes of the context's window (``cube [x, y, z]``, the box's ``(n, m, h)``) naming the box's
    cubes and size."""
    win, box = context.window, context.box
    if win is None or box is None:
        return text
    text = _CUBE.sub(lambda m: f"cube [{int(m[1]) + win.col0}, {int(m[2]) + win.row0}, {m[3]}]", text)
    return _SHAPE.sub(f"(n, m, h) = ({box.width}, {box.height}, {box.levels})", text)


def _pair_vertices(graph: DependabilityGraph, cell_vertex: NDArray[np.int64], tower: NDArray[np.int64]) -> NDArray:
    """Pair vertex of each (cell vertex, tower), -1 where the cell does not see the tower."""
    span = int(max(graph.pair_tower.max(initial=0), tower.max(initial=0))) + 1
    keys = graph.pair_cell_vertex * span + graph.pair_tower  # increasing: pairs are sorted by cell, then tower
    want = cell_vertex * span + tower
    pos = np.searchsorted(keys, want).clip(max=max(keys.size - 1, 0))
    hit = (keys.size > 0) & (keys[pos] == want) & (cell_vertex >= 0) & (tower >= 0)
    return np.where(hit, graph.n_cells + pos, -1)


def _has_edge(graph: DependabilityGraph, a: int, b: int) -> bool:
    m = graph.matrix
    row = m.indices[m.indptr[a] : m.indptr[a + 1]]
    return bool((row == b).any())


def cell_path_vertices(
    graph: DependabilityGraph,
    grid: Grid,
    cells: NDArray[np.int64],
    towers: NDArray[np.int64],
    *,
    window: Window | None = None,
    tower_index: NDArray[np.int64] | None = None,
) -> tuple[NDArray[np.int64] | None, str | None]:
    """The graph's vertex path of a cell path (``cells`` int64 (k, 3) x, y, z; ``towers`` int64 (k,), the
    tower counted on entering each cell, the first attachment's for the start), or the reason there is none.

    With a ``window`` (the graph and ``grid`` of those cells of the box), ``cells`` and ``towers`` are the box's, read
    through the window's offset and ``tower_index`` (box tower -> the graph's, -1: none); the messages name the box's
    cells and towers."""
    x, y, z = cells.T
    asked = towers  # the box's, for the messages
    x0, y0 = (window.col0, window.row0) if window is not None else (0, 0)
    x, y = x - x0, y - y0
    if tower_index is not None:
        known = (towers >= 0) & (towers < tower_index.size)
        towers = np.where(known, tower_index[np.where(known, towers, 0)], -1)
    h, m, n = grid.shape3d
    inside = (x >= 0) & (x < n) & (y >= 0) & (y < m) & (z >= 1) & (z <= h)
    if not inside.all():
        return None, f"cell {cells[np.flatnonzero(~inside)[0]].tolist()} lies outside the box"
    flat = np.asarray(grid.flat_index(x, y, z), dtype=np.int64)
    cv = np.searchsorted(graph.cells, flat).clip(max=max(graph.cells.size - 1, 0))
    ok = (graph.cells.size > 0) & (graph.cells[cv] == flat)
    if not ok.all():
        return None, f"cell {cells[np.flatnonzero(~ok)[0]].tolist()} is not a cell of the graph (blocked or uncovered)"
    here = _pair_vertices(graph, cv, towers)
    prev = _pair_vertices(graph, cv[:-1], towers[1:])  # a handover happens in the cell before
    path = [int(cv[0]), int(here[0])]
    for i in range(1, len(cells)):
        if towers[i] != towers[i - 1]:
            path += [int(cv[i - 1]), int(prev[i - 1])]
        path.append(int(here[i]))
    path.append(int(cv[-1]))
    if min(path) < 0:
        i = int(np.flatnonzero((here < 0) | np.r_[False, prev < 0])[0])
        return None, f"cell {cells[i].tolist()} does not see tower {int(asked[i])}"
    shift = np.array([x0, y0, 0])
    for a, b in zip(path[:-1], path[1:], strict=True):
        if a != b and not _has_edge(graph, a, b):
            xa = graph.cell_xyz(np.array([a if a < graph.n_cells else graph.pair_cell_vertex[a - graph.n_cells]]))[0]
            xb = graph.cell_xyz(np.array([b if b < graph.n_cells else graph.pair_cell_vertex[b - graph.n_cells]]))[0]
            return None, f"the move {(xa + shift).tolist()} -> {(xb + shift).tolist()} is not an edge of the graph"
    compact = [path[0]] + [b for a, b in zip(path[:-1], path[1:], strict=True) if a != b]
    return np.asarray(compact, dtype=np.int64), None


_FLOWN = (
    ("flown_dependability", "p"), ("log10_flown_dependability", "log10"), ("flown_ground_safeness", "p"),
    ("flown_link_reliability", "p"), ("flown_handover_success", "p"), ("flown_handovers", "count"),
)  # fmt: skip
_CELL = (
    ("dependability", "p"), ("log10_dependability", "log10"), ("ground_safeness", "p"), ("link_reliability", "p"),
    ("handover_success", "p"), ("handovers", "count"),
)  # fmt: skip


def unchecked_figures(props: dict[str, Any]) -> list[str]:
    """The reported figures of a GeoJSON feature bvlos cannot check: missing or not numbers, and the cell path
    (``cells``, ``cell_towers``) when it is missing or not lists."""
    bad = [name for name, _ in (*_FLOWN, *_CELL) if not _is_number(props.get(name))]
    bad += [name for name in ("cells", "cell_towers") if not isinstance(props.get(name), list)]
    return bad


def dependability_violations(context: VerificationContext, line: FileLine) -> list[Violation]:
    """The reported dependabilities of a GeoJSON route against their recomputation (module docstring); a feature
    whose figures are not all there as numbers, with its cell path, is one ``not checkable`` violation."""
    props = line.properties or {}
    missing = unchecked_figures(props)
    if missing:
        detail = (f"not checkable: {', '.join(missing)} missing or not numbers; bvlos checks a route's reported "
                  "dependabilities only when all are there (as bvlos route writes them)")  # fmt: skip
        return [Violation(line.mission, None, "not checkable", detail, math.inf, "unchecked", unit="relative")]
    out: list[Violation] = []
    if any(props.get(name) is not None for name, _ in _FLOWN):
        try:
            score = _flown_score(context, line)
        except ValueError as exc:  # the line leaves the box or a cube without a tower: coverage says where
            detail = f"the flown dependability cannot be recomputed: {exc}"
            return [Violation(line.mission, None, "dependability", detail, math.inf, "off", unit="relative")]
        values = {"flown_dependability": score.dependability, "log10_flown_dependability": -score.cost / math.log(10),
                  "flown_ground_safeness": score.ground_safeness, "flown_link_reliability": score.link_reliability,
                  "flown_handover_success": score.handover_success,
                  "flown_handovers": float(score.handovers)}  # fmt: skip
        out += _compare(line.mission, props, _FLOWN, values)
    cells, ids = props.get("cells"), props.get("cell_towers")
    if cells is not None and ids is not None and any(props.get(name) is not None for name, _ in _CELL):
        try:
            c = np.asarray(cells, dtype=np.int64).reshape(-1, 3)
            t = np.asarray(ids, dtype=np.int64).reshape(-1)
        except (TypeError, ValueError):
            raise InputError(f"{line.source}: mission '{line.mission}': cells / cell_towers are not integers") from None
        if len(c) != len(t) or len(c) < 2:
            raise InputError(
                f"{line.source}: mission '{line.mission}': {len(c)} cells and {len(t)} cell_towers; "
                "expected one tower per cell, ≥ 2 cells"
            )
        vertices, problem = cell_path_vertices(
            context.graph, context.grid, c, t, window=context.window, tower_index=context.tower_index
        )
        if vertices is None:
            detail = f"the cell path's dependability cannot be recomputed: {problem}"
            out.append(Violation(line.mission, None, "dependability", detail, math.inf, "off", unit="relative"))
        else:
            r = route_from_vertices(context.graph, vertices)
            values = {"dependability": r.dependability, "log10_dependability": -r.cost / math.log(10),
                      "ground_safeness": r.ground_safeness, "link_reliability": r.link_reliability,
                      "handover_success": r.handover_success, "handovers": float(r.handovers)}  # fmt: skip
            out += _compare(line.mission, props, _CELL, values)
    return out


# ----------------------------------------------------------------------------------------------
# Lines


def _column(grid: Grid, point: NDArray[np.float64], top: NDArray[np.float64]) -> Column:
    col, row = grid.cell_of(point[0], point[1])
    return Column(x=int(col), y=int(row), surface_m=float(point[2]), level=int(grid.level_of(top[2])))


@dataclass(frozen=True)
class _OverTerrain:
    """A file's line over the area's terrain, as [`check_flight`][bvlos.workflow.flight.check_flight] reads it."""

    points: NDArray[np.float64]
    leg_kind: NDArray[np.int64]
    ground_amsl: NDArray[np.float64]
    amsl: NDArray[np.float64]


def over_terrain(context: VerificationContext, line: FileLine) -> _OverTerrain:
    """``line`` flown over the area's terrain: its AMSL altitudes (the file's own, or for altitudes relative to the
    ground or to home, the terrain at the first point plus them: what an autopilot flying a relative plan does),
    measured from the ground the planner measures from (the cell's highest ground; the terrain at the take-off and
    landing points)."""
    terrain, grid = context.layers.terrain, context.grid
    assert terrain is not None
    pts = line.points
    if line.absolute is not None:
        amsl = line.absolute
    else:
        home = terrain.ground_at(pts[:1, 0], pts[:1, 1], grid.crs)
        amsl = float(home[0]) + pts[:, 2]
    col, row = grid.cell_of(pts[:, 0], pts[:, 1])
    ground = terrain.high[np.clip(row, 0, grid.height - 1), np.clip(col, 0, grid.width - 1)].astype(float)
    kinds = line.leg_kind
    for i, on in ((0, kinds.size and kinds[0] == TAKEOFF), (len(pts) - 1, kinds.size and kinds[-1] == LANDING)):
        if on:
            ground[i] = float(terrain.ground_at(pts[i : i + 1, 0], pts[i : i + 1, 1], grid.crs)[0])
    agl = np.column_stack([pts[:, :2], amsl - ground])
    return _OverTerrain(agl, kinds, ground, np.asarray(amsl, dtype=float))


def line_timed_zones(context: VerificationContext, line: FileLine) -> TimedZones | None:
    """The area's timed zones with their active intervals on the clock of a line with times (seconds from its
    departure, looked up from [`MARGIN_WINDOW_S`][bvlos.workflow.verify.MARGIN_WINDOW_S] and the time buffer before
    the departure to as long after its last point); None for a line without times or an area without timed zones."""
    if context.timed_zones is None or context.timed_volumes is None or line.departure is None or line.times_s is None:
        return None
    lead = context.area.flight.zone_time_buffer_s + MARGIN_WINDOW_S
    start = line.departure - dt.timedelta(seconds=lead)
    found = active_seconds(context.timed_zones, start, float(line.times_s[-1]) + 2 * lead)
    return TimedZones.of_rows(context.timed_volumes, [iv - lead for iv in found], line.departure)


def verify_flown_line(
    context: VerificationContext, line: FileLine, passes: list[ZonePass] | None = None
) -> list[Violation]:
    """Every violation of one line read from a file (module docstring), dependabilities last.

    Over terrain (an area with ``[terrain]``) the line is flown in AMSL
    ([`over_terrain`][bvlos.workflow.verify.over_terrain]): a plan relative to home is flown from the terrain at home,
    so a plan made over flat ground is checked as it would fly over the hills. A file with altitudes above mean sea
    level needs the area's ``[terrain]``.

    A line with times (a ``routes.geojson`` feature with ``departure``) is checked against the area's timed zones at
    its times (module docstring, *Timed zones*); the zones it crosses while they are inactive are appended to
    ``passes`` when it is given.
    """
    area, grid = context.area, context.grid
    drone = area.drone
    if line.absolute is not None and context.layers.terrain is None:
        raise InputError(
            f"{line.source}: mission '{line.mission}' has altitudes above mean sea level; the area {area.path} has "
            "no [terrain] to check them against: add the [terrain] the plan was made with"
        )
    pts, kinds = line.points, line.leg_kind
    columns: list[Column | None] = [None, None]
    flown: Flown = line if context.layers.terrain is None else over_terrain(context, line)
    agl = flown.points
    if kinds.size and kinds[0] == TAKEOFF:
        columns[0] = _column(grid, agl[0], agl[1])
    if kinds.size and kinds[-1] == LANDING:
        columns[1] = _column(grid, agl[-1], agl[-2])
    absolute = flown.amsl if flown.amsl is not None else pts[:, 2]
    length = np.linalg.norm(np.diff(np.column_stack([pts[:, :2], absolute]), axis=0), axis=1)
    speed = np.select([kinds == TAKEOFF, kinds == LANDING], [drone.climb_speed_mps, drone.descent_speed_mps],
                      drone.cruise_speed_mps)  # fmt: skip
    seconds = float((length / speed).sum()) if line.flight_time_s is None else line.flight_time_s
    timed = line_timed_zones(context, line)
    volumes = context.volumes if timed is None or context.untimed_volumes is None else context.untimed_volumes
    violations = check_flight(
        area, context.layers, context.towers, (volumes, context.amsl_volumes), line.mission, flown,
        columns, seconds / 60.0, tolerance_m=FILE_TOLERANCE_M,
        nudge=FILE_TOLERANCE_M / grid.cell_size, times_s=line.times_s, timed=timed,
        time_buffer_s=area.flight.zone_time_buffer_s, passes=passes,
    )  # fmt: skip
    if line.format == GEOJSON:
        violations += dependability_violations(context, line)
    return violations


def verify_lines(
    context: VerificationContext, lines: Iterable[FileLine], passes: list[ZonePass] | None = None
) -> list[Violation]:
    """The violations of many lines, in their order; the timed zones they cross while inactive appended to ``passes``
    when it is given. When the area has timed zones, a notice per file names the lines without times (checked with
    every timed zone always active)."""
    out: list[Violation] = []
    untimed: dict[Path, list[str]] = {}
    for line in lines:
        found = verify_flown_line(context, line, passes)
        log.info("%s: mission '%s': %s", line.source, line.mission, f"{len(found)} violation(s)" if found else "ok")
        out += found
        if context.timed_zones is not None and line.departure is None:
            untimed.setdefault(line.source, []).append(line.mission)
    n_timed = 0 if context.timed_zones is None else len(context.timed_zones)
    for source, names in untimed.items():
        shown = ", ".join(f"'{n}'" for n in names[:3]) + (f" and {len(names) - 3} more" if len(names) > 3 else "")
        log.log(
            NOTICE, "%s: %s without a departure (and time_s): the area's %d timed zone(s) checked as always active",
            source, f"mission {shown}" if len(names) == 1 else f"missions {shown}", n_timed,
        )  # fmt: skip
    return out


def verify_file(
    area: Area | str | Path,
    path: str | Path,
    *,
    context: VerificationContext | None = None,
    passes: list[ZonePass] | None = None,
) -> list[Violation]:
    """Check every flown line of a ``routes.geojson``, ``.plan`` or ``.waypoints`` file against an area.

    Parameters
    ----------
    area
        The area (an [`Area`][bvlos.config.area.Area] or the path of its TOML file) the lines fly in.
    path
        The file.
    context
        The area's [`verification_context`][bvlos.workflow.verify.verification_context], to check many files against one
        build.
    passes
        When given, the timed zones the lines with times cross while inactive are appended to it
        ([`ZonePass`][bvlos.plan.timing.ZonePass]).

    Returns
    -------
    list of Violation
        Empty when every line holds; else one per breach (``str(v)`` names the mission, the leg,
        what, where and by how much).

    Raises
    ------
    InputError
        A bad area file or data source, or a file bvlos cannot read as a flown line.
    """
    if context is None:
        area = area if isinstance(area, Area) else read_area(area)
        lines = read_flown_lines(path, area.grid, area.drone)  # a bad file fails before the layers are built
        context = verification_context(area, lines)  # the tiles the lines touch
    else:
        lines = read_flown_lines(path, context.grid, context.area.drone)
    return verify_lines(context, lines, passes)


# ----------------------------------------------------------------------------------------------
# Operational intents

#: Metres between the points at which a line's legs are checked against its intent (and both ends of every leg).
INTENT_STEP_M = 1.0


def intent_path_of(flight_file: str | Path, mission: str) -> Path:
    """Where bvlos writes the intent of ``mission`` beside a flight file of its output folder:
    ``<out>/intents/<mission>.json`` for ``<out>/plans/<mission>.plan`` (or ``.waypoints``) and for
    ``<out>/routes.geojson``."""
    p = Path(flight_file)
    out = p.parent.parent if p.parent.name == "plans" else p.parent
    return out / "intents" / f"{mission}.json"


def _samples(
    xy: NDArray[np.float64], hz: NDArray[np.float64], t: NDArray[np.float64] | None
) -> tuple[NDArray[np.float64], NDArray[np.float64], NDArray[np.float64] | None, NDArray[np.int64]]:
    """Points every [`INTENT_STEP_M`][bvlos.workflow.verify.INTENT_STEP_M] along each leg (ends included), the
    columns of ``hz`` (k, m; the first the height) and the times linear along it; the leg of each sample."""
    pxy, phz, pt, pleg = [], [], [], []
    for i in range(max(len(xy) - 1, 1)):
        j = min(i + 1, len(xy) - 1)
        n = max(1, math.ceil(math.hypot(*(xy[j] - xy[i]), hz[j, 0] - hz[i, 0]) / INTENT_STEP_M))
        # the leg's start and inside, then its end as given: a + 1.0 * (b - a) can miss b in the last place
        f = np.linspace(0.0, 1.0, n + 1)[:-1]
        pxy += [xy[i] + f[:, None] * (xy[j] - xy[i]), xy[j : j + 1]]
        phz += [hz[i] + f[:, None] * (hz[j] - hz[i]), hz[j : j + 1]]
        pleg.append(np.full(n + 1, i, dtype=np.int64))
        if t is not None:
            pt += [t[i] + f * (t[j] - t[i]), t[j : j + 1]]
    return np.concatenate(pxy), np.concatenate(phz), None if t is None else np.concatenate(pt), np.concatenate(pleg)


def line_heights_w84(context: VerificationContext, line: FileLine) -> NDArray[np.float64]:
    """float64 (k,): a line's heights above the WGS 84 ellipsoid over the area's terrain
    ([`over_terrain`][bvlos.workflow.verify.over_terrain]); over flat ground its altitudes above the ground (what a
    not-fileable intent holds)."""
    if context.layers.terrain is None:
        return np.asarray(line.points[:, 2], dtype=float)
    amsl = over_terrain(context, line).amsl
    lon, lat = context.grid.to_lonlat(line.points[:, 0], line.points[:, 1])
    return to_ellipsoidal(AMSL_DATUM, lon, lat, amsl)


def intent_violations(context: VerificationContext, line: FileLine, intent: Intent, source: Path) -> list[Violation]:
    """The legs of ``line`` not inside ``intent`` (read from ``source``) at their times: one ``intent`` violation per
    leg with a point outside every volume, by the share of its sampled points outside, at the first of them. A line
    without times is checked in space only (at any time)."""
    heights = np.column_stack([line_heights_w84(context, line), line.points[:, 2]])
    xy, hz, t, leg = _samples(line.points[:, :2], heights, line.times_s)
    h, agl = hz[:, 0], hz[:, 1]
    lon, lat = context.grid.to_lonlat(xy[:, 0], xy[:, 1])
    lon, lat = np.atleast_1d(lon), np.atleast_1d(lat)
    when = None
    if t is not None and line.departure is not None:
        when = line.departure.timestamp() + t
    else:
        log.info("%s: mission '%s' has no times: checked against its intent in space only", line.source, line.mission)
    inside = contains(intent, lon, lat, h, when)
    out = []
    for i in np.unique(leg[~inside]).tolist():
        mine = leg == i
        first = int(np.flatnonzero(mine & ~inside)[0])
        at = "" if when is None else f" at {dt.datetime.fromtimestamp(when[first], dt.UTC):%Y-%m-%dT%H:%M:%SZ}"
        detail = f"leaves its intent {source}{at}, {h[first]:.1f} m above the WGS 84 ellipsoid"
        share = float((mine & ~inside).sum() / mine.sum())
        out.append(Violation(
            line.mission, int(i), "intent", detail, share, "outside", unit="relative", x=float(xy[first, 0]),
            y=float(xy[first, 1]), altitude_m=float(agl[first]), lon=float(lon[first]), lat=float(lat[first]),
            subject=str(source),
        ))  # fmt: skip
    return out


def intent_conflicts(mission: str, intent: Intent, others: dict[Path, Intent]) -> list[Violation]:
    """One ``intent conflict`` violation per other intent that intersects ``intent`` in 4D
    ([`intersections`][bvlos.plan.intent.intersections]), by the minutes from the first overlap's start to the last
    one's end. Intents without times (no departure: [`Intent.timed`][bvlos.plan.intent.Intent.timed]) are not
    deconflicted: they are not checked against each other."""
    out = []
    for path, other in others.items():
        if not (intent.timed and other.timed):
            continue
        pairs = intersections(intent, other)
        if not pairs:
            continue
        i, j, _, _ = pairs[0]
        starts = [s for _, _, s, _ in pairs]
        ends = [e for _, _, _, e in pairs]
        if any(s is None for s in starts) or any(e is None for e in ends):
            minutes, span = math.inf, "at any time (volumes without times)"
        else:
            first, last = min(s for s in starts if s), max(e for e in ends if e)
            minutes = (last - first).total_seconds() / 60.0
            span = f"from {first:%Y-%m-%dT%H:%M:%SZ} to {last:%Y-%m-%dT%H:%M:%SZ}"
        detail = (f"its intent intersects the intent of mission '{other.mission}' ({path}) {span}: {len(pairs)} volume "
                  f"pair(s), the first its volume {i} with volume {j}")  # fmt: skip
        out.append(Violation(mission, None, "intent conflict", detail, minutes, "overlapping", unit="min",
                             subject=str(path)))  # fmt: skip
    return out
