"""The time-aware forward search: Dijkstra on the implicit dependability graph that refuses to fly through a no-fly
zone while it is active (issue 24).

Some zones switch on and off during a flight ([`bvlos.schedules`][bvlos.schedules]). Their cubes keep their pairs in
the [`ImplicitGraph`][bvlos.plan.search.ImplicitGraph]; a [`TimeMask`][bvlos.plan.timed.TimeMask] holds, per cube, the
merged active intervals of the zones covering it, in seconds from the departure.
[`solve_timed`][bvlos.plan.timed.solve_timed] runs the one-way Dijkstra of [`bvlos.plan.search`][bvlos.plan.search]
(the same vertices, weights and tie-break; it stops at the first goal settled, as
``solve_implicit_to_set(..., bidirectional=False)``) and carries on each label the arrival time of the drone:

- the start cube is reached at ``start_time_s`` (the take-off climb), a move takes its 3D length over the cruise speed
  (over terrain the length between the two cube centres as they stand on the ground, so a level move up a slope
  climbs), the up-edges (attach, hand over) and the down-edges take no time;
- a label occupies a cube from the start of the move into it to the end of the move out of it (the drone's stay inside
  it, from face to face, lies within; the start cube from 0, the take-off). A move ``f -> g`` (from time ``t_f`` to
  ``t_g``) is **refused** when ``f`` or ``g`` is blocked over ``[t_f, t_g]``: a cube is blocked over ``[a, b]`` when an
  active interval ``[start, end)`` of its zones meets ``[a - buffer_s, b + buffer_s]``. The start cube is checked over
  ``[0, start_time_s]``; if it is blocked there is no route.

Guarantees
----------
The route returned **never occupies a cube while a zone covering it is active** (± ``buffer_s``): every move of it was
checked with the times of the labels along it (a vertex's time changes only with its label, never after it is
settled). Its cost is **exact when no move was refused** (``TimedRoute.refused == 0``): the search then did exactly what
[`solve_implicit`][bvlos.plan.search.solve_implicit] does without the timed zones, whose optimum is a lower bound of
the time-dependent problem and is met here. **When moves were refused it may be sub-optimal**: a vertex keeps only its
cheapest label (a label-setting search on cost), so a dearer label that would have arrived at a better time is
discarded. Example: the cheapest way to the cube before a zone reaches it late, when the zone has opened, and the move
on is refused; a slightly dearer way there that would have arrived before the zone opened, and passed, is dropped at
that cube, so the search detours farther or finds no route. Nor does it wait: a route that would have to hover (or
loop) until a zone closes is not found. The caller logs ``refused``.

Measured (``tests/test_timed_search.py::test_brute_force_optimum``, ``-s`` prints it) against an exact search over
the states (cube, tower, time), no waiting: of 400 random boxes of 4 × 3 × 1 and 3 × 3 × 2 cubes with one to three
switching zones over up to a third of the box each (far denser than a real mission), 351 got a route, 234 of them with
moves refused; 8 had a gap to the optimum over walks (which may loop, a way to wait), the largest 96 %, the median
12 %, and 36 had a route over walks where this search found none; against the optimum over
simple paths (no cube twice): 6 gaps, the largest 74 %, median 15 %, and 7 routes not found. Never a violation of the
mask; no gap when nothing was refused.

Memory: on top of the one-way search of [`bvlos.plan.search`][bvlos.plan.search], a float64 time per vertex (8 bytes,
faulted in as written).
"""

from __future__ import annotations

import logging
import math
from dataclasses import dataclass, field
from typing import NamedTuple

import numba
import numpy as np
from numpy.typing import ArrayLike, NDArray

from bvlos.plan import buffers
from bvlos.plan.bound import Bound
from bvlos.plan.columns import column_of
from bvlos.plan.farbuckets import far_buckets, far_entries, push_far, ready_to_pop
from bvlos.plan.heap import push
from bvlos.plan.labels import distance, distances, label
from bvlos.plan.moves import terrain_flight_cost_jit
from bvlos.plan.route import Route
from bvlos.plan.search import (
    ImplicitGraph,
    check_mission,
    goal_bound,
    grown_queue,
    is_goal,
    route_from_path,
    search_buffers,
    start_goal_vertices,
)

log = logging.getLogger(__name__)


@dataclass(frozen=True)
class TimeMask:
    """When each cube of a box is closed by a switching no-fly zone.

    Build it with [`time_mask`][bvlos.plan.timed.time_mask]. Cubes covered by the same set of zones share a group.

    Attributes
    ----------
    group
        int32 (h·m·n,): per cube in the canonical flat order ``(z-1)·m·n + y·n + x``, the index of its group, -1 when no
        timed zone covers it.
    indptr
        int64 (G + 1,): the intervals of group ``k`` are ``indptr[k]:indptr[k+1]``.
    start_s, end_s
        float64 (I,): per group the union of the active intervals ``[start, end)`` of the zones covering its cubes,
        sorted, merged (disjoint, not touching), seconds from the departure (±inf allowed).
    buffer_s
        seconds ≥ 0: a cube is blocked over ``[a, b]`` when one of its intervals meets ``[a - buffer_s, b + buffer_s]``.
    """

    group: NDArray[np.int32] = field(repr=False)
    indptr: NDArray[np.int64] = field(repr=False)
    start_s: NDArray[np.float64] = field(repr=False)
    end_s: NDArray[np.float64] = field(repr=False)
    buffer_s: float = 0.0

    @property
    def n_groups(self) -> int:
        return int(self.indptr.size - 1)

    @classmethod
    def empty(cls, n_cubes: int, buffer_s: float = 0.0) -> TimeMask:
        """A mask without timed zones for a box of ``n_cubes`` cubes."""
        return cls(
            np.full(n_cubes, -1, dtype=np.int32), np.zeros(1, dtype=np.int64), np.empty(0), np.empty(0), buffer_s
        )

    def blocked(self, flat: int, a: float, b: float) -> bool:
        """Whether cube ``flat`` (canonical) is blocked for a label occupying it over ``[a, b]`` (seconds)."""
        k = int(self.group[flat])
        if k < 0:
            return False
        lo, hi = int(self.indptr[k]), int(self.indptr[k + 1])
        return bool(_meets(self.start_s, self.end_s, lo, hi, a - self.buffer_s, b + self.buffer_s))


class TimedRoute(NamedTuple):
    """A route of [`solve_timed`][bvlos.plan.timed.solve_timed] with its times.

    Attributes
    ----------
    route
        the [`Route`][bvlos.plan.route.Route] (as [`bvlos.plan.search.solve_implicit`][bvlos.plan.search.solve_implicit]
        reports it).
    times_s
        float64 (len(route.cells),): the arrival time at each route cell, seconds from the departure
        (``start_time_s`` at the start cell).
    refused
        the moves the time mask refused that would have improved a label (0: the route is optimal).
    settled
        the vertices settled.
    """

    route: Route
    times_s: NDArray[np.float64]
    refused: int
    settled: int


def time_mask(
    shape3d: tuple[int, int, int],
    zone_cubes: list[NDArray[np.int64]],
    zone_intervals: list[NDArray[np.float64]],
    buffer_s: float,
) -> TimeMask:
    """The [`TimeMask`][bvlos.plan.timed.TimeMask] of a box from its switching zones.

    Parameters
    ----------
    shape3d
        (h, m, n) of the box.
    zone_cubes
        per zone, int (k,): the canonical flat indices of the cubes it covers.
    zone_intervals
        per zone, float64 (j, 2): its active intervals ``[start, end)``, seconds from the departure, any order,
        possibly overlapping (empty ones, ``end <= start``, are dropped; ±inf allowed, NaN not).
    buffer_s
        the time buffer, seconds ≥ 0 (``[flight] zone_time_buffer_s``).

    Notes
    -----
    Groups are the distinct sets of zones covering a cube (found as bit sets, one 64-bit word per 64 zones), so the
    intervals are stored once per set, not per cube.
    """
    h, m, n = shape3d
    n_cubes = h * m * n
    if len(zone_cubes) != len(zone_intervals):
        raise ValueError(f"{len(zone_cubes)} zones of cubes but {len(zone_intervals)} of intervals")
    if not (math.isfinite(buffer_s) and buffer_s >= 0):
        raise ValueError(f"buffer_s must be finite and >= 0, not {buffer_s!r}")
    cubes = [np.unique(np.asarray(c, dtype=np.int64).reshape(-1)) for c in zone_cubes]
    spans = [np.asarray(iv, dtype=np.float64).reshape(-1, 2) for iv in zone_intervals]
    for z, (c, iv) in enumerate(zip(cubes, spans, strict=True)):
        if c.size and (c[0] < 0 or c[-1] >= n_cubes):
            raise ValueError(f"zone {z}: cube indices outside 0..{n_cubes - 1}")
        if np.isnan(iv).any():
            raise ValueError(f"zone {z}: NaN in its active intervals")
    group = np.full(n_cubes, -1, dtype=np.int32)
    covered = np.unique(np.concatenate(cubes)) if cubes else np.empty(0, dtype=np.int64)
    if covered.size == 0:
        return TimeMask(group, np.zeros(1, dtype=np.int64), np.empty(0), np.empty(0), float(buffer_s))
    words = -(-len(cubes) // 64)
    bits = np.zeros((covered.size, words), dtype=np.uint64)
    for z, c in enumerate(cubes):
        bits[np.searchsorted(covered, c), z // 64] |= np.uint64(1) << np.uint64(z % 64)
    sets, inverse = np.unique(bits, axis=0, return_inverse=True)
    group[covered] = inverse.reshape(-1).astype(np.int32)
    indptr = [0]
    starts: list[NDArray[np.float64]] = []
    ends: list[NDArray[np.float64]] = []
    for row in sets:
        members = [z for z in range(len(cubes)) if (int(row[z // 64]) >> (z % 64)) & 1]
        s, e = _merged(np.concatenate([spans[z] for z in members]))
        starts.append(s)
        ends.append(e)
        indptr.append(indptr[-1] + s.size)
    return TimeMask(
        group, np.asarray(indptr, dtype=np.int64), np.concatenate(starts), np.concatenate(ends), float(buffer_s)
    )


def _merged(iv: NDArray[np.float64]) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """The union of the intervals ``[start, end)`` (rows of ``iv``) as sorted, disjoint, non-touching ones."""
    iv = iv[iv[:, 1] > iv[:, 0]]
    iv = iv[np.argsort(iv[:, 0], kind="stable")]
    out_s: list[float] = []
    out_e: list[float] = []
    for s, e in iv.tolist():
        if out_e and s <= out_e[-1]:
            out_e[-1] = max(out_e[-1], e)
        else:
            out_s.append(s)
            out_e.append(e)
    return np.asarray(out_s, dtype=np.float64), np.asarray(out_e, dtype=np.float64)


class _MaskTables(NamedTuple):
    """A [`TimeMask`][bvlos.plan.timed.TimeMask] as the kernel reads it."""

    group: NDArray[np.int32]
    indptr: NDArray[np.int64]
    start: NDArray[np.float64]
    end: NDArray[np.float64]
    buffer: float


class _Timing(NamedTuple):
    """How long a move takes: 3D length / ``speed``; over terrain (``terrain``) the columns' ``ground`` (m·n,)."""

    cell: float
    speed: float
    terrain: bool
    ground: NDArray[np.float64]


class _TimedState(NamedTuple):
    """Where a timed search stands: over when ``size`` is 0 or ``reached`` ≥ 0 (the goal settled, column id)."""

    size: int
    reached: int
    settled: int
    refused: int


@numba.njit(cache=True, nogil=True, inline="always")
def _meets(start, end, lo, hi, a, b):
    """Whether one of the sorted disjoint intervals ``[start[i], end[i])``, ``lo <= i < hi``, meets ``[a, b]``."""
    top = hi
    while lo < hi:  # the first interval ending after a
        mid = (lo + hi) >> 1
        if end[mid] <= a:
            lo = mid + 1
        else:
            hi = mid
    return lo < top and start[lo] <= b


@numba.njit(cache=True, nogil=True, inline="always")
def _blocked(mask, flat, a, b):
    """Whether canonical cube ``flat`` is blocked for a label occupying it over ``[a, b]``."""
    k = mask.group[flat]
    if k < 0:
        return False
    return _meets(mask.start, mask.end, mask.indptr[k], mask.indptr[k + 1], a - mask.buffer, b + mask.buffer)


@numba.njit(cache=True, nogil=True)
def _dijkstra_timed(tables, moves, allowed, mask, timing, bound, goals, buf, far, tim, state, max_degree):  # noqa: C901
    """`bvlos.plan.search._dijkstra_implicit` with a time per vertex (``tim``, seconds, float64 (V,)): the same loop,
    weights and tie-break; a move that would improve a label is refused when its source or target cube is blocked by
    ``mask`` over the move's time span. Stops at the first goal settled (``state.reached``). ``bound``: A*'s column
    bound or empty, and ``far`` its far buckets ([`bvlos.plan.farbuckets`][bvlos.plan.farbuckets]), as
    `_dijkstra_implicit` takes them (with a consistent bound each vertex is settled with the label the plain search
    gives it, so the two return the same route)."""
    h, m, n, indptr, tower, pair_cube, w_up, w_move = tables[:8]
    offsets, delta, flight, has_flight = moves[0], moves[1], moves[4], moves[6]
    ground, terrain, cell, per_km, per_100m = moves[7:]
    t_cell, speed, t_terrain, t_ground = timing
    lab, pred, hkey, hid = buf
    size, reached, settled, refused = state
    n_cubes = h * m * n
    mn = m * n
    hcol, htow, hcell = bound
    astar = hcol.size > 0
    towered = htow.size > 0
    fmeta, fimeta = far.meta, far.imeta
    while True:
        size, go = ready_to_pop(far, hkey, hid, size, max_degree)
        if not go:  # the queue is empty, or the near heap or the pool is short of room
            break
        f_base, f_scale, f_near = fmeta[0], fmeta[1], fimeta[0] + 1  # a key is near when (key - base)·scale < near
        du, u = hkey[0], hid[0]  # pop (written out)
        size -= 1
        if size > 0:
            d, v = hkey[size], hid[size]
            i = 0
            while True:
                c = 4 * i + 1
                if c >= size:
                    break
                best, bk, bv = c, hkey[c], hid[c]
                for c2 in range(c + 1, min(c + 4, size)):
                    k2 = hkey[c2]
                    if k2 < bk or (k2 == bk and hid[c2] < bv):
                        best, bk, bv = c2, k2, hid[c2]
                if not (bk < d or (bk == d and bv < v)):
                    break
                hkey[i] = bk
                hid[i] = bv
                i = best
            hkey[i] = d
            hid[i] = v
        hu = 0.0
        if astar:  # the bound of u (bvlos.plan.bound), as it was computed when u was pushed
            if u >= n_cubes:
                hu = hcol[pair_cube[u - n_cubes] // h] + (htow[tower[u - n_cubes]] if towered else 0.0)
            else:
                hu = hcell[u]
            gu = distance(lab[u])
            if du > gu + hu:  # stale
                continue
            du = gu
        elif label(du) < lab[u]:  # stale: du > dist(u)
            continue
        settled += 1
        tu = tim[u]
        if u < n_cubes:  # cell vertex: up-edges to its pairs (no time)
            if is_goal(goals, u):
                reached = u
                break
            for j in range(indptr[u], indptr[u + 1]):
                d = du + w_up[j]
                v = n_cubes + j
                ld = label(d)
                if ld > lab[v]:
                    hv = 0.0
                    if astar:
                        hv = hcol[u // h] + (htow[tower[j]] if towered else 0.0)
                        if not hv < np.inf:
                            continue
                    lab[v] = ld
                    pred[v] = u
                    tim[v] = tu
                    if (d + hv - f_base) * f_scale < f_near:
                        push(hkey, hid, size, d + hv, v)
                        size += 1
                    else:
                        push_far(far, d + hv, v)
            continue
        j = u - n_cubes
        f = pair_cube[j]
        t = tower[j]
        r = j - indptr[f]  # t's rank in its cube
        d = du + 0.0  # the down-edge (no time)
        ld = label(d)
        if ld > lab[f]:
            hf = hcell[f] if astar else 0.0
            lab[f] = ld
            pred[f] = u
            tim[f] = tu
            if (d + hf - f_base) * f_scale < f_near:
                push(hkey, hid, size, d + hf, f)
                size += 1
            else:
                push_far(far, d + hf, f)
        f_flat = (f % h) * mn + f // h  # canonical index of cube f
        moves_of_f = allowed[f]
        for o in range(26):
            if not (moves_of_f >> o) & 1:  # out of the box, into a cube without pairs, or across a blocked corner
                continue
            g = f + delta[o]  # find tower t in cube g's sorted list: first at t's rank r in cube f
            k0 = indptr[g]
            end = indptr[g + 1]
            k = k0 + r
            if k >= end or tower[k] != t:
                k = k0
                if end - k0 > 8:
                    hi = end
                    while k < hi:
                        mid = (k + hi) >> 1
                        if tower[mid] < t:
                            k = mid + 1
                        else:
                            hi = mid
                else:
                    while k < end and tower[k] < t:
                        k += 1
                if k == end or tower[k] != t:
                    continue
            w = w_move[k]  # the move rules (bvlos.plan.moves)
            if not w < np.inf:
                continue
            if has_flight:
                if terrain:
                    rise = ground[g // h] - ground[f // h]
                    w = w + terrain_flight_cost_jit(
                        offsets[o, 0], offsets[o, 1], offsets[o, 2], rise, cell, per_km, per_100m
                    )
                else:
                    w = w + flight[o]
            d = du + w
            v = n_cubes + k
            ld = label(d)
            if ld > lab[v]:
                hv = 0.0
                if astar:
                    hv = hcol[g // h] + (htow[t] if towered else 0.0)
                    if not hv < np.inf:
                        continue
                dz = offsets[o, 0]
                run2 = (offsets[o, 1] * offsets[o, 1] + offsets[o, 2] * offsets[o, 2]) * t_cell * t_cell
                climb = dz * t_cell
                if t_terrain:
                    climb += t_ground[g // h] - t_ground[f // h]
                tv = tu + math.sqrt(run2 + climb * climb) / speed
                if _blocked(mask, (g % h) * mn + g // h, tu, tv) or _blocked(mask, f_flat, tu, tv):
                    refused += 1
                    continue
                lab[v] = ld
                pred[v] = u
                tim[v] = tv
                if (d + hv - f_base) * f_scale < f_near:
                    push(hkey, hid, size, d + hv, v)
                    size += 1
                else:
                    push_far(far, d + hv, v)
    return _TimedState(size, reached, settled, refused)


def _path_to(pred: NDArray[np.integer], start: int, goal: int) -> NDArray[np.int64]:
    """The vertex path start .. goal along the predecessors."""
    path = [goal]
    while path[-1] != start:
        path.append(int(pred[path[-1]]))
    return np.asarray(path[::-1], dtype=np.int64)


def solve_timed(
    graph: ImplicitGraph,
    start_flat: int,
    goal_flats: ArrayLike,
    mask: TimeMask,
    *,
    cruise_speed_mps: float,
    cell_size: float,
    start_time_s: float = 0.0,
    ground: NDArray[np.float64] | None = None,
    astar: bool = False,
) -> TimedRoute | None:
    """The route of least weighted cost from the start cell to the cheapest of the goal cells that never occupies a
    cube while a zone covering it is active (module docstring: exact when ``refused == 0``, else possibly dearer).

    Parameters
    ----------
    graph
        the implicit graph, the timed zones' cubes in it (their pairs kept).
    start_flat
        flat cube index ``(z-1)·m·n + y·n + x`` of the start (the top of the take-off climb).
    goal_flats
        int (k,) (or one int): flat cube indices of the goals, e.g. every cruise level of a landing column; the first
        one settled (the cheapest) ends the search.
    mask
        the switching zones ([`time_mask`][bvlos.plan.timed.time_mask]).
    cruise_speed_mps
        the cruise speed, m/s (> 0): a move takes its 3D length over it.
    cell_size
        ℓ, metres (> 0).
    start_time_s
        the time the start cube is reached, seconds from the departure (the take-off climb; ≥ 0). The start cube is
        checked over ``[0, start_time_s]``.
    ground
        float64 (m, n): each column's ground in metres over terrain (a move's length between the cube centres as they
        stand on it), None over flat ground.
    astar
        search as A* with the column bound of [`bvlos.plan.bound`][bvlos.plan.bound] to the goals' columns: the same
        route, fewer vertices settled.

    Returns
    -------
    TimedRoute or None
        None when no route avoids the active zones (or the start cube is blocked, or no goal sees a tower).

    Raises
    ------
    InputError
        a goal is the start cell.
    NoRouteError
        the start sees no tower.
    """
    h, m, n = graph.shape3d
    goals = check_mission(graph.n_cubes, start_flat, goal_flats)
    for name, value in [("cruise_speed_mps", cruise_speed_mps), ("cell_size", cell_size)]:
        if not (math.isfinite(value) and value > 0):
            raise ValueError(f"{name} must be finite and > 0, not {value!r}")
    if not (math.isfinite(start_time_s) and start_time_s >= 0):
        raise ValueError(f"start_time_s must be finite and >= 0, not {start_time_s!r}")
    if mask.group.shape != (graph.n_cubes,):
        raise ValueError(f"the time mask covers {mask.group.size} cubes, the box {graph.n_cubes}")
    if not (math.isfinite(mask.buffer_s) and mask.buffer_s >= 0):
        raise ValueError(f"TimeMask.buffer_s must be finite and >= 0, not {mask.buffer_s!r}")
    if ground is not None and np.shape(ground) != (m, n):
        raise ValueError(f"ground must have the box's ground shape {(m, n)}, not {np.shape(ground)}")
    indptr = graph.towers.indptr

    def vertex_of(flat: int) -> int | None:
        return flat if indptr[flat] < indptr[flat + 1] else None

    s_flat, goal_flat_vertices = start_goal_vertices(vertex_of, start_flat, goals, "none")
    targets = np.unique(
        column_of(np.array([g for g in goal_flat_vertices if g is not None], dtype=np.int64), (h, m, n))
    )
    if targets.size == 0 or mask.blocked(s_flat, 0.0, float(start_time_s)):
        return None
    s = int(column_of(s_flat, graph.shape3d))
    n_vertices = graph.n_cubes + graph.n_pairs
    max_degree = max(27, graph.max_cube_pairs)
    buf = search_buffers(n_vertices, s, max_degree, False, True)
    tim = buffers.zeros(n_vertices, np.float64, populate=False)
    tim[s] = float(start_time_s)
    tables = _MaskTables(
        np.ascontiguousarray(mask.group, dtype=np.int32),
        np.ascontiguousarray(mask.indptr, dtype=np.int64),
        np.ascontiguousarray(mask.start_s, dtype=np.float64),
        np.ascontiguousarray(mask.end_s, dtype=np.float64),
        float(mask.buffer_s),
    )
    timing = _Timing(
        float(cell_size),
        float(cruise_speed_mps),
        ground is not None,
        np.zeros(1) if ground is None else np.ascontiguousarray(ground, dtype=np.float64).reshape(-1),
    )
    bound = goal_bound(graph, goals) if astar else Bound.none()
    state = _TimedState(size=1, reached=-1, settled=0, refused=0)
    far = far_buckets(id_dtype=buf.hid.dtype)
    while True:
        state = _dijkstra_timed(
            graph.tables, graph.moves, graph.col_moves, tables, timing, bound, targets, buf, far, tim, state,
            max_degree,
        )  # fmt: skip
        if state.reached >= 0 or (state.size == 0 and far_entries(far) == 0):
            break
        buf, far = grown_queue(buf, far, state.size, max_degree)  # the near heap or the pool is full
    log.debug("timed search settled %s vertices, %d moves refused", f"{state.settled:,}", state.refused)
    if state.reached < 0:
        return None
    path = _path_to(buf.pred, s, state.reached)
    cost = float(distances(buf.dist[state.reached : state.reached + 1])[0])
    route = route_from_path(graph, path, cost)
    n_cubes = graph.n_cubes
    move = (path[:-1] >= n_cubes) & (path[1:] >= n_cubes)
    times = np.concatenate([[tim[s]], tim[path[1:][move]]]).astype(np.float64)
    return TimedRoute(route, times, int(state.refused), int(state.settled))
