"""Operational intents (ASTM F3548-21): a flown line as a list of 4D volumes, their containment and intersection.

A UTM service (a USSP in U-space) publishes a flight before it flies as an **operational intent**: 4D volumes, each a
horizontal polygon (WGS 84), a lower and an upper altitude above the WGS 84 ellipsoid (metres, ``W84``) and a start
and end time (UTC), that contain the whole flight with its margins. This module makes them from a flown line (pure
geometry and time, no I/O); [`bvlos.export.intents`][bvlos.export.intents] writes and reads them.

Segments
    The line is first cut so that no leg is longer than ``segment_m`` in plan view (a long leg into equal pieces,
    heights and times interpolated linearly along it, as the drone flies a leg at a steady speed). Then, from the
    first point, consecutive legs are taken into one segment while the segment stays within ``segment_m`` metres of
    plan-view length and ``segment_s`` seconds (a segment has at least one leg); the next segment starts at the last
    point of the previous one (a shared point lies in both). Defaults [`SEGMENT_M`][bvlos.plan.intent.SEGMENT_M] and
    [`SEGMENT_S`][bvlos.plan.intent.SEGMENT_S]: the polygons stay small and the volumes follow the route in time.
Volume of a segment
    The polygon is the segment's plan view (its points joined in the grid's CRS) buffered by ``lateral_m`` + the
    edge margin [`EDGE_MARGIN_M`][bvlos.plan.intent.EDGE_MARGIN_M] (the straight edges drawn in WGS 84 degrees, the
    rounding of the files), circumscribed (the polygon's edges lie outside the round buffer, as
    [`bvlos.plan.verify`][bvlos.plan.verify] circumscribes its buffers), its holes filled (an ASTM polygon has
    none), then converted to WGS 84. The altitudes are the segment's lowest and highest height above the ellipsoid
    ∓ ``vertical_m``, rounded outward to 1 cm; the times ``[t_start - time_buffer_s, t_end + time_buffer_s]`` after
    the departure, rounded outward to the second. Every point of a leg is then inside the volume of its segment at
    its time: the leg lies in the plan view, its heights between its ends' and its times between its ends'.
At most ``max_vertices``
    The vertices of an intent are those of its polygons (each ring without its closing repeat). When there are more
    than ``max_vertices`` (ASTM F3548: 10,000), the round parts are drawn with fewer segments (8, 4, 2, then 1 per
    quarter circle, always circumscribed, so never smaller than the buffer), then each polygon is replaced by its
    convex hull, then the segments are made twice as long (``segment_m``, ``segment_s`` doubled) until it fits; a
    single segment still too large becomes its minimum rotated rectangle. Each step only grows the polygons: the
    volumes keep containing the buffered line.
Not fileable
    An intent whose heights are above a flat ground of unknown altitude (an area without ``[terrain]``) or that has
    no departure is made all the same, with ``fileable`` False and the reason; without a departure its volumes have
    no times (``start`` and ``end`` None: they hold at every time).
"""

from __future__ import annotations

import datetime as dt
import math
from dataclasses import dataclass
from typing import Any

import numpy as np
import shapely
from numpy.typing import ArrayLike, NDArray

from bvlos.config.parameters import DroneProfile
from bvlos.datums import AMSL_DATUM, to_ellipsoidal
from bvlos.errors import InputError
from bvlos.grid import Grid
from bvlos.plan.flight import TAKEOFF
from bvlos.plan.results import MissionResult

#: Default most plan-view metres of one segment.
SEGMENT_M = 500.0
#: Default most seconds of one segment.
SEGMENT_S = 60.0
#: Default seconds added before the start and after the end of every volume.
TIME_BUFFER_S = 30.0
#: Default most vertices of an intent (ASTM F3548-21).
MAX_VERTICES = 10000
#: Metres added to the lateral half-width: the WGS 84 straight edges and the files' rounding.
EDGE_MARGIN_M = 0.5
#: Segments per quarter circle tried in turn (fewest last).
QUAD_SEGS = (8, 4, 2, 1)

NO_TERRAIN = "heights above a flat ground of unknown altitude (the area has no [terrain]), not above the ellipsoid"
NO_DEPARTURE = "no departure: the volumes have no times"


@dataclass(frozen=True)
class Volume4:
    """One 4D volume of an intent.

    Attributes
    ----------
    polygon
        The outline, WGS 84 (lon, lat degrees), no holes.
    lower_w84_m, upper_w84_m
        Lower and upper altitude, metres above the WGS 84 ellipsoid.
    start, end
        Aware UTC datetimes; None (both) when the intent has no departure: the volume holds at every time.
    """

    polygon: shapely.Polygon
    lower_w84_m: float
    upper_w84_m: float
    start: dt.datetime | None
    end: dt.datetime | None

    @property
    def vertices(self) -> int:
        """The polygon's vertices (its ring without the closing repeat)."""
        return len(self.polygon.exterior.coords) - 1


@dataclass(frozen=True)
class Intent:
    """An operational intent: its volumes and whether it can be filed with a UTM service.

    Attributes
    ----------
    volumes
        The 4D volumes, in flight order.
    fileable
        False when its heights are above an unknown ground or it has no departure.
    reason
        Why it is not fileable (None when it is).
    mission
        The mission's name (None when unknown).
    """

    volumes: tuple[Volume4, ...]
    fileable: bool = True
    reason: str | None = None
    mission: str | None = None

    @property
    def vertices(self) -> int:
        """The vertices of all its polygons."""
        return sum(v.vertices for v in self.volumes)

    @property
    def timed(self) -> bool:
        """Whether its volumes have times (the mission had a departure): only timed intents can be deconflicted;
        two without times would meet wherever they share space."""
        return bool(self.volumes) and all(v.start is not None and v.end is not None for v in self.volumes)


def _densify(
    xy: NDArray[np.float64], h: NDArray[np.float64], t: NDArray[np.float64], step_m: float
) -> tuple[NDArray[np.float64], NDArray[np.float64], NDArray[np.float64]]:
    """The line with every leg longer than ``step_m`` (plan view) cut into equal pieces, h and t linear along it.

    Every given point is kept exactly as given (the end of a leg is not recomputed as ``a + 1.0 * (b - a)``, which
    in floating point can differ from ``b`` by a unit in the last place: a volume's lowest height would then lie
    above the given point's height minus ``vertical_m``, and the point would be outside its volume)."""
    parts_xy, parts_h, parts_t = [xy[:1]], [h[:1]], [t[:1]]
    for i in range(len(xy) - 1):
        n = max(1, math.ceil(float(np.hypot(*(xy[i + 1] - xy[i]))) / step_m))
        f = np.arange(1, n, dtype=float) / n  # the cuts inside the leg, then its end as given
        parts_xy += [xy[i] + f[:, None] * (xy[i + 1] - xy[i]), xy[i + 1 : i + 2]]
        parts_h += [h[i] + f * (h[i + 1] - h[i]), h[i + 1 : i + 2]]
        parts_t += [t[i] + f * (t[i + 1] - t[i]), t[i + 1 : i + 2]]
    return np.concatenate(parts_xy), np.concatenate(parts_h), np.concatenate(parts_t)


def segments(
    xy: NDArray[np.float64], t: NDArray[np.float64], segment_m: float, segment_s: float
) -> list[tuple[int, int]]:
    """The segments of a (densified) line: (first, last) point indices, consecutive ones sharing a point (module
    docstring); a line of one point is one segment (0, 0)."""
    k = len(xy)
    if k < 2:
        return [(0, 0)]
    leg = np.hypot(*np.diff(xy, axis=0).T)
    out, first, length = [], 0, 0.0
    for i in range(k - 1):
        if i > first and (length + leg[i] > segment_m or t[i + 1] - t[first] > segment_s):
            out.append((first, i))
            first, length = i, 0.0
        length += float(leg[i])
    out.append((first, k - 1))
    return out


def _outline(xy: NDArray[np.float64], radius: float, quad_segs: int, hull: bool) -> shapely.Polygon:
    """The circumscribed buffer of a plan view, holes filled (or its convex hull)."""
    r = radius / math.cos(math.pi / (4 * quad_segs))
    geom = shapely.Point(xy[0]) if len(xy) == 1 else shapely.LineString(xy)
    buffered = geom.buffer(r, quad_segs=quad_segs)
    if hull:
        buffered = buffered.convex_hull
    assert isinstance(buffered, shapely.Polygon)
    return shapely.Polygon(buffered.exterior)


def _outlines(
    xy: NDArray[np.float64], t: NDArray[np.float64], radius: float, segment_m: float, segment_s: float, most: int
) -> tuple[list[tuple[int, int]], list[shapely.Polygon]]:
    """Segments and their grid-CRS outlines with at most ``most`` vertices in all (module docstring)."""
    while True:
        segs = segments(xy, t, segment_m, segment_s)
        for hull, q in [*((False, q) for q in QUAD_SEGS), (True, 1)]:
            polys = [_outline(xy[a : b + 1], radius, q, hull) for a, b in segs]
            if sum(len(p.exterior.coords) - 1 for p in polys) <= most:
                return segs, polys
        if len(segs) == 1:
            rect = polys[0].minimum_rotated_rectangle
            assert isinstance(rect, shapely.Polygon)
            return segs, [shapely.Polygon(rect.exterior)]
        segment_m, segment_s = 2 * segment_m, 2 * segment_s


def build_intent(
    xy: ArrayLike,
    heights_w84: ArrayLike,
    times_s: ArrayLike,
    departure: dt.datetime | None,
    grid: Grid,
    *,
    lateral_m: float,
    vertical_m: float,
    time_buffer_s: float = TIME_BUFFER_S,
    max_vertices: int = MAX_VERTICES,
    ellipsoidal: bool = True,
    segment_m: float = SEGMENT_M,
    segment_s: float = SEGMENT_S,
    mission: str | None = None,
    reason: str | None = None,
    late_s: float = 0.0,
) -> Intent:
    """The operational intent of a flown line (module docstring).

    Parameters
    ----------
    xy
        float (k, 2): the line's points in the grid's CRS, metres.
    heights_w84
        float (k,): their heights above the WGS 84 ellipsoid, metres (over flat ground: above the ground, with
        ``ellipsoidal`` False).
    times_s
        float (k,): their times, seconds from ``departure``, not decreasing.
    departure
        Aware datetime of time 0; None: no times (not fileable).
    grid
        The grid whose CRS ``xy`` is in.
    lateral_m
        Horizontal half-width around the line (flight geography + contingency), metres.
    vertical_m
        Margin below the lowest and above the highest height, metres.
    time_buffer_s, max_vertices, segment_m, segment_s
        Module docstring.
    ellipsoidal
        False when ``heights_w84`` are above a flat ground of unknown altitude (not fileable).
    mission
        The mission's name.
    reason
        Another reason the intent is not fileable (e.g. an assumed departure), or None.
    late_s
        Seconds by which every point may be later than ``times_s`` (a second clock of the same flight): each
        volume's end is that much later.

    Raises
    ------
    ValueError
        No point, mismatched shapes, values not finite, times that decrease, a naive departure, or a negative margin.
    """
    p = np.asarray(xy, dtype=float).reshape(-1, 2)
    h, t = np.asarray(heights_w84, dtype=float).ravel(), np.asarray(times_s, dtype=float).ravel()
    if not len(p) or len(h) != len(p) or len(t) != len(p):
        raise ValueError(f"build_intent: {len(p)} points, {len(h)} heights, {len(t)} times; need as many, ≥ 1")
    if not (np.isfinite(p).all() and np.isfinite(h).all() and np.isfinite(t).all()):
        raise ValueError("build_intent: points, heights and times must be finite")
    if (np.diff(t) < 0).any():
        raise ValueError("build_intent: times_s decrease")
    if departure is not None and departure.utcoffset() is None:
        raise ValueError("build_intent: departure must be an aware datetime")
    if min(lateral_m, vertical_m, time_buffer_s, late_s) < 0 or segment_m <= 0 or segment_s <= 0:
        raise ValueError("build_intent: lateral_m, vertical_m, time_buffer_s, late_s ≥ 0; segment_m, segment_s > 0")
    p, h, t = _densify(p, h, t, segment_m)
    segs, polys = _outlines(p, t, lateral_m + EDGE_MARGIN_M, segment_m, segment_s, max_vertices)
    base = None if departure is None else departure.astimezone(dt.UTC)
    volumes = []
    for (a, b), poly in zip(segs, polys, strict=True):
        ring = np.asarray(poly.exterior.coords)
        lon, lat = grid.to_lonlat(ring[:, 0], ring[:, 1])
        start = end = None
        if base is not None:
            start = base + dt.timedelta(seconds=math.floor(t[a] - time_buffer_s))
            end = base + dt.timedelta(seconds=math.ceil(t[b] + late_s + time_buffer_s))
            start, end = start.replace(microsecond=0), end.replace(microsecond=0)
            if end < base + dt.timedelta(seconds=float(t[b]) + late_s + time_buffer_s):
                end += dt.timedelta(seconds=1)
        low, high = float(h[a : b + 1].min()) - vertical_m, float(h[a : b + 1].max()) + vertical_m
        lower, upper = min(math.floor(low * 100) / 100, low), max(math.ceil(high * 100) / 100, high)
        volumes.append(Volume4(shapely.Polygon(np.column_stack([lon, lat])), lower, upper, start, end))
    reasons = [r for r in (None if ellipsoidal else NO_TERRAIN, None if departure else NO_DEPARTURE, reason) if r]
    return Intent(tuple(volumes), not reasons, "; ".join(reasons) if reasons else None, mission)


def mission_intent(
    result: MissionResult,
    grid: Grid,
    *,
    lateral_m: float,
    vertical_m: float,
    time_buffer_s: float = TIME_BUFFER_S,
    max_vertices: int = MAX_VERTICES,
    drone: DroneProfile | None = None,
    reason: str | None = None,
) -> Intent | None:
    """The intent of a [`MissionResult`][bvlos.plan.results.MissionResult]: the line its plan flies
    ([`plan_line`][bvlos.plan.results.MissionResult.plan_line]) at its planned times; None without a line.

    The flown points are at ``time_s`` from the departure (without times: the line's points at 0, not fileable). A
    take-off the plan adds (the paper preset: [`with_ground_ends`][bvlos.plan.flight.with_ground_ends]) starts on
    the ground ``climb / climb_speed_mps`` seconds before the first flown point, and a landing it adds ends
    ``descent / descent_speed_mps`` after the last (``drone``'s speeds, default bvlos's default drone); as the
    plan's own clock starts on the ground at the departure, every point may be as much later
    (``late_s``, [`build_intent`][bvlos.plan.intent.build_intent]). The heights are above the ellipsoid from the
    line's ``ground_amsl`` (over flat ground: above the ground, not fileable).
    """
    line, flown = result.plan_line, result.flown
    if line is None or flown is None or not len(line.points):
        return None
    d = drone or DroneProfile()
    pts = line.points
    lon, lat = grid.to_lonlat(pts[:, 0], pts[:, 1])
    amsl = line.amsl
    heights = pts[:, 2] if amsl is None else amsl
    if amsl is not None:
        try:
            heights = to_ellipsoidal(AMSL_DATUM, lon, lat, amsl)
        except InputError as exc:  # no geoid grid: planning goes on, the intent cannot be filed
            reason = "; ".join(r for r in (reason, f"heights above mean sea level (EGM96), not the ellipsoid: {exc}")
                               if r)  # fmt: skip
    times = np.asarray(result.time_s, dtype=float) if result.time_s is not None else np.zeros(len(flown.points))
    added_takeoff = bool(line.leg_kind.size and line.leg_kind[0] == TAKEOFF and not (
        flown.leg_kind.size and flown.leg_kind[0] == TAKEOFF))  # fmt: skip
    added_landing = len(pts) - len(flown.points) - int(added_takeoff) > 0
    climb_s = float(heights[1] - heights[0]) / d.climb_speed_mps if added_takeoff and len(pts) > 1 else 0.0
    if added_takeoff:
        times = np.concatenate([[times[0] - climb_s], times])
    if added_landing:
        times = np.concatenate([times, [times[-1] + float(heights[-2] - heights[-1]) / d.descent_speed_mps]])
    return build_intent(
        pts[:, :2], heights, times, result.departure, grid, lateral_m=lateral_m, vertical_m=vertical_m,
        time_buffer_s=time_buffer_s, max_vertices=max_vertices, ellipsoidal=amsl is not None,
        mission=result.mission.name, reason=reason, late_s=max(climb_s, 0.0),
    )  # fmt: skip


def posix_seconds(t_utc: Any) -> NDArray[np.float64]:
    """float64 (n,): POSIX seconds of aware datetimes (or of numbers, taken as POSIX seconds already)."""
    arr = np.atleast_1d(np.asarray(t_utc, dtype=object))
    if arr.size and isinstance(arr.flat[0], dt.datetime):
        return np.array([v.timestamp() for v in arr.ravel()], dtype=float)
    return arr.astype(float).ravel()


def contains(intent: Intent, lon: ArrayLike, lat: ArrayLike, h_w84: ArrayLike, t_utc: Any = None) -> NDArray[np.bool_]:
    """bool (n,): which points lie in some volume of ``intent`` in space and time (boundaries inside).

    Parameters
    ----------
    lon, lat
        float (n,): WGS 84 degrees.
    h_w84
        float (n,): heights above the WGS 84 ellipsoid, metres.
    t_utc
        (n,) aware datetimes or POSIX seconds; None: in space only, at any time.
    """
    x, y = np.atleast_1d(np.asarray(lon, dtype=float)), np.atleast_1d(np.asarray(lat, dtype=float))
    h = np.atleast_1d(np.asarray(h_w84, dtype=float))
    t = None if t_utc is None else posix_seconds(t_utc)
    inside = np.zeros(len(x), dtype=bool)
    if not intent.volumes or not len(x):
        return inside
    tree = shapely.STRtree([v.polygon for v in intent.volumes])
    pt, vol = tree.query(shapely.points(x, y), predicate="intersects")
    lower = np.array([v.lower_w84_m for v in intent.volumes])
    upper = np.array([v.upper_w84_m for v in intent.volumes])
    ok = (h[pt] >= lower[vol]) & (h[pt] <= upper[vol])
    if t is not None:
        start = np.array([-np.inf if v.start is None else v.start.timestamp() for v in intent.volumes])
        end = np.array([np.inf if v.end is None else v.end.timestamp() for v in intent.volumes])
        ok &= (t[pt] >= start[vol]) & (t[pt] <= end[vol])
    inside[pt[ok]] = True
    return inside


def intersections(a: Intent, b: Intent) -> list[tuple[int, int, dt.datetime | None, dt.datetime | None]]:
    """The pairs of volumes of two intents that intersect in 4D: their polygons intersect, their altitude ranges and
    their time ranges overlap (closed ranges: touching counts); each pair ``(i, j, start, end)`` with ``i`` a volume
    of ``a``, ``j`` one of ``b`` and the time overlap (None for an end a volume without times leaves open), sorted."""
    if not a.volumes or not b.volumes:
        return []
    tree = shapely.STRtree([v.polygon for v in b.volumes])
    ia, jb = tree.query([v.polygon for v in a.volumes], predicate="intersects")
    out = []
    for i, j in sorted(zip(ia.tolist(), jb.tolist(), strict=True)):
        u, v = a.volumes[i], b.volumes[j]
        if u.lower_w84_m > v.upper_w84_m or v.lower_w84_m > u.upper_w84_m:
            continue
        starts = [s for s in (u.start, v.start) if s is not None]
        ends = [e for e in (u.end, v.end) if e is not None]
        start, end = (max(starts) if starts else None), (min(ends) if ends else None)
        if start is not None and end is not None and start > end:
            continue
        out.append((i, j, start, end))
    return out
