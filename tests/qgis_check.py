"""Open a bvlos output folder's ``project.qgs`` with real PyQGIS and check every layer; print JSON.

Run with Debian's system python (PyQGIS does not import in the project's venv)::

    QT_QPA_PLATFORM=offscreen /usr/bin/python3 tests/qgis_check.py OUT_DIR [--crs EPSG:3067] [--band 6]
        [--render DIR]

For each output file present in OUT_DIR the project must hold exactly one layer on it, and that layer must be
valid, in the expected CRS (GeoJSON EPSG:4326, rasters the project's CRS), of the expected geometry type and
feature count (counted here from the GeoJSON), under the expected top-level group, with the intended renderer
(categorised with one category per distinct value, graduated covering every value, single-band pseudocolour on the
intended band with a ramp of more than one item, paletted 0/1 masks). Each ``.qml`` next to a file must load with
``loadNamedStyle`` onto a fresh layer and give the same renderer. ``--render DIR`` also renders the project's
initial view and each layer alone to PNGs and fails on an image that is mostly black or a layer that draws
nothing; and it samples the render of the legs (``segments.geojson`` alone) at the middle of each leg that has a
``link_min``: the pixel must have the colour of the range its value falls in (``leg_colours`` in the report), so
legs in different ranges are drawn in different colours. ``checked`` lists the files of the layers shown when
the project opens. Exits 1 on any failure, 2 when the project does not open.

Standalone on purpose: it imports neither bvlos nor anything outside the standard library and PyQGIS, and its
expectations are written out here, independent of the code that wrote the project.
"""

from __future__ import annotations

import argparse
import json
import math
import os
import sys
from pathlib import Path

os.environ.setdefault("QT_QPA_PLATFORM", "offscreen")

from qgis.core import (  # noqa: E402
    Qgis,
    QgsApplication,
    QgsCategorizedSymbolRenderer,
    QgsCoordinateReferenceSystem,
    QgsCoordinateTransform,
    QgsGeometry,
    QgsGraduatedSymbolRenderer,
    QgsLayerTreeGroup,
    QgsMapRendererParallelJob,
    QgsMapSettings,
    QgsPalettedRasterRenderer,
    QgsPointXY,
    QgsProject,
    QgsRasterLayer,
    QgsRectangle,
    QgsSingleBandPseudoColorRenderer,
    QgsVectorLayer,
    QgsWkbTypes,
)
from qgis.PyQt.QtCore import QSize  # noqa: E402
from qgis.PyQt.QtGui import QColor  # noqa: E402

# file -> (kind, expectation, top-level group)
EXPECTED = {
    "points.geojson": ("vector", {"geometry": "Point", "renderer": "categorized", "attr": "kind"}, "Routes"),
    "routes.geojson": ("vector", {"geometry": "Line", "renderer": "categorized", "attr": "mission"}, "Routes"),
    "segments.geojson": ("vector", {"geometry": "Line", "renderer": "graduated", "attr": "link_min"}, "Routes"),
    "pareto_*.geojson": ("vector", {"geometry": "Line", "renderer": "categorized", "attr": "rank"}, "Routes"),
    "towers.geojson": ("vector", {"geometry": "Point", "renderer": "categorized", "attr": "radio"}, "Routes"),
    "volumes.geojson": ("vector", {"geometry": "Polygon", "renderer": "categorized", "attr": "kind"}, "Routes"),
    "zones.geojson": ("vector", {"geometry": "Polygon", "renderer": "hatched", "attr": "applies"}, "Zones & obstacles"),
    "obstacles.geojson": (
        "vector",
        {"geometry": "Polygon", "renderer": "categorized", "attr": "height_source"},
        "Zones & obstacles",
    ),
    "layers/nofly.tif": ("raster", {"renderer": "paletted", "per_level": False}, "Zones & obstacles"),
    "layers/obstacles.tif": ("raster", {"renderer": "pseudocolor", "per_level": False}, "Zones & obstacles"),
    "layers/coverage.tif": ("raster", {"renderer": "pseudocolor", "per_level": True}, "Layers"),
    "layers/coverage_towers.tif": ("raster", {"renderer": "pseudocolor", "per_level": True}, "Layers"),
    "layers/sinr.tif": ("raster", {"renderer": "pseudocolor", "per_level": True}, "Layers"),
    "layers/rsrp.tif": ("raster", {"renderer": "pseudocolor", "per_level": True}, "Layers"),
    "layers/risk.tif": ("raster", {"renderer": "pseudocolor", "per_level": True}, "Layers"),
    "layers/risk_rate.tif": ("raster", {"renderer": "pseudocolor", "per_level": True}, "Layers"),
    "layers/population.tif": ("raster", {"renderer": "pseudocolor", "per_level": False}, "Layers"),
    "layers/free.tif": ("raster", {"renderer": "paletted", "per_level": True}, "Layers"),
    "layers/nofly_levels.tif": ("raster", {"renderer": "paletted", "per_level": True}, "Layers"),
    "layers/terrain.tif": ("raster", {"renderer": "pseudocolor", "per_level": False}, "Layers"),
}
# a tiled run: each raster is layers/<stem>.vrt over layers/<stem>/<tile>.tif (the tiles are no layers of their own)
EXPECTED.update({k[: -len(".tif")] + ".vrt": v for k, v in list(EXPECTED.items()) if k.endswith(".tif")})
GEOMETRY = {
    "Point": QgsWkbTypes.PointGeometry,
    "Line": QgsWkbTypes.LineGeometry,
    "Polygon": QgsWkbTypes.PolygonGeometry,
}


def geojson_features(path: Path) -> list[dict]:
    with path.open(encoding="utf-8") as f:
        return json.load(f)["features"]


def distinct(features: list[dict], field: str) -> set[str]:
    return {str(f["properties"][field]) for f in features if (f.get("properties") or {}).get(field) is not None}


def renderer_is(r, cls: type, fails: list[str]) -> bool:
    """Whether the renderer ``r`` is a ``cls``; a failure when not."""
    if isinstance(r, cls):
        return True
    fails.append(f"renderer {type(r).__name__}, expected {cls.__name__}")
    return False


def check_categories(r: QgsCategorizedSymbolRenderer, exp: dict, features: list[dict], fails: list[str]) -> dict:
    """One category per distinct value of the attribute (the points' kinds: at least those present), each with a
    symbol; what the report shows of it."""
    values = [str(c.value()) for c in r.categories()]
    if r.classAttribute() != exp["attr"]:
        fails.append(f"categorised on {r.classAttribute()!r}, expected {exp['attr']!r}")
    data = distinct(features, exp["attr"])
    if len(values) != len(set(values)):
        fails.append(f"duplicate categories {values}")
    if exp["attr"] == "kind":  # the points style lists start/goal/handover even when some are absent
        if not data <= set(values):
            fails.append(f"kinds {sorted(data - set(values))} have no category")
    elif set(values) != data:
        fails.append(f"categories {sorted(values)} != distinct {exp['attr']} values {sorted(data)}")
    for c in r.categories():
        if c.symbol() is None or c.symbol().symbolLayerCount() < 1:
            fails.append(f"category {c.value()!r} has no symbol")
    return {"attr": r.classAttribute(), "categories": values}


def check_ranges(r: QgsGraduatedSymbolRenderer, exp: dict, features: list[dict], fails: list[str]) -> dict:
    """At least two ranges on the attribute (one when the features have a single value), covering every value of
    the features; what the report shows of it."""
    ranges = [(rg.lowerValue(), rg.upperValue()) for rg in r.ranges()]
    if r.classAttribute() != exp["attr"]:
        fails.append(f"graduated on {r.classAttribute()!r}, expected {exp['attr']!r}")
    values = {float(f["properties"][exp["attr"]]) for f in features if f["properties"].get(exp["attr"]) is not None}
    if len(ranges) < min(2, max(len(values), 1)):
        fails.append(f"{len(ranges)} range(s) for {len(values)} distinct values, expected at least 2")
    for f in features:
        v = f["properties"].get(exp["attr"])
        if v is not None and not any(lo <= float(v) <= hi for lo, hi in ranges):
            fails.append(f"{exp['attr']} = {v} is in no range")
    return {"attr": r.classAttribute(), "ranges": ranges}


def check_hatching(r: QgsCategorizedSymbolRenderer, exp: dict, features: list[dict], fails: list[str]) -> dict:
    """One category per value of the attribute (at least those present), each symbol with a line pattern fill; what
    the report shows of it."""
    values = [str(c.value()) for c in r.categories()]
    if r.classAttribute() != exp["attr"]:
        fails.append(f"categorised on {r.classAttribute()!r}, expected {exp['attr']!r}")
    data = distinct(features, exp["attr"])
    if not data <= set(values):
        fails.append(f"values {sorted(data - set(values))} have no category (those features are not drawn)")
    classes = []
    for c in r.categories():
        classes = [c.symbol().symbolLayer(i).layerType() for i in range(c.symbol().symbolLayerCount())]
        if "LinePatternFill" not in classes:
            fails.append(f"category {c.value()!r}: symbol layers {classes} have no LinePatternFill (hatching)")
    return {"attr": r.classAttribute(), "categories": values, "symbol_layers": classes}


def check_vector_renderer(layer: QgsVectorLayer, exp: dict, features: list[dict], fails: list[str]) -> dict:
    r = layer.renderer()
    info: dict = {"renderer": type(r).__name__}
    kind = exp["renderer"]
    if kind == "categorized" and renderer_is(r, QgsCategorizedSymbolRenderer, fails):
        info.update(check_categories(r, exp, features, fails))
    elif kind == "graduated" and renderer_is(r, QgsGraduatedSymbolRenderer, fails):
        info.update(check_ranges(r, exp, features, fails))
    elif kind == "hatched" and renderer_is(r, QgsCategorizedSymbolRenderer, fails):
        info.update(check_hatching(r, exp, features, fails))
    return info


def check_raster_renderer(layer: QgsRasterLayer, exp: dict, band: int | None, fails: list[str]) -> dict:
    r = layer.renderer()
    info: dict = {"renderer": type(r).__name__, "bands": layer.bandCount()}
    if exp["renderer"] == "pseudocolor":
        if not isinstance(r, QgsSingleBandPseudoColorRenderer):
            fails.append(f"renderer {type(r).__name__}, expected QgsSingleBandPseudoColorRenderer")
            return info
        shader = r.shader().rasterShaderFunction()
        items = shader.colorRampItemList()
        info.update(
            band=r.band(),
            min=r.classificationMin(),
            max=r.classificationMax(),
            ramp_items=len(items),
            labels=[it.label for it in items],
        )
        if len(items) < 2:
            fails.append(f"colour ramp has {len(items)} item(s)")
        if not (math.isfinite(r.classificationMin()) and r.classificationMax() > r.classificationMin()):
            fails.append(f"min/max {r.classificationMin()}/{r.classificationMax()} not increasing")
        if any(not it.label for it in items):
            fails.append("a ramp item has no label")
        got = r.band()
    elif exp["renderer"] == "paletted":
        if not isinstance(r, QgsPalettedRasterRenderer):
            fails.append(f"renderer {type(r).__name__}, expected QgsPalettedRasterRenderer")
            return info
        classes = {int(c.value): (c.color.alpha(), c.label) for c in r.classes()}
        info.update(band=r.band(), classes={str(k): v for k, v in classes.items()})
        if set(classes) != {0, 1}:
            fails.append(f"palette values {sorted(classes)}, expected 0 and 1")
        elif classes[0][0] != 0 or classes[1][0] == 0:
            fails.append("value 0 must be transparent and value 1 coloured")
        got = r.band()
    else:
        raise AssertionError(exp)
    if exp["per_level"]:
        if band is not None and got != band:
            fails.append(f"band {got}, expected {band}")
        if not 1 <= got <= layer.bandCount():
            fails.append(f"band {got} outside 1..{layer.bandCount()}")
    elif got != 1:
        fails.append(f"band {got}, expected 1")
    return info


def top_group(project: QgsProject, layer_id: str) -> str:
    node = project.layerTreeRoot().findLayer(layer_id)
    names = []
    parent = node.parent() if node else None
    while isinstance(parent, QgsLayerTreeGroup) and parent.parent() is not None:
        names.append(parent.name())
        parent = parent.parent()
    return names[-1] if names else ""


def source_path(layer) -> Path:
    return Path(layer.source().split("|")[0])


def image_stats(image) -> dict:
    """Fractions of black (all channels < 16) and of non-background (not white, not transparent) pixels."""
    w, h = image.width(), image.height()
    black = drawn = total = 0
    for y in range(0, h, 2):
        for x in range(0, w, 2):
            c = QColor(image.pixel(x, y))
            total += 1
            if c.red() < 16 and c.green() < 16 and c.blue() < 16:
                black += 1
            if (c.red(), c.green(), c.blue()) != (255, 255, 255):
                drawn += 1
    return {"black": round(black / total, 4), "drawn": round(drawn / total, 4)}


def map_settings(project: QgsProject, layers: list, extent: QgsRectangle, size: int) -> QgsMapSettings:
    settings = QgsMapSettings()
    settings.setLayers(layers)
    settings.setDestinationCrs(project.crs())
    settings.setTransformContext(project.transformContext())
    settings.setBackgroundColor(QColor(255, 255, 255))
    settings.setOutputSize(QSize(size, size))
    settings.setExtent(extent)
    return settings


def render_image(settings: QgsMapSettings):
    job = QgsMapRendererParallelJob(settings)
    job.start()
    job.waitForFinished()
    return job.renderedImage()


def render(project: QgsProject, layers: list, extent: QgsRectangle, path: Path, size: int = 600) -> dict:
    image = render_image(map_settings(project, layers, extent, size))
    image.save(str(path), "PNG")
    return {"png": str(path), **image_stats(image)}


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("out_dir", type=Path)
    ap.add_argument("--project", default="project.qgs", help="project file in OUT_DIR (default project.qgs)")
    ap.add_argument("--crs", help="expected project and raster CRS, e.g. EPSG:3067")
    ap.add_argument("--band", type=int, help="expected band of the per-level rasters")
    ap.add_argument("--render", type=Path, help="render the initial view and each layer to PNGs in this folder")
    args = ap.parse_args(argv)
    app = QgsApplication([], False)
    app.initQgis()
    try:
        report, status = run_checks(args)  # every layer object dies on return, before exitQgis (else a segfault)
        print(json.dumps(report, indent=1, default=str))
    finally:
        QgsProject.instance().clear()
        app.exitQgis()
    return status


def check_project(project: QgsProject, crs: str | None, report: dict, fails: list[str]) -> QgsRectangle:
    """The project's CRS (``crs`` when given) and its initial view, recorded in ``report``; the view."""
    report["crs"] = project.crs().authid()
    report["metadata"] = {"title": project.metadata().title(), "abstract": project.metadata().abstract(),
                          "author": project.metadata().author()}  # fmt: skip
    if crs and project.crs() != QgsCoordinateReferenceSystem(crs):
        fails.append(f"project CRS {project.crs().authid()}, expected {crs}")
    view = project.viewSettings().defaultViewExtent()
    report["view_extent"] = [view.xMinimum(), view.yMinimum(), view.xMaximum(), view.yMaximum()]
    if view.isEmpty():
        fails.append("the project has no initial extent")
    return view


def check_vector_layer(layer: QgsVectorLayer, exp: dict, features: list[dict], entry: dict, lf: list[str]) -> None:
    """A GeoJSON's layer: CRS, geometry type, feature count and renderer."""
    entry.update(features=layer.featureCount(), geometry=QgsWkbTypes.geometryDisplayString(layer.geometryType()))
    if layer.crs() != QgsCoordinateReferenceSystem("EPSG:4326"):
        lf.append(f"CRS {layer.crs().authid()}, expected EPSG:4326")
    if layer.geometryType() != GEOMETRY[exp["geometry"]]:
        lf.append(f"geometry {entry['geometry']}, expected {exp['geometry']}")
    if layer.featureCount() != len(features):
        lf.append(f"{layer.featureCount()} features, the file has {len(features)}")
    entry["style"] = check_vector_renderer(layer, exp, features, lf)


def check_raster_layer(
    layer: QgsRasterLayer, exp: dict, project: QgsProject, view: QgsRectangle, band: int | None, entry: dict,
    lf: list[str],
) -> None:  # fmt: skip
    """A raster's layer: the project's CRS, inside the initial view, and its renderer."""
    if layer.crs() != project.crs():
        lf.append(f"CRS {layer.crs().authid()}, expected the project's {project.crs().authid()}")
    if not view.contains(layer.extent()):
        lf.append("the initial view does not contain the layer's extent")
    entry["style"] = check_raster_renderer(layer, exp, band, lf)


def check_qml(
    path: Path, kind: str, exp: dict, features: list[dict], band: int | None, entry: dict, lf: list[str]
) -> None:
    """The ``.qml`` next to an output file: it loads onto a fresh layer and gives the intended renderer."""
    qml = path.with_suffix(".qml")
    if not qml.is_file():
        lf.append(f"no style {qml.name} next to the file")
        return
    fresh = (
        QgsVectorLayer(str(path), "fresh", "ogr") if kind == "vector" else QgsRasterLayer(str(path), "fresh", "gdal")
    )
    msg, ok = fresh.loadNamedStyle(str(qml))
    entry["qml"] = {"loaded": bool(ok), "message": msg}
    if not ok:
        lf.append(f"loadNamedStyle({qml.name}) failed: {msg}")
        return
    qf: list[str] = []
    if kind == "vector":
        check_vector_renderer(fresh, exp, features, qf)
    else:
        check_raster_renderer(fresh, exp, band, qf)
    lf.extend(f"{qml.name}: {f}" for f in qf)


def check_layer(
    project: QgsProject, layer, path: Path, expected: tuple[str, dict, str], view: QgsRectangle, band: int | None,
    entry: dict,
) -> list[str]:  # fmt: skip
    """The project's one layer on an output file, and the file's ``.qml``: its failures (``entry`` filled)."""
    kind, exp, group = expected
    lf: list[str] = []
    entry.update(
        name=layer.name(),
        valid=layer.isValid(),
        crs=layer.crs().authid(),
        group=top_group(project, layer.id()),
        attribution=layer.attribution(),
        rights=list(layer.metadata().rights()),
    )
    if not layer.isValid():
        lf.append("layer is not valid")
    if entry["group"] != group:
        lf.append(f"in group {entry['group']!r}, expected {group!r}")
    features: list[dict] = []
    if kind == "vector":
        features = geojson_features(path)
        check_vector_layer(layer, exp, features, entry, lf)
    else:
        check_raster_layer(layer, exp, project, view, band, entry, lf)
    check_qml(path, kind, exp, features, band, entry, lf)
    return lf


def check_layers(
    project: QgsProject, layers: list, out_dir: Path, view: QgsRectangle, band: int | None, report: dict,
    fails: list[str],
) -> None:  # fmt: skip
    """One valid, well-styled layer per output file present, no other layer, and one band for the per-level
    rasters."""
    known = set()
    for pattern, expected in EXPECTED.items():
        for path in sorted(out_dir.glob(pattern)):
            rel = path.relative_to(out_dir).as_posix()
            known.add(rel)
            check_file(project, layers, path, rel, expected, view, band, report, fails)
    if len(layers) != len(known):
        fails.append(f"the project has {len(layers)} layers for {len(known)} output files")
    if report["layers"] and band is None:
        bands = {e.get("style", {}).get("band") for r, e in report["layers"].items() if e.get("per_level")}
        if len(bands) > 1:
            fails.append(f"the per-level rasters show different bands {sorted(bands)}")


def check_file(
    project: QgsProject, layers: list, path: Path, rel: str, expected: tuple[str, dict, str], view: QgsRectangle,
    band: int | None, report: dict, fails: list[str],
) -> None:  # fmt: skip
    """The project's one layer on the output file ``rel``."""
    matches = [lyr for lyr in layers if source_path(lyr).exists() and source_path(lyr).samefile(path)]
    entry: dict = {"per_level": bool(expected[1].get("per_level"))}
    report["layers"][rel] = entry
    if len(matches) != 1:
        fails.append(f"{rel}: {len(matches)} project layers on this file, expected 1")
        return
    lf = check_layer(project, matches[0], path, expected, view, band, entry)
    entry["failures"] = lf
    fails.extend(f"{rel}: {f}" for f in lf)


def _rgb(colour: QColor) -> list[int]:
    return [colour.red(), colour.green(), colour.blue()]


def leg_colours(project: QgsProject, layer: QgsVectorLayer, path: Path, fails: list[str]) -> list[dict]:
    """The legs' layer alone, rendered over its extent at 900 px: per leg with a ``link_min``, the colour at the
    middle of the leg and the colour of its range; a failure where they differ by more than 8 per channel (or the
    renderer has no range for it). A leg with another within 8 px of its middle (routes that cross or share a
    stretch) is only marked ``overlapped``."""
    to_project = QgsCoordinateTransform(layer.crs(), project.crs(), project)
    extent = to_project.transformBoundingBox(layer.extent())
    extent = extent.buffered(max(extent.width(), extent.height(), 1) * 0.05)
    settings = map_settings(project, [layer], extent, 900)
    image = render_image(settings)
    image.save(str(path), "PNG")
    to_pixel, renderer, out = settings.mapToPixel(), layer.renderer(), []
    legs = []
    for feat in layer.getFeatures():
        geom = QgsGeometry(feat.geometry())
        if geom.isEmpty():  # a vertical leg (take-off, landing): no line in plan view
            continue
        geom.transform(to_project)
        legs.append((feat.id(), feat["link_min"], geom))
    near = 8 * to_pixel.mapUnitsPerPixel()  # another leg within 8 px of the middle may be drawn over it
    for fid, value, geom in legs:
        if value is None or (isinstance(value, float) and math.isnan(value)) or str(value) == "NULL":
            continue
        mid = geom.interpolate(geom.length() / 2).asPoint()
        middle = QgsGeometry.fromPointXY(mid)
        if any(other != fid and g.distance(middle) < near for other, _, g in legs):
            out.append({"link_min": float(value), "overlapped": True})
            continue
        px = to_pixel.transform(QgsPointXY(mid))
        x, y = int(round(px.x())), int(round(px.y()))
        got = _rgb(QColor(image.pixel(x, y))) if 0 <= x < image.width() and 0 <= y < image.height() else None
        rng = renderer.rangeForValue(float(value)) if isinstance(renderer, QgsGraduatedSymbolRenderer) else None
        want = _rgb(rng.symbol().color()) if rng is not None else None
        out.append({"link_min": float(value), "pixel": [x, y], "colour": got, "range_colour": want,
                    "range": [rng.lowerValue(), rng.upperValue()] if rng is not None else None})  # fmt: skip
        if want is None:
            fails.append(f"leg with link_min {value} is in no range of the legs' style")
        elif got is None or max(abs(a - b) for a, b in zip(got, want, strict=True)) > 8:
            fails.append(f"leg with link_min {value} drawn {got} at {x},{y}, its range's colour is {want}")
    return out


def check_renders(project: QgsProject, layers: list, view: QgsRectangle, folder: Path, fails: list[str]) -> dict:
    """The initial view and each layer alone rendered to PNGs in ``folder``: none mostly black, each drawing
    something; their statistics."""
    folder.mkdir(parents=True, exist_ok=True)
    shown = project.layerTreeRoot().checkedLayers()
    renders = {"project": render(project, shown, view, folder / "project.png")}
    renders["project"]["layers"] = [lyr.name() for lyr in shown]
    for lyr in layers:
        extent = lyr.extent()
        if extent.isNull() or not all(math.isfinite(v) for v in extent.toRectF().getCoords()):
            extent = view  # a layer without features (no zones): no extent of its own
        elif lyr.crs() != project.crs():
            extent = QgsCoordinateTransform(lyr.crs(), project.crs(), project).transformBoundingBox(extent)
        extent = (
            view if isinstance(lyr, QgsRasterLayer) else extent.buffered(max(extent.width(), extent.height(), 1) * 0.1)
        )
        stem = source_path(lyr).stem
        renders[stem] = render(project, [lyr], extent, folder / f"{stem}.png", size=300)
    for lyr in layers:
        if source_path(lyr).name == "segments.geojson":
            renders["leg_colours"] = leg_colours(project, lyr, folder / "leg_colours.png", fails)
    for name, stats in renders.items():
        if name == "leg_colours":
            continue
        if stats["black"] > 0.5:
            fails.append(f"render {name}: {stats['black']:.0%} of the image is black")
        if stats["drawn"] == 0:
            fails.append(f"render {name}: nothing drawn")
    return renders


def run_checks(args: argparse.Namespace) -> tuple[dict, int]:
    """The checks; (report, exit status)."""
    out_dir = args.out_dir.resolve()
    report: dict = {"project": str(out_dir / args.project), "qgis": Qgis.QGIS_VERSION, "layers": {}}
    fails: list[str] = []
    project = QgsProject.instance()
    if not project.read(str(out_dir / args.project)):
        return {**report, "ok": False, "failures": [f"project does not open: {project.error()}"]}, 2
    view = check_project(project, args.crs, report, fails)
    layers = list(project.mapLayers().values())
    report["layer_count"] = len(layers)
    report["checked"] = [source_path(lyr).relative_to(out_dir).as_posix() if source_path(lyr).is_relative_to(out_dir)
                         else str(source_path(lyr)) for lyr in project.layerTreeRoot().checkedLayers()]  # fmt: skip
    check_layers(project, layers, out_dir, view, args.band, report, fails)
    if args.render:
        report["renders"] = check_renders(project, layers, view, args.render, fails)
    report["failures"] = fails
    report["ok"] = not fails
    return report, 0 if not fails else 1


if __name__ == "__main__":
    sys.exit(main())
