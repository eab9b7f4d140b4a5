"""Benchmark table: trajectory-steps per second of every way gyrover can run a closed loop.

    python benchmarks/run.py            # the full table (a few minutes on 2 cores)
    python benchmarks/run.py --quick    # shorter runs (about a minute)
    python benchmarks/run.py --sweep    # also the 100,000-run sweep (10 s, 1 ms) with its RSS

A *trajectory-step* is one 1 ms control sample of one run (law + one RK4 step of the plant);
runs that fall stop early and count only the steps they took. The closed loop is Prop. 1
(balance/paper) on the ideal torque plant unless the row says otherwise, from random
starts near upright (mostly inside D, steady-turn wheel rate). Each row is timed once
after a warm-up call that compiles (or loads) its engine; JIT timings are measured in
fresh subprocesses. Prints one Markdown table (and ``--json FILE`` writes the figures).
"""

from __future__ import annotations

import argparse
import json
import math
import os
import platform
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))

import plain  # noqa: E402  (benchmarks/plain.py)

from gyrover import Params  # noqa: E402
from gyrover.batch import LANES, rollout_numba  # noqa: E402  (the public facade)
from gyrover.control import get_controller  # noqa: E402
from gyrover.control.balance import steady_turn_gamma_dot  # noqa: E402
from gyrover.sim import make_batch_spec, rollout_numpy, simulate  # noqa: E402
from gyrover.studies.batch import steps_taken  # noqa: E402

P = Params()
PROP1 = get_controller("balance", "paper")
H = 1e-3


def balance_starts(n: int, seed: int = 0) -> np.ndarray:
    rng = np.random.default_rng(seed)
    s0 = np.zeros((n, 8))
    s0[:, 3] = math.pi / 2 + rng.uniform(-0.3, 0.3, n)
    s0[:, 6] = rng.uniform(-0.3, 0.3, n)
    s0[:, 5] = rng.choice([-1.0, 1.0], n) * rng.uniform(0.2, 1.0, n)
    s0[:, 7] = steady_turn_gamma_dot(P, s0[:, 3], s0[:, 5])
    return s0


def timed(fn):
    """(result, wall seconds); ``timed.cpu`` holds the process CPU seconds of the call
    (all threads), which a machine shared with other jobs inflates less than wall time."""
    t0, c0 = time.perf_counter(), time.process_time()
    out = fn()
    timed.cpu = time.process_time() - c0
    return out, time.perf_counter() - t0


def machine() -> dict:
    import numba

    model = platform.processor() or "?"
    try:
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if line.startswith("model name"):
                model = line.split(":", 1)[1].strip()
                break
    except OSError:
        pass
    import llvmlite.binding as llvm

    from gyrover import _isa as isa

    return {"cpu": model, "llvm_cpu": llvm.get_host_cpu_name(), "cpu_flags": cpu_flags(),
            "cores": os.cpu_count(),
            "vector_width": isa.vector_width_setting(),
            "load_avg_1min": os.getloadavg()[0],
            "python": platform.python_version(), "numpy": np.__version__,
            "numba": numba.__version__, "numba_threads": numba.get_num_threads(),
            "svml": bool(getattr(numba.config, "USING_SVML", False))}


def run_balance_batch(n: int, duration: float, engine: str, lanes: bool | None = None):
    s0 = balance_starts(n)
    spec = make_batch_spec(PROP1, s0, plant_params=P.as_array(), duration=duration)
    if engine == "numba":
        for m in (1, LANES):  # both entry points of the lane engine (one lane, blocks)
            rollout_numba(make_batch_spec(PROP1, s0[:m], plant_params=P.as_array(),
                                          duration=0.01), lanes)
        r, dt = timed(lambda: rollout_numba(spec, lanes))
    else:
        r, dt = timed(lambda: rollout_numpy(spec))
    return steps_taken(r, duration, H), dt


def run_tracking_batch(n: int, duration: float, realism: str):
    from gyrover.scenario import load_scenario
    from gyrover.studies.batch import batch_kwargs
    from gyrover.studies.sweep import default_vary

    sc = load_scenario("position", "improved", overrides={"realism": realism})
    rng = np.random.default_rng(1)
    s0 = np.repeat(sc.s0[None], n, 0)
    for k, (lo, hi) in default_vary("position", sc).items():
        s0[:, ("x0", "y0", "alpha0").index(k)] = rng.uniform(lo, hi, n)
    from gyrover.engine.lanes import GENERIC_LANES
    from gyrover.sim import simulate_batch

    kw = batch_kwargs(sc, duration)
    # compile (or load) outside the timing: a block of runs, so the driver of n runs
    for m in (4, GENERIC_LANES):
        simulate_batch(sc.controller, s0[:m], engine="numba", **{**kw, "duration": 0.01})
    r, dt = timed(lambda: simulate_batch(sc.controller, s0, engine="numba", **kw))
    return steps_taken(r, duration, H), dt


_JIT_CASES = {
    # label: code run in a fresh process after the imports, timed to its first result
    "balance/paper, 1 run": (
        "c=get_controller('balance','paper');"
        "s0=np.array([[0,0,0,math.pi/2+0.1,0,0.5,0,-8.0]]);"
        "simulate_batch(c, s0, engine='numba', plant_params=P.as_array(), duration=0.01)"),
    "balance/paper, 1,000 runs": (
        "c=get_controller('balance','paper');"
        "s0=np.repeat([[0,0,0,math.pi/2+0.1,0,0.5,0,-8.0]], 1000, 0);"
        "simulate_batch(c, s0, engine='numba', plant_params=P.as_array(), duration=0.01)"),
    # 10 runs: fewer than a generic lane block, the per-run driver; 100: the lane driver
    "position/improved realism=paper, 10 runs": (
        "from gyrover.scenario import load_scenario;"
        "from gyrover.studies.batch import batch_kwargs;"
        "sc=load_scenario('position','improved',overrides={'realism':'paper'});"
        "kw={**batch_kwargs(sc, 0.01)};"
        "simulate_batch(sc.controller, np.repeat(sc.s0[None], 10, 0), engine='numba', **kw)"),
    "position/improved realism=paper, 100 runs": (
        "from gyrover.scenario import load_scenario;"
        "from gyrover.studies.batch import batch_kwargs;"
        "sc=load_scenario('position','improved',overrides={'realism':'paper'});"
        "kw={**batch_kwargs(sc, 0.01)};"
        "simulate_batch(sc.controller, np.repeat(sc.s0[None], 100, 0), engine='numba', **kw)"),
}


def jit_times() -> dict:
    """Cold (empty cache) and warm (cached) time from a fresh process to the first result,
    for the Prop. 1 lane engine's two entries (one run; blocks), the per-run driver and
    the generic lane driver on position/improved with realism=paper."""
    head = ("import time; t=time.perf_counter();"
            "import numpy as np, math;"
            "from gyrover import Params; from gyrover.control import get_controller;"
            "from gyrover.sim import simulate_batch; P=Params();")
    out = {}
    for case, body in _JIT_CASES.items():
        code = head + body + ";print(time.perf_counter()-t)"
        with tempfile.TemporaryDirectory() as d:
            env = {**os.environ, "GYROVER_CACHE_DIR": d}
            for label in ("cold", "warm"):
                r = subprocess.run([sys.executable, "-c", code], env=env, capture_output=True,
                                   text=True, check=True)
                out[f"{case}: {label}"] = float(r.stdout.strip().splitlines()[-1])
    return out


_ISA_PROBE = """
import math, re, warnings, numpy as np
from gyrover import Params
from gyrover.control import get_controller
from gyrover.engine import make_batch_spec
from gyrover.engine.compiled import compile_engine, rollout_compiled
P = Params(); c = get_controller("balance", "paper")
s0 = np.repeat([[0, 0, 0, math.pi / 2 + 0.1, 0, 0.5, 0, -8.0]], 64, 0)
spec = make_batch_spec(c, s0, plant_params=P.as_array(), duration=0.01)
from gyrover.scenario import load_scenario
from gyrover.studies.batch import batch_kwargs
sc = load_scenario("position", "improved")
track = make_batch_spec(sc.controller, np.repeat(sc.s0[None], 40, 0),
                        **batch_kwargs(sc, 0.01))
sc = load_scenario("position", "improved", overrides={"realism": "paper"})
hw = make_batch_spec(sc.controller, np.repeat(sc.s0[None], 40, 0), **batch_kwargs(sc, 0.01))
for name, sp, lanes in (("lanes", spec, True), ("per-run", spec, False),
                        ("generic-lanes(position/improved)", track, True),
                        ("per-run(position/improved)", track, False),
                        ("generic-lanes(position/improved,paper)", hw, True),
                        ("per-run(position/improved,paper)", hw, False)):
    rollout_compiled(sp, lanes=lanes)
    asm = "\\n".join(compile_engine(sp, lanes=lanes).fn.inspect_asm().values())
    n = {w: len(re.findall(r"\\tv\\w+pd\\t[^\\n]*%" + w, asm)) for w in ("zmm", "ymm", "xmm")}
    fma = len(re.findall(r"\\tv?f(n)?m(add|sub)(132|213|231)?[sp][sd]\\t", asm))
    print(name, n["zmm"], n["ymm"], n["xmm"], fma)
from gyrover.engine.lanes import lane_step_engine
from gyrover.engine.step import BatchStep
env = BatchStep("torque", plant_params=P.as_array(), n=64, control_period=0.01, max_step=1e-3,
                threads=1, lanes=True)
env.reset(s0); env.step(np.zeros((64, 2)))
asm = "\\n".join(lane_step_engine().fn.inspect_asm().values())
n = {w: len(re.findall(r"\\tv\\w+pd\\t[^\\n]*%" + w, asm)) for w in ("zmm", "ymm", "xmm")}
fma = len(re.findall(r"\\tv?f(n)?m(add|sub)(132|213|231)?[sp][sd]\\t", asm))
print("lane-step", n["zmm"], n["ymm"], n["xmm"], fma)
"""


def vector_width() -> dict:
    """Packed-double instructions in the compiled lane and per-run engines, by register
    width (zmm: 8 doubles, ymm: 4, xmm: 2), compiled in a fresh process with an empty
    cache (numba cannot show the assembly of code loaded from its cache)."""
    return isa_probe(_ISA_PROBE)


def isa_probe(code: str) -> dict:
    """Run ``code`` in a fresh process with an empty cache; each line it prints, ``label
    zmm ymm xmm fma`` (counts of packed-double and FMA instructions), by label."""
    with tempfile.TemporaryDirectory() as d:
        env = {**os.environ, "GYROVER_CACHE_DIR": d}
        r = subprocess.run([sys.executable, "-c", code], env=env, capture_output=True,
                           text=True, check=True)
    out = {}
    for line in r.stdout.strip().splitlines():
        name, z, y, x, fma = line.split()
        z, y, x = int(z), int(y), int(x)
        width = 8 if z else 4 if y else 2 if x else 1
        out[name] = {"zmm": z, "ymm": y, "xmm": x, "widest_doubles": width, "fma": int(fma)}
    return out


def cpu_flags() -> list[str]:
    try:
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if line.startswith("flags"):
                have = set(line.split(":", 1)[1].split())
                return [f for f in ("avx2", "fma", "avx512f", "avx512dq", "avx512vl")
                        if f in have]
    except OSError:
        pass
    return []


def sweep_100k() -> dict:
    """The acceptance sweep: 100,000 runs of Prop. 1, 10 s at 1 ms, through the CLI."""
    cmd = [sys.executable, "-m", "gyrover", "sweep", "balance", "--param", "k2=0.5:2:10",
           "--runs-per-point", "10000", "--duration", "10", "--json", "--no-progress"]
    # this child's own resource use (os.wait4): RUSAGE_CHILDREN's max RSS is the largest
    # of all children so far, the JIT timings' compiler processes included
    with tempfile.TemporaryFile("w+") as out:
        t0 = time.perf_counter()
        p = subprocess.Popen(cmd, stdout=out, stderr=subprocess.DEVNULL, text=True)
        _, status, ru = os.wait4(p.pid, 0)
        wall = time.perf_counter() - t0
        p.returncode = os.waitstatus_to_exitcode(status)
        if p.returncode:
            raise subprocess.CalledProcessError(p.returncode, cmd)
        out.seek(0)
        s = json.loads(out.read())
    rss = ru.ru_maxrss / 1024  # KiB -> MiB
    cpu = ru.ru_utime + ru.ru_stime
    return {"wall_s": wall, "cpu_s": cpu, "max_rss_mib": rss,
            "n_runs": s["n_runs"],
            "steps_per_s": s["trajectory_steps_per_s"], "success": s["success_rate_overall"]}


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true", help="shorter runs")
    ap.add_argument("--sweep", action="store_true", help="also time the 100,000-run sweep")
    ap.add_argument("--json", type=Path, help="write the figures to this JSON file")
    a = ap.parse_args(argv)
    q = 0.2 if a.quick else 1.0
    mach = machine()
    rows: list[dict] = []

    def add(case, n, duration, steps, wall, note=""):
        cpu = timed.cpu  # of the timed call just made
        rows.append({"case": case, "N": n, "duration_s": duration, "wall_s": wall,
                     "steps_per_s": steps / wall, "cpu_s": cpu,
                     "ns_cpu_per_step": cpu / steps * 1e9, "note": note})
        print(f"  {case:<46} N={n:<7} {steps / wall / 1e6:9.3f} M steps/s", file=sys.stderr)

    print("benchmarking (progress on stderr) ...", file=sys.stderr)
    # plain Python
    T = 2.0 * q
    (s_end, nsteps), dt = timed(lambda: plain.rollout(P.as_array().tolist(),
                                                      balance_starts(1)[0].tolist(), duration=T))
    add("plain Python loop (math, RK4 1 ms)", 1, T, nsteps, dt)
    # scipy, continuous control
    T = 10.0 * q
    s0 = balance_starts(1)[0]
    simulate(PROP1, s0, plant_params=P, duration=0.1, control_period=0.0)
    r, dt = timed(lambda: simulate(PROP1, s0, plant_params=P, duration=T, control_period=0.0))
    add("scipy solve_ivp loop (DOP853, continuous law)", 1, T, T / H, dt,
        "steps = simulated time / 1 ms")
    # single run, compiled
    T = 10.0
    simulate(PROP1, s0, plant_params=P, duration=0.01)
    best = min(timed(lambda: simulate(PROP1, s0, plant_params=P, duration=T))[1]
               for _ in range(3))
    add("single-run engine (numba, N = 1, trajectory)", 1, T, T / H, best,
        f"one 10 s run: {best * 1e3:.1f} ms (target <= 20 ms)")
    # numpy over a batch
    T = 1.0 * q
    steps, dt = run_balance_batch(1000, T, "numpy")
    add("numpy batch engine", 1000, T, steps, dt)
    # compiled generic template vs the lane engine
    T = 2.0 * q
    steps, dt = run_balance_batch(10_000, T, "numba", lanes=False)
    add("batched numba, per-run driver", 10_000, T, steps, dt)
    for n, T in ((1_000, 10.0 * q), (10_000, 2.0 * q), (100_000, 0.5 * q)):
        steps, dt = run_balance_batch(n, T, "numba")
        add("batched numba (Prop. 1 lane engine)", n, T, steps, dt, "target >= 50 M/s")
    # tracking
    T = 5.0 * q
    for realism in ("ideal", "paper"):
        try:
            steps, dt = run_tracking_batch(1000, T, realism)
        except Exception as e:  # noqa: BLE001  (the hardware layer may be absent)
            print(f"  position/improved realism={realism}: skipped ({e})", file=sys.stderr)
            continue
        add(f"position/improved, realism={realism}", 1000, T, steps, dt,
            "target >= 20 M/s" if realism == "paper" else "")
    # the generic lane driver (the default for these laws) beside the per-run driver,
    # ideal robot and realism=paper (every law, CPU time: benchmarks/lanes.py)
    import lanes as lane_bench  # benchmarks/lanes.py

    from gyrover.engine.compiled import rollout_engine

    T = 5.0 * q
    for task, name, realism in (("position", "improved", "ideal"),
                                ("line", "improved", "ideal"),
                                ("position", "improved", "paper"),
                                ("line", "improved", "paper")):
        spec = lane_bench.spec_of(task, name, realism, 1000, T)
        warm = lane_bench.spec_of(task, name, realism, 40, 0.01)
        for label, eng in lane_bench.engines(spec).items():
            rollout_engine(eng, warm)
            r, dt = timed(lambda eng=eng, spec=spec: rollout_engine(eng, spec))
            add(f"{task}/{name}, realism={realism}, {label}", 1000, T,
                steps_taken(r, T, H), dt, "target >= 20 M/s" if realism == "paper" else "")
    base = rows[0]["steps_per_s"]
    jit = jit_times()
    isa = vector_width()
    sweep = sweep_100k() if a.sweep else None

    print(f"\nMachine: {mach['cpu']} (LLVM: {mach['llvm_cpu']}; {' '.join(mach['cpu_flags'])}), "
          f"{mach['cores']} cores, "
          f"load average {mach['load_avg_1min']:.2f} at start, {os.getloadavg()[0]:.2f} at the "
          f"end; vector width setting {mach['vector_width']}; Python {mach['python']}, numpy "
          f"{mach['numpy']}, numba {mach['numba']} ({mach['numba_threads']} threads, "
          f"SVML {'on' if mach['svml'] else 'off'})\n")
    print("| case | N | simulated [s] | wall [s] | trajectory-steps/s | x plain Python | "
          "CPU ns/step | note |")
    print("|---|---:|---:|---:|---:|---:|---:|---|")
    for r in rows:
        print(f"| {r['case']} | {r['N']:,} | {r['duration_s']:g} | {r['wall_s']:.3f} | "
              f"{r['steps_per_s'] / 1e6:.3f} M | {r['steps_per_s'] / base:,.3g} | "
              f"{r['ns_cpu_per_step']:.1f} | {r['note']} |")
    print("\nJIT, fresh process to first result (cold: empty cache, target < 10 s; warm: "
          "cached on disk):\n")
    print("| engine | cold [s] | warm [s] |")
    print("|---|---:|---:|")
    for case in _JIT_CASES:
        print(f"| {case} | {jit[case + ': cold']:.1f} | {jit[case + ': warm']:.1f} |")
    print("\nVector width of the compiled code (packed-double instructions by register):\n")
    print("| engine | zmm (8 doubles) | ymm (4) | xmm (2) | widest, doubles | FMA |")
    print("|---|---:|---:|---:|---:|---:|")
    for name, v in isa.items():
        print(f"| {name} | {v['zmm']} | {v['ymm']} | {v['xmm']} | "
              f"{v['widest_doubles']} | {v['fma']} |")
    if sweep:
        print(f"\nSweep of {sweep['n_runs']:,} runs (Prop. 1, 10 s, 1 ms) through `gyrover sweep`:"
              f" {sweep['wall_s']:.1f} s wall ({sweep['steps_per_s'] / 1e6:.1f} M steps/s), "
              f"{sweep['cpu_s']:.1f} s CPU, "
              f"max RSS {sweep['max_rss_mib']:.0f} MiB (targets: < 60 s, < 1024 MiB)")
    if a.json:
        a.json.write_text(json.dumps({"machine": mach, "rows": rows, "jit": jit,
                                      "vector_width": isa, "sweep": sweep}, indent=2) + "\n")
    return 0


if __name__ == "__main__":
    sys.exit(main())
