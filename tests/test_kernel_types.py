"""The numba kernels see one argument type per array whether a stage was built or reused from the stage cache.

numba compiles a kernel once per argument type, and a read-only array (the stage cache's memory maps) is a type of its
own: a run that reused the pairs used to compile ``_column_tables``, ``_best_links`` and ``_best_pair_values`` again
(5.6 s on helsinki-real, pipeline/bench_compile.py).
"""

from __future__ import annotations

import dataclasses
import pickle
import sys
from pathlib import Path

import numba
import numpy as np
from numba.core.registry import CPUDispatcher

import bvlos
from bvlos.plan.cubetowers import CubeTowers
from conftest import OK_MISSION, write_small_area


def _signatures() -> dict[str, int]:
    """Per numba kernel of bvlos's modules loaded, the number of signatures it holds (compiled or loaded)."""
    out = {}
    for name, module in list(sys.modules.items()):
        if name.startswith("bvlos.") and module is not None:
            for attr, value in vars(module).items():
                if isinstance(value, CPUDispatcher):
                    out[f"{name}.{attr}"] = len(value.signatures)
    return out


def test_reused_stages_reach_the_kernels_with_the_types_of_built_ones(tmp_path: Path) -> None:
    area = write_small_area(tmp_path / "area", [OK_MISSION])
    fresh = bvlos.plan_area(area)
    built = bvlos.plan_area(area, cache=tmp_path / "cache")
    before = _signatures()
    reused = bvlos.plan_area(area, cache=tmp_path / "cache")
    assert all(reused.cache_hits.values())
    assert isinstance(reused.cube_towers.link, np.memmap)  # the pairs are the cache's memory maps
    gained = {k: v - before.get(k, 0) for k, v in _signatures().items() if v != before.get(k, 0)}
    assert gained == {}  # no kernel got a signature of its own for the reused arrays
    for f in dataclasses.fields(CubeTowers):
        values = getattr(fresh.cube_towers, f.name)
        if isinstance(values, np.ndarray):
            types = {numba.typeof(getattr(plan.cube_towers, f.name)) for plan in (fresh, built, reused)}
            assert len(types) == 1 and not next(iter(types)).mutable, (f.name, types)


def test_cube_towers_arrays_are_read_only_also_when_unpickled() -> None:
    """A Dask worker gets the pairs pickled: they arrive read-only too; the arrays given are not changed."""
    link = np.array([0.5, 0.6, 0.7])
    towers = CubeTowers.from_pairs((1, 2, 2), np.array([0, 1, 1]), np.array([0, 0, 1]), link)
    assert link.flags.writeable
    again = pickle.loads(pickle.dumps(towers))
    for t in (towers, again):
        assert not t.link.flags.writeable and not t.indptr.flags.writeable and not t.tower.flags.writeable
    assert again.best_links()[0].tolist() == np.array([[[0.5, 0.7], [0.0, 0.0]]], np.float32).tolist()  # float32
