"""Take-off and landing sites an operator accepts ([model §10.11][decision-tola]).

A site (a point in the grid's CRS) breaks a rule ([`bvlos.config.tola.TolaRule`][bvlos.config.tola.TolaRule]) when a
feature the rule's selector matches lies closer than the rule's distance: the plan-view distance to a line, 0
inside an area. Features tagged ``tunnel=*`` (not ``no``), ``location=underground`` or a negative ``layer`` are
underground and bear on no site. A site on a roof (``start_on_roof`` / ``goal_on_roof``) breaks no footprint rule
of a building ([`ROOF_KEYS`][bvlos.config.tola.ROOF_KEYS]), and a floating feature (``min_height``) only when its
``min_height`` is above the roof.

[`acceptable_cells`][bvlos.plan.sites.acceptable_cells] marks the ground cells of windows around the sites whose
centres break no rule, with [`SUGGESTION_MARGIN_M`][bvlos.plan.sites.SUGGESTION_MARGIN_M] to spare, for the nearest
acceptable point ([`bvlos.plan.flight.nearest_clear_cell`][bvlos.plan.flight.nearest_clear_cell]).

Cost: one STRtree per rule over the features read near the sites (the windows of
[`bvlos.io.osmsites`][bvlos.io.osmsites]); a site is a nearest-feature query per rule, a window of k cells one
``dwithin`` query of k points per rule.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import geopandas as gpd
import numpy as np
import shapely
from numpy.typing import NDArray

from bvlos.config.tola import ROOF_KEYS, TolaRule, active_rules
from bvlos.grid import Grid

#: A suggested point keeps this much more than each rule's distance, metres (its coordinates are rounded).
SUGGESTION_MARGIN_M = 1.0
#: Half-side of the square around each site whose features are read and whose cells may be suggested, metres.
SITE_WINDOW_M = 300.0


@dataclass(frozen=True)
class Breach:
    """A rule a site breaks: the rule, the feature (``man_made=canopy way 28908670``) and its distance, metres."""

    rule: TolaRule
    feature: str
    distance_m: float

    def __str__(self) -> str:
        key, _, values = self.rule.selector.partition("=")
        parts = values.split("|")
        short = self.rule.selector if len(parts) <= 3 else f"{key}={'|'.join(parts[:3])}|…"
        return f"{self.feature} at {self.distance_m:.1f} m (rule '{short}': {self.rule.distance_m:g} m)"


@dataclass(frozen=True)
class _RuleFeatures:
    rule: TolaRule
    geoms: NDArray[np.object_]
    labels: list[str]
    min_height: NDArray[np.float64]  # NaN: not floating
    tree: shapely.STRtree


def _underground(tags: dict[str, str | None]) -> bool:
    tunnel = tags.get("tunnel")
    if tunnel is not None and tunnel.strip().lower() != "no":
        return True
    if (tags.get("location") or "").strip().lower() == "underground":
        return True
    try:
        return float(tags.get("layer") or 0) < 0
    except ValueError:
        return False


def _metres(value: str | None) -> float:
    try:
        return float(str(value).replace("m", "").strip())
    except ValueError:
        return float("nan")


@dataclass(frozen=True)
class SiteFeatures:
    """The features near the sites, in the grid's CRS, grouped by the rules that are on (from
    [`read_osm_site_features`][bvlos.io.osmsites.read_osm_site_features])."""

    by_rule: tuple[_RuleFeatures, ...]
    windows: tuple[tuple[float, float, float, float], ...]  # grid CRS (xmin, ymin, xmax, ymax)

    @classmethod
    def from_frame(
        cls, frame: gpd.GeoDataFrame, grid: Grid, rules: tuple[TolaRule, ...], windows: tuple[tuple[float, ...], ...]
    ) -> SiteFeatures:
        """``frame``: ``osm_type``, ``osm_id``, ``tags`` (dict) and geometry, any CRS; ``windows``: grid CRS boxes."""
        projected = frame.to_crs(grid.crs) if len(frame) else frame
        tags = list(projected["tags"]) if len(frame) else []
        ground = np.array([not _underground(t) for t in tags], dtype=bool)
        out = []
        for rule in active_rules(rules):
            pick = np.array([bool(g) and rule.matches(t.get) for g, t in zip(ground, tags, strict=True)], dtype=bool)
            idx = np.flatnonzero(pick)
            geoms = np.asarray(projected.geometry.values[idx], dtype=object) if idx.size else np.empty(0, object)
            labels = [
                f"{rule.key}={tags[i][rule.key]} {projected['osm_type'].iloc[i]} {projected['osm_id'].iloc[i]}"
                for i in idx
            ]
            heights = np.array([_metres(tags[i].get("min_height")) for i in idx], dtype=float)
            out.append(_RuleFeatures(rule, geoms, labels, heights, shapely.STRtree(geoms)))
        return cls(by_rule=tuple(out), windows=tuple(tuple(map(float, w)) for w in windows))  # type: ignore[misc]

    def _applies(self, rf: _RuleFeatures, on_roof: bool, surface_m: float) -> NDArray[np.bool_]:
        """Which of a rule's features bear on a site on the ground, or on a roof ``surface_m`` high."""
        if not on_roof:
            return np.ones(len(rf.geoms), dtype=bool)
        if rf.rule.key in ROOF_KEYS:
            return np.zeros(len(rf.geoms), dtype=bool)
        return ~(rf.min_height <= surface_m + 1e-6)

    def breaches(self, points: NDArray[np.float64], *, on_roof: bool = False, surface_m: float = 0.0) -> list[Breach]:
        """Every rule a site breaks, nearest first, each with its nearest feature; a distance is the smallest from
        any of ``points`` (float (k, 2), grid CRS: the mission's point and the centre of its cell, where the
        column stands)."""
        pts = shapely.points(np.asarray(points, dtype=float).reshape(-1, 2))
        out: list[Breach] = []
        for rf in self.by_rule:
            if not len(rf.geoms):
                continue
            use = self._applies(rf, on_roof, surface_m)
            p_idx, f_idx = rf.tree.query(pts, predicate="dwithin", distance=rf.rule.distance_m)
            keep = use[f_idx]
            if not keep.any():
                continue
            d = shapely.distance(pts[p_idx[keep]], rf.geoms[f_idx[keep]])
            best = int(np.argmin(d))
            if d[best] < rf.rule.distance_m:
                out.append(Breach(rf.rule, rf.labels[int(f_idx[keep][best])], float(d[best])))
        out.sort(key=lambda b: (b.distance_m, b.feature, b.rule.selector))
        return out


def acceptable_cells(sites: SiteFeatures, grid: Grid, *, margin_m: float = SUGGESTION_MARGIN_M) -> NDArray[np.bool_]:
    """bool (m, n): the ground cells whose centres lie inside a site's window, farther from its edge than the
    largest rule distance plus ``margin_m`` (features beyond a window were not read), and break no rule (on the
    ground) with ``margin_m`` to spare; every other cell is False."""
    ok = np.zeros(grid.shape, dtype=bool)
    xmin, _, _, ymax = grid.bounds
    ell = grid.cell_size
    reach = max((rf.rule.distance_m for rf in sites.by_rule), default=0.0) + margin_m
    for wx0, wy0, wx1, wy1 in sites.windows:
        wx0, wy0, wx1, wy1 = wx0 + reach, wy0 + reach, wx1 - reach, wy1 - reach
        # the cells whose centres xmin + (c + ½)ℓ, ymax − (r + ½)ℓ lie in the shrunk window
        c0, c1 = max(math.ceil((wx0 - xmin) / ell - 0.5), 0), min(math.floor((wx1 - xmin) / ell - 0.5) + 1, grid.width)
        r0, r1 = max(math.ceil((ymax - wy1) / ell - 0.5), 0), min(math.floor((ymax - wy0) / ell - 0.5) + 1, grid.height)
        if c0 >= c1 or r0 >= r1:
            continue
        cols, rows = np.meshgrid(np.arange(c0, c1), np.arange(r0, r1))
        x, y = grid.centre_of(cols.ravel(), rows.ravel())
        pts = shapely.points(np.column_stack([x, y]))
        good = np.ones(pts.size, dtype=bool)
        for rf in sites.by_rule:
            if len(rf.geoms):
                p_idx, _ = rf.tree.query(pts, predicate="dwithin", distance=rf.rule.distance_m + margin_m)
                good[p_idx] = False
        ok[rows.ravel(), cols.ravel()] |= good
    return ok
