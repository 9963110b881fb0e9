"""The SINR and RSRP outputs: ``layers/sinr.tif`` and ``layers/rsrp.tif`` (the best pair of each cube), and the route
figures ``sinr_min_db``, ``sinr_p5_db`` and ``sinr_below_s`` in routes.geojson, summary.csv and the profile.

The pairs' SINR is the 3GPP link model's (``CubeTowers.sinr_db``); until it exists, a stand-in gives the physical
model's pairs a SINR of ``power_dbm / 2 + 25`` dB and an L from it (``sinr_stand_in``). The numbers by hand are on
hand-built pairs (the row of four cubes of tests/test_legs.py).
"""

from __future__ import annotations

import csv
import dataclasses
import json
import math
from pathlib import Path

import numpy as np
import pytest
import rasterio

import bvlos
from bvlos.cli import main
from bvlos.export.colour_ranges import diverging_stops
from bvlos.export.styles import sinr_style
from bvlos.plan.cubetowers import CubeTowers
from bvlos.plan.legs import cube_profile, profile_sinr, sinr_figures
from conftest import OK_MISSION, write_small_area
from test_legs import SAFENESS, TOWERS, line

# the physical model with towers reaching 60 m: the row of towers is covered, the far corner (18, 12) is not
PHYSICAL = '[link]\nmodel = "physical"\nmax_range_m = 60\n'
DARK = ("to-the-dark-corner", (3, 3, 20.0), (18, 12, 20.0))


# ---------------------------------------------------------------------------------------------------------------
# The pairs by hand


def test_best_pair_of_each_cube_and_its_values() -> None:
    # (h, m, n) = (2, 1, 3): cube 0 sees towers 4 (L 0.5) and 2 (L 0.5, a tie: the lower tower wins) and 7 (0.25);
    # cube 1 none; cube 2 tower 1 (L 0.75); cube 3 towers 0 (0.5) and 3 (0.875); cubes 4, 5 none. Given unsorted.
    cube = np.array([3, 0, 2, 0, 3, 0])
    tower = np.array([3, 4, 1, 2, 0, 7])
    link = np.array([0.875, 0.5, 0.75, 0.5, 0.5, 0.25])
    sinr = np.array([4.5, -1.0, -7.25, 3.0, 9.0, 12.0], dtype=np.float32)
    power = np.array([-71.0, -80.0, -90.5, -60.0, -65.0, -55.0], dtype=np.float32)
    ct = CubeTowers.from_pairs((2, 1, 3), cube, tower, link, sinr_db=sinr, power_dbm=power)
    assert ct.tower.tolist() == [2, 4, 7, 1, 0, 3]  # sorted by cube, then tower, the SINR and power with them
    assert ct.sinr_db.tolist() == [3.0, -1.0, 12.0, -7.25, 9.0, 4.5]
    assert ct.power_dbm.tolist() == [-60.0, -80.0, -55.0, -90.5, -65.0, -71.0]
    assert ct.best_pairs().reshape(-1).tolist() == [0, -1, 3, 5, -1, -1]
    sinr_layer = ct.best_pair_values(ct.sinr_db)
    assert sinr_layer.dtype == np.float32 and sinr_layer.shape == (2, 1, 3)
    np.testing.assert_array_equal(sinr_layer.reshape(-1), [3.0, np.nan, -7.25, 4.5, np.nan, np.nan])
    np.testing.assert_array_equal(ct.best_pair_values(ct.power_dbm).reshape(-1),
                                  [-60.0, np.nan, -90.5, -71.0, np.nan, np.nan])  # fmt: skip
    # the same pair as the coverage layer's best L
    np.testing.assert_allclose(ct.best_links()[0].reshape(-1), [0.5, 0, 0.75, 0.875, 0, 0])
    # without them, as before
    plain = CubeTowers.from_pairs((2, 1, 3), cube, tower, link)
    assert plain.sinr_db is None and plain.power_dbm is None


def test_pairs_refuse_values_of_another_length() -> None:
    with pytest.raises(ValueError, match=r"sinr_db has the shape \(2,\), not the pairs' \(3,\)"):
        CubeTowers.from_pairs((1, 1, 3), np.arange(3), np.zeros(3, int), np.full(3, 0.5), sinr_db=np.zeros(2))
    ct = CubeTowers.from_pairs((1, 1, 3), np.arange(3), np.zeros(3, int), np.full(3, 0.5))
    with pytest.raises(ValueError, match=r"values have the shape \(4,\)"):
        ct.best_pair_values(np.zeros(4))


# ---------------------------------------------------------------------------------------------------------------
# The route figures by hand

# tests/test_legs.py's row: pairs (cube, tower) (0, 0) (1, 0) (1, 1) (2, 1) (3, 1), L 0.9 0.8 0.5 0.7 0.6; the line
# from the centre of cube 0 to that of cube 3 is served by towers 0, 0, 1, 1 over 5, 10, 10, 5 m. The SINR of
# each pair: 3, -2, 10 (tower 1 in cube 1: not serving), -8, -4 dB.
SINR = np.array([3.0, -2.0, 10.0, -8.0, -4.0], dtype=np.float32)
ROW = dataclasses.replace(TOWERS, sinr_db=SINR, power_dbm=np.array([-70, -75, -60, -80, -85], dtype=np.float32))


def test_route_figures_by_hand() -> None:
    fl = line([[0.5, 0.5, 1], [3.5, 0.5, 1]])
    prof = cube_profile(fl, ROW, SAFENESS, 10.0)
    assert prof.tower.tolist() == [0, 0, 1, 1]
    assert prof.sinr_db.tolist() == [3.0, -2.0, -8.0, -4.0] and prof.power_dbm.tolist() == [-70, -75, -80, -85]
    # at 5 m/s: 1, 2, 2, 1 s in the cubes
    np.testing.assert_allclose(prof.seconds(5.0), [1.0, 2.0, 2.0, 1.0])
    figures = profile_sinr(prof, 5.0)
    # min -8; p5: sorted -8, -4, -2, 3, position 0.05 · 3 = 0.15: -8 + 0.15 · (-4 - -8) = -7.4 (linear)
    # below: (1 - 0.9)·1 + (1 - 0.8)·2 + (1 - 0.7)·2 + (1 - 0.6)·1 = 0.1 + 0.4 + 0.6 + 0.4 = 1.5 s
    assert figures is not None
    assert figures["sinr_min_db"] == -8.0 and figures["sinr_p5_db"] == -7.4
    assert figures["sinr_below_s"] == pytest.approx(1.5, rel=1e-12)
    # the profile without the ground safeness (what the flight stage computes them from) gives the same
    assert profile_sinr(cube_profile(fl, ROW, None, 10.0), 5.0) == figures
    # pairs without SINR: no figures
    assert profile_sinr(cube_profile(fl, TOWERS, SAFENESS, 10.0), 5.0) is None


def test_route_figures_of_one_cube_and_of_none() -> None:
    one = sinr_figures(np.array([-3.25]), np.array([0.75]), np.array([4.0]))
    assert one == {"sinr_min_db": -3.25, "sinr_p5_db": -3.25, "sinr_below_s": 1.0}
    assert sinr_figures(np.zeros(0), np.zeros(0), np.zeros(0)) == {
        "sinr_min_db": None, "sinr_p5_db": None, "sinr_below_s": 0.0,
    }  # fmt: skip
    with pytest.raises(ValueError, match="shapes"):
        sinr_figures(np.zeros(2), np.zeros(3), np.zeros(2))


# ---------------------------------------------------------------------------------------------------------------
# The style


def test_sinr_style_diverges_at_the_threshold() -> None:
    stops = diverging_stops(-14.2, 3.5, -6.0)  # 8.2 dB below, 9.5 above: 9.5 / 3 rounds up to steps of 5 dB
    assert stops == [-21.0, -16.0, -11.0, -6.0, -1.0, 4.0, 9.0]
    assert diverging_stops(-6.5, -5.5, -6.0) == [-9.0, -8.0, -7.0, -6.0, -5.0, -4.0, -3.0]  # at least 1 dB a step
    style = sinr_style(6, stops, -6.0)
    renderer = style.children[0].find("rasterrenderer")
    items = renderer.findall("rastershader/colorrampshader/item")
    assert [float(i.get("value")) for i in items] == stops
    assert items[3].get("label") == "-6 dB (threshold)" and items[3].get("color") == "#ffffbf"  # pale yellow at it
    assert items[0].get("color") == "#d7191c" and items[-1].get("color") == "#1a9641"  # red below, green above
    assert all(int(i.get("color")[1:3], 16) > int(i.get("color")[3:5], 16) for i in items[:3])  # reds
    assert all(int(i.get("color")[3:5], 16) > int(i.get("color")[1:3], 16) for i in items[4:])  # greens
    assert renderer.find("rasterTransparency/singleValuePixelList") is None  # 0 dB is a value, not transparent
    with pytest.raises(ValueError, match="threshold -6 dB must be one of the stops"):
        sinr_style(1, [-10.0, 0.0, 10.0], -6.0)


# ---------------------------------------------------------------------------------------------------------------
# On the small area


def sinr_stand_in(pairs: CubeTowers) -> CubeTowers:
    """The physical model's pairs with a SINR of ``power_dbm / 2 + 25`` dB and L = Φ((SINR + 6) / 3) (at least
    0.001): the 3GPP model's place."""
    from scipy.special import ndtr

    assert pairs.power_dbm is not None
    sinr = (pairs.power_dbm / 2 + 25.0).astype(np.float32)
    link = np.clip(ndtr((sinr.astype(np.float64) + 6.0) / 3.0), 1e-3, 1.0)
    return dataclasses.replace(pairs, sinr_db=sinr, link=link)


def best_by_loop(ct: CubeTowers, values: np.ndarray) -> np.ndarray:
    """Per cube the value of its best pair, cube by cube in plain Python (highest L, the first on a tie)."""
    out = np.full(ct.indptr.size - 1, np.nan)
    for c in range(out.size):
        lo, hi = int(ct.indptr[c]), int(ct.indptr[c + 1])
        if hi > lo:
            j = lo + max(range(hi - lo), key=lambda k: (ct.link[lo + k], -k))
            out[c] = values[j]
    return out.reshape(ct.shape3d)


def read_bands(path: Path) -> tuple[np.ndarray, dict]:
    with rasterio.open(path) as src:
        info = {"nodata": src.nodata, "dtype": src.dtypes[0], "tags": src.tags(), "units": src.units,
                "descriptions": src.descriptions}  # fmt: skip
        return src.read(), info


def flown_sinr_by_hand(result, ct: CubeTowers, cell: float, speed: float) -> tuple[list[float], float]:
    """The serving pairs' SINR of the cubes of positive length along the flown line, and the expected seconds below
    the threshold, from the line's score (not through bvlos.plan.legs)."""
    cost = result.flown.cost
    h, m, n = ct.shape3d
    values, below = [], 0.0
    for (x, y, z), length, tower in zip(cost.cubes, cost.lengths, cost.towers, strict=True):
        if length <= 0:
            continue
        f = (int(z) - 1) * m * n + int(y) * n + int(x)
        j = next(j for j in range(int(ct.indptr[f]), int(ct.indptr[f + 1])) if ct.tower[j] == tower)
        values.append(float(ct.sinr_db[j]))
        below += (1.0 - ct.link[j]) * length * cell / speed
    return values, below


@pytest.fixture(scope="module")
def standin(tmp_path_factory: pytest.TempPathFactory):
    """The small area under the physical model with the stand-in SINR, planned with a stage cache, written; then
    planned again from that cache with the pairs' builder made to fail (they must come back from the cache)."""
    base = tmp_path_factory.mktemp("sinr")
    area = write_small_area(base / "src", [OK_MISSION, DARK], extra=PHYSICAL)
    cache = base / "cache"
    import bvlos.workflow.stage_runner as runner

    build = runner.build_area_pairs
    with pytest.MonkeyPatch.context() as mp:
        mp.setattr(runner, "build_area_pairs", lambda *a: sinr_stand_in(build(*a)))
        plan = bvlos.plan_area(area, cache=cache)
    out = base / "out"
    bvlos.write_outputs(plan, out)

    def refuse(*a):  # noqa: ANN002, ANN202
        raise AssertionError("the pairs were built again, not read from the cache")

    with pytest.MonkeyPatch.context() as mp:
        mp.setattr(runner, "build_area_pairs", refuse)
        again = bvlos.plan_area(area, cache=cache)
    return area, plan, out, again


def test_sinr_and_rsrp_layers_are_the_best_pairs(standin) -> None:
    _, plan, out, _ = standin
    ct = plan.cube_towers
    assert ct.sinr_db is not None and ct.power_dbm is not None
    for stem, values, units in (("sinr", ct.sinr_db, "dB"), ("rsrp", ct.power_dbm, "dBm")):
        bands, info = read_bands(out / "layers" / f"{stem}.tif")
        assert info["dtype"] == "float32" and math.isnan(info["nodata"]) and info["units"] == (units,) * 4
        assert bands.shape == (4, 20, 20) and info["tags"]["levels"] == "4"
        assert info["descriptions"][0] == f"level 1: 10 m, {units}"
        np.testing.assert_array_equal(bands, best_by_loop(ct, values))  # band z-1 = level z, NaN without a tower
        empty = np.diff(ct.indptr).reshape(ct.shape3d) == 0
        assert np.isnan(bands[empty]).all() and np.isfinite(bands[~empty]).all() and empty.any() and (~empty).any()
    _, info = read_bands(out / "layers" / "sinr.tif")
    assert info["tags"]["sinr_threshold_db"] == "-6.0"  # [radio.LTE] sinr_threshold_db, the style's centre
    # the styles: the SINR centred on the threshold, the RSRP over the band's values; nothing transparent but nodata
    import xml.etree.ElementTree as ET

    sinr_qml = ET.parse(out / "layers" / "sinr.qml").getroot().find("pipe/rasterrenderer")
    labels = [i.get("label") for i in sinr_qml.findall("rastershader/colorrampshader/item")]
    assert labels[3] == "-6 dB (threshold)" and len(labels) == 7
    rsrp_qml = ET.parse(out / "layers" / "rsrp.qml").getroot().find("pipe/rasterrenderer")
    band = int(rsrp_qml.get("band"))
    rsrp = read_bands(out / "layers" / "rsrp.tif")[0][band - 1]
    lo, hi = float(rsrp_qml.get("classificationMin")), float(rsrp_qml.get("classificationMax"))
    assert lo <= np.nanmin(rsrp) and np.nanmax(rsrp) <= hi


def test_the_pairs_sinr_and_power_survive_the_stage_cache(standin) -> None:
    _, plan, _, again = standin
    assert again.cache_hits["pairs"] is True
    a, b = plan.cube_towers, again.cube_towers
    assert b.sinr_db.dtype == np.float32 and b.power_dbm.dtype == np.float32
    np.testing.assert_array_equal(a.sinr_db, b.sinr_db)
    np.testing.assert_array_equal(a.power_dbm, b.power_dbm)
    assert [r.sinr for r in again.results] == [r.sinr for r in plan.results]


def test_route_figures_in_routes_geojson_summary_and_table(standin, capsys) -> None:
    area, plan, out, _ = standin
    routes = {f["properties"]["mission"]: f["properties"] for f in json.loads((out / "routes.geojson").read_text())[
        "features"]}  # fmt: skip
    ok, dark = routes["along-row-3"], routes[DARK[0]]
    assert ok["status"] == "ok" and dark["status"] == "no_route"
    result = plan.results[0]
    values, below = flown_sinr_by_hand(result, plan.cube_towers, 10.0, plan.area.drone.cruise_speed_mps)
    assert len(values) >= 10
    assert ok["sinr_min_db"] == round(min(values), 2)
    assert ok["sinr_p5_db"] == round(float(np.percentile(values, 5)), 2)
    assert ok["sinr_below_s"] == pytest.approx(below, rel=1e-9) and below > 0
    # a mission without a route has the keys, null
    assert (dark["sinr_min_db"], dark["sinr_p5_db"], dark["sinr_below_s"]) == (None, None, None)
    with (out / "summary.csv").open(newline="", encoding="utf-8") as f:
        rows = {r["mission"]: r for r in csv.DictReader(f)}
    assert float(rows["along-row-3"]["sinr_min_db"]) == ok["sinr_min_db"]
    assert float(rows["along-row-3"]["sinr_p5_db"]) == ok["sinr_p5_db"]
    assert float(rows["along-row-3"]["sinr_below_s"]) == ok["sinr_below_s"]
    assert rows[DARK[0]]["sinr_min_db"] == "" and list(rows[DARK[0]])[-1] == "reason"
    # the table bvlos route prints
    from bvlos.export.summary import summary_rows, summary_table

    table = summary_table(summary_rows(list(plan.results), plan.grid, plan.area.drone))
    head = table.splitlines()[0]
    assert "SINR min" in head and "SINR p5" in head and "below s" in head and "expected seconds below" in table
    # bvlos verify reads the file with its new properties and finds it sound (with the stand-in's L)
    import bvlos.workflow.missions as missions

    build = missions.build_area_pairs
    capsys.readouterr()
    with pytest.MonkeyPatch.context() as mp:
        mp.setattr(missions, "build_area_pairs", lambda *a: sinr_stand_in(build(*a)))
        assert main(["-q", "verify", str(area), str(out / "routes.geojson")]) == 0, capsys.readouterr().out


def test_profile_has_a_sinr_panel(standin) -> None:
    from bvlos.export.maps import SINR_THRESHOLD_LABEL, close, profile_figure
    from bvlos.export.vectors import route_legs
    from bvlos.workflow.missions import sinr_thresholds

    _, plan, out, _ = standin
    assert (out / "profiles" / "along-row-3.png").is_file()
    rl = route_legs(list(plan.results), plan.cube_towers, 1.0 - plan.layers.risk, 10.0)[0]
    ids = plan.towers.table["tower_id"].to_numpy()
    thresholds = sinr_thresholds(plan.area, plan.towers)
    fig = profile_figure(rl, plan.grid, plan.layers.obstacles, ids, sinr_threshold_db=thresholds)
    assert len(fig.axes) == 5
    panel = fig.axes[2]
    assert panel.get_ylabel() == "SINR dB"
    legend = [t.get_text() for t in panel.get_legend().get_texts()]
    assert SINR_THRESHOLD_LABEL in legend
    ok = plan.results[0].sinr
    assert any(
        t.startswith(f"lowest {ok['sinr_min_db']:.1f} dB, 5th percentile {ok['sinr_p5_db']:.1f} dB") for t in legend
    )
    close(fig)


def test_pyqgis_opens_the_sinr_and_rsrp_layers(standin, tmp_path) -> None:
    """Rendered alone, neither layer is black, both draw (skipped where the system python has no PyQGIS)."""
    from test_qgis import run_checker

    _, _, out, _ = standin
    report = run_checker(out, "--crs", "EPSG:32635", "--render", str(tmp_path / "png"))
    for stem in ("sinr", "rsrp"):
        entry = report["layers"][f"layers/{stem}.tif"]
        assert entry["valid"] and entry["style"]["renderer"] == "QgsSingleBandPseudoColorRenderer"
        # the towers reach 60 m: a third of the box has one, the rest is nodata (transparent)
        assert report["renders"][stem]["black"] == 0.0 and report["renders"][stem]["drawn"] > 0.25
    assert "(threshold)" in " ".join(report["layers"]["layers/sinr.tif"]["style"]["labels"])


# ---------------------------------------------------------------------------------------------------------------
# Models without SINR


def test_physical_model_writes_rsrp_and_no_sinr(tmp_path) -> None:
    area = write_small_area(tmp_path / "src", [OK_MISSION], extra=PHYSICAL)
    plan = bvlos.plan_area(area)
    out = tmp_path / "out"
    bvlos.write_outputs(plan, out)
    ct = plan.cube_towers
    assert ct.sinr_db is None and ct.power_dbm is not None
    assert (out / "layers" / "rsrp.tif").is_file() and not (out / "layers" / "sinr.tif").exists()
    bands, info = read_bands(out / "layers" / "rsrp.tif")
    np.testing.assert_array_equal(bands, best_by_loop(ct, ct.power_dbm))
    assert math.isnan(info["nodata"])
    # the RSRP of a cube is its best pair's received power: the strongest power is at the towers' own cubes
    assert -70 < np.nanmax(bands) < 0
    # no SINR figure anywhere (absent, not null)
    props = json.loads((out / "routes.geojson").read_text())["features"][0]["properties"]
    assert not any(k.startswith("sinr") for k in props)
    header = (out / "summary.csv").read_text(encoding="utf-8").splitlines()[0]
    assert "sinr" not in header
    assert plan.results[0].sinr is None


def test_paper_preset_writes_neither(tmp_path) -> None:
    area = write_small_area(tmp_path / "src", [OK_MISSION])
    out = tmp_path / "out"
    assert main(["-q", "layers", str(area), "--out", str(out)]) == 0
    assert not (out / "layers" / "rsrp.tif").exists() and not (out / "layers" / "sinr.tif").exists()
    assert not (out / "layers" / "rsrp.qml").exists()


def test_styles_of_bands_without_a_value_and_of_a_file_without_its_tag(tmp_path) -> None:
    """A level no tower reaches (every cube nodata) still gets a valid ramp; a sinr.tif without its threshold tag is
    centred on -6 dB (LTE / NR), one with a tag on it."""
    from pyproj import CRS

    from bvlos.export.colour_ranges import layer_style
    from bvlos.export.geotiff import write_layer
    from bvlos.export.styles import LAYER_BY_KEY
    from bvlos.grid import Grid

    grid = Grid(CRS.from_epsg(3067), (0.0, 0.0, 30.0, 20.0), 10.0, 2)
    values = np.full((2, 2, 3), np.nan, dtype=np.float32)
    values[1] = [[-9.5, 0.0, 2.0], [np.nan, -3.0, 7.25]]  # level 2 only
    (tmp_path / "layers").mkdir()
    for stem, tags in (("sinr", {"sinr_threshold_db": "-8.0"}), ("rsrp", {})):
        write_layer(tmp_path / "layers" / f"{stem}.tif", values, grid, nodata=float("nan"), tags=tags)

    def items(stem: str, level: int) -> list[tuple[float, str]]:
        style = layer_style(tmp_path, LAYER_BY_KEY[stem], level=level, cell_size=10.0)
        shader = style.children[0].find("rasterrenderer/rastershader/colorrampshader")
        return [(float(i.get("value")), i.get("label")) for i in shader.findall("item")]

    # level 1: no value; centred on the file's -8 dB, 1 dB steps
    assert [v for v, _ in items("sinr", 1)] == [-11.0, -10.0, -9.0, -8.0, -7.0, -6.0, -5.0]
    # level 2: -9.5 .. 7.25 around -8: 15.25 dB above, / 3 = 5.08 -> steps of 10 dB
    assert items("sinr", 2)[3] == (-8.0, "-8 dB (threshold)")
    assert [v for v, _ in items("sinr", 2)] == [-38.0, -28.0, -18.0, -8.0, 2.0, 12.0, 22.0]
    assert [v for v, _ in items("rsrp", 1)] == [-120.0, -100.0, -80.0, -60.0]  # nominal, no value
    assert items("rsrp", 2)[0] == (-10.0, "-10 dBm") and items("rsrp", 2)[-1][0] >= 7.25
    with rasterio.open(tmp_path / "layers" / "sinr.tif", "r+") as src:
        src.update_tags(sinr_threshold_db="not a number")
    assert items("sinr", 2)[3] == (-6.0, "-6 dB (threshold)")


def test_a_non_finite_sinr_makes_the_figures_null_not_nan() -> None:
    # a NaN SINR (no value from the model) makes the lowest and the percentile unknown: null in the files, never NaN
    figures = sinr_figures(np.array([1.0, np.nan]), np.array([0.5, 0.5]), np.array([2.0, 2.0]))
    assert figures == {"sinr_min_db": None, "sinr_p5_db": None, "sinr_below_s": 2.0}
    json.dumps(figures, allow_nan=False)
