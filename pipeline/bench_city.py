"""The city-scale black box (a synthetic city), end to end from files: prints one JSON object.

For each box of n x n ground cells (10 m cells, 120 m ceiling: 12 levels) the area is written to a
temporary folder as a user would give it: random buildings on about 20 % of the ground cells
(5-60 m, one footprint per cell, GeoJSON with a ``height`` column), OpenCelliD-format towers at 40
per km² (CSV, LTE, random positions; one at each mission end), an area file per link model (paper
preset, physical model with its defaults: ITU-R P.1410 line of sight, k = 4 strongest towers,
5 km range; on request the 3GPP aerial model with its defaults: UMa-AV, k = 4, interference of every tower within
5 km, all on one carrier), and two missions at 60 m: 2 km east-west through the middle and the box diagonal.

Every (box, model) runs in its own subprocess per mode, so its peak RSS (VmHWM) is its own:

- ``plan_area``: ``bvlos.plan_area`` + ``bvlos.write_outputs`` end to end (the implicit search), the
  seconds of its stages (read, layers, towers, pairs, graph, search, fly, outputs);
- ``stages`` (on request): the same stage functions one by one, with the peak RSS of each (VmHWM
  reset between stages where the kernel allows it) and the vertices each search settled;
- ``networkx`` (on request; paper preset): the same graph as a plain networkx program (edges added one by
  one in Python, ``dijkstra_path_length``) on the same layers, and its ratio to bvlos's pairs, graph and
  search (the target: at least 30 on 200² × 12);
- ``explicit``: the explicit CSR builder (``build_area_graph``) and ``solve_explicit`` after the same
  layers and pairs, when `bvlos.plan.estimate.estimate_plan` says it fits in 70 % of the memory
  available (``--explicit always`` forces it).

Each result carries the estimate of `bvlos.plan.estimate.estimate_area` beside the measurement.

Usage: ``python pipeline/bench_city.py [--sizes 200 500 1000] [--models paper physical 3gpp]
[--modes plan_area stages explicit] [--explicit auto|always|never] [--keep DIR]``.
"""

from __future__ import annotations

import argparse
import json
import logging
import os
import re
import resource
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
CELL = 10.0
LEVELS = 12
TOWERS_PER_KM2 = 40.0
ORIGIN = (385000.0, 6670000.0)  # UTM 35N (EPSG:32635), south-west corner of the box


def peak_mib() -> float:
    """Peak RSS since the last reset (VmHWM), MiB."""
    try:
        with open("/proc/self/status") as fh:
            for line in fh:
                if line.startswith("VmHWM:"):
                    return round(int(line.split()[1]) / 1024, 1)
    except OSError:
        pass
    return round(resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024, 1)


def reset_peak() -> bool:
    """Reset the peak RSS (VmHWM) of this process; whether the kernel allowed it."""
    try:
        with open("/proc/self/clear_refs", "w") as fh:
            fh.write("5")
        return True
    except OSError:
        return False


def _available_mib() -> float:
    with open("/proc/meminfo") as fh:
        for line in fh:
            if line.startswith("MemAvailable:"):
                return int(line.split()[1]) / 1024
    return float("inf")


# --------------------------------------------------------------------------- the area files


def ends(n: int) -> dict[str, tuple[tuple[int, int], tuple[int, int]]]:
    """Ground cells (col, row) of the two missions' ends in an n x n box."""
    mid, inset = n // 2, max(2, n // 20)  # the diagonal's ends 5 % in from the corners (towers serve both sides)
    return {
        "2km": ((max(2, mid - 100), mid), (min(n - 3, mid + 100), mid)),
        "diagonal": ((inset, inset), (n - 1 - inset, n - 1 - inset)),
    }


def write_area(folder: Path, n: int, seed: int = 0) -> dict[str, Path]:
    """Buildings, towers and one area file per model for an n x n box; returns the area files."""
    import geopandas as gpd
    import numpy as np
    import pandas as pd
    from pyproj import Transformer
    from shapely import box as boxes

    folder.mkdir(parents=True, exist_ok=True)
    rng = np.random.default_rng(seed)
    x0, y0 = ORIGIN
    x1, y1 = x0 + n * CELL, y0 + n * CELL
    built = rng.random((n, n)) < 0.2
    height = rng.uniform(5.0, 60.0, (n, n))
    mission_cells = [c for pair in ends(n).values() for c in pair]
    for col, row in mission_cells:  # open ground around the mission ends
        built[max(0, row - 1) : row + 2, max(0, col - 1) : col + 2] = False
    row, col = np.nonzero(built)
    left, top = x0 + col * CELL, y1 - row * CELL  # rows run south from the north edge
    footprints = boxes(left + 0.5, top - CELL + 0.5, left + CELL - 0.5, top - 0.5)  # inside its cell
    gdf = gpd.GeoDataFrame({"height": np.round(height[row, col], 1)}, geometry=footprints, crs="EPSG:32635")
    gdf.to_crs("EPSG:4326").to_file(folder / "buildings.geojson", driver="GeoJSON")

    to_lonlat = Transformer.from_crs("EPSG:32635", "EPSG:4326", always_xy=True)
    n_towers = int(round(TOWERS_PER_KM2 * (n * CELL / 1000.0) ** 2))
    tx, ty = rng.uniform(x0, x1, n_towers), rng.uniform(y0, y1, n_towers)
    for i, (c, r) in enumerate(mission_cells):  # every end sees a tower in its own cell
        tx[i], ty[i] = x0 + (c + 0.5) * CELL, y1 - (r + 0.5) * CELL
    lon, lat = to_lonlat.transform(tx, ty)
    stamp = 1_700_000_000
    pd.DataFrame(
        {
            "radio": "LTE", "mcc": 244, "net": 91, "area": 1000 + np.arange(n_towers) // 100,
            "cell": np.arange(n_towers) + 1, "unit": -1, "lon": np.round(lon, 7), "lat": np.round(lat, 7),
            "range": 1000, "samples": 10, "changeable": 1, "created": stamp, "updated": stamp, "averageSignal": 0,
        }
    ).to_csv(folder / "towers.csv", index=False)  # fmt: skip

    missions = []
    for name, ((sc, sr), (gc, gr)) in ends(n).items():
        (slon, glon), (slat, glat) = to_lonlat.transform(
            [x0 + (sc + 0.5) * CELL, x0 + (gc + 0.5) * CELL], [y1 - (sr + 0.5) * CELL, y1 - (gr + 0.5) * CELL]
        )
        start, goal = f"[{slon:.7f}, {slat:.7f}, 60]", f"[{glon:.7f}, {glat:.7f}, 60]"
        missions.append(f'[[missions]]\nname = "{name}"\nstart = {start}\ngoal = {goal}\n')
    out = {}
    for model in ("paper", "physical", "3gpp"):
        path = folder / f"city-{n}-{model}.toml"
        path.write_text(
            f'name = "city-{n}-{model}"\ncrs = "EPSG:32635"\nbounds = [{x0}, {y0}, {x1}, {y1}]\n'
            f"cell_size_m = {CELL:g}\nceiling_m = {CELL * LEVELS:g}\n\n"
            '[sources]\nbuildings = "buildings.geojson"\ntowers = ["towers.csv"]\n\n'
            f'[link]\nmodel = "{model}"\n\n' + "\n".join(missions)
        )
        out[model] = path
    return out


# --------------------------------------------------------------------------- the children


class _Settled(logging.Handler):
    """The vertices each search settled, from the searches' DEBUG lines: ``last`` and ``counts`` (every search, in
    order; ``pipeline/bench_region.py`` reports them)."""

    def __init__(self) -> None:
        super().__init__(logging.DEBUG)
        self.last = 0
        self.counts: list[int] = []

    def emit(self, record: logging.LogRecord) -> None:
        msg = record.getMessage()
        found = re.search(r"search.* settled ([\d,]+) vertices", msg)
        if found:
            self.last = int(found.group(1).replace(",", ""))
            self.counts.append(self.last)


def run_stages(area_path: Path) -> dict[str, object]:
    """The stage functions with the implicit search."""
    import numpy as np

    import bvlos
    from bvlos.plan.estimate import estimate_area
    from bvlos.plan.search import solve_implicit
    from bvlos.workflow.missions import build_area_pairs, build_area_search, check_missions

    settled = _Settled()
    logging.getLogger("bvlos.plan.search").addHandler(settled)
    logging.getLogger("bvlos.plan.search").setLevel(logging.DEBUG)
    stages: dict[str, dict[str, float]] = {}
    cpu0 = [time.process_time()]

    def stage(name: str, t0: float) -> None:
        stages[name] = {
            "s": round(time.perf_counter() - t0, 3),
            "cpu_s": round(time.process_time() - cpu0[0], 3),
            "peak_rss_mib": peak_mib(),
        }
        reset_peak()
        cpu0[0] = time.process_time()

    result: dict[str, object] = {"peak_reset_per_stage": reset_peak()}
    t0 = time.perf_counter()
    area = bvlos.read_area(area_path)
    inputs = bvlos.read_inputs(area)
    stage("ingest", t0)
    t0 = time.perf_counter()
    layers = bvlos.build_layers(area, inputs)
    towers = bvlos.build_towers(area, inputs)
    ends_ = check_missions(area, layers)
    stage("layers", t0)
    estimate = estimate_area(area, towers, free=layers.free)
    t0 = time.perf_counter()
    cube_towers = build_area_pairs(area, layers, towers)
    stage("pairs", t0)
    t0 = time.perf_counter()
    graph = build_area_search(area, layers, cube_towers)
    stage("graph", t0)
    grid = area.grid
    search: dict[str, object] = {}
    t_search = time.perf_counter()
    for e in ends_:
        t1 = time.perf_counter()
        (route,) = solve_implicit(graph, int(grid.flat_index(*e.start)), [int(grid.flat_index(*e.goal))])
        search[e.mission.name] = {
            "s": round(time.perf_counter() - t1, 3), "settled_vertices": settled.last,
            "route_cells": int(len(route.cells)), "handovers": route.handovers,
            "dependability": float(f"{route.dependability:.6g}"),
        }  # fmt: skip
    stage("search", t_search)
    result.update(
        towers=len(towers), cubes=int(np.prod(grid.shape3d)), free_cubes=int(layers.free.sum()),
        vertices=graph.n_vertices, pairs=graph.n_pairs, missions=search, stages=stages,
        total_s=round(sum(v["s"] for v in stages.values()), 3),
        peak_rss_mib=max(v["peak_rss_mib"] for v in stages.values()),
        estimate={"pairs": estimate.pairs, "peak_mib": round(estimate.bytes / 2**20, 1),
                  "seconds": round(estimate.seconds, 1)},
    )  # fmt: skip
    return result


def run_plan_area(area_path: Path, out: Path) -> dict[str, object]:
    """``bvlos.plan_area`` and ``bvlos.write_outputs`` end to end (the implicit search)."""
    import bvlos
    from bvlos.plan.estimate import estimate_area

    settled = _Settled()
    logging.getLogger("bvlos.plan.search").addHandler(settled)
    logging.getLogger("bvlos.plan.search").setLevel(logging.DEBUG)
    t0 = time.perf_counter()
    plan = bvlos.plan_area(area_path)
    t1 = time.perf_counter()
    bvlos.write_outputs(plan, out)
    t2 = time.perf_counter()
    estimate = estimate_area(plan.area, plan.towers, free=plan.layers.free)
    search = plan.search
    return {
        "vertices": search.n_vertices, "pairs": search.n_pairs, "settled_vertices_last_search": settled.last,
        "stages": {k: round(v, 3) for k, v in plan.timings.items()} | {"outputs": round(t2 - t1, 3)},
        "total_s": round(t2 - t0, 3), "peak_rss_mib": peak_mib(),
        "missions": {r.mission.name: r.status for r in plan.results},
        "estimate": {"pairs": estimate.pairs, "peak_mib": round(estimate.bytes / 2**20, 1),
                     "seconds": round(estimate.seconds, 1)},
    }  # fmt: skip


def run_explicit(area_path: Path) -> dict[str, object]:
    """The explicit CSR graph (``build_area_graph``) and ``solve_explicit`` per mission, after the same layers."""
    import bvlos
    from bvlos.plan.estimate import estimate_area
    from bvlos.plan.search import solve_explicit
    from bvlos.workflow.missions import build_area_graph, build_area_pairs, check_missions

    t0 = time.perf_counter()
    area = bvlos.read_area(area_path)
    inputs = bvlos.read_inputs(area)
    layers = bvlos.build_layers(area, inputs)
    towers = bvlos.build_towers(area, inputs)
    ends_ = check_missions(area, layers)
    t1 = time.perf_counter()
    cube_towers = build_area_pairs(area, layers, towers)
    t2 = time.perf_counter()
    graph = build_area_graph(area, layers, cube_towers)
    del cube_towers
    t3 = time.perf_counter()
    grid = area.grid
    for e in ends_:
        solve_explicit(graph, int(grid.flat_index(*e.start)), [int(grid.flat_index(*e.goal))])
    t4 = time.perf_counter()
    estimate = estimate_area(area, towers, free=layers.free, search="explicit")
    return {
        "vertices": graph.n_vertices, "edges": graph.n_edges,
        "stages": {"ingest_layers": round(t1 - t0, 3), "pairs": round(t2 - t1, 3), "graph": round(t3 - t2, 3),
                   "search": round(t4 - t3, 3)},
        "total_s": round(t4 - t0, 3), "peak_rss_mib": peak_mib(),
        "estimate": {"edges": estimate.edges, "peak_mib": round(estimate.bytes / 2**20, 1),
                     "seconds": round(estimate.seconds, 1)},
    }  # fmt: skip


def run_networkx(area_path: Path) -> dict[str, object]:
    """The paper preset as a plain networkx program on the same layers: the decoupled graph built edge by
    edge in Python and ``networkx.dijkstra_path_length`` per mission, against bvlos's pairs, graph and
    search (the end-to-end ratio is to stay at least 30)."""
    import math

    import networkx as nx
    import numpy as np

    import bvlos
    from bvlos.model.link import link_reliability, visible_pairs
    from bvlos.plan.moves import NEIGHBOUR_OFFSETS
    from bvlos.plan.search import solve_implicit
    from bvlos.workflow.missions import build_area_pairs, build_area_search, check_missions

    t0 = time.perf_counter()
    area = bvlos.read_area(area_path)
    inputs = bvlos.read_inputs(area)
    layers = bvlos.build_layers(area, inputs)
    towers = bvlos.build_towers(area, inputs)
    ends = check_missions(area, layers)
    common_s = time.perf_counter() - t0
    grid = area.grid
    h, m, n = grid.shape3d
    starts_goals = [(int(grid.flat_index(*e.start)), int(grid.flat_index(*e.goal))) for e in ends]

    t0 = time.perf_counter()
    cube_towers = build_area_pairs(area, layers, towers)
    search = build_area_search(area, layers, cube_towers)
    bvlos_costs = [solve_implicit(search, s, [g])[0].weighted_cost for s, g in starts_goals]
    bvlos_s = time.perf_counter() - t0

    t0 = time.perf_counter()  # the plain program: pairs, then every edge of docs/model.md §5 added one by one
    cell, tower = visible_pairs(layers.free, towers.col, towers.row)
    x, y, z = cell % n, (cell // n) % m, cell // (m * n) + 1
    link = link_reliability(x - towers.col[tower], y - towers.row[tower], z, grid.cell_size, area.environment)
    safe = 1.0 - layers.risk.reshape(-1)
    hsr = area.handover.success
    sees = {(int(c), int(t)): float(lr) for c, t, lr in zip(cell, tower, link, strict=True)}
    g = nx.DiGraph()
    for c, t in sees:
        g.add_edge(("c", c), ("p", c, t), w=-math.log(hsr))
        g.add_edge(("p", c, t), ("c", c), w=0.0)
        cz, cy, cx = c // (m * n), (c // n) % m, c % n
        for dz, dy, dx in NEIGHBOUR_OFFSETS.tolist():
            zz, yy, xx = cz + dz, cy + dy, cx + dx
            if 0 <= zz < h and 0 <= yy < m and 0 <= xx < n:
                d = (zz * m + yy) * n + xx
                target = sees.get((d, t))
                if target is not None and target * safe[d] > 0:
                    g.add_edge(("p", c, t), ("p", d, t), w=-math.log(safe[d]) - math.log(target))
    build_s = time.perf_counter() - t0
    t0 = time.perf_counter()
    nx_costs = [nx.dijkstra_path_length(g, ("c", s), ("c", e), weight="w") for s, e in starts_goals]
    nx_search_s = time.perf_counter() - t0
    nx_s = build_s + nx_search_s
    return {
        "pairs": int(cell.size), "edges": g.number_of_edges(), "common_read_layers_s": round(common_s, 2),
        "bvlos_pairs_graph_search_s": round(bvlos_s, 3), "networkx_build_s": round(build_s, 1),
        "networkx_search_s": round(nx_search_s, 1),
        "ratio_graph_and_search": round(nx_s / bvlos_s, 1),
        "ratio_end_to_end": round((common_s + nx_s) / (common_s + bvlos_s), 1),
        "costs_equal": bool(np.allclose(bvlos_costs, nx_costs, rtol=1e-9)),
        "peak_rss_mib": peak_mib(),
    }  # fmt: skip


def _child(mode: str, area_path: Path, out: Path) -> None:
    if mode == "stages":
        result = run_stages(area_path)
    elif mode == "networkx":
        result = run_networkx(area_path)
    elif mode == "explicit":
        result = run_explicit(area_path)
    else:
        result = run_plan_area(area_path, out)
    json.dump(result, sys.stdout)
    sys.stdout.write("\n")


def _spawn(mode: str, area_path: Path, out: Path) -> dict[str, object]:
    env = dict(os.environ, PYTHONPATH=os.pathsep.join([str(ROOT / "src"), os.environ.get("PYTHONPATH", "")]))
    t0 = time.perf_counter()
    proc = subprocess.run(
        [sys.executable, __file__, "--child", mode, str(area_path), str(out)],
        capture_output=True, text=True, env=env, check=False,
    )  # fmt: skip
    if proc.returncode != 0:
        tail = proc.stderr.strip().splitlines()[-3:]
        return {"error": f"exit {proc.returncode}", "stderr": tail, "wall_s": round(time.perf_counter() - t0, 1)}
    result = json.loads(proc.stdout.strip().splitlines()[-1])
    result["process_s"] = round(time.perf_counter() - t0, 3)  # including imports and the numba cache load
    return result


def black_box(
    sizes: tuple[int, ...] = (200, 500, 1000),
    models: tuple[str, ...] = ("paper", "physical"),
    modes: tuple[str, ...] = ("plan_area", "explicit"),
    explicit: str = "auto",
    keep: Path | None = None,
) -> dict[str, object]:
    """Every (box, model): ``plan_area`` end to end, the stages, the explicit builder where it fits."""
    from bvlos.plan.estimate import estimate_plan

    results: dict[str, object] = {"load_average_at_start": os.getloadavg()[0], "cpus": os.cpu_count()}
    with tempfile.TemporaryDirectory(prefix="bvlos-city-") as tmp:
        base = keep if keep is not None else Path(tmp)
        for n in sizes:
            folder = base / f"city-{n}"
            t0 = time.perf_counter()
            areas = write_area(folder, n)
            results[f"write_area_{n}_s"] = round(time.perf_counter() - t0, 2)
            n_towers = int(round(TOWERS_PER_KM2 * (n * CELL / 1000.0) ** 2))
            for model in models:
                entry: dict[str, object] = {}
                for mode in modes:
                    if mode == "networkx" and (model != "paper" or n > 200):
                        continue  # the plain program is for the paper preset on a small box
                    if mode == "explicit":
                        family = "paper" if model == "paper" else "physical"  # the 3GPP pairs count as physical ones
                        guess = estimate_plan((LEVELS, n, n), n_towers, family, 4, search="explicit")
                        fits = guess.bytes / 2**20 < 0.7 * _available_mib()
                        if explicit == "never" or (explicit == "auto" and not fits):
                            entry[mode] = {
                                "skipped": f"estimated {guess.bytes / 2**30:.1f} GiB for the explicit graph "
                                f"({guess.edges:,} edges), {_available_mib() / 1024:.1f} GiB available"
                            }
                            continue
                    entry[mode] = _spawn(mode, areas[model], folder / f"out-{model}")
                results[f"{n}x{n}x{LEVELS}_{model}"] = entry
    results["load_average_at_end"] = os.getloadavg()[0]
    return results


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--sizes", type=int, nargs="+", default=[200, 500, 1000])
    parser.add_argument("--models", nargs="+", default=["paper", "physical"], choices=["paper", "physical", "3gpp"])
    parser.add_argument(
        "--modes", nargs="+", default=["plan_area", "explicit"], choices=["plan_area", "stages", "explicit", "networkx"]
    )
    parser.add_argument("--explicit", default="auto", choices=["auto", "always", "never"])
    parser.add_argument("--keep", type=Path, help="write the area files here and keep them")
    parser.add_argument("--child", nargs=3, metavar=("MODE", "AREA", "OUT"), help=argparse.SUPPRESS)
    args = parser.parse_args()
    if args.child:
        _child(args.child[0], Path(args.child[1]), Path(args.child[2]))
        return
    result = black_box(tuple(args.sizes), tuple(args.models), tuple(args.modes), args.explicit, args.keep)
    json.dump(result, sys.stdout, indent=1)
    sys.stdout.write("\n")


if __name__ == "__main__":
    main()
