"""The obstacles the world has ([flight] world_obstacles): canopies, bridges, contact lines, trees and woodland, each
with its vertical extent, read from small synthetic OSM files; guessed heights and their margin."""

from __future__ import annotations

from dataclasses import replace
from pathlib import Path

import geopandas as gpd
import numpy as np
import pandas as pd
import pytest
import shapely
from pyproj import CRS

from bvlos import InputError, plan_area, read_area
from bvlos.config.flight import Flight, flight_from_dict
from bvlos.grid import Grid
from bvlos.ingest.obstacles import obstacle_blocked, obstacles_from_features, rasterize_bottoms, rasterize_obstacles
from bvlos.io.osm import read_osm
from bvlos.plan.verify import build_volumes, verify_line
from bvlos.workflow.inputs import Inputs
from bvlos.workflow.layers import guessed_share, obstacle_table
from conftest import SMALL_CELL, SMALL_CRS, SMALL_SIDE, SMALL_X0, SMALL_Y0, TO_LONLAT, cell_lonlat

OPERATIONAL = flight_from_dict({"preset": "operational"})


def xy(col: float, row: float) -> tuple[float, float]:
    """Grid-CRS coordinates of a point in cell units of the small area (col, row from the top-left corner)."""
    return SMALL_X0 + col * SMALL_CELL, SMALL_Y0 + SMALL_SIDE - row * SMALL_CELL


def write_osm(path: Path, features: list[tuple[str, list[tuple[float, float]], dict[str, str]]]) -> Path:
    """An OSM XML file: one node (one point) or way (several points, in cell units) per feature, with its tags."""
    out = ['<?xml version="1.0" encoding="UTF-8"?>', '<osm version="0.6" generator="bvlos-tests">']
    nodes, ways, next_id = [], [], 1
    for _, points, tags in features:
        ids = []
        for col, row in points:
            lon, lat = TO_LONLAT.transform(*xy(col, row))
            nodes.append((next_id, lon, lat, tags if len(points) == 1 else {}))
            ids.append(next_id)
            next_id += 1
        if len(points) > 1:
            closed = points[0] == points[-1]
            ways.append((100 + len(ways), [*ids[:-1], ids[0]] if closed else ids, tags))
    tag = '    <tag k="{}" v="{}"/>'.format
    for nid, lon, lat, tags in nodes:
        out += [f'  <node id="{nid}" version="1" lat="{lat:.8f}" lon="{lon:.8f}">', *(tag(*kv) for kv in tags.items())]
        out.append("  </node>")
    for wid, refs, tags in ways:
        out += [f'  <way id="{wid}" version="1">', *(f'    <nd ref="{r}"/>' for r in refs)]
        out += [*(tag(*kv) for kv in tags.items()), "  </way>"]
    path.write_text("\n".join([*out, "</osm>"]) + "\n")
    return path


def square(c0: float, r0: float, c1: float, r1: float) -> list[tuple[float, float]]:
    return [(c0, r0), (c1, r0), (c1, r1), (c0, r1), (c0, r0)]


CANOPY = ("canopy", square(4, 4, 8, 6), {"man_made": "canopy", "min_height": "10", "layer": "1"})
BRIDGE = ("bridge", [(0, 10), (20, 10)], {"highway": "primary", "bridge": "yes", "layer": "1", "height": "40"})
TRAM = ("tram", [(10, 0), (10, 20)], {"railway": "tram", "electrified": "contact_line"})
TREE = ("tree", [(15.5, 15.5)], {"natural": "tree"})
WOOD = ("wood", square(2, 14, 9, 18), {"natural": "wood"})
UNELECTRIFIED = ("rail", [(12, 0), (12, 20)], {"railway": "rail"})
SUBWAY = ("subway", [(14, 0), (14, 20)], {"railway": "subway", "electrified": "contact_line", "tunnel": "yes"})


def read_obstacles(tmp_path: Path, *features) -> gpd.GeoDataFrame:
    raw = read_osm(write_osm(tmp_path / "world.osm", list(features)), buildings=False, telecom=False)
    return obstacles_from_features(raw.obstacles)


def test_each_class_is_read_with_its_extent(tmp_path):
    obs = read_obstacles(tmp_path, CANOPY, BRIDGE, TRAM, TREE, WOOD, UNELECTRIFIED, SUBWAY)
    got = {k: (b, h, r) for k, b, h, r in obs[["kind", "bottom", "height", "rule"]].itertuples(index=False)}
    assert got == {
        "man_made=canopy": (10.0, 13.0, "min_height"),  # min_height + FLOATING_ROOF_M
        "bridge=yes": (38.0, 47.0, "height"),  # the deck at 40 m: 2 m of structure below, 7 m of traffic above
        "railway=tram+electrified=contact_line": (0.0, 7.0, "type_default"),  # the catenary
        "natural=tree": (0.0, 15.0, "type_default"),
        "natural=wood": (0.0, 25.0, "type_default"),
    }  # an unelectrified rail is no obstacle; the subway runs in a tunnel
    by_kind = obs.attrs["by_kind"]
    assert by_kind["railway=subway+electrified=contact_line"] == {"read": 1, "kept": 0, "below ground": 1}
    assert "railway=rail" not in " ".join(by_kind)
    area = obs.set_index("kind").to_crs(SMALL_CRS).area
    assert area["natural=tree"] == pytest.approx(np.pi * 3.0**2, rel=0.02)  # the 3 m crown
    assert area["natural=wood"] == pytest.approx(70 * 40, rel=0.01)
    assert area["railway=tram+electrified=contact_line"] == pytest.approx(200 * 10 + np.pi * 25, rel=0.02)


def test_a_bridge_without_height_stands_on_its_layer(tmp_path):
    tags = {"highway": "primary", "bridge": "yes", "layer": "2"}
    obs = read_obstacles(tmp_path, ("b", [(0, 10), (20, 10)], tags))
    # the deck at 2 × 5 m: from 8 m to 17 m, a guess
    assert obs[["bottom", "height", "rule"]].iloc[0].tolist() == [8.0, 17.0, "type_default"]


def small_grid(ceiling_m: float = 60.0) -> Grid:
    bounds = (SMALL_X0, SMALL_Y0, SMALL_X0 + SMALL_SIDE, SMALL_Y0 + SMALL_SIDE)
    return Grid.from_bounds(bounds, CRS.from_user_input(SMALL_CRS), SMALL_CELL, ceiling_m)


def table_of(obs: gpd.GeoDataFrame, flight: Flight) -> gpd.GeoDataFrame:
    return obstacle_table(Inputs(tower_rows=pd.DataFrame(), obstacles=obs), small_grid(), None, None, flight)


def test_floating_obstacles_block_from_their_bottom(tmp_path):
    grid = small_grid()
    obs = read_obstacles(tmp_path, CANOPY, BRIDGE)
    table = table_of(obs, replace(OPERATIONAL, unknown_height_margin_m=0.0))
    tops, bottoms = rasterize_obstacles(table, grid), rasterize_bottoms(table, grid)
    blocked = obstacle_blocked(tops, grid, bottoms=bottoms)
    # the canopy, 10-13 m: level 1 (5-15 m) only
    assert blocked[:, 5, 6].tolist() == [True, False, False, False, False, False]
    # the bridge deck, 38-47 m: levels 4 (35-45 m) and 5 (45-55 m); level 3 passes under it
    assert blocked[:, 10, 3].tolist() == [False, False, False, True, True, False]
    # with a 5 m vertical clearance level 3 (25-35 m) is blocked too: under the deck only with the clearances
    assert obstacle_blocked(tops, grid, 5.0, bottoms=bottoms)[:, 10, 3].tolist() == [False, False, True, True, True,
                                                                                     False]  # fmt: skip
    # the paper: everything below the tallest top
    assert obstacle_blocked(tops, grid)[:, 10, 3].tolist() == [True, True, True, True, True, False]


def test_a_cell_with_a_floating_and_a_standing_obstacle_blocks_from_the_ground(tmp_path):
    grid = small_grid()
    obs = read_obstacles(tmp_path, BRIDGE, TRAM)  # the tram's catenary under the bridge at cell (10, 10)
    table = table_of(obs, replace(OPERATIONAL, unknown_height_margin_m=0.0))
    assert rasterize_bottoms(table, grid)[10, 10] == 0.0
    assert rasterize_bottoms(table, grid)[10, 3] == 38.0


@pytest.mark.parametrize(
    ("feature", "line", "expected"),
    [
        (CANOPY, [(6, 5, 12.0), (6, 5.2, 12.0)], "man_made=canopy"),  # through the glass roof
        (TRAM, [(8, 8, 5.0), (12, 8, 5.0)], "railway=tram"),  # across the catenary
        (TREE, [(14, 15.5, 10.0), (17, 15.5, 10.0)], "natural=tree"),  # into the crown
        (WOOD, [(1, 16, 20.0), (10, 16, 20.0)], "natural=wood"),  # across the canopy of the wood
        (BRIDGE, [(3, 8, 40.0), (3, 12, 40.0)], "bridge=yes"),  # along the deck
    ],
)
def test_verify_rejects_a_line_through_each_class(tmp_path, feature, line, expected):
    obs = read_obstacles(tmp_path, feature)
    volumes = build_volumes(table_of(obs, OPERATIONAL), None, crs=SMALL_CRS)
    pts = np.array([[*xy(c, r), z] for c, r, z in line])
    assert len(obs) == 1 and expected in str(obs["kind"].iloc[0])
    violations = verify_line("m", pts, volumes)
    assert len(violations) == 1 and violations[0].what == "obstacle"
    # the same line 60 m up passes
    assert verify_line("m", pts + [0, 0, 60.0], volumes) == []


def test_verify_lets_a_line_pass_under_a_high_deck_only_with_the_clearances(tmp_path):
    obs = read_obstacles(tmp_path, BRIDGE)
    table = table_of(obs, OPERATIONAL)
    under = np.array([[*xy(3, 8), 30.0], [*xy(3, 12), 30.0]])  # 8 m below the deck's 38 m
    assert verify_line("m", under, build_volumes(table, None, crs=SMALL_CRS)) == []
    tight = verify_line("m", under, build_volumes(table, None, crs=SMALL_CRS, clearance_m=10.0))
    assert len(tight) == 1 and "too high" in tight[0].how
    # the paper's reading: the deck from the ground
    paper = table_of(obs, replace(Flight(), world_obstacles=False))
    assert paper.empty  # the paper preset places none of the world's kinds


def test_the_margin_applies_to_guessed_heights_only(tmp_path):
    obs = read_obstacles(tmp_path, CANOPY, TREE, ("pole", [(1, 1)], {"man_made": "flagpole", "height": "8"}))
    table = table_of(obs, OPERATIONAL).set_index("kind")
    assert OPERATIONAL.unknown_height_margin_m == 10.0
    assert table.loc["natural=tree", ["height", "height_source"]].tolist() == [25.0, "type_default"]  # 15 + 10
    assert table.loc["man_made=canopy", ["height", "height_source"]].tolist() == [13.0, "min_height"]  # tagged
    assert table.loc["man_made=flagpole", ["height", "height_source"]].tolist() == [8.0, "height"]
    none = table_of(obs, replace(OPERATIONAL, unknown_height_margin_m=0.0)).set_index("kind")
    assert none.loc["natural=tree", "height"] == 15.0
    # the share of guessed heights under a line: the tree (guessed) and the canopy (tagged)
    line = shapely.LineString([xy(6, 5), xy(15.5, 15.5)])
    assert guessed_share(table_of(obs, OPERATIONAL), line, 5.0) == (2, 1)
    assert guessed_share(table_of(obs, OPERATIONAL), shapely.LineString([xy(0, 19), xy(1, 19)]), 0.0) == (0, 0)


def test_paper_obstacles_are_unchanged(tmp_path):
    pole = ("pole", [(1, 1)], {"man_made": "flagpole", "min_height": "20", "height": "5"})
    obs = read_obstacles(tmp_path, CANOPY, TREE, pole)
    paper = table_of(obs, Flight())
    assert paper["kind"].tolist() == ["man_made=flagpole"] and "min_height" not in paper
    assert paper["height"].tolist() == [5.0]  # a paper kind keeps its top from the ground, whatever its min_height
    grid = small_grid()
    tops = np.zeros(grid.shape)
    tops[3, 3] = 22.0
    assert np.array_equal(obstacle_blocked(tops, grid), obstacle_blocked(tops, grid, bottoms=np.zeros(grid.shape)))


# ------------------------------------------------------------------------------ whole areas
def write_area(folder: Path, features, start: tuple[int, int], goal: tuple[int, int], preset: str) -> Path:
    """The small area (200 m, 10 m cells, 60 m ceiling) over a synthetic OSM file, towers along row 3 and row 17."""
    folder.mkdir(parents=True, exist_ok=True)
    house = ("house", square(18.2, 0.2, 19.8, 1.8), {"building": "yes", "height": "5"})  # a building in a corner
    write_osm(folder / "world.osm", [*features, house])
    rows = ["radio,mcc,net,area,cell,unit,lon,lat,range,samples,changeable,created,updated,averageSignal"]
    for i, (c, r) in enumerate([(3, 3), (10, 3), (17, 3), (3, 17), (10, 17), (17, 17), (10, 10)]):
        lon, lat = cell_lonlat(c, r)
        rows.append(f"LTE,244,91,1,{100 + i},0,{lon:.8f},{lat:.8f},1000,5,1,1600000000,1600000000,0")
    (folder / "towers.csv").write_text("\n".join(rows) + "\n")
    s, g = cell_lonlat(*start), cell_lonlat(*goal)
    text = f'''name = "world"
crs = "{SMALL_CRS}"
bounds = [{SMALL_X0}, {SMALL_Y0}, {SMALL_X0 + SMALL_SIDE}, {SMALL_Y0 + SMALL_SIDE}]
cell_size_m = {SMALL_CELL}
ceiling_m = 60
[flight]
preset = "{preset}"
[sources]
towers = ["towers.csv"]
buildings = "world.osm"
[[missions]]
name = "m"
start = [{s[0]:.8f}, {s[1]:.8f}, 40]
goal = [{g[0]:.8f}, {g[1]:.8f}, 40]
'''
    path = folder / "world.toml"
    path.write_text(text)
    return path


def test_a_take_off_under_a_canopy_is_refused(tmp_path):
    area = write_area(tmp_path / "op", [CANOPY], (6, 5), (15, 15), "operational")
    with pytest.raises(InputError, match=r"take-off column is not clear: an obstacle 1[0-9.]+ m tall"):
        plan_area(read_area(area))
    # the paper preset has no canopy: its mission is planned as before
    paper = plan_area(read_area(write_area(tmp_path / "paper", [CANOPY], (6, 5), (15, 15), "paper")))
    assert paper.results[0].status == "ok"


def test_a_route_goes_over_or_around_a_wood(tmp_path):
    # a wood wall across the box (rows 9-11), 25 m + 10 m margin: the route may not cross it below 35 m
    wood = ("wood", square(-1, 9, 21, 11), {"natural": "wood"})
    plan = plan_area(read_area(write_area(tmp_path, [wood], (10, 3), (10, 17), "operational")))
    result = plan.results[0]
    assert result.status == "ok"
    footprint = shapely.box(*xy(-1, 11), *xy(21, 9)).buffer(5.0)
    pts = result.flown.points
    for a, b in zip(pts[:-1], pts[1:], strict=False):
        leg = shapely.LineString([a[:2], b[:2]])
        if leg.intersects(footprint):
            assert min(a[2], b[2]) >= 35.0 - 1e-6
    assert result.guessed_heights == (1, 1) and result.guessed_share == 1.0
