"""The engine's place in the import graph (issue 9: ``sim`` and ``batch`` imported each
other), read from the source with ``ast``: every ``import`` statement counts, at module
level or inside a function. No cycle of modules passes through the engine, the robot
interface or their facades, and the engine imports nothing of the layers above it.
(tests/test_architecture.py, with the package's layers, checks the whole package.)"""

from __future__ import annotations

import ast
from pathlib import Path

import gyrover

ROOT = Path(gyrover.__file__).resolve().parent


def _modules() -> dict[str, Path]:
    out = {}
    for p in ROOT.rglob("*.py"):
        parts = list(p.relative_to(ROOT.parent).with_suffix("").parts)
        if parts[-1] == "__init__":
            parts = parts[:-1]
        out[".".join(parts)] = p
    return out


def import_graph() -> dict[str, set[str]]:
    """Module -> the gyrover modules it imports (a name imported from a package counts
    as its submodule when there is one; parent packages are not edges)."""
    mods = _modules()
    graph: dict[str, set[str]] = {}
    for name, path in mods.items():
        is_pkg = path.name == "__init__.py"
        deps: set[str] = set()
        for node in ast.walk(ast.parse(path.read_text(), str(path))):
            targets: list[str] = []
            if isinstance(node, ast.Import):
                targets = [a.name for a in node.names]
            elif isinstance(node, ast.ImportFrom):
                if node.level:
                    base = name.split(".") if is_pkg else name.split(".")[:-1]
                    base = base[:len(base) - (node.level - 1)]
                    mod = ".".join(base + ([node.module] if node.module else []))
                else:
                    mod = node.module or ""
                targets = [f"{mod}.{a.name}" if f"{mod}.{a.name}" in mods else mod
                           for a in node.names]
            for t in targets:
                while t and t not in mods:  # `import gyrover.x.y` of a name: its module
                    t = t.rpartition(".")[0]
                if t and t != name:
                    deps.add(t)
        graph[name] = deps
    return graph


def cycles(graph: dict[str, set[str]]) -> list[list[str]]:
    """Strongly connected components with more than one module (Tarjan)."""
    index: dict[str, int] = {}
    low: dict[str, int] = {}
    stack: list[str] = []
    on: set[str] = set()
    out: list[list[str]] = []

    def visit(v: str) -> None:
        index[v] = low[v] = len(index)
        stack.append(v)
        on.add(v)
        for w in sorted(graph[v]):
            if w not in index:
                visit(w)
                low[v] = min(low[v], low[w])
            elif w in on:
                low[v] = min(low[v], index[w])
        if low[v] == index[v]:
            comp = []
            while True:
                w = stack.pop()
                on.discard(w)
                comp.append(w)
                if w == v:
                    break
            if len(comp) > 1:
                out.append(sorted(comp))

    for v in sorted(graph):
        if v not in index:
            visit(v)
    return out


def test_the_checker_finds_a_cycle():
    g = {"a": {"b"}, "b": {"c"}, "c": {"a"}, "d": {"a"}}
    assert cycles(g) == [["a", "b", "c"]]
    assert cycles({"a": {"b"}, "b": set()}) == []


ENGINE = ("gyrover.engine", "gyrover.sim", "gyrover.batch", "gyrover.robot",
          "gyrover.distributed", "gyrover.hardware")


def test_graph_sees_the_engine_imports():
    g = import_graph()
    assert "gyrover.engine.loop" in g["gyrover.engine.compiled"]
    assert "gyrover.engine.simulate" in g["gyrover.engine"]
    assert "gyrover.robot" in g["gyrover.hardware.robot"]
    # function-level imports count: distributed.run_chunk imports the engine inside it
    assert "gyrover.engine" in g["gyrover.distributed"]
    # the old sim <-> batch pair would be found
    assert cycles({**g, "gyrover.engine.spec": g["gyrover.engine.spec"] | {"gyrover.sim"}})


def test_no_import_cycle_through_the_engine():
    bad = [c for c in cycles(import_graph()) if any(m.startswith(ENGINE) for m in c)]
    assert bad == []


def test_engine_does_not_import_the_front_end():
    """The engine sits below the scenario, study, report and CLI layers."""
    g = import_graph()
    front = ("gyrover.sim", "gyrover.batch", "gyrover.scenario", "gyrover.studies",
             "gyrover.run", "gyrover.cli", "gyrover.distributed", "gyrover.hardware",
             "gyrover.tasks", "gyrover.keys", "gyrover.report")
    for m, deps in g.items():
        if m.startswith("gyrover.engine"):
            bad = {d for d in deps if d.startswith(front)}
            assert not bad, f"{m} imports {bad}"


def test_the_engines_goal_tolerance_default_is_the_tasks():
    """The engine may not import the tasks, so its default is a literal: the same number."""
    import inspect

    from gyrover.engine.simulate import simulate
    from gyrover.engine.spec import make_batch_spec
    from gyrover.tasks import GOAL_TOLERANCE

    for f in (simulate, make_batch_spec):  # simulate_batch passes its keywords to the spec
        assert inspect.signature(f).parameters["goal_tolerance"].default == GOAL_TOLERANCE, f
