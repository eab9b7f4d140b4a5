"""CPU ns per trajectory-step of each law: the lane drivers and the per-run driver side by side.

    python benchmarks/lanes.py                 # every law, realism=ideal and paper
    python benchmarks/lanes.py --quick         # shorter runs
    python benchmarks/lanes.py --isa           # also count the packed-double instructions
    python benchmarks/lanes.py --json FILE
    python benchmarks/lanes.py --n 2000 --duration 1 --only paper
    python benchmarks/lanes.py --stages --only position/improved/paper   # by difference

Each figure is the process CPU time (``time.process_time``) of one ``rollout_engine``
call on one numba thread, best of 3 (``--repeat``), divided by the trajectory-steps the
runs took (runs that fall stop early). The engines are compiled (or loaded) by a warm-up call first.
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
import sys
import time
from pathlib import Path

import numba
import numpy as np

import gyrover.engine  # noqa: F401  (before anything compiles: the vector width)

sys.path.insert(0, str(Path(__file__).resolve().parent))

from run import cpu_flags, isa_probe, machine  # noqa: E402  (benchmarks/run.py)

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


def stage_split(task: str, name: str, n: int, duration: float) -> list[dict]:
    """The hardware robot's share of a step, by difference of whole engines (each part
    of the lane loops vectorises only as compiled in the engine, so it is measured
    there): realism=paper; the same robot with the ideal robot's exact ``observe`` (no
    sensors, noise, estimator, camera); the ideal robot. CPU ns per step, per-run and
    generic lane driver, best of 3."""
    import dataclasses

    from gyrover.robot import ideal_robot

    paper = spec_of(task, name, "paper", n, duration)
    exact = dataclasses.replace(paper, robot=dataclasses.replace(
        paper.robot, observe=ideal_robot(paper.robot.kind).observe))
    ideal = spec_of(task, name, "ideal", n, duration)
    out = []
    for label, spec in (("realism=paper", paper), ("paper, exact observe", exact),
                        ("ideal robot", ideal)):
        warm = dataclasses.replace(spec, s0=spec.s0[:40], pp=spec.pp[:40], pc=spec.pc[:40],
                                   hp=spec.hp[:40], g=spec.g[:40], ref=spec.ref[:40],
                                   seed=spec.seed[:40], n_ctrl=10)
        row = {"variant": label}
        for eng_label, eng in (("per-run", per_run_engine(spec)),
                               ("generic lanes", generic_lane_engine(spec))):
            rollout_engine(eng, warm)
            row[eng_label] = cpu_ns_per_step(eng, spec)[0]
        out.append(row)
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
    return {label.replace("_", " "): v for label, v in isa_probe(code).items()}


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true", help="shorter runs")
    ap.add_argument("--isa", action="store_true", help="count the vector instructions")
    ap.add_argument("--json", type=Path, help="write the figures to this JSON file")
    ap.add_argument("--only", help="run only cases whose 'task/name/realism' contains this")
    ap.add_argument("--n", type=int, help="runs per case (default 512; --quick 256)")
    ap.add_argument("--duration", type=float, help="run length [s] (default 2; --quick 0.5)")
    ap.add_argument("--repeat", type=int, default=3,
                    help="timed calls per engine, the best kept (default 3)")
    ap.add_argument("--stages", action="store_true",
                    help="also the hardware robot's share by difference (realism=paper, "
                         "exact observe, ideal robot)")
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
            ns, steps = cpu_ns_per_step(eng, spec, a.repeat)
            rows.append({"case": label, "engine": eng_label, "N": n, "duration_s": duration,
                         "steps": steps, "cpu_ns_per_step": ns, "first_call_s": first})
            print(f"  {label:<40} {eng_label:<22} {ns:9.1f} ns/step (first call {first:.1f} s)",
                  file=sys.stderr)
    stages = {}
    if a.stages:
        for task, name, realism in CASES:
            if realism != "paper" or (a.only and a.only not in f"{task}/{name}/{realism}"):
                continue
            stages[f"{task}/{name}"] = stage_split(task, name, n, duration)
    isa = {}
    if a.isa:
        for task, name, realism in CASES:
            if a.only and a.only not in f"{task}/{name}/{realism}":
                continue
            isa[f"{task}/{name} realism={realism}"] = isa_counts(task, name, realism)
    mach = machine()
    print(f"\nMachine: {mach['cpu']} (LLVM: {mach.get('llvm_cpu', '?')}; "
          f"{' '.join(cpu_flags())}), {mach['cores']} cores, load "
          f"average {mach['load_avg_1min']:.2f} at start, {os.getloadavg()[0]:.2f} at the end; "
          f"vector width setting {mach['vector_width']}; numba {mach['numba']}, 1 thread; "
          f"N = {n}, {duration:g} s runs, CPU time best of {a.repeat}\n")
    print("| case | engine | trajectory-steps | CPU ns/step | per-run / this | M steps/s "
          "on 2 cores (ideal) | first call [s] |")
    print("|---|---|---:|---:|---:|---:|---:|")
    base = {r["case"]: r["cpu_ns_per_step"] for r in rows if r["engine"] == "per-run"}
    for r in rows:
        ns = r["cpu_ns_per_step"]
        print(f"| {r['case']} | {r['engine']} | {r['steps']:,} | {ns:.1f} | "
              f"{base[r['case']] / ns:.2f}x | {2e3 / ns:.1f} | {r['first_call_s']:.1f} |")
    if stages:
        print("\nThe hardware robot's share, by difference of whole engines (CPU ns per "
              "step, best of 3):\n")
        print("| case | variant | per-run | generic lanes |")
        print("|---|---|---:|---:|")
        for case, per in stages.items():
            for v in per:
                print(f"| {case} | {v['variant']} | {v['per-run']:.1f} | "
                      f"{v['generic lanes']:.1f} |")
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
