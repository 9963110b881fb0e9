"""Issue 22, items 5, 6 and 8 through the CLI: every source credited on the pictures, in the QGIS project and in the
manifest (a warning naming a source nothing credits); the legs styled by their link in classes of the run; the
Pareto front in the project and the manifest, the plan of one of its routes exported, no log line repeated."""

from __future__ import annotations

import contextlib
import io
import json
import logging
import xml.etree.ElementTree as ET
from pathlib import Path

import pytest
from PIL import Image

from bvlos.cli import main
from bvlos.export.attribution import source_credits
from bvlos.io.area import read_area
from conftest import OK_MISSION, write_small_area
from test_qgis import run_checker

ROOT = Path(__file__).resolve().parents[1]
OSM = "© OpenStreetMap contributors (ODbL 1.0)"
OPENCELLID = "OpenCelliD Project (CC BY-SA 4.0)"
NO_BUDGET = "[risk]\nmax_fatality_rate_per_hour = false\n"
CREDITED = NO_BUDGET + (
    '[sources.attribution]\nbuildings = "Buildings: © Test Survey (CC BY 4.0)"\n'
    'no_fly = "Zones: © Test Authority"\npopulation = "Population: © Test Office (CC BY 4.0)"\n'
)


def _png_credits(path: Path) -> str:
    with Image.open(path) as im:
        return im.text.get("Copyright", "")


def _project(folder: Path) -> ET.Element:
    return ET.parse(folder / "project.qgs").getroot()


def test_uncredited_sources_are_named_and_credits_reach_every_output(tmp_path: Path, caplog) -> None:
    """The small area: its towers CSV is in OpenCelliD's format (CC BY-SA), its buildings, zone and population are
    files nobody knows: one warning each, naming the key and how to credit it."""
    area = write_small_area(tmp_path / "src", [OK_MISSION], extra=NO_BUDGET)
    assert main(["route", str(area), "--out", str(tmp_path / "out")]) == 0
    warned = [r.getMessage() for r in caplog.records if "no attribution known" in r.getMessage()]
    assert [w.split(" = ")[0] for w in warned] == ["sources.buildings", "sources.no_fly[0]", "sources.population"]
    for line, kind in zip(warned, ["buildings", "no_fly", "population"], strict=True):
        assert f'add [sources.attribution] {kind} = "…" (its licence and holder) to {area}' in line
    manifest = json.loads((tmp_path / "out" / "manifest.json").read_text())
    assert manifest["attribution"]["credits"] == [OPENCELLID, "buildings.geojson", "nofly.geojson", "population.tif"]
    towers = manifest["attribution"]["sources"][0]
    assert (towers["key"], towers["credits"], towers["found_by"]) == ("sources.towers[0]", [OPENCELLID], ["format"])


def test_area_file_attribution_on_pictures_project_and_manifest(tmp_path: Path, caplog) -> None:
    area = write_small_area(tmp_path / "src", [OK_MISSION], extra=CREDITED)
    out = tmp_path / "out"
    assert main(["route", str(area), "--out", str(out)]) == 0
    assert not [r for r in caplog.records if "no attribution known" in r.getMessage()]
    want = [OPENCELLID, "Buildings: © Test Survey (CC BY 4.0)", "Zones: © Test Authority",
            "Population: © Test Office (CC BY 4.0)"]  # fmt: skip
    manifest = json.loads((out / "manifest.json").read_text())
    assert manifest["attribution"]["credits"] == want
    assert manifest["attribution"]["sources"][1]["found_by"] == ["area file"]
    assert _png_credits(out / "overview.png") == " · ".join(want)
    assert _png_credits(out / "profiles" / f"{OK_MISSION[0]}.png") == " · ".join(want)
    root = _project(out)
    assert root.find("projectMetadata/abstract").text.splitlines()[1:] == want
    layers = {m.find("datasource").text: m for m in root.iter("maplayer")}
    # each layer carries the credits of its own sources; a route carries them all
    assert layers["./towers.geojson"].find("attribution").text == OPENCELLID
    assert [r.text for r in layers["./zones.geojson"].findall("resourceMetadata/rights")] == [want[2]]
    assert [r.text for r in layers["./routes.geojson"].findall("resourceMetadata/rights")] == want


@pytest.mark.realdata
def test_real_area_sources_known_by_their_files(real_data: Path) -> None:
    """helsinki-real: OSM and OpenCelliD by their formats, the HSY raster and the Finnish zones by their sha256."""
    credits = source_credits(read_area(ROOT / "pipeline" / "areas" / "helsinki-real.toml"))
    by_key = {c.key: (c.credits, c.found_by) for c in credits}
    assert by_key["sources.towers[0]"] == ((OPENCELLID,), ("format",))
    assert by_key["sources.towers[1]"] == ((OSM,), ("format",))
    assert by_key["sources.buildings"] == ((OSM,), ("format",))
    assert by_key["sources.population"] == (("Population: HSY Väestötietoruudukko 2015 (CC BY 4.0)",), ("sha256",))
    zones = "Zones: digitised from AIP Finland (Traficom) by the dronemap project (GPL-3.0)"
    assert by_key["sources.no_fly[0]"] == by_key["sources.no_fly[1]"] == ((zones,), ("sha256",))
    assert by_key["sources.no_fly_osm"] == ((OSM,), ("format",))


def test_sample_area_is_credited_to_openstreetmap_alone(tmp_path: Path, capsys) -> None:
    """sample_data's scenarios (towers in OpenCelliD's format, but no OpenCelliD data) are known by their sha256."""
    credits = source_credits(read_area(ROOT / "pipeline" / "areas" / "helsinki.toml"))
    assert [c.credits for c in credits] == [(OSM,)] * 4
    assert [c.found_by for c in credits] == [("sha256",), ("format",), ("sha256",), ("sha256",)]


def test_bad_attribution_key_is_one_line(tmp_path: Path, capsys) -> None:
    area = write_small_area(tmp_path / "src", [OK_MISSION], extra='[sources.attribution]\nroads = "x"\n')
    assert main(["route", str(area), "--out", str(tmp_path / "out")]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "key 'sources.attribution.roads': unknown key" in err
    assert not (tmp_path / "out").exists()


@pytest.fixture(scope="module")
def front_run(tmp_path_factory: pytest.TempPathFactory) -> tuple[Path, Path, str]:
    """``bvlos -v pareto --export 1`` on the small area: (area file, output folder, stderr)."""
    folder = tmp_path_factory.mktemp("front")
    area = write_small_area(folder / "src", [OK_MISSION], extra=CREDITED)
    out = folder / "out"
    stream = io.StringIO()
    handler = logging.StreamHandler(stream)
    handler.setLevel(logging.DEBUG)
    logging.getLogger("bvlos").addHandler(handler)
    try:
        with contextlib.redirect_stdout(io.StringIO()):
            status = main(["-v", "pareto", str(area), "--mission", OK_MISSION[0], "--out", str(out), "--export", "1"])
    finally:
        logging.getLogger("bvlos").removeHandler(handler)
    assert status == 0
    return area, out, stream.getvalue()


def test_front_is_in_the_project_and_the_manifest(front_run: tuple[Path, Path, str]) -> None:
    _, out, _ = front_run
    name = f"pareto_{OK_MISSION[0]}.geojson"
    front = json.loads((out / name).read_text())["features"]
    manifest = json.loads((out / "manifest.json").read_text())
    assert {name, f"pareto_{OK_MISSION[0]}.qml", f"pareto_plans/{OK_MISSION[0]}-1.plan"} <= set(manifest["outputs"])
    layer = next(m for m in _project(out).iter("maplayer") if m.find("datasource").text == f"./{name}")
    renderer = layer.find("renderer-v2")
    assert (renderer.get("type"), renderer.get("attr")) == ("categorizedSymbol", "rank")
    labels = [c.get("label") for c in renderer.findall("categories/category")]
    assert [c.get("value") for c in renderer.findall("categories/category")] == [str(i) for i in range(len(front))]
    assert labels[0].startswith("0: ") and f"{front[0]['properties']['length_m']:.0f} m" in labels[0]


def test_exported_front_route_is_a_plan_verify_passes(front_run: tuple[Path, Path, str], capsys) -> None:
    area, out, _ = front_run
    plan = out / "pareto_plans" / f"{OK_MISSION[0]}-1.plan"
    items = json.loads(plan.read_text())["mission"]["items"]
    assert items and (out / "pareto_plans" / f"{OK_MISSION[0]}-1.waypoints").is_file()
    front = json.loads((out / f"pareto_{OK_MISSION[0]}.geojson").read_text())["features"]
    assert not (out / "pareto_plans" / f"{OK_MISSION[0]}-0.plan").exists()  # only the route asked for
    assert len(front) >= 2
    assert main(["verify", str(area), str(plan)]) == 0, capsys.readouterr().out


def test_the_sweep_logs_the_graph_once(front_run: tuple[Path, Path, str]) -> None:
    """Before: 'implicit dependability graph: …' once per weight setting (80 lines on the small area)."""
    _, _, err = front_run
    assert err.count("implicit dependability graph") == 1


def test_export_of_a_rank_not_on_the_front_is_refused_before_writing(tmp_path: Path, capsys) -> None:
    area = write_small_area(tmp_path / "src", [OK_MISSION], extra=NO_BUDGET)
    out = tmp_path / "out"
    assert main(["pareto", str(area), "--mission", OK_MISSION[0], "--out", str(out), "--export", "7"]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "--export 7: the front of mission 'along-row-3' has 2 route(s), ranks 0..1" in err
    assert not out.exists()


def test_front_project_renders_legs_by_their_link(front_run: tuple[Path, Path, str]) -> None:
    """Real PyQGIS: every layer valid and styled, the front categorised by rank, and each leg drawn in the colour of
    its link class, with legs of different classes in different colours."""
    _, out, _ = front_run
    report = run_checker(out, "--render", str(out.parent / "png"))
    assert f"pareto_{OK_MISSION[0]}.geojson" in report["checked"]
    assert [c for c in report["checked"] if c.endswith(".tif")] == ["layers/obstacles.tif"]
    legs = [leg for leg in report["renders"]["leg_colours"] if not leg.get("overlapped")]
    assert len({leg["range"][0] for leg in legs}) >= 3  # legs in three classes or more ...
    assert len({tuple(leg["colour"]) for leg in legs}) == len({leg["range"][0] for leg in legs})  # ... one colour each
    assert "OpenCelliD Project (CC BY-SA 4.0)" in report["metadata"]["abstract"]
    assert report["layers"]["towers.geojson"]["rights"] == ["OpenCelliD Project (CC BY-SA 4.0)"]


def test_docs_numbers_are_the_scripts() -> None:
    """The budget's and the front's numbers of docs/ground-risk.md sit between the markers
    pipeline/scripts/pareto_numbers.py rewrites from a run (so they cannot drift unnoticed: its --check says)."""
    import importlib.util

    spec = importlib.util.spec_from_file_location("pareto_numbers", ROOT / "pipeline" / "scripts" / "pareto_numbers.py")
    assert spec is not None and spec.loader is not None
    script = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(script)
    page = (ROOT / "docs" / "ground-risk.md").read_text(encoding="utf-8")
    for name in ("budget", "front"):
        assert page.count(f"<!-- pareto-numbers:{name} -->") == page.count(f"<!-- /pareto-numbers:{name} -->") == 1
    new = script.rewrite(page, {"budget": "BUDGET", "front": "FRONT"})
    assert "<!-- pareto-numbers:budget -->BUDGET<!-- /pareto-numbers:budget -->" in new
    assert "<!-- pareto-numbers:front -->FRONT<!-- /pareto-numbers:front -->" in new
    assert "29 non-dominated" not in page and "156,939" not in page  # the numbers the issue found stale
    with pytest.raises(SystemExit, match="no markers"):
        script.rewrite("no markers here", {"budget": "x"})


def test_sample_area_legs_are_not_all_one_colour(tmp_path: Path) -> None:
    """The issue's case: on the sample area (paper preset, L ≈ 0.01 everywhere) the fixed p_lr breaks drew every leg
    red. Now the classes come from the run: rendered by PyQGIS, its legs take all five colours of the ramp."""
    out = tmp_path / "helsinki"
    assert main(["-q", "route", str(ROOT / "pipeline" / "areas" / "helsinki.toml"), "--out", str(out)]) == 0
    manifest = json.loads((out / "manifest.json").read_text())
    assert manifest["attribution"]["credits"] == [OSM]
    assert _png_credits(out / "overview.png") == OSM
    report = run_checker(out, "--render", str(tmp_path / "png"))
    legs = [leg for leg in report["renders"]["leg_colours"] if not leg.get("overlapped")]
    assert len({tuple(leg["colour"]) for leg in legs}) == 5
