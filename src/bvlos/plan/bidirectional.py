"""Bidirectional Dijkstra kernels for one start and one goal, on the explicit and the implicit graph.

A forward search from the start and a backward search (along reversed edges) from the goal run in
turn: the side whose heap top is smaller steps (the forward one on a tie). Every edge ``a -> b``
scanned by either side while the other has reached its far end gives a candidate path of length
``df[a] + w + db[b]``; ``mu`` is the least candidate, and the search stops once
``top_f + top_b ≥ mu`` (or a heap is empty). On a box with the start and the goal far apart each
side settles about the ball of half the route's cost, so a long mission settles roughly half the
vertices a one-way search does.

Tie-break (why both kernels return the same route, as the one-way kernels of
:mod:`bvlos.plan.search` do): the heaps pop in (distance, vertex id) order and predecessors change
only on strict improvement, so both sides settle the same vertices in the same order on either
graph; the candidates evaluated are then the same set, and the kernels keep the least by
(length, forward-side vertex id, backward-side vertex id), which does not depend on the order in
which a vertex's edges are scanned. The implicit vertex ids order as the explicit ones do.

State: ``state`` int64 (5,) = (forward heap size, backward heap size, settled vertices, meet_a,
meet_b); ``mu`` float64 (1,). A kernel returns 0 when the search is over, 1 when the forward heap
needs room, 2 when the backward heap does (the driver grows it and calls again). The route is
``start .. meet_a`` by the forward predecessors, then ``meet_b .. goal`` by the backward ones
(``pb[v]`` is the next vertex toward the goal).
"""

from __future__ import annotations

import numba
import numpy as np

from bvlos.plan.heap import pop, push


@numba.njit(cache=True, inline="always")
def _better(cand, a, b, mu, state):
    """Whether candidate (cand, a, b) comes before the best (mu, meet_a, meet_b)."""
    return cand < mu[0] or (cand == mu[0] and (a < state[3] or (a == state[3] and b < state[4])))


@numba.njit(cache=True, inline="always")
def _side(hkf, hkb, state, mu):
    """0: stop; 1: step forward; 2: step backward."""
    inf = np.inf
    top_f = hkf[0] if state[0] > 0 else inf
    top_b = hkb[0] if state[1] > 0 else inf
    if state[0] == 0 or state[1] == 0 or top_f + top_b >= mu[0]:
        return 0
    return 1 if top_f <= top_b else 2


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
            state[2] += 1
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
    """Bidirectional Dijkstra on the implicit graph of :func:`bvlos.plan.search.solve_implicit` (its vertex
    ids and edges). Returns 0, 1 or 2 (module docstring)."""
    n_cubes = h * m * n
    mn = m * n
    delta = np.empty(26, dtype=np.int64)
    for o in range(26):
        delta[o] = (offsets[o, 0] * m + offsets[o, 1]) * n + offsets[o, 2]
    block_delta = np.empty(block_offsets.shape[0], dtype=np.int64)
    for k in range(block_offsets.shape[0]):
        block_delta[k] = (block_offsets[k, 0] * m + block_offsets[k, 1]) * n + block_offsets[k, 2]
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
            if u < n_cubes:  # cell vertex: up-edges to its pairs
                for j in range(indptr[u], indptr[u + 1]):
                    d = du + w_up[j]
                    v = n_cubes + j
                    if d < df[v]:
                        df[v] = d
                        pf[v] = u
                        push(hkf, hif, state[0], d, v)
                        state[0] += 1
                    if d < np.inf and db[v] < np.inf:
                        cand = d + db[v]
                        if _better(cand, u, v, mu, state):
                            mu[0], state[3], state[4] = cand, u, v
                continue
            j = u - n_cubes
            f = pair_cube[j]
            t = tower[j]
            d = du + 0.0  # the down-edge
            if d < df[f]:
                df[f] = d
                pf[f] = u
                push(hkf, hif, state[0], d, f)
                state[0] += 1
            if db[f] < np.inf:
                cand = d + db[f]
                if _better(cand, u, f, mu, state):
                    mu[0], state[3], state[4] = cand, u, f
            x = f % n
            y = (f // n) % m
            z = f // mn
            for o in range(26):
                xx = x + offsets[o, 2]
                yy = y + offsets[o, 1]
                zz = z + offsets[o, 0]
                if xx < 0 or xx >= n or yy < 0 or yy >= m or zz < 0 or zz >= h:
                    continue
                g = f + delta[o]
                k = indptr[g]
                end = indptr[g + 1]
                if end - k > 8:  # binary search of t in the sorted list; a scan when short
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
            state[2] += 1
            if u < n_cubes:  # cell vertex: reversed down-edges (weight 0) from its pairs
                for j in range(indptr[u], indptr[u + 1]):
                    d = du + 0.0
                    xv = n_cubes + j
                    if d < db[xv]:
                        db[xv] = d
                        pb[xv] = u
                        push(hkb, hib, state[1], d, xv)
                        state[1] += 1
                    if df[xv] < np.inf:
                        cand = df[xv] + d
                        if _better(cand, xv, u, mu, state):
                            mu[0], state[3], state[4] = cand, xv, u
                continue
            j = u - n_cubes
            g = pair_cube[j]
            t = tower[j]
            d = du + w_up[j]  # the reversed up-edge from cell g
            if d < db[g]:
                db[g] = d
                pb[g] = u
                push(hkb, hib, state[1], d, g)
                state[1] += 1
            if d < np.inf and df[g] < np.inf:
                cand = df[g] + d
                if _better(cand, g, u, mu, state):
                    mu[0], state[3], state[4] = cand, g, u
            w0 = w_move[j]
            if not w0 < np.inf:  # no move enters this pair
                continue
            x = g % n
            y = (g // n) % m
            z = g // mn
            for o in range(26):  # the moves f -> g of offset o, from f = g - offset
                xx = x - offsets[o, 2]
                yy = y - offsets[o, 1]
                zz = z - offsets[o, 0]
                if xx < 0 or xx >= n or yy < 0 or yy >= m or zz < 0 or zz >= h:
                    continue
                f = g - delta[o]
                k = indptr[f]
                end = indptr[f + 1]
                if end - k > 8:  # binary search of t in the sorted list; a scan when short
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
                if d < db[xv]:
                    db[xv] = d
                    pb[xv] = u
                    push(hkb, hib, state[1], d, xv)
                    state[1] += 1
                if df[xv] < np.inf:
                    cand = df[xv] + d
                    if _better(cand, xv, u, mu, state):
                        mu[0], state[3], state[4] = cand, xv, u
