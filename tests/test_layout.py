"""The package's imports run one way: errors/grid/helpers -> config -> io | model -> ingest -> plan -> workflow
-> export -> cli (read "A -> B" as "B may import A, never the reverse"); io and model never import each other.

Every ``import`` statement of ``src/bvlos`` is checked, nested ones included.
"""

from __future__ import annotations

import ast
from pathlib import Path

import pytest

SRC = Path(__file__).resolve().parents[1] / "src" / "bvlos"

#: Rank of each part of the package; a module may import its own part and parts of a lower rank.
RANKS = {
    "_version": 0,
    "errors": 0,
    "grid": 0,
    "geometry": 0,
    "raster": 0,
    "osmtags": 0,
    "faults": 0,
    "config": 1,
    "io": 2,
    "model": 2,
    "ingest": 3,
    "plan": 4,
    "workflow": 5,
    "export": 6,
    "cli": 7,
    "__init__": 8,
}
#: The parts a part must never import although their rank is lower or equal (siblings).
FORBIDDEN = {"io": {"model"}, "model": {"io"}, "ingest": {"io"}}


def _part(module: str) -> str:
    parts = module.split(".")
    return parts[1] if len(parts) > 1 else "__init__"


def _imports() -> list[tuple[str, str, int]]:
    out = []
    for path in sorted(SRC.rglob("*.py")):
        rel = path.relative_to(SRC.parent).with_suffix("")
        module = ".".join(rel.parts).removesuffix(".__init__")
        for node in ast.walk(ast.parse(path.read_text(encoding="utf-8"))):
            if isinstance(node, ast.ImportFrom) and node.module and node.level == 0:
                names = [node.module]
            elif isinstance(node, ast.Import):
                names = [a.name for a in node.names]
            else:
                continue
            out += [(module, n, node.lineno) for n in names if n == "bvlos" or n.startswith("bvlos.")]
    return out


def test_every_part_has_a_rank() -> None:
    parts = {p.stem if p.is_file() else p.name for p in SRC.iterdir() if p.suffix == ".py" or p.is_dir()}
    assert parts - {"__pycache__"} <= set(RANKS) | {"__main__"}


def test_imports_run_one_way() -> None:
    wrong = []
    for module, target, line in _imports():
        here, there = _part(module), _part(target)
        if here == there:
            continue
        if target == "bvlos" and module != "bvlos":
            if here != "cli":  # only the CLI may use the package face (for __version__)
                wrong.append(f"{module}:{line} imports the package face 'bvlos'")
            continue
        if RANKS[there] > RANKS[here] or (RANKS[there] == RANKS[here] and RANKS[here] > 0):
            wrong.append(f"{module}:{line} imports {target} ({there} is not below {here})")
        elif there in FORBIDDEN.get(here, set()):
            wrong.append(f"{module}:{line} imports {target} ({here} never imports {there})")
    assert not wrong, "imports that run uphill:\n" + "\n".join(wrong)


def test_private_names_stay_private() -> None:
    """No module imports another module's ``_private`` name: names other modules use are public."""
    wrong = []
    for path in sorted(SRC.rglob("*.py")):
        for node in ast.walk(ast.parse(path.read_text(encoding="utf-8"))):
            if isinstance(node, ast.ImportFrom) and (node.module or "").startswith("bvlos"):
                wrong += [f"{path.name}: {node.module}.{a.name}" for a in node.names if a.name.startswith("_")]
    assert not [w for w in wrong if not w.endswith("__version__")], wrong


@pytest.mark.parametrize(
    ("module", "target", "expected"),
    [
        ("bvlos.config.area", "bvlos.ingest.nofly", "uphill"),
        ("bvlos.io.osm", "bvlos.ingest.obstacles", "uphill"),
        ("bvlos.model.pairs", "bvlos.io.raster", "sibling"),
        ("bvlos.workflow.layers", "bvlos.ingest.nofly", "ok"),
    ],
)
def test_the_check_catches_what_it_should(module: str, target: str, expected: str) -> None:
    here, there = _part(module), _part(target)
    uphill = RANKS[there] > RANKS[here] or (RANKS[there] == RANKS[here] and RANKS[here] > 0 and here != there)
    sibling = there in FORBIDDEN.get(here, set())
    assert {"uphill": uphill and not sibling, "sibling": sibling, "ok": not uphill and not sibling}[expected]


def test_api_misuse_is_not_a_user_error():
    """Wrong shapes reach callers as plain ValueError, never as the InputError the CLI shows as a data problem."""
    import numpy as np

    import bvlos
    from bvlos.model.viewshed import Viewshed
    from bvlos.plan.cubetowers import CubeTowers

    with pytest.raises(ValueError) as err:
        Viewshed(np.zeros((2, 2, 2)), 10.0)
    assert not isinstance(err.value, bvlos.InputError)
    with pytest.raises(ValueError) as err:
        CubeTowers.from_pairs((1, 2, 2), np.array([0, 1]), np.array([0]), np.array([0.5]))
    assert not isinstance(err.value, bvlos.InputError)
