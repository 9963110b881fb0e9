"""Pairs, memory and time before planning (bvlos.plan.estimate, bvlos info).

Pair counts are checked by hand and against the pairs the pipeline builds; the memory constants are checked
against measured peaks by ``pipeline/bench_city.py``, not here.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from tests.conftest import OK_MISSION, write_small_area

from bvlos.cli import main
from bvlos.config.parameters import PhysicalLink
from bvlos.model.link import visible_pairs
from bvlos.model.strongest import cube_links
from bvlos.model.transmitters import transmitters_from_radio
from bvlos.plan.estimate import (
    BYTES_PER_CUBE,
    BYTES_PER_EDGE,
    BYTES_PER_GROUND_CELL,
    BYTES_PER_PAIR_PAPER,
    FIXED_BYTES,
    SEARCH_BYTES_PER_VERTEX,
    buffers_written,
    count_pairs,
    estimate_plan,
)
from bvlos.workflow.estimate import area_estimate


def test_paper_pairs_of_evenly_spread_towers_by_hand() -> None:
    # one tower per cell of a 3 x 3 box, one level: a tower sees its 3 x 3 square clipped to the box,
    # 4 cells from a corner, 6 from an edge, 9 from the middle: 4·4 + 4·6 + 9 = 49 pairs
    est = estimate_plan((1, 3, 3), 9, "paper", free_fraction=1.0, searches_at_once=2)
    assert est.pairs == 49
    assert est.cubes == 9
    assert est.edges == 1202  # 49 · (2 + 26 · 0.867 of the neighbours seeing the same tower) = 1202.6
    # vertices: min(9 free cubes, 49 pairs) + 49 = 58, two searches' buffers at once
    fixed = FIXED_BYTES + 9 * BYTES_PER_CUBE + 9 * BYTES_PER_GROUND_CELL + 49 * BYTES_PER_PAIR_PAPER
    assert est.bytes == fixed + 2 * 58 * SEARCH_BYTES_PER_VERTEX
    explicit = estimate_plan((1, 3, 3), 9, "paper", free_fraction=1.0, search="explicit")  # one search at a time
    assert explicit.bytes == fixed + 58 * SEARCH_BYTES_PER_VERTEX + BYTES_PER_EDGE * est.edges


def test_physical_pairs_are_k_per_free_cube_at_city_density() -> None:
    # 4,000 towers over 1000 x 1000 cells, all within the 500-cell range of most cubes: k = 4 per free cube
    est = estimate_plan((12, 1000, 1000), 4000, "physical", 4, free_fraction=0.945)
    assert est.pairs == int(12 * 1000 * 1000 * 0.945 * 4)
    # one tower in the whole box: one pair per free cube
    assert estimate_plan((2, 10, 10), 1, "physical", 4, free_fraction=1.0).pairs == 200


def test_counted_pairs_match_the_pairs_built() -> None:
    rng = np.random.default_rng(1)
    free = rng.random((4, 20, 24)) < 0.9
    col, row = rng.integers(-3, 27, 15), rng.integers(-3, 23, 15)
    cell, _ = visible_pairs(free, col, row)
    assert count_pairs(free, col, row, "paper") == cell.size
    links = cube_links(free, col, row, transmitters_from_radio(["LTE"] * 15), 10.0, PhysicalLink(max_towers=3))
    bound = count_pairs(free, col, row, "physical", 3, 500)
    assert links.n_pairs <= bound == 3 * int(free.sum())  # every cube has 15 towers in range


def test_a_mission_searches_the_vertices_within_its_length() -> None:
    # 1000 x 1000 cells of 10 m: a 2 km mission searches π·2²/100 = 12.6 % of the box, the diagonal all of it
    whole = estimate_plan((12, 1000, 1000), 4000, "physical", missions=1).stage_seconds["search"]
    short = estimate_plan((12, 1000, 1000), 4000, "physical", mission_lengths_m=[2000.0]).stage_seconds["search"]
    long = estimate_plan((12, 1000, 1000), 4000, "physical", mission_lengths_m=[14142.0]).stage_seconds["search"]
    assert short == pytest.approx(0.12566 * whole, rel=1e-3)
    assert long == pytest.approx(whole)


def test_a_short_search_holds_only_the_buffers_it_writes() -> None:
    # a search reaching 1 % of the box writes 1 % of its labels; one reaching 25 % or more maps them whole
    assert buffers_written([0.01], 1) == 0.01
    assert buffers_written([0.25, 0.01], 2) == pytest.approx(1.01)
    assert buffers_written([0.01, 0.5, 0.02], 2) == pytest.approx(1.02)  # the two largest held at once
    assert buffers_written([0.01, 0.02], 2, "explicit") == 2.0  # the explicit search fills its arrays
    assert buffers_written([], 2) == 1.0
    # 1000 x 1000 cells of 10 m: the 2 km mission's search (12.6 % of the box) and the diagonal's, at once
    h, g = 12, 1000 * 1000
    both = estimate_plan((h, 1000, 1000), 4000, "paper", pairs=10**7, mission_lengths_m=[2000.0, 14142.0])
    diagonal = estimate_plan((h, 1000, 1000), 4000, "paper", pairs=10**7, mission_lengths_m=[14142.0])
    vertices = min(int(0.945 * h * g), 10**7) + 10**7
    assert both.bytes - diagonal.bytes == pytest.approx(0.12566 * vertices * SEARCH_BYTES_PER_VERTEX, rel=1e-3)


def test_estimate_grows_with_the_box_and_the_explicit_graph() -> None:
    small = estimate_plan((12, 200, 200), 160, "physical", 4)
    large = estimate_plan((12, 1000, 1000), 4000, "physical", 4)
    assert small.bytes < large.bytes and small.seconds < large.seconds
    assert estimate_plan((12, 1000, 1000), 4000, "physical", 4, search="explicit").bytes > 5 * large.bytes
    assert set(large.stage_seconds) == {"start", "read", "layers", "pairs", "graph", "search", "fly", "outputs"}
    assert large.seconds == pytest.approx(sum(large.stage_seconds.values()))


def test_bad_arguments() -> None:
    with pytest.raises(ValueError, match="model 'radio' must be"):
        estimate_plan((1, 2, 2), 1, "radio")  # type: ignore[arg-type]
    with pytest.raises(ValueError, match="must be positive sizes"):
        estimate_plan((0, 2, 2), 1)
    with pytest.raises(ValueError, match=r"free must be a \(h, m, n\)"):
        count_pairs(np.ones((2, 2), bool), [0], [0], "paper")


def test_bvlos_info_prints_the_estimate(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    path = write_small_area(tmp_path, [OK_MISSION])
    est = area_estimate(path)
    assert est.towers == 3
    assert est.explicit.bytes > est.implicit.bytes > FIXED_BYTES
    assert main(["-q", "info", str(path)]) == 0
    out = capsys.readouterr().out
    assert "area small: 20 x 20 cells x 4 levels of 10 m" in out
    assert "towers serving the box: 3" in out
    assert "plan (implicit search):" in out and "cube-tower pairs" in out
    assert main(["-q", "info", str(tmp_path / "missing.toml")]) == 2


@pytest.mark.realdata
def test_bvlos_info_counts_the_towers_of_the_buildings_osm_file(real_data: Path) -> None:
    """``towers = [..., "osm"]`` (helsinki-real): the OSM file's telecom sites are read for the estimate, without
    its buildings, and the towers are the plan's (they counted 0 pairs before)."""
    from bvlos.io.area import read_area
    from bvlos.workflow.inputs import read_inputs
    from bvlos.workflow.layers import build_towers

    area = read_area(Path(__file__).resolve().parents[1] / "pipeline" / "areas" / "helsinki-real.toml")
    assert "osm" in area.sources.towers
    est = area_estimate(area)
    planned = build_towers(area, read_inputs(area))
    assert est.towers == len(planned) > 300
    assert est.implicit.pairs > 500_000


# ------------------------------------------------------------------------------ bvlos info agrees with the plan
def test_info_counts_the_free_cubes_of_the_small_area_by_hand(tmp_path: Path) -> None:
    """20 x 20 cells x 4 levels = 1,600 cubes; the 25 m building over 2 x 2 cells blocks levels 1-2 (8 cubes), the
    no-fly zone over 4 x 5 cells every level (80): 1,512 free, as the plan's layers; the paper preset's pairs are
    counted exactly on them, so they are the plan's."""
    from bvlos.workflow.area_plan import build_area_layers

    path = write_small_area(tmp_path, [OK_MISSION])
    est = area_estimate(path)
    assert est.free_cubes == 1_600 - 8 - 80 == 1_512
    built = build_area_layers(path)
    assert est.free_cubes == int(built.layers.free.sum())
    assert est.implicit.pairs == built.cube_towers.tower.size
    assert "free cubes: 1,512 of 1,600 (94.5 %, counted)" in "\n".join(est.lines())


def test_the_cruise_band_of_the_operational_preset(tmp_path: Path) -> None:
    """Levels 10-40 m: the paper preset flies all 4; the operational one from 30 m (min_altitude_m) to
    40 - 5 = 35 m (ceiling_margin_m): level 3 only, so 1 of 4 and no cube below 30 m or above 35 m is free."""
    from bvlos.io.area import read_area
    from bvlos.workflow.estimate import cruise_band_share

    paper = read_area(write_small_area(tmp_path / "paper", [OK_MISSION]))
    assert cruise_band_share(paper) == 1.0
    oper = read_area(write_small_area(tmp_path / "oper", [("m", (3, 3, 30.0), (13, 3, 30.0))],
                                      '[flight]\npreset = "operational"'))  # fmt: skip
    assert cruise_band_share(oper) == 0.25
    est = area_estimate(oper)
    assert est.free_cubes is not None and 0 < est.free_cubes <= 400  # level 3 at most


def test_info_physical_pairs_from_a_sample_agree_with_the_plan(tmp_path: Path) -> None:
    """Under the physical model the usable pairs of one ground cell in 16 are scaled to every free cube: within
    25 % of the pairs the plan builds."""
    from bvlos.workflow.area_plan import build_area_layers

    path = write_small_area(tmp_path, [OK_MISSION], '[link]\nmodel = "physical"')
    est = area_estimate(path)
    planned = build_area_layers(path).cube_towers.tower.size
    assert planned > 0
    assert abs(est.implicit.pairs - planned) <= 0.25 * planned


def test_info_says_when_the_kernels_must_be_compiled(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    """Without numba's cache of the kernels a paper-preset plan runs (search and visibility squares) ``bvlos info``
    adds their one-time compilation (9 + 3 s) as its own line; with it, it says they are cached."""
    import bvlos.workflow.estimate as estimate

    path = write_small_area(tmp_path, [OK_MISSION])
    from bvlos.io.area import read_area

    area = read_area(path)
    monkeypatch.setattr(estimate, "_cached", lambda module, name: False)
    cold = estimate.kernel_cache(area)
    assert cold.missing == ("search", "paper") and cold.seconds == 12.0
    assert cold.line().startswith("first run on this machine: about 12 s more to compile the kernels")
    monkeypatch.setattr(estimate, "_cached", lambda module, name: True)
    warm = estimate.kernel_cache(area)
    assert warm.missing == () and warm.line().startswith("numba kernels: compiled and cached")


def test_after_info_only_the_rsrp_layer_of_the_physical_model_is_left_to_compile(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    """``bvlos info`` of a physical area compiles the pairs' kernels for its sample, not the RSRP layer's: the plan
    then announces that group alone (2.5 s), not the physical model's 20 s again."""
    import bvlos.workflow.estimate as estimate
    from bvlos.io.area import read_area

    area = read_area(write_small_area(tmp_path, [OK_MISSION], extra='[link]\nmodel = "physical"\n'))
    monkeypatch.setattr(estimate, "_cached", lambda module, name: False)
    assert estimate.kernel_cache(area).missing == ("search", "physical", "rsrp layer")
    assert estimate.kernel_cache(area).seconds == 9.0 + 20.0 + 2.5
    monkeypatch.setattr(estimate, "_cached", lambda module, name: name != "_best_pair_values")
    assert estimate.kernel_cache(area).missing == ("rsrp layer",)


def test_the_numba_cache_is_read_for_a_compiled_kernel() -> None:
    """``_cached`` reads numba's own index: the paper preset's kernels, once run (``cache=True`` writes them), are
    found; a function numba does not compile is not."""
    from bvlos.model.link import visible_links
    from bvlos.workflow.estimate import _cached

    visible_links(np.ones((2, 4, 4), bool), [1], [1], 10.0, "urban")
    assert _cached("bvlos.model.link", "_count_visible") is True
    assert _cached("bvlos.model.link", "_fill_visible") is True
    assert _cached("bvlos.plan.estimate", "count_pairs") is False


@pytest.mark.realdata
@pytest.mark.slow
def test_bvlos_info_pairs_on_helsinki_real_agree_with_the_plan(real_data: Path) -> None:
    """helsinki-real (operational preset, physical model, zones): the pairs ``bvlos info`` gives are within 25 % of
    the pairs the plan builds (825,098 before it counted the free cubes, 545,216 built)."""
    from bvlos.io.area import read_area
    from bvlos.workflow.area_plan import build_area_layers

    area = read_area(Path(__file__).resolve().parents[1] / "pipeline" / "areas" / "helsinki-real.toml")
    est = area_estimate(area)
    built = build_area_layers(area)
    planned = built.cube_towers.tower.size
    assert est.free_cubes == int(built.layers.free.sum())
    assert abs(est.implicit.pairs - planned) <= 0.25 * planned
