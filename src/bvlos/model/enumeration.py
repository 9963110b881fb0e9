"""Every (cell, tower) pair of the physical link model, enumerated tower by tower: the exhaustive kernel.

[`enumerate_pairs`][bvlos.model.enumeration.enumerate_pairs] gives every (free cube, visible tower) pair, or keeps the
``max_towers`` strongest towers of each cube, with the same link budget as
[`bvlos.model.radio.physical_link`][bvlos.model.radio.physical_link]. It serves the models that
[`bvlos.model.strongest`][bvlos.model.strongest] does not rank nearest first (``max_towers = None``,
``visibility = "square"``), through
[`bvlos.model.pairs.candidate_pairs`][bvlos.model.pairs.candidate_pairs] and
[`bvlos.model.strongest.cube_links`][bvlos.model.strongest.cube_links], and it is the reference the nearest-first
ranking is tested against; it calls neither of them. [`Pairs`][bvlos.model.enumeration.Pairs] (its result) and
[`obstacle_layer`][bvlos.model.enumeration.obstacle_layer] (the check of the obstacle input) are shared with them.

Algorithm
---------
One pass per tower and level over the ground cells within range of the tower (the box clipped to
``max_range_m``, or to the paper's square), in float64, with the same code as
[`physical_link`][bvlos.model.radio.physical_link] ([`received_power`][bvlos.model.radio.received_power],
[`usable_pairs`][bvlos.model.radio.usable_pairs]), so the powers that rank the towers are the ones it reports. With
``max_towers = k`` the k best of every cube are kept in place and a tower replaces the weakest only when
strictly stronger; the towers come in increasing order, so ties go to the lower tower index.

Exactness
---------
With k, two screens skip work without changing the pairs:
cubes where an upper bound of the tower's power (no pattern loss, the smaller excess loss, plus 1e-9 dB for
rounding) cannot beat the cube's k-th best are not evaluated, and under ``line_of_sight = "obstacles"`` the
tower's viewshed is computed only for the ground cells where its LoS or NLoS power could.

Memory and cost
---------------
With k, ``13·k`` bytes per cube (float64 power, int32 tower and bool clear flag per slot); without, the pairs
themselves (16 bytes each). Time is
``O(Σ_t |cells in range of t| · h)`` plus one viewshed per tower under ``"obstacles"``. A 200 x 200 x 12 box
of 10 m cells with 200 towers and k = 8 (3.6 M pairs) peaks at about 300 MB with
[`physical_link`][bvlos.model.radio.physical_link].

Pair order
----------
A pair is ``(flat cell, tower)`` with the flat cell index ``(z-1)·m·n + y·n + x`` of the cube
``(x, y, z)`` of an (h, m, n) box (z = 1..h) and the tower's index into the towers (T,).
[`Pairs`][bvlos.model.enumeration.Pairs] are sorted by flat cell index, then tower, without repeats, as
[`bvlos.plan.graph.build_graph`][bvlos.plan.graph.build_graph] takes them.
"""

from __future__ import annotations

import logging
import math
from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike, NDArray

from bvlos.config.parameters import PhysicalLink
from bvlos.model.propagation import path_loss_db
from bvlos.model.radio import TowerTx, check_towers, received_power, tx_of, usable_pairs
from bvlos.model.transmitters import Transmitters
from bvlos.model.viewshed import Viewshed

log = logging.getLogger(__name__)


@dataclass(frozen=True)
class Pairs:
    """(cell, tower) pairs sorted by flat cell index then tower.

    Attributes
    ----------
    cell, tower
        int64 (P,): flat cell index ``(z-1)·m·n + y·n + x`` and tower index.
    clear
        bool (P,): the ray from the antenna to the cube centre clears the obstacle layer; None when the
        model does not use the obstacle layer.
    """

    cell: NDArray[np.int64]
    tower: NDArray[np.int64]
    clear: NDArray[np.bool_] | None = None

    def __len__(self) -> int:
        return int(self.cell.size)


def obstacle_layer(
    model: PhysicalLink, obstacles: NDArray[np.floating] | None, shape: tuple[int, int]
) -> NDArray[np.float64] | None:
    """The obstacle tops as float64 (m, n) when ``model`` tests line of sight against them, else None.

    Raises ValueError when ``line_of_sight = "obstacles"`` and the layer is missing or not of ``shape``.
    """
    if model.line_of_sight != "obstacles":
        return None
    if obstacles is None:
        raise ValueError('line_of_sight = "obstacles" needs the obstacle layer (obstacles=...)')
    layer = np.asarray(obstacles, dtype=float)
    if layer.shape != shape:
        raise ValueError(f"obstacles have shape {layer.shape}; the box needs {shape}")
    return layer


def _range_cells(model: PhysicalLink, cell_size: float, h: int, m: int, n: int) -> int:
    if model.visibility == "square":
        return h
    if model.max_range_m is None:
        return m + n
    return int(math.floor(model.max_range_m / cell_size + 1e-9))


class _Collector:
    """The pairs kept by [`enumerate_pairs`][bvlos.model.enumeration.enumerate_pairs]: every usable one, or the k
    strongest of each cube in place.

    With k, slot arrays have one row per slot (float64 power, int32 tower, bool clear); a tower replaces the
    weakest slot only when strictly stronger, and the next slot to free is the weakest one, among equal
    ones the highest tower index (towers come in increasing order), so ties go to the lower tower.
    """

    def __init__(self, n_cells: int, k: int | None) -> None:
        self.k = k
        self.cells: list[NDArray[np.int64]] = []
        self.towers: list[NDArray[np.int64]] = []
        self.clears: list[NDArray[np.bool_]] = []
        if k is not None:
            self.power = np.full((k, n_cells), -np.inf)
            self.tower = np.full((k, n_cells), -1, dtype=np.int32)
            self.clear = np.zeros((k, n_cells), dtype=bool)
            self.worst = np.full(n_cells, -np.inf)
            self.evict = np.zeros(n_cells, dtype=np.intp)

    def add(self, flat: NDArray[np.int64], t: int, power: NDArray[np.float64], clear: NDArray[np.bool_]) -> None:
        """Offer tower t to the distinct cubes ``flat`` with their expected powers and clear flags."""
        if self.k is None:
            self.cells.append(flat)
            self.towers.append(np.full(flat.size, t, dtype=np.int64))
            self.clears.append(clear)
            return
        better = power > self.worst[flat]
        cube = flat[better]
        if cube.size == 0:
            return
        slot = self.evict[cube]
        self.power[slot, cube] = power[better]
        self.tower[slot, cube] = t
        self.clear[slot, cube] = clear[better]
        sub = self.power[:, cube]
        low = sub.min(axis=0)
        self.worst[cube] = low
        self.evict[cube] = np.argmax(np.where(sub == low, self.tower[:, cube], -2), axis=0)

    def pairs(self) -> tuple[NDArray[np.int64], NDArray[np.int64], NDArray[np.bool_]]:
        """(cell, tower, clear) sorted by cell then tower."""
        if self.k is None:
            cell = np.concatenate(self.cells) if self.cells else np.zeros(0, np.int64)
            tower = np.concatenate(self.towers) if self.towers else np.zeros(0, np.int64)
            clear = np.concatenate(self.clears) if self.clears else np.zeros(0, bool)
            order = np.lexsort((tower, cell))
            return cell[order], tower[order], clear[order]
        key = np.where(self.tower >= 0, self.tower, np.iinfo(np.int32).max)
        order = np.argsort(key, axis=0, kind="stable")
        towers = np.take_along_axis(self.tower, order, axis=0).T
        clears = np.take_along_axis(self.clear, order, axis=0).T
        filled = towers >= 0
        return np.nonzero(filled)[0].astype(np.int64), towers[filled].astype(np.int64), clears[filled]


#: dB added to the screening bound of `enumerate_pairs`, far above rounding errors (~1e-14 dB).
_GUARD_DB = 1e-9


def _pick(a: NDArray, idx: NDArray[np.intp] | None) -> NDArray:
    """``a`` at the indices ``idx``, or all of it."""
    return a if idx is None else a[idx]


@dataclass(frozen=True)
class _Window:
    """The ground cells within range of one tower (G,): column, row, offsets to the tower (cells), ``dx² + dy²``,
    ground distance (metres) and flat ground index ``y·n + x``."""

    gx: NDArray[np.int64]
    gy: NDArray[np.int64]
    dx: NDArray[np.float64]
    dy: NDArray[np.float64]
    g2: NDArray[np.float64]
    ground: NDArray[np.float64]
    flat: NDArray[np.int64]


def _window(col: int, row: int, radius: int, m: int, n: int, cell_size: float, model: PhysicalLink) -> _Window | None:
    """The ground cells of the box within ``radius`` cells of the tower at (col, row), and within
    ``max_range_m`` under ``visibility = "sensitivity"``; None when there is none."""
    x0, x1 = max(0, col - radius), min(n - 1, col + radius)
    y0, y1 = max(0, row - radius), min(m - 1, row + radius)
    if x0 > x1 or y0 > y1:
        return None
    gy, gx = np.divmod(np.arange((y1 - y0 + 1) * (x1 - x0 + 1)), x1 - x0 + 1)
    gx += x0
    gy += y0
    dx = (gx - col).astype(float)
    dy = (gy - row).astype(float)
    g2 = dx**2 + dy**2
    ground = cell_size * np.hypot(dx, dy)
    if model.visibility == "sensitivity" and model.max_range_m is not None:
        near = ground <= model.max_range_m
        gx, gy, dx, dy, g2, ground = gx[near], gy[near], dx[near], dy[near], g2[near], ground[near]
    if gx.size == 0:
        return None
    return _Window(gx, gy, dx, dy, g2, ground, gy * n + gx)


#: A level whose link budgets wait for the viewshed: (z, cells of the window, flat cube indices, P_r,LoS, P_r,NLoS).
_Pending = tuple[int, NDArray[np.intp] | None, NDArray[np.int64], NDArray[np.float64], NDArray[np.float64]]


class _Enumeration:
    """The state of [`enumerate_pairs`][bvlos.model.enumeration.enumerate_pairs] over the towers: the box, the model
    and the kept pairs."""

    def __init__(
        self,
        free: NDArray[np.bool_],
        cell_size: float,
        model: PhysicalLink,
        shed: Viewshed | None,
        kept: _Collector,
    ) -> None:
        h, m, n = free.shape
        self.h, self.mn = h, m * n
        self.free_flat = free.reshape(h, m * n)
        self.cell_size = cell_size
        self.model = model
        self.shed = shed
        self.kept = kept
        # with the k strongest, cubes a tower cannot enter are screened out first
        self.screen = kept.k is not None
        # with the k strongest kept, the viewshed is needed only where the LoS or NLoS power could beat the
        # cube's k-th best: a cube changes only through this tower while it is processed
        self.prune = shed is not None and kept.k is not None
        self.eta_min = min(model.excess_db)

    def tower(self, t: int, col: int, row: int, tx: TowerTx, w: _Window) -> None:
        """Offer tower t at ground cell (col, row) to the free cubes above its window, level by level."""
        free_t = self.free_flat[:, w.flat]
        gain = tx.eirp + (self.model.rx_gain_dbi - self.model.losses_db)
        min_alt = None
        if self.shed is not None and not self.prune:
            min_alt = self.shed.visible_altitude(int(col), int(row), float(tx.height), w.gx, w.gy)
        need = np.zeros(w.gx.size, dtype=bool)
        pending: list[_Pending] = []
        for z in range(1, self.h + 1):
            some, idx = self._cells(free_t[z - 1], w, z, tx, gain)
            if not some:
                continue
            flat_all = (z - 1) * self.mn + _pick(w.flat, idx)
            if self.prune:
                self._defer(z, idx, flat_all, w, tx, need, pending)
            else:
                self._offer(t, z, idx, flat_all, w, tx, min_alt)
        if pending:
            self._offer_pending(t, col, row, w, tx, need, pending)

    def _cells(
        self, sel: NDArray[np.bool_], w: _Window, z: int, tx: TowerTx, gain: NDArray[np.float64] | float
    ) -> tuple[bool, NDArray[np.intp] | None]:
        """The window's cells whose cube of level z is free and in reach: (False, None) for none, (True, None)
        for all, else (True, their indices)."""
        if self.model.visibility == "square":
            sel = sel & (np.abs(w.dx) <= z) & (np.abs(w.dy) <= z)
        every = bool(sel.all())
        if not every and not sel.any():
            return False, None
        idx = None if every else np.flatnonzero(sel)
        if not self.screen:
            return True, idx
        return self._screened(idx, w, z, tx, gain)

    def _screened(
        self, idx: NDArray[np.intp] | None, w: _Window, z: int, tx: TowerTx, gain: NDArray[np.float64] | float
    ) -> tuple[bool, NDArray[np.intp] | None]:
        """The cells of ``idx`` where an upper bound of P̄_r (no pattern loss, the smaller excess loss) beats the
        cube's k-th best (and the sensitivity); as `_cells` returns them."""
        model, cell_size = self.model, self.cell_size
        slant = cell_size * np.sqrt(_pick(w.g2, idx) + ((z * cell_size - tx.height) / cell_size) ** 2)
        bound = gain - path_loss_db(slant, tx.frequency, model.path_loss_exponent) - self.eta_min + _GUARD_DB
        cand = bound > self.kept.worst[(z - 1) * self.mn + _pick(w.flat, idx)]
        if model.visibility == "sensitivity":
            cand &= bound >= model.sensitivity_dbm
        if cand.all():
            return True, idx
        if not cand.any():
            return False, None
        return True, np.flatnonzero(cand) if idx is None else idx[cand]

    def _offer(
        self,
        t: int,
        z: int,
        idx: NDArray[np.intp] | None,
        flat_all: NDArray[np.int64],
        w: _Window,
        tx: TowerTx,
        min_alt: NDArray[np.float64] | None,
    ) -> None:
        """The link budgets of one level, and the usable pairs offered."""
        model, cell_size = self.model, self.cell_size
        clr = None if min_alt is None else (z * cell_size >= _pick(min_alt, idx))
        p_los, p_l, p_n, power, _ = received_power(
            _pick(w.g2, idx), _pick(w.ground, idx), z * cell_size, cell_size, tx, model, clr
        )
        ok = usable_pairs(_pick(w.dx, idx), _pick(w.dy, idx), float(z), _pick(w.ground, idx), p_los, power, model)
        self.kept.add(flat_all[ok], t, power[ok], np.zeros(int(ok.sum()), bool) if clr is None else clr[ok])

    def _defer(
        self,
        z: int,
        idx: NDArray[np.intp] | None,
        flat_all: NDArray[np.int64],
        w: _Window,
        tx: TowerTx,
        need: NDArray[np.bool_],
        pending: list[_Pending],
    ) -> None:
        """The LoS and NLoS powers of one level, kept for after the viewshed where either could enter; the
        window's cells of those cubes marked in ``need``."""
        model, cell_size = self.model, self.cell_size
        lit = np.ones(flat_all.size, dtype=bool)
        _, p_l, p_n, _, _ = received_power(
            _pick(w.g2, idx), _pick(w.ground, idx), z * cell_size, cell_size, tx, model, lit
        )
        bound = np.maximum(p_l, p_n)
        cand = bound > self.kept.worst[flat_all]
        if model.visibility == "sensitivity":
            cand &= bound >= model.sensitivity_dbm
        if cand.any():
            need[cand if idx is None else idx[cand]] = True
            pending.append((z, idx, flat_all, p_l, p_n))

    def _offer_pending(
        self, t: int, col: int, row: int, w: _Window, tx: TowerTx, need: NDArray[np.bool_], pending: list[_Pending]
    ) -> None:
        """The viewshed of the ``need`` cells, then the usable pairs of the deferred levels offered."""
        assert self.shed is not None
        model, cell_size = self.model, self.cell_size
        targets = np.flatnonzero(need)
        min_alt = np.full(w.gx.size, np.inf)
        min_alt[targets] = self.shed.visible_altitude(
            int(col), int(row), float(tx.height), w.gx[targets], w.gy[targets]
        )
        for z, idx, flat_all, p_l, p_n in pending:
            clr = z * cell_size >= _pick(min_alt, idx)
            p_los = np.where(clr, 1.0, 0.0) + np.zeros_like(p_l)  # as received_power computes them
            power = p_los * p_l + (1.0 - p_los) * p_n
            ok = usable_pairs(_pick(w.dx, idx), _pick(w.dy, idx), float(z), _pick(w.ground, idx), p_los, power, model)
            self.kept.add(flat_all[ok], t, power[ok], clr[ok])


def enumerate_pairs(
    free: NDArray[np.bool_],
    tower_col: ArrayLike,
    tower_row: ArrayLike,
    transmitters: Transmitters,
    cell_size: float,
    model: PhysicalLink = PhysicalLink(),  # noqa: B008 (a frozen dataclass, immutable)
    *,
    obstacles: NDArray[np.floating] | None = None,
) -> Pairs:
    """Every (free cell, visible tower) pair, or the ``model.max_towers`` strongest towers of each cell, by
    visiting every (tower, cube) pair within range.

    Parameters
    ----------
    free
        bool, shape (h, m, n): the free cubes.
    tower_col, tower_row
        int (T,): ground cells of the towers (may lie outside the box).
    transmitters
        the transmitter of each tower (T,); its antenna heights are used as given (see
        [`bvlos.model.viewshed.antenna_heights`][bvlos.model.viewshed.antenna_heights] for rooftop sites).
    cell_size
        ℓ, metres.
    model
        the link parameters: ``visibility`` and ``max_range_m`` bound the candidates, ``max_towers`` keeps
        the k of largest expected power ``P̄_r`` per cell (ties: the lower tower index).
    obstacles
        float (m, n): obstacle tops, metres. Needed when ``model.line_of_sight = "obstacles"``: each tower's
        viewshed ([`bvlos.model.viewshed.visible_altitude`][bvlos.model.viewshed.visible_altitude]) gives the ``clear``
        flag of its pairs.

    Returns
    -------
    Pairs
        sorted by cell then tower, as [`bvlos.plan.graph.build_graph`][bvlos.plan.graph.build_graph] takes them, with
        the ``clear`` flags that [`physical_link`][bvlos.model.radio.physical_link] needs for the model.

    Notes
    -----
    See the module docstring for the algorithm, its exactness, memory and cost.
    """
    free = np.asarray(free, dtype=bool)
    h, m, n = free.shape
    tc, tr = check_towers(tower_col, tower_row, transmitters)
    layer = obstacle_layer(model, obstacles, (m, n))
    shed = None if layer is None else Viewshed(layer, cell_size)
    radius = _range_cells(model, cell_size, h, m, n)
    n_cells = h * m * n
    kept = _Collector(n_cells, model.max_towers)
    run = _Enumeration(free, cell_size, model, shed, kept)
    for t in range(tc.size):
        w = _window(tc[t], tr[t], radius, m, n, cell_size, model)
        if w is not None:
            run.tower(t, tc[t], tr[t], tx_of(transmitters, t), w)

    cell, tower, clear = kept.pairs()
    log.info(
        "link pairs: %s (cell, tower) pairs over %s cubes from %s towers",
        f"{cell.size:,}",
        f"{np.unique(cell).size:,}",
        f"{tc.size:,}",
    )
    return Pairs(cell=cell, tower=tower, clear=clear if layer is not None else None)
