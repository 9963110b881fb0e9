"""The 3GPP aerial model (``[link] model = "3gpp"``) on real data: the lower Manhattan case of issue 23.

``pipeline/areas/manhattan-3gpp.toml`` (and its physical twin ``manhattan-physical.toml``): the 8 OpenCelliD LTE
cells of one operator within about 0.7 km of each other around Seward Park, a mission from Washington Square Park
2.0 km from them at 100 m. The figures checked here are those of docs/link-models.md "3GPP aerial model on real
data": a route exists under both models, but its flown dependability is below 1e-6 under both; under 3GPP the
start cube at 100 m sees 4 cells with a median best-server SINR of about -3 dB (above the -6 dB threshold: the
decisive quantity is the spread, not the median), L about 0.69, and no cell at all (RSRP below -100 dBm) at 30-60 m.
"""

from __future__ import annotations

import numpy as np
import pytest

import bvlos
from conftest import ROOT

AREAS = ROOT / "pipeline" / "areas"


def _plan(real_data, name):
    if real_data.resolve() != (ROOT.parent / "shared" / "data").resolve():
        pytest.skip(f"{name}.toml names ../shared/data; BVLOS_REAL_DATA points elsewhere")
    return bvlos.plan_area(AREAS / f"{name}.toml")


def _start_column(plan):
    """{altitude m: (towers, L, median SINR dB or None, RSRP dBm)} of the pairs of the start's column."""
    (result,) = plan.results
    col, row, _ = result.start
    ct = plan.cube_towers
    column = {}
    for z in range(1, plan.grid.levels + 1):
        f = int(plan.grid.flat_index(col, row, z))
        a, b = int(ct.indptr[f]), int(ct.indptr[f + 1])
        sinr = None if ct.sinr_db is None else ct.sinr_db[a:b]
        column[round(float(plan.grid.altitude_of(z)))] = (ct.tower[a:b], ct.link[a:b], sinr, ct.power_dbm[a:b])
    return result, column


@pytest.mark.realdata
def test_manhattan_under_3gpp(real_data):
    plan = _plan(real_data, "manhattan-3gpp")
    assert plan.area.link.name == "3gpp" and plan.area.link.physical.scenario == "UMa-AV"
    assert len(plan.towers) == 8
    result, column = _start_column(plan)
    assert plan.grid.altitude_of(result.start[2]) == 100.0
    # below 70 m no cell reaches the -100 dBm visibility threshold 2 km away (TR 36.777 NLoS)
    for z in (30, 40, 50, 60):
        assert column[z][0].size == 0
    towers, link, sinr, rsrp = column[100]
    assert towers.size == 4
    best = int(np.argmax(link))
    # the best server: L ~ 0.69, median SINR ~ -3 dB (above the -6 dB LTE threshold), RSRP ~ -93 dBm
    assert 0.6 < link[best] < 0.8
    assert -4.0 < sinr[best] < -2.0
    assert -100.0 <= rsrp[best] < -85.0
    assert np.all(sinr > -6.0) and np.all(sinr < 0.0)  # 8 co-channel cells at similar distances: SINR near 0 dB
    # above 100 m Table B-1 makes every cell line of sight: a lower median SINR but a narrower spread, a larger L
    assert column[110][2].max() < sinr[best] and column[110][1].max() > link[best] + 0.1
    # the verdict: a route, but not a dependable one; its SINR never falls below the threshold in the median
    assert result.status == "ok"
    cost = result.flown.cost
    assert 0 < cost.dependability < 1e-6
    assert -6.0 < result.sinr["sinr_min_db"] < 0.0
    assert result.sinr["sinr_below_s"] > 5.0


@pytest.mark.realdata
def test_manhattan_under_the_physical_model(real_data):
    plan = _plan(real_data, "manhattan-physical")
    assert plan.area.link.name == "physical"
    result, column = _start_column(plan)
    towers, link, sinr, rsrp = column[100]
    assert sinr is None and towers.size == 4
    assert 0.75 < link.max() < 0.9  # NLoS likely (ITU-R P.1410) at 2 km: RSRP ~ -88 dBm, 12 dB over the sensitivity
    assert result.status == "ok"
    assert 0 < result.flown.cost.dependability < 1e-6
