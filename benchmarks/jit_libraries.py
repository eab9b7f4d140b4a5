"""Where LLVM's share of a cold compile goes, library by library.

    GYROVER_CACHE_DIR=$(mktemp -d) python benchmarks/jit_libraries.py

Compiles position/improved with realism=paper (10 runs: the per-run driver) in this
process, which must start with an empty cache, and times numba's three LLVM steps for
every code library it finalises: the function passes, the module passes (-O3, after the
callees are linked in) and the machine-code generation. numba finalises every kernel's
library on its own and again inside each caller it is linked into, so a wrapper that
only calls other kernels (the loop's rollout, sample, period, the RK stages) pays for
optimising and generating the code of everything below it once more.
"""

from __future__ import annotations

import collections
import os
import time

import numba.core.codegen as cg
import numpy as np

_STEPS = ("_optimize_functions", "_optimize_final_module", "_finalize_final_module")


def main() -> None:
    per: collections.Counter[str] = collections.Counter()
    for step in _STEPS:
        orig = getattr(cg.CPUCodeLibrary, step)

        def timed(self, *a, _orig=orig, _step=step, **k):
            t0 = time.perf_counter()
            r = _orig(self, *a, **k)
            dt = time.perf_counter() - t0
            per[self.name.split("<locals>.")[-1].split("$")[0][:48]] += dt
            per[f"(all libraries: {_step})"] += dt
            return r

        setattr(cg.CPUCodeLibrary, step, timed)

    from gyrover.scenario import load_scenario
    from gyrover.sim import simulate_batch
    from gyrover.studies.batch import batch_kwargs

    sc = load_scenario("position", "improved", overrides={"realism": "paper"})
    t0 = time.perf_counter()
    simulate_batch(sc.controller, np.repeat(sc.s0[None], 10, 0), engine="numba",
                   **batch_kwargs(sc, 0.01))
    total = time.perf_counter() - t0
    print(f"load average {os.getloadavg()[0]:.2f}; position/improved realism=paper, per-run "
          f"driver: first call {total:.2f} s (cold only if the cache was empty)\n")
    print("| library (or step) | LLVM [s] |")
    print("|---|---:|")
    for name, dt in per.most_common(16):
        print(f"| {name} | {dt:.2f} |")


if __name__ == "__main__":
    main()
