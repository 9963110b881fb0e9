"""Dijkstra on the decoupled dependability graph without storing its edges ([model §5-6][model], §9).

The explicit graph of [`bvlos.plan.graph`][bvlos.plan.graph] stores about 26 edges per (cube, tower) pair; at
city scale (1000 × 1000 × 12 cubes) that is gigabytes. [`solve_implicit`][bvlos.plan.search.solve_implicit] runs
Dijkstra on the same graph, generating each vertex's edges when it is settled from the per-cube tower lists of
[`CubeTowers`][bvlos.plan.cubetowers.CubeTowers], so that memory is O(pairs): the pair tables, their two
weights, and per vertex a distance and a predecessor (the heap holds only the search's frontier).

Vertices and edges are those of [`bvlos.plan.graph`][bvlos.plan.graph]: a cell vertex ``v_c`` for every cube that
sees a tower, a pair vertex ``v_c^t`` for every pair; up-edges ``v_c -> v_c^t`` of weight
``k_HSR·(-ln P_HSR)``, down-edges ``v_c^t -> v_c`` of weight 0, moves ``v_c^t -> v_c'^t`` between
26-neighbours that both see ``t``, of weight ``k_GS·(-ln P_GS(c')) + k_LR·(-ln L(c',t))`` plus the
flight costs of [`FlightRules`][bvlos.plan.moves.FlightRules]. Edges of probability 0 do not exist.

Tie-break
---------
Both [`solve_implicit`][bvlos.plan.search.solve_implicit] and [`solve_explicit`][bvlos.plan.search.solve_explicit] (the
same Dijkstra over the CSR graph) pop the heap in the order of the key (distance, vertex id) and replace a predecessor
only on a strict improvement; their edge weights come from the same scalar functions
([`bvlos.plan.graph.up_weight`][bvlos.plan.graph.up_weight], [`move_weight`][bvlos.plan.graph.move_weight]) and are
summed in one order. The vertex ids of the order are those of the implicit search, in **column order**
([`bvlos.plan.columns`][bvlos.plan.columns]: cell vertices by column cube ``(y·n + x)·h + z - 1``, then pair vertices
by column cube and tower); [`solve_explicit`][bvlos.plan.search.solve_explicit] renumbers its CSR graph so
([`column_vertex_order`][bvlos.plan.search.column_vertex_order]). So both return the same routes, not only the same
costs: the predecessor of a vertex is the first settled vertex that reaches it at its final distance. Routes
are reported in the explicit numbering of [`bvlos.plan.graph`][bvlos.plan.graph] (``Route.vertices``).

One goal: by default a bidirectional search ([`bvlos.plan.bidirectional`][bvlos.plan.bidirectional]), with the same
tie-break on both graphs; several goals sharing a start: one one-way search until all are settled.

Distances are kept as the zero-started labels of [`bvlos.plan.labels`][bvlos.plan.labels] by the implicit kernels (the
explicit reference keeps float64 distances filled with ``inf``), so a search that reaches a small part of the
box faults in only the pages it writes.

Cost (``pipeline/bench_city.py --modes stages``, 1000 × 1000 × 12 cubes, 3,992 towers): paper preset
(11.4 M pairs), a 2 km mission settles 1.0 M vertices both ways, the box diagonal 12.3 M of 17.4 M;
physical model (45.4 M pairs), 1.5 M and 37.7 M of 56.7 M. The kernels are memory-bound (the loads of
the neighbour cubes' tower lists and labels), hence the column order.

The kernels take typed records ([`bvlos.plan.kernels`][bvlos.plan.kernels]): the graph's tables, a
[`SearchBuffers`][bvlos.plan.kernels.SearchBuffers] and the [`OneWayState`][bvlos.plan.kernels.OneWayState] they resume
from; the implicit one writes out its loop.
"""

from __future__ import annotations

import logging
import math
from collections.abc import Callable
from dataclasses import dataclass, field, replace
from typing import Literal

import numba
import numpy as np
from numpy.typing import ArrayLike, NDArray

from bvlos.config.parameters import Objective
from bvlos.errors import InputError, NoRouteError
from bvlos.plan import buffers
from bvlos.plan.bidirectional import bidirectional_csr, bidirectional_implicit
from bvlos.plan.bound import Bound, cell_bounds, column_bound, tower_bound
from bvlos.plan.carry import SearchCarry, carried_buffers, keep
from bvlos.plan.columns import canonical_of, column_of
from bvlos.plan.cubetowers import CubeTowers
from bvlos.plan.farbuckets import (
    FarBuckets,
    far_buckets,
    far_entries,
    far_ids,
    grown_buckets,
    push_far,
    ready_to_pop,
    short_of_blocks,
)
from bvlos.plan.graph import DependabilityGraph, move_weight, up_weight
from bvlos.plan.heap import pop, push
from bvlos.plan.kernels import CsrTables, ImplicitTables, OneWayState, SearchBuffers, TwoWayState, relax
from bvlos.plan.labels import INF_BITS, distance, distances, label
from bvlos.plan.moves import (
    FlightRules,
    MoveTable,
    allowed_moves,
    flight_costs,
    move_table,
    terrain_flight_cost_jit,
)
from bvlos.plan.route import Route, route_from_vertices
from bvlos.threads import PARALLEL_KERNELS

log = logging.getLogger(__name__)

_PAPER_OBJECTIVE = Objective()  # every factor weighted 1
_RANK_BLOCK = 256  # cubes per block of the covered-cube rank table
_HEAP_CAPACITY = 1 << 16  # initial heap entries; the heap doubles when a kernel runs out


@dataclass(frozen=True)
class ImplicitGraph:
    """The decoupled dependability graph as per-pair tables, its edges generated on demand.

    Build it with [`build_implicit_graph`][bvlos.plan.search.build_implicit_graph]; one instance serves every mission of
    a box. The search reads its tables in column order ([`bvlos.plan.columns`][bvlos.plan.columns]), ``col_*``.

    Attributes
    ----------
    towers
        the pairs grouped by cube (pairs only on free cubes), canonical order.
    safeness
        float64 (h·m·n,): P_GS of every cube, flat (canonical).
    col_indptr
        int32 (int64 from 2³¹ pairs) (h·m·n + 1,): the pairs of column cube ``q`` are
        ``col_indptr[q]:col_indptr[q+1]``.
    col_tower
        int32 or int64 (P,): tower of each column pair, increasing within a cube.
    col_pair_cube
        int32 or int64 (P,): column cube of each column pair.
    col_w_up
        float64 (P,): weight of the up-edge into each column pair, inf when P_HSR = 0.
    col_w_move
        float64 (P,): weight of a move into each column pair without flight costs, inf when its
        probability is 0.
    col_free
        bool (h·m·n,): the free cubes, column order.
    moves
        the moves in column order with the flight rules in effect (corner cutting, flight costs).
    col_moves
        uint32 (h·m·n,): per column cube, the moves its pairs may take (in the box, into a cube with pairs, the
        corner rule: [`allowed_moves`][bvlos.plan.moves.allowed_moves]).
    n_cells
        C, the number of covered cubes (cell vertices).
    max_cube_pairs
        the most towers one cube sees.
    rank_block
        int64 (ceil(h·m·n / 256) + 1,): covered cubes before each block of 256 flat indices.
    """

    towers: CubeTowers
    safeness: NDArray[np.float64] = field(repr=False)
    col_indptr: NDArray[np.integer] = field(repr=False)
    col_tower: NDArray[np.integer] = field(repr=False)
    col_pair_cube: NDArray[np.integer] = field(repr=False)
    col_w_up: NDArray[np.float64] = field(repr=False)
    col_w_move: NDArray[np.float64] = field(repr=False)
    col_free: NDArray[np.bool_] = field(repr=False)
    moves: MoveTable = field(repr=False)
    col_moves: NDArray[np.uint32] = field(repr=False)
    n_cells: int
    max_cube_pairs: int
    rank_block: NDArray[np.int64] = field(repr=False)

    @property
    def shape3d(self) -> tuple[int, int, int]:
        return self.towers.shape3d

    @property
    def n_cubes(self) -> int:
        h, m, n = self.shape3d
        return h * m * n

    @property
    def n_pairs(self) -> int:
        return self.towers.n_pairs

    @property
    def tables(self) -> ImplicitTables:
        """The ``col_*`` tables as the compiled kernels take them."""
        h, m, n = self.shape3d
        return ImplicitTables(
            h, m, n, self.col_indptr, self.col_tower, self.col_pair_cube, self.col_w_up, self.col_w_move, self.col_free
        )

    @property
    def n_vertices(self) -> int:
        return self.n_cells + self.n_pairs

    def cell_vertex(self, flat: int) -> int | None:
        """Vertex id (explicit numbering) of cube ``flat``, or None when it sees no tower."""
        indptr = self.towers.indptr
        if indptr[flat] == indptr[flat + 1]:
            return None
        return int(self._cell_rank(np.array([flat]))[0])

    def _cell_rank(self, flat: NDArray[np.int64]) -> NDArray[np.int64]:
        """Rank of each flat index among the covered cubes (its cell vertex id)."""
        indptr = self.towers.indptr
        base = (flat // _RANK_BLOCK) * _RANK_BLOCK
        within = [np.count_nonzero(np.diff(indptr[b : f + 1])) for b, f in zip(base, flat, strict=True)]
        return self.rank_block[flat // _RANK_BLOCK] + np.asarray(within, dtype=np.int64)


def build_implicit_graph(
    towers: CubeTowers,
    safeness: NDArray[np.float64],
    free: NDArray[np.bool_],
    *,
    objective: Objective = _PAPER_OBJECTIVE,
    rules: FlightRules = FlightRules(),
    cell_size: float | None = None,
    ground: NDArray[np.float64] | None = None,
) -> ImplicitGraph:
    """Prepare the per-pair tables of the implicit search.

    Parameters
    ----------
    towers
        the (cube, tower) pairs with L(c, t) and P_HSR; every pair on a free cube.
    safeness
        float64, shape (h, m, n): P_GS of every cube.
    free
        bool, shape (h, m, n): the free cubes.
    objective
        weights (k_GS, k_LR, k_HSR), each finite and ≥ 0.
    rules
        corner cutting and flight costs ([model §9][model-flight]).
    cell_size
        ℓ in metres; needed when ``rules`` has flight costs.
    ground
        float64 (m, n): each column's ground in metres over terrain, None over flat ground: flight costs then take
        each move's physical climb ([`bvlos.plan.moves.terrain_flight_cost`][bvlos.plan.moves.terrain_flight_cost]).

    Notes
    -----
    Memory: about 13·(h·m·n) bytes of references and move masks plus 20–24 bytes per pair (two float64 weights, the
    cube of each pair), on top of ``towers``. Time: one ``log`` per pair.
    """
    h, m, n = towers.shape3d
    safeness = np.asarray(safeness)
    if safeness.shape != (h, m, n):
        raise ValueError(f"safeness must have the box's shape {(h, m, n)}, not {safeness.shape}")
    if np.shape(free) != (h, m, n) or np.asarray(free).dtype != np.bool_:
        raise ValueError(f"free must be a bool array of shape {(h, m, n)}, not {np.shape(free)}")
    for name in ("ground_safeness", "link_reliability", "handover"):
        k = getattr(objective, name)
        if not (math.isfinite(k) and k >= 0):
            raise ValueError(f"Objective.{name} must be finite and >= 0 for Dijkstra, not {k!r}")
    n_cubes = h * m * n
    free_flat = np.ascontiguousarray(free).reshape(-1)
    safe_flat = np.ascontiguousarray(safeness, dtype=np.float64).reshape(-1)
    on_blocked, max_cube_pairs, rank_block = _cube_counts(np.ascontiguousarray(towers.indptr), free_flat, _RANK_BLOCK)
    if on_blocked:
        raise ValueError("every (cube, tower) pair must lie on a free cube; drop the pairs of blocked cubes")
    itype = np.int32 if n_cubes < 2**31 - 1 else np.int64
    n_pairs = towers.n_pairs
    ptype = np.int32 if n_pairs < 2**31 - 1 else np.int64  # half the bytes the search loads per neighbour
    col_indptr: NDArray[np.integer] = np.empty(n_cubes + 1, dtype=ptype)
    col_tower = np.empty(n_pairs, dtype=towers.tower.dtype)
    col_pair_cube: NDArray[np.integer] = np.empty(n_pairs, dtype=itype)
    col_w_up, col_w_move = np.empty(n_pairs), np.empty(n_pairs)
    col_free = np.empty(n_cubes, dtype=np.bool_)
    o = objective
    with PARALLEL_KERNELS:
        _column_tables(
            h, m, n, towers.indptr, np.ascontiguousarray(towers.tower), np.ascontiguousarray(towers.link, dtype=float),
            np.ascontiguousarray(towers.handover_success, dtype=float), safe_flat, free_flat, float(o.ground_safeness),
            float(o.link_reliability), float(o.handover), col_indptr, col_tower, col_pair_cube, col_w_up, col_w_move,
            col_free,
        )  # fmt: skip
    flight = flight_costs(rules, cell_size)
    moves = move_table(
        (h, m, n), corner_cutting=rules.corner_cutting, flight=flight, rules=rules, cell_size=cell_size or 0.0,
        ground=ground,
    )  # fmt: skip
    with PARALLEL_KERNELS:
        col_moves = allowed_moves(h, m, n, col_indptr, col_free, moves)
    graph = ImplicitGraph(
        towers=towers,
        safeness=safe_flat,
        col_indptr=col_indptr,
        col_tower=col_tower,
        col_pair_cube=col_pair_cube,
        col_w_up=col_w_up,
        col_w_move=col_w_move,
        col_free=col_free,
        moves=moves,
        col_moves=col_moves,
        n_cells=int(rank_block[-1]),
        max_cube_pairs=int(max_cube_pairs),
        rank_block=rank_block,
    )
    log.info(
        "implicit dependability graph: %s cell vertices, %s pair vertices", f"{graph.n_cells:,}", f"{graph.n_pairs:,}"
    )
    return graph


@numba.njit(cache=True)
def _cube_counts(indptr, free, block):
    """From the canonical pair offsets ``indptr`` (h·m·n + 1,) and the free cubes: whether a pair lies on a blocked
    cube, the most pairs of one cube, and the covered cubes before each block of ``block`` flat indices, int64
    (ceil(h·m·n / block) + 1,) (`ImplicitGraph.rank_block`). One pass, no temporaries of the box's size."""
    n_cubes = indptr.size - 1
    n_blocks = -(-n_cubes // block)
    rank = np.zeros(n_blocks + 1, dtype=np.int64)
    on_blocked = False
    most = 0
    for b in range(n_blocks):
        covered = 0
        for c in range(b * block, min((b + 1) * block, n_cubes)):
            k = indptr[c + 1] - indptr[c]
            if k > 0:
                covered += 1
                if not free[c]:
                    on_blocked = True
                if k > most:
                    most = k
        rank[b + 1] = rank[b] + covered
    return on_blocked, most, rank


@numba.njit(cache=True, parallel=True)
def _column_tables(h, m, n, indptr, tower, link, p_hsr, safe, free, k_gs, k_lr, k_hsr, col_indptr, col_tower,
                   col_pair_cube, col_w_up, col_w_move, col_free):  # fmt: skip
    """Fill the column-order tables ([`bvlos.plan.columns`][bvlos.plan.columns]) from the canonical pairs, with the
    weights of [`bvlos.plan.graph.pair_weights`][bvlos.plan.graph.pair_weights] (the same scalar functions).

    Rows ``y`` in parallel: a row's column cubes ``[y·n·h, (y+1)·n·h)`` and their pairs are a block of
    their own, and within it the canonical rows ``(z, y, ·)`` are read in order.
    """
    nh = n * h
    col_indptr[0] = 0
    for y in numba.prange(m):  # pairs per column cube
        for z in range(h):
            for x in range(n):
                c = (z * m + y) * n + x
                col_indptr[y * nh + x * h + z + 1] = indptr[c + 1] - indptr[c]
    for q in range(h * m * n):
        col_indptr[q + 1] += col_indptr[q]
    for y in numba.prange(m):
        for z in range(h):
            for x in range(n):
                c = (z * m + y) * n + x
                q = y * nh + x * h + z
                col_free[q] = free[c]
                s = safe[c]
                k = col_indptr[q]
                for j in range(indptr[c], indptr[c + 1]):
                    col_tower[k] = tower[j]
                    col_pair_cube[k] = q
                    col_w_up[k] = up_weight(p_hsr[j], k_hsr)
                    col_w_move[k] = move_weight(s, link[j], k_gs, k_lr)
                    k += 1


@numba.njit(cache=True)
def is_goal(goals, u):
    """Binary search of ``u`` in the sorted ``goals``."""
    lo, hi = 0, goals.size
    while lo < hi:
        mid = (lo + hi) >> 1
        if goals[mid] < u:
            lo = mid + 1
        else:
            hi = mid
    return lo < goals.size and goals[lo] == u


# --------------------------------------------------------------------------- the two searches
#
# A lazy heap: a vertex is pushed on every strict improvement of its distance, so each (d, v)
# key is unique and the heap pops in (d, v) order; an entry whose d exceeds dist[v] is stale.
# Early stop only once every goal is settled, so on return a goal is reached iff its distance
# is finite. The kernels never reallocate the heap (an array reassigned in the loop halves
# their speed): they return when fewer than ``max_degree`` slots are left, and the driver
# (`_run`) grows the heap and calls them again to resume.


@numba.njit(cache=True, nogil=True)
def _dijkstra_csr(csr, n_cells, goals, buf, state, max_degree):
    """Dijkstra over the CSR graph ``csr`` ([`CsrTables`][bvlos.plan.kernels.CsrTables], cell vertices first)
    until every (sorted, unique) cell vertex in ``goals`` is settled.

    ``buf``: [`SearchBuffers`][bvlos.plan.kernels.SearchBuffers] of float distances; ``state``: the
    [`OneWayState`][bvlos.plan.kernels.OneWayState] to resume from. Returns the state; the search is over when
    its size or remaining is 0.
    """
    size, remaining, settled = state
    while size > 0:
        if size + max_degree > buf.hkey.size:
            break
        du, u = pop(buf.hkey, buf.hid, size)
        size -= 1
        if du > buf.dist[u]:
            continue
        settled += 1
        if u < n_cells and is_goal(goals, u):
            remaining -= 1
            if remaining == 0:
                break
        for e in range(csr.indptr[u], csr.indptr[u + 1]):
            size = relax(buf, size, u, csr.indices[e], du + csr.data[e])
    return OneWayState(size, remaining, settled)


@numba.njit(cache=True, nogil=True)
def _dijkstra_implicit(tables, moves, allowed, bound, goals, buf, far, state, max_degree):  # noqa: C901 (its loop written out)
    """Dijkstra on the implicit graph in column order ([`bvlos.plan.columns`][bvlos.plan.columns]): ``tables``, its
    [`ImplicitTables`][bvlos.plan.kernels.ImplicitTables]; ``moves``, its [`MoveTable`][bvlos.plan.moves.MoveTable];
    ``allowed``, the moves of each cube's pairs ([`allowed_moves`][bvlos.plan.moves.allowed_moves]: the box, the
    cubes with pairs and the corner rule in one bit per move, so the loop tests none of them).
    Vertex ids: column cube ``q`` for cell vertices, h·m·n + k for column pair k (ties by id: the column
    order).

    ``bound``: float64 (m·n,), the consistent lower bound of [`bvlos.plan.bound`][bvlos.plan.bound] per ground column,
    or empty. Given, the search is A*: the heap is keyed by distance + bound (ties by id), the labels hold the
    distances, a popped entry whose key exceeds the vertex's current distance + bound is stale, and a vertex whose
    distance improves after it was settled is expanded again; vertices of a column whose bound is inf are never
    pushed.

    ``buf`` holds distance labels ([`bvlos.plan.labels`][bvlos.plan.labels]) and the near heap, ``far`` the queue's
    far buckets ([`bvlos.plan.farbuckets`][bvlos.plan.farbuckets]): the pop order is (key, id) all the same. Returns
    the state as `_dijkstra_csr`, its ``size`` the near heap's: the search is over when it is 0 and ``far`` is empty,
    or no goal remains; else the near heap or the pool ran out of room (grow them and resume). The loop is written out
    (heap pop, tower lookup, move rules, relaxation), as [`bvlos.plan.kernels`][bvlos.plan.kernels] explains.
    """
    h, m, n, indptr, tower, pair_cube, w_up, w_move = tables[:8]
    offsets, delta, flight, has_flight = moves[0], moves[1], moves[4], moves[6]
    ground, terrain, cell, per_km, per_100m = moves[7:]
    lab, pred, hkey, hid = buf
    size, remaining, settled = state
    n_cubes = h * m * n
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
            if du > gu + hu:  # stale: the key of an older, longer distance
                continue
            du = gu
        elif label(du) < lab[u]:  # stale: du > dist(u)
            continue
        settled += 1
        if u < n_cubes:  # cell vertex: up-edges to its pairs
            if is_goal(goals, u):
                remaining -= 1
                if remaining == 0:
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
        d = du + 0.0  # the down-edge
        ld = label(d)
        if ld > lab[f]:
            hf = hcell[f] if astar else 0.0
            lab[f] = ld
            pred[f] = u
            if (d + hf - f_base) * f_scale < f_near:
                push(hkey, hid, size, d + hf, f)
                size += 1
            else:
                push_far(far, d + hf, f)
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
                lab[v] = ld
                pred[v] = u
                if (d + hv - f_base) * f_scale < f_near:
                    push(hkey, hid, size, d + hv, v)
                    size += 1
                else:
                    push_far(far, d + hv, v)
    return OneWayState(size, remaining, settled)


@numba.njit(cache=True)
def _trace(pred, start, goal):
    """Vertex path start .. goal from the predecessors."""
    k = 1
    v = goal
    while v != start:
        v = pred[v]
        k += 1
    out = np.empty(k, dtype=np.int64)
    v = goal
    for i in range(k - 1, -1, -1):
        out[i] = v
        v = pred[v]
    return out


@numba.njit(cache=True)
def _trace_to_set(pred, roots, v):
    """Vertex path ``v`` .. a root along the backward side's predecessors (``roots`` sorted: the backward search's
    sources, whose own predecessors are not set)."""
    k = 1
    u = v
    while not is_goal(roots, u):
        u = pred[u]
        k += 1
    out = np.empty(k, dtype=np.int64)
    u = v
    for i in range(k):
        out[i] = u
        if i < k - 1:
            u = pred[u]
    return out


# --------------------------------------------------------------------------- public API


def check_mission(n_cubes: int, start_flat: int, goal_flats: ArrayLike) -> NDArray[np.int64]:
    """The goals as int64 (k,); misuse raises TypeError/ValueError, start == goal InputError."""
    if not isinstance(start_flat, int | np.integer) or isinstance(start_flat, bool):
        raise TypeError(f"start_flat must be an integer flat index, not {start_flat!r}")
    goals = np.atleast_1d(np.asarray(goal_flats))
    if goals.ndim != 1 or not np.issubdtype(goals.dtype, np.integer):
        raise TypeError(f"goal_flats must be a 1-D array of integer flat indices, not {goals.dtype} {goals.shape}")
    for name, value in [("start_flat", np.asarray([start_flat])), ("goal_flats", goals)]:
        bad = (value < 0) | (value >= n_cubes)
        if bad.any():
            raise ValueError(f"{name} {value[bad].tolist()} outside the box's flat indices 0..{n_cubes - 1}")
    if (goals == start_flat).any():
        raise InputError("start and goal are the same cell; a route needs two different cells")
    return goals.astype(np.int64)


def search_buffers(n_vertices: int, root: int, max_degree: int, populate: bool, labels: bool) -> SearchBuffers:
    """The arrays of one search from ``root``: distances as float64 (``inf``: unreached), or with
    ``labels`` as the zero-started labels of [`bvlos.plan.labels`][bvlos.plan.labels]; int32 ids while they fit."""
    itype = np.int32 if n_vertices < 2**31 - 1 else np.int64
    if labels:
        dist = buffers.zeros(n_vertices, np.int64, populate=populate)
        pred: NDArray[np.integer] = buffers.zeros(n_vertices, itype, populate=populate)
        dist[root] = INF_BITS  # the label of distance 0
    else:
        dist = buffers.full(n_vertices, np.inf, populate=populate)
        pred = buffers.full(n_vertices, -1, dtype=itype, populate=populate)
        dist[root] = 0.0
    hkey = np.empty(max(_HEAP_CAPACITY, max_degree + 1))
    hid: NDArray[np.integer] = np.empty(hkey.size, dtype=itype)
    hkey[0], hid[0] = 0.0, root
    return SearchBuffers(dist, pred, hkey, hid)


def _rooted_at(buf: SearchBuffers, roots: NDArray[np.int64]) -> SearchBuffers:
    """``buf`` (labels, from `search_buffers`) with every vertex of ``roots`` (sorted, unique) a source at distance 0:
    their labels set and the heap holding them (ascending ids with equal keys are a valid heap)."""
    k = roots.size
    buf.dist[roots] = INF_BITS
    buf.hkey[:k] = 0.0
    buf.hid[:k] = roots
    return buf


def grown(buf: SearchBuffers) -> SearchBuffers:
    """``buf`` with its heap doubled (the entries kept)."""
    return buf._replace(
        hkey=np.concatenate([buf.hkey, np.empty_like(buf.hkey)]), hid=np.concatenate([buf.hid, np.empty_like(buf.hid)])
    )


def _run(
    kernel: Callable[..., OneWayState],
    graph_args: tuple[object, ...],
    n_vertices: int,
    start: int,
    goals: NDArray[np.int64],
    max_degree: int,
    populate: bool = False,
    labels: bool = False,
) -> tuple[NDArray, NDArray[np.integer], int]:
    """Drive a one-way Dijkstra kernel from ``start`` (``graph_args``: its leading arguments, the graph's
    records): (dist or labels, pred, settled vertices)."""
    buf = search_buffers(n_vertices, start, max_degree, populate, labels)
    state = OneWayState(size=1, remaining=goals.size, settled=0)
    while True:
        state = kernel(*graph_args, goals, buf, state, max_degree)
        if state.size == 0 or state.remaining == 0:
            return buf.dist, buf.pred, state.settled
        log.debug("heap grown to %d entries", 2 * buf.hkey.size)
        buf = grown(buf)  # the heap is full: double it and resume


def _run_both_ways(
    kernel: Callable[..., tuple[int, TwoWayState]],
    graph_args: tuple[object, ...],
    n_vertices: int,
    start: int,
    goal: int,
    max_degree: int,
    populate: bool = False,
    labels: bool = False,
) -> tuple[NDArray[np.int64] | None, float, int]:
    """Drive a bidirectional kernel ([`bvlos.plan.bidirectional`][bvlos.plan.bidirectional]) from ``start`` to ``goal``
    (``graph_args`` as `_run`): (vertex path or None when there is none, its weighted cost, settled
    vertices)."""
    sides = [search_buffers(n_vertices, root, max_degree, populate, labels) for root in (start, goal)]
    state = TwoWayState.start()
    while True:
        code, state = kernel(*graph_args, sides[0], sides[1], state, max_degree)
        if code == 0:
            break
        log.debug("%s heap grown to %d entries", "forward" if code == 1 else "backward", 2 * sides[code - 1].hkey.size)
        sides[code - 1] = grown(sides[code - 1])  # that heap is full: double it and resume
    settled = state.settled_f + state.settled_b
    if not np.isfinite(state.mu):
        return None, float("inf"), settled
    head = _trace(sides[0].pred, start, state.meet_a)
    tail = _trace(sides[1].pred, goal, state.meet_b)[::-1]  # meet_b .. goal along the backward predecessors
    return np.concatenate([head, tail]), float(state.mu), settled


def _both_ways(bidirectional: bool | None, targets: NDArray[np.int64]) -> bool:
    """Whether to search from both ends: asked for, or by default with one reachable goal vertex."""
    if bidirectional and targets.size > 1:
        raise ValueError(f"a bidirectional search has one goal, not {targets.size}; pass bidirectional=False")
    return targets.size == 1 and bidirectional is not False


def _collect_path(
    goal_vertices: list[int | None],
    goals: NDArray[np.int64],
    path: NDArray[np.int64] | None,
    cost: float,
    unreachable: str,
) -> list[tuple[NDArray[np.int64], float] | None]:
    """`_collect` for the one goal vertex of a bidirectional search (``path`` None: no route)."""
    found = [None if g is None or path is None else (path, cost) for g in goal_vertices]
    missing = [int(f) for f, r in zip(goals, found, strict=True) if r is None]
    if missing and unreachable == "raise":
        raise NoRouteError(
            f"no path of free cells with tower coverage joins the start cell to goal cell(s) {missing} (flat indices)"
        )
    return found


def _collect(
    goal_vertices: list[int | None],
    goals: NDArray[np.int64],
    start: int,
    dist_of: Callable[[int], float],
    pred: NDArray[np.integer],
    unreachable: str,
) -> list[tuple[NDArray[np.int64], float] | None]:
    """Per goal, (vertex path, weighted cost), or None when not reached; raise for "raise".
    ``dist_of``: a vertex's distance, ``inf`` when unreached."""
    out: list[tuple[NDArray[np.int64], float] | None] = []
    missing = []
    for flat, g in zip(goals.tolist(), goal_vertices, strict=True):
        d = np.inf if g is None else dist_of(g)
        if not np.isfinite(d):
            missing.append(flat)
            out.append(None)
        else:
            out.append((_trace(pred, start, g), d))
    if missing and unreachable == "raise":
        raise NoRouteError(
            f"no path of free cells with tower coverage joins the start cell to goal cell(s) {missing} (flat indices)"
        )
    return out


def start_goal_vertices(
    vertex_of: Callable[[int], int | None], start_flat: int, goals: NDArray[np.int64], unreachable: str
) -> tuple[int, list[int | None]]:
    """Vertex ids of the start and the goals (None: the goal sees no tower)."""
    if unreachable not in ("raise", "none"):
        raise ValueError(f'unreachable must be "raise" or "none", not {unreachable!r}')
    s = vertex_of(int(start_flat))
    if s is None:
        raise NoRouteError("no tower is visible from the start cell")
    g = [vertex_of(int(f)) for f in goals]
    if unreachable == "raise" and any(v is None for v in g):
        bad = [int(f) for f, v in zip(goals, g, strict=True) if v is None]
        raise NoRouteError(f"no tower is visible from the goal cell(s) {bad} (flat indices)")
    return s, g


def solve_explicit(
    graph: DependabilityGraph,
    start_flat: int,
    goal_flats: ArrayLike,
    *,
    unreachable: Literal["raise", "none"] = "raise",
    bidirectional: bool | None = None,
) -> list[Route | None]:
    """Routes of maximum dependability from one start cell to each goal cell, on the explicit CSR graph.

    The same Dijkstra and tie-break as [`solve_implicit`][bvlos.plan.search.solve_implicit] (module docstring), so both
    return equal routes.

    Parameters
    ----------
    graph
        the explicit graph of [`bvlos.plan.graph.build_graph`][bvlos.plan.graph.build_graph].
    start_flat
        flat cube index ``(z-1)·m·n + y·n + x`` of the start.
    goal_flats
        int (k,) (or one int): flat cube indices of the goals; one search serves them all.
    unreachable
        "raise": a goal without a route raises [`NoRouteError`][bvlos.errors.NoRouteError]; "none": its entry is None.
    bidirectional
        search from both ends at once ([`bvlos.plan.bidirectional`][bvlos.plan.bidirectional]; one goal only): about
        half the vertices settled on a long mission. None (default): when there is one goal; False: the
        one-way search, which serves any number of goals. Either gives the optimal cost; the
        route among equal-cost ones may differ between the two, never between the explicit and
        the implicit graph.

    Returns
    -------
    list of Route (or None), one per goal, in order.

    Raises
    ------
    InputError
        a goal is the start cell.
    NoRouteError
        the start sees no tower; with "raise", a goal sees no tower or has no path.
    ValueError
        ``bidirectional=True`` with more than one goal.
    """
    h, m, n = graph.shape3d
    goals = check_mission(h * m * n, start_flat, goal_flats)
    s_old, goal_old = start_goal_vertices(graph.cell_vertex, start_flat, goals, unreachable)
    # search in the column order of the implicit search (the tie-break), then map the paths back
    order = column_vertex_order(graph)
    new_id = np.empty_like(order)
    new_id[order] = np.arange(order.size)
    mat = graph.matrix[order][:, order].tocsr()
    s = int(new_id[s_old])
    goal_vertices = [None if g is None else int(new_id[g]) for g in goal_old]
    targets = np.unique(np.array([g for g in goal_vertices if g is not None], dtype=np.int64))
    n_cells = graph.n_cells
    if _both_ways(bidirectional, targets):
        rev = mat.T.tocsr()
        max_degree = int(max(np.diff(mat.indptr).max(initial=0), np.diff(rev.indptr).max(initial=0)))
        both = (CsrTables(mat.indptr, mat.indices, mat.data), CsrTables(rev.indptr, rev.indices, rev.data))
        path, cost, settled = _run_both_ways(bidirectional_csr, both, graph.n_vertices, s, int(targets[0]), max_degree)
        log.debug("explicit search (both ways) settled %s vertices", f"{settled:,}")
        found = _collect_path(goal_vertices, goals, path, cost, unreachable)
    else:
        max_degree = int(np.diff(mat.indptr).max(initial=0))
        args = (CsrTables(mat.indptr, mat.indices, mat.data), n_cells)
        dist, pred, settled = _run(_dijkstra_csr, args, graph.n_vertices, s, targets, max_degree)
        log.debug("explicit search settled %s vertices", f"{settled:,}")
        found = _collect(goal_vertices, goals, s, lambda g: float(dist[g]), pred, unreachable)
    return [None if r is None else route_from_vertices(graph, order[r[0]], weighted_cost=r[1]) for r in found]


def column_vertex_order(graph: DependabilityGraph) -> NDArray[np.int64]:
    """The explicit graph's vertex ids in the order of the implicit search's ids
    ([`bvlos.plan.columns`][bvlos.plan.columns]):
    cell vertices by column cube, then pair vertices by column cube and tower. int64 (V,): a permutation."""
    shape3d = graph.shape3d
    cell_order = np.argsort(column_of(graph.cells, shape3d), kind="stable")
    pair_q = column_of(graph.cells[graph.pair_cell_vertex], shape3d)
    pair_order = np.lexsort((graph.pair_tower, pair_q))
    return np.concatenate([cell_order, graph.n_cells + pair_order]).astype(np.int64)


def solve_implicit(
    graph: ImplicitGraph,
    start_flat: int,
    goal_flats: ArrayLike,
    *,
    unreachable: Literal["raise", "none"] = "raise",
    bidirectional: bool | None = None,
    astar: bool = False,
    stats: dict[str, int] | None = None,
    carry: SearchCarry | None = None,
) -> list[Route | None]:
    """Routes of maximum dependability from one start cell to each goal cell, without storing edges.

    One Dijkstra from the start's cell vertex, stopped when every goal's cell vertex is settled, or with
    one goal (by default) a bidirectional one ([`bvlos.plan.bidirectional`][bvlos.plan.bidirectional]).
    Parameters, returns and errors as [`solve_explicit`][bvlos.plan.search.solve_explicit]; the routes are equal to its
    routes on the explicit graph built from the same layers and rules (``Route.vertices`` in the explicit
    numbering of [`bvlos.plan.graph`][bvlos.plan.graph]).

    ``astar=True``: the one-way search is A* with the column bound of [`bvlos.plan.bound`][bvlos.plan.bound] to the
    goals' columns (not with ``bidirectional=True``): the same costs, each goal's route one of least cost (the same
    cells where the least-cost route is unique), fewer vertices settled. ``stats``, when given, has the vertices
    settled added to its ``settled``. ``carry`` (with ``astar``): start from the state the previous search of the same
    mission left there, on a graph that holds this one ([`bvlos.plan.carry`][bvlos.plan.carry]), and leave this one's.

    Notes
    -----
    Memory: per vertex (h·m·n cubes + P pairs) an int64 distance label and an int32 predecessor (int64
    beyond 2³¹ vertices), 12 bytes each way, of which only the pages the search writes are faulted in
    (all of them, mapped at once, when it is expected to reach a quarter of the box or more); the queue
    holds 12 bytes per entry (one per strict improvement not yet popped, typically a small fraction of
    the vertices) in its near heap or its far buckets ([`bvlos.plan.farbuckets`][bvlos.plan.farbuckets]). Time:
    each settled pair vertex scans its 26 neighbour cubes' sorted tower lists.
    """
    goals = check_mission(graph.n_cubes, start_flat, goal_flats)
    indptr = graph.towers.indptr

    def vertex_of(flat: int) -> int | None:
        return flat if indptr[flat] < indptr[flat + 1] else None

    s_flat, goal_flat_vertices = start_goal_vertices(vertex_of, start_flat, goals, unreachable)
    h, m, n = graph.shape3d
    # the search's vertex ids: column cubes (bvlos.plan.columns)
    s = int(column_of(s_flat, graph.shape3d))
    goal_vertices = [None if g is None else int(column_of(g, graph.shape3d)) for g in goal_flat_vertices]
    targets = np.unique(np.array([g for g in goal_vertices if g is not None], dtype=np.int64))
    args = (graph.tables, graph.moves, graph.col_moves)
    max_degree = max(27, graph.max_cube_pairs)
    n_vertices = graph.n_cubes + graph.n_pairs
    # a search reaches about the ground within its farthest goal's distance: when that is much of the box,
    # map its buffers at once (bvlos.plan.buffers), else let it fault in the pages it touches
    sx, sy = s_flat % n, (s_flat // n) % m
    reach = max(math.hypot(int(g) % n - sx, (int(g) // n) % m - sy) for g in goals)
    populate = math.pi * reach**2 / (m * n) >= buffers.POPULATE_SHARE
    if astar:
        if bidirectional:
            raise ValueError("A* searches one way; pass bidirectional=None or False with astar=True")
        populate = False  # A* reaches a small part of what its reach would suggest
        bound = goal_bound(graph, goals) if targets.size else Bound.none()
        buf, one = astar_search(graph, s_flat, goals, targets, bound, int(targets.size), max_degree, carry)
        lab, pred, settled = buf.dist, buf.pred, one.settled
        log.debug("implicit A* settled %s vertices", f"{settled:,}")
        found = _collect(goal_vertices, goals, s, lambda g: float(distances(lab[g : g + 1])[0]), pred, unreachable)
    elif _both_ways(bidirectional, targets):
        goal = int(targets[0])
        path, cost, settled = _run_both_ways(
            bidirectional_implicit, args, n_vertices, s, goal, max_degree, populate, labels=True
        )
        log.debug("implicit search (both ways) settled %s vertices", f"{settled:,}")
        found = _collect_path(goal_vertices, goals, path, cost, unreachable)
    else:
        buf, one = astar_search(graph, s_flat, goals, targets, Bound.none(), int(targets.size), max_degree,
                                populate=populate)  # fmt: skip
        lab, pred, settled = buf.dist, buf.pred, one.settled
        log.debug("implicit search settled %s vertices", f"{settled:,}")
        found = _collect(goal_vertices, goals, s, lambda g: float(distances(lab[g : g + 1])[0]), pred, unreachable)
    if stats is not None:
        stats["settled"] = stats.get("settled", 0) + int(settled)
    return [None if r is None else route_from_path(graph, r[0], r[1]) for r in found]


def astar_search(
    graph: ImplicitGraph,
    start_flat: int,
    goal_flats: NDArray[np.int64],
    targets: NDArray[np.int64],
    bound: Bound,
    remaining: int,
    max_degree: int,
    carry: SearchCarry | None = None,
    populate: bool = False,
) -> tuple[SearchBuffers, OneWayState]:
    """Run the implicit kernel (A* with ``bound``, or Dijkstra with an empty one) from the cube ``start_flat`` until
    ``remaining`` of the ``targets`` (the goals' column cubes, sorted) are settled or the queue is empty: its buffers
    and final state. With ``carry``, from where the previous search left off when it can
    ([`bvlos.plan.carry`][bvlos.plan.carry]), leaving this one's there. ``populate``: map the labels at once
    ([`bvlos.plan.buffers`][bvlos.plan.buffers])."""

    def fresh() -> SearchBuffers:
        return search_buffers(graph.n_cubes + graph.n_pairs, int(column_of(start_flat, graph.shape3d)), max_degree,
                              populate, True)  # fmt: skip

    carried = None if carry is None else carried_buffers(carry, graph, start_flat, goal_flats, targets, bound,
                                                         max_degree, fresh())  # fmt: skip
    if carried is None:
        buf, size = fresh(), 1
    else:
        buf, size = carried
        log.debug("A* carried over: %d vertices in its heap", size)
    far = far_buckets(id_dtype=buf.hid.dtype)
    one = OneWayState(size=size, remaining=remaining, settled=0)
    while True:
        one = _dijkstra_implicit(graph.tables, graph.moves, graph.col_moves, bound, targets, buf, far, one, max_degree)
        if one.remaining == 0 or (one.size == 0 and far_entries(far) == 0):
            break
        buf, far = grown_queue(buf, far, one.size, max_degree)
    if carry is not None:
        keep(carry, graph, start_flat, goal_flats, bound, buf, np.concatenate([buf.hid[: one.size], far_ids(far)]))
    return buf, one


def grown_queue(buf: SearchBuffers, far: FarBuckets, size: int, max_degree: int) -> tuple[SearchBuffers, FarBuckets]:
    """The near heap of ``buf`` (``size`` entries) and the far buckets' pool, each doubled when it is what stopped
    the implicit kernel: the heap when it is empty (a bucket did not fit in it) or nearly full, the pool when it is
    short of blocks."""
    while short_of_blocks(far, size, 2 * max_degree + 2):
        far = grown_buckets(far)
    if size == 0 or size + max_degree > buf.hkey.size:
        buf = grown(buf)
    return buf, far


def goal_bound(graph: ImplicitGraph, goal_flats: ArrayLike) -> Bound:
    """The A* bound to the cubes ``goal_flats`` (flat cube indices): the column part
    ([`column_bound`][bvlos.plan.bound.column_bound], on the graph's own move weights and flight rules) and the tower
    part ([`tower_bound`][bvlos.plan.bound.tower_bound], the towers of the goal cubes at 0)."""
    h, m, n = graph.shape3d
    flats = np.asarray(goal_flats, dtype=np.int64).reshape(-1)
    mv = graph.moves
    per_km = float(mv.per_km) if mv.has_flight_costs else 0.0
    column = column_bound(
        graph.shape3d, graph.col_indptr, graph.col_w_move, flats % (m * n), cell_size=float(mv.cell),
        distance_per_km=per_km,
    )  # fmt: skip
    ind = graph.towers.indptr
    goal_towers = np.concatenate([graph.towers.tower[ind[f] : ind[f + 1]] for f in flats.tolist()])
    n_towers = int(graph.col_tower.max()) + 1 if graph.col_tower.size else 0
    tower = tower_bound(n_towers, graph.col_indptr, graph.col_tower, graph.col_w_up, goal_towers)
    cell = cell_bounds(
        h, graph.col_indptr, graph.col_tower, graph.col_w_up, column, tower, column_of(flats, graph.shape3d)
    )
    return Bound(column, tower, cell)


def solve_implicit_to_set(
    graph: ImplicitGraph,
    start_flat: int,
    goal_flats: ArrayLike,
    *,
    bidirectional: bool = True,
    astar: bool = False,
    stats: dict[str, int] | None = None,
    carry: SearchCarry | None = None,
) -> tuple[int, Route] | None:
    """The route of maximum dependability (least weighted cost) from one start cell to whichever of several goal
    cells is cheapest to reach, e.g. every cruise level of a landing column; None when none is reached.

    Returns ``(i, route)``: ``goal_flats[i]`` is the goal the route ends in. Its cost equals the least over the goals
    of [`solve_implicit`][bvlos.plan.search.solve_implicit]'s; among goals of equal cost the route may end in any.

    Notes
    -----
    ``bidirectional=True`` (default): the bidirectional kernel ([`bvlos.plan.bidirectional`][bvlos.plan.bidirectional])
    with the goals' cell vertices as the backward side's sources, all at distance 0 (a search from a super-goal
    joined to each by a zero-weight edge), so it settles about what a one-goal search does; False: one one-way
    Dijkstra stopped at the first goal it settles. ``astar=True``: that one-way search as A* with the bound to the
    goals' columns ([`bvlos.plan.bound`][bvlos.plan.bound]; ``bidirectional`` is then ignored). ``stats`` and
    ``carry`` (with ``astar``) as [`solve_implicit`][bvlos.plan.search.solve_implicit]'s. Memory and time as
    [`solve_implicit`][bvlos.plan.search.solve_implicit].
    """
    goals = check_mission(graph.n_cubes, start_flat, goal_flats)
    indptr = graph.towers.indptr

    def vertex_of(flat: int) -> int | None:
        return flat if indptr[flat] < indptr[flat + 1] else None

    s_flat, goal_flat_vertices = start_goal_vertices(vertex_of, start_flat, goals, "none")
    s = int(column_of(s_flat, graph.shape3d))
    goal_vertices = [None if g is None else int(column_of(g, graph.shape3d)) for g in goal_flat_vertices]
    targets = np.unique(np.array([g for g in goal_vertices if g is not None], dtype=np.int64))
    if targets.size == 0:
        return None
    args = (graph.tables, graph.moves, graph.col_moves)
    max_degree = max(27, graph.max_cube_pairs) + targets.size
    n_vertices = graph.n_cubes + graph.n_pairs
    if bidirectional and not astar:
        sides = [
            search_buffers(n_vertices, s, max_degree, False, True),
            _rooted_at(search_buffers(n_vertices, int(targets[0]), max_degree, False, True), targets),
        ]
        state = TwoWayState(1, int(targets.size), 0, 0, -1, -1, np.inf)
        while True:
            code, state = bidirectional_implicit(*args, sides[0], sides[1], state, max_degree)
            if code == 0:
                break
            sides[code - 1] = grown(sides[code - 1])
        settled = state.settled_f + state.settled_b
        log.debug("implicit search to %d goals (both ways) settled %s vertices", targets.size, f"{settled:,}")
        if stats is not None:
            stats["settled"] = stats.get("settled", 0) + int(settled)
        if not np.isfinite(state.mu):
            return None
        head = _trace(sides[0].pred, s, state.meet_a)
        tail = _trace_to_set(sides[1].pred, targets, state.meet_b)
        path, cost = np.concatenate([head, tail]), float(state.mu)
    else:
        bound = goal_bound(graph, goal_flats) if astar else Bound.none()
        # stop at the first goal settled: the nearest
        buf, one = astar_search(graph, s_flat, goals, targets, bound, 1, max_degree, carry if astar else None)
        settled = one.settled
        log.debug("implicit %s to %d goals settled %s vertices", "A*" if astar else "search", targets.size,
                  f"{settled:,}")  # fmt: skip
        if stats is not None:
            stats["settled"] = stats.get("settled", 0) + int(settled)
        if one.remaining != 0:
            return None
        d = distances(buf.dist[targets])
        best = int(targets[int(np.argmin(d))])  # the settled goal: the least (distance, id)
        path, cost = _trace(buf.pred, s, best), float(d.min())
    reached = int(path[-1])
    return goal_vertices.index(reached), route_from_path(graph, path, cost)


def route_from_path(graph: ImplicitGraph, path: NDArray[np.int64], weighted_cost: float) -> Route:
    """The Route of an implicit vertex path in column ids (column cube for cells, h·m·n + k for column
    pairs), computed as [`bvlos.plan.route.route_from_vertices`][bvlos.plan.route.route_from_vertices] does."""
    n_cubes = graph.n_cubes
    h, m, n = graph.shape3d
    towers = graph.towers
    is_cell = path < n_cubes
    cube = np.where(is_cell, path, graph.col_pair_cube[np.where(is_cell, 0, path - n_cubes)]).astype(np.int64)
    flat_of = canonical_of(cube, graph.shape3d)  # canonical cube of each vertex
    pair = towers.indptr[flat_of] + (path - n_cubes - graph.col_indptr[cube])  # canonical pair (pair vertices)
    a, b = path[:-1], path[1:]
    up = (a < n_cubes) & (b >= n_cubes)
    move = (a >= n_cubes) & (b >= n_cubes)
    hsr = towers.handover_success[pair[1:][up]]
    dest = pair[1:][move]
    link = towers.link[dest]
    dest_cube = flat_of[1:][move]
    safe = graph.safeness[dest_cube]
    first_pair = pair[1:][up][0]
    flat = np.concatenate([[flat_of[0]], dest_cube]).astype(np.int64)
    tower = np.concatenate([[towers.tower[first_pair]], towers.tower[dest]]).astype(np.int64)
    p_gs, p_lr, p_hsr = float(np.prod(safe)), float(np.prod(link)), float(np.prod(hsr))
    cost = float(-np.log(safe).sum() - np.log(link).sum() - np.log(hsr).sum())
    vertices = np.where(is_cell, 0, pair + graph.n_cells)
    vertices[is_cell] = graph._cell_rank(flat_of[is_cell])
    return Route(
        cells=np.stack([flat % n, (flat // n) % m, flat // (m * n) + 1], axis=-1),
        towers=tower,
        dependability=p_gs * p_lr * p_hsr,
        cost=cost,
        weighted_cost=weighted_cost,
        ground_safeness=p_gs,
        link_reliability=p_lr,
        handover_success=p_hsr,
        handovers=max(int(up.sum()) - 1, 0),
        vertices=vertices.astype(np.int64),
    )


def without_cubes(graph: ImplicitGraph, flat: ArrayLike) -> ImplicitGraph:
    """A copy of ``graph`` in which the cubes ``flat`` (canonical flat indices) are blocked: no move enters them,
    none starts from them, and with corner cutting off they block the moves around them, as cubes outside ``free``
    do (their pairs stay in the tables, unreachable). For zones active over a whole mission
    ([`bvlos.workflow.timing`][bvlos.workflow.timing]); ``graph`` itself is not changed.

    Notes
    -----
    Copies the per-pair move and up weights, the free flags and the move masks (about 17 bytes per pair and 5 per
    cube).
    """
    flat = np.unique(np.asarray(flat, dtype=np.int64).ravel())
    if flat.size == 0:
        return graph
    q = column_of(flat, graph.shape3d).astype(np.int64)
    col_free = graph.col_free.copy()
    col_free[q] = False
    w_move, w_up = graph.col_w_move.copy(), graph.col_w_up.copy()
    start, stop = graph.col_indptr[q].astype(np.int64), graph.col_indptr[q + 1].astype(np.int64)
    counts = stop - start
    if counts.sum():
        pairs = np.repeat(start - np.cumsum(np.concatenate([[0], counts[:-1]])), counts) + np.arange(counts.sum())
        w_move[pairs] = np.inf
        w_up[pairs] = np.inf
    h, m, n = graph.shape3d
    with PARALLEL_KERNELS:  # the corner rule reads the free cubes
        col_moves = allowed_moves(h, m, n, graph.col_indptr, col_free, graph.moves)
    return replace(graph, col_free=col_free, col_w_move=w_move, col_w_up=w_up, col_moves=col_moves)
