"""The stage runner of [`bvlos.plan_area`][bvlos.workflow.area_plan.plan_area]: each expensive stage reused from the
stage store when its key is unchanged, else built and stored.

[`AreaStages`][bvlos.workflow.stage_runner.AreaStages] runs the stages of one area in order
([`CACHED_STAGES`][bvlos.workflow.cache.CACHED_STAGES]): the sources and the zones read apart (``read.sources``,
``read.zones``), the layers without zones and the no-fly cubes apart (``layers.base``, ``layers.nofly``), the towers,
and the (cube, tower) pairs; then, per set of missions, their searches (``search``: the routes found, before they are
flown, [`search_key`][bvlos.workflow.stage_runner.search_key]). What each stage's key hashes, and how the entries are
stored and checked, is [`bvlos.workflow.cache`][bvlos.workflow.cache]'s; the stage functions are
[`bvlos.workflow.inputs`][bvlos.workflow.inputs]', [`bvlos.workflow.layers`][bvlos.workflow.layers]' and
[`bvlos.workflow.missions`][bvlos.workflow.missions]'. Without a store every method calls its stage function itself.

The warnings a stage's build emits are recorded in its entry ([`WARNINGS_META`][bvlos.workflow.cache.WARNINGS_META]) and
emitted again, with their category and message, whenever the entry is reused. An entry that cannot be read (damaged,
incomplete, another user's) is a miss: it is built again, and removed unless it is another user's.
"""

from __future__ import annotations

import dataclasses
import functools
import logging
import sys
import warnings
from collections.abc import Callable, Mapping, Sequence
from dataclasses import replace
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from bvlos.config.area import OSM, Area
from bvlos.datums import use_geoid_grids
from bvlos.grid import Grid
from bvlos.ingest.layers import Layers
from bvlos.ingest.nofly import nofly_summary, rasterize_nofly
from bvlos.ingest.terrain import DemSurface, Terrain
from bvlos.ingest.timedzones import rasterize_timed_zones
from bvlos.ingest.towers import Towers
from bvlos.plan.cubetowers import CubeTowers
from bvlos.plan.results import MissionResult, SearchReport
from bvlos.plan.route import Route
from bvlos.raster import Raster
from bvlos.threads import recorded_warnings
from bvlos.tiling import Window
from bvlos.workflow.cache import (
    IGNORED,
    PAIRS_IGNORE_LAYERS,
    SEARCH_IGNORED,
    WARNINGS_META,
    StageCache,
    area_settings,
    as_cache,
    canonical,
    drop_resident_pages,
    layer_digest,
    stage_key,
    terrain_settings,
)
from bvlos.workflow.inputs import Inputs, read_inputs, read_zone_sources
from bvlos.workflow.layers import build_layers, build_towers, towers_by_carrier
from bvlos.workflow.missions import MissionEnds, build_area_pairs, tower_antenna_heights
from bvlos.workflow.tile_pairs import (
    assemble_pairs,
    crop_layers,
    near_towers,
    tile_area,
    tile_towers,
    tower_hashes,
    towers_digest,
)

log = logging.getLogger(__name__)

#: The dataclasses the stages store (the cache's codec builds no other class): the sources read, the layers, the
#: towers and the pairs, and what they hold.
STORED_TYPES: tuple[type, ...] = (Inputs, Raster, Terrain, DemSurface, Layers, Towers, CubeTowers)


def _replay(meta: Mapping[str, Any]) -> None:
    """Emit again the warnings a reused entry's build emitted ([`WARNINGS_META`][bvlos.workflow.cache.WARNINGS_META]),
    each with its category when
    that is a Warning of a module already imported (none is imported for it), else as a UserWarning."""
    for name, message in meta.get(WARNINGS_META, ()):
        module, _, qualname = str(name).partition(":")
        category: Any = sys.modules.get(module)
        for part in qualname.split("."):
            category = getattr(category, part, None)
        if not (isinstance(category, type) and issubclass(category, Warning)):
            category = UserWarning
        warnings.warn(str(message), category, stacklevel=3)


class AreaStages:
    """The stages of [`bvlos.plan_area`][bvlos.workflow.area_plan.plan_area] for one area, each reused from ``cache``
    when its key is unchanged.

    With ``cache=None`` every method calls the stage function itself. Call them in order:
    [`read_inputs`][bvlos.workflow.inputs.read_inputs], [`build_layers`][bvlos.workflow.layers.build_layers],
    [`build_towers`][bvlos.workflow.layers.build_towers],
    [`build_area_pairs`][bvlos.workflow.missions.build_area_pairs].

    Attributes
    ----------
    hits
        stage name (`CACHED_STAGES`) -> True when reused, False when built (empty without a cache).
    """

    def __init__(self, area: Area, cache: StageCache | str | Path | None = None) -> None:
        self.area = area
        self.cache = as_cache(cache)
        self.hits: dict[str, bool] = {}
        self._keys: dict[str, str] = {}
        self._digests: dict[str, str | None] = {}  # file digests of this plan
        self._warned: dict[str, list[list[str]]] = {}  # stage -> the warnings its build emitted

    def _settings(self, stage: str) -> dict[str, Any]:
        return area_settings(self.area, IGNORED[stage], self._digests)

    # -- helpers
    def _build(self, stage: str, build: Callable[[], Any]) -> Any:
        """``build()``, its warnings recorded for the entry (and emitted as usual, once it returns)."""
        with recorded_warnings() as caught:  # this thread's alone: a region plans missions on threads
            value = build()
        self._warned[stage] = [[f"{w.category.__module__}:{w.category.__qualname__}", str(w.message)] for w in caught]
        for w in caught:
            warnings.warn_explicit(w.message, w.category, w.filename, w.lineno)
        return value

    def _meta(self, stage: str) -> dict[str, Any]:
        """The index metadata of a stage's entry: the warnings its build emitted."""
        return {WARNINGS_META: self._warned.get(stage, [])}

    def _key(self, stage: str, **parts: Any) -> str:
        key = stage_key(stage, **parts)
        self._keys[stage] = key
        return key

    def _upstream(self, stage: str) -> str:
        try:
            return self._keys[stage]
        except KeyError:
            raise ValueError(f"AreaStages: run the {stage} stage first") from None

    def _cached(self, stage: str, key: str, build: Callable[[], Any], *, mmap: bool = False) -> Any:
        """The value of ``stage``: reused (checked and decoded by the store, its warnings emitted again), or built
        and stored. ``mmap``: the arrays of a reused value's own fields are read-only memory maps."""
        value, hit = self._reused_or_built(stage, key, build, self.area.grid, mmap)
        self._hit(stage, key, hit)
        return value

    def _reused_or_built(
        self, stage: str, key: str, build: Callable[[], Any], grid: Grid, mmap: bool, keep: bool = False
    ) -> tuple[Any, bool]:
        """``stage``'s entry ``key`` on ``grid`` reused (its warnings emitted again) or built and stored, and whether
        it was reused; ``keep``: as [`StageCache.load`][bvlos.workflow.cache.StageCache.load]'s."""
        assert self.cache is not None
        entry = self.cache.load(stage, key, types=STORED_TYPES, grid=grid, mmap=mmap, keep=keep)
        if entry is not None:
            _replay(entry.meta)
            return entry.index["value"], True
        value = self._build(stage, build)
        self.cache.put(stage, key, value, types=STORED_TYPES, meta=self._meta(stage))
        return value, False

    def _hit(self, stage: str, key: str, hit: bool) -> None:
        self.hits[stage] = hit
        log.info("cache: %s %s (%s)", stage, "reused" if hit else "built", key[:12])

    # -- the stages
    def read_inputs(self) -> Inputs:
        """[`read_inputs`][bvlos.workflow.inputs.read_inputs], as two stages: the zones apart from everything else.

        The area's geoid grids go on PROJ's data path first, also when the sources are reused from the cache: the
        outputs convert heights with them ([`bvlos.datums.use_geoid_grids`][bvlos.datums.use_geoid_grids])."""
        area = self.area
        if area.terrain is not None and area.terrain.geoid_grids is not None:
            use_geoid_grids(area.terrain.geoid_grids)
        if self.cache is None:
            return read_inputs(area)
        rest_key = self._key("read.sources", settings=self._settings("read.sources"), tower_reach=area.tower_reach)
        zones_settings = self._settings("read.zones")
        if area.sources.no_fly_osm != OSM:
            zones_settings["sources"].pop("buildings", None)
        zones_key = self._key("read.zones", settings=zones_settings)
        without_zones = replace(area, sources=replace(area.sources, no_fly=(), no_fly_osm=None))
        rest = self._cached("read.sources", rest_key, lambda: read_inputs(without_zones))
        zones = self._cached("read.zones", zones_key, lambda: read_zone_sources(area))
        return replace(rest, zones=zones)

    def build_layers(self, inputs: Inputs) -> Layers:
        """[`build_layers`][bvlos.workflow.layers.build_layers]: the layers without zones, and the no-fly cubes
        apart."""
        area, grid = self.area, self.area.grid
        if self.cache is None:
            return build_layers(area, inputs)
        base_key = self._key(
            "layers.base", sources=self._upstream("read.sources"), settings=self._settings("layers.base")
        )
        base: Layers = self._cached(
            "layers.base", base_key, lambda: build_layers(area, replace(inputs, zones=None)), mmap=True
        )
        buffer_m = area.flight.zone_buffer_m
        terrain = {} if area.terrain is None else {"terrain": terrain_settings(area.terrain, self._digests)}
        nofly_key = self._key(
            "layers.nofly", zones=self._upstream("read.zones"), grid=grid, buffer_m=buffer_m, **terrain
        )
        zones, ground = inputs.zones, inputs.terrain

        def rasterize() -> NDArray[np.bool_]:
            if zones is None:
                return np.zeros(grid.shape3d, bool)
            cubes = rasterize_nofly(zones, grid, buffer_m=buffer_m, terrain=ground)
            log.info("%s", nofly_summary(zones, cubes))
            return cubes

        nofly: NDArray[np.bool_] = self._cached("layers.nofly", nofly_key, rasterize, mmap=True)
        timed_key = self._key("layers.timed", zones=self._upstream("read.zones"), grid=grid, buffer_m=buffer_m,
                              **terrain)  # fmt: skip
        timed = self._cached(
            "layers.timed", timed_key,
            lambda: rasterize_timed_zones(zones, grid, buffer_m=buffer_m, terrain=ground), mmap=True,
        )  # fmt: skip
        if timed is not None:
            timed = (np.asarray(timed[0]), np.asarray(timed[1]))
        # as build_layers with the zones: the risk budget blocks only cubes that are free, so none in a zone
        blocked = None if base.risk_blocked is None else base.risk_blocked & ~nofly
        layers = replace(base, nofly=nofly, free=base.free & ~nofly, risk_blocked=blocked, timed=timed)
        if zones is not None:
            log.info("layers with the zones: %.1f%% free, no-fly in %.1f%% of ground cells", 100 * layers.free.mean(),
                     100 * nofly.any(axis=0).mean())  # fmt: skip
        return layers

    def build_towers(self, inputs: Inputs) -> Towers:
        """[`build_towers`][bvlos.workflow.layers.build_towers]."""
        area = self.area
        if self.cache is None:
            return build_towers(area, inputs)
        key = self._key(
            "towers", sources=self._upstream("read.sources"), settings=self._settings("towers"),
            tower_reach=area.tower_reach, by_carrier=towers_by_carrier(area),
        )  # fmt: skip
        towers: Towers = self._cached("towers", key, lambda: build_towers(area, inputs))
        return towers

    def build_area_pairs(self, layers: Layers, towers: Towers, *, antenna_digest: str | None = None) -> CubeTowers:
        """[`build_area_pairs`][bvlos.workflow.missions.build_area_pairs]: the (cube, tower) pairs with L and P_HSR.
        ``antenna_digest``: the digest of antenna heights given to the towers after their stage (a region's window,
        [`bvlos.workflow.corridor`][bvlos.workflow.corridor]), part of the key."""
        area = self.area
        if self.cache is None:
            return build_area_pairs(area, layers, towers)
        layer_digests = {
            f.name: layer_digest(getattr(layers, f.name))
            for f in dataclasses.fields(layers)
            if f.name not in PAIRS_IGNORE_LAYERS
        }
        if any(v is None for v in layer_digests.values()):  # a layer with no digest: count the layers' own key
            layer_digests["layers.base"] = self._upstream("layers.base")
            layer_digests["layers.nofly"] = self._upstream("layers.nofly")
        extra = {} if antenna_digest is None else {"antenna": antenna_digest}
        key = self._key(
            "pairs", layers=layer_digests, towers=self._upstream("towers"), settings=self._settings("pairs"), **extra
        )
        pairs: CubeTowers = self._cached("pairs", key, lambda: build_area_pairs(area, layers, towers), mmap=True)
        return pairs

    def build_tile_pairs(self, layers: Layers, towers: Towers, tiles: Sequence[Window]) -> CubeTowers:
        """The pairs of [`build_area_pairs`][bvlos.workflow.missions.build_area_pairs] built on each of ``tiles``
        (windows of this area's cells that do not overlap; the cubes of no tile get no pairs) and joined
        ([`bvlos.workflow.tile_pairs`][bvlos.workflow.tile_pairs]; only where
        [`supports_tiles`][bvlos.workflow.tile_pairs.supports_tiles] holds). Each tile is reused from the store by its
        own key: its cropped layers, the towers within reach of it (their table, with the antenna heights of this
        box's rooftop rule where the sources give none) and the link settings on its grid, whichever window it is part
        of. ``hits["pairs"]`` is True when every tile was
        reused."""
        area = self.area
        reach = area.tower_reach
        if area.link.model != "paper" and area.link.physical is not None and len(towers):
            # the rooftop rule reads the obstacle under each tower, which a tile may not hold: the box's heights
            table = towers.table.copy()
            table["height_m"] = tower_antenna_heights(area, layers.obstacles, towers)
            towers = replace(towers, table=table)
        hashes = tower_hashes(towers)
        parts = []
        tile_keys: list[list[Any]] = []
        reused = 0
        settings = area_settings(area, IGNORED["pairs"], self._digests)  # each tile's, but for its grid

        def tile_pairs(part_area: Area, part_layers: Layers, win: Window) -> CubeTowers:
            return build_area_pairs(part_area, part_layers, tile_towers(towers, win, reach))

        for win in tiles:
            part_area = tile_area(area, win)
            part_layers = crop_layers(layers, win)
            ids = np.flatnonzero(near_towers(towers, win, reach))
            if self.cache is None:
                parts.append((win, tile_pairs(part_area, part_layers, win), ids))
                continue
            key = stage_key(
                "pairs.tile", towers=towers_digest(hashes, towers, ids, win),
                layers={f.name: layer_digest(getattr(part_layers, f.name)) for f in dataclasses.fields(part_layers)
                        if f.name not in PAIRS_IGNORE_LAYERS},
                settings={**settings, "grid": canonical(part_area.grid)},
            )  # fmt: skip
            build = functools.partial(tile_pairs, part_area, part_layers, win)
            pairs, hit = self._reused_or_built("pairs", key, build, part_area.grid, True, keep=True)
            tile_keys.append([win.row0, win.row1, win.col0, win.col1, key])
            parts.append((win, pairs, ids))
            reused += hit
        if self.cache is not None:
            self.hits["pairs"] = reused == len(tiles)
            self._keys["pairs"] = stage_key("pairs.tiles", tiles=tile_keys)
            log.info("cache: pairs of %d tiles, %d reused", len(tiles), reused)
        joined = assemble_pairs(area.grid.shape3d, parts)
        for _, pairs, _ in parts:  # the kept tiles' maps, until a later pass reads them again
            drop_resident_pages(pairs)
        return joined

    def graph_key(self, layers: Layers) -> str | None:
        """The key of the search graph built from these stages and ``layers``: the keys of the layers, towers and
        pairs stages this runner used, and the free cubes by digest (a region's corridor blocks cubes after the
        layers stage). None without a store, or before the pairs."""
        if self.cache is None or "pairs" not in self._keys:
            return None
        upstream = {s: self._keys.get(s) for s in ("layers.base", "layers.nofly", "layers.timed", "towers", "pairs")}
        return stage_key("graph", upstream=upstream, free=layer_digest(layers.free))


def search_key(graph_key: str, area: Area, ends: Sequence[MissionEnds]) -> str:
    """The key of the searches of ``ends`` on a graph
    ([`AreaStages.graph_key`][bvlos.workflow.stage_runner.AreaStages.graph_key]), every setting of ``area`` but
    [`SEARCH_IGNORED`][bvlos.workflow.cache.SEARCH_IGNORED] (so the objective, flight rules, link and handover
    models, search method and bounds, the grid count) and the checked ends of the missions searched (the area's
    other missions do not count). The departure is not in it: without
    timed zones the search does not read it (only such searches are stored)."""
    return stage_key("search", graph=graph_key, settings=area_settings(area, SEARCH_IGNORED), ends=list(ends))


def reused_search(cache: StageCache, key: str, area: Area, ends: Sequence[MissionEnds]) -> list[MissionResult] | None:
    """The results stored by [`store_search`][bvlos.workflow.stage_runner.store_search] under ``key``, one per end
    (their search report marked ``reused``), or None (a miss; an entry that does not hold one result per end is
    removed, with a warning)."""
    entry = cache.load("search", key, types=(Route,), grid=area.grid, mmap=False)
    if entry is None:
        return None
    stored = entry.index["value"]
    try:
        if len(stored) != len(ends):
            raise ValueError(f"{len(stored)} results for {len(ends)} missions")
        results = []
        for e, s in zip(ends, stored, strict=True):
            route = s["route"]
            if route is not None and not isinstance(route, Route):
                raise TypeError(f"a route of type {type(route).__name__}")
            x, y, z = (int(v) for v in s["goal"])
            report = SearchReport(str(s["method"]), int(s["settled"]), reused=True)
            results.append(MissionResult(e.mission, e.start, (x, y, z), route=route, reason=s["reason"], search=report))
    except (KeyError, TypeError, ValueError) as exc:
        log.warning("cache: search %s does not hold the results of its missions (%s); searching again", key[:12], exc)
        cache.discard("search", key)  # so that this search's results replace it
        return None
    log.info("cache: search reused (%s)", key[:12])
    return results


def store_search(cache: StageCache, key: str, results: Sequence[MissionResult]) -> None:
    """Store the routes (not yet flown) of a search under ``key``
    ([`search_key`][bvlos.workflow.stage_runner.search_key]), with each mission's goal cube, why it has no route and
    what its search settled."""
    value = [
        {
            "goal": list(r.goal),
            "route": r.route,
            "reason": r.reason,
            "method": None if r.search is None else r.search.method,
            "settled": 0 if r.search is None else r.search.settled,
        }
        for r in results
    ]
    cache.put("search", key, value, types=(Route,))
    log.info("cache: search built (%s)", key[:12])
