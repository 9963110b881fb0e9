"""Towers per carrier (operator, radio, band) and the CSV's antenna columns (azimuth, downtilt, height, power).

Hand-checked on a five-row CSV: one mast in ground cell (8, 3) of the small area carries three LTE sectors of
operator 244-91 (azimuths 30, 150, 270) and one LTE sector of 244-5 (azimuth 90); a second 244-91 LTE cell stands
alone in cell (13, 3).
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pandas as pd
import pytest
from pyproj import CRS

import bvlos.workflow.missions as missions
from bvlos.cli import main
from bvlos.config.parameters import RADIO_PROFILES
from bvlos.errors import InputError
from bvlos.grid import Grid
from bvlos.ingest.towers import towers_from_cells
from bvlos.io.opencellid import read_opencellid
from bvlos.model.transmitters import Transmitters, transmitters_from_towers
from conftest import SMALL_CELL, SMALL_CRS, SMALL_SIDE, SMALL_X0, SMALL_Y0, cell_lonlat, write_small_area

HEADER = "radio,mcc,net,area,cell,unit,lon,lat,range,samples,changeable,created,updated,averageSignal"
SITE = "azimuth_deg,downtilt_deg,height_m,power_dbm,band"


def csv_rows(site: list[str]) -> str:
    """The test CSV: rows at cells (8, 3) x4 and (13, 3), each with its ``SITE`` fields (comma-joined text)."""
    cells = [(8, 3, 91, 1), (8, 3, 91, 2), (8, 3, 91, 3), (8, 3, 5, 4), (13, 3, 91, 5)]
    lines = [f"{HEADER},{SITE}"]
    for (c, r, net, cell), extra in zip(cells, site, strict=True):
        lon, lat = cell_lonlat(c, r)
        lines.append(f"LTE,244,{net},1,{cell},0,{lon:.8f},{lat:.8f},1000,5,1,1600000000,1600000000,0,{extra}")
    return "\n".join(lines) + "\n"


MISSION = ("along-row-4", (8, 4, 20.0), (13, 4, 20.0))
GOOD = ["30,6,25,46,3", "150,8,25,46,3", "270,,35,43,3", "90,,,,", ",,,,"]


def small_grid() -> Grid:
    box = (SMALL_X0, SMALL_Y0, SMALL_X0 + SMALL_SIDE, SMALL_Y0 + SMALL_SIDE)
    return Grid.from_bounds(box, CRS.from_user_input(SMALL_CRS), SMALL_CELL, 40.0)


def test_reads_the_antenna_columns(tmp_path: Path) -> None:
    path = tmp_path / "cells.csv"
    path.write_text(csv_rows(GOOD))
    cells = read_opencellid(path)
    assert cells["azimuth_deg"].tolist()[:4] == [30.0, 150.0, 270.0, 90.0] and np.isnan(cells["azimuth_deg"][4])
    assert cells["downtilt_deg"].tolist()[:2] == [6.0, 8.0] and cells["downtilt_deg"][2:].isna().all()
    assert cells["height_m"].tolist()[:3] == [25.0, 25.0, 35.0] and cells["power_dbm"].tolist()[:3] == [46, 46, 43]
    assert cells["band"].tolist() == ["3", "3", "3", None, None]
    # semicolon-separated with decimal commas: 12,5 is 12.5
    semi = tmp_path / "semi.csv"
    lines = csv_rows(["12.5,2.5,,,n78", ",,,,", ",,,,", ",,,,", ",,,,"]).splitlines()
    semi.write_text("\n".join(line.replace(",", ";").replace(".", ",") for line in lines) + "\n")
    cells = read_opencellid(semi)
    assert cells["azimuth_deg"][0] == 12.5 and cells["downtilt_deg"][0] == 2.5 and cells["band"][0] == "N78"
    # a file without them: NaN and None
    plain = tmp_path / "plain.csv"
    plain.write_text("\n".join(line.rsplit(",", 5)[0] for line in csv_rows(GOOD).splitlines()) + "\n")
    cells = read_opencellid(plain)
    assert cells[["azimuth_deg", "downtilt_deg", "height_m", "power_dbm"]].isna().all().all()
    assert cells["band"].isna().all()


def test_two_operators_at_one_mast_make_two_towers(tmp_path: Path) -> None:
    path = tmp_path / "cells.csv"
    path.write_text(csv_rows(GOOD))
    cells = read_opencellid(path)
    towers = towers_from_cells(cells, small_grid(), reach=0, by_carrier=True)
    t = towers.table
    # carriers numbered in the order of their names: 244-5 LTE 0, 244-91 LTE 1, 244-91 LTE 3 2; cell (8, 3) holds
    # 244-5 and 244-91 band 3, cell (13, 3) 244-91 without a band
    assert list(zip(towers.col, towers.row, strict=True)) == [(8, 3), (8, 3), (13, 3)]
    assert t["carrier_name"].tolist() == ["244-5 LTE", "244-91 LTE 3", "244-91 LTE"]
    assert t["carrier"].tolist() == [0, 2, 1]
    assert t["operators"].tolist() == [["5"], ["91"], ["91"]]
    assert t["rows"].tolist() == [1, 3, 1]
    assert t["azimuths_deg"].tolist() == [[90.0], [30.0, 150.0, 270.0], []]
    # medians: tilt of (6, 8) = 7; height of (25, 25, 35) = 25; power of (46, 46, 43) = 46
    assert t["downtilt_deg"].tolist()[1] == 7.0 and np.isnan(t["downtilt_deg"][0]) and np.isnan(t["downtilt_deg"][2])
    assert t["height_m"].tolist()[1] == 25.0 and t["power_dbm"].tolist()[1] == 46.0
    assert t["height_m"][[0, 2]].isna().all() and t["power_dbm"][[0, 2]].isna().all()
    # the paper preset's merge: one tower per cell, the mixed one on carrier -1 with every sector
    merged = towers_from_cells(cells, small_grid(), reach=0).table
    assert merged["rows"].tolist() == [4, 1] and merged["carrier"].tolist() == [-1, 1]
    assert merged["azimuths_deg"].tolist() == [[30.0, 90.0, 150.0, 270.0], []]


def test_osm_rows_are_a_carrier_of_their_own() -> None:
    lon, lat = cell_lonlat(8, 3)
    cells = pd.DataFrame(
        {
            "radio": ["LTE", "LTE", None, "GSM,LTE"],
            "mcc": [244, np.nan, np.nan, np.nan],
            "net": [91, np.nan, np.nan, np.nan],
            "operator": [None, "Telia", None, "telia "],
            "lon": [lon] * 4,
            "lat": [lat] * 4,
            "source_id": ["LTE-244-91-1-1", "osm-node-1", "osm-node-2", "osm-node-3"],
        }
    )
    t = towers_from_cells(cells, small_grid(), reach=0, by_carrier=True).table
    assert t["carrier_name"].tolist() == ["244-91 LTE", "osm: ?", "osm:telia GSM,LTE", "osm:telia LTE"]
    assert t["source_ids"].tolist() == [["LTE-244-91-1-1"], ["osm-node-2"], ["osm-node-3"], ["osm-node-1"]]


def test_transmitters_from_the_towers(tmp_path: Path) -> None:
    path = tmp_path / "cells.csv"
    path.write_text(csv_rows(GOOD))
    towers = towers_from_cells(read_opencellid(path), small_grid(), reach=0, by_carrier=True)
    tx = transmitters_from_towers(towers.table)
    lte = RADIO_PROFILES["LTE"]
    assert tx.carrier.tolist() == [0, 2, 1]
    assert tx.tx_power_dbm.tolist() == [lte.tx_power_dbm, 46.0, lte.tx_power_dbm]
    assert tx.antenna_height_m.tolist() == [lte.antenna_height_m, 25.0, lte.antenna_height_m]
    assert tx.azimuth_deg is not None and tx.azimuth_deg.shape == (3, 3)
    np.testing.assert_array_equal(tx.azimuth_deg, [[90, np.nan, np.nan], [30, 150, 270], [np.nan] * 3])
    assert tx.downtilt_deg is not None
    np.testing.assert_array_equal(tx.downtilt_deg, [np.nan, 7.0, np.nan])
    # kept through the copies
    raised = tx.with_antenna_height(40.0).with_carrier([5, 5, 6])
    assert raised.antenna_height_m.tolist() == [40.0] * 3 and raised.carrier.tolist() == [5, 5, 6]
    np.testing.assert_array_equal(raised.azimuth_deg, tx.azimuth_deg)  # type: ignore[arg-type]
    np.testing.assert_array_equal(raised.downtilt_deg, tx.downtilt_deg)  # type: ignore[arg-type]
    # without any: None; a merged tower (carrier -1) keeps the frequency in kHz
    plain = transmitters_from_towers(towers_from_cells(read_opencellid(path), small_grid(), reach=0).table.assign(
        azimuths_deg=[[], []], downtilt_deg=np.nan))  # fmt: skip
    assert plain.azimuth_deg is None and plain.downtilt_deg is None
    assert plain.carrier.tolist() == [1_800_000, 1]
    with pytest.raises(ValueError, match=r"azimuth_deg must have the shape \(T, S\)"):
        Transmitters.from_profiles([lte]).__class__(
            **{k: np.array([1.0]) for k in ("tx_power_dbm", "antenna_gain_dbi", "frequency_mhz", "antenna_height_m",
                                            "reference_offset_db", "noise_dbm", "sinr_threshold_db")},
            azimuth_deg=np.array([30.0]),
        )  # fmt: skip


def test_physical_run_splits_the_mast_and_passes_the_antennas(tmp_path, capsys, monkeypatch) -> None:
    area = write_small_area(tmp_path / "src", [MISSION], extra='[link]\nmodel = "physical"')
    (area.parent / "towers.csv").write_text(csv_rows(GOOD))
    seen = {}
    real = missions.cube_links

    def spy(free, col, row, tx, *args, **kwargs):  # noqa: ANN001, ANN202
        seen["tx"] = tx
        return real(free, col, row, tx, *args, **kwargs)

    monkeypatch.setattr(missions, "cube_links", spy)
    assert main(["-q", "route", str(area), "--out", str(tmp_path / "out")]) == 0
    props = [f["properties"] for f in json.loads((tmp_path / "out" / "towers.geojson").read_text())["features"]]
    assert [(p["col"], p["row"], p["carrier"], p["carrier_name"]) for p in props] == [
        (8, 3, 0, "244-5 LTE"), (8, 3, 2, "244-91 LTE 3"), (13, 3, 1, "244-91 LTE"),
    ]  # fmt: skip
    assert [p["azimuths_deg"] for p in props] == [[90.0], [30.0, 150.0, 270.0], []]
    assert [(p["downtilt_deg"], p["height_m"], p["power_dbm"]) for p in props] == [
        (None, None, None), (7.0, 25.0, 46.0), (None, None, None),
    ]  # fmt: skip
    tx = seen["tx"]
    assert tx.carrier.tolist() == [0, 2, 1] and tx.tx_power_dbm[1] == 46.0
    # the given 25 m stays (no rooftop rule); the others keep the profile's 30 m on open ground
    assert tx.antenna_height_m.tolist() == [30.0, 25.0, 30.0]
    np.testing.assert_array_equal(tx.azimuth_deg[1], [30.0, 150.0, 270.0])
    # the same towers back from the stage cache (the second run reads the towers stage: Parquet, lists as JSON)
    cache = tmp_path / "cache"
    for run in ("a", "b"):
        assert main(["-q", "route", str(area), "--out", str(tmp_path / run), "--cache", str(cache)]) == 0
    assert (tmp_path / "b" / "towers.geojson").read_text() == (tmp_path / "out" / "towers.geojson").read_text()


def test_paper_run_keeps_one_tower_per_cell(tmp_path, capsys) -> None:
    area = write_small_area(tmp_path / "src", [MISSION])
    (area.parent / "towers.csv").write_text(csv_rows(GOOD))
    assert main(["-q", "route", str(area), "--out", str(tmp_path / "out")]) == 0
    props = [f["properties"] for f in json.loads((tmp_path / "out" / "towers.geojson").read_text())["features"]]
    assert [(p["col"], p["row"], p["carrier"], p["operators"]) for p in props] == [
        (8, 3, -1, ["5", "91"]), (13, 3, 1, ["91"]),
    ]  # fmt: skip


@pytest.mark.parametrize(
    ("row", "fields", "column", "value"),
    [
        (0, "360,6,25,46,3", "azimuth_deg", "360"),
        (1, "-1,6,25,46,3", "azimuth_deg", "-1"),
        (2, "30,31,25,46,3", "downtilt_deg", "31"),
        (3, "30,-10.5,25,46,3", "downtilt_deg", "-10.5"),
        (4, "30,6,-2,46,3", "height_m", "-2"),
        (0, "30,6,25,abc,3", "power_dbm", "abc"),
        (1, "30,6,25,inf,3", "power_dbm", "inf"),
        (2, "30,6,25,61,3", "power_dbm", "61"),
    ],
)
def test_bad_antenna_values_exit_2_in_one_line(tmp_path, capsys, row, fields, column, value) -> None:
    area = write_small_area(tmp_path / "src", [MISSION])
    site = list(GOOD)
    site[row] = fields
    (area.parent / "towers.csv").write_text(csv_rows(site))
    out = tmp_path / "out"
    assert main(["route", str(area), "--out", str(out)]) == 2
    err = capsys.readouterr().err.strip()
    assert "\n" not in err and "Traceback" not in err
    assert err.startswith("bvlos: error: ") and f"towers.csv: column {column}, line {row + 2}: {value!r}" in err
    assert "correct it or leave the field empty" in err
    assert not out.exists()


def test_bad_value_message() -> None:
    with pytest.raises(InputError, match=r"x\.csv: column azimuth_deg, line 3: '400' is not the sector's boresight"):
        path = Path(__file__).parent / "x.csv"
        try:
            path.write_text(csv_rows(["30,,,,", "400,,,,", ",,,,", ",,,,", ",,,,"]))
            read_opencellid(path)
        finally:
            path.unlink()


@pytest.mark.realdata
def test_helsinki_region_towers_per_carrier(real_data: Path) -> None:
    cells = read_opencellid(real_data / "helsinki" / "opencellid_helsinki_region.csv")
    assert len(cells) == 7575 and cells["azimuth_deg"].isna().all()  # OpenCelliD has no antenna columns
    box = Grid.from_bbox([24.4984, 60.1138, 25.2475, 60.3988], 10.0, 120.0)  # every row's cell
    merged = towers_from_cells(cells, box, reach=0)
    split = towers_from_cells(cells, box, reach=0, by_carrier=True)
    # 7,381 ground cells hold rows; 71 of them mix carriers; split they give 7,453 towers
    assert len(merged) == 7381 and int((merged.table["carrier"] < 0).sum()) == 71
    assert len(split) == 7453 and split.table["rows"].sum() == 7575
    # 3 operators (Elisa 5, DNA 12, Telia 91) x 3 radios (GSM, UMTS, LTE); no band column
    assert split.table["carrier"].nunique() == 9
    assert sorted(split.table["carrier_name"].unique()) == [
        f"244-{net} {radio}" for net in (12, 5, 91) for radio in ("GSM", "LTE", "UMTS")
    ]
    # clustered within 50 m (the sectors of one mast): 4,778 sites merged, 5,881 towers split
    assert len(towers_from_cells(cells, box, reach=0, cluster_radius_m=50.0)) == 4778
    assert len(towers_from_cells(cells, box, reach=0, cluster_radius_m=50.0, by_carrier=True)) == 5881
