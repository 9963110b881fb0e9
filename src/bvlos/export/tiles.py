"""Layers written tile by tile: one Cloud-Optimised GeoTIFF per tile of a [`Tiling`][bvlos.tiling.Tiling] and a GDAL
VRT over them, which QGIS (and rasterio, and every GDAL reader) opens as one raster of the box.

Layout, for each layer ``<stem>`` (``coverage``, ``free``, ...)::

    layers/<stem>/<tile>.tif   the tile's cells of the layer (tile = Tiling.name, ``r03_c12``), a COG
    layers/<stem>.vrt          the box: every tile's file placed at its cells (a VRTDataset of SimpleSources)

Each tile's file has the same bands, data type, nodata, band descriptions, units and tags as the single GeoTIFF
[`bvlos.export.geotiff.write_layer`][bvlos.export.geotiff.write_layer] writes for the box, and the VRT repeats them
(``<Description>``, ``<UnitType>``, ``<NoDataValue>``, ``<Metadata>`` of the dataset and of each band), so a reader sees
the same raster whichever it opens.

A tile of a layer is **not written** when every one of its values is the layer's fill: its nodata (NaN for ``sinr``
and ``rsrp``) when it has one, else 0 (no obstacle, no resident, not no-fly, blocked, no tower). A VRT reads its fill
value where no source lies, so the VRT reads exactly the box's layer there too; a corridor of a region plan (the
cubes outside its tiles blocked, no coverage there) writes only the tiles it holds.
[`TiledLayerWriter.record`][bvlos.export.tiles.TiledLayerWriter.record] says which tiles each layer has (the
manifest's ``tiles``).

rasterio has no VRT writer and the GDAL Python bindings are not a dependency: the XML is written here, in the form
``gdalbuildvrt`` writes (GDAL's VRT format, https://gdal.org/drivers/raster/vrt.html), with paths relative to the VRT.
"""

from __future__ import annotations

import math
import xml.etree.ElementTree as ET
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from bvlos.export.geotiff import write_layer
from bvlos.grid import Grid
from bvlos.tiling import Tiling, Window

#: A box of more than this many ground cells (m·n) has its layers written tiled by
#: [`bvlos.write_outputs`][bvlos.export.outputs.write_outputs] (about 2000 × 2000 cells: 20 × 20 km at 10 m).
TILED_MIN_CELLS = 4_000_000
#: The side of a tile, cells, when the layers are tiled without ``tile_cells`` (two 512-cell COG blocks).
DEFAULT_TILE_CELLS = 1024

#: numpy dtype name -> GDAL data type name (the types the layers are written in).
GDAL_TYPES = {
    "uint8": "Byte", "int8": "Int8", "uint16": "UInt16", "int16": "Int16", "uint32": "UInt32", "int32": "Int32",
    "float32": "Float32", "float64": "Float64",
}  # fmt: skip


@dataclass(frozen=True)
class LayerMeta:
    """How one layer is described, the same in every tile and in the VRT (the arguments of
    [`write_layer`][bvlos.export.geotiff.write_layer])."""

    descriptions: Sequence[str]
    units: str
    tags: Mapping[str, str]
    band_tags: Sequence[Mapping[str, str]] | None = None
    resampling: str = "nearest"
    nodata: float | None = None


def tile_is_empty(values: NDArray[Any], nodata: float | None) -> bool:
    """Whether every value of ``values`` is the fill a VRT reads where it has no source: ``nodata`` (NaN matches
    NaN), else 0 (module docstring)."""
    if nodata is None:
        return not np.any(values)
    if isinstance(nodata, float) and math.isnan(nodata):
        return bool(np.isnan(values).all())
    return bool((values == nodata).all())


def _num(value: float) -> str:
    return "nan" if math.isnan(value) else repr(float(value))


def _metadata(tags: Mapping[str, str]) -> ET.Element:
    md = ET.Element("Metadata")
    for key, value in tags.items():
        item = ET.SubElement(md, "MDI", key=str(key))
        item.text = str(value)
    return md


def vrt_xml(
    grid: Grid,
    sources: Sequence[tuple[str, Window]],
    *,
    count: int,
    dtype: str,
    meta: LayerMeta,
    block: int = 512,
) -> str:
    """The text of a VRT of ``grid`` (its CRS, transform and size) over ``sources``.

    Parameters
    ----------
    grid
        the box.
    sources
        (path relative to the VRT, POSIX; the window of box cells it covers) of each tile file: band b of the VRT
        reads band b of each.
    count, dtype
        bands and numpy dtype name of every source.
    meta
        descriptions (one per band), unit, tags, band tags and nodata.
    block
        the sources' block size (their ``SourceProperties``: GDAL reads them without opening every file first).
    """
    root = ET.Element("VRTDataset", rasterXSize=str(grid.width), rasterYSize=str(grid.height))
    srs = ET.SubElement(root, "SRS", dataAxisToSRSAxisMapping="1,2")
    srs.text = grid.crs.to_wkt()
    t = grid.transform
    ET.SubElement(root, "GeoTransform").text = ", ".join(repr(float(v)) for v in (t.c, t.a, t.b, t.f, t.d, t.e))
    root.append(_metadata({**meta.tags, "AREA_OR_POINT": "Area"}))  # as a GeoTIFF's: values of cell areas
    gdal_type = GDAL_TYPES[dtype]
    for b in range(1, count + 1):
        band = ET.SubElement(root, "VRTRasterBand", dataType=gdal_type, band=str(b))
        if meta.band_tags is not None:
            band.append(_metadata(meta.band_tags[b - 1]))
        ET.SubElement(band, "Description").text = meta.descriptions[b - 1]
        if meta.nodata is not None:
            ET.SubElement(band, "NoDataValue").text = _num(meta.nodata)
        ET.SubElement(band, "UnitType").text = meta.units
        for path, win in sources:
            rows, cols = win.shape
            src = ET.SubElement(band, "SimpleSource")
            ET.SubElement(src, "SourceFilename", relativeToVRT="1").text = path
            ET.SubElement(src, "SourceBand").text = str(b)
            ET.SubElement(
                src, "SourceProperties", RasterXSize=str(cols), RasterYSize=str(rows), DataType=gdal_type,
                BlockXSize=str(min(block, cols)), BlockYSize=str(min(block, rows)),
            )  # fmt: skip
            ET.SubElement(src, "SrcRect", xOff="0", yOff="0", xSize=str(cols), ySize=str(rows))
            ET.SubElement(src, "DstRect", xOff=str(win.col0), yOff=str(win.row0), xSize=str(cols), ySize=str(rows))
    ET.indent(root, space="  ")
    return ET.tostring(root, encoding="unicode") + "\n"


def window_in(outer: Grid, inner: Grid) -> Window:
    """The cells of ``outer`` that ``inner`` covers: ``inner`` must lie on ``outer``'s cell lattice (same CRS, cell
    size and levels, its corners on cell corners) and within it, as a [`Tiling.window`][bvlos.tiling.Tiling.window]
    does (a region's tiles and the window a corridor plan was made on).

    Raises
    ------
    ValueError
        ``inner`` is not such a window of ``outer``.
    """
    ell = outer.cell_size
    if not (inner.crs == outer.crs and inner.cell_size == ell and inner.levels == outer.levels):
        raise ValueError("the grid is not on the tiling's lattice: another CRS, cell size or levels")
    col = (inner.bounds[0] - outer.bounds[0]) / ell
    row = (outer.bounds[3] - inner.bounds[3]) / ell
    col0, row0 = round(col), round(row)
    if abs(col - col0) > 1e-6 or abs(row - row0) > 1e-6:
        raise ValueError(f"the grid's corner is {col:g}, {row:g} cells from the tiling's: not on its lattice")
    win = Window(row0, row0 + inner.height, col0, col0 + inner.width)
    if win.row0 < 0 or win.col0 < 0 or win.row1 > outer.height or win.col1 > outer.width:
        raise ValueError(f"the grid's cells {win} are not all within the tiling's {outer.height} × {outer.width}")
    return win


def fill_value(dtype: np.dtype[Any], nodata: float | None) -> Any:
    """What a VRT reads where it has no source ([`tile_is_empty`][bvlos.export.tiles.tile_is_empty]): ``nodata``,
    else 0, in ``dtype``."""
    return np.zeros((), dtype)[()] if nodata is None else np.asarray(nodata, dtype=dtype)[()]


@dataclass
class _Layer:
    meta: LayerMeta
    count: int
    dtype: str
    tiles: list[tuple[str, Window]] = field(default_factory=list)


class TiledLayerWriter:
    """Writes layers tile by tile into ``folder`` (``<folder>/<stem>/<tile>.tif``), then their VRTs
    (``<folder>/<stem>.vrt``): call [`add`][bvlos.export.tiles.TiledLayerWriter.add] once per tile and layer, in any
    order, then [`finish`][bvlos.export.tiles.TiledLayerWriter.finish]. Only the tile being written is held.

    Parameters
    ----------
    folder
        the ``layers/`` folder of a run.
    tiling
        the box and its tiles.
    """

    def __init__(self, folder: Path, tiling: Tiling) -> None:
        self.folder = folder
        self.tiling = tiling
        self._layers: dict[str, _Layer] = {}
        folder.mkdir(parents=True, exist_ok=True)

    def add(self, stem: str, i: int, j: int, values: NDArray[Any], meta: LayerMeta) -> Path | None:
        """Write tile (i, j) of layer ``stem``: ``values`` (m_t, n_t) or (bands, m_t, n_t), the tile's cells
        ([`Tiling.cells`][bvlos.tiling.Tiling.cells]); the file written, or None when the tile is all fill
        ([`tile_is_empty`][bvlos.export.tiles.tile_is_empty]) and left out.

        Raises
        ------
        ValueError
            the array is not of the tile's shape, or its bands or data type differ from the layer's other tiles.
        """
        win = self.tiling.cells(i, j)
        arr = values[None] if values.ndim == 2 else values
        layer = self._layers.setdefault(stem, _Layer(meta, arr.shape[0], arr.dtype.name))
        if (arr.shape[0], arr.dtype.name) != (layer.count, layer.dtype):
            raise ValueError(f"tile ({i}, {j}) of {stem}: {arr.shape[0]} {arr.dtype.name} band(s), the layer has "
                             f"{layer.count} {layer.dtype}")  # fmt: skip
        if tile_is_empty(arr, meta.nodata):
            return None
        name = self.tiling.name(i, j)
        path = self.folder / stem / f"{name}.tif"
        path.parent.mkdir(exist_ok=True)
        write_layer(
            path, values, self.tiling.window(win), nodata=meta.nodata, descriptions=meta.descriptions,
            units=meta.units, tags=meta.tags, band_tags=meta.band_tags, resampling=meta.resampling, cog_min_side=0,
        )  # fmt: skip
        layer.tiles.append((f"{stem}/{name}.tif", win))
        return path

    def add_window(self, stem: str, values: NDArray[Any], win: Window, meta: LayerMeta) -> list[Path]:
        """Write every tile that meets the window ``win`` (cells of the tiling's grid) of layer ``stem``, ``values``
        being (…, rows, columns) over ``win``; a tile's cells outside ``win`` get the fill
        ([`fill_value`][bvlos.export.tiles.fill_value]). The files written."""
        written = []
        s = self.tiling.size
        for i in range(win.row0 // s, (win.row1 - 1) // s + 1):
            for j in range(win.col0 // s, (win.col1 - 1) // s + 1):
                cells = self.tiling.cells(i, j)
                meet = Window(max(cells.row0, win.row0), min(cells.row1, win.row1), max(cells.col0, win.col0),
                              min(cells.col1, win.col1))  # fmt: skip
                rows, cols = meet.within(win)
                if meet == cells:
                    tile = values[..., rows, cols]
                else:
                    tile = np.full(values.shape[:-2] + cells.shape, fill_value(values.dtype, meta.nodata), values.dtype)
                    tile[(..., *meet.within(cells))] = values[..., rows, cols]
                path = self.add(stem, i, j, tile, meta)
                written += [path] if path is not None else []
        return written

    def finish(self) -> list[Path]:
        """Write ``<stem>.vrt`` of every layer added (its tiles in raster order); the VRTs written."""
        written = []
        for stem, layer in self._layers.items():
            tiles = sorted(layer.tiles, key=lambda t: (t[1].row0, t[1].col0))
            text = vrt_xml(self.tiling.grid, tiles, count=layer.count, dtype=layer.dtype, meta=layer.meta)
            path = self.folder / f"{stem}.vrt"
            path.write_text(text, encoding="utf-8")
            written.append(path)
        return written

    def record(self) -> dict[str, Any]:
        """The manifest's ``tiles``: ``tile_cells`` (the side), ``shape`` (tile rows, tile columns) and ``written``
        (per layer, the names of the tiles written, sorted; a tile absent is all fill)."""
        rows, cols = self.tiling.shape
        return {
            "tile_cells": self.tiling.size,
            "shape": [rows, cols],
            "written": {stem: sorted(Path(p).stem for p, _ in layer.tiles) for stem, layer in self._layers.items()},
        }
