"""Flown lines against the vector volumes (bvlos.plan.verify).

The scene, in UTM 35N metres relative to (X0, Y0), clearances 5 m sideways and 5 m vertically:

- building way/123: footprint [0, 20] x [0, 20], 20 m tall -> volume [-5, 25] x [-5, 25] up to 25 m;
- building part way/124: footprint [100, 120] x [0, 20], from 30 m to 50 m -> 25..55 m;
- zone 'Z': [200, 300] x [0, 100], 50..100 m, buffer 10 m -> [190, 310] x [-10, 110];
- zone 'ALL': [400, 500] x [0, 100], ground to unlimited, buffer 10 m.

Every expected value below is worked out by hand from these numbers.
"""

from __future__ import annotations

import math
import re

import geopandas as gpd
import numpy as np
import pytest
import shapely
from pyproj import Transformer

from bvlos.errors import InputError
from bvlos.plan.verify import Violation, VolumeLabels, build_volumes, verify_line, violation_text, volume_labels

CRS = "EPSG:32635"
X0, Y0 = 385000.0, 6672000.0
SQRT2 = math.sqrt(2.0)


def box(x0: float, y0: float, x1: float, y1: float) -> shapely.Polygon:
    return shapely.box(X0 + x0, Y0 + y0, X0 + x1, Y0 + y1)


def line(*points: tuple[float, float, float]) -> np.ndarray:
    return np.asarray(points, dtype=float) + [X0, Y0, 0.0]


@pytest.fixture(scope="module")
def volumes():
    buildings = gpd.GeoDataFrame(
        {"height": [20.0, 50.0], "min_height": [np.nan, 30.0], "osm_type": ["way", "way"], "osm_id": [123, 124],
         "building": ["yes", None], "building:part": [None, "yes"]},
        geometry=[box(0, 0, 20, 20), box(100, 0, 120, 20)], crs=CRS,
    )  # fmt: skip
    zones = gpd.GeoDataFrame(
        {"name": ["Z", "ALL", "OFF"], "lower_m": [50.0, np.nan, np.nan], "upper_m": [100.0, np.nan, np.nan],
         "blocks": [True, True, False]},
        geometry=[box(200, 0, 300, 100), box(400, 0, 500, 100), box(600, 0, 700, 100)], crs=CRS,
    )  # fmt: skip
    return build_volumes(buildings, zones, crs=CRS, horizontal_clearance_m=5.0, clearance_m=5.0, zone_buffer_m=10.0)


def only(violations: list[Violation]) -> Violation:
    assert len(violations) == 1, [str(v) for v in violations]
    return violations[0]


# --- obstacles ---------------------------------------------------------------------------------


def test_over_the_building_with_margin_is_ok(volumes):
    # 30 m over a 20 m top + 5 m clearance
    assert verify_line("a", line((-20, 10, 30), (40, 10, 30)), volumes) == []


def test_just_under_the_vertical_clearance(volumes):
    # 24 m over a top of 20 + 5: 1 m too low; sideways it would have to move 5 + 10 (the centre line) = 15 m
    v = only(verify_line("a", line((-20, 10, 24), (40, 10, 24)), volumes))
    assert (v.what, v.leg, v.subject, v.how) == ("obstacle", 0, "building way/123", "too low")
    assert v.by_how_much == pytest.approx(1.0, abs=1e-9)
    assert v.altitude_m == pytest.approx(24.0)
    # the worst point of a level pass is where it enters the buffered footprint, x = -5 (to the buffer's rounding)
    assert v.x - X0 == pytest.approx(-5.0, abs=0.02) and v.y - Y0 == pytest.approx(10.0)


def test_through_the_building(volumes):
    # 12 m through: 25 - 12 = 13 m too low (sideways: 5 + 10 = 15 m, more)
    v = only(verify_line("a", line((-20, 10, 12), (40, 10, 12)), volumes))
    assert v.how == "too low" and v.by_how_much == pytest.approx(13.0, abs=1e-9)


def test_cutting_a_corner(volumes):
    # the line x + y = 40 + 3·√2 passes 3 m from the corner (20, 20): 5 - 3 = 2 m too close,
    # the worst point is the foot of the perpendicular, (20 + 3/√2, 20 + 3/√2)
    c = 40 + 3 * SQRT2
    v = only(verify_line("a", line((0, c, 12), (c, 0, 12)), volumes))
    assert v.how == "too close sideways" and v.by_how_much == pytest.approx(2.0, abs=1e-6)
    assert v.x - X0 == pytest.approx(20 + 3 / SQRT2, abs=1e-6)
    assert v.y - Y0 == pytest.approx(20 + 3 / SQRT2, abs=1e-6)
    # 6 m from the corner is outside the 5 m clearance
    c = 40 + 6 * SQRT2
    assert verify_line("a", line((0, c, 12), (c, 0, 12)), volumes) == []


def test_climbing_through_the_clearance(volumes):
    # from (-20, 10) at 10 m to (40, 10) at 40 m: 0.5 m up per metre; at x = -5 (entering the
    # buffered footprint) the leg is at 17.5 m, 25 - 17.5 = 7.5 m too low
    v = only(verify_line("a", line((-20, 10, 10), (40, 10, 40)), volumes))
    assert v.how == "too low" and v.by_how_much == pytest.approx(7.5, abs=0.01)
    assert v.altitude_m == pytest.approx(17.5, abs=0.01)


def test_under_a_building_part_is_ok(volumes):
    # the part spans 30..50 m, with clearance 25..55 m: 15 m and 24.9 m pass under it
    assert verify_line("a", line((80, 10, 15), (140, 10, 15)), volumes) == []
    assert verify_line("a", line((80, 10, 24.9), (140, 10, 24.9)), volumes) == []


def test_just_into_a_building_part_from_below(volumes):
    # 27 m: 2 m above its 25 m bottom (going down is the smallest fix; up would be 55 - 27 = 28 m)
    v = only(verify_line("a", line((80, 10, 27), (140, 10, 27)), volumes))
    assert v.subject == "building way/124" and v.how == "too high"
    assert v.by_how_much == pytest.approx(2.0, abs=1e-9)


def test_two_buildings_on_one_leg(volumes):
    # from (-20, 10) at 24 m to (140, 10) at 26 m, 1/80 m up per metre: entering way/123 at x = -5 it is at
    # 24.1875 m, 0.8125 m under its 25 m top; leaving way/124 at x = 125 it is at 25.8125 m, 0.8125 m above its
    # 25 m bottom
    out = verify_line("a", line((-20, 10, 24), (140, 10, 26)), volumes)
    assert [(v.subject, v.how) for v in out] == [("building way/123", "too low"), ("building way/124", "too high")]
    assert [v.by_how_much for v in out] == pytest.approx([0.8125, 0.8125], abs=0.01)


# --- zones -----------------------------------------------------------------------------------


def test_zone_within_its_vertical_limits(volumes):
    # 60 m through the 50..100 m zone: 10 m too high (down to 50), 40 m too low, 10 + 50 m sideways
    v = only(verify_line("a", line((150, 50, 60), (350, 50, 60)), volumes))
    assert (v.what, v.subject, v.how) == ("zone", "zone 'Z'", "too high")
    assert v.by_how_much == pytest.approx(10.0, abs=1e-9)


def test_zone_below_and_above_its_limits_is_ok(volumes):
    assert verify_line("a", line((150, 50, 30), (350, 50, 30)), volumes) == []  # under 50 m
    assert verify_line("a", line((150, 50, 110), (350, 50, 110)), volumes) == []  # over 100 m
    assert verify_line("a", line((150, 50, 50), (350, 50, 50)), volumes) == []  # touching the lower limit


def test_unlimited_zone_in_plan_view(volumes):
    # ground to unlimited: only sideways helps; 4 m south of the zone, 10 - 4 = 6 m too close
    v = only(verify_line("a", line((380, -4, 80), (520, -4, 80)), volumes))
    assert v.subject == "zone 'ALL'" and v.how == "too close sideways"
    assert v.by_how_much == pytest.approx(6.0, abs=1e-9)
    assert v.y - Y0 == pytest.approx(-4.0)
    # 5 m inside its edge: 10 + 5 = 15 m (the depth is sampled every 0.25 m; here exact on the whole leg)
    v = only(verify_line("a", line((380, 95, 80), (520, 95, 80)), volumes))
    assert v.by_how_much == pytest.approx(15.0, abs=1e-6)


def test_zone_that_does_not_block_is_skipped(volumes):
    assert verify_line("a", line((650, -50, 30), (650, 150, 30)), volumes) == []


# --- zone limits over terrain ----------------------------------------------------------------
# zone 'SEA': [200, 300] x [0, 100], from 60 m AMSL up (no buffer); the ground under the line (ground_amsl, what each
# point's altitude is measured from) is 40 m AMSL at both ends unless said otherwise


@pytest.fixture(scope="module")
def sea_volumes():
    zones = gpd.GeoDataFrame(
        {"name": ["SEA"], "lower_m": [60.0], "upper_m": [np.nan], "lower_ref": ["AMSL"], "upper_ref": ["AGL"]},
        geometry=[box(200, 0, 300, 100)], crs=CRS,
    )  # fmt: skip
    return build_volumes(None, zones, crs=CRS)


def test_amsl_floor_is_compared_with_the_altitude_over_the_ground(sea_volumes):
    # 30 m above ground at 40 m AMSL is 70 m AMSL: 10 m into the zone from 60 m AMSL up ("too high" by 10)
    v = only(verify_line("a", line((150, 50, 30), (350, 50, 30)), sea_volumes, ground_amsl=[40.0, 40.0]))
    assert (v.subject, v.how) == ("zone 'SEA'", "too high") and v.by_how_much == pytest.approx(10.0, abs=1e-9)
    assert "above 60.0 m AMSL" in v.detail and "at 30.0 m above ground" in v.detail
    # 15 m above 40 m ground is 55 m AMSL: below the floor, ok
    assert verify_line("a", line((150, 50, 15), (350, 50, 15)), sea_volumes, ground_amsl=[40.0, 40.0]) == []
    # over flat ground (no ground given) 60 is read as above ground: 30 m is below it, ok (as before terrain)
    assert verify_line("a", line((150, 50, 30), (350, 50, 30)), sea_volumes) == []


def test_amsl_floor_takes_the_higher_ground_of_a_leg(sea_volumes):
    # ground 40 m at one end, 44 m at the other: the floor is taken 60 − 44 = 16 m above the line's ground (the
    # safe side), so 18 m above ground is 2 m too high, 15 m is ok
    ground = [40.0, 44.0]
    v = only(verify_line("a", line((150, 50, 18), (350, 50, 18)), sea_volumes, ground_amsl=ground))
    assert v.by_how_much == pytest.approx(2.0, abs=1e-9)
    assert verify_line("a", line((150, 50, 15), (350, 50, 15)), sea_volumes, ground_amsl=ground) == []


@pytest.mark.realdata
def test_wgs84_limit_is_made_amsl_with_the_undulation(real_data):
    from bvlos.datums import undulation, use_geoid_grids

    use_geoid_grids(real_data / "geoid")
    lon, lat = Transformer.from_crs(CRS, "EPSG:4326", always_xy=True).transform(X0 + 250, Y0 + 50)
    n = float(undulation("egm96", lon, lat))
    assert 17.5 < n < 18.5  # EGM96 in Helsinki
    zones = gpd.GeoDataFrame(
        {"name": ["ELL"], "lower_m": [60.0 + n], "upper_m": [np.nan], "lower_ref": ["WGS84"], "upper_ref": ["AGL"]},
        geometry=[box(200, 0, 300, 100)], crs=CRS,
    )  # fmt: skip
    volumes = build_volumes(None, zones, crs=CRS)
    # as the AMSL floor of 60 m, within the change of N over the zone's 100 m (about 2 mm here); the floor takes
    # the largest N of the zone, so the breach is never understated
    v = only(verify_line("a", line((150, 50, 30), (350, 50, 30)), volumes, ground_amsl=[40.0, 40.0]))
    assert 10.0 <= v.by_how_much < 10.01


def test_ground_amsl_must_fit_the_line(sea_volumes):
    with pytest.raises(ValueError, match="ground_amsl has shape"):
        verify_line("a", line((150, 50, 30), (350, 50, 30)), sea_volumes, ground_amsl=[40.0])


# --- altitude, take-off and landing ----------------------------------------------------------


def test_below_minimum_altitude_in_cruise():
    v = build_volumes(None, None, crs=CRS)
    out = verify_line("a", line((0, 0, 20), (100, 0, 20)), v, min_altitude_m=30.0)
    w = only(out)
    assert (w.what, w.how) == ("altitude", "too low") and w.by_how_much == pytest.approx(10.0)


def test_take_off_and_landing_are_exempt_from_the_altitude_bounds():
    v = build_volumes(None, None, crs=CRS)
    flight = line((0, 0, 0), (0, 0, 40), (100, 0, 40), (100, 0, 0))
    assert verify_line("a", flight, v, takeoff_legs=[0], landing_legs=[-1], min_altitude_m=30.0) == []
    out = verify_line("a", flight, v, min_altitude_m=30.0)  # not named: both vertical legs start/end at 0 m
    assert [(w.leg, w.by_how_much) for w in out] == [(0, 30.0), (2, 30.0)]
    # the worst point is the low end: (0, 0, 0) for the take-off, (100, 0, 0) for the landing
    assert (out[0].x - X0, out[0].altitude_m, out[1].x - X0, out[1].altitude_m) == (0.0, 0.0, 100.0, 0.0)


def test_above_the_ceiling():
    v = build_volumes(None, None, crs=CRS)
    w = only(verify_line("a", line((0, 0, 40), (100, 0, 35)), v, ceiling_m=35.0))
    assert w.how == "too high" and w.by_how_much == pytest.approx(5.0) and w.x == X0


def test_take_off_from_a_roof(volumes):
    # a vertical take-off from the 20 m roof: bare obstacle, ok; with the clearances it is 25 - 20 = 5 m too low
    flight = line((10, 10, 20), (10, 10, 40), (60, 10, 40))
    assert verify_line("a", flight, volumes, takeoff_legs=[0]) == []
    w = only(verify_line("a", flight, volumes, takeoff_legs=[0], clear_terminal_legs=True))
    assert (w.leg, w.how) == (0, "too low") and w.by_how_much == pytest.approx(5.0)


def test_take_off_beside_a_wall(volumes):
    # 3 m east of the east wall (x = 20): inside the 5 m horizontal clearance, 2 m too close with the clearances
    flight = line((23, 10, 0), (23, 10, 40), (60, 10, 40))
    assert verify_line("a", flight, volumes, takeoff_legs=[0]) == []
    w = only(verify_line("a", flight, volumes, takeoff_legs=[0], clear_terminal_legs=True))
    assert w.how == "too close sideways" and w.by_how_much == pytest.approx(2.0, abs=1e-9)


def test_take_off_inside_a_building_is_caught(volumes):
    # inside the footprint 4 m from the west wall, from the ground: 20 m too low, 0 + 4 m sideways
    w = only(verify_line("a", line((4, 10, 0), (4, 10, 40), (60, 50, 40)), volumes, takeoff_legs=[0]))
    assert w.how == "too close sideways" and w.by_how_much == pytest.approx(4.0, abs=1e-9)
    assert "(top 20.0 m)" in w.detail


def test_zones_apply_to_take_off(volumes):
    # a take-off in the middle of zone 'ALL' (50 m from its edges): 10 + 50 = 60 m sideways; the next leg
    # leaves the zone from the same point
    out = verify_line("a", line((450, 50, 0), (450, 50, 40), (450, 200, 40)), volumes, takeoff_legs=[0])
    assert [(w.leg, w.what, w.subject) for w in out] == [(0, "zone", "zone 'ALL'"), (1, "zone", "zone 'ALL'")]
    assert [w.by_how_much for w in out] == pytest.approx([60.0, 60.0], abs=1e-6)


# --- endurance, coverage, messages -----------------------------------------------------------


def test_endurance():
    v = build_volumes(None, None, crs=CRS)
    w = only(verify_line("a", line((0, 0, 40), (100, 0, 40)), v, flight_time_min=31.0, endurance_min=30.0))
    assert (w.what, w.leg, w.unit) == ("endurance", None, "min") and w.by_how_much == pytest.approx(1.0)
    assert str(w) == "mission 'a': flight time 31.0 min exceeds the endurance 30.0 min, 1.0 min over"
    assert verify_line("a", line((0, 0, 40), (100, 0, 40)), v, flight_time_min=30.0, endurance_min=30.0) == []


def test_coverage_hook():
    v = build_volumes(None, None, crs=CRS)
    # covered west of x = 50: the samples at x = 50, 51, ..., 100 (51 of them, 1 m apart) are not
    w = only(verify_line("a", line((0, 0, 40), (100, 0, 40)), v, covered=lambda p: p[:, 0] < X0 + 50))
    assert (w.what, w.how) == ("coverage", "uncovered") and w.by_how_much == pytest.approx(51.0)
    assert w.x == pytest.approx(X0 + 50)
    with pytest.raises(ValueError, match="covered\\(\\) returned shape"):
        verify_line("a", line((0, 0, 40), (100, 0, 40)), v, covered=lambda p: [True])


def test_message_format(volumes):
    v = only(verify_line("a", line((-20, 10, 24), (40, 10, 24)), volumes))
    lon, lat = Transformer.from_crs(CRS, "EPSG:4326", always_xy=True).transform(X0 - 5, Y0 + 10)
    assert v.lon == pytest.approx(lon, abs=1e-6) and v.lat == pytest.approx(lat, abs=1e-6)
    text = str(v)
    assert text == v.text == violation_text(v)
    pattern = (
        r"mission 'a' leg 0: enters building way/123 \(top 20\.0 m \+ 5\.0 m clearance, 5\.0 m sideways\) "
        r"at 24\.0 m above ground, 1\.0 m too low, at (\d+\.\d{5}) E (\d+\.\d{5}) N"
    )
    m = re.fullmatch(pattern, text)
    assert m, text
    assert float(m[1]) == pytest.approx(lon, abs=1e-5) and float(m[2]) == pytest.approx(lat, abs=1e-5)
    zone = only(verify_line("a", line((150, 50, 60), (350, 50, 60)), volumes))
    assert zone.text.startswith("mission 'a' leg 0: enters zone 'Z' (50.0–100.0 m, 10.0 m buffer) at 60.0 m")
    plain = Violation("b", 2, "altitude", "flies low", 3.0, "too low", x=1.0, y=2.0)
    assert str(plain) == "mission 'b' leg 2: flies low, 3.0 m too low, at x 1.0 y 2.0"


def test_labels():
    gdf = gpd.GeoDataFrame(
        {"kind": ["man_made=mast", None, None, None], "osm_type": ["node", None, None, None],
         "osm_id": [5, None, None, None], "name": [None, "Tower", None, None]},
        geometry=[shapely.Point(0, 0)] * 4, index=[0, 1, 2, 7],
    )  # fmt: skip
    assert list(volume_labels(gdf, "obstacle")) == ["man_made=mast node/5", "obstacle 'Tower'", "obstacle #2",
                                                    "obstacle #7"]  # fmt: skip
    lazy = VolumeLabels(gdf, "obstacle")  # each made alone, as the whole table makes it
    assert len(lazy) == 4 and [lazy[i] for i in range(4)] == list(volume_labels(gdf, "obstacle"))
    assert lazy.first(np.array([False, True, True, True]), 2) == ["obstacle 'Tower'", "obstacle #2"]
    gdf["label"] = ["a", "b", "c", "d"]
    assert list(volume_labels(gdf, "obstacle")) == ["a", "b", "c", "d"]


def test_obstacles_in_another_crs_are_reprojected():
    wgs = gpd.GeoDataFrame({"height": [20.0]}, geometry=[box(0, 0, 20, 20)], crs=CRS).to_crs("EPSG:4326")
    v = build_volumes(wgs, None, crs=CRS, horizontal_clearance_m=5.0, clearance_m=5.0)
    w = only(verify_line("a", line((-20, 10, 24), (40, 10, 24)), v))
    assert w.by_how_much == pytest.approx(1.0, abs=1e-6) and w.subject == "obstacle #0"


# --- errors ----------------------------------------------------------------------------------


def test_missing_heights():
    gdf = gpd.GeoDataFrame({"height": [np.nan], "osm_type": ["way"], "osm_id": [9]}, geometry=[box(0, 0, 20, 20)],
                           crs=CRS)  # fmt: skip
    with pytest.raises(InputError, match=r"1 obstacles have no height \(obstacle way/9\)"):
        build_volumes(gdf, None, crs=CRS)
    v = build_volumes(gdf, None, crs=CRS, missing_height_m=15.0)
    assert only(verify_line("a", line((-20, 10, 12), (40, 10, 12)), v)).by_how_much == pytest.approx(3.0)
    with pytest.raises(InputError, match="no 'height' column"):
        build_volumes(gdf.drop(columns="height"), None, crs=CRS)
    with pytest.raises(InputError, match="no CRS"):
        build_volumes(gpd.GeoDataFrame({"height": [1.0]}, geometry=[box(0, 0, 1, 1)]), None, crs=CRS)


def test_misuse():
    with pytest.raises(ValueError, match="projected CRS"):
        build_volumes(None, None, crs="EPSG:4326")
    with pytest.raises(ValueError, match="clearance_m = -1"):
        build_volumes(None, None, crs=CRS, clearance_m=-1)
    v = build_volumes(None, None, crs=CRS)
    with pytest.raises(ValueError, match="expected \\(k, 3\\)"):
        verify_line("a", np.zeros((3, 2)), v)
    with pytest.raises(ValueError, match="NaN"):
        verify_line("a", [[0, 0, 0], [np.nan, 0, 0]], v)
    with pytest.raises(ValueError, match="takeoff_legs has leg 5"):
        verify_line("a", line((0, 0, 0), (0, 0, 40)), v, takeoff_legs=[5])
    with pytest.raises(ValueError, match="Violation.what"):
        Violation("a", 0, "tree", "x", 1.0, "too low")
