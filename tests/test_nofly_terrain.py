"""Zone limits over terrain, cell by cell (ingest/nofly.py ``rasterize_nofly(..., terrain=...)``, zones.geojson).

Test grid: UTM 35N (EPSG:32635) near Helsinki, 100 m × 20 m from (385000, 6672000), ℓ = 10 m, ceiling 120 m →
10 columns × 2 rows, 12 levels. Over terrain the cube of level z of cell (y, x) spans ``[(z-½)·10, (z+½)·10]`` above
the cell's highest ground ``high``: level 1 [5, 15], level 4 [35, 45], level 6 [55, 65] above ``high``.

Terrain (a tilted plane, written out): ``high`` per column x = 0, 15, 22, 33, 44, 55, 66, 77, 88, 99 m AMSL on both
rows; ``low = high − 5`` on row 0 and ``high − 8`` on row 1.

A zone blocks a cube when any part of the cube may lie in it (the ground may be anywhere in [low, high] in the cell):

- AMSL floor ``A``: the cube's top ``high + (z+½)ℓ`` must exceed ``A``;
- AGL floor ``L``: the top is at most ``(z+½)ℓ + (high − low)`` above the real ground, which must exceed ``L``;
- AGL ceiling ``U``: the bottom is at least ``(z−½)ℓ`` above every ground of the cell, which must be ``≤ U``.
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
from pyproj import CRS, Transformer
from shapely.geometry import box

from bvlos.config.rules import ZoneRules
from bvlos.datums import use_geoid_grids
from bvlos.errors import VerticalReferenceWarning
from bvlos.export.vectors import zones_geojson
from bvlos.grid import Grid
from bvlos.ingest.nofly import rasterize_nofly
from bvlos.ingest.terrain import Terrain, terrain_on_grid
from bvlos.io.terrain import read_dem
from readers import read_zones_ruled

UTM35 = CRS.from_epsg(32635)
X0, Y0, CELL = 385000.0, 6672000.0, 10.0
W, H = 10, 2
TO_LONLAT = Transformer.from_crs(UTM35, "EPSG:4326", always_xy=True)
HIGH = np.array([0.0, 15.0, 22.0, 33.0, 44.0, 55.0, 66.0, 77.0, 88.0, 99.0])


@pytest.fixture
def grid() -> Grid:
    return Grid.from_bounds((X0, Y0, X0 + W * CELL, Y0 + H * CELL), UTM35, CELL, 120.0)


@pytest.fixture
def terrain() -> Terrain:
    high = np.stack([HIGH, HIGH])
    low = np.stack([HIGH - 5.0, HIGH - 8.0])
    return Terrain(high=high, low=low, sources=(), datums=())


def whole_box() -> list[list[float]]:
    """The WGS 84 ring of the whole box, 1 m inside its edges (so it touches every cell and no cell beyond)."""
    corners = [
        (X0 + 1, Y0 + 1),
        (X0 + W * CELL - 1, Y0 + 1),
        (X0 + W * CELL - 1, Y0 + H * CELL - 1),
        (X0 + 1, Y0 + H * CELL - 1),
    ]
    ring = [list(map(float, TO_LONLAT.transform(x, y))) for x, y in corners]
    return [*ring, ring[0]]


def ed269(tmp_path: Path, name: str, volumes: list[tuple[Any, Any, str, str]], restriction: str = "PROHIBITED") -> Path:
    """An ED-269 document of one zone over the whole box; volumes (lower, upper, lower ref, upper ref), metres."""
    vols = [
        {
            "uomDimensions": "M",
            "lowerLimit": lo,
            "lowerVerticalReference": lo_ref,
            "upperLimit": up,
            "upperVerticalReference": up_ref,
            "horizontalProjection": {"type": "Polygon", "coordinates": [whole_box()]},
        }
        for lo, up, lo_ref, up_ref in volumes
    ]
    zone = {"identifier": name, "country": "FIN", "name": name, "type": "COMMON", "restriction": restriction,
            "reason": ["OTHER"], "applicability": [{"permanent": "YES"}],
            "zoneAuthority": [{"purpose": "AUTHORIZATION"}],
            "geometry": vols}  # fmt: skip
    path = tmp_path / f"{name}.json"
    path.write_text(json.dumps({"title": "test", "features": [zone]}))
    return path


def ed318(tmp_path: Path, name: str, lower: float, upper: float, ref: str) -> Path:
    """An ED-318 document of one PROHIBITED zone over the whole box, limits in metres above ``ref``."""
    layer = {"lower": lower, "lowerReference": ref, "upper": upper, "upperReference": ref, "uom": "m"}
    props = {"identifier": name, "country": "FIN", "name": [{"text": name, "lang": "en-GB"}], "type": "PROHIBITED",
             "variant": "COMMON", "zoneAuthority": [{"purpose": "AUTHORIZATION"}]}  # fmt: skip
    feature = {"type": "Feature", "id": name, "properties": props,
               "geometry": {"type": "Polygon", "coordinates": [whole_box()], "layer": layer}}  # fmt: skip
    doc = {"type": "FeatureCollection", "metadata": {"validFrom": "2024-01-01T00:00:00Z"}, "features": [feature]}
    path = tmp_path / f"{name}.json"
    path.write_text(json.dumps(doc))
    return path


def lowest(blocked: np.ndarray) -> np.ndarray:
    """int (m, n): the lowest blocked level z (1-based) of each ground cell, 0 where none is."""
    any_ = blocked.any(axis=0)
    return np.where(any_, blocked.argmax(axis=0) + 1, 0)


def highest(blocked: np.ndarray) -> np.ndarray:
    """int (m, n): the highest blocked level z of each ground cell, 0 where none is."""
    any_ = blocked.any(axis=0)
    return np.where(any_, blocked.shape[0] - blocked[::-1].argmax(axis=0), 0)


def test_amsl_floor_blocks_a_different_lowest_level_in_each_cell(tmp_path, grid, terrain):
    zones = read_zones_ruled(ed269(tmp_path, "floor60", [(60, None, "AMSL", "AMSL")]))
    blocked = rasterize_nofly(zones, grid, terrain=terrain)
    # lowest z with high + (z+½)·10 > 60: high 0 → z > 5.5 → 6; 15 → 10z + 5 > 45 → 5 (level 4's top is 60 m
    # AMSL exactly: touching is allowed, as on flat ground); 22 → > 38 → 4; 33 → > 27 → 3; 44 → > 16 → 2;
    # 55 and above → 1
    expected = [6, 5, 4, 3, 2, 1, 1, 1, 1, 1]
    assert lowest(blocked).tolist() == [expected, expected]
    assert (highest(blocked) == 12).all()  # unlimited above


def test_amsl_ceiling_follows_the_highest_ground(tmp_path, grid, terrain):
    zones = read_zones_ruled(ed269(tmp_path, "below60", [(None, 60, "AMSL", "AMSL")]))
    blocked = rasterize_nofly(zones, grid, terrain=terrain)
    # highest z with high + (z−½)·10 ≤ 60: high 0 → z ≤ 6.5 → 6; 15 → z ≤ 5 (bottom 60 m AMSL exactly: blocked, the
    # interval is closed as on flat ground); 22 → 4; 33 → 3; 44 → 2; 55 → 1; 66 and above: the ground is above
    # the ceiling, nothing blocked
    expected = [6, 5, 4, 3, 2, 1, 0, 0, 0, 0]
    assert highest(blocked).tolist() == [expected, expected]
    assert (lowest(blocked)[:, :6] == 1).all()


def test_agl_floor_of_a_ceiling_rule_holds_above_the_lowest_ground(tmp_path, grid, terrain):
    # flight allowed up to 50 m above ground, blocked above: [no_fly] ceiling_m = {CONDITIONAL = 50}
    path = ed269(tmp_path, "upto50", [(None, None, "AGL", "AGL")], restriction="CONDITIONAL")
    zones = read_zones_ruled(path, ZoneRules(ceiling_m=(("CONDITIONAL", 50.0),)))
    assert zones["lower_m"].iloc[0] == 50.0
    blocked = rasterize_nofly(zones, grid, terrain=terrain)
    # row 0: high − low = 5, level 4 reaches 45 + 5 = 50 m above the lowest ground: touching, not blocked → 5;
    # row 1: high − low = 8, level 4 reaches 53 m above the lowest ground → blocked from level 4
    assert lowest(blocked).tolist() == [[5] * W, [4] * W]
    # over flat ground the same zone blocks from level 5 (level 4's top is at 45 m)
    flat = rasterize_nofly(zones, grid)
    assert lowest(flat).tolist() == [[5] * W, [5] * W]


def test_agl_ceiling_is_measured_from_the_highest_ground(tmp_path, grid, terrain):
    zones = read_zones_ruled(ed269(tmp_path, "low30", [(None, 30, "AGL", "AGL")]))
    blocked = rasterize_nofly(zones, grid, terrain=terrain)
    # the bottom of level z is at least (z−½)·10 above every ground of the cell: ≤ 30 for z ≤ 3
    assert highest(blocked).tolist() == [[3] * W, [3] * W]
    assert np.array_equal(blocked, rasterize_nofly(zones, grid))  # the same as over flat ground


@pytest.mark.realdata
def test_wgs84_limit_is_the_amsl_one_shifted_by_the_undulation(tmp_path, grid, terrain, real_data):
    use_geoid_grids(real_data / "geoid")
    lon, lat = TO_LONLAT.transform(X0 + W * CELL / 2, Y0 + H * CELL / 2)
    # N from pyproj's own EGM96 → ellipsoid operation (not bvlos's pipeline): h of a point at 0 m EGM96 height
    n = Transformer.from_crs("EPSG:4326+5773", "EPSG:4979", always_xy=True).transform(lon, lat, 0.0)[2]
    assert 17.5 < n < 18.5  # EGM96 at Helsinki: 17.9 m
    # 61 m AMSL: no cube edge lies within a millimetre of it, so N's change across the box (< 1 mm) cannot matter
    amsl = read_zones_ruled(ed318(tmp_path, "amsl61", 61, 1000, "AMSL"))
    wgs = read_zones_ruled(ed318(tmp_path, "wgs61", 61 + n, 1000 + n, "WGS84"))
    assert wgs["lower_ref"].iloc[0] == "WGS84"
    by_amsl = rasterize_nofly(amsl, grid, terrain=terrain)
    by_wgs = rasterize_nofly(wgs, grid, terrain=terrain)
    assert np.array_equal(by_amsl, by_wgs)
    assert lowest(by_wgs).tolist()[0] == [6, 5, 4, 3, 2, 1, 1, 1, 1, 1]
    # ignoring N (the ellipsoidal number taken as AMSL, 78.9 m) would block fewer cubes
    as_if_amsl = read_zones_ruled(ed318(tmp_path, "wrong", 61 + n, 1000 + n, "AMSL"))
    assert rasterize_nofly(as_if_amsl, grid, terrain=terrain).sum() < by_wgs.sum()
    # zones.geojson: the WGS84 limit in metres AMSL, at the zone's representative point
    props = zones_geojson(wgs, grid, terrain=terrain)["features"][0]["properties"]
    assert props["lower_ref"] == "WGS84" and props["lower_amsl_m"] == pytest.approx(61.0, abs=1e-3)
    assert props["upper_amsl_m"] == pytest.approx(1000.0, abs=1e-3) and props["upper_ref"] == "WGS84"


def test_zones_geojson_gives_amsl_limits_and_the_levels_over_terrain(tmp_path, grid, terrain):
    zones = read_zones_ruled(ed269(tmp_path, "mixed", [(60, None, "AMSL", "AMSL"), (None, 30, "AGL", "AGL")]))
    features = zones_geojson(zones, grid, terrain=terrain)["features"]
    props = [f["properties"] for f in features]
    assert (props[0]["lower_m"], props[0]["lower_ref"], props[0]["lower_amsl_m"]) == (60.0, "AMSL", 60.0)
    assert (props[1]["upper_m"], props[1]["upper_ref"], props[1].get("upper_amsl_m")) == (30.0, "AGL", None)
    # over terrain: the levels blocked in at least one cell (level 1 on the high side, up to 12)
    assert props[0]["levels"] == list(range(1, 13)) and props[1]["levels"] == [1, 2, 3]
    # over flat ground: 60 read as above ground, levels 6..12
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", VerticalReferenceWarning)
        flat = zones_geojson(zones, grid)["features"][0]["properties"]
    assert flat["levels"] == list(range(6, 13)) and flat["lower_amsl_m"] == 60.0


def test_flat_ground_is_unchanged_and_warns_only_without_terrain(tmp_path, grid, terrain):
    zones = read_zones_ruled(ed269(tmp_path, "floor60", [(60, 100, "AMSL", "AMSL")]))
    with pytest.warns(VerticalReferenceWarning, match=r"taken as heights above ground"):
        flat = rasterize_nofly(zones, grid)
    # as before terrain: [60, 100] read above the flat ground, levels 6 [55, 65) .. 10 [95, 105)
    assert flat[:, 0, 0].tolist() == [False] * 5 + [True] * 5 + [False] * 2
    assert (flat == flat[:, :1, :1]).all()
    # an AGL zone table without reference columns (a hand-made one) is read as it always was
    plain = gpd.GeoDataFrame(
        {"lower_m": [60.0], "upper_m": [100.0]}, geometry=[box(X0, Y0, X0 + 50, Y0 + 20)], crs=UTM35
    )
    assert np.array_equal(rasterize_nofly(plain, grid)[:, :, :5], flat[:, :, :5])
    # zero terrain (high = low = 0) is flat ground: the same cubes, and no warning (the ground is known)
    zero = Terrain(high=np.zeros((H, W)), low=np.zeros((H, W)), sources=(), datums=())
    with warnings.catch_warnings():
        warnings.simplefilter("error", VerticalReferenceWarning)
        assert np.array_equal(rasterize_nofly(zones, grid, terrain=zero), flat)
        assert np.array_equal(rasterize_nofly(plain, grid, terrain=zero), rasterize_nofly(plain, grid))


def test_a_zone_above_every_cube_of_some_cells_blocks_the_others(tmp_path, grid, terrain):
    # [100, 110] m AMSL, a thin band: per column the lowest z with high + (z+½)·10 > 100 and the highest with
    # high + (z−½)·10 ≤ 110, at least level 1
    zones = read_zones_ruled(ed269(tmp_path, "band", [(100, 110, "AMSL", "AMSL")]))
    blocked = rasterize_nofly(zones, grid, terrain=terrain)
    lo = [max(1, math.floor((100 - h) / 10 - 0.5) + 1) for h in HIGH]
    hi = [math.floor((110 - h) / 10 + 0.5) for h in HIGH]
    # by hand for three columns: high 0 → levels 10..11; high 55 → 5 (top 105 > 100) .. 6 (bottom 110 ≤ 110);
    # high 99 → 1 (top 114 > 100) .. 1 (bottom 104 ≤ 110)
    assert (lo[0], hi[0], lo[5], hi[5], lo[9], hi[9]) == (10, 11, 5, 6, 1, 1)
    assert lowest(blocked)[0].tolist() == lo and highest(blocked)[0].tolist() == hi


@pytest.mark.realdata
def test_helsinki_nls_dem_amsl_floor_cell_by_cell(tmp_path, real_data):
    # the shore below Observatory Hill: sea (coded 0.25 m) to about 30 m; an ED-269 zone over the whole box from
    # 30 m AMSL up
    use_geoid_grids(real_data / "geoid")
    grid = Grid.from_bbox((24.950, 60.158, 24.958, 60.163), cell_size=10.0, ceiling=120.0)
    dem = read_dem(real_data / "helsinki" / "nls_dem10m_L4133C_2013_epsg3067.tif")
    terrain = terrain_on_grid(grid, [dem], ["n2000"])
    w, s, e, n = grid.bbox_wgs84(20.0)
    ring = [[w, s], [e, s], [e, n], [w, n], [w, s]]
    zone = {"identifier": "HEL30", "country": "FIN", "name": "HEL30", "type": "COMMON", "restriction": "PROHIBITED",
            "reason": ["OTHER"], "applicability": [{"permanent": "YES"}],
            "zoneAuthority": [{"purpose": "AUTHORIZATION"}],
            "geometry": [{"uomDimensions": "M", "lowerLimit": 30, "lowerVerticalReference": "AMSL", "upperLimit": None,
                          "upperVerticalReference": "AMSL",
                          "horizontalProjection": {"type": "Polygon", "coordinates": [ring]}}]}  # fmt: skip
    path = tmp_path / "hel.json"
    path.write_text(json.dumps({"title": "t", "features": [zone]}))
    with warnings.catch_warnings():
        warnings.simplefilter("error", VerticalReferenceWarning)  # a DEM is given: no AMSL-as-AGL warning
        blocked = rasterize_nofly(read_zones_ruled(path), grid, terrain=terrain)
    # per cell, by the definition: the lowest z whose top high + (z+½)·10 lies above 30 m AMSL
    want = np.maximum(1, np.floor((30.0 - terrain.high) / 10.0 - 0.5) + 1)
    got = lowest(blocked)
    assert np.array_equal(got, want.astype(int)), np.argwhere(got != want)
    # the sea cells (high under 1 m) are free up to level 2 (top 25 m + high), the hill top from level 1
    sea = terrain.high < 1.0
    assert sea.any() and (got[sea] == 3).all()
    assert (got[terrain.high > 25.0] == 1).all() and len(np.unique(got)) >= 3
