"""``manifest.json``: what produced an output folder, and what it holds.

Everything but the ``run`` section is deterministic: the same inputs and settings give the same bytes.

``bvlos``
    the version.
``area``
    the area file: ``path``, ``sha256`` and its ``content`` (the TOML text), or nulls for an area built in code.
``inputs``
    every source file the area names (``key`` in the area file, ``path`` as resolved, ``size`` in bytes,
    ``sha256``), the DEMs of ``[terrain]`` last; ``"osm"`` / ``"overpass"`` sources are named without a file.
``settings``
    every effective setting after the presets and defaults: the [`Area`][bvlos.config.area.Area]
    dataclasses dumped field by field (paths as text, the CRS as its authority code or WKT, NaN as
    null, infinities as ``"inf"``); ``terrain`` only when the area file has ``[terrain]``.
``grid``
    ``crs`` (authority code, or null), ``crs_wkt``, ``bounds``, ``raster_bounds``, ``transform`` (the six
    affine coefficients a, b, c, d, e, f), ``shape`` ``[h, m, n]``, ``cell_size_m``, ``levels``.
``sizes``
    towers, cube-tower pairs, and (for a plan) the graph's vertices, cells and edges; free and
    covered cubes.
``attribution``
    the credits the outputs carry: ``credits`` (the distinct lines, as on the pictures and in the QGIS project) and
    ``sources`` (per source: ``key``, ``kind``, ``source``, its ``credits`` and what gave each, ``found_by``:
    ``format``, ``sha256``, ``file name`` or ``area file``; see [`bvlos.export.attribution`][bvlos.export.attribution]).
``tiles``
    only when the layers were written tiled ([`bvlos.export.tiles`][bvlos.export.tiles]): ``tile_cells`` (a tile's
    side), ``shape`` (tile rows, tile columns) and ``written`` (per layer, the tiles whose file was written: a tile
    left out holds only the layer's fill, 0 or nodata, which its VRT reads there).
``outputs``
    every file written beside the manifest (POSIX path relative to the folder -> ``size``, ``sha256``),
    the manifest itself and the run marker excepted.
``run``
    seconds per stage (``timings``: the pipeline's, then ``write`` stages), and cache use: the Overpass
    cache folder and the responses it holds (when the buildings come from Overpass), and ``stages``: each stage
    of the stage cache ``"reused"`` or ``"built"`` (null for a run without the stage cache).
"""

from __future__ import annotations

import dataclasses
import datetime as dt
import hashlib
import math
from collections.abc import Mapping
from enum import Enum
from pathlib import Path, PurePath
from typing import Any

import numpy as np
from pyproj import CRS

from bvlos._version import __version__
from bvlos.config.area import OVERPASS, Area
from bvlos.export.attribution import file_sha256
from bvlos.grid import Grid


def sha256_of(path: Path, chunk: int = 1 << 20) -> str:
    """Hex SHA-256 of a file's bytes."""
    h = hashlib.sha256()
    with path.open("rb") as f:
        while block := f.read(chunk):
            h.update(block)
    return h.hexdigest()


def crs_code(crs: CRS) -> str | None:
    """``EPSG:32635``-like authority code of a CRS, or None when it has none."""
    auth = crs.to_authority()
    return f"{auth[0]}:{auth[1]}" if auth else None


def jsonable(value: Any) -> Any:
    """``value`` as JSON types: dataclasses and named tuples as objects of their fields, paths as text, a CRS
    as its authority code (else WKT), sets sorted, dates in ISO 8601, NaN as None, infinities as ``"inf"``."""
    if dataclasses.is_dataclass(value) and not isinstance(value, type):
        return {f.name: jsonable(getattr(value, f.name)) for f in dataclasses.fields(value)}
    if isinstance(value, tuple) and hasattr(value, "_asdict"):
        return {k: jsonable(v) for k, v in value._asdict().items()}
    if isinstance(value, Mapping):
        return {str(k): jsonable(v) for k, v in value.items()}
    if isinstance(value, set | frozenset):
        return sorted((jsonable(v) for v in value), key=str)
    if isinstance(value, list | tuple):
        return [jsonable(v) for v in value]
    if isinstance(value, np.ndarray):
        return [jsonable(v) for v in value.tolist()]
    if isinstance(value, np.generic):
        return jsonable(value.item())
    if isinstance(value, bool) or value is None or isinstance(value, int | str):
        return value
    if isinstance(value, float):
        if math.isnan(value):
            return None
        return value if math.isfinite(value) else ("inf" if value > 0 else "-inf")
    if isinstance(value, PurePath):
        return str(value)
    if isinstance(value, CRS):
        return crs_code(value) or value.to_wkt()
    if isinstance(value, dt.date | dt.datetime):
        return value.isoformat()
    if isinstance(value, Enum):
        return jsonable(value.value)
    return str(value)


def grid_record(grid: Grid) -> dict[str, Any]:
    """The grid as the manifest states it (module docstring)."""
    t = grid.transform
    return {
        "crs": crs_code(grid.crs),
        "crs_wkt": grid.crs.to_wkt(),
        "bounds": list(grid.bounds),
        "raster_bounds": list(grid.raster_bounds),
        "transform": [t.a, t.b, t.c, t.d, t.e, t.f],
        "shape": list(grid.shape3d),
        "cell_size_m": grid.cell_size,
        "levels": grid.levels,
    }


def source_files(area: Area) -> list[tuple[str, Path | str]]:
    """``(key, source)`` of every source of the area file, in the order of ``[sources]``, then the DEMs of
    ``[terrain]``."""
    s = area.sources
    out: list[tuple[str, Path | str]] = [(f"sources.towers[{i}]", p) for i, p in enumerate(s.towers)]
    if s.buildings is not None:
        out.append(("sources.buildings", s.buildings))
    out += [(f"sources.no_fly[{i}]", p) for i, p in enumerate(s.no_fly)]
    if s.no_fly_osm is not None:
        out.append(("sources.no_fly_osm", s.no_fly_osm))
    if s.population is not None:
        out.append(("sources.population", s.population))
    if area.terrain is not None:
        out += [(f"terrain.dem[{i}].path", dem.path) for i, dem in enumerate(area.terrain.dems)]
    return out


def input_records(area: Area) -> list[dict[str, Any]]:
    """Every source with its file's size and SHA-256 (none for ``osm`` / ``overpass``)."""
    records = []
    for key, source in source_files(area):
        record: dict[str, Any] = {"key": key, "path": str(source), "size": None, "sha256": None}
        if isinstance(source, Path) and source.is_file():
            record.update(size=source.stat().st_size, sha256=file_sha256(source))  # hashed once per run
        records.append(record)
    return records


def area_record(area: Area) -> dict[str, Any]:
    """The area file: path, SHA-256 and content (nulls when the area was built in code)."""
    path = Path(area.path)
    if not path.is_file():
        return {"path": str(path), "sha256": None, "content": None}
    data = path.read_bytes()
    return {"path": str(path), "sha256": hashlib.sha256(data).hexdigest(), "content": data.decode("utf-8")}


def cache_record(area: Area) -> dict[str, Any]:
    """The Overpass cache the run used: its folder, and the responses it holds (count, bytes)."""
    if area.sources.buildings != OVERPASS:
        return {"overpass": None}
    folder = Path(area.sources.cache_folder)
    files = sorted(folder.glob("*.json")) if folder.is_dir() else []
    return {"overpass": {"folder": str(folder), "responses": len(files), "bytes": sum(f.stat().st_size for f in files)}}


def output_records(folder: Path, exclude: set[str]) -> dict[str, dict[str, Any]]:
    """Every file under ``folder`` (POSIX relative path -> size, sha256), sorted, those in ``exclude`` left out."""
    out = {}
    for p in sorted(folder.rglob("*")):
        rel = p.relative_to(folder).as_posix()
        if p.is_file() and rel not in exclude:
            out[rel] = {"size": p.stat().st_size, "sha256": sha256_of(p)}
    return out


def settings_record(area: Area) -> dict[str, Any]:
    """The ``settings`` of the manifest: [`jsonable`][bvlos.export.manifest.jsonable] of the area, without
    ``terrain`` when it has none (the settings of areas from before ``[terrain]`` existed)."""
    out: dict[str, Any] = jsonable(area)
    if area.terrain is None:
        out.pop("terrain", None)
    return out


def build_manifest(
    area: Area,
    *,
    sizes: Mapping[str, int],
    outputs: Mapping[str, Mapping[str, Any]],
    timings: Mapping[str, float],
    stages: Mapping[str, bool] | None = None,
    attribution: Mapping[str, Any] | None = None,
    times: Mapping[str, Any] | None = None,
    tiles: Mapping[str, Any] | None = None,
) -> dict[str, Any]:
    """The manifest (module docstring) of a run of ``area``; ``stages``: stage -> reused (stage cache), or None;
    ``attribution``: [`attribution_record`][bvlos.export.attribution.attribution_record] of the credits, or None
    (the section is left out); ``times``: per mission its departure, arrival and validity window
    ([`mission_times`][bvlos.export.timeline.mission_times]), or None (no planning: left out); ``tiles``: the tiles
    the layers were written in ([`TiledLayerWriter.record`][bvlos.export.tiles.TiledLayerWriter.record]), or None
    (one GeoTIFF per layer: left out)."""
    cache = cache_record(area)
    cache["stages"] = {k: "reused" if hit else "built" for k, hit in stages.items()} if stages else None
    return {
        "bvlos": __version__,
        "area": area_record(area),
        "inputs": input_records(area),
        "settings": settings_record(area),
        "grid": grid_record(area.grid),
        "sizes": dict(sizes),
        **({"attribution": dict(attribution)} if attribution is not None else {}),
        **({"missions": dict(times)} if times is not None else {}),
        **({"tiles": dict(tiles)} if tiles is not None else {}),
        "outputs": dict(outputs),
        "run": {"timings_s": {k: round(float(v), 4) for k, v in timings.items()}, "cache": cache},
    }
