"""bvlos: plan BVLoS drone flights of maximum dependability from real maps.

The pipeline turns map data into a 3D grid of cubes with four aligned layers (obstacles,
no-fly zones, wireless infrastructure, ground risk), builds the dependability graph of
Betti Sorbelli et al. and finds the route of maximum dependability with Dijkstra.

The common calls live in the package namespace::

    import bvlos

    plan = bvlos.plan_area("pipeline/areas/helsinki.toml")
    for result in plan.results:
        print(result.mission.name, result.status, result.route and result.route.dependability)
    bvlos.write_outputs(plan, "build/helsinki")
"""

from __future__ import annotations

import importlib
import logging
from typing import TYPE_CHECKING, Any

from bvlos._version import __version__

logging.getLogger(__name__).addHandler(logging.NullHandler())

#: Where each name of the face lives; imported on first use, so ``import bvlos`` (and any light
#: submodule such as `bvlos.export.outdir`) stays cheap.
_FACE = {
    "Area": "bvlos.config.area",
    "AreaLayers": "bvlos.workflow.area_plan",
    "AreaPlan": "bvlos.workflow.area_plan",
    "BatchResult": "bvlos.workflow.outcomes",
    "BvlosError": "bvlos.errors",
    "Coverage": "bvlos.workflow.area_plan",
    "DataWarning": "bvlos.errors",
    "DependabilityGraph": "bvlos.plan.graph",
    "Drone": "bvlos.config.drones",
    "DRONE_PRESETS": "bvlos.config.drones",
    "DroneProfile": "bvlos.config.parameters",
    "GeometryRepairedWarning": "bvlos.errors",
    "Grid": "bvlos.grid",
    "Handover": "bvlos.config.parameters",
    "InputError": "bvlos.errors",
    "Inputs": "bvlos.workflow.inputs",
    "Layers": "bvlos.ingest.layers",
    "Mission": "bvlos.config.area",
    "MissionResult": "bvlos.plan.results",
    "NoRouteError": "bvlos.errors",
    "Objective": "bvlos.config.parameters",
    "PhysicalLink": "bvlos.config.parameters",
    "Planning": "bvlos.workflow.area_plan",
    "RiskSettings": "bvlos.config.risk",
    "Route": "bvlos.plan.route",
    "RowsDroppedWarning": "bvlos.errors",
    "StageCache": "bvlos.workflow.cache",
    "VerticalReferenceWarning": "bvlos.errors",
    "FenceWarning": "bvlos.errors",
    "Violation": "bvlos.plan.verify",
    "build_area_graph": "bvlos.workflow.missions",
    "build_area_layers": "bvlos.workflow.area_plan",
    "build_graph": "bvlos.plan.graph",
    "build_layers": "bvlos.workflow.layers",
    "build_towers": "bvlos.workflow.layers",
    "pareto_front": "bvlos.workflow.pareto",
    "plan_area": "bvlos.workflow.area_plan",
    "plan_batch": "bvlos.workflow.batch",
    "plan_region": "bvlos.workflow.corridor",
    "CorridorPlan": "bvlos.workflow.corridor",
    "write_region_outputs": "bvlos.export.corridors",
    "read_area": "bvlos.io.area",
    "read_inputs": "bvlos.workflow.inputs",
    "read_terrain": "bvlos.workflow.terrain",
    "Terrain": "bvlos.ingest.terrain",
    "solve_route": "bvlos.plan.route",
    "verification_context": "bvlos.workflow.verify",
    "verify_file": "bvlos.workflow.verify",
    "write_layers": "bvlos.export.outputs",
    "write_outputs": "bvlos.export.outputs",
}

if TYPE_CHECKING:
    from bvlos.config.area import Area, Mission
    from bvlos.config.drones import DRONE_PRESETS, Drone
    from bvlos.config.parameters import DroneProfile, Handover, Objective, PhysicalLink
    from bvlos.config.risk import RiskSettings
    from bvlos.errors import (
        BvlosError,
        DataWarning,
        FenceWarning,
        GeometryRepairedWarning,
        InputError,
        NoRouteError,
        RowsDroppedWarning,
        VerticalReferenceWarning,
    )
    from bvlos.export.corridors import write_region_outputs
    from bvlos.export.outputs import write_layers, write_outputs
    from bvlos.grid import Grid
    from bvlos.ingest.layers import Layers
    from bvlos.ingest.terrain import Terrain
    from bvlos.io.area import read_area
    from bvlos.plan.graph import DependabilityGraph, build_graph
    from bvlos.plan.results import MissionResult
    from bvlos.plan.route import Route, solve_route
    from bvlos.plan.verify import Violation
    from bvlos.workflow.area_plan import AreaLayers, AreaPlan, Coverage, Planning, build_area_layers, plan_area
    from bvlos.workflow.batch import plan_batch
    from bvlos.workflow.cache import StageCache
    from bvlos.workflow.corridor import CorridorPlan, plan_region
    from bvlos.workflow.inputs import Inputs, read_inputs
    from bvlos.workflow.layers import build_layers, build_towers
    from bvlos.workflow.missions import build_area_graph
    from bvlos.workflow.outcomes import BatchResult
    from bvlos.workflow.pareto import pareto_front
    from bvlos.workflow.terrain import read_terrain
    from bvlos.workflow.verify import verification_context, verify_file


def __getattr__(name: str) -> Any:
    module = _FACE.get(name)
    if module is None:
        raise AttributeError(f"module 'bvlos' has no attribute {name!r}")
    value = getattr(importlib.import_module(module), name)
    globals()[name] = value
    return value


def __dir__() -> list[str]:
    return sorted({*globals(), *_FACE})


__all__ = [
    "Area",
    "AreaLayers",
    "AreaPlan",
    "BatchResult",
    "BvlosError",
    "Coverage",
    "DataWarning",
    "DRONE_PRESETS",
    "DependabilityGraph",
    "Drone",
    "DroneProfile",
    "FenceWarning",
    "GeometryRepairedWarning",
    "Grid",
    "Handover",
    "InputError",
    "Inputs",
    "Layers",
    "Mission",
    "MissionResult",
    "NoRouteError",
    "Objective",
    "PhysicalLink",
    "Planning",
    "RiskSettings",
    "Route",
    "RowsDroppedWarning",
    "StageCache",
    "VerticalReferenceWarning",
    "Violation",
    "__version__",
    "build_area_graph",
    "build_area_layers",
    "build_graph",
    "build_layers",
    "build_towers",
    "pareto_front",
    "plan_area",
    "plan_batch",
    "plan_region",
    "CorridorPlan",
    "write_region_outputs",
    "read_area",
    "read_inputs",
    "read_terrain",
    "Terrain",
    "solve_route",
    "verification_context",
    "verify_file",
    "write_layers",
    "write_outputs",
]
