"""A one-way A* carried over to a larger graph: a widened corridor searched from where the narrower one stopped.

A region's mission ([`bvlos.workflow.corridor`][bvlos.workflow.corridor]) is searched on a corridor of tiles and
searched again when the corridor is widened. The wider graph holds the narrower one: every cube of the old window
keeps its pairs and their weights, and the added tiles only add vertices and the edges that touch them. So the old
search's labels are lengths of paths of the new graph, and the new search can start from them instead of from
nothing ([`carried_buffers`][bvlos.plan.carry.carried_buffers]):

- every labelled vertex of the old search keeps its label and predecessor, renumbered into the new window;
- the heap holds the old heap's vertices, the goals (settled before, their labels upper bounds now) and every pair
  vertex of an old cube within one column of a cube that changed (a cube of the new graph outside the old window,
  or whose pairs or free flag differ), each keyed by its label plus the **new** bound
  ([`bvlos.plan.bound`][bvlos.plan.bound]).

Why that is exact: after the old search, for every old edge ``u -> v`` either ``g(u) + w ≥ g(v)`` or ``u`` is in the
heap (it was scanned at its label, or never settled). The edges of the new graph that the old one lacked leave
vertices of changed cubes or of their neighbours, which are pushed again. With that invariant, for any vertex whose
label is not its distance the first vertex of a shortest path to it with a wrong label has a predecessor in the
heap at its exact distance, keyed at most that distance plus the (admissible) bound to the goal; so when A* pops a
goal with the least key, its label is its distance, as in a fresh search. Labels only fall, a vertex whose label
falls after it was settled is expanded again (the kernel does), and the costs are the fresh search's to rounding.
Where several routes tie, the carried search may return another of them (its vertices are settled in another order).

The carry is refused (a fresh search runs; [`SearchCarry.resumed`][bvlos.plan.carry.SearchCarry] says which) unless
the start, the goals and the levels are the same, the old window lies inside the new one and every old cube has the
same towers, weights and free flag in the new graph.

Cost: one compiled pass over the new window's cubes and one over the old pairs, writing the new search's labels and
predecessors in place (no copies); the old search's labels, predecessors and heap, and the old graph's tables, are
held between the two searches.
"""

from __future__ import annotations

import logging
from dataclasses import dataclass, field
from typing import Protocol

import numba
import numpy as np
from numpy.typing import NDArray
from scipy import ndimage

from bvlos.plan.bound import Bound
from bvlos.plan.kernels import ImplicitTables, SearchBuffers
from bvlos.plan.labels import distance
from bvlos.plan.moves import MoveTable


class CarriedGraph(Protocol):
    """What the carry reads of an [`ImplicitGraph`][bvlos.plan.search.ImplicitGraph]."""

    @property
    def shape3d(self) -> tuple[int, int, int]: ...
    @property
    def n_cubes(self) -> int: ...
    @property
    def n_pairs(self) -> int: ...
    @property
    def tables(self) -> ImplicitTables: ...
    @property
    def moves(self) -> MoveTable: ...


log = logging.getLogger(__name__)


@dataclass(frozen=True)
class KeptSearch:
    """What one search leaves (column-order ids of its graph, [`bvlos.plan.columns`][bvlos.plan.columns])."""

    offset: tuple[int, int]  # (row, column) of the graph's cell (0, 0) in the common frame
    start: tuple[int, int, int]  # (level, row, column) in the common frame
    goals: tuple[tuple[int, int, int], ...]
    tables: ImplicitTables = field(repr=False)  # the graph's column-order tables
    lab: NDArray[np.int64] = field(repr=False)
    pred: NDArray[np.integer] = field(repr=False)
    heap: NDArray[np.integer] = field(repr=False)  # the ids in the heap when the search stopped (some repeated)
    bound_column: NDArray[np.float64] = field(repr=False)  # its bound's column and tower parts (bvlos.plan.bound)
    bound_tower: NDArray[np.float64] = field(repr=False)
    moves: MoveTable = field(repr=False)
    tower_keys: NDArray[np.str_] | None = field(repr=False)


@dataclass
class SearchCarry:
    """One mission's searches on growing graphs: set ``offset`` (the new graph's cell (0, 0) in a frame common to the
    searches, (row, column)) before each, and ``tower_keys`` when the graphs number their towers each their own way
    (None: both the same way); the search leaves its state in ``kept`` and says in ``resumed`` whether it started
    from the previous one's."""

    offset: tuple[int, int] = (0, 0)
    tower_keys: NDArray[np.str_] | None = None  # (T,): what names each tower of the new graph across the searches
    kept: KeptSearch | None = None
    resumed: bool = False


def _framed(flat: int, shape3d: tuple[int, int, int], offset: tuple[int, int]) -> tuple[int, int, int]:
    """(level, row, column) in the common frame of canonical flat cube ``flat``."""
    _, m, n = shape3d
    z, r = divmod(int(flat), m * n)
    y, x = divmod(r, n)
    return (z, y + offset[0], x + offset[1])


def _rules(mv: MoveTable) -> tuple[object, ...]:
    """The flight rules of a move table (what its moves weigh, the ground aside)."""
    return (mv.corner_cutting, mv.has_flight_costs, mv.terrain, mv.cell, mv.per_km, mv.per_100m, mv.flight.tobytes())


def keep(
    carry: SearchCarry,
    graph: CarriedGraph,
    start_flat: int,
    goal_flats: NDArray[np.int64],
    bound: Bound,
    buf: SearchBuffers,
    queued: NDArray[np.integer],
) -> None:
    """Leave a finished one-way A* (its ``bound``, buffers and the ids ``queued`` in its queue) in ``carry`` for the
    next search."""
    shape = graph.shape3d
    carry.kept = KeptSearch(
        carry.offset, _framed(start_flat, shape, carry.offset),
        tuple(_framed(int(g), shape, carry.offset) for g in goal_flats), graph.tables,
        buf.dist, buf.pred, queued, bound.column, bound.tower, graph.moves, carry.tower_keys,
    )  # fmt: skip


def _tower_map(kept: KeptSearch, keys: NDArray[np.str_] | None) -> NDArray[np.int64] | None:
    """The new graph's id of each old tower (-1: gone), or None when the towers keep their order not (a cube's pairs
    would be ordered otherwise); identity without keys."""
    n_old = int(kept.tables.tower.max()) + 1 if kept.tables.tower.size else 0
    if kept.tower_keys is None or keys is None:
        return None if (kept.tower_keys is None) != (keys is None) else np.arange(n_old, dtype=np.int64)
    index = {k: i for i, k in enumerate(keys.tolist())}
    new = np.array([index.get(k, -1) for k in kept.tower_keys.tolist()], dtype=np.int64)
    kept_ids = new[new >= 0]
    return new if np.all(np.diff(kept_ids) > 0) else None


@numba.njit(cache=True, nogil=True)
def _new_id(v, h, n1, dy, dx, n2, n_old_cubes, n_new_cubes, old_ptr, old_pair_cube, new_ptr):
    """The new id of old vertex ``v`` (column-order ids: column cube, then h·m·n + column pair)."""
    q = v if v < n_old_cubes else old_pair_cube[v - n_old_cubes]
    col = q // h
    qn = (((col // n1) + dy) * n2 + col % n1 + dx) * h + q % h
    if v < n_old_cubes:
        return qn
    return n_new_cubes + new_ptr[qn] + (v - n_old_cubes - old_ptr[q])


@numba.njit(cache=True, nogil=True)
def _carry_labels(old, new, tmap, offset, lab_old, pred_old, lab_new, pred_new, bounds, changed):  # noqa: C901
    """Copy the old search's labels and predecessors into the new graph's ids; mark in ``changed`` (bool (m·n,) of the
    new window) the columns with a new cube, a changed free flag or a pair the old bound cut off and the new one
    does not. ``old``, ``new``: the graphs' [`ImplicitTables`][bvlos.plan.kernels.ImplicitTables]. False (the
    buffers then half written) when an old cube's pairs differ in the new graph."""
    h, m1, n1, old_ptr, old_tower, old_pair_cube, old_up, old_move, old_free = old
    _, m2, n2, new_ptr, new_tower, _, new_up, new_move, new_free = new
    dy, dx = offset
    old_col, old_tow, new_col, new_tow = bounds
    n_old_cubes = h * m1 * n1
    n_new_cubes = h * m2 * n2
    for qn in range(n_new_cubes):  # the new cubes: in the old window or not, covered before or not, free as before
        coln = qn // h
        y, x = coln // n2 - dy, coln % n2 - dx
        covered = new_ptr[qn + 1] > new_ptr[qn]
        if 0 <= y < m1 and 0 <= x < n1:
            q = (y * n1 + x) * h + qn % h
            was = old_ptr[q + 1] > old_ptr[q]
            if (covered and not was) or new_free[qn] != old_free[q]:
                changed[coln] = True
        elif covered or new_free[qn]:
            changed[coln] = True
    for q in range(n_old_cubes):
        a, b = old_ptr[q], old_ptr[q + 1]
        if a == b:
            continue
        col = q // h
        coln = ((col // n1) + dy) * n2 + col % n1 + dx
        qn = coln * h + q % h
        an = new_ptr[qn]
        if new_ptr[qn + 1] - an != b - a or new_free[qn] != old_free[q]:
            return False
        for j in range(a, b):
            k = an + j - a
            if new_tower[k] != tmap[old_tower[j]] or new_up[k] != old_up[j] or new_move[k] != old_move[j]:
                return False
            before = old_col[col] + (old_tow[old_tower[j]] if old_tow.size else 0.0)
            now = new_col[coln] + (new_tow[new_tower[k]] if new_tow.size else 0.0)
            if not before < np.inf and now < np.inf:
                changed[coln] = True
            v = n_old_cubes + j
            if lab_old[v] != 0:
                lab_new[n_new_cubes + k] = lab_old[v]
                pred_new[n_new_cubes + k] = _new_id(
                    pred_old[v], h, n1, dy, dx, n2, n_old_cubes, n_new_cubes, old_ptr, old_pair_cube, new_ptr
                )
        if lab_old[q] != 0:
            lab_new[qn] = lab_old[q]
            pred_new[qn] = _new_id(pred_old[q], h, n1, dy, dx, n2, n_old_cubes, n_new_cubes, old_ptr, old_pair_cube,
                                   new_ptr)  # fmt: skip
    return True


@numba.njit(cache=True, nogil=True)
def _heap_of(old_heap, h, shape_old, offset, n2, old_ptr, old_pair_cube, new_ptr, near, lab, targets, tables):
    """The ids of the new search's first heap (the old heap's, the labelled vertices of old cubes in the ``near``
    columns, the labelled ``targets``) and their keys (label + new bound), unsorted, without an infinite bound; an id
    may come more than once, always with the same key."""
    m1, n1 = shape_old
    dy, dx = offset
    pair_cube, tower, bcol, btow, bcell = tables
    n_old_cubes = h * m1 * n1
    n_new_cubes = lab.size - pair_cube.size
    count = old_heap.size + targets.size
    for q in range(n_old_cubes):
        col = q // h
        if near[((col // n1) + dy) * n2 + col % n1 + dx]:
            count += 1 + old_ptr[q + 1] - old_ptr[q]
    ids = np.empty(count, dtype=np.int64)
    i = 0
    for v in old_heap:
        ids[i] = _new_id(v, h, n1, dy, dx, n2, n_old_cubes, n_new_cubes, old_ptr, old_pair_cube, new_ptr)
        i += 1
    for t in targets:
        ids[i] = t
        i += 1
    for q in range(n_old_cubes):
        col = q // h
        coln = ((col // n1) + dy) * n2 + col % n1 + dx
        if near[coln]:
            qn = coln * h + q % h
            ids[i] = qn
            i += 1
            for k in range(new_ptr[qn], new_ptr[qn] + old_ptr[q + 1] - old_ptr[q]):
                ids[i] = n_new_cubes + k
                i += 1
    keys = np.empty(ids.size)
    keep = np.zeros(ids.size, dtype=np.bool_)
    for i in range(ids.size):
        v = ids[i]
        if lab[v] == 0:
            continue
        if v < n_new_cubes:
            hv = bcell[v]
        else:
            k = v - n_new_cubes
            hv = bcol[pair_cube[k] // h] + (btow[tower[k]] if btow.size else 0.0)
        if hv < np.inf:
            keys[i] = distance(lab[v]) + hv
            keep[i] = True
    return ids[keep], keys[keep]


def carried_buffers(
    carry: SearchCarry,
    graph: CarriedGraph,
    start_flat: int,
    goal_flats: NDArray[np.int64],
    targets: NDArray[np.int64],
    bound: Bound,
    max_degree: int,
    fresh: SearchBuffers,
) -> tuple[SearchBuffers, int] | None:
    """The buffers and heap size of a search of ``graph`` that starts where ``carry``'s last search stopped (module
    docstring), or None when it cannot (then ``carry.resumed`` is False). ``targets``: the goals' column cubes;
    ``bound``: the new graph's A* bound; ``fresh``: unwritten zero-label buffers of the new graph
    ([`search_buffers`][bvlos.plan.search.search_buffers]), filled here (written in part when None is returned). The
    carried state is released either way."""
    kept, carry.kept, carry.resumed = carry.kept, None, False
    if kept is None:
        return None
    shape = graph.shape3d
    if kept.start != _framed(start_flat, shape, carry.offset) or kept.goals != tuple(
        _framed(int(g), shape, carry.offset) for g in goal_flats
    ):
        log.debug("search not carried over: another start or other goals")
        return None
    old = kept.tables
    h, m1, n1 = old.h, old.m, old.n
    h2, m2, n2 = graph.shape3d
    dy, dx = kept.offset[0] - carry.offset[0], kept.offset[1] - carry.offset[1]
    tmap = _tower_map(kept, carry.tower_keys)
    if (
        h2 != h
        or dy < 0
        or dx < 0
        or dy + m1 > m2
        or dx + n1 > n2
        or _rules(kept.moves) != _rules(graph.moves)
        or tmap is None
    ):
        log.debug("search not carried over: the old window, rules or towers are not the new one's")
        return None
    if kept.moves.terrain:  # over terrain the moves read each column's ground
        column_new = ((np.arange(m1)[:, None] + dy) * n2 + np.arange(n1)[None, :] + dx).reshape(-1)
        if not np.array_equal(graph.moves.ground[column_new], kept.moves.ground):
            log.debug("search not carried over: the ground differs")
            return None
    lab, pred = fresh.dist, fresh.pred
    changed = np.zeros(m2 * n2, dtype=np.bool_)
    t = graph.tables
    bounds = (kept.bound_column, kept.bound_tower, bound.column, bound.tower)
    if not _carry_labels(old, t, tmap, (dy, dx), kept.lab, kept.pred, lab, pred, bounds, changed):
        log.debug("search not carried over: the old graph is not part of the new one")
        return None
    near = ndimage.binary_dilation(changed.reshape(m2, n2), structure=np.ones((3, 3), dtype=bool)).reshape(-1)
    ids, key = _heap_of(
        kept.heap.astype(np.int64), h, (m1, n1), (dy, dx), n2, old.indptr, old.pair_cube, t.indptr, near, lab,
        targets.astype(np.int64), (t.pair_cube, t.tower, bound.column, bound.tower, bound.cell),
    )  # fmt: skip
    order = np.lexsort((ids, key))  # ascending (key, id): a valid heap
    ids, key = ids[order], key[order]
    once = np.ones(ids.size, dtype=np.bool_)  # an id's copies have one key, so they are neighbours here: keep one
    once[1:] = ids[1:] != ids[:-1]
    ids, key = ids[once], key[once]
    size = int(ids.size)
    hkey = np.empty(max(fresh.hkey.size, 2 * size + max_degree + 1))
    hid = np.empty(hkey.size, dtype=fresh.hid.dtype)
    hkey[:size], hid[:size] = key, ids
    carry.resumed = True
    return fresh._replace(hkey=hkey, hid=hid), size
