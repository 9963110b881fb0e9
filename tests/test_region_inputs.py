"""Region inputs: a vector buildings file is read only within the box and its margin (pyogrio's ``bbox``); an OSM
pass with a bbox keeps what the whole file clipped keeps.

The file holds seven footprints around the small area of conftest.py (200 m x 200 m from (385000, 6672000), UTM 35N):
one inside, one across the east edge, one 1 m west of the box (inside the 5 m horizontal clearance of the box's
first column), one 30 m north (in the 50 m margin), one 80 m south, one 20 km east and one 100 km north (all three
beyond the margin). Four are read; the layers are those of the whole file read.
"""

from __future__ import annotations

from dataclasses import replace
from pathlib import Path

import geopandas as gpd
import numpy as np
import pandas as pd
import pytest
import shapely

import bvlos
from bvlos.io.area import read_area
from bvlos.io.osm import read_osm
from bvlos.io.vector import read_vector
from bvlos.workflow.estimate import area_estimate
from bvlos.workflow.inputs import read_inputs
from bvlos.workflow.layers import build_layers
from conftest import OK_MISSION, SMALL_CRS, SMALL_X0, SMALL_Y0, SMALL_Y1, write_small_area

X1 = SMALL_X0 + 200.0
#: name -> (xmin, ymin, xmax, ymax) in EPSG:32635, height
FOOTPRINTS = {
    "inside": ((SMALL_X0 + 51, SMALL_Y1 - 69, SMALL_X0 + 69, SMALL_Y1 - 51), 25.0),
    "across-east-edge": ((X1 - 9, SMALL_Y1 - 109, X1 + 15, SMALL_Y1 - 101), 30.0),
    "1m-west": ((SMALL_X0 - 8, SMALL_Y1 - 49, SMALL_X0 - 1, SMALL_Y1 - 41), 40.0),
    "30m-north": ((SMALL_X0 + 100, SMALL_Y1 + 30, SMALL_X0 + 110, SMALL_Y1 + 40), 12.0),
    "80m-south": ((SMALL_X0 + 100, SMALL_Y0 - 90, SMALL_X0 + 110, SMALL_Y0 - 80), 12.0),
    "20km-east": ((SMALL_X0 + 20000, SMALL_Y0, SMALL_X0 + 20010, SMALL_Y0 + 10), 50.0),
    "100km-north": ((SMALL_X0, SMALL_Y0 + 100000, SMALL_X0 + 10, SMALL_Y0 + 100010), 50.0),
}
READ = {"inside", "across-east-edge", "1m-west", "30m-north"}


def _area(tmp_path: Path, suffix: str, crs: str, extra: str = "") -> Path:
    path = write_small_area(tmp_path, [OK_MISSION], extra=extra)
    gdf = gpd.GeoDataFrame(
        {"name": list(FOOTPRINTS), "height": [h for _, h in FOOTPRINTS.values()]},
        geometry=[shapely.box(*b) for b, _ in FOOTPRINTS.values()],
        crs=SMALL_CRS,
    ).to_crs(crs)
    gdf.to_file(tmp_path / f"buildings.{suffix}", engine="pyogrio")
    path.write_text(path.read_text().replace('"buildings.geojson"', f'"buildings.{suffix}"'))
    return path


@pytest.mark.parametrize(
    ("suffix", "crs"), [("gpkg", SMALL_CRS), ("fgb", "EPSG:3067"), ("shp", "EPSG:4326"), ("geojson", "EPSG:4326")]
)
def test_buildings_read_within_the_box_and_its_margin(tmp_path: Path, suffix: str, crs: str) -> None:
    area = read_area(_area(tmp_path, suffix, crs))
    inputs = read_inputs(area)
    assert inputs.buildings is not None
    assert set(inputs.buildings["name"]) == READ  # 4 of the 7 rows
    whole = read_vector(tmp_path / f"buildings.{suffix}", "buildings")
    assert len(whole) == 7
    new, old = build_layers(area, inputs), build_layers(area, replace(inputs, buildings=whole))
    assert np.array_equal(new.obstacles, old.obstacles)
    assert np.array_equal(new.free, old.free)
    assert new.obstacles[5:7, 5:7].tolist() == [[25.0, 25.0], [25.0, 25.0]]
    assert new.obstacles[10, 19] == 30.0  # the footprint across the east edge is placed


def test_a_footprint_just_outside_reaches_the_box_through_the_clearance(tmp_path: Path) -> None:
    """The footprint 1 m west of the box, buffered by the 5 m horizontal clearance, blocks the box's first column:
    it is read, and the layers equal those of the whole file."""
    area = read_area(_area(tmp_path, "gpkg", SMALL_CRS, extra="[flight]\nhorizontal_clearance_m = 5"))
    inputs = read_inputs(area)
    assert inputs.buildings is not None and set(inputs.buildings["name"]) == READ
    whole = read_vector(tmp_path / "buildings.gpkg", "buildings")
    new, old = build_layers(area, inputs), build_layers(area, replace(inputs, buildings=whole))
    assert new.clear_obstacles is not None and old.clear_obstacles is not None
    assert np.array_equal(new.clear_obstacles, old.clear_obstacles)
    assert np.array_equal(new.free, old.free)
    assert new.clear_obstacles[4, 0] == 40.0  # rows 4 (y 40..50 m below the top): the 1 m-west footprint, grown
    assert new.obstacles[4, 0] == 0.0  # not without the clearance


def test_estimate_and_plan_see_the_same_buildings(tmp_path: Path) -> None:
    """``bvlos info``'s estimate counts the free cubes on the layers of the same bounded read; the plan routes."""
    path = _area(tmp_path, "gpkg", SMALL_CRS)
    area = read_area(path)
    whole = read_vector(tmp_path / "buildings.gpkg", "buildings")
    inputs = read_inputs(area)
    old = build_layers(area, replace(inputs, buildings=whole))
    estimate = area_estimate(area)
    assert estimate.free_cubes == int(np.count_nonzero(old.free))
    plan = bvlos.plan_area(path)
    assert [r.status for r in plan.results] == ["ok"]


def _values(frame: pd.DataFrame) -> pd.DataFrame:
    """A table's values as objects, missing ones None (a column with no value left may be typed either way)."""
    plain = pd.DataFrame(frame).drop(columns="geometry", errors="ignore").astype(object)
    return plain.where(plain.notna(), None)


def test_an_osm_pass_with_a_bbox_keeps_what_the_whole_file_clipped_keeps() -> None:
    """The OSM pass skips the kind and telecom tests of nodes and ways wholly outside the bbox: the tables and their
    counts are those of the whole file read, then clipped (the sample extract, a bbox over its south-east part)."""
    path = Path(__file__).resolve().parents[1] / "sample_data" / "helsinki" / "helsinki_centre.osm.pbf"
    bbox = (24.945, 60.166, 24.95, 60.169)
    cut, whole = read_osm(path, bbox), read_osm(path)
    box = shapely.box(*bbox)
    for name in ("buildings", "obstacles", "telecom"):
        a, b = getattr(cut, name), getattr(whole, name)
        b = b[b.intersects(box)].reset_index(drop=True)
        assert 0 < len(a) < len(getattr(whole, name))
        pd.testing.assert_frame_equal(_values(a), _values(b))
        assert a.geometry.geom_equals_exact(b.geometry, 0).all()
    assert cut.buildings.attrs == whole.buildings.attrs
