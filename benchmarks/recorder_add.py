"""CPU time of the flight recorder's writer per message (``gyrover.system.recorder._Log``).

Writes ``--n`` ``sim/truth`` messages (each with its ``/tf`` pose) to a temporary MCAP file
and prints the process CPU time per message in ms, as JSON::

    python benchmarks/recorder_add.py --n 5000
"""

from __future__ import annotations

import argparse
import json
import tempfile
import time
from pathlib import Path

from gyrover.system import messages as M
from gyrover.system.recorder import _Log


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--n", type=int, default=5000)
    a = ap.parse_args()
    with tempfile.TemporaryDirectory() as d:
        log = _Log(str(Path(d) / "log.mcap"), 0.17)
        t = time.process_time()
        for k in range(a.n):
            log.add("sim/truth", M.Truth(k=k, x=0.0, y=0.0, alpha=0.0, beta=1.5, gamma=0.0,
                                         alpha_dot=0.0, beta_dot=0.0, gamma_dot=0.0, u1=0.0,
                                         u2=0.0))
        log.close()
        cpu = time.process_time() - t
    print(json.dumps({"messages": a.n, "cpu_ms_per_message": round(cpu / a.n * 1e3, 4)}))


if __name__ == "__main__":
    main()
