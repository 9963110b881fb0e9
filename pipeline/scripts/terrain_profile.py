"""Routes of a written area against the real terrain: how a flat-ground route flies over the hills.

    python pipeline/scripts/terrain_profile.py AREA_FILE OUT_DIR

For each route of ``OUT_DIR/routes.geojson`` (planned over terrain: its ``altitude_amsl_m`` per position, as the
``.plan`` flies them, absolute; planned over flat ground: altitudes in metres above the take-off point's ground, as
that ``.plan`` flies them relative to home), the line is sampled every 5 m of ground track and compared with the
terrain of the area's ``[terrain]`` DEMs (bilinear between the DEM's nodes, in metres AMSL): the cruise length,
the metres flown below the terrain, the deepest point, and the terrain under the route. Prints one JSON object.
"""

from __future__ import annotations

import json
import sys
from pathlib import Path

import numpy as np
from pyproj import Transformer
from scipy.interpolate import RegularGridInterpolator

import bvlos
from bvlos.datums import AMSL_DATUM, convert_heights, use_geoid_grids
from bvlos.io.terrain import read_dem

STEP_M = 5.0


def ground_sampler(area: bvlos.Area):
    """A function (lon, lat) -> terrain in m AMSL, bilinear between the nodes of the first DEM covering a point."""
    if area.terrain is None:
        raise SystemExit(f"{area.path}: no [terrain]: nothing to compare the routes with")
    if area.terrain.geoid_grids is not None:
        use_geoid_grids(area.terrain.geoid_grids)
    window = area.grid.bbox_wgs84(500.0)
    samplers = []
    for source in area.terrain.dems:
        dem = read_dem(source.path, crs=source.crs, window_lonlat=window)
        rows, cols = dem.heights.shape
        xs, _ = dem.transform * (np.arange(cols) + 0.5, np.full(cols, 0.5))  # node centres (a north-up DEM)
        _, ys = dem.transform * (np.full(rows, 0.5), np.arange(rows) + 0.5)
        order = np.argsort(ys)
        to_dem = Transformer.from_crs("EPSG:4326", dem.crs, always_xy=True)
        heights = dem.heights[order]
        if source.datum != AMSL_DATUM:
            to_ll = Transformer.from_crs(dem.crs, "EPSG:4326", always_xy=True)
            lon, lat = to_ll.transform(*np.meshgrid(xs, ys[order]))
            heights = convert_heights(heights, lon, lat, source.datum, AMSL_DATUM)
        interp = RegularGridInterpolator((ys[order], xs), heights, bounds_error=False, fill_value=np.nan)
        samplers.append((to_dem, interp))

    def ground(lon, lat):
        out = np.full(np.shape(lon), np.nan)
        for to_dem, interp in samplers:
            todo = np.isnan(out)
            x, y = to_dem.transform(lon[todo], lat[todo])
            out[todo] = interp(np.column_stack([y, x]))
        return out

    return ground


def profile(area: bvlos.Area, coords: list[list[float]], ground, amsl: list[float] | None = None) -> dict[str, float]:
    to_grid = Transformer.from_crs("EPSG:4326", area.grid.crs, always_xy=True)
    to_ll = Transformer.from_crs(area.grid.crs, "EPSG:4326", always_xy=True)
    pts = np.array(coords, dtype=float)
    x, y = to_grid.transform(pts[:, 0], pts[:, 1])
    home = float(ground(pts[:1, 0], pts[:1, 1])[0])
    if amsl is not None:  # absolute altitudes: measured from 0 m AMSL, not from the home ground
        pts[:, 2], home = np.asarray(amsl, dtype=float), 0.0
    xs, ys, zs = [], [], []
    for i in range(len(pts) - 1):
        d = float(np.hypot(x[i + 1] - x[i], y[i + 1] - y[i]))
        if d == 0:  # a vertical leg (take-off, landing): no ground track
            continue
        k = int(np.ceil(d / STEP_M))
        t = (np.arange(k) + 0.5) / k
        xs.append(x[i] + t * (x[i + 1] - x[i]))
        ys.append(y[i] + t * (y[i + 1] - y[i]))
        zs.append(pts[i, 2] + t * (pts[i + 1, 2] - pts[i, 2]))
    sx, sy, sz = np.concatenate(xs), np.concatenate(ys), np.concatenate(zs)
    step = np.hypot(np.diff(x), np.diff(y)).sum() / sx.size
    lon, lat = to_ll.transform(sx, sy)
    terrain = ground(np.asarray(lon), np.asarray(lat))
    clearance = home + sz - terrain
    climb = np.diff(np.concatenate([[pts[0, 2]], sz]))
    return {
        "home_ground_amsl_m": round(float(ground(pts[:1, 0], pts[:1, 1])[0]), 1),
        "cruise_amsl_m": [round(float((home + sz).min()), 1), round(float((home + sz).max()), 1)],
        "cruise_climb_m": round(float(climb[1:][climb[1:] > 0].sum()), 0),
        "cruise_m": round(float(sx.size * step), 0),
        "below_terrain_m": round(float((clearance < 0).sum() * step), 0),
        "deepest_below_terrain_m": round(float(max(0.0, -clearance.min())), 1),
        "lowest_clearance_m": round(float(clearance.min()), 1),
        "terrain_under_route_amsl_m": [round(float(terrain.min()), 1), round(float(terrain.max()), 1)],
    }


def main(area_file: str, out_dir: str) -> None:
    area = bvlos.read_area(area_file)
    ground = ground_sampler(area)
    routes = json.loads((Path(out_dir) / "routes.geojson").read_text())["features"]
    report = {
        f["properties"]["mission"]: profile(
            area, f["geometry"]["coordinates"], ground, f["properties"].get("altitude_amsl_m")
        )
        for f in routes
        if f["geometry"] is not None
    }
    print(json.dumps(report, indent=1))


if __name__ == "__main__":
    main(*sys.argv[1:3])
