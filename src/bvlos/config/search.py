"""The area file's ``[search]``: how the route of each mission is searched, on the whole box or in a corridor.

Always present on an [`Area`][bvlos.config.area.Area] (its defaults when the file has none); ``bvlos route --search``
and ``plan_area(search=...)`` override ``method``. docs/region.md explains the methods.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

from bvlos.errors import InputError

#: ``[search] method``: ``auto`` (A* on the box when it fits in memory, else the corridor), ``astar`` (A* with the
#: bounds of [`bvlos.plan.bound`][bvlos.plan.bound] on the whole box: Dijkstra's routes), ``dijkstra`` (the plain
#: search, bidirectional for one goal: for comparison), ``corridor`` (coarse to fine: the box is planned on a coarse
#: grid, then each mission on the fine grid of the tiles within ``corridor_m`` of its coarse route).
SEARCH_METHODS: tuple[str, ...] = ("auto", "astar", "dijkstra", "corridor")
#: The keys of ``[search]``.
SEARCH_KEYS: tuple[str, ...] = ("method", "corridor_m", "coarse_cell_m", "tile_m", "max_widenings")


@dataclass(frozen=True)
class SearchSettings:
    """``[search]``; see the module docstring.

    Attributes
    ----------
    method
        one of [`SEARCH_METHODS`][bvlos.config.search.SEARCH_METHODS] (``auto`` by default).
    corridor_m
        the corridor's half-width around the coarse route, metres (500 by default).
    coarse_cell_m
        the cell size of the coarse plan, metres (None: 4 × the area's ``cell_size_m``, at least 40 m).
    tile_m
        the side of a tile, metres (the unit the corridor is built and cached in; 500 by default, rounded to whole
        cells).
    max_widenings
        how many times a corridor is widened where the fine route touches its edge (or doubled when it holds no route;
        2 by default).
    """

    method: str = "auto"
    corridor_m: float = 500.0
    coarse_cell_m: float | None = None
    tile_m: float = 500.0
    max_widenings: int = 2

    def __post_init__(self) -> None:
        problems = [f"{key}: {text}" for key, text in search_problems(self.__dict__)]
        if problems:
            raise InputError("[search] " + "; ".join(problems))

    def coarse_cell(self, cell_size_m: float) -> float:
        """The coarse plan's cell size, metres."""
        return self.coarse_cell_m if self.coarse_cell_m is not None else max(4.0 * cell_size_m, 40.0)


def search_problems(table: dict[str, Any]) -> list[tuple[str, str]]:
    """The problems of ``[search]``'s values as (key, text); unknown keys are the parser's business."""
    problems: list[tuple[str, str]] = []
    method = table.get("method", "auto")
    if method not in SEARCH_METHODS:
        problems.append(("method", f"{method!r} is not one of {', '.join(map(repr, SEARCH_METHODS))}"))
    for key in ("corridor_m", "coarse_cell_m", "tile_m"):
        value = table.get(key)
        if value is None:
            continue
        if isinstance(value, bool) or not isinstance(value, int | float) or not math.isfinite(value) or value <= 0:
            problems.append((key, f"{value!r} must be a number of metres greater than 0"))
    value = table.get("max_widenings", 2)
    if isinstance(value, bool) or not isinstance(value, int) or value < 0:
        problems.append(("max_widenings", f"{value!r} must be a whole number >= 0"))
    return problems


def search_from_dict(table: dict[str, Any]) -> SearchSettings:
    """``[search]`` (known keys only, values checked by [`search_problems`][bvlos.config.search.search_problems])."""
    kwargs: dict[str, Any] = {}
    for key in ("corridor_m", "coarse_cell_m", "tile_m"):
        if key in table:
            kwargs[key] = float(table[key])
    for key in ("method", "max_widenings"):
        if key in table:
            kwargs[key] = table[key]
    return SearchSettings(**kwargs)
