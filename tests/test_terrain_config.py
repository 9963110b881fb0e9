"""The area file's ``[terrain]`` (bvlos.config.terrain, bvlos.config.parse): its rules, each problem under its key; the
stage cache keys and the manifest with and without it.

The DEM files are tiny stand-ins written in tmp_path (the checks only need a file with the right ending), or the real
SRTM tile, NLS XYZ file and geoid grids of the shared data folder (``real_data``).
"""

from __future__ import annotations

import hashlib
import json
import os
from pathlib import Path

import numpy as np
import pyproj
import pytest
from pyproj import CRS

import bvlos
import bvlos.workflow.cache as cache
from bvlos.config.area import Area, Sources
from bvlos.config.terrain import DATUMS, DemSource, TerrainSettings
from bvlos.errors import ProblemsError
from bvlos.export.manifest import input_records, settings_record
from bvlos.grid import Grid
from bvlos.io.area import read_area
from conftest import OK_MISSION, SMALL_CRS, write_small_area
from test_area import HEAD, SOURCES, raises_naming, write_area
from test_trust import refused

OPERATIONAL = '[flight]\npreset = "operational"\n'


def area_with(tmp_path: Path, tables: str, *, flight: str = OPERATIONAL) -> Path:
    """The tiny area of test_area.py with ``[flight]`` and ``tables``, and stand-in DEM files (``dem/``)."""
    dem = tmp_path / "dem"
    dem.mkdir(parents=True, exist_ok=True)
    for name in ("a.tif", "b.xyz.gz", "N43E007.HGT.ZIP", "plain.png"):
        (dem / name).write_bytes(b"not really a DEM\n")
    (tmp_path / "geoid").mkdir(exist_ok=True)
    (tmp_path / "geoid" / "us_nga_egm96_15.tif").write_bytes(b"grid\n")
    return write_area(tmp_path, tables=SOURCES + flight + tables)


def dem_table(path: str = "dem/a.tif", datum: str | None = "egm96", extra: str = "") -> str:
    return f'[[terrain.dem]]\npath = "{path}"\n' + (f'datum = "{datum}"\n' if datum else "") + extra


# ------------------------------------------------------------------------------ read back
def test_without_terrain_the_area_has_none(tmp_path: Path) -> None:
    area = read_area(area_with(tmp_path, ""))
    assert area.terrain is None
    assert "terrain" not in settings_record(area)
    assert all(not r["key"].startswith("terrain") for r in input_records(area))


def test_a_valid_terrain_is_read_back_relative_to_the_area_file(tmp_path: Path) -> None:
    tables = (
        '[terrain]\ngeoid_grids = "geoid"\n'
        + dem_table("dem/a.tif", "n2000")
        + dem_table("dem/b.xyz.gz", "ellipsoid", 'crs = "EPSG:3067"\n')
        + dem_table("dem/N43E007.HGT.ZIP", "egm96")  # endings are case-insensitive
    )
    area = read_area(area_with(tmp_path, tables))
    assert area.terrain == TerrainSettings(
        dems=(
            DemSource(tmp_path / "dem" / "a.tif", "n2000"),
            DemSource(tmp_path / "dem" / "b.xyz.gz", "ellipsoid", "EPSG:3067"),
            DemSource(tmp_path / "dem" / "N43E007.HGT.ZIP", "egm96"),
        ),
        geoid_grids=tmp_path / "geoid",
    )


def test_the_real_dems_and_geoid_grids(tmp_path: Path, real_data: Path) -> None:
    """The issue's example: the Monaco SRTM tile and the Helsinki NLS XYZ file, paths relative to the area file."""
    rel = Path(os.path.relpath(real_data, tmp_path))
    tables = (
        f'[terrain]\ngeoid_grids = "{rel / "geoid"}"\n'
        + dem_table(str(rel / "monaco" / "srtm3_N43E007.hgt.zip"), "egm96")
        + dem_table(str(rel / "helsinki" / "nls_dem10m_L4133C_2013.xyz.gz"), "n2000", 'crs = "EPSG:3067"\n')
    )
    terrain = read_area(area_with(tmp_path, tables)).terrain
    assert terrain is not None
    assert [d.path.resolve() for d in terrain.dems] == [
        (real_data / "monaco" / "srtm3_N43E007.hgt.zip").resolve(),
        (real_data / "helsinki" / "nls_dem10m_L4133C_2013.xyz.gz").resolve(),
    ]
    assert [(d.datum, d.crs) for d in terrain.dems] == [("egm96", None), ("n2000", "EPSG:3067")]
    assert terrain.geoid_grids is not None and terrain.geoid_grids.resolve() == (real_data / "geoid").resolve()


# ------------------------------------------------------------------------------ each rule, under its key
DATUM_LIST = r"one of 'egm96', 'n2000', 'ngf-ign69', 'ellipsoid'"


@pytest.mark.parametrize(
    ("tables", "key", "text"),
    [
        ("[terrain]\n", "terrain.dem", "at least one \\[\\[terrain.dem\\]\\] is required"),
        ('[terrain]\ndem = "dem/a.tif"\n', "terrain.dem", "must be an array of tables: \\[\\[terrain.dem\\]\\]"),
        ('[[terrain.dem]]\ndatum = "egm96"\n', "terrain.dem[0].path", "is required: the DEM file"),
        (dem_table("dem/none.tif"), "terrain.dem[0].path", "file .*none.tif does not exist"),
        (dem_table("dem"), "terrain.dem[0].path", ".*dem is a directory, not a file"),
        (dem_table("dem/plain.png"), "terrain.dem[0].path",
         "plain.png is not a DEM bvlos reads: name a .tif, .tiff, .hgt, .hgt.zip, .xyz, .xyz.gz file"),
        ('[[terrain.dem]]\npath = 7\ndatum = "egm96"\n', "terrain.dem[0].path", "7 must be a file path"),
        (dem_table(datum=None), "terrain.dem[0].datum",
         f"is required: the vertical datum of the heights, {DATUM_LIST}"),
        (dem_table(datum="EGM96"), "terrain.dem[0].datum", f"'EGM96' is not {DATUM_LIST}"),
        (dem_table("dem/b.xyz.gz"), "terrain.dem[0].crs",
         "is required for b.xyz.gz: XYZ files carry no CRS \\(e.g. crs = 'EPSG:3067'\\)"),
        (dem_table(extra='crs = "EPSG:99999"\n'), "terrain.dem[0].crs", "'EPSG:99999' is not a CRS pyproj knows"),
        (dem_table(extra="crs = 3067\n"), "terrain.dem[0].crs", "3067 must be a CRS as text"),
        (dem_table(extra="height_offset = 2\n"), "terrain.dem[0].height_offset",
         "unknown key \\(expected one of crs, datum, path\\)"),
        ("[terrain]\nresolution_m = 10\n" + dem_table(), "terrain.resolution_m",
         "unknown key \\(expected one of dem, geoid_grids\\)"),
        ('[terrain]\ngeoid_grids = "nowhere"\n' + dem_table(), "terrain.geoid_grids",
         ".*nowhere does not exist; name the folder that holds the geoid grids"),
        ('[terrain]\ngeoid_grids = "dem/a.tif"\n' + dem_table(), "terrain.geoid_grids",
         ".*a.tif is a file, not a folder"),
        (dem_table() + dem_table(datum="wgs84"), "terrain.dem[1].datum", f"'wgs84' is not {DATUM_LIST}"),
    ],
)  # fmt: skip
def test_each_rule_is_one_problem_under_its_key(tmp_path: Path, tables: str, key: str, text: str) -> None:
    path = area_with(tmp_path, tables)
    with raises_naming(path, key, text):
        read_area(path)


def test_terrain_must_be_a_table(tmp_path: Path) -> None:
    path = write_area(tmp_path, head=HEAD + 'terrain = "srtm.hgt"\n', tables=SOURCES + OPERATIONAL)
    with raises_naming(path, "terrain", "must be a table"):
        read_area(path)


@pytest.mark.parametrize("flight", ["", '[flight]\npreset = "paper"\n', "[flight]\nmin_altitude_m = 30\n"])
def test_terrain_needs_the_operational_preset(tmp_path: Path, flight: str) -> None:
    """Without [flight], or with the paper preset (named, or the default under overrides), [terrain] is refused."""
    path = area_with(tmp_path, dem_table(), flight=flight)
    with raises_naming(
        path,
        "terrain",
        "needs the operational flight preset \\(the paper's model is flat ground\\): "
        'set \\[flight\\] preset = "operational" or remove \\[terrain\\]',
    ):
        read_area(path)


def test_every_problem_is_collected(tmp_path: Path) -> None:
    path = area_with(tmp_path, dem_table("dem/none.xyz", "geoid") + dem_table("dem/plain.png"), flight="")
    with pytest.raises(bvlos.InputError) as info:
        read_area(path)
    message = str(info.value)
    for key in ("terrain", "terrain.dem[0].path", "terrain.dem[0].datum", "terrain.dem[0].crs", "terrain.dem[1].path"):
        assert f"key '{key}': " in message
    assert message.count("key '") == 5  # one problem per key


def test_values_built_in_code_check_themselves() -> None:
    with pytest.raises(ProblemsError) as info:
        DemSource(Path("heights.png"), "msl")
    assert [p.key for p in info.value.problems] == ["path", "datum"]
    with pytest.raises(ProblemsError, match="crs: is required for h.xyz: XYZ files carry no CRS"):
        DemSource(Path("h.xyz"), "n2000")
    with pytest.raises(ProblemsError, match=r"at least one \[\[terrain.dem\]\] is required"):
        TerrainSettings(dems=())
    assert DATUMS == ("egm96", "n2000", "ngf-ign69", "ellipsoid")


def test_the_cli_refuses_a_bad_terrain_with_exit_2_and_one_line(tmp_path: Path, capsys: pytest.CaptureFixture[str]):
    extra = OPERATIONAL + dem_table("nothere.tif", "egm96")
    area = write_small_area(tmp_path / "area", [OK_MISSION], extra=extra)
    refused(area, capsys, r"small.toml: key 'terrain.dem\[0\].path': file .*nothere.tif does not exist")


# ------------------------------------------------------------------------------ stage cache and manifest
def fixed_area() -> Area:
    """An area built in code whose keys depend on no file: its paths exist nowhere (their sha256 is null)."""
    grid = Grid.from_bounds((385000.0, 6671000.0, 385100.0, 6671100.0), CRS("EPSG:32635"), 10.0, 40.0)
    sources = Sources(towers=(Path("/nonexistent/towers.csv"),), cache_folder=Path("/nonexistent/cache"))
    return Area(name="fixed", path=Path("/nonexistent/area.toml"), grid=grid, sources=sources)


#: sha256 of each stage's key settings of `fixed_area` (its grid left out: the CRS's WKT is PROJ's), computed at
#: commit c5c17e5 (before [terrain] existed). A change here means the keys of every area without [terrain] changed;
#: update the literals only with a change that means to.
KEYS_BEFORE_TERRAIN = {  # as of issue 20 (its [flight], [drone] and obstacle settings rebuild every stage once)
    "read.sources": "d29c8f3141e5b37fa504c91017166e95770d09d14d4e3acc50f69e1da4dbfe2f",
    "read.zones": "abe741d57b6a48a553a2cebb621cde2ae9ce9d3d1aceb18f5ecac6b8ec4f88bd",
    "layers.base": "1b63daa665ac252a2273e07d30b7daeffa4f918e1c3b68f9900c72da76f84f61",  # issue 22: without flight.end
    "towers": "bf9873b33912d92354de6f8c33b8fdfa4922192c27b167269c860ce04ab7f570",
    "pairs": "7f91f3c40420736df845c3e4085999a42c35733695547faf6cf89196ff2334e2",
}


def settings_digest(area: Area, stage: str, memo: dict[str, str | None] | None = None) -> str:
    settings = cache.area_settings(area, (*cache.IGNORED[stage], "grid"), memo)
    return hashlib.sha256(json.dumps(settings, sort_keys=True, separators=(",", ":")).encode()).hexdigest()


def test_an_area_without_terrain_keeps_its_keys() -> None:
    area = fixed_area()
    assert area.terrain is None
    assert "terrain" not in cache.area_settings(area)
    assert {stage: settings_digest(area, stage) for stage in cache.IGNORED} == KEYS_BEFORE_TERRAIN


def terrain_area(tmp_path: Path) -> Area:
    return read_area(area_with(tmp_path, '[terrain]\ngeoid_grids = "geoid"\n' + dem_table()))


def test_the_terrain_keys_the_sources_read_and_after_with_the_dem_bytes(tmp_path: Path) -> None:
    area = terrain_area(tmp_path)
    before = {stage: settings_digest(area, stage, {}) for stage in cache.IGNORED}
    terrain = cache.area_settings(area, cache.IGNORED["layers.base"])["terrain"]
    assert terrain["proj"] == pyproj.proj_version_str
    assert terrain["dems"][0]["path"]["sha256"] == hashlib.sha256(b"not really a DEM\n").hexdigest()
    assert terrain["geoid_grid_files"] == {"us_nga_egm96_15.tif": hashlib.sha256(b"grid\n").hexdigest()}
    (tmp_path / "dem" / "a.tif").write_bytes(b"other heights\n")
    after = {stage: settings_digest(area, stage, {}) for stage in cache.IGNORED}
    assert {s for s in before if before[s] != after[s]} == {"read.sources", "layers.base", "towers", "pairs"}
    (tmp_path / "geoid" / "us_nga_egm96_15.tif").write_bytes(b"another grid\n")
    assert settings_digest(area, "layers.base", {}) != after["layers.base"]


def _flat_dem(path: Path, height: float) -> None:
    """A 10 m GeoTIFF DEM of ``height`` m (EGM96) over the small area of conftest.py and 100 m around it."""
    import rasterio
    from rasterio.transform import from_origin

    with rasterio.open(
        path, "w", driver="GTiff", width=40, height=40, count=1, dtype="float32", crs=SMALL_CRS,
        transform=from_origin(384900, 6672300, 10, 10),
    ) as dst:  # fmt: skip
        dst.write(np.full((1, 40, 40), height, dtype=np.float32))


def test_a_changed_dem_rebuilds_the_sources_read_and_every_stage_after(tmp_path: Path) -> None:
    stages = tmp_path / "cache"
    (tmp_path / "area").mkdir()
    _flat_dem(tmp_path / "area" / "dem.tif", 5.0)
    area = write_small_area(tmp_path / "area", [OK_MISSION], extra=OPERATIONAL + dem_table("dem.tif"))
    assert bvlos.plan_area(area, cache=stages).cache_hits == dict.fromkeys(cache.CACHED_STAGES, False)
    assert bvlos.plan_area(area, cache=stages).cache_hits == dict.fromkeys(cache.CACHED_STAGES, True)
    _flat_dem(tmp_path / "area" / "dem.tif", 6.0)
    hits = bvlos.plan_area(area, cache=stages).cache_hits
    assert hits == {"read.sources": False, "read.zones": True, "layers.base": False, "layers.nofly": False,
                    "layers.timed": False, "towers": False, "pairs": False}  # fmt: skip


def test_the_manifest_lists_the_terrain(tmp_path: Path) -> None:
    area = terrain_area(tmp_path)
    assert settings_record(area)["terrain"] == {
        "dems": [{"path": str(tmp_path / "dem" / "a.tif"), "datum": "egm96", "crs": None}],
        "geoid_grids": str(tmp_path / "geoid"),
    }
    record = [r for r in input_records(area) if r["key"].startswith("terrain")]
    assert record == [
        {"key": "terrain.dem[0].path", "path": str(tmp_path / "dem" / "a.tif"), "size": 17,
         "sha256": hashlib.sha256(b"not really a DEM\n").hexdigest()},
    ]  # fmt: skip
