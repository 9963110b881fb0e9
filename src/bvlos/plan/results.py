"""The outcome of one mission (its route, the line flown and their checks), as the planning gives it to the
exports, the batch summary and the risk assessment."""

from __future__ import annotations

import datetime as dt
from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import NDArray

from bvlos.config.area import Mission
from bvlos.plan.flight import FlownLine
from bvlos.plan.route import Route
from bvlos.plan.verify import Violation


@dataclass(frozen=True)
class SearchReport:
    """How a mission's route was found: the method and the vertices its searches settled.

    Attributes
    ----------
    method
        ``astar`` (A* on the whole box: the optimum), ``dijkstra`` (the plain search: the optimum) or ``corridor``
        (A* within a corridor of tiles around a coarse route: the optimum within the corridor, not proven the box's).
    settled
        vertices settled by the mission's searches (every ground wait tried; in a corridor, the fine searches of
        every widening).
    corridor_m
        the corridor's half-width around the coarse route, metres (doubled when a corridor held no route); None unless
        ``corridor``.
    widened
        how many times the corridor was widened: where the route touched its edge, or everywhere when it held no
        route.
    window
        the corridor's window, ``(xmin, ymin, xmax, ymax)`` in the area's CRS; None unless ``corridor``.
    tiles
        the corridor's tiles, ``(row, column)`` of the area's tiling; empty unless ``corridor``.
    edge_cells
        the route's cells that still come within 2 cells of the corridor's edge after its last widening: 0 when the
        route keeps clear of it; more when ``max_widenings`` ran out, and a wider corridor may hold a cheaper route.
    reused
        True when the route is a stored search's, reused from the stage cache: the same graph (its stages' keys), the
        same mission and settings ([`bvlos.workflow.stage_runner.search_key`][bvlos.workflow.stage_runner.search_key]);
        ``settled`` then counts the vertices that search settled. In a corridor: every pass's search was reused.
    """

    method: str
    settled: int = 0
    corridor_m: float | None = None
    widened: int = 0
    window: tuple[float, float, float, float] | None = None
    tiles: tuple[tuple[int, int], ...] = ()
    edge_cells: int = 0
    reused: bool = False


@dataclass(frozen=True)
class MissionTime:
    """What a mission's time makes of the timed zones.

    Attributes
    ----------
    departure
        the planned take-off (aware; the wait included), None without a time.
    wait_s
        the hold on the ground before it, seconds.
    window_s
        W: the seconds after ``departure`` the zones are considered for.
    intervals
        per timed zone, float64 (j, 2): its active intervals in ``[0, W]``, seconds from ``departure`` (not widened).
    always, switching
        the zones active over the whole window, and those that switch within it (by the widened intervals).
    """

    departure: dt.datetime | None
    wait_s: float
    window_s: float
    intervals: tuple[NDArray[np.float64], ...]
    always: tuple[int, ...]
    switching: tuple[int, ...]


@dataclass(frozen=True)
class MissionResult:
    """The outcome of one mission: a route (and the line flown), or the reason there is none.

    ``status`` is ``ok``, ``no_route`` (no path of free, covered cubes), ``rejected`` (a route was
    found but its flown line fails verification against the vector inputs: ``violations``; or its ground
    risk class is above ``[risk] max_igrc``: ``rejection``) or, under deconfliction, ``conflict`` (``conflicts``).
    """

    mission: Mission
    start: tuple[int, int, int]
    goal: tuple[int, int, int]
    route: Route | None = None
    reason: str | None = None
    flown: FlownLine | None = None
    violations: tuple[Violation, ...] = ()
    #: ground risk in real units (`bvlos.workflow.risk.route_risk`), with ``[risk]`` only
    risk: dict[str, Any] | None = None
    #: why ``[risk] max_igrc`` rejects the route, or None
    rejection: str | None = None
    #: obstacles under the flown line (footprint within the horizontal clearance of its plan view) and how many of
    #: them have a guessed height (``height_source`` ``type_default`` or ``default``); None before it is flown
    guessed_heights: tuple[int, int] | None = None
    #: the line the exported plan flies when it is not ``flown``: ``flown`` with the climb from the ground at the
    #: start and the descent to the ground at the goal that the route does not have (the paper preset,
    #: [`with_ground_ends`][bvlos.plan.flight.with_ground_ends]); None when the plan flies ``flown``
    uploaded: FlownLine | None = None
    #: the violations of those added legs (and of the plan's longer flight): reported, but the route's ``status``
    #: stays as its own ``violations`` make it (the paper preset reproduces the model)
    plan_violations: tuple[Violation, ...] = ()
    #: under a model whose pairs carry a median SINR (``[link] model = "3gpp"``): the flown line's
    #: [`bvlos.plan.legs.SINR_FIGURES`][bvlos.plan.legs.SINR_FIGURES] (their values None without a line); None under
    #: the other models, whose outputs then have no SINR figures at all
    sinr: dict[str, float | None] | None = None
    #: the mission's time ([`bvlos.workflow.timing`][bvlos.workflow.timing]): its departure (None: no time, every
    #: timed zone taken as active), the wait, and what the timed zones were for it; None in an area without timed
    #: zones and without a departure
    time: MissionTime | None = None
    #: moves the time-aware search refused (> 0: the route may not be the optimum for its departure)
    refused_moves: int = 0
    #: float64 (k,): the planned time of each point of ``flown``, seconds from ``time.departure``; None without a line
    time_s: NDArray[np.float64] | None = None
    #: under deconfliction ([`bvlos.workflow.deconflict`][bvlos.workflow.deconflict]), why the mission conflicts with
    #: an accepted intent (its intent meets one, or they leave it no route); empty otherwise
    conflicts: tuple[str, ...] = ()
    #: the timed zones the flown line crosses while they are inactive ([`ZonePass`][bvlos.plan.timing.ZonePass] s)
    zone_passes: tuple[Any, ...] = ()
    #: how the route was searched and what it cost ([`SearchReport`][bvlos.plan.results.SearchReport]); None when the
    #: mission was not searched
    search: SearchReport | None = None

    @property
    def guessed_share(self) -> float | None:
        """The share of guessed heights among the obstacles under the flown line (0 when none is under it)."""
        if self.guessed_heights is None:
            return None
        under, guessed = self.guessed_heights
        return guessed / under if under else 0.0

    @property
    def plan_line(self) -> FlownLine | None:
        """The line the exported plan flies: ``uploaded`` when there is one, else ``flown``."""
        return self.uploaded if self.uploaded is not None else self.flown

    @property
    def departure(self) -> dt.datetime | None:
        """The planned take-off (after any wait), None without a time."""
        return None if self.time is None else self.time.departure

    @property
    def arrival(self) -> dt.datetime | None:
        """The planned end of the flown line, None without a time or a line."""
        if self.departure is None or self.time_s is None or not len(self.time_s):
            return None
        return self.departure + dt.timedelta(seconds=float(self.time_s[-1]))

    @property
    def status(self) -> str:
        if self.conflicts:
            return "conflict"
        if self.route is None:
            return "no_route"
        return "rejected" if self.violations or self.rejection else "ok"
