"""Read the files a flight is uploaded from or drawn with: QGroundControl ``.plan``, MAVLink
``QGC WPL 110`` waypoint lists and bvlos's ``routes.geojson``.

Raw readers: they return what the files hold (WGS 84 degrees, the files' altitudes), checked for
form only; [`bvlos.workflow.verify`][bvlos.workflow.verify] turns them into flown lines. A file that cannot be
read as one of the three is an [`InputError`][bvlos.errors.InputError] naming the file and the place.
"""

from __future__ import annotations

import json
import math
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from bvlos.errors import InputError
from bvlos.limits import loads_json, read_whole

#: Formats `read_flight_file` tells apart (by content, not by suffix).
GEOJSON, QGC_PLAN, WPL = "geojson", "plan", "waypoints"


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
    """

    command: int
    frame: int
    params: NDArray[np.float64]
    index: int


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
    """

    name: str
    home: tuple[float, float, float]
    items: tuple[PlannedItem, ...]
    metadata: dict[str, Any] = field(default_factory=dict)
    path: Path | None = None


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
    return float(value)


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
    return PlannedItem(command=int(command), frame=int(frame), params=values, index=i + 1)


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
    items = mission.get("items")
    if not isinstance(items, list):
        raise InputError(f"{path}: mission.items must be a list")
    raw_meta = data.get("bvlos")
    meta: dict[str, Any] = raw_meta if isinstance(raw_meta, dict) else {}
    raw_name = meta.get("mission")
    name = raw_name if isinstance(raw_name, str) else path.stem
    return PlannedMission(
        name=name, home=(lat, lon, alt if math.isfinite(alt) else 0.0),
        items=tuple(_plan_item(raw, i, path) for i, raw in enumerate(items)), metadata=meta, path=path,
    )  # fmt: skip


def wpl_from_text(text: str, path: Path) -> PlannedMission:
    """A parsed ``QGC WPL 110`` list: row 0 is home, then one mission item per row (12 fields)."""
    lines = text.splitlines()
    if not lines or lines[0].strip() != "QGC WPL 110":
        raise InputError(f"{path}: not a QGC WPL 110 waypoint file (the first line must be 'QGC WPL 110')")
    rows = []
    for number, line in enumerate(lines[1:], start=2):
        if not line.strip() or line.startswith("#"):
            continue
        fields = line.split()
        if len(fields) != 12:
            raise InputError(f"{path} line {number}: {len(fields)} fields; a WPL 110 row has 12")
        try:
            index, _current, frame, command = (int(f) for f in fields[:4])
            params = np.array([float(f) for f in fields[4:11]], dtype=np.float64)
            int(fields[11])
        except ValueError as exc:
            raise InputError(f"{path} line {number}: {exc}") from None
        rows.append(PlannedItem(command=command, frame=frame, params=params, index=index))
    if not rows:
        raise InputError(f"{path}: no rows after the header; row 0 must be home")
    home, items = rows[0], rows[1:]
    if home.index != 0:
        raise InputError(f"{path}: the first row is number {home.index}; row 0 must be home")
    lat, lon, alt = home.params[4:7]
    if not (math.isfinite(lat) and math.isfinite(lon)):
        raise InputError(f"{path}: home (row 0) has no position")
    return PlannedMission(name=path.stem, home=(float(lat), float(lon), float(np.nan_to_num(alt))),
                          items=tuple(items), path=path)  # fmt: skip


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
        try:
            xyz = np.asarray(coords, dtype=np.float64)
        except (TypeError, ValueError):
            raise InputError(f"{where} (mission '{name}'): coordinates are not numbers") from None
        if xyz.ndim != 2 or xyz.shape[1] != 3 or len(xyz) < 2:
            raise InputError(
                f"{where} (mission '{name}'): a flown line needs ≥ 2 positions [lon, lat, altitude], "
                f"not shape {xyz.shape}"
            )
        if not np.isfinite(xyz).all():
            raise InputError(f"{where} (mission '{name}'): coordinates hold NaN or infinity")
        out.append(RouteFeature(name=name, coordinates=xyz, properties=props, index=i))
    return out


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
    try:
        text = read_whole(p, "flight file").decode("utf-8")
    except UnicodeDecodeError as exc:
        raise InputError(f"{p}: cannot read it ({exc.__class__.__name__}: {exc})") from None
    if text.lstrip().startswith("QGC WPL"):
        return WPL, wpl_from_text(text.lstrip(), p)
    try:
        data = loads_json(text, p, "flight file")
    except json.JSONDecodeError as exc:
        raise InputError(
            f"{p}: neither JSON (a .plan or routes.geojson) nor a QGC WPL 110 file: {exc.msg} at line {exc.lineno}"
        ) from None
    if isinstance(data, dict) and "fileType" in data:
        return QGC_PLAN, qgc_plan_from_json(data, p)
    if isinstance(data, dict) and data.get("type") in ("FeatureCollection", "Feature"):
        return GEOJSON, routes_from_geojson(data, p)
    raise InputError(f"{p}: JSON but neither a QGroundControl plan (fileType) nor GeoJSON routes (FeatureCollection)")
