"""What planning an area will take, without planning it (``bvlos info AREA_FILE``).

:func:`area_estimate` reads the area file and its tower sources (not the buildings, zones or population), and
estimates the pairs, the peak memory and the time of :func:`bvlos.plan_area` with
:func:`bvlos.plan.estimate.estimate_area` (the free cubes' share taken as that of the benchmark city).
"""

from __future__ import annotations

import logging
from dataclasses import dataclass
from pathlib import Path

from bvlos.config.area import OSM, Area
from bvlos.io.area import read_area
from bvlos.plan.estimate import Estimate, estimate_area
from bvlos.workflow.estimate import available_memory
from bvlos.workflow.inputs import Inputs, read_tower_rows
from bvlos.workflow.layers import build_towers

log = logging.getLogger(__name__)


@dataclass(frozen=True)
class AreaEstimate:
    """An area, its towers and what planning it will take.

    Attributes
    ----------
    area
        the area file as read.
    towers
        towers serving the box (from the OpenCelliD / OSM files named; None when they come from ``"osm"``,
        the buildings' source, which is not read here).
    implicit, explicit
        the estimates of ``plan_area`` (implicit search) and of the explicit CSR graph.
    available_bytes
        the machine's available memory (None where unknown).
    """

    area: Area
    towers: int | None
    implicit: Estimate
    explicit: Estimate
    available_bytes: int | None

    def lines(self) -> list[str]:
        """The report ``bvlos info`` prints."""
        grid, area = self.area.grid, self.area
        h, m, n = grid.shape3d
        link = area.link.model
        if area.link.physical is not None and link == "physical":
            p = area.link.physical
            link += f" (max_towers {p.max_towers if p.max_towers is not None else 'all'}, {p.line_of_sight})"
        out = [
            f"area {area.name}: {n:,} x {m:,} cells x {h} levels of {grid.cell_size:g} m "
            f"({n * grid.cell_size / 1000:.3g} x {m * grid.cell_size / 1000:.3g} km, ceiling {h * grid.cell_size:g} m)",
            f"link model: {link}; towers serving the box: "
            + (f"{self.towers:,}" if self.towers is not None else "unknown (from the buildings' OSM source)"),
            f"plan (implicit search): {self.implicit}",
            f"explicit CSR graph (reference): {self.explicit}",
        ]
        if self.available_bytes is not None:
            fits = "fits" if self.implicit.bytes <= self.available_bytes else "does NOT fit"
            out.append(f"memory available: {self.available_bytes / 2**30:.1f} GiB: the plan {fits}")
        return out


def area_estimate(area: Area | str | Path) -> AreaEstimate:
    """Estimate what :func:`bvlos.plan_area` will take for an area, reading only its tower sources.

    Raises
    ------
    InputError
        a bad area file or tower source.
    """
    if not isinstance(area, Area):
        area = read_area(area)
    towers = None
    if OSM not in area.sources.towers:
        towers = build_towers(area, Inputs(tower_rows=read_tower_rows(area, None)))
    implicit = estimate_area(area, towers)
    explicit = estimate_area(area, towers, search="explicit")
    return AreaEstimate(
        area=area, towers=None if towers is None else len(towers), implicit=implicit, explicit=explicit,
        available_bytes=available_memory(),
    )  # fmt: skip
