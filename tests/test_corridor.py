"""Region planning in corridors (bvlos.workflow.corridor) against A* on the whole box, on a small synthetic strip.

The strip is 1.6 km × 0.8 km of 10 m cells (60 m ceiling) with random buildings and towers; the corridor's tiles are
200 m, its half-width 100 m, the coarse grid 20 m. Both searches fit, so the corridor's cost can be compared with the
whole box's optimum.
"""

from __future__ import annotations

import json
import threading
from pathlib import Path

import geopandas as gpd
import numpy as np
import pytest
import rasterio
import shapely
from pyproj import CRS, Transformer

import bvlos
import bvlos.export.corridors as corridors_module
import bvlos.workflow.corridor as corridor_module
import bvlos.workflow.spill as spill_module
from bvlos.cli import main
from bvlos.errors import InputError
from bvlos.export.outputs import layer_arrays
from bvlos.tiling import Tiling, Window
from bvlos.workflow.corridor import (
    EDGE_CELLS,
    Corridor,
    corridor_tiles,
    edge_cells,
    interleave_searches,
    plan_region,
    widened_tiles,
)
from bvlos.workflow.missions import build_area_search

X0, Y0, W, H, CELL = 385000.0, 6672000.0, 1600.0, 800.0, 10.0
TO_LONLAT = Transformer.from_crs("EPSG:32635", "EPSG:4326", always_xy=True)


def lonlat(x: float, y: float) -> tuple[float, float]:
    lon, lat = TO_LONLAT.transform(x, y)
    return float(lon), float(lat)


def write_strip(
    folder: Path,
    *,
    model: str = "physical",
    preset: str = "operational",
    search: str = "",
    corridor_m: float = 100,
    tile_m: float = 200,
) -> Path:
    """The strip's buildings (GeoJSON), towers (OpenCelliD CSV) and area file; one mission west to east at 40 m."""
    folder.mkdir(parents=True, exist_ok=True)
    rng = np.random.default_rng(7)
    n, m = int(W / CELL), int(H / CELL)
    built = rng.random((m, n)) < 0.1
    built[:, :3] = built[:, -3:] = False
    rows, cols = np.nonzero(built)
    left, top = X0 + cols * CELL, Y0 + H - rows * CELL
    gdf = gpd.GeoDataFrame(
        {"height": np.round(rng.uniform(5, 55, rows.size), 1)},
        geometry=shapely.box(left + 0.5, top - CELL + 0.5, left + CELL - 0.5, top - 0.5),
        crs="EPSG:32635",
    )
    gdf.to_file(folder / "buildings.geojson", driver="GeoJSON")
    tx = np.concatenate([[X0 + 15, X0 + W - 15], rng.uniform(X0, X0 + W, 60)])
    ty = np.concatenate([[Y0 + H / 2 + 5, Y0 + H / 2 + 5], rng.uniform(Y0, Y0 + H, 60)])
    if model == "paper":  # the paper's towers see a square of (1 + 2z)² cells: a wavy chain of them joins the ends
        along = np.arange(X0 + 45, X0 + W - 30, 50.0)
        tx = np.concatenate([tx, along])
        ty = np.concatenate([ty, Y0 + H / 2 + 5 + 60 * np.sin(along / 200.0)])
    lines = ["radio,mcc,net,area,cell,unit,lon,lat,range,samples,changeable,created,updated,averageSignal"]
    for i, (x, y) in enumerate(zip(tx, ty, strict=True)):
        lon, lat = lonlat(x, y)
        lines.append(f"LTE,244,91,1,{100 + i},0,{lon:.8f},{lat:.8f},1000,5,1,1600000000,1600000000,0")
    (folder / "towers.csv").write_text("\n".join(lines) + "\n")
    s, g = lonlat(X0 + 15, Y0 + H / 2 + 5), lonlat(X0 + W - 15, Y0 + H / 2 + 5)
    path = folder / "strip.toml"
    path.write_text(
        f'name = "strip"\ncrs = "EPSG:32635"\nbounds = [{X0}, {Y0}, {X0 + W}, {Y0 + H}]\ncell_size_m = {CELL}\n'
        'ceiling_m = 60\n\n[sources]\nbuildings = "buildings.geojson"\ntowers = ["towers.csv"]\n\n'
        f'[link]\nmodel = "{model}"\n\n[flight]\npreset = "{preset}"\n\n'
        f"[search]\ntile_m = {tile_m:g}\ncorridor_m = {corridor_m:g}\ncoarse_cell_m = 20\n{search}\n\n"
        f'[[missions]]\nname = "west-east"\nstart = [{s[0]:.8f}, {s[1]:.8f}, 40]\ngoal = [{g[0]:.8f}, {g[1]:.8f}, 40]\n'
    )
    return path


@pytest.mark.parametrize(("model", "preset"), [("physical", "operational"), ("paper", "paper")])
def test_corridor_route_within_one_percent_of_the_whole_box(tmp_path, model, preset):
    """The corridor's route costs at most 1 % more than A* over the whole box (here: the same), and its report says
    how it was found: a window smaller than the box, fewer vertices settled."""
    path = write_strip(tmp_path, model=model, preset=preset)
    whole = bvlos.plan_area(path, search="astar")
    region = plan_region(path)
    (a,) = whole.results
    (b,) = region.results
    assert a.status == b.status == "ok"
    assert b.route.weighted_cost <= a.route.weighted_cost * 1.01
    assert b.route.weighted_cost >= a.route.weighted_cost * (1 - 1e-9)  # never below the optimum
    assert b.search.method == "corridor" and a.search.method == "astar"
    tiles = region.tiling.shape[0] * region.tiling.shape[1]
    assert 0 < len(b.search.tiles) < tiles
    (fine,) = region.plans
    assert fine.grid.shape[0] * fine.grid.shape[1] < whole.grid.shape[0] * whole.grid.shape[1]
    assert b.search.settled <= a.search.settled


def test_astar_and_dijkstra_agree_through_plan_area(tmp_path):
    path = write_strip(tmp_path)
    (a,) = bvlos.plan_area(path, search="dijkstra").results
    (b,) = bvlos.plan_area(path, search="astar").results
    assert b.route.weighted_cost == pytest.approx(a.route.weighted_cost, rel=1e-9)
    assert b.route.cells.tolist() == a.route.cells.tolist()
    assert a.search.method == "dijkstra" and b.search.settled < a.search.settled


def test_a_narrow_corridor_is_widened_where_the_route_touches_it(tmp_path):
    """Tiles of 20 m within 30 m of the coarse route: the fine route touches the corridor's edge, so the tiles near the
    cells where it does are added (the half-width stays 30 m) until it no longer does (or three times); the cost is
    then within 1 % of the whole box's."""
    path = write_strip(tmp_path, search="max_widenings = 3", corridor_m=30, tile_m=20)
    region = plan_region(path)
    (b,) = region.results
    (a,) = bvlos.plan_area(path, search="astar").results
    first = corridor_tiles(region.tiling, region.corridors[0].coarse_line, 30)
    assert b.search.widened >= 1 and b.search.corridor_m == 30
    assert set(first) < set(b.search.tiles)  # only added to
    assert len(b.search.tiles) < region.tiling.shape[0] * region.tiling.shape[1]  # where it touched, not everywhere
    assert b.route.weighted_cost <= a.route.weighted_cost * 1.01
    assert b.search.edge_cells == 0  # it ended clear of the edge
    flown = sorted(k for k in region.timings if k.startswith("fine.west-east.") and k.endswith(".fly"))
    assert flown == [f"fine.west-east.{b.search.widened}.fly"]  # only the last pass's route is flown


def test_a_widened_pass_goes_on_from_the_last_search(tmp_path, monkeypatch, caplog):
    """The widened passes carry the last pass's search over (bvlos.plan.carry): the same route cost as passes that
    each search afresh, fewer vertices settled in all."""
    path = write_strip(tmp_path, search="max_widenings = 3", corridor_m=30, tile_m=20)
    with caplog.at_level("INFO", logger="bvlos.workflow.corridor"):
        (carried,) = plan_region(path).results
    assert carried.search.widened >= 1
    assert any("went on from the last corridor's" in r.getMessage() for r in caplog.records)
    monkeypatch.setattr("bvlos.plan.search.carried_buffers", lambda *a, **k: None)
    (fresh,) = plan_region(path).results
    assert fresh.search.widened == carried.search.widened
    assert carried.route.weighted_cost == pytest.approx(fresh.route.weighted_cost, rel=1e-9)
    assert carried.search.settled < fresh.search.settled


def test_a_route_still_at_the_edge_says_so(tmp_path, caplog):
    """No widening allowed: the narrow corridor's route touches its edge, and the report, the log (a warning) and
    routes.geojson say so, with the count edge_cells recomputes."""
    path = write_strip(tmp_path, search="max_widenings = 0", corridor_m=30, tile_m=20)
    with caplog.at_level("WARNING", logger="bvlos.workflow.corridor"):
        region = plan_region(path)
    (b,) = region.results
    assert b.status == "ok" and b.search.widened == 0
    expected = int(edge_cells(region.tiling, region.corridors[0], b.route.cells).sum())
    assert b.search.edge_cells == expected > 0
    assert any("still comes within 2 cells of its corridor's edge" in r.getMessage() for r in caplog.records)
    bvlos.write_region_outputs(region, tmp_path / "out")
    (feature,) = json.loads((tmp_path / "out" / "routes.geojson").read_text())["features"]
    assert feature["properties"]["corridor_edge_cells"] == expected
    assert "a wider corridor may hold a cheaper one" in feature["properties"]["search_note"]


def test_a_second_run_reuses_the_coarse_routes_the_corridor_and_its_tiles(tmp_path):
    """With a stage store, the second run of a widened corridor takes the coarse route, the final corridor and every
    tile's pairs from it: one pass instead of two, the same route, its report the first run's."""
    path = write_strip(tmp_path, search="max_widenings = 3", corridor_m=30, tile_m=20)
    cache = tmp_path / "cache"
    first = plan_region(path, cache=cache)
    second = plan_region(path, cache=cache)
    (a,), (b,) = first.results, second.results
    assert a.search.widened >= 1 and "fine.west-east.1" in first.timings
    assert "fine.west-east.1" not in second.timings  # planned once
    assert b.route.cells.tolist() == a.route.cells.tolist()
    assert b.search.widened == a.search.widened and b.search.tiles == a.search.tiles
    assert second.plans[0].cache_hits["pairs"] is True
    # the last pass's search (carried over from the first) is reused too: the same route, no search run
    assert b.search.reused and not a.search.reused
    assert b.route.towers.tolist() == a.route.towers.tolist() and b.route.weighted_cost == a.route.weighted_cost


def test_the_coarse_searches_on_threads_give_the_routes_of_one_at_a_time(tmp_path):
    """coarse_routes with two threads: each mission's coarse route and whether it was found, in the missions'
    order, as one thread gives them."""
    path = write_strip(tmp_path)
    s, g = lonlat(X0 + 15, Y0 + 155), lonlat(X0 + W - 15, Y0 + 655)
    second = f'name = "diagonal"\nstart = [{s[0]:.8f}, {s[1]:.8f}, 40]\ngoal = [{g[0]:.8f}, {g[1]:.8f}, 40]\n'
    path.write_text(path.read_text() + "\n[[missions]]\n" + second)
    area = bvlos.read_area(path)
    one, _ = corridor_module.coarse_routes(area, None, {}, 1)
    two, _ = corridor_module.coarse_routes(area, None, {}, 2)
    assert [found for _, found in one] == [True, True]
    assert [(line.wkb, found) for line, found in two] == [(line.wkb, found) for line, found in one]
    assert one[0][0].coords[0][1] != one[1][0].coords[0][1]  # the two missions' own routes, in their order


def test_two_missions_keep_their_plans_mapped(tmp_path, monkeypatch):
    """Two missions, planned on two threads: each is planned on its own window as it would be alone (and as one thread
    plans them), and the finished plans keep their arrays (here every one of them) as memory maps
    (bvlos.workflow.spill) for the outputs, which still write."""
    (one,) = plan_region(write_strip(tmp_path / "one")).results  # west-east alone
    path = write_strip(tmp_path / "two")
    s, g = lonlat(X0 + 15, Y0 + 155), lonlat(X0 + W - 15, Y0 + 655)
    second = f'name = "diagonal"\nstart = [{s[0]:.8f}, {s[1]:.8f}, 40]\ngoal = [{g[0]:.8f}, {g[1]:.8f}, 40]\n'
    path.write_text(path.read_text() + "\n[[missions]]\n" + second)
    monkeypatch.setattr(spill_module, "MIN_BYTES", 1)
    begun: list[list[int]] = []

    def interleave(missions, threads, finish, order=None):  # noqa: ANN001, ANN202
        begun.append(list(order))
        return interleave_searches(missions, threads, finish, order)

    monkeypatch.setattr(corridor_module, "interleave_searches", interleave)
    both = plan_region(path)  # on two threads (DEFAULT_THREADS)
    assert both.threads == 2
    assert begun == [[1, 0]]  # the longer mission (the diagonal) begun first
    assert [r.mission.name for r in both.results] == ["west-east", "diagonal"]
    assert all(r.status == "ok" for r in both.results)
    assert both.results[0].route.cells.tolist() == one.route.cells.tolist()
    serial = plan_region(path, threads=1)
    assert serial.threads == 1
    for a, b in zip(serial.results, both.results, strict=True):
        assert a.route.cells.tolist() == b.route.cells.tolist() and a.route.weighted_cost == b.route.weighted_cost
    for plan in both.plans:
        layers = plan.area_layers
        assert isinstance(layers.layers.risk, np.memmap) and isinstance(layers.cube_towers.link, np.memmap)
        graph = plan.planning.search  # released: its sizes kept, its tables gone (not written to disk)
        assert graph.col_w_move.size == graph.col_indptr.size == graph.safeness.size == 0
        assert graph.n_pairs == layers.cube_towers.n_pairs > 0 and 0 < graph.n_cells <= int(layers.layers.free.sum())
    bvlos.write_region_outputs(both, tmp_path / "out")
    assert json.loads((tmp_path / "out" / "routes.geojson").read_text())["features"][1]["properties"]["status"] == "ok"
    for name, plan in zip(("west-east", "diagonal"), both.plans, strict=True):  # the graph's sizes, as built
        full = build_area_search(plan.area, plan.layers, plan.cube_towers)
        sizes = json.loads((tmp_path / "out" / "corridors" / name / "manifest.json").read_text())["sizes"]
        assert (sizes["graph_cells"], sizes["graph_vertices"]) == (full.n_cells, full.n_vertices)


def test_widened_tiles_are_those_near_the_touching_cells():
    """A corridor of tiles (0, 0) and (0, 1) of a 3 × 4 tiling of 10-cell tiles; a route cell at the corridor's bottom
    edge in tile (0, 1), at (155, 205), adds the tiles within a tile's side (100 m, more than the half-width of 50 m)
    of it: (0, 2), (1, 0), (1, 1), (1, 2) (tile (2, 1) lies 105 m away, (0, 3) 145 m)."""
    grid = bvlos.Grid.from_bounds((0.0, 0.0, 400.0, 300.0), CRS("EPSG:32635"), 10.0, 60.0)
    tiling = Tiling(grid, 10)
    tiles = ((0, 0), (0, 1))
    corridor = Corridor(None, shapely.LineString([(5, 295), (195, 295)]), True, 50.0, tiles, tiling.span(tiles))
    cells = np.array([[15, 9, 3], [3, 3, 3]])  # (x, y, z) in the window: on the edge band, and inside
    assert edge_cells(tiling, corridor, cells).tolist() == [True, False]
    assert widened_tiles(tiling, corridor, cells[:1], 50.0) == ((0, 0), (0, 1), (0, 2), (1, 0), (1, 1), (1, 2))


def test_route_command_writes_the_region(tmp_path):
    path = write_strip(tmp_path / "in")
    out = tmp_path / "out"
    assert main(["route", str(path), "--search", "corridor", "--out", str(out), "--no-cache", "-q"]) == 0
    routes = json.loads((out / "routes.geojson").read_text())
    (feature,) = routes["features"]
    props = feature["properties"]
    assert props["search"] == "corridor" and props["corridor_m"] == 100 and props["settled_vertices"] > 0
    assert "not proven the least over the whole box" in props["search_note"]
    kinds = {f["properties"]["kind"] for f in json.loads((out / "corridors.geojson").read_text())["features"]}
    assert kinds == {"coarse_route", "corridor", "window"}
    manifest = json.loads((out / "manifest.json").read_text())
    assert manifest["search"] == "corridor" and manifest["missions"][0]["folder"] == "corridors/west-east"
    assert (out / "corridors" / "west-east" / "project.qgs").is_file()
    assert (out / "summary.csv").read_text().count("\n") == 2


def test_a_corridors_rasters_are_cogs_of_whole_tiles_and_a_vrt_per_layer(tmp_path, monkeypatch):
    """Each mission's rasters are written in tiles of its window of two 20-cell planning tiles a side, and a VRT per
    layer over the window that reads as the window's layers; the tiles that hold only the fill (outside the corridor)
    are left out."""
    monkeypatch.setattr(corridors_module, "OUTPUT_TILE_CELLS", 45)  # the nearest whole number of tiles: 2
    region = plan_region(write_strip(tmp_path / "in", corridor_m=30))
    (corridor,), (plan,) = region.corridors, region.plans
    out = tmp_path / "out"
    bvlos.write_region_outputs(region, out)
    assert json.loads((out / "manifest.json").read_text())["output_tile_cells"] == 40
    layers = out / "corridors" / "west-east" / "layers"
    m, n = corridor.window.shape
    shape = (-(-m // 40), -(-n // 40))
    arrays = layer_arrays(plan.area_layers)
    written = json.loads((out / "corridors" / "west-east" / "manifest.json").read_text())["tiles"]
    assert written["tile_cells"] == 40 and written["shape"] == list(shape)
    for stem in ("coverage", "rsrp", "free", "obstacles"):
        assert not (layers / f"{stem}.tif").exists(), stem
        with rasterio.open(layers / f"{stem}.vrt") as src:
            vrt = src.read()
        assert np.array_equal(vrt, arrays[stem].reshape(vrt.shape), equal_nan=True), stem
        files = sorted(p.stem for p in (layers / stem).glob("*.tif"))
        assert files == written["written"][stem], stem
    i0, j0 = corridor.window.row0 // 20, corridor.window.col0 // 20
    covered = {f"r{(i - i0) // 2}_c{(j - j0) // 2}" for i, j in corridor.tiles}  # those holding the corridor's tiles
    assert set(written["written"]["coverage"]) == covered
    assert len(covered) < shape[0] * shape[1]  # some output tiles of the window lie outside the corridor


def test_plan_area_refuses_the_corridor_in_one_line(tmp_path):
    path = write_strip(tmp_path, search='method = "corridor"')
    with pytest.raises(InputError, match=r"plans this box of .* cubes in corridors: call bvlos.plan_region") as exc:
        bvlos.plan_area(path)
    assert "\n" not in str(exc.value)


def test_bad_search_settings_are_one_line_errors(tmp_path, capsys):
    path = write_strip(tmp_path, search='method = "fast"\nmax_widenings = -1')
    assert main(["route", str(path), "--no-cache"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "search.method" in err[0] and "search.max_widenings" in err[0]


# --------------------------------------------------------------------------- the corridor's geometry by hand


def test_corridor_tiles_and_edge_by_hand():
    """A 10 × 10-cell box of 10 m cells in tiles of 2 cells: a line along row 5 with a 1 m half-width meets the tiles
    of tile row 2 only; a corridor of tile rows 1-3 (cell rows 2-7) spans the box's width, so its edges are rows 1 and
    8: a route along row 5 (3 cells from row 8) does not touch them, one along row 3 (2 cells from row 1) does, and
    the box's own west and east edges never count."""
    grid = bvlos.Grid.from_bounds((0, 0, 100, 100), CRS("EPSG:32635"), 10.0, 20.0)
    tiling = Tiling(grid, 2)
    line = shapely.LineString([(0, 45), (100, 45)])  # y = 45: row 5 (rows run south from y = 100)
    assert corridor_tiles(tiling, line, 1.0) == tuple((2, j) for j in range(5))
    tiles = tuple((i, j) for i in (1, 2, 3) for j in range(5))
    corridor = Corridor(None, line, True, 1.0, tiles, tiling.span(tiles))  # type: ignore[arg-type]
    assert corridor.window == Window(2, 8, 0, 10)
    assert EDGE_CELLS == 2
    assert not edge_cells(tiling, corridor, np.array([[x, 5 - 2, 1] for x in range(10)])).any()  # window rows from 2
    assert edge_cells(tiling, corridor, np.array([[x, 3 - 2, 1] for x in range(10)])).any()


def test_one_missions_search_runs_while_the_next_ones_stages_are_built():
    """interleave_searches by hand: mission A's search waits for mission B's stage code (run on the calling thread) to
    have run, which it can only when the search runs on a thread of its own; both plans come back in order, each
    through ``finish``, and the stage code of both ran on the calling thread."""
    b_built = threading.Event()
    where: list[tuple[str, bool]] = []
    main_thread = threading.get_ident()

    def mission(name: str):  # noqa: ANN202
        where.append((f"{name} build", threading.get_ident() == main_thread))
        if name == "b":
            b_built.set()

        def search() -> list[str]:
            if name == "a":
                assert b_built.wait(120), "b's stages were not built while a searched"
            return [f"{name} route"]

        found = yield search
        where.append((f"{name} fly", threading.get_ident() == main_thread))
        return name, found, {}

    done = interleave_searches([mission("a"), mission("b")], 2, lambda p: (p[0].upper(), p[1], p[2]))
    assert done == [("A", ["a route"], {}), ("B", ["b route"], {})]
    assert all(on_main for _, on_main in where) and {w for w, _ in where} == {"a build", "b build", "a fly", "b fly"}


def test_missions_begin_in_the_order_given_and_come_back_in_theirs():
    """interleave_searches with ``order``: on two threads, the third mission is begun first, then the first, and the
    second only when one of them has finished; the plans come back in the missions' order."""
    begun: list[tuple[str, int]] = []  # each mission as it begins, with the plans finished by then
    finished: list[str] = []

    def mission(name: str):  # noqa: ANN202
        begun.append((name, len(finished)))
        found = yield lambda: [f"{name} route"]
        return name, found, {}

    def finish(planned):  # noqa: ANN001, ANN202
        finished.append(planned[0])
        return planned

    done = interleave_searches([mission("a"), mission("b"), mission("c")], 2, finish, order=[2, 0, 1])
    assert [name for name, _ in begun] == ["c", "a", "b"]
    assert begun[0][1] == begun[1][1] == 0 and begun[2][1] >= 1
    assert [name for name, _, _ in done] == ["a", "b", "c"]
    assert [found for _, found, _ in done] == [["a route"], ["b route"], ["c route"]]
