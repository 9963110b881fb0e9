"""The decoupled dependability graph of the paper's Algorithm 1 ([model §5][model-graph]), as CSR.

Vertex numbering
----------------
- ``0 .. C-1``: the cell vertices ``v_c``, one per free cell that sees at least one tower,
  in increasing flat index ``(z-1)·m·n + y·n + x`` (``DependabilityGraph.cells``);
- ``C .. C+P-1``: the pair vertices ``v_c^t``, one per (cell, visible tower), sorted by cell
  then tower (``pair_cell_vertex`` gives the cell vertex, ``pair_tower`` the tower index).

Edges (directed, weight ``-ln P`` scaled by the objective weights)
------------------------------------------------------------------
- intra up ``v_c -> v_c^t``: ``P = P_HSR`` (attach or hand over), weight ``k_HSR·(-ln P_HSR)``;
- intra down ``v_c^t -> v_c``: ``P = 1``, weight exactly 0, stored as an explicit zero;
- inter ``v_c^t -> v_c'^t`` for 26-neighbours c, c' that both see t:
  ``P = L(c',t)·P_GS(c')``, weight ``k_GS·(-ln P_GS(c')) + k_LR·(-ln L(c',t))``.

Edges whose probability is 0 are left out.

Flight rules ([model §9][model-flight], optional; ``rules`` and ``free`` of
[`build_graph`][bvlos.plan.graph.build_graph])
----------------------------------------------------------------------------------
- without corner cutting, a move (dx, dy, dz) from cube (x, y, z) exists only if every cube of
  the block {x, x+dx} × {y, y+dy} × {z, z+dz} is free;
- flight costs add ``distance_per_km × (3D centre distance, km) + climb_per_100m × max(0, dz)·ℓ/100``
  to the weight of each inter-edge (never to the probabilities).
"""

from __future__ import annotations

import logging
import math
from dataclasses import dataclass

import numba
import numpy as np
import scipy.sparse as sp
from numpy.typing import NDArray

from bvlos.config.parameters import Objective
from bvlos.plan.moves import (
    BLOCK_OFFSETS,
    BLOCK_PTR,
    NEIGHBOUR_OFFSETS,
    FlightRules,
    flight_costs,
    terrain_flight_costs,
)

log = logging.getLogger(__name__)


@dataclass(frozen=True)
class DependabilityGraph:
    """The graph and the tables that explain its vertices; see the module docstring.

    Attributes
    ----------
    matrix
        csr_array float64, shape (V, V): edge weights, explicit zeros are edges.
    shape3d
        (h, m, n) of the box.
    cells
        int64 (C,): flat index of each cell vertex.
    pair_cell_vertex, pair_tower
        int64 (P,): the cell vertex (an index into ``cells``, not a flat index) and the tower index
        of pair vertex ``C + j``.
    link
        float64 (P,): L(c, t) of each pair.
    safeness
        float64 (C,): P_GS of each cell vertex.
    handover_success
        float64 (P,): P_HSR of the up edge into each pair.
    """

    matrix: sp.csr_array
    shape3d: tuple[int, int, int]
    cells: NDArray[np.int64]
    pair_cell_vertex: NDArray[np.int64]
    pair_tower: NDArray[np.int64]
    link: NDArray[np.float64]
    safeness: NDArray[np.float64]
    handover_success: NDArray[np.float64]

    @property
    def n_cells(self) -> int:
        return int(self.cells.size)

    @property
    def n_vertices(self) -> int:
        return int(self.matrix.shape[0])

    @property
    def n_edges(self) -> int:
        return int(self.matrix.nnz)

    def cell_vertex(self, flat: int) -> int | None:
        """Vertex of the cell with flat index ``flat``, or None when it sees no tower or is blocked."""
        i = int(np.searchsorted(self.cells, flat))
        return i if i < self.cells.size and self.cells[i] == flat else None

    def cell_xyz(self, vertex: NDArray[np.int64]) -> NDArray[np.int64]:
        """(k, 3) array of (x, y, z) of cell vertices (z from 1)."""
        h, m, n = self.shape3d
        flat = self.cells[np.asarray(vertex)]
        return np.stack([flat % n, (flat // n) % m, flat // (m * n) + 1], axis=-1)


def pair_weights(
    pair_safeness: NDArray[np.float64], link: NDArray[np.float64], p_hsr: NDArray[np.float64], objective: Objective
) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """Weights of the up-edge into each pair and of a move into each pair (inf: no edge).

    Both searches (this CSR graph and [`bvlos.plan.search`][bvlos.plan.search]) take their weights from here, so
    that they are bit-identical. All arrays float64 (P,); the move weight excludes flight costs:
    ``w_up = k_HSR·(-ln P_HSR)`` (inf when P_HSR = 0), ``w_move = k_GS·(-ln P_GS) + k_LR·(-ln L)``
    (inf when P_GS·L = 0), a term exactly 0 when its k is 0. Compiled, without temporaries.
    """
    safe, lr, hsr = (np.ascontiguousarray(a, dtype=np.float64) for a in (pair_safeness, link, p_hsr))
    w_up, w_move = np.empty(safe.size), np.empty(safe.size)
    k = objective
    _pair_weights(safe, lr, hsr, float(k.ground_safeness), float(k.link_reliability), float(k.handover), w_up, w_move)
    return w_up, w_move


@numba.njit(cache=True, inline="always")
def up_weight(p_hsr, k_hsr):
    """Weight of an up-edge: ``k_HSR·(-ln P_HSR)``, inf when P_HSR = 0, exactly 0 when k_HSR = 0."""
    if p_hsr > 0:
        return 0.0 if k_hsr == 0 else k_hsr * -math.log(p_hsr)
    return np.inf


@numba.njit(cache=True, inline="always")
def move_weight(safe, link, k_gs, k_lr):
    """Weight of a move into a pair, without flight costs: ``k_GS·(-ln P_GS) + k_LR·(-ln L)``, inf when
    P_GS·L = 0, a term exactly 0 when its k is 0."""
    if link * safe > 0:
        w_gs = 0.0 if k_gs == 0 else k_gs * -math.log(safe)
        w_lr = 0.0 if k_lr == 0 else k_lr * -math.log(link)
        return w_gs + w_lr
    return np.inf


@numba.njit(cache=True)
def _pair_weights(safe, link, p_hsr, k_gs, k_lr, k_hsr, w_up, w_move):
    for i in range(safe.size):
        w_up[i] = up_weight(p_hsr[i], k_hsr)
        w_move[i] = move_weight(safe[i], link[i], k_gs, k_lr)


def build_graph(
    shape3d: tuple[int, int, int],
    pair_cell_flat: NDArray[np.int64],
    pair_tower: NDArray[np.int64],
    link: NDArray[np.float64],
    safeness: NDArray[np.float64],
    handover_success: float | NDArray[np.float64] = 0.5,
    objective: Objective = Objective(),
    *,
    free: NDArray[np.bool_] | None = None,
    rules: FlightRules | None = None,
    cell_size: float | None = None,
    ground: NDArray[np.float64] | None = None,
) -> DependabilityGraph:
    """Build the decoupled dependability graph.

    Parameters
    ----------
    shape3d
        (h, m, n) of the box.
    pair_cell_flat, pair_tower
        int64 (P,): the (free cell, visible tower) pairs, sorted by cell then tower, as
        [`bvlos.model.link.visible_pairs`][bvlos.model.link.visible_pairs] returns them.
    link
        float64 (P,): L(c, t) of each pair.
    safeness
        float64, shape (h, m, n): P_GS of every cube.
    handover_success
        P_HSR, a constant or float64 (P,) per target pair.
    objective
        weights of the three factors.
    free
        bool, shape (h, m, n): the free cubes; needed when ``rules.corner_cutting`` is False.
        Every pair must lie on a free cube.
    rules
        [`bvlos.plan.moves.FlightRules`][bvlos.plan.moves.FlightRules] ([model §9][model-flight]); None, the paper
        preset, adds nothing.
    cell_size
        ℓ in metres; needed when the rules have flight costs.
    ground
        float64 (m, n): each column's ground in metres over terrain (None: flat): flight costs then take each move's
        physical climb ([`bvlos.plan.moves.terrain_flight_cost`][bvlos.plan.moves.terrain_flight_cost]).

    Notes
    -----
    Vectorised: one pass over the pairs per neighbour offset (26 in all), with a binary
    search of sorted keys; the CSR arrays are filled in place (no COO intermediate), with
    int32 indices while they fit. Memory: about 12 bytes per edge plus O(P) per pass.
    """
    h, m, n = shape3d
    pair_cell_flat = np.asarray(pair_cell_flat, dtype=np.int64)
    pair_tower = np.asarray(pair_tower, dtype=np.int64)
    n_pairs = pair_cell_flat.size
    cells, pair_vertex = np.unique(pair_cell_flat, return_inverse=True)
    n_cells = cells.size
    cell_safeness = np.asarray(safeness, dtype=float).reshape(-1)[cells]
    p_hsr = np.broadcast_to(np.asarray(handover_success, dtype=float), (n_pairs,)).copy()
    link = np.asarray(link, dtype=float)
    free_flat = None
    if free is not None:
        free_flat = np.asarray(free).reshape(-1)
        if np.shape(free) != (h, m, n) or free_flat.dtype != np.bool_:
            raise ValueError(f"free must be a bool array of shape {(h, m, n)}, not {np.shape(free)} {free_flat.dtype}")
        if not free_flat[pair_cell_flat].all():
            raise ValueError("every (cell, tower) pair must lie on a free cube")
    no_corner_cutting = rules is not None and not rules.corner_cutting
    if no_corner_cutting and free_flat is None:
        raise ValueError("rules.corner_cutting=False needs the free mask (free=...)")
    flight = flight_costs(rules, cell_size)

    # inter-edges v_c^t -> v_c'^t carry the destination pair's probability
    w_up, w_dest = pair_weights(cell_safeness[pair_vertex], link, p_hsr, objective)
    ok = np.isfinite(w_dest)
    moves = _inter_edges(shape3d, pair_cell_flat, pair_tower, ok, free_flat if no_corner_cutting else None)

    # CSR rows: cell vertices (up-edges to their pairs), then pair vertices (down-edge, moves)
    n_vertices = n_cells + n_pairs
    up = p_hsr > 0
    up_count = np.bincount(pair_vertex[up], minlength=n_cells)
    move_count = np.zeros(n_pairs, dtype=np.int64)
    for src, _ in moves:
        move_count[src] += 1  # each source appears once per offset
    row_count = np.concatenate([up_count, 1 + move_count])
    indptr = np.zeros(n_vertices + 1, dtype=np.int64)
    np.cumsum(row_count, out=indptr[1:])
    n_edges = int(indptr[-1])
    itype = np.int32 if max(n_vertices, n_edges) < 2**31 - 1 else np.int64
    indices = np.empty(n_edges, dtype=itype)
    data = np.empty(n_edges, dtype=np.float64)
    up_end = indptr[n_cells]
    indices[:up_end] = n_cells + np.flatnonzero(up)  # pairs are sorted by cell, so rows are contiguous
    data[:up_end] = w_up[up]
    slot = indptr[n_cells:-1].copy()
    indices[slot] = pair_vertex
    data[slot] = 0.0  # the down-edges v_c^t -> v_c: explicit zeros, kept as edges
    slot += 1
    ground_flat = None if ground is None else np.asarray(ground, dtype=np.float64).reshape(-1)
    for o, (src, dst) in enumerate(moves):
        indices[slot[src]] = n_cells + dst
        if flight is None:
            data[slot[src]] = w_dest[dst]
        elif ground is None:
            data[slot[src]] = w_dest[dst] + flight[o]
        else:
            assert rules is not None and cell_size is not None and ground_flat is not None
            rise = ground_flat[pair_cell_flat[dst] % (m * n)] - ground_flat[pair_cell_flat[src] % (m * n)]
            dz, dy, dx = NEIGHBOUR_OFFSETS[o]
            data[slot[src]] = w_dest[dst] + terrain_flight_costs(
                dz, dy, dx, rise, float(cell_size), float(rules.distance_per_km), float(rules.climb_per_100m)
            )
        slot[src] += 1
    matrix = sp.csr_array((data, indices, indptr.astype(itype)), shape=(n_vertices, n_vertices))
    log.info(
        "dependability graph: %s vertices (%s cells, %s cell-tower pairs), %s edges",
        f"{n_vertices:,}",
        f"{n_cells:,}",
        f"{n_pairs:,}",
        f"{matrix.nnz:,}",
    )
    return DependabilityGraph(
        matrix=matrix,
        shape3d=(h, m, n),
        cells=cells,
        pair_cell_vertex=pair_vertex.astype(np.int64),
        pair_tower=pair_tower,
        link=link,
        safeness=cell_safeness,
        handover_success=p_hsr,
    )


def _inter_edges(
    shape3d: tuple[int, int, int],
    pair_cell_flat: NDArray[np.int64],
    pair_tower: NDArray[np.int64],
    target_ok: NDArray[np.bool_],
    block_free: NDArray[np.bool_] | None = None,
) -> list[tuple[NDArray[np.intp], NDArray[np.intp]]]:
    """(source pair, target pair) index arrays, one per neighbour offset, for the moves
    between 26-neighbour cells that see the same tower; targets must satisfy ``target_ok``.
    With ``block_free`` (bool (h·m·n,)), a move also needs every cube of its block free
    (no corner cutting).

    Each offset's sources are distinct and increasing. The lookup is a binary search of
    ``flat·T + t`` keys, which the sorted pairs already are in order.
    """
    h, m, n = shape3d
    n_pairs = pair_cell_flat.size
    if n_pairs == 0:
        return []
    n_towers = int(pair_tower.max()) + 1
    keys = pair_cell_flat * n_towers + pair_tower
    x = pair_cell_flat % n
    y = (pair_cell_flat // n) % m
    z = pair_cell_flat // (m * n)
    out = []
    for o, (dz, dy, dx) in enumerate(NEIGHBOUR_OFFSETS):
        inside = (x + dx >= 0) & (x + dx < n) & (y + dy >= 0) & (y + dy < m) & (z + dz >= 0) & (z + dz < h)
        src = np.flatnonzero(inside)
        nkey = keys[src] + ((dz * m + dy) * n + dx) * n_towers
        pos = np.searchsorted(keys, nkey)
        pos[pos == n_pairs] = 0
        hit = (keys[pos] == nkey) & target_ok[pos]
        if block_free is not None:
            for bz, by, bx in BLOCK_OFFSETS[BLOCK_PTR[o] : BLOCK_PTR[o + 1]]:
                hit &= block_free[pair_cell_flat[src] + (bz * m + by) * n + bx]
        out.append((src[hit], pos[hit]))
    return out
