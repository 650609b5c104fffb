"""Rig-family study: ``fluidamp study rig_family --out DIR``.

A seeded random sample of rigs around a base scenario (ranges in the spec's
``[family]`` table, docs/sweeps.md), ``fluidamp design`` run on each on a
Dask cluster, and what fraction of them get a passive and stable
controller, with the force-error distribution and the design time; each
refused rig is designed once more with the first change its `why`
proposes, to measure how often that suffices.

Each sampled rig is a user's rig: its own valve (spool bandwidth or an ideal
spool), loop delay, controller rate, moving mass, bore (valve sized to the
bore), supply pressure, amplification, operator stiffness and wall
stiffness; the design's load cases are that rig's own (free motion, its
payload, its wall, its operator).
"""

from __future__ import annotations

import json
import math
import re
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


@dataclass(frozen=True)
class PneumaticRanges:
    """Sampling ranges of a pneumatic family around Figs. 7 and 8."""

    spool_hz: tuple = (50.0, 1000.0)
    ideal_share: float = 0.125
    delay_s: tuple = (0.0, 1.0e-3)
    rate_hz: tuple = (500.0, 5000.0)
    mass_kg: tuple = (1.0, 16.0)
    bore_m: tuple = (0.020, 0.050)
    supply_gauge_pa: tuple = (4.0e5, 8.0e5)
    rho: tuple = (2.0, 10.0)
    operator_n_per_m: tuple = (500.0, 10_000.0)
    wall_n_per_m: tuple = (1.0e5, 1.0e7)


def sample_pneumatic(n: int, seed: int, r: PneumaticRanges = PneumaticRanges(), step: float = 1e-4, p_atm: float = 101325.0) -> list[dict]:
    """`n` rigs as dotted-key overrides of the one-axis pneumatic base scenario."""
    rng = np.random.default_rng(seed)
    rates = [x for x in RATES if r.rate_hz[0] <= x <= r.rate_hz[1]]
    out = []
    for i in range(n):
        bore = _log(rng, *r.bore_m)
        a1 = math.pi * bore**2 / 4
        a2 = a1 - math.pi * (0.375 * bore) ** 2 / 4  # the base rig's 12 mm rod on 32 mm
        p_s = p_atm + float(rng.uniform(*r.supply_gauge_pa))
        ideal = rng.random() < r.ideal_share
        k_h = _log(rng, *r.operator_n_per_m)
        out.append({
            "plant.pneumatic.valve.spool_bandwidth_hz": 0.0 if ideal else round(_log(rng, *r.spool_hz), 1),
            "sensors.loop_delay": round(rng.uniform(*r.delay_s) / step) * step,
            "controller.rate_hz": float(rates[int(rng.integers(len(rates)))]),
            "plant.m_p": round(_log(rng, *r.mass_kg), 2),
            "plant.pneumatic.a1": a1,
            "plant.pneumatic.a2": a2,
            # valve sized with the bore (sonic conductance per unit piston area of the base rig)
            "plant.pneumatic.valve.c": 2.7e-8 * a1 / 8.0425e-4,
            "plant.pneumatic.valve.p_s": p_s,
            "plant.pneumatic.p2_init": p_atm + 0.6 * (p_s - p_atm),
            "controller.rho": round(float(rng.uniform(*r.rho)), 2),
            "human.stiffness": round(k_h, 1),
            "human.damping": round(20.0 * math.sqrt(k_h / 1000.0), 1),
            "_wall": _log(rng, *r.wall_n_per_m),
            "_id": i,
        })
    return out


SAMPLERS = {"hydraulic": (sample_hydraulic, Ranges), "pneumatic": (sample_pneumatic, PneumaticRanges)}


def _design_rig(sc, rate_hz: float, ov: dict):
    """`fluidamp design` of sampled rig `sc` at `rate_hz` with the rig's own
    load cases: its operator (free motion, payload, unmodelled delay) and
    its wall `ov["_wall"]`."""
    from fluidamp.design import design

    return design(sc, rate_hz, walls=(ov["_wall"],), operators=(), workers=1)


def design_one(base_json: str, source: str, ov: dict) -> dict:
    """Design one sampled rig; a row of the study (runs on a Dask worker)."""
    from fluidamp.scenario import Scenario

    import fluidamp

    t0 = time.perf_counter()
    row = {k: v for k, v in ov.items()}
    try:
        sc = Scenario(json.loads(base_json), source)
        sc = sc.with_overrides({k: v for k, v in ov.items() if not k.startswith("_")})
        d = _design_rig(sc, ov["controller.rate_hz"], ov)
        res = {r.name.split(" ")[0]: r for r in d.best.results}
        row.update(
            passes=d.passes,
            worst_error=max(r.force_error for r in d.best.results),
            free_error=res["free"].force_error,
            payload_error=res["payload"].force_error,
            wall_error=res["wall"].force_error,
            failed=";".join(d.best.failed),
            pi=d.facts.get("pi", math.nan),
            horizon_s=d.facts.get("horizon_s", math.nan),
            stiffness_n_per_m=d.facts["stiffness_n_per_m"],
            accel_weight=d.best.settings["accel_weight"],
            felt_inertia_kg=d.felt_inertia_kg,
            why=d.why or "",
            error="",
        )
        row["design_s"] = time.perf_counter() - t0  # the design alone, not the remedy's check
        row.update(_try_remedy(sc, ov, d))
    except (ValueError, fluidamp.ScenarioError) as e:
        row.update(passes=False, error=str(e), design_s=time.perf_counter() - t0)
    return row


def _try_remedy(sc, ov: dict, d) -> dict:
    """For a refused rig, the first change its `why` proposes (a rate, a
    spool, a shorter loop delay, a smaller ρ) applied and the rig designed
    again: how often `why`'s remedies suffice (study.json `remedies`)."""
    import fluidamp

    if d.passes or not d.remedies:
        return {"remedy": "", "remedy_passes": None, "remedy_checked": False}
    if d.remedy_checked:  # a rate the design itself passed at
        return {"remedy": json.dumps(d.remedies[0]), "remedy_passes": True, "remedy_checked": True}
    rem = dict(d.remedies[0])
    rate = rem.pop("controller.rate_hz", ov["controller.rate_hz"])
    if "sensors.loop_delay" in rem:  # a whole number of plant steps, at most the bound
        step = float(sc.data["sim"]["step"])
        rem["sensors.loop_delay"] = math.floor(rem["sensors.loop_delay"] / step + 1e-9) * step
    try:
        passes = _design_rig(sc.with_overrides(rem), rate, ov).passes
    except (ValueError, fluidamp.ScenarioError):  # a change this rig's file cannot take
        passes = False
    return {"remedy": json.dumps(d.remedies[0]), "remedy_passes": bool(passes), "remedy_checked": False}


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
        # refused rigs, those `why` proposes a change for, those that pass
        # with it, and of those the rates `design` itself checked
        "remedies": {"refused": sum(not r["passes"] for r in ok), "proposed": sum(bool(r.get("remedy")) for r in ok),
                     "pass_with_it": sum(bool(r.get("remedy_passes")) for r in ok),
                     "checked_in_design": sum(bool(r.get("remedy_checked")) for r in ok)},
    }


def _count(xs):
    """Failed load cases per kind (`wall`, `payload`, `operator` of any
    stiffness or mass, `free`, the unmodelled delay), most frequent first."""
    out = {}
    for x in xs:
        for part in (x or "none").split(";"):
            kind = re.sub(r" \S+ (N/m|kg)$", "", part)
            out[kind] = out.get(kind, 0) + 1
    return dict(sorted(out.items(), key=lambda kv: -kv[1]))


def load_family_spec(path: Path) -> dict:
    """A family spec (sweeps/families/*.toml): per family its base scenario,
    sample size and seed, and optional range overrides."""
    import tomllib

    from fluidamp.errors import SweepSpecError

    path = Path(path)
    try:
        raw = tomllib.loads(path.read_text())
    except (OSError, UnicodeDecodeError) as e:
        raise SweepSpecError(f"{path}: cannot read ({e})") from None
    except tomllib.TOMLDecodeError as e:
        raise SweepSpecError(f"{path}: {e}") from None
    fams = {}
    for kind, t in raw.get("family", {}).items():
        if kind not in SAMPLERS:
            raise SweepSpecError(f"{path}: `family.{kind}`: unknown family; expected one of {', '.join(SAMPLERS)}")
        bad = set(t) - {"base", "rigs", "seed", "ranges"}
        if bad:
            raise SweepSpecError(f"{path}: `family.{kind}.{sorted(bad)[0]}`: unknown key; expected base, rigs, seed, ranges")
        rigs, seed = t.get("rigs", 500), t.get("seed", 1)
        if not isinstance(rigs, int) or isinstance(rigs, bool) or rigs < 1:
            raise SweepSpecError(f"{path}: `family.{kind}.rigs`: must be a whole number >= 1, got {rigs!r}")
        if not isinstance(seed, int) or isinstance(seed, bool) or seed < 0:
            raise SweepSpecError(f"{path}: `family.{kind}.seed`: must be a whole number >= 0, got {seed!r}")
        ranges_cls = SAMPLERS[kind][1]
        known = set(ranges_cls.__dataclass_fields__)
        rg = t.get("ranges", {})
        for k, v in rg.items():
            if k not in known:
                raise SweepSpecError(f"{path}: `family.{kind}.ranges.{k}`: unknown range; expected one of {', '.join(sorted(known))}")
        ranges = ranges_cls(**{k: tuple(v) if isinstance(v, list) else v for k, v in rg.items()})
        fams[kind] = {"base": (path.parent / t["base"]).resolve(), "rigs": rigs, "seed": seed, "ranges": ranges}
    if not fams:
        raise SweepSpecError(f"{path}: no `[family.hydraulic]` or `[family.pneumatic]` table")
    return {"name": raw.get("name", path.stem), "families": fams}


def run_family(spec_path: Path, out: Path, *, workers: int | None = None, scheduler: str | None = None, progress: bool = False) -> dict:
    """Runs the family study on Dask; writes OUT/{study.json, rows.csv,
    rows.parquet, *.png} complete or not at all. Returns study.json's content."""
    import pandas as pd

    import fluidamp
    from fluidamp.output import atomic_write, lock_for
    from fluidamp.sweep.run import _client, _write_table

    from fluidamp.output import out_dir

    spec = load_family_spec(spec_path)
    out = out_dir(out)
    with lock_for(out, "study.json"):
        client, cluster = _client(workers, scheduler)
        t0 = time.perf_counter()
        try:
            n_workers = len(client.scheduler_info().get("workers", {})) or 1
            futures = []
            for kind, f in spec["families"].items():
                sc = fluidamp.load_scenario(f["base"])
                base_json = json.dumps(sc.data)
                for ov in SAMPLERS[kind][0](f["rigs"], f["seed"], f["ranges"]):
                    futures.append(client.submit(design_one, base_json, str(f["base"]), ov, pure=False))
            rows = []
            from dask.distributed import as_completed

            done = 0
            for fut in as_completed(futures):
                rows.append(fut.result())
                done += 1
                if progress and (done % 20 == 0 or done == len(futures)):
                    print(f"\r{done}/{len(futures)} rigs designed", end="", flush=True)
            if progress:
                print()
        finally:
            client.close()
            if cluster is not None:
                cluster.close()
        elapsed = time.perf_counter() - t0
    for r in rows:
        r["family"] = "pneumatic" if "plant.pneumatic.a1" in r else "hydraulic"
    study = {"name": spec["name"], "elapsed_s": elapsed, "workers": n_workers, "families": {}}
    for kind in spec["families"]:
        sub = [r for r in rows if r["family"] == kind]
        study["families"][kind] = summarise(sub)
    df = pd.DataFrame(rows).sort_values(["family", "_id"])
    _write_table(df, out / "rows")
    _plots(df, out)
    atomic_write(out / "study.json", json.dumps(study, indent=2, default=float) + "\n")
    return study


def _plots(df, out: Path) -> None:
    """force_error.png: distribution of the designed rigs' worst-case force
    error; pass_vs_pi.png: which rigs pass against Π = M/(K H²)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from fluidamp.output import atomic_write

    import io

    fams = sorted(df["family"].unique())
    fig, axes = plt.subplots(1, len(fams), figsize=(5 * len(fams), 3.6), squeeze=False)
    for ax, kind in zip(axes[0], fams):
        d = df[(df.family == kind) & (df.error == "")]
        ok = d[d.passes]
        ax.hist(np.clip(ok.worst_error, 1e-3, 1.0), bins=np.logspace(-3, 0, 31), color="tab:green", label=f"passive and stable ({len(ok)})")
        ax.axvline(0.05, color="k", ls="--", lw=0.8)
        ax.set_xscale("log")
        ax.set_xlabel("worst-case force error rms(F_a − ρF_h)/rms(ρF_h) [-]")
        ax.set_ylabel("rigs")
        ax.set_title(f"{kind}: {len(ok)}/{len(df[df.family == kind])} rigs designed passive and stable")
        ax.legend(fontsize=8)
    fig.tight_layout()
    buf = io.BytesIO()
    fig.savefig(buf, format="png", dpi=120)
    plt.close(fig)
    atomic_write(out / "force_error.png", buf.getvalue())
    fig, axes = plt.subplots(1, len(fams), figsize=(5 * len(fams), 3.6), squeeze=False)
    for ax, kind in zip(axes[0], fams):
        d = df[(df.family == kind) & (df.error == "")]
        for passes, c, lab in ((True, "tab:green", "passes"), (False, "tab:red", "refused")):
            e = d[d.passes == passes]
            ax.scatter(e.pi, e.worst_error.clip(1e-3, 10.0), s=8, c=c, label=f"{lab} ({len(e)})")
        ax.set_xscale("log")
        ax.set_yscale("log")
        ax.set_xlabel("Π = M/(K H²) [-]")
        ax.set_ylabel("worst-case force error [-]")
        ax.set_title(kind)
        ax.legend(fontsize=8)
    fig.tight_layout()
    buf = io.BytesIO()
    fig.savefig(buf, format="png", dpi=120)
    plt.close(fig)
    atomic_write(out / "pass_vs_pi.png", buf.getvalue())
