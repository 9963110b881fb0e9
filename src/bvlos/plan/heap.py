"""The 4-ary min-heap of the compiled Dijkstra kernels: keys (distance) and vertex ids in two arrays.

Entries are ordered by (distance, vertex id), which makes the pop order a function of the set of
entries alone (the tie-break of [`bvlos.plan.search`][bvlos.plan.search]). The caller owns the arrays and the size
and ensures capacity before a push. The explicit (reference) kernels call [`pop`][bvlos.plan.heap.pop]; the implicit
ones write it out inline, as their tower lookups (a numba call with array arguments costs a reference
count per array, a third of the search time there). The implicit one-way kernel keeps only the entries of its
current key range here, the others in far buckets ([`bvlos.plan.farbuckets`][bvlos.plan.farbuckets]).
"""

from __future__ import annotations

import numba


@numba.njit(cache=True)
def before(ka, va, kb, vb):
    """Heap order: (distance, vertex id)."""
    return ka < kb or (ka == kb and va < vb)


@numba.njit(cache=True)
def push(hkey, hid, size, d, v):
    """Push (d, v) on the heap ``hkey, hid`` of ``size`` entries (the caller ensures capacity)."""
    i = size
    while i > 0:
        parent = (i - 1) >> 2
        if not before(d, v, hkey[parent], hid[parent]):
            break
        hkey[i] = hkey[parent]
        hid[i] = hid[parent]
        i = parent
    hkey[i] = d
    hid[i] = v


@numba.njit(cache=True, inline="always")
def sift_down(hkey, hid, size, i, d, v):
    """Put (d, v) at position ``i`` of a heap of ``size`` entries whose subtrees below ``i`` are heaps, moving the
    lesser children up."""
    while True:
        c = 4 * i + 1
        if c >= size:
            break
        best, bk, bv = c, hkey[c], hid[c]
        for c2 in range(c + 1, min(c + 4, size)):
            if hkey[c2] < bk or (hkey[c2] == bk and hid[c2] < bv):
                best, bk, bv = c2, hkey[c2], hid[c2]
        if not (bk < d or (bk == d and bv < v)):
            break
        hkey[i] = bk
        hid[i] = bv
        i = best
    hkey[i] = d
    hid[i] = v


@numba.njit(cache=True, inline="always")
def pop(hkey, hid, size):
    """Remove the minimum of a heap of ``size`` ≥ 1 entries; returns it as (d, v). The size is then size - 1."""
    du, u = hkey[0], hid[0]
    size -= 1
    if size > 0:
        sift_down(hkey, hid, size, 0, hkey[size], hid[size])
    return du, u
