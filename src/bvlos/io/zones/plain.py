"""Plain vector zone files (GeoJSON, GPKG, ... through pyogrio) with optional limit and kind columns."""

from __future__ import annotations

import math
from pathlib import Path

import geopandas as gpd
import numpy as np
import pandas as pd

from bvlos.config.rules import KIND, LOWER, UPPER
from bvlos.errors import InputError
from bvlos.grid import WGS84
from bvlos.io.zones.common import ZoneLog, repair_geometries

#: Columns of a plain vector file that may hold the kind, tried in order.
KIND_COLUMNS = ("type", "restriction", "kind")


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


def read_plain(path: Path, kind_column: str | None, log_: ZoneLog) -> tuple[gpd.GeoDataFrame, bool]:
    """A vector file through pyogrio; returns the zone table and whether it has a kind column."""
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
    geoms = repair_geometries(log_, list(gdf.geometry.to_numpy()))
    frame = pd.DataFrame(
        {
            "name": names,
            "source": path.name,
            KIND: kinds,
            LOWER: lower,
            UPPER: upper,
            "identifier": ids,
            "format": "vector",
        }
    )
    out = gpd.GeoDataFrame(frame, geometry=gpd.GeoSeries(geoms, crs=gdf.crs), crs=gdf.crs)
    return out.to_crs(WGS84), kind_col is not None
