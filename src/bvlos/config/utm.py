"""The area file's ``[utm]``: the margins of the SORA 2.5 operational volumes and of the operational intents.

Always present on an [`Area`][bvlos.config.area.Area] (all defaults when the file has no ``[utm]``). The volumes
([`bvlos.plan.opvolume`][bvlos.plan.opvolume]) take their flight technical and navigation errors from here, or from the
drone (``[drone] flight_technical_error_m`` and ``gnss_error_m``) when left out; docs/utm.md gives the formulas.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

from bvlos.errors import InputError

#: ``[utm] ground_risk_buffer``: SORA 2.5's 1:1 rule (the buffer is as wide as the contingency volume is high above
#: ground) or the distance of the ``[risk]`` descent model from the contingency volume's top at cruise speed.
GROUND_RISK_BUFFERS: tuple[str, ...] = ("1:1", "ballistic")
#: ``[utm] time_buffer_s`` default: seconds an intent's volume is held before and after the planned times.
DEFAULT_TIME_BUFFER_S = 30.0
#: ``[utm] max_vertices`` default: ASTM F3548-21's limit of vertices in one operational intent.
DEFAULT_MAX_VERTICES = 10_000
#: The keys of ``[utm]``.
UTM_KEYS: tuple[str, ...] = (
    "fte_m", "nse_m", "ground_risk_buffer", "time_buffer_s", "vertical_margin_m", "max_vertices",
)  # fmt: skip


@dataclass(frozen=True)
class UtmSettings:
    """``[utm]``; see the module docstring.

    Attributes
    ----------
    fte_m
        flight technical error, metres (horizontal); None: the drone's ``flight_technical_error_m``.
    nse_m
        navigation system error, metres (horizontal, 95 %); None: the drone's ``gnss_error_m``.
    ground_risk_buffer
        one of [`GROUND_RISK_BUFFERS`][bvlos.config.utm.GROUND_RISK_BUFFERS]; ``"1:1"`` by default.
    time_buffer_s
        seconds an operational intent's volume starts before and ends after the planned times (30 by default).
    vertical_margin_m
        metres added below and above the flown altitudes (flight geography); None: ``fte + nse``.
    max_vertices
        the most vertices an operational intent may hold (ASTM F3548-21: 10,000).
    """

    fte_m: float | None = None
    nse_m: float | None = None
    ground_risk_buffer: str = "1:1"
    time_buffer_s: float = DEFAULT_TIME_BUFFER_S
    vertical_margin_m: float | None = None
    max_vertices: int = DEFAULT_MAX_VERTICES

    def __post_init__(self) -> None:
        problems = [f"{key}: {text}" for key, text in utm_problems(self.__dict__)]
        if problems:
            raise InputError("[utm] " + "; ".join(problems))

    def fte(self, drone_fte_m: float) -> float:
        """The flight technical error, metres: ``fte_m`` or the drone's."""
        return drone_fte_m if self.fte_m is None else self.fte_m

    def nse(self, drone_gnss_m: float) -> float:
        """The navigation system error, metres: ``nse_m`` or the drone's GNSS error."""
        return drone_gnss_m if self.nse_m is None else self.nse_m


def _metres_problem(value: Any, *, positive: bool = False) -> str | None:
    if isinstance(value, bool) or not isinstance(value, int | float) or not math.isfinite(value):
        return f"{value!r} is not a number"
    if value < 0 or (positive and value == 0):
        return f"{value:g} must be {'greater than 0' if positive else '>= 0'}"
    return None


def utm_problems(table: dict[str, Any]) -> list[tuple[str, str]]:
    """The problems of ``[utm]``'s values as (key, text); unknown keys are the parser's business."""
    problems: list[tuple[str, str]] = []
    for key in ("fte_m", "nse_m", "vertical_margin_m"):
        value = table.get(key)
        if value is not None and (text := _metres_problem(value)) is not None:
            problems.append((key, f"{text} (metres)"))
    if "time_buffer_s" in table and (text := _metres_problem(table["time_buffer_s"])) is not None:
        problems.append(("time_buffer_s", f"{text} (seconds)"))
    choice = table.get("ground_risk_buffer", "1:1")
    if choice not in GROUND_RISK_BUFFERS:
        problems.append(("ground_risk_buffer", f"{choice!r} is not one of {', '.join(map(repr, GROUND_RISK_BUFFERS))}"))
    if "max_vertices" in table:
        value = table["max_vertices"]
        if isinstance(value, bool) or not isinstance(value, int) or value < 4:
            problems.append(("max_vertices", f"{value!r} must be a whole number >= 4"))
    return problems


def utm_from_dict(table: dict[str, Any]) -> UtmSettings:
    """``[utm]`` (known keys only, values checked by [`utm_problems`][bvlos.config.utm.utm_problems] first)."""
    kwargs: dict[str, Any] = {}
    for key in ("fte_m", "nse_m", "vertical_margin_m", "time_buffer_s"):
        if key in table:
            kwargs[key] = float(table[key])
    for key in ("ground_risk_buffer", "max_vertices"):
        if key in table:
            kwargs[key] = table[key]
    return UtmSettings(**kwargs)
