"""The generic SIMD lane driver (gyrover.engine.lanes.generic_lane_engine) gives the per-run
driver's results bit for bit: finals, reasons, end times, monitors, trajectories, for the
tracking laws on the ideal velocity robot (runs ending by duration, goal and fall), through
both entry points (blocks of GENERIC_LANES runs with padding; one lane per run below)."""

from __future__ import annotations

import dataclasses
import math
import os
import subprocess
import sys

import numba
import numpy as np
import pytest
from fresh_process import SRC, run_fresh

from gyrover._rng import seed_for
from gyrover.engine import make_batch_spec
from gyrover.engine.compiled import compile_engine, rollout_compiled
from gyrover.engine.lanes import GENERIC_LANES, lanes_cover, prop1_lanes_cover
from gyrover.scenario import load_scenario
from gyrover.studies.batch import batch_kwargs

FIELDS = ("final_state", "reason", "t_end", "max_abs_lean_error", "min_distance",
          "time_to_goal", "final_input", "n_rows", "output_min", "output_max")


def _tracking_spec(task: str, name: str, n: int, seed: int, duration: float = 3.0,
                   stop: bool = False, record: float | None = 0.05, fall: bool = False):
    sc = load_scenario(task, name)
    rng = np.random.default_rng(seed)
    s0 = np.repeat(sc.s0[None], n, 0)
    s0[:, 0] += rng.uniform(-1.0, 1.0, n)
    s0[:, 1] += rng.uniform(-1.0, 1.0, n)
    s0[:, 2] = rng.uniform(-math.pi, math.pi, n)
    s0[:, 6] = rng.uniform(-0.3, 0.3, n)
    if fall:  # every other run starts leaning far and falling: some runs end by a fall
        s0[::2, 3] = math.pi / 2 + rng.choice([-1.0, 1.0], s0[::2].shape[0]) * 1.1
        s0[::2, 6] = rng.uniform(-2.0, 2.0, s0[::2].shape[0])
    kw = batch_kwargs(sc, duration)
    if stop:
        kw["goal_tolerance"] = 0.3
    return make_batch_spec(sc.controller, s0, **kw, stop_at_goal=stop, record_period=record)


def _assert_same(a, b):
    for f in FIELDS:
        x, y = getattr(a, f), getattr(b, f)
        if x is None or y is None:
            assert x is None and y is None, f
        else:
            np.testing.assert_array_equal(x, y, err_msg=f)
    if a.trajectory is not None:
        np.testing.assert_array_equal(a.trajectory, b.trajectory)
        np.testing.assert_array_equal(a.t, b.t)


CASES = [("position", "paper"), ("position", "paper-tanh"), ("position", "improved"),
         ("line", "paper"), ("line", "paper-tanh"), ("line", "improved")]


@pytest.mark.parametrize("task, name", CASES)
def test_tracking_laws_declare_lanes_and_run_in_the_generic_driver(task, name):
    spec = _tracking_spec(task, name, 3, 0, duration=0.01)
    assert lanes_cover(spec) and not prop1_lanes_cover(spec)
    eng = compile_engine(spec, lanes=True)
    assert eng.kind == "lanes" and eng.lanes == GENERIC_LANES
    # by default: the per-run driver for fewer runs than a block, else the lanes
    assert compile_engine(spec).kind == "per-run"
    assert compile_engine(spec, lanes=False).kind == "per-run"
    full = _tracking_spec(task, name, GENERIC_LANES, 0, duration=0.01)
    assert compile_engine(full).kind == "lanes" and compile_engine(full).lanes == GENERIC_LANES


@pytest.mark.parametrize("task, name", CASES)
@pytest.mark.parametrize("seed", [1, 2])
def test_generic_lanes_equal_the_per_run_driver_bit_for_bit(task, name, seed):
    # 2 blocks and a padded third (n not a multiple of the block), runs that fall
    spec = _tracking_spec(task, name, 2 * GENERIC_LANES + 5, seed, fall=(seed == 2))
    a = rollout_compiled(spec, lanes=True)
    b = rollout_compiled(spec, lanes=False)
    _assert_same(a, b)
    if seed == 2:
        assert (a.reason == "fell").any() and not (a.reason == "fell").all()


@pytest.mark.parametrize("task, name", [("position", "improved"), ("line", "improved")])
def test_generic_lanes_stop_at_goal_bit_for_bit(task, name):
    # (the published laws do not come within 0.3 m of the goal from these starts in 6 s;
    # their goal distance monitors are compared in the test above)
    spec = _tracking_spec(task, name, GENERIC_LANES + 3, 3, duration=6.0, stop=True)
    a = rollout_compiled(spec, lanes=True)
    b = rollout_compiled(spec, lanes=False)
    _assert_same(a, b)
    assert (a.reason == "goal").any()  # the goal stop is exercised
    assert np.isfinite(a.min_distance).all()


def test_generic_lanes_small_batches_one_lane_per_run():
    spec = _tracking_spec("position", "improved", 5, 4)
    assert spec.n < GENERIC_LANES
    _assert_same(rollout_compiled(spec, lanes=True), rollout_compiled(spec, lanes=False))


def test_generic_lanes_without_a_trajectory():
    spec = _tracking_spec("line", "improved", GENERIC_LANES + 1, 5, record=None)
    a = rollout_compiled(spec, lanes=True)
    assert a.trajectory is None
    _assert_same(a, rollout_compiled(spec, lanes=False))


def test_lane_driver_refused_for_undeclared_parts():
    spec = _tracking_spec("position", "improved", 3, 0, duration=0.01)
    undeclared = dataclasses.replace(spec, controller=dataclasses.replace(spec.controller,
                                                                          lanes=False))
    assert not lanes_cover(undeclared)
    assert compile_engine(undeclared).kind == "per-run"
    with pytest.raises(ValueError, match="lane driver"):
        compile_engine(undeclared, lanes=True)


# ------------------------------------------------ the hardware robot (realism=paper) in lanes
def _paper_spec(task: str, name: str, n: int, seed: int, duration: float = 3.0,
                fall: bool = False):
    """``n`` runs under realism=paper (sensors with Philox noise, estimator, PI rate loops
    or torque lag, eq. 29 friction, camera) from spread starts; ``seed`` both spreads the
    starts and seeds the noise."""
    sc = load_scenario(task, name, overrides={"realism": "paper"})
    rng = np.random.default_rng(seed)
    s0 = np.repeat(sc.s0[None], n, 0)
    if task == "balance":
        s0[:, 3] += rng.uniform(-0.15, 0.15, n)
        s0[:, 6] += rng.uniform(-0.3, 0.3, n)
    else:
        s0[:, 0] += rng.uniform(-1.0, 1.0, n)
        s0[:, 1] += rng.uniform(-1.0, 1.0, n)
        s0[:, 2] = rng.uniform(-math.pi, math.pi, n)
    if fall:  # every other run starts leaning far and falling
        s0[::2, 3] = math.pi / 2 + rng.choice([-1.0, 1.0], s0[::2].shape[0]) * 1.1
        s0[::2, 6] = rng.uniform(-2.0, 2.0, s0[::2].shape[0])
    kw = {**batch_kwargs(sc, duration), "seeds": seed_for(seed, np.arange(n))}
    return make_batch_spec(sc.controller, s0, **kw, record_period=0.05)


PAPER_CASES = [("position", "improved"), ("line", "paper-tanh"), ("balance", "improved"),
               ("route", "improved")]


@pytest.mark.parametrize("task, name", PAPER_CASES)
def test_hardware_robot_in_lanes_equals_the_per_run_driver_bit_for_bit(task, name):
    # the sensors' Philox noise, the estimator, the actuators and eq. 29 friction run in
    # lanes (every draw computed in every lane, the unneeded ones discarded: the per-run
    # driver skips them, the same bits); two seeds, runs that fall, a padded block
    for seed, fall in ((11, False), (12, True)):
        spec = _paper_spec(task, name, GENERIC_LANES + 3, seed, fall=fall)
        assert spec.robot.lanes and spec.robot.name == "paper" and lanes_cover(spec)
        a = rollout_compiled(spec, lanes=True)
        b = rollout_compiled(spec, lanes=False)
        assert compile_engine(spec, lanes=True).kind == "lanes"
        _assert_same(a, b)
        # runs that end by a fall and runs that last the 3 s (the published laws on the
        # hardware from random headings fall often: line/paper-tanh kept 2 of 19 up)
        assert (a.reason == "duration").any()
        if fall:
            assert (a.reason == "fell").any()
    # the noise is live: the same start under the two seeds' noise differs
    spec = _paper_spec(task, name, 2, 11)
    other = dataclasses.replace(spec, seed=spec.seed + np.uint64(1))
    r1, r2 = rollout_compiled(spec, lanes=True), rollout_compiled(other, lanes=True)
    assert not np.array_equal(r1.final_state, r2.final_state)


def _one_range(spec):
    """The lane driver's result with every block in one range (one thread): ended lanes
    take the range's next runs (with two threads the ranges of a small batch are single
    blocks)."""
    n_threads = numba.get_num_threads()
    numba.set_num_threads(1)
    try:
        return rollout_compiled(spec, lanes=True)
    finally:
        numba.set_num_threads(n_threads)


@pytest.mark.parametrize("realism", ["ideal", "paper"])
def test_ended_lanes_take_the_next_runs_bit_for_bit(realism):
    # 3 blocks' worth of runs and a few in one range, many of them falling early: their
    # lanes are refilled (the next run at its sample 0, its law's init beside lanes in
    # mid-run), and the refilled runs' results are the per-run driver's; under
    # realism=paper the noise streams too (they follow each run's seed and sample index,
    # not its lane)
    n = 3 * GENERIC_LANES + 5
    if realism == "paper":
        spec = _paper_spec("position", "improved", n, 13, duration=1.0, fall=True)
    else:
        spec = _tracking_spec("line", "improved", n, 13, duration=1.0, fall=True)
    a = _one_range(spec)
    b = rollout_compiled(spec, lanes=False)
    _assert_same(a, b)
    # the refill is exercised: runs (15 ideal, 27 paper of the 53) ending long before the
    # others while the range has runs waiting (at least those of the last block)
    early = a.t_end[:n - GENERIC_LANES] < 0.5
    assert early.sum() >= 8 and (a.reason == "duration").any()


_CACHE_PROBE = """
import numpy as np
from gyrover.engine import make_batch_spec
from gyrover.engine.compiled import compile_engine, rollout_compiled
from gyrover.engine.lanes import GENERIC_LANES
from gyrover.scenario import load_scenario
from gyrover.studies.batch import batch_kwargs
sc = load_scenario("position", "paper")
spec = make_batch_spec(sc.controller, np.repeat(sc.s0[None], GENERIC_LANES, 0),
                       **batch_kwargs(sc, 0.01))
eng = compile_engine(spec)
assert eng.kind == "lanes" and eng.lanes == GENERIC_LANES
r = rollout_compiled(spec)
st = eng.fn.stats
print(sum(st.cache_hits.values()), sum(st.cache_misses.values()), r.final_state[0, 0].hex())
"""


def test_a_fresh_process_loads_the_generic_lane_engine_from_the_cache(tmp_path):
    # numba keys its cache by the pickled closure of the entry: a closure that pickles
    # differently in each process (an intrinsic or a dispatcher carries a random uuid)
    # would recompile in every process
    runs = [run_fresh(_CACHE_PROBE, tmp_path).split() for _ in range(2)]
    assert runs[0][:2] == ["0", "1"]  # cold: compiled
    assert runs[1][:2] == ["1", "0"]  # warm: loaded, not compiled
    assert runs[0][2] == runs[1][2]


_ISA_PROBE = """
import re, sys
import numpy as np
import gyrover.engine.compiled as C
from gyrover.engine import make_batch_spec
from gyrover.engine.entry import compile_entry
from gyrover.engine.lanes import GENERIC_LANES
from gyrover.scenario import load_scenario
from gyrover.studies.batch import batch_kwargs
C.run_entry = compile_entry  # compiled, never run: the code is for another CPU
ARITH = r"(?:add|sub|mul|div|sqrt|min|max)"
for case in sys.argv[1:]:
    task, law, kind = case.split("/")
    sc = load_scenario(task, law)
    spec = make_batch_spec(sc.controller, np.repeat(sc.s0[None], GENERIC_LANES, 0),
                           **batch_kwargs(sc, 0.01))
    C.rollout_compiled(spec, lanes=kind == "lanes")
    asm = "\\n".join(C.compile_engine(spec, lanes=kind == "lanes").fn.inspect_asm().values())
    packed = len(re.findall(rf"\\tv?{ARITH}pd\\t", asm))
    scalar = len(re.findall(rf"\\tv?{ARITH}sd\\t", asm))
    print(case, packed, scalar)
"""

_AVX2 = ("+64bit,+avx,+avx2,+bmi,+bmi2,+cmov,+cx16,+cx8,+f16c,+fma,+fxsr,+lzcnt,+mmx,+movbe,"
         "+pclmul,+popcnt,+sse,+sse2,+sse3,+sse4.1,+sse4.2,+ssse3,+xsave")
#: x86-64 code generation by family, for any machine (the code is compiled, not run):
#: (LLVM CPU name, features as gyrover._isa gives numba on such a CPU, cases)
_ISA_TARGETS = [
    ("znver1", _AVX2 + ",-avx512f", ("route/improved/lanes",)),
    ("znver3", _AVX2 + ",-avx512f", ("position/paper/lanes", "route/improved/lanes",
                                     "position/paper/per-run")),
    ("skylake-avx512", _AVX2 + ",+avx512f,+avx512dq,+avx512cd,+avx512bw,+avx512vl,"
     "-prefer-256-bit", ("position/paper/lanes", "route/improved/lanes")),
]


def test_the_generic_lane_engine_is_vector_code(tmp_path):
    # the lanes' point: their loops over runs compile to packed-double arithmetic (of
    # whatever width the CPU has). Guarded for each x86-64 family's code generation,
    # whatever machine runs the test (NUMBA_CPU_NAME/FEATURES; compiled, not run): the
    # share of packed among the double-precision arithmetic instructions (add, sub, mul,
    # div, sqrt, min, max; pd against sd), which depends on how much of the loop LLVM
    # vectorised, not on how it unrolled or which moves it chose (a count of all "pd"
    # instructions against the per-run driver's did: 2.9x on a Zen 3, 4.3x on a Xeon).
    # Measured, 2026-12 (the probe with more cases): position/paper 0.76 on znver1,
    # znver3 and skylake-avx512;
    # route/improved 0.99 on znver3 and skylake-avx512 but 0.21 on znver1, whose cost
    # model leaves part of the law's lane loop scalar (a finding, docs/performance.md);
    # the per-run driver 0.06-0.08. A loop left inside a lane loop, or a call, makes the
    # lane loop scalar (route/improved, when its segment selection summed the segments'
    # lengths at every sample: a loop of square roots)
    procs = []
    for k, (cpu, feats, cases) in enumerate(_ISA_TARGETS):
        env = {**os.environ, "PYTHONPATH": SRC, "GYROVER_CACHE_DIR": str(tmp_path / str(k)),
               "NUMBA_CPU_NAME": cpu, "NUMBA_CPU_FEATURES": feats}
        procs.append(subprocess.Popen([sys.executable, "-c", _ISA_PROBE, *cases], env=env,
                                      stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                                      text=True))
    share = {}
    for (cpu, _, _), p in zip(_ISA_TARGETS, procs, strict=True):
        out, err = p.communicate(timeout=900)
        assert p.returncode == 0, err[-2000:]
        for line in out.splitlines():
            case, packed, scalar = line.split()
            share[(cpu, case)] = int(packed) / (int(packed) + int(scalar))
    for (cpu, case), f in share.items():
        if case.endswith("per-run"):
            assert f < 0.2, (cpu, case, f)  # the measure sees scalar code as scalar
        elif (cpu, case) == ("znver1", "route/improved/lanes"):
            assert f > 0.15, (cpu, case, f)
        else:
            assert f > 0.5, (cpu, case, f)
