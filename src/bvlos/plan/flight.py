"""The flown line of a route ([model §9][model-flight]): take-off column, cruise legs, landing column.

Coordinates: a flown line is float64 (k, 3) of ``x, y`` in the grid's CRS (metres) and the altitude
in metres above ground. The cruise part comes from the cell path (smoothed or not) in cube units
([`bvlos.plan.smoothing`][bvlos.plan.smoothing]: ``u = x + ½`` at a cell centre, ``v = y + ½``, ``w = z``), converted
by [`cube_to_grid`][bvlos.plan.flight.cube_to_grid]. Take-off and landing are vertical legs at the centre of the start
and goal cells (within ℓ/√2 of the mission's points), from the surface (ground, or the roof below) to the
first and from the last cruise altitude.

Leg kinds: `TAKEOFF`, `CRUISE`, `LANDING`. A cruise leg is split where the serving
tower changes, so every leg has one serving tower; split points are not waypoints of the plan.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike, NDArray
from scipy import ndimage

from bvlos.grid import Grid
from bvlos.plan.smoothing import LineCost

TAKEOFF, CRUISE, LANDING = 0, 1, 2
LEG_KINDS = ("takeoff", "cruise", "landing")


@dataclass(frozen=True)
class Column:
    """A take-off or landing column: the ground cell, the surface the drone stands on, the cruise level."""

    x: int
    y: int
    surface_m: float
    level: int


def cube_to_grid(points: NDArray[np.float64], grid: Grid) -> NDArray[np.float64]:
    """float64 (k, 3) ``x, y, altitude`` of points in cube units ``(u, v, w)``."""
    p = np.asarray(points, dtype=float).reshape(-1, 3)
    xmin, _, _, ymax = grid.bounds
    ell = grid.cell_size
    return np.column_stack([xmin + p[:, 0] * ell, ymax - p[:, 1] * ell, p[:, 2] * ell])


def column_blockers(
    x: int, y: int, level: int, surface_m: float, clear_obstacles: NDArray[np.float64], nofly: NDArray[np.bool_]
) -> tuple[float, bool]:
    """What stands in a column from ``surface_m`` up to ``level``: the tallest obstacle top within the
    horizontal clearance above the surface (0 when none), and whether a no-fly zone blocks any cube
    of the column."""
    top = float(clear_obstacles[y, x])
    obstacle = top if top > surface_m + 1e-6 else 0.0
    return obstacle, bool(nofly[:level, y, x].any())


def nearest_clear_cell(
    x: int,
    y: int,
    level: int,
    clear_obstacles: NDArray[np.float64],
    nofly: NDArray[np.bool_],
    acceptable: NDArray[np.bool_] | None = None,
) -> tuple[int, int] | None:
    """The ground cell nearest (x, y) whose column from the ground up to ``level`` is clear of
    obstacles (with the horizontal clearance) and of no-fly zones, and which is ``acceptable`` (bool (m, n):
    the take-off and landing site rules, [`bvlos.plan.sites.acceptable_cells`][bvlos.plan.sites.acceptable_cells])
    when given; or None when there is none."""
    clear = (clear_obstacles <= 0) & ~nofly[:level].any(axis=0)
    if acceptable is not None:
        clear &= acceptable
    if not clear.any():
        return None
    if clear[y, x]:
        return x, y
    _, (rows, cols) = ndimage.distance_transform_edt(~clear, return_indices=True)
    return int(cols[y, x]), int(rows[y, x])


@dataclass(frozen=True)
class FlownLine:
    """The line a route flies.

    Attributes
    ----------
    points
        float64 (k, 3): ``x, y`` (grid CRS, metres) and altitude (metres above ground) of every
        point, waypoints and tower split points, start first.
    waypoint
        bool (k,): the points an autopilot flies to (not the split points).
    leg_kind
        int64 (k-1,): `TAKEOFF`, `CRUISE` or `LANDING` of each leg.
    leg_tower
        int64 (k-1,): the serving tower of each leg; for take-off and landing, that of the first /
        last cruise leg.
    home_altitude_m, landing_altitude_m
        the surface the drone takes off from and lands on, metres above ground (a roof: > 0).
    cost
        the length-weighted score of the cruise line (its ``dependability`` is the route's
        ``flown_dependability``).
    ground_amsl
        float64 (k,): the ground each point's altitude is measured from, metres AMSL (EGM96): the highest terrain
        of its ground cell for cruise points, the terrain at the start and the goal for the take-off and landing
        surfaces. None over flat ground (altitudes are then above the one flat ground, and nothing is AMSL).
    """

    points: NDArray[np.float64]
    waypoint: NDArray[np.bool_]
    leg_kind: NDArray[np.int64]
    leg_tower: NDArray[np.int64]
    home_altitude_m: float
    landing_altitude_m: float
    cost: LineCost
    ground_amsl: NDArray[np.float64] | None = None

    @property
    def amsl(self) -> NDArray[np.float64] | None:
        """float64 (k,): the altitude of every point, metres AMSL (EGM96); None over flat ground."""
        return None if self.ground_amsl is None else self.points[:, 2] + self.ground_amsl

    @property
    def legs(self) -> NDArray[np.float64]:
        """float64 (k-1, 2, 3): the two ends of each leg."""
        return np.stack([self.points[:-1], self.points[1:]], axis=1)

    def _absolute(self) -> NDArray[np.float64]:
        """float64 (k, 3): ``x, y`` and the altitude in one frame: AMSL over terrain, above ground when flat."""
        amsl = self.amsl
        return self.points if amsl is None else np.column_stack([self.points[:, :2], amsl])

    def leg_lengths(self) -> NDArray[np.float64]:
        """float64 (k-1,): 3D length of each leg as flown (over terrain, in AMSL), metres."""
        return np.linalg.norm(np.diff(self._absolute(), axis=0), axis=1)

    @property
    def length_m(self) -> float:
        return float(self.leg_lengths().sum())

    def cruise_climb_descent_m(self) -> tuple[float, float]:
        """Total climb and descent of the cruise legs as flown (over terrain, in AMSL), metres (take-off and landing
        apart)."""
        dz = np.diff(self._absolute()[:, 2])[self.leg_kind == CRUISE]
        return float(dz[dz > 0].sum()), float(-dz[dz < 0].sum())

    def flight_time_s(self, cruise_speed_mps: float, climb_speed_mps: float, descent_speed_mps: float) -> float:
        """Cruise legs at the cruise speed, take-off at the climb speed, landing at the descent speed: the last of
        [`times_s`][bvlos.plan.flight.FlownLine.times_s]."""
        return float(self.times_s(cruise_speed_mps, climb_speed_mps, descent_speed_mps)[-1])

    def times_s(self, cruise_speed_mps: float, climb_speed_mps: float, descent_speed_mps: float) -> NDArray[np.float64]:
        """float64 (k,): the time of each point from the first, seconds ([`times_along`][bvlos.plan.flight.times_along]
        of the legs as flown: over terrain in AMSL); the last is
        [`flight_time_s`][bvlos.plan.flight.FlownLine.flight_time_s]."""
        return times_along(self._absolute(), self.leg_kind, cruise_speed_mps, climb_speed_mps, descent_speed_mps)

    @property
    def n_waypoints(self) -> int:
        return int(self.waypoint.sum())

    @property
    def lowest_cruise_altitude_m(self) -> float:
        cruise = np.zeros(len(self.points), dtype=bool)
        legs = np.flatnonzero(self.leg_kind == CRUISE)
        cruise[legs] = cruise[legs + 1] = True
        return float(self.points[cruise, 2].min()) if cruise.any() else float("nan")

    def shortest_cruise_leg_m(self, *, inner: bool = True) -> float:
        """The shortest distance between consecutive cruise waypoints (split points ignored), metres;
        ``inner`` leaves out the first and the last cruise leg."""
        idx = np.flatnonzero(self.waypoint)
        kinds = self.leg_kind
        pts = self.points[idx]
        lengths = np.linalg.norm(np.diff(pts, axis=0), axis=1)
        # a waypoint-to-waypoint leg is cruise when the first original leg after it is cruise
        cruise = np.array([kinds[min(i, len(kinds) - 1)] == CRUISE for i in idx[:-1]], dtype=bool)
        lengths = lengths[cruise]
        if inner and lengths.size > 2:
            lengths = lengths[1:-1]
        return float(lengths.min()) if lengths.size else float("nan")


def times_along(
    points: ArrayLike,
    leg_kind: ArrayLike,
    cruise_speed_mps: float,
    climb_speed_mps: float,
    descent_speed_mps: float,
) -> NDArray[np.float64]:
    """float64 (k,): the time of each point of a line from its first, seconds: each leg's 3D length at the speed of
    its kind (`TAKEOFF` the climb speed, `LANDING` the descent speed, `CRUISE` the cruise speed), added up.

    Parameters
    ----------
    points
        float64 (k, 3), k ≥ 1: ``x, y`` (metres) and the altitude in one frame (over terrain: AMSL, the legs
        straight as flown; a line whose altitudes are above a changing ground would have the wrong lengths).
    leg_kind
        int (k-1,): the kind of each leg.
    cruise_speed_mps, climb_speed_mps, descent_speed_mps
        The drone's speeds, m/s (> 0).

    Raises
    ------
    ValueError
        shapes that do not fit, or a speed that is not > 0.
    """
    p = np.asarray(points, dtype=np.float64)
    kinds = np.asarray(leg_kind, dtype=np.int64).reshape(-1)
    if p.ndim != 2 or p.shape[1] != 3 or len(p) < 1 or kinds.shape != (len(p) - 1,):
        raise ValueError(f"points {p.shape} and leg kinds {kinds.shape}: expected (k, 3) and (k-1,)")
    speeds = (cruise_speed_mps, climb_speed_mps, descent_speed_mps)
    if not all(math.isfinite(v) and v > 0 for v in speeds):
        raise ValueError(f"speeds {speeds}: expected m/s > 0")
    length = np.linalg.norm(np.diff(p, axis=0), axis=1)
    speed = np.select([kinds == TAKEOFF, kinds == LANDING], [climb_speed_mps, descent_speed_mps], cruise_speed_mps)
    return np.concatenate([[0.0], np.cumsum(length / speed)])


def flown_line(
    waypoints: NDArray[np.float64],
    cost: LineCost,
    grid: Grid,
    *,
    takeoff: Column | None = None,
    landing: Column | None = None,
) -> FlownLine:
    """Assemble the flown line from cruise waypoints (cube units, float (j, 3)), the score of that line
    (whose split points become extra points of the line), and the take-off and landing columns."""
    wp = np.asarray(waypoints, dtype=float).reshape(-1, 3)
    split_legs = np.asarray(cost.split_legs, dtype=np.int64)
    split_points = np.asarray(cost.split_points, dtype=float).reshape(-1, 3)
    order = np.lexsort((np.linalg.norm(split_points - wp[np.minimum(split_legs, len(wp) - 1)], axis=1), split_legs))
    split_legs, split_points = split_legs[order], split_points[order]
    # cruise points: each waypoint followed by the split points of the leg it starts
    insert_at = np.searchsorted(np.arange(len(wp)), split_legs, side="right")
    points = np.insert(wp, insert_at, split_points, axis=0)
    is_waypoint = np.insert(np.ones(len(wp), dtype=bool), insert_at, False)
    leg_tower = np.asarray(cost.piece_towers, dtype=np.int64)
    # pieces change at split points only: a leg between two points gets the piece it lies in
    piece = np.cumsum(~is_waypoint[:-1])  # split points passed before each leg starts
    leg_tower = leg_tower[np.minimum(piece, len(leg_tower) - 1)]
    xyz = cube_to_grid(points, grid)
    kind = np.full(len(xyz) - 1, CRUISE, dtype=np.int64)
    home = land = math.nan
    if takeoff is not None:
        xyz = np.vstack([[xyz[0, 0], xyz[0, 1], takeoff.surface_m], xyz])
        is_waypoint = np.concatenate([[True], is_waypoint])
        kind = np.concatenate([[TAKEOFF], kind])
        leg_tower = np.concatenate([leg_tower[:1], leg_tower])
        home = takeoff.surface_m
    if landing is not None:
        xyz = np.vstack([xyz, [xyz[-1, 0], xyz[-1, 1], landing.surface_m]])
        is_waypoint = np.concatenate([is_waypoint, [True]])
        kind = np.concatenate([kind, [LANDING]])
        leg_tower = np.concatenate([leg_tower, leg_tower[-1:]])
        land = landing.surface_m
    return FlownLine(
        points=xyz, waypoint=is_waypoint, leg_kind=kind, leg_tower=leg_tower,
        home_altitude_m=0.0 if math.isnan(home) else home, landing_altitude_m=0.0 if math.isnan(land) else land,
        cost=cost,
    )  # fmt: skip


def over_terrain(
    line: FlownLine, ground: NDArray[np.float64], grid: Grid, takeoff_ground_m: float, landing_ground_m: float
) -> FlownLine:
    """``line`` flown over ``ground`` (float64 (m, n), metres AMSL: each column's ground, its levels z·ℓ above it).

    Waypoints keep their altitude above their column's ground; the points between them (tower split points) are
    put on the straight AMSL line between their waypoints, as the drone flies it, and measured from their own
    column's ground. The take-off and landing surfaces are measured from ``takeoff_ground_m`` and
    ``landing_ground_m``, the terrain at the start and the goal (metres AMSL): the ground, or the roof above it.
    Returns the line with [`FlownLine.ground_amsl`][bvlos.plan.flight.FlownLine.ground_amsl] set.
    """
    p = line.points.copy()
    col, row = grid.cell_of(p[:, 0], p[:, 1])
    col = np.clip(np.asarray(col), 0, grid.width - 1)
    row = np.clip(np.asarray(row), 0, grid.height - 1)
    base = ground[row, col].astype(float)
    amsl = base + p[:, 2]
    wp = np.flatnonzero(line.waypoint)
    for a, b in zip(wp[:-1], wp[1:], strict=True):
        if b - a < 2:
            continue
        inner = np.arange(a + 1, b)
        run = np.hypot(p[b, 0] - p[a, 0], p[b, 1] - p[a, 1])
        t = np.hypot(p[inner, 0] - p[a, 0], p[inner, 1] - p[a, 1]) / run if run > 0 else np.zeros(inner.size)
        amsl[inner] = amsl[a] + t * (amsl[b] - amsl[a])
    ends = []
    if line.leg_kind.size and line.leg_kind[0] == TAKEOFF:
        ends.append((0, takeoff_ground_m, line.home_altitude_m))
    if line.leg_kind.size and line.leg_kind[-1] == LANDING:
        ends.append((len(p) - 1, landing_ground_m, line.landing_altitude_m))
    for i, terrain_m, surface_m in ends:  # a roof's top stands on the column's ground, the ground is the terrain
        base[i] = terrain_m
        amsl[i] = ground[row[i], col[i]] + surface_m if surface_m > 0 else terrain_m
    p[:, 2] = amsl - base
    home = p[0, 2] if ends and ends[0][0] == 0 else line.home_altitude_m
    land = p[-1, 2] if ends and ends[-1][0] == len(p) - 1 else line.landing_altitude_m
    return FlownLine(
        points=p, waypoint=line.waypoint, leg_kind=line.leg_kind, leg_tower=line.leg_tower,
        home_altitude_m=float(home), landing_altitude_m=float(land), cost=line.cost, ground_amsl=base,
    )  # fmt: skip


def with_ground_ends(
    line: FlownLine,
    *,
    land: bool,
    takeoff_ground_amsl: float | None = None,
    landing_ground_amsl: float | None = None,
) -> FlownLine:
    """The line an uploaded plan flies ([model §9][model-flight]): ``line`` with a vertical take-off leg from the
    ground below its first point when it has none, and (``land``: the plan ends with ``NAV_LAND``) a vertical landing
    leg down to the ground below its last point when it has none; ``line`` itself when it has both (or needs none).

    Under the paper preset the flown line starts and ends in the air at the start and goal cubes, but the drone
    stands on the ground at home: the plan's ``NAV_TAKEOFF`` climbs from there through whatever stands under the
    start (a building, when the start is inside one), and its ``NAV_LAND`` descends through whatever stands under the
    goal. These legs are not part of the route (its cubes, dependability and status), only of the uploaded plan.

    Parameters
    ----------
    line
        The flown line.
    land
        Whether the plan ends with a landing at the goal (``[flight] end = "land"``).
    takeoff_ground_amsl, landing_ground_amsl
        Over terrain (``line.ground_amsl`` set): the terrain at the first and the last point, metres AMSL (EGM96), the
        ground the new legs start from and end on (required there; ignored over flat ground).

    Returns
    -------
    FlownLine
        The new points at altitude 0 (the ground), waypoints; the new legs ``TAKEOFF`` / ``LANDING`` served by the
        first / last leg's tower; ``home_altitude_m`` / ``landing_altitude_m`` 0 for an added end; ``cost`` unchanged
        (the cruise line's score).
    """
    kinds = line.leg_kind
    add_takeoff = not (kinds.size and kinds[0] == TAKEOFF)
    add_landing = land and not (kinds.size and kinds[-1] == LANDING)
    if not (add_takeoff or add_landing) or kinds.size == 0:
        return line
    terrain = line.ground_amsl is not None
    if terrain and ((add_takeoff and takeoff_ground_amsl is None) or (add_landing and landing_ground_amsl is None)):
        raise ValueError("a line over terrain needs the ground at its added take-off and landing points (metres AMSL)")
    pts, wp, leg_tower = line.points, line.waypoint, line.leg_tower
    ground = line.ground_amsl
    home, landing = line.home_altitude_m, line.landing_altitude_m
    if add_takeoff:
        pts = np.vstack([[pts[0, 0], pts[0, 1], 0.0], pts])
        wp = np.concatenate([[True], wp])
        kinds = np.concatenate([[TAKEOFF], kinds])
        leg_tower = np.concatenate([leg_tower[:1], leg_tower])
        ground = None if ground is None else np.concatenate([[float(takeoff_ground_amsl)], ground])  # type: ignore[arg-type]
        home = 0.0
    if add_landing:
        pts = np.vstack([pts, [pts[-1, 0], pts[-1, 1], 0.0]])
        wp = np.concatenate([wp, [True]])
        kinds = np.concatenate([kinds, [LANDING]])
        leg_tower = np.concatenate([leg_tower, leg_tower[-1:]])
        ground = None if ground is None else np.concatenate([ground, [float(landing_ground_amsl)]])  # type: ignore[arg-type]
        landing = 0.0
    return FlownLine(
        points=pts, waypoint=wp, leg_kind=kinds.astype(np.int64), leg_tower=leg_tower.astype(np.int64),
        home_altitude_m=home, landing_altitude_m=landing, cost=line.cost, ground_amsl=ground,
    )  # fmt: skip


def self_crossings(points: NDArray[np.float64]) -> int:
    """How many pairs of non-adjacent legs of the plan-view line (x, y) cross or touch."""
    import shapely

    p = np.asarray(points, dtype=float)[:, :2]
    keep = np.r_[True, np.any(np.diff(p, axis=0) != 0, axis=1)]  # vertical legs vanish in plan view
    p = p[keep]
    if len(p) < 4:
        return 0
    segs = shapely.linestrings(np.stack([p[:-1], p[1:]], axis=1))
    tree = shapely.STRtree(segs)
    a, b = tree.query(segs, predicate="intersects")
    far = b > a + 1
    return int(far.sum())
