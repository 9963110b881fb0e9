"""Large arrays of a finished plan moved out of memory into file-backed memory maps.

A region plans its missions one window after another (two at a time by default) and keeps every window's plan for its
outputs
([`bvlos.workflow.corridor`][bvlos.workflow.corridor]): the layers, the pairs and the search tables of ten windows
would stay resident together. [`spill`][bvlos.workflow.spill.spill] writes each array of a finished plan above a size
into a temporary ``.npy`` file and puts a read-only memory map of it in its place: the operating system then pages
them in when the outputs read them and may drop them again, so the memory a region holds is about one window's. The
files are unlinked as soon as they are mapped (on POSIX a mapping keeps its data until it is closed), so nothing is
left on disk once the plan is released, and nothing is left behind by a process that is killed.
"""

from __future__ import annotations

import dataclasses
import os
import tempfile
from pathlib import Path
from typing import Any, TypeVar

import numpy as np

#: Arrays smaller than this stay in memory (bytes).
MIN_BYTES = 1 << 24

T = TypeVar("T")


def spill(value: T, folder: str | Path | None = None, *, min_bytes: int | None = None) -> T:
    """``value`` with every array of at least ``min_bytes`` in its dataclass fields (recursively through fields that
    are dataclasses) replaced by a read-only memory map of a copy on disk, in a temporary folder of ``folder``
    (default: the system's temporary folder; ``min_bytes`` default: [`MIN_BYTES`][bvlos.workflow.spill.MIN_BYTES]).
    Other values, and arrays already mapped, are kept as they are."""
    least = MIN_BYTES if min_bytes is None else min_bytes
    with tempfile.TemporaryDirectory(prefix="bvlos-spill-", dir=folder, ignore_cleanup_errors=True) as tmp:
        return _spilled(value, Path(tmp), least, {})


def _spilled(value: Any, folder: Path, min_bytes: int, done: dict[int, Any]) -> Any:
    """``value`` spilled; ``done``: what each object already visited became (an array shared by two fields is
    written once, and stays shared)."""
    key = id(value)
    if key in done:
        return done[key][1]
    new = value
    if isinstance(value, np.ndarray):
        if not (isinstance(value, np.memmap) or value.base is not None and isinstance(value.base, np.memmap)):
            if value.nbytes >= min_bytes and not value.dtype.hasobject:
                path = folder / f"{len(done)}.npy"
                np.save(path, value, allow_pickle=False)
                new = np.load(path, mmap_mode="r", allow_pickle=False)
                try:
                    os.unlink(path)  # the mapping keeps the data (POSIX); elsewhere the folder goes at the end
                except OSError:
                    pass
    elif dataclasses.is_dataclass(value) and not isinstance(value, type):
        changes = {}
        for f in dataclasses.fields(value):
            if f.init:
                old = getattr(value, f.name)
                spilled = _spilled(old, folder, min_bytes, done)
                if spilled is not old:
                    changes[f.name] = spilled
        if changes:
            new = dataclasses.replace(value, **changes)
    done[key] = (value, new)  # the value kept alive so that its id is not reused while this runs
    return new
