"""Colour ranges from the data: the stops of each layer's colour ramp, and the style of an output file as written,
with its range read from the file.

Stops (pure): [`linear_stops`][bvlos.export.colour_ranges.linear_stops] (0 to a round maximum in round steps, for
heights), [`range_stops`][bvlos.export.colour_ranges.range_stops] (round steps from the minimum to the maximum, for
terrain heights), [`geometric_stops`][bvlos.export.colour_ranges.geometric_stops] (halvings down from a maximum
rounded up to 2 significant digits, for values that fall off fast: link reliability, ground risk, population),
[`tower_count_stops`][bvlos.export.colour_ranges.tower_count_stops] (one class per count, or ranges past 8 classes),
[`decade_stops`][bvlos.export.colour_ranges.decade_stops] (powers of ten and the budget, for fatality rates),
[`diverging_stops`][bvlos.export.colour_ranges.diverging_stops] (round steps each side of a threshold, for the SINR),
[`quantile_stops`][bvlos.export.colour_ranges.quantile_stops] (classes of equal counts of the run's own values, for the
legs' lowest link reliability: the run decides what is poor, so a sample area at L ≈ 0.01 and a real one at
L ≈ 0.99 both show their poorest legs in red and their best in green).

Reading (the only file reads of the styles): [`layer_style`][bvlos.export.colour_ranges.layer_style] takes the largest
finite value of the band shown (rasterio, masked by nodata) or the distinct values of a GeoJSON property (``mission``,
``radio``, ``kind``, ``link_min``, ``height_m``, a front's ``rank``) and builds the layer's style of
[`bvlos.export.styles`][bvlos.export.styles]; [`present_layers`][bvlos.export.colour_ranges.present_layers] lists the
known outputs a folder holds. Each raster band read is loaded whole, as float64.
"""

from __future__ import annotations

import json
import math
from collections.abc import Sequence
from dataclasses import replace
from pathlib import Path
from typing import Any

import numpy as np
import rasterio

from bvlos.export.styles import (
    LAYERS,
    MASKS,
    NO_LINK_COLOUR,
    LayerInfo,
    Style,
    footprints_source_style,
    footprints_style,
    mask_style,
    pareto_style,
    points_style,
    pseudocolor_style,
    risk_rate_style,
    routes_style,
    rsrp_style,
    segments_style,
    sinr_style,
    towers_style,
    unit_label,
    volumes_style,
    zones_style,
)

EMPTY_MAX = {"risk": 1e-9, "population": 1.0}  # ramp top of a layer that is 0 everywhere


# ----------------------------------------------------------------------------------------------------------------
# Stops (pure)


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


def range_stops(vmin: float, vmax: float, count: int = 5) -> list[float]:
    """Multiples of a round step s (1, 2, 2.5 or 5 × 10^k) from the last at or below ``vmin`` to the first at or
    above ``vmax``, about ``count`` steps (for values that do not start at 0: terrain heights); two stops a step
    of 1 apart when ``vmax`` is not above ``vmin``."""
    if not vmax > vmin:
        low = math.floor(vmin)
        return [float(low), float(low + 1)]
    raw = (vmax - vmin) / count
    mag = 10.0 ** math.floor(math.log10(raw))
    step = next(f * mag for f in (1.0, 2.0, 2.5, 5.0, 10.0) if f * mag >= raw * (1 - 1e-9))
    first, last = math.floor(vmin / step + 1e-9), math.ceil(vmax / step - 1e-9)
    return [float(f"{i * step:.12g}") for i in range(first, max(last, first + 1) + 1)]


def geometric_stops(vmax: float, halvings: int = 5) -> list[float]:
    """0, then top/2^halvings ... top/2, top, with top = ``vmax`` > 0 rounded up to 2 significant digits.

    For values that fall off fast (link reliability ~ 1/d², ground risk): more colours at the low end.
    """
    top = _round_sig(vmax, 2, up=True)
    stops = [0.0] + [_round_sig(top / 2.0**k, 2) for k in range(halvings, 0, -1)] + [top]
    return sorted(set(stops))


def decade_stops(vmin: float, vmax: float, budget: float | None = None, decades: int = 6) -> list[float]:
    """Powers of ten from the decade of ``vmin`` (at most ``decades`` below the top) to the first at or above
    ``vmax``, for values spread over orders of magnitude (fatality rates); with a ``budget`` the budget is a stop
    and the top at least the decade above it, so that the classes above the budget show. ``vmin``, ``vmax`` > 0
    (the smallest and largest positive value), else a nominal decade below the top."""
    top = math.ceil(math.log10(vmax) - 1e-9) if vmax > 0 else (-9 if budget is None else math.floor(math.log10(budget)))
    if budget is not None:
        top = max(top, math.floor(math.log10(budget) + 1e-9) + 1)
    low = math.floor(math.log10(vmin) + 1e-9) if vmin > 0 else top - 1
    low = min(max(low, top - decades), top - 1)
    stops = [float(f"1e{e}") for e in range(low, top + 1)]
    if budget is not None:
        stops = [v for v in stops if not math.isclose(v, budget, rel_tol=1e-9)] + [float(budget)]
        stops = sorted(v for v in stops if v >= min(budget, stops[0]))
    return stops


def _round_step(raw: float) -> float:
    """The smallest round step (1, 2, 2.5 or 5 × 10^k) at least ``raw`` > 0."""
    mag = 10.0 ** math.floor(math.log10(raw))
    return next(f * mag for f in (1.0, 2.0, 2.5, 5.0, 10.0) if f * mag >= raw * (1 - 1e-9))


def diverging_stops(vmin: float, vmax: float, centre: float, steps: int = 3) -> list[float]:
    """``centre`` and ``steps`` stops on each side of it, a round step s (1, 2, 2.5 or 5 × 10^k, at least 1) apart:
    the smallest with which they reach both ``vmin`` and ``vmax``. For a value judged against a threshold (the
    SINR), which is then the middle of the ramp whatever the data. E.g. ``diverging_stops(-14.2, 3.5, -6)``: the
    values reach 8.2 below the centre and 9.5 above it, 9.5 / 3 = 3.17 rounds up to s = 5:
    ``[-21, -16, -11, -6, -1, 4, 9]``."""
    half = max(vmax - centre, centre - vmin, float(steps))
    step = _round_step(half / steps)
    return [float(f"{centre + k * step:.12g}") for k in range(-steps, steps + 1)]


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


def _to_digits(value: float, digits: int, how: str) -> float:
    """``value`` to ``digits`` significant digits: ``how`` "down" (never above it), "up" (never below) or "near"."""
    if value == 0 or not math.isfinite(value):
        return float(value)
    k = digits - 1 - math.floor(math.log10(abs(value)))
    scale = 10.0**k
    units = value * scale
    whole = math.floor(units) if how == "down" else math.ceil(units) if how == "up" else round(units)
    out = float(f"{whole / scale:.{digits}g}")
    if how == "down" and out > value:
        out = float(f"{(whole - 1) / scale:.{digits}g}")
    if how == "up" and out < value:
        out = float(f"{(whole + 1) / scale:.{digits}g}")
    return out


def quantile_stops(values: Sequence[float], classes: int = 5) -> list[float]:
    """Class breaks with about equal numbers of ``values`` in each class: the quantiles 0, 1/classes, ..., 1 of the
    finite values, the lowest rounded down and the highest up, the others to the nearest, at 3 significant digits
    or more until the breaks are distinct; repeated quantiles (many equal values) are one break.

    Every finite value lies in ``[stops[0], stops[-1]]``. One distinct value ``v > 0`` gives ``[0, v rounded up]``;
    none (or only 0) ``[0, 1]``. Examples: ``quantile_stops([0.1, 0.2, 0.3, 0.4, 0.5], 4) == [0.1, 0.2, 0.3, 0.4,
    0.5]``; ``quantile_stops([0.99912, 0.99957, 0.99981], 2) == [0.9991, 0.9996, 0.9999]`` (4 digits: 0.999, 1.0
    and 1.0 at 3 are not distinct).
    """
    v = np.asarray([x for x in values if x is not None and math.isfinite(x)], dtype=np.float64)
    if v.size == 0 or not (v.max() > 0 or v.min() < 0):
        return [0.0, 1.0]
    lo, hi = float(v.min()), float(v.max())
    if hi == lo:
        return [0.0, _to_digits(hi, 3, "up")] if hi > 0 else [_to_digits(lo, 3, "down"), 0.0]
    raw = sorted(set(np.quantile(v, np.linspace(0.0, 1.0, classes + 1)).tolist()))
    raw[0], raw[-1] = lo, hi
    for digits in range(3, 16):
        stops = [_to_digits(raw[0], digits, "down")]
        stops += [_to_digits(q, digits, "near") for q in raw[1:-1]]
        stops.append(_to_digits(raw[-1], digits, "up"))
        if all(b > a for a, b in zip(stops, stops[1:], strict=False)):
            return stops
    return raw  # pragma: no cover - 15 digits always separate distinct float64 quantiles


# ----------------------------------------------------------------------------------------------------------------
# Reading what the folder holds


def geojson_features(path: Path) -> list[dict[str, Any]]:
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


def _band_values(path: Path, band: int) -> np.ndarray:
    """The finite values of ``band`` (nodata masked), float64."""
    with rasterio.open(path) as src:
        if band > src.count:
            raise ValueError(f"{path.name} has {src.count} band(s); band {band} was asked for")
        data = src.read(band, masked=True).astype(np.float64)
    values = data.compressed()
    return values[np.isfinite(values)]


def _band_max(path: Path, band: int) -> float:
    """Largest finite value of ``band`` (0 when none is finite or positive)."""
    values = _band_values(path, band)
    return float(values.max()) if values.size else 0.0


def _band_count(path: Path) -> int:
    with rasterio.open(path) as src:
        return int(src.count)


def _terrain_style(path: Path, band: int) -> Style:
    """Heights AMSL on the terrain ramp in round steps from the lowest to the highest value of ``band``; 0 m (the
    sea) is ground, not a gap, so no value is transparent."""
    values = _band_values(path, band)
    lo, hi = (float(values.min()), float(values.max())) if values.size else (0.0, 0.0)
    return pseudocolor_style("terrain", band, range_stops(lo, hi), zero_transparent=False)


#: The tag of ``layers/risk_rate.tif`` that holds the budget, ``[risk] max_fatality_rate_per_hour`` (``none``).
BUDGET_TAG = "max_fatality_rate_per_hour"


def _risk_rate_style(path: Path, band: int) -> Style:
    """Fatality rates by decade from the band's smallest positive value to its largest, the budget (the file's
    [`BUDGET_TAG`][bvlos.export.colour_ranges.BUDGET_TAG]) a class break."""
    values = _band_values(path, band)
    positive = values[values > 0]
    with rasterio.open(path) as src:
        tag = src.tags().get(BUDGET_TAG, "none")
    try:
        budget: float | None = float(tag)
    except ValueError:
        budget = None
    if budget is not None and not (math.isfinite(budget) and budget > 0):
        budget = None
    lo, hi = (float(positive.min()), float(positive.max())) if positive.size else (0.0, 0.0)
    return risk_rate_style(band, decade_stops(lo, hi, budget), budget)


#: The tag of ``layers/sinr.tif`` that holds the SINR threshold the style is centred on, dB (``[radio.<RADIO>]
#: sinr_threshold_db`` of the towers' radio).
SINR_THRESHOLD_TAG = "sinr_threshold_db"
#: The centre of the SINR ramp when the file has no readable threshold tag, dB (LTE / NR Q_in).
DEFAULT_SINR_THRESHOLD_DB = -6.0
#: The RSRP ramp of a band with no value (no cube with a tower at that level), dBm.
EMPTY_RSRP_DBM = (-120.0, -60.0)


def _sinr_style(path: Path, band: int) -> Style:
    """The median SINR on a diverging ramp centred on the file's threshold
    ([`SINR_THRESHOLD_TAG`][bvlos.export.colour_ranges.SINR_THRESHOLD_TAG]), reaching the band's lowest and highest
    values."""
    values = _band_values(path, band)
    with rasterio.open(path) as src:
        tag = src.tags().get(SINR_THRESHOLD_TAG, "")
    try:
        threshold = float(tag)
    except ValueError:
        threshold = DEFAULT_SINR_THRESHOLD_DB
    if not math.isfinite(threshold):
        threshold = DEFAULT_SINR_THRESHOLD_DB
    lo, hi = (float(values.min()), float(values.max())) if values.size else (threshold, threshold)
    return sinr_style(band, diverging_stops(lo, hi, threshold), threshold)


def _rsrp_style(path: Path, band: int) -> Style:
    """The received power in round steps from the band's lowest to its highest value."""
    values = _band_values(path, band)
    lo, hi = (float(values.min()), float(values.max())) if values.size else EMPTY_RSRP_DBM
    return rsrp_style(band, range_stops(lo, hi))


def layer_style(
    out_dir: Path, info: LayerInfo, *, level: int, cell_size: float, mission_names: Sequence[str] | None = None
) -> Style:
    """The style of one output layer present in ``out_dir``, with its range taken from the data.

    Multi-band rasters show band ``level`` (clamped to the file's band count); single-band ones band 1.
    """
    path = out_dir / info.path
    if info.is_raster:
        return _raster_style(path, info, level=level, cell_size=cell_size)
    return _vector_style(path, info, cell_size=cell_size, mission_names=mission_names)


def _raster_style(path: Path, info: LayerInfo, *, level: int, cell_size: float) -> Style:
    """[`layer_style`][bvlos.export.colour_ranges.layer_style] of a raster layer."""
    band = min(level, _band_count(path)) if info.per_level else 1
    altitude = f" at {band * cell_size:g} m (level {band})" if info.per_level else ""
    if info.key in MASKS:
        return mask_style(info.key, band, suffix=altitude)
    if info.key == "terrain":
        return _terrain_style(path, band)
    if info.key == "risk_rate":
        return _risk_rate_style(path, band)
    if info.key == "sinr":
        return _sinr_style(path, band)
    if info.key == "rsrp":
        return _rsrp_style(path, band)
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


def _vector_style(path: Path, info: LayerInfo, *, cell_size: float, mission_names: Sequence[str] | None) -> Style:
    """[`layer_style`][bvlos.export.colour_ranges.layer_style] of a GeoJSON layer."""
    features = geojson_features(path)
    if info.key == "routes":
        return routes_style(list(mission_names) if mission_names is not None else _distinct(features, "mission"))
    if info.key == "towers":
        return towers_style(sorted(_distinct(features, "radio")))
    if info.key == "points":
        kinds = ["start", "goal", "handover"]
        return points_style(kinds + [k for k in _distinct(features, "kind") if k not in kinds])
    if info.key == "segments":
        return segments_style(quantile_stops([float(v) for v in _distinct(features, "link_min")]))
    if info.key == "pareto":
        return pareto_style([(str(f["properties"]["rank"]), _front_label(f["properties"])) for f in features])
    if info.key == "zones":
        return zones_style()
    if info.key == "volumes":
        return volumes_style()
    if info.key == "obstacle_footprints":
        sources = [str(v) for v in _distinct(features, "height_source") if v is not None]
        if sources:  # how sure each height is; the raster layers/obstacles.tif shows the heights
            return footprints_source_style(sources)
        heights = [float(v) for v in _distinct(features, "height_m")]
        top = max((v for v in heights if math.isfinite(v)), default=0.0)
        return footprints_style(linear_stops(top if top > 0 else cell_size))
    raise ValueError(f"no style for layer {info.key!r}")


def _front_label(props: dict[str, Any]) -> str:
    """The legend label of a route of a Pareto front: its rank and four factors."""
    link = props.get("link_reliability", props.get("flown_link_reliability"))
    parts = [f"{props['rank']}: {float(props['expected_fatalities']):.2g} expected fatalities"]
    if link is not None:
        parts.append(f"link {float(link):.4g}")
    parts += [f"{props['handovers']} handover(s)", f"{float(props['length_m']):.0f} m"]
    return ", ".join(parts)


def present_layers(out_dir: Path) -> list[LayerInfo]:
    """The known output layers whose files exist in ``out_dir``, in layers-panel order; a path with ``*`` gives one
    layer per file it matches, in name order; a raster whose ``.tif`` is not there and whose ``.vrt`` is (a tiled
    run, [`bvlos.export.tiles`][bvlos.export.tiles]) is that VRT."""
    out_dir = Path(out_dir)
    found = []
    for info in LAYERS:
        vrt = info.path[: -len(".tif")] + ".vrt" if info.path.endswith(".tif") else None
        if "*" in info.path:
            found += [replace(info, path=p.relative_to(out_dir).as_posix()) for p in sorted(out_dir.glob(info.path))]
        elif (out_dir / info.path).is_file():
            found.append(info)
        elif vrt is not None and (out_dir / vrt).is_file():
            found.append(replace(info, path=vrt))
    return found
