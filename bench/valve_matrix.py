"""Issue-level check of the design rule across valves and rates: for every
spool bandwidth and controller rate, `fluidamp design` on the reference rig
with that valve, then Figs. 5 and 6 with the designed table.

    .venv/bin/python bench/valve_matrix.py [--out results/valve_matrix.json]

Prints a markdown table (docs/results.md) and writes the rows as JSON.
"""

from __future__ import annotations

import argparse
import copy
import json
import time
from pathlib import Path

import fluidamp
from fluidamp.design import design
from fluidamp.scenario import SCENARIO_DIR, Scenario

SPOOLS = (50.0, 100.0, 200.0, 300.0, 500.0, 1000.0, 0.0)
RATES = (500.0, 1000.0, 2000.0, 5000.0)


def _rig(name: str, spool: float, rate: float) -> Scenario:
    sc = fluidamp.load_scenario(SCENARIO_DIR / f"{name}.toml")
    return sc.with_overrides({"plant.valve.spool_bandwidth_hz": spool, "controller.rate_hz": rate})


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--out", type=Path, default=Path("results/valve_matrix.json"))
    ap.add_argument("--spools", default=",".join(f"{s:g}" for s in SPOOLS))
    ap.add_argument("--rates", default=",".join(f"{r:g}" for r in RATES))
    a = ap.parse_args()
    rows = []
    print("| spool | rate | design | Fig. 5 error | Fig. 6 error | passive | stable | design time |")
    print("|---|---|---|---|---|---|---|---|")
    for spool in (float(x) for x in a.spools.split(",")):
        for rate in (float(x) for x in a.rates.split(",")):
            t0 = time.perf_counter()
            res = design(_rig("hydraulic_free_load", spool, rate), rate)
            dt = time.perf_counter() - t0
            figs = {}
            for name in ("hydraulic_free_load", "hydraulic_wall"):
                sc = _rig(name, spool, rate)
                d = copy.deepcopy(sc.data)
                d["controller"] = res.controller_table()
                s = fluidamp.simulate(Scenario(d, sc.source), allow_divergence=True).summary
                figs[name] = {k: s[k] for k in ("force_tracking_rms_ratio", "passive", "stable", "stability", "max_oscillation_n")}
            f5, f6 = figs["hydraulic_free_load"], figs["hydraulic_wall"]
            rows.append({"spool_hz": spool, "rate_hz": rate, "design_passes": res.passes, "design_failed": res.best.failed,
                         "settings": res.controller_table(), "design_s": dt, "fig5": f5, "fig6": f6})
            print(f"| {'ideal' if spool == 0 else f'{spool:g} Hz'} | {rate:g} Hz | {'meets' if res.passes else 'fails ' + ', '.join(res.best.failed)} | "
                  f"{f5['force_tracking_rms_ratio']:.4f} | {f6['force_tracking_rms_ratio']:.4f} | {f5['passive'] and f6['passive']} | "
                  f"{f5['stability']} / {f6['stability']} | {dt:.1f} s |", flush=True)
    a.out.parent.mkdir(parents=True, exist_ok=True)
    a.out.write_text(json.dumps(rows, indent=1) + "\n")


if __name__ == "__main__":
    main()
