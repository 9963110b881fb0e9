"""Read an area file (TOML)."""

from __future__ import annotations

from pathlib import Path

from bvlos.config.area import Area
from bvlos.config.parse import area_from_dict
from bvlos.limits import load_toml


def read_area(path: str | Path) -> Area:
    """Parse and validate the area file at ``path`` (within [`bvlos.limits`][bvlos.limits]: size, nesting,
    integers)."""
    path = Path(path)
    data = load_toml(path, "area file")
    return area_from_dict(data, path.resolve())
