"""Large search buffers whose pages are mapped in one call rather than one fault at a time.

A search writes its distance and predecessor arrays (12 bytes per vertex each way, hundreds of MB at
city scale) in random order, so each 4 KiB page of fresh memory is faulted in on its own, in the
middle of the search. On the virtual machines this project runs on a fault is expensive (fresh
memory costs about 2.5 ms per MB faulted page by page, 0.4 ms per MB mapped at once with
``MAP_POPULATE``); at 1000 × 1000 × 12 cubes the searches of ``plan_area`` took about 1 s less with
populated buffers (``pipeline/bench_city.py``). :func:`full` asks for populated pages where the
platform has ``MAP_POPULATE`` (Linux) and falls back to :func:`numpy.full` elsewhere, for small
arrays, and for searches expected to reach a small part of the box (which then fault in only the
pages they touch: :func:`bvlos.plan.search.solve_implicit` decides).
"""

from __future__ import annotations

import mmap

import numpy as np
from numpy.typing import DTypeLike, NDArray

#: Below this many bytes numpy's allocator is used.
POPULATE_MIN_BYTES = 1 << 24


def full(n: int, fill_value: float, dtype: DTypeLike = np.float64, *, populate: bool = True) -> NDArray:
    """A 1-D array of ``n`` elements set to ``fill_value``, its pages mapped at once when large and ``populate``.

    The memory is released when the array (and every view of it) is garbage-collected.
    """
    dt = np.dtype(dtype)
    nbytes = int(n) * dt.itemsize
    flag = getattr(mmap, "MAP_POPULATE", 0)
    if not populate or nbytes < max(POPULATE_MIN_BYTES, 1) or not flag:
        return np.full(n, fill_value, dtype=dt)
    try:
        buf = mmap.mmap(-1, nbytes, flags=mmap.MAP_PRIVATE | mmap.MAP_ANONYMOUS | flag)
    except OSError:  # not enough memory to map it all now: numpy's lazy allocation decides
        return np.full(n, fill_value, dtype=dt)
    out = np.frombuffer(buf, dtype=dt, count=int(n))
    out.fill(fill_value)
    return out
