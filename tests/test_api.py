"""The package face: plan the embedded Helsinki area and write it with ``bvlos`` alone."""

from __future__ import annotations

import json
from pathlib import Path

import pytest

import bvlos

ROOT = Path(__file__).resolve().parents[1]
HELSINKI = ROOT / "pipeline" / "areas" / "helsinki.toml"


def test_face_exports_the_documented_names():
    names = "read_area plan_area AreaPlan Area Grid write_outputs solve_route build_layers build_towers"
    errors = "BvlosError InputError NoRouteError DataWarning"
    for name in f"{names} {errors}".split():
        assert name in bvlos.__all__ and hasattr(bvlos, name), name
    assert len(set(bvlos.__all__)) == len(bvlos.__all__)


def test_plan_area_and_write_outputs(tmp_path):
    plan = bvlos.plan_area(HELSINKI)  # a path is read with read_area
    assert isinstance(plan, bvlos.AreaPlan) and isinstance(plan.grid, bvlos.Grid)
    assert plan.area.name == "helsinki" and plan.all_routed
    assert [r.status for r in plan.results] == ["ok"] * len(plan.area.missions)
    assert plan.coverage.link.shape == plan.grid.shape3d == plan.layers.free.shape
    assert set(plan.timings) == {"read", "layers", "towers", "pairs", "graph", "search", "fly"}
    # the same area as an Area object gives the same routes
    again = bvlos.plan_area(bvlos.read_area(HELSINKI))
    assert [r.route.dependability for r in again.results] == [r.route.dependability for r in plan.results]

    written = bvlos.write_outputs(plan, tmp_path / "out")
    names = {p.relative_to(tmp_path / "out").as_posix() for p in written}
    assert {"routes.geojson", "towers.geojson", "layers/coverage.tif", "layers/free.tif"} <= names
    features = json.loads((tmp_path / "out" / "routes.geojson").read_text())["features"]
    assert [f["properties"]["mission"] for f in features] == [m.name for m in plan.area.missions]


def test_bad_area_file_is_an_input_error(tmp_path):
    bad = tmp_path / "bad.toml"
    bad.write_text('name = "x"\n')
    with pytest.raises(bvlos.InputError, match=r"bad\.toml: key 'cell_size_m': is required"):
        bvlos.plan_area(bad)
