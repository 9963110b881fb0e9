"""What the compiled Dijkstra kernels share: their typed records and the steps of the CSR kernels.

The kernels of [`bvlos.plan.search`][bvlos.plan.search] (one way) and
[`bvlos.plan.bidirectional`][bvlos.plan.bidirectional] take a few records instead of dozens of arrays and scalars; each
is a `typing.NamedTuple`, which numba compiles as a struct of its fields:

- the graph: [`CsrTables`][bvlos.plan.kernels.CsrTables] (explicit) or
  [`ImplicitTables`][bvlos.plan.kernels.ImplicitTables] (implicit, column order) with the
  [`MoveTable`][bvlos.plan.moves.MoveTable] of its moves;
- one search side's arrays, [`SearchBuffers`][bvlos.plan.kernels.SearchBuffers] (distances or labels, predecessors,
  heap);
- the state a kernel resumes from and returns, [`OneWayState`][bvlos.plan.kernels.OneWayState] or
  [`TwoWayState`][bvlos.plan.kernels.TwoWayState]: a kernel returns when the search is over or when a heap is full, and
  the driver grows that heap and calls it again with the state it returned.

A numba call with array arguments (a record of arrays included) costs a reference count per array, also
when numba inlines it. The CSR kernels, the reference searches, call the steps here
([`relax`][bvlos.plan.kernels.relax], [`scan_csr`][bvlos.plan.kernels.scan_csr], [`better`][bvlos.plan.kernels.better])
and [`bvlos.plan.heap.pop`][bvlos.plan.heap.pop]. The implicit kernels unpack their records once, before their loop, and
write out its steps (heap pop, tower lookup, the move rules of [`bvlos.plan.moves`][bvlos.plan.moves], relaxation),
which the search benchmark (``pipeline/bench_search.py``) shows to pay: there a call per edge or per settled vertex adds
its reference counts to every step of the search. They call only functions of scalars
([`better`][bvlos.plan.kernels.better], [`bvlos.plan.labels.label`][bvlos.plan.labels.label] and ``distance``),
[`bvlos.plan.heap.push`][bvlos.plan.heap.push] once per improvement, and the one-way kernel its goal test once per
settled cell vertex.
"""

from __future__ import annotations

from typing import NamedTuple

import numba
import numpy as np
from numpy.typing import NDArray

from bvlos.plan.heap import push


class CsrTables(NamedTuple):
    """A CSR graph as a kernel reads it: the out-edges of ``u`` go to ``indices[indptr[u]:indptr[u+1]]``,
    of weights ``data[...]`` (float64)."""

    indptr: NDArray[np.integer]
    indices: NDArray[np.integer]
    data: NDArray[np.float64]


class ImplicitTables(NamedTuple):
    """The implicit graph's per-pair tables in column order (the ``col_*`` attributes of
    [`bvlos.plan.search.ImplicitGraph`][bvlos.plan.search.ImplicitGraph]), for a kernel.

    Vertex ids: column cube ``q`` (< h·m·n) for a cell vertex, h·m·n + k for column pair ``k``.
    """

    h: int
    m: int
    n: int
    indptr: NDArray[np.integer]  # (h·m·n + 1,): the pairs of column cube q are indptr[q]:indptr[q+1]
    tower: NDArray[np.integer]  # (P,): tower of each pair, increasing within a cube
    pair_cube: NDArray[np.integer]  # (P,): column cube of each pair
    w_up: NDArray[np.float64]  # (P,): weight of the up-edge into each pair (inf: none)
    w_move: NDArray[np.float64]  # (P,): weight of a move into each pair without flight costs (inf: none)
    free: NDArray[np.bool_]  # (h·m·n,): the free cubes


class SearchBuffers(NamedTuple):
    """One search side's arrays (the driver allocates them and grows the heap)."""

    dist: NDArray  # (V,): float64 distances (inf: unreached), or int64 labels (bvlos.plan.labels; 0: unreached)
    pred: NDArray[np.integer]  # (V,): predecessor of each reached vertex (backward side: the next vertex to the goal)
    hkey: NDArray[np.float64]  # heap keys (distances), bvlos.plan.heap
    hid: NDArray[np.integer]  # heap vertex ids


class OneWayState(NamedTuple):
    """Where a one-way search stands: over when ``size`` or ``remaining`` is 0."""

    size: int  # heap entries
    remaining: int  # goals not yet settled
    settled: int  # vertices settled


class TwoWayState(NamedTuple):
    """Where a bidirectional search stands ([`bvlos.plan.bidirectional`][bvlos.plan.bidirectional]): ``mu`` is the
    length of the best path found, ``meet_a -> meet_b`` its edge from the forward side's vertex to the backward side's
    (-1: none yet)."""

    size_f: int  # forward heap entries
    size_b: int  # backward heap entries
    settled_f: int  # vertices settled forward
    settled_b: int  # vertices settled backward
    meet_a: int
    meet_b: int
    mu: float

    @classmethod
    def start(cls) -> TwoWayState:
        """Both heaps hold their root, no path yet."""
        return cls(1, 1, 0, 0, -1, -1, np.inf)


@numba.njit(cache=True, inline="always")
def better(cand, a, b, mu, meet_a, meet_b):
    """Whether the candidate path of length ``cand`` through edge ``a -> b`` comes before the best
    (``mu``, ``meet_a``, ``meet_b``): by length, then forward-side vertex, then backward-side vertex."""
    return cand < mu or (cand == mu and (a < meet_a or (a == meet_a and b < meet_b)))


@numba.njit(cache=True, inline="always")
def relax(buf, size, u, v, d):
    """Reach ``v`` from ``u`` at distance ``d`` (``buf``: float distances): on a strict improvement record
    it and push it. Returns the heap size."""
    if d < buf.dist[v]:
        buf.dist[v] = d
        buf.pred[v] = u
        push(buf.hkey, buf.hid, size, d, v)
        return size + 1
    return size


@numba.njit(cache=True, inline="always")
def scan_csr(csr, buf, size, u, du, other, forward, mu, meet_a, meet_b):
    """Relax the out-edges in ``csr`` of ``u``, settled at ``du`` on side ``buf`` (heap size ``size``), and
    keep the [`better`][bvlos.plan.kernels.better] candidate of every edge whose far end the other side (float distances
    ``other``) has reached. ``forward``: ``buf`` is the forward side, else ``csr`` is the reversed graph
    and the candidates run ``v -> u``. Returns (size, mu, meet_a, meet_b)."""
    for e in range(csr.indptr[u], csr.indptr[u + 1]):
        v = csr.indices[e]
        d = du + csr.data[e]
        size = relax(buf, size, u, v, d)
        if other[v] < np.inf:
            if forward:
                cand = d + other[v]
                if better(cand, u, v, mu, meet_a, meet_b):
                    mu, meet_a, meet_b = cand, u, v
            else:
                cand = other[v] + d
                if better(cand, v, u, mu, meet_a, meet_b):
                    mu, meet_a, meet_b = cand, v, u
    return size, mu, meet_a, meet_b
