"""Cruise legs over terrain: straight in absolute altitude, as an autopilot flies them ([model §9][model-flight]).

Over terrain a cube's altitude is measured from its column's ground ``g`` (metres AMSL, the highest terrain of the
cell): the waypoint at ``(u, v, w)`` in cube units flies at ``g(u, v) + w·ℓ`` AMSL. Between two waypoints the
drone holds a straight line in AMSL, which in cube units bends wherever the ground under it steps: a leg that is
valid as a straight line of cubes may dip into a cube below or rise into one above.
[`amsl_leg_valid`][bvlos.plan.terrainline.amsl_leg_valid] tests the line the drone flies, sampled every
[`SAMPLES_PER_CELL`][bvlos.plan.terrainline.SAMPLES_PER_CELL]-th of a cell and at both ends, against the cubes it is
in and the minimum altitude above each column's ground;
[`follow_terrain`][bvlos.plan.terrainline.follow_terrain] replaces each leg that fails by the cell path it
shortcut, each move of it that still fails by a step (climb in the lower column first, or descend in it last), and
pulls the strings of the replaced stretch again with the same test.

Units: points in cube units ``(u, v, w)`` as [`bvlos.plan.smoothing`][bvlos.plan.smoothing] has them (``u = x + ½`` at
a cell centre, ``w = z``); ``ground`` float64 (m, n) metres; ``cell_size`` ℓ in metres.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

from bvlos.plan.smoothing import cell_centres, cube_of

#: Samples per cell of horizontal run along a leg when it is tested (and at its ends).
SAMPLES_PER_CELL = 8


def _columns(p: NDArray[np.float64], shape: tuple[int, int]) -> tuple[NDArray[np.intp], NDArray[np.intp]]:
    m, n = shape
    x = np.clip(np.floor(p[..., 0]), 0, n - 1).astype(np.intp)
    y = np.clip(np.floor(p[..., 1]), 0, m - 1).astype(np.intp)
    return x, y


def point_amsl(points: NDArray[np.float64], ground: NDArray[np.float64], cell_size: float) -> NDArray[np.float64]:
    """float64 (k,): the AMSL altitude of points in cube units: their column's ground plus ``w·ℓ``."""
    p = np.asarray(points, dtype=float).reshape(-1, 3)
    x, y = _columns(p, ground.shape)
    return ground[y, x] + p[:, 2] * cell_size


def amsl_leg_valid(
    p0: NDArray[np.float64],
    p1: NDArray[np.float64],
    ground: NDArray[np.float64],
    allowed: NDArray[np.bool_],
    cell_size: float,
    min_w: float = 0.0,
) -> bool:
    """Whether the straight AMSL line from ``p0`` to ``p1`` (cube units) stays in ``allowed`` cubes (bool (h, m, n))
    and at least ``min_w`` cube heights above the ground of every column under it."""
    a0, a1 = point_amsl(np.stack([p0, p1]), ground, cell_size)
    run = float(np.hypot(p1[0] - p0[0], p1[1] - p0[1]))
    steps = max(2, int(np.ceil(run * SAMPLES_PER_CELL)) + 1)
    t = np.linspace(0.0, 1.0, steps)
    uv = p0[None, :2] + t[:, None] * (p1[None, :2] - p0[None, :2])
    x, y = _columns(uv, ground.shape)
    w = (a0 + t * (a1 - a0) - ground[y, x]) / cell_size
    if (w < min_w - 1e-9).any():
        return False
    h, m, n = allowed.shape
    inside = (uv[:, 0] >= 0) & (uv[:, 0] < n) & (uv[:, 1] >= 0) & (uv[:, 1] < m)
    z = np.floor(w + 0.5).astype(np.int64)
    if not inside.all() or (z < 1).any() or (z > h).any():
        return False
    return bool(allowed[z - 1, y, x].all())


def touched_cubes(
    vertices: NDArray[np.float64], ground: NDArray[np.float64], cell_size: float
) -> tuple[NDArray[np.int64], NDArray[np.float64], NDArray[np.int64], NDArray[np.float64]]:
    """The cubes the straight AMSL legs between ``vertices`` (cube units, (j, 3)) fly through, for
    [`bvlos.plan.smoothing.line_cost`][bvlos.plan.smoothing.line_cost]: each leg cut into pieces of
    1/[`SAMPLES_PER_CELL`][bvlos.plan.terrainline.SAMPLES_PER_CELL] cell of run (at least one), each piece in the cube
    of its middle with its 3D length as flown (cube units); consecutive pieces in one cube merged. Returns (cubes
    (K, 3) as (x, y, z), lengths (K,), leg of each (K,), where on the leg it starts (K,), 0-1)."""
    v = np.asarray(vertices, dtype=float)
    amsl = point_amsl(v, ground, cell_size)
    cubes, lengths, legs, starts = [], [], [], []
    for i in range(len(v) - 1):
        run = float(np.hypot(v[i + 1, 0] - v[i, 0], v[i + 1, 1] - v[i, 1]))
        t = np.linspace(0.0, 1.0, max(1, int(np.ceil(run * SAMPLES_PER_CELL))) + 1)
        mid = (t[:-1] + t[1:]) / 2
        uv = v[i, :2] + mid[:, None] * (v[i + 1, :2] - v[i, :2])
        x, y = _columns(uv, ground.shape)
        w = (amsl[i] + mid * (amsl[i + 1] - amsl[i]) - ground[y, x]) / cell_size
        piece = np.diff(t) * np.hypot(run, (amsl[i + 1] - amsl[i]) / cell_size)
        cubes.append(np.column_stack([x, y, np.floor(w + 0.5)]).astype(np.int64))
        lengths.append(piece)
        legs.append(np.full(len(mid), i, dtype=np.int64))
        starts.append(t[:-1])
    c, ln, lg, st = (np.concatenate(a) for a in (cubes, lengths, legs, starts))
    new = np.concatenate([[True], (c[1:] != c[:-1]).any(axis=1)])
    run_id = np.cumsum(new) - 1
    first = np.flatnonzero(new)
    lengths_out = np.bincount(run_id, weights=ln).astype(np.float64)
    return c[first].astype(np.int64), lengths_out, lg[first].astype(np.int64), st[first].astype(np.float64)


def _step(p0: NDArray[np.float64], p1: NDArray[np.float64], ground: NDArray[np.float64], ell: float) -> list:
    """The move ``p0 -> p1`` as a step: climb in ``p0``'s column to ``p1``'s altitude first when it is higher, else
    fly level to over ``p1`` and descend there last. Returns the points after ``p0``."""
    a0, a1 = point_amsl(np.stack([p0, p1]), ground, ell)
    if a1 > a0:
        x, y = _columns(p0[None], ground.shape)
        corner = np.array([p0[0], p0[1], (a1 - ground[y[0], x[0]]) / ell])
    else:
        x, y = _columns(p1[None], ground.shape)
        corner = np.array([p1[0], p1[1], (a0 - ground[y[0], x[0]]) / ell])
    return [corner, p1]


def _pull(points: list, valid) -> list:
    """Greedy string pulling: from each kept point, the farthest later point the leg to which is ``valid``."""
    out = [points[0]]
    i = 0
    while i < len(points) - 1:
        j = len(points) - 1
        while j > i + 1 and not valid(points[i], points[j]):
            j -= 1
        out.append(points[j])
        i = j
    return out


def follow_terrain(
    waypoints: NDArray[np.float64],
    cells: NDArray[np.int64],
    ground: NDArray[np.float64],
    allowed: NDArray[np.bool_],
    cell_size: float,
    min_w: float = 0.0,
) -> NDArray[np.float64]:
    """Cruise waypoints (cube units, (j, 3)) whose straight AMSL legs stay in ``allowed`` cubes over ``ground``.

    ``cells``: int64 (k, 3) the cell path the waypoints were made from (each waypoint a centre of one of its cells, in
    order). Legs that pass are kept; a leg that fails is replaced by the centres of the cells between its ends, with
    a step ([`_step`][bvlos.plan.terrainline]) for each move that fails, and that stretch is string-pulled again. A
    leg that no step can make valid stays (verification reports it).
    """
    wp = np.asarray(waypoints, dtype=float).reshape(-1, 3)

    def valid(a, b):
        return amsl_leg_valid(a, b, ground, allowed, cell_size, min_w)

    centres = cell_centres(cells)
    index = _indices(wp, cells)
    out = [wp[0]]
    for i in range(len(wp) - 1):
        if valid(wp[i], wp[i + 1]):
            out.append(wp[i + 1])
            continue
        stretch = [wp[i]]
        for c in centres[index[i] + 1 : index[i + 1] + 1]:
            prev = stretch[-1]
            stretch += [c] if valid(prev, c) else _step(prev, c, ground, cell_size)
        stretch[-1] = wp[i + 1]
        out += _pull(stretch, valid)[1:]
    return np.array(out)


def _indices(wp: NDArray[np.float64], cells: NDArray[np.int64]) -> NDArray[np.int64]:
    """int64 (j,): the index in ``cells`` of the cell each waypoint is the centre of, increasing."""
    cubes = cube_of(wp)
    out = np.empty(len(wp), dtype=np.int64)
    start = 0
    for i, c in enumerate(cubes):
        hits = np.flatnonzero((cells[start:] == c).all(axis=1))
        out[i] = start + (int(hits[0]) if hits.size else 0)
        start = int(out[i])
    return out
