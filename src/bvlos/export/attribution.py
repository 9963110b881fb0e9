"""The credit line a picture owes the data it shows: the terrain's, from the DEM files' names.

[`TERRAIN_CREDITS`][bvlos.export.attribution.TERRAIN_CREDITS] is the one table of known DEM sources (a pattern on the
file name, the text to print); [`terrain_attribution`][bvlos.export.attribution.terrain_attribution] builds the line
(``Terrain: SRTM3 (NASA/USGS)``) for every DEM of a [`Terrain`][bvlos.ingest.terrain.Terrain], in mosaic order, and
names a file no pattern knows by its file name. Pure: nothing here opens a file.
"""

from __future__ import annotations

import re
from collections.abc import Sequence
from pathlib import PurePath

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
