"""What a batch reports: one outcome per area and per mission, and the summary CSV of them.

[`plan_batch`][bvlos.workflow.batch.plan_batch] turns each area into an
[`AreaOutcome`][bvlos.workflow.outcomes.AreaOutcome] ([`outcome_of`][bvlos.workflow.outcomes.outcome_of] of its plan, or
the one-line reason of its failure: [`failure_reason`][bvlos.workflow.outcomes.failure_reason]) and writes
``out_dir/batch_summary.csv`` ([`write_summary`][bvlos.workflow.outcomes.write_summary]): one row per mission (one per
area that failed), [`SUMMARY_COLUMNS`][bvlos.workflow.outcomes.SUMMARY_COLUMNS], every value text. A mission is ``ok``,
``no_route`` or ``rejected`` (a mission status of a later verification stage); an area is its worst mission's status
([`STATUSES`][bvlos.workflow.outcomes.STATUSES]), or ``error``. Identical runs write identical summaries but for the
[`TIMING_COLUMNS`][bvlos.workflow.outcomes.TIMING_COLUMNS]. A text cell a spreadsheet would take for a formula
gets a leading ``'`` ([`spreadsheet_text`][bvlos.workflow.outcomes.spreadsheet_text]).
"""

from __future__ import annotations

import csv
import io
import math
import os
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path

from bvlos.errors import BvlosError
from bvlos.workflow.area_plan import AreaPlan
from bvlos.workflow.estimate import memory_estimate

#: The file of the batch's summary in ``out_dir``.
SUMMARY_NAME = "batch_summary.csv"
#: Columns of the summary; `TIMING_COLUMNS` are the ones that differ between identical runs.
SUMMARY_COLUMNS = (
    "area", "area_file", "mission", "status", "reason", "flown_dependability", "log10_flown_dependability",
    "flown_handovers", "dependability", "log10_dependability", "cost", "weighted_cost", "cells", "handovers", "reused",
    "seconds",
)  # fmt: skip
TIMING_COLUMNS = ("seconds",)
#: The columns of batch_summary.csv that hold text (names, paths, reasons); the others hold numbers or nothing.
TEXT_COLUMNS = ("area", "area_file", "mission", "status", "reason", "reused")
#: The first characters that make a spreadsheet read a cell as a formula (OWASP, CSV injection).
FORMULA_STARTS = ("=", "+", "-", "@", "\t", "\r")
#: Outcomes from best to worst; an area's status is its worst mission's.
STATUSES = ("ok", "no_route", "rejected", "error")


@dataclass(frozen=True)
class MissionOutcome:
    """One mission of a batch: its status and, with a route, the route's figures: ``flown_*`` of the flown line, the
    others of the cell path (the names of ``routes.geojson``)."""

    name: str
    status: str
    reason: str | None = None
    flown_dependability: float | None = None
    flown_cost: float | None = None
    flown_handovers: int | None = None
    dependability: float | None = None
    cost: float | None = None
    weighted_cost: float | None = None
    cells: int | None = None
    handovers: int | None = None


@dataclass(frozen=True)
class AreaOutcome:
    """One area of a batch.

    Attributes
    ----------
    file
        the area file as given.
    name
        the area's name (its output folder), None when the file could not be read.
    status
        ``ok`` when every mission has a route, else the worst mission status, ``error`` when the
        area failed (then ``reason`` is the one-line error and ``missions`` is empty).
    missions
        one outcome per mission, in the area file's order.
    cache_hits
        stage -> reused (see [`AreaPlan.cache_hits`][bvlos.workflow.area_plan.AreaPlan.cache_hits]).
    seconds
        wall time of planning and writing the area.
    memory_estimate
        bytes ([`memory_estimate`][bvlos.workflow.estimate.memory_estimate]), 0 when the file could not be read.
    mission_tasks
        the Dask tasks its missions were planned in ([`plan_start_group`][bvlos.workflow.batch.plan_start_group]: whole
        start groups each); 0 when the whole area was one task (serially, or an area not split).
    """

    file: str
    name: str | None
    status: str
    reason: str | None = None
    missions: tuple[MissionOutcome, ...] = ()
    cache_hits: Mapping[str, bool] = field(default_factory=dict)
    seconds: float = 0.0
    memory_estimate: int = 0
    mission_tasks: int = 0


@dataclass(frozen=True)
class BatchResult:
    """The areas of a batch in the order given, where the summary went, and how the batch ran."""

    areas: tuple[AreaOutcome, ...]
    summary: Path
    executor: str

    @property
    def all_ok(self) -> bool:
        """Whether every area and mission is ``ok``."""
        return all(a.status == "ok" for a in self.areas)

    def counts(self) -> dict[str, int]:
        """Missions (and failed areas) per status."""
        out = dict.fromkeys(STATUSES, 0)
        for row in summary_rows(self.areas):
            out[row["status"]] = out.get(row["status"], 0) + 1
        return out


# ------------------------------------------------------------------------------ outcomes
def failure_reason(exc: BaseException) -> str:
    """The reason of an area's (or a task's) failure on one line: a bvlos error's message, else the exception's
    type and message."""
    text = " ".join(str(exc).split()) or type(exc).__name__
    return text if isinstance(exc, BvlosError) else f"{type(exc).__name__}: {text}"


def _worst(statuses: Sequence[str]) -> str:
    """The worst of the statuses ([`STATUSES`][bvlos.workflow.outcomes.STATUSES]), ``ok`` without any."""
    rank = {s: i for i, s in enumerate(STATUSES)}
    return max(statuses, key=lambda s: rank.get(s, len(STATUSES)), default="ok")


def outcome_of(plan: AreaPlan, file: str, seconds: float) -> AreaOutcome:
    """The [`AreaOutcome`][bvlos.workflow.outcomes.AreaOutcome] of a planned area."""
    missions = []
    for r in plan.results:
        route, reason = r.route, r.reason
        violations = r.violations
        if reason is None and violations:  # rejected: the first violation, and how many more
            reason = str(violations[0]) + (f" (and {len(violations) - 1} more)" if len(violations) > 1 else "")
        flown = None if r.flown is None else r.flown.cost
        missions.append(
            MissionOutcome(
                name=r.mission.name, status=r.status, reason=reason,
                flown_dependability=None if flown is None else float(flown.dependability),
                flown_cost=None if flown is None else float(flown.cost),
                flown_handovers=None if flown is None else int(flown.handovers),
                dependability=None if route is None else float(route.dependability),
                cost=None if route is None else float(route.cost),
                weighted_cost=None if route is None else float(route.weighted_cost),
                cells=None if route is None else len(route.cells),
                handovers=None if route is None else int(route.handovers),
            )
        )  # fmt: skip
    return AreaOutcome(
        file=file, name=plan.area.name, status=_worst([m.status for m in missions]), missions=tuple(missions),
        cache_hits=dict(plan.cache_hits), seconds=seconds, memory_estimate=memory_estimate(plan.area),
    )  # fmt: skip


# ------------------------------------------------------------------------------ the summary
def spreadsheet_text(text: str) -> str:
    """A text cell as a spreadsheet shows it, never runs it: ``'`` before a text that starts with ``=``, ``+``, ``-``,
    ``@``, a tab or a carriage return ([`FORMULA_STARTS`][bvlos.workflow.outcomes.FORMULA_STARTS]; OWASP's advice on
    CSV injection), and every carriage return a line feed (which the csv module quotes; a bare ``\\r`` it writes
    unquoted, and readers end the row there); other texts unchanged. Only for text: numbers are written as they are
    (``-1.5`` stays a number).
    """
    text = "'" + text if text.startswith(FORMULA_STARTS) else text
    return text.replace("\r\n", "\n").replace("\r", "\n")


def _number(value: float | int | None) -> str:
    return "" if value is None else repr(value)


def summary_rows(areas: Sequence[AreaOutcome]) -> list[dict[str, str]]:
    """One row per mission (one per failed area), in the order of the areas and their missions; every value a str."""
    rows = []
    for a in areas:
        reused = " ".join(s for s, hit in a.cache_hits.items() if hit)
        base = {"area": a.name or "", "area_file": a.file, "reused": reused, "seconds": f"{a.seconds:.3f}"}
        if a.status == "error" or not a.missions:
            rows.append({**base, "mission": "", "status": a.status, "reason": a.reason or ""})
        for m in a.missions:
            log10 = None if m.cost is None else -m.cost / math.log(10)
            flown_log10 = None if m.flown_cost is None else -m.flown_cost / math.log(10)
            rows.append({
                **base, "mission": m.name, "status": m.status, "reason": " ".join((m.reason or "").split()),
                "flown_dependability": _number(m.flown_dependability),
                "log10_flown_dependability": _number(flown_log10), "flown_handovers": _number(m.flown_handovers),
                "dependability": _number(m.dependability), "log10_dependability": _number(log10),
                "cost": _number(m.cost), "weighted_cost": _number(m.weighted_cost), "cells": _number(m.cells),
                "handovers": _number(m.handovers),
            })  # fmt: skip
    return [{c: row.get(c, "") for c in SUMMARY_COLUMNS} for row in rows]


def _csv_row(row: dict[str, str]) -> dict[str, str]:
    return {c: spreadsheet_text(v) if c in TEXT_COLUMNS else v for c, v in row.items()}


def write_summary(areas: Sequence[AreaOutcome], path: Path) -> None:
    """``batch_summary.csv``: [`SUMMARY_COLUMNS`][bvlos.workflow.outcomes.SUMMARY_COLUMNS], one row per mission; written
    whole, then renamed into place."""
    buf = io.StringIO()
    writer = csv.DictWriter(buf, fieldnames=SUMMARY_COLUMNS, lineterminator="\n")
    writer.writeheader()
    writer.writerows(_csv_row(row) for row in summary_rows(areas))
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_name(f".{path.name}.{os.getpid()}.tmp")
    tmp.write_text(buf.getvalue(), encoding="utf-8")
    tmp.replace(path)
