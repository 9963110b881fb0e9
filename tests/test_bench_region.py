"""The region benchmark's files (pipeline/bench_region.py) are area files bvlos reads as a user's: at scale 0.05
(a 2 x 1.5 km box, two town centres), the buildings, the LTE filter and the mission ends as the page says."""

from __future__ import annotations

import sys
from pathlib import Path

import numpy as np
import pytest

from bvlos.io.area import read_area
from bvlos.workflow.inputs import read_inputs
from bvlos.workflow.layers import build_layers, build_towers

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "pipeline"))

import bench_region  # noqa: E402


@pytest.mark.realdata
def test_the_region_files_read_as_an_area(tmp_path: Path, real_data: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setenv("BVLOS_REAL_DATA", str(real_data))
    info = bench_region.write_region(tmp_path, scale=0.05, towns=2)
    assert info["cells"] == [200, 150, 12]
    assert info["bounds"] == [381000.0, 6680250.0, 383000.0, 6681750.0]  # about the region's centre (382000, 6681000)
    shares = info["built_share"]
    assert isinstance(shares, dict) and 0.19 <= shares["town"] <= 0.23 and 0.002 <= shares["elsewhere"] <= 0.004
    for name, missions in (("region.toml", 1), ("region-ten.toml", 10)):
        area = read_area(tmp_path / name)
        assert area.grid.shape3d == (12, 150, 200) and len(area.missions) == missions
        assert area.link.model == "physical" and area.flight.horizontal_clearance_m == 5.0  # the operational preset
    area = read_area(tmp_path / "region.toml")
    inputs = read_inputs(area)
    assert inputs.buildings is not None and len(inputs.buildings) == info["buildings"]
    assert inputs.buildings["height"].between(5.0, 60.0).all()
    towers = build_towers(area, inputs)
    assert len(towers) > 100  # the real LTE cells within reach of the box
    layers = build_layers(area, inputs)
    ((sc, sr), (gc, gr)) = (
        area.grid.cell_of(*area.grid.from_lonlat(*m[:2])) for m in (area.missions[0].start, area.missions[0].goal)
    )
    for col, row in ((int(sc), int(sr)), (int(gc), int(gr))):
        assert not np.any(layers.clear_obstacles[max(0, row - 1) : row + 2, max(0, col - 1) : col + 2])
