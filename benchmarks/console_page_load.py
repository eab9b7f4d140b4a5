"""How long a fresh browser context takes to show the robot's mode on the console page.

Starts ``gyrover console`` (the stand-in robot), a driving page, then opens ``--pages`` fresh
contexts in a row (as tests/test_console_browser.py does for its wrong-token check) and
prints, as JSON, the seconds from ``goto`` to the first telemetry in the mode readout, with
the load average (``os.getloadavg``) before and after::

    python benchmarks/console_page_load.py --pages 6
"""

from __future__ import annotations

import argparse
import json
import os
import sys
import tempfile
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "tests"))

ARGS = ["--no-sandbox", "--headless", "--disable-gpu", "--disable-background-networking",
        "--disable-component-update", "--disable-sync", "--no-first-run"]


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--pages", type=int, default=6)
    a = ap.parse_args()
    from console_proc import ConsoleProcess
    from playwright.sync_api import sync_playwright

    load0 = os.getloadavg()[0]
    times = []
    with tempfile.TemporaryDirectory() as d:
        s = ConsoleProcess(Path(d))
        try:
            with sync_playwright() as pw:
                b = pw.chromium.launch(executable_path="/usr/bin/chromium", args=ARGS)
                b.new_context().new_page().goto(s.url)  # the driver
                for _ in range(a.pages):
                    t0 = time.monotonic()
                    ctx = b.new_context()
                    pg = ctx.new_page()
                    pg.goto(s.url)
                    while pg.get_by_test_id("mode-readout").inner_text().strip() in ("-", ""):
                        time.sleep(0.05)
                    times.append(round(time.monotonic() - t0, 2))
                    ctx.close()
                b.close()
        finally:
            s.stop()
    print(json.dumps({"seconds": times, "load_before": load0,
                      "load_after": os.getloadavg()[0]}))


if __name__ == "__main__":
    main()
