"""The outputs of a region planned in corridors ([`bvlos.workflow.corridor`][bvlos.workflow.corridor]).

[`write_region_outputs`][bvlos.export.corridors.write_region_outputs] writes one run into the output folder:

- ``corridors/<mission>/``: every output of that mission's fine plan over its window, as
  [`write_outputs`][bvlos.export.outputs.write_outputs] writes an area (routes, plans, QGIS project, manifest); its
  rasters are written in tiles of whole planning tiles ([`output_tile_cells`][bvlos.export.corridors.output_tile_cells]:
  one Cloud-Optimised GeoTIFF per tile of the window that holds more than the layer's fill, and a VRT per layer over
  the window, which QGIS opens as one layer);
- ``routes.geojson``: the routes of every mission in one collection (the features of the missions' own
  ``routes.geojson``, with their ``search`` properties);
- ``summary.csv``: one row per mission (the missions' own rows);
- ``corridors.geojson``: per mission its coarse route, its corridor (the union of its tiles) and its window, in
  WGS 84;
- ``manifest.json``: the region, its tiling, and per mission its folder, window and tiles.
"""

from __future__ import annotations

import csv
import io
import json
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np
import shapely
from pyproj import Transformer

from bvlos.export.outdir import RunKind, staged_output, unique_stems
from bvlos.export.outputs import write_outputs
from bvlos.tiling import Tiling
from bvlos.workflow.corridor import CorridorPlan

#: The manifest's file name.
MANIFEST = "manifest.json"

#: About the side of a corridor's output tile, cells: one 512-cell block of a COG (docs/region.md#region-outputs).
OUTPUT_TILE_CELLS = 512


def output_tile_cells(tiling: Tiling, cells: int | None = None) -> int:
    """The side, in cells, of the tiles a corridor's rasters are written in: the whole planning tiles of ``tiling``
    that come nearest ``cells`` cells (default [`OUTPUT_TILE_CELLS`][bvlos.export.corridors.OUTPUT_TILE_CELLS]; at
    least one tile). A window is a span of planning tiles, so its output tiles, cut from its top-left corner, hold
    whole planning tiles."""
    side = OUTPUT_TILE_CELLS if cells is None else cells
    return tiling.size * max(1, round(side / tiling.size))


def _wgs84(geom: shapely.Geometry, to_lonlat: Transformer) -> dict[str, Any]:
    mapped = shapely.transform(geom, lambda xy: _transform(xy, to_lonlat))
    return shapely.geometry.mapping(mapped)


def _transform(xy: Any, to_lonlat: Transformer) -> Any:
    lon, lat = to_lonlat.transform(xy[:, 0], xy[:, 1])
    return np.column_stack([lon, lat])


def corridors_geojson(plan: CorridorPlan) -> dict[str, Any]:
    """The coarse route, corridor and window of every mission as a WGS 84 FeatureCollection (``kind``: ``coarse_route``,
    ``corridor`` or ``window``)."""
    grid = plan.area.grid
    to_lonlat = Transformer.from_crs(grid.crs, "EPSG:4326", always_xy=True)
    tiling = plan.tiling
    xmin, _, _, ymax = grid.bounds
    ell = grid.cell_size
    features = []
    for corridor, fine in zip(plan.corridors, plan.plans, strict=True):
        name = corridor.mission.name
        boxes = []
        for i, j in corridor.tiles:
            w = tiling.cells(i, j)
            boxes.append(
                shapely.box(xmin + w.col0 * ell, ymax - w.row1 * ell, xmin + w.col1 * ell, ymax - w.row0 * ell)
            )
        shapes = {
            "coarse_route": corridor.coarse_line,
            "corridor": shapely.union_all(boxes),
            "window": shapely.box(*fine.area.grid.bounds),
        }
        for kind, geom in shapes.items():
            props = {"mission": name, "kind": kind, "half_width_m": corridor.half_width_m,
                     "coarse_found": corridor.coarse_found, "tiles": len(corridor.tiles)}  # fmt: skip
            features.append({"type": "Feature", "geometry": _wgs84(geom, to_lonlat), "properties": props})
    return {"type": "FeatureCollection", "features": features}


def write_region_outputs(
    plan: CorridorPlan,
    out_dir: str | Path,
    *,
    progress: Callable[[str, int, int], None] | None = None,
    run: RunKind | None = None,
) -> list[Path]:
    """Write a corridor plan into ``out_dir`` (module docstring) as one run, swapped in whole; returns the files.

    Raises
    ------
    InputError
        as [`write_outputs`][bvlos.export.outputs.write_outputs].
    """
    out = Path(out_dir)
    stems = unique_stems([c.mission.name for c in plan.corridors])
    tile_cells = output_tile_cells(plan.tiling)
    with staged_output(out, run=run or RunKind("route")) as tmp:
        features: list[dict[str, Any]] = []
        rows: list[dict[str, str]] = []
        header: list[str] = []
        missions = []
        for k, (corridor, fine) in enumerate(zip(plan.corridors, plan.plans, strict=True)):
            folder = tmp / "corridors" / stems[corridor.mission.name]
            write_outputs(fine, folder, tile_cells=tile_cells)
            routes = json.loads((folder / "routes.geojson").read_text(encoding="utf-8"))
            features += routes["features"]
            with (folder / "summary.csv").open(encoding="utf-8", newline="") as fh:
                reader = csv.DictReader(fh)
                header = header or list(reader.fieldnames or [])
                rows += list(reader)
            missions.append(
                {"mission": corridor.mission.name, "folder": f"corridors/{stems[corridor.mission.name]}",
                 "window": list(fine.area.grid.bounds), "tiles": [list(t) for t in corridor.tiles],
                 "half_width_m": corridor.half_width_m, "coarse_found": corridor.coarse_found}
            )  # fmt: skip
            if progress is not None:
                progress("write", k + 1, len(plan.plans))
        collection = {"type": "FeatureCollection", "features": features}
        (tmp / "routes.geojson").write_text(json.dumps(collection, allow_nan=False) + "\n", encoding="utf-8")
        buf = io.StringIO()
        writer = csv.DictWriter(buf, fieldnames=header, lineterminator="\n", extrasaction="ignore")
        writer.writeheader()
        writer.writerows(rows)
        (tmp / "summary.csv").write_text(buf.getvalue(), encoding="utf-8")
        (tmp / "corridors.geojson").write_text(json.dumps(corridors_geojson(plan)) + "\n", encoding="utf-8")
        g = plan.area.grid
        manifest = {
            "area": plan.area.name, "search": "corridor", "crs": g.crs.to_string(), "bounds": list(g.bounds),
            "cell_size_m": g.cell_size, "levels": g.levels, "tile_cells": plan.tiling.size,
            "output_tile_cells": tile_cells,
            "tiles": list(plan.tiling.shape), "timings_s": {k: round(v, 3) for k, v in plan.timings.items()},
            "missions": missions,
        }  # fmt: skip
        (tmp / MANIFEST).write_text(json.dumps(manifest, indent=1) + "\n", encoding="utf-8")
    return sorted(p for p in out.resolve().rglob("*") if p.is_file())
