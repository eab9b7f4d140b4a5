"""Quantities by name in every kernel (issue 10): no literal integer subscript.

``g[11]`` read the overshoot only because ``overshoot`` was the twelfth field of the gains
model: moving a field silently changed a law. Every kernel (the functions decorated with
``@kernel``, found as tests/test_elementary.py's purity scan finds them) indexes the
state, parameter, gain, reference, memory, hardware and input vectors by named constants
(:mod:`gyrover.layout`, :mod:`gyrover.model`, :mod:`gyrover.params`,
:mod:`gyrover.hardware.layout`, the gains' indices derived from their models' fields).

The rule: a subscript of a variable whose index is an integer literal (``s[3]``, ``g[-1]``,
``x[0, 5]``, ``x[1:]``) is rejected in a kernel. An index computed from names
(``ref[RF_W0 + 2 * j]``, ``s[j]`` in a loop over a named length) is allowed: the literal
is an offset or a stride relative to a named position. The element of a call's tuple result
(``sincos_k(x)[1]``) is not a vector layout and is not checked.
"""

from __future__ import annotations

import ast
from pathlib import Path

import pytest
from kernel_scan import SRC, kernel_functions, kernel_modules

#: Kernels that may use literal subscripts, and why: vectors that are not a layout of named
#: quantities.
EXEMPT: dict[tuple[str, str], str] = {
    ("elementary.py", "atan_k"): "fdlibm's tables atan(0.5), atan(1), atan(1.5), atan(inf)",
    ("engine/rk4.py", "step"): "K[0]: the tableau's first stage, not a quantity",
}

def _literal_int(node: ast.AST | None) -> bool:
    if isinstance(node, ast.UnaryOp) and isinstance(node.op, ast.USub | ast.UAdd):
        node = node.operand
    return isinstance(node, ast.Constant) and type(node.value) is int


def _literal_index(sl: ast.AST) -> bool:
    if isinstance(sl, ast.Tuple):
        return any(_literal_index(e) for e in sl.elts)
    if isinstance(sl, ast.Slice):
        return any(_literal_int(b) for b in (sl.lower, sl.upper, sl.step))
    return _literal_int(sl)


def literal_subscripts(source: str, where: str = "<source>") -> list[str]:
    """``where:line in kernel: text`` for every literal integer subscript in the kernels of
    ``source``, less the :data:`EXEMPT` kernels."""
    out = []
    for fn in kernel_functions(ast.parse(source)):
        if (where, fn.name) in EXEMPT:
            continue
        for node in ast.walk(fn):
            if (isinstance(node, ast.Subscript) and isinstance(node.value, ast.Name)
                    and _literal_index(node.slice)):
                out.append(f"{where}:{node.lineno} in {fn.name}: {ast.unparse(node)}")
    return out


def _rel(p: Path) -> str:
    return p.relative_to(SRC).as_posix()


def test_kernel_modules_are_found():
    found = {_rel(p) for p in kernel_modules()}
    assert {"model.py", "control/position.py", "control/line.py", "control/route.py",
            "control/balance.py", "control/balance_improved.py", "control/lqr.py",
            "hardware/kernels.py", "full/kernels.py", "full/model.py", "system/laws.py",
            "tasks/position.py", "robot.py", "engine/loop.py", "engine/lanes.py",
            "full/robot.py", "control/stand.py"} <= found


@pytest.mark.parametrize("path", kernel_modules(), ids=_rel)
def test_no_literal_index_in_kernels(path):
    bad = literal_subscripts(path.read_text(), _rel(path))
    assert not bad, "index by name (gyrover.layout):\n" + "\n".join(bad)


def test_exemptions_name_existing_kernels():
    for where, name in EXEMPT:
        tree = ast.parse((SRC / where).read_text())
        assert name in {fn.name for fn in kernel_functions(tree)}, (where, name)


def test_the_scan_catches_each_literal_form():
    src = """
@kernel
def law(t, s, pc, g, ref, cs, u):
    u[UA] = g[11] * s[SB] + pc[-1] + ref[RF_W0 + 2 * j] + x[0, k] + y[1:] + s[j] + f(s)[0]

def not_a_kernel(s):
    return s[3]
"""
    got = literal_subscripts(src)
    kinds = sorted(g.rsplit(": ", 1)[1] for g in got)
    assert kinds == ["g[11]", "pc[-1]", "x[0, k]", "y[1:]"], kinds


def test_a_reintroduced_gain_literal_is_caught():
    # the law that read the overshoot as g[11] before issue 10
    path = SRC / "control" / "position.py"
    text = path.read_text()
    assert "g[G_OVERSHOOT]" in text
    bad = literal_subscripts(text.replace("g[G_OVERSHOOT]", "g[11]"), _rel(path))
    assert bad and all("g[11]" in b for b in bad), bad


# ------------------------------------------------------ reordering fields keeps the law
def _reordered_position(literal: tuple[str, str] | None = None):
    """gyrover.control.position with ImprovedGains' fields in reverse order (and, with
    ``literal = (name, text)``, one named index put back as a literal), as a new module."""
    import importlib.util

    tree = ast.parse((SRC / "control" / "position.py").read_text())
    cls = next(n for n in tree.body if isinstance(n, ast.ClassDef) and n.name == "ImprovedGains")
    fields = [n for n in cls.body if isinstance(n, ast.AnnAssign)]
    first = cls.body.index(fields[0])
    cls.body[first:first + len(fields)] = fields[::-1]
    src = ast.unparse(tree)
    if literal:
        assert src.count(literal[0]) >= 1
        src = src.replace(literal[0], literal[1])
    name = "gyrover.control._position_reordered"
    spec = importlib.util.spec_from_loader(name, loader=None)
    mod = importlib.util.module_from_spec(spec)
    mod.__package__ = "gyrover.control"
    exec(compile(src, "<reordered position.py>", "exec"), mod.__dict__)
    return mod


def _improved_commands(mod, n=64):
    """u and memory of the improved position law (numpy engine) after init and one step,
    for n random states around the goal."""
    import numpy as np

    from gyrover import Params

    rng = np.random.default_rng(10)
    s = np.zeros((8, n))
    s[0], s[1] = rng.uniform(-3, 3, n), rng.uniform(-3, 3, n)
    s[2], s[3] = rng.uniform(-np.pi, np.pi, n), np.pi / 2 + rng.uniform(-0.2, 0.2, n)
    s[5], s[6], s[7] = rng.normal(0, 1, n), rng.normal(0, 0.5, n), rng.normal(0, 5, n)
    g = mod.IMPROVED.gain_vector(mod.ImprovedGains())
    pc, ref = Params().as_array()[:, None], np.array([0.3, -0.2])
    cs, u = np.zeros((mod.IMPROVED.n_memory, n)), np.zeros((2, n))
    mod.IMPROVED.init(s, pc, g, ref, cs)
    mod.IMPROVED.law(0.0, s, pc, g, ref, cs, u)
    return np.concatenate([u, cs])


def test_reordering_the_gain_fields_does_not_change_the_law():
    import numpy as np

    from gyrover.control import position

    rev = _reordered_position()
    assert list(rev.ImprovedGains.model_fields) == list(position.ImprovedGains.model_fields)[::-1]
    assert rev.G_OVERSHOOT != position.G_OVERSHOOT  # the indices moved with the fields
    np.testing.assert_array_equal(_improved_commands(rev), _improved_commands(position))
    # and the check can fail: the steering-rate limit read by its old position
    old = _reordered_position(("g[G_ALPHA_DOT_MAX]", "g[0]"))
    assert not np.array_equal(_improved_commands(old), _improved_commands(position))
