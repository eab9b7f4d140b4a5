"""The same bits on every CPU: SHA-256 digests of a fixed set of runs (every task, the
paper and the improved law, the disk's LQR baseline, the full robot's standstill LQR and
improved position law, realism ideal and paper; scripts/make_digests.py) committed in
tests/data/digests.json, checked here on whatever machine runs the tests; and results
that do not depend on the thread count or on how the runs are split into chunks."""

from __future__ import annotations

import hashlib
import importlib.util
import json
from pathlib import Path

import numba
import numpy as np
import pytest

from gyrover import Params
from gyrover._rng import seed_for
from gyrover.control import get_controller
from gyrover.hardware import Realism, build_robot
from gyrover.sim import simulate_batch

ROOT = Path(__file__).resolve().parents[1]


def _script():
    spec = importlib.util.spec_from_file_location("gyrover_make_digests",
                                                  ROOT / "scripts" / "make_digests.py")
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod


MD = _script()
COMMITTED = json.loads((ROOT / "tests" / "data" / "digests.json").read_text())


def test_the_committed_set_is_the_scripts_set():
    assert sorted(COMMITTED) == sorted([MD.key(*c) for c in MD.CASES]
                                       + [MD.full_key(*c) for c in MD.FULL_CASES])
    assert len(COMMITTED) == 22
    assert {"balance/lqr/ideal", "full/stand/lqr/paper", "full/position/improved/ideal"} \
        <= set(COMMITTED)


@pytest.mark.parametrize("i", range(len(MD.CASES)), ids=[MD.key(*c) for c in MD.CASES])
def test_digest_of_the_numba_engine(i):
    c = MD.CASES[i]
    assert MD.digest(MD.run_case(*c, engine="numba", case_seed=i)) == COMMITTED[MD.key(*c)]


@pytest.mark.parametrize("i", range(len(MD.FULL_CASES)),
                         ids=[MD.full_key(*c) for c in MD.FULL_CASES])
def test_digest_of_the_full_robot(i):
    # the gains are designed in the run (gyrover.numerics): the digest covers their bits
    c = MD.FULL_CASES[i]
    assert MD.digest(MD.run_full_case(*c, engine="numba", case_seed=i)) \
        == COMMITTED[MD.full_key(*c)]


def test_a_digest_sees_one_ulp():
    r = MD.run_case(*MD.CASES[0], engine="numba", case_seed=0, duration=0.2)
    d = MD.digest(r)
    r.final_state[0, 3] = np.nextafter(r.final_state[0, 3], 4.0)
    assert MD.digest(r) != d


def _paper_batch(n: int, lo: int = 0):
    c = get_controller("position", "improved")
    from gyrover.scenario import load_scenario

    sc = load_scenario("position", "improved")
    rb = build_robot(c.plant, Realism.preset("paper"))
    s0 = MD.starts("position", 40, np.random.default_rng(4))[lo:lo + n]
    return simulate_batch(c, s0, engine="numba", plant_params=Params().as_array(),
                          gains=c.gain_vector(sc.gains), ref=sc.ref, distance=sc.task.distance,
                          robot=rb, hw_params=rb.hp, duration=3.0, control_period=1e-3,
                          seeds=seed_for(8, np.arange(lo, lo + n)))


def _same(a, b, sl=slice(None)):
    for f in ("final_state", "fell", "t_fall", "max_abs_lean_error", "min_distance",
              "time_to_goal", "final_input"):
        np.testing.assert_array_equal(getattr(a, f)[sl], getattr(b, f), err_msg=f)


def test_same_bits_with_one_or_two_threads_and_in_chunks():
    old = numba.get_num_threads()
    try:
        numba.set_num_threads(1)
        one = _paper_batch(40)
        numba.set_num_threads(min(2, numba.config.NUMBA_NUM_THREADS))
        two = _paper_batch(40)
    finally:
        numba.set_num_threads(old)
    _same(one, two)
    # the same runs (same per-run seeds) split into chunks of 7 and 33, as workers would
    _same(one, _paper_batch(7, 0), slice(0, 7))
    _same(one, _paper_batch(33, 7), slice(7, 40))


def test_lane_engine_same_bits_for_any_thread_count_and_chunk():
    # Prop. 1 on the ideal robot runs in blocks of LANES runs; blocks split over threads
    from gyrover.batch import LANES

    c = get_controller("balance", "paper")
    n = 2 * LANES + 5
    s0 = MD.starts("balance", n, np.random.default_rng(6))
    kw = dict(plant_params=Params().as_array(), duration=3.0, control_period=1e-3)
    old = numba.get_num_threads()
    try:
        numba.set_num_threads(1)
        one = simulate_batch(c, s0, engine="numba", **kw)
        numba.set_num_threads(min(2, numba.config.NUMBA_NUM_THREADS))
        two = simulate_batch(c, s0, engine="numba", **kw)
    finally:
        numba.set_num_threads(old)
    _same(one, two)
    _same(one, simulate_batch(c, s0[:LANES + 3], engine="numba", **kw), slice(0, LANES + 3))
    _same(one, simulate_batch(c, s0[LANES + 3:], engine="numba", **kw), slice(LANES + 3, n))
    _same(one, simulate_batch(c, s0[5:9], engine="numba", **kw), slice(5, 9))  # < one block


_PROBE = """
import hashlib, sys, numpy as np
sys.path.insert(0, sys.argv[1])
import make_digests as md
from gyrover import elementary as el
x = np.random.default_rng(0).uniform(-20, 20, 200_000)
h = hashlib.sha256()
for a in (el.exp_k(x), el.tanh_k(x), el.atan2_k(x, x[::-1]), el.sincos_k(x)[0],
          el.hypot_k(x, x[::-1]), el.log_k(np.abs(x)), el.expm1_k(x), el.acos_k(x / 20)):
    h.update(a.tobytes())
r = md.run_case("position", "improved", "paper", engine="numpy", case_seed=0, duration=0.3)
from gyrover.control.lqr import lqr_gain_vector
from gyrover.control.stand import lqr_gain, tracking_schedule
from gyrover.full.params import FullParams
d = hashlib.sha256()
for a in (lqr_gain_vector(), lqr_gain(FullParams()), tracking_schedule(FullParams()),
          lqr_gain(FullParams(flywheel_rate=100.0))):
    d.update(np.ascontiguousarray(a, dtype="<f8").tobytes())
print(h.hexdigest(), md.digest(r), d.hexdigest())
"""

#: numpy's SIMD dispatch restricted as on an AVX2-only CPU (Zen 1) and on an SSE4.2 one
DISPATCH = ["", "X86_V4 AVX512_ICL AVX512_SPR", "X86_V3 X86_V4 AVX512_ICL AVX512_SPR"]


def test_same_bits_whatever_simd_numpy_dispatches_to(tmp_path):
    """numpy picks its ufunc loops by CPU; restricting the dispatch emulates another CPU
    (np.exp's own bits change on an AVX-512 machine when AVX-512 is disabled, np.tanh's
    when AVX2 is). gyrover's functions, a numpy-engine run with noise and the LQR designs
    (the disk's, the full robot's standstill gain and gain schedule; designed afresh:
    an empty design store) do not change."""
    import os
    import subprocess
    import sys

    env = dict(os.environ, PYTHONPATH=str(ROOT / "src"))
    outs = []
    for k, feats in enumerate(DISPATCH):
        env["GYROVER_CACHE_DIR"] = str(tmp_path / f"cache{k}")
        env["NPY_DISABLE_CPU_FEATURES"] = feats
        p = subprocess.run([sys.executable, "-c", _PROBE, str(ROOT / "scripts")], env=env,
                           capture_output=True, text=True, timeout=600, check=True)
        outs.append(p.stdout.split())
    assert all(o == outs[0] for o in outs), outs
    r = MD.run_case("position", "improved", "paper", engine="numba", case_seed=0, duration=0.3)
    assert outs[0][1] == MD.digest(r)  # and the numba engine's bits
    from gyrover.control.lqr import lqr_gain_vector
    from gyrover.control.stand import lqr_gain, tracking_schedule
    from gyrover.full.params import FullParams

    d = hashlib.sha256()
    for a in (lqr_gain_vector(), lqr_gain(FullParams()), tracking_schedule(FullParams()),
              lqr_gain(FullParams(flywheel_rate=100.0))):
        d.update(np.ascontiguousarray(a, dtype="<f8").tobytes())
    assert outs[0][2] == d.hexdigest()  # and this process's designs
