"""The decoupled dependability graph of the paper's Algorithm 1 (MODEL.md §5), as CSR.

Vertex numbering
----------------
- ``0 .. C-1``: the cell vertices ``v_c``, one per free cell that sees at least one tower,
  in increasing flat index ``(z-1)·m·n + y·n + x`` (``DependabilityGraph.cells``);
- ``C .. C+P-1``: the pair vertices ``v_c^t``, one per (cell, visible tower), sorted by cell
  then tower (``pair_cell`` gives the cell vertex, ``pair_tower`` the tower index).

Edges (directed, weight ``-ln P`` scaled by the objective weights)
------------------------------------------------------------------
- intra up ``v_c -> v_c^t``: ``P = P_HSR`` (attach or hand over), weight ``k_HSR·(-ln P_HSR)``;
- intra down ``v_c^t -> v_c``: ``P = 1``, weight exactly 0, stored as an explicit zero;
- inter ``v_c^t -> v_c'^t`` for 26-neighbours c, c' that both see t:
  ``P = L(c',t)·P_GS(c')``, weight ``k_GS·(-ln P_GS(c')) + k_LR·(-ln L(c',t))``.

Edges whose probability is 0 are left out.
"""

from __future__ import annotations

import logging
from dataclasses import dataclass

import numpy as np
import scipy.sparse as sp
from numpy.typing import NDArray

from bvlos.config.parameters import Objective

log = logging.getLogger(__name__)

#: The 26 neighbour offsets (dz, dy, dx), every coordinate within 1, not all 0.
NEIGHBOUR_OFFSETS: NDArray[np.int64] = np.array(
    [(dz, dy, dx) for dz in (-1, 0, 1) for dy in (-1, 0, 1) for dx in (-1, 0, 1) if (dz, dy, dx) != (0, 0, 0)],
    dtype=np.int64,
)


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
    pair_cell, pair_tower
        int64 (P,): cell vertex and tower index of pair vertex ``C + j``.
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
    pair_cell: NDArray[np.int64]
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


def _neg_log(p: NDArray[np.float64], k: float) -> NDArray[np.float64]:
    """k·(-ln p) for p in (0, 1]; exactly 0 when k = 0."""
    if k == 0:
        return np.zeros_like(p)
    return k * -np.log(p)


def build_graph(
    shape3d: tuple[int, int, int],
    pair_cell_flat: NDArray[np.int64],
    pair_tower: NDArray[np.int64],
    link: NDArray[np.float64],
    safeness: NDArray[np.float64],
    handover_success: float | NDArray[np.float64] = 0.5,
    objective: Objective = Objective(),
) -> DependabilityGraph:
    """Build the decoupled dependability graph.

    Parameters
    ----------
    shape3d
        (h, m, n) of the box.
    pair_cell_flat, pair_tower
        int64 (P,): the (free cell, visible tower) pairs, sorted by cell then tower, as
        :func:`bvlos.model.link.visible_pairs` returns them.
    link
        float64 (P,): L(c, t) of each pair.
    safeness
        float64, shape (h, m, n): P_GS of every cube.
    handover_success
        P_HSR, a constant or float64 (P,) per target pair.
    objective
        weights of the three factors.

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
    cells, pair_cell = np.unique(pair_cell_flat, return_inverse=True)
    n_cells = cells.size
    cell_safeness = np.asarray(safeness, dtype=float).reshape(-1)[cells]
    p_hsr = np.broadcast_to(np.asarray(handover_success, dtype=float), (n_pairs,)).copy()
    link = np.asarray(link, dtype=float)

    # inter-edges v_c^t -> v_c'^t carry the destination pair's probability
    p_dest = link * cell_safeness[pair_cell]
    ok = p_dest > 0
    w_dest = np.full(n_pairs, np.inf)
    w_dest[ok] = _neg_log(cell_safeness[pair_cell][ok], objective.ground_safeness) + _neg_log(
        link[ok], objective.link_reliability
    )
    moves = _inter_edges(shape3d, pair_cell_flat, pair_tower, ok)

    # CSR rows: cell vertices (up-edges to their pairs), then pair vertices (down-edge, moves)
    n_vertices = n_cells + n_pairs
    up = p_hsr > 0
    up_count = np.bincount(pair_cell[up], minlength=n_cells)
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
    data[:up_end] = _neg_log(p_hsr[up], objective.handover)
    slot = indptr[n_cells:-1].copy()
    indices[slot] = pair_cell
    data[slot] = 0.0  # the down-edges v_c^t -> v_c: explicit zeros, kept as edges
    slot += 1
    for src, dst in moves:
        indices[slot[src]] = n_cells + dst
        data[slot[src]] = w_dest[dst]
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
        pair_cell=pair_cell.astype(np.int64),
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
) -> list[tuple[NDArray[np.intp], NDArray[np.intp]]]:
    """(source pair, target pair) index arrays, one per neighbour offset, for the moves
    between 26-neighbour cells that see the same tower; targets must satisfy ``target_ok``.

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
    for dz, dy, dx in NEIGHBOUR_OFFSETS:
        inside = (x + dx >= 0) & (x + dx < n) & (y + dy >= 0) & (y + dy < m) & (z + dz >= 0) & (z + dz < h)
        src = np.flatnonzero(inside)
        nkey = keys[src] + ((dz * m + dy) * n + dx) * n_towers
        pos = np.searchsorted(keys, nkey)
        pos[pos == n_pairs] = 0
        hit = (keys[pos] == nkey) & target_ok[pos]
        out.append((src[hit], pos[hit]))
    return out
