"""Take-off and landing sites an operator accepts: config/tola.py, io/osmsites.py, plan/sites.py and the mission
check (docs/model.md §10.11, docs/area-file.md ``[flight.tola_rules]``)."""

from __future__ import annotations

import re
from dataclasses import replace

import numpy as np
import pytest
import shapely

import bvlos
from bvlos.config.area import Mission
from bvlos.config.flight import flight_from_dict
from bvlos.config.tola import DEFAULT_TOLA_RULES, active_rules, rule_keys, tola_rules_from_dict
from bvlos.io.area import read_area
from bvlos.io.osmsites import read_osm_site_features
from bvlos.plan.sites import SUGGESTION_MARGIN_M, SiteFeatures, acceptable_cells
from conftest import SMALL_X0, SMALL_Y0, SMALL_Y1, TO_LONLAT, write_small_area

# ---------------------------------------------------------------------------------------------- the rules


def test_defaults_cover_every_kind_of_site_rule():
    keys = {s.partition("=")[0] for s in DEFAULT_TOLA_RULES}
    assert {"railway", "public_transport", "highway", "natural", "waterway", "building", "man_made"} <= keys
    assert "min_height" in keys
    rules = {r.selector: r for r in tola_rules_from_dict()}
    rail = next(r for s, r in rules.items() if s.startswith("railway=rail"))
    assert rail.distance_m == 15 and rail.matches({"railway": "tram"}.get) and not rail.matches({"railway": "x"}.get)
    assert rules["waterway=*"].matches({"waterway": "canal"}.get)
    assert not rules["building=*"].matches({"building": "no"}.get)
    assert not rules["min_height=*"].matches({"min_height": "0"}.get)


def test_area_table_overrides_adds_and_disables():
    rules = {r.selector: r.distance_m for r in tola_rules_from_dict({"railway=*": 20, "waterway=*": 0})}
    assert rules["railway=*"] == 20.0 and rules["waterway=*"] == 0.0
    assert "waterway=*" not in {r.selector for r in active_rules(tuple(tola_rules_from_dict({"waterway=*": 0})))}
    assert "waterway" not in rule_keys(tola_rules_from_dict({"waterway=*": 0}))
    flight = flight_from_dict({"preset": "operational", "tola_rules": {"natural=water": 8}})
    assert {r.selector: r.distance_m for r in flight.tola_rules}["natural=water"] == 8.0


@pytest.mark.parametrize(
    ("table", "message"),
    [
        ({"railway": 15}, r"tola_rules key 'railway' is not an OSM tag selector"),
        ({"railway=": 15}, r"tola_rules key 'railway=' is not an OSM tag selector"),
        ({"railway=rail|": 15}, r"tola_rules key 'railway=rail\|' is not an OSM tag selector"),
        ({"natural=water": -1}, r"tola_rules key 'natural=water' = -1 must be a number of metres ≥ 0"),
        ({"natural=water": "5"}, r"tola_rules key 'natural=water' = '5' must be a number of metres ≥ 0"),
        ({"natural=water": True}, r"tola_rules key 'natural=water' = True must be a number"),
    ],
)
def test_bad_rules_are_named_by_key(tmp_path, table, message):
    with pytest.raises(bvlos.InputError, match=message):
        tola_rules_from_dict(table)
    # and from the area file, under its key, with the other problems of [flight]
    body = ", ".join(f'"{k}" = {v!r}'.replace("'", '"').replace("True", "true") for k, v in table.items())
    flight = f'[flight]\npreset = "operational"\nmin_altitude_m = -1\ntola_rules = {{ {body} }}'
    area = write_small_area(tmp_path, [("m", (3, 3, 20.0), (13, 3, 20.0))], flight)
    with pytest.raises(bvlos.InputError, match=r"key 'flight': min_altitude_m = -1\.0 must be a number ≥ 0; .*"
                       + message) as err:  # fmt: skip
        read_area(area)
    assert "\n" not in str(err.value)


# ------------------------------------------------------------------------------- synthetic OSM features
# Hand geometry in the small area's CRS (UTM 35N, metres; the box is 385000..385200 x 6672000..6672200):
#   a railway=rail along y = 6672100 (x 385000..385200), and the same track in a tunnel along y = 6672040;
#   a highway=residential along x = 385038 (y 6672000..6672200), 3 m east of the centre of cell (3, 3);
#   a natural=water square 385150..385190 x 6672150..6672190;
#   a man_made=canopy, min_height=4, square 385005..385025 x 6672150..6672170;
#   a building=yes, 10 m, square 385100..385110 x 6672015..6672025.
RAIL_Y, TUNNEL_Y, ROAD_X = 6672100.0, 6672040.0, 385038.0
WATER = (385150.0, 6672150.0, 385190.0, 6672190.0)
CANOPY = (385005.0, 6672150.0, 385025.0, 6672170.0)
BUILDING = (385100.0, 6672015.0, 385110.0, 6672025.0)  # a 10 m building away from the missions


def _osm_xml(path):
    nodes: list[tuple[float, float]] = []

    def node(x, y):
        nodes.append((x, y))
        return len(nodes)

    def square(b):
        ids = [node(b[0], b[1]), node(b[2], b[1]), node(b[2], b[3]), node(b[0], b[3])]
        return [*ids, ids[0]]

    ways = [
        (1, [node(SMALL_X0, RAIL_Y), node(SMALL_X0 + 200, RAIL_Y)], {"railway": "rail", "electrified": "contact_line"}),
        (2, [node(SMALL_X0, TUNNEL_Y), node(SMALL_X0 + 200, TUNNEL_Y)], {"railway": "rail", "tunnel": "yes"}),
        (3, [node(ROAD_X, SMALL_Y0), node(ROAD_X, SMALL_Y1)], {"highway": "residential"}),
        (4, square(WATER), {"natural": "water"}),
        (5, square(CANOPY), {"man_made": "canopy", "min_height": "4"}),
        (6, square(BUILDING), {"building": "yes", "height": "10"}),
    ]
    lines = ['<?xml version="1.0" encoding="UTF-8"?>', '<osm version="0.6" generator="test">']
    for i, (x, y) in enumerate(nodes, start=1):
        lon, lat = TO_LONLAT.transform(x, y)
        lines.append(f'  <node id="{i}" version="1" lat="{lat:.9f}" lon="{lon:.9f}"/>')
    for wid, refs, tags in ways:
        lines.append(f'  <way id="{wid}" version="1">')
        lines += [f'    <nd ref="{r}"/>' for r in refs]
        lines += [f'    <tag k="{k}" v="{v}"/>' for k, v in tags.items()]
        lines.append("  </way>")
    lines.append("</osm>")
    path.write_text("\n".join(lines) + "\n")
    return path


@pytest.fixture
def small_grid():
    from pyproj import CRS

    return bvlos.Grid.from_bounds([SMALL_X0, SMALL_Y0, SMALL_X0 + 200, SMALL_Y1], CRS.from_epsg(32635), 10.0, 40.0)


def _sites(tmp_path, grid, table=None):
    rules = tola_rules_from_dict(table)
    osm = _osm_xml(tmp_path / "sites.osm")
    window = (SMALL_X0, SMALL_Y0, SMALL_X0 + 200, SMALL_Y1)
    lon, lat = TO_LONLAT.transform([window[0], window[2]], [window[1], window[3]])
    frame = read_osm_site_features(osm, [(lon[0], lat[0], lon[1], lat[1])], rule_keys(rules))
    return SiteFeatures.from_frame(frame, grid, rules, (window,))


def _broken(sites, x, y, **kw):
    return {b.rule.selector.partition("=")[0]: round(b.distance_m, 2) for b in sites.breaches(np.array([[x, y]]), **kw)}


def test_each_rule_fires_at_its_distance(tmp_path, small_grid):
    sites = _sites(tmp_path, small_grid)
    # the track: 15 m (14.9 m refused, 15.1 m accepted); the tunnel 40 m south is never counted
    assert _broken(sites, 385100, RAIL_Y + 14.9) == {"railway": 14.9}
    assert _broken(sites, 385100, RAIL_Y + 15.1) == {}
    assert _broken(sites, 385100, TUNNEL_Y + 0.5) == {}  # 59.5 m from the open track, on top of the tunnel
    # the road: 5 m either side
    assert _broken(sites, ROAD_X + 4.9, 6672070) == {"highway": 4.9}
    assert _broken(sites, ROAD_X - 5.1, 6672070) == {}
    # water: 0 inside, 5 m outside its shore
    assert _broken(sites, 385170, 6672170) == {"natural": 0.0}
    assert _broken(sites, WATER[0] - 4.0, 6672170) == {"natural": 4.0}
    assert _broken(sites, WATER[0] - 5.5, 6672170) == {}
    # the canopy: under it both the footprint (1 m) and the floating obstacle (5 m) rules; 3 m out only the latter
    inside = sites.breaches(np.array([[385020.0, 6672160.0]]))
    assert [(b.feature, b.distance_m) for b in inside] == [("man_made=canopy way 5", 0.0), ("min_height=4 way 5", 0.0)]
    assert "man_made=canopy way 5 at 0.0 m (rule 'man_made=canopy': 1 m)" in str(inside[0])
    assert _broken(sites, CANOPY[2] + 3.0, 6672160) == {"min_height": 3.0}
    assert _broken(sites, CANOPY[2] + 6.0, 6672160) == {}
    # nearest first, one entry per rule
    near_both = sites.breaches(np.array([[ROAD_X + 2.0, RAIL_Y + 10.0]]))
    assert [b.rule.key for b in near_both] == ["highway", "railway"]
    # two points (the mission's point and its cell's centre): the nearer counts
    assert _broken(sites, 385100, RAIL_Y + 30) == {}
    two = sites.breaches(np.array([[385100, RAIL_Y + 30], [385100, RAIL_Y + 12]]))
    assert two[0].distance_m == pytest.approx(12, abs=0.01)


def test_zero_disables_a_rule_and_roofs_skip_footprints(tmp_path, small_grid):
    sites = _sites(tmp_path, small_grid, {"railway=rail|light_rail|subway|narrow_gauge|tram|monorail|funicular"
                                          "|preserved": 0, "man_made=canopy": 0})  # fmt: skip
    assert _broken(sites, 385100, RAIL_Y) == {}
    assert _broken(sites, 385020, 6672160) == {"min_height": 0.0}
    # a larger distance of an added rule
    sites = _sites(tmp_path, small_grid, {"railway=*": 30})
    assert _broken(sites, 385100, RAIL_Y + 20) == {"railway": 20.0}
    # on a roof 10 m up the canopy (from 4 m) lies below the site: it bears on it no more; on a 2 m roof it does
    assert _broken(sites, 385020, 6672160, on_roof=True, surface_m=10.0) == {}
    assert _broken(sites, 385020, 6672160, on_roof=True, surface_m=2.0) == {"man_made": 0.0, "min_height": 0.0}


def test_acceptable_cells_pass_every_rule_with_the_margin(tmp_path, small_grid):
    sites = _sites(tmp_path, small_grid)
    ok = acceptable_cells(sites, small_grid)
    assert ok.any() and not ok.all()
    rows, cols = np.nonzero(ok)
    x, y = small_grid.centre_of(cols, rows)
    # only cells whose centres lie 15 m + the margin inside the window (the box): features beyond it were not read
    reach = 15 + SUGGESTION_MARGIN_M
    assert x.min() >= SMALL_X0 + reach and x.max() <= SMALL_X0 + 200 - reach
    assert y.min() >= SMALL_Y0 + reach and y.max() <= SMALL_Y1 - reach
    rail = shapely.LineString([(SMALL_X0, RAIL_Y), (SMALL_X0 + 200, RAIL_Y)])
    assert shapely.distance(shapely.points(np.column_stack([x, y])), rail).min() >= 15 + SUGGESTION_MARGIN_M
    assert all(not sites.breaches(np.array([[a, b]])) for a, b in zip(x, y, strict=True))
    # every refused cell inside breaks a rule at d + margin
    rows, cols = np.nonzero(~ok)
    x, y = small_grid.centre_of(cols, rows)
    inside = (x >= SMALL_X0 + reach) & (x <= SMALL_X0 + 200 - reach) & (y >= SMALL_Y0 + reach) & (y <= SMALL_Y1 - reach)
    x, y = x[inside], y[inside]
    assert x.size > 50
    wide = _sites(tmp_path, small_grid, {s: d + SUGGESTION_MARGIN_M for s, d in DEFAULT_TOLA_RULES.items()})
    assert all(wide.breaches(np.array([[a, b]])) for a, b in zip(x, y, strict=True))


def test_mission_check_refuses_the_site_and_suggests_an_acceptable_point(tmp_path):
    # start at cell (3, 3): its centre (385035, 6672165) is 3 m from the road, 10 m from the canopy
    area = write_small_area(tmp_path, [("m", (3, 3, 20.0), (13, 3, 20.0))],
                            '[flight]\npreset = "operational"\nmin_altitude_m = 20')  # fmt: skip
    _osm_xml(tmp_path / "sites.osm")
    area.write_text(area.read_text().replace('buildings = "buildings.geojson"', 'buildings = "sites.osm"'))
    with pytest.raises(bvlos.InputError) as err:
        bvlos.plan_area(area)
    text = str(err.value)
    assert "\n" not in text
    assert re.search(r"mission 'm' start \[[^]]+\]: the take-off site breaks 1 take-off and landing rule\(s\) "
                     r"\(\[flight.tola_rules\]\): highway=residential way 3 at 3\.0 m \(rule 'highway=[^']+': 5 m\); "
                     r"the nearest clear point that passes the site rules is \[", text), text  # fmt: skip
    assert "mission 'm' goal" not in text  # the goal (13, 3) is 65 m from the track, 15 m from the water
    lon, lat = map(float, re.search(r"is \[([-\d.]+), ([-\d.]+)\]", text).groups())
    # the suggestion passes: the area plans from it
    start = f"start = [{lon:.6f}, {lat:.6f}, 20.0]"
    area.write_text(re.sub(r"start = \[[^]]+\]", start, area.read_text()))
    (result,) = bvlos.plan_area(area).results
    assert result.status == "ok", result.reason


# ----------------------------------------------------------------------------------------------- real data


@pytest.mark.realdata
@pytest.mark.slow
@pytest.mark.filterwarnings("ignore::UserWarning")
def test_helsinki_central_canopy_takeoff_is_refused(tmp_path, real_data):
    from bvlos.workflow.inputs import read_inputs
    from bvlos.workflow.layers import build_layers
    from bvlos.workflow.missions import check_missions, read_site_features

    h = real_data / "helsinki"
    path = tmp_path / "area.toml"
    path.write_text(f"""
name = "canopy"
bbox = [24.9375, 60.1690, 24.9450, 60.1735]
cell_size_m = 10
ceiling_m = 120
[flight]
preset = "operational"
[sources]
buildings = "{h / "helsinki_centre_large.osm.pbf"}"
towers = ["{h / "opencellid_helsinki_centre.csv"}"]
[[missions]]
name = "railway-station-to-market-square"
start = [24.941129, 60.171343, 60]
goal = [24.9440, 60.1700, 60]
""")
    area = read_area(path)
    layers = build_layers(area, read_inputs(area))
    with pytest.raises(bvlos.InputError) as err:
        check_missions(area, layers)
    text = str(err.value)
    start = text.split("mission 'railway-station-to-market-square' start")[1].split("; mission")[0]
    assert "man_made=canopy way 28908670 at 0.0 m" in start
    assert "min_height=10 way 28908670 at 0.0 m" in start
    assert "_on_roof" not in start  # the obstacle over the platform is the canopy and the wires, not a roof
    assert re.search(r"railway=platform way \d+ at 0\.3 m", start)
    rail = re.search(r"railway=rail way \d+ at ([\d.]+) m", start)  # 8.0 m from the point; its cell's centre nearer
    assert rail and float(rail.group(1)) <= 8.0
    order = [float(d) for d in re.findall(r" at ([\d.]+) m \(rule", start)]
    assert order == sorted(order)
    lon, lat = map(float, re.search(r"the nearest clear point that passes the site rules is \[([-\d.]+), "
                                    r"([-\d.]+)\]", start).groups())  # fmt: skip
    moved = replace(area, missions=(Mission("moved", (lon, lat, 60.0), area.missions[0].goal),))
    sites = read_site_features(moved)
    assert sites is not None
    x, y = moved.grid.from_lonlat(lon, lat)
    assert sites.breaches(np.array([[float(x), float(y)]])) == []
    # the suggestion keeps the canopy and the tracks at their distances
    canopy = next(rf for rf in sites.by_rule if rf.rule.selector == "man_made=canopy")
    assert shapely.distance(shapely.Point(float(x), float(y)), canopy.geoms).min() >= 1.0
