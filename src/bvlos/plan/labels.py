"""Distance labels of the implicit searches that start as zeroed memory, so that a search touches only
the pages of the vertices it reaches.

A distance array set to ``inf`` must be written in full before a search starts: at 1000 × 1000 × 12
cubes under the physical model (57 M vertices, two sides of a bidirectional search) that is 1.4 GB
of fresh memory, every page faulted in, for a 2 km mission that writes about 7 % of it. The implicit kernels
store instead, per vertex, the int64 **label**

    label(d) = INF_BITS - bits(d),

where ``bits`` reinterprets the float64 ``d ≥ 0`` as an integer (IEEE 754: for non-negative doubles
the order of the bits is the order of the values) and ``INF_BITS = bits(+inf)``. So a zero label is
an unreached vertex (distance +inf), ``d < dist(v)`` is ``label(d) > label[v]``, and the distance is
recovered exactly ([`distance`][bvlos.plan.labels.distance]). An array of zeros costs nothing until a page is written
(``numpy.zeros`` asks the kernel for zeroed pages lazily). The predecessor array needs no encoding:
it is read only along reached vertices.
"""

from __future__ import annotations

import numba
import numpy as np
from llvmlite import ir
from numba.core import types
from numba.extending import intrinsic
from numpy.typing import NDArray

#: The label of distance 0 (the bits of +inf; a label of 0 is distance +inf).
INF_BITS = int(np.array(np.inf).view(np.int64))


@intrinsic
def _bits(typingctx, x):
    """The int64 with the bits of the float64 ``x`` (a register move)."""
    sig = types.int64(types.float64)

    def codegen(context, builder, signature, args):
        return builder.bitcast(args[0], ir.IntType(64))

    return sig, codegen


@intrinsic
def _float(typingctx, b):
    """The float64 with the bits of the int64 ``b``."""
    sig = types.float64(types.int64)

    def codegen(context, builder, signature, args):
        return builder.bitcast(args[0], ir.DoubleType())

    return sig, codegen


@numba.njit(cache=True, inline="always")
def label(d):
    """The label of a distance ``d ≥ 0`` (float64; +inf gives 0)."""
    return INF_BITS - _bits(d)


@numba.njit(cache=True, inline="always")
def distance(lab):
    """The distance of a label (0 gives +inf)."""
    return _float(INF_BITS - lab)


def distances(labels: NDArray[np.int64]) -> NDArray[np.float64]:
    """The distances (float64, +inf where unreached) of an array of labels."""
    return (INF_BITS - np.asarray(labels, dtype=np.int64)).view(np.float64)
