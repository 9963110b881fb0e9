"""What `bvlos route` writes on stderr (issue 22, item 9): warnings and one `wrote` line by default, the stages under
-v, each fact once, the final folder only, normalised paths; through a real process on the sample area."""

from __future__ import annotations

import collections
import os
import re
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
SAMPLE = ROOT / "pipeline" / "areas" / "helsinki.toml"

#: stderr lines of the sample area's default `route` (measured: 6 warnings and the `wrote` line; 56 before issue 22).
MAX_DEFAULT_LINES = 7


def _route(tmp_path: Path, *flags: str) -> subprocess.CompletedProcess[str]:
    env = {**os.environ, "PYTHONPATH": str(ROOT / "src")}
    out = tmp_path / "out"
    return subprocess.run(
        [sys.executable, "-m", "bvlos.cli", "route", str(SAMPLE), "--out", str(out), *flags],
        capture_output=True, text=True, check=False, env=env, cwd=ROOT,
    )  # fmt: skip


def _common(err: str, out: Path) -> None:
    assert ".new-" not in err, err  # the staging folder of the swap is gone when the user reads the line
    assert "/../" not in err and "/./" not in err, err
    assert err.strip().splitlines()[-1] == f"bvlos: wrote {out} in " + err.strip().rsplit(" in ", 1)[1]


@pytest.fixture(scope="module")
def runs(tmp_path_factory: pytest.TempPathFactory) -> dict[str, tuple[subprocess.CompletedProcess[str], Path]]:
    done = {}
    for name, flags in (("default", ()), ("verbose", ("-v",))):
        folder = tmp_path_factory.mktemp(name)
        done[name] = (_route(folder, "--cache", str(folder / "cache"), *flags), folder / "out")
    return done


def test_default_is_warnings_and_the_wrote_line(runs):
    proc, out = runs["default"]
    assert proc.returncode == 0, proc.stderr
    lines = proc.stderr.strip().splitlines()
    assert len(lines) <= MAX_DEFAULT_LINES, proc.stderr
    assert all(line.startswith(("WARNING ", "bvlos: ")) for line in lines), proc.stderr
    assert not any(line.startswith(("INFO ", "DEBUG ")) for line in lines)
    assert re.search(r"^kamppi-to-kaisaniemi\s+ok\s", proc.stdout, re.M)  # the table on stdout
    _common(proc.stderr, out)


def test_verbose_says_each_fact_once(runs):
    proc, out = runs["verbose"]
    assert proc.returncode == 0, proc.stderr
    err = proc.stderr
    lines = err.strip().splitlines()
    assert any(line.startswith("INFO ") for line in lines) and not any(line.startswith("DEBUG ") for line in lines)
    repeated = [line for line, n in collections.Counter(lines).items() if n > 1]
    assert repeated == [], repeated
    assert err.count("entrance nodes") == 1  # what the OSM file left out: once, where it is read
    assert err.count("scenario_nofly.geojson: 1 zone volumes") == 1  # read and counted in one line, not two
    assert len(re.findall(r"fence: \d+ polygons", err)) == 3  # once per mission, each naming it
    assert all(re.search(r"mission '[^']+': fence:", line) for line in lines if "fence:" in line)
    # the layers before the zones say nothing of them; the line with the zones says how much they block
    no_fly = re.findall(r"no-fly in ([\d.]+)% of ground cells", err)
    assert no_fly == ["2.4"], err
    # the obstacles: one total line, the dropped ones with their reasons (no second count without a why)
    assert len(re.findall(r"other obstacles", err)) == 1
    assert "1,165 read, 1,151 placed in the box, 14 dropped (13 tagged as a building, 1 below ground)" in err
    _common(err, out)


def test_verbosity_levels():
    import logging

    from bvlos.cli import VERBOSITY_LEVELS
    from bvlos.errors import NOTICE

    assert VERBOSITY_LEVELS == (NOTICE, logging.INFO, logging.DEBUG)  # default, -v, -vv (and more)
    assert logging.INFO < NOTICE < logging.WARNING


def test_source_paths_are_normalised(tmp_path):
    from bvlos.io.area import read_area

    area = read_area(SAMPLE)
    assert ".." not in area.sources.population.parts  # pipeline/areas/../../sample_data/... read as sample_data/...
    assert area.sources.population == ROOT / "sample_data" / "helsinki" / "scenario_population.tif"
    # a relative path through a symbolic link keeps its `..` (lexically removing it would name another file)
    (tmp_path / "real" / "deep").mkdir(parents=True)
    (tmp_path / "real" / "x.tif").write_bytes(b"")
    (tmp_path / "link").symlink_to(tmp_path / "real" / "deep")
    from bvlos.config.parse import normalised

    through = tmp_path / "link" / ".." / "x.tif"
    assert normalised(through) == through and through.exists()
    assert normalised(tmp_path / "real" / "deep" / ".." / "x.tif") == tmp_path / "real" / "x.tif"


def test_first_compilation_is_detected_from_numba_s_cache(tmp_path):
    """With an empty numba cache (a fresh machine) the search kernels and the area's link model's are missing;
    the notice's test is the cache index numba itself reads."""
    code = (
        "from bvlos.io.area import read_area; from bvlos.workflow.estimate import kernel_cache; "
        f"print(kernel_cache(read_area({str(SAMPLE)!r})).missing)"
    )
    env = {**os.environ, "PYTHONPATH": str(ROOT / "src"), "NUMBA_CACHE_DIR": str(tmp_path / "numba")}
    fresh = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True, env=env)
    assert fresh.stdout.strip() == "('search', 'paper')"


def test_compile_notice_is_one_line(monkeypatch, caplog):
    import logging

    import bvlos.workflow.area_plan as a
    from bvlos.errors import NOTICE
    from bvlos.io.area import read_area

    monkeypatch.setattr("bvlos.workflow.estimate._cached", lambda module, name: False)
    with caplog.at_level(logging.INFO, logger="bvlos"):
        a._compile_notice(read_area(SAMPLE))
    notices = [r for r in caplog.records if r.levelno == NOTICE]
    assert len(notices) == 1
    assert (
        notices[0]
        .getMessage()
        .startswith("first run on this machine: compiling the numba kernels of search, paper (about 12 s on an idle")
    )


@pytest.mark.realdata
def test_real_area_default_output(tmp_path, real_data):
    """helsinki-real: 65 stderr lines before issue 22, now the warnings and the `wrote` line."""
    env = {**os.environ, "PYTHONPATH": str(ROOT / "src")}
    area = ROOT / "pipeline" / "areas" / "helsinki-real.toml"
    proc = subprocess.run(
        [sys.executable, "-m", "bvlos.cli", "route", str(area), "--out", str(tmp_path / "out"), "--cache",
         str(tmp_path / "cache")], capture_output=True, text=True, check=False, env=env, cwd=ROOT,
    )  # fmt: skip
    assert proc.returncode == 0, proc.stderr
    lines = proc.stderr.strip().splitlines()
    assert len(lines) <= 6 and all(line.startswith(("WARNING ", "bvlos: ")) for line in lines), proc.stderr
    _common(proc.stderr, tmp_path / "out")


# --- item 10: the files of the same default run ---------------------------------------------------------------


def test_every_leg_is_a_valid_geometry(runs):
    import json

    import pyogrio
    import shapely

    _, out = runs["default"]
    doc = json.loads((out / "segments.geojson").read_text())
    vertical = [f for f in doc["features"] if not f["geometry"]["coordinates"]]
    assert len(vertical) == 6  # a take-off and a landing per mission (6 of 47 were invalid two-point lines)
    assert {f["properties"]["leg_kind"] for f in vertical} == {"takeoff", "landing"}
    for f in vertical:  # the column is the next (take-off) or previous (landing) leg's end in plan view
        p = f["properties"]
        assert isinstance(p["column_lon"], float) and isinstance(p["column_lat"], float)
        assert p["altitude_m"] != p["altitude_end_m"]
    frame = pyogrio.read_dataframe(out / "segments.geojson")
    assert len(frame) == len(doc["features"]) and shapely.is_valid(frame.geometry.values).all()
    assert pyogrio.read_info(out / "segments.geojson")["geometry_type"] == "LineString Z"
    assert shapely.is_valid(shapely.force_2d(frame.geometry.values)).all()


def test_zone_limits_are_numbers_for_ogr(runs):
    import pyogrio

    _, out = runs["default"]
    info = pyogrio.read_info(out / "zones.geojson")
    types = dict(zip(info["fields"], info["dtypes"], strict=True))
    # the sample's zone has no vertical limits: the columns are left out rather than typed String by OGR
    assert all(types.get(k, "float64") == "float64" for k in ("lower_m", "upper_m", "lower_amsl_m", "upper_amsl_m"))
    assert all(t != "object" or k not in ("lower_m", "upper_m") for k, t in types.items())
