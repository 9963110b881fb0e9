"""Risk results everywhere a user looks, and one name per quantity (issue 22, items 4 and 7), through the CLI.

The small area of conftest.py (20 × 20 cells of 10 m, 4 levels, 1.6 residents in every cell, towers along row 3)
with ``[risk]`` (budget 1e-5 per flight hour, iGRC at most 7: the route along row 3 has iGRC 7, its footprint too)
and without, each with a mission that has no route.
"""

from __future__ import annotations

import contextlib
import csv
import io
import json
import math
import xml.etree.ElementTree as ET
from pathlib import Path

import pytest

import bvlos
from bvlos.cli import main
from bvlos.export.maps import BUDGET_LABEL, overview_figure, profile_figure
from bvlos.export.summary import COLUMNS, RISK_COLUMNS, probability_text
from bvlos.export.vectors import route_legs
from conftest import OK_MISSION, write_small_area

RISK = "[risk]\nmax_fatality_rate_per_hour = 1e-5\nmax_igrc = 7\n"
NO_ROUTE = ("to-the-dark-corner", (3, 3, 20.0), (18, 12, 20.0))  # the goal sees no tower
#: The cell path's figures: the paper's names, in routes.geojson only.
CELL_PATH = ("dependability", "ground_safeness", "link_reliability", "handover_success", "handovers")


@pytest.fixture(scope="module")
def runs(tmp_path_factory: pytest.TempPathFactory) -> dict[str, tuple[Path, Path, str]]:
    """``bvlos route`` on the small area with and without ``[risk]``: name -> (area file, out folder, stdout)."""
    base = tmp_path_factory.mktemp("riskcols")
    out: dict[str, tuple[Path, Path, str]] = {}
    for name, extra in (("risk", RISK), ("plain", "")):
        area = write_small_area(base / name, [OK_MISSION, NO_ROUTE], extra=extra)
        folder = base / f"out-{name}"
        buf = io.StringIO()
        with contextlib.redirect_stdout(buf):
            code = main(["-q", "route", str(area), "--out", str(folder)])
        assert code == 1  # no route
        out[name] = (area, folder, buf.getvalue())
    return out


def summary(folder: Path) -> tuple[list[str], list[dict[str, str]]]:
    with (folder / "summary.csv").open(newline="", encoding="utf-8") as f:
        reader = csv.DictReader(f)
        rows = list(reader)
        return list(reader.fieldnames or []), rows


def routes(folder: Path) -> list[dict]:
    return [f["properties"] for f in json.loads((folder / "routes.geojson").read_text())["features"]]


def test_risk_columns_with_risk_and_not_without(runs) -> None:
    head, rows = summary(runs["risk"][1])
    assert head == [
        *COLUMNS[:-1], "expected_fatalities", "max_fatality_rate_per_hour", "igrc",
        "footprint_max_population_density_per_km2", "footprint_igrc", "reason",
    ]  # fmt: skip
    ok, dark = rows
    props = routes(runs["risk"][1])[0]
    assert ok["igrc"] == "7" and props["igrc"] == 7 and ok["status"] == "ok"
    assert ok["footprint_igrc"] == "7" and props["footprint_igrc"] == 7
    assert props["footprint_reach_m"] == 103.0  # at 30 m: 10 + 40 + (30 + 10 + 13), docs/utm.md
    assert float(ok["expected_fatalities"]) == props["expected_fatalities"] > 0
    assert float(ok["max_fatality_rate_per_hour"]) == props["max_fatality_rate_per_hour"] < 1e-5  # within budget
    assert dark["igrc"] == dark["expected_fatalities"] == ""
    head, _ = summary(runs["plain"][1])
    assert head == list(COLUMNS) and not set(RISK_COLUMNS) & set(head)


def test_the_table_shows_the_risk_columns_and_says_what_they_are(runs) -> None:
    lines = runs["risk"][2].splitlines()
    assert lines[0].split("  ")[0] == "mission" and lines[0].endswith("fatalities  max rate/h  iGRC")
    props = routes(runs["risk"][1])[0]
    cells = lines[2].split()
    assert cells[:2] == ["along-row-3", "ok"]
    assert cells[2] == probability_text(props["flown_dependability"])  # e.g. 4.9e-07: plain scientific notation
    assert cells[3] == probability_text(props["flown_link_reliability"])
    assert cells[4] == f"{1 - props['flown_ground_safeness']:.2g}"  # the ground risk, 1 − P_GS
    assert cells[-3:] == [f"{props['expected_fatalities']:.2g}", f"{props['max_fatality_rate_per_hour']:.2g}", "7"]
    assert lines[4].startswith("dependability = link × handover × (1 − ground risk), all of the flown line")
    assert "(budget 1e-05)" in lines[5] and "iGRC: SORA intrinsic ground-risk class (at most 7)" in lines[5]
    plain = runs["plain"][2].splitlines()
    assert plain[0].endswith("climb m  time") and "fatalities" not in runs["plain"][2]
    assert plain[4].startswith("dependability = ") and not plain[5].startswith("fatalities")


def test_an_underflowed_probability_is_printed_from_its_log10() -> None:
    assert probability_text(0.0, -345.1) == "7.94e-346"
    assert probability_text(0.0, -345.9999) == "1e-346"  # 9.9997 rounds to 10: one decade up
    assert probability_text(4.9e-7, math.log10(4.9e-7)) == "4.9e-07" and probability_text(0.98496) == "0.985"
    assert probability_text(None) == "-" and probability_text(0.0) == "0"


@pytest.mark.parametrize("name", ["risk", "plain"])
def test_every_name_of_summary_csv_has_the_same_value_in_routes_geojson(runs, name) -> None:
    """A column of summary.csv is the routes.geojson property of the same name, value for value (missions without
    a route included); the cell path's figures are only in routes.geojson, under the paper's names."""
    head, rows = summary(runs[name][1])
    features = routes(runs[name][1])
    assert len(rows) == len(features) == 2
    for row, props in zip(rows, features, strict=True):
        for column in head:
            assert column in props, column
            value, csv_text = props[column], row[column]
            if value is None:
                assert csv_text == "", (row["mission"], column, csv_text)
            elif isinstance(value, str):
                assert csv_text == value, (row["mission"], column)
            else:
                assert float(csv_text) == value, (row["mission"], column, csv_text, value)
    ok = features[0]
    assert ok["flown_link_reliability"] != ok["link_reliability"]  # two quantities, two names
    assert not set(CELL_PATH) - {"dependability"} & set(head)


def test_verify_reads_the_flown_names(runs, capsys) -> None:
    area, folder, _ = runs["plain"]
    assert main(["-q", "verify", str(area), str(folder / "routes.geojson")]) == 0
    data = json.loads((folder / "routes.geojson").read_text())
    props = data["features"][0]["properties"]
    props["flown_link_reliability"] *= 1.01
    bad = folder.parent / "bad.geojson"
    bad.write_text(json.dumps(data))
    capsys.readouterr()
    assert main(["-q", "verify", str(area), str(bad)]) == 1
    assert "reports flown_link_reliability = " in capsys.readouterr().out
    del props["flown_ground_safeness"]
    bad.write_text(json.dumps(data))
    assert main(["-q", "verify", str(area), str(bad)]) == 1
    assert "not checkable: flown_ground_safeness missing" in capsys.readouterr().out


def test_batch_summary_names_the_flown_line(runs, tmp_path) -> None:
    area = runs["plain"][0]
    assert main(["-q", "batch", str(area), "--out", str(tmp_path / "b"), "--workers", "1"]) == 1
    with (tmp_path / "b" / "batch_summary.csv").open(newline="", encoding="utf-8") as f:
        rows = list(csv.DictReader(f))
    props = routes(tmp_path / "b" / "small")
    assert float(rows[0]["flown_dependability"]) == props[0]["flown_dependability"]
    assert float(rows[0]["log10_flown_dependability"]) == props[0]["log10_flown_dependability"]
    assert int(rows[0]["flown_handovers"]) == props[0]["flown_handovers"]
    assert float(rows[0]["dependability"]) == props[0]["dependability"]  # the cell path's
    assert int(rows[0]["handovers"]) == props[0]["handovers"]


def _project_layer(folder: Path, source: str) -> tuple[ET.Element | None, ET.Element | None]:
    root = ET.parse(folder / "project.qgs").getroot()
    layer = next((e for e in root.iter("maplayer") if e.findtext("datasource") == source), None)
    tree = next((e for e in root.iter("layer-tree-layer") if e.get("source") == source), None)
    return layer, tree


def test_risk_rate_is_styled_in_the_project_with_the_budget_a_class_break(runs) -> None:
    folder = runs["risk"][1]
    layer, tree = _project_layer(folder, "./layers/risk_rate.tif")
    assert layer is not None and tree is not None and tree.get("checked") == "Qt::Unchecked"
    renderer = layer.find("pipe/rasterrenderer")
    assert renderer is not None and renderer.get("type") == "singlebandpseudocolor" and renderer.get("band") == "4"
    shader = renderer.find("rastershader/colorrampshader")
    assert shader is not None and shader.get("colorRampType") == "DISCRETE"
    items = [(float(i.get("value", "nan")), i.get("label"), i.get("color")) for i in shader.iter("item")]
    values = [v for v, _, _ in items]
    # one class per decade (a log scale) over the rates of level 4, the budget a break, a class above it
    assert values == [1e-7, 1e-6, 1e-5, 1e-4]
    budget = items[2]
    assert budget[1] == "1e-06 – 1e-05 per flight hour (up to the budget)"
    assert items[3][1].startswith("above the budget: ") and items[3][2] == "#e31a1c"
    assert (folder / "layers" / "risk_rate.qml").is_file()
    assert _project_layer(runs["plain"][1], "./layers/risk_rate.tif") == (None, None)


def test_pyqgis_reads_the_risk_rate_style(runs) -> None:
    from test_qgis import run_checker

    report = run_checker(runs["risk"][1], "--band", "4")
    style = report["layers"]["layers/risk_rate.tif"]["style"]
    assert style["renderer"] == "QgsSingleBandPseudoColorRenderer" and style["band"] == 4
    assert style["ramp_items"] == 4 and "(up to the budget)" in style["labels"][2]


def test_overview_and_profile_show_the_budget(runs) -> None:
    area = runs["risk"][0]
    plan = bvlos.plan_area(area)
    legs = route_legs(list(plan.results), plan.cube_towers, 1.0 - plan.layers.risk, plan.grid.cell_size)
    fig = overview_figure(
        plan.grid, obstacles=plan.layers.obstacles, nofly=plan.layers.nofly.any(axis=0),
        population=plan.layers.population, towers=plan.towers, legs=legs, missions=list(plan.results),
        risk=plan.area.risk,
    )  # fmt: skip
    texts = [t.get_text() for t in fig.axes[0].get_legend().get_texts()]
    assert "risk budget: at most 1e-05 fatalities per\nflight hour over a cube, iGRC at most 7" in texts
    assert any("iGRC 7, " in t and "expected fatalities" in t for t in texts)
    fig = profile_figure(legs[0], plan.grid, plan.layers.obstacles, plan.towers.table["tower_id"].to_numpy(),
                         rate=plan.layers.risk_rate, risk=plan.area.risk)  # fmt: skip
    ax_risk = fig.axes[2]
    budget = [line for line in ax_risk.get_lines() if line.get_label().startswith(BUDGET_LABEL)]
    assert len(budget) == 1 and list(budget[0].get_ydata()) == [1e-5, 1e-5]
    assert ax_risk.get_yscale() == "log" and ax_risk.get_ylabel() == "fatalities per\nflight hour"
    legend = [t.get_text() for t in ax_risk.get_legend().get_texts()]
    assert any(t.startswith("iGRC 7 (at most 7), ") for t in legend)
