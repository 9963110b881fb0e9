"""Every failure of the command line is one ``bvlos: error:`` line (issue 21): a full disk, paths that are not UTF-8,
a malformed ``--scheduler``, a leftover fault variable, a cruise band left empty by ``ceiling_m``, a stage cache
inside the output folder, and the last resort for what bvlos did not foresee."""

from __future__ import annotations

import os
import shutil
import subprocess
import sys
from pathlib import Path

import pytest

from bvlos.cli import EXIT_INPUT, EXIT_INTERNAL, main
from bvlos.errors import InputError
from bvlos.io.area import read_area
from conftest import OK_MISSION, write_small_area

SRC = str(Path(__file__).resolve().parents[1] / "src")


def _one_error_line(capsys: pytest.CaptureFixture[str]) -> str:
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1, err
    assert err[0].startswith("bvlos: error: "), err
    return err[0]


@pytest.fixture
def small(tmp_path: Path) -> Path:
    return write_small_area(tmp_path / "area", [OK_MISSION])


# ------------------------------------------------------------------------------ the disk fills
@pytest.fixture
def tiny_disk(tmp_path: Path):
    """A 2 MiB tmpfs (needs root and mount(2); skipped otherwise)."""
    if shutil.which("mount") is None or os.geteuid() != 0:
        pytest.skip("a full disk is simulated with a tmpfs, which needs root")
    disk = tmp_path / "disk"
    disk.mkdir()
    done = subprocess.run(
        ["mount", "-t", "tmpfs", "-o", "size=2m", "tmpfs", str(disk)], capture_output=True, check=False
    )
    if done.returncode != 0:
        pytest.skip(f"cannot mount a tmpfs here: {done.stderr.decode().strip()}")
    yield disk
    subprocess.run(["umount", str(disk)], check=False)


def test_a_full_disk_is_one_line_naming_the_folder_and_leaves_nothing(small, tiny_disk, capsys):
    filler = tiny_disk / "filler"
    filler.write_bytes(b"\0" * (shutil.disk_usage(tiny_disk).free - 40_000))  # 40 kB left: less than a run
    out = tiny_disk / "out"
    assert main(["-q", "route", str(small), "--out", str(out), "--no-cache"]) == EXIT_INPUT
    line = _one_error_line(capsys)
    assert f"--out {out}: the disk of {tiny_disk} is full" in line and "MiB free" in line
    assert sorted(p.name for p in tiny_disk.iterdir()) == ["filler"]  # no half-written run, no staging folder


def test_a_full_disk_keeps_the_previous_run(small, tiny_disk, capsys):
    out = tiny_disk / "out"
    assert main(["-q", "route", str(small), "--out", str(out), "--no-cache"]) == 0
    before = {p.relative_to(out): p.read_bytes() for p in out.rglob("*") if p.is_file()}
    used = sum(len(b) for b in before.values())
    free = shutil.disk_usage(tiny_disk).free
    (tiny_disk / "filler").write_bytes(b"\0" * max(0, free - used // 2))  # room for half a run
    capsys.readouterr()
    assert main(["-q", "route", str(small), "--out", str(out), "--no-cache"]) == EXIT_INPUT
    assert "is full" in _one_error_line(capsys)
    assert {p.relative_to(out): p.read_bytes() for p in out.rglob("*") if p.is_file()} == before


# ------------------------------------------------------------------------------ names and addresses
def test_a_path_that_is_not_utf8_is_refused_before_any_work(small, tmp_path, capsys):
    bad = os.fsdecode(os.fsencode(str(tmp_path)) + b"/area-\xff.toml")
    shutil.copy(small, bad)
    out = tmp_path / "out"
    assert main(["-q", "route", bad, "--out", str(out), "--no-cache"]) == EXIT_INPUT
    line = _one_error_line(capsys)
    assert "argument 3" in line and "\\xff" in line and "is not valid UTF-8" in line
    assert not out.exists()


def test_a_cache_folder_that_is_not_utf8_is_refused(small, tmp_path, capsys, monkeypatch):
    monkeypatch.setenv("BVLOS_STAGE_CACHE", os.fsdecode(os.fsencode(str(tmp_path)) + b"/c\xfe"))
    assert main(["info", str(small)]) == EXIT_INPUT
    assert "$BVLOS_STAGE_CACHE" in _one_error_line(capsys)


@pytest.mark.parametrize(
    ("address", "why"),
    [("garbage", "missing port"), ("tcp://::1", "brackets"), ("tcp://host:99999", "outside 1..65535")],
)
def test_a_malformed_scheduler_address_is_refused_before_planning(small, tmp_path, capsys, address, why):
    pytest.importorskip("distributed")
    out = tmp_path / "batch"
    assert main(["-q", "batch", str(small), "--scheduler", address, "--out", str(out)]) == EXIT_INPUT
    line = _one_error_line(capsys)
    assert f"--scheduler {address!r}" in line and why in line and "tcp://host:8786" in line
    assert not out.exists()


# ------------------------------------------------------------------------------ leftover fault variables
def test_a_leftover_fault_variable_does_nothing_without_the_switch(small, tmp_path):
    env = {k: v for k, v in os.environ.items() if not k.startswith(("BVLOS_FAULT", "BVLOS_TEST_FAULTS"))}
    env.update(BVLOS_FAULT_AT="stage:read", BVLOS_FAULT_SIGNAL="SIGKILL", PYTHONPATH=SRC)
    out = tmp_path / "out"
    done = subprocess.run(
        [sys.executable, "-m", "bvlos.cli", "-q", "route", str(small), "--out", str(out), "--no-cache"],
        env=env, capture_output=True, text=True, timeout=300, check=False,
    )  # fmt: skip
    assert done.returncode == 0, done.stderr
    assert (out / "routes.geojson").is_file()
    env["BVLOS_TEST_FAULTS"] = "1"  # the switch: the same variable now stops the run where it says
    done = subprocess.run(
        [sys.executable, "-m", "bvlos.cli", "-q", "route", str(small), "--out", str(tmp_path / "o2"), "--no-cache"],
        env=env, capture_output=True, text=True, timeout=300, check=False,
    )  # fmt: skip
    assert done.returncode == -9


# ------------------------------------------------------------------------------ messages that name the keys
def test_a_ceiling_below_the_minimum_altitude_names_both_keys(tmp_path):
    area = write_small_area(tmp_path / "a", [OK_MISSION], extra="[flight]\npreset = 'operational'\n")
    # the small area's ceiling is 40 m: 40 - 5 m margin = 35 m >= 30 m: flyable; 30 m is not
    read_area(area)
    area.write_text(area.read_text().replace("ceiling_m = 40", "ceiling_m = 30"))
    with pytest.raises(
        InputError, match=r"ceiling_m.*cruise band is empty.*ceiling_margin_m = 5 m.*min_altitude_m = 30"
    ):
        read_area(area)
    area.write_text(area.read_text().replace("[flight]", "[flight]\nmin_altitude_m = 20"))
    read_area(area)  # 30 - 5 = 25 m holds level 2 (20 m)


def test_the_paper_preset_always_has_a_cruise_band(tmp_path):
    area = write_small_area(tmp_path / "a", [OK_MISSION])
    area.write_text(area.read_text().replace("ceiling_m = 40", "ceiling_m = 10"))
    assert read_area(area).grid.levels == 1


def test_a_cache_inside_the_output_folder_is_refused_before_planning(small, tmp_path, capsys):
    out = tmp_path / "out"
    assert main(["-q", "route", str(small), "--out", str(out), "--cache", str(out / "cache")]) == EXIT_INPUT
    line = _one_error_line(capsys)
    assert line.startswith(f"bvlos: error: --cache {out / 'cache'} lies inside the output folder {out}")
    assert not out.exists()


def test_a_batch_area_whose_folder_holds_the_cache_is_that_areas_error(tmp_path, capsys):
    area = write_small_area(tmp_path / "a", [OK_MISSION])
    area.write_text(area.read_text().replace('name = "small"', 'name = "cache"'))
    batch = tmp_path / "batch"
    cache = batch / "cache" / "stages"
    assert main(["-q", "batch", str(area), "--out", str(batch), "--workers", "1", "--cache", str(cache)]) == 1
    summary = (batch / "batch_summary.csv").read_text()
    assert "holds the stage cache" in summary and not (batch / "cache").exists()


# ------------------------------------------------------------------------------ the last resort
def test_an_unforeseen_error_is_one_line_and_its_traceback_under_verbose(small, monkeypatch, capsys, caplog):
    def broken(*args, **kwargs):
        raise ZeroDivisionError("a bug")

    monkeypatch.setattr("bvlos.cli.area_estimate", broken)
    assert main(["info", str(small)]) == EXIT_INTERNAL
    err = capsys.readouterr().err.strip().splitlines()
    assert err == [
        "bvlos: internal error: ZeroDivisionError: a bug (a bug in bvlos; please report it with the command and, from "
        "-v, the traceback)"
    ]
    assert not [r for r in caplog.records if r.exc_info]
    assert main(["-v", "info", str(small)]) == EXIT_INTERNAL
    assert [r.exc_info[0] for r in caplog.records if r.exc_info] == [ZeroDivisionError]


@pytest.mark.parametrize(
    ("error", "words"),
    [(RecursionError(), "nested too deeply"), (MemoryError(), "out of memory"), (OSError(28, "No space"), "No space")],
)
def test_environment_errors_are_one_line(small, monkeypatch, capsys, error, words):
    def raising(*args, **kwargs):
        raise error

    monkeypatch.setattr("bvlos.cli.area_estimate", raising)
    assert main(["info", str(small)]) == EXIT_INPUT
    assert words in _one_error_line(capsys)
