"""The ``bvlos`` command line: ``bvlos route AREA_FILE [--out DIR]``.

Exit status: 0 when every mission has a route, 1 when some have none (outputs still
written), 2 on bad input (one line on stderr, nothing written).
"""

from __future__ import annotations

import argparse
import logging
import shutil
import sys
import tempfile
import time
import warnings
from pathlib import Path

import numpy as np
import shapely

from bvlos import __version__
from bvlos.config.area import Area
from bvlos.errors import BvlosError, DataWarning
from bvlos.export.geojson import routes_geojson, towers_geojson, write_geojson
from bvlos.export.geotiff import write_layer
from bvlos.export.groundcontrol import fence_polygons, write_ground_control
from bvlos.ingest.towers import Towers
from bvlos.io.area import read_area
from bvlos.io.sources import read_inputs
from bvlos.layers import Layers, build_layers, build_towers
from bvlos.model.pairs import coverage_levels, usable_towers_per_cube
from bvlos.plan.graph import DependabilityGraph
from bvlos.plan.mission import MissionResult, plan_missions

log = logging.getLogger("bvlos")


def write_outputs(
    out: Path,
    area: Area,
    layers: Layers,
    towers: Towers,
    graph: DependabilityGraph,
    results: list[MissionResult],
    fence: list[shapely.Polygon] | None = None,
) -> list[Path]:
    """Write every output into a temporary folder beside ``out``, then move the files in place."""
    grid = area.grid
    out.parent.mkdir(parents=True, exist_ok=True)
    with tempfile.TemporaryDirectory(prefix=f".{out.name}-", dir=out.parent) as tmp_name:
        tmp = Path(tmp_name)
        (tmp / "layers").mkdir()
        levels = [f"level {z}: {z * grid.cell_size:g} m" for z in range(1, grid.levels + 1)]
        write_layer(tmp / "layers" / "obstacles.tif", layers.obstacles.astype(np.float32), grid)
        write_layer(tmp / "layers" / "nofly.tif", np.asarray(layers.nofly.any(axis=0), dtype=np.uint8), grid)
        write_layer(tmp / "layers" / "nofly_levels.tif", layers.nofly.astype(np.uint8), grid, descriptions=levels)
        write_layer(tmp / "layers" / "population.tif", layers.population.astype(np.float32), grid)
        write_layer(tmp / "layers" / "risk.tif", layers.risk.astype(np.float32), grid, descriptions=levels)
        write_layer(tmp / "layers" / "free.tif", layers.free.astype(np.uint8), grid, descriptions=levels)
        pair_flat = graph.cells[graph.pair_cell]
        coverage = coverage_levels(grid.shape3d, pair_flat, graph.link)
        write_layer(tmp / "layers" / "coverage.tif", coverage, grid, descriptions=levels)
        counts = usable_towers_per_cube(grid.shape3d, pair_flat)
        write_layer(tmp / "layers" / "coverage_towers.tif", counts, grid, descriptions=levels)
        write_geojson(tmp / "routes.geojson", routes_geojson(results, grid, towers))
        write_geojson(tmp / "towers.geojson", towers_geojson(towers, grid))
        write_ground_control(tmp / "plans", results, grid, area.drone.cruise_speed_mps, fence)
        written = []
        for f in sorted(p for p in tmp.rglob("*") if p.is_file()):
            dest = out / f.relative_to(tmp)
            dest.parent.mkdir(parents=True, exist_ok=True)
            shutil.move(f, dest)
            written.append(dest)
    return written


def route_command(args: argparse.Namespace) -> int:
    t0 = time.perf_counter()
    area = read_area(args.area_file)
    out = Path(args.out) if args.out else Path("build") / area.name
    inputs = read_inputs(area)
    layers = build_layers(area, inputs)
    towers = build_towers(area, inputs)
    graph, results = plan_missions(area, layers, towers)
    write_outputs(out, area, layers, towers, graph, results, fence_polygons(inputs.zones, area.grid))
    for r in results:
        if r.route is not None:
            print(
                f"mission '{r.mission.name}': ok, dependability {r.route.dependability:.6g}, "
                f"{len(r.route.cells)} cells, {r.route.handovers} handover(s)"
            )
        else:
            print(f"mission '{r.mission.name}': no route: {r.reason}")
    log.info("wrote %s in %.1f s", out, time.perf_counter() - t0)
    return 0 if all(r.route is not None for r in results) else 1


def _log_warning(message: Warning | str, category: type[Warning], *args: object, **kwargs: object) -> None:
    """Recoverable data problems (:class:`~bvlos.errors.DataWarning` and others) as one log line each."""
    log.warning("%s", message)


def parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(
        prog="bvlos", description="Plan BVLoS drone routes of maximum dependability from real maps."
    )
    p.add_argument("--version", action="version", version=f"bvlos {__version__}")
    p.add_argument("-v", "--verbose", action="store_true", help="log every stage")
    p.add_argument("-q", "--quiet", action="store_true", help="log only warnings and errors")
    sub = p.add_subparsers(dest="command", required=True)
    route = sub.add_parser("route", help="plan every mission of an area file")
    route.add_argument("area_file", help="area file (TOML), e.g. pipeline/areas/helsinki.toml")
    route.add_argument("--out", help="output folder (default build/<name>/)")
    route.set_defaults(func=route_command)
    return p


def main(argv: list[str] | None = None) -> int:
    args = parser().parse_args(argv)
    level = logging.WARNING if args.quiet else (logging.DEBUG if args.verbose else logging.INFO)
    logging.basicConfig(level=level, format="%(levelname)s %(name)s: %(message)s", stream=sys.stderr)
    try:
        with warnings.catch_warnings():
            # recoverable data problems are logged and counted, never raised, whatever the caller's filters
            warnings.simplefilter("always", DataWarning)
            warnings.showwarning = _log_warning
            return int(args.func(args))
    except BvlosError as exc:
        print(f"bvlos: error: {exc}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print("bvlos: interrupted", file=sys.stderr)
        return 130


if __name__ == "__main__":
    sys.exit(main())
