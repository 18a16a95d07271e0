"""Dependencies point one way: the command line imports the experiments, never the reverse."""

from __future__ import annotations

import ast
from pathlib import Path

REPO = Path(__file__).resolve().parent.parent


def _imports(path: Path) -> set[str]:
    names: set[str] = set()
    for node in ast.walk(ast.parse(path.read_text())):
        if isinstance(node, ast.Import):
            names |= {a.name for a in node.names}
        elif isinstance(node, ast.ImportFrom) and node.module:
            names.add(node.module)
    return names


def test_no_experiments_module_imports_the_command_line():
    files = sorted((REPO / "experiments").rglob("*.py"))
    assert len(files) > 5
    offenders = {str(f.relative_to(REPO)) for f in files if "mjswarm.cli" in _imports(f)}
    assert offenders == set()
