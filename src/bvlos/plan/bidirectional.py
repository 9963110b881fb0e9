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
side's ball of a given radius can hold several times the other's. At 1000 × 1000 × 12
(``pipeline/bench_city.py``) a 2 km mission under the physical model settled 1.5 M vertices instead
of 2.8 M, the box diagonal 37.7 M instead of 35.8 M; under the paper preset both rules settle the
same to 2 %.

Tie-break (why both kernels return the same route, as the one-way kernels of
[`bvlos.plan.search`][bvlos.plan.search] do): the heaps pop in (distance, vertex id) order and predecessors change
only on strict improvement, so both sides settle the same vertices in the same order on either
graph; the candidates evaluated are then the same set, and the kernels keep the least by
(length, forward-side vertex id, backward-side vertex id), which does not depend on the order in
which a vertex's edges are scanned. Both graphs number their vertices in the column order of
[`bvlos.plan.columns`][bvlos.plan.columns] (the explicit one renumbered by
[`bvlos.plan.search.solve_explicit`][bvlos.plan.search.solve_explicit]).

Records ([`bvlos.plan.kernels`][bvlos.plan.kernels]): a kernel takes the graph's tables, the two sides'
[`SearchBuffers`][bvlos.plan.kernels.SearchBuffers] and a [`TwoWayState`][bvlos.plan.kernels.TwoWayState] (heap sizes,
settled vertices, the best path's length ``mu`` and edge ``meet_a -> meet_b``), and returns (code,
state): code 0 when the search is over, 1 when the forward heap needs room, 2 when the backward heap
does (the driver grows it and calls again with the state). The route is ``start .. meet_a`` by the
forward predecessors, then ``meet_b .. goal`` by the backward ones (the backward side's ``pred[v]`` is
the next vertex toward the goal). The implicit kernel writes out its loops, as the one-way kernel does
([`bvlos.plan.kernels`][bvlos.plan.kernels]).
"""

from __future__ import annotations

import numba
import numpy as np

from bvlos.plan.heap import pop, push
from bvlos.plan.kernels import TwoWayState, better, scan_csr
from bvlos.plan.labels import distance, label
from bvlos.plan.moves import terrain_flight_cost_jit


@numba.njit(cache=True, nogil=True)
def bidirectional_csr(csr, rcsr, fwd, bwd, state, max_degree):
    """Bidirectional Dijkstra over a CSR graph ``csr`` (``rcsr``: its transpose), both
    [`CsrTables`][bvlos.plan.kernels.CsrTables]; ``fwd``, ``bwd``: the sides'
    [`SearchBuffers`][bvlos.plan.kernels.SearchBuffers] of float distances; ``state``: the
    [`TwoWayState`][bvlos.plan.kernels.TwoWayState] to resume from. Returns (0, 1 or 2, the state) (module
    docstring)."""
    size_f, size_b, settled_f, settled_b, meet_a, meet_b, mu = state
    while True:
        if size_f == 0 or size_b == 0 or fwd.hkey[0] + bwd.hkey[0] >= mu:
            code = 0
            break
        if settled_f <= settled_b:  # the side that has settled fewer vertices steps
            if size_f + max_degree > fwd.hkey.size:
                code = 1
                break
            du, u = pop(fwd.hkey, fwd.hid, size_f)
            size_f -= 1
            if du > fwd.dist[u]:
                continue
            settled_f += 1
            size_f, mu, meet_a, meet_b = scan_csr(csr, fwd, size_f, u, du, bwd.dist, True, mu, meet_a, meet_b)
        else:
            if size_b + max_degree > bwd.hkey.size:
                code = 2
                break
            du, u = pop(bwd.hkey, bwd.hid, size_b)
            size_b -= 1
            if du > bwd.dist[u]:
                continue
            settled_b += 1
            size_b, mu, meet_a, meet_b = scan_csr(rcsr, bwd, size_b, u, du, fwd.dist, False, mu, meet_a, meet_b)
    return code, TwoWayState(size_f, size_b, settled_f, settled_b, meet_a, meet_b, mu)


@numba.njit(cache=True, nogil=True)
def bidirectional_implicit(tables, moves, allowed, fwd, bwd, state, max_degree):  # noqa: C901 (both loops written out)
    """Bidirectional Dijkstra on the implicit graph of
    [`bvlos.plan.search.solve_implicit`][bvlos.plan.search.solve_implicit] (its column vertex ids, edges and tie-break):
    ``tables``, ``moves``, ``allowed`` as `bvlos.plan.search._dijkstra_implicit` takes them (the backward side reads
    a move ``f -> g`` as the reverse move ``25 - o`` from ``g``, whose bit has the same block); ``fwd``, ``bwd``: the
    sides' [`SearchBuffers`][bvlos.plan.kernels.SearchBuffers] of distance labels
    ([`bvlos.plan.labels`][bvlos.plan.labels]). Returns as
    [`bidirectional_csr`][bvlos.plan.bidirectional.bidirectional_csr].

    Both sides' loops are written out, as the one-way kernel's ([`bvlos.plan.kernels`][bvlos.plan.kernels]).
    """
    h, m, n, indptr, tower, pair_cube, w_up, w_move = tables[:8]
    offsets, delta, flight, has_flight = moves[0], moves[1], moves[4], moves[6]
    ground, terrain, cell, per_km, per_100m = moves[7:]
    df, pf, hkf, hif = fwd
    db, pb, hkb, hib = bwd
    size_f, size_b, settled_f, settled_b, meet_a, meet_b, mu = state
    n_cubes = h * m * n
    while True:
        if size_f == 0 or size_b == 0 or hkf[0] + hkb[0] >= mu:
            code = 0
            break
        if settled_f <= settled_b:  # the side that has settled fewer vertices steps
            if size_f + max_degree > hkf.size:
                code = 1
                break
            size = size_f
            du, u = hkf[0], hif[0]  # pop (written out)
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
            size_f = size
            if label(du) < df[u]:
                continue
            settled_f += 1
            if u < n_cubes:  # cell vertex: up-edges to its pairs
                for j in range(indptr[u], indptr[u + 1]):
                    d = du + w_up[j]
                    v = n_cubes + j
                    ld = label(d)
                    if ld > df[v]:
                        df[v] = ld
                        pf[v] = u
                        push(hkf, hif, size_f, d, v)
                        size_f += 1
                    if d < np.inf and db[v] != 0:
                        cand = d + distance(db[v])
                        if better(cand, u, v, mu, meet_a, meet_b):
                            mu, meet_a, meet_b = cand, u, v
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
                push(hkf, hif, size_f, d, f)
                size_f += 1
            if db[f] != 0:
                cand = d + distance(db[f])
                if better(cand, u, f, mu, meet_a, meet_b):
                    mu, meet_a, meet_b = cand, u, f
            moves_of_f = allowed[f]
            for o in range(26):
                if not (moves_of_f >> o) & 1:  # out of the box, into a cube without pairs, or across a blocked corner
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
                w = w_move[k]  # the move rules (bvlos.plan.moves)
                if not w < np.inf:
                    continue
                if has_flight:
                    if terrain:
                        rise = ground[g // h] - ground[f // h]
                        w = w + terrain_flight_cost_jit(
                            offsets[o, 0], offsets[o, 1], offsets[o, 2], rise, cell, per_km, per_100m
                        )
                    else:
                        w = w + flight[o]
                d = du + w
                v = n_cubes + k
                ld = label(d)
                if ld > df[v]:
                    df[v] = ld
                    pf[v] = u
                    push(hkf, hif, size_f, d, v)
                    size_f += 1
                if db[v] != 0:
                    cand = d + distance(db[v])
                    if better(cand, u, v, mu, meet_a, meet_b):
                        mu, meet_a, meet_b = cand, u, v
        else:
            if size_b + max_degree > hkb.size:
                code = 2
                break
            size = size_b
            du, u = hkb[0], hib[0]  # pop (written out)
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
            size_b = size
            if label(du) < db[u]:
                continue
            settled_b += 1
            if u < n_cubes:  # cell vertex: reversed down-edges (weight 0) from its pairs
                for j in range(indptr[u], indptr[u + 1]):
                    d = du + 0.0
                    xv = n_cubes + j
                    ld = label(d)
                    if ld > db[xv]:
                        db[xv] = ld
                        pb[xv] = u
                        push(hkb, hib, size_b, d, xv)
                        size_b += 1
                    if df[xv] != 0:
                        cand = distance(df[xv]) + d
                        if better(cand, xv, u, mu, meet_a, meet_b):
                            mu, meet_a, meet_b = cand, xv, u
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
                push(hkb, hib, size_b, d, g)
                size_b += 1
            if d < np.inf and df[g] != 0:
                cand = distance(df[g]) + d
                if better(cand, g, u, mu, meet_a, meet_b):
                    mu, meet_a, meet_b = cand, g, u
            w0 = w_move[j]
            if not w0 < np.inf:  # no move enters this pair
                continue
            moves_of_g = allowed[g]
            for o in range(26):  # the moves f -> g of offset o, from f = g - offset: g's reverse move 25 - o
                if not (moves_of_g >> (25 - o)) & 1:  # f out of the box, without pairs, or a blocked corner between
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
                w = w0
                if has_flight:
                    if terrain:
                        rise = ground[g // h] - ground[f // h]
                        w = w + terrain_flight_cost_jit(
                            offsets[o, 0], offsets[o, 1], offsets[o, 2], rise, cell, per_km, per_100m
                        )
                    else:
                        w = w + flight[o]
                d = du + w
                xv = n_cubes + k
                ld = label(d)
                if ld > db[xv]:
                    db[xv] = ld
                    pb[xv] = u
                    push(hkb, hib, size_b, d, xv)
                    size_b += 1
                if df[xv] != 0:
                    cand = distance(df[xv]) + d
                    if better(cand, xv, u, mu, meet_a, meet_b):
                        mu, meet_a, meet_b = cand, xv, u
    return code, TwoWayState(size_f, size_b, settled_f, settled_b, meet_a, meet_b, mu)
