"""One package owns Rerun: no file of `grasp_rl` outside `grasp_rl/viz/rerun_log/` imports
`rerun` (``import rerun``, ``import rerun.blueprint``, ``from rerun import ...``,
``from rerun.chunk import ...``), at module level or inside a function."""

from __future__ import annotations

import ast
from pathlib import Path

import grasp_rl

PACKAGE = Path(grasp_rl.__file__).resolve().parent
OWNER = PACKAGE / "viz" / "rerun_log"


def _imports_rerun(tree: ast.AST) -> bool:
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            names = [alias.name for alias in node.names]
        elif isinstance(node, ast.ImportFrom) and node.level == 0 and node.module:
            names = [node.module]
        else:
            continue
        if any(name == "rerun" or name.startswith("rerun.") for name in names):
            return True
    return False


def test_only_the_rerun_log_package_imports_rerun():
    files = sorted(PACKAGE.rglob("*.py"))
    assert any(OWNER in f.parents for f in files), f"no files under {OWNER}"
    importers = [f for f in files if _imports_rerun(ast.parse(f.read_text(), filename=str(f)))]
    outside = [str(f.relative_to(PACKAGE.parent)) for f in importers if OWNER not in f.parents]
    assert not outside, f"only grasp_rl/viz/rerun_log/ may import rerun; also: {outside}"
    assert importers, "the rerun_log package no longer imports rerun?"
