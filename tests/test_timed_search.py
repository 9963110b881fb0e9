"""The time-aware forward search (bvlos.plan.timed).

Oracles in this file, independent of the code under test:
- the one-way implicit search of bvlos.plan.search (an empty mask must give its routes, bit for bit);
- a graph built without the cubes of an always-active zone;
- a corridor and a terrain line whose times are worked out by hand (cell 10 m, 10 m/s: 1 s per straight move);
- a brute force on tiny boxes (``brute_optimum``): an exact A* over the states (cube, tower, move counts), walks with
  cycles included and no waiting, its weights written with ``math.log`` from the pairs, its times from the counts of
  straight, face-diagonal and space-diagonal moves, its mask test on the zones' raw (unmerged) intervals, and a
  static distance-to-goal (Bellman-Ford) as the heuristic and for the time after the last interval, when every move
  is free. It shares no code with the kernel.
"""

from __future__ import annotations

import heapq
import itertools
import math

import numpy as np
import pytest

from bvlos.errors import InputError, NoRouteError
from bvlos.plan.cubetowers import CubeTowers
from bvlos.plan.moves import FlightRules
from bvlos.plan.search import build_implicit_graph, solve_implicit, solve_implicit_to_set
from bvlos.plan.timed import TimeMask, solve_timed, time_mask

CELL = 10.0
SPEED = 10.0  # 1 s per straight move


# --------------------------------------------------------------------------- random boxes


class Box:
    """A small random box: free cubes, P_GS, and pairs (cube, tower, L, P_HSR) on the free cubes."""

    def __init__(self, rng: np.random.Generator, shape3d: tuple[int, int, int], *, n_towers: int = 3) -> None:
        h, m, n = shape3d
        self.shape3d = shape3d
        self.free = rng.random(shape3d) > 0.15
        self.safeness = 0.6 + 0.3 * rng.random(shape3d)  # < 1: every move costs > 0
        cube, tower, link, hsr = [], [], [], []
        for f in range(h * m * n):
            if not self.free.reshape(-1)[f]:
                continue
            for t in range(n_towers):
                if rng.random() < 0.7:
                    cube.append(f)
                    tower.append(t)
                    link.append(0.4 + 0.5 * rng.random())
                    hsr.append(0.3 + 0.6 * rng.random())
        self.cube, self.tower = np.array(cube, dtype=np.int64), np.array(tower, dtype=np.int64)
        self.link, self.hsr = np.array(link), np.array(hsr)
        self.covered = sorted(set(cube))

    def towers(self) -> CubeTowers:
        return CubeTowers.from_pairs(self.shape3d, self.cube, self.tower, self.link, self.hsr)

    def graph(self, rules: FlightRules = FlightRules(), free: np.ndarray | None = None, ground=None):
        free = self.free if free is None else free
        keep = free.reshape(-1)[self.cube]
        towers = CubeTowers.from_pairs(self.shape3d, self.cube[keep], self.tower[keep], self.link[keep], self.hsr[keep])
        return build_implicit_graph(towers, self.safeness, free, rules=rules, cell_size=CELL, ground=ground)


def assert_same_route(a, b) -> None:
    assert a.cells.tolist() == b.cells.tolist()
    assert a.towers.tolist() == b.towers.tolist()
    assert a.vertices.tolist() == b.vertices.tolist()
    assert a.weighted_cost == b.weighted_cost
    assert a.handovers == b.handovers


def flat_times(cells: np.ndarray, start_time: float) -> np.ndarray:
    """Arrival times along a route over flat ground: CELL·|Δ| / SPEED per move."""
    steps = np.linalg.norm(np.diff(cells.astype(float), axis=0), axis=1) * CELL / SPEED
    return start_time + np.concatenate([[0.0], np.cumsum(steps)])


# --------------------------------------------------------------------------- without timed zones


@pytest.mark.parametrize("seed", range(40))
def test_empty_mask_equals_the_one_way_search(seed):
    """No timed zone: the same route, to the bit, as solve_implicit(bidirectional=False), and with several goals as
    solve_implicit_to_set(bidirectional=False); times along the route as by hand; nothing refused."""
    rng = np.random.default_rng(seed)
    shape = (int(rng.integers(1, 4)), int(rng.integers(2, 7)), int(rng.integers(2, 7)))
    box = Box(rng, shape)
    rules = [FlightRules(), FlightRules(corner_cutting=False), FlightRules(distance_per_km=2.0, climb_per_100m=0.5)][
        seed % 3
    ]
    graph = box.graph(rules)
    if len(box.covered) < 3:
        pytest.skip("too few covered cubes")
    start, goal, other = (int(v) for v in rng.choice(box.covered, size=3, replace=False))
    empty = TimeMask.empty(graph.n_cubes, buffer_s=60.0)
    (expected,) = solve_implicit(graph, start, [goal], bidirectional=False, unreachable="none")
    got = solve_timed(graph, start, [goal], empty, cruise_speed_mps=SPEED, cell_size=CELL, start_time_s=7.0)
    assert (expected is None) == (got is None)
    if expected is not None:
        assert_same_route(got.route, expected)
        assert got.refused == 0
        assert got.times_s.shape == (len(expected.cells),)
        assert got.times_s == pytest.approx(flat_times(expected.cells, 7.0), rel=1e-12)
    to_set = solve_implicit_to_set(graph, start, [goal, other], bidirectional=False)
    got = solve_timed(graph, start, [goal, other], empty, cruise_speed_mps=SPEED, cell_size=CELL)
    assert (to_set is None) == (got is None)
    if to_set is not None:
        assert_same_route(got.route, to_set[1])


def test_cases_are_not_degenerate():
    """The random boxes above give routes with moves of every kind and handovers."""
    kinds, handovers, routes = set(), 0, 0
    for seed in range(40):
        rng = np.random.default_rng(seed)
        shape = (int(rng.integers(1, 4)), int(rng.integers(2, 7)), int(rng.integers(2, 7)))
        box = Box(rng, shape)
        if len(box.covered) < 3:
            continue
        graph = box.graph()
        start, goal, _ = (int(v) for v in rng.choice(box.covered, size=3, replace=False))
        got = solve_timed(graph, start, [goal], TimeMask.empty(graph.n_cubes), cruise_speed_mps=SPEED, cell_size=CELL)
        if got is not None:
            routes += 1
            handovers += got.route.handovers
            kinds |= set(np.abs(np.diff(got.route.cells, axis=0)).sum(axis=1).tolist())
    assert routes >= 30 and handovers >= 5 and kinds == {1, 2, 3}


def test_heap_growth_resumes_the_search(monkeypatch):
    """A heap of the least size is doubled many times; the route, its times and the counts do not change."""
    from bvlos.plan import search

    graph = corridor()
    mask = time_mask((1, 2, 10), [np.array([5])], [np.array([[100.0, 110.0]])], 3.0)
    before = solve_timed(graph, 0, [9], mask, cruise_speed_mps=SPEED, cell_size=CELL, start_time_s=95.0)
    monkeypatch.setattr(search, "_HEAP_CAPACITY", 1)
    after = solve_timed(graph, 0, [9], mask, cruise_speed_mps=SPEED, cell_size=CELL, start_time_s=95.0)
    assert_same_route(after.route, before.route)
    assert after.times_s.tolist() == before.times_s.tolist()
    assert (after.refused, after.settled) == (before.refused, before.settled)


@pytest.mark.parametrize("seed", range(20))
def test_always_active_zone_is_the_cubes_removed(seed):
    """A zone active from -inf to inf: the route of the graph built without its cubes (corner cutting on, so that the
    moves around them do not depend on them)."""
    rng = np.random.default_rng(100 + seed)
    box = Box(rng, (2, 5, 5))
    graph = box.graph()
    start, goal = (int(v) for v in rng.choice(box.covered, size=2, replace=False))
    others = [f for f in range(graph.n_cubes) if f not in (start, goal)]
    zone = rng.choice(others, size=int(rng.integers(2, 8)), replace=False)
    free = box.free.copy()
    free.reshape(-1)[zone] = False
    (expected,) = solve_implicit(box.graph(free=free), start, [goal], bidirectional=False, unreachable="none")
    mask = time_mask(graph.shape3d, [zone], [np.array([[-np.inf, np.inf]])], 60.0)
    got = solve_timed(graph, start, [goal], mask, cruise_speed_mps=SPEED, cell_size=CELL)
    assert (expected is None) == (got is None)
    if expected is not None:
        assert got.route.cells.tolist() == expected.cells.tolist()
        assert got.route.towers.tolist() == expected.towers.tolist()
        assert got.route.weighted_cost == expected.weighted_cost
        assert not set(zone.tolist()) & set(((got.route.cells[:, 2] - 1) * 25 + got.route.cells[:, 1] * 5
                                              + got.route.cells[:, 0]).tolist())  # fmt: skip


# --------------------------------------------------------------------------- by hand


def corridor():
    """1 level, 2 rows of 10 cubes, one tower; row y = 0 (L = 0.9) is cheaper than row y = 1 (L = 0.8)."""
    shape = (1, 2, 10)
    cube = np.arange(20)
    towers = CubeTowers.from_pairs(shape, cube, np.zeros(20, dtype=np.int64), np.where(cube < 10, 0.9, 0.8))
    return build_implicit_graph(towers, np.full(shape, 0.9), np.ones(shape, dtype=bool))


@pytest.mark.parametrize(
    ("start_time", "through"),
    [(0.0, True), (90.5, True), (90.999, True), (91.0, False), (95.0, False), (97.0, False), (120.0, True)],
)
def test_corridor_zone_opening_at_100_s(start_time, through):
    """A zone over cube (5, 0) opens at t = 100 s (until 110 s), buffer 3 s. The straight route along y = 0 is in cube 5
    from t0 + 4 (leaving cube 4) to t0 + 6 (reaching cube 6): it passes when t0 + 6 + 3 < 100, i.e. t0 < 91, or
    when t0 + 4 - 3 >= 110, i.e. t0 >= 109; else it detours through (5, 1) by two diagonal moves of √2 s."""
    graph = corridor()
    mask = time_mask((1, 2, 10), [np.array([5])], [np.array([[100.0, 110.0]])], 3.0)
    got = solve_timed(graph, 0, [9], mask, cruise_speed_mps=SPEED, cell_size=CELL, start_time_s=start_time)
    t0 = start_time
    if through:
        assert got.route.cells[:, :2].tolist() == [[x, 0] for x in range(10)]
        assert got.times_s.tolist() == pytest.approx([t0 + x for x in range(10)], abs=1e-9)
        assert got.refused == 0 or 95 <= t0 + 6 + 3 + math.sqrt(2) - 1 <= 100 + 3  # refused: leaving 5 for (6, 1) late
        assert got.route.weighted_cost == pytest.approx(-math.log(0.5) - 9 * math.log(0.9 * 0.9), rel=1e-14)
    else:
        assert got.route.cells[:, :2].tolist() == [[x, 1 if x == 5 else 0] for x in range(10)]
        r2 = math.sqrt(2)
        expected = [t0 + x for x in range(5)] + [t0 + 4 + r2] + [t0 + 4 + 2 * r2 + k for k in range(4)]
        assert got.times_s.tolist() == pytest.approx(expected, abs=1e-9)
        assert got.refused > 0
        cost = -math.log(0.5) - 8 * math.log(0.9 * 0.9) - math.log(0.9 * 0.8)
        assert got.route.weighted_cost == pytest.approx(cost, rel=1e-14)


def test_zone_over_the_start_or_the_goal():
    graph = corridor()
    mask = time_mask((1, 2, 10), [np.array([0])], [np.array([[5.0, 6.0]])], 1.0)
    # the start cube is occupied over [0, t0] (the take-off) and [t0, t0 + 1] (the first move, 1 or √2 s): blocked
    # when t0 + 1 + 1 >= 5 (the zone from 5 s, buffer 1 s)
    for t0, found in [(7.0, False), (4.5, False), (3.0, False), (2.999, True), (0.0, True)]:
        got = solve_timed(graph, 0, [9], mask, cruise_speed_mps=SPEED, cell_size=CELL, start_time_s=t0)
        assert (got is not None) == found, t0
    # a goal column of two cubes: (9, 0) closed at arrival, (9, 1) is reached instead
    mask = time_mask((1, 2, 10), [np.array([9])], [np.array([[0.0, 1e9]])], 0.0)
    got = solve_timed(graph, 0, [9, 19], mask, cruise_speed_mps=SPEED, cell_size=CELL)
    assert got.route.cells[-1].tolist() == [9, 1, 1]
    assert solve_timed(graph, 0, [9], mask, cruise_speed_mps=SPEED, cell_size=CELL) is None


def test_terrain_durations_by_hand():
    """Cell 40 m, 10 m/s, ground 0, 30, 10 m under x = 0, 1, 2; only (0, z=1), (1, z=2), (2, z=2) are free.
    Move 1 climbs a level and the ground: √(40² + (40 + 30)²) = √6500 m; move 2 is level over ground falling 20 m:
    √(40² + 20²) = √2000 m."""
    shape = (2, 1, 3)
    free = np.zeros(shape, dtype=bool)
    free[0, 0, 0] = free[1, 0, 1] = free[1, 0, 2] = True
    cube = np.array([0, 4, 5])
    towers = CubeTowers.from_pairs(shape, cube, np.zeros(3, dtype=np.int64), np.full(3, 0.9))
    graph = build_implicit_graph(towers, np.full(shape, 0.9), free)
    ground = np.array([[0.0, 30.0, 10.0]])
    got = solve_timed(graph, 0, [5], TimeMask.empty(6), cruise_speed_mps=10.0, cell_size=40.0, ground=ground,
                      start_time_s=12.0)  # fmt: skip
    assert got.route.cells.tolist() == [[0, 0, 1], [1, 0, 2], [2, 0, 2]]
    a, b = math.sqrt(6500) / 10, math.sqrt(2000) / 10
    assert got.times_s.tolist() == pytest.approx([12.0, 12.0 + a, 12.0 + a + b], rel=1e-14)
    flat = solve_timed(graph, 0, [5], TimeMask.empty(6), cruise_speed_mps=10.0, cell_size=40.0)
    assert flat.times_s.tolist() == pytest.approx([0.0, math.sqrt(2) * 4, math.sqrt(2) * 4 + 4], rel=1e-14)


def test_times_align_with_the_cells_at_a_handover():
    """Tower 0 sees x = 0..2, tower 1 x = 2..4 (1 × 1 × 5): the route hands over in cube 2; one time per route cell."""
    shape = (1, 1, 5)
    cube = np.array([0, 1, 2, 2, 3, 4])
    tower = np.array([0, 0, 0, 1, 1, 1])
    graph = build_implicit_graph(CubeTowers.from_pairs(shape, cube, tower, np.full(6, 0.9)), np.full(shape, 0.9),
                                 np.ones(shape, dtype=bool))  # fmt: skip
    got = solve_timed(graph, 0, [4], TimeMask.empty(5), cruise_speed_mps=SPEED, cell_size=CELL, start_time_s=2.0)
    assert got.route.handovers == 1
    assert got.route.cells[:, 0].tolist() == [0, 1, 2, 3, 4]
    assert got.route.towers.tolist() == [0, 0, 0, 1, 1]
    assert got.times_s.tolist() == [2.0, 3.0, 4.0, 5.0, 6.0]


def test_time_mask_groups_and_merges():
    """Zones A (cubes 0, 1; [0, 10), [5, 20)) and B (cubes 1, 2; [20, 30), [40, 50)): three groups, A's intervals
    merged to [0, 20), cube 1's to [0, 30), [40, 50) (touching intervals joined); empty intervals dropped."""
    mask = time_mask(
        (1, 2, 3),
        [np.array([0, 1]), np.array([2, 1, 2])],
        [np.array([[5.0, 20.0], [0.0, 10.0], [3.0, 3.0]]), np.array([[40.0, 50.0], [20.0, 30.0]])],
        2.0,
    )
    assert mask.n_groups == 3
    assert mask.group[3:].tolist() == [-1, -1, -1]
    spans = {}
    for c in range(3):
        k = mask.group[c]
        lo, hi = mask.indptr[k], mask.indptr[k + 1]
        spans[c] = list(zip(mask.start_s[lo:hi].tolist(), mask.end_s[lo:hi].tolist(), strict=True))
    assert spans == {0: [(0.0, 20.0)], 1: [(0.0, 30.0), (40.0, 50.0)], 2: [(20.0, 30.0), (40.0, 50.0)]}
    # blocked over [a, b] when an interval [s, e) meets [a - 2, b + 2]
    assert mask.blocked(0, 21.0, 22.0) and not mask.blocked(0, 22.0, 23.0)
    assert mask.blocked(2, 12.0, 18.0) and not mask.blocked(2, 12.0, 17.999)
    assert mask.blocked(1, 35.0, 38.0) and not mask.blocked(1, 32.0, 37.9)
    assert not mask.blocked(4, -1e9, 1e9)
    with pytest.raises(ValueError, match="buffer_s must be finite and >= 0"):
        time_mask((1, 2, 3), [], [], -1.0)
    with pytest.raises(ValueError, match="NaN"):
        time_mask((1, 2, 3), [np.array([0])], [np.array([[np.nan, 1.0]])], 0.0)
    with pytest.raises(ValueError, match="outside 0..5"):
        time_mask((1, 2, 3), [np.array([6])], [np.array([[0.0, 1.0]])], 0.0)


def test_bad_missions():
    graph = corridor()
    empty = TimeMask.empty(20)
    kw = {"cruise_speed_mps": SPEED, "cell_size": CELL}
    with pytest.raises(InputError, match="start and goal are the same cell"):
        solve_timed(graph, 3, [3], empty, **kw)
    with pytest.raises(ValueError, match="cruise_speed_mps must be finite and > 0"):
        solve_timed(graph, 0, [3], empty, cruise_speed_mps=0.0, cell_size=CELL)
    with pytest.raises(ValueError, match="start_time_s must be finite and >= 0"):
        solve_timed(graph, 0, [3], empty, start_time_s=-1.0, **kw)
    with pytest.raises(ValueError, match="the time mask covers 5 cubes, the box 20"):
        solve_timed(graph, 0, [3], TimeMask.empty(5), **kw)
    with pytest.raises(ValueError, match="ground must have the box's ground shape"):
        solve_timed(graph, 0, [3], empty, ground=np.zeros((3, 3)), **kw)
    towers = CubeTowers.from_pairs((1, 1, 3), np.array([0, 1]), np.array([0, 0]), np.array([0.9, 0.9]))
    small = build_implicit_graph(towers, np.full((1, 1, 3), 0.9), np.ones((1, 1, 3), dtype=bool))
    with pytest.raises(NoRouteError, match="no tower is visible from the start cell"):
        solve_timed(small, 2, [0], TimeMask.empty(3), **kw)
    assert solve_timed(small, 0, [2], TimeMask.empty(3), **kw) is None  # the goal sees no tower


# --------------------------------------------------------------------------- brute force


OFFS = [d for d in itertools.product((-1, 0, 1), repeat=3) if d != (0, 0, 0)]  # (dx, dy, dz)


class Brute:
    """The brute force's view of a box and its zones: pairs, moves, weights, the mask test on the raw intervals and the
    static distance to the goals. ``zones``: [(cubes, [(s, e), ...])]."""

    def __init__(self, box: Box, goals: set[int], zones, buffer: float) -> None:
        self.shape3d = box.shape3d
        self.pairs: dict[int, dict[int, tuple[float, float]]] = {}
        for f, t, lk, p in zip(box.cube.tolist(), box.tower.tolist(), box.link.tolist(), box.hsr.tolist(), strict=True):
            self.pairs.setdefault(f, {})[t] = (lk, p)
        self.safe = box.safeness.reshape(-1)
        self.goals = goals
        self.buffer = buffer
        self.covering: dict[int, list[tuple[float, float]]] = {}
        for cubes, spans in zones:
            for c in cubes:
                self.covering.setdefault(int(c), []).extend((s, e) for s, e in spans if e > s)
        ends = [e for spans in self.covering.values() for _, e in spans]
        self.t_free = max(ends, default=-math.inf) + buffer  # from then on no move is refused
        self.togo = self._static_distance_to_goal()

    def neighbours(self, f):
        """(g, number of coordinates changed) of the 26-neighbours of cube f."""
        h, m, n = self.shape3d
        x, y, z = f % n, (f // n) % m, f // (m * n)
        for dx, dy, dz in OFFS:
            if 0 <= x + dx < n and 0 <= y + dy < m and 0 <= z + dz < h:
                yield (z + dz) * m * n + (y + dy) * n + x + dx, abs(dx) + abs(dy) + abs(dz)

    def moves(self, f, t):
        """(g, k, weight) of the moves out of pair (f, t)."""
        for g, k in self.neighbours(f):
            if t in self.pairs.get(g, {}):
                yield g, k, -math.log(self.safe[g]) - math.log(self.pairs[g][t][0])

    def handovers(self, f, t):
        """(t2, weight) of the handovers at cube f away from tower t."""
        return [(t2, -math.log(p)) for t2, (_, p) in self.pairs[f].items() if t2 != t]

    def blocked(self, c, a, b):
        return any(s <= b + self.buffer and a - self.buffer < e for s, e in self.covering.get(c, []))

    def _static_distance_to_goal(self):
        """Per (cube, tower), the least cost to a goal without the zones (Bellman-Ford)."""
        togo = {(f, t): (0.0 if f in self.goals else math.inf) for f in self.pairs for t in self.pairs[f]}
        changed = True
        while changed:
            changed = False
            for (f, t), d in togo.items():
                best = min([d] + [w + togo[(g, t)] for g, _, w in self.moves(f, t)]
                           + [w + togo[(f, t2)] for t2, w in self.handovers(f, t)])  # fmt: skip
                if best < d:
                    togo[(f, t)], changed = best, True
        return togo


def brute_optimum(box: Box, start: int, goals: set[int], zones, buffer: float, t0: float, simple: bool = False):
    """The least weighted cost of a walk (cycles allowed, no waiting) from ``start`` to a goal that never occupies a
    cube of an active zone: (cost, cube path) or None; A* on the static distance to the goals. ``simple``: of a path
    that visits no cube twice (the state then holds the path)."""
    b = Brute(box, goals, zones, buffer)
    step = [CELL * math.sqrt(k) / SPEED for k in (1, 2, 3)]

    def when(counts):
        return t0 + sum(c * s for c, s in zip(counts, step, strict=True))

    if b.blocked(start, 0.0, t0):
        return None
    heap = []
    for t, (_, p) in b.pairs[start].items():
        heapq.heappush(heap, (-math.log(p) + b.togo[(start, t)], -math.log(p), (0, 0, 0), start, t, (start,), False))
    seen = set()
    while heap:
        key, cost, counts, f, t, path, done = heapq.heappop(heap)
        if not math.isfinite(key):
            return None
        if done or f in goals:
            return key, path
        state = (f, t, counts, frozenset(path) if simple else None)
        if state in seen:
            continue
        seen.add(state)
        tf = when(counts)
        if tf >= b.t_free and not simple:  # every move is free from here: the static rest
            heapq.heappush(heap, (cost + b.togo[(f, t)], cost, counts, f, t, path, True))
            continue
        for t2, w in b.handovers(f, t):
            heapq.heappush(heap, (cost + w + b.togo[(f, t2)], cost + w, counts, f, t2, path, False))
        for g, k, w in b.moves(f, t):
            c2 = tuple(c + (i == k - 1) for i, c in enumerate(counts))
            tg = when(c2)
            if (simple and g in path) or b.blocked(f, tf, tg) or b.blocked(g, tf, tg):
                continue
            heapq.heappush(heap, (cost + w + b.togo[(g, t)], cost + w, c2, g, t, (*path, g), False))
    return None


def violations(box: Box, cells: np.ndarray, times: np.ndarray, zones, buffer: float, t0: float) -> int:
    """Moves (and the take-off) of a route that occupy a cube of an active zone, from the raw intervals."""
    h, m, n = box.shape3d
    flat = ((cells[:, 2] - 1) * m * n + cells[:, 1] * n + cells[:, 0]).tolist()
    spans_of: dict[int, list] = {}
    for cubes, spans in zones:
        for c in cubes:
            spans_of.setdefault(int(c), []).extend(spans)

    def blocked(c, a, b):
        return any(e > s and s <= b + buffer and a - buffer < e for s, e in spans_of.get(c, []))

    bad = int(blocked(flat[0], 0.0, t0))
    for i in range(len(flat) - 1):
        bad += blocked(flat[i], times[i], times[i + 1]) or blocked(flat[i + 1], times[i], times[i + 1])
    return bad


def brute_cases(count: int):
    """Random tiny boxes (4 × 3 × 1 and 3 × 3 × 2) with one to three switching zones of one to four cubes, each active
    over one or two intervals within the first 12 s (moves take 1, √2, √3 s), buffer 0 or 0.5 s, take-off 0-2 s."""
    for seed in range(count):
        rng = np.random.default_rng(10_000 + seed)
        box = Box(rng, [(1, 3, 4), (2, 3, 3)][seed % 2])
        if len(box.covered) < 3:
            continue
        start = int(rng.choice(box.covered))
        goals = {int(g) for g in rng.choice([c for c in box.covered if c != start], size=1 + seed % 2, replace=False)}
        zones = []
        for _ in range(int(rng.integers(1, 4))):
            cubes = rng.choice([c for c in range(box.free.size) if c != start], size=int(rng.integers(1, 5)),
                               replace=False)  # fmt: skip
            starts = rng.uniform(0.0, 8.0, size=rng.integers(1, 3))
            zones.append((cubes, [(float(a), float(a + rng.uniform(0.5, 4.0))) for a in starts]))
        yield box, start, goals, zones, float(rng.choice([0.0, 0.5])), float(rng.uniform(0.0, 2.0))


def test_brute_force_optimum(capsys):
    """400 random tiny boxes: the timed search never violates the mask, its cost is never below the exact optimum over
    walks (nor below the optimum over simple paths when its route is one), and equals both when nothing was refused.
    The gaps are printed (``-s``)."""
    boxes = routes = refused = 0
    gaps: dict[str, list[float]] = {"walks": [], "simple paths": []}
    missed = {"walks": 0, "simple paths": 0}
    for box, start, goals, zones, buffer, t0 in brute_cases(400):
        boxes += 1
        mask = time_mask(box.shape3d, [z[0] for z in zones], [np.array(z[1]) for z in zones], buffer)
        got = solve_timed(box.graph(), start, sorted(goals), mask, cruise_speed_mps=SPEED, cell_size=CELL,
                          start_time_s=t0)  # fmt: skip
        exact = {
            "walks": brute_optimum(box, start, goals, zones, buffer, t0),
            "simple paths": brute_optimum(box, start, goals, zones, buffer, t0, simple=True),
        }
        simple = exact["simple paths"]
        if simple is not None:  # the brute force's own path keeps out of the zones too (a check of the brute force)
            h, m, n = box.shape3d
            cells = np.array([(f % n, (f // n) % m, f // (m * n) + 1) for f in simple[1]])
            assert violations(box, cells, flat_times(cells, t0), zones, buffer, t0) == 0
        if got is None:
            for kind, best in exact.items():
                missed[kind] += best is not None
            continue
        routes += 1
        refused += got.refused > 0
        assert violations(box, got.route.cells, got.times_s, zones, buffer, t0) == 0
        assert got.times_s == pytest.approx(flat_times(got.route.cells, t0), rel=1e-12)
        cost = got.route.weighted_cost
        cubes = [tuple(c) for c in got.route.cells.tolist()]
        for kind, best in exact.items():
            if kind == "simple paths" and len(set(cubes)) < len(cubes):
                continue  # a route through a cube twice (under two towers) is no simple path
            assert best is not None
            assert cost >= best[0] * (1 - 1e-12)
            if got.refused == 0:
                assert cost == pytest.approx(best[0], rel=1e-12)
            if cost > best[0] * (1 + 1e-12):
                gaps[kind].append(100 * (cost - best[0]) / best[0])
    with capsys.disabled():
        print(f"\ntimed search vs exact, {boxes} boxes: {routes} routes found, {refused} of them with moves refused")
        for kind, values in gaps.items():
            spread = f" (largest {max(values):.1f} %, median {np.median(values):.1f} %)" if values else ""
            print(f"  over {kind}: {len(values)} with a gap{spread}; {missed[kind]} exact routes where none was found")
    assert routes >= 250 and refused >= 30  # the cases exercise the mask
