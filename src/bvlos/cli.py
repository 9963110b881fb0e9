"""The ``bvlos`` command line, a thin layer over :func:`bvlos.plan_area` and :func:`bvlos.write_outputs`.

``bvlos [-v|-q] route AREA_FILE [--out DIR] [-v|-q]``. Exit status: 0 when every mission has a route, 1 when
some have none (outputs still written), 2 on bad input (one line on stderr, nothing written).

``bvlos pareto AREA_FILE --mission NAME [--out DIR]``: the route outputs, plus ``pareto_<mission>.geojson``, the
non-dominated routes of the mission over (expected fatalities, link reliability, handovers, length) found by
sweeping the objective weights. Exit status 0 with a front, 1 when the mission has no route, 2 on bad input.

``bvlos [-v|-q] verify AREA_FILE ROUTES...``: 0 when every flown line of the files holds, 1 with one line per
violation on stdout, 2 on a bad area or file.

``bvlos info AREA_FILE``: what planning the area will take (pairs, peak memory, time), from the area file and its
tower sources only; 0, or 2 on a bad area.
"""

from __future__ import annotations

import logging
import sys
import time
import warnings
from collections.abc import Callable
from pathlib import Path
from typing import Any

import click

from bvlos import __version__
from bvlos.errors import BvlosError, DataWarning, NoRouteError
from bvlos.export.outputs import write_outputs
from bvlos.export.pareto import write_pareto
from bvlos.io.area import read_area
from bvlos.pipeline.area_plan import AreaPlan, plan_area
from bvlos.pipeline.estimate import parse_memory
from bvlos.pipeline.pareto import mission_result, pareto_front
from bvlos.pipeline.verification import read_flown_lines, verification_context, verify_lines

log = logging.getLogger("bvlos")

#: Exit status of bad input, as argparse and click use for a bad command line.
EXIT_INPUT = 2


def _log_warning(message: Warning | str, category: type[Warning], *args: object, **kwargs: object) -> None:
    """Recoverable data problems (:class:`~bvlos.errors.DataWarning` and others) as one log line each."""
    log.warning("%s", message)


def _set_verbosity(ctx: click.Context, param: click.Parameter, value: int) -> int:
    """``-v``/``-q`` on the group or on a subcommand add up; the last word wins when both are given."""
    if value:
        obj = ctx.find_root().ensure_object(dict)
        obj[param.name] = obj.get(param.name, 0) + value
    return value


def verbosity_options(f: Callable[..., Any]) -> Callable[..., Any]:
    """``-v/--verbose`` and ``-q/--quiet``, defined once and accepted before or after the subcommand."""
    f = click.option(
        "-q", "--quiet", count=True, expose_value=False, callback=_set_verbosity, help="Only the error line."
    )(f)
    return click.option(
        "-v", "--verbose", count=True, expose_value=False, callback=_set_verbosity, help="Log every stage."
    )(f)


def _configure_logging(ctx: click.Context) -> None:
    obj = ctx.find_root().ensure_object(dict)
    verbose, quiet = obj.get("verbose", 0), obj.get("quiet", 0)
    if verbose and quiet:
        raise click.UsageError("-v/--verbose and -q/--quiet are mutually exclusive")
    level = logging.ERROR if quiet else (logging.DEBUG if verbose else logging.INFO)
    logging.basicConfig(format="%(levelname)s %(name)s: %(message)s", stream=sys.stderr)
    log.setLevel(level)
    # other libraries (rasterio, pyogrio, GDAL through them) log their warnings at the default level; under -q
    # nothing but bvlos's own error line may reach stderr
    logging.getLogger().setLevel(logging.CRITICAL if quiet else logging.WARNING)


def _report(plan: AreaPlan) -> None:
    for r in plan.results:
        if r.status == "ok" and r.route is not None:
            click.echo(
                f"mission '{r.mission.name}': ok, dependability {r.route.dependability:.6g}, "
                f"{len(r.route.cells)} cells, {r.route.handovers} handover(s)"
            )
        else:
            click.echo(f"mission '{r.mission.name}': {r.status.replace('_', ' ')}: {r.reason}")


@click.group(context_settings={"help_option_names": ["-h", "--help"]})
@click.version_option(__version__, prog_name="bvlos")
@verbosity_options
def cli() -> None:
    """Plan BVLoS drone routes of maximum dependability from real maps."""


@cli.command()
@click.argument("area_file", type=click.Path(path_type=Path))
@click.option("--out", type=click.Path(path_type=Path), help="Output folder (default build/<name>/).")
@click.option(
    "--max-memory",
    "max_memory",
    metavar="SIZE",
    help="Refuse a plan estimated to need more memory than SIZE (e.g. 4G, 512M); default: the available memory.",
)
@verbosity_options
@click.pass_context
def route(ctx: click.Context, area_file: Path, out: Path | None, max_memory: str | None) -> int:
    """Plan every mission of AREA_FILE (TOML, e.g. pipeline/areas/helsinki.toml) and write the outputs."""
    _configure_logging(ctx)
    t0 = time.perf_counter()
    limit = None
    if max_memory is not None:
        try:
            limit = parse_memory(max_memory)
        except BvlosError as exc:
            raise click.BadParameter(str(exc), param_hint="--max-memory") from None
    plan = plan_area(area_file, max_memory_bytes=limit)
    out = out if out is not None else Path("build") / plan.area.name
    write_outputs(plan, out)
    _report(plan)
    log.info("wrote %s in %.1f s", out, time.perf_counter() - t0)
    return 0 if plan.all_routed else 1


@cli.command()
@click.argument("area_file", type=click.Path(path_type=Path))
@click.option("--mission", "mission", required=True, help="Name of the mission of AREA_FILE.")
@click.option("--out", type=click.Path(path_type=Path), help="Output folder (default build/<name>/).")
@verbosity_options
@click.pass_context
def pareto(ctx: click.Context, area_file: Path, mission: str, out: Path | None) -> int:
    """Non-dominated routes of one mission over (expected fatalities, link reliability, handovers, length)."""
    _configure_logging(ctx)
    t0 = time.perf_counter()
    plan = plan_area(area_file)
    mission_result(plan, mission)  # an unknown name is bad input, before anything is written
    out = out if out is not None else Path("build") / plan.area.name
    try:
        front = pareto_front(plan, mission)
    except NoRouteError as exc:
        write_outputs(plan, out)
        click.echo(f"mission '{mission}': no route: {exc}")
        return 1
    write_outputs(plan, out)
    path = write_pareto(out, plan, mission, front)
    for i, item in enumerate(front):
        f = item.factors
        click.echo(
            f"{i}: expected fatalities {f['expected_fatalities']:.3g}, link reliability {f['link_reliability']:.6g}, "
            f"{f['handovers']} handover(s), {f['length_m']:.0f} m ({len(item.weights)} weight setting(s))"
        )
    log.info("wrote %s (%d routes) in %.1f s", path, len(front), time.perf_counter() - t0)
    return 0


@cli.command()
@click.argument("area_file", type=click.Path(path_type=Path))
@click.argument("routes", nargs=-1, required=True, type=click.Path(path_type=Path))
@verbosity_options
@click.pass_context
def verify(ctx: click.Context, area_file: Path, routes: tuple[Path, ...]) -> int:
    """Check the flown lines of ROUTES (routes.geojson, .plan or .waypoints files) against AREA_FILE's original
    vector inputs: obstacles with both clearances, no-fly zones, altitude bounds, coverage, endurance, and for
    routes.geojson the reported dependabilities."""
    _configure_logging(ctx)
    area = read_area(area_file)
    lines = {path: read_flown_lines(path, area.grid) for path in routes}  # every file read before the layers
    context = verification_context(area)
    failed = False
    for path, file_lines in lines.items():
        violations = verify_lines(context, file_lines)
        for v in violations:
            click.echo(f"{path}: {v.what}: {v}")
        if violations:
            failed = True
        else:
            click.echo(f"{path}: {len(file_lines)} line(s), all hold")
    return 1 if failed else 0


@cli.command()
@click.argument("area_file", type=click.Path(path_type=Path))
@verbosity_options
@click.pass_context
def info(ctx: click.Context, area_file: Path) -> int:
    """Estimate the pairs, peak memory and time of planning AREA_FILE, without planning it (reads the area file
    and its tower sources only)."""
    from bvlos.pipeline.info import area_estimate

    _configure_logging(ctx)
    for line in area_estimate(area_file).lines():
        click.echo(line)
    return 0


def main(argv: list[str] | None = None) -> int:
    """Run the command line; returns the exit status (0 ok, 1 some missions without a route or some lines that fail
    verification, 2 bad input)."""
    try:
        with warnings.catch_warnings():
            # recoverable data problems are logged and counted, never raised, whatever the caller's filters
            warnings.simplefilter("always", DataWarning)
            warnings.showwarning = _log_warning
            status = cli.main(args=argv, prog_name="bvlos", standalone_mode=False)
            return int(status or 0)
    except click.exceptions.Exit as exc:  # --help, --version
        return int(exc.exit_code)
    except click.ClickException as exc:
        exc.show()
        return EXIT_INPUT
    except click.exceptions.Abort:
        print("bvlos: interrupted", file=sys.stderr)
        return 130
    except BvlosError as exc:
        print(f"bvlos: error: {exc}", file=sys.stderr)
        return EXIT_INPUT
    except KeyboardInterrupt:
        print("bvlos: interrupted", file=sys.stderr)
        return 130


if __name__ == "__main__":
    sys.exit(main())
