"""The credits a run owes the data it used: one line per source, on every picture, in the QGIS project and in the
manifest.

A source's credit comes from the first of these that knows it:

1. the file itself, recognised by its **SHA-256** ([`KNOWN_FILES`][bvlos.export.attribution.KNOWN_FILES]: the
   project's sample data and the real data sets the embedded areas use, each with the licence its README states;
   the sample's scenario towers are in OpenCelliD's format but not OpenCelliD's data);
2. its **format**, when the format has one licence whatever the file
   ([`FORMAT_CREDITS`][bvlos.export.attribution.FORMAT_CREDITS]): OpenStreetMap data (an ``.osm.pbf`` / ``.osm``
   file, ``"osm"``, ``"overpass"``, zones and population derived from it) is ODbL; an OpenCelliD CSV (its header,
   or the header-less 14-column export) is CC BY-SA 4.0;
3. a DEM's **file name** ([`TERRAIN_CREDITS`][bvlos.export.attribution.TERRAIN_CREDITS]: SRTM, NLS Finland,
   Copernicus);
and the area file's ``[sources.attribution]`` text for the source's kind (``buildings``, ``towers``, ``no_fly``,
``population``, ``terrain``) is added to what the tables know (it may name a licence they do not know, never
drop one they do).

A source none of these credits gets an [`UncreditedSourceWarning`][bvlos.errors.UncreditedSourceWarning] (a
[`DataWarning`][bvlos.errors.DataWarning]) naming it and the key that would
credit it; its file name then stands in the credits (``sources: …``), as before.
"""

from __future__ import annotations

import functools
import hashlib
import re
import warnings
from collections.abc import Iterable, Sequence
from dataclasses import dataclass
from pathlib import Path, PurePath

from bvlos.config.area import OSM, OVERPASS, Area
from bvlos.errors import UncreditedSourceWarning

OSM_CREDIT = "© OpenStreetMap contributors (ODbL 1.0)"
OPENCELLID_CREDIT = "OpenCelliD Project (CC BY-SA 4.0)"

#: Credits of formats with one licence: format -> credit.
FORMAT_CREDITS: dict[str, str] = {
    "osm": OSM_CREDIT,
    "opencellid": OPENCELLID_CREDIT,
}

#: Known files by SHA-256 (hex) -> credit: the sample data of ``sample_data/`` and the real data of ``../shared/data``
#: the embedded areas name, with the licence of their READMEs. An OSM extract needs no entry (its format credits it).
KNOWN_FILES: dict[str, str] = {
    # sample_data/helsinki: scenarios generated from the OSM extract by pipeline/scripts/make_helsinki_scenario.py,
    # derived databases of it (ODbL): the README asks for OSM's credit and no other
    "f0f548d8d16b989dffddcc5f0b74d30cbfaddfbaf1abb47a009a846ecdc297c8": OSM_CREDIT,
    "46b5d2ae0109c85317e734f594be287487af7c0e778faa5cb81c373358416a64": OSM_CREDIT,
    "048d859981cf27face823222e099e6a818ca0de0222bf39ebd035716caa9d500": OSM_CREDIT,
    # helsinki
    "b968f124502b0dce33d68d41b00dd68ad9265e77536468ce2d7fcdda631acbcf": "Population: HSY Väestötietoruudukko 2015 "
    "(CC BY 4.0)",
    "b421cb753fa00771b0e1d853422a0f485abb81f1bb2961eb832fa498612d7cd4": "Population: HSY Väestötietoruudukko 2020 "
    "(CC BY 4.0)",
    "01e215d83b3a39bcd147e2be8bd173e41247b7c04cc6ae2516c2ddb8a8fc5d02": "Population: Eurostat Census 2021 grid (© EU)",
    "a5d1d36f9a82885e6b684914eda5872a6afb849dd87eb2f1787376dd2cbb3453": "Population: Eurostat Census 2021 grid (© EU)",
    "e525082f55874628873dd3c8af3c30676374e2a71a79916e3c588e36578456c6": "Population: Eurostat Census 2021 grid (© EU)",
    "a048ac2a47059891cc28f2399ede2d07872e8bf2422ca203051286bd71f3170c": "Terrain: contains data from the National "
    "Land Survey of Finland Elevation Model 10 m, 03/2013 (CC BY 4.0)",
    "76ed45ebbf681eb9235e156eff7ac65a34502d7af0e8fcd54f7d2dd69c0b73d8": "Terrain: contains data from the National "
    "Land Survey of Finland Elevation Model 10 m, 03/2013 (CC BY 4.0)",
    "239482b87e12050635498cdd65e27e7d5245abc7aa3982c56935d8e2192c70bb": "Terrain: City of Helsinki elevation model "
    "(CC BY 4.0)",
    "ba877c24063e98b0d73684b811c880ef89010258588c48ecabd1c0da739ce3cb": "Terrain: SRTM3 (NASA/USGS, public domain)",
    # finland: the zones, hand-digitised from AIP Finland (Traficom / Fintraffic ANS) by the dronemap project
    **dict.fromkeys(
        (
            "a8c563231aafa8cb4aac8df34ec5948abecb4666a9693ac60f3399e8a522543b",
            "b670688a9a09d3ec8aebb59a457185b4ed4e89c5571b766fcaeb5d620b04fe57",
            "9d8c1f129a727b8e637746fb385866339420249bcf5a63e163fd58daf159a111",
            "9bb00c0ed92a6ec13a34eb2e1c5140a3830678e730eca6f037e7f401a493c689",
        ),
        "Zones: digitised from AIP Finland (Traficom) by the dronemap project (GPL-3.0)",
    ),
    "0e1df6a9b7029284afb7385fcf9632e7e84bf9afa9378d2ccf2b87db39b9b2dd": "Zones: FAA UAS Facility Map (US public "
    "domain)",
}

#: Known DEM sources: (regular expression searched in the lower-cased file name, credit text), first match wins.
#: SRTM tiles are named by their south-west corner (``N43E007.hgt``); the 1″ and 3″ products by a prefix, when any.
TERRAIN_CREDITS: tuple[tuple[str, str], ...] = (
    (r"srtm_?1\b|srtm1|srtmgl1", "SRTM1 (NASA/USGS)"),
    (r"srtm_?3\b|srtm3|srtmgl3", "SRTM3 (NASA/USGS)"),
    (r"srtm|^[ns]\d{2}[ew]\d{3}\.hgt", "SRTM (NASA/USGS)"),
    (r"nls.*(dem|korkeusmalli)_?10m|(dem|korkeusmalli)_?10m.*nls",
     "© National Land Survey of Finland, 10 m DEM (CC BY 4.0)"),
    (r"nls.*(dem|korkeusmalli)_?2m|(dem|korkeusmalli)_?2m.*nls",
     "© National Land Survey of Finland, 2 m DEM (CC BY 4.0)"),
    (r"\bnls|maanmittaus", "© National Land Survey of Finland (CC BY 4.0)"),
    (r"copernicus|cop(dem)?_?(30|90)", "Copernicus DEM (© DLR e.V., Airbus; ESA)"),
)  # fmt: skip

#: The kinds of source ``[sources.attribution]`` may name.
KINDS = ("buildings", "towers", "no_fly", "population", "terrain")
_OPENCELLID_HEADER = "radio,mcc,net,area,cell,unit,lon,lat,range"
_OPENCELLID_ROW = re.compile(r"^(GSM|UMTS|CDMA|LTE|NR),\d+,\d+,\d+,\d+,", re.IGNORECASE)


def dem_credit(path: str | PurePath) -> str:
    """The credit of one DEM file: the text of the first pattern of
    [`TERRAIN_CREDITS`][bvlos.export.attribution.TERRAIN_CREDITS] its file name matches, else the file name."""
    name = PurePath(path).name
    low = name.lower()
    return next((text for pattern, text in TERRAIN_CREDITS if re.search(pattern, low)), name)


def terrain_attribution(sources: Sequence[str | PurePath]) -> str:
    """``Terrain: <credit>; <credit>`` for the DEM files ``sources`` (each credit once, in order); ``""`` for none."""
    credits = list(dict.fromkeys(dem_credit(s) for s in sources))
    return "Terrain: " + "; ".join(credits) if credits else ""


@dataclass(frozen=True)
class SourceCredit:
    """The credit of one source of the area.

    Attributes
    ----------
    key
        where the area file names it (``sources.towers[0]``, ``terrain.dem[1].path``), as in the manifest's inputs.
    kind
        ``buildings``, ``towers``, ``no_fly``, ``population`` or ``terrain``.
    source
        the path as resolved, or ``osm`` / ``overpass``.
    credits
        the credit lines, empty when nothing credits the source.
    found_by
        what gave each credit: ``format``, ``sha256``, ``file name`` or ``area file``.
    """

    key: str
    kind: str
    source: str
    credits: tuple[str, ...]
    found_by: tuple[str, ...]


@functools.lru_cache(maxsize=256)
def _sha256(path: str, size: int, mtime_ns: int) -> str:
    h = hashlib.sha256()
    with open(path, "rb") as f:
        while block := f.read(1 << 20):
            h.update(block)
    return h.hexdigest()


def file_sha256(path: Path) -> str:
    """Hex SHA-256 of a file, remembered per (path, size, modification time): the credits and the manifest hash each
    input once per run."""
    st = path.stat()
    return _sha256(str(path), st.st_size, st.st_mtime_ns)


def _is_osm_file(path: Path) -> bool:
    name = path.name.lower()
    return name.endswith((".osm.pbf", ".osm", ".osm.bz2", ".osm.gz", ".pbf", ".osc"))


def _is_opencellid(path: Path) -> bool:
    """An OpenCelliD CSV: its header's first columns, or a first row of an export without one (plain or .gz)."""
    name = path.name.lower()
    if not name.endswith((".csv", ".csv.gz")):
        return False
    import gzip

    try:
        opener = gzip.open if name.endswith(".gz") else open
        with opener(path, "rt", encoding="utf-8", errors="replace") as f:
            first = f.readline().strip().lower()
    except OSError:
        return False
    return first.startswith(_OPENCELLID_HEADER) or bool(_OPENCELLID_ROW.match(first))


def _kind_sources(area: Area) -> list[tuple[str, str, Path | str]]:
    """``(key, kind, source)`` of every source of the area, in the manifest's order."""
    s = area.sources
    out: list[tuple[str, str, Path | str]] = [(f"sources.towers[{i}]", "towers", p) for i, p in enumerate(s.towers)]
    if s.buildings is not None:
        out.append(("sources.buildings", "buildings", s.buildings))
    out += [(f"sources.no_fly[{i}]", "no_fly", p) for i, p in enumerate(s.no_fly)]
    if s.no_fly_osm is not None:
        osm = s.osm_source if s.no_fly_osm == OSM and s.osm_source is not None else s.no_fly_osm
        out.append(("sources.no_fly_osm", "no_fly", osm))
    if s.population is not None:
        out.append(("sources.population", "population", s.population))
    if area.terrain is not None:
        out += [(f"terrain.dem[{i}].path", "terrain", dem.path) for i, dem in enumerate(area.terrain.dems)]
    return out


def _credit_of(key: str, kind: str, source: Path | str) -> list[tuple[str, str]]:
    """(credit, found by) the tables give one source: none, or one."""
    if not isinstance(source, Path):
        if str(source) in (OSM, OVERPASS):  # OSM telecom sites, Overpass buildings, population or zones from OSM
            return [(FORMAT_CREDITS["osm"], "format")]
        source = Path(source)
    if source.is_file():
        known = KNOWN_FILES.get(file_sha256(source))
        if known is not None:  # the file itself is known: its own credit (a scenario in OpenCelliD's format is not
            return [(known, "sha256")]  # OpenCelliD's data)
    if _is_osm_file(source):
        return [(FORMAT_CREDITS["osm"], "format")]
    if kind == "towers" and source.is_file() and _is_opencellid(source):
        return [(FORMAT_CREDITS["opencellid"], "format")]
    if kind == "terrain":
        credit = dem_credit(source)
        if credit != source.name:
            return [("Terrain: " + credit, "file name")]
    return []


def source_credits(area: Area, *, warn: bool = True) -> list[SourceCredit]:
    """The credit of every source the area uses (module docstring), in the manifest's order; with ``warn``, a
    [`UncreditedSourceWarning`][bvlos.errors.UncreditedSourceWarning] for each source nothing credits."""
    extra = dict(area.sources.attribution)
    out = []
    for key, kind, source in _kind_sources(area):
        found = _credit_of(key, kind, source)
        if kind in extra:
            found.append((extra[kind], "area file"))
        found = list(dict.fromkeys(found))
        if not found and warn:
            warnings.warn(
                f"{key} = {str(source)!r}: no attribution known for this source; add "
                f'[sources.attribution] {kind} = "…" (its licence and holder) to {area.path}',
                UncreditedSourceWarning,
                stacklevel=2,
            )
        out.append(SourceCredit(key, kind, str(source), tuple(c for c, _ in found), tuple(b for _, b in found)))
    return out


def credit_lines(credits: Iterable[SourceCredit], kinds: Iterable[str] | None = None) -> list[str]:
    """The distinct credit lines of ``credits`` (of ``kinds`` only, when given), in order; a source without one
    stands as its file name."""
    wanted = set(kinds) if kinds is not None else None
    lines: dict[str, None] = {}
    for c in credits:
        if wanted is not None and c.kind not in wanted:
            continue
        for line in c.credits or (PurePath(c.source).name,):
            lines.setdefault(line, None)
    return list(lines)


def attribution_text(credits: Iterable[SourceCredit], kinds: Iterable[str] | None = None, sep: str = " · ") -> str:
    """[`credit_lines`][bvlos.export.attribution.credit_lines] joined by ``sep``: the small print of a picture."""
    return sep.join(credit_lines(credits, kinds))


def attribution_record(credits: Sequence[SourceCredit]) -> dict[str, object]:
    """The manifest's ``attribution``: ``credits`` (the distinct lines) and ``sources`` (per source: key, kind,
    source, credits, found_by)."""
    return {
        "credits": credit_lines(credits),
        "sources": [
            {"key": c.key, "kind": c.kind, "source": c.source, "credits": list(c.credits), "found_by": list(c.found_by)}
            for c in credits
        ],
    }
