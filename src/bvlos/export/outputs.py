"""Write everything an :class:`~bvlos.pipeline.area_plan.AreaPlan` holds into one output folder.

Layout of ``out_dir``::

    routes.geojson          one 3D LineString per routed mission (RFC 7946)
    towers.geojson          the towers serving the box
    layers/*.tif            obstacles, nofly, nofly_levels, population, risk, free, coverage, coverage_towers,
                            risk_rate (with [risk])
    plans/<mission>.plan    QGroundControl plans of the ok routes, <mission>.waypoints (MAVLink WPL 110), routes.kml
    *.qml, project.qgs      QGIS styles next to each layer, and a project that opens them all
    .bvlos-output           the marker of a bvlos run (a folder without it is never replaced)

The run is built beside ``out_dir`` and swapped in whole (:mod:`bvlos.export.outdir`).
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from bvlos.export.geojson import routes_geojson, towers_geojson, write_geojson
from bvlos.export.geotiff import write_layer
from bvlos.export.groundcontrol import fence_zones, write_ground_control
from bvlos.export.outdir import MARKER, fault_point, staged_output, terminate_as_interrupt
from bvlos.export.qgis import write_qgis
from bvlos.pipeline.area_plan import AreaPlan

#: What output folders of bvlos before the run marker held: such a folder may be replaced.
LEGACY_NAMES = frozenset({"layers", "plans", "routes.geojson", "towers.geojson"})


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
    if layers.risk_rate is not None:  # [risk]: expected fatalities per flight hour over each cube
        rate_bands = [f"{d}, fatalities per flight hour" for d in levels]
        write_layer(folder / "risk_rate.tif", layers.risk_rate.astype(np.float32), grid, descriptions=rate_bands,
                    units="fatalities per flight hour")  # fmt: skip
    write_layer(folder / "coverage.tif", plan.coverage.link, grid, descriptions=levels)
    write_layer(folder / "coverage_towers.tif", plan.coverage.towers, grid, descriptions=levels)


def write_outputs(plan: AreaPlan, out_dir: str | Path) -> list[Path]:
    """Write every output of ``plan`` into ``out_dir``; returns the files written.

    The whole run is built in a sibling folder and swapped in under a lock
    (:func:`bvlos.export.outdir.staged_output`): ``out_dir`` always holds one complete run, the
    previous one or this one, and nothing of a previous run survives (no stale plans). SIGTERM
    interrupts like Ctrl-C, and the staging folder is removed.

    Raises
    ------
    InputError
        ``out_dir`` is a file, lies under a file, cannot be written, or another run holds it.
    """
    out = Path(out_dir)
    grid, area = plan.grid, plan.area
    results = list(plan.results)
    with terminate_as_interrupt(), staged_output(out, legacy_names=LEGACY_NAMES) as tmp:
        write_layers(tmp / "layers", plan)
        fault_point("writing")
        write_geojson(tmp / "routes.geojson", routes_geojson(results, grid, plan.towers, area.drone))
        write_geojson(tmp / "towers.geojson", towers_geojson(plan.towers, grid))
        flight = area.flight
        zones = fence_zones(plan.inputs.zones, grid, zone_buffer_m=flight.zone_buffer_m, margin_m=flight.fence_margin_m)
        write_ground_control(tmp / "plans", results, grid, area.drone, flight, zones)
        write_qgis(tmp, grid, mission_names=[m.name for m in area.missions], title=area.name)
    return sorted(p for p in out.resolve().rglob("*") if p.is_file() and p.name != MARKER)
