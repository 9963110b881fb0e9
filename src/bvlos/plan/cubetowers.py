"""The towers each cube sees, as compressed rows over the flat cube index.

This is the per-cube view of the (cube, tower) pairs that both searches (the explicit CSR graph
and the implicit search) and the smoothing of flown lines read. Flat cube index:
``(z-1)·m·n + y·n + x`` ([`bvlos.grid.Grid.flat_index`][bvlos.grid.Grid.flat_index]).
"""

from __future__ import annotations

from dataclasses import dataclass

import numba
import numpy as np
from numpy.typing import NDArray

from bvlos.threads import PARALLEL_KERNELS

_ARRAYS = ("indptr", "tower", "link", "handover_success", "sinr_db", "power_dbm")


@dataclass(frozen=True)
class CubeTowers:
    """Pairs grouped by cube.

    Attributes
    ----------
    shape3d
        (h, m, n) of the box.
    indptr
        int64 (h·m·n + 1,): the pairs of cube ``f`` are ``indptr[f]:indptr[f+1]``.
    tower
        int32 or int64 (P,): tower index of each pair, increasing within a cube.
    link
        float64 (P,): L(c, t) of each pair, in (0, 1].
    handover_success
        float64 (P,): P_HSR of attaching to (or handing over to) the pair's tower in that cube.
    sinr_db
        float32 (P,): the median SINR of each pair, dB (the 3GPP aerial model), or None: a model without
        interference (the paper preset, the physical model).
    power_dbm
        float32 (P,): the expected received power (RSRP) of each pair, dBm (the physical and 3GPP models), or None
        (the paper preset).

    The arrays are read-only (a read-only view of an array given writable): the pairs reused from the stage cache are
    read-only memory maps, and numba compiles a kernel once per argument type, a read-only array being a type of its
    own, so pairs built and pairs reused reach the kernels as one type (one compilation, one cache entry).
    """

    shape3d: tuple[int, int, int]
    indptr: NDArray[np.int64]
    tower: NDArray[np.integer]
    link: NDArray[np.float64]
    handover_success: NDArray[np.float64]
    sinr_db: NDArray[np.float32] | None = None
    power_dbm: NDArray[np.float32] | None = None

    def __post_init__(self) -> None:
        self._freeze()
        for name in ("sinr_db", "power_dbm"):
            values = getattr(self, name)
            if values is not None and values.shape != self.tower.shape:
                raise ValueError(f"{name} has the shape {values.shape}, not the pairs' {self.tower.shape}")

    def _freeze(self) -> None:
        for name in _ARRAYS:
            values = getattr(self, name)
            if isinstance(values, np.ndarray) and values.flags.writeable:
                values = values.view()
                values.flags.writeable = False
                object.__setattr__(self, name, values)

    def __setstate__(self, state: dict[str, object]) -> None:  # unpickled (a Dask worker): read-only as built
        self.__dict__.update(state)
        self._freeze()

    @classmethod
    def from_pairs(
        cls,
        shape3d: tuple[int, int, int],
        cube: NDArray[np.int64],
        tower: NDArray[np.int64],
        link: NDArray[np.float64],
        handover_success: float | NDArray[np.float64] = 0.5,
        *,
        sinr_db: NDArray[np.float32] | None = None,
        power_dbm: NDArray[np.float32] | None = None,
    ) -> CubeTowers:
        """Group (flat cube, tower) pairs; they need not be sorted. ``sinr_db`` and ``power_dbm`` (P,) of the pairs
        as given, or None (stored as float32)."""
        h, m, n = shape3d
        cube = np.asarray(cube, dtype=np.int64)
        tower = np.asarray(tower, dtype=np.int64)
        if cube.shape != tower.shape or cube.ndim != 1:
            raise ValueError(f"cube and tower must be 1-D arrays of one length, not {cube.shape} and {tower.shape}")
        p_hsr = np.broadcast_to(np.asarray(handover_success, dtype=float), cube.shape)
        link = np.asarray(link, dtype=float)
        sinr = None if sinr_db is None else np.asarray(sinr_db, dtype=np.float32)
        power = None if power_dbm is None else np.asarray(power_dbm, dtype=np.float32)
        counts = np.bincount(cube, minlength=h * m * n)
        indptr = np.zeros(h * m * n + 1, dtype=np.int64)
        np.cumsum(counts, out=indptr[1:])
        ordered = cube.size < 2 or bool(
            np.all((cube[1:] > cube[:-1]) | ((cube[1:] == cube[:-1]) & (tower[1:] > tower[:-1])))
        )
        if ordered:  # the pair enumerators already sort by cube then tower: no copy
            return cls((int(h), int(m), int(n)), indptr, tower, link, np.ascontiguousarray(p_hsr), sinr, power)
        order = np.lexsort((tower, cube))
        return cls(
            shape3d=(int(h), int(m), int(n)),
            indptr=indptr,
            tower=tower[order],
            link=link[order],
            handover_success=np.ascontiguousarray(p_hsr[order]),
            sinr_db=None if sinr is None else sinr[order],
            power_dbm=None if power is None else power[order],
        )

    @property
    def n_pairs(self) -> int:
        return int(self.tower.size)

    def covered(self) -> NDArray[np.bool_]:
        """bool (h, m, n): cubes that see at least one tower."""
        return (np.diff(self.indptr) > 0).reshape(self.shape3d)

    def best_links(self) -> tuple[NDArray[np.float32], NDArray[np.uint16]]:
        """Per cube, the best L over its towers (float32 (h, m, n), 0 without one) and their number (uint16,
        saturating): [`bvlos.model.pairs.coverage_levels`][bvlos.model.pairs.coverage_levels] and
        [`usable_towers_per_cube`][bvlos.model.pairs.usable_towers_per_cube] of the pairs, in one pass over the cubes
        that
        allocates only the two results (no per-pair temporaries)."""
        link = np.empty(self.indptr.size - 1, dtype=np.float32)
        count = np.empty(self.indptr.size - 1, dtype=np.uint16)
        with PARALLEL_KERNELS:
            _best_links(self.indptr, self.link, link, count)
        return link.reshape(self.shape3d), count.reshape(self.shape3d)

    def best_pairs(self) -> NDArray[np.int64]:
        """int64 (h, m, n): per cube the index (into the pair arrays) of its best pair, the highest L (a tie: the
        lower tower, the first of the cube's pairs), -1 for a cube without one: the pair behind
        [`best_links`][bvlos.plan.cubetowers.CubeTowers.best_links]."""
        best = np.empty(self.indptr.size - 1, dtype=np.int64)
        with PARALLEL_KERNELS:
            _best_pairs(self.indptr, self.link, best)
        return best.reshape(self.shape3d)

    def best_pair_values(self, values: NDArray[np.floating]) -> NDArray[np.float32]:
        """float32 (h, m, n): ``values`` (P,) of each cube's best pair
        ([`best_pairs`][bvlos.plan.cubetowers.CubeTowers.best_pairs]), NaN for a cube without a pair (e.g.
        ``sinr_db``: the SINR layer)."""
        values = np.asarray(values)
        if values.shape != self.tower.shape:
            raise ValueError(f"values have the shape {values.shape}, not the pairs' {self.tower.shape}")
        out = np.empty(self.indptr.size - 1, dtype=np.float32)
        with PARALLEL_KERNELS:
            _best_pair_values(self.indptr, self.link, values, out)
        return out.reshape(self.shape3d)

    def pairs_of(self, flat: int) -> slice:
        """The slice of the pair arrays that belongs to cube ``flat``."""
        return slice(int(self.indptr[flat]), int(self.indptr[flat + 1]))


@numba.njit(cache=True, parallel=True)
def _best_links(indptr, link, best, count):
    for c in numba.prange(best.size):
        lo, hi = indptr[c], indptr[c + 1]
        top = 0.0
        for j in range(lo, hi):
            if link[j] > top:
                top = link[j]
        best[c] = top
        count[c] = min(hi - lo, 65535)


@numba.njit(cache=True)
def _best_pair(indptr, link, c):
    """The pair of cube ``c`` with the highest L, the first on a tie; -1 without one (as `_best_links` picks it)."""
    lo, hi = indptr[c], indptr[c + 1]
    best, top = -1, 0.0
    for j in range(lo, hi):
        if best < 0 or link[j] > top:
            best, top = j, link[j]
    return best


@numba.njit(cache=True, parallel=True)
def _best_pairs(indptr, link, best):
    for c in numba.prange(best.size):
        best[c] = _best_pair(indptr, link, np.int64(c))  # prange's index is uint64 in the gufunc: one signature


@numba.njit(cache=True, parallel=True)
def _best_pair_values(indptr, link, values, out):
    for c in numba.prange(out.size):
        j = _best_pair(indptr, link, np.int64(c))
        out[c] = values[j] if j >= 0 else np.nan
