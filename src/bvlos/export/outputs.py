"""Write everything an [`AreaPlan`][bvlos.workflow.area_plan.AreaPlan] (or an
[`AreaLayers`][bvlos.workflow.area_plan.AreaLayers]) holds into one output folder.

Both give their layers part (``area_layers``: layers, towers, zones, coverage) and their planning part
(``planning``: the graph and the missions' results, None without planning); the layer outputs are written
from the first, the route outputs (marked * below) when the second exists.

Layout of ``out_dir`` (a layers-only run, ``bvlos layers``, writes the files not marked *):

    routes.geojson *        one 3D LineString per mission (RFC 7946)
    segments.geojson *      one 3D LineString per leg, with its factors (bvlos.export.vectors)
    points.geojson *        starts, goals and handover points
    volumes.geojson *       SORA 2.5 operational volumes per route: flight geography, contingency volume, ground-risk
                            buffer (bvlos.plan.opvolume)
    towers.geojson          the towers serving the box
    zones.geojson           the no-fly zones as used (rules applied, buffered)
    obstacles.geojson       obstacle footprints with heights (when at most 20,000)
    layers/*.tif            obstacles, nofly, nofly_levels, population, risk, free, coverage, coverage_towers,
                            rsrp (physical and 3GPP link models), sinr (3GPP), risk_rate (with [risk]), terrain
                            (with [terrain]: highest and lowest ground, m AMSL); tiled (a large box, tile_cells):
                            layers/<layer>.vrt over layers/<layer>/<tile>.tif COGs (bvlos.export.tiles)
    plans/<mission>.plan *  QGroundControl plans of the ok routes, <mission>.waypoints (MAVLink WPL 110), routes.kml
    overview.png            the map of the area (and its routes)
    profiles/<mission>.png * altitude, link, ground risk and serving tower along each flown route
    summary.csv *           one row per mission
    *.qml, project.qgs      QGIS styles next to each layer, and a project that opens them all
    manifest.json           version, area file, inputs, settings, grid, sizes, outputs' hashes, run timings
    pareto_<mission>.geojson  the Pareto front (``bvlos pareto`` only), in the project too
    pareto_plans/           ``bvlos pareto --export K``: <mission>-<K>.plan / .waypoints of front route K
    .bvlos-output           the marker of a bvlos run: its kind and files (a folder without it, with a run of
                            another kind, or with files the run did not write is never replaced)

The run is built beside ``out_dir`` and swapped in whole ([`bvlos.export.outdir`][bvlos.export.outdir]). The GeoTIFFs
are written in a second thread while the vectors, plans and maps are made (GDAL compresses them without holding
Python's lock), so their time hides behind the maps'.
"""

from __future__ import annotations

import json
import logging
import time
from collections.abc import Callable, Iterator
from concurrent.futures import ThreadPoolExecutor
from contextlib import contextmanager
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from bvlos.config.area import Area
from bvlos.errors import InputError
from bvlos.export.attribution import SourceCredit, attribution_record, attribution_text, source_credits
from bvlos.export.colour_ranges import BUDGET_TAG, DEFAULT_SINR_THRESHOLD_DB, SINR_THRESHOLD_TAG
from bvlos.export.geojson import routes_geojson, towers_geojson, write_geojson
from bvlos.export.geotiff import level_descriptions, level_tags, write_layer
from bvlos.export.groundcontrol import fence_zones, write_ground_control
from bvlos.export.intents import conflicts_csv, write_intents
from bvlos.export.manifest import build_manifest, output_records
from bvlos.export.outdir import (
    MARKER,
    RunKind,
    check_output_folder,
    default_out,
    fault_point,
    staged_output,
    terminate_as_interrupt,
    unique_stems,
)
from bvlos.export.qgis import write_qgis
from bvlos.export.styles import default_level
from bvlos.export.summary import summary_rows, write_summary_csv
from bvlos.export.tiles import DEFAULT_TILE_CELLS, TILED_MIN_CELLS, LayerMeta, TiledLayerWriter, window_in
from bvlos.export.timeline import mission_times, mission_windows
from bvlos.export.vectors import (
    RouteLegs,
    obstacles_geojson,
    points_geojson,
    route_legs,
    segments_geojson,
    volumes_geojson,
    zones_geojson,
)
from bvlos.grid import Grid
from bvlos.ingest.nofly import blocking_zones
from bvlos.ingest.terrain import Terrain
from bvlos.ingest.timedzones import timed_mask
from bvlos.ingest.towers import Towers
from bvlos.plan.results import MissionResult
from bvlos.threads import short_switch_interval
from bvlos.tiling import Tiling
from bvlos.workflow.area_plan import AreaLayers, AreaPlan, Planning
from bvlos.workflow.missions import sinr_thresholds
from bvlos.workflow.tiled import TiledLayers

log = logging.getLogger(__name__)

#: What output folders of bvlos before the run marker held: such a folder may be replaced.
LEGACY_NAMES = frozenset({"layers", "plans", "routes.geojson", "towers.geojson"})
MANIFEST = "manifest.json"

#: The rasters of ``layers/``: stem -> (units, what band values mean, overview resampling, per level).
RASTERS: dict[str, tuple[str, str, str, bool]] = {
    "obstacles": ("m", "tallest obstacle top per ground cell, metres above ground (0: none)", "nearest", False),
    "nofly": ("1", "1: a no-fly zone blocks the cell at some level; 0: at none", "nearest", False),
    "nofly_levels": ("1", "1: a no-fly zone blocks the cube; 0: it does not", "nearest", True),
    "population": ("residents", "residents per ground cell", "average", False),
    "risk": ("1", "ground risk R: probability of a fatality per crossing of the cube", "average", True),
    "free": ("1", "1: the cube is free (no obstacle, no zone, not below the minimum altitude); 0: blocked", "nearest",
             True),
    "coverage": ("1", "best link reliability L over the towers of the cube (0: no usable tower)", "average", True),
    "coverage_towers": ("towers", "number of towers the cube can use", "nearest", True),
    "sinr": ("dB", "median SINR of the cube's best tower (highest L), dB (nodata: no usable tower)", "average", True),
    "rsrp": ("dBm", "received power (RSRP) of the cube's best tower (highest L), dBm (nodata: no usable tower)",
             "average", True),
    "risk_rate": ("fatalities per flight hour", "expected fatalities per flight hour over the cube ([risk])",
                  "average", True),
    "terrain": ("m", "band 1 the highest, band 2 the lowest terrain under the ground cell, metres AMSL (EGM96)",
                "average", False),
}  # fmt: skip
#: The nodata value of the rasters that have one (a cube without a usable tower has no SINR and no RSRP).
NODATA: dict[str, float] = {"sinr": float("nan"), "rsrp": float("nan")}
#: The bands of ``layers/terrain.tif`` (with ``[terrain]``): their descriptions, the highest ground first.
TERRAIN_BANDS = (
    "highest ground: the highest terrain under the cell, metres AMSL (EGM96); the levels stand on it",
    "lowest ground: the lowest terrain under the cell, metres AMSL (EGM96)",
)


def prepare_out(out: str | Path | None, area_name: str, kind: str, mission: str | None = None) -> tuple[Path, RunKind]:
    """A command's output folder (``out``, or its [`default_out`][bvlos.export.outdir.default_out] when None) and the
    [`RunKind`][bvlos.export.outdir.RunKind] to pass to [`write_outputs`][bvlos.export.outputs.write_outputs], checked
    before any work: InputError when the folder would be refused after it (another kind of run in it, files that
    are not its run's...)."""
    default = default_out(area_name, kind, mission)
    folder = Path(out) if out is not None else default
    run = RunKind(kind, mission, suggestion=str(default))
    check_output_folder(folder, run=run, legacy_names=LEGACY_NAMES)
    return folder, run


def layer_arrays(part: AreaLayers) -> dict[str, NDArray[Any]]:
    """The rasters of ``layers/`` of an area's layers part, stem -> (m, n) or (bands, m, n) array as written."""
    layers = part.layers
    arrays: dict[str, NDArray[Any]] = {
        "obstacles": layers.obstacles.astype(np.float32),
        "nofly": np.asarray(layers.nofly.any(axis=0), dtype=np.uint8),
        "nofly_levels": layers.nofly.astype(np.uint8),
        "population": layers.population.astype(np.float32),
        "risk": layers.risk.astype(np.float32),
        "free": layers.free.astype(np.uint8),
        "coverage": part.coverage.link,
        "coverage_towers": part.coverage.towers,
    }
    pairs = part.cube_towers
    if pairs.sinr_db is not None:  # the 3GPP model: the median SINR of each cube's best pair, NaN without one
        arrays["sinr"] = pairs.best_pair_values(pairs.sinr_db)
    if pairs.power_dbm is not None:  # the physical and 3GPP models: that pair's received power
        arrays["rsrp"] = pairs.best_pair_values(pairs.power_dbm)
    if layers.risk_rate is not None:  # [risk]: expected fatalities per flight hour over each cube
        arrays["risk_rate"] = layers.risk_rate.astype(np.float32)
    if layers.terrain is not None:  # [terrain]: band 1 highest, band 2 lowest ground
        arrays["terrain"] = np.stack([layers.terrain.high, layers.terrain.low]).astype(np.float32)
    return arrays


def layer_meta(stem: str, area: Area, towers: Towers, terrain: Terrain | None = None) -> LayerMeta:
    """How the raster ``stem`` of ``layers/`` is described (band descriptions, unit, tags, overview resampling,
    nodata) for an area with these towers and ground: the same for the box's file and each of its tiles."""
    grid = area.grid
    units, meaning, resampling, per_level = RASTERS[stem]
    tags = {"layer": stem, "units": units, "values": meaning, "cell_size_m": f"{grid.cell_size:g}",
            "levels": str(grid.levels if per_level else 1)}  # fmt: skip
    band_tags: list[dict[str, str]] | None = None
    if per_level:
        descriptions, band_tags = level_descriptions(grid), level_tags(grid)
        if stem == "risk_rate":  # as bvlos.workflow.risk has always described its bands
            descriptions = [f"{d}, {units}" for d in descriptions]
            budget = area.risk.max_fatality_rate_per_hour if area.risk is not None else None
            tags[BUDGET_TAG] = "none" if budget is None else repr(float(budget))  # the style marks it
        if stem in ("sinr", "rsrp"):
            descriptions = [f"{d}, {units}" for d in descriptions]
        if stem == "sinr":  # the style's centre
            tags[SINR_THRESHOLD_TAG] = repr(_sinr_threshold(area, towers))
    elif stem == "terrain":
        descriptions, band_tags = list(TERRAIN_BANDS), [{"ground": "highest"}, {"ground": "lowest"}]
        sources = ", ".join(Path(p).name for p in terrain.sources) if terrain is not None else ""
        tags.update(vertical_datum="EGM96", sources=sources)
    else:
        descriptions = [f"{stem}: {meaning}"]
    return LayerMeta(descriptions=descriptions, units=units, tags=tags, band_tags=band_tags, resampling=resampling,
                     nodata=NODATA.get(stem))  # fmt: skip


def output_tiling(grid: Grid, tile_cells: int | Tiling | None) -> Tiling | None:
    """The tiles the layers of ``grid`` are written in: ``tile_cells`` cells a side when given (0: none, one GeoTIFF
    per layer); None: [`DEFAULT_TILE_CELLS`][bvlos.export.tiles.DEFAULT_TILE_CELLS] for a box of more than
    [`TILED_MIN_CELLS`][bvlos.export.tiles.TILED_MIN_CELLS] ground cells, else none; a
    [`Tiling`][bvlos.tiling.Tiling] as it is: the tiles of a larger grid (a region) of which ``grid`` is a window
    ([`window_in`][bvlos.export.tiles.window_in]; ValueError otherwise)."""
    if isinstance(tile_cells, Tiling):
        window_in(tile_cells.grid, grid)  # checks it
        return tile_cells
    if tile_cells is None:
        return Tiling(grid, DEFAULT_TILE_CELLS) if grid.width * grid.height > TILED_MIN_CELLS else None
    if int(tile_cells) != tile_cells or tile_cells < 0:
        raise InputError(f"tile_cells = {tile_cells!r}: a tile is a whole number of cells (0: no tiles)")
    return Tiling(grid, int(tile_cells)) if tile_cells else None


def write_layers(folder: Path, plan: AreaPlan | AreaLayers, tiling: Tiling | None = None) -> list[Path]:
    """Every layer of the plan as a GeoTIFF in ``folder`` (one band per level for the 3D ones), each band with
    a description and a unit, and the tags of [`bvlos.export.geotiff.write_layer`][bvlos.export.geotiff.write_layer];
    with a ``tiling``, one COG per tile and layer and a VRT per layer
    ([`bvlos.export.tiles`][bvlos.export.tiles]); the files written."""
    return _write_layers(folder, plan, tiling)[0]


def _write_layers(
    folder: Path, plan: AreaPlan | AreaLayers, tiling: Tiling | None
) -> tuple[list[Path], dict[str, Any] | None]:
    """[`write_layers`][bvlos.export.outputs.write_layers], and the tiles written (None untiled)."""
    part = plan.area_layers
    grid = part.grid
    folder.mkdir(parents=True, exist_ok=True)
    arrays = layer_arrays(part)
    metas = {stem: layer_meta(stem, part.area, part.towers, part.layers.terrain) for stem in arrays}
    written = []
    if tiling is not None:
        writer = TiledLayerWriter(folder, tiling)
        win = window_in(tiling.grid, grid)
        for stem, values in arrays.items():
            written += writer.add_window(stem, values, win, metas[stem])
        return written + writer.finish(), writer.record()
    for stem, values in arrays.items():
        meta = metas[stem]
        path = folder / f"{stem}.tif"
        write_layer(
            path, values, grid, descriptions=meta.descriptions, units=meta.units, tags=meta.tags,
            band_tags=meta.band_tags, resampling=meta.resampling, nodata=meta.nodata,
        )  # fmt: skip
        written.append(path)
    return written, None


def sinr_threshold(part: AreaLayers) -> float:
    """The SINR threshold ``layers/sinr.tif``'s style is centred on, dB: the ``[radio.<RADIO>] sinr_threshold_db`` of
    the towers' radio type ([`sinr_thresholds`][bvlos.workflow.missions.sinr_thresholds]); where the towers' radio
    types have different thresholds, the one most towers have (a tie: the lowest)."""
    return _sinr_threshold(part.area, part.towers)


def _sinr_threshold(area: Area, towers: Towers) -> float:
    values, counts = np.unique(sinr_thresholds(area, towers), return_counts=True)
    if not values.size:
        return DEFAULT_SINR_THRESHOLD_DB
    return float(values[int(np.argmax(counts))])


@contextmanager
def _step(timings: dict[str, float], name: str, progress: Callable[[str, int, int], None] | None,
          done: list[int], total: int) -> Iterator[None]:  # fmt: skip
    t0 = time.perf_counter()
    yield
    timings[f"write.{name}"] = time.perf_counter() - t0
    done[0] += 1
    if progress is not None:
        progress("write", done[0], total)


def _timed_result(function: Callable[..., Any], *args: Any) -> tuple[float, Any]:
    """Call ``function(*args)``; its wall time, seconds, and what it returned."""
    t0 = time.perf_counter()
    value = function(*args)
    return time.perf_counter() - t0, value


def _sizes(part: AreaLayers, planning: Planning | None) -> dict[str, int]:
    layers = part.layers
    sizes = {
        "towers": len(part.towers),
        "free_cubes": int(layers.free.sum()),
        "covered_cubes": int((part.coverage.towers > 0).sum()),
    }
    sizes.update(
        pairs=part.cube_towers.n_pairs, max_towers_per_cube=int(np.diff(part.cube_towers.indptr).max(initial=0))
    )
    if planning is not None:  # the implicit graph: its vertices; edges are generated, never stored
        sizes.update(graph_vertices=planning.search.n_vertices, graph_cells=planning.search.n_cells)
    return sizes


def _note(area: Area, credits: list[SourceCredit]) -> str:
    """The small print under the map: the sources' file names, then the credit of every source used
    ([`bvlos.export.attribution`][bvlos.export.attribution])."""
    src = area.sources
    names = [str(getattr(s, "name", s)) for s in (src.buildings, *src.towers, *src.no_fly, src.population) if s]
    text = "sources: " + ", ".join(dict.fromkeys(names))
    credit = attribution_text(credits, sep="; ")
    return f"{text}. Data: {credit}" if credit else text


@dataclass(frozen=True)
class Ground:
    """The box's 2D layers the overview map draws: obstacle tops (m), no-fly cells (any level), residents per cell,
    each (m, n), and the terrain (None over flat ground)."""

    obstacles: NDArray[np.float64]
    nofly: NDArray[np.bool_]
    population: NDArray[np.float32]
    terrain: Terrain | None = None

    @classmethod
    def of(cls, part: AreaLayers) -> Ground:
        layers = part.layers
        return cls(layers.obstacles, np.asarray(layers.nofly.any(axis=0)), layers.population, layers.terrain)


def write_maps(tmp: Path, part: AreaLayers | TiledLayers, results: list[MissionResult], legs: list[RouteLegs],
               zones: Any, credits: list[SourceCredit] | None = None, timed_zones: Any = (),
               ground: Ground | None = None) -> None:  # fmt: skip
    """``overview.png`` and ``profiles/<mission>.png`` of every flown route of ``legs`` (none without planning),
    each with the credits of the sources used (``credits``, default
    [`source_credits`][bvlos.export.attribution.source_credits] of the area); the overview of ``ground`` (default
    the layers part's)."""
    from bvlos.export.maps import close, overview_figure, profile_figure, save_png

    grid, area = part.grid, part.area
    if ground is None:
        assert isinstance(part, AreaLayers), "the ground of tiled layers is assembled as they are written"
        ground = Ground.of(part)
    terrain = ground.terrain
    credits = source_credits(area, warn=False) if credits is None else credits
    fig = overview_figure(
        grid, obstacles=ground.obstacles, nofly=ground.nofly, population=ground.population,
        towers=part.towers, zones=zones, timed_zones=timed_zones, legs=legs, missions=results,
        title=f"{area.name}: {grid.width}×{grid.height} cells of {grid.cell_size:g} m, {grid.levels} levels, "
        f"{len(part.towers)} towers",
        note=_note(area, credits), terrain=terrain, risk=area.risk,
    )  # fmt: skip
    credit = attribution_text(credits)
    save_png(fig, tmp / "overview.png", credit)
    close(fig)
    if not legs:
        return
    assert isinstance(part, AreaLayers)
    layers = part.layers
    stems = unique_stems(r.mission.name for r in results)
    ids = part.towers.table["tower_id"].to_numpy()
    drone = area.drone
    thresholds = sinr_thresholds(area, part.towers) if any(rl.profile.sinr_db is not None for rl in legs) else None
    for rl in legs:
        line = rl.result.flown
        assert line is not None
        time_s = line.flight_time_s(drone.cruise_speed_mps, drone.climb_speed_mps, drone.descent_speed_mps)
        fig = profile_figure(rl, grid, layers.obstacles, ids, min_altitude_m=area.flight.min_altitude_m,
                             flight_time_s=time_s, terrain=terrain, attribution=credit, rate=layers.risk_rate,
                             risk=area.risk, sinr_threshold_db=thresholds)  # fmt: skip
        save_png(fig, tmp / "profiles" / f"{stems[rl.result.mission.name]}.png", credit)
        close(fig)


def write_outputs(
    plan: AreaPlan | AreaLayers | TiledLayers,
    out_dir: str | Path,
    *,
    progress: Callable[[str, int, int], None] | None = None,
    run: RunKind | None = None,
    extra: Callable[[Path], object] | None = None,
    tile_cells: int | Tiling | None = None,
) -> list[Path]:
    """Write every output of ``plan`` into ``out_dir``; returns the files written.

    An [`AreaLayers`][bvlos.workflow.area_plan.AreaLayers] (no planning) gets the layers, towers, zones,
    obstacles, the overview map, the QGIS styles and project, and the manifest; so does a
    [`TiledLayers`][bvlos.workflow.tiled.TiledLayers] (``bvlos layers --tile-cells``), whose tiles are built here one
    at a time, each written ([`bvlos.export.tiles`][bvlos.export.tiles]) and dropped before the next.

    The whole run is built in a sibling folder and swapped in under a lock
    ([`bvlos.export.outdir.staged_output`][bvlos.export.outdir.staged_output]): ``out_dir`` always holds one complete
    run, the previous one or this one, and nothing of a previous run survives (no stale plans). SIGTERM
    interrupts like Ctrl-C, and the staging folder is removed.

    Parameters
    ----------
    plan
        what [`bvlos.plan_area`][bvlos.workflow.area_plan.plan_area],
        [`bvlos.build_area_layers`][bvlos.workflow.area_plan.build_area_layers] or
        [`build_layers_tiled`][bvlos.workflow.tiled.build_layers_tiled] returned.
    out_dir
        the output folder.
    progress
        called as ``progress("write", done, total)`` after each group of files, or None.
    run
        what the run is ([`RunKind`][bvlos.export.outdir.RunKind]); default a ``route`` run for an
        [`AreaPlan`][bvlos.workflow.area_plan.AreaPlan], a ``layers`` run for the others. A folder that holds a run
        of another kind is refused.
    extra
        called with the staging folder after the other files and before the QGIS project and the manifest (which
        list what it wrote), to write more files into the run (``bvlos pareto``'s front), or None.
    tile_cells
        write the rasters as one Cloud-Optimised GeoTIFF per tile of this many cells a side and a VRT per layer
        ([`output_tiling`][bvlos.export.outputs.output_tiling]: None tiles a box of more than
        [`TILED_MIN_CELLS`][bvlos.export.tiles.TILED_MIN_CELLS] ground cells, 0 never); or a
        [`Tiling`][bvlos.tiling.Tiling] of a region whose window the plan's grid is (a corridor plan): the tiles of
        the region it meets, named as the region's, and VRTs over the region. The QGIS project and the manifest name
        the VRTs, and the manifest's ``tiles`` the tiles written. A [`TiledLayers`][bvlos.workflow.tiled.TiledLayers]
        is written in its own tiles.

    Raises
    ------
    InputError
        ``out_dir`` is a file, lies under a file, cannot be written, another run holds it, or it holds a run of
        another kind or files its run did not write.
    """
    out = Path(out_dir)
    if isinstance(plan, TiledLayers):
        return _write_tiled_outputs(plan, out, progress=progress, run=run, extra=extra)
    part, planning = plan.area_layers, plan.planning
    if run is None:
        run = RunKind("route" if planning is not None else "layers")
    grid, area = part.grid, part.area
    tiling = output_tiling(grid, tile_cells)
    results = list(planning.results) if planning is not None else []
    timings: dict[str, float] = dict(plan.timings)
    total, done = (7 if planning is not None else 5), [0]
    if progress is not None:
        progress("write", 0, total)
    flight = area.flight
    credits = source_credits(area)  # a DataWarning for each source nothing credits
    with (
        terminate_as_interrupt(),
        staged_output(out, legacy_names=LEGACY_NAMES, run=run) as tmp,
        short_switch_interval(),  # the layer thread's many short GIL steps do not wait 5 ms each (bvlos.threads)
        ThreadPoolExecutor(max_workers=1, thread_name_prefix="bvlos-layers") as layer_thread,
    ):  # the executor is left (its thread joined) before the staging folder is swapped in or removed
        layers_written = layer_thread.submit(_timed_result, _write_layers, tmp / "layers", part, tiling)
        fault_point("writing")
        legs: list[RouteLegs] = []
        with _step(timings, "vectors", progress, done, total):
            if planning is not None:
                legs = _write_route_vectors(tmp, part, planning, results)
            _write_area_vectors(
                tmp, area, part.towers, part.inputs.zones, part.layers.obstacle_table, results, part.inputs.terrain
            )
        if planning is not None:
            with _step(timings, "plans", progress, done, total):
                permanent = part.inputs.zones  # a timed zone is not fenced: a fence holds for the whole flight
                if permanent is not None and len(permanent):
                    permanent = permanent[~timed_mask(permanent)]
                zones = fence_zones(permanent, grid, zone_buffer_m=flight.zone_buffer_m, margin_m=flight.fence_margin_m)
                braking = area.aircraft.braking_distance_m if flight.operational else 0.0
                write_ground_control(tmp / "plans", results, grid, area.drone, flight, zones, braking)
        with _step(timings, "maps", progress, done, total):
            shapes = _zone_shapes(part.inputs.zones, grid, flight.zone_buffer_m)
            write_maps(tmp, part, results, legs, shapes[False], credits, timed_zones=shapes[True])
        if planning is not None:
            with _step(timings, "summary", progress, done, total):
                write_summary_csv(tmp / "summary.csv", summary_rows(results, grid, area.drone))
        with _step(timings, "layers", progress, done, total):
            layers_time, (_, tiles) = layers_written.result()  # raises what writing them raised
        timings["write.layers"] = layers_time  # their own time in the second thread, not this wait
        if extra is not None:  # before the project, which lists what it wrote (the Pareto front)
            extra(tmp)
        times = None if planning is None else mission_times(results, flight.zone_time_buffer_s)
        _write_project_and_manifest(
            tmp, area, part.layers.max_level, credits, sizes=_sizes(part, planning), timings=timings,
            stages=part.cache_hits, times=times, tiles=tiles, steps=(progress, done, total),
        )  # fmt: skip
    return sorted(p for p in out.resolve().rglob("*") if p.is_file() and p.name != MARKER)


def _write_route_vectors(
    tmp: Path, part: AreaLayers, planning: Planning, results: list[MissionResult]
) -> list[RouteLegs]:
    """routes, segments, points and volumes (and the intents and conflicts); the routes' legs."""
    grid, area = part.grid, part.area
    ids = part.towers.table["tower_id"].to_numpy()
    legs = route_legs(results, part.cube_towers, 1.0 - part.layers.risk, grid.cell_size)
    write_geojson(
        tmp / "routes.geojson",
        routes_geojson(results, grid, part.towers, area.drone, time_buffer_s=area.flight.zone_time_buffer_s),
    )
    write_geojson(tmp / "segments.geojson", segments_geojson(legs, grid, ids))
    write_geojson(tmp / "points.geojson", points_geojson(results, legs, grid, ids, part.layers.terrain))
    write_geojson(tmp / "volumes.geojson", volumes_geojson(results, area))
    if planning.intents:
        write_intents(tmp, zip(results, planning.intents, strict=True))
    if planning.conflicts:
        (tmp / "conflicts.csv").write_text(conflicts_csv(planning.conflicts), encoding="utf-8")
    return legs


def _write_area_vectors(tmp: Path, area: Area, towers: Towers, zones: Any, obstacle_table: Any,
                        results: list[MissionResult], terrain: Terrain | None = None) -> None:  # fmt: skip
    """towers, zones and (when at most 20,000) obstacles."""
    grid, flight = area.grid, area.flight
    write_geojson(tmp / "towers.geojson", towers_geojson(towers, grid))
    write_geojson(
        tmp / "zones.geojson",
        zones_geojson(zones, grid, buffer_m=flight.zone_buffer_m, terrain=terrain,
                      windows=mission_windows(results, area)),
    )  # fmt: skip
    obstacles = obstacles_geojson(obstacle_table)
    if obstacles is not None:
        write_geojson(tmp / "obstacles.geojson", obstacles)
    else:
        log.info("obstacles.geojson not written: more than 20,000 obstacles (see layers/obstacles.tif)")


def _zone_shapes(used: Any, grid: Grid, buffer_m: float) -> dict[bool, list[Any]]:
    """The permanent zones' (False) and the timed ones' (True) blocking shapes, for the maps."""
    shapes: dict[bool, list[Any]] = {False: [], True: []}
    if used is not None and len(used):
        timed = timed_mask(used)
        for kind in (False, True):
            if (timed == kind).any():
                rows = used[timed == kind]
                shapes[kind] = list(blocking_zones(rows, grid, buffer_m=buffer_m).geometry)
    return shapes


def _write_project_and_manifest(
    tmp: Path,
    area: Area,
    max_level: int | None,
    credits: list[SourceCredit],
    *,
    sizes: dict[str, int],
    timings: dict[str, float],
    stages: dict[str, bool],
    times: Any,
    tiles: dict[str, Any] | None,
    steps: tuple[Callable[[str, int, int], None] | None, list[int], int],
) -> None:
    """The QGIS styles and project, then the manifest (which lists every file before it)."""
    grid = area.grid
    progress, done, total = steps
    with _step(timings, "qgis", progress, done, total):
        # the level shown: nearest 60 m, but a cruise level (not above the ceiling less its margin)
        shown = default_level(grid.levels, grid.cell_size)
        write_qgis(
            tmp, grid, mission_names=[m.name for m in area.missions], title=area.name,
            default_level=shown if max_level is None else max(1, min(shown, max_level)), credits=credits,
        )  # fmt: skip
    with _step(timings, "manifest", progress, done, total):
        outputs = output_records(tmp, exclude={MANIFEST, MARKER})
        manifest = build_manifest(
            area, sizes=sizes, outputs=outputs, timings=timings, stages=stages,
            attribution=attribution_record(credits), times=times, tiles=tiles,
        )  # fmt: skip
        text = json.dumps(manifest, indent=1, ensure_ascii=False, allow_nan=False)
        (tmp / MANIFEST).write_text(text + "\n", encoding="utf-8")


def _write_tiled_outputs(
    tiled: TiledLayers,
    out: Path,
    *,
    progress: Callable[[str, int, int], None] | None,
    run: RunKind | None,
    extra: Callable[[Path], object] | None,
) -> list[Path]:
    """[`write_outputs`][bvlos.export.outputs.write_outputs] of tiled layers: the tiles built and written one by one
    (the box's 2D ground and the sizes gathered as they pass), then the vectors, the map, the project and the
    manifest."""
    area, grid = tiled.area, tiled.grid
    run = RunKind("layers") if run is None else run
    timings: dict[str, float] = {}
    total, done = 5, [0]
    if progress is not None:
        progress("write", 0, total)
    credits = source_credits(area)
    with terminate_as_interrupt(), staged_output(out, legacy_names=LEGACY_NAMES, run=run) as tmp:
        fault_point("writing")
        with _step(timings, "layers", progress, done, total):
            ground, sizes, tiles, max_level = _stream_tiles(tmp / "layers", tiled, progress)
        # the tiles' layers and pairs were built in that step: their time is theirs, the rest the writing's
        built = tiled.timings.get("layers", 0.0) + tiled.timings.get("pairs", 0.0)
        timings["write.layers"] = max(timings["write.layers"] - built, 0.0)
        timings = {**tiled.timings, **timings}
        with _step(timings, "vectors", progress, done, total):
            table = tiled.obstacle_table()
            _write_area_vectors(tmp, area, tiled.towers, tiled.inputs.zones, table, [])
        with _step(timings, "maps", progress, done, total):
            shapes = _zone_shapes(tiled.inputs.zones, grid, area.flight.zone_buffer_m)
            write_maps(tmp, tiled, [], [], shapes[False], credits, timed_zones=shapes[True], ground=ground)
        if extra is not None:
            extra(tmp)
        _write_project_and_manifest(
            tmp, area, max_level, credits, sizes=sizes, timings=timings, stages=tiled.cache_hits, times=None,
            tiles=tiles, steps=(progress, done, total),
        )  # fmt: skip
    return sorted(p for p in out.resolve().rglob("*") if p.is_file() and p.name != MARKER)


def _stream_tiles(
    folder: Path, tiled: TiledLayers, progress: Callable[[str, int, int], None] | None
) -> tuple[Ground, dict[str, int], dict[str, Any], int | None]:
    """Build, write and drop each tile of ``tiled``; the box's ground (2D), the sizes, the tiles written and the
    highest cruise level."""
    grid, area = tiled.grid, tiled.area
    writer = TiledLayerWriter(folder, tiled.tiling)
    obstacles = np.zeros(grid.shape, np.float64)
    nofly = np.zeros(grid.shape, np.bool_)
    population = np.zeros(grid.shape, np.float32)
    sizes = {"towers": len(tiled.towers), "free_cubes": 0, "covered_cubes": 0, "pairs": 0, "max_towers_per_cube": 0}
    metas: dict[str, LayerMeta] = {}
    max_level: int | None = None
    for tile in tiled.tiles(progress):
        part = tile.part
        for stem, values in layer_arrays(part).items():
            meta = metas.setdefault(stem, layer_meta(stem, area, tiled.towers))
            writer.add(stem, tile.i, tile.j, tile.crop(values), meta)
        rows, cols = tile.cells.slices
        layers = part.layers
        obstacles[rows, cols] = tile.crop(layers.obstacles)
        nofly[rows, cols] = tile.crop(np.asarray(layers.nofly.any(axis=0)))
        population[rows, cols] = tile.crop(layers.population)
        per_cube = tile.crop(np.diff(part.cube_towers.indptr).reshape(part.grid.shape3d))
        sizes["free_cubes"] += int(tile.crop(layers.free).sum())
        sizes["covered_cubes"] += int(np.count_nonzero(tile.crop(part.coverage.towers)))
        sizes["pairs"] += int(per_cube.sum())
        sizes["max_towers_per_cube"] = max(sizes["max_towers_per_cube"], int(per_cube.max(initial=0)))
        max_level = layers.max_level
        del tile, part, layers, per_cube  # the next tile is built with this one's memory given back
    writer.finish()
    return Ground(obstacles, nofly, population), sizes, writer.record(), max_level
