"""The missions' search in the stage store: a second run with the same graph and missions takes the routes from it,
any change that reaches the search searches again, and a stored entry that does not fit is replaced."""

from __future__ import annotations

import logging
from pathlib import Path

import pytest

import bvlos
import bvlos.workflow.area_plan as area_plan
from bvlos.workflow.area_plan import build_plan_stages, search_missions
from bvlos.workflow.cache import StageCache
from bvlos.workflow.stage_runner import search_key
from conftest import OK_MISSION, write_small_area
from test_time_planning import WEEKDAYS_10_11, ed269_zone_file

SECOND_MISSION = ("row-3-back", (12, 3, 20.0), (4, 3, 30.0))


def routes_of(plan: bvlos.AreaPlan) -> list[tuple[list[list[int]], list[int], float]]:
    return [(r.route.cells.tolist(), r.route.towers.tolist(), r.route.weighted_cost) for r in plan.results if r.route]


def no_search(*args: object, **kwargs: object) -> None:
    raise AssertionError("searched although the store holds this search")


def test_a_second_run_takes_the_routes_from_the_store(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    area = write_small_area(tmp_path / "a", [OK_MISSION, SECOND_MISSION])
    cache = tmp_path / "cache"
    fresh = bvlos.plan_area(area)
    first = bvlos.plan_area(area, cache=cache)
    monkeypatch.setattr(area_plan, "solve_missions", no_search)
    second = bvlos.plan_area(area, cache=cache)
    assert len(routes_of(fresh)) == 2
    assert routes_of(first) == routes_of(fresh) and routes_of(second) == routes_of(fresh)
    assert [r.search.reused for r in first.results] == [False, False]
    assert [r.search.reused for r in second.results] == [True, True]
    assert [r.search.settled for r in second.results] == [r.search.settled for r in first.results]
    assert [r.status for r in second.results] == [r.status for r in fresh.results]


@pytest.mark.parametrize(
    "change",
    [
        ("[objective]\nhandover = 0.5", None),  # a setting the graph weighs
        ("", ("row-3-to-8", (12, 3, 20.0), (8, 6, 30.0))),  # another mission
        ("[flight]\ncorner_cutting = false", None),  # a flight rule
    ],
    ids=["objective", "mission", "flight-rule"],
)
def test_a_change_that_reaches_the_search_searches_again(tmp_path: Path, change: tuple[str, object]) -> None:
    extra, mission = change
    cache = tmp_path / "cache"
    bvlos.plan_area(write_small_area(tmp_path / "a", [OK_MISSION, SECOND_MISSION]), cache=cache)
    changed = write_small_area(tmp_path / "a", [OK_MISSION, mission or SECOND_MISSION], extra=extra)
    second = bvlos.plan_area(changed, cache=cache)
    assert [r.search.reused for r in second.results] == [False, False]
    assert routes_of(second) == routes_of(bvlos.plan_area(changed))


def test_a_stored_search_that_does_not_fit_is_replaced(tmp_path: Path, caplog: pytest.LogCaptureFixture) -> None:
    """An entry under the search's key that holds no result per mission (signed: not a forgery, a bug) is removed
    with a warning, the missions are searched and the entry stored again."""
    area = write_small_area(tmp_path / "a", [OK_MISSION])
    store = StageCache(tmp_path / "cache")
    stages = build_plan_stages(area, cache=store)
    assert stages.graph_key is not None
    key = search_key(stages.graph_key, stages.area, list(stages.ends))
    store.put("search", key, [])
    with caplog.at_level(logging.WARNING, logger="bvlos"):
        (result,) = search_missions(stages)
    assert "does not hold the results of its missions (0 results for 1 missions)" in caplog.text
    assert not result.search.reused and result.route is not None
    (again,) = search_missions(stages)
    assert again.search.reused and again.route.cells.tolist() == result.route.cells.tolist()


def test_a_search_with_timed_zones_is_not_stored(tmp_path: Path) -> None:
    """The time-aware search depends on each mission's departure: it is run every time."""
    folder = tmp_path / "timed"
    area = write_small_area(folder, [OK_MISSION])
    ed269_zone_file(folder / "timed.json", WEEKDAYS_10_11)
    area.write_text(area.read_text().replace('no_fly = ["nofly.geojson"]', 'no_fly = ["timed.json"]'))
    cache = tmp_path / "cache"
    bvlos.plan_area(area, cache=cache)
    second = bvlos.plan_area(area, cache=cache)
    assert second.cache_hits["pairs"] and not second.results[0].search.reused
    assert not (cache / "search").exists()


def test_a_search_of_some_missions_ignores_the_others(tmp_path: Path) -> None:
    """A batch's mission tasks search a start group each (`search_missions(stages, [i])`): another mission of the
    area changed does not make that search miss, the searched one changed does."""
    store = StageCache(tmp_path / "cache")
    first = build_plan_stages(write_small_area(tmp_path / "a", [OK_MISSION, SECOND_MISSION]), cache=store)
    (before,) = search_missions(first, [0])
    other = ("row-3-to-8", (12, 3, 20.0), (8, 6, 30.0))
    changed = build_plan_stages(write_small_area(tmp_path / "a", [OK_MISSION, other]), cache=store)
    (after,) = search_missions(changed, [0])
    assert not before.search.reused and after.search.reused
    assert after.route.cells.tolist() == before.route.cells.tolist()
    (moved,) = search_missions(changed, [1])
    assert not moved.search.reused
