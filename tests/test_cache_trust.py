"""The stage cache is data, never code: no pickle, every index signed with the user's key and every file checked
against its index's sha256, symlinked, foreign or group/world-writable entries refused, damaged, copied or edited
entries and indexes replaced; ``cache clear --downloads`` removes only the Overpass downloads bvlos recorded."""

from __future__ import annotations

import dataclasses
import errno
import hashlib
import json
import logging
import math
import os
import pickle
import shutil
import subprocess
import sys
from pathlib import Path
from typing import Any

import geopandas as gpd
import numpy as np
import pandas as pd
import pytest
import scipy.sparse as sp
import shapely
from affine import Affine
from pyproj import CRS

import bvlos
from bvlos.cli import main
from bvlos.grid import Grid
from bvlos.ingest.terrain import DemSurface, Terrain
from bvlos.io.area import read_area
from bvlos.io.overpass import DOWNLOADS_MANIFEST, clear_downloads, record_downloads
from bvlos.workflow.cache import CACHED_STAGES, CacheKeyError, StageCache, encode, index_signature, signing_key
from bvlos.workflow.stage_runner import STORED_TYPES, AreaStages
from conftest import OK_MISSION, ROOT, write_small_area

HELSINKI = ROOT / "pipeline" / "areas" / "helsinki.toml"
ALL_REUSED = dict.fromkeys(CACHED_STAGES, True)
KEY = "ab" * 32


def assert_same(a: Any, b: Any, path: str = "value") -> None:
    """``a`` and ``b`` equal exactly: types, dtypes, shapes, CRSs, ``attrs``, NaN where NaN."""
    assert type(a) is type(b) or (isinstance(a, np.ndarray) and isinstance(b, np.ndarray)), (path, type(a), type(b))
    if dataclasses.is_dataclass(a):
        for f in dataclasses.fields(a):
            assert_same(getattr(a, f.name), getattr(b, f.name), f"{path}.{f.name}")
    elif isinstance(a, np.ndarray):
        assert (a.dtype, a.shape) == (b.dtype, b.shape), path
        assert np.array_equal(a, b, equal_nan=a.dtype.kind in "fc"), path
    elif isinstance(a, sp.csr_array):
        assert a.shape == b.shape, path
        for part in ("data", "indices", "indptr"):
            assert_same(getattr(a, part), getattr(b, part), f"{path}.{part}")
    elif isinstance(a, pd.DataFrame):
        pd.testing.assert_frame_equal(a, b, check_exact=True, check_index_type=True, check_column_type=True, obj=path)
        assert_same(a.attrs, b.attrs, f"{path}.attrs")
        if isinstance(a, gpd.GeoDataFrame):
            assert a.crs == b.crs and a.geometry.name == b.geometry.name, path
        for c in a.columns:
            if a[c].dtype == object:  # lists stay lists, None stays None
                assert [type(x) for x in a[c]] == [type(x) for x in b[c]], (path, c)
                assert [x for x in a[c]] == [x for x in b[c]] or a[c].isna().any(), (path, c)
    elif isinstance(a, dict):
        assert list(a) == list(b), path
        for k in a:
            assert_same(a[k], b[k], f"{path}[{k!r}]")
    elif isinstance(a, list | tuple):
        assert len(a) == len(b), path
        for i, (x, y) in enumerate(zip(a, b, strict=True)):
            assert_same(x, y, f"{path}[{i}]")
    elif isinstance(a, float) and math.isnan(a):
        assert math.isnan(b), path
    else:
        assert a == b, path


def dependabilities(plan: bvlos.AreaPlan) -> list[float | None]:
    return [None if r.route is None else r.route.dependability for r in plan.results]


def routes(plan: bvlos.AreaPlan) -> list[list[int] | None]:
    return [None if r.route is None else r.route.cells.tolist() for r in plan.results]


def entry(cache: Path, stage: str) -> Path:
    (folder,) = [p for p in (cache / stage).iterdir() if not p.name.startswith(".")]
    return folder


def write_index(folder: Path, index: dict[str, Any], *, sign: bool) -> None:
    """Write an edited ``index.json``; ``sign``: signed with the user's key, as someone who holds it could (to reach
    the checks behind the signature), else left with its old signature."""
    if sign:
        index["hmac"] = index_signature(index, signing_key())
    (folder / "index.json").write_text(json.dumps(index))


def list_file(folder: Path, name: str, *, sign: bool) -> None:
    """Record ``folder/name`` in its entry's index, with its size and sha256 (a consistent index)."""
    data = (folder / name).read_bytes()
    index = json.loads((folder / "index.json").read_text())
    index["files"][name] = {"bytes": len(data), "sha256": hashlib.sha256(data).hexdigest()}
    write_index(folder, index, sign=sign)


def forge_array(path: Path, value: float) -> None:
    """Edit a ``.npy`` in place: same size, same header, every value ``value``."""
    a = np.load(path, mmap_mode="r+")
    a[...] = value
    a.flush()
    del a


class Payload:
    def __reduce__(self) -> tuple[object, tuple[str]]:
        return exec, ("import builtins; builtins.bvlos_test_unpickled = True",)


# ------------------------------------------------------------------------------ the sample area
@pytest.fixture(scope="module")
def helsinki(tmp_path_factory: pytest.TempPathFactory) -> tuple[bvlos.AreaPlan, Path]:
    """The sample area planned with a new cache (every stage built), and a pristine copy of that cache."""
    cache = tmp_path_factory.mktemp("helsinki") / "stages"
    plan = bvlos.plan_area(HELSINKI, cache=cache)
    assert plan.cache_hits == dict.fromkeys(CACHED_STAGES, False)
    return plan, cache


@pytest.mark.realdata
def test_every_stage_reloads_exactly_as_built(helsinki: tuple[bvlos.AreaPlan, Path]) -> None:
    """Inputs (tables with CRS, dtypes, attrs; the population raster), layers (with the obstacle table), towers (with
    list columns) and pairs read back from the cache equal those just built, and nothing is pickled."""
    built, cache = helsinki
    stages = AreaStages(read_area(HELSINKI), cache)
    inputs = stages.read_inputs()
    layers = stages.build_layers(inputs)
    towers = stages.build_towers(inputs)
    pairs = stages.build_area_pairs(layers, towers)
    assert stages.hits == ALL_REUSED
    assert inputs.buildings is not None and inputs.buildings.attrs["extent"] == built.inputs.buildings.attrs["extent"]
    assert isinstance(towers.table["operators"].iloc[0], list)
    assert_same(built.inputs, inputs, "inputs")
    assert_same(built.layers, layers, "layers")
    assert_same(built.towers, towers, "towers")
    assert_same(built.cube_towers, pairs, "pairs")
    files = {p.suffix for p in cache.rglob("*") if p.is_file()}
    assert files == {".json", ".npy", ".parquet"}
    for index in cache.rglob("index.json"):
        meta = json.loads(index.read_text())["files"]
        assert sorted(meta) == sorted(p.name for p in index.parent.iterdir() if p.name != "index.json")
        for name, m in meta.items():
            data = (index.parent / name).read_bytes()
            assert m == {"bytes": len(data), "sha256": hashlib.sha256(data).hexdigest()}


@pytest.mark.realdata
def test_a_planted_pickle_symlink_or_forged_array_never_changes_a_route(
    helsinki: tuple[bvlos.AreaPlan, Path], tmp_path: Path, caplog: pytest.LogCaptureFixture
) -> None:
    fresh, pristine = helsinki
    cache = tmp_path / "stages"
    shutil.copytree(pristine, cache)
    # a pickle planted in the towers' entry, its sha256 in the index
    towers = entry(cache, "towers")
    (towers / "value.pkl").write_bytes(pickle.dumps(Payload()))
    list_file(towers, "value.pkl", sign=True)  # even signed with the user's key
    # the pairs' link quality a symlink to a forged array (every link perfect)
    pairs = entry(cache, "pairs")
    forged = tmp_path / "link.npy"
    shutil.copy(pairs / "link.npy", forged)
    forge_array(forged, 1.0)
    (pairs / "link.npy").unlink()
    (pairs / "link.npy").symlink_to(forged)
    # the ground risk edited in place (no risk anywhere)
    forge_array(entry(cache, "layers.base") / "risk.npy", 0.0)
    with caplog.at_level(logging.WARNING, logger="bvlos"):
        plan = bvlos.plan_area(HELSINKI, cache=cache)
    assert not hasattr(__import__("builtins"), "bvlos_test_unpickled")
    assert f"cache: {towers} unusable (its index lists value.pkl, not a .npy or .parquet file)" in caplog.text
    assert f"cache: {pairs} unusable (link.npy is a symlink)" in caplog.text
    assert "risk.npy: content differs from its index (sha256)" in caplog.text
    assert plan.cache_hits == {**ALL_REUSED, "layers.base": False, "towers": False, "pairs": False}
    assert dependabilities(plan) == dependabilities(fresh) and routes(plan) == routes(fresh)
    assert all(d is not None for d in dependabilities(plan))
    # replaced: the next plan reuses every stage, silently
    caplog.clear()
    with caplog.at_level(logging.WARNING, logger="bvlos.workflow"):
        again = bvlos.plan_area(HELSINKI, cache=cache)
    assert again.cache_hits == ALL_REUSED and "cache:" not in caplog.text
    assert dependabilities(again) == dependabilities(fresh)


# ------------------------------------------------------------------------------ each input, on the small area
@pytest.fixture
def small(tmp_path: Path) -> tuple[Path, Path, bvlos.AreaPlan]:
    area_file = write_small_area(tmp_path / "area", [OK_MISSION])
    cache = tmp_path / "cache"
    fresh = bvlos.plan_area(area_file, cache=cache)
    return area_file, cache, fresh


def replan(area_file: Path, cache: Path, caplog: pytest.LogCaptureFixture) -> bvlos.AreaPlan:
    caplog.clear()
    with caplog.at_level(logging.WARNING, logger="bvlos"):
        return bvlos.plan_area(area_file, cache=cache)


def test_a_forged_npy_of_the_same_size_is_rebuilt(
    small: tuple[Path, Path, bvlos.AreaPlan], caplog: pytest.LogCaptureFixture
) -> None:
    area_file, cache, fresh = small
    pairs = entry(cache, "pairs")
    forge_array(pairs / "link.npy", 1.0)
    plan = replan(area_file, cache, caplog)
    assert f"cache: {pairs} unusable (link.npy: content differs from its index (sha256)); rebuilding it" in caplog.text
    assert plan.cache_hits["pairs"] is False
    assert dependabilities(plan) == dependabilities(fresh)
    assert_same(fresh.cube_towers, plan.cube_towers)
    assert replan(area_file, cache, caplog).cache_hits == ALL_REUSED and "cache:" not in caplog.text


# ------------------------------------------------------------------------------ the signed indexes
def test_a_forged_array_with_a_consistent_index_is_rebuilt(
    small: tuple[Path, Path, bvlos.AreaPlan], caplog: pytest.LogCaptureFixture
) -> None:
    """Every link perfect, the index's size and sha256 updated to match: only the signature tells, and the route is
    the fresh one."""
    area_file, cache, fresh = small
    pairs = entry(cache, "pairs")
    forge_array(pairs / "link.npy", 1.0)
    list_file(pairs, "link.npy", sign=False)
    plan = replan(area_file, cache, caplog)
    assert f"cache: {pairs} unusable (index.json is not signed by this user's key " in caplog.text
    assert plan.cache_hits == {**ALL_REUSED, "pairs": False}
    assert dependabilities(plan) == dependabilities(fresh) and routes(plan) == routes(fresh)
    assert_same(fresh.cube_towers, plan.cube_towers)
    assert replan(area_file, cache, caplog).cache_hits == ALL_REUSED and "cache:" not in caplog.text


def test_a_cache_copied_from_a_colleague_is_rebuilt_once(
    tmp_path: Path, caplog: pytest.LogCaptureFixture, monkeypatch: pytest.MonkeyPatch
) -> None:
    """A cache built under another key (a colleague's tarball, a CI artefact) is a stale cache: every entry rebuilt on
    first use, with one warning each, then reused."""
    area_file = write_small_area(tmp_path / "area", [OK_MISSION])
    theirs, cache = tmp_path / "theirs", tmp_path / "copied"
    with monkeypatch.context() as m:
        m.setenv("BVLOS_CACHE_KEY_FILE", str(tmp_path / "colleague" / "cache.key"))
        built = bvlos.plan_area(area_file, cache=theirs)
        assert bvlos.plan_area(area_file, cache=theirs).cache_hits == ALL_REUSED  # good under their key
    shutil.copytree(theirs, cache)
    plan = replan(area_file, cache, caplog)
    assert plan.cache_hits == dict.fromkeys(CACHED_STAGES, False)
    stored = len(CACHED_STAGES) + 1  # and the missions' search
    assert caplog.text.count("index.json is not signed by this user's key") == stored
    assert dependabilities(plan) == dependabilities(built) and routes(plan) == routes(built)
    assert replan(area_file, cache, caplog).cache_hits == ALL_REUSED and "cache:" not in caplog.text


@pytest.mark.parametrize("how", ["a symlink", "world-readable", "group-readable", "another user's", "read-only home"])
def test_a_key_file_others_may_read_or_swap_is_refused_and_the_run_goes_on(
    tmp_path: Path, caplog: pytest.LogCaptureFixture, monkeypatch: pytest.MonkeyPatch, how: str
) -> None:
    """The key file a symlink, others' to read or another user's, or not creatable (a read-only home): one warning,
    and ``bvlos route`` plans without the cache, neither reading nor writing it."""
    key = tmp_path / "state" / "cache.key"
    key.parent.mkdir(mode=0o700)
    if how == "a symlink":
        real = tmp_path / "real.key"
        real.write_bytes(b"k" * 32)
        real.chmod(0o600)
        key.symlink_to(real)
        expected = f"{key} is a symlink"
    elif how == "read-only home":  # (as root too, whom no mode stops): nothing can be created in the folder
        real_open = os.open

        def read_only(path: Any, flags: int, *args: Any, **kwargs: Any) -> int:
            if flags & os.O_CREAT and Path(path).parent == key.parent:
                raise OSError(errno.EROFS, os.strerror(errno.EROFS), str(path))
            return real_open(path, flags, *args, **kwargs)

        monkeypatch.setattr(os, "open", read_only)
        expected = f"cannot create {key} (Read-only file system)"
    else:
        key.write_bytes(b"k" * 32)
        key.chmod({"world-readable": 0o604, "group-readable": 0o640}.get(how, 0o600))
        expected = f"{key} is readable or writable by others (mode {key.stat().st_mode & 0o777:o})"
        if how == "another user's":
            if os.getuid() != 0:
                pytest.skip("needs root to give a file to another user")
            os.chown(key, 65534, 65534)
            expected = f"{key} belongs to another user (uid 65534)"
    monkeypatch.setenv("BVLOS_CACHE_KEY_FILE", str(key))
    with pytest.raises(CacheKeyError, match="^" + expected.replace("(", r"\(").replace(")", r"\)") + "$"):
        signing_key()
    area_file = write_small_area(tmp_path / "area", [OK_MISSION])
    cache = tmp_path / "cache"
    with caplog.at_level(logging.WARNING, logger="bvlos"):
        assert main(["route", str(area_file), "--out", str(tmp_path / "out"), "--cache", str(cache)]) == 0
    warned = f"cache: not using {cache}: no key to sign its indexes: {expected}; fix it or set $BVLOS_CACHE_KEY_FILE"
    assert [r.getMessage() for r in caplog.records if "cache:" in r.getMessage()] == [warned]
    assert not cache.exists()
    manifest = json.loads((tmp_path / "out" / "manifest.json").read_text())
    assert manifest["run"]["cache"]["stages"] == dict.fromkeys(CACHED_STAGES, "built")
    if how == "a symlink":
        assert key.is_symlink() and real.read_bytes() == b"k" * 32  # left as it was


def test_the_key_is_created_once_mode_0600_in_a_0700_folder(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    path = tmp_path / "state" / "bvlos" / "cache.key"
    monkeypatch.setenv("BVLOS_CACHE_KEY_FILE", str(path))
    key = signing_key()
    assert len(key) == 32 and path.read_bytes() == key
    assert (path.stat().st_mode & 0o777, path.parent.stat().st_mode & 0o777) == (0o600, 0o700)
    inode = path.stat().st_ino
    assert signing_key() == key and path.stat().st_ino == inode
    assert [p.name for p in path.parent.iterdir()] == ["cache.key"]  # no temporary file left
    # its default place: $XDG_STATE_HOME/bvlos/cache.key, else ~/.local/state/bvlos/cache.key
    monkeypatch.delenv("BVLOS_CACHE_KEY_FILE")
    monkeypatch.setenv("XDG_STATE_HOME", str(tmp_path / "state"))
    assert signing_key() == key
    monkeypatch.delenv("XDG_STATE_HOME")
    monkeypatch.setenv("HOME", str(tmp_path / "home"))
    signing_key()
    assert (tmp_path / "home" / ".local" / "state" / "bvlos" / "cache.key").stat().st_size == 32
    monkeypatch.setenv("BVLOS_CACHE_KEY_FILE", "relative/cache.key")  # another file for a worker elsewhere
    with pytest.raises(CacheKeyError, match="^relative/cache.key is not an absolute path$"):
        signing_key()


def test_a_process_that_loses_the_race_to_create_the_key_uses_the_winners(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    """Another process creates the key between this one's finding none and linking its own: this one's is dropped."""
    path = tmp_path / "bvlos" / "cache.key"
    link = os.link
    winner: list[bytes] = []

    def other_process_first(src: str, dst: str) -> None:
        if not winner:
            monkeypatch.setattr(os, "link", link)
            winner.append(signing_key(path))  # the other process, in full
        link(src, dst)

    monkeypatch.setattr(os, "link", other_process_first)
    assert signing_key(path) == winner[0] == path.read_bytes()
    assert [p.name for p in path.parent.iterdir()] == ["cache.key"]


RACER = """
import sys
from pathlib import Path
from bvlos.workflow.cache import signing_key
print("ready", flush=True)
sys.stdin.readline()
print(signing_key(Path(sys.argv[1])).hex(), flush=True)
"""


def test_processes_racing_to_create_the_key_agree(tmp_path: Path) -> None:
    """Two processes, held until both are ready, then let go at once, each creating the key: one key, theirs."""
    path = tmp_path / "bvlos" / "cache.key"
    env = {**os.environ, "PYTHONPATH": os.pathsep.join([str(ROOT / "src"), os.environ.get("PYTHONPATH", "")])}
    procs = [
        subprocess.Popen(
            [sys.executable, "-c", RACER, str(path)], stdin=subprocess.PIPE, stdout=subprocess.PIPE, text=True, env=env
        )  # fmt: skip
        for _ in range(2)
    ]
    for p in procs:
        assert p.stdout is not None and p.stdout.readline() == "ready\n"
    for p in procs:
        assert p.stdin is not None
        p.stdin.write("go\n")
        p.stdin.flush()
    keys = {p.communicate()[0].strip() for p in procs}
    assert [p.returncode for p in procs] == [0, 0]
    assert keys == {path.read_bytes().hex()} and len(path.read_bytes()) == 32
    assert [p.name for p in path.parent.iterdir()] == ["cache.key"]


@pytest.mark.parametrize("how", ["another user's", "world-writable", "group-writable"])
def test_an_entry_others_may_write_is_rebuilt_and_replaced(
    small: tuple[Path, Path, bvlos.AreaPlan], caplog: pytest.LogCaptureFixture, how: str
) -> None:
    area_file, cache, fresh = small
    link = entry(cache, "pairs") / "link.npy"
    if how == "another user's":
        if os.getuid() != 0:
            pytest.skip("needs root to give a file to another user")
        os.chown(link, 65534, 65534)
        expected = "link.npy belongs to another user (uid 65534)"
    else:
        os.chmod(link, 0o666 if how == "world-writable" else 0o660)
        expected = f"link.npy is writable by others (mode {'666' if how == 'world-writable' else '660'})"
    plan = replan(area_file, cache, caplog)
    assert expected in caplog.text
    assert plan.cache_hits["pairs"] is False and dependabilities(plan) == dependabilities(fresh)
    assert oct(entry(cache, "pairs").joinpath("link.npy").stat().st_mode & 0o777) == "0o600"
    assert replan(area_file, cache, caplog).cache_hits == ALL_REUSED


def test_a_world_writable_cache_folder_is_not_used(
    small: tuple[Path, Path, bvlos.AreaPlan], caplog: pytest.LogCaptureFixture
) -> None:
    """``chmod -R 777``: no stage is read from it (nor written to it), and one warning says why."""
    area_file, cache, fresh = small
    for p in (cache, *cache.rglob("*")):
        os.chmod(p, 0o777)
    forge_array(entry(cache, "pairs") / "link.npy", 1.0)
    plan = replan(area_file, cache, caplog)
    assert plan.cache_hits == dict.fromkeys(CACHED_STAGES, False)
    assert caplog.text.count(f"cache: not using {cache}: {cache.name} is writable by others (mode 777)") == 1
    assert dependabilities(plan) == dependabilities(fresh)
    os.chmod(cache, 0o700)  # the stage folders and entries still writable by others: refused and replaced
    assert replan(area_file, cache, caplog).cache_hits == dict.fromkeys(CACHED_STAGES, False)
    assert "cache: " in caplog.text and "pairs is writable by others (mode 777)" in caplog.text
    assert replan(area_file, cache, caplog).cache_hits == ALL_REUSED
    assert all(p.stat().st_mode & 0o077 == 0 for p in cache.rglob("*"))


def test_a_damaged_npy_header_is_rebuilt_not_a_traceback(
    small: tuple[Path, Path, bvlos.AreaPlan], caplog: pytest.LogCaptureFixture
) -> None:
    area_file, cache, fresh = small
    pairs = entry(cache, "pairs")
    data = bytearray((pairs / "link.npy").read_bytes())
    data[10:20] = b"garbage!!!"
    (pairs / "link.npy").write_bytes(bytes(data))
    # also with a signed index that matches the damaged file: the header fails to parse, and that is a miss too
    list_file(pairs, "link.npy", sign=True)
    plan = replan(area_file, cache, caplog)
    assert "link.npy: not a readable .npy" in caplog.text
    assert plan.cache_hits["pairs"] is False and dependabilities(plan) == dependabilities(fresh)


def test_a_damaged_index_is_healed(small: tuple[Path, Path, bvlos.AreaPlan], caplog: pytest.LogCaptureFixture) -> None:
    area_file, cache, fresh = small
    pairs = entry(cache, "pairs")
    (pairs / "index.json").write_text((pairs / "index.json").read_text()[:50])
    plan = replan(area_file, cache, caplog)
    assert f"cache: {pairs} unusable (index.json unreadable" in caplog.text
    assert plan.cache_hits["pairs"] is False and dependabilities(plan) == dependabilities(fresh)
    assert replan(area_file, cache, caplog).cache_hits == ALL_REUSED and "cache:" not in caplog.text


def test_an_entry_folder_that_is_a_symlink_is_replaced(
    small: tuple[Path, Path, bvlos.AreaPlan], caplog: pytest.LogCaptureFixture, tmp_path: Path
) -> None:
    area_file, cache, fresh = small
    towers = entry(cache, "towers")
    elsewhere = tmp_path / "elsewhere"
    shutil.move(towers, elsewhere)
    towers.symlink_to(elsewhere)
    plan = replan(area_file, cache, caplog)
    assert f"{towers.name} is a symlink" in caplog.text
    assert plan.cache_hits["towers"] is False and not towers.is_symlink() and elsewhere.is_dir()
    assert dependabilities(plan) == dependabilities(fresh)


def test_a_symlinked_stage_folder_is_replaced_and_its_target_left_alone(
    small: tuple[Path, Path, bvlos.AreaPlan], caplog: pytest.LogCaptureFixture, tmp_path: Path
) -> None:
    area_file, cache, fresh = small
    target = tmp_path / "someone-elses"
    shutil.move(cache / "pairs", target)
    (cache / "pairs").symlink_to(target)
    plan = replan(area_file, cache, caplog)
    assert "unusable (pairs is a symlink); rebuilding it" in caplog.text
    assert plan.cache_hits["pairs"] is False and dependabilities(plan) == dependabilities(fresh)
    assert not (cache / "pairs").is_symlink() and len(list(target.iterdir())) == 1  # the target untouched
    assert replan(area_file, cache, caplog).cache_hits == ALL_REUSED


def test_a_copied_in_cache_holds_no_code(
    small: tuple[Path, Path, bvlos.AreaPlan], caplog: pytest.LogCaptureFixture
) -> None:
    """Whatever a copied-in cache holds (here: every entry's index pointing at a pickle, its sha256 right, and even
    signed with the user's key), nothing in it is ever unpickled: a pickle is not a file the cache reads."""
    area_file, cache, _ = small
    data = pickle.dumps(Payload())
    for index_file in cache.rglob("index.json"):
        (index_file.parent / "value.npy").write_bytes(data)
        index = json.loads(index_file.read_text())
        index["files"]["value.npy"] = {"bytes": len(data), "sha256": hashlib.sha256(data).hexdigest()}
        index["value"] = {"array": "value", "mmap": False}
        write_index(index_file.parent, index, sign=True)
    plan = replan(area_file, cache, caplog)
    assert not hasattr(__import__("builtins"), "bvlos_test_unpickled")
    assert plan.cache_hits == dict.fromkeys(CACHED_STAGES, False)
    assert caplog.text.count("value.npy: not a readable .npy") == len(CACHED_STAGES) + 1  # and the search


# ------------------------------------------------------------------------------ the codec
def test_the_codec_round_trips_terrain_and_refuses_unknown_types(tmp_path: Path) -> None:
    grid = Grid(CRS.from_epsg(32635), (0.0, 0.0, 40.0, 30.0), 10.0, 2)
    surface = DemSurface(np.array([[1.0, np.nan], [2.5, 3.0]]), Affine(10.0, 0, 5.0, 0, -10.0, 35.0), "WKT", 10.0)
    terrain = Terrain(np.ones((3, 4)), np.zeros((3, 4)), ("a.tif",), ("EGM96",), (surface,))
    value = {"terrain": terrain, "grid": grid, "n": np.int32(7), "x": (1.5, math.inf, None), "s": {"k": [1, "2"]}}
    cache = StageCache(tmp_path / "c")
    cache.put("read.sources", KEY, value, types=STORED_TYPES)
    loaded = cache.load("read.sources", KEY, types=STORED_TYPES, grid=grid)
    assert loaded is not None
    assert_same(value, loaded.index["value"])
    assert loaded.index["value"]["grid"] is grid
    with pytest.raises(TypeError, match="a builtins.object, which the cache does not store"):
        encode({"x": object()})
    with pytest.raises(TypeError, match="not a dataclass this stage stores"):
        encode(terrain, types=())
    frame = pd.DataFrame({"geometry_as_object": [shapely.Point(0, 0)]})
    with pytest.raises(TypeError, match="column 'geometry_as_object' holds a value the cache does not store"):
        encode(frame)
    # a type the stage does not know is refused when storing: logged, nothing written, the run goes on
    cache.put("towers", KEY, object())
    assert not (tmp_path / "c" / "towers" / KEY).exists()
    # a dataclass named in an index but not given is never looked up
    assert cache.load("read.sources", KEY, types=(), grid=grid) is None


def test_a_kept_entry_is_loaded_once_and_the_kept_ones_are_the_last_used(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    """load(keep=True) checks and maps an entry's files once per store object: a second keep load of the same entry
    on an equal grid returns it without reading the files, a load without keep (or on another grid) reads them again,
    a pickled store keeps nothing, and only the last KEPT_ENTRIES are kept."""
    import bvlos.workflow.cache as cache_module

    grid = Grid(CRS.from_epsg(32635), (0.0, 0.0, 40.0, 30.0), 10.0, 2)
    cache = StageCache(tmp_path / "c")
    keys = [f"{i:02x}" * 32 for i in range(3)]
    for i, key in enumerate(keys):
        cache.put("pairs", key, {"a": np.arange(5) + i, "grid": grid}, types=STORED_TYPES)
    checks: list[Path] = []
    check = cache_module.Entry.check
    monkeypatch.setattr(cache_module.Entry, "check", lambda self: (checks.append(self.folder), check(self))[1])
    first = cache.load("pairs", keys[0], types=STORED_TYPES, grid=grid, keep=True)
    same_grid = dataclasses.replace(grid)  # equal, another object (each tile's grid is made anew)
    again = cache.load("pairs", keys[0], types=STORED_TYPES, grid=same_grid, keep=True)
    assert first is not None and again is first and len(checks) == 1
    assert again.index["value"]["a"].tolist() == [0, 1, 2, 3, 4]
    assert cache.load("pairs", keys[0], types=STORED_TYPES, grid=grid) is not first  # not kept: read again
    other = dataclasses.replace(grid, bounds=(0.0, 0.0, 40.0, 40.0))
    assert cache.load("pairs", keys[0], types=STORED_TYPES, grid=other, keep=True).index["value"]["grid"] is other
    assert len(checks) == 3
    assert pickle.loads(pickle.dumps(cache))._kept == {}
    monkeypatch.setattr(cache_module, "KEPT_ENTRIES", 2)
    for key in keys:  # keys[0] (on `other`) is the oldest, then 1 and 2 push it out
        cache.load("pairs", key, types=STORED_TYPES, grid=other, keep=True)
    assert len(checks) == 5 and [k[1] for k in cache._kept] == keys[1:]
    cache.load("pairs", keys[0], types=STORED_TYPES, grid=other, keep=True)
    assert len(checks) == 6  # read again, having been pushed out


def _rss_file_bytes() -> int:
    for line in Path("/proc/self/status").read_text().splitlines():
        if line.startswith("RssFile:"):
            return int(line.split()[1]) * 1024
    pytest.skip("no RssFile in /proc/self/status (not Linux)")


def test_dropped_pages_leave_resident_memory_and_read_back_the_same(tmp_path: Path) -> None:
    """drop_resident_pages on a dataclass holding a read 64 MiB memory map: the process's file-backed resident memory
    falls by about its size, and the array reads back the same values."""
    from bvlos.plan.cubetowers import CubeTowers
    from bvlos.workflow.cache import drop_resident_pages

    n = 8 << 20  # 64 MiB of float64
    np.save(tmp_path / "link.npy", np.arange(n, dtype=np.float64))
    link = np.load(tmp_path / "link.npy", mmap_mode="r")
    value = CubeTowers((1, 1, 1), np.array([0, 1]), np.zeros(1, np.int32), link, link)
    assert float(link.sum()) == n * (n - 1) / 2  # every page read: resident
    before = _rss_file_bytes()
    drop_resident_pages(value)
    after = _rss_file_bytes()
    assert before - after > 48 << 20
    assert float(link.sum()) == n * (n - 1) / 2 and link[12345] == 12345.0
    drop_resident_pages(np.arange(3))  # not a map: left alone


# ------------------------------------------------------------------------------ cache clear --downloads
def test_clear_downloads_removes_only_the_recorded_downloads(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    project = tmp_path / "myproject"
    project.mkdir()
    for name in ("zones_ed269.json", "package.json", "mission.plan.json"):
        (project / name).write_text("{}")
    theirs = project / ("0" * 40 + ".json")  # an osmnx-like name bvlos did not write
    theirs.write_text("{}")
    ours = project / ("1" * 40 + ".json")
    before = set(project.iterdir())
    ours.write_text('{"elements": []}')
    record_downloads(project, before)
    assert (project / DOWNLOADS_MANIFEST).is_file()
    assert main(["cache", "clear", "--cache", str(project / "stages"), "--downloads"]) == 0
    assert "removed 1 Overpass download(s)" in capsys.readouterr().out
    assert sorted(p.name for p in project.iterdir()) == sorted(
        ["zones_ed269.json", "package.json", "mission.plan.json", theirs.name]
    )
    assert clear_downloads(project) == 0


def test_clear_downloads_keeps_a_recorded_file_that_changed_since(tmp_path: Path) -> None:
    ours = tmp_path / ("2" * 40 + ".json")
    ours.write_text("{}")
    record_downloads(tmp_path, set())
    ours.write_text('{"mine": true}')  # rewritten since: not what bvlos downloaded
    link = tmp_path / ("3" * 40 + ".json")
    manifest = (tmp_path / DOWNLOADS_MANIFEST).read_text()
    link.symlink_to(tmp_path / "elsewhere.json")
    (tmp_path / DOWNLOADS_MANIFEST).write_text(manifest + f"{link.name} {hashlib.sha256(b'').hexdigest()}\n")
    assert clear_downloads(tmp_path) == 0
    assert ours.is_file() and link.is_symlink()
