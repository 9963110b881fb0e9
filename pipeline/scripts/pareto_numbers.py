"""Regenerate the numbers docs/ground-risk.md quotes about the risk budget and the Pareto front, from a run.

    PYTHONPATH=src python pipeline/scripts/pareto_numbers.py [AREA_FILE] [--mission NAME] [--check]

Plans AREA_FILE (default ``pipeline/areas/helsinki-real-risk.toml``, which needs ``../shared/data``), computes the
mission's front (default ``kamppi-to-kaisaniemi``) as ``bvlos pareto`` does, and rewrites the text between the
markers ``<!-- pareto-numbers:budget -->`` … ``<!-- /pareto-numbers:budget -->`` and ``<!-- pareto-numbers:front -->``
… ``<!-- /pareto-numbers:front -->`` of docs/ground-risk.md: the cubes the budget blocks out of the free cubes, the
pairs, the weight settings, the distinct and verified routes of the sweep, the routes of the front and the span of
their four factors (the sweep's time, which depends on the machine, is printed, not written). ``--check`` rewrites
nothing and exits 1 when the page differs from the run (the numbers drifted). The numbers in the page are only
ever written by this script.
"""

from __future__ import annotations

import argparse
import logging
import re
import sys
import time
from pathlib import Path

import bvlos
from bvlos.workflow.pareto import pareto_front

ROOT = Path(__file__).resolve().parents[2]
PAGE = ROOT / "docs" / "ground-risk.md"


class _Records(logging.Handler):
    """Keeps the log records of a run, to read the counts the pipeline logs (the budget's, the sweep's)."""

    def __init__(self) -> None:
        super().__init__(logging.INFO)
        self.records: list[logging.LogRecord] = []

    def emit(self, record: logging.LogRecord) -> None:
        self.records.append(record)

    def args_of(self, prefix: str) -> tuple[object, ...]:
        for r in self.records:
            if str(r.msg).startswith(prefix):
                return tuple(r.args or ())
        raise SystemExit(f"the run logged no line starting {prefix!r}")


def _sci(x: float) -> str:
    """``3.5·10⁻⁹`` as the page writes numbers."""
    mantissa, exp = f"{x:.1e}".split("e")
    sup = str.maketrans("-0123456789", "⁻⁰¹²³⁴⁵⁶⁷⁸⁹")
    return f"{mantissa}·10{str(int(exp)).translate(sup)}"


def numbers(area_file: Path, mission: str) -> dict[str, str]:
    """The two passages of the page, from a run of ``area_file``."""
    records = _Records()
    logger = logging.getLogger("bvlos")
    logger.addHandler(records)
    logger.setLevel(logging.INFO)
    try:
        plan = bvlos.plan_area(area_file)
        t0 = time.perf_counter()
        front = pareto_front(plan, mission)
        seconds = time.perf_counter() - t0
    finally:
        logger.removeHandler(records)
    blocked, free, _budget = records.args_of("risk budget:")
    _, settings, distinct, verified, _factors, _front = records.args_of("pareto front of")
    f = [item.factors for item in front]

    def span(key: str, fmt: str) -> str:
        lo, hi = min(x[key] for x in f), max(x[key] for x in f)
        return f"{format(lo, fmt)} … {format(hi, fmt)}"

    budget = f"the default budget blocks {blocked} of {free} free cubes"
    text = (
        f"On `{plan.area.name}` ({plan.cube_towers.n_pairs:,} pairs), `{mission}`: "
        f"{settings} weight settings, {distinct} distinct routes, {verified} flown and verified, "
        f"{len(front)} non-dominated "
        f"(expected fatalities {_sci(min(x['expected_fatalities'] for x in f))} … "
        f"{_sci(max(x['expected_fatalities'] for x in f))}, link reliability {span('link_reliability', '.4g')}, "
        f"{span('handovers', 'd')} handovers, {span('length_m', ',.0f')} m)"
    )
    print(f"the sweep took {seconds:.0f} s here", file=sys.stderr)
    return {"budget": budget, "front": text}


def rewrite(page: str, passages: dict[str, str]) -> str:
    """``page`` with the text between each pair of markers replaced."""
    for name, text in passages.items():
        pattern = re.compile(rf"(<!-- pareto-numbers:{name} -->)(.*?)(<!-- /pareto-numbers:{name} -->)", re.DOTALL)
        if not pattern.search(page):
            raise SystemExit(f"{PAGE}: no markers <!-- pareto-numbers:{name} --> … <!-- /pareto-numbers:{name} -->")
        page = pattern.sub(lambda m, t=text: m.group(1) + t + m.group(3), page)
    return page


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("area", nargs="?", type=Path, default=ROOT / "pipeline" / "areas" / "helsinki-real-risk.toml")
    ap.add_argument("--mission", default="kamppi-to-kaisaniemi")
    ap.add_argument("--check", action="store_true", help="exit 1 when the page's numbers differ from the run's")
    args = ap.parse_args(argv)
    passages = numbers(args.area, args.mission)
    old = PAGE.read_text(encoding="utf-8")
    new = rewrite(old, passages)
    for name, text in passages.items():
        print(f"{name}: {text}")
    if args.check:
        return 0 if new == old else 1
    PAGE.write_text(new, encoding="utf-8")
    return 0


if __name__ == "__main__":
    sys.exit(main())
