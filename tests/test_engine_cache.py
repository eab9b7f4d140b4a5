"""The compiled engines' on-disk cache: keyed by every source file (it cannot go stale
when a kernel file is added or edited), and actually reused by a fresh process."""

from __future__ import annotations

import os
import subprocess
import sys
import textwrap
import types

from fresh_process import run_fresh

from gyrover.engine.cache import source_hash, tree_hash


def test_tree_hash_sees_added_edited_and_renamed_files(tmp_path):
    (tmp_path / "a.py").write_text("x = 1\n")
    (tmp_path / "sub").mkdir()
    (tmp_path / "sub" / "b.py").write_text("y = 2\n")
    h0 = tree_hash(tmp_path)
    assert tree_hash(tmp_path) == h0
    (tmp_path / "sub" / "new_kernels.py").write_text("")  # a new (even empty) file
    h1 = tree_hash(tmp_path)
    (tmp_path / "a.py").write_text("x = 2\n")
    h2 = tree_hash(tmp_path)
    (tmp_path / "sub" / "b.py").rename(tmp_path / "sub" / "c.py")
    h3 = tree_hash(tmp_path)
    (tmp_path / "notes.txt").write_text("not python")
    assert len({h0, h1, h2, h3}) == 4 and tree_hash(tmp_path) == h3


def test_kernels_outside_the_package_are_part_of_the_key(tmp_path):
    f = tmp_path / "my_law.py"
    f.write_text("def law():\n    return 1\n")
    mod = types.ModuleType("my_law")
    mod.__file__ = str(f)
    sys.modules["my_law"] = mod
    try:
        exec(compile(f.read_text(), str(f), "exec"), mod.__dict__)
        law = mod.law
        law.__module__ = "my_law"
        h0 = source_hash([law])
        assert h0 != source_hash()
        f.write_text("def law():\n    return 2\n")
        from gyrover.engine import cache

        cache._file_hash.cache_clear()
        assert source_hash([law]) != h0
    finally:
        del sys.modules["my_law"]


_PROBE = textwrap.dedent("""
    import math, numpy as np
    from gyrover import Params
    from gyrover.control import get_controller
    from gyrover.engine import make_batch_spec
    from gyrover.engine.compiled import compile_engine, rollout_compiled
    c = get_controller("balance", "paper")
    s0 = np.array([[0, 0, 0, math.pi / 2 + 0.1, 0, 0.5, 0, -8.0]])
    spec = make_batch_spec(c, s0, plant_params=Params().as_array(), duration=0.01)
    r = rollout_compiled(spec, lanes=False)
    st = compile_engine(spec, lanes=False).fn.stats
    print(sum(st.cache_hits.values()), sum(st.cache_misses.values()), r.final_state[0, 3])
""")


def test_a_fresh_process_loads_the_engine_from_the_cache(tmp_path):
    runs = [run_fresh(_PROBE, tmp_path).split() for _ in range(2)]
    assert runs[0][:2] == ["0", "1"]  # cold: compiled
    assert runs[1][:2] == ["1", "0"]  # warm: loaded, not compiled
    assert runs[0][2] == runs[1][2]
    assert len(list(tmp_path.iterdir())) == 1  # one directory: the current source hash


_TWO_ENGINES = """
import sys
import numpy as np
from gyrover import Params
from gyrover.control import get_controller
from gyrover.hardware import Realism, build_robot
from gyrover.scenario import load_scenario
from gyrover.sim import simulate_batch

def run(name, realism, engine):
    c = get_controller("line", name)
    sc = load_scenario("line", name)
    s0 = np.repeat(sc.s0[None], 3, 0)
    s0[:, 1] += np.array([0.0, 0.2, -0.2])
    kw = dict(plant_params=Params().as_array(), gains=c.gain_vector(sc.gains), ref=sc.ref,
              duration=0.5, control_period=1e-3, distance=sc.task.distance)
    if realism == "paper":
        rb = build_robot(c.plant, Realism.preset("paper"))
        kw |= dict(robot=rb, hw_params=rb.hp)
    return simulate_batch(c, s0, engine=engine, **kw).final_state

which = sys.argv[1]
cases = [("improved", "ideal"), ("paper-tanh", "paper")]
if which != "both":
    run(*cases[int(which)], "numba")  # compile and cache one engine
else:
    for name, realism in cases:  # both loaded from the cache in one process
        assert np.array_equal(run(name, realism, "numba"), run(name, realism, "numpy")), name
"""


def test_engines_compiled_in_two_processes_load_together_in_a_third(tmp_path):
    # numba names compiled closures by qualname and a per-process counter: without names
    # of their own (engine.loop.unique_names), two cached engines loaded into one process
    # shared symbols and one ran the other's code (found in the suite: line/paper-tanh
    # under realism=paper ran after line/improved gave another trajectory)
    env = {**os.environ, "GYROVER_CACHE_DIR": str(tmp_path / "jit")}
    script = tmp_path / "two.py"
    script.write_text(_TWO_ENGINES)
    for arg in ("0", "1", "both"):
        r = subprocess.run([sys.executable, str(script), arg], env=env, capture_output=True,
                           text=True, timeout=600)
        assert r.returncode == 0, r.stderr[-2000:]
