"""A conservative geofence for ground-control files: exclusion polygons that never shrink a zone.

[`build_fence`][bvlos.export.fence.build_fence] turns whole zone shapes (not clipped at the box) into at most
``max_vertices`` polygon vertices in total, the limit of the autopilot's fence storage (PX4 keeps
``DM_KEY_FENCE_POINTS_MAX`` = 64 fence items on ordinary boards, 16 on memory-constrained ones;
releases before the dataman rework also spend item 0 on a header, so give 63 there). Every output
polygon

- **covers** its zone part (an exclusion fence may grow, never shrink; checked with
  ``shapely.covers``),
- lies at least ``clearance_m`` from every route in plan view (checked with ``shapely.distance``),
- has no holes (a fence polygon cannot have any), and the vertex count (distinct vertices of the
  exterior ring) summed over the polygons is at most ``max_vertices``.

Which zone parts
    A multipolygon becomes its polygons (parts). A part farther than ``margin_m`` from every route
    is left out (default [`MARGIN_M`][bvlos.export.fence.MARGIN_M] = 2 km: beyond a fly-away's first minute at cruise
    speed a fence item does less than a nearer one). A part already closer than ``clearance_m`` to a
    route cannot be fenced without breaking the clearance and is left out. The nearest parts are
    served first; a part whose simplest shape no longer fits the budget is left out.

Holes
    A hole of an exclusion zone is allowed space. Filling it is conservative, and is done, unless
    a route passes within ``clearance_m`` of the filled hole (a route inside a permitted island).
    Such a part is cut in two by a north-south line through the hole, which opens the hole into
    notches of the two pieces, repeatedly until no piece encloses a route; each piece is then a
    part of its own.

Simplification
    Candidates for each part, each kept only when it passes both checks: its exterior ring as it
    is; the convex hull; polygons of k edges circumscribed about the hull (k of the hull's edge
    lines, spread evenly by direction; their half-planes contain the hull); the envelope and the
    minimum rotated rectangle; and the part simplified by d/2, buffered by d and simplified again
    by at most 0.4·d (Douglas-Peucker), for a ladder of d up to the part's slack (its distance from the routes minus the
    clearance). The exact ring always passes, so every kept part has a shape. Each part starts
    with its fewest-vertex candidate; the vertices left are then spent greedily where they remove
    the most excess area per vertex, weighted by ``1 / (1 + distance / 100 m)`` so that zones
    near a route are drawn tighter.

The polygons are in the zones' metric CRS; convert their vertices to WGS 84 for the plan file.
"""

from __future__ import annotations

import logging
import math
from collections.abc import Iterable, Sequence
from dataclasses import dataclass

import numpy as np
import shapely
import shapely.ops
from numpy.typing import ArrayLike, NDArray

log = logging.getLogger(__name__)

#: Zone parts farther than this from every route are left out, metres.
MARGIN_M = 2000.0
#: PX4's fence storage on ordinary boards (DM_KEY_FENCE_POINTS_MAX).
PX4_FENCE_POINTS = 64
#: Reasons a zone part is left out.
BEYOND_MARGIN, WITHIN_CLEARANCE, OVER_BUDGET = "beyond margin", "within clearance", "vertex budget"
#: Distance scale of the weight that draws near zones tighter, metres.
_NEAR_M = 100.0
#: The circumscribed polygons' edge lines are pushed this far out of the hull's, metres.
_OUTSET_M = 1e-3
#: Largest number of cuts through holes per zone part.
_MAX_CUTS = 16


@dataclass(frozen=True)
class LeftOut:
    """A zone part that is not in the fence, and why.

    Attributes
    ----------
    zone
        Index of the zone in the input.
    part
        Index of the polygon within the zone (0 for a polygon).
    reason
        `BEYOND_MARGIN` (expected, nothing to warn about), `WITHIN_CLEARANCE` (a route
        passes closer than the clearance) or `OVER_BUDGET` (no vertices left).
    distance_m
        Distance of the part from the nearest route, metres.
    """

    zone: int
    part: int
    reason: str
    distance_m: float

    def __str__(self) -> str:
        return f"zone {self.zone} part {self.part} ({self.distance_m:.0f} m from the route): {self.reason}"


@dataclass(frozen=True)
class Fence:
    """Exclusion polygons for a geofence.

    Attributes
    ----------
    polygons
        Hole-free polygons in the zones' CRS, nearest to a route first.
    zone
        int64 (len(polygons),): the input zone each polygon comes from.
    left_out
        The zone parts not fenced.
    """

    polygons: list[shapely.Polygon]
    zone: NDArray[np.int64]
    left_out: list[LeftOut]

    @property
    def vertices(self) -> int:
        """Distinct exterior vertices summed over the polygons."""
        return sum(vertex_count(p) for p in self.polygons)


def vertex_count(polygon: shapely.Polygon) -> int:
    """Distinct vertices of a polygon's exterior ring (the closing point not counted)."""
    return len(polygon.exterior.coords) - 1


def _route_geometry(routes: Sequence[ArrayLike]) -> shapely.Geometry:
    geoms = []
    for i, route in enumerate(routes):
        xy = np.asarray(route, dtype=np.float64)
        if xy.ndim != 2 or xy.shape[1] not in (2, 3) or len(xy) == 0:
            raise ValueError(f"routes[{i}] has shape {xy.shape}; expected (k, 2) or (k, 3) x, y[, altitude]")
        if not np.isfinite(xy[:, :2]).all():
            raise ValueError(f"routes[{i}] has NaN or infinite coordinates")
        geoms.append(shapely.linestrings(xy[:, :2]) if len(xy) > 1 else shapely.points(xy[0, :2]))
    if not geoms:
        raise ValueError("routes is empty; a fence needs at least one route to keep clear of")
    out = shapely.GeometryCollection(geoms)
    shapely.prepare(out)
    return out


def _polygons_of(zone: shapely.Geometry, index: int) -> list[shapely.Polygon]:
    if not isinstance(zone, shapely.Polygon | shapely.MultiPolygon | shapely.GeometryCollection):
        raise TypeError(f"zones[{index}] is a {type(zone).__name__}; expected a Polygon or MultiPolygon")
    if not zone.is_valid:
        zone = shapely.make_valid(zone)
    return [p for p in shapely.get_parts(zone) if isinstance(p, shapely.Polygon) and not p.is_empty]


def _open_holes(part: shapely.Polygon, route: shapely.Geometry, clearance_m: float) -> list[shapely.Polygon]:
    """Pieces of ``part`` whose filled exteriors keep ``clearance_m`` from the route: cut through the holes it uses."""
    pieces, done, cuts = [part], [], 0
    while pieces and cuts < _MAX_CUTS:
        piece = pieces.pop()
        used = [h for h in piece.interiors if shapely.distance(shapely.Polygon(h), route) < clearance_m]
        if not used:
            done.append(piece)
            continue
        x = shapely.Polygon(used[0]).representative_point().x
        _, ymin, _, ymax = piece.bounds
        cut = shapely.LineString([(x, ymin - 1.0), (x, ymax + 1.0)])
        pieces += [g for g in shapely.get_parts(shapely.ops.split(piece, cut)) if isinstance(g, shapely.Polygon)]
        cuts += 1
    return done + pieces


def _circumscribed(hull: shapely.Polygon, k: int) -> shapely.Polygon | None:
    """A convex k-gon containing ``hull``: k of its edge lines spread evenly by direction, or None."""
    xy = np.asarray(shapely.orient_polygons(hull).exterior.coords)[:-1]  # counter-clockwise
    n = len(xy)
    if k >= n or k < 3:
        return None
    edge = np.roll(xy, -1, axis=0) - xy
    angle = np.unwrap(np.arctan2(edge[:, 1], edge[:, 0]))
    turn = angle - angle[0]
    targets = np.arange(k) * (2 * np.pi / k)
    chosen = np.unique(np.searchsorted(turn, targets, side="left").clip(0, n - 1))
    if len(chosen) < 3:
        return None
    gaps = np.diff(np.r_[turn[chosen], turn[chosen[0]] + 2 * np.pi])
    if (gaps >= np.pi - 1e-9).any():
        return None
    d = edge[chosen]
    normal = np.column_stack([d[:, 1], -d[:, 0]]) / np.hypot(d[:, 0], d[:, 1])[:, None]  # outward
    p = xy[chosen] + _OUTSET_M * normal  # a hair outside, so the hull's vertices are covered despite rounding
    q, e = np.roll(p, -1, axis=0), np.roll(d, -1, axis=0)
    cross = d[:, 0] * e[:, 1] - d[:, 1] * e[:, 0]
    s = ((q - p)[:, 0] * e[:, 1] - (q - p)[:, 1] * e[:, 0]) / cross
    vertices = p + s[:, None] * d
    return shapely.Polygon(vertices)


def _clean(candidate: shapely.Geometry | None) -> shapely.Polygon | None:
    if candidate is None or not isinstance(candidate, shapely.Polygon) or candidate.is_empty:
        return None
    out = shapely.Polygon(candidate.exterior)
    out = shapely.remove_repeated_points(out)
    return out if out.is_valid and vertex_count(out) >= 3 else None


def _candidates(
    part: shapely.Polygon, route: shapely.Geometry, clearance_m: float, distance_m: float
) -> list[tuple[int, float, shapely.Polygon]]:
    """Fence shapes for one hole-free part that pass both checks: (vertices, area, polygon), the Pareto front."""
    exact = _clean(part)
    assert exact is not None  # a valid polygon's exterior
    shapes: list[shapely.Geometry | None] = [exact]
    hull = part.convex_hull
    shapes += [hull, part.envelope, shapely.minimum_rotated_rectangle(part)]
    n_hull = len(hull.exterior.coords) - 1 if isinstance(hull, shapely.Polygon) else 0
    for k in (3, 4, 5, 6, 8, 10, 12, 16, 20, 24, 32, 40, 48, 56, 64):
        if k < n_hull:
            shapes.append(_circumscribed(hull, k))
    slack = distance_m - clearance_m
    xmin, ymin, xmax, ymax = part.bounds
    size = math.hypot(xmax - xmin, ymax - ymin)
    ladder = {min(slack, size * f) for f in (0.5, 0.2, 0.1, 0.05, 0.02, 0.01, 0.005, 0.002)}
    ladder |= {slack * 0.5**j for j in range(9)}
    for d in sorted(x for x in ladder if x > 1e-3):
        # buffering a detailed outline far is slow: buffer its simplification (moved ≤ d/2) by d
        grown = shapely.simplify(part, 0.5 * d, preserve_topology=True).buffer(d, quad_segs=4)
        for tol in (0.4 * d, 0.2 * d, 0.1 * d):
            simple = shapely.simplify(grown, tol, preserve_topology=True)
            shapes.append(simple)
            if shapely.covers(simple, part):
                break
    out: dict[int, tuple[float, shapely.Polygon]] = {}
    for shape in shapes:
        poly = _clean(shape)
        if poly is None or not shapely.covers(poly, part) or shapely.distance(poly, route) < clearance_m:
            continue
        n, area = vertex_count(poly), poly.area
        if n not in out or area < out[n][0]:
            out[n] = (area, poly)
    front, best = [], math.inf
    for n in sorted(out):
        if out[n][0] < best:
            best = out[n][0]
            front.append((n, out[n][0], out[n][1]))
    return front


def build_fence(
    zones: Iterable[shapely.Geometry],
    routes: Sequence[ArrayLike],
    *,
    clearance_m: float,
    margin_m: float = MARGIN_M,
    max_vertices: int = PX4_FENCE_POINTS,
    mission: str = "",
) -> Fence:
    """Exclusion polygons that cover the zones near the routes, keep clear of them and fit the vertex budget.

    Parameters
    ----------
    zones
        Polygons or multipolygons in a metric CRS (the routes'), whole (not clipped at the box); the
        zones to fence, e.g. those that block every height.
    routes
        float64 (k, 2) or (k, 3) each: the flown lines, x, y in the zones' CRS (altitude ignored).
    clearance_m
        The least plan-view distance from every route to every fence polygon, metres (≥ 0).
    margin_m
        Zone parts farther than this from every route are left out, metres.
    max_vertices
        Total exterior vertices over the polygons (≥ 3).
    mission
        The mission's name, for the log line.

    Returns
    -------
    Fence
        The polygons (nearest first), the zone of each, and the parts left out with the reason;
        the caller warns about `WITHIN_CLEARANCE` and `OVER_BUDGET`.

    Raises
    ------
    ValueError
        a bad route array, no route, a negative clearance or margin, fewer than 3 vertices.
    TypeError
        a zone that is not polygonal.
    """
    _check_limits(clearance_m, margin_m, max_vertices)
    route = _route_geometry(routes)
    parts, left_out = _zone_parts(zones, route, clearance_m=clearance_m, margin_m=margin_m)
    chosen, budget, over = _fit_budget(parts, route, clearance_m=clearance_m, max_vertices=int(max_vertices))
    left_out += over
    level = _spend(chosen, budget)

    polygons = [front[level[k]][2] for k, (_, _, _, front) in enumerate(chosen)]
    zone_of = np.array([i for _, i, _, _ in chosen], dtype=np.int64)
    fence = Fence(polygons=polygons, zone=zone_of, left_out=left_out)
    _check_promises(fence, route, clearance_m=clearance_m, max_vertices=max_vertices)
    warn = [lo for lo in left_out if lo.reason != BEYOND_MARGIN]
    log.info(
        "%sfence: %d polygons, %d vertices of %d; %d zone parts beyond %.0f m%s",
        f"mission '{mission}': " if mission else "", len(polygons), fence.vertices, max_vertices,
        len(left_out) - len(warn), margin_m,
        f"; {len(warn)} left out: " + "; ".join(map(str, warn)) if warn else "",
    )  # fmt: skip
    return fence


#: (distance from the routes m, zone, part, hole-free piece) of a zone part to fence.
_Part = tuple[float, int, int, shapely.Polygon]
#: (distance m, zone, part, Pareto front of (vertices, area, polygon)) of a part given a shape.
_Chosen = tuple[float, int, int, list[tuple[int, float, shapely.Polygon]]]


def _check_limits(clearance_m: float, margin_m: float, max_vertices: int) -> None:
    """Raise ValueError for a negative or non-finite clearance, a negative margin, or fewer than 3 vertices."""
    if not (math.isfinite(clearance_m) and clearance_m >= 0):
        raise ValueError(f"clearance_m = {clearance_m}; expected metres ≥ 0")
    if not (margin_m >= 0):
        raise ValueError(f"margin_m = {margin_m}; expected metres ≥ 0")
    if int(max_vertices) != max_vertices or max_vertices < 3:
        raise ValueError(f"max_vertices = {max_vertices}; expected an integer ≥ 3 (a triangle)")


def _zone_parts(
    zones: Iterable[shapely.Geometry], route: shapely.Geometry, *, clearance_m: float, margin_m: float
) -> tuple[list[_Part], list[LeftOut]]:
    """The hole-free pieces of the zone parts to fence, nearest first, and the parts left out (beyond
    ``margin_m`` or within ``clearance_m`` of a route), in zone and part order."""
    left_out: list[LeftOut] = []
    parts: list[_Part] = []
    for i, zone in enumerate(list(zones)):
        for j, poly in enumerate(_polygons_of(zone, i)):
            dist = float(shapely.distance(poly, route))
            if dist > margin_m:
                left_out.append(LeftOut(i, j, BEYOND_MARGIN, dist))
            elif dist < clearance_m:
                left_out.append(LeftOut(i, j, WITHIN_CLEARANCE, dist))
            else:
                for piece in _open_holes(poly, route, clearance_m):
                    filled = shapely.Polygon(piece.exterior)
                    parts.append((float(shapely.distance(filled, route)), i, j, filled))
    parts.sort(key=lambda p: p[0])
    return parts, left_out


def _fit_budget(
    parts: list[_Part], route: shapely.Geometry, *, clearance_m: float, max_vertices: int
) -> tuple[list[_Chosen], int, list[LeftOut]]:
    """Give each part, nearest first, its fewest-vertex candidate while the budget allows: the parts kept with
    their Pareto fronts, the vertices left to spend, and the parts left out (over budget, or within the
    clearance after all), in the order of ``parts``."""
    chosen: list[_Chosen] = []
    left_out: list[LeftOut] = []
    budget = max_vertices
    for dist, i, j, piece in parts:
        front = _candidates(piece, route, clearance_m, dist) if budget >= 3 else []
        if budget < 3:
            left_out.append(LeftOut(i, j, OVER_BUDGET, dist))
        elif not front:  # the part is within the clearance after all (a cut piece)
            left_out.append(LeftOut(i, j, WITHIN_CLEARANCE, dist))
        elif front[0][0] > budget:
            left_out.append(LeftOut(i, j, OVER_BUDGET, dist))
        else:
            budget -= front[0][0]
            chosen.append((dist, i, j, front))
    return chosen, budget, left_out


def _check_promises(fence: Fence, route: shapely.Geometry, *, clearance_m: float, max_vertices: int) -> None:
    """The promises, checked once more on the result: every polygon keeps the clearance, the vertices fit."""
    for i, poly in zip(fence.zone, fence.polygons, strict=True):
        if shapely.distance(poly, route) < clearance_m:
            raise AssertionError(f"fence polygon of zone {i} comes closer than {clearance_m} m to a route")
    if fence.vertices > max_vertices:
        raise AssertionError(f"fence has {fence.vertices} vertices, more than {max_vertices}")


def _spend(chosen: list[_Chosen], budget: int) -> list[int]:
    """Index into each part's Pareto front after spending ``budget`` spare vertices greedily."""
    level = [0] * len(chosen)
    while True:
        best, pick = 0.0, None
        for k, (dist, _, _, front) in enumerate(chosen):
            n0, a0, _ = front[level[k]]
            weight = 1.0 / (1.0 + dist / _NEAR_M)
            for step in range(level[k] + 1, len(front)):
                n1, a1, _ = front[step]
                if n1 - n0 > budget:
                    break
                gain = weight * (a0 - a1) / (n1 - n0)
                if gain > best:
                    best, pick = gain, (k, step, n1 - n0)
        if pick is None:
            return level
        k, step, cost = pick
        level[k], budget = step, budget - cost
