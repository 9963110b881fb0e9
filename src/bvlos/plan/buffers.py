"""Large search buffers whose pages are mapped in one call rather than one fault at a time.

A search writes its distance and predecessor arrays (12 bytes per vertex each way, hundreds of MB at
city scale) in random order, so each 4 KiB page of fresh memory is faulted in on its own, in the
middle of the search. Where faults are expensive (virtual machines), mapping the pages at once with
``MAP_POPULATE`` costs several times less per MB than faulting them page by page (``pipeline/bench_city.py``
measures the searches both ways). [`full`][bvlos.plan.buffers.full] asks for populated pages where the
platform has ``MAP_POPULATE`` (Linux) and falls back to `numpy.full` elsewhere, for small
arrays, and for searches expected to reach a small part of the box (which then fault in only the
pages they touch: [`bvlos.plan.search.solve_implicit`][bvlos.plan.search.solve_implicit] decides).

[`zeros`][bvlos.plan.buffers.zeros] is for arrays that start at zero (the distance labels of
[`bvlos.plan.labels`][bvlos.plan.labels]): fresh anonymous pages are zero, so a populated map needs no fill, and an
unpopulated one costs nothing until a page is written. It maps the unpopulated ones itself, in 4 KiB pages: numpy asks
for transparent huge pages on large arrays, and a search that writes a few vertices per 2 MiB then
faults in and zeroes all of it: 512 times the memory the search needs.
"""

from __future__ import annotations

import mmap

import numpy as np
from numpy.typing import DTypeLike, NDArray

#: Below this many bytes numpy's allocator is used.
POPULATE_MIN_BYTES = 1 << 24
#: A search expected to reach this share of the box maps its buffers at once (`bvlos.plan.search.solve_implicit`).
POPULATE_SHARE = 0.25


def _mapped(nbytes: int, populate: bool = True) -> mmap.mmap | None:
    """An anonymous private map of ``nbytes``, its pages mapped at once if ``populate``. None (numpy's
    allocator decides then) below [`POPULATE_MIN_BYTES`][bvlos.plan.buffers.POPULATE_MIN_BYTES], when ``populate`` is
    asked for on a platform
    without ``MAP_POPULATE``, or when the map fails."""
    flag = getattr(mmap, "MAP_POPULATE", 0)
    if nbytes < max(POPULATE_MIN_BYTES, 1) or (populate and not flag):
        return None
    try:
        return mmap.mmap(-1, nbytes, flags=mmap.MAP_PRIVATE | mmap.MAP_ANONYMOUS | (flag if populate else 0))
    except (OSError, AttributeError):  # not enough memory to map it all now, or no anonymous maps here
        return None


def zeros(n: int, dtype: DTypeLike = np.float64, *, populate: bool = True) -> NDArray:
    """A 1-D array of ``n`` zeros, its pages mapped at once when large and ``populate``, else faulted in
    4 KiB at a time as they are written. The memory is released when the array (and every view of it)
    is garbage-collected."""
    dt = np.dtype(dtype)
    buf = _mapped(int(n) * dt.itemsize, populate)
    return np.zeros(n, dtype=dt) if buf is None else np.frombuffer(buf, dtype=dt, count=int(n))


def full(n: int, fill_value: float, dtype: DTypeLike = np.float64, *, populate: bool = True) -> NDArray:
    """A 1-D array of ``n`` elements set to ``fill_value``, its pages mapped at once when large and ``populate``.

    The memory is released when the array (and every view of it) is garbage-collected.
    """
    dt = np.dtype(dtype)
    buf = _mapped(int(n) * dt.itemsize) if populate else None
    if buf is None:
        return np.full(n, fill_value, dtype=dt)
    out = np.frombuffer(buf, dtype=dt, count=int(n))
    out.fill(fill_value)
    return out
