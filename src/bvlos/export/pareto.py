"""The Pareto front of a mission as one GeoJSON FeatureCollection (``pareto_<mission>.geojson``), and the flight
plans of chosen routes of it (``pareto_plans/<mission>-<K>.plan`` and ``.waypoints``, ``bvlos pareto --export K``)."""

from __future__ import annotations

import json
import os
from collections.abc import Sequence
from dataclasses import asdict, replace
from pathlib import Path
from typing import Any

from bvlos.errors import InputError
from bvlos.export.geojson import route_feature
from bvlos.export.groundcontrol import fence_zones, write_ground_control
from bvlos.export.outdir import safe_file_stem
from bvlos.workflow.area_plan import AreaPlan
from bvlos.workflow.pareto import FACTORS, ParetoRoute, mission_result


def pareto_geojson(plan: AreaPlan, mission: str, front: list[ParetoRoute]) -> dict[str, Any]:
    """One Feature per route of the front, as in ``routes.geojson``, plus its factors and weights.

    Properties added to those of a route: ``rank`` (0 = fewest expected fatalities), the four factors of the
    front (``expected_fatalities``, ``link_reliability``, ``handovers``, ``length_m``: the link reliability and
    handovers of the cell path, as ``routes.geojson`` names them; the flown line's are ``flown_*``) and
    ``max_fatality_rate_per_hour`` as [`bvlos.workflow.pareto.route_factors`][bvlos.workflow.pareto.route_factors] gives
    them, ``weights`` (every ``{ground_safeness, link_reliability, handover, distance_per_km, climb_per_100m}`` setting
    of the sweep that found the route); the collection's ``factors`` name the four and whether each is minimised.
    """
    mission_result(plan, mission)  # the name exists
    features = []
    for rank, item in enumerate(front):
        feature = route_feature(item.result, plan.grid, plan.towers, plan.area.drone)
        feature["properties"].update(
            rank=rank,
            **{k: item.factors[k] for k, _ in FACTORS},
            max_fatality_rate_per_hour=item.factors["max_fatality_rate_per_hour"],
            weights=[asdict(w) for w in item.weights],
        )
        features.append(feature)
    return {
        "type": "FeatureCollection",
        "mission": mission,
        "factors": [{"name": name, "minimise": low} for name, low in FACTORS],
        "features": features,
    }


def pareto_file_name(mission: str) -> str:
    """``pareto_<mission>.geojson``, the mission's name as [`safe_file_stem`][bvlos.export.outdir.safe_file_stem]
    makes it."""
    return f"pareto_{safe_file_stem(mission)}.geojson"


def write_pareto(out_dir: Path, plan: AreaPlan, mission: str, front: list[ParetoRoute]) -> Path:
    """Write ``pareto_<mission>.geojson`` into ``out_dir`` (atomically: a temporary file renamed); its path."""
    path = Path(out_dir) / pareto_file_name(mission)
    tmp = path.with_name(f".{path.name}.tmp")
    tmp.write_text(json.dumps(pareto_geojson(plan, mission, front), indent=1, allow_nan=False) + "\n", "utf-8")
    os.replace(tmp, path)
    return path


#: The folder of the front's exported plans, in the run's folder.
PLANS_FOLDER = "pareto_plans"


def check_export(mission: str, front: Sequence[ParetoRoute], ranks: Sequence[int]) -> None:
    """InputError (one line) when a rank of ``--export`` is not a route of the front."""
    for k in ranks:
        if not 0 <= k < len(front):
            raise InputError(
                f"--export {k}: the front of mission '{mission}' has {len(front)} route(s), ranks 0..{len(front) - 1}; "
                "pick one of them"
            )


def write_front_plans(out_dir: Path, plan: AreaPlan, mission: str, front: Sequence[ParetoRoute],
                      ranks: Sequence[int]) -> list[Path]:  # fmt: skip
    """Write the flight plans of the front's routes ``ranks`` into ``out_dir/pareto_plans/``: for rank K
    ``<mission>-<K>.plan`` (QGroundControl) and ``<mission>-<K>.waypoints`` (MAVLink WPL 110), as ``plans/`` holds
    the plan's routes ([`write_ground_control`][bvlos.export.groundcontrol.write_ground_control]: the same fence,
    take-off and landing), and ``routes.kml`` of them; the ``.plan`` files written."""
    check_export(mission, front, ranks)
    if not ranks:
        return []
    area, grid, flight = plan.area, plan.grid, plan.area.flight
    results = [
        replace(front[k].result, mission=replace(front[k].result.mission, name=f"{mission}-{k}"))
        for k in dict.fromkeys(ranks)
    ]
    zones = fence_zones(plan.inputs.zones, grid, zone_buffer_m=flight.zone_buffer_m, margin_m=flight.fence_margin_m)
    braking = area.aircraft.braking_distance_m if flight.operational else 0.0
    folder = Path(out_dir) / PLANS_FOLDER
    write_ground_control(folder, results, grid, area.drone, flight, zones, braking)
    return sorted(folder.glob("*.plan"))
