"""A window's pairs built tile by tile (bvlos.workflow.tile_pairs) against the window's pairs built whole.

The box is tests/test_corridor.py's strip (1.6 × 0.8 km of 10 m cells, random buildings and towers) under the
physical model and the paper preset; the tiles are 20 × 20 cells. The reference is
[`build_area_pairs`][bvlos.workflow.missions.build_area_pairs] on the whole window, with the cubes outside the tiles
blocked: it never goes through the tile code.
"""

from __future__ import annotations

from dataclasses import replace

import numpy as np
import pytest

from bvlos.io.area import read_area
from bvlos.plan.cubetowers import CubeTowers
from bvlos.tiling import Tiling, Window
from bvlos.workflow.area_plan import build_plan_stages
from bvlos.workflow.cache import StageCache
from bvlos.workflow.missions import build_area_pairs
from bvlos.workflow.stage_runner import AreaStages
from bvlos.workflow.tile_pairs import assemble_pairs, supports_tiles
from test_corridor import write_strip


def _stages(path):
    area = read_area(path)
    stages = AreaStages(area, None)
    inputs = stages.read_inputs()
    return area, stages, stages.build_layers(inputs), stages.build_towers(inputs)


def _assert_same_pairs(got, ref):
    np.testing.assert_array_equal(got.indptr, ref.indptr)
    np.testing.assert_array_equal(got.tower, ref.tower)
    np.testing.assert_array_equal(got.link, ref.link)
    np.testing.assert_array_equal(got.handover_success, ref.handover_success)
    if ref.power_dbm is None:
        assert got.power_dbm is None
    else:
        np.testing.assert_array_equal(got.power_dbm, ref.power_dbm)


@pytest.mark.parametrize(("model", "preset"), [("physical", "operational"), ("paper", "paper")])
def test_tiles_give_the_window_pairs(tmp_path, model, preset):
    area, stages, layers, towers = _stages(write_strip(tmp_path, model=model, preset=preset))
    assert supports_tiles(area, layers)
    tiling = Tiling(area.grid, 20)
    rng = np.random.default_rng(3)
    every = list(tiling.tiles())
    some = [every[i] for i in sorted(rng.choice(len(every), size=len(every) // 3, replace=False))]
    for tiles in (every, some):
        mask = tiling.mask_of(tiles)
        blocked = replace(layers, free=layers.free & mask[None])
        ref = build_area_pairs(area, blocked, towers)
        got = stages.build_tile_pairs(blocked, towers, [tiling.cells(i, j) for i, j in tiles])
        assert ref.n_pairs > 0
        _assert_same_pairs(got, ref)


def test_tiles_are_cached_by_their_content(tmp_path):
    """A second build reuses every tile; a window shifted by whole tiles reuses the tiles it shares, and its pairs
    are the ones built on it whole."""
    path = write_strip(tmp_path)
    area = read_area(path)
    cache = StageCache(tmp_path / "cache")
    tiling = Tiling(area.grid, 20)
    tiles = [(i, j) for i in range(2, 4) for j in range(5)]

    def window_pairs(tiles, fresh=False):
        win = tiling.span(tiles)
        sub = replace(area, grid=tiling.window(win), missions=())
        mask = tiling.mask_of(tiles, win)
        parts = []
        for i, j in tiles:
            c = tiling.cells(i, j)
            parts.append(Window(c.row0 - win.row0, c.row1 - win.row0, c.col0 - win.col0, c.col1 - win.col0))
        stages = build_plan_stages(sub, cache=None if fresh else cache, corridor=mask, pair_tiles=parts)
        return stages

    first = window_pairs(tiles)
    assert first.cache_hits["pairs"] is False
    again = window_pairs(tiles)
    assert again.cache_hits["pairs"] is True
    _assert_same_pairs(again.cube_towers, first.cube_towers)
    shifted = [(i, j + 2) for i, j in tiles]  # 6 of its 10 tiles are the first window's
    moved = window_pairs(shifted)
    assert moved.cache_hits["pairs"] is False  # four tiles are new
    whole = window_pairs(shifted, fresh=True)
    _assert_same_pairs(moved.cube_towers, whole.cube_towers)
    reused = window_pairs(shifted)
    assert reused.cache_hits["pairs"] is True


def test_a_tiles_key_holds_the_tiles_own_settings_and_towers(tmp_path, monkeypatch):
    """Each tile's key is made of the settings of the area on the tile's own grid and of the towers within reach of
    it (their rows and cells relative to the tile: towers_digest), as built the long way for each tile."""
    import bvlos.workflow.stage_runner as runner
    from bvlos.workflow.cache import IGNORED, area_settings, array_digest
    from bvlos.workflow.tile_pairs import near_towers, tile_area, tile_towers, tower_hashes, towers_digest

    area, _, layers, towers = _stages(write_strip(tmp_path))
    tiling = Tiling(area.grid, 20)
    wins = [tiling.cells(i, j) for i, j in [(0, 0), (1, 3), (3, 7)]]
    calls = []
    key = runner.stage_key

    def recorded(stage, **parts):  # noqa: ANN001, ANN003, ANN202
        calls.append((stage, parts))
        return key(stage, **parts)

    monkeypatch.setattr(runner, "stage_key", recorded)
    AreaStages(area, StageCache(tmp_path / "cache")).build_tile_pairs(layers, towers, wins)
    tiles = [parts for stage, parts in calls if stage == "pairs.tile"]
    assert len(tiles) == len(wins)
    hashes = tower_hashes(towers)
    for win, parts in zip(wins, tiles, strict=True):
        assert parts["settings"] == area_settings(tile_area(area, win), IGNORED["pairs"])
        near = tile_towers(towers, win, area.tower_reach)
        ids = np.flatnonzero(near_towers(towers, win, area.tower_reach))
        assert len(ids) > 0
        digest = array_digest(np.concatenate([hashes[ids].view(np.int64), near.col, near.row]))
        assert towers_digest(hashes, towers, ids, win) == digest


def test_models_that_read_other_cells_build_the_window_whole(tmp_path):
    path = write_strip(tmp_path)
    text = path.read_text().replace(
        '[link]\nmodel = "physical"', '[link]\nmodel = "physical"\nline_of_sight = "obstacles"'
    )
    path.write_text(text)
    area, stages, layers, towers = _stages(path)
    assert not supports_tiles(area, layers)
    tiling = Tiling(area.grid, 20)
    mask = tiling.mask_of([(0, 0), (1, 1)])
    parts = [tiling.cells(0, 0), tiling.cells(1, 1)]
    got = build_plan_stages(area, corridor=mask, pair_tiles=parts).cube_towers
    ref = build_plan_stages(area, corridor=mask).cube_towers
    _assert_same_pairs(got, ref)


def test_assemble_places_each_tile_in_the_box():
    """Two hand-made tiles of a (2, 3, 4) box: cube (z, y, x) of a tile lands at (z, y + row0, x + col0), its
    towers mapped to the box's ids; the cubes of no tile have none."""
    a = CubeTowers.from_pairs((2, 1, 2), np.array([0, 0, 3]), np.array([0, 1, 1]), np.array([0.5, 0.25, 0.125]))
    b = CubeTowers.from_pairs((2, 2, 1), np.array([1, 2]), np.array([0, 0]), np.array([0.75, 1.0]))
    got = assemble_pairs((2, 3, 4), [(Window(0, 1, 1, 3), a, np.array([4, 7])), (Window(1, 3, 3, 4), b, np.array([2]))])
    cube = np.repeat(np.arange(24), np.diff(got.indptr))
    # a: cube 0 -> (z0, y0, x1) = 1, cube 3 -> (z1, y0, x2) = 12 + 2; b: cube 1 -> (z0, y2, x3) = 8 + 3,
    # cube 2 -> (z1, y1, x3) = 12 + 4 + 3
    assert cube.tolist() == [1, 1, 11, 14, 19]
    assert got.tower.tolist() == [4, 7, 2, 7, 2]
    assert got.link.tolist() == [0.5, 0.25, 0.75, 0.125, 1.0]
