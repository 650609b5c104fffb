"""Rig-family study: ``fluidamp study rig_family --out DIR``.

A seeded random sample of rigs around a base scenario (ranges in the spec's
``[family]`` table, docs/sweeps.md), ``fluidamp design`` run on each on a
Dask cluster, and what fraction of them get a passive and stable
controller, with the force-error distribution and the design time.

Each sampled rig is a user's rig: its own valve (spool bandwidth or an ideal
spool), loop delay, controller rate, moving mass, bore (valve sized to the
bore), supply pressure, amplification, operator stiffness and wall
stiffness; the design's load cases are that rig's own (free motion, its
payload, its wall, its operator).
"""

from __future__ import annotations

import json
import math
import time
from dataclasses import dataclass
from pathlib import Path

import numpy as np

#: Controller rates a 1e-4 s plant step allows in 0.5-5 kHz [Hz].
RATES = (500.0, 625.0, 1000.0, 1250.0, 2000.0, 2500.0, 5000.0)


@dataclass(frozen=True)
class Ranges:
    """Sampling ranges of a hydraulic family (log-uniform unless said)."""

    spool_hz: tuple = (50.0, 1000.0)
    ideal_share: float = 0.125  # share of rigs with an ideal spool
    delay_s: tuple = (0.0, 1.0e-3)  # uniform, rounded to the plant step
    rate_hz: tuple = (500.0, 5000.0)  # snapped to RATES
    mass_kg: tuple = (5.0, 80.0)
    bore_m: tuple = (0.016, 0.063)
    supply_pa: tuple = (5.0e6, 21.0e6)
    rho: tuple = (2.0, 10.0)  # uniform
    operator_n_per_m: tuple = (500.0, 10_000.0)
    wall_n_per_m: tuple = (1.0e5, 1.0e7)


def _log(rng, lo, hi):
    return float(math.exp(rng.uniform(math.log(lo), math.log(hi))))


def sample_hydraulic(n: int, seed: int, r: Ranges = Ranges(), step: float = 1e-4) -> list[dict]:
    """`n` rigs as dotted-key overrides of a one-axis hydraulic base scenario."""
    rng = np.random.default_rng(seed)
    rates = [x for x in RATES if r.rate_hz[0] <= x <= r.rate_hz[1]]
    out = []
    for i in range(n):
        bore = _log(rng, *r.bore_m)
        rod = 0.5 * bore
        a1 = math.pi * bore**2 / 4
        a2 = a1 - math.pi * rod**2 / 4
        p_s = _log(rng, *r.supply_pa)
        # Valve sized for ≈ 0.3 m/s at full opening against half the supply.
        k_v = 0.3 * a1 / math.sqrt(0.5 * p_s)
        ideal = rng.random() < r.ideal_share
        k_h = _log(rng, *r.operator_n_per_m)
        ov = {
            "plant.valve.spool_bandwidth_hz": 0.0 if ideal else round(_log(rng, *r.spool_hz), 1),
            "sensors.loop_delay": round(rng.uniform(*r.delay_s) / step) * step,
            "controller.rate_hz": float(rates[int(rng.integers(len(rates)))]),
            "plant.m_p": round(_log(rng, *r.mass_kg), 2),
            "plant.cylinder.a1": a1,
            "plant.cylinder.a2": a2,
            "plant.valve.p_s": p_s,
            "plant.valve.k_v": k_v,
            "plant.valve.p2_init": 0.5 * p_s,
            "controller.rho": round(float(rng.uniform(*r.rho)), 2),
            "human.stiffness": round(k_h, 1),
            "human.damping": round(100.0 * math.sqrt(k_h / 2000.0), 1),
            "_wall": _log(rng, *r.wall_n_per_m),
            "_id": i,
        }
        out.append(ov)
    return out


def design_one(base_json: str, source: str, ov: dict) -> dict:
    """Design one sampled rig; a row of the study (runs on a Dask worker)."""
    from fluidamp.design import design
    from fluidamp.scenario import Scenario

    import fluidamp

    t0 = time.perf_counter()
    row = {k: v for k, v in ov.items()}
    try:
        sc = Scenario(json.loads(base_json), source)
        sc = sc.with_overrides({k: v for k, v in ov.items() if not k.startswith("_")})
        d = design(sc, ov["controller.rate_hz"], walls=(ov["_wall"],), operators=(), workers=1)
        free = d.best.results[0]
        row.update(
            passes=d.passes,
            worst_error=max(r.force_error for r in d.best.results),
            free_error=free.force_error,
            payload_error=d.best.results[1].force_error,
            wall_error=d.best.results[2].force_error,
            failed=";".join(d.best.failed),
            pi=d.facts.get("pi", math.nan),
            horizon_s=d.facts.get("horizon_s", math.nan),
            stiffness_n_per_m=d.facts["stiffness_n_per_m"],
            accel_weight=d.best.settings["accel_weight"],
            felt_inertia_kg=d.felt_inertia_kg,
            why=d.why or "",
            error="",
        )
    except (ValueError, fluidamp.ScenarioError) as e:
        row.update(passes=False, error=str(e))
    row["design_s"] = time.perf_counter() - t0
    return row


def summarise(rows: list[dict]) -> dict:
    """The study's figures: pass fraction, force errors, design time."""
    ok = [r for r in rows if not r.get("error")]
    passing = [r for r in ok if r["passes"]]
    err = np.array([r["worst_error"] for r in passing]) if passing else np.array([])
    t = np.array([r["design_s"] for r in rows])
    return {
        "rigs": len(rows),
        "designed": len(ok),
        "invalid": len(rows) - len(ok),
        "passive_and_stable_fraction": len(passing) / max(len(rows), 1),
        "force_error_le_0.05_fraction": float(np.mean([r["passes"] and r["worst_error"] <= 0.05 for r in ok])) if ok else math.nan,
        "worst_force_error_quantiles": {q: float(np.quantile(err, q)) for q in (0.1, 0.5, 0.9)} if err.size else {},
        "design_time_median_s": float(np.median(t)) if t.size else math.nan,
        "design_time_max_s": float(np.max(t)) if t.size else math.nan,
        "fail_reasons": _count([r["failed"] for r in ok if not r["passes"]]),
    }


def _count(xs):
    out = {}
    for x in xs:
        for part in (x or "none").split(";"):
            out[part] = out.get(part, 0) + 1
    return dict(sorted(out.items(), key=lambda kv: -kv[1]))
