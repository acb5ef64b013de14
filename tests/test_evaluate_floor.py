"""The evaluation floor (posectl.evaluate) sits under the bench and the sweep: the sweep
imports nothing of the bench, and the floor imports neither of them."""

from __future__ import annotations

import ast
from pathlib import Path

import pytest

import posectl

PACKAGE = Path(posectl.__file__).parent


def _imported(path: Path) -> set[str]:
    """The posectl modules ``path`` imports, as absolute dotted names (function-level
    imports included)."""
    package = ["posectl", *path.parent.relative_to(PACKAGE).parts]
    names: set[str] = set()
    for node in ast.walk(ast.parse(path.read_text(encoding="utf-8"))):
        if isinstance(node, ast.Import):
            names.update(alias.name for alias in node.names)
        elif isinstance(node, ast.ImportFrom):
            if node.level:
                base = package[: len(package) - node.level + 1]
                stem = ".".join([*base, node.module] if node.module else base)
            else:
                stem = node.module or ""
            names.add(stem)
            names.update(f"{stem}.{alias.name}" for alias in node.names)
    return names


def _imports_of(folder: str) -> dict[Path, set[str]]:
    return {path: _imported(path) for path in sorted((PACKAGE / folder).glob("*.py"))}


def test_the_import_reader_resolves_relative_imports() -> None:
    imported = _imported(PACKAGE / "bench" / "job.py")
    assert "posectl.evaluate.runs" in imported
    assert "posectl.bench.settings" in imported


@pytest.mark.parametrize(
    ("folder", "forbidden"),
    [("sweep", ("posectl.bench",)), ("evaluate", ("posectl.bench", "posectl.sweep"))],
)
def test_the_floor_is_shared_not_borrowed(folder: str, forbidden: tuple[str, ...]) -> None:
    found = [
        (path.name, name)
        for path, names in _imports_of(folder).items()
        for name in sorted(names)
        if any(name == f or name.startswith(f + ".") for f in forbidden)
    ]
    assert found == []
