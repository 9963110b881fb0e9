"""The validated area file: frozen dataclasses, one per section (the schema).

[`bvlos.config.parse.area_from_dict`][bvlos.config.parse.area_from_dict] builds an [`Area`][bvlos.config.area.Area] from
a parsed TOML file; the stages read it and never the reverse.
"""

from __future__ import annotations

import datetime as dt
import math
import re
import unicodedata
from collections.abc import Mapping
from dataclasses import dataclass, field
from pathlib import Path

from bvlos.config.drones import DRONE_PRESETS, Drone
from bvlos.config.flight import Flight
from bvlos.config.parameters import (
    LINE_BUFFER_M,
    M2_PER_RESIDENT,
    NODE_BUFFER_M,
    RADIO_PREFERENCE,
    RADIO_PROFILES,
    ROOFTOP_MAST_M,
    DroneProfile,
    Handover,
    Objective,
    PhysicalLink,
    RadioProfile,
)
from bvlos.config.risk import RiskSettings
from bvlos.config.rules import CellFilter, ZoneRules
from bvlos.config.search import SearchSettings
from bvlos.config.terrain import TerrainSettings
from bvlos.config.utm import UtmSettings
from bvlos.grid import Grid

NAME_RE = re.compile(r"^[A-Za-z0-9][A-Za-z0-9_.-]*\Z")  # \Z: "$" would let a trailing newline through
#: The format characters (Unicode category Cf) a name may not hold: the bidirectional controls, which reorder the
#: text around them in a terminal, a spreadsheet or QGIS (Trojan Source). Other Cf (zero-width joiners) are text.
BIDI_CONTROLS = frozenset("\u061c\u200e\u200f\u202a\u202b\u202c\u202d\u202e\u2066\u2067\u2068\u2069")
_CONTROL_NAMES = {"\x00": "NULL", "\t": "CHARACTER TABULATION", "\n": "LINE FEED", "\r": "CARRIAGE RETURN",
                  "\x1b": "ESCAPE", "\x7f": "DELETE"}  # fmt: skip


def control_character(text: str) -> str | None:
    """The first control character of ``text`` as ``U+000A (LINE FEED)``, or None: Unicode category Cc (NUL, tab,
    newline, escape...) or a bidirectional control of [`BIDI_CONTROLS`][bvlos.config.area.BIDI_CONTROLS]. Such a
    character in a name forges lines of the report, breaks XML (QGIS) and reorders text."""
    for ch in text:
        if unicodedata.category(ch) == "Cc" or ch in BIDI_CONTROLS:
            name = unicodedata.name(ch, None) or _CONTROL_NAMES.get(ch, "a control character")
            return f"U+{ord(ch):04X} ({name})"
    return None


#: File name endings of OSM extracts.
OSM_SUFFIXES = (".osm.pbf", ".pbf", ".osm", ".osm.bz2", ".osm.gz", ".osc")


def is_osm_file(path: Path) -> bool:
    """Whether ``path`` names an OSM extract (by its ending)."""
    return path.name.lower().endswith(OSM_SUFFIXES)


#: The source names that are not files.
OSM, OVERPASS = "osm", "overpass"


@dataclass(frozen=True)
class Sources:
    """Data sources of the four layers; every one but ``towers`` may be absent.

    Attributes
    ----------
    towers
        OpenCelliD CSV files, OSM files (their telecom sites), or ``"osm"``: the telecom sites
        of the buildings' OSM source.
    buildings
        an OSM file, a GeoJSON/GPKG with a ``height`` column, or ``"overpass"``.
    no_fly
        zone files (plain GeoJSON/GPKG, ED-269 JSON, ED-318 GeoJSON).
    no_fly_osm
        an OSM file to derive zones from (aerodromes, helipads, military areas, prisons), or None.
    population
        a raster or vector population file, or ``"osm"`` (estimate from residential floor area).
    cache_folder
        where Overpass downloads are cached.
    attribution
        ``(kind, text)`` of ``[sources.attribution]``: the credit line of the sources of each kind (``buildings``,
        ``towers``, ``no_fly``, ``population``, ``terrain``), added to what
        [`bvlos.export.attribution`][bvlos.export.attribution] knows of them.
    """

    towers: tuple[Path | str, ...]
    buildings: Path | str | None = None
    no_fly: tuple[Path, ...] = ()
    no_fly_osm: Path | str | None = None
    population: Path | str | None = None
    cache_folder: Path = Path("build/cache")
    attribution: tuple[tuple[str, str], ...] = ()

    @property
    def osm_source(self) -> Path | str | None:
        """The buildings' OSM source (an OSM file or ``"overpass"``), or None."""
        b = self.buildings
        return b if b == OVERPASS or (isinstance(b, Path) and is_osm_file(b)) else None


@dataclass(frozen=True)
class ObstacleOptions:
    """``[obstacles]``: non-building OSM obstacles (masts, chimneys, poles, power lines...)."""

    osm_obstacles: bool = True
    line_buffer_m: float = LINE_BUFFER_M
    node_buffer_m: float = NODE_BUFFER_M
    partial_ways: bool = True


@dataclass(frozen=True)
class TowerOptions:
    """``[towers]``: which source rows to keep, and the radius within which rows form one site."""

    filter: CellFilter = CellFilter()
    cluster_radius_m: float = 0.0


@dataclass(frozen=True)
class PopulationOptions:
    """``[population]``: band or column of the source, dasymetric refinement, OSM-only estimate."""

    band: int = 1
    column: str = "population"
    dasymetric: bool = False
    fallback_all_buildings: bool = True
    m2_per_resident: float = M2_PER_RESIDENT


@dataclass(frozen=True)
class LinkSettings:
    """``[link]`` and ``[radio]``: which link model, and its parameters.

    Attributes
    ----------
    model
        ``"paper"`` (the default, exact) or ``"physical"`` (also for ``[link] model = "3gpp"``, whose
        parameters name a ``scenario``: see `name`).
    physical
        the physical model's parameters (``model = "physical"`` or ``"3gpp"``).
    fit_s_curve, fit_itu
        fit the Al-Hourani S-curve / the ITU-R P.1410 building parameters from the area's buildings.
    rooftop_mast_m
        a tower on a building stands this far above its roof.
    profiles, preference, default_radio
        transmitter profile per radio type, the order a multi-radio tower picks one, the radio of
        rows that name none.
    """

    model: str = "paper"
    physical: PhysicalLink | None = None
    fit_s_curve: bool = False
    fit_itu: bool = False
    rooftop_mast_m: float = ROOFTOP_MAST_M
    profiles: Mapping[str, RadioProfile] = field(default_factory=lambda: dict(RADIO_PROFILES))
    preference: tuple[str, ...] = RADIO_PREFERENCE
    default_radio: str = "LTE"

    @property
    def name(self) -> str:
        """The model as the area file names it: ``"paper"``, ``"physical"`` or ``"3gpp"``."""
        return "3gpp" if self.physical is not None and self.physical.scenario is not None else self.model


#: Physical-model k strongest towers per cube when the area file does not say (graph size ∝ k).
DEFAULT_MAX_TOWERS = 4


@dataclass(frozen=True)
class Mission:
    """A flight from ``start`` to ``goal``, each ``(lon, lat, altitude m above ground)``.

    The altitudes are those of the first and last cruise cube; with take-off and landing on
    (``[flight]``), the drone takes off from the ground below ``start`` (the roof, with
    ``start_on_roof``) and lands on the ground below ``goal`` (the roof, with ``goal_on_roof``).
    ``departure`` is the take-off instant (an aware datetime), None when the mission has no time: every timed zone
    is then taken as always active. ``priority``: under deconfliction, missions of higher priority are planned first
    (ties: the area file's order).
    """

    name: str
    start: tuple[float, float, float]
    goal: tuple[float, float, float]
    start_on_roof: bool = False
    goal_on_roof: bool = False
    departure: dt.datetime | None = None
    priority: int = 0


@dataclass(frozen=True)
class Area:
    """A validated area file.

    ``aircraft`` is the whole ``[drone]`` (a preset of [`DRONE_PRESETS`][bvlos.config.drones.DRONE_PRESETS] with the
    fields the file overrides); ``drone`` is its view for the paper's ground-risk model ([model §4][model-risk],
    [`to_profile`][bvlos.config.drones.Drone.to_profile] with ``[drone] sheltering``). ``risk`` is ``[risk]``, None when
    the file has none (the paper preset). ``terrain`` is ``[terrain]``, None when the file has none (flat ground).
    ``utm`` is ``[utm]`` ([`UtmSettings`][bvlos.config.utm.UtmSettings]), its defaults when the file has none;
    ``search`` is ``[search]`` ([`SearchSettings`][bvlos.config.search.SearchSettings]), likewise.
    """

    name: str
    path: Path
    grid: Grid
    sources: Sources
    clearance_m: float = 0.0
    environment: str = "urban"
    objective: Objective = Objective()
    drone: DroneProfile = DroneProfile()
    missions: tuple[Mission, ...] = field(default_factory=tuple)
    obstacles: ObstacleOptions = ObstacleOptions()
    towers: TowerOptions = TowerOptions()
    population: PopulationOptions = PopulationOptions()
    zone_rules: ZoneRules = ZoneRules()
    link: LinkSettings = LinkSettings()
    handover: Handover = Handover()
    aircraft: Drone = DRONE_PRESETS["paper"]
    risk: RiskSettings | None = None
    flight: Flight = Flight()
    terrain: TerrainSettings | None = None
    utm: UtmSettings = UtmSettings()
    search: SearchSettings = SearchSettings()

    @property
    def tower_reach(self) -> int:
        """How many cells beyond the box edge a tower can still serve: h under the paper preset (its
        visibility square), the physical model's ``max_range_m`` otherwise."""
        physical = self.link.physical
        if self.link.model == "paper" or physical is None:
            return self.grid.levels
        if physical.max_range_m is None:
            return 10**7  # every tower
        return int(math.ceil(physical.max_range_m / self.grid.cell_size))
