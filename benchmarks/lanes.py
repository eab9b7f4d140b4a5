"""CPU ns per trajectory-step of each law: the lane drivers and the per-run driver side by side.

    python benchmarks/lanes.py                 # every law, realism=ideal and paper
    python benchmarks/lanes.py --quick         # shorter runs
    python benchmarks/lanes.py --isa           # also count the packed-double instructions
    python benchmarks/lanes.py --json FILE
    python benchmarks/lanes.py --n 2000 --duration 1 --only paper
    python benchmarks/lanes.py --stages --only position/improved/paper   # stage by stage

Each figure is the process CPU time (``time.process_time``) of one ``rollout_engine``
call on one numba thread, best of 3, divided by the trajectory-steps the runs took (runs
that fall stop early). The engines are compiled (or loaded) by a warm-up call first.
``lanes`` is the driver :func:`gyrover.engine.compiled.compile_engine` picks when the
controller and the robot declare ``lanes`` (for Prop. 1: its hand-specialised block;
``generic lanes`` is the generic lane driver on the same runs); ``per-run`` the scalar
per-run driver. With ``--isa`` the compiled code of each engine is counted by register
width (zmm: 8 doubles, ymm: 4, xmm: 2) in a fresh process with an empty cache (numba
shows no assembly for code loaded from its cache).
"""

from __future__ import annotations

import argparse
import json
import math
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numba
import numpy as np

import gyrover.engine  # noqa: F401  (before anything compiles: the vector width)

sys.path.insert(0, str(Path(__file__).resolve().parent))

from run import cpu_flags, machine  # noqa: E402  (benchmarks/run.py)

from gyrover.engine import make_batch_spec  # noqa: E402
from gyrover.engine.compiled import per_run_engine, rollout_engine  # noqa: E402
from gyrover.engine.lanes import (  # noqa: E402
    generic_lane_engine,
    lane_engine,
    lanes_cover,
    prop1_lanes_cover,
)
from gyrover.scenario import load_scenario  # noqa: E402
from gyrover.studies.batch import batch_kwargs, steps_taken  # noqa: E402

#: (task, controller, realism): every law that declares lanes, on the ideal robot and on
#: the hardware robot of realism=paper
CASES = [(task, name, realism) for realism in ("ideal", "paper")
         for task, name in (("balance", "paper"), ("balance", "improved"),
                            ("position", "paper"), ("position", "paper-tanh"),
                            ("position", "improved"), ("line", "paper"),
                            ("line", "paper-tanh"), ("line", "improved"),
                            ("route", "paper"), ("route", "improved"))]


def spec_of(task: str, name: str, realism: str, n: int, duration: float):
    """``n`` runs of the scenario from spread starts (positions and headings for tracking,
    leans and rates for balance), seeded."""
    sc = load_scenario(task, name, overrides={"realism": realism})
    rng = np.random.default_rng(7)
    s0 = np.repeat(sc.s0[None], n, 0)
    if task == "balance":
        s0[:, 3] += rng.uniform(-0.2, 0.2, n)
        s0[:, 6] += rng.uniform(-0.2, 0.2, n)
    else:
        s0[:, 0] += rng.uniform(-1.0, 1.0, n)
        s0[:, 1] += rng.uniform(-1.0, 1.0, n)
        s0[:, 2] = rng.uniform(-math.pi, math.pi, n)
    return make_batch_spec(sc.controller, s0, **batch_kwargs(sc, duration))


def engines(spec) -> dict:
    out = {"per-run": per_run_engine(spec)}
    if lanes_cover(spec):
        if prop1_lanes_cover(spec):
            out["lanes (Prop. 1 block)"] = lane_engine()
        out["generic lanes"] = generic_lane_engine(spec)
    return out


def cpu_ns_per_step(eng, spec, repeat: int = 3) -> tuple[float, int]:
    best = math.inf
    for _ in range(repeat):
        c0 = time.process_time()
        r = rollout_engine(eng, spec)
        best = min(best, time.process_time() - c0)
    steps = steps_taken(r, spec.n_ctrl * spec.control_period, spec.control_period)
    return best / steps * 1e9, steps


#: lanes of the stage timer (the generic lane driver's block size)
STAGE_REPS = 2000


def _stage_fns(spec, L: int):
    """One compiled function per stage of the loop (the parts the generic lane driver
    calls), each running that stage's lane loop ``reps`` times over a block of ``L``
    lanes of views into a (quantity, lane) workspace, as the driver does; the workspace
    layout and its filling. Each part runs on the lanes' own data as in a run (the
    state moves on under the RK sub-steps, the estimator's memory under observe)."""
    from numba import njit

    from gyrover.engine.lanes import lane_mat, lane_vec
    from gyrover.engine.loop import bind_run
    from gyrover.engine.ops import copy_k, held_k

    c, rb = spec.controller, spec.robot
    loop = bind_run(c, rb, spec.distance)
    ns, npp, npc, nhp = spec.s0.shape[1], spec.pp.shape[1], spec.pc.shape[1], spec.hp.shape[1]
    ng, nref, n_cs, n_em = spec.g.shape[1], spec.ref.shape[1], int(c.n_memory), int(rb.n_em)
    n_o = max(len(rb.output_names), 1)
    n_st = loop.stages
    sizes = dict(s=ns, s2=ns, sn=ns, tmp=ns, K=n_st * ns, pp=npp, pc=npc, hp=nhp, g=ng,
                 ref=nref, cs=n_cs, cs2=n_cs, em=n_em, em2=n_em, sh=8, u=2, u2=2, out=n_o,
                 omin=n_o, omax=n_o)
    r, row = {}, 0
    for k, v in sizes.items():
        r[k] = row
        row += v
    rs, rs2, rsn, rtmp, rK = r["s"], r["s2"], r["sn"], r["tmp"], r["K"]
    rpp, rpc, rhp, rg, rref = r["pp"], r["pc"], r["hp"], r["g"], r["ref"]
    rcs, rcs2, rem, rem2, rsh = r["cs"], r["cs2"], r["em"], r["em2"], r["sh"]
    ru, ru2, rout, romin, romax = r["u"], r["u2"], r["out"], r["omin"], r["omax"]
    observe, control, hold = loop.observe, loop.control, loop.hold
    sample_copy, sample_commit, sample_end = loop.sample_copy, loop.sample_commit, \
        loop.sample_end
    rk_step, period_end = loop.rk_step, loop.period_end
    Tc, h, beta_min = spec.control_period, spec.control_period / spec.n_sub, spec.beta_min
    tol = spec.goal_tolerance

    def jit(f):
        return njit(nogil=True, error_model="numpy")(f)

    @jit
    def f_observe(W, SD, reps):
        for k in range(1, reps + 1):
            for l in range(L):
                observe(k * Tc, k, lane_vec(W, rs2 * L + l, ns, L),
                        lane_vec(W, rhp * L + l, nhp, L), SD[l],
                        lane_vec(W, rem2 * L + l, n_em, L), lane_vec(W, rsh * L + l, 8, L))

    @jit
    def f_control(W, SD, reps):
        for k in range(1, reps + 1):
            for l in range(L):
                control(k * Tc, False, lane_vec(W, rsh * L + l, 8, L),
                        lane_vec(W, rpc * L + l, npc, L), lane_vec(W, rg * L + l, ng, L),
                        lane_vec(W, rref * L + l, nref, L), lane_vec(W, rcs2 * L + l, n_cs, L),
                        lane_vec(W, ru2 * L + l, 2, L))

    @jit
    def f_hold(W, SD, reps):
        for k in range(1, reps + 1):
            for l in range(L):
                hold(k * Tc, lane_vec(W, rs2 * L + l, ns, L), lane_vec(W, ru2 * L + l, 2, L),
                     lane_vec(W, rhp * L + l, nhp, L))

    @jit
    def f_copy_commit(W, SD, reps):
        for _k in range(reps):
            for l in range(L):
                sample_copy(lane_vec(W, rs * L + l, ns, L), lane_vec(W, rcs * L + l, n_cs, L),
                            lane_vec(W, rem * L + l, n_em, L), lane_vec(W, ru * L + l, 2, L),
                            lane_vec(W, rs2 * L + l, ns, L), lane_vec(W, rcs2 * L + l, n_cs, L),
                            lane_vec(W, rem2 * L + l, n_em, L), lane_vec(W, ru2 * L + l, 2, L))
            for l in range(L):
                sample_commit(True, lane_vec(W, rs * L + l, ns, L),
                              lane_vec(W, rcs * L + l, n_cs, L),
                              lane_vec(W, rem * L + l, n_em, L), lane_vec(W, ru * L + l, 2, L),
                              lane_vec(W, rs2 * L + l, ns, L),
                              lane_vec(W, rcs2 * L + l, n_cs, L),
                              lane_vec(W, rem2 * L + l, n_em, L), lane_vec(W, ru2 * L + l, 2, L))

    @jit
    def f_sample_end(W, SD, reps):
        for k in range(1, reps + 1):
            for l in range(L):
                a, rr, te, ml, dm, tg = sample_end(
                    k * Tc, lane_vec(W, rs * L + l, ns, L), lane_vec(W, rpp * L + l, npp, L),
                    lane_vec(W, rhp * L + l, nhp, L), lane_vec(W, rref * L + l, nref, L),
                    lane_vec(W, ru * L + l, 2, L), lane_vec(W, rtmp * L + l, ns, L),
                    lane_vec(W, rout * L + l, n_o, L), lane_vec(W, romin * L + l, n_o, L),
                    lane_vec(W, romax * L + l, n_o, L), tol, False, True, 0, 10.0, 0.0,
                    np.nan, np.nan)
                W[rtmp * L + l] = ml + dm  # keeps the monitors computed

    @jit
    def f_rk_step(W, SD, reps):
        for _k in range(reps):
            for l in range(L):
                rk_step(lane_vec(W, rpp * L + l, npp, L), lane_vec(W, rhp * L + l, nhp, L),
                        lane_vec(W, rsn * L + l, ns, L), held_k(lane_vec(W, ru * L + l, 2, L)),
                        h, lane_mat(W, rK * L + l, n_st, ns, L),
                        lane_vec(W, rtmp * L + l, ns, L))

    @jit
    def f_period_end(W, SD, reps):
        for k in range(1, reps + 1):
            for l in range(L):
                copy_k(lane_vec(W, rsn * L + l, ns, L), lane_vec(W, rs * L + l, ns, L))
            for l in range(L):
                a, rr, te = period_end(k * Tc, lane_vec(W, rs * L + l, ns, L),
                                       lane_vec(W, rsn * L + l, ns, L),
                                       lane_vec(W, rhp * L + l, nhp, L), Tc, beta_min, True,
                                       0, 10.0)
                W[rtmp * L + l] = te

    def fill():
        W = np.zeros(row * L)
        for l in range(L):
            i = l % spec.s0.shape[0]
            for name, arr in (("s", spec.s0), ("s2", spec.s0), ("sn", spec.s0), ("pp", spec.pp),
                              ("pc", spec.pc), ("hp", spec.hp), ("g", spec.g),
                              ("ref", spec.ref), ("sh", spec.s0[:, :8])):
                for j in range(arr.shape[1]):
                    W[(r[name] + j) * L + l] = arr[i, j]
            W[(ru + 1) * L + l] = spec.s0[i, 7]
        SD = spec.seed[np.arange(L) % spec.seed.shape[0]].copy()
        # the law's memory from its init at the start, as the rollout's k = 0
        c0 = np.zeros((n_cs, L))
        idx = np.arange(L) % spec.s0.shape[0]
        c.init(spec.s0[idx, :8].T.copy(), spec.pc[idx].T.copy(), spec.g[idx].T.copy(),
               spec.ref[idx].T.copy(), c0)
        for j in range(n_cs):
            W[(rcs + j) * L:(rcs + j + 1) * L] = c0[j]
            W[(rcs2 + j) * L:(rcs2 + j + 1) * L] = c0[j]
        return W, SD

    per_step = {"observe": 1, "control (law)": 1, "hold": 1, "copy + commit": 1,
                "sample_end (monitors, goal)": 1, "rk_step (one RK4 sub-step)": spec.n_sub,
                "copy + period_end (pushes, end check)": 1}
    fns = dict(zip(per_step, (f_observe, f_control, f_hold, f_copy_commit, f_sample_end,
                              f_rk_step, f_period_end), strict=True))
    return fns, per_step, fill


def stage_ns(spec, L: int, reps: int = STAGE_REPS) -> list[dict]:
    """CPU ns per run and call of each stage's lane loop (best of 3), and per
    trajectory-step (times its calls per step)."""
    from gyrover.engine.entry import LANE_LLVM_OPTIONS, _call

    fns, per_step, fill = _stage_fns(spec, L)
    out = []
    for name, f in fns.items():
        W, SD = fill()
        _call(f, W, SD, 1, options=LANE_LLVM_OPTIONS)  # compile
        best = math.inf
        for _ in range(3):
            W, SD = fill()
            c0 = time.process_time()
            f(W, SD, reps)
            best = min(best, time.process_time() - c0)
        ns = best / (reps * L) * 1e9
        out.append({"stage": name, "ns_per_call": ns, "calls_per_step": per_step[name],
                    "ns_per_step": ns * per_step[name]})
    return out


_ISA_PROBE = """
import re, sys
sys.path.insert(0, {bench!r})
from lanes import engines, spec_of
from gyrover.engine.compiled import rollout_engine
spec = spec_of({task!r}, {name!r}, {realism!r}, 40, 0.01)
for label, eng in engines(spec).items():
    rollout_engine(eng, spec)
    asm = "\\n".join(eng.fn.inspect_asm().values())
    n = [len(re.findall(r"\\tv\\w+pd\\t[^\\n]*%" + w, asm)) for w in ("zmm", "ymm", "xmm")]
    fma = len(re.findall(r"\\tv?f(n)?m(add|sub)(132|213|231)?[sp][sd]\\t", asm))
    print(label.replace(" ", "_"), *n, fma)
"""


def isa_counts(task: str, name: str, realism: str) -> dict:
    code = _ISA_PROBE.format(bench=str(Path(__file__).resolve().parent), task=task, name=name,
                             realism=realism)
    with tempfile.TemporaryDirectory() as d:
        env = {**os.environ, "GYROVER_CACHE_DIR": d}
        r = subprocess.run([sys.executable, "-c", code], env=env, capture_output=True,
                           text=True, check=True)
    out = {}
    for line in r.stdout.strip().splitlines():
        label, z, y, x, fma = line.split()
        z, y, x = int(z), int(y), int(x)
        out[label.replace("_", " ")] = {"zmm": z, "ymm": y, "xmm": x, "fma": int(fma),
                                        "widest_doubles": 8 if z else 4 if y else 2 if x else 1}
    return out


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true", help="shorter runs")
    ap.add_argument("--isa", action="store_true", help="count the vector instructions")
    ap.add_argument("--json", type=Path, help="write the figures to this JSON file")
    ap.add_argument("--only", help="run only cases whose 'task/name/realism' contains this")
    ap.add_argument("--n", type=int, help="runs per case (default 512; --quick 256)")
    ap.add_argument("--duration", type=float, help="run length [s] (default 2; --quick 0.5)")
    ap.add_argument("--stages", action="store_true",
                    help="also time each stage's lane loop alone (generic lane driver)")
    a = ap.parse_args(argv)
    numba.set_num_threads(1)
    n, duration = (256, 0.5) if a.quick else (512, 2.0)
    n, duration = a.n or n, a.duration or duration
    rows = []
    for task, name, realism in CASES:
        label = f"{task}/{name} realism={realism}"
        if a.only and a.only not in f"{task}/{name}/{realism}":
            continue
        spec = spec_of(task, name, realism, n, duration)
        warm = spec_of(task, name, realism, 40, 0.01)
        for eng_label, eng in engines(spec).items():
            w0 = time.perf_counter()
            rollout_engine(eng, warm)  # compile or load
            first = time.perf_counter() - w0
            ns, steps = cpu_ns_per_step(eng, spec)
            rows.append({"case": label, "engine": eng_label, "N": n, "duration_s": duration,
                         "steps": steps, "cpu_ns_per_step": ns, "first_call_s": first})
            print(f"  {label:<40} {eng_label:<22} {ns:9.1f} ns/step (first call {first:.1f} s)",
                  file=sys.stderr)
    stages = {}
    if a.stages:
        from gyrover.engine.lanes import GENERIC_LANES

        for task, name, realism in CASES:
            if a.only and a.only not in f"{task}/{name}/{realism}":
                continue
            spec = spec_of(task, name, realism, GENERIC_LANES, duration)
            stages[f"{task}/{name} realism={realism}"] = stage_ns(spec, GENERIC_LANES)
    isa = {}
    if a.isa:
        for task, name, realism in CASES:
            if a.only and a.only not in f"{task}/{name}/{realism}":
                continue
            isa[f"{task}/{name} realism={realism}"] = isa_counts(task, name, realism)
    mach = machine()
    print(f"\nMachine: {mach['cpu']} ({' '.join(cpu_flags())}), {mach['cores']} cores, load "
          f"average {mach['load_avg_1min']:.2f} at start, {os.getloadavg()[0]:.2f} at the end; "
          f"vector width setting {mach['vector_width']}; numba {mach['numba']}, 1 thread; "
          f"N = {n}, {duration:g} s runs, CPU time best of 3\n")
    print("| case | engine | trajectory-steps | CPU ns/step | per-run / this | M steps/s "
          "on 2 cores (ideal) | first call [s] |")
    print("|---|---|---:|---:|---:|---:|---:|")
    base = {r["case"]: r["cpu_ns_per_step"] for r in rows if r["engine"] == "per-run"}
    for r in rows:
        ns = r["cpu_ns_per_step"]
        print(f"| {r['case']} | {r['engine']} | {r['steps']:,} | {ns:.1f} | "
              f"{base[r['case']] / ns:.2f}x | {2e3 / ns:.1f} | {r['first_call_s']:.1f} |")
    if stages:
        print(f"\nEach stage's lane loop alone ({STAGE_REPS} calls over a block of lanes, "
              "CPU ns per run and call, best of 3):\n")
        print("| case | stage | ns per call | calls per step | ns per step |")
        print("|---|---|---:|---:|---:|")
        for case, per in stages.items():
            for v in per:
                print(f"| {case} | {v['stage']} | {v['ns_per_call']:.1f} | "
                      f"{v['calls_per_step']} | {v['ns_per_step']:.1f} |")
            print(f"| {case} | **sum** | | | **{sum(v['ns_per_step'] for v in per):.1f}** |")
    if isa:
        print("\nPacked-double instructions in the compiled code, by register width:\n")
        print("| case | engine | zmm (8 doubles) | ymm (4) | xmm (2) | widest | FMA |")
        print("|---|---|---:|---:|---:|---:|---:|")
        for case, per in isa.items():
            for label, v in per.items():
                print(f"| {case} | {label} | {v['zmm']} | {v['ymm']} | {v['xmm']} | "
                      f"{v['widest_doubles']} | {v['fma']} |")
    if a.json:
        a.json.write_text(json.dumps({"machine": mach, "rows": rows, "isa": isa,
                                      "stages": stages}, indent=2) + "\n")
    return 0


if __name__ == "__main__":
    sys.exit(main())
