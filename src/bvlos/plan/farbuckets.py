"""The far part of the implicit searches' priority queue: entries above the current key range kept in buckets.

A corridor's A* holds up to about 2 M entries in its heap (23 MB of keys and ids), and a pop of a 4-ary heap that
large walks about ten levels of it, most of them outside the processor's caches. Most entries wait far above the
minimum: a vertex's key is its distance plus its bound, and the search pops keys in increasing order. So the queue
is two parts (measured in `docs/region.md#far-buckets`: the same searches 15-22 % faster):

- the **near heap** (the 4-ary heap of [`bvlos.plan.heap`][bvlos.plan.heap] in ``hkey``, ``hid``) holds every entry
  whose *bucket number* is at most the current one ``C``;
- the **far buckets** (here) hold the others, unsorted, one bucket per number above ``C``: a circular array of
  [`N_BUCKETS`][bvlos.plan.farbuckets.N_BUCKETS] buckets for a window of numbers fixed at the last rebuild, and one
  overflow bucket for the numbers beyond it.

An entry's bucket number is ``floor((key - base) · scale)``, a non-decreasing function of the key, so every entry of the
near heap comes before every far entry, and a bucket's entries before the next one's. When the near heap is empty,
the next non-empty bucket is moved into it and heapified ([`refill`][bvlos.plan.farbuckets.refill]). The pop order is
therefore the 4-ary heap's alone: by (key, vertex id), whatever the buckets. Stale entries are skipped by the kernel as
before.

Until the near heap first holds more than [`SPILL`][bvlos.plan.farbuckets.SPILL] entries every key is near, so a small
search is the 4-ary heap alone. ``base`` and ``scale`` are set when the buckets are rebuilt (the least key the base,
the first bucket as wide as the least [`TARGET`][bvlos.plan.farbuckets.TARGET] keys): when the near heap
[spills][bvlos.plan.farbuckets.spill] into them, when the window is used up but the overflow is not, and when the
bucket moved into the near heap holds more than 4 × or fewer than 1/16 of ``TARGET`` entries. Other than for the
overflow, a rebuild waits until a quarter as many entries as the far buckets hold have been moved into the near heap
since the last one, so the rebuilds cost O(1) per pop. Each bucket is a list of blocks of
[`BLOCK`][bvlos.plan.farbuckets.BLOCK] entries from one pool (``key``, ``vid``, ``nxt``), so appending to it writes
memory in order.
"""

from __future__ import annotations

from typing import NamedTuple

import numba
import numpy as np
from numpy.typing import DTypeLike, NDArray

from bvlos.plan.heap import sift_down

#: Entries per block of the pool.
BLOCK = 256
#: Buckets of the circular window (an overflow bucket holds the numbers beyond it).
N_BUCKETS = 1024
#: The entries a bucket should hold when it is moved into the near heap.
TARGET = 4096
#: The near heap's size beyond which its entries are put in buckets again (when a rebuild is due).
SPILL = 16 * TARGET

_OVERFLOW = N_BUCKETS
_SLOTS = N_BUCKETS + 1
_UNSIZED = np.iinfo(np.int64).max // 4
# imeta: the current bucket number, the first number of the overflow, the free list's head, the free blocks, the far
# entries, the entries moved to the near heap since the last rebuild, the target and spill sizes, then per slot its
# head block, the fill of its head block and its entries
_C, _LIMIT, _FREE, _N_FREE, _N_FAR, _POPS, _TARGET, _SPILL = 0, 1, 2, 3, 4, 5, 6, 7
_HEAD = 8
_FILL = _HEAD + _SLOTS
_COUNT = _FILL + _SLOTS
_IMETA = _COUNT + _SLOTS


class FarBuckets(NamedTuple):
    """The far buckets of one search (see the module)."""

    key: NDArray[np.float64]  # (blocks·BLOCK,): the pool's keys
    vid: NDArray[np.integer]  # (blocks·BLOCK,): the pool's vertex ids
    nxt: NDArray[np.int64]  # (blocks,): the next block of a bucket's list, or of the free list (-1: none)
    meta: NDArray[np.float64]  # (2,): base, scale (1 / bucket width; 0: every key in one number)
    imeta: NDArray[np.int64]  # (_IMETA,): the counters and per slot its list (see above)


def far_buckets(
    n_blocks: int = 4 * _SLOTS, id_dtype: DTypeLike = np.int32, target: int = TARGET, spill_size: int = SPILL
) -> FarBuckets:
    """Empty far buckets with a pool of ``n_blocks`` blocks, ids of ``id_dtype``, buckets of about ``target`` entries
    and a near heap put in buckets beyond ``spill_size`` entries (the defaults [`TARGET`][bvlos.plan.farbuckets.TARGET]
    and [`SPILL`][bvlos.plan.farbuckets.SPILL]; the tests use small ones). Until the near heap first
    [spills][bvlos.plan.farbuckets.spill], every key is near."""
    nxt = np.arange(1, n_blocks + 1, dtype=np.int64)
    nxt[-1] = -1
    imeta = np.zeros(_IMETA, dtype=np.int64)
    imeta[_C] = imeta[_LIMIT] = _UNSIZED
    imeta[_FREE], imeta[_N_FREE] = 0, n_blocks
    imeta[_TARGET], imeta[_SPILL] = max(1, target), max(1, spill_size)
    imeta[_HEAD : _HEAD + _SLOTS] = -1
    return FarBuckets(np.empty(n_blocks * BLOCK), np.empty(n_blocks * BLOCK, dtype=id_dtype), nxt, np.zeros(2), imeta)


def grown_buckets(far: FarBuckets) -> FarBuckets:
    """``far`` with its pool doubled (its entries kept)."""
    n = far.nxt.size
    nxt = np.concatenate([far.nxt, np.arange(n + 1, 2 * n + 1, dtype=np.int64)])
    nxt[-1] = far.imeta[_FREE]  # the new blocks, then the old free list
    imeta = far.imeta.copy()
    imeta[_FREE] = n
    imeta[_N_FREE] += n
    return FarBuckets(
        np.concatenate([far.key, np.empty_like(far.key)]), np.concatenate([far.vid, np.empty_like(far.vid)]), nxt,
        far.meta.copy(), imeta,
    )  # fmt: skip


@numba.njit(cache=True)
def far_entries(far):
    """The entries in the far buckets."""
    return far.imeta[_N_FAR]


@numba.njit(cache=True)
def short_of_blocks(far, near, spare):
    """Whether the pool lacks room: fewer than ``spare`` free blocks, or too few blocks to rebuild the buckets with
    ``near`` more entries (the near heap's)."""
    return far.imeta[_N_FREE] < spare or far.nxt.size < (far.imeta[_N_FAR] + near) // BLOCK + 2 * _SLOTS


@numba.njit(cache=True, inline="always")
def spill_due(far, size):
    """Whether a near heap of ``size`` entries should be put in buckets again: it is larger than the spill size
    ([`SPILL`][bvlos.plan.farbuckets.SPILL]) and a rebuild is due (see the module)."""
    return size > far.imeta[_SPILL] and 4 * far.imeta[_POPS] >= far.imeta[_N_FAR]


@numba.njit(cache=True, inline="always")
def is_near(meta, imeta, d):
    """Whether key ``d`` belongs in the near heap (its bucket number at most the current one)."""
    return (d - meta[0]) * meta[1] < imeta[_C] + 1


@numba.njit(cache=True, inline="always")
def _append(far, slot, d, v):
    """Append (d, v) to the list of ``slot`` (the caller ensures a free block)."""
    imeta = far.imeta
    head = imeta[_HEAD + slot]
    fill = imeta[_FILL + slot]
    if head < 0 or fill == BLOCK:
        block = imeta[_FREE]
        imeta[_FREE] = far.nxt[block]
        imeta[_N_FREE] -= 1
        far.nxt[block] = head
        imeta[_HEAD + slot] = block
        head = block
        fill = 0
    far.key[head * BLOCK + fill] = d
    far.vid[head * BLOCK + fill] = v
    imeta[_FILL + slot] = fill + 1
    imeta[_COUNT + slot] += 1
    imeta[_N_FAR] += 1


@numba.njit(cache=True, inline="always")
def push_far(far, d, v):
    """Put (d, v), whose key is not near ([`is_near`][bvlos.plan.farbuckets.is_near]), in its bucket (the caller ensures
    a free block, as [`ready_to_pop`][bvlos.plan.farbuckets.ready_to_pop] does)."""
    number = np.floor((d - far.meta[0]) * far.meta[1])
    if number >= far.imeta[_LIMIT]:
        _append(far, _OVERFLOW, d, v)
    else:
        _append(far, np.int64(number) % N_BUCKETS, d, v)


@numba.njit(cache=True)
def _release(far, slot):
    """Empty the list of ``slot``, its blocks back on the free list."""
    imeta = far.imeta
    block = imeta[_HEAD + slot]
    while block >= 0:
        after = far.nxt[block]
        far.nxt[block] = imeta[_FREE]
        imeta[_FREE] = block
        imeta[_N_FREE] += 1
        block = after
    imeta[_N_FAR] -= imeta[_COUNT + slot]
    imeta[_HEAD + slot] = -1
    imeta[_FILL + slot] = 0
    imeta[_COUNT + slot] = 0


@numba.njit(cache=True)
def _gather(far, slot, keys, ids, start):
    """Copy the entries of ``slot`` to ``keys``, ``ids`` from ``start``; returns the index after the last."""
    block = far.imeta[_HEAD + slot]
    fill = far.imeta[_FILL + slot]
    i = start
    while block >= 0:
        for e in range(fill):
            keys[i] = far.key[block * BLOCK + e]
            ids[i] = far.vid[block * BLOCK + e]
            i += 1
        block = far.nxt[block]
        fill = BLOCK
    return i


@numba.njit(cache=True)
def _rebuild(far, extra_keys, extra_ids, width):
    """Put every far entry and the ``extra`` ones in new buckets of ``width`` (≤ 0: the width that puts the least
    [`TARGET`][bvlos.plan.farbuckets.TARGET] entries in the first), numbered from the least key (the near heap must be
    empty: the current number becomes -1). False, nothing changed, when the pool is too small for them."""
    imeta, meta = far.imeta, far.meta
    total = imeta[_N_FAR] + extra_keys.size
    if short_of_blocks(far, extra_keys.size, 0):
        return False
    keys = np.empty(total)
    ids = np.empty(total, dtype=far.vid.dtype)
    i = 0
    for slot in range(_SLOTS):
        i = _gather(far, slot, keys, ids, i)
        _release(far, slot)
    keys[i:] = extra_keys
    ids[i:] = extra_ids
    low, high = keys.min(), keys.max()
    if width <= 0.0:
        k = min(imeta[_TARGET], total) - 1
        width = np.partition(keys, k)[k] - low
        if not width > 0.0:
            width = (high - low) * 2.0 / N_BUCKETS
    scale = 1.0 / width if width > 0.0 else 0.0
    meta[0], meta[1] = low, scale if scale < np.inf else 0.0
    imeta[_C] = -1
    imeta[_LIMIT] = N_BUCKETS - 1  # numbers 0 .. N_BUCKETS - 2 in the window: one slot each
    imeta[_POPS] = 0
    for j in range(total):
        push_far(far, keys[j], ids[j])
    return True


@numba.njit(cache=True)
def _heapify(hkey, hid, size):
    """Make ``hkey[:size], hid[:size]`` a 4-ary heap by (key, id), sifting down from the last parent."""
    for top in range((size - 2) // 4, -1, -1):
        sift_down(hkey, hid, size, top, hkey[top], hid[top])


@numba.njit(cache=True)
def refill(far, hkey, hid, spare):
    """Move the next non-empty bucket into the empty near heap ``hkey, hid``, heapified; returns its size (0: the far
    buckets are empty too), or -1 when the heap lacks room for it and ``spare`` more entries, or the pool for a
    rebuild (grow them and call again). Rebuilds the buckets first when only the overflow holds entries, or (at most
    once per refill, when a rebuild is due) when the bucket holds more than 4 × or fewer than 1/16 of
    [`TARGET`][bvlos.plan.farbuckets.TARGET] entries."""
    imeta, meta = far.imeta, far.meta
    if imeta[_N_FAR] == 0:
        return 0
    none_keys = np.empty(0)
    none_ids = np.empty(0, dtype=far.vid.dtype)
    adapted = False
    while True:
        slot = -1
        number = imeta[_C] + 1
        while number < imeta[_LIMIT]:
            if imeta[_COUNT + number % N_BUCKETS] > 0:
                slot = number % N_BUCKETS
                break
            number += 1
        if slot < 0:  # only the overflow holds entries
            if not _rebuild(far, none_keys, none_ids, 0.0):
                return -1
            continue
        count = imeta[_COUNT + slot]
        target = imeta[_TARGET]
        if not adapted and meta[1] > 0.0 and 4 * imeta[_POPS] >= imeta[_N_FAR]:
            if count > 4 * target or 16 * count < target:
                adapted = True
                if not _rebuild(far, none_keys, none_ids, target / (count * meta[1])):
                    return -1
                continue
        if count + spare > hkey.size:
            return -1
        _gather(far, slot, hkey, hid, 0)
        _release(far, slot)
        imeta[_C] = number
        imeta[_POPS] += count
        _heapify(hkey, hid, count)
        return count


@numba.njit(cache=True)
def spill(far, hkey, hid, size, spare):
    """Put the near heap's ``size`` entries in buckets with the far ones, rebuilt, and refill it
    ([`refill`][bvlos.plan.farbuckets.refill]); returns its new size, or -1 when the pool is too small (grow it and call
    again; nothing changed)."""
    if not _rebuild(far, hkey[:size].copy(), hid[:size].copy(), 0.0):
        return -1
    return refill(far, hkey, hid, spare)


@numba.njit(cache=True, inline="always")
def ready_to_pop(far, hkey, hid, size, spare):
    """Make the near heap of ``size`` entries hold the queue's least entry before a pop, with room for ``spare`` more
    entries and pool blocks: refilled when empty, spilled when due. Returns (its size, whether to pop): False when
    the queue is empty (size 0, ``far`` empty) or the heap or the pool is short of room (grow them:
    [`grown_queue`][bvlos.plan.search.grown_queue])."""
    if size == 0:
        size = refill(far, hkey, hid, spare)
        if size <= 0:
            return 0, False
    elif spill_due(far, size):
        got = spill(far, hkey, hid, size, spare)
        if got < 0:
            return size, False
        size = got
    return size, size + spare <= hkey.size and far.imeta[_N_FREE] > spare


@numba.njit(cache=True)
def far_ids(far):
    """The vertex ids of every far entry (int64)."""
    out = np.empty(far.imeta[_N_FAR], dtype=np.int64)
    keys = np.empty(out.size)
    i = 0
    for slot in range(_SLOTS):
        i = _gather(far, slot, keys, out, i)
    return out
