"""Bidirectional Dijkstra kernels for one start and one goal, on the explicit and the implicit graph.

A forward search from the start and a backward search (along reversed edges) from the goal run in
turn: the side that has settled fewer vertices steps (the forward one on a tie). Every edge
``a -> b`` scanned by either side while the other has reached its far end gives a candidate path of
length ``df[a] + w + db[b]``; ``mu`` is the least candidate, and the search stops once
``top_f + top_b ≥ mu`` (or a heap is empty), whichever side stepped. On a box with the start and the
goal far apart a long mission settles roughly half the vertices a one-way search does.

Why balance the settled vertices rather than the distances (stepping the side whose heap top is
smaller): the cost of a route is mostly its handovers (``-ln 0.5`` each under the physical model,
moves cost 10⁻⁵ to 10⁻³), so a side floods a whole tower's coverage at almost one distance, and one
side's ball of a given radius can hold several times the other's. Measured at 1000 × 1000 × 12
(``pipeline/bench_city.py``): a 2 km mission under the physical model settled 1.5 M vertices instead
of 2.8 M (1.1 s instead of 2.4 s), the box diagonal 37.7 M instead of 35.8 M (about 5 % more
time); under the paper preset both rules settle the same to 2 %.

Tie-break (why both kernels return the same route, as the one-way kernels of
:mod:`bvlos.plan.search` do): the heaps pop in (distance, vertex id) order and predecessors change
only on strict improvement, so both sides settle the same vertices in the same order on either
graph; the candidates evaluated are then the same set, and the kernels keep the least by
(length, forward-side vertex id, backward-side vertex id), which does not depend on the order in
which a vertex's edges are scanned. Both graphs number their vertices in the column order of
:mod:`bvlos.plan.columns` (the explicit one renumbered by :func:`bvlos.plan.search.solve_explicit`).
The implicit kernel inlines its heap pop and tower lookups (as the one-way kernel does).

State: ``state`` int64 (6,) = (forward heap size, backward heap size, forward settled vertices,
meet_a, meet_b, backward settled vertices); ``mu`` float64 (1,). A kernel returns 0 when the
search is over, 1 when the forward heap needs room, 2 when the backward heap does (the driver grows
it and calls again). The route is
``start .. meet_a`` by the forward predecessors, then ``meet_b .. goal`` by the backward ones
(``pb[v]`` is the next vertex toward the goal).
"""

from __future__ import annotations

import numba
import numpy as np

from bvlos.plan.columns import column_deltas
from bvlos.plan.heap import pop, push
from bvlos.plan.labels import distance, label


@numba.njit(cache=True, inline="always")
def _better(cand, a, b, mu, state):
    """Whether candidate (cand, a, b) comes before the best (mu, meet_a, meet_b)."""
    return cand < mu[0] or (cand == mu[0] and (a < state[3] or (a == state[3] and b < state[4])))


@numba.njit(cache=True, inline="always")
def _side(hkf, hkb, state, mu):
    """0: stop; 1: step forward; 2: step backward."""
    if state[0] == 0 or state[1] == 0 or hkf[0] + hkb[0] >= mu[0]:
        return 0
    return 1 if state[2] <= state[5] else 2


@numba.njit(cache=True, nogil=True)
def bidirectional_csr(indptr, indices, data, rindptr, rindices, rdata, df, pf, hkf, hif, db, pb, hkb, hib, state,
                      mu, max_degree):  # fmt: skip
    """Bidirectional Dijkstra over a CSR graph (``r*``: its transpose). Returns 0, 1 or 2 (module docstring)."""
    while True:
        side = _side(hkf, hkb, state, mu)
        if side == 0:
            return 0
        if side == 1:
            if state[0] + max_degree > hkf.size:
                return 1
            du, u = pop(hkf, hif, state[0])
            state[0] -= 1
            if du > df[u]:
                continue
            state[2] += 1
            for e in range(indptr[u], indptr[u + 1]):
                v = indices[e]
                d = du + data[e]
                if d < df[v]:
                    df[v] = d
                    pf[v] = u
                    push(hkf, hif, state[0], d, v)
                    state[0] += 1
                if db[v] < np.inf:
                    cand = d + db[v]
                    if _better(cand, u, v, mu, state):
                        mu[0], state[3], state[4] = cand, u, v
        else:
            if state[1] + max_degree > hkb.size:
                return 2
            du, u = pop(hkb, hib, state[1])
            state[1] -= 1
            if du > db[u]:
                continue
            state[5] += 1
            for e in range(rindptr[u], rindptr[u + 1]):
                x = rindices[e]
                d = du + rdata[e]
                if d < db[x]:
                    db[x] = d
                    pb[x] = u
                    push(hkb, hib, state[1], d, x)
                    state[1] += 1
                if df[x] < np.inf:
                    cand = df[x] + d
                    if _better(cand, x, u, mu, state):
                        mu[0], state[3], state[4] = cand, x, u


@numba.njit(cache=True, nogil=True)
def bidirectional_implicit(
    h, m, n, indptr, tower, pair_cube, w_up, w_move, free, corner_cutting, flight, has_flight, offsets, block_ptr,
    block_offsets, df, pf, hkf, hif, db, pb, hkb, hib, state, mu, max_degree,
):  # fmt: skip
    """Bidirectional Dijkstra on the implicit graph of :func:`bvlos.plan.search.solve_implicit` (its column
    vertex ids, edges and tie-break). ``df``, ``db``: distance labels (:mod:`bvlos.plan.labels`).
    Returns 0, 1 or 2 (module docstring)."""
    n_cubes = h * m * n
    nh = n * h
    delta, block_delta = column_deltas(h, n, offsets, block_offsets)
    while True:
        if state[0] == 0 or state[1] == 0 or hkf[0] + hkb[0] >= mu[0]:  # as _side, inlined
            return 0
        if state[2] <= state[5]:  # the side that has settled fewer vertices steps
            if state[0] + max_degree > hkf.size:
                return 1
            size = state[0]
            du, u = hkf[0], hif[0]  # pop (inlined, as find: a call costs a reference count per array)
            size -= 1
            if size > 0:
                d, v = hkf[size], hif[size]
                i = 0
                while True:
                    c = 4 * i + 1
                    if c >= size:
                        break
                    best, bk, bv = c, hkf[c], hif[c]
                    for c2 in range(c + 1, min(c + 4, size)):
                        k2 = hkf[c2]
                        if k2 < bk or (k2 == bk and hif[c2] < bv):
                            best, bk, bv = c2, k2, hif[c2]
                    if not (bk < d or (bk == d and bv < v)):
                        break
                    hkf[i] = bk
                    hif[i] = bv
                    i = best
                hkf[i] = d
                hif[i] = v
            state[0] = size
            if label(du) < df[u]:
                continue
            state[2] += 1
            if u < n_cubes:  # cell vertex: up-edges to its pairs
                for j in range(indptr[u], indptr[u + 1]):
                    d = du + w_up[j]
                    v = n_cubes + j
                    ld = label(d)
                    if ld > df[v]:
                        df[v] = ld
                        pf[v] = u
                        push(hkf, hif, state[0], d, v)
                        state[0] += 1
                    if d < np.inf and db[v] != 0:
                        cand = d + distance(db[v])
                        if cand < mu[0] or (cand == mu[0] and (u < state[3] or (u == state[3] and v < state[4]))):
                            mu[0], state[3], state[4] = cand, u, v
                continue
            j = u - n_cubes
            f = pair_cube[j]
            t = tower[j]
            r = j - indptr[f]  # t's rank in its cube
            d = du + 0.0  # the down-edge
            ld = label(d)
            if ld > df[f]:
                df[f] = ld
                pf[f] = u
                push(hkf, hif, state[0], d, f)
                state[0] += 1
            if db[f] != 0:
                cand = d + distance(db[f])
                if cand < mu[0] or (cand == mu[0] and (u < state[3] or (u == state[3] and f < state[4]))):
                    mu[0], state[3], state[4] = cand, u, f
            z = f % h
            x = (f // h) % n
            y = f // nh
            for o in range(26):
                xx = x + offsets[o, 2]
                yy = y + offsets[o, 1]
                zz = z + offsets[o, 0]
                if xx < 0 or xx >= n or yy < 0 or yy >= m or zz < 0 or zz >= h:
                    continue
                g = f + delta[o]  # find tower t in cube g's sorted list: first at t's rank r in cube f
                k0 = indptr[g]
                end = indptr[g + 1]
                k = k0 + r
                if k >= end or tower[k] != t:
                    k = k0
                    if end - k0 > 8:
                        hi = end
                        while k < hi:
                            mid = (k + hi) >> 1
                            if tower[mid] < t:
                                k = mid + 1
                            else:
                                hi = mid
                    else:
                        while k < end and tower[k] < t:
                            k += 1
                    if k == end or tower[k] != t:
                        continue
                w = w_move[k]
                if not w < np.inf:
                    continue
                if not corner_cutting:
                    ok = True
                    for b in range(block_ptr[o], block_ptr[o + 1]):
                        if not free[f + block_delta[b]]:
                            ok = False
                            break
                    if not ok:
                        continue
                if has_flight:
                    w = w + flight[o]
                d = du + w
                v = n_cubes + k
                ld = label(d)
                if ld > df[v]:
                    df[v] = ld
                    pf[v] = u
                    push(hkf, hif, state[0], d, v)
                    state[0] += 1
                if db[v] != 0:
                    cand = d + distance(db[v])
                    if cand < mu[0] or (cand == mu[0] and (u < state[3] or (u == state[3] and v < state[4]))):
                        mu[0], state[3], state[4] = cand, u, v
        else:
            if state[1] + max_degree > hkb.size:
                return 2
            size = state[1]
            du, u = hkb[0], hib[0]  # pop (inlined, as find: a call costs a reference count per array)
            size -= 1
            if size > 0:
                d, v = hkb[size], hib[size]
                i = 0
                while True:
                    c = 4 * i + 1
                    if c >= size:
                        break
                    best, bk, bv = c, hkb[c], hib[c]
                    for c2 in range(c + 1, min(c + 4, size)):
                        k2 = hkb[c2]
                        if k2 < bk or (k2 == bk and hib[c2] < bv):
                            best, bk, bv = c2, k2, hib[c2]
                    if not (bk < d or (bk == d and bv < v)):
                        break
                    hkb[i] = bk
                    hib[i] = bv
                    i = best
                hkb[i] = d
                hib[i] = v
            state[1] = size
            if label(du) < db[u]:
                continue
            state[5] += 1
            if u < n_cubes:  # cell vertex: reversed down-edges (weight 0) from its pairs
                for j in range(indptr[u], indptr[u + 1]):
                    d = du + 0.0
                    xv = n_cubes + j
                    ld = label(d)
                    if ld > db[xv]:
                        db[xv] = ld
                        pb[xv] = u
                        push(hkb, hib, state[1], d, xv)
                        state[1] += 1
                    if df[xv] != 0:
                        cand = distance(df[xv]) + d
                        if cand < mu[0] or (cand == mu[0] and (xv < state[3] or (xv == state[3] and u < state[4]))):
                            mu[0], state[3], state[4] = cand, xv, u
                continue
            j = u - n_cubes
            g = pair_cube[j]
            t = tower[j]
            r = j - indptr[g]  # t's rank in its cube
            d = du + w_up[j]  # the reversed up-edge from cell g
            ld = label(d)
            if ld > db[g]:
                db[g] = ld
                pb[g] = u
                push(hkb, hib, state[1], d, g)
                state[1] += 1
            if d < np.inf and df[g] != 0:
                cand = distance(df[g]) + d
                if cand < mu[0] or (cand == mu[0] and (g < state[3] or (g == state[3] and u < state[4]))):
                    mu[0], state[3], state[4] = cand, g, u
            w0 = w_move[j]
            if not w0 < np.inf:  # no move enters this pair
                continue
            z = g % h
            x = (g // h) % n
            y = g // nh
            for o in range(26):  # the moves f -> g of offset o, from f = g - offset
                xx = x - offsets[o, 2]
                yy = y - offsets[o, 1]
                zz = z - offsets[o, 0]
                if xx < 0 or xx >= n or yy < 0 or yy >= m or zz < 0 or zz >= h:
                    continue
                f = g - delta[o]  # find tower t in cube f's sorted list: first at t's rank r in cube g
                k0 = indptr[f]
                end = indptr[f + 1]
                k = k0 + r
                if k >= end or tower[k] != t:
                    k = k0
                    if end - k0 > 8:
                        hi = end
                        while k < hi:
                            mid = (k + hi) >> 1
                            if tower[mid] < t:
                                k = mid + 1
                            else:
                                hi = mid
                    else:
                        while k < end and tower[k] < t:
                            k += 1
                    if k == end or tower[k] != t:
                        continue
                if not corner_cutting:
                    ok = True
                    for b in range(block_ptr[o], block_ptr[o + 1]):
                        if not free[f + block_delta[b]]:
                            ok = False
                            break
                    if not ok:
                        continue
                w = w0
                if has_flight:
                    w = w + flight[o]
                d = du + w
                xv = n_cubes + k
                ld = label(d)
                if ld > db[xv]:
                    db[xv] = ld
                    pb[xv] = u
                    push(hkb, hib, state[1], d, xv)
                    state[1] += 1
                if df[xv] != 0:
                    cand = distance(df[xv]) + d
                    if cand < mu[0] or (cand == mu[0] and (xv < state[3] or (xv == state[3] and u < state[4]))):
                        mu[0], state[3], state[4] = cand, xv, u
