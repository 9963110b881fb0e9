"""Write the benchmark batch: 20 area files of 10 missions each over central Helsinki, from the real data.

Sliding boxes of about 500 m × 610 m (0.009° × 0.0055°), 4 columns × 5 rows stepping 0.0063° east and
0.0048° north, so neighbours overlap, over the large OSM extract of ``../shared/data/helsinki`` (its
buildings, obstacles, telecom sites and OSM zones), the HSY population raster, the Finnish prohibited /
restricted and controlled-airspace zones, and towers from the region's OpenCelliD file (even areas) or
Finland's (odd areas), LTE only, under the physical link model (as ``helsinki-real``, towers within
2.5 km).

Missions: 10 per area between free cubes at 40 m (under the 50 m ceiling of the control zones), at least
250 m apart, drawn with a fixed seed from the area's own free cubes (read with bvlos; nothing is cached).
The area files name the data by absolute path and go to ``build/`` (default ``build/bench-batch/areas``):
no data is copied into the repository.

``python pipeline/scripts/make_batch_areas.py [OUT_DIR]``; `main` returns the files written.
"""

from __future__ import annotations

import os
import sys
from pathlib import Path

import numpy as np

import bvlos

ROOT = Path(__file__).resolve().parents[2]
DATA = Path(os.environ.get("BVLOS_REAL_DATA", ROOT.parent / "shared" / "data"))
OUT = ROOT / "build" / "bench-batch" / "areas"
WEST, SOUTH = 24.9302, 60.1592  # inside the large extract's 24.93018, 60.15916 - 24.95841, 60.18411
WIDTH, HEIGHT = 0.009, 0.0055
STEP_E, STEP_N = 0.0063, 0.0048
COLUMNS, ROWS = 4, 5
MISSIONS, ALTITUDE_M, MIN_APART_M = 10, 40, 250.0
SEED = 12


def area_text(name: str, bbox: tuple[float, float, float, float], towers: str, missions: list[str]) -> str:
    h, f = DATA / "helsinki", DATA / "finland"
    return "\n".join(
        [
            f"# benchmark area {name}, written by pipeline/scripts/make_batch_areas.py from {DATA}",
            f'name = "{name}"',
            f"bbox = [{', '.join(f'{v:.5f}' for v in bbox)}]",
            "cell_size_m = 10",
            "ceiling_m = 120",
            "[sources]",
            f'buildings = "{h / "helsinki_centre_large.osm.pbf"}"',
            towers,
            f'population = "{h / "population_hsy_2015_250m_epsg3879.tif"}"',
            f'no_fly = ["{f / "zones_prohibited_restricted.geojson"}", "{f / "zones_controlled_airspace.geojson"}"]',
            "no_fly_osm = true",
            "[towers]",
            'radio = ["LTE"]',
            "cluster_radius_m = 6",
            "[link]",
            'model = "physical"',
            "max_towers = 4",
            "max_range_m = 2500",  # the default 5 km brings in 4x the region's towers and 4x the time
            "[handover]",
            'model = "link"',
            *missions,
        ]
    )


def pick_missions(area_file: Path, rng: np.random.Generator) -> list[str]:
    """``[[missions]]`` tables between random free cubes at `ALTITUDE_M`."""
    area = bvlos.read_area(area_file)
    grid = area.grid
    layers = bvlos.build_layers(area, bvlos.read_inputs(area))
    z = int(grid.level_of(ALTITUDE_M))
    rows, cols = np.nonzero(layers.free[z - 1])
    out: list[str] = []
    while len(out) < MISSIONS * 5:
        i, j = rng.integers(0, rows.size, 2)
        if np.hypot(rows[i] - rows[j], cols[i] - cols[j]) * grid.cell_size < MIN_APART_M:
            continue
        ends = []
        for k in (i, j):
            x, y = grid.centre_of(cols[k], rows[k])
            lon, lat = grid.to_lonlat(x, y)
            ends.append(f"[{float(lon):.6f}, {float(lat):.6f}, {ALTITUDE_M}]")
        n = len(out) // 5 + 1
        out += ["[[missions]]", f'name = "m{n:02d}"', f"start = {ends[0]}", f"goal = {ends[1]}", ""]
    return out


def main(out: Path = OUT) -> list[Path]:
    """Write the 20 area files into ``out``; returns their paths."""
    if not (DATA / "helsinki").is_dir():
        raise SystemExit(f"real data not found in {DATA}: set BVLOS_REAL_DATA")
    out.mkdir(parents=True, exist_ok=True)
    rng = np.random.default_rng(SEED)
    files = []
    for r in range(ROWS):
        for c in range(COLUMNS):
            i = r * COLUMNS + c
            name = f"hel-{i:02d}"
            west, south = WEST + c * STEP_E, SOUTH + r * STEP_N
            bbox = (west, south, west + WIDTH, south + HEIGHT)
            if i % 2 == 0:
                towers = f'towers = ["{DATA / "helsinki" / "opencellid_helsinki_region.csv"}", "osm"]'
            else:
                towers = f'towers = ["{DATA / "finland" / "opencellid_244_finland.csv.gz"}", "osm"]'
            path = out / f"{name}.toml"
            path.write_text(area_text(name, bbox, towers, []) + "\n")  # without missions, to read its layers
            path.write_text(area_text(name, bbox, towers, pick_missions(path, rng)) + "\n")
            files.append(path)
    return files


if __name__ == "__main__":
    for p in main(Path(sys.argv[1]) if len(sys.argv) > 1 else OUT):
        print(p)
