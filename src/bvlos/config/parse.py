"""Parse and validate an area file (a parsed TOML document) into [`bvlos.config.area.Area`][bvlos.config.area.Area].

Every key is checked and every problem collected before one [`InputError`][bvlos.errors.InputError] is
raised; unknown keys are errors. Relative paths resolve against the area file's folder. One function
per TOML section.
"""

from __future__ import annotations

import datetime as dt
import logging
import math
import os
from dataclasses import fields, replace
from pathlib import Path
from typing import Any

from pyproj import CRS
from pyproj.exceptions import CRSError

from bvlos.config.area import (
    DEFAULT_MAX_TOWERS,
    NAME_RE,
    OSM,
    OVERPASS,
    Area,
    LinkSettings,
    Mission,
    ObstacleOptions,
    PopulationOptions,
    Sources,
    TowerOptions,
    control_character,
)
from bvlos.config.departure import departure_time
from bvlos.config.drones import DRONE_PRESETS, Drone
from bvlos.config.flight import FLIGHT_COSTS, FLIGHT_KEYS, Flight, flight_from_dict
from bvlos.config.parameters import (
    ENVIRONMENTS,
    NOT_3GPP_KEYS,
    RADIO_PREFERENCE,
    RADIO_PROFILES,
    ROOFTOP_MAST_M,
    SCENARIO_OF_ENVIRONMENT,
    SCENARIOS,
    DroneProfile,
    Handover,
    Objective,
    PhysicalLink,
    RadioProfile,
)
from bvlos.config.risk import (
    CRITICAL_AREA_CHOICES,
    FATALITY_MODELS,
    RISK_MODELS,
    RiskSettings,
)
from bvlos.config.rules import CellFilter, ZoneRules
from bvlos.config.search import SEARCH_KEYS, SearchSettings, search_from_dict, search_problems
from bvlos.config.terrain import DemSource, TerrainSettings, terrain_from_dict
from bvlos.config.utm import UTM_KEYS, UtmSettings, utm_from_dict, utm_problems
from bvlos.errors import InputError, ProblemsError
from bvlos.grid import Grid, crs_problems

_KEYS: dict[str, set[str]] = {
    "": {
        "obstacles",
        "towers",
        "population",
        "no_fly",
        "name",
        "crs",
        "bounds",
        "bbox",
        "cell_size_m",
        "ceiling_m",
        "clearance_m",
        "sources",
        "link",
        "radio",
        "handover",
        "objective",
        "drone",
        "risk",
        "flight",
        "terrain",
        "utm",
        "search",
        "missions",
    },
    "sources": {"buildings", "no_fly", "no_fly_osm", "towers", "population", "cache_folder", "attribution"},
    "sources.attribution": {"buildings", "towers", "no_fly", "population", "terrain"},
    "obstacles": {"osm_obstacles", "line_buffer_m", "node_buffer_m", "partial_ways"},
    "towers": {"radio", "mcc", "net", "min_samples", "updated_after", "cluster_radius_m"},
    "population": {"band", "column", "dasymetric", "fallback_all_buildings", "m2_per_resident"},
    "no_fly": {"block", "allow", "ceiling_m", "kind_column", "unknown", "osm_buffers", "start_column", "end_column"},
    "link": {"model", "environment", "rooftop_mast_m", *(f.name for f in fields(PhysicalLink))},
    "handover": {f.name for f in fields(Handover)},
    "radio": {"preference", "default", *RADIO_PROFILES},
    "radio_profile": {f.name for f in fields(RadioProfile)},
    "objective": {"ground_safeness", "link_reliability", "handover", "distance_per_km", "climb_per_100m"},
    "flight": set(FLIGHT_KEYS),
    "drone": {"preset", "sheltering", *(f.name for f in fields(Drone))},
    "risk": {f.name for f in fields(RiskSettings)},
    "missions": {"name", "start", "goal", "start_on_roof", "goal_on_roof", "departure", "priority"},
    "terrain": {"dem", "geoid_grids"},
    "utm": set(UTM_KEYS),
    "search": set(SEARCH_KEYS),
    "terrain.dem": {f.name for f in fields(DemSource)},
}

log = logging.getLogger(__name__)


#: Problems listed in one error message; the rest are counted ("and N more problem(s)").
MAX_PROBLEMS = 10


class _Problems:
    """Collects every problem of one file, then raises once (the first [`MAX_PROBLEMS`][bvlos.config.parse.MAX_PROBLEMS]
    listed)."""

    def __init__(self, source: str) -> None:
        self.source = source
        self.items: list[str] = []

    def add(self, key: str, text: str, context: str = "") -> None:
        where = f"key '{key}'{context}" if key else context.strip()
        self.items.append(f"{where}: {text}" if where else text)

    def raise_if_any(self) -> None:
        if self.items:
            more = len(self.items) - MAX_PROBLEMS
            tail = f"; and {more:,} more problem(s)" if more > 0 else ""
            raise InputError(f"{self.source}: " + "; ".join(self.items[:MAX_PROBLEMS]) + tail)


def _number(
    p: _Problems,
    table: dict[str, Any],
    key: str,
    label: str,
    default: float | None,
    *,
    positive: bool = False,
    low: float | None = None,
    high: float | None = None,
) -> float | None:
    value = table.get(key, default)
    if value is None:
        return None
    if isinstance(value, bool) or not isinstance(value, int | float) or not math.isfinite(value):
        p.add(label, f"{value!r} is not a number")
        return None
    if positive and value <= 0:
        p.add(label, f"{value} must be greater than 0")
        return None
    if (low is not None and value < low) or (high is not None and value > high):
        p.add(label, f"{value} must lie in [{low}, {high}]")
        return None
    return float(value)


def _numbers(p: _Problems, value: Any, label: str, count: int, context: str = "") -> tuple[float, ...] | None:
    if (
        not isinstance(value, list)
        or len(value) != count
        or not all(isinstance(v, int | float) and not isinstance(v, bool) and math.isfinite(v) for v in value)
    ):
        p.add(label, f"{value!r} must be a list of {count} numbers", context)
        return None
    return tuple(float(v) for v in value)


def normalised(path: Path) -> Path:
    """``path`` without ``..`` and ``.`` parts (as messages show it), when that names the same file: lexical
    normalising is wrong only after a symbolic link, where ``path`` is kept as it is."""
    norm = Path(os.path.normpath(path))
    if norm == path:
        return path
    try:
        same = os.path.samefile(norm, path)
    except OSError:  # one of them does not exist: the same when neither does
        same = not norm.exists() and not path.exists()
    return norm if same else path


def _path(p: _Problems, base: Path, value: Any, label: str) -> Path | None:
    if not isinstance(value, str) or not value:
        p.add(label, f"{value!r} must be a file path")
        return None
    path = Path(value).expanduser()
    path = normalised(path if path.is_absolute() else (base / path))
    if path.is_dir():
        p.add(label, f"{path} is a directory, not a file; name the file inside it")
        return None
    if not path.is_file():
        p.add(label, f"file {path} does not exist")
        return None
    return path


def _paths(p: _Problems, base: Path, value: Any, label: str) -> tuple[Path, ...]:
    values = [value] if isinstance(value, str) else value
    if not isinstance(values, list):
        p.add(label, f"{value!r} must be a file path or a list of them")
        return ()
    found = [_path(p, base, v, f"{label}[{i}]") for i, v in enumerate(values)]
    return tuple(f for f in found if f is not None)


def _unknown(p: _Problems, table: dict[str, Any], section: str, label: str) -> None:
    unknown = set(table) - _KEYS[section]
    listed = sorted(unknown)[: MAX_PROBLEMS // 2] if len(unknown) > MAX_PROBLEMS else sorted(unknown)
    for key in listed:
        p.add(f"{label}.{key}" if label else key, f"unknown key (expected one of {', '.join(sorted(_KEYS[section]))})")
    if len(unknown) > len(listed):
        where = f"[{label}]" if label else "the top level"
        p.add("", f"and {len(unknown) - len(listed):,} more unknown key(s) in {where}")


def _table(p: _Problems, data: dict[str, Any], key: str) -> dict[str, Any]:
    value = data.get(key, {})
    if not isinstance(value, dict):
        p.add(key, "must be a table")
        return {}
    _unknown(p, value, key, key)
    return value


def _bool(p: _Problems, table: dict[str, Any], key: str, label: str, default: bool) -> bool:
    value = table.get(key, default)
    if not isinstance(value, bool):
        p.add(label, f"{value!r} must be true or false")
        return default
    return value


def _source(p: _Problems, base: Path, value: Any, label: str, names: tuple[str, ...]) -> Path | str | None:
    """A file path, or one of ``names`` (``"osm"``, ``"overpass"``)."""
    if isinstance(value, str) and value in names:
        return value
    return _path(p, base, value, label)


def _attribution(p: _Problems, value: Any) -> tuple[tuple[str, str], ...]:
    """``[sources.attribution]``: kind -> one credit line (a non-empty string)."""
    if not isinstance(value, dict):
        example = 'population = "© Holder (CC BY 4.0)"'
        p.add("sources.attribution", f"{value!r} must be a table of credit lines, e.g. {example}")
        return ()
    _unknown(p, value, "sources.attribution", "sources.attribution")
    out = []
    for kind in sorted(value):
        text = value[kind]
        if not isinstance(text, str) or not text.strip() or "\n" in text:
            p.add(f"sources.attribution.{kind}", f"{text!r} must be one line of text: the licence and holder")
        elif kind in _KEYS["sources.attribution"]:
            out.append((kind, text.strip()))
    return tuple(out)


def _sources(p: _Problems, base: Path, t: dict[str, Any]) -> Sources:
    raw_towers = t.get("towers", [])
    raw_towers = [raw_towers] if isinstance(raw_towers, str) else raw_towers
    towers: list[Path | str] = []
    if not raw_towers:
        p.add("sources.towers", "is required: a list of OpenCelliD CSV files, OSM files or 'osm'")
    elif not isinstance(raw_towers, list):
        p.add("sources.towers", f"{raw_towers!r} must be a list of files or 'osm'")
    else:
        for i, v in enumerate(raw_towers):
            found = _source(p, base, v, f"sources.towers[{i}]", (OSM,))
            if found is not None:
                towers.append(found)
    buildings = _source(p, base, t["buildings"], "sources.buildings", (OVERPASS,)) if "buildings" in t else None
    no_fly_osm: Path | str | None = None
    raw = t.get("no_fly_osm", False)
    if raw is True:
        no_fly_osm = OSM
    elif raw is not False:
        no_fly_osm = _path(p, base, raw, "sources.no_fly_osm")
    population = _source(p, base, t["population"], "sources.population", (OSM,)) if "population" in t else None
    cache = t.get("cache_folder", "build/cache")
    if not isinstance(cache, str) or not cache:
        p.add("sources.cache_folder", f"{cache!r} must be a folder path")
        cache = "build/cache"
    cache_path = Path(cache).expanduser()
    return Sources(
        attribution=_attribution(p, t.get("attribution", {})),
        towers=tuple(towers),
        buildings=buildings,
        no_fly=_paths(p, base, t.get("no_fly", []), "sources.no_fly"),
        no_fly_osm=no_fly_osm,
        population=population,
        cache_folder=cache_path if cache_path.is_absolute() else base / cache_path,
    )


def _obstacles(p: _Problems, t: dict[str, Any]) -> ObstacleOptions:
    d = ObstacleOptions()
    return ObstacleOptions(
        osm_obstacles=_bool(p, t, "osm_obstacles", "obstacles.osm_obstacles", d.osm_obstacles),
        line_buffer_m=_number(p, t, "line_buffer_m", "obstacles.line_buffer_m", d.line_buffer_m, positive=True)
        or d.line_buffer_m,
        node_buffer_m=_number(p, t, "node_buffer_m", "obstacles.node_buffer_m", d.node_buffer_m, positive=True)
        or d.node_buffer_m,
        partial_ways=_bool(p, t, "partial_ways", "obstacles.partial_ways", d.partial_ways),
    )


def _towers(p: _Problems, t: dict[str, Any]) -> TowerOptions:
    radius = _number(p, t, "cluster_radius_m", "towers.cluster_radius_m", 0.0, low=0.0, high=math.inf)
    day = t.get("updated_after")
    if isinstance(day, dt.datetime):
        day = day.date()
    try:
        flt = CellFilter(
            radio=_list(t.get("radio", [])),
            mcc=_list(t.get("mcc", [])),
            net=_list(t.get("net", [])),
            min_samples=t.get("min_samples", 0),
            updated_after=day,
        )
    except InputError as exc:
        p.add("towers", str(exc))
        flt = CellFilter()
    return TowerOptions(filter=flt, cluster_radius_m=radius or 0.0)


def _list(value: Any) -> list[Any]:
    return value if isinstance(value, list) else [value]


def _population(p: _Problems, t: dict[str, Any]) -> PopulationOptions:
    d = PopulationOptions()
    band = t.get("band", d.band)
    if isinstance(band, bool) or not isinstance(band, int) or band < 1:
        p.add("population.band", f"{band!r} must be a band number from 1")
        band = d.band
    column = t.get("column", d.column)
    if not isinstance(column, str) or not column:
        p.add("population.column", f"{column!r} must be a column name")
        column = d.column
    m2 = _number(p, t, "m2_per_resident", "population.m2_per_resident", d.m2_per_resident, positive=True)
    return PopulationOptions(
        band=band,
        column=column,
        dasymetric=_bool(p, t, "dasymetric", "population.dasymetric", d.dasymetric),
        fallback_all_buildings=_bool(
            p, t, "fallback_all_buildings", "population.fallback_all_buildings", d.fallback_all_buildings
        ),
        m2_per_resident=m2 or d.m2_per_resident,
    )


_LINK_FIELD_TYPES = {f.name: str(f.type) for f in fields(PhysicalLink)}


def _is_number(value: Any) -> bool:
    return isinstance(value, int | float) and not isinstance(value, bool)


def _link_value_problem(key: str, value: Any) -> str | None:
    """What is wrong with the type of one physical-model key of ``[link]``, or None."""
    kind = _LINK_FIELD_TYPES.get(key, "")
    optional = "None" in kind
    if kind.startswith("tuple"):
        ok = isinstance(value, list) and all(_is_number(v) for v in value)
        return None if ok or (optional and value is None) else f"{value!r} must be a list of numbers"
    if kind.startswith(("float", "int")):
        if key == "max_towers" and value is None:
            return None
        return None if _is_number(value) else f"{value!r} must be a number, not {type(value).__name__}"
    if kind.startswith("str"):
        return None if isinstance(value, str) else f"{value!r} must be a string"
    return None


def _link_model_problems(p: _Problems, exc: ProblemsError) -> None:
    """Each problem [`PhysicalLink`][bvlos.config.parameters.PhysicalLink] reports under the ``[link]`` key of its field
    (``link.max_towers``), by
    the problem's ``key``; one of no field under ``link``."""
    for problem in exc.problems:
        p.add(f"link.{problem.key}" if problem.key in _LINK_FIELD_TYPES else "link", problem.text)


def _threegpp_defaults(p: _Problems, t: dict[str, Any], environment: str) -> dict[str, Any]:
    """The [`PhysicalLink`][bvlos.config.parameters.PhysicalLink] keywords of ``model = "3gpp"`` before the area
    file's own keys: the scenario (by default the environment's) and its defaults; keys that do not apply refused."""
    scenario = t.get("scenario", SCENARIO_OF_ENVIRONMENT.get(environment, "UMa-AV"))
    if scenario not in SCENARIOS:
        p.add("link.scenario", f"{scenario!r} is not one of {', '.join(SCENARIOS)}")
        scenario = "UMa-AV"
    for key in sorted(set(t) & set(NOT_3GPP_KEYS)):
        p.add(
            f"link.{key}", f'{key} does not apply to model = "3gpp" (its channel and antennas are 3GPP\'s): remove it'
        )
    defaults = PhysicalLink.threegpp(scenario, environment)
    return {f.name: getattr(defaults, f.name) for f in fields(PhysicalLink)}


def _model_defaults(
    p: _Problems, t: dict[str, Any], model: str, environment: str, keys: list[str]
) -> tuple[dict[str, Any], list[str]]:
    """The [`PhysicalLink`][bvlos.config.parameters.PhysicalLink] keywords before the area file's own keys, and the
    keys of ``[link]`` to read into them, for ``model = "physical"`` or ``"3gpp"``."""
    if model != "3gpp":
        return {"environment": environment, "max_towers": DEFAULT_MAX_TOWERS}, keys
    kwargs = {**_threegpp_defaults(p, t, environment), "max_towers": DEFAULT_MAX_TOWERS}
    return kwargs, [k for k in keys if k != "scenario" and k not in NOT_3GPP_KEYS]


def _link(p: _Problems, t: dict[str, Any], radio_t: dict[str, Any], environment: str) -> LinkSettings:
    model = t.get("model", "paper")
    if model not in ("paper", "physical", "3gpp"):
        p.add("link.model", f"{model!r} must be 'paper', 'physical' or '3gpp'")
        return LinkSettings()
    physical_keys = sorted(set(t) - {"model", "environment"})
    if model == "paper":
        if physical_keys or radio_t:
            keys = ", ".join([f"link.{k}" for k in physical_keys] + ["[radio]"] * bool(radio_t))
            p.add("link.model", f'{keys} apply to the physical model only: set model = "physical" or remove them')
        return LinkSettings()
    if t.get("reliability") == "sinr":
        p.add(
            "link.reliability",
            'reliability = "sinr" was replaced by model = "3gpp" (the TR 36.777 aerial channel with the '
            'interference of every co-channel tower): set model = "3gpp" and remove reliability',
        )
        return LinkSettings()
    kwargs, physical_keys = _model_defaults(p, t, model, environment, physical_keys)
    fit_s = t.get("s_curve") == "fit"
    fit_itu = t.get("itu_buildings") == "fit"
    for key in physical_keys:
        value = t[key]
        if key == "rooftop_mast_m" or (key in ("s_curve", "itu_buildings") and value == "fit"):
            continue
        if key == "max_towers" and value in ("all", 0):
            value = None
        problem = _link_value_problem(key, value)
        if problem:
            p.add(f"link.{key}", problem)
            continue
        kwargs[key] = tuple(value) if isinstance(value, list) else value
    mast = _number(p, t, "rooftop_mast_m", "link.rooftop_mast_m", ROOFTOP_MAST_M, low=0.0, high=math.inf)
    physical: PhysicalLink | None = None
    try:
        physical = PhysicalLink(**kwargs)
    except ProblemsError as exc:
        _link_model_problems(p, exc)
    except (TypeError, ValueError) as exc:
        p.add("link", str(exc))
    profiles = dict(RADIO_PROFILES)
    for radio in sorted(set(radio_t) & set(RADIO_PROFILES)):
        sub = radio_t[radio]
        if not isinstance(sub, dict):
            p.add(f"radio.{radio}", "must be a table of transmitter parameters")
            continue
        _unknown(p, sub, "radio_profile", f"radio.{radio}")
        values = {k: _number(p, sub, k, f"radio.{radio}.{k}", None) for k in sub if k in _KEYS["radio_profile"]}
        profiles[radio] = replace(profiles[radio], **{k: v for k, v in values.items() if v is not None})
    preference = radio_t.get("preference", list(RADIO_PREFERENCE))
    if not isinstance(preference, list) or not set(preference) <= set(RADIO_PROFILES):
        p.add("radio.preference", f"{preference!r} must be a list of {', '.join(RADIO_PROFILES)}")
        preference = list(RADIO_PREFERENCE)
    default = radio_t.get("default", "LTE")
    if default not in RADIO_PROFILES:
        p.add("radio.default", f"{default!r} is not one of {', '.join(RADIO_PROFILES)}")
        default = "LTE"
    return LinkSettings(
        model="physical", physical=physical, fit_s_curve=fit_s, fit_itu=fit_itu, rooftop_mast_m=mast or 0.0,
        profiles=profiles, preference=tuple(preference), default_radio=default,
    )  # fmt: skip


def _handover(p: _Problems, t: dict[str, Any]) -> Handover:
    d = Handover()
    kwargs: dict[str, Any] = {}
    for key, bounds in (("success", (0.0, 1.0)), ("p_max", (0.0, 1.0)), ("hysteresis_db", (-math.inf, math.inf))):
        value = _number(p, t, key, f"handover.{key}", getattr(d, key), low=bounds[0], high=bounds[1])
        if value is None:
            return d
        kwargs[key] = value
    scale = _number(p, t, "scale_db", "handover.scale_db", d.scale_db, positive=True)
    if scale is None:
        return d
    kwargs["scale_db"] = scale
    kwargs["model"] = t.get("model", d.model)
    try:
        return Handover(**kwargs)
    except (InputError, TypeError, ValueError) as exc:
        p.add("handover", str(exc))
        return Handover()


def _grid(p: _Problems, data: dict[str, Any]) -> tuple[Grid | None, float | None]:
    """The box (``crs``, ``bounds`` or ``bbox``, ``cell_size_m``, ``ceiling_m``) and ``clearance_m``."""
    crs: CRS | None = None
    if "crs" in data:
        try:
            crs = CRS.from_user_input(data["crs"])
        except (CRSError, TypeError) as exc:
            p.add("crs", f"{data['crs']!r} is not a CRS pyproj knows ({exc}); use e.g. 'EPSG:3067'")
    cell = _number(p, data, "cell_size_m", "cell_size_m", None, positive=True)
    if "cell_size_m" not in data:
        p.add("cell_size_m", "is required (the side of a cube, metres)")
    ceiling = _number(p, data, "ceiling_m", "ceiling_m", 120.0, positive=True)
    clearance = _number(p, data, "clearance_m", "clearance_m", 0.0, low=0.0, high=math.inf)

    grid: Grid | None = None
    if ("bounds" in data) == ("bbox" in data):
        p.add("bounds", "give exactly one of 'bounds' (in crs) or 'bbox' (WGS 84 west, south, east, north)")
    elif cell is not None and ceiling is not None:
        grid = _box(p, data, crs, cell, ceiling)
    if grid is not None and clearance is not None and clearance > (grid.levels - 0.5) * grid.cell_size:
        p.add(
            "clearance_m",
            f"{clearance:g} m blocks every cube: it is added to every obstacle top and to the bare ground, and the "
            f"top level's cube starts at {(grid.levels - 0.5) * grid.cell_size:g} m; give a clearance below that",
        )
    if grid is not None:
        problems = crs_problems(grid.crs, grid.bounds, grid.cell_size)
        box_key = "bounds" if "bounds" in data else "bbox"
        for problem in problems:
            p.add("crs" if problem.key == "crs" else box_key, problem.text)
        if problems:
            grid = None
    return grid, clearance


def _cruise_band(p: _Problems, grid: Grid, flight: Flight) -> None:
    """Some level z (z·ℓ, z = 1..h) must lie within [``min_altitude_m``, h·ℓ − ``ceiling_margin_m``]: otherwise no
    cube can be cruised through, and the planner would only find it out mission by mission, in other words."""
    top = grid.levels * grid.cell_size
    highest = min(grid.levels, math.floor((top - flight.ceiling_margin_m) / grid.cell_size + 1e-9))
    lowest = max(1, math.ceil(flight.min_altitude_m / grid.cell_size - 1e-9))
    if lowest <= highest:
        return
    margin = f" less [flight] ceiling_margin_m = {flight.ceiling_margin_m:g} m" if flight.ceiling_margin_m else ""
    p.add(
        "ceiling_m",
        f"the cruise band is empty: the ceiling {top:g} m (ceiling_m, in whole {grid.cell_size:g} m levels){margin} "
        f"is below [flight] min_altitude_m = {flight.min_altitude_m:g} m (the flight preset's when not given); "
        "raise ceiling_m or lower min_altitude_m",
    )


def _box(p: _Problems, data: dict[str, Any], crs: CRS | None, cell: float, ceiling: float) -> Grid | None:
    """The grid of the file's ``bounds`` (in ``crs``) or ``bbox`` (WGS 84), or None when they are wrong."""
    key = "bounds" if "bounds" in data else "bbox"
    try:
        values = _numbers(p, data[key], key, 4)
        if values is None:
            return None
        if key == "bounds":
            if crs is None:
                p.add("crs", "is required with 'bounds' (bounds are in crs); or give a WGS 84 'bbox'")
                return None
            return Grid.from_bounds(values, crs, cell, ceiling)
        w, s, e, n = values
        if not (-180 <= w < e <= 180 and -90 <= s < n <= 90):
            p.add("bbox", f"{list(values)} must be [west, south, east, north] in degrees, west < east, south < north")
            return None
        return Grid.from_bbox(values, cell, ceiling, crs)
    except InputError as exc:
        p.add(key, str(exc))
        return None


def _objective(p: _Problems, t: dict[str, Any], flight: Flight) -> Objective:
    """``[objective]``: the weight of each factor in the edge weight, and the flight costs (their
    defaults from the ``[flight]`` preset)."""
    distance, climb = FLIGHT_COSTS[flight.preset]
    defaults = {"ground_safeness": 1.0, "link_reliability": 1.0, "handover": 1.0,
                "distance_per_km": distance, "climb_per_100m": climb}  # fmt: skip
    weights = {k: _number(p, t, k, f"objective.{k}", d, low=0.0, high=math.inf) for k, d in defaults.items()}
    return Objective(**{k: defaults[k] if v is None else v for k, v in weights.items()})


def _flight(p: _Problems, t: dict[str, Any]) -> Flight:
    """``[flight]``: the preset and its overrides ([model §9][model-flight])."""
    try:
        return flight_from_dict(t)
    except ProblemsError as exc:
        p.add("flight", "; ".join(problem.text for problem in exc.problems))
    except TypeError as exc:
        p.add("flight", str(exc))
    return Flight()


#: ``[drone]`` keys that are numbers (the rest: ``preset``, ``name``, ``kind``, ``parachute``, ``sheltering``).
_DRONE_NUMBERS = tuple(f.name for f in fields(Drone) if f.name not in ("name", "kind", "parachute"))


def _drone(p: _Problems, t: dict[str, Any]) -> tuple[Drone, DroneProfile]:
    """``[drone]``: a preset (``"paper"``, the worked example of [model §8][model-examples], by default) with any field
    overridden, and its view for the paper's ground-risk model (with ``sheltering``).

    ``max_speed_mps`` left out is the preset's, raised to ``cruise_speed_mps`` when that is faster. The
    take-off and landing speeds and the endurance of the flight checks are the file's, else the named preset's,
    else [`DroneProfile`][bvlos.config.parameters.DroneProfile]'s (endurance not checked).
    """
    preset = t.get("preset", "paper")
    if not isinstance(preset, str) or preset not in DRONE_PRESETS:
        p.add("drone.preset", f"{preset!r} is not one of {', '.join(map(repr, DRONE_PRESETS))}")
        preset = "paper"
    base = DRONE_PRESETS[preset]
    changes: dict[str, Any] = {}
    for key in _DRONE_NUMBERS:
        if key in t:
            value = _number(p, t, key, f"drone.{key}", None, positive=True)
            if value is not None:
                changes[key] = value
    for key in ("name", "kind"):
        if key in t:
            if isinstance(t[key], str) and t[key]:
                changes[key] = t[key]
            else:
                p.add(f"drone.{key}", f"{t[key]!r} must be a non-empty string")
    if "parachute" in t:
        changes["parachute"] = _bool(p, t, "parachute", "drone.parachute", base.parachute)
    if "max_speed_mps" not in changes and changes.get("cruise_speed_mps", 0.0) > base.max_speed_mps:
        changes["max_speed_mps"] = changes["cruise_speed_mps"]
    sheltering = _number(p, t, "sheltering", "drone.sheltering", 0.5, positive=True, high=1.0)
    try:
        aircraft = replace(base, **changes)
    except InputError as exc:
        p.add("drone", str(exc))
        aircraft = base
    profile = aircraft.to_profile(sheltering=0.5 if sheltering is None else sheltering)
    named, d = "preset" in t, DroneProfile()
    flight = {
        k: getattr(aircraft if named or k in changes else d, k)
        for k in ("climb_speed_mps", "descent_speed_mps", "endurance_min")
    }
    return aircraft, replace(profile, **flight)


def _risk(p: _Problems, data: dict[str, Any], aircraft: Drone) -> RiskSettings | None:
    """``[risk]``: None when the file has none (the paper preset, no budget)."""
    if "risk" not in data:
        return None
    t = _table(p, data, "risk")
    d = RiskSettings()
    kwargs: dict[str, Any] = {}
    choices_of = {"model": RISK_MODELS, "critical_area": CRITICAL_AREA_CHOICES, "fatality": FATALITY_MODELS}
    for key, choices in choices_of.items():
        value = t.get(key, getattr(d, key))
        if value not in choices:
            p.add(f"risk.{key}", f"{value!r} is not one of {', '.join(map(repr, choices))}")
        else:
            kwargs[key] = value
    for key, low, high in (
        ("wind_speed_mps", 0.0, math.inf),
        ("wind_from_deg", -math.inf, math.inf),
        ("heading_deg", -math.inf, math.inf),
        ("heading_spread_deg", 0.0, 180.0),
        ("sheltering_radius_m", 0.0, math.inf),
    ):
        if key in t:
            value = _number(p, t, key, f"risk.{key}", None, low=low, high=high)
            if value is not None:
                kwargs[key] = value
    budget = t.get("max_fatality_rate_per_hour", d.max_fatality_rate_per_hour)
    if budget is False:
        kwargs["max_fatality_rate_per_hour"] = None
    else:
        value = _number(p, t, "max_fatality_rate_per_hour", "risk.max_fatality_rate_per_hour", budget, positive=True)
        if value is not None:
            kwargs["max_fatality_rate_per_hour"] = value
    if "max_igrc" in t:
        cls = t["max_igrc"]
        if isinstance(cls, bool) or not isinstance(cls, int) or not 1 <= cls <= 10:
            p.add("risk.max_igrc", f"{cls!r} must be a whole number from 1 to 10 (SORA 2.5 Table 2)")
        else:
            kwargs["max_igrc"] = cls
    model = kwargs.get("model", d.model)
    if model == "glide" and aircraft.glide_ratio is None:
        p.add("risk.model", "'glide' needs a glide ratio: set drone.glide_ratio (or a fixed-wing preset)")
    if model == "parachute" and not aircraft.parachute:
        p.add("risk.model", "'parachute' needs drone.parachute = true and drone.parachute_descent_speed_mps")
    try:
        return RiskSettings(**kwargs)
    except InputError as exc:
        p.add("risk", str(exc))
        return d


def _terrain(p: _Problems, data: dict[str, Any], base: Path, flight_t: dict[str, Any]) -> TerrainSettings | None:
    """``[terrain]``: None when the file has none (flat ground); it needs the operational flight preset."""
    if "terrain" not in data:
        return None
    t = _table(p, data, "terrain")
    if flight_t.get("preset", "paper") == "paper":
        p.add(
            "terrain",
            "needs the operational flight preset (the paper's model is flat ground): "
            'set [flight] preset = "operational" or remove [terrain]',
        )
    dems = t.get("dem", [])
    for i, dem in enumerate(dems if isinstance(dems, list) else []):
        if isinstance(dem, dict):
            _unknown(p, dem, "terrain.dem", f"terrain.dem[{i}]")
    try:
        return terrain_from_dict(t, base)
    except ProblemsError as exc:
        for problem in exc.problems:
            p.add(problem.key, problem.text)
    return None


def _search(p: _Problems, data: dict[str, Any]) -> SearchSettings:
    """``[search]``: how the missions' routes are searched (all defaults when the file has none)."""
    t = _table(p, data, "search")
    problems = search_problems(t)
    for key, text in problems:
        p.add(f"search.{key}", text)
    if problems:
        return SearchSettings()
    return search_from_dict({k: v for k, v in t.items() if k in SEARCH_KEYS})


def _utm(p: _Problems, data: dict[str, Any]) -> UtmSettings:
    """``[utm]``: the operational volumes' margins (all defaults when the file has none)."""
    t = _table(p, data, "utm")
    problems = utm_problems(t)
    for key, text in problems:
        p.add(f"utm.{key}", text)
    if problems:
        return UtmSettings()
    return utm_from_dict({k: v for k, v in t.items() if k in UTM_KEYS})


def _missions(p: _Problems, raw_missions: Any) -> tuple[Mission, ...]:
    """``[[missions]]``: name, start and goal of each."""
    missions: list[Mission] = []
    if not isinstance(raw_missions, list):
        p.add("missions", "must be an array of tables: [[missions]]")
        raw_missions = []
    seen: set[str] = set()
    for i, m in enumerate(raw_missions):
        label = f"missions[{i}]"
        if not isinstance(m, dict):
            p.add(label, "must be a table with name, start and goal")
            continue
        _unknown(p, m, "missions", label)
        mname = m.get("name")
        if not isinstance(mname, str) or not mname:
            p.add(f"{label}.name", f"{mname!r} must be a non-empty string")
            mname = label
        elif (control := control_character(mname)) is not None:
            p.add(f"{label}.name", f"mission {mname!r} holds the control character {control}; remove it")
            mname = label
        elif mname in seen:
            p.add(f"{label}.name", f"mission name {mname!r} is used twice")
        seen.add(mname)
        ends = []
        for end in ("start", "goal"):
            context = f" (mission '{mname}')"
            v = _numbers(p, m.get(end), f"{label}.{end}", 3, context)
            if v is not None and not (-180 <= v[0] <= 180 and -90 <= v[1] <= 90 and v[2] >= 0):
                p.add(f"{label}.{end}", f"{list(v)} must be [lon, lat, altitude_m] with altitude >= 0", context)
                v = None
            ends.append(v)
        roofs = [_bool(p, m, f"{end}_on_roof", f"{label}.{end}_on_roof", False) for end in ("start", "goal")]
        departure = None
        if "departure" in m:
            try:
                departure = departure_time(m["departure"], "departure")
            except InputError as exc:
                p.add(f"{label}.departure", str(exc).removeprefix("departure: "), f" (mission '{mname}')")
        priority = m.get("priority", 0)
        if isinstance(priority, bool) or not isinstance(priority, int):
            p.add(f"{label}.priority", f"{priority!r} must be a whole number (higher: planned first)",
                  f" (mission '{mname}')")  # fmt: skip
            priority = 0
        if ends[0] is not None and ends[1] is not None:
            missions.append(
                Mission(
                    name=mname,
                    start=ends[0],  # type: ignore[arg-type]
                    goal=ends[1],  # type: ignore[arg-type]
                    start_on_roof=roofs[0],
                    goal_on_roof=roofs[1],
                    departure=departure,
                    priority=priority,
                )
            )
    return tuple(missions)


def area_from_dict(data: dict[str, Any], path: Path) -> Area:
    """Validate a parsed area file; ``path`` names it in messages and anchors relative paths."""
    p = _Problems(str(path))
    base = path.parent
    _unknown(p, data, "", "")

    name = data.get("name")
    if isinstance(name, str) and (control := control_character(name)) is not None:
        p.add("name", f"{name!r} holds the control character {control}; remove it")
    elif not isinstance(name, str) or not NAME_RE.match(name):
        p.add("name", f"{name!r} must be a name of letters, digits, '_', '-' or '.'")

    grid, clearance = _grid(p, data)

    sources = _sources(p, base, _table(p, data, "sources"))
    obstacles = _obstacles(p, _table(p, data, "obstacles"))
    tower_options = _towers(p, _table(p, data, "towers"))
    population = _population(p, _table(p, data, "population"))
    zone_rules = ZoneRules()
    no_fly_t = _table(p, data, "no_fly")
    try:
        zone_rules = ZoneRules.from_dict(no_fly_t, "no_fly")
    except InputError as exc:
        p.add("no_fly", str(exc))
    if sources.no_fly_osm == OSM and sources.osm_source is None:
        p.add("sources.no_fly_osm", "true needs an OSM file (or 'overpass') as sources.buildings; or name an OSM file")
    if OSM in sources.towers and sources.osm_source is None:
        p.add("sources.towers", "'osm' needs an OSM file (or 'overpass') as sources.buildings; or name an OSM file")
    if sources.population == OSM and sources.buildings is None:
        p.add("sources.population", "'osm' estimates residents from buildings: set sources.buildings")
    if population.dasymetric and sources.buildings is None:
        p.add("population.dasymetric", "needs sources.buildings (the residential floor area)")

    link_t = _table(p, data, "link")
    environment = link_t.get("environment", "urban")
    if environment not in ENVIRONMENTS:
        p.add("link.environment", f"{environment!r} is not one of {', '.join(ENVIRONMENTS)}")
        environment = "urban"
    link = _link(p, link_t, _table(p, data, "radio"), environment)
    handover = _handover(p, _table(p, data, "handover"))
    if handover.model == "link" and link.model != "physical":
        p.add("handover.model", "'link' needs received powers: set [link] model = \"physical\"")

    flight_t = _table(p, data, "flight")
    flight = _flight(p, flight_t)
    if grid is not None:
        _cruise_band(p, grid, flight)
    objective = _objective(p, _table(p, data, "objective"), flight)
    aircraft, drone = _drone(p, _table(p, data, "drone"))
    risk = _risk(p, data, aircraft)
    terrain = _terrain(p, data, base, flight_t)
    utm = _utm(p, data)
    search = _search(p, data)

    missions = _missions(p, data.get("missions", []))

    p.raise_if_any()
    assert grid is not None and clearance is not None
    if flight.operational and flight.zone_buffer_m < aircraft.contingency_distance_m - 1e-9:
        log.warning(
            "%s: [flight] zone_buffer_m = %g m is less than the drone's contingency distance %.1f m (braking %.1f m at "
            "%g m/s + GNSS %g m + flight technical error %g m): routes may come within the braking distance of the "
            "geofence, and verification rejects them there",
            path, flight.zone_buffer_m, aircraft.contingency_distance_m, aircraft.braking_distance_m,
            aircraft.cruise_speed_mps, aircraft.gnss_error_m, aircraft.flight_technical_error_m,
        )  # fmt: skip
    return Area(
        name=name,  # type: ignore[arg-type]
        path=path,
        grid=grid,
        sources=sources,
        clearance_m=clearance,
        environment=environment,
        objective=objective,
        drone=drone,
        flight=flight,
        missions=missions,
        obstacles=obstacles,
        towers=tower_options,
        population=population,
        zone_rules=zone_rules,
        link=link,
        handover=handover,
        aircraft=aircraft,
        risk=risk,
        terrain=terrain,
        utm=utm,
        search=search,
    )
