"""Benchmark of the implicit search at city scale: prints one JSON object.

A synthetic 1000 x 1000 x 12 box of 10 m cells (10 km x 10 km, ceiling 120 m), paper preset:
40 towers per km² (4,000 towers at random ground cells), 20 % of the ground cells built up
(heights 5-60 m), random population. Timed, with the peak RSS of each stage (VmHWM, reset
between stages through /proc/self/clear_refs where the kernel allows it):

- the pairs (``visible_pairs``), their links, ``CubeTowers.from_pairs`` and ``build_implicit_graph``;
- the first call of the search on a tiny box (numba compile, or loading its cache);
- one 2 km mission at 60 m, and one box-diagonal mission at 60 m, each with Dijkstra (bidirectional, or one way) and
  with A* (``astar``: ``bvlos.plan.bound``, issue 26);
- the 2 km mission again with the time-aware forward search (``bvlos.plan.timed``, issue 24): with an empty time
  mask, and with a switching zone of 400 m × 400 m across its middle, active from 60 s after the departure (the
  drone reaches it at about 70 s at 12 m/s), each also as A*; beside it the static searches with the zone ignored and
  blocked.

Usage: ``python pipeline/bench_search.py [--size 1000] [--towers-per-km2 40] [--one-way] [--cold]``;
``--one-way`` times the one-way search instead of the bidirectional one (the default for one goal);
``--cold`` compiles into a fresh numba cache directory, so the first call includes compilation.
"""

from __future__ import annotations

import argparse
import json
import os
import sys
import tempfile
import time

from bench_city import peak_mib, reset_peak  # the same peak-RSS probe, one copy


def main() -> None:
    parser = argparse.ArgumentParser()
    parser.add_argument("--size", type=int, default=1000, help="n = m, cells")
    parser.add_argument("--levels", type=int, default=12)
    parser.add_argument("--towers-per-km2", type=float, default=40.0)
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--one-way", action="store_true", help="the one-way search, not the bidirectional one")
    parser.add_argument("--cold", action="store_true", help="compile numba functions into a fresh cache")
    args = parser.parse_args()
    if args.cold:
        os.environ["NUMBA_CACHE_DIR"] = tempfile.mkdtemp(prefix="bvlos-numba-")

    import numpy as np  # after NUMBA_CACHE_DIR is set
    from pyproj import CRS

    from bvlos.config.parameters import DroneProfile
    from bvlos.grid import Grid
    from bvlos.ingest.obstacles import obstacle_blocked
    from bvlos.model.link import link_reliability, visible_pairs
    from bvlos.model.risk import ground_risk
    from bvlos.plan.cubetowers import CubeTowers
    from bvlos.plan.search import build_implicit_graph, solve_implicit, without_cubes
    from bvlos.plan.timed import solve_timed, time_mask

    n = m = args.size
    h = args.levels
    ell = 10.0
    rng = np.random.default_rng(args.seed)
    result: dict[str, object] = {"box": [n, m, h], "cell_size_m": ell, "bidirectional": not args.one_way}
    stages: dict[str, dict[str, float]] = {}
    can_reset = reset_peak()
    result["peak_reset_per_stage"] = can_reset

    cpu0 = [time.process_time()]

    def stage(name: str, t0: float) -> None:
        cpu = time.process_time()
        stages[name] = {
            "s": round(time.perf_counter() - t0, 3),
            "cpu_s": round(cpu - cpu0[0], 3),
            "peak_rss_mib": peak_mib(),
        }
        reset_peak()
        cpu0[0] = time.process_time()

    result["load_average_at_start"] = os.getloadavg()[0]
    t0 = time.perf_counter()
    grid = Grid.from_bounds([0, 0, n * ell, m * ell], CRS.from_epsg(32635), ell, h * ell)
    obstacles = np.where(rng.random((m, n)) < 0.2, rng.uniform(5, 60, (m, n)), 0.0)
    free = ~obstacle_blocked(obstacles, grid)
    residents = rng.gamma(0.5, 2.0, (m, n))
    safeness = 1.0 - ground_risk(residents, grid.cell_size, h, DroneProfile())
    n_towers = int(round(args.towers_per_km2 * (n * ell / 1000) * (m * ell / 1000)))
    tc, tr = rng.integers(0, n, n_towers), rng.integers(0, m, n_towers)
    z6 = 6
    mid = m // 2
    short = ((n // 2 - 100, mid, z6), (n // 2 + 100, mid, z6))  # 200 cells = 2 km
    diagonal = ((2, 2, z6), (n - 3, m - 3, z6))
    ends = [*short, *diagonal]
    for i, (x, y, _) in enumerate(ends):
        free[:, y, x] = True
        tc[i], tr[i] = x, y  # every end sees a tower
    result["towers"] = n_towers
    stage("layers", t0)

    t0 = time.perf_counter()
    cell, tower = visible_pairs(free, tc, tr)
    stage("visible_pairs", t0)
    t0 = time.perf_counter()
    x, y, z = cell % n, (cell // n) % m, cell // (m * n) + 1
    link = link_reliability(x - tc[tower], y - tr[tower], z, ell, "urban")
    del x, y, z
    stage("link_reliability", t0)
    t0 = time.perf_counter()
    towers = CubeTowers.from_pairs(grid.shape3d, cell, tower, link, 0.5)
    del cell, tower, link
    stage("cube_towers", t0)
    t0 = time.perf_counter()
    graph = build_implicit_graph(towers, safeness, free, cell_size=ell)
    stage("build_implicit_graph", t0)
    result["pairs"] = graph.n_pairs
    result["cell_vertices"] = graph.n_cells
    result["cubes"] = graph.n_cubes

    t0 = time.perf_counter()
    tiny = np.ones((1, 3, 3), dtype=bool)
    tiny_towers = CubeTowers.from_pairs((1, 3, 3), np.arange(9), np.zeros(9, np.int64), np.full(9, 0.9))
    solve_implicit(build_implicit_graph(tiny_towers, np.ones((1, 3, 3)), tiny), 0, [8])
    stage("first_call_compile_or_cache_load", t0)

    def flat(c: tuple[int, int, int]) -> int:
        return (c[2] - 1) * m * n + c[1] * n + c[0]

    for name, (s, g) in [("search_2km", short), ("search_diagonal", diagonal)]:
        for astar in (False, True):  # Dijkstra (bidirectional or one way), then A* (bvlos.plan.bound, issue 26)
            key = f"{name}_astar" if astar else name
            reset_peak()
            cpu0[0] = time.process_time()
            t0 = time.perf_counter()
            counts: dict[str, int] = {}
            if astar:
                (route,) = solve_implicit(graph, flat(s), [flat(g)], astar=True, stats=counts)
            else:
                (route,) = solve_implicit(graph, flat(s), [flat(g)], bidirectional=not args.one_way, stats=counts)
            stage(key, t0)
            stages[key].update(
                settled_vertices=counts["settled"],
                route_cells=len(route.cells),
                handovers=route.handovers,
                cost=round(route.cost, 4),
                weighted_cost=route.weighted_cost,
            )
    # the time-aware search on the 2 km mission (issue 24)
    (s, g) = short
    zx, zy = np.meshgrid(np.arange(n // 2 - 20, n // 2 + 20), np.arange(mid - 20, mid + 20))
    zone = np.concatenate([(z - 1) * m * n + zy.ravel() * n + zx.ravel() for z in range(1, h + 1)]).astype(np.int64)
    for name, intervals in [("timed_2km_empty_mask", np.zeros((0, 2))), ("timed_2km_zone", np.array([[60.0, 7200.0]]))]:
        mask = time_mask(grid.shape3d, [zone], [intervals], 60.0)
        reset_peak()
        cpu0[0] = time.process_time()
        t0 = time.perf_counter()
        timed = solve_timed(graph, flat(s), [flat(g)], mask, cruise_speed_mps=12.0, cell_size=ell)
        stage(name, t0)
        t0 = time.perf_counter()
        timed_astar = solve_timed(graph, flat(s), [flat(g)], mask, cruise_speed_mps=12.0, cell_size=ell, astar=True)
        stage(f"{name}_astar", t0)
        assert timed_astar is not None
        stages[f"{name}_astar"].update(settled_vertices=timed_astar.settled, cost=round(timed_astar.route.cost, 4))
        assert timed is not None
        stages[name].update(
            settled_vertices=timed.settled, refused_moves=timed.refused, route_cells=len(timed.route.cells),
            cost=round(timed.route.cost, 4), arrival_s=round(float(timed.times_s[-1]), 1),
        )  # fmt: skip
    t0 = time.perf_counter()
    (blocked,) = solve_implicit(without_cubes(graph, zone), flat(s), [flat(g)], bidirectional=not args.one_way)
    stage("static_2km_zone_blocked", t0)
    stages["static_2km_zone_blocked"].update(cost=round(blocked.cost, 4), route_cells=len(blocked.cells))
    result["stages"] = stages
    result["total_s"] = round(sum(v["s"] for v in stages.values()), 3)
    result["load_average_at_end"] = os.getloadavg()[0]
    json.dump(result, sys.stdout, indent=2)
    sys.stdout.write("\n")


if __name__ == "__main__":
    main()
