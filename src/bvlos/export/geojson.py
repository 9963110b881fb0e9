"""GeoJSON (RFC 7946) FeatureCollections of routes and towers, WGS 84, for QGIS.

Vertical frames
    Over flat ground (no ``[terrain]``, the flown lines' ``ground_amsl`` None) the third coordinate is the
    altitude in metres above the ground, and each collection says so in the foreign member ``altitude``
    ([`ALTITUDE_NOTE`][bvlos.export.geojson.ALTITUDE_NOTE]). With a DEM it is the height above the WGS 84
    ellipsoid, as RFC 7946 defines it: the altitude above mean sea level (EGM96) plus the EGM96 geoid undulation at
    the position ([`bvlos.datums.to_ellipsoidal`][bvlos.datums.to_ellipsoidal]); the properties
    ``altitude_agl_m`` and ``altitude_amsl_m`` give the other two heights of every position, and the foreign
    members ``altitude`` ([`ELLIPSOIDAL_NOTE`][bvlos.export.geojson.ELLIPSOIDAL_NOTE]) and ``vertical_frame``
    ([`VERTICAL_FRAME`][bvlos.export.geojson.VERTICAL_FRAME]) name the datums and the geoid grid.
"""

from __future__ import annotations

import json
import math
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from bvlos.config.parameters import DroneProfile
from bvlos.datums import AMSL_DATUM, DATUM_GRIDS, to_ellipsoidal
from bvlos.export.timeline import time_properties
from bvlos.grid import Grid
from bvlos.ingest.towers import Towers
from bvlos.plan.flight import LEG_KINDS, FlownLine
from bvlos.plan.results import MissionResult

#: Foreign member of every FeatureCollection bvlos writes: what the third coordinate means.
ALTITUDE_NOTE = (
    "the third coordinate is the altitude in metres above the ground (the box is taken as flat), "
    "not above the WGS 84 ellipsoid as RFC 7946 defines it"
)

#: The foreign member ``altitude`` of a collection written with a DEM.
ELLIPSOIDAL_NOTE = (
    "the third coordinate is the height in metres above the WGS 84 ellipsoid (RFC 7946): the altitude above mean "
    f"sea level (EGM96) plus the EGM96 geoid undulation (grid {DATUM_GRIDS[AMSL_DATUM]}); the properties "
    "altitude_agl_m (above the ground under the position) and altitude_amsl_m (EGM96) give the other two heights"
)

#: The foreign member ``vertical_frame`` of a collection written with a DEM (none over flat ground).
VERTICAL_FRAME: dict[str, str] = {
    "coordinates": "WGS 84 ellipsoidal height",
    "units": "m",
    "amsl_datum": "EGM96",
    "geoid_grid": str(DATUM_GRIDS[AMSL_DATUM]),
}

#: The figures of a route: null in the Feature of a mission without one. The cell path's keep the paper's names
#: (``dependability``, ``ground_safeness``, ``link_reliability``, ``handover_success``, ``handovers``); the flown
#: line's are ``flown_*`` (docs/outputs.md, "Names").
ROUTE_FIGURES = (
    "dependability", "log10_dependability", "cost", "weighted_cost", "ground_safeness", "link_reliability",
    "handover_success", "handovers", "flown_dependability", "log10_flown_dependability", "flown_ground_safeness",
    "flown_link_reliability", "log10_flown_link_reliability", "flown_handover_success", "flown_handovers",
    "length_m", "climb_m", "descent_m", "flight_time_s", "n_waypoints", "lowest_cruise_altitude_m",
    "home_altitude_m", "obstacles_under", "guessed_height_share",
)  # fmt: skip
_EMPTY = dict.fromkeys(ROUTE_FIGURES)


def _r(value: float, digits: int = 2) -> float | None:
    return None if not math.isfinite(value) else round(float(value), digits)


def straight_line_m(result: MissionResult, grid: Grid) -> float:
    """2D distance in metres between the mission's start and goal points."""
    (x0, x1), (y0, y1) = grid.from_lonlat([result.mission.start[0], result.mission.goal[0]],
                                          [result.mission.start[1], result.mission.goal[1]])  # fmt: skip
    return float(math.hypot(float(x1 - x0), float(y1 - y0)))


def on_terrain(lines: list[FlownLine | None]) -> bool:
    """Whether the flown lines stand on a DEM (each has ``ground_amsl``); False over flat ground or with no line.

    Raises
    ------
    ValueError
        Some lines have ``ground_amsl`` and others not: one file cannot hold two vertical frames.
    """
    known = [line.ground_amsl is not None for line in lines if line is not None]
    if any(known) and not all(known):
        raise ValueError(
            f"{known.count(False)} of {len(known)} flown lines have no ground_amsl; a file of flown lines is "
            "written in one vertical frame: give every line its ground (a DEM) or none"
        )
    return bool(known) and all(known)


def ellipsoidal_heights(
    amsl: NDArray[np.float64], lon: NDArray[np.float64], lat: NDArray[np.float64]
) -> NDArray[np.float64]:
    """float64 (k,): heights above the WGS 84 ellipsoid, metres, of ``amsl`` (m, EGM96) at WGS 84 ``lon``, ``lat``."""
    return to_ellipsoidal(AMSL_DATUM, lon, lat, amsl)


def line_positions(line: FlownLine, grid: Grid) -> tuple[list[list[float]], NDArray[np.float64] | None]:
    """The positions ``[lon, lat, third]`` of a flown line (1e-7°, 1 cm) and its altitudes AMSL (None over flat ground).

    The third coordinate is the altitude above ground over flat ground, else the height above the WGS 84
    ellipsoid (module docstring).
    """
    lon, lat = grid.to_lonlat(line.points[:, 0], line.points[:, 1])
    lon, lat = np.atleast_1d(np.asarray(lon, dtype=float)), np.atleast_1d(np.asarray(lat, dtype=float))
    amsl = line.amsl
    third = line.points[:, 2] if amsl is None else ellipsoidal_heights(amsl, lon, lat)
    coords = [
        [round(float(a), 7), round(float(b), 7), round(float(c), 2)] for a, b, c in zip(lon, lat, third, strict=True)
    ]
    return coords, amsl


def heights_properties(line: FlownLine, amsl: NDArray[np.float64] | None, at: slice | int) -> dict[str, Any]:
    """``altitude_agl_m`` and ``altitude_amsl_m`` of the positions ``at`` of a line (lists for a slice), rounded to
    1 cm; nothing over flat ground (``amsl`` None)."""
    if amsl is None:
        return {}
    agl, up = line.points[at, 2], amsl[at]
    if isinstance(at, slice):
        return {
            "altitude_agl_m": [round(float(v), 2) for v in agl],
            "altitude_amsl_m": [round(float(v), 2) for v in up],
        }
    return {"altitude_agl_m": round(float(agl), 2), "altitude_amsl_m": round(float(up), 2)}


def collection(features: list[dict[str, Any]], *, terrain: bool) -> dict[str, Any]:
    """A FeatureCollection of flown lines' features with the foreign members of its vertical frame."""
    if terrain:
        return {"type": "FeatureCollection", "altitude": ELLIPSOIDAL_NOTE, "vertical_frame": dict(VERTICAL_FRAME),
                "features": features}  # fmt: skip
    return {"type": "FeatureCollection", "altitude": ALTITUDE_NOTE, "features": features}


def search_properties(result: MissionResult) -> dict[str, Any]:
    """How the route was searched ([`SearchReport`][bvlos.plan.results.SearchReport]): ``search`` (``astar``,
    ``dijkstra`` or ``corridor``), ``settled_vertices`` and, in a corridor, ``corridor_m``, ``corridor_widened``,
    ``corridor_tiles``, ``corridor_edge_cells``, ``corridor_window`` (xmin, ymin, xmax, ymax in the area's CRS) and
    ``search_note``; nothing when the mission was not searched."""
    report = result.search
    if report is None:
        return {}
    props: dict[str, Any] = {"search": report.method, "settled_vertices": report.settled}
    if report.method == "corridor":
        props.update(
            corridor_m=report.corridor_m, corridor_widened=report.widened, corridor_tiles=len(report.tiles),
            corridor_edge_cells=report.edge_cells,
            corridor_window=None if report.window is None else [round(v, 3) for v in report.window],
            search_note=(
                f"found by A* within a corridor of {report.corridor_m:.0f} m either side of a coarse route "
                f"({len(report.tiles)} tiles, widened {report.widened} time(s)): the least cost within the corridor, "
                "not proven the least over the whole box"
                + (
                    f"; the route still comes within 2 cells of the corridor's edge in {report.edge_cells} cells, "
                    "so a wider corridor may hold a cheaper one"
                    if report.edge_cells
                    else ""
                )
            ),
        )  # fmt: skip
    return props


def route_feature(
    result: MissionResult, grid: Grid, towers: Towers, drone: DroneProfile, *, time_buffer_s: float = 0.0
) -> dict[str, Any]:
    """One Feature: the flown line as a 3D LineString ``[lon, lat, altitude]``, one position per point
    (waypoints and tower split points), and the route's report, its time included
    ([`time_properties`][bvlos.export.timeline.time_properties]; ``time_buffer_s``: ``[flight] zone_time_buffer_s``).

    The altitude is metres above ground over flat ground; with a DEM (the line's ``ground_amsl``) the height
    above the WGS 84 ellipsoid, with the properties ``altitude_agl_m`` and ``altitude_amsl_m`` (one per
    position; module docstring)."""
    props: dict[str, Any] = {
        "mission": result.mission.name,
        "status": result.status,
        "reason": result.reason,
        **(result.risk or {}),
        **time_properties(result, time_buffer_s),
        **search_properties(result),
    }
    route, line = result.route, result.flown
    if route is None or line is None:
        props.update(_EMPTY, straight_line_m=_r(straight_line_m(result, grid)), **(result.sinr or {}), towers=[],
                     cells=[])  # fmt: skip
        return {"type": "Feature", "geometry": None, "properties": props}
    coords, amsl = line_positions(line, grid)
    ids = towers.table["tower_id"].to_numpy()
    climb, descent = line.cruise_climb_descent_m()
    flown = line.cost
    props.update(
        dependability=route.dependability,
        log10_dependability=-route.cost / math.log(10.0),  # exact where the product underflows to 0
        cost=route.cost,
        weighted_cost=route.weighted_cost,
        ground_safeness=route.ground_safeness,
        link_reliability=route.link_reliability,
        handover_success=route.handover_success,
        handovers=route.handovers,
        flown_dependability=flown.dependability,
        log10_flown_dependability=-flown.cost / math.log(10.0),
        flown_ground_safeness=flown.ground_safeness,
        flown_link_reliability=flown.link_reliability,
        log10_flown_link_reliability=flown.log10_link_reliability,
        flown_handover_success=flown.handover_success,
        flown_handovers=flown.handovers,
        length_m=_r(line.length_m),
        straight_line_m=_r(straight_line_m(result, grid)),
        climb_m=_r(climb),
        descent_m=_r(descent),
        flight_time_s=_r(line.flight_time_s(drone.cruise_speed_mps, drone.climb_speed_mps, drone.descent_speed_mps), 1),
        n_waypoints=line.n_waypoints,
        lowest_cruise_altitude_m=_r(line.lowest_cruise_altitude_m),
        home_altitude_m=_r(line.home_altitude_m),
        obstacles_under=None if result.guessed_heights is None else result.guessed_heights[0],
        guessed_height_share=None if result.guessed_heights is None else _r(result.guessed_share or 0.0, 3),
        **(result.sinr or {}),  # the 3GPP model's SINR figures (bvlos.plan.legs.SINR_FIGURES); none under the others
        towers=ids[line.leg_tower].tolist(),
        leg_kinds=[LEG_KINDS[k] for k in line.leg_kind],
        waypoint=line.waypoint.astype(int).tolist(),  # 1/0: GDAL reads a list of booleans, but pyogrio fails on it
        # the route's, then its plan's (a paper-preset plan's take-off and landing: the status is the route's alone)
        violations=[str(v) for v in (*result.violations, *result.plan_violations)],
        cells=route.cells.tolist(),
        cell_towers=ids[route.towers].tolist(),
        **heights_properties(line, amsl, slice(None)),
    )
    return {"type": "Feature", "geometry": {"type": "LineString", "coordinates": coords}, "properties": props}


def routes_geojson(
    results: list[MissionResult], grid: Grid, towers: Towers, drone: DroneProfile, *, time_buffer_s: float = 0.0
) -> dict[str, Any]:
    """FeatureCollection with one Feature per mission, in the vertical frame of the flown lines (module
    docstring)."""
    terrain = on_terrain([r.flown for r in results])
    features = [route_feature(r, grid, towers, drone, time_buffer_s=time_buffer_s) for r in results]
    return collection(features, terrain=terrain)


def towers_geojson(towers: Towers, grid: Grid) -> dict[str, Any]:
    """FeatureCollection with one Point per tower, at the centre of its ground cell."""
    table = towers.table
    inside = grid.contains(towers.col, towers.row).tolist()
    lon = [round(v, 7) for v in table["lon"].to_numpy(dtype=float).tolist()]
    lat = [round(v, 7) for v in table["lat"].to_numpy(dtype=float).tolist()]
    names = ("tower_id", "col", "row", "rows", "radio", "operators", "source_ids")
    columns = {name: table[name].tolist() for name in names}
    sites = _site_columns(table)
    features = []
    for k, in_box in enumerate(inside):
        features.append(
            {
                "type": "Feature",
                "geometry": {"type": "Point", "coordinates": [lon[k], lat[k]]},
                "properties": {
                    "tower_id": int(columns["tower_id"][k]),
                    "col": int(columns["col"][k]),
                    "row": int(columns["row"][k]),
                    "in_box": bool(in_box),
                    "rows": int(columns["rows"][k]),
                    "radio": columns["radio"][k],
                    "operators": list(columns["operators"][k]),
                    "source_ids": list(columns["source_ids"][k]),
                    **{name: values[k] for name, values in sites.items()},
                },
            }
        )
    return {"type": "FeatureCollection", "features": features}


def _site_columns(table: Any) -> dict[str, list[Any]]:
    """The towers' carrier and antenna properties, one list per property (a table without them, from before they
    existed, gives none); unknown values are null."""
    if "carrier" not in table:
        return {}

    def numbers(name: str) -> list[float | None]:
        return [round(v, 3) if math.isfinite(v) else None for v in table[name].to_numpy(dtype=float).tolist()]

    return {
        "carrier": [int(c) for c in table["carrier"].tolist()],
        "carrier_name": [name or None for name in table["carrier_name"].tolist()],
        "azimuths_deg": [[round(float(a), 3) for a in azimuths] for azimuths in table["azimuths_deg"].tolist()],
        "downtilt_deg": numbers("downtilt_deg"),
        "height_m": numbers("height_m"),
        "power_dbm": numbers("power_dbm"),
    }


def write_geojson(path: Path, collection: dict[str, Any]) -> None:
    """Write a FeatureCollection as UTF-8 JSON, one feature per line (as GDAL writes GeoJSON: readable and
    diffable line by line). Each feature is encoded by `json`'s C encoder, which an indented dump does
    not use (several times faster than an indented dump)."""
    head = [f"{json.dumps(k)}: {json.dumps(v, allow_nan=False)}" for k, v in collection.items() if k != "features"]
    features = [json.dumps(f, allow_nan=False) for f in collection.get("features", [])]
    body = ",\n".join(features)
    text = "{" + "".join(h + ", " for h in head) + '"features": [' + (f"\n{body}\n" if features else "") + "]}\n"
    path.write_text(text, encoding="utf-8")
