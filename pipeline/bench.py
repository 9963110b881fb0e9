"""Benchmark of the planning core (``make bench``): prints one JSON object.

A synthetic 200 x 200 x 12 box of 10 m cells with 200 towers at random ground cells, 20 % of
the ground cells built up (heights 3-60 m) and random population; the graph is built with
the paper preset and one mission is solved from a corner to the opposite corner at 60 m.
When the real Helsinki data is present, the real-data planning run of the small extract is
timed too, and the batch of 20 areas and 200 missions of ``pipeline/scripts/make_batch_areas.py``
(serially, on 2 Dask workers with a cold stage cache, and again on the warm cache). Last,
``city_black_box``: the synthetic city box written to files and planned end to end at 200², 500² and
1000² x 12 under both link models, and the plain networkx program of the paper preset at 200²
(``pipeline/bench_city.py``; minutes).
"""

from __future__ import annotations

import contextlib
import io
import json
import os
import resource
import sys
import tempfile
import time
import tracemalloc
from pathlib import Path

import numpy as np
from pyproj import CRS

import bvlos
from bvlos.config.parameters import DroneProfile
from bvlos.grid import Grid
from bvlos.ingest.obstacles import obstacle_blocked
from bvlos.model.link import link_reliability, visible_pairs
from bvlos.model.risk import ground_risk
from bvlos.plan.graph import DependabilityGraph, build_graph
from bvlos.plan.route import solve_route

ROOT = Path(__file__).resolve().parents[1]


def synthetic(n: int = 200, m: int = 200, h: int = 12, towers: int = 200, seed: int = 0) -> dict[str, object]:
    rng = np.random.default_rng(seed)
    grid = Grid.from_bounds([0, 0, n * 10.0, m * 10.0], CRS.from_epsg(32635), 10.0, h * 10.0)
    obstacles = np.where(rng.random((m, n)) < 0.2, rng.uniform(3, 60, (m, n)), 0.0)
    residents = rng.gamma(0.5, 2.0, (m, n))
    free = ~obstacle_blocked(obstacles, grid)
    start, goal = (2, 2, 6), (n - 3, m - 3, 6)
    for x, y, _ in (start, goal):
        free[:, y, x] = True
    tc, tr = rng.integers(0, n, towers), rng.integers(0, m, towers)
    tc[:2], tr[:2] = [start[0], goal[0]], [start[1], goal[1]]  # the ends see a tower

    def build() -> tuple[DependabilityGraph, np.ndarray]:
        cell, tower = visible_pairs(free, tc, tr)
        x, y, z = cell % n, (cell // n) % m, cell // (m * n) + 1
        link = link_reliability(x - tc[tower], y - tr[tower], z, grid.cell_size, "urban")
        safeness = 1.0 - ground_risk(residents, grid.cell_size, h, DroneProfile())
        return build_graph(grid.shape3d, cell, tower, link, safeness), cell

    def flat(c: tuple[int, int, int]) -> int:
        return (c[2] - 1) * m * n + c[1] * n + c[0]

    t0 = time.perf_counter()
    graph, cell = build()
    t1 = time.perf_counter()
    route = solve_route(graph, flat(start), flat(goal))
    t2 = time.perf_counter()
    del graph
    tracemalloc.start()  # a second, traced run for the peak memory (tracing slows it down)
    graph, cell = build()
    solve_route(graph, flat(start), flat(goal))
    _, peak = tracemalloc.get_traced_memory()
    tracemalloc.stop()
    return {
        "box": [n, m, h],
        "towers": towers,
        "vertices": graph.n_vertices,
        "edges": graph.n_edges,
        "cell_vertices": graph.n_cells,
        "pair_vertices": int(cell.size),
        "build_s": round(t1 - t0, 3),
        "solve_s": round(t2 - t1, 3),
        "peak_traced_mib": round(peak / 2**20, 1),
        "route_cells": int(len(route.cells)),
        "route_cost": round(route.cost, 3),
    }


def physical_synthetic(n: int = 200, m: int = 200, h: int = 12, towers: int = 200, seed: int = 0) -> dict[str, object]:
    """The same box under the physical model (k = 4 strongest towers, obstacle line of sight), built
    through the pipeline's own ``build_area_graph``."""
    import pandas as pd

    from bvlos.config.parse import area_from_dict
    from bvlos.ingest.layers import Layers
    from bvlos.ingest.towers import towers_from_cells
    from bvlos.workflow.missions import build_area_graph

    rng = np.random.default_rng(seed)
    with tempfile.TemporaryDirectory() as tmp:
        csv = Path(tmp) / "towers.csv"
        csv.write_text("radio,mcc,net,area,cell,unit,lon,lat\n")
        area = area_from_dict(
            {
                "name": "bench-physical", "crs": "EPSG:32635",
                "bounds": [385000, 6670000, 385000 + 10 * n, 6670000 + 10 * m],
                "cell_size_m": 10, "ceiling_m": 10 * h, "sources": {"towers": [str(csv)]},
                "link": {"model": "physical", "line_of_sight": "obstacles"},
            },
            Path(tmp) / "bench.toml",
        )  # fmt: skip
    grid = area.grid
    obstacles = np.where(rng.random((m, n)) < 0.2, rng.uniform(3, 60, (m, n)), 0.0)
    free = ~obstacle_blocked(obstacles, grid)
    risk = ground_risk(rng.gamma(0.5, 2.0, (m, n)), grid.cell_size, h, DroneProfile())
    layers = Layers(grid=grid, obstacles=obstacles, nofly=np.zeros(grid.shape3d, bool),
                    population=np.zeros(grid.shape, np.float32), risk=risk, free=free)  # fmt: skip
    x, y = grid.centre_of(rng.integers(0, n, towers), rng.integers(0, m, towers))
    lon, lat = grid.to_lonlat(x, y)
    cells = pd.DataFrame({"lon": lon, "lat": lat, "radio": "LTE", "source_id": [f"s{i}" for i in range(towers)]})
    site = towers_from_cells(cells, grid, reach=500)
    t0 = time.perf_counter()
    graph = build_area_graph(area, layers, site)
    t1 = time.perf_counter()
    return {"box": [n, m, h], "towers": len(site), "max_towers": 4, "vertices": graph.n_vertices,
            "edges": graph.n_edges, "build_s": round(t1 - t0, 3)}  # fmt: skip


def real_helsinki() -> dict[str, object] | None:
    data = Path(os.environ.get("BVLOS_REAL_DATA", ROOT.parent / "shared" / "data"))
    if not (data / "helsinki").is_dir():
        return None
    from bvlos.cli import main

    h = data / "helsinki"
    with tempfile.TemporaryDirectory() as tmp:
        area = Path(tmp) / "area.toml"
        area.write_text(
            "\n".join(
                [
                    'name = "bench"',
                    "bbox = [24.93518, 60.16416, 24.95341, 60.17911]",
                    "cell_size_m = 10",
                    "[sources]",
                    f'buildings = "{h / "helsinki_centre_small.osm.pbf"}"',
                    f'towers = ["{h / "opencellid_helsinki_centre.csv"}"]',
                    f'population = "{h / "population_hsy_2015_250m_epsg3879.tif"}"',
                    "[[missions]]",
                    'name = "sw-to-ne"',
                    "start = [24.9390, 60.1652, 100]",
                    "goal = [24.9502, 60.1775, 100]",
                ]
            )
            + "\n"
        )
        t0 = time.perf_counter()
        with contextlib.redirect_stdout(io.StringIO()):  # keep stdout pure JSON
            code = main(["-q", "route", str(area), "--out", str(Path(tmp) / "out"), "--no-cache"])  # a cold run
        return {
            "area": "helsinki small extract, real OpenCelliD + HSY",
            "exit": code,
            "route_command_s": round(time.perf_counter() - t0, 3),
        }


def ingest_large_helsinki() -> dict[str, object] | None:
    """Read + layers + towers of the large Helsinki extract, the region's OpenCelliD file and the HSY raster."""
    data = Path(os.environ.get("BVLOS_REAL_DATA", ROOT.parent / "shared" / "data"))
    if not (data / "helsinki").is_dir():
        return None
    from bvlos.config.parse import area_from_dict

    h = data / "helsinki"
    area = area_from_dict(
        {
            "name": "bench-ingest", "bbox": [24.93018, 60.15916, 24.95841, 60.18411], "cell_size_m": 10,
            "sources": {
                "buildings": str(h / "helsinki_centre_large.osm.pbf"),
                "towers": [str(h / "opencellid_helsinki_region.csv")],
                "population": str(h / "population_hsy_2015_250m_epsg3879.tif"),
            },
        },
        ROOT / "bench.toml",
    )  # fmt: skip
    t0 = time.perf_counter()
    inputs = bvlos.read_inputs(area)
    t1 = time.perf_counter()
    layers = bvlos.build_layers(area, inputs)
    towers = bvlos.build_towers(area, inputs)
    t2 = time.perf_counter()
    return {
        "buildings": len(inputs.buildings) if inputs.buildings is not None else 0,
        "tower_rows": len(inputs.tower_rows), "towers": len(towers),
        "residents": round(float(layers.population.sum())),
        "read_s": round(t1 - t0, 3), "layers_s": round(t2 - t1, 3), "total_s": round(t2 - t0, 3),
    }  # fmt: skip


def batch_helsinki(workers: int = 2) -> dict[str, object] | None:
    """``bvlos batch`` over the 20 areas of ``make_batch_areas.py``: wall times serial (no cache), on ``workers``
    Dask workers (cold cache, then the second run on the warm cache), and serial on the warm cache."""
    import importlib.util
    import shutil

    from bvlos.cli import main as cli
    from bvlos.workflow.batch import dask_available
    from bvlos.workflow.outcomes import SUMMARY_NAME

    data = Path(os.environ.get("BVLOS_REAL_DATA", ROOT.parent / "shared" / "data"))
    if not (data / "helsinki").is_dir():
        return None
    spec = importlib.util.spec_from_file_location(
        "make_batch_areas", ROOT / "pipeline" / "scripts" / "make_batch_areas.py"
    )
    assert spec is not None and spec.loader is not None
    script = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(script)
    work = ROOT / "build" / "bench-batch"
    files = [str(p) for p in script.main(work / "areas")]
    cache = work / "cache"
    shutil.rmtree(cache, ignore_errors=True)

    def run(name: str, *args: str) -> dict[str, object]:
        out = work / name
        t0 = time.perf_counter()
        with contextlib.redirect_stdout(io.StringIO()):  # keep stdout pure JSON
            code = cli(["-q", "batch", *files, "--out", str(out), *args])
        seconds = time.perf_counter() - t0
        statuses = [line.split(",")[3] for line in (out / SUMMARY_NAME).read_text().splitlines()[1:]]
        return {
            "exit": code,
            "wall_s": round(seconds, 1),
            "load_1min_after": round(os.getloadavg()[0], 1),  # other work on the machine slows the run down
            "ok": statuses.count("ok"),
            "not_ok": len(statuses) - statuses.count("ok"),
        }

    def content(p: Path) -> bytes:  # a manifest without its run section (timings), as the tests compare them
        if p.name != "manifest.json":
            return p.read_bytes()
        return json.dumps({k: v for k, v in json.loads(p.read_text()).items() if k != "run"}, sort_keys=True).encode()

    def outputs(name: str) -> dict[str, bytes]:
        folder = work / name
        return {str(p.relative_to(folder)): content(p) for p in sorted(folder.rglob("*"))
                if p.is_file() and p.name != SUMMARY_NAME}  # fmt: skip

    result: dict[str, object] = {"areas": len(files), "missions": 10 * len(files), "dask": dask_available(),
                                 "cpus": os.cpu_count(), "load_1min_before": round(os.getloadavg()[0], 1)}  # fmt: skip
    result["serial_no_cache"] = run("serial", "--workers", "1", "--no-cache")
    reference, same = outputs("serial"), []
    for name, label, args in [
        ("dask", f"workers_{workers}_cold_cache", ["--workers", str(workers)]),
        ("dask", f"workers_{workers}_second_run", ["--workers", str(workers)]),
        ("serial", "serial_second_run", ["--workers", "1"]),
    ]:
        result[label] = run(name, *args, "--cache", str(cache))
        same.append(outputs(name) == reference)
    result["identical_outputs"] = all(same)
    result["cache_mib"] = round(sum(p.stat().st_size for p in cache.rglob("*") if p.is_file()) / 2**20, 1)
    result["peak_child_rss_mib"] = round(resource.getrusage(resource.RUSAGE_CHILDREN).ru_maxrss / 1024, 1)
    return result


def write_synthetic_area(
    folder: Path, n: int, m: int, h: int, towers: int, seed: int = 0, missions: int = 1, link: str = "paper"
) -> Path:
    """An area file on disk: an n x m box of 10 m cells in UTM 35N, h levels, ``towers`` OpenCelliD rows at random
    ground cells, 2 x 2-cell buildings over about 20 % of the ground (3-60 m), and ``missions``
    missions at 70 m (above every building)."""
    rng = np.random.default_rng(seed)
    folder.mkdir(parents=True, exist_ok=True)
    x0, y1, ell = 385000.0, 6672000.0 + 10.0 * m, 10.0
    grid = Grid.from_bounds([x0, y1 - ell * m, x0 + ell * n, y1], CRS.from_epsg(32635), ell, h * ell)
    col, row = rng.integers(0, n, towers), rng.integers(0, m, towers)
    lon, lat = grid.to_lonlat(*grid.centre_of(col, row))
    lines = ["radio,mcc,net,area,cell,unit,lon,lat,range,samples,changeable,created,updated,averageSignal"]
    lines += [f"LTE,244,91,1,{i},0,{a:.7f},{b:.7f},1000,5,1,1600000000,1600000000,0" for i, (a, b) in
              enumerate(zip(lon, lat, strict=True))]  # fmt: skip
    (folder / "towers.csv").write_text("\n".join(lines) + "\n")
    count = int(0.2 * n * m / 4)
    bx, by = rng.integers(0, n - 2, count), rng.integers(0, m - 2, count)
    features = [
        {"type": "Feature", "properties": {"height": float(rng.uniform(3, 60))},
         "geometry": {"type": "Polygon", "coordinates": [[
             [x0 + ell * a + 1, y1 - ell * b - 1], [x0 + ell * (a + 2) - 1, y1 - ell * b - 1],
             [x0 + ell * (a + 2) - 1, y1 - ell * (b + 2) + 1], [x0 + ell * a + 1, y1 - ell * (b + 2) + 1],
             [x0 + ell * a + 1, y1 - ell * b - 1]]]}}
        for a, b in zip(bx.tolist(), by.tolist(), strict=True)
    ]  # fmt: skip
    crs = {"type": "name", "properties": {"name": "urn:ogc:def:crs:EPSG::32635"}}
    (folder / "buildings.geojson").write_text(
        json.dumps({"type": "FeatureCollection", "crs": crs, "features": features})
    )
    text = [
        'name = "synthetic"', 'crs = "EPSG:32635"', f"bounds = [{x0}, {y1 - ell * m}, {x0 + ell * n}, {y1}]",
        "cell_size_m = 10", f"ceiling_m = {h * ell}", "[sources]", 'towers = ["towers.csv"]',
        'buildings = "buildings.geojson"', f'[link]\nmodel = "{link}"',
    ]  # fmt: skip
    ends = rng.integers(1, min(n, m) - 1, (missions, 4))
    for i, (a, b, c, d) in enumerate(ends.tolist()):
        (sa, sb), (ga, gb) = (grid.to_lonlat(*grid.centre_of(a, b)), grid.to_lonlat(*grid.centre_of(c, d)))
        text += ["[[missions]]", f'name = "m{i}"', f"start = [{float(sa):.7f}, {float(sb):.7f}, 70]",
                 f"goal = [{float(ga):.7f}, {float(gb):.7f}, 70]"]  # fmt: skip
    path = folder / "synthetic.toml"
    path.write_text("\n".join(text) + "\n")
    return path


def _rss_mib() -> float:
    for line in Path("/proc/self/status").read_text().splitlines():
        if line.startswith("VmRSS:"):
            return int(line.split()[1]) / 1024
    return float("nan")


def _plan_child(area_file: str) -> None:
    """In a child process: plan an area, print the estimate, the baseline and the peak RSS as JSON."""
    import warnings

    from bvlos.workflow.estimate import estimate_memory

    warnings.simplefilter("ignore")
    area = bvlos.read_area(area_file)
    base = _rss_mib()
    plan = bvlos.plan_area(area, max_memory_bytes=2**50)
    est = estimate_memory(area, plan.layers.free, plan.towers.col, plan.towers.row)
    peak = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024
    print(json.dumps({"estimate_mib": round(est.total_bytes / 2**20, 1), "pairs": est.pairs,
                      "pair_vertices": int(plan.search.n_pairs), "baseline_rss_mib": round(base, 1),
                      "peak_rss_mib": round(peak, 1)}))  # fmt: skip


def memory_estimate_vs_peak(boxes: tuple[tuple[int, int, int, int, str], ...] | None = None) -> list[dict[str, object]]:
    """The memory guard's estimate against the measured peak RSS (above the process's RSS before planning), for
    synthetic boxes (n, m, h, towers, link model), each planned in a child process."""
    import subprocess

    boxes = boxes or ((100, 100, 12, 50, "paper"), (200, 200, 12, 200, "paper"), (300, 300, 12, 400, "paper"),
                      (200, 200, 12, 200, "physical"))  # fmt: skip
    out = []
    for n, m, h, towers, link in boxes:
        with tempfile.TemporaryDirectory() as tmp:
            area = write_synthetic_area(Path(tmp), n, m, h, towers, link=link)
            code = (
                f"import sys; sys.path.insert(0, {str(ROOT / 'pipeline')!r}); import bench; "
                f"bench._plan_child({str(area)!r})"
            )
            done = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=False)
            if done.returncode:
                raise RuntimeError(done.stderr[-2000:])
            row = json.loads(done.stdout.strip().splitlines()[-1])
        used = row["peak_rss_mib"] - row["baseline_rss_mib"]
        row.update(box=[n, m, h], towers=towers, link=link, used_mib=round(used, 1),
                   estimate_over_used=round(row["estimate_mib"] / used, 2))  # fmt: skip
        out.append(row)
    sample = ROOT / "pipeline" / "areas" / "helsinki.toml"
    done = subprocess.run(
        [sys.executable, "-c", f"import sys; sys.path.insert(0, {str(ROOT / 'pipeline')!r}); import bench; "
         f"bench._plan_child({str(sample)!r})"], capture_output=True, text=True, check=True,
    )  # fmt: skip
    row = json.loads(done.stdout.strip().splitlines()[-1])
    used = row["peak_rss_mib"] - row["baseline_rss_mib"]
    row.update(area="helsinki sample (paper preset)", used_mib=round(used, 1),
               estimate_over_used=round(row["estimate_mib"] / used, 2))  # fmt: skip
    out.append(row)
    return out


def _route_child(area: Path, out: Path, *extra: str) -> dict[str, object]:
    """``bvlos -q route --no-cache`` (a cold run) in a child process: exit status, seconds, peak RSS, the error line."""
    import subprocess

    code = (
        "import resource, sys, time; from bvlos.cli import main; t0 = time.perf_counter(); "
        f"rc = main(['-q', 'route', {str(area)!r}, '--out', {str(out)!r}, '--no-cache', *{list(extra)!r}]); "
        "print(f'@@ {rc} {time.perf_counter() - t0:.3f} {resource.getrusage(resource.RUSAGE_SELF).ru_maxrss}')"
    )
    done = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=False)
    tail = [line for line in done.stdout.splitlines() if line.startswith("@@ ")]
    if not tail:
        raise RuntimeError(done.stderr[-2000:])
    _, rc, seconds, rss = tail[-1].split()
    return {"exit": int(rc), "seconds": float(seconds), "peak_rss_mib": round(int(rss) / 1024, 1),
            "error": done.stderr.strip()[:300]}  # fmt: skip


def many_missions(count: int = 10_000, seed: int = 0) -> dict[str, object]:
    """``count`` missions between random free cells at 100 m in the sample Helsinki area under the paper preset
    (``helsinki-paper.toml``), planned and written."""
    import warnings

    rng = np.random.default_rng(seed)
    sample = ROOT / "pipeline" / "areas" / "helsinki-paper.toml"
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        area = bvlos.read_area(sample)
        layers = bvlos.build_layers(area, bvlos.read_inputs(area))
    grid = area.grid
    z = 10
    ys, xs = np.nonzero(layers.free[z - 1])
    pick = rng.integers(0, xs.size, (count, 2))
    lon, lat = grid.to_lonlat(*grid.centre_of(xs[pick], ys[pick]))
    text = sample.read_text().split("[[missions]]")[0].replace("../../sample_data", str(ROOT / "sample_data"))
    for i in range(count):
        if pick[i, 0] == pick[i, 1]:
            continue
        text += (f'[[missions]]\nname = "m{i:05d}"\nstart = [{lon[i, 0]:.7f}, {lat[i, 0]:.7f}, {z * 10}]\n'
                 f"goal = [{lon[i, 1]:.7f}, {lat[i, 1]:.7f}, {z * 10}]\n")  # fmt: skip
    with tempfile.TemporaryDirectory() as tmp:
        path = Path(tmp) / "many.toml"
        path.write_text(text)
        return {"missions": count, **_route_child(path, Path(tmp) / "out")}


def million_towers(rows: int = 1_000_000, seed: int = 0) -> dict[str, object]:
    """A million OpenCelliD rows spread across Finland, then all inside the sample Helsinki box: the first plans,
    the second is refused up front (the memory guard, once the towers are known)."""
    rng = np.random.default_rng(seed)
    sample = ROOT / "pipeline" / "areas" / "helsinki.toml"
    base = sample.read_text().replace("../../sample_data", str(ROOT / "sample_data"))
    header = "radio,mcc,net,area,cell,unit,lon,lat,range,samples,changeable,created,updated,averageSignal\n"
    out: dict[str, object] = {"rows": rows}
    boxes = {"across_finland": (20.6, 59.8, 31.5, 70.0), "inside_one_box": (24.93518, 60.16416, 24.95341, 60.17911)}
    for label, (w, s, e, n) in boxes.items():
        lon, lat = rng.uniform(w, e, rows), rng.uniform(s, n, rows)
        with tempfile.TemporaryDirectory() as tmp:
            csv = Path(tmp) / "cells.csv"
            with csv.open("w") as f:
                f.write(header)
                f.writelines(f"LTE,244,91,1,{i},0,{a:.6f},{b:.6f},1000,5,1,1600000000,1600000000,0\n"
                             for i, (a, b) in enumerate(zip(lon, lat, strict=True)))  # fmt: skip
            area = Path(tmp) / "area.toml"
            area.write_text(base.replace(f'towers = ["{ROOT / "sample_data"}/helsinki/scenario_towers.csv"]',
                                         f'towers = ["{csv}"]'))  # fmt: skip
            out[label] = _route_child(area, Path(tmp) / "out")
    return out


def terrain_monaco(repeats: int = 5) -> dict[str, object] | None:
    """``pipeline/areas/monaco.toml`` planned over its SRTM terrain (stage times), and the searches of its missions on
    the same graph with and without the terrain's per-move climb in the kernels (median of ``repeats``)."""
    area = ROOT / "pipeline" / "areas" / "monaco.toml"
    data = Path(os.environ.get("BVLOS_REAL_DATA", ROOT.parent / "shared" / "data"))
    if not (data / "monaco").is_dir():
        return None
    from bvlos.plan.search import build_implicit_graph, solve_implicit
    from bvlos.workflow.missions import flight_rules

    t0 = time.perf_counter()
    plan = bvlos.plan_area(area)
    total = time.perf_counter() - t0
    layers, a = plan.layers, plan.area
    h, m, n = a.grid.shape3d
    ends = [
        (int((c[0][2] - 1) * m * n + c[0][1] * n + c[0][0]), int((c[-1][2] - 1) * m * n + c[-1][1] * n + c[-1][0]))
        for c in (r.route.cells for r in plan.results if r.route is not None)
    ]
    out: dict[str, object] = {
        "area": "pipeline/areas/monaco.toml (SRTM3, physical link)",
        "plan_area_s": round(total, 3),
        "stages_s": {k: round(v, 3) for k, v in plan.timings.items()},
        "statuses": [r.status for r in plan.results],
    }
    for name, ground in (("search_flat_costs_s", None), ("search_terrain_costs_s", layers.terrain.high)):
        graph = build_implicit_graph(
            plan.cube_towers, 1.0 - layers.risk, layers.free, objective=a.objective, rules=flight_rules(a),
            cell_size=a.grid.cell_size, ground=ground,
        )  # fmt: skip
        times = []
        for _ in range(repeats):
            t0 = time.perf_counter()
            for start, goal in ends:
                solve_implicit(graph, start, [goal])
            times.append(time.perf_counter() - t0)
        out[name] = round(float(np.median(times)), 4)
    return out


def main() -> None:
    result: dict[str, object] = {"synthetic_200x200x12_200_towers": synthetic()}
    terrain = terrain_monaco()
    if terrain is not None:
        result["terrain_monaco"] = terrain
    result["physical_200x200x12_200_towers"] = physical_synthetic()
    real = real_helsinki()
    if real is not None:
        result["real_helsinki"] = real
    ingest = ingest_large_helsinki()
    if ingest is not None:
        result["ingest_large_helsinki_region_cells_hsy"] = ingest
    result["memory_estimate_vs_peak"] = memory_estimate_vs_peak()
    result["million_opencellid_rows"] = million_towers()
    result["missions_10000_helsinki_sample"] = many_missions()
    batch = batch_helsinki()
    if batch is not None:
        result["batch_20_areas_200_missions"] = batch
    result["peak_rss_mib"] = round(resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024, 1)
    # the synthetic city box from files, 200² to 1000² x 12, the three link models, each run in its own process
    sys.path.insert(0, str(Path(__file__).resolve().parent))
    from bench_city import black_box

    result["city_black_box"] = black_box(
        models=("paper", "physical", "3gpp"), modes=("plan_area", "explicit", "networkx")
    )
    json.dump(result, sys.stdout, indent=1)
    print()


if __name__ == "__main__":
    main()
