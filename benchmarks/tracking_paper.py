"""Where the time of one position/improved realism=paper run goes in the compiled engine.

    python benchmarks/tracking_paper.py                 # 200 runs x 10 s, stages 10^5 calls
    python benchmarks/tracking_paper.py --runs 2000     # more runs for the whole-run row
    python benchmarks/tracking_paper.py --json out.json

Times, in CPU nanoseconds per call (``time.process_time()``, one thread, best of
``--repeat``), each stage of the loop of :mod:`gyrover.engine.loop` in isolation: small
numba drivers (compiled with the engine's LLVM options, given ``hp`` and the held
command as the per-run driver gives them) call one stage ``--calls`` times on the
scenario's start state, with the sample index advancing so that the
sensors' sample-and-hold and the noise draws vary as in a run. The stages:

* ``exp``, ``log``: one :func:`gyrover.elementary.exp_k` (eq. 29 friction: five per
  plant derivative) or ``log_k`` (one per noise draw);
* ``noise draw``: one :func:`gyrover._rng.normal_k` (Philox-4x32-10 + Box-Muller);
* ``observe``: sensors + noise + estimator + camera (:func:`gyrover.hardware.kernels.observe`);
* ``law``: the controller step's law (position/improved, its ``init`` at k = 0 only);
* ``hold``: the robot's ``on_sample`` (rate limits);
* ``deriv``: one evaluation of the plant derivative (PI loops, motor lag, eq. 29
  friction, slope, eq. 1), and ``friction``: eq. 29 on the three joints alone;
* ``advance``: one control period (n_sub RK4 sub-steps of deriv, pushes, end check),
  chained (each from the previous one's state), as in a run;
* ``monitor``: the lean and goal-distance monitors;

and the whole run (the per-run driver of :mod:`gyrover.engine.compiled` on one thread,
CPU ns per trajectory-step). ``rest`` = whole - (observe + law + hold + advance +
monitor): the loop's copies, commits and recording, less the overlap the CPU finds
between stages (calls of one stage alone that do not depend on each other overlap too,
so ``rest`` can come out below zero). Prints the CPU model and the load average before
and after.
"""

from __future__ import annotations

import argparse
import json
import os
import sys
import time
from pathlib import Path

import numpy as np
from numba import njit
from numba.np.unsafe.ndarray import to_fixed_tuple

sys.path.insert(0, str(Path(__file__).resolve().parent))

from run import machine  # noqa: E402  (benchmarks/run.py)

from gyrover._rng import normal_k  # noqa: E402
from gyrover.elementary import exp_k, log_k  # noqa: E402
from gyrover.engine.compiled import rollout_compiled  # noqa: E402
from gyrover.engine.entry import _call  # noqa: E402
from gyrover.engine.loop import bind_run  # noqa: E402
from gyrover.engine.ops import held_k  # noqa: E402
from gyrover.engine.spec import make_batch_spec  # noqa: E402
from gyrover.hardware.kernels import joint_friction_k  # noqa: E402
from gyrover.scenario import load_scenario  # noqa: E402
from gyrover.studies.batch import batch_kwargs, steps_taken  # noqa: E402
from gyrover.studies.sweep import default_vary  # noqa: E402

#: the start keys of --vary, in state order (x, y, alpha, beta, gamma and their rates)
STATE_KEYS = ("x0", "y0", "alpha0", "beta0", "gamma0", "alpha_dot0", "beta_dot0",
              "gamma_dot0")


LAW = ("position", "improved")


def scenario_spec(n: int, duration: float, realism: str = "paper", law: tuple = LAW):
    """The sweep's batch: ``n`` random starts of ``law`` (task, controller) under
    ``realism`` (the task's default start ranges, as ``gyrover sweep`` draws them)."""
    task, name = law
    sc = load_scenario(task, name, overrides={"realism": realism})
    rng = np.random.default_rng(1)
    s0 = np.repeat(sc.s0[None], n, 0)
    for k, (lo, hi) in default_vary(task, sc).items():
        s0[:, STATE_KEYS.index(k)] = rng.uniform(lo, hi, n)
    return make_batch_spec(sc.controller, s0, **batch_kwargs(sc, duration))


def stage_drivers(spec):
    """Compiled drivers ``f(n, args...) -> checksum`` that call one stage ``n`` times."""
    loop = bind_run(spec.controller, spec.robot, spec.distance)
    rb, c = spec.robot, spec.controller
    observe, law, init, hold, advance = rb.observe, c.law, c.init, loop.hold, loop.advance
    monitor = loop.monitor
    n_hp = spec.hp.shape[1]  # the engine hands the kernels hp as a tuple (compiled.py)

    @njit(nogil=True, error_model="numpy")
    def noise(n, seed):
        acc = 0.0
        for k in range(n):
            acc += normal_k(seed, k, 3)
        return acc

    @njit(nogil=True, error_model="numpy")
    def exp_n(n, seed):
        acc = 0.0
        for k in range(n):
            acc += exp_k(-1e-5 * k)
        return acc

    @njit(nogil=True, error_model="numpy")
    def log_n(n, seed):
        acc = 0.0
        for k in range(n):
            acc += log_k(1e-5 * (k + 1))
        return acc

    @njit(nogil=True, error_model="numpy")
    def observe_n(n, Tc, s, hp, seed, em, sh):
        hpt = to_fixed_tuple(hp, n_hp)
        acc = 0.0
        for k in range(n):
            observe(k * Tc, k, s, hpt, seed, em, sh)
            acc += sh[0]
        return acc

    @njit(nogil=True, error_model="numpy")
    def law_n(n, Tc, sh, pc, g, ref, cs, u):
        init(sh, pc, g, ref, cs)
        acc = 0.0
        for k in range(n):
            law(k * Tc, sh, pc, g, ref, cs, u)
            acc += u[0]
        return acc

    @njit(nogil=True, error_model="numpy")
    def hold_n(n, Tc, s, u, hp):
        hpt = to_fixed_tuple(hp, n_hp)
        acc = 0.0
        for k in range(n):
            u[0] = 0.1 * (k & 7)
            hold(k * Tc, s, u, hpt)
            acc += u[0]
        return acc

    deriv = rb.deriv

    @njit(nogil=True, error_model="numpy")
    def deriv_n(n, pp, hp, s, u, ds):
        hpt = to_fixed_tuple(hp, n_hp)
        acc = 0.0
        for k in range(n):
            s[5] = 0.01 * (k & 7)
            deriv(pp, hpt, s, held_k(u), ds)
            acc += ds[6]
        return acc

    @njit(nogil=True, error_model="numpy")
    def friction_n(n, hp, s):
        hpt = to_fixed_tuple(hp, n_hp)
        acc = 0.0
        for k in range(n):
            fa, fb, fg = joint_friction_k(hpt, s[5] + 0.01 * (k & 7), s[6], s[7])
            acc += fa + fb + fg
        return acc

    @njit(nogil=True, error_model="numpy")
    def advance_n(n, s, u, pp, hp, n_sub, h, Tc, beta_min, K, tmp, sn):
        # chained, as in a run: each period starts from the last one's state (the open
        # loop under a fixed command, restarted every 0.5 s before it falls far)
        hpt = to_fixed_tuple(hp, n_hp)
        acc = 0.0
        for k in range(n):
            if k % 500 == 0:
                for j in range(s.shape[0]):
                    sn[j] = s[j]
            acc += advance(k * Tc, sn, held_k(u), pp, hpt, n_sub, h, Tc, beta_min, K, tmp)
        return acc + sn[3]

    @njit(nogil=True, error_model="numpy")
    def monitor_n(n, s, ref, Tc, tol):
        maxlean, dmin, tgoal = 0.0, np.nan, np.nan
        for k in range(n):
            s[0] = 1e-3 * (k & 7)
            maxlean, dmin, tgoal = monitor(s, ref, k * Tc, tol, maxlean, dmin, tgoal)
        return maxlean + dmin

    return {"exp": exp_n, "log": log_n, "noise": noise, "observe": observe_n, "law": law_n,
            "hold": hold_n, "deriv": deriv_n, "friction": friction_n, "advance": advance_n,
            "monitor": monitor_n}


def best_cpu(fn, repeat: int) -> float:
    best = float("inf")
    for _ in range(repeat):
        c0 = time.process_time()
        fn()
        best = min(best, time.process_time() - c0)
    return best


def time_stages(spec, calls: int, repeat: int) -> dict:
    d = stage_drivers(spec)
    rb = spec.robot
    ns = spec.s0.shape[1]
    s = spec.s0[0].copy()
    hp, pp, pc, g, ref = spec.hp[0], spec.pp[0], spec.pc[0], spec.g[0], spec.ref[0]
    seed = spec.seed[0]
    em, sh = np.zeros(rb.n_em), np.zeros(8)
    cs, u = np.zeros(max(spec.controller.n_memory, 1)), np.zeros(2)
    K, tmp, sn, ds = np.zeros((4, ns)), np.zeros(ns), np.zeros(ns), np.zeros(ns)
    Tc, n_sub, h = spec.control_period, spec.n_sub, spec.h
    d["observe"](1, Tc, s, hp, seed, em, sh)  # a real estimate for the law
    args = {
        "noise": (seed,),
        "exp": (seed,),
        "log": (seed,),
        "observe": (Tc, s, hp, seed, em, sh),
        "law": (Tc, sh.copy(), pc, g, ref, cs, u),
        "hold": (Tc, s.copy(), u.copy(), hp),
        "deriv": (pp, hp, s.copy(), u, ds),
        "friction": (hp, s),
        "advance": (s, u, pp, hp, n_sub, h, Tc, spec.beta_min, K, tmp, sn),
        "monitor": (s.copy(), ref, Tc, spec.goal_tolerance),
    }
    out = {}
    for name, fn in d.items():
        a = args[name]
        if name == "observe":
            em[:] = 0.0
        _call(fn, 1, *a)  # compile with the engine's LLVM options
        out[name] = best_cpu(lambda fn=fn, a=a: fn(calls, *a), repeat) / calls * 1e9
        print(f"  {name:<10} {out[name]:8.1f} ns", file=sys.stderr)
    return out


def time_whole(n: int, duration: float, repeat: int, realism: str = "paper",
               law: tuple = LAW) -> dict:
    import numba

    spec = scenario_spec(n, duration, realism, law)
    rollout_compiled(scenario_spec(2, 0.01, realism, law))  # compile or load
    nt = numba.get_num_threads()
    numba.set_num_threads(1)
    try:
        c_best, w_best, r = float("inf"), float("inf"), None
        for _ in range(repeat):
            c0, w0 = time.process_time(), time.perf_counter()
            r = rollout_compiled(spec)
            c_best = min(c_best, time.process_time() - c0)
            w_best = min(w_best, time.perf_counter() - w0)
    finally:
        numba.set_num_threads(nt)
    steps = steps_taken(r, duration, spec.control_period)
    return {"runs": n, "duration_s": duration, "steps": steps, "cpu_s": c_best,
            "wall_s": w_best, "ns_cpu_per_step": c_best / steps * 1e9,
            "ns_wall_per_step": w_best / steps * 1e9,
            "fell": int(np.sum(r.fell))}


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--runs", type=int, default=200, help="runs of the whole-run row")
    ap.add_argument("--duration", type=float, default=10.0, help="run length [s]")
    ap.add_argument("--calls", type=int, default=100_000, help="calls per stage timing")
    ap.add_argument("--repeat", type=int, default=3, help="best of this many")
    ap.add_argument("--json", type=Path, help="write the figures to this JSON file")
    ap.add_argument("--laws", action="store_true",
                    help="also the whole run of every tracking law with realism=paper")
    ap.add_argument("--whole", action="store_true",
                    help="only the whole-run row (CPU and wall time): for A/B comparisons")
    a = ap.parse_args(argv)
    load0 = os.getloadavg()[0]
    mach = machine()
    if a.whole:
        w = time_whole(a.runs, a.duration, a.repeat)
        print(f"whole run: {w['ns_cpu_per_step']:.1f} CPU ns/step, "
              f"{w['ns_wall_per_step']:.1f} wall ns/step ({w['runs']} runs x "
              f"{w['duration_s']:g} s, 1 thread, best of {a.repeat}; load average "
              f"{load0:.2f} -> {os.getloadavg()[0]:.2f}; {mach['cpu']})")
        return 0
    print("timing stages ...", file=sys.stderr)
    stages = time_stages(scenario_spec(1, a.duration), a.calls, a.repeat)
    print("timing whole runs ...", file=sys.stderr)
    whole = time_whole(a.runs, a.duration, a.repeat)
    ideal = time_whole(a.runs, a.duration, a.repeat, "ideal")
    others = {}
    if a.laws:
        for law in (("position", "paper"), ("position", "paper-tanh"), ("line", "paper"),
                    ("line", "paper-tanh"), ("line", "improved"), ("route", "improved")):
            try:
                others["/".join(law)] = time_whole(a.runs, a.duration, a.repeat, "paper", law)
            except Exception as e:  # a law this task does not have: say so, go on
                print(f"  {'/'.join(law)}: {type(e).__name__}: {e}", file=sys.stderr)
    load1 = os.getloadavg()[0]
    parts = ("observe", "law", "hold", "advance", "monitor")
    rest = whole["ns_cpu_per_step"] - sum(stages[p] for p in parts)
    print(f"Machine: {mach['cpu']} ({' '.join(mach['cpu_flags'])}), {mach['cores']} cores, "
          f"load average {load0:.2f} at start, {load1:.2f} at the end; numba "
          f"{mach['numba']}, vector width setting {mach['vector_width']}\n")
    print("| stage (position/improved, realism=paper) | CPU ns per call | share of a step |")
    print("|---|---:|---:|")
    w = whole["ns_cpu_per_step"]
    for name in ("exp", "log", "noise", "observe", "law", "hold", "deriv", "friction", "advance",
                 "monitor"):
        sub = name in ("exp", "log", "noise", "deriv", "friction")
        share = "" if sub else f"{stages[name] / w * 100:.0f} %"
        label = {"exp": "(exp_k, in eq. 29 friction)", "log": "(log_k, in a noise draw)",
                 "noise": "(noise draw, in observe)"}.get(
            name, f"({name}, inside advance)" if sub else name)
        print(f"| {label} | {stages[name]:.1f} | {share} |")
    print(f"| rest (copies, commits, recording) | {rest:.1f} | {rest / w * 100:.0f} % |")
    print(f"| **whole run, per trajectory-step** ({whole['runs']} runs x "
          f"{whole['duration_s']:g} s, 1 thread) | **{w:.1f}** | 100 % |")
    print(f"| whole run, realism=ideal, per step | {ideal['ns_cpu_per_step']:.1f} | |")
    for name, o in others.items():
        print(f"| whole run, {name}, realism=paper, per step | {o['ns_cpu_per_step']:.1f} | |")
    print(f"\n2 idle cores at {w:.0f} ns/step: {2e3 / w:.2f} M trajectory-steps/s "
          f"(target 20 M: {20e3 / (2e3 / w) / 1e3:.1f}x short)")
    if a.json:
        a.json.write_text(json.dumps({"machine": mach, "load_avg_start": load0,
                                      "load_avg_end": load1, "stages_ns": stages,
                                      "rest_ns": rest, "whole": whole, "ideal": ideal,
                                      "laws": others},
                                     indent=2, allow_nan=False))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
