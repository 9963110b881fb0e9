"""The wireless infrastructure layer: source rows (OpenCelliD cells, OSM telecom sites) merged into towers.

Stages, each pure:

1. [`filter_tower_rows`][bvlos.ingest.towers.filter_tower_rows] keeps the rows a
[`CellFilter`][bvlos.config.rules.CellFilter] accepts (radio, country, operator,
   number of samples, last update), counting the rows each criterion drops;
2. [`cells_from_osm`][bvlos.ingest.towers.cells_from_osm] turns OSM telecom sites into rows of the same shape
   (``source_id`` ``osm-node-123``), so both sources can be concatenated;
3. [`towers_from_cells`][bvlos.ingest.towers.towers_from_cells] optionally clusters rows within ``cluster_radius_m``
   metres into one site at their mean position ([`cluster_labels`][bvlos.ingest.towers.cluster_labels]: the sectors,
   bands and operators of one mast sit a few metres apart in OpenCelliD's estimated positions), then merges the rows
   that fall in one ground cell into one tower (the paper preset: at most one per cell), or, for the physical
   models (``by_carrier``), the rows of one ground cell and one carrier (operator, radio, band: different carriers
   do not interfere, and a drone's modem uses its own operator's cells). A tower keeps the radios, operators and ids
   of its rows, their distinct sector azimuths and the median of their downtilts, heights and powers. Towers
   outside the box are kept up to ``reach`` cells from its edge, since they still serve the cells near it.
"""

from __future__ import annotations

import datetime as dt
import logging
from collections.abc import Callable, Iterable
from dataclasses import dataclass
from typing import Any

import geopandas as gpd
import numpy as np
import pandas as pd
import shapely
from numpy.typing import NDArray
from scipy.sparse import coo_matrix
from scipy.sparse.csgraph import connected_components
from scipy.spatial import cKDTree

from bvlos.config.rules import CellFilter, unix_day
from bvlos.errors import InputError
from bvlos.grid import WGS84, Grid
from bvlos.ingest.heights import parse_height
from bvlos.ingest.obstacles import objects, osm_ids
from bvlos.osmtags import OSM_RADIO_KEYS

log = logging.getLogger(__name__)

#: Columns of the rows `cells_from_osm` returns.
OSM_CELL_COLUMNS = ["radio", "mcc", "net", "operator", "lon", "lat", "height", "source_id", "source"]


def filter_tower_rows(cells: pd.DataFrame, flt: CellFilter) -> tuple[pd.DataFrame, dict[str, int]]:
    """The rows of ``cells`` that ``flt`` keeps, and how many rows each criterion dropped.

    Parameters
    ----------
    cells
        source rows with (some of) the columns ``radio`` (one radio, or several comma-joined as
        OSM sites have them: the row passes when one is wanted), ``mcc``, ``net``, ``samples``,
        ``updated`` (unix seconds).
    flt
        the criteria.

    Returns
    -------
    kept
        the rows kept, in their order, index reset.
    dropped
        rows dropped per criterion (``radio``, ``mcc``, ``net``, ``min_samples``, ``updated_after``),
        applied in that order, so a row counts under the first criterion it fails; criteria
        not set are absent.
    """

    def column(name: str) -> pd.Series:
        return cells[name] if name in cells else pd.Series(np.nan, index=cells.index)

    tests: list[tuple[str, pd.Series]] = []
    if flt.radio:
        radio = column("radio").astype("string").str.upper()
        wanted = "|".join(flt.radio)  # a row may name several radios, "GSM,LTE": one is enough
        tests.append(("radio", radio.isna() | radio.str.contains(rf"(?:^|,)\s*(?:{wanted})\s*(?:,|$)", regex=True)))
    for name in ("mcc", "net"):
        codes = getattr(flt, name)
        if codes:
            value = pd.to_numeric(column(name), errors="coerce")
            tests.append((name, value.isna() | value.isin(codes)))
    if flt.min_samples:
        samples = pd.to_numeric(column("samples"), errors="coerce")
        tests.append(("min_samples", samples.isna() | (samples >= flt.min_samples)))
    if isinstance(flt.updated_after, dt.date):  # a str was parsed to a date by CellFilter
        updated = pd.to_numeric(column("updated"), errors="coerce")
        tests.append(("updated_after", updated.isna() | (updated >= unix_day(flt.updated_after))))
    keep = pd.Series(True, index=cells.index)
    dropped: dict[str, int] = {}
    for name, passes in tests:
        fails = keep & ~passes.fillna(True).astype(bool)
        dropped[name] = int(fails.sum())
        keep &= ~fails
    if dropped:
        log.info(
            "tower rows: %s kept of %s (%s)",
            f"{int(keep.sum()):,}",
            f"{len(cells):,}",
            ", ".join(f"{n:,} dropped by {k}" for k, n in dropped.items()),
        )
    return cells[keep.to_numpy()].reset_index(drop=True), dropped


# ------------------------------------------------------------------------------ OSM sites
def cells_from_osm(features: gpd.GeoDataFrame) -> pd.DataFrame:
    """Source rows from OSM telecom sites (see `is_telecom_site`).

    Parameters
    ----------
    features
        one row per OSM object with tag columns (`TELECOM_TAGS`), ``osm_type``, ``osm_id``
        and a geometry (a node's point; a way's or relation's shape gives its centroid).

    Returns
    -------
    pandas.DataFrame
        columns [`OSM_CELL_COLUMNS`][bvlos.ingest.towers.OSM_CELL_COLUMNS]: ``radio`` (comma-joined radios from
        ``communication:gsm|umts|lte|5g=yes``, or None), ``mcc``/``net`` (NaN: OSM does not
        know them), ``operator`` (the tag), ``lon``/``lat`` (WGS 84), ``height`` (metres, NaN when
        untagged), ``source_id`` (``osm-<type>-<id>``), ``source`` (``osm``).
    """
    if features.empty:
        numeric = ("mcc", "net", "lon", "lat", "height")
        return pd.DataFrame({c: pd.Series(dtype=float if c in numeric else object) for c in OSM_CELL_COLUMNS})
    gdf = features.to_crs(WGS84) if features.crs is not None and features.crs != WGS84 else features

    def col(key: str) -> pd.Series:
        return gdf[key] if key in gdf else pd.Series(None, index=gdf.index, dtype=object)

    mobile = col("communication:mobile_phone")
    site = (
        (
            col("telecom").isin(["antenna", "bts"])
            | (mobile.notna() & (mobile != "no"))
            | (col("man_made").isin(["mast", "tower"]) & (col("tower:type") == "communication"))
        )
        & gdf.geometry.notna().to_numpy()
        & ~gdf.geometry.is_empty.to_numpy()
    )
    gdf = gdf[site.to_numpy()].reset_index(drop=True)
    radios = pd.Series([[] for _ in range(len(gdf))], index=gdf.index, dtype=object)
    for key, radio in OSM_RADIO_KEYS.items():
        has = (col(key) == "yes").to_numpy()
        for i in np.flatnonzero(has):
            if radio not in radios.iloc[i]:
                radios.iloc[i].append(radio)
    radio = radios.map(lambda r: ",".join(sorted(r)) if r else None)
    points = shapely.centroid(gdf.geometry.to_numpy())
    out = pd.DataFrame(
        {
            "radio": objects(radio),
            "mcc": np.nan,
            "net": np.nan,
            "operator": objects(col("operator")),
            "lon": shapely.get_x(points),
            "lat": shapely.get_y(points),
            "height": col("height").map(parse_height).astype(float).to_numpy(),
            "source_id": objects("osm-" + col("osm_type").astype(str) + "-" + osm_ids(col("osm_id")).astype(str)),
            "source": "osm",
        }
    )
    return out.astype({"lon": np.float64, "lat": np.float64, "mcc": np.float64, "net": np.float64})


# ------------------------------------------------------------------------------ towers
@dataclass(frozen=True)
class Towers:
    """Towers on the box grid.

    Attributes
    ----------
    col, row
        int64 (T,): ground cell of each tower (may lie outside the box, within reach).
    table
        one row per tower, columns [`TOWER_COLUMNS`][bvlos.ingest.towers.TOWER_COLUMNS]: ``tower_id`` (its index),
        ``col``, ``row``, ``lon``, ``lat`` (cell centre), ``rows`` (number of source rows), ``radio``
        (comma-joined radio types, or ``unknown``), ``operators`` (list of str: the ``operator`` of each row, else
        its ``net`` code), ``source_ids`` (list of str); ``carrier`` (int64: one id per distinct
        [`carrier_names`][bvlos.ingest.towers.carrier_names] value among the towers, -1 for a tower whose rows are
        of several carriers, which only ``by_carrier=False`` makes) and ``carrier_name`` (str, "" for -1);
        ``azimuths_deg`` (list of float: the distinct sector azimuths of its rows, degrees clockwise from north,
        sorted; empty = omnidirectional), ``downtilt_deg``, ``height_m``, ``power_dbm`` (float64: the median of its
        rows' values, NaN when none has one).
    """

    col: NDArray[np.int64]
    row: NDArray[np.int64]
    table: pd.DataFrame

    def __len__(self) -> int:
        return int(self.col.size)


def cluster_labels(x: NDArray[np.floating], y: NDArray[np.floating], radius_m: float) -> NDArray[np.int64]:
    """Site label of each point: points linked by chains of neighbours closer than ``radius_m``.

    Parameters
    ----------
    x, y
        float (k,), metric coordinates (metres).
    radius_m
        link distance, metres; 0 gives every point its own label.

    Returns
    -------
    numpy.ndarray
        int64 (k,), labels ``0..s-1`` numbered in order of each site's first point.

    Notes
    -----
    Single linkage (``scipy.spatial.cKDTree.query_pairs`` then connected components): a row of
    cells each within the radius of the next joins one site however long it is. O(k log k).
    """
    k = len(x)
    if k == 0:
        return np.zeros(0, dtype=np.int64)
    if radius_m <= 0:
        return np.arange(k, dtype=np.int64)
    pairs = cKDTree(np.column_stack([x, y])).query_pairs(radius_m, output_type="ndarray")
    graph = coo_matrix((np.ones(len(pairs)), (pairs[:, 0], pairs[:, 1])), shape=(k, k))
    _, labels = connected_components(graph, directed=False)
    # renumber in order of first appearance, so labels do not depend on scipy's numbering
    _, first, inverse = np.unique(labels, return_index=True, return_inverse=True)
    order = np.argsort(np.argsort(first))
    return order[inverse].astype(np.int64)


def _join_sorted(values: Iterable[object]) -> list[str]:
    return sorted({str(v) for v in values if v is not None and v == v and str(v) != ""})


def _join_radios(values: Iterable[object]) -> str:
    radios = _join_sorted(r for v in values if isinstance(v, str) for r in v.split(","))
    return ",".join(radios) or "unknown"


def _operators(cells: pd.DataFrame) -> NDArray[np.object_]:
    """Operator label of each row: its ``operator`` text, else its ``net`` code as text, else None."""
    k = len(cells)
    out = np.full(k, None, dtype=object)
    if "net" in cells:
        net = pd.to_numeric(cells["net"], errors="coerce")
        ok = net.notna().to_numpy()
        out[ok] = net[ok].astype(np.int64).astype(str).to_numpy()
    if "operator" in cells:
        op = cells["operator"]
        ok = (op.notna() & (op.astype(str) != "")).to_numpy()
        out[ok] = op[ok].astype(str).to_numpy()
    return out


def _code(values: pd.Series) -> NDArray[np.object_]:
    """Integer codes (mcc, net) as text, "" where missing."""
    v = pd.to_numeric(values, errors="coerce")
    out = np.full(len(v), "", dtype=object)
    ok = (v.notna() & np.isfinite(v)).to_numpy()
    out[ok] = v[ok].astype(np.int64).astype(str).to_numpy()
    return out


def carrier_names(cells: pd.DataFrame) -> NDArray[np.object_]:
    """The carrier of each source row as text: ``mcc-net radio`` and `` band`` when known (``244-91 LTE B3``).

    Parameters
    ----------
    cells
        source rows; optional columns ``mcc``, ``net``, ``operator``, ``radio``, ``band``.

    Returns
    -------
    numpy.ndarray
        object (k,): rows with equal names share a carrier. A row without a ``net`` code (OSM sites) is named by its
        ``operator`` tag instead, ``osm:<operator>`` (lower-cased; ``osm:`` without one), so it never shares a carrier
        with an OpenCelliD row; a missing mcc or radio type is ``?``.
    """
    k = len(cells)

    def column(name: str) -> pd.Series:
        return cells[name] if name in cells else pd.Series([None] * k, index=cells.index, dtype=object)

    mcc, net = _code(column("mcc")), _code(column("net"))
    operator = column("operator").astype("string").str.strip().str.lower().fillna("").to_numpy(dtype=object)
    radio = column("radio").astype("string").str.upper().str.replace(r"\s+", "", regex=True)
    radio = radio.map(lambda r: ",".join(sorted(r.split(","))) if isinstance(r, str) and r else "?", na_action=None)
    band = column("band").astype("string").str.strip().str.upper().fillna("").to_numpy(dtype=object)
    who = np.where(net != "", np.where(mcc != "", mcc, "?") + "-" + net, "osm:" + operator)
    out = who + " " + radio.to_numpy(dtype=object) + np.where(band != "", " " + band, "")
    return np.asarray(out, dtype=object)


def _azimuths(values: Iterable[float]) -> list[float]:
    return sorted({float(v) for v in values if np.isfinite(v)})


def _one_carrier(values: Iterable[int]) -> int:
    distinct = set(values)
    return distinct.pop() if len(distinct) == 1 else -1


def _one_name(values: Iterable[str]) -> str:
    distinct = set(values)
    return distinct.pop() if len(distinct) == 1 else ""


def _site_column(cells: pd.DataFrame, name: str) -> NDArray[np.float64]:
    if name not in cells:
        return np.full(len(cells), np.nan)
    return pd.to_numeric(cells[name], errors="coerce").to_numpy(dtype=np.float64)


def _merged_rows(rows: pd.DataFrame) -> pd.DataFrame:
    """One row per (row, col, group) of the source ``rows``, in that order: their count, radios, operators, source
    ids, carrier, antenna azimuths and median antenna values. The medians and counts are pandas' own; the text and
    list columns are merged by slicing the sorted rows' lists once per group, which pandas' aggregation with Python
    functions (a call per group and column through its machinery) did in 0.4 s for the 7,575 rows of the Helsinki
    region, against 0.05 s here."""
    keys = ["row", "col", "group"]
    grouped = rows.groupby(keys, sort=True)
    table = grouped[["downtilt_deg", "height_m", "power_dbm"]].median()
    table.insert(0, "rows", grouped.size())
    ordered = rows.sort_values(keys, kind="stable")  # groupby's order: the groups sorted, each in the rows' order
    starts = np.cumsum(np.r_[0, table["rows"].to_numpy()])
    columns: dict[str, tuple[list[Any], Callable[[list[Any]], object]]] = {
        "radio": (ordered["radio"].tolist(), _join_radios),
        "operators": (ordered["operator"].tolist(), _join_sorted),
        "source_ids": (ordered["source_id"].tolist(), list),
        "carrier": (ordered["carrier"].tolist(), _one_carrier),
        "carrier_name": (ordered["carrier_name"].tolist(), _one_name),
        "azimuths_deg": (ordered["azimuth_deg"].tolist(), _azimuths),
    }
    for name, (values, merge) in columns.items():
        merged = [merge(values[i:j]) for i, j in zip(starts[:-1].tolist(), starts[1:].tolist(), strict=True)]
        table[name] = merged if merged else pd.Series([], dtype=object)
    names = ["rows", "radio", "operators", "source_ids", "carrier", "carrier_name", "azimuths_deg"]
    return table[[*names, "downtilt_deg", "height_m", "power_dbm"]].reset_index()


#: The columns of [`Towers.table`][bvlos.ingest.towers.Towers], in order.
TOWER_COLUMNS = [
    "tower_id", "col", "row", "lon", "lat", "rows", "radio", "operators", "source_ids",
    "carrier", "carrier_name", "azimuths_deg", "downtilt_deg", "height_m", "power_dbm",
]  # fmt: skip


def towers_from_cells(
    cells: pd.DataFrame, grid: Grid, reach: int, *, cluster_radius_m: float = 0.0, by_carrier: bool = False
) -> Towers:
    """Merge source rows with ``lon``, ``lat``, ``source_id`` and ``radio`` columns into towers.

    Parameters
    ----------
    cells
        one row per radio cell or site, WGS 84 positions; optional ``mcc``, ``net`` (MNC) and ``operator`` (text)
        columns name the operator, ``band`` the band, and the antenna columns ``azimuth_deg``, ``downtilt_deg``,
        ``height_m``, ``power_dbm`` ([`bvlos.io.opencellid.SITE_COLUMNS`][bvlos.io.opencellid.SITE_COLUMNS]).
    grid
        the box.
    reach
        how many cells beyond the box edge a tower still serves (h under the paper preset).
    cluster_radius_m
        when positive, rows within this distance (metres, chained) first become one site at
        their mean position ([`cluster_labels`][bvlos.ingest.towers.cluster_labels]); 0 (default) keeps each row's
        position.
    by_carrier
        False (the paper preset: at most one tower per ground cell): the rows of one ground cell are one tower.
        True (the physical models): the rows of one ground cell and one carrier
        ([`carrier_names`][bvlos.ingest.towers.carrier_names]: operator, radio, band) are one tower, so a
        mast of two operators gives two towers in one cell.

    Returns
    -------
    Towers
        numbered in raster order of their cells (row, then column), then by carrier.
    """
    if not (np.isfinite(cluster_radius_m) and cluster_radius_m >= 0):
        raise InputError(f"towers.cluster_radius_m = {cluster_radius_m}: must be 0 or a positive number of metres")
    x, y = grid.from_lonlat(cells["lon"].to_numpy(dtype=float), cells["lat"].to_numpy(dtype=float))
    x, y = np.asarray(x, dtype=float), np.asarray(y, dtype=float)
    if cluster_radius_m > 0 and len(x):
        site = cluster_labels(x, y, cluster_radius_m)
        count = np.bincount(site).astype(float)
        x = (np.bincount(site, weights=x) / count)[site]
        y = (np.bincount(site, weights=y) / count)[site]
        sites = int(site.max()) + 1
        log.info(
            "towers: %s rows clustered within %g m into %s sites", f"{len(site):,}", cluster_radius_m, f"{sites:,}"
        )
    col, row = grid.cell_of(x, y)
    n, m = grid.width, grid.height
    near = (col >= -reach) & (col < n + reach) & (row >= -reach) & (row < m + reach)
    radio = cells["radio"].to_numpy(dtype=object) if "radio" in cells else np.full(len(cells), None, dtype=object)
    names = carrier_names(cells[near])
    carrier = np.unique(names.astype(str), return_inverse=True)[1].reshape(-1) if names.size else np.zeros(0, int)
    rows = pd.DataFrame(
        {
            "col": col[near],
            "row": row[near],
            "radio": radio[near],
            "operator": _operators(cells)[near],
            "source_id": cells["source_id"].to_numpy()[near],
            "carrier": carrier.astype(np.int64),
            "group": carrier.astype(np.int64) if by_carrier else np.zeros(carrier.size, np.int64),
            "carrier_name": names,
            **{c: _site_column(cells, c)[near] for c in ("azimuth_deg", "downtilt_deg", "height_m", "power_dbm")},
        }
    )
    table = _merged_rows(rows)
    cx, cy = grid.centre_of(table["col"].to_numpy(), table["row"].to_numpy())
    lon, lat = grid.to_lonlat(cx, cy)
    table.insert(0, "tower_id", np.arange(len(table), dtype=np.int64))
    table["lon"], table["lat"] = lon, lat
    kinds = {
        "carrier": np.int64,
        "azimuths_deg": object,
        **dict.fromkeys(("downtilt_deg", "height_m", "power_dbm"), float),
    }
    table = table[TOWER_COLUMNS].astype(kinds)
    if by_carrier and len(table):
        log.info(
            "towers: %s towers on %s carriers (operator, radio, band)",
            f"{len(table):,}", f"{table['carrier'].nunique():,}",
        )  # fmt: skip
    return Towers(col=table["col"].to_numpy(np.int64), row=table["row"].to_numpy(np.int64), table=table)
