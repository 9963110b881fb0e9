"""The obstacle layer: tallest obstacle top per ground cell, and the cubes it blocks.

Non-building obstacles from OSM ([`obstacles_from_features`][bvlos.ingest.obstacles.obstacles_from_features]) become
footprints before they are rasterised: a node is a disc of ``node_buffer_m`` metres radius (or half its ``diameter``,
half the ``rotor:diameter`` of a wind turbine; a tree its crown, half its ``diameter_crown``, else
[`TREE_CROWN_RADIUS_M`][bvlos.osmtags.TREE_CROWN_RADIUS_M]), a line (power lines, aerialways, contact lines, bridges,
any open way) is buffered by ``line_buffer_m`` metres on each side (a tree row by its crown radius), a closed way or
multipolygon keeps its area. Buffering is done in the UTM zone of the features' centre, the result is EPSG:4326.
Each obstacle has a vertical extent, ``bottom`` to ``height``
([`bvlos.ingest.heights.obstacle_extents`][bvlos.ingest.heights.obstacle_extents]).
Left out, and counted per kind: areas also tagged ``building``/``building:part`` (the buildings table
has them, with the building height rules; a building node has no footprint there and stays),
objects below ground (``location`` underground, underwater or indoor, or a negative ``layer``; for the world's kinds
of [`WORLD_OBSTACLE_HEIGHTS`][bvlos.osmtags.WORLD_OBSTACLE_HEIGHTS] also ``tunnel``) and objects whose kind has no
default height.
"""

from __future__ import annotations

import logging
from collections.abc import Mapping

import geopandas as gpd
import numpy as np
import pandas as pd
import shapely
from numpy.typing import NDArray
from rasterio.features import rasterize

from bvlos.config.parameters import LINE_BUFFER_M, NODE_BUFFER_M
from bvlos.errors import InputError
from bvlos.geometry import geojson_shapes
from bvlos.grid import WGS84, Grid, utm_crs
from bvlos.ingest.heights import obstacle_extents, obstacle_kinds, parse_height
from bvlos.osmtags import ALL_OBSTACLE_HEIGHTS, OBSTACLE_HEIGHTS, TREE_CROWN_RADIUS_M

log = logging.getLogger(__name__)

#: Columns of the table `obstacles_from_features` returns.
OBSTACLE_COLUMNS = ["osm_type", "osm_id", "kind", "height", "bottom", "rule", "name"]
#: Kinds whose footprint is a tree's crown.
#: Most vertices of a line that crosses or runs over itself buffered as it is: the buffer's time grows as the square
#: of its vertices (2,000 nodes round a triangle: 30 s), so a longer one is buffered as its convex hull, which holds
#: every part of it. Lines that do not cross themselves (any power line) are buffered as they are, of any length.
MAX_BUFFER_VERTICES = 100


def _bounded_lines(geoms: NDArray[np.object_]) -> NDArray[np.object_]:
    """``geoms`` with each line of more than [`MAX_BUFFER_VERTICES`][bvlos.ingest.obstacles.MAX_BUFFER_VERTICES]
    vertices that is not simple replaced by its convex hull (counted in the log)."""
    geoms = np.asarray(geoms, dtype=object).copy()
    big = np.flatnonzero(shapely.get_num_coordinates(geoms) > MAX_BUFFER_VERTICES)
    crossing = big[~shapely.is_simple(geoms[big])] if len(big) else big
    if len(crossing):
        geoms[crossing] = shapely.convex_hull(geoms[crossing])
        log.info("%s obstacle line(s) of more than %s nodes that cross themselves buffered as their convex hull",
                 f"{len(crossing):,}", MAX_BUFFER_VERTICES)  # fmt: skip
    return geoms


_TREES = frozenset({"natural=tree", "natural=tree_row"})
_BELOW_GROUND = frozenset({"underground", "underwater", "indoor"})


def _text(frame: pd.DataFrame, key: str) -> pd.Series:
    return frame[key] if key in frame else pd.Series(None, index=frame.index, dtype=object)


def objects(values: pd.Series | NDArray[np.object_]) -> pd.Series:
    """Values as an object Series with None for every missing value (NaN, NA, None)."""
    series = pd.Series(values, dtype=object) if not isinstance(values, pd.Series) else values.astype(object)
    return pd.Series(np.where(series.isna().to_numpy(), None, series.to_numpy()), index=series.index, dtype=object)


def osm_ids(values: pd.Series) -> pd.Series:
    """OSM ids as int64 when all are present and numeric, else as objects."""
    ids = pd.to_numeric(values, errors="coerce")
    return ids.astype(np.int64) if len(ids) and ids.notna().all() else objects(values)


def obstacles_from_features(
    features: gpd.GeoDataFrame,
    *,
    kinds: Mapping[str, float] | None = None,
    line_buffer_m: float = LINE_BUFFER_M,
    node_buffer_m: float = NODE_BUFFER_M,
) -> gpd.GeoDataFrame:
    """Non-building obstacles with heights and footprints from tagged OSM features.

    Parameters
    ----------
    features
        one row per OSM object (points, lines, polygons, any CRS), with tag columns
        (``man_made``, ``power``, ... ``height``, ``min_height``, ``diameter``, ``location``, ``layer``, ``name``)
        and optionally ``osm_type``, ``osm_id``.
    kinds
        default height in metres per kind;
        [`bvlos.osmtags.ALL_OBSTACLE_HEIGHTS`][bvlos.osmtags.ALL_OBSTACLE_HEIGHTS] when None. Only objects of one
        of these kinds are kept.
    line_buffer_m
        buffer on each side of lines, metres (> 0).
    node_buffer_m
        radius of the disc of a node without ``diameter``, metres (> 0).

    Returns
    -------
    geopandas.GeoDataFrame
        EPSG:4326, columns ``osm_type``, ``osm_id``, ``kind``, ``height`` (the top, metres, float64), ``bottom``
        (metres, 0: from the ground), ``rule`` (``height``, ``min_height`` or ``type_default``), ``name``, polygon
        geometry. ``attrs["dropped"]`` counts the objects left out by reason; ``attrs["by_kind"]`` per kind, ``read``
        (objects of the kind), ``kept`` and each reason.
    """
    kinds = ALL_OBSTACLE_HEIGHTS if kinds is None else kinds
    for name, value in (("line_buffer_m", line_buffer_m), ("node_buffer_m", node_buffer_m)):
        if not (np.isfinite(value) and value > 0):
            raise InputError(f"{name} = {value}: the obstacle buffer must be a positive number of metres")
    empty = gpd.GeoDataFrame(
        {c: pd.Series(dtype=float if c in ("height", "bottom") else object) for c in OBSTACLE_COLUMNS},
        geometry=[],
        crs=WGS84,
    )
    if features.empty:
        empty.attrs["dropped"], empty.attrs["by_kind"] = {}, {}
        return empty
    gdf = features.to_crs(WGS84) if features.crs is not None and features.crs != WGS84 else features
    kind = obstacle_kinds(gdf, kinds)
    # building areas are in the buildings table; a building mapped as a node has no footprint there
    polygonal_input = gdf.geom_type.isin(["Polygon", "MultiPolygon"]).to_numpy()
    is_building = (_text(gdf, "building").notna() | _text(gdf, "building:part").notna()) & polygonal_input
    layer = pd.to_numeric(_text(gdf, "layer"), errors="coerce")
    below = _text(gdf, "location").isin(_BELOW_GROUND) | (layer < 0)
    tunnel = _text(gdf, "tunnel")
    below |= tunnel.notna() & (tunnel != "no") & kind.notna() & ~kind.isin(list(OBSTACLE_HEIGHTS))
    geom = gdf.geometry
    no_geometry = geom.isna() | geom.is_empty
    why = pd.Series(None, index=gdf.index, dtype=object)
    for reason, mask in (
        ("no geometry", no_geometry), ("below ground", below), ("tagged as a building", is_building),
        ("not an obstacle kind", kind.isna()),
    ):  # fmt: skip
        why[mask.to_numpy()] = reason  # the last that applies wins: in the order of the counts below
    keep = why.isna().to_numpy()
    heights, bottoms, rule = obstacle_extents(gdf[keep], kind[keep], kinds)
    ok = np.isfinite(heights) & (heights > bottoms) & (heights > 0)
    why[np.flatnonzero(keep)[~ok]] = "no height"
    dropped = {r: int((why == r).sum()) for r in _REASONS}
    by_kind = _counts_by_kind(kind, why)
    keep = why.isna().to_numpy()
    gdf, heights, bottoms = gdf[keep].reset_index(drop=True), heights[ok], bottoms[ok]
    kind, rule = kind[keep].reset_index(drop=True), rule[ok].reset_index(drop=True)
    if gdf.empty:
        empty.attrs["dropped"], empty.attrs["by_kind"] = dropped, by_kind
        return empty

    # footprints, in metres
    west, south, east, north = gdf.total_bounds
    metric = gdf.geometry.to_crs(utm_crs((west + east) / 2, (south + north) / 2))
    gtype = metric.geom_type.to_numpy()
    diameter = _text(gdf, "diameter").map(parse_height).astype(float)
    rotor = _text(gdf, "rotor:diameter").map(parse_height).astype(float)
    crown = _text(gdf, "diameter_crown").map(parse_height).astype(float)
    tree = kind.isin(_TREES).to_numpy()
    radius = (diameter.fillna(rotor) / 2).fillna(node_buffer_m).to_numpy()
    radius = np.where(tree, (crown / 2).fillna(TREE_CROWN_RADIUS_M).to_numpy(), radius)
    polygonal = np.isin(gtype, ["Polygon", "MultiPolygon"])
    distance = np.where(np.isin(gtype, ["Point", "MultiPoint"]) | tree, radius, line_buffer_m)
    shapes = metric.to_numpy().copy()
    shapes[~polygonal] = shapely.buffer(_bounded_lines(shapes[~polygonal]), distance[~polygonal], quad_segs=8)
    shapes[polygonal] = shapely.make_valid(shapes[polygonal])
    out = gpd.GeoDataFrame(
        {
            "osm_type": objects(_text(gdf, "osm_type")),
            "osm_id": osm_ids(_text(gdf, "osm_id")),
            "kind": objects(kind),
            "height": heights,
            "bottom": bottoms,
            "rule": objects(rule),
            "name": objects(_text(gdf, "name")),
        },
        geometry=gpd.GeoSeries(shapes, crs=metric.crs).to_crs(WGS84).to_numpy(),
        crs=WGS84,
    )
    out.attrs["dropped"], out.attrs["by_kind"] = dropped, by_kind
    counts = out["kind"].value_counts()
    log.debug(  # the counts placed in the box, by kind and in total, follow in bvlos.workflow.layers
        "%s obstacles (%s); %s",
        f"{len(out):,}",
        ", ".join(f"{n:,} {k}" for k, n in counts.items()),
        ", ".join(f"{n:,} left out: {why}" for why, n in dropped.items() if n and why != "not an obstacle kind"),
    )
    return out


#: Why an object of an obstacle kind is left out, in the order they are tested.
_REASONS = ("not an obstacle kind", "tagged as a building", "below ground", "no geometry", "no height")


def _counts_by_kind(kind: pd.Series, why: pd.Series) -> dict[str, dict[str, int]]:
    """Per kind: ``read``, ``kept`` and the count of each reason an object was left out (those that occur)."""
    out: dict[str, dict[str, int]] = {}
    for k, reasons in why[kind.notna()].groupby(kind[kind.notna()], sort=False):
        counts = {"read": len(reasons), "kept": int(reasons.isna().sum())}
        counts.update({str(r): int(n) for r, n in reasons.value_counts().items()})
        out[str(k)] = counts
    return out


def rasterize_obstacles(obstacles: gpd.GeoDataFrame, grid: Grid, height_column: str = "height") -> NDArray[np.float64]:
    """H[y, x]: the tallest obstacle top in each ground cell, metres (0 = none).

    ``obstacles`` are polygons (or lines and points, which touch the cells they cross) with
    a height column in metres; any part of a footprint in a cell counts (``all_touched``).

    Returns float64, shape (m, n) (written to GeoTIFF as float32).
    """
    if obstacles.empty:
        return np.zeros(grid.shape, dtype=np.float64)
    gdf = obstacles.to_crs(grid.crs) if obstacles.crs != grid.crs else obstacles
    heights = gdf[height_column].to_numpy(dtype=float)
    ok = np.isfinite(heights) & (heights > 0) & gdf.geometry.notna().to_numpy() & ~gdf.geometry.is_empty.to_numpy()
    order = np.argsort(heights[ok], kind="stable")  # burnt lowest first, so the tallest wins
    geoms = gdf.geometry.to_numpy()[ok][order]
    values = heights[ok][order]
    if values.size == 0:
        return np.zeros(grid.shape, dtype=np.float64)
    return rasterize(
        zip(geojson_shapes(geoms), values, strict=True),
        out_shape=grid.shape,
        transform=grid.transform,
        fill=0.0,
        all_touched=True,
        dtype="float64",
    )


def rasterize_bottoms(
    obstacles: gpd.GeoDataFrame, grid: Grid, bottom_column: str = "min_height", height_column: str = "height"
) -> NDArray[np.float64]:
    """B[y, x]: the lowest obstacle bottom in each ground cell, metres (0 = from the ground, or no obstacle).

    Every obstacle of [`rasterize_obstacles`][bvlos.ingest.obstacles.rasterize_obstacles] counts, a missing bottom
    being 0, so a cell blocks from its lowest bottom to its tallest top: two obstacles of one cell block the gap
    between them too (the safe side). float64, shape (m, n).
    """
    if obstacles.empty:
        return np.zeros(grid.shape, dtype=np.float64)
    gdf = obstacles.to_crs(grid.crs) if obstacles.crs != grid.crs else obstacles
    heights = gdf[height_column].to_numpy(dtype=float)
    floor = pd.to_numeric(gdf[bottom_column], errors="coerce").to_numpy(dtype=float)
    floor = np.where(np.isfinite(floor) & (floor > 0) & (floor < heights), floor, 0.0)
    ok = np.isfinite(heights) & (heights > 0) & gdf.geometry.notna().to_numpy() & ~gdf.geometry.is_empty.to_numpy()
    if not ok.any() or not (floor[ok] > 0).any():
        return np.zeros(grid.shape, dtype=np.float64)
    order = np.argsort(-floor[ok], kind="stable")  # burnt highest first, so the lowest wins
    geoms = gdf.geometry.to_numpy()[ok][order]
    return rasterize(
        zip(geojson_shapes(geoms), floor[ok][order], strict=True),
        out_shape=grid.shape,
        transform=grid.transform,
        fill=0.0,
        all_touched=True,
        dtype="float64",
    )


def obstacle_blocked(
    obstacles: NDArray[np.floating],
    grid: Grid,
    clearance_m: float = 0.0,
    *,
    bottoms: NDArray[np.floating] | None = None,
) -> NDArray[np.bool_]:
    """Cubes an obstacle blocks: ``H + clearance > (z-½)ℓ`` (the paper), and with ``bottoms`` (B, (m, n), metres) also
    ``B - clearance < (z+½)ℓ`` where B > 0: a floating obstacle blocks from its bottom up. bool, shape (h, m, n)."""
    z = np.arange(1, grid.levels + 1)[:, None, None]
    blocked = (np.asarray(obstacles, dtype=float)[None, :, :] + clearance_m) > (z - 0.5) * grid.cell_size
    if bottoms is not None:
        b = np.asarray(bottoms, dtype=float)[None, :, :]
        blocked &= (b <= 0) | (b - clearance_m < (z + 0.5) * grid.cell_size)
    return blocked
