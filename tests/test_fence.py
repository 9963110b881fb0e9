"""The conservative geofence (bvlos.export.fence): containment, clearance and the vertex budget.

Coordinates are plain metres; the route runs north along x = 0 from y = -200 to y = 200 unless a test
says otherwise.
"""

from __future__ import annotations

import numpy as np
import pytest
import shapely

from bvlos.export.fence import (
    BEYOND_MARGIN,
    OVER_BUDGET,
    PX4_FENCE_POINTS,
    WITHIN_CLEARANCE,
    build_fence,
    vertex_count,
)

ROUTE = np.array([[0.0, -200.0, 40.0], [0.0, 200.0, 40.0]])
ROUTE_LINE = shapely.LineString(ROUTE[:, :2])


def ngon(cx: float, cy: float, r: float, n: int) -> shapely.Polygon:
    a = np.linspace(0, 2 * np.pi, n + 1)[:-1]
    return shapely.Polygon(np.c_[cx + r * np.cos(a), cy + r * np.sin(a)])


def assert_promises(fence, zones, clearance_m, max_vertices=PX4_FENCE_POINTS, route=ROUTE_LINE):
    """Each polygon hole-free, ≥ clearance from the route, the total within budget, and every fenced zone covered."""
    assert fence.vertices == sum(vertex_count(p) for p in fence.polygons) <= max_vertices
    for p in fence.polygons:
        assert isinstance(p, shapely.Polygon) and p.is_valid and len(p.interiors) == 0
        assert shapely.distance(p, route) >= clearance_m - 1e-9
    left = {lo.zone for lo in fence.left_out}
    for i, zone in enumerate(zones):
        if i not in left:
            cover = shapely.union_all([p for p, z in zip(fence.polygons, fence.zone, strict=True) if z == i])
            assert shapely.covers(cover, zone), f"zone {i} is not covered"


def test_a_70_vertex_circle_fits_in_64():
    zone = ngon(500, 0, 100, 70)
    fence = build_fence([zone], [ROUTE], clearance_m=20.0)
    assert_promises(fence, [zone], 20.0)
    (poly,) = fence.polygons
    assert 3 <= vertex_count(poly) <= 64 and shapely.covers(poly, zone)
    assert fence.left_out == [] and list(fence.zone) == [0]
    # the budget is spent: a 64-gon circumscribed about a 70-gon is within 0.1 % of its area
    assert vertex_count(poly) == 64 and poly.area / zone.area < 1.001


def test_three_zones_share_the_budget():
    zones = [ngon(100, 0, 50, 70), ngon(300, 0, 50, 70), ngon(900, 0, 50, 70)]
    fence = build_fence(zones, [ROUTE], clearance_m=20.0)
    assert_promises(fence, zones, 20.0)
    assert len(fence.polygons) == 3 and sorted(fence.zone) == [0, 1, 2]
    counts = [vertex_count(p) for p in fence.polygons]
    assert sum(counts) <= 64
    # nearest first, and the nearest zone is drawn with at least as many vertices as the farthest
    assert list(fence.zone) == [0, 1, 2] and counts[0] >= counts[2]


def test_a_zone_10_m_from_the_route_keeps_the_clearance():
    zone = ngon(60, 0, 50, 70)  # its west edge at x = 10
    fence = build_fence([zone], [ROUTE], clearance_m=5.0)
    assert_promises(fence, [zone], 5.0)
    assert shapely.distance(fence.polygons[0], ROUTE_LINE) >= 5.0


def test_a_concave_zone_around_the_route():
    # a U open to the south around the route's north end (x = 0, y = 200): the hull would swallow the route
    u = shapely.Polygon([(-100, 150), (-100, 400), (100, 400), (100, 150), (60, 150), (60, 300), (-60, 300),
                         (-60, 150)])  # fmt: skip
    assert shapely.distance(u.convex_hull, ROUTE_LINE) == 0
    fence = build_fence([u], [ROUTE], clearance_m=20.0)
    assert_promises(fence, [u], 20.0)
    assert len(fence.polygons) == 1


def test_too_few_vertices_drop_the_farthest():
    # three zones at 80, 180 and 580 m need a triangle each at least; 7 vertices fit two
    zones = [ngon(100, 0, 20, 12), ngon(200, 0, 20, 12), ngon(600, 0, 20, 12)]
    fence = build_fence(zones, [ROUTE], clearance_m=20.0, max_vertices=7)
    assert_promises(fence, zones, 20.0, max_vertices=7)
    assert list(fence.zone) == [0, 1]
    assert [(lo.zone, lo.reason) for lo in fence.left_out] == [(2, OVER_BUDGET)]
    assert fence.left_out[0].distance_m == pytest.approx(580.0)


def test_zones_beyond_the_margin_and_within_the_clearance():
    far = ngon(3000, 0, 50, 8)  # 2950 m away, beyond 2 km
    close = shapely.box(2, -10, 20, 10)  # 2 m from the route: no fence keeps 5 m
    fence = build_fence([far, close], [ROUTE], clearance_m=5.0)
    assert fence.polygons == []
    reasons = {lo.zone: lo.reason for lo in fence.left_out}
    assert reasons == {0: BEYOND_MARGIN, 1: WITHIN_CLEARANCE}
    assert "zone 1 part 0 (2 m from the route): within clearance" in [str(lo) for lo in fence.left_out]


def test_a_hole_the_route_does_not_use_is_filled():
    zone = shapely.Polygon(
        shapely.box(100, -100, 300, 100).exterior.coords, [shapely.box(150, -50, 250, 50).exterior.coords]
    )
    fence = build_fence([zone], [ROUTE], clearance_m=20.0)
    assert_promises(fence, [zone], 20.0)
    assert len(fence.polygons) == 1 and shapely.covers(fence.polygons[0], shapely.box(100, -100, 300, 100))


def test_a_route_inside_a_hole_is_not_fenced_in():
    # the whole route lies in a permitted island of a big zone: filling it would put the route inside the fence
    zone = shapely.Polygon(shapely.box(-1000, -1000, 1000, 1000).exterior.coords,
                           [shapely.box(-300, -300, 300, 300).exterior.coords])  # fmt: skip
    fence = build_fence([zone], [ROUTE], clearance_m=20.0)
    assert_promises(fence, [zone], 20.0)
    assert len(fence.polygons) >= 2 and set(fence.zone) == {0}
    assert not any(shapely.intersects(p, ROUTE_LINE) for p in fence.polygons)
    # the island stays open: its centre is in no fence polygon
    assert not any(p.contains(shapely.Point(0, 0)) for p in fence.polygons)


def test_a_multipolygon_becomes_several_polygons():
    zone = shapely.MultiPolygon([ngon(100, 0, 20, 10), ngon(-100, 0, 20, 10)])
    fence = build_fence([zone], [ROUTE], clearance_m=20.0)
    assert_promises(fence, [zone], 20.0)
    assert len(fence.polygons) == 2 and list(fence.zone) == [0, 0]


def test_misuse():
    zone = ngon(100, 0, 20, 10)
    with pytest.raises(ValueError, match="clearance_m = -1"):
        build_fence([zone], [ROUTE], clearance_m=-1.0)
    with pytest.raises(ValueError, match="routes is empty"):
        build_fence([zone], [], clearance_m=5.0)
    with pytest.raises(ValueError, match="max_vertices = 2"):
        build_fence([zone], [ROUTE], clearance_m=5.0, max_vertices=2)
    with pytest.raises(ValueError, match=r"routes\[0\] has shape"):
        build_fence([zone], [np.zeros((3, 4))], clearance_m=5.0)
    with pytest.raises(TypeError, match="LineString"):
        build_fence([shapely.LineString([(0, 0), (1, 1)])], [ROUTE], clearance_m=5.0)
