"""The docs point at code and tests that exist: every `gyrover.x.y` named in README.md and
docs/*.md imports, and every `tests/test_x.py::test_name` is a test of that file (so a moved
module or a renamed test cannot leave paper-to-code.md or errata.md pointing at nothing)."""

from __future__ import annotations

import ast
import importlib
import re
from functools import cache
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
DOCS = [ROOT / "README.md", *sorted((ROOT / "docs").glob("*.md"))]
_CODE = re.compile(r"`([^`\n]+)`")
_DOTTED = re.compile(r"^gyrover(?:\.[A-Za-z_]\w*)+$")
_TEST = re.compile(r"(tests/[\w/]+\.py)((?:::[A-Za-z_]\w*)*)")


def _spans() -> list[tuple[str, str]]:
    return [(p.name, m.group(1)) for p in DOCS for m in _CODE.finditer(p.read_text())]


def _resolve(dotted: str) -> None:
    parts = dotted.split(".")
    for n in range(len(parts), 0, -1):  # the longest importable prefix, then attributes
        try:
            obj = importlib.import_module(".".join(parts[:n]))
        except ModuleNotFoundError:
            continue
        for a in parts[n:]:
            obj = getattr(obj, a)
        return
    raise ModuleNotFoundError(dotted)


@cache
def _test_names(path: Path) -> set[str]:
    tree = ast.parse(path.read_text())
    names = {n.name for n in tree.body if isinstance(n, ast.FunctionDef | ast.ClassDef)}
    names |= {t.id for n in tree.body if isinstance(n, ast.Assign) for t in n.targets
              if isinstance(t, ast.Name)}  # module-level constants a doc may cite
    for c in (n for n in tree.body if isinstance(n, ast.ClassDef)):
        names |= {f"{c.name}::{f.name}" for f in c.body if isinstance(f, ast.FunctionDef)}
    return names


def test_every_dotted_name_in_the_docs_imports():
    bad = []
    for doc, span in _spans():
        name = span.split("(")[0].strip()
        if _DOTTED.match(name):
            try:
                _resolve(name)
            except (ImportError, AttributeError) as e:
                bad.append(f"{doc}: `{span}` ({type(e).__name__}: {e})")
    assert not bad, "\n".join(bad)


def test_every_test_named_in_the_docs_exists():
    bad = []
    for doc, span in _spans():
        for m in _TEST.finditer(span):
            path = ROOT / m.group(1)
            if not path.exists():
                bad.append(f"{doc}: {m.group(1)} does not exist")
                continue
            if m.group(2):
                name = m.group(2)[2:]
                if name not in _test_names(path):
                    bad.append(f"{doc}: {m.group(1)}::{name} is not in that file")
    assert not bad, "\n".join(bad)


@pytest.mark.parametrize("span", ["gyrover.model.no_such_kernel", "gyrover.nomodule.x"])
def test_a_stale_name_is_caught(span):
    with pytest.raises((ImportError, AttributeError)):
        _resolve(span)
