"""The local search behind the shipped reference-rig tuning (100 Hz spool,
1 kHz; README "Results", docs/theory.md §5).

Coordinate descent from a start point: one gain at a time is set to another
value of its list; the change is kept if both Fig. 5 and Fig. 6 stay passive
and the worse of their two force errors drops. Deterministic for a seed.
With the defaults it ends at the shipped gains except b = 1500 N·s/m
(worst error 0.1526 at the time); the shipped files have b = 6000 (0.1533 then, 0.1546 after a rounding-level change of the plant arithmetic: Fig. 6 is chaotic at ≈ 1 %) from the same
search run on a different base file. Once the horizon dominates the update,
b and k_f hardly matter (docs/theory.md §5). The search ran with a constant virtual
damper c_v; the shipped files then replaced it by the passivity controller
(c_v = 0, po_damping = 400, po_energy = 0.5: docs/theory.md §4.1), so the
search pins po_damping = 0 to search what it searched.

    .venv/bin/python scripts/tune_reference_rig.py [--iterations 120] [--seed 1]
"""

from __future__ import annotations

import argparse
import json

import numpy as np

import fluidamp
from fluidamp.scenario import SCENARIO_DIR

#: Where the search started: the best point of a coarse random search.
START = {
    "controller.horizon": 2.5e-3, "controller.lambda": 0.0, "controller.m_v": 0.5, "controller.lead": 1e-3,
    "controller.lead_bandwidth": 0.0, "controller.observer_force_weight": 0.0, "controller.observer_bandwidth": 2000.0,
    "controller.c_v": 100.0, "controller.k_f": 50.0, "controller.b": 1500.0,
    "controller.po_damping": 0.0,
}
CHOICES = {
    "controller.horizon": [2e-3, 2.2e-3, 2.5e-3, 2.8e-3, 3.2e-3],
    "controller.lambda": [0.0, 0.2, 0.5],
    "controller.m_v": [0.2, 0.5, 1.0],
    "controller.lead": [0.0, 0.5e-3, 1e-3, 1.5e-3, 2e-3],
    "controller.lead_bandwidth": [0.0, 200.0, 500.0],
    "controller.observer_bandwidth": [1000.0, 2000.0, 4000.0],
    "controller.c_v": [50.0, 100.0, 200.0, 400.0],
    "controller.k_f": [20.0, 50.0, 100.0],
    "controller.b": [800.0, 1500.0, 3000.0, 6000.0],
}


def score(scenarios, gains) -> tuple[float, list]:
    res = []
    for sc in scenarios:
        s = fluidamp.simulate(sc.with_overrides(gains), allow_divergence=True).summary
        res.append((s["force_tracking_rms_ratio"], s["passive"]))
    ok = all(p for _, p in res)
    return (max(r for r, _ in res) if ok else float("inf")), res


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--iterations", type=int, default=120)
    ap.add_argument("--seed", type=int, default=1)
    a = ap.parse_args()
    scenarios = [fluidamp.load_scenario(SCENARIO_DIR / f"{n}.toml") for n in ("hydraulic_free_load", "hydraulic_wall")]
    rng = np.random.default_rng(a.seed)
    cur = dict(START)
    best, res = score(scenarios, cur)
    print(f"start: {best:.4f} {res}")
    for _ in range(a.iterations):
        key = str(rng.choice(list(CHOICES)))
        cand = {**cur, key: float(rng.choice(CHOICES[key]))}
        if cand == cur:
            continue
        s, res = score(scenarios, cand)
        if s < best:
            cur, best = cand, s
            print(f"{s:.4f} {res} {key} = {cand[key]:g}", flush=True)
    print(json.dumps({"worst_force_error": best, "gains": cur}, indent=2))


if __name__ == "__main__":
    main()
