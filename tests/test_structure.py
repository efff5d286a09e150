"""The package's shape (issue 12): no module reaches into another's private names; the runs stay small."""

from __future__ import annotations

import ast
from pathlib import Path

import pytest

PACKAGE = Path(__file__).resolve().parents[1] / "gaitlab"
#: Longest module allowed in gaitlab/experiments/ (one concept each), lines.
EXPERIMENT_MODULE_MAX_LINES = 300


def _modules() -> list[Path]:
    return sorted(PACKAGE.rglob("*.py"))


def _private_imports(path: Path) -> list[str]:
    """``from gaitlab.x import _name`` and ``gaitlab.x._name`` attribute uses in ``path``."""
    found = []
    tree = ast.parse(path.read_text(), filename=str(path))
    gaitlab_aliases = set()
    for node in ast.walk(tree):
        if isinstance(node, ast.ImportFrom) and (node.module or "").startswith("gaitlab"):
            for alias in node.names:
                if alias.name.startswith("_") and not alias.name.startswith("__"):
                    found.append(f"{path.relative_to(PACKAGE.parent)}:{node.lineno}: {node.module}.{alias.name}")
                elif node.module == "gaitlab" or node.module.startswith("gaitlab."):
                    gaitlab_aliases.add(alias.asname or alias.name)
    for node in ast.walk(tree):  # module.attribute on an imported gaitlab module
        if (isinstance(node, ast.Attribute) and isinstance(node.value, ast.Name) and node.value.id in gaitlab_aliases
                and node.attr.startswith("_") and not node.attr.startswith("__")):
            found.append(f"{path.relative_to(PACKAGE.parent)}:{node.lineno}: {node.value.id}.{node.attr}")
    return found


@pytest.mark.xfail(strict=False, reason="output/walk_figures.py imports figures._STYLE etc., motion/preview.py "
                   "lipm._Timeline: owned by other branches, flipped to strict after the merge")
def test_no_module_imports_a_private_name_of_another():
    found = [hit for path in _modules() for hit in _private_imports(path)]
    assert not found, "private names used across modules:\n" + "\n".join(found)


def test_the_experiment_modules_are_small():
    folder = PACKAGE / "experiments"
    assert (folder / "__init__.py").is_file() and not (PACKAGE / "experiments.py").exists()
    sizes = {p.name: len(p.read_text().splitlines()) for p in folder.glob("*.py")}
    too_long = {name: n for name, n in sizes.items() if n > EXPERIMENT_MODULE_MAX_LINES}
    assert not too_long, f"over {EXPERIMENT_MODULE_MAX_LINES} lines: {too_long}"


def test_every_module_says_what_it_is():
    missing = [str(p.relative_to(PACKAGE.parent)) for p in (PACKAGE / "experiments").glob("*.py")
               if ast.get_docstring(ast.parse(p.read_text())) is None]
    missing += [str(p.relative_to(PACKAGE.parent)) for p in (PACKAGE / "tools").glob("*.py")
                if ast.get_docstring(ast.parse(p.read_text())) is None]
    assert not missing, f"modules without a docstring: {missing}"
