"""The output folder holds exactly one complete run, old or new: faults, locks, bad paths, symlinks, file stems.

The fault tests run a small driver (``DRIVER``) as a subprocess that writes a run through ``staged_output`` and
is stopped by ``fault_point`` at each point with SIGINT, SIGTERM and SIGKILL. A run ``R`` with ``n`` files holds
``routes.geojson``, ``layers/l{i}.tif`` and ``plans/p{i}.plan`` for ``i < n`` and the marker; every file but the
marker reads ``run=R file=<path>``, so a mix of two runs shows in the file list or in the contents.

The hashes expected of the stems were computed outside Python: ``printf '%s' NAME | sha256sum | cut -c1-10``.
"""

from __future__ import annotations

import errno
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

from bvlos.errors import InputError
from bvlos.export import outdir
from bvlos.export.outdir import (
    MARKER,
    SignalInterrupt,
    fault_point,
    safe_file_stem,
    staged_output,
    terminate_as_interrupt,
    unique_stems,
)

SRC = str(Path(outdir.__file__).resolve().parents[2])

DRIVER = """\
import sys
from pathlib import Path

from bvlos.errors import InputError
from bvlos.export.outdir import fault_point, staged_output, terminate_as_interrupt

out, run_id, n = Path(sys.argv[1]), sys.argv[2], int(sys.argv[3])
files = ["routes.geojson"] + [f"layers/l{i}.tif" for i in range(n)] + [f"plans/p{i}.plan" for i in range(n)]
try:
    with terminate_as_interrupt(), staged_output(out) as tmp:
        for k, rel in enumerate(files):
            if k == len(files) // 2:
                fault_point("writing")
            path = tmp / rel
            path.parent.mkdir(parents=True, exist_ok=True)
            path.write_text(f"run={run_id} file={rel}")
except KeyboardInterrupt:
    sys.exit(130)
except InputError as exc:
    print(f"error: {exc}", file=sys.stderr)
    sys.exit(2)
"""

#: Files per run in the fault tests.
SIZES = {"old": 3, "new": 4, "next": 2}


def expected_files(n: int) -> list[str]:
    """The sorted relative paths of a run with ``n`` files per folder, written out by hand."""
    return sorted(
        [MARKER, "routes.geojson", *(f"layers/l{i}.tif" for i in range(n)), *(f"plans/p{i}.plan" for i in range(n))]
    )


def run_in(folder: Path) -> str:
    """The id of the one complete run ``folder`` holds; fails when it holds a mix, a part, or anything else."""
    files = sorted(p.relative_to(folder).as_posix() for p in folder.rglob("*") if not p.is_dir())
    ids = {p.read_text().split()[0].removeprefix("run=") for p in folder.rglob("*") if p.is_file() and p.name != MARKER}
    assert len(ids) == 1, f"{folder} mixes runs {ids}"
    run_id = ids.pop()
    assert files == expected_files(SIZES.get(run_id, 0)), f"{folder} is not exactly run {run_id}: {files}"
    for rel in files:
        if rel != MARKER:
            assert (folder / rel).read_text() == f"run={run_id} file={rel}"
    return run_id


def leftovers(parent: Path, name: str = "out") -> list[str]:
    """What bvlos left beside ``parent/name`` (staging, old run, lock file)."""
    return sorted(e for e in os.listdir(parent) if e.startswith(f".{name}."))


@pytest.fixture(scope="module")
def driver(tmp_path_factory: pytest.TempPathFactory) -> Path:
    path = tmp_path_factory.mktemp("driver") / "driver.py"
    path.write_text(DRIVER)
    return path


def run_driver(
    driver: Path, out: Path, run_id: str, *, n: int | None = None, fault: str | None = None, sig: str = "SIGKILL"
) -> subprocess.CompletedProcess[str]:
    env = {k: v for k, v in os.environ.items() if not k.startswith(("BVLOS_FAULT", "BVLOS_TEST_FAULTS"))}
    env["PYTHONPATH"] = SRC + os.pathsep + env.get("PYTHONPATH", "")
    if fault is not None:
        env.update(BVLOS_TEST_FAULTS="1", BVLOS_FAULT_AT=fault, BVLOS_FAULT_SIGNAL=sig)
    args = [sys.executable, str(driver), str(out), run_id, str(SIZES[run_id] if n is None else n)]
    return subprocess.run(args, env=env, capture_output=True, text=True, timeout=60, check=False)


def write_run(out: Path, run_id: str, n: int) -> None:
    """The driver's run, in process (no fault points)."""
    with staged_output(out) as tmp:
        for rel in expected_files(n):
            if rel != MARKER:
                (tmp / rel).parent.mkdir(parents=True, exist_ok=True)
                (tmp / rel).write_text(f"run={run_id} file={rel}")


# --- faults -------------------------------------------------------------------------------------------------------

# point -> (what out holds right after the fault, whether .old is left): SIGINT and SIGTERM wait for the two renames
# (deferred), so only SIGKILL falls between them and leaves no out at all; that run's .old is restored next time.
AFTER_FAULT = {
    ("writing", "SIGINT"): ("old", False),
    ("writing", "SIGTERM"): ("old", False),
    ("writing", "SIGKILL"): ("old", False),
    ("before_swap", "SIGINT"): ("old", False),
    ("before_swap", "SIGTERM"): ("old", False),
    ("before_swap", "SIGKILL"): ("old", False),
    ("between_renames", "SIGINT"): ("new", True),
    ("between_renames", "SIGTERM"): ("new", True),
    ("between_renames", "SIGKILL"): (None, True),
    ("after_swap", "SIGINT"): ("new", True),
    ("after_swap", "SIGTERM"): ("new", True),
    ("after_swap", "SIGKILL"): ("new", True),
}


@pytest.mark.parametrize(("point", "sig"), list(AFTER_FAULT))
def test_a_fault_leaves_one_complete_run(driver, tmp_path, point, sig):
    parent = tmp_path / "area"
    out = parent / "out"
    assert run_driver(driver, out, "old").returncode == 0
    assert run_in(out) == "old" and leftovers(parent) == []

    done = run_driver(driver, out, "new", fault=point, sig=sig)
    assert done.returncode == (-signal.SIGKILL if sig == "SIGKILL" else 130), done.stderr
    holds, old_left = AFTER_FAULT[point, sig]
    if holds is None:  # killed between the renames: the old run waits in .old
        assert not out.exists() and run_in(parent / ".out.old") == "old"
    else:
        assert run_in(out) == holds
    assert os.path.exists(parent / ".out.old") == old_left
    staged = [e for e in leftovers(parent) if ".new-" in e]
    # an interrupt removes its own staging folder; only a killed process leaves one (before the swap)
    assert len(staged) == (1 if sig == "SIGKILL" and point in ("writing", "before_swap", "between_renames") else 0)
    if sig == "SIGKILL":
        assert (parent / ".out.lock").read_text().strip().isdigit()  # a dead run's lock file: no obstacle

    # the next run first restores .old or removes it and the dead staging folder, under the lock ...
    stopped = run_driver(driver, out, "next", fault="writing", sig="SIGINT")
    assert stopped.returncode == 130, stopped.stderr
    assert run_in(out) == (holds or "old") and leftovers(parent) == []
    # ... and a normal run after that leaves its run and nothing else
    assert run_driver(driver, out, "next").returncode == 0
    assert run_in(out) == "next" and os.listdir(parent) == ["out"]


def test_first_run_killed_leaves_no_out(driver, tmp_path):
    out = tmp_path / "area" / "out"
    assert run_driver(driver, out, "new", fault="before_swap", sig="SIGINT").returncode == 130
    assert not out.exists() and leftovers(out.parent) == []
    assert run_driver(driver, out, "new").returncode == 0
    assert run_in(out) == "new"


def test_a_second_writer_fails_at_once(driver, tmp_path):
    out = tmp_path / "out"
    write_run(out, "old", 3)
    with staged_output(out) as tmp:
        (tmp / "routes.geojson").write_text("run=holder file=routes.geojson")
        t0 = time.monotonic()
        second = run_driver(driver, out, "new")
        elapsed = time.monotonic() - t0
        assert second.returncode == 2
        assert f"another bvlos run is writing this folder (pid {os.getpid()}); wait for it or choose another --out" in (
            second.stderr
        )
        assert elapsed < 10  # no waiting: the subprocess's start-up is all the time
        with pytest.raises(InputError, match=r"out: another bvlos run is writing this folder \(pid \d+\)"):
            with staged_output(out):
                pass
        assert tmp.is_dir() and run_in(out) == "old"  # the failed writers touched nothing
    assert sorted(os.listdir(out)) == [MARKER, "routes.geojson"] and leftovers(tmp_path) == []


def test_the_lock_file_of_a_killed_run_is_no_obstacle(tmp_path):
    out = tmp_path / "out"
    (tmp_path / ".out.lock").write_text("999999999\n")
    write_run(out, "new", 4)
    assert run_in(out) == "new" and leftovers(tmp_path) == []


# --- in process: contents, errors, symlinks -----------------------------------------------------------------------


def test_first_run_creates_the_parents(tmp_path):
    out = tmp_path / "a" / "b" / "out"
    write_run(out, "new", 4)
    assert run_in(out) == "new" and os.listdir(out.parent) == ["out"]


def test_a_rerun_with_fewer_files_leaves_no_stale_ones(tmp_path):
    out = tmp_path / "out"
    write_run(out, "new", 4)
    write_run(out, "next", 2)
    assert run_in(out) == "next"  # p2.plan, p3.plan, l2.tif, l3.tif are gone
    assert sorted(os.listdir(out / "plans")) == ["p0.plan", "p1.plan"]


@pytest.mark.parametrize("error", [RuntimeError("boom"), KeyboardInterrupt(), SignalInterrupt(signal.SIGTERM)])
def test_an_error_in_the_block_leaves_out_untouched(tmp_path, error):
    out = tmp_path / "out"
    write_run(out, "old", 3)
    with pytest.raises(type(error)):
        with staged_output(out) as tmp:
            (tmp / "routes.geojson").write_text("half")
            raise error
    assert run_in(out) == "old" and leftovers(tmp_path) == []


def test_an_oserror_of_a_write_is_an_input_error(tmp_path):
    out = tmp_path / "out"
    with pytest.raises(InputError, match=r"^--out .*out: cannot write the run: Permission denied \(.*\.out\.new-"):
        with staged_output(out) as tmp:
            raise OSError(errno.EACCES, os.strerror(errno.EACCES), str(tmp / "layers" / "risk.tif"))
    assert not out.exists() and leftovers(tmp_path) == []


@pytest.mark.parametrize("filename", [True, False])
def test_a_full_disk_names_the_folder_and_the_space(tmp_path, filename):
    out = tmp_path / "out"
    full = rf"^--out .*out: the disk of {tmp_path} is full \([0-9.]+ MiB free; the run needs more than the 0.0 MiB"
    with pytest.raises(InputError, match=full):
        with staged_output(out) as tmp:
            (tmp / "half").write_bytes(b"x" * 1000)
            raise OSError(errno.ENOSPC, os.strerror(errno.ENOSPC), str(tmp / "half") if filename else None)
    assert not out.exists() and leftovers(tmp_path) == []


def test_out_is_an_existing_file(tmp_path):
    (tmp_path / "out").write_text("x")
    with pytest.raises(InputError, match=r"out: is an existing file, not a folder; remove it or choose another --out"):
        with staged_output(tmp_path / "out"):
            pass
    assert (tmp_path / "out").read_text() == "x" and leftovers(tmp_path) == []


def test_out_under_a_file(tmp_path):
    (tmp_path / "file").write_text("x")
    with pytest.raises(InputError, match=r"out: is under a file \(.*file is a file, not a folder\); choose another"):
        with staged_output(tmp_path / "file" / "sub" / "out"):
            pass


def test_out_name_too_long(tmp_path):
    with pytest.raises(InputError, match=r"the folder's name is 250 bytes, at most 241 fit .*; choose a shorter --out"):
        with staged_output(tmp_path / ("x" * 250)):
            pass
    with pytest.raises(InputError, match=r"x: cannot inspect the path: File name too long; choose a shorter --out$"):
        with staged_output(tmp_path / ("x" * 300)):
            pass
    assert os.listdir(tmp_path) == []


def test_out_in_a_folder_the_kernel_refuses(tmp_path):
    """/sys refuses new entries even to root: a real unwritable parent (chmod does not stop root)."""
    if not Path("/sys/kernel").is_dir():  # pragma: no cover
        pytest.skip("no sysfs at /sys")
    with pytest.raises(InputError, match=r"^--out /sys/bvlos-outdir-test/out: cannot create the folder .*: "):
        with staged_output("/sys/bvlos-outdir-test/out"):
            pass
    with pytest.raises(InputError, match=r"^--out /sys/bvlos-outdir-test: cannot create the lock file beside it: "):
        with staged_output("/sys/bvlos-outdir-test"):
            pass


def test_a_mount_point_is_refused():
    """A bind-mounted output folder (``docker run -v $PWD/out:/out``) cannot be renamed: refused before any write."""
    with pytest.raises(InputError, match=r"^--out /sys: is a mount point.*; choose a folder inside it for --out$"):
        with staged_output("/sys"):
            pass
    assert not os.path.lexists("/.sys.lock")


@pytest.mark.skipif(os.geteuid() == 0, reason="root writes into a chmod 555 folder")
def test_out_in_a_read_only_folder(tmp_path):  # pragma: no cover - runs as a normal user only
    (tmp_path / "ro").mkdir()
    (tmp_path / "ro").chmod(0o555)
    try:
        with pytest.raises(InputError, match=r"Permission denied .*; check the folder's permissions"):
            with staged_output(tmp_path / "ro" / "out"):
                pass
    finally:
        (tmp_path / "ro").chmod(0o755)


def test_a_read_only_file_system(tmp_path, monkeypatch):
    """EROFS cannot be made here (no mount as root in this container): the lock file's open is made to fail."""
    real_open = os.open

    def open_ro(path, flags, *args, **kwargs):
        if str(path).endswith(".lock"):
            raise OSError(errno.EROFS, os.strerror(errno.EROFS), str(path))
        return real_open(path, flags, *args, **kwargs)

    monkeypatch.setattr(outdir.os, "open", open_ro)
    with pytest.raises(
        InputError,
        match=r"out: cannot create the lock file beside it: Read-only file system \(.*\.out\.lock\); "
        r"the file system is read-only; choose another --out",
    ):
        with staged_output(tmp_path / "out"):
            pass


def test_the_root_and_the_current_folder_are_refused(tmp_path, monkeypatch):
    with pytest.raises(InputError, match=r"^--out /: is the root folder"):
        with staged_output("/"):
            pass
    write_run(tmp_path / "out", "old", 3)
    monkeypatch.chdir(tmp_path / "out")
    for out in (".", "..", str(tmp_path)):
        with pytest.raises(InputError, match=r"is the current folder or holds it"):
            with staged_output(out):
                pass
    assert run_in(tmp_path / "out") == "old"


def test_a_folder_that_is_not_a_run_is_refused(tmp_path):
    home = tmp_path / "home"
    home.mkdir()
    (home / "thesis.tex").write_text("precious")
    with pytest.raises(InputError, match=r"holds files that are not a bvlos run \(thesis.tex\).*choose a new or empty"):
        with staged_output(home):
            pass
    assert (home / "thesis.tex").read_text() == "precious" and leftovers(tmp_path, "home") == []
    (tmp_path / "empty").mkdir()
    write_run(tmp_path / "empty", "new", 4)  # an empty folder is replaced
    assert run_in(tmp_path / "empty") == "new"


def test_a_run_of_an_older_bvlos_is_replaced_with_legacy_names(tmp_path):
    out = tmp_path / "out"
    (out / "plans").mkdir(parents=True)
    (out / "routes.geojson").write_text("{}")
    legacy = {"layers", "plans", "routes.geojson", "towers.geojson"}
    with staged_output(out, legacy_names=legacy) as tmp:
        (tmp / "routes.geojson").write_text("new")
    assert sorted(os.listdir(out)) == [MARKER, "routes.geojson"]


def test_a_symlinked_out_is_followed(tmp_path):
    (tmp_path / "disk").mkdir()
    real, link = tmp_path / "disk" / "out", tmp_path / "link"
    write_run(real, "old", 3)
    link.symlink_to(real)
    write_run(link, "new", 4)
    assert link.is_symlink() and os.readlink(link) == str(real)
    assert (
        run_in(real) == "new"
        and leftovers(tmp_path / "disk") == []
        and sorted(os.listdir(tmp_path))
        == [
            "disk",
            "link",
        ]
    )


def test_a_symlink_inside_out_is_not_followed(tmp_path):
    elsewhere = tmp_path / "elsewhere"
    elsewhere.mkdir()
    (elsewhere / "precious.txt").write_text("precious")
    out = tmp_path / "out"
    out.mkdir()
    (out / MARKER).write_text("")
    (out / "plans").symlink_to(elsewhere)  # an old run whose plans folder redirects writes
    (out / "layers").mkdir()
    (out / "layers" / "l0.tif").symlink_to(elsewhere / "precious.txt")
    write_run(out, "new", 4)
    assert run_in(out) == "new"
    assert not (out / "plans").is_symlink() and not (out / "layers" / "l0.tif").is_symlink()
    assert os.listdir(elsewhere) == ["precious.txt"] and (elsewhere / "precious.txt").read_text() == "precious"


def test_leftovers_are_removed_and_only_ours(tmp_path):
    out = tmp_path / "out"
    write_run(out, "old", 3)
    (tmp_path / ".out.old" / "x").mkdir(parents=True)  # killed after the swap
    (tmp_path / ".out.new-0123abcd" / "layers").mkdir(parents=True)  # killed while writing
    (tmp_path / ".out.new-x.new-0123abcd").mkdir()  # the staging folder of another --out, "out.new-x"
    (tmp_path / ".out.new-zz").mkdir()
    write_run(out, "new", 4)
    assert run_in(out) == "new"
    assert leftovers(tmp_path) == [".out.new-x.new-0123abcd", ".out.new-zz"]


def test_a_killed_swap_is_restored(tmp_path):
    out = tmp_path / "out"
    write_run(out, "old", 3)
    out.rename(tmp_path / ".out.old")  # killed between the renames
    with pytest.raises(KeyboardInterrupt):
        with staged_output(out):
            assert run_in(out) == "old"  # restored before the block runs
            raise KeyboardInterrupt
    assert run_in(out) == "old" and leftovers(tmp_path) == []


def test_the_staging_folder_has_the_usual_mode(tmp_path):
    umask = os.umask(0o022)
    try:
        with staged_output(tmp_path / "out") as tmp:
            assert tmp.parent == tmp_path and tmp.name.startswith(".out.new-")
            assert os.listdir(tmp) == [MARKER]
            assert tmp.stat().st_mode & 0o777 == 0o755
    finally:
        os.umask(umask)


# --- signals ------------------------------------------------------------------------------------------------------


def test_terminate_as_interrupt_raises_and_restores():
    before = signal.getsignal(signal.SIGTERM)
    with pytest.raises(KeyboardInterrupt, match="interrupted by SIGTERM") as caught:
        with terminate_as_interrupt():
            os.kill(os.getpid(), signal.SIGTERM)
            time.sleep(5)  # the handler raises before this ends
    assert isinstance(caught.value, SignalInterrupt) and caught.value.signum == signal.SIGTERM
    assert signal.getsignal(signal.SIGTERM) is before


def test_signals_wait_for_the_end_of_the_swap():
    reached = []
    with pytest.raises(KeyboardInterrupt):
        with outdir._deferred_signals():
            os.kill(os.getpid(), signal.SIGINT)
            time.sleep(0.01)
            reached.append(True)
    assert reached == [True] and signal.getsignal(signal.SIGINT) is signal.default_int_handler


def test_fault_point_needs_a_signal_name(monkeypatch):
    fault_point("writing")  # no environment: nothing
    monkeypatch.setenv("BVLOS_FAULT_AT", "writing")
    monkeypatch.setenv("BVLOS_FAULT_SIGNAL", "SIGNOPE")
    fault_point("writing")  # a leftover variable without the switch: nothing
    monkeypatch.setenv("BVLOS_TEST_FAULTS", "1")
    fault_point("before_swap")  # another point: nothing
    with pytest.raises(InputError, match="BVLOS_FAULT_SIGNAL='SIGNOPE' is not a signal name"):
        fault_point("writing")


def test_the_module_imports_only_the_standard_library():
    code = "import sys, bvlos.export.outdir; print(sorted(m for m in sys.modules if m.startswith('bvlos')))"
    env = {**os.environ, "PYTHONPATH": SRC}
    done = subprocess.run([sys.executable, "-c", code], env=env, capture_output=True, text=True, check=True)
    assert done.stdout.strip() == (
        "['bvlos', 'bvlos._version', 'bvlos.errors', 'bvlos.export', 'bvlos.export.outdir', 'bvlos.faults']"
    )
    heavy = "import sys, bvlos.export.outdir; print([m for m in ('numpy', 'shapely', 'rasterio') if m in sys.modules])"
    assert subprocess.run([sys.executable, "-c", heavy], env=env, capture_output=True, text=True).stdout == "[]\n"


# --- stems --------------------------------------------------------------------------------------------------------


@pytest.mark.parametrize(
    ("name", "stem"),
    [
        ("along-row-3", "along-row-3"),
        ("Helsinki → Espoo", "Helsinki___Espoo"),  # space, arrow, space: one "_" each
        ("../etc/passwd", "_etc_passwd"),  # "..", "/" -> "_", leading dots dropped
        (".hidden", "hidden"),
        ("Töölö v1.2", "T__l__v1.2"),
        ("", "mission"),
        ("...", "mission"),
    ],
)
def test_safe_file_stem(name, stem):
    assert safe_file_stem(name) == stem


def test_safe_file_stem_of_long_names():
    # printf '%s' aaaa...(200) | sha256sum -> c2a908d98f...
    assert safe_file_stem("a" * 200) == "a" * 89 + "-c2a908d98f"
    assert safe_file_stem("a" * 100) == "a" * 100
    b = safe_file_stem("a" * 199 + "b")
    assert len(b) == 100 and b[:89] == "a" * 89 and b != safe_file_stem("a" * 200)
    # "ä" * 101: 101 characters, 202 bytes of UTF-8 -> 101 "_", cut
    assert safe_file_stem("ä" * 101) == "_" * 89 + "-ca1341e52c"
    assert len(safe_file_stem("x" * 5000, max_bytes=16)) == 16
    assert len(safe_file_stem("\udcff" * 300)) == 100  # a lone surrogate of an undecodable argv byte


def test_safe_file_stem_misuse():
    with pytest.raises(ValueError, match="max_bytes must be at least 16, got 15"):
        safe_file_stem("x", max_bytes=15)
    with pytest.raises(TypeError, match="name must be a str, not int"):
        safe_file_stem(3)  # type: ignore[arg-type]


def test_unique_stems():
    names = ["a b", "a_b", "Route", "route", "x", "x"]
    expected = {
        "a b": "a_b-c8687a08aa",
        "a_b": "a_b-648fa9b31b",
        "Route": "Route-adc74704d6",  # "Route" and "route" are one file on macOS and Windows
        "route": "route-8a84e406c0",
        "x": "x",
    }
    assert unique_stems(names) == expected
    assert unique_stems(reversed(names)) == expected  # whatever the order


def test_unique_stems_when_a_name_spells_another_ones_hashed_stem():
    # "a b" -> "a_b-c8687a08aa" clashes with the name "a_b-c8687a08aa" itself: "a b" gets 16 digits
    stems = unique_stems(["a b", "a_b", "a_b-c8687a08aa"])
    assert stems == {
        "a b": "a_b-c8687a08aa5d6ed2",
        "a_b": "a_b-648fa9b31b",
        "a_b-c8687a08aa": "a_b-c8687a08aa-3a9b77c6e5",
    }
