"""PNG pictures of a run: an overview map of the area and an altitude / link profile per route (matplotlib, Agg).

``overview.png``
    the box in its projected CRS (km): obstacle heights as a grey hillshade, residents per cell in purple,
    no-fly cells in red with the zones as used hatched, towers as triangles by radio, and every flown route
    coloured cube by cube by the link reliability L of its serving tower, with its start (numbered
    circle), goal (square) and handovers (yellow diamonds); the legend gives each route's status and
    flown dependability, and with ``[risk]`` its iGRC and expected fatalities and the budget
    ([`budget_text`][bvlos.export.maps.budget_text]).
``profiles/<mission>.png``
    against the distance along the route in plan view (from the start of the line, the take-off point when there is
    one; a vertical take-off or landing is drawn vertical):
    the altitude of the line and the obstacle tops below it (with the minimum altitude and the ceiling),
    L of the serving tower (0 to 1), the ground risk 1 − P_GS of each cube (a probability, log scale; a note when
    nobody lives under the route; with ``[risk]`` the fatality rate per flight hour of each cube with the budget as
    a dashed line), and the serving tower; handovers as dashed lines. Under a model that gives the SINR
    (``[link] model = "3gpp"``) a panel between the link and the risk shows the median SINR of the serving tower in
    each cube (dB), its threshold as a dashed line (labelled
    [`SINR_THRESHOLD_LABEL`][bvlos.export.maps.SINR_THRESHOLD_LABEL]) and the route's lowest and 5th-percentile
    SINR and expected seconds below the threshold in its legend.

With terrain ([`Layers.terrain`][bvlos.ingest.layers.Layers]), heights are metres AMSL (EGM96): the overview has a
hillshade of the DEM surface under its layers ([`hillshade`][bvlos.export.maps.hillshade], from the north-west, 45°
high), and the altitude panel of a profile draws the DEM surface along the line, the highest ground of each cell
under it (the ground the levels stand on, a step line), the obstacles standing on that ground, the minimum altitude
and the ceiling above it, and the flown altitude AMSL ([`profile_ground`][bvlos.export.maps.profile_ground]). Every
picture then carries the DEM's credit line ([`bvlos.export.attribution`][bvlos.export.attribution]). Over flat
ground the pictures are those of before terrain.

The overview's rasters are drawn at the map's own resolution: a box of more cells than the map has pixels is shown
in blocks of k × k cells ([`display_block`][bvlos.export.maps.display_block]), each block its highest obstacle, its
densest cell, and red when any of its cells is no-fly ([`block_reduce`][bvlos.export.maps.block_reduce]), so that
no building or zone is lost between two pixels, and a region's window is drawn in a fraction of the time.

Figures are built on `matplotlib.figure.Figure` with the Agg canvas (no display, no pyplot state)
and saved without a ``Software`` or date entry, so the same run gives the same bytes.
"""

from __future__ import annotations

import datetime as dt
import math
import textwrap
from collections.abc import Sequence
from dataclasses import dataclass, replace
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np
from numpy.typing import NDArray

from bvlos.config.risk import RiskSettings
from bvlos.export.styles import MISSION_COLOURS, radio_colour
from bvlos.export.summary import probability_text
from bvlos.export.vectors import RouteLegs
from bvlos.grid import Grid
from bvlos.ingest.terrain import Terrain
from bvlos.plan.flight import FlownLine
from bvlos.plan.legs import CubeProfile
from bvlos.plan.results import MissionResult

if TYPE_CHECKING:
    from matplotlib.axes import Axes
    from matplotlib.figure import Figure

#: Resolution of the saved PNGs, dots per inch.
DPI = 110
#: Width of the map in the overview, inches (the height follows the box, up to MAP_MAX_HEIGHT_IN).
MAP_WIDTH_IN = 5.2
MAP_MAX_HEIGHT_IN = 8.0
#: Residents per cell below the densest cell's / this are not drawn.
POPULATION_RANGE = 300.0

#: Opacity of the grey hillshade of the terrain over the overview's obstacles (under its other layers).
HILLSHADE_ALPHA = 0.45

_LINK_CMAP = "RdYlGn"
_HANDOVER = "#ffd92f"
#: The colour and legend label of the timed zones on the overview (the QGIS style's, ``ZONE_APPLIES``).
TIMED_ZONE_COLOUR = "#ff7f00"
TIMED_ZONE_LABEL = "timed zone (active at times)"
TIMED_HATCH = "\\\\\\"


def _new_figure(width: float, height: float) -> Figure:
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    fig = Figure(figsize=(width, height), dpi=DPI)
    FigureCanvasAgg(fig)
    return fig


def save_png(fig: Figure, path: Path, credits: str = "") -> None:
    """Save ``fig`` as a PNG with no Software / date metadata (the same figure gives the same bytes); ``credits``
    (the data's credits, as drawn on it) in its ``Copyright`` text chunk, when given."""
    path.parent.mkdir(parents=True, exist_ok=True)
    metadata: dict[str, str | None] = {"Software": None}
    if credits:
        metadata["Copyright"] = credits
    fig.savefig(path, format="png", dpi=DPI, metadata=metadata)


def line_at(points: NDArray[np.float64], distance: NDArray[np.float64]) -> NDArray[np.float64]:
    """float64 (k, 3): the points of a polyline (float (j, 3), metres) at 3D ``distance`` from its start."""
    p = np.asarray(points, dtype=float)
    seg = np.linalg.norm(np.diff(p, axis=0), axis=1)
    cum = np.concatenate([[0.0], np.cumsum(seg)])
    d = np.clip(np.asarray(distance, dtype=float), 0.0, cum[-1])
    return np.column_stack([np.interp(d, cum, p[:, i]) for i in range(3)])


def _along(line: FlownLine, step_m: float) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """Distances flown every ``step_m`` metres and at each point (float64 (j,), sorted, unique) and the line's
    points there (float64 (j, 3))."""
    cum = np.concatenate([[0.0], np.cumsum(line.leg_lengths())])
    d = np.unique(np.concatenate([np.arange(0.0, line.length_m, step_m), cum]))
    return d, line_at(line.points, d)


def _cell_values(grid: Grid, xyz: NDArray[np.float64], *arrays: NDArray[np.float64]) -> list[NDArray[np.float64]]:
    """The value of each (m, n) array in the ground cell under each point (0 outside the box)."""
    col, row = grid.cell_of(xyz[:, 0], xyz[:, 1])
    inside = grid.contains(col, row)
    out = []
    for values in arrays:
        v = np.zeros(len(xyz))
        v[inside] = np.asarray(values, dtype=float)[row[inside], col[inside]]
        out.append(v)
    return out


def obstacle_tops(
    line: FlownLine, obstacles: NDArray[np.float64], grid: Grid, step_m: float
) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """Distances flown (every ``step_m`` metres and at each point) and the obstacle top (m) of the ground
    cell below the line there (0 outside the box)."""
    d, xyz = _along(line, step_m)
    (tops,) = _cell_values(grid, xyz, obstacles)
    return d, tops


@dataclass(frozen=True)
class ProfileGround:
    """What the altitude panel of a profile draws, in metres AMSL (EGM96) with terrain, above ground without.

    Attributes
    ----------
    distance_m
        float64 (j,): distances flown (3D, from the start of the line) of the cell samples: every ℓ/4 and at
        each point of the line.
    ground_m
        float64 (j,): the ground the levels of the cell under the line stand on there (``terrain.high``; 0 over
        flat ground and outside the box).
    tops_m
        float64 (j,): the obstacle top of that cell, metres above its ground (0: none).
    surface_distance_m
        float64 (i,): distances flown of the DEM samples (about half the DEM's node spacing apart, and at each
        point); empty over flat ground.
    surface_m
        float64 (i,): the DEM surface there ([`Terrain.ground_at`][bvlos.ingest.terrain.Terrain], bilinear), NaN
        where no DEM covers it.
    altitude_m
        float64 (k,): the altitude of each point of the line (``line.amsl`` with terrain).
    """

    distance_m: NDArray[np.float64]
    ground_m: NDArray[np.float64]
    tops_m: NDArray[np.float64]
    surface_distance_m: NDArray[np.float64]
    surface_m: NDArray[np.float64]
    altitude_m: NDArray[np.float64]


#: At most this many DEM samples along a profile (a longer route is sampled more coarsely).
MAX_SURFACE_SAMPLES = 20_000


def profile_ground(
    line: FlownLine, grid: Grid, obstacles: NDArray[np.float64], terrain: Terrain | None = None
) -> ProfileGround:
    """The ground, obstacles and altitudes along ``line`` that [`profile_figure`][bvlos.export.maps.profile_figure]
    draws ([`ProfileGround`][bvlos.export.maps.ProfileGround]).

    Parameters
    ----------
    line
        the flown line (``x, y`` in the grid's CRS, altitudes above ground; ``ground_amsl`` with terrain).
    grid
        the box.
    obstacles
        float (m, n): obstacle tops, metres above the ground of each cell.
    terrain
        the ground under the box, or None (flat: every height is above ground). A line without ``ground_amsl``
        over terrain is taken to fly above the highest ground of the cell under each point.

    Notes
    -----
    Cost: ``line.length_m / (ℓ/4)`` cell samples and at most
    [`MAX_SURFACE_SAMPLES`][bvlos.export.maps.MAX_SURFACE_SAMPLES] DEM samples (one datum-free bilinear
    interpolation each, after one CRS transformation per DEM).
    """
    d, xyz = _along(line, grid.cell_size / 4)
    if terrain is None:
        (tops,) = _cell_values(grid, xyz, obstacles)
        empty = np.zeros(0)
        return ProfileGround(d, np.zeros(d.size), tops, empty, empty, line.points[:, 2].astype(float))
    tops, ground = _cell_values(grid, xyz, obstacles, terrain.high)
    amsl = line.amsl
    if amsl is None:
        (under,) = _cell_values(grid, line.points, terrain.high)
        amsl = line.points[:, 2] + under
    resolution = terrain.resolution_m
    if math.isfinite(resolution):
        step = max(resolution / 2, line.length_m / MAX_SURFACE_SAMPLES)
        d_surface, xyz_surface = _along(line, step)
        surface = terrain.ground_at(xyz_surface[:, 0], xyz_surface[:, 1], grid.crs)
    else:
        d_surface, surface = np.zeros(0), np.zeros(0)
    return ProfileGround(d, ground, tops, d_surface, surface, np.asarray(amsl, dtype=float))


def hillshade(
    elevation: NDArray[np.floating],
    cell_size: float,
    *,
    azimuth_deg: float = 315.0,
    altitude_deg: float = 45.0,
) -> NDArray[np.float64]:
    """The standard hillshade of a surface: the cosine of the angle between its normal and the sun, clipped at 0.

    Parameters
    ----------
    elevation
        float (m, n): heights, metres, on square cells of ``cell_size`` metres, row 0 the north row.
    cell_size
        the cells' side, metres.
    azimuth_deg, altitude_deg
        where the light comes from: clockwise from north, and above the horizon (315°, 45°: the north-west,
        the cartographers' convention).

    Returns
    -------
    float64 (m, n) in [0, 1]
        ``(sin a - p·sin A·cos a - q·cos A·cos a) / sqrt(1 + p² + q²)`` with ``p``, ``q`` the slopes towards
        the east and the north (central differences inside, one-sided at the edges), ``A`` the azimuth and
        ``a`` the altitude: ``sin 45° ≈ 0.707`` on flat ground, 1 facing the sun, 0 in its shadow.
    """
    z = np.asarray(elevation, dtype=float)
    if min(z.shape) < 2:
        p = q = np.zeros(z.shape)
    else:
        dz_drow, dz_dcol = np.gradient(z, cell_size, cell_size)
        p, q = dz_dcol, -dz_drow  # rows run south
    az, alt = math.radians(azimuth_deg), math.radians(altitude_deg)
    lit = math.sin(alt) - p * math.sin(az) * math.cos(alt) - q * math.cos(az) * math.cos(alt)
    return np.asarray(np.clip(lit / np.sqrt(1.0 + p * p + q * q), 0.0, 1.0), dtype=np.float64)


def terrain_surface(terrain: Terrain, grid: Grid) -> NDArray[np.float64]:
    """float64 (m, n): the DEM surface at each cell centre, metres AMSL (EGM96); ``terrain.high`` where no DEM
    surface is known (a terrain without surfaces, or outside them)."""
    m, n = grid.shape
    cols, rows = np.meshgrid(np.arange(n), np.arange(m))
    x, y = grid.centre_of(cols, rows)
    surface = terrain.ground_at(x, y, grid.crs) if terrain.surfaces else np.full((m, n), np.nan)
    return np.where(np.isfinite(surface), surface, terrain.high)


def display_block(shape: tuple[int, int], pixels: tuple[float, float]) -> int:
    """The side k of the blocks of cells one map pixel shows: the largest k that leaves at least one block per pixel
    both ways (1 when the box has no more cells than the map has pixels). ``shape`` (m, n) cells, ``pixels``
    (rows, columns) of the map."""
    return max(1, min(int(shape[0] // max(pixels[0], 1.0)), int(shape[1] // max(pixels[1], 1.0))))


def block_reduce(values: NDArray[Any], k: int, reduce: Any = np.max, fill: Any = 0) -> NDArray[Any]:
    """(ceil(m / k), ceil(n / k)): ``reduce`` (a numpy reduction taking ``axis``) of each k × k block of ``values``
    (m, n), from the top-left; the last blocks padded with ``fill``. ``values`` itself when k is 1."""
    if k <= 1:
        return values
    m, n = values.shape
    mb, nb = -(-m // k), -(-n // k)
    padded = np.full((mb * k, nb * k), fill, dtype=values.dtype)
    padded[:m, :n] = values
    return np.asarray(reduce(padded.reshape(mb, k, nb, k), axis=(1, 3)))


def _attribution(fig: Figure, text: str, *, top: bool = False) -> None:
    """The data's credits in small print at the right edge (bottom, or ``top``), wrapped to the figure's width."""
    if text:
        y, va = (0.995, "top") if top else (0.005, "bottom")
        fig.text(0.995, y, _wrap_credit(text, fig.get_figwidth()), fontsize=6, color="#404040", ha="right", va=va)


def _wrap_credit(text: str, width_in: float) -> str:
    """``text`` wrapped to a figure ``width_in`` inches wide, in 6 pt characters (about 19 an inch, with a margin)."""
    return textwrap.fill(text, width=max(int(width_in * 19), 40))


def _cube_paths(rl: RouteLegs) -> list[NDArray[np.float64]]:
    """(x, y) polylines of the line inside each cube of positive length (with the vertices it turns at)."""
    line, prof = rl.result.flown, rl.profile
    assert line is not None
    cum = np.concatenate([[0.0], np.cumsum(line.leg_lengths())])
    at = [np.concatenate([[a], cum[(cum > a) & (cum < b)], [b]]) for a, b in zip(prof.start_m, prof.end_m, strict=True)]
    if not at:
        return []
    points = line_at(line.points, np.concatenate(at))[:, :2]  # one interpolation for every cube's path
    return np.split(points, np.cumsum([d.size for d in at])[:-1])


def _km_formatter() -> Any:
    """Tick labels in km, as many decimals as each needs (``385.025``, ``6672.8``, ``6673``)."""
    from matplotlib.ticker import FuncFormatter

    return FuncFormatter(lambda value, _pos: f"{value / 1000:.7g}")


def _grey_relief(obstacles: NDArray[np.float64], cell_size: float) -> NDArray[np.float64]:
    """RGB (m, n, 3): the ground near white, obstacles in greys darker with height, shaded from the north-west."""
    from matplotlib.colors import LightSource

    h = np.asarray(obstacles, dtype=float)
    top = float(h.max()) if h.size and h.max() > 0 else 1.0
    shade = LightSource(azdeg=315, altdeg=45).hillshade(h, vert_exag=1.0, dx=cell_size, dy=cell_size)
    tone = np.where(h > 0, (0.82 - 0.45 * np.clip(h / top, 0, 1)) * (0.65 + 0.35 * shade), 0.97)
    return np.repeat(tone[:, :, None], 3, axis=2)


def _legend_text(rl_status: str, dependability: float, log10: float | None, risk: dict[str, Any] | None = None) -> str:
    """A route's line in the overview's legend: its status and flown dependability, and with ``[risk]`` its iGRC and
    expected fatalities."""
    if rl_status == "no_route":
        return "no route"
    text = f"{rl_status}, flown dependability {probability_text(dependability, log10)}"
    if risk and risk.get("expected_fatalities") is not None:
        cls = risk.get("igrc")
        text += f"\n   iGRC {'none' if cls is None else cls}, {risk['expected_fatalities']:.2g} expected fatalities"
    return text


def budget_text(risk: RiskSettings) -> str:
    """The ``[risk]`` budgets in words, for the overview's legend and the profiles: ``risk budget: at most 1e-06
    fatalities per flight hour over a cube, iGRC at most 4`` (``no risk budget`` without either)."""
    parts = []
    if risk.max_fatality_rate_per_hour is not None:
        parts.append(f"at most {risk.max_fatality_rate_per_hour:g} fatalities per flight hour over a cube")
    if risk.max_igrc is not None:
        parts.append(f"iGRC at most {risk.max_igrc}")
    return "risk budget: " + ", ".join(parts) if parts else "no risk budget"


def _legend_marks(terrain: bool, risk: RiskSettings | None, timed: bool = False) -> list[Any]:
    """The overview legend's entries after the routes: goal, handover, zones (and the timed ones, when there are),
    obstacles, the terrain's hillshade, and with ``[risk]`` the budget
    ([`budget_text`][bvlos.export.maps.budget_text])."""
    from matplotlib.lines import Line2D
    from matplotlib.patches import Patch

    marks: list[Any] = [
        Line2D([], [], marker="s", color="#636363", linestyle="none", markersize=7, label="goal (landing)"),
        Line2D([], [], marker="D", color=_HANDOVER, markeredgecolor="black", linestyle="none", markersize=6,
               label="handover"),
        Patch(facecolor=(0.89, 0.10, 0.11, 0.35), edgecolor="#b2182b", hatch="///", label="no-fly zone (as used)"),
        *([Patch(facecolor="none", edgecolor=TIMED_ZONE_COLOUR, hatch=TIMED_HATCH, label=TIMED_ZONE_LABEL)]
          if timed else []),
        Patch(facecolor="#8c8c8c", label="obstacles (darker = taller)"),
    ]  # fmt: skip
    if terrain:
        marks.append(Patch(facecolor="#b0b0b0", label="terrain (hillshade)"))
    if risk is not None:
        marks.append(Line2D([], [], linestyle="none", label=textwrap.fill(budget_text(risk), 44)))
    return marks


def overview_figure(
    grid: Grid,
    *,
    obstacles: NDArray[np.float64],
    nofly: NDArray[np.bool_],
    population: NDArray[np.floating],
    towers: Any,
    zones: Sequence[Any] = (),
    timed_zones: Sequence[Any] = (),
    legs: Sequence[RouteLegs] = (),
    missions: Sequence[Any] = (),
    title: str = "",
    note: str = "",
    terrain: Terrain | None = None,
    attribution: str = "",
    risk: RiskSettings | None = None,
) -> Figure:
    """The overview map (module docstring).

    Parameters
    ----------
    grid
        the box.
    obstacles
        float (m, n): obstacle tops, metres.
    nofly
        bool (m, n): cells a no-fly zone blocks at some level.
    population
        float (m, n): residents per cell.
    towers
        [`Towers`][bvlos.ingest.towers.Towers] (``col``, ``row``, ``table.radio``, ``table.tower_id``).
    zones
        shapely polygons in the grid's CRS (the zones as used), hatched.
    timed_zones
        the same for the timed zones (active only at times: not in ``nofly``), hatched in orange.
    legs
        the flown routes ([`bvlos.export.vectors.route_legs`][bvlos.export.vectors.route_legs]).
    missions
        every [`MissionResult`][bvlos.plan.results.MissionResult] (those without a flown line show their ends).
    title, note
        the title, and a line of small print under the map (sources, attribution).
    terrain
        the ground under the box: its hillshade ([`terrain_surface`][bvlos.export.maps.terrain_surface],
        [`hillshade`][bvlos.export.maps.hillshade]) is drawn in translucent grey over the obstacles, under the
        other layers; None over flat ground.
    attribution
        the terrain's credit line ([`bvlos.export.attribution`][bvlos.export.attribution]), printed at the top
        right; ``""`` for none.
    risk
        the area's ``[risk]``: the legend then gives each route's iGRC and expected fatalities, and the budget
        ([`budget_text`][bvlos.export.maps.budget_text]); None without.
    """
    from matplotlib.collections import LineCollection
    from matplotlib.colors import LogNorm, Normalize
    from matplotlib.font_manager import FontProperties
    from matplotlib.lines import Line2D
    from matplotlib.ticker import MaxNLocator, NullFormatter

    xmin, ymin, xmax, ymax = grid.raster_bounds
    aspect = (ymax - ymin) / (xmax - xmin)
    map_w = MAP_WIDTH_IN
    map_h = map_w * aspect
    if map_h > MAP_MAX_HEIGHT_IN:
        map_w, map_h = MAP_MAX_HEIGHT_IN / aspect, MAP_MAX_HEIGHT_IN
    left, right, top, bottom = 0.75, 3.1, 0.45, 1.65  # inches around the map: legend right, colour bars below
    fig_w, fig_h = left + map_w + right, top + map_h + bottom
    fig = _new_figure(fig_w, fig_h)
    ax = fig.add_axes((left / fig_w, bottom / fig_h, map_w / fig_w, map_h / fig_h))
    k = display_block(grid.shape, (map_h * DPI, map_w * DPI))  # cells a map pixel shows, each way
    rows, cols = -(-grid.height // k), -(-grid.width // k)
    extent = (xmin, xmin + cols * k * grid.cell_size, ymax - rows * k * grid.cell_size, ymax)  # whole blocks
    relief = _grey_relief(block_reduce(np.asarray(obstacles, dtype=float), k), grid.cell_size * k)
    ax.imshow(relief, extent=extent, origin="upper", interpolation="nearest")
    if terrain is not None:
        surface = block_reduce(terrain_surface(terrain, grid), k, np.nanmean, fill=np.nan)  # the padding left out
        shade = hillshade(surface, grid.cell_size * k)
        ax.imshow(shade, extent=extent, origin="upper", cmap="gray", vmin=0.0, vmax=1.0, alpha=HILLSHADE_ALPHA,
                  interpolation="bilinear")  # fmt: skip
    pop = np.ma.masked_less_equal(np.asarray(population, dtype=float), 0)
    pop_norm = None
    if pop.count():
        hi = float(pop.max())
        lo = max(float(pop.min()), hi / POPULATION_RANGE)  # sparser cells stay clear: the obstacles show
        pop_norm = LogNorm(vmin=lo, vmax=hi if hi > lo else lo * 10)
        dense = np.ma.masked_less(block_reduce(np.asarray(population, dtype=float), k), lo)  # the densest cell
        ax.imshow(
            dense, extent=extent, origin="upper", cmap="Purples", norm=pop_norm, alpha=0.45, interpolation="nearest"
        )
    if np.any(nofly):
        blocked = block_reduce(np.asarray(nofly, dtype=bool), k, np.any, fill=False)
        red = np.zeros((*blocked.shape, 4))
        red[blocked] = (0.89, 0.10, 0.11, 0.35)
        ax.imshow(red, extent=extent, origin="upper", interpolation="nearest")
    for shapes, colour, hatch in ((zones, "#b2182b", "///"), (timed_zones, TIMED_ZONE_COLOUR, TIMED_HATCH)):
        for z in shapes:
            for poly in getattr(z, "geoms", [z]):
                if poly.geom_type != "Polygon":
                    continue
                x, y = poly.exterior.xy
                ax.fill(x, y, facecolor="none", edgecolor=colour, hatch=hatch, linewidth=1.0)
    # towers in (and just around) the box
    tx, ty = grid.centre_of(towers.col, towers.row)
    near = (tx > xmin - grid.cell_size) & (tx < xmax + grid.cell_size) & (ty > ymin - grid.cell_size)
    near &= ty < ymax + grid.cell_size
    radios = towers.table["radio"].astype(str).to_numpy()
    for radio in sorted(set(radios[near])):
        sel = near & (radios == radio)
        ax.scatter(tx[sel], ty[sel], marker="^", s=42, c=radio_colour(radio), edgecolors="black", linewidths=0.6,
                   zorder=4, label=f"tower ({radio})")  # fmt: skip
    # routes
    links = np.concatenate([rl.profile.link for rl in legs]) if legs else np.zeros(0)
    lo = float(links.min()) if links.size else 0.0
    hi = float(links.max()) if links.size else 1.0
    link_norm = Normalize(vmin=lo, vmax=hi if hi > lo else lo + 1e-6)
    handles: list[Any] = []
    for i, result in enumerate(missions):
        number = i + 1
        colour = MISSION_COLOURS[i % len(MISSION_COLOURS)]
        rl = next((r for r in legs if r.result is result), None)
        if rl is not None and result.flown is not None:
            pts = result.flown.points
            ax.plot(pts[:, 0], pts[:, 1], color="black", linewidth=5.0, alpha=0.55, zorder=5, solid_capstyle="round")
            lc = LineCollection(_cube_paths(rl), cmap=_LINK_CMAP, norm=link_norm, linewidths=3.0, zorder=6)
            lc.set_array(rl.profile.link)
            ax.add_collection(lc)
            hand = [j for j in np.flatnonzero(rl.factors.handover) if j != int(np.flatnonzero(rl.factors.handover)[0])]
            if hand:
                ax.scatter(pts[hand, 0], pts[hand, 1], marker="D", s=30, c=_HANDOVER, edgecolors="black",
                           linewidths=0.7, zorder=8)  # fmt: skip
            start, goal = pts[0, :2], pts[-1, :2]
            flown = result.flown.cost
            log10 = -flown.cost / math.log(10.0) if math.isfinite(flown.cost) else None
            text = _legend_text(result.status, flown.dependability, log10, result.risk)
        else:
            start = np.array(grid.from_lonlat(result.mission.start[0], result.mission.start[1]), dtype=float)
            goal = np.array(grid.from_lonlat(result.mission.goal[0], result.mission.goal[1]), dtype=float)
            ax.plot([start[0], goal[0]], [start[1], goal[1]], color=colour, linestyle=":", linewidth=1.5, zorder=5)
            text = _legend_text(result.status, 0.0, None)
        ax.scatter([goal[0]], [goal[1]], marker="s", s=60, c=colour, edgecolors="white", linewidths=1.2, zorder=9)
        ax.scatter([start[0]], [start[1]], marker="o", s=150, c=colour, edgecolors="white", linewidths=1.2, zorder=9)
        ax.annotate(str(number), (start[0], start[1]), color="white", fontsize=7, fontweight="bold", ha="center",
                    va="center", zorder=10)  # fmt: skip
        handles.append(
            Line2D([], [], marker="o", color=colour, linestyle="none", markersize=8,
                   label=f"{number} {result.mission.name}\n   {text}")
        )  # fmt: skip
    ax.set_xlim(xmin, xmax)
    ax.set_ylim(ymin, ymax)
    ax.set_aspect("equal")
    ax.xaxis.set_major_formatter(_km_formatter())
    ax.yaxis.set_major_formatter(_km_formatter())
    crs = grid.crs.to_authority()
    crs_name = f"{crs[0]}:{crs[1]}" if crs else grid.crs.name
    ax.set_xlabel(f"easting, km ({crs_name})", fontsize=8)
    ax.set_ylabel("northing, km", fontsize=8)
    ax.tick_params(labelsize=7)
    ax.set_title(title, fontsize=10, loc="left")
    marks = _legend_marks(terrain is not None, risk, timed=len(timed_zones) > 0)
    tower_handles, _ = ax.get_legend_handles_labels()
    ax.legend(
        handles=handles + marks + tower_handles, loc="upper left", bbox_to_anchor=(1.02, 1.0), fontsize=7,
        frameon=False, borderaxespad=0.0, handletextpad=0.4, labelspacing=0.8, title="routes",
        title_fontproperties=FontProperties(size=8, weight="bold"), alignment="left",
    )  # fmt: skip
    from matplotlib.cm import ScalarMappable

    bar_w, bar_y, bar_h = map_w * 0.46, 0.8, 0.11
    cax = fig.add_axes((left / fig_w, bar_y / fig_h, bar_w / fig_w, bar_h / fig_h))
    cb = fig.colorbar(ScalarMappable(norm=link_norm, cmap=_LINK_CMAP), cax=cax, orientation="horizontal")
    cb.set_label("link reliability L of the serving tower, per cube", fontsize=7)
    cb.ax.xaxis.set_major_locator(MaxNLocator(5))
    cb.ax.tick_params(labelsize=6)
    if pop_norm is not None:
        pax = fig.add_axes(((left + map_w - bar_w) / fig_w, bar_y / fig_h, bar_w / fig_w, bar_h / fig_h))
        pb = fig.colorbar(ScalarMappable(norm=pop_norm, cmap="Purples"), cax=pax, orientation="horizontal")
        pb.set_label("residents per cell", fontsize=7)
        pb.ax.tick_params(labelsize=6, which="both")
        pb.ax.xaxis.set_minor_formatter(NullFormatter())
    if note:
        text = textwrap.fill(note, width=int((fig_w - left - 0.2) * 20))
        fig.text(left / fig_w, 0.06 / fig_h, text, fontsize=6, color="#404040", ha="left", va="bottom")
    _attribution(fig, attribution, top=True)
    return fig


def _steps(ax: Axes, edges: NDArray[np.float64], values: NDArray[np.float64], **kwargs: Any) -> None:
    """Draw ``values`` (k,) as a step line over ``edges`` (k + 1,): level across each step, vertical between
    steps, broken at a NaN. One line of 2k points: a ``stairs`` patch of a long route has matplotlib compute its
    limits one segment at a time."""
    if values.size:
        x = np.repeat(np.asarray(edges, dtype=float), 2)[1:-1]
        y = np.repeat(np.asarray(values, dtype=float), 2)
        ax.plot(x, y, **kwargs)


def _flat_altitudes(ax: Axes, line: FlownLine, grid: Grid, ground: ProfileGround, min_altitude_m: float) -> None:
    """The altitude panel over flat ground: metres above ground."""
    cum = plan_distance(line)
    ax.fill_between(
        ground.distance_m, 0, ground.tops_m, step="mid", color="#8c8c8c", alpha=0.8, linewidth=0,
        label="obstacle tops below",
    )  # fmt: skip
    ax.plot(cum, line.points[:, 2], color="#08519c", linewidth=1.8, label="flown altitude")
    wp = line.waypoint
    ax.plot(cum[wp], line.points[wp, 2], "o", color="#08519c", markersize=3, label="waypoints")
    ceiling = grid.levels * grid.cell_size
    ax.axhline(ceiling, color="#e31a1c", linestyle=":", linewidth=1, label=f"ceiling {ceiling:g} m")
    if min_altitude_m > 0:
        ax.axhline(min_altitude_m, color="#ff7f00", linestyle=":", linewidth=1,
                   label=f"minimum altitude {min_altitude_m:g} m")  # fmt: skip
    ax.set_ylim(0, ceiling * 1.32)
    ax.set_ylabel("metres above ground", fontsize=8)
    ax.legend(fontsize=7, loc="upper center", ncol=5, frameon=False, handlelength=1.6, columnspacing=1.2)


#: The profile's x axis, the risk panel's label (the unit: a probability per cube) and its note without residents.
X_LABEL = "distance along the route in plan view, m (from the start of the line; vertical legs are vertical)"
RISK_LABEL = "ground risk per\ncube, 1 − P_GS\n(probability)"
NOBODY_NOTE = "nobody under the route: ground risk 0 in every cube"

#: Labels of the terrain profile's curves (tests find the curves by them).
SURFACE_LABEL = "terrain (DEM)"
GROUND_LABEL = "highest ground per cell"


def _terrain_altitudes(ax: Axes, line: FlownLine, grid: Grid, ground: ProfileGround, min_altitude_m: float) -> None:
    """The altitude panel over terrain: metres AMSL (EGM96), the terrain and the obstacles standing on it."""
    cum = plan_distance(line)
    d, base = ground.distance_m, ground.ground_m
    ceiling = grid.levels * grid.cell_size
    surface = ground.surface_m[np.isfinite(ground.surface_m)]
    lo = min(float(base.min()), float(surface.min()) if surface.size else math.inf)
    hi = max(float((base + ceiling).max()), float(ground.altitude_m.max()), float((base + ground.tops_m).max()))
    span = max(hi - lo, ceiling)
    bottom = lo - 0.08 * span
    if ground.surface_m.size:
        ax.fill_between(ground.surface_distance_m, bottom, ground.surface_m, color="#e3d3b5", linewidth=0)
        ax.plot(ground.surface_distance_m, ground.surface_m, color="#a0784a", linewidth=0.9, label=SURFACE_LABEL)
    else:
        ax.fill_between(d, bottom, base, step="mid", color="#e3d3b5", linewidth=0)
    ax.fill_between(
        d, base, base + ground.tops_m, step="mid", color="#8c8c8c", alpha=0.8, linewidth=0,
        label="obstacle tops below",
    )  # fmt: skip
    ax.step(d, base, where="mid", color="#5a3d1e", linewidth=1.0, label=GROUND_LABEL)
    ax.plot(cum, ground.altitude_m, color="#08519c", linewidth=1.8, label="flown altitude")
    wp = line.waypoint
    ax.plot(cum[wp], ground.altitude_m[wp], "o", color="#08519c", markersize=3, label="waypoints")
    ax.step(d, base + ceiling, where="mid", color="#e31a1c", linestyle=":", linewidth=1,
            label=f"ceiling {ceiling:g} m above ground")  # fmt: skip
    if min_altitude_m > 0:
        ax.step(d, base + min_altitude_m, where="mid", color="#ff7f00", linestyle=":", linewidth=1,
                label=f"minimum altitude {min_altitude_m:g} m above ground")  # fmt: skip
    ax.set_ylim(bottom, hi + 0.45 * span)
    ax.set_ylabel("metres AMSL (EGM96)", fontsize=8)
    ax.legend(fontsize=7, loc="upper center", ncol=4, frameon=False, handlelength=1.6, columnspacing=1.2)


#: The label of a profile's time axis (the planned clock time, in the departure's offset).
TIME_LABEL = "planned time"


def _time_ticks(cum: NDArray[np.float64], times: NDArray[np.float64]) -> NDArray[np.float64]:
    """Round clock seconds along the line for the time axis, at least 8 % of its plan length apart (a vertical
    take-off or landing takes time at no distance)."""
    total = float(times[-1])
    step = next((s for s in (10, 15, 30, 60, 120, 300, 600, 900, 1800, 3600) if total / s <= 8), 7200)
    out: list[float] = []
    for t in np.arange(0.0, total + 1e-9, step):
        d = float(np.interp(t, times, cum))
        if not out or d - float(np.interp(out[-1], times, cum)) >= 0.08 * max(float(cum[-1]), 1.0):
            out.append(float(t))
    return np.asarray(out)


def _time_marks(ax_alt: Any, axes: Any, cum: NDArray[np.float64], result: MissionResult) -> None:
    """The planned clock time on the top of the altitude panel (in the departure's offset), and each timed zone the
    line crosses while inactive as a shaded span (the passes of one zone on consecutive legs joined), labelled with
    the zone and its next activation."""
    departure, times = result.departure, np.asarray(result.time_s, dtype=float)
    assert departure is not None
    if len(times) != len(cum) or len(times) < 2:
        return
    top = ax_alt.twiny()
    top.set_xlim(ax_alt.get_xlim())
    ticks = _time_ticks(cum, times)
    top.set_xticks(np.interp(ticks, times, cum))
    top.set_xticklabels([(departure + dt.timedelta(seconds=float(t))).strftime("%H:%M:%S") for t in ticks])
    top.tick_params(labelsize=6)
    offset = departure.strftime("%z")
    top.set_xlabel(f"{TIME_LABEL} (UTC{offset[:3]}:{offset[3:]}), departure {departure:%Y-%m-%d %H:%M:%S}",
                   fontsize=7)  # fmt: skip
    spans: list[list[Any]] = []  # [zone, t_in, t_out, next activation, previous end]
    for p in result.zone_passes:
        if spans and spans[-1][0] == p.subject and p.t_in_s <= spans[-1][2] + 1e-6:
            spans[-1][2], spans[-1][3] = max(spans[-1][2], p.t_out_s), p.next_activation_s
        else:
            spans.append([p.subject, p.t_in_s, p.t_out_s, p.next_activation_s, p.previous_end_s])
    for zone, t_in, t_out, nxt, before in spans:
        a, b = float(np.interp(t_in, times, cum)), float(np.interp(t_out, times, cum))
        for ax in axes:
            ax.axvspan(a, b, color="#fdae61", alpha=0.25, linewidth=0)
        when = "" if before is None else f", closed at {departure + dt.timedelta(seconds=float(before)):%H:%M:%S}"
        if nxt is not None:
            when += f", active from {departure + dt.timedelta(seconds=float(nxt)):%H:%M:%S}"
        ax_alt.annotate(f"{zone}: inactive{when}", ((a + b) / 2, 0.04), xycoords=("data", "axes fraction"),
                        ha="center", va="bottom", fontsize=6, color="#a6611a",
                        bbox={"boxstyle": "round,pad=0.2", "fc": "white", "ec": "none", "alpha": 0.8})  # fmt: skip


def plan_distance(line: FlownLine, distance_m: NDArray[np.float64] | None = None) -> NDArray[np.float64]:
    """The distance along the line in plan view (metres, horizontal) of each point (``distance_m`` None) or of each
    3D distance flown ``distance_m``: the x axis of a profile, on which a vertical take-off is vertical."""
    xy = np.asarray(line.points, dtype=float)
    cum2 = np.concatenate([[0.0], np.cumsum(np.hypot(*np.diff(xy[:, :2], axis=0).T))])
    if distance_m is None:
        return cum2
    cum3 = np.concatenate([[0.0], np.cumsum(line.leg_lengths())])
    return np.interp(np.asarray(distance_m, dtype=float), cum3, cum2)


def profile_figure(
    rl: RouteLegs,
    grid: Grid,
    obstacles: NDArray[np.float64],
    tower_ids: NDArray[np.int64],
    *,
    min_altitude_m: float = 0.0,
    flight_time_s: float | None = None,
    terrain: Terrain | None = None,
    attribution: str = "",
    rate: NDArray[np.float64] | None = None,
    risk: RiskSettings | None = None,
    sinr_threshold_db: NDArray[np.float64] | None = None,
) -> Figure:
    """The profile of one flown route (module docstring).

    Parameters
    ----------
    rl
        the route explained cube by cube ([`route_legs`][bvlos.export.vectors.route_legs]).
    grid
        the box.
    obstacles
        float (m, n): obstacle tops, metres above the ground of each cell.
    tower_ids
        int64 (towers,): the ``tower_id`` of each tower index.
    min_altitude_m, flight_time_s
        the minimum cruise altitude above ground (drawn when > 0), and the flight time for the title (or None).
    terrain
        the ground under the box: heights are then metres AMSL (EGM96), and the altitude panel draws what
        [`profile_ground`][bvlos.export.maps.profile_ground] finds; None over flat ground.
    attribution
        the terrain's credit line, printed at the bottom right; ``""`` for none.
    rate, risk
        with ``[risk]``: the fatality-rate layer (float (h, m, n), fatalities per flight hour, band ``z-1`` level z)
        and the settings; the risk panel then shows the rate of each cube flown with the budget as a line
        (labelled [`BUDGET_LABEL`][bvlos.export.maps.BUDGET_LABEL]). None: the ground risk 1 − P_GS per crossing.
    sinr_threshold_db
        float64 (towers,): the SINR threshold of each tower, dB
        ([`bvlos.workflow.missions.sinr_thresholds`][bvlos.workflow.missions.sinr_thresholds]), for the SINR panel
        (drawn when the profile has ``sinr_db``); None: no threshold line.
    """
    from matplotlib.ticker import LogFormatterSciNotation

    result, line, prof = rl.result, rl.result.flown, rl.profile
    assert line is not None
    credit_rows = len(_wrap_credit(attribution, 9.0).splitlines()) if attribution else 0
    with_sinr = prof.sinr_db is not None
    tall = 7.2 + (1.5 if with_sinr else 0.0)
    fig = _new_figure(9.0, tall + 0.12 * credit_rows)
    ratios = [2.4, 1.1, 1.1, 1.1, 1.1] if with_sinr else [2.4, 1.1, 1.1, 1.1]
    axes = fig.subplots(len(ratios), 1, sharex=True, gridspec_kw={"height_ratios": ratios, "hspace": 0.12})
    bottom = (0.08 * tall + 0.12 * credit_rows) / (tall + 0.12 * credit_rows)  # the credits' rows under the x label
    timed = result.departure is not None and result.time_s is not None  # a time axis on top: room for it
    head = 0.06 * tall + (0.45 if timed else 0.0)
    fig.subplots_adjust(top=1 - head / (tall + 0.12 * credit_rows), bottom=bottom, left=0.1, right=0.98)
    ax_alt, ax_link, *ax_sinr, ax_risk, ax_tower = axes
    ground = profile_ground(line, grid, obstacles, terrain)
    # x: the distance in plan view (a vertical take-off or landing is a vertical line, not a slope)
    ground = replace(ground, distance_m=plan_distance(line, ground.distance_m),
                     surface_distance_m=plan_distance(line, ground.surface_distance_m))  # fmt: skip
    cum = plan_distance(line)
    if terrain is None:
        _flat_altitudes(ax_alt, line, grid, ground, min_altitude_m)
    else:
        _terrain_altitudes(ax_alt, line, grid, ground, min_altitude_m)
    edges = plan_distance(line, np.concatenate([prof.start_m, prof.end_m[-1:]]) if prof.start_m.size else np.zeros(1))
    _steps(ax_link, edges, prof.link, color="#1a9641", linewidth=1.4)
    ax_link.set_ylabel("link\nreliability L", fontsize=8)
    if prof.link.size:
        lo, hi = float(prof.link.min()), float(prof.link.max())
        if lo >= 0.5:  # near 1: show the dips
            ax_link.set_ylim(max(0.0, lo - 0.15 * (1 - lo) - 0.01), 1.0)
        else:  # small (the paper's P_norm): from 0 to just above the best
            ax_link.set_ylim(0.0, min(1.0, hi * 1.15 if hi > 0 else 1.0))
    if ax_sinr:
        _sinr_panel(ax_sinr[0], edges, prof, sinr_threshold_db, result.sinr)
    if rate is not None:
        _rate_panel(ax_risk, edges, prof.cubes, rate, risk, result.risk)
    else:
        risk_per_cube = 1.0 - prof.safeness
        if np.any(risk_per_cube > 0):
            _steps(ax_risk, edges, np.where(risk_per_cube > 0, risk_per_cube, np.nan), color="#800026",
                   linewidth=1.4)  # fmt: skip
            ax_risk.set_yscale("log")
            ax_risk.yaxis.set_minor_formatter(LogFormatterSciNotation(labelOnlyBase=False, minor_thresholds=(2, 0.5)))
        else:  # nobody under the route: no curve, and no axis around zero
            ax_risk.set_ylim(0.0, 1.0)
            ax_risk.set_yticks([0.0], ["0"])
            ax_risk.text(0.5, 0.5, NOBODY_NOTE, transform=ax_risk.transAxes, ha="center", va="center", fontsize=8,
                         color="#404040")  # fmt: skip
        ax_risk.set_ylabel(RISK_LABEL, fontsize=8)
    # the serving tower: one row per tower, in order of first use
    ids = tower_ids[prof.tower] if prof.tower.size else np.zeros(0, dtype=np.int64)
    order = list(dict.fromkeys(ids.tolist()))
    rows = np.array([order.index(t) for t in ids.tolist()], dtype=float)
    _steps(ax_tower, edges, rows, color="#756bb1", linewidth=2.0)
    ax_tower.set_yticks(range(len(order)), [""] * len(order))
    ax_tower.set_ylim(max(len(order) - 0.4, 0.6), -0.9)  # the first tower on top
    starts = np.flatnonzero(prof.attach)
    ends = np.append(starts[1:], len(ids))
    for a, b in zip(starts, ends, strict=True):  # the tower id above each run
        ax_tower.annotate(str(ids[a]), ((edges[a] + edges[b]) / 2, rows[a]), xytext=(0, 3), textcoords="offset points",
                          ha="center", va="bottom", fontsize=6, color="#54278f")  # fmt: skip
    ax_tower.set_ylabel("serving\ntower", fontsize=8)
    ax_tower.set_xlabel(X_LABEL, fontsize=8)
    # handovers (changes of tower after the first attachment)
    handover_m = plan_distance(line, prof.start_m[np.flatnonzero(prof.attach)[1:]])
    for ax in axes:  # one collection per axis (a line per handover is slow on long routes)
        ax.vlines(handover_m, 0, 1, transform=ax.get_xaxis_transform(), color="#b8860b", linestyle="--",
                  linewidth=0.8, alpha=0.9)  # fmt: skip
    for ax in axes:
        ax.tick_params(labelsize=7, which="both")
        ax.set_xlim(0, max(cum[-1], 1.0))
        ax.grid(True, color="#e0e0e0", linewidth=0.5)
    for ax in axes:
        ax.set_xlim(0, max(cum[-1], 1.0))
    if timed:
        _time_marks(ax_alt, axes, cum, result)
    flown = line.cost
    log10 = -flown.cost / math.log(10.0)
    dep = probability_text(flown.dependability, log10)
    time_text = f", {flight_time_s / 60:.1f} min" if flight_time_s is not None else ""
    ax_alt.set_title(
        f"{result.mission.name} ({result.status}): flown dependability {dep}, {flown.handovers} handover(s) "
        f"(dashed), {line.length_m:,.0f} m{time_text}",
        fontsize=9, loc="left",
    )  # fmt: skip
    _attribution(fig, attribution)
    return fig


#: Label of the budget line on a profile's risk panel (tests find the line by it).
BUDGET_LABEL = "budget"
#: Label of the threshold line on a profile's SINR panel (tests find the line by it).
SINR_THRESHOLD_LABEL = "SINR threshold"


def _sinr_panel(
    ax: Axes,
    edges: NDArray[np.float64],
    prof: CubeProfile,
    thresholds: NDArray[np.float64] | None,
    numbers: dict[str, Any] | None,
) -> None:
    """The SINR panel: the median SINR of the serving tower in each cube (dB), the threshold of that tower as a
    dashed step line, and the route's figures ([`bvlos.plan.legs.SINR_FIGURES`][bvlos.plan.legs.SINR_FIGURES]) in
    the legend."""
    from matplotlib.lines import Line2D

    sinr = np.asarray(prof.sinr_db, dtype=float)
    _steps(ax, edges, sinr, color="#2166ac", linewidth=1.4, label="median SINR of the serving tower")
    marks = [float(v) for v in sinr[np.isfinite(sinr)]]
    if thresholds is not None and prof.tower.size:
        limit = np.asarray(thresholds, dtype=float)[prof.tower]
        _steps(ax, edges, limit, color="#b2182b", linestyle="--", linewidth=1.1,
               label=SINR_THRESHOLD_LABEL)  # fmt: skip
        marks += [float(limit.min()), float(limit.max())]
    if marks:
        lo, hi = min(marks), max(marks)
        pad = max(hi - lo, 2.0)
        ax.set_ylim(lo - 0.15 * pad, hi + 0.6 * pad)  # room for the legend
    handles, _ = ax.get_legend_handles_labels()
    if numbers and numbers.get("sinr_min_db") is not None:
        text = (f"lowest {numbers['sinr_min_db']:.1f} dB, 5th percentile {numbers['sinr_p5_db']:.1f} dB, "
                f"{numbers['sinr_below_s']:.3g} s expected below the threshold")  # fmt: skip
        handles.append(Line2D([], [], linestyle="none", label=text))
    if handles:
        ax.legend(handles=handles, fontsize=6, loc="upper right", frameon=False, ncol=len(handles))
    ax.set_ylabel("SINR dB", fontsize=8)


def _rate_panel(
    ax: Axes,
    edges: NDArray[np.float64],
    cubes: NDArray[np.int64],
    rate: NDArray[np.float64],
    risk: RiskSettings | None,
    numbers: dict[str, Any] | None,
) -> None:
    """The risk panel with ``[risk]``: the fatality rate of each cube flown (``cubes`` (K, 3) x, y, z), log scale, the
    budget ``max_fatality_rate_per_hour`` as a dashed line (labelled [`BUDGET_LABEL`][bvlos.export.maps.BUDGET_LABEL]
    and its value), and the route's iGRC (with ``max_igrc``) and expected fatalities in the legend."""
    from matplotlib.lines import Line2D

    values = rate[cubes[:, 2] - 1, cubes[:, 1], cubes[:, 0]] if cubes.size else np.zeros(0)
    positive = values[values > 0]
    budget = None if risk is None else risk.max_fatality_rate_per_hour
    if positive.size:
        _steps(ax, edges, np.where(values > 0, values, np.nan), color="#800026", linewidth=1.4,
               label="fatality rate of the cube")  # fmt: skip
    marks = [float(positive.min()), float(positive.max())] if positive.size else []
    if budget is not None:
        ax.axhline(budget, color="#e31a1c", linestyle="--", linewidth=1.2, label=f"{BUDGET_LABEL} {budget:g} per hour")
        marks.append(budget)
    if marks:
        ax.set_yscale("log")
        ax.set_ylim(min(marks) / 3.0, max(marks) * 100.0)  # room for the legend above the budget
    handles, _ = ax.get_legend_handles_labels()
    if numbers and numbers.get("expected_fatalities") is not None:
        cls = numbers.get("igrc")
        most = None if risk is None else risk.max_igrc
        text = f"iGRC {'none' if cls is None else cls}" + ("" if most is None else f" (at most {most})")
        text += f", {numbers['expected_fatalities']:.2g} expected fatalities"
        handles.append(Line2D([], [], linestyle="none", label=text))
    if handles:
        ax.legend(handles=handles, fontsize=6, loc="upper right", frameon=False, ncol=len(handles))
    ax.set_ylabel("fatalities per\nflight hour", fontsize=8)


def close(fig: Figure) -> None:
    """Release a figure's memory (figures made here are not registered with pyplot)."""
    fig.clear()
