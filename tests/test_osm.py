"""OSM ingestion: XML/bz2/PBF extracts with pyosmium, Overpass with osmnx, building and obstacle heights.

The fixture map is built in code in UTM 35N metres from (X0, Y0) in central Helsinki and written
as OSM XML (lon/lat with 7 decimals, about 1 cm). On the test grid (20 × 6 cells of 10 m, rows
counted from the north: row 0 is y ∈ [50, 60), row 5 is y ∈ [0, 10)) it holds:

- relation 1, a multipolygon ``building=yes`` ``height=21 m``: outer ring [1, 49]², inner ring
  (a courtyard) [11, 39]²: cells of columns 0-4, rows 1-5 but the centre cell (col 2, row 3),
  which lies wholly in the courtyard;
- way 20, an outline ``building=yes height=10`` over [61, 79] × [11, 29] (cols 6-7, rows 3-4)
  and way 21, a ``building:part`` ``height=30`` over [71, 74] × [21, 24] (col 7, row 3): taller
  than its outline;
- way 22, ``building=house`` whose way references a node the extract lacks (cut at the edge);
- way 32, ``building=chimney`` ``man_made=chimney`` ``height=70`` at [165, 169] × [5, 9] (col 16, row 5);
- node 300, ``building=entrance``: a door, no footprint;
- obstacles: mast node 400 (``height=45 m``, also a communication tower) at (120, 15); power
  tower node 401 (untagged: 40 m) at (140, 15); an underground ``man_made=tower`` node 402
  (``layer=-1``); a power line way 30 (untagged: 20 m) from (100, 34.5) to (190, 34.5); an
  untagged chimney way 31 (40 m) over [150, 156] × [5, 11];
- telecom: node 500 ``telecom=antenna`` (LTE + GSM, operator Elisa) at (30, 55) and way 33
  ``telecom=bts`` over [180, 184] × [50, 54], besides the mast.
"""

from __future__ import annotations

import bz2
import gzip
import hashlib
import json
import math
import os
from pathlib import Path

import geopandas as gpd
import numpy as np
import pandas as pd
import pytest
from pyproj import CRS, Transformer
from shapely.geometry import LineString, Point, box

from bvlos.config.area import is_osm_file
from bvlos.errors import InputError, PartialFeatureWarning
from bvlos.grid import Grid
from bvlos.ingest.heights import (
    DEFAULT_HEIGHT,
    building_heights,
    obstacle_heights,
    obstacle_kinds,
    parse_height,
    parse_levels,
)
from bvlos.ingest.obstacles import obstacles_from_features, rasterize_obstacles
from bvlos.ingest.towers import towers_from_cells
from bvlos.io.osm import BUILDING_COLUMNS, read_osm_buildings
from bvlos.io.overpass import DOWNLOADS_MANIFEST, clear_downloads
from bvlos.osmtags import OBSTACLE_HEIGHTS
from readers import read_osm_ingested as read_osm
from readers import read_osm_obstacles, read_osm_telecom

UTM35 = CRS.from_epsg(32635)
X0, Y0 = 385000.0, 6671000.0
TO_LONLAT = Transformer.from_crs(UTM35, "EPSG:4326", always_xy=True)
FROM_LONLAT = Transformer.from_crs("EPSG:4326", UTM35, always_xy=True)


def lonlat(x: float, y: float) -> tuple[float, float]:
    lon, lat = TO_LONLAT.transform(X0 + x, Y0 + y)
    return round(float(lon), 7), round(float(lat), 7)


def small_grid() -> Grid:
    """The 20 × 6 grid of 10 m cells over the fixture map."""
    return Grid.from_bounds((X0, Y0, X0 + 200, Y0 + 60), UTM35, 10.0, 80.0)


# ------------------------------------------------------------------------------ the fixture map
class Map:
    """Nodes, ways and relations of a small OSM map, written as OSM XML or an Overpass response."""

    def __init__(self) -> None:
        self.nodes: dict[int, tuple[float, float, dict[str, str]]] = {}
        self.ways: list[tuple[int, list[int], dict[str, str]]] = []
        self.relations: list[tuple[int, list[tuple[int, str]], dict[str, str]]] = []
        self._next = 1000

    def node(self, x: float, y: float, tags: dict[str, str] | None = None, nid: int | None = None) -> int:
        if nid is None:
            self._next += 1
            nid = self._next
        self.nodes[nid] = (*lonlat(x, y), tags or {})
        return nid

    def ring(self, wid: int, x0: float, y0: float, x1: float, y1: float, tags: dict[str, str] | None = None) -> int:
        ids = [self.node(x0, y0), self.node(x1, y0), self.node(x1, y1), self.node(x0, y1)]
        self.ways.append((wid, [*ids, ids[0]], tags or {}))
        return wid

    def xml(self) -> str:
        out = ['<?xml version="1.0" encoding="UTF-8"?>', '<osm version="0.6" generator="bvlos-tests">']

        def tag_lines(tags: dict[str, str]) -> list[str]:
            return [f'    <tag k="{k}" v="{v.replace(chr(34), "&quot;")}"/>' for k, v in tags.items()]

        for nid, (lon, lat, tags) in sorted(self.nodes.items()):
            out.append(f'  <node id="{nid}" version="1" lat="{lat:.7f}" lon="{lon:.7f}">')
            out += [*tag_lines(tags), "  </node>"]
        for wid, refs, tags in sorted(self.ways):
            out.append(f'  <way id="{wid}" version="1">')
            out += [f'    <nd ref="{r}"/>' for r in refs]
            out += [*tag_lines(tags), "  </way>"]
        for rid, members, tags in sorted(self.relations):
            out.append(f'  <relation id="{rid}" version="1">')
            out += [f'    <member type="way" ref="{ref}" role="{role}"/>' for ref, role in members]
            out += [*tag_lines(tags), "  </relation>"]
        out.append("</osm>")
        return "\n".join(out) + "\n"

    def overpass_json(self) -> dict[str, object]:
        """The elements as the Overpass API returns them (``[out:json]``); missing nodes are absent."""
        elements: list[dict[str, object]] = []
        for nid, (lon, lat, tags) in sorted(self.nodes.items()):
            elements.append({"type": "node", "id": nid, "lat": lat, "lon": lon, **({"tags": tags} if tags else {})})
        for wid, refs, tags in sorted(self.ways):
            elements.append({"type": "way", "id": wid, "nodes": refs, **({"tags": tags} if tags else {})})
        for rid, members, tags in self.relations:
            mem = [{"type": "way", "ref": ref, "role": role} for ref, role in members]
            elements.append({"type": "relation", "id": rid, "members": mem, "tags": tags})
        return {"version": 0.6, "generator": "bvlos-tests", "osm3s": {}, "elements": elements}


def fixture_map() -> Map:
    m = Map()
    # relation 1: multipolygon building with a courtyard
    m.ring(10, 1, 1, 49, 49)
    m.ring(11, 11, 11, 39, 39)
    m.relations.append(
        (1, [(10, "outer"), (11, "inner")], {"type": "multipolygon", "building": "yes", "height": "21 m"})
    )
    # outline and a taller part
    m.ring(20, 61, 11, 79, 29, {"building": "yes", "height": "10"})
    m.ring(21, 71, 21, 74, 24, {"building:part": "yes", "height": "30"})
    # a building cut at the extract's edge: node 9999 is not in the file
    a, b, c, d = m.node(85, 41), m.node(95, 41), m.node(95, 49), m.node(85, 49)
    m.ways.append((22, [a, b, 9999, c, d, a], {"building": "house"}))
    # a chimney mapped as a building
    m.ring(32, 165, 5, 169, 9, {"building": "chimney", "man_made": "chimney", "height": "70"})
    m.node(25, 5, {"building": "entrance"}, nid=300)
    # obstacles
    m.node(120, 15, {"man_made": "mast", "tower:type": "communication", "height": "45 m"}, nid=400)
    m.node(140, 15, {"power": "tower"}, nid=401)
    m.node(105, 5, {"man_made": "tower", "layer": "-1"}, nid=402)
    p, q = m.node(100, 34.5), m.node(190, 34.5)
    m.ways.append((30, [p, q], {"power": "line"}))
    m.ring(31, 150, 5, 156, 11, {"man_made": "chimney"})
    # telecom sites
    m.node(
        30,
        55,
        {
            "telecom": "antenna",
            "communication:mobile_phone": "yes",
            "communication:lte": "yes",
            "communication:gsm": "yes",
            "operator": "Elisa",
        },
        nid=500,
    )
    m.ring(33, 180, 50, 184, 54, {"telecom": "bts"})
    return m


def write(folder: Path, name: str, text: str) -> Path:
    path = folder / name
    if name.endswith(".bz2"):
        path.write_bytes(bz2.compress(text.encode()))
    elif name.endswith(".gz"):
        path.write_bytes(gzip.compress(text.encode()))
    else:
        path.write_text(text)
    return path


@pytest.fixture
def osm_xml(tmp_path: Path) -> Path:
    return write(tmp_path, "map.osm", fixture_map().xml())


# ------------------------------------------------------------------------------ buildings
def test_is_osm_file() -> None:
    for name in ("a.osm.pbf", "A.OSM", "a.osm.bz2", "a.osm.gz", "a.pbf"):
        assert is_osm_file(Path(name))
    for name in ("a.geojson", "a.gpkg", "a.csv", "overpass"):
        assert not is_osm_file(Path(name))


def test_read_osm_buildings_from_xml(osm_xml: Path) -> None:
    b = read_osm_buildings(osm_xml, partial_ways=False)
    assert list(b.columns) == [*BUILDING_COLUMNS, "geometry"]
    assert b.crs.to_epsg() == 4326
    got = {(t, i) for t, i in zip(b["osm_type"], b["osm_id"], strict=True)}
    # the cut way 22 and the entrance node 300 are left out
    assert got == {("relation", 1), ("way", 20), ("way", 21), ("way", 32)}
    assert set(b.geom_type) == {"MultiPolygon"}
    assert b.attrs["tagged"] == {"building relations": 1, "building ways": 3, "part ways": 1, "building nodes": 1}
    assert b.attrs["dropped"] == {"incomplete building ways": 1, "building=entrance nodes (not buildings)": 1}
    # the courtyard is a hole: 48² - 28² = 1520 m² of roof (±1 cm rounding of the corners)
    rel = b[b["osm_type"] == "relation"].to_crs(UTM35).geometry.iloc[0]
    assert len(rel.geoms) == 1 and len(rel.geoms[0].interiors) == 1
    assert rel.area == pytest.approx(48**2 - 28**2, abs=2.0)
    assert not rel.contains(Point(X0 + 25, Y0 + 25))
    heights, rule = building_heights(b)
    by_id = dict(zip(b["osm_id"], heights, strict=True))
    assert by_id == {1: 21.0, 20: 10.0, 21: 30.0, 32: 70.0}
    assert rule.tolist() == ["height"] * 4


def test_read_osm_buildings_partial_ways(osm_xml: Path) -> None:
    with pytest.warns(PartialFeatureWarning, match=r"1 building way\(s\) cut by the extract's edge"):
        b = read_osm_buildings(osm_xml)  # the default: keep what the extract has
    cut = b[b["osm_id"] == 22]
    assert cut["footprint"].tolist() == ["partial_way"]
    assert len(cut) == 1 and "dropped" in b.attrs and "incomplete building ways" not in b.attrs["dropped"]
    # the four nodes the extract has make the 10 m x 8 m square
    assert cut.to_crs(UTM35).area.iloc[0] == pytest.approx(80.0, abs=0.5)
    assert b.attrs["repaired"] == 1


@pytest.mark.parametrize("name", ["map.osm.bz2", "map.osm.gz"])
def test_compressed_xml_reads_the_same(tmp_path: Path, osm_xml: Path, name: str) -> None:
    packed = write(tmp_path, name, fixture_map().xml())
    a, b = read_osm(osm_xml), read_osm(packed)
    pd.testing.assert_frame_equal(
        pd.DataFrame(a.buildings.drop(columns="geometry")), b.buildings.drop(columns="geometry")
    )
    assert a.buildings.geometry.geom_equals_exact(b.buildings.geometry, 1e-9).all()
    pd.testing.assert_frame_equal(a.telecom, b.telecom)
    pd.testing.assert_frame_equal(
        pd.DataFrame(a.obstacles.drop(columns="geometry")), b.obstacles.drop(columns="geometry")
    )


def test_bbox_keeps_what_intersects(osm_xml: Path) -> None:
    # a bbox over the east half (x > 100 m) keeps the chimney building only
    west, south = lonlat(100, -5)
    east, north = lonlat(210, 65)
    b = read_osm_buildings(osm_xml, bbox=(west, south, east, north))
    assert b["osm_id"].tolist() == [32]


def test_rasterized_buildings_and_obstacles(osm_xml: Path) -> None:
    grid = small_grid()
    features = read_osm(osm_xml)
    heights, _ = building_heights(features.buildings)
    layer = pd.concat(
        [features.buildings.assign(height=heights)[["height", "geometry"]], features.obstacles[["height", "geometry"]]],
        ignore_index=True,
    )
    h = rasterize_obstacles(gpd.GeoDataFrame(layer, geometry="geometry", crs=4326), grid)
    assert h.shape == (6, 20)
    # the relation: 21 m over cols 0-4, rows 1-5, but the courtyard cell (2, 3)
    expected = np.zeros((6, 5))
    expected[1:6, 0:5] = 21.0
    expected[3, 2] = 0.0
    np.testing.assert_array_equal(h[:, 0:5], expected)
    # outline 10 m, the part 30 m in (7, 3) although the outline says 10
    assert h[3, 6] == h[4, 6] == h[4, 7] == 10.0
    assert h[3, 7] == 30.0
    assert h[5, 16] == 70.0  # the chimney building
    assert h[4, 12] == 45.0  # the mast
    assert h[4, 14] == 40.0  # the power tower's default
    assert h[5, 15] == h[4, 15] == 40.0  # the untagged chimney: [150, 156] x [5, 11]
    assert h[2, 12] == h[2, 18] == 20.0  # the power line's default, 5 m either side of y = 34.5
    assert h[5, 10] == 0.0  # the underground tower is no obstacle
    assert h[0, 3] == 0.0  # a rooftop antenna is not an obstacle


def test_read_osm_obstacles(osm_xml: Path) -> None:
    obs = read_osm_obstacles(osm_xml)
    assert list(obs.columns) == ["osm_type", "osm_id", "kind", "height", "bottom", "rule", "name", "geometry"]
    assert obs.crs.to_epsg() == 4326
    table = {
        (t, i): (k, h, r)
        for t, i, k, h, r in obs[["osm_type", "osm_id", "kind", "height", "rule"]].itertuples(index=False)
    }
    assert table == {
        ("node", 400): ("man_made=mast", 45.0, "height"),
        ("node", 401): ("power=tower", 40.0, "type_default"),
        ("way", 30): ("power=line", 20.0, "type_default"),
        ("way", 31): ("man_made=chimney", 40.0, "type_default"),
    }
    # the chimney building (way 32) is in the buildings table; the underground tower is dropped
    assert obs.attrs["dropped"]["tagged as a building"] == 1
    assert obs.attrs["dropped"]["below ground"] == 1
    metric = obs.to_crs(UTM35).set_index("osm_id").geometry
    # a node: a disc of 2 m (a 32-gon: 16·r²·sin(π/16) = 12.49 m²)
    assert metric[400].area == pytest.approx(16 * 4 * math.sin(math.pi / 16), rel=1e-3)
    # a line 90 m long, 5 m each side with round ends: 90·10 + the 32-gon of radius 5 (16·25·sin(π/16))
    assert metric[30].area == pytest.approx(900 + 16 * 25 * math.sin(math.pi / 16), rel=1e-3)
    assert metric[31].area == pytest.approx(36.0, abs=0.2)
    # a wider buffer
    wide = read_osm_obstacles(osm_xml, line_buffer_m=10.0).to_crs(UTM35).set_index("osm_id").geometry
    assert wide[30].area == pytest.approx(90 * 20 + 16 * 100 * math.sin(math.pi / 16), rel=1e-3)


def test_read_osm_telecom(osm_xml: Path) -> None:
    tel = read_osm_telecom(osm_xml)
    assert tel["source_id"].tolist() == ["osm-node-400", "osm-node-500", "osm-way-33"]
    assert tel["radio"].tolist() == [None, "GSM,LTE", None]
    assert tel["operator"].tolist() == [None, "Elisa", None]
    assert tel["height"].iloc[0] == 45.0 and tel["mcc"].isna().all() and tel["net"].isna().all()
    x, y = FROM_LONLAT.transform(tel["lon"].to_numpy(), tel["lat"].to_numpy())
    np.testing.assert_allclose(x - X0, [120, 30, 182], atol=0.05)  # the bts way at its centre
    np.testing.assert_allclose(y - Y0, [15, 55, 52], atol=0.05)
    towers = towers_from_cells(tel, small_grid(), reach=0)
    assert towers.table["source_ids"].tolist() == [["osm-node-500"], ["osm-way-33"], ["osm-node-400"]]
    assert towers.table["radio"].tolist() == ["GSM,LTE", "unknown", "unknown"]
    assert towers.table["operators"].tolist() == [["Elisa"], [], []]


def test_bad_osm_file(tmp_path: Path) -> None:
    bad = write(tmp_path, "bad.osm", "<osm><node id='1'")
    with pytest.raises(InputError, match=r"bad\.osm: cannot read the OSM file"):
        read_osm_buildings(bad)
    with pytest.raises(InputError, match="cannot read the OSM file"):
        read_osm_buildings(tmp_path / "missing.osm.pbf")


# ------------------------------------------------------------------------------ heights
@pytest.mark.parametrize(
    ("text", "metres"),
    [
        ("12.13 m", 12.13),
        ("12,5", 12.5),
        ("12.5m", 12.5),
        ("39 ft", 39 * 0.3048),
        ("3'", 3 * 0.3048),
        ("39'6\"", 39.5 * 0.3048),
        ("10 m;12 m", 12.0),  # a list: its largest value
        ("12;8", 12.0),
        (" 7 metres ", 7.0),
        ("1000", 1000.0),
    ],
)
def test_parse_height_units(text: str, metres: float) -> None:
    assert parse_height(text) == pytest.approx(metres, abs=1e-9)


@pytest.mark.parametrize("text", ["1001", "ca 20", "20-25", "12 m;abc", "~", "12 km"])
def test_parse_height_unreadable(text: str) -> None:
    assert math.isnan(parse_height(text))


@pytest.mark.parametrize(
    ("text", "levels"),
    [("3", 3.0), ("2,5", 2.5), ("2;3", 3.0), ("0", 0.0), (4, 4.0), ("-1", math.nan), ("x", math.nan)],
)
def test_parse_levels(text: object, levels: float) -> None:
    got = parse_levels(text)
    assert (math.isnan(got) and math.isnan(levels)) or got == levels


def test_building_heights_simple_3d_rules() -> None:
    nan = np.nan
    rows = [
        # (tags, expected height, rule)
        ({"height": "48.5 m", "roof:height": "12.32"}, 48.5, "height"),  # height includes the roof
        ({"building:levels": "5", "roof:height": "2.5"}, 17.5, "levels"),  # 5 × 3 + 2.5
        ({"building:levels": "3", "roof:levels": "1", "roof:height": "2"}, 11.0, "levels"),  # roof:height wins
        ({"building:levels": "7", "building:min_level": "6"}, 21.0, "levels"),  # levels count from the ground
        ({"building:levels": "2", "building:min_level": "7"}, 27.0, "levels"),  # read as 2 above level 7
        ({"min_height": "18", "roof:height": "5"}, 23.0, "min_height"),  # a spire on a tower
        ({"building:min_level": "3"}, 12.0, "min_height"),  # (3 + 1) × 3
        ({"min_height": "18", "height": "5"}, 23.0, "height"),  # height not above the floor: its own height
        ({"height": "41", "min_height": "37"}, 41.0, "height"),
        ({"building": "chimney"}, 40.0, "type_default"),
        ({"building": "yes", "building:levels": "abc"}, DEFAULT_HEIGHT, "default"),
    ]
    columns = sorted({k for tags, _, _ in rows for k in tags})
    frame = pd.DataFrame([{k: tags.get(k, nan) for k in columns} for tags, _, _ in rows])
    heights, rule = building_heights(frame)
    np.testing.assert_allclose(heights, [h for _, h, _ in rows])
    assert rule.tolist() == [r for _, _, r in rows]


def test_obstacle_heights_and_kinds() -> None:
    tags = pd.DataFrame(
        {
            "man_made": ["mast", "mast", None, None, "surveillance"],
            "power": [None, None, "line", "tower", None],
            "height": ["45 m", "abc", None, "60", None],
        }
    )
    kind = obstacle_kinds(tags)
    assert kind.tolist() == ["man_made=mast", "man_made=mast", "power=line", "power=tower", None]
    heights, rule = obstacle_heights(tags, kind)
    np.testing.assert_array_equal(heights[:4], [45.0, 30.0, 20.0, 60.0])
    assert math.isnan(heights[4])
    assert rule.tolist()[:4] == ["height", "type_default", "type_default", "height"]


def test_obstacles_from_features_footprints() -> None:
    # built in metres (UTM 35N), as a caller with its own data would give them
    n = None
    gdf = gpd.GeoDataFrame(
        {
            "osm_type": ["node", "node", "node", "way", "way", "node", "way", "node", "node", "node"],
            "osm_id": [1, 2, 3, 4, 5, 6, 7, 8, 9, 10],
            "man_made": ["flagpole", n, n, n, "chimney", "tower", "tower", "surveillance", "tower", "tower"],
            "power": [n, n, n, "minor_line", n, n, n, n, n, n],
            "generator:source": [n, "wind", n, n, n, n, n, n, n, n],
            "natural": [n, n, "tree", n, n, n, n, n, n, n],
            "diameter": ["3 m", n, n, n, n, n, n, n, n, n],
            "rotor:diameter": [n, "100", n, n, n, n, n, n, n, n],
            "location": [n, n, n, n, n, "underground", n, n, n, n],
            "building": [n, n, n, n, n, n, "yes", n, n, "yes"],
            "height": [n, n, n, n, n, n, n, n, "25", n],
        },
        geometry=[
            Point(X0, Y0),
            Point(X0 + 500, Y0),
            Point(X0 + 900, Y0),
            LineString([(X0, Y0 + 100), (X0 + 40, Y0 + 100)]),
            box(X0 + 100, Y0 + 100, X0 + 104, Y0 + 104),
            Point(X0 + 200, Y0),
            box(X0 + 300, Y0, X0 + 304, Y0 + 4),  # a tower building: in the buildings table
            Point(X0 + 400, Y0),
            Point(X0 + 600, Y0),
            Point(X0 + 700, Y0),  # a tower building mapped as a node: no footprint there, so kept
        ],
        crs=UTM35,
    )
    kinds = {**OBSTACLE_HEIGHTS, "natural=tree": 15.0}
    obs = obstacles_from_features(gdf, kinds=kinds, line_buffer_m=3.0, node_buffer_m=1.0)
    assert obs.crs.to_epsg() == 4326
    assert obs["osm_id"].tolist() == [1, 2, 3, 4, 5, 9, 10]
    assert obs["height"].tolist() == [10.0, 150.0, 15.0, 10.0, 40.0, 25.0, 30.0]
    assert obs["rule"].tolist() == ["type_default"] * 5 + ["height", "type_default"]
    assert obs.attrs["dropped"] == {
        "not an obstacle kind": 1,
        "tagged as a building": 1,
        "below ground": 1,
        "no geometry": 0,
        "no height": 0,
    }
    area = obs.to_crs(UTM35).area.to_numpy()
    disc = 16 * math.sin(math.pi / 16)  # area of the 32-gon of radius 1
    # the tree is its crown: TREE_CROWN_RADIUS_M = 3 m, not node_buffer_m
    np.testing.assert_allclose(area[[0, 1, 2, 5, 6]], [disc * 1.5**2, disc * 50**2, disc * 9, disc, disc], rtol=1e-3)
    assert area[3] == pytest.approx(40 * 6 + disc * 9, rel=1e-3)
    assert area[4] == pytest.approx(16.0, rel=1e-3)
    # with the paper's kinds alone the tree is not read; by default (the paper's and the world's kinds) it is
    assert 3 not in obstacles_from_features(gdf, kinds=OBSTACLE_HEIGHTS)["osm_id"].tolist()
    assert 3 in obstacles_from_features(gdf)["osm_id"].tolist()


def test_obstacles_from_features_bad_buffer() -> None:
    gdf = gpd.GeoDataFrame({"man_made": ["mast"]}, geometry=[Point(X0, Y0)], crs=UTM35)
    with pytest.raises(InputError, match=r"line_buffer_m = -1\.0: the obstacle buffer must be a positive"):
        obstacles_from_features(gdf, line_buffer_m=-1.0)
    empty = obstacles_from_features(gdf.iloc[:0])
    assert empty.empty and "height" in empty and empty.crs.to_epsg() == 4326


# ------------------------------------------------------------------------------ Overpass (osmnx)
def fake_overpass(monkeypatch: pytest.MonkeyPatch, response: dict[str, object] | None) -> list[str]:
    """Route osmnx's HTTP POST to a recorded response (None: fail as if there were no network)."""
    ox = pytest.importorskip("osmnx")
    import requests

    calls: list[str] = []

    class Response:
        status_code, reason, ok = 200, "OK", True
        url = "https://overpass-api.de/api/interpreter"

        def __init__(self) -> None:
            self.content = self.text = json.dumps(response)

        def json(self) -> object:
            return response

    def post(url: str, data: object = None, **kwargs: object) -> Response:
        calls.append(url)
        if response is None:
            raise requests.ConnectionError("no network in this test")
        return Response()

    monkeypatch.setattr(ox._overpass.requests, "post", post)
    monkeypatch.setattr(ox._overpass, "_get_overpass_pause", lambda *a, **k: 0)
    monkeypatch.setattr(ox._http, "_config_dns", lambda url: None)
    return calls


def fixture_bbox() -> tuple[float, float, float, float]:
    west, south = lonlat(-20, -20)
    east, north = lonlat(220, 80)
    return west, south, east, north


def test_overpass_matches_the_xml_reader(tmp_path: Path, osm_xml: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    from readers import read_overpass_ingested as read_overpass

    cache = tmp_path / "cache"
    calls = fake_overpass(monkeypatch, fixture_map().overpass_json())
    got = read_overpass(fixture_bbox(), cache)
    assert len(calls) == 1
    # osmnx saved the response as <sha1 of the request URL>.json in the cache folder
    files = list(cache.glob("*.json"))
    assert len(files) == 1 and len(files[0].stem) == 40
    # and bvlos recorded it as its download (bvlos cache clear --downloads removes that file only)
    digest = hashlib.sha256(files[0].read_bytes()).hexdigest()
    assert (cache / DOWNLOADS_MANIFEST).read_text().split() == [files[0].name, digest]
    want = read_osm(osm_xml, partial_ways=False)  # Overpass has no cut way 22

    b, w = got.buildings, want.buildings
    assert list(b.columns) == list(w.columns) == [*BUILDING_COLUMNS, "geometry"]
    b = b.sort_values(["osm_type", "osm_id"]).reset_index(drop=True)
    w = w.sort_values(["osm_type", "osm_id"]).reset_index(drop=True)
    pd.testing.assert_frame_equal(pd.DataFrame(b.drop(columns="geometry")), pd.DataFrame(w.drop(columns="geometry")))
    assert set(b.geom_type) == {"MultiPolygon"}
    np.testing.assert_allclose(b.to_crs(UTM35).area, w.to_crs(UTM35).area, rtol=1e-9)
    assert len(b.geometry.iloc[0].geoms[0].interiors) == 1  # relation 1 keeps its courtyard
    np.testing.assert_array_equal(building_heights(b)[0], building_heights(w)[0])

    key = ["osm_type", "osm_id"]
    o = got.obstacles.sort_values(key).reset_index(drop=True)
    ow = want.obstacles.sort_values(key).reset_index(drop=True)
    pd.testing.assert_frame_equal(pd.DataFrame(o.drop(columns="geometry")), pd.DataFrame(ow.drop(columns="geometry")))
    np.testing.assert_allclose(o.to_crs(UTM35).area, ow.to_crs(UTM35).area, rtol=1e-6)

    t = got.telecom.sort_values("source_id").reset_index(drop=True)
    tw = want.telecom.sort_values("source_id").reset_index(drop=True)
    pd.testing.assert_frame_equal(t, tw, atol=1e-9)

    # a second run is served from the cache: the network is not touched
    offline = fake_overpass(monkeypatch, None)
    again = read_overpass(fixture_bbox(), cache)
    assert offline == []
    pd.testing.assert_frame_equal(pd.DataFrame(again.buildings), pd.DataFrame(got.buildings))
    assert len((cache / DOWNLOADS_MANIFEST).read_text().splitlines()) == 1  # a response served again is not new
    assert clear_downloads(cache) == 1 and not list(cache.iterdir())


def test_overpass_single_tables_and_errors(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    from bvlos.io.overpass import read_overpass_buildings
    from readers import read_overpass_ingested

    def read_overpass_obstacles(bbox, cache):
        return read_overpass_ingested(bbox, cache).obstacles

    def read_overpass_telecom(bbox, cache):
        return read_overpass_ingested(bbox, cache).telecom

    fake_overpass(monkeypatch, fixture_map().overpass_json())
    cache = tmp_path / "cache"
    assert sorted(read_overpass_buildings(fixture_bbox(), cache)["osm_id"]) == [1, 20, 21, 32]
    assert sorted(read_overpass_obstacles(fixture_bbox(), cache)["osm_id"]) == [30, 31, 400, 401]
    assert len(read_overpass_telecom(fixture_bbox(), cache)) == 3
    assert len(list(cache.glob("*.json"))) == 1  # one download serves the three tables

    # nothing there: empty tables, not an error
    fake_overpass(monkeypatch, {"version": 0.6, "elements": []})
    empty = read_overpass_buildings((24.0, 60.0, 24.001, 60.001), tmp_path / "other")
    assert empty.empty and list(empty.columns) == [*BUILDING_COLUMNS, "geometry"]

    fake_overpass(monkeypatch, None)
    with pytest.raises(InputError, match=r"cannot download OSM data for bbox .* from Overpass .*no network"):
        read_overpass_buildings((24.1, 60.1, 24.2, 60.2), tmp_path / "cache")
    with pytest.raises(InputError, match=r"bbox \[24\.2, 60\.1, 24\.1, 60\.2\] must be \[west, south, east, north\]"):
        read_overpass_buildings((24.2, 60.1, 24.1, 60.2), tmp_path / "cache")


@pytest.mark.network
@pytest.mark.skipif(not os.environ.get("BVLOS_NETWORK_TESTS"), reason="needs the internet: set BVLOS_NETWORK_TESTS=1")
def test_overpass_real_download(tmp_path: Path) -> None:
    pytest.importorskip("osmnx")
    from readers import read_overpass_ingested as read_overpass

    bbox = (24.9370, 60.1660, 24.9400, 60.1685)  # around Hotelli Torni, Helsinki
    got = read_overpass(bbox, tmp_path / "cache")
    heights, _ = building_heights(got.buildings)
    torni = heights[(got.buildings["name"] == "Hotelli Torni").to_numpy()]
    assert torni.size and torni.max() >= 60.0
    assert len(list((tmp_path / "cache").glob("*.json"))) == 1


# ------------------------------------------------------------------------------ real extracts
@pytest.mark.realdata
def test_real_helsinki_large_extract(real_data: Path) -> None:
    features = read_osm(real_data / "helsinki" / "helsinki_centre_large.osm.pbf", partial_ways=False)
    b = features.buildings
    tagged = b.attrs["tagged"]
    # the 1,588 buildings of ../shared/data/README.md count every OSM object tagged building=*: 1,368 ways,
    # 130 relations and 90 nodes (87 of them building=entrance door nodes, which are not buildings)
    assert tagged["building ways"] + tagged["building relations"] + tagged["building nodes"] == 1588
    assert (tagged["building ways"], tagged["building relations"], tagged["building nodes"]) == (1368, 130, 90)
    # plus 263 ways and 23 relations that are building parts only
    assert (tagged["part ways"], tagged["part relations"]) == (263, 23)
    # areas: 1,631 ways less 109 that the extract cut at its edge, 153 relations less 6 not assembled
    assert b.attrs["dropped"] == {
        "incomplete building ways": 109,
        "building nodes": 3,
        "building=entrance nodes (not buildings)": 87,
        "building relations not assembled": 6,
    }
    assert len(b) == 1631 - 109 + 153 - 6 == 1669
    assert int(b["building"].notna().sum()) == 1412  # building outlines; the rest are parts
    heights, rule = building_heights(b)
    assert rule.value_counts().to_dict() == {
        "default": 830,
        "levels": 622,
        "type_default": 164,
        "height": 46,
        "min_height": 7,
    }
    by_name = dict(zip(b["name"], heights, strict=False))
    assert by_name["Hotelli Torni"] == 70.0
    assert by_name["Stockmann"] == 39.0
    assert heights.min() >= 3.0 and heights.max() == 74.0  # the cathedral's domes (parts)

    # 8 telecom nodes (5 telecom=antenna, 3 telecom=bts)
    tel = features.telecom
    assert len(tel) == 8 and tel["source_id"].str.startswith("osm-node-").all()

    obs = features.obstacles
    counts = obs["kind"].value_counts().to_dict()
    assert {k: n for k, n in counts.items() if k in OBSTACLE_HEIGHTS} == {
        "man_made=utility_pole": 212,
        "man_made=flagpole": 153,
        "man_made=mast": 1,
        "man_made=chimney": 1,
        "power=minor_line": 1,
    }
    # the world's kinds (read, placed under [flight] world_obstacles): the subway is in tunnels
    assert {k: n for k, n in counts.items() if k not in OBSTACLE_HEIGHTS} == {
        "natural=tree": 1165,
        "railway=tram+electrified=contact_line": 292,
        "railway=rail+electrified=contact_line": 190,
        "bridge=yes": 45,
        "man_made=canopy": 26,
        "natural=wood": 12,
        "natural=tree_row": 9,
        "man_made=bridge": 6,
        "amenity=shelter": 1,
        "min_height=*": 1,
    }
    by_kind = obs.attrs["by_kind"]
    assert by_kind["man_made=tower"] == {"read": 3, "kept": 0, "tagged as a building": 2, "below ground": 1}
    assert by_kind["man_made=canopy"] == {"read": 29, "kept": 26, "tagged as a building": 3}
    # two towers and a chimney with building tags, and 13 canopies, shelters and parts of the world's kinds
    assert obs.attrs["dropped"]["tagged as a building"] == 3 + 13
    assert obs.attrs["dropped"]["below ground"] == 1
    canopy = obs[obs["osm_id"] == 28908670].iloc[0]  # Helsinki Central's platform canopy
    assert (canopy["kind"], canopy["bottom"], canopy["height"], canopy["rule"]) == (
        "man_made=canopy", 10.0, 13.0, "min_height"
    )  # fmt: skip

    # the default keeps what the extract has: the 109 cut ways (86 keep 3 or more nodes and are closed on
    # them, 23 keep 1 or 2 and are grown into 10 m wide footprints), 5 of the 6 multipolygons from the
    # members present (the sixth has none of its ways in the extract) and the 3 real building nodes
    # (yes, kiosk, roof) as 10 m squares
    with pytest.warns(PartialFeatureWarning, match=r"109 building way\(s\) cut .* and 5 multipolygon\(s\)"):
        repaired = read_osm_buildings(real_data / "helsinki" / "helsinki_centre_large.osm.pbf")
    assert len(repaired) == 1669 + 109 + 5 + 3
    assert repaired["footprint"].value_counts().to_dict() == {
        "area": 1669, "partial_way": 109, "partial_relation": 5, "node": 3
    }  # fmt: skip
    assert repaired.attrs["dropped"] == {
        "building=entrance nodes (not buildings)": 87, "building relations not assembled": 1
    }  # fmt: skip


@pytest.mark.realdata
def test_real_helsinki_small_extract_counts(real_data: Path) -> None:
    b = read_osm_buildings(real_data / "helsinki" / "helsinki_centre_small.osm.pbf")
    t = b.attrs["tagged"]
    # ../shared/data/README.md's 536 = 433 ways + 67 relations + 36 nodes tagged building
    assert t["building ways"] + t["building relations"] + t["building nodes"] == 536
