"""The import graph is the architecture: layers import downwards only, and no module
imports one that imports it back (every import counts, those inside functions too).

Layers, from the bottom up (``gyrover/__init__.py``, the public facade, is left out)::

    0 model      params, model, derivation, kernels' support (_jit, _isa, _rng, _json, elementary),
                 the on-disk cache (_store),
                 the full robot's model (full.params, full.derivation, full.kernels, ...)
    1 parts      control (laws), hardware and robots, tasks
    2 engine     sim, batch, engine, distributed
    3 scenario   scenario, keys, run
    4 front      studies (grids, the start sampler, roa, sweep, robustness, turns, figures),
                 report (document, Sec. 7 experiments, reproduce), the live system, interop,
                 quicklook; within it the report sits on the studies, never the reverse
    5 cli        cli, cli_*, __main__
"""

from __future__ import annotations

import ast
from pathlib import Path

import gyrover

SRC = Path(gyrover.__file__).parent

LAYERS: dict[str, int] = {
    "_jit": 0, "_isa": 0, "_rng": 0, "_json": 0, "_store": 0, "_hints": 0, "errors": 0,
    "params": 0, "model": 0, "derivation": 0, "elementary": 0, "layout": 0,
    "full.params": 0, "full.names": 0, "full.derivation": 0, "full.kernels": 0, "full.codegen": 0,
    "full.model": 0, "full.linearize": 0, "numerics": 0,
    "full.run": 3, "full.realism_study": 3, "full.compare": 4,
    "control": 1, "hardware": 1, "tasks": 1, "robot": 1, "full": 1,
    "sim": 2, "batch": 2, "engine": 2, "distributed": 2,
    "scenario": 3, "keys": 3, "run": 3,
    "studies": 4, "report": 4, "system": 4, "interop": 4, "quicklook": 4,
    "cli": 5, "cli_study": 5, "__main__": 5,
}


def module_name(path: Path) -> str:
    rel = path.relative_to(SRC).with_suffix("")
    parts = list(rel.parts)
    if parts[-1] == "__init__":
        parts = parts[:-1]
    return ".".join(parts)


def layer_of(mod: str) -> int:
    parts = mod.split(".")
    for n in range(len(parts), 0, -1):  # the longest prefix with a layer
        key = ".".join(parts[:n])
        if key in LAYERS:
            return LAYERS[key]
    if parts[0].startswith("cli_"):
        return 5
    raise AssertionError(f"module gyrover.{mod} has no layer: add it to LAYERS")


def imports_of(path: Path, mod: str) -> set[str]:
    """Modules of the package that ``mod`` imports (resolved to existing modules)."""
    tree = ast.parse(path.read_text(), filename=str(path))
    package = mod.split(".") if path.name == "__init__.py" else mod.split(".")[:-1]
    found: set[str] = set()
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            names = [a.name for a in node.names]
        elif isinstance(node, ast.ImportFrom):
            if node.level:
                base = package[: len(package) - node.level + 1]
                prefix = ".".join(["gyrover", *base, *([node.module] if node.module else [])])
            else:
                prefix = node.module or ""
            names = [prefix] + [f"{prefix}.{a.name}" for a in node.names]
        else:
            continue
        for n in names:
            if n == "gyrover" or not n.startswith("gyrover."):
                continue
            target = n.removeprefix("gyrover.")
            while target and target not in MODULES:
                target = target.rpartition(".")[0]
            if target and target != mod:
                found.add(target)
    return found


FILES = {module_name(p): p for p in SRC.rglob("*.py") if p.name != "__init__.py" or
         p.parent != SRC}
MODULES = set(FILES)
GRAPH = {m: imports_of(p, m) for m, p in FILES.items()}


def test_every_module_has_a_layer():
    for m in MODULES:
        layer_of(m)


def test_imports_run_downwards():
    bad = [f"gyrover.{m} (layer {layer_of(m)}) imports gyrover.{t} (layer {layer_of(t)})"
           for m, ts in sorted(GRAPH.items()) for t in sorted(ts) if layer_of(t) > layer_of(m)]
    assert not bad, "\n".join(bad)


def _assert_no_cycle(edges) -> None:
    """Depth-first search of the graph ``edges(module) -> modules``; a cycle fails."""
    state: dict[str, int] = {}
    stack: list[str] = []

    def visit(m: str) -> None:
        state[m] = 1
        stack.append(m)
        for t in sorted(edges(m)):
            if state.get(t) == 1:
                cycle = stack[stack.index(t):] + [t]
                raise AssertionError("import cycle: " + " -> ".join(cycle))
            if t not in state:
                visit(t)
        stack.pop()
        state[m] = 2

    for m in sorted(GRAPH):
        if m not in state:
            visit(m)


def test_no_import_cycles():
    # a package's __init__ importing its own submodules is not a cycle back into it
    _assert_no_cycle(lambda m: {t for t in GRAPH[m] if not m.startswith(t + ".")})


def test_the_studies_do_not_import_the_report():
    # within layer 4: the report (and the sections of full.compare and interop.compare)
    # assembles studies; a study that imported the report would be a loop in the design
    bad = [f"gyrover.{m} imports gyrover.{t}" for m, ts in sorted(GRAPH.items())
           if m == "studies" or m.startswith("studies.") for t in sorted(ts)
           if t == "report" or t.startswith("report.")]
    assert not bad, "\n".join(bad)
    # and the check sees the edge it looks for, the other way round
    assert "studies.roa" in GRAPH["report.roa"]


def test_the_checks_can_fail():
    # the graph sees relative, absolute and function-level imports
    assert "model" in GRAPH["control.balance"]
    assert "tasks" in GRAPH["scenario"] or "tasks.base" in GRAPH["scenario"]
    assert layer_of("cli") > layer_of("scenario") > layer_of("sim") > layer_of("control")


#: Names that compile or generate code; outside gyrover.engine they would be a second copy
#: of the loop or a second code generator (issue 9, item 3).
_CODEGEN = {"njit", "jit", "exec_module", "spec_from_file_location"}
_BUILTINS = {"exec", "compile", "eval"}  # as bare names (re.compile is not code generation)


def _codegen_uses(path: Path) -> list[str]:
    tree = ast.parse(path.read_text(), filename=str(path))
    out = []
    for node in ast.walk(tree):
        name = (node.id if isinstance(node, ast.Name) else
                node.attr if isinstance(node, ast.Attribute) else None)
        if name in _CODEGEN or (isinstance(node, ast.Name) and name in _BUILTINS):
            out.append(f"{path.relative_to(SRC)}:{node.lineno}: {name}")
    return out


def test_the_live_system_compiles_nothing_of_its_own():
    # the sensor server, the controller and the console's stand-in step the robot and the
    # laws through gyrover.engine.stages: no njit, no generated module in gyrover.system
    bad = [u for m, p in sorted(FILES.items()) if m.startswith("system")
           for u in _codegen_uses(p)]
    assert not bad, "\n".join(bad)
    # and the check sees what it looks for
    assert _codegen_uses(SRC / "engine" / "stages.py")


#: Third-party modules loaded before the fork (a fresh interpreter's gyrover import would
#: load them too; loaded once, the children import only gyrover's own code); gymnasium
#: stays out: gyrover registers its environments on an import hook when it comes.
_PRELOAD = ("numpy", "scipy.optimize", "scipy.integrate", "numba", "llvmlite", "pydantic",
            "click", "rich", "msgspec", "sympy", "sympy.physics.mechanics", "scipy.linalg",
            "scipy.interpolate", "scipy.stats", "matplotlib", "matplotlib.pyplot", "zenoh",
            "starlette.applications", "uvicorn", "mcap.writer", "zstandard", "control")
_PROBE = r"""
import importlib, os, sys, traceback
for m in sys.argv[2:]:
    try:
        importlib.import_module(m)
    except Exception:
        pass
assert not any(k == "gyrover" or k.startswith("gyrover.") for k in sys.modules)
bad = []
for name in sys.argv[1].split(","):
    r, w = os.pipe()
    pid = os.fork()
    if pid == 0:  # the child: the package's first import of this module
        os.close(r)
        try:
            importlib.import_module(name)
            code = 0
        except BaseException:
            os.write(w, traceback.format_exc().strip().splitlines()[-1].encode())
            code = 1
        os._exit(code)
    os.close(w)
    msg = os.read(r, 4000).decode()
    os.close(r)
    _, status = os.waitpid(pid, 0)
    if status != 0:
        bad.append(f"{name}: {msg}")
print("\n".join(bad))
"""


def _fresh_import_failures(names: list[str]) -> str:
    import subprocess
    import sys

    env = {k: v for k, v in __import__("os").environ.items() if k != "PYTHONPATH"}
    env["PYTHONPATH"] = str(SRC.parent)
    p = subprocess.run([sys.executable, "-c", _PROBE, ",".join(names), *_PRELOAD],
                       env=env, capture_output=True, text=True, timeout=600)
    assert p.returncode == 0, p.stderr[-2000:]
    return p.stdout.strip()


def test_every_module_imports_first_in_a_fresh_interpreter():
    # each module as a program's first import of the package (a forked child of an
    # interpreter that has loaded only third-party libraries): an import order that
    # meets a partially initialised module fails here (issue 23: gyrover.full.control)
    # (gyrover.__main__ is the program `python -m gyrover`, not a module to import)
    names = sorted(["gyrover"] + [f"gyrover.{m}" for m in MODULES if m != "__main__"])
    bad = _fresh_import_failures(names)
    assert not bad, bad


def test_the_fresh_import_check_sees_a_cycle(tmp_path):
    pkg = tmp_path / "cyc"
    pkg.mkdir()
    (pkg / "__init__.py").write_text("from .a import A\n")
    (pkg / "a.py").write_text("from .b import B\nA = 1\n")
    (pkg / "b.py").write_text("from . import A as B\n")
    import subprocess
    import sys

    p = subprocess.run([sys.executable, "-c", _PROBE, "cyc.b"], cwd=tmp_path,
                       env={"PYTHONPATH": str(tmp_path), "PATH": "/usr/bin:/bin"},
                       capture_output=True, text=True, timeout=60)
    assert "cyc.b" in p.stdout and "ImportError" in p.stdout


def _package_inits(target: str) -> set[str]:
    parts = target.split(".")
    return {".".join(parts[:i]) for i in range(1, len(parts)) if ".".join(parts[:i]) in MODULES}


def test_no_import_cycles_through_package_inits():
    # importing gyrover.a.b runs gyrover/a/__init__.py first: an edge to that package's
    # __init__ (which may import its submodules); a module's own packages are left out
    def edges(m):
        out = set()
        for t in GRAPH[m]:
            out |= {t} | _package_inits(t)
        return {t for t in out if not (m == t or m.startswith(t + "."))}

    _assert_no_cycle(edges)


def test_one_steady_motion_error_importable_from_gyrover():
    # there were two classes of that name, neither importable from gyrover (issue 27)
    import gyrover
    from gyrover.control.linear import SteadyMotionError as disk
    from gyrover.full.linearize import SteadyMotionError as full

    assert disk is full is gyrover.SteadyMotionError
    assert issubclass(gyrover.SteadyMotionError, ValueError)
