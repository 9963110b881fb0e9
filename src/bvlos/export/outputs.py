"""Write everything an :class:`~bvlos.pipeline.area_plan.AreaPlan` holds into one output folder.

Layout of ``out_dir``::

    routes.geojson          one 3D LineString per routed mission (RFC 7946)
    towers.geojson          the towers serving the box
    layers/*.tif            obstacles, nofly, nofly_levels, population, risk, free, coverage, coverage_towers
    plans/<mission>.plan    QGroundControl plans, <mission>.waypoints (MAVLink WPL 110), routes.kml

Every file is written into a temporary folder beside ``out_dir`` first, so bad input leaves the
folder as it was.
"""

from __future__ import annotations

import shutil
import tempfile
from pathlib import Path

import numpy as np

from bvlos.export.geojson import routes_geojson, towers_geojson, write_geojson
from bvlos.export.geotiff import write_layer
from bvlos.export.groundcontrol import fence_polygons, write_ground_control
from bvlos.pipeline.area_plan import AreaPlan


def write_layers(folder: Path, plan: AreaPlan) -> None:
    """Every layer of the plan as a GeoTIFF in ``folder``, one band per level for the 3D ones."""
    grid, layers = plan.grid, plan.layers
    folder.mkdir(parents=True, exist_ok=True)
    levels = [f"level {z}: {z * grid.cell_size:g} m" for z in range(1, grid.levels + 1)]
    write_layer(folder / "obstacles.tif", layers.obstacles.astype(np.float32), grid)
    write_layer(folder / "nofly.tif", np.asarray(layers.nofly.any(axis=0), dtype=np.uint8), grid)
    write_layer(folder / "nofly_levels.tif", layers.nofly.astype(np.uint8), grid, descriptions=levels)
    write_layer(folder / "population.tif", layers.population.astype(np.float32), grid)
    write_layer(folder / "risk.tif", layers.risk.astype(np.float32), grid, descriptions=levels)
    write_layer(folder / "free.tif", layers.free.astype(np.uint8), grid, descriptions=levels)
    write_layer(folder / "coverage.tif", plan.coverage.link, grid, descriptions=levels)
    write_layer(folder / "coverage_towers.tif", plan.coverage.towers, grid, descriptions=levels)


def write_outputs(plan: AreaPlan, out_dir: str | Path) -> list[Path]:
    """Write every output of ``plan`` into ``out_dir``; returns the files written.

    Files are written into a temporary folder beside ``out_dir``, then moved in place.
    """
    out = Path(out_dir)
    grid, area = plan.grid, plan.area
    results = list(plan.results)
    out.parent.mkdir(parents=True, exist_ok=True)
    with tempfile.TemporaryDirectory(prefix=f".{out.name}-", dir=out.parent) as tmp_name:
        tmp = Path(tmp_name)
        write_layers(tmp / "layers", plan)
        write_geojson(tmp / "routes.geojson", routes_geojson(results, grid, plan.towers))
        write_geojson(tmp / "towers.geojson", towers_geojson(plan.towers, grid))
        fence = fence_polygons(plan.inputs.zones, grid)
        write_ground_control(tmp / "plans", results, grid, area.drone.cruise_speed_mps, fence)
        written = []
        for f in sorted(p for p in tmp.rglob("*") if p.is_file()):
            dest = out / f.relative_to(tmp)
            dest.parent.mkdir(parents=True, exist_ok=True)
            shutil.move(f, dest)
            written.append(dest)
    return written
