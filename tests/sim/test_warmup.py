"""``sim.warmup``: one list of every compiled kernel, and the warm-up that loads them all."""

import ast
from pathlib import Path

from sim.warmup import KERNELS, warm_up

SIM = Path(__file__).resolve().parents[2] / "sim"


def _imports_numba(path: Path) -> bool:
    for node in ast.walk(ast.parse(path.read_text())):
        if isinstance(node, ast.Import) and any(a.name.split(".")[0] == "numba" for a in node.names):
            return True
        if isinstance(node, ast.ImportFrom) and (node.module or "").split(".")[0] == "numba":
            return True
    return False


def test_kernels_lists_every_module_that_compiles():
    compiled = {".".join(p.relative_to(SIM.parent).with_suffix("").parts) for p in SIM.rglob("*.py") if _imports_numba(p)}
    assert compiled == set(KERNELS)


def test_warm_up_runs():
    assert warm_up() > 0
