"""The vector layers beside ``routes.geojson``: legs, points, zones and obstacle footprints (RFC 7946, WGS 84).

- ``segments.geojson``: one LineString Z per leg of each flown line (legs are split where the serving
  tower changes, so each has one tower; a vertical leg is an empty LineString with its column in ``column_lon``,
  ``column_lat``: a line on one spot is no valid geometry in plan view), with its three factors
  ([`bvlos.plan.legs`][bvlos.plan.legs]): the product of ``p_gs · p_lr · p_hsr`` over a route's legs is its
  ``flown_dependability``;
- ``points.geojson``: each mission's start and goal (``kind``), and the handover points (where a leg
  with a new serving tower starts);
- ``zones.geojson``: the no-fly zones as the no-fly layer used them: the blocking ones that reach the
  box, after the ``[no_fly]`` rules, grown by ``[flight] zone_buffer_m``, with their vertical limits
  and the levels they block; a zone across the antimeridian is a MultiPolygon cut at ±180
  ([`split_antimeridian`][bvlos.geometry.split_antimeridian]);
- ``volumes.geojson``: the SORA 2.5 operational volumes of each flown route
  ([`bvlos.plan.opvolume`][bvlos.plan.opvolume]), one Polygon per kind (flight geography, contingency volume,
  ground-risk buffer) and route, cut at ±180 as the zones are;
- ``obstacles.geojson``: the obstacle footprints with their heights (as rasterised, before the
  horizontal clearance), written when there are at most
  [`MAX_OBSTACLE_FEATURES`][bvlos.export.vectors.MAX_OBSTACLE_FEATURES].

Positions are ``[lon, lat]`` rounded to 1e-7° (about 1 cm), with a height as the third coordinate where
there is one, in the vertical frame of the flown lines ([`bvlos.export.geojson`][bvlos.export.geojson]): over
flat ground the altitude in metres above the ground
([`ALTITUDE_NOTE`][bvlos.export.geojson.ALTITUDE_NOTE], stated in each file as the foreign member ``altitude``);
with a DEM the height above the WGS 84 ellipsoid (RFC 7946), with the properties ``altitude_agl_m`` and
``altitude_amsl_m`` (a pair per leg, one per point) and the foreign members ``altitude`` and ``vertical_frame``.
"""

from __future__ import annotations

import datetime as dt
import json
import math
from collections.abc import Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import geopandas as gpd
import numpy as np
import shapely
from numpy.typing import NDArray
from rasterio.features import rasterize

from bvlos.config.area import Area
from bvlos.config.rules import KIND, LOWER, LOWER_REF, SCHEDULE, UPPER, UPPER_REF
from bvlos.datums import AMSL_DATUM, undulation
from bvlos.export.geojson import (
    collection,
    ellipsoidal_heights,
    heights_properties,
    line_positions,
    on_terrain,
)
from bvlos.geometry import split_antimeridian
from bvlos.grid import WGS84, Grid
from bvlos.ingest.nofly import blocking_zones, levels_blocked, levels_over_terrain, references
from bvlos.ingest.terrain import Terrain
from bvlos.ingest.timedzones import active_intervals_utc
from bvlos.plan.cubetowers import CubeTowers
from bvlos.plan.flight import CRUISE, LEG_KINDS
from bvlos.plan.legs import CubeProfile, LegFactors, cube_profile, leg_factors
from bvlos.plan.opvolume import VOLUME_KINDS, descent_mode, operational_volumes
from bvlos.plan.results import MissionResult
from bvlos.plan.verify import volume_labels
from bvlos.schedules import schedule_of

#: obstacles.geojson is written only for at most this many footprints (a city's would be tens of MB).
MAX_OBSTACLE_FEATURES = 20_000

_LN10 = math.log(10.0)


@dataclass(frozen=True)
class RouteLegs:
    """A flown route explained leg by leg and cube by cube (what segments, points and profiles show)."""

    result: MissionResult
    profile: CubeProfile
    factors: LegFactors


def route_legs(
    results: list[MissionResult], towers: CubeTowers, safeness: NDArray[np.float64], cell_size: float
) -> list[RouteLegs]:
    """[`RouteLegs`][bvlos.export.vectors.RouteLegs] of every result with a flown line (``ok`` and ``rejected``), in
    order."""
    out = []
    for r in results:
        if r.flown is not None:
            profile = cube_profile(r.flown, towers, safeness, cell_size)
            out.append(RouteLegs(r, profile, leg_factors(r.flown, profile, cell_size)))
    return out


def _log10(cost: float) -> float | None:
    return None if not math.isfinite(cost) else -cost / _LN10 + 0.0  # + 0.0: no "-0.0"


def _prob(cost: float) -> float:
    return math.exp(-cost) if math.isfinite(cost) else 0.0


def segment_features(legs: RouteLegs, grid: Grid, tower_ids: NDArray[np.int64]) -> list[dict[str, Any]]:
    """One LineString Z Feature per leg of the route's flown line, start first; ``altitude_m`` and
    ``altitude_end_m`` are above ground, and with a DEM ``altitude_agl_m`` / ``altitude_amsl_m`` hold the pair of
    the leg's ends. A vertical leg (take-off, landing: both ends at the same position in plan view) is an empty
    LineString, valid in GEOS, OGR and QGIS where a two-point line on one spot is not, with its column in
    ``column_lon`` / ``column_lat``."""
    line, f = legs.result.flown, legs.factors
    assert line is not None
    coords, amsl = line_positions(line, grid)
    length = line.leg_lengths()
    distance = np.concatenate([[0.0], np.cumsum(length)])
    cumulative = f.cumulative_cost
    features = []
    for i in range(len(line.leg_kind)):
        props = {
            "mission": legs.result.mission.name,
            "status": legs.result.status,
            "step": i,
            "leg_kind": LEG_KINDS[int(line.leg_kind[i])],
            "tower_id": int(tower_ids[line.leg_tower[i]]),
            "handover": bool(f.handover[i]),
            "p_gs": float(f.ground_safeness[i]),
            "p_lr": float(f.link_reliability[i]),
            "p_hsr": float(f.handover_success[i]),
            "cost": float(f.cost[i]),
            "dependability": _prob(float(f.cost[i])),
            "cumulative_dependability": _prob(float(cumulative[i])),
            "log10_cumulative_dependability": _log10(float(cumulative[i])),
            "link_min": None if math.isnan(f.link_min[i]) else float(f.link_min[i]),
            "altitude_m": round(float(line.points[i, 2]), 2),
            "altitude_end_m": round(float(line.points[i + 1, 2]), 2),
            "distance_m": round(float(distance[i]), 2),
            "length_m": round(float(length[i]), 2),
            **heights_properties(line, amsl, slice(i, i + 2)),
        }
        if coords[i][:2] == coords[i + 1][:2]:  # vertical: no extent in plan view, where GIS validity is judged
            props["column_lon"], props["column_lat"] = coords[i][0], coords[i][1]
            geometry: dict[str, Any] = {"type": "LineString", "coordinates": []}
        else:
            geometry = {"type": "LineString", "coordinates": [coords[i], coords[i + 1]]}
        features.append({"type": "Feature", "geometry": geometry, "properties": props})
    return features


def segments_geojson(legs: list[RouteLegs], grid: Grid, tower_ids: NDArray[np.int64]) -> dict[str, Any]:
    """FeatureCollection of every leg of every flown route
    ([`segment_features`][bvlos.export.vectors.segment_features])."""
    features = [feat for r in legs for feat in segment_features(r, grid, tower_ids)]
    return collection(features, terrain=on_terrain([r.result.flown for r in legs]))


def _point(coords: list[float], **props: Any) -> dict[str, Any]:
    return {"type": "Feature", "geometry": {"type": "Point", "coordinates": coords}, "properties": props}


def _mission_point(
    p: tuple[float, float, float], terrain: Terrain | None, ellipsoidal: bool
) -> tuple[list[float], dict[str, Any]]:
    """The position of a mission's own point ``(lon, lat, altitude m above ground)`` and its height properties.

    Over flat ground ``[lon, lat, altitude]``. In a collection of ellipsoidal heights the ground under the point
    is ``terrain``'s DEM surface there (bilinear); where there is none (no terrain, or off the DEMs) the position
    has no height, ``[lon, lat]``, and ``altitude_amsl_m`` is null.
    """
    lon, lat, agl = round(float(p[0]), 7), round(float(p[1]), 7), round(float(p[2]), 2)
    if not ellipsoidal:
        return [lon, lat, agl], {}
    ground = float(terrain.ground_at(p[0], p[1], "EPSG:4326")) if terrain is not None else math.nan
    if not math.isfinite(ground):
        return [lon, lat], {"altitude_agl_m": agl, "altitude_amsl_m": None}
    amsl = float(p[2]) + ground
    h = float(ellipsoidal_heights(np.array([amsl]), np.array([float(p[0])]), np.array([float(p[1])]))[0])
    return [lon, lat, round(h, 2)], {"altitude_agl_m": agl, "altitude_amsl_m": round(amsl, 2)}


def points_geojson(
    results: list[MissionResult],
    legs: list[RouteLegs],
    grid: Grid,
    tower_ids: NDArray[np.int64],
    terrain: Terrain | None = None,
) -> dict[str, Any]:
    """FeatureCollection of Points Z: every mission's ``start`` and ``goal`` (where the flown line starts and
    ends: the take-off and landing surfaces; the mission's own points when it has no route) and the
    ``handover`` points of the flown lines (the start of each leg whose serving tower is new).

    ``altitude_m`` is above ground; with a DEM each point also has ``altitude_agl_m`` and ``altitude_amsl_m``.
    ``terrain`` (the layers' [`Terrain`][bvlos.ingest.terrain.Terrain]) gives the ground under the own points of
    missions without a flown line, in a collection of ellipsoidal heights."""
    by_name = {r.result.mission.name: r for r in legs}
    ellipsoidal = on_terrain([r.result.flown for r in legs])
    features = []
    for result in results:
        name, status = result.mission.name, result.status
        rl = by_name.get(name)
        if rl is None or result.flown is None:
            for kind, p in (("start", result.mission.start), ("goal", result.mission.goal)):
                pos, heights = _mission_point(p, terrain, ellipsoidal)
                features.append(
                    _point(pos, mission=name, status=status, kind=kind, tower_id=None, altitude_m=p[2], **heights)
                )
            continue
        line, f = result.flown, rl.factors
        coords, amsl = line_positions(line, grid)
        agl = line.points[:, 2]
        distance = np.concatenate([[0.0], np.cumsum(line.leg_lengths())])
        ids = tower_ids[line.leg_tower]
        last = len(line.points) - 1
        features.append(
            _point(coords[0], mission=name, status=status, kind="start", tower_id=int(ids[0]),
                   altitude_m=round(float(agl[0]), 2), distance_m=0.0, step=0, **heights_properties(line, amsl, 0))
        )  # fmt: skip
        cruise = np.flatnonzero(line.leg_kind == CRUISE)
        first = int(cruise[0]) if cruise.size else -1
        for i in np.flatnonzero(f.handover):
            if i == first:
                continue  # the first attachment is not a handover
            features.append(
                _point(coords[i], mission=name, status=status, kind="handover", tower_id=int(ids[i]),
                       from_tower_id=int(ids[i - 1]), p_hsr=float(f.handover_success[i]),
                       altitude_m=round(float(agl[i]), 2), distance_m=round(float(distance[i]), 2), step=int(i),
                       **heights_properties(line, amsl, int(i)))
            )  # fmt: skip
        features.append(
            _point(coords[last], mission=name, status=status, kind="goal", tower_id=int(ids[-1]),
                   altitude_m=round(float(agl[last]), 2), distance_m=round(float(distance[last]), 2), step=last - 1,
                   **heights_properties(line, amsl, last))
        )  # fmt: skip
    return collection(features, terrain=ellipsoidal)


def _geometries(geoms: NDArray[np.object_] | list[Any]) -> list[dict[str, Any] | None]:
    """GeoJSON geometries of WGS 84 geometries (None for a missing or empty one): positions rounded to 1e-7°,
    polygon rings counter-clockwise (RFC 7946). Rounded, oriented and written by GEOS in bulk, then parsed:
    several times faster than one ``shapely.geometry.mapping`` per geometry."""
    arr = np.asarray(geoms, dtype=object)
    if arr.size == 0:
        return []
    missing = shapely.is_missing(arr) | shapely.is_empty(arr)
    out: list[dict[str, Any] | None] = [None] * arr.size
    good = np.flatnonzero(~missing)
    ready = shapely.orient_polygons(shapely.transform(arr[good], lambda c: np.round(c, 7)), exterior_cw=False)
    for i, text in zip(good.tolist(), shapely.to_geojson(ready).tolist(), strict=True):
        out[i] = json.loads(text)
    return out


def json_ready(value: Any) -> Any:
    """Tuples as lists, numpy scalars as Python numbers (what ``json.dumps`` writes the same every time)."""
    if isinstance(value, dict):
        return {k: json_ready(v) for k, v in value.items()}
    if isinstance(value, list | tuple):
        return [json_ready(v) for v in value]
    if isinstance(value, np.generic):
        return value.item()
    return value


def _number(value: Any) -> float | None:
    try:
        v = float(value)
    except (TypeError, ValueError):
        return None
    return v if math.isfinite(v) else None


def _text(value: Any) -> str | None:
    if value is None or (isinstance(value, float) and math.isnan(value)):
        return None
    return str(value)


def zones_geojson(
    zones: gpd.GeoDataFrame | None,
    grid: Grid,
    *,
    buffer_m: float = 0.0,
    terrain: Terrain | None = None,
    windows: Mapping[str, tuple[dt.datetime, dt.datetime]] | None = None,
) -> dict[str, Any]:
    """FeatureCollection of the blocking zones that reach the box, grown by ``buffer_m`` metres, as Polygons /
    MultiPolygons.

    Properties: ``name``, ``kind``, ``source`` (file name), ``identifier``, ``format``; ``lower_m`` / ``upper_m``
    (metres above ``lower_ref`` / ``upper_ref``, after the ``[no_fly]`` rules; left out where unlimited, and so are
    the ``_amsl_m`` pair, so that OGR types them Real even when no zone has one), ``lower_ref`` /
    ``upper_ref`` (``"AGL"``, ``"AMSL"`` or ``"WGS84"``), ``lower_amsl_m`` / ``upper_amsl_m`` (the limit in metres
    AMSL, EGM96, when it is referenced to AMSL or WGS84: a WGS84 limit less the EGM96 undulation at the zone's
    representative point, ``point_on_surface``; null for AGL or unlimited limits), ``buffer_m`` and ``levels``:
    the levels z it blocks; over ``terrain`` the levels it blocks in at least one of its ground cells, as
    [`rasterize_nofly`][bvlos.ingest.nofly.rasterize_nofly] computes them cell by cell. ``timed``: whether it applies
    only at times (``applies``: ``"always"`` or ``"at times"``, what the QGIS style colours); ``schedule``: when,
    JSON text of [`ZoneSchedule.to_dict`][bvlos.schedules.ZoneSchedule.to_dict] (``{"permanent": true}`` for the
    others); ``active``: for a timed zone, JSON text of ``{mission: [[start, end],
    ...]}``, its active intervals (RFC 3339, UTC) within each mission's window (``windows``: mission -> (departure,
    end of its window); the missions without a departure are not in it).
    """
    features: list[dict[str, Any]] = []
    if zones is not None and len(zones):
        used = blocking_zones(zones, grid, buffer_m=buffer_m)
        lower = used[LOWER].to_numpy(dtype=float) if LOWER in used else np.full(len(used), np.nan)
        upper = used[UPPER].to_numpy(dtype=float) if UPPER in used else np.full(len(used), np.nan)
        lower_ref, upper_ref = references(used, LOWER_REF), references(used, UPPER_REF)
        wgs_series = used.geometry.to_crs(WGS84).apply(split_antimeridian)  # cut at ±180 (RFC 7946 §3.1.9)
        wgs = _geometries(wgs_series.to_numpy())
        geoid = np.zeros(len(used))
        if len(used) and ((lower_ref == "WGS84") | (upper_ref == "WGS84")).any():
            points = shapely.point_on_surface(wgs_series.to_numpy())
            geoid = undulation(AMSL_DATUM, shapely.get_x(points), shapely.get_y(points))
        for i, row in enumerate(used.itertuples(index=False)):
            lo, up = lower[i], upper[i]
            lo_ref = lower_ref[i] if math.isfinite(lo) else "AGL"
            up_ref = upper_ref[i] if math.isfinite(up) else "AGL"
            limits = (-math.inf if math.isnan(lo) else lo, math.inf if math.isnan(up) else up, lo_ref, up_ref)
            if terrain is None:
                levels = levels_blocked(limits[0], limits[1], grid)
            else:
                rows, cols = np.nonzero(_footprint(used.geometry.iloc[i], grid))
                levels = np.asarray(levels_over_terrain(limits, rows, cols, grid, terrain).any(axis=1))
            source = _text(getattr(row, "source", None))
            props = {
                "name": _text(getattr(row, "name", None)),
                "kind": _text(getattr(row, KIND, None)),
                "source": Path(source).name if source else None,
                "identifier": _text(getattr(row, "identifier", None)),
                "format": _text(getattr(row, "format", None)),
                "lower_m": _number(lo),
                "upper_m": _number(up),
                "lower_ref": lo_ref,
                "upper_ref": up_ref,
                "lower_amsl_m": _amsl(lo, lo_ref, geoid[i]),
                "upper_amsl_m": _amsl(up, up_ref, geoid[i]),
                "buffer_m": float(buffer_m),
                "levels": (np.flatnonzero(levels) + 1).tolist(),
                **_schedule_properties(getattr(row, SCHEDULE, None), wgs_series.iloc[i], windows or {}),
            }
            # an unlimited limit is left out, not null: a column of nulls only is typed String by OGR
            props = {k: v for k, v in props.items() if v is not None or k not in _LIMITS}
            features.append({"type": "Feature", "geometry": wgs[i], "properties": props})
    return {"type": "FeatureCollection", "features": features}


def _schedule_properties(
    value: Any, geom: Any, windows: Mapping[str, tuple[dt.datetime, dt.datetime]]
) -> dict[str, Any]:
    """``timed``, ``schedule`` and ``active`` of a zone (``geom`` in WGS 84)."""
    schedule = schedule_of(value)
    props: dict[str, Any] = {
        "timed": not schedule.permanent,
        "applies": "always" if schedule.permanent else "at times",
        "schedule": json.dumps(schedule.to_dict()),
    }
    if schedule.permanent:
        return props
    point = geom.representative_point()
    active = {
        mission: [[a.isoformat(timespec="seconds"), b.isoformat(timespec="seconds")]
                  for a, b in active_intervals_utc(schedule, start, end, point.x, point.y)]
        for mission, (start, end) in windows.items()
    }  # fmt: skip
    props["active"] = json.dumps(active)
    return props


#: The number properties of ``zones.geojson`` left out of a feature where they are unlimited (null).
_LIMITS = ("lower_m", "upper_m", "lower_amsl_m", "upper_amsl_m")


def _amsl(value: float, reference: str, geoid: float) -> float | None:
    """A zone limit in metres AMSL (EGM96) when it is referenced to AMSL or WGS84; None otherwise."""
    if reference == "AMSL":
        return _number(value)
    if reference == "WGS84":
        return _number(value - geoid)
    return None


def _footprint(geom: Any, grid: Grid) -> NDArray[np.bool_]:
    """bool (m, n): the ground cells ``geom`` (in the grid's CRS) touches, as rasterize_nofly burns them."""
    out = rasterize(
        [(geom, 1)], out_shape=grid.shape, transform=grid.transform, fill=0, all_touched=True, dtype="uint8"
    )
    return np.asarray(out.astype(bool))


def obstacles_geojson(
    table: gpd.GeoDataFrame | None, *, max_features: int = MAX_OBSTACLE_FEATURES
) -> dict[str, Any] | None:
    """FeatureCollection of the obstacle footprints (``height_m`` of the top and ``bottom_m`` of the bottom, metres
    above ground, 0: from the ground; ``height_source``, how sure the height is: ``height``, ``levels``,
    ``min_height``, ``type_default`` or ``default``; ``label``, e.g. ``building way/123 'Name'``), or None when there
    are more than ``max_features``."""
    if table is None:
        return {"type": "FeatureCollection", "features": []}
    if len(table) > max_features:
        return None
    labels = volume_labels(table, "obstacle") if len(table) else np.empty(0, dtype=object)
    heights = table["height"].to_numpy(dtype=float) if len(table) else np.zeros(0)
    wgs = _geometries(table.geometry.to_crs(WGS84).to_numpy()) if len(table) else []
    n = len(table)
    sources = table["height_source"].to_numpy(dtype=object) if "height_source" in table else np.full(n, None)
    bottoms = table["min_height"].to_numpy(dtype=float) if "min_height" in table else np.zeros(n)
    features = [
        {
            "type": "Feature",
            "geometry": g,
            "properties": {
                "height_m": _number(h),
                "bottom_m": _number(b if np.isfinite(b) else 0.0),
                "height_source": None if src is None else str(src),
                "label": str(lab),
            },  # fmt: skip
        }
        for g, h, b, src, lab in zip(wgs, heights, bottoms, sources, labels, strict=True)
    ]
    return {"type": "FeatureCollection", "features": features}


def volumes_geojson(results: list[MissionResult], area: Area) -> dict[str, Any]:
    """FeatureCollection of the operational volumes of every result with a flown line (``ok`` and ``rejected``): one
    Polygon (a MultiPolygon across ±180) per kind of [`VOLUME_KINDS`][bvlos.plan.opvolume.VOLUME_KINDS] and route,
    each the whole polygon out to its own edge (they nest), outermost first (a map draws the flight geography on
    top).

    Properties: ``mission``, ``status``, ``kind``, ``lower_m`` / ``upper_m`` (metres above ground:
    [`OperationalVolumes.limits`][bvlos.plan.opvolume.OperationalVolumes.limits]), ``buffer_m`` (what the kind adds
    to the one inside it: ``fte + nse`` from the line for the flight geography), ``reach_m`` (metres from the line to
    the kind's edge) and ``rule``: the ground-risk buffer's ``[utm] ground_risk_buffer`` (null for the others).
    """
    grid, descent, rule = area.grid, descent_mode(area.risk), area.utm.ground_risk_buffer
    rows: list[dict[str, Any]] = []
    polygons: list[Any] = []
    for result in results:
        if result.route is None or result.flown is None:
            continue
        volumes = operational_volumes(result.flown, grid, area.aircraft, area.utm, descent=descent)
        reaches = np.cumsum([volumes.limits(kind)[2] for kind in VOLUME_KINDS])
        for kind, reach in reversed(list(zip(VOLUME_KINDS, reaches.tolist(), strict=True))):  # outermost first
            lower, upper, buffer = volumes.limits(kind)
            rows.append({
                "mission": result.mission.name, "status": result.status, "kind": kind,
                "lower_m": round(lower, 2), "upper_m": round(upper, 2), "buffer_m": round(buffer, 2),
                "reach_m": round(reach, 2), "rule": rule if kind == "ground_risk_buffer" else None,
            })  # fmt: skip
            polygons.append(volumes.polygon(kind))
    if not polygons:
        return {"type": "FeatureCollection", "features": []}
    wgs = gpd.GeoSeries(polygons, crs=grid.crs).to_crs(WGS84).apply(split_antimeridian)  # RFC 7946 §3.1.9
    geometries = _geometries(wgs.to_numpy())
    features = [{"type": "Feature", "geometry": g, "properties": p} for g, p in zip(geometries, rows, strict=True)]
    return {"type": "FeatureCollection", "features": features}
