"""A window's cube–tower pairs built tile by tile, so that the stage cache keeps each tile by its own content.

A region's missions are planned on windows of its tiles ([`bvlos.workflow.corridor`][bvlos.workflow.corridor]). Two
windows that share a tile, or one window widened, need that tile's pairs again: built per tile, they are found in the
stage cache by the tile's content (its layers, the towers within reach of it, the link settings), whichever window
asks. [`AreaStages.build_tile_pairs`][bvlos.workflow.stage_runner.AreaStages.build_tile_pairs] runs it (the store
keeps the tiles it loads, so that a run maps each once: [`StageCache.load`][bvlos.workflow.cache.StageCache.load]'s
``keep``); this module holds its parts.

**What a tile's pairs depend on.** A cube's pairs are its towers and their links: under the paper preset the towers
whose visibility square holds it, under the physical model (statistical line of sight) its strongest usable towers.
Both read the cube's own free flag and the towers within reach, nothing of the cubes around, so a tile built on its
own grid with the towers within reach of it (in the window's order) gives the window's pairs there exactly
(``tests/test_tile_pairs.py``). Where a cube's pairs read other cells (``line_of_sight = "obstacles"``: rays over the
obstacles up to the tower reach away; terrain: the ground along the rays; a 3GPP scenario: the interferers) the
window's pairs are built whole, as for any box ([`supports_tiles`][bvlos.workflow.tile_pairs.supports_tiles]).
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import replace

import numpy as np
import pandas as pd
from numpy.typing import NDArray

from bvlos.config.area import Area
from bvlos.ingest.layers import Layers
from bvlos.ingest.towers import Towers
from bvlos.plan.cubetowers import CubeTowers
from bvlos.tiling import Tiling, Window
from bvlos.workflow.cache import array_digest


def supports_tiles(area: Area, layers: Layers) -> bool:
    """Whether a cube's pairs under the area's link model read only the cube and the towers (module docstring): the
    paper preset, and the physical model with a statistical line of sight, no 3GPP scenario, no terrain."""
    if layers.terrain is not None:
        return False
    physical = area.link.physical
    if area.link.model == "paper" or physical is None:
        return True
    return physical.scenario is None and physical.line_of_sight != "obstacles"


def tile_area(area: Area, win: Window) -> Area:
    """The area on the cells ``win`` of its grid (same lattice, CRS and levels)."""
    return replace(area, grid=Tiling(area.grid, 1).window(win))


def crop_layers(layers: Layers, win: Window) -> Layers:
    """The layers on the cells ``win`` of their grid: every (…, m, n) array cropped, the scalars kept, the obstacle
    table and the timed zones left out (the pairs read neither)."""
    shape = layers.grid.shape
    rows, cols = win.slices

    def crop(value: object) -> object:
        if isinstance(value, np.ndarray) and value.ndim >= 2 and value.shape[-2:] == shape:
            return np.ascontiguousarray(value[..., rows, cols])
        return value

    fields = {
        name: crop(getattr(layers, name))
        for name in ("obstacles", "nofly", "population", "risk", "free", "clear_obstacles", "risk_rate",
                     "risk_blocked", "obstacle_bottoms")
    }  # fmt: skip
    grid = Tiling(layers.grid, 1).window(win)
    return replace(layers, grid=grid, obstacle_table=None, timed=None, **fields)  # type: ignore[arg-type]


def near_towers(towers: Towers, win: Window, reach: int) -> NDArray[np.bool_]:
    """bool (T,): the towers of the box within ``reach`` cells of the window ``win`` (box cells)."""
    col, row = towers.col - win.col0, towers.row - win.row0
    m, n = win.shape
    return np.asarray((col >= -reach) & (col < n + reach) & (row >= -reach) & (row < m + reach), dtype=np.bool_)


def tile_towers(towers: Towers, win: Window, reach: int) -> Towers:
    """The towers of the box within ``reach`` cells of the window ``win`` (box cells,
    [`near_towers`][bvlos.workflow.tile_pairs.near_towers]), in the box's order, their cells and ``col`` / ``row``
    relative to the window and ``tower_id`` their new index."""
    col, row = towers.col - win.col0, towers.row - win.row0
    near = near_towers(towers, win, reach)
    table = towers.table[near].reset_index(drop=True)
    table["col"], table["row"] = col[near], row[near]
    table["tower_id"] = np.arange(len(table), dtype=np.int64)
    return Towers(col=col[near].astype(np.int64), row=row[near].astype(np.int64), table=table)


def tower_hashes(towers: Towers) -> NDArray[np.uint64]:
    """uint64 (T,): a hash of each tower's row of the table as the pairs read it (every column but its cell and index,
    which [`tile_towers`][bvlos.workflow.tile_pairs.tile_towers] makes relative), values by their text."""
    table = towers.table.drop(columns=["col", "row", "tower_id"], errors="ignore").reset_index(drop=True)
    return np.asarray(pd.util.hash_pandas_object(table.astype(str), index=False).to_numpy(), dtype=np.uint64)


def towers_digest(hashes: NDArray[np.uint64], towers: Towers, ids: NDArray[np.int64], win: Window) -> str:
    """The digest of the towers ``ids`` of ``towers`` near the cells ``win`` (those
    [`tile_towers`][bvlos.workflow.tile_pairs.tile_towers] would build; ``hashes`` are
    [`tower_hashes`][bvlos.workflow.tile_pairs.tower_hashes] of ``towers``): their rows and their cells relative to
    the tile."""
    col, row = towers.col[ids] - win.col0, towers.row[ids] - win.row0
    return array_digest(np.concatenate([hashes[ids].view(np.int64), col.astype(np.int64), row.astype(np.int64)]))


def assemble_pairs(
    shape3d: tuple[int, int, int], parts: Sequence[tuple[Window, CubeTowers, NDArray[np.int64]]]
) -> CubeTowers:
    """The pairs of an (h, m, n) box from those of tiles that do not overlap: per tile its cells in the box, its pairs
    (on its own grid) and the index in the box's towers of each of its towers (increasing). Cubes of no tile have no
    pairs. The fields a tile has (``power_dbm``, ``sinr_db``) are every tile's or none's."""
    h, m, n = shape3d
    indptr = np.zeros(h * m * n + 1, dtype=np.int64)
    counts = indptr[1:].reshape(h, m, n)  # each cube's pair count, then summed in place (no second box-sized array)
    for win, ct, _ in parts:
        rows, cols = win.slices
        counts[:, rows, cols] = np.diff(ct.indptr).reshape(ct.shape3d)
    np.cumsum(indptr[1:], out=indptr[1:])
    total = int(indptr[-1])
    power = sinr = None
    if parts and parts[0][1].power_dbm is not None:
        power = np.empty(total, dtype=np.float32)
    if parts and parts[0][1].sinr_db is not None:
        sinr = np.empty(total, dtype=np.float32)
    tower = np.empty(total, dtype=np.int32)
    link = np.empty(total)
    p_hsr = np.empty(total)
    for win, ct, ids in parts:
        th, tm, tn = ct.shape3d
        z, r = np.divmod(np.arange(th * tm), tm)  # one run of tn cubes per (level, row) of the tile
        start = ct.indptr[:-1:tn]
        length = ct.indptr[tn::tn] - start
        box_start = indptr[z * m * n + (win.row0 + r) * n + win.col0]
        dst = np.repeat(box_start - start, length) + np.arange(ct.n_pairs)
        tower[dst] = ids[np.asarray(ct.tower)]
        link[dst] = ct.link
        p_hsr[dst] = ct.handover_success
        if power is not None:
            assert ct.power_dbm is not None
            power[dst] = ct.power_dbm
        if sinr is not None:
            assert ct.sinr_db is not None
            sinr[dst] = ct.sinr_db
    return CubeTowers(
        shape3d=(h, m, n), indptr=indptr, tower=tower, link=link, handover_success=p_hsr, sinr_db=sinr,
        power_dbm=power,
    )  # fmt: skip
