"""Routes for ground-control software: QGroundControl ``.plan`` files, MAVLink WPL 110 waypoint
lists and KML.

A route's waypoints are its turning points: the visited cell centres where the direction of
flight changes, plus the start and the goal (cells in a straight run add nothing for an
autopilot flying straight lines between waypoints). Altitudes are metres above the take-off
point (MAVLink frame 3, ``MAV_FRAME_GLOBAL_RELATIVE_ALT``; KML ``relativeToGround``): the box is
flat, so above ground is above home. The ``.plan`` geofence holds the no-fly zones that block
from the ground to the ceiling as exclusion polygons. There is no land or return-to-launch item:
add the one the operation needs in QGroundControl.
"""

from __future__ import annotations

import json
import re
from pathlib import Path
from typing import Any
from xml.sax.saxutils import escape

import geopandas as gpd
import numpy as np
import shapely
from numpy.typing import NDArray

from bvlos.export.outdir import unique_stems
from bvlos.grid import Grid
from bvlos.pipeline.missions import MissionResult
from bvlos.plan.route import Route

#: MAVLink commands and frames used.
MAV_CMD_NAV_WAYPOINT, MAV_CMD_NAV_TAKEOFF = 16, 22
MAV_FRAME_GLOBAL, MAV_FRAME_GLOBAL_RELATIVE_ALT = 0, 3
#: QGroundControl firmware and vehicle types: PX4, multirotor.
FIRMWARE_PX4, VEHICLE_MULTIROTOR = 12, 2


def file_stem(name: str) -> str:
    """A file-name-safe form of a mission name."""
    return re.sub(r"[^A-Za-z0-9._-]+", "_", name).strip("_") or "mission"


def turning_points(cells: NDArray[np.int64]) -> NDArray[np.int64]:
    """Indices of the cells where the step direction changes, with the first and the last, shape (k,)."""
    if len(cells) <= 2:
        return np.arange(len(cells))
    steps = np.diff(cells, axis=0)
    turns = np.flatnonzero((steps[1:] != steps[:-1]).any(axis=1)) + 1
    return np.concatenate([[0], turns, [len(cells) - 1]])


def route_waypoints(route: Route, grid: Grid) -> NDArray[np.float64]:
    """(k, 3) array of ``lon, lat, altitude m above ground`` at the route's turning points."""
    cells = route.cells[turning_points(route.cells)]
    x, y = grid.centre_of(cells[:, 0], cells[:, 1])
    lon, lat = grid.to_lonlat(x, y)
    return np.column_stack([lon, lat, grid.altitude_of(cells[:, 2])])


def _item(seq: int, command: int, lat: float, lon: float, alt: float, param1: float = 0.0) -> dict[str, Any]:
    return {
        "type": "SimpleItem", "autoContinue": True, "command": command, "doJumpId": seq,
        "frame": MAV_FRAME_GLOBAL_RELATIVE_ALT, "params": [param1, 0, 0, None, round(lat, 8), round(lon, 8), alt],
        "AMSLAltAboveTerrain": None, "Altitude": alt, "AltitudeMode": 1,
    }  # fmt: skip


def qgc_plan(
    route: Route, grid: Grid, cruise_speed_mps: float, fence: list[shapely.Polygon] | None = None
) -> dict[str, Any]:
    """A QGroundControl ``.plan`` (JSON): take-off at the start, then a waypoint at each turning point.

    ``fence`` polygons (WGS 84) become exclusion polygons of the geofence.
    """
    points = route_waypoints(route, grid)
    lon0, lat0, alt0 = points[0]
    items = [_item(1, MAV_CMD_NAV_TAKEOFF, lat0, lon0, float(alt0))]
    items += [_item(i + 2, MAV_CMD_NAV_WAYPOINT, lat, lon, float(alt)) for i, (lon, lat, alt) in enumerate(points[1:])]
    polygons = [
        {"inclusion": False, "version": 1,
         "polygon": [[round(lat, 8), round(lon, 8)] for lon, lat in list(p.exterior.coords)[:-1]]}
        for p in fence or []
    ]  # fmt: skip
    return {
        "fileType": "Plan", "version": 1, "groundStation": "QGroundControl",
        "mission": {
            "version": 2, "firmwareType": FIRMWARE_PX4, "vehicleType": VEHICLE_MULTIROTOR,
            "cruiseSpeed": cruise_speed_mps, "hoverSpeed": cruise_speed_mps / 2,
            "plannedHomePosition": [round(float(lat0), 8), round(float(lon0), 8), 0], "items": items,
        },
        "geoFence": {"version": 2, "polygons": polygons, "circles": []},
        "rallyPoints": {"version": 2, "points": []},
    }  # fmt: skip


def wpl_text(route: Route, grid: Grid) -> str:
    """MAVLink ``QGC WPL 110`` text: row 0 is home (the start, on the ground), then take-off and waypoints."""
    points = route_waypoints(route, grid)
    lon0, lat0, alt0 = points[0]
    rows = [(0, 1, MAV_FRAME_GLOBAL, MAV_CMD_NAV_WAYPOINT, lat0, lon0, 0.0),
            (1, 0, MAV_FRAME_GLOBAL_RELATIVE_ALT, MAV_CMD_NAV_TAKEOFF, lat0, lon0, alt0)]  # fmt: skip
    rows += [(i + 2, 0, MAV_FRAME_GLOBAL_RELATIVE_ALT, MAV_CMD_NAV_WAYPOINT, lat, lon, alt)
             for i, (lon, lat, alt) in enumerate(points[1:])]  # fmt: skip
    lines = ["QGC WPL 110"]
    for index, current, frame, command, lat, lon, alt in rows:
        lines.append("\t".join(map(str, [index, current, frame, command, 0, 0, 0, 0,
                                         f"{lat:.8f}", f"{lon:.8f}", f"{alt:.2f}", 1])))  # fmt: skip
    return "\n".join(lines) + "\n"


def kml_document(results: list[MissionResult], grid: Grid) -> str:
    """KML with one ``LineString`` (``relativeToGround``) per mission that has a route."""
    marks = []
    for r in results:
        if r.route is None:
            continue
        points = route_waypoints(r.route, grid)
        coords = " ".join(f"{lon:.8f},{lat:.8f},{alt:.2f}" for lon, lat, alt in points)
        marks.append(
            f"<Placemark><name>{escape(r.mission.name)}</name>"
            f"<description>dependability {r.route.dependability:.6g}, {r.route.handovers} handover(s)</description>"
            f"<LineString><altitudeMode>relativeToGround</altitudeMode><coordinates>{coords}</coordinates>"
            "</LineString></Placemark>"
        )
    return ('<?xml version="1.0" encoding="UTF-8"?>\n<kml xmlns="http://www.opengis.net/kml/2.2"><Document>'
            + "".join(marks) + "</Document></kml>\n")  # fmt: skip


def fence_polygons(zones: gpd.GeoDataFrame | None, grid: Grid) -> list[shapely.Polygon]:
    """The parts inside the box (WGS 84) of the zones that block every level, for a 2D geofence.

    Zones with vertical limits inside the flight band (e.g. blocked only above 50 m) are left out:
    an exclusion polygon would forbid all heights.
    """
    if zones is None or zones.empty:
        return []
    ceiling = (grid.levels + 0.5) * grid.cell_size
    lower = zones["lower_m"].to_numpy(float) if "lower_m" in zones else np.full(len(zones), np.nan)
    upper = zones["upper_m"].to_numpy(float) if "upper_m" in zones else np.full(len(zones), np.nan)
    blocks = zones["blocks"].fillna(True).to_numpy(bool) if "blocks" in zones else np.ones(len(zones), bool)
    full = blocks & ~(lower > 0.5 * grid.cell_size) & ~(upper < ceiling)
    clipped = zones[full].to_crs("EPSG:4326").geometry.intersection(shapely.box(*grid.bbox_wgs84()))
    parts = shapely.get_parts(clipped[~clipped.is_empty].to_numpy())
    return [p for p in parts if isinstance(p, shapely.Polygon) and not p.is_empty]


def write_ground_control(
    folder: Path, results: list[MissionResult], grid: Grid, cruise_speed_mps: float,
    fence: list[shapely.Polygon] | None = None,
) -> None:  # fmt: skip
    """Write ``<mission>.plan`` and ``<mission>.waypoints`` for every routed mission, and ``routes.kml``."""
    folder.mkdir(parents=True, exist_ok=True)
    stems = unique_stems(r.mission.name for r in results)  # safe at any length, distinct
    for r in results:
        if r.route is None:
            continue
        stem = stems[r.mission.name]
        plan = qgc_plan(r.route, grid, cruise_speed_mps, fence)
        (folder / f"{stem}.plan").write_text(json.dumps(plan, indent=1) + "\n", encoding="utf-8")
        (folder / f"{stem}.waypoints").write_text(wpl_text(r.route, grid), encoding="utf-8")
    (folder / "routes.kml").write_text(kml_document(results, grid), encoding="utf-8")
