"""The documentation site covers the code: every name of ``bvlos.__all__`` on the API page, every module of
``src/bvlos`` on a module page, every page in the navigation (the strict build, ``make docs``, checks the links)."""

from __future__ import annotations

import re
from pathlib import Path

import yaml

import bvlos

ROOT = Path(__file__).resolve().parents[1]
DOCS = ROOT / "docs"
BLOCK = re.compile(r"^::: (\S+)\s*$", re.M)


def _blocks(*pages: Path) -> list[str]:
    return [name for page in pages for name in BLOCK.findall(page.read_text(encoding="utf-8"))]


def _modules() -> set[str]:
    src = ROOT / "src"
    paths = (p.relative_to(src).with_suffix("") for p in (src / "bvlos").rglob("*.py"))
    return {".".join(p.parts).removesuffix(".__init__") for p in paths if "__pycache__" not in p.parts} - {"bvlos"}


def test_api_page_documents_every_public_name_once():
    documented = _blocks(DOCS / "reference" / "api.md")
    assert sorted(documented) == sorted(f"bvlos.{name}" for name in bvlos.__all__)


def test_module_pages_document_every_module_once():
    documented = _blocks(*sorted((DOCS / "reference" / "internals").glob("*.md")))
    assert len(documented) == len(set(documented))
    assert set(documented) == _modules()


def test_every_page_is_in_the_navigation():
    config = yaml.load((ROOT / "mkdocs.yml").read_text(encoding="utf-8"), Loader=yaml.BaseLoader)

    def pages(node: object) -> list[str]:
        if isinstance(node, str):
            return [node] if node.endswith(".md") else []
        items = node.values() if isinstance(node, dict) else node
        return [p for item in items for p in pages(item)]

    assert sorted(pages(config["nav"])) == sorted(p.relative_to(DOCS).as_posix() for p in DOCS.rglob("*.md"))
