"""The risk budget and the Pareto front on the real Helsinki data (../shared/data or $BVLOS_REAL_DATA).

Central Helsinki (the box of ``pipeline/areas/helsinki-real.toml``) with the HSY 2015 population (250 m pixels),
the large OSM extract, the real OpenCelliD cells and the Finnish zones; cells of 20 m and five levels (to 100 m)
and two towers per cube keep the graph small. The mission flies 40 m above ground from the north edge (Kruununhaka
side) to the centre; the communication-only objective (k_GS = 0) crosses the 250 m pixel of 724 residents
(11,590 people/km², in the densest sixth of the box's populated cells); the ballistic model with JARUS critical area and
Dalamagkidis fatality puts 3.7e-7 fatalities per flight hour there at 40 m, so a budget of 3e-7 turns it away.
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest
import rasterio

from bvlos.cli import main
from test_pareto import assert_non_dominated

pytestmark = pytest.mark.realdata

BBOX = [24.93518, 60.16416, 24.95341, 60.17911]
BUDGET = 3e-7


def write_area(folder: Path, data: Path, budget: str) -> Path:
    h, fi = data / "helsinki", data / "finland"
    text = f"""name = "helsinki-risk"
bbox = {BBOX}
cell_size_m = 20
ceiling_m = 100

[sources]
buildings = "{h / "helsinki_centre_large.osm.pbf"}"
towers = ["{h / "opencellid_helsinki_centre.csv"}", "osm"]
population = "{h / "population_hsy_2015_250m_epsg3879.tif"}"
no_fly = ["{fi / "zones_prohibited_restricted.geojson"}", "{fi / "zones_controlled_airspace.geojson"}"]
no_fly_osm = true

[towers]
radio = ["LTE"]
cluster_radius_m = 6

[link]
model = "physical"
max_towers = 2

[handover]
model = "link"

[objective]
ground_safeness = 0

[risk]
max_fatality_rate_per_hour = {budget}

[[missions]]
name = "north-to-centre"
start = [24.944887, 60.178991, 40]
goal = [24.940293, 60.171735, 40]
"""
    folder.mkdir(parents=True, exist_ok=True)
    path = folder / "area.toml"
    path.write_text(text)
    return path


def route_props(out: Path) -> dict:
    (feature,) = json.loads((out / "routes.geojson").read_text())["features"]
    return feature["properties"]


def test_budget_turns_away_the_densest_cells_and_the_front(tmp_path: Path, real_data: Path) -> None:
    open_out, budget_out = tmp_path / "open", tmp_path / "budget"
    assert main(["-q", "route", str(write_area(tmp_path / "a", real_data, "false")), "--out", str(open_out)]) == 0
    area = write_area(tmp_path / "b", real_data, f"{BUDGET}")
    assert main(["-q", "pareto", str(area), "--mission", "north-to-centre", "--out", str(budget_out)]) == 0

    with rasterio.open(open_out / "layers" / "population.tif") as src:
        density = src.read(1).astype(float) / 20.0**2 * 1e6  # people per km²
    populated = density[density > 0]
    dense = float(np.quantile(populated, 0.8))  # the densest fifth of the populated cells of the box
    assert 8_000 < dense < 10_000

    free = route_props(open_out)
    assert free["status"] == "ok"
    assert free["max_population_density_per_km2"] == pytest.approx(11_590, rel=1e-3) and free["igrc"] == 7
    assert free["max_population_density_per_km2"] >= dense
    assert free["max_fatality_rate_per_hour"] > BUDGET

    kept = route_props(budget_out)
    assert kept["status"] == "ok"
    assert kept["max_fatality_rate_per_hour"] <= BUDGET
    assert kept["max_population_density_per_km2"] < min(5_000, dense) and kept["igrc"] == 6
    assert kept["expected_fatalities"] < free["expected_fatalities"]
    with rasterio.open(budget_out / "layers" / "risk_rate.tif") as src:
        rate = src.read()
    with rasterio.open(budget_out / "layers" / "free.tif") as src:
        within = src.read().astype(bool)
    assert (rate[within] <= BUDGET * (1 + 1e-6)).all() and (rate > BUDGET).any()

    front = json.loads((budget_out / "pareto_north-to-centre.geojson").read_text())["features"]
    props = [f["properties"] for f in front]
    assert len(props) > 1
    assert_non_dominated(props)
    assert all(p["max_fatality_rate_per_hour"] <= BUDGET for p in props)
    assert len({p["expected_fatalities"] for p in props}) > 1  # the weights trade ground risk
