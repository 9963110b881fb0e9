"""Line of sight against the obstacle layer, and the Al-Hourani fit (bvlos.model.viewshed).

Hand cases first (every number worked out in a comment), then random boxes against oracles written here:
an exact one for rays along the axes and diagonals, and dense sampling of the segment for the others.
"""

from __future__ import annotations

import logging

import geopandas as gpd
import numpy as np
import pytest
from shapely.geometry import box

from bvlos.config.parameters import ENVIRONMENTS, ITU_ENVIRONMENTS
from bvlos.errors import InputError
from bvlos.model.viewshed import (
    antenna_heights,
    building_statistics,
    building_statistics_from_obstacles,
    fit_al_hourani,
    line_of_sight,
    visible_altitude,
)

CELL = 10.0  # ℓ, metres


# -- hand cases ------------------------------------------------------------------------------------------------
def _wall(height: float, column: int = 5) -> np.ndarray:
    obstacles = np.zeros((11, 12))
    obstacles[:, column] = height
    return obstacles


def test_a_wall_between_tower_and_drone() -> None:
    # tower at (0, 5), antenna 30 m; drone above (10, 5), D = 100 m; a 50 m wall fills column 5, crossed from
    # d = 45 m to 55 m. It rises above the antenna, so its near edge counts: A = 30 + 100·(50 - 30)/45 = 74.444 m.
    a = visible_altitude(_wall(50.0), 0, 5, 30.0, CELL, [10], [5])
    assert a[0] == pytest.approx(74.4444, abs=1e-4)
    # levels 7 (70 m) and 8 (80 m): blocked, then clear
    h, m, n = 12, 11, 12
    cells = np.array([6 * m * n + 5 * n + 10, 7 * m * n + 5 * n + 10])
    got = line_of_sight(_wall(50.0), (h, m, n), cells, np.array([0, 0]), [0], [5], 30.0, CELL)
    np.testing.assert_array_equal(got, [False, True])
    # a 20 m wall, below the antenna: its far edge counts, A = 30 + 100·(20 - 30)/55 = 11.818 m:
    # blocked at 10 m, clear at 20 m
    assert visible_altitude(_wall(20.0), 0, 5, 30.0, CELL, [10], [5])[0] == pytest.approx(11.8182, abs=1e-4)


def test_an_obstacle_behind_the_drone_does_not_block() -> None:
    # open ground between: the last cell before the drone at (8, 5) is left at d = 75 m, the ray must not dip
    # below the ground there: A = 30 + 80·(0 - 30)/75 = -2 m, whatever stands behind the drone
    open_ground = visible_altitude(np.zeros((11, 12)), 0, 5, 30.0, CELL, [8], [5])
    behind = visible_altitude(_wall(80.0, column=10), 0, 5, 30.0, CELL, [8], [5])
    assert open_ground[0] == pytest.approx(-2.0, abs=1e-9)
    assert behind[0] == open_ground[0]


def test_the_towers_own_cell_is_its_mount() -> None:
    obstacles = np.zeros((11, 12))
    obstacles[5, 0] = 100.0  # the tower's own building
    # open ground between, the last cell left at 95 m: A = 30 + 100·(0 - 30)/95 = -1.579 m
    assert visible_altitude(obstacles, 0, 5, 30.0, CELL, [10], [5])[0] == pytest.approx(-1.5789, abs=1e-4)
    # the tower's cell and its neighbours have nothing in between
    got = visible_altitude(obstacles, 0, 5, 30.0, CELL, [0, 1, 1], [5, 5, 6])
    assert np.all(np.isneginf(got))


def test_diagonal_ray_and_corner_cells() -> None:
    # tower (0, 0), antenna 30 m, drone above (6, 6): D = 6·ℓ·√2; a 40 m block in (3, 3) is entered at
    # 2.5·ℓ·√2, so A = 30 + (40 - 30)·6/2.5 = 54 m
    obstacles = np.zeros((8, 8))
    obstacles[3, 3] = 40.0
    assert visible_altitude(obstacles, 0, 0, 30.0, CELL, [6], [6])[0] == pytest.approx(54.0, abs=1e-9)
    # the diagonal touches (3, 2) and (2, 3) only at a corner point: they do not block it
    corners = np.zeros((8, 8))
    corners[2, 3] = corners[3, 2] = 100.0
    open_ground = visible_altitude(np.zeros((8, 8)), 0, 0, 30.0, CELL, [6], [6])
    assert visible_altitude(corners, 0, 0, 30.0, CELL, [6], [6])[0] == open_ground[0]


def test_tower_outside_the_box() -> None:
    # tower 3 cells west of the box at row 5; a 50 m wall in box column 2 (5 cells from it), drone at column 7
    # (10 cells away): A = 30 + 100·20/45 = 74.444 m as in the wall case
    assert visible_altitude(_wall(50.0, column=2), -3, 5, 30.0, CELL, [7], [5])[0] == pytest.approx(74.4444, abs=1e-4)


def test_antenna_heights_on_rooftops() -> None:
    obstacles = np.zeros((4, 4))
    obstacles[1, 1] = 40.0  # taller than the 30 m default: mast on the roof, 40 + 3 m
    obstacles[2, 2] = 12.0  # lower: the 30 m mast stands above it
    got = antenna_heights(obstacles, [1, 2, 0, -5], [1, 2, 0, 1], 30.0)
    np.testing.assert_array_equal(got, [43.0, 30.0, 30.0, 30.0])


# -- random boxes against oracles -------------------------------------------------------------------------------
def _exact_axis_oracle(obstacles, col, row, h_a, tx, ty, altitude):
    """Exact for rays along an axis or a diagonal: cell j of c spans [j - ½, j + ½] along the ray."""
    ox, oy = tx - col, ty - row
    c = max(abs(ox), abs(oy))
    sx, sy = np.sign(ox), np.sign(oy)
    m, n = obstacles.shape
    for j in range(1, c):
        x, y = col + sx * j, row + sy * j
        top = obstacles[y, x] if 0 <= x < n and 0 <= y < m else 0.0
        for edge in (j - 0.5, j + 0.5):
            if top > h_a + (altitude - h_a) * edge / c:
                return False
    return True


def _sampling_oracle(obstacles, col, row, h_a, tx, ty, altitude, samples=3000):
    """Sample the segment densely; ignore the tower's and the drone's own cells."""
    m, n = obstacles.shape
    s = (np.arange(samples) + 0.5) / samples
    px = col + s[None, :] * (tx - col)[:, None]
    py = row + s[None, :] * (ty - row)[:, None]
    cx, cy = np.floor(px + 0.5).astype(int), np.floor(py + 0.5).astype(int)
    inside = (cx >= 0) & (cx < n) & (cy >= 0) & (cy < m)
    top = np.zeros(cx.shape)
    top[inside] = obstacles[cy[inside], cx[inside]]
    own = ((cx == col) & (cy == row)) | ((cx == tx[:, None]) & (cy == ty[:, None]))
    ray = h_a + s[None, :] * (altitude - h_a)[:, None]
    return ~((top > ray) & ~own).any(axis=1)


def _blocks(rng, m, n, count):
    obstacles = np.zeros((m, n))
    for _ in range(count):
        x, y = rng.integers(0, n), rng.integers(0, m)
        w, d = rng.integers(2, 6, 2)
        obstacles[y : y + d, x : x + w] = np.maximum(obstacles[y : y + d, x : x + w], rng.uniform(5, 50))
    return obstacles


def test_exact_on_axis_and_diagonal_rays() -> None:
    rng = np.random.default_rng(11)
    checked = 0
    for _ in range(6):
        m, n = (int(v) for v in rng.integers(12, 30, 2))
        obstacles = np.where(rng.random((m, n)) < 0.35, rng.uniform(0, 60, (m, n)), 0.0)
        col, row = int(rng.integers(0, n)), int(rng.integers(0, m))
        h_a = float(rng.uniform(5, 50))
        gx, gy = np.meshgrid(np.arange(n), np.arange(m))
        gx, gy = gx.ravel(), gy.ravel()
        ox, oy = gx - col, gy - row
        on = ((ox == 0) | (oy == 0) | (np.abs(ox) == np.abs(oy))) & ((ox != 0) | (oy != 0))
        a_min = visible_altitude(obstacles, col, row, h_a, CELL, gx[on], gy[on])
        for altitude in (10.0, 40.0, 70.0, 120.0):
            want = [
                _exact_axis_oracle(obstacles, col, row, h_a, x, y, altitude)
                for x, y in zip(gx[on], gy[on], strict=True)
            ]
            np.testing.assert_array_equal(altitude >= a_min, want)
            checked += len(want)
    assert checked > 1000


@pytest.mark.parametrize(("field", "threshold"), [("blocks", 0.99), ("noise", 0.985)])
def test_agrees_with_dense_sampling(field: str, threshold: float) -> None:
    # "blocks": rectangular buildings 2-5 cells wide; "noise": 30 % of the cells at random heights, the hardest
    # case for the approximation (a ray shifted by less than half a cell clips the corner of another cell)
    rng = np.random.default_rng(5)
    agree = total = 0
    for _ in range(8):
        m, n = (int(v) for v in rng.integers(15, 32, 2))
        if field == "blocks":
            obstacles = _blocks(rng, m, n, m * n // 30)
        else:
            obstacles = np.where(rng.random((m, n)) < 0.3, rng.uniform(0, 60, (m, n)), 0.0)
        col, row = int(rng.integers(-5, n + 5)), int(rng.integers(-5, m + 5))
        h_a = float(rng.uniform(5, 50))
        gx, gy = np.meshgrid(np.arange(n), np.arange(m))
        gx, gy = gx.ravel(), gy.ravel()
        a_min = visible_altitude(obstacles, col, row, h_a, CELL, gx, gy)
        for z in (1, 3, 6, 12):
            altitude = np.full(gx.size, z * CELL)
            want = _sampling_oracle(obstacles, col, row, h_a, gx, gy, altitude)
            agree += int(np.sum((altitude >= a_min) == want))
            total += gx.size
    assert agree / total >= threshold


def test_chunked_ray_walk_gives_the_same_altitudes(monkeypatch: pytest.MonkeyPatch) -> None:
    import bvlos.model.viewshed as viewshed

    rng = np.random.default_rng(8)
    obstacles = _blocks(rng, 25, 31, 30)
    gx, gy = np.meshgrid(np.arange(31), np.arange(25))
    whole = visible_altitude(obstacles, 40, -6, 35.0, CELL, gx.ravel(), gy.ravel())
    monkeypatch.setattr(viewshed, "_SLOTS", 50)  # a few rays per pass
    np.testing.assert_array_equal(visible_altitude(obstacles, 40, -6, 35.0, CELL, gx.ravel(), gy.ravel()), whole)


def test_line_of_sight_of_pairs_matches_the_altitude_map() -> None:
    rng = np.random.default_rng(2)
    h, m, n = 5, 14, 17
    obstacles = _blocks(rng, m, n, 10)
    tc, tr = np.array([3, 20, -2]), np.array([4, 7, 15])
    heights = np.array([30.0, 25.0, 45.0])
    cell = rng.integers(0, h * m * n, 300)
    tower = rng.integers(0, 3, 300)
    got = line_of_sight(obstacles, (h, m, n), cell, tower, tc, tr, heights, CELL)
    for t in range(3):
        sel = tower == t
        ground = cell[sel] % (m * n)
        a_min = visible_altitude(obstacles, tc[t], tr[t], heights[t], CELL, ground % n, ground // n)
        np.testing.assert_array_equal(got[sel], (cell[sel] // (m * n) + 1) * CELL >= a_min)
    with pytest.raises(ValueError, match=r"obstacles have shape \(3, 3\); the box needs \(14, 17\)"):
        line_of_sight(np.zeros((3, 3)), (h, m, n), cell, tower, tc, tr, heights, CELL)


# -- the Al-Hourani S-curve from building statistics -------------------------------------------------------------
@pytest.mark.parametrize("environment", list(ITU_ENVIRONMENTS))
def test_fit_gives_back_the_standard_environments(environment: str) -> None:
    a, b = fit_al_hourani(*ITU_ENVIRONMENTS[environment])
    want_a, want_b = ENVIRONMENTS[environment]
    assert a == pytest.approx(want_a, abs=0.005)
    assert b == pytest.approx(want_b, abs=0.005)


def test_fit_clips_outside_its_domain(caplog: pytest.LogCaptureFixture) -> None:
    with caplog.at_level(logging.WARNING, logger="bvlos.model.viewshed"):
        a, b = fit_al_hourani(0.9, 1000.0, 80.0)  # α·β = 900, γ = 80 m: clipped to 250 and 50 m
    assert "outside the Al-Hourani fit" in caplog.text
    assert (a, b) == fit_al_hourani(0.25, 1000.0, 50.0)
    assert a > 0 and b > 0
    with pytest.raises(InputError, match=r"built_up_ratio = 1.5 must lie in \[0, 1\]"):
        fit_al_hourani(1.5, 100.0, 10.0)


def test_building_statistics_of_footprints() -> None:
    # four 10 m x 10 m buildings, 10, 20, 30 and 40 m tall, in 100 m x 100 m: α = 400/10⁴ = 0.04,
    # β = 4 / 0.01 km² = 400 per km², mean 25 m, γ = sqrt((100 + 400 + 900 + 1600)/4/2) = 19.3649 m
    shapes = [box(x, 0, x + 10, 10) for x in (0, 20, 40, 60)]
    buildings = gpd.GeoDataFrame({"height": [10.0, 20.0, 30.0, 40.0]}, geometry=shapes, crs="EPSG:32635")
    stats = building_statistics(buildings, area_m2=100.0 * 100.0)
    assert stats.built_up_ratio == pytest.approx(0.04)
    assert stats.buildings_per_km2 == pytest.approx(400.0)
    assert stats.mean_height_m == pytest.approx(25.0)
    assert stats.height_scale_m == pytest.approx(19.3649, abs=1e-4)
    assert stats.count == 4
    assert stats.itu_parameters() == (stats.built_up_ratio, 400.0, stats.height_scale_m)
    with pytest.raises(InputError, match=r"project them to a metric CRS"):
        building_statistics(buildings.to_crs("EPSG:4326"), 1e4)


def test_building_statistics_of_the_obstacle_layer() -> None:
    # two blobs in a 10 x 10 grid of 10 m cells (1 ha): 2 buildings per 0.01 km² = 200 per km²;
    # 5 built cells of 100: α = 0.05; tallest cells 12 m and 30 m, mean 21 m
    obstacles = np.zeros((10, 10))
    obstacles[1, 1:4] = [8.0, 12.0, 10.0]
    obstacles[6:8, 6] = [30.0, 25.0]
    stats = building_statistics_from_obstacles(obstacles, CELL)
    assert stats.count == 2
    assert stats.buildings_per_km2 == pytest.approx(200.0)
    assert stats.built_up_ratio == pytest.approx(0.05)
    assert stats.mean_height_m == pytest.approx(21.0)
