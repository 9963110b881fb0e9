"""``intents/<mission>.json``: a mission's operational intent as an ASTM F3548-21 ``OperationalIntentDetails``.

The object is built with InterUSS's types (``uas_standards.astm.f3548.v21.api``) and read back through them
(``ImplicitDict.parse``): ``volumes``, a list of ``Volume4D`` (``volume``: a ``Volume3D`` with ``outline_polygon``,
its ``vertices`` ``{"lat", "lng"}`` degrees without the closing repeat, ``altitude_lower`` and ``altitude_upper``
``{"value", "reference": "W84", "units": "M"}``; ``time_start`` and ``time_end`` ``{"value": "...Z",
"format": "RFC3339"}``, absent for an intent without a departure), ``off_nominal_volumes`` empty, ``priority`` 0, and a
foreign member ``"bvlos": {"mission", "fileable", "reason"}`` ([`bvlos.plan.intent`][bvlos.plan.intent] says how the
volumes are made and when an intent is not fileable).
"""

from __future__ import annotations

import csv
import datetime as dt
import io
import json
import math
from collections.abc import Iterable, Sequence
from pathlib import Path
from typing import Any

import numpy as np
import shapely
from implicitdict import ImplicitDict, StringBasedDateTime
from uas_standards.astm.f3548.v21 import api

from bvlos.errors import InputError
from bvlos.export.outdir import unique_stems
from bvlos.io.flightfiles import read_limited
from bvlos.plan.intent import Intent, Volume4
from bvlos.plan.results import MissionResult
from bvlos.workflow.deconflict import Conflict
from bvlos.workflow.outcomes import spreadsheet_text

#: The folder of the intent files inside an output folder.
INTENTS_FOLDER = "intents"
#: Largest intent file read, bytes.
MAX_BYTES = 64 * 1024 * 1024


def _time(value: dt.datetime) -> api.Time:
    return api.Time(value=StringBasedDateTime(value.astimezone(dt.UTC)), format=api.TimeFormat.RFC3339)


def _altitude(value: float) -> api.Altitude:
    return api.Altitude(value=value, reference=api.AltitudeReference.W84, units=api.AltitudeUnits.M)


def volume4d(volume: Volume4) -> api.Volume4D:
    """One volume as an ASTM ``Volume4D``."""
    ring = np.asarray(volume.polygon.exterior.coords)[:-1]
    outline = api.Polygon(vertices=[api.LatLngPoint(lat=float(lat), lng=float(lon)) for lon, lat in ring])
    v3 = api.Volume3D(outline_polygon=outline, altitude_lower=_altitude(volume.lower_w84_m),
                      altitude_upper=_altitude(volume.upper_w84_m))  # fmt: skip
    out = api.Volume4D(volume=v3)
    if volume.start is not None and volume.end is not None:
        out.time_start, out.time_end = _time(volume.start), _time(volume.end)
    return out


def intent_document(intent: Intent, mission: str | None = None) -> dict[str, Any]:
    """The JSON object of an intent (module docstring); ``mission`` defaults to the intent's own."""
    details = api.OperationalIntentDetails(volumes=[volume4d(v) for v in intent.volumes], off_nominal_volumes=[],
                                           priority=0)  # fmt: skip
    doc: dict[str, Any] = json.loads(json.dumps(details))
    doc["bvlos"] = {"mission": mission or intent.mission, "fileable": intent.fileable, "reason": intent.reason}
    return doc


def intent_file_name(stem: str) -> str:
    """``<stem>.json``."""
    return f"{stem}.json"


def write_intents(folder: str | Path, results_and_intents: Iterable[tuple[MissionResult, Intent | None]]) -> list[Path]:
    """Write ``folder/intents/<stem>.json`` for every mission with an intent (None: none written; ``<stem>``: the
    mission's portable file stem, as its ``.plan``'s); returns the paths written (the folder is made only when there
    is one)."""
    pairs = list(results_and_intents)
    stems = unique_stems(r.mission.name for r, _ in pairs)  # the plans' portable stems: <stem>.plan, <stem>.json
    out: list[Path] = []
    for result, intent in pairs:
        if intent is None:
            continue
        name = result.mission.name
        path = Path(folder) / INTENTS_FOLDER / intent_file_name(stems[name])
        path.parent.mkdir(parents=True, exist_ok=True)
        path.write_text(json.dumps(intent_document(intent, name), indent=1) + "\n", encoding="utf-8")
        out.append(path)
    return out


def _when(t: api.Time | None, where: str) -> dt.datetime | None:
    if t is None:
        return None
    if t.get("format", "RFC3339") != "RFC3339":
        raise ValueError(f"{where}: time format {t.get('format')!r}; bvlos reads RFC3339")
    value = dt.datetime.fromisoformat(str(t.value))
    if value.utcoffset() is None:
        raise ValueError(f"{where}: time {t.value!r} has no offset (write it with Z)")
    return value.astimezone(dt.UTC)


def _height(a: api.Altitude | None, where: str) -> float:
    if a is None:
        raise ValueError(f"{where} is missing")
    if a.get("reference") != "W84" or a.get("units") != "M":
        raise ValueError(f"{where}: reference {a.get('reference')!r}, units {a.get('units')!r}; bvlos reads W84 and M")
    value = float(a.value)
    if not math.isfinite(value):
        raise ValueError(f"{where}: {value} is not a number")
    return value


def _volume(v: api.Volume4D, where: str) -> Volume4:
    v3 = v.volume
    if v3.get("outline_polygon") is None:
        raise ValueError(f"{where}: no outline_polygon (bvlos reads polygons, not circles)")
    ring = [(float(p.lng), float(p.lat)) for p in v3.outline_polygon.vertices]
    if len(ring) < 3 or not all(math.isfinite(a) and math.isfinite(b) and abs(a) <= 180 and abs(b) <= 90
                                for a, b in ring):  # fmt: skip
        raise ValueError(f"{where}: the outline_polygon needs ≥ 3 vertices, lat in [-90, 90], lng in [-180, 180]")
    start, end = _when(v.get("time_start"), f"{where} time_start"), _when(v.get("time_end"), f"{where} time_end")
    if (start is None) != (end is None) or (start is not None and end is not None and end < start):
        raise ValueError(f"{where}: time_start and time_end must both be there, the end not before the start")
    lower = _height(v3.get("altitude_lower"), f"{where} altitude_lower")
    upper = _height(v3.get("altitude_upper"), f"{where} altitude_upper")
    if upper < lower:
        raise ValueError(f"{where}: altitude_upper {upper} below altitude_lower {lower}")
    return Volume4(shapely.Polygon(ring), lower, upper, start, end)


def read_intent(path: str | Path) -> Intent:
    """Read an intent file (module docstring) through the ``uas_standards`` types.

    A file without the ``bvlos`` member (another tool's) is fileable when every volume has times; its mission is
    the file's stem.

    Raises
    ------
    InputError
        Unreadable, not JSON, not an ``OperationalIntentDetails``, a circle, altitudes not W84 metres, or times not
        RFC 3339 with an offset (one line naming the file).
    """
    p = Path(path)
    text = read_limited(p, MAX_BYTES)  # a regular file of bounded size (InputError)
    try:
        data = json.loads(text)
    except (ValueError, RecursionError) as exc:
        raise InputError(f"{p}: cannot read the intent file: {exc}") from None
    if not isinstance(data, dict) or not isinstance(data.get("volumes"), list):
        raise InputError(f"{p}: not an operational intent (a JSON object with a 'volumes' list)")
    meta = data.pop("bvlos", None)
    try:
        details = ImplicitDict.parse(data, api.OperationalIntentDetails)
        volumes = tuple(_volume(v, f"volumes[{i}]") for i, v in enumerate(details.volumes or []))
    except (ValueError, KeyError, TypeError, AttributeError) as exc:
        text = " ".join(str(exc).split())
        raise InputError(f"{p}: not a valid ASTM F3548 OperationalIntentDetails: {text}") from None
    if not isinstance(meta, dict):
        meta = {}
    mission = meta.get("mission") if isinstance(meta.get("mission"), str) else p.stem
    fileable = meta.get("fileable")
    if not isinstance(fileable, bool):
        fileable = all(v.start is not None for v in volumes)
    reason = meta.get("reason") if isinstance(meta.get("reason"), str) else None
    if not fileable and reason is None:
        reason = "volumes without times" if any(v.start is None for v in volumes) else "marked not fileable"
    return Intent(volumes, fileable, None if fileable else reason, mission)


def looks_like_intent(path: str | Path) -> bool:
    """Whether a file holds an intent rather than a flight: a ``.json`` file (of a bounded size, regular) holding a
    JSON object with ``volumes`` and neither ``fileType`` nor ``type``; False for any other file (the flight file
    reader then tells what is wrong with it)."""
    p = Path(path)
    if p.suffix.lower() != ".json":
        return False
    try:
        data = json.loads(read_limited(p, MAX_BYTES))
    except (InputError, ValueError, RecursionError):
        return False
    return isinstance(data, dict) and "volumes" in data and "fileType" not in data and "type" not in data


def conflicts_csv(conflicts: Sequence[Conflict]) -> str:
    """``conflicts.csv``: mission_a, mission_b, start, end, volumes_a, volumes_b (volume indices joined by spaces;
    text cells as [`spreadsheet_text`][bvlos.workflow.outcomes.spreadsheet_text] makes them safe)."""
    buf = io.StringIO()
    writer = csv.writer(buf, lineterminator="\n")
    writer.writerow(["mission_a", "mission_b", "start", "end", "volumes_a", "volumes_b"])
    for c in conflicts:
        writer.writerow([
            spreadsheet_text(c.mission_a), spreadsheet_text(c.mission_b),
            "" if c.start is None else c.start.isoformat(timespec="seconds"),
            "" if c.end is None else c.end.isoformat(timespec="seconds"),
            " ".join(map(str, c.volumes_a)), " ".join(map(str, c.volumes_b)),
        ])  # fmt: skip
    return buf.getvalue()
