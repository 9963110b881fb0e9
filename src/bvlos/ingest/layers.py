"""The layers on the box grid as one value: what
[`bvlos.workflow.layers.build_layers`][bvlos.workflow.layers.build_layers] makes of the inputs, and
what the graph, the missions, the risk assessment and the outputs read."""

from __future__ import annotations

from dataclasses import dataclass

import geopandas as gpd
import numpy as np
from numpy.typing import NDArray

from bvlos.grid import Grid
from bvlos.ingest.terrain import Terrain


@dataclass(frozen=True)
class Layers:
    """The layers on the box grid.

    Attributes
    ----------
    obstacles
        float64 (m, n): tallest obstacle top, metres.
    nofly
        bool (h, m, n): cubes in a no-fly zone.
    population
        float32 (m, n): residents per ground cell.
    risk
        float64 (h, m, n): ground risk R per crossing of each cube (P_GS = 1 - R): the paper's ([model §4][model-risk]),
        or with ``[risk]`` that model's expected fatalities per crossing ([`bvlos.workflow.risk`][bvlos.workflow.risk]).
    free
        bool (h, m, n): cubes no layer blocks (cruise: below ``min_level`` nothing is free; with ``[risk]``, nor
        the risk budget).
    clear_obstacles
        float64 (m, n): H of the footprints grown by the horizontal clearance (``obstacles`` when
        it is 0); what blocks cubes, and the take-off and landing columns.
    min_level
        the lowest cruise level (from ``[flight] min_altitude_m``; 1 under the paper preset).
    max_level
        the highest cruise level over flat ground: the highest z with z·ℓ ≤ h·ℓ − ``[flight] ceiling_margin_m``
        (h under the paper preset); the levels above it are not free. Over terrain a cell of relief r loses the
        levels flown above the same limit over its lowest ground, z·ℓ + r.
    obstacle_table
        the obstacles as vectors in the grid's CRS (``height``, ``height_source``, ``min_height`` with
        ``[flight] world_obstacles``, labels): what routes are verified against.
    risk_rate
        float64 (h, m, n): expected fatalities per flight hour over each cube; None without ``[risk]``.
    risk_blocked
        bool (h, m, n): cubes free of obstacles and zones that the risk budget blocks (the fatality rate, and under
        ``max_igrc`` the footprint's reach of ground above it); None without ``[risk]``.
    terrain
        the ground under the grid ([`Terrain`][bvlos.ingest.terrain.Terrain]), None over flat ground. With it, level
        z of ground cell (y, x) is z·ℓ above ``terrain.high[y, x]`` (terrain-following levels), and ``obstacles``
        are tops above that ground.
    obstacle_bottoms
        float64 (m, n): the lowest obstacle bottom, metres (0: from the ground); with ``[flight] world_obstacles`` over
        flat ground, else None (every obstacle from the ground). A cell's obstacles block from it to ``obstacles``.
    timed
        the cubes of the timed zones ([`bvlos.ingest.timedzones.TimedCubes`][bvlos.ingest.timedzones.TimedCubes]:
        zone i of [`timed_zones`][bvlos.ingest.timedzones.timed_zones] blocks ``cubes[indptr[i]:indptr[i+1]]`` while
        it is active; they are not in ``nofly`` and stay ``free``); None without timed zones.
    """

    grid: Grid
    obstacles: NDArray[np.float64]
    nofly: NDArray[np.bool_]
    population: NDArray[np.float32]
    risk: NDArray[np.float64]
    free: NDArray[np.bool_]
    clear_obstacles: NDArray[np.float64] | None = None
    min_level: int = 1
    max_level: int | None = None
    obstacle_table: gpd.GeoDataFrame | None = None
    risk_rate: NDArray[np.float64] | None = None
    risk_blocked: NDArray[np.bool_] | None = None
    terrain: Terrain | None = None
    obstacle_bottoms: NDArray[np.float64] | None = None
    timed: tuple[NDArray[np.int64], NDArray[np.int64]] | None = None

    @property
    def ground(self) -> NDArray[np.float64]:
        """float64 (m, n): the ground each column's levels stand on, metres AMSL (``terrain.high``); zeros over flat
        ground."""
        return np.zeros(self.grid.shape) if self.terrain is None else self.terrain.high
