"""``bvlos verify`` builds only the tiles its lines touch (bvlos.workflow.verify.verification_window): the verdicts
on that window are the whole box's, violation by violation, message by message.

The area is conftest.py's small one (20 × 20 cells, towers 0, 1, 2 at (3, 3), (8, 3), (13, 3)) with towers 3, 4
at (3, 12), (8, 12) and 5 at (10, 17), under the operational preset; tiles of 4 cells, so the mission along row 12
(cells 3..8) touches tiles r3_c0..r3_c2 and the window is rows 10..18, columns 0..14 (the span, 2 cells more): the
box's cells and towers are read through its offset and tower index (towers 3, 4, 5 are the window's 0, 1, 2 under the
paper preset, whose reach is 4 cells; towers 0..2 are out of it).
"""

from __future__ import annotations

import json
from pathlib import Path

import pytest

from bvlos.cli import main
from bvlos.export.outputs import write_outputs
from bvlos.io.area import read_area
from bvlos.tiling import Window
from bvlos.workflow.area_plan import plan_area
from bvlos.workflow.verify import read_flown_lines, verification_context, verify_file
from conftest import SMALL_X0, SMALL_Y1, cell_lonlat, write_small_area

FLIGHT = '[flight]\npreset = "operational"\nmin_altitude_m = 20\n'
MISSION = ("along-row-12", (3, 12, 20.0), (8, 12, 20.0))


@pytest.fixture(scope="module", params=["", '[link]\nmodel = "physical"\n'], ids=["paper", "physical"])
def written(request, tmp_path_factory):
    folder = tmp_path_factory.mktemp("window")
    area_file = write_small_area(folder / "src", [MISSION], FLIGHT + request.param)
    buildings = folder / "src" / "buildings.geojson"
    doc = json.loads(buildings.read_text())
    for col, row in [(1, 0), (12, 14)]:  # obstacles #1 (out of the window) and #2 (in it), 25 m, 2 × 2 cells
        x0, y1 = SMALL_X0 + col * 10, SMALL_Y1 - row * 10
        ring = [[x0 + 1, y1 - 1], [x0 + 19, y1 - 1], [x0 + 19, y1 - 19], [x0 + 1, y1 - 19], [x0 + 1, y1 - 1]]
        doc["features"].append({"type": "Feature", "properties": {"height": 25.0},
                                "geometry": {"type": "Polygon", "coordinates": [ring]}})  # fmt: skip
    buildings.write_text(json.dumps(doc))
    with (folder / "src" / "towers.csv").open("a") as f:
        for i, (col, row) in enumerate([(3, 12), (8, 12), (10, 17)]):
            lon, lat = cell_lonlat(col, row)
            f.write(f"LTE,244,91,1,{200 + i},0,{lon:.8f},{lat:.8f},1000,5,1,1600000000,1600000000,0\n")
    plan = plan_area(area_file)
    assert [r.status for r in plan.results] == ["ok"]
    write_outputs(plan, folder / "out")
    return area_file, folder / "out", verification_context(area_file)


def edited(path: Path, tmp_path: Path, change) -> Path:
    doc = json.loads(path.read_text())
    change(doc)
    out = tmp_path / path.name
    out.write_text(json.dumps(doc))
    return out


def _both(area_file: Path, whole, path: Path) -> tuple[list[str], list[str], Window | None]:
    """The violations of the file against the whole box and against the window of its lines."""
    area = read_area(area_file)
    lines = read_flown_lines(path, area.grid, area.drone)
    window = verification_context(area, lines, tile_cells=4)
    on_box = [str(v) for v in verify_file(area, path, context=whole)]
    on_window = [str(v) for v in verify_file(area, path, context=window)]
    return on_box, on_window, window.window


def _low(doc):
    for c in doc["features"][0]["geometry"]["coordinates"][1:-1]:
        c[2] = 10.0  # the cruise points, 10 m under the 20 m minimum


def _misreported(doc):
    props = doc["features"][0]["properties"]
    props["dependability"] *= 0.99
    props["flown_link_reliability"] *= 0.99


def _grounded(doc):
    doc["features"][0]["geometry"]["coordinates"][2][2] = 2.0  # a cruise point below level 1: outside the box


def _into_building(doc):
    lon, lat = cell_lonlat(12, 14)  # inside obstacle #2, the first of the window's obstacle table
    doc["features"][0]["geometry"]["coordinates"][2][:2] = [lon, lat]


def _far_tower(doc):
    doc["features"][0]["properties"]["cell_towers"][1] = 0  # the tower at (3, 3): out of the paper's reach


@pytest.mark.parametrize(
    "change",
    [None, _misreported, _low, _grounded, _into_building, _far_tower],
    ids=["ok", "misreported", "low", "grounded", "into-building", "far-tower"],
)
def test_geojson_verdicts_on_the_window_are_the_boxs(written, tmp_path, change):
    area_file, out, whole = written
    path = out / "routes.geojson" if change is None else edited(out / "routes.geojson", tmp_path, change)
    on_box, on_window, window = _both(area_file, whole, path)
    # the building's cell (12, 14) is in tile r3_c3: two cells more
    assert window == (Window(10, 18, 0, 18) if change is _into_building else Window(10, 18, 0, 14))
    assert on_window == on_box
    if change is None:
        assert on_box == []
    else:
        assert on_box  # each edit is caught
    if change is _into_building:
        assert any("enters obstacle #2" in v for v in on_box)  # the box's number, in both
    if change is _far_tower and read_area(area_file).link.model == "paper":  # physical: 5 km reach, it sees it
        assert any("does not see tower 0" in v for v in on_box)  # the box's tower id, in both


def test_plan_into_the_zone_widens_the_window(written, tmp_path):
    area_file, out, whole = written
    lon, lat = cell_lonlat(18, 17)  # in the no-fly zone

    def change(doc):
        for item in doc["mission"]["items"][-2:]:  # the waypoint above the goal and the landing
            item["params"][4:6] = [lat, lon]

    path = edited(out / "plans" / "along-row-12.plan", tmp_path, change)
    on_box, on_window, window = _both(area_file, whole, path)
    assert window == Window(10, 20, 0, 20)  # to the zone's tiles r4_c4
    assert on_window == on_box and any("zone 'zone'" in v for v in on_box)


def test_the_cli_verdicts_are_unchanged(written, capsys):
    area_file, out, _ = written
    files = [out / "routes.geojson", out / "plans" / "along-row-12.plan"]
    assert main(["-q", "verify", str(area_file), *map(str, files)]) == 0
    assert capsys.readouterr().out.splitlines() == [f"{f}: 1 line(s), all hold" for f in files]
