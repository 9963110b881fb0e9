"""bvlos.plan.legs: a flown line's dependability split over its legs, worked out by hand.

The box: one row of four cubes at level 1 (plus an empty level 2), ℓ = 10 m, EPSG:3067 from (0, 0).
Tower 0 is seen by cubes x = 0, 1 with L = 0.9, 0.8; tower 1 by x = 1, 2, 3 with L = 0.5, 0.7, 0.6;
P_HSR = 0.5 everywhere; P_GS = 0.99, 0.98, 0.97, 0.96 along x.

The line runs from the centre of cube 0 (u = 0.5) to the centre of cube 3 (u = 3.5): lengths 0.5, 1, 1, 0.5.
Staying on tower 0 through cube 1 (L 0.8) beats switching there (L 0.5), so the towers are 0, 0, 1, 1 and the
handover is on entering cube 2, at u = 2 (the split point).
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from pyproj import CRS

from bvlos.grid import Grid
from bvlos.plan.cubetowers import CubeTowers
from bvlos.plan.flight import CRUISE, LANDING, TAKEOFF, Column, flown_line
from bvlos.plan.legs import cube_profile, leg_factors
from bvlos.plan.smoothing import line_cost

GRID = Grid(CRS.from_epsg(3067), (0.0, 0.0, 40.0, 10.0), 10.0, 2)
TOWERS = CubeTowers.from_pairs(
    GRID.shape3d,
    np.array([0, 1, 1, 2, 3]),
    np.array([0, 0, 1, 1, 1]),
    np.array([0.9, 0.8, 0.5, 0.7, 0.6]),
    handover_success=0.5,
)
SAFENESS = np.ones(GRID.shape3d)
SAFENESS[0, 0] = [0.99, 0.98, 0.97, 0.96]


def line(waypoints: list[list[float]], *, columns: bool = False):
    wp = np.array(waypoints, dtype=float)
    cost = line_cost(wp, TOWERS, SAFENESS)
    col = {}
    if columns:
        col = dict(takeoff=Column(x=0, y=0, surface_m=0.0, level=1), landing=Column(x=3, y=0, surface_m=0.0, level=1))
    return flown_line(wp, cost, GRID, **col)


def test_two_legs_split_at_the_handover():
    fl = line([[0.5, 0.5, 1], [3.5, 0.5, 1]])
    assert fl.cost.towers[fl.cost.lengths > 0].tolist() == [0, 0, 1, 1]  # the hand-worked assignment
    np.testing.assert_allclose(fl.points[:, 0], [5.0, 20.0, 35.0])  # the split point at u = 2: x = 20 m
    f = leg_factors(fl, cube_profile(fl, TOWERS, SAFENESS, 10.0), 10.0)
    np.testing.assert_allclose(f.ground_safeness, [0.99**0.5 * 0.98, 0.97 * 0.96**0.5], rtol=1e-13)
    np.testing.assert_allclose(f.link_reliability, [0.9**0.5 * 0.8, 0.7 * 0.6**0.5], rtol=1e-13)
    np.testing.assert_allclose(f.handover_success, [0.5, 0.5], rtol=1e-13)
    assert f.handover.tolist() == [True, True]  # the first attachment, then the change of tower
    np.testing.assert_allclose(f.link_min, [0.8, 0.6])
    assert f.cost.sum() == pytest.approx(fl.cost.cost, rel=1e-13)


def test_a_cube_at_a_waypoint_is_shared_between_its_two_legs():
    # a waypoint at the centre of cube 1: the score merges cube 1 (length 1), the legs get ½ each
    fl = line([[0.5, 0.5, 1], [1.5, 0.5, 1], [3.5, 0.5, 1]])
    assert fl.cost.lengths[fl.cost.lengths > 0].tolist() == [0.5, 1.0, 1.0, 0.5]
    np.testing.assert_allclose(fl.points[:, 0], [5.0, 15.0, 20.0, 35.0])
    f = leg_factors(fl, cube_profile(fl, TOWERS, SAFENESS, 10.0), 10.0)
    np.testing.assert_allclose(f.ground_safeness, [(0.99 * 0.98) ** 0.5, 0.98**0.5, 0.97 * 0.96**0.5], rtol=1e-13)
    np.testing.assert_allclose(f.link_reliability, [(0.9 * 0.8) ** 0.5, 0.8**0.5, 0.7 * 0.6**0.5], rtol=1e-13)
    np.testing.assert_allclose(f.handover_success, [0.5, 1.0, 0.5])
    assert f.handover.tolist() == [True, False, True]
    assert f.cost.sum() == pytest.approx(fl.cost.cost, rel=1e-13)
    assert f.cumulative_cost[-1] == pytest.approx(fl.cost.cost, rel=1e-13)


def test_takeoff_and_landing_legs_count_one():
    fl = line([[0.5, 0.5, 1], [3.5, 0.5, 1]], columns=True)
    assert fl.leg_kind.tolist() == [TAKEOFF, CRUISE, CRUISE, LANDING]
    prof = cube_profile(fl, TOWERS, SAFENESS, 10.0)
    f = leg_factors(fl, prof, 10.0)
    assert f.ground_safeness[[0, 3]].tolist() == [1.0, 1.0] and f.link_reliability[[0, 3]].tolist() == [1.0, 1.0]
    assert f.handover_success[[0, 3]].tolist() == [1.0, 1.0] and f.handover.tolist() == [False, True, True, False]
    assert math.isnan(f.link_min[0]) and math.isnan(f.link_min[3])
    np.testing.assert_allclose(f.link_reliability[1:3], [0.9**0.5 * 0.8, 0.7 * 0.6**0.5], rtol=1e-13)
    # the cubes on the distance flown: the 10 m take-off first, then 5, 10, 10, 5 m
    np.testing.assert_allclose(prof.start_m, [10.0, 15.0, 25.0, 35.0])
    np.testing.assert_allclose(prof.end_m, [15.0, 25.0, 35.0, 40.0])
    assert prof.tower.tolist() == [0, 0, 1, 1] and prof.attach.tolist() == [True, False, True, False]
    np.testing.assert_allclose(prof.link, [0.9, 0.8, 0.7, 0.6])
    np.testing.assert_allclose(prof.safeness, [0.99, 0.98, 0.97, 0.96])


def test_misuse_is_a_value_error():
    fl = line([[0.5, 0.5, 1], [3.5, 0.5, 1]])
    with pytest.raises(ValueError, match="safeness must have the box's shape"):
        cube_profile(fl, TOWERS, SAFENESS[0], 10.0)
    with pytest.raises(ValueError, match="not one line"):
        cube_profile(fl, TOWERS, SAFENESS, 5.0)  # a cell size that does not belong to the line
    blind = CubeTowers.from_pairs(GRID.shape3d, np.array([0, 1, 2, 3]), np.array([1, 1, 1, 1]), np.full(4, 0.5))
    with pytest.raises(ValueError, match="does not see its tower 0"):
        cube_profile(fl, blind, SAFENESS, 10.0)
