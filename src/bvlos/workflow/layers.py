"""The four layers on the box grid, built from what
[`bvlos.workflow.inputs.read_inputs`][bvlos.workflow.inputs.read_inputs] read.

Pure compute: obstacles (tallest top per ground cell; with ``[flight] world_obstacles`` also the lowest bottom), no-fly
cubes, population and ground risk, the free cubes, and the towers serving the box.
"""

from __future__ import annotations

import logging

import geopandas as gpd
import numba
import numpy as np
import pandas as pd
import shapely
from numpy.typing import NDArray

from bvlos.config.area import OSM, Area
from bvlos.config.flight import Flight
from bvlos.errors import InputError
from bvlos.grid import Grid
from bvlos.ingest.heights import GUESSED, building_floors, building_heights
from bvlos.ingest.layers import Layers
from bvlos.ingest.nofly import nofly_summary, rasterize_nofly
from bvlos.ingest.obstacles import obstacle_blocked, rasterize_bottoms, rasterize_obstacles
from bvlos.ingest.population import floor_area_from_buildings, population_from_source
from bvlos.ingest.terrain import Terrain
from bvlos.ingest.timedzones import rasterize_timed_zones
from bvlos.ingest.towers import Towers, filter_tower_rows, towers_from_cells
from bvlos.model.risk import ground_risk
from bvlos.osmtags import OBSTACLE_HEIGHTS
from bvlos.workflow.inputs import Inputs
from bvlos.workflow.risk import build_risk_layers

log = logging.getLogger(__name__)


def building_heights_of(buildings: gpd.GeoDataFrame) -> NDArray[np.float64]:
    """Heights in metres: from OSM tags (how many buildings each rule served is logged), or a
    vector file's ``height`` column."""
    return building_heights_and_sources(buildings)[0]


def building_heights_and_sources(buildings: gpd.GeoDataFrame) -> tuple[NDArray[np.float64], NDArray[np.object_]]:
    """Heights in metres and their ``height_source`` (the rule of
    [`building_heights`][bvlos.ingest.heights.building_heights]; ``height`` for a vector file's column)."""
    if "osm_id" not in buildings:
        heights = pd.to_numeric(buildings["height"], errors="coerce").to_numpy(dtype=float)
        return heights, np.full(len(heights), "height", dtype=object)
    heights, rule = building_heights(buildings)
    log.info("building heights: %s", ", ".join(f"{n:,} by {r}" for r, n in rule.value_counts().items()))
    return heights, rule.to_numpy(dtype=object)


#: Columns kept in the obstacle table beside ``height``: what names an obstacle in messages.
LABEL_COLUMNS = ("osm_type", "osm_id", "name", "building", "building:part", "kind")
#: A route whose share of guessed heights under it is above this gets a warning.
GUESSED_SHARE_WARNING = 0.25


def obstacle_table(
    inputs: Inputs,
    grid: Grid,
    heights: NDArray[np.float64] | None,
    sources: NDArray[np.object_] | None = None,
    flight: Flight | None = None,
) -> gpd.GeoDataFrame:
    """Buildings and other obstacles in one table in the grid's CRS: ``height`` (metres, the top), ``height_source``
    ([`bvlos.ingest.heights`][bvlos.ingest.heights]: ``height``, ``levels``, ``min_height``, ``type_default``,
    ``default``), the columns of [`LABEL_COLUMNS`][bvlos.workflow.layers.LABEL_COLUMNS] they have, and their
    footprints.

    ``flight`` (default the paper's): without ``world_obstacles`` only the paper's kinds of
    [`OBSTACLE_HEIGHTS`][bvlos.osmtags.OBSTACLE_HEIGHTS], each from the ground; with it every kind read and a
    ``min_height`` column (the bottom, metres; 0: from the ground). ``unknown_height_margin_m`` is added to the guessed
    tops (and taken from guessed bottoms)."""
    flight = Flight() if flight is None else flight
    tables = []
    if inputs.buildings is not None and heights is not None:
        b = inputs.buildings
        cols = {c: b[c].to_numpy() for c in LABEL_COLUMNS if c in b}
        src = np.full(len(b), "height", dtype=object) if sources is None else sources
        extra = {}
        if flight.world_obstacles:
            floor = building_floors(b) if "osm_id" in b else np.zeros(len(b))
            extra["min_height"] = np.where(floor < heights, floor, 0.0)
        tables.append(
            gpd.GeoDataFrame(
                {"height": heights, "height_source": src, **extra, **cols}, geometry=b.geometry.values, crs=b.crs
            )
        )
    o = inputs.obstacles if inputs.obstacles is not None else None
    if o is not None:
        log_obstacle_counts(o, flight.world_obstacles)
        if not flight.world_obstacles and len(o):
            o = o[o["kind"].isin(list(OBSTACLE_HEIGHTS)).to_numpy()]
    if o is not None and len(o):
        cols = {c: o[c].to_numpy() for c in LABEL_COLUMNS if c in o and c != "height"}
        src = o["rule"].to_numpy(dtype=object) if "rule" in o else np.full(len(o), "height", dtype=object)
        extra = {}
        if flight.world_obstacles:
            extra["min_height"] = o["bottom"].to_numpy(dtype=float) if "bottom" in o else np.zeros(len(o))
        tables.append(
            gpd.GeoDataFrame(
                {"height": o["height"].to_numpy(dtype=float), "height_source": src, **extra, **cols},
                geometry=o.geometry.values,
                crs=o.crs,
            )
        )
    if not tables:
        return gpd.GeoDataFrame({"height": np.zeros(0), "height_source": []}, geometry=[], crs=grid.crs)
    tables = [t.to_crs(grid.crs) for t in tables]
    table = gpd.GeoDataFrame(pd.concat(tables, ignore_index=True), crs=grid.crs)
    margin = flight.unknown_height_margin_m
    if margin > 0:
        guessed = table["height_source"].isin(list(GUESSED)).to_numpy()
        table["height"] = np.where(guessed, table["height"].to_numpy(dtype=float) + margin, table["height"])
        if "min_height" in table:
            floor = table["min_height"].to_numpy(dtype=float)
            table["min_height"] = np.where(guessed & (floor > 0), np.maximum(floor - margin, 0.0), floor)
        log.info("unknown_height_margin_m: %g m added to %s guessed heights", margin, f"{int(guessed.sum()):,}")
    return table


def log_obstacle_counts(obstacles: gpd.GeoDataFrame, world: bool) -> None:
    """How many obstacles were read, placed (in the box, and of a kind the preset places) and dropped, with the
    reasons (``attrs["by_kind"]`` of [`obstacles_from_features`][bvlos.ingest.obstacles.obstacles_from_features],
    before the box clipped them): one line in total (INFO), one per kind (DEBUG)."""
    by_kind = obstacles.attrs.get("by_kind") or {}
    in_box = obstacles["kind"].value_counts().to_dict() if len(obstacles) else {}
    total: dict[str, int] = {"read": 0, "placed": 0}
    for kind, counts in sorted(by_kind.items(), key=lambda kv: -kv[1]["read"]):
        reasons = {k: n for k, n in counts.items() if k not in ("read", "kept")}
        placed = int(in_box.get(kind, 0))
        reasons["outside the box"] = counts["kept"] - placed
        if not world and kind not in OBSTACLE_HEIGHTS:
            reasons["not an obstacle without [flight] world_obstacles"], placed = placed, 0
        dropped = counts["read"] - placed
        why = ", ".join(f"{n:,} {r}" for r, n in reasons.items() if n)
        log.debug("obstacles %s: %s read, %s placed, %s dropped%s", kind, f"{counts['read']:,}", f"{placed:,}",
                  f"{dropped:,}", f" ({why})" if why else "")  # fmt: skip
        total["read"], total["placed"] = total["read"] + counts["read"], total["placed"] + placed
        for r, n in reasons.items():
            total[r] = total.get(r, 0) + n
    if by_kind:
        why = ", ".join(f"{n:,} {r}" for r, n in total.items() if n and r not in ("read", "placed"))
        log.info("other obstacles (not buildings): %s read, %s placed in the box, %s dropped%s (by kind under -vv)",
                 f"{total['read']:,}", f"{total['placed']:,}", f"{total['read'] - total['placed']:,}",
                 f" ({why})" if why else "")  # fmt: skip


def guessed_share(table: gpd.GeoDataFrame | None, track: shapely.Geometry, buffer_m: float) -> tuple[int, int]:
    """How many obstacles lie under a route (footprint within ``buffer_m`` of its plan-view ``track``, grid CRS) and
    how many of them have a guessed height (``height_source`` in [`GUESSED`][bvlos.ingest.heights.GUESSED])."""
    if table is None or not len(table) or "height_source" not in table:
        return 0, 0
    near = table.geometry.dwithin(track, buffer_m).to_numpy()
    guessed = table["height_source"].isin(list(GUESSED)).to_numpy()
    return int(near.sum()), int((near & guessed).sum())


def build_bottoms(table: gpd.GeoDataFrame, grid: Grid, *, buffer_m: float = 0.0) -> NDArray[np.float64]:
    """The lowest obstacle bottom in each ground cell, metres (0 where none floats), of the footprints grown by
    ``buffer_m`` metres: [`rasterize_bottoms`][bvlos.ingest.obstacles.rasterize_bottoms] of ``min_height``."""
    if not len(table) or "min_height" not in table:
        return np.zeros(grid.shape, np.float64)
    if buffer_m > 0:
        table = table.set_geometry(table.geometry.buffer(buffer_m, quad_segs=4))
    return rasterize_bottoms(table, grid)


def build_obstacles(
    table: gpd.GeoDataFrame, grid: Grid, *, buffer_m: float = 0.0, terrain: Terrain | None = None
) -> NDArray[np.float64]:
    """H: the obstacles rasterised together, the tallest top in each ground cell; footprints grown
    by ``buffer_m`` metres first (the horizontal clearance).

    With ``terrain``, tops stand on it ([`obstacles_on_terrain`][bvlos.workflow.layers.obstacles_on_terrain]) and H is
    metres above each cell's highest ground, the ground its levels stand on."""
    if not len(table):
        return np.zeros(grid.shape, np.float64)
    if buffer_m > 0:
        table = table.set_geometry(table.geometry.buffer(buffer_m, quad_segs=4))
    if terrain is None:
        return rasterize_obstacles(table, grid)
    return obstacles_on_terrain(table, grid, terrain)


def footprint_bases(table: gpd.GeoDataFrame, grid: Grid, high: NDArray[np.float64]) -> NDArray[np.float64]:
    """float64 (p,): the ground each obstacle stands on, metres AMSL: the highest ground (``high``, (m, n)) of the
    cells its footprint's bounding box touches (the cells nearest where it lies beyond the box). An obstacle on a
    slope is so taken to stand on the top of the slope: its top is never lower than the real one, whichever side
    its height was measured from."""
    bounds = np.asarray(table.geometry.bounds, dtype=float).reshape(-1, 4)
    xmin, _, _, ymax = grid.bounds
    m, n = grid.shape
    ell = grid.cell_size
    c0 = np.clip(np.floor((bounds[:, 0] - xmin) / ell), 0, n - 1).astype(np.intp)
    c1 = np.clip(np.floor((bounds[:, 2] - xmin) / ell), 0, n - 1).astype(np.intp)
    r0 = np.clip(np.floor((ymax - bounds[:, 3]) / ell), 0, m - 1).astype(np.intp)
    r1 = np.clip(np.floor((ymax - bounds[:, 1]) / ell), 0, m - 1).astype(np.intp)
    return _window_max(np.ascontiguousarray(high, dtype=np.float64), r0, r1, c0, c1)


@numba.njit(cache=True)
def _window_max(a, r0, r1, c0, c1):  # pragma: no cover - compiled
    out = np.empty(r0.size)
    for i in range(r0.size):
        best = -np.inf
        for r in range(r0[i], r1[i] + 1):
            for c in range(c0[i], c1[i] + 1):
                if a[r, c] > best:
                    best = a[r, c]
        out[i] = best
    return out


def obstacles_on_terrain(table: gpd.GeoDataFrame, grid: Grid, terrain: Terrain) -> NDArray[np.float64]:
    """H over terrain, float64 (m, n): the tallest obstacle top (its base from
    [`footprint_bases`][bvlos.workflow.layers.footprint_bases] plus its ``height``) in each cell, metres above the
    cell's highest ground (``terrain.high``); 0 where no obstacle stands."""
    heights = table["height"].to_numpy(dtype=float)
    tops = footprint_bases(table, grid, terrain.high) + heights
    floor = float(np.min(terrain.high)) - 1.0  # burnt as heights above it: every top is > 0
    burnt = table.assign(_top=np.where(np.isfinite(heights) & (heights > 0), tops - floor, np.nan))
    above = rasterize_obstacles(burnt, grid, height_column="_top")
    return np.where(above > 0, np.maximum(above + floor - terrain.high, 0.0), 0.0)


def ceiling_blocked(grid: Grid, ceiling_m: float, terrain: Terrain) -> NDArray[np.bool_]:
    """bool (h, m, n): the cubes above ``ceiling_m`` metres over the lowest ground of their cell: level z of a cell
    of relief ``high - low`` is flown ``z·ℓ + high - low`` above its lowest ground. The area's ceiling is h·ℓ, the
    altitude of the flat grid's top level ([`Grid`][bvlos.grid.Grid]: h = floor(``ceiling_m`` / ℓ))."""
    relief = terrain.high - terrain.low
    altitude = np.arange(1, grid.levels + 1)[:, None, None] * grid.cell_size + relief[None]
    return altitude > ceiling_m + 1e-9


def cruise_ceiling_m(grid: Grid, ceiling_margin_m: float) -> float:
    """The highest altitude a cruise point may be flown at, metres above ground (over terrain: above the cell's
    lowest ground): the area's ceiling h·ℓ less ``ceiling_margin_m``."""
    return grid.levels * grid.cell_size - ceiling_margin_m


def highest_cruise_level(grid: Grid, ceiling_margin_m: float) -> int:
    """The highest level z whose flight altitude z·ℓ is at most
    [`cruise_ceiling_m`][bvlos.workflow.layers.cruise_ceiling_m] (0 when none is)."""
    z = int(np.floor(cruise_ceiling_m(grid, ceiling_margin_m) / grid.cell_size + 1e-9))
    return int(min(max(z, 0), grid.levels))


def lowest_cruise_level(grid: Grid, min_altitude_m: float) -> int:
    """The lowest level z whose flight altitude z·ℓ is at least ``min_altitude_m`` (at most h)."""
    z = int(np.ceil(min_altitude_m / grid.cell_size - 1e-9))
    return int(min(max(z, 1), grid.levels))


def build_population(area: Area, inputs: Inputs, heights: NDArray[np.float64] | None) -> NDArray[np.float32]:
    """Residents per ground cell from the population source, refined by (or estimated from) the
    residential floor area of the buildings when the area asks for it."""
    grid, opts, buildings = area.grid, area.population, inputs.buildings
    estimate = area.sources.population == OSM
    if inputs.population is None and not estimate:
        return np.zeros(grid.shape, np.float32)
    floor_area = fallback = None
    if (opts.dasymetric or estimate) and buildings is not None and heights is not None:
        if "building" not in buildings:
            raise InputError(f"{area.path}: population from buildings needs OSM buildings with a 'building' tag")
        floor_area = floor_area_from_buildings(buildings, heights, grid)
        if opts.dasymetric and opts.fallback_all_buildings:
            fallback = floor_area_from_buildings(buildings, heights, grid, residential_types=None)
    residents, _ = population_from_source(  # logs its own summary
        inputs.population, grid, column=opts.column, floor_area=floor_area, fallback=fallback,
        m2_per_resident=opts.m2_per_resident,
    )  # fmt: skip
    return residents


def obstacle_tops(area: Area, inputs: Inputs) -> NDArray[np.float64]:
    """H of the box from its sources, as [`build_layers`][bvlos.workflow.layers.build_layers] rasterises it (the
    tallest obstacle top in each ground cell, over the terrain when the inputs have one), without the other layers:
    what a tower's rooftop antenna stands on."""
    grid = area.grid
    heights = sources = None
    if inputs.buildings is not None and len(inputs.buildings):
        heights, sources = building_heights_and_sources(inputs.buildings)
    table = obstacle_table(inputs, grid, heights, sources, area.flight)
    if inputs.terrain is not None and len(table):
        table["base_amsl_m"] = footprint_bases(table, grid, inputs.terrain.high)
    return build_obstacles(table, grid, terrain=inputs.terrain)


def build_layers(area: Area, inputs: Inputs) -> Layers:
    """Rasterise every source onto the box grid."""
    grid = area.grid
    heights = sources = None
    if inputs.buildings is not None and len(inputs.buildings):
        heights, sources = building_heights_and_sources(inputs.buildings)
    flight = area.flight
    table = obstacle_table(inputs, grid, heights, sources, flight)
    terrain = inputs.terrain
    if terrain is not None and len(table):
        table["base_amsl_m"] = footprint_bases(table, grid, terrain.high)
    obstacles = build_obstacles(table, grid, terrain=terrain)
    buffer = flight.horizontal_clearance_m
    clear = build_obstacles(table, grid, buffer_m=buffer, terrain=terrain) if buffer > 0 else obstacles
    nofly = np.zeros(grid.shape3d, bool)
    timed = None
    if inputs.zones is not None:
        nofly = rasterize_nofly(inputs.zones, grid, buffer_m=flight.zone_buffer_m, terrain=inputs.terrain)
        timed = rasterize_timed_zones(inputs.zones, grid, buffer_m=flight.zone_buffer_m, terrain=inputs.terrain)
        log.info("%s", nofly_summary(inputs.zones, nofly))
    population = build_population(area, inputs, heights)
    risk = ground_risk(population, grid.cell_size, grid.levels, area.drone)
    # floating obstacles over flat ground (over terrain every obstacle stands on the ground: the safe side)
    bottoms = clear_bottoms = None
    if flight.world_obstacles and terrain is None and len(table):
        bottoms = build_bottoms(table, grid)
        clear_bottoms = build_bottoms(table, grid, buffer_m=buffer) if buffer > 0 else bottoms
    free = ~(obstacle_blocked(clear, grid, area.clearance_m, bottoms=clear_bottoms) | nofly)
    if terrain is not None:
        free &= ~ceiling_blocked(grid, cruise_ceiling_m(grid, flight.ceiling_margin_m), terrain)
    min_level = lowest_cruise_level(grid, flight.min_altitude_m)
    max_level = highest_cruise_level(grid, flight.ceiling_margin_m)
    free[: min_level - 1] = False  # below the minimum altitude: take-off and landing columns only
    free[max_level:] = False  # above the ceiling less its margin
    risk_rate = risk_blocked = None
    if area.risk is not None:
        risk_rate, risk, free, risk_blocked = build_risk_layers(area, population, obstacles, free)
    # without zones (the stage cache adds them apart, bvlos.workflow.stage_runner) the line says nothing of them
    zones = "" if inputs.zones is None else f"; no-fly in {100 * nofly.any(axis=0).mean():.1f}% of ground cells"
    log.info(
        "layers: %s×%s×%s cubes, %.1f%% free%s; obstacles in %.1f%% of ground cells%s; %s residents",
        grid.width, grid.height, grid.levels, 100 * free.mean(), "" if inputs.zones is None else " with the zones",
        100 * (obstacles > 0).mean(), zones, f"{population.sum():,.0f}",
    )  # fmt: skip
    return Layers(
        grid=grid, obstacles=obstacles, nofly=nofly, population=population, risk=risk, free=free,
        clear_obstacles=clear, min_level=min_level, max_level=max_level, obstacle_table=table,
        obstacle_bottoms=bottoms,
        risk_rate=risk_rate, risk_blocked=risk_blocked, terrain=inputs.terrain, timed=timed,
    )  # fmt: skip


def towers_by_carrier(area: Area) -> bool:
    """Whether the area's towers are one per ground cell and carrier (the physical models: carriers do not
    interfere, and a modem uses its operator's cells) rather than one per ground cell (the paper preset, whose
    towers stay as the paper has them)."""
    return area.link.model != "paper" and area.link.physical is not None


def build_towers(area: Area, inputs: Inputs) -> Towers:
    """Towers serving the box: rows filtered, clustered into sites, merged per ground cell (and, under the physical
    models, per carrier: [`towers_by_carrier`][bvlos.workflow.layers.towers_by_carrier]), kept up to
    [`Area.tower_reach`][bvlos.config.area.Area.tower_reach] cells beyond the box edge."""
    opts = area.towers
    cells, dropped = filter_tower_rows(inputs.tower_rows, opts.filter)
    if any(dropped.values()):
        log.debug("tower rows dropped by [towers]: %s", ", ".join(f"{n:,} by {k}" for k, n in dropped.items() if n))
    reach = area.tower_reach
    towers = towers_from_cells(
        cells, area.grid, reach=reach, cluster_radius_m=opts.cluster_radius_m, by_carrier=towers_by_carrier(area)
    )
    log.info("towers: %s source rows -> %s towers serving the box", f"{len(cells):,}", f"{len(towers):,}")
    if len(towers) == 0:
        raise InputError(
            f"{area.path}: none of the {len(inputs.tower_rows):,} tower rows of sources.towers lies in or within "
            f"{reach} cells of the box; check the files, the [towers] filter and the box"
        )
    return towers
