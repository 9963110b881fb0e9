"""The QGIS files of an output folder: a style (``.qml``) next to every output layer, and a project (``project.qgs``)
that opens them styled and grouped.

A style named ``<file stem>.qml`` next to its data file is the one QGIS loads by itself when the file is added to a
map; the project embeds the same XML in each ``<maplayer>``, so it opens styled even without the ``.qml`` files.
Paths in the project are relative (``./layers/coverage.tif``), so the folder can be moved or zipped. The project's
CRS is the grid's projected one (the rasters'); the GeoJSON layers are in WGS 84 (RFC 7946).

The styles come from [`bvlos.export.styles`][bvlos.export.styles] (the catalogue) with their ranges read from the data
by [`bvlos.export.colour_ranges`][bvlos.export.colour_ranges]; the XML is built by
[`bvlos.export.qgisxml`][bvlos.export.qgisxml] in the form QGIS 3.22 writes (``<pipe>``/``<rasterrenderer>`` for
rasters, ``<renderer-v2>`` for vectors). Nothing here imports QGIS; ``tests/qgis_check.py`` opens the result with
PyQGIS.
"""

from __future__ import annotations

import hashlib
import logging
import xml.etree.ElementTree as ET
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np
from pyproj import CRS

from bvlos.export.attribution import SourceCredit, credit_lines
from bvlos.export.colour_ranges import geojson_features, layer_style, present_layers
from bvlos.export.qgisxml import QGIS_VERSION, element, num, to_text
from bvlos.export.styles import LAYER_BY_KEY, LayerInfo, Style, default_level
from bvlos.grid import Grid

log = logging.getLogger(__name__)

PROJECT_NAME = "project.qgs"
WGS84 = CRS.from_epsg(4326)


def _check_level(levels: int, cell_size: float, level: int | None) -> int:
    z = default_level(levels, cell_size) if level is None else level
    if not (isinstance(z, int | np.integer) and 1 <= z <= levels):
        raise ValueError(f"default_level = {level!r} must be a level in 1..{levels}")
    return int(z)


def write_styles(
    out_dir: Path | str,
    *,
    levels: int,
    cell_size: float,
    default_level: int | None = None,
    mission_names: Sequence[str] | None = None,
) -> list[Path]:
    """Write ``<stem>.qml`` next to every known output file present in ``out_dir``.

    Parameters
    ----------
    out_dir
        An output folder as ``bvlos route`` writes it (``routes.geojson``, ``layers/*.tif``, ...).
    levels
        h, the number of flight levels (bands of the per-level rasters).
    cell_size
        ℓ, metres: level z is flown at z·ℓ.
    default_level
        Level (= band) shown by the per-level rasters; default the level nearest 60 m
        ([`default_level`][bvlos.export.styles.default_level]).
    mission_names
        Categories of the routes' style; default the ``mission`` values of ``routes.geojson``.

    Returns
    -------
    list of Path
        The ``.qml`` files written, in layers-panel order.
    """
    out_dir = Path(out_dir)
    level = _check_level(levels, cell_size, default_level)
    written = []
    for info in present_layers(out_dir):
        style = layer_style(out_dir, info, level=level, cell_size=cell_size, mission_names=mission_names)
        path = (out_dir / info.path).with_suffix(".qml")
        path.write_text(style.qml(), encoding="utf-8")
        written.append(path)
    # the folder is the staging folder of the atomic swap: the CLI names the final one
    log.info("%d QGIS styles written (level %d, %g m)", len(written), level, level * cell_size)
    return written


def _read_qml(path: Path) -> Style:
    root = ET.parse(path).getroot()
    attrs = {k: v for k, v in root.attrib.items() if k not in ("version", "styleCategories")}
    return Style(attrs, tuple(root))


def spatialrefsys(crs: CRS | str | int) -> ET.Element:
    """``<spatialrefsys>`` of ``crs``: QGIS reads the WKT (and shows the authority id and description)."""
    crs = CRS.from_user_input(crs)
    auth = crs.to_authority()
    authid = f"{auth[0]}:{auth[1]}" if auth else ""
    e = element("spatialrefsys", {"nativeFormat": "Wkt"})
    e.append(element("wkt", text=crs.to_wkt()))
    e.append(element("srid", text=auth[1] if auth and auth[0] == "EPSG" else "0"))
    e.append(element("authid", text=authid))
    e.append(element("description", text=crs.name))
    e.append(element("geographicflag", text="true" if crs.is_geographic else "false"))
    return e


def _extent(tag: str, box: Sequence[float], **attrs: str) -> ET.Element:
    e = element(tag, attrs)
    for name, value in zip(("xmin", "ymin", "xmax", "ymax"), box, strict=True):
        e.append(element(name, text=num(value)))
    return e


def _geometry_of(features: list[dict[str, Any]], default: str) -> str:
    """QGIS geometry name (Point, Line, Polygon) of a FeatureCollection's first geometry."""
    for feat in features:
        gtype = (feat.get("geometry") or {}).get("type", "")
        if gtype:
            return "Point" if "Point" in gtype else ("Line" if "LineString" in gtype else "Polygon")
    return default


_DEFAULT_GEOMETRY = {
    "routes": "Line", "segments": "Line", "points": "Point", "towers": "Point", "zones": "Polygon",
    "obstacle_footprints": "Polygon", "pareto": "Line", "volumes": "Polygon",
}  # fmt: skip


#: The kinds of source each layer is made from (the others, routes, coverage and the rest, from all of them): the
#: credits its ``<attribution>`` and metadata ``<rights>`` name.
LAYER_SOURCES: dict[str, tuple[str, ...]] = {
    "obstacles": ("buildings", "terrain"), "obstacle_footprints": ("buildings",), "towers": ("towers",),
    "zones": ("no_fly",), "nofly": ("no_fly",), "population": ("population", "buildings"), "terrain": ("terrain",),
}  # fmt: skip


def _credit_elements(lines: Sequence[str]) -> list[ET.Element]:
    """A layer's ``<attribution>`` (QGIS: Layer Properties > QGIS Server > Attribution) and ``<resourceMetadata>``
    with one ``<rights>`` per credit line (Layer Properties > Metadata > Access)."""
    metadata = element("resourceMetadata", {}, *(element(tag) for tag in ("identifier", "parentidentifier")))
    metadata.append(element("type", text="dataset"))
    metadata.extend(element("rights", text=line) for line in lines)
    return [element("attribution", {"href": ""}, text="; ".join(lines)), metadata]


def _maplayer(
    out_dir: Path, info: LayerInfo, name: str, style: Style, crs: CRS, credits: Sequence[SourceCredit] = ()
) -> ET.Element:
    attrs = dict(style.attrs)
    if info.is_raster:
        attrs = {"type": "raster", **attrs}
        provider = element("provider", text="gdal")
        layer_crs = crs
    else:
        geometry = _geometry_of(geojson_features(out_dir / info.path), _DEFAULT_GEOMETRY[info.key])
        attrs = {"type": "vector", "geometry": geometry, **attrs}
        provider = element("provider", {"encoding": "UTF-8"}, text="ogr")
        layer_crs = WGS84  # RFC 7946 GeoJSON
    e = element(
        "maplayer",
        attrs,
        element("id", text=_layer_id(info)),
        element("datasource", text=f"./{info.path}"),
        element("layername", text=name),
        element("srs", {}, spatialrefsys(layer_crs)),
    )
    lines = credit_lines(credits, LAYER_SOURCES.get(info.key))
    if lines:
        e.extend(_credit_elements(lines))
    e.append(provider)
    e.extend(style.children)
    return e


def _layer_id(info: LayerInfo) -> str:
    """A stable layer id; QGIS replaces ids of 10 characters or fewer by random ones. Layers of one key (the fronts
    ``pareto_*.geojson``) differ by their file's path."""
    seed = info.key if "*" not in LAYER_BY_KEY[info.key].path else f"{info.key}:{info.path}"
    return f"bvlos_{info.key}_{hashlib.sha1(seed.encode()).hexdigest()[:12]}"


def layer_name(info: LayerInfo, *, band: int | None, cell_size: float) -> str:
    """Layer name shown in the layers panel: ``coverage — link reliability at 60 m (level 6)`` (band = level)."""
    name = f"{Path(info.path).stem if info.key == 'pareto' else info.key} — {info.title}"
    if info.per_level and band is not None:
        name += f" at {band * cell_size:g} m (level {band})"
    return name


def style_band(style: Style) -> int | None:
    """The band a raster style shows, None for a vector style."""
    for child in style.children:
        renderer = child.find("rasterrenderer") if child.tag == "pipe" else None
        if renderer is not None and renderer.get("band"):
            return int(renderer.get("band", "1"))
    return None


def write_project(
    out_dir: Path | str,
    *,
    crs: CRS | str | int,
    extent: Sequence[float],
    levels: int,
    cell_size: float,
    default_level: int | None = None,
    title: str | None = None,
    margin: float = 0.05,
    filename: str = PROJECT_NAME,
    credits: Sequence[SourceCredit] = (),
) -> Path:
    """Write a QGIS project opening every known output present in ``out_dir``, styled and grouped.

    Each layer embeds the style of its ``.qml`` when [`write_styles`][bvlos.export.qgis.write_styles] wrote one, else
    the same style built afresh. Only files that exist are listed; paths are relative to the project file.

    Parameters
    ----------
    out_dir
        The output folder; the project is written there.
    crs
        The grid's projected CRS (anything `pyproj.CRS.from_user_input` takes): the project's CRS and the
        rasters'.
    extent
        ``(xmin, ymin, xmax, ymax)`` in ``crs``, the box; the project opens on it widened by ``margin`` (a fraction
        of the larger side) on each side.
    levels, cell_size, default_level
        As for [`write_styles`][bvlos.export.qgis.write_styles]: the level shown and named in the per-level layers'
        names.
    title
        Project title (default the folder's name).
    filename
        ``project.qgs`` by default.
    credits
        The sources' credits ([`source_credits`][bvlos.export.attribution.source_credits]): every line in the
        project's metadata (Project Properties > Metadata: the abstract, one line each), and each layer's own in its
        attribution and metadata rights.

    Returns
    -------
    Path
        The project file.
    """
    out_dir = Path(out_dir)
    crs = CRS.from_user_input(crs)
    if not crs.is_projected:
        raise ValueError(f"crs {crs.to_string()} must be the grid's projected CRS")
    if len(extent) != 4 or not (extent[2] > extent[0] and extent[3] > extent[1]):
        raise ValueError(f"extent {list(extent)} must be (xmin, ymin, xmax, ymax) with xmax > xmin and ymax > ymin")
    level = _check_level(levels, cell_size, default_level)
    pad = margin * max(extent[2] - extent[0], extent[3] - extent[1])
    view = (extent[0] - pad, extent[1] - pad, extent[2] + pad, extent[3] + pad)
    title = title if title is not None else out_dir.resolve().name

    root = element("qgis", {"version": QGIS_VERSION, "projectname": title})
    root.append(element("homePath", {"path": ""}))
    root.append(element("title", text=title))
    root.append(element("projectCrs", {}, spatialrefsys(crs)))
    lines = credit_lines(credits)
    if lines:
        abstract = "Data used by this run, credited as their licences ask:\n" + "\n".join(lines)
        root.append(
            element(
                "projectMetadata", {},
                *(element(tag) for tag in ("identifier", "parentidentifier", "language", "type")),
                element("title", text=title), element("abstract", text=abstract), element("links"),
                element("author", text="bvlos"),
            )
        )  # fmt: skip
    tree = element("layer-tree-group", {}, element("customproperties"))
    groups: dict[tuple[str, ...], ET.Element] = {(): tree}
    layers = element("projectlayers")
    infos = present_layers(out_dir)
    for info in infos:
        qml = (out_dir / info.path).with_suffix(".qml")
        style = _read_qml(qml) if qml.is_file() else layer_style(out_dir, info, level=level, cell_size=cell_size)
        name = layer_name(info, band=style_band(style), cell_size=cell_size)
        layers.append(_maplayer(out_dir, info, name, style, crs, credits))
        parent = _group(groups, info.group)
        parent.append(
            element(
                "layer-tree-layer",
                {
                    "id": _layer_id(info),
                    "name": name,
                    "source": f"./{info.path}",
                    "providerKey": "gdal" if info.is_raster else "ogr",
                    "checked": "Qt::Checked" if info.visible else "Qt::Unchecked",
                    "expanded": "1" if info.visible else "0",
                },
                element("customproperties"),
            )
        )
    root.append(tree)
    canvas = element("mapcanvas", {"name": "theMapCanvas", "annotationsVisible": "1"})
    canvas.extend(
        [
            element("units", text="meters"),
            _extent("extent", view),
            element("rotation", text="0"),
            element("destinationsrs", {}, spatialrefsys(crs)),
            element("rendermaptile", text="0"),
        ]
    )
    root.append(canvas)
    root.append(layers)
    root.append(element("layerorder", {}, *(element("layer", {"id": _layer_id(i)}) for i in infos)))
    props = element("properties")
    props.append(element("Paths", {}, element("Absolute", {"type": "bool"}, text="false")))
    props.append(element("SpatialRefSys", {}, element("ProjectionsEnabled", {"type": "int"}, text="1")))
    root.append(props)
    default_view = element(
        "DefaultViewExtent", {k: num(v) for k, v in zip(("xmin", "ymin", "xmax", "ymax"), view, strict=True)}
    )
    default_view.append(spatialrefsys(crs))
    root.append(
        element("ProjectViewSettings", {"UseProjectScales": "0", "rotation": "0"}, element("Scales"), default_view)
    )
    path = out_dir / filename
    path.write_text(to_text(root), encoding="utf-8")
    log.info("QGIS project %s: %d layers", path.name, len(infos))
    return path


def _group(groups: dict[tuple[str, ...], ET.Element], names: tuple[str, ...]) -> ET.Element:
    """The layer-tree group ``names`` (created, with its parents, in order of first use)."""
    for depth in range(1, len(names) + 1):
        key = names[:depth]
        if key not in groups:
            g = element(
                "layer-tree-group",
                {"name": key[-1], "checked": "Qt::Checked", "expanded": "1"},
                element("customproperties"),
            )
            groups[key[:-1]].append(g)
            groups[key] = g
    return groups[names]


def write_qgis(
    out_dir: Path | str,
    grid: Grid,
    *,
    default_level: int | None = None,
    mission_names: Sequence[str] | None = None,
    title: str | None = None,
    credits: Sequence[SourceCredit] = (),
) -> list[Path]:
    """[`write_styles`][bvlos.export.qgis.write_styles] then [`write_project`][bvlos.export.qgis.write_project] for
    ``grid``'s CRS, box and levels (and the sources' ``credits``); the files written."""
    h, cell = grid.levels, grid.cell_size
    written = write_styles(out_dir, levels=h, cell_size=cell, default_level=default_level, mission_names=mission_names)
    written.append(
        write_project(
            out_dir,
            crs=grid.crs,
            extent=grid.raster_bounds,
            levels=h,
            cell_size=cell,
            default_level=default_level,
            title=title,
            credits=credits,
        )
    )
    return written
