"""Batches split below the area: the missions of an area with several starts as Dask tasks of their own over the cached
stages (byte-identical to the serial run), progress and the dashboard link of ``bvlos batch --workers 2``, and
``bvlos route`` on the stage cache."""

from __future__ import annotations

import csv
import json
import re
import subprocess
import sys
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import pytest

import bvlos
from bvlos.cli import main
from bvlos.workflow.area_plan import build_plan_stages, plan_missions, start_groups
from bvlos.workflow.batch import bundle, plan_batch
from bvlos.workflow.cache import CACHED_STAGES
from bvlos.workflow.outcomes import SUMMARY_NAME, TIMING_COLUMNS
from conftest import OK_MISSION, cell_lonlat, output_files, write_small_area

# three distinct starts, the fourth mission shares the first's: three searches, four missions
MISSIONS = [
    OK_MISSION,
    ("back", (12, 3, 20.0), (4, 3, 30.0)),
    ("from-8", (8, 3, 30.0), (13, 4, 20.0)),
    ("shared-start", (3, 3, 20.0), (8, 6, 30.0)),
]


def summary(folder: Path) -> list[dict[str, str]]:
    with open(folder / SUMMARY_NAME, newline="") as f:
        return [{k: v for k, v in r.items() if k not in TIMING_COLUMNS} for r in csv.DictReader(f)]


@pytest.fixture(scope="module")
def dask_cluster() -> Iterator[Any]:
    """A LocalCluster of 2 worker processes (as tests/test_batch.py's, for the same reasons)."""
    distributed = pytest.importorskip("distributed")
    with distributed.LocalCluster(
        n_workers=2, threads_per_worker=1, processes=True, dashboard_address=":0", memory_limit="1GiB"
    ) as cluster:
        yield cluster


def test_start_groups_and_plan_missions_apart_equal_the_whole(tmp_path: Path) -> None:
    stages = build_plan_stages(write_small_area(tmp_path, MISSIONS))
    assert start_groups(stages) == [(0, 3), (1,), (2,)]
    whole = plan_missions(stages)
    apart = {i: r for g in start_groups(stages) for i, r in zip(g, plan_missions(stages, g), strict=True)}
    for i, r in enumerate(whole):  # the same route, figure for figure, whether solved alone or with all
        other = apart[i]
        assert r.route is not None and other.route is not None and other.mission == r.mission
        assert other.route.cells.tolist() == r.route.cells.tolist() and other.route.cost == r.route.cost
        assert other.flown is not None and r.flown is not None
        assert other.flown.points.tolist() == r.flown.points.tolist()
    assert [r.status for r in whole] == ["ok"] * 4
    with pytest.raises(ValueError, match="mission index 4 out of range for 4 missions"):
        plan_missions(stages, [4])


def test_bundles_hold_whole_start_groups_in_order() -> None:
    groups = [(0, 3), (1,), (2,), (4,), (5,)]
    assert bundle(groups, 2) == [(0, 3, 1, 2), (4, 5)]
    assert bundle(groups, 4) == [(0, 3, 1), (2,), (4,), (5,)]
    assert bundle(groups, 9) == [(0, 3), (1,), (2,), (4,), (5,)]
    assert bundle(groups, 0) == [(0, 3, 1, 2, 4, 5)]


def test_missions_as_dask_tasks_equal_the_serial_run_file_for_file(tmp_path: Path, dask_cluster: Any) -> None:
    from distributed import Client

    area = write_small_area(tmp_path / "area", MISSIONS)
    serial = plan_batch([area], tmp_path / "serial", write=bvlos.write_outputs, workers=1)
    tasks: list[str] = []
    with Client(dask_cluster) as client:
        on_dask = plan_batch(
            [area], tmp_path / "dask", write=bvlos.write_outputs, scheduler=client, cache=tmp_path / "cache",
            mission_tasks=True, on_task=lambda description, done, submitted: tasks.append(description),
        )  # fmt: skip
    assert serial.areas[0].mission_tasks == 0
    assert on_dask.areas[0].mission_tasks == 3  # one task per start
    # the prepare task, three start groups, the writer
    assert tasks[0] == "small: stages built or reused, 3 starts in 3 tasks"
    assert sorted(tasks[1:4]) == [
        "small: missions 0, 3 (1 start)", "small: missions 1 (1 start)", "small: missions 2 (1 start)",
    ]  # fmt: skip
    assert tasks[4:] == ["small: ok"]
    assert output_files(tmp_path / "dask", skip=(SUMMARY_NAME,)) == output_files(
        tmp_path / "serial", skip=(SUMMARY_NAME,)
    )
    rows = summary(tmp_path / "dask")
    assert rows == summary(tmp_path / "serial")
    assert [(r["mission"], r["status"]) for r in rows] == [(m[0], "ok") for m in MISSIONS]
    # the writer reports the stages as its area's first task found them: all built in a fresh cache
    manifest = json.loads((tmp_path / "dask" / "small" / "manifest.json").read_text())
    assert manifest["run"]["cache"]["stages"] == dict.fromkeys(CACHED_STAGES, "built")


def test_without_a_cache_when_asked_not_to_or_too_small_the_area_is_one_task(tmp_path: Path, dask_cluster: Any) -> None:
    from distributed import Client

    area = write_small_area(tmp_path / "area", MISSIONS)
    with Client(dask_cluster) as client:
        no_cache = plan_batch([area], tmp_path / "a", write=bvlos.write_outputs, scheduler=client, mission_tasks=True)
        asked = plan_batch([area], tmp_path / "b", write=bvlos.write_outputs, scheduler=client,
                           cache=tmp_path / "cache", mission_tasks=False)  # fmt: skip
        # by default: 3 starts x 1,600 cubes is far below MIN_SEARCH_WORK
        small = plan_batch([area], tmp_path / "c", write=bvlos.write_outputs, scheduler=client, cache=tmp_path / "c2")
    assert [r.areas[0].mission_tasks for r in (no_cache, asked, small)] == [0, 0, 0]
    assert output_files(tmp_path / "a", skip=(SUMMARY_NAME,)) == output_files(tmp_path / "b", skip=(SUMMARY_NAME,))


def test_batch_with_two_workers_prints_the_dashboard_and_task_progress(tmp_path: Path) -> None:
    pytest.importorskip("distributed")
    pytest.importorskip("bokeh")
    area = write_small_area(tmp_path / "area", MISSIONS[:3])
    done = subprocess.run(  # a program of its own, as a user runs it: what reaches its stderr
        [sys.executable, "-m", "bvlos.cli", "batch", str(area), "--out", str(tmp_path / "dask"), "--workers", "2",
         "--mission-tasks"],
        capture_output=True, text=True, check=False,
    )  # fmt: skip
    assert done.returncode == 0, done.stderr
    err = done.stderr
    assert re.search(
        r"batch: local Dask cluster of 2 workers, .*; dashboard http://127\.0\.0\.1:\d+/status$", err, re.M
    )
    assert "Dask task 1/1 done: small: stages built or reused, 3 starts in 3 tasks" in err
    assert err.count("(1 start)") == 3 and "Dask task 5/5 done: small: ok" in err
    assert re.search(r"\[1/1\] small: ok in [0-9.]+ s, 3 mission tasks$", err, re.M)
    assert main(["-q", "batch", str(area), "--out", str(tmp_path / "serial"), "--workers", "1", "--no-cache"]) == 0
    skip = (SUMMARY_NAME,)
    assert output_files(tmp_path / "dask", skip=skip) == output_files(tmp_path / "serial", skip=skip)


def test_route_reuses_the_stages_after_a_mission_change(
    tmp_path: Path, caplog: pytest.LogCaptureFixture, _own_stage_cache: Path
) -> None:
    area = write_small_area(tmp_path / "area", MISSIONS[:2])
    assert main(["-v", "route", str(area), "--out", str(tmp_path / "first")]) == 0
    assert "reused nothing (all built)" in caplog.text
    assert (_own_stage_cache / "pairs").is_dir()  # the default cache: $BVLOS_STAGE_CACHE, this test's own
    s, g = cell_lonlat(12, 4), cell_lonlat(8, 6)
    text = area.read_text().split("[[missions]]")
    text[-1] = f'\nname = "changed"\nstart = [{s[0]:.8f}, {s[1]:.8f}, 20.0]\ngoal = [{g[0]:.8f}, {g[1]:.8f}, 30.0]\n'
    area.write_text("[[missions]]".join(text))
    caplog.clear()
    assert main(["-v", "route", str(area), "--out", str(tmp_path / "second")]) == 0
    err = caplog.text
    assert f"stage cache {_own_stage_cache}: reused {', '.join(CACHED_STAGES)}" in err
    assert "cache: layers.base reused" in err and "cache: pairs reused" in err
    manifest = json.loads((tmp_path / "second" / "manifest.json").read_text())
    assert manifest["run"]["cache"]["stages"] == dict.fromkeys(CACHED_STAGES, "reused")
    other = tmp_path / "other-cache"
    assert main(["-q", "route", str(area), "--out", str(tmp_path / "fresh"), "--no-cache", "--cache", str(other)]) == 0
    assert not other.exists()
    assert json.loads((tmp_path / "fresh" / "manifest.json").read_text())["run"]["cache"]["stages"] is None
    assert output_files(tmp_path / "second") == output_files(tmp_path / "fresh")
    routes = json.loads((tmp_path / "second" / "routes.geojson").read_text())
    assert [f["properties"]["mission"] for f in routes["features"]] == ["along-row-3", "changed"]


def test_cached_layers_of_a_risk_budget_equal_the_fresh_ones(tmp_path: Path) -> None:
    """The budget blocks free cubes only: none in a no-fly zone, also when the layers come in two cached stages."""
    area = write_small_area(tmp_path / "a", [OK_MISSION], extra="[risk]\n")
    fresh = bvlos.plan_area(area).layers
    cached = bvlos.plan_area(area, cache=tmp_path / "cache").layers
    reused = bvlos.plan_area(area, cache=tmp_path / "cache").layers
    assert fresh.risk_blocked is not None and fresh.risk_blocked.any() and not (fresh.risk_blocked & fresh.nofly).any()
    for layers in (cached, reused):
        assert layers.risk_blocked is not None
        assert (
            layers.risk_blocked.tolist() == fresh.risk_blocked.tolist() and layers.free.tolist() == fresh.free.tolist()
        )


def test_a_reused_stage_warns_again_as_its_build_did(tmp_path: Path) -> None:
    from bvlos.errors import RowsDroppedWarning

    area = write_small_area(tmp_path / "a", [OK_MISSION])
    towers = area.parent / "towers.csv"
    towers.write_text(towers.read_text() + "LTE,244,91,1,999,0,,,1000,5,1,1600000000,1600000000,0\n")  # no position
    with pytest.warns(RowsDroppedWarning) as built:
        first = bvlos.plan_area(area, cache=tmp_path / "cache")
    with pytest.warns(RowsDroppedWarning) as reused:
        second = bvlos.plan_area(area, cache=tmp_path / "cache")
    assert not any(first.cache_hits.values()) and all(second.cache_hits.values())
    assert [(w.category, str(w.message)) for w in reused] == [(w.category, str(w.message)) for w in built]
