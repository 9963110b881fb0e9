"""A flown line checked against timed no-fly zones at its own times ([model §9][model-flight], *Verification*).

A timed zone (a schedule that is not permanent, [`bvlos.schedules`][bvlos.schedules]) blocks only while it is active.
The line's times are those of [`times_along`][bvlos.plan.flight.times_along]: seconds from the departure, each leg
flown straight at the constant speed of its kind. For each leg that enters a timed zone's volume (the geometry
[`verify_line`][bvlos.plan.verify.verify_line] tests: the zone buffered by ``zone_buffer_m``, its vertical limits,
AGL, AMSL and WGS 84 as it reads them; [`zone_entries`][bvlos.plan.verify.zone_entries]) the part of the leg inside
the volume is a fraction ``[f_in, f_out]`` of it, found exactly from the horizontal crossing of the buffered shape and
the vertical limits along the leg, and so the time inside is ``[t_in, t_out]``, linear between the leg's end times.

The time buffer
    ``buffer_s`` (``[flight] zone_time_buffer_s``): a zone counts as active at a time ``t`` when one of its active
    intervals ``[start, end)`` meets ``[t - buffer_s, t + buffer_s]``. A leg inside a zone from ``t_in`` to ``t_out``
    is a ``zone`` [`Violation`][bvlos.plan.verify.Violation] when an active interval meets
    ``[t_in - buffer_s, t_out + buffer_s]``: it starts at or before ``t_out + buffer_s`` and ends after
    ``t_in - buffer_s`` (a zone that closes exactly ``buffer_s`` before the drone enters is passed). Otherwise the
    crossing is a [`ZonePass`][bvlos.plan.timing.ZonePass] with its margins to the activations before and after.

Notes
-----
A buffered zone is the circumscribed polygon of the buffer ([`bvlos.plan.verify`][bvlos.plan.verify], *Notes*): the
times inside may be early and late by the time the drone takes to fly 0.03 % of the buffer. A leg that leaves a hollow
zone and comes back counts as inside between.
"""

from __future__ import annotations

import datetime as dt
import math
from collections.abc import Sequence
from dataclasses import dataclass, replace

import numpy as np
from numpy.typing import ArrayLike, NDArray

from bvlos.plan.verify import TOLERANCE_M, Violation, Volumes, zone_entries


@dataclass(frozen=True, eq=False)
class TimedZones:
    """The timed zones' volumes and when each is active.

    Attributes
    ----------
    volumes
        [`build_volumes`][bvlos.plan.verify.build_volumes] of the timed zones alone (no obstacles needed).
    intervals
        Per zone of ``volumes.zones``, float64 (j, 2): the intervals ``[start, end)`` in which it is active, seconds on
        the line's clock (from the departure), sorted; (0, 2) = never in the window looked at.
    departure
        The instant of second 0, for the messages (clock times); None: seconds from the departure.
    """

    volumes: Volumes
    intervals: tuple[NDArray[np.float64], ...]
    departure: dt.datetime | None = None

    def __post_init__(self) -> None:
        if len(self.intervals) != len(self.volumes.zones):
            raise ValueError(f"{len(self.intervals)} interval arrays for {len(self.volumes.zones)} zones; one per zone")
        sorted_ = []
        for i, iv in enumerate(self.intervals):
            a = np.asarray(iv, dtype=np.float64).reshape(-1, 2)
            if np.isnan(a).any() or (a[:, 1] < a[:, 0]).any():
                raise ValueError(f"zone {i}: intervals must be [start, end] seconds with start ≤ end")
            sorted_.append(a[np.argsort(a[:, 0], kind="stable")])
        object.__setattr__(self, "intervals", tuple(sorted_))

    @classmethod
    def of_rows(
        cls, volumes: Volumes, intervals: Sequence[ArrayLike], departure: dt.datetime | None = None
    ) -> TimedZones:
        """The timed zones of ``volumes`` with ``intervals`` given per row of the table they were built from (its index
        0 … n-1: [`bvlos.ingest.timedzones.timed_zones`][bvlos.ingest.timedzones.timed_zones], and
        [`active_seconds`][bvlos.ingest.timedzones.active_seconds] of it); the rows
        [`build_volumes`][bvlos.plan.verify.build_volumes] left out are dropped."""
        rows = volumes.zone_labels.index
        return cls(volumes, tuple(np.asarray(intervals[int(r)], dtype=np.float64) for r in rows), departure)


@dataclass(frozen=True)
class ZonePass:
    """A leg that crosses a timed zone while it is inactive (with the buffer); ``str(p)`` is one line.

    Attributes
    ----------
    mission
        The mission's name.
    leg
        The leg's index.
    subject
        The zone's label (as in its violations).
    t_in_s, t_out_s
        When the leg is inside the zone's volume, seconds from the departure.
    next_activation_s
        The first start of an active interval after ``t_out_s`` (within the intervals given), or None.
    margin_s
        ``next_activation_s - t_out_s``, or None.
    previous_end_s
        The last end of an active interval before ``t_in_s``, or None.
    previous_margin_s
        ``t_in_s - previous_end_s``, or None.
    departure
        The instant of second 0 (for the text), or None.
    """

    mission: str
    leg: int
    subject: str
    t_in_s: float
    t_out_s: float
    next_activation_s: float | None
    margin_s: float | None
    previous_end_s: float | None
    previous_margin_s: float | None
    departure: dt.datetime | None = None

    @property
    def text(self) -> str:
        """E.g. ``"mission 'a' leg 2: crosses zone 'fair' from 100.0 s to 120.0 s after departure while it is
        inactive; it closed 90.0 s before (at 2026-12-24T10:00:10+00:00); it opens 580.0 s after (at …)"``."""
        head = f"mission '{self.mission}' leg {self.leg}: crosses {self.subject} "
        head += f"{_span(self.t_in_s, self.t_out_s, self.departure)} while it is inactive"
        parts = [head]
        if self.previous_end_s is not None and self.previous_margin_s is not None:
            parts.append(f"it closed {self.previous_margin_s:.1f} s before{_at(self.previous_end_s, self.departure)}")
        if self.next_activation_s is not None and self.margin_s is not None:
            parts.append(f"it opens {self.margin_s:.1f} s after{_at(self.next_activation_s, self.departure)}")
        if len(parts) == 1:
            parts.append("not active within the times looked at")
        return "; ".join(parts)

    def __str__(self) -> str:
        return self.text


def _clock(seconds: float, departure: dt.datetime) -> str:
    return (departure + dt.timedelta(seconds=round(float(seconds)))).isoformat(timespec="seconds")


def _at(seconds: float, departure: dt.datetime | None) -> str:
    return "" if departure is None else f" (at {_clock(seconds, departure)})"


def _span(a: float, b: float, departure: dt.datetime | None) -> str:
    """The drone's own time inside: seconds from the departure, with the clock times when known."""
    text = f"from {a:.1f} s to {b:.1f} s after departure"
    return text if departure is None else f"{text} ({_clock(a, departure)} to {_clock(b, departure)})"


def _active_text(start: float, end: float, departure: dt.datetime | None) -> str:
    """An active interval: clock times when the departure is known, else seconds from it."""
    if departure is None:
        return f"active from {start:.1f} s to {end:.1f} s after departure"
    return f"active from {_clock(start, departure)} to {_clock(end, departure)}"


def check_timed_zones(
    mission: str,
    line: ArrayLike,
    times_s: ArrayLike,
    timed: TimedZones,
    *,
    buffer_s: float = 0.0,
    ground_amsl: ArrayLike | None = None,
    tolerance_m: float = TOLERANCE_M,
) -> tuple[list[Violation], list[ZonePass]]:
    """The timed zones a flown line enters while they are active, and the ones it crosses while they are not.

    Parameters
    ----------
    mission
        The mission's name, for the messages.
    line
        float64 (k, 3), k ≥ 2: ``x, y`` in ``timed.volumes.crs`` (metres), altitude metres above ground, as
        [`verify_line`][bvlos.plan.verify.verify_line] takes it.
    times_s
        float64 (k,): the time of each point, seconds on the clock of ``timed.intervals``, not decreasing.
    timed
        The timed zones' volumes and active intervals.
    buffer_s
        The time buffer, seconds ≥ 0 (module docstring).
    ground_amsl, tolerance_m
        As [`verify_line`][bvlos.plan.verify.verify_line]'s.

    Returns
    -------
    violations, passes
        One ``zone`` violation per (leg, zone) inside an active zone (the detail of
        [`verify_line`][bvlos.plan.verify.verify_line]'s, with the time inside and the first active interval met),
        one [`ZonePass`][bvlos.plan.timing.ZonePass] per other (leg, zone) inside; both in leg order.

    Raises
    ------
    ValueError
        ``times_s`` not k finite, non-decreasing seconds; a negative or non-finite ``buffer_s``.
    """
    pts = np.asarray(line, dtype=np.float64)
    t = np.asarray(times_s, dtype=np.float64).reshape(-1)
    if pts.ndim != 2 or pts.shape[1] != 3 or len(pts) < 2:
        raise ValueError(f"line has shape {pts.shape}; expected (k, 3) with k ≥ 2: x, y (metres), altitude")
    if t.shape != (len(pts),) or not np.isfinite(t).all() or (np.diff(t) < 0).any():
        raise ValueError(f"times_s has shape {t.shape} or is not finite and non-decreasing; expected {len(pts)} times")
    if not (math.isfinite(buffer_s) and buffer_s >= 0):
        raise ValueError(f"buffer_s = {buffer_s}; expected seconds ≥ 0")
    violations: list[Violation] = []
    passes: list[ZonePass] = []
    for entry in zone_entries(mission, pts, timed.volumes, ground_amsl=ground_amsl, tolerance_m=tolerance_m):
        i = entry.leg
        t_in = float(t[i] + entry.enter * (t[i + 1] - t[i]))
        t_out = float(t[i] + entry.leave * (t[i + 1] - t[i]))
        iv = timed.intervals[entry.zone]
        meets = (iv[:, 0] <= t_out + buffer_s) & (iv[:, 1] > t_in - buffer_s)
        if meets.any():
            start, end = iv[int(np.flatnonzero(meets)[0])]
            v = entry.violation
            buffer = f", {buffer_s:g} s buffer" if buffer_s > 0 else ""
            detail = (
                f"{v.detail}, {_span(t_in, t_out, timed.departure)}, while it is "
                f"{_active_text(float(start), float(end), timed.departure)}{buffer}"
            )
            violations.append(replace(v, detail=detail))
            continue
        later, earlier = iv[iv[:, 0] > t_out, 0], iv[iv[:, 1] <= t_in, 1]
        nxt = float(later.min()) if later.size else None
        prev = float(earlier.max()) if earlier.size else None
        passes.append(ZonePass(
            mission=mission, leg=i, subject=str(entry.violation.subject), t_in_s=t_in, t_out_s=t_out,
            next_activation_s=nxt, margin_s=None if nxt is None else nxt - t_out, previous_end_s=prev,
            previous_margin_s=None if prev is None else t_in - prev, departure=timed.departure,
        ))  # fmt: skip
    return violations, passes


def dense_times(
    points: ArrayLike, times_s: ArrayLike, dense_points: ArrayLike, owner: ArrayLike
) -> NDArray[np.float64]:
    """float64 (k',): the times of a line cut into more points (each on its leg of ``points``, as
    [`bvlos.workflow.flight.check_flight`][bvlos.workflow.flight.check_flight] cuts a line over terrain).

    ``points`` float64 (k, 3) and ``times_s`` (k,): the line and its times; ``dense_points`` (k', 3) and ``owner``
    int (k'-1,): the cut line, its first point the line's first, and the leg of ``points`` each of its legs lies on.
    A point's time is linear in its horizontal distance from its leg's start (a vertical leg: its end's time).
    """
    p, t = np.asarray(points, dtype=np.float64), np.asarray(times_s, dtype=np.float64)
    d, own = np.asarray(dense_points, dtype=np.float64), np.asarray(owner, dtype=np.int64)
    start, end = p[own, :2], p[own + 1, :2]
    run = np.hypot(*(end - start).T)
    along = np.hypot(*(d[1:, :2] - start).T)
    frac = np.where(run > 0, np.clip(along / np.where(run > 0, run, 1.0), 0.0, 1.0), 1.0)
    return np.concatenate([t[:1], t[own] + frac * (t[own + 1] - t[own])])


def merge_passes(passes: Sequence[ZonePass], owner: ArrayLike) -> list[ZonePass]:
    """The passes of a cut line ([`dense_times`][bvlos.plan.timing.dense_times]) on the legs of the line it was cut
    from (``owner``: the leg of each cut leg): the passes of one leg and zone become one, from
    the first's ``t_in_s`` to the last's ``t_out_s``, the margins recomputed."""
    own = np.asarray(owner, dtype=np.int64)
    out: list[ZonePass] = []
    for p in sorted(passes, key=lambda q: (int(own[q.leg]), q.subject, q.t_in_s)):
        p = replace(p, leg=int(own[p.leg]))
        last = out[-1] if out else None
        if last is not None and last.leg == p.leg and last.subject == p.subject:
            out[-1] = replace(
                last, t_out_s=p.t_out_s, next_activation_s=p.next_activation_s,
                margin_s=None if p.next_activation_s is None else p.next_activation_s - p.t_out_s,
            )  # fmt: skip
        else:
            out.append(p)
    return out
