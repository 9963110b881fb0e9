"""The package's imports run one way, and no modules import each other in a circle.

The layers are defined once, in ``[tool.bvlos.layers]`` of ``pyproject.toml``: errors/grid/helpers -> config ->
io | model -> ingest -> plan -> workflow -> export -> cli -> the package face (read "A -> B" as "B may import A,
never the reverse"); io and model never import each other, ingest never imports io.

Every ``import`` statement of ``src/bvlos`` is checked: nested ones (in functions) and ``if TYPE_CHECKING:`` ones
included, relative ones resolved. The layer check looks at the parts; the circle check looks at the modules, so
it also catches two modules of one part that import each other. The checkers are run on small synthetic packages
too, to show they catch what they should.
"""

from __future__ import annotations

import ast
import tomllib
from collections import deque
from collections.abc import Iterable, Mapping
from dataclasses import dataclass
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
SRC = ROOT / "src" / "bvlos"
PYPROJECT = ROOT / "pyproject.toml"


# --- the checkers ------------------------------------------------------------------------------------------------


@dataclass(frozen=True)
class Layers:
    """The rank of each part (0 = the base) and the lower parts a part must not import anyway."""

    ranks: Mapping[str, int]
    forbidden: Mapping[str, frozenset[str]]


def read_layers(pyproject: Path = PYPROJECT) -> Layers:
    """``[tool.bvlos.layers]`` of ``pyproject``: ``ranks`` a list of lines of parts, lowest first; ``forbidden``."""
    table = tomllib.loads(pyproject.read_text(encoding="utf-8"))["tool"]["bvlos"]["layers"]
    ranks: dict[str, int] = {}
    for rank, line in enumerate(table["ranks"]):
        for part in line:
            assert part not in ranks, f"{part!r} is ranked twice in [tool.bvlos.layers] of {pyproject}"
            ranks[part] = rank
    forbidden = {part: frozenset(others) for part, others in table.get("forbidden", {}).items()}
    return Layers(ranks, forbidden)


@dataclass(frozen=True)
class Import:
    """One imported module of the package: ``module`` imports ``target`` at ``where`` (``path:line``)."""

    module: str
    target: str
    where: str


def package_modules(root: Path) -> dict[str, Path]:
    """Dotted name -> file of every module under the package folder ``root`` (folders without ``__init__.py``
    included: Python imports them as namespace packages)."""
    out = {}
    for path in sorted(root.rglob("*.py")):
        rel = path.relative_to(root.parent).with_suffix("")
        out[".".join(rel.parts).removesuffix(".__init__")] = path
    return out


def _absolute(module: str, path: Path, node: ast.ImportFrom) -> str:
    """The absolute name of ``from <node.module> import ...`` written in ``module``, relative ones resolved."""
    if node.level == 0:
        return node.module or ""
    package = module if path.name == "__init__.py" else module.rpartition(".")[0]
    base = package.split(".")[: len(package.split(".")) - (node.level - 1)]
    return ".".join([*base, *([node.module] if node.module else [])])


def find_imports(root: Path) -> list[Import]:
    """Every import of a module of the package ``root`` (its folder) by a module of it, in file and line order.

    ``from a.b import c`` imports ``a.b.c`` when that is a module, else ``a.b``; a name that is no module (a typo,
    a folder) is kept as written, so the layer check still sees its part.
    """
    package = root.name
    modules = package_modules(root)
    out = []
    for module, path in modules.items():
        where = path.relative_to(root.parent).as_posix()
        for node in ast.walk(ast.parse(path.read_text(encoding="utf-8"), filename=str(path))):
            if isinstance(node, ast.ImportFrom):
                base = _absolute(module, path, node)
                names = {f"{base}.{a.name}" if f"{base}.{a.name}" in modules else base for a in node.names}
            elif isinstance(node, ast.Import):
                names = {a.name for a in node.names}
            else:
                continue
            out += [
                Import(module, name, f"{where}:{node.lineno}")
                for name in sorted(names)
                if name == package or name.startswith(package + ".")
            ]
    return sorted(out, key=lambda i: (i.where.split(":")[0], int(i.where.split(":")[1]), i.target))


def part_of(module: str) -> str:
    """The part of ``pkg.part.rest``: ``part``; of the package itself, ``__init__`` (the face)."""
    parts = module.split(".")
    return parts[1] if len(parts) > 1 else "__init__"


def uphill_imports(imports: Iterable[Import], layers: Layers) -> list[str]:
    """The imports that break the layers, one line each (``where: module imports target (why)``)."""
    wrong = []
    for i in imports:
        here, there = part_of(i.module), part_of(i.target)
        if here == there:
            continue
        unranked = [p for p in (here, there) if p not in layers.ranks]
        if unranked:
            why = f"{' and '.join(map(repr, unranked))} not in [tool.bvlos.layers] ranks"
        elif layers.ranks[there] > layers.ranks[here]:
            why = f"{there} is above {here}"
        elif layers.ranks[there] == layers.ranks[here] and layers.ranks[here] > 0:
            why = f"{there} and {here} are on one line: neither imports the other"
        elif there in layers.forbidden.get(here, ()):
            why = f"{here} never imports {there}"
        else:
            continue
        wrong.append(f"{i.where}: {i.module} imports {i.target} ({why})")
    return wrong


def import_cycles(imports: Iterable[Import]) -> list[list[Import]]:
    """The circles of the module graph: for every module on one, the shortest circle through it.

    Each circle is its list of imports, starting at its smallest module name; circles found from several of their
    modules are listed once. Sorted by length, then names.
    """
    graph: dict[str, dict[str, Import]] = {}
    for i in imports:
        if i.target != i.module:
            graph.setdefault(i.module, {}).setdefault(i.target, i)
    found: dict[tuple[str, ...], list[Import]] = {}
    for component in _strong_components(graph):
        for start in sorted(component):
            cycle = _shortest_cycle(graph, start, component)
            names = [e.module for e in cycle]
            turn = names.index(min(names))
            found.setdefault(tuple(names[turn:] + names[:turn]), cycle[turn:] + cycle[:turn])
    return [found[k] for k in sorted(found, key=lambda k: (len(k), k))]


def _strong_components(graph: Mapping[str, Mapping[str, Import]]) -> list[set[str]]:
    """The strongly connected components of more than one module (Tarjan, iterative)."""
    index: dict[str, int] = {}
    low: dict[str, int] = {}
    stack: list[str] = []
    on_stack: set[str] = set()
    out = []
    for root in sorted(graph):
        if root in index:
            continue
        work = [(root, iter(sorted(graph.get(root, {}))))]
        index[root] = low[root] = len(index)
        stack.append(root)
        on_stack.add(root)
        while work:
            node, children = work[-1]
            child = next(children, None)
            if child is None:
                work.pop()
                if work:
                    low[work[-1][0]] = min(low[work[-1][0]], low[node])
                if low[node] == index[node]:
                    component = set()
                    while True:
                        top = stack.pop()
                        on_stack.discard(top)
                        component.add(top)
                        if top == node:
                            break
                    if len(component) > 1:
                        out.append(component)
            elif child not in index:
                index[child] = low[child] = len(index)
                stack.append(child)
                on_stack.add(child)
                work.append((child, iter(sorted(graph.get(child, {})))))
            elif child in on_stack:
                low[node] = min(low[node], index[child])
    return out


def _shortest_cycle(graph: Mapping[str, Mapping[str, Import]], start: str, component: set[str]) -> list[Import]:
    """The shortest circle from ``start`` back to it within its component (breadth first)."""
    came: dict[str, Import] = {}
    queue = deque([start])
    while queue:
        node = queue.popleft()
        for child, edge in sorted(graph.get(node, {}).items()):
            if child not in component or child in came:
                continue
            came[child] = edge
            if child == start:
                path = [edge]
                while path[-1].module != start:
                    path.append(came[path[-1].module])
                return path[::-1]
            queue.append(child)
    raise AssertionError(f"{start} is on no circle of its component")  # unreachable for a strong component


def describe_cycle(cycle: list[Import]) -> str:
    """``a -> b (a.py:3) -> a (b.py:7)``: each module, and where the import that leads to it is written."""
    return " -> ".join([cycle[0].module, *(f"{e.target} ({e.where})" for e in cycle)])


# --- the package -------------------------------------------------------------------------------------------------


def test_every_part_has_a_rank() -> None:
    on_disk = {p.stem if p.is_file() else p.name for p in SRC.iterdir() if p.suffix == ".py" or p.is_dir()}
    on_disk = (on_disk - {"__pycache__"}) | {"__init__"}
    ranked = set(read_layers().ranks)
    assert on_disk == ranked, (
        f"parts without a rank: {sorted(on_disk - ranked)}; ranked, gone: {sorted(ranked - on_disk)}"
    )


def test_imports_run_one_way() -> None:
    wrong = uphill_imports(find_imports(SRC), read_layers())
    if wrong:
        lines = "\n".join(wrong)
        pytest.fail(f"imports that run uphill ([tool.bvlos.layers] of pyproject.toml):\n{lines}", pytrace=False)


def test_no_import_cycles() -> None:
    cycles = import_cycles(find_imports(SRC))
    if cycles:
        lines = "\n".join(describe_cycle(c) for c in cycles)
        pytest.fail(f"{len(cycles)} import circles (each line ends where it starts):\n{lines}", pytrace=False)


def test_private_names_stay_private() -> None:
    """No module imports another module's ``_private`` name: names other modules use are public."""
    wrong = []
    for path in sorted(SRC.rglob("*.py")):
        for node in ast.walk(ast.parse(path.read_text(encoding="utf-8"))):
            if isinstance(node, ast.ImportFrom) and (node.module or "").startswith("bvlos"):
                wrong += [f"{path.name}: {node.module}.{a.name}" for a in node.names if a.name.startswith("_")]
    assert not [w for w in wrong if not w.endswith("__version__")], wrong


# --- the checkers catch what they should -------------------------------------------------------------------------

#: A synthetic package ``pkg``: base <- low <- high, plus ``side`` on the line of ``low``.
PLANTED_LAYERS = Layers({"base": 0, "low": 1, "side": 1, "high": 2, "__init__": 3}, {"high": frozenset({"side"})})


def _package(tmp_path: Path, files: Mapping[str, str]) -> Path:
    """Writes ``files`` (path under ``pkg/`` -> source) and returns the package folder."""
    root = tmp_path / "pkg"
    for name, code in {"__init__.py": "", "low/__init__.py": "", "high/__init__.py": "", **files}.items():
        (root / name).parent.mkdir(parents=True, exist_ok=True)
        (root / name).write_text(code, encoding="utf-8")
    return root


def test_a_planted_uphill_import_is_caught(tmp_path: Path) -> None:
    root = _package(
        tmp_path,
        {
            "base.py": "",
            "low/a.py": "import pkg.base\n\n\ndef f():\n    from pkg.high import b\n",  # in a function
            "high/b.py": "from typing import TYPE_CHECKING\nif TYPE_CHECKING:\n    from pkg.side import c\n",
            "side/c.py": "from ..low import a\n",  # relative, folder without __init__.py; same line
            "high/d.py": "from pkg.low import a\nfrom pkg import base\nimport pkg\n",  # fine, but the face
        },
    )
    assert uphill_imports(find_imports(root), PLANTED_LAYERS) == [
        "pkg/high/b.py:3: pkg.high.b imports pkg.side.c (high never imports side)",
        "pkg/high/d.py:3: pkg.high.d imports pkg (__init__ is above high)",
        "pkg/low/a.py:5: pkg.low.a imports pkg.high.b (high is above low)",
        "pkg/side/c.py:1: pkg.side.c imports pkg.low.a (low and side are on one line: neither imports the other)",
    ]


def test_an_unranked_part_is_reported(tmp_path: Path) -> None:
    root = _package(tmp_path, {"low/a.py": "from pkg.extra import x\n", "extra.py": "x = 1\n"})
    assert uphill_imports(find_imports(root), PLANTED_LAYERS) == [
        "pkg/low/a.py:1: pkg.low.a imports pkg.extra ('extra' not in [tool.bvlos.layers] ranks)"
    ]


def test_planted_circles_are_caught(tmp_path: Path) -> None:
    root = _package(
        tmp_path,
        {
            # a two-module circle inside one part, one side only for the type checker
            "low/a.py": "from typing import TYPE_CHECKING\n\nif TYPE_CHECKING:\n    from pkg.low.b import B\n",
            "low/b.py": "def f():\n    from . import a\n",
            # a three-module circle, written with both import forms; "base" is on none
            "high/x.py": "import pkg.high.y\nimport pkg.base\n",
            "high/y.py": "from pkg.high import z\n",
            "high/z.py": "from pkg.high.x import X\n",
            "base.py": "",
        },
    )
    cycles = import_cycles(find_imports(root))
    assert [describe_cycle(c) for c in cycles] == [
        "pkg.low.a -> pkg.low.b (pkg/low/a.py:4) -> pkg.low.a (pkg/low/b.py:2)",
        "pkg.high.x -> pkg.high.y (pkg/high/x.py:1) -> pkg.high.z (pkg/high/y.py:1) -> pkg.high.x (pkg/high/z.py:1)",
    ]
    assert not uphill_imports(find_imports(root), PLANTED_LAYERS)  # circles within a part: the layers do not see them


def test_no_circle_in_a_tree(tmp_path: Path) -> None:
    root = _package(tmp_path, {"base.py": "", "low/a.py": "import pkg.base\n", "high/b.py": "from ..low import a\n"})
    assert import_cycles(find_imports(root)) == []


@pytest.mark.parametrize(
    ("module", "target", "why"),
    [
        ("bvlos.config.area", "bvlos.ingest.nofly", "ingest is above config"),
        ("bvlos.io.osm", "bvlos.ingest.obstacles", "ingest is above io"),
        ("bvlos.model.pairs", "bvlos.io.raster", "io and model are on one line: neither imports the other"),
        ("bvlos.ingest.towers", "bvlos.io.opencellid", "ingest never imports io"),
        ("bvlos.plan.graph", "bvlos", "__init__ is above plan"),
        ("bvlos.workflow.layers", "bvlos.ingest.nofly", None),
        ("bvlos.grid", "bvlos.errors", None),
    ],
)
def test_the_package_layers_say(module: str, target: str, why: str | None) -> None:
    wrong = uphill_imports([Import(module, target, "x.py:1")], read_layers())
    assert wrong == ([f"x.py:1: {module} imports {target} ({why})"] if why else [])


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
