"""Benchmark of the first run on a fresh machine: the numba compilation ``bvlos route`` pays; prints one JSON object.

For each area, ``bvlos route AREA --out TMP --no-cache`` runs in a child process twice with the same, new
``NUMBA_CACHE_DIR`` (a temporary folder): first cold (every kernel compiled, what a new user pays once), then
warm (every kernel loaded from that cache, what every later run pays); then twice with a new stage cache
(``--cache TMP``), which stores the stages and then reuses them: the reused layers and pairs are read-only memory
maps, a numba type of their own, and these runs too should compile nothing. Each run reports its wall time (the
process, interpreter start and imports included), the seconds inside ``main`` and numba's own compile events
(``numba:compile``, one per function and signature compiled): the compiled functions with their signatures, the
seconds of each (self: without the functions it compiled inside, and inclusive), the functions compiled for more
than one signature (each a second compilation), and the sum (the compile seconds of the run; the rest of the cold
run's extra time is numba's type inference and LLVM work outside those events, and the cache files written).
A warm run compiles nothing: any event there is a kernel the cache missed.

The areas: ``pipeline/areas/helsinki-real.toml`` (the real data of ``../shared/data``, physical model; skipped when
the data is absent), ``pipeline/areas/helsinki.toml`` (the sample data, paper preset) and a small synthetic area
(20 x 20 x 4 cubes, the tests' ``small`` area, paper preset), or those given.

Usage: ``python pipeline/bench_compile.py [AREA_FILE ...] [--top 15] [--quick]``; one area at a time (the machine's
cores are the compiler's); ``--quick``: the cold and warm runs only.
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
REAL_DATA = ROOT.parent / "shared" / "data"


def _child(argv: list[str]) -> None:
    """In the child: run ``bvlos ARGV`` with numba's compile events and cache loads recorded; one JSON line last."""
    t_start = time.perf_counter()
    from numba.core import caching, event

    stack: list[list[object]] = []  # [key, start, seconds of the children]
    compiled: list[dict[str, object]] = []

    class Listener(event.Listener):
        def on_start(self, ev: event.Event) -> None:
            stack.append([_key(ev.data), time.perf_counter(), 0.0])

        def on_end(self, ev: event.Event) -> None:
            key, t0, inner = stack.pop()
            seconds = time.perf_counter() - float(t0)  # type: ignore[arg-type]
            if stack:
                stack[-1][2] = float(stack[-1][2]) + seconds  # type: ignore[arg-type]
            compiled.append({
                "function": key[0], "signature": key[1], "depth": len(stack),
                "self_s": round(seconds - float(inner), 3), "inclusive_s": round(seconds, 3),  # type: ignore[arg-type]
            })  # fmt: skip

    event.register("numba:compile", Listener())
    loads: dict[str, float] = {}
    load_overload = caching.Cache.load_overload

    def timed_load(self: caching.Cache, sig: object, target_context: object) -> object:
        t0 = time.perf_counter()
        try:
            return load_overload(self, sig, target_context)
        finally:
            name = f"{self._py_func.__module__}.{self._py_func.__qualname__}"
            loads[name] = round(loads.get(name, 0.0) + time.perf_counter() - t0, 4)

    caching.Cache.load_overload = timed_load  # type: ignore[method-assign]
    t_import = time.perf_counter()
    from bvlos.cli import main

    imported = time.perf_counter() - t_import
    t_main = time.perf_counter()
    status = main(argv)
    seconds_main = time.perf_counter() - t_main
    print(json.dumps({
        "status": status, "import_s": round(imported, 3), "main_s": round(seconds_main, 3),
        "child_s": round(time.perf_counter() - t_start, 3), "compiled": compiled,
        "cache_load_s": round(sum(loads.values()), 3), "cache_loads": len(loads),
    }))  # fmt: skip


def _key(data: dict[str, object]) -> tuple[str, str]:
    dispatcher = data["dispatcher"]
    func = dispatcher.py_func  # type: ignore[attr-defined]
    args = ", ".join(str(a) for a in data["args"])  # type: ignore[attr-defined]
    return f"{func.__module__}.{func.__qualname__}", f"({args})"


def run_cli(argv: list[str], cache_dir: str | None) -> dict[str, object]:
    """One child process of ``bvlos ARGV`` (``{out}`` in ARGV: a temporary folder), ``NUMBA_CACHE_DIR=cache_dir``
    (numba's default cache when None)."""
    env = {**os.environ, "PYTHONPATH": str(ROOT / "src")}
    env.pop("NUMBA_CACHE_DIR", None)
    if cache_dir is not None:
        env["NUMBA_CACHE_DIR"] = cache_dir
    with tempfile.TemporaryDirectory(prefix="bvlos-bench-compile-") as tmp:
        argv = [a.replace("{out}", str(Path(tmp) / "out")) for a in argv]
        t0 = time.perf_counter()
        proc = subprocess.run(
            [sys.executable, __file__, "--child", *argv], env=env, capture_output=True, text=True, check=False
        )
        wall = time.perf_counter() - t0
    lines = [ln for ln in proc.stdout.splitlines() if ln.startswith("{")]
    if not lines:
        raise SystemExit(f"bench_compile: bvlos {' '.join(argv)} failed:\n{proc.stderr[-3000:]}")
    child = json.loads(lines[-1])
    child["wall_s"] = round(wall, 3)
    return child


def _summary(run: dict[str, object], top: int) -> dict[str, object]:
    compiled: list[dict[str, object]] = run.pop("compiled")  # type: ignore[assignment]
    per_function: dict[str, dict[str, float]] = {}
    for c in compiled:
        f = per_function.setdefault(str(c["function"]), {"self_s": 0.0, "signatures": 0})
        f["self_s"] = round(f["self_s"] + float(c["self_s"]), 3)  # type: ignore[arg-type]
        f["signatures"] += 1
    top_level = [c for c in compiled if c["depth"] == 0]
    ranked = sorted(per_function.items(), key=lambda kv: -kv[1]["self_s"])
    run["compile_s"] = round(sum(float(c["inclusive_s"]) for c in top_level), 3)  # type: ignore[arg-type]
    run["functions_compiled"] = len(per_function)
    run["signatures_compiled"] = len(compiled)
    run["top_self_s"] = dict(ranked[:top])
    run["entry_points"] = {
        f"{c['function']}{c['signature']}": c["inclusive_s"]
        for c in sorted(top_level, key=lambda c: -float(c["inclusive_s"]))  # type: ignore[arg-type]
    }
    run["several_signatures"] = {
        name: [str(c["signature"]) for c in compiled if c["function"] == name]
        for name, f in per_function.items()
        if f["signatures"] > 1
    }
    return run


def _small_area(folder: Path) -> Path:
    """The tests' small synthetic area (tests/conftest.py ``write_small_area``), one mission."""
    sys.path.insert(0, str(ROOT / "tests"))
    import conftest  # type: ignore[import-not-found]

    return conftest.write_small_area(folder, [conftest.OK_MISSION])


def main() -> None:
    parser = argparse.ArgumentParser()
    parser.add_argument("areas", nargs="*", type=Path)
    parser.add_argument("--top", type=int, default=15, help="functions listed by compile seconds")
    parser.add_argument("--quick", action="store_true", help="cold and warm only (no stage-cache runs)")
    if sys.argv[1:2] == ["--child"]:
        _child(sys.argv[2:])
        return
    args = parser.parse_args()
    with tempfile.TemporaryDirectory(prefix="bvlos-bench-small-") as small_dir:
        areas = list(args.areas)
        if not areas:
            if (REAL_DATA / "helsinki").is_dir():
                areas.append(ROOT / "pipeline" / "areas" / "helsinki-real.toml")
            areas += [ROOT / "pipeline" / "areas" / "helsinki.toml", _small_area(Path(small_dir))]
        result: dict[str, object] = {"load_average_at_start": os.getloadavg()[0], "cpus": os.cpu_count()}
        for area in areas:
            with (
                tempfile.TemporaryDirectory(prefix="bvlos-numba-") as cache_dir,
                tempfile.TemporaryDirectory(prefix="bvlos-stages-") as stages,
            ):
                route = ["-q", "route", str(area), "--out", "{out}"]
                runs = {"cold": _summary(run_cli([*route, "--no-cache"], cache_dir), args.top)}
                runs["warm"] = _summary(run_cli([*route, "--no-cache"], cache_dir), args.top)
                if not args.quick:  # the stages built and stored, then reused: still nothing to compile
                    for run in ("warm, stages stored", "warm, stages reused"):
                        runs[run] = _summary(run_cli([*route, "--cache", stages], cache_dir), args.top)
            name = area.stem if area.parent != Path(small_dir) else "small (synthetic)"
            result[name] = runs
        result["load_average_at_end"] = os.getloadavg()[0]
    print(json.dumps(result, indent=1))


if __name__ == "__main__":
    main()
