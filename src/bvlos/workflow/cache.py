"""A content-addressed store of the expensive stages of [`bvlos.plan_area`][bvlos.workflow.area_plan.plan_area], and
their keys.

This module is the store ([`StageCache`][bvlos.workflow.cache.StageCache]: entries, their index and the checks before
anything is loaded) and the key maths ([`canonical`][bvlos.workflow.cache.canonical],
[`stage_key`][bvlos.workflow.cache.stage_key], the digests, [`code_version`][bvlos.workflow.cache.code_version]); the
stage runner that builds or reuses each stage through it is
[`bvlos.workflow.stage_runner.AreaStages`][bvlos.workflow.stage_runner.AreaStages].

Stages and what each one's key hashes (besides the stage name and [`code_version`][bvlos.workflow.cache.code_version])
--------------------------------------------------------------------------------------
=================  ===================================================================  ===========
stage              key                                                                  stored as
=================  ===================================================================  ===========
``read.sources``   every setting of the area but the zones, missions, objective,       pickle
                   drone, link (its ``tower_reach`` instead), handover, clearance,
                   [towers] and zone rules; the sha256 of every file it names (the
                   DEMs and geoid grids of [terrain] too, whose ground it holds)
``read.zones``     the zone files and ``no_fly_osm`` (and the OSM file when it is       pickle
                   ``true``), [no_fly], the grid; their sha256
``layers.base``    ``read.sources``' key; clearance, drone, [population], [flight]      ``.npy`` (+
                   but its ``tola_rules``, the grid (everything                         pickle of
                   [`build_layers`][bvlos.workflow.layers.build_layers] makes without zones)     the table)
``layers.nofly``   ``read.zones``' key, the grid, [flight] ``zone_buffer_m``,           ``.npy``
                   [terrain] (when present)
``towers``         ``read.sources``' key; [towers], the grid, ``tower_reach``           pickle
``pairs``          the sha256 of the free cubes and of every other layer array but the  ``.npy``
                   population and the ground risk; ``towers``' key; [link],
                   [handover], ``environment``, the grid (the
                   [`CubeTowers`][bvlos.plan.cubetowers.CubeTowers])
=================  ===================================================================  ===========

The implicit search graph over the pairs ([`build_area_search`][bvlos.workflow.missions.build_area_search]) is
not stored: it takes about 10 ms for 36,000 cubes, less than reading it back.

Keys are built by *exclusion*: a stage's key holds every field of the [`Area`][bvlos.config.area.Area] except the
ones listed as irrelevant to it, so a section the area file gains later invalidates every stage
until it is listed (a miss, never a wrong hit). Changing a mission or the objective
weights reuses every stage; touching a zone file (a change of its content: only the sha256
counts, not the mtime) rebuilds ``read.zones``, ``layers.nofly`` and ``pairs`` and reuses the
buildings, the base layers and the towers. ``[terrain]`` (the sha256 of every DEM and of the files of
``geoid_grids``, the PROJ version: [`terrain_settings`][bvlos.workflow.cache.terrain_settings]) counts in the sources
read (they hold the ground), so in every stage after them; an area without it keeps the keys it had before the
section existed. The pairs are keyed on the *content* of the layers, so a zone edit that leaves the rasterised
no-fly cubes as they were still reuses the pairs.

Storage (``build/cache/stages/<stage>/<key>/``)
-----------------------------------------------
Arrays (layers, pairs) as ``.npy``, memory-mapped read-only on load, so
the workers of one machine share the page cache rather than copies. Tables (GeoDataFrames of
the sources, the towers) as pickle: a GeoPackage or Parquet round trip would not keep every
dtype, ``attrs`` and CRS exactly (and there is no Parquet engine among the dependencies).
Each entry has an ``index.json`` (format, stage, key, code version, its files with their size, and
the sha256 of the pickle). A pickle is only ever loaded when (1) the cache folder, the entry folder, its index and
the pickle belong to the current user and are writable by no one else, (2) the index names this
stage and key, and (3) the pickle's sha256 equals the one its index records: a file that bvlos
did not write itself (another user's, a copied-in folder, a truncated write) is never unpickled.
``.npy`` files are loaded with ``allow_pickle=False``. An entry is written in a hidden sibling
folder and renamed into place, so concurrent workers never see half an entry, and two that
build the same entry keep the first.

Warnings ([`DataWarning`][bvlos.errors.DataWarning] and the others) a stage emits are recorded in its index
([`WARNINGS_META`][bvlos.workflow.cache.WARNINGS_META]) and emitted again by the stage runner, with their category and
message, whenever the entry is reused, so that a second ``bvlos route`` tells the same data problems as the first; its
plain log lines are not repeated.
"""

from __future__ import annotations

import dataclasses
import datetime as dt
import functools
import hashlib
import importlib.metadata
import json
import logging
import os
import pickle
import re
import secrets
import shutil
from collections.abc import Callable, Iterator, Mapping
from dataclasses import dataclass
from enum import Enum
from pathlib import Path
from typing import Any

import numpy as np
import pyproj
import scipy.sparse as sp
from numpy.typing import NDArray
from pyproj import CRS

from bvlos.config.area import Area
from bvlos.config.terrain import TerrainSettings
from bvlos.grid import Grid

log = logging.getLogger(__name__)

#: Where the stages are stored by default (beside the Overpass downloads of ``build/cache``).
DEFAULT_ROOT = Path("build/cache/stages")
#: The stages, in the order `bvlos.plan_area` runs them.
CACHED_STAGES = ("read.sources", "read.zones", "layers.base", "layers.nofly", "towers", "pairs")
#: Version of the folder layout and index; entries of another format are misses.
CACHE_FORMAT = 1

_KEY_RE = re.compile(r"^[0-9a-f]{64}$")
_INDEX = "index.json"
_VALUE = "value.pkl"
_PACKAGE = Path(__file__).resolve().parents[1]

# Area fields no stage reads (the name and file only appear in messages and outputs).
_ALWAYS = ("name", "path", "missions")
#: Area fields (dotted: a field of a section) each stage's key leaves out; every other field counts.
IGNORED: Mapping[str, tuple[str, ...]] = {
    "read.sources": (
        *_ALWAYS, "sources.no_fly", "sources.no_fly_osm", "zone_rules", "clearance_m", "environment", "objective",
        "drone", "towers", "link", "handover", "flight",
    ),
    "read.zones": (
        *_ALWAYS, "sources.towers", "sources.population", "sources.cache_folder", "clearance_m", "environment",
        "objective", "drone", "towers", "population", "obstacles", "link", "handover", "flight", "terrain",
    ),
    "layers.base": (
        *_ALWAYS, "sources", "zone_rules", "environment", "objective", "towers", "link", "handover",
        "flight.tola_rules",
    ),
    "towers": (
        *_ALWAYS, "sources", "zone_rules", "clearance_m", "environment", "objective", "drone", "population",
        "obstacles", "link", "handover", "flight",
    ),
    "pairs": (
        *_ALWAYS, "sources", "zone_rules", "clearance_m", "objective", "drone", "population", "obstacles", "towers",
        "flight",
    ),
}  # fmt: skip
#: Key of the index's ``meta`` that holds the warnings a stage emitted: [["module:Category", "message"], ...].
WARNINGS_META = "__warnings__"
#: Layers the pairs never read (the search graph reads the risk; the obstacle table is the vector form of
#: ``obstacles``, for verification).
PAIRS_IGNORE_LAYERS = frozenset({"grid", "population", "risk", "obstacle_table"})


# ------------------------------------------------------------------------------ keys
@functools.cache
def code_version() -> str:
    """The bvlos version and the sha256 of the package's source files, e.g. ``0.1.0+3f2a…``.

    The version is the installed package's (its metadata), ``unknown`` when bvlos is not installed. A release keys
    on its version; a development tree keys on its code too, so an entry built by other code (a bug fixed since) is
    never reused.
    """
    digest = hashlib.sha256()
    for path in sorted(_PACKAGE.rglob("*.py")):
        digest.update(path.relative_to(_PACKAGE).as_posix().encode() + b"\0" + path.read_bytes() + b"\0")
    try:
        version = importlib.metadata.version("bvlos")
    except importlib.metadata.PackageNotFoundError:
        version = "unknown"
    return f"{version}+{digest.hexdigest()[:16]}"


def _sha256_file(path: Path) -> str:
    digest = hashlib.sha256()
    with open(path, "rb") as f:
        for block in iter(lambda: f.read(1 << 20), b""):
            digest.update(block)
    return digest.hexdigest()


def file_digest(path: Path, memo: dict[str, str | None] | None = None) -> str | None:
    """sha256 of a file's content (hex), None for a folder or a missing file (its reader then reports it).

    ``memo`` (resolved path -> digest) spares hashing a file twice within one plan; it is never kept across
    plans, so a file rewritten between two plans is always hashed anew, whatever its mtime says.
    """
    key = str(path.resolve())
    if memo is not None and key in memo:
        return memo[key]
    digest = _sha256_file(path) if path.is_file() else None
    if memo is not None:
        memo[key] = digest
    return digest


def array_digest(a: NDArray[Any]) -> str:
    """sha256 of an array's dtype, shape and bytes (hex)."""
    a = np.ascontiguousarray(a)
    digest = hashlib.sha256(f"{a.dtype.str}{a.shape}".encode())
    digest.update(a.reshape(-1).view(np.uint8).data)
    return digest.hexdigest()


def layer_digest(value: Any) -> Any:
    """A layer in a key: an array by its digest, a scalar as itself; None for anything else (which then counts by
    the key of the layers it came with)."""
    return (
        array_digest(value)
        if isinstance(value, np.ndarray)
        else canonical(value)
        if isinstance(value, _SCALARS)
        else None
    )


def canonical(value: Any, memo: dict[str, str | None] | None = None) -> Any:
    """A JSON-able, deterministic form of a setting: dataclasses field by field, mappings sorted,
    paths with the sha256 of the file (``memo``: see [`file_digest`][bvlos.workflow.cache.file_digest]), CRSs as WKT,
    arrays by digest.

    Raises
    ------
    TypeError
        a value of a type with no canonical form (so that no key is ever built from an unstable ``repr``).
    """
    if value is None or isinstance(value, bool | int | str):
        return value
    if isinstance(value, float):
        return repr(value)  # exact, and NaN/inf stay valid JSON
    if isinstance(value, np.generic):
        return canonical(value.item(), memo)
    if isinstance(value, Enum):
        return canonical(value.value, memo)
    if dataclasses.is_dataclass(value) and not isinstance(value, type):
        out = {"__class__": f"{type(value).__module__}.{type(value).__qualname__}"}
        out.update({f.name: canonical(getattr(value, f.name), memo) for f in dataclasses.fields(value)})
        return out
    if isinstance(value, Mapping):
        return {"__map__": sorted([json.dumps(canonical(k, memo)), canonical(v, memo)] for k, v in value.items())}
    if isinstance(value, list | tuple):
        return [canonical(v, memo) for v in value]
    if isinstance(value, set | frozenset):
        return {"__set__": sorted(json.dumps(canonical(v, memo)) for v in value)}
    if isinstance(value, Path):
        return {"__path__": str(value.resolve()), "sha256": file_digest(value, memo)}
    if isinstance(value, CRS):
        return {"__crs__": value.to_wkt()}
    if isinstance(value, dt.datetime | dt.date):
        return value.isoformat()
    if isinstance(value, np.ndarray):
        return {"__array__": array_digest(value)}
    raise TypeError(f"cannot build a cache key from a {type(value).__qualname__}: {value!r}")


def terrain_settings(terrain: TerrainSettings, memo: dict[str, str | None] | None = None) -> dict[str, Any]:
    """``[terrain]`` in a key: [`canonical`][bvlos.workflow.cache.canonical] of its settings (every DEM with the sha256
    of its file), the sha256 of every file in ``geoid_grids`` (by name), and the versions of PROJ and pyproj.

    The whole ``geoid_grids`` folder counts (its files, not its subfolders, which PROJ does not search): which grid
    a datum takes is `bvlos.datums`' business, and a grid added or changed there is then a miss, never a wrong hit.
    Grids PROJ finds on its own data path are keyed by the PROJ and pyproj versions only.
    """
    out: dict[str, Any] = canonical(terrain, memo)
    folder = terrain.geoid_grids
    if folder is not None and folder.is_dir():
        files = sorted(f for f in folder.iterdir() if f.is_file())
        out["geoid_grid_files"] = {f.name: file_digest(f, memo) for f in files}
    out["proj"] = pyproj.proj_version_str
    out["pyproj"] = pyproj.__version__
    return out


def area_settings(
    area: Area, ignore: tuple[str, ...] = (), memo: dict[str, str | None] | None = None
) -> dict[str, Any]:
    """[`canonical`][bvlos.workflow.cache.canonical] of ``area`` without the (dotted) fields in ``ignore``.

    An area without ``[terrain]`` has no ``terrain`` entry (its keys are those of the areas from before the section
    existed); one with it has [`terrain_settings`][bvlos.workflow.cache.terrain_settings].
    """
    out = canonical(area, memo)
    if area.terrain is None:
        out.pop("terrain", None)
    elif "terrain" in out:
        out["terrain"] = terrain_settings(area.terrain, memo)
    for name in ignore:
        *parents, last = name.split(".")
        table = out
        for p in parents:
            table = table.get(p, {})
        table.pop(last, None)
    return out


def stage_key(stage: str, **parts: Any) -> str:
    """The key of a stage: sha256 (hex) of the stage name, [`code_version`][bvlos.workflow.cache.code_version] and the
    canonical ``parts``."""
    text = json.dumps(
        {"stage": stage, "code": code_version(), "format": CACHE_FORMAT, **{k: canonical(v) for k, v in parts.items()}},
        sort_keys=True,
        separators=(",", ":"),
    )
    return hashlib.sha256(text.encode()).hexdigest()


# ------------------------------------------------------------------------------ the store
class CacheEntryError(Exception):
    """An entry that cannot be read: damaged or incomplete (a miss, and removed)."""


class UntrustedEntryError(CacheEntryError):
    """An entry whose files are not the current user's alone (a miss, and left alone)."""


def _trusted(path: Path) -> bool:
    """Whether ``path`` belongs to the current user and no one else may write it."""
    try:
        st = path.lstat()
    except OSError:
        return False
    return st.st_uid == os.getuid() and not st.st_mode & 0o022 and not path.is_symlink()


@dataclass(frozen=True)
class Entry:
    """One stored stage: its folder and index."""

    folder: Path
    index: dict[str, Any]

    def arrays(self, *, mmap: bool = True) -> dict[str, NDArray[Any]]:
        """The stored arrays by name, read-only memory maps when ``mmap``."""
        out = {}
        for name, meta in self.index["files"].items():
            if not name.endswith(".npy"):
                continue
            path = self.folder / name
            if path.stat().st_size != meta["bytes"]:
                raise CacheEntryError(f"{path}: size differs from the index")
            out[name.removesuffix(".npy")] = np.load(path, mmap_mode="r" if mmap else None, allow_pickle=False)
        return out

    def value(self) -> Any:
        """The pickled value, after the ownership and checksum checks of the module docstring."""
        path = self.folder / _VALUE
        meta = self.index["files"].get(_VALUE)
        if meta is None:
            raise CacheEntryError(f"{self.folder}: no pickled value in the index")
        for p in (self.folder.parent.parent, self.folder, self.folder / _INDEX, path):
            if not _trusted(p):
                raise UntrustedEntryError(f"{p} is not the current user's alone (or is a symlink); not unpickling it")
        data = path.read_bytes()
        if len(data) != meta["bytes"] or hashlib.sha256(data).hexdigest() != meta["sha256"]:
            raise CacheEntryError(f"{path}: content differs from its index; not unpickling it")
        return pickle.loads(data)  # our own file: checked above

    def dataclass(self, cls: type[Any], grid: Grid) -> Any:
        """The dataclass [`StageCache.put_dataclass`][bvlos.workflow.cache.StageCache.put_dataclass] stored, its grid
        field (if any) ``grid``.

        Raises
        ------
        CacheEntryError
            a field missing from the entry, or a damaged file (`arrays`, `value`).
        """
        extras = self.value() if _VALUE in self.index["files"] else {}
        return _from_arrays(cls, self.arrays(), self.index.get("meta", {}), extras, grid)


class StageCache:
    """The stage store under ``root`` (default [`DEFAULT_ROOT`][bvlos.workflow.cache.DEFAULT_ROOT]): one folder per
    stage and key.

    Parameters
    ----------
    root
        the folder; created on the first store.
    """

    def __init__(self, root: str | Path = DEFAULT_ROOT) -> None:
        self.root = Path(root)

    def __repr__(self) -> str:
        return f"StageCache({str(self.root)!r})"

    def _folder(self, stage: str, key: str) -> Path:
        if stage not in CACHED_STAGES or not _KEY_RE.match(key):
            raise ValueError(f"stage {stage!r} / key {key!r}: expected one of {CACHED_STAGES} and 64 hex digits")
        return self.root / stage / key

    def get(self, stage: str, key: str) -> Entry | None:
        """The entry of ``stage`` under ``key``, or None (missing, or an index of another format or key)."""
        folder = self._folder(stage, key)
        try:
            index = json.loads((folder / _INDEX).read_text(encoding="utf-8"))
        except (OSError, ValueError):
            return None
        if not isinstance(index, dict) or (index.get("format"), index.get("stage"), index.get("key")) != (
            CACHE_FORMAT,
            stage,
            key,
        ):
            return None
        return Entry(folder, index)

    def put(
        self, stage: str, key: str, *, arrays: Mapping[str, NDArray[Any]] | None = None, value: Any = None,
        meta: Mapping[str, Any] | None = None,
    ) -> None:  # fmt: skip
        """Store arrays (``.npy``) and/or a value (pickle) under ``key``; a no-op when another process got there first.

        Disk errors are logged and swallowed: the cache is an optimisation, a run never fails on it.
        """
        folder = self._folder(stage, key)
        tmp = folder.parent / f".tmp-{key[:16]}-{secrets.token_hex(4)}"
        try:
            self.root.mkdir(parents=True, exist_ok=True, mode=0o700)
            tmp.mkdir(parents=True, mode=0o700)
            files: dict[str, dict[str, Any]] = {}

            def write(name: str, fill: Callable[[Any], None]) -> None:
                path = tmp / name
                with os.fdopen(os.open(path, os.O_WRONLY | os.O_CREAT | os.O_EXCL, 0o600), "wb") as f:
                    fill(f)
                files[name] = {"bytes": path.stat().st_size}
                if not name.endswith(".npy"):  # .npy loads without pickle: its size and header suffice
                    files[name]["sha256"] = _sha256_file(path)

            for name, a in (arrays or {}).items():
                write(f"{name}.npy", functools.partial(_save_npy, a=a))
            if value is not None or arrays is None:
                data = pickle.dumps(value, protocol=5)
                write(_VALUE, lambda f: f.write(data))
            index = {"format": CACHE_FORMAT, "stage": stage, "key": key, "code": code_version(),
                     "files": files, "meta": dict(meta or {})}  # fmt: skip
            write(_INDEX, lambda f: f.write(json.dumps(index, indent=1, sort_keys=True).encode()))
            try:
                tmp.rename(folder)
            except OSError:
                if not (folder / _INDEX).is_file():
                    raise
                log.debug("cache: %s %s already stored by another process", stage, key[:12])
        except OSError as exc:
            log.warning("cache: could not store %s under %s (%s); running without it", stage, self.root, exc)
        finally:
            shutil.rmtree(tmp, ignore_errors=True)

    def put_dataclass(self, stage: str, key: str, obj: Any, *, meta: Mapping[str, Any] | None = None) -> None:
        """Store a dataclass under ``key``: its arrays (a CSR matrix as three) as ``.npy``, its scalars in the
        index beside ``meta``, its grid as a marker (given back on load), anything else pickled."""
        arrays, fields, extras = _to_arrays(obj)
        self.put(stage, key, arrays=arrays, meta={**fields, **(meta or {})}, value=extras or None)

    def discard(self, stage: str, key: str) -> None:
        """Remove one entry (one that failed to load)."""
        shutil.rmtree(self._folder(stage, key), ignore_errors=True)

    def entries(self) -> Iterator[Path]:
        """Folders of the stored entries (``<root>/<stage>/<key>/`` with an index), and staging leftovers."""
        for stage in CACHED_STAGES:
            folder = self.root / stage
            if not folder.is_dir():
                continue
            for child in sorted(folder.iterdir()):
                ours = (_KEY_RE.match(child.name) and (child / _INDEX).is_file()) or child.name.startswith(".tmp-")
                if child.is_dir() and not child.is_symlink() and ours:
                    yield child

    def clear(self) -> int:
        """Remove every entry; returns how many. Only folders this module writes are removed (never
        anything else a mistyped ``--cache`` may point at), then the stage folders and the root when empty."""
        count = 0
        for folder in list(self.entries()):
            shutil.rmtree(folder)
            count += not folder.name.startswith(".tmp-")
        for folder in (*(self.root / s for s in CACHED_STAGES), self.root):
            try:
                folder.rmdir()
            except OSError:
                pass  # missing, or holds something not ours
        return count


def _save_npy(f: Any, a: NDArray[Any]) -> None:
    np.save(f, np.ascontiguousarray(a), allow_pickle=False)


def as_cache(cache: StageCache | str | Path | None) -> StageCache | None:
    """A [`StageCache`][bvlos.workflow.cache.StageCache] from a cache, a folder, or None (no cache)."""
    if cache is None or isinstance(cache, StageCache):
        return cache
    if isinstance(cache, str | Path):
        return StageCache(cache)
    raise TypeError(f"cache must be a StageCache, a folder or None, not {type(cache).__qualname__}")


# ------------------------------------------------------------------------------ dataclasses <-> arrays
_SCALARS = (bool, int, float, str, type(None))


def _to_arrays(obj: Any) -> tuple[dict[str, NDArray[Any]], dict[str, Any], dict[str, Any]]:
    """A dataclass as (arrays, JSON metadata, other values): ndarray fields (a CSR matrix as three arrays) for
    ``.npy``, the grid and scalars in the index, anything else (e.g. a GeoDataFrame) to pickle."""
    arrays: dict[str, NDArray[Any]] = {}
    meta: dict[str, Any] = {}
    extras: dict[str, Any] = {}
    for f in dataclasses.fields(obj):
        v = getattr(obj, f.name)
        if isinstance(v, np.ndarray):
            arrays[f.name] = v
        elif isinstance(v, sp.csr_array):
            arrays.update({f"{f.name}.data": v.data, f"{f.name}.indices": v.indices, f"{f.name}.indptr": v.indptr})
            meta[f.name] = {"csr": list(v.shape)}
        elif isinstance(v, Grid):
            meta[f.name] = "grid"
        elif isinstance(v, _SCALARS) and not (isinstance(v, float) and not np.isfinite(v)):
            meta[f.name] = {"value": v}
        elif isinstance(v, tuple) and all(isinstance(x, int) for x in v):
            meta[f.name] = {"tuple": list(v)}
        else:
            extras[f.name] = v
    return arrays, meta, extras


def _from_arrays(
    cls: type[Any], arrays: dict[str, NDArray[Any]], meta: Mapping[str, Any], extras: Mapping[str, Any], grid: Grid
) -> Any:
    kwargs: dict[str, Any] = {}
    for f in dataclasses.fields(cls):
        m = meta.get(f.name)
        if m == "grid":
            kwargs[f.name] = grid
        elif isinstance(m, dict) and "csr" in m:
            parts = (arrays[f"{f.name}.data"], arrays[f"{f.name}.indices"], arrays[f"{f.name}.indptr"])
            kwargs[f.name] = sp.csr_array(parts, shape=tuple(m["csr"]))
        elif isinstance(m, dict) and "value" in m:
            kwargs[f.name] = m["value"]
        elif isinstance(m, dict) and "tuple" in m:
            kwargs[f.name] = tuple(m["tuple"])
        elif f.name in arrays:
            kwargs[f.name] = arrays[f.name]
        elif f.name in extras:
            kwargs[f.name] = extras[f.name]
        else:
            raise CacheEntryError(f"field {f.name} of {cls.__name__} is not in the entry")
    return cls(**kwargs)
