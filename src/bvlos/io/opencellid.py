"""Read OpenCelliD cell exports (CSV with or without header, optionally gzip-compressed).

Filtering (radio, mcc, net, samples, last update) is a separate, pure step:
[`bvlos.ingest.towers.CellFilter`][bvlos.config.rules.CellFilter] and
[`bvlos.ingest.towers.filter_tower_rows`][bvlos.ingest.towers.filter_tower_rows].
"""

from __future__ import annotations

import gzip
import logging
import re
import warnings
from pathlib import Path

import numpy as np
import pandas as pd

from bvlos.errors import InputError, RowsDroppedWarning
from bvlos.limits import check_decompressed

log = logging.getLogger(__name__)

_SEP_NAMES = {",": "comma", ";": "semicolon", "\t": "tab"}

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

#: Optional antenna columns of a CSV with a header row: name -> (lowest, highest, whether the highest is excluded,
#: what the value is). A row without a value (an empty field) gets NaN: the model's default.
SITE_COLUMNS: dict[str, tuple[float, float, bool, str]] = {
    "azimuth_deg": (0.0, 360.0, True, "the sector's boresight, degrees clockwise from north, 0 <= value < 360"),
    "downtilt_deg": (-10.0, 30.0, False, "the downtilt below the horizon, degrees, -10 to 30"),
    "height_m": (0.0, 1000.0, False, "the antenna height above ground, metres, 0 to 1000"),
    "power_dbm": (0.0, 60.0, False, "the total transmit power of the cell, dBm, 0 to 60"),
}
#: The optional carrier band label (text such as ``3``, ``B20`` or ``n78``, upper-cased; empty = unknown).
BAND_COLUMN = "band"


def _first_lines(path: Path, count: int = 2) -> list[str]:
    opener = gzip.open if path.suffix == ".gz" else open
    with opener(path, "rt", encoding="utf-8", errors="replace") as f:  # type: ignore[operator]
        return [line for _, line in zip(range(count), f, strict=False)]


def _dialect(lines: list[str]) -> tuple[str, str]:
    """(delimiter, decimal mark) of a CSV from its first lines: comma, semicolon or tab; a semicolon or tab
    file whose numbers have a decimal comma (``24,94``) reads with ``decimal=","``."""
    first = lines[0] if lines else ""
    counts = {sep: first.count(sep) for sep in (",", ";", "\t")}
    sep = max(counts, key=lambda k: counts[k]) if any(counts.values()) else ","
    if sep == ",":
        return ",", "."
    sample = "".join(lines[1:] if len(lines) > 1 else lines)
    return sep, ("," if re.search(r"\d,\d", sample) else ".")


def read_opencellid(path: Path) -> pd.DataFrame:
    """One row per radio cell of an OpenCelliD export.

    Parameters
    ----------
    path
        ``.csv`` or ``.csv.gz``, with the header row (``radio,mcc,net,...``) or without it
        (country exports), columns [`COLUMNS`][bvlos.io.opencellid.COLUMNS].

    Returns
    -------
    pandas.DataFrame
        the OpenCelliD columns (``lon``/``lat`` float64 WGS 84 degrees, ``range`` metres,
        ``created``/``updated`` unix seconds), ``source_id`` (``radio-mcc-net-area-cell``) and
        ``source`` (``opencellid``); the antenna columns [`SITE_COLUMNS`][bvlos.io.opencellid.SITE_COLUMNS]
        (float64, NaN where the file has no value or no such column) and ``band`` (str, None where unknown).
        Rows without a valid position are dropped (counted, warned with
        [`bvlos.errors.DataWarning`][bvlos.errors.DataWarning]).

    Raises
    ------
    InputError
        an antenna value that is not a number or lies outside its range, naming the file, the column and the line.
    """
    if path.suffix == ".gz":
        check_decompressed(path, "OpenCelliD file")
    try:
        lines = _first_lines(path)
    except (OSError, EOFError) as exc:
        raise InputError(f"{path}: cannot read the OpenCelliD file ({exc})") from None
    sep, decimal = _dialect(lines)
    first = lines[0] if lines else ""
    has_header = first.lower().lstrip("\ufeff").startswith("radio" + sep)
    try:
        frame = pd.read_csv(
            path,
            sep=sep,
            decimal=decimal,
            header=0 if has_header else None,
            names=None if has_header else COLUMNS,
            compression="infer",
            dtype={"radio": str, BAND_COLUMN: str, **dict.fromkeys(SITE_COLUMNS, str)},  # checked as written
            low_memory=False,
        )
    except (OSError, ValueError, pd.errors.ParserError) as exc:
        raise InputError(f"{path}: cannot parse the OpenCelliD CSV ({exc})") from None
    dialect = f"read as {_SEP_NAMES[sep]}-separated" + (" with decimal commas" if decimal == "," else "")
    missing = [c for c in ("radio", "mcc", "net", "area", "cell", "lon", "lat") if c not in frame]
    if missing:
        found = ", ".join(map(str, list(frame.columns)[:20]))
        raise InputError(
            f"{path}: OpenCelliD CSV lacks column(s) {', '.join(missing)} ({dialect}; columns found: {found}); "
            f"expected {','.join(COLUMNS)}"
        )
    lon = pd.to_numeric(frame["lon"], errors="coerce")
    lat = pd.to_numeric(frame["lat"], errors="coerce")
    ok = lon.between(-180, 180) & lat.between(-90, 90)
    if len(frame) and not ok.any():
        head = "header row" if has_header else "no header row"
        raise InputError(
            f"{path}: none of the {len(frame):,} rows has a valid lon/lat ({dialect}, {head}; first line "
            f"{first.strip()[:100]!r}); "
            f"give lon and lat in degrees, as OpenCelliD exports them (comma-separated, decimal point)"
        )
    if (~ok).any():
        warnings.warn(
            f"{path}: {int((~ok).sum()):,} rows without a valid lon/lat dropped", RowsDroppedWarning, stacklevel=2
        )
    _site_columns(frame, path, first_line=2 if has_header else 1, decimal=decimal)
    frame = frame[ok].copy()
    frame["lon"], frame["lat"] = lon[ok].astype(float), lat[ok].astype(float)
    ids = frame[["radio", "mcc", "net", "area", "cell"]].astype(str)
    frame["source_id"] = ids["radio"] + "-" + ids["mcc"] + "-" + ids["net"] + "-" + ids["area"] + "-" + ids["cell"]
    frame["source"] = "opencellid"
    log.info("%s: %s OpenCelliD rows", path.name, f"{len(frame):,}")
    return frame.reset_index(drop=True).astype({"lon": np.float64, "lat": np.float64})


def _site_columns(frame: pd.DataFrame, path: Path, first_line: int, decimal: str) -> None:
    """Check and convert, in place, the optional antenna columns (NaN / None where absent); ``first_line`` is the
    file line of the first row (2 below a header), ``decimal`` the file's decimal mark."""
    for name, (low, high, open_high, what) in SITE_COLUMNS.items():
        if name not in frame:
            frame[name] = np.nan
            continue
        raw = frame[name].astype("string").str.strip()
        given = (raw.notna() & (raw != "")).fillna(False).astype(bool)
        text = raw.str.replace(",", ".", regex=False) if decimal == "," else raw
        value = pd.to_numeric(text, errors="coerce").astype(float)
        bad = given & ~(np.isfinite(value) & (value >= low) & ((value < high) if open_high else (value <= high)))
        if bad.any():
            i = int(np.flatnonzero(bad.to_numpy())[0])
            raise InputError(
                f"{path}: column {name}, line {first_line + i}: {str(raw.iloc[i]).strip()!r} is not {what}; "
                f"correct it or leave the field empty ({int(bad.sum()):,} such row(s))"
            )
        frame[name] = value.where(given, np.nan)
    if BAND_COLUMN in frame:
        band = frame[BAND_COLUMN].astype("string").str.strip().str.upper()
        known = (band.notna() & (band != "")).fillna(False).to_numpy(dtype=bool)
        labels = [b if k else None for b, k in zip(band.astype(object).tolist(), known, strict=True)]
        frame[BAND_COLUMN] = pd.Series(labels, index=frame.index, dtype=object)
    else:
        frame[BAND_COLUMN] = None
