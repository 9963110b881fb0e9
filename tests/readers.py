"""Raw readers followed by the ingest rules the pipeline applies, for tests that check both together.

The raw readers (`bvlos.io`) return tables as the files hold them; `bvlos.workflow.inputs`
applies the ingest rules. These helpers do the same for one file at a time.
"""

from __future__ import annotations

from collections.abc import Mapping
from pathlib import Path
from typing import Any

import geopandas as gpd
import pandas as pd

from bvlos.config.parameters import LINE_BUFFER_M, NODE_BUFFER_M
from bvlos.config.rules import ZoneRules
from bvlos.ingest.nofly import apply_zone_rules
from bvlos.ingest.obstacles import obstacles_from_features
from bvlos.ingest.towers import OSM_CELL_COLUMNS, cells_from_osm
from bvlos.io.osm import OsmFeatures, read_osm
from bvlos.io.overpass import read_overpass
from bvlos.io.zones import read_zones


def ingested(
    raw: OsmFeatures,
    *,
    kinds: Mapping[str, float] | None = None,
    line_buffer_m: float = LINE_BUFFER_M,
    node_buffer_m: float = NODE_BUFFER_M,
) -> OsmFeatures:
    """Obstacles with heights and footprints, telecom sites as tower rows."""
    obstacles = obstacles_from_features(
        raw.obstacles, kinds=kinds, line_buffer_m=line_buffer_m, node_buffer_m=node_buffer_m
    )
    return OsmFeatures(
        buildings=raw.buildings, obstacles=obstacles, telecom=cells_from_osm(raw.telecom)[OSM_CELL_COLUMNS]
    )


def read_osm_ingested(path: Path, bbox: Any = None, *, obstacle_kinds: Any = None, line_buffer_m: float = LINE_BUFFER_M,
                      node_buffer_m: float = NODE_BUFFER_M, **kwargs: Any) -> OsmFeatures:  # fmt: skip
    raw = read_osm(path, bbox, obstacle_kinds=obstacle_kinds, **kwargs)
    return ingested(raw, kinds=obstacle_kinds, line_buffer_m=line_buffer_m, node_buffer_m=node_buffer_m)


def read_overpass_ingested(bbox: Any, cache_folder: Path, **kwargs: Any) -> OsmFeatures:
    return ingested(read_overpass(bbox, cache_folder, **kwargs))


def read_osm_obstacles(path: Path, bbox: Any = None, *, kinds: Any = None, **kwargs: Any) -> gpd.GeoDataFrame:
    return read_osm_ingested(path, bbox, buildings=False, telecom=False, obstacle_kinds=kinds, **kwargs).obstacles


def read_osm_telecom(path: Path, bbox: Any = None) -> pd.DataFrame:
    return cells_from_osm(read_osm(path, bbox, buildings=False, obstacles=False).telecom)[OSM_CELL_COLUMNS]


def read_zones_ruled(path: Path | str, rules: ZoneRules | None = None) -> gpd.GeoDataFrame:
    """A zone file with the kind rules applied (column ``blocks``), as the pipeline reads it."""
    rules = rules if rules is not None else ZoneRules()
    return apply_zone_rules(read_zones(path, kind_column=rules.kind_column), rules, source=str(path))
