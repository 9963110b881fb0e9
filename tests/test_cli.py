"""`bvlos route` end to end on the small synthetic area of conftest.py."""

from __future__ import annotations

import json
import logging
import math
import re
import subprocess
import sys

import numpy as np
import pytest
import rasterio

from bvlos.cli import main
from conftest import ROOT, SMALL_CELL, SMALL_X0, SMALL_Y1, cell_lonlat, write_small_area

OK = ("along-row-3", (3, 3, 20.0), (13, 3, 20.0))
NO_TOWER = ("to-the-dark-corner", (3, 3, 20.0), (18, 12, 20.0))


def run(args: list[str], capsys: pytest.CaptureFixture[str]) -> tuple[int, str, str]:
    code = main(args)
    out, err = capsys.readouterr()
    return code, out, err


def test_route_ok_writes_every_output(tmp_path, capsys):
    area = write_small_area(tmp_path / "src", [OK])
    out = tmp_path / "out"
    code, stdout, _ = run(["route", str(area), "--out", str(out)], capsys)
    assert code == 0
    assert re.search(r"^along-row-3\s+ok\s", stdout, re.M)  # its row of the table
    names = sorted(p.relative_to(out).as_posix() for p in out.rglob("*") if p.is_file() and p.suffix != ".qml")
    styles = {p.relative_to(out).as_posix() for p in out.rglob("*.qml")}
    assert {"routes.qml", "towers.qml", "layers/coverage.qml", "layers/free.qml", "layers/risk.qml"} <= styles
    assert names == [
        ".bvlos-output",
        "intents/along-row-3.json",
        "layers/coverage.tif",
        "layers/coverage_towers.tif",
        "layers/free.tif",
        "layers/nofly.tif",
        "layers/nofly_levels.tif",
        "layers/obstacles.tif",
        "layers/population.tif",
        "layers/risk.tif",
        "manifest.json",
        "obstacles.geojson",
        "overview.png",
        "plans/along-row-3.plan",
        "plans/along-row-3.waypoints",
        "plans/routes.kml",
        "points.geojson",
        "profiles/along-row-3.png",
        "project.qgs",
        "routes.geojson",
        "segments.geojson",
        "summary.csv",
        "towers.geojson",
        "volumes.geojson",
        "zones.geojson",
    ]
    assert "volumes.qml" in styles

    routes = json.loads((out / "routes.geojson").read_text())
    assert routes["type"] == "FeatureCollection" and "crs" not in routes
    (feature,) = routes["features"]
    props, geom = feature["properties"], feature["geometry"]
    assert props["mission"] == "along-row-3" and props["status"] == "ok"
    assert geom["type"] == "LineString"
    coords = np.array(geom["coordinates"])
    assert coords.shape[1] == 3
    # starts and ends at the centres of cells (3, 3) and (13, 3), 20 m above ground (level 2)
    np.testing.assert_allclose(coords[0, :2], cell_lonlat(3, 3), atol=1e-7)
    np.testing.assert_allclose(coords[-1, :2], cell_lonlat(13, 3), atol=1e-7)
    assert coords[0, 2] == 20.0 and coords[-1, 2] == 20.0
    assert set(props["waypoint"]) <= {0, 1}
    waypoint = np.array(props["waypoint"], dtype=bool)
    assert set(coords[waypoint, 2]) <= {10.0, 20.0, 30.0, 40.0}  # waypoints at cube centres; splits between
    assert len(props["cells"]) == waypoint.sum()  # paper preset: the cell path is flown as it is
    # the three products multiply to the dependability, which is at most the first attachment's 1/2
    assert props["dependability"] == pytest.approx(
        props["ground_safeness"] * props["link_reliability"] * props["handover_success"], rel=1e-12
    )
    assert 0 < props["dependability"] <= 0.5
    assert props["cost"] == pytest.approx(-math.log(props["dependability"]), rel=1e-9)
    assert props["log10_dependability"] == pytest.approx(math.log10(props["dependability"]), rel=1e-9)
    # three towers five cells apart along row 3: the route needs at least two handovers
    assert props["handovers"] >= 2
    assert props["handover_success"] == pytest.approx(0.5 ** (props["handovers"] + 1))
    assert len(props["towers"]) == len(coords) - 1 == len(props["leg_kinds"])  # one serving tower per leg
    assert len(set(props["towers"])) == props["flown_handovers"] + 1 or props["flown_handovers"] >= 2
    assert props["length_m"] >= 100.0  # at least the 10 cells between the ends

    towers = json.loads((out / "towers.geojson").read_text())
    assert [f["properties"]["tower_id"] for f in towers["features"]] == [0, 1, 2]
    assert [f["properties"]["source_ids"] for f in towers["features"]] == [
        ["LTE-244-91-1-100"],
        ["LTE-244-91-1-101"],
        ["LTE-244-91-1-102"],
    ]
    assert [(f["properties"]["col"], f["properties"]["row"]) for f in towers["features"]] == [(3, 3), (8, 3), (13, 3)]
    assert [f["properties"]["operators"] for f in towers["features"]] == [["91"], ["91"], ["91"]]  # net 91

    with rasterio.open(out / "layers" / "obstacles.tif") as src:
        assert src.crs.to_epsg() == 32635 and (src.width, src.height) == (20, 20)
        assert src.transform == rasterio.transform.from_origin(SMALL_X0, SMALL_Y1, SMALL_CELL, SMALL_CELL)
        obstacles = src.read(1)
    assert obstacles[5:7, 5:7].tolist() == [[25.0, 25.0], [25.0, 25.0]] and obstacles.sum() == 100.0
    with rasterio.open(out / "layers" / "risk.tif") as src:
        assert src.count == 4 and src.dtypes[0] == "float32"
        risk = src.read()
    assert (risk > 0).all() and (risk[3] > risk[0]).all()  # falls from higher up are more lethal
    with rasterio.open(out / "layers" / "nofly.tif") as src:
        nofly = src.read(1)
    assert nofly[15:20, 16:20].all() and nofly.sum() == 20
    with rasterio.open(out / "layers" / "population.tif") as src:
        population = src.read(1)
    # 40 residents per 50 m pixel = 1.6 per 10 m cell, everywhere in the box
    np.testing.assert_allclose(population, 1.6, rtol=1e-3)


def test_some_missions_without_route_exit_1(tmp_path, capsys):
    area = write_small_area(tmp_path / "src", [OK, NO_TOWER])
    out = tmp_path / "out"
    code, stdout, _ = run(["route", str(area), "--out", str(out)], capsys)
    assert code == 1
    assert "mission 'to-the-dark-corner': no route: no tower is visible from the goal cell" in stdout
    features = json.loads((out / "routes.geojson").read_text())["features"]
    assert [f["properties"]["status"] for f in features] == ["ok", "no_route"]
    assert features[1]["geometry"] is None and features[1]["properties"]["dependability"] is None
    assert "goal" in features[1]["properties"]["reason"]


@pytest.mark.parametrize(
    ("missions", "extra", "message"),
    [
        ([OK], "colour = 3", r"small\.toml: key 'colour': unknown key"),
        (
            [("in-building", (5, 5, 10.0), (13, 3, 20.0))],
            "",
            r"mission 'in-building' start .* lies in an obstacle \(25\.0 m tall\) at level 1",
        ),
        ([("in-zone", (3, 3, 20.0), (17, 17, 20.0))], "", r"mission 'in-zone' goal .* lies in a no-fly zone"),
        ([("outside", (3, 3, 20.0), (30, 3, 20.0))], "", r"mission 'outside' goal .* lies outside the box"),
        ([("same", (3, 3, 20.0), (3, 3, 24.0))], "", r"mission 'same': start and goal are the same cell"),
    ],
)
def test_bad_input_exit_2_and_writes_nothing(tmp_path, capsys, missions, extra, message):
    area = write_small_area(tmp_path / "src", missions, extra=extra)
    out = tmp_path / "out"
    code, stdout, stderr = run(["route", str(area), "--out", str(out)], capsys)
    assert code == 2
    assert len(stderr.strip().splitlines()) == 1 and stderr.startswith("bvlos: error: ")
    import re

    assert re.search(message, stderr), stderr
    assert not out.exists()
    assert [p.name for p in tmp_path.iterdir()] == ["src"]  # no temporary folder left either


def test_missing_area_file_exit_2(tmp_path, capsys):
    code, _, stderr = run(["route", str(tmp_path / "nope.toml")], capsys)
    assert code == 2 and "nope.toml: area file not found" in stderr


def test_console_script_runs_as_a_program(tmp_path):
    area = write_small_area(tmp_path / "src", [OK])
    proc = subprocess.run(
        [sys.executable, "-m", "bvlos.cli", "-q", "route", str(area), "--out", str(tmp_path / "o")],
        capture_output=True,
        text=True,
        check=False,
    )
    assert proc.returncode == 0, proc.stderr
    assert re.search(r"^along-row-3\s+ok\s", proc.stdout, re.M)


@pytest.mark.parametrize(
    "args",
    [
        ["-v", "route", "{area}", "--out", "{out}"],
        ["route", "{area}", "--out", "{out}", "-v"],
        ["-q", "route", "{area}", "--out", "{out}"],
        ["route", "{area}", "-q", "--out", "{out}"],
    ],
)
def test_verbosity_on_either_side_of_the_subcommand(tmp_path, capsys, args):
    area = ROOT / "pipeline" / "areas" / "helsinki.toml"
    argv = [a.format(area=area, out=tmp_path / "out") for a in args]
    code, _, _ = run(argv, capsys)
    assert code == 0
    level = logging.getLogger("bvlos").level
    assert level == (logging.ERROR if "-q" in argv else logging.INFO)  # -q: only the error line; -v: the stages


def test_verbose_and_quiet_are_exclusive(tmp_path, capsys):
    area = ROOT / "pipeline" / "areas" / "helsinki.toml"
    code, _, err = run(["-v", "route", str(area), "-q", "--out", str(tmp_path / "out")], capsys)
    assert code == 2 and "mutually exclusive" in err
    assert not (tmp_path / "out").exists()


def test_quiet_leaves_stderr_empty_in_a_real_process(tmp_path):
    """Under -q nothing but an error line reaches stderr (here: no error, so nothing)."""
    area = ROOT / "pipeline" / "areas" / "helsinki.toml"
    done = subprocess.run(
        [sys.executable, "-m", "bvlos.cli", "route", str(area), "--out", str(tmp_path / "out"), "-q"],
        capture_output=True, text=True, check=False,
    )  # fmt: skip
    assert done.returncode == 0, done.stderr
    assert done.stderr == "" and re.search(r"^kamppi-to-kaisaniemi\s+ok\s", done.stdout, re.M)


def test_rerun_with_fewer_missions_leaves_no_stale_plan(tmp_path, capsys):
    back = ("back-along-row-3", (13, 3, 20.0), (3, 3, 20.0))
    out = tmp_path / "out"
    assert run(["route", str(write_small_area(tmp_path / "a", [OK, back])), "--out", str(out)], capsys)[0] == 0
    assert sorted(p.name for p in (out / "plans").glob("*.plan")) == ["along-row-3.plan", "back-along-row-3.plan"]
    assert run(["route", str(write_small_area(tmp_path / "b", [OK])), "--out", str(out)], capsys)[0] == 0
    assert sorted(p.name for p in (out / "plans").glob("*.plan")) == ["along-row-3.plan"]
    assert sorted(p.name for p in tmp_path.iterdir()) == ["a", "b", "out"]  # no lock, staging or old folder left


@pytest.mark.parametrize(
    ("out", "message"),
    [("file.txt", r"--out .*file\.txt: .*file"), ("file.txt/sub", r"--out .*sub: is under a file")],
)
def test_out_path_problems_exit_2(tmp_path, capsys, out, message):
    (tmp_path / "file.txt").write_text("keep me")
    area = write_small_area(tmp_path / "src", [OK])
    code, _, err = run(["route", str(area), "--out", str(tmp_path / out)], capsys)
    assert code == 2 and re.search(message, err), err
    assert err.count("\n") == 1 and (tmp_path / "file.txt").read_text() == "keep me"


def test_long_mission_name_gets_a_safe_plan_file(tmp_path, capsys):
    long = ("x" * 300, (3, 3, 20.0), (13, 3, 20.0))
    out = tmp_path / "out"
    assert run(["route", str(write_small_area(tmp_path / "src", [long])), "--out", str(out)], capsys)[0] == 0
    (plan,) = (out / "plans").glob("*.plan")
    assert len(plan.name.encode()) <= 110 and plan.name.startswith("x" * 50)


def test_a_bad_out_is_refused_before_planning(tmp_path, capsys, monkeypatch):
    """--out under a file fails at once (exit 2, one line), not after the whole plan."""
    import bvlos.cli

    area = write_small_area(tmp_path / "src", [OK])
    (tmp_path / "afile").write_text("x")

    def no_planning(*args, **kwargs):
        raise AssertionError("planned before checking --out")

    monkeypatch.setattr(bvlos.cli, "plan_area", no_planning)
    code = main(["route", str(area), "--out", str(tmp_path / "afile" / "out"), "--no-cache"])
    err = capsys.readouterr().err
    assert code == 2
    assert "--out" in err and "is under a file" in err and "choose another --out" in err
