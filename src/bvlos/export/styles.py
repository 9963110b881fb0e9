"""The style catalogue: every output layer bvlos may write ([`LAYERS`][bvlos.export.styles.LAYERS]), its colours, and
pure builders of its QGIS 3 style.

The output folder holds GeoJSON in WGS 84 (``routes``, ``towers``, ``segments``, ``points``, ``zones``,
``volumes``) and GeoTIFFs
in the grid's projected CRS under ``layers/``. Multi-band rasters have one band per flight level: band ``z`` is level
``z``, flown at ``z·ℓ`` metres. Each style shows ONE band, by default the level nearest 60 m
([`default_level`][bvlos.export.styles.default_level]).

A [`Style`][bvlos.export.styles.Style] is the attributes and children of the ``<qgis>`` root of a ``.qml`` file, which
the project's ``<maplayer>`` embeds as they are. Rasters get a single-band pseudocolour renderer
([`pseudocolor_style`][bvlos.export.styles.pseudocolor_style]) or a paletted 0/1 mask
([`mask_style`][bvlos.export.styles.mask_style]); vectors a categorised (routes by mission, towers by radio, points by
kind, a Pareto front by rank), graduated (legs by the lowest link reliability along them, in classes of the run's
own values; footprints by height) or single-symbol (zones) renderer. Legend labels carry
the units: metres, residents per cell, risk per crossing of one cube (scientific notation), fatalities per flight hour
(one class per decade, the ``[risk]`` budget a class break: [`risk_rate_style`][bvlos.export.styles.risk_rate_style]),
link reliability 0-1, tower counts, the SINR in dB on a diverging ramp centred on its threshold
([`sinr_style`][bvlos.export.styles.sinr_style]) and the RSRP in dBm. The builders take the ramp's stops as arguments
([`bvlos.export.colour_ranges`][bvlos.export.colour_ranges] finds them in the data); nothing here reads a file.
"""

from __future__ import annotations

import math
import xml.etree.ElementTree as ET
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

from bvlos.export.qgisxml import (
    QGIS_VERSION,
    element,
    fill_symbol,
    gradient_ramp,
    hatched_fill_symbol,
    line_symbol,
    marker_symbol,
    num,
    ramp_colours,
    simple_labeling,
    to_text,
)

DEFAULT_ALTITUDE_M = 60.0


@dataclass(frozen=True)
class LayerInfo:
    """One output layer bvlos may write, and where the project lists it.

    Attributes
    ----------
    key
        Short name, also the data file's stem (``coverage``) and the style's (``coverage.qml``), except for
        ``obstacle_footprints`` (``obstacles.geojson``: the raster ``layers/obstacles.tif`` has the key ``obstacles``).
    path
        Data file relative to the output folder, POSIX separators (a raster's ``.tif``; a tiled run's raster is the
        ``.vrt`` of the same stem over its tiles, [`bvlos.export.tiles`][bvlos.export.tiles]).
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
        return self.path.endswith((".tif", ".vrt"))


# Top to bottom as in the layers panel (the top one draws last, on top of the others). Off when the project opens:
# every raster but the obstacle heights (the one that says where the buildings are), and the obstacle footprints.
# A path with ``*`` stands for every file it matches (``pareto_<mission>.geojson``), one layer each.
LAYERS: tuple[LayerInfo, ...] = (
    LayerInfo("points", "points.geojson", "start, goal and handover points", ("Routes",), True),
    LayerInfo("routes", "routes.geojson", "routes by mission", ("Routes",), True),
    LayerInfo("segments", "segments.geojson", "legs by the lowest link reliability along them", ("Routes",), True),
    LayerInfo("pareto", "pareto_*.geojson", "Pareto front by rank", ("Routes",), True),
    LayerInfo("towers", "towers.geojson", "towers by radio", ("Routes",), True),
    LayerInfo("volumes", "volumes.geojson", "operational volumes (SORA 2.5) and ground-risk buffer", ("Routes",), True),
    LayerInfo("zones", "zones.geojson", "no-fly zones", ("Zones & obstacles",), True),
    LayerInfo("nofly", "layers/nofly.tif", "no-fly cells (any level)", ("Zones & obstacles",), False),
    LayerInfo(
        "obstacle_footprints",
        "obstacles.geojson",
        "obstacle footprints by height source (guessed in orange and red)",
        ("Zones & obstacles",),
        False,
    ),
    LayerInfo("obstacles", "layers/obstacles.tif", "obstacle height (m)", ("Zones & obstacles",), True),
    LayerInfo("coverage", "layers/coverage.tif", "link reliability", ("Layers", "Coverage"), False, True),
    LayerInfo("coverage_towers", "layers/coverage_towers.tif", "usable towers", ("Layers", "Coverage"), False, True),
    LayerInfo("sinr", "layers/sinr.tif", "median SINR of the best tower (dB)", ("Layers", "Coverage"), False, True),
    LayerInfo(
        "rsrp", "layers/rsrp.tif", "received power of the best tower (RSRP, dBm)", ("Layers", "Coverage"), False, True
    ),  # fmt: skip
    LayerInfo("risk", "layers/risk.tif", "ground risk per crossing", ("Layers", "Ground risk"), False, True),
    LayerInfo(
        "risk_rate", "layers/risk_rate.tif", "fatalities per flight hour", ("Layers", "Ground risk"), False, True
    ),
    LayerInfo("population", "layers/population.tif", "residents per cell", ("Layers", "Ground risk"), False),
    LayerInfo("free", "layers/free.tif", "free cubes", ("Layers", "Free & no-fly"), False, True),
    LayerInfo("nofly_levels", "layers/nofly_levels.tif", "no-fly cubes", ("Layers", "Free & no-fly"), False, True),
    LayerInfo("terrain", "layers/terrain.tif", "highest ground (m AMSL, EGM96)", ("Layers", "Terrain"), False),
)
LAYER_BY_KEY = {info.key: info for info in LAYERS}

# RGB anchors of the colour ramps, low to high
RAMPS: dict[str, tuple[str, ...]] = {
    "obstacles": ("#e6d3b3", "#c8a46e", "#9c6b3c", "#6b4226", "#3b2314"),  # buildings in browns
    "coverage": ("#d7191c", "#fdae61", "#ffffbf", "#a6d96a", "#1a9641"),
    "segments": ("#d7191c", "#f46d43", "#fdae61", "#66bd63", "#1a9850"),  # no pale middle: lines on light maps
    "pareto": ("#084594", "#4292c6", "#807dba", "#e7298a", "#67000d"),  # rank 0 (fewest fatalities) dark blue
    "coverage_towers": ("#deebf7", "#9ecae1", "#4292c6", "#08519c", "#08306b"),
    "sinr": ("#d7191c", "#fdae61", "#ffffbf", "#a6d96a", "#1a9641"),  # red below the threshold (pale yellow), green
    "rsrp": ("#ffffcc", "#a1dab4", "#41b6c4", "#2c7fb8", "#253494"),  # weak pale yellow to strong blue
    "risk": ("#ffffcc", "#fed976", "#fd8d3c", "#e31a1c", "#800026"),
    "risk_rate": ("#ffffcc", "#fed976", "#fd8d3c", "#e31a1c", "#800026"),  # no budget: yellow to dark red
    "population": ("#efedf5", "#bcbddc", "#9e9ac8", "#756bb1", "#54278f"),
    "terrain": ("#3a7d44", "#a6c964", "#f1e3a0", "#c8a46e", "#8c6239", "#f2f2f2"),  # lowland green to summit white
}
LAYER_OPACITY = {
    "obstacles": 0.9,
    "coverage": 0.75,
    "coverage_towers": 0.8,
    "sinr": 0.8,
    "rsrp": 0.8,
    "risk": 0.8,
    "population": 0.8,
    "risk_rate": 0.8,
}
MASKS = {  # key: (colour of value 1, alpha 0..255, label of 0, label of 1)
    "free": ("#31a354", 110, "blocked", "free cube"),
    "nofly": ("#e31a1c", 140, "outside no-fly zones", "no-fly"),
    "nofly_levels": ("#e31a1c", 140, "outside no-fly zones", "no-fly cube"),
}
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
# Levels and labels (pure)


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


def unit_label(key: str, value: float) -> str:
    """Legend label of ``value`` in the layer's units."""
    if key == "obstacles":
        return f"{value:g} m"
    if key == "population":
        return f"{value:.3g} residents"
    if key == "risk":
        return "0 per crossing" if value == 0 else f"{value:.1e} per crossing"
    if key == "risk_rate":
        return f"{value:g} per flight hour"
    if key == "coverage":
        return f"{value:.3g}" + (" (no link)" if value == 0 else "")
    if key == "coverage_towers":
        n = int(round(value))
        return f"{n} tower" + ("" if n == 1 else "s")
    if key == "terrain":
        return f"{value:g} m AMSL"
    if key == "sinr":
        return f"{value:g} dB"
    if key == "rsrp":
        return f"{value:g} dBm"
    raise ValueError(f"no units for layer {key!r}")


# ----------------------------------------------------------------------------------------------------------------
# Styles (pure): each returns (root attributes, children) shared by the .qml and the project's <maplayer>


@dataclass(frozen=True)
class Style:
    """A layer style: attributes of the ``<qgis>`` / ``<maplayer>`` element and its child elements."""

    attrs: dict[str, str]
    children: tuple[ET.Element, ...]

    def qml(self) -> str:
        """The style as a ``.qml`` document."""
        root = element("qgis", {"version": QGIS_VERSION, "styleCategories": "AllStyleCategories", **self.attrs})
        root.extend(self.children)
        return to_text(root)


def _pipe(renderer: ET.Element) -> ET.Element:
    provider = element(
        "provider",
        {},
        element(
            "resampling",
            {
                "enabled": "false",
                "zoomedInResamplingMethod": "nearestNeighbour",
                "zoomedOutResamplingMethod": "nearestNeighbour",
                "maxOversampling": "2",
            },
        ),
    )
    return element(
        "pipe",
        {},
        provider,
        renderer,
        element("brightnesscontrast", {"brightness": "0", "contrast": "0", "gamma": "1"}),
        element("huesaturation", {"saturation": "0", "grayscaleMode": "0", "invertColors": "0", "colorizeOn": "0"}),
        element("rasterresampler", {"maxOversampling": "2"}),
        element("resamplingStage", text="resamplingFilter"),
    )


def _min_max_origin() -> ET.Element:
    """Min/max are set by the style (``limits None``), not recomputed by QGIS."""
    e = element("minMaxOrigin")
    for tag, text in [
        ("limits", "None"),
        ("extent", "WholeRaster"),
        ("statAccuracy", "Estimated"),
        ("cumulativeCutLower", "0.02"),
        ("cumulativeCutUpper", "0.98"),
        ("stdDevFactor", "2"),
    ]:
        e.append(element(tag, text=text))
    return e


def _raster_style(renderer: ET.Element) -> Style:
    return Style(
        {"hasScaleBasedVisibilityFlag": "0", "minScale": "1e+08", "maxScale": "0"},
        (_pipe(renderer), element("blendMode", text="0")),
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
    colours: Sequence[str] | None = None,
) -> Style:
    """Singleband pseudocolour on ``band`` (1-based) with one ramp item per stop, labelled in the layer's units.

    Parameters
    ----------
    key
        Layer key (a key of [`RAMPS`][bvlos.export.styles.RAMPS]): picks the colours, the units and the opacity.
    band
        1-based band index (= the level for per-level rasters).
    stops
        Increasing values, at least 2; the first and last are the renderer's min and max.
    discrete
        ``DISCRETE`` ramp (a value takes the colour of the first stop ≥ it) instead of ``INTERPOLATED``.
    labels
        Legend labels, one per stop (default [`unit_label`][bvlos.export.styles.unit_label]).
    zero_transparent
        Pixels equal to 0 fully transparent.
    zero_colour
        Colour of the first stop (0) instead of the ramp's first colour; the ramp then spans the other stops.
    colours
        One colour per stop (hex), instead of the layer's ramp.
    """
    if len(stops) < 2 or any(b <= a for a, b in zip(stops, stops[1:], strict=False)):
        raise ValueError(f"stops {list(stops)} must be at least 2 increasing values")
    if band < 1:
        raise ValueError(f"band = {band} must be 1-based")
    labels = list(labels) if labels is not None else [unit_label(key, v) for v in stops]
    if len(labels) != len(stops):
        raise ValueError(f"{len(labels)} labels for {len(stops)} stops")
    given, colours = colours, ramp_colours(RAMPS[key], len(stops))
    if zero_colour is not None:
        colours = [zero_colour, *ramp_colours(RAMPS[key], len(stops) - 1)]
    if given is not None:
        if len(given) != len(stops):
            raise ValueError(f"{len(given)} colours for {len(stops)} stops")
        colours = list(given)
    vmin, vmax = float(stops[0]), float(stops[-1])
    shader = element(
        "colorrampshader",
        {
            "colorRampType": "DISCRETE" if discrete else "INTERPOLATED",
            "classificationMode": "1",
            "clip": "0",
            "minimumValue": num(vmin),
            "maximumValue": num(vmax),
            "labelPrecision": "4",
        },
        gradient_ramp(colours),
    )
    for value, colour, label in zip(stops, colours, labels, strict=True):
        shader.append(element("item", {"value": num(value), "color": colour, "alpha": "255", "label": label}))
    shader.append(
        element(
            "rampLegendSettings",
            {"useContinuousLegend": "0", "orientation": "2", "direction": "0", "prefix": "", "suffix": ""},
        )
    )
    renderer = element(
        "rasterrenderer",
        {
            "type": "singlebandpseudocolor",
            "band": band,
            "opacity": LAYER_OPACITY.get(key, 1.0),
            "alphaBand": "-1",
            "nodataColor": "",
            "classificationMin": num(vmin),
            "classificationMax": num(vmax),
        },
    )
    transparency = element("rasterTransparency")
    if zero_transparent:
        pixels = element(
            "singleValuePixelList", {}, element("pixelListEntry", {"min": "0", "max": "0", "percentTransparent": "100"})
        )
        transparency.append(pixels)
    renderer.extend([transparency, _min_max_origin(), element("rastershader", {}, shader)])
    return _raster_style(renderer)


#: Colours of the fatality-rate classes at or below the budget (yellows to orange) and above it (reds).
RISK_RATE_WITHIN = ("#ffffcc", "#fed976", "#feb24c", "#fd8d3c")
RISK_RATE_ABOVE = ("#e31a1c", "#800026")


def risk_rate_style(band: int, stops: Sequence[float], budget: float | None) -> Style:
    """``layers/risk_rate.tif``: fatalities per flight hour in DISCRETE classes between ``stops`` (one per decade:
    a log scale), 0 (nobody under the cube) transparent.

    With a ``budget`` (``[risk] max_fatality_rate_per_hour``, one of the stops) the classes up to it are yellow to
    orange and those above it red, and the budget's class says so in its label; without one the classes run from
    yellow to dark red.
    """
    stops = [float(v) for v in stops]
    if budget is not None and not any(math.isclose(v, budget, rel_tol=1e-9) for v in stops):
        raise ValueError(f"the budget {budget:g} must be one of the stops {stops}")
    labels = []
    for i, v in enumerate(stops):
        text = f"≤ {v:g} per flight hour" if i == 0 else f"{stops[i - 1]:g} – {v:g} per flight hour"
        if budget is not None and math.isclose(v, budget, rel_tol=1e-9):
            text += " (up to the budget)"
        elif budget is not None and v > budget:
            text = "above the budget: " + text
        labels.append(text)
    if budget is None:
        colours = ramp_colours(RAMPS["risk_rate"], len(stops))
    else:
        within = sum(v <= budget * (1 + 1e-9) for v in stops)
        above = len(stops) - within
        colours = ramp_colours(RISK_RATE_WITHIN, within) + (ramp_colours(RISK_RATE_ABOVE, above) if above else [])
    return pseudocolor_style("risk_rate", band, stops, discrete=True, labels=labels, colours=colours)


def sinr_style(band: int, stops: Sequence[float], threshold_db: float) -> Style:
    """``layers/sinr.tif``: the median SINR (dB) on a diverging ramp centred on the threshold ``threshold_db`` (one of
    ``stops``, the middle one of [`diverging_stops`][bvlos.export.colour_ranges.diverging_stops]): red below it,
    pale yellow at it (not white, which a cube without a tower shows: nodata, transparent), green above; 0 dB is a
    value like any other (not transparent)."""
    stops = [float(v) for v in stops]
    if not any(math.isclose(v, threshold_db, abs_tol=1e-9) for v in stops):
        raise ValueError(f"the threshold {threshold_db:g} dB must be one of the stops {stops}")
    below = sum(v < threshold_db - 1e-9 for v in stops)
    above = len(stops) - below - 1
    anchors = RAMPS["sinr"]
    colours = (ramp_colours(anchors[:3], below + 1)[:-1] if below else []) + [anchors[2]]
    colours += ramp_colours(anchors[2:], above + 1)[1:] if above else []
    labels = [unit_label("sinr", v) + (" (threshold)" if math.isclose(v, threshold_db, abs_tol=1e-9) else "")
              for v in stops]  # fmt: skip
    return pseudocolor_style("sinr", band, stops, labels=labels, zero_transparent=False, colours=colours)


def rsrp_style(band: int, stops: Sequence[float]) -> Style:
    """``layers/rsrp.tif``: the received power (RSRP, dBm) of the best tower on a sequential ramp (pale yellow weak,
    dark blue strong); no value is transparent, cubes without a tower are nodata."""
    return pseudocolor_style("rsrp", band, stops, zero_transparent=False)


def mask_style(key: str, band: int, *, suffix: str = "") -> Style:
    """Paletted 0/1 mask on ``band``: 0 transparent, 1 in the mask's colour (see
    [`MASKS`][bvlos.export.styles.MASKS])."""
    colour, alpha, label0, label1 = MASKS[key]
    if band < 1:
        raise ValueError(f"band = {band} must be 1-based")
    palette = element(
        "colorPalette",
        {},
        element("paletteEntry", {"value": "0", "color": "#ffffff", "alpha": "0", "label": label0}),
        element("paletteEntry", {"value": "1", "color": colour, "alpha": alpha, "label": label1 + suffix}),
    )
    renderer = element(
        "rasterrenderer",
        {"type": "paletted", "band": band, "opacity": "1", "alphaBand": "-1", "nodataColor": ""},
        element("rasterTransparency"),
        _min_max_origin(),
        palette,
    )
    return _raster_style(renderer)


def _vector_style(renderer: ET.Element, labeling: ET.Element | None = None) -> Style:
    attrs = {"hasScaleBasedVisibilityFlag": "0", "minScale": "1e+08", "maxScale": "0"}
    attrs["labelsEnabled"] = "1" if labeling is not None else "0"
    children = [renderer] + ([labeling] if labeling is not None else [])
    children += [
        element("blendMode", text="0"),
        element("featureBlendMode", text="0"),
        element("layerOpacity", text="1"),
    ]
    return Style(attrs, tuple(children))


def _renderer(kind: str, **attrs: Any) -> ET.Element:
    base = {"type": kind, "symbollevels": "0", "forceraster": "0", "enableorderby": "0", "referencescale": "-1"}
    return element("renderer-v2", {**base, **attrs})


def categorized_style(
    attr: str, categories: Sequence[tuple[str, str, ET.Element]], labeling: ET.Element | None = None
) -> Style:
    """``categorizedSymbol`` on field ``attr``; ``categories`` as (value, label, symbol element)."""
    renderer = _renderer("categorizedSymbol", attr=attr)
    cats, symbols = element("categories"), element("symbols")
    for i, (value, label, symbol) in enumerate(categories):
        cats.append(element("category", {"value": value, "label": label, "symbol": str(i), "render": "true"}))
        symbol.set("name", str(i))
        symbols.append(symbol)
    renderer.extend([cats, symbols, element("rotation"), element("sizescale")])
    return _vector_style(renderer, labeling)


def routes_style(missions: Sequence[str]) -> Style:
    """Routes: one colour per mission (``mission`` field), a thin line with a white casing, drawn above the legs
    so that each leg shows its link colour on both sides of its mission's line."""
    colours = [MISSION_COLOURS[i % len(MISSION_COLOURS)] for i in range(len(missions))]
    cats = [(name, name, line_symbol("", c, 0.5, casing=True)) for name, c in zip(missions, colours, strict=True)]
    return categorized_style("mission", cats)


def pareto_style(routes: Sequence[tuple[str, str]]) -> Style:
    """A Pareto front: one category per route (``rank`` field, ``routes`` as (rank, label)), dashed, dark blue for
    rank 0 (the fewest expected fatalities) through purple to dark red for the last."""
    colours = ramp_colours(RAMPS["pareto"], len(routes)) if routes else []
    cats = [(rank, label, line_symbol("", c, 0.7, casing=False, style="dash")) for (rank, label), c in
            zip(routes, colours, strict=True)]  # fmt: skip
    return categorized_style("rank", cats)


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
    ranges, symbols = element("ranges"), element("symbols")
    for i, (lo, hi) in enumerate(zip(stops, stops[1:], strict=False)):
        ranges.append(
            element(
                "range", {"lower": num(lo), "upper": num(hi), "label": label(lo, hi), "symbol": i, "render": "true"}
            )
        )
        symbols.append(symbol(str(i), colours[i]))
    method = element(
        "classificationMethod",
        {"id": "Custom"},
        element("symmetricMode", {"enabled": "0", "symmetrypoint": "0", "astride": "0"}),
        element("labelFormat", {"format": "%1 - %2", "trimtrailingzeroes": "1", "labelprecision": "3"}),
    )
    renderer.extend([ranges, symbols, element("source-symbol", {}, symbol("0", colours[0]))])
    renderer.extend([gradient_ramp(colours), method])
    renderer.extend([element("rotation"), element("sizescale")])
    return _vector_style(renderer)


def segments_style(stops: Sequence[float]) -> Style:
    """Legs graduated by ``link_min``, the lowest link reliability L over the cubes of the leg, one range per pair
    of consecutive ``stops`` (from the run's data: [`quantile_stops`][bvlos.export.colour_ranges.quantile_stops]),
    red (the poorest legs of the run) to green (its best); wide, under the routes' thin lines. Take-off and landing
    legs (no cube of their own) have no value and show as their route's line only."""
    if len(stops) < 2:
        raise ValueError(f"stops {list(stops)} must be at least 2 increasing values")
    colours = ramp_colours(RAMPS["segments"], len(stops) - 1)
    return _graduated_style(
        "link_min",
        stops,
        colours,
        lambda name, c: line_symbol(name, c, 2.2, casing=False),
        lambda lo, hi: f"lowest link {lo:.3g} – {hi:.3g}",
    )


def footprints_style(stops: Sequence[float]) -> Style:
    """Obstacle footprints graduated by ``height_m`` in the obstacle raster's browns (labels in metres)."""
    if len(stops) < 2:
        raise ValueError(f"stops {list(stops)} must be at least 2 increasing values")
    colours = ramp_colours(RAMPS["obstacles"], len(stops) - 1)
    return _graduated_style(
        "height_m", stops, colours, lambda name, c: fill_symbol(name, c, alpha=0.85),
        lambda lo, hi: f"{lo:g} – {hi:g} m",
    )  # fmt: skip


#: Height sources ([`bvlos.ingest.heights`][bvlos.ingest.heights]) in the order shown, with colour and label: measured
#: heights in browns, guessed ones (the unknown-height margin added) in orange and red.
HEIGHT_SOURCES = (
    ("height", "#6b4226", "height tagged"),
    ("levels", "#9c6b3c", "from building:levels"),
    ("min_height", "#c8a46e", "from min_height"),
    ("type_default", "#fd8d3c", "guessed: default of its type (+ margin)"),
    ("default", "#e31a1c", "guessed: nothing known (+ margin)"),
)


def footprints_source_style(sources: Sequence[str]) -> Style:
    """Obstacle footprints categorised by ``height_source``: how sure each height is (``HEIGHT_SOURCES``; a source
    not in it in grey)."""
    known = {value: (colour, label) for value, colour, label in HEIGHT_SOURCES}
    ordered = [v for v, _, _ in HEIGHT_SOURCES if v in sources] + sorted(set(sources) - set(known))
    cats = [
        (v, known.get(v, ("#969696", v))[1], fill_symbol("", known.get(v, ("#969696", v))[0], alpha=0.85))
        for v in ordered
    ]
    return categorized_style("height_source", cats)


#: The ``applies`` values of ``zones.geojson`` with their colour and legend label: permanent zones red, timed ones
#: (active only at times) orange.
ZONE_APPLIES = (
    ("always", "#e31a1c", "no-fly zone (always)"),
    ("at times", "#ff7f00", "timed zone (when: its schedule and active)"),
)


def zones_style() -> Style:
    """Zones: hatching with an outline of the same colour, red for the permanent ones and orange for the timed ones
    (``applies``), labelled with ``name``."""
    cats = [(value, label, hatched_fill_symbol("", colour)) for value, colour, label in ZONE_APPLIES]
    return categorized_style("applies", cats, simple_labeling("name", 8.5, "#a50f15"))


#: The ``kind`` values of ``volumes.geojson`` with their colour, fill opacity and legend label, innermost first: the
#: flight geography green, the contingency volume amber, the ground-risk buffer a light purple, all translucent.
VOLUME_STYLES = (
    ("flight_geography", "#1a9641", 0.35, "flight geography (line + FTE + NSE)"),
    ("contingency_volume", "#fdae61", 0.25, "contingency volume (+ contingency distance)"),
    ("ground_risk_buffer", "#9e9ac8", 0.2, "ground-risk buffer (footprint of the iGRC)"),
)


def volumes_style() -> Style:
    """Operational volumes: one translucent fill per ``kind`` (the outline in the same colour); ``volumes.geojson``
    lists each route's ground-risk buffer first, so the flight geography is drawn on top (the polygons nest)."""
    cats = [(kind, label, fill_symbol("", colour, outline=colour, alpha=alpha)) for kind, colour, alpha, label in
            VOLUME_STYLES]  # fmt: skip
    return categorized_style("kind", cats)
