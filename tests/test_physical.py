"""The physical link model through the area file and the pipeline, and on the real Helsinki data."""

from __future__ import annotations

import json

import numpy as np
import pytest
import rasterio

import bvlos
from bvlos.cli import main
from bvlos.errors import InputError
from bvlos.io.area import read_area
from conftest import OK_MISSION, write_small_area


# ------------------------------------------------------------------------------------------- area file
def test_physical_keys_parse(tmp_path):
    extra = (
        '[link]\nmodel = "physical"\nsensitivity_dbm = -95\nmax_towers = "all"\nmax_range_m = 2000\n'
        's_curve = "fit"\nrooftop_mast_m = 5\n[radio.LTE]\ntx_power_dbm = 43\n[radio]\ndefault = "NR"\n'
        '[handover]\nmodel = "link"\nhysteresis_db = 4\n'
    )
    area = read_area(write_small_area(tmp_path, [OK_MISSION], extra=extra))
    assert area.link.model == "physical" and area.link.fit_s_curve and not area.link.fit_itu
    assert area.link.physical.sensitivity_dbm == -95 and area.link.physical.max_towers is None
    assert area.link.profiles["LTE"].tx_power_dbm == 43 and area.link.profiles["GSM"].tx_power_dbm == 43
    assert area.link.profiles["LTE"].antenna_gain_dbi == 15  # untouched fields keep their defaults
    assert area.link.default_radio == "NR" and area.link.rooftop_mast_m == 5
    assert area.handover.model == "link" and area.handover.hysteresis_db == 4
    assert area.tower_reach == 200  # 2000 m of 10 m cells


def test_paper_is_the_default_and_physical_defaults(tmp_path):
    paper = read_area(write_small_area(tmp_path / "a", [OK_MISSION]))
    assert paper.link.model == "paper" and paper.link.physical is None and paper.tower_reach == 4
    physical = read_area(write_small_area(tmp_path / "b", [OK_MISSION], extra='[link]\nmodel = "physical"\n'))
    assert physical.link.physical.max_towers == 4  # bvlos's default k, to keep graphs small
    assert physical.link.physical.sensitivity_dbm == -100.0


@pytest.mark.parametrize(("extra", "message"), [
    ("[link]\nsensitivity_dbm = -90\n", r"link\.sensitivity_dbm apply to the physical model only"),
    ('[link]\nmodel = "radio"\n', r"key 'link\.model': 'radio' must be 'paper', 'physical' or '3gpp'"),
    ('[link]\nmodel = "physical"\nreliability = "magic"\n', r"reliability = 'magic' is not one of"),
    ('[link]\nmodel = "physical"\n[radio.LTE]\npower = 3\n', r"key 'radio\.LTE\.power': unknown key"),
    ('[handover]\nmodel = "link"\n', r"key 'handover\.model': 'link' needs received powers"),
])  # fmt: skip
def test_bad_link_settings(tmp_path, extra, message):
    with pytest.raises(InputError, match=message):
        read_area(write_small_area(tmp_path, [OK_MISSION], extra=extra))


def test_physical_cli_writes_coverage(tmp_path, capsys):
    # the small area's 3 towers along row 3: the paper preset sees none from row 18 at 20 m,
    # LTE macro cells 150 m away serve it easily
    far = ("far-row", (3, 18, 20.0), (13, 18, 20.0))
    paper = write_small_area(tmp_path / "paper", [far])
    assert main(["-q", "route", str(paper), "--out", str(tmp_path / "o1")]) == 1
    physical = write_small_area(tmp_path / "phys", [far], extra='[link]\nmodel = "physical"\n')
    assert main(["-q", "route", str(physical), "--out", str(tmp_path / "o2")]) == 0
    capsys.readouterr()
    (feature,) = json.loads((tmp_path / "o2" / "routes.geojson").read_text())["features"]
    assert feature["properties"]["status"] == "ok"
    for out, expect_full in ((tmp_path / "o1", False), (tmp_path / "o2", True)):
        with rasterio.open(out / "layers" / "coverage.tif") as src:
            coverage = src.read()
        with rasterio.open(out / "layers" / "free.tif") as src:
            free = src.read().astype(bool)
        assert coverage.shape == (4, 20, 20) and coverage.max() <= 1.0
        assert ((coverage[free] > 0).all()) == expect_full


# ------------------------------------------------------------------------------------------- real data
SMALL_BBOX = [24.93518, 60.16416, 24.95341, 60.17911]


def helsinki_area(tmp_path, data, model):
    h = data / "helsinki"
    link = '[link]\nmodel = "physical"\n[handover]\nmodel = "link"\n' if model == "physical" else ""
    text = f"""
name = "helsinki-{model}"
bbox = {SMALL_BBOX}
cell_size_m = 10
[sources]
buildings = "{h / "helsinki_centre_large.osm.pbf"}"
towers = ["{h / "opencellid_helsinki_centre.csv"}"]
population = "{h / "population_hsy_2015_250m_epsg3879.tif"}"
{link}
[[missions]]
name = "west-to-north-east-low"
start = [24.9370, 60.1650, 40]
goal = [24.9520, 60.1780, 40]
"""
    path = tmp_path / f"{model}.toml"
    path.write_text(text)
    return read_area(path)


@pytest.mark.realdata
@pytest.mark.slow
def test_real_helsinki_paper_vs_physical(tmp_path, real_data, capsys):
    shares, results = {}, {}
    for model in ("paper", "physical"):
        area = helsinki_area(tmp_path, real_data, model)
        plan = bvlos.plan_area(area)
        shares[model] = plan.search.n_cells / int(plan.layers.free.sum())
        results[model] = plan.results
    with capsys.disabled():
        print(
            f"\nfree cubes with at least one usable tower, small Helsinki box, real OpenCelliD centre file: "
            f"paper {100 * shares['paper']:.1f} %, physical {100 * shares['physical']:.1f} %"
        )
    assert shares["physical"] > 0.99 > shares["paper"]
    (paper,), (physical,) = results["paper"], results["physical"]
    assert paper.route is None and "no tower is visible" in paper.reason
    route = physical.route
    assert route is not None
    # plausible factors: real LTE macro cells give near-certain links, few handovers, little ground risk
    assert 0.5 < route.link_reliability <= 1.0
    assert 0.99 < route.ground_safeness < 1.0
    assert route.handovers <= 5
    assert 0.1 < route.dependability <= 0.99
    assert np.abs(np.diff(route.cells, axis=0)).max() == 1  # each step goes to a 26-neighbour


def test_fitted_environment_runs_end_to_end(tmp_path, caplog):
    extra = '[link]\nmodel = "physical"\ns_curve = "fit"\nitu_buildings = "fit"\nline_of_sight = "al_hourani"\n'
    area = write_small_area(tmp_path, [OK_MISSION], extra=extra)
    with caplog.at_level("INFO", logger="bvlos"):
        assert main(["-v", "route", str(area), "--out", str(tmp_path / "out")]) == 0  # the stages' lines: -v
    assert "building statistics" in caplog.text
