"""The pictures and rasters of a run over terrain (bvlos.export.maps, .attribution, the terrain raster of
bvlos.export.outputs): the hillshade and the profile's ground against hand values on planes, the credit lines, and a
whole output folder over a synthetic cone hill (the planner's terrain is put in with ``dataclasses.replace``)."""

from __future__ import annotations

import dataclasses
import json
import math
from pathlib import Path

import numpy as np
import pytest
import rasterio
from affine import Affine
from matplotlib.image import imread
from pyproj import CRS

import bvlos
import bvlos.export.maps as maps_module
from bvlos.export.attribution import dem_credit, terrain_attribution
from bvlos.export.maps import (
    GROUND_LABEL,
    NOBODY_NOTE,
    RISK_LABEL,
    SURFACE_LABEL,
    X_LABEL,
    close,
    hillshade,
    overview_figure,
    plan_distance,
    profile_figure,
    profile_ground,
    terrain_surface,
)
from bvlos.export.vectors import route_legs
from bvlos.grid import Grid
from bvlos.ingest.terrain import DemSurface, Terrain
from bvlos.plan.flight import CRUISE, LANDING, TAKEOFF, FlownLine
from conftest import (
    OK_MISSION,
    SMALL_CELL,
    SMALL_CRS,
    SMALL_SIDE,
    SMALL_X0,
    SMALL_Y0,
    SMALL_Y1,
    with_ground,
    write_small_area,
)

GRID = Grid(CRS.from_user_input(SMALL_CRS), (SMALL_X0, SMALL_Y0, SMALL_X0 + SMALL_SIDE, SMALL_Y1), SMALL_CELL, 4)
NODE = 5.0  # DEM node spacing, metres


def dem_nodes(height_of) -> DemSurface:
    """A DEM in the grid's CRS with nodes every 5 m, two nodes beyond the box on every side; heights
    ``height_of(x, y)`` at the nodes."""
    side = int(SMALL_SIDE / NODE) + 4
    transform = Affine(NODE, 0.0, SMALL_X0 - 2 * NODE, 0.0, -NODE, SMALL_Y1 + 2 * NODE)
    c, r = np.meshgrid(np.arange(side) + 0.5, np.arange(side) + 0.5)
    x, y = transform * (c, r)
    return DemSurface(np.asarray(height_of(x, y), dtype=float), transform, GRID.crs.to_wkt(), NODE)


def plane_terrain() -> Terrain:
    """Ground rising 0.2 m per metre to the east: 100 m AMSL at the box's west edge. A cell of column c spans
    100 + 2c (west edge) to 102 + 2c m (east edge)."""
    surface = dem_nodes(lambda x, y: 100.0 + 0.2 * (x - SMALL_X0) + 0.0 * y)
    cols = np.tile(np.arange(GRID.width, dtype=float), (GRID.height, 1))
    return Terrain(102.0 + 2 * cols, 100.0 + 2 * cols, ("dem/N43E007.hgt",), ("egm96",), (surface,))


def cone_terrain() -> Terrain:
    """A cone hill on a 40 m plain: top 160 m AMSL over the centre of cell (8, 4), flanks falling 0.8 m per metre;
    heights rounded to 1/8 m (exact in float32). High and low of each cell from 5 × 5 samples of it."""
    cx, cy = GRID.centre_of(8, 4)

    def cone(x, y):
        return np.round((40.0 + np.maximum(0.0, 120.0 - 0.8 * np.hypot(x - cx, y - cy))) * 8) / 8

    surface = dem_nodes(cone)
    cols, rows = np.meshgrid(np.arange(GRID.width), np.arange(GRID.height))
    offsets = np.linspace(0.0, SMALL_CELL, 5)
    x = SMALL_X0 + cols[..., None, None] * SMALL_CELL + offsets[None, None, :, None]
    y = SMALL_Y1 - (rows[..., None, None] + 1) * SMALL_CELL + offsets[None, None, None, :]
    heights = surface.sample(*np.broadcast_arrays(x, y), GRID.crs)
    high, low = heights.max(axis=(2, 3)), heights.min(axis=(2, 3))
    return Terrain(high, low, ("srtm3_N43E007.hgt.zip",), ("egm96",), (surface,))


# ---------------------------------------------------------------------------------------------------------------
# hillshade


def test_hillshade_of_a_tilted_plane_is_the_hand_value() -> None:
    # z = 0.5 m/m towards the east + 0.25 m/m towards the north (row 0 is the north row: north = -row·ℓ).
    # Light from azimuth 315°, 45° high: (sin 45° - p·sin 315°·cos 45° - q·cos 315°·cos 45°) / sqrt(1 + p² + q²)
    # = (0.707107 + 0.5·0.5 - 0.25·0.5) / sqrt(1.3125) = 0.832107 / 1.145644 = 0.726322.
    rows, cols = np.mgrid[0:6, 0:7].astype(float)
    plane = 0.5 * cols * 10.0 + 0.25 * (-rows * 10.0)
    shade = hillshade(plane, 10.0)
    assert shade.shape == (6, 7)
    np.testing.assert_allclose(shade[1:-1, 1:-1], 0.726322, atol=1e-6)
    # flat ground: sin 45°; a slope facing the south-east away from the light, (p, q) = (-2, 2): in shadow
    np.testing.assert_allclose(hillshade(np.zeros((4, 4)), 10.0), math.sqrt(0.5), atol=1e-12)
    away = -2.0 * cols * 10.0 + 2.0 * (-rows * 10.0)
    assert np.all(hillshade(away, 10.0)[1:-1, 1:-1] == 0.0)
    # a slope rising to the east (facing west) is lit more than one rising to the west (facing east)
    assert hillshade(cols * 10.0, 10.0)[2, 2] > hillshade(-cols * 10.0, 10.0)[2, 2]


def test_terrain_surface_is_the_dem_at_the_cell_centres() -> None:
    surface = terrain_surface(plane_terrain(), GRID)
    np.testing.assert_allclose(surface[3], 101.0 + 2.0 * np.arange(GRID.width), atol=1e-9)  # 100 + 0.2·(10c + 5)
    bare = dataclasses.replace(plane_terrain(), surfaces=())  # no DEM surface: the highest ground of each cell
    np.testing.assert_array_equal(terrain_surface(bare, GRID), bare.high)


# ---------------------------------------------------------------------------------------------------------------
# the profile's ground


def straight_line(ground_amsl: np.ndarray | None) -> FlownLine:
    """Take off at the centre of cell (2, 3) up to 30 m, fly east to cell (8, 3), land: 30 + 60 + 30 = 120 m."""
    x_s, y = GRID.centre_of(2, 3)
    x_g, _ = GRID.centre_of(8, 3)
    points = np.array([[x_s, y, 0.0], [x_s, y, 30.0], [x_g, y, 30.0], [x_g, y, 0.0]])
    return FlownLine(
        points, np.ones(4, bool), np.array([TAKEOFF, CRUISE, LANDING]), np.zeros(3, np.int64), 0.0, 0.0,
        None, ground_amsl,  # type: ignore[arg-type]  # no cost: the profile's ground does not read it
    )  # fmt: skip


def test_profile_ground_on_a_plane_is_the_hand_values() -> None:
    obstacles = np.zeros(GRID.shape)
    obstacles[3, 5] = 25.0  # a 25 m building on the route, cell (5, 3)
    # a ground under the line of 105 m at every point (the terrain at the start, x = 385025): the cruise level in
    # AMSL, so the legs as flown are 30 + 60 + 30 m (the profile's distance is the 3D distance flown, in AMSL)
    line = straight_line(np.array([105.0, 105.0, 105.0, 105.0]))
    g = profile_ground(line, GRID, obstacles, plane_terrain())
    np.testing.assert_array_equal(g.altitude_m, [105.0, 135.0, 135.0, 105.0])
    # the DEM every 2.5 m (half the node spacing) and at the points; x = 385025 + (d - 30) during the cruise
    np.testing.assert_allclose(np.diff(g.surface_distance_m), 2.5)
    assert g.surface_distance_m[0] == 0.0 and g.surface_distance_m[-1] == 120.0
    d = g.surface_distance_m
    expected = np.where(d <= 30, 105.0, np.where(d >= 90, 117.0, 105.0 + 0.2 * (d - 30)))
    np.testing.assert_allclose(g.surface_m, expected, atol=1e-9)
    # the cells every 2.5 m (ℓ/4): the highest ground 102 + 2c of the column under the line, the building on it
    at = {float(k): (ground, top) for k, ground, top in zip(g.distance_m, g.ground_m, g.tops_m, strict=True)}
    assert at[0.0] == (106.0, 0.0) and at[30.0] == (106.0, 0.0)  # take-off column: cell 2
    assert at[50.0] == (110.0, 0.0)  # x = 385045: cell 4
    assert at[60.0] == (112.0, 25.0)  # x = 385055: cell 5, the building
    assert at[120.0] == (118.0, 0.0)
    # without the planner's ground: the highest ground of each point's cell
    assert np.array_equal(profile_ground(straight_line(None), GRID, obstacles, plane_terrain()).altitude_m,
                          [106.0, 136.0, 148.0, 118.0])  # fmt: skip


def test_profile_ground_over_flat_ground_is_above_ground() -> None:
    obstacles = np.zeros(GRID.shape)
    obstacles[3, 5] = 25.0
    g = profile_ground(straight_line(None), GRID, obstacles)
    np.testing.assert_array_equal(g.altitude_m, [0.0, 30.0, 30.0, 0.0])
    assert g.surface_m.size == 0 and not g.ground_m.any() and g.tops_m.max() == 25.0


# ---------------------------------------------------------------------------------------------------------------
# credits


@pytest.mark.parametrize(
    ("name", "credit"),
    [
        ("monaco/srtm3_N43E007.hgt.zip", "SRTM3 (NASA/USGS)"),
        ("N43E007.hgt", "SRTM (NASA/USGS)"),
        ("srtm1_N60E024.tif", "SRTM1 (NASA/USGS)"),
        ("helsinki/nls_dem10m_L4133C_2013.xyz.gz", "© National Land Survey of Finland, 10 m DEM (CC BY 4.0)"),
        ("helsinki/nls_dem10m_L4133C_2013_epsg3067.tif", "© National Land Survey of Finland, 10 m DEM (CC BY 4.0)"),
        ("dem/lidar_tile.tif", "lidar_tile.tif"),
    ],
)
def test_dem_credit_from_the_file_name(name: str, credit: str) -> None:
    assert dem_credit(name) == credit


def test_terrain_attribution_names_each_source_once() -> None:
    assert terrain_attribution(["a/N43E007.hgt", "b/N43E008.hgt", "x.tif"]) == "Terrain: SRTM (NASA/USGS); x.tif"
    assert terrain_attribution([]) == ""


# ---------------------------------------------------------------------------------------------------------------
# the figures and a whole output folder over terrain


@pytest.fixture(scope="module")
def small_plan(tmp_path_factory: pytest.TempPathFactory) -> bvlos.AreaPlan:
    area = write_small_area(
        tmp_path_factory.mktemp("maps") / "src", [OK_MISSION], extra='[flight]\npreset = "operational"\n'
    )
    plan = bvlos.plan_area(area)
    assert plan.area_layers.grid == GRID
    return plan


def over_terrain(plan: bvlos.AreaPlan, terrain: Terrain) -> bvlos.AreaPlan:
    """The plan with ``terrain`` under its layers and its flown lines (the planner's ground: the terrain at the
    ends, the highest ground of the cell of the other points)."""
    grid = plan.area_layers.grid
    results = []
    for result in plan.planning.results:
        line = result.flown
        if line is not None:
            col, row = grid.cell_of(line.points[:, 0], line.points[:, 1])
            ground = terrain.high[row, col]
            ground[[0, -1]] = terrain.ground_at(line.points[[0, -1], 0], line.points[[0, -1], 1], grid.crs)
            result = dataclasses.replace(result, flown=with_ground(line, ground))
        results.append(result)
    layers = dataclasses.replace(plan.area_layers.layers, terrain=terrain)
    return dataclasses.replace(
        plan,
        area_layers=dataclasses.replace(plan.area_layers, layers=layers),
        planning=dataclasses.replace(plan.planning, results=tuple(results)),
    )


def test_profile_figure_draws_the_terrain_in_amsl(small_plan: bvlos.AreaPlan) -> None:
    plan = over_terrain(small_plan, plane_terrain())
    part = plan.area_layers
    (rl,) = route_legs(list(plan.planning.results), part.cube_towers, 1.0 - part.layers.risk, GRID.cell_size)
    line = rl.result.flown
    assert line is not None and line.amsl is not None
    ids = part.towers.table["tower_id"].to_numpy()
    credit = terrain_attribution(part.layers.terrain.sources)
    fig = profile_figure(rl, GRID, part.layers.obstacles, ids, min_altitude_m=30.0, terrain=part.layers.terrain,
                         attribution=credit)  # fmt: skip
    ax = fig.axes[0]
    assert ax.get_ylabel() == "metres AMSL (EGM96)"
    drawn = {ln.get_label(): ln for ln in ax.get_lines()}
    g = profile_ground(line, GRID, part.layers.obstacles, part.layers.terrain)
    surface = drawn[SURFACE_LABEL]
    np.testing.assert_array_equal(surface.get_xdata(), plan_distance(line, g.surface_distance_m))
    np.testing.assert_array_equal(surface.get_ydata(), g.surface_m)
    # the route flies along row 3 from cell 3 to cell 13: the plane 100 + 0.2 (x - x0) under it
    assert float(np.min(g.surface_m)) == pytest.approx(100 + 0.2 * 35, abs=1e-9)
    assert float(np.max(g.surface_m)) == pytest.approx(100 + 0.2 * 135, abs=1e-9)
    np.testing.assert_array_equal(drawn[GROUND_LABEL].get_ydata(), g.ground_m)
    np.testing.assert_array_equal(drawn["flown altitude"].get_ydata(), line.amsl)
    assert set(np.unique(g.ground_m)) <= {102.0 + 2 * c for c in range(3, 14)}
    assert ax.get_ylim()[0] < float(np.min(g.surface_m)) and ax.get_ylim()[1] > float(line.amsl.max())
    assert [t.get_text() for t in fig.texts] == ["Terrain: SRTM (NASA/USGS)"]
    close(fig)
    flat = profile_figure(rl, GRID, part.layers.obstacles, ids)  # without terrain: above ground, no credit
    assert flat.axes[0].get_ylabel() == "metres above ground" and not flat.texts
    close(flat)


def test_overview_has_a_hillshade_and_the_credit(small_plan: bvlos.AreaPlan) -> None:
    part = small_plan.area_layers
    layers = part.layers
    common = dict(
        obstacles=layers.obstacles, nofly=layers.nofly.any(axis=0), population=layers.population, towers=part.towers
    )
    flat = overview_figure(GRID, **common)
    hilly = overview_figure(GRID, **common, terrain=plane_terrain(), attribution="Terrain: SRTM (NASA/USGS)")
    assert len(hilly.axes[0].images) == len(flat.axes[0].images) + 1
    shade = np.asarray(hilly.axes[0].images[1].get_array())
    # the plane rises 0.2 m/m to the east: (sin 45° + 0.2·sin 45°·cos 45°) / sqrt(1.04) = 0.807107 / 1.019804 = 0.791433
    np.testing.assert_allclose(shade, 0.791433, atol=1e-6)
    assert [t.get_text() for t in hilly.texts] == ["Terrain: SRTM (NASA/USGS)"] and not flat.texts
    close(flat)
    close(hilly)


@pytest.fixture(scope="module")
def cone_out(small_plan: bvlos.AreaPlan, tmp_path_factory: pytest.TempPathFactory) -> tuple[Path, Terrain]:
    """The outputs over the cone; the GeoJSON's ellipsoidal heights need the EGM96 grid of ../shared/data/geoid."""
    from bvlos.datums import use_geoid_grids
    from conftest import real_data_dir

    data = real_data_dir()
    if data is None or not (data / "geoid" / "us_nga_egm96_15.tif").is_file():
        pytest.skip("the EGM96 grid us_nga_egm96_15.tif is not in ../shared/data/geoid")
    use_geoid_grids(data / "geoid")
    terrain = cone_terrain()
    out = tmp_path_factory.mktemp("cone") / "out"
    bvlos.write_outputs(over_terrain(small_plan, terrain), out)
    return out, terrain


def test_terrain_raster_holds_the_highest_and_lowest_ground(cone_out: tuple[Path, Terrain]) -> None:
    out, terrain = cone_out
    with rasterio.open(out / "layers" / "terrain.tif") as src, rasterio.open(out / "layers" / "obstacles.tif") as ref:
        assert src.count == 2 and src.dtypes == ("float32", "float32") and src.nodata is None
        assert src.crs == ref.crs and src.transform == ref.transform and src.shape == ref.shape
        high, low = src.read(1), src.read(2)
        assert [d.split(":")[0] for d in src.descriptions] == ["highest ground", "lowest ground"]
        assert src.units == ("m", "m")
        tags = src.tags()
    np.testing.assert_array_equal(high.astype(float), terrain.high)  # heights in 1/8 m: exact in float32
    np.testing.assert_array_equal(low.astype(float), terrain.low)
    # the top: the cell centre, amid four nodes 2.5 m off in x and y, each 160 - 0.8·3.536 = 157.17 -> 157.125 m
    assert high.max() == 157.125 and low.min() == 40.0
    assert tags["vertical_datum"] == "EGM96" and tags["sources"] == "srtm3_N43E007.hgt.zip"
    assert tags["layer"] == "terrain" and tags["units"] == "m"
    manifest = json.loads((out / "manifest.json").read_text(encoding="utf-8"))
    assert "layers/terrain.tif" in manifest["outputs"] and "layers/terrain.qml" in manifest["outputs"]


def test_pictures_over_the_cone(cone_out: tuple[Path, Terrain]) -> None:
    out, _ = cone_out
    for png in (out / "overview.png", out / "profiles" / "along-row-3.png"):
        img = imread(png)[:, :, :3]
        assert (img.max(axis=2) < 0.1).mean() < 0.05  # not black


def test_no_terrain_raster_over_flat_ground(small_plan: bvlos.AreaPlan, tmp_path: Path) -> None:
    from bvlos.export.outputs import write_layers

    written = write_layers(tmp_path / "layers", small_plan)
    assert "terrain.tif" not in {p.name for p in written}
    hilly = write_layers(tmp_path / "hilly", over_terrain(small_plan, cone_terrain()))
    assert {p.name for p in hilly} - {p.name for p in written} == {"terrain.tif"}


def test_pyqgis_opens_the_terrain_layer(cone_out: tuple[Path, Terrain]) -> None:
    """The folder over the cone, opened by PyQGIS (skipped where the system python has no PyQGIS): the terrain layer
    loads, is valid, and is drawn by the pseudocolour ramp on band 1 over the data's range."""
    from test_qgis import run_checker

    out, terrain = cone_out
    report = run_checker(out, "--crs", "EPSG:32635", "--render", str(out.parent / "png"))
    entry = report["layers"]["layers/terrain.tif"]
    assert entry["valid"] and entry["qml"]["loaded"] and entry["group"] == "Layers"
    style = entry["style"]
    assert style["renderer"] == "QgsSingleBandPseudoColorRenderer" and style["band"] == 1 and style["bands"] == 2
    # range_stops(40, 157.125): steps of 25 m from 25 to 175 m
    assert (style["min"], style["max"], style["ramp_items"]) == (25.0, 175.0, 7)
    assert style["min"] <= terrain.high.min() and style["max"] >= terrain.high.max()
    assert style["labels"][0] == "25 m AMSL"
    assert report["renders"]["terrain"]["drawn"] > 0.5 and report["renders"]["terrain"]["black"] < 0.05


def test_profile_axes_plan_distance_l_in_0_1_risk_unit_and_nobody(small_plan: bvlos.AreaPlan) -> None:
    """Issue 22 item 10: x is the distance in plan view (a vertical take-off is vertical), L stays within [0, 1],
    the risk panel says what it measures, and a route over nobody gets a note, not an axis around zero."""
    part = small_plan.area_layers
    (rl,) = route_legs(list(small_plan.planning.results), part.cube_towers, 1.0 - part.layers.risk, GRID.cell_size)
    line = rl.result.flown
    assert line is not None and line.leg_kind[0] == TAKEOFF and line.leg_kind[-1] == LANDING
    ids = part.towers.table["tower_id"].to_numpy()
    fig = profile_figure(rl, GRID, part.layers.obstacles, ids, min_altitude_m=30.0)
    ax_alt, ax_link, ax_risk, ax_tower = fig.axes[:4]
    x = {ln.get_label(): ln for ln in ax_alt.get_lines()}["flown altitude"].get_xdata()
    assert x[0] == x[1] == 0.0 and x[-1] == x[-2]  # take-off and landing: straight up and down
    horizontal = float(np.hypot(*np.diff(line.points[:, :2], axis=0).T).sum())
    assert x[-1] == pytest.approx(horizontal) and ax_tower.get_xlim()[1] == pytest.approx(horizontal)
    assert ax_tower.get_xlabel() == X_LABEL
    assert 0.0 <= ax_link.get_ylim()[0] and ax_link.get_ylim()[1] <= 1.0
    assert ax_risk.get_ylabel() == RISK_LABEL and "probability" in RISK_LABEL
    nobody = float(np.sum(part.layers.population)) == 0 or bool(np.all(rl.profile.safeness == 1.0))
    notes = [t.get_text() for t in ax_risk.texts]
    assert (notes == [NOBODY_NOTE]) == nobody
    if nobody:
        assert ax_risk.get_ylim() == (0.0, 1.0)
    close(fig)
    # a route over nobody: the same figure with every cube safe
    safe = dataclasses.replace(rl, profile=dataclasses.replace(rl.profile, safeness=np.ones_like(rl.profile.safeness)))
    fig = profile_figure(safe, GRID, part.layers.obstacles, ids)
    assert [t.get_text() for t in fig.axes[2].texts] == [NOBODY_NOTE] and fig.axes[2].get_ylim() == (0.0, 1.0)
    close(fig)


def test_plan_distance_maps_3d_distance_to_plan_view() -> None:
    class Line:  # what plan_distance reads of a FlownLine
        points = np.array([[0.0, 0.0, 0.0], [0.0, 0.0, 30.0], [40.0, 0.0, 60.0], [40.0, 0.0, 0.0]])

        def leg_lengths(self):  # noqa: ANN202
            return np.linalg.norm(np.diff(self.points, axis=0), axis=1)

    line = Line()
    np.testing.assert_allclose(plan_distance(line), [0.0, 0.0, 40.0, 40.0])
    # 3D: 30 up, 50 along the climb (40 across, 30 up), 60 down
    np.testing.assert_allclose(plan_distance(line, np.array([0.0, 15.0, 30.0, 55.0, 80.0, 110.0, 140.0])),
                               [0.0, 0.0, 0.0, 20.0, 40.0, 40.0, 40.0])  # fmt: skip


def test_each_cubes_path_is_the_flown_line_between_its_ends(small_plan: bvlos.AreaPlan) -> None:
    """The overview's link-coloured line: one (x, y) path per cube of the profile, from where the line enters the
    cube to where it leaves, through every waypoint between; the points by interpolation along the 3D line, written
    out here one cube at a time."""
    part = small_plan.area_layers
    (rl,) = route_legs(list(small_plan.planning.results), part.cube_towers, 1.0 - part.layers.risk, GRID.cell_size)
    line, prof = rl.result.flown, rl.profile
    assert line is not None
    cum = np.concatenate([[0.0], np.cumsum(np.linalg.norm(np.diff(line.points, axis=0), axis=1))])
    paths = maps_module._cube_paths(rl)
    assert len(paths) == len(prof.start_m) > 1
    for path, a, b in zip(paths, prof.start_m, prof.end_m, strict=True):
        d = np.concatenate([[a], cum[(cum > a) & (cum < b)], [b]])
        want = np.column_stack([np.interp(d, cum, line.points[:, i]) for i in range(2)])
        assert np.allclose(path, want, rtol=0, atol=1e-9)


# ---------------------------------------------------------------------------------------------------------------
# the overview at the map's resolution
def test_display_block_and_block_reduce_by_hand() -> None:
    assert maps_module.display_block((1000, 1000), (572.0, 572.0)) == 1  # fewer cells than pixels: every cell
    assert maps_module.display_block((1000, 3800), (150.5, 572.0)) == 6  # 1000 // 150.5 = 6, 3800 // 572 = 6
    assert maps_module.display_block((1300, 5000), (572.0, 572.0)) == 2  # the smaller of 2 and 8: a block per pixel
    v = np.array([[1, 0, 0, 5, 0], [0, 0, 7, 0, 0], [0, 2, 0, 0, 9]], dtype=float)
    # blocks of 2 x 2 from the top left, the last row and column padded with the fill
    np.testing.assert_array_equal(maps_module.block_reduce(v, 2), [[1, 7, 0], [2, 0, 9]])
    np.testing.assert_array_equal(maps_module.block_reduce(v, 2, np.mean, fill=np.nan)[0], [0.25, 3.0, np.nan])
    np.testing.assert_array_equal(maps_module.block_reduce(v > 6, 3, np.any, fill=False), [[True, True]])
    assert maps_module.block_reduce(v, 1) is v


def test_a_large_overview_shows_every_building_and_zone_cell_in_blocks() -> None:
    """A box of 1301 x 1301 cells on a map of 572 pixels is drawn in blocks of 2 x 2 cells (651 a side, the last
    half outside the box): one 30 m building cell and one no-fly cell, each alone in its block, still show."""
    import pandas as pd

    side = 1301
    grid = Grid(CRS.from_epsg(3067), (385000.0, 6672000.0, 385000.0 + side * 10.0, 6672000.0 + side * 10.0), 10.0, 3)
    obstacles = np.zeros(grid.shape)
    obstacles[7, 9] = 30.0  # block (3, 4)
    nofly = np.zeros(grid.shape, bool)
    nofly[1001, 3] = True  # block (500, 1)
    towers = type("T", (), {"col": np.array([5]), "row": np.array([5]),
                            "table": pd.DataFrame({"radio": ["LTE"], "tower_id": [1]})})()  # fmt: skip
    fig = overview_figure(grid, obstacles=obstacles, nofly=nofly, population=np.zeros(grid.shape), towers=towers)
    relief, red = (np.asarray(im.get_array()) for im in fig.axes[0].images)
    assert relief.shape == (651, 651, 3) and red.shape == (651, 651, 4)
    assert relief[3, 4, 0] < 0.97 and np.count_nonzero(relief[..., 0] < 0.97) == 1  # the one block with a building
    assert red[500, 1, 3] > 0 and np.count_nonzero(red[..., 3]) == 1
    xmin, ymin, xmax, ymax = grid.raster_bounds
    assert fig.axes[0].images[0].get_extent() == [xmin, xmin + 1302 * 10.0, ymax - 1302 * 10.0, ymax]
    assert fig.axes[0].get_xlim() == (xmin, xmax) and fig.axes[0].get_ylim() == (ymin, ymax)
    close(fig)


def test_a_step_line_is_level_across_each_step_and_broken_at_nan() -> None:
    from matplotlib.figure import Figure

    ax = Figure().add_subplot()
    maps_module._steps(ax, np.array([0.0, 10.0, 25.0, 30.0]), np.array([1.0, np.nan, 3.0]), color="k")
    (line,) = ax.get_lines()
    np.testing.assert_array_equal(line.get_xdata(), [0, 10, 10, 25, 25, 30])
    np.testing.assert_array_equal(line.get_ydata(), [1, 1, np.nan, np.nan, 3, 3])
