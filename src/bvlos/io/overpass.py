"""Download an area's buildings, obstacles and telecom sites from the Overpass API with osmnx.

One query per bbox asks for every tag bvlos reads ([`OVERPASS_TAGS`][bvlos.io.overpass.OVERPASS_TAGS]: buildings,
building parts, the obstacle kinds and the telecom tags), so the three tables share one download. osmnx
caches the response as JSON in ``cache_folder`` (``<sha1 of the request URL>.json``, osmnx's
own cache), so a second run with the same bbox needs no network. The tables have the columns
of the pyosmium readers in [`bvlos.io.osm`][bvlos.io.osm].

Each response file osmnx writes during a call is recorded, with its sha256, in
[`DOWNLOADS_MANIFEST`][bvlos.io.overpass.DOWNLOADS_MANIFEST] beside it
([`record_downloads`][bvlos.io.overpass.record_downloads]); ``bvlos cache clear --downloads``
([`clear_downloads`][bvlos.io.overpass.clear_downloads]) removes those files only, and only while they still hold what
was downloaded: never another ``*.json`` of the folder.

osmnx keeps its configuration in module globals; [`download_osm_features`][bvlos.io.overpass.download_osm_features] sets
them for the call only (cache folder, cache on, timeout, server) and restores them afterwards, so it is not
safe to call from several threads at once. When the Overpass host does not resolve (offline),
osmnx's rate-limit pause is switched off for the call, so a cache miss fails at once.

osmnx is an optional dependency (``pip install osmnx``, the ``overpass`` extra).
"""

from __future__ import annotations

import contextlib
import hashlib
import logging
import os
import re
import socket
from collections.abc import Iterator, Mapping, Set
from pathlib import Path
from urllib.parse import urlparse

import geopandas as gpd
import pandas as pd
import shapely

from bvlos.errors import InputError
from bvlos.grid import WGS84
from bvlos.io.osm import (
    BUILDING_COLUMNS,
    BUILDING_TAGS,
    NOT_BUILDING_VALUES,
    OsmFeatures,
    empty_buildings,
    node_square,
    warn_partial_buildings,
)
from bvlos.osmtags import ALL_OBSTACLE_HEIGHTS, kind_tags

log = logging.getLogger(__name__)

Bbox = tuple[float, float, float, float]


def overpass_tags(kinds: Mapping[str, float] | None = None) -> dict[str, bool | list[str]]:
    """The osmnx ``tags`` of the query: buildings, parts, obstacle kinds and telecom sites."""
    kinds = ALL_OBSTACLE_HEIGHTS if kinds is None else kinds
    tags: dict[str, bool | list[str]] = {"building": True, "building:part": True}
    for kind in kinds:
        key, value = kind_tags(kind)[0]  # the first tag of a kind selects it; the ingest stage tests the others
        if value == "*":
            tags[key] = True
            continue
        values = tags.setdefault(key, [])
        if isinstance(values, list) and value not in values:
            values.append(value)
    tags["telecom"] = ["antenna", "bts"]
    tags["communication:mobile_phone"] = True
    for value in ("mast", "tower"):  # man_made=mast|tower with tower:type=communication
        values = tags.setdefault("man_made", [])
        if isinstance(values, list) and value not in values:
            values.append(value)
    return tags


#: The tags of the default query.
OVERPASS_TAGS = overpass_tags()


@contextlib.contextmanager
def _osmnx_settings(ox: object, **values: object) -> Iterator[None]:
    settings = ox.settings  # type: ignore[attr-defined]
    old = {k: getattr(settings, k) for k in values}
    try:
        for k, v in values.items():
            setattr(settings, k, v)
        yield
    finally:
        for k, v in old.items():
            setattr(settings, k, v)


def _check_bbox(bbox: Bbox) -> Bbox:
    try:
        west, south, east, north = (float(v) for v in bbox)
    except (TypeError, ValueError):
        raise InputError(f"bbox {bbox!r} must be 4 numbers [west, south, east, north] in degrees") from None
    if not (-180 <= west < east <= 180 and -90 <= south < north <= 90):
        raise InputError(
            f"bbox {list(bbox)} must be [west, south, east, north] in degrees with west < east and south < north"
        )
    return west, south, east, north


#: The record of the Overpass responses bvlos downloaded into a cache folder: one ``<file name> <sha256>`` a line.
DOWNLOADS_MANIFEST = "bvlos-overpass-downloads.txt"
_RESPONSE_RE = re.compile(r"^[0-9a-f]{40}\.json$")  # osmnx's response files: the sha1 of the request, hex


def _sha256(path: Path) -> str:
    with open(path, "rb") as f:
        return hashlib.file_digest(f, "sha256").hexdigest()


def record_downloads(folder: Path, before: Set[Path]) -> int:
    """Record in ``folder``'s [`DOWNLOADS_MANIFEST`][bvlos.io.overpass.DOWNLOADS_MANIFEST] the osmnx response files
    (``<40 hex digits>.json``, regular files) in ``folder`` that are not in ``before``; returns how many."""
    new = sorted(
        p for p in folder.glob("*.json")
        if p not in before and _RESPONSE_RE.match(p.name) and p.is_file() and not p.is_symlink()
    )  # fmt: skip
    if new:
        lines = "".join(f"{p.name} {_sha256(p)}\n" for p in new)
        with open(folder / DOWNLOADS_MANIFEST, "a", encoding="utf-8") as f:
            f.write(lines)
    return len(new)


def clear_downloads(folder: Path) -> int:
    """Remove the Overpass responses recorded in ``folder``'s manifest that still hold what was downloaded (a
    regular file, its sha256 as recorded), then the manifest; returns how many files were removed. No other file is
    ever removed."""
    manifest = folder / DOWNLOADS_MANIFEST
    try:
        lines = manifest.read_text(encoding="utf-8").splitlines()
    except FileNotFoundError:
        return 0
    removed = 0
    for line in lines:
        name, _, digest = line.partition(" ")
        path = folder / name
        if not _RESPONSE_RE.match(name) or path.is_symlink() or not path.is_file():
            continue
        if _sha256(path) == digest.strip():
            path.unlink()
            removed += 1
        else:
            log.warning("overpass: %s changed since bvlos downloaded it; left in place", path)
    os.unlink(manifest)
    return removed


def _resolves(url: str) -> bool:
    """Whether the host of ``url`` has an address (a quick test for being online)."""
    host = urlparse(url).hostname
    try:
        return bool(host) and bool(socket.getaddrinfo(host, 443))
    except OSError:
        return False


def download_osm_features(
    bbox: Bbox,
    cache_folder: Path,
    *,
    tags: Mapping[str, bool | str | list[str]] | None = None,
    timeout_s: float = 180.0,
    overpass_url: str | None = None,
) -> gpd.GeoDataFrame:
    """The OSM features of a bbox as osmnx returns them, cached in ``cache_folder``.

    Parameters
    ----------
    bbox
        ``(west, south, east, north)``, WGS 84 degrees.
    cache_folder
        where osmnx keeps its JSON responses (created when missing), e.g. ``build/cache/``.
    tags
        the osmnx query tags; [`OVERPASS_TAGS`][bvlos.io.overpass.OVERPASS_TAGS] when None.
    timeout_s
        Overpass server timeout, seconds.
    overpass_url
        another Overpass server (osmnx's default, ``https://overpass-api.de/api``, when None).

    Returns
    -------
    geopandas.GeoDataFrame
        EPSG:4326, one row per node, way and relation that matches a tag, columns ``osm_type``,
        ``osm_id``, one column per tag key, geometry (points, lines, polygons with holes). Empty
        when the area has nothing.
    """
    try:
        import osmnx as ox
        from osmnx._errors import InsufficientResponseError, ResponseStatusCodeError
    except ImportError:
        raise InputError(
            "sources = 'overpass' needs the osmnx package: pip install osmnx (or the bvlos[overpass] extra)"
        ) from None
    import requests

    west, south, east, north = _check_bbox(bbox)
    folder = Path(cache_folder)
    folder.mkdir(parents=True, exist_ok=True)
    settings: dict[str, object] = {"use_cache": True, "cache_folder": str(folder), "requests_timeout": timeout_s}
    if overpass_url:
        settings["overpass_url"] = overpass_url
    if not _resolves(str(settings.get("overpass_url", ox.settings.overpass_url))):
        # offline: a cached response is still served; a miss fails at once instead of after
        # osmnx's 60 s rate-limit pause and its DNS-over-HTTPS fallback
        settings.update(overpass_rate_limit=False, doh_url_template=None)
    query: dict[str, bool | str | list[str]] = dict(OVERPASS_TAGS if tags is None else tags)
    before = set(folder.glob("*.json"))
    try:
        with _osmnx_settings(ox, **settings):
            gdf = ox.features_from_bbox((west, south, east, north), query)
    except InsufficientResponseError:
        gdf = gpd.GeoDataFrame(geometry=[], crs=WGS84)
    except (requests.RequestException, OSError, ResponseStatusCodeError, ValueError) as exc:
        raise InputError(
            f"cannot download OSM data for bbox {[west, south, east, north]} from Overpass ({exc}); "
            f"check the network, or give a local .osm.pbf extract as the source"
        ) from None
    finally:
        record_downloads(folder, before)
    if len(gdf):
        gdf = gdf.reset_index().rename(columns={"element": "osm_type", "id": "osm_id"})
    else:
        gdf = gpd.GeoDataFrame({"osm_type": [], "osm_id": []}, geometry=[], crs=WGS84)
    log.info("overpass: %s OSM features for bbox %s (cache %s)", f"{len(gdf):,}", [west, south, east, north], folder)
    return gdf


def _as_records(frame: pd.DataFrame, columns: list[str]) -> pd.DataFrame:
    """``columns`` of ``frame`` (absent ones added) built as the pyosmium reader builds its table,
    from records with None for missing values, so both get the same dtypes."""
    out = frame.reindex(columns=columns)
    records = out.astype(object).where(out.notna(), None).to_dict("records")
    return pd.DataFrame.from_records(records, columns=columns)


def buildings_from_features(features: gpd.GeoDataFrame) -> gpd.GeoDataFrame:
    """The buildings table of [`bvlos.io.osm.read_osm_buildings`][bvlos.io.osm.read_osm_buildings] from osmnx features.

    Ways and relations tagged ``building`` or ``building:part`` with a polygonal geometry, and
    building nodes as squares (the values of [`bvlos.io.osm.NOT_BUILDING_VALUES`][bvlos.io.osm.NOT_BUILDING_VALUES] left
    out), as in the pyosmium reader.
    """
    if features.empty:
        return empty_buildings()
    tagged = pd.Series(False, index=features.index)
    for key in ("building", "building:part"):
        if key in features:
            tagged |= features[key].notna()
    polygonal = features.geom_type.isin(["Polygon", "MultiPolygon"])
    keep = tagged & polygonal & features["osm_type"].isin(["way", "relation"])
    node = tagged & (features["osm_type"] == "node") & (features.geom_type == "Point")
    value = features["building"].astype(str).str.strip().str.lower() if "building" in features else None
    is_bldg = features["building"].notna() if "building" in features else pd.Series(False, index=features.index)
    not_bldg = node & (~is_bldg | (value.isin(NOT_BUILDING_VALUES) if value is not None else True))
    node_kept = node & ~not_bldg
    sel = features[keep.to_numpy()]
    frame = _as_records(pd.DataFrame(sel.drop(columns="geometry")), BUILDING_COLUMNS)
    frame["osm_id"] = sel["osm_id"].astype("int64").to_numpy()
    frame["footprint"] = "area"
    parts, index = shapely.get_parts(sel.geometry.to_numpy(), return_index=True)
    geoms = list(shapely.multipolygons(parts, indices=index)) if len(sel) else []
    nodes = features[node_kept.to_numpy()]
    if len(nodes):
        nframe = _as_records(pd.DataFrame(nodes.drop(columns="geometry")), BUILDING_COLUMNS)
        nframe["osm_id"] = nodes["osm_id"].astype("int64").to_numpy()
        nframe["footprint"] = "node"
        frame = pd.concat([frame, nframe], ignore_index=True)
        geoms += [node_square(p.x, p.y) for p in nodes.geometry]
    out = gpd.GeoDataFrame(frame.reset_index(drop=True), geometry=geoms, crs=WGS84)
    n_nodes = int(node.sum())
    out.attrs["tagged"] = {"building nodes": n_nodes}
    out.attrs["dropped"] = {"building nodes (not buildings)": int(not_bldg.sum())} if not_bldg.any() else {}
    return out


def read_overpass(
    bbox: Bbox,
    cache_folder: Path,
    *,
    obstacle_kinds: Mapping[str, float] | None = None,
    timeout_s: float = 180.0,
    overpass_url: str | None = None,
) -> OsmFeatures:
    """Buildings, obstacle features and telecom-site features of a bbox from one (cached) Overpass download.

    The same raw tables as [`bvlos.io.osm.read_osm`][bvlos.io.osm.read_osm] (``obstacles`` and ``telecom`` are the
    downloaded features themselves: the ingest stage keeps the objects of its kinds and sites);
    see [`download_osm_features`][bvlos.io.overpass.download_osm_features] for the parameters shared with it.
    """
    kinds = ALL_OBSTACLE_HEIGHTS if obstacle_kinds is None else obstacle_kinds
    tags = OVERPASS_TAGS if obstacle_kinds is None else overpass_tags(kinds)
    features = download_osm_features(bbox, cache_folder, tags=tags, timeout_s=timeout_s, overpass_url=overpass_url)
    buildings = buildings_from_features(features)
    log.info("overpass: %s building areas, %s features", f"{len(buildings):,}", f"{len(features):,}")
    warn_partial_buildings(buildings, "overpass")
    return OsmFeatures(buildings=buildings, obstacles=features, telecom=features)


def read_overpass_buildings(bbox: Bbox, cache_folder: Path, **kwargs: object) -> gpd.GeoDataFrame:
    """Building and building-part areas of a bbox from Overpass (columns of ``read_osm_buildings``)."""
    return read_overpass(bbox, cache_folder, **kwargs).buildings  # type: ignore[arg-type]


__all__ = [
    "BUILDING_TAGS",
    "OVERPASS_TAGS",
    "buildings_from_features",
    "download_osm_features",
    "overpass_tags",
    "read_overpass",
    "read_overpass_buildings",
]
