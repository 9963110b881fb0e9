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

import logging

__version__ = "0.1.0"

logging.getLogger(__name__).addHandler(logging.NullHandler())

from bvlos.config.area import Area, Mission  # noqa: E402
from bvlos.config.parameters import DroneProfile, Handover, Objective, PhysicalLink  # noqa: E402
from bvlos.errors import (  # noqa: E402
    BvlosError,
    DataWarning,
    GeometryRepairedWarning,
    InputError,
    NoRouteError,
    RowsDroppedWarning,
    VerticalReferenceWarning,
)
from bvlos.export.outputs import write_layers, write_outputs  # noqa: E402
from bvlos.grid import Grid  # noqa: E402
from bvlos.io.area import read_area  # noqa: E402
from bvlos.pipeline.area_plan import AreaPlan, Coverage, plan_area  # noqa: E402
from bvlos.pipeline.inputs import Inputs, read_inputs  # noqa: E402
from bvlos.pipeline.layers import Layers, build_layers, build_towers  # noqa: E402
from bvlos.pipeline.missions import MissionResult, build_area_graph  # noqa: E402
from bvlos.plan.graph import DependabilityGraph, build_graph  # noqa: E402
from bvlos.plan.route import Route, solve_route  # noqa: E402

__all__ = [
    "Area",
    "AreaPlan",
    "BvlosError",
    "Coverage",
    "DataWarning",
    "DependabilityGraph",
    "DroneProfile",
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
    "Route",
    "RowsDroppedWarning",
    "VerticalReferenceWarning",
    "__version__",
    "build_area_graph",
    "build_graph",
    "build_layers",
    "build_towers",
    "plan_area",
    "read_area",
    "read_inputs",
    "solve_route",
    "write_layers",
    "write_outputs",
]
