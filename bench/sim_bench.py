"""``make bench``, simulator part: runs the Rust benchmark
(crates/fluidamp-sim/benches/sim_speed.rs) and the numpy implementation of
the same plant and integrator (bench/numpy_plant.py) in one invocation and
merges the figures into results/bench.json.

results/bench.json is shared with other benchmarks: it is read, our keys are
replaced, and it is written back atomically under a lock, so keys written by
others (e.g. controller_update_median_ns) survive.

    python bench/sim_bench.py [--out results/bench.json] [--study results/numerics_study.json]
"""

from __future__ import annotations

import argparse
import datetime as _dt
import fcntl
import json
import os
import platform
import subprocess
import sys
import tempfile
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(Path(__file__).resolve().parent))

import numpy_plant  # noqa: E402

#: Hopsan 2.24 on the same plant (tests/data/hydraulic-open-loop/README.md):
#: 200 000 steps of 1e-5 s in 25.5 ms (median of 5, single thread, 2-core Xeon).
HOPSAN_S_PER_2S = 0.0255
HOPSAN_STEPS = 200_000


def run_rust(study: bool) -> dict:
    cmd = ["cargo", "bench", "-q", "-p", "fluidamp-sim", "--bench", "sim_speed", "--"]
    if study:
        cmd.append("--study")
    out = subprocess.run(cmd, cwd=ROOT, check=True, stdout=subprocess.PIPE, text=True).stdout
    # the bench prints exactly one JSON object (cargo's own output goes to stderr)
    line = [ln for ln in out.splitlines() if ln.startswith("{")][-1]
    return json.loads(line)


def merge_into(path: Path, keys: dict) -> dict:
    """Read-modify-write of a shared JSON file: replaces only `keys`."""
    path.parent.mkdir(parents=True, exist_ok=True)
    lock = path.with_suffix(path.suffix + ".lock")
    with open(lock, "w") as lk:
        fcntl.flock(lk, fcntl.LOCK_EX)
        data = {}
        if path.exists():
            try:
                data = json.loads(path.read_text())
            except json.JSONDecodeError:
                print(f"warning: {path} was not valid JSON; starting it afresh", file=sys.stderr)
        data.update(keys)
        fd, tmp = tempfile.mkstemp(dir=path.parent, prefix=".bench-", suffix=".json")
        with os.fdopen(fd, "w") as f:
            json.dump(data, f, indent=2, sort_keys=True)
            f.write("\n")
        os.replace(tmp, path)
    return data


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--out", default=str(ROOT / "results" / "bench.json"))
    ap.add_argument("--study", default=None, help="also write the integrator study (error vs cost) to this JSON file")
    args = ap.parse_args()

    rust = run_rust(study=args.study is not None)
    ref = rust["numpy_reference"]
    n, h = ref["steps"], ref["h"]

    # Same 0.2 s of case A at 1e-5 s in numpy and in plain floats, same process
    # invocation as the Rust run above; medians of 3.
    t_np, x_np = numpy_plant.time_median(lambda: numpy_plant.simulate_numpy(n, h), 3)
    t_py, x_py = numpy_plant.time_median(lambda: numpy_plant.simulate_floats(n, h), 3)
    # It must be the same computation: end states agree to rounding.
    for name, xe in (("numpy", list(x_np[:4])), ("floats", list(x_py))):
        for a, b in zip(xe, ref["x_end"]):
            if abs(a - b) > 1e-9 * max(abs(b), 1e-3):
                raise SystemExit(f"{name} implementation disagrees with Rust: {xe} vs {ref['x_end']}")
    numpy_ns = t_np / n * 1e9
    python_ns = t_py / n * 1e9
    rust_ns = ref["rust_ns_per_step"]

    rtf = {name: r["realtime_factor"] for name, r in rust["realtime_factor"].items()}
    keys = {
        "sim_ns_per_step": rust["sim_ns_per_step"],
        "sim_s_to_hopsan_accuracy": rust["sim_s_to_hopsan_accuracy"],
        "realtime_factor": rtf,
        "speedup_vs_numpy": numpy_ns / rust_ns,
        "sim_bench_details": {
            "measured_at": _dt.datetime.now(_dt.timezone.utc).isoformat(timespec="seconds"),
            "machine": f"{platform.machine()} {os.cpu_count()} cpus, load {os.getloadavg()[0]:.2f} (1 min) before the numpy run",
            "sim_ns_per_step": rust["sim_ns_per_step_note"],
            "sim_ns_per_step_cpu": rust["sim_ns_per_step_cpu"],
            "sim_ns_per_step_rk2": rust["sim_ns_per_step_rk2"],
            "sim_ns_per_step_error_vs_rumoca": rust["sim_ns_per_step_error_vs_rumoca"],
            "realtime_factor_cpu": {name: r["realtime_factor_cpu"] for name, r in rust["realtime_factor"].items()},
            "timing_note": "wall-clock medians (the figures above); *_cpu: this process's CPU time per run, the same runs, which excludes time spent waiting for a core on a shared machine",
            "hopsan_ns_per_step": HOPSAN_S_PER_2S / HOPSAN_STEPS * 1e9,
            "hopsan_s_per_2s": HOPSAN_S_PER_2S,
            "sim_s_to_hopsan_accuracy": rust["sim_s_to_hopsan_accuracy_note"],
            "sim_s_to_hopsan_accuracy_step_s": rust["sim_s_to_hopsan_accuracy_step_s"],
            "realtime_factor_runs": rust["realtime_factor"],
            "speedup_vs_numpy": f"case A, RK4, 1e-5 s, {n} steps: numpy {numpy_ns:.0f} ns/step, Rust {rust_ns:.1f} ns/step (medians)",
            "numpy_ns_per_step": numpy_ns,
            "python_floats_ns_per_step": python_ns,
            "speedup_vs_python_floats": python_ns / rust_ns,
            "rust_ns_per_step_numpy_span": rust_ns,
        },
    }
    data = merge_into(Path(args.out), keys)
    if args.study:
        Path(args.study).parent.mkdir(parents=True, exist_ok=True)
        Path(args.study).write_text(json.dumps(rust["study"], indent=1) + "\n")
    show = {k: data[k] for k in ("sim_ns_per_step", "sim_s_to_hopsan_accuracy", "realtime_factor", "speedup_vs_numpy")}
    print(json.dumps(show, indent=2))
    print(f"numpy {numpy_ns:.0f} ns/step, plain floats {python_ns:.0f} ns/step, Rust {rust_ns:.1f} ns/step; "
          f"Hopsan {HOPSAN_S_PER_2S / HOPSAN_STEPS * 1e9:.1f} ns/step")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
