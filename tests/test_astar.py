"""A* over the implicit graph (bvlos.plan.bound, the kernels' ``bound``) against plain Dijkstra, on random boxes.

The bound is a lower bound of the cost to the goal and consistent, so A* returns Dijkstra's costs (to 1e-9) and, where
the least-cost route is unique (random continuous weights), the same route; with timed zones the time-aware search
settles every vertex with the label the plain one gives it, so the same route too.
"""

from __future__ import annotations

import itertools
import math

import numpy as np
import pytest

from bvlos.plan.bound import column_bound, tower_bound
from bvlos.plan.cubetowers import CubeTowers
from bvlos.plan.moves import FlightRules
from bvlos.plan.search import build_implicit_graph, goal_bound, solve_implicit, solve_implicit_to_set
from bvlos.plan.timed import TimeMask, solve_timed, time_mask
from test_search import OBJECTIVES, RULES, Case
from test_timed_search import CELL, SPEED, Box, brute_cases


def assert_same_route(a, b) -> None:
    assert a.cells.tolist() == b.cells.tolist()
    assert a.towers.tolist() == b.towers.tolist()
    assert a.weighted_cost == pytest.approx(b.weighted_cost, rel=1e-9, abs=1e-12)


@pytest.mark.parametrize("seed", [0, 1, 2, 4, 5, 7])  # the cubes of seeds 3 and 6 reach no other (test_search.py)
@pytest.mark.parametrize("rules", RULES.values(), ids=RULES.keys())
@pytest.mark.parametrize("objective", OBJECTIVES.values(), ids=OBJECTIVES.keys())
def test_astar_costs_equal_dijkstra(seed, rules, objective):
    """Every objective and flight rule, the paper's pairs (ties included: quantised links): from one start to every
    covered cube, A*'s cost is the one-way Dijkstra's; its route is a route (same ends)."""
    case = Case(seed, quantised=seed % 2 == 0, per_pair_hsr=seed % 4 >= 2)
    graph = case.implicit(objective, rules)
    found = 0
    for start, goal in itertools.product(case.covered[:2], case.covered):
        if goal == start:
            continue
        (a,) = solve_implicit(graph, start, [goal], bidirectional=False, unreachable="none")
        (b,) = solve_implicit(graph, start, [goal], astar=True, unreachable="none")
        assert (a is None) == (b is None)
        if a is None:
            continue
        found += 1
        assert b.weighted_cost == pytest.approx(a.weighted_cost, rel=1e-9, abs=1e-12)
        assert b.cells[0].tolist() == a.cells[0].tolist() and b.cells[-1].tolist() == a.cells[-1].tolist()
    assert found > 0


def random_rules(seed: int) -> FlightRules:
    return [FlightRules(), FlightRules(corner_cutting=False), FlightRules(distance_per_km=20.0, climb_per_100m=0.5)][
        seed % 3
    ]


@pytest.mark.parametrize("seed", range(40))
def test_astar_route_equals_dijkstra_where_unique(seed):
    """Random continuous L, P_HSR and P_GS (no two paths of equal cost): the same route, to every goal, one goal and a
    set of goals (a landing column), over flat ground and over terrain."""
    rng = np.random.default_rng(seed)
    box = Box(rng, (int(rng.integers(1, 4)), int(rng.integers(3, 9)), int(rng.integers(3, 9))), n_towers=4)
    if len(box.covered) < 3:
        pytest.skip("too few covered cubes")
    ground = rng.uniform(0.0, 30.0, box.shape3d[1:]) if seed % 2 else None
    graph = box.graph(random_rules(seed), ground=ground)
    start = int(rng.choice(box.covered))
    for goal in box.covered[:: max(1, len(box.covered) // 12)]:
        if goal == start:
            continue
        (a,) = solve_implicit(graph, start, [goal], bidirectional=False, unreachable="none")
        (b,) = solve_implicit(graph, start, [goal], astar=True, unreachable="none")
        assert (a is None) == (b is None)
        if a is not None:
            assert_same_route(a, b)
    goals = [int(g) for g in rng.choice([c for c in box.covered if c != start], size=2, replace=False)]
    a2 = solve_implicit_to_set(graph, start, goals, bidirectional=False)
    b2 = solve_implicit_to_set(graph, start, goals, astar=True)
    assert (a2 is None) == (b2 is None)
    if a2 is not None:
        assert a2[0] == b2[0]
        assert_same_route(a2[1], b2[1])


def test_timed_astar_equals_timed_dijkstra():
    """The time-aware search with switching zones (the brute-force boxes of tests/test_timed_search.py): A* gives the
    same route and times as the plain search, refused moves or not."""
    compared = refused = 0
    for box, start, goals, zones, buffer, t0 in brute_cases(200):
        mask = time_mask(box.shape3d, [z[0] for z in zones], [np.array(z[1]) for z in zones], buffer)
        graph = box.graph()
        kw = dict(cruise_speed_mps=SPEED, cell_size=CELL, start_time_s=t0)
        a = solve_timed(graph, start, sorted(goals), mask, **kw)
        b = solve_timed(graph, start, sorted(goals), mask, astar=True, **kw)
        assert (a is None) == (b is None)
        if a is None:
            continue
        compared += 1
        refused += a.refused > 0
        assert_same_route(a.route, b.route)
        assert b.times_s.tolist() == pytest.approx(a.times_s.tolist(), rel=1e-12)
    assert compared > 130 and refused > 30


@pytest.mark.parametrize("seed", range(4))
def test_timed_astar_empty_mask_on_a_wider_box(seed):
    rng = np.random.default_rng(100 + seed)
    box = Box(rng, (2, 12, 12), n_towers=5)
    graph = box.graph(FlightRules(distance_per_km=5.0))
    start, goal = box.covered[0], box.covered[-1]
    empty = TimeMask.empty(graph.n_cubes, buffer_s=0.0)
    a = solve_timed(graph, start, [goal], empty, cruise_speed_mps=SPEED, cell_size=CELL)
    b = solve_timed(graph, start, [goal], empty, cruise_speed_mps=SPEED, cell_size=CELL, astar=True)
    assert_same_route(a.route, b.route)
    assert b.settled <= a.settled


# --------------------------------------------------------------------------- the bound by hand


def test_column_bound_by_hand():
    """A 1 × 1 × 4 row of columns whose cheapest pairs weigh 1, 2, 3, 4, the goal in the last: h = cost of entering
    each later column, plus the horizontal run at distance_per_km (1 per 10 m move): 2 + 3 + 4 + 3 = 12 from the
    first (both shrunk by 1e-9)."""
    indptr = np.array([0, 1, 3, 4, 6])  # column-order tables of a (1, 1, 4) box
    w_move = np.array([1.0, 2.0, 5.0, 3.0, 4.0, 9.0])
    h = column_bound((1, 1, 4), indptr, w_move, [3], cell_size=10.0, distance_per_km=100.0)
    shrink = 1 - 1e-9
    assert h.tolist() == pytest.approx([12 * shrink, 9 * shrink, 5 * shrink, 0.0], rel=1e-13)
    # a column without pairs (the third) cannot be entered: the first two never reach the goal
    h = column_bound((1, 1, 4), np.array([0, 1, 3, 3, 5]), w_move[:5], [3])
    assert h.tolist() == pytest.approx([math.inf, math.inf, 3 * shrink, 0.0], rel=1e-13)


def test_tower_bound_by_hand():
    """Towers 0-1 share a cube, 1-2 share one, 3 shares none: from 0 two handovers (into 1, then into 2, the goal's),
    each at least the entered tower's least up-edge weight."""
    indptr = np.array([0, 2, 4, 5])
    tower = np.array([0, 1, 1, 2, 3])
    w_up = np.array([0.5, 0.7, 0.4, 0.9, 0.1])
    got = tower_bound(4, indptr, tower, w_up, [2])
    assert got.tolist() == pytest.approx([0.4 + 0.9, 0.9, 0.0, math.inf], rel=1e-8)


@pytest.mark.parametrize("seed", range(3))
def test_bound_is_a_lower_bound_of_every_vertex(seed):
    """Brute force on a 2 × 8 × 8 box: the bound of each pair vertex never exceeds its true cost to the goal (a
    backward Dijkstra over the explicit edges, from networkx)."""
    nx = pytest.importorskip("networkx")
    rng = np.random.default_rng(seed)
    box = Box(rng, (2, 8, 8), n_towers=5)
    graph = box.graph(FlightRules(distance_per_km=30.0))
    towers = graph.towers
    goal = box.covered[-1]
    bound = goal_bound(graph, [goal])
    h, m, n = box.shape3d
    g = nx.DiGraph()
    ind = towers.indptr
    pairs = {}
    for f in range(h * m * n):
        for k in range(ind[f], ind[f + 1]):
            pairs[(f, int(towers.tower[k]))] = k
    safe = graph.safeness
    for (f, t), k in pairs.items():
        g.add_edge(("c", f), ("p", f, t), w=-math.log(towers.handover_success[k]))
        g.add_edge(("p", f, t), ("c", f), w=0.0)
        z, y, x = f // (m * n), (f // n) % m, f % n
        for dz, dy, dx in itertools.product((-1, 0, 1), repeat=3):
            if (dz, dy, dx) == (0, 0, 0) or not (0 <= z + dz < h and 0 <= y + dy < m and 0 <= x + dx < n):
                continue
            f2 = f + dz * m * n + dy * n + dx
            k2 = pairs.get((f2, t))
            if k2 is None:
                continue
            w = (
                -math.log(safe[f2])
                - math.log(towers.link[k2])
                + 30.0 * CELL * math.sqrt(dz * dz + dy * dy + dx * dx) / 1000
            )
            g.add_edge(("p", f, t), ("p", f2, t), w=w)
    togo = nx.single_source_dijkstra_path_length(g.reverse(), ("c", goal), weight="w")
    checked = 0
    for (f, t), _k in pairs.items():
        if ("p", f, t) in togo:
            hb = bound.column[f % (m * n)] + bound.tower[t]
            assert hb <= togo[("p", f, t)] + 1e-9
            checked += 1
    assert checked > 50


def test_astar_settles_fewer_on_a_long_box():
    """A 1 × 6 × 60 corridor with a tower every 6 cells (each serving 8 cells either side): A* from one end to the
    other settles fewer vertices than Dijkstra, at the same cost."""
    h, m, n = 1, 6, 60
    cube, tower, link, hsr = [], [], [], []
    rng = np.random.default_rng(5)
    for y in range(m):
        for x in range(n):
            for t in range(10):
                if abs(x - (6 * t + 3)) <= 8:
                    cube.append(y * n + x)
                    tower.append(t)
                    link.append(0.9 - 0.05 * abs(x - (6 * t + 3)) / 8 + 0.01 * rng.random())
                    hsr.append(0.5)
    towers = CubeTowers.from_pairs((h, m, n), np.array(cube), np.array(tower), np.array(link), np.array(hsr))
    graph = build_implicit_graph(towers, np.full((h, m, n), 0.999), np.ones((h, m, n), bool))
    stats_a: dict[str, int] = {}
    stats_d: dict[str, int] = {}
    (a,) = solve_implicit(graph, 2 * n, [3 * n + n - 1], bidirectional=False, stats=stats_d)
    (b,) = solve_implicit(graph, 2 * n, [3 * n + n - 1], astar=True, stats=stats_a)
    assert_same_route(a, b)
    assert stats_a["settled"] < stats_d["settled"] / 2
