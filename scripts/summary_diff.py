"""Runs every shipped scenario with two builds of the example runner and
compares their summaries (and traces) number by number.

    cargo build --release -p fluidamp-sim --example run   # before and after
    python scripts/summary_diff.py OLD_RUN NEW_RUN [--rtol 1e-9]

OLD_RUN and NEW_RUN are the `run` example binaries (target/release/examples/run)
of the two versions. Wall time and the real-time factor are measured, not
computed, and are left out. Exit status 1 if any number differs by more
than rtol (relative, or absolute below 1e-300), or a trace is not identical.
"""

import argparse
import hashlib
import json
import math
import os
import subprocess
import sys
import tempfile
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
MEASURED = {"wall_time_s", "realtime_factor"}


def run(binary: str, scenario: Path, trace: Path) -> dict:
    out = subprocess.run([binary, str(scenario)], cwd=ROOT, env={**os.environ, "TRACE": str(trace)}, check=True, capture_output=True, text=True)
    return json.loads(out.stdout)


def numbers(node, path=""):
    """(path, value) of every leaf of a summary."""
    if isinstance(node, dict):
        for k, v in node.items():
            if k not in MEASURED:
                yield from numbers(v, f"{path}.{k}" if path else k)
    elif isinstance(node, list):
        for i, v in enumerate(node):
            yield from numbers(v, f"{path}[{i}]")
    else:
        yield path, node


def differs(a, b, rtol: float) -> bool:
    if isinstance(a, float) and isinstance(b, (int, float)) or isinstance(b, float) and isinstance(a, (int, float)):
        if math.isnan(a) and math.isnan(b):
            return False
        return abs(a - b) > rtol * max(abs(a), abs(b), 1e-300)
    return a != b


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("old")
    ap.add_argument("new")
    ap.add_argument("--rtol", type=float, default=1e-9)
    a = ap.parse_args()
    bad = 0
    with tempfile.TemporaryDirectory() as tmp:
        for sc in sorted((ROOT / "scenarios").rglob("*.toml")):
            name = sc.relative_to(ROOT)
            t_old, t_new = Path(tmp, "old.csv"), Path(tmp, "new.csv")
            s_old, s_new = run(a.old, sc, t_old), run(a.new, sc, t_new)
            old, new = dict(numbers(s_old)), dict(numbers(s_new))
            diffs = [(k, old.get(k), new.get(k)) for k in sorted(old.keys() | new.keys()) if differs(old.get(k), new.get(k), a.rtol)]
            same_trace = hashlib.sha256(t_old.read_bytes()).digest() == hashlib.sha256(t_new.read_bytes()).digest()
            exact = all(old[k] == new[k] or (isinstance(old[k], float) and math.isnan(old[k]) and math.isnan(new[k])) for k in old) and old.keys() == new.keys()
            verdict = "identical" if exact and same_trace else ("within rtol" if not diffs and same_trace else "DIFFERS")
            print(f"{name}: {len(old)} summary numbers, trace {'identical' if same_trace else 'DIFFERS'}: {verdict}")
            for k, x, y in diffs:
                print(f"    {k}: {x} -> {y}")
            bad += bool(diffs) or not same_trace
    return 1 if bad else 0


if __name__ == "__main__":
    sys.exit(main())
