"""Read the files a flight is uploaded from or drawn with: QGroundControl ``.plan``, MAVLink
``QGC WPL 110`` waypoint lists and bvlos's ``routes.geojson``.

Raw readers: they return what the files hold (WGS 84 degrees, the files' altitudes), checked for
form only; [`bvlos.workflow.verify`][bvlos.workflow.verify] turns them into flown lines. A file that cannot be
read as one of the three is an [`InputError`][bvlos.errors.InputError] naming the file and the place.

Limits
    Only a regular file is read (a folder, a named pipe or a device such as ``/dev/zero`` is refused before
    reading), of at most [`MAX_FILE_BYTES`][bvlos.io.flightfiles.MAX_FILE_BYTES] (64 MiB; at most that + 1 bytes are
    read), with at most [`MAX_ITEMS`][bvlos.io.flightfiles.MAX_ITEMS] mission items, rows, features or positions of
    one feature, and JSON nested at most [`MAX_JSON_DEPTH`][bvlos.io.flightfiles.MAX_JSON_DEPTH] deep. A number
    that is not finite (JSON ``1e999``, ``Infinity``, ``NaN``; ``inf`` in a ``.waypoints``) is refused, and so is a
    latitude outside ±90° or a longitude outside ±180°; ``null`` (NaN in a ``.waypoints``) is a parameter not given.
"""

from __future__ import annotations

import json
import math
import os
import re
import stat
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from bvlos.errors import InputError

#: Formats `read_flight_file` tells apart (by content, not by suffix).
GEOJSON, QGC_PLAN, WPL = "geojson", "plan", "waypoints"
#: The largest file read, bytes.
MAX_FILE_BYTES = 64 * 1024 * 1024
#: The most mission items (or ``.waypoints`` rows, GeoJSON features, positions of one feature) read.
MAX_ITEMS = 100_000
#: The deepest JSON nesting read (a routes.geojson needs 4; a .plan's geofence 5).
MAX_JSON_DEPTH = 32


@dataclass(frozen=True)
class PlannedItem:
    """One mission item as a file holds it.

    Attributes
    ----------
    command, frame
        ``MAV_CMD`` and ``MAV_FRAME`` numbers.
    params
        float64 (7,): param1..param7 (param5/6 latitude/longitude in degrees, param7 the
        altitude in the item's frame); NaN for a JSON ``null`` or a ``nan`` field.
    index
        Position in the file's item list (a ``.waypoints`` row number, home = 0).
    jump_id
        The number a ``DO_JUMP`` names the item by: a ``.plan``'s ``doJumpId`` (its index without one), a
        ``.waypoints`` row number; None: ``index``.
    """

    command: int
    frame: int
    params: NDArray[np.float64]
    index: int
    jump_id: int | None = None

    def __post_init__(self) -> None:
        if self.jump_id is None:
            object.__setattr__(self, "jump_id", self.index)


@dataclass(frozen=True)
class PlannedMission:
    """A ``.plan`` or ``.waypoints`` file.

    Attributes
    ----------
    name
        The mission (the ``.plan``'s ``bvlos.mission`` metadata, else the file's stem).
    home
        ``(lat, lon, altitude)``: ``plannedHomePosition`` or the ``.waypoints`` row 0.
    items
        The mission items after home, in order.
    metadata
        The ``.plan``'s top-level ``bvlos`` object (empty for other files).
    path
        The file read.
    vehicle_type
        The ``.plan``'s ``mission.vehicleType`` (``MAV_TYPE``; 1 fixed wing, 2 quadrotor), None when not given.
    """

    name: str
    home: tuple[float, float, float]
    items: tuple[PlannedItem, ...]
    metadata: dict[str, Any] = field(default_factory=dict)
    path: Path | None = None
    vehicle_type: int | None = None


@dataclass(frozen=True)
class RouteFeature:
    """One feature with a LineString of a ``routes.geojson``.

    Attributes
    ----------
    name
        Its ``mission`` property (else ``#<feature index>``).
    coordinates
        float64 (k, 3): ``lon, lat, altitude`` (degrees; metres above ground, as bvlos writes).
    properties
        The feature's properties as read.
    index
        Position of the feature in the collection.
    """

    name: str
    coordinates: NDArray[np.float64]
    properties: dict[str, Any]
    index: int


def _number(value: Any, where: str) -> float:
    if value is None:
        return math.nan
    if isinstance(value, bool) or not isinstance(value, int | float):
        raise InputError(f"{where}: {value!r} is not a number")
    try:
        out = float(value)
    except OverflowError:
        out = math.inf
    if math.isinf(out):
        raise InputError(f"{where}: {value!r} is not a finite number")
    return out


def _position_in_range(lat: float, lon: float, where: str) -> None:
    """A latitude outside ±90° or a longitude outside ±180° (NaN: none given) is an InputError."""
    if abs(lat) > 90 or abs(lon) > 180:
        raise InputError(f"{where}: latitude {lat:g}, longitude {lon:g} is not a position (±90°, ±180°)")


def _plan_item(raw: Any, i: int, path: Path) -> PlannedItem:
    where = f"{path}: mission item {i + 1}"
    if not isinstance(raw, dict):
        raise InputError(f"{where} is not a JSON object")
    if raw.get("type") != "SimpleItem":
        raise InputError(
            f"{where} is a {raw.get('type')!r} item; bvlos verify reads SimpleItem items only "
            "(in QGroundControl, convert survey and other complex items before saving)"
        )
    missing = [k for k in ("command", "frame", "params") if k not in raw]
    if missing:
        raise InputError(f"{where} has no {', '.join(missing)}")
    params = raw["params"]
    if not isinstance(params, list) or len(params) != 7:
        raise InputError(f"{where}: params must be a list of 7 values (null allowed), not {params!r}")
    values = np.array([_number(v, f"{where} param{k + 1}") for k, v in enumerate(params)], dtype=np.float64)
    command, frame = raw["command"], raw["frame"]
    if not all(isinstance(v, int) and not isinstance(v, bool) for v in (command, frame)):
        raise InputError(f"{where}: command and frame must be whole numbers, not {command!r}, {frame!r}")
    if frame != 2:  # MAV_FRAME_MISSION: params 5, 6 are no position
        _position_in_range(values[4], values[5], where)
    jump = raw.get("doJumpId")
    jump_id = jump if isinstance(jump, int) and not isinstance(jump, bool) else i + 1
    return PlannedItem(command=int(command), frame=int(frame), params=values, index=i + 1, jump_id=jump_id)


def qgc_plan_from_json(data: Any, path: Path) -> PlannedMission:
    """A parsed ``.plan`` (``fileType`` Plan, ``mission.items`` of SimpleItems, ``plannedHomePosition``)."""
    if not isinstance(data, dict) or data.get("fileType") != "Plan":
        raise InputError(f'{path}: not a QGroundControl plan (no "fileType": "Plan")')
    mission = data.get("mission")
    if not isinstance(mission, dict):
        raise InputError(f'{path}: the plan has no "mission" object')
    home = mission.get("plannedHomePosition")
    if not isinstance(home, list) or len(home) != 3:
        raise InputError(f"{path}: mission.plannedHomePosition must be [lat, lon, altitude], not {home!r}")
    lat, lon, alt = (_number(v, f"{path}: plannedHomePosition") for v in home)
    if not (math.isfinite(lat) and math.isfinite(lon)):
        raise InputError(f"{path}: mission.plannedHomePosition has no position ({home!r})")
    _position_in_range(lat, lon, f"{path}: mission.plannedHomePosition")
    items = mission.get("items")
    if not isinstance(items, list):
        raise InputError(f"{path}: mission.items must be a list")
    if len(items) > MAX_ITEMS:
        raise InputError(f"{path}: {len(items):,} mission items; bvlos reads at most {MAX_ITEMS:,}")
    vehicle = mission.get("vehicleType")
    raw_meta = data.get("bvlos")
    meta: dict[str, Any] = raw_meta if isinstance(raw_meta, dict) else {}
    raw_name = meta.get("mission")
    name = raw_name if isinstance(raw_name, str) else path.stem
    return PlannedMission(
        name=name, home=(lat, lon, alt), items=tuple(_plan_item(raw, i, path) for i, raw in enumerate(items)),
        metadata=meta, path=path, vehicle_type=vehicle if isinstance(vehicle, int) and not isinstance(vehicle, bool)
        else None,
    )  # fmt: skip


def wpl_from_text(text: str, path: Path) -> PlannedMission:
    """A parsed ``QGC WPL 110`` list: row 0 is home, then one mission item per row (12 fields)."""
    lines = text.splitlines()
    if not lines or lines[0].strip() != "QGC WPL 110":
        raise InputError(f"{path}: not a QGC WPL 110 waypoint file (the first line must be 'QGC WPL 110')")
    rows: list[PlannedItem] = []
    for number, line in enumerate(lines[1:], start=2):
        if not line.strip() or line.startswith("#"):
            continue
        if len(rows) > MAX_ITEMS:
            raise InputError(f"{path}: more than {MAX_ITEMS:,} rows; bvlos reads at most {MAX_ITEMS:,}")
        fields = line.split()
        if len(fields) != 12:
            raise InputError(f"{path} line {number}: {len(fields)} fields; a WPL 110 row has 12")
        try:
            index, _current, frame, command = (int(f) for f in fields[:4])
            params = np.array([float(f) for f in fields[4:11]], dtype=np.float64)
            int(fields[11])
        except ValueError as exc:
            raise InputError(f"{path} line {number}: {exc}") from None
        if np.isinf(params).any():
            raise InputError(f"{path} line {number}: param{int(np.flatnonzero(np.isinf(params))[0]) + 1} is not finite")
        if frame != 2:
            _position_in_range(float(params[4]), float(params[5]), f"{path} line {number}")
        rows.append(PlannedItem(command=command, frame=frame, params=params, index=index))
    if not rows:
        raise InputError(f"{path}: no rows after the header; row 0 must be home")
    home, items = rows[0], rows[1:]
    if home.index != 0:
        raise InputError(f"{path}: the first row is number {home.index}; row 0 must be home")
    lat, lon, alt = home.params[4:7]
    if not (math.isfinite(lat) and math.isfinite(lon)):
        raise InputError(f"{path}: home (row 0) has no position")
    return PlannedMission(name=path.stem, home=(float(lat), float(lon), float(alt)), items=tuple(items),
                          path=path)  # fmt: skip


def routes_from_geojson(data: Any, path: Path) -> list[RouteFeature]:
    """The features of a FeatureCollection (or one Feature) whose geometry is a 3D LineString; a feature
    without geometry (a mission with no route) is skipped."""
    if isinstance(data, dict) and data.get("type") == "Feature":
        data = {"type": "FeatureCollection", "features": [data]}
    if (
        not isinstance(data, dict)
        or data.get("type") != "FeatureCollection"
        or not isinstance(data.get("features"), list)
    ):
        raise InputError(f"{path}: not a GeoJSON FeatureCollection")
    if len(data["features"]) > MAX_ITEMS:
        raise InputError(f"{path}: {len(data['features']):,} features; bvlos reads at most {MAX_ITEMS:,}")
    out = []
    for i, feature in enumerate(data["features"]):
        where = f"{path}: feature {i}"
        if not isinstance(feature, dict):
            raise InputError(f"{where} is not a JSON object")
        raw_props = feature.get("properties")
        props: dict[str, Any] = raw_props if isinstance(raw_props, dict) else {}
        raw_name = props.get("mission")
        name = raw_name if isinstance(raw_name, str) else f"#{i}"
        geom = feature.get("geometry")
        if geom is None:
            continue
        if not isinstance(geom, dict) or geom.get("type") != "LineString":
            raise InputError(f"{where} (mission '{name}'): the geometry must be a LineString")
        coords = geom.get("coordinates")
        if isinstance(coords, list) and len(coords) > MAX_ITEMS:
            raise InputError(
                f"{where} (mission '{name}'): {len(coords):,} positions; bvlos reads at most {MAX_ITEMS:,}"
            )
        try:
            xyz = np.asarray(coords, dtype=np.float64)
        except (TypeError, ValueError, OverflowError):
            raise InputError(f"{where} (mission '{name}'): coordinates are not numbers") from None
        if xyz.ndim != 2 or xyz.shape[1] != 3 or len(xyz) < 2:
            raise InputError(
                f"{where} (mission '{name}'): a flown line needs ≥ 2 positions [lon, lat, altitude], "
                f"not shape {xyz.shape}"
            )
        if not np.isfinite(xyz).all():
            raise InputError(f"{where} (mission '{name}'): coordinates hold NaN or infinity")
        if (np.abs(xyz[:, 1]) > 90).any() or (np.abs(xyz[:, 0]) > 180).any():
            raise InputError(f"{where} (mission '{name}'): a position outside ±180° longitude, ±90° latitude")
        out.append(RouteFeature(name=name, coordinates=xyz, properties=props, index=i))
    return out


def read_limited(path: Path, limit: int | None = None) -> str:
    """The text of a regular file of at most ``limit`` bytes (at most ``limit + 1`` are read; None:
    [`MAX_FILE_BYTES`][bvlos.io.flightfiles.MAX_FILE_BYTES]).

    Raises
    ------
    InputError
        Missing, not a regular file (a folder, a named pipe, a device), larger than ``limit``, or not UTF-8.
    """
    try:
        mode = os.stat(path)
    except OSError as exc:
        raise InputError(f"{path}: cannot read it ({exc.__class__.__name__}: {exc.strerror})") from None
    if not stat.S_ISREG(mode.st_mode):
        kind = (
            "a folder"
            if stat.S_ISDIR(mode.st_mode)
            else "a named pipe"
            if stat.S_ISFIFO(mode.st_mode)
            else ("a device" if stat.S_ISCHR(mode.st_mode) or stat.S_ISBLK(mode.st_mode) else "not a regular file")
        )
        raise InputError(f"{path}: {kind}; bvlos verify reads regular files only")
    limit = MAX_FILE_BYTES if limit is None else limit
    too_big = f"{path}: larger than {limit:,} bytes; bvlos verify reads plans and routes up to that size"
    if mode.st_size > limit:
        raise InputError(too_big)
    try:
        with open(path, "rb") as f:
            raw = f.read(limit + 1)
    except OSError as exc:
        raise InputError(f"{path}: cannot read it ({exc.__class__.__name__}: {exc.strerror})") from None
    if len(raw) > limit:
        raise InputError(too_big)
    try:
        return raw.decode("utf-8")
    except UnicodeDecodeError as exc:
        raise InputError(f"{path}: not UTF-8 text (byte {exc.start})") from None


_JSON_STRING = re.compile(r'"[^"\\]*(?:\\.[^"\\]*)*"')


def json_depth(text: str) -> int:
    """The deepest nesting of arrays and objects in a JSON text (strings skipped)."""
    bare = _JSON_STRING.sub("", text).encode("utf-8", "replace")
    depth = deepest = 0
    step = 1 << 20
    for start in range(0, len(bare), step):
        b = np.frombuffer(bare, dtype=np.uint8, count=min(step, len(bare) - start), offset=start)
        b = b[(b == 91) | (b == 93) | (b == 123) | (b == 125)]  # [ ] { }
        if b.size:
            run = depth + np.cumsum(np.where((b == 91) | (b == 123), 1, -1), dtype=np.int64)
            deepest, depth = max(deepest, int(run.max())), int(run[-1])
    return deepest


class _NotFinite(ValueError):
    pass


def _finite_float(literal: str) -> float:
    value = float(literal)
    if not math.isfinite(value):
        raise _NotFinite(literal)
    return value


def _no_constant(literal: str) -> float:
    raise _NotFinite(literal)


def _json(text: str, path: Path) -> Any:
    """Parsed JSON with every number finite, nested at most [`MAX_JSON_DEPTH`][bvlos.io.flightfiles.MAX_JSON_DEPTH]."""
    depth = json_depth(text)
    if depth > MAX_JSON_DEPTH:
        raise InputError(f"{path}: JSON nested {depth:,} deep; bvlos reads at most {MAX_JSON_DEPTH} levels")
    try:
        return json.loads(text, parse_float=_finite_float, parse_constant=_no_constant)
    except _NotFinite as exc:
        raise InputError(f"{path}: the number {exc} is not finite; a plan or route holds finite numbers "
                         "(null for none)") from None  # fmt: skip
    except json.JSONDecodeError as exc:
        raise InputError(
            f"{path}: neither JSON (a .plan or routes.geojson) nor a QGC WPL 110 file: {exc.msg} at line {exc.lineno}"
        ) from None
    except (ValueError, RecursionError) as exc:
        raise InputError(f"{path}: JSON bvlos cannot read: {exc}") from None


def read_flight_file(path: str | Path) -> tuple[str, PlannedMission | list[RouteFeature]]:
    """Read a ``routes.geojson``, a ``.plan`` or a ``.waypoints`` file; returns (format, content).

    The format is told by the content: a first line ``QGC WPL 110`` is a waypoint list; JSON with
    ``"fileType": "Plan"`` a plan; a GeoJSON FeatureCollection (or Feature) routes.

    Raises
    ------
    InputError
        The file is missing, unreadable, or none of the three.
    """
    p = Path(path)
    text = read_limited(p)
    if text.lstrip().startswith("QGC WPL"):
        return WPL, wpl_from_text(text.lstrip(), p)
    data = _json(text, p)
    if isinstance(data, dict) and "fileType" in data:
        return QGC_PLAN, qgc_plan_from_json(data, p)
    if isinstance(data, dict) and data.get("type") in ("FeatureCollection", "Feature"):
        return GEOJSON, routes_from_geojson(data, p)
    raise InputError(f"{p}: JSON but neither a QGroundControl plan (fileType) nor GeoJSON routes (FeatureCollection)")
