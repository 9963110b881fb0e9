"""Limits on what is read: the bounds every reader of a source keeps, so that a hostile or broken file is refused
with one line instead of hanging the run or exhausting memory.

- Files read whole (JSON zone files, area files): at most [`MAX_JSON_BYTES`][bvlos.limits.MAX_JSON_BYTES] /
  [`MAX_AREA_FILE_BYTES`][bvlos.limits.MAX_AREA_FILE_BYTES]; nested at most [`MAX_DEPTH`][bvlos.limits.MAX_DEPTH]
  levels; integers within int64 ([`load_json`][bvlos.limits.load_json], [`load_toml`][bvlos.limits.load_toml]).
- Compressed sources (``.gz``, ``.bz2``, a zip member): decompressed at most
  [`MAX_RATIO`][bvlos.limits.MAX_RATIO] times their compressed size or
  [`MIN_DECOMPRESSED_LIMIT`][bvlos.limits.MIN_DECOMPRESSED_LIMIT], whichever is larger, counted as the stream is read,
  never taken from a header ([`check_decompressed`][bvlos.limits.check_decompressed]).
- Rasters (population, DEMs): the pixels of the window read must fit in the plan's memory limit (``--max-memory``,
  else the memory available), checked before reading ([`check_read_bytes`][bvlos.limits.check_read_bytes]).
"""

from __future__ import annotations

import bz2
import contextvars
import gzip
import json
import re
import tomllib
import zipfile
import zlib
from collections.abc import Callable, Iterator
from contextlib import contextmanager
from pathlib import Path
from typing import IO, Any

from bvlos.errors import InputError

#: Largest JSON file read whole (zone files), bytes.
MAX_JSON_BYTES = 256 * 2**20
#: Largest area file (TOML), bytes.
MAX_AREA_FILE_BYTES = 16 * 2**20
#: Deepest nesting of arrays and tables/objects in a JSON or TOML file (GeoJSON needs 6, an area file 4).
MAX_DEPTH = 64
#: Largest integer magnitude read from JSON or TOML (int64).
MAX_INT = 2**63 - 1
#: A compressed source may decompress to at most this many times its own size ...
MAX_RATIO = 100
#: ... or to this many bytes, whichever is larger.
MIN_DECOMPRESSED_LIMIT = 2**30

_CHUNK = 1 << 20
_limit: contextvars.ContextVar[int | None] = contextvars.ContextVar("bvlos_read_memory_limit", default=None)


def _size(n: float) -> str:
    for unit, scale in (("GiB", 2**30), ("MiB", 2**20), ("KiB", 2**10)):
        if n >= scale:
            return f"{n / scale:.3g} {unit}"
    return f"{int(n)} B"


# ------------------------------------------------------------------------------ files read whole
def _read_capped(path: Path, limit: int, what: str) -> bytes:
    """The bytes of ``path``, refused when over ``limit`` (checked by size and while reading)."""
    try:
        size = path.stat().st_size
        if size > limit:
            raise InputError(
                f"{path}: the {what} is {_size(size)}, more than the {_size(limit)} bvlos reads whole; "
                "split it or keep only the features over the area"
            )
        with path.open("rb") as f:
            data = f.read(limit + 1)
    except FileNotFoundError:
        raise InputError(f"{path}: {what} not found; check the path") from None
    except OSError as exc:
        raise InputError(f"{path}: cannot read the {what} ({exc})") from None
    if len(data) > limit:
        raise InputError(f"{path}: the {what} is more than the {_size(limit)} bvlos reads whole; split it")
    return data


class _BigInt(int):
    """An integer literal too long for int64, kept as its digit count until the tree check names its key."""

    digits: int


def _parse_int(text: str) -> int:
    if len(text.lstrip("-")) > 18:
        try:
            value = int(text)
        except ValueError:
            value = MAX_INT + 1
        if abs(value) <= MAX_INT:
            return value
        big = _BigInt(MAX_INT + 1)
        big.digits = len(text.lstrip("-"))
        return big
    return int(text)


def _key(parts: list[str | int]) -> str:
    out = ""
    for p in parts:
        out += f"[{p}]" if isinstance(p, int) else (f".{p}" if out else str(p))
    return out or "(the document)"


def _path_to(doc: Any, target: Any) -> list[str | int]:
    """The keys from ``doc`` down to the object ``target`` (by identity), for a message."""
    stack: list[tuple[Any, list[str | int]]] = [(doc, [])]
    while stack:
        value, keys = stack.pop()
        if value is target:
            return keys
        if len(keys) <= MAX_DEPTH:
            items = value.items() if isinstance(value, dict) else enumerate(value) if isinstance(value, list) else ()
            stack.extend((v, [*keys, k]) for k, v in items if isinstance(v, dict | list) or v is target)
    return []


def check_tree(doc: Any, path: Path, what: str) -> None:
    """Refuse a parsed JSON/TOML document nested deeper than [`MAX_DEPTH`][bvlos.limits.MAX_DEPTH] or holding an
    integer beyond int64; the message names the file and the key (iterative: no recursion; the keys are found again
    only for the message)."""
    stack: list[tuple[Any, int]] = [(doc, 0)]
    while stack:
        value, depth = stack.pop()
        if depth >= MAX_DEPTH:
            keys = _path_to(doc, value)
            raise InputError(
                f"{path}: {_key(keys[:8])}... is nested more than {MAX_DEPTH} levels deep; the {what} is not what "
                "bvlos reads (GeoJSON and area files need a few levels)"
            )
        for item in value.values() if isinstance(value, dict) else value:
            kind = type(item)
            if kind is dict or kind is list:
                stack.append((item, depth + 1))
            elif (kind is int or kind is _BigInt) and abs(item) > MAX_INT:
                digits = getattr(item, "digits", None) or len(str(abs(item)))
                raise InputError(
                    f"{path}: {_key(_path_to(doc, item))} is an integer of {digits} digits, beyond the 64-bit integers "
                    f"bvlos reads; fix the {what}"
                )


def _too_deep(path: Path, what: str) -> InputError:
    return InputError(
        f"{path}: nested more than {MAX_DEPTH} levels deep (arrays or objects within each other); the {what} is not "
        "what bvlos reads"
    )


def load_json(path: Path, what: str = "JSON file", *, limit: int | None = None) -> Any:
    """A JSON document read whole, within the limits (size, depth, integers); UTF-8, a BOM allowed.

    Raises
    ------
    InputError
        one line naming the file: too large, too deep, an integer beyond int64, not UTF-8 or not JSON.
    """
    data = _read_capped(path, MAX_JSON_BYTES if limit is None else limit, what)
    try:
        text = data.decode("utf-8-sig")
    except UnicodeDecodeError as exc:
        raise InputError(f"{path}: not UTF-8 text ({exc.reason}); save the {what} as UTF-8") from None
    try:
        return loads_json(text, path, what)
    except json.JSONDecodeError as exc:
        raise InputError(
            f"{path}: not valid JSON ({exc.msg} at line {exc.lineno} column {exc.colno}); fix or re-export the file"
        ) from None


def loads_json(text: str, path: Path, what: str) -> Any:
    """The JSON document ``text`` (of the file ``path``) within the limits of depth and integers.

    Raises
    ------
    InputError
        too deep, an integer beyond int64 (one line naming the file and the key).
    json.JSONDecodeError
        not JSON (for the caller to word).
    """
    try:
        doc = json.loads(text, parse_int=_parse_int)
    except RecursionError:
        raise _too_deep(path, what) from None
    check_tree(doc, path, what)
    return doc


def read_whole(path: Path, what: str, limit: int | None = None) -> bytes:
    """The bytes of a file read whole, at most ``limit`` ([`MAX_JSON_BYTES`][bvlos.limits.MAX_JSON_BYTES] by
    default); over it, an [`InputError`][bvlos.errors.InputError] naming the file, its size and the limit."""
    return _read_capped(path, MAX_JSON_BYTES if limit is None else limit, what)


def _big_int_line(text: str) -> str:
    """Where a TOML integer too long for Python's int-str limit stands (line and key), for the message."""
    for number, line in enumerate(text.splitlines(), 1):
        if re.search(r"[0-9_]{4000,}", line):
            key = line.split("=", 1)[0].strip() if "=" in line else ""
            return f"line {number}" + (f" (key {key})" if key else "")
    return "a value"


def load_toml(path: Path, what: str = "area file", *, limit: int | None = None) -> dict[str, Any]:
    """A TOML document within the limits (size, depth, integers).

    Raises
    ------
    InputError
        one line naming the file: too large, too deep, an integer beyond int64, not UTF-8 or not TOML.
    """
    data = _read_capped(path, MAX_AREA_FILE_BYTES if limit is None else limit, what)
    try:
        text = data.decode("utf-8")
    except UnicodeDecodeError as exc:
        raise InputError(f"{path}: cannot read the {what} ({exc})") from None
    try:
        doc = tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        raise InputError(f"{path}: not valid TOML ({exc})") from None
    except RecursionError:
        raise _too_deep(path, what) from None
    except ValueError:  # Python's limit on the digits of an integer (4,300)
        raise InputError(
            f"{path}: {_big_int_line(text)} holds an integer of thousands of digits, beyond the 64-bit integers "
            f"bvlos reads; fix the {what}"
        ) from None
    check_tree(doc, path, what)
    return doc


# ------------------------------------------------------------------------------ compressed sources
_checked: dict[tuple[str, int, int], int] = {}


@contextmanager
def _zip_member(path: Path, member: str) -> Iterator[IO[bytes]]:
    with zipfile.ZipFile(path) as archive, archive.open(member) as stream:
        yield stream


def _opener(path: Path, member: str | None) -> Callable[[], Any] | None:
    name = path.name.lower()
    if member is not None:
        return lambda: _zip_member(path, member)
    if name.endswith(".gz"):
        return lambda: gzip.open(path, "rb")
    if name.endswith(".bz2"):
        return lambda: bz2.open(path, "rb")
    return None


def decompressed_limit(compressed_bytes: int) -> int:
    """The most a source of ``compressed_bytes`` may decompress to: [`MAX_RATIO`][bvlos.limits.MAX_RATIO] times
    it, at least [`MIN_DECOMPRESSED_LIMIT`][bvlos.limits.MIN_DECOMPRESSED_LIMIT]."""
    return max(MAX_RATIO * compressed_bytes, MIN_DECOMPRESSED_LIMIT)


def check_decompressed(path: Path, what: str, *, member: str | None = None) -> int | None:
    """Decompress ``path`` (``.gz``, ``.bz2``, or the zip ``member``) as a stream, counting the bytes, and refuse it
    past [`decompressed_limit`][bvlos.limits.decompressed_limit]; the headers' sizes are not trusted. Files that are
    not compressed pass (None). A file checked once (same size and time) is not decompressed again.

    Returns
    -------
    int or None
        the decompressed size, bytes (None: not compressed, or broken).

    Raises
    ------
    InputError
        a decompression bomb (a file that does not decompress passes: its reader names it).
    """
    opener = _opener(path, member)
    if opener is None:
        return None
    try:
        stat = path.stat()
    except OSError:
        return None  # the reader names a missing file
    key = (f"{path.resolve()}!{member or ''}", stat.st_size, stat.st_mtime_ns)
    if key in _checked:
        return _checked[key]
    limit = decompressed_limit(stat.st_size)
    total = 0
    try:
        with opener() as stream:
            while chunk := stream.read(_CHUNK):
                total += len(chunk)
                if total > limit:
                    raise InputError(
                        f"{path}: the {what} decompresses to more than {_size(limit)} ({MAX_RATIO} times its "
                        f"{_size(stat.st_size)}, at least {_size(MIN_DECOMPRESSED_LIMIT)}): refused as a "
                        "decompression bomb; decompress it yourself if it is genuine"
                    )
    except InputError:
        raise
    except (OSError, EOFError, zipfile.BadZipFile, KeyError, ValueError, zlib.error):
        return None  # a broken file: its reader says so, in its own words
    _checked[key] = total
    return total


# ------------------------------------------------------------------------------ memory for rasters read
@contextmanager
def read_memory_limit(limit_bytes: int | None) -> Iterator[None]:
    """Within this block, [`check_read_bytes`][bvlos.limits.check_read_bytes] holds rasters to ``limit_bytes``
    (``--max-memory``; None: the memory available)."""
    token = _limit.set(limit_bytes)
    try:
        yield
    finally:
        _limit.reset(token)


def available_memory(meminfo: Path = Path("/proc/meminfo")) -> int | None:
    """``MemAvailable`` of ``/proc/meminfo`` in bytes, or None where the file does not say."""
    try:
        for line in meminfo.read_text().splitlines():
            if line.startswith("MemAvailable:"):
                return int(line.split()[1]) * 1024
    except (OSError, ValueError, IndexError):
        return None
    return None


def check_read_bytes(path: Path, what: str, shape: tuple[int, int], bytes_per_pixel: int, pixel: str, fix: str) -> None:
    """Refuse to read a raster window of ``shape`` (rows, cols) at ``bytes_per_pixel`` (the file's type and the
    float64 copy) that would not fit the memory limit (``--max-memory`` of the plan, else the memory available).

    Raises
    ------
    InputError
        one line naming the file, its pixel size, the pixels and bytes the window needs, and ``fix``.
    """
    limit = _limit.get()
    source = "--max-memory"
    if limit is None:
        limit, source = available_memory(), "the memory available"
    rows, cols = shape
    need = rows * cols * bytes_per_pixel
    if limit is None or need <= limit:
        return
    raise InputError(
        f"{path}: reading the {what} over the box needs {rows:,} x {cols:,} = {rows * cols:,} pixels of {pixel} "
        f"({_size(need)}), more than {source} ({_size(limit)}); {fix}, or raise --max-memory"
    )
