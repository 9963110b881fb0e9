"""A content-addressed store of the expensive stages of [`bvlos.plan_area`][bvlos.workflow.area_plan.plan_area], and
their keys.

This module is the store ([`StageCache`][bvlos.workflow.cache.StageCache]: entries, their index and the checks before
anything is loaded) and the key maths ([`canonical`][bvlos.workflow.cache.canonical],
[`stage_key`][bvlos.workflow.cache.stage_key], the digests, [`code_version`][bvlos.workflow.cache.code_version]); the
stage runner that builds or reuses each stage through it is
[`bvlos.workflow.stage_runner.AreaStages`][bvlos.workflow.stage_runner.AreaStages].

Stages and what each one's key hashes (besides the stage name and [`code_version`][bvlos.workflow.cache.code_version])
--------------------------------------------------------------------------------------
=================  ===================================================================  =================
stage              key                                                                  stored as
=================  ===================================================================  =================
``read.sources``   every setting of the area but the zones, missions, objective,       Parquet,
                   drone, link (its ``tower_reach`` instead), handover, clearance,     ``.npy``,
                   [towers] and zone rules; the sha256 of every file it names (the     JSON
                   DEMs and geoid grids of [terrain] too, whose ground it holds)
``read.zones``     the zone files and ``no_fly_osm`` (and the OSM file when it is       GeoParquet
                   ``true``), [no_fly], the grid; their sha256
``layers.base``    ``read.sources``' key; clearance, drone, [population], [flight]      ``.npy`` (+
                   but its ``tola_rules`` and time keys, the grid (everything           GeoParquet
                   [`build_layers`][bvlos.workflow.layers.build_layers] makes without zones)     table)
``layers.nofly``   ``read.zones``' key, the grid, [flight] ``zone_buffer_m``,           ``.npy``
                   [terrain] (when present)
``layers.timed``   as ``layers.nofly``: the cubes of each timed zone                    ``.npy``
                   ([`TimedCubes`][bvlos.ingest.timedzones.TimedCubes])
``towers``         ``read.sources``' key; [towers], the grid, ``tower_reach``           ``.npy``, Parquet
``pairs``          the sha256 of the free cubes and of every other layer array but the  ``.npy``
                   population and the ground risk; ``towers``' key; [link],
                   [handover], ``environment``, the grid (the
                   [`CubeTowers`][bvlos.plan.cubetowers.CubeTowers])
=================  ===================================================================  =================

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

Storage (``build/cache/stages/<stage>/<key>/``) and trust
-----------------------------------------------------------
The cache is data, never code: nothing is pickled. [`encode`][bvlos.workflow.cache.encode] turns a stage's value
into arrays (``.npy``, loaded with ``allow_pickle=False``; the arrays of the value's own fields memory-mapped
read-only for the layers and the pairs, so the workers of one machine share the page cache rather than copies),
tables (DataFrames as Parquet, GeoDataFrames as GeoParquet with their CRS; object columns as JSON text, and the
dtypes, the columns' dtype and ``attrs`` in the index, so that a reload equals the build exactly) and a JSON tree
(scalars, tuples, dicts, CRSs as WKT, affine transforms, paths, the grid as a marker given back on load,
dataclasses field by field). Only the dataclasses a stage names
([`STORED_TYPES`][bvlos.workflow.stage_runner.STORED_TYPES]) are built on load; any other type is refused when
storing (logged; the stage is then not cached), never pickled.

Each entry has an ``index.json``: format, stage, key, code version, the JSON tree, the warnings, every file with
its size and sha256, and ``hmac``: the HMAC-SHA256 of the rest of the index
([`index_signature`][bvlos.workflow.cache.index_signature]) under the current user's key, kept outside the cache
([`key_file`][bvlos.workflow.cache.key_file]: ``$BVLOS_CACHE_KEY_FILE``, else
``$XDG_STATE_HOME/bvlos/cache.key``, else ``~/.local/state/bvlos/cache.key``; 32 random bytes created on first use,
mode 0600 in a folder of mode 0700, by [`signing_key`][bvlos.workflow.cache.signing_key], so that processes racing to
create it agree). [`StageCache.load`][bvlos.workflow.cache.StageCache.load] uses an entry only when (1) the key
file is a regular file (not a symlink) of the current user's that no one else may read or write, and the cache
folder is the current user's and writable by no one else (else the cache is not used at all, with one warning; a
key that cannot be created, e.g. under a read-only home, likewise: the run goes on without the cache), (2) the
index parses, names this format, stage and key, and its signature is right, (3) the stage folder, the entry
folder and each of its files are the current user's, not group- or world-writable, and not symlinks, (4) the folder
holds exactly the files its index lists, ``.npy`` and ``.parquet`` only, and (5) each file's sha256 equals its
index's (a memory-mapped ``.npy`` is hashed once, as it is opened). An entry that fails any check, or whose
``.npy`` header or Parquet file does not read, is removed with one warning naming it and what failed, built again
and stored in its place (a damaged index is healed, not rebuilt on every run). A cache copied in from anywhere (a
colleague's, a CI artefact), or an entry edited by hand (a forged array, its sha256 written into the index), is then
at worst a stale cache: it holds no code, and an entry is used only when this user's key signed its index, which
records every file. Whoever can read the key can forge entries: it is the user's alone, never in the cache. The
workers of one machine read the same key (same ``$HOME`` or ``$BVLOS_CACHE_KEY_FILE``); the machines of a cluster
sharing a cache folder need the same key file (a shared home, or a copy of it, mode 0600, on each), else each
rebuilds and replaces the others' entries. An entry is written (mode 0600, folders
0700) in a hidden sibling folder and renamed into place, so concurrent workers never see half an entry, and two
that build the same entry keep the first (a damaged or unsigned one in the way is replaced).

Warnings ([`DataWarning`][bvlos.errors.DataWarning] and the others) a stage emits are recorded in its index
([`WARNINGS_META`][bvlos.workflow.cache.WARNINGS_META]) and emitted again by the stage runner, with their category and
message, whenever the entry is reused, so that a second ``bvlos route`` tells the same data problems as the first; its
plain log lines are not repeated.
"""

from __future__ import annotations

import dataclasses
import datetime as dt
import errno
import functools
import hashlib
import hmac
import importlib.metadata
import io
import json
import logging
import mmap
import os
import re
import secrets
import shutil
import stat
import threading
from collections import OrderedDict
from collections.abc import Callable, Iterable, Iterator, Mapping
from dataclasses import dataclass
from enum import Enum
from pathlib import Path
from typing import Any

import geopandas as gpd
import numpy as np
import pandas as pd
import pyproj
import scipy.sparse as sp
import shapely
from affine import Affine
from numpy.typing import NDArray
from pyproj import CRS

from bvlos.config.area import Area
from bvlos.config.terrain import TerrainSettings
from bvlos.grid import Grid

log = logging.getLogger(__name__)

#: Where the stages are stored by default (beside the Overpass downloads of ``build/cache``).
DEFAULT_ROOT = Path("build/cache/stages")
#: The stages, in the order `bvlos.plan_area` runs them.
CACHED_STAGES = ("read.sources", "read.zones", "layers.base", "layers.nofly", "layers.timed", "towers", "pairs")
#: Everything the store holds: the stages, the searches of missions (their routes before they are flown,
#: [`bvlos.workflow.stage_runner.search_key`][bvlos.workflow.stage_runner.search_key]) and per region mission the tiles
#: its corridor ended with ([`bvlos.workflow.corridor`][bvlos.workflow.corridor]).
STORED_STAGES = (*CACHED_STAGES, "search", "corridor")
#: Version of the folder layout and index; entries of another format are misses.
CACHE_FORMAT = 3
#: The variable naming the key file that signs the indexes (default: [`key_file`][bvlos.workflow.cache.key_file]).
KEY_FILE_ENV = "BVLOS_CACHE_KEY_FILE"

_KEY_RE = re.compile(r"^[0-9a-f]{64}$")
_NAME_RE = re.compile(r"^[A-Za-z0-9_][A-Za-z0-9_.-]*\.(npy|parquet)$")
_INDEX = "index.json"
_SIGNATURE = "hmac"  # the index field that holds its HMAC-SHA256
_KEY_BYTES = 32
_PACKAGE = Path(__file__).resolve().parents[1]

# Area fields no stage reads (the name, the file and the credits only appear in messages and outputs).
_ALWAYS = ("name", "path", "missions", "sources.attribution")
#: Area fields (dotted: a field of a section) each stage's key leaves out; every other field counts.
IGNORED: Mapping[str, tuple[str, ...]] = {
    "read.sources": (
        *_ALWAYS, "sources.no_fly", "sources.no_fly_osm", "zone_rules", "clearance_m", "environment", "objective",
        "drone", "towers", "link", "handover", "flight", "utm", "search",
    ),
    "read.zones": (
        *_ALWAYS, "sources.towers", "sources.population", "sources.cache_folder", "clearance_m", "environment",
        "objective", "drone", "towers", "population", "obstacles", "link", "handover", "flight", "terrain", "utm",
        "search",
    ),
    "layers.base": (
        *_ALWAYS, "sources", "zone_rules", "environment", "objective", "towers", "link", "handover",
        "flight.tola_rules", "flight.end", "flight.max_wait_min", "flight.zone_time_buffer_s", "search",
    ),
    "towers": (
        *_ALWAYS, "sources", "zone_rules", "clearance_m", "environment", "objective", "drone", "population",
        "obstacles", "link", "handover", "flight", "utm", "search",
    ),
    "pairs": (
        *_ALWAYS, "sources", "zone_rules", "clearance_m", "objective", "drone", "population", "obstacles", "towers",
        "flight", "search",
    ),
}  # fmt: skip
#: Area fields the missions' search leaves out of its key
#: ([`search_key`][bvlos.workflow.stage_runner.search_key]): the sources count by the stages' keys in the graph's key,
#: the missions searched by their ends.
SEARCH_IGNORED = (*_ALWAYS, "sources")
#: Settings added after areas were cached, with the default that means what the areas meant before: left out of the
#: keys when at it.
LATER_DEFAULTS: Mapping[str, Any] = {"zone_rules.start_column": None, "zone_rules.end_column": None}
#: Key of the index's ``meta`` that holds the warnings a stage emitted: [["module:Category", "message"], ...].
WARNINGS_META = "__warnings__"
#: Layers the pairs never read (the search graph reads the risk; the obstacle table is the vector form of
#: ``obstacles``, for verification).
PAIRS_IGNORE_LAYERS = frozenset({"grid", "population", "risk", "obstacle_table", "timed"})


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
    existed); one with it has [`terrain_settings`][bvlos.workflow.cache.terrain_settings]. So for the settings of
    [`LATER_DEFAULTS`][bvlos.workflow.cache.LATER_DEFAULTS] left at their default. ``[utm]`` counts only under
    ``[risk] max_igrc`` (it then widens the cubes the budget blocks: [`bvlos.workflow.risk`][bvlos.workflow.risk]).
    """
    out = canonical(area, memo)
    if area.terrain is None:
        out.pop("terrain", None)
    elif "terrain" in out:
        out["terrain"] = terrain_settings(area.terrain, memo)
    if area.risk is None or area.risk.max_igrc is None:  # [utm] changes the layers only under a max_igrc budget
        out.pop("utm", None)
    for name, default in LATER_DEFAULTS.items():  # unused later settings leave the keys as they were
        table, _, key = name.partition(".")
        if isinstance(out.get(table), dict) and out[table].get(key, default) == default:
            out[table].pop(key, None)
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
class CacheKeyError(Exception):
    """The key that signs the indexes cannot be read or created, or is not the current user's alone (the cache is
    then not used)."""


def key_file() -> Path:
    """Where the key that signs the indexes is: ``$BVLOS_CACHE_KEY_FILE``, else ``$XDG_STATE_HOME/bvlos/cache.key``
    (``~/.local/state/bvlos/cache.key`` when ``XDG_STATE_HOME`` is unset or not an absolute path)."""
    if env := os.environ.get(KEY_FILE_ENV):
        return Path(env).expanduser()
    state = os.environ.get("XDG_STATE_HOME", "")
    base = Path(state) if os.path.isabs(state) else Path(os.path.expanduser("~")) / ".local" / "state"
    return base / "bvlos" / "cache.key"


def signing_key(path: Path | None = None) -> bytes:
    """The current user's key that signs the indexes ([`key_file`][bvlos.workflow.cache.key_file] by default),
    created on first use: 32 random bytes, mode 0600 in a folder created 0700.

    Two processes creating it at once agree: each writes a key of its own into a temporary file and hard-links it
    into place, which fails for all but the first; every one then reads the file in place.

    Raises
    ------
    CacheKeyError
        the file is a symlink, not a regular file, another user's, readable or writable by others, shorter than 32
        bytes, or cannot be read or created (e.g. a read-only home), or its path is relative (no home folder).
    """
    path = key_file() if path is None else path
    if not path.is_absolute():  # a worker elsewhere would read another file
        raise CacheKeyError(f"{path} is not an absolute path")
    try:
        return _read_key(path)
    except FileNotFoundError:
        pass
    try:
        path.parent.mkdir(parents=True, exist_ok=True, mode=0o700)
        tmp = path.parent / f".{path.name}.{secrets.token_hex(8)}.tmp"
        fd = os.open(tmp, os.O_WRONLY | os.O_CREAT | os.O_EXCL | os.O_NOFOLLOW, 0o600)
        try:
            with os.fdopen(fd, "wb") as f:
                f.write(secrets.token_bytes(_KEY_BYTES))
                f.flush()
                os.fsync(f.fileno())
            try:
                os.link(tmp, path)  # never replaces a key in place
            except FileExistsError:
                pass  # another process created it first: both use its key
        finally:
            tmp.unlink(missing_ok=True)
    except OSError as exc:
        raise CacheKeyError(f"cannot create {path} ({exc.strerror or exc})") from None
    try:
        return _read_key(path)
    except FileNotFoundError:
        raise CacheKeyError(f"{path} vanished as it was created") from None


def _read_key(path: Path) -> bytes:
    """The key in ``path``, checked (FileNotFoundError when there is none)."""
    try:
        fd = os.open(path, os.O_RDONLY | os.O_NOFOLLOW | os.O_NONBLOCK)
    except FileNotFoundError:
        raise
    except OSError as exc:
        if exc.errno == errno.ELOOP:
            raise CacheKeyError(f"{path} is a symlink") from None
        raise CacheKeyError(f"cannot read {path} ({exc.strerror or exc})") from None
    with os.fdopen(fd, "rb") as f:
        st = os.fstat(fd)
        if not stat.S_ISREG(st.st_mode):
            raise CacheKeyError(f"{path} is not a regular file")
        if st.st_uid != os.getuid():
            raise CacheKeyError(f"{path} belongs to another user (uid {st.st_uid})")
        if st.st_mode & 0o077:
            raise CacheKeyError(f"{path} is readable or writable by others (mode {stat.S_IMODE(st.st_mode):o})")
        key = f.read(4096)
    if len(key) < _KEY_BYTES:
        raise CacheKeyError(f"{path} holds {len(key)} bytes, fewer than {_KEY_BYTES}")
    return key


def index_signature(index: Mapping[str, Any], key: bytes) -> str:
    """HMAC-SHA256 (hex) under ``key`` of an index's canonical JSON (sorted keys, no spaces), its signature field
    left out; the index lists every file with its sha256, so the signature covers the whole entry."""
    body = {k: v for k, v in index.items() if k != _SIGNATURE}
    text = json.dumps(body, sort_keys=True, separators=(",", ":"))
    return hmac.new(key, text.encode(), hashlib.sha256).hexdigest()


def _signed(index: Mapping[str, Any], key: bytes) -> bool:
    found = index.get(_SIGNATURE)
    return isinstance(found, str) and hmac.compare_digest(found, index_signature(index, key))


class CacheEntryError(Exception):
    """An entry that cannot be used: damaged, incomplete, forged or not the current user's alone (a miss, and
    replaced)."""


class UntrustedEntryError(CacheEntryError):
    """An entry (or cache folder) that others may have written: a symlink, another user's, group- or
    world-writable (a miss, and replaced)."""


def _untrusted(path: Path, *, follow: bool = False) -> str | None:
    """Why ``path`` may have been written by someone else (None when it is the current user's alone).

    ``follow``: ``path`` itself may be a symlink (the cache folder); else a symlink is refused.
    """
    try:
        st = path.stat() if follow else path.lstat()
    except OSError as exc:
        return f"{path.name}: {exc.strerror or exc}"
    if stat.S_ISLNK(st.st_mode):
        return f"{path.name} is a symlink"
    if st.st_uid != os.getuid():
        return f"{path.name} belongs to another user (uid {st.st_uid})"
    if st.st_mode & 0o022:
        return f"{path.name} is writable by others (mode {stat.S_IMODE(st.st_mode):o})"
    return None


def _file_sha256(data: bytes | Path) -> str:
    if isinstance(data, Path):
        with open(data, "rb") as f:
            return hashlib.file_digest(f, "sha256").hexdigest()
    return hashlib.sha256(data).hexdigest()


@dataclass(frozen=True)
class Entry:
    """One stored stage: its folder and index (read, not yet checked)."""

    folder: Path
    index: dict[str, Any]

    @property
    def meta(self) -> dict[str, Any]:
        """The index's metadata (the warnings the stage's build emitted)."""
        meta = self.index.get("meta", {})
        return meta if isinstance(meta, dict) else {}

    def check(self) -> None:
        """The trust and integrity checks of the module docstring, before anything is read.

        Raises
        ------
        UntrustedEntryError
            the stage or entry folder or one of its files a symlink, another user's or writable by others.
        CacheEntryError
            a file missing, unlisted, or whose size or sha256 differ from the index.
        """
        files = self.index.get("files")
        if not isinstance(files, dict):
            raise CacheEntryError("its index lists no files")
        if bad := sorted(str(n) for n in files if not (isinstance(n, str) and _NAME_RE.match(n))):
            raise CacheEntryError(f"its index lists {', '.join(bad)}, not a .npy or .parquet file")
        for path in (self.folder.parent, self.folder):
            if reason := _untrusted(path):
                raise UntrustedEntryError(reason)
        for child in self.folder.iterdir():
            if reason := _untrusted(child):
                raise UntrustedEntryError(reason)
            if not stat.S_ISREG(child.lstat().st_mode):
                raise UntrustedEntryError(f"{child.name} is not a regular file")
            if child.name != _INDEX and child.name not in files:
                raise CacheEntryError(f"{child.name} is not among the files its index lists")
        for name in files:
            if not (self.folder / name).is_file():
                raise CacheEntryError(f"{name} is missing")

    def _bytes(self, name: str) -> bytes:
        """A file's content, checked against its index."""
        data = (self.folder / name).read_bytes()
        self._verify(name, len(data), _file_sha256(data))
        return data

    def _verify(self, name: str, size: int, sha256: str) -> None:
        meta = self.index["files"][name]
        if not isinstance(meta, dict) or (size, sha256) != (meta.get("bytes"), meta.get("sha256")):
            raise CacheEntryError(f"{name}: content differs from its index (sha256)")

    def array(self, name: str, *, mmap: bool) -> NDArray[Any]:
        """A stored ``.npy`` (no pickle), its sha256 checked: a read-only memory map when ``mmap`` (the file hashed
        once first), else a copy read from the checked bytes."""
        file = f"{name}.npy"
        if file not in self.index["files"]:
            raise CacheEntryError(f"{file} is not in its index")
        try:
            if mmap:
                path = self.folder / file
                self._verify(file, path.stat().st_size, _file_sha256(path))
                return np.load(path, mmap_mode="r", allow_pickle=False)
            return np.load(io.BytesIO(self._bytes(file)), allow_pickle=False)
        except CacheEntryError:
            raise
        except Exception as exc:  # a damaged header fails in many ways (ValueError, SyntaxError, TokenError, ...)
            raise CacheEntryError(f"{file}: not a readable .npy ({type(exc).__name__}: {exc})") from None

    def table(self, name: str, node: Mapping[str, Any]) -> pd.DataFrame:
        """A stored Parquet table (GeoParquet for a GeoDataFrame), its sha256 checked, dtypes, JSON columns and
        ``attrs`` restored from the index."""
        file = f"{name}.parquet"
        if file not in self.index["files"]:
            raise CacheEntryError(f"{file} is not in its index")
        data = io.BytesIO(self._bytes(file))
        try:
            frame = pd.read_parquet(data)  # geometries as WKB: built below with the CRS of the index, parsed once
        except Exception as exc:
            raise CacheEntryError(f"{file}: not a readable Parquet file ({type(exc).__name__}: {exc})") from None
        return _restore_table(frame, node)


#: The entries a [`StageCache`][bvlos.workflow.cache.StageCache] keeps loaded (``load(keep=True)``), the last used:
#: each holds a few memory maps (a tile's pairs: five), and a process may hold about 65,000 maps on Linux.
KEPT_ENTRIES = 2048


def _same_grid(a: Grid | None, b: Grid | None) -> bool:
    """Whether two grids are one for the grid marker: the same object, or equal fields with the same CRS object
    (a CRS's own equality is slow)."""
    if a is b:
        return True
    if a is None or b is None:
        return False
    return a.crs is b.crs and (a.bounds, a.cell_size, a.levels) == (b.bounds, b.cell_size, b.levels)


def drop_resident_pages(value: Any) -> None:
    """Drop the pages of the read-only memory maps in ``value`` (an array, or the fields of a dataclass, recursively)
    from this process's resident memory: they stay in the page cache and are mapped again (a minor fault) when next
    read. For what a kept entry ([`StageCache.load`][bvlos.workflow.cache.StageCache.load] with ``keep``) holds
    between its uses, so that the process's memory counts only what it reads. Other values are left alone."""
    if isinstance(value, np.memmap):
        mapped = getattr(value, "_mmap", None)  # numpy's map of the file; None for a view made another way
        if isinstance(mapped, mmap.mmap) and not mapped.closed and hasattr(mmap, "MADV_DONTNEED"):
            mapped.madvise(mmap.MADV_DONTNEED)
    elif dataclasses.is_dataclass(value) and not isinstance(value, type):
        for f in dataclasses.fields(value):
            drop_resident_pages(getattr(value, f.name))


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
        self._refused: str | None = None  # why the folder was refused, once warned
        self._key: bytes | None = None  # the signing key, read on first use
        self._kept: OrderedDict[tuple[Any, ...], tuple[Grid | None, Entry]] = OrderedDict()  # load(keep=True)
        self._kept_lock = threading.Lock()

    def __repr__(self) -> str:
        return f"StageCache({str(self.root)!r})"

    def __getstate__(self) -> dict[str, Any]:
        # a cache sent to a worker never carries the key (it reads its own) nor the entries this process keeps
        return {**self.__dict__, "_key": None, "_kept": None, "_kept_lock": None}

    def __setstate__(self, state: dict[str, Any]) -> None:
        self.__dict__.update(state)
        self._kept, self._kept_lock = OrderedDict(), threading.Lock()

    def _folder(self, stage: str, key: str) -> Path:
        if stage not in STORED_STAGES or not _KEY_RE.match(key):
            raise ValueError(f"stage {stage!r} / key {key!r}: expected one of {STORED_STAGES} and 64 hex digits")
        return self.root / stage / key

    def _usable(self) -> bool:
        """Whether the signing key is at hand and the cache folder is the current user's alone (else warned once, and
        neither read nor written)."""
        if self._key is None:
            try:
                self._key = signing_key()
            except CacheKeyError as exc:
                self._refuse(f"no key to sign its indexes: {exc}", f"fix it or set ${KEY_FILE_ENV}")
                return False
        if not self.root.exists():
            return True
        reason = _untrusted(self.root, follow=True)
        if reason is not None:
            self._refuse(reason, "make it yours alone (chmod go-w) or choose another --cache")
        return reason is None

    def _refuse(self, reason: str, fix: str) -> None:
        if self._refused != reason:
            self._refused = reason
            log.warning("cache: not using %s: %s; %s", self.root, reason, fix)

    def get(self, stage: str, key: str) -> Entry | None:
        """The entry of ``stage`` under ``key`` (its index signed, its files not yet checked), or None: missing, or a
        damaged index, one of another stage, key or format, or one not signed by this user's key (then the entry is
        removed, with a warning)."""
        folder = self._folder(stage, key)
        if not self._usable() or not (folder.exists() or folder.is_symlink()):
            return None
        try:
            index = json.loads((folder / _INDEX).read_bytes())
            if not isinstance(index, dict):
                raise ValueError("not a JSON object")
        except (OSError, ValueError) as exc:
            self._reject(folder, f"{_INDEX} unreadable ({exc})")
            return None
        found = (index.get("format"), index.get("stage"), index.get("key"))
        if found != (CACHE_FORMAT, stage, key):
            self._reject(folder, f"{_INDEX} is of format/stage/key {found}")
            return None
        assert self._key is not None  # read by _usable
        if not _signed(index, self._key):
            self._reject(folder, f"{_INDEX} is not signed by this user's key {key_file()} (copied or edited)")
            return None
        return Entry(folder, index)

    def load(
        self,
        stage: str,
        key: str,
        *,
        types: Iterable[type] = (),
        grid: Grid | None = None,
        mmap: bool = True,
        keep: bool = False,
    ) -> Entry | None:
        """The entry of ``stage`` under ``key`` once checked ([`Entry.check`][bvlos.workflow.cache.Entry.check]),
        with its value decoded (``entry.index["value"]`` replaced by it), or None (a miss).

        ``types`` are the dataclasses the value may hold (no other class is built), ``grid`` the area's (for the
        grid marker); with ``mmap`` the arrays of the value's own fields are read-only memory maps, the others (and
        all without ``mmap``) copies.

        ``keep`` (with ``mmap``): this store object keeps the loaded entry (its memory maps: address space, not
        memory), the last [`KEPT_ENTRIES`][bvlos.workflow.cache.KEPT_ENTRIES] of them, and a later ``keep`` load of
        the same stage, key, types and grid returns it without reading or checking the files again: a region's
        passes and missions load the same tiles' pairs many times
        ([`bvlos.workflow.tile_pairs`][bvlos.workflow.tile_pairs]). The files are checked when first mapped, as
        for a map the caller holds: a change made to them later is not checked again while the entry is kept.

        An entry that fails a check or does not decode is removed with one warning naming it and what failed, so
        that the stage is built and stored again.
        """
        kept = (stage, key, tuple(types)) if keep and mmap else None
        if kept is not None:
            with self._kept_lock:
                held = self._kept.get(kept)
                if held is not None and _same_grid(held[0], grid):
                    self._kept.move_to_end(kept)
                    return held[1]
        entry = self.get(stage, key)
        if entry is None:
            return None
        try:
            entry.check()
            value = _decode(entry.index.get("value"), entry, _Types(types), grid, mmap)
        except (CacheEntryError, OSError) as exc:
            self._reject(entry.folder, str(exc))
            return None
        loaded = Entry(entry.folder, {**entry.index, "value": value})
        if kept is not None:
            with self._kept_lock:
                self._kept[kept] = (grid, loaded)
                self._kept.move_to_end(kept)
                while len(self._kept) > KEPT_ENTRIES:
                    self._kept.popitem(last=False)
        return loaded

    def _reject(self, folder: Path, reason: str) -> None:
        log.warning("cache: %s unusable (%s); rebuilding it", folder, reason)
        if folder.parent.is_symlink():  # never remove anything through a symlinked stage folder: the link only
            self._remove(folder.parent)
        else:
            self._remove(folder)

    def _remove(self, folder: Path) -> None:
        try:
            if folder.is_symlink() or not folder.is_dir():
                folder.unlink()
            else:
                shutil.rmtree(folder)
        except FileNotFoundError:
            pass
        except OSError as exc:
            log.warning("cache: could not remove %s (%s)", folder, exc)

    def put(
        self, stage: str, key: str, value: Any, *, types: Iterable[type] = (), meta: Mapping[str, Any] | None = None,
    ) -> None:  # fmt: skip
        """Store ``value`` under ``key``: its arrays as ``.npy``, tables as (Geo)Parquet, the rest as JSON in the
        index (`encode`); a no-op when another process stored a good entry first, and a damaged one is replaced.

        A value of a type the codec does not know, and disk errors, are logged and swallowed: the cache is an
        optimisation, a run never fails on it.
        """
        folder = self._folder(stage, key)
        try:
            node, arrays, tables = encode(value, types)
        except TypeError as exc:
            log.warning("cache: not storing %s: %s", stage, exc)
            return
        if not self._usable():
            return
        tmp = folder.parent / f".tmp-{key[:16]}-{secrets.token_hex(4)}"
        try:
            self.root.mkdir(parents=True, exist_ok=True, mode=0o700)
            if (folder.parent.exists() or folder.parent.is_symlink()) and _untrusted(folder.parent):
                self._remove(folder.parent)  # others may have swapped any of its entries: all replaced
            folder.parent.mkdir(exist_ok=True, mode=0o700)
            tmp.mkdir(mode=0o700)
            files: dict[str, dict[str, Any]] = {}

            def write(name: str, fill: Callable[[Any], None]) -> None:
                path = tmp / name
                with os.fdopen(os.open(path, os.O_WRONLY | os.O_CREAT | os.O_EXCL, 0o600), "wb") as f:
                    fill(f)
                files[name] = {"bytes": path.stat().st_size, "sha256": _file_sha256(path)}

            for name, a in arrays.items():
                write(f"{name}.npy", functools.partial(_save_npy, a=a))
            for name, frame in tables.items():
                write(f"{name}.parquet", functools.partial(_save_table, frame=frame))
            index = {"format": CACHE_FORMAT, "stage": stage, "key": key, "code": code_version(), "files": files,
                     "value": node, "meta": dict(meta or {})}  # fmt: skip
            assert self._key is not None  # read by _usable
            index[_SIGNATURE] = index_signature(json.loads(json.dumps(index)), self._key)  # as it will be read back
            with os.fdopen(os.open(tmp / _INDEX, os.O_WRONLY | os.O_CREAT | os.O_EXCL, 0o600), "wb") as f:
                f.write(json.dumps(index, indent=1, sort_keys=True).encode())
            self._place(tmp, folder, stage, key)
        except (OSError, ValueError, TypeError) as exc:
            log.warning("cache: could not store %s under %s (%s); running without it", stage, self.root, exc)
        finally:
            shutil.rmtree(tmp, ignore_errors=True)

    def _place(self, tmp: Path, folder: Path, stage: str, key: str) -> None:
        """Rename the written ``tmp`` into place; keep a good entry another process stored first, replace a bad one."""
        try:
            tmp.rename(folder)
            return
        except OSError:
            if not (folder.exists() or folder.is_symlink()):
                raise
        try:
            index = json.loads((folder / _INDEX).read_bytes())
            good = isinstance(index, dict) and (index.get("format"), index.get("stage"), index.get("key")) == (
                CACHE_FORMAT, stage, key) and self._key is not None and _signed(index, self._key)  # fmt: skip
        except (OSError, ValueError):
            good = False
        if good and not _untrusted(folder):
            log.debug("cache: %s %s already stored by another process", stage, key[:12])
            return
        self._remove(folder)
        tmp.rename(folder)

    def discard(self, stage: str, key: str) -> None:
        """Remove one entry."""
        self._remove(self._folder(stage, key))

    def entries(self) -> Iterator[Path]:
        """Folders of the stored entries (``<root>/<stage>/<key>/`` with an index), and staging leftovers."""
        for stage in STORED_STAGES:
            folder = self.root / stage
            if not folder.is_dir() or folder.is_symlink():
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
        for folder in (*(self.root / s for s in STORED_STAGES), self.root):
            try:
                folder.rmdir()
            except OSError:
                pass  # missing, or holds something not ours
        return count


def _save_npy(f: Any, a: NDArray[Any]) -> None:
    np.save(f, np.ascontiguousarray(a), allow_pickle=False)


def _save_table(f: Any, frame: pd.DataFrame) -> None:
    frame.to_parquet(f)  # a RangeIndex as metadata, any other index as columns: both restored


def as_cache(cache: StageCache | str | Path | None) -> StageCache | None:
    """A [`StageCache`][bvlos.workflow.cache.StageCache] from a cache, a folder, or None (no cache)."""
    if cache is None or isinstance(cache, StageCache):
        return cache
    if isinstance(cache, str | Path):
        return StageCache(cache)
    raise TypeError(f"cache must be a StageCache, a folder or None, not {type(cache).__qualname__}")


# ------------------------------------------------------------------------------ the codec: values <-> files, JSON
_SCALARS = (bool, int, float, str, type(None))


class _Types:
    """The dataclasses the codec may build, by ``module.qualname`` (no other class is ever looked up)."""

    def __init__(self, types: Iterable[type]) -> None:
        self.by_name = {_type_name(t): t for t in types}

    def __getitem__(self, name: str) -> type:
        try:
            return self.by_name[name]
        except KeyError:
            raise CacheEntryError(f"its index names the type {name!r}, not one this stage stores") from None


def _type_name(t: type) -> str:
    return f"{t.__module__}.{t.__qualname__}"


def encode(value: Any, types: Iterable[type] = ()) -> tuple[Any, dict[str, NDArray[Any]], dict[str, pd.DataFrame]]:
    """A value as (a JSON node, arrays for ``.npy``, tables for Parquet), each array and table by the dotted path of
    its field (``terrain.high``, ``surfaces.0.amsl``).

    Known: None, bool, int, float, str, NumPy scalars, lists, tuples, dicts, ndarrays (not of objects), CSR matrices,
    (Geo)DataFrames (their object columns as JSON text, dtypes and ``attrs`` in the node), CRSs, Affines, paths, the
    [`Grid`][bvlos.grid.Grid] (a marker: the area's is given back on load), and the dataclasses in ``types``.

    Raises
    ------
    TypeError
        any other type (nothing is ever pickled).
    """
    arrays: dict[str, NDArray[Any]] = {}
    tables: dict[str, pd.DataFrame] = {}
    known = {_type_name(t) for t in types}

    def enc(v: Any, path: str, depth: int) -> Any:
        leaf = _leaf(v)
        if leaf is not _NOT_A_LEAF:
            return leaf
        if isinstance(v, np.ndarray):
            if v.dtype.hasobject:
                raise TypeError(f"{path or 'the value'}: an array of Python objects")
            arrays[path or "value"] = v
            return {"array": path or "value", "mmap": depth <= 1}
        if isinstance(v, sp.csr_array):
            parts = {p: enc(getattr(v, p), f"{path}.{p}", depth) for p in ("data", "indices", "indptr")}
            return {"csr": list(v.shape), **parts}
        if isinstance(v, pd.DataFrame):
            tables[path or "value"] = frame = _storable_table(v, path)
            return _table_node(v, frame, path or "value", enc)
        if dataclasses.is_dataclass(v) and not isinstance(v, type):
            if _type_name(type(v)) not in known:
                raise TypeError(f"{path or 'the value'}: a {_type_name(type(v))}, not a dataclass this stage stores")
            fields = {f.name: enc(getattr(v, f.name), _join(path, f.name), depth + 1) for f in dataclasses.fields(v)}
            return {"dataclass": _type_name(type(v)), "fields": fields}
        if isinstance(v, list | tuple):
            return {type(v).__name__: [enc(x, _join(path, str(i)), depth + 1) for i, x in enumerate(v)]}
        if isinstance(v, dict):
            items = list(v.items())
            return {"dict": [[enc(k, _join(path, f"k{i}"), 2), enc(x, _join(path, str(i)), 2)]
                             for i, (k, x) in enumerate(items)]}  # fmt: skip
        raise TypeError(f"{path or 'the value'}: a {type(v).__module__}.{type(v).__qualname__}, which the cache "
                        f"does not store")  # fmt: skip

    return enc(value, "", 0), arrays, tables


_NOT_A_LEAF = object()


def _leaf(v: Any) -> Any:
    """The JSON node of a value that holds no array or table (`_NOT_A_LEAF` for any other)."""
    if isinstance(v, _SCALARS):
        return v
    if isinstance(v, np.generic):
        return {"scalar": v.dtype.str, "hex": v.tobytes().hex()}
    if isinstance(v, Grid):
        return {"grid": True}
    if isinstance(v, CRS):
        return {"crs": v.to_wkt()}
    if isinstance(v, Affine):
        return {"affine": list(v)[:6]}
    if isinstance(v, Path):
        return {"path": str(v)}
    return _NOT_A_LEAF


def _join(path: str, name: str) -> str:
    return f"{path}.{name}" if path else name


def _storable_table(frame: pd.DataFrame, path: str) -> pd.DataFrame:
    """``frame`` with its object columns as JSON text (lists, None and str kept exactly); TypeError when a column
    name is not a string or a cell is not JSON (e.g. a geometry outside the geometry column)."""
    if not all(isinstance(c, str) for c in frame.columns):
        raise TypeError(f"{path}: a table whose column names are not all strings")
    out = frame.copy(deep=False)
    out.attrs = {}
    for c in frame.columns:
        if frame[c].dtype == object:
            try:
                out[c] = [json.dumps(x, allow_nan=True) for x in frame[c]]
            except TypeError as exc:
                raise TypeError(f"{path}: column {c!r} holds a value the cache does not store ({exc})") from None
    return out


def _table_node(frame: pd.DataFrame, stored: pd.DataFrame, name: str, enc: Callable[[Any, str, int], Any]) -> Any:
    geo = isinstance(frame, gpd.GeoDataFrame)
    geometries = {c: frame[c].crs for c in frame.columns if isinstance(frame[c].dtype, gpd.array.GeometryDtype)}
    return {
        "table": name,
        "geo": geo,
        "geometry": {c: None if crs is None else crs.to_wkt() for c, crs in geometries.items()},
        "active": frame._geometry_column_name if geo else None,
        "json": [c for c in frame.columns if frame[c].dtype == object],
        "dtypes": {c: str(frame[c].dtype) for c in frame.columns if not (geo and frame[c].dtype.name == "geometry")},
        "columns_dtype": str(frame.columns.dtype),
        "attrs": enc(dict(frame.attrs), f"{name}.attrs", 2),
    }


@functools.lru_cache(maxsize=32)
def _crs(wkt: str) -> CRS:
    """A CRS from its WKT, parsed once (pyproj takes some 30 ms a parse)."""
    return CRS.from_wkt(wkt)


def _restore_table(frame: pd.DataFrame, node: Mapping[str, Any]) -> pd.DataFrame:
    """A table read back as it was stored: JSON columns decoded, dtypes and the columns' dtype restored."""
    try:
        for c in node.get("json", ()):
            frame[c] = pd.Series(json.loads("[" + ",".join(frame[c]) + "]"), index=frame.index, dtype=object)
        for c, dtype in node.get("dtypes", {}).items():
            if str(frame[c].dtype) != dtype:
                frame[c] = frame[c].astype(dtype)
        for c, wkt in node.get("geometry", {}).items():
            frame[c] = gpd.GeoSeries.from_wkb(frame[c], index=frame.index, crs=None if wkt is None else _crs(wkt))
        if node.get("geo"):
            active = node.get("active")
            frame = gpd.GeoDataFrame(frame, geometry=active if active in frame.columns else None)
        frame.columns = pd.Index(list(frame.columns), dtype=node.get("columns_dtype", "object"))
    except (KeyError, TypeError, ValueError, shapely.errors.ShapelyError) as exc:
        raise CacheEntryError(f"{node.get('table')}.parquet: its columns differ from its index ({exc})") from None
    return frame


def _decode_tag(tag: str, body: Any, dec: Callable[[Any], Any], grid: Grid | None) -> Any:
    """A one-key node of `encode` (`_NOT_A_LEAF` when ``tag`` is not one)."""
    if tag in ("list", "tuple") and isinstance(body, list):
        items = [dec(x) for x in body]
        return items if tag == "list" else tuple(items)
    if tag == "dict" and isinstance(body, list):
        return {dec(k): dec(v) for k, v in body}
    if tag == "grid":
        if grid is None:
            raise CacheEntryError("its value holds a grid, and none was given")
        return grid
    if tag == "crs":
        return _crs(body)
    if tag == "affine":
        return Affine(*body)
    if tag == "path":
        return Path(body)
    return _NOT_A_LEAF


def _decode(node: Any, entry: Entry, types: _Types, grid: Grid | None, mmap: bool) -> Any:
    """The value `encode` stored (``node`` from the index, arrays and tables from ``entry``'s checked files)."""

    def dec(n: Any) -> Any:
        if isinstance(n, _SCALARS):
            return n
        if isinstance(n, dict) and len(n) == 1:
            ((tag, body),) = n.items()
            value = _decode_tag(tag, body, dec, grid)
            if value is not _NOT_A_LEAF:
                return value
        if not isinstance(n, dict):
            raise CacheEntryError(f"its index holds a value node of type {type(n).__name__}")
        if "array" in n:
            return entry.array(n["array"], mmap=mmap and bool(n.get("mmap")))
        if "table" in n:
            frame = entry.table(n["table"], n)
            frame.attrs = dec(n.get("attrs", {"dict": []}))
            return frame
        if "csr" in n:
            return sp.csr_array((dec(n["data"]), dec(n["indices"]), dec(n["indptr"])), shape=tuple(n["csr"]))
        if "scalar" in n:
            return np.frombuffer(bytes.fromhex(n["hex"]), dtype=np.dtype(n["scalar"]))[0]
        if "dataclass" in n:
            cls = types[n["dataclass"]]
            fields = n.get("fields", {})
            names = {f.name for f in dataclasses.fields(cls)}
            if set(fields) != names:
                raise CacheEntryError(f"its {cls.__name__} has the fields {sorted(fields)}, not {sorted(names)}")
            return cls(**{k: dec(v) for k, v in fields.items()})
        raise CacheEntryError(f"its index holds an unknown value node {sorted(n)}")

    try:
        return dec(node)
    except CacheEntryError:
        raise
    except (KeyError, TypeError, ValueError, IndexError, pyproj.exceptions.CRSError) as exc:
        raise CacheEntryError(f"its value does not decode ({type(exc).__name__}: {exc})") from None
