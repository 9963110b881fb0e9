"""Read OpenCelliD cell exports (CSV with or without header, optionally gzip-compressed).

Filtering (radio, mcc, net, samples, last update) is a separate, pure step:
:class:`bvlos.ingest.towers.CellFilter` and :func:`bvlos.ingest.towers.filter_tower_rows`.
"""

from __future__ import annotations

import gzip
import logging
import warnings
from pathlib import Path

import numpy as np
import pandas as pd

from bvlos.errors import InputError, RowsDroppedWarning

log = logging.getLogger(__name__)

COLUMNS = [
    "radio",
    "mcc",
    "net",
    "area",
    "cell",
    "unit",
    "lon",
    "lat",
    "range",
    "samples",
    "changeable",
    "created",
    "updated",
    "averageSignal",
]


def _first_line(path: Path) -> str:
    opener = gzip.open if path.suffix == ".gz" else open
    with opener(path, "rt", encoding="utf-8", errors="replace") as f:  # type: ignore[operator]
        return f.readline()


def read_opencellid(path: Path) -> pd.DataFrame:
    """One row per radio cell of an OpenCelliD export.

    Parameters
    ----------
    path
        ``.csv`` or ``.csv.gz``, with the header row (``radio,mcc,net,...``) or without it
        (country exports), columns :data:`COLUMNS`.

    Returns
    -------
    pandas.DataFrame
        the OpenCelliD columns (``lon``/``lat`` float64 WGS 84 degrees, ``range`` metres,
        ``created``/``updated`` unix seconds), ``source_id`` (``radio-mcc-net-area-cell``) and
        ``source`` (``opencellid``). Rows without a valid position are dropped (counted, warned
        with :class:`bvlos.errors.DataWarning`).
    """
    try:
        first = _first_line(path)
    except (OSError, EOFError) as exc:
        raise InputError(f"{path}: cannot read the OpenCelliD file ({exc})") from None
    has_header = first.lower().startswith("radio,")
    try:
        frame = pd.read_csv(
            path,
            header=0 if has_header else None,
            names=None if has_header else COLUMNS,
            compression="infer",
            dtype={"radio": str},
            low_memory=False,
        )
    except (OSError, ValueError, pd.errors.ParserError) as exc:
        raise InputError(f"{path}: cannot parse the OpenCelliD CSV ({exc})") from None
    missing = [c for c in ("radio", "mcc", "net", "area", "cell", "lon", "lat") if c not in frame]
    if missing:
        raise InputError(f"{path}: OpenCelliD CSV lacks column(s) {', '.join(missing)}; expected {','.join(COLUMNS)}")
    lon = pd.to_numeric(frame["lon"], errors="coerce")
    lat = pd.to_numeric(frame["lat"], errors="coerce")
    ok = lon.between(-180, 180) & lat.between(-90, 90)
    if (~ok).any():
        warnings.warn(
            f"{path}: {int((~ok).sum()):,} rows without a valid lon/lat dropped", RowsDroppedWarning, stacklevel=2
        )
    frame = frame[ok].copy()
    frame["lon"], frame["lat"] = lon[ok].astype(float), lat[ok].astype(float)
    ids = frame[["radio", "mcc", "net", "area", "cell"]].astype(str)
    frame["source_id"] = ids["radio"] + "-" + ids["mcc"] + "-" + ids["net"] + "-" + ids["area"] + "-" + ids["cell"]
    frame["source"] = "opencellid"
    log.info("%s: %s OpenCelliD rows", path.name, f"{len(frame):,}")
    return frame.reset_index(drop=True).astype({"lon": np.float64, "lat": np.float64})
