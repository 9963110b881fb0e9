"""The (cell, tower) pairs of the physical link model: which towers each cube can use, and its coverage.

[`candidate_pairs`][bvlos.model.pairs.candidate_pairs] gives every (free cube, visible tower) pair, or keeps the
``max_towers`` strongest towers of each cube, with the same link budget as
[`bvlos.model.radio.physical_link`][bvlos.model.radio.physical_link]. It chooses the kernel:
[`bvlos.model.strongest.cube_links`][bvlos.model.strongest.cube_links] ranks the towers nearest first where
[`fast_path`][bvlos.model.strongest.fast_path] says it can,
[`bvlos.model.enumeration.enumerate_pairs`][bvlos.model.enumeration.enumerate_pairs] visits every (tower, cube) pair
otherwise; both give the same pairs, and neither calls back here. [`coverage_levels`][bvlos.model.pairs.coverage_levels]
and [`usable_towers_per_cube`][bvlos.model.pairs.usable_towers_per_cube] turn pairs into per-cube layers.

Pair order
----------
A pair is ``(flat cell, tower)`` with the flat cell index ``(z-1)·m·n + y·n + x`` of the cube
``(x, y, z)`` of an (h, m, n) box (z = 1..h) and the tower's index into the towers (T,).
[`Pairs`][bvlos.model.enumeration.Pairs] are sorted by flat cell index, then tower, without repeats, as
[`bvlos.plan.graph.build_graph`][bvlos.plan.graph.build_graph] takes them; the other functions of this module accept
pairs in any order.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import ArrayLike, NDArray

from bvlos.config.parameters import PhysicalLink
from bvlos.model.enumeration import Pairs, enumerate_pairs
from bvlos.model.strongest import cube_links, fast_path
from bvlos.model.transmitters import Transmitters


# -- candidate pairs: the k strongest towers of each cell ----------------------------------------------------
def candidate_pairs(
    free: NDArray[np.bool_],
    tower_col: ArrayLike,
    tower_row: ArrayLike,
    transmitters: Transmitters,
    cell_size: float,
    model: PhysicalLink = PhysicalLink(),  # noqa: B008 (a frozen dataclass, immutable)
    *,
    obstacles: NDArray[np.floating] | None = None,
    exhaustive: bool = False,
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
    exhaustive
        enumerate every (tower, cube) pair even where
        [`bvlos.model.strongest.cube_links`][bvlos.model.strongest.cube_links] ranks the
        towers nearest first (``max_towers`` set, ``visibility = "sensitivity"``); both give
        the same pairs, the nearest-first ranking in a fraction of the time (the reference for tests).

    Returns
    -------
    Pairs
        sorted by cell then tower, as [`bvlos.plan.graph.build_graph`][bvlos.plan.graph.build_graph] takes them, with
        the ``clear`` flags that [`physical_link`][bvlos.model.radio.physical_link] needs for the model.

    Notes
    -----
    The algorithm, exactness, memory and cost of each kernel are in its module's docstring: every pair,
    [`bvlos.model.enumeration`][bvlos.model.enumeration]; nearest first,
    [`bvlos.model.strongest`][bvlos.model.strongest] (which also gives the links: the pipeline calls
    [`cube_links`][bvlos.model.strongest.cube_links] directly).
    """
    if exhaustive or not fast_path(model):
        return enumerate_pairs(free, tower_col, tower_row, transmitters, cell_size, model, obstacles=obstacles)
    links = cube_links(free, tower_col, tower_row, transmitters, cell_size, model, obstacles=obstacles)
    return Pairs(cell=links.cell(), tower=links.tower.astype(np.int64), clear=links.clear)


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
