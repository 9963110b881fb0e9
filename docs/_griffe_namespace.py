"""Griffe extension for the docs build: load bvlos's subpackages that have no ``__init__.py``.

``src/bvlos/config/`` and ``src/bvlos/workflow/`` are folders without an ``__init__.py`` inside the regular
package ``bvlos``. Python imports them (as namespace packages), but griffe, which reads the sources for
mkdocstrings, skips such folders, so ``::: bvlos.plan_area`` (an alias of ``bvlos.workflow.area_plan.plan_area``)
could not be resolved. This extension visits their modules as members of ``bvlos``.

Remove this file and its line in ``mkdocs.yml`` once both folders have an ``__init__.py``.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import griffe


class NamespaceSubpackages(griffe.Extension):
    """After ``bvlos`` is loaded, add each subfolder without ``__init__.py`` and its modules."""

    def on_package(self, *, pkg: griffe.Module, loader: griffe.GriffeLoader, **kwargs: Any) -> None:
        if pkg.name != "bvlos" or isinstance(pkg.filepath, list) or pkg.filepath is None:
            return
        root = Path(pkg.filepath).parent
        folders = [
            p for p in sorted(root.iterdir())
            if p.is_dir() and not (p / "__init__.py").exists() and any(p.glob("*.py")) and p.name not in pkg.members
        ]
        for folder in folders:
            sub = griffe.Module(
                folder.name, filepath=[folder], parent=pkg,
                lines_collection=loader.lines_collection, modules_collection=loader.modules_collection,
            )
            pkg.set_member(folder.name, sub)
            for path in sorted(folder.glob("*.py")):
                code = path.read_text(encoding="utf-8-sig")
                loader.lines_collection[path] = code.splitlines(keepends=False)
                module = griffe.visit(
                    path.stem, filepath=path, code=code, extensions=loader.extensions, parent=sub,
                    docstring_parser=loader.docstring_parser, docstring_options=loader.docstring_options,
                    lines_collection=loader.lines_collection, modules_collection=loader.modules_collection,
                )
                sub.set_member(path.stem, module)
