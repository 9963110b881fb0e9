"""Planning over terrain (docs/terrain.md): synthetic ground of known geometry, checked by hand.

Oracles, independent of the code under test: the ground is a formula (a plane tilted 20 %, a cone hill, a ridge),
evaluated here at points sampled every metre along every flown leg, in AMSL as the drone flies it; the cubes a
ceiling leaves are worked out from the cells' relief by hand; the verifier is given a ridge it must find.
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest
import rasterio
from pyproj import Transformer
from rasterio.transform import from_origin

import bvlos
from bvlos.plan.flight import CRUISE
from bvlos.plan.verify import terrain_violations

CRS = "EPSG:32635"
X0, Y0, WIDTH, HEIGHT, CELL = 385000.0, 6672000.0, 400.0, 200.0, 10.0
TO_LONLAT = Transformer.from_crs(CRS, "EPSG:4326", always_xy=True)
MIN_ALTITUDE = 30.0  # the operational preset's [flight] min_altitude_m


def lonlat(x: float, y: float) -> tuple[float, float]:
    lon, lat = TO_LONLAT.transform(X0 + x, Y0 + y)
    return float(lon), float(lat)


def plane(x, y):
    """20 % up to the east: 0 m at the west edge, 80 m at the east edge (x, y metres from the box's SW corner)."""
    return 0.2 * np.asarray(x, dtype=float) + 0.0 * np.asarray(y, dtype=float)


def cone(x, y):
    """A cone 70 m high, 90 m in radius, centred in the box, on flat ground at 5 m."""
    r = np.hypot(np.asarray(x, dtype=float) - WIDTH / 2, np.asarray(y, dtype=float) - HEIGHT / 2)
    return 5.0 + np.maximum(0.0, 70.0 * (1.0 - r / 90.0))


def write_area(folder: Path, ground, missions: list[tuple[str, tuple[float, float], tuple[float, float]]],
               objective: str = "") -> Path:  # fmt: skip
    """An area over ``ground`` (a 2.5 m GeoTIFF DEM, EGM96, 50 m beyond the box) with towers on a 50 m lattice."""
    folder.mkdir(parents=True, exist_ok=True)
    res, margin = 2.5, 50.0
    cols, rows = int((WIDTH + 2 * margin) / res), int((HEIGHT + 2 * margin) / res)
    cx = -margin + (np.arange(cols) + 0.5) * res
    cy = HEIGHT + margin - (np.arange(rows) + 0.5) * res
    heights = ground(cx[None, :], cy[:, None]).astype(np.float32)
    with rasterio.open(
        folder / "dem.tif", "w", driver="GTiff", width=cols, height=rows, count=1, dtype="float32", crs=CRS,
        transform=from_origin(X0 - margin, Y0 + HEIGHT + margin, res, res),
    ) as dst:  # fmt: skip
        dst.write(heights[None])
    rows_csv = ["radio,mcc,net,area,cell,unit,lon,lat,range,samples,changeable,created,updated,averageSignal"]
    for i, (x, y) in enumerate((x, y) for x in range(25, 400, 50) for y in range(25, 200, 50)):
        lon, lat = lonlat(x, y)
        rows_csv.append(f"LTE,244,91,1,{100 + i},0,{lon:.8f},{lat:.8f},1000,5,1,1600000000,1600000000,0")
    (folder / "towers.csv").write_text("\n".join(rows_csv) + "\n")
    lines = [
        'name = "synthetic"', f'crs = "{CRS}"', f"bounds = [{X0}, {Y0}, {X0 + WIDTH}, {Y0 + HEIGHT}]",
        f"cell_size_m = {CELL}", "ceiling_m = 120", "[flight]", 'preset = "operational"', objective,
        "[sources]", 'towers = ["towers.csv"]', "[terrain]", "[[terrain.dem]]", 'path = "dem.tif"', 'datum = "egm96"',
    ]  # fmt: skip
    for name, (sx, sy), (gx, gy) in missions:
        (slon, slat), (glon, glat) = lonlat(sx, sy), lonlat(gx, gy)
        lines += ["[[missions]]", f'name = "{name}"', f"start = [{slon}, {slat}, 40]", f"goal = [{glon}, {glat}, 40]"]
    path = folder / "area.toml"
    path.write_text("\n".join(lines) + "\n")
    return path


def cruise_samples(line: bvlos.FlownLine):
    """(x, y metres from the SW corner, AMSL) every metre of ground track along every cruise leg, in AMSL as flown."""
    assert line.amsl is not None
    out = []
    for i in np.flatnonzero(line.leg_kind == CRUISE):
        a, b = line.points[i], line.points[i + 1]
        k = max(2, math.ceil(math.hypot(*(b[:2] - a[:2]))) + 1)
        t = np.linspace(0.0, 1.0, k)
        out.append(np.column_stack([
            a[0] - X0 + t * (b[0] - a[0]), a[1] - Y0 + t * (b[1] - a[1]),
            line.amsl[i] + t * (line.amsl[i + 1] - line.amsl[i]),
        ]))  # fmt: skip
    return np.vstack(out)


def assert_clears(line: bvlos.FlownLine, ground) -> float:
    """Every cruise sample at least MIN_ALTITUDE above the ground formula; returns the lowest clearance."""
    s = cruise_samples(line)
    clearance = s[:, 2] - ground(s[:, 0], s[:, 1])
    assert clearance.min() >= MIN_ALTITUDE - 1e-6
    return float(clearance.min())


def test_a_route_up_a_plane_tilted_20_percent_follows_it(tmp_path: Path) -> None:
    area = write_area(tmp_path, plane, [("up", (25, 100), (375, 100)), ("down", (375, 60), (25, 140))])
    plan = bvlos.plan_area(area)
    assert plan.layers.terrain is not None
    for result in plan.results:
        assert result.status == "ok", result.reason
        line = result.flown
        lowest = assert_clears(line, plane)
        assert lowest < MIN_ALTITUDE + 2 * CELL  # it follows the ground, not the ceiling
        s = cruise_samples(line)
        # the altitude AMSL rises (falls) with the ground: 0.2 m per metre east, within two levels
        rise = s[-1, 2] - s[0, 2]
        assert rise == pytest.approx(0.2 * (s[-1, 0] - s[0, 0]), abs=2 * CELL)
        # the take-off and landing stand on the ground under the mission's points
        assert line.amsl[0] == pytest.approx(float(plane(line.points[0, 0] - X0, 0)), abs=0.05)
        assert line.amsl[-1] == pytest.approx(float(plane(line.points[-1, 0] - X0, 0)), abs=0.05)
    up = plan.results[0].flown
    climb, _ = up.cruise_climb_descent_m()
    assert climb >= 0.2 * 350 - 2 * CELL  # the climb is the physical one (AMSL), not the levels'


def test_over_or_around_a_cone_hill_as_the_costs_say(tmp_path: Path) -> None:
    missions = [("across", (20, 100), (380, 100))]
    over = bvlos.plan_area(write_area(tmp_path / "over", cone, missions, "[objective]\ndistance_per_km = 50\n"))
    around = bvlos.plan_area(
        write_area(tmp_path / "around", cone, missions, "[objective]\ndistance_per_km = 0.1\nclimb_per_100m = 20\n")
    )
    (a,), (b,) = over.results, around.results
    assert a.status == b.status == "ok", (a.reason, b.reason)
    assert_clears(a.flown, cone)
    assert_clears(b.flown, cone)
    top_a = cone(*cruise_samples(a.flown)[:, :2].T).max()
    top_b = cone(*cruise_samples(b.flown)[:, :2].T).max()
    assert top_a > 45.0  # over the upper part of the hill (its top: 75 m)
    assert top_b < 30.0  # round its foot
    assert b.flown.length_m > a.flown.length_m
    assert b.flown.cruise_climb_descent_m()[0] < a.flown.cruise_climb_descent_m()[0]


def test_the_ceiling_holds_above_the_lowest_ground_of_each_cell(tmp_path: Path) -> None:
    layers = bvlos.build_area_layers(write_area(tmp_path, cone, [("a", (20, 100), (380, 100))])).layers
    terrain = layers.terrain
    assert terrain is not None
    relief = terrain.high - terrain.low
    assert relief.max() > 5.0  # the cone's cells slope
    ceiling = 120.0 - 5.0  # ceiling_m less the operational ceiling_margin_m
    z = np.arange(1, 13)[:, None, None] * CELL
    assert not (layers.free & (z + relief[None] > ceiling + 1e-9)).any()
    # by hand: level 11 (110 m) stays where the relief is at most 5 m (110 + relief <= 115), not where it is more;
    # level 12 (120 m) nowhere
    y, x = np.unravel_index(np.argmax(relief * (relief < 10)), relief.shape)
    assert 5 < relief[y, x] < 10 and not layers.free[10, y, x]
    assert relief[0, 0] == 0 and layers.free[10, 0, 0] and not layers.free[11].any()


def test_verify_finds_a_ridge_between_two_safe_waypoints() -> None:
    """Two waypoints 35 m above the ground on either side of a 20 m wide ridge 60 m high: the leg between them
    passes 25 m below its crest."""

    def ground(x, y):
        return np.where(np.abs(np.asarray(x) - 100.0) < 10.0, 60.0, 0.0)

    line = np.array([[0.0, 0.0, 35.0], [200.0, 0.0, 35.0]])
    (v,) = terrain_violations("m", line, ground, [0], clearance_m=30.0, sample_m=1.0)
    assert (v.what, v.leg, v.how) == ("terrain", 0, "too low")
    assert v.by_how_much == pytest.approx(55.0)  # 30 m above a 60 m crest, flown at 35 m
    assert 90.0 <= v.x <= 110.0 and v.altitude_m == 35.0
    assert terrain_violations("m", line + [0, 0, 60], ground, [0], clearance_m=30.0) == []


def test_plans_over_terrain_verify_and_a_relative_plan_of_flat_ground_does_not(tmp_path: Path, real_data: Path) -> None:
    """The absolute (AMSL) plan bvlos writes over the tilted plane holds under ``bvlos verify``; the plan of the
    same missions made over flat ground, flown relative to home over the plane, goes into the hillside."""
    missions = [("up", (25, 100), (375, 100))]
    area = write_area(tmp_path / "terrain", plane, missions)
    text = area.read_text().replace("[terrain]\n", f'[terrain]\ngeoid_grids = "{real_data / "geoid"}"\n')
    area.write_text(text)
    flat = tmp_path / "terrain" / "flat.toml"
    flat.write_text(text.split("[terrain]")[0] + text.split('datum = "egm96"\n')[1])
    bvlos.write_outputs(bvlos.plan_area(area), tmp_path / "out-terrain")
    bvlos.write_outputs(bvlos.plan_area(flat), tmp_path / "out-flat")
    for name in ("up.plan", "up.waypoints"):
        assert bvlos.verify_file(area, tmp_path / "out-terrain" / "plans" / name) == []
    assert bvlos.verify_file(area, tmp_path / "out-terrain" / "routes.geojson") == []
    found = bvlos.verify_file(area, tmp_path / "out-flat" / "plans" / "up.plan")
    terrain = [v for v in found if v.what == "terrain"]
    assert terrain and max(v.by_how_much for v in terrain) > 30.0  # the plane rises 70 m under a 40 m cruise
    # and an absolute plan cannot be checked over flat ground
    with pytest.raises(bvlos.InputError, match="above mean sea level; the area .* has no \\[terrain\\]"):
        bvlos.verify_file(flat, tmp_path / "out-terrain" / "plans" / "up.plan")


def test_a_second_route_from_the_stage_cache_finds_the_geoid_grids(tmp_path: Path, real_data: Path) -> None:
    """Each ``bvlos route`` is a new process: when the sources come from the stage cache, the area's geoid grids must
    still be on PROJ's data path for the outputs' ellipsoidal heights."""
    import subprocess
    import sys

    area = write_area(tmp_path, plane, [("up", (25, 100), (375, 100))])
    text = area.read_text().replace("[terrain]\n", f'[terrain]\ngeoid_grids = "{real_data / "geoid"}"\n')
    area.write_text(text)
    for run in ("cold", "warm"):
        done = subprocess.run(
            [sys.executable, "-m", "bvlos.cli", "-q", "route", str(area), "--out", str(tmp_path / run)],
            capture_output=True, text=True, check=False,
        )  # fmt: skip
        assert done.returncode == 0, done.stderr
        assert (tmp_path / run / "plans" / "up.plan").is_file()
