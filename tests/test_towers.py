"""Towers: OpenCelliD reading and filters, OSM telecom rows, clustering and the per-cell merge.

The small grids are in UTM 35N (EPSG:32635), cells of 10 m, south-west corner (X0, Y0), rows
counted from the north (docs/model.md §1).
"""

from __future__ import annotations

import dataclasses
import datetime as dt
import gzip
import time
from pathlib import Path

import geopandas as gpd
import numpy as np
import pandas as pd
import pytest
from pyproj import CRS, Transformer

from bvlos.config.rules import CellFilter
from bvlos.errors import DataWarning, InputError
from bvlos.grid import Grid
from bvlos.ingest.heights import building_heights
from bvlos.ingest.obstacles import rasterize_obstacles
from bvlos.ingest.towers import cluster_labels, filter_tower_rows, towers_from_cells
from bvlos.io.opencellid import COLUMNS, read_opencellid
from readers import read_osm_ingested as read_osm

UTM35 = CRS.from_epsg(32635)
X0, Y0 = 385000.0, 6671000.0
TO_LONLAT = Transformer.from_crs(UTM35, "EPSG:4326", always_xy=True)
MIDNIGHT_2025_06_01 = 1748736000  # 2025-06-01T00:00:00Z in unix seconds


def grid(cols: int = 5, rows: int = 5) -> Grid:
    return Grid.from_bounds((X0, Y0, X0 + 10 * cols, Y0 + 10 * rows), UTM35, 10.0, 40.0)


def rows_at(points: list[tuple[float, float]], **columns: list[object]) -> pd.DataFrame:
    """Source rows at metric offsets (x, y) from (X0, Y0), with extra columns."""
    lon, lat = TO_LONLAT.transform([X0 + p[0] for p in points], [Y0 + p[1] for p in points])
    frame = pd.DataFrame({"lon": lon, "lat": lat, **columns})
    if "source_id" not in frame:
        frame["source_id"] = [f"row-{i}" for i in range(len(frame))]
    if "radio" not in frame:
        frame["radio"] = "LTE"
    return frame


# ------------------------------------------------------------------------------ CellFilter
def test_cell_filter_normalises_and_validates() -> None:
    f = CellFilter(radio=["lte", "Nr"], mcc=[244], net=(91, "5"), min_samples=3, updated_after="2025-06-01")
    assert f.radio == ("LTE", "NR") and f.mcc == (244,) and f.net == (91, 5)
    assert f.updated_after == dt.date(2025, 6, 1) and f.active
    assert not CellFilter().active
    assert CellFilter(radio="gsm").radio == ("GSM",)
    with pytest.raises(dataclasses.FrozenInstanceError):
        f.radio = ("GSM",)  # type: ignore[misc]


@pytest.mark.parametrize(
    ("kwargs", "message"),
    [
        (
            {"radio": ["LTE", "4G"]},
            r"towers\.radio = \['LTE', '4G'\]: unknown radio '4G'; expected GSM, UMTS, LTE, NR, CDMA",
        ),
        ({"mcc": ["abc"]}, r"towers\.mcc = \['abc'\]: expected a list of int"),
        ({"net": [-1]}, r"towers\.net = \[-1\]: codes must be non-negative integers"),
        ({"min_samples": -1}, r"towers\.min_samples = -1: must be 0 or more"),
        ({"min_samples": 2.5}, r"towers\.min_samples = 2\.5: expected a whole number"),
        ({"updated_after": "2025-13-01"}, r"towers\.updated_after = '2025-13-01': expected a date such as"),
        ({"updated_after": 1748736000}, r"towers\.updated_after = 1748736000: expected a date such as"),
    ],
)
def test_cell_filter_errors(kwargs: dict[str, object], message: str) -> None:
    with pytest.raises(InputError, match=message):
        CellFilter(**kwargs)  # type: ignore[arg-type]


def cells_table() -> pd.DataFrame:
    # eight OpenCelliD-like rows; which criterion drops each is written beside it
    return pd.DataFrame(
        {
            "radio": ["LTE", "GSM", "LTE", "LTE", "LTE", "NR", "LTE", "UMTS"],
            "mcc": [244, 244, 246, 244, 244, 244, 244, 244],
            "net": [91, 91, 91, 5, 91, 12, 91, 91],
            "samples": [10, 10, 10, 10, 2, 10, 10, 10],
            "updated": [MIDNIGHT_2025_06_01] * 6 + [MIDNIGHT_2025_06_01 - 1, MIDNIGHT_2025_06_01],
            "source_id": [f"c{i}" for i in range(8)],
        }
    )


def test_filter_cells_counts_per_criterion() -> None:
    cells = cells_table()
    flt = CellFilter(radio=["LTE", "NR"], mcc=[244], net=[91, 12], min_samples=5, updated_after=dt.date(2025, 6, 1))
    kept, dropped = filter_tower_rows(cells, flt)
    # c1 GSM, c7 UMTS: radio; c2 mcc 246; c3 net 5; c4 2 samples; c6 one second before midnight
    assert kept["source_id"].tolist() == ["c0", "c5"]
    assert dropped == {"radio": 2, "mcc": 1, "net": 1, "min_samples": 1, "updated_after": 1}
    assert kept.index.tolist() == [0, 1]
    # a row counts under the first criterion it fails: c1 is GSM and would also fail net=[5]
    _, dropped = filter_tower_rows(cells, CellFilter(radio=["LTE"], net=[5]))
    assert dropped == {"radio": 3, "net": 4}


def test_filter_cells_nothing_set_and_missing_values() -> None:
    cells = cells_table()
    kept, dropped = filter_tower_rows(cells, CellFilter())
    assert len(kept) == 8 and dropped == {}
    # OSM rows have no mcc, net, samples or update time, and here no radio: each criterion passes them
    osm = pd.DataFrame({"radio": [None, "GSM", "GSM,LTE"], "source_id": ["osm-node-1", "osm-node-2", "osm-node-3"]})
    kept, dropped = filter_tower_rows(
        osm, CellFilter(radio=["LTE"], mcc=[244], net=[91], min_samples=5, updated_after="2025-01-01")
    )
    assert kept["source_id"].tolist() == ["osm-node-1", "osm-node-3"]  # unknown radio, or LTE among others
    assert dropped == {"radio": 1, "mcc": 0, "net": 0, "min_samples": 0, "updated_after": 0}


# ------------------------------------------------------------------------------ clustering
def test_cluster_labels_chains_and_order() -> None:
    # (0,0)-(3,0)-(6,0) chain within 4 m although the ends are 6 m apart; (100,0) alone;
    # (50,0) and (52,0) a pair. Labels follow the first point of each site.
    x = np.array([100.0, 0.0, 50.0, 3.0, 52.0, 6.0])
    y = np.zeros(6)
    assert cluster_labels(x, y, 4.0).tolist() == [0, 1, 2, 1, 2, 1]
    assert cluster_labels(x, y, 2.5).tolist() == [0, 1, 2, 3, 2, 4]  # 3 m links break, 2 m stays
    assert cluster_labels(x, y, 0.0).tolist() == [0, 1, 2, 3, 4, 5]
    assert cluster_labels(x[:0], y[:0], 4.0).tolist() == []


def test_towers_cluster_before_the_cell_merge() -> None:
    # two sectors 3 m apart across the boundary x = 20 (cells 1 and 2 of row 2), and a third
    # row 30 m away. Alone they make three towers; clustered within 5 m the pair sits at its mean
    # (20.5, 25) in cell (2, 2) and becomes one tower.
    cells = rows_at(
        [(19.0, 25.0), (22.0, 25.0), (45.0, 25.0)],
        radio=["LTE", "GSM", "LTE"],
        net=[91, 5, 91],
        source_id=["a", "b", "c"],
    )
    plain = towers_from_cells(cells, grid(), reach=0)
    assert list(zip(plain.col, plain.row, strict=True)) == [(1, 2), (2, 2), (4, 2)]
    clustered = towers_from_cells(cells, grid(), reach=0, cluster_radius_m=5.0)
    t = clustered.table
    assert list(zip(clustered.col, clustered.row, strict=True)) == [(2, 2), (4, 2)]
    assert t["rows"].tolist() == [2, 1]
    assert t["radio"].tolist() == ["GSM,LTE", "LTE"]
    assert t["operators"].tolist() == [["5", "91"], ["91"]]
    assert t["source_ids"].tolist() == [["a", "b"], ["c"]]
    assert list(t.columns) == [
        "tower_id", "col", "row", "lon", "lat", "rows", "radio", "operators", "source_ids",
        "carrier", "carrier_name", "azimuths_deg", "downtilt_deg", "height_m", "power_dbm",
    ]  # fmt: skip
    # one cell, two carriers: merged (the paper preset), carrier -1
    assert t["carrier"].tolist() == [-1, 1] and t["carrier_name"].tolist() == ["", "?-91 LTE"]
    with pytest.raises(InputError, match=r"towers\.cluster_radius_m = -1\.0: must be 0 or a positive"):
        towers_from_cells(cells, grid(), reach=0, cluster_radius_m=-1.0)


def test_towers_merge_osm_and_opencellid_rows() -> None:
    # an OpenCelliD cell and an OSM antenna in cell (0, 0); an OSM mast alone in cell (3, 4)
    cells = rows_at(
        [(5.0, 45.0), (6.0, 46.0), (35.0, 5.0)],
        radio=["LTE", None, None],
        net=[91, np.nan, np.nan],
        operator=[None, "Elisa", None],
        source_id=["LTE-244-91-1-2", "osm-node-7", "osm-node-8"],
    )
    t = towers_from_cells(cells, grid(), reach=0).table
    assert t["radio"].tolist() == ["LTE", "unknown"]
    assert t["operators"].tolist() == [["91", "Elisa"], []]
    assert t["source_ids"].tolist() == [["LTE-244-91-1-2", "osm-node-7"], ["osm-node-8"]]


def test_towers_reach_and_no_rows() -> None:
    # a row 25 m west of the box (column -3) is kept with reach 3, not with reach 2
    cells = rows_at([(-25.0, 25.0)])
    assert towers_from_cells(cells, grid(), reach=3).col.tolist() == [-3]
    assert len(towers_from_cells(cells, grid(), reach=2)) == 0
    empty = towers_from_cells(cells.iloc[:0], grid(), reach=2, cluster_radius_m=10.0)
    assert len(empty) == 0 and "operators" in empty.table


# ------------------------------------------------------------------------------ read_opencellid
HEADER = ",".join(COLUMNS)
LINES = [
    "LTE,244,91,4010,35980063,0,24.9,60.17,1000,36,1,1397991100,1746688502,0",
    "GSM,244,5,9114,5030,0,24.95,60.16,1000,11,1,1407669546,1741962133,0",
]


def test_read_opencellid_header_and_gzip_without_header(tmp_path: Path) -> None:
    with_header = tmp_path / "cells.csv"
    with_header.write_text("\n".join([HEADER, *LINES]) + "\n")
    bare = tmp_path / "cells.csv.gz"
    bare.write_bytes(gzip.compress(("\n".join(LINES) + "\n").encode()))
    a, b = read_opencellid(with_header), read_opencellid(bare)
    pd.testing.assert_frame_equal(a, b)
    assert a["source_id"].tolist() == ["LTE-244-91-4010-35980063", "GSM-244-5-9114-5030"]
    assert a["source"].tolist() == ["opencellid"] * 2
    assert a["lon"].dtype == np.float64


def test_read_opencellid_bad_rows_and_files(tmp_path: Path) -> None:
    path = tmp_path / "cells.csv"
    path.write_text("\n".join([HEADER, *LINES, "LTE,244,91,1,2,0,,60.1,1000,1,1,0,0,0"]) + "\n")
    with pytest.warns(DataWarning, match=r"cells\.csv: 1 rows without a valid lon/lat dropped"):
        assert len(read_opencellid(path)) == 2
    short = tmp_path / "short.csv"
    short.write_text("radio,mcc,lon,lat\nLTE,244,24.9,60.1\n")
    with pytest.raises(InputError, match=r"short\.csv: OpenCelliD CSV lacks column\(s\) net, area, cell"):
        read_opencellid(short)
    with pytest.raises(InputError, match=r"missing\.csv: cannot read the OpenCelliD file"):
        read_opencellid(tmp_path / "missing.csv")


# ------------------------------------------------------------------------------ real files
@pytest.mark.realdata
def test_real_region_csv_filters(real_data: Path) -> None:
    cells = read_opencellid(real_data / "helsinki" / "opencellid_helsinki_region.csv")
    assert len(cells) == 7575
    lte, dropped = filter_tower_rows(cells, CellFilter(radio=["LTE"]))
    assert len(lte) == 7334 and dropped == {"radio": 241}
    gsm, dropped = filter_tower_rows(cells, CellFilter(radio=["GSM"]))
    assert len(gsm) == 185 and dropped == {"radio": 7390}
    # Telia LTE with 10+ samples updated since June 2025
    flt = CellFilter(radio=["LTE"], net=[91], min_samples=10, updated_after=dt.date(2025, 6, 1))
    kept, dropped = filter_tower_rows(cells, flt)
    assert dropped == {"radio": 241, "net": 4853, "min_samples": 814, "updated_after": 369}
    assert len(kept) == 7575 - sum(dropped.values()) == 1298


@pytest.mark.realdata
def test_real_finland_file(real_data: Path) -> None:
    cells = read_opencellid(real_data / "finland" / "opencellid_244_finland.csv.gz")  # no header, gzip
    assert len(cells) == 33615
    assert cells["radio"].value_counts().to_dict() == {"LTE": 31570, "GSM": 1512, "UMTS": 463, "NR": 70}
    kept, dropped = filter_tower_rows(cells, CellFilter(mcc=[244]))
    assert len(kept) == 33615 and dropped == {"mcc": 0}
    _, dropped = filter_tower_rows(cells, CellFilter(mcc=[238]))  # Denmark: none
    assert dropped == {"mcc": 33615}
    nr, _ = filter_tower_rows(cells, CellFilter(mcc=[244], radio=["NR"]))
    assert len(nr) == 70


@pytest.mark.realdata
def test_real_clustering_merges_sectors(real_data: Path) -> None:
    cells = read_opencellid(real_data / "helsinki" / "opencellid_helsinki_centre.csv")
    box = Grid.from_bbox([24.93018, 60.15916, 24.95841, 60.18411], 10.0, 120.0)
    # 345 cells at 327 distinct positions (OpenCelliD rounds to 1e-4°: 5.55 m of longitude,
    # 11.1 m of latitude here); 321 ground cells hold them
    assert len(set(zip(cells["lon"], cells["lat"], strict=True))) == 327
    plain = towers_from_cells(cells, box, reach=12)
    assert len(plain) == 321
    # within 6 m, the cells one longitude step (5.55 m) apart join: 317 sites, one tower each
    x, y = box.from_lonlat(cells["lon"].to_numpy(), cells["lat"].to_numpy())
    assert cluster_labels(np.asarray(x), np.asarray(y), 6.0).max() + 1 == 317
    clustered = towers_from_cells(cells, box, reach=12, cluster_radius_m=6.0)
    assert len(clustered) == 317 and clustered.table["rows"].sum() == 345
    ids = [i for ids in clustered.table["source_ids"] for i in ids]
    assert sorted(ids) == sorted(cells["source_id"])  # every row kept once
    # operators per tower: 10 sites carry two operators' cells
    assert clustered.table["operators"].map(len).value_counts().to_dict() == {1: 307, 2: 10}


@pytest.mark.realdata
def test_real_osm_telecom_with_opencellid(real_data: Path) -> None:
    osm = read_osm(real_data / "helsinki" / "helsinki_centre_large.osm.pbf", buildings=False, obstacles=False)
    cells = read_opencellid(real_data / "helsinki" / "opencellid_helsinki_centre.csv")
    box = Grid.from_bbox([24.93018, 60.15916, 24.95841, 60.18411], 10.0, 120.0)
    towers = towers_from_cells(pd.concat([cells, osm.telecom], ignore_index=True), box, reach=12)
    # the 8 OSM sites stand in cells of their own: 321 + 8 towers
    assert len(towers) == 329
    assert towers.table["radio"].value_counts().to_dict() == {"LTE": 320, "unknown": 8, "GSM": 1}


@pytest.mark.realdata
def test_real_ingest_time(real_data: Path) -> None:
    # the ingest budget: the whole ingest of the large extract + region CSV (+ HSY raster) under 5 s;
    # here reading, heights and rasterising on a 10 m grid over the extract's bbox, and the CSV
    bbox = (24.93018, 60.15916, 24.95841, 60.18411)
    box = Grid.from_bbox(bbox, 10.0, 120.0)
    start = time.perf_counter()
    osm = read_osm(real_data / "helsinki" / "helsinki_centre_large.osm.pbf", bbox)
    heights, _ = building_heights(osm.buildings)
    layer = pd.concat(
        [osm.buildings.assign(height=heights)[["height", "geometry"]], osm.obstacles[["height", "geometry"]]],
        ignore_index=True,
    )
    h = rasterize_obstacles(gpd.GeoDataFrame(layer, geometry="geometry", crs=4326), box)
    cells, _ = filter_tower_rows(
        read_opencellid(real_data / "helsinki" / "opencellid_helsinki_region.csv"), CellFilter(radio=["LTE"])
    )
    towers = towers_from_cells(pd.concat([cells, osm.telecom], ignore_index=True), box, reach=12, cluster_radius_m=6.0)
    elapsed = time.perf_counter() - start
    assert h.shape == (283, 166) and h.max() == 74.0 and len(towers) > 300
    assert elapsed < 5.0, f"ingest took {elapsed:.2f} s"
