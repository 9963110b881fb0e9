"""Layers built and written tile by tile (bvlos.workflow.tiled, bvlos.export.tiles): the tiles, cropped of their
halo, equal the whole box's layers cell by cell; the VRT over the tiles' COGs reads the box's raster; tiles that hold
only the layer's fill are not written; ``bvlos layers --tile-cells``."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest
import rasterio

import bvlos
from bvlos.cli import main
from bvlos.export.outputs import layer_arrays
from bvlos.grid import Grid
from bvlos.tiling import Tiling
from bvlos.workflow.tiled import layer_halo
from conftest import OK_MISSION, cell_lonlat, output_files, write_small_area

PHYSICAL = '[link]\nmodel = "physical"\n'
#: rays over the obstacle layer, towers reaching 8 cells: the halo (8 cells) is smaller than the box (20 cells)
RAYS = '[link]\nmodel = "physical"\nline_of_sight = "obstacles"\nmax_range_m = 80\n'


def _area(folder: Path, extra: str) -> bvlos.Area:
    """The small area (20 × 20 cells, 4 levels) with its building 35 m tall and a fourth tower on its roof (cell
    (5, 5)): the rooftop rule of the physical models (the antenna 3 m above the roof, above the 30 m LTE mast) reads
    the obstacle under a tower that lies outside most tiles."""
    path = write_small_area(folder, [OK_MISSION], extra=extra)
    buildings = folder / "buildings.geojson"
    buildings.write_text(buildings.read_text().replace('"height": 25.0', '"height": 35.0'))
    lon, lat = cell_lonlat(5, 5)
    with (folder / "towers.csv").open("a") as f:
        f.write(f"LTE,244,91,1,199,0,{lon:.8f},{lat:.8f},1000,5,1,1600000000,1600000000,0\n")
    return bvlos.read_area(path)


def _assembled(tiled: bvlos.TiledLayers) -> dict[str, np.ndarray]:
    """Each layer of the box put together from the tiles' cropped arrays."""
    out: dict[str, np.ndarray] = {}
    filled = np.zeros(tiled.grid.shape, int)  # how many tiles gave each ground cell
    for tile in tiled.tiles():
        rows, cols = tile.cells.slices
        filled[rows, cols] += 1
        for stem, values in layer_arrays(tile.part).items():
            if stem not in out:
                out[stem] = np.zeros(values.shape[:-2] + tiled.grid.shape, dtype=values.dtype)
            out[stem][..., rows, cols] = tile.crop(values)
    assert (filled == 1).all()
    return out


#: towers reaching 3 cells: the tiles of the last tile row see none (their pairs are empty)
SHORT = '[link]\nmodel = "physical"\nmax_range_m = 30\n'


@pytest.mark.parametrize("extra", ["", PHYSICAL, RAYS, SHORT], ids=["paper", "physical", "physical-rays", "short"])
def test_tiled_layers_equal_the_whole_box_cell_by_cell(tmp_path: Path, extra: str) -> None:
    area = _area(tmp_path / "area", extra)
    whole = layer_arrays(bvlos.build_area_layers(area))
    tiled = bvlos.build_layers_tiled(area, 7)  # 3 × 3 tiles, the last row and column 6 cells
    assert tiled.tiling.shape == (3, 3)
    assert tiled.halo == (8 if extra == RAYS else 0)
    got = _assembled(tiled)
    assert sorted(got) == sorted(whole)
    assert ("rsrp" in whole) == (extra != "")
    for stem, values in whole.items():
        assert got[stem].dtype == values.dtype, stem
        assert np.array_equal(got[stem], values, equal_nan=True), stem
    assert len(tiled.towers) == 4  # with the rooftop one


def test_the_halo_is_what_keeps_the_rays_equal(tmp_path: Path) -> None:
    """Without its halo a tile's rays stop at its edge: the obstacle beyond is missed and the coverage differs."""
    area = _area(tmp_path / "area", RAYS)
    whole = layer_arrays(bvlos.build_area_layers(area))
    cut = _assembled(bvlos.build_layers_tiled(area, 7, halo_cells=0))
    assert not np.array_equal(cut["coverage"], whole["coverage"])
    assert np.array_equal(cut["free"], whole["free"])  # the free cubes are per cell: no halo needed


def test_rooftop_heights_come_from_the_box(tmp_path: Path) -> None:
    """The tower on the roof of cell (5, 5) gets the building's 35 m plus the mast in every tile, also in tiles
    whose grid does not hold that cell."""
    area = _area(tmp_path / "area", PHYSICAL)
    tiled = bvlos.build_layers_tiled(area, 7)
    heights = tiled.pair_towers.table.set_index(["col", "row"])["height_m"]
    assert heights[(5, 5)] == pytest.approx(35.0 + area.link.rooftop_mast_m)
    assert np.isnan(tiled.towers.table["height_m"]).all()  # towers.geojson keeps the sources' (none)


def _read(path: Path) -> tuple[np.ndarray, tuple]:
    with rasterio.open(path) as src:
        nodata = "nan" if src.nodata is not None and np.isnan(src.nodata) else src.nodata  # NaN == NaN here
        meta = (src.descriptions, src.units, src.tags(), nodata, src.crs.to_epsg(), src.transform,
                [src.tags(b) for b in range(1, src.count + 1)], src.dtypes)  # fmt: skip
        return src.read(), meta


def test_bvlos_layers_tile_cells_writes_cogs_and_vrts_that_read_as_the_box(tmp_path: Path) -> None:
    area_file = write_small_area(tmp_path / "area", [OK_MISSION], extra=PHYSICAL)
    assert main(["layers", str(area_file), "--out", str(tmp_path / "whole")]) == 0
    assert main(["layers", str(area_file), "--out", str(tmp_path / "tiled"), "--tile-cells", "7"]) == 0
    whole, tiled = tmp_path / "whole", tmp_path / "tiled"
    stems = sorted(p.stem for p in (whole / "layers").glob("*.tif"))
    assert sorted(p.stem for p in (tiled / "layers").glob("*.vrt")) == stems
    assert not list((tiled / "layers").glob("*.tif"))
    for stem in stems:
        a, meta_a = _read(whole / "layers" / f"{stem}.tif")
        b, meta_b = _read(tiled / "layers" / f"{stem}.vrt")
        assert np.array_equal(a, b, equal_nan=True), stem
        assert meta_a == meta_b, stem
    with rasterio.open(tiled / "layers" / "coverage" / "r1_c1.tif") as src:  # a tile is a COG of its own cells
        assert src.profile["driver"] == "GTiff" and src.tags(ns="IMAGE_STRUCTURE").get("LAYOUT") == "COG"
        assert (src.width, src.height) == (7, 7)
        assert src.transform.c == 385000.0 + 70.0 and src.transform.f == 6672200.0 - 70.0
    manifest = json.loads((tiled / "manifest.json").read_text())
    written = manifest["tiles"]["written"]
    assert manifest["tiles"]["tile_cells"] == 7 and manifest["tiles"]["shape"] == [3, 3]
    # the building lies in tile r0_c0 and the zone in r2_c2: the other tiles of those layers hold only 0
    assert written["obstacles"] == ["r0_c0"] and written["nofly"] == ["r2_c2"]
    assert len(written["coverage"]) == 9
    assert "layers/nofly/r2_c2.tif" in manifest["outputs"] and "layers/nofly/r0_c0.tif" not in manifest["outputs"]
    assert manifest["sizes"] == json.loads((whole / "manifest.json").read_text())["sizes"]
    project = (tiled / "project.qgs").read_text()
    assert "<datasource>./layers/coverage.vrt</datasource>" in project
    assert ".tif</datasource>" not in project and "layers/coverage/" not in project  # one layer per VRT


def test_writing_the_whole_box_in_tiles_gives_the_streamed_files(tmp_path: Path) -> None:
    area = _area(tmp_path / "area", PHYSICAL)
    bvlos.write_outputs(bvlos.build_area_layers(area), tmp_path / "cut", tile_cells=7)
    bvlos.write_outputs(bvlos.build_layers_tiled(area, 7), tmp_path / "streamed")
    cut, streamed = output_files(tmp_path / "cut"), output_files(tmp_path / "streamed")
    layers = sorted(k for k in cut if k.startswith("layers/"))
    assert layers == sorted(k for k in streamed if k.startswith("layers/"))
    assert all(cut[k] == streamed[k] for k in layers)


def test_a_small_box_is_written_whole_unless_asked(tmp_path: Path) -> None:
    area = _area(tmp_path / "area", "")
    built = bvlos.build_area_layers(area)
    bvlos.write_outputs(built, tmp_path / "out")
    assert (tmp_path / "out" / "layers" / "free.tif").is_file()
    assert "tiles" not in json.loads((tmp_path / "out" / "manifest.json").read_text())


@pytest.mark.parametrize(
    ("extra", "args", "message"),
    [
        ("", ["--tile-cells", "0"], "0 is not in the range x>=1"),
        ("[risk]\n", ["--tile-cells", "7"], "an area with [risk] is not built tile by tile yet"),
    ],
)
def test_bad_tiling_is_one_line(tmp_path: Path, capsys: pytest.CaptureFixture[str], extra: str, args: list[str],
                                message: str) -> None:  # fmt: skip
    area_file = write_small_area(tmp_path / "area", [OK_MISSION], extra=extra)
    out = tmp_path / "out"
    assert main(["layers", str(area_file), "--out", str(out), *args]) == 2
    err = capsys.readouterr().err
    assert message in err and "Traceback" not in err
    assert not out.exists()


def test_halo_of_the_dasymetric_population_is_a_source_cell(tmp_path: Path) -> None:
    """The population's 50 m pixels shared out by floor area: a tile needs its source pixels whole, 5 cells + 1."""
    area = _area(tmp_path / "area", "[population]\ndasymetric = true\n")
    assert layer_halo(area, bvlos.read_inputs(area)) == 6


def test_pyqgis_opens_the_tiled_layers(tmp_path: Path) -> None:
    from test_qgis import run_checker

    area = _area(tmp_path / "area", PHYSICAL)
    out = tmp_path / "out"
    bvlos.write_outputs(bvlos.build_layers_tiled(area, 7), out)
    report = run_checker(out, "--crs", "EPSG:32635", "--render", str(tmp_path / "png"))
    assert "layers/coverage.vrt" in report["layers"] and "layers/coverage.tif" not in report["layers"]
    assert report["renders"]["coverage"]["drawn"] > 0.5


@pytest.mark.realdata
@pytest.mark.slow
def test_real_helsinki_dasymetric_tiles_equal_the_box(real_data: Path, tmp_path: Path) -> None:
    """helsinki-real (OSM buildings and telecom sites, OpenCelliD LTE, the Finnish zones, the HSY 250 m population in
    EPSG:3879) with the dasymetric refinement: the halo of a 250 m source cell (27 cells) keeps the tiles equal to
    the box; without it the population of the tiles' edge cells is shared out wrong."""
    text = (Path(__file__).resolve().parents[1] / "pipeline" / "areas" / "helsinki-real.toml").read_text()
    path = tmp_path / "helsinki-dasymetric.toml"
    path.write_text(text.replace("../../../shared/data", str(real_data)) + "\n[population]\ndasymetric = true\n")
    area = bvlos.read_area(path)
    whole = layer_arrays(bvlos.build_area_layers(area))
    tiled = bvlos.build_layers_tiled(area, 60)
    assert tiled.halo == 27 and tiled.tiling.shape == (3, 2)
    got = _assembled(tiled)
    for stem, values in whole.items():
        assert np.array_equal(got[stem], values, equal_nan=True), stem
    cut = _assembled(bvlos.build_layers_tiled(area, 60, halo_cells=0))
    assert not np.array_equal(cut["population"], whole["population"])


def test_a_window_of_a_region_is_written_in_the_regions_tiles(tmp_path: Path) -> None:
    """A plan made on a window of a larger grid (a corridor of a region) writes the region's tiles it meets, named
    as the region's, and VRTs over the region that read the window's layers at its cells and the fill elsewhere."""
    area = _area(tmp_path / "area", PHYSICAL)
    built = bvlos.build_area_layers(area)
    xmin, ymin, xmax, ymax = area.grid.bounds
    region = Grid(crs=area.grid.crs, bounds=(xmin - 100, ymin - 30, xmax + 30, ymax + 50), cell_size=10.0,
                  levels=area.grid.levels)  # fmt: skip
    tiling = Tiling(region, 7)  # 28 × 33 cells, the window at rows 5..24, columns 10..29
    bvlos.write_outputs(built, tmp_path / "whole", tile_cells=0)
    bvlos.write_outputs(built, tmp_path / "region", tile_cells=tiling)
    for stem in ("coverage", "rsrp", "free", "obstacles"):
        window, _ = _read(tmp_path / "whole" / "layers" / f"{stem}.tif")
        vrt, meta = _read(tmp_path / "region" / "layers" / f"{stem}.vrt")
        assert vrt.shape[1:] == (28, 33)
        assert np.array_equal(vrt[:, 5:25, 10:30], window, equal_nan=True), stem
        outside = np.ones((28, 33), bool)
        outside[5:25, 10:30] = False
        fill = vrt[:, outside]
        assert np.isnan(fill).all() if stem == "rsrp" else not fill.any(), stem
    manifest = json.loads((tmp_path / "region" / "manifest.json").read_text())
    # the window's cells meet tile rows 0..3 and tile columns 1..4 of the region's 4 × 5 tiles; r3_c4 holds only
    # the window's cells (18..19, 16..19), in the no-fly zone: blocked, no coverage, not written but for nofly
    meets = [f"r{i}_c{j}" for i in range(4) for j in range(1, 5)]
    written = manifest["tiles"]["written"]
    assert manifest["tiles"]["shape"] == [4, 5] and written["coverage"] == written["free"] == meets[:-1]
    assert written["nofly"] == ["r2_c3", "r2_c4", "r3_c3", "r3_c4"]


def test_a_tiling_the_grid_is_not_a_window_of_is_refused(tmp_path: Path) -> None:
    area = _area(tmp_path / "area", "")
    xmin, ymin, xmax, ymax = area.grid.bounds
    shifted = Grid(crs=area.grid.crs, bounds=(xmin - 5, ymin, xmax, ymax), cell_size=10.0, levels=area.grid.levels)
    with pytest.raises(ValueError, match="not on its lattice"):
        bvlos.write_outputs(bvlos.build_area_layers(area), tmp_path / "out", tile_cells=Tiling(shifted, 7))
