"""Where a cold compile's time goes: LLVM's optimisation or numba's typing and lowering.

    python benchmarks/jit_cold.py

Times a fresh process with an empty cache to its first result (position/improved with
realism=paper: 10 runs, the per-run driver; 100 runs, the generic lane engine), with
numba's LLVM optimisation level at its default (3) and at 0. The difference is what
LLVM's optimisation costs; what is left at 0 is numba (typing, lowering) and the imports.
"""

from __future__ import annotations

import os
import subprocess
import sys
import tempfile

_CASE = """
import time; t = time.perf_counter()
import numpy as np
from gyrover.engine import simulate_batch
from gyrover.scenario import load_scenario
from gyrover.studies.batch import batch_kwargs
sc = load_scenario("position", "improved", overrides={{"realism": "paper"}})
simulate_batch(sc.controller, np.repeat(sc.s0[None], {n}, 0), engine="numba",
               **batch_kwargs(sc, 0.01))
print(time.perf_counter() - t)
"""


def main() -> None:
    print(f"load average {os.getloadavg()[0]:.2f}; position/improved realism=paper, a fresh "
          "process with an empty cache to its first result\n")
    print("| engine | NUMBA_OPT | cold [s] |")
    print("|---|---:|---:|")
    for n, name in ((10, "per-run driver (10 runs)"), (100, "generic lanes (100 runs)")):
        for opt in ("3", "0"):
            with tempfile.TemporaryDirectory() as d:
                env = {**os.environ, "GYROVER_CACHE_DIR": d, "NUMBA_OPT": opt}
                r = subprocess.run([sys.executable, "-c", _CASE.format(n=n)], env=env,
                                   capture_output=True, text=True, check=True)
            print(f"| {name} | {opt} | {float(r.stdout.split()[-1]):.1f} |", flush=True)


if __name__ == "__main__":
    main()
