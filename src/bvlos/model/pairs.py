"""The (cell, tower) pairs of the physical link model: which towers each cube can use, and its coverage.

:func:`candidate_pairs` enumerates every (free cube, visible tower) pair, or keeps the ``max_towers``
strongest towers of each cube, with the same link budget as :func:`bvlos.model.radio.physical_link`;
:func:`coverage_levels` and :func:`usable_towers_per_cube` turn pairs into per-cube layers.

Pair order
----------
A pair is ``(flat cell, tower)`` with the flat cell index ``(z-1)·m·n + y·n + x`` of the cube
``(x, y, z)`` of an (h, m, n) box (z = 1..h) and the tower's index into the towers (T,). :class:`Pairs`
are sorted by flat cell index, then tower, without repeats, as :func:`bvlos.plan.graph.build_graph`
takes them; the other functions of this module accept pairs in any order.
"""

from __future__ import annotations

import logging
import math
from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike, NDArray

from bvlos.config.parameters import PhysicalLink
from bvlos.model.propagation import path_loss_db
from bvlos.model.radio import check_towers, linear_mw, received_power, tx_of, usable_pairs
from bvlos.model.transmitters import Transmitters
from bvlos.model.viewshed import Viewshed

log = logging.getLogger(__name__)


# -- candidate pairs: the k strongest towers of each cell ----------------------------------------------------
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
    total_power_mw
        float64 (P,): expected power received at the cube from every tower within range on the pair's
        carrier (its own included), mW; None unless ``reliability = "sinr"``.
    """

    cell: NDArray[np.int64]
    tower: NDArray[np.int64]
    clear: NDArray[np.bool_] | None = None
    total_power_mw: NDArray[np.float64] | None = None

    def __len__(self) -> int:
        return int(self.cell.size)


def _range_cells(model: PhysicalLink, cell_size: float, h: int, m: int, n: int) -> int:
    if model.visibility == "square":
        return h
    if model.max_range_m is None:
        return m + n
    return int(math.floor(model.max_range_m / cell_size + 1e-9))


class _Collector:
    """The pairs kept by :func:`candidate_pairs`: every usable one, or the k strongest of each cube in place.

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


#: dB added to the screening bound of :func:`candidate_pairs`, far above rounding errors (~1e-14 dB).
_GUARD_DB = 1e-9


def _pick(a: NDArray, idx: NDArray[np.intp] | None) -> NDArray:
    """``a`` at the indices ``idx``, or all of it."""
    return a if idx is None else a[idx]


def candidate_pairs(
    free: NDArray[np.bool_],
    tower_col: ArrayLike,
    tower_row: ArrayLike,
    transmitters: Transmitters,
    cell_size: float,
    model: PhysicalLink = PhysicalLink(),  # noqa: B008 (a frozen dataclass, immutable)
    *,
    obstacles: NDArray[np.floating] | None = None,
) -> Pairs:
    """Every (free cell, visible tower) pair, or the ``model.max_towers`` strongest towers of each cell.

    Parameters
    ----------
    free
        bool, shape (h, m, n): the free cubes.
    tower_col, tower_row
        int (T,): ground cells of the towers (may lie outside the box).
    transmitters
        the transmitter of each tower (T,); its antenna heights are used as given (see
        :func:`bvlos.model.viewshed.antenna_heights` for rooftop sites).
    cell_size
        ℓ, metres.
    model
        the link parameters: ``visibility`` and ``max_range_m`` bound the candidates, ``max_towers`` keeps
        the k of largest expected power ``P̄_r`` per cell (ties: the lower tower index).
    obstacles
        float (m, n): obstacle tops, metres. Needed when ``model.line_of_sight = "obstacles"``: each tower's
        viewshed (:func:`bvlos.model.viewshed.visible_altitude`) gives the ``clear`` flag of its pairs.

    Returns
    -------
    Pairs
        sorted by cell then tower, as :func:`bvlos.plan.graph.build_graph` takes them, with the ``clear``
        flags and the ``total_power_mw`` that :func:`~bvlos.model.radio.physical_link` needs for the model.

    Notes
    -----
    One pass per tower and level over the ground cells within range of the tower (the box clipped to
    ``max_range_m``, or to the paper's square), in float64, with the same code as
    :func:`~bvlos.model.radio.physical_link`, so the powers that rank the towers are the ones it reports.

    With ``max_towers = k`` the k best of every cube are kept in place (float64 + int32 + bool per slot:
    ``13·k`` bytes per cube) and a tower replaces the weakest only when strictly stronger; without it the
    pairs themselves are the memory (16 bytes each). Unless the model sums interference (``"sinr"``, 8 bytes
    per cube and carrier), two exact screens skip work: cubes where an upper bound of the tower's power (no
    pattern loss, the smaller excess loss, plus 1e-9 dB for rounding) cannot beat the cube's k-th best are
    not evaluated, and under ``line_of_sight = "obstacles"`` the tower's viewshed is computed only for the
    ground cells where its LoS or NLoS power could.

    Time is ``O(Σ_t |cells in range of t| · h)`` plus one viewshed per tower under ``"obstacles"``. For a
    200 x 200 x 12 box of 10 m cells and 200 towers, k = 8 (3.6 M pairs): about 5 s (``"itu_p1410"``,
    ``"al_hourani"``), 8 s (``"obstacles"``) and 300 MB at the peak with :func:`~bvlos.model.radio.physical_link`.
    """
    free = np.asarray(free, dtype=bool)
    h, m, n = free.shape
    tc, tr = check_towers(tower_col, tower_row, transmitters)
    use_obstacles = model.line_of_sight == "obstacles"
    if use_obstacles:
        if obstacles is None:
            raise ValueError('line_of_sight = "obstacles" needs the obstacle layer (obstacles=...)')
        obstacles = np.asarray(obstacles, dtype=float)
        if obstacles.shape != (m, n):
            raise ValueError(f"obstacles have shape {obstacles.shape}; the box needs {(m, n)}")

    shed = Viewshed(obstacles, cell_size) if obstacles is not None and use_obstacles else None
    radius = _range_cells(model, cell_size, h, m, n)
    k = model.max_towers
    n_cells = h * m * n
    kept = _Collector(n_cells, k)
    sinr = model.reliability == "sinr"
    assert transmitters.carrier is not None
    carriers, carrier_of = np.unique(transmitters.carrier, return_inverse=True)
    carrier_of = carrier_of.reshape(-1)
    total = np.zeros((carriers.size if sinr else 0, n_cells))
    free_flat = free.reshape(h, m * n)
    # with the k strongest and no interference to sum, cubes a tower cannot enter are screened out first
    screen = k is not None and not sinr
    eta_min = min(model.excess_db)
    for t in range(tc.size):
        x0, x1 = max(0, tc[t] - radius), min(n - 1, tc[t] + radius)
        y0, y1 = max(0, tr[t] - radius), min(m - 1, tr[t] + radius)
        if x0 > x1 or y0 > y1:
            continue
        gy, gx = np.divmod(np.arange((y1 - y0 + 1) * (x1 - x0 + 1)), x1 - x0 + 1)
        gx += x0
        gy += y0
        dx = (gx - tc[t]).astype(float)
        dy = (gy - tr[t]).astype(float)
        g2 = dx**2 + dy**2
        ground = cell_size * np.hypot(dx, dy)
        if model.visibility == "sensitivity" and model.max_range_m is not None:
            near = ground <= model.max_range_m
            gx, gy, dx, dy, g2, ground = gx[near], gy[near], dx[near], dy[near], g2[near], ground[near]
        if gx.size == 0:
            continue
        ground_flat = gy * n + gx
        free_t = free_flat[:, ground_flat]
        tx = tx_of(transmitters, t)

        # with the k strongest kept, the viewshed is needed only where the LoS or NLoS power could beat the
        # cube's k-th best: a cube changes only through this tower while it is processed
        prune = shed is not None and k is not None and not sinr
        gain = tx.eirp + (model.rx_gain_dbi - model.losses_db)
        min_alt = None
        if shed is not None and not prune:
            min_alt = shed.visible_altitude(int(tc[t]), int(tr[t]), float(tx.height), gx, gy)
        need = np.zeros(gx.size, dtype=bool)
        pending = []
        for z in range(1, h + 1):
            sel = free_t[z - 1]
            if model.visibility == "square":
                sel = sel & (np.abs(dx) <= z) & (np.abs(dy) <= z)
            every = bool(sel.all())
            if not every and not sel.any():
                continue
            idx = None if every else np.flatnonzero(sel)
            if screen:  # an upper bound of P̄_r: no pattern loss, the smaller excess loss
                slant = cell_size * np.sqrt(_pick(g2, idx) + ((z * cell_size - tx.height) / cell_size) ** 2)
                bound = gain - path_loss_db(slant, tx.frequency, model.path_loss_exponent) - eta_min + _GUARD_DB
                cand = bound > kept.worst[(z - 1) * m * n + _pick(ground_flat, idx)]
                if model.visibility == "sensitivity":
                    cand &= bound >= model.sensitivity_dbm
                if not cand.all():
                    if not cand.any():
                        continue
                    idx = np.flatnonzero(cand) if idx is None else idx[cand]
            flat_all = (z - 1) * m * n + _pick(ground_flat, idx)
            if prune:
                lit = np.ones(flat_all.size, dtype=bool)
                _, p_l, p_n, _, _ = received_power(
                    _pick(g2, idx), _pick(ground, idx), z * cell_size, cell_size, tx, model, lit
                )
                bound = np.maximum(p_l, p_n)
                cand = bound > kept.worst[flat_all]
                if model.visibility == "sensitivity":
                    cand &= bound >= model.sensitivity_dbm
                if cand.any():
                    need[cand if idx is None else idx[cand]] = True
                    pending.append((z, idx, flat_all, p_l, p_n))
                continue
            clr = None if min_alt is None else (z * cell_size >= _pick(min_alt, idx))
            p_los, p_l, p_n, power, _ = received_power(
                _pick(g2, idx), _pick(ground, idx), z * cell_size, cell_size, tx, model, clr
            )
            if sinr:
                total[carrier_of[t], flat_all] += linear_mw(p_los, p_l, p_n)
            ok = usable_pairs(_pick(dx, idx), _pick(dy, idx), float(z), _pick(ground, idx), p_los, power, model)
            kept.add(flat_all[ok], t, power[ok], np.zeros(int(ok.sum()), bool) if clr is None else clr[ok])
        if pending:
            assert shed is not None
            targets = np.flatnonzero(need)
            min_alt = np.full(gx.size, np.inf)
            min_alt[targets] = shed.visible_altitude(int(tc[t]), int(tr[t]), float(tx.height), gx[targets], gy[targets])
            for z, idx, flat_all, p_l, p_n in pending:
                clr = z * cell_size >= _pick(min_alt, idx)
                p_los = np.where(clr, 1.0, 0.0) + np.zeros_like(p_l)  # as received_power computes them
                power = p_los * p_l + (1.0 - p_los) * p_n
                ok = usable_pairs(_pick(dx, idx), _pick(dy, idx), float(z), _pick(ground, idx), p_los, power, model)
                kept.add(flat_all[ok], t, power[ok], clr[ok])

    cell, tower, clear = kept.pairs()
    log.info(
        "link pairs: %s (cell, tower) pairs over %s cubes from %s towers",
        f"{cell.size:,}",
        f"{np.unique(cell).size:,}",
        f"{tc.size:,}",
    )
    return Pairs(
        cell=cell,
        tower=tower,
        clear=clear if use_obstacles else None,
        total_power_mw=total[carrier_of[tower], cell] if sinr else None,
    )


# -- coverage -------------------------------------------------------------------------------------------------
def coverage_levels(shape3d: tuple[int, int, int], pair_cell: ArrayLike, link: ArrayLike) -> NDArray[np.float32]:
    """Best link reliability over the towers of each cube, 0 where a cube has no tower.

    Parameters
    ----------
    shape3d
        (h, m, n) of the box.
    pair_cell
        int (P,): flat cell index of each pair (sorted or not).
    link
        float (P,): L of each pair.

    Returns
    -------
    float32, shape (h, m, n): one level per band of ``coverage.tif``.
    """
    h, m, n = shape3d
    out = np.zeros(h * m * n, dtype=np.float32)
    cell = np.asarray(pair_cell, dtype=np.int64).reshape(-1)
    value = np.asarray(link, dtype=float).reshape(-1)
    if cell.size:
        if np.any(np.diff(cell) < 0):
            order = np.argsort(cell, kind="stable")
            cell, value = cell[order], value[order]
        starts = np.flatnonzero(np.r_[True, cell[1:] != cell[:-1]])
        out[cell[starts]] = np.maximum.reduceat(value, starts)
    return out.reshape(h, m, n)


def usable_towers_per_cube(
    shape3d: tuple[int, int, int], pair_cell: ArrayLike, usable: ArrayLike | None = None
) -> NDArray[np.uint16]:
    """Number of towers each cube can use: its pairs (those with ``usable``), uint16 (h, m, n), saturating."""
    h, m, n = shape3d
    cell = np.asarray(pair_cell, dtype=np.int64).reshape(-1)
    if usable is not None:
        cell = cell[np.asarray(usable, dtype=bool).reshape(-1)]
    counts = np.bincount(cell, minlength=h * m * n)
    return np.minimum(counts, np.iinfo(np.uint16).max).astype(np.uint16).reshape(h, m, n)
