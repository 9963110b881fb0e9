"""Flown lines checked against the original vector inputs ([model §9][model-flight], *Verification*).

The planner works on cubes; this module checks the line the drone will fly against the vectors the
cubes were made from, so a rounding in the rasters cannot hide a collision.

Conventions
    A **flown line** is float64 (k, 3): ``x, y`` in the CRS of the [`Volumes`][bvlos.plan.verify.Volumes] (projected,
    metres) and the altitude in metres above ground (the box is flat). Leg ``i`` is the straight
    segment from point ``i`` to point ``i + 1``, so there are ``k - 1`` legs; the altitude is linear
    along a leg. A leg whose two ends have the same ``x, y`` is vertical.

    **Take-off and landing legs** (the caller names them by index) are exempt from the altitude
    bounds. They are checked against zones with the zone buffer, and against the bare obstacles
    (footprint and top, no clearances) unless ``clear_terminal_legs`` is set: a take-off from a
    roof starts at the roof's top, and one beside a wall may start within the horizontal clearance.

    An **obstacle volume** is the footprint buffered by ``horizontal_clearance_m`` and extruded from
    ``min_height - clearance_m`` (the ground when that is ≤ 0) to ``height + clearance_m``. A
    **zone volume** is the zone buffered by ``zone_buffer_m`` from ``lower_m`` (NaN: the ground) to
    ``upper_m`` (NaN: unlimited). A leg violates a volume when the altitude over a part of it whose
    plan view is inside the buffered shape overlaps the volume's vertical range by more than the
    tolerance; touching a limit is allowed.

Zone limits over terrain
    A limit referenced to AMSL (EGM96) or to the WGS 84 ellipsoid (zone table ``lower_ref`` / ``upper_ref``)
    needs the ground: with ``ground_amsl`` (the ground each point's altitude is measured from, metres AMSL,
    [`FlownLine.ground_amsl`][bvlos.plan.flight.FlownLine]) it is brought into each leg's frame on the safe side,
    ``A − max(ground at the leg's ends)`` for a lower limit and ``A − min(...)`` for an upper one (the flown
    AMSL altitude is linear along the leg, and so is the ground it is measured from, between those two). A WGS84
    limit is first made AMSL with the EGM96 undulation ``N`` of the zone, the largest of its bounding box's
    corners and representative point for a lower limit, the smallest for an upper one (``N`` changes by less
    than a metre per kilometre). Without ``ground_amsl`` every limit is read as metres above ground, as over
    flat ground. AGL limits are compared with the altitude above the point's ground either way.

How much ("by_how_much")
    For a volume: the smallest of three corrections of the offending piece of the leg (a
    straight run of it inside the buffered shape): raise it (``top - lowest altitude``, "too
    low"), lower it (``highest altitude - bottom``, "too high", only for volumes that start
    above the ground) or move it sideways (the horizontal clearance minus the signed distance
    from the footprint of its worst point, "too close sideways"; inside the footprint the
    distance counts negative). Of the pieces of one leg in one volume the worst is reported, with
    its point. For the altitude bounds: the metres below the minimum or above the ceiling.

Geofence
    ``fence`` holds the shapes a geofence's exclusion polygons cover (the zones that block every height, as read):
    every leg, waypoints included, must keep ``braking_distance_m`` from each in plan view, so that an autopilot
    predicting where it would stop from cruise speed never finds that point inside the fence. A leg that comes closer
    is one ``geofence`` violation per shape, at its nearest point, by how much closer ("too close sideways").

Timed zones
    A zone with a schedule is checked at the line's own times by
    [`check_timed_zones`][bvlos.plan.timing.check_timed_zones], on the volume
    [`zone_entries`][bvlos.plan.verify.zone_entries] finds (the one ``verify_line`` tests), with the fraction of each
    leg inside it.

Coverage and dependability
    The coverage check takes a callable (``covered``) that says which sampled points of the line
    have a link; the dependability check needs the planner's scores and is left to the caller,
    which builds [`Violation`][bvlos.plan.verify.Violation] objects with ``what="dependability"`` itself.

Notes
-----
Candidate volumes come from an STRtree query per leg (``dwithin`` the buffer), and only those
candidates are buffered, so the cost follows the number of legs near an obstacle, not the size of
the tables. The buffered shapes are circumscribed (their polygon edges lie outside the round
buffer, by at most 0.03 % of its width); the exact distance to the footprint decides who is in
breach, so the approximation never makes a violation; it may lengthen a piece of a sloping leg by as
much, which can overstate the correction by that much times the slope. Inside a footprint the depth
is sampled every 0.25 m at most (and at most 2,001 points per piece).
"""

from __future__ import annotations

import logging
import math
from collections.abc import Callable, Collection
from dataclasses import dataclass, field
from typing import Any, cast

import geopandas as gpd
import numpy as np
import pandas as pd
import shapely
from numpy.typing import ArrayLike, NDArray
from pyproj import CRS, Transformer

from bvlos.config.rules import LOWER_REF, UPPER_REF
from bvlos.datums import AMSL_DATUM, undulation
from bvlos.errors import InputError

log = logging.getLogger(__name__)

#: The kinds of violation.
WHATS = (
    "obstacle",
    "zone",
    "geofence",
    "terrain",
    "altitude",
    "coverage",
    "dependability",
    "endurance",
    "not checkable",
    "intent",
    "intent conflict",
)
#: Altitudes and distances within this many metres of a limit are allowed.
TOLERANCE_M = 1e-6
#: Segments per quarter circle of the buffers; the radius is enlarged so the polygon encloses the circle.
QUAD_SEGS = 32
_CIRCUMSCRIBE = 1.0 / math.cos(math.pi / (4 * QUAD_SEGS))
#: Sampling step (metres) and most samples per piece of the depth inside a footprint.
DEPTH_STEP_M, DEPTH_SAMPLES = 0.25, 2001


@dataclass(frozen=True)
class Violation:
    """One way a flown line breaks a rule; ``str(v)`` is one line for a log or the CLI.

    Attributes
    ----------
    mission
        The mission's name.
    leg
        Index of the leg (0 = from point 0 to point 1), or None for a rule of the whole flight.
    what
        One of [`WHATS`][bvlos.plan.verify.WHATS].
    detail
        What happens, e.g. ``"enters building way/123 (top 24.0 m + 5.0 m clearance) at 12.3 m above ground"``.
    by_how_much
        The size of the breach in ``unit`` (≥ 0; ``inf`` when no finite correction exists).
    how
        What the amount means: ``"too low"``, ``"too high"``, ``"too close sideways"``, ``"over"``, ``"uncovered"``.
    unit
        ``"m"``, ``"min"`` or ``"relative"`` (a fraction, printed as a percentage).
    x, y
        The worst point in the CRS of the line (metres), NaN when the rule has no point.
    altitude_m
        Altitude above ground at the worst point, NaN when none.
    lon, lat
        The worst point in WGS 84 degrees, NaN when the CRS is unknown or there is no point.
    subject
        The obstacle or zone broken (its label), or None.
    """

    mission: str
    leg: int | None
    what: str
    detail: str
    by_how_much: float
    how: str
    unit: str = "m"
    x: float = math.nan
    y: float = math.nan
    altitude_m: float = math.nan
    lon: float = math.nan
    lat: float = math.nan
    subject: str | None = None

    def __post_init__(self) -> None:
        if self.what not in WHATS:
            raise ValueError(f"Violation.what = {self.what!r}; expected one of {WHATS}")
        if self.unit not in ("m", "min", "relative"):
            raise ValueError(f"Violation.unit = {self.unit!r}; expected 'm', 'min' or 'relative'")

    @property
    def text(self) -> str:
        """The one-line message ([`violation_text`][bvlos.plan.verify.violation_text])."""
        return violation_text(self)

    def __str__(self) -> str:
        return violation_text(self)


def violation_text(v: Violation) -> str:
    """One human line for a violation.

    E.g. ``"mission 'a' leg 3: enters building way/123 (top 24.0 m + 5.0 m clearance) at 12.3 m above
    ground, 16.7 m too low, at 24.94121 E 60.17020 N"``.
    """
    head = f"mission '{v.mission}'" + (f" leg {v.leg}" if v.leg is not None else "")
    if v.what == "not checkable":  # a figure bvlos cannot recompute: no amount
        return f"{head}: {v.detail}"
    if v.unit == "relative":
        amount = f"{100 * v.by_how_much:.1f}% {v.how}"
    else:
        amount = f"{v.by_how_much:.1f} {v.unit} {v.how}"
    parts = [f"{head}: {v.detail}", amount]
    if math.isfinite(v.lon) and math.isfinite(v.lat):
        parts.append(f"at {abs(v.lon):.5f} {'E' if v.lon >= 0 else 'W'} {abs(v.lat):.5f} {'N' if v.lat >= 0 else 'S'}")
    elif math.isfinite(v.x) and math.isfinite(v.y):
        parts.append(f"at x {v.x:.1f} y {v.y:.1f}")
    return ", ".join(parts)


# ----------------------------------------------------------------------------------------------
# The volumes


@dataclass(frozen=True, eq=False)
class Volumes:
    """Obstacle and zone volumes, prepared once for many lines ([`build_volumes`][bvlos.plan.verify.build_volumes]).

    Attributes
    ----------
    crs
        The projected CRS of the shapes and of the lines to check.
    obstacles, zones
        object (p,), (q,): footprints and zone shapes, unbuffered, in ``crs``.
    height, min_height
        float64 (p,): top and floor of each obstacle, metres above ground (floor 0 = from the ground).
    lower, upper
        float64 (q,): vertical limits of each zone, metres above ``lower_ref`` / ``upper_ref``
        (``-inf``/``inf`` = unlimited).
    obstacle_labels, zone_labels
        [`VolumeLabels`][bvlos.plan.verify.VolumeLabels] (p,), (q,): the names used in messages, e.g. ``"building
        way/123"``,
        ``"zone 'EFR12'"`` (``labels[i]``, made when asked for).
    horizontal_clearance_m, clearance_m, zone_buffer_m
        The clearances, metres.
    lower_ref, upper_ref
        str (q,): ``"AGL"``, ``"AMSL"`` or ``"WGS84"`` of each limit; empty = all AGL. Over flat ground (no
        ``ground_amsl`` given to [`verify_line`][bvlos.plan.verify.verify_line]) every limit is read as AGL.
    """

    crs: CRS | None
    obstacles: NDArray[np.object_]
    height: NDArray[np.float64]
    min_height: NDArray[np.float64]
    obstacle_labels: VolumeLabels
    zones: NDArray[np.object_]
    lower: NDArray[np.float64]
    upper: NDArray[np.float64]
    zone_labels: VolumeLabels
    horizontal_clearance_m: float = 0.0
    clearance_m: float = 0.0
    zone_buffer_m: float = 0.0
    lower_ref: NDArray[np.str_] = field(default_factory=lambda: np.zeros(0, dtype="<U5"))
    upper_ref: NDArray[np.str_] = field(default_factory=lambda: np.zeros(0, dtype="<U5"))
    _obstacle_tree: shapely.STRtree = field(init=False, repr=False)
    _zone_tree: shapely.STRtree = field(init=False, repr=False)

    def __post_init__(self) -> None:
        for name in ("lower_ref", "upper_ref"):
            refs = np.asarray(getattr(self, name), dtype="<U5")
            object.__setattr__(self, name, refs if refs.size else np.full(len(self.zones), "AGL", dtype="<U5"))
        object.__setattr__(self, "_obstacle_tree", shapely.STRtree(self.obstacles))
        object.__setattr__(self, "_zone_tree", shapely.STRtree(self.zones))

    @property
    def lower_sea(self) -> NDArray[np.bool_]:
        """bool (q,): the lower limit is AMSL or WGS84."""
        return np.asarray(self.lower_ref != "AGL")

    @property
    def upper_sea(self) -> NDArray[np.bool_]:
        """bool (q,): the upper limit is AMSL or WGS84."""
        return np.asarray(self.upper_ref != "AGL")

    def limits_amsl(self) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
        """float64 (q,) twice: ``lower``, ``upper`` with every WGS84 limit made AMSL (EGM96) on the safe side (module
        docstring); AGL and AMSL limits as they are. Computed once."""
        cached = self.__dict__.get("_limits_amsl")
        if cached is not None:
            return cast(tuple[NDArray[np.float64], NDArray[np.float64]], cached)
        lower, upper = self.lower.copy(), self.upper.copy()
        wgs = (self.lower_ref == "WGS84") | (self.upper_ref == "WGS84")
        if wgs.any() and self.crs is not None:
            n_max, n_min = _undulation_range(self.zones[wgs], self.crs)
            lower[wgs] = np.where(self.lower_ref[wgs] == "WGS84", lower[wgs] - n_max, lower[wgs])
            upper[wgs] = np.where(self.upper_ref[wgs] == "WGS84", upper[wgs] - n_min, upper[wgs])
        object.__setattr__(self, "_limits_amsl", (lower, upper))
        return lower, upper


def _column(gdf: gpd.GeoDataFrame, name: str) -> pd.Series:
    return gdf[name] if name in gdf else pd.Series(None, index=gdf.index, dtype=object)


def _present(values: pd.Series) -> NDArray[np.bool_]:
    return (values.notna() & (values.astype(str).str.strip() != "")).to_numpy()


def _ident_text(value: object) -> str:
    """An id as text: a float that is a whole number (an id column with gaps) without its ``.0``."""
    if isinstance(value, float) and value.is_integer():
        return str(int(value))
    return str(value)


def volume_labels(gdf: pd.DataFrame, noun: str) -> NDArray[np.object_]:
    """The name of each row in messages; object (p,).

    A ``label`` column is used as it is. Otherwise ``<noun> <id>[ '<name>']`` where the noun is the
    row's ``kind`` when it has one, else ``building`` for a row with a ``building`` or
    ``building:part`` tag, else ``noun``; the id is ``osm_type/osm_id``, else ``osm_id``, else the
    ``name`` alone, else ``#<index label>``.
    """
    if "label" in gdf:
        return gdf["label"].astype(str).to_numpy(dtype=object)
    kind, name = _column(gdf, "kind"), _column(gdf, "name")
    is_building = _present(_column(gdf, "building")) | _present(_column(gdf, "building:part"))
    osm_type, osm_id = _column(gdf, "osm_type"), _column(gdf, "osm_id")
    has_kind, has_name, has_id, has_type = _present(kind), _present(name), _present(osm_id), _present(osm_type)
    word = pd.Series(np.where(has_kind, kind.astype(str), np.where(is_building, "building", noun)), dtype=object)
    number = pd.Series([_ident_text(v) for v in osm_id], dtype=object)
    with_type = pd.Series(osm_type.astype(str).to_numpy(), dtype=object) + "/" + number
    quoted = "'" + pd.Series(name.astype(str).to_numpy(), dtype=object) + "'"
    ident = pd.Series(np.where(has_type, with_type, number), dtype=object)
    ident = ident + pd.Series(np.where(has_name, " " + quoted, ""), dtype=object)
    index = pd.Series(["#" + str(i) for i in gdf.index], dtype=object)
    ident = np.where(has_id, ident, np.where(has_name, quoted, index))
    return (word + " " + pd.Series(ident, dtype=object)).to_numpy(dtype=object)


class VolumeLabels:
    """The [`volume_labels`][bvlos.plan.verify.volume_labels] of a table's rows, each made when it is asked for: a city
    has 10⁵ obstacles
    and a report names a few."""

    def __init__(self, gdf: pd.DataFrame, noun: str) -> None:
        self._gdf, self._noun = gdf, noun

    def __len__(self) -> int:
        return len(self._gdf)

    @property
    def index(self) -> pd.Index:
        """The index labels, in the table given to [`build_volumes`][bvlos.plan.verify.build_volumes], of the rows
        kept (a zone that does not block, or whose limits cannot hold a drone, is left out)."""
        return self._gdf.index

    def __getitem__(self, i: int) -> str:
        return str(volume_labels(self._gdf.iloc[[int(i)]], self._noun)[0])

    def first(self, mask: NDArray[np.bool_], k: int) -> list[str]:
        """The labels of the first ``k`` rows where ``mask`` is True."""
        return [str(v) for v in volume_labels(self._gdf.iloc[np.flatnonzero(mask)[:k]], self._noun)]


def _numbers(gdf: pd.DataFrame, name: str) -> NDArray[np.float64]:
    if name not in gdf:
        return np.full(len(gdf), np.nan)
    return pd.to_numeric(gdf[name], errors="coerce").to_numpy(dtype=float)


def _in_crs(gdf: gpd.GeoDataFrame, crs: CRS, what: str) -> gpd.GeoDataFrame:
    if gdf.crs is None:
        raise InputError(f"{what} have no CRS; set one (GeoDataFrame.set_crs) before verifying")
    gdf = gdf if gdf.crs == crs else gdf.to_crs(crs)
    geoms = gdf.geometry
    return gdf[(geoms.notna() & ~geoms.is_empty).to_numpy()]


def _obstacle_table(
    obstacles: gpd.GeoDataFrame | None, crs: CRS, missing_height_m: float | None
) -> tuple[NDArray[np.object_], NDArray[np.float64], NDArray[np.float64], VolumeLabels]:
    if obstacles is None or obstacles.empty:
        return np.empty(0, dtype=object), np.empty(0), np.empty(0), VolumeLabels(pd.DataFrame(), "obstacle")
    if "height" not in obstacles:
        raise InputError("obstacles have no 'height' column (metres above ground of the top); add one")
    gdf = _in_crs(obstacles, crs, "obstacles")
    labels = VolumeLabels(gdf, "obstacle")
    height = _numbers(gdf, "height")
    missing = ~np.isfinite(height)
    if missing.any():
        if missing_height_m is None:
            names = ", ".join(labels.first(missing, 5)) + (", ..." if missing.sum() > 5 else "")
            raise InputError(
                f"{int(missing.sum()):,} obstacles have no height ({names}); fill the 'height' column "
                "(e.g. bvlos.ingest.heights.building_heights) or pass missing_height_m"
            )
        height = np.where(missing, missing_height_m, height)
    floor = np.nan_to_num(_numbers(gdf, "min_height"), nan=0.0)
    floor = np.where((floor > 0) & (floor < height), floor, 0.0)  # a floor at or above the top: from the ground
    return gdf.geometry.to_numpy(), height, floor, labels


def _zone_table(
    zones: gpd.GeoDataFrame | None, crs: CRS
) -> tuple[NDArray[np.object_], NDArray[np.float64], NDArray[np.float64], VolumeLabels, NDArray, NDArray]:
    if zones is None or zones.empty:
        none = np.zeros(0, dtype="<U5")
        return np.empty(0, dtype=object), np.empty(0), np.empty(0), VolumeLabels(pd.DataFrame(), "zone"), none, none
    gdf = _in_crs(zones, crs, "zones")
    if "blocks" in gdf:
        flags = gdf["blocks"].astype(object).where(gdf["blocks"].notna(), True)  # a missing flag blocks
        gdf = gdf[flags.astype(bool).to_numpy()]
    lower = np.nan_to_num(_numbers(gdf, "lower_m"), nan=-np.inf)
    upper = np.nan_to_num(_numbers(gdf, "upper_m"), nan=np.inf)
    lower_ref = _references(gdf, LOWER_REF, lower)
    upper_ref = _references(gdf, UPPER_REF, upper)
    keep = (lower <= upper) | (lower_ref != upper_ref)  # limits in two frames cannot be compared without the ground
    gdf = gdf[keep]
    geoms = gdf.geometry.to_numpy()
    return geoms, lower[keep], upper[keep], VolumeLabels(gdf, "zone"), lower_ref[keep], upper_ref[keep]


def _references(gdf: pd.DataFrame, column: str, values: NDArray[np.float64]) -> NDArray[np.str_]:
    """``"AGL"``, ``"AMSL"`` or ``"WGS84"`` per row (AGL when the column or the value is missing, or unlimited)."""
    if column not in gdf:
        return np.full(len(gdf), "AGL", dtype="<U5")
    refs = gdf[column].astype(object).where(gdf[column].notna(), "AGL")
    out = np.asarray([str(r).strip().upper() or "AGL" for r in refs], dtype="<U5")
    out[~np.isfinite(values)] = "AGL"
    bad = sorted(set(out.tolist()) - {"AGL", "AMSL", "WGS84"})
    if bad:
        raise InputError(f"zone {column} {bad[0]!r} is not one of AGL, AMSL, WGS84; fix the zone table")
    return out


def _undulation_range(geoms: NDArray[np.object_], crs: CRS) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """float64 (r,) twice: the largest and the smallest EGM96 undulation over each shape's bounding-box corners and
    representative point, metres."""
    x0, y0, x1, y1 = shapely.bounds(geoms).T
    rep = shapely.point_on_surface(geoms)
    xs = np.stack([x0, x1, x1, x0, shapely.get_x(rep)], axis=1)
    ys = np.stack([y0, y0, y1, y1, shapely.get_y(rep)], axis=1)
    lon, lat = Transformer.from_crs(crs, "EPSG:4326", always_xy=True).transform(xs, ys)
    n = undulation(AMSL_DATUM, lon, lat)
    return n.max(axis=1), n.min(axis=1)


def build_volumes(
    obstacles: gpd.GeoDataFrame | None,
    zones: gpd.GeoDataFrame | None,
    *,
    crs: Any,
    horizontal_clearance_m: float = 0.0,
    clearance_m: float = 0.0,
    zone_buffer_m: float = 0.0,
    missing_height_m: float | None = None,
) -> Volumes:
    """Obstacle and zone volumes in ``crs``, ready for [`verify_line`][bvlos.plan.verify.verify_line].

    Parameters
    ----------
    obstacles
        Footprints (polygons; any CRS, reprojected to ``crs``) with ``height`` (metres above
        ground of the tallest top), optionally ``min_height`` (metres; the floor of a part that
        starts above ground; NaN, ≤ 0 or ≥ height = from the ground), and for the labels
        ``label`` or ``kind``/``building``/``osm_type``/``osm_id``/``name``
        ([`volume_labels`][bvlos.plan.verify.volume_labels]). Buildings and other obstacles may be concatenated into one
        table.
    zones
        Zone shapes (any CRS) with optional ``lower_m``/``upper_m`` (metres, NaN = unlimited) above
        ``lower_ref``/``upper_ref`` (``"AGL"``, the default, ``"AMSL"`` or ``"WGS84"``; a WGS84 limit is made AMSL
        when a line is checked over terrain, module docstring), ``blocks`` (False rows are skipped, a missing value
        blocks) and ``name``.
    crs
        The projected CRS of the lines (the grid's), anything `pyproj.CRS` accepts.
    horizontal_clearance_m, clearance_m
        Obstacle footprints are buffered by the first; the second is added above the top and
        taken off the floor. Metres, ≥ 0.
    zone_buffer_m
        Zones are buffered by it, metres, ≥ 0.
    missing_height_m
        The height of an obstacle whose ``height`` is NaN; None (default) makes such a row an
        [`InputError`][bvlos.errors.InputError] naming it: an obstacle of unknown height cannot be
        verified, and the height rules of [`bvlos.ingest.heights`][bvlos.ingest.heights] never leave one.

    Raises
    ------
    ValueError
        a geographic ``crs`` or a negative clearance.
    InputError
        a table without a CRS, obstacles without ``height``, a NaN height (see ``missing_height_m``).
    """
    crs = CRS.from_user_input(crs)
    if crs.is_geographic:
        raise ValueError(f"crs = {crs.name}: verification needs a projected CRS in metres (the grid's)")
    for name, value in (
        ("horizontal_clearance_m", horizontal_clearance_m),
        ("clearance_m", clearance_m),
        ("zone_buffer_m", zone_buffer_m),
    ):
        if not (math.isfinite(value) and value >= 0):
            raise ValueError(f"{name} = {value}; expected a number of metres ≥ 0")
    geoms, height, floor, o_labels = _obstacle_table(obstacles, crs, missing_height_m)
    zgeoms, lower, upper, z_labels, lower_ref, upper_ref = _zone_table(zones, crs)
    log.debug("verification volumes: %s obstacles, %s zones", f"{len(geoms):,}", f"{len(zgeoms):,}")
    return Volumes(
        crs=crs, obstacles=geoms, height=height, min_height=floor, obstacle_labels=o_labels,
        zones=zgeoms, lower=lower, upper=upper, zone_labels=z_labels,
        horizontal_clearance_m=float(horizontal_clearance_m), clearance_m=float(clearance_m),
        zone_buffer_m=float(zone_buffer_m), lower_ref=lower_ref, upper_ref=upper_ref,
    )  # fmt: skip


# ----------------------------------------------------------------------------------------------
# Legs against volumes


@dataclass(frozen=True)
class _Hits:
    """The worst piece of every (leg, volume) pair in breach, arrays of one length."""

    leg: NDArray[np.int64]
    volume: NDArray[np.int64]
    by: NDArray[np.float64]
    how: NDArray[np.int64]  # 0 too low, 1 too high, 2 too close sideways
    x: NDArray[np.float64]
    y: NDArray[np.float64]
    alt: NDArray[np.float64]
    enter: NDArray[np.float64]  # the first and last fraction of the leg inside the volume (every piece in breach)
    leave: NDArray[np.float64]


_HOW = ("too low", "too high", "too close sideways")


def _leg_geometries(a: NDArray[np.float64], b: NDArray[np.float64], vertical: NDArray[np.bool_]) -> NDArray:
    out = np.empty(len(a), dtype=object)
    out[vertical] = shapely.points(a[vertical, :2])
    if (~vertical).any():
        out[~vertical] = shapely.linestrings(np.stack([a[~vertical, :2], b[~vertical, :2]], axis=1))
    return out


def _first_of_groups(group: NDArray[np.int64]) -> NDArray[np.int64]:
    """Start index of each run of equal values in a sorted array."""
    return np.flatnonzero(np.r_[True, group[1:] != group[:-1]])


def _signed_distance(
    sub: NDArray[np.object_], shapes: NDArray[np.object_], tol: float
) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """Least signed distance (negative inside) of each geometry of ``sub`` from ``shapes``, and its point (r, 2)."""
    dist = shapely.distance(sub, shapes)
    worst = np.empty((len(sub), 2))
    out = dist.copy()
    outside = dist > tol
    if outside.any():
        near = shapely.shortest_line(sub[outside], shapes[outside])
        worst[outside] = shapely.get_coordinates(shapely.get_point(near, 0))
    inside = np.flatnonzero(~outside)
    if inside.size:
        lines = shapely.get_type_id(sub[inside]) == 1
        lengths = np.where(lines, shapely.length(sub[inside]), 0.0)
        counts = np.clip(np.ceil(lengths / DEPTH_STEP_M).astype(np.int64) + 1, 1, DEPTH_SAMPLES)
        owner = np.repeat(np.arange(inside.size), counts)
        first = np.r_[0, np.cumsum(counts)[:-1]]
        frac = (np.arange(owner.size) - first[owner]) / np.maximum(counts[owner] - 1, 1)
        pts = sub[inside][owner]  # a point stays itself; a line is sampled
        on_line = lines[owner]
        pts[on_line] = shapely.line_interpolate_point(pts[on_line], frac[on_line], normalized=True)
        owners = shapes[inside][owner]
        within = shapely.intersects(pts, owners)
        depth = shapely.distance(pts, shapely.boundary(owners))
        signed = np.where(within, -depth, shapely.distance(pts, owners))
        order = np.lexsort((signed, owner))
        best = order[_first_of_groups(owner[order])]
        out[inside] = signed[best]
        worst[inside] = shapely.get_coordinates(pts[best])
    return out, worst


def _volume_hits(
    a: NDArray[np.float64],
    b: NDArray[np.float64],
    legs: NDArray[np.int64],
    shapes: NDArray[np.object_],
    tree: shapely.STRtree,
    bottom: NDArray[np.float64],
    top: NDArray[np.float64],
    buffer_m: float,
    tol: float,
    shift: tuple[NDArray[np.float64], NDArray[np.float64]] | None = None,
) -> _Hits:
    """Breaches of the legs ``legs`` (ends ``a[legs]``, ``b[legs]``) of the volumes ``shapes`` buffered by ``buffer_m``
    from ``bottom`` to ``top`` (metres above ground; ``bottom`` ≤ 0 = from the ground). ``shift``: float64
    (n_legs, q) twice, metres taken off ``bottom`` and ``top`` of each (leg, volume), to bring AMSL limits into a
    leg's frame (0 for AGL limits)."""
    empty = _Hits(*(np.empty(0, np.int64),) * 2, np.empty(0), np.empty(0, np.int64), *(np.empty(0),) * 5)
    if legs.size == 0 or shapes.size == 0:
        return empty
    a, b = a[legs], b[legs]
    d2 = b[:, :2] - a[:, :2]
    len2 = np.einsum("ij,ij->i", d2, d2)
    vertical = len2 <= tol * tol
    geoms = _leg_geometries(a, b, vertical)
    if buffer_m > 0:
        pair_leg, pair_vol = tree.query(geoms, predicate="dwithin", distance=buffer_m)
    else:
        pair_leg, pair_vol = tree.query(geoms, predicate="intersects")
    if pair_leg.size == 0:
        return empty
    used, inverse = np.unique(pair_vol, return_inverse=True)
    grown = (
        shapely.buffer(shapes[used], buffer_m * _CIRCUMSCRIBE, quad_segs=QUAD_SEGS) if buffer_m > 0 else shapes[used]
    )
    parts, owner = shapely.get_parts(shapely.intersection(geoms[pair_leg], grown[inverse]), return_index=True)
    kind = shapely.get_type_id(parts)
    vert = vertical[pair_leg[owner]]
    keep = np.where(vert, kind == 0, (kind == 1) & (shapely.length(parts) > tol))
    parts, owner = parts[keep], owner[keep]
    if parts.size == 0:
        return empty
    # parameter range [t0, t1] of each piece along its leg
    coords, which = shapely.get_coordinates(parts, return_index=True)
    pl = pair_leg[owner]
    start = _first_of_groups(which)
    t = np.einsum("ij,ij->i", coords - a[pl[which], :2], d2[pl[which]]) / np.where(vertical, 1.0, len2)[pl[which]]
    t0 = np.clip(np.minimum.reduceat(t, start), 0.0, 1.0)
    t1 = np.clip(np.maximum.reduceat(t, start), 0.0, 1.0)
    t0, t1 = np.where(vert[keep], 0.0, t0), np.where(vert[keep], 1.0, t1)
    za, dz = a[pl, 2], b[pl, 2] - a[pl, 2]
    alt0, alt1 = za + t0 * dz, za + t1 * dz
    lo, hi = np.minimum(alt0, alt1), np.maximum(alt0, alt1)
    vol = pair_vol[owner]
    bot, tp = bottom[vol], top[vol]
    if shift is not None:
        bot, tp = bot - shift[0][legs[pl], vol], tp - shift[1][legs[pl], vol]
    overlap = (hi > bot + tol) & (lo < tp - tol)
    if not overlap.any():
        return empty
    pl, vol, t0, t1, za, dz, lo, hi, bot, tp = (v[overlap] for v in (pl, vol, t0, t1, za, dz, lo, hi, bot, tp))
    # corrections: up, down (only above the ground), sideways on the part inside the vertical range
    up = tp - lo
    down = np.where(bot > tol, hi - bot, np.inf)
    climbing = dz >= 0
    t_lo, t_hi = np.where(climbing, t0, t1), np.where(climbing, t1, t0)
    with np.errstate(divide="ignore", invalid="ignore"):
        tb, tt = (bot - za) / dz, (tp - za) / dz
    flat = np.abs(dz) <= tol
    s0 = np.where(flat, t0, np.maximum(t0, np.minimum(tb, tt)))
    s1 = np.where(flat, t1, np.minimum(t1, np.maximum(tb, tt)))
    s1 = np.maximum(s0, s1)
    p0 = a[pl, :2] + s0[:, None] * d2[pl]
    p1 = a[pl, :2] + s1[:, None] * d2[pl]
    point = np.hypot(*(p1 - p0).T) <= tol
    sub = np.empty(len(pl), dtype=object)
    sub[point] = shapely.points(p0[point])
    if (~point).any():
        sub[~point] = shapely.linestrings(np.stack([p0[~point], p1[~point]], axis=1))
    signed, side_xy = _signed_distance(sub, shapes[vol], tol)
    side = buffer_m - signed
    inside_buffer = side > tol
    choice = np.argmin(np.stack([up, down, side]), axis=0)
    by = np.choose(choice, [up, down, side])
    t_side = np.einsum("ij,ij->i", side_xy - a[pl, :2], d2[pl]) / np.where(vertical[pl], 1.0, len2[pl])
    t_side = np.where(vertical[pl], s0, np.clip(t_side, 0, 1))
    t_best = np.choose(choice, [t_lo, t_hi, t_side])
    xy = a[pl, :2] + t_best[:, None] * d2[pl]
    xy = np.where((choice == 2)[:, None], side_xy, xy)
    alt = za + t_best * dz
    sel = inside_buffer
    if not sel.any():
        return empty
    # the worst piece of each (leg, volume) pair
    leg_out, vol_out = legs[pl[sel]], vol[sel]
    order = np.lexsort((-by[sel], vol_out, leg_out))
    groups = _first_of_groups(leg_out[order] * (len(shapes) + 1) + vol_out[order])
    idx = np.flatnonzero(sel)[order[groups]]
    enter = np.minimum.reduceat(s0[sel][order], groups)
    leave = np.maximum.reduceat(s1[sel][order], groups)
    return _Hits(legs[pl[idx]], vol[idx], by[idx], choice[idx], xy[idx, 0], xy[idx, 1], alt[idx], enter, leave)


# ----------------------------------------------------------------------------------------------
# The line


def _leg_set(legs: Collection[int], n_legs: int, name: str) -> set[int]:
    out = set()
    for i in legs:
        j = int(i)
        if not -n_legs <= j < n_legs:
            raise ValueError(f"{name} has leg {i}; the line has {n_legs} legs (0..{n_legs - 1})")
        out.add(j % n_legs)
    return out


def _metres(value: float) -> str:
    return f"{value:.1f} m"


def _obstacle_detail(volumes: Volumes, i: int, alt: float, clearances: bool) -> str:
    h, floor = volumes.height[i], volumes.min_height[i]
    c, side = (volumes.clearance_m, volumes.horizontal_clearance_m) if clearances else (0.0, 0.0)
    span = f"top {_metres(h)}" if floor <= 0 else f"{floor:.1f}–{h:.1f} m"
    extra = [f"{_metres(c)} clearance"] * (c > 0) + [f"{_metres(side)} sideways"] * (side > 0)
    limits = span + (" + " + ", ".join(extra) if extra else "")
    return f"enters {volumes.obstacle_labels[i]} ({limits}) at {alt:.1f} m above ground"


def _zone_detail(volumes: Volumes, i: int, alt: float, terrain: bool = False) -> str:
    lower, upper = volumes.limits_amsl() if terrain else (volumes.lower, volumes.upper)
    lo, up = lower[i], upper[i]
    lo_unit = " AMSL" if terrain and volumes.lower_sea[i] else ""
    up_unit = " AMSL" if terrain and volumes.upper_sea[i] else ""
    low = (lo > 0 or lo_unit) and math.isfinite(lo)
    if not low and not math.isfinite(up):
        span = "ground to unlimited"
    elif not low:
        span = f"up to {_metres(up)}{up_unit}"
    elif not math.isfinite(up):
        span = f"above {_metres(lo)}{lo_unit}"
    elif lo_unit == up_unit:
        span = f"{lo:.1f}–{up:.1f} m{up_unit}"
    else:
        span = f"{_metres(lo)}{lo_unit or ' above ground'} to {_metres(up)}{up_unit or ' above ground'}"
    buf = f", {_metres(volumes.zone_buffer_m)} buffer" if volumes.zone_buffer_m > 0 else ""
    return f"enters {volumes.zone_labels[i]} ({span}{buf}) at {alt:.1f} m above ground"


def _zone_shift(
    volumes: Volumes, ground_amsl: ArrayLike | None, k: int
) -> tuple[NDArray[np.float64], NDArray[np.float64]] | None:
    """What to take off each zone's AMSL limits in each leg's frame: float64 (k-1, q) twice (lower: the higher ground
    of the leg's ends, upper: the lower); None without ground or without AMSL limits."""
    if ground_amsl is None:
        return None
    g = np.asarray(ground_amsl, dtype=np.float64)
    if g.shape != (k,) or not np.isfinite(g).all():
        raise ValueError(f"ground_amsl has shape {g.shape} or non-finite values; expected {k} finite heights AMSL")
    if not (volumes.lower_sea.any() or volumes.upper_sea.any()):
        return None
    hi, lo = np.maximum(g[:-1], g[1:]), np.minimum(g[:-1], g[1:])
    return (
        np.where(volumes.lower_sea[None, :], hi[:, None], 0.0),
        np.where(volumes.upper_sea[None, :], lo[:, None], 0.0),
    )


def _lonlat(crs: CRS | None, x: NDArray[np.float64], y: NDArray[np.float64]) -> tuple[NDArray, NDArray]:
    if crs is None or x.size == 0:
        return np.full(x.shape, np.nan), np.full(x.shape, np.nan)
    lon, lat = Transformer.from_crs(crs, "EPSG:4326", always_xy=True).transform(x, y)
    return np.asarray(lon, dtype=float), np.asarray(lat, dtype=float)


def _altitude_checks(
    line: NDArray[np.float64],
    cruise: NDArray[np.int64],
    min_altitude_m: float | None,
    ceiling_m: float | None,
    tol: float,
) -> list[tuple[int, str, float, str, int]]:
    """(leg, detail, by, how, end) per cruise leg outside the altitude bounds; ``end`` 0/1 is the worst end."""
    out: list[tuple[int, str, float, str, int]] = []
    a, b = line[cruise, 2], line[cruise + 1, 2]
    if min_altitude_m is not None:
        low = np.minimum(a, b)
        for i in np.flatnonzero(low < min_altitude_m - tol):
            detail = f"flies at {low[i]:.1f} m above ground, below the minimum altitude {_metres(min_altitude_m)}"
            out.append((int(cruise[i]), detail, float(min_altitude_m - low[i]), "too low", int(b[i] < a[i])))
    if ceiling_m is not None:
        high = np.maximum(a, b)
        for i in np.flatnonzero(high > ceiling_m + tol):
            detail = f"flies at {high[i]:.1f} m above ground, above the ceiling {_metres(ceiling_m)}"
            out.append((int(cruise[i]), detail, float(high[i] - ceiling_m), "too high", int(b[i] > a[i])))
    return out


def _coverage_checks(
    line: NDArray[np.float64], covered: Callable[[NDArray[np.float64]], ArrayLike], sample_m: float
) -> list[tuple[int, float, NDArray[np.float64]]]:
    """(leg, uncovered metres, first uncovered point) per leg with uncovered samples."""
    a, b = line[:-1], line[1:]
    length = np.linalg.norm(b - a, axis=1)
    counts = np.maximum(np.ceil(length / sample_m).astype(np.int64), 1) + 1
    owner = np.repeat(np.arange(len(a)), counts)
    first = np.r_[0, np.cumsum(counts)[:-1]]
    frac = (np.arange(owner.size) - first[owner]) / (counts[owner] - 1)
    pts = a[owner] + frac[:, None] * (b - a)[owner]
    ok = np.asarray(covered(pts), dtype=bool)
    if ok.shape != (len(pts),):
        raise ValueError(f"covered() returned shape {ok.shape}; expected ({len(pts)},), one flag per point")
    out = []
    for leg in np.unique(owner[~ok]):
        bad = np.flatnonzero((owner == leg) & ~ok)
        step = length[leg] / (counts[leg] - 1)
        out.append((int(leg), float(len(bad) * step if length[leg] > 0 else 0.0), pts[bad[0]]))
    return out


def _point_row(leg: int, what: str, detail: str, by: float, how: str, p: NDArray[np.float64]) -> dict[str, Any]:
    return {"leg": leg, "what": what, "detail": detail, "by_how_much": by, "how": how,
            "x": float(p[0]), "y": float(p[1]), "altitude_m": float(p[2])}  # fmt: skip


def terrain_violations(
    mission: str,
    line_amsl: ArrayLike,
    ground: Callable[[NDArray[np.float64], NDArray[np.float64]], NDArray[np.float64]],
    legs: Collection[int],
    *,
    clearance_m: float = 0.0,
    sample_m: float = 1.0,
    crs: CRS | None = None,
    tolerance_m: float = TOLERANCE_M,
) -> list[Violation]:
    """The legs of a flown line that come closer to the terrain than ``clearance_m``.

    ``line_amsl``: float64 (k, 3), ``x, y`` in ``crs`` and the altitude in metres AMSL, each leg straight in AMSL as
    an autopilot flies it. ``ground(x, y)``: the terrain at points, metres AMSL (the DEM, not the planner's cells).
    Each leg of ``legs`` (cruise legs: take-off and landing stand on the ground) is sampled every ``sample_m`` metres
    of horizontal run, ends included; one ``terrain`` violation per leg whose lowest clearance over the samples is
    below ``clearance_m``, at its worst point, by how much (``"too low"``).
    """
    pts = np.asarray(line_amsl, dtype=np.float64)
    out = []
    for leg in sorted(int(i) for i in legs):
        a, b = pts[leg], pts[leg + 1]
        run = float(np.hypot(*(b[:2] - a[:2])))
        t = np.linspace(0.0, 1.0, max(2, math.ceil(run / sample_m) + 1))
        p = a[None] + t[:, None] * (b - a)[None]
        clearance = p[:, 2] - np.asarray(ground(p[:, 0], p[:, 1]), dtype=float)
        known = np.isfinite(clearance)
        if not known.all():
            raise InputError(f"mission '{mission}' leg {leg}: the terrain is unknown under part of the leg")
        worst = int(np.argmin(clearance))
        if clearance[worst] < clearance_m - tolerance_m:
            under = "below the terrain" if clearance[worst] < 0 else "above the terrain"
            detail = (
                f"passes {abs(clearance[worst]):.1f} m {under} (ground {p[worst, 2] - clearance[worst]:.1f} m AMSL, "
                f"flown {p[worst, 2]:.1f} m AMSL), needs {_metres(clearance_m)} above it"
            )
            lon, lat = _lonlat(crs, p[worst : worst + 1, 0], p[worst : worst + 1, 1])
            out.append(Violation(
                mission=mission, leg=leg, what="terrain", detail=detail,
                by_how_much=float(clearance_m - clearance[worst]), how="too low", x=float(p[worst, 0]),
                y=float(p[worst, 1]), altitude_m=float(p[worst, 2]), lon=float(lon[0]), lat=float(lat[0]),
                subject="terrain",
            ))  # fmt: skip
    return out


def fence_checks(
    line: NDArray[np.float64], fence: Collection[Any], braking_distance_m: float, tol: float
) -> list[tuple[int, int, float, NDArray[np.float64]]]:
    """(leg, shape, distance m, nearest point x, y) of every leg of ``line`` (float64 (k, 3)) closer than
    ``braking_distance_m`` to a shape of ``fence`` in plan view (the module docstring's *Geofence*)."""
    shapes = np.asarray(list(fence), dtype=object)
    if shapes.size == 0 or not braking_distance_m > 0:
        return []
    xy = line[:, :2]
    legs = np.array([shapely.linestrings(xy[i : i + 2]) if (xy[i] != xy[i + 1]).any() else shapely.points(xy[i])
                     for i in range(len(xy) - 1)], dtype=object)  # fmt: skip
    dist = shapely.distance(legs[:, None], shapes[None, :])
    out = []
    for leg, k in zip(*np.nonzero(dist < braking_distance_m - tol), strict=True):
        near = np.asarray(shapely.get_coordinates(shapely.shortest_line(legs[leg], shapes[k])))[0]
        out.append((int(leg), int(k), float(dist[leg, k]), near))
    return out


@dataclass(frozen=True)
class ZoneEntry:
    """A leg's way into a zone volume, as [`verify_line`][bvlos.plan.verify.verify_line] finds it.

    Attributes
    ----------
    leg
        The leg's index.
    zone
        The zone's index in the [`Volumes`][bvlos.plan.verify.Volumes] (``volumes.zones[zone]``).
    enter, leave
        The first and the last fraction of the leg (0 at its start, 1 at its end) inside the zone's volume: the
        horizontal crossing of the buffered shape and the vertical limits along the leg, over every piece of the
        leg in breach (a leg that leaves a hollow zone and comes back counts as inside between).
    violation
        The ``zone`` violation [`verify_line`][bvlos.plan.verify.verify_line] reports for it.
    """

    leg: int
    zone: int
    enter: float
    leave: float
    violation: Violation


def zone_entries(
    mission: str,
    line: ArrayLike,
    volumes: Volumes,
    *,
    ground_amsl: ArrayLike | None = None,
    tolerance_m: float = TOLERANCE_M,
) -> list[ZoneEntry]:
    """Every (leg, zone) of a flown line (float64 (k, 3), as [`verify_line`][bvlos.plan.verify.verify_line] takes it)
    whose leg enters the zone's volume (the zone buffered by ``zone_buffer_m``, its limits as the module docstring
    reads them, ``ground_amsl`` the same), in leg order, then zone order."""
    pts = np.asarray(line, dtype=np.float64)
    v, tol = volumes, float(tolerance_m)
    a, b = pts[:-1], pts[1:]
    shift = _zone_shift(v, ground_amsl, len(pts))
    z_lower, z_upper = (v.lower, v.upper) if shift is None else v.limits_amsl()
    hits = _volume_hits(a, b, np.arange(len(pts) - 1), v.zones, v._zone_tree, z_lower, z_upper, v.zone_buffer_m, tol,
                        shift)  # fmt: skip
    lon, lat = _lonlat(v.crs, hits.x, hits.y)
    out = []
    for k in range(hits.leg.size):
        i = int(hits.volume[k])
        detail = _zone_detail(v, i, hits.alt[k], shift is not None)
        found = Violation(
            mission=mission, leg=int(hits.leg[k]), what="zone", detail=detail,
            by_how_much=float(hits.by[k]), how=_HOW[hits.how[k]], x=float(hits.x[k]), y=float(hits.y[k]),
            altitude_m=float(hits.alt[k]), lon=float(lon[k]), lat=float(lat[k]), subject=str(v.zone_labels[i]),
        )  # fmt: skip
        out.append(ZoneEntry(int(hits.leg[k]), i, float(hits.enter[k]), float(hits.leave[k]), found))
    return out


def verify_line(
    mission: str,
    line: ArrayLike,
    volumes: Volumes,
    *,
    fence: Collection[Any] = (),
    fence_labels: Collection[str] = (),
    braking_distance_m: float = 0.0,
    takeoff_legs: Collection[int] = (),
    landing_legs: Collection[int] = (),
    min_altitude_m: float | None = None,
    ceiling_m: float | None = None,
    clear_terminal_legs: bool = False,
    flight_time_min: float | None = None,
    endurance_min: float | None = None,
    covered: Callable[[NDArray[np.float64]], ArrayLike] | None = None,
    sample_m: float = 1.0,
    tolerance_m: float = TOLERANCE_M,
    ground_amsl: ArrayLike | None = None,
) -> list[Violation]:
    """Every way a flown line breaks the obstacles, zones, geofence, altitude bounds, coverage and endurance.

    Parameters
    ----------
    mission
        The mission's name, for the messages.
    line
        float64 (k, 3), k ≥ 2: ``x, y`` in ``volumes.crs`` (metres), altitude metres above ground.
    volumes
        From [`build_volumes`][bvlos.plan.verify.build_volumes].
    fence, fence_labels, braking_distance_m
        Shapely polygons in ``volumes.crs`` that a geofence covers, their names, and the least plan-view distance of
        every leg from them, metres (the module docstring's *Geofence*; 0 or no shapes: no check).
    takeoff_legs, landing_legs
        Leg indices (negative from the end: ``landing_legs=(-1,)``) exempt from the altitude bounds
        and checked against the bare obstacles (see the module docstring).
    min_altitude_m, ceiling_m
        Altitude bounds of every other leg, metres above ground; None = no bound.
    clear_terminal_legs
        Check take-off and landing legs against the obstacles with both clearances too.
    flight_time_min, endurance_min
        The flight time the caller computed and the drone's endurance, minutes; both needed for the
        endurance check.
    covered
        ``covered(points) -> bool (p,)`` for float64 (p, 3) points of the line (x, y, altitude):
        whether each has a link. The legs are sampled every ``sample_m`` metres (3D), ends
        included; a leg with uncovered samples is one ``coverage`` violation by the uncovered length.
        None = no coverage check.
    sample_m
        Sampling step of the coverage check, metres (> 0).
    tolerance_m
        Metres within which a limit counts as kept (altitude and distance).
    ground_amsl
        float64 (k,): the ground each point's altitude is measured from, metres AMSL (EGM96), as
        [`FlownLine.ground_amsl`][bvlos.plan.flight.FlownLine]; with it AMSL and WGS84 zone limits are compared in
        each leg's frame (module docstring). None: every limit is metres above ground (flat ground).

    Returns
    -------
    list of Violation
        Sorted by leg (None, the whole-flight rules, last), then kind; empty when the line is ok.

    Raises
    ------
    ValueError
        ``line`` not a finite (k, 3) array with k ≥ 2, a leg index out of range, a bad ``sample_m``.
    """
    pts = np.asarray(line, dtype=np.float64)
    if pts.ndim != 2 or pts.shape[1] != 3 or len(pts) < 2:
        raise ValueError(f"line has shape {pts.shape}; expected (k, 3) with k ≥ 2: x, y (metres), altitude")
    if not np.isfinite(pts).all():
        raise ValueError("line has NaN or infinite coordinates")
    if not (sample_m > 0 and math.isfinite(sample_m)):
        raise ValueError(f"sample_m = {sample_m}; expected metres > 0")
    n_legs = len(pts) - 1
    terminal = _leg_set(takeoff_legs, n_legs, "takeoff_legs") | _leg_set(landing_legs, n_legs, "landing_legs")
    is_terminal = np.isin(np.arange(n_legs), sorted(terminal))
    cruise, ends = np.flatnonzero(~is_terminal), np.flatnonzero(is_terminal)
    a, b, tol = pts[:-1], pts[1:], float(tolerance_m)
    rows: list[dict[str, Any]] = []

    v = volumes
    bottom_c = np.where(v.min_height > 0, v.min_height - v.clearance_m, -np.inf)
    top_c = v.height + v.clearance_m
    bottom_0 = np.where(v.min_height > 0, v.min_height, -np.inf)
    runs = [(cruise, v.horizontal_clearance_m, bottom_c, top_c, True)]
    if clear_terminal_legs:
        runs = [(np.arange(n_legs), v.horizontal_clearance_m, bottom_c, top_c, True)]
    elif ends.size:
        runs.append((ends, 0.0, bottom_0, v.height, False))
    for legs, buf, bot, top, full in runs:
        hits = _volume_hits(a, b, legs, v.obstacles, v._obstacle_tree, bot, top, buf, tol)
        for k in range(hits.leg.size):
            i = int(hits.volume[k])
            rows.append({
                "leg": int(hits.leg[k]), "what": "obstacle", "detail": _obstacle_detail(v, i, hits.alt[k], full),
                "by_how_much": float(hits.by[k]), "how": _HOW[hits.how[k]], "x": hits.x[k], "y": hits.y[k],
                "altitude_m": float(hits.alt[k]), "subject": str(v.obstacle_labels[i]),
            })  # fmt: skip
    zone_found = [e.violation for e in zone_entries(mission, pts, v, ground_amsl=ground_amsl, tolerance_m=tol)]
    labels = list(fence_labels)
    for leg, k, dist, near in fence_checks(pts, fence, braking_distance_m, tol):
        label = labels[k] if k < len(labels) else f"fence polygon {k}"
        run = b[leg, :2] - a[leg, :2]
        t = float(np.clip(np.dot(near - a[leg, :2], run) / max(float(np.dot(run, run)), 1e-12), 0.0, 1.0))
        alt = float(a[leg, 2] + t * (b[leg, 2] - a[leg, 2]))
        detail = (
            f"passes {dist:.1f} m from {label} of the geofence, within the braking distance "
            f"{_metres(braking_distance_m)} at cruise speed"
        )
        rows.append({"leg": leg, "what": "geofence", "detail": detail, "by_how_much": braking_distance_m - dist,
                     "how": "too close sideways", "x": float(near[0]), "y": float(near[1]), "altitude_m": alt,
                     "subject": label})  # fmt: skip
    for leg, detail, by, how, end in _altitude_checks(pts, cruise, min_altitude_m, ceiling_m, tol):
        p = pts[leg + end]
        rows.append(_point_row(leg, "altitude", detail, by, how, p))
    if covered is not None:
        for leg, metres, p in _coverage_checks(pts, covered, sample_m):
            rows.append(_point_row(leg, "coverage", "leaves the towers' coverage", metres, "uncovered", p))
    if flight_time_min is not None and endurance_min is not None and flight_time_min > endurance_min + 1e-9:
        detail = f"flight time {flight_time_min:.1f} min exceeds the endurance {endurance_min:.1f} min"
        rows.append({"leg": None, "what": "endurance", "detail": detail, "how": "over", "unit": "min",
                     "by_how_much": float(flight_time_min - endurance_min)})  # fmt: skip

    xs = np.array([r.get("x", np.nan) for r in rows], dtype=float)
    ys = np.array([r.get("y", np.nan) for r in rows], dtype=float)
    lon, lat = _lonlat(v.crs, xs, ys)
    out = [
        Violation(mission=mission, **{**r, "x": float(xs[i]), "y": float(ys[i])}, lon=float(lon[i]), lat=float(lat[i]))
        for i, r in enumerate(rows)
    ] + zone_found
    out.sort(key=lambda w: (w.leg is None, w.leg if w.leg is not None else 0, WHATS.index(w.what), -w.by_how_much))
    if out:
        log.debug("mission '%s': %d violation(s)", mission, len(out))
    return out
