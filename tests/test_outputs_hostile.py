"""Outputs that survive other tools and never destroy (issue 21): zones cut at the antimeridian, portable file
names, formula-safe CSV cells, control characters refused in names, and commands that only replace their own kind of
run. Mostly on the small synthetic area of conftest.py; the antimeridian on a 200 m box at Taveuni, Fiji, across
lon 180 (UTM 60S)."""

from __future__ import annotations

import csv
import io
import json
import os
from pathlib import Path

import numpy as np
import pytest
import rasterio
import shapely
from pyproj import Transformer
from rasterio.transform import from_origin

import bvlos
import bvlos.cli
from bvlos.cli import main
from bvlos.errors import InputError
from bvlos.export.outdir import (
    MARKER,
    RunKind,
    check_output_folder,
    default_out,
    safe_file_stem,
    staged_output,
    unique_stems,
)
from bvlos.export.summary import summary_csv
from bvlos.geometry import crosses_antimeridian, split_antimeridian
from bvlos.io.area import read_area
from bvlos.workflow.outcomes import AreaOutcome, MissionOutcome, spreadsheet_text, write_summary
from conftest import OK_MISSION, write_small_area

OK_ENDS = OK_MISSION[1:]


def run(args: list[str], capsys: pytest.CaptureFixture[str]) -> tuple[int, str, str]:
    code = main(args)
    out, err = capsys.readouterr()
    return code, out, err


def one_error_line(err: str) -> str:
    assert len(err.strip().splitlines()) == 1 and err.startswith("bvlos: error: "), err
    return err.strip()


# ------------------------------------------------------------------------------ the antimeridian
FIJI_CRS = "EPSG:32760"  # UTM 60S: lon 180 lies 3° east of its central meridian
#: the zone: 0.001° wide across lon 180, as a WGS 84 file writes it (lon 179.9995 to -179.9995)
ZONE = (179.9995, -16.8015, -179.9995, -16.7995)


def write_fiji_area(folder: Path) -> Path:
    """A 200 m box of 10 m cells centred on (180, -16.8), towers along row 3, the zone ZONE, one mission."""
    folder.mkdir(parents=True, exist_ok=True)
    to_utm = Transformer.from_crs("EPSG:4326", FIJI_CRS, always_xy=True)
    to_wgs = Transformer.from_crs(FIJI_CRS, "EPSG:4326", always_xy=True)
    cx, cy = to_utm.transform(180.0, -16.8)
    x0, y0 = round(cx) - 100.0, round(cy) - 100.0

    def cell(c: int, r: int) -> tuple[float, float]:
        return to_wgs.transform(x0 + (c + 0.5) * 10, y0 + 200 - (r + 0.5) * 10)

    rows = ["radio,mcc,net,area,cell,unit,lon,lat,range,samples,changeable,created,updated,averageSignal"]
    for i, (c, r) in enumerate([(3, 3), (8, 3), (13, 3)]):
        lon, lat = cell(c, r)
        rows.append(f"LTE,542,1,1,{100 + i},0,{lon:.8f},{lat:.8f},1000,5,1,1600000000,1600000000,0")
    (folder / "towers.csv").write_text("\n".join(rows) + "\n")
    w, s, e, n = ZONE
    ring = [[w, s], [e, s], [e, n], [w, n], [w, s]]
    zone = {
        "type": "Feature",
        "properties": {"name": "dateline"},
        "geometry": {"type": "Polygon", "coordinates": [ring]},
    }
    (folder / "nofly.geojson").write_text(json.dumps({"type": "FeatureCollection", "features": [zone]}))
    with rasterio.open(
        folder / "population.tif", "w", driver="GTiff", width=8, height=8, count=1, dtype="float32", crs=FIJI_CRS,
        transform=from_origin(x0 - 100, y0 + 300, 50, 50),
    ) as dst:  # fmt: skip
        dst.write(np.full((1, 8, 8), 40.0, dtype=np.float32))
    start, goal = cell(3, 3), cell(13, 3)
    lines = [
        'name = "fiji"', f'crs = "{FIJI_CRS}"', f"bounds = [{x0}, {y0}, {x0 + 200}, {y0 + 200}]", "cell_size_m = 10",
        "ceiling_m = 40", "[sources]", 'towers = ["towers.csv"]', 'no_fly = ["nofly.geojson"]',
        'population = "population.tif"', "[[missions]]", 'name = "east"',
        f"start = [{start[0]:.8f}, {start[1]:.8f}, 20]", f"goal = [{goal[0]:.8f}, {goal[1]:.8f}, 20]",
    ]  # fmt: skip
    path = folder / "fiji.toml"
    path.write_text("\n".join(lines) + "\n")
    return path


#: the two parts of ZONE cut at the antimeridian, counter-clockwise (RFC 7946), the east one first
WEST_OF_180 = [[179.9995, -16.8015], [180.0, -16.8015], [180.0, -16.7995], [179.9995, -16.7995], [179.9995, -16.8015]]
EAST_OF_180 = [
    [-180.0, -16.8015], [-179.9995, -16.8015], [-179.9995, -16.7995], [-180.0, -16.7995], [-180.0, -16.8015]
]  # fmt: skip


def test_split_antimeridian_cuts_a_ring_across_180_in_two() -> None:
    w, s, e, n = ZONE
    zone = shapely.Polygon([(w, s), (w, n), (e, n), (e, s)])
    assert crosses_antimeridian(zone)
    cut = split_antimeridian(zone)
    assert cut.geom_type == "MultiPolygon" and len(cut.geoms) == 2
    east, west = sorted(cut.geoms, key=lambda p: p.bounds[0])
    assert east.bounds == pytest.approx((-180.0, -16.8015, -179.9995, -16.7995), abs=1e-12)
    assert west.bounds == pytest.approx((179.9995, -16.8015, 180.0, -16.7995), abs=1e-12)
    assert cut.area == pytest.approx(0.001 * 0.002, rel=1e-9)  # nothing lost: 0.001° by 0.002°


def test_split_antimeridian_leaves_other_shapes_alone() -> None:
    box = shapely.box(24.9, 60.1, 25.0, 60.2)
    assert not crosses_antimeridian(box) and split_antimeridian(box) is box
    # 358° wide through lon 0: no jump between neighbours, not a crossing
    wide = shapely.Polygon([(-179.0, 10.0), (0.0, 10.0), (179.0, 10.0), (179.0, 11.0), (0.0, 11.0), (-179.0, 11.0)])
    assert not crosses_antimeridian(wide) and split_antimeridian(wide) is wide
    # the same box with its corners only: the jump of 358° between neighbours reads as a 2° box across 180
    assert crosses_antimeridian(shapely.box(-179.0, 10.0, 179.0, 11.0))


def test_split_antimeridian_keeps_a_hole() -> None:
    outer = [(179.99, -17.0), (-179.99, -17.0), (-179.99, -16.9), (179.99, -16.9)]
    hole = [(179.995, -16.96), (-179.995, -16.96), (-179.995, -16.94), (179.995, -16.94)]
    cut = split_antimeridian(shapely.Polygon(outer, [hole]))
    assert len(cut.geoms) == 2 and all(len(p.interiors) == 0 for p in cut.geoms)  # the hole is cut with it
    assert cut.area == pytest.approx(0.02 * 0.1 - 0.01 * 0.02, rel=1e-9)
    assert not cut.contains(shapely.Point(179.999, -16.95)) and cut.contains(shapely.Point(179.999, -16.98))


@pytest.fixture(scope="module")
def fiji_run(tmp_path_factory: pytest.TempPathFactory) -> Path:
    folder = tmp_path_factory.mktemp("fiji")
    area = write_fiji_area(folder / "src")
    plan = bvlos.plan_area(area, cache=None)
    assert plan.all_routed
    bvlos.write_outputs(plan, folder / "out")
    return folder / "out"


def test_zones_geojson_cuts_the_zone_at_the_antimeridian(fiji_run: Path) -> None:
    zone = json.loads((fiji_run / "zones.geojson").read_text())["features"][0]["geometry"]
    assert zone["type"] == "MultiPolygon"
    assert sorted(zone["coordinates"]) == sorted([[EAST_OF_180], [WEST_OF_180]])
    assert all(-180 <= lon <= 180 for part in zone["coordinates"] for lon, _ in part[0])


def test_the_plan_fences_each_part_of_the_zone_and_the_home_lies_outside(fiji_run: Path) -> None:
    plan = json.loads((fiji_run / "plans" / "east.plan").read_text())
    polygons = plan["geoFence"]["polygons"]
    assert [p["inclusion"] for p in polygons] == [False, False]
    # as a ground station reads a fence: plain (lat, lon) plane coordinates
    shapes = [shapely.Polygon([(lon, lat) for lat, lon in p["polygon"]]) for p in polygons]
    bounds = sorted(s.bounds for s in shapes)
    assert bounds[0] == pytest.approx((-180.0, -16.8015, -179.9995, -16.7995), abs=1e-7)
    assert bounds[1] == pytest.approx((179.9995, -16.8015, 180.0, -16.7995), abs=1e-7)
    lat, lon, _ = plan["mission"]["plannedHomePosition"]
    assert not any(s.covers(shapely.Point(lon, lat)) for s in shapes)
    for inside in [(179.9999, -16.8005), (-179.9999, -16.8005)]:  # the zone on both sides of the meridian
        assert sum(s.contains(shapely.Point(inside)) for s in shapes) == 1


def test_the_qgis_project_shows_the_cut_zones(fiji_run: Path) -> None:
    project = (fiji_run / "project.qgs").read_text()
    assert "zones.geojson" in project  # QGIS reads the zones from the file checked above


# ------------------------------------------------------------------------------ portable file names
@pytest.mark.parametrize(
    ("name", "stem"),
    [
        ("CON", "CON_"), ("nul", "nul_"), ("Aux", "Aux_"), ("prn", "prn_"), ("COM1", "COM1_"), ("com0", "com0_"),
        ("LPT9", "LPT9_"), ("LPT9.", "LPT9_"), ("con.txt", "con_.txt"), ("NUL.tar.gz", "NUL_.tar.gz"),
        ("COM¹", "COM_"), ("lpt²", "lpt_"), ("trailing. . ", "trailing._._"), ("dots...", "dots"), ("...", "mission"),
        ("CONSOLE", "CONSOLE"), ("COM10", "COM10"), ("a CON", "a_CON"), ("helsinki", "helsinki"),
    ],
)  # fmt: skip
def test_file_stems_are_portable(name: str, stem: str) -> None:
    assert safe_file_stem(name) == stem


def test_stems_that_meet_after_the_fix_stay_distinct() -> None:
    stems = unique_stems(["CON", "CON_", "a.", "a"])
    assert len({s.lower() for s in stems.values()}) == 4
    assert all(s.startswith(("CON_-", "a-")) for s in stems.values())


def test_default_folders_are_portable_and_one_per_command() -> None:
    assert default_out("helsinki") == Path("build/helsinki")
    assert default_out("helsinki", "layers") == Path("build/helsinki-layers")
    assert default_out("helsinki", "pareto", "to the harbour") == Path("build/helsinki-pareto-to_the_harbour")
    assert default_out("CON") == Path("build/CON_")


HOSTILE = ["CON", "nul", "COM1", "LPT9.", "=HYPERLINK('x')", "+1", "@SUM(A1)", "-2+3"]


@pytest.fixture(scope="module")
def hostile_run(tmp_path_factory: pytest.TempPathFactory) -> Path:
    folder = tmp_path_factory.mktemp("hostile")
    area = write_small_area(folder / "src", [(name, *OK_ENDS) for name in HOSTILE])
    plan = bvlos.plan_area(area, cache=None)
    bvlos.write_outputs(plan, folder / "out")
    return folder / "out"


def test_device_names_become_portable_file_names(hostile_run: Path) -> None:
    stems = ["CON_", "nul_", "COM1_", "LPT9_", "_HYPERLINK__x__", "_1", "_SUM_A1_", "-2_3"]
    assert sorted(os.listdir(hostile_run / "plans")) == sorted(
        [f"{s}.plan" for s in stems] + [f"{s}.waypoints" for s in stems] + ["routes.kml"]
    )
    assert sorted(os.listdir(hostile_run / "profiles")) == sorted(f"{s}.png" for s in stems)


def test_summary_csv_escapes_formulas_in_names(hostile_run: Path) -> None:
    names = [line.split(",")[0] for line in (hostile_run / "summary.csv").read_text().splitlines()[1:]]
    assert names == ["CON", "nul", "COM1", "LPT9.", "'=HYPERLINK('x')", "'+1", "'@SUM(A1)", "'-2+3"]


def test_only_text_cells_are_escaped() -> None:
    text = summary_csv([{"mission": "-1", "status": "ok", "climb_m": -1.5, "log10_dependability": -4.2,
                         "reason": "\tx"}, {"mission": "\rCR", "status": "no_route", "reason": "=1+1"}])  # fmt: skip
    rows = list(csv.DictReader(io.StringIO(text, newline="")))
    assert rows[0]["mission"] == "'-1" and rows[0]["climb_m"] == "-1.5" and rows[0]["reason"] == "'\tx"
    assert rows[0]["log10_dependability"] == "-4.2"  # a negative number stays a number
    assert rows[1]["mission"] == "'\nCR" and rows[1]["reason"] == "'=1+1"  # a carriage return: a quoted line feed
    assert len(rows) == 2
    assert [spreadsheet_text(t) for t in ("=a", "+a", "-a", "@a", "\ta", "\ra", "a=b", "", "'x", "a\r\nb")] == [
        "'=a", "'+a", "'-a", "'@a", "'\ta", "'\na", "a=b", "", "'x", "a\nb"
    ]  # fmt: skip


def test_batch_summary_escapes_text_and_keeps_numbers(tmp_path: Path) -> None:
    area = AreaOutcome(
        file="=cmd|' /C calc'!A0.toml", name="@area", status="ok", seconds=1.0,
        missions=(MissionOutcome("-mission", "ok", dependability=0.5, cost=-0.25, cells=3, handovers=0),),
    )  # fmt: skip
    write_summary([area], tmp_path / "batch_summary.csv")
    header, row = (tmp_path / "batch_summary.csv").read_text().splitlines()
    cells = dict(zip(header.split(","), row.split(","), strict=True))
    assert cells["area"] == "'@area" and cells["area_file"] == "'=cmd|' /C calc'!A0.toml"
    assert cells["mission"] == "'-mission" and cells["cost"] == "-0.25" and cells["dependability"] == "0.5"


# ------------------------------------------------------------------------------ control characters in names
@pytest.mark.parametrize(
    ("toml_name", "shown", "character"),
    [
        (r"a\nmission 'x': forged line", "\"a\\nmission 'x': forged line\"", "U+000A (LINE FEED)"),
        (r"nul\u0000", "'nul\\x00'", "U+0000 (NULL)"),
        (r"tab\there", "'tab\\there'", "U+0009 (CHARACTER TABULATION)"),
        (r"bell\u0007", "'bell\\x07'", "U+0007 (a control character)"),
        (r"\u202egnp.exe", "'\\u202egnp.exe'", "U+202E (RIGHT-TO-LEFT OVERRIDE)"),
    ],
)
def test_control_characters_in_mission_names_are_refused(
    tmp_path: Path, capsys: pytest.CaptureFixture[str], toml_name: str, shown: str, character: str
) -> None:
    area = write_small_area(tmp_path / "src", [("plain", *OK_ENDS)])
    area.write_text(area.read_text().replace('name = "plain"', f'name = "{toml_name}"'))
    code, out, err = run(["route", str(area), "--out", str(tmp_path / "out")], capsys)
    assert code == 2 and out == ""
    assert one_error_line(err) == (
        f"bvlos: error: {area}: key 'missions[0].name': mission {shown} holds the control character {character}; "
        "remove it"
    )
    assert not (tmp_path / "out").exists()


def test_a_zero_width_joiner_is_text(tmp_path: Path) -> None:
    area = write_small_area(tmp_path / "src", [("👩\u200d🚒 fire", *OK_ENDS)])
    assert read_area(area).missions[0].name == "👩\u200d🚒 fire"


def test_a_newline_after_the_area_name_is_refused(tmp_path: Path) -> None:
    area = write_small_area(tmp_path / "src", [OK_MISSION])
    area.write_text(area.read_text().replace('name = "small"', 'name = "small\\n"'))
    with pytest.raises(InputError) as info:
        read_area(area)
    assert (
        str(info.value) == f"{area}: key 'name': 'small\\n' holds the control character U+000A (LINE FEED); remove it"
    )


# ------------------------------------------------------------------------------ commands replace only their own runs
def run_folder(path: Path, run: RunKind) -> None:
    """A finished run of ``run`` at ``path`` with one file."""
    with staged_output(path, run=run) as tmp:
        (tmp / "routes.geojson").write_text("{}")
        (tmp / "plans").mkdir()
        (tmp / "plans" / "a.plan").write_text("{}")


def test_the_marker_records_the_kind_and_the_files(tmp_path: Path) -> None:
    run_folder(tmp_path / "out", RunKind("pareto", "m 1"))
    first, record = (tmp_path / "out" / MARKER).read_text().splitlines()
    assert first == (
        "This folder is one complete bvlos run (bvlos pareto --mission 'm 1'); only a run of the same kind replaces it."
    )
    assert json.loads(record) == {"kind": "pareto", "mission": "m 1", "files": ["plans/", "plans/a.plan",
                                                                                "routes.geojson"]}  # fmt: skip


@pytest.mark.parametrize(
    ("held", "writer", "replaced"),
    [
        (RunKind("route"), RunKind("route"), True),
        (RunKind("layers"), RunKind("layers"), True),
        (RunKind("pareto", "m1"), RunKind("pareto", "m1"), True),
        (RunKind("route"), RunKind("layers"), False),
        (RunKind("layers"), RunKind("route"), False),
        (RunKind("route"), RunKind("pareto", "m1"), False),
        (RunKind("pareto", "m1"), RunKind("pareto", "m2"), False),
        (RunKind("pareto", "m1"), RunKind("route"), False),
    ],
)
def test_a_run_replaces_only_a_run_of_its_kind(tmp_path: Path, held: RunKind, writer: RunKind, replaced: bool) -> None:
    out = tmp_path / "out"
    run_folder(out, held)
    if replaced:
        check_output_folder(out, run=writer)
        run_folder(out, writer)
        return
    with pytest.raises(InputError) as info:
        check_output_folder(out, run=writer)
    assert str(info.value) == (
        f"--out {out}: holds a run of 'bvlos {held.command}', which 'bvlos {writer.command}' does not replace; "
        "choose a new or empty folder for --out, or remove this one"
    )
    with pytest.raises(InputError), staged_output(out, run=writer):
        pytest.fail("never reached")
    assert (out / "plans" / "a.plan").exists()


def test_a_file_put_into_a_run_is_never_deleted(tmp_path: Path) -> None:
    out = tmp_path / "out"
    run_folder(out, RunKind())
    (out / "plans" / "my notes.txt").write_text("mine")
    with pytest.raises(InputError) as info:
        check_output_folder(out)
    assert str(info.value) == (
        f"--out {out}: holds files the bvlos run there did not write (plans/my notes.txt) and bvlos replaces its "
        "output folder whole; move them out of it, or choose another --out"
    )
    (out / "plans" / "my notes.txt").unlink()
    (out / "mine").mkdir()  # an empty folder of the user's too
    with pytest.raises(InputError, match=r"did not write \(mine/\)"):
        check_output_folder(out)
    (out / "mine").rmdir()
    (out / "routes.geojson.aux.xml").write_text("<PAMDataset/>")  # GDAL's side-car (QGIS opened a file): replaced
    run_folder(out, RunKind())
    assert not (out / "routes.geojson.aux.xml").exists()


def test_a_legacy_marker_is_a_route_run_of_its_manifest(tmp_path: Path) -> None:
    out = tmp_path / "out"
    out.mkdir()
    (out / MARKER).write_text("This folder is one complete bvlos run; each run replaces it whole.\n")
    (out / "routes.geojson").write_text("{}")
    (out / "manifest.json").write_text(json.dumps({"outputs": {"routes.geojson": {}, "plans/a.plan": {}}}))
    (out / "plans").mkdir()
    (out / "plans" / "a.plan").write_text("{}")
    with pytest.raises(InputError, match="holds a run of 'bvlos route', which 'bvlos layers' does not replace"):
        check_output_folder(out, run=RunKind("layers"))
    (out / "notes.txt").write_text("mine")
    with pytest.raises(InputError, match=r"did not write \(notes\.txt\)"):
        check_output_folder(out, run=RunKind("route"))
    (out / "notes.txt").unlink()
    run_folder(out, RunKind("route"))
    assert json.loads((out / MARKER).read_text().splitlines()[1])["kind"] == "route"


# ------------------------------------------------------------------------------ the commands, end to end
@pytest.fixture
def planted(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> tuple[Path, Path]:
    """The small area (two missions), run from ``tmp_path`` (so build/ is there), and a user's file beside the
    build folders."""
    area = write_small_area(tmp_path / "src", [OK_MISSION, ("short", (3, 3, 20.0), (8, 3, 20.0))])
    monkeypatch.chdir(tmp_path)
    (tmp_path / "build").mkdir()
    beside = tmp_path / "build" / "mine.txt"
    beside.write_text("mine")
    return area, beside


def forbid_work(monkeypatch: pytest.MonkeyPatch) -> None:
    """Planning or building layers fails the test: a refusal must come before any work."""

    def never(*args: object, **kwargs: object) -> None:
        pytest.fail("the command worked before refusing its output folder")

    monkeypatch.setattr(bvlos.cli, "plan_area", never)
    monkeypatch.setattr(bvlos.cli, "build_area_layers", never)


def test_route_layers_and_pareto_keep_their_own_default_folders(
    planted: tuple[Path, Path], capsys: pytest.CaptureFixture[str]
) -> None:
    area, beside = planted
    assert run(["route", str(area)], capsys)[0] == 0
    route_files = sorted(p.relative_to("build/small").as_posix() for p in Path("build/small").rglob("*"))
    assert "plans/along-row-3.plan" in route_files and "profiles/short.png" in route_files
    code, out, _ = run(["layers", str(area)], capsys)
    assert code == 0 and out == "layers of 'small' written to build/small-layers\n"
    for mission in (OK_MISSION[0], "short"):
        assert run(["pareto", str(area), "--mission", mission], capsys)[0] == 0
    assert run(["pareto", str(area), "--mission", "short"], capsys)[0] == 0  # the same again replaces its own
    assert sorted(p.relative_to("build/small").as_posix() for p in Path("build/small").rglob("*")) == route_files
    assert (Path("build/small-pareto-along-row-3") / "pareto_along-row-3.geojson").exists()
    assert (Path("build/small-pareto-short") / "pareto_short.geojson").exists()
    assert not (Path("build/small-layers") / "routes.geojson").exists()
    assert beside.read_text() == "mine"


@pytest.mark.parametrize(
    ("args", "held", "message"),
    [
        (["layers", "{area}", "--out", "build/small"], "route",
         "holds a run of 'bvlos route', which 'bvlos layers' does not replace; use --out build/small-layers (the "
         "default of 'bvlos layers'), or another new or empty folder"),
        (["route", "{area}", "--out", "build/small-layers"], "layers",
         "holds a run of 'bvlos layers', which 'bvlos route' does not replace; use --out build/small (the default of "
         "'bvlos route'), or another new or empty folder"),
        (["pareto", "{area}", "--mission", "short", "--out", "build/small"], "route",
         "holds a run of 'bvlos route', which 'bvlos pareto --mission 'short'' does not replace; use --out "
         "build/small-pareto-short (the default of 'bvlos pareto'), or another new or empty folder"),
        (["pareto", "{area}", "--mission", "short", "--out", "build/p"], "pareto along-row-3",
         "holds a run of 'bvlos pareto --mission 'along-row-3'', which 'bvlos pareto --mission 'short'' does not "
         "replace; use --out build/small-pareto-short (the default of 'bvlos pareto'), or another new or empty "
         "folder"),
    ],
)  # fmt: skip
def test_a_command_refuses_another_kind_of_run_before_any_work(
    planted: tuple[Path, Path], capsys: pytest.CaptureFixture[str], monkeypatch: pytest.MonkeyPatch,
    args: list[str], held: str, message: str,
) -> None:  # fmt: skip
    area, beside = planted
    out = Path(args[args.index("--out") + 1])
    kind, _, mission = held.partition(" ")
    run_folder(out, RunKind(kind, mission or None))
    before = sorted(out.rglob("*"))
    forbid_work(monkeypatch)
    code, _, err = run([a.format(area=area) for a in args], capsys)
    assert code == 2
    assert one_error_line(err) == f"bvlos: error: --out {out}: {message}"
    assert sorted(out.rglob("*")) == before and beside.read_text() == "mine"


@pytest.mark.parametrize("command", ["route", "layers", "pareto"])
def test_no_command_deletes_a_file_it_did_not_write(
    planted: tuple[Path, Path], capsys: pytest.CaptureFixture[str], monkeypatch: pytest.MonkeyPatch, command: str
) -> None:
    area, beside = planted
    args = [command, str(area), *(["--mission", "short"] if command == "pareto" else [])]
    assert run(args, capsys)[0] == 0
    folder = {"route": "build/small", "layers": "build/small-layers", "pareto": "build/small-pareto-short"}[command]
    user = Path(folder) / "layers" / "my edit.qml"
    user.write_text("mine")
    forbid_work(monkeypatch)
    code, _, err = run(args, capsys)
    assert code == 2
    assert one_error_line(err) == (
        f"bvlos: error: --out {folder}: holds files the bvlos run there did not write (layers/my edit.qml) and bvlos "
        "replaces its output folder whole; move them out of it, or choose another --out"
    )
    assert user.read_text() == "mine" and beside.read_text() == "mine"


def test_batch_deletes_no_file_it_did_not_write(planted: tuple[Path, Path], capsys: pytest.CaptureFixture[str]) -> None:
    area, beside = planted
    assert run(["-q", "batch", str(area), "--workers", "1"], capsys)[0] == 0  # build/small, build/batch_summary.csv
    assert beside.read_text() == "mine"
    user = Path("build/small/plans/mine.plan")
    user.write_text("mine")
    code, out, _ = run(["-q", "batch", str(area), "--workers", "1"], capsys)
    assert code == 1
    assert "holds files the bvlos run there did not write (plans/mine.plan)" in out
    assert user.read_text() == "mine" and beside.read_text() == "mine"
    assert (Path("build/small") / "routes.geojson").exists()  # the first batch's run is still there
