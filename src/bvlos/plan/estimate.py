"""Pairs, peak memory and time of a plan from the box, the towers and the link model, before anything heavy runs.

The one estimator of bvlos: every constant (bytes and seconds per item, fitted on ``pipeline/bench_city.py``) and
the maths from sizes live here; [`bvlos.workflow.estimate`][bvlos.workflow.estimate] applies them to an area at the
points the workflow needs them (the memory guard of ``plan_area``, the placement of a batch's areas, ``bvlos info``).

- [`estimate_plan`][bvlos.plan.estimate.estimate_plan] works from sizes alone (the box, the number of towers, the model,
  k); with the layers and the towers at hand [`estimate_area`][bvlos.plan.estimate.estimate_area] counts the pairs from
  the free cubes and the towers' cells (exactly under the paper preset). ``bvlos info AREA_FILE`` prints it
  ([`bvlos.workflow.estimate.area_estimate`][bvlos.workflow.estimate.area_estimate]).
- [`MemoryEstimate`][bvlos.plan.estimate.MemoryEstimate] is the memory guard's form of the same sum (sizes and bytes, no
  time, the implicit search only: no edge is stored), with the same per-item constants.

Model
-----
Sizes: cubes ``N = h·m·n``, ground cells ``G = m·n``, pairs P, and for the explicit graph edges
``E = P·(2 + 26·φ·s)`` (an up and a down edge per pair, a move to each free neighbour that sees the same
tower; φ the free share of the cubes, s the share of those neighbours that see the pair's tower,
[`SHARED_NEIGHBOURS`][bvlos.plan.estimate.SHARED_NEIGHBOURS]).

- P, paper preset: every tower sees the free cubes of its square ``|Δx|, |Δy| ≤ z`` at level z, clipped to
  the box (counted exactly from the towers' cells, or its expectation for towers spread evenly);
- P, physical model: ``min(k, towers in range)`` per free cube (towers in range counted in the square of
  side ``2·range + 1``, so an upper bound), which is ``k`` per free cube at city densities.

Peak RSS (bytes) = [`FIXED_BYTES`][bvlos.plan.estimate.FIXED_BYTES] +
[`BYTES_PER_CUBE`][bvlos.plan.estimate.BYTES_PER_CUBE]·N +
[`BYTES_PER_GROUND_CELL`][bvlos.plan.estimate.BYTES_PER_GROUND_CELL]·G + bytes per pair·P +
[`SEARCH_BYTES_PER_VERTEX`][bvlos.plan.estimate.SEARCH_BYTES_PER_VERTEX]·V·Σa (+
[`BYTES_PER_EDGE`][bvlos.plan.estimate.BYTES_PER_EDGE]·E when the explicit CSR graph is built), with V = min(free cubes,
P) + P the vertices. The sum is over the S searches held at once (one per start, at most the cores:
[`bvlos.workflow.missions.search_threads`][bvlos.workflow.missions.search_threads]; the S largest), ``a`` the share of
its buffers a search writes ([`buffers_written`][bvlos.plan.estimate.buffers_written]): 1 when it is expected to reach
[`bvlos.plan.buffers.POPULATE_SHARE`][bvlos.plan.buffers.POPULATE_SHARE] of the box or more (its buffers are mapped
whole) or for the explicit search (its arrays are filled), else that share (its zero-started labels fault in only the
pages it writes, [`bvlos.plan.labels`][bvlos.plan.labels]). The constants are fitted to the peak RSS of ``plan_area`` +
``write_outputs`` on the synthetic city boxes of ``pipeline/bench_city.py`` (200², 500² and 1000² × 12, both models:
within -2 % to +8 % at 500² and 1000²).

Seconds: per stage (start, read, layers, pairs, graph, search, fly, outputs), a fixed part and one per item (read:
per ground cell; layers: per cube; pairs: per pair under the paper preset, per cube for the physical model's
ranking; graph: per pair, and per edge when explicit; search: per vertex settled; fly: per mission; outputs: per
cube), the warm wall time of ``bvlos route`` on the benchmark machine (two cores shared, load about 2), numba's
kernels compiled: their one-time compilation on a fresh machine is apart
([`bvlos.workflow.estimate.kernel_cache`][bvlos.workflow.estimate.kernel_cache]). A
search settles about the vertices within the mission's length of its start: the share ``min(1, π·L²/A)`` of
the box (A its ground area, L the ground distance from start to goal; a whole search without the missions).
"""

from __future__ import annotations

import logging
import math
import os
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Literal

import numpy as np
from numpy.typing import ArrayLike, NDArray

from bvlos.plan.buffers import POPULATE_SHARE

if TYPE_CHECKING:
    from bvlos.config.area import Area
    from bvlos.ingest.towers import Towers

log = logging.getLogger(__name__)

#: What any plan loads whatever the box (Python, numpy, GDAL, numba and its kernels, the map outputs), bytes.
FIXED_BYTES = 320 * 2**20
#: Per cube: free / no-fly masks, ground risk and safeness (float64), coverage, the search's per-cube tables (its
#: pair offsets, free flags and move masks).
BYTES_PER_CUBE = 52
#: Per ground cell: the 2D layers, the building footprints as read (at about one building per five cells).
BYTES_PER_GROUND_CELL = 100
#: Per pair under the paper preset: the pairs (int32 tower, float64 L and P_HSR), the implicit search's
#: column tables (tower, pair cube, two float64 weights), temporaries of the link and weight computations.
BYTES_PER_PAIR_PAPER = 48
#: Per pair under the physical model (the k-slot ranking tables shrink into the pairs; float32 links; the pairs keep
#: each one's float32 received power, `CubeTowers.power_dbm`, for ``layers/rsrp.tif``).
BYTES_PER_PAIR_PHYSICAL = 50
#: Per pair under the 3GPP model: the physical model's and each pair's float32 median SINR, `CubeTowers.sinr_db`.
BYTES_PER_PAIR_3GPP = BYTES_PER_PAIR_PHYSICAL + 4
#: Per vertex of each search running at once: an int64 label (or float64 distance) and an int32 predecessor,
#: both ways.
SEARCH_BYTES_PER_VERTEX = 24
#: Per edge of the explicit CSR graph (indices and weights, 12 bytes, and the build's temporaries). The implicit
#: search of ``plan_area`` stores none.
BYTES_PER_EDGE = 30
#: Moves out of a cube: its 26 neighbours.
NEIGHBOURS = 26
#: Towers per cube assumed before the towers are read (`bvlos.workflow.estimate.memory_estimate`), when the
#: link model does not cap them.
PAIRS_PER_CUBE = 4
#: Share of a pair's free neighbour cubes that see the same tower, so that a move joins them (measured on the
#: synthetic city boxes of ``pipeline/bench_city.py``, 200² to 1000² × 12 at 40 towers per km²: 23.3 edges per
#: pair under the paper preset, 22.1 under the physical model's k = 4 strongest).
SHARED_NEIGHBOURS = {"paper": 0.867, "physical": 0.818}

# Seconds per item, warm (numba's kernels compiled and cached), fitted on ``bvlos route --no-cache`` of the embedded
# areas (pipeline/areas/*.toml: 0.06 to 1.1 M cubes, 0.1 to 1.7 M pairs) on the benchmark machine (2 cores, load
# about 2; docs/performance.md "bvlos info against the plan"). ``bvlos info`` measures read and layers itself.
_STARTUP = 2.7  # Python, numpy, GDAL, numba and bvlos imported, the area file read (2.4-3.2 s)
_READ_FIXED = 1.2  # the sources opened and read (an OSM extract of a city centre: 1-2.7 s)
_READ_PER_GROUND_CELL = 1.8e-6
_LAYERS_FIXED = 0.4  # obstacle buffers, zones and population rasterised (0.5-0.7 s on the embedded areas)
_LAYERS_PER_CUBE = 0.22e-6
_PAPER_PAIRS_FIXED = 0.2  # the visibility squares (0.23-0.33 s on the embedded areas)
_PAPER_PAIRS_PER_PAIR = 0.1e-6  # on both cores
_PHYSICAL_PAIRS_FIXED = 0.3  # the transmitters, rooftop masts, tiles (0.55-1.43 s on the embedded areas)
_PHYSICAL_PAIRS_PER_CUBE = 0.6e-6  # the ranking, nearest first, on both cores
_PHYSICAL_OBSTACLES_FACTOR = 15.0  # line of sight from the obstacle layer: the ranking's cost is about 15x
_GRAPH_PER_PAIR = {"paper": 0.12e-6, "physical": 0.09e-6}  # the column tables, on both cores
_SEARCH_PER_VERTEX = {"paper": 0.35e-6, "physical": 0.5e-6}  # per vertex within reach (searches one by one)
_FLY_PER_MISSION = 0.5  # the flown line: smoothing, the verifier's volumes (0.1-1.8 s)
_OUTPUTS_FIXED = 3.3  # the maps, profiles, styles, project, plans and manifest (3.1-4.5 s)
_OUTPUTS_PER_CUBE = 0.18e-6
_EXPLICIT_PER_EDGE = 0.25e-6


@dataclass(frozen=True)
class Estimate:
    """What a plan will take.

    Attributes
    ----------
    pairs
        (cube, tower) pairs (pair vertices).
    bytes
        peak resident memory of ``plan_area`` and ``write_outputs``, bytes.
    seconds
        CPU seconds of the whole plan on the benchmark machine (its stages in ``stage_seconds``).
    cubes
        h·m·n.
    edges
        edges of the explicit graph (stored only with ``search = "explicit"``).
    search
        ``"implicit"`` (what ``plan_area`` runs) or ``"explicit"`` (the CSR reference).
    stage_seconds
        seconds per stage: read, layers, pairs, graph, search, outputs.
    """

    pairs: int
    bytes: int
    seconds: float
    cubes: int
    edges: int
    search: str
    stage_seconds: dict[str, float] = field(default_factory=dict, compare=False)

    def __str__(self) -> str:
        stored = "stored" if self.search == "explicit" else "not stored"
        stages = ", ".join(f"{k} {v:.1f} s" for k, v in self.stage_seconds.items())
        return (
            f"{self.cubes:,} cubes, {self.pairs:,} cube-tower pairs, {self.edges:,} edges ({stored}): "
            f"peak about {_gib(self.bytes)}, about {self.seconds:.0f} s ({stages})"
        )


def _gib(n: float) -> str:
    return f"{n / 2**30:.2f} GiB" if n >= 2**30 else f"{n / 2**20:.0f} MiB"


@dataclass(frozen=True)
class MemoryEstimate:
    """The sizes of a plan and the bytes they take: the memory guard's estimate (no time; the implicit search).

    Attributes
    ----------
    cubes
        h·m·n (a float: a ceiling of 1e300 m gives more cubes than an int64 holds).
    ground_cells
        m·n.
    pairs
        expected (cell, tower) pairs (0 before the towers are known).
    edges
        expected graph edges, for the log: the implicit search stores none.
    per_cube_bytes
        bytes per cube of the layers.
    per_pair_bytes
        bytes per pair ([`BYTES_PER_PAIR_PAPER`][bvlos.plan.estimate.BYTES_PER_PAIR_PAPER],
        [`BYTES_PER_PAIR_PHYSICAL`][bvlos.plan.estimate.BYTES_PER_PAIR_PHYSICAL] or
        [`BYTES_PER_PAIR_3GPP`][bvlos.plan.estimate.BYTES_PER_PAIR_3GPP]).
    vertices
        search vertices (covered cubes, at most the free ones, and pairs).
    searches
        search buffers held at once, in whole buffers ([`buffers_written`][bvlos.plan.estimate.buffers_written]).
    """

    cubes: float
    ground_cells: float
    pairs: int = 0
    edges: int = 0
    per_cube_bytes: int = BYTES_PER_CUBE
    per_pair_bytes: int = BYTES_PER_PAIR_PAPER
    vertices: int = 0
    searches: float = 1.0

    @property
    def layers_bytes(self) -> float:
        """Bytes of the per-cube and per-ground-cell layers."""
        return self.cubes * self.per_cube_bytes + self.ground_cells * BYTES_PER_GROUND_CELL

    @property
    def graph_bytes(self) -> float:
        """Bytes of the pairs and of the search buffers held at once."""
        return float(self.pairs * self.per_pair_bytes + SEARCH_BYTES_PER_VERTEX * self.vertices * self.searches)

    @property
    def total_bytes(self) -> float:
        """Peak bytes: [`FIXED_BYTES`][bvlos.plan.estimate.FIXED_BYTES], the layers and the graph."""
        return FIXED_BYTES + self.layers_bytes + self.graph_bytes

    def __str__(self) -> str:
        text = f"{format_count(self.cubes)} cubes ({format_bytes(self.layers_bytes)} of layers)"
        if self.pairs:
            graph = format_bytes(self.graph_bytes)
            text += f", {self.pairs:,} cell-tower pairs ({graph}; {self.edges:,} edges, not stored)"
        return text + f": about {format_bytes(self.total_bytes)}"


def format_count(v: float) -> str:
    """A count with thousands separators, or in powers of ten when it is astronomical."""
    return f"{int(v):,}" if abs(v) < 1e15 else f"{float(v):.3g}"


def format_bytes(n: float) -> str:
    """``1.5 GiB``-style text of a byte count."""
    for unit, size in (("PiB", 2**50), ("TiB", 2**40), ("GiB", 2**30), ("MiB", 2**20), ("KiB", 2**10)):
        if abs(n) >= size:
            return f"{n / size:.3g} {unit}"
    return f"{int(n)} B"


def _clipped_span(size: int, radius: int) -> int:
    """Σ over the cells x of a row of ``size`` of |[x - radius, x + radius] ∩ [0, size)|."""
    x = np.arange(size)
    return int((np.minimum(x + radius, size - 1) - np.maximum(x - radius, 0) + 1).sum())


def _square_sum(free2d: NDArray[np.bool_], col: NDArray[np.int64], row: NDArray[np.int64], radius: int) -> int:
    """Σ over towers of the free ground cells within Chebyshev ``radius`` (a summed-area table)."""
    m, n = free2d.shape
    table = np.zeros((m + 1, n + 1), dtype=np.int64)
    np.cumsum(np.cumsum(free2d, axis=0, dtype=np.int64), axis=1, out=table[1:, 1:])
    x0, x1 = np.clip(col - radius, 0, n), np.clip(col + radius + 1, 0, n)
    y0, y1 = np.clip(row - radius, 0, m), np.clip(row + radius + 1, 0, m)
    return int((table[y1, x1] - table[y0, x1] - table[y1, x0] + table[y0, x0]).sum())


def _towers_in_range(col: NDArray[np.int64], row: NDArray[np.int64], m: int, n: int, radius: int) -> NDArray:
    """int64 (m, n): towers within Chebyshev ``radius`` of each ground cell (towers outside the box included)."""
    x0, y0 = int(min(col.min(), 0)), int(min(row.min(), 0))
    w, hgt = int(max(col.max(), n - 1)) - x0 + 1, int(max(row.max(), m - 1)) - y0 + 1
    grid = np.zeros((hgt + 1, w + 1), dtype=np.int64)
    np.add.at(grid, (row - y0 + 1, col - x0 + 1), 1)
    table = np.cumsum(np.cumsum(grid, axis=0), axis=1)
    ys, xs = np.arange(m) - y0, np.arange(n) - x0
    ya, yb = np.clip(ys - radius, 0, hgt), np.clip(ys + radius + 1, 0, hgt)
    xa, xb = np.clip(xs - radius, 0, w), np.clip(xs + radius + 1, 0, w)
    return table[yb][:, xb] - table[ya][:, xb] - table[yb][:, xa] + table[ya][:, xa]


def count_pairs(
    free: NDArray[np.bool_],
    tower_col: ArrayLike,
    tower_row: ArrayLike,
    model: Literal["paper", "physical"],
    max_towers: int | None = 4,
    range_cells: int | None = None,
) -> int:
    """Pairs of a box from its free cubes and its towers' ground cells.

    Parameters
    ----------
    free
        bool (h, m, n): the free cubes.
    tower_col, tower_row
        int (T,): the towers' ground cells (may lie outside the box).
    model
        ``"paper"``: exact, the free cubes of each tower's square ``|Δx|, |Δy| ≤ z``; ``"physical"``:
        ``min(k, towers within range_cells (Chebyshev))`` per free cube, an upper bound.
    max_towers
        k of the physical model (None: every tower in range).
    range_cells
        the physical model's range in cells (None: every tower).
    """
    free = np.asarray(free, dtype=bool)
    if free.ndim != 3:
        raise ValueError(f"free must be a (h, m, n) bool array, not shape {free.shape}")
    col = np.asarray(tower_col, dtype=np.int64).reshape(-1)
    row = np.asarray(tower_row, dtype=np.int64).reshape(-1)
    h, m, n = free.shape
    if col.size == 0:
        return 0
    if model == "paper":
        return sum(_square_sum(free[z - 1], col, row, z) for z in range(1, h + 1))
    radius = m + n if range_cells is None else int(range_cells)
    in_range = _towers_in_range(col, row, m, n, min(radius, m + n))
    per_cube = in_range if max_towers is None else np.minimum(in_range, int(max_towers))
    return int((free * per_cube[None]).sum())


def _expected_pairs(
    shape3d: tuple[int, int, int],
    n_towers: int,
    model: str,
    max_towers: int | None,
    free_fraction: float,
    range_cells: int | None,
) -> int:
    """Pairs for ``n_towers`` spread evenly over the box."""
    h, m, n = shape3d
    if n_towers == 0:
        return 0
    density = n_towers / (m * n)  # towers per ground cell
    if model == "paper":
        return int(sum(free_fraction * density * _clipped_span(n, z) * _clipped_span(m, z) for z in range(1, h + 1)))
    radius = m + n if range_cells is None else range_cells
    in_range = n_towers * min(1.0, math.pi * radius**2 / (m * n))
    per_cube = in_range if max_towers is None else min(float(max_towers), in_range)
    return int(h * m * n * free_fraction * per_cube)


def buffers_written(
    shares: Sequence[float], searches_at_once: int, search: Literal["implicit", "explicit"] = "implicit"
) -> float:
    """Search buffers held at once, in whole buffers (of ``SEARCH_BYTES_PER_VERTEX`` per vertex): the sum over
    the ``searches_at_once`` largest of the searches' shares of the box (module docstring), 1 without searches."""
    written = sorted((1.0 if search == "explicit" or a >= POPULATE_SHARE else a for a in shares), reverse=True)
    return float(sum(written[: max(1, searches_at_once)])) if written else 1.0


def farthest_goals_m(area: Area) -> list[float]:
    """Per start of ``area``'s missions (one search each, until its farthest goal is settled), the ground
    distance to that goal, metres."""
    grid = area.grid
    farthest: dict[tuple[float, ...], float] = {}
    for mission in area.missions:
        (x0, x1), (y0, y1) = grid.from_lonlat([mission.start[0], mission.goal[0]], [mission.start[1], mission.goal[1]])
        key = tuple(mission.start)
        farthest[key] = max(farthest.get(key, 0.0), math.hypot(float(x1 - x0), float(y1 - y0)))
    return list(farthest.values())


def _shares(lengths_m: Sequence[float], box_m2: float) -> list[float]:
    """The share ``min(1, π·L²/A)`` of a box of ground area A that a search to a goal L metres away reaches."""
    return [min(1.0, math.pi * float(d) ** 2 / box_m2) for d in lengths_m]


def reach_shares(area: Area) -> list[float]:
    """Per start of ``area``'s missions, the share of the box its search is expected to reach (`_shares`
    of [`farthest_goals_m`][bvlos.plan.estimate.farthest_goals_m])."""
    grid = area.grid
    return _shares(farthest_goals_m(area), grid.width * grid.height * grid.cell_size**2)


def estimate_plan(
    grid_shape3d: tuple[int, int, int],
    n_towers: int,
    model: Literal["paper", "physical"] = "paper",
    max_towers: int | None = 4,
    *,
    search: Literal["implicit", "explicit"] = "implicit",
    pairs: int | None = None,
    free_fraction: float = 0.945,
    range_cells: int | None = 500,
    line_of_sight: str = "itu_p1410",
    missions: int = 2,
    mission_lengths_m: Sequence[float] | None = None,
    cell_size: float = 10.0,
    searches_at_once: int | None = None,
    flown: int | None = None,
    measured: Mapping[str, float] | None = None,
) -> Estimate:
    """Pairs, peak memory and time of a plan, from sizes.

    Parameters
    ----------
    grid_shape3d
        (h, m, n) of the box.
    n_towers
        towers serving the box.
    model
        the link model.
    max_towers
        k strongest towers per cube of the physical model (None: every visible tower).
    search
        ``"implicit"`` (``plan_area``) or ``"explicit"`` (the CSR graph of ``build_area_graph`` is built too).
    pairs
        the pairs when known ([`count_pairs`][bvlos.plan.estimate.count_pairs]); else their expectation for towers
        spread evenly.
    free_fraction
        share of the cubes that are free (0.945 for buildings on 20 % of the ground, 5-60 m, 12 levels).
    range_cells
        the physical model's range in cells (``max_range_m / ℓ``; None: no limit).
    line_of_sight
        the physical model's line of sight (``"obstacles"`` ranks about 15x slower).
    missions
        searches to count when their lengths are not given (each settles every vertex).
    mission_lengths_m
        ground distance from start to goal of each search, metres (it settles the vertices within about
        that distance of its start).
    cell_size
        ℓ, metres (for the missions' share of the box).
    searches_at_once
        searches whose buffers are held at once
        ([`bvlos.workflow.missions.search_threads`][bvlos.workflow.missions.search_threads]); default: the searches, at
        most the cores (1 for the explicit graph).
    flown
        missions flown (default: ``missions``).
    measured
        seconds of stages already measured (``bvlos info`` reads the sources and builds the layers: ``read``,
        ``layers``), in place of their estimates.

    Returns
    -------
    Estimate
    """
    h, m, n = (int(v) for v in grid_shape3d)
    if min(h, m, n) < 1 or n_towers < 0:
        raise ValueError(f"grid_shape3d {grid_shape3d} must be positive sizes and n_towers {n_towers} ≥ 0")
    if model not in ("paper", "physical") or search not in ("implicit", "explicit"):
        raise ValueError(f"model {model!r} must be 'paper' or 'physical', search {search!r} 'implicit' or 'explicit'")
    cubes, ground = h * m * n, m * n
    if pairs is None:
        pairs = _expected_pairs((h, m, n), n_towers, model, max_towers, free_fraction, range_cells)
    edges = int(pairs * (2 + NEIGHBOURS * free_fraction * SHARED_NEIGHBOURS[model]))
    per_pair = BYTES_PER_PAIR_PAPER if model == "paper" else BYTES_PER_PAIR_PHYSICAL
    vertices = min(int(free_fraction * cubes), pairs) + pairs  # cell vertices (at most the free cubes) and pairs
    searches = len(mission_lengths_m) if mission_lengths_m is not None else missions
    if searches_at_once is None:
        searches_at_once = 1 if search == "explicit" else max(1, min(searches, os.cpu_count() or 1))
    if mission_lengths_m is None:
        shares = [1.0] * missions
    else:
        shares = _shares(mission_lengths_m, m * n * cell_size**2)
    searched = sum(shares)
    total = float(FIXED_BYTES + BYTES_PER_CUBE * cubes + BYTES_PER_GROUND_CELL * ground + per_pair * pairs)
    total += SEARCH_BYTES_PER_VERTEX * vertices * buffers_written(shares, searches_at_once, search)
    if search == "explicit":
        total += BYTES_PER_EDGE * edges

    if model == "paper":
        pair_s = _PAPER_PAIRS_FIXED + _PAPER_PAIRS_PER_PAIR * pairs
    else:
        pair_s = _PHYSICAL_PAIRS_PER_CUBE * cubes * (_PHYSICAL_OBSTACLES_FACTOR if line_of_sight == "obstacles" else 1)
        pair_s += _PHYSICAL_PAIRS_FIXED
    stage_seconds = {
        "start": _STARTUP,
        "read": _READ_FIXED + _READ_PER_GROUND_CELL * ground,
        "layers": _LAYERS_FIXED + _LAYERS_PER_CUBE * cubes,
        "pairs": pair_s,
        "graph": _GRAPH_PER_PAIR[model] * pairs + (_EXPLICIT_PER_EDGE * edges if search == "explicit" else 0.0),
        "search": _SEARCH_PER_VERTEX[model] * vertices * searched,
        "fly": _FLY_PER_MISSION * (flown if flown is not None else missions),
        "outputs": _OUTPUTS_FIXED + _OUTPUTS_PER_CUBE * cubes,
    }
    stage_seconds.update(measured or {})
    return Estimate(
        pairs=int(pairs), bytes=int(total), seconds=float(sum(stage_seconds.values())), cubes=cubes, edges=edges,
        search=search, stage_seconds=stage_seconds,
    )  # fmt: skip


def estimate_area(
    area: Area,
    towers: Towers | None = None,
    *,
    free: NDArray[np.bool_] | None = None,
    search: Literal["implicit", "explicit"] = "implicit",
    pairs: int | None = None,
    free_fraction: float = 0.945,
    measured: Mapping[str, float] | None = None,
) -> Estimate:
    """[`estimate_plan`][bvlos.plan.estimate.estimate_plan] of an area: its box, link model and missions; its towers and
    free cubes when given.

    Parameters
    ----------
    area
        the area.
    towers
        the towers serving the box (their number; with ``free`` their cells count the pairs), or None: none known.
    free
        bool (h, m, n): the free cubes, or None (their share taken as ``free_fraction``).
    search
        as [`estimate_plan`][bvlos.plan.estimate.estimate_plan].
    pairs
        the pairs when known otherwise (the physical model's usable pairs from a sample of the free cubes), in place
        of [`count_pairs`][bvlos.plan.estimate.count_pairs].
    free_fraction
        the free share of the cubes without ``free``.
    measured
        as [`estimate_plan`][bvlos.plan.estimate.estimate_plan].
    """
    grid = area.grid
    physical = area.link.physical if area.link.model == "physical" else None
    model: Literal["paper", "physical"] = "physical" if physical is not None else "paper"
    k = physical.max_towers if physical is not None else None
    range_cells = None
    if physical is not None and physical.max_range_m is not None:
        range_cells = int(math.ceil(physical.max_range_m / grid.cell_size))
    n_towers = 0 if towers is None else len(towers)
    share = free_fraction
    if free is not None:
        share = float(np.asarray(free).mean())
        if pairs is None and towers is not None:
            pairs = count_pairs(free, towers.col, towers.row, model, k, range_cells)
    farthest = farthest_goals_m(area)
    est = estimate_plan(
        grid.shape3d, n_towers, model, k, search=search, pairs=pairs, free_fraction=share, range_cells=range_cells,
        line_of_sight=physical.line_of_sight if physical is not None else "itu_p1410",
        missions=1, mission_lengths_m=farthest or None, cell_size=grid.cell_size, flown=len(area.missions),
        measured=measured,
    )  # fmt: skip
    log.debug("plan estimate: %s", est)
    return est
