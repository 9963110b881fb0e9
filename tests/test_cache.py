"""The stage cache: what each change reuses and rebuilds, byte-identical outputs, and never unpickling anything."""

from __future__ import annotations

import builtins
import dataclasses
import hashlib
import importlib.metadata
import json
import logging
import os
import pickle
from pathlib import Path

import numpy as np
import pytest

import bvlos
from bvlos.cli import main
from bvlos.config.area import Area, Sources
from bvlos.config.flight import Flight
from bvlos.io.overpass import record_downloads
from bvlos.workflow.cache import (
    CACHED_STAGES,
    IGNORED,
    SEARCH_IGNORED,
    STORED_STAGES,
    StageCache,
    canonical,
    code_version,
    index_signature,
    signing_key,
    stage_key,
)
from conftest import OK_MISSION, cell_lonlat, output_files, write_small_area

ALL_BUILT = dict.fromkeys(CACHED_STAGES, False)
ALL_REUSED = dict.fromkeys(CACHED_STAGES, True)
SECOND_MISSION = ("row-3-back", (12, 3, 20.0), (4, 3, 30.0))


def files_of(folder: Path) -> dict[str, bytes]:
    return output_files(folder)


def plan_and_write(area_file: Path, out: Path, cache: Path | None) -> bvlos.AreaPlan:
    plan = bvlos.plan_area(area_file, cache=cache)
    bvlos.write_outputs(plan, out)
    return plan


@pytest.fixture
def area_file(tmp_path: Path) -> Path:
    return write_small_area(tmp_path / "area", [OK_MISSION, SECOND_MISSION])


def test_second_run_reuses_every_stage_with_the_same_outputs(area_file: Path, tmp_path: Path) -> None:
    cache = tmp_path / "cache"
    fresh = plan_and_write(area_file, tmp_path / "fresh", None)
    assert fresh.cache_hits == {}
    first = plan_and_write(area_file, tmp_path / "first", cache)
    second = plan_and_write(area_file, tmp_path / "second", cache)
    assert first.cache_hits == ALL_BUILT
    assert second.cache_hits == ALL_REUSED
    reference = files_of(tmp_path / "fresh")
    assert files_of(tmp_path / "first") == reference
    assert files_of(tmp_path / "second") == reference
    # reused arrays are read-only memory maps of the .npy files, not copies
    assert isinstance(second.layers.obstacles, np.memmap)
    assert not second.layers.obstacles.flags.writeable
    assert not second.cube_towers.link.flags.writeable and not second.cube_towers.indptr.flags.writeable


def test_a_changed_mission_reuses_layers_and_pairs_and_routes_like_a_fresh_run(
    area_file: Path, tmp_path: Path, caplog: pytest.LogCaptureFixture
) -> None:
    cache = tmp_path / "cache"
    plan_and_write(area_file, tmp_path / "first", cache)
    text = area_file.read_text()
    s, g = cell_lonlat(12, 3), cell_lonlat(8, 6)
    changed = text.replace('name = "row-3-back"', 'name = "row-3-to-8"')
    changed = changed.split("[[missions]]")
    changed[-1] = (
        f'\nname = "row-3-to-8"\nstart = [{s[0]:.8f}, {s[1]:.8f}, 20.0]\ngoal = [{g[0]:.8f}, {g[1]:.8f}, 30.0]\n'
    )
    area_file.write_text("[[missions]]".join(changed))
    with caplog.at_level(logging.INFO, logger="bvlos"):
        second = plan_and_write(area_file, tmp_path / "second", cache)
    assert second.cache_hits == ALL_REUSED
    assert "cache: layers.base reused" in caplog.text and "cache: pairs reused" in caplog.text
    plan_and_write(area_file, tmp_path / "fresh", None)
    assert files_of(tmp_path / "second") == files_of(tmp_path / "fresh")
    assert [r.mission.name for r in second.results] == ["along-row-3", "row-3-to-8"]


def test_changed_objective_weights_reuse_every_stage(tmp_path: Path) -> None:
    cache = tmp_path / "cache"
    first = plan_and_write(write_small_area(tmp_path / "a", [OK_MISSION]), tmp_path / "first", cache)
    weighted = write_small_area(tmp_path / "a", [OK_MISSION], extra="[objective]\nground_safeness = 0.25")
    second = plan_and_write(weighted, tmp_path / "second", cache)
    assert second.cache_hits == ALL_REUSED
    r1, r2 = first.results[0].route, second.results[0].route
    assert r1 is not None and r2 is not None
    # the search used the new weights (k_GS = 0.25 shrinks the ground term), not the stored ones
    assert r2.weighted_cost < r1.weighted_cost
    plan_and_write(weighted, tmp_path / "fresh", None)
    assert files_of(tmp_path / "second") == files_of(tmp_path / "fresh")


def test_a_changed_zone_file_rebuilds_exactly_the_stages_that_depend_on_it(area_file: Path, tmp_path: Path) -> None:
    cache = tmp_path / "cache"
    plan_and_write(area_file, tmp_path / "first", cache)
    zones = area_file.parent / "nofly.geojson"
    os.utime(zones, ns=(1, 1))  # a new mtime with the same content counts as no change
    assert bvlos.plan_area(area_file, cache=cache).cache_hits == ALL_REUSED
    zone = json.loads(zones.read_text())
    corners = [cell_lonlat(c, r) for c, r in [(10.2, 15.2), (13.5, 15.2), (13.5, 19.5), (10.2, 19.5), (10.2, 15.2)]]
    zone["features"][0]["geometry"]["coordinates"] = [[list(p) for p in corners]]
    zones.write_text(json.dumps(zone))
    second = plan_and_write(area_file, tmp_path / "second", cache)
    assert second.cache_hits == {
        "read.sources": True, "read.zones": False, "layers.base": True, "layers.nofly": False,
        "layers.timed": False, "towers": True, "pairs": False,
    }  # fmt: skip
    assert second.layers.nofly[:, 16, 11].all() and not second.layers.nofly[:, 16, 17].any()
    plan_and_write(area_file, tmp_path / "fresh", None)
    assert files_of(tmp_path / "second") == files_of(tmp_path / "fresh")


def test_a_changed_tower_filter_keeps_the_sources_and_layers(tmp_path: Path) -> None:
    cache = tmp_path / "cache"
    bvlos.plan_area(write_small_area(tmp_path / "a", [OK_MISSION]), cache=cache)
    plan = bvlos.plan_area(
        write_small_area(tmp_path / "a", [OK_MISSION], extra="[towers]\nmin_samples = 2"), cache=cache
    )
    assert plan.cache_hits == {**ALL_REUSED, "towers": False, "pairs": False}


def test_a_planted_pickle_is_never_unpickled(area_file: Path, tmp_path: Path, caplog: pytest.LogCaptureFixture) -> None:
    """The cache holds no pickle: one planted in an entry (listed in its index with the right sha256 or not) makes
    the entry a miss, rebuilt and replaced; it is never loaded (tests/test_cache_trust.py has the rest)."""
    cache = tmp_path / "cache"
    bvlos.plan_area(area_file, cache=cache)
    assert not list(cache.rglob("*.pkl"))

    class Payload:
        def __reduce__(self) -> tuple[object, tuple[str]]:
            return exec, ("import builtins; builtins.bvlos_test_unpickled = True",)

    (entry,) = (cache / "towers").iterdir()
    (entry / "value.pkl").write_bytes(pickle.dumps(Payload()))
    with caplog.at_level(logging.WARNING, logger="bvlos"):
        plan = bvlos.plan_area(area_file, cache=cache)
    assert not hasattr(builtins, "bvlos_test_unpickled")
    assert "unusable (value.pkl is not among the files its index lists); rebuilding it" in caplog.text
    assert plan.cache_hits["towers"] is False
    assert bvlos.plan_area(area_file, cache=cache).cache_hits == ALL_REUSED  # rebuilt and stored again
    assert not (entry / "value.pkl").exists()

    # an index that lists the pickle with its sha256 (and signed with the user's key) does not help: the cache reads
    # .npy and .parquet files only
    data = pickle.dumps(Payload())
    (entry / "value.pkl").write_bytes(data)
    index = json.loads((entry / "index.json").read_text())
    index["files"]["value.pkl"] = {"sha256": hashlib.sha256(data).hexdigest(), "bytes": len(data)}
    index["hmac"] = index_signature(index, signing_key())
    (entry / "index.json").write_text(json.dumps(index))
    caplog.clear()
    with caplog.at_level(logging.WARNING, logger="bvlos"):
        plan = bvlos.plan_area(area_file, cache=cache)
    assert not hasattr(builtins, "bvlos_test_unpickled")
    assert "its index lists value.pkl, not a .npy or .parquet file" in caplog.text
    assert plan.cache_hits["towers"] is False


def test_cache_clear_removes_only_the_stages(
    area_file: Path, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    root = tmp_path / "cache"
    stages = root / "stages"
    bvlos.plan_area(area_file, cache=stages)
    (root / "0123abcd.json").write_text("{}")  # a file of the user's: not a download bvlos recorded
    download = root / ("ab" * 20 + ".json")
    download.write_text("{}")
    record_downloads(root, {root / "0123abcd.json"})  # as io.overpass does after osmnx wrote it
    (stages / "notes.txt").write_text("mine")  # something not the cache's
    assert main(["cache", "clear", "--cache", str(stages)]) == 0
    assert f"removed {len(CACHED_STAGES) + 1} cached stage(s)" in capsys.readouterr().out  # and the search
    assert sorted(p.name for p in stages.iterdir()) == ["notes.txt"]
    assert (root / "0123abcd.json").is_file() and download.is_file()
    assert main(["cache", "clear", "--cache", str(stages), "--downloads"]) == 0
    assert "removed 1 Overpass download(s)" in capsys.readouterr().out
    assert not download.exists() and (root / "0123abcd.json").is_file()
    assert StageCache(stages).clear() == 0


def test_every_ignored_field_exists() -> None:
    """A misspelt name in IGNORED would silently key a stage on a setting it does not read."""
    fields = {f.name: f.type for f in dataclasses.fields(Area)}
    sub = {section.__name__.lower(): {f.name for f in dataclasses.fields(section)} for section in (Sources, Flight)}
    for stage, names in [*IGNORED.items(), ("search", SEARCH_IGNORED)]:
        assert stage in STORED_STAGES
        for name in names:
            head, _, tail = name.partition(".")
            assert head in fields, (stage, name)
            assert not tail or tail in sub.get(head, ()), (stage, name)


def test_keys_change_with_settings_and_reject_unknown_types(tmp_path: Path) -> None:
    data = tmp_path / "a.csv"
    data.write_text("1\n")
    k1 = stage_key("towers", file=data)
    data.write_text("2\n")
    assert stage_key("towers", file=data) != k1
    assert stage_key("towers", x=0.1) != stage_key("towers", x=0.1000000001)
    assert canonical({"b": 1, "a": (1, 2)}) == canonical({"a": [1, 2], "b": 1})
    with pytest.raises(TypeError, match="cannot build a cache key from a object"):
        canonical(object())


def test_the_code_version_starts_with_the_package_version() -> None:
    """Keys name the installed release (the package metadata), never ``unknown``, then the sources' digest."""
    version, _, digest = code_version().partition("+")
    assert version == importlib.metadata.version("bvlos") == bvlos.__version__
    assert len(digest) == 16 and int(digest, 16) >= 0
