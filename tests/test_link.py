"""Link reliability (docs/model.md §3) against the worked-example table of docs/model.md §8.

Every expected number below is copied from the table (paper preset, urban, ℓ = 10 m, one tower
at ground cell (2, 2)) or worked out by hand in a comment; none is computed with bvlos.
"""

from __future__ import annotations

import itertools
import math

import numpy as np
import pytest

from bvlos.config.parameters import ENVIRONMENTS
from bvlos.model.link import (
    elevation_angle,
    link_reliability,
    los_probability,
    normalised_power,
    visible_links,
    visible_pairs,
)

CELL = 10.0  # ℓ, metres
TOWER = (2, 2)  # the tower's ground cell (x_t, y_t), at level 1
URBAN = (9.61, 0.16)

# docs/model.md §8, one row per drone cell:
# (x, y, z), d_G (m), d_S (m), θ (°), P_LoS, P_norm, L
# d_G, d_S and θ are printed rounded; the table's P_LoS and P_norm come from the exact values,
# and P_LoS moves by up to 0.019 per degree here, so the inputs are written out exactly:
#   (4, 4, 2): d_G = ℓ·sqrt(2² + 2²) = 20·√2 = 28.284, d_S = ℓ·sqrt(2² + 2² + 1²) = 30,
#              θ = atan(20 / (20·√2)) = atan(1/√2) = 35.264°;
#   (0, 2, 4): d_G = 20, d_S = ℓ·sqrt(2² + 3²) = 10·√13 = 36.056,
#              θ = atan(40 / 20) = atan(2) = 63.435°.
TABLE = [
    ((2, 2, 1), 0.0, 0.0, 90.0, 0.999975, 1.0, 0.999975),
    ((2, 2, 3), 0.0, 20.0, 90.0, 0.999975, 0.25, 0.249994),
    ((3, 2, 1), 10.0, 10.0, 45.0, 0.967692, 1.0, 0.967692),
    (
        (4, 4, 2),
        20 * math.sqrt(2),
        30.0,
        math.degrees(math.atan(1 / math.sqrt(2))),
        0.863173,
        0.111111,
        0.095908,
    ),
    (
        (0, 2, 4),
        20.0,
        10 * math.sqrt(13),
        math.degrees(math.atan(2.0)),
        0.998255,
        0.076923,
        0.076789,
    ),
]
# The printed (rounded) d_G, d_S, θ of the table, for the tests of the distances and angle.
PRINTED = {
    (2, 2, 1): (0.0, 0.0, 90.0),
    (2, 2, 3): (0.0, 20.0, 90.0),
    (3, 2, 1): (10.0, 10.0, 45.0),
    (4, 4, 2): (28.284, 30.0, 35.264),
    (0, 2, 4): (20.0, 36.056, 63.435),
}
IDS = [f"cell{row[0]}" for row in TABLE]

# Tolerances: half a unit of the last printed digit.
DIST_TOL = 5e-4  # d_G, d_S printed to 3 decimals (whole numbers are exact)
ANGLE_TOL = 5e-4  # θ printed to 3 decimals
PROB_TOL = 5e-7  # P_LoS, P_norm, L printed to 6 decimals


def _offsets(cell: tuple[int, int, int]) -> tuple[int, int, int]:
    """(dx, dy, z) = (x_c - x_t, y_c - y_t, z_c): plain subtraction, no bvlos code."""
    x, y, z = cell
    return x - TOWER[0], y - TOWER[1], z


# ------------------------------------------------------------------------------ environments
@pytest.mark.parametrize(
    ("environment", "alpha", "beta"),
    [
        ("suburban", 4.88, 0.43),
        ("urban", 9.61, 0.16),
        ("dense_urban", 12.08, 0.11),
        ("highrise_urban", 27.23, 0.08),
    ],
)
def test_environment_parameters(environment: str, alpha: float, beta: float) -> None:
    # Al-Hourani et al. 2014, as listed in docs/model.md §3
    assert ENVIRONMENTS[environment] == (alpha, beta)


def test_only_the_four_environments() -> None:
    assert set(ENVIRONMENTS) == {"suburban", "urban", "dense_urban", "highrise_urban"}


@pytest.mark.parametrize(
    ("environment", "expected"),
    [
        # At cell (3, 2, 1) θ = 45° and P_norm = 1, so L = P_LoS = 1 / (1 + α·exp(-β(45 - α))):
        # suburban: exp(-0.43·40.12) = 3.22e-8, ×4.88 = 1.571e-7 -> 0.99999984
        ("suburban", 0.99999984),
        # urban: the table's 0.967692
        ("urban", 0.967692),
        # dense urban: exp(-0.11·32.92) = 0.026730, ×12.08 = 0.32290 -> 1/1.32290 = 0.755774
        ("dense_urban", 0.755774),
        # high-rise: exp(-0.08·17.77) = 0.241321, ×27.23 = 6.57117 -> 1/7.57117 = 0.132077
        ("highrise_urban", 0.132077),
    ],
)
def test_link_reliability_uses_the_environment(environment: str, expected: float) -> None:
    assert link_reliability(1, 0, 1, CELL, environment) == pytest.approx(expected, abs=5e-7)


def test_default_environment_is_urban() -> None:
    # (4, 4, 2): the table's L = 0.095908 under urban
    assert link_reliability(2, 2, 2, CELL) == pytest.approx(0.095908, abs=PROB_TOL)


# ------------------------------------------------------------------------------ §8 table
@pytest.mark.parametrize("cell", list(PRINTED), ids=IDS)
def test_exact_inputs_match_the_printed_table(cell) -> None:
    # guards the hand-derived exact d_G, d_S, θ above against the printed ones
    row = next(r for r in TABLE if r[0] == cell)
    assert row[1:4] == pytest.approx(PRINTED[cell], abs=DIST_TOL)


@pytest.mark.parametrize(("cell", "d_g", "d_s", "theta", "p_los", "p_norm", "link"), TABLE, ids=IDS)
def test_elevation_angle(cell, d_g, d_s, theta, p_los, p_norm, link) -> None:
    # θ = degrees(atan2(z·ℓ, d_G)) at altitude z·ℓ, against the printed θ (3 decimals)
    altitude = cell[2] * CELL
    assert elevation_angle(d_g, altitude) == pytest.approx(PRINTED[cell][2], abs=ANGLE_TOL)


@pytest.mark.parametrize(("cell", "d_g", "d_s", "theta", "p_los", "p_norm", "link"), TABLE, ids=IDS)
def test_los_probability(cell, d_g, d_s, theta, p_los, p_norm, link) -> None:
    assert los_probability(theta, *URBAN) == pytest.approx(p_los, abs=PROB_TOL)


@pytest.mark.parametrize(("cell", "d_g", "d_s", "theta", "p_los", "p_norm", "link"), TABLE, ids=IDS)
def test_normalised_power(cell, d_g, d_s, theta, p_los, p_norm, link) -> None:
    # P_norm = (ℓ / max(d_S, ℓ))², fed with the table's d_S
    assert normalised_power(d_s, CELL) == pytest.approx(p_norm, abs=PROB_TOL)


@pytest.mark.parametrize(("cell", "d_g", "d_s", "theta", "p_los", "p_norm", "link"), TABLE, ids=IDS)
def test_link_reliability_table(cell, d_g, d_s, theta, p_los, p_norm, link) -> None:
    dx, dy, z = _offsets(cell)
    assert link_reliability(dx, dy, z, CELL, "urban") == pytest.approx(link, abs=PROB_TOL)


def test_link_reliability_broadcasts_over_the_table() -> None:
    dx, dy, z = (np.array(v) for v in zip(*(_offsets(row[0]) for row in TABLE), strict=True))
    got = link_reliability(dx, dy, z, CELL)
    assert got.shape == (5,)
    assert got.dtype == np.float64
    np.testing.assert_allclose(got, [0.999975, 0.249994, 0.967692, 0.095908, 0.076789], atol=PROB_TOL)


def test_elevation_straight_above_is_90_degrees() -> None:
    assert elevation_angle(0.0, 10.0) == pytest.approx(90.0)
    # d_G = z·ℓ gives 45°
    assert elevation_angle(30.0, 30.0) == pytest.approx(45.0)


@pytest.mark.parametrize(
    ("d_s", "expected"),
    [
        (0.0, 1.0),  # at the tower itself: max(0, ℓ) = ℓ
        (5.0, 1.0),  # closer than one cell is clamped to ℓ
        (10.0, 1.0),
        (20.0, 0.25),  # (10/20)²
        (100.0, 0.01),  # (10/100)²
    ],
)
def test_normalised_power_is_clamped_at_one_cell(d_s: float, expected: float) -> None:
    assert normalised_power(d_s, CELL) == pytest.approx(expected)


def test_link_reliability_is_a_probability() -> None:
    dx, dy, z = np.meshgrid(np.arange(-6, 7), np.arange(-6, 7), np.arange(1, 7), indexing="ij")
    for environment in ENVIRONMENTS:
        got = link_reliability(dx, dy, z, CELL, environment)
        assert np.all((got >= 0) & (got <= 1))


# ------------------------------------------------------------------------------ visibility
def _flat(x: int, y: int, z: int, m: int, n: int) -> int:
    """Flat cell index (z-1)·m·n + y·n + x, as visible_pairs documents."""
    return (z - 1) * m * n + y * n + x


def test_visible_pairs_square_near_and_outside_the_edge() -> None:
    # Box h = 2, m = 4 rows, n = 5 columns, all free (m·n = 20 cells per level).
    free = np.ones((2, 4, 5), dtype=bool)
    # tower 0 at the north-west corner cell (0, 0);
    # tower 1 two cells west of the box, at (-2, 1): out of reach at level 1 (|dx| ≥ 2 > 1),
    #   but at level 2 it sees column x = 0 (|dx| = 2), rows y = -1..3 -> y = 0..3;
    # tower 2 far outside, at (-10, 0): never visible.
    cols = [0, -2, -10]
    rows = [0, 1, 0]
    cell, tower = visible_pairs(free, cols, rows)
    expected = [
        # level 1, tower 0: x in {0, 1}, y in {0, 1}
        (0, 0), (1, 0), (5, 0), (6, 0),
        # level 2: tower 0 sees x, y in {0, 1, 2}; tower 1 sees x = 0, y = 0..3
        (20, 0), (20, 1), (21, 0), (22, 0),
        (25, 0), (25, 1), (26, 0), (27, 0),
        (30, 0), (30, 1), (31, 0), (32, 0),
        (35, 1),
    ]  # fmt: skip
    assert list(zip(cell.tolist(), tower.tolist(), strict=True)) == expected
    assert cell.dtype == np.int64 and tower.dtype == np.int64


def test_visible_pairs_edge_of_the_square_is_inclusive() -> None:
    # One tower in the middle of a 7 × 7 box at level 1..3: at level z the drone sees it from
    # exactly the (1 + 2z)² cells with |dx| ≤ z and |dy| ≤ z: 9, 25 and 49 cells.
    free = np.ones((3, 7, 7), dtype=bool)
    cell, tower = visible_pairs(free, [3], [3])
    assert np.all(tower == 0)
    per_level = np.bincount(cell // 49, minlength=3)
    assert per_level.tolist() == [9, 25, 49]
    # level 1: the corners of the 3 × 3 square, (2, 2) and (4, 4), are in; (1, 3) and (3, 5) are out
    level1 = set(cell[cell < 49].tolist())
    assert _flat(2, 2, 1, 7, 7) in level1 and _flat(4, 4, 1, 7, 7) in level1
    assert _flat(1, 3, 1, 7, 7) not in level1 and _flat(3, 5, 1, 7, 7) not in level1


def test_visible_pairs_skip_blocked_cubes() -> None:
    free = np.ones((2, 4, 5), dtype=bool)
    free[0, 0, 1] = False  # cube (x=1, y=0, z=1), flat index 1
    free[1, 1, 0] = False  # cube (x=0, y=1, z=2), flat index 25
    cell, tower = visible_pairs(free, [0, -2], [0, 1])
    expected = [
        (0, 0), (5, 0), (6, 0),
        (20, 0), (20, 1), (21, 0), (22, 0),
        (26, 0), (27, 0),
        (30, 0), (30, 1), (31, 0), (32, 0),
        (35, 1),
    ]  # fmt: skip
    assert list(zip(cell.tolist(), tower.tolist(), strict=True)) == expected


def test_visible_pairs_all_blocked_or_no_tower() -> None:
    free = np.zeros((2, 3, 3), dtype=bool)
    cell, tower = visible_pairs(free, [1], [1])
    assert cell.size == 0 and tower.size == 0
    cell, tower = visible_pairs(np.ones((2, 3, 3), dtype=bool), [], [])
    assert cell.size == 0 and tower.size == 0


def test_visible_pairs_match_brute_force() -> None:
    # Reference: loop over every cube and every tower with the square rule written out.
    rng = np.random.default_rng(7)
    h, m, n = 3, 6, 8
    free = rng.random((h, m, n)) > 0.3
    cols = [0, 7, 3, -2, 9, 4]
    rows = [0, 5, 2, 3, -1, 2]  # towers 3 and 4 lie outside the box; 2 and 5 share no cell
    expected = [
        ((z - 1) * m * n + y * n + x, t)
        for z, y, x in itertools.product(range(1, h + 1), range(m), range(n))
        if free[z - 1, y, x]
        for t in range(len(cols))
        if abs(x - cols[t]) <= z and abs(y - rows[t]) <= z
    ]
    cell, tower = visible_pairs(free, cols, rows)
    assert list(zip(cell.tolist(), tower.tolist(), strict=True)) == sorted(expected)


def test_visible_links_group_the_brute_force_pairs_with_the_table_formula() -> None:
    # The same square rule written out, and L by the formula of docs/model.md §3 with math.
    rng = np.random.default_rng(11)
    h, m, n = 4, 7, 9
    free = rng.random((h, m, n)) > 0.25
    cols = [0, 8, 4, -3, 11, 4, 4]
    rows = [0, 6, 3, 2, -2, 3, 0]  # towers 3 and 4 lie outside the box; 2 and 5 share a cell
    alpha, beta = URBAN
    expected = []
    for z, y, x in itertools.product(range(1, h + 1), range(m), range(n)):
        for t in range(len(cols)):
            dx, dy = x - cols[t], y - rows[t]
            if free[z - 1, y, x] and abs(dx) <= z and abs(dy) <= z:
                d_g = CELL * math.hypot(dx, dy)
                d_s = CELL * math.sqrt(dx * dx + dy * dy + (z - 1) ** 2)
                theta = math.degrees(math.atan2(z * CELL, d_g))
                p_los = 1 / (1 + alpha * math.exp(-beta * (theta - alpha)))
                expected.append(((z - 1) * m * n + y * n + x, t, p_los * (CELL / max(d_s, CELL)) ** 2))
    indptr, tower, link = visible_links(free, cols, rows, CELL)
    assert indptr.dtype == np.int64 and tower.dtype == np.int32 and link.dtype == np.float64
    assert indptr.shape == (h * m * n + 1,) and indptr[0] == 0
    cube = np.repeat(np.arange(h * m * n), np.diff(indptr))
    assert list(zip(cube.tolist(), tower.tolist(), strict=True)) == [(c, t) for c, t, _ in expected]
    np.testing.assert_allclose(link, [v for _, _, v in expected], rtol=1e-12)


def test_visible_links_without_towers_or_free_cubes() -> None:
    indptr, tower, link = visible_links(np.ones((2, 3, 3), dtype=bool), [], [], CELL)
    assert indptr.tolist() == [0] * 19 and tower.size == 0 and link.size == 0
    indptr, tower, _ = visible_links(np.zeros((2, 3, 3), dtype=bool), [1], [1], CELL)
    assert indptr[-1] == 0 and tower.size == 0
    with pytest.raises(ValueError, match="free must be a bool array of shape"):
        visible_links(np.ones((3, 3), dtype=bool), [1], [1], CELL)
