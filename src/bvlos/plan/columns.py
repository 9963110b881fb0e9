"""The column order of the implicit search: the cubes of one ground cell next to each other.

The model numbers cubes level by level (flat index ``(z-1)·m·n + y·n + x``), so a cube's 26
neighbours lie in nine runs up to ``m·n`` entries apart: at city scale (10⁶ ground cells) every
move of the search reads tower lists and distances megabytes apart, and the search is bound by
cache and TLB misses. The implicit search therefore stores its tables in **column order**

    q = (y·n + x)·h + (z - 1),

where the neighbours of a cube lie in three runs of ``3·h`` entries, ``n·h`` apart, so a move reads
memory close to the one before (``pipeline/bench_city.py`` measures the gain at city scale). Within a cube
the pairs keep their order
(by tower), so a column-ordered pair ``k`` of column cube ``q`` is the canonical pair
``indptr[c] + (k - col_indptr[q])`` of the canonical cube ``c``.

The searches break ties by these column ids ([`bvlos.plan.search`][bvlos.plan.search], "Tie-break"); the explicit
reference search renumbers its graph in the same order, so that both return the same routes.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray


def column_of(flat: NDArray[np.integer] | int, shape3d: tuple[int, int, int]) -> NDArray[np.int64]:
    """Column cube index of canonical flat cube indices (int64, the shape of ``flat``)."""
    h, m, n = shape3d
    flat = np.asarray(flat, dtype=np.int64)
    z, y, x = flat // (m * n), (flat // n) % m, flat % n
    return (y * n + x) * h + z


def canonical_of(q: NDArray[np.integer] | int, shape3d: tuple[int, int, int]) -> NDArray[np.int64]:
    """Canonical flat index of column cube indices (int64, the shape of ``q``)."""
    h, m, n = shape3d
    q = np.asarray(q, dtype=np.int64)
    z, r = q % h, q // h
    return (z * m + r // n) * n + r % n
