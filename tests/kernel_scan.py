"""Discovery of the kernels for the source scans (tests/test_elementary.py's purity scan and
tests/test_kernel_names.py's named-index scan): every module of the package that uses
``@kernel`` and, in it, every function decorated with ``kernel``."""

from __future__ import annotations

import ast
from collections.abc import Iterator
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
SRC = ROOT / "src" / "gyrover"


def kernel_modules() -> list[Path]:
    """The package's modules that define kernels."""
    return sorted(p for p in SRC.rglob("*.py") if "@kernel" in p.read_text())


def is_kernel(fn: ast.AST) -> bool:
    """A function definition decorated with ``@kernel``."""
    return isinstance(fn, ast.FunctionDef) and any(
        isinstance(d, ast.Name) and d.id == "kernel" for d in fn.decorator_list
    )


def kernel_functions(tree: ast.AST) -> Iterator[ast.FunctionDef]:
    """The kernels defined in a parsed module (at any depth)."""
    return (fn for fn in ast.walk(tree) if is_kernel(fn))
