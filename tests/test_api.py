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


def test_searches_of_different_starts_in_threads_equal_the_serial_ones(tmp_path):
    """solve_missions with 2 threads gives the routes of 1 thread, in mission order."""
    from bvlos.workflow.missions import build_area_pairs, build_area_search, check_missions, solve_missions
    from conftest import write_small_area

    missions = [
        ("a", (3, 3, 20.0), (13, 3, 20.0)), ("b", (13, 3, 20.0), (3, 4, 20.0)), ("c", (8, 3, 20.0), (2, 2, 30.0)),
        ("d", (3, 3, 20.0), (8, 4, 20.0)), ("e", (4, 2, 20.0), (12, 4, 30.0)),
    ]  # fmt: skip
    area = bvlos.read_area(write_small_area(tmp_path, missions))
    inputs = bvlos.read_inputs(area)
    layers, towers = bvlos.build_layers(area, inputs), bvlos.build_towers(area, inputs)
    ends = check_missions(area, layers)
    search = build_area_search(area, layers, build_area_pairs(area, layers, towers))
    done: list[int] = []
    serial = solve_missions(area, search, ends, workers=1)
    threaded = solve_missions(area, search, ends, workers=2, progress=done.append)
    assert [r.mission.name for r in threaded] == ["a", "b", "c", "d", "e"]
    assert sorted(done) == done and done[-1] == 5 and len(done) == 4  # 4 starts: a and d share one search
    for a, b in zip(serial, threaded, strict=True):
        assert a.reason == b.reason and (a.route is None) == (b.route is None)
        if a.route is not None:
            assert a.route.cells.tolist() == b.route.cells.tolist() and a.route.weighted_cost == b.route.weighted_cost
    assert sum(r.route is not None for r in serial) >= 4
    with pytest.raises(ValueError, match="workers must be at least 1, not 0"):
        solve_missions(area, search, ends, workers=0)
