"""SORA 2.5 operational volumes of a flown route: flight geography, contingency volume and ground-risk buffer.

Every polygon is in the grid's CRS (metres) and contains the one before it (each is the previous one buffered, round
joins and caps: computed as the line buffered by the sum of the distances, the same set); heights are metres above
ground. With ``e = fte + nse`` (``[utm] fte_m``, ``nse_m``: by default the drone's
``flight_technical_error_m`` and ``gnss_error_m``) and ``m = [utm] vertical_margin_m`` (default ``e``):

- **flight geography** FG: the plan view of the whole flown line (take-off and landing included) buffered by ``e``;
  from ``max(0, lowest altitude − m)`` to ``highest altitude + m``.
- **contingency volume** CV: FG buffered by the drone's contingency distance ``c``
  ([`Drone.contingency_distance_m`][bvlos.config.drones.Drone.contingency_distance_m]: braking at cruise speed plus the
  GNSS and flight technical errors, reused as it is); vertically FG widened by the vertical contingency
  ``v = climb_speed · reaction_time + m`` (the climb before a command to stop takes hold, plus the margin) on both
  sides, from ``max(0, FG lower − v)`` to ``FG upper + v``.
- **ground-risk buffer** GRB: CV buffered by ``g``: SORA 2.5's 1:1 rule, ``g = H_CV`` (the CV top above ground), or
  (``[utm] ground_risk_buffer = "ballistic"``) the horizontal distance of the ``[risk]`` descent model
  ([`bvlos.model.descent.descent_of`][bvlos.model.descent.descent_of]) falling from ``H_CV`` at cruise speed
  (``"paper"`` is the vertical fall: 0 m; no ``[risk]``: the ballistic descent). The GRB polygon is the whole ground
  footprint, operational volume (FG ∪ CV = CV) plus buffer; its heights are the ground to the CV top.

The lateral reach of the footprint from the line is ``e + c + g``
([`lateral_reach_m`][bvlos.plan.opvolume.lateral_reach_m]). docs/utm.md has the same, with the numbers of the presets.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import shapely
from numpy.typing import NDArray
from shapely.geometry import LineString, Point, Polygon
from shapely.geometry.base import BaseGeometry

from bvlos.config.drones import Drone
from bvlos.config.risk import RiskSettings
from bvlos.config.utm import UtmSettings
from bvlos.grid import Grid
from bvlos.model.descent import DescentMode, descent_of
from bvlos.plan.flight import FlownLine

#: The volume kinds, innermost first (``volumes.geojson``'s ``kind``).
VOLUME_KINDS: tuple[str, ...] = ("flight_geography", "contingency_volume", "ground_risk_buffer")


@dataclass(frozen=True)
class OperationalVolumes:
    """The volumes of one flown route (module docstring).

    Attributes
    ----------
    flight_geography, contingency_volume, ground_risk_buffer
        polygons in the grid's CRS, each containing the previous one; ``ground_risk_buffer`` is the whole ground
        footprint (OV + GRB).
    fg_buffer_m, contingency_m, grb_m
        their buffers, metres: ``fte + nse``, the contingency distance, the ground-risk buffer.
    fg_lower_m, fg_upper_m, cv_lower_m, cv_upper_m
        vertical limits, metres above ground.
    vertical_margin_m, vertical_contingency_m
        ``m`` and ``v`` of the module docstring, metres.
    """

    flight_geography: Polygon
    contingency_volume: Polygon
    ground_risk_buffer: Polygon
    fg_buffer_m: float
    contingency_m: float
    grb_m: float
    fg_lower_m: float
    fg_upper_m: float
    cv_lower_m: float
    cv_upper_m: float
    vertical_margin_m: float
    vertical_contingency_m: float

    @property
    def operational_volume(self) -> Polygon:
        """FG ∪ CV, the contingency volume's polygon (it contains FG)."""
        return self.contingency_volume

    @property
    def footprint(self) -> Polygon:
        """OV + GRB on the ground: the ground-risk buffer's polygon."""
        return self.ground_risk_buffer

    @property
    def lateral_reach_m(self) -> float:
        """Metres from the line to the footprint's edge: ``fte + nse + contingency + GRB``."""
        return self.fg_buffer_m + self.contingency_m + self.grb_m

    def limits(self, kind: str) -> tuple[float, float, float]:
        """``(lower_m, upper_m, buffer_m)`` of one of [`VOLUME_KINDS`][bvlos.plan.opvolume.VOLUME_KINDS]: the buffer is
        the one that kind adds to the previous (FG: ``fte + nse`` from the line)."""
        if kind == "flight_geography":
            return self.fg_lower_m, self.fg_upper_m, self.fg_buffer_m
        if kind == "contingency_volume":
            return self.cv_lower_m, self.cv_upper_m, self.contingency_m
        if kind == "ground_risk_buffer":
            return 0.0, self.cv_upper_m, self.grb_m
        raise ValueError(f"kind {kind!r} is not one of {VOLUME_KINDS}")

    def polygon(self, kind: str) -> Polygon:
        """The polygon of one of [`VOLUME_KINDS`][bvlos.plan.opvolume.VOLUME_KINDS]."""
        self.limits(kind)
        return getattr(self, kind)  # type: ignore[no-any-return]


def descent_mode(risk: RiskSettings | None) -> DescentMode:
    """The descent of the ``"ballistic"`` ground-risk buffer: the ``[risk]`` model (``"paper"``: the vertical fall),
    ``"ballistic"`` without ``[risk]``."""
    if risk is None:
        return "ballistic"
    if risk.model == "paper":
        return "vertical"
    return risk.model  # type: ignore[return-value]


def margins(aircraft: Drone, utm: UtmSettings) -> tuple[float, float, float, float]:
    """``(e, c, m, v)``: ``fte + nse``, the contingency distance, the vertical margin and the vertical contingency,
    metres (module docstring)."""
    e = utm.fte(aircraft.flight_technical_error_m) + utm.nse(aircraft.gnss_error_m)
    m = e if utm.vertical_margin_m is None else utm.vertical_margin_m
    v = aircraft.climb_speed_mps * aircraft.reaction_time_s + m
    return e, aircraft.contingency_distance_m, m, v


def ground_risk_buffer_m(
    aircraft: Drone, utm: UtmSettings, cv_top_m: float | NDArray[np.float64], *, descent: DescentMode | None = None
) -> NDArray[np.float64]:
    """The ground-risk buffer for a contingency volume whose top is ``cv_top_m`` above ground, metres (any shape):
    ``cv_top_m`` itself (1:1), or the ``descent`` model's horizontal distance from there at cruise speed (None:
    ballistic)."""
    top = np.maximum(np.asarray(cv_top_m, dtype=np.float64), 0.0)
    if utm.ground_risk_buffer == "1:1":
        return top
    return np.asarray(descent_of(aircraft, top, mode=descent or "ballistic").distance_m, dtype=np.float64)


def lateral_reach_m(
    aircraft: Drone,
    utm: UtmSettings,
    altitude_m: float | NDArray[np.float64],
    *,
    descent: DescentMode | None = None,
) -> NDArray[np.float64]:
    """Metres from the flown line to the footprint's edge for a flight whose highest point is ``altitude_m`` above
    ground (any shape): ``e + c + g`` with the CV top ``altitude + m + v``."""
    e, c, m, v = margins(aircraft, utm)
    top = np.asarray(altitude_m, dtype=np.float64) + m + v
    return e + c + ground_risk_buffer_m(aircraft, utm, top, descent=descent)


def _plan_view(points: NDArray[np.float64]) -> BaseGeometry:
    xy = np.asarray(points, dtype=np.float64)[:, :2]
    keep = np.concatenate([[True], np.any(np.diff(xy, axis=0) != 0, axis=1)])
    xy = xy[keep]
    return Point(xy[0]) if len(xy) == 1 else LineString(xy)


def _polygon(geom: BaseGeometry) -> Polygon:
    if isinstance(geom, Polygon):
        return geom
    parts = list(getattr(geom, "geoms", []))  # a buffer of a line is one polygon; the largest part otherwise
    return max(parts, key=lambda p: p.area) if parts else Polygon()


def operational_volumes(
    line: FlownLine, grid: Grid, aircraft: Drone, utm: UtmSettings, *, descent: DescentMode | None = None
) -> OperationalVolumes:
    """The operational volumes of ``line`` (module docstring).

    Parameters
    ----------
    line
        the flown line: x, y in ``grid``'s CRS and altitudes above ground, metres.
    grid
        the box (its CRS is the polygons').
    aircraft
        the drone (errors, contingency distance, climb speed, reaction time; the descent of a ballistic GRB).
    utm
        ``[utm]``.
    descent
        the descent model of a ``"ballistic"`` ground-risk buffer ([`descent_mode`][bvlos.plan.opvolume.descent_mode]
        of ``[risk]``); None: ballistic.
    """
    del grid  # the polygons are in its CRS: the line's coordinates
    return volumes_of_points(line.points, aircraft, utm, descent=descent)


def volumes_of_points(
    points: NDArray[np.float64], aircraft: Drone, utm: UtmSettings, *, descent: DescentMode | None = None
) -> OperationalVolumes:
    """[`operational_volumes`][bvlos.plan.opvolume.operational_volumes] of a polyline: float (k, 3) ``x, y`` (metres)
    and altitude above ground (metres)."""
    e, c, m, v = margins(aircraft, utm)
    z = np.asarray(points, dtype=np.float64)[:, 2]
    fg_lower, fg_upper = max(0.0, float(z.min()) - m), float(z.max()) + m
    cv_lower, cv_upper = max(0.0, fg_lower - v), fg_upper + v
    g = float(ground_risk_buffer_m(aircraft, utm, cv_upper, descent=descent))
    plan = _plan_view(points)
    # FG buffered by c is the line buffered by e + c (a disk of e plus one of c is one of e + c): buffering the line
    # again keeps the round caps exact instead of growing the polygonal ones
    fg, cv, grb = (_polygon(shapely.buffer(plan, d)) for d in (e, e + c, e + c + g))
    return OperationalVolumes(
        flight_geography=fg, contingency_volume=cv, ground_risk_buffer=grb,
        fg_buffer_m=e, contingency_m=c, grb_m=g,
        fg_lower_m=fg_lower, fg_upper_m=fg_upper, cv_lower_m=cv_lower, cv_upper_m=cv_upper,
        vertical_margin_m=m, vertical_contingency_m=v,
    )  # fmt: skip


def footprint_cells(polygon: BaseGeometry, grid: Grid) -> tuple[NDArray[np.int64], NDArray[np.int64]]:
    """The ground cells whose square touches ``polygon`` (grid CRS), within the grid: ``(rows, cols)``, int64 (k,)
    each."""
    if polygon.is_empty:
        return np.zeros(0, np.int64), np.zeros(0, np.int64)
    xmin, _, _, ymax = grid.bounds
    ell = grid.cell_size
    m, n = grid.shape
    x0, y0, x1, y1 = polygon.bounds
    c0, c1 = max(0, int(np.floor((x0 - xmin) / ell))), min(n - 1, int(np.floor((x1 - xmin) / ell)))
    r0, r1 = max(0, int(np.floor((ymax - y1) / ell))), min(m - 1, int(np.floor((ymax - y0) / ell)))
    if c1 < c0 or r1 < r0:
        return np.zeros(0, np.int64), np.zeros(0, np.int64)
    grid_rows, grid_cols = np.meshgrid(np.arange(r0, r1 + 1), np.arange(c0, c1 + 1), indexing="ij")
    rows, cols = grid_rows.ravel(), grid_cols.ravel()
    left, top = xmin + cols * ell, ymax - rows * ell
    boxes = shapely.box(left, top - ell, left + ell, top)
    shapely.prepare(polygon)
    hit = shapely.intersects(polygon, boxes)
    return rows[hit].astype(np.int64), cols[hit].astype(np.int64)
