"""QGIS 3 styles (``.qml``) for every output layer and a project (``project.qgs``) that opens them styled and grouped.

The output folder holds GeoJSON in WGS 84 (``routes``, ``towers``, ``segments``, ``points``, ``zones``) and GeoTIFFs
in the grid's projected CRS under ``layers/``. Multi-band rasters have one band per flight level: band ``z`` is level
``z``, flown at ``z·ℓ`` metres. Each style shows ONE band, by default the level nearest 60 m (:func:`default_level`).

A style named ``<file stem>.qml`` next to its data file is the one QGIS loads by itself when the file is added to a
map; the project embeds the same XML in each ``<maplayer>``, so it opens styled even without the ``.qml`` files.
Paths in the project are relative (``./layers/coverage.tif``), so the folder can be moved or zipped.

The XML is written with :mod:`xml.etree.ElementTree` in the form QGIS 3.22 writes (``<qgis version="3.22...">``,
``<pipe>``/``<rasterrenderer>`` for rasters, ``<renderer-v2>`` for vectors); nothing here imports QGIS.
``tests/qgis_check.py`` opens the result with PyQGIS.

Colour ramps take their range from the data of the band shown (read here with rasterio); legend labels carry the
units: metres, residents per cell, risk per crossing of one cube (scientific notation), link reliability 0-1,
tower counts.
"""

from __future__ import annotations

import hashlib
import json
import logging
import math
import xml.etree.ElementTree as ET
from collections.abc import Callable, Iterable, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import rasterio
from pyproj import CRS

from bvlos.grid import Grid

log = logging.getLogger(__name__)

QGIS_VERSION = "3.22.16-Białowieża"
DOCTYPE = "<!DOCTYPE qgis PUBLIC 'http://mrcc.com/qgis.dtd' 'SYSTEM'>"
DEFAULT_ALTITUDE_M = 60.0
PROJECT_NAME = "project.qgs"
WGS84 = CRS.from_epsg(4326)


@dataclass(frozen=True)
class LayerInfo:
    """One output layer bvlos may write, and where the project lists it.

    Attributes
    ----------
    key
        Short name, also the data file's stem (``coverage``) and the style's (``coverage.qml``), except for
        ``obstacle_footprints`` (``obstacles.geojson``: the raster ``layers/obstacles.tif`` has the key ``obstacles``).
    path
        Data file relative to the output folder, POSIX separators.
    title
        What the layer shows, for the layer name in the project.
    group
        Layer-tree groups from the root, e.g. ``("Layers", "Coverage")``.
    visible
        Checked when the project opens.
    per_level
        One band per flight level (the style shows the default level's band).
    """

    key: str
    path: str
    title: str
    group: tuple[str, ...]
    visible: bool
    per_level: bool = False

    @property
    def is_raster(self) -> bool:
        return self.path.endswith(".tif")


# Top to bottom as in the layers panel (the top one draws last, on top of the others).
LAYERS: tuple[LayerInfo, ...] = (
    LayerInfo("points", "points.geojson", "start, goal and handover points", ("Routes",), True),
    LayerInfo("segments", "segments.geojson", "legs by link reliability", ("Routes",), True),
    LayerInfo("routes", "routes.geojson", "routes by mission", ("Routes",), True),
    LayerInfo("towers", "towers.geojson", "towers by radio", ("Routes",), True),
    LayerInfo("zones", "zones.geojson", "no-fly zones", ("Zones & obstacles",), True),
    LayerInfo("nofly", "layers/nofly.tif", "no-fly cells (any level)", ("Zones & obstacles",), True),
    LayerInfo(
        "obstacle_footprints", "obstacles.geojson", "obstacle footprints by height (m)", ("Zones & obstacles",), False
    ),
    LayerInfo("obstacles", "layers/obstacles.tif", "obstacle height (m)", ("Zones & obstacles",), True),
    LayerInfo("coverage", "layers/coverage.tif", "link reliability", ("Layers", "Coverage"), True, True),
    LayerInfo("coverage_towers", "layers/coverage_towers.tif", "usable towers", ("Layers", "Coverage"), False, True),
    LayerInfo("risk", "layers/risk.tif", "ground risk per crossing", ("Layers", "Ground risk"), False, True),
    LayerInfo("population", "layers/population.tif", "residents per cell", ("Layers", "Ground risk"), False),
    LayerInfo("free", "layers/free.tif", "free cubes", ("Layers", "Free & no-fly"), False, True),
    LayerInfo("nofly_levels", "layers/nofly_levels.tif", "no-fly cubes", ("Layers", "Free & no-fly"), False, True),
)
LAYER_BY_KEY = {info.key: info for info in LAYERS}

# RGB anchors of the colour ramps, low to high
RAMPS: dict[str, tuple[str, ...]] = {
    "obstacles": ("#e6d3b3", "#c8a46e", "#9c6b3c", "#6b4226", "#3b2314"),  # buildings in browns
    "coverage": ("#d7191c", "#fdae61", "#ffffbf", "#a6d96a", "#1a9641"),
    "segments": ("#d7191c", "#f46d43", "#fdae61", "#66bd63", "#1a9850"),  # no pale middle: lines on light maps
    "coverage_towers": ("#deebf7", "#9ecae1", "#4292c6", "#08519c", "#08306b"),
    "risk": ("#ffffcc", "#fed976", "#fd8d3c", "#e31a1c", "#800026"),
    "population": ("#efedf5", "#bcbddc", "#9e9ac8", "#756bb1", "#54278f"),
}
LAYER_OPACITY = {"obstacles": 0.9, "coverage": 0.75, "coverage_towers": 0.8, "risk": 0.8, "population": 0.8}
MASKS = {  # key: (colour of value 1, alpha 0..255, label of 0, label of 1)
    "free": ("#31a354", 110, "blocked", "free cube"),
    "nofly": ("#e31a1c", 140, "outside no-fly zones", "no-fly"),
    "nofly_levels": ("#e31a1c", 140, "outside no-fly zones", "no-fly cube"),
}
EMPTY_MAX = {"risk": 1e-9, "population": 1.0}  # ramp top of a layer that is 0 everywhere
NO_LINK_COLOUR = "#bdbdbd"  # coverage 0: no tower in sight, neutral so that it does not drown the map
# no red (no-fly, poor link) and no green (good link) among the missions' colours
MISSION_COLOURS = ("#377eb8", "#984ea3", "#ff7f00", "#a65628", "#f781bf", "#17becf", "#525252", "#bcbd22")
RADIO_COLOURS = {"GSM": "#969696", "CDMA": "#969696", "UMTS": "#3182bd", "LTE": "#756bb1", "NR": "#e6550d"}
POINT_MARKERS = {  # kind: (marker shape, fill colour, size mm, label)
    "start": ("circle", "#1a9641", 3.6, "start (take-off)"),
    "goal": ("square", "#d7191c", 3.4, "goal (landing)"),
    "handover": ("diamond", "#ffd92f", 3.0, "handover"),
}


# ----------------------------------------------------------------------------------------------------------------
# Levels, stops, labels (pure)


def default_level(levels: int, cell_size: float, altitude_m: float = DEFAULT_ALTITUDE_M) -> int:
    """The level z in 1..levels whose altitude z·ℓ is nearest ``altitude_m``; on a tie, the lower one.

    Examples: ℓ = 10 m, h = 12 -> 6; ℓ = 25 m -> 2 (50 m); ℓ = 24 m -> 2 (48 m and 72 m tie); h = 4, ℓ = 10 -> 4.
    """
    if not (isinstance(levels, int | np.integer) and levels >= 1):
        raise ValueError(f"levels = {levels!r} must be a positive integer")
    if not (cell_size > 0 and math.isfinite(cell_size)):
        raise ValueError(f"cell_size = {cell_size!r} must be a positive number of metres")
    z = math.ceil(altitude_m / cell_size - 0.5)
    return int(min(max(z, 1), levels))


def _round_sig(value: float, digits: int = 2, up: bool = False) -> float:
    """``value`` > 0 rounded to ``digits`` significant digits (half up; rounded up when ``up``, float32 noise aside)."""
    exp = math.floor(math.log10(value)) - digits + 1
    scaled = value / 10.0**exp
    scaled = math.ceil(scaled * (1 - 1e-6)) if up else math.floor(scaled + 0.5 + 1e-9)
    return float(f"{scaled * 10.0**exp:.{digits + 1}g}")


def linear_stops(vmax: float, count: int = 5) -> list[float]:
    """0, s, 2s, ... up to the first multiple of a round step s (1, 2, 2.5 or 5 × 10^k) that reaches ``vmax`` > 0."""
    raw = vmax / count
    mag = 10.0 ** math.floor(math.log10(raw))
    step = next(f * mag for f in (1.0, 2.0, 2.5, 5.0, 10.0) if f * mag >= raw * (1 - 1e-9))
    k = max(math.ceil(vmax / step - 1e-9), 1)
    return [float(f"{i * step:.12g}") for i in range(k + 1)]


def geometric_stops(vmax: float, halvings: int = 5) -> list[float]:
    """0, then top/2^halvings ... top/2, top, with top = ``vmax`` > 0 rounded up to 2 significant digits.

    For values that fall off fast (link reliability ~ 1/d², ground risk): more colours at the low end.
    """
    top = _round_sig(vmax, 2, up=True)
    stops = [0.0] + [_round_sig(top / 2.0**k, 2) for k in range(halvings, 0, -1)] + [top]
    return sorted(set(stops))


def unit_label(key: str, value: float) -> str:
    """Legend label of ``value`` in the layer's units."""
    if key == "obstacles":
        return f"{value:g} m"
    if key == "population":
        return f"{value:.3g} residents"
    if key == "risk":
        return "0 per crossing" if value == 0 else f"{value:.1e} per crossing"
    if key == "coverage":
        return f"{value:.3g}" + (" (no link)" if value == 0 else "")
    if key == "coverage_towers":
        n = int(round(value))
        return f"{n} tower" + ("" if n == 1 else "s")
    raise ValueError(f"no units for layer {key!r}")


def _hex_rgb(colour: str) -> tuple[int, int, int]:
    return int(colour[1:3], 16), int(colour[3:5], 16), int(colour[5:7], 16)


def _rgb_hex(rgb: Iterable[float]) -> str:
    return "#" + "".join(f"{int(round(c)):02x}" for c in rgb)


def ramp_colours(anchors: Sequence[str], count: int) -> list[str]:
    """``count`` colours spread evenly along the piecewise-linear ramp through ``anchors`` (hex ``#rrggbb``)."""
    rgb = np.array([_hex_rgb(c) for c in anchors], dtype=float)
    at = np.linspace(0.0, 1.0, len(anchors))
    t = np.linspace(0.0, 1.0, count) if count > 1 else np.zeros(1)
    return [_rgb_hex(np.interp(ti, at, rgb[:, j]) for j in range(3)) for ti in t]


def _qgis_rgba(colour: str, alpha: int = 255) -> str:
    r, g, b = _hex_rgb(colour)
    return f"{r},{g},{b},{alpha}"


def _num(value: float) -> str:
    """A float as QGIS reads it back exactly (``repr``)."""
    return repr(float(value))


# ----------------------------------------------------------------------------------------------------------------
# Small XML builders


def _el(tag: str, attrs: dict[str, Any] | None = None, *children: ET.Element, text: str | None = None) -> ET.Element:
    e = ET.Element(tag, {k: str(v) for k, v in (attrs or {}).items()})
    e.extend(children)
    if text is not None:
        e.text = text
    return e


def _options(props: dict[str, str]) -> list[ET.Element]:
    """A symbol layer's or colour ramp's properties as QGIS 3.22 writes them: an Option map and legacy <prop>s."""
    opt = _el("Option", {"type": "Map"})
    for k, v in props.items():
        opt.append(_el("Option", {"type": "QString", "name": k, "value": v}))
    return [opt, *(_el("prop", {"k": k, "v": v}) for k, v in props.items())]


def _gradient_ramp(colours: Sequence[str]) -> ET.Element:
    """``<colorramp type="gradient" name="[source]">`` through ``colours`` evenly spaced."""
    stops = ":".join(
        f"{i / (len(colours) - 1):.4g};{_qgis_rgba(c)}" for i, c in enumerate(colours) if 0 < i < len(colours) - 1
    )
    props = {
        "color1": _qgis_rgba(colours[0]),
        "color2": _qgis_rgba(colours[-1]),
        "discrete": "0",
        "rampType": "gradient",
        "stops": stops,
    }
    return _el("colorramp", {"type": "gradient", "name": "[source]"}, *_options(props))


def _symbol_layer(cls: str, props: dict[str, str]) -> ET.Element:
    return _el("layer", {"class": cls, "enabled": "1", "locked": "0", "pass": "0"}, *_options(props))


def _symbol(kind: str, name: str, layers: list[ET.Element], alpha: float = 1.0) -> ET.Element:
    attrs = {"type": kind, "name": name, "alpha": alpha, "clip_to_extent": "1", "force_rhr": "0"}
    return _el("symbol", attrs, *layers)


def line_symbol(
    name: str, colour: str, width_mm: float = 0.8, casing: bool = True, style: str = "solid", alpha: float = 1.0
) -> ET.Element:
    """A line of ``colour`` (opacity ``alpha``), with a white casing underneath when ``casing``."""
    layers = []
    for col, width in ([("#ffffff", width_mm + 0.6)] if casing else []) + [(colour, width_mm)]:
        layers.append(
            _symbol_layer(
                "SimpleLine",
                {
                    "line_color": _qgis_rgba(col),
                    "line_width": f"{width:g}",
                    "line_width_unit": "MM",
                    "line_style": style if col == colour else "solid",
                    "capstyle": "round",
                    "joinstyle": "round",
                },
            )
        )
    return _symbol("line", name, layers, alpha)


def marker_symbol(name: str, shape: str, colour: str, size_mm: float) -> ET.Element:
    """A simple marker (``circle``, ``square``, ``diamond``, ``triangle``, ``star``...) with a dark outline."""
    props = {
        "name": shape,
        "color": _qgis_rgba(colour),
        "outline_color": "35,35,35,255",
        "outline_style": "solid",
        "outline_width": "0.3",
        "outline_width_unit": "MM",
        "size": f"{size_mm:g}",
        "size_unit": "MM",
        "scale_method": "diameter",
        "angle": "0",
        "offset": "0,0",
        "offset_unit": "MM",
        "joinstyle": "bevel",
        "horizontal_anchor_point": "1",
        "vertical_anchor_point": "1",
    }
    return _symbol("marker", name, [_symbol_layer("SimpleMarker", props)])


def hatched_fill_symbol(name: str, colour: str) -> ET.Element:
    """A polygon hatched at 45° in ``colour`` with a solid outline of the same colour and no fill."""
    hatch = _symbol_layer(
        "LinePatternFill",
        {
            "angle": "45",
            "color": _qgis_rgba(colour),
            "distance": "2",
            "distance_unit": "MM",
            "line_width": "0.35",
            "line_width_unit": "MM",
            "offset": "0",
            "offset_unit": "MM",
            "outline_width_unit": "MM",
        },
    )
    # the hatch lines are drawn with a sub-symbol
    hatch.append(line_symbol("@0@0", colour, 0.35, casing=False))
    outline = _symbol_layer(
        "SimpleFill",
        {
            "style": "no",
            "color": _qgis_rgba(colour, 0),
            "outline_color": _qgis_rgba(colour),
            "outline_style": "solid",
            "outline_width": "0.6",
            "outline_width_unit": "MM",
            "joinstyle": "miter",
            "offset": "0,0",
            "offset_unit": "MM",
        },
    )
    return _symbol("fill", name, [hatch, outline])


def simple_labeling(field: str, size_pt: float = 9.0, colour: str = "#323232") -> ET.Element:
    """``<labeling type="simple">`` of ``field`` with a white buffer."""
    style = _el(
        "text-style",
        {
            "fieldName": field,
            "isExpression": "0",
            "fontFamily": "Sans Serif",
            "fontSize": f"{size_pt:g}",
            "fontSizeUnit": "Point",
            "textColor": _qgis_rgba(colour),
            "textOpacity": "1",
            "namedStyle": "Regular",
        },
        _el(
            "text-buffer",
            {"bufferDraw": "1", "bufferSize": "0.8", "bufferSizeUnits": "MM", "bufferColor": "255,255,255,255"},
        ),
    )
    placement = _el("placement", {"placement": "0", "dist": "0", "distUnits": "MM"})  # around point / over centroid
    rendering = _el("rendering", {"drawLabels": "1", "obstacle": "1", "displayAll": "0"})
    return _el("labeling", {"type": "simple"}, _el("settings", {"calloutType": "simple"}, style, placement, rendering))


# ----------------------------------------------------------------------------------------------------------------
# Styles (pure): each returns (root attributes, children) shared by the .qml and the project's <maplayer>


@dataclass(frozen=True)
class Style:
    """A layer style: attributes of the ``<qgis>`` / ``<maplayer>`` element and its child elements."""

    attrs: dict[str, str]
    children: tuple[ET.Element, ...]

    def qml(self) -> str:
        """The style as a ``.qml`` document."""
        root = _el("qgis", {"version": QGIS_VERSION, "styleCategories": "AllStyleCategories", **self.attrs})
        root.extend(self.children)
        return _to_text(root)


def _pipe(renderer: ET.Element) -> ET.Element:
    provider = _el(
        "provider",
        {},
        _el(
            "resampling",
            {
                "enabled": "false",
                "zoomedInResamplingMethod": "nearestNeighbour",
                "zoomedOutResamplingMethod": "nearestNeighbour",
                "maxOversampling": "2",
            },
        ),
    )
    return _el(
        "pipe",
        {},
        provider,
        renderer,
        _el("brightnesscontrast", {"brightness": "0", "contrast": "0", "gamma": "1"}),
        _el("huesaturation", {"saturation": "0", "grayscaleMode": "0", "invertColors": "0", "colorizeOn": "0"}),
        _el("rasterresampler", {"maxOversampling": "2"}),
        _el("resamplingStage", text="resamplingFilter"),
    )


def _min_max_origin() -> ET.Element:
    """Min/max are set by the style (``limits None``), not recomputed by QGIS."""
    e = _el("minMaxOrigin")
    for tag, text in [
        ("limits", "None"),
        ("extent", "WholeRaster"),
        ("statAccuracy", "Estimated"),
        ("cumulativeCutLower", "0.02"),
        ("cumulativeCutUpper", "0.98"),
        ("stdDevFactor", "2"),
    ]:
        e.append(_el(tag, text=text))
    return e


def _raster_style(renderer: ET.Element) -> Style:
    return Style(
        {"hasScaleBasedVisibilityFlag": "0", "minScale": "1e+08", "maxScale": "0"},
        (_pipe(renderer), _el("blendMode", text="0")),
    )


def pseudocolor_style(
    key: str,
    band: int,
    stops: Sequence[float],
    *,
    discrete: bool = False,
    labels: Sequence[str] | None = None,
    zero_transparent: bool = True,
    zero_colour: str | None = None,
) -> Style:
    """Singleband pseudocolour on ``band`` (1-based) with one ramp item per stop, labelled in the layer's units.

    Parameters
    ----------
    key
        Layer key (a key of :data:`RAMPS`): picks the colours, the units and the opacity.
    band
        1-based band index (= the level for per-level rasters).
    stops
        Increasing values, at least 2; the first and last are the renderer's min and max.
    discrete
        ``DISCRETE`` ramp (a value takes the colour of the first stop ≥ it) instead of ``INTERPOLATED``.
    labels
        Legend labels, one per stop (default :func:`unit_label`).
    zero_transparent
        Pixels equal to 0 fully transparent.
    zero_colour
        Colour of the first stop (0) instead of the ramp's first colour; the ramp then spans the other stops.
    """
    if len(stops) < 2 or any(b <= a for a, b in zip(stops, stops[1:], strict=False)):
        raise ValueError(f"stops {list(stops)} must be at least 2 increasing values")
    if band < 1:
        raise ValueError(f"band = {band} must be 1-based")
    labels = list(labels) if labels is not None else [unit_label(key, v) for v in stops]
    if len(labels) != len(stops):
        raise ValueError(f"{len(labels)} labels for {len(stops)} stops")
    colours = ramp_colours(RAMPS[key], len(stops))
    if zero_colour is not None:
        colours = [zero_colour, *ramp_colours(RAMPS[key], len(stops) - 1)]
    vmin, vmax = float(stops[0]), float(stops[-1])
    shader = _el(
        "colorrampshader",
        {
            "colorRampType": "DISCRETE" if discrete else "INTERPOLATED",
            "classificationMode": "1",
            "clip": "0",
            "minimumValue": _num(vmin),
            "maximumValue": _num(vmax),
            "labelPrecision": "4",
        },
        _gradient_ramp(colours),
    )
    for value, colour, label in zip(stops, colours, labels, strict=True):
        shader.append(_el("item", {"value": _num(value), "color": colour, "alpha": "255", "label": label}))
    shader.append(
        _el(
            "rampLegendSettings",
            {"useContinuousLegend": "0", "orientation": "2", "direction": "0", "prefix": "", "suffix": ""},
        )
    )
    renderer = _el(
        "rasterrenderer",
        {
            "type": "singlebandpseudocolor",
            "band": band,
            "opacity": LAYER_OPACITY.get(key, 1.0),
            "alphaBand": "-1",
            "nodataColor": "",
            "classificationMin": _num(vmin),
            "classificationMax": _num(vmax),
        },
    )
    transparency = _el("rasterTransparency")
    if zero_transparent:
        pixels = _el(
            "singleValuePixelList", {}, _el("pixelListEntry", {"min": "0", "max": "0", "percentTransparent": "100"})
        )
        transparency.append(pixels)
    renderer.extend([transparency, _min_max_origin(), _el("rastershader", {}, shader)])
    return _raster_style(renderer)


def mask_style(key: str, band: int, *, suffix: str = "") -> Style:
    """Paletted 0/1 mask on ``band``: 0 transparent, 1 in the mask's colour (see :data:`MASKS`)."""
    colour, alpha, label0, label1 = MASKS[key]
    if band < 1:
        raise ValueError(f"band = {band} must be 1-based")
    palette = _el(
        "colorPalette",
        {},
        _el("paletteEntry", {"value": "0", "color": "#ffffff", "alpha": "0", "label": label0}),
        _el("paletteEntry", {"value": "1", "color": colour, "alpha": alpha, "label": label1 + suffix}),
    )
    renderer = _el(
        "rasterrenderer",
        {"type": "paletted", "band": band, "opacity": "1", "alphaBand": "-1", "nodataColor": ""},
        _el("rasterTransparency"),
        _min_max_origin(),
        palette,
    )
    return _raster_style(renderer)


def tower_count_stops(vmax: int, max_classes: int = 8) -> tuple[list[float], list[str]]:
    """DISCRETE stops and labels for counts 0..vmax: one class per count up to ``max_classes``, else ranges."""
    vmax = max(int(vmax), 1)
    if vmax <= max_classes:
        uppers = list(range(vmax + 1))
    else:
        uppers = [0] + sorted({int(math.ceil(vmax * k / max_classes)) for k in range(1, max_classes + 1)})
    labels, lower = [], 0
    for u in uppers:
        labels.append(unit_label("coverage_towers", u) if u == lower else f"{lower}–{u} towers")
        lower = u + 1
    return [float(u) for u in uppers], labels


def _vector_style(renderer: ET.Element, labeling: ET.Element | None = None) -> Style:
    attrs = {"hasScaleBasedVisibilityFlag": "0", "minScale": "1e+08", "maxScale": "0"}
    attrs["labelsEnabled"] = "1" if labeling is not None else "0"
    children = [renderer] + ([labeling] if labeling is not None else [])
    children += [_el("blendMode", text="0"), _el("featureBlendMode", text="0"), _el("layerOpacity", text="1")]
    return Style(attrs, tuple(children))


def _renderer(kind: str, **attrs: Any) -> ET.Element:
    base = {"type": kind, "symbollevels": "0", "forceraster": "0", "enableorderby": "0", "referencescale": "-1"}
    return _el("renderer-v2", {**base, **attrs})


def categorized_style(
    attr: str, categories: Sequence[tuple[str, str, ET.Element]], labeling: ET.Element | None = None
) -> Style:
    """``categorizedSymbol`` on field ``attr``; ``categories`` as (value, label, symbol element)."""
    renderer = _renderer("categorizedSymbol", attr=attr)
    cats, symbols = _el("categories"), _el("symbols")
    for i, (value, label, symbol) in enumerate(categories):
        cats.append(_el("category", {"value": value, "label": label, "symbol": str(i), "render": "true"}))
        symbol.set("name", str(i))
        symbols.append(symbol)
    renderer.extend([cats, symbols, _el("rotation"), _el("sizescale")])
    return _vector_style(renderer, labeling)


def routes_style(missions: Sequence[str]) -> Style:
    """Routes: one colour per mission (``mission`` field), wide and translucent: a halo around the legs on top."""
    colours = [MISSION_COLOURS[i % len(MISSION_COLOURS)] for i in range(len(missions))]
    cats = [
        (name, name, line_symbol("", c, 3.6, casing=False, alpha=0.5))
        for name, c in zip(missions, colours, strict=True)
    ]
    return categorized_style("mission", cats)


def radio_colour(radio: str) -> str:
    """Colour of a tower's ``radio`` value ("LTE", "GSM,LTE"): its newest generation's."""
    order = ["GSM", "CDMA", "UMTS", "LTE", "NR"]
    parts = [p.strip().upper() for p in str(radio).split(",")]
    best = max((order.index(p) for p in parts if p in order), default=-1)
    return RADIO_COLOURS[order[best]] if best >= 0 else "#636363"


def towers_style(radios: Sequence[str]) -> Style:
    """Towers: triangles categorised by ``radio``, one category per value; larger for more radios ("GSM,LTE")."""
    cats = [(r, r, marker_symbol("", "triangle", radio_colour(r), 2.8 + 0.8 * str(r).count(","))) for r in radios]
    return categorized_style("radio", cats)


def points_style(kinds: Sequence[str] = ("start", "goal", "handover")) -> Style:
    """Start, goal and handover markers (``kind`` field); an unknown kind gets a grey circle."""
    cats = []
    for kind in kinds:
        shape, colour, size, label = POINT_MARKERS.get(kind, ("circle", "#969696", 2.6, kind))
        cats.append((kind, label, marker_symbol("", shape, colour, size)))
    return categorized_style("kind", cats)


def _graduated_style(
    attr: str,
    stops: Sequence[float],
    colours: Sequence[str],
    symbol: Callable[[str, str], ET.Element],
    label: Callable[[float, float], str],
) -> Style:
    """``graduatedSymbol`` on field ``attr``: one range per pair of consecutive stops, ``symbol(name, colour)``."""
    if len(stops) < 2 or any(b <= a for a, b in zip(stops, stops[1:], strict=False)):
        raise ValueError(f"stops {list(stops)} must be at least 2 increasing values")
    renderer = _renderer("graduatedSymbol", attr=attr, graduatedMethod="GraduatedColor")
    ranges, symbols = _el("ranges"), _el("symbols")
    for i, (lo, hi) in enumerate(zip(stops, stops[1:], strict=False)):
        ranges.append(
            _el("range", {"lower": _num(lo), "upper": _num(hi), "label": label(lo, hi), "symbol": i, "render": "true"})
        )
        symbols.append(symbol(str(i), colours[i]))
    method = _el(
        "classificationMethod",
        {"id": "Custom"},
        _el("symmetricMode", {"enabled": "0", "symmetrypoint": "0", "astride": "0"}),
        _el("labelFormat", {"format": "%1 - %2", "trimtrailingzeroes": "1", "labelprecision": "3"}),
    )
    renderer.extend([ranges, symbols, _el("source-symbol", {}, symbol("0", colours[0]))])
    renderer.extend([_gradient_ramp(colours), method])
    renderer.extend([_el("rotation"), _el("sizescale")])
    return _vector_style(renderer)


def segments_style(stops: Sequence[float]) -> Style:
    """Legs graduated by link reliability ``p_lr``: one range per pair of consecutive stops, red (poor) to green."""
    if len(stops) < 2:
        raise ValueError(f"stops {list(stops)} must be at least 2 increasing values")
    colours = ramp_colours(RAMPS["segments"], len(stops) - 1)
    return _graduated_style(
        "p_lr",
        stops,
        colours,
        lambda name, c: line_symbol(name, c, 1.3),
        lambda lo, hi: f"link reliability {lo:.3g} – {hi:.3g}",
    )


def fill_symbol(name: str, colour: str, outline: str = "#3b2314", alpha: float = 1.0) -> ET.Element:
    """A polygon filled with ``colour`` and a thin ``outline``."""
    layer = _symbol_layer(
        "SimpleFill",
        {
            "style": "solid",
            "color": _qgis_rgba(colour),
            "outline_color": _qgis_rgba(outline),
            "outline_style": "solid",
            "outline_width": "0.15",
            "outline_width_unit": "MM",
            "joinstyle": "miter",
            "offset": "0,0",
            "offset_unit": "MM",
        },
    )
    return _symbol("fill", name, [layer], alpha)


def footprints_style(stops: Sequence[float]) -> Style:
    """Obstacle footprints graduated by ``height_m`` in the obstacle raster's browns (labels in metres)."""
    if len(stops) < 2:
        raise ValueError(f"stops {list(stops)} must be at least 2 increasing values")
    colours = ramp_colours(RAMPS["obstacles"], len(stops) - 1)
    return _graduated_style(
        "height_m", stops, colours, lambda name, c: fill_symbol(name, c, alpha=0.85),
        lambda lo, hi: f"{lo:g} – {hi:g} m",
    )  # fmt: skip


def zones_style() -> Style:
    """Zones: red hatching with a red outline, labelled with ``name``."""
    renderer = _renderer("singleSymbol")
    renderer.extend([_el("symbols", {}, hatched_fill_symbol("0", "#e31a1c")), _el("rotation"), _el("sizescale")])
    return _vector_style(renderer, simple_labeling("name", 8.5, "#a50f15"))


# ----------------------------------------------------------------------------------------------------------------
# Reading what the folder holds (the only file reads of this module)


def _geojson(path: Path) -> list[dict[str, Any]]:
    with path.open(encoding="utf-8") as f:
        features = json.load(f).get("features", [])
    return features


def _distinct(features: list[dict[str, Any]], field: str) -> list[str]:
    """Distinct non-null values of ``field`` as strings, in order of first appearance."""
    seen: dict[str, None] = {}
    for feat in features:
        value = (feat.get("properties") or {}).get(field)
        if value is not None:
            seen.setdefault(str(value), None)
    return list(seen)


def _band_max(path: Path, band: int) -> float:
    """Largest finite value of ``band`` (0 when none is finite or positive)."""
    with rasterio.open(path) as src:
        if band > src.count:
            raise ValueError(f"{path.name} has {src.count} band(s); band {band} was asked for")
        data = src.read(band, masked=True).astype(np.float64)
    values = data.compressed()
    values = values[np.isfinite(values)]
    return float(values.max()) if values.size else 0.0


def _band_count(path: Path) -> int:
    with rasterio.open(path) as src:
        return int(src.count)


def _check_level(levels: int, cell_size: float, level: int | None) -> int:
    z = default_level(levels, cell_size) if level is None else level
    if not (isinstance(z, int | np.integer) and 1 <= z <= levels):
        raise ValueError(f"default_level = {level!r} must be a level in 1..{levels}")
    return int(z)


def layer_style(
    out_dir: Path, info: LayerInfo, *, level: int, cell_size: float, mission_names: Sequence[str] | None = None
) -> Style:
    """The style of one output layer present in ``out_dir``, with its range taken from the data.

    Multi-band rasters show band ``level`` (clamped to the file's band count); single-band ones band 1.
    """
    path = out_dir / info.path
    if info.is_raster:
        band = min(level, _band_count(path)) if info.per_level else 1
        altitude = f" at {band * cell_size:g} m (level {band})" if info.per_level else ""
        if info.key in MASKS:
            return mask_style(info.key, band, suffix=altitude)
        vmax = _band_max(path, band)
        if info.key == "coverage_towers":
            stops, labels = tower_count_stops(int(round(vmax)))
            return pseudocolor_style(info.key, band, stops, discrete=True, labels=labels)
        if info.key == "obstacles":
            return pseudocolor_style(info.key, band, linear_stops(vmax if vmax > 0 else cell_size))
        if info.key == "coverage":
            stops = geometric_stops(vmax if vmax > 0 else 1.0)
            return pseudocolor_style(info.key, band, stops, zero_transparent=False, zero_colour=NO_LINK_COLOUR)
        # all zero (no population anywhere): a nominal range; every pixel is 0 and transparent anyway
        return pseudocolor_style(info.key, band, geometric_stops(vmax if vmax > 0 else EMPTY_MAX[info.key]))
    features = _geojson(path)
    if info.key == "routes":
        return routes_style(list(mission_names) if mission_names is not None else _distinct(features, "mission"))
    if info.key == "towers":
        return towers_style(sorted(_distinct(features, "radio")))
    if info.key == "points":
        kinds = ["start", "goal", "handover"]
        return points_style(kinds + [k for k in _distinct(features, "kind") if k not in kinds])
    if info.key == "segments":
        values = [float(v) for v in _distinct(features, "p_lr")]
        top = max((v for v in values if math.isfinite(v)), default=0.0)
        return segments_style(geometric_stops(top if top > 0 else 1.0, halvings=4))
    if info.key == "zones":
        return zones_style()
    if info.key == "obstacle_footprints":
        heights = [float(v) for v in _distinct(features, "height_m")]
        top = max((v for v in heights if math.isfinite(v)), default=0.0)
        return footprints_style(linear_stops(top if top > 0 else cell_size))
    raise ValueError(f"no style for layer {info.key!r}")


def present_layers(out_dir: Path) -> list[LayerInfo]:
    """The known output layers whose files exist in ``out_dir``, in layers-panel order."""
    return [info for info in LAYERS if (Path(out_dir) / info.path).is_file()]


# ----------------------------------------------------------------------------------------------------------------
# Writers


def _to_text(root: ET.Element) -> str:
    ET.indent(root, space=" ")
    return DOCTYPE + "\n" + ET.tostring(root, encoding="unicode") + "\n"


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
        Level (= band) shown by the per-level rasters; default the level nearest 60 m (:func:`default_level`).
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
    log.info("%d QGIS styles written to %s (level %d, %g m)", len(written), out_dir, level, level * cell_size)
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
    e = _el("spatialrefsys", {"nativeFormat": "Wkt"})
    e.append(_el("wkt", text=crs.to_wkt()))
    e.append(_el("srid", text=auth[1] if auth and auth[0] == "EPSG" else "0"))
    e.append(_el("authid", text=authid))
    e.append(_el("description", text=crs.name))
    e.append(_el("geographicflag", text="true" if crs.is_geographic else "false"))
    return e


def _extent(tag: str, box: Sequence[float], **attrs: str) -> ET.Element:
    e = _el(tag, attrs)
    for name, value in zip(("xmin", "ymin", "xmax", "ymax"), box, strict=True):
        e.append(_el(name, text=_num(value)))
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
    "obstacle_footprints": "Polygon",
}  # fmt: skip


def _maplayer(out_dir: Path, info: LayerInfo, name: str, style: Style, crs: CRS) -> ET.Element:
    attrs = dict(style.attrs)
    if info.is_raster:
        attrs = {"type": "raster", **attrs}
        provider = _el("provider", text="gdal")
        layer_crs = crs
    else:
        geometry = _geometry_of(_geojson(out_dir / info.path), _DEFAULT_GEOMETRY[info.key])
        attrs = {"type": "vector", "geometry": geometry, **attrs}
        provider = _el("provider", {"encoding": "UTF-8"}, text="ogr")
        layer_crs = WGS84  # RFC 7946 GeoJSON
    e = _el(
        "maplayer",
        attrs,
        _el("id", text=_layer_id(info)),
        _el("datasource", text=f"./{info.path}"),
        _el("layername", text=name),
        _el("srs", {}, spatialrefsys(layer_crs)),
        provider,
    )
    e.extend(style.children)
    return e


def _layer_id(info: LayerInfo) -> str:
    """A stable layer id; QGIS replaces ids of 10 characters or fewer by random ones."""
    return f"bvlos_{info.key}_{hashlib.sha1(info.key.encode()).hexdigest()[:12]}"


def layer_name(info: LayerInfo, *, band: int | None, cell_size: float) -> str:
    """Layer name shown in the layers panel: ``coverage — link reliability at 60 m (level 6)`` (band = level)."""
    name = f"{info.key} — {info.title}"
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
) -> Path:
    """Write a QGIS project opening every known output present in ``out_dir``, styled and grouped.

    Each layer embeds the style of its ``.qml`` when :func:`write_styles` wrote one, else the same style built
    afresh. Only files that exist are listed; paths are relative to the project file.

    Parameters
    ----------
    out_dir
        The output folder; the project is written there.
    crs
        The grid's projected CRS (anything :meth:`pyproj.CRS.from_user_input` takes): the project's CRS and the
        rasters'.
    extent
        ``(xmin, ymin, xmax, ymax)`` in ``crs``, the box; the project opens on it widened by ``margin`` (a fraction
        of the larger side) on each side.
    levels, cell_size, default_level
        As for :func:`write_styles`: the level shown and named in the per-level layers' names.
    title
        Project title (default the folder's name).
    filename
        ``project.qgs`` by default.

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

    root = _el("qgis", {"version": QGIS_VERSION, "projectname": title})
    root.append(_el("homePath", {"path": ""}))
    root.append(_el("title", text=title))
    root.append(_el("projectCrs", {}, spatialrefsys(crs)))
    tree = _el("layer-tree-group", {}, _el("customproperties"))
    groups: dict[tuple[str, ...], ET.Element] = {(): tree}
    layers = _el("projectlayers")
    infos = present_layers(out_dir)
    for info in infos:
        qml = (out_dir / info.path).with_suffix(".qml")
        style = _read_qml(qml) if qml.is_file() else layer_style(out_dir, info, level=level, cell_size=cell_size)
        name = layer_name(info, band=style_band(style), cell_size=cell_size)
        layers.append(_maplayer(out_dir, info, name, style, crs))
        parent = _group(groups, info.group)
        parent.append(
            _el(
                "layer-tree-layer",
                {
                    "id": _layer_id(info),
                    "name": name,
                    "source": f"./{info.path}",
                    "providerKey": "gdal" if info.is_raster else "ogr",
                    "checked": "Qt::Checked" if info.visible else "Qt::Unchecked",
                    "expanded": "1" if info.visible else "0",
                },
                _el("customproperties"),
            )
        )
    root.append(tree)
    canvas = _el("mapcanvas", {"name": "theMapCanvas", "annotationsVisible": "1"})
    canvas.extend(
        [
            _el("units", text="meters"),
            _extent("extent", view),
            _el("rotation", text="0"),
            _el("destinationsrs", {}, spatialrefsys(crs)),
            _el("rendermaptile", text="0"),
        ]
    )
    root.append(canvas)
    root.append(layers)
    root.append(_el("layerorder", {}, *(_el("layer", {"id": _layer_id(i)}) for i in infos)))
    props = _el("properties")
    props.append(_el("Paths", {}, _el("Absolute", {"type": "bool"}, text="false")))
    props.append(_el("SpatialRefSys", {}, _el("ProjectionsEnabled", {"type": "int"}, text="1")))
    root.append(props)
    default_view = _el(
        "DefaultViewExtent", {k: _num(v) for k, v in zip(("xmin", "ymin", "xmax", "ymax"), view, strict=True)}
    )
    default_view.append(spatialrefsys(crs))
    root.append(_el("ProjectViewSettings", {"UseProjectScales": "0", "rotation": "0"}, _el("Scales"), default_view))
    path = out_dir / filename
    path.write_text(_to_text(root), encoding="utf-8")
    log.info("QGIS project %s: %d layers", path, len(infos))
    return path


def _group(groups: dict[tuple[str, ...], ET.Element], names: tuple[str, ...]) -> ET.Element:
    """The layer-tree group ``names`` (created, with its parents, in order of first use)."""
    for depth in range(1, len(names) + 1):
        key = names[:depth]
        if key not in groups:
            g = _el(
                "layer-tree-group",
                {"name": key[-1], "checked": "Qt::Checked", "expanded": "1"},
                _el("customproperties"),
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
) -> list[Path]:
    """:func:`write_styles` then :func:`write_project` for ``grid``'s CRS, box and levels; the files written."""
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
        )
    )
    return written
