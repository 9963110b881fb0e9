"""The Maximum Path Dependability Problem ([model §6][model-mpdp]): Dijkstra on -ln weights from ``v_s``."""

from __future__ import annotations

import logging
from dataclasses import dataclass, field

import numpy as np
from numpy.typing import NDArray
from scipy.sparse.csgraph import dijkstra

from bvlos.errors import InputError, NoRouteError
from bvlos.plan.graph import DependabilityGraph

log = logging.getLogger(__name__)


@dataclass(frozen=True)
class Route:
    """An optimal route through the dependability graph.

    Attributes
    ----------
    cells
        int64 (k, 3): (x, y, z) of the visited cells in order, start first, goal last.
    towers
        int64 (k,): index of the tower whose link was counted on entering each cell; for the
        start cell, the tower of the first attachment.
    dependability
        product of the probabilities of every edge, the first attachment's P_HSR included.
    cost
        ``-ln dependability`` (Σ -ln P over the edges).
    weighted_cost
        Σ of the objective-weighted edge weights, the quantity Dijkstra minimised.
    ground_safeness, link_reliability, handover_success
        the products of each factor along the route.
    handovers
        tower changes after the first attachment.
    """

    cells: NDArray[np.int64]
    towers: NDArray[np.int64]
    dependability: float
    cost: float
    weighted_cost: float
    ground_safeness: float
    link_reliability: float
    handover_success: float
    handovers: int
    vertices: NDArray[np.int64] = field(repr=False)


def solve_route(graph: DependabilityGraph, start_flat: int, goal_flat: int) -> Route:
    """Route of maximum dependability from cell ``start_flat`` to cell ``goal_flat``.

    Both are flat cell indices ``(z-1)·m·n + y·n + x``.

    Raises
    ------
    InputError
        when start and goal are the same cell.
    NoRouteError
        when the start or goal sees no tower, or no path joins them.
    """
    if start_flat == goal_flat:
        raise InputError("start and goal are the same cell; a route needs two different cells")
    s = graph.cell_vertex(start_flat)
    g = graph.cell_vertex(goal_flat)
    if s is None:
        raise NoRouteError("no tower is visible from the start cell")
    if g is None:
        raise NoRouteError("no tower is visible from the goal cell")
    dist, pred = dijkstra(graph.matrix, directed=True, indices=s, return_predecessors=True)
    if not np.isfinite(dist[g]):
        raise NoRouteError("no path of free cells with tower coverage joins the start and the goal")
    path = [g]
    while path[-1] != s:
        path.append(int(pred[path[-1]]))
    vertices = np.asarray(path[::-1], dtype=np.int64)
    return route_from_vertices(graph, vertices, weighted_cost=float(dist[g]))


def route_from_vertices(graph: DependabilityGraph, vertices: NDArray[np.int64], weighted_cost: float = np.nan) -> Route:
    """Explain a vertex path: visited cells, serving towers and the three factor products."""
    c = graph.n_cells
    v = np.asarray(vertices, dtype=np.int64)
    a, b = v[:-1], v[1:]
    up = (a < c) & (b >= c)  # attach / hand over
    move = (a >= c) & (b >= c)  # inter-edge
    hsr = graph.handover_success[b[up] - c]
    dest = b[move] - c
    link = graph.link[dest]
    safe = graph.safeness[graph.pair_cell_vertex[dest]]
    # cells: the start, then each inter-edge's destination
    first_pair = b[up][0] - c if up.any() else None
    cell_vertices = np.concatenate([[v[0]], graph.pair_cell_vertex[dest]]).astype(np.int64)
    towers = np.concatenate(
        [[graph.pair_tower[first_pair]] if first_pair is not None else [-1], graph.pair_tower[dest]]
    ).astype(np.int64)
    if v.size == 1:  # start == goal
        cell_vertices, towers = v.copy(), np.array([-1], dtype=np.int64)
    p_gs, p_lr, p_hsr = float(np.prod(safe)), float(np.prod(link)), float(np.prod(hsr))
    probability = p_gs * p_lr * p_hsr
    cost = float(-np.log(safe).sum() - np.log(link).sum() - np.log(hsr).sum())
    return Route(
        cells=graph.cell_xyz(cell_vertices),
        towers=towers,
        dependability=probability,
        cost=cost,
        weighted_cost=weighted_cost,
        ground_safeness=p_gs,
        link_reliability=p_lr,
        handover_success=p_hsr,
        handovers=max(int(up.sum()) - 1, 0),
        vertices=v,
    )
