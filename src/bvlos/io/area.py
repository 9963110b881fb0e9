"""Read an area file (TOML)."""

from __future__ import annotations

import tomllib
from pathlib import Path

from bvlos.config.area import Area
from bvlos.config.parse import area_from_dict
from bvlos.errors import InputError


def read_area(path: str | Path) -> Area:
    """Parse and validate the area file at ``path``."""
    path = Path(path)
    try:
        text = path.read_text(encoding="utf-8")
    except FileNotFoundError:
        raise InputError(f"{path}: area file not found") from None
    except (OSError, UnicodeDecodeError) as exc:
        raise InputError(f"{path}: cannot read the area file ({exc})") from None
    try:
        data = tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        raise InputError(f"{path}: not valid TOML ({exc})") from None
    return area_from_dict(data, path.resolve())
