"""The region benchmark of issue 26 (a 40 x 30 km box, real towers, synthetic buildings): prints one JSON object.

The region is written into a folder as a user would give it (``--keep DIR``, else a temporary folder):

- the box: 40 x 30 km at 10 m cells, 120 m ceiling (12 levels), EPSG:32635 (UTM 35N), its top-left (north-west)
  corner at (362000 E, 6696000 N), the raster origin of the issue's Targets: bounds [362000, 6666000, 402000,
  6696000], the extent of the real towers (a box whose *south*-west corner were there would hold 108 of them);
- towers: the real OpenCelliD cells of ``../shared/data/helsinki/opencellid_helsinki_region.csv`` (``$BVLOS_REAL_DATA``
  is the data folder), referenced by path (not copied), filtered to LTE by the area file's ``[towers] radio``;
- buildings: ``buildings.fgb`` (FlatGeobuf, with its spatial index; ``--buildings gpkg``: a GeoPackage) in EPSG:32635
  with a ``height`` column: random blocks of 1-3 x 1-3 cells, 5-60 m, that cover about 20 % of the cells inside six
  3 x 3 km town centres spread over the box and about 0.3 % of the cells elsewhere (seed ``--seed``, default 0),
  never within two cells of a mission end;
- the physical link model (its defaults), the operational preset, the default (constant) handover model;
- ``region.toml``: one mission 38 km west to east at 80 m through the middle; ``region-ten.toml``: ten missions of
  5-30 km spread over the box (fixed), each at 80 m.

``--scale S`` shrinks the box, the town centres, their places and the missions about the box's centre by S (0.1: a
4 x 3 km box with six 300 m town centres, the missions 3.8 km and 0.5-3 km; ``--towns 2``: the first two centres
only), to test the generator and the runner on a box that fits.

Modes, in the order given, each in its own subprocess (its own peak RSS, VmHWM) planning as ``bvlos route`` does:
the area's ``[search] method`` (``--search`` sets it) decided by ``bvlos.workflow.area_plan.search_method``, then
``bvlos.plan_region(area, cache=<stage cache>)`` + ``bvlos.write_region_outputs`` for ``corridor`` (``auto`` on a box
above ``CORRIDOR_CUBES``: the full region), else ``bvlos.plan_area`` + ``bvlos.write_outputs`` (no outputs with
``--no-outputs``):

- ``cold``: ``region.toml`` with a fresh stage-cache folder (``<folder>/stage-cache``, emptied first);
- ``warm``: ``region.toml`` again, the same cache (its tiles, corridors and the stored search: the route is flown
  again without searching);
- ``warm-search``: ``region.toml`` again, the same cache without its stored searches (``<cache>/search`` removed
  first): the tiles and corridors warm, the search run again;
- ``ten``: ``region-ten.toml``, the same cache (warm after ``cold``; fresh when run alone).

Each reports the wall seconds (in the child, and of the process with its imports), the peak RSS, the seconds of the
plan's stages (``plan.timings``) and of the rest of ``plan_area`` (``plan_s_outside_stages``), the cache hits, the
vertices each search settled (from the searches' DEBUG lines; per mission where the result exposes them), and per
mission its status, cost, dependability, handovers and the 3D length of the line flown (the straight distance is in
``region.missions``). ``--prewarm`` first plans the same region at scale 0.05 once (with ``--search`` if given),
so that numba's kernels are compiled and cached before anything is timed.

Usage: ``python pipeline/bench_region.py [--scale 1] [--towns 6] [--modes cold warm warm-search ten] [--search auto]
[--keep DIR] [--buildings fgb|gpkg] [--prewarm] [--no-outputs] [--write-only]``.
"""

from __future__ import annotations

import argparse
import json
import logging
import os
import shutil
import subprocess
import sys
import tempfile
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from bench_city import _Settled, peak_mib

ROOT = Path(__file__).resolve().parents[1]
CELL, LEVELS, CRS = 10.0, 12, "EPSG:32635"
WIDTH_M, HEIGHT_M = 40_000.0, 30_000.0
NORTH_WEST = (362_000.0, 6_696_000.0)  # the box's top-left corner (the raster origin)
CENTRE = (NORTH_WEST[0] + WIDTH_M / 2, NORTH_WEST[1] - HEIGHT_M / 2)
TOWN_SIDE_M = 3000.0
TOWN_SHARE, RURAL_SHARE = 0.20, 0.003
ALTITUDE_M = 80
#: town centres as fractions (x from the west, y from the south) of the box: the first on the 38 km mission's line
TOWNS = ((0.50, 0.50), (0.16, 0.75), (0.84, 0.25), (0.84, 0.75), (0.16, 0.25), (0.50, 0.12))
#: the 38 km mission: 1 km in from the west and east edges, through the middle
ACROSS = ("west-east", (0.025, 0.50), (0.975, 0.50))
#: the ten missions (name, start, goal) as fractions of the box, 5-26 km at full scale, each end within 450 m of a
#: real LTE cell (the west and the north-west of the box hold few)
TEN = (
    ("m01", (0.50, 0.62), (0.63, 0.60)),
    ("m02", (0.46, 0.20), (0.47, 0.45)),
    ("m03", (0.55, 0.75), (0.80, 0.72)),
    ("m04", (0.07, 0.50), (0.33, 0.57)),
    ("m05", (0.71, 0.94), (0.74, 0.45)),
    ("m06", (0.53, 0.14), (0.75, 0.55)),
    ("m07", (0.25, 0.35), (0.70, 0.35)),
    ("m08", (0.05, 0.55), (0.62, 0.66)),
    ("m09", (0.88, 0.93), (0.42, 0.30)),
    ("m10", (0.30, 0.38), (0.86, 0.80)),
)


def real_towers() -> Path:
    """The real OpenCelliD cells of the Helsinki region (``$BVLOS_REAL_DATA`` or ``../shared/data``)."""
    data = Path(os.environ.get("BVLOS_REAL_DATA", ROOT.parent / "shared" / "data"))
    path = (data / "helsinki" / "opencellid_helsinki_region.csv").resolve()
    if not path.is_file():
        raise SystemExit(f"real towers not found at {path}: set BVLOS_REAL_DATA to the data folder")
    return path


# --------------------------------------------------------------------------- the region


@dataclass(frozen=True)
class Box:
    """The (scaled) box: its north-west corner, its cells and the scale."""

    x0: float
    y1: float
    cols: int
    rows: int
    scale: float

    @classmethod
    def at(cls, scale: float) -> Box:
        cols, rows = int(round(WIDTH_M * scale / CELL)), int(round(HEIGHT_M * scale / CELL))
        return cls(CENTRE[0] - cols * CELL / 2, CENTRE[1] + rows * CELL / 2, cols, rows, scale)

    @property
    def bounds(self) -> tuple[float, float, float, float]:
        return (self.x0, self.y1 - self.rows * CELL, self.x0 + self.cols * CELL, self.y1)

    def cell(self, fx: float, fy: float) -> tuple[int, int]:
        """(col, row) of the cell at fractions (fx from the west, fy from the south) of the box."""
        return min(self.cols - 1, int(fx * self.cols)), min(self.rows - 1, int((1.0 - fy) * self.rows))

    def centre(self, col: int, row: int) -> tuple[float, float]:
        return self.x0 + (col + 0.5) * CELL, self.y1 - (row + 0.5) * CELL


def missions(box: Box, which: tuple[tuple[str, tuple[float, float], tuple[float, float]], ...]) -> list[dict]:
    """The missions' end cells, their straight length (km)."""
    out = []
    for name, s, g in which:
        (sc, sr), (gc, gr) = box.cell(*s), box.cell(*g)
        km = ((gc - sc) ** 2 + (gr - sr) ** 2) ** 0.5 * CELL / 1000
        out.append({"name": name, "start": (sc, sr), "goal": (gc, gr), "straight_km": round(km, 2)})
    return out


def town_squares(box: Box, towns: int) -> list[tuple[int, int, int, int]]:
    """(col0, row0, col1, row1) (exclusive ends) of the first ``towns`` town centres."""
    side = max(1, int(round(TOWN_SIDE_M * box.scale / CELL)))
    squares = []
    for fx, fy in TOWNS[:towns]:
        col, row = box.cell(fx, fy)
        c0, r0 = max(0, min(box.cols - side, col - side // 2)), max(0, min(box.rows - side, row - side // 2))
        squares.append((c0, r0, c0 + side, r0 + side))
    return squares


def place_blocks(box: Box, squares: list[tuple[int, int, int, int]], clear: list[tuple[int, int]], seed: int):  # noqa: ANN201
    """Blocks (col, row, w, h, height) that cover ``TOWN_SHARE`` of each town square's cells and ``RURAL_SHARE`` of the
    cells outside them, without overlapping each other, another region or the cells within 2 of ``clear``."""
    import numpy as np

    rng = np.random.default_rng(seed)
    taken = np.zeros((box.rows, box.cols), bool)  # built, or kept clear
    town = np.zeros_like(taken)
    for c0, r0, c1, r1 in squares:
        town[r0:r1, c0:c1] = True
    for c, r in clear:
        taken[max(0, r - 2) : r + 3, max(0, c - 2) : c + 3] = True
    blocks: list[tuple[int, int, int, int, float]] = []

    def fill(c0: int, r0: int, c1: int, r1: int, target: int, in_town: bool) -> None:
        built = 0
        for _ in range(200):  # batches of candidates until the target is reached
            if built >= target:
                return
            k = max(16, int((target - built) / 4 * 1.3))
            w, h = rng.integers(1, 4, k), rng.integers(1, 4, k)
            col = rng.integers(c0, np.maximum(c0 + 1, c1 - w + 1))
            row = rng.integers(r0, np.maximum(r0 + 1, r1 - h + 1))
            height = np.round(rng.uniform(5.0, 60.0, k), 1)
            for i in range(k):
                cs, rs = slice(col[i], col[i] + w[i]), slice(row[i], row[i] + h[i])
                if taken[rs, cs].any() or (not in_town and town[rs, cs].any()):
                    continue
                taken[rs, cs] = True
                blocks.append((int(col[i]), int(row[i]), int(w[i]), int(h[i]), float(height[i])))
                built += int(w[i] * h[i])
                if built >= target:
                    return

    for c0, r0, c1, r1 in squares:
        fill(c0, r0, c1, r1, int(round(TOWN_SHARE * (c1 - c0) * (r1 - r0))), True)
    fill(0, 0, box.cols, box.rows, int(round(RURAL_SHARE * (box.cols * box.rows - int(town.sum())))), False)
    built = np.zeros_like(taken)
    for c, r, w, h, _ in blocks:
        built[r : r + h, c : c + w] = True
    shares = {
        "town": round(float(built[town].mean()), 4) if town.any() else None,
        "elsewhere": round(float(built[~town].mean()), 5),
    }
    return blocks, shares


def write_region(
    folder: Path, scale: float = 1.0, towns: int = len(TOWNS), seed: int = 0, fmt: str = "fgb"
) -> dict[str, object]:
    """The buildings and the two area files of the region at ``scale``; returns what was written."""
    import geopandas as gpd
    import numpy as np
    import pandas as pd
    from pyproj import Transformer
    from shapely import box as boxes

    folder.mkdir(parents=True, exist_ok=True)
    box = Box.at(scale)
    across, ten = missions(box, (ACROSS,)), missions(box, TEN)
    ends = [m[k] for m in across + ten for k in ("start", "goal")]
    squares = town_squares(box, towns)
    blocks, shares = place_blocks(box, squares, ends, seed)
    col, row, w, h, height = (np.array(v) for v in zip(*blocks, strict=True)) if blocks else [np.zeros(0)] * 5
    left, top = box.x0 + col * CELL, box.y1 - row * CELL
    footprints = boxes(left + 0.5, top - h * CELL + 0.5, left + w * CELL - 0.5, top - 0.5)  # inside its cells
    gdf = gpd.GeoDataFrame({"height": height}, geometry=footprints, crs=CRS)
    name = "buildings.fgb" if fmt == "fgb" else "buildings.gpkg"
    gdf.to_file(folder / name, driver="FlatGeobuf" if fmt == "fgb" else "GPKG", engine="pyogrio")

    towers = real_towers()
    rows_ = pd.read_csv(towers)
    lte = rows_[rows_["radio"].str.upper() == "LTE"]
    to_grid = Transformer.from_crs("EPSG:4326", CRS, always_xy=True)
    tx, ty = to_grid.transform(lte["lon"].to_numpy(), lte["lat"].to_numpy())
    xmin, ymin, xmax, ymax = box.bounds
    in_box = int(((tx >= xmin) & (tx < xmax) & (ty >= ymin) & (ty < ymax)).sum())
    to_lonlat = Transformer.from_crs(CRS, "EPSG:4326", always_xy=True)

    def mission_lines(ms: list[dict]) -> str:
        text = []
        for m in ms:
            (sx, sy), (gx, gy) = box.centre(*m["start"]), box.centre(*m["goal"])
            (slon, glon), (slat, glat) = to_lonlat.transform([sx, gx], [sy, gy])
            for end in ("start", "goal"):
                x, y = box.centre(*m[end])
                m[f"{end}_nearest_lte_m"] = round(float(np.hypot(tx - x, ty - y).min()), 0)
            text.append(
                f'[[missions]]\nname = "{m["name"]}"\nstart = [{slon:.7f}, {slat:.7f}, {ALTITUDE_M}]\n'
                f"goal = [{glon:.7f}, {glat:.7f}, {ALTITUDE_M}]\n"
            )
        return "\n".join(text)

    def area_text(area_name: str, ms: list[dict]) -> str:
        return (
            f"# The region benchmark of issue 26 (pipeline/bench_region.py, scale {scale:g}, seed {seed})\n"
            f'name = "{area_name}"\ncrs = "{CRS}"\nbounds = [{xmin:.1f}, {ymin:.1f}, {xmax:.1f}, {ymax:.1f}]\n'
            f"cell_size_m = {CELL:g}\nceiling_m = {CELL * LEVELS:g}\n\n"
            '[flight]\npreset = "operational"\n\n'
            f'[sources]\nbuildings = "{name}"\ntowers = ["{towers.as_posix()}"]\n\n'
            '[sources.attribution]\nbuildings = "Buildings: synthetic (pipeline/bench_region.py)"\n\n'
            '[towers]\nradio = ["LTE"]\n\n[link]\nmodel = "physical"\n\n' + mission_lines(ms)
        )

    (folder / "region.toml").write_text(area_text("region", across))
    (folder / "region-ten.toml").write_text(area_text("region-ten", ten))
    return {
        "folder": str(folder), "scale": scale, "bounds": [xmin, ymin, xmax, ymax],
        "cells": [box.cols, box.rows, LEVELS], "cubes": box.cols * box.rows * LEVELS,
        "town_squares": len(squares), "buildings": len(blocks), "built_share": shares,
        "lte_rows_in_box": in_box, "towers_file": str(towers), "missions": across + ten,
    }  # fmt: skip


# --------------------------------------------------------------------------- the children


def _mission(r: Any) -> dict[str, object]:
    """A mission's outcome: status, costs, handovers, cells, the 3D length flown, and how it was searched."""
    import numpy as np

    entry: dict[str, object] = {"status": r.status}
    if r.reason:
        entry["reason"] = r.reason
    route = r.route
    if route is not None:
        entry.update(
            weighted_cost=round(route.weighted_cost, 6), cost=round(route.cost, 6),
            dependability=float(f"{route.dependability:.6g}"), handovers=route.handovers,
            route_cells=int(len(route.cells)),
        )  # fmt: skip
    if r.flown is not None:
        legs = np.diff(r.flown.points, axis=0)
        entry["flown_km"] = round(float(np.linalg.norm(legs, axis=1).sum()) / 1000, 3)
    report = getattr(r, "search", None)  # bvlos.plan.results.SearchReport, where this bvlos has it
    if report is not None:
        entry.update(search=report.method, settled_vertices=report.settled, search_reused=report.reused)
        if report.method == "corridor":
            entry.update(corridor_m=report.corridor_m, widened=report.widened, corridor_tiles=len(report.tiles))
    return entry


def _top_timings(plan: Any, method: str) -> dict[str, float]:
    """The timings that do not overlap on one thread: a corridor plan's coarse plan and each mission's fine plan (not
    their passes and stages, which they hold); with threads the missions' seconds overlap."""
    if method != "corridor":
        return dict(plan.timings)
    names = {f"fine.{r.mission.name}" for r in plan.results}
    return {k: v for k, v in plan.timings.items() if k == "coarse" or k in names}


def run_plan(
    area_path: Path, out: Path, cache: Path, search: str | None, outputs: bool, threads: int | None = None
) -> dict[str, object]:
    """The plan end to end as ``bvlos route`` makes it: ``bvlos.plan_region`` + ``bvlos.write_region_outputs`` when the
    search is ``corridor`` (``--search corridor``, or ``auto`` on a box above
    ``bvlos.workflow.area_plan.CORRIDOR_CUBES``), else ``bvlos.plan_area(search=...)`` + ``bvlos.write_outputs``."""
    from dataclasses import replace

    import bvlos
    from bvlos.errors import BvlosError
    from bvlos.io.area import read_area

    settled = _Settled()
    logger = logging.getLogger("bvlos.plan")
    logger.addHandler(settled)
    logger.setLevel(logging.DEBUG)
    t0 = time.perf_counter()
    try:
        area = read_area(area_path)
        if search is not None:
            if not hasattr(area, "search"):
                return {"refused": "this bvlos has no [search] (A*, corridors): run without --search"}
            area = replace(area, search=replace(area.search, method=search))
        try:
            from bvlos.workflow.area_plan import search_method
        except ImportError:  # a bvlos before issue 26's search
            method = "dijkstra"
        else:
            method = search_method(area)
        region = {} if threads is None else {"threads": threads}  # plan_region(threads=): since the region's threads
        plan = (
            bvlos.plan_region(area, cache=cache, **region)
            if method == "corridor"
            else bvlos.plan_area(area, cache=cache)
        )
    except BvlosError as exc:
        return {"refused": str(exc), "wall_s": round(time.perf_counter() - t0, 3), "peak_rss_mib": peak_mib()}
    t1 = time.perf_counter()
    if outputs:
        (bvlos.write_region_outputs if method == "corridor" else bvlos.write_outputs)(plan, out)
    t2 = time.perf_counter()
    stages = {k: round(v, 3) for k, v in plan.timings.items()}
    if method == "corridor":  # the coarse plan, and each mission's fine plan with its own stages and cache hits
        fine = {p.results[0].mission.name: p for p in plan.plans}
        stages |= {f"{m}.{k}": round(v, 3) for m, p in fine.items() for k, v in p.timings.items()}
        hits: dict[str, object] = {m: dict(p.cache_hits) for m, p in fine.items()}
    else:
        hits = dict(plan.cache_hits)
    return {
        "wall_s": round(t2 - t0, 3), "plan_s": round(t1 - t0, 3), "outputs_s": round(t2 - t1, 3) if outputs else None,
        "peak_rss_mib": peak_mib(), "search": search, "method": method, "stages": stages,
        "plan_s_outside_stages": round(t1 - t0 - sum(_top_timings(plan, method).values()), 3),
        "threads": getattr(plan, "threads", 1),
        "cache_hits": hits, "settled_vertices_per_search": settled.counts,
        "missions": {r.mission.name: _mission(r) for r in plan.results},
    }  # fmt: skip


def _spawn(
    area: Path, out: Path, cache: Path, search: str | None, outputs: bool, threads: int | None = None
) -> dict[str, object]:
    env = dict(os.environ, PYTHONPATH=os.pathsep.join([str(ROOT / "src"), os.environ.get("PYTHONPATH", "")]))
    cmd = [sys.executable, __file__, "--child", str(area), str(out), str(cache), search or "-", str(int(outputs)),
           str(threads or 0)]  # fmt: skip
    t0 = time.perf_counter()
    proc = subprocess.run(cmd, capture_output=True, text=True, env=env, check=False)
    if proc.returncode != 0:
        tail = proc.stderr.strip().splitlines()[-3:]
        return {"error": f"exit {proc.returncode}", "stderr": tail, "process_s": round(time.perf_counter() - t0, 1)}
    result = json.loads(proc.stdout.strip().splitlines()[-1])
    result["process_s"] = round(time.perf_counter() - t0, 3)  # including imports and the numba cache load
    return result


def bench(
    folder: Path,
    modes: tuple[str, ...],
    search: str | None,
    outputs: bool,
    prewarm: bool,
    threads: int | None = None,
    **region: object,
) -> dict[str, object]:
    """Write the region into ``folder`` and run the modes."""
    results: dict[str, object] = {"load_average_at_start": os.getloadavg()[0], "cpus": os.cpu_count()}
    t0 = time.perf_counter()
    results["region"] = write_region(folder, **region)  # type: ignore[arg-type]
    results["write_region_s"] = round(time.perf_counter() - t0, 2)
    if prewarm:
        small = folder / "prewarm"
        write_region(small, scale=0.05, towns=2, seed=int(region.get("seed", 0)))  # type: ignore[call-overload]
        shutil.rmtree(small / "stage-cache", ignore_errors=True)
        warm = _spawn(small / "region.toml", small / "out", small / "stage-cache", search, False)
        results["prewarm"] = {k: warm[k] for k in ("process_s", "refused", "error") if k in warm}
    cache = folder / "stage-cache"
    for mode in modes:
        if mode == "cold":
            shutil.rmtree(cache, ignore_errors=True)
        if mode == "warm-search":
            shutil.rmtree(cache / "search", ignore_errors=True)
        area = folder / ("region-ten.toml" if mode == "ten" else "region.toml")
        results[mode] = _spawn(area, folder / f"out-{mode}", cache, search, outputs, threads)
    results["load_average_at_end"] = os.getloadavg()[0]
    return results


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--scale", type=float, default=1.0, help="shrink the box about its centre (0.1: 4 x 3 km)")
    parser.add_argument("--towns", type=int, default=len(TOWNS), choices=range(len(TOWNS) + 1))
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--buildings", default="fgb", choices=["fgb", "gpkg"])
    parser.add_argument(
        "--modes", nargs="+", default=["cold", "warm", "ten"], choices=["cold", "warm", "warm-search", "ten"]
    )
    parser.add_argument("--search", choices=["auto", "astar", "dijkstra", "corridor"], help="plan_area(search=...)")
    parser.add_argument("--keep", type=Path, help="write the region here and keep it (and the stage cache)")
    parser.add_argument("--prewarm", action="store_true", help="compile numba's kernels first (a 2 x 1.5 km plan)")
    parser.add_argument("--no-outputs", action="store_true", help="plan only: no write_outputs")
    parser.add_argument("--write-only", action="store_true", help="write the region, run nothing")
    parser.add_argument("--threads", type=int, help="plan_region(threads=...): the missions planned at once")
    parser.add_argument("--child", nargs=6, help=argparse.SUPPRESS)
    args = parser.parse_args()
    if args.child:
        area, out, cache, search, outputs, threads = args.child
        result = run_plan(
            Path(area), Path(out), Path(cache), None if search == "-" else search, outputs == "1", int(threads) or None
        )
        json.dump(result, sys.stdout)
        sys.stdout.write("\n")
        return
    region = {"scale": args.scale, "towns": args.towns, "seed": args.seed, "fmt": args.buildings}
    with tempfile.TemporaryDirectory(prefix="bvlos-region-") as tmp:
        folder = args.keep if args.keep is not None else Path(tmp)
        if args.write_only:
            result: dict[str, object] = write_region(folder, **region)  # type: ignore[arg-type]
        else:
            result = bench(
                folder, tuple(args.modes), args.search, not args.no_outputs, args.prewarm, args.threads, **region
            )
    json.dump(result, sys.stdout, indent=1)
    sys.stdout.write("\n")


if __name__ == "__main__":
    main()
