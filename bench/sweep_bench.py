"""Sweep throughput benchmark (make bench-sweep, part of make bench): N two-second runs of the
Fig. 5 reference-rig scenario on a local Dask cluster of 2 workers, and a
1-worker vs 2-worker comparison on a smaller sweep (alternated, best of
--repeats, since the machine may be shared; the load average is recorded). Merges its keys into
results/bench.json (read-modify-write: other benchmarks own other keys).

    .venv/bin/python bench/sweep_bench.py [--runs 10000] [--speedup-runs 2000]
"""

from __future__ import annotations

import argparse
import json
import os
import tempfile
from pathlib import Path

from fluidamp.scenario import SCENARIO_DIR
from fluidamp.sweep import run_sweep

ROOT = Path(__file__).resolve().parents[1]


def spec(n: int, d: Path) -> Path:
    # n runs differing only in the sensor-noise seed: the cost of a 2 s run
    # of the nominal rig, nothing else
    p = d / f"bench_{n}.toml"
    p.write_text(
        f'name = "bench_sweep"\n[defaults]\nduration = 2.0\n[controllers.coordination]\n'
        f'[[map]]\nname = "seeds"\nbase = "{SCENARIO_DIR / "hydraulic_free_load.toml"}"\n'
        f"[map.grid]\nseed = {list(range(n))}\n"
    )
    return p


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--runs", type=int, default=10_000)
    ap.add_argument("--speedup-runs", type=int, default=2_000)
    ap.add_argument("--repeats", type=int, default=3)
    ap.add_argument("--json", type=Path, default=ROOT / "results" / "bench.json")
    a = ap.parse_args()
    load0 = os.getloadavg()[0]
    with tempfile.TemporaryDirectory() as td:
        td = Path(td)
        big = run_sweep(spec(a.runs, td), td / "big", workers=2, plots=False).info
        # 1 and 2 workers alternated, best of `repeats` each: the machine is
        # shared, and the fastest repeat is the one least disturbed
        ones, twos, failed = [], [], big["failed"]
        for i in range(a.repeats):
            for n, acc in ((1, ones), (2, twos)):
                r = run_sweep(spec(a.speedup_runs, td), td / f"w{n}_{i}", workers=n, plots=False).info
                acc.append(r["runs_per_s"])
                failed += r["failed"]
    keys = {
        "sweep_runs": big["rows"],
        "sweep_run_duration_s": 2.0,
        "sweep_elapsed_s": round(big["elapsed_s"], 2),
        "sweep_runs_per_s_2_workers": round(big["runs_per_s"], 1),
        "sweep_speedup_runs": a.speedup_runs,
        "sweep_speedup_repeats": a.repeats,
        "sweep_runs_per_s_1_worker": round(max(ones), 1),
        "sweep_runs_per_s_2_workers_small": round(max(twos), 1),
        "sweep_speedup_1_to_2_workers": round(max(twos) / max(ones), 3),
        "sweep_runs_per_s_all_repeats": {"1": [round(x, 1) for x in ones], "2": [round(x, 1) for x in twos]},
        "sweep_failed": failed,
        "sweep_load_average_at_start": round(load0, 2),
        "sweep_cpus": os.cpu_count(),
    }
    a.json.parent.mkdir(parents=True, exist_ok=True)
    data = json.loads(a.json.read_text()) if a.json.exists() else {}
    data.update(keys)
    a.json.write_text(json.dumps(data, indent=2, sort_keys=True) + "\n")
    print(json.dumps(keys, indent=2))


if __name__ == "__main__":
    main()
