"""Write the synthetic 19-site hexagonal layout of issue 23 as an area folder, for the ``[link] model = "3gpp"`` tests.

    PYTHONPATH=src python pipeline/scripts/aerial_layout.py [OUT_DIR] [--model 3gpp|physical]

The 3GPP aerial-UE evaluation layout (TR 36.777 Annex B over TR 38.901 UMa): 19 sites on a hexagonal lattice
(the central site, a ring of 6 at one inter-site distance, a ring of 12 at √3 and 2 inter-site distances), no
wrap-around, 500 m inter-site distance, 25 m masts, 3 sectors per site at azimuths 30°, 150° and 270° (clockwise
from north), 46 dBm per 10 MHz sector (50 resource blocks), a 2 GHz carrier, one operator (244/91), 12° electrical
downtilt in a 10-element vertical array, noise figure 9 dB, a 0 dBi drone antenna without losses, full load.

The neighbours of a site lie at bearings 30°, 90°, …, 330°, so each sector's boresight points at a neighbouring
site (at the middle of an edge of the site's hexagon), as in the 3GPP three-sector layout (TR 38.901's sites at
30° + k·60° with sectors at 30°/150°/270°, here mirrored to clockwise bearings); the central site's hexagon has its
edges ISD/2 = 250 m from the mast (across bearings 30°, 90°, …) and its corners at bearings 0°, 60°, …, 300°,
ISD/√3 ≈ 288.7 m away. (With the neighbours between the boresights instead, the best-server SINR comes out about
0.8 dB lower at 1.5 m and 50 m than the issue's figures; with them on the boresights it matches within 0.3 dB.)

The folder gets

- ``towers.csv``: OpenCelliD columns plus ``azimuth_deg``, ``downtilt_deg``, ``height_m`` and ``power_dbm``, ONE ROW
  PER SECTOR (57 rows), the three rows of a site at the same lon/lat, cell id ``256·(site + 1) + sector``;
- ``buildings.geojson``: an empty feature collection (open ground: no obstacle anywhere);
- ``aerial.toml``: the area, in EPSG:32635 (UTM 35N, near Helsinki), 10 m cells, 120 m ceiling, the box covering
  the central hexagon with a margin of about 55 m, the central site at the centre of a cell (so every site's cell
  centre is the site rounded to the nearest 10 m in the site's local frame); one mission across the hexagon at
  100 m.

Everything here is plain numpy / pyproj: the layout does not come from bvlos, so the reference Monte-Carlo of
``tests/aerial_reference.py`` (which uses ``site_positions`` from here) stays independent of the code it checks.
"""

from __future__ import annotations

import argparse
import json
import math
import sys
from pathlib import Path

import numpy as np
from numpy.typing import NDArray
from pyproj import Transformer

ROOT = Path(__file__).resolve().parents[2]
OUT = ROOT / "build" / "aerial-layout"

ISD_M = 500.0
MAST_M = 25.0
AZIMUTHS_DEG = (30.0, 150.0, 270.0)
POWER_DBM = 46.0
FREQUENCY_MHZ = 2000.0
BANDWIDTH_MHZ = 10.0
RESOURCE_BLOCKS = 50
SUBCARRIERS = 12 * RESOURCE_BLOCKS  # 600
NOISE_FIGURE_DB = 9.0
SUBCARRIER_HZ = 15e3
REFERENCE_OFFSET_DB = 10.0 * math.log10(SUBCARRIERS)  # 27.7815: the sector's power per resource element
NOISE_DBM = -174.0 + 10.0 * math.log10(SUBCARRIER_HZ) + NOISE_FIGURE_DB  # -123.2391 per resource element
DOWNTILT_DEG = 12.0
ARRAY_ELEMENTS = 10
THRESHOLD_DB = -6.0  # LTE's default sinr_threshold_db, written explicitly
MCC, NET = 244, 91

CRS = "EPSG:32635"
CELL_M = 10.0
CEILING_M = 120.0
CENTRE_XY = (385345.0, 6672305.0)  # the central site, the centre of a 10 m cell of the box below
HALF_W, HALF_H = 305.0, 345.0  # the box: 61 x 69 cells; the hexagon spans +-250 m east, +-288.7 m north
BOUNDS = (CENTRE_XY[0] - HALF_W, CENTRE_XY[1] - HALF_H, CENTRE_XY[0] + HALF_W, CENTRE_XY[1] + HALF_H)
MISSION_ALTITUDE_M = 100.0
MISSION_M = ((-240.0, -120.0), (240.0, 120.0))  # start and goal in the central site's frame (east, north)


def site_positions(isd_m: float = ISD_M, snap_m: float | None = None) -> NDArray[np.float64]:
    """The 19 sites in the central site's frame.

    Parameters
    ----------
    isd_m
        Inter-site distance, metres.
    snap_m
        When given, each site rounded to the nearest multiple of ``snap_m`` (the centre of its cell on the
        area's grid, whose cell centres lie on multiples of the cell size in this frame).

    Returns
    -------
    numpy.ndarray
        float64 (19, 2), east and north metres: site 0 the centre, 1-6 the first ring at bearings 30°, 90°, …,
        330°, 7-18 the second ring at bearings 0°, 30°, …, 330° (√3·ISD on multiples of 60°, 2·ISD between).
    """
    pts = [(0.0, 0.0)]
    for k in range(6):
        b = math.radians(30.0 + 60.0 * k)
        pts.append((isd_m * math.sin(b), isd_m * math.cos(b)))
    for k in range(12):
        b = math.radians(30.0 * k)
        r = math.sqrt(3.0) * isd_m if k % 2 == 0 else 2.0 * isd_m
        pts.append((r * math.sin(b), r * math.cos(b)))
    xy = np.array(pts, dtype=np.float64)
    xy[np.abs(xy) < 1e-9] = 0.0
    if snap_m is not None:
        xy = np.round(xy / snap_m) * snap_m
    return xy


def towers_csv(isd_m: float = ISD_M) -> str:
    """The OpenCelliD CSV text of the layout: one row per sector, 57 rows (see the module docstring)."""
    xy = site_positions(isd_m)
    lon, lat = Transformer.from_crs(CRS, "EPSG:4326", always_xy=True).transform(
        CENTRE_XY[0] + xy[:, 0], CENTRE_XY[1] + xy[:, 1]
    )
    head = "radio,mcc,net,area,cell,unit,lon,lat,range,samples,changeable,created,updated,averageSignal"
    lines = [head + ",azimuth_deg,downtilt_deg,height_m,power_dbm"]
    for s in range(len(xy)):
        for k, az in enumerate(AZIMUTHS_DEG):
            lines.append(
                f"LTE,{MCC},{NET},1,{256 * (s + 1) + k},-1,{lon[s]:.7f},{lat[s]:.7f},1000,10,1,1700000000,"
                f"1700000000,0,{az:g},{DOWNTILT_DEG:g},{MAST_M:g},{POWER_DBM:g}"
            )
    return "\n".join(lines) + "\n"


def area_text(model: str = "3gpp", mission: bool = True) -> str:
    """The area file's text; ``model = "physical"`` writes the same area without the 3GPP keys."""
    to_lonlat = Transformer.from_crs(CRS, "EPSG:4326", always_xy=True)
    text = [
        "# The synthetic 19-site aerial layout of issue 23, written by pipeline/scripts/aerial_layout.py:",
        "# 500 m inter-site distance, 25 m masts, 3 sectors (30/150/270 deg), 46 dBm per 10 MHz sector at 2 GHz,",
        "# noise figure 9 dB, 0 dBi drone antenna, one operator, no wrap-around, open ground (no buildings).",
        f'name = "aerial-{model}"',
        f'crs = "{CRS}"',
        f"bounds = [{', '.join(f'{v:.1f}' for v in BOUNDS)}]",
        f"cell_size_m = {CELL_M:g}",
        f"ceiling_m = {CEILING_M:g}",
        "",
        "[sources]",
        'towers = ["towers.csv"]',
        'buildings = "buildings.geojson"',
        "",
        "[link]",
        f'model = "{model}"',
    ]
    if model == "3gpp":
        text += [
            'scenario = "UMa-AV"',
            "interference_load = 1",
            f"array_elements = {ARRAY_ELEMENTS}",
            f"downtilt_deg = {DOWNTILT_DEG:g}",
        ]
    elif model == "physical":
        text += ["interference_load = 1", f"downtilt_deg = {DOWNTILT_DEG:g}"]
    text += [
        "rx_gain_dbi = 0",
        "losses_db = 0",
        "",
        "[radio.LTE]",
        f"tx_power_dbm = {POWER_DBM:g}",
        f"frequency_mhz = {FREQUENCY_MHZ:g}",
        f"antenna_height_m = {MAST_M:g}",
        f"reference_offset_db = {REFERENCE_OFFSET_DB:.4f}  # 10 log10(600 subcarriers): 50 resource blocks",
        f"noise_dbm = {NOISE_DBM:.4f}  # -174 + 10 log10(15 kHz) + 9 dB noise figure",
        f"sinr_threshold_db = {THRESHOLD_DB:g}",
    ]
    if mission:
        (sx, sy), (gx, gy) = MISSION_M
        (slon, glon), (slat, glat) = to_lonlat.transform(
            [CENTRE_XY[0] + sx, CENTRE_XY[0] + gx], [CENTRE_XY[1] + sy, CENTRE_XY[1] + gy]
        )
        alt = f"{MISSION_ALTITUDE_M:g}"
        text += ["", "[[missions]]", 'name = "across"', f"start = [{slon:.7f}, {slat:.7f}, {alt}]",
                 f"goal = [{glon:.7f}, {glat:.7f}, {alt}]"]  # fmt: skip
    return "\n".join(text) + "\n"


def write_area(folder: Path | str, model: str = "3gpp", mission: bool = True) -> Path:
    """Write ``towers.csv``, an empty ``buildings.geojson`` and ``aerial.toml`` into ``folder``; returns the area
    file."""
    folder = Path(folder)
    folder.mkdir(parents=True, exist_ok=True)
    (folder / "towers.csv").write_text(towers_csv())
    crs = {"type": "name", "properties": {"name": "urn:ogc:def:crs:EPSG::32635"}}
    (folder / "buildings.geojson").write_text(json.dumps({"type": "FeatureCollection", "crs": crs, "features": []}))
    path = folder / "aerial.toml"
    path.write_text(area_text(model, mission))
    return path


def main(argv: list[str] | None = None) -> Path:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("out", nargs="?", default=str(OUT), help=f"the folder to write (default {OUT})")
    p.add_argument("--model", choices=("3gpp", "physical"), default="3gpp", help="the link model of the area file")
    p.add_argument("--no-mission", action="store_true", help="write no mission")
    args = p.parse_args(argv)
    path = write_area(Path(args.out), args.model, not args.no_mission)
    print(path)
    return path


if __name__ == "__main__":
    main(sys.argv[1:])
