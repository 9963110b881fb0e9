"""The k strongest towers nearest first (bvlos.model.strongest) against the exhaustive enumeration.

The reference is `bvlos.model.pairs.candidate_pairs` with ``exhaustive=True`` (every (tower, cube) pair
evaluated, itself checked against a brute force in tests/test_pairs.py) and the float64 links of
`bvlos.model.radio.physical_link`; the tie case is worked out by hand.
"""

from __future__ import annotations

import numpy as np
import pytest

from bvlos.config.parameters import PhysicalLink, RadioProfile
from bvlos.errors import InputError
from bvlos.model.pairs import candidate_pairs
from bvlos.model.propagation import itu_los_table
from bvlos.model.radio import physical_link
from bvlos.model.strongest import _itu_tables, cube_links, fast_path, ray_altitude, unique_rows
from bvlos.model.transmitters import Transmitters, transmitters_from_radio
from bvlos.model.viewshed import Viewshed
from bvlos.plan.graph import build_graph
from bvlos.plan.route import solve_route


def _random_case(seed: int, h: int = 4, m: int = 17, n: int = 19, n_towers: int = 25, same: bool = False):
    rng = np.random.default_rng(seed)
    obstacles = np.where(rng.random((m, n)) < 0.25, rng.uniform(5.0, 45.0, (m, n)), 0.0)
    free = np.stack([obstacles < (z - 0.5) * 10.0 for z in range(1, h + 1)])
    tc, tr = rng.integers(-4, n + 4, n_towers), rng.integers(-4, m + 4, n_towers)
    if same:  # identical transmitters on a lattice: many exact ties
        tx = transmitters_from_radio(["LTE"] * n_towers)
    else:
        profiles = [
            RadioProfile(
                float(rng.uniform(20, 46)), 15.0, float(rng.choice([900.0, 1800.0])), float(rng.uniform(8, 40))
            )
            for _ in range(n_towers)
        ]
        tx = Transmitters.from_profiles(profiles)
    return free, obstacles, tc, tr, tx


def _assert_same(free, obstacles, tc, tr, tx, model, tile=8):
    """cube_links gives the exhaustive pairs, and their float64 links to float32 precision."""
    ref = candidate_pairs(free, tc, tr, tx, 10.0, model, obstacles=obstacles, exhaustive=True)
    got = cube_links(free, tc, tr, tx, 10.0, model, obstacles=obstacles, tile=tile)
    np.testing.assert_array_equal(got.cell(), ref.cell)
    np.testing.assert_array_equal(got.tower, ref.tower)
    if model.line_of_sight == "obstacles":
        np.testing.assert_array_equal(got.clear, ref.clear)
    else:
        assert got.clear is None
    links = physical_link(free.shape, ref.cell, ref.tower, tc, tr, tx, 10.0, model, clear=ref.clear)
    assert links.usable.all()
    np.testing.assert_allclose(got.link, links.link, rtol=0, atol=1e-6)
    np.testing.assert_allclose(got.power_dbm, links.power_dbm, rtol=0, atol=1e-4)
    assert got.tower.dtype == np.int32 and got.link.dtype == np.float32 and got.power_dbm.dtype == np.float32
    assert np.diff(got.indptr).max(initial=0) <= model.max_towers
    return got, ref


@pytest.mark.parametrize("line_of_sight", ["itu_p1410", "al_hourani", "obstacles"])
@pytest.mark.parametrize("k", [1, 4])
def test_nearest_first_gives_the_exhaustive_pairs(line_of_sight: str, k: int) -> None:
    for seed in range(3):
        free, obstacles, tc, tr, tx = _random_case(seed)
        model = PhysicalLink(
            line_of_sight=line_of_sight, max_towers=k, max_range_m=[80.0, 150.0, None][seed], sensitivity_dbm=-75.0
        )
        got, ref = _assert_same(free, obstacles, tc, tr, tx, model, tile=[8, 3, 5][seed])
        assert len(ref) > 0


def test_towers_far_beyond_the_range_change_nothing() -> None:
    # towers scattered up to 40 cells from a 17 x 19 box with a 60 m range: the rings stop at the range, so the far
    # ones are never listed, and the pairs are the exhaustive ones (every near tower kept, none of the far ones)
    free, obstacles, tc, tr, tx = _random_case(11, n_towers=60)
    rng = np.random.default_rng(11)
    tc = np.concatenate([tc[:20], rng.integers(-40, 60, 40)])
    tr = np.concatenate([tr[:20], rng.integers(-40, 57, 40)])
    for los in ("itu_p1410", "obstacles"):
        model = PhysicalLink(line_of_sight=los, max_towers=4, max_range_m=60.0, sensitivity_dbm=-90.0)
        got, ref = _assert_same(free, obstacles, tc, tr, tx, model, tile=4)
        assert len(ref) > 0
        far = np.hypot(np.clip(tc, 0, 18) - tc, np.clip(tr, 0, 16) - tr) * 10.0 > 60.0
        assert far.any() and not np.isin(got.tower, np.flatnonzero(far)).any()


@pytest.mark.parametrize(
    "options",
    [
        {"antenna_pattern": "none", "elevation_reference": "ground"},
        {"excess_loss": "none", "reliability": "logistic"},
        {"min_los_probability": 0.6, "reliability": "normalised", "path_loss_exponent": 2.7},
        {"line_of_sight": "obstacles", "excess_loss_db": (25.0, 5.0), "min_los_probability": 1.0},
        {"line_of_sight": "al_hourani", "s_curve": (4.88, 0.43), "downtilt_deg": -5.0},
    ],
)
def test_every_model_option_gives_the_exhaustive_pairs(options: dict) -> None:
    free, obstacles, tc, tr, tx = _random_case(7)
    _assert_same(free, obstacles, tc, tr, tx, PhysicalLink(max_towers=3, sensitivity_dbm=-80.0, **options))


def test_identical_towers_ties_go_to_the_lower_tower() -> None:
    # towers 0..3 at the corners of a 3 x 3 box, identical, pattern off: the power falls with the ground
    # distance, so each cube keeps its 2 nearest, and of equally near ones the lower indices
    free = np.ones((1, 3, 3), dtype=bool)
    tx = transmitters_from_radio(["LTE"] * 4)
    model = PhysicalLink(max_towers=2, antenna_pattern="none")
    got = cube_links(free, [0, 2, 0, 2], [0, 0, 2, 2], tx, 10.0, model)
    expected = {
        (0, 0): [0, 1],  # t0 at 0; t1, t2 at 2
        (1, 0): [0, 1],  # t0, t1 at 1
        (2, 0): [0, 1],  # t1 at 0; t0, t3 at 2
        (0, 1): [0, 2],  # t0, t2 at 1
        (1, 1): [0, 1],  # all four at √2
        (2, 1): [1, 3],  # t1, t3 at 1
        (0, 2): [0, 2],  # t2 at 0; t0, t3 at 2
        (1, 2): [2, 3],  # t2, t3 at 1
        (2, 2): [1, 3],  # t3 at 0; t1, t2 at 2
    }
    for (x, y), towers in expected.items():
        f = y * 3 + x
        assert got.tower[got.indptr[f] : got.indptr[f + 1]].tolist() == towers, (x, y)


def test_a_lattice_of_identical_towers_gives_the_exhaustive_pairs() -> None:
    free, obstacles, tc, tr, tx = _random_case(3, h=3, m=30, n=30, n_towers=40, same=True)
    for los in ("itu_p1410", "obstacles"):
        _assert_same(free, obstacles, tc, tr, tx, PhysicalLink(max_towers=4, line_of_sight=los))


def test_only_a_fraction_of_the_budgets_is_evaluated() -> None:
    free, obstacles, tc, tr, tx = _random_case(5, h=4, m=40, n=40, n_towers=120, same=True)
    got = cube_links(free, tc, tr, tx, 10.0, PhysicalLink(max_towers=2))
    every = int(free.sum()) * tc.size  # every tower is within the default 5 km of every cube
    assert 0 < got.evaluations < 0.1 * every


def test_float32_links_leave_the_optimum_unchanged() -> None:
    for seed in range(4):
        free, obstacles, tc, tr, tx = _random_case(seed, h=3, m=14, n=14, n_towers=12)
        model = PhysicalLink(max_towers=3, sensitivity_dbm=-80.0, line_of_sight=["itu_p1410", "obstacles"][seed % 2])
        got = cube_links(free, tc, tr, tx, 10.0, model, obstacles=obstacles)
        cell = got.cell()
        links = physical_link(free.shape, cell, got.tower, tc, tr, tx, 10.0, model, clear=got.clear)
        safeness = np.random.default_rng(seed).uniform(0.9, 1.0, free.shape)
        start, goal = int(cell[0]), int(cell[-1])
        routes = [
            solve_route(build_graph(free.shape, cell, got.tower.astype(np.int64), link, safeness), start, goal)
            for link in (links.link, got.link.astype(np.float64))
        ]
        np.testing.assert_array_equal(routes[0].cells, routes[1].cells)
        assert len(routes[0].cells) > 2
        assert routes[1].cost == pytest.approx(routes[0].cost, rel=1e-6)


@pytest.mark.parametrize("options", [{"max_towers": None}, {"visibility": "square", "max_towers": 2}])
def test_other_models_fall_back_to_the_exhaustive_links(options: dict) -> None:
    free, obstacles, tc, tr, tx = _random_case(2, h=2, m=9, n=9, n_towers=6)
    model = PhysicalLink(sensitivity_dbm=-80.0, **options)
    assert not fast_path(model)
    ref = candidate_pairs(free, tc, tr, tx, 10.0, model)
    links = physical_link(free.shape, ref.cell, ref.tower, tc, tr, tx, 10.0, model)
    got = cube_links(free, tc, tr, tx, 10.0, model)
    np.testing.assert_array_equal(got.cell(), ref.cell[links.usable])
    np.testing.assert_allclose(got.link, links.link[links.usable], atol=1e-6)


def test_no_tower_or_no_free_cube_gives_no_pairs() -> None:
    tx = transmitters_from_radio(["LTE"])
    assert cube_links(np.zeros((2, 4, 4), bool), [1], [1], tx, 10.0).n_pairs == 0
    empty = cube_links(np.ones((2, 4, 4), bool), [], [], Transmitters.from_profiles([]), 10.0)
    assert empty.n_pairs == 0 and empty.indptr.shape == (33,)


def test_api_misuse_and_bad_towers() -> None:
    tx = transmitters_from_radio(["LTE"])
    with pytest.raises(ValueError, match="needs the obstacle layer"):
        cube_links(np.ones((1, 3, 3), bool), [1], [1], tx, 10.0, PhysicalLink(line_of_sight="obstacles"))
    with pytest.raises(ValueError, match=r"free must be a \(h, m, n\)"):
        cube_links(np.ones((3, 3), bool), [1], [1], tx, 10.0)
    with pytest.raises(InputError, match="one per tower"):
        cube_links(np.ones((1, 3, 3), bool), [1, 2], [1, 2], tx, 10.0)


def test_the_ray_walk_gives_the_viewshed_altitudes() -> None:
    for seed in range(8):
        rng = np.random.default_rng(seed)
        m, n = (int(v) for v in rng.integers(5, 40, 2))
        obstacles = np.where(rng.random((m, n)) < 0.3, rng.uniform(0, 60, (m, n)), 0.0)
        shed = Viewshed(obstacles, 10.0)
        col, row = int(rng.integers(-5, n + 5)), int(rng.integers(-5, m + 5))
        h_a = float(rng.uniform(5, 50))
        gy, gx = (a.ravel() for a in np.mgrid[0:m, 0:n])
        expected = shed.visible_altitude(col, row, h_a, gx, gy)
        radius = max(abs(col), abs(col - (n - 1)), abs(row), abs(row - (m - 1))) * 2
        padded = np.zeros((m + 2) * (n + 2) + 1)
        padded[:-1].reshape(m + 2, n + 2)[1:-1, 1:-1] = obstacles
        padded[-1] = -np.inf
        walked = np.array(
            [ray_altitude(padded, m, n, 10.0, col, row, h_a, radius, x, y, np.inf) for x, y in zip(gx, gy, strict=True)]
        )
        np.testing.assert_array_equal(walked, expected)
        # stopped above a ceiling: +inf exactly where A lies above it
        capped = np.array(
            [ray_altitude(padded, m, n, 10.0, col, row, h_a, radius, x, y, 30.0) for x, y in zip(gx, gy, strict=True)]
        )
        np.testing.assert_array_equal(capped > 30.0, expected > 30.0)
        np.testing.assert_array_equal(capped[expected <= 30.0], expected[expected <= 30.0])


def test_unique_rows_are_numpys_unique_rows() -> None:
    rng = np.random.default_rng(3)
    for n in (0, 1, 7, 500):
        keys = rng.integers(0, 3, (n, 5)).astype(float) * rng.choice([-1.0, 1.0], (n, 5))  # ±0.0 among them
        want, want_inverse = np.unique(keys, axis=0, return_inverse=True)
        got, inverse = unique_rows(keys)
        np.testing.assert_array_equal(got, want)
        np.testing.assert_array_equal(inverse, want_inverse.reshape(-1))
        np.testing.assert_array_equal(got[inverse], keys)


def test_the_remembered_itu_tables_are_copies_of_the_direct_ones() -> None:
    model = PhysicalLink(line_of_sight="itu_p1410")
    heights = np.array([30.0, 12.5, 30.0])
    first = _itu_tables(model, heights, 4, 10.0, 2000.0)
    first[0][:] = -1.0  # a caller writing into its table changes no later call's
    table, suffix, group = _itu_tables(model, heights, 4, 10.0, 2000.0)
    alpha, beta, gamma = model.itu_abg
    n_max = int(2000.0 * (alpha * beta) ** 0.5 / 1000.0) + 2
    h_tx, h_rx = np.repeat([12.5, 30.0], 4), np.tile([10.0, 20.0, 30.0, 40.0], 2)
    want = itu_los_table(h_tx, h_rx, n_max, gamma).reshape(2, 4, n_max + 1)
    np.testing.assert_array_equal(table, want)
    np.testing.assert_array_equal(suffix, np.maximum.accumulate(want[:, :, ::-1], axis=2)[:, :, ::-1])
    np.testing.assert_array_equal(group, [1, 0, 1])
