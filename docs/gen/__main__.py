"""Driver of `make docs`: ``python -m docs.gen [--check] [NAME ...]`` from the repository root.

Rewrites every generated block of README.md and docs/*.md (or only the blocks of the
generators NAME) with its generator's output. ``--check`` writes nothing and exits 1 if a
document would change other than in its ``(wall clock)`` lines. ``--list`` prints the
generators. Bad input (an unknown NAME, broken markers): one line on stderr, exit 2.
"""

from __future__ import annotations

import argparse
import sys
import time

from .markers import MarkerError, doc_files, find_blocks, rewrite, strip_wall_clock


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(prog="python -m docs.gen", description=__doc__.split("\n")[0])
    ap.add_argument("names", nargs="*", help="generators to run (default: every block)")
    ap.add_argument("--check", action="store_true", help="compare, write nothing")
    ap.add_argument("--list", action="store_true", help="print the generators and exit")
    a = ap.parse_args(argv)
    from . import GENERATORS

    if a.list:
        print("\n".join(GENERATORS))
        return 0
    unknown = [n for n in a.names if n not in GENERATORS]
    if unknown:
        print(f"error: unknown generator {unknown[0]!r} (see --list)", file=sys.stderr)
        return 2
    docs = {}
    try:
        for path in doc_files():
            text = path.read_text()
            blocks = find_blocks(text, str(path))
            for b in blocks:
                if b.name not in GENERATORS:
                    raise MarkerError(f"{path}:{b.begin + 1}: unknown generator {b.name!r}")
            if blocks:
                docs[path] = (text, blocks)
    except MarkerError as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 2
    outputs: dict[str, str] = {}
    changed, failed = [], []
    for path, (text, blocks) in docs.items():
        for b in blocks:
            if b.name in outputs or (a.names and b.name not in a.names):
                continue
            t = time.perf_counter()
            try:
                outputs[b.name] = GENERATORS[b.name]()
            except Exception as exc:  # keep the old block; the others still get written
                failed.append(b.name)
                print(f"error: {b.name}: {type(exc).__name__}: {exc}", file=sys.stderr)
                continue
            print(f"{b.name}: {time.perf_counter() - t:.1f} s", file=sys.stderr, flush=True)
        text = path.read_text()  # again: the generators may have run for minutes
        try:
            blocks = find_blocks(text, str(path))
        except MarkerError as exc:  # edited meanwhile into a broken state: leave it
            print(f"error: {exc}", file=sys.stderr)
            failed.append(str(path))
            continue
        current = {b.name: "\n".join(text.splitlines()[b.begin + 1:b.end]) for b in blocks}
        new = rewrite(text, {**current, **outputs}, str(path))
        if strip_wall_clock(new) != strip_wall_clock(text):
            changed.append(path)
        if not a.check and new != text:
            path.write_text(new)
    for path in changed:
        print(f"{'differs' if a.check else 'rewrote'}: {path}", file=sys.stderr)
    return 1 if failed or (a.check and changed) else 0


if __name__ == "__main__":
    sys.exit(main())
