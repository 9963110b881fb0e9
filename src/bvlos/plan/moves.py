"""The moves of the dependability graph between 26-neighbour cubes, and the flight rules that shape them
([model §9][model-flight]).

A move goes from a cube to one of its 26 neighbours (``NEIGHBOUR_OFFSETS``, (dz, dy, dx) each within
1, not all 0) under the tower both see. [`FlightRules`][bvlos.plan.moves.FlightRules] adds two optional rules:

- without corner cutting, a move (dx, dy, dz) from cube (x, y, z) exists only if every cube of the
  block {x, x+dx} × {y, y+dy} × {z, z+dz} is free (the cubes strictly between source and target:
  ``BLOCK_OFFSETS[BLOCK_PTR[o]:BLOCK_PTR[o+1]]``, relative to the source);
- flight costs add ``distance_per_km × (3D centre distance, km) + climb_per_100m × max(0, dz)·ℓ/100``
  to the weight of a move (never to the probabilities). Over terrain (levels z·ℓ above each column's ground
  ``g``) the climb of a move is the physical one, ``dz·ℓ + g(target) - g(source)``, so a move along a level
  up a slope climbs; the distance is the 3D one between the two centres
  ([`terrain_flight_cost`][bvlos.plan.moves.terrain_flight_cost], per move, in the kernels).

[`bvlos.plan.graph.build_graph`][bvlos.plan.graph.build_graph] applies both rules to the explicit graph's moves when it
builds them; the implicit kernels ([`bvlos.plan.search`][bvlos.plan.search],
[`bvlos.plan.bidirectional`][bvlos.plan.bidirectional]) apply them to each move they scan, reading a
[`MoveTable`][bvlos.plan.moves.MoveTable] (the moves' index steps in column order and the rules in effect).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import NamedTuple

import numba
import numpy as np
from numpy.typing import NDArray

#: The 26 neighbour offsets (dz, dy, dx), every coordinate within 1, not all 0.
NEIGHBOUR_OFFSETS: NDArray[np.int64] = np.array(
    [(dz, dy, dx) for dz in (-1, 0, 1) for dy in (-1, 0, 1) for dx in (-1, 0, 1) if (dz, dy, dx) != (0, 0, 0)],
    dtype=np.int64,
)


def _corner_blocks() -> tuple[NDArray[np.int64], NDArray[np.int64]]:
    """The cubes strictly inside each offset's block, as CSR: offsets ``block[ptr[o]:ptr[o+1]]``
    (dz, dy, dx) relative to the source, excluding the source (0, 0, 0) and the target itself."""
    ptr: list[int] = [0]
    block: list[tuple[int, ...]] = []
    for o in NEIGHBOUR_OFFSETS:
        for sub in np.ndindex(2, 2, 2):
            d = tuple(int(o[i]) * sub[i] for i in range(3))
            if d != (0, 0, 0) and d != tuple(o.tolist()) and d not in block[ptr[-1] :]:
                block.append(d)
        ptr.append(len(block))
    return np.array(ptr, dtype=np.int64), np.array(block, dtype=np.int64).reshape(-1, 3)


#: For each of the 26 offsets, the intermediate cubes of its block (see ``_corner_blocks``).
BLOCK_PTR, BLOCK_OFFSETS = _corner_blocks()


@dataclass(frozen=True)
class FlightRules:
    """Operational flight rules of [model §9][model-flight] that shape the graph's moves.

    Attributes
    ----------
    corner_cutting
        True (paper preset): every 26-neighbour move between free cubes exists. False: a move
        (dx, dy, dz) from (x, y, z) exists only if every cube of {x, x+dx} × {y, y+dy} × {z, z+dz}
        is free.
    distance_per_km
        weight added to a move per km of 3D distance between the two cube centres (≥ 0).
    climb_per_100m
        weight added to a move per 100 m of climb, ``max(0, dz)·ℓ / 100`` (≥ 0).
    """

    corner_cutting: bool = True
    distance_per_km: float = 0.0
    climb_per_100m: float = 0.0

    def __post_init__(self) -> None:
        for name in ("distance_per_km", "climb_per_100m"):
            value = getattr(self, name)
            if not (isinstance(value, int | float) and math.isfinite(value) and value >= 0):
                raise ValueError(f"FlightRules.{name} must be a finite number >= 0, not {value!r}")

    @property
    def has_flight_costs(self) -> bool:
        return self.distance_per_km > 0 or self.climb_per_100m > 0


def flight_costs(rules: FlightRules | None, cell_size: float | None) -> NDArray[np.float64] | None:
    """float64 (26,): the flight cost of each ``NEIGHBOUR_OFFSETS`` move, or None when the rules add none.

    ``distance_per_km × ℓ·|(dx, dy, dz)| / 1000 + climb_per_100m × max(0, dz)·ℓ / 100`` ([model §9][model-flight]).
    """
    if rules is None or (rules.distance_per_km == 0 and rules.climb_per_100m == 0):
        return None
    if cell_size is None or not cell_size > 0:
        raise ValueError(f"flight costs need the cell size in metres (cell_size > 0), not {cell_size!r}")
    off = NEIGHBOUR_OFFSETS.astype(float)
    dz, dy, dx = off[:, 0], off[:, 1], off[:, 2]
    length_km = cell_size * np.sqrt(dx * dx + dy * dy + dz * dz) / 1000.0
    climb_100m = np.maximum(dz, 0.0) * cell_size / 100.0
    return rules.distance_per_km * length_km + rules.climb_per_100m * climb_100m


def terrain_flight_cost(dz, dy, dx, rise_ground, cell, per_km, per_100m):
    """The flight cost of one move over terrain: ``per_km × 3D length / 1000 + per_100m × max(0, climb) / 100``, with
    climb ``dz·ℓ + rise_ground`` (metres; ``rise_ground`` = target column's ground minus the source's) and
    horizontal run ``ℓ·|(dx, dy)|``. Scalars only (the kernels inline it)."""
    climb = dz * cell + rise_ground
    run2 = (dx * dx + dy * dy) * cell * cell
    return per_km * math.sqrt(run2 + climb * climb) / 1000.0 + per_100m * max(climb, 0.0) / 100.0


terrain_flight_cost_jit = numba.njit(cache=True, inline="always")(terrain_flight_cost)


@numba.njit(cache=True)
def terrain_flight_costs(dz, dy, dx, rise_ground, cell, per_km, per_100m):  # pragma: no cover - compiled
    """float64 (k,): [`terrain_flight_cost`][bvlos.plan.moves.terrain_flight_cost] of one offset for each of the
    ground rises ``rise_ground`` (k,), compiled as the kernels compile it (so the explicit graph's weights are theirs
    to the bit)."""
    out = np.empty(rise_ground.size)
    for i in range(rise_ground.size):
        out[i] = terrain_flight_cost_jit(dz, dy, dx, rise_ground[i], cell, per_km, per_100m)
    return out


class MoveTable(NamedTuple):
    """The 26 moves of one box in column order ([`bvlos.plan.columns`][bvlos.plan.columns]) with the flight rules in
    effect, as the compiled kernels read them; build it with [`move_table`][bvlos.plan.moves.move_table]."""

    offsets: NDArray[np.int64]  # (26, 3): NEIGHBOUR_OFFSETS, (dz, dy, dx)
    delta: NDArray[np.int64]  # (26,): column index step of each move
    block_ptr: NDArray[np.int64]  # (27,): BLOCK_PTR
    block_delta: NDArray[np.int64]  # (B,): column index step of each BLOCK_OFFSETS cube from the source
    flight: NDArray[np.float64]  # (26,): flight cost of each move over flat ground (zeros without flight costs)
    corner_cutting: bool
    has_flight_costs: bool
    ground: NDArray[np.float64]  # (m·n,): each column's ground, metres, row-major (y·n + x); (1,) over flat ground
    terrain: bool  # the flight costs read ``ground`` (terrain_flight_cost), not ``flight``
    cell: float  # ℓ, metres
    per_km: float  # FlightRules.distance_per_km
    per_100m: float  # FlightRules.climb_per_100m


def move_table(
    shape3d: tuple[int, int, int],
    *,
    corner_cutting: bool = True,
    flight: NDArray[np.float64] | None = None,
    rules: FlightRules | None = None,
    cell_size: float = 0.0,
    ground: NDArray[np.float64] | None = None,
) -> MoveTable:
    """The moves of a box of ``shape3d`` (h, m, n), their index steps in column order ``(y·n + x)·h + z``.

    ``flight``: float64 (26,), the flight cost of each move ([`flight_costs`][bvlos.plan.moves.flight_costs]), None for
    none. ``ground``: float64 (m, n), each column's ground in metres (over terrain); with flight costs the kernels
    then cost each move with [`terrain_flight_cost`][bvlos.plan.moves.terrain_flight_cost] from ``rules`` and
    ``cell_size``.
    """
    h, m, n = shape3d
    step = np.array([1, n * h, h], dtype=np.int64)  # column index step per unit of (dz, dy, dx)
    terrain = ground is not None and flight is not None
    if terrain:
        assert rules is not None and ground is not None
        if np.shape(ground) != (m, n):
            raise ValueError(f"ground must have the box's ground shape {(m, n)}, not {np.shape(ground)}")
    return MoveTable(
        offsets=NEIGHBOUR_OFFSETS,
        delta=NEIGHBOUR_OFFSETS @ step,
        block_ptr=BLOCK_PTR,
        block_delta=BLOCK_OFFSETS @ step,
        flight=np.zeros(26) if flight is None else np.asarray(flight, dtype=np.float64),
        corner_cutting=bool(corner_cutting),
        has_flight_costs=flight is not None,
        ground=np.ascontiguousarray(ground, dtype=np.float64).reshape(-1) if terrain else np.zeros(1),
        terrain=terrain,
        cell=float(cell_size),
        per_km=float(rules.distance_per_km) if rules is not None else 0.0,
        per_100m=float(rules.climb_per_100m) if rules is not None else 0.0,
    )


def _block_bits() -> NDArray[np.uint32]:
    """For each of the 26 offsets, the bits (offset indices) of the cubes strictly inside its block
    (``BLOCK_OFFSETS[BLOCK_PTR[o]:BLOCK_PTR[o+1]]``, each itself a neighbour offset)."""
    index = {tuple(d): i for i, d in enumerate(NEIGHBOUR_OFFSETS.tolist())}
    bits = np.zeros(26, dtype=np.uint32)
    for o in range(26):
        for d in BLOCK_OFFSETS[BLOCK_PTR[o] : BLOCK_PTR[o + 1]].tolist():
            bits[o] |= np.uint32(1 << index[tuple(d)])
    return bits


#: For each of the 26 offsets, the neighbours (bits by offset index) that its move crosses: the corner rule.
BLOCK_BITS = _block_bits()


@numba.njit(cache=True, parallel=True)
def allowed_moves(h, m, n, col_indptr, col_free, moves):
    """The moves each cube's pairs may take, as the implicit kernels read them: uint32 (h·m·n,), in column order
    ([`bvlos.plan.columns`][bvlos.plan.columns]); bit ``o`` of cube ``q`` is set when move ``o``
    (``NEIGHBOUR_OFFSETS[o]``) from ``q`` stays in the box, ends in a cube that has pairs
    (``col_indptr[g] < col_indptr[g + 1]``) and, without corner cutting, crosses only free cubes
    (``col_free`` at the neighbours of [`BLOCK_BITS`][bvlos.plan.moves.BLOCK_BITS]). 0 for a cube without pairs. A
    move of a set bit still needs its tower in the target cube and a finite weight there.

    Rows ``y`` in parallel. Memory: 4 bytes per cube."""
    offsets, delta, corner_cutting = moves[0], moves[1], moves[5]
    out = np.zeros(h * m * n, dtype=np.uint32)
    nh = n * h
    for y in numba.prange(m):
        for x in range(n):
            for z in range(h):
                f = y * nh + x * h + z
                if col_indptr[f] == col_indptr[f + 1]:
                    continue
                covered = 0  # the neighbours in the box with pairs, and those free, by offset index
                free = 0
                for o in range(26):
                    xx = x + offsets[o, 2]
                    yy = y + offsets[o, 1]
                    zz = z + offsets[o, 0]
                    if xx < 0 or xx >= n or yy < 0 or yy >= m or zz < 0 or zz >= h:
                        continue
                    g = f + delta[o]
                    if col_indptr[g] < col_indptr[g + 1]:
                        covered |= 1 << o
                    if not corner_cutting and col_free[g]:
                        free |= 1 << o
                if corner_cutting:
                    out[f] = covered
                    continue
                mask = 0
                for o in range(26):
                    if (covered >> o) & 1 and (free & BLOCK_BITS[o]) == BLOCK_BITS[o]:
                        mask |= 1 << o
                out[f] = mask
    return out
