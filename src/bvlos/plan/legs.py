"""The dependability of a flown line leg by leg, and cube by cube along the distance flown.

A [`FlownLine`][bvlos.plan.flight.FlownLine] carries the length-weighted score of its cruise line
([`LineCost`][bvlos.plan.smoothing.LineCost]: the touched cubes in order, the length flown in each, the
serving tower of each). This module splits that score over the line's legs, with the same rule:

- a cruise leg's ground safeness is ``Π P_GS(c)^len(c, leg)`` and its link reliability
  ``Π L(c, t(c))^len(c, leg)`` over the cubes it flies through, ``len(c, leg)`` being the length
  (cube sides) of the leg inside cube ``c``;
- its handover success is the ``P_HSR`` of the (cube, tower) pair entered at each attachment that
  happens on it: the first attachment (the first cruise leg) and every change of tower (the leg
  that starts at the split point where the tower changes);
- take-off and landing legs are not scored: their factors are 1.

So the product of the three factors over every leg of a line is its ``flown_dependability`` (the
sums of ``-ln`` agree to rounding, about 1e-15 relative).

How a cube's length is shared between two legs. The score merges a cube touched at a waypoint into
one entry (it spans the end of one leg and the start of the next), so the legs are laid on the
distance flown instead: the cubes of positive length follow one another along the cruise line, cube
``i`` covering ``[S_i, S_{i+1})`` with ``S`` the running sum of their lengths, and the cruise legs
cover ``[T_j, T_{j+1})`` with ``T`` the running sum of their lengths (scaled by at most 1e-9 so that
both end at the same total). Each piece of the common refinement of the two partitions belongs to
one cube and one leg. Tower split points lie on cube boundaries, so a leg's cubes all have the leg's
serving tower (up to pieces of rounding length).

SINR along the line ([`sinr_figures`][bvlos.plan.legs.sinr_figures], under a model whose pairs carry a median SINR:
``[link] model = "3gpp"``), over the cubes of positive length of the cruise line, each with its serving pair:
``sinr_min_db`` the lowest median SINR, ``sinr_p5_db`` its 5th percentile over those cubes (one value per cube
entered, unweighted; linear interpolation between order statistics, NumPy's default ``method="linear"``: position
``0.05·(K-1)`` of the K sorted values), and ``sinr_below_s`` the expected time below the threshold,
``Σ (1 - L(c, t(c))) · len(c) / v`` seconds with ``len(c)`` the metres flown in cube ``c`` and ``v`` the cruise speed
(take-off and landing legs, which no cube scores, are not counted). The cubes are taken as independent, as the
link reliability is.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from bvlos.plan.cubetowers import CubeTowers
from bvlos.plan.flight import CRUISE, FlownLine

#: A handover is put on the leg that starts within this many cube sides after the entered cube's start.
_TOL = 1e-9
#: The cruise legs' total length and the score's may differ by this much (relative) before it is an error.
_LENGTH_RTOL = 1e-6


@dataclass(frozen=True)
class CubeProfile:
    """The cubes of positive length along a flown line, with what was counted in each.

    Attributes
    ----------
    start_m, end_m
        float64 (K,): distance flown (metres, 3D, from the take-off point) where the line enters and
        leaves each cube.
    cubes
        int64 (K, 3): ``(x, y, z)`` of each cube.
    lengths
        float64 (K,): length flown inside each cube, cube sides.
    tower
        int64 (K,): the serving tower (index into the area's towers).
    link
        float64 (K,): L(c, t) of the cube with its serving tower.
    safeness
        float64 (K,): P_GS of the cube.
    handover_success
        float64 (K,): P_HSR of the (cube, tower) pair; counted where ``attach`` is True.
    attach
        bool (K,): the cube where the first attachment or a change of tower happens.
    sinr_db, power_dbm
        float64 (K,): the median SINR (dB) and the received power (RSRP, dBm) of the cube with its serving tower;
        None when the pairs have none ([`CubeTowers`][bvlos.plan.cubetowers.CubeTowers] ``sinr_db``,
        ``power_dbm``).
    """

    start_m: NDArray[np.float64]
    end_m: NDArray[np.float64]
    cubes: NDArray[np.int64]
    lengths: NDArray[np.float64]
    tower: NDArray[np.int64]
    link: NDArray[np.float64]
    safeness: NDArray[np.float64]
    handover_success: NDArray[np.float64]
    attach: NDArray[np.bool_]
    sinr_db: NDArray[np.float64] | None = None
    power_dbm: NDArray[np.float64] | None = None

    def seconds(self, cruise_speed_mps: float) -> NDArray[np.float64]:
        """float64 (K,): the time spent in each cube at the cruise speed (m/s), seconds."""
        return (self.end_m - self.start_m) / cruise_speed_mps


@dataclass(frozen=True)
class LegFactors:
    """The three factors of every leg of a flown line (length k-1 for k points).

    Attributes
    ----------
    ground_safeness, link_reliability, handover_success
        float64 (k-1,): ``Π P_GS^len``, ``Π L^len`` and ``Π P_HSR`` of each leg (1 for take-off and
        landing legs); may underflow to 0 on a long leg, where ``cost`` does not.
    cost
        float64 (k-1,): ``-ln`` of the product of the three, each leg's.
    handover
        bool (k-1,): an attachment is counted on the leg (the first cruise leg, and every leg that
        starts where the serving tower changes).
    link_min
        float64 (k-1,): the lowest L(c, t) over the cubes of the leg; NaN for legs without one.
    """

    ground_safeness: NDArray[np.float64]
    link_reliability: NDArray[np.float64]
    handover_success: NDArray[np.float64]
    cost: NDArray[np.float64]
    handover: NDArray[np.bool_]
    link_min: NDArray[np.float64]

    @property
    def cumulative_cost(self) -> NDArray[np.float64]:
        """float64 (k-1,): ``-ln`` of the dependability from the start to the end of each leg."""
        return np.cumsum(self.cost)


def _pairs_of(towers: CubeTowers, flat: NDArray[np.int64], tower: NDArray[np.int64]) -> NDArray[np.int64]:
    """Index into the pair arrays of each (flat cube, tower); ValueError when a cube does not see its tower."""
    starts = towers.indptr[flat]
    counts = towers.indptr[flat + 1] - starts
    rows = np.repeat(np.arange(flat.size), counts)
    idx = np.arange(int(counts.sum())) + np.repeat(starts - (np.cumsum(counts) - counts), counts)
    hit = towers.tower[idx] == tower[rows]
    pair = np.full(flat.size, -1, dtype=np.int64)
    pair[rows[hit]] = idx[hit]
    if (pair < 0).any():
        i = int(np.flatnonzero(pair < 0)[0])
        raise ValueError(f"cube {i} of the line (flat index {int(flat[i])}) does not see its tower {int(tower[i])}")
    return pair


def cube_profile(
    line: FlownLine, towers: CubeTowers, safeness: NDArray[np.float64] | None, cell_size: float
) -> CubeProfile:
    """The cubes of positive length of ``line``'s cruise score, placed on the distance flown.

    Parameters
    ----------
    line
        a flown line (its ``cost`` the score of its cruise part).
    towers
        the towers each cube sees (the graph's pairs:
        [`bvlos.workflow.flight.cube_towers_of`][bvlos.workflow.flight.cube_towers_of]).
    safeness
        float64 (h, m, n): P_GS of every cube; None: the profile's ``safeness`` is NaN (for its link figures alone).
    cell_size
        ℓ, metres (a cube side).

    Raises
    ------
    ValueError
        ``safeness`` is not of the box's shape, a cube does not see its serving tower, or the cruise
        legs' length differs from the score's (the line and its cost do not belong together).
    """
    if safeness is not None:
        safeness = np.asarray(safeness, dtype=np.float64)
        if safeness.shape != towers.shape3d:
            raise ValueError(f"safeness must have the box's shape {towers.shape3d} (h, m, n), not {safeness.shape}")
    cost = line.cost
    pos = np.flatnonzero(cost.lengths > 0)
    cubes = cost.cubes[pos].astype(np.int64)
    lengths = cost.lengths[pos].astype(np.float64)
    tower = cost.towers[pos].astype(np.int64)
    h, m, n = towers.shape3d
    flat = (cubes[:, 2] - 1) * m * n + cubes[:, 1] * n + cubes[:, 0]
    pair = _pairs_of(towers, flat, tower)
    attach = np.concatenate([[True], tower[1:] != tower[:-1]]) if tower.size else np.zeros(0, bool)
    s = np.concatenate([[0.0], np.cumsum(lengths)])
    leg_len = line.leg_lengths()
    cruise = line.leg_kind == CRUISE
    total = float(leg_len[cruise].sum()) / cell_size
    if abs(total - s[-1]) > _LENGTH_RTOL * max(1.0, s[-1]):
        raise ValueError(f"the cruise legs are {total:.9g} cube sides long, their score {s[-1]:.9g}: not one line")
    first = int(np.flatnonzero(cruise)[0]) if cruise.any() else 0
    offset = float(leg_len[:first].sum())  # the take-off leg before the cruise
    scale = cell_size * (total / s[-1] if s[-1] > 0 else 1.0)
    return CubeProfile(
        start_m=offset + s[:-1] * scale, end_m=offset + s[1:] * scale, cubes=cubes, lengths=lengths, tower=tower,
        link=towers.link[pair], safeness=np.full(flat.size, np.nan) if safeness is None else safeness.reshape(-1)[flat],
        handover_success=towers.handover_success[pair], attach=attach, sinr_db=_of_pairs(towers.sinr_db, pair),
        power_dbm=_of_pairs(towers.power_dbm, pair),
    )  # fmt: skip


def _of_pairs(values: NDArray[np.floating] | None, pair: NDArray[np.int64]) -> NDArray[np.float64] | None:
    return None if values is None else np.asarray(values, dtype=np.float64)[pair]


#: The route figures of a model whose pairs carry a median SINR (module docstring): in ``routes.geojson``, the
#: summary and the profile.
SINR_FIGURES = ("sinr_min_db", "sinr_p5_db", "sinr_below_s")


def sinr_figures(
    sinr_db: NDArray[np.float64], link: NDArray[np.float64], seconds: NDArray[np.float64]
) -> dict[str, float | None]:
    """The SINR figures of a line (module docstring) from its cubes: ``sinr_db`` the median SINR of each cube's
    serving pair (dB), ``link`` its L, ``seconds`` the time flown in it (all (K,)).

    ``sinr_min_db`` and ``sinr_p5_db`` are rounded to 0.01 dB, None without a cube (or where they are not finite);
    ``sinr_below_s`` is 0 without a cube.
    """
    sinr = np.asarray(sinr_db, dtype=np.float64)
    link = np.asarray(link, dtype=np.float64)
    seconds = np.asarray(seconds, dtype=np.float64)
    if not sinr.shape == link.shape == seconds.shape:
        raise ValueError(f"sinr_db, link and seconds have the shapes {sinr.shape}, {link.shape}, {seconds.shape}")

    def db(value: float) -> float | None:
        return round(value, 2) + 0.0 if math.isfinite(value) else None  # + 0.0: no "-0.0"

    lowest = db(float(sinr.min())) if sinr.size else None
    p5 = db(float(np.percentile(sinr, 5.0, method="linear"))) if sinr.size else None
    return {"sinr_min_db": lowest, "sinr_p5_db": p5, "sinr_below_s": float(np.sum((1.0 - link) * seconds)) + 0.0}


def profile_sinr(profile: CubeProfile, cruise_speed_mps: float) -> dict[str, float | None] | None:
    """[`sinr_figures`][bvlos.plan.legs.sinr_figures] of a [`CubeProfile`][bvlos.plan.legs.CubeProfile] flown at
    ``cruise_speed_mps``; None when its pairs have no SINR."""
    if profile.sinr_db is None:
        return None
    return sinr_figures(profile.sinr_db, profile.link, profile.seconds(cruise_speed_mps))


def _neg_log(p: NDArray[np.float64]) -> NDArray[np.float64]:
    out = np.full(p.shape, np.inf)
    ok = p > 0
    out[ok] = -np.log(p[ok])
    return out


def leg_factors(line: FlownLine, profile: CubeProfile, cell_size: float) -> LegFactors:
    """The factors of every leg of ``line`` (module docstring), from its [`cube_profile`][bvlos.plan.legs.cube_profile];
    ``cell_size`` ℓ in
    metres."""
    prof = profile
    n_legs = len(line.leg_kind)
    cruise = np.flatnonzero(line.leg_kind == CRUISE)
    # the partitions of the cruise distance by cubes (S) and by cruise legs (T), in cube sides
    s = np.concatenate([[0.0], np.cumsum(prof.lengths)])
    t = np.concatenate([[0.0], np.cumsum(line.leg_lengths()[cruise])]) / cell_size
    if t[-1] > 0:
        t = t * (s[-1] / t[-1])
    t[-1] = s[-1]
    breaks = np.unique(np.concatenate([s, t]))
    piece = np.diff(breaks)
    mid = breaks[:-1] + piece / 2
    cube_of = np.clip(np.searchsorted(s, mid, side="right") - 1, 0, max(len(prof.lengths) - 1, 0))
    leg_of = np.clip(np.searchsorted(t, mid, side="right") - 1, 0, max(len(cruise) - 1, 0))
    nl_gs = np.zeros(n_legs)
    nl_lr = np.zeros(n_legs)
    nl_hsr = np.zeros(n_legs)
    link_min = np.full(n_legs, np.nan)
    if cruise.size and prof.lengths.size:
        legs = cruise[leg_of]
        np.add.at(nl_gs, legs, piece * _neg_log(prof.safeness)[cube_of])
        np.add.at(nl_lr, legs, piece * _neg_log(prof.link)[cube_of])
        real = piece > _TOL  # pieces of rounding length do not name the leg's lowest link
        np.fmin.at(link_min, legs[real], prof.link[cube_of[real]])
        at = np.flatnonzero(prof.attach)
        leg_at = np.clip(np.searchsorted(t, s[at] + _TOL, side="right") - 1, 0, len(cruise) - 1)
        np.add.at(nl_hsr, cruise[leg_at], _neg_log(prof.handover_success[at]))
    handover = np.zeros(n_legs, dtype=bool)
    if cruise.size and prof.lengths.size:
        handover[cruise[leg_at]] = True
    return LegFactors(
        ground_safeness=np.exp(-nl_gs), link_reliability=np.exp(-nl_lr), handover_success=np.exp(-nl_hsr),
        cost=nl_gs + nl_lr + nl_hsr, handover=handover, link_min=link_min,
    )  # fmt: skip
