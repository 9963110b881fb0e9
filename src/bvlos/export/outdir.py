"""The output folder: it always holds exactly one complete run, the old one or the new one.

A run is written into a fresh sibling folder and swapped in by two renames, under an exclusive lock, so an
interrupt, a kill, a second writer or a re-run with fewer missions never leaves a mix of runs behind.

Names beside ``out = <parent>/<name>`` (all in ``<parent>``):

``.<name>.lock``
    The lock file: an exclusive, non-blocking `fcntl.flock`; it holds the writer's pid. The kernel releases
    the lock when the writer dies, whatever kills it; the file is removed at the end of a run, and a file left by a
    killed run is harmless (the next run locks and removes it).
``.<name>.new-XXXXXXXX``
    The run being built (8 random hex digits). Removed on an error or an interrupt; left only by a killed process,
    and then removed by the next run, under the lock.
``.<name>.old``
    The previous run, during the swap only. A kill between the two renames leaves ``.old`` and no ``out``; the next
    run restores ``.old`` to ``out`` before anything else, under the lock. A kill after the swap leaves ``.old``
    beside the new ``out``; the next run removes it.
``<name>/.bvlos-output``
    The marker of a bvlos run: a sentence, then one JSON line with the run's ``kind`` (``route``, ``layers`` or
    ``pareto``), its ``mission`` (pareto) and the ``files`` it wrote (folders end in ``/``). A run replaces a folder
    only when it is missing, empty, or holds a run of the same kind (and mission), and nothing but that run's files
    (and GDAL's ``.aux.xml`` side-cars of them); anything else is refused before any work, so ``--out .``, ``--out
    ~`` or a file the user put into a run folder are never deleted. A marker without the JSON line (bvlos before
    0.x) is a route run whose files are those of its ``manifest.json``; a folder that holds only ``legacy_names`` is a
    route run too.

Symlinks: every symlink in the path of ``out``, ``out`` itself included, is followed (a symlinked ``out`` keeps
pointing at the folder that now holds the new run). Nothing inside ``out`` is followed: the new run is built in a
fresh folder, so an old symlink inside ``out`` cannot redirect a write, and removing the old run removes symlinks,
never their targets.

Signals: SIGINT and SIGTERM are deferred during the two renames (in the main thread), so only SIGKILL or a power cut
can fall between them. [`terminate_as_interrupt`][bvlos.export.outdir.terminate_as_interrupt] turns SIGTERM into
`KeyboardInterrupt` so the clean-up runs. [`fault_point`][bvlos.faults.fault_point] lets a test stop the process at the
named points of [`FAULT_POINTS`][bvlos.export.outdir.FAULT_POINTS].

This module imports only the standard library and [`bvlos.errors`][bvlos.errors], so a subprocess that uses it starts
fast.
"""

from __future__ import annotations

import contextlib
import errno
import fcntl
import hashlib
import json
import logging
import os
import re
import secrets
import shutil
import signal
import threading
from collections import defaultdict
from collections.abc import Iterable, Iterator
from dataclasses import dataclass
from pathlib import Path
from types import FrameType

from bvlos.errors import InputError
from bvlos.faults import fault_point

log = logging.getLogger(__name__)

#: The file that marks a folder as one bvlos run, written into every run.
MARKER = ".bvlos-output"
#: Environment variables of `fault_point`.
#: The fault points: ``writing`` is the caller's (call ``fault_point("writing")`` half-way through its writes);
#: the others are `staged_output`'s, in the order they are passed.
FAULT_POINTS = ("writing", "before_swap", "between_renames", "after_swap")

_NEW_DIGITS = 8  # random hex digits of the staging folder
_SIBLING_EXTRA = len(".") + len(".new-") + _NEW_DIGITS  # the longest sibling name is the name plus this
_HASH_DIGITS = 10  # hex digits of the hash that keeps a cut stem distinct (40 bits)
_HASH_LEVELS = (0, _HASH_DIGITS, 16, 32, 64)  # unique_stems: longer hashes while names still clash
_MIN_STEM_BYTES = 16
_UNSAFE = re.compile(r"[^A-Za-z0-9._-]")
#: Windows device names: a file named so, with any extension and in any case, is the device, not a file.
_DEVICES = re.compile(r"(CON|PRN|AUX|NUL|COM[0-9¹²³]|LPT[0-9¹²³])(\..*)?", re.IGNORECASE)
#: The run kinds, the command that writes each.
KINDS = ("route", "layers", "pareto")
_MARKER_TEXT = "This folder is one complete bvlos run (bvlos {command}); only a run of the same kind replaces it.\n"
_SIDECAR = ".aux.xml"  # GDAL's statistics beside a raster, written by QGIS when it opens one
_FIXES = {
    errno.EACCES: "check the folder's permissions or choose another --out",
    errno.EPERM: "check the folder's permissions or choose another --out",
    errno.EROFS: "the file system is read-only; choose another --out",
    errno.ENAMETOOLONG: "choose a shorter --out",
    errno.ENOTDIR: "a part of the path is a file, not a folder; choose another --out",
    errno.ENOSPC: "free some disk space or choose another --out",
    errno.EDQUOT: "free some disk space or choose another --out",
}


@dataclass(frozen=True)
class RunKind:
    """What wrote an output folder: ``kind`` one of [`KINDS`][bvlos.export.outdir.KINDS], ``mission`` the
    mission of a ``pareto`` run (None otherwise), ``suggestion`` the ``--out`` to name when the folder is refused
    (the command's default folder; not recorded)."""

    kind: str = "route"
    mission: str | None = None
    suggestion: str | None = None

    def __post_init__(self) -> None:
        if self.kind not in KINDS:
            raise ValueError(f"kind must be one of {', '.join(KINDS)}, not {self.kind!r}")
        if (self.kind == "pareto") != (self.mission is not None):
            raise ValueError("a pareto run, and only it, names its mission")

    @property
    def command(self) -> str:
        """The command line that writes such a run: ``route``, ``layers``, ``pareto --mission 'M'``."""
        return self.kind if self.mission is None else f"{self.kind} --mission {self.mission!r}"

    def same(self, other: RunKind) -> bool:
        return (self.kind, self.mission) == (other.kind, other.mission)


def default_out(area_name: str, kind: str = "route", mission: str | None = None) -> Path:
    """The default output folder of a command: ``build/<area>/`` (``route``), ``build/<area>-layers/`` (``layers``),
    ``build/<area>-pareto-<mission>/`` (``pareto``), names as [`safe_file_stem`][bvlos.export.outdir.safe_file_stem]
    makes them, so the commands of one area never replace each other's runs."""
    area = safe_file_stem(area_name)
    if kind == "route":
        return Path("build") / area
    if kind == "layers":
        return Path("build") / f"{area}-layers"
    if kind == "pareto" and mission is not None:
        return Path("build") / f"{area}-pareto-{safe_file_stem(mission)}"
    raise ValueError(f"no default folder for kind {kind!r} (mission {mission!r})")


class SignalInterrupt(KeyboardInterrupt):
    """A `KeyboardInterrupt` raised by a signal other than SIGINT; ``signum`` is the signal's number."""

    def __init__(self, signum: int) -> None:
        super().__init__(f"interrupted by {signal.Signals(signum).name}")
        self.signum = signum


@contextlib.contextmanager
def staged_output(
    out: str | os.PathLike[str], *, legacy_names: Iterable[str] = (), run: RunKind | None = None
) -> Iterator[Path]:
    """Build a run in a fresh folder beside ``out`` and swap it in whole when the block ends without error.

    Parameters
    ----------
    out
        The output folder. Created with its parents when missing; symlinks in its path (``out`` itself included)
        are followed, nothing inside it is.
    legacy_names
        Top-level names a run of an older bvlos (without the marker) may hold, e.g. ``{"layers", "plans",
        "routes.geojson", "towers.geojson"}``: such a folder is replaced too. Any other non-empty folder without
        [`MARKER`][bvlos.export.outdir.MARKER] is refused.
    run
        What this run is (default: a route run); recorded in the marker, and a folder holding a run of another kind,
        or files that its run did not write, is refused.

    Yields
    ------
    Path
        The empty staging folder ``<parent>/.<name>.new-XXXXXXXX`` (only [`MARKER`][bvlos.export.outdir.MARKER] in it):
        write every output into it. On success it becomes ``out`` and the previous run is removed; on an exception, a
        `KeyboardInterrupt` or a [`SignalInterrupt`][bvlos.export.outdir.SignalInterrupt] it is removed, ``out`` is
        untouched and the exception goes on.

    Raises
    ------
    InputError
        Before anything is written, in one line naming the path, the problem and the fix: ``out`` is an existing
        file, lies under a file, is the root, the current folder or a mount point, its name is too long, its
        parent cannot be created or written, another bvlos run holds the lock (with that run's pid), it is a
        folder that is not a bvlos run, holds a run of another kind, or files that its run did not write. After the
        block: an OSError of a write into the staging folder (disk full...) or of the swap.

    Notes
    -----
    Order: check the path, create the parent, take the lock, restore ``.old`` or remove it, remove leftover
    ``.new-*`` folders, create the staging folder, yield, then ``out -> .old``, ``new -> out``, remove ``.old``,
    remove the lock file. The files are not fsync'ed: the guarantee covers a killed process, not a power cut.
    """
    shown = os.fspath(out)
    run = run if run is not None else RunKind()
    target = _check_path(shown)
    parent, name = target.parent, target.name
    lock_path = parent / f".{name}.lock"
    fd = _acquire_lock(lock_path, shown)
    try:
        _recover(target, shown)
        _check_replaceable(target, shown, frozenset(legacy_names), run)
        new = _make_staging(parent, name, shown, run)
        try:
            yield new
            _write_marker(new, run)
            fault_point("before_swap")
            _swap(new, target, shown)
        except BaseException as exc:
            full = isinstance(exc, OSError) and _disk_full(exc)
            written = _folder_bytes(new) if full else 0
            shutil.rmtree(new, ignore_errors=True)
            if full:
                raise _disk_full_error(shown, parent, written) from exc
            if isinstance(exc, OSError) and _inside(exc.filename, new):
                raise _input_error(shown, exc, "write the run") from exc
            raise
    finally:
        _release_lock(fd, lock_path)


@contextlib.contextmanager
def terminate_as_interrupt() -> Iterator[None]:
    """Turn SIGTERM into a [`SignalInterrupt`][bvlos.export.outdir.SignalInterrupt] (a `KeyboardInterrupt`) in the main
    thread for the block.

    So ``kill PID`` runs the same clean-up as Ctrl-C. The previous handler is restored afterwards (the default one
    when the previous handler was not installed from Python). Outside the main thread this does nothing: Python
    handles signals in the main thread only.
    """
    if threading.current_thread() is not threading.main_thread():
        yield
        return
    previous = signal.signal(signal.SIGTERM, _raise_interrupt)
    try:
        yield
    finally:
        signal.signal(signal.SIGTERM, signal.SIG_DFL if previous is None else previous)


def safe_file_stem(name: str, max_bytes: int = 100) -> str:
    """A file-name-safe form of a mission name, at most ``max_bytes`` bytes, at any length of the name.

    Every character outside ``[A-Za-z0-9._-]`` becomes ``_`` (one each), leading and trailing dots are dropped, an
    empty result is ``mission``, and a Windows device name (``CON``, ``PRN``, ``AUX``, ``NUL``, ``COM0``-``COM9``,
    ``LPT0``-``LPT9``, in any case, with any extension: ``nul.txt``) gets a ``_`` after its first part (``CON_``,
    ``nul_.txt``), so the files open on Windows too. When that is longer than ``max_bytes`` it is cut and ``-`` and
    the first 10 hex digits of the SHA-256 of the full name (UTF-8) are appended, so two long names that share a
    prefix stay distinct. The result is ASCII (bytes = characters) and depends on the name only.

    Parameters
    ----------
    name
        The mission name, any string.
    max_bytes
        The longest stem, at least 16; 100 leaves room for any suffix (``.waypoints``) and the folder's name limit.
    """
    if not isinstance(name, str):
        raise TypeError(f"name must be a str, not {type(name).__name__}")
    if max_bytes < _MIN_STEM_BYTES:
        raise ValueError(f"max_bytes must be at least {_MIN_STEM_BYTES}, got {max_bytes}")
    stem = _plain_stem(name)
    return stem if len(stem) <= max_bytes else _hashed_stem(name, max_bytes, _HASH_DIGITS)


def unique_stems(names: Iterable[str], max_bytes: int = 100) -> dict[str, str]:
    """Map every mission name to a distinct [`safe_file_stem`][bvlos.export.outdir.safe_file_stem], whatever the order
    of the names.

    Names whose stems clash, ignoring case (``"a b"`` and ``"a_b"``; ``"Route"`` and ``"route"``, which are one
    file on macOS and Windows), get the cut stem and a hash of the name instead, with a longer hash while they
    still clash. A repeated name maps to its one stem.

    Raises
    ------
    InputError
        When names still clash with a 64-digit hash: only names made up to collide do that.
    """
    distinct = list(dict.fromkeys(names))
    level = dict.fromkeys(distinct, 0)
    while True:
        stems = {n: _stem_at(n, max_bytes, level[n]) for n in distinct}
        groups: defaultdict[str, list[str]] = defaultdict(list)
        for n, stem in stems.items():
            groups[stem.lower()].append(n)
        clashing = [group for group in groups.values() if len(group) > 1]
        if not clashing:
            return stems
        for group in clashing:
            for n in group:
                if level[n] == len(_HASH_LEVELS) - 1:
                    raise InputError(
                        f"mission names {group[0]!r} and {group[1]!r} give the same file name {stems[n]!r}; "
                        "rename one of them"
                    )
                level[n] += 1


# --- the path ---------------------------------------------------------------------------------------------------


def check_output_folder(
    out: str | os.PathLike[str], *, run: RunKind | None = None, legacy_names: Iterable[str] = ()
) -> None:
    """Refuse now an output folder that [`staged_output`][bvlos.export.outdir.staged_output] would refuse after the work
    (a file, under a file, the current folder, the root, a mount point, a name too long, a folder that holds no bvlos
    run, a run of another kind than ``run`` or files its run did not write): InputError naming it. Creates
    nothing."""
    shown = os.fspath(out)
    target = _check_path(shown, create=False)
    _check_replaceable(target, shown, frozenset(legacy_names), run if run is not None else RunKind())


def _check_path(shown: str, create: bool = True) -> Path:
    """``out`` resolved, checked and (``create``) with its parent created; InputError on every problem."""
    try:
        target = Path(os.path.realpath(shown))
        cwd = os.path.realpath(os.getcwd())
    except OSError as exc:
        raise _input_error(shown, exc, "resolve the path") from exc
    if target.parent == target:
        raise InputError(f"--out {shown}: is the root folder; choose a folder below it")
    if target == Path(cwd) or target in Path(cwd).parents:
        raise InputError(
            f"--out {shown}: is the current folder or holds it, and bvlos replaces its output folder whole; "
            "choose another --out or run from elsewhere"
        )
    existing = _nearest_existing(target, shown)
    if existing == target and not target.is_dir():
        raise InputError(f"--out {shown}: is an existing file, not a folder; remove it or choose another --out")
    if existing == target and os.path.ismount(target):
        raise InputError(
            f"--out {shown}: is a mount point, and bvlos replaces its output folder whole by renames; "
            "choose a folder inside it for --out"
        )
    if existing != target and not existing.is_dir():
        raise InputError(f"--out {shown}: is under a file ({existing} is a file, not a folder); choose another --out")
    name_max = _name_max(existing)
    size = len(os.fsencode(target.name))
    if size + _SIBLING_EXTRA > name_max:
        raise InputError(
            f"--out {shown}: the folder's name is {size} bytes, at most {name_max - _SIBLING_EXTRA} fit (the run is "
            f"built in .<name>.new-{'X' * _NEW_DIGITS} beside it); choose a shorter --out"
        )
    if create:
        try:
            target.parent.mkdir(parents=True, exist_ok=True)
        except OSError as exc:
            raise _input_error(shown, exc, f"create the folder {target.parent}") from exc
    return target


def _nearest_existing(target: Path, shown: str) -> Path:
    """``target`` or its nearest ancestor that exists (a file when ``target`` lies under a file)."""
    for path in (target, *target.parents):
        try:
            os.stat(path)
        except (FileNotFoundError, NotADirectoryError):
            continue
        except OSError as exc:
            raise _input_error(shown, exc, "inspect the path") from exc
        return path
    raise InputError(f"--out {shown}: no part of the path exists; choose another --out")  # pragma: no cover


def _name_max(folder: Path) -> int:
    """The longest file name the file system of ``folder`` (a folder, or a file there) takes, in bytes."""
    try:
        return int(os.pathconf(folder if folder.is_dir() else folder.parent, "PC_NAME_MAX"))
    except (OSError, ValueError):
        return 255


def _check_replaceable(target: Path, shown: str, legacy_names: frozenset[str], run: RunKind) -> None:
    """Refuse to replace a non-empty folder that is not a bvlos run of ``run``'s kind, or holds files it did not
    write."""
    try:
        names = set(os.listdir(target))
    except FileNotFoundError:
        return
    except OSError as exc:
        raise _input_error(shown, exc, f"read the folder {target}") from exc
    if not names:
        return
    if MARKER not in names and not names <= legacy_names:
        raise InputError(
            f"--out {shown}: the folder holds files that are not a bvlos run ({_listed(names)}) and bvlos replaces "
            f"its output folder whole; {_fix(shown, run)}"
        )
    held, files = _read_marker(target) if MARKER in names else (RunKind(), None)
    if not held.same(run):
        raise InputError(
            f"--out {shown}: holds a run of 'bvlos {held.command}', which 'bvlos {run.command}' does not replace; "
            f"{_fix(shown, run)}"
        )
    if files is not None:
        foreign = _foreign(target, files)
        if foreign:
            raise InputError(
                f"--out {shown}: holds files the bvlos run there did not write ({_listed(foreign)}) and bvlos replaces "
                "its output folder whole; move them out of it, or choose another --out"
            )


def _listed(names: Iterable[str]) -> str:
    ordered = sorted(names)
    return ", ".join(ordered[:3]) + (", ..." if len(ordered) > 3 else "")


def _fix(shown: str, run: RunKind) -> str:
    """The way out of a refused folder: the command's default folder when it is another one."""
    if run.suggestion is not None and os.path.realpath(run.suggestion) != os.path.realpath(shown):
        return f"use --out {run.suggestion} (the default of 'bvlos {run.kind}'), or another new or empty folder"
    return "choose a new or empty folder for --out, or remove this one"


def _read_marker(target: Path) -> tuple[RunKind, frozenset[str] | None]:
    """The run a marker records and the files it wrote; a marker of an older bvlos: a route run and the files of its
    ``manifest.json`` (None: unknown, when it has none)."""
    try:
        lines = (target / MARKER).read_text(encoding="utf-8", errors="replace").splitlines()
    except OSError:
        lines = []
    for line in lines:
        if line.startswith("{"):
            try:
                record = json.loads(line)
                files = record["files"]
                held = RunKind(str(record["kind"]), record.get("mission"))
            except (ValueError, KeyError, TypeError):
                break
            if isinstance(files, list) and all(isinstance(f, str) for f in files):
                return held, frozenset(files) | {MARKER}
            break
    return RunKind(), _legacy_files(target)


def _legacy_files(target: Path) -> frozenset[str] | None:
    """The files a run of an older bvlos wrote, from its ``manifest.json`` (with their folders); None without one."""
    try:
        outputs = json.loads((target / "manifest.json").read_text(encoding="utf-8"))["outputs"]
    except (OSError, ValueError, KeyError, TypeError):
        return None
    if not isinstance(outputs, dict):
        return None
    files = {MARKER, "manifest.json"}
    for rel in outputs:
        parts = str(rel).split("/")
        files.add(str(rel))
        files.update("/".join(parts[:i]) + "/" for i in range(1, len(parts)))
    return frozenset(files)


def _tree(folder: Path) -> list[str]:
    """Every entry under ``folder`` (relative POSIX paths, folders ending in ``/``); symlinks are not followed."""
    entries = []
    for root, dirs, files in os.walk(folder):
        rel = Path(root).relative_to(folder)
        for d in list(dirs):
            path = Path(root) / d
            if path.is_symlink():  # a symlink to a folder is an entry, not a folder to walk into
                dirs.remove(d)
                files.append(d)
            else:
                entries.append((rel / d).as_posix() + "/")
        entries.extend((rel / f).as_posix() for f in files)
    return sorted(entries)


def _foreign(target: Path, files: frozenset[str]) -> list[str]:
    """The entries of ``target`` that are not among ``files`` nor a GDAL side-car of one of them."""
    return [e for e in _tree(target) if e not in files and not (e.endswith(_SIDECAR) and e[: -len(_SIDECAR)] in files)]


def _inside(filename: object, folder: Path) -> bool:
    """Whether ``filename`` (an OSError's) lies in ``folder``."""
    if not isinstance(filename, str | bytes | os.PathLike):
        return False
    path = Path(os.path.abspath(os.fsdecode(filename)))
    return path == folder or folder in path.parents


def _disk_full(exc: OSError) -> bool:
    """Whether a write failed for want of space (the errno, or GDAL's message, which carries none)."""
    return exc.errno in (errno.ENOSPC, errno.EDQUOT) or "No space left on device" in str(exc)


def _folder_bytes(folder: Path) -> int:
    """Bytes of the files under ``folder`` (0 when it cannot be read)."""
    total = 0
    for root, _dirs, files in os.walk(folder):
        for f in files:
            with contextlib.suppress(OSError):
                total += os.lstat(os.path.join(root, f)).st_size
    return total


def _disk_full_error(shown: str, parent: Path, written: int) -> InputError:
    """The disk of ``parent`` filled while a run was written: one line with the space free and the space the run
    had taken when it failed (a lower bound of what it needs); the previous run is untouched."""
    try:
        free = shutil.disk_usage(parent).free
    except OSError:
        free = 0
    mib = 1 << 20
    return InputError(
        f"--out {shown}: the disk of {parent} is full ({free / mib:.1f} MiB free; the run needs more than the "
        f"{written / mib:.1f} MiB it had written when it failed); free some disk space or choose another --out "
        "(the previous run, if any, is untouched)"
    )


def _input_error(shown: str, exc: OSError, doing: str) -> InputError:
    """An OSError as one line: the path, what failed, why, and the fix."""
    why = exc.strerror or str(exc)
    where = ""
    if exc.filename is not None:  # the path that failed, unless the message names it already
        failed = os.fsdecode(exc.filename)
        if failed not in doing and os.path.abspath(failed) != os.path.abspath(shown):
            where = f" ({failed})"
    fix = _FIXES.get(exc.errno or 0, "choose another --out")
    return InputError(f"--out {shown}: cannot {doing}: {why}{where}; {fix}")


# --- the lock ---------------------------------------------------------------------------------------------------


def _acquire_lock(lock_path: Path, shown: str) -> int:
    """Open ``lock_path`` and take an exclusive, non-blocking flock on it; the file descriptor."""
    for _ in range(10):
        try:
            fd = os.open(lock_path, os.O_RDWR | os.O_CREAT | os.O_NOFOLLOW | os.O_CLOEXEC, 0o644)
        except OSError as exc:
            raise _input_error(shown, exc, "create the lock file beside it") from exc
        try:
            fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except BlockingIOError:
            pid = _read_pid(fd)
            os.close(fd)
            raise InputError(
                f"--out {shown}: another bvlos run is writing this folder (pid {pid}); "
                "wait for it or choose another --out"
            ) from None
        except OSError as exc:
            os.close(fd)
            raise _input_error(shown, exc, f"lock {lock_path}") from exc
        # a run that ends removes its lock file while it holds it: a file we locked after that is not at the path
        try:
            current = os.stat(lock_path, follow_symlinks=False)
        except FileNotFoundError:
            current = None
        if current is not None and os.path.samestat(os.fstat(fd), current):
            os.ftruncate(fd, 0)
            os.write(fd, f"{os.getpid()}\n".encode())
            return fd
        os.close(fd)
    raise InputError(f"--out {shown}: the lock file {lock_path} keeps changing; wait for the other runs and retry")


def _read_pid(fd: int) -> str:
    """The pid written in a lock file, or ``unknown``."""
    try:
        text = os.pread(fd, 32, 0).decode("ascii", "replace").strip()
    except OSError:
        return "unknown"
    return text if text.isdigit() else "unknown"


def _release_lock(fd: int, lock_path: Path) -> None:
    """Remove the lock file while holding it, then release it."""
    with contextlib.suppress(OSError):
        os.unlink(lock_path)
    os.close(fd)


# --- staging, recovery and the swap ---------------------------------------------------------------------------------


def _make_staging(parent: Path, name: str, shown: str, run: RunKind) -> Path:
    """A fresh, empty ``.<name>.new-XXXXXXXX`` in ``parent``, with the marker; mode 0o777 less the umask."""
    for _ in range(100):
        path = parent / f".{name}.new-{secrets.token_hex(_NEW_DIGITS // 2)}"
        try:
            os.mkdir(path, 0o777)
        except FileExistsError:
            continue
        except OSError as exc:
            raise _input_error(shown, exc, "create the staging folder beside it") from exc
        try:
            (path / MARKER).write_text(_MARKER_TEXT.format(command=run.command), encoding="utf-8")
        except BaseException:
            shutil.rmtree(path, ignore_errors=True)
            raise
        return path
    raise InputError(f"--out {shown}: cannot find a free staging folder name in {parent}; remove its .new-* folders")


def _write_marker(new: Path, run: RunKind) -> None:
    """The marker of the finished run in ``new``: the sentence and the JSON line of its kind, mission and files."""
    record = {"kind": run.kind, "mission": run.mission, "files": [e for e in _tree(new) if e != MARKER]}
    text = _MARKER_TEXT.format(command=run.command) + json.dumps(record, ensure_ascii=True) + "\n"
    (new / MARKER).write_text(text, encoding="utf-8")


def _recover(target: Path, shown: str) -> None:
    """Under the lock: restore ``.old`` when ``out`` is missing (else remove it), remove leftover ``.new-*``."""
    parent, name = target.parent, target.name
    old = parent / f".{name}.old"
    if os.path.lexists(old):
        if not os.path.lexists(target) and old.is_dir() and not old.is_symlink():
            try:
                os.rename(old, target)
            except OSError as exc:
                raise _input_error(shown, exc, f"restore the previous run from {old}") from exc
            log.warning("restored %s from %s: a run was killed while swapping folders", target, old.name)
        else:
            _remove_leftover(old, shown)
    leftover = re.compile(re.escape(f".{name}.new-") + f"[0-9a-f]{{{_NEW_DIGITS}}}")
    try:
        entries = [e.name for e in os.scandir(parent) if leftover.fullmatch(e.name)]
    except OSError as exc:
        raise _input_error(shown, exc, f"read the folder {parent}") from exc
    for entry in entries:
        _remove_leftover(parent / entry, shown)
    if entries:
        log.info("removed %d unfinished run(s) beside %s", len(entries), target)


def _remove_leftover(path: Path, shown: str) -> None:
    """Remove a leftover folder (or a file or symlink at its name); symlinks inside are removed, not followed."""
    try:
        if path.is_symlink() or not path.is_dir():
            path.unlink()
        else:
            shutil.rmtree(path)
    except FileNotFoundError:
        return
    except OSError as exc:
        why = exc.strerror or str(exc)
        raise InputError(
            f"--out {shown}: cannot remove {path}, left by an earlier run: {why}; remove it by hand"
        ) from exc


def _swap(new: Path, target: Path, shown: str) -> None:
    """``target -> .old``, ``new -> target``, remove ``.old``; SIGINT and SIGTERM wait for the two renames."""
    old = target.parent / f".{target.name}.old"
    had_old = os.path.lexists(target)
    with _deferred_signals():
        try:
            if had_old:
                os.rename(target, old)
                fault_point("between_renames")
                try:
                    os.rename(new, target)
                except OSError:
                    os.rename(old, target)
                    raise
            else:
                os.rename(new, target)
        except OSError as exc:
            raise _input_error(shown, exc, "move the new run in place") from exc
    fault_point("after_swap")
    if had_old:
        try:
            shutil.rmtree(old)
        except OSError as exc:  # the new run is in place; the next run removes .old again
            log.warning("could not remove the previous run %s: %s", old, exc)


@contextlib.contextmanager
def _deferred_signals() -> Iterator[None]:
    """Record SIGINT and SIGTERM during the block and deliver them, to the handlers of before, after it."""
    if threading.current_thread() is not threading.main_thread():
        yield
        return
    pending: list[int] = []

    def record(signum: int, frame: FrameType | None) -> None:
        pending.append(signum)

    saved = {}
    for sig in (signal.SIGINT, signal.SIGTERM):
        if signal.getsignal(sig) is not None:  # None: installed outside Python, cannot be put back
            saved[sig] = signal.signal(sig, record)
    try:
        yield
    finally:
        for sig, handler in saved.items():
            signal.signal(sig, handler)
        for signum in dict.fromkeys(pending):
            signal.raise_signal(signum)


def _raise_interrupt(signum: int, frame: FrameType | None) -> None:
    raise SignalInterrupt(signum)


# --- stems ------------------------------------------------------------------------------------------------------


def _plain_stem(name: str) -> str:
    """``[A-Za-z0-9._-]`` only, no leading or trailing dot, never a Windows device name (``CON`` -> ``CON_``)."""
    stem = _UNSAFE.sub("_", name).strip(".") or "mission"
    return _portable(stem)


def _portable(stem: str) -> str:
    """``stem`` with ``_`` after a Windows device name (``CON``, ``nul.txt``, ``COM1``): such a file is a device."""
    base, dot, rest = stem.partition(".")
    return f"{base}_{dot}{rest}" if _DEVICES.fullmatch(stem) else stem


def _hashed_stem(name: str, max_bytes: int, digits: int) -> str:
    digits = min(digits, max_bytes - 2)
    digest = hashlib.sha256(name.encode("utf-8", "surrogatepass")).hexdigest()[:digits]
    return f"{_plain_stem(name)[: max_bytes - digits - 1].rstrip('.')}-{digest}"


def _stem_at(name: str, max_bytes: int, level: int) -> str:
    if level == 0:
        return safe_file_stem(name, max_bytes)
    return _hashed_stem(name, max_bytes, _HASH_LEVELS[level])
