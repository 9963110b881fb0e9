"""A `bvlos route` killed at fixed points of each stage and of the final swap leaves `--out` holding one complete
run, the old or the new, and the next run leaves no temporary folder (the CLI end to end, in subprocesses).

The hook is `bvlos.faults.fault_point`: ``BVLOS_FAULT_AT`` names the point, ``BVLOS_FAULT_SIGNAL`` the
signal the process sends itself there.
"""

from __future__ import annotations

import json
import os
import shutil
import subprocess
import sys
from pathlib import Path

import pytest

from conftest import write_small_area

OLD = [("old-a", (3, 3, 20.0), (13, 3, 20.0)), ("old-b", (13, 3, 20.0), (3, 3, 20.0))]
NEW = [("new-only", (3, 3, 30.0), (13, 3, 30.0))]

#: A stage early and late, every swap point, each signal at least twice; all three signals between the two renames,
#: where the swap is delicate (each case is a planning subprocess of about 12 s: the other stages and signals are the
#: same code path, and tests/test_outdir.py drives every swap point with every signal in a small driver).
CASES = [("stage:read", "SIGINT"), ("stage:pairs", "SIGTERM"), ("writing", "SIGKILL")]
CASES += [("between_renames", s) for s in ("SIGINT", "SIGTERM", "SIGKILL")]
CASES += [("before_swap", "SIGKILL"), ("after_swap", "SIGTERM")]


def _route(area: Path, out: Path, fault: str | None = None, signal: str | None = None) -> int:
    env = {k: v for k, v in os.environ.items() if not k.startswith(("BVLOS_FAULT", "BVLOS_TEST_FAULTS"))}
    if fault:
        env.update(BVLOS_TEST_FAULTS="1", BVLOS_FAULT_AT=fault, BVLOS_FAULT_SIGNAL=signal or "SIGKILL")
    done = subprocess.run(
        [sys.executable, "-m", "bvlos.cli", "-q", "route", str(area), "--out", str(out), "--no-cache"],
        env=env, capture_output=True, text=True, timeout=120, check=False,
    )  # fmt: skip
    return done.returncode


def _run_of(out: Path) -> tuple[set[str], list[str]]:
    files = {p.relative_to(out).as_posix() for p in out.rglob("*") if p.is_file()}
    missions = [f["properties"]["mission"] for f in json.loads((out / "routes.geojson").read_text())["features"]]
    return files, missions


@pytest.fixture(scope="module")
def areas(tmp_path_factory):
    """A complete old run (copied into each case's ``--out``: planned once), the new area file, and the files a
    complete new run writes."""
    root = tmp_path_factory.mktemp("areas")
    old_area, new_area = write_small_area(root / "old", OLD), write_small_area(root / "new", NEW)
    assert _route(old_area, root / "old-run") == 0
    assert _route(new_area, root / "reference") == 0
    return root / "old-run", new_area, _run_of(root / "reference")[0]


@pytest.mark.slow
@pytest.mark.parametrize(("fault", "signal"), CASES)
def test_a_killed_run_leaves_one_complete_run(tmp_path, areas, fault, signal):
    old_run, new_area, new_files = areas
    out = tmp_path / "runs" / "out"
    shutil.copytree(old_run, out)  # the old run, as `bvlos route` left it
    old = _run_of(out)

    code = _route(new_area, out, fault, signal)
    assert code != 0  # stopped
    siblings = sorted(p.name for p in out.parent.iterdir())
    if out.exists():
        files, missions = _run_of(out)
        assert (files, missions) == old or (files == new_files and missions == ["new-only"]), (fault, signal)
    else:  # killed between the two renames: the old run waits beside it and the next run restores it
        assert fault == "between_renames" and signal == "SIGKILL", siblings
        assert ".out.old" in siblings

    assert _route(new_area, out) == 0
    assert _run_of(out)[1] == ["new-only"]
    assert sorted(p.name for p in out.parent.iterdir()) == ["out"]  # no staging, old or lock folder left
