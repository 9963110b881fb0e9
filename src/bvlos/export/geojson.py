"""GeoJSON (RFC 7946) FeatureCollections of routes and towers, WGS 84, for QGIS."""

from __future__ import annotations

import json
import math
from pathlib import Path
from typing import Any

import numpy as np

from bvlos.grid import Grid
from bvlos.ingest.towers import Towers
from bvlos.pipeline.missions import MissionResult


def route_length(grid: Grid, cells: np.ndarray) -> float:
    """3D length in metres of the polyline through the centres of (x, y, z) cells."""
    steps = np.diff(cells.astype(float), axis=0) * grid.cell_size
    return float(np.sqrt((steps**2).sum(axis=1)).sum())


def route_feature(result: MissionResult, grid: Grid, towers: Towers) -> dict[str, Any]:
    """One Feature: a 3D LineString ``[lon, lat, altitude m above ground]`` through the visited cells."""
    props: dict[str, Any] = {"mission": result.mission.name, "status": result.status, **(result.risk or {})}
    route = result.route
    if route is None:
        props.update(
            reason=result.reason,
            dependability=0.0,
            log10_dependability=None,
            cost=None,
            weighted_cost=None,
            ground_safeness=None,
            link_reliability=None,
            handover_success=None,
            handovers=None,
            length_m=None,
            towers=[],
        )
        return {"type": "Feature", "geometry": None, "properties": props}
    x, y = grid.centre_of(route.cells[:, 0], route.cells[:, 1])
    lon, lat = grid.to_lonlat(x, y)
    alt = grid.altitude_of(route.cells[:, 2])
    coords = [
        [round(float(a), 7), round(float(b), 7), round(float(c), 2)] for a, b, c in zip(lon, lat, alt, strict=True)
    ]
    tower_ids = towers.table["tower_id"].to_numpy()[route.towers].tolist()
    props.update(
        dependability=route.dependability,
        log10_dependability=-route.cost / math.log(10.0),  # exact where the product underflows to 0
        cost=route.cost,
        weighted_cost=route.weighted_cost,
        ground_safeness=route.ground_safeness,
        link_reliability=route.link_reliability,
        handover_success=route.handover_success,
        handovers=route.handovers,
        length_m=round(route_length(grid, route.cells), 2),
        towers=tower_ids,
        cells=route.cells.tolist(),
    )
    return {"type": "Feature", "geometry": {"type": "LineString", "coordinates": coords}, "properties": props}


def routes_geojson(results: list[MissionResult], grid: Grid, towers: Towers) -> dict[str, Any]:
    """FeatureCollection with one Feature per mission."""
    return {"type": "FeatureCollection", "features": [route_feature(r, grid, towers) for r in results]}


def towers_geojson(towers: Towers, grid: Grid) -> dict[str, Any]:
    """FeatureCollection with one Point per tower, at the centre of its ground cell."""
    features = []
    inside = grid.contains(towers.col, towers.row)
    for rec, in_box in zip(towers.table.itertuples(index=False), inside, strict=True):
        features.append(
            {
                "type": "Feature",
                "geometry": {"type": "Point", "coordinates": [round(rec.lon, 7), round(rec.lat, 7)]},
                "properties": {
                    "tower_id": int(rec.tower_id),
                    "col": int(rec.col),
                    "row": int(rec.row),
                    "in_box": bool(in_box),
                    "rows": int(rec.rows),
                    "radio": rec.radio,
                    "operators": list(rec.operators),
                    "source_ids": list(rec.source_ids),
                },
            }
        )
    return {"type": "FeatureCollection", "features": features}


def write_geojson(path: Path, collection: dict[str, Any]) -> None:
    """Write a FeatureCollection as UTF-8 JSON."""
    path.write_text(json.dumps(collection, indent=1, allow_nan=False) + "\n", encoding="utf-8")
