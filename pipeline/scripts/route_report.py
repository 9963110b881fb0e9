"""Measure the routes of an output folder as an operator would judge them; prints a Markdown table.

    python pipeline/scripts/route_report.py build/helsinki [build/helsinki-paper ...]

Per route: horizontal length over the straight line, total cruise climb, waypoints (points of the plan),
the shortest inner cruise leg, the lowest cruise altitude, plan-view self-crossings, corner cuts (moves of
the cell path whose block {x, x+dx} × {y, y+dy} × {z, z+dz} holds a cube that is not free, read from
layers/free.tif), whether the take-off and landing start on the ground, and the dependability.
"""

from __future__ import annotations

import json
import sys
from pathlib import Path

import numpy as np
import rasterio
from pyproj import Transformer

from bvlos.plan.flight import self_crossings


def corner_cuts(cells: np.ndarray, free: np.ndarray) -> int:
    """Moves whose block holds a cube that is not free (free: bool (h, m, n); cells (x, y, z), z from 1)."""
    count = 0
    for a, b in zip(cells[:-1], cells[1:], strict=True):
        xs, ys, zs = sorted({a[0], b[0]}), sorted({a[1], b[1]}), sorted({a[2], b[2]})
        block = free[zs[0] - 1 : zs[-1], ys[0] : ys[-1] + 1, xs[0] : xs[-1] + 1]
        count += int(not block.all())
    return count


def report(folder: Path) -> list[dict[str, object]]:
    routes = json.loads((folder / "routes.geojson").read_text())
    with rasterio.open(folder / "layers" / "free.tif") as src:
        free, crs = src.read().astype(bool), src.crs
    to_grid = Transformer.from_crs("EPSG:4326", crs, always_xy=True)
    rows = []
    for f in routes["features"]:
        p, g = f["properties"], f["geometry"]
        if g is None:
            rows.append({"area": folder.name, "mission": p["mission"], "status": p["status"]})
            continue
        c = np.array(g["coordinates"], dtype=float)
        x, y = to_grid.transform(c[:, 0], c[:, 1])
        xyz = np.column_stack([x, y, c[:, 2]])
        kinds = p.get("leg_kinds") or ["cruise"] * (len(c) - 1)
        cruise = np.array([k == "cruise" for k in kinds])
        dz = np.diff(xyz[:, 2])
        if "waypoint" in p:
            wp = np.array(p["waypoint"])
        else:  # before the flown line: the plan's waypoints were the cell path's turning points
            steps = np.diff(np.array(p["cells"]), axis=0)
            wp = np.zeros(len(c), dtype=bool)
            wp[[0, -1]] = True
            wp[1:-1] = (steps[1:] != steps[:-1]).any(axis=1)
        idx = np.flatnonzero(wp)
        legs = np.linalg.norm(np.diff(xyz[idx], axis=0), axis=1)
        legs = legs[[kinds[min(i, len(kinds) - 1)] == "cruise" for i in idx[:-1]]]  # cruise legs only
        inner = legs[1:-1] if legs.size > 2 else legs  # the first and last cruise legs are the ends
        horizontal = float(np.linalg.norm(np.diff(xyz[:, :2], axis=0), axis=1).sum())
        cruise_pts = np.unique(np.r_[np.flatnonzero(cruise), np.flatnonzero(cruise) + 1])
        rows.append({
            "area": folder.name,
            "mission": p["mission"],
            "status": p["status"],
            "length / straight": round(horizontal / float(np.linalg.norm(xyz[-1, :2] - xyz[0, :2])), 2),
            "climb m": round(float(dz[cruise][dz[cruise] > 0].sum()), 0),
            "waypoints": int(wp.sum()),
            "cells": len(p["cells"]),
            "shortest inner cruise leg m": round(float(inner.min()), 1) if inner.size else None,
            "lowest cruise m": round(float(xyz[cruise_pts, 2].min()), 0),
            "self-crossings": self_crossings(xyz),
            "corner cuts": corner_cuts(np.array(p["cells"]), free),
            "ends on ground": kinds[0] == "takeoff" and kinds[-1] == "landing",
            "dependability": f"{p['dependability']:.3g}",
            "flown": f"{p.get('flown_dependability', float('nan')):.3g}",
        })  # fmt: skip
    return rows


def main(folders: list[str]) -> None:
    rows = [r for f in folders for r in report(Path(f))]
    keys = list(dict.fromkeys(k for r in rows for k in r))
    print("| " + " | ".join(keys) + " |")
    print("|" + "---|" * len(keys))
    for r in rows:
        print("| " + " | ".join(str(r.get(k, "")) for k in keys) + " |")


if __name__ == "__main__":
    main(sys.argv[1:])
