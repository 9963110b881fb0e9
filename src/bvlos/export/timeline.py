"""What the outputs say of a mission's time: its departure and arrival, the planned time of each position, the timed
zones it crosses while they are inactive, and the window in which its plan is valid.

The *validity window* of a plan with a departure: a take-off within ``[departure - b, departure + b]`` (``b``:
``[flight] zone_time_buffer_s``) keeps every timed zone the route passes at least at zero margin, since the search
and the re-check kept each cube clear of active zones by ``b`` on both sides; the flight then ends by the arrival
plus ``b``. A zone crossed while inactive with a margin under the buffer (a warning) shrinks the window to that
margin on its side. Without a departure the plan has no window: every timed zone was taken as active, so it holds
at any time against the zones read (``"validity": null`` and a note saying so).
"""

from __future__ import annotations

import datetime as dt
from collections.abc import Sequence
from typing import Any

from bvlos.config.area import Area
from bvlos.plan.results import MissionResult
from bvlos.workflow.timing import mission_window_s

#: What a route without a departure says of its time.
NO_TIME_NOTE = (
    "no departure time (the mission's departure or --at): every timed zone was taken as active all the time, so the "
    "route holds at any time against the zones read"
)


def _iso(value: dt.datetime | None) -> str | None:
    return None if value is None else value.isoformat(timespec="seconds")


def _at(departure: dt.datetime, seconds: float | None) -> str | None:
    return None if seconds is None else _iso(departure + dt.timedelta(seconds=float(seconds)))


def validity_window(result: MissionResult, buffer_s: float) -> dict[str, Any] | None:
    """The validity window (module docstring) of a routed mission with a departure, else None:
    ``{"takeoff_from", "takeoff_until", "flight_until"}`` (RFC 3339, the departure's offset) and ``buffer_s``."""
    departure, arrival = result.departure, result.arrival
    if departure is None or arrival is None:
        return None
    early, late = buffer_s, buffer_s
    for p in result.zone_passes:
        if p.margin_s is not None:
            late = min(late, max(float(p.margin_s), 0.0))
        if p.previous_margin_s is not None:
            early = min(early, max(float(p.previous_margin_s), 0.0))
    return {
        "takeoff_from": _iso(departure - dt.timedelta(seconds=early)),
        "takeoff_until": _iso(departure + dt.timedelta(seconds=late)),
        "flight_until": _iso(arrival + dt.timedelta(seconds=late)),
        "buffer_s": buffer_s,
    }


def zone_pass_records(result: MissionResult) -> list[dict[str, Any]]:
    """The timed zones the flown line crosses while inactive: zone, leg, entry and exit (RFC 3339), the next
    activation after it leaves (None: none within the mission's window) and the margin to it, seconds."""
    departure = result.departure
    out = []
    for p in result.zone_passes:
        out.append({
            "zone": p.subject,
            "leg": int(p.leg),
            "enter": _at(departure, p.t_in_s) if departure else None,
            "exit": _at(departure, p.t_out_s) if departure else None,
            "enter_s": round(float(p.t_in_s), 1),
            "exit_s": round(float(p.t_out_s), 1),
            "next_activation": _at(departure, p.next_activation_s) if departure else None,
            "margin_s": None if p.margin_s is None else round(float(p.margin_s), 1),
            "previous_end": _at(departure, p.previous_end_s) if departure else None,
            "previous_margin_s": None if p.previous_margin_s is None else round(float(p.previous_margin_s), 1),
        })  # fmt: skip
    return out


def time_properties(result: MissionResult, buffer_s: float) -> dict[str, Any]:
    """The time properties of a route feature: ``departure``, ``arrival`` (RFC 3339 or None), ``wait_s``,
    ``time_s`` (seconds from the departure, one per position of the line; None without a line), ``time_note``,
    ``zone_passes``, ``validity`` and ``time_search_refused`` (moves the time-aware search refused)."""
    time_s = result.time_s
    departure = result.departure
    return {
        "departure": _iso(departure),
        "arrival": _iso(result.arrival),
        "wait_s": None if result.time is None else round(result.time.wait_s, 1),
        "time_s": None if time_s is None else [round(float(t), 1) for t in time_s],
        "time_note": NO_TIME_NOTE if departure is None else None,
        "zone_passes": zone_pass_records(result),
        "validity": validity_window(result, buffer_s),
        "time_search_refused": result.refused_moves,
    }


def mission_times(results: list[MissionResult], buffer_s: float) -> dict[str, dict[str, Any]]:
    """The manifest's ``missions``: per mission name its ``status``, ``departure``, ``arrival``, ``wait_s``,
    ``validity`` (null without a departure or a route) and ``time_note``."""
    out = {}
    for r in results:
        props = time_properties(r, buffer_s)
        out[r.mission.name] = {"status": r.status} | {
            k: props[k] for k in ("departure", "arrival", "wait_s", "validity", "time_note")
        }
    return out


def mission_windows(results: Sequence[MissionResult], area: Area) -> dict[str, tuple[dt.datetime, dt.datetime]]:
    """Mission name -> (departure, departure + its window) for the missions with a departure (``zones.geojson``'s
    ``active``); the window as [`mission_window_s`][bvlos.workflow.timing.mission_window_s] gives it."""
    out = {}
    for r in results:
        if r.departure is not None:
            window = r.time.window_s if r.time is not None else mission_window_s(area)
            out[r.mission.name] = (r.departure, r.departure + dt.timedelta(seconds=window))
    return out
