"""Plans moved into memory maps (bvlos.workflow.spill): the same values, no longer held in memory."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from bvlos.plan.cubetowers import CubeTowers
from bvlos.workflow.spill import spill


@dataclass(frozen=True)
class Holder:
    big: np.ndarray
    small: np.ndarray
    pairs: CubeTowers
    again: CubeTowers
    name: str


def test_large_arrays_become_read_only_maps_of_the_same_values(tmp_path):
    rng = np.random.default_rng(0)
    pairs = CubeTowers.from_pairs((1, 2, 2), np.array([0, 0, 3]), np.array([1, 2, 0]), np.array([0.5, 0.25, 1.0]))
    value = Holder(rng.random(1000), np.zeros(2, np.int8), pairs, pairs, "x")
    out = spill(value, tmp_path, min_bytes=24)
    assert isinstance(out.big, np.memmap) and not out.big.flags.writeable
    np.testing.assert_array_equal(out.big, value.big)
    assert out.small is value.small  # below the size: kept
    assert isinstance(out.pairs.link, np.memmap) and out.pairs.link.tolist() == [0.5, 0.25, 1.0]
    assert out.again is out.pairs  # one object spilled once, still shared
    assert out.name == "x"
    assert list(tmp_path.iterdir()) == []  # the files are unlinked once mapped, the folder removed
    assert spill(out, tmp_path, min_bytes=24).big is out.big  # a map stays as it is
