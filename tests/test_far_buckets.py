"""The implicit searches' queue (a 4-ary near heap over far buckets, bvlos.plan.farbuckets) pops in (key, id) order,
checked against Python's heapq on random push and pop sequences: ties, keys below the current bucket, one key for
every entry, spreads that need the overflow, a pool and a heap that must grow."""

from __future__ import annotations

import heapq

import numba
import numpy as np
import pytest

from bvlos.plan import farbuckets as fb
from bvlos.plan import search, timed
from bvlos.plan.carry import SearchCarry
from bvlos.plan.heap import pop, push
from bvlos.plan.kernels import SearchBuffers
from bvlos.plan.search import solve_implicit, solve_implicit_to_set
from bvlos.plan.timed import solve_timed, time_mask
from test_carry import case, corridor_graph, flat_in
from test_search import OBJECTIVES, RULES, Case
from test_timed_search import CELL, SPEED, Box, brute_cases


@numba.njit
def _drive(far, hkey, hid, size, steps, incs, fanout, pops, spare, counter):
    """Pop and push as the implicit kernel does: each step pops the least entry and pushes ``fanout[i]`` entries keyed
    the popped key plus ``incs``; returns the popped keys and ids so far, the state, and whether it stopped for room."""
    out_k = np.empty(steps)
    out_v = np.empty(steps, dtype=np.int64)
    j = counter[0]
    for i in range(pops, steps):
        size, go = fb.ready_to_pop(far, hkey, hid, size, spare)
        if not go:  # empty, or short of room
            return out_k[: i - pops], out_v[: i - pops], size, i, size > 0 or fb.far_entries(far) > 0
        d, v = pop(hkey, hid, size)
        size -= 1
        out_k[i - pops], out_v[i - pops] = d, v
        for k in range(fanout[i]):
            key = d + incs[j % incs.size]
            j += 1
            counter[0] = j
            vid = (v * 7 + k * 13 + j) % 100_003
            if fb.is_near(far.meta, far.imeta, key):
                push(hkey, hid, size, key, vid)
                size += 1
            else:
                fb.push_far(far, key, vid)
    return out_k[: steps - pops], out_v[: steps - pops], size, steps, False


def _reference(steps, incs, fanout):
    """The same sequence with heapq: (key, id) popped."""
    heap = [(0.0, 0)]
    out = []
    j = 0
    for i in range(steps):
        if not heap:
            break
        d, v = heapq.heappop(heap)
        out.append((d, v))
        for k in range(fanout[i]):
            key = d + incs[j % incs.size]
            j += 1
            heapq.heappush(heap, (key, (v * 7 + k * 13 + j) % 100_003))
    return out


def _queue_pops(steps, incs, fanout, n_blocks=16, heap=64):
    far = fb.far_buckets(n_blocks, np.int64, target=64, spill_size=512)
    hkey, hid = np.empty(heap), np.empty(heap, dtype=np.int64)
    hkey[0], hid[0] = 0.0, 0
    size, done, keys, ids, counter = 1, 0, [], [], np.zeros(1, dtype=np.int64)
    while True:
        k, v, size, done, short = _drive(far, hkey, hid, size, steps, incs, fanout, done, 30, counter)
        keys.extend(k.tolist())
        ids.extend(v.tolist())
        if not short:
            return list(zip(keys, ids, strict=True)), far
        buf, far = search.grown_queue(SearchBuffers(np.zeros(1), np.zeros(1, np.int64), hkey, hid), far, size, 30)
        hkey, hid = buf.hkey, buf.hid


@pytest.mark.parametrize(
    "name, incs",
    [
        ("continuous", lambda rng: rng.random(5000)),
        ("ties", lambda rng: rng.integers(0, 4, 5000) * 0.25),  # many equal keys, ids break them
        ("zero steps", lambda rng: np.where(rng.random(5000) < 0.5, 0.0, rng.random(5000) * 1e-3)),
        ("heavy tail", lambda rng: rng.pareto(1.0, 5000)),  # spreads beyond the circular window: the overflow
        ("below", lambda rng: rng.random(5000) - 0.3),  # keys below the popped one (an inconsistent bound)
    ],
)
def test_the_queue_pops_what_heapq_pops(name, incs) -> None:
    rng = np.random.default_rng(7)
    inc = incs(rng)
    steps = 60_000
    fanout = rng.integers(0, 4, steps)
    fanout[:2000] = 3  # grow past the spill size early
    got, far = _queue_pops(steps, inc, fanout)
    want = _reference(steps, inc, fanout)
    assert len(got) == len(want)
    assert got == want
    assert far.nxt.size > 16  # the pool grew, and far entries were used


def test_one_key_for_every_entry() -> None:
    steps = 20_000
    fanout = np.full(steps, 2)
    fanout[1::2] = 0
    got, _ = _queue_pops(steps, np.zeros(1), fanout)
    assert got == _reference(steps, np.zeros(1), fanout)


def _tiny(n_blocks: int = 4 * (fb.N_BUCKETS + 1), id_dtype=np.int32, **_) -> fb.FarBuckets:
    """Far buckets that take entries from a near heap of 8 (buckets of about 2): every search uses them."""
    return fb.far_buckets(n_blocks, id_dtype, target=2, spill_size=8)


def _routes(graph, start, goals):
    """What the searches of one mission return, and settle: A*, one-way Dijkstra, to a set of goals."""
    out = []
    for kwargs in ({"astar": True}, {"bidirectional": False}):
        for goal in goals:
            stats: dict[str, int] = {}
            (r,) = solve_implicit(graph, start, [goal], unreachable="none", stats=stats, **kwargs)
            out.append(None if r is None else (r.cells.tolist(), r.towers.tolist(), r.weighted_cost, stats["settled"]))
        stats = {}
        r2 = solve_implicit_to_set(graph, start, goals, stats=stats, **kwargs)
        out.append(None if r2 is None else (r2[0], r2[1].cells.tolist(), r2[1].weighted_cost, stats["settled"]))
    return out


@pytest.mark.parametrize("seed", range(12))
def test_searches_through_far_buckets_are_the_heaps(seed, monkeypatch) -> None:
    """Random boxes (ties included: quantised weights on odd seeds), searched with the default queue (these boxes never
    fill its near heap: a 4-ary heap alone) and with one that puts all but 8 entries in far buckets: the same routes,
    the same costs to the bit and the same vertices settled, as the pop order is the same."""
    if seed % 2:  # the paper's pairs with quantised links: many ties
        tied = Case([0, 1, 2, 4, 5, 7][seed // 2], quantised=True, per_pair_hsr=False)  # 3, 6: no route
        graph, covered = tied.implicit(OBJECTIVES["paper"], RULES["paper"]), list(tied.covered)
    else:
        rng = np.random.default_rng(seed)
        box = Box(rng, (int(rng.integers(2, 5)), int(rng.integers(8, 16)), int(rng.integers(8, 16))), n_towers=5)
        graph, covered = box.graph(search.FlightRules()), list(box.covered)
    if len(covered) < 4:
        pytest.skip("too few covered cubes")
    start = int(covered[0])
    goals = [int(g) for g in covered[-3:] if g != start]
    want = _routes(graph, start, goals)
    monkeypatch.setattr(search, "far_buckets", _tiny)
    assert _routes(graph, start, goals) == want


@pytest.mark.parametrize("seed", range(6))
def test_a_carried_search_through_far_buckets(seed, monkeypatch) -> None:
    """The widened corridor's carried A* (tests/test_carry.py's boxes) with tiny far buckets: the default's route,
    cost and vertices settled."""
    box, start, goal, narrow, wide, rules, ground = case(seed)

    def carried():
        g1, o1 = corridor_graph(box, narrow, rules, ground)
        g2, o2 = corridor_graph(box, wide, rules, ground)
        carry = SearchCarry(offset=o1)
        solve_implicit(g1, flat_in(start, g1.shape3d, o1), [flat_in(goal, g1.shape3d, o1)], astar=True,
                       unreachable="none", carry=carry)  # fmt: skip
        carry.offset = o2
        stats: dict[str, int] = {}
        s2, t2 = flat_in(start, g2.shape3d, o2), flat_in(goal, g2.shape3d, o2)
        (r,) = solve_implicit(g2, s2, [t2], astar=True, unreachable="none", stats=stats, carry=carry)
        assert carry.resumed
        return None if r is None else (r.cells.tolist(), r.weighted_cost, stats["settled"])

    want = carried()
    monkeypatch.setattr(search, "far_buckets", _tiny)
    assert carried() == want


def test_timed_searches_through_far_buckets_are_the_heaps(monkeypatch) -> None:
    """The time-aware search with switching zones (tests/test_timed_search.py's brute-force boxes), plain and A*, with
    tiny far buckets: the default's routes, times, settled vertices and refused moves."""

    def timed_runs():
        out = []
        for box, start, goals, zones, buffer, t0 in brute_cases(60):
            mask = time_mask(box.shape3d, [z[0] for z in zones], [np.array(z[1]) for z in zones], buffer)
            graph = box.graph()
            for astar in (False, True):
                r = solve_timed(graph, start, sorted(goals), mask, cruise_speed_mps=SPEED, cell_size=CELL,
                                start_time_s=t0, astar=astar)  # fmt: skip
                out.append(None if r is None else (r.route.cells.tolist(), r.route.weighted_cost, r.times_s.tolist(),
                                                   r.settled, r.refused))  # fmt: skip
        return out

    want = timed_runs()
    monkeypatch.setattr(timed, "far_buckets", _tiny)
    got = timed_runs()
    assert got == want
    assert sum(r is not None and r[4] > 0 for r in want) > 5  # some moves refused by a zone
