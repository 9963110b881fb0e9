"""The no-fly layer: which zones block, at which heights, and the cubes they block.

A zone table (as [`bvlos.io.zones.read_zones`][bvlos.io.zones.read_zones] returns it) has one row per zone volume,
in any CRS, with the columns

- ``kind``: the raw restriction or type of the source (``PROHIBITED``, ``R``, ``L``, ...);
- ``blocks``: bool, whether the zone blocks any cube at all;
- ``lower_m`` / ``upper_m``: float, metres, NaN = unlimited below / above;
- ``lower_ref`` / ``upper_ref``: the reference of each limit, ``"AGL"`` (above ground), ``"AMSL"`` (EGM96) or
  ``"WGS84"`` (the ellipsoid); a table without them is AGL.
- ``schedule``: when the zone applies ([`schedule_of`][bvlos.schedules.schedule_of] reads it); a zone whose
  schedule is not permanent is a *timed* zone, left out of the layer (its cubes stay free and keep their pairs):
  [`bvlos.ingest.timedzones`][bvlos.ingest.timedzones] gives its cubes and when it is active.

[`ZoneRules`][bvlos.config.rules.ZoneRules] decides ``blocks`` and the lowest blocked height from the kind;
[`rasterize_nofly`][bvlos.ingest.nofly.rasterize_nofly] turns the table into the bool (h, m, n) layer of [model
§2][model-layers]: a zone blocks every cube of every ground cell it touches whose span ``[(z-½)ℓ, (z+½)ℓ)`` overlaps
``[lower_m, upper_m]``. A table with none of these columns (a plain polygon file) blocks every
level, as in the paper.

Over terrain ([`Terrain`][bvlos.ingest.terrain.Terrain]) the levels of ground cell ``(y, x)`` stand on its highest
ground ``high``, and every limit is brought into that frame cell by cell, on the safe side (a cube is blocked when
any part of it may lie in the zone, whatever the ground does between ``low`` and ``high`` in the cell): an AGL lower
limit ``L`` becomes ``L − (high − low)`` (the cube's top may stand that much higher above the lowest ground), an AGL
upper limit stays ``U`` (the cube's bottom is at least ``(z−½)ℓ`` above every ground of the cell), an AMSL limit
``A`` becomes ``A − high``, a WGS 84 (ellipsoidal) limit ``E`` becomes ``E − N − high`` with ``N`` the EGM96
undulation at the cell's centre ([`undulation`][bvlos.datums.undulation]; ``N`` changes by less than a metre per
kilometre, far less across a cell). The cube test is then the flat one, with the same edges.
"""

from __future__ import annotations

import logging
import math
import warnings
from collections import Counter
from dataclasses import dataclass

import geopandas as gpd
import numpy as np
import pandas as pd
import shapely
from numpy.typing import NDArray
from pyproj import Transformer
from rasterio.features import rasterize

from bvlos.config.rules import (
    BLOCKS,
    KIND,
    LOWER,
    LOWER_REF,
    SCHEDULE,
    UPPER,
    UPPER_REF,
    ZONE_COLUMNS,
    ZoneRules,
    is_missing_kind,
)
from bvlos.datums import AMSL_DATUM, undulation
from bvlos.errors import DataWarning, InputError, VerticalReferenceWarning, ZoneNotPlacedWarning
from bvlos.grid import Grid
from bvlos.ingest.terrain import Terrain
from bvlos.schedules import schedule_of

log = logging.getLogger(__name__)


def apply_zone_rules(zones: gpd.GeoDataFrame, rules: ZoneRules, *, source: str = "zones") -> gpd.GeoDataFrame:
    """Set ``blocks`` and raise ``lower_m`` of each zone by the rule of its ``kind``.

    Parameters
    ----------
    zones
        Zone table with ``kind``, ``lower_m``, ``upper_m`` (metres above ground, NaN = unlimited).
        A missing kind (None/NaN) is a zone of an untyped no-fly file: it blocks, silently. An
        empty string or a kind no rule names follows ``rules.unknown``, with one counted
        [`DataWarning`][bvlos.errors.DataWarning] naming ``source``.
    rules
        The kind rules.
    source
        Name of the source in the warning.

    Returns
    -------
    geopandas.GeoDataFrame
        A copy with ``blocks`` (bool) set; a ``ceiling`` rule sets ``lower_m = max(lower_m, ceiling)``.
        A zone whose blocked interval comes out empty (``lower_m > upper_m``, both limits in one reference) gets
        ``blocks = False``.

    Notes
    -----
    A ceiling (metres above ground) meeting an AMSL or WGS 84 lower limit is compared with it as a number,
    ``max(lower_m, ceiling)`` in the limit's reference: what [`rasterize_nofly`][bvlos.ingest.nofly.rasterize_nofly]
    did before terrain, and on the safe side over terrain wherever the ground lies above that reference's zero
    (above sea level, or above the ellipsoid), since a floor ``ceiling`` above such ground is at least ``ceiling``
    above the reference.
    """
    out = zones.copy()
    n = len(out)
    lower = out[LOWER].to_numpy(dtype=float).copy() if LOWER in out else np.full(n, np.nan)
    upper = out[UPPER].to_numpy(dtype=float) if UPPER in out else np.full(n, np.nan)
    lower_ref, upper_ref = references(out, LOWER_REF), references(out, UPPER_REF)
    lower_ref[np.isnan(lower)] = "AGL"  # an unlimited lower limit (or the ceiling that replaces it) is above ground
    upper_ref[np.isnan(upper)] = "AGL"
    blocks = np.ones(n, dtype=bool)
    unknown: Counter[str] = Counter()
    kinds = out[KIND].tolist() if KIND in out else [None] * n
    for i, kind in enumerate(kinds):  # one step per zone
        if is_missing_kind(kind):
            continue
        rule = rules.rule_of(kind)
        if rule is None:
            unknown[repr(str(kind).strip()) if str(kind).strip() else "no kind"] += 1
            blocks[i] = rules.unknown == "block"
        elif rule.action == "allow":
            blocks[i] = False
        elif rule.action == "ceiling" and rule.ceiling_m is not None:
            lower[i] = rule.ceiling_m if math.isnan(lower[i]) else max(lower[i], rule.ceiling_m)
    same = lower_ref == upper_ref  # limits in two frames cannot be compared without the ground
    blocks &= ~(same & (np.nan_to_num(lower, nan=-np.inf) > np.nan_to_num(upper, nan=np.inf)))
    if unknown:
        what = "blocked within their limits" if rules.unknown == "block" else "not blocking"
        listed = ", ".join(f"{k} ×{c}" for k, c in sorted(unknown.items()))
        warnings.warn(
            f"{source}: {sum(unknown.values())} zone(s) of a kind with no rule ({listed}) {what}; "
            f"name the kind under [no_fly] block, allow or ceiling_m",
            DataWarning,
            stacklevel=2,
        )
    out[LOWER] = lower
    out[UPPER] = upper
    if LOWER_REF in out or UPPER_REF in out:
        out[LOWER_REF] = lower_ref
        out[UPPER_REF] = upper_ref
    out[BLOCKS] = blocks
    first = [c for c in ZONE_COLUMNS if c in out]
    out = out[[*first, *(c for c in out.columns if c not in first)]]
    log.info("%s: %s zone volumes, %s blocking", source, f"{n:,}", f"{int(blocks.sum()):,}")
    return out


def references(zones: pd.DataFrame, column: str) -> NDArray[np.str_]:
    """The vertical reference of each row's limit in ``column`` (``lower_ref`` / ``upper_ref``), ``"AGL"`` where the
    table has no such column or no value; str, shape (rows,)."""
    if column not in zones:
        return np.full(len(zones), "AGL", dtype="<U5")
    values = zones[column].astype(object).where(zones[column].notna(), "AGL")
    return np.asarray([str(v).strip().upper() or "AGL" for v in values], dtype="<U5")


def levels_blocked(lower: float, upper: float, grid: Grid) -> NDArray[np.bool_]:
    """Levels whose cube ``[(z-½)ℓ, (z+½)ℓ)`` overlaps ``[lower, upper]``; bool, shape (h,)."""
    z = np.arange(1, grid.levels + 1)
    bottom, top = (z - 0.5) * grid.cell_size, (z + 0.5) * grid.cell_size
    return (bottom <= upper) & (top > lower)


def every_level_mask(zones: gpd.GeoDataFrame, grid: Grid) -> NDArray[np.bool_]:
    """bool (len(zones),): the zones that block (``blocks``, absent: all) every level of the grid with their
    ``lower_m`` / ``upper_m`` (absent or NaN: unlimited), the ones a geofence's exclusion polygons hold (an exclusion
    polygon forbids every height). Rows with an empty geometry are False."""
    n = len(zones)
    if n == 0:
        return np.zeros(0, dtype=bool)
    keep = np.array(zones.geometry.notna() & ~zones.geometry.is_empty, dtype=bool)
    if BLOCKS in zones:
        keep &= zones[BLOCKS].astype(object).where(zones[BLOCKS].notna(), True).astype(bool).to_numpy()
    lower = zones[LOWER].to_numpy(dtype=float) if LOWER in zones else np.full(n, np.nan)
    upper = zones[UPPER].to_numpy(dtype=float) if UPPER in zones else np.full(n, np.nan)
    lower, upper = np.nan_to_num(lower, nan=-np.inf), np.nan_to_num(upper, nan=np.inf)
    every = np.array([levels_blocked(lo, up, grid).all() for lo, up in zip(lower, upper, strict=True)], dtype=bool)
    return keep & every


def levels_blocked_over(lower: NDArray[np.float64], upper: NDArray[np.float64], grid: Grid) -> NDArray[np.bool_]:
    """[`levels_blocked`][bvlos.ingest.nofly.levels_blocked] for limits given per ground cell, in the frame of each
    cell's levels (metres above its highest ground); ``lower``, ``upper`` float64 (k,), result bool (h, k)."""
    z = np.arange(1, grid.levels + 1)[:, None]
    bottom, top = (z - 0.5) * grid.cell_size, (z + 0.5) * grid.cell_size
    return (bottom <= upper[None, :]) & (top > lower[None, :])


def limit_in_level_frame(
    value: float,
    reference: str,
    side: str,
    high: NDArray[np.float64],
    low: NDArray[np.float64],
    geoid: NDArray[np.float64] | None,
) -> NDArray[np.float64]:
    """One zone limit in the frame of each cell's levels (metres above the cell's highest ground), on the safe side.

    Parameters
    ----------
    value
        The limit, metres above ``reference``; ``-inf`` / ``inf`` = unlimited.
    reference
        ``"AGL"``, ``"AMSL"`` (EGM96) or ``"WGS84"`` (ellipsoid).
    side
        ``"lower"`` or ``"upper"``: an AGL lower limit is taken above the cell's lowest ground
        (``value − (high − low)``), an AGL upper limit above its highest (``value``).
    high, low
        float64 (k,): the highest and lowest ground of the cells, metres AMSL (EGM96).
    geoid
        float64 (k,): the EGM96 undulation ``N`` at the cells' centres, metres; needed for ``"WGS84"``.

    Returns
    -------
    NDArray[np.float64]
        float64 (k,), metres above each cell's highest ground.
    """
    if not math.isfinite(value):
        return np.full(high.shape, value)
    if reference == "AGL":
        return value - (high - low) if side == "lower" else np.full(high.shape, value)
    if reference == "AMSL":
        return value - high
    if reference == "WGS84":
        if geoid is None:
            raise ValueError("a WGS84 limit needs the geoid undulation of the cells")
        return value - geoid - high
    raise InputError(f"zone limit reference {reference!r} is not one of AGL, AMSL, WGS84; fix the zone table")


def blocking_zones(zones: gpd.GeoDataFrame, grid: Grid, *, buffer_m: float = 0.0) -> gpd.GeoDataFrame:
    """The zones [`rasterize_nofly`][bvlos.ingest.nofly.rasterize_nofly] rasterises: rows that block, with a geometry,
    that can reach the box,
    in the grid's CRS, grown by ``buffer_m`` metres (what ``zones.geojson`` shows)."""
    return _blocking_rows(zones, grid, buffer_m) if len(zones) else zones


def _blocking_rows(zones: gpd.GeoDataFrame, grid: Grid, buffer_m: float = 0.0) -> gpd.GeoDataFrame:
    """Rows that block, with a geometry, near the grid, in the grid's CRS."""
    if zones.crs is None:
        raise InputError("no-fly zones have no CRS; set one (GeoDataFrame.set_crs) before rasterising")
    gdf = zones[zones.geometry.notna() & ~zones.geometry.is_empty]
    if BLOCKS in gdf:
        flags = gdf[BLOCKS].astype(object).where(gdf[BLOCKS].notna(), True)  # a missing flag blocks
        gdf = gdf[flags.astype(bool).to_numpy()]
    if len(gdf) and gdf.crs != grid.crs:
        # keep the zones that can reach the box before reprojecting (a national file has thousands)
        t = Transformer.from_crs(grid.crs, gdf.crs, always_xy=True)
        xmin, ymin, xmax, ymax = grid.raster_bounds
        pad = grid.cell_size + buffer_m
        bounds = t.transform_bounds(xmin - pad, ymin - pad, xmax + pad, ymax + pad, densify_pts=21)
        if all(math.isfinite(b) for b in bounds):
            gdf = gdf.iloc[gdf.sindex.query(shapely.box(*bounds), predicate="intersects")]
        gdf = gdf.to_crs(grid.crs)
    if buffer_m > 0 and len(gdf):
        gdf = gdf.set_geometry(gdf.geometry.buffer(buffer_m, quad_segs=8))
    return gdf


def rasterize_nofly(
    zones: gpd.GeoDataFrame,
    grid: Grid,
    *,
    buffer_m: float = 0.0,
    terrain: Terrain | None = None,
    timed: bool = False,
) -> NDArray[np.bool_]:
    """Cubes in a no-fly zone; bool, shape (h, m, n). Zones are grown by ``buffer_m`` metres first
    (``[flight] zone_buffer_m``), horizontally.

    A zone blocks every cube of every cell it touches (``all_touched``), at every level,
    unless it has ``lower_m`` / ``upper_m`` columns (NaN = unlimited),
    in which case only the levels overlapping ``[lower, upper]`` are blocked. Rows whose
    ``blocks`` column is False are skipped (a missing value blocks).

    Parameters
    ----------
    zones
        The zone table (any CRS), with ``lower_ref`` / ``upper_ref`` (``"AGL"``, ``"AMSL"``, ``"WGS84"``; AGL when
        missing).
    grid
        The box.
    buffer_m
        Horizontal growth of every zone, metres.
    terrain
        The ground under the grid, or None (flat ground). Without it every limit is taken as metres above the flat
        ground, with one [`VerticalReferenceWarning`][bvlos.errors.VerticalReferenceWarning] when some are AMSL or
        WGS84. With it the limits are brought into each cell's level frame (module docstring), cell by cell.
    timed
        rasterise the timed zones too (a schedule that is not permanent); by default they are left out.

    Notes
    -----
    One rasterisation of the (m, n) footprint per distinct set of blocked levels (flat) or per distinct set of
    limits (terrain), usually one or two; zones that cannot reach the box are dropped before reprojection. A WGS84
    limit costs one geoid interpolation per ground cell, once.
    """
    blocked = np.zeros(grid.shape3d, dtype=bool)
    if not timed and SCHEDULE in zones and len(zones):
        zones = zones[[schedule_of(v).permanent for v in zones[SCHEDULE]]]
    if zones.empty:
        return blocked
    gdf = _blocking_rows(zones, grid, buffer_m)
    if not len(gdf):
        return blocked
    lower = gdf[LOWER].to_numpy(dtype=float) if LOWER in gdf else np.full(len(gdf), np.nan)
    upper = gdf[UPPER].to_numpy(dtype=float) if UPPER in gdf else np.full(len(gdf), np.nan)
    lower, upper = np.nan_to_num(lower, nan=-np.inf), np.nan_to_num(upper, nan=np.inf)
    patterns = np.zeros((0, grid.levels), dtype=bool)
    distinct: list[tuple[float, float, str, str]] = []
    refs = np.stack([references(gdf, LOWER_REF), references(gdf, UPPER_REF)], axis=1)
    refs[~np.isfinite(lower), 0] = "AGL"
    refs[~np.isfinite(upper), 1] = "AGL"
    if terrain is None:
        _warn_sea_as_agl(gdf, refs)
        masks = np.stack([levels_blocked(lo, up, grid) for lo, up in zip(lower, upper, strict=True)])
        # one rasterisation per distinct set of blocked levels (usually one: all levels)
        patterns, which = np.unique(masks, axis=0, return_inverse=True)
    else:
        if terrain.high.shape != grid.shape:
            raise ValueError(f"terrain of shape {terrain.high.shape} does not fit the grid {grid.shape}")
        keys = [(lo, up, a, b) for lo, up, (a, b) in zip(lower, upper, refs.tolist(), strict=True)]
        distinct = list(dict.fromkeys(keys))  # one rasterisation per distinct set of limits
        number = {key: i for i, key in enumerate(distinct)}
        which = np.array([number[key] for key in keys], dtype=np.intp)
    which = which.ravel()
    geoms = gdf.geometry.to_numpy()
    footprints: dict[int, NDArray[np.bool_]] = {}
    geoid: NDArray[np.float64] | None = None
    for k in range(int(which.max()) + 1):
        if terrain is None and not patterns[k].any():
            continue
        footprint = rasterize(
            ((g, 1) for g in geoms[which == k]),
            out_shape=grid.shape,
            transform=grid.transform,
            fill=0,
            all_touched=True,
            dtype="uint8",
        ).astype(bool)
        if terrain is None:
            blocked[patterns[k]] |= footprint[None, :, :]
            footprints[k] = footprint
            continue
        if geoid is None and "WGS84" in distinct[k][2:]:
            geoid = cell_undulations(grid)
        rows, cols = np.nonzero(footprint)
        levels = levels_over_terrain(distinct[k], rows, cols, grid, terrain, geoid)
        if levels.any():
            blocked[:, rows, cols] |= levels
            footprints[k] = footprint
    _check_placed(gdf, geoms, which, footprints, grid)
    return blocked


def levels_over_terrain(
    limits: tuple[float, float, str, str],
    rows: NDArray[np.intp],
    cols: NDArray[np.intp],
    grid: Grid,
    terrain: Terrain,
    geoid: NDArray[np.float64] | None = None,
) -> NDArray[np.bool_]:
    """The levels one zone blocks in ground cells ``(rows, cols)`` over terrain; bool, shape (h, k).

    ``limits`` is ``(lower, upper, lower_ref, upper_ref)``, metres (``-inf`` / ``inf`` = unlimited) above the
    references; ``geoid`` is [`cell_undulations`][bvlos.ingest.nofly.cell_undulations] of the grid (computed here
    when a limit is WGS84 and it is None).
    """
    lo, up, lo_ref, up_ref = limits
    if geoid is None and "WGS84" in (lo_ref, up_ref):
        geoid = cell_undulations(grid)
    high, low = terrain.high[rows, cols], terrain.low[rows, cols]
    n = None if geoid is None else geoid[rows, cols]
    return levels_blocked_over(
        limit_in_level_frame(lo, lo_ref, "lower", high, low, n),
        limit_in_level_frame(up, up_ref, "upper", high, low, n),
        grid,
    )


def cell_undulations(grid: Grid) -> NDArray[np.float64]:
    """float64 (m, n): the EGM96 undulation ``N`` at each ground cell's centre, metres (ellipsoidal height =
    AMSL + N)."""
    rows, cols = np.indices(grid.shape)
    lon, lat = grid.to_lonlat(*grid.centre_of(cols, rows))
    return undulation(AMSL_DATUM, lon, lat)


def _warn_sea_as_agl(gdf: gpd.GeoDataFrame, refs: NDArray[np.str_]) -> None:
    """One VerticalReferenceWarning when zones with AMSL/WGS84 limits are read over flat ground."""
    sea = (refs != "AGL").any(axis=1)
    if not sea.any():
        return
    sources = sorted({str(v) for v in gdf["source"].to_numpy()[sea]}) if "source" in gdf else []
    where = f" ({', '.join(sources)})" if sources else ""
    warnings.warn(
        f"{int(sea.sum()):,} zone volume(s){where} have AMSL/WGS84 limits; with no terrain model they are taken as "
        f"heights above ground (exact at sea level; inland a lower limit is taken too high); give AGL limits to be "
        f"exact, or add [terrain] to the area file",
        VerticalReferenceWarning,
        stacklevel=3,
    )


def _check_placed(
    gdf: gpd.GeoDataFrame,
    geoms: NDArray[np.object_],
    which: NDArray[np.intp],
    footprints: dict[int, NDArray[np.bool_]],
    grid: Grid,
) -> None:
    """Warn about blocking zones that reach the box but were burnt into none of its cells.

    A zone whose limits miss every level (e.g. a lower limit above the ceiling) is only logged; a zone that
    should block and marks no cell where it meets the box (a degenerate geometry) is a
    [`ZoneNotPlacedWarning`][bvlos.errors.ZoneNotPlacedWarning]: a zone must never vanish silently.
    """
    box = shapely.box(*grid.raster_bounds)
    meets = shapely.intersects(geoms, box) & ~shapely.touches(geoms, box)  # sharing only an edge is not inside
    if not meets.any():
        return
    idx = np.flatnonzero(meets)
    no_level = idx[[int(which[i]) not in footprints for i in idx]]
    if len(no_level):
        log.info(
            "%s zone(s) reach the box but their vertical limits miss every level up to the ceiling %g m",
            f"{len(no_level):,}", grid.levels * grid.cell_size,
        )  # fmt: skip
    placed = idx[[int(which[i]) in footprints for i in idx]]
    if not len(placed):
        return
    points = shapely.point_on_surface(shapely.intersection(geoms[placed], box))
    col, row = grid.cell_of(shapely.get_x(points), shapely.get_y(points))
    col = np.clip(col, 0, grid.width - 1)
    row = np.clip(row, 0, grid.height - 1)
    hit = np.array([footprints[int(which[i])][r, c] for i, r, c in zip(placed, row, col, strict=True)], dtype=bool)
    lost = placed[~hit]
    if len(lost):
        names = gdf["name"].astype(str).to_numpy()[lost] if "name" in gdf else lost.astype(str)
        shown = ", ".join(repr(v) for v in names[:5]) + (f" and {len(lost) - 5:,} more" if len(lost) > 5 else "")
        warnings.warn(
            f"{len(lost):,} no-fly zone(s) ({shown}) reach the box but block none of its cells; check their geometry",
            ZoneNotPlacedWarning,
            stacklevel=3,
        )


@dataclass(frozen=True)
class NoflyCounts:
    """Counts of a no-fly layer, for the log.

    Attributes
    ----------
    zones
        Zone volumes read.
    by_kind
        ``kind -> (blocking, not blocking)`` zone counts; untyped zones under ``"(untyped)"``.
    cells_pct
        Percentage of ground cells with at least one blocked cube.
    cubes_pct
        Percentage of the (h, m, n) cubes blocked.
    """

    zones: int
    by_kind: dict[str, tuple[int, int]]
    cells_pct: float
    cubes_pct: float

    def __str__(self) -> str:
        parts = []
        for kind, (b, a) in self.by_kind.items():
            bits = [f"{b:,} blocking"] * bool(b) + [f"{a:,} not blocking"] * bool(a)
            parts.append(f"{kind}: {', '.join(bits)}")
        kinds = "; ".join(parts)
        return (
            f"no-fly: {self.zones:,} zone volumes ({kinds or 'none'}); "
            f"{self.cells_pct:.1f}% of ground cells and {self.cubes_pct:.1f}% of cubes blocked"
        )


def nofly_counts(zones: gpd.GeoDataFrame | None, blocked: NDArray[np.bool_]) -> NoflyCounts:
    """Zones per kind (blocking or not) and the share of ground cells and cubes blocked.

    Parameters
    ----------
    zones
        The zone table (any CRS), or None when the area has no zones.
    blocked
        bool (h, m, n), as [`rasterize_nofly`][bvlos.ingest.nofly.rasterize_nofly] returns it.
    """
    by_kind: dict[str, tuple[int, int]] = {}
    n = 0
    if zones is not None and len(zones):
        n = len(zones)
        kinds = zones[KIND] if KIND in zones else pd.Series([None] * n, index=zones.index)
        labels = ["(untyped)" if is_missing_kind(k) else str(k) for k in kinds]
        flags = (
            zones[BLOCKS].astype(object).where(zones[BLOCKS].notna(), True).astype(bool).tolist()
            if BLOCKS in zones
            else [True] * n
        )
        counts: Counter[tuple[str, bool]] = Counter(zip(labels, flags, strict=True))
        for label in sorted(set(labels)):
            by_kind[label] = (counts[(label, True)], counts[(label, False)])
    cells = 100.0 * float(blocked.any(axis=0).mean()) if blocked.size else 0.0
    cubes = 100.0 * float(blocked.mean()) if blocked.size else 0.0
    return NoflyCounts(zones=n, by_kind=by_kind, cells_pct=cells, cubes_pct=cubes)


def nofly_summary(zones: gpd.GeoDataFrame | None, blocked: NDArray[np.bool_]) -> str:
    """One log line: zone volumes per kind, blocking or not, and the share of cells and cubes blocked.

    E.g. ``"no-fly: 79 zone volumes (L: 26 blocking; R: 53 blocking); 3.2% of ground cells and 2.9% of cubes
    blocked"``.
    """
    return str(nofly_counts(zones, blocked))
