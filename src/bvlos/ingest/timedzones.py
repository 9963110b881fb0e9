"""Timed no-fly zones: the zones whose schedule is not permanent, their cubes, and when each is active.

A zone that applies only at times (ED-269 ``applicability``, ED-318 ``limitedApplicability``, a plain file's
``start``/``end``: [`bvlos.schedules`][bvlos.schedules]) is kept out of the no-fly layer
([`rasterize_nofly`][bvlos.ingest.nofly.rasterize_nofly] leaves it out): its cubes stay free and keep their pairs.
[`rasterize_timed_zones`][bvlos.ingest.timedzones.rasterize_timed_zones] gives the cubes each blocks when it is
active (the same rule as the layer's, buffer and terrain included), and
[`active_seconds`][bvlos.ingest.timedzones.active_seconds] the intervals in which it is active, as seconds from a
departure: the mission's search consults them ([`bvlos.workflow.timing`][bvlos.workflow.timing]).

Local time and the sun are the zone's: its IANA time zone and its sun events
([`bvlos.suntime`][bvlos.suntime]) at its representative point (a point inside it, in WGS 84).
"""

from __future__ import annotations

import datetime as dt
from collections.abc import Mapping

import geopandas as gpd
import numpy as np
from numpy.typing import NDArray

from bvlos.config.rules import SCHEDULE
from bvlos.grid import Grid
from bvlos.ingest.nofly import blocking_zones, rasterize_nofly
from bvlos.ingest.terrain import Terrain
from bvlos.schedules import SUN_EVENTS, ZoneSchedule, schedule_of
from bvlos.suntime import schedule_time_utc, sun_events, time_zone

#: (indptr int64 (k+1,), cubes int64 (N,)): zone i of the timed zones blocks the flat cubes
#: ``cubes[indptr[i]:indptr[i+1]]`` (canonical ``(z-1)·m·n + y·n + x``) while it is active.
TimedCubes = tuple[NDArray[np.int64], NDArray[np.int64]]


def timed_mask(zones: gpd.GeoDataFrame | None) -> NDArray[np.bool_]:
    """bool (k,): the rows of a zone table whose schedule is not permanent (a table without ``schedule``: none)."""
    if zones is None or SCHEDULE not in zones:
        return np.zeros(0 if zones is None else len(zones), dtype=bool)
    return np.array([not schedule_of(v).permanent for v in zones[SCHEDULE]], dtype=bool)


def timed_zones(zones: gpd.GeoDataFrame | None) -> gpd.GeoDataFrame | None:
    """The timed rows of a zone table (reset index: row i is timed zone i), None when it has none."""
    mask = timed_mask(zones)
    if zones is None or not mask.any():
        return None
    return zones[mask].reset_index(drop=True)


def rasterize_timed_zones(
    zones: gpd.GeoDataFrame | None, grid: Grid, *, buffer_m: float = 0.0, terrain: Terrain | None = None
) -> TimedCubes | None:
    """The cubes each timed zone blocks while active, as [`rasterize_nofly`][bvlos.ingest.nofly.rasterize_nofly]
    would block them (``buffer_m``, ``terrain`` the same); zone i is row i of
    [`timed_zones`][bvlos.ingest.timedzones.timed_zones]. None when the table has no timed zone.

    Notes
    -----
    One rasterisation per timed zone (they are few: an event, a schedule), not one per distinct limit.
    """
    timed = timed_zones(zones)
    if timed is None:
        return None
    near = set(blocking_zones(timed, grid).index.tolist())  # the rows that block and can reach the box
    empty = np.zeros(0, np.int64)
    parts = [
        np.flatnonzero(rasterize_nofly(timed.iloc[[i]], grid, buffer_m=buffer_m, terrain=terrain, timed=True))
        if i in near
        else empty
        for i in range(len(timed))
    ]
    indptr = np.concatenate([[0], np.cumsum([len(p) for p in parts])]).astype(np.int64)
    cubes = np.concatenate(parts).astype(np.int64) if parts else np.zeros(0, np.int64)
    return indptr, cubes


def zone_positions(zones: gpd.GeoDataFrame) -> NDArray[np.float64]:
    """float64 (k, 2): lon, lat of a point inside each zone (its representative point, WGS 84)."""
    points = zones.geometry.to_crs("EPSG:4326").representative_point()
    return np.column_stack([points.x.to_numpy(), points.y.to_numpy()]) if len(points) else np.zeros((0, 2))


def local_to_utc(text: str, day: dt.date, lon: float, lat: float) -> dt.datetime:
    """The UTC instant of the local clock time ``text`` on ``day`` in the time zone of the position
    ([`bvlos.schedules.LocalToUtc`][bvlos.schedules.LocalToUtc])."""
    return schedule_time_utc(text, day, time_zone(lat, lon))


def sun_event_times(lon: float, lat: float, day: dt.date) -> Mapping[str, dt.datetime | None]:
    """The ED-318 sun events of the local date at the position
    ([`bvlos.schedules.SunEvents`][bvlos.schedules.SunEvents]): [`sun_events`][bvlos.suntime.sun_events], polar
    cases included (never None)."""
    events = sun_events(lat, lon, day)
    return {name: events.event(name) for name in SUN_EVENTS}


def active_intervals_utc(
    schedule: ZoneSchedule, start: dt.datetime, end: dt.datetime, lon: float, lat: float
) -> list[tuple[dt.datetime, dt.datetime]]:
    """The UTC intervals in which a zone at (lon, lat) applies within ``[start, end)`` (aware datetimes)."""
    return schedule.active_intervals(start, end, local_to_utc, sun_event_times, lon, lat)


def active_seconds(zones: gpd.GeoDataFrame, departure: dt.datetime, window_s: float) -> list[NDArray[np.float64]]:
    """Per zone, float64 (j, 2): the intervals ``[start, end)`` in which it applies within ``[0, window_s]``, seconds
    from ``departure`` (an aware datetime), sorted and merged; a permanent zone gives ``[[0, window_s]]``.

    The window should reach past the flight by the time buffer, so that a zone opening just after the last
    planned instant is seen.
    """
    end = departure + dt.timedelta(seconds=float(window_s))
    schedules = [schedule_of(v) for v in zones[SCHEDULE]] if SCHEDULE in zones else [ZoneSchedule()] * len(zones)
    where = zone_positions(zones)
    out = []
    for schedule, (lon, lat) in zip(schedules, where, strict=True):
        got = active_intervals_utc(schedule, departure, end, float(lon), float(lat))
        out.append(
            np.array(
                [[(a - departure).total_seconds(), (b - departure).total_seconds()] for a, b in got], dtype=float
            ).reshape(-1, 2)
        )
    return out
