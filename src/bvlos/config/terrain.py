"""The area file's ``[terrain]`` ([the area file][terrain]): the digital elevation models (DEMs) of the box and the
vertical datum of each.

Absent, the ground is flat ([model §1][model-box]) and nothing changes. Present, it names one or more DEM files (one
``[[terrain.dem]]`` each; several are mosaicked) with the vertical datum their heights are given in, and optionally a
folder of geoid grids added to PROJ's data path; the area is then planned over that ground
([`bvlos.workflow.terrain.read_terrain`][bvlos.workflow.terrain.read_terrain] reads it with the sources).

``[terrain]`` needs ``[flight] preset = "operational"``: the paper's model is flat ground, and the paper preset stays
exact ([`bvlos.config.parse`][bvlos.config.parse] checks it).
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from pyproj import CRS
from pyproj.exceptions import CRSError

from bvlos.errors import Problem, raise_problems

#: ``[[terrain.dem]] datum``: the vertical datum of a DEM's heights. ``"egm96"`` (the EGM96 geoid: SRTM, Copernicus
#: GLO-30), ``"n2000"`` (Finland's N2000 height system: the NLS DEMs), ``"ngf-ign69"`` (France's NGF-IGN69: the IGN
#: RGE ALTI) or ``"ellipsoid"`` (heights above the WGS 84 ellipsoid, no grid). `bvlos.datums` holds the geoid grid
#: of each (``DATUM_GRIDS``), which PROJ finds on its data path or in ``[terrain] geoid_grids``.
DATUMS: tuple[str, ...] = ("egm96", "n2000", "ngf-ign69", "ellipsoid")

#: File name endings of the DEMs bvlos reads (case-insensitive): GeoTIFF / COG (any CRS), SRTM ``.hgt`` (zipped or
#: not), GDAL XYZ (gzipped or not).
DEM_SUFFIXES: tuple[str, ...] = (".tif", ".tiff", ".hgt", ".hgt.zip", ".xyz", ".xyz.gz")
#: Endings of DEMs that carry no CRS (the file is columns of numbers): ``crs`` is required.
XYZ_SUFFIXES: tuple[str, ...] = (".xyz", ".xyz.gz")


def dem_suffix_ok(path: Path) -> bool:
    """Whether ``path`` ends in one of [`DEM_SUFFIXES`][bvlos.config.terrain.DEM_SUFFIXES] (case-insensitive)."""
    return path.name.lower().endswith(DEM_SUFFIXES)


def is_xyz(path: Path) -> bool:
    """Whether ``path`` is a GDAL XYZ file (by its ending), which carries no CRS."""
    return path.name.lower().endswith(XYZ_SUFFIXES)


def crs_problem(crs: object) -> str | None:
    """What is wrong with ``crs`` (a CRS text pyproj reads, e.g. ``"EPSG:3067"``), or None."""
    if not isinstance(crs, str) or not crs:
        return f"{crs!r} must be a CRS as text, e.g. 'EPSG:3067'"
    try:
        CRS.from_user_input(crs)
    except CRSError as exc:
        return f"{crs!r} is not a CRS pyproj knows ({exc}); use e.g. 'EPSG:3067'"
    return None


def dem_problems(path: Path | None, datum: object, crs: object) -> list[Problem]:
    """The problems of one DEM's values, each under its key (``path``, ``datum``, ``crs``); the file is not opened
    (``path`` None: a path already found wrong, whose ending is not checked)."""
    problems = []
    if path is not None and not dem_suffix_ok(path):
        problems.append(Problem("path", f"{path.name} is not a DEM bvlos reads: name a {', '.join(DEM_SUFFIXES)} file"))
    if datum is None:
        problems.append(Problem("datum", f"is required: the vertical datum of the heights, one of {_choices()}"))
    elif datum not in DATUMS:
        problems.append(Problem("datum", f"{datum!r} is not one of {_choices()}"))
    if crs is not None:
        problem = crs_problem(crs)
        if problem:
            problems.append(Problem("crs", problem))
    elif path is not None and is_xyz(path):
        problems.append(Problem("crs", f"is required for {path.name}: XYZ files carry no CRS (e.g. crs = 'EPSG:3067')"))
    return problems


def _choices() -> str:
    return ", ".join(map(repr, DATUMS))


@dataclass(frozen=True)
class DemSource:
    """One ``[[terrain.dem]]``: a DEM file and what its heights mean.

    Attributes
    ----------
    path
        the file (resolved against the area file's folder): one of [`DEM_SUFFIXES`][bvlos.config.terrain.DEM_SUFFIXES].
    datum
        one of [`DATUMS`][bvlos.config.terrain.DATUMS]: the vertical datum of its heights.
    crs
        the file's horizontal CRS as text (``"EPSG:3067"``) where the file has none (XYZ) or to override it; None:
        the file's own.
    """

    path: Path
    datum: str
    crs: str | None = None

    def __post_init__(self) -> None:
        problems = dem_problems(self.path, self.datum, self.crs)
        raise_problems("terrain.dem: ", [Problem(q.key, f"{q.key}: {q.text}") for q in problems])


@dataclass(frozen=True)
class TerrainSettings:
    """``[terrain]``; the module docstring says what its presence changes.

    Attributes
    ----------
    dems
        the DEMs, at least one, in the order of the area file (mosaicked later).
    geoid_grids
        a folder added to PROJ's data path, where the geoid grids of the datums are looked up; None: PROJ's own.
    """

    dems: tuple[DemSource, ...]
    geoid_grids: Path | None = None

    def __post_init__(self) -> None:
        if not self.dems:
            raise_problems("terrain: ", [Problem("dem", "at least one [[terrain.dem]] is required")])


def _resolve(base: Path, value: Any, key: str, what: str, problems: list[Problem]) -> Path | None:
    """``value`` as a path resolved against ``base``, or None (a problem under ``key``) when it is not a text."""
    if not isinstance(value, str) or not value:
        problems.append(Problem(key, f"{value!r} must be a {what} path"))
        return None
    path = Path(value).expanduser()
    return path if path.is_absolute() else base / path


def _dem(base: Path, i: int, table: Mapping[str, Any], problems: list[Problem]) -> DemSource | None:
    """One ``[[terrain.dem]]``, or None with its problems added under ``terrain.dem[i].<key>``."""
    label = f"terrain.dem[{i}]"
    before = len(problems)
    path = None
    if "path" not in table:
        problems.append(Problem(f"{label}.path", "is required: the DEM file (GeoTIFF, SRTM .hgt/.hgt.zip or XYZ)"))
    else:
        path = _resolve(base, table["path"], f"{label}.path", "file", problems)
        if path is not None and path.is_dir():
            problems.append(Problem(f"{label}.path", f"{path} is a directory, not a file; name the DEM file inside it"))
        elif path is not None and not path.is_file():
            problems.append(Problem(f"{label}.path", f"file {path} does not exist"))
    datum, crs = table.get("datum"), table.get("crs")
    problems += [Problem(f"{label}.{q.key}", q.text) for q in dem_problems(path, datum, crs)]
    if len(problems) > before or path is None or not isinstance(datum, str):
        return None
    return DemSource(path=path, datum=datum, crs=crs)


def terrain_from_dict(table: Mapping[str, Any], base: Path) -> TerrainSettings:
    """``[terrain]`` (its keys already checked for unknown ones), paths resolved against ``base``.

    Raises
    ------
    ProblemsError
        every problem, each under its TOML key (``terrain.dem[0].path``, ``terrain.geoid_grids``).
    """
    problems: list[Problem] = []
    raw = table.get("dem", [])
    dems: list[DemSource] = []
    if not isinstance(raw, list) or not all(isinstance(d, Mapping) for d in raw):
        problems.append(Problem("terrain.dem", "must be an array of tables: [[terrain.dem]] with path and datum"))
    elif not raw:
        problems.append(Problem("terrain.dem", "at least one [[terrain.dem]] is required, with path and datum"))
    else:
        for i, d in enumerate(raw):
            dem = _dem(base, i, d, problems)
            if dem is not None:
                dems.append(dem)
    geoid_grids = None
    if "geoid_grids" in table:
        geoid_grids = _resolve(base, table["geoid_grids"], "terrain.geoid_grids", "folder", problems)
        if geoid_grids is not None and not geoid_grids.is_dir():
            what = "is a file, not a folder" if geoid_grids.exists() else "does not exist"
            problems.append(
                Problem("terrain.geoid_grids", f"{geoid_grids} {what}; name the folder that holds the geoid grids")
            )
    raise_problems("", problems)
    return TerrainSettings(dems=tuple(dems), geoid_grids=geoid_grids)
