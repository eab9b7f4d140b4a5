"""Where a cold compile's time goes, function by function: numba's compile events.

    python benchmarks/jit_events.py            # the generic lane engine (100 runs)
    python benchmarks/jit_events.py --per-run  # the per-run driver (10 runs)
    python benchmarks/jit_events.py --top 40

Runs ``benchmarks/jit_cold.py``'s case (position/improved with realism=paper, a fresh
process, an empty cache) while listening to numba's ``numba:compile`` events, and prints
each compiled function's own time (its compile minus the compiles it triggered: typing,
lowering, and LLVM's optimisation and code generation of its module, into which numba
links the code of everything it calls).
"""

from __future__ import annotations

import argparse
import os
import subprocess
import sys
import tempfile
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))

from jit_cold import _CASE  # noqa: E402  (the same case, timed to its first result)

_LISTEN = """
from numba.core import event
rec = event.RecordingListener()
event.register("numba:compile", rec)
"""

_REPORT = """
import collections
own = collections.Counter()
stack = []  # (name, start, time of the compiles it triggered)
for ts, ev in rec.buffer:
    d = ev.data or {{}}
    name = d["dispatcher"].py_func.__qualname__ if "dispatcher" in d else "?"
    if ev.is_start:
        stack.append([name, ts, 0.0])
    else:
        name, t0, inner = stack.pop()
        own[name] += ts - t0 - inner
        if stack:
            stack[-1][2] += ts - t0
for name, v in own.most_common({top}):
    print(f"{{v:.2f}} {{name}}")
"""


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--per-run", action="store_true", help="the per-run driver (10 runs)")
    ap.add_argument("--top", type=int, default=20, help="functions to list (default 20)")
    a = ap.parse_args()
    n = 10 if a.per_run else 100
    with tempfile.TemporaryDirectory() as d:
        env = {**os.environ, "GYROVER_CACHE_DIR": d}
        probe = _LISTEN + _CASE.format(n=n) + _REPORT.format(top=a.top)
        r = subprocess.run([sys.executable, "-c", probe], env=env, capture_output=True,
                           text=True, check=True)
    total, *rows = r.stdout.split("\n")
    engine = "per-run driver (10 runs)" if a.per_run else "generic lanes (100 runs)"
    print(f"load average {os.getloadavg()[0]:.2f}; position/improved realism=paper, "
          f"{engine}: {float(total):.1f} s to the first result from an empty cache\n")
    print("| own compile time [s] | function |")
    print("|---:|---|")
    for row in filter(None, rows):
        t, name = row.split(" ", 1)
        print(f"| {t} | `{name}` |")


if __name__ == "__main__":
    main()
