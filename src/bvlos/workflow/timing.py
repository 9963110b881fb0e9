"""A mission in time: its departure, the timed zones active while it flies, and the search they call for.

A timed zone ([`bvlos.ingest.timedzones`][bvlos.ingest.timedzones]) is in none of the layers; each mission decides
what it means for its own flight, over its *window* ``[0, W]`` seconds from its departure (``W``: the drone's
endurance, [`WINDOW_WITHOUT_ENDURANCE_S`][bvlos.workflow.timing.WINDOW_WITHOUT_ENDURANCE_S] without one, plus the
buffer). With the zone's active intervals widened by ``[flight] zone_time_buffer_s`` on both sides:

- active over the whole window: its cubes are blocked for the mission, as a permanent zone's
  ([`without_cubes`][bvlos.plan.search.without_cubes]); the usual (bidirectional) search runs, at no extra cost;
- inactive over the whole window: it is ignored;
- switching within the window: the time-aware forward search ([`bvlos.plan.timed`][bvlos.plan.timed]) runs, which
  refuses a cube at the times a zone covering it is active.

A mission without a departure (none in the area file, no ``--at``) flies at no known time: every timed zone is then
active over its whole window, which is what bvlos did before it read schedules.

``[flight] max_wait_min`` lets the drone hold on the ground at its start: the candidates are no wait and each
instant within ``max_wait_min`` at which a switching zone closes (plus the buffer); each is planned and the one of
least weighted cost is kept (on a tie the shortest wait).
"""

from __future__ import annotations

import datetime as dt
import logging
import math
from dataclasses import dataclass, replace

import geopandas as gpd
import numpy as np
from numpy.typing import NDArray

from bvlos.config.area import Area, Mission
from bvlos.ingest.layers import Layers
from bvlos.ingest.timedzones import active_seconds, timed_zones
from bvlos.plan.flight import Column
from bvlos.plan.results import MissionTime
from bvlos.plan.route import Route
from bvlos.plan.search import ImplicitGraph, solve_implicit, solve_implicit_to_set, without_cubes
from bvlos.plan.timed import solve_timed, time_mask
from bvlos.plan.verify import volume_labels

log = logging.getLogger(__name__)

#: The window of a mission whose drone has no endurance, seconds: timed zones are considered this long after the
#: departure.
WINDOW_WITHOUT_ENDURANCE_S = 7200.0


@dataclass(frozen=True)
class TimedZoneSet:
    """The timed zones of an area, with their cubes.

    Attributes
    ----------
    zones
        the timed rows of the zone table (row i is zone i), as read.
    indptr, cubes
        int64: zone i blocks the canonical flat cubes ``cubes[indptr[i]:indptr[i+1]]`` while active.
    """

    zones: gpd.GeoDataFrame
    indptr: NDArray[np.int64]
    cubes: NDArray[np.int64]

    def __len__(self) -> int:
        return len(self.zones)

    def cubes_of(self, i: int) -> NDArray[np.int64]:
        return self.cubes[self.indptr[i] : self.indptr[i + 1]]


def timed_zone_set(zones: gpd.GeoDataFrame | None, layers: Layers) -> TimedZoneSet | None:
    """The area's timed zones with the cubes of ``layers.timed``; None when there are none (or none reaches the
    box)."""
    timed = timed_zones(zones)
    if timed is None or layers.timed is None:
        return None
    indptr, cubes = (np.asarray(a, dtype=np.int64) for a in layers.timed)
    if len(indptr) != len(timed) + 1:
        raise ValueError(f"{len(indptr) - 1} timed cube sets for {len(timed)} timed zones")
    return TimedZoneSet(timed, indptr, cubes)


def zone_labels(zones: gpd.GeoDataFrame) -> list[str]:
    """The names of the zones in messages, as verification names them (``zone 'EFP50'``)."""
    return [str(v) for v in volume_labels(zones, "zone")]


def mission_window_s(area: Area) -> float:
    """W of the module docstring, seconds: the endurance (or the default) plus the time buffer."""
    endurance = area.drone.endurance_min
    base = WINDOW_WITHOUT_ENDURANCE_S if endurance is None or not math.isfinite(endurance) else 60.0 * endurance
    return base + area.flight.zone_time_buffer_s


def mission_departure(mission: Mission, at: dt.datetime | None) -> dt.datetime | None:
    """The departure a mission plans for: ``at`` (``--at``, for every mission) when given, else its own."""
    return at if at is not None else mission.departure


def mission_time(
    area: Area, zones: TimedZoneSet | None, departure: dt.datetime | None, wait_s: float = 0.0
) -> MissionTime:
    """Classify the timed zones for a mission departing at ``departure`` after ``wait_s`` seconds on the ground."""
    window = mission_window_s(area)
    n = 0 if zones is None else len(zones)
    placed = [i for i in range(n) if zones is not None and zones.indptr[i + 1] > zones.indptr[i]]
    if departure is None:
        whole = np.array([[0.0, window]])
        return MissionTime(None, 0.0, window, tuple(whole for _ in range(n)), tuple(placed), ())
    assert zones is not None or n == 0
    start = departure + dt.timedelta(seconds=wait_s)
    intervals = [] if zones is None else active_seconds(zones.zones, start, window)
    buffer = area.flight.zone_time_buffer_s
    always, switching = [], []
    for i in placed:
        iv = intervals[i]
        if not len(iv):
            continue
        lo, hi = iv[:, 0] - buffer, iv[:, 1] + buffer
        if bool(np.any((lo <= 0.0) & (hi >= window))):
            always.append(i)
        else:
            switching.append(i)
    return MissionTime(start, float(wait_s), window, tuple(intervals), tuple(always), tuple(switching))


def wait_candidates(area: Area, zones: TimedZoneSet | None, departure: dt.datetime | None) -> list[float]:
    """The ground waits worth planning, seconds: 0, then each instant within ``[flight] max_wait_min`` at which a
    zone placed in the box closes, plus the buffer (the module docstring)."""
    max_wait = 60.0 * area.flight.max_wait_min
    if departure is None or zones is None or max_wait <= 0:
        return [0.0]
    buffer = area.flight.zone_time_buffer_s
    ends = active_seconds(zones.zones, departure, max_wait + buffer)
    out = {0.0}
    for i, iv in enumerate(ends):
        if zones.indptr[i + 1] == zones.indptr[i]:
            continue
        for end in iv[:, 1]:
            if 0.0 < end + buffer <= max_wait:
                out.add(float(end + buffer))
    return sorted(out)


@dataclass(frozen=True)
class TimedSearch:
    """The route a mission's time allows.

    Attributes
    ----------
    route
        the route, None when there is none.
    goal
        the goal cube the route ends in (one of the mission's goal cubes), flat, or -1.
    time
        the [`MissionTime`][bvlos.plan.results.MissionTime] it was planned for (the wait chosen).
    refused
        moves the time-aware search refused (0: the route is optimal for that departure; more: it may not be, the
        module docstring of [`bvlos.plan.timed`][bvlos.plan.timed] says when).
    settled
        vertices the search settled.
    """

    route: Route | None
    goal: int
    time: MissionTime
    refused: int = 0
    settled: int = 0


def takeoff_seconds(area: Area, takeoff: Column | None, start: tuple[int, int, int]) -> float:
    """The climb from the take-off surface to the start cube's level, seconds (0 without a take-off column)."""
    if takeoff is None:
        return 0.0
    climb = max(start[2] * area.grid.cell_size - takeoff.surface_m, 0.0)
    return climb / area.drone.climb_speed_mps


def search_in_time(
    area: Area,
    graph: ImplicitGraph,
    start: int,
    goals: list[int],
    zones: TimedZoneSet | None,
    time: MissionTime,
    *,
    start_time_s: float = 0.0,
    ground: NDArray[np.float64] | None = None,
) -> TimedSearch:
    """The least-cost route from the flat cube ``start`` to any of ``goals`` for one
    [`MissionTime`][bvlos.plan.results.MissionTime]: the always-active zones blocked, the switching ones through the
    time-aware search."""
    if time.always and zones is not None:
        graph = without_cubes(graph, np.concatenate([zones.cubes_of(i) for i in time.always]))
    astar = uses_astar(area)
    stats: dict[str, int] = {}
    if not time.switching or zones is None:
        if len(goals) == 1:
            found = solve_implicit(graph, start, goals, unreachable="none", astar=astar, stats=stats)[0]
            return TimedSearch(found, goals[0] if found is not None else -1, time, settled=stats.get("settled", 0))
        got = solve_implicit_to_set(graph, start, goals, astar=astar, stats=stats)
        if got is None:
            return TimedSearch(None, -1, time, settled=stats.get("settled", 0))
        return TimedSearch(got[1], goals[got[0]], time, settled=stats.get("settled", 0))
    mask = time_mask(
        graph.shape3d,
        [zones.cubes_of(i) for i in time.switching],
        [time.intervals[i] for i in time.switching],
        area.flight.zone_time_buffer_s,
    )
    timed = solve_timed(
        graph, start, goals, mask, cruise_speed_mps=area.drone.cruise_speed_mps, cell_size=area.grid.cell_size,
        start_time_s=start_time_s, ground=ground, astar=astar,
    )  # fmt: skip
    if timed is None:
        return TimedSearch(None, -1, time)
    route = timed.route
    last = route.cells[-1]
    goal = int(area.grid.flat_index(int(last[0]), int(last[1]), int(last[2])))
    return TimedSearch(route, goal, time, refused=int(timed.refused), settled=int(timed.settled))


def uses_astar(area: Area) -> bool:
    """Whether the area's missions are searched with A* (``[search] method`` other than ``dijkstra``)."""
    return area.search.method != "dijkstra"


def best_in_time(searches: list[TimedSearch]) -> TimedSearch:
    """Of the searches of each wait, the route of least weighted cost, on a tie the shortest wait; the first when none
    has a route."""
    routed = [s for s in searches if s.route is not None]
    if not routed:
        return searches[0]
    return min(routed, key=lambda s: (s.route.weighted_cost if s.route else math.inf, s.time.wait_s))


def mission_free(layers: Layers, zones: TimedZoneSet | None, time: MissionTime | None, route: Route) -> Layers:
    """The layers a mission's line is flown (smoothed) in: ``free`` less the cubes of the timed zones active at some
    instant of its window, except the route's own cubes (the search placed it there at safe times; the flown line is
    re-checked at its own times). ``layers`` itself when no timed zone is active for it."""
    if zones is None or time is None or not (time.always or time.switching):
        return layers
    cubes = np.concatenate([zones.cubes_of(i) for i in (*time.always, *time.switching)])
    if not cubes.size:
        return layers
    cells = np.asarray(route.cells, dtype=np.int64)
    own = layers.grid.flat_index(cells[:, 0], cells[:, 1], cells[:, 2])
    free = layers.free.copy()
    free.reshape(-1)[np.setdiff1d(cubes, own)] = False
    return replace(layers, free=free)
