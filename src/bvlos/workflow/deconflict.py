"""Strategic deconfliction of one area's missions (ASTM F3548-21 §4): accepted operational intents as timed zones.

[`plan_deconflicted`][bvlos.workflow.deconflict.plan_deconflicted] plans the missions one after another in priority
order (``[[missions]] priority``, higher first; then the area file's order). Each accepted mission's operational
intent ([`bvlos.plan.intent`][bvlos.plan.intent]) becomes, for every later mission, one *timed zone* per volume
([`intent_zones`][bvlos.workflow.deconflict.intent_zones]): its polygon, its altitudes (W84, or above ground for an
intent that is not fileable) and its time span as a dated schedule. So the later missions go through exactly the
machinery of timed zones ([docs/time.md](../../time.md)): the time-aware search refuses a cube at the times a
volume covers it, the flown line is checked against the volumes at its own times, and ``[flight] max_wait_min``
holds the drone on the ground until a volume has passed (the re-timing). A mission that still cannot fly has the
status ``conflict``, naming the intents in its way.

The later mission's own intent must not meet the accepted ones either, and it is wider than its line: each
accepted volume is grown by the later mission's half-width (``lateral_m``: flight geography and contingency volume)
less the zone buffer every zone already gets (``[flight] zone_buffer_m``), and its altitudes and times by the
intent's margins. The accepted intents are then checked against the new one in 4D
([`intersections`][bvlos.plan.intent.intersections]); a pair that still meets is a conflict.

Without deconfliction, [`intent_conflicts`][bvlos.workflow.deconflict.intent_conflicts] reports every pair of
intents that intersects in 4D.
"""

from __future__ import annotations

import datetime as dt
import logging
from collections.abc import Callable, Sequence
from dataclasses import dataclass, replace

import geopandas as gpd
import numpy as np
import pandas as pd

from bvlos.config.rules import BLOCKS, KIND, LOWER, LOWER_REF, SCHEDULE, UPPER, UPPER_REF
from bvlos.grid import WGS84
from bvlos.ingest.layers import Layers
from bvlos.ingest.timedzones import rasterize_timed_zones
from bvlos.plan.intent import Intent, intersections
from bvlos.plan.results import MissionResult
from bvlos.schedules import ActivePeriod, ZoneSchedule
from bvlos.workflow.timing import TimedZoneSet

log = logging.getLogger(__name__)

#: The kind of the timed zones an accepted intent becomes (their label: ``INTENT 'mission a, volume 3'``).
INTENT_KIND = "INTENT"


@dataclass(frozen=True)
class Conflict:
    """Two intents that meet in 4D: the missions, the volumes and the time they share (None: intents without
    times, which meet at every time)."""

    mission_a: str
    mission_b: str
    start: dt.datetime | None
    end: dt.datetime | None
    volumes_a: tuple[int, ...]
    volumes_b: tuple[int, ...]

    def __str__(self) -> str:
        when = (
            "at any time (no departure)" if self.start is None or self.end is None
            else f"from {self.start.isoformat(timespec='seconds')} to {self.end.isoformat(timespec='seconds')}"
        )  # fmt: skip
        return (
            f"the intents of missions '{self.mission_a}' and '{self.mission_b}' meet {when} (volumes "
            f"{', '.join(map(str, self.volumes_a))} and {', '.join(map(str, self.volumes_b))})"
        )


def intent_zones(
    mission: str, intent: Intent, *, grow_m: float, vertical_m: float, time_buffer_s: float
) -> gpd.GeoDataFrame:
    """The timed zones of an accepted intent, one row per volume, in WGS 84, with the zone table's columns: the
    polygon grown by ``grow_m`` metres (in a local azimuthal projection), the altitudes by ``vertical_m`` (W84
    metres when the intent is fileable, else above ground) and the time span by ``time_buffer_s`` on both sides, as
    a dated schedule."""
    rows, geoms = [], []
    ref = "WGS84" if intent.fileable else "AGL"
    for k, v in enumerate(intent.volumes):
        poly = v.polygon
        if grow_m > 0:
            c = poly.centroid
            local = f"+proj=aeqd +lat_0={c.y} +lon_0={c.x} +units=m"
            poly = gpd.GeoSeries([poly], crs=WGS84).to_crs(local).buffer(grow_m, quad_segs=8).to_crs(WGS84).iloc[0]
        pad = dt.timedelta(seconds=time_buffer_s)
        if v.start is None or v.end is None:  # an intent without a departure holds at every time
            period = ActivePeriod()
        else:
            period = ActivePeriod((v.start - pad).astimezone(dt.UTC), (v.end + pad).astimezone(dt.UTC))
        rows.append({
            "name": f"mission {mission}, volume {k}", "source": f"intent of mission '{mission}'", KIND: INTENT_KIND,
            BLOCKS: True, LOWER: v.lower_w84_m - vertical_m, UPPER: v.upper_w84_m + vertical_m, LOWER_REF: ref,
            UPPER_REF: ref, "identifier": f"{mission}#{k}", "format": "ASTM F3548 intent",
            SCHEDULE: ZoneSchedule((period,)).to_json(),
        })  # fmt: skip
        geoms.append(poly)
    return gpd.GeoDataFrame(pd.DataFrame.from_records(rows), geometry=geoms, crs=WGS84)


def with_intents(
    zones: TimedZoneSet | None, intents: gpd.GeoDataFrame, layers: Layers, *, buffer_m: float
) -> TimedZoneSet | None:
    """The area's timed zones and the accepted intents' zones (``intents``, from
    [`intent_zones`][bvlos.workflow.deconflict.intent_zones]) as one set, the intents' cubes rasterised as every
    timed zone's (``buffer_m``: ``[flight] zone_buffer_m``)."""
    if not len(intents):
        return zones
    cubes = rasterize_timed_zones(intents, layers.grid, buffer_m=buffer_m, terrain=layers.terrain)
    assert cubes is not None
    indptr, flat = cubes
    if zones is None:
        return TimedZoneSet(intents.reset_index(drop=True), indptr, flat)
    table = pd.concat([zones.zones, intents.to_crs(zones.zones.crs)], ignore_index=True)
    merged_indptr = np.concatenate([zones.indptr, zones.indptr[-1] + indptr[1:]])
    return TimedZoneSet(gpd.GeoDataFrame(table, geometry="geometry", crs=zones.zones.crs), merged_indptr,
                        np.concatenate([zones.cubes, flat]))  # fmt: skip


def intent_conflicts(intents: Sequence[tuple[str, Intent]]) -> list[Conflict]:
    """Every pair of intents that meets in 4D, with the time they share (the union of their volumes' overlaps)."""
    out = []
    for i, (a_name, a) in enumerate(intents):
        for b_name, b in intents[i + 1 :]:
            met = intersections(a, b)
            if met:
                starts = [m[2] for m in met if m[2] is not None]
                ends = [m[3] for m in met if m[3] is not None]
                out.append(Conflict(
                    a_name, b_name, min(starts) if len(starts) == len(met) else None,
                    max(ends) if len(ends) == len(met) else None,
                    tuple(sorted({m[0] for m in met})), tuple(sorted({m[1] for m in met})),
                ))  # fmt: skip
    return out


def priority_order(priorities: Sequence[int]) -> list[int]:
    """The missions' indices in planning order: higher ``priority`` first, then the area file's order."""
    return sorted(range(len(priorities)), key=lambda i: (-priorities[i], i))


def plan_deconflicted(
    n_missions: int,
    priorities: Sequence[int],
    plan_one: Callable[[int, TimedZoneSet | None], MissionResult],
    intent_of: Callable[[MissionResult], Intent | None],
    zones: TimedZoneSet | None,
    layers: Layers,
    *,
    grow_m: float,
    vertical_m: float,
    time_buffer_s: float,
    buffer_m: float,
) -> tuple[list[MissionResult], list[Intent | None]]:
    """The missions planned one after another (module docstring): ``plan_one(i, zones)`` plans mission i against the
    timed zones given, ``intent_of(result)`` builds its intent (None without a route). Returns the results and the
    intents in the area file's order."""
    results: list[MissionResult | None] = [None] * n_missions
    intents: list[Intent | None] = [None] * n_missions
    accepted: list[tuple[str, Intent]] = []
    current = zones  # the area's timed zones and the accepted intents' so far, each rasterised once
    for i in priority_order(priorities):
        result = plan_one(i, current)
        intent = intent_of(result) if result.status == "ok" else None
        name = result.mission.name
        if intent is not None:
            mine = [c for other in accepted for c in intent_conflicts([other, (name, intent)])]
            if mine:
                result = _conflicted(result, [str(c) for c in mine])
                intent = None
        elif result.route is None and accepted and _in_the_way(result):
            result = _conflicted(result, [result.reason or "no route"])
        if intent is not None:
            accepted.append((name, intent))
            rows = intent_zones(name, intent, grow_m=grow_m, vertical_m=vertical_m, time_buffer_s=time_buffer_s)
            current = with_intents(current, rows, layers, buffer_m=buffer_m)
        results[i], intents[i] = result, intent
    return [r for r in results if r is not None], intents


def _in_the_way(result: MissionResult) -> bool:
    """Whether a mission without a route had accepted intents among the timed zones in its way."""
    return bool(result.reason and INTENT_KIND in result.reason)


def _conflicted(result: MissionResult, why: list[str]) -> MissionResult:
    log.warning("mission '%s': conflict: %s", result.mission.name, "; ".join(why))
    return replace(result, conflicts=tuple(why))
