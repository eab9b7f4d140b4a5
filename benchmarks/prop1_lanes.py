"""CPU ns per trajectory-step of the Prop. 1 lane engine by compile setting.

    python benchmarks/prop1_lanes.py            # 256/512-bit vectors x interleave on/off
    python benchmarks/prop1_lanes.py --fma      # and 512 bits with multiply-adds fused

Each setting is compiled afresh in a process of its own (an empty cache: numba shows no
assembly of cached code), then times 20,000 runs of Prop. 1 (balance/paper, ideal torque
robot, starts of benchmarks/run.py) x 0.5 s at 1 ms on one numba thread, process CPU
time, best of 3, and counts the engine's packed-double instructions by register width.
``interleave off`` builds the engine without :data:`gyrover.engine.lanes.INTERLEAVE`
(LLVM's own choice of vectors in flight); ``256`` is ``GYROVER_VECTOR_WIDTH=256``.
``--fma`` adds the default setting compiled with ``fastmath={"contract"}`` (fused
multiply-adds, ``fma``: their count): what the engines' bit identity with the numpy engine
forgoes. Never used by the engines themselves.
"""

from __future__ import annotations

import os
import subprocess
import sys
import tempfile
from pathlib import Path

_PROBE = """
import re, sys, time
import numba
import gyrover.engine.lanes as lanes
if sys.argv[1] == "off":
    lanes.INTERLEAVE = ()
if sys.argv[2] == "fma":
    import functools
    lanes.njit = functools.partial(numba.njit, fastmath={{"contract"}})
sys.path.insert(0, {bench!r})
import run as R
from gyrover.control import get_controller
from gyrover.engine import make_batch_spec
from gyrover.engine.compiled import compile_engine, rollout_compiled
from gyrover.studies.batch import steps_taken
numba.set_num_threads(1)
c = get_controller("balance", "paper")
s0 = R.balance_starts(20000)
spec = make_batch_spec(c, s0, plant_params=R.P.as_array(), duration=0.5)
rollout_compiled(make_batch_spec(c, s0[:64], plant_params=R.P.as_array(), duration=0.01))
asm = "\\n".join(compile_engine(spec).fn.inspect_asm().values())
n = [len(re.findall(r"\\tv\\w+pd\\t[^\\n]*%" + w, asm)) for w in ("zmm", "ymm")]
n.append(len(re.findall(r"\\tvfn?m(?:add|sub)\\w*pd\\t", asm)))
best = 1e9
for _ in range(3):
    c0 = time.process_time()
    r = rollout_compiled(spec)
    best = min(best, time.process_time() - c0)
print(best / steps_taken(r, 0.5, 1e-3) * 1e9, *n)
"""


def main() -> None:
    bench = str(Path(__file__).resolve().parent)
    print(f"load average {os.getloadavg()[0]:.2f}; Prop. 1 lane engine, 20,000 runs x 0.5 s, "
          "1 thread, CPU time, best of 3\n")
    print("| vector width | interleave | CPU ns/step | zmm | ymm | fma |")
    print("|---:|---|---:|---:|---:|---:|")
    settings = [(w, il, "exact") for w in ("512", "256") for il in ("on", "off")]
    if "--fma" in sys.argv[1:]:
        settings.append(("512", "on", "fma"))
    for width, il, fp in settings:
        with tempfile.TemporaryDirectory() as d:
            env = {**os.environ, "GYROVER_CACHE_DIR": d, "GYROVER_VECTOR_WIDTH": width}
            r = subprocess.run([sys.executable, "-c", _PROBE.format(bench=bench), il, fp],
                               env=env, capture_output=True, text=True, check=True)
        ns, z, y, f = r.stdout.split()
        label = il if fp == "exact" else f"{il}, FMA (not bit-identical)"
        print(f"| {width} | {label} | {float(ns):.1f} | {z} | {y} | {f} |", flush=True)


if __name__ == "__main__":
    main()
