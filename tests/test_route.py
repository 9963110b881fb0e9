"""The Maximum Path Dependability Problem (docs/model.md §6-§7): solve_route against oracles.

Oracles in this file, all independent of the code under test:
- the decoupled graph of Algorithm 1 rebuilt with plain loops as a networkx DiGraph, solved by
  brute force over every simple path (tiny boxes only);
- the coupled graph of docs/model.md §7 (vertices (c, t), one edge per move and serving tower),
  solved with networkx Dijkstra;
- the dependability recomputed along the returned route from the layers, with the formulas of
  docs/model.md §3 (link) and §4 (ground risk) written here with ``math``.
"""

from __future__ import annotations

import itertools
import math

import networkx as nx
import numpy as np
import pytest

from bvlos.config.parameters import Objective
from bvlos.errors import NoRouteError
from bvlos.model.link import link_reliability, visible_pairs
from bvlos.plan.graph import build_graph
from bvlos.plan.route import Route, route_from_vertices, solve_route
from oracles import ELL, oracle_link, oracle_safeness

PAPER = Objective()  # the paper preset: every factor weighted 1
OFFSETS = [d for d in itertools.product((-1, 0, 1), repeat=3) if d != (0, 0, 0)]
#: a failure-prone drone, so that ground safeness visibly matters in the routes (per hour)
RISKY_RATE = 2000.0

COMMUNICATION_ONLY = Objective(ground_safeness=0)
GROUND_RISK_ONLY = Objective(link_reliability=0, handover=0)
HANDOVERS_ONLY = Objective(ground_safeness=0, link_reliability=0)
LINK_ONLY = Objective(ground_safeness=0, handover=0)


# --------------------------------------------------------------------------- oracles


def sees(c: tuple[int, int, int], towers: list[tuple[int, int]]) -> list[int]:
    x, y, z = c
    return [i for i, (xt, yt) in enumerate(towers) if abs(x - xt) <= z and abs(y - yt) <= z]


def free_cells(free: np.ndarray) -> list[tuple[int, int, int]]:
    h, m, n = free.shape
    return [(x, y, z) for z in range(1, h + 1) for y in range(m) for x in range(n) if free[z - 1, y, x]]


def neighbours(c: tuple[int, int, int], free: np.ndarray):
    h, m, n = free.shape
    for dx, dy, dz in OFFSETS:
        x, y, z = c[0] + dx, c[1] + dy, c[2] + dz
        if 0 <= x < n and 0 <= y < m and 1 <= z <= h and free[z - 1, y, x]:
            yield (x, y, z)


def gs(safeness: np.ndarray, c: tuple[int, int, int]) -> float:
    return float(safeness[c[2] - 1, c[1], c[0]])


def decoupled_nx(free, towers, safeness, p_hsr=0.5) -> nx.DiGraph:
    """Algorithm 1 with plain loops; edge attribute w = -ln P."""
    g = nx.DiGraph()
    for c in free_cells(free):
        for t in sees(c, towers):
            g.add_edge(("c", c), ("p", c, t), w=-math.log(p_hsr))
            g.add_edge(("p", c, t), ("c", c), w=0.0)
        for c2 in neighbours(c, free):
            for t in set(sees(c, towers)) & set(sees(c2, towers)):
                g.add_edge(("p", c, t), ("p", c2, t), w=-math.log(oracle_link(*c2, *towers[t]) * gs(safeness, c2)))
    return g


def coupled_nx(free, towers, safeness, start, goal, p_hsr=0.5) -> nx.DiGraph:
    """The coupled graph of docs/model.md §7, plus 'S' (½ first attachment) and 'G' (free arrival)."""
    g = nx.DiGraph()
    for c in free_cells(free):
        for t in sees(c, towers):
            g.add_node(("q", c, t))
            for c2 in neighbours(c, free):
                for t2 in set(sees(c, towers)) & set(sees(c2, towers)):
                    p = (1.0 if t2 == t else p_hsr) * oracle_link(*c2, *towers[t2]) * gs(safeness, c2)
                    g.add_edge(("q", c, t), ("q", c2, t2), w=-math.log(p))
    for t in sees(start, towers):
        g.add_edge("S", ("q", start, t), w=-math.log(p_hsr))
    for t in sees(goal, towers):
        g.add_edge(("q", goal, t), "G", w=0.0)
    return g


def coupled_optimum(free, towers, safeness, start, goal) -> float | None:
    g = coupled_nx(free, towers, safeness, start, goal)
    if "S" not in g or "G" not in g or not nx.has_path(g, "S", "G"):
        return None
    return math.exp(-nx.dijkstra_path_length(g, "S", "G", weight="w"))


def brute_force_optimum(g: nx.DiGraph, start, goal) -> float | None:
    """Max product over every simple path from v_s to v_g."""
    best = None
    for path in nx.all_simple_paths(g, ("c", start), ("c", goal)):
        p = math.exp(-sum(g.edges[u, v]["w"] for u, v in itertools.pairwise(path)))
        best = p if best is None else max(best, p)
    return best


# --------------------------------------------------------------------------- helpers


def make_graph(free, towers, safeness, p_hsr=0.5, objective=PAPER):
    """Wire the inputs as bvlos.workflow.missions.build_area_graph does."""
    h, m, n = free.shape
    tc = np.array([t[0] for t in towers], dtype=np.int64)
    tr = np.array([t[1] for t in towers], dtype=np.int64)
    cell, tower = visible_pairs(free, tc, tr)
    x, y, z = cell % n, (cell // n) % m, cell // (m * n) + 1
    link = link_reliability(x - tc[tower], y - tr[tower], z, ELL)
    return build_graph((h, m, n), cell, tower, link, safeness, handover_success=p_hsr, objective=objective)


def flat(c: tuple[int, int, int], shape3d) -> int:
    h, m, n = shape3d
    return (c[2] - 1) * m * n + c[1] * n + c[0]


def route(graph, start, goal) -> Route:
    return solve_route(graph, flat(start, graph.shape3d), flat(goal, graph.shape3d))


def cells_of(r: Route) -> list[tuple[int, int, int]]:
    return [tuple(int(v) for v in row) for row in r.cells]


TINY_SHAPES = [(1, 2, 3), (1, 3, 2), (2, 1, 3), (1, 3, 3)]


def tiny_box(seed: int):
    """(h, m, n) from TINY_SHAPES, 2 towers, a blocked cube or two, random population."""
    rng = np.random.default_rng(1000 + seed)
    h, m, n = TINY_SHAPES[seed % len(TINY_SHAPES)]
    free = np.ones((h, m, n), dtype=bool)
    n_blocked = int(rng.integers(1, 3)) if (h, m, n) == (1, 3, 3) else int(rng.integers(0, 2))
    free.reshape(-1)[rng.choice(free.size, size=n_blocked, replace=False)] = False
    spots = [(x, y) for x in range(-1, n + 1) for y in range(-1, m + 1)]
    towers = [tuple(int(v) for v in spots[i]) for i in rng.choice(len(spots), size=2, replace=False)]
    residents = rng.integers(0, 60, size=(m, n)).astype(float) * (rng.random((m, n)) < 0.6)
    return free, towers, oracle_safeness(residents, h, rate_per_hour=RISKY_RATE)


def small_box(seed: int, n_towers: tuple[int, int] = (2, 6), blocked: float = 0.15):
    """n, m in 3..6, h in 1..3, random blocked cubes and towers, random population."""
    rng = np.random.default_rng(2000 + seed)
    n, m, h = int(rng.integers(3, 7)), int(rng.integers(3, 7)), int(rng.integers(1, 4))
    free = rng.random((h, m, n)) > blocked
    spots = [(x, y) for x in range(-1, n + 1) for y in range(-1, m + 1)]
    k = int(rng.integers(*n_towers))
    towers = [tuple(int(v) for v in spots[i]) for i in rng.choice(len(spots), size=k, replace=False)]
    residents = rng.integers(0, 80, size=(m, n)).astype(float) * (rng.random((m, n)) < 0.5)
    return free, towers, oracle_safeness(residents, h, rate_per_hour=RISKY_RATE)


def covered(free, towers) -> list[tuple[int, int, int]]:
    return [c for c in free_cells(free) if sees(c, towers)]


def end_pairs(cells, rng, k):
    """The two pairs of cells farthest apart (Chebyshev), then k-2 random pairs."""
    pairs = [(a, b) for a in cells for b in cells if a != b]
    pairs.sort(key=lambda p: -max(abs(p[0][i] - p[1][i]) for i in range(3)))
    far, rest = pairs[:2], pairs[2:]
    idx = rng.choice(len(rest), size=min(k - 2, len(rest)), replace=False) if rest else []
    return far + [rest[i] for i in idx]


# --------------------------------------------------------------------------- §7: optimum


@pytest.mark.parametrize("seed", range(16))
def test_optimum_equals_brute_force_and_coupled_graph_on_tiny_boxes(seed):
    free, towers, safeness = tiny_box(seed)
    graph = make_graph(free, towers, safeness)
    dec = decoupled_nx(free, towers, safeness)
    assert dec.number_of_edges() == graph.n_edges
    assert dec.number_of_nodes() == graph.n_vertices
    cells = covered(free, towers)
    rng = np.random.default_rng(seed)
    for start, goal in end_pairs(cells, rng, 3):
        best = brute_force_optimum(dec, start, goal)
        coupled = coupled_optimum(free, towers, safeness, start, goal)
        assert (best is None) == (coupled is None)
        if best is None:
            with pytest.raises(NoRouteError):
                route(graph, start, goal)
            continue
        assert coupled == pytest.approx(best, rel=1e-9)
        r = route(graph, start, goal)
        assert r.dependability == pytest.approx(best, rel=1e-9)
        assert r.cost == pytest.approx(-math.log(best), rel=1e-9, abs=1e-12)


@pytest.mark.parametrize("seed", range(8))
def test_optimum_equals_coupled_graph_for_every_pair_of_cells(seed):
    free, towers, safeness = small_box(seed)
    graph = make_graph(free, towers, safeness)
    cells = covered(free, towers)
    rng = np.random.default_rng(seed)
    n_routes = 0
    for start, goal in end_pairs(cells, rng, 12):
        want = coupled_optimum(free, towers, safeness, start, goal)
        if want is None:
            with pytest.raises(NoRouteError):
                route(graph, start, goal)
            continue
        r = route(graph, start, goal)
        assert r.dependability == pytest.approx(want, rel=1e-9)
        assert r.dependability <= 0.5
        n_routes += 1
    if len(cells) >= 2:
        assert n_routes >= 1


@pytest.mark.parametrize("seed", range(6))
def test_coupled_graph_has_more_edges_with_several_towers(seed):
    """Decoupling handovers from moves gives fewer edges (the paper's §"Graph Construction")."""
    rng = np.random.default_rng(3000 + seed)
    h, m, n = int(rng.integers(1, 4)), int(rng.integers(3, 6)), int(rng.integers(3, 6))
    free = np.ones((h, m, n), dtype=bool)
    free.reshape(-1)[rng.choice(free.size, size=free.size // 10, replace=False)] = False
    spots = [(x, y) for x in range(n) for y in range(m)]
    towers = [
        tuple(int(v) for v in spots[i]) for i in rng.choice(len(spots), size=int(rng.integers(3, 6)), replace=False)
    ]
    safeness = np.ones((h, m, n))
    graph = make_graph(free, towers, safeness)
    cells = covered(free, towers)
    coupled = coupled_nx(free, towers, safeness, cells[0], cells[-1])
    n_coupled = sum(1 for u, v in coupled.edges if u != "S" and v != "G")
    # the same count by formula: Σ over ordered neighbour pairs of |f_T(c)|·|f_T(c) ∩ f_T(c')|
    assert n_coupled == sum(
        len(sees(c, towers)) * len(set(sees(c, towers)) & set(sees(c2, towers)))
        for c in free_cells(free)
        for c2 in neighbours(c, free)
    )
    assert n_coupled > graph.n_edges
    # and both still agree on the optimum
    want = coupled_optimum(free, towers, safeness, cells[0], cells[-1])
    if want is not None:
        assert route(graph, cells[0], cells[-1]).dependability == pytest.approx(want, rel=1e-9)


# --------------------------------------------------------------------------- the route's report


def check_route_against_layers(r: Route, graph, free, towers, safeness, start, goal, p_hsr=0.5):
    cells = cells_of(r)
    assert cells[0] == start and cells[-1] == goal
    assert r.towers.shape == (len(cells),) and r.cells.shape == (len(cells), 3)
    for a, b in itertools.pairwise(cells):
        assert a != b and max(abs(a[i] - b[i]) for i in range(3)) == 1  # 26-neighbours
    for c, t in zip(cells, r.towers.tolist(), strict=True):
        assert free[c[2] - 1, c[1], c[0]]
        assert t in sees(c, towers)
    towers_seq = r.towers.tolist()
    handovers = sum(1 for a, b in itertools.pairwise(towers_seq) if a != b)
    assert r.handovers == handovers
    lr = math.prod(oracle_link(*c, *towers[t]) for c, t in zip(cells[1:], towers_seq[1:], strict=True))
    gsf = math.prod(gs(safeness, c) for c in cells[1:])
    hsr = p_hsr ** (handovers + 1)
    assert r.link_reliability == pytest.approx(lr, rel=1e-9)
    assert r.ground_safeness == pytest.approx(gsf, rel=1e-12)
    assert r.handover_success == pytest.approx(hsr, rel=1e-12)
    assert r.dependability == pytest.approx(lr * gsf * hsr, rel=1e-9)
    assert r.ground_safeness * r.link_reliability * r.handover_success == pytest.approx(r.dependability, rel=1e-12)
    assert r.cost == pytest.approx(-math.log(r.dependability), rel=1e-9)
    # the vertex path is a path of the graph, from v_s to v_g
    assert r.vertices[0] == graph.cell_vertex(flat(start, graph.shape3d))
    assert r.vertices[-1] == graph.cell_vertex(flat(goal, graph.shape3d))
    for u, v in itertools.pairwise(r.vertices.tolist()):
        assert v in graph.matrix.indices[graph.matrix.indptr[u] : graph.matrix.indptr[u + 1]].tolist()


@pytest.mark.parametrize("seed", range(8))
def test_reported_dependability_is_the_product_along_the_route(seed):
    free, towers, safeness = small_box(seed)
    graph = make_graph(free, towers, safeness)
    cells = covered(free, towers)
    rng = np.random.default_rng(seed)
    checked = 0
    for start, goal in end_pairs(cells, rng, 10):
        try:
            r = route(graph, start, goal)
        except NoRouteError:
            continue
        check_route_against_layers(r, graph, free, towers, safeness, start, goal)
        assert r.weighted_cost == pytest.approx(r.cost, rel=1e-9, abs=1e-12)  # default objective
        assert r.dependability <= 0.5
        checked += 1
    if len(cells) >= 2:
        assert checked >= 1


def test_route_from_vertices_explains_a_hand_made_path():
    """Figure 5: (2,3) -a-> (3,3), hand over to c, -c-> (3,2)."""
    free = np.zeros((1, 5, 5), dtype=bool)
    for x, y in [(2, 3), (3, 3), (3, 2)]:
        free[0, y, x] = True
    towers = [(2, 4), (2, 2), (4, 2)]
    safeness = np.ones((1, 5, 5))
    safeness[0, 2, 3] = 0.9  # (3,2)
    graph = make_graph(free, towers, safeness)
    # vertices: cells 0 (3,2), 1 (2,3), 2 (3,3); pairs 3 (3,2)b 4 (3,2)c 5 (2,3)a 6 (2,3)b 7 (3,3)a 8 (3,3)b 9 (3,3)c
    r = route_from_vertices(graph, np.array([1, 5, 7, 2, 9, 4, 0]))
    assert cells_of(r) == [(2, 3, 1), (3, 3, 1), (3, 2, 1)]
    assert r.towers.tolist() == [0, 0, 2]
    assert r.handovers == 1
    lr = oracle_link(3, 3, 1, 2, 4) * oracle_link(3, 2, 1, 4, 2)
    assert r.link_reliability == pytest.approx(lr, rel=1e-12)
    assert r.ground_safeness == pytest.approx(0.9, rel=1e-15)
    assert r.handover_success == 0.25
    assert r.dependability == pytest.approx(0.25 * 0.9 * lr, rel=1e-12)
    check_route_against_layers(r, graph, free, towers, safeness, (2, 3, 1), (3, 2, 1))
    # the optimum from (2,3) to (3,2) goes diagonally with t_b, no handover
    best = route(graph, (2, 3, 1), (3, 2, 1))
    assert cells_of(best) == [(2, 3, 1), (3, 2, 1)] and best.towers.tolist() == [1, 1]
    assert best.dependability == pytest.approx(0.5 * oracle_link(3, 2, 1, 2, 2) * 0.9, rel=1e-12)


# --------------------------------------------------------------------------- §5: objectives


def strip_case(populated: bool):
    """5 x 3 box, h = 1, towers above (1,1) and (3,1); row 1 between the ends is populated.

    From (0,1) to (4,1) the straight row 1 has the best links (right above the towers);
    rows 0 and 2 go around the people with worse links.
    """
    free = np.ones((1, 3, 5), dtype=bool)
    towers = [(1, 1), (3, 1)]
    residents = np.zeros((3, 5))
    if populated:
        residents[1, 1:4] = 60.0
    return free, towers, oracle_safeness(residents, 1, rate_per_hour=RISKY_RATE)


STRIP = {(1, 1, 1), (2, 1, 1), (3, 1, 1)}


def test_communication_only_crosses_people_ground_risk_only_goes_around():
    free, towers, safeness = strip_case(populated=True)
    start, goal = (0, 1, 1), (4, 1, 1)
    comm = route(make_graph(free, towers, safeness, objective=COMMUNICATION_ONLY), start, goal)
    assert cells_of(comm) == [(0, 1, 1), (1, 1, 1), (2, 1, 1), (3, 1, 1), (4, 1, 1)]
    assert comm.ground_safeness < 1.0
    ground = route(make_graph(free, towers, safeness, objective=GROUND_RISK_ONLY), start, goal)
    assert not STRIP & set(cells_of(ground))
    assert ground.ground_safeness == 1.0
    # each is the optimum of its own criterion
    assert comm.link_reliability * comm.handover_success > ground.link_reliability * ground.handover_success
    assert ground.ground_safeness > comm.ground_safeness
    check_route_against_layers(comm, make_graph(free, towers, safeness), free, towers, safeness, start, goal)
    check_route_against_layers(ground, make_graph(free, towers, safeness), free, towers, safeness, start, goal)
    # the weighted costs are the objective's own sums
    assert comm.weighted_cost == pytest.approx(-math.log(comm.link_reliability * comm.handover_success), rel=1e-9)
    assert ground.weighted_cost == pytest.approx(0.0, abs=0.0)


def test_communication_only_ignores_population():
    free, towers, crowded = strip_case(populated=True)
    _, _, empty = strip_case(populated=False)
    start, goal = (0, 1, 1), (4, 1, 1)
    g_crowded = make_graph(free, towers, crowded, objective=COMMUNICATION_ONLY)
    g_empty = make_graph(free, towers, empty, objective=COMMUNICATION_ONLY)
    assert (g_crowded.matrix != g_empty.matrix).nnz == 0  # the same weights, edge for edge
    a, b = route(g_crowded, start, goal), route(g_empty, start, goal)
    assert a.vertices.tolist() == b.vertices.tolist()
    assert a.weighted_cost == b.weighted_cost
    # the reported dependability still counts the people
    assert b.ground_safeness == 1.0
    expected_gs = math.prod(gs(crowded, c) for c in [(1, 1, 1), (2, 1, 1), (3, 1, 1)])
    assert a.ground_safeness == pytest.approx(expected_gs, rel=1e-12) and a.ground_safeness < 1.0
    assert a.dependability < b.dependability
    # whereas the default objective's weights do change with the people
    assert (make_graph(free, towers, crowded).matrix != make_graph(free, towers, empty).matrix).nnz > 0


def test_handovers_only_picks_fewer_handovers_despite_worse_links():
    """Corridor (0,0)-(1,0)-(2,0), h = 1; t_A at (1,1) just outside sees all three cells,
    t_B at (2,0) sees (1,0) and (2,0) only.

    - A all the way: 0 handovers, L = L((1,0),A)·L((2,0),A) ≈ 0.9677·0.4316;
    - A then B: 1 handover, L = L((1,0),A)·L((2,0),B) ≈ 0.9677·1.
    """
    free = np.ones((1, 1, 3), dtype=bool)
    towers = [(1, 1), (2, 0)]
    safeness = np.ones((1, 1, 3))
    start, goal = (0, 0, 1), (2, 0, 1)
    l_a = oracle_link(1, 0, 1, 1, 1) * oracle_link(2, 0, 1, 1, 1)
    l_ab = oracle_link(1, 0, 1, 1, 1) * oracle_link(2, 0, 1, 2, 0)
    assert l_ab > 2 * l_a  # so the handover pays off in the default objective

    few = route(make_graph(free, towers, safeness, objective=HANDOVERS_ONLY), start, goal)
    assert few.towers.tolist() == [0, 0, 0] and few.handovers == 0
    assert few.link_reliability == pytest.approx(l_a, rel=1e-12)
    assert few.weighted_cost == pytest.approx(math.log(2.0), rel=1e-12)

    for objective in (Objective(), COMMUNICATION_ONLY, LINK_ONLY):
        best = route(make_graph(free, towers, safeness, objective=objective), start, goal)
        assert best.towers.tolist() == [0, 0, 1] and best.handovers == 1
        assert best.link_reliability == pytest.approx(l_ab, rel=1e-12)
        assert best.link_reliability > few.link_reliability
    default = route(make_graph(free, towers, safeness), start, goal)
    assert default.dependability == pytest.approx(0.25 * l_ab, rel=1e-12)
    assert default.dependability > few.dependability == pytest.approx(0.5 * l_a, rel=1e-12)


def test_ground_risk_only_ignores_links_and_handovers():
    """With no people anywhere every route costs 0 in ground risk; the optimum is still a valid route."""
    free, towers, safeness = strip_case(populated=False)
    g = make_graph(free, towers, safeness, objective=GROUND_RISK_ONLY)
    assert g.matrix.data.max() == 0.0
    r = route(g, (0, 1, 1), (4, 1, 1))
    assert r.weighted_cost == 0.0
    check_route_against_layers(r, make_graph(free, towers, safeness), free, towers, safeness, (0, 1, 1), (4, 1, 1))


# --------------------------------------------------------------------------- no route


def test_start_without_tower_raises():
    free = np.ones((1, 1, 5), dtype=bool)
    graph = make_graph(free, [(4, 0)], np.ones((1, 1, 5)))
    with pytest.raises(NoRouteError, match="start"):
        solve_route(graph, 0, 4)


def test_goal_without_tower_raises():
    free = np.ones((1, 1, 5), dtype=bool)
    graph = make_graph(free, [(0, 0)], np.ones((1, 1, 5)))
    with pytest.raises(NoRouteError, match="goal"):
        solve_route(graph, 0, 4)


def test_goal_cut_off_by_blocked_cubes_raises():
    """A wall of blocked cubes at column 2, every row and level; both ends see a tower."""
    h, m, n = 2, 3, 5
    free = np.ones((h, m, n), dtype=bool)
    free[:, :, 2] = False
    towers = [(0, 1), (4, 1)]
    graph = make_graph(free, towers, np.ones((h, m, n)))
    start, goal = (0, 1, 1), (4, 1, 1)
    assert graph.cell_vertex(flat(start, (h, m, n))) is not None
    assert graph.cell_vertex(flat(goal, (h, m, n))) is not None
    assert not nx.has_path(decoupled_nx(free, towers, np.ones((h, m, n))), ("c", start), ("c", goal))
    with pytest.raises(NoRouteError, match="no path"):
        route(graph, start, goal)
    with pytest.raises(LookupError):  # NoRouteError is also a LookupError
        route(graph, start, goal)
    # one free cube in the wall reconnects them
    free[1, 1, 2] = True
    r = route(make_graph(free, towers, np.ones((h, m, n))), start, goal)
    assert (2, 1, 2) in cells_of(r)


def test_goal_cut_off_by_coverage_gap_raises():
    """Free cells all the way, but no tower is shared across the gap at column 2."""
    free = np.ones((1, 1, 5), dtype=bool)
    graph = make_graph(free, [(0, 0), (4, 0)], np.ones((1, 1, 5)))
    assert graph.cell_vertex(2) is None  # (2,0) sees neither tower at h = 1
    with pytest.raises(NoRouteError, match="no path"):
        solve_route(graph, 0, 4)


def test_start_equal_to_goal_is_an_input_error():
    # a one-cell route would have dependability 1 > 1/2, which docs/model.md §6 rules out
    import pytest as _pytest

    from bvlos.errors import InputError
    from bvlos.model.link import link_reliability, visible_pairs
    from bvlos.plan.graph import build_graph
    from bvlos.plan.route import solve_route

    free = np.ones((1, 3, 3), dtype=bool)
    cell, tower = visible_pairs(free, np.array([1]), np.array([1]))
    link = link_reliability(cell % 3 - 1, cell // 3 - 1, 1, 10.0)
    graph = build_graph((1, 3, 3), cell, tower, link, np.ones((1, 3, 3)))
    with _pytest.raises(InputError, match="start and goal are the same cell"):
        solve_route(graph, 4, 4)
