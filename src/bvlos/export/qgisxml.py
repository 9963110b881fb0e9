"""The XML of QGIS 3 styles and projects, built with `xml.etree.ElementTree` (nothing here imports QGIS).

Elements are written in the form QGIS 3.22 writes them (``<qgis version="3.22...">``, symbol layers with both an
``<Option type="Map">`` and the legacy ``<prop k v>`` list). This module holds the pieces every style and the project
share: colours in QGIS's ``r,g,b,a`` form and ramps of ``#rrggbb`` colours, numbers written so that QGIS reads them
back exactly, line, marker and fill symbols, the gradient colour ramp, simple labeling, and the document text with
its doctype. Pure: no file is read or written here.
"""

from __future__ import annotations

import xml.etree.ElementTree as ET
from collections.abc import Iterable, Sequence
from typing import Any

import numpy as np

QGIS_VERSION = "3.22.16-Białowieża"
DOCTYPE = "<!DOCTYPE qgis PUBLIC 'http://mrcc.com/qgis.dtd' 'SYSTEM'>"


# ----------------------------------------------------------------------------------------------------------------
# Colours and numbers as QGIS writes them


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


def qgis_rgba(colour: str, alpha: int = 255) -> str:
    r, g, b = _hex_rgb(colour)
    return f"{r},{g},{b},{alpha}"


def num(value: float) -> str:
    """A float as QGIS reads it back exactly (``repr``)."""
    return repr(float(value))


# ----------------------------------------------------------------------------------------------------------------
# Small XML builders


def element(
    tag: str, attrs: dict[str, Any] | None = None, *children: ET.Element, text: str | None = None
) -> ET.Element:
    e = ET.Element(tag, {k: str(v) for k, v in (attrs or {}).items()})
    e.extend(children)
    if text is not None:
        e.text = text
    return e


def _options(props: dict[str, str]) -> list[ET.Element]:
    """A symbol layer's or colour ramp's properties as QGIS 3.22 writes them: an Option map and legacy <prop>s."""
    opt = element("Option", {"type": "Map"})
    for k, v in props.items():
        opt.append(element("Option", {"type": "QString", "name": k, "value": v}))
    return [opt, *(element("prop", {"k": k, "v": v}) for k, v in props.items())]


def to_text(root: ET.Element) -> str:
    ET.indent(root, space=" ")
    return DOCTYPE + "\n" + ET.tostring(root, encoding="unicode") + "\n"


def gradient_ramp(colours: Sequence[str]) -> ET.Element:
    """``<colorramp type="gradient" name="[source]">`` through ``colours`` evenly spaced."""
    stops = ":".join(
        f"{i / (len(colours) - 1):.4g};{qgis_rgba(c)}" for i, c in enumerate(colours) if 0 < i < len(colours) - 1
    )
    props = {
        "color1": qgis_rgba(colours[0]),
        "color2": qgis_rgba(colours[-1]),
        "discrete": "0",
        "rampType": "gradient",
        "stops": stops,
    }
    return element("colorramp", {"type": "gradient", "name": "[source]"}, *_options(props))


def _symbol_layer(cls: str, props: dict[str, str]) -> ET.Element:
    return element("layer", {"class": cls, "enabled": "1", "locked": "0", "pass": "0"}, *_options(props))


def _symbol(kind: str, name: str, layers: list[ET.Element], alpha: float = 1.0) -> ET.Element:
    attrs = {"type": kind, "name": name, "alpha": alpha, "clip_to_extent": "1", "force_rhr": "0"}
    return element("symbol", attrs, *layers)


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
                    "line_color": qgis_rgba(col),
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
        "color": qgis_rgba(colour),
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


def fill_symbol(name: str, colour: str, outline: str = "#3b2314", alpha: float = 1.0) -> ET.Element:
    """A polygon filled with ``colour`` and a thin ``outline``."""
    layer = _symbol_layer(
        "SimpleFill",
        {
            "style": "solid",
            "color": qgis_rgba(colour),
            "outline_color": qgis_rgba(outline),
            "outline_style": "solid",
            "outline_width": "0.15",
            "outline_width_unit": "MM",
            "joinstyle": "miter",
            "offset": "0,0",
            "offset_unit": "MM",
        },
    )
    return _symbol("fill", name, [layer], alpha)


def hatched_fill_symbol(name: str, colour: str) -> ET.Element:
    """A polygon hatched at 45° in ``colour`` with a solid outline of the same colour and no fill."""
    hatch = _symbol_layer(
        "LinePatternFill",
        {
            "angle": "45",
            "color": qgis_rgba(colour),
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
            "color": qgis_rgba(colour, 0),
            "outline_color": qgis_rgba(colour),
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
    style = element(
        "text-style",
        {
            "fieldName": field,
            "isExpression": "0",
            "fontFamily": "Sans Serif",
            "fontSize": f"{size_pt:g}",
            "fontSizeUnit": "Point",
            "textColor": qgis_rgba(colour),
            "textOpacity": "1",
            "namedStyle": "Regular",
        },
        element(
            "text-buffer",
            {"bufferDraw": "1", "bufferSize": "0.8", "bufferSizeUnits": "MM", "bufferColor": "255,255,255,255"},
        ),
    )
    placement = element("placement", {"placement": "0", "dist": "0", "distUnits": "MM"})  # around point / over centroid
    rendering = element("rendering", {"drawLabels": "1", "obstacle": "1", "displayAll": "0"})
    return element(
        "labeling", {"type": "simple"}, element("settings", {"calloutType": "simple"}, style, placement, rendering)
    )
