"""Figures and tables of docs/analysis.md.

    .venv/bin/python -m fluidamp.analysis.report --out docs/figures

prints the markdown tables (smallest stable m_v per rate, predicted and
simulated; passivity verdicts against the ledger over scenarios/*.toml)
the `fluidamp design` table for the reference rig, and writes the figures.
Takes about a minute.
"""

from __future__ import annotations

import argparse
import json
import math
import time
from pathlib import Path

import numpy as np

import fluidamp
from fluidamp.analysis import passivity as pv
from fluidamp.analysis import stability as st
from fluidamp.scenario import SCENARIO_DIR

RATES = (1000.0, 2000.0, 5000.0, 10000.0)
M_V_GRID = (0.01, 0.02) + st.M_V_CANDIDATES


def _fmt_mv(r):
    if r["m_v"] is None:
        return "none ≤ 50 kg"
    s = f"{r['m_v']:g} kg"
    if r["m_v"] == M_V_GRID[0]:
        s = f"≤ {s} (grid floor)"
    if not r["monotone"]:
        s += " (not monotone above)"
    return s


def m_v_table() -> str:
    rows = [
        ("reference, 100 Hz spool", "hydraulic_free_load", {}),
        ("ideal spool", "hydraulic_free_load_ideal_valve", {}),
        ("ideal spool, explicit Euler", "hydraulic_free_load_ideal_valve", {"controller.discretisation": "explicit"}),
    ]
    out = ["| valve (gains of the file) | rate | smallest stable m_v, predicted | simulated | least damping there (pred.) |",
           "|---|---|---|---|---|"]
    for label, name, ov in rows:
        sc = fluidamp.load_scenario(SCENARIO_DIR / f"{name}.toml")
        for rate in RATES:
            p = st.smallest_stable_m_v(sc, rate, candidates=M_V_GRID, overrides=ov)
            s = st.smallest_stable_m_v(sc, rate, candidates=M_V_GRID, overrides=ov, how="simulated")
            z = p["verdicts"][p["m_v"]]["min_damping"] if p["m_v"] is not None else math.nan
            out.append(f"| {label} | {rate / 1000:g} kHz | {_fmt_mv(p)} | {_fmt_mv(s)} | {z:.3f} |")
    return "\n".join(out)


def _probe_ledger(sc, f: float, rho: float):
    """The bare tool driven through the operator's impedance by a small
    intended sine at f: mean P_total from the ledger and the ledger verdict."""
    dur = min(max(1.0, 100.0 / f), 10.0)
    pr = sc.with_overrides({
        "duration": dur, "payload": [], "wall": [], "plant.gravity": 0.0, "plant.friction.coulomb": 0.0,
        "plant.friction.viscous": 0.0, "human.motion": {"amplitude": 1e-5, "frequency_hz": f},
        "sensors.x_p.quantum": 0.0, "sensors.f_a.noise_std": 0.0, "sensors.f_h.noise_std": 0.0,
        "sensors.pressure.noise_std": 0.0, "sim.record_rate_hz": 1e4,
    })
    res = fluidamp.simulate(pr, allow_divergence=True)
    tr = res.trace.iloc[:-1]
    t = tr.t.to_numpy()
    m = t > dur / 2
    e = np.exp(-2j * np.pi * f * t[m])
    fh = 2 * np.mean(tr.f_h.to_numpy()[m] * e)
    vp = 2 * np.mean(tr.v_p.to_numpy()[m] * e)
    return vp / ((1 + rho) * fh), res.summary["passive"], res.summary["diverged_at_s"]


def passivity_table(fig_dir: Path | None = None) -> str:
    out = ["| scenario | loop, linear (least ζ: free / payload / contact) | human port Re Y_h ≥ 0? (continuous force; min at) | LMI on held-force model | ledger, scenario run | port probe at that frequency: Re Y_h sim / pred., ledger | agree |",
           "|---|---|---|---|---|---|---|"]
    items, seen = [], set()
    for path in sorted(SCENARIO_DIR.glob("*.toml")):
        sc = fluidamp.load_scenario(path)
        d = sc.data
        if "arm" in d:
            out.append(f"| {sc.name} | skipped: 2-DOF arm (the linearisation covers one axis) | | | | | |")
            continue
        kind = d["plant"]["kind"]
        if not kind.startswith("hydraulic") or d["controller"]["kind"] != "coordination":
            out.append(f"| {sc.name} | skipped: {kind} plant / {d['controller']['kind']} controller (the linearisation covers the hydraulic coordination loop) | | | | | |")
            continue
        pred = st.predicted(sc)
        loop = " / ".join(f"{v['min_damping']:+.3f}" for v in pred["cases"].values())
        lm = pv.port_model(sc)
        freqs = pv.frequency_grid(lm.ts, f_lo=0.1, n=600)
        cf = pv.continuous_force_admittance(lm, "human", freqs)
        lmi = pv.ispassive(pv.human_admittance(lm))
        # the bare port model ignores walls and payloads: plot each distinct loop once
        key = json.dumps([d["controller"], d["plant"]["valve"], d["sensors"]["loop_delay"]], sort_keys=True)
        if key not in seen:
            seen.add(key)
            items.append((f"{sc.name}, continuous force", cf))
            items.append((f"{sc.name}, force held over T_s", pv.positive_real(pv.human_admittance(lm), freqs)))
            items.append((f"{sc.name}, law's T_s → 0 limit", pv.positive_real(pv.human_admittance(lm, discrete=False), freqs)))
        run = fluidamp.simulate(sc, allow_divergence=True).summary
        y_sim, led, div = _probe_ledger(sc, cf.f_min_re, lm.law.rho)
        pr_txt = f"{'yes' if cf.passive else 'no'}: {cf.min_re:.2g} m/(N·s) = {cf.relative_min_re:+.1e}·max\\|Y\\| at {cf.f_min_re:.3g} Hz"
        if not cf.stable:
            pr_txt = "no: loop unstable; " + pr_txt
        probe = f"{y_sim.real:.2g} / {cf.min_re:.2g}, {'passive' if led else 'not passive'}" + (" (diverged)" if div else "")
        agree_probe = led == cf.passive
        agree_run = run["passive"] == (cf.passive and pred["stable"])
        agree = ("probe: yes" if agree_probe else "probe: NO") + "; run: " + ("yes" if agree_run else "differs, explained in §2")
        out.append(f"| {sc.name} | {'stable' if pred['stable'] else 'unstable'} ({loop}) | {pr_txt} | {'undecided (solver did not converge)' if lmi is None else 'passive' if lmi else 'not passive'} | "
                   f"{'passive' if run['passive'] else 'not passive'} (min ∫P {run['supply_energy_min_j']:.2g} J) | {probe} | {agree} |")
    if fig_dir is not None and items:
        pv.plot_admittance(items, fig_dir / "analysis_re_y_human_port.png",
                           title="Human-port admittance Re Y_h = Re v_p/((1+ρ)F_h), continuous force, bare tool, up to Nyquist")
    return "\n".join(out)


def design_table(name: str = "hydraulic_free_load", margins=(0.05, 0.02, 0.0)) -> str:
    """`fluidamp design` on a rig at every rate and margin, with its checks."""
    from fluidamp.analysis.design import design

    sc = fluidamp.load_scenario(SCENARIO_DIR / f"{name}.toml")
    out = ["| margin | rate | recommended | least ζ | probe | next-smaller candidate | full run: force error, ledger |",
           "|---|---|---|---|---|---|---|"]
    for margin in margins:
        for rate in RATES:
            r = design(sc, rate, margin=margin)
            if r.recommended is None:
                best = max(r.searched, key=lambda c: c.min_damping)
                out.append(f"| {margin:g} | {rate / 1000:g} kHz | none meets it (best {best.min_damping:.3f}, at {best.m_v:g} kg) | | | | |")
                continue
            c, ch, ns = r.recommended, r.checks, r.next_smaller
            g = ", ".join(f"{k.split('.')[-1]} {v:g}" for k, v in c.gains.items())
            if ns is not None:
                q = ch["next_smaller_probe"]["stable"]
                nst = f"{ns.m_v:g} kg: ζ {ns.min_damping:+.3f}, {'stable' if q else 'unstable'}"
            else:
                nst = "none (smallest candidate)"
            run = ch["run"]
            out.append(f"| {margin:g} | {rate / 1000:g} kHz | {c.m_v:g} kg ({g}) | {c.min_damping:.4f} | "
                       f"{'stable' if ch['recommended_probe']['stable'] else 'unstable'} | {nst} | "
                       f"{run['force_tracking_rms_ratio']:.3f}, {'passive' if run['passive'] else 'not passive'} |")
    return "\n".join(out)


def figures(fig_dir: Path) -> None:
    import matplotlib.pyplot as plt

    maps = []
    for name, title in (("hydraulic_free_load", "100 Hz spool, blended law (file gains)"),
                        ("hydraulic_free_load_ideal_valve", "ideal spool, λ = 0 (file gains)")):
        sc = fluidamp.load_scenario(SCENARIO_DIR / f"{name}.toml")
        # every rate whose period is a whole number of the 0.1 ms plant steps
        rates = [1.0 / (n * sc.data["sim"]["step"]) for n in range(10, 0, -1)]
        m = st.stability_map(sc, "controller.m_v", np.geomspace(0.05, 50, 25), "controller.rate_hz", rates)
        m["title"] = title
        maps.append(m)
    sc = fluidamp.load_scenario(SCENARIO_DIR / "hydraulic_free_load.toml")
    g = st.stability_map(sc, "controller.b", np.geomspace(100, 8000, 19), "controller.k_f", np.geomspace(20, 800, 15),
                         overrides={"controller.m_v": 2.0})
    g["title"] = "100 Hz spool, 1 kHz, m_v = 2 kg: shape gains"
    maps.append(g)
    fig = st.plot_stability_map(maps, fig_dir / "analysis_stability_map.png",
                                points=[[(2.0, 1000.0, "k*", "shipped")], [(2.0, 1000.0, "k*", "shipped")],
                                        [(2000.0, 150.0, "k*", "shipped"), (500.0, 75.0, "wo", "fluidamp design, 1 kHz, margin 0.02")]])
    plt.close(fig)


def main():
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--out", type=Path, default=Path("docs/figures"))
    a = ap.parse_args()
    a.out.mkdir(parents=True, exist_ok=True)
    t = time.time()
    print("## smallest stable m_v\n")
    print(m_v_table())
    print("\n## passivity\n")
    print(passivity_table(a.out))
    print("\n## fluidamp design, reference rig\n")
    print(design_table())
    figures(a.out)
    print(f"\n({time.time() - t:.0f} s; figures in {a.out})")


if __name__ == "__main__":
    main()
