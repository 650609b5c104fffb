"""Calibration accuracy and time per fit (docs/your_rig.md): synthetic logs
of the reference rig with beta_eff, k_v, viscous and Coulomb friction and
the spool bandwidth each perturbed by +-30 % (random signs per set),
recorded through the scenario's sensors (1 um encoder, 0.5 N load cell,
seeded noise), fitted from the file's values on x_p and F_a. Merges
fit_* keys into results/bench.json (read-modify-write: other benchmarks own
other keys)."""

from __future__ import annotations

import argparse
import json
import time
from pathlib import Path

import numpy as np

import fluidamp
from fluidamp.fit import _get, excitation, fit, measured_log
from fluidamp.plant import simulate_plant

ROOT = Path(__file__).resolve().parents[1]
PARAMS = ["plant.fluid.beta", "plant.valve.k_v", "plant.friction.viscous", "plant.friction.coulomb", "plant.valve.spool_bandwidth_hz"]


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("--sets", type=int, default=6, help="perturbed rigs to fit")
    ap.add_argument("--json", type=Path, default=ROOT / "results" / "bench.json")
    a = ap.parse_args()
    rig = fluidamp.load_scenario("hydraulic_free_load").with_overrides({"payload": []})
    rng = np.random.default_rng(2026)
    rows = []
    for i in range(a.sets):
        signs = rng.choice([-1.0, 1.0], size=len(PARAMS))
        truth = rig.with_overrides({k: _get(rig.data, k, "") * (1 + 0.3 * s) for k, s in zip(PARAMS, signs)} | {"seed": 100 + i})
        log = measured_log(simulate_plant(truth, excitation(), measure=True))
        t0 = time.perf_counter()
        res = fit(rig, log, PARAMS, channels=["x_p", "f_a"])
        wall = time.perf_counter() - t0
        err = {k: res.params[k]["value"] / _get(truth.data, k, "") - 1 for k in PARAMS}
        half = {k: (res.params[k]["ci95"][1] - res.params[k]["ci95"][0]) / 2 / _get(truth.data, k, "") for k in PARAMS}
        rows.append({"signs": signs.tolist(), "wall_s": wall, "nfev": res.info["nfev"], "rel_error": err, "ci95_half_rel": half,
                     "truth_in_ci95": {k: bool(abs(err[k]) <= half[k]) for k in PARAMS}})
        print(f"set {i}: {wall:.2f} s, {res.info['nfev']} simulations, max |error| {max(abs(v) for v in err.values()):.2e}")
    keys = {
        "fit_5_params_wall_s_max": max(r["wall_s"] for r in rows),
        "fit_5_params_wall_s_median": float(np.median([r["wall_s"] for r in rows])),
        "fit_5_params_max_rel_error": max(max(abs(v) for v in r["rel_error"].values()) for r in rows),
        "fit_5_params_truth_in_ci95_fraction": float(np.mean([v for r in rows for v in r["truth_in_ci95"].values()])),
        "fit_5_params_sets": rows,
        "fit_5_params_note": "reference rig +-30 % on beta, k_v, viscous, Coulomb, spool bandwidth; 4 s excitation (fluidamp.fit.excitation) at 1 kHz; x_p and F_a through the sensor model; from the file's values",
    }
    a.json.parent.mkdir(parents=True, exist_ok=True)
    data = json.loads(a.json.read_text()) if a.json.exists() else {}
    data.update(keys)
    a.json.write_text(json.dumps(data, indent=2, sort_keys=True) + "\n")
    print(json.dumps({k: v for k, v in keys.items() if k != "fit_5_params_sets"}, indent=2))


if __name__ == "__main__":
    main()
