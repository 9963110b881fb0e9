"""One memory estimator for a plan, and the guard that refuses a plan too large for the machine.

:func:`plan_area` calls :func:`check_memory` twice, before anything large is allocated: once the area is read
and the grid is known (:func:`estimate_memory` with no towers: the per-cube layers), and again once the layers
and the towers are known (the (cell, tower) pairs and the graph). Both refuse with an
:class:`~bvlos.errors.InputError` that gives the numbers and what to change.

What is counted (MODEL.md §5 sizes; bytes per item shared with :mod:`bvlos.plan.estimate`, fitted to the peak
RSS of ``plan_area`` + ``write_outputs`` on the city-scale boxes of ``pipeline/bench_city.py``):

- cubes ``N = h·m·n``: the per-cube layers and their temporaries (no-fly, obstacle and free masks, ground risk
  and safeness in float64, coverage): :data:`BYTES_PER_CUBE`;
- ground cells ``m·n``: the 2D layers (obstacle tops, population, rasterisation buffers): :data:`BYTES_PER_CELL`;
- pairs ``P``: the (cell, tower) pairs (:class:`~bvlos.plan.cubetowers.CubeTowers`), their link values, the
  implicit search's column tables and per-pair temporaries: :data:`BYTES_PER_PAIR` (physical model:
  :data:`BYTES_PER_PAIR_PHYSICAL`). Under the paper preset P is counted exactly from the free cubes and the
  towers (each tower's square of side ``1 + 2z`` at level z, clipped to the box: ``Σ_z (1+2z)²`` per tower
  inside, and fewer at the edge, :func:`bvlos.plan.estimate.count_pairs`); under the physical model it is bounded by
  ``min(k, towers in range)`` per free cube (the same function);
- the searches' buffers: :data:`SEARCH_BYTES_PER_VERTEX` per vertex (``min(free cubes, P) + P``) for each search
  held at once (one per distinct start, at most the cores), times the share of them it writes
  (:func:`bvlos.plan.estimate.buffers_written`: all of them for a search expected to reach a quarter of the
  box or more, else about that share);
- a fixed :data:`FIXED_BYTES` for what planning loads whatever the box (the numba-compiled search, GDAL
  drivers, scipy, matplotlib for the maps);
- edges ``E = P·(2 + 26·φ)`` with φ the free share of the cubes (an up and a down edge per pair, and a move to
  each of the 26 neighbours that is free) are counted for the log, but cost nothing: ``plan_area`` searches the
  implicit graph and never stores them (:data:`BYTES_PER_EDGE` = 0; the explicit CSR graph of
  :func:`bvlos.build_area_graph` takes about 30 bytes per edge more).

The limit is the machine's available memory (``MemAvailable`` of ``/proc/meminfo``) unless the caller gives one
(``plan_area(..., max_memory_bytes=...)``, ``bvlos route --max-memory 4G``).
"""

from __future__ import annotations

import logging
import math
import os
import re
from dataclasses import dataclass
from pathlib import Path

import numpy as np
from numpy.typing import ArrayLike, NDArray

from bvlos.config.area import Area
from bvlos.errors import InputError
from bvlos.plan import estimate as plan_estimate

log = logging.getLogger(__name__)

# One set of constants with the refined estimator (bvlos.plan.estimate, fitted on pipeline/bench_city.py).
#: Bytes per cube (h·m·n) of the layers and the arrays built from them, temporaries included.
BYTES_PER_CUBE = plan_estimate.BYTES_PER_CUBE
#: Bytes per ground cell (m·n) of the 2D layers and rasterisation buffers.
BYTES_PER_CELL = plan_estimate.BYTES_PER_GROUND_CELL
#: Bytes per (cell, tower) pair: the pairs, the implicit search's column tables, per-pair temporaries.
BYTES_PER_PAIR = plan_estimate.BYTES_PER_PAIR_PAPER
#: The same under the physical model.
BYTES_PER_PAIR_PHYSICAL = plan_estimate.BYTES_PER_PAIR_PHYSICAL
#: Bytes per vertex of each search running at once (distance and predecessor, both ways).
SEARCH_BYTES_PER_VERTEX = plan_estimate.SEARCH_BYTES_PER_VERTEX
#: Bytes per graph edge stored: none, the search is implicit.
BYTES_PER_EDGE = 0
#: Bytes planning adds whatever the box: libraries loaded and compiled on first use (numba, GDAL drivers, scipy),
#: reader buffers, the map outputs.
FIXED_BYTES = plan_estimate.FIXED_BYTES
#: Moves out of a cube: its 26 neighbours.
NEIGHBOURS = 26

_UNITS = {"": 1, "b": 1, "k": 2**10, "m": 2**20, "g": 2**30, "t": 2**40}


@dataclass(frozen=True)
class MemoryEstimate:
    """The sizes of a plan and the bytes they take.

    Attributes
    ----------
    cubes
        h·m·n (a float: a ceiling of 1e300 m gives more cubes than an int64 holds).
    ground_cells
        m·n.
    pairs
        expected (cell, tower) pairs (0 before the towers are known).
    edges
        expected graph edges.
    per_cube_bytes
        bytes per cube of the layers (more under the physical model's k best towers).
    per_pair_bytes
        bytes per pair (more under the physical model).
    vertices
        search vertices (covered cubes, at most the free ones, and pairs).
    searches
        search buffers held at once, in whole buffers (:func:`bvlos.plan.estimate.buffers_written`).
    """

    cubes: float
    ground_cells: float
    pairs: int = 0
    edges: int = 0
    per_cube_bytes: int = BYTES_PER_CUBE
    per_pair_bytes: int = BYTES_PER_PAIR
    vertices: int = 0
    searches: float = 1.0

    @property
    def layers_bytes(self) -> float:
        return self.cubes * self.per_cube_bytes + self.ground_cells * BYTES_PER_CELL

    @property
    def graph_bytes(self) -> float:
        search = SEARCH_BYTES_PER_VERTEX * self.vertices * self.searches
        return float(self.pairs * self.per_pair_bytes + search + self.edges * BYTES_PER_EDGE)

    @property
    def total_bytes(self) -> float:
        return FIXED_BYTES + self.layers_bytes + self.graph_bytes

    def __str__(self) -> str:
        text = f"{_count(self.cubes)} cubes ({format_bytes(self.layers_bytes)} of layers)"
        if self.pairs:
            graph = format_bytes(self.graph_bytes)
            text += f", {self.pairs:,} cell-tower pairs ({graph}; {self.edges:,} edges, not stored)"
        return text + f": about {format_bytes(self.total_bytes)}"


def _count(v: float) -> str:
    """A count with thousands separators, or in powers of ten when it is astronomical."""
    return f"{int(v):,}" if abs(v) < 1e15 else f"{float(v):.3g}"


def format_bytes(n: float) -> str:
    """``1.5 GiB``-style text of a byte count."""
    for unit, size in (("PiB", 2**50), ("TiB", 2**40), ("GiB", 2**30), ("MiB", 2**20), ("KiB", 2**10)):
        if abs(n) >= size:
            return f"{n / size:.3g} {unit}"
    return f"{int(n)} B"


def parse_memory(text: str | int | float) -> int:
    """Bytes of a size such as ``"4G"``, ``"512M"``, ``"1.5GiB"``, ``"2000000000"`` (powers of 1024).

    Raises
    ------
    InputError
        a size that is not a positive number with an optional unit (B, K, M, G, T; KiB, KB, ... alike).
    """
    if isinstance(text, int | float) and not isinstance(text, bool):
        value, unit = float(text), ""
    else:
        match = re.fullmatch(r"\s*([0-9]*\.?[0-9]+(?:[eE][+-]?[0-9]+)?)\s*([kKmMgGtT]?)(?:i?[bB])?\s*", str(text))
        if not match:
            raise InputError(f"memory size {text!r}: give a number of bytes with an optional unit, e.g. 4G or 512M")
        value, unit = float(match.group(1)), match.group(2).lower()
    if not (math.isfinite(value) and value > 0):
        raise InputError(f"memory size {text!r} must be positive")
    return int(value * _UNITS[unit])


def available_memory(meminfo: Path = Path("/proc/meminfo")) -> int | None:
    """``MemAvailable`` of ``/proc/meminfo`` in bytes, or None where the file does not say."""
    try:
        for line in meminfo.read_text().splitlines():
            if line.startswith("MemAvailable:"):
                return int(line.split()[1]) * 1024
    except (OSError, ValueError, IndexError):
        return None
    return None


def estimate_memory(
    area: Area,
    free: NDArray[np.bool_] | None = None,
    tower_col: ArrayLike | None = None,
    tower_row: ArrayLike | None = None,
) -> MemoryEstimate:
    """The memory a plan of ``area`` needs: the layers from the grid alone, the graph once the free cubes and
    the towers are given.

    Parameters
    ----------
    area
        the area (its grid and link model).
    free
        bool (h, m, n): the free cubes, or None before the layers exist.
    tower_col, tower_row
        int (T,): the towers' ground cells, or None before they are known.

    Returns
    -------
    MemoryEstimate
        sizes and bytes; pairs and edges 0 without towers.
    """
    grid = area.grid
    h, m, n = (float(v) for v in grid.shape3d)  # floats: a ceiling of 1e300 must not overflow
    cubes = h * m * n
    est = MemoryEstimate(cubes=cubes, ground_cells=m * n)
    if free is None or tower_col is None or tower_row is None:
        return est
    if area.link.model == "paper" or area.link.physical is None:
        pairs = plan_estimate.count_pairs(free, tower_col, tower_row, "paper")
    else:
        physical = area.link.physical
        radius = area.tower_reach if physical.visibility != "square" else grid.levels
        pairs = plan_estimate.count_pairs(free, tower_col, tower_row, "physical", physical.max_towers, radius)
    share = float(np.asarray(free).mean()) if np.asarray(free).size else 0.0
    edges = int(pairs * (2 + NEIGHBOURS * share))
    is_physical = area.link.model == "physical" and area.link.physical is not None
    starts = len({tuple(mission.start) for mission in area.missions})
    return MemoryEstimate(
        cubes=est.cubes,
        ground_cells=est.ground_cells,
        pairs=pairs,
        edges=edges,
        per_cube_bytes=est.per_cube_bytes,
        per_pair_bytes=BYTES_PER_PAIR_PHYSICAL if is_physical else BYTES_PER_PAIR,
        vertices=min(int(np.count_nonzero(free)), pairs) + pairs,
        searches=plan_estimate.buffers_written(plan_estimate.reach_shares(area), min(starts, os.cpu_count() or 1)),
    )


def _advice(area: Area, est: MemoryEstimate, limit: int) -> str:
    grid = area.grid
    if limit <= FIXED_BYTES:
        return f"a limit above the {format_bytes(FIXED_BYTES)} any plan needs"
    factor = (est.total_bytes - FIXED_BYTES) / (limit - FIXED_BYTES)  # what the box's arrays must shrink by
    if not est.pairs:  # the layers alone: they grow as 1/ℓ³ and as the ceiling
        ceiling = grid.levels * grid.cell_size / factor / 1.1
        tips = [f"cell_size_m above {grid.cell_size * factor ** (1 / 3) * 1.05:.3g} m"]
        if ceiling >= grid.cell_size:
            tips.append(f"ceiling_m below {ceiling:.3g} m")
        return "; or ".join([*tips, "a smaller box"])
    if area.link.model == "physical" and area.link.physical is not None:
        k = area.link.physical.max_towers
        tips = [f"a lower [link] max_towers (now {k if k is not None else 'all'})"]
    else:
        tips = ["fewer towers ([towers] radio / net / min_samples filters)"]
    return "; or ".join(
        [*tips, "a lower ceiling_m (a tower is seen from up to (1 + 2z)² cells at level z)", "a larger cell_size_m",
         "a smaller box"]
    )  # fmt: skip


def check_memory(area: Area, est: MemoryEstimate, limit_bytes: int | None, stage: str) -> None:
    """Refuse a plan whose estimate exceeds the limit.

    Parameters
    ----------
    area
        the area (for the message).
    est
        the estimate.
    limit_bytes
        the limit; None: the machine's available memory (no check where it is unknown).
    stage
        what is known at this point, for the log and the message (``"grid"``, ``"towers"``).

    Raises
    ------
    InputError
        naming the sizes, the estimate, the limit and what to change.
    """
    limit = limit_bytes if limit_bytes is not None else available_memory()
    grid = area.grid
    log.info("memory estimate (%s): %s%s", stage, est, f"; limit {format_bytes(limit)}" if limit else "")
    if limit is None or est.total_bytes <= limit:
        return
    h, m, n = grid.shape3d
    source = "--max-memory" if limit_bytes is not None else "the memory available on this machine"
    raise InputError(
        f"{area.path}: the plan needs about {format_bytes(est.total_bytes)}, more than {source} "
        f"({format_bytes(limit)}): the box is {_count(n)} x {_count(m)} cells x {_count(h)} levels of "
        f"{grid.cell_size:g} m = {est}; "
        f"to plan it, give {_advice(area, est, limit)}"
    )
