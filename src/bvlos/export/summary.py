"""One row per mission: ``summary.csv`` and the table ``bvlos route`` prints at the end.

Columns ([`COLUMNS`][bvlos.export.summary.COLUMNS]): the mission, its status, the flown line's dependability (and its
log10, exact where the product underflows to 0) with its three factors and handovers, the cell path's dependability,
the flown length, the straight line between the ends, the climb and descent of the cruise, the flight
time, the number of waypoints, and the reason when there is no ``ok`` route. Empty cells where a
mission has no route.
"""

from __future__ import annotations

import csv
import io
import math
from collections.abc import Sequence
from pathlib import Path
from typing import Any

from bvlos.config.parameters import DroneProfile
from bvlos.export.geojson import straight_line_m
from bvlos.grid import Grid
from bvlos.plan.results import MissionResult
from bvlos.workflow.outcomes import spreadsheet_text

COLUMNS = (
    "mission", "status", "flown_dependability", "log10_flown_dependability", "ground_safeness", "link_reliability",
    "log10_link_reliability", "handover_success", "handovers", "dependability", "log10_dependability", "length_m",
    "straight_line_m", "climb_m", "descent_m", "flight_time_s", "n_waypoints", "obstacles_under",
    "guessed_height_share", "reason",
)  # fmt: skip

_LN10 = math.log(10.0)


def _log10_link(cost: float, ground_safeness: float, handover_success: float) -> float | None:
    """log10 of the link factor from the total ``-ln`` and the two others (exact where the factor underflows)."""
    if not (ground_safeness > 0 and handover_success > 0 and math.isfinite(cost)):
        return None
    return (-cost - math.log(ground_safeness) - math.log(handover_success)) / _LN10


def summary_rows(results: Sequence[MissionResult], grid: Grid, drone: DroneProfile) -> list[dict[str, Any]]:
    """One dict per mission with the keys of [`COLUMNS`][bvlos.export.summary.COLUMNS] (None where a value does not
    apply)."""
    rows = []
    for r in results:
        row: dict[str, Any] = dict.fromkeys(COLUMNS)
        row.update(mission=r.mission.name, status=r.status, reason=r.reason)
        row["straight_line_m"] = round(straight_line_m(r, grid), 2)
        if r.route is not None:
            row.update(dependability=r.route.dependability, log10_dependability=-r.route.cost / _LN10)
        line = r.flown
        if line is not None:
            c = line.cost
            climb, descent = line.cruise_climb_descent_m()
            row.update(
                flown_dependability=c.dependability,
                log10_flown_dependability=-c.cost / _LN10,
                ground_safeness=c.ground_safeness,
                link_reliability=c.link_reliability,
                handover_success=c.handover_success,
                handovers=c.handovers,
                log10_link_reliability=_log10_link(c.cost, c.ground_safeness, c.handover_success),
                length_m=round(line.length_m, 2),
                climb_m=round(climb, 2) + 0.0,  # + 0.0: no "-0.0"
                descent_m=round(descent, 2) + 0.0,
                flight_time_s=round(
                    line.flight_time_s(drone.cruise_speed_mps, drone.climb_speed_mps, drone.descent_speed_mps), 1
                ),
                n_waypoints=line.n_waypoints,
            )
        if r.guessed_heights is not None:
            row.update(obstacles_under=r.guessed_heights[0], guessed_height_share=round(r.guessed_share or 0.0, 3))
        rows.append(row)
    return rows


def summary_csv(rows: Sequence[dict[str, Any]]) -> str:
    """The rows as CSV text (header [`COLUMNS`][bvlos.export.summary.COLUMNS], ``\\n`` line ends, floats as Python
    writes them; a text that a spreadsheet would run as a formula, ``=...``, with a leading ``'``:
    [`spreadsheet_text`][bvlos.workflow.outcomes.spreadsheet_text])."""
    buf = io.StringIO()
    writer = csv.DictWriter(buf, fieldnames=COLUMNS, lineterminator="\n")
    writer.writeheader()
    for row in rows:
        writer.writerow({k: _cell(row.get(k)) for k in COLUMNS})
    return buf.getvalue()


def _cell(value: Any) -> Any:
    """None as an empty cell, a text made safe for spreadsheets, a number as it is."""
    if value is None:
        return ""
    return spreadsheet_text(value) if isinstance(value, str) else value


def write_summary_csv(path: Path, rows: Sequence[dict[str, Any]]) -> None:
    path.write_text(summary_csv(rows), encoding="utf-8")


def _probability(value: float | None, log10: float | None) -> str:
    if value is None:
        return "-"
    if value > 0:
        return f"{value:.3g}"
    return f"1e{log10:.1f}" if log10 is not None and math.isfinite(log10) else "0"


def _safeness(value: float | None) -> str:
    """P_GS, which is 1 to several digits: ``1-2.7e-07``."""
    if value is None:
        return "-"
    return f"1-{1 - value:.2g}" if 0.999 < value < 1 else f"{value:.3g}"


def _number(value: float | None, fmt: str) -> str:
    return "-" if value is None else format(value, fmt)


def summary_table(rows: Sequence[dict[str, Any]], *, name_width: int = 34) -> str:
    """A plain aligned table of the rows, one line per mission (names cut to ``name_width`` characters)."""
    head = ("mission", "status", "flown dep.", "P_GS", "L", "P_HSR", "hand.", "length m", "climb m", "time")
    lines = []
    for r in rows:
        name = r["mission"] if len(r["mission"]) <= name_width else r["mission"][: name_width - 1] + "…"
        time_s = r["flight_time_s"]
        lines.append(
            (
                name,
                r["status"],
                _probability(r["flown_dependability"], r["log10_flown_dependability"]),
                _safeness(r["ground_safeness"]),
                _probability(r["link_reliability"], r["log10_link_reliability"]),
                _probability(r["handover_success"], None),
                _number(r["handovers"], "d"),
                _number(r["length_m"], ",.0f"),
                _number(r["climb_m"], ",.0f"),
                "-" if time_s is None else f"{int(round(time_s)) // 60}:{int(round(time_s)) % 60:02d}",
            )
        )
    widths = [max(len(h), *(len(row[i]) for row in lines)) if lines else len(h) for i, h in enumerate(head)]
    left = {0, 1}

    def fmt(cells: Sequence[str]) -> str:
        return "  ".join(
            c.ljust(w) if i in left else c.rjust(w) for i, (c, w) in enumerate(zip(cells, widths, strict=True))
        )

    out = [fmt(head), "  ".join("-" * w for w in widths)] + [fmt(row) for row in lines]
    return "\n".join(line.rstrip() for line in out)
