"""Shared fixtures: the real-data folder, and a small synthetic area written to disk."""

from __future__ import annotations

import json
import os
import signal
from collections.abc import Iterator
from pathlib import Path

import numpy as np
import pytest
import rasterio
from pyproj import Transformer
from rasterio.transform import from_origin

ROOT = Path(__file__).resolve().parents[1]

# A shell without job control starts a background command (`make test &`, `nohup ... &`) with SIGINT ignored, which
# its children inherit, and Python then never raises KeyboardInterrupt: the tests of Ctrl-C would fail. Catching
# SIGINT again here restores it for this process and for the runs it starts (exec resets a caught signal).
if signal.getsignal(signal.SIGINT) == signal.SIG_IGN:
    signal.signal(signal.SIGINT, signal.default_int_handler)


def real_data_dir() -> Path | None:
    """``$BVLOS_REAL_DATA`` or ``../shared/data`` beside the project, when present."""
    env = os.environ.get("BVLOS_REAL_DATA")
    path = Path(env) if env else ROOT.parent / "shared" / "data"
    return path if path.is_dir() else None


@pytest.fixture(autouse=True, scope="session")
def _no_repository_stage_cache(tmp_path_factory: pytest.TempPathFactory) -> Iterator[None]:
    """A guard for module- and session-scoped fixtures that run ``bvlos route`` before `_own_stage_cache`
    exists: a session folder, never the repository's ``build/cache/stages`` (each test then gets its own)."""
    with pytest.MonkeyPatch.context() as mp:
        mp.setenv("BVLOS_STAGE_CACHE", str(tmp_path_factory.mktemp("session-stage-cache")))
        yield


@pytest.fixture(autouse=True, scope="session")
def _own_cache_key(tmp_path_factory: pytest.TempPathFactory) -> Iterator[Path]:
    """The key that signs the stage cache's indexes in a session folder (``$BVLOS_CACHE_KEY_FILE``, seen by child
    processes too), never the real ``~/.local/state/bvlos/cache.key`` of the machine running the tests."""
    path = tmp_path_factory.mktemp("cache-key", numbered=True) / "bvlos" / "cache.key"
    with pytest.MonkeyPatch.context() as mp:
        mp.setenv("BVLOS_CACHE_KEY_FILE", str(path))
        yield path


@pytest.fixture(autouse=True)
def _own_stage_cache(tmp_path_factory: pytest.TempPathFactory, monkeypatch: pytest.MonkeyPatch) -> Path:
    """Every test's ``bvlos route`` / ``batch`` (and their child processes) use a stage cache of their own, never the
    repository's ``build/cache/stages`` nor another test's: ``$BVLOS_STAGE_CACHE``, the default of ``--cache``."""
    folder = tmp_path_factory.mktemp("stage-cache")
    monkeypatch.setenv("BVLOS_STAGE_CACHE", str(folder))
    return folder


@pytest.fixture
def real_data() -> Path:
    path = real_data_dir()
    if path is None:
        pytest.skip("real map data not found: set BVLOS_REAL_DATA or place shared/data beside the project")
    return path


# The small synthetic area: UTM 35N (EPSG:32635), 200 m x 200 m from (385000, 6672000),
# cells of 10 m, ceiling 40 m -> 20 x 20 x 4 cubes.
SMALL_CRS = "EPSG:32635"
SMALL_X0, SMALL_Y0, SMALL_SIDE, SMALL_CELL = 385000.0, 6672000.0, 200.0, 10.0
SMALL_Y1 = SMALL_Y0 + SMALL_SIDE
TO_LONLAT = Transformer.from_crs(SMALL_CRS, "EPSG:4326", always_xy=True)


def cell_lonlat(col: float, row: float) -> tuple[float, float]:
    """WGS 84 (lon, lat) of the centre of ground cell (col, row) of the small area."""
    x = SMALL_X0 + (col + 0.5) * SMALL_CELL
    y = SMALL_Y1 - (row + 0.5) * SMALL_CELL
    lon, lat = TO_LONLAT.transform(x, y)
    return float(lon), float(lat)


def write_small_area(
    folder: Path, missions: list[tuple[str, tuple[int, int, float], tuple[int, int, float]]], extra: str = ""
) -> Path:
    """Write the small area and its sources into ``folder``; missions as (name, (col,row,alt), (col,row,alt))."""
    folder.mkdir(parents=True, exist_ok=True)
    # towers at ground cells (3, 3), (8, 3) and (13, 3): a chain along row 3
    rows = ["radio,mcc,net,area,cell,unit,lon,lat,range,samples,changeable,created,updated,averageSignal"]
    for i, (c, r) in enumerate([(3, 3), (8, 3), (13, 3)]):
        lon, lat = cell_lonlat(c, r)
        rows.append(f"LTE,244,91,1,{100 + i},0,{lon:.8f},{lat:.8f},1000,5,1,1600000000,1600000000,0")
    (folder / "towers.csv").write_text("\n".join(rows) + "\n")
    # a building 25 m tall over cells (5..6, 5..6), in the area's CRS
    x0, y1 = SMALL_X0 + 5 * SMALL_CELL, SMALL_Y1 - 5 * SMALL_CELL
    building = {
        "type": "FeatureCollection",
        "crs": {"type": "name", "properties": {"name": "urn:ogc:def:crs:EPSG::32635"}},
        "features": [
            {
                "type": "Feature",
                "properties": {"height": 25.0},
                "geometry": {
                    "type": "Polygon",
                    "coordinates": [
                        [[x0 + 1, y1 - 1], [x0 + 19, y1 - 1], [x0 + 19, y1 - 19], [x0 + 1, y1 - 19], [x0 + 1, y1 - 1]]
                    ],
                },
            }
        ],
    }
    (folder / "buildings.geojson").write_text(json.dumps(building))
    # a no-fly zone over ground cells (16..19, 15..19), WGS 84
    corners = [cell_lonlat(c, r) for c, r in [(16.2, 15.2), (19.5, 15.2), (19.5, 19.5), (16.2, 19.5), (16.2, 15.2)]]
    zone = {
        "type": "FeatureCollection",
        "features": [
            {
                "type": "Feature",
                "properties": {"name": "zone"},
                "geometry": {"type": "Polygon", "coordinates": [[list(p) for p in corners]]},
            }
        ],
    }
    (folder / "nofly.geojson").write_text(json.dumps(zone))
    # population: 50 m pixels in EPSG:3067, 40 residents each
    t = Transformer.from_crs(SMALL_CRS, "EPSG:3067", always_xy=True)
    ex, ey = t.transform(SMALL_X0, SMALL_Y1)
    with rasterio.open(
        folder / "population.tif",
        "w",
        driver="GTiff",
        width=8,
        height=8,
        count=1,
        dtype="float32",
        crs="EPSG:3067",
        transform=from_origin(ex - 100, ey + 100, 50, 50),
    ) as dst:
        dst.write(np.full((1, 8, 8), 40.0, dtype=np.float32))
    lines = [
        'name = "small"',
        f'crs = "{SMALL_CRS}"',
        f"bounds = [{SMALL_X0}, {SMALL_Y0}, {SMALL_X0 + SMALL_SIDE}, {SMALL_Y1}]",
        f"cell_size_m = {SMALL_CELL}",
        "ceiling_m = 40",
        extra,
        "[sources]",
        'towers = ["towers.csv"]',
        'buildings = "buildings.geojson"',
        'no_fly = ["nofly.geojson"]',
        'population = "population.tif"',
    ]
    for name, start, goal in missions:
        s, g = cell_lonlat(start[0], start[1]), cell_lonlat(goal[0], goal[1])
        lines += [
            "[[missions]]",
            f'name = "{name}"',
            f"start = [{s[0]:.8f}, {s[1]:.8f}, {start[2]}]",
            f"goal = [{g[0]:.8f}, {g[1]:.8f}, {goal[2]}]",
        ]
    path = folder / "small.toml"
    path.write_text("\n".join(lines) + "\n")
    return path


#: A mission of the small area that has a route: along the row of towers at 20 m.
OK_MISSION = ("along-row-3", (3, 3, 20.0), (13, 3, 20.0))


def output_files(folder: Path, *, skip: tuple[str, ...] = ()) -> dict[str, bytes]:
    """Every file of an output folder and its bytes; manifest.json without its ``run`` section (timings),
    so that two runs with unchanged inputs compare equal."""

    def content(p: Path) -> bytes:
        if p.name != "manifest.json":
            return p.read_bytes()
        manifest = json.loads(p.read_text())
        manifest.pop("run", None)
        return json.dumps(manifest, sort_keys=True).encode()

    return {
        p.relative_to(folder).as_posix(): content(p)
        for p in sorted(folder.rglob("*"))
        if p.is_file() and p.name not in skip
    }


def with_ground(line, ground_amsl):  # noqa: ANN001, ANN201 (a FlownLine in and out)
    """``line`` (a [`FlownLine`][bvlos.plan.flight.FlownLine]) with a ground under it, its score's cube lengths
    stretched to the legs' new (AMSL) lengths, as the planner's score over terrain has them (the profile checks that
    the two agree)."""
    import dataclasses

    from bvlos.plan.flight import CRUISE

    moved = dataclasses.replace(line, ground_amsl=ground_amsl)
    cruise = line.leg_kind == CRUISE
    factor = moved.leg_lengths()[cruise].sum() / line.leg_lengths()[cruise].sum()
    return dataclasses.replace(moved, cost=dataclasses.replace(line.cost, lengths=line.cost.lengths * factor))
