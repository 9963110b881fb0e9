"""Property-based tests of the safety rules, through `bvlos.plan_area` on area files written to disk.

Hypothesis draws small boxes (in UTM 35N, ETRS-TM35FIN or GK25 around Helsinki), buildings and no-fly zones
(the zones in another random CRS, WGS 84 included), towers (some just outside the box), residents and missions.
Buildings and zones are drawn as whole cells inset by 2 m, so the cubes they block are known without bvlos:
a building of height H blocks the cubes with ``(z - ½)ℓ < H``, a zone every cube of its cells. The oracles of
``tests/test_route.py`` (Algorithm 1 with plain loops in networkx, brute force over simple paths, the product
along a route) then check what bvlos planned:

- no route enters a blocked cube, and the free cubes are exactly the oracle's;
- the reported dependability is the product recomputed along the route from the layers;
- the optimum equals networkx Dijkstra on the independently built graph, and is never beaten by brute force on
  tiny boxes;
- outputs are byte-identical on repeated runs (QGIS .qgs/.qml included; no output holds a timing field);
- every generated bad area file exits 2 with one ``bvlos: error:`` line and leaves ``--out`` as it was.

Profiles: ``default`` (a few dozen examples, the test suite) and ``nightly`` (``BVLOS_HYPOTHESIS_PROFILE=nightly``,
``make nightly``).
"""

from __future__ import annotations

import json
import math
import os
import tempfile
from dataclasses import dataclass
from pathlib import Path

import networkx as nx
import numpy as np
import pytest
import rasterio
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from pyproj import Transformer
from rasterio.transform import from_origin

import bvlos
from bvlos.cli import main
from conftest import write_small_area
from oracles import oracle_safeness
from test_route import brute_force_optimum, check_route_against_layers, decoupled_nx

PROFILE = os.environ.get("BVLOS_HYPOTHESIS_PROFILE", "default")
#: Examples per test are multiplied by this under the nightly profile.
SCALE = 16 if PROFILE == "nightly" else 1
settings.register_profile(
    "default", max_examples=25, deadline=None, suppress_health_check=[HealthCheck.too_slow], derandomize=True
)
settings.register_profile(
    "nightly", max_examples=25 * SCALE, deadline=None, suppress_health_check=[HealthCheck.too_slow]
)
settings.load_profile(PROFILE)

ELL = 10.0
GRID_CRSS = ("EPSG:32635", "EPSG:3067", "EPSG:3879")
ZONE_CRSS = ("EPSG:32635", "EPSG:3067", "EPSG:3879", "EPSG:4326", "EPSG:3035")
HELSINKI = (24.94, 60.17)
INSET = 2.0  # metres: a drawn footprint lies this far inside its cell, so it touches that cell only


@dataclass(frozen=True)
class Scene:
    """A drawn area: the box, what blocks it, the towers, residents and missions, in grid cells."""

    crs: str
    zone_crs: str
    n: int
    m: int
    h: int
    buildings: dict[tuple[int, int], float]  # (x, y) -> height, metres
    zones: frozenset[tuple[int, int]]
    towers: tuple[tuple[int, int], ...]  # ground cells, may lie one cell outside the box
    residents: tuple[tuple[int, ...], ...]  # (m, n)
    missions: tuple[tuple[tuple[int, int, int], tuple[int, int, int]], ...]

    def blocked(self) -> np.ndarray:
        """bool (h, m, n): the cubes blocked, from the drawing alone."""
        out = np.zeros((self.h, self.m, self.n), dtype=bool)
        bottoms = (np.arange(1, self.h + 1) - 0.5) * ELL
        for (x, y), height in self.buildings.items():
            out[:, y, x] |= height > bottoms
        for x, y in self.zones:
            out[:, y, x] = True
        return out


@st.composite
def scenes(draw: st.DrawFn, *, tiny: bool = False) -> Scene:
    if tiny:
        n, m, h = draw(st.sampled_from([(3, 2, 1), (2, 3, 1), (3, 1, 2), (1, 3, 2), (2, 2, 1)]))  # 4-6 cubes
    else:
        n, m, h = draw(st.integers(3, 7)), draw(st.integers(3, 7)), draw(st.integers(1, 3))
    cells = [(x, y) for y in range(m) for x in range(n)]
    k = draw(st.integers(1, 2 if tiny else 3))
    missions = []
    ends: set[tuple[int, int]] = set()
    for _ in range(k):
        a, b = draw(st.lists(st.sampled_from(cells), min_size=2, max_size=2, unique=True))
        za, zb = draw(st.integers(1, h)), draw(st.integers(1, h))
        missions.append(((a[0], a[1], za), (b[0], b[1], zb)))
        ends |= {a, b}
    others = [c for c in cells if c not in ends]
    chosen = draw(st.lists(st.sampled_from(others), unique=True, max_size=len(others))) if others else []
    split = draw(st.integers(0, len(chosen)))
    heights = draw(st.lists(st.floats(1.0, h * ELL + 10, allow_nan=False), min_size=split, max_size=split))
    spots = [(x, y) for x in range(-1, n + 1) for y in range(-1, m + 1)]
    towers = draw(st.lists(st.sampled_from(spots), min_size=1, max_size=2 if tiny else 4, unique=True))
    residents = draw(
        st.lists(st.lists(st.integers(0, 80), min_size=n, max_size=n).map(tuple), min_size=m, max_size=m).map(tuple)
    )
    return Scene(
        crs=draw(st.sampled_from(GRID_CRSS)),
        zone_crs=draw(st.sampled_from(ZONE_CRSS)),
        n=n,
        m=m,
        h=h,
        buildings={c: round(v, 2) for c, v in zip(chosen[:split], heights, strict=True)},
        zones=frozenset(chosen[split:]),
        towers=tuple(towers),
        residents=residents,
        missions=tuple(missions),
    )


def write_scene(scene: Scene, folder: Path) -> Path:
    """The scene as an area file and its sources: buildings (GeoJSON in the grid's CRS), zones (GeoJSON in the
    zone CRS), towers (OpenCelliD CSV), residents (a GeoTIFF on the grid)."""
    folder.mkdir(parents=True, exist_ok=True)
    to_grid = Transformer.from_crs("EPSG:4326", scene.crs, always_xy=True)
    x0, y0 = (math.floor(v / 100.0) * 100.0 for v in to_grid.transform(*HELSINKI))
    y1 = y0 + scene.m * ELL
    to_lonlat = Transformer.from_crs(scene.crs, "EPSG:4326", always_xy=True)
    to_zone = Transformer.from_crs(scene.crs, scene.zone_crs, always_xy=True)

    def ring(x: int, y: int, t: Transformer | None = None) -> list[list[float]]:
        left, top = x0 + x * ELL + INSET, y1 - y * ELL - INSET
        pts = [(left, top), (left + ELL - 2 * INSET, top), (left + ELL - 2 * INSET, top - ELL + 2 * INSET),
               (left, top - ELL + 2 * INSET), (left, top)]  # fmt: skip
        return [list(t.transform(*p)) if t else list(p) for p in pts]

    def collection(features: list[dict], crs: str) -> str:
        doc: dict = {"type": "FeatureCollection", "features": features}
        if crs != "EPSG:4326":
            doc["crs"] = {"type": "name", "properties": {"name": crs}}
        return json.dumps(doc)

    buildings = [
        {"type": "Feature", "properties": {"height": v}, "geometry": {"type": "Polygon", "coordinates": [ring(*c)]}}
        for c, v in sorted(scene.buildings.items())
    ]
    if buildings:
        (folder / "buildings.geojson").write_text(collection(buildings, scene.crs))
    zones = [
        {"type": "Feature", "properties": {"name": f"z{x}-{y}"},
         "geometry": {"type": "Polygon", "coordinates": [ring(x, y, to_zone)]}}
        for x, y in sorted(scene.zones)
    ]  # fmt: skip
    if zones:
        (folder / "nofly.geojson").write_text(collection(zones, scene.zone_crs))

    def lonlat(x: float, y: float) -> tuple[float, float]:
        lon, lat = to_lonlat.transform(x0 + (x + 0.5) * ELL, y1 - (y + 0.5) * ELL)
        return float(lon), float(lat)

    rows = ["radio,mcc,net,area,cell,unit,lon,lat"]
    rows += [f"LTE,244,91,1,{i},0,{lonlat(*t)[0]:.9f},{lonlat(*t)[1]:.9f}" for i, t in enumerate(scene.towers)]
    (folder / "towers.csv").write_text("\n".join(rows) + "\n")
    with rasterio.open(
        folder / "population.tif", "w", driver="GTiff", width=scene.n, height=scene.m, count=1, dtype="float32",
        crs=scene.crs, transform=from_origin(x0, y1, ELL, ELL),
    ) as dst:  # fmt: skip
        dst.write(np.asarray(scene.residents, dtype=np.float32)[None])
    lines = [
        'name = "prop"', f'crs = "{scene.crs}"', f"bounds = [{x0}, {y0}, {x0 + scene.n * ELL}, {y1}]",
        f"cell_size_m = {ELL}", f"ceiling_m = {scene.h * ELL}", "[sources]", 'towers = ["towers.csv"]',
        'population = "population.tif"',
    ]  # fmt: skip
    lines += ['buildings = "buildings.geojson"'] * bool(buildings) + ['no_fly = ["nofly.geojson"]'] * bool(zones)
    for i, (s, g) in enumerate(scene.missions):
        (sa, sb), (ga, gb) = lonlat(s[0], s[1]), lonlat(g[0], g[1])
        lines += ["[[missions]]", f'name = "m{i}"', f"start = [{sa:.9f}, {sb:.9f}, {s[2] * ELL}]",
                  f"goal = [{ga:.9f}, {gb:.9f}, {g[2] * ELL}]"]  # fmt: skip
    path = folder / "prop.toml"
    path.write_text("\n".join(lines) + "\n")
    return path


def plan_scene(scene: Scene) -> tuple[bvlos.AreaPlan, np.ndarray, list[tuple[int, int]], np.ndarray]:
    """Plan the scene; the free cubes, the towers in the plan's order and P_GS, checked against the drawing."""
    with tempfile.TemporaryDirectory() as tmp:
        plan = bvlos.plan_area(write_scene(scene, Path(tmp)), max_memory_bytes=2**34)
    free = ~scene.blocked()
    np.testing.assert_array_equal(plan.layers.free, free)  # the layers block exactly the drawn cubes
    towers = [(int(c), int(r)) for c, r in zip(plan.towers.col, plan.towers.row, strict=True)]
    assert sorted(towers) == sorted(scene.towers)
    residents = np.asarray(scene.residents, dtype=float)
    np.testing.assert_allclose(plan.layers.population, residents, rtol=1e-5, atol=1e-4)
    return plan, free, towers, oracle_safeness(residents, scene.h)


def _optimum(g: nx.DiGraph, start: tuple[int, int, int], goal: tuple[int, int, int]) -> float | None:
    a, b = ("c", start), ("c", goal)
    if a not in g or b not in g or not nx.has_path(g, a, b):
        return None
    return math.exp(-nx.dijkstra_path_length(g, a, b, weight="w"))


@given(scenes())
def test_routes_avoid_blocked_cubes_and_report_the_product_of_the_optimum(scene: Scene) -> None:
    plan, free, towers, safeness = plan_scene(scene)
    g = decoupled_nx(free, towers, safeness)
    graph = bvlos.build_area_graph(plan.area, plan.layers, plan.towers)  # the explicit graph: the same routes
    for result in plan.results:
        start, goal = result.start, result.goal
        best = _optimum(g, start, goal)
        if result.route is None:
            assert best is None, result.reason
            continue
        r = result.route
        assert all(free[z - 1, y, x] for x, y, z in r.cells.tolist())  # no route enters a blocked cube
        check_route_against_layers(r, graph, free, towers, safeness, start, goal)
        assert best is not None and r.dependability == pytest.approx(best, rel=1e-9)


@settings(max_examples=15 * SCALE)
@given(scenes(tiny=True))
def test_the_optimum_is_never_beaten_by_brute_force_on_tiny_boxes(scene: Scene) -> None:
    plan, free, towers, safeness = plan_scene(scene)
    g = decoupled_nx(free, towers, safeness)
    for result in plan.results:
        best = brute_force_optimum(g, result.start, result.goal) if ("c", result.start) in g else None
        if best is None or ("c", result.goal) not in g:
            assert result.route is None
            continue
        assert result.route is not None and result.route.dependability == pytest.approx(best, rel=1e-9)


def _tree(folder: Path) -> dict[str, bytes]:
    return {p.relative_to(folder).as_posix(): p.read_bytes() for p in sorted(folder.rglob("*")) if p.is_file()}


@settings(max_examples=6 * SCALE)
@given(scenes())
def test_outputs_are_byte_identical_on_repeated_runs(scene: Scene) -> None:
    with tempfile.TemporaryDirectory() as tmp:
        area = write_scene(scene, Path(tmp) / "src")
        trees = []
        for run in ("a", "b"):
            out = Path(tmp) / run
            bvlos.write_outputs(bvlos.plan_area(area, max_memory_bytes=2**34), out)
            trees.append(_tree(out))
    assert trees[0].keys() == trees[1].keys()
    assert {"project.qgs", "routes.qml", "routes.geojson", "layers/free.tif"} <= trees[0].keys()
    # manifest.json differs in its run section (timings) only
    manifests = [json.loads(t.pop("manifest.json")) for t in trees]
    assert [m.pop("run") is not None for m in manifests] == [True, True] and manifests[0] == manifests[1]
    assert [k for k in trees[0] if trees[0][k] != trees[1][k]] == []


# ------------------------------------------------------------------------------ bad area files
_VALID: dict[str, Path] = {}
OK = ("along-row-3", (3, 3, 20.0), (13, 3, 20.0))


def _valid_area() -> tuple[Path, Path]:
    """The small area of conftest.py and one complete run of it in ``out`` (made once)."""
    if not _VALID:
        root = Path(tempfile.mkdtemp(prefix="bvlos-prop-"))
        area = write_small_area(root / "src", [OK])
        assert main(["-q", "route", str(area), "--out", str(root / "out")]) == 0
        _VALID["area"], _VALID["out"] = area, root / "out"
    return _VALID["area"], _VALID["out"]


def _set(key: str, value: str):
    def edit(text: str) -> str:
        lines = [line for line in text.splitlines() if not line.startswith(f"{key} =")]
        return "\n".join([f"{key} = {value}", *lines]) + "\n"

    return edit


def _replace(old: str, new: str):
    return lambda text: text.replace(old, new)


_JUNK = st.text(st.characters(codec="ascii", categories=["L", "N"]), min_size=1, max_size=8)
BAD_EDITS = st.one_of(
    st.sampled_from(["0", "-1", '"ten"', "nan", "inf", "1e-6", "true"]).map(lambda v: _set("cell_size_m", v)),
    st.sampled_from(["0", "-5", '"x"', "1e300", "1e7"]).map(lambda v: _set("ceiling_m", v)),
    st.sampled_from(["-1", "1e6", '"high"']).map(lambda v: _set("clearance_m", v)),
    st.sampled_from(['""', '"a b"', "3", '"../x"']).map(lambda v: _set("name", v)),
    st.sampled_from(['"EPSG:3857"', '"EPSG:9999999"', '"nonsense"', '"EPSG:4326"']).map(lambda v: _set("crs", v)),
    st.sampled_from(["[1, 2, 3]", "[385200.0, 6672000.0, 385000.0, 6672200.0]", "[24.1, 60.1, 24.2, 60.2]"]).map(
        lambda v: _set("bounds", v)
    ),
    _JUNK.map(lambda k: _set(f"junk_{k}", "1")),
    _JUNK.map(lambda k: _replace('towers = ["towers.csv"]', f'towers = ["{k}.csv"]')),
    st.just(_replace('towers = ["towers.csv"]', 'towers = ["."]')),
    st.just(_replace('no_fly = ["nofly.geojson"]', 'no_fly = ["towers.csv", "missing.geojson"]')),
    st.floats(-1e9, -0.001).map(lambda a: _replace(", 20.0]", f", {a}]")),
    st.floats(181, 1e6).map(lambda a: _replace("start = [", f"start = [{a}, 0, 1] #")),
    _JUNK.map(lambda t: _replace("[sources]", f'[link]\nmodel = "physical"\nsensitivity_dbm = "{t}"\n[sources]')),
    st.just(_replace('name = "along-row-3"', 'name = "along-row-3"\n[[missions]]\nname = "along-row-3"')),
)
BAD_FILES = st.sampled_from(
    [
        ("nofly.geojson", '{"type":"FeatureCollection","features":[{"type":"Feature","properties":{},"geometry":'
                          '{"type":"Polygon","coordinates":[[[385000,6672000],[385100,6672000],[385100,6672100],'
                          '[385000,6672000]]]}}]}'),
        ("nofly.geojson", '{"type":"FeatureCollection","features":[{"type":"Feature","properties":{},"geometry":'
                          '{"type":"Point","coordinates":[24.94,60.17]}}]}'),
        ("nofly.geojson", "{not json"),
        ("towers.csv", "a;b;c\n1;2;3\n"),
        ("towers.csv", "radio,mcc,net,area,cell,unit,lon,lat\nLTE,244,91,1,1,0,0.0,0.0\n"),
        ("buildings.geojson", '{"type":"FeatureCollection","features":[{"type":"Feature","properties":{"h":1},'
                              '"geometry":{"type":"Point","coordinates":[24.94,60.17]}}]}'),
    ]
)  # fmt: skip


@settings(max_examples=30 * SCALE)
@given(st.one_of(BAD_EDITS.map(lambda e: ("edit", e)), BAD_FILES.map(lambda f: ("file", f))))
def test_every_bad_area_file_exits_2_with_one_line_and_leaves_out_as_it_was(bad) -> None:
    area, out = _valid_area()
    before = _tree(out)
    with tempfile.TemporaryDirectory() as tmp:
        folder = Path(tmp) / "src"
        folder.mkdir()
        for p in area.parent.iterdir():
            (folder / p.name).write_bytes(p.read_bytes())
        target = folder / area.name
        kind, what = bad
        if kind == "edit":
            target.write_text(what(target.read_text()))
        else:
            (folder / what[0]).write_text(what[1])
        import contextlib
        import io

        err = io.StringIO()
        with contextlib.redirect_stderr(err), contextlib.redirect_stdout(io.StringIO()):
            code = main(["-q", "route", str(target), "--out", str(out), "--max-memory", "256M"])
    lines = err.getvalue().strip().splitlines()
    assert code == 2, err.getvalue()
    assert len(lines) == 1 and lines[0].startswith("bvlos: error: "), lines
    assert _tree(out) == before
