"""Links over terrain (bvlos.model.terrain_link with bvlos.model.strongest.cube_links), against hand geometry.

The box is one row of 21 ground cells (ℓ = 10 m) with the tower at column 0 of the row and the cube at column 20
(200 m away); the physical model without antenna pattern and with the Al-Hourani S-curve referred to the ground,
so P_LoS depends only on the cube's height above its ground and the ground distance, and the received power on
the slant distance: ``P_r = EIRP + G_r - L - FSPL(d_S) - η`` (FSPL = 20·log10(4π·d·f/c)).
"""

from __future__ import annotations

import math
from dataclasses import replace

import numpy as np
import pytest
from affine import Affine
from pyproj import CRS

from bvlos.config.parameters import PhysicalLink, RadioProfile
from bvlos.errors import CoverageWarning, InputError
from bvlos.grid import Grid
from bvlos.ingest.terrain import DemSurface, Terrain
from bvlos.model.strongest import cube_links
from bvlos.model.terrain_link import LinkTerrain, link_terrain, terrain_altitude
from bvlos.model.transmitters import Transmitters

H, M, N, ELL = 3, 1, 21, 10.0
#: 46 dBm, no reference offset, 15 dBi, 1800 MHz, a 10 m mast.
TX = Transmitters.from_profiles([RadioProfile(46.0, 15.0, 1800.0, 10.0, 0.0)])
MODEL = PhysicalLink(
    line_of_sight="al_hourani", elevation_reference="ground", antenna_pattern="none", max_towers=1,
    sensitivity_dbm=-200.0, max_range_m=None,
)  # fmt: skip


def _only(z: int) -> np.ndarray:
    """The free cubes: only the cube at column 20 and level z."""
    free = np.zeros((H, M, N), dtype=bool)
    free[z - 1, 0, 20] = True
    return free


def _power(slant_m: float, excess_db: float) -> float:
    fspl = 20.0 * math.log10(4.0 * math.pi * slant_m * 1800e6 / 299_792_458.0)
    return 46.0 + 15.0 + 0.0 - 2.0 - fspl - excess_db


def _terrain(surface_row: np.ndarray, tower_ground: float = 0.0) -> LinkTerrain:
    return LinkTerrain(np.zeros((M, N)), np.array([tower_ground]), surface_row.reshape(1, N).astype(float), 0)


def _links(z: int, terrain: LinkTerrain | None, model: PhysicalLink = MODEL):
    return cube_links(_only(z), [0], [0], TX, ELL, model, terrain=terrain)


def test_hand_budget_over_flat_ground():
    got = _links(1, None)
    eta_l, eta_n = MODEL.excess_db
    a, b = MODEL.s_curve_ab
    p = 1 / (1 + a * math.exp(-b * (math.degrees(math.atan2(10.0, 200.0)) - a)))
    # antenna 10 m, cube 10 m: d_S = 200 m
    assert got.power_dbm[0] == pytest.approx(p * _power(200.0, eta_l) + (1 - p) * _power(200.0, eta_n), abs=1e-4)


def test_ridge_between_tower_and_cube_turns_the_pair_nlos():
    # antenna and cube centre both 10 m AMSL: the ray is level at 10 m; a 50 m ridge at column 10 rises above it
    ridge = np.zeros(N)
    ridge[10] = 50.0
    got = _links(1, _terrain(ridge))
    assert got.power_dbm[0] == pytest.approx(_power(200.0, MODEL.excess_db[1]), abs=1e-4)  # P_LoS = 0
    # a 9 m ridge stays below the ray: the pair is as over flat ground
    low = np.zeros(N)
    low[10] = 9.0
    assert _links(1, _terrain(low)).power_dbm[0] == _links(1, None).power_dbm[0]
    # level 3 (30 m) over the 50 m ridge: the ray from 10 m to 30 m is at 20 m over column 10, still blocked;
    # a 15 m ridge there is cleared
    assert _links(3, _terrain(ridge)).power_dbm[0] == pytest.approx(
        _power(math.hypot(200.0, 20.0), MODEL.excess_db[1]), abs=1e-4
    )
    low[10] = 15.0
    assert _links(3, _terrain(low)).power_dbm[0] == _links(3, None).power_dbm[0]


def test_terrain_altitude_by_hand():
    # 40 samples (every half cell); a sample is read at the cell it falls in, so a cell counts from where the ray
    # enters it: the 40 m cell at column 5 from x = 4.5 cells, s = 4.5/20, and the target must be at
    # 10 + (40 - 10)/(4.5/20) = 143.33 m
    surface = np.zeros((1, N))
    surface[0, 5] = 40.0
    assert terrain_altitude(surface, 0, 0, 0, 10.0, 20, 0, 1e9) == pytest.approx(10.0 + 30.0 / 0.225)
    assert terrain_altitude(surface, 0, 0, 0, 10.0, 20, 0, 100.0) == math.inf  # blocked above the column's top
    # flat ground: the last sample outside the target's cell (x = 19 cells) decides, 10 - 10/0.95
    flat = terrain_altitude(np.zeros((1, N)), 0, 0, 0, 10.0, 20, 0, 1e9)
    assert flat == pytest.approx(10.0 - 10.0 / 0.95)
    # the tower's and the target's own cells do not count
    own = np.zeros((1, N))
    own[0, 0] = own[0, 20] = 500.0
    assert terrain_altitude(own, 0, 0, 0, 10.0, 20, 0, 1e9) == flat
    assert terrain_altitude(own, 0, 0, 0, 10.0, 1, 0, 1e9) == -math.inf  # neighbours: nothing between


def test_tower_on_a_100_m_hill():
    # the tower's ground 100 m AMSL (the hill under columns 0-1), the cube's 0 m: the antenna is at 110 m and the
    # cube centre at 10 m, d_S = hypot(200, 100) instead of 200: 20·log10(sqrt(5)/2) = 0.969 dB more path loss,
    # the same P_LoS (the S-curve of the cube's height above its own ground)
    hill = np.zeros(N)
    hill[:2] = 100.0
    flat, on_hill = _links(1, None), _links(1, _terrain(hill, tower_ground=100.0))
    assert flat.power_dbm[0] - on_hill.power_dbm[0] == pytest.approx(20 * math.log10(math.sqrt(5) / 2), abs=1e-4)
    assert 20 * math.log10(math.sqrt(5) / 2) == pytest.approx(0.969, abs=1e-3)


def test_cube_ground_raises_the_cube():
    # the cube's column stands on 100 m: its level-1 centre is at 110 m AMSL, 100 m above the antenna
    ground = np.zeros((M, N))
    ground[0, 20] = 100.0
    terrain = LinkTerrain(ground, np.zeros(1), np.zeros((1, N)), 0)
    flat_model = replace(MODEL, line_of_sight="obstacles")  # P_LoS = 1 when clear: the power is the LoS power
    got = cube_links(_only(1), [0], [0], TX, ELL, flat_model, obstacles=np.zeros((M, N)), terrain=terrain)
    assert got.power_dbm[0] == pytest.approx(_power(math.hypot(200.0, 100.0), MODEL.excess_db[0]), abs=1e-4)
    assert got.clear is not None and got.clear[0]


def test_flat_terrain_is_bit_identical_to_none():
    rng = np.random.default_rng(3)
    h, m, n, t = 4, 15, 17, 20
    obstacles = np.where(rng.random((m, n)) < 0.25, rng.uniform(5.0, 45.0, (m, n)), 0.0)
    free = np.stack([obstacles < (z - 0.5) * 10.0 for z in range(1, h + 1)])
    tc, tr = rng.integers(-3, n + 3, t), rng.integers(-3, m + 3, t)
    tx = Transmitters.from_profiles([RadioProfile(float(rng.uniform(20, 46)), 15.0, 1800.0, 25.0) for _ in range(t)])
    flat = LinkTerrain(np.zeros((m, n)), np.zeros(t), np.zeros((m + 6, n + 6)), 3)
    for los in ("itu_p1410", "al_hourani", "obstacles"):
        model = PhysicalLink(line_of_sight=los, max_towers=3)
        a = cube_links(free, tc, tr, tx, ELL, model, obstacles=obstacles)
        b = cube_links(free, tc, tr, tx, ELL, model, obstacles=obstacles, terrain=flat)
        np.testing.assert_array_equal(a.indptr, b.indptr)
        np.testing.assert_array_equal(a.tower, b.tower)
        np.testing.assert_array_equal(a.link, b.link)
        np.testing.assert_array_equal(a.power_dbm, b.power_dbm)


def test_terrain_needs_the_fast_path():
    with pytest.raises(InputError, match="links over terrain need the nearest-first ranking"):
        _links(1, _terrain(np.zeros(N)), replace(MODEL, max_towers=None))


def test_link_terrain_from_a_dem_and_a_tower_outside_it():
    crs = CRS.from_epsg(3067)
    grid = Grid(crs, (0.0, 0.0, 40.0, 20.0), 10.0, 2)  # 2 rows × 4 columns
    # a DEM with 10 m nodes over x in [-20, 60], y in [-20, 40], heights rising 1 m per metre eastwards
    cols, rows = 8, 6
    xs = -20.0 + 5.0 + 10.0 * np.arange(cols)
    amsl = np.tile(xs, (rows, 1)) + 100.0
    surface = DemSurface(amsl, Affine(10.0, 0, -20.0, 0, -10.0, 40.0), crs.to_wkt(), 10.0)
    terrain = Terrain(np.full((2, 4), 150.0), np.full((2, 4), 90.0), ("dem",), ("egm96",), (surface,))
    with pytest.warns(CoverageWarning) as caught:
        lt = link_terrain(terrain, grid, [1, 40], [0, 0])  # the second tower is 360 m east, outside the DEM
    messages = [str(w.message) for w in caught]
    assert any("1 of 2 towers lie outside the DEMs" in s and "90.0 m AMSL" in s for s in messages)
    assert any("lie outside the DEMs; the terrain there does not obstruct" in s for s in messages)
    assert lt.pad == 37
    # the first tower at the centre of column 1 (x = 15): 115 m
    np.testing.assert_allclose(lt.tower_ground, [115.0, 90.0])
    assert lt.surface.shape == (2 + 2 * 37, 4 + 2 * 37)
    assert lt.surface[37, 37] == pytest.approx(105.0)  # the box's cell (0, 0), x = 5
    assert np.isneginf(lt.surface[37, -1])
