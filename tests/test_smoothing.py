"""The flown line (docs/model.md §9 "Smoothing"): supercover, the length-weighted score, string pulling.

Expected values are written out by hand (the supercover cases, the 3-cube line), or come from
oracles in this file: an exact slab clipping of the segment against every cube's closed box with
``fractions.Fraction``, a brute force over every assignment of towers, the graph's own route on a
straight line, and a networkx search (no corner cutting) for the random cell paths.
"""

from __future__ import annotations

import itertools
import math
from fractions import Fraction

import networkx as nx
import numpy as np
import pytest

from bvlos.config.parameters import Objective
from bvlos.plan.cubetowers import CubeTowers
from bvlos.plan.graph import build_graph
from bvlos.plan.route import solve_route
from bvlos.plan.smoothing import (
    LONG_ROUTE_LEG_CELLS,
    MAX_LEG_CELLS,
    cell_centres,
    cube_of,
    flyable,
    leg_valid,
    line_cost,
    smooth_path,
    supercover,
    turning_points,
)

R2, R3 = math.sqrt(2), math.sqrt(3)


def rows(cubes: np.ndarray) -> list[tuple[int, int, int]]:
    return [tuple(int(v) for v in c) for c in cubes]


# --------------------------------------------------------------------------- supercover, by hand


def test_supercover_axis_aligned():
    cubes, lengths = supercover((0.5, 0.5, 1.0), (3.5, 0.5, 1.0))
    assert rows(cubes) == [(0, 0, 1), (1, 0, 1), (2, 0, 1), (3, 0, 1)]
    np.testing.assert_allclose(lengths, [0.5, 1, 1, 0.5])
    assert cubes.dtype == np.int64 and lengths.dtype == np.float64


def test_supercover_vertical_uses_half_open_levels():
    # w = 1 is level 1's centre, w = 1.5 its top face = level 2's bottom; w from 1 to 3.25
    cubes, lengths = supercover((2.5, 4.5, 1.0), (2.5, 4.5, 3.25))
    assert rows(cubes) == [(2, 4, 1), (2, 4, 2), (2, 4, 3)]
    np.testing.assert_allclose(lengths, [0.5, 1.0, 0.75])


def test_supercover_2d_diagonal_through_corners():
    # (0.5, 0.5) -> (2.5, 2.5) at level 1 passes the corners (1, 1) and (2, 2):
    # cubes (0,0) √2/2, then (1,0) and (0,1) touched at the corner only, (1,1) √2,
    # (2,1) and (1,2) at the corner (2,2), (2,2) √2/2.
    cubes, lengths = supercover((0.5, 0.5, 1.0), (2.5, 2.5, 1.0))
    got = rows(cubes)
    assert len(got) == 7
    assert got[0] == (0, 0, 1) and got[3] == (1, 1, 1) and got[6] == (2, 2, 1)
    assert set(got[1:3]) == {(1, 0, 1), (0, 1, 1)}
    assert set(got[4:6]) == {(2, 1, 1), (1, 2, 1)}
    np.testing.assert_allclose(lengths, [R2 / 2, 0, 0, R2, 0, 0, R2 / 2], atol=1e-15)


def test_supercover_2d_diagonal_backwards_and_south_west():
    # the same diagonal flown north-east -> south-west and (1.5, 2.5) -> (3.5, 0.5) (v decreasing)
    cubes, lengths = supercover((2.5, 2.5, 1.0), (0.5, 0.5, 1.0))
    assert rows(cubes)[0] == (2, 2, 1) and rows(cubes)[-1] == (0, 0, 1) and len(cubes) == 7
    cubes, lengths = supercover((1.5, 2.5, 2.0), (3.5, 0.5, 2.0))
    got = rows(cubes)
    assert got[0] == (1, 2, 2) and got[3] == (2, 1, 2) and got[6] == (3, 0, 2)
    assert set(got[1:3]) == {(1, 1, 2), (2, 2, 2)}
    assert set(got[4:6]) == {(2, 0, 2), (3, 1, 2)}
    np.testing.assert_allclose(lengths, [R2 / 2, 0, 0, R2, 0, 0, R2 / 2], atol=1e-15)


def test_supercover_3d_diagonal_touches_all_eight_cubes_at_the_corner():
    # (0.5, 0.5, 1) -> (1.5, 1.5, 2): the corner (1, 1, 1.5) is shared by the 8 cubes of
    # {0,1} x {0,1} x {1,2}; only the two ends have length (√3/2 each)
    cubes, lengths = supercover((0.5, 0.5, 1.0), (1.5, 1.5, 2.0))
    got = rows(cubes)
    assert got[0] == (0, 0, 1) and got[-1] == (1, 1, 2)
    assert set(got) == set(itertools.product((0, 1), (0, 1), (1, 2)))
    assert len(got) == 8
    np.testing.assert_allclose(lengths, [R3 / 2] + [0] * 6 + [R3 / 2], atol=1e-15)
    # behind-first order inside the corner: cubes one step ahead before cubes two steps ahead
    ahead = [sum(c) - 1 for c in got]  # (x + y + z - 1) counts the axes on the far side
    assert ahead == sorted(ahead)


def test_supercover_general_slope_without_corner():
    # (0.5, 0.5) -> (2.5, 1.5): u = 1 at t = 1/4, v = 1 at t = 1/2, u = 2 at t = 3/4
    cubes, lengths = supercover((0.5, 0.5, 1.0), (2.5, 1.5, 1.0))
    assert rows(cubes) == [(0, 0, 1), (1, 0, 1), (1, 1, 1), (2, 1, 1)]
    np.testing.assert_allclose(lengths, [math.sqrt(5) / 4] * 4)


def test_supercover_general_slope_through_one_corner():
    # (0.5, 0.5) -> (3.5, 1.5): u = 1, 2, 3 at t = 1/6, 1/2, 5/6 and v = 1 at t = 1/2: the corner (2, 1)
    cubes, lengths = supercover((0.5, 0.5, 1.0), (3.5, 1.5, 1.0))
    got = rows(cubes)
    assert got[:2] == [(0, 0, 1), (1, 0, 1)] and got[4:] == [(2, 1, 1), (3, 1, 1)]
    assert set(got[2:4]) == {(2, 0, 1), (1, 1, 1)}
    s = math.sqrt(10)
    np.testing.assert_allclose(lengths, [s / 6, s / 3, 0, 0, s / 3, s / 6], atol=1e-15)


def test_supercover_general_3d_slope_off_grid():
    # (0.2, 0.3, 0.9) -> (2.7, 0.8, 1.3): w + ½ goes 1.4 -> 1.8 and v 0.3 -> 0.8 (no crossing),
    # u crosses 1 and 2 at t = 0.8/2.5 = 0.32 and 1.8/2.5 = 0.72
    cubes, lengths = supercover((0.2, 0.3, 0.9), (2.7, 0.8, 1.3))
    assert rows(cubes) == [(0, 0, 1), (1, 0, 1), (2, 0, 1)]
    s = math.sqrt(2.5**2 + 0.5**2 + 0.4**2)
    np.testing.assert_allclose(lengths, [0.32 * s, 0.4 * s, 0.28 * s])


def test_supercover_from_a_face_and_in_a_face():
    # starting on the face u = 1 touches the cube behind it with length 0
    cubes, lengths = supercover((1.0, 0.5, 1.0), (2.5, 0.5, 1.0))
    assert rows(cubes) == [(0, 0, 1), (1, 0, 1), (2, 0, 1)]
    np.testing.assert_allclose(lengths, [0, 1, 0.5])
    # lying in the face u = 1: both sides touched, the length goes to the half-open owner (x = 1)
    cubes, lengths = supercover((1.0, 0.5, 1.0), (1.0, 2.5, 1.0))
    got = dict(zip(rows(cubes), lengths, strict=True))
    assert got == pytest.approx(
        {(0, 0, 1): 0, (1, 0, 1): 0.5, (0, 1, 1): 0, (1, 1, 1): 1, (0, 2, 1): 0, (1, 2, 1): 0.5}
    )


def test_supercover_of_a_point():
    cubes, lengths = supercover((0.5, 0.5, 1.0), (0.5, 0.5, 1.0))
    assert rows(cubes) == [(0, 0, 1)] and lengths.tolist() == [0.0]
    cubes, lengths = supercover((1.0, 1.0, 1.5), (1.0, 1.0, 1.5))  # a corner: the 8 cubes around it
    assert set(rows(cubes)) == set(itertools.product((0, 1), (0, 1), (1, 2)))


def test_supercover_rejects_bad_points():
    with pytest.raises(ValueError, match=r"p0 must be one point \(u, v, w\) of shape \(3,\)"):
        supercover((0.5, 0.5), (1.5, 0.5, 1.0))
    with pytest.raises(ValueError, match="p1 must be finite"):
        supercover((0.5, 0.5, 1.0), (np.nan, 0.5, 1.0))


# --------------------------------------------------------------------------- supercover, exact oracle


def oracle_supercover(p0, p1) -> dict[tuple[int, int, int], tuple[Fraction, float]]:
    """Slab clipping of the segment against every cube's closed box, exact with Fractions:
    {cube: (t where it is first touched, length inside)}."""
    q0 = [Fraction(p0[0]), Fraction(p0[1]), Fraction(p0[2]) + Fraction(1, 2)]
    q1 = [Fraction(p1[0]), Fraction(p1[1]), Fraction(p1[2]) + Fraction(1, 2)]
    d = [b - a for a, b in zip(q0, q1, strict=True)]
    length = math.sqrt(sum(float(v) ** 2 for v in d))
    ranges = [range(math.floor(min(a, b)) - 1, math.floor(max(a, b)) + 2) for a, b in zip(q0, q1, strict=True)]
    out = {}
    for cube in itertools.product(*ranges):
        t0, t1 = Fraction(0), Fraction(1)
        for a in range(3):
            lo, hi = cube[a], cube[a] + 1
            if d[a] == 0:
                if not lo <= q0[a] <= hi:
                    t0, t1 = Fraction(1), Fraction(0)
                continue
            ta, tb = (lo - q0[a]) / d[a], (hi - q0[a]) / d[a]
            t0, t1 = max(t0, min(ta, tb)), min(t1, max(ta, tb))
        if t0 <= t1:
            out[cube] = (t0, float(t1 - t0) * length)
    return out


@pytest.mark.parametrize("denominator", [2, 4])
def test_supercover_matches_exact_slab_clipping(denominator):
    """Random segments between cell centres (odd halves: many corner passes) and quarter points."""
    rng = np.random.default_rng(7 + denominator)
    for _ in range(150):
        a = (2 * rng.integers(0, 6, size=3) + 1) / 2 if denominator == 2 else (2 * rng.integers(0, 12, 3) + 1) / 4
        b = (2 * rng.integers(0, 6, size=3) + 1) / 2 if denominator == 2 else (2 * rng.integers(0, 12, 3) + 1) / 4
        if denominator == 2:  # (u, v) centres at x + ½, w at whole levels
            a[2], b[2] = a[2] + 0.5, b[2] + 0.5
        expected = oracle_supercover(a, b)
        cubes, lengths = supercover(a, b)
        got = rows(cubes)
        assert set(got) == set(expected), (a, b)
        assert len(got) == len(expected)
        np.testing.assert_allclose(lengths, [expected[c][1] for c in got], atol=1e-12)
        enter = [expected[c][0] for c in got]
        assert enter == sorted(enter), (a, b)  # in order along the segment
        assert lengths.sum() == pytest.approx(float(np.linalg.norm(b - a)), abs=1e-12)


def test_supercover_lengths_add_up_on_random_float_segments():
    rng = np.random.default_rng(3)
    for _ in range(100):
        a, b = rng.uniform(-5, 15, size=3), rng.uniform(-5, 15, size=3)
        cubes, lengths = supercover(a, b)
        assert lengths.sum() == pytest.approx(float(np.linalg.norm(b - a)), rel=1e-12)
        assert rows(cubes[[0, -1]]) == rows(cube_of(np.stack([a, b])))
        positive = cubes[lengths > 0]
        assert (np.abs(np.diff(positive, axis=0)).sum(axis=1) == 1).all()  # off-grid: face to face


# --------------------------------------------------------------------------- geometry helpers


def test_turning_points():
    cells = np.array([(0, 0, 1), (1, 0, 1), (2, 0, 1), (3, 1, 1), (4, 2, 1), (4, 3, 2), (4, 4, 3)])
    assert turning_points(cells).tolist() == [0, 2, 4, 6]
    assert turning_points(cells[:2]).tolist() == [0, 1]
    assert turning_points(cells[:3]).tolist() == [0, 2]


def test_cell_centres_and_cube_of():
    cells = np.array([(0, 0, 1), (3, 2, 4)])
    np.testing.assert_array_equal(cell_centres(cells), [(0.5, 0.5, 1.0), (3.5, 2.5, 4.0)])
    np.testing.assert_array_equal(cube_of(cell_centres(cells)), cells)
    # the cube of level z spans w in [z - ½, z + ½)
    assert cube_of([(0.0, 0.99, 1.5)]).tolist() == [[0, 0, 2]]
    assert cube_of([(0.0, 0.0, 1.49)]).tolist() == [[0, 0, 1]]


def test_leg_valid_counts_corner_touched_cubes():
    allowed = np.ones((1, 3, 3), dtype=bool)
    assert leg_valid((0.5, 0.5, 1), (2.5, 2.5, 1), allowed)
    allowed[0, 0, 1] = False  # cube (1, 0, 1): touched at the corner (1, 1) only
    assert not leg_valid((0.5, 0.5, 1), (2.5, 2.5, 1), allowed)
    assert leg_valid((0.5, 1.5, 1), (2.5, 1.5, 1), allowed)
    assert not leg_valid((0.5, 0.5, 1), (0.5, 0.5, 2), allowed)  # level 2 is outside the box
    with pytest.raises(ValueError, match=r"allowed must be a bool \(h, m, n\) array"):
        leg_valid((0.5, 0.5, 1), (1.5, 0.5, 1), allowed.astype(int))


# --------------------------------------------------------------------------- line_cost


def towers_of(shape3d, table: dict[tuple[int, int, int], list[tuple[int, float, float]]]) -> CubeTowers:
    """CubeTowers from {cube (x, y, z): [(tower, link, P_HSR), ...]}."""
    h, m, n = shape3d
    cube, tower, link, hsr = [], [], [], []
    for (x, y, z), pairs in table.items():
        for t, lk, p in pairs:
            cube.append((z - 1) * m * n + y * n + x)
            tower.append(t)
            link.append(lk)
            hsr.append(p)
    return CubeTowers.from_pairs(shape3d, np.array(cube), np.array(tower), np.array(link), np.array(hsr))


def three_cube_line():
    shape = (1, 1, 3)
    safeness = np.array([[[0.99, 0.98, 0.97]]])
    return shape, safeness


def test_line_cost_three_cubes_by_hand():
    # (0.5, 0.5, 1) -> (2.5, 0.5, 1): cubes x = 0, 1, 2 with lengths ½, 1, ½.
    # Cube 0 sees T0 (L .9); cube 1 T0 (.5) and T1 (.8); cube 2 T1 (.9); P_HSR ½ everywhere.
    # (T0, T0, T1) costs ½·-ln .9 + -ln .5 + ½·-ln .9 + 2 ln 2 (link part),
    # (T0, T1, T1) costs ½·-ln .9 + -ln .8 + ½·-ln .9 + 2 ln 2: the better one, handing over at u = 1.
    shape, safeness = three_cube_line()
    ct = towers_of(
        shape, {(0, 0, 1): [(0, 0.9, 0.5)], (1, 0, 1): [(0, 0.5, 0.5), (1, 0.8, 0.5)], (2, 0, 1): [(1, 0.9, 0.5)]}
    )
    res = line_cost([(0.5, 0.5, 1.0), (2.5, 0.5, 1.0)], ct, safeness)
    nl_gs = 0.5 * -math.log(0.99) - math.log(0.98) + 0.5 * -math.log(0.97)
    nl_lr = -math.log(0.9) - math.log(0.8)
    nl_hsr = 2 * math.log(2)
    assert res.weighted_cost == pytest.approx(nl_gs + nl_lr + nl_hsr, rel=1e-14)
    assert res.cost == pytest.approx(nl_gs + nl_lr + nl_hsr, rel=1e-14)
    assert res.ground_safeness == pytest.approx(0.99**0.5 * 0.98 * 0.97**0.5, rel=1e-14)
    assert res.link_reliability == pytest.approx(0.9 * 0.8, rel=1e-14)
    assert res.handover_success == pytest.approx(0.25, rel=1e-14)
    assert res.dependability == pytest.approx(0.99**0.5 * 0.98 * 0.97**0.5 * 0.72 * 0.25, rel=1e-14)
    assert res.handovers == 1 and res.length == pytest.approx(2.0)
    assert res.towers.tolist() == [0, 1, 1]
    assert res.piece_towers.tolist() == [0, 1]
    np.testing.assert_allclose(res.split_points, [(1.0, 0.5, 1.0)])
    assert res.split_legs.tolist() == [0]

    # weights: ground risk only -> the towers do not matter, one handover is still forced
    res = line_cost([(0.5, 0.5, 1.0), (2.5, 0.5, 1.0)], ct, safeness, Objective(1.0, 0.0, 0.0))
    assert res.weighted_cost == pytest.approx(nl_gs, rel=1e-14)


def test_line_cost_handover_uses_the_entered_pair():
    # P_HSR of (cube 1, T1) is .01: handing over in cube 1 costs -ln .01, in cube 2 -ln .5;
    # (T0, T0, T1): link -ln .9 + -ln .5, handovers -ln .5 -ln .5 -> 2.7969
    # (T0, T1, T1): link -ln .9 + -ln .8, handovers -ln .5 -ln .01 -> 5.5289
    shape, safeness = three_cube_line()
    ct = towers_of(
        shape, {(0, 0, 1): [(0, 0.9, 0.5)], (1, 0, 1): [(0, 0.5, 0.5), (1, 0.8, 0.01)], (2, 0, 1): [(1, 0.9, 0.5)]}
    )
    res = line_cost([(0.5, 0.5, 1.0), (2.5, 0.5, 1.0)], ct, safeness, Objective(0.0, 1.0, 1.0))
    assert res.weighted_cost == pytest.approx(-math.log(0.9) - math.log(0.5) + 2 * math.log(2), rel=1e-14)
    assert res.towers.tolist() == [0, 0, 1]
    np.testing.assert_allclose(res.split_points, [(2.0, 0.5, 1.0)])


def test_line_cost_split_point_on_a_later_leg_and_at_a_corner():
    # legs (0.5,0.5)->(1.5,0.5)->(2.5,1.5): the handover into (2,1) happens at the corner (2, 1) of leg 1
    shape = (1, 2, 3)
    safe = np.ones(shape)
    seen = {(x, y, 1): [(0, 0.9, 0.5), (1, 0.1, 0.5)] for x in range(3) for y in range(2)}
    seen[(2, 1, 1)] = [(1, 0.9, 0.5)]
    ct = towers_of(shape, seen)
    res = line_cost([(0.5, 0.5, 1.0), (1.5, 0.5, 1.0), (2.5, 1.5, 1.0)], ct, safe)
    pos = res.lengths > 0
    assert rows(res.cubes[pos]) == [(0, 0, 1), (1, 0, 1), (2, 1, 1)]
    np.testing.assert_allclose(res.lengths[pos], [0.5, 0.5 + R2 / 2, R2 / 2])
    assert res.towers[pos].tolist() == [0, 0, 1] and (res.towers[~pos] == -1).all()
    np.testing.assert_allclose(res.split_points, [(2.0, 1.0, 1.0)])
    assert res.split_legs.tolist() == [1] and res.piece_towers.tolist() == [0, 1]
    expected = -math.log(0.9) * (1.0 + R2 / 2) - math.log(0.9) * R2 / 2 + 2 * math.log(2)
    assert res.weighted_cost == pytest.approx(expected, rel=1e-14)


def brute_force(lengths, safe, pairs, k):
    """Best assignment over every combination of visible towers: (weighted, unweighted, handovers)."""
    k_gs, k_lr, k_hsr = k
    best = None
    for choice in itertools.product(*[range(len(p)) for p in pairs]):
        w = u = 0.0
        prev = None
        hand = 0
        for ln, s, p, c in zip(lengths, safe, pairs, choice, strict=True):
            t, link, hsr = p[c]
            w += ln * (k_gs * -math.log(s) + k_lr * -math.log(link))
            u += ln * (-math.log(s) - math.log(link))
            if t != prev:
                w += k_hsr * -math.log(hsr)
                u += -math.log(hsr)
                hand += prev is not None
            prev = t
        if best is None or w < best[0]:
            best = (w, u, hand)
    return best


@pytest.mark.parametrize("k", [(1.0, 1.0, 1.0), (0.5, 2.0, 3.0), (0.0, 1.0, 0.2)])
def test_line_cost_matches_brute_force_over_tower_assignments(k):
    rng = np.random.default_rng(11)
    shape = (2, 3, 4)
    h, m, n = shape
    for _ in range(20):
        table = {}
        for x, y, z in itertools.product(range(n), range(m), range(1, h + 1)):
            ts = sorted(rng.choice(4, size=int(rng.integers(1, 4)), replace=False).tolist())
            table[(x, y, z)] = [(t, float(rng.uniform(0.05, 1)), float(rng.uniform(0.2, 0.9))) for t in ts]
        ct = towers_of(shape, table)
        safe = rng.uniform(0.8, 1.0, size=shape)
        verts = np.column_stack([rng.integers(0, n, 3) + 0.5, rng.integers(0, m, 3) + 0.5, rng.integers(1, h + 1, 3)])
        if (np.diff(verts, axis=0) == 0).all(axis=1).any():
            continue
        res = line_cost(verts, ct, safe, Objective(*k))
        pos = res.lengths > 0
        cubes = rows(res.cubes[pos])
        if len(cubes) > 8:
            continue
        expected = brute_force(res.lengths[pos], [safe[z - 1, y, x] for x, y, z in cubes], [table[c] for c in cubes], k)
        assert res.weighted_cost == pytest.approx(expected[0], rel=1e-12)
        # the chosen assignment is explained by its own factors
        chosen = [dict((t, (lk, p)) for t, lk, p in table[c])[t] for c, t in zip(cubes, res.towers[pos], strict=True)]
        nl = sum(ln * -math.log(safe[c[2] - 1, c[1], c[0]]) for ln, c in zip(res.lengths[pos], cubes, strict=True))
        nl += sum(ln * -math.log(lk) for ln, (lk, _) in zip(res.lengths[pos], chosen, strict=True))
        attach = [0] + [i for i in range(1, len(cubes)) if res.towers[pos][i] != res.towers[pos][i - 1]]
        nl += sum(-math.log(chosen[i][1]) for i in attach)
        assert res.cost == pytest.approx(nl, rel=1e-12)
        assert res.handovers == len(attach) - 1 == len(res.split_points)


def test_straight_cell_path_scores_as_the_graph_with_half_cubes_at_the_ends():
    """A straight run of 6 cells, one tower: length-weighted = graph cost + ½ w(start) - ½ w(goal),
    w(c) = k_GS·-ln P_GS(c) + k_LR·-ln L(c) (module docstring)."""
    shape = (1, 1, 6)
    link = np.array([0.9, 0.8, 0.7, 0.75, 0.85, 0.6])
    safe = np.array([0.999, 0.99, 0.995, 0.98, 0.97, 0.95]).reshape(shape)
    flat = np.arange(6)
    for k in [(1.0, 1.0, 1.0), (2.0, 0.5, 3.0)]:
        obj = Objective(*k)
        graph = build_graph(shape, flat, np.zeros(6, dtype=np.int64), link, safe, 0.5, obj)
        route = solve_route(graph, 0, 5)
        w = k[0] * -np.log(safe.reshape(-1)) + k[1] * -np.log(link)
        ct = CubeTowers.from_pairs(shape, flat, np.zeros(6, dtype=np.int64), link, 0.5)
        cells = np.array([(x, 0, 1) for x in range(6)])
        res = line_cost(cell_centres(cells), ct, safe, obj)
        assert res.weighted_cost == pytest.approx(route.weighted_cost + 0.5 * w[0] - 0.5 * w[5], rel=1e-13)
        # by hand: ½ w0 + w1 + .. + w4 + ½ w5 + k_HSR ln 2
        assert res.weighted_cost == pytest.approx(0.5 * w[0] + w[1:5].sum() + 0.5 * w[5] + k[2] * math.log(2))
    # where start and goal cubes cost the same, the two scores are equal
    safe2 = np.full(shape, 0.99)
    link2 = np.array([0.9, 0.8, 0.7, 0.75, 0.85, 0.9])
    graph = build_graph(shape, flat, np.zeros(6, dtype=np.int64), link2, safe2)
    ct = CubeTowers.from_pairs(shape, flat, np.zeros(6, dtype=np.int64), link2, 0.5)
    res = line_cost(cell_centres(np.array([(x, 0, 1) for x in range(6)])), ct, safe2)
    assert res.weighted_cost == pytest.approx(solve_route(graph, 0, 5).weighted_cost, rel=1e-13)
    assert res.dependability == pytest.approx(solve_route(graph, 0, 5).dependability, rel=1e-13)


def test_line_cost_errors():
    shape, safeness = three_cube_line()
    ct = towers_of(shape, {(0, 0, 1): [(0, 0.9, 0.5)], (1, 0, 1): [(0, 0.9, 0.5)]})
    with pytest.raises(ValueError, match=r"cube \[2, 0, 1\], which sees no tower"):
        line_cost([(0.5, 0.5, 1.0), (2.5, 0.5, 1.0)], ct, safeness)
    with pytest.raises(ValueError, match=r"cube \[3, 0, 1\] outside the box"):
        line_cost([(0.5, 0.5, 1.0), (3.5, 0.5, 1.0)], ct, safeness)
    with pytest.raises(ValueError, match=r"vertices must have shape \(j, 3\), j >= 2"):
        line_cost([(0.5, 0.5, 1.0)], ct, safeness)
    with pytest.raises(ValueError, match="the line has no length"):
        line_cost([(0.5, 0.5, 1.0), (0.5, 0.5, 1.0)], ct, safeness)
    with pytest.raises(ValueError, match=r"safeness must have the box's shape \(1, 1, 3\)"):
        line_cost([(0.5, 0.5, 1.0), (1.5, 0.5, 1.0)], ct, safeness[0])
    with pytest.raises(TypeError, match="towers must be a CubeTowers"):
        line_cost([(0.5, 0.5, 1.0), (1.5, 0.5, 1.0)], {}, safeness)


# --------------------------------------------------------------------------- smoothing


def uniform_towers(shape, link=0.9):
    h, m, n = shape
    flat = np.arange(h * m * n)
    return CubeTowers.from_pairs(shape, flat, np.zeros(flat.size, dtype=np.int64), np.full(flat.size, link), 0.5)


def staircase():
    """(0,0) -> (9,3) by [E, E, NE] x 3 at level 1: 10 cells, 6 turning points."""
    cells = [(0, 0, 1)]
    for step in [(1, 0), (1, 0), (1, 1)] * 3:
        x, y, z = cells[-1]
        cells.append((x + step[0], y + step[1], z))
    return np.array(cells, dtype=np.int64)


def test_staircase_in_open_space_becomes_one_leg():
    shape = (2, 4, 10)
    cells = staircase()
    assert turning_points(cells).size == 7
    res = smooth_path(cells, uniform_towers(shape), np.full(shape, 0.99), np.ones(shape, dtype=bool))
    assert res.cell_index.tolist() == [0, 9]
    np.testing.assert_array_equal(res.waypoints, [(0.5, 0.5, 1.0), (9.5, 3.5, 1.0)])
    # uniform cubes: the score is the length times -ln(.99 · .9), plus ln 2 for the attachment
    unit = -math.log(0.99) - math.log(0.9)
    assert res.flown.weighted_cost == pytest.approx(math.sqrt(90) * unit + math.log(2), rel=1e-12)
    assert res.cell_path.weighted_cost == pytest.approx((6 + 3 * R2) * unit + math.log(2), rel=1e-12)
    assert res.flown.length == pytest.approx(math.sqrt(90))


def test_staircase_next_to_a_wall_keeps_its_corners_clear():
    # block the cube (2, 1, 1): the straight leg passes its corner (2, 1), so it is not allowed
    shape = (1, 4, 10)
    free = np.ones(shape, dtype=bool)
    free[0, 1, 2] = False
    res = smooth_path(staircase(), uniform_towers(shape), np.full(shape, 0.99), free)
    assert res.cell_index.size > 2
    for a, b in zip(res.waypoints[:-1], res.waypoints[1:], strict=True):
        assert leg_valid(a, b, free)


def test_tolerance_zero_keeps_a_path_that_cannot_be_improved():
    # an L around a corner in open space, but every cube off the path is dangerous (P_GS .5):
    # any shortcut costs more, so with tolerance 0 the turning points come back
    shape = (1, 5, 5)
    cells = np.array([(0, y, 1) for y in range(5)] + [(x, 4, 1) for x in range(1, 5)])
    safe = np.full(shape, 0.5)
    safe[0, cells[:, 1], cells[:, 0]] = 0.99
    res = smooth_path(cells, uniform_towers(shape), safe, np.ones(shape, dtype=bool), smoothing_tolerance=0.0)
    assert res.cell_index.tolist() == turning_points(cells).tolist() == [0, 4, 8]
    assert res.flown.weighted_cost == res.cell_path.weighted_cost
    # a generous tolerance lets the corner be cut
    res = smooth_path(cells, uniform_towers(shape), safe, np.ones(shape, dtype=bool), smoothing_tolerance=10.0)
    assert res.cell_index.tolist() == [0, 8]
    assert res.flown.weighted_cost <= 11.0 * res.cell_path.weighted_cost


def random_case(rng, shape):
    """Random free mask, towers at ground cells seen within Chebyshev distance z, links, P_GS."""
    h, m, n = shape
    free = rng.random(shape) < 0.8
    towers = [(int(rng.integers(0, n)), int(rng.integers(0, m))) for _ in range(3)]
    cube, tower, link = [], [], []
    for z, y, x in itertools.product(range(1, h + 1), range(m), range(n)):
        for t, (xt, yt) in enumerate(towers):
            if abs(x - xt) <= z and abs(y - yt) <= z:
                cube.append((z - 1) * m * n + y * n + x)
                tower.append(t)
                link.append(float(rng.uniform(0.3, 1.0)))
    ct = CubeTowers.from_pairs(shape, np.array(cube), np.array(tower), np.array(link), rng.uniform(0.3, 0.7, len(cube)))
    safe = rng.uniform(0.9, 1.0, size=shape)
    return free, ct, safe


def search_path(rng, allowed):
    """A cell path by networkx Dijkstra with random weights, no corner cutting, or None."""
    h, m, n = allowed.shape
    g = nx.Graph()
    cells = [(x, y, z) for z in range(1, h + 1) for y in range(m) for x in range(n) if allowed[z - 1, y, x]]
    for x, y, z in cells:
        for dx, dy, dz in itertools.product((-1, 0, 1), repeat=3):
            if (dx, dy, dz) == (0, 0, 0):
                continue
            block = itertools.product({x, x + dx}, {y, y + dy}, {z, z + dz})
            if all(0 <= a < n and 0 <= b < m and 1 <= c <= h and allowed[c - 1, b, a] for a, b, c in block):
                g.add_edge((x, y, z), (x + dx, y + dy, z + dz), weight=float(rng.uniform(1, 1.5)))
    if g.number_of_nodes() < 2:
        return None
    nodes = list(g.nodes)
    s, t = (nodes[i] for i in rng.choice(len(nodes), 2, replace=False))
    try:
        path = nx.dijkstra_path(g, s, t)
    except nx.NetworkXNoPath:
        return None
    return np.array(path, dtype=np.int64)


def test_smoothing_on_random_boxes():
    rng = np.random.default_rng(2024)
    shape = (3, 6, 8)
    done = 0
    for _ in range(60):
        free, ct, safe = random_case(rng, shape)
        allowed = free & ct.covered()
        cells = search_path(rng, allowed)
        if cells is None or len(cells) < 4:
            continue
        done += 1
        turns = turning_points(cells)
        for tol in (0.0, 0.01, 0.2):
            res = smooth_path(cells, ct, safe, free, smoothing_tolerance=tol)
            assert res.flown.weighted_cost <= (1 + tol) * res.cell_path.weighted_cost
            assert res.cell_index.size <= turns.size
            assert res.cell_index[0] == 0 and res.cell_index[-1] == len(cells) - 1
            assert (np.diff(res.cell_index) > 0).all()
            np.testing.assert_array_equal(res.waypoints, cell_centres(cells[res.cell_index]))
            for a, b in zip(res.waypoints[:-1], res.waypoints[1:], strict=True):
                for x, y, z in oracle_supercover(a, b):  # every touched cube, by the exact oracle
                    assert 0 <= x < shape[2] and 0 <= y < shape[1] and 1 <= z <= shape[0]
                    assert allowed[z - 1, y, x], (a, b, (x, y, z))
            # both scores are the one rule: the cell path's is line_cost through all its centres
            full = line_cost(cell_centres(cells), ct, safe)
            assert res.cell_path.weighted_cost == pytest.approx(full.weighted_cost, rel=1e-12)
            again = line_cost(res.waypoints, ct, safe)
            assert res.flown.weighted_cost == again.weighted_cost
    assert done >= 20


def test_smooth_path_errors():
    shape = (1, 3, 3)
    ct, safe, free = uniform_towers(shape), np.full(shape, 0.99), np.ones(shape, dtype=bool)
    with pytest.raises(ValueError, match=r"cells 0 and 1 are not 26-neighbours: \[0, 0, 1\] -> \[2, 0, 1\]"):
        smooth_path(np.array([(0, 0, 1), (2, 0, 1)]), ct, safe, free)
    with pytest.raises(ValueError, match=r"cells must have shape \(k, 3\), k >= 2"):
        smooth_path(np.array([(0, 0, 1)]), ct, safe, free)
    with pytest.raises(TypeError, match="cells must be integers"):
        smooth_path(np.array([(0.5, 0, 1), (1, 0, 1)]), ct, safe, free)
    with pytest.raises(ValueError, match="smoothing_tolerance must be >= 0"):
        smooth_path(np.array([(0, 0, 1), (1, 0, 1)]), ct, safe, free, smoothing_tolerance=-0.1)
    with pytest.raises(ValueError, match=r"free must be bool of shape \(1, 3, 3\)"):
        smooth_path(np.array([(0, 0, 1), (1, 0, 1)]), ct, safe, free[0])
    assert flyable(free, ct).all()


def test_a_long_staircase_is_smoothed_in_legs_of_bounded_length():
    """A 1 × 3 × 900 box, one tower seeing every cube, the path a staircase along rows 0 and 1 (a turn every 5 cells):
    every cube is free and sees the tower, so the smoothed line needs few legs; the route is longer than
    MAX_LEG_CELLS, so each leg replaces at most LONG_ROUTE_LEG_CELLS cells of the path."""
    h, m, n = 1, 3, 900
    cells = []
    for x in range(n):
        cells.append((x, (x // 5) % 2, 1))
    cells_arr = np.array(cells, dtype=np.int64)
    flat = np.arange(h * m * n)
    towers = CubeTowers.from_pairs((h, m, n), flat, np.zeros(flat.size, np.int64), np.full(flat.size, 0.99))
    line = smooth_path(cells_arr, towers, np.ones((h, m, n)), np.ones((h, m, n), bool))
    steps = np.diff(line.cell_index)
    assert n > MAX_LEG_CELLS and steps.max() <= LONG_ROUTE_LEG_CELLS
    assert line.cell_index[0] == 0 and line.cell_index[-1] == n - 1
    assert len(line.cell_index) <= n // (LONG_ROUTE_LEG_CELLS - 8) + 3
    assert line.flown.weighted_cost <= line.cell_path.weighted_cost * 1.01
