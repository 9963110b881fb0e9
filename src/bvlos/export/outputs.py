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
                            (with [terrain]: highest and lowest ground, m AMSL)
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
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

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
from bvlos.ingest.nofly import blocking_zones
from bvlos.ingest.timedzones import timed_mask
from bvlos.plan.results import MissionResult
from bvlos.workflow.area_plan import AreaLayers, AreaPlan, Planning
from bvlos.workflow.missions import sinr_thresholds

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


def write_layers(folder: Path, plan: AreaPlan | AreaLayers) -> list[Path]:
    """Every layer of the plan as a GeoTIFF in ``folder`` (one band per level for the 3D ones), each band with
    a description and a unit, and the tags of [`bvlos.export.geotiff.write_layer`][bvlos.export.geotiff.write_layer];
    the files written."""
    part = plan.area_layers
    grid, layers = part.grid, part.layers
    folder.mkdir(parents=True, exist_ok=True)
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
    sources = ", ".join(Path(p).name for p in layers.terrain.sources) if layers.terrain is not None else ""
    written = []
    for stem, values in arrays.items():
        units, meaning, resampling, per_level = RASTERS[stem]
        tags = {"layer": stem, "units": units, "values": meaning, "cell_size_m": f"{grid.cell_size:g}",
                "levels": str(grid.levels if per_level else 1)}  # fmt: skip
        if per_level:
            descriptions, band_tags = level_descriptions(grid), level_tags(grid)
            if stem == "risk_rate":  # as bvlos.workflow.risk has always described its bands
                descriptions = [f"{d}, {units}" for d in descriptions]
                budget = part.area.risk.max_fatality_rate_per_hour if part.area.risk is not None else None
                tags[BUDGET_TAG] = "none" if budget is None else repr(float(budget))  # the style marks it
            if stem in ("sinr", "rsrp"):
                descriptions = [f"{d}, {units}" for d in descriptions]
            if stem == "sinr":  # the style's centre
                tags[SINR_THRESHOLD_TAG] = repr(sinr_threshold(part))
        elif stem == "terrain":
            descriptions, band_tags = list(TERRAIN_BANDS), [{"ground": "highest"}, {"ground": "lowest"}]
            tags.update(vertical_datum="EGM96", sources=sources)
        else:
            descriptions, band_tags = [f"{stem}: {meaning}"], None
        path = folder / f"{stem}.tif"
        write_layer(
            path, values, grid, descriptions=descriptions, units=units, tags=tags, band_tags=band_tags,
            resampling=resampling, nodata=NODATA.get(stem),
        )  # fmt: skip
        written.append(path)
    return written


def sinr_threshold(part: AreaLayers) -> float:
    """The SINR threshold ``layers/sinr.tif``'s style is centred on, dB: the ``[radio.<RADIO>] sinr_threshold_db`` of
    the towers' radio type ([`sinr_thresholds`][bvlos.workflow.missions.sinr_thresholds]); where the towers' radio
    types have different thresholds, the one most towers have (a tie: the lowest)."""
    values, counts = np.unique(sinr_thresholds(part.area, part.towers), return_counts=True)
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


def _timed(function: Callable[..., Any], *args: Any) -> float:
    """Call ``function(*args)``; its wall time, seconds."""
    t0 = time.perf_counter()
    function(*args)
    return time.perf_counter() - t0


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


def _note(part: AreaLayers, credits: list[SourceCredit]) -> str:
    """The small print under the map: the sources' file names, then the credit of every source used
    ([`bvlos.export.attribution`][bvlos.export.attribution])."""
    src = part.area.sources
    names = [str(getattr(s, "name", s)) for s in (src.buildings, *src.towers, *src.no_fly, src.population) if s]
    text = "sources: " + ", ".join(dict.fromkeys(names))
    credit = attribution_text(credits, sep="; ")
    return f"{text}. Data: {credit}" if credit else text


def write_maps(tmp: Path, part: AreaLayers, results: list[MissionResult], legs: list[RouteLegs], zones: Any,
               credits: list[SourceCredit] | None = None, timed_zones: Any = ()) -> None:  # fmt: skip
    """``overview.png`` and ``profiles/<mission>.png`` of every flown route of ``legs`` (none without planning),
    each with the credits of the sources used (``credits``, default
    [`source_credits`][bvlos.export.attribution.source_credits] of the area)."""
    from bvlos.export.maps import close, overview_figure, profile_figure, save_png

    layers, grid, area = part.layers, part.grid, part.area
    terrain = layers.terrain
    credits = source_credits(area, warn=False) if credits is None else credits
    fig = overview_figure(
        grid, obstacles=layers.obstacles, nofly=np.asarray(layers.nofly.any(axis=0)), population=layers.population,
        towers=part.towers, zones=zones, timed_zones=timed_zones, legs=legs, missions=results,
        title=f"{area.name}: {grid.width}×{grid.height} cells of {grid.cell_size:g} m, {grid.levels} levels, "
        f"{len(part.towers)} towers",
        note=_note(part, credits), terrain=terrain, risk=area.risk,
    )  # fmt: skip
    credit = attribution_text(credits)
    save_png(fig, tmp / "overview.png", credit)
    close(fig)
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
    plan: AreaPlan | AreaLayers,
    out_dir: str | Path,
    *,
    progress: Callable[[str, int, int], None] | None = None,
    run: RunKind | None = None,
    extra: Callable[[Path], object] | None = None,
) -> list[Path]:
    """Write every output of ``plan`` into ``out_dir``; returns the files written.

    An [`AreaLayers`][bvlos.workflow.area_plan.AreaLayers] (no planning) gets the layers, towers, zones,
    obstacles, the overview map, the QGIS styles and project, and the manifest.

    The whole run is built in a sibling folder and swapped in under a lock
    ([`bvlos.export.outdir.staged_output`][bvlos.export.outdir.staged_output]): ``out_dir`` always holds one complete
    run, the previous one or this one, and nothing of a previous run survives (no stale plans). SIGTERM
    interrupts like Ctrl-C, and the staging folder is removed.

    Parameters
    ----------
    plan
        what [`bvlos.plan_area`][bvlos.workflow.area_plan.plan_area] or
        [`bvlos.build_area_layers`][bvlos.workflow.area_plan.build_area_layers] returned.
    out_dir
        the output folder.
    progress
        called as ``progress("write", done, total)`` after each group of files, or None.
    run
        what the run is ([`RunKind`][bvlos.export.outdir.RunKind]); default a ``route`` run for an
        [`AreaPlan`][bvlos.workflow.area_plan.AreaPlan], a ``layers`` run for an
        [`AreaLayers`][bvlos.workflow.area_plan.AreaLayers]. A folder that holds a run of another kind is refused.
    extra
        called with the staging folder after the other files and before the QGIS project and the manifest (which
        list what it wrote), to write more files into the run (``bvlos pareto``'s front), or None.

    Raises
    ------
    InputError
        ``out_dir`` is a file, lies under a file, cannot be written, another run holds it, or it holds a run of
        another kind or files its run did not write.
    """
    out = Path(out_dir)
    part, planning = plan.area_layers, plan.planning
    if run is None:
        run = RunKind("route" if planning is not None else "layers")
    grid, area = part.grid, part.area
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
        ThreadPoolExecutor(max_workers=1, thread_name_prefix="bvlos-layers") as layer_thread,
    ):  # the executor is left (its thread joined) before the staging folder is swapped in or removed
        layers_written = layer_thread.submit(_timed, write_layers, tmp / "layers", part)
        fault_point("writing")
        legs: list[RouteLegs] = []
        ids = part.towers.table["tower_id"].to_numpy()
        with _step(timings, "vectors", progress, done, total):
            if planning is not None:
                legs = route_legs(results, part.cube_towers, 1.0 - part.layers.risk, grid.cell_size)
                write_geojson(
                    tmp / "routes.geojson",
                    routes_geojson(
                        results, grid, part.towers, area.drone, time_buffer_s=area.flight.zone_time_buffer_s
                    ),
                )
                write_geojson(tmp / "segments.geojson", segments_geojson(legs, grid, ids))
                write_geojson(tmp / "points.geojson", points_geojson(results, legs, grid, ids, part.layers.terrain))
                write_geojson(tmp / "volumes.geojson", volumes_geojson(results, area))
                if planning.intents:
                    write_intents(tmp, zip(results, planning.intents, strict=True))
                if planning.conflicts:
                    (tmp / "conflicts.csv").write_text(conflicts_csv(planning.conflicts), encoding="utf-8")
            write_geojson(tmp / "towers.geojson", towers_geojson(part.towers, grid))
            write_geojson(
                tmp / "zones.geojson",
                zones_geojson(
                    part.inputs.zones,
                    grid,
                    buffer_m=flight.zone_buffer_m,
                    terrain=part.inputs.terrain,
                    windows=mission_windows(results, area),
                ),
            )
            obstacles = obstacles_geojson(part.layers.obstacle_table)
            if obstacles is not None:
                write_geojson(tmp / "obstacles.geojson", obstacles)
            else:
                log.info("obstacles.geojson not written: more than 20,000 obstacles (see layers/obstacles.tif)")
        if planning is not None:
            with _step(timings, "plans", progress, done, total):
                permanent = part.inputs.zones  # a timed zone is not fenced: a fence holds for the whole flight
                if permanent is not None and len(permanent):
                    permanent = permanent[~timed_mask(permanent)]
                zones = fence_zones(permanent, grid, zone_buffer_m=flight.zone_buffer_m, margin_m=flight.fence_margin_m)
                braking = area.aircraft.braking_distance_m if flight.operational else 0.0
                write_ground_control(tmp / "plans", results, grid, area.drone, flight, zones, braking)
        with _step(timings, "maps", progress, done, total):
            used = part.inputs.zones
            shapes: dict[bool, list[Any]] = {False: [], True: []}  # the permanent zones, the timed ones
            if used is not None and len(used):
                timed = timed_mask(used)
                for kind in (False, True):
                    if (timed == kind).any():
                        rows = used[timed == kind]
                        shapes[kind] = list(blocking_zones(rows, grid, buffer_m=flight.zone_buffer_m).geometry)
            write_maps(tmp, part, results, legs, shapes[False], credits, timed_zones=shapes[True])
        if planning is not None:
            with _step(timings, "summary", progress, done, total):
                write_summary_csv(tmp / "summary.csv", summary_rows(results, grid, area.drone))
        with _step(timings, "layers", progress, done, total):
            layers_time = layers_written.result()  # raises what writing them raised
        timings["write.layers"] = layers_time  # their own time in the second thread, not this wait
        if extra is not None:  # before the project, which lists what it wrote (the Pareto front)
            extra(tmp)
        with _step(timings, "qgis", progress, done, total):
            # the level shown: nearest 60 m, but a cruise level (not above the ceiling less its margin)
            shown = default_level(grid.levels, grid.cell_size)
            top = part.layers.max_level
            write_qgis(
                tmp, grid, mission_names=[m.name for m in area.missions], title=area.name,
                default_level=shown if top is None else max(1, min(shown, top)), credits=credits,
            )  # fmt: skip
        with _step(timings, "manifest", progress, done, total):
            outputs = output_records(tmp, exclude={MANIFEST, MARKER})
            manifest = build_manifest(
                area,
                sizes=_sizes(part, planning),
                outputs=outputs,
                timings=timings,
                stages=part.cache_hits,
                attribution=attribution_record(credits),
                times=None if planning is None else mission_times(results, flight.zone_time_buffer_s),
            )
            text = json.dumps(manifest, indent=1, ensure_ascii=False, allow_nan=False)
            (tmp / MANIFEST).write_text(text + "\n", encoding="utf-8")
    return sorted(p for p in out.resolve().rglob("*") if p.is_file() and p.name != MARKER)
