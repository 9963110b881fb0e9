"""One row per mission: ``summary.csv`` and the table ``bvlos route`` prints at the end.

Columns ([`COLUMNS`][bvlos.export.summary.COLUMNS]): the mission, its status, the flown line's dependability (and its
log10, exact where the product underflows to 0) with its three factors and handovers (``flown_*``), the cell path's
dependability (the paper's names), the flown length, the straight line between the ends, the climb and descent of
the cruise, the flight time, the number of waypoints, the obstacles under the line, and the reason when there is no
``ok`` route. With ``[risk]`` also [`RISK_COLUMNS`][bvlos.export.summary.RISK_COLUMNS] before the reason, and under a
model that gives the SINR (``[link] model = "3gpp"``) [`SINR_COLUMNS`][bvlos.export.summary.SINR_COLUMNS]. Empty cells
where a mission has no route. Every column holds the value of the property of the same name in ``routes.geojson``
(docs/outputs.md, "Names").
"""

from __future__ import annotations

import csv
import io
import math
from collections.abc import Sequence
from pathlib import Path
from typing import Any

from bvlos.config.parameters import DroneProfile
from bvlos.config.risk import RiskSettings
from bvlos.export.geojson import straight_line_m
from bvlos.grid import Grid
from bvlos.plan.legs import SINR_FIGURES
from bvlos.plan.results import MissionResult
from bvlos.workflow.outcomes import spreadsheet_text

COLUMNS = (
    "mission", "status", "flown_dependability", "log10_flown_dependability", "flown_ground_safeness",
    "flown_link_reliability", "log10_flown_link_reliability", "flown_handover_success", "flown_handovers",
    "dependability", "log10_dependability", "length_m", "straight_line_m", "climb_m", "descent_m", "flight_time_s",
    "n_waypoints", "obstacles_under", "guessed_height_share", "reason",
)  # fmt: skip
#: The columns an area with ``[risk]`` adds (before ``reason``): of the flight along the flown line, and the largest
#: density and the iGRC over its footprint (operational volume and ground-risk buffer)
#: ([`bvlos.workflow.risk.route_risk`][bvlos.workflow.risk.route_risk]).
RISK_COLUMNS = (
    "expected_fatalities", "max_fatality_rate_per_hour", "igrc", "footprint_max_population_density_per_km2",
    "footprint_igrc",
)  # fmt: skip
#: The columns a model whose pairs carry a median SINR adds (before ``reason``, after the risk columns): the flown
#: line's lowest and 5th-percentile SINR and expected seconds below the threshold
#: ([`bvlos.plan.legs.sinr_figures`][bvlos.plan.legs.sinr_figures]).
SINR_COLUMNS = SINR_FIGURES
#: The columns a run where some mission has a departure adds (before ``reason``, after the others): its planned
#: take-off and arrival (RFC 3339) and the ground wait, seconds.
TIME_COLUMNS = ("departure", "arrival", "wait_s")

_LN10 = math.log(10.0)


def columns_of(rows: Sequence[dict[str, Any]]) -> tuple[str, ...]:
    """The columns of the rows: [`COLUMNS`][bvlos.export.summary.COLUMNS], with the
    [`RISK_COLUMNS`][bvlos.export.summary.RISK_COLUMNS] and the [`SINR_COLUMNS`][bvlos.export.summary.SINR_COLUMNS]
    before ``reason`` when the rows have them."""
    extra = (
        (RISK_COLUMNS if any("igrc" in row for row in rows) else ())
        + (SINR_COLUMNS if any("sinr_min_db" in row for row in rows) else ())
        + (TIME_COLUMNS if any("departure" in row for row in rows) else ())
    )
    return (*COLUMNS[:-1], *extra, COLUMNS[-1])


def summary_rows(results: Sequence[MissionResult], grid: Grid, drone: DroneProfile) -> list[dict[str, Any]]:
    """One dict per mission with the keys of [`COLUMNS`][bvlos.export.summary.COLUMNS] (None where a value does not
    apply), those of [`RISK_COLUMNS`][bvlos.export.summary.RISK_COLUMNS] when the results carry ground-risk
    numbers (``[risk]``: every result's ``risk`` is a dict), those of
    [`SINR_COLUMNS`][bvlos.export.summary.SINR_COLUMNS] when they carry SINR figures (``sinr``), and those of
    [`TIME_COLUMNS`][bvlos.export.summary.TIME_COLUMNS] when some mission has a departure."""
    with_risk = any(r.risk is not None for r in results)
    with_sinr = any(r.sinr is not None for r in results)
    with_time = any(r.departure is not None for r in results)
    rows = []
    for r in results:
        row: dict[str, Any] = dict.fromkeys(
            COLUMNS + (RISK_COLUMNS if with_risk else ()) + (SINR_COLUMNS if with_sinr else ())
            + (TIME_COLUMNS if with_time else ())
        )  # fmt: skip
        if with_time:
            dep, arr = r.departure, r.arrival
            row.update(
                departure=None if dep is None else dep.isoformat(timespec="seconds"),
                arrival=None if arr is None else arr.isoformat(timespec="seconds"),
                wait_s=None if r.time is None or dep is None else round(r.time.wait_s, 1),
            )
        if with_sinr:
            row.update({k: (r.sinr or {}).get(k) for k in SINR_COLUMNS})
        row.update(mission=r.mission.name, status=r.status, reason=r.reason)
        row["straight_line_m"] = round(straight_line_m(r, grid), 2)
        if with_risk:
            row.update({k: (r.risk or {}).get(k) for k in RISK_COLUMNS})
        if r.route is not None:
            row.update(dependability=r.route.dependability, log10_dependability=-r.route.cost / _LN10)
        line = r.flown
        if line is not None:
            c = line.cost
            climb, descent = line.cruise_climb_descent_m()
            row.update(
                flown_dependability=c.dependability,
                log10_flown_dependability=-c.cost / _LN10,
                flown_ground_safeness=c.ground_safeness,
                flown_link_reliability=c.link_reliability,
                log10_flown_link_reliability=c.log10_link_reliability,
                flown_handover_success=c.handover_success,
                flown_handovers=c.handovers,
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
    """The rows as CSV text (header [`columns_of`][bvlos.export.summary.columns_of] the rows, ``\\n`` line ends,
    floats as Python writes them; a text that a spreadsheet would run as a formula, ``=...``, with a leading ``'``:
    [`spreadsheet_text`][bvlos.workflow.outcomes.spreadsheet_text])."""
    columns = columns_of(rows)
    buf = io.StringIO()
    writer = csv.DictWriter(buf, fieldnames=columns, lineterminator="\n")
    writer.writeheader()
    for row in rows:
        writer.writerow({k: _cell(row.get(k)) for k in columns})
    return buf.getvalue()


def _cell(value: Any) -> Any:
    """None as an empty cell, a text made safe for spreadsheets, a number as it is."""
    if value is None:
        return ""
    return spreadsheet_text(value) if isinstance(value, str) else value


def write_summary_csv(path: Path, rows: Sequence[dict[str, Any]]) -> None:
    path.write_text(summary_csv(rows), encoding="utf-8")


def probability_text(value: float | None, log10: float | None = None) -> str:
    """A probability in plain scientific notation, 3 significant digits: ``0.987``, ``4.9e-07``; where it underflows
    to 0 the same form from its ``log10`` (``7.94e-346``, which no float holds); ``-`` for None."""
    if value is None:
        return "-"
    if value > 0 and value >= 1e-300:
        return f"{value:.3g}"
    if log10 is None or not math.isfinite(log10):
        return "0" if value == 0 else f"{value:.3g}"
    exponent = math.floor(log10)
    mantissa = round(10.0 ** (log10 - exponent), 2)
    if mantissa >= 10.0:
        mantissa, exponent = mantissa / 10.0, exponent + 1
    return f"{mantissa:.3g}e{exponent:+03d}"


def _complement(value: float | None) -> str:
    """``1 - P`` of a probability near 1 (P_GS): ``5.7e-09``; ``<1.1e-16`` where P is 1 in double precision (a
    risk below half an ulp of 1, or none); ``-`` for None."""
    if value is None:
        return "-"
    return "<1.1e-16" if value == 1.0 else f"{1.0 - value:.2g}"


def _number(value: float | None, fmt: str) -> str:
    return "-" if value is None else format(value, fmt)


#: The table's headers, in plain words; [`TABLE_LEGEND`][bvlos.export.summary.TABLE_LEGEND] says what each is.
TABLE_HEAD = ("mission", "status", "dependability", "link", "ground risk", "handover", "handovers", "length m",
              "climb m", "time")  # fmt: skip
TABLE_RISK_HEAD = ("fatalities", "max rate/h", "iGRC")
TABLE_SINR_HEAD = ("SINR min", "SINR p5", "below s")
#: The line under the SINR columns.
TABLE_SINR_LEGEND = (
    "SINR min / p5: the lowest and the 5th-percentile median SINR (dB) of the serving tower over the cubes flown; "
    "below s: the expected seconds below the SINR threshold"
)
#: The line under the table.
TABLE_LEGEND = (
    "dependability = link × handover × (1 − ground risk), all of the flown line (summary.csv: flown_*); "
    "4.9e-07 = 4.9 × 10^-7; time min:s"
)


def _risk_legend(risk: RiskSettings | None) -> str:
    """The legend line of the risk columns, with the budgets of ``risk``."""
    budget = None if risk is None else risk.max_fatality_rate_per_hour
    most = None if risk is None else risk.max_igrc
    return (
        "fatalities: expected, of the flight; max rate/h: the highest fatality rate per flight hour over a cube flown"
        + ("" if budget is None else f" (budget {budget:g})")
        + "; iGRC: SORA intrinsic ground-risk class"
        + ("" if most is None else f" (at most {most})")
    )


def _risk_cells(r: dict[str, Any]) -> tuple[str, ...]:
    igrc = r.get("igrc")
    no_class = igrc is None and r.get("flown_dependability") is not None
    return (
        _number(r.get("expected_fatalities"), ".2g"),
        _number(r.get("max_fatality_rate_per_hour"), ".2g"),
        "none" if no_class else _number(igrc, "d"),
    )


def summary_table(rows: Sequence[dict[str, Any]], *, name_width: int = 34, risk: RiskSettings | None = None) -> str:
    """A plain aligned table of the rows, one line per mission (names cut to ``name_width`` characters), headers in
    plain words ([`TABLE_HEAD`][bvlos.export.summary.TABLE_HEAD], and
    [`TABLE_RISK_HEAD`][bvlos.export.summary.TABLE_RISK_HEAD] when the rows have the risk columns), then the legend
    ([`TABLE_LEGEND`][bvlos.export.summary.TABLE_LEGEND], one line for the risk columns naming ``risk``'s
    budgets, and [`TABLE_SINR_LEGEND`][bvlos.export.summary.TABLE_SINR_LEGEND] with the SINR columns,
    [`TABLE_SINR_HEAD`][bvlos.export.summary.TABLE_SINR_HEAD]). Probabilities as
    [`probability_text`][bvlos.export.summary.probability_text] writes them."""
    columns = columns_of(rows)
    with_risk, with_sinr = "igrc" in columns, "sinr_min_db" in columns
    head = TABLE_HEAD + (TABLE_RISK_HEAD if with_risk else ()) + (TABLE_SINR_HEAD if with_sinr else ())
    lines = []
    for r in rows:
        name = r["mission"] if len(r["mission"]) <= name_width else r["mission"][: name_width - 1] + "…"
        time_s = r["flight_time_s"]
        cells = (
            name,
            r["status"],
            probability_text(r["flown_dependability"], r["log10_flown_dependability"]),
            probability_text(r["flown_link_reliability"], r["log10_flown_link_reliability"]),
            _complement(r["flown_ground_safeness"]),
            probability_text(r["flown_handover_success"]),
            _number(r["flown_handovers"], "d"),
            _number(r["length_m"], ",.0f"),
            _number(r["climb_m"], ",.0f"),
            "-" if time_s is None else f"{int(round(time_s)) // 60}:{int(round(time_s)) % 60:02d}",
        )
        sinr = (_number(r.get("sinr_min_db"), ".1f"), _number(r.get("sinr_p5_db"), ".1f"),
                _number(r.get("sinr_below_s"), ".3g"))  # fmt: skip
        lines.append(cells + (_risk_cells(r) if with_risk else ()) + (sinr if with_sinr else ()))
    widths = [max(len(h), *(len(row[i]) for row in lines)) if lines else len(h) for i, h in enumerate(head)]
    left = {0, 1}

    def fmt(cells: Sequence[str]) -> str:
        return "  ".join(
            c.ljust(w) if i in left else c.rjust(w) for i, (c, w) in enumerate(zip(cells, widths, strict=True))
        )

    out = [fmt(head), "  ".join("-" * w for w in widths)] + [fmt(row) for row in lines]
    out.append(TABLE_LEGEND)
    if with_risk:
        out.append(_risk_legend(risk))
    if with_sinr:
        out.append(TABLE_SINR_LEGEND)
    return "\n".join(line.rstrip() for line in out)
