"""Lower bounds of the cost to the goal, for A* over the implicit dependability graph.

[`column_bound`][bvlos.plan.bound.column_bound] gives, for every ground column (x, y) of the box, a number ``h(x, y)``
no larger than the weighted cost of any path of the graph from a vertex of that column to a goal. It is the exact
shortest-path distance to the goal columns on a 2D relaxation of the graph:

- every move that changes column, from (x, y) to a neighbour (x', y') at any level and on any tower, weighs at
  least ``c(x', y') + f(dx, dy)``: ``c`` is the least move weight ``k_GS·(-ln P_GS) + k_LR·(-ln L)`` of any pair of
  the target column (every level, every tower), ``f`` the flight cost of the horizontal run alone
  (``distance_per_km × ℓ·|(dx, dy)| / 1000``, which the 3D length and any climb only add to, over terrain too);
- moves within a column, up-edges and down-edges weigh at least 0.

A backward Dijkstra from the goal columns over the 8-connected columns with those weights gives ``h``: it is
**admissible** (a fine path projects onto a column path no cheaper than ``h``) and **consistent** (for every edge
``u -> v`` of the fine graph ``h(u) ≤ w(u, v) + h(v)``), so A* settles every vertex at its final distance and
returns Dijkstra's costs. The per-column weights are shrunk by a relative 10⁻⁹ so that rounding in the sums never
makes ``h`` exceed a true cost; the kernel still re-expands a vertex whose distance improves after it was settled.

Columns whose cubes have no pair cannot be entered: their bound is ``inf`` and A* never pushes their vertices (no
path through them reaches the goal).

The tower part
--------------
Under the physical models a route's cost is mostly its up-edges (the attachment and each handover,
``k_HSR·(-ln P_HSR)``), which the column bound ignores. [`tower_bound`][bvlos.plan.bound.tower_bound] adds, per
tower ``t``, ``H(t)``: the least sum of up-edge weights of any sequence of handovers from ``t`` to a tower that serves
a goal cube, on the graph of towers that share a cube (a handover happens within one cube), where entering tower
``t'`` costs at least the least up-edge weight ``u(t')`` of any of its pairs. The bound of a vertex is then

- pair vertex ``v_c^t``: ``h_col(c) + H(t)``;
- cell vertex ``v_c``: 0 at a goal, else ``h_col(c) + min over the towers t' of c of (w_up(c, t') + H(t'))`` (its
  cheapest way out, exactly), computed once for every cube ([`cell_bounds`][bvlos.plan.bound.cell_bounds]: 8 bytes
  per cube) so that the search reads it instead of scanning the cube's towers at every push.

Both parts bound separate terms of a path's cost (moves; up-edges), so their sum is admissible; it is consistent
edge by edge: a move keeps ``H``; an up-edge ``v_c -> v_c^t`` costs ``w_up(c, t)``, which the cell's minimum
covers; a down-edge ``v_c^t -> v_c`` costs 0, and ``H(t) ≤ u(t') + H(t')`` for every tower ``t'`` sharing ``c`` (``t``
and ``t'`` are neighbours on the tower graph). The tower graph is kept as a bit matrix (T² bits); beyond
[`MAX_TOWERS`][bvlos.plan.bound.MAX_TOWERS] towers the tower part is left out (0).

Cost: one pass over the pairs and a Dijkstra over the m·n columns (8 neighbours each): about 0.3 s at 1000 × 1000
columns; memory 16 bytes per column. The tower part: one more pass over the pairs and a Dijkstra over the towers.
"""

from __future__ import annotations

import math
from typing import NamedTuple

import numba
import numpy as np
import scipy.sparse as sp
from numpy.typing import ArrayLike, NDArray
from scipy.sparse.csgraph import dijkstra

from bvlos.plan.heap import pop, push

#: The relative amount each column's move bound is shrunk by, so that float rounding never lets h exceed a cost.
SHRINK = 1e-9
#: The most towers whose handover graph is kept (a bit matrix of T² bits: 12.5 MB at 10,000 towers).
MAX_TOWERS = 40_000


class Bound(NamedTuple):
    """The A* bound as the kernels take it (module docstring); empty arrays: no bound (plain Dijkstra)."""

    column: NDArray[np.float64]  # (m·n,): h_col by flat column id y·n + x
    tower: NDArray[np.float64]  # (T,): H by tower; (0,) without the tower part
    cell: NDArray[np.float64]  # (h·m·n,): the bound of each cell vertex by column cube (cell_bounds)

    @classmethod
    def none(cls) -> Bound:
        """No bound: the kernels run plain Dijkstra."""
        return cls(np.zeros(0), np.zeros(0), np.zeros(0))


@numba.njit(cache=True, nogil=True)
def _cell_bounds(h, indptr, tower, w_up, column, htower, goals):
    """float64 (h·m·n,): per column cube q, ``column[q // h] + min over its pairs j of (w_up[j] + htower[tower[j]])``
    (``htower`` empty: 0), inf without pairs, 0 at the (sorted) ``goals``."""
    n_cubes = indptr.size - 1
    out = np.empty(n_cubes)
    towered = htower.size > 0
    for q in range(n_cubes):
        least = np.inf
        for j in range(indptr[q], indptr[q + 1]):
            b = w_up[j] + (htower[tower[j]] if towered else 0.0)
            if b < least:
                least = b
        out[q] = column[q // h] + least
    for g in goals:
        out[g] = 0.0
    return out


def cell_bounds(
    h: int,
    col_indptr: NDArray[np.integer],
    col_tower: NDArray[np.integer],
    col_w_up: NDArray[np.float64],
    column: NDArray[np.float64],
    tower: NDArray[np.float64],
    goal_cubes: ArrayLike,
) -> NDArray[np.float64]:
    """The bound of every cell vertex (module docstring, the tower part), by column cube: float64 (h·m·n,), 0 at the
    ``goal_cubes`` (column cubes), inf at a cube without pairs."""
    goals = np.unique(np.asarray(goal_cubes, dtype=np.int64).reshape(-1))
    return _cell_bounds(h, np.asarray(col_indptr), np.asarray(col_tower), np.asarray(col_w_up), column, tower, goals)


@numba.njit(cache=True, nogil=True)
def _column_minima(h, mn, indptr, w_move):
    """float64 (m·n,): the least ``w_move`` of any pair of each column (column-order tables: cube q of column
    ``q // h``), inf for a column without pairs."""
    out = np.full(mn, np.inf)
    for c in range(mn):
        best = np.inf
        for k in range(indptr[c * h], indptr[(c + 1) * h]):
            w = w_move[k]
            if w < best:
                best = w
        out[c] = best
    return out


@numba.njit(cache=True, nogil=True)
def _backward_columns(m, n, cost, step, goals):
    """Distances (float64 (m·n,)) of every column to the nearest of ``goals`` (flat column ids y·n + x) when entering
    column c costs ``cost[c] + step[o]`` for a move in direction o (8 neighbours)."""
    dist = np.full(m * n, np.inf)
    cap = 8 * m * n + goals.size + 1
    hkey = np.empty(min(cap, 1 << 20))
    hid = np.empty(hkey.size, dtype=np.int64)
    size = 0
    dxs = np.array([-1, 0, 1, -1, 1, -1, 0, 1])
    dys = np.array([-1, -1, -1, 0, 0, 1, 1, 1])
    for g in goals:
        if dist[g] > 0.0:
            dist[g] = 0.0
            push(hkey, hid, size, 0.0, g)
            size += 1
    while size > 0:
        d, b = pop(hkey, hid, size)
        size -= 1
        if d > dist[b]:
            continue
        cb = cost[b]
        if not cb < np.inf:  # a column without pairs is never entered
            continue
        x, y = b % n, b // n
        for o in range(8):  # a move a -> b enters b: a's distance is d + cost[b] + step
            xa, ya = x + dxs[o], y + dys[o]
            if xa < 0 or xa >= n or ya < 0 or ya >= m:
                continue
            a = ya * n + xa
            da = d + cb + step[o]
            if da < dist[a]:
                dist[a] = da
                if size + 1 > hkey.size:
                    grown_key = np.empty(2 * hkey.size)
                    grown_id = np.empty(2 * hkey.size, dtype=np.int64)
                    grown_key[:size] = hkey[:size]
                    grown_id[:size] = hid[:size]
                    hkey, hid = grown_key, grown_id
                push(hkey, hid, size, da, a)
                size += 1
    return dist


def column_bound(
    shape3d: tuple[int, int, int],
    col_indptr: NDArray[np.integer],
    col_w_move: NDArray[np.float64],
    goal_columns: ArrayLike,
    *,
    cell_size: float = 1.0,
    distance_per_km: float = 0.0,
) -> NDArray[np.float64]:
    """The A* bound ``h`` of every ground column (module docstring).

    Parameters
    ----------
    shape3d
        (h, m, n) of the box.
    col_indptr, col_w_move
        the column-order pair tables of [`ImplicitGraph`][bvlos.plan.search.ImplicitGraph] (``col_indptr``
        (h·m·n + 1,), ``col_w_move`` (P,)).
    goal_columns
        int (k,): flat column ids ``y·n + x`` of the goals (h is 0 there).
    cell_size
        ℓ, metres (for the flight cost of a horizontal run).
    distance_per_km
        the flight rules' weight per km ([`FlightRules`][bvlos.plan.moves.FlightRules]).

    Returns
    -------
    float64 (m·n,)
        ``h`` by flat column id; ``inf`` where no path reaches a goal column.
    """
    h, m, n = shape3d
    goals = np.unique(np.asarray(goal_columns, dtype=np.int64).reshape(-1))
    if goals.size == 0 or goals.min() < 0 or goals.max() >= m * n:
        raise ValueError(f"goal columns must be flat column ids in [0, {m * n}), not {goals.tolist()}")
    cost = _column_minima(h, m * n, np.asarray(col_indptr), np.asarray(col_w_move, dtype=np.float64))
    cost *= 1.0 - SHRINK
    run = np.array([math.hypot(dx, dy) for dy in (-1, 0, 1) for dx in (-1, 0, 1) if dx or dy])
    step = (1.0 - SHRINK) * float(distance_per_km) * float(cell_size) * run / 1000.0
    return _backward_columns(m, n, cost, step, goals)


@numba.njit(cache=True, nogil=True)
def _tower_graph(n_towers, indptr, tower, w_up):
    """The towers that share a cube, as a bit matrix (uint8 (T·T/8 rounded up,): bit t·T + t'), and the least up-edge
    weight of each tower (float64 (T,), inf for a tower without pairs)."""
    bits = np.zeros((n_towers * n_towers + 7) // 8, dtype=np.uint8)
    least = np.full(n_towers, np.inf)
    for q in range(indptr.size - 1):
        a0, a1 = indptr[q], indptr[q + 1]
        for a in range(a0, a1):
            ta = tower[a]
            if w_up[a] < least[ta]:
                least[ta] = w_up[a]
            for b in range(a0, a1):
                if b != a:
                    k = ta * n_towers + tower[b]
                    bits[k >> 3] |= np.uint8(1 << (k & 7))
    return bits, least


def tower_bound(
    n_towers: int,
    col_indptr: NDArray[np.integer],
    col_tower: NDArray[np.integer],
    col_w_up: NDArray[np.float64],
    goal_towers: ArrayLike,
) -> NDArray[np.float64]:
    """``H(t)`` of every tower (module docstring, the tower part): float64 (T,), 0 for the ``goal_towers`` (the towers
    of the goal cubes), inf for a tower that no sequence of handovers joins to them; ``(0,)`` (no tower part) beyond
    [`MAX_TOWERS`][bvlos.plan.bound.MAX_TOWERS] towers."""
    if n_towers > MAX_TOWERS or n_towers == 0:
        return np.zeros(0)
    goals = np.unique(np.asarray(goal_towers, dtype=np.int64).reshape(-1))
    if goals.size == 0:
        return np.zeros(0)
    bits, least = _tower_graph(n_towers, np.asarray(col_indptr), np.asarray(col_tower), np.asarray(col_w_up))
    flat = np.flatnonzero(np.unpackbits(bits, bitorder="little")[: n_towers * n_towers])
    src, dst = np.divmod(flat, n_towers)
    weight = least[dst] * (1.0 - SHRINK)
    ok = np.isfinite(weight)
    # distances from each tower to the goal towers = distances from the goals on the reversed graph (dst -> src);
    # a zero weight is kept as an edge (a sparse matrix drops zeros) by a tiny offset: 1e-300 per handover, far
    # inside the relative shrink
    eps = 1e-300
    graph = sp.csr_array((weight[ok] + eps, (dst[ok], src[ok])), shape=(n_towers, n_towers))
    out = dijkstra(graph, directed=True, indices=goals, min_only=True)
    return np.asarray(out, dtype=np.float64)
