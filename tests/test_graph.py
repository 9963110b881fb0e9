"""The decoupled dependability graph (docs/model.md §5, the paper's Algorithm 1 and Figure 5).

Every expected value here is written out by hand or computed by oracle code in this file
(plain Python loops over cells, towers and neighbours, and the formulas of docs/model.md §3-§4
written with ``math``), never by the code under test. ``visible_pairs`` and
``link_reliability`` are only used, as ``bvlos.workflow.missions.build_area_graph`` uses them, to
produce the inputs of ``build_graph``; the oracles check them too.
"""

from __future__ import annotations

import itertools
import math

import numpy as np
import pytest

from bvlos.config.parameters import Objective
from bvlos.model.link import link_reliability, visible_pairs
from bvlos.plan.graph import build_graph
from oracles import ELL, oracle_link, oracle_safeness

PAPER = Objective()  # the paper preset: every factor weighted 1
OFFSETS = [d for d in itertools.product((-1, 0, 1), repeat=3) if d != (0, 0, 0)]


# --------------------------------------------------------------------------- oracles


def sees(x: int, y: int, z: int, towers: list[tuple[int, int]]) -> list[int]:
    """f_T(c): towers within Chebyshev distance z of the cell (docs/model.md §3)."""
    return [i for i, (xt, yt) in enumerate(towers) if abs(x - xt) <= z and abs(y - yt) <= z]


def free_cells(free: np.ndarray) -> list[tuple[int, int, int]]:
    h, m, n = free.shape
    return [(x, y, z) for z in range(1, h + 1) for y in range(m) for x in range(n) if free[z - 1, y, x]]


def oracle_edges(
    free: np.ndarray,
    towers: list[tuple[int, int]],
    safeness: np.ndarray,
    p_hsr: float = 0.5,
    k: tuple[float, float, float] = (1.0, 1.0, 1.0),
) -> dict[tuple, float]:
    """Every edge of Algorithm 1 with its weight, labelled ('c', xyz) / ('p', xyz, tower).

    k = (k_GS, k_LR, k_HSR); edges of probability 0 are left out.
    """
    k_gs, k_lr, k_hsr = k
    h, m, n = free.shape
    edges: dict[tuple, float] = {}
    cells = free_cells(free)
    for c in cells:
        for t in sees(*c, towers):
            if p_hsr > 0:
                edges[(("c", c), ("p", c, t))] = k_hsr * -math.log(p_hsr)
            edges[(("p", c, t), ("c", c))] = 0.0
    for c in cells:
        for dx, dy, dz in OFFSETS:
            c2 = (c[0] + dx, c[1] + dy, c[2] + dz)
            if not (0 <= c2[0] < n and 0 <= c2[1] < m and 1 <= c2[2] <= h) or not free[c2[2] - 1, c2[1], c2[0]]:
                continue
            for t in set(sees(*c, towers)) & set(sees(*c2, towers)):
                link = oracle_link(*c2, *towers[t])
                gs = float(safeness[c2[2] - 1, c2[1], c2[0]])
                if link * gs > 0:
                    edges[(("p", c, t), ("p", c2, t))] = k_gs * -math.log(gs) + k_lr * -math.log(link)
    return edges


# --------------------------------------------------------------------------- helpers


def make_graph(
    free: np.ndarray,
    towers: list[tuple[int, int]],
    safeness: np.ndarray,
    p_hsr: float = 0.5,
    objective: Objective = PAPER,
):
    """Wire the inputs as bvlos.workflow.missions.build_area_graph does."""
    h, m, n = free.shape
    tc = np.array([t[0] for t in towers], dtype=np.int64)
    tr = np.array([t[1] for t in towers], dtype=np.int64)
    cell, tower = visible_pairs(free, tc, tr)
    x, y, z = cell % n, (cell // n) % m, cell // (m * n) + 1
    link = link_reliability(x - tc[tower], y - tr[tower], z, ELL)
    return build_graph((h, m, n), cell, tower, link, safeness, handover_success=p_hsr, objective=objective)


def labels(graph) -> list[tuple]:
    """Oracle label of every vertex of ``graph``, decoded from its tables (docstring numbering)."""
    h, m, n = graph.shape3d

    def xyz(flat: int) -> tuple[int, int, int]:
        return (flat % n, (flat // n) % m, flat // (m * n) + 1)

    out = [("c", xyz(int(f))) for f in graph.cells]
    out += [
        ("p", xyz(int(graph.cells[c])), int(t)) for c, t in zip(graph.pair_cell_vertex, graph.pair_tower, strict=True)
    ]
    return out


def graph_edges(graph) -> dict[tuple, float]:
    """Stored CSR entries (explicit zeros included) as {(label, label): weight}."""
    lab = labels(graph)
    coo = graph.matrix.tocoo()
    return {(lab[int(r)], lab[int(c)]): float(w) for r, c, w in zip(coo.row, coo.col, coo.data, strict=True)}


def random_box(seed: int):
    """A small random box: n, m in 3..6, h in 1..3, ~20% blocked cubes, 1..5 towers (some just outside)."""
    rng = np.random.default_rng(seed)
    n, m, h = int(rng.integers(3, 7)), int(rng.integers(3, 7)), int(rng.integers(1, 4))
    free = rng.random((h, m, n)) > 0.2
    n_towers = int(rng.integers(1, 6))
    spots = [(x, y) for x in range(-1, n + 1) for y in range(-1, m + 1)]
    towers = [spots[i] for i in rng.choice(len(spots), size=n_towers, replace=False)]
    residents = rng.integers(0, 50, size=(m, n)).astype(float) * (rng.random((m, n)) < 0.5)
    return free, [(int(a), int(b)) for a, b in towers], oracle_safeness(residents, h)


# --------------------------------------------------------------------------- tests


def test_oracle_link_matches_model_worked_examples():
    """The test's own L formula reproduces docs/model.md §8 (so the oracle itself is right)."""
    for (x, y, z), expected in [
        ((2, 2, 1), 0.999975),
        ((2, 2, 3), 0.249994),
        ((3, 2, 1), 0.967692),
        ((4, 4, 2), 0.095908),
        ((0, 2, 4), 0.076789),
    ]:
        assert oracle_link(x, y, z, 2, 2) == pytest.approx(expected, abs=1e-6)


# Figure 5: h = 1, a 5 x 5 ground grid with only (2,3) yellow, (3,3) blue and (3,2) red free.
# Towers: t_a = (2,4), t_b = (2,2), t_c = (4,2). At h = 1 a cell sees the towers within
# Chebyshev distance 1, so
#   (2,3) sees t_a, t_b          (t_c is 2 columns away), as the paper says;
#   (3,3) sees t_a, t_b, t_c     as the paper says;
#   (3,2) sees t_b, t_c          (t_a is 2 rows away): "the same construction repeated".
FIG5_TOWERS = [(2, 4), (2, 2), (4, 2)]
FIG5_CELLS = [(2, 3), (3, 3), (3, 2)]


def fig5_free() -> np.ndarray:
    free = np.zeros((1, 5, 5), dtype=bool)
    for x, y in FIG5_CELLS:
        free[0, y, x] = True
    return free


def test_figure5_visible_pairs():
    free = fig5_free()
    cell, tower = visible_pairs(free, [2, 2, 4], [4, 2, 2])
    # flat = y*5 + x: (3,2) -> 13, (2,3) -> 17, (3,3) -> 18; a=0, b=1, c=2
    assert cell.tolist() == [13, 13, 17, 17, 18, 18, 18]
    assert tower.tolist() == [1, 2, 0, 1, 0, 1, 2]


def test_figure5_counts_and_edges():
    free = fig5_free()
    graph = make_graph(free, FIG5_TOWERS, np.ones((1, 5, 5)))
    # |V| = 3 cell vertices + (2 + 3 + 2) pair vertices = 10
    assert graph.n_vertices == 10
    assert graph.n_cells == 3
    # |E| = intra 2*7 = 14
    #     + inter: (2,3)-(3,3) share {a, b}: 4; (3,3)-(3,2) share {b, c}: 4;
    #              (2,3)-(3,2) (diagonal neighbours) share {b}: 2   -> 10
    #     = 24
    assert graph.n_edges == 24
    # vertex numbering: cells by flat index, then pairs sorted by cell then tower
    assert graph.cells.tolist() == [13, 17, 18]
    assert graph.pair_cell_vertex.tolist() == [0, 0, 1, 1, 2, 2, 2]
    assert graph.pair_tower.tolist() == [1, 2, 0, 1, 0, 1, 2]

    A, B, C = 0, 1, 2
    Y, Bl, R = (2, 3, 1), (3, 3, 1), (3, 2, 1)  # yellow, blue, red
    pairs = [(Y, A), (Y, B), (Bl, A), (Bl, B), (Bl, C), (R, B), (R, C)]
    inter = [(Y, Bl, A), (Y, Bl, B), (Bl, R, B), (Bl, R, C), (Y, R, B)]
    expected = set()
    for c, t in pairs:
        expected |= {(("c", c), ("p", c, t)), (("p", c, t), ("c", c))}
    for c, c2, t in inter:
        expected |= {(("p", c, t), ("p", c2, t)), (("p", c2, t), ("p", c, t))}
    assert len(expected) == 24
    edges = graph_edges(graph)
    assert set(edges) == expected

    for (u, v), w in edges.items():
        if u[0] == "p" and v[0] == "c":
            assert w == 0.0  # v_c^t -> v_c: exactly 0
        elif u[0] == "c":
            assert w == pytest.approx(-math.log(0.5), rel=1e-14)  # v_c -> v_c^t: -ln 1/2
        else:
            _, c2, t = v
            assert w == pytest.approx(-math.log(oracle_link(*c2, *FIG5_TOWERS[t])), rel=1e-12)
    # e.g. v_(2,3)^a -> v_(3,3)^a: (3,3) is diagonal to t_a at (2,4): theta = atan(1/sqrt 2), P_norm = 1/2
    theta = math.degrees(math.atan(1 / math.sqrt(2)))
    hand = 0.5 / (1 + 9.61 * math.exp(-0.16 * (theta - 9.61)))
    assert edges[(("p", Y, A), ("p", Bl, A))] == pytest.approx(-math.log(hand), rel=1e-12)


def test_figure5_down_edges_are_explicit_zeros_in_csr():
    graph = make_graph(fig5_free(), FIG5_TOWERS, np.ones((1, 5, 5)))
    mat = graph.matrix
    c = graph.n_cells
    stored_zero = 0
    for row in range(mat.shape[0]):
        cols = mat.indices[mat.indptr[row] : mat.indptr[row + 1]]
        vals = mat.data[mat.indptr[row] : mat.indptr[row + 1]]
        for col, val in zip(cols, vals, strict=True):
            if val == 0.0:
                stored_zero += 1
                assert row >= c and col == graph.pair_cell_vertex[row - c]  # only down edges weigh 0
    assert stored_zero == 7  # one per pair vertex
    for j in range(graph.pair_cell_vertex.size):
        row = c + j
        cols = mat.indices[mat.indptr[row] : mat.indptr[row + 1]].tolist()
        assert int(graph.pair_cell_vertex[j]) in cols  # stored, not an implicit zero
        assert mat[row, int(graph.pair_cell_vertex[j])] == 0.0
        assert mat[int(graph.pair_cell_vertex[j]), row] == pytest.approx(math.log(2.0), rel=1e-14)
    # an implicit (absent) entry is not an edge: there is no v_c -> v_c' edge
    assert mat[0, 1] == 0.0 and 1 not in mat.indices[mat.indptr[0] : mat.indptr[1]].tolist()


SEEDS = list(range(12))


@pytest.mark.parametrize("seed", SEEDS)
def test_random_box_counts_bound_and_exact(seed):
    free, towers, safeness = random_box(seed)
    h, m, n = free.shape
    graph = make_graph(free, towers, safeness)

    # the paper's bound (docs/model.md §7), |T_i| = (1+2i)^2 as written ...
    t_paper = [(1 + 2 * i) ** 2 for i in range(1, h + 1)]
    assert graph.n_vertices <= n * m * h + sum(t * n * m for t in t_paper)
    assert graph.n_edges <= 2 * sum(t * n * m for t in t_paper) + 2 * sum(26 * t * n * m for t in t_paper)
    # ... and with |T_i| capped by the number of towers
    t_cap = [min(t, len(towers)) for t in t_paper]
    assert graph.n_vertices <= n * m * h + sum(t * n * m for t in t_cap)
    assert graph.n_edges <= 2 * sum(t * n * m for t in t_cap) + 2 * sum(26 * t * n * m for t in t_cap)

    # exact counts by brute-force enumeration
    cells = free_cells(free)
    n_pairs = sum(len(sees(*c, towers)) for c in cells)
    covered = sum(1 for c in cells if sees(*c, towers))
    n_inter = 0
    for c in cells:
        for dx, dy, dz in OFFSETS:
            c2 = (c[0] + dx, c[1] + dy, c[2] + dz)
            if 0 <= c2[0] < n and 0 <= c2[1] < m and 1 <= c2[2] <= h and free[c2[2] - 1, c2[1], c2[0]]:
                n_inter += len(set(sees(*c, towers)) & set(sees(*c2, towers)))
    # graph.py keeps a cell vertex only for free cells that see a tower: a free cell with no
    # tower has no edge at all (docs/model.md §5 lists it, isolated; it can be on no route).
    assert graph.n_cells == covered
    assert graph.n_vertices == covered + n_pairs
    assert graph.n_edges == 2 * n_pairs + n_inter


@pytest.mark.parametrize("seed", SEEDS)
def test_random_box_edges_and_weights_match_algorithm1(seed):
    free, towers, safeness = random_box(seed)
    graph = make_graph(free, towers, safeness)
    got = graph_edges(graph)
    want = oracle_edges(free, towers, safeness)
    assert set(got) == set(want)
    for e, w in want.items():
        assert got[e] == pytest.approx(w, rel=1e-9, abs=1e-15)
    # the tables explain the vertices
    h, m, n = free.shape
    for j, (c, t) in enumerate(zip(graph.pair_cell_vertex, graph.pair_tower, strict=True)):
        flat = int(graph.cells[c])
        x, y, z = flat % n, (flat // n) % m, flat // (m * n) + 1
        assert graph.link[j] == pytest.approx(oracle_link(x, y, z, *towers[t]), rel=1e-12)
        assert graph.safeness[c] == safeness[z - 1, y, x]


@pytest.mark.parametrize("seed", [0, 3, 7])
def test_objective_weights_scale_each_factor(seed):
    free, towers, safeness = random_box(seed)
    safeness = np.clip(safeness - 0.1 * np.random.default_rng(seed).random(safeness.shape), 0.5, 1.0)
    k = (0.3, 2.0, 0.7)
    graph = make_graph(free, towers, safeness, objective=Objective(*k))
    got = graph_edges(graph)
    want = oracle_edges(free, towers, safeness, k=k)
    assert set(got) == set(want)
    for e, w in want.items():
        assert got[e] == pytest.approx(w, rel=1e-9, abs=1e-15)


@pytest.mark.parametrize(
    "objective",
    [
        Objective(ground_safeness=0),
        Objective(link_reliability=0, handover=0),
        Objective(ground_safeness=0, link_reliability=0),
    ],
)
def test_special_objectives_keep_every_edge_and_zero_weights(objective):
    """A factor weighted 0 contributes exactly 0, yet no edge disappears."""
    free, towers, safeness = random_box(5)
    k = (objective.ground_safeness, objective.link_reliability, objective.handover)
    graph = make_graph(free, towers, safeness, objective=objective)
    got = graph_edges(graph)
    want = oracle_edges(free, towers, safeness, k=k)
    assert set(got) == set(want)
    assert graph.n_edges == make_graph(free, towers, safeness).n_edges
    for e, w in want.items():
        assert got[e] == pytest.approx(w, rel=1e-9, abs=1e-15)
        if w == 0.0:
            assert got[e] == 0.0


def test_zero_probability_edges_are_left_out():
    """P_GS(c') = 0 removes the inter-edges into c'; P_HSR = 0 removes the up edges."""
    free = np.ones((1, 3, 3), dtype=bool)
    towers = [(1, 1)]
    safeness = np.ones((1, 3, 3))
    safeness[0, 1, 2] = 0.0  # cell (2,1)
    graph = make_graph(free, towers, safeness)
    edges = graph_edges(graph)
    assert set(edges) == set(oracle_edges(free, towers, safeness))
    into = [e for e in edges if e[1] == ("p", (2, 1, 1), 0)]
    assert into == [(("c", (2, 1, 1)), ("p", (2, 1, 1), 0))]  # only the up edge
    assert (("p", (2, 1, 1), 0), ("p", (1, 1, 1), 0)) in edges  # leaving it is fine
    # 9 pairs: 18 intra; king graph on 3x3: 40 ordered neighbour pairs, 5 of them into (2,1)
    assert graph.n_edges == 18 + 40 - 5

    graph = make_graph(free, towers, np.ones((1, 3, 3)), p_hsr=0.0)
    edges = graph_edges(graph)
    assert not any(u[0] == "c" for u, _ in edges)
    assert graph.n_edges == 9 + 40


def test_towers_outside_the_box_serve_the_cells_near_the_edge():
    free = np.ones((2, 3, 3), dtype=bool)
    towers = [(-2, 1), (5, 5)]  # (-2,1) reaches column 0 at level 2 only; (5,5) reaches nothing
    graph = make_graph(free, towers, np.ones((2, 3, 3)))
    got = graph_edges(graph)
    assert set(got) == set(oracle_edges(free, towers, np.ones((2, 3, 3))))
    h, m, n = graph.shape3d
    assert sorted((int(f) % n, (int(f) // n) % m, int(f) // (m * n) + 1) for f in graph.cells) == [
        (0, 0, 2),
        (0, 1, 2),
        (0, 2, 2),
    ]
    assert graph.pair_tower.tolist() == [0, 0, 0]
    assert graph.n_edges == 2 * 3 + 4  # (0,0)-(0,1) and (0,1)-(0,2) at level 2, both ways


def test_empty_graph_when_no_tower_is_visible():
    free = np.ones((1, 3, 3), dtype=bool)
    graph = make_graph(free, [(10, 10)], np.ones((1, 3, 3)))
    assert graph.n_vertices == 0 and graph.n_edges == 0
    assert graph.cell_vertex(0) is None
