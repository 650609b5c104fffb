"""Tunes the force-tracking baseline "with the same care" as the passive
controller (docs/theory.md §6) and prints the chosen gains per rig.

Stage 1 (sweeps/tune_force_tracking.toml): every gain combination on the
full Fig. 5 scenario (10 s) of both hydraulic rigs and the full Fig. 7
scenario of the pneumatic rig, at the nominal condition. Accepted:
classified stable, and force error no worse than the passive controller's
own tuning there (REFERENCE_ERROR below).

Stage 2: the accepted gain sets on the study's 2 s free-motion runs at
growing loop delay; the chosen set has the largest maximum stable delay
(ties: lowest nominal force error). So the baseline the study compares with
is the most delay-tolerant one that tracks as well as the passive
controller at the nominal condition, not the best-tracking one.

    .venv/bin/python scripts/tune_force_tracking.py --out results/tune [--stage1 DIR]
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

import pandas as pd
import tomli_w

from fluidamp.sweep import SWEEP_DIR, load_spec, run_sweep

#: The passive controller's force error at the nominal condition (README):
#: Fig. 5 on the reference rig and with the ideal spool, Fig. 7 on the
#: pneumatic rig.
REFERENCE_ERROR = {"reference": 0.045, "ideal_valve": 0.046, "pneumatic": 0.0225}
GAINS = ["controller.k_p", "controller.k_i", "controller.velocity_gain", "controller.observer_bandwidth", "controller.observer_force_weight", "controller.lead"]
DELAYS = [0.0, 2e-4, 4e-4, 6e-4, 8e-4, 1e-3, 1.5e-3, 2e-3, 3e-3, 4e-3, 5e-3, 7e-3, 1e-2, 1.5e-2, 2e-2]


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--out", type=Path, required=True)
    ap.add_argument("--stage1", type=Path, help="reuse a finished stage-1 sweep folder")
    ap.add_argument("--workers", type=int)
    a = ap.parse_args()
    s1 = a.stage1 or a.out / "stage1"
    if a.stage1 is None:
        run_sweep(SWEEP_DIR / "tune_force_tracking.toml", s1, workers=a.workers, progress=True, plots=False)
    rows = pd.read_parquet(s1 / "rows.parquet")
    spec1 = load_spec(SWEEP_DIR / "tune_force_tracking.toml")
    maps = []
    for m in spec1.maps:
        r = rows[(rows["map"] == m.name) & (rows["stability"] == "stable") & (rows["force_tracking_rms_ratio"] <= REFERENCE_ERROR[m.name])]
        keys = [k for k in GAINS if k in m.grid]
        pts = [{k: float(v) for k, v in p.items()} for p in r[keys].to_dict("records")]
        print(f"{m.name}: {len(r)} of {int((rows['map'] == m.name).sum())} gain sets accepted")
        maps.append((m, keys, pts))
    out2 = a.out / "stage2"
    spec2 = out2 / "spec.toml"
    out2.mkdir(parents=True, exist_ok=True)
    # The map's own controller settings (e.g. the rig's rho) carry over.
    stage2 = {
        "name": "tune_force_tracking_margin",
        "defaults": {"duration": 2.0},
        "controllers": {"force_tracking": {"controller": {"kind": "force_tracking"}}},
        "map": [{"name": m.name, "base": str(m.base), "controller_overrides": m.controller_overrides,
                 "grid": {"sensors.loop_delay": DELAYS}, "points": pts} for m, _, pts in maps],
    }
    spec2.write_text(tomli_w.dumps(stage2))
    res = run_sweep(spec2, out2, workers=a.workers, progress=True, plots=False)
    r2 = res.rows
    chosen = {}
    for m, keys, _ in maps:
        rm = r2[r2["map"] == m.name]
        best = None
        for gains, g in rm.groupby(keys):
            g = g.sort_values("sensors.loop_delay")
            ok = (g["stability"] == "stable").to_numpy()
            n_ok = int(ok.argmin()) if not ok.all() else len(ok)
            d = float(g["sensors.loop_delay"].iloc[n_ok - 1]) if n_ok else -1.0
            p = dict(zip(keys, gains))
            e = float(rows[(rows["map"] == m.name) & (rows[keys].astype(float) == pd.Series(p)).all(axis=1)]["force_tracking_rms_ratio"].iloc[0])
            cand = (d, -e, p)
            if best is None or cand[:2] > best[:2]:
                best = cand
        chosen[m.name] = {"max_stable_delay_s": best[0], "fig5_force_error": -best[1], "gains": best[2]}
        print(m.name, json.dumps(chosen[m.name]))
    (a.out / "chosen.json").write_text(json.dumps(chosen, indent=2) + "\n")


if __name__ == "__main__":
    main()
