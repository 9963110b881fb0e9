"""Errors and warnings of bvlos.

Every error the user can cause is a [`BvlosError`][bvlos.errors.BvlosError]; the CLI prints it as one line and
exits with status 2. The subclasses also inherit the matching builtin, so callers can catch
either (as rasterio does).
"""

from __future__ import annotations

from collections.abc import Iterable
from typing import NamedTuple


class BvlosError(Exception):
    """Root of every error bvlos raises on purpose."""


class InputError(BvlosError, ValueError):
    """An area file, a data source or a mission is wrong; the message says where and how to fix it."""


class Problem(NamedTuple):
    """One problem of a value: the field it belongs to (``key``, ``""`` for the value as a whole) and the text
    shown to the user, which names that field itself (``"max_towers = 0 must be ..."``)."""

    key: str
    text: str


class ProblemsError(InputError):
    """An [`InputError`][bvlos.errors.InputError] of several problems, each with the field it belongs to.

    The message is ``prefix`` and the texts joined by ``"; "``; ``problems`` keeps them apart, so a caller that
    knows where each field came from (the area file's TOML key of a parameter) places each problem by its
    ``key``, never by reading the text.
    """

    def __init__(self, prefix: str, problems: Iterable[Problem]) -> None:
        self.prefix = prefix
        self.problems = tuple(problems)
        super().__init__(prefix + "; ".join(problem.text for problem in self.problems))

    def __reduce__(self) -> tuple[type[ProblemsError], tuple[str, tuple[Problem, ...]]]:
        return type(self), (self.prefix, self.problems)


def raise_problems(prefix: str, problems: Iterable[Problem]) -> None:
    """Raise one [`ProblemsError`][bvlos.errors.ProblemsError] of every problem collected, if there is any."""
    problems = tuple(problems)
    if problems:
        raise ProblemsError(prefix, problems)


class NoRouteError(BvlosError, LookupError):
    """A mission has no route: no tower at its start or goal, or no path between them."""


class DataWarning(UserWarning):
    """A recoverable problem in a data source (a row dropped, a geometry repaired); counted in the log.

    The specific classes below say which kind; misuse of the API (wrong shapes or types) raises
    ``ValueError`` / ``TypeError`` instead, so a bug never looks like a problem of the user's data.
    """


class GeometryRepairedWarning(DataWarning):
    """Invalid geometries were repaired (``make_valid``) or dropped."""


class VerticalReferenceWarning(DataWarning):
    """A vertical limit's reference was assumed (AMSL or no reference read as above ground)."""


class RowsDroppedWarning(DataWarning):
    """Source rows or objects were left out (unreadable values, missing coordinates)."""


class ZoneNotPlacedWarning(DataWarning):
    """A blocking no-fly zone reaches the box but was burnt into none of its cells."""


class PartialFeatureWarning(DataWarning):
    """OSM objects the extract cut at its edge were kept from what it has (ways closed from the nodes present,
    multipolygons assembled from the members present)."""


class BuildingNodeWarning(DataWarning):
    """Buildings mapped as a single node were given a default footprint."""


class CoverageWarning(DataWarning):
    """The box reaches beyond the area a source covers (an OSM extract's bounds): no data there is not
    the same as nothing there."""


class FenceWarning(DataWarning):
    """A no-fly zone near a route was left out of its plan's geofence (the vertex budget, or the route
    passes within the fence clearance); the message names the zone, the mission and the reason."""


class UncreditedSourceWarning(DataWarning):
    """A source of the area nothing credits (no known format or file, no ``[sources.attribution]`` line): the
    outputs name it by its file name instead ([`bvlos.export.attribution`][bvlos.export.attribution])."""


#: Log level of the few lines a command shows by default that are not warnings (between INFO and WARNING): the
#: one-time compilation notice, the "wrote" line. The CLI shows WARNING and NOTICE by default, INFO under ``-v``.
NOTICE = 25
