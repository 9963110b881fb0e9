"""No-fly zones from the real data in ../shared/data (skipped when it is absent).

The Finnish zone files are plain GeoJSON (``name``, ``type``, feature ``id``); the OSM extracts
give the opt-in OSM-derived zones. Expected cells are found with shapely on cell centres, not by
the rasteriser under test.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
import shapely
from pyproj import CRS

from bvlos.config.rules import ZONE_COLUMNS
from bvlos.grid import Grid
from bvlos.ingest.nofly import nofly_summary, rasterize_nofly
from bvlos.io.zones.osm import read_osm_zones
from readers import read_zones_ruled

pytestmark = pytest.mark.realdata

HELSINKI_CENTRE = (24.93518, 60.16416, 24.95341, 60.17911)
FINNISH = [
    ("zones_prohibited_restricted.geojson", 51, {"R": 51}),
    ("zones_controlled_airspace.geojson", 28, {"L": 26, "R": 2}),
    ("zones_runways.geojson", 48, {"R": 24, "R2": 24}),
    ("zones_temporary_2019.geojson", 3, {"R": 3}),
]


def cell_centres(grid: Grid) -> np.ndarray:
    """Shapely points of every ground cell centre in the grid's CRS, shape (m, n)."""
    cols, rows = np.meshgrid(np.arange(grid.width), np.arange(grid.height))
    x, y = grid.centre_of(cols, rows)
    return shapely.points(x, y)


@pytest.mark.parametrize(("name", "count", "kinds"), FINNISH)
def test_finnish_files_ingest(real_data: Path, name: str, count: int, kinds: dict[str, int]) -> None:
    zones = read_zones_ruled(real_data / "finland" / name)  # no warning: every type has a rule
    assert list(zones.columns) == [*ZONE_COLUMNS, "geometry"]
    assert len(zones) == count and zones.crs.to_epsg() == 4326
    assert zones["kind"].value_counts().to_dict() == kinds
    assert zones["blocks"].all() and zones.geometry.is_valid.all()
    assert (zones["format"] == "vector").all() and (zones["source"] == name).all()
    # type L: flight allowed up to 50 m, so blocked from 50 m up
    assert (zones.loc[zones["kind"] == "L", "lower_m"] == 50.0).all()
    assert zones.loc[zones["kind"] != "L", "lower_m"].isna().all() and zones["upper_m"].isna().all()


def test_kruununhaka_blocks_every_level_in_helsinki_centre(real_data: Path) -> None:
    zones = read_zones_ruled(real_data / "finland" / "zones_prohibited_restricted.geojson")
    grid = Grid.from_bbox(HELSINKI_CENTRE, 10.0, 120.0)
    blocked = rasterize_nofly(zones, grid)
    assert blocked.shape == (12, grid.height, grid.width)
    efp50 = zones[zones["identifier"] == "EFP50"]
    assert efp50["name"].tolist() == ["Kruununhaka"]
    polygon = efp50.to_crs(grid.crs).geometry.iloc[0]
    centres = cell_centres(grid)
    inside = shapely.contains(polygon, centres)
    assert inside.sum() > 1000  # EFP50 covers the north-east of the box
    assert blocked[:, inside].all()  # every level of every cell whose centre is in the zone
    # cells more than 15 m (a cell's half diagonal, 7.1 m, and more) from every zone are free
    near = shapely.dwithin(shapely.union_all(zones.to_crs(grid.crs).geometry.to_numpy()), centres, 15.0)
    assert not blocked[:, ~near].any()
    assert not blocked[:, -1, 0].any()  # the south-west corner
    # each level blocks the same footprint, the zone's
    assert (blocked == blocked[0][None]).all()
    assert nofly_summary(zones, blocked).startswith("no-fly: 51 zone volumes (R: 51 blocking); ")


def test_efhk_control_zone_blocks_only_above_50_m(real_data: Path) -> None:
    zones = read_zones_ruled(real_data / "finland" / "zones_controlled_airspace.geojson")
    # 300 m × 300 m at about 24.96E 60.32N, inside Helsinki-Vantaa CTR N
    grid = Grid.from_bbox((24.957, 60.3185, 24.963, 60.3215), 10.0, 120.0)
    ctr = zones[zones["identifier"] == "EFHK_CTR_N"]
    assert ctr["kind"].tolist() == ["L"] and ctr["name"].tolist() == ["Helsinki-Vantaa CTR N"]
    xmin, ymin, xmax, ymax = grid.raster_bounds
    assert ctr.to_crs(grid.crs).geometry.iloc[0].contains(shapely.box(xmin, ymin, xmax, ymax))
    blocked = rasterize_nofly(zones, grid)
    # ℓ = 10: level 5's cube [45, 55) is the first to reach above 50 m
    assert not blocked[:4].any()
    assert blocked[4:].all()


def test_runways_ingest_and_block(real_data: Path) -> None:
    zones = read_zones_ruled(real_data / "finland" / "zones_runways.geojson")
    assert zones.loc[zones["name"] == "Helsinki-Vantaa", "kind"].tolist() == ["R", "R2"]
    utm = CRS.from_epsg(32635)
    efhk = zones[zones["identifier"] == "EFHK-R"].to_crs(utm).geometry.iloc[0]
    point = efhk.representative_point()
    x, y = point.x, point.y
    grid = Grid.from_bounds((x - 150, y - 150, x + 150, y + 150), utm, 10.0, 120.0)
    blocked = rasterize_nofly(zones, grid)
    col, row = grid.cell_of(x, y)
    assert blocked[:, row, col].all()  # R: every level
    inside = shapely.contains(efhk, cell_centres(grid))
    assert blocked[:, inside].all()


# ------------------------------------------------------------------------------ OSM-derived zones
def test_osm_military_area_in_helsinki(real_data: Path) -> None:
    zones = read_osm_zones(real_data / "helsinki" / "helsinki_centre_large.osm.pbf")
    assert zones["kind"].tolist() == ["military"]
    row = zones.iloc[0]
    assert row["name"] == "Kaartin kasarmi" and row["identifier"] == "way/37380562" and row["buffer_m"] == 0.0
    assert row["blocks"] and np.isnan(row["lower_m"]) and np.isnan(row["upper_m"])
    utm = CRS.from_epsg(32635)
    area = zones.to_crs(utm).geometry.iloc[0]
    xmin, ymin, xmax, ymax = area.bounds
    grid = Grid.from_bounds((xmin - 100, ymin - 100, xmax + 100, ymax + 100), utm, 10.0, 120.0)
    blocked = rasterize_nofly(zones, grid)
    centres = cell_centres(grid)
    inside = shapely.contains(area, centres)
    assert inside.sum() > 100 and blocked[:, inside].all()  # 15,600 m² of barracks
    assert not blocked[:, ~shapely.dwithin(area, centres, 7.1)].any()
    # a 30 m buffer grows the blocked footprint
    grown = rasterize_nofly(
        read_osm_zones(real_data / "helsinki" / "helsinki_centre_large.osm.pbf", {"military": 30}), grid
    )
    assert grown[0].sum() > blocked[0].sum() and (grown | ~blocked).all()


def test_osm_monaco_heliport_and_helipads(real_data: Path) -> None:
    path = real_data / "monaco" / "monaco_2021.osm.pbf"
    zones = read_osm_zones(path)
    kinds = zones["kind"].value_counts().to_dict()
    assert kinds.get("helipad", 0) + kinds.get("hospital_helipad", 0) == 12  # 11 areas and 1 node
    assert kinds["heliport"] == 1 and kinds["prison"] == 1
    heliport = zones[zones["kind"] == "heliport"].iloc[0]
    assert heliport["name"] == "Héliport de Monaco" and heliport["buffer_m"] == 150.0
    node = zones[zones["identifier"].str.startswith("node/")]
    assert len(node) == 1
    # a helipad node becomes a 150 m disc
    utm = node.to_crs(node.estimate_utm_crs())
    assert utm.area.iloc[0] == pytest.approx(np.pi * 150**2, rel=5e-3)
    # buffers are configurable; bbox keeps only zones that reach it
    small = read_osm_zones(path, {"helipad": 10, "hospital_helipad": 10, "heliport": 0, "prison": 0})
    assert (small.to_crs(utm.crs).area < zones.to_crs(utm.crs).area).all()
    west, south, east, north = zones.total_bounds
    assert len(read_osm_zones(path, bbox=(west - 1, south - 1, west - 0.5, south - 0.5))) == 0
