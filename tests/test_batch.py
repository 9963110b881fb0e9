"""Batch runs: serial and Dask give the same files, failures are reported and never stop the others, areas are
placed by their memory estimates, and the command line's exit statuses."""

from __future__ import annotations

import csv
import shutil
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import pytest

import bvlos
from bvlos.cli import main
from bvlos.workflow import batch
from bvlos.workflow.batch import plan_batch
from bvlos.workflow.cache import CACHED_STAGES
from bvlos.workflow.estimate import memory_estimate
from bvlos.workflow.outcomes import SUMMARY_NAME, TIMING_COLUMNS
from bvlos.workflow.placement import MemoryPlanner, local_cluster_size
from conftest import OK_MISSION, cell_lonlat, output_files, write_small_area

NO_TOWER_MISSION = ("from-the-corner", (19, 0, 20.0), (13, 3, 20.0))  # (19, 0) sees no tower: no_route


def make_areas(folder: Path, names: list[str]) -> list[Path]:
    """Small areas named ``names``, each with two missions, the last with a different goal per area."""
    out = []
    for i, name in enumerate(names):
        path = write_small_area(folder / name, [OK_MISSION, ("second", (3, 3, 20.0), (8 + i, 3, 30.0))])
        path.write_text(path.read_text().replace('name = "small"', f'name = "{name}"'))
        out.append(path)
    return out


def files_of(folder: Path) -> dict[str, bytes]:
    return output_files(folder, skip=(SUMMARY_NAME,))


def summary(folder: Path, *, timings: bool = False) -> list[dict[str, str]]:
    with open(folder / SUMMARY_NAME, newline="") as f:
        rows = list(csv.DictReader(f))
    return [{k: v for k, v in r.items() if timings or k not in TIMING_COLUMNS} for r in rows]


@pytest.fixture(scope="module")
def dask_cluster() -> Iterator[Any]:
    """A LocalCluster of 2 worker processes, shared by the Dask tests of this module (about 5 s to start).

    Processes, not threads: worker threads of one process race on ``warnings.catch_warnings`` (rasterio suppresses
    its ``NotGeoreferencedWarning`` that way), which under pytest's ``error`` filter fails an area now and then.
    ``dashboard_address=":0"``, not None: the scheduler's HTTP server listens whatever it is given, on port 8787
    for None, and warns (an error here) when another cluster on the machine holds that port.
    """
    distributed = pytest.importorskip("distributed")
    with distributed.LocalCluster(
        n_workers=2, threads_per_worker=1, processes=True, dashboard_address=":0", memory_limit="1GiB"
    ) as cluster:
        yield cluster


def test_dask_equals_serial_file_for_file(tmp_path: Path, dask_cluster: Any) -> None:
    from distributed import Client

    areas = make_areas(tmp_path / "areas", ["alpha", "beta", "gamma"])
    serial = plan_batch(areas, tmp_path / "serial", write=bvlos.write_outputs, workers=1)
    with Client(dask_cluster) as client:
        on_dask = plan_batch(areas, tmp_path / "dask", write=bvlos.write_outputs, scheduler=client)
    assert serial.executor == "serial" and on_dask.executor == f"dask {dask_cluster.scheduler_address}"
    assert sorted({p.split("/")[0] for p in files_of(tmp_path / "serial")}) == ["alpha", "beta", "gamma"]
    assert files_of(tmp_path / "dask") == files_of(tmp_path / "serial")
    assert summary(tmp_path / "dask") == summary(tmp_path / "serial")
    assert [r["status"] for r in summary(tmp_path / "serial")] == ["ok"] * 6
    assert serial.all_ok and on_dask.all_ok


def test_the_cli_on_a_running_scheduler(tmp_path: Path, dask_cluster: Any, capsys: pytest.CaptureFixture[str]) -> None:
    areas = make_areas(tmp_path / "areas", ["alpha", "beta"])
    address = dask_cluster.scheduler_address
    args = ["-q", "batch", *map(str, areas), "--out", str(tmp_path / "dask"), "--cache", str(tmp_path / "cache")]
    assert main([*args, "--scheduler", address]) == 0
    assert main(["-q", "batch", *map(str, areas), "--out", str(tmp_path / "serial"), "--workers", "1"]) == 0
    assert files_of(tmp_path / "dask") == files_of(tmp_path / "serial")
    out = capsys.readouterr().out
    assert f"2 area(s): 4 ok; summary {tmp_path / 'dask' / SUMMARY_NAME} (dask {address})" in out
    assert main([*args, "--scheduler", address]) == 0  # the workers reuse what they stored
    assert {r["reused"] for r in summary(tmp_path / "dask")} == {" ".join(CACHED_STAGES)}


def test_without_dask_the_batch_runs_serially_with_the_same_files(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    areas = make_areas(tmp_path / "areas", ["alpha", "beta"])
    plan_batch(areas, tmp_path / "one", write=bvlos.write_outputs, workers=1)
    monkeypatch.setattr(batch, "dask_available", lambda: False)
    result = plan_batch(areas, tmp_path / "two", write=bvlos.write_outputs, workers=2)
    assert result.executor == "serial"
    assert files_of(tmp_path / "two") == files_of(tmp_path / "one")
    assert summary(tmp_path / "two") == summary(tmp_path / "one")


def test_a_failing_area_does_not_stop_the_others(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    good, missing, empty, twin = make_areas(tmp_path / "areas", ["good", "missing", "empty", "twin"])
    (missing.parent / "towers.csv").unlink()  # read_area fails: the file does not exist
    (empty.parent / "towers.csv").write_text("radio,mcc,net,area,cell,unit,lon,lat\n")  # planning fails: no tower rows
    twin.write_text(twin.read_text().replace('name = "twin"', 'name = "good"'))  # two areas, one folder
    no_route = write_small_area(tmp_path / "areas" / "lost", [NO_TOWER_MISSION, OK_MISSION])
    files = [good, missing, empty, twin, no_route]
    assert main(["batch", *map(str, files), "--out", str(tmp_path / "out"), "--workers", "1", "--no-cache"]) == 1
    rows = summary(tmp_path / "out")
    by = [(r["area"], r["mission"], r["status"]) for r in rows]
    assert by == [
        ("good", "along-row-3", "ok"), ("good", "second", "ok"),
        ("", "", "error"),
        ("empty", "", "error"),
        ("good", "", "error"),
        ("small", "from-the-corner", "no_route"), ("small", "along-row-3", "ok"),
    ]  # fmt: skip
    assert rows[2]["area_file"] == str(missing)
    assert (
        rows[2]["reason"] == f"{missing}: key 'sources.towers[0]': file {missing.parent / 'towers.csv'} does not exist"
    )
    assert rows[3]["reason"].startswith(f"{empty}: sources.towers (") and "hold no tower rows" in rows[3]["reason"]
    assert rows[4]["reason"] == f"{twin}: name 'good' is already that of {good}; rename the area"
    assert rows[5]["reason"] == "no tower is visible from the start cell"
    assert sorted(p.name for p in (tmp_path / "out").iterdir() if not p.name.startswith(".")) == [
        SUMMARY_NAME, "good", "small",
    ]  # fmt: skip
    table = capsys.readouterr().out
    assert "5 area(s): 3 ok, 1 no_route, 3 error" in table
    assert f"file {missing.parent / 'towers.csv'} does not exist" in table


def test_a_second_batch_after_a_mission_change_reuses_layers_and_pairs(tmp_path: Path) -> None:
    (area,) = make_areas(tmp_path / "areas", ["alpha"])
    cache = tmp_path / "cache"
    assert main(["-q", "batch", str(area), "--out", str(tmp_path / "first"), "--cache", str(cache)]) == 0
    assert summary(tmp_path / "first")[0]["reused"] == ""
    s, g = cell_lonlat(12, 3), cell_lonlat(8, 6)
    text = area.read_text().split("[[missions]]")
    text[-1] = f'\nname = "second"\nstart = [{s[0]:.8f}, {s[1]:.8f}, 20.0]\ngoal = [{g[0]:.8f}, {g[1]:.8f}, 30.0]\n'
    area.write_text("[[missions]]".join(text))
    assert main(["-q", "batch", str(area), "--out", str(tmp_path / "second"), "--cache", str(cache)]) == 0
    assert main(["-q", "batch", str(area), "--out", str(tmp_path / "fresh"), "--no-cache"]) == 0
    reused = summary(tmp_path / "second")[0]["reused"].split()
    assert {"read.sources", "read.zones", "layers.base", "layers.nofly", "towers", "pairs"} <= set(reused)
    assert files_of(tmp_path / "second") == files_of(tmp_path / "fresh")
    assert [{k: v for k, v in r.items() if k != "reused"} for r in summary(tmp_path / "second")] == [
        {k: v for k, v in r.items() if k != "reused"} for r in summary(tmp_path / "fresh")
    ]
    assert not (tmp_path / "fresh" / "cache").exists() and (cache / "pairs").is_dir()


@pytest.mark.parametrize(
    ("args", "message"),
    [
        (["--workers", "0"], "0 is not in the range x>=1"),
        (["--workers", "2", "--scheduler", "tcp://127.0.0.1:1"], "--workers and --scheduler exclude each other"),
        (["--frobnicate"], "No such option '--frobnicate'"),
    ],
)
def test_a_bad_command_line_exits_2(
    tmp_path: Path, args: list[str], message: str, capsys: pytest.CaptureFixture[str]
) -> None:
    (area,) = make_areas(tmp_path / "areas", ["alpha"])
    assert main(["batch", str(area), "--out", str(tmp_path / "out"), *args]) == 2
    assert message in capsys.readouterr().err
    assert not (tmp_path / "out").exists()


def test_batch_needs_an_area_file(capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["batch"]) == 2
    assert "Missing argument 'AREA_FILES...'" in capsys.readouterr().err


def test_memory_estimate_of_the_small_area(tmp_path: Path) -> None:
    area = bvlos.read_area(write_small_area(tmp_path, [OK_MISSION]))
    # 20 x 20 x 4 = 1,600 cubes and 400 ground cells under the paper preset: the estimator's 320 MiB fixed,
    # 52 B per cube and 100 B per ground cell, 4 pairs per cube at 48 B per pair, and one search (one start)
    # of 24 B per vertex over the 1,600 cubes and 6,400 pairs
    assert memory_estimate(area) == 320 * 2**20 + 1_600 * 52 + 400 * 100 + 6_400 * 48 + 8_000 * 24


def test_two_large_areas_never_run_at_once_on_one_machine() -> None:
    planner = MemoryPlanner({"m": (1000, 4)})
    assert planner.place(600) == "m"
    planner.start("m", 600)
    assert planner.place(600) is None  # the second large area waits
    assert planner.place(300) == "m"  # a small one fills in beside it
    planner.start("m", 300)
    assert planner.place(200) is None  # 600 + 300 + 200 > 1000
    planner.finish("m", 600)
    assert planner.place(600) == "m"


def test_the_planner_fills_slots_and_picks_the_machine_with_room() -> None:
    planner = MemoryPlanner({"a": (1000, 1), "b": (2000, 1)})
    assert planner.place(100) == "b"
    planner.start("b", 100)
    assert planner.place(100) == "a"  # b has no free slot
    planner.start("a", 100)
    assert planner.place(1) is None


def test_an_area_larger_than_every_machine_runs_alone_on_the_largest() -> None:
    planner = MemoryPlanner({"a": (1000, 2), "b": (500, 2)})
    planner.start("a", 10)
    assert planner.place(5000) is None  # a is busy
    planner.finish("a", 10)
    assert planner.place(5000) == "a"
    planner.start("a", 5000)
    assert planner.place(10) == "b"  # the others go elsewhere meanwhile


def test_local_cluster_size() -> None:
    gib = 2**30
    # 10 GiB machine: an 8 GiB budget; 2 workers of 4 GiB when the areas are small
    assert local_cluster_size([gib // 10] * 5, 2, 10 * gib, 8) == (2, 4 * gib)
    # the largest area (3 GiB) needs 4.5 GiB, more than 8/4 = 2 GiB
    assert local_cluster_size([3 * gib, gib], 4, 10 * gib, 8) == (2, int(4.5 * gib))
    # default: one worker per core, at most one per area; never more than the budget per worker
    assert local_cluster_size([7 * gib], None, 10 * gib, 8) == (1, 8 * gib)


def test_an_unreadable_area_file_is_an_error_row(tmp_path: Path) -> None:
    (good,) = make_areas(tmp_path / "areas", ["alpha"])
    bad = tmp_path / "bad.toml"
    bad.write_text("name = \n")
    result = plan_batch([good, bad], tmp_path / "out", write=bvlos.write_outputs, workers=1)
    assert [a.status for a in result.areas] == ["ok", "error"]
    assert result.areas[1].reason is not None and result.areas[1].reason.startswith(f"{bad}: not valid TOML")
    assert not result.all_ok
    shutil.rmtree(tmp_path / "out")
