"""The implicit search (bvlos.plan.search) and the flight rules of the explicit builder (docs/model.md §5-, §9).

Oracles in this file, independent of the code under test:
- the edges of the decoupled graph with the flight rules, enumerated with plain loops over cells,
  neighbours and towers, the block of each move checked cube by cube, weights written with ``math``;
- networkx Dijkstra over those edges, for the optimal weighted cost;
- a 3 × 3 × 2 box whose allowed moves without corner cutting are written out by hand.
The implicit search is also held to the explicit one: equal routes (vertices, cells, towers, costs),
not only equal costs, because both break ties in one fixed order.
"""

from __future__ import annotations

import itertools
import math

import networkx as nx
import numpy as np
import pytest

from bvlos.config.parameters import Objective
from bvlos.errors import InputError, NoRouteError
from bvlos.model.link import visible_pairs
from bvlos.plan import search
from bvlos.plan.cubetowers import CubeTowers
from bvlos.plan.graph import build_graph
from bvlos.plan.moves import FlightRules
from bvlos.plan.route import solve_route
from bvlos.plan.search import build_implicit_graph, solve_explicit, solve_implicit
from oracles import ELL, oracle_link

OFFSETS = [d for d in itertools.product((-1, 0, 1), repeat=3) if d != (0, 0, 0)]  # (dx, dy, dz)

OBJECTIVES = {
    "paper": Objective(),
    "communication_only": Objective(ground_safeness=0),
    "ground_risk_only": Objective(link_reliability=0, handover=0),
    "handovers_only": Objective(ground_safeness=0, link_reliability=0),
    "weighted": Objective(ground_safeness=2.5, link_reliability=0.5, handover=1.5),
}
RULES = {
    "paper": FlightRules(),
    "no_corner_cutting": FlightRules(corner_cutting=False),
    "flight_costs": FlightRules(distance_per_km=3.0, climb_per_100m=0.7),
    "operational": FlightRules(corner_cutting=False, distance_per_km=1.5, climb_per_100m=4.0),
}


# --------------------------------------------------------------------------- cases


def sees(c: tuple[int, int, int], towers: list[tuple[int, int]]) -> list[int]:
    """f_T(c): the towers within Chebyshev distance z of the cell (docs/model.md §3)."""
    x, y, z = c
    return [i for i, (xt, yt) in enumerate(towers) if abs(x - xt) <= z and abs(y - yt) <= z]


def is_free(free: np.ndarray, c: tuple[int, int, int]) -> bool:
    h, m, n = free.shape
    x, y, z = c
    return 0 <= x < n and 0 <= y < m and 1 <= z <= h and bool(free[z - 1, y, x])


def xyz(case: Case, flat: int) -> list[int]:
    h, m, n = case.shape3d
    return [flat % n, (flat // n) % m, flat // (m * n) + 1]


class Case:
    """A small random box: the layers as plain Python tables, and the arrays the code takes."""

    def __init__(self, seed: int, *, quantised: bool, per_pair_hsr: bool) -> None:
        rng = np.random.default_rng(seed)
        n, m, h = int(rng.integers(3, 7)), int(rng.integers(3, 7)), int(rng.integers(1, 4))
        self.free = rng.random((h, m, n)) > 0.25
        spots = [(x, y) for x in range(-1, n + 1) for y in range(-1, m + 1)]
        k = int(rng.integers(1, 6))
        self.towers = [tuple(int(v) for v in spots[i]) for i in rng.choice(len(spots), size=k, replace=False)]
        # P_GS: mostly high, some exactly 1, a few exactly 0 (no move may enter those cubes)
        self.safeness = np.where(rng.random((h, m, n)) < 0.3, 1.0, 1.0 - 0.2 * rng.random((h, m, n)))
        self.ground: np.ndarray | None = None  # (m, n) metres over terrain; set by the terrain tests
        self.safeness[rng.random((h, m, n)) < 0.04] = 0.0
        tc = np.array([t[0] for t in self.towers])
        tr = np.array([t[1] for t in self.towers])
        cell, tower = visible_pairs(self.free, tc, tr)
        self.shape3d = (h, m, n)
        self.cell, self.tower = cell, tower
        self.link: dict[tuple[tuple[int, int, int], int], float] = {}
        self.hsr: dict[tuple[tuple[int, int, int], int], float] = {}
        link, hsr = [], []
        for f, t in zip(cell.tolist(), tower.tolist(), strict=True):
            c = (f % n, (f // n) % m, f // (m * n) + 1)
            # quantised links make many paths of exactly equal cost: the tie-break is what decides
            value = float(rng.choice([0.25, 0.5, 1.0])) if quantised else oracle_link(*c, *self.towers[t])
            p = float(rng.choice([0.0, 0.5, 0.5, 0.9])) if per_pair_hsr else 0.5
            self.link[(c, t)], self.hsr[(c, t)] = value, p
            link.append(value)
            hsr.append(p)
        self.link_array = np.array(link)
        self.hsr_array = np.array(hsr) if per_pair_hsr else 0.5
        self.covered = sorted({int(f) for f in cell})

    def explicit(self, objective: Objective, rules: FlightRules):
        return build_graph(
            self.shape3d,
            self.cell,
            self.tower,
            self.link_array,
            self.safeness,
            handover_success=self.hsr_array,
            objective=objective,
            free=self.free,
            rules=rules,
            cell_size=ELL,
            ground=self.ground,
        )

    def implicit(self, objective: Objective, rules: FlightRules):
        towers = CubeTowers.from_pairs(self.shape3d, self.cell, self.tower, self.link_array, self.hsr_array)
        return build_implicit_graph(
            towers, self.safeness, self.free, objective=objective, rules=rules, cell_size=ELL, ground=self.ground
        )

    def gs(self, c: tuple[int, int, int]) -> float:
        return float(self.safeness[c[2] - 1, c[1], c[0]])


def block_free(free: np.ndarray, c: tuple[int, int, int], d: tuple[int, int, int]) -> bool:
    """Every cube of {x, x+dx} × {y, y+dy} × {z, z+dz} is free."""
    return all(
        is_free(free, (c[0] + a, c[1] + b, c[2] + e))
        for a in {0, d[0]}
        for b in {0, d[1]}
        for e in {0, d[2]}  # fmt: skip
    )


def neg_log(p: float, k: float) -> float:
    return 0.0 if k == 0 else k * -math.log(p)


def oracle_edges(case: Case, objective: Objective, rules: FlightRules) -> dict[tuple, float]:
    """Every edge of the decoupled graph under the rules, labelled ('c', xyz) / ('p', xyz, tower)."""
    h, m, n = case.shape3d
    edges: dict[tuple, float] = {}
    cells = [(x, y, z) for z in range(1, h + 1) for y in range(m) for x in range(n) if case.free[z - 1, y, x]]
    for c in cells:
        for t in sees(c, case.towers):
            if case.hsr[(c, t)] > 0:
                edges[(("c", c), ("p", c, t))] = neg_log(case.hsr[(c, t)], objective.handover)
            edges[(("p", c, t), ("c", c))] = 0.0
        for d in OFFSETS:
            c2 = (c[0] + d[0], c[1] + d[1], c[2] + d[2])
            if not is_free(case.free, c2):
                continue
            if not rules.corner_cutting and not block_free(case.free, c, d):
                continue
            climb = d[2] * ELL  # over terrain, plus the rise of the ground from c's column to c2's
            if case.ground is not None:
                climb += float(case.ground[c2[1], c2[0]] - case.ground[c[1], c[0]])
            length_km = math.sqrt((d[0] ** 2 + d[1] ** 2) * ELL**2 + climb**2) / 1000
            flight = rules.distance_per_km * length_km + rules.climb_per_100m * max(0.0, climb) / 100
            for t in set(sees(c, case.towers)) & set(sees(c2, case.towers)):
                link, gs = case.link[(c2, t)], case.gs(c2)
                if link * gs > 0:
                    weight = neg_log(gs, objective.ground_safeness) + neg_log(link, objective.link_reliability)
                    edges[(("p", c, t), ("p", c2, t))] = weight + flight
    return edges


def graph_edges(graph) -> dict[tuple, float]:
    """The CSR entries of an explicit graph as {(label, label): weight}."""
    h, m, n = graph.shape3d

    def xyz(flat: int) -> tuple[int, int, int]:
        return (flat % n, (flat // n) % m, flat // (m * n) + 1)

    lab = [("c", xyz(int(f))) for f in graph.cells]
    lab += [
        ("p", xyz(int(graph.cells[c])), int(t)) for c, t in zip(graph.pair_cell_vertex, graph.pair_tower, strict=True)
    ]
    coo = graph.matrix.tocoo()
    return {(lab[int(r)], lab[int(c)]): float(w) for r, c, w in zip(coo.row, coo.col, coo.data, strict=True)}


def assert_same_route(a, b) -> None:
    assert np.array_equal(a.vertices, b.vertices)
    assert np.array_equal(a.cells, b.cells)
    assert np.array_equal(a.towers, b.towers)
    assert a.weighted_cost == b.weighted_cost  # bit-identical distances
    for name in ("dependability", "cost", "ground_safeness", "link_reliability", "handover_success", "handovers"):
        assert getattr(a, name) == getattr(b, name), name


# --------------------------------------------------------------------------- FlightRules and the explicit builder


def test_flight_rules_reject_negative_or_infinite_costs():
    with pytest.raises(ValueError, match="distance_per_km must be a finite number >= 0"):
        FlightRules(distance_per_km=-1.0)
    with pytest.raises(ValueError, match="climb_per_100m must be a finite number >= 0"):
        FlightRules(climb_per_100m=math.inf)


# 3 x 3 x 2 box, every cube free but (1, 0, 1); one tower at ground cell (1, 1), which every cube sees
# (Chebyshev distance <= 1 <= z). Allowed moves without corner cutting, worked out by hand from the
# block {x, x+dx} x {y, y+dy} x {z, z+dz}: a move is lost when its block holds (1, 0, 1).
HAND_FREE = np.ones((2, 3, 3), dtype=bool)
HAND_FREE[0, 0, 1] = False
HAND_MOVES = {
    # from (0,0,1): (1,1,1), (1,0,2), (1,1,2) all have (1,0,1) in their block
    (0, 0, 1): ({(0, 1, 1), (0, 0, 2), (0, 1, 2)}, {(1, 1, 1), (1, 0, 2), (1, 1, 2)}),
    (2, 0, 1): ({(2, 1, 1), (2, 0, 2), (2, 1, 2)}, {(1, 1, 1), (1, 0, 2), (1, 1, 2)}),
    # from (0,0,2): only the diagonal down to (1,1,1) has (1,0,1) in its block
    (0, 0, 2): ({(1, 0, 2), (1, 1, 2), (0, 1, 2), (0, 0, 1), (0, 1, 1)}, {(1, 1, 1)}),
    # from (1,1,1): every move with dy = -1 and a second non-zero component crosses (1,0,1)
    (1, 1, 1): (
        {(0, 1, 1), (2, 1, 1), (0, 2, 1), (1, 2, 1), (2, 2, 1)}
        | {(1, 1, 2), (0, 1, 2), (2, 1, 2), (1, 2, 2), (0, 2, 2), (2, 2, 2)},
        {(0, 0, 1), (2, 0, 1), (1, 0, 2), (0, 0, 2), (2, 0, 2)},
    ),
}


def hand_graph(rules: FlightRules):
    cell, tower = visible_pairs(HAND_FREE, [1], [1])
    assert cell.size == 17  # every free cube sees the tower
    link = np.full(cell.size, 0.5)
    return build_graph((2, 3, 3), cell, tower, link, np.ones((2, 3, 3)), 0.5, free=HAND_FREE,
                       rules=rules, cell_size=ELL)  # fmt: skip


@pytest.mark.parametrize("source", sorted(HAND_MOVES))
def test_corner_cutting_moves_by_hand(source):
    allowed, cut = HAND_MOVES[source]
    for rules, expected in [(FlightRules(), allowed | cut), (FlightRules(corner_cutting=False), allowed)]:
        edges = graph_edges(hand_graph(rules))
        targets = {v[1] for (u, v) in edges if u == ("p", source, 0) and v[0] == "p"}
        assert targets == expected


def test_flight_costs_by_hand():
    """ℓ = 10 m, link 0.5, P_GS 1, distance 2 per km, climb 3 per 100 m."""
    edges = graph_edges(hand_graph(FlightRules(distance_per_km=2.0, climb_per_100m=3.0)))
    base = -math.log(0.5)
    # (0,0,1) -> (0,1,2): 10·√2 m = 0.0141421 km, climb 10 m = 0.1 hundred metres
    assert edges[(("p", (0, 0, 1), 0), ("p", (0, 1, 2), 0))] == pytest.approx(base + 0.0282842712 + 0.3, rel=1e-9)
    # (0,0,2) -> (0,0,1): 10 m down, no climb cost
    assert edges[(("p", (0, 0, 2), 0), ("p", (0, 0, 1), 0))] == pytest.approx(base + 0.02, rel=1e-12)
    # (0,0,2) -> (1,1,2): 10·√2 m level
    assert edges[(("p", (0, 0, 2), 0), ("p", (1, 1, 2), 0))] == pytest.approx(base + 0.0282842712, rel=1e-9)
    # up and down edges carry no flight cost
    assert edges[(("c", (0, 0, 2)), ("p", (0, 0, 2), 0))] == pytest.approx(base, rel=1e-14)
    assert edges[(("p", (0, 0, 2), 0), ("c", (0, 0, 2)))] == 0.0


def test_default_rules_reproduce_the_paper_graph_exactly():
    case = Case(3, quantised=False, per_pair_hsr=False)
    plain = build_graph(case.shape3d, case.cell, case.tower, case.link_array, case.safeness)
    for graph in [case.explicit(Objective(), FlightRules()), build_graph(
        case.shape3d, case.cell, case.tower, case.link_array, case.safeness, free=case.free, rules=None
    )]:  # fmt: skip
        for a, b in [(plain.matrix.indptr, graph.matrix.indptr), (plain.matrix.indices, graph.matrix.indices)]:
            assert np.array_equal(a, b)
        assert plain.matrix.data.tobytes() == graph.matrix.data.tobytes()


@pytest.mark.parametrize("seed", range(6))
@pytest.mark.parametrize("rules", RULES.values(), ids=RULES.keys())
def test_explicit_builder_with_rules_equals_oracle(seed, rules):
    case = Case(seed, quantised=False, per_pair_hsr=seed % 2 == 1)
    objective = OBJECTIVES["weighted"]
    edges = graph_edges(case.explicit(objective, rules))
    expected = oracle_edges(case, objective, rules)
    assert set(edges) == set(expected)
    for key, w in expected.items():
        assert edges[key] == pytest.approx(w, rel=1e-12, abs=1e-15)


def terrain_case(seed: int) -> Case:
    """A random box over random ground: columns 0-40 m apart (up to four levels of ℓ = 10 m)."""
    case = Case(seed, quantised=False, per_pair_hsr=seed % 2 == 1)
    _, m, n = case.shape3d
    case.ground = np.round(np.random.default_rng(100 + seed).random((m, n)) * 40.0, 1)
    return case


@pytest.mark.parametrize("seed", range(6))
@pytest.mark.parametrize("rules", [RULES["flight_costs"], RULES["operational"]], ids=["flight_costs", "operational"])
def test_flight_costs_over_terrain_equal_oracle(seed, rules):
    """Over terrain a move's climb is dz·ℓ plus the ground's rise between the columns, its length the 3D one."""
    case = terrain_case(seed)
    objective = OBJECTIVES["weighted"]
    edges = graph_edges(case.explicit(objective, rules))
    expected = oracle_edges(case, objective, rules)
    assert set(edges) == set(expected)
    for key, w in expected.items():
        assert edges[key] == pytest.approx(w, rel=1e-12, abs=1e-15)
    if any(u[0] == v[0] == "p" for u, v in edges):  # the ground changed the weights of the moves
        flat = Case(seed, quantised=False, per_pair_hsr=seed % 2 == 1)
        assert graph_edges(flat.explicit(objective, rules)) != edges


@pytest.mark.parametrize("seed", range(6))
@pytest.mark.parametrize("bidirectional", [False, True])
def test_implicit_over_terrain_equals_explicit(seed, bidirectional):
    case = terrain_case(seed)
    objective, rules = OBJECTIVES["paper"], RULES["operational"]
    start = case.covered[seed % len(case.covered)]
    explicit, implicit = case.explicit(objective, rules), case.implicit(objective, rules)
    for goal in [f for f in case.covered if f != start][:8]:
        (a,) = solve_explicit(explicit, start, [goal], unreachable="none", bidirectional=bidirectional)
        (b,) = solve_implicit(implicit, start, [goal], unreachable="none", bidirectional=bidirectional)
        assert (a is None) == (b is None)
        if a is not None:
            assert_same_route(a, b)


def test_a_level_move_up_a_slope_climbs():
    """ℓ = 10 m, ground rising 4 m from one column to the next: the level move east climbs 4 m (cost 4/100 of
    climb_per_100m = 1, plus 1 per km of √(10² + 4²) m); the move back west does not climb."""
    from bvlos.plan.moves import terrain_flight_cost

    east = terrain_flight_cost(0, 0, 1, 4.0, 10.0, 1.0, 1.0)
    west = terrain_flight_cost(0, 0, -1, -4.0, 10.0, 1.0, 1.0)
    assert east == pytest.approx(math.sqrt(116) / 1000 + 0.04, rel=1e-14)
    assert west == pytest.approx(math.sqrt(116) / 1000, rel=1e-14)
    # a move one level down onto ground 12 m higher still climbs 2 m
    assert terrain_flight_cost(-1, 1, 0, 12.0, 10.0, 0.0, 1.0) == pytest.approx(0.02, rel=1e-14)


def test_builders_reject_misuse():
    case = Case(1, quantised=False, per_pair_hsr=False)
    args = (case.shape3d, case.cell, case.tower, case.link_array, case.safeness)
    with pytest.raises(ValueError, match="corner_cutting=False needs the free mask"):
        build_graph(*args, rules=FlightRules(corner_cutting=False))
    with pytest.raises(ValueError, match="flight costs need the cell size"):
        build_graph(*args, rules=FlightRules(distance_per_km=1.0))
    blocked = case.free.copy()
    blocked.reshape(-1)[case.cell[0]] = False
    with pytest.raises(ValueError, match="every .cell, tower. pair must lie on a free cube"):
        build_graph(*args, free=blocked)
    towers = CubeTowers.from_pairs(case.shape3d, case.cell, case.tower, case.link_array)
    with pytest.raises(ValueError, match="every .cube, tower. pair must lie on a free cube"):
        build_implicit_graph(towers, case.safeness, blocked)
    with pytest.raises(ValueError, match="flight costs need the cell size"):
        build_implicit_graph(towers, case.safeness, case.free, rules=FlightRules(climb_per_100m=1.0))
    with pytest.raises(ValueError, match="safeness must have the box's shape"):
        build_implicit_graph(towers, case.safeness[:1], case.free)
    with pytest.raises(ValueError, match="Objective.handover must be finite and >= 0"):
        build_implicit_graph(towers, case.safeness, case.free, objective=Objective(handover=-1.0))


# --------------------------------------------------------------------------- implicit == explicit


def all_routes(case: Case, objective: Objective, rules: FlightRules, start: int):
    goals = np.array([f for f in case.covered if f != start])
    explicit = solve_explicit(case.explicit(objective, rules), start, goals, unreachable="none")
    implicit = solve_implicit(case.implicit(objective, rules), start, goals, unreachable="none")
    return goals, explicit, implicit


@pytest.mark.parametrize("seed", range(8))
@pytest.mark.parametrize("rules", RULES.values(), ids=RULES.keys())
@pytest.mark.parametrize("objective", OBJECTIVES.values(), ids=OBJECTIVES.keys())
def test_implicit_equals_explicit(seed, rules, objective):
    """Equal routes from one start to every other covered cube; costs as scipy's Dijkstra."""
    case = Case(seed, quantised=seed % 2 == 0, per_pair_hsr=seed % 4 >= 2)
    start = case.covered[seed % len(case.covered)]
    goals, explicit, implicit = all_routes(case, objective, rules, start)
    graph = case.explicit(objective, rules)
    for goal, a, b in zip(goals.tolist(), explicit, implicit, strict=True):
        assert (a is None) == (b is None)
        if a is None:
            with pytest.raises(NoRouteError):
                solve_route(graph, start, goal)
            continue
        assert_same_route(a, b)
        assert a.cells[0].tolist() == xyz(case, start) and a.cells[-1].tolist() == xyz(case, goal)
        assert a.weighted_cost == pytest.approx(solve_route(graph, start, goal).weighted_cost, rel=1e-9, abs=1e-12)


def test_cases_are_not_degenerate():
    """The random boxes above do produce routes, ties and handovers."""
    routes = []
    for seed in range(8):
        case = Case(seed, quantised=True, per_pair_hsr=False)
        routes += [r for r in all_routes(case, Objective(), FlightRules(), case.covered[0])[2] if r is not None]
    assert len(routes) > 50
    assert sum(r.handovers > 0 for r in routes) > 5
    assert max(len(r.cells) for r in routes) >= 5


@pytest.mark.parametrize("seed", range(6))
@pytest.mark.parametrize("rules", RULES.values(), ids=RULES.keys())
def test_implicit_cost_equals_networkx_on_oracle_edges(seed, rules):
    case = Case(seed, quantised=False, per_pair_hsr=seed % 2 == 1)
    objective = OBJECTIVES["paper"]
    g = nx.DiGraph()
    for (u, v), w in oracle_edges(case, objective, rules).items():
        g.add_edge(u, v, w=w)
    h, m, n = case.shape3d
    xyz = [(f % n, (f // n) % m, f // (m * n) + 1) for f in case.covered]
    start = case.covered[0]
    lengths = nx.single_source_dijkstra_path_length(g, ("c", xyz[0]), weight="w")
    goals, _, implicit = all_routes(case, objective, rules, start)
    for c, route in zip(xyz[1:], implicit, strict=True):
        expected = lengths.get(("c", c))
        assert (route is None) == (expected is None)
        if route is not None:
            assert route.weighted_cost == pytest.approx(expected, rel=1e-9, abs=1e-12)


def test_routes_never_cut_a_corner():
    checked = 0
    for seed in range(10):
        case = Case(seed, quantised=False, per_pair_hsr=False)
        for start in case.covered[::4]:
            for route in all_routes(case, OBJECTIVES["paper"], RULES["operational"], start)[2]:
                if route is None:
                    continue
                for a, b in itertools.pairwise(route.cells.tolist()):
                    d = tuple(q - p for p, q in zip(a, b, strict=True))
                    assert max(abs(v) for v in d) == 1
                    assert block_free(case.free, tuple(a), d)
                    checked += 1
    assert checked > 100


@pytest.mark.parametrize("corner_cutting", [True, False])
def test_move_masks_equal_brute_force(corner_cutting):
    """Bit o of a cube's mask (in column order) is set exactly when NEIGHBOUR_OFFSETS[o] = (dz, dy, dx) from it stays
    in the box, ends in a cube with pairs and, without corner cutting, has the cubes of its block between the two
    free; also after `without_cubes` blocks some cubes (their pairs stay, so moves into them keep their bit and are
    refused by their weight; the corners they block lose theirs)."""
    from bvlos.plan.moves import NEIGHBOUR_OFFSETS

    assert (NEIGHBOUR_OFFSETS[::-1] == -NEIGHBOUR_OFFSETS).all()  # move 25 - o reverses move o (the backward side)
    checked = set_bits = 0
    for seed in range(12):
        case = Case(seed, quantised=False, per_pair_hsr=False)
        graph = case.implicit(OBJECTIVES["paper"], FlightRules(corner_cutting=corner_cutting))
        h, m, n = case.shape3d
        blocked = case.covered[::3]
        for free, g in [(case.free, graph), (case.free.copy(), search.without_cubes(graph, blocked))]:
            for f in blocked if g is not graph else ():
                free[f // (m * n), (f // n) % m, f % n] = False
            covered = set(case.covered)
            for f in range(h * m * n):
                x, y, z = f % n, (f // n) % m, f // (m * n) + 1
                q = (y * n + x) * h + z - 1  # the column order (bvlos.plan.columns)
                for o, (dz, dy, dx) in enumerate(NEIGHBOUR_OFFSETS.tolist()):
                    t = (x + dx, y + dy, z + dz)
                    target = (t[2] - 1) * m * n + t[1] * n + t[0]
                    expected = (
                        f in covered
                        and 0 <= t[0] < n and 0 <= t[1] < m and 1 <= t[2] <= h
                        and target in covered
                        and (corner_cutting or all(
                            is_free(free, (x + a, y + b, z + e))
                            for a in {0, dx} for b in {0, dy} for e in {0, dz}
                            if (a, b, e) not in ((0, 0, 0), (dx, dy, dz))
                        ))
                    )  # fmt: skip
                    assert bool((int(g.col_moves[q]) >> o) & 1) == expected, (seed, f, o)
                    checked += 1
                    set_bits += expected
    assert checked > 10_000 and set_bits > 1_000


@pytest.mark.parametrize("seed", range(4))
def test_multi_goal_equals_single_goal(seed):
    case = Case(seed, quantised=True, per_pair_hsr=True)
    objective, rules = OBJECTIVES["weighted"], RULES["operational"]
    graph = case.implicit(objective, rules)
    start = case.covered[0]
    goals = np.array(case.covered[1:])
    multi = solve_implicit(graph, start, goals, unreachable="none")
    for goal, route in zip(goals.tolist(), multi, strict=True):
        (single,) = solve_implicit(graph, start, [goal], unreachable="none", bidirectional=False)
        assert (single is None) == (route is None)
        if route is not None:
            assert_same_route(single, route)


@pytest.mark.parametrize("seed", [0, 1, 2, 4, 5, 7])  # the middle cubes of seeds 3 and 6 reach no other
@pytest.mark.parametrize("rules", RULES.values(), ids=RULES.keys())
@pytest.mark.parametrize("objective", OBJECTIVES.values(), ids=OBJECTIVES.keys())
def test_bidirectional_implicit_equals_explicit(seed, rules, objective):
    """One goal at a time (the bidirectional search): equal routes on both graphs, the one-way costs."""
    case = Case(seed, quantised=seed % 2 == 0, per_pair_hsr=seed % 4 >= 2)
    start = case.covered[len(case.covered) // 2]
    goals, _, one_way = all_routes(case, objective, rules, start)
    explicit, implicit = case.explicit(objective, rules), case.implicit(objective, rules)
    found = 0
    for goal, want in zip(goals.tolist(), one_way, strict=True):
        (a,) = solve_explicit(explicit, start, [goal], unreachable="none")
        (b,) = solve_implicit(implicit, start, [goal], unreachable="none")
        assert (a is None) == (b is None) == (want is None)
        if a is None:
            continue
        found += 1
        assert_same_route(a, b)
        assert a.cells[0].tolist() == xyz(case, start) and a.cells[-1].tolist() == xyz(case, goal)
        assert b.weighted_cost == pytest.approx(want.weighted_cost, rel=1e-9, abs=1e-12)
        if objective == OBJECTIVES["paper"] and not rules.has_flight_costs:  # else equal costs, maybe other routes
            assert b.dependability == pytest.approx(want.dependability, rel=1e-9, abs=1e-300)
    assert found > 0


def test_bidirectional_heap_growth_and_misuse(monkeypatch):
    case = Case(11, quantised=True, per_pair_hsr=False)
    graph, explicit = case.implicit(Objective(), FlightRules()), case.explicit(Objective(), FlightRules())
    start, goals = case.covered[0], case.covered[1:]
    before = [solve_implicit(graph, start, [g], unreachable="none")[0] for g in goals]
    monkeypatch.setattr(search, "_HEAP_CAPACITY", 1)
    for goal, a in zip(goals, before, strict=True):
        for b in (solve_implicit(graph, start, [goal], unreachable="none")[0],
                  solve_explicit(explicit, start, [goal], unreachable="none")[0]):  # fmt: skip
            assert (a is None) == (b is None)
            if a is not None:
                assert_same_route(a, b)
    with pytest.raises(ValueError, match="a bidirectional search has one goal, not 2"):
        solve_implicit(graph, start, goals[:2], bidirectional=True)


def test_heap_growth_resumes_the_search(monkeypatch):
    """A heap that starts tiny is doubled many times; the routes do not change."""
    case = Case(11, quantised=True, per_pair_hsr=False)
    graph = case.implicit(Objective(), FlightRules())
    explicit = case.explicit(Objective(), FlightRules())
    start, goals = case.covered[0], np.array(case.covered[1:])
    before = solve_implicit(graph, start, goals, unreachable="none")
    before_explicit = solve_explicit(explicit, start, goals, unreachable="none")
    monkeypatch.setattr(search, "_HEAP_CAPACITY", 1)
    for a, b in zip(before, solve_implicit(graph, start, goals, unreachable="none"), strict=True):
        assert (a is None) == (b is None)
        if a is not None:
            assert_same_route(a, b)
    for a, b in zip(before_explicit, solve_explicit(explicit, start, goals, unreachable="none"), strict=True):
        assert (a is None) == (b is None)
        if a is not None:
            assert_same_route(a, b)


# --------------------------------------------------------------------------- errors and a worked route


def corridor():
    """1 x 5 x 1 box: cells x = 0..4 at z = 1, x = 2 blocked; towers over x = 0 and x = 4."""
    free = np.ones((1, 1, 5), dtype=bool)
    free[0, 0, 2] = False
    cell, tower = visible_pairs(free, [0, 4], [0, 0])
    link = np.full(cell.size, 0.8)
    towers = CubeTowers.from_pairs((1, 1, 5), cell, tower, link)
    return build_implicit_graph(towers, np.ones((1, 1, 5)), free), free


def test_unreachable_goal_and_bad_missions():
    graph, _ = corridor()
    # x = 0 sees tower 0 (|dx| <= 1); x = 3, 4 see tower 1; x = 1 sees tower 0; x = 2 is blocked
    with pytest.raises(NoRouteError, match=r"no path of free cells with tower coverage .* \[4\]"):
        solve_implicit(graph, 0, [4])
    assert solve_implicit(graph, 0, [4, 1], unreachable="none")[0] is None
    with pytest.raises(InputError, match="start and goal are the same cell"):
        solve_implicit(graph, 3, [4, 3])
    with pytest.raises(NoRouteError, match="no tower is visible from the start cell"):
        solve_implicit(graph, 2, [4])
    with pytest.raises(NoRouteError, match=r"no tower is visible from the goal cell\(s\) \[2\]"):
        solve_implicit(graph, 0, [2])
    with pytest.raises(ValueError, match="goal_flats .5. outside the box"):
        solve_implicit(graph, 0, [5])
    with pytest.raises(TypeError, match="goal_flats must be a 1-D array of integer"):
        solve_implicit(graph, 0, [1.0])
    with pytest.raises(ValueError, match='unreachable must be "raise" or "none"'):
        solve_implicit(graph, 0, [1], unreachable="skip")  # type: ignore[arg-type]


def test_corridor_route_by_hand():
    """x = 3 -> x = 4 under tower 1 at (4, 0): ½ attachment, then L = 0.8 into x = 4."""
    graph, _ = corridor()
    (route,) = solve_implicit(graph, 3, [4])
    assert route.cells.tolist() == [[3, 0, 1], [4, 0, 1]]
    assert route.towers.tolist() == [1, 1]
    assert route.dependability == pytest.approx(0.5 * 0.8, rel=1e-15)
    assert route.weighted_cost == pytest.approx(math.log(2) - math.log(0.8), rel=1e-15)
    assert route.handovers == 0
    # vertices in the explicit numbering: cells 0, 1, 3, 4 are cell vertices 0..3; pairs sorted by cube
    # then tower: (0,t0)=4, (1,t0)=5, (3,t1)=6, (4,t1)=7
    assert route.vertices.tolist() == [2, 6, 7, 3]
    assert graph.cell_vertex(3) == 2 and graph.cell_vertex(2) is None


@pytest.mark.parametrize("share", [0.0, 1e9])  # every search maps its buffers at once; none does
@pytest.mark.parametrize("min_bytes", [0, 1 << 40])  # our own maps, numpy's allocator
def test_search_buffers_are_filled_arrays(monkeypatch, min_bytes, share):
    from bvlos.plan import buffers

    monkeypatch.setattr(buffers, "POPULATE_MIN_BYTES", min_bytes)
    a = buffers.full(1000, np.inf)
    b = buffers.full(1000, -1, dtype=np.int32)
    assert a.shape == (1000,) and a.dtype == np.float64 and np.all(a == np.inf)
    assert b.dtype == np.int32 and np.all(b == -1)
    a[3], b[5] = 1.5, 7  # writable
    assert a[3] == 1.5 and b[5] == 7 and buffers.full(0, 0.0).size == 0
    for populate in (True, False):
        z = buffers.zeros(1000, np.int64, populate=populate)
        assert z.shape == (1000,) and z.dtype == np.int64 and not z.any()
        z[999] = 5
        assert z[999] == 5
    monkeypatch.setattr(search, "_HEAP_CAPACITY", 1)  # and a search on them gives the routes of the explicit graph
    monkeypatch.setattr(buffers, "POPULATE_SHARE", share)
    case = Case(5, quantised=True, per_pair_hsr=False)
    start = case.covered[len(case.covered) // 2]
    goals, explicit, implicit = all_routes(case, Objective(), FlightRules(), start)
    for a_route, b_route in zip(explicit, implicit, strict=True):
        assert (a_route is None) == (b_route is None)
        if a_route is not None:
            assert_same_route(a_route, b_route)
    graphs = case.explicit(Objective(), FlightRules()), case.implicit(Objective(), FlightRules())
    for goal in goals[:: max(1, len(goals) // 5)].tolist():  # both ways (one goal each)
        (a_route,) = solve_explicit(graphs[0], start, [goal], unreachable="none")
        (b_route,) = solve_implicit(graphs[1], start, [goal], unreachable="none")
        assert (a_route is None) == (b_route is None)
        if a_route is not None:
            assert_same_route(a_route, b_route)


def test_distance_labels_keep_order_and_value():
    """bvlos.plan.labels: label 0 is +inf, labels order as the distances reversed, and round-trip exactly."""
    from bvlos.plan.labels import INF_BITS, distance, distances, label

    d = np.array([0.0, 5e-324, 1e-300, 1e-12, 0.5, 0.6931471805599453, 1.0, 2.0 + 2**-51, 1e300, np.inf])
    labels = np.array([label(x) for x in d])
    assert labels[0] == INF_BITS == 0x7FF0000000000000 and labels[-1] == 0
    assert np.all(np.diff(labels) < 0)  # a smaller distance has a larger label
    assert distances(labels).tolist() == d.tolist()
    assert [distance(lab) for lab in labels] == d.tolist()
    assert label(-0.0 + 0.0) == INF_BITS  # a zero-weight edge from distance 0 (the kernels' -ln 1 = -0.0)
    assert not np.zeros(3, dtype=np.int64).any() and np.isinf(distances(np.zeros(3, dtype=np.int64))).all()
