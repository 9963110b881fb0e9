"""A* carried over to a widened corridor (bvlos.plan.carry) against a fresh search of the wider graph.

Random boxes with continuous weights (no two routes of equal cost): a narrow corridor (the columns within a few cells
of the start-goal line, its own window) is searched first, then a wider one that holds it (a larger window, offset in
the box); the carried search must return the fresh one's route and cost, settle fewer vertices, and refuse to carry
over when the narrow graph is not part of the wide one.
"""

from __future__ import annotations

import numpy as np
import pytest

from bvlos.plan.carry import SearchCarry
from bvlos.plan.cubetowers import CubeTowers
from bvlos.plan.moves import FlightRules
from bvlos.plan.search import build_implicit_graph, solve_implicit, solve_implicit_to_set
from test_timed_search import CELL, Box


def band(shape: tuple[int, int], a: tuple[int, int], b: tuple[int, int], width: float) -> np.ndarray:
    """bool (m, n): the columns within ``width`` cells of the segment a-b ((row, column) each)."""
    rows, cols = np.mgrid[: shape[0], : shape[1]]
    p = np.stack([rows, cols], axis=-1).astype(float)
    a_, b_ = np.array(a, float), np.array(b, float)
    t = np.clip(((p - a_) @ (b_ - a_)) / max(1e-9, (b_ - a_) @ (b_ - a_)), 0.0, 1.0)
    return np.linalg.norm(p - (a_ + t[..., None] * (b_ - a_)), axis=-1) <= width


def corridor_graph(box: Box, corridor: np.ndarray, rules: FlightRules, ground=None, link_scale=None, shift=0):
    """The graph of ``box`` cut to the window spanning ``corridor`` (bool (m, n)), pairs only in the corridor's
    columns: (graph, (row0, col0))."""
    h, m, n = box.shape3d
    rows, cols = np.flatnonzero(corridor.any(axis=1)), np.flatnonzero(corridor.any(axis=0))
    r0, r1, c0, c1 = rows[0], rows[-1] + 1, cols[0], cols[-1] + 1
    m2, n2 = r1 - r0, c1 - c0
    z, rem = np.divmod(box.cube, m * n)
    y, x = np.divmod(rem, n)
    free = box.free[:, r0:r1, c0:c1] & corridor[None, r0:r1, c0:c1]
    inside = (y >= r0) & (y < r1) & (x >= c0) & (x < c1)
    flat = z * m2 * n2 + (y - r0) * n2 + (x - c0)
    keep = inside & free.reshape(-1)[np.where(inside, flat, 0)]
    link = box.link if link_scale is None else box.link * link_scale
    towers = CubeTowers.from_pairs((h, m2, n2), flat[keep], box.tower[keep] + shift, link[keep], box.hsr[keep])
    cut = None if ground is None else ground[r0:r1, c0:c1]
    graph = build_implicit_graph(towers, box.safeness[:, r0:r1, c0:c1], free, rules=rules, cell_size=CELL, ground=cut)
    return graph, (int(r0), int(c0))


def flat_in(cube: tuple[int, int, int], shape3d: tuple[int, int, int], offset: tuple[int, int]) -> int:
    """Canonical flat index in a window at ``offset`` of the box cube (level, row, column)."""
    _, m, n = shape3d
    return cube[0] * m * n + (cube[1] - offset[0]) * n + cube[2] - offset[1]


RULES = [FlightRules(), FlightRules(corner_cutting=False), FlightRules(distance_per_km=20.0, climb_per_100m=0.5)]


def case(seed: int):
    rng = np.random.default_rng(seed)
    h, m, n = int(rng.integers(1, 4)), int(rng.integers(10, 16)), int(rng.integers(10, 16))
    box = Box(rng, (h, m, n), n_towers=4)
    box.free[:] = rng.random((h, m, n)) > 0.1  # obstacles, as Box's own
    start = (int(rng.integers(h)), 1, 1)
    goal = (int(rng.integers(h)), m - 2, n - 2)
    for c in (start, goal):  # both ends free and served by every tower
        box.free[c] = True
    flats = {int(np.ravel_multi_index(c, (h, m, n))) for c in (start, goal)}
    extra = [(f, t) for f in flats for t in range(4) if not np.any((box.cube == f) & (box.tower == t))]
    if extra:
        box.cube = np.concatenate([box.cube, [f for f, _ in extra]])
        box.tower = np.concatenate([box.tower, [t for _, t in extra]])
        box.link = np.concatenate([box.link, 0.5 + 0.4 * rng.random(len(extra))])
        box.hsr = np.concatenate([box.hsr, 0.4 + 0.5 * rng.random(len(extra))])
    narrow = band((m, n), start[1:], goal[1:], float(rng.uniform(0.8, 2.0)))
    wide = narrow | band((m, n), start[1:], goal[1:], float(rng.uniform(2.5, 5.0)))
    ground = rng.uniform(0.0, 30.0, (m, n)) if seed % 4 == 3 else None
    return box, start, goal, narrow, wide, RULES[seed % 3], ground


@pytest.mark.parametrize("seed", range(40))
def test_carried_search_equals_a_fresh_one(seed):
    box, start, goal, narrow, wide, rules, ground = case(seed)
    g1, o1 = corridor_graph(box, narrow, rules, ground)
    g2, o2 = corridor_graph(box, wide, rules, ground)
    s2, t2 = flat_in(start, g2.shape3d, o2), flat_in(goal, g2.shape3d, o2)
    fresh_stats: dict[str, int] = {}
    (fresh,) = solve_implicit(g2, s2, [t2], astar=True, unreachable="none", stats=fresh_stats)
    (plain,) = solve_implicit(g2, s2, [t2], bidirectional=False, unreachable="none")
    carry = SearchCarry(offset=o1)
    (first,) = solve_implicit(
        g1, flat_in(start, g1.shape3d, o1), [flat_in(goal, g1.shape3d, o1)], astar=True, unreachable="none",
        carry=carry,
    )  # fmt: skip
    assert carry.kept is not None
    carry.offset = o2
    stats: dict[str, int] = {}
    (carried,) = solve_implicit(g2, s2, [t2], astar=True, unreachable="none", stats=stats, carry=carry)
    assert carry.resumed
    assert (fresh is None) == (carried is None) == (plain is None)
    if fresh is None:
        return
    assert first is None or first.weighted_cost >= fresh.weighted_cost * (1 - 1e-12)  # the narrow graph costs more
    assert carried.weighted_cost == pytest.approx(fresh.weighted_cost, rel=1e-9)
    assert carried.weighted_cost == pytest.approx(plain.weighted_cost, rel=1e-9)
    assert carried.cells.tolist() == fresh.cells.tolist()  # continuous weights: the optimum is unique
    assert carried.towers.tolist() == fresh.towers.tolist()


@pytest.mark.parametrize("seed", range(12))
def test_carried_search_to_a_set_of_goals(seed):
    """A landing column (two levels of the goal column) as the goal set: the same goal and route as a fresh search."""
    box, start, goal, narrow, wide, rules, ground = case(100 + seed)
    h = box.shape3d[0]
    if h < 2:
        pytest.skip("a one-level box has no landing column")
    goals = [(z, goal[1], goal[2]) for z in (0, 1)]
    for c in goals:
        box.free[c] = True
    g1, o1 = corridor_graph(box, narrow, rules, ground)
    g2, o2 = corridor_graph(box, wide, rules, ground)
    s1, s2 = flat_in(start, g1.shape3d, o1), flat_in(start, g2.shape3d, o2)
    goals1 = [flat_in(c, g1.shape3d, o1) for c in goals if flat_in(c, g1.shape3d, o1) != s1]
    goals2 = [flat_in(c, g2.shape3d, o2) for c in goals if flat_in(c, g2.shape3d, o2) != s2]
    if not goals1 or g1.cell_vertex(s1) is None:
        pytest.skip("the start sees no tower or is the goal")
    fresh = solve_implicit_to_set(g2, s2, goals2, astar=True)
    carry = SearchCarry(offset=o1)
    solve_implicit_to_set(g1, s1, goals1, astar=True, carry=carry)
    carry.offset = o2
    carried = solve_implicit_to_set(g2, s2, goals2, astar=True, carry=carry)
    assert carry.resumed
    assert (fresh is None) == (carried is None)
    if fresh is not None:
        assert carried[0] == fresh[0]
        assert carried[1].weighted_cost == pytest.approx(fresh[1].weighted_cost, rel=1e-9)
        assert carried[1].cells.tolist() == fresh[1].cells.tolist()


def test_carried_search_settles_fewer_on_a_long_corridor():
    """A 1 x 8 x 80 box, the corridor widened by a few rows: going on from the narrow search settles fewer vertices
    than searching the wide corridor afresh, at the same cost."""
    rng = np.random.default_rng(7)
    box = Box(rng, (1, 9, 80), n_towers=0)
    box.free[:] = True
    cube, tower = [], []
    for f in range(9 * 80):
        for t in range(10):  # a tower every 8 columns, each serving 10 columns either side
            if abs(f % 80 - (8 * t + 4)) <= 10:
                cube.append(f)
                tower.append(t)
    box.cube, box.tower = np.array(cube), np.array(tower)
    box.link = 0.5 + 0.45 * rng.random(box.cube.size)
    box.hsr = 0.3 + 0.6 * rng.random(box.cube.size)
    start, goal = (0, 4, 1), (0, 4, 78)
    narrow = np.zeros((9, 80), bool)
    narrow[3:6] = True
    wide = np.zeros((9, 80), bool)
    wide[1:8] = True
    g1, o1 = corridor_graph(box, narrow, FlightRules())
    g2, o2 = corridor_graph(box, wide, FlightRules())
    s1, s2 = flat_in(start, g1.shape3d, o1), flat_in(start, g2.shape3d, o2)
    fresh_stats: dict[str, int] = {}
    (fresh,) = solve_implicit(g2, s2, [flat_in(goal, g2.shape3d, o2)], astar=True, stats=fresh_stats)
    carry = SearchCarry(offset=o1)
    solve_implicit(g1, s1, [flat_in(goal, g1.shape3d, o1)], astar=True, carry=carry)
    carry.offset = o2
    stats: dict[str, int] = {}
    (carried,) = solve_implicit(g2, s2, [flat_in(goal, g2.shape3d, o2)], astar=True, stats=stats, carry=carry)
    assert carry.resumed
    assert carried.weighted_cost == pytest.approx(fresh.weighted_cost, rel=1e-9)
    assert stats["settled"] < fresh_stats["settled"]


@pytest.mark.parametrize("what", ["weights", "goal", "window"])
def test_a_graph_that_does_not_hold_the_last_one_is_searched_afresh(what):
    """A link of the narrow corridor changed in the wide one, another goal, or a window that does not contain the old
    one: no carry-over (``resumed`` False), and the route is the fresh search's."""
    box, start, goal, narrow, wide, rules, ground = case(3)
    g1, o1 = corridor_graph(box, narrow, rules, ground)
    scale = None
    if what == "weights":  # one pair the narrow graph holds (a free cube of its corridor) gets a weaker link
        held = narrow.reshape(-1)[box.cube % narrow.size] & box.free.reshape(-1)[box.cube]
        scale = np.ones(box.link.size)
        scale[np.flatnonzero(held)[0]] = 0.9
    if what == "window":  # the wide corridor without the narrow window's first row: the old window sticks out
        assert o1[0] == 0 < start[1]
        wide = wide.copy()
        wide[0] = False
    g2, o2 = corridor_graph(box, wide, rules, ground, link_scale=scale)
    assert (o2[0] > o1[0]) == (what == "window")
    s2 = flat_in(start, g2.shape3d, o2)
    t2 = flat_in(goal if what != "goal" else (goal[0], goal[1] - 1, goal[2]), g2.shape3d, o2)
    carry = SearchCarry(offset=o1)
    solve_implicit(g1, flat_in(start, g1.shape3d, o1), [flat_in(goal, g1.shape3d, o1)], astar=True,
                   unreachable="none", carry=carry)  # fmt: skip
    carry.offset = o2
    (fresh,) = solve_implicit(g2, s2, [t2], astar=True, unreachable="none")
    (got,) = solve_implicit(g2, s2, [t2], astar=True, unreachable="none", carry=carry)
    assert not carry.resumed
    assert (fresh is None) == (got is None)
    if fresh is not None:
        assert got.cells.tolist() == fresh.cells.tolist()


@pytest.mark.parametrize("order", ["kept", "changed"])
def test_towers_numbered_anew_are_matched_by_their_keys(order):
    """The wide window numbers its towers from 2 (two towers of its own first): matched by key, the search carries
    over and returns the fresh route; keys whose order changed (a cube's pairs would be ordered otherwise) are
    refused."""
    box, start, goal, narrow, wide, rules, ground = case(5)
    g1, o1 = corridor_graph(box, narrow, rules, ground)
    g2, o2 = corridor_graph(box, wide, rules, ground, shift=2)
    old_keys = np.array([f"t{t}" for t in range(4)])
    new_keys = np.array(["x", "y"] + [f"t{t}" for t in (range(4) if order == "kept" else (1, 0, 2, 3))])
    s2, t2 = flat_in(start, g2.shape3d, o2), flat_in(goal, g2.shape3d, o2)
    (fresh,) = solve_implicit(g2, s2, [t2], astar=True, unreachable="none")
    carry = SearchCarry(offset=o1, tower_keys=old_keys)
    solve_implicit(g1, flat_in(start, g1.shape3d, o1), [flat_in(goal, g1.shape3d, o1)], astar=True,
                   unreachable="none", carry=carry)  # fmt: skip
    carry.offset, carry.tower_keys = o2, new_keys
    (got,) = solve_implicit(g2, s2, [t2], astar=True, unreachable="none", carry=carry)
    assert carry.resumed == (order == "kept")
    assert got.cells.tolist() == fresh.cells.tolist()
    assert got.weighted_cost == pytest.approx(fresh.weighted_cost, rel=1e-9)
