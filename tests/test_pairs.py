"""The (cell, tower) pairs of the physical link model (bvlos.model.pairs): k strongest, pair order, coverage.

The k strongest towers are checked against a brute force over every (free cube, tower) pair ranked by the
powers of `bvlos.model.radio.physical_link`; the coverage values are written out by hand.
"""

from __future__ import annotations

import numpy as np
import pytest

from bvlos.config.parameters import PhysicalLink, RadioProfile
from bvlos.model.pairs import candidate_pairs, coverage_levels, usable_towers_per_cube
from bvlos.model.radio import physical_link
from bvlos.model.transmitters import Transmitters, transmitters_from_radio
from bvlos.model.viewshed import line_of_sight


# -- k strongest and the order of the pairs ------------------------------------------------------------------------
def _random_case(seed: int):
    rng = np.random.default_rng(seed)
    h, m, n = 4, 9, 11
    obstacles = np.where(rng.random((m, n)) < 0.25, rng.uniform(5.0, 45.0, (m, n)), 0.0)
    free = np.stack([obstacles < (z - 0.5) * 10.0 for z in range(1, h + 1)])
    n_towers = 12
    tc, tr = rng.integers(-3, n + 3, n_towers), rng.integers(-3, m + 3, n_towers)
    profiles = [
        RadioProfile(float(rng.uniform(20, 46)), 15.0, float(rng.choice([900.0, 1800.0])), float(rng.uniform(15, 40)))
        for _ in range(n_towers)
    ]
    return free, obstacles, tc, tr, Transmitters.from_profiles(profiles)


def _brute_force(free, obstacles, tc, tr, tx, model, k):
    h, m, n = free.shape
    flat = np.flatnonzero(free.reshape(-1))
    cell = np.repeat(flat, tc.size)
    tower = np.tile(np.arange(tc.size), flat.size)
    clear = line_of_sight(obstacles, (h, m, n), cell, tower, tc, tr, tx.antenna_height_m, 10.0)
    links = physical_link((h, m, n), cell, tower, tc, tr, tx, 10.0, model, clear=clear)
    keep = links.usable
    cell, tower, power, clear = cell[keep], tower[keep], links.power_dbm[keep], clear[keep]
    order = np.lexsort((tower, -power, cell))  # per cell: strongest first, ties to the lower tower
    cell, tower, clear = cell[order], tower[order], clear[order]
    rank = np.arange(cell.size) - np.searchsorted(cell, cell)
    top = rank < (k if k is not None else cell.size)
    cell, tower, clear = cell[top], tower[top], clear[top]
    order = np.lexsort((tower, cell))
    return cell[order], tower[order], clear[order]


@pytest.mark.parametrize("line_of_sight_model", ["itu_p1410", "al_hourani", "obstacles"])
@pytest.mark.parametrize("k", [1, 3, None])
def test_k_strongest_match_brute_force(line_of_sight_model: str, k: int | None) -> None:
    for seed in range(3):
        free, obstacles, tc, tr, tx = _random_case(seed)
        model = PhysicalLink(line_of_sight=line_of_sight_model, max_towers=k, max_range_m=80.0, sensitivity_dbm=-60.0)
        pairs = candidate_pairs(free, tc, tr, tx, 10.0, model, obstacles=obstacles)
        cell, tower, clear = _brute_force(free, obstacles, tc, tr, tx, model, k)
        assert cell.size > 0
        np.testing.assert_array_equal(pairs.cell, cell)
        np.testing.assert_array_equal(pairs.tower, tower)
        if line_of_sight_model == "obstacles":
            assert pairs.clear is not None
            np.testing.assert_array_equal(pairs.clear, clear)
        else:
            assert pairs.clear is None
        # sorted by flat cell index, then tower, without repeats
        key = pairs.cell * tc.size + pairs.tower
        assert np.all(np.diff(key) > 0)
        # every pair free, usable, and at most k per cell
        assert free.reshape(-1)[pairs.cell].all()
        if k is not None:
            assert np.bincount(pairs.cell).max() <= k


def test_k_strongest_ties_go_to_the_lower_tower() -> None:
    # four identical towers at the same distance (the corners around the middle cell): k = 2 keeps 0 and 1
    free = np.ones((1, 3, 3), dtype=bool)
    tx = transmitters_from_radio(["LTE"] * 4)
    pairs = candidate_pairs(free, [0, 2, 0, 2], [0, 0, 2, 2], tx, 10.0, PhysicalLink(max_towers=2))
    np.testing.assert_array_equal(pairs.tower[pairs.cell == 4], [0, 1])


# -- coverage ------------------------------------------------------------------------------------------------
def test_coverage_levels_and_counts() -> None:
    # a (2, 1, 3) box: cube 0 has two towers (L 0.2 and 0.7), cube 4 one (0.5), the rest none
    cell = np.array([0, 0, 4])
    link = np.array([0.2, 0.7, 0.5])
    cov = coverage_levels((2, 1, 3), cell, link)
    assert cov.dtype == np.float32 and cov.shape == (2, 1, 3)
    np.testing.assert_allclose(cov.reshape(-1), [0.7, 0, 0, 0, 0.5, 0], atol=1e-7)
    count = usable_towers_per_cube((2, 1, 3), cell)
    assert count.dtype == np.uint16
    np.testing.assert_array_equal(count.reshape(-1), [2, 0, 0, 0, 1, 0])
    np.testing.assert_array_equal(
        usable_towers_per_cube((2, 1, 3), cell, usable=[True, False, True]).reshape(-1), [1, 0, 0, 0, 1, 0]
    )
    # unsorted pairs give the same best values
    np.testing.assert_array_equal(coverage_levels((2, 1, 3), cell[::-1], link[::-1]), cov)


def test_plan_coverage_from_cube_runs_equals_the_pair_functions() -> None:
    # the plan's coverage (CubeTowers.best_links) works from the per-cube runs of the pairs
    from bvlos.plan.cubetowers import CubeTowers

    link, towers = CubeTowers.from_pairs((2, 1, 3), np.array([0, 0, 4]), np.array([3, 5, 1]),
                                         np.array([0.2, 0.7, 0.5])).best_links()  # fmt: skip
    np.testing.assert_allclose(link.reshape(-1), [0.7, 0, 0, 0, 0.5, 0], atol=1e-7)
    np.testing.assert_array_equal(towers.reshape(-1), [2, 0, 0, 0, 1, 0])
    rng = np.random.default_rng(3)
    shape = (3, 7, 9)
    cube = rng.integers(0, 3 * 7 * 9, 400)
    tower = rng.integers(0, 1000, 400)
    key = np.unique(cube * 1000 + tower)  # distinct (cube, tower)
    cube, tower = key // 1000, key % 1000
    link = rng.random(cube.size)
    pairs = CubeTowers.from_pairs(shape, cube, tower, link)
    best, count = pairs.best_links()
    assert best.dtype == np.float32 and count.dtype == np.uint16
    np.testing.assert_array_equal(best, coverage_levels(shape, cube, link))
    np.testing.assert_array_equal(count, usable_towers_per_cube(shape, cube))
