"""The flown line: the cell path pulled into fewer straight 3D legs ([model §9][model-flight], "Smoothing").

Coordinates
-----------
Everything here is in *cube units* on the grid: a point is ``(u, v, w)`` with ``u`` the column
coordinate (``x + 0.5`` is a cube centre), ``v`` the row coordinate (``y + 0.5``; rows run south)
and ``w = altitude / ℓ`` (level z's centre is ``w = z``; the cube of level z spans
``w ∈ [z-½, z+½)``). The cube of a point is ``(floor(u), floor(v), floor(w + ½))``; lengths are
in cube sides (multiply by ℓ for metres).

Supercover
----------
A straight segment *touches* every cube whose closed box it meets: through an edge it touches the
four cubes around the edge, through a corner the eight around the corner. Each touched cube
carries the length of the segment inside it; a cube met only on its boundary carries 0. In the
degenerate case of a segment lying in a face plane (never the case between cube centres) the
length goes to the cube the half-open convention above names, so the lengths always add up to the
segment's length and the cubes of positive length follow one another along the segment.

Length-weighted score (one rule for the cell path and the flown line)
---------------------------------------------------------------------
A line's weighted score is ::

    Σ_cubes  len(c) · (k_GS·(-ln P_GS(c)) + k_LR·(-ln L(c, t(c))))   +   Σ_attachments k_HSR·(-ln P_HSR)

over the cubes of positive length ``len(c)`` (cube units), with ``t(c)`` the serving tower: the
first cube's attachment and every change of tower between consecutive cubes cost the
``P_HSR`` of the new (cube, tower) pair. The assignment ``t`` is the best one along the fixed line
(a Viterbi pass over the towers each cube sees); staying on a tower needs both cubes to see it.
Cubes touched with length 0 add nothing (they must still be valid, see [`leg_valid`][bvlos.plan.smoothing.leg_valid]).
``dependability`` is the same product unweighted (all k = 1) for that assignment,
``Π P_GS^len · Π L^len · Π P_HSR``, and ``cost = -ln dependability`` never underflows.

How this relates to the graph's cost ([model §5-6][model]). The polyline through the cell centres of a
cell path of cells ``c_0 .. c_{k-1}`` has positive length only in those cells (a diagonal step
passes through an edge or a corner), and cell ``c_i`` gets ``(s_{i-1} + s_i) / 2`` where ``s_i``
is the length of step i (1, √2 or √3; ``s_{-1} = s_{k-1} = 0``). The graph instead charges every
cell but the start exactly once per step, whatever the step's length. So for a straight
axis-aligned run (all steps 1) with one assignment of towers ::

    length-weighted score = graph cost + ½·w(c_0) - ½·w(c_{k-1})

with ``w(c) = k_GS·(-ln P_GS(c)) + k_LR·(-ln L(c, t))``: half of the start cube is flown and half
of the goal cube is not (the line ends at the goal's centre). Diagonal steps weigh √2 and √3 here
and 1 in the graph, which is what makes a straight leg over a staircase comparable with the
staircase: it crosses more cubes than the staircase has cells, but the lengths it flies in them
add up to less. The handover term is identical in both.

Handovers here are charged with the ``P_HSR`` of the *entered* cube's pair (the graph charges the
pair of the cube where the handover happens, just before the move); with a constant
``P_HSR`` (the paper's ½) the two agree.

Smoothing
---------
[`smooth_path`][bvlos.plan.smoothing.smooth_path] pulls the string greedily: from the current waypoint (a cell of the
path) it takes the furthest later cell centre whose leg is valid and keeps the whole line (legs so far, the
new leg, then the rest of the cell path) within ``(1 + smoothing_tolerance)`` times the cell
path's score; when none qualifies it follows the cell path to its next turning point. The whole
line's score is evaluated exactly, the Viterbi split into a forward pass over the legs so far and
the leg, and a backward pass over the rest of the cell path computed once.
"""

from __future__ import annotations

import functools
import logging
import math
from collections.abc import Iterator
from dataclasses import dataclass

import numba
import numpy as np
from numpy.typing import ArrayLike, NDArray

from bvlos.config.parameters import Objective
from bvlos.plan.cubetowers import CubeTowers

log = logging.getLogger(__name__)

#: Shift from (u, v, w) to lattice coordinates whose integers are cube faces on every axis.
_SHIFT = np.array([0.0, 0.0, 0.5])
#: Crossing parameters closer than this (as fractions of the segment) are one event: a segment
#: passing within 1e-9 of its own length of an edge or corner touches the cubes around it.
_EPS_T = 1e-9
#: Acceptance margin of a smoothed leg, relative to the cell path's score: float rounding can
#: never push the flown line over the tolerance, and ties with tolerance 0 keep the cell path.
_MARGIN = 1e-9
#: The paper's objective, every factor weighted 1 (the default of the functions here).
PAPER = Objective()
#: The most cells of the path one smoothed leg may replace: the candidates of a waypoint start this far ahead.
MAX_LEG_CELLS = 256
#: On a route of more than MAX_LEG_CELLS cells a leg replaces at most LONG_ROUTE_LEG_CELLS cells of the path, and the
#: candidates beyond _NEAR cells ahead are taken every _STRIDE cells (then the cells skipped before the one
#: accepted), which bounds the legs scored per waypoint and their lengths.
LONG_ROUTE_LEG_CELLS = 64
_NEAR, _STRIDE = 16, 8


def _candidates(i: int, j_min: int, j_max: int, long_route: bool) -> Iterator[int]:
    """The ends of the candidate legs from cell i, farthest first, down to (not including) the next turning point
    ``j_min``: every cell up to ``j_max``, or on a long route every _STRIDE-th beyond ``i + _NEAR``."""
    if not long_route:
        yield from range(j_max, j_min, -1)
        return
    near = max(j_min, i + _NEAR)
    yield from range(j_max, near, -_STRIDE)
    yield from range(min(near, j_max), j_min, -1)


#: The eight ways of taking each axis's lower or upper cube at a point on faces, edges, corners.
_OFFSETS = np.array([(a, b, c) for a in (0, 1) for b in (0, 1) for c in (0, 1)], dtype=bool)


# --------------------------------------------------------------------------- geometry


def cell_centres(cells: ArrayLike) -> NDArray[np.float64]:
    """float64 (k, 3): the centres ``(x + ½, y + ½, z)`` of cells ``(x, y, z)``, in cube units."""
    c = np.asarray(cells)
    if c.ndim != 2 or c.shape[1] != 3:
        raise ValueError(f"cells must have shape (k, 3) of (x, y, z), not {c.shape}")
    return c.astype(np.float64) + np.array([0.5, 0.5, 0.0])


def cube_of(points: ArrayLike) -> NDArray[np.int64]:
    """int64 (..., 3): the cube ``(floor(u), floor(v), floor(w + ½))`` of points in cube units."""
    return np.floor(np.asarray(points, dtype=np.float64) + _SHIFT).astype(np.int64)


def turning_points(cells: ArrayLike) -> NDArray[np.int64]:
    """int64 (j,): indices of the cells where the step direction changes, with the first and the last."""
    c = np.asarray(cells)
    if c.ndim != 2 or c.shape[1] != 3:
        raise ValueError(f"cells must have shape (k, 3) of (x, y, z), not {c.shape}")
    if len(c) <= 2:
        return np.arange(len(c), dtype=np.int64)
    steps = np.diff(c, axis=0)
    turns = np.flatnonzero((steps[1:] != steps[:-1]).any(axis=1)) + 1
    return np.concatenate([[0], turns, [len(c) - 1]]).astype(np.int64)


def _point(p: ArrayLike, name: str) -> NDArray[np.float64]:
    a = np.asarray(p, dtype=np.float64)
    if a.shape != (3,):
        raise ValueError(f"{name} must be one point (u, v, w) of shape (3,), not {a.shape}")
    if not np.isfinite(a).all():
        raise ValueError(f"{name} must be finite, not {a.tolist()}")
    return a


def _supercover(
    p0: NDArray[np.float64], p1: NDArray[np.float64]
) -> tuple[NDArray[np.int64], NDArray[np.float64], NDArray[np.float64]]:
    """Touched cubes, their lengths and the parameter t ∈ [0, 1] where each is first touched.

    Events are the parameters where a coordinate is an integer of the shifted lattice (a face
    plane). At an event each axis that sits on a plane contributes its two cubes (behind and
    ahead), the others one; between events the segment is inside exactly one cube. The touched
    cubes are the point sets at the events and the interval cubes between them, in order of t.
    """
    q0, q1 = p0 + _SHIFT, p1 + _SHIFT
    d = q1 - q0
    length = float(np.sqrt(((p1 - p0) ** 2).sum()))
    sign = np.sign(d).astype(np.int64)
    start = np.floor(q0).astype(np.int64)  # the cube before the first crossing, per axis
    flat = (d == 0) & (q0 == np.floor(q0))  # the segment lies in a face plane of this axis
    t_parts, axis_parts = [np.array([0.0, 1.0])], [np.array([-1, -1])]
    for a in range(3):
        if d[a] == 0:
            continue
        lo, hi = min(q0[a], q1[a]), max(q0[a], q1[a])
        planes = np.arange(np.ceil(lo), np.floor(hi) + 1.0)
        if planes.size == 0:
            continue
        if d[a] < 0:
            planes = planes[::-1]
        elif planes[0] == q0[a]:  # starts on a plane going up: the cube behind is below it
            start[a] -= 1
        # (c - q0) and d are exact for grid-aligned points, and equal ratios divide to equal floats
        t_parts.append(np.clip((planes - q0[a]) / d[a], 0.0, 1.0))
        axis_parts.append(np.full(planes.size, a))
    t = np.concatenate(t_parts)
    axis = np.concatenate(axis_parts)
    if length == 0.0:
        t, axis = t[:1], axis[:1]
    order = np.argsort(t, kind="stable")
    t, axis = t[order], axis[order]
    new = np.concatenate([[True], np.diff(t) > _EPS_T])
    event = np.cumsum(new) - 1
    times = t[new]
    if length > 0:
        times[-1] = 1.0
    n_events = times.size
    crossing = axis >= 0
    count = np.zeros((n_events, 3), dtype=np.int64)
    np.add.at(count, (event[crossing], axis[crossing]), 1)
    if (count > 1).any():
        raise ValueError(f"segment {p0.tolist()} -> {p1.tolist()} is too long for the crossing resolution")
    after = start + sign * np.cumsum(count, axis=0)  # (E, 3): the cube index just after each event
    before = after - sign * count  # and just before it
    on = count > 0
    q0_int = q0.astype(np.int64)
    after[:, flat], before[:, flat], on[:, flat] = q0_int[flat], q0_int[flat] - 1, True

    # point sets at the events: every choice of behind/ahead on the axes that sit on a plane
    take = _OFFSETS[None, :, :]
    ok = (~take | on[:, None, :]).all(axis=2)  # (E, 8)
    point_cubes = np.where(take, after[:, None, :], before[:, None, :])  # (E, 8, 3)
    ahead = np.broadcast_to((take & (d != 0)).sum(axis=2), ok.shape)  # in a point: behind first, ahead last
    e_idx = np.broadcast_to(np.arange(n_events)[:, None], ok.shape)
    # interval cubes between consecutive events
    iv = np.arange(n_events - 1)
    cubes = np.concatenate([point_cubes[ok], after[iv]])
    lengths = np.concatenate([np.zeros(int(ok.sum())), np.diff(times) * length])
    slot = np.concatenate([2 * e_idx[ok], 2 * iv + 1])
    sub = np.concatenate([ahead[ok], np.zeros(iv.size, dtype=np.int64)])
    seq = np.lexsort((sub, slot))
    cubes, lengths, slot = cubes[seq], lengths[seq], slot[seq]

    # each cube once, at its first occurrence (a convex box meets a segment in one interval)
    lo = cubes.min(axis=0)
    span = cubes.max(axis=0) - lo + 1
    key = ((cubes[:, 0] - lo[0]) * span[1] + (cubes[:, 1] - lo[1])) * span[2] + (cubes[:, 2] - lo[2])
    _, first, inverse = np.unique(key, return_index=True, return_inverse=True)
    total = np.bincount(inverse.reshape(-1), weights=lengths).astype(np.float64)
    along = np.argsort(first, kind="stable")
    keep = first[along]
    return cubes[keep], total[along], times[slot[keep] // 2]


def supercover(p0: ArrayLike, p1: ArrayLike) -> tuple[NDArray[np.int64], NDArray[np.float64]]:
    """The cubes a straight segment touches, with the length of the segment inside each.

    Parameters
    ----------
    p0, p1
        the segment's ends ``(u, v, w)`` in cube units (see the module docstring).

    Returns
    -------
    cubes
        int64 (k, 3): ``(x, y, z)`` of every cube whose closed box the segment meets (through an
        edge: the four around it; through a corner: the eight), in order along the segment from
        ``p0``; cubes met at one point are ordered behind-first. Cubes may lie outside any box.
    lengths
        float64 (k,): length of the segment inside each cube, in cube units; 0 for cubes met only
        on their boundary. They add up to ``|p1 - p0|``.

    Notes
    -----
    Exact for grid-aligned ends (cell centres, faces, edges and corners: the crossing parameters
    are exact ratios, and equal ratios divide to the same float); for other ends, crossings within
    ``1e-9`` of the segment's length of each other count as one (the cubes around the near edge or
    corner are touched, never missed). Vectorised over the plane crossings: O(k log k).
    """
    cubes, lengths, _ = _supercover(_point(p0, "p0"), _point(p1, "p1"))
    return cubes, lengths


def flyable(free: NDArray[np.bool_], towers: CubeTowers) -> NDArray[np.bool_]:
    """bool (h, m, n): cubes a leg may touch, free and seeing at least one tower."""
    free = np.asarray(free)
    if free.shape != towers.shape3d or free.dtype != np.bool_:
        raise ValueError(f"free must be bool of shape {towers.shape3d} (h, m, n), not {free.dtype} {free.shape}")
    return free & towers.covered()


def _cubes_valid(cubes: NDArray[np.int64], allowed: NDArray[np.bool_]) -> bool:
    h, m, n = allowed.shape
    x, y, z = cubes[:, 0], cubes[:, 1], cubes[:, 2]
    inside = (x >= 0) & (x < n) & (y >= 0) & (y < m) & (z >= 1) & (z <= h)
    return bool(inside.all()) and bool(allowed[z - 1, y, x].all())


def _surely_invalid(p0: NDArray[np.float64], p1: NDArray[np.float64], allowed: NDArray[np.bool_]) -> bool:
    """Cheap rejection: the cubes of points every half cube along the segment are touched by it,
    so one of them outside the box or not allowed makes the leg invalid."""
    steps = int(np.ceil(2.0 * np.sqrt(((p1 - p0) ** 2).sum()))) + 1
    t = np.linspace(0.0, 1.0, steps + 1)[:, None]
    return not _cubes_valid(cube_of(p0 + t * (p1 - p0)), allowed)


def leg_valid(p0: ArrayLike, p1: ArrayLike, allowed: NDArray[np.bool_]) -> bool:
    """Whether every cube the segment touches (length 0 included) lies in the box and is allowed.

    ``allowed`` is bool (h, m, n), normally [`flyable`][bvlos.plan.smoothing.flyable] of the free mask (minimum
    altitude, clearances and no-fly already in it) and the tower coverage.
    """
    allowed = np.asarray(allowed)
    if allowed.ndim != 3 or allowed.dtype != np.bool_:
        raise ValueError(f"allowed must be a bool (h, m, n) array, not {allowed.dtype} {allowed.shape}")
    cubes, _ = supercover(p0, p1)
    return _cubes_valid(cubes, allowed)


# --------------------------------------------------------------------------- scoring


@dataclass(frozen=True)
class LineCost:
    """The length-weighted score of a polyline and what explains it (module docstring).

    Attributes
    ----------
    weighted_cost
        Σ of objective-weighted ``-ln P`` terms, each cube's weighted by its length in cube units.
    cost
        ``-ln dependability``, unweighted (all k = 1), same assignment of towers.
    dependability
        ``ground_safeness · link_reliability · handover_success`` (the flown line's
        ``flown_dependability``); may underflow to 0 where ``cost`` does not.
    ground_safeness, link_reliability, handover_success
        ``Π P_GS^len``, ``Π L^len``, ``Π P_HSR`` over the line.
    handovers
        tower changes after the first attachment.
    length
        length of the line in cube units.
    cubes
        int64 (K, 3): ``(x, y, z)`` of every touched cube in order (a cube at a vertex once).
    lengths
        float64 (K,): length inside each, cube units (0: touched on its boundary only).
    cube_leg
        int64 (K,): the leg (0 = vertices 0 -> 1) where each cube is first touched.
    towers
        int64 (K,): serving tower of each cube; -1 for cubes of length 0.
    split_points
        float64 (H, 3): the points (cube units) where the serving tower changes, on the boundary
        between the two cubes; H = ``handovers``.
    split_legs
        int64 (H,): the leg each split point lies on.
    piece_towers
        int64 (H + 1,): the serving tower from the start to the first split point, between split
        points, and from the last one to the end.
    """

    weighted_cost: float
    cost: float
    dependability: float
    ground_safeness: float
    link_reliability: float
    handover_success: float
    handovers: int
    length: float
    cubes: NDArray[np.int64]
    lengths: NDArray[np.float64]
    cube_leg: NDArray[np.int64]
    towers: NDArray[np.int64]
    split_points: NDArray[np.float64]
    split_legs: NDArray[np.int64]
    piece_towers: NDArray[np.int64]

    @property
    def log10_link_reliability(self) -> float | None:
        """log10 of ``link_reliability`` from ``cost`` and the two other factors: exact where the product underflows
        to 0; None where it cannot be had (a factor 0 or an infinite cost)."""
        if not (self.ground_safeness > 0 and self.handover_success > 0 and math.isfinite(self.cost)):
            return None
        return (-self.cost - math.log(self.ground_safeness) - math.log(self.handover_success)) / math.log(10.0)


def _weight(p: NDArray[np.float64], k: float) -> NDArray[np.float64]:
    """k·(-ln p) for p in (0, 1], exactly 0 when k = 0; +inf where p = 0 (the graph leaves those out)."""
    p = np.asarray(p, dtype=np.float64)
    out = np.full(p.shape, np.inf)
    ok = p > 0
    out[ok] = 0.0 if k == 0 else k * -np.log(p[ok])
    return out


def _check_inputs(towers: CubeTowers, safeness: NDArray[np.float64]) -> NDArray[np.float64]:
    if not isinstance(towers, CubeTowers):
        raise TypeError(f"towers must be a CubeTowers, not {type(towers).__name__}")
    safeness = np.asarray(safeness, dtype=np.float64)
    if safeness.shape != towers.shape3d:
        raise ValueError(f"safeness must have the box's shape {towers.shape3d} (h, m, n), not {safeness.shape}")
    return safeness.reshape(-1)


def _flat(cubes: NDArray[np.int64], shape3d: tuple[int, int, int]) -> NDArray[np.int64]:
    h, m, n = shape3d
    x, y, z = cubes[:, 0], cubes[:, 1], cubes[:, 2]
    inside = (x >= 0) & (x < n) & (y >= 0) & (y < m) & (z >= 1) & (z <= h)
    if not inside.all():
        bad = cubes[np.flatnonzero(~inside)[0]].tolist()
        raise ValueError(f"the line passes through cube {bad} outside the box (n, m, h) = {(n, m, h)}")
    return (z - 1) * m * n + y * n + x


@dataclass(frozen=True)
class _Table:
    """Dense per-cube tower costs of a run of cubes of positive length: columns are ``ids``."""

    ids: NDArray[np.int64]  # (U,) tower indices, increasing
    unit: NDArray[np.float64]  # (K, U) len·(weighted GS + LR), inf where the tower is not seen
    switch: NDArray[np.float64]  # (K, U) weighted -ln P_HSR of attaching there, inf where not seen
    pair: NDArray[np.int64]  # (K, U) index into the CubeTowers pair arrays, -1 where not seen


def _table(
    towers: CubeTowers,
    safeness_flat: NDArray[np.float64],
    flat: NDArray[np.int64],
    lengths: NDArray[np.float64],
    objective: Objective,
) -> _Table:
    starts = towers.indptr[flat]
    counts = towers.indptr[flat + 1] - starts
    if (counts == 0).any():
        h, m, n = towers.shape3d
        f = int(flat[np.flatnonzero(counts == 0)[0]])
        raise ValueError(f"the line passes through cube {[f % n, (f // n) % m, f // (m * n) + 1]}, which sees no tower")
    row = np.repeat(np.arange(flat.size), counts)
    pair = np.arange(int(counts.sum())) + np.repeat(starts - (np.cumsum(counts) - counts), counts)
    ids, col = np.unique(towers.tower[pair], return_inverse=True)
    k, u = flat.size, ids.size
    gs = _weight(safeness_flat[flat], objective.ground_safeness)
    unit = np.full((k, u), np.inf)
    switch = np.full((k, u), np.inf)
    pairs = np.full((k, u), -1, dtype=np.int64)
    unit[row, col] = lengths[row] * (gs[row] + _weight(towers.link[pair], objective.link_reliability))
    switch[row, col] = _weight(towers.handover_success[pair], objective.handover)
    pairs[row, col] = pair
    return _Table(ids=ids, unit=unit, switch=switch, pair=pairs)


def _carry(
    state: tuple[NDArray[np.int64], NDArray[np.float64]] | None, ids: NDArray[np.int64]
) -> tuple[NDArray[np.float64], float]:
    """A forward state over towers ``state[0]`` re-indexed on ``ids``: (stay costs (U,), best cost)."""
    if state is None:  # nothing before: the first cube is an attachment
        return np.full(ids.size, np.inf), 0.0
    sid, cost = state
    stay = np.full(ids.size, np.inf)
    pos = np.searchsorted(sid, ids).clip(max=sid.size - 1)
    hit = sid[pos] == ids
    stay[hit] = cost[pos[hit]]
    return stay, float(cost.min())


def _forward(
    table: _Table, state: tuple[NDArray[np.int64], NDArray[np.float64]] | None = None
) -> tuple[NDArray[np.float64], NDArray[np.bool_], NDArray[np.int64]]:
    """Viterbi forward pass: F (K, U) the best cost ending in each (cube, tower); ``stay`` (K, U)
    whether that best came from the same tower; ``arg`` (K,) the best previous column (-1 for a
    state carried in from before)."""
    prev, best = _carry(state, table.ids)
    return _forward_loop(np.ascontiguousarray(table.unit), np.ascontiguousarray(table.switch), prev, best)


@numba.njit(cache=True)
def _forward_loop(unit, switch, prev0, best0):  # noqa: ANN001, ANN202 (numba)
    """`_forward`'s loop: from the stay costs ``prev0`` (U,) and the best cost ``best0`` before the first cube, per
    cube i the previous cube's first least column (``arg``), whether staying on each tower is no dearer than
    switching to it from that column (ties keep the tower), and the cost with the cube's own."""
    k, u = unit.shape
    f = np.empty_like(unit)
    stay = np.empty((k, u), dtype=np.bool_)
    arg = np.full(k, -1, dtype=np.int64)
    prev, best = prev0, best0
    for i in range(k):
        if i > 0:
            prev = f[i - 1]
            a = 0
            for j in range(1, u):  # the first least, as numpy's argmin
                if prev[j] < prev[a]:
                    a = j
            arg[i] = a
            best = prev[a]
        for j in range(u):
            switched = best + switch[i, j]
            keep = prev[j] <= switched
            stay[i, j] = keep
            f[i, j] = (prev[j] if keep else switched) + unit[i, j]
    return f, stay, arg


def _backtrack(f: NDArray[np.float64], stay: NDArray[np.bool_], arg: NDArray[np.int64]) -> NDArray[np.int64]:
    col = np.empty(f.shape[0], dtype=np.int64)
    col[-1] = int(f[-1].argmin())
    for i in range(f.shape[0] - 1, 0, -1):
        col[i - 1] = col[i] if stay[i, col[i]] else arg[i]
    return col


@functools.lru_cache(maxsize=4096)
def _leg_supercover(p0: bytes, p1: bytes) -> tuple[NDArray[np.int64], NDArray[np.float64], NDArray[np.float64]]:
    """`_supercover` of a leg given by its ends' float64 bytes, remembered: a line scored again with one waypoint
    dropped (`bvlos.workflow.flight.merge_short_legs`) has all its legs but two as before. Read-only arrays."""
    parts = _supercover(np.frombuffer(p0), np.frombuffer(p1))
    for a in parts:
        a.flags.writeable = False
    return parts


def _line_cubes(
    vertices: NDArray[np.float64],
) -> tuple[NDArray[np.int64], NDArray[np.float64], NDArray[np.int64], NDArray[np.float64]]:
    """Touched cubes of a polyline, each leg's supercover joined; a cube at a vertex merged once."""
    parts = [_leg_supercover(vertices[i].tobytes(), vertices[i + 1].tobytes()) for i in range(len(vertices) - 1)]
    cubes = np.concatenate([p[0] for p in parts])
    lengths = np.concatenate([p[1] for p in parts])
    t_enter = np.concatenate([p[2] for p in parts])
    leg = np.concatenate([np.full(len(p[0]), i, dtype=np.int64) for i, p in enumerate(parts)])
    new = np.concatenate([[True], (cubes[1:] != cubes[:-1]).any(axis=1)])
    run = np.cumsum(new) - 1
    first = np.flatnonzero(new)
    return cubes[first], np.bincount(run, weights=lengths).astype(np.float64), leg[first], t_enter[first]


def _vertices(vertices: ArrayLike) -> NDArray[np.float64]:
    v = np.asarray(vertices, dtype=np.float64)
    if v.ndim != 2 or v.shape[1] != 3 or len(v) < 2:
        raise ValueError(f"vertices must have shape (j, 3), j >= 2, of points (u, v, w), not {v.shape}")
    if not np.isfinite(v).all():
        raise ValueError("vertices must be finite")
    return v


def line_cost(
    vertices: ArrayLike,
    towers: CubeTowers,
    safeness: NDArray[np.float64],
    objective: Objective = PAPER,
    touched: tuple[NDArray[np.int64], NDArray[np.float64], NDArray[np.int64], NDArray[np.float64]] | None = None,
) -> LineCost:
    """Length-weighted score of a polyline, with the best tower assignment along it.

    Parameters
    ----------
    vertices
        float (j, 3), j >= 2: the polyline's vertices ``(u, v, w)`` in cube units.
    towers
        the towers each cube sees, with link reliability and handover success per pair.
    safeness
        float64 (h, m, n): P_GS of every cube.
    objective
        weights k_GS, k_LR, k_HSR.
    touched
        the cubes the line passes through, when they are not those of its straight legs in cube units (over
        terrain: [`bvlos.plan.terrainline.touched_cubes`][bvlos.plan.terrainline.touched_cubes]): (x, y, z) int64
        (K, 3), length in each (cube units), the leg each is first touched on, and where on it (0-1).

    Raises
    ------
    ValueError
        when the line has no length, or a cube it passes through (with positive length) is
        outside the box or sees no tower.

    Notes
    -----
    Cost O(K·U) for K touched cubes and U distinct towers seen along the line (Viterbi with one
    Python step per cube of positive length).
    """
    v = _vertices(vertices)
    safeness_flat = _check_inputs(towers, safeness)
    cubes, lengths, cube_leg, t_enter = _line_cubes(v) if touched is None else touched
    pos = np.flatnonzero(lengths > 0)
    if pos.size == 0:
        raise ValueError("the line has no length: its vertices are all the same point")
    flat = _flat(cubes[pos], towers.shape3d)
    table = _table(towers, safeness_flat, flat, lengths[pos], objective)
    f, stay, arg = _forward(table)
    col = _backtrack(f, stay, arg)
    weighted = float(f[-1, col[-1]])
    if not np.isfinite(weighted):
        raise ValueError("no assignment of towers along the line has a positive probability")
    tower_pos = table.ids[col]
    change = np.flatnonzero(tower_pos[1:] != tower_pos[:-1]) + 1
    attach = np.concatenate([[0], change])

    # unweighted factors for the chosen assignment
    pair = table.pair[np.arange(pos.size), col]
    nl_gs = float((lengths[pos] * -np.log(safeness_flat[flat])).sum()) if np.all(safeness_flat[flat] > 0) else np.inf
    nl_lr = float((lengths[pos] * -np.log(towers.link[pair])).sum())
    nl_hsr = float(-np.log(towers.handover_success[pair[attach]]).sum())
    cost = nl_gs + nl_lr + nl_hsr

    towers_all = np.full(len(cubes), -1, dtype=np.int64)
    towers_all[pos] = tower_pos
    entry = pos[change]  # the cube entered at each handover: its first touch is the boundary
    legs = cube_leg[entry]
    split = v[legs] + t_enter[entry, None] * (v[legs + 1] - v[legs])
    return LineCost(
        weighted_cost=weighted,
        cost=cost,
        dependability=float(np.exp(-cost)),
        ground_safeness=float(np.exp(-nl_gs)),
        link_reliability=float(np.exp(-nl_lr)),
        handover_success=float(np.exp(-nl_hsr)),
        handovers=int(change.size),
        length=float(lengths.sum()),
        cubes=cubes,
        lengths=lengths,
        cube_leg=cube_leg,
        towers=towers_all,
        split_points=split.reshape(-1, 3),
        split_legs=legs.astype(np.int64),
        piece_towers=tower_pos[attach],
    )


# --------------------------------------------------------------------------- smoothing


@dataclass(frozen=True)
class SmoothedLine:
    """The flown line and the scores of both lines.

    Attributes
    ----------
    waypoints
        float64 (j, 3): the flown line's vertices in cube units, cell centres; first = start
        centre, last = goal centre.
    cell_index
        int64 (j,): index into the cell path of the cell each waypoint is the centre of.
    flown
        [`LineCost`][bvlos.plan.smoothing.LineCost] of the flown line.
    cell_path
        [`LineCost`][bvlos.plan.smoothing.LineCost] of the cell path (the polyline through its cell centres).
    """

    waypoints: NDArray[np.float64]
    cell_index: NDArray[np.int64]
    flown: LineCost
    cell_path: LineCost


def _check_cells(cells: ArrayLike) -> NDArray[np.int64]:
    c = np.asarray(cells)
    if c.ndim != 2 or c.shape[1] != 3 or len(c) < 2:
        raise ValueError(f"cells must have shape (k, 3), k >= 2, of (x, y, z), not {c.shape}")
    if not np.issubdtype(c.dtype, np.integer):
        raise TypeError(f"cells must be integers (x, y, z), not {c.dtype}")
    step = np.abs(np.diff(c, axis=0)).max(axis=1)
    if (step != 1).any():
        i = int(np.flatnonzero(step != 1)[0])
        raise ValueError(f"cells {i} and {i + 1} are not 26-neighbours: {c[i].tolist()} -> {c[i + 1].tolist()}")
    return c.astype(np.int64)


def _suffix_costs(table: _Table) -> NDArray[np.float64]:
    """Backward Viterbi over the cell path: B (k, U), the best cost of cells i+1.. given cell i's tower."""
    k = table.unit.shape[0]
    back = np.zeros_like(table.unit)
    for i in range(k - 2, -1, -1):
        g = table.unit[i + 1] + back[i + 1]
        back[i] = np.minimum(g, float((table.switch[i + 1] + g).min()))
    return back


def _leg_forward(
    towers: CubeTowers,
    safeness_flat: NDArray[np.float64],
    objective: Objective,
    cubes: NDArray[np.int64],
    lengths: NDArray[np.float64],
    carried: float,
    tail: float,
    state: tuple[NDArray[np.int64], NDArray[np.float64]] | None,
) -> tuple[NDArray[np.int64], NDArray[np.float64], float]:
    """Forward Viterbi over a leg's cubes of positive length, continuing ``state``.

    ``carried`` is added to the first cube (the previous leg's length in it), ``tail`` to the last
    (the cell path's length there after its centre). Returns the table's towers, F (L, U) and the
    leg's own length in its last cube.
    """
    pos = np.flatnonzero(lengths > 0)
    leg_len = lengths[pos].copy()
    leg_len[0] += carried
    leg_len[-1] += tail
    table = _table(towers, safeness_flat, _flat(cubes[pos], towers.shape3d), leg_len, objective)
    f, _, _ = _forward(table, state)
    return table.ids, f, float(lengths[pos[-1]])


def smooth_path(
    cells: ArrayLike,
    towers: CubeTowers,
    safeness: NDArray[np.float64],
    free: NDArray[np.bool_],
    objective: Objective = PAPER,
    *,
    smoothing_tolerance: float = 0.01,
) -> SmoothedLine:
    """Replace a cell path by fewer straight legs between its cell centres ([model §9][model-flight]).

    Parameters
    ----------
    cells
        int64 (k, 3), k >= 2: ``(x, y, z)`` of the cell path, start first; consecutive cells are
        26-neighbours.
    towers
        the towers each cube sees ([`CubeTowers`][bvlos.plan.cubetowers.CubeTowers]).
    safeness
        float64 (h, m, n): P_GS of every cube.
    free
        bool (h, m, n): cubes a leg may touch (the caller's mask with minimum altitude,
        clearances and no-fly); a leg must also see a tower in every cube it touches.
    objective
        weights of the score (the same as the search's).
    smoothing_tolerance
        how much worse (relative) the flown line's score may be than the cell path's.

    Returns
    -------
    SmoothedLine
        waypoints, the cells they come from and both lines' scores; the flown score is at most
        ``(1 + smoothing_tolerance)`` times the cell path's and the waypoints are never more than
        the cell path's turning points.

    Notes
    -----
    A leg the cell path itself flies (from a waypoint along the path's straight run to its next
    turning point) is kept without the validity test: it is the search's own move. Every other
    leg touches only free, covered cubes. Greedy: for each waypoint, candidates from
    [`MAX_LEG_CELLS`][bvlos.plan.smoothing.MAX_LEG_CELLS] cells along the path ahead (the goal when nearer)
    backwards; each is a supercover (O(leg)) and, when valid, a Viterbi over the leg (O(leg·U)). The cap keeps a long
    route's smoothing linear in its length (without it each waypoint tries every later cell: a 38 km route of 10 m
    cells would take minutes) and a leg at most that many cells of the path long. On a route longer than the cap, a
    leg replaces at most [`LONG_ROUTE_LEG_CELLS`][bvlos.plan.smoothing.LONG_ROUTE_LEG_CELLS] (64) cells, and the
    candidates beyond 16 cells ahead are taken every 8 cells, then the 7 cells skipped before the first accepted one
    (farthest first): at most 29 legs scored per waypoint instead of 256.
    """
    c = _check_cells(cells)
    if not smoothing_tolerance >= 0:
        raise ValueError(f"smoothing_tolerance must be >= 0, not {smoothing_tolerance}")
    safeness_flat = _check_inputs(towers, safeness)
    allowed = flyable(free, towers)
    k = len(c)
    centres = cell_centres(c)
    turns = turning_points(c)
    base = line_cost(centres[turns], towers, safeness, objective)
    budget = (1.0 + smoothing_tolerance) * base.weighted_cost
    limit = budget - _MARGIN * abs(base.weighted_cost)

    # the cell path's cubes of positive length are its cells, cell i flown (s_{i-1} + s_i) / 2
    step = np.sqrt((np.diff(c, axis=0) ** 2).sum(axis=1))
    half_after = np.concatenate([step / 2, [0.0]])  # length in cell i after its centre
    path_len = half_after + np.concatenate([[0.0], step / 2])
    path_table = _table(towers, safeness_flat, _flat(c, towers.shape3d), path_len, objective)
    suffix = _suffix_costs(path_table)
    next_turn = turns[np.searchsorted(turns, np.arange(k), side="right").clip(max=turns.size - 1)]

    chosen = [0]
    state: tuple[NDArray[np.int64], NDArray[np.float64]] | None = None
    carried = 0.0  # length already flown in the current waypoint's cube by the leg into it
    i, n_checked = 0, 0

    def scored(i: int, j: int) -> tuple[int, NDArray[np.int64], NDArray[np.float64], float] | None:
        """The leg i -> j with its forward table when it is valid and keeps the line within the budget."""
        nonlocal n_checked
        if _surely_invalid(centres[i], centres[j], allowed):
            return None
        cubes, lengths, _ = _supercover(centres[i], centres[j])
        if not _cubes_valid(cubes, allowed):
            return None
        n_checked += 1
        leg = _leg_forward(towers, safeness_flat, objective, cubes, lengths, carried, half_after[j], state)
        end = np.searchsorted(path_table.ids, leg[0]).clip(max=path_table.ids.size - 1)
        end_ok = path_table.ids[end] == leg[0]
        total = float((leg[1][-1, end_ok] + suffix[j, end[end_ok]]).min()) if end_ok.any() else np.inf
        return (j, *leg) if total <= limit else None

    long_route = k > MAX_LEG_CELLS
    reach = LONG_ROUTE_LEG_CELLS if long_route else MAX_LEG_CELLS
    while i < k - 1:
        j_min = int(next_turn[i])
        accepted = None
        for j in _candidates(i, j_min, min(k - 1, i + reach), long_route):
            accepted = scored(i, j)
            if accepted is not None:
                if long_route and j > max(j_min, i + _NEAR):  # a strided candidate: the farthest of those it skipped
                    for j2 in range(min(j + _STRIDE - 1, k - 1, i + reach), j, -1):
                        farther = scored(i, j2)
                        if farther is not None:
                            accepted = farther
                            break
                break
        if accepted is None:  # follow the cell path's straight run: the line does not change
            j = j_min
            cubes, lengths, _ = _supercover(centres[i], centres[j])
            accepted = (j, *_leg_forward(towers, safeness_flat, objective, cubes, lengths, carried, 0.0, state))
        j, ids, f, last = accepted
        # the state before the new waypoint's cube: every positive cube of the leg but the last
        # (a leg between two cell centres has at least two)
        state = (ids, f[-2].copy())
        carried = float(last)
        chosen.append(j)
        i = j
    cell_index = np.asarray(chosen, dtype=np.int64)
    waypoints = centres[cell_index]
    flown = line_cost(waypoints, towers, safeness, objective)
    if not flown.weighted_cost <= budget:  # cannot happen beyond rounding; keep the promise anyway
        log.warning(
            "smoothing: flown score %.17g above budget %.17g; keeping the cell path", flown.weighted_cost, budget
        )
        cell_index, waypoints, flown = turns, centres[turns], base
    log.debug(
        "smoothing: %d cells, %d turning points -> %d waypoints (%d legs scored); score %.6g -> %.6g",
        k,
        turns.size,
        cell_index.size,
        n_checked,
        base.weighted_cost,
        flown.weighted_cost,
    )
    return SmoothedLine(waypoints=waypoints, cell_index=cell_index, flown=flown, cell_path=base)
