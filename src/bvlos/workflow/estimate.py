"""What a plan will take, where the workflow needs to know it: the memory guard of ``plan_area``, the placement of a
batch's areas and ``bvlos info``. The constants and the maths from sizes are
[`bvlos.plan.estimate`][bvlos.plan.estimate]'s; this module applies them to an area, reads the machine's memory and
refuses a plan too large for it.

The memory guard
----------------
`plan_area` calls [`check_memory`][bvlos.workflow.estimate.check_memory] twice, before anything large is allocated: once
the area is read and the grid is known ([`estimate_memory`][bvlos.workflow.estimate.estimate_memory] with no towers: the
per-cube layers), and again once the layers and the towers are known (the (cell, tower) pairs and the graph). Both
refuse with an [`InputError`][bvlos.errors.InputError] that gives the numbers and what to change.

What is counted ([model §5][model-graph] sizes; bytes per item of [`bvlos.plan.estimate`][bvlos.plan.estimate], fitted
to the peak RSS of ``plan_area`` + ``write_outputs`` on the city-scale boxes of ``pipeline/bench_city.py``):

- cubes ``N = h·m·n``: the per-cube layers and their temporaries (no-fly, obstacle and free masks, ground risk
  and safeness in float64, coverage): [`BYTES_PER_CUBE`][bvlos.plan.estimate.BYTES_PER_CUBE];
- ground cells ``m·n``: the 2D layers (obstacle tops, population, rasterisation buffers):
  [`BYTES_PER_GROUND_CELL`][bvlos.plan.estimate.BYTES_PER_GROUND_CELL];
- pairs ``P``: the (cell, tower) pairs ([`CubeTowers`][bvlos.plan.cubetowers.CubeTowers]), their link values, the
  implicit search's column tables and per-pair temporaries:
  [`BYTES_PER_PAIR_PAPER`][bvlos.plan.estimate.BYTES_PER_PAIR_PAPER] (physical model:
  [`BYTES_PER_PAIR_PHYSICAL`][bvlos.plan.estimate.BYTES_PER_PAIR_PHYSICAL]; 3GPP model:
  [`BYTES_PER_PAIR_3GPP`][bvlos.plan.estimate.BYTES_PER_PAIR_3GPP]). Under the paper preset P is counted exactly
  from the free cubes and the towers (each tower's square of side ``1 + 2z`` at level z, clipped to the box: ``Σ_z
  (1+2z)²`` per tower inside, and fewer at the edge,
  [`bvlos.plan.estimate.count_pairs`][bvlos.plan.estimate.count_pairs]); under the physical model it is bounded by
  ``min(k, towers in range)`` per free cube (the same function);
- the searches' buffers: [`SEARCH_BYTES_PER_VERTEX`][bvlos.plan.estimate.SEARCH_BYTES_PER_VERTEX] per vertex (``min(free
  cubes, P) + P``) for each search held at once (one per distinct start, at most the cores), times the share of them it
  writes ([`bvlos.plan.estimate.buffers_written`][bvlos.plan.estimate.buffers_written]: all of them for a search
  expected to reach a quarter of the box or more, else about that share);
- a fixed [`FIXED_BYTES`][bvlos.plan.estimate.FIXED_BYTES] for what planning loads whatever the box (the numba-compiled
  search, GDAL drivers, scipy, matplotlib for the maps);
- edges ``E = P·(2 + 26·φ)`` with φ the free share of the cubes (an up and a down edge per pair, and a move to
  each of the 26 neighbours that is free) are counted for the log, but cost nothing: ``plan_area`` searches the
  implicit graph and never stores them (the explicit CSR graph of
  [`bvlos.build_area_graph`][bvlos.workflow.missions.build_area_graph] takes about
  [`BYTES_PER_EDGE`][bvlos.plan.estimate.BYTES_PER_EDGE] bytes per edge more).

The limit is the machine's available memory (``MemAvailable`` of ``/proc/meminfo``) unless the caller gives one
(``plan_area(..., max_memory_bytes=...)``, ``bvlos route --max-memory 4G``). The same limit holds the rasters read
(population, DEMs): `plan_area` reads its sources within
[`bvlos.limits.read_memory_limit`][bvlos.limits.read_memory_limit], and a window whose pixels would not fit is refused
before it is read ([`bvlos.limits.check_read_bytes`][bvlos.limits.check_read_bytes]).

Before any data is read
-----------------------
[`memory_estimate`][bvlos.workflow.estimate.memory_estimate] bounds a plan from the area file alone, for placing a
batch's areas on machines ([`bvlos.workflow.placement`][bvlos.workflow.placement]);
[`area_estimate`][bvlos.workflow.estimate.area_estimate] reads the area's sources and builds its layers (the free cubes
counted), counts or samples the pairs and estimates the peak memory and the time of
[`bvlos.plan_area`][bvlos.workflow.area_plan.plan_area] with
[`bvlos.plan.estimate.estimate_area`][bvlos.plan.estimate.estimate_area], for ``bvlos info``; with a source from
Overpass (not queried) it reads the tower files only and takes the free share from the cruise band
([`cruise_band_share`][bvlos.workflow.estimate.cruise_band_share]).
[`kernel_cache`][bvlos.workflow.estimate.kernel_cache] tells whether numba's kernels are compiled and cached, and what
compiling them adds.
"""

from __future__ import annotations

import logging
import math
import os
import re
import time
from collections.abc import Iterator
from contextlib import contextmanager
from dataclasses import dataclass, replace
from pathlib import Path

import numpy as np
from numpy.typing import ArrayLike, NDArray

from bvlos.config.area import OSM, OVERPASS, Area
from bvlos.errors import InputError
from bvlos.ingest.layers import Layers
from bvlos.ingest.towers import Towers
from bvlos.io.area import read_area
from bvlos.limits import available_memory
from bvlos.plan.estimate import (
    BYTES_PER_PAIR_3GPP,
    BYTES_PER_PAIR_PAPER,
    BYTES_PER_PAIR_PHYSICAL,
    FIXED_BYTES,
    NEIGHBOURS,
    PAIRS_PER_CUBE,
    Estimate,
    MemoryEstimate,
    buffers_written,
    count_pairs,
    estimate_area,
    format_bytes,
    format_count,
    reach_shares,
)
from bvlos.workflow.inputs import Inputs, read_inputs, read_tower_rows
from bvlos.workflow.layers import build_layers, build_towers, highest_cruise_level, lowest_cruise_level
from bvlos.workflow.missions import build_area_pairs

log = logging.getLogger(__name__)

_UNITS = {"": 1, "b": 1, "k": 2**10, "m": 2**20, "g": 2**30, "t": 2**40}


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
        pairs = count_pairs(free, tower_col, tower_row, "paper")
    else:
        physical = area.link.physical
        radius = area.tower_reach if physical.visibility != "square" else grid.levels
        pairs = count_pairs(free, tower_col, tower_row, "physical", physical.max_towers, radius)
    share = float(np.asarray(free).mean()) if np.asarray(free).size else 0.0
    edges = int(pairs * (2 + NEIGHBOURS * share))
    starts = len({tuple(mission.start) for mission in area.missions})
    return MemoryEstimate(
        cubes=est.cubes,
        ground_cells=est.ground_cells,
        pairs=pairs,
        edges=edges,
        per_cube_bytes=est.per_cube_bytes,
        per_pair_bytes=_per_pair_bytes(area),
        vertices=min(int(np.count_nonzero(free)), pairs) + pairs,
        searches=buffers_written(reach_shares(area), min(starts, os.cpu_count() or 1)),
    )


def _per_pair_bytes(area: Area) -> int:
    """Bytes per (cube, tower) pair of the area's link model."""
    if area.link.physical is None or area.link.model == "paper":
        return BYTES_PER_PAIR_PAPER
    return BYTES_PER_PAIR_3GPP if area.link.physical.scenario is not None else BYTES_PER_PAIR_PHYSICAL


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
        f"({format_bytes(limit)}): the box is {format_count(n)} x {format_count(m)} cells x {format_count(h)} "
        f"levels of {grid.cell_size:g} m = {est}; "
        f"to plan it, give {_advice(area, est, limit)}"
    )


# ------------------------------------------------------------------------------ before any data is read
def memory_estimate(area: Area) -> int:
    """Bytes planning ``area`` is expected to need at its peak, from the area file alone (no data read).

    [`estimate_memory`][bvlos.workflow.estimate.estimate_memory] of the grid (the fixed part and the layers), plus the
    pairs it cannot count before the towers are read: every cube with the physical model's ``max_towers``
    ([`PAIRS_PER_CUBE`][bvlos.plan.estimate.PAIRS_PER_CUBE] under the paper preset or ``"all"``) at the estimator's
    bytes per pair. An upper bound for the box, by which a batch places its areas
    ([`MemoryPlanner`][bvlos.workflow.placement.MemoryPlanner]); `plan_area` then checks the exact estimate once the
    layers and towers are known.
    """
    est = estimate_memory(area)
    physical = area.link.physical if area.link.model != "paper" else None
    per_cube = physical.max_towers if physical is not None and physical.max_towers else PAIRS_PER_CUBE
    pairs = int(est.cubes) * per_cube
    per_pair = _per_pair_bytes(area)
    starts = max(1, min(len({tuple(m.start) for m in area.missions}), os.cpu_count() or 1))
    return int(replace(est, pairs=pairs, per_pair_bytes=per_pair, vertices=int(est.cubes) + pairs,
                       searches=starts).total_bytes)  # fmt: skip


#: The kernels a plan compiles (numba, cached on disk), by what needs them: (module, function) entry points, and the
#: seconds their first compilation takes on an idle 2-core machine of the benchmark (``pipeline/bench_compile.py``:
#: ``bvlos route --no-cache`` with an empty ``NUMBA_CACHE_DIR``, numba's compile events summed per entry point;
#: helsinki 22.9 s cold against 10.2 s warm, helsinki-real 47.6 s against 12.5 s; 1.5 to 3 times as long on a
#: machine busy with other work; "physical" and "rsrp layer": 25.8 s measured (the layer 2.5 s of it), less the
#: 3.8 s the tile loop's own compilation lost with ``parallel=True``; "3gpp": 45 s on helsinki-3gpp at load 4 with
#: its tile loop on threads (75 s before), scaled to an idle machine by the physical model's ratio, 1.56).
#: "search" covers the search, the graph, the layers' and the outputs' kernels every plan runs.
KERNELS: dict[str, tuple[float, tuple[tuple[str, str], ...]]] = {
    "search": (9.0, (
        ("bvlos.plan.search", "_column_tables"), ("bvlos.plan.bidirectional", "bidirectional_implicit"),
        ("bvlos.plan.search", "_trace"), ("bvlos.plan.heap", "push"),
        ("bvlos.plan.cubetowers", "_best_links"),
    )),
    "paper": (3.0, (("bvlos.model.link", "_count_visible"), ("bvlos.model.link", "_fill_visible"))),
    "physical": (20.0, (("bvlos.model.strongest", "_run"), ("bvlos.model.strongest", "compact_slots"))),
    "3gpp": (29.0, (
        ("bvlos.model.aerial", "_run"), ("bvlos.model.aerial", "_lattice"), ("bvlos.model.aerial", "_tables"),
        ("bvlos.model.strongest", "compact_slots"),
    )),
    # layers/rsrp.tif (and sinr.tif) of the physical and 3GPP models: the plan compiles it, `bvlos info` does not
    "rsrp layer": (2.5, (("bvlos.plan.cubetowers", "_best_pair_values"),)),
}  # fmt: skip


@dataclass(frozen=True)
class KernelCache:
    """Whether the numba kernels a plan needs are compiled and cached on this machine.

    Attributes
    ----------
    missing
        the groups of [`KERNELS`][bvlos.workflow.estimate.KERNELS] with a kernel not in the cache (or whose cache is
        stale: the source changed).
    seconds
        their one-time compilation, seconds on the benchmark machine.
    folder
        where numba keeps the index (``.nbi``) and code (``.nbc``) files: ``NUMBA_CACHE_DIR`` when set, else the
        ``__pycache__`` folders next to bvlos's modules (or numba's user-wide cache where those are read-only).
    """

    missing: tuple[str, ...]
    seconds: float
    folder: str

    def line(self) -> str:
        """The line ``bvlos info`` prints."""
        if not self.missing:
            return f"numba kernels: compiled and cached (numba cache: {self.folder})"
        return (
            f"first run on this machine: about {self.seconds:.0f} s more to compile the kernels "
            f"({', '.join(self.missing)}; once: numba cache: {self.folder})"
        )


def _cached(module: str, name: str) -> bool:
    """Whether numba's on-disk cache holds a compiled version of ``module.name`` for its current source."""
    import importlib

    function = getattr(importlib.import_module(module), name)
    cache = getattr(function, "_cache", None)
    try:
        return bool(cache._cache_file._load_index())  # type: ignore[union-attr]  # {} when absent or stale
    except Exception:  # numba's cache layout is private: when it changes, say "not cached" rather than fail
        log.debug("numba cache of %s.%s not readable", module, name, exc_info=True)
        return False


def kernel_cache(area: Area) -> KernelCache:
    """The [`KernelCache`][bvlos.workflow.estimate.KernelCache] state of the kernels a plan of ``area`` compiles."""
    import importlib

    import numba

    groups = ["search", *((area.link.name, "rsrp layer") if area.link.physical is not None else ("paper",))]
    missing = tuple(g for g in groups if not all(_cached(m, f) for m, f in KERNELS[g][1]))
    folder = str(getattr(numba.config, "CACHE_DIR", "") or "")
    if not folder:
        search = importlib.import_module("bvlos.plan.search")
        try:
            folder = str(search._dijkstra_implicit._cache._cache_path)  # type: ignore[attr-defined]
            folder = folder.replace(f"{os.sep}plan{os.sep}__pycache__", f"{os.sep}*{os.sep}__pycache__")
        except AttributeError:
            folder = "numba's default"
    return KernelCache(missing=missing, seconds=sum(KERNELS[g][0] for g in missing), folder=folder)


@dataclass(frozen=True)
class AreaEstimate:
    """An area, its towers and what planning it will take (``bvlos info``).

    Attributes
    ----------
    area
        the area file as read.
    towers
        towers serving the box (from the OpenCelliD / OSM files named, ``"osm"`` from the buildings' OSM file read
        for its telecom sites only; None when they come from Overpass, which is not queried here).
    implicit, explicit
        the estimates of ``plan_area`` (implicit search) and of the explicit CSR graph.
    available_bytes
        the machine's available memory (None where unknown).
    free_cubes
        the free cubes, counted on the layers built from the sources (None: not built, their share taken from the
        cruise band, [`cruise_band_share`][bvlos.workflow.estimate.cruise_band_share]).
    pairs_how
        how the pairs were counted, for the report.
    kernels
        the numba kernels' cache ([`kernel_cache`][bvlos.workflow.estimate.kernel_cache]), None when not looked at.
    seconds_here
        what reading the sources, building the layers and sampling the pairs took here, seconds (None: not done).
    """

    area: Area
    towers: int | None
    implicit: Estimate
    explicit: Estimate
    available_bytes: int | None
    free_cubes: int | None = None
    pairs_how: str = ""
    kernels: KernelCache | None = None
    seconds_here: float | None = None

    def lines(self) -> list[str]:
        """The report ``bvlos info`` prints."""
        grid, area = self.area.grid, self.area
        h, m, n = grid.shape3d
        link = area.link.name
        if area.link.physical is not None:
            p = area.link.physical
            scenario = f"{p.scenario}, " if p.scenario is not None else ""
            link += f" ({scenario}max_towers {p.max_towers if p.max_towers is not None else 'all'}, {p.line_of_sight})"
        cubes = h * m * n
        if self.free_cubes is not None:
            free = f"free cubes: {self.free_cubes:,} of {cubes:,} ({100 * self.free_cubes / cubes:.1f} %, counted)"
        else:
            free = f"free cubes: about {100 * cruise_band_share(area) * BUILDING_FREE_SHARE:.0f} % (the cruise band)"
        here = f" (sources read, layers built in {self.seconds_here:.1f} s)" if self.seconds_here is not None else ""
        out = [
            f"area {area.name}: {n:,} x {m:,} cells x {h} levels of {grid.cell_size:g} m "
            f"({n * grid.cell_size / 1000:.3g} x {m * grid.cell_size / 1000:.3g} km, ceiling {h * grid.cell_size:g} m)",
            f"link model: {link}; towers serving the box: "
            + (f"{self.towers:,}" if self.towers is not None else "unknown (from Overpass, not queried here)"),
            free + (f"; pairs {self.pairs_how}" if self.pairs_how else "") + here,
            f"plan (implicit search): {self.implicit}",
            f"explicit CSR graph (reference): {self.explicit}",
        ]
        if self.kernels is not None:
            out.append(self.kernels.line())
        if self.available_bytes is not None:
            fits = "fits" if self.implicit.bytes <= self.available_bytes else "does NOT fit"
            out.append(f"memory available: {self.available_bytes / 2**30:.1f} GiB: the plan {fits}")
        return out


#: Share of the cruise band's cubes free of buildings and zones assumed when the sources are not read (the benchmark
#: city's 0.945: buildings on 20 % of the ground, 5-60 m).
BUILDING_FREE_SHARE = 0.945
#: Ground cells per side of the sample whose cubes' usable pairs the physical model's estimate evaluates (one
#: ground cell in SAMPLE_STRIDE² , every level).
SAMPLE_STRIDE = 4


def cruise_band_share(area: Area) -> float:
    """Share of the levels a cruise point may be flown at: from the lowest (``[flight] min_altitude_m``,
    [`lowest_cruise_level`][bvlos.workflow.layers.lowest_cruise_level]) to the highest (the ceiling less
    ``ceiling_margin_m``, [`highest_cruise_level`][bvlos.workflow.layers.highest_cruise_level]); the levels outside
    are not free. 1 under the paper preset; 9 of 12 levels under the operational preset at ℓ = 10 m, ceiling 120 m."""
    grid, flight = area.grid, area.flight
    low = lowest_cruise_level(grid, flight.min_altitude_m)
    high = highest_cruise_level(grid, flight.ceiling_margin_m)
    return max(0, high - low + 1) / grid.levels


def _reads_overpass(area: Area) -> bool:
    """Whether reading the area's sources would query Overpass (``bvlos info`` does not)."""
    return area.sources.osm_source == OVERPASS or OVERPASS in area.sources.towers


def _sampled_pairs(area: Area, layers: Layers, towers: Towers) -> int:
    """The physical model's usable pairs: those of the free cubes of every ``SAMPLE_STRIDE``-th ground cell
    (both ways) from the model itself, scaled to all the free cubes. Compiles its kernels when they are not cached."""
    free = layers.free
    sample = np.zeros_like(free)
    sample[:, ::SAMPLE_STRIDE, ::SAMPLE_STRIDE] = free[:, ::SAMPLE_STRIDE, ::SAMPLE_STRIDE]
    sampled = int(np.count_nonzero(sample))
    if sampled == 0:
        return 0
    with _quiet("bvlos.workflow.missions", "bvlos.model"):
        pairs = build_area_pairs(area, replace(layers, free=sample), towers).tower.size
    return int(round(pairs * np.count_nonzero(free) / sampled))


@contextmanager
def _quiet(*names: str) -> Iterator[None]:
    """Hold the INFO lines of these loggers (a sample's pairs are not the plan's)."""
    loggers = [logging.getLogger(n) for n in names]
    levels = [lg.level for lg in loggers]
    for lg in loggers:
        lg.setLevel(max(lg.getEffectiveLevel(), logging.WARNING))
    try:
        yield
    finally:
        for lg, level in zip(loggers, levels, strict=True):
            lg.setLevel(level)


def area_estimate(area: Area | str | Path) -> AreaEstimate:
    """Estimate what [`bvlos.plan_area`][bvlos.workflow.area_plan.plan_area] will take for an area.

    Reads the area's sources and builds its layers as the plan does (a few seconds: the buildings are read), so
    the free cubes are counted, not assumed: the pairs are then exact under the paper preset
    ([`count_pairs`][bvlos.plan.estimate.count_pairs]) and, under the physical model, the usable pairs of a sample
    of the free cubes (one ground cell in ``SAMPLE_STRIDE``², [`SAMPLE_STRIDE`][bvlos.workflow.estimate.SAMPLE_STRIDE])
    scaled to all (compiling the physical model's kernels first when they are not cached). When a source comes from
    Overpass
    (not queried here) only the tower files are read and the free share is the cruise band's
    ([`cruise_band_share`][bvlos.workflow.estimate.cruise_band_share]) times
    [`BUILDING_FREE_SHARE`][bvlos.workflow.estimate.BUILDING_FREE_SHARE].

    Raises
    ------
    InputError
        a bad area file or data source.
    """
    if not isinstance(area, Area):
        area = read_area(area)
    kernels = kernel_cache(area)
    if _reads_overpass(area):
        return _estimate_from_towers(area, kernels)
    t0 = time.perf_counter()
    inputs = read_inputs(area)
    layers = build_layers(area, inputs)
    towers = build_towers(area, inputs)
    physical = area.link.model == "physical" and area.link.physical is not None
    pairs = None
    if physical:
        name = area.link.name
        if name in kernels.missing:
            log.warning(
                "compiling the %s link model's kernels for the pairs' sample: once on this machine, about "
                "%.0f s (the plan then skips it; numba cache: %s)", name, KERNELS[name][0], kernels.folder,
            )  # fmt: skip
        pairs = _sampled_pairs(area, layers, towers)
        kernels = kernel_cache(area)
    how = (f"from the link model on 1 ground cell in {SAMPLE_STRIDE ** 2}" if physical
           else "counted (the visibility squares)")  # fmt: skip
    implicit = estimate_area(area, towers, free=layers.free, pairs=pairs)
    explicit = estimate_area(area, towers, free=layers.free, pairs=pairs, search="explicit")
    return AreaEstimate(
        area=area, towers=len(towers), implicit=implicit, explicit=explicit, available_bytes=available_memory(),
        free_cubes=int(np.count_nonzero(layers.free)), pairs_how=how, kernels=kernels,
        seconds_here=time.perf_counter() - t0,
    )  # fmt: skip


def _estimate_from_towers(area: Area, kernels: KernelCache | None = None) -> AreaEstimate:
    """The estimate from the area file and its tower files alone (no source from Overpass is queried)."""
    towers = None
    readable = _towers_readable_here(area)
    if readable is not None:
        towers = build_towers(readable, Inputs(tower_rows=read_tower_rows(readable, None)))
    share = cruise_band_share(area) * BUILDING_FREE_SHARE
    implicit = estimate_area(area, towers, free_fraction=share)
    explicit = estimate_area(area, towers, free_fraction=share, search="explicit")
    return AreaEstimate(
        area=area, towers=None if towers is None else len(towers), implicit=implicit, explicit=explicit,
        available_bytes=available_memory(), pairs_how="for towers spread evenly", kernels=kernels,
    )  # fmt: skip


def _towers_readable_here(area: Area) -> Area | None:
    """The area with its tower sources readable without the buildings: ``"osm"`` becomes the buildings' OSM file
    (read for its telecom sites only, as an OSM file among the towers is); None when they come from Overpass."""
    osm_file = area.sources.osm_source
    if OSM not in area.sources.towers:
        return area
    if not isinstance(osm_file, Path):
        return None
    towers = tuple(osm_file if s == OSM else s for s in area.sources.towers)
    return replace(area, sources=replace(area.sources, towers=towers))
