"""No-fly zone files (io/zones.py) and the rules and layer that use them (ingest/nofly.py).

Test grid: UTM 35N (EPSG:32635) near Helsinki, 200 m × 200 m from (385000, 6672000), ℓ = 10 m,
ceiling 120 m → 20 × 20 cells, 12 levels. The cube of level z spans [(z-½)·10, (z+½)·10):
level 1 [5, 15), level 3 [25, 35), level 4 [35, 45), level 5 [45, 55), level 12 [115, 125).
Zones are written in WGS 84 from grid coordinates, as the documents would give them.
"""

from __future__ import annotations

import json
import math
import warnings
from pathlib import Path
from typing import Any

import geopandas as gpd
import numpy as np
import pytest
import shapely
from pyproj import CRS, Transformer
from shapely.geometry import Point, box

from bvlos.config.rules import DEFAULT_OSM_BUFFERS, ZONE_COLUMNS, ZoneRules, resolve_osm_buffers
from bvlos.errors import DataWarning, InputError
from bvlos.geometry import buffer_m, circle_polygon
from bvlos.grid import Grid
from bvlos.ingest.nofly import apply_zone_rules, nofly_counts, nofly_summary, rasterize_nofly
from readers import read_zones_ruled

UTM35 = CRS.from_epsg(32635)
X0, Y0, SIDE, CELL = 385000.0, 6672000.0, 200.0, 10.0
Y1 = Y0 + SIDE
TO_LONLAT = Transformer.from_crs(UTM35, "EPSG:4326", always_xy=True)
ALL = [True] * 12


@pytest.fixture
def grid() -> Grid:
    return Grid.from_bounds((X0, Y0, X0 + SIDE, Y1), UTM35, CELL, 120.0)


def lonlat(x: float, y: float) -> list[float]:
    lon, lat = TO_LONLAT.transform(x, y)
    return [float(lon), float(lat)]


def ring(col0: float, row0: float, col1: float, row1: float) -> list[list[float]]:
    """Closed WGS 84 ring of the ground rectangle from cell corner (col0, row0) to (col1, row1); row 0 is north."""
    xs, ys = (X0 + col0 * CELL, X0 + col1 * CELL), (Y1 - row0 * CELL, Y1 - row1 * CELL)
    corners = [(xs[0], ys[0]), (xs[1], ys[0]), (xs[1], ys[1]), (xs[0], ys[1]), (xs[0], ys[0])]
    return [lonlat(x, y) for x, y in corners]


def centre(col: float, row: float) -> tuple[float, float]:
    """UTM (x, y) of the centre of cell (col, row)."""
    return X0 + (col + 0.5) * CELL, Y1 - (row + 0.5) * CELL


# ------------------------------------------------------------------------------ documents
def ed269_volume(projection: dict[str, Any], lower: Any, upper: Any, uom: str = "M", ref: str = "AGL") -> dict:
    return {
        "uomDimensions": uom,
        "lowerLimit": lower,
        "lowerVerticalReference": ref,
        "upperLimit": upper,
        "upperVerticalReference": ref,
        "horizontalProjection": projection,
    }


def ed269_zone(ident: str, restriction: str, volumes: list[dict], name: str | None = None) -> dict:
    return {
        "identifier": ident,
        "country": "FIN",
        "name": name or ident,
        "type": "COMMON",
        "restriction": restriction,
        "reason": ["OTHER"],
        "applicability": [{"permanent": "YES"}],
        "zoneAuthority": [{"name": "Traficom", "purpose": "AUTHORIZATION"}],
        "geometry": volumes,
    }


def ed269_doc(*zones: dict) -> dict:
    return {"title": "test", "description": "written by tests/test_zones.py", "features": list(zones)}


def ed318_feature(ident: str, kind: str, geometry: dict) -> dict:
    return {
        "type": "Feature",
        "id": ident,
        "properties": {
            "identifier": ident,
            "country": "FIN",
            "name": [{"text": f"zone {ident}", "lang": "en-GB"}],
            "type": kind,
            "variant": "COMMON",
            "zoneAuthority": [{"purpose": "AUTHORIZATION"}],
        },
        "geometry": geometry,
    }


def layer(lower: float, upper: float, uom: str = "m", ref: str = "AGL") -> dict:
    return {"upper": upper, "upperReference": ref, "lower": lower, "lowerReference": ref, "uom": uom}


def ed318_doc(*features: dict) -> dict:
    return {"type": "FeatureCollection", "metadata": {"validFrom": "2024-01-01T00:00:00Z"}, "features": list(features)}


def write(tmp_path: Path, name: str, doc: Any) -> Path:
    path = tmp_path / name
    path.write_text(doc if isinstance(doc, str) else json.dumps(doc))
    return path


def plain_doc(*features: tuple[dict[str, Any], list[list[float]]]) -> dict:
    return {
        "type": "FeatureCollection",
        "features": [
            {"type": "Feature", "properties": props, "geometry": {"type": "Polygon", "coordinates": [r]}}
            for props, r in features
        ],
    }


# ------------------------------------------------------------------------------ ED-269
def test_ed269_polygon_in_feet_blocks_levels_1_to_3(tmp_path: Path, grid: Grid) -> None:
    # 0-100 ft AGL = [0, 30.48] m: level 3's cube [25, 35) overlaps it, level 4's [35, 45) does not
    poly = {"type": "Polygon", "coordinates": [ring(2.2, 2.2, 5.8, 5.8)]}
    path = write(
        tmp_path, "zones.json", ed269_doc(ed269_zone("EFX1", "PROHIBITED", [ed269_volume(poly, 0, 100, "FT")]))
    )
    zones = read_zones_ruled(path)
    assert list(zones.columns) == [*ZONE_COLUMNS, "geometry"]
    assert zones.crs.to_epsg() == 4326
    row = zones.iloc[0]
    assert (row["name"], row["source"], row["kind"], row["format"]) == ("EFX1", "zones.json", "PROHIBITED", "ED-269")
    assert row["blocks"] and row["lower_m"] == 0.0 and row["upper_m"] == pytest.approx(30.48)
    blocked = rasterize_nofly(zones, grid)
    expected = [True, True, True] + [False] * 9
    for col, r in [(2, 2), (3, 4), (5, 5)]:
        assert blocked[:, r, col].tolist() == expected
    assert blocked[:3].sum(axis=(1, 2)).tolist() == [16, 16, 16]  # cells (2..5, 2..5)
    assert not blocked[:, 6, 6].any() and not blocked[:, 1, 3].any()


def test_ed269_circle(tmp_path: Path, grid: Grid) -> None:
    # radius 40 m around the centre of cell (10, 10), no vertical limits: every level
    cx, cy = centre(10, 10)
    circle = {"type": "Circle", "center": lonlat(cx, cy), "radius": 40}
    zone = ed269_zone("EFX2", "REQ_AUTHORISATION", [ed269_volume(circle, None, None)])
    zones = read_zones_ruled(write(tmp_path, "circle.json", ed269_doc(zone)))
    blocked = rasterize_nofly(zones, grid)
    cols, rows = np.meshgrid(np.arange(20), np.arange(20))
    dist = np.hypot(X0 + (cols + 0.5) * CELL - cx, Y1 - (rows + 0.5) * CELL - cy)
    footprint = blocked[0]
    assert footprint[10, 10] and footprint[dist <= 40].all()  # every cell whose centre is in the circle
    assert not footprint[dist > 40 + CELL].any()  # nothing beyond radius + ℓ
    assert (blocked == footprint[None]).all()  # the same at every level
    # the polygon is a circumscribed 64-gon: it contains the circle but hardly more
    utm = zones.to_crs(UTM35).geometry.iloc[0]
    assert utm.contains(Point(cx, cy).buffer(39.9, quad_segs=64))
    assert math.pi * 40**2 < utm.area < math.pi * 40.1**2


def test_ed269_conditional_does_not_block(tmp_path: Path, grid: Grid) -> None:
    poly = {"type": "Polygon", "coordinates": [ring(0, 0, 20, 20)]}
    doc = ed269_doc(ed269_zone("EFX3", "CONDITIONAL", [ed269_volume(poly, 0, 120)]))
    zones = read_zones_ruled(write(tmp_path, "cond.json", doc))
    assert not zones["blocks"].any()
    assert not rasterize_nofly(zones, grid).any()


def test_ed269_several_volumes_and_bare_list(tmp_path: Path, grid: Grid) -> None:
    # an "inverted wedding cake": [0, 20] m over cells (0..9, 0..19), [60, 120] m over cells (10..19, 0..19)
    west = {"type": "Polygon", "coordinates": [ring(0.2, 0.2, 9.8, 19.8)]}
    east = {"type": "Polygon", "coordinates": [ring(10.2, 0.2, 19.8, 19.8)]}
    zone = ed269_zone("EFX4", "PROHIBITED", [ed269_volume(west, 0, 20), ed269_volume(east, 60, 120)])
    zones = read_zones_ruled(write(tmp_path, "list.json", [zone]))  # a bare list of zone versions
    assert len(zones) == 2 and zones["identifier"].tolist() == ["EFX4", "EFX4"]
    blocked = rasterize_nofly(zones, grid)
    # [0, 20]: levels 1 [5, 15) and 2 [15, 25); [60, 120]: levels 6 [55, 65) .. 12 [115, 125)
    assert blocked[:, 5, 3].tolist() == [True, True] + [False] * 10
    assert blocked[:, 5, 15].tolist() == [False] * 5 + [True] * 7


def test_ed269_amsl_is_taken_as_agl_with_a_warning(tmp_path: Path, grid: Grid) -> None:
    poly = {"type": "Polygon", "coordinates": [ring(0, 0, 5, 5)]}
    doc = ed269_doc(ed269_zone("EFX5", "PROHIBITED", [ed269_volume(poly, 30, 60, ref="AMSL")]))
    zones = read_zones_ruled(write(tmp_path, "amsl.json", doc))  # the reader keeps the reference, silently
    assert (zones["lower_m"].iloc[0], zones["upper_m"].iloc[0]) == (30.0, 60.0)
    assert (zones["lower_ref"].iloc[0], zones["upper_ref"].iloc[0]) == ("AMSL", "AMSL")
    # over flat ground (no terrain) rasterize_nofly takes them as AGL, and says so
    with pytest.warns(DataWarning, match=r"1 zone volume\(s\) \(amsl.json\) have AMSL/WGS84 limits.*taken as heights"):
        blocked = rasterize_nofly(zones, grid)
    assert blocked[:, 2, 2].tolist() == [False, False, True, True, True, True] + [False] * 6


def test_ed269_invalid_geometry_is_repaired_and_counted(tmp_path: Path, grid: Grid) -> None:
    # a bow tie over cells (0..9, 0..9): NW -> SE -> NE -> SW crosses itself at the centre;
    # make_valid keeps both triangles, west (NW, SW, centre) and east (NE, SE, centre)
    a, b, c, d = ring(0, 0, 10, 10)[:4]
    bowtie = {"type": "Polygon", "coordinates": [[a, c, b, d, a]]}
    doc = ed269_doc(ed269_zone("EFX6", "PROHIBITED", [ed269_volume(bowtie, None, None)]))
    with pytest.warns(DataWarning, match="1 invalid zone geometr"):
        zones = read_zones_ruled(write(tmp_path, "bowtie.json", doc))
    assert zones.geometry.is_valid.all()
    blocked = rasterize_nofly(zones, grid)
    assert blocked[0, 5, 1] and blocked[0, 5, 8]  # inside the west and east triangles
    assert not blocked[0, 0, 5] and not blocked[0, 9, 5]  # north and south of the crossing


def test_ed269_not_conforming_to_the_schema_is_read_with_a_warning(tmp_path: Path) -> None:
    poly = {"type": "Polygon", "coordinates": [ring(0, 0, 5, 5)]}
    zone = ed269_zone("EFX7", "PROHIBITED", [ed269_volume(poly, 0, 50.5)])
    del zone["zoneAuthority"]
    with pytest.warns(DataWarning, match="do not conform to the ED-269 schema.*zoneAuthority.*read leniently"):
        zones = read_zones_ruled(write(tmp_path, "loose.json", ed269_doc(zone)))
    assert zones["upper_m"].iloc[0] == 50.5  # not truncated to an int as the uas-standards model would


def test_ed269_empty_document(tmp_path: Path) -> None:
    zones = read_zones_ruled(write(tmp_path, "empty.json", ed269_doc()))
    assert len(zones) == 0 and list(zones.columns) == [*ZONE_COLUMNS, "geometry"]


# ------------------------------------------------------------------------------ ED-318
def test_ed318_polygon_circle_and_conditional(tmp_path: Path, grid: Grid) -> None:
    cx, cy = centre(14, 14)
    doc = ed318_doc(
        ed318_feature(
            "EFY1",
            "PROHIBITED",
            {"type": "Polygon", "coordinates": [ring(2.2, 2.2, 5.8, 5.8)], "layer": layer(0, 100, "ft")},
        ),
        ed318_feature(
            "EFY2",
            "REQ_AUTHORIZATION",  # the ED-318 spelling
            {
                "type": "Point",
                "coordinates": lonlat(cx, cy),
                "extent": {"subType": "Circle", "radius": 25.0},
                "layer": layer(0, 1000),
            },
        ),
        ed318_feature(
            "EFY3", "CONDITIONAL", {"type": "Polygon", "coordinates": [ring(0, 0, 20, 20)], "layer": layer(0, 120)}
        ),
    )
    zones = read_zones_ruled(write(tmp_path, "ed318.geojson", doc))
    assert zones["format"].tolist() == ["ED-318"] * 3
    assert zones["name"].tolist() == ["zone EFY1", "zone EFY2", "zone EFY3"]
    assert zones["blocks"].tolist() == [True, True, False]
    assert zones["upper_m"].tolist() == pytest.approx([30.48, 1000.0, 120.0])
    blocked = rasterize_nofly(zones, grid)
    assert blocked[:, 3, 3].tolist() == [True, True, True] + [False] * 9  # 100 ft, as in ED-269
    assert blocked[:, 14, 14].tolist() == ALL  # the circle's centre, every level up to 1000 m
    assert not blocked[:, 14, 18].any()  # 40 m east of the centre: beyond radius + ℓ
    assert not blocked[:, 10, 10].any()  # only under the CONDITIONAL zone


def test_ed318_geometry_collection_gives_one_row_per_volume(tmp_path: Path, grid: Grid) -> None:
    geometry = {
        "type": "GeometryCollection",
        "geometries": [
            {"type": "Polygon", "coordinates": [ring(0.2, 0.2, 4.8, 4.8)], "layer": layer(0, 30)},
            {"type": "Polygon", "coordinates": [ring(0.2, 0.2, 9.8, 9.8)], "layer": layer(30, 120)},
        ],
    }
    zones = read_zones_ruled(write(tmp_path, "cake.geojson", ed318_doc(ed318_feature("EFY4", "PROHIBITED", geometry))))
    assert len(zones) == 2 and zones["lower_m"].tolist() == [0.0, 30.0]
    blocked = rasterize_nofly(zones, grid)
    assert blocked[:, 2, 2].tolist() == ALL  # both volumes
    # outer ring only: [30, 120] -> level 3 [25, 35) .. 12
    assert blocked[:, 7, 7].tolist() == [False, False] + [True] * 10


def test_ed318_not_conforming_warns(tmp_path: Path) -> None:
    feature = ed318_feature("EFY5", "PROHIBITED", {"type": "Polygon", "coordinates": [ring(0, 0, 5, 5)]})
    feature["geometry"]["layer"] = layer(0, 100, "M")  # uas-standards wants lower-case "m"
    doc = {"type": "FeatureCollection", "features": [feature]}  # and a 'metadata' member
    with pytest.warns(DataWarning, match="2 part.*ED-318 schema.*metadata"):
        zones = read_zones_ruled(write(tmp_path, "loose318.geojson", doc))
    assert zones["upper_m"].iloc[0] == 100.0


# ------------------------------------------------------------------------------ plain files and rules
def test_plain_type_l_blocks_only_above_50_m(tmp_path: Path, grid: Grid) -> None:
    # Finnish type L, "flight allowed up to 50 m": lower_m = 50, upper_m = NaN; level 5's cube [45, 55) reaches above
    doc = plain_doc(({"name": "CTR", "type": "L"}, ring(0, 0, 20, 20)))
    zones = read_zones_ruled(write(tmp_path, "ctr.geojson", doc))
    row = zones.iloc[0]
    assert row["kind"] == "L" and row["blocks"] and row["lower_m"] == 50.0 and math.isnan(row["upper_m"])
    blocked = rasterize_nofly(zones, grid)
    assert blocked[:, 10, 10].tolist() == [False] * 4 + [True] * 8
    assert blocked[4:].all() and not blocked[:4].any()


@pytest.mark.parametrize(
    ("kind", "blocks"),
    [("R", True), ("R2", True), ("D", True), ("prohibited", True), ("NO_RESTRICTION", False), ("USPACE", False)],
)
def test_default_rules(tmp_path: Path, kind: str, blocks: bool) -> None:
    zones = read_zones_ruled(write(tmp_path, "k.geojson", plain_doc(({"type": kind}, ring(0, 0, 2, 2)))))
    assert zones["blocks"].tolist() == [blocks]
    assert zones["lower_m"].isna().all()


def test_unknown_kind_blocks_with_a_counted_warning(tmp_path: Path, grid: Grid) -> None:
    doc = plain_doc(
        ({"type": "X"}, ring(0, 0, 2, 2)), ({"type": "X"}, ring(4, 4, 6, 6)), ({"type": "R"}, ring(8, 8, 9, 9))
    )
    with pytest.warns(DataWarning, match=r"2 zone\(s\) of a kind with no rule \('X' ×2\) blocked"):
        zones = read_zones_ruled(write(tmp_path, "x.geojson", doc))
    assert zones["blocks"].all()
    assert rasterize_nofly(zones, grid)[:, 5, 5].all()


def test_untyped_file_blocks_everything_silently(tmp_path: Path, grid: Grid) -> None:
    doc = plain_doc(({"name": "zone"}, ring(0, 0, 2, 2)))
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        zones = read_zones_ruled(write(tmp_path, "plain.geojson", doc))
    assert zones["kind"].isna().all() and zones["blocks"].all() and zones["name"].tolist() == ["zone"]
    assert rasterize_nofly(zones, grid)[:, 0, 0].all()


def test_plain_limits_columns_and_kind_column(tmp_path: Path, grid: Grid) -> None:
    doc = plain_doc(
        ({"class": "PROHIBITED", "type": "ignored", "lower_m": 20, "upper_m": 40}, ring(0, 0, 2, 2)),
        ({"class": "CONDITIONAL", "type": "ignored"}, ring(4, 4, 6, 6)),
    )
    zones = read_zones_ruled(write(tmp_path, "cols.geojson", doc), ZoneRules(kind_column="class"))
    assert zones["kind"].tolist() == ["PROHIBITED", "CONDITIONAL"]
    assert zones["blocks"].tolist() == [True, False]
    blocked = rasterize_nofly(zones, grid)
    # [20, 40]: level 2 [15, 25) .. level 4 [35, 45)
    assert blocked[:, 0, 0].tolist() == [False, True, True, True] + [False] * 8
    assert not blocked[:, 5, 5].any()


def test_rules_override_defaults(tmp_path: Path, grid: Grid) -> None:
    doc = plain_doc(
        ({"type": "R"}, ring(0, 0, 2, 2)),
        ({"type": "CONDITIONAL"}, ring(4, 4, 6, 6)),
        ({"type": "L"}, ring(8, 8, 10, 10)),
    )
    rules = ZoneRules.from_dict({"allow": ["r"], "block": ["CONDITIONAL"], "ceiling_m": {"L": 90}}, "test [no_fly]")
    zones = read_zones_ruled(write(tmp_path, "o.geojson", doc), rules)
    assert zones["blocks"].tolist() == [False, True, True]
    assert zones["lower_m"].tolist()[2] == 90.0
    blocked = rasterize_nofly(zones, grid)
    assert not blocked[:, 0, 0].any() and blocked[:, 5, 5].all()
    assert blocked[:, 9, 9].tolist() == [False] * 8 + [True] * 4  # level 9's cube [85, 95) reaches above 90


def test_ceiling_above_the_zone_top_does_not_block() -> None:
    zones = gpd.GeoDataFrame(
        {"kind": ["L"], "lower_m": [0.0], "upper_m": [30.0]}, geometry=[box(0, 0, 1, 1)], crs="EPSG:4326"
    )
    out = apply_zone_rules(zones, ZoneRules())
    assert out["blocks"].tolist() == [False] and out["lower_m"].tolist() == [50.0]


# ------------------------------------------------------------------------------ errors
def test_broken_json(tmp_path: Path) -> None:
    path = write(tmp_path, "broken.json", '{"features": [ {"identifier": "A",, } ]')
    with pytest.raises(InputError, match=r"broken\.json: not valid JSON \(.* at line 1 column \d+\)"):
        read_zones_ruled(path)


def test_file_without_crs(tmp_path: Path) -> None:
    path = tmp_path / "nocrs.gpkg"
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", UserWarning)  # geopandas: "'crs' was not provided"
        gpd.GeoDataFrame({"type": ["R"]}, geometry=[box(0, 0, 1, 1)], crs=None).to_file(path, engine="pyogrio")
    with pytest.raises(InputError, match=r"nocrs\.gpkg: no-fly zones have no CRS; set one"):
        read_zones_ruled(path)


def test_missing_file(tmp_path: Path) -> None:
    with pytest.raises(InputError, match=r"nothere\.json: no such no-fly zone file"):
        read_zones_ruled(tmp_path / "nothere.json")


def test_unknown_uom(tmp_path: Path) -> None:
    poly = {"type": "Polygon", "coordinates": [ring(0, 0, 5, 5)]}
    doc = ed269_doc(ed269_zone("EFX8", "PROHIBITED", [ed269_volume(poly, 0, 10, uom="KM")]))
    with (
        pytest.warns(DataWarning, match="ED-269 schema"),
        pytest.raises(InputError, match=r"zone 0 \(EFX8\) volume 0: uomDimensions 'KM' is not a known unit; use M"),
    ):
        read_zones_ruled(write(tmp_path, "km.json", doc))


def test_ed318_unknown_uom_and_reference(tmp_path: Path) -> None:
    geometry = {"type": "Polygon", "coordinates": [ring(0, 0, 5, 5)], "layer": layer(0, 10, "yd", "STD")}
    doc = ed318_doc(ed318_feature("EFY6", "PROHIBITED", geometry))
    with pytest.warns(DataWarning, match="ED-318 schema"), pytest.raises(InputError, match=r"uom 'yd'"):
        read_zones_ruled(write(tmp_path, "yd.geojson", doc))
    geometry["layer"] = layer(0, 10, "m", "STD")
    with pytest.warns(DataWarning), pytest.raises(InputError, match=r"lowerReference 'STD' is not a known vertical"):
        read_zones_ruled(write(tmp_path, "std.geojson", ed318_doc(ed318_feature("EFY6", "PROHIBITED", geometry))))


@pytest.mark.parametrize(
    ("volume", "message"),
    [
        (
            ed269_volume({"type": "Polygon", "coordinates": [[[0, 0], [1, 0], [1, 1], [0, 0]]]}, 50, 10),
            r"lower limit 50 m lies above the upper limit 10 m; swap them",
        ),
        (
            ed269_volume({"type": "Polygon", "coordinates": [[[60, 200], [61, 200], [61, 201], [60, 200]]]}, 0, 10),
            r"are not \[lon, lat\] degrees",
        ),
        (
            ed269_volume({"type": "Circle", "center": [24.9, 60.2], "radius": -5}, 0, 10),
            r"radius -5 must be a positive",
        ),
        (ed269_volume({"type": "Circle", "center": "here", "radius": 5}, 0, 10), r"circle centre 'here' must be"),
        (ed269_volume({"type": "Box"}, 0, 10), r"horizontalProjection must be a Polygon or a Circle"),
        (
            {**ed269_volume({"type": "Circle", "center": [24.9, 60.2], "radius": 5}, 0, 10), "uomDimensions": None},
            r"has vertical limits but no uomDimensions",
        ),
    ],
)
def test_ed269_volume_problems(tmp_path: Path, volume: dict, message: str) -> None:
    doc = ed269_doc(ed269_zone("EFX9", "PROHIBITED", [volume]))
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", DataWarning)  # some of these also break the schema
        with pytest.raises(InputError, match=r"bad\.json: zone 0 \(EFX9\) volume 0: .*" + message):
            read_zones_ruled(write(tmp_path, "bad.json", doc))


def test_every_problem_in_one_message(tmp_path: Path) -> None:
    circle = {"type": "Circle", "center": [24.9, 60.2], "radius": 5}
    doc = ed269_doc(
        ed269_zone("A", "PROHIBITED", [ed269_volume(circle, 0, 10, uom="KM")]),
        ed269_zone("B", "PROHIBITED", [ed269_volume(circle, 0, 10, uom="NM")]),
    )
    with pytest.warns(DataWarning), pytest.raises(InputError, match=r"'KM'.*; zone 1 \(B\) volume 0: .*'NM'"):
        read_zones_ruled(write(tmp_path, "two.json", doc))


def test_plain_non_numeric_limits(tmp_path: Path) -> None:
    doc = plain_doc(({"type": "R", "upper_m": "high"}, ring(0, 0, 2, 2)))
    with pytest.raises(InputError, match=r"column 'upper_m' has values that are not numbers \(rows 0\)"):
        read_zones_ruled(write(tmp_path, "nn.geojson", doc))


def test_missing_kind_column(tmp_path: Path) -> None:
    doc = plain_doc(({"type": "R"}, ring(0, 0, 2, 2)))
    with pytest.raises(InputError, match=r"kind_column 'zone_class' is not a column of the file; columns are type"):
        read_zones_ruled(write(tmp_path, "kc.geojson", doc), ZoneRules(kind_column="zone_class"))


def test_json_of_another_kind(tmp_path: Path) -> None:
    with pytest.raises(InputError, match=r"other\.json: JSON is neither ED-269, ED-318 nor GeoJSON"):
        read_zones_ruled(write(tmp_path, "other.json", {"zones": []}))


# ------------------------------------------------------------------------------ ZoneRules.from_dict
def test_rules_from_dict_full() -> None:
    rules = ZoneRules.from_dict(
        {
            "block": ["USPACE"],
            "allow": ["D"],
            "ceiling_m": {"L": 60, "R2": 30.5},
            "kind_column": "class",
            "unknown": "allow",
            "osm_buffers": {"aerodrome": 2000, "helipad": 100},
        },
        "a.toml [no_fly]",
    )
    assert rules.rule_of("uspace").action == "block"
    assert rules.rule_of("D").action == "allow"
    assert rules.rule_of("r2") == ("ceiling", 30.5)
    assert rules.rule_of("REQ_AUTHORIZATION").action == "block"  # defaults stay
    assert rules.rule_of("nope") is None
    assert rules.kind_column == "class" and rules.unknown == "allow"
    buffers = rules.osm_buffer_m
    assert buffers["aerodrome"] == 2000 and buffers["helipad"] == 100 and buffers["hospital_helipad"] == 100
    assert buffers["prison"] == DEFAULT_OSM_BUFFERS["prison"]
    assert ZoneRules.from_dict({}, "x") == ZoneRules()
    hash(rules)  # frozen and hashable


@pytest.mark.parametrize(
    ("table", "message"),
    [
        ({"block": "R"}, r"key 'block': 'R' must be a list of zone kinds"),
        ({"allow": [1]}, r"key 'allow': \[1\] must be a list of zone kinds"),
        ({"ceiling_m": {"L": -1}}, r"key 'ceiling_m\.L': -1 must be a number of metres >= 0"),
        ({"ceiling_m": {"L": True}}, r"key 'ceiling_m\.L': True must be a number"),
        ({"ceiling_m": 50}, r"key 'ceiling_m': 50 must be a table of kind = metres"),
        ({"kind_column": 3}, r"key 'kind_column': 3 must be a column name"),
        ({"unknown": "ignore"}, r"key 'unknown': 'ignore' must be one of 'block', 'allow'"),
        ({"osm_buffers": {"airport": 5}}, r"key 'osm_buffers\.airport': unknown kind; expected one of aerodrome"),
        ({"osm_buffers": {"prison": "far"}}, r"key 'osm_buffers\.prison': 'far' must be a number of metres"),
        ({"blok": ["R"]}, r"unknown key 'blok'; expected one of block, allow"),
        ({"block": ["R"], "allow": ["r"]}, r"kind 'r' is listed under both 'block' and 'allow'"),
        ({"block": ["L"], "ceiling_m": {"L": 50}}, r"kind 'L' is listed under both 'block' and 'ceiling_m'"),
    ],
)
def test_rules_from_dict_errors(table: dict, message: str) -> None:
    with pytest.raises(InputError, match=r"^areas/x\.toml \[no_fly\]: .*" + message):
        ZoneRules.from_dict(table, "areas/x.toml [no_fly]")


def test_rules_collect_every_problem() -> None:
    with pytest.raises(InputError, match=r"key 'block'.*; key 'unknown'"):
        ZoneRules.from_dict({"block": 1, "unknown": 2}, "x")


def test_rules_constructor_checks() -> None:
    with pytest.raises(InputError, match=r"ZoneRules: kind 'R' is listed under both"):
        ZoneRules(block=("R",), allow=("R",))
    with pytest.raises(InputError, match=r"ZoneRules: key 'unknown'"):
        ZoneRules(unknown="maybe")


def test_resolve_osm_buffers() -> None:
    assert resolve_osm_buffers(None, "x") == dict(DEFAULT_OSM_BUFFERS)
    assert resolve_osm_buffers({"hospital_helipad": 300, "helipad": 10}, "x")["hospital_helipad"] == 300
    with pytest.raises(InputError, match=r"^here: key 'osm_buffers\.military': -3"):
        resolve_osm_buffers({"military": -3}, "here")


# ------------------------------------------------------------------------------ layer and summary
def test_rasterize_skips_rows_that_do_not_block(grid: Grid) -> None:
    cells = [box(*centre(c, 0), *centre(c + 1, 0)).buffer(1) for c in (0, 5, 10)]
    zones = gpd.GeoDataFrame({"blocks": [True, False, None]}, geometry=cells, crs=UTM35)
    blocked = rasterize_nofly(zones, grid)
    assert blocked[:, 0, 0].all()
    assert not blocked[:, 0, 5:7].any()
    assert blocked[:, 0, 10].all()  # a missing flag blocks


def test_rasterize_drops_zones_far_from_the_box(grid: Grid) -> None:
    far = gpd.GeoDataFrame(
        geometry=[box(-70, -40, -69, -39), box(*lonlat(X0, Y0), *lonlat(X0 + 15, Y0 + 15))], crs=4326
    )
    blocked = rasterize_nofly(far, grid)
    assert blocked[:, 18:, :2].all() and blocked.any(axis=0).sum() == 4


def test_rasterize_without_crs(grid: Grid) -> None:
    with pytest.raises(InputError, match="no-fly zones have no CRS"):
        rasterize_nofly(gpd.GeoDataFrame(geometry=[box(0, 0, 1, 1)]), grid)


def test_nofly_summary(tmp_path: Path, grid: Grid) -> None:
    doc = plain_doc(
        ({"type": "R"}, ring(0, 0, 10, 20)),  # west half, every level
        ({"type": "L"}, ring(10, 0, 20, 20)),  # east half, levels 5..12
        ({"type": "CONDITIONAL"}, ring(0, 0, 20, 20)),
    )
    zones = read_zones_ruled(write(tmp_path, "s.geojson", doc))
    blocked = rasterize_nofly(zones, grid)
    counts = nofly_counts(zones, blocked)
    assert counts.zones == 3
    assert counts.by_kind == {"CONDITIONAL": (0, 1), "L": (1, 0), "R": (1, 0)}
    assert counts.cells_pct == pytest.approx(100.0)
    # west half 12 levels + east half 8 levels, out of 20 × 20 × 12
    assert counts.cubes_pct == pytest.approx(100 * (200 * 12 + 200 * 8) / 4800)
    assert nofly_summary(zones, blocked) == (
        "no-fly: 3 zone volumes (CONDITIONAL: 1 not blocking; L: 1 blocking; R: 1 blocking); "
        "100.0% of ground cells and 83.3% of cubes blocked"
    )
    assert nofly_summary(None, np.zeros(grid.shape3d, bool)).startswith("no-fly: 0 zone volumes (none); 0.0%")


# ------------------------------------------------------------------------------ geometry helpers
def test_circle_polygon_circumscribes() -> None:
    poly = circle_polygon(24.94, 60.17, 100.0)
    assert len(poly.exterior.coords) == 65  # 64 vertices, closed
    aeqd = CRS.from_proj4("+proj=aeqd +lat_0=60.17 +lon_0=24.94 +datum=WGS84 +units=m")
    x, y = Transformer.from_crs("EPSG:4326", aeqd, always_xy=True).transform(*np.array(poly.exterior.coords).T)
    radius = np.hypot(x, y)
    assert radius == pytest.approx(100.0 / math.cos(math.pi / 64), rel=1e-9)
    # the edges' midpoints lie on the circle: the polygon contains it
    mid = np.hypot((x[:-1] + x[1:]) / 2, (y[:-1] + y[1:]) / 2)
    assert mid == pytest.approx(100.0, rel=1e-6)


def test_buffer_m_grows_points_by_metres() -> None:
    geoms = gpd.GeoSeries([Point(24.94, 60.17), Point(7.42, 43.74), Point(24.95, 60.18)], crs=4326)
    grown = buffer_m(geoms, np.array([150.0, 50.0, 0.0]))
    areas = [grown.iloc[[i]].to_crs(grown.iloc[[i]].estimate_utm_crs()).area.iloc[0] for i in range(2)]
    assert areas == pytest.approx([math.pi * 150**2, math.pi * 50**2], rel=2e-3)
    assert grown.iloc[2].geom_type == "Point"  # 0 m: unchanged
    assert shapely.equals(grown.iloc[2], geoms.iloc[2])
