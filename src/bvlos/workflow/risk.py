"""Ground risk in real units wired into the plan: the fatality-rate layer, the risk budget, and each
route's expected fatalities and SORA iGRC.

With ``[risk]`` absent nothing here runs and the paper preset holds exactly ([model §4][model-risk]). With ``[risk]``:

- [`build_risk_layers`][bvlos.workflow.risk.build_risk_layers]: ``rate`` (h, m, n), expected fatalities per flight hour
  over each cube ([`bvlos.model.sora.fatality_rate_by_level`][bvlos.model.sora.fatality_rate_by_level]: the impact
  kernel of the chosen descent convolved over the
  population, sheltering from the obstacle layer's building coverage around each cell); ``model = "paper"`` is
  the paper's R turned into a rate, ``rate = R · 3600·v/ℓ`` (one crossing of a cube takes ``ℓ/v`` seconds).
  The risk layer the graph uses, ``P_GS = 1 - R``, becomes the same model's risk of one crossing,
  ``R = rate · ℓ/(3600·v)`` (exactly the paper's R under ``model = "paper"``), so the objective and the budget
  weigh one quantity. Cubes whose rate exceeds ``max_fatality_rate_per_hour`` are not free.
  Under ``[risk] max_igrc`` the budget also blocks every free cube within the footprint's lateral reach of a ground
  cell whose iGRC breaks it ([`footprint_blocked`][bvlos.workflow.risk.footprint_blocked]), so that the operational
  volume and ground-risk buffer of a route stay off such ground, not only its line.
- [`route_risk`][bvlos.workflow.risk.route_risk]: a route's expected fatalities (Σ rate × time in each cube along the
  flown line: cruise at the cruise speed, take-off and landing at the climb and descent speeds; along the cell path when
  there is no flown line), its largest rate and population density overflown, and its iGRC (SORA 2.5 Table 2); and
  the largest density and the iGRC over its footprint, the operational volume plus the ground-risk buffer
  ([`bvlos.plan.opvolume`][bvlos.plan.opvolume]).
- [`assess_results`][bvlos.workflow.risk.assess_results]: those numbers on every mission result, ``max_igrc`` applied
  to the footprint's iGRC, and the reason of a mission the budget leaves without a route.
"""

from __future__ import annotations

import logging
import math
from dataclasses import replace
from typing import Any

import numpy as np
from numpy.typing import NDArray
from scipy import ndimage

from bvlos.config.area import Area
from bvlos.config.parameters import DroneProfile
from bvlos.errors import InputError
from bvlos.grid import Grid
from bvlos.ingest.layers import Layers
from bvlos.model.risk import ground_risk
from bvlos.model.sora import IGRC_DENSITY_LIMITS_PER_KM2, building_coverage, fatality_rate_by_level, igrc
from bvlos.plan.flight import LANDING, TAKEOFF, FlownLine
from bvlos.plan.opvolume import OperationalVolumes, descent_mode, footprint_cells, lateral_reach_m, volumes_of_points
from bvlos.plan.results import MissionResult
from bvlos.plan.route import Route

log = logging.getLogger(__name__)

#: The keys `route_risk` adds to a route's properties.
ROUTE_RISK_KEYS = (
    "expected_fatalities",
    "max_fatality_rate_per_hour",
    "max_population_density_per_km2",
    "igrc",
    "footprint_max_population_density_per_km2",
    "footprint_igrc",
    "footprint_reach_m",
)
#: Samples per cell length along a flown line (`line_samples`).
SAMPLES_PER_CELL = 4


def paper_rate(risk: NDArray[np.float64], cell_size: float, drone: DroneProfile) -> NDArray[np.float64]:
    """The paper's R per crossing as a rate: ``R · 3600·v/ℓ`` fatalities per flight hour, shape of ``risk``."""
    return np.asarray(risk, dtype=np.float64) * (3600.0 * drone.cruise_speed_mps / cell_size)


def fatality_rate_layer(
    area: Area, population: NDArray[np.floating], obstacles: NDArray[np.floating]
) -> NDArray[np.float64]:
    """Expected fatalities per flight hour over every cube under the area's ``[risk]``.

    Returns
    -------
    float64, shape (h, m, n): band ``z-1`` is level z (altitude z·ℓ).
    """
    settings, grid = area.risk, area.grid
    if settings is None:
        raise ValueError("fatality_rate_layer: the area has no [risk]")
    if settings.model == "paper":
        return paper_rate(ground_risk(population, grid.cell_size, grid.levels, area.drone), grid.cell_size, area.drone)
    coverage = building_coverage(obstacles, grid.cell_size, settings.sheltering_radius_m)
    return fatality_rate_by_level(
        population, grid.cell_size, grid.levels, area.aircraft, coverage=coverage,
        descent=settings.model,  # type: ignore[arg-type]
        model=settings.critical_area,  # type: ignore[arg-type]
        fatality=settings.fatality,  # type: ignore[arg-type]
        heading_deg=settings.heading_deg, heading_spread_deg=settings.heading_spread_deg, wind_mps=settings.wind_mps,
    )  # fmt: skip


def build_risk_layers(
    area: Area,
    population: NDArray[np.floating],
    obstacles: NDArray[np.floating],
    free: NDArray[np.bool_],
) -> tuple[NDArray[np.float64], NDArray[np.float64], NDArray[np.bool_], NDArray[np.bool_]]:
    """The rate layer, the risk per crossing, the free cubes within the budget and the cubes the budget blocks.

    Parameters
    ----------
    population
        float (m, n): residents per ground cell.
    obstacles
        float (m, n): obstacle top per ground cell, metres (its building coverage gives the sheltering).
    free
        bool (h, m, n): the cubes no obstacle or zone blocks.

    Returns
    -------
    (rate, risk, free, blocked)
        float64 (h, m, n) fatalities per flight hour; float64 (h, m, n) fatalities per crossing; bool (h, m, n)
        ``free`` less the blocked cubes; bool (h, m, n) cubes that were free and whose rate exceeds
        ``max_fatality_rate_per_hour``.
    """
    settings, grid = area.risk, area.grid
    assert settings is not None
    rate = fatality_rate_layer(area, population, obstacles)
    if settings.model == "paper":
        risk = ground_risk(population, grid.cell_size, grid.levels, area.drone)
    else:
        risk = rate * (grid.cell_size / (3600.0 * area.aircraft.cruise_speed_mps))
    budget = settings.max_fatality_rate_per_hour
    blocked = free & (rate > budget) if budget is not None else np.zeros_like(free)
    if settings.max_igrc is not None:
        by_footprint = footprint_blocked(area, population, free)
        log.info(
            "iGRC budget: %s free cubes within %.0f m (the footprint's reach) of ground above [risk] max_igrc = %d",
            f"{int(by_footprint.sum()):,}", footprint_reach(area, free), settings.max_igrc,
        )  # fmt: skip
        blocked |= by_footprint
    n_free = int(free.sum())
    log.info(
        "ground risk (%s, %s critical area, %s fatality, %s): up to %.3g fatalities per flight hour over a free cube",
        settings.model, settings.critical_area, settings.fatality, area.aircraft.name,
        float(rate[free].max()) if n_free else 0.0,
    )  # fmt: skip
    if budget is not None:
        log.info(
            "risk budget: %s of %s free cubes blocked (fatality rate above %g per flight hour)",
            f"{int(blocked.sum()):,}", f"{n_free:,}", budget,
        )  # fmt: skip
    return rate, risk, free & ~blocked, blocked


def density_per_km2(population: NDArray[np.floating], cell_size: float) -> NDArray[np.float64]:
    """People per km² of each ground cell holding ``population`` residents (any shape)."""
    return np.asarray(population, dtype=np.float64) / cell_size**2 * 1e6


def over_budget_ground(area: Area, population: NDArray[np.floating]) -> NDArray[np.bool_]:
    """bool (m, n): the ground cells whose iGRC (SORA 2.5 Table 2 for ``area.aircraft``) exceeds ``[risk]
    max_igrc`` (a density the table has no class for counts as above); all false without a ``max_igrc``."""
    settings, aircraft = area.risk, area.aircraft
    density = density_per_km2(population, area.grid.cell_size)
    if settings is None or settings.max_igrc is None:
        return np.zeros(density.shape, bool)
    top = IGRC_DENSITY_LIMITS_PER_KM2[-1]
    beyond = density >= top
    classes = igrc(aircraft.characteristic_dimension_m, aircraft.max_speed_mps, np.where(beyond, 0.0, density),
                   mass_kg=aircraft.mass_kg)  # fmt: skip
    over = classes > settings.max_igrc
    if beyond.any():
        try:
            last = int(igrc(aircraft.characteristic_dimension_m, aircraft.max_speed_mps, top, mass_kg=aircraft.mass_kg))
        except InputError:  # "not part of SORA"
            last = 11
        over |= beyond & (last > settings.max_igrc)
    return np.asarray(over, dtype=bool)


def footprint_reach(area: Area, free: NDArray[np.bool_]) -> float:
    """The lateral reach of the footprint (OV + GRB) of a flight at the highest level with a free cube, metres
    ([`bvlos.plan.opvolume.lateral_reach_m`][bvlos.plan.opvolume.lateral_reach_m]; 0 when no cube is free)."""
    levels = np.flatnonzero(np.asarray(free).any(axis=(1, 2)))
    if not levels.size:
        return 0.0
    top = float((levels[-1] + 1) * area.grid.cell_size)
    return float(lateral_reach_m(area.aircraft, area.utm, top, descent=descent_mode(area.risk)))


def reach_kernel(reach_m: float, cell_size: float) -> NDArray[np.bool_]:
    """bool (2R+1, 2R+1): the cell offsets (di, dj) whose square comes within ``reach_m`` of the centre cell's square,
    ``ℓ·sqrt(max(0, |di|-1)² + max(0, |dj|-1)²) <= reach_m`` (R = ``ceil(reach/ℓ) + 1``)."""
    r = int(math.ceil(reach_m / cell_size)) + 1
    d = np.abs(np.arange(-r, r + 1))
    gap = np.maximum(0, d - 1).astype(np.float64)
    return np.asarray(np.hypot(gap[:, None], gap[None, :]) * cell_size <= reach_m + 1e-9, dtype=bool)


def footprint_blocked(area: Area, population: NDArray[np.floating], free: NDArray[np.bool_]) -> NDArray[np.bool_]:
    """bool (h, m, n): the ``free`` cubes from which the footprint of a flight would touch a ground cell above
    ``[risk] max_igrc`` ([`over_budget_ground`][bvlos.workflow.risk.over_budget_ground]).

    The over-budget cells are dilated by a disk of the footprint's lateral reach
    ([`footprint_reach`][bvlos.workflow.risk.footprint_reach]: a flight at the highest free level, so the same for
    every level and every route) measured between cell squares ([`reach_kernel`][bvlos.workflow.risk.reach_kernel]):
    a line anywhere in a cube that is left free keeps its whole footprint off those cells.
    """
    bad = over_budget_ground(area, population)
    out = np.zeros(np.shape(free), bool)
    if not bad.any():
        return out
    from scipy.signal import fftconvolve  # here: importing scipy.signal takes 0.6 s of every run's start-up

    kernel = reach_kernel(footprint_reach(area, free), area.grid.cell_size)
    near = fftconvolve(bad.astype(np.float64), kernel.astype(np.float64), mode="same") > 0.5
    return np.asarray(free, dtype=bool) & near[None, :, :]


def cell_seconds(cells: NDArray[np.int64], cell_size: float, speed_mps: float) -> NDArray[np.float64]:
    """Time spent in each cube of a cell path flown at ``speed_mps`` through the cube centres, seconds.

    Each leg between two consecutive centres is split half to each of its cubes (the first and last cubes get
    half a leg); float64 (k,).
    """
    cells = np.asarray(cells, dtype=np.float64)
    legs = np.sqrt((np.diff(cells, axis=0) ** 2).sum(axis=1)) * cell_size
    half = np.concatenate([[0.0], legs]) / 2.0 + np.concatenate([legs, [0.0]]) / 2.0
    return half / speed_mps


def line_samples(
    line: FlownLine, grid: Grid, cruise_speed_mps: float, climb_speed_mps: float, descent_speed_mps: float
) -> tuple[NDArray[np.int64], NDArray[np.float64]]:
    """The cubes a flown line passes through and the time spent at each sample, seconds.

    Each leg is cut into an even number of pieces of at most ℓ /
    [`SAMPLES_PER_CELL`][bvlos.workflow.risk.SAMPLES_PER_CELL]; a piece counts in the cube of its midpoint (level
    ``round(altitude / ℓ)`` clamped to 1..h, so the lowest part of a take-off counts at level 1) for its length over the
    leg's speed (take-off at the climb speed, landing at the descent speed, cruise at the cruise speed). The times add
    up to [`FlownLine.flight_time_s`][bvlos.plan.flight.FlownLine.flight_time_s].

    Returns
    -------
    (cells, seconds)
        int64 (k, 3) ``x, y, z`` and float64 (k,).
    """
    points = np.asarray(line.points, dtype=np.float64)
    lengths = np.linalg.norm(np.diff(points, axis=0), axis=1)
    # an even count per leg: no midpoint falls on the face (or corner) half-way between two neighbour cubes
    pieces = 2 * np.maximum(1, np.ceil(lengths * SAMPLES_PER_CELL / (2 * grid.cell_size))).astype(np.int64)
    leg = np.repeat(np.arange(lengths.size), pieces)
    j = np.arange(leg.size) - np.repeat(np.cumsum(pieces) - pieces, pieces)
    frac = (j + 0.5) / pieces[leg]
    mid = points[leg] + frac[:, None] * (points[leg + 1] - points[leg])
    speed = np.select(
        [line.leg_kind == TAKEOFF, line.leg_kind == LANDING], [climb_speed_mps, descent_speed_mps], cruise_speed_mps
    )
    seconds = (lengths / speed / pieces)[leg]
    xmin, _, _, ymax = grid.bounds
    h, m, n = grid.shape3d
    x = np.clip(np.floor((mid[:, 0] - xmin) / grid.cell_size), 0, n - 1).astype(np.int64)
    y = np.clip(np.floor((ymax - mid[:, 1]) / grid.cell_size), 0, m - 1).astype(np.int64)
    z = np.clip(np.floor(mid[:, 2] / grid.cell_size + 0.5), 1, h).astype(np.int64)
    return np.stack([x, y, z], axis=1), seconds


def flight_cells(
    route: Route, area: Area, line: FlownLine | None = None
) -> tuple[NDArray[np.int64], NDArray[np.float64]]:
    """The cubes (x, y, z) a flight passes through and the seconds spent at each: the flown line's samples
    ([`line_samples`][bvlos.workflow.risk.line_samples]), or the cell path at cruise speed
    ([`cell_seconds`][bvlos.workflow.risk.cell_seconds]) when ``line`` is None."""
    grid, drone = area.grid, area.drone
    if line is None:
        return route.cells, cell_seconds(route.cells, grid.cell_size, drone.cruise_speed_mps)
    return line_samples(line, grid, drone.cruise_speed_mps, drone.climb_speed_mps, drone.descent_speed_mps)


def route_volumes(route: Route, area: Area, line: FlownLine | None = None) -> OperationalVolumes:
    """The operational volumes ([`bvlos.plan.opvolume`][bvlos.plan.opvolume]) of the flown line, or of the cell path
    through the cube centres (at ``z·ℓ``) when ``line`` is None."""
    if line is not None:
        points = np.asarray(line.points, dtype=np.float64)
    else:
        x, y = area.grid.centre_of(route.cells[:, 0], route.cells[:, 1])
        points = np.column_stack([x, y, route.cells[:, 2] * area.grid.cell_size])
    return volumes_of_points(points, area.aircraft, area.utm, descent=descent_mode(area.risk))


def _igrc(area: Area, density: float, out: dict[str, Any], key: str) -> None:
    aircraft = area.aircraft
    try:
        cls = igrc(aircraft.characteristic_dimension_m, aircraft.max_speed_mps, density, mass_kg=aircraft.mass_kg)
        out[key] = int(cls.item())
    except InputError as exc:
        out[key], out[f"{key}_note"] = None, str(exc)


def route_risk(
    route: Route, layers: Layers, area: Area, line: FlownLine | None = None, volumes: OperationalVolumes | None = None
) -> dict[str, Any]:
    """A route's ground risk in real units; ``{}`` when the layers have no rate (``[risk]`` absent).

    Parameters
    ----------
    route
        the route (its cell path is used when ``line`` is None).
    line
        the flown line (take-off, cruise, landing), sampled by [`line_samples`][bvlos.workflow.risk.line_samples].
    volumes
        its operational volumes; None: [`route_volumes`][bvlos.workflow.risk.route_volumes].

    Returns
    -------
    dict
        ``expected_fatalities`` (Σ rate × time in each cube), ``max_fatality_rate_per_hour`` (the largest rate
        of a cube flown), ``max_population_density_per_km2`` (the largest density of a ground cell flown over,
        people per km²) and ``igrc`` (SORA 2.5 Table 2 for ``area.aircraft``'s characteristic dimension and max
        speed at that density; None where the table has no class, then ``igrc_note`` says why); the same over the
        footprint (operational volume and ground-risk buffer: every ground cell whose square touches it),
        ``footprint_max_population_density_per_km2`` and ``footprint_igrc`` (``footprint_igrc_note``), and the
        footprint's lateral reach from the line, ``footprint_reach_m``.
    """
    if layers.risk_rate is None:
        return {}
    grid = area.grid
    cells, seconds = flight_cells(route, area, line)
    x, y, z = cells[:, 0], cells[:, 1], cells[:, 2]
    rate = layers.risk_rate[z - 1, y, x]
    density = float(np.max(density_per_km2(layers.population[y, x], grid.cell_size)))
    out: dict[str, Any] = {
        "expected_fatalities": float(np.sum(rate * seconds) / 3600.0),
        "max_fatality_rate_per_hour": float(rate.max()),
        "max_population_density_per_km2": round(density, 3),
    }
    _igrc(area, density, out, "igrc")
    volumes = route_volumes(route, area, line) if volumes is None else volumes
    rows, cols = footprint_cells(volumes.footprint, grid)
    around = density_per_km2(layers.population[rows, cols], grid.cell_size)
    wide = max(density, float(around.max())) if around.size else density
    out["footprint_max_population_density_per_km2"] = round(wide, 3)
    _igrc(area, wide, out, "footprint_igrc")
    out["footprint_reach_m"] = round(volumes.lateral_reach_m, 3)
    return out


def _connected(free: NDArray[np.bool_], a: tuple[int, int, int], b: tuple[int, int, int]) -> bool:
    """Whether cubes a and b, (x, y, z), are joined by 26-neighbour free cubes."""
    xa, ya, za = a
    xb, yb, zb = b
    if not (free[za - 1, ya, xa] and free[zb - 1, yb, xb]):
        return False
    labels, _ = ndimage.label(free, structure=np.ones((3, 3, 3), bool))
    return bool(labels[za - 1, ya, xa] == labels[zb - 1, yb, xb])


def _budget_reason(area: Area, layers: Layers, result: MissionResult) -> tuple[str | None, bool]:
    """Why the budget leaves the mission without a route, with numbers, and whether that replaces the solver's
    reason (an end in a blocked cube has no vertex, so the solver's "no tower visible" would mislead); None when
    the budget is not the cause."""
    settings, blocked, rate = area.risk, layers.risk_blocked, layers.risk_rate
    if settings is None or blocked is None or rate is None or not blocked.any():
        return None, False
    budget = settings.max_fatality_rate_per_hour
    before = layers.free | blocked
    by_rate = before & (rate > budget) if budget is not None else np.zeros_like(blocked)
    by_footprint = footprint_blocked(area, layers.population, before) if settings.max_igrc is not None else None
    parts = [] if budget is None else [f"max_fatality_rate_per_hour = {budget:g}"]
    if by_footprint is not None:
        reach = footprint_reach(area, before)
        parts.append(f"max_igrc = {settings.max_igrc} over the footprint ({reach:.0f} m around the line)")
    verb = "block" if len(parts) > 1 else "blocks"
    summary = f"[risk] {' and '.join(parts)} {verb} {int(blocked.sum()):,} of {int(before.sum()):,} free cubes"
    if by_rate.any():
        summary += f" (rates up to {float(rate[by_rate].max()):.3g} per hour)"
    for label, (x, y, z) in (("start", result.start), ("goal", result.goal)):
        if by_footprint is not None and by_footprint[z - 1, y, x]:
            text = (
                f"the {label} cube {[x, y, z]} lies within the footprint's reach of ground whose iGRC is above "
                f"[risk] max_igrc = {settings.max_igrc}: {summary}"
            )
            return text, True
        if blocked[z - 1, y, x]:
            text = (
                f"the {label} cube {[x, y, z]} has an expected {float(rate[z - 1, y, x]):.3g} fatalities per flight "
                f"hour, above the risk budget: {summary}"
            )
            return text, True
    if _connected(before, result.start, result.goal) and not _connected(layers.free, result.start, result.goal):
        return f"no path of free cubes within the risk budget joins the start and the goal: {summary}", False
    return None, False


def assess_results(area: Area, layers: Layers, results: list[MissionResult]) -> list[MissionResult]:
    """Every result with its [`route_risk`][bvlos.workflow.risk.route_risk] numbers, ``max_igrc`` applied and budget
    failures explained.

    Unchanged (the same objects) when the area has no ``[risk]``. A route whose footprint iGRC (operational volume and
    ground-risk buffer) is above ``max_igrc`` is ``rejected`` (``rejection`` and the reason give its class and
    density); it keeps its route and flown line.
    """
    settings = area.risk
    if settings is None or layers.risk_rate is None:
        return results
    out = []
    empty = dict.fromkeys(ROUTE_RISK_KEYS)
    for result in results:
        if result.route is None:
            reason, replaces = _budget_reason(area, layers, result)
            text = result.reason if reason is None else (reason if replaces else f"{result.reason}; {reason}")
            out.append(replace(result, risk=empty, reason=text))
            continue
        numbers = route_risk(result.route, layers, area, result.flown)
        cls = numbers["footprint_igrc"]
        if settings.max_igrc is not None and (cls is None or cls > settings.max_igrc):
            shown = "no class (not part of SORA)" if cls is None else f"iGRC {cls}"
            line = "no class" if numbers["igrc"] is None else f"iGRC {numbers['igrc']}"
            rejection = (
                f"rejected by [risk] max_igrc = {settings.max_igrc}: the footprint's {shown} at "
                f"{numbers['footprint_max_population_density_per_km2']:,.0f} people/km² within "
                f"{numbers['footprint_reach_m']:.0f} m of the line (operational volume and ground-risk buffer; the "
                f"line's own {line} at {numbers['max_population_density_per_km2']:,.0f} people/km²) (drone "
                f"{area.aircraft.characteristic_dimension_m:g} m, {area.aircraft.max_speed_mps:g} m/s)"
            )
            reason = f"{result.reason}; {rejection}" if result.reason else rejection
            out.append(replace(result, risk=numbers, rejection=rejection, reason=reason))
            log.info("mission '%s': %s", result.mission.name, rejection)
            continue
        out.append(replace(result, risk=numbers))
    return out
