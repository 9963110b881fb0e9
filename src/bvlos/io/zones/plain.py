"""Plain vector zone files (GeoJSON, GPKG, ... through pyogrio) with optional limit and kind columns."""

from __future__ import annotations

import math
from pathlib import Path

import geopandas as gpd
import numpy as np
import pandas as pd
from numpy.typing import NDArray

from bvlos.config.rules import KIND, LOWER, LOWER_REF, SCHEDULE, UPPER, UPPER_REF
from bvlos.errors import InputError
from bvlos.geometry import buffer_m, circle_polygon
from bvlos.grid import WGS84
from bvlos.io.zones.common import ZoneLog, repair_geometries
from bvlos.io.zones.times import plain_schedules

#: Columns of a plain vector file that may hold the kind, tried in order.
KIND_COLUMNS = ("type", "restriction", "kind")
#: Column of a plain vector file giving point zones a radius and line zones a half-width, metres.
RADIUS = "radius_m"
#: Zones named in one message.
MAX_NAMED = 5


# ------------------------------------------------------------------------------ plain vector files
def _pick_column(gdf: gpd.GeoDataFrame, names: tuple[str, ...]) -> str | None:
    lower = {str(c).lower(): c for c in gdf.columns if c != gdf.geometry.name}
    for name in names:
        if name in gdf.columns:
            return name
        if name.lower() in lower:
            return str(lower[name.lower()])
    return None


def _numeric_column(gdf: gpd.GeoDataFrame, column: str, log_: ZoneLog) -> np.ndarray:
    if column not in gdf:
        return np.full(len(gdf), np.nan)
    raw = gdf[column]
    values = pd.to_numeric(raw, errors="coerce")
    bad = values.isna() & raw.notna() & (raw.astype(str).str.strip() != "")
    if bad.any():
        rows = ", ".join(map(str, np.flatnonzero(bad.to_numpy())[:5]))
        log_.problem(
            f"column '{column}' has values that are not numbers (rows {rows}); give metres above ground or leave empty"
        )
    return values.to_numpy(dtype=float)


def read_plain(
    path: Path,
    kind_column: str | None,
    log_: ZoneLog,
    time_columns: tuple[str | None, str | None] = (None, None),
) -> tuple[gpd.GeoDataFrame, bool]:
    """A vector file through pyogrio; returns the zone table and whether it has a kind column. ``time_columns``:
    the start and end columns named in ``[no_fly]`` (None: the defaults of
    [`plain_schedules`][bvlos.io.zones.times.plain_schedules])."""
    try:
        gdf = gpd.read_file(path, engine="pyogrio")
    except Exception as exc:  # pyogrio raises DataSourceError, DataLayerError, ...
        raise InputError(f"{path}: cannot read no-fly zones ({type(exc).__name__}: {exc})") from None
    if gdf.crs is None:
        raise InputError(f"{path}: no-fly zones have no CRS; set one (e.g. ogr2ogr -a_srs EPSG:4326)")
    missing = gdf.geometry.isna() | gdf.geometry.is_empty
    if missing.any():
        log_.counts["dropped"] += int(missing.sum())
        gdf = gdf[~missing.to_numpy()].reset_index(drop=True)
    kind_col = kind_column
    if kind_col is not None and kind_col not in gdf:
        cols = ", ".join(str(c) for c in gdf.columns if c != gdf.geometry.name)
        raise InputError(f"{path}: kind_column '{kind_col}' is not a column of the file; columns are {cols}")
    kind_col = kind_col or _pick_column(gdf, KIND_COLUMNS)
    for key, col in zip(("start_column", "end_column"), time_columns, strict=True):
        if col is not None and col not in gdf:
            cols = ", ".join(str(c) for c in gdf.columns if c != gdf.geometry.name)
            raise InputError(f"{path}: {key} '{col}' is not a column of the file; columns are {cols}")
    name_col = _pick_column(gdf, ("name",))
    id_col = _pick_column(gdf, ("id", "identifier"))
    lower = _numeric_column(gdf, LOWER, log_)
    upper = _numeric_column(gdf, UPPER, log_)
    inverted = np.flatnonzero(lower > upper)
    if len(inverted):
        log_.problem(f"rows {', '.join(map(str, inverted[:5]))} have lower_m above upper_m; swap them")
    n = len(gdf)
    if kind_col is not None:
        kinds = [("" if v is None or (isinstance(v, float) and math.isnan(v)) else v) for v in gdf[kind_col]]
    else:
        kinds = [None] * n
    ids = gdf[id_col].where(gdf[id_col].notna(), None).tolist() if id_col else [None] * n
    names = (
        [str(v) if v is not None and v == v else f"{path.name} #{i}" for i, v in enumerate(gdf[name_col])]
        if name_col
        else [str(v) if v is not None else f"{path.name} #{i}" for i, v in enumerate(ids)]
    )
    radius = _numeric_column(gdf, RADIUS, log_) if RADIUS in gdf else np.full(n, np.nan)
    wgs84 = gdf.geometry.to_crs(WGS84)
    _check_lonlat(path, gdf, wgs84, names, log_)
    areas = _zone_areas(wgs84, radius, names, log_)
    geoms = repair_geometries(log_, list(areas.to_numpy()))
    schedules = plain_schedules(log_, gdf, names, time_columns)
    frame = pd.DataFrame(
        {
            "name": names,
            "source": path.name,
            KIND: kinds,
            LOWER: lower,
            UPPER: upper,
            LOWER_REF: "AGL",
            UPPER_REF: "AGL",
            "identifier": ids,
            "format": "vector",
            SCHEDULE: pd.Series(schedules, dtype=object),
        }
    )
    out = gpd.GeoDataFrame(frame, geometry=gpd.GeoSeries(geoms, crs=WGS84), crs=WGS84)
    return out, kind_col is not None


def _listed(names: list[str], rows: NDArray[np.intp]) -> str:
    shown = ", ".join(repr(names[i]) for i in rows[:MAX_NAMED])
    return shown + (f" and {len(rows) - MAX_NAMED:,} more" if len(rows) > MAX_NAMED else "")


def _check_lonlat(path: Path, gdf: gpd.GeoDataFrame, wgs84: gpd.GeoSeries, names: list[str], log_: ZoneLog) -> None:
    """Every zone must have a place on Earth: finite WGS 84 coordinates within lon ±180, lat ±90.

    A GeoJSON file without a ``crs`` member is WGS 84 by RFC 7946, so a file written in metres without
    one reads as longitudes of hundreds of thousands of degrees; such a zone must never vanish silently.
    """
    if not len(wgs84):
        return
    b = wgs84.bounds.to_numpy()
    ok = np.isfinite(b).all(axis=1) & (b[:, 0] >= -180) & (b[:, 2] <= 180) & (b[:, 1] >= -90) & (b[:, 3] <= 90)
    bad = np.flatnonzero(~ok)
    if not len(bad):
        return
    first = [round(float(v), 4) for v in b[bad[0]]]
    if gdf.crs is not None and gdf.crs.is_geographic:
        metres = bool((np.abs(b[bad][:, [0, 2]]) > 1000).any() or (np.abs(b[bad][:, [1, 3]]) > 1000).any())
        why = (
            "look like metres, but the file's CRS is geographic (degrees); a GeoJSON file without a 'crs' member is "
            "WGS 84 by RFC 7946: reproject it to EPSG:4326 (ogr2ogr -s_srs EPSG:<its CRS> -t_srs EPSG:4326) or use "
            "a format that carries its CRS (GPKG)"
            if metres
            else "lie outside lon -180..180, lat -90..90; fix the coordinates (longitude first, in degrees)"
        )
    else:
        why = f"have no place in WGS 84 when read in {gdf.crs}; check the file's CRS"
    log_.problem(f"zone(s) {_listed(names, bad)}: coordinates (first {first}) {why}")


def _zone_areas(wgs84: gpd.GeoSeries, radius: NDArray[np.float64], names: list[str], log_: ZoneLog) -> gpd.GeoSeries:
    """Zone geometries as areas: points and lines grown by their ``radius_m`` (circles, buffers); without a
    radius a point or line zone is a problem (it would block nothing or a single cell)."""
    kinds = wgs84.geom_type.to_numpy()
    thin = np.isin(kinds, ["Point", "MultiPoint", "LineString", "MultiLineString", "LinearRing"])
    if not thin.any():
        return wgs84
    has_radius = np.isfinite(radius) & (radius > 0)
    missing = np.flatnonzero(thin & ~has_radius)
    if len(missing):
        log_.problem(
            f"zone(s) {_listed(names, missing)} are {kinds[missing[0]]} features, which have no area; give polygons, "
            f"or a '{RADIUS}' column (metres) to make each point a circle and each line a corridor of that half-width"
        )
    out = wgs84.copy()
    points = np.flatnonzero(thin & has_radius & np.isin(kinds, ["Point"]))
    for i in points:
        g = wgs84.iloc[i]
        out.iloc[i] = circle_polygon(float(g.x), float(g.y), float(radius[i]))
    others = np.flatnonzero(thin & has_radius & ~np.isin(kinds, ["Point"]))
    if len(others):
        dist = np.zeros(len(wgs84))
        dist[others] = radius[others] / math.cos(math.pi / (4 * 16))  # circumscribed, as circles are
        grown = buffer_m(wgs84, dist)
        out.iloc[others] = grown.iloc[others].to_numpy()
    return out
