"""The area file's ``[risk]``: the ground-risk model in real units and the risk budget.

Absent, the paper preset holds exactly ([model §4][model-risk]): the risk layer is the paper's R per crossing, there is
no budget and no fatality rate. Present, [`RiskSettings`][bvlos.config.risk.RiskSettings] picks the descent, the
critical area and the fatality model of
[`bvlos.model.sora.fatality_rate_by_level`][bvlos.model.sora.fatality_rate_by_level], the wind and headings of the
impact kernel, and the budget: cubes above ``max_fatality_rate_per_hour`` are blocked and routes whose footprint is
above ``max_igrc`` are rejected (and kept off such ground).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from bvlos.errors import InputError

#: ``[risk] model``: how a failed drone comes down. ``"paper"`` is docs/model.md §4 (vertical fall, the exposed area,
#: Dalamagkidis with the drone's sheltering factor) turned into a rate; the others are
#: `bvlos.model.descent.descent_of`'s modes.
RISK_MODELS: tuple[str, ...] = ("ballistic", "glide", "vertical", "parachute", "paper")
#: ``[risk] critical_area``: casex's models (`bvlos.model.descent.critical_area`), or ``"exposed"`` (the
#: drone's exposed area of the paper model).
CRITICAL_AREA_MODELS: tuple[str, ...] = ("RCC", "RTI", "FAA", "NAWCAD", "JARUS")
CRITICAL_AREA_CHOICES: tuple[str, ...] = (*CRITICAL_AREA_MODELS, "exposed")
#: ``[risk] fatality``: P(fatality | hit) by Dalamagkidis with sheltering from building coverage, or 1 (JARUS: the
#: critical area is already a lethal area).
FATALITY_MODELS: tuple[str, ...] = ("dalamagkidis", "jarus")
#: Annex F's target level of safety, fatalities per flight hour: the default budget when ``[risk]`` is present.
DEFAULT_MAX_FATALITY_RATE_PER_HOUR = 1e-6
#: Radius of the window whose building coverage gives a cell's sheltering factor, metres.
DEFAULT_SHELTERING_RADIUS_M = 50.0


@dataclass(frozen=True)
class RiskSettings:
    """``[risk]``; the module docstring says what its presence changes.

    Attributes
    ----------
    model
        one of [`RISK_MODELS`][bvlos.config.risk.RISK_MODELS]; ``"ballistic"`` by default.
    critical_area
        one of [`CRITICAL_AREA_CHOICES`][bvlos.config.risk.CRITICAL_AREA_CHOICES]; ``"JARUS"`` (SORA Annex F) by
        default. Ignored by ``model = "paper"``.
    fatality
        one of [`FATALITY_MODELS`][bvlos.config.risk.FATALITY_MODELS]; ``"dalamagkidis"`` by default. Ignored by ``model
        = "paper"``.
    wind_speed_mps, wind_from_deg
        a steady wind, m/s, blowing from ``wind_from_deg`` (degrees clockwise from north, as METAR): the impact
        moves downwind by the wind times the descent time.
    heading_deg, heading_spread_deg
        the headings the drone may fly when it fails (degrees clockwise from north): None (default) is every
        direction (a layer built before the route is known); else uniform over ``heading_deg ±
        heading_spread_deg``.
    sheltering_radius_m
        building coverage of the obstacle layer is averaged over the square of ``2·radius + ℓ`` around each cell
        and mapped to the sheltering factor by
        [`bvlos.model.sora.sheltering_from_coverage`][bvlos.model.sora.sheltering_from_coverage].
    max_fatality_rate_per_hour
        the budget: cubes whose rate exceeds it are blocked; None is no budget. Default 1e-6.
    max_igrc
        routes whose intrinsic ground-risk class (SORA 2.5 Table 2) over their footprint (operational volume and
        ground-risk buffer, [`bvlos.plan.opvolume`][bvlos.plan.opvolume]) exceeds it are rejected, and the cubes from
        which that footprint would reach such ground are blocked; None is no limit.
    """

    model: str = "ballistic"
    critical_area: str = "JARUS"
    fatality: str = "dalamagkidis"
    wind_speed_mps: float = 0.0
    wind_from_deg: float = 0.0
    heading_deg: float | None = None
    heading_spread_deg: float = 180.0
    sheltering_radius_m: float = DEFAULT_SHELTERING_RADIUS_M
    max_fatality_rate_per_hour: float | None = DEFAULT_MAX_FATALITY_RATE_PER_HOUR
    max_igrc: int | None = None

    def __post_init__(self) -> None:
        problems = []
        for name, choices in (
            ("model", RISK_MODELS),
            ("critical_area", CRITICAL_AREA_CHOICES),
            ("fatality", FATALITY_MODELS),
        ):
            if getattr(self, name) not in choices:
                problems.append(f"{name} = {getattr(self, name)!r} is not one of {', '.join(map(repr, choices))}")
        if not (math.isfinite(self.wind_speed_mps) and self.wind_speed_mps >= 0):
            problems.append(f"wind_speed_mps = {self.wind_speed_mps} must be a number >= 0")
        if not math.isfinite(self.wind_from_deg):
            problems.append(f"wind_from_deg = {self.wind_from_deg} must be a number of degrees")
        if self.heading_deg is not None and not math.isfinite(self.heading_deg):
            problems.append(f"heading_deg = {self.heading_deg} must be a number of degrees")
        if not 0.0 <= self.heading_spread_deg <= 180.0:
            problems.append(f"heading_spread_deg = {self.heading_spread_deg} must lie in [0, 180]")
        if not (math.isfinite(self.sheltering_radius_m) and self.sheltering_radius_m >= 0):
            problems.append(f"sheltering_radius_m = {self.sheltering_radius_m} must be a number of metres >= 0")
        budget = self.max_fatality_rate_per_hour
        if budget is not None and not (math.isfinite(budget) and budget > 0):
            problems.append(f"max_fatality_rate_per_hour = {budget} must be a positive number (or false: no budget)")
        if self.max_igrc is not None and (
            isinstance(self.max_igrc, bool) or not isinstance(self.max_igrc, int) or not 1 <= self.max_igrc <= 10
        ):
            problems.append(f"max_igrc = {self.max_igrc!r} must be a whole number from 1 to 10 (SORA 2.5 Table 2)")
        if problems:
            raise InputError("; ".join(problems))

    @property
    def wind_mps(self) -> tuple[float, float]:
        """The wind velocity (east, north), m/s: blowing towards ``wind_from_deg + 180``."""
        to = math.radians(self.wind_from_deg + 180.0)
        return self.wind_speed_mps * math.sin(to), self.wind_speed_mps * math.cos(to)
