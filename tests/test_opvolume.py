"""SORA 2.5 operational volumes (bvlos.plan.opvolume), ``[utm]``, the iGRC over the footprint and volumes.geojson.

The hand case: a 400 m × 400 m box of 10 m cells, 4 levels (40 m), the paper drone (FTE 5 m, GNSS 5 m, cruise
12 m/s, reaction 1 s, braking 4 m/s²: contingency distance 12 + 18 + 5 + 5 = 40 m, climb 3 m/s, 1.1 m, 23 m/s: the
3 m / 35 m/s column of Table 2). A route along row 20 (y = 195 m) from column 5 to 34 at level 3 (30 m):

- FG: e = 5 + 5 = 10 m around the line; altitudes 30 ± 10 (vertical margin m = e): [20, 40];
- CV: + 40 m (50 m from the line); vertical contingency v = 3·1 + 10 = 13 m: [7, 53];
- GRB (1:1): + 53 m (the CV top): 103 m from the line, its edge at y = 298 m.

A dense block fills rows 0..10 (y ≥ 290 m), 0.6 residents per cell (6,000 people/km²: iGRC 7); the rest holds
0.004 per cell (40 people/km²: iGRC 4). The line flies over iGRC 4; its footprint reaches 8 m into the block: 7.
"""

from __future__ import annotations

import json
import math
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest
import shapely
from pyproj import CRS
from shapely.geometry import shape

import bvlos
from bvlos.cli import main
from bvlos.config.area import Area, Mission, Sources
from bvlos.config.drones import DRONE_PRESETS
from bvlos.config.risk import RiskSettings
from bvlos.config.utm import UtmSettings
from bvlos.errors import InputError
from bvlos.grid import Grid
from bvlos.ingest.layers import Layers
from bvlos.model.descent import descent_of
from bvlos.plan.opvolume import VOLUME_KINDS, footprint_cells, lateral_reach_m, volumes_of_points
from bvlos.plan.results import MissionResult
from bvlos.plan.route import Route
from bvlos.workflow import cache
from bvlos.workflow.risk import assess_results, footprint_blocked, reach_kernel, route_risk
from conftest import OK_MISSION, write_small_area

PAPER = DRONE_PRESETS["paper"]
GRID = Grid.from_bounds((0.0, 0.0, 400.0, 400.0), CRS("EPSG:32635"), 10.0, 40.0)
ROW, COLS, LEVEL = 20, (5, 34), 3


def line_points(z: float = 30.0) -> np.ndarray:
    x = np.arange(COLS[0], COLS[1] + 1) * 10.0 + 5.0
    return np.column_stack([x, np.full(x.size, 195.0), np.full(x.size, z)])


def hand_area(max_igrc: int | None = None, utm: UtmSettings | None = None) -> Area:
    utm = UtmSettings() if utm is None else utm
    risk = RiskSettings(max_fatality_rate_per_hour=None, max_igrc=max_igrc)
    sources = Sources(towers=(Path("/nonexistent/towers.csv"),))
    return Area(name="hand", path=Path("/nonexistent/hand.toml"), grid=GRID, sources=sources, risk=risk, utm=utm)


def hand_layers(dense_rows: int = 11) -> Layers:
    population = np.full(GRID.shape, 0.004, np.float32)
    population[:dense_rows] = 0.6
    shape3d = GRID.shape3d
    zeros = np.zeros(shape3d)
    return Layers(grid=GRID, obstacles=np.zeros(GRID.shape), nofly=np.zeros(shape3d, bool), population=population,
                  risk=zeros, free=np.ones(shape3d, bool), risk_rate=zeros)  # fmt: skip


def hand_route() -> Route:
    cols = np.arange(COLS[0], COLS[1] + 1)
    cells = np.column_stack([cols, np.full(cols.size, ROW), np.full(cols.size, LEVEL)]).astype(np.int64)
    return Route(cells=cells, towers=np.zeros(cols.size, np.int64), dependability=1.0, cost=0.0, weighted_cost=0.0,
                 ground_safeness=1.0, link_reliability=1.0, handover_success=1.0, handovers=0,
                 vertices=np.zeros(cols.size, np.int64))  # fmt: skip


# ------------------------------------------------------------------------------ the volumes
def test_widths_and_heights_of_a_straight_line_by_hand() -> None:
    v = volumes_of_points(line_points(), PAPER, UtmSettings())
    assert (v.fg_buffer_m, v.contingency_m, v.grb_m) == (10.0, 40.0, 53.0)
    assert (v.fg_lower_m, v.fg_upper_m, v.cv_lower_m, v.cv_upper_m) == (20.0, 40.0, 7.0, 53.0)
    assert (v.vertical_margin_m, v.vertical_contingency_m, v.lateral_reach_m) == (10.0, 13.0, 103.0)
    # the buffers of a segment from x = 55 to 345 (290 m) at y = 195: a stadium each
    assert v.flight_geography.bounds == pytest.approx((45.0, 185.0, 355.0, 205.0))
    assert v.contingency_volume.bounds == pytest.approx((5.0, 145.0, 395.0, 245.0))
    assert v.ground_risk_buffer.bounds == pytest.approx((-48.0, 92.0, 448.0, 298.0))
    for poly, r in ((v.flight_geography, 10.0), (v.contingency_volume, 50.0), (v.ground_risk_buffer, 103.0)):
        # the two round caps make a 32-gon (shapely's 8 segments per quarter circle) of area 16·r²·sin(π/16)
        assert poly.area == pytest.approx(2 * r * 290.0 + 16 * r * r * math.sin(math.pi / 16), rel=1e-9)
    assert v.flight_geography.within(v.contingency_volume) and v.contingency_volume.within(v.ground_risk_buffer)
    assert [v.limits(k) for k in VOLUME_KINDS] == [(20.0, 40.0, 10.0), (7.0, 53.0, 40.0), (0.0, 53.0, 53.0)]


def test_utm_overrides_and_the_ballistic_buffer() -> None:
    utm = UtmSettings(fte_m=2.0, nse_m=1.0, vertical_margin_m=5.0, ground_risk_buffer="ballistic")
    v = volumes_of_points(line_points(), PAPER, utm)
    g = float(descent_of(PAPER, 30.0 + 5.0 + 8.0, mode="ballistic").distance_m)  # v = 3·1 + 5 = 8: CV top 43 m
    assert 20.0 < g < 30.0  # the ballistic fall from 43 m at 12 m/s, shorter than the 1:1 rule's 43 m
    assert (v.fg_buffer_m, v.contingency_m, v.grb_m) == (3.0, 40.0, pytest.approx(g))
    assert (v.fg_lower_m, v.fg_upper_m, v.cv_upper_m) == (25.0, 35.0, 43.0)
    assert v.ground_risk_buffer.bounds[3] == pytest.approx(195.0 + 43.0 + g)
    assert lateral_reach_m(PAPER, utm, 30.0) == pytest.approx(43.0 + g)
    # the vertical model drops where it fails: no buffer
    assert volumes_of_points(line_points(), PAPER, utm, descent="vertical").grb_m == 0.0
    # a take-off column from the ground: FG down to 0, a point in plan view is a disk
    column = np.array([[100.0, 100.0, 0.0], [100.0, 100.0, 30.0]])
    v = volumes_of_points(column, PAPER, UtmSettings())
    assert (v.fg_lower_m, v.fg_upper_m, v.cv_lower_m) == (0.0, 40.0, 0.0)
    assert v.flight_geography.bounds == pytest.approx((90.0, 90.0, 110.0, 110.0))


def test_footprint_cells_touch_the_polygon() -> None:
    rows, cols = footprint_cells(shapely.box(12.0, 381.0, 25.0, 395.0), GRID)  # x 12..25, y 381..395
    assert sorted(zip(rows.tolist(), cols.tolist(), strict=True)) == [(0, 1), (0, 2), (1, 1), (1, 2)]
    rows, _ = footprint_cells(volumes_of_points(line_points(), PAPER, UtmSettings()).footprint, GRID)
    assert rows.min() == 10 and rows.max() == 30  # y 92..298: rows 10 (290..300) to 30 (90..100)


# ------------------------------------------------------------------------------ the iGRC over the footprint
def test_the_footprint_igrc_above_the_line_igrc_by_hand() -> None:
    risk = route_risk(hand_route(), hand_layers(), hand_area())
    assert risk["max_population_density_per_km2"] == pytest.approx(40.0) and risk["igrc"] == 4
    assert risk["footprint_max_population_density_per_km2"] == pytest.approx(6000.0, rel=1e-6)
    assert risk["footprint_igrc"] == 7 and risk["footprint_reach_m"] == 103.0
    # one row fewer (the block ends at y = 300 m): the footprint's edge at 298 m misses it
    risk = route_risk(hand_route(), hand_layers(dense_rows=10), hand_area())
    assert risk["footprint_igrc"] == risk["igrc"] == 4


def test_max_igrc_rejects_by_the_footprint() -> None:
    area = hand_area(max_igrc=6)
    result = MissionResult(mission=Mission("edge", (0, 0, 30), (0, 0, 30)), start=(5, ROW, 3), goal=(34, ROW, 3),
                           route=hand_route())  # fmt: skip
    (out,) = assess_results(area, hand_layers(), [result])
    assert out.status == "rejected" and out.route is not None
    assert out.rejection == (
        "rejected by [risk] max_igrc = 6: the footprint's iGRC 7 at 6,000 people/km² within 103 m of the line "
        "(operational volume and ground-risk buffer; the line's own iGRC 4 at 40 people/km²) (drone 1.1 m, 23 m/s)"
    )
    (kept,) = assess_results(area, hand_layers(dense_rows=10), [result])
    assert kept.status == "ok" and kept.risk["footprint_igrc"] == 4


def test_the_budget_keeps_the_footprint_off_the_block() -> None:
    """At the top level (40 m) the CV top is 63 m: reach 10 + 40 + 63 = 113 m. A cube is blocked when its cell's
    square comes within 113 m of the block's (rows 0..10, bottom edge y = 290 m): row 22 (gap 110 m) is, row 23
    (gap 120 m) is not."""
    assert reach_kernel(113.0, 10.0)[:, 13].tolist() == [False] + [True] * 25 + [False]  # |di| ≤ 12 of R = 13
    blocked = footprint_blocked(hand_area(max_igrc=6), hand_layers().population, np.ones(GRID.shape3d, bool))
    rows = np.flatnonzero(blocked[0].all(axis=1))
    assert rows.tolist() == list(range(23)) and not blocked[:, 23:].any()
    assert (blocked == blocked[:1]).all()  # the same at every level
    assert not footprint_blocked(hand_area(max_igrc=7), hand_layers().population, np.ones(GRID.shape3d, bool)).any()


# ------------------------------------------------------------------------------ [utm] in the area file
@pytest.mark.parametrize(
    ("table", "message"),
    [
        ("fte_m = -1", "key 'utm.fte_m': -1 must be >= 0 (metres)"),
        ('nse_m = "5"', "key 'utm.nse_m': '5' is not a number (metres)"),
        ('ground_risk_buffer = "2:1"', "key 'utm.ground_risk_buffer': '2:1' is not one of '1:1', 'ballistic'"),
        ("max_vertices = 2.5", "key 'utm.max_vertices': 2.5 must be a whole number >= 4"),
        ("time_buffer_s = -3", "key 'utm.time_buffer_s': -3 must be >= 0 (seconds)"),
        ("fte = 3", "key 'utm.fte': unknown key (expected one of fte_m, ground_risk_buffer, max_vertices"),
    ],
)
def test_bad_utm_is_exit_2_and_one_line(tmp_path: Path, capsys, table: str, message: str) -> None:
    area = write_small_area(tmp_path / "src", [OK_MISSION], extra=f"[utm]\n{table}\n")
    assert main(["route", str(area), "--out", str(tmp_path / "out")]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and err.startswith("bvlos: error: ") and message in err, err
    assert not (tmp_path / "out").exists()


def test_utm_is_read_and_defaults_without_it(tmp_path: Path) -> None:
    plain = bvlos.read_area(write_small_area(tmp_path / "a", [OK_MISSION]))
    assert plain.utm == UtmSettings() and plain.utm.time_buffer_s == 30.0 and plain.utm.max_vertices == 10_000
    extra = '[utm]\nfte_m = 2\nnse_m = 1.5\nground_risk_buffer = "ballistic"\ntime_buffer_s = 10\nmax_vertices = 500\n'
    area = bvlos.read_area(write_small_area(tmp_path / "b", [OK_MISSION], extra=extra))
    assert area.utm == UtmSettings(fte_m=2.0, nse_m=1.5, ground_risk_buffer="ballistic", time_buffer_s=10.0,
                                   max_vertices=500)  # fmt: skip
    with pytest.raises(InputError, match=r"\[utm\] vertical_margin_m: nan is not a number"):
        UtmSettings(vertical_margin_m=float("nan"))


# ------------------------------------------------------------------------------ volumes.geojson
def test_volumes_geojson_per_route_and_kind(tmp_path: Path) -> None:
    plan = bvlos.plan_area(write_small_area(tmp_path / "src", [OK_MISSION]))
    out = tmp_path / "out"
    bvlos.write_outputs(plan, out)
    features = json.loads((out / "volumes.geojson").read_text())["features"]
    assert [f["properties"]["kind"] for f in features] == ["ground_risk_buffer", "contingency_volume",
                                                            "flight_geography"]  # fmt: skip
    z = plan.results[0].flown.points[:, 2]
    lo, hi = z.min(), z.max()
    by_kind = {f["properties"]["kind"]: f for f in features}
    fg, cv, grb = (by_kind[k]["properties"] for k in VOLUME_KINDS)
    assert (fg["lower_m"], fg["upper_m"], fg["buffer_m"], fg["reach_m"]) == (max(0, lo - 10), hi + 10, 10.0, 10.0)
    assert (cv["lower_m"], cv["upper_m"], cv["buffer_m"], cv["reach_m"]) == (max(0, lo - 23), hi + 23, 40.0, 50.0)
    assert (grb["lower_m"], grb["upper_m"], grb["buffer_m"], grb["rule"]) == (0.0, hi + 23, hi + 23, "1:1")
    assert all(f["properties"]["mission"] == "along-row-3" and f["properties"]["status"] == "ok" for f in features)
    polygons = {k: shape(by_kind[k]["geometry"]) for k in VOLUME_KINDS}
    assert all(p.is_valid and p.geom_type == "Polygon" for p in polygons.values())
    assert polygons["flight_geography"].within(polygons["contingency_volume"])
    assert polygons["contingency_volume"].within(polygons["ground_risk_buffer"])
    lon, lat = plan.grid.to_lonlat(*plan.results[0].flown.points[:, :2].T)
    assert shapely.points(lon, lat).tolist() and all(polygons["flight_geography"].contains(shapely.points(lon, lat)))
    manifest = json.loads((out / "manifest.json").read_text())
    assert "volumes.geojson" in json.dumps(manifest["outputs"])
    assert "./volumes.geojson" in (out / "project.qgs").read_text() and (out / "volumes.qml").is_file()


def test_utm_keys_the_stage_cache_only_under_max_igrc() -> None:
    def keys(area: Area) -> dict[str, object]:
        return {stage: cache.area_settings(area, (*cache.IGNORED[stage], "grid"), {}) for stage in cache.IGNORED}

    plain, budget = hand_area(), hand_area(max_igrc=6)
    other = UtmSettings(fte_m=1.0, ground_risk_buffer="ballistic")
    assert keys(replace(plain, utm=other)) == keys(plain)  # the volumes are drawn after the stages
    before, after = keys(budget), keys(replace(budget, utm=other))
    assert {stage for stage in cache.IGNORED if before[stage] != after[stage]} == {"layers.base", "pairs"}
