"""Figures in the layout of the paper's Figs. 5-8, plus the energy ledger."""

from __future__ import annotations

from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402


def _g(v, spec: str) -> str:
    """A summary figure for a title; "n/a" where the summary has none (a run
    that diverged or ended before metric_start)."""
    return "n/a" if v is None else format(v, spec)


def plot_result(res, path: str | Path | None = None):
    """Four panels: actuator force vs. ρ F_h, force error, motion, energy ledger."""
    tr, s = res.trace, res.summary
    t = tr["t"].to_numpy()
    fig, ax = plt.subplots(4, 1, figsize=(9, 10), sharex=True, constrained_layout=True)
    rho = s["rho"]

    ax[0].plot(t, tr["rho_f_h"], color="C1", lw=1.2, label=rf"$\rho F_h$ ($\rho$ = {rho:g})")
    ax[0].plot(t, tr["f_a"], color="C0", lw=0.9, label=r"$F_a$ actuator")
    ax[0].set_ylabel("force [N]")
    ax[0].legend(loc="upper right", fontsize=8)
    ax[0].set_title(
        f"{s['scenario']}: {s['controller']} at {s['control_rate_hz']:g} Hz, $m_v$ = {s['m_v']:g} kg — "
        f"rms(F_a − ρF_h)/rms(ρF_h) = {_g(s['force_tracking_rms_ratio'], '.3f')}",
        fontsize=9,
    )

    ax[1].plot(t, tr["f_a"] - tr["rho_f_h"], color="C3", lw=0.8)
    ax[1].set_ylabel(r"$F_a - \rho F_h$ [N]")
    ax[1].axhline(0, color="k", lw=0.5)
    # The passivity controller acts where the virtual damping varies.
    pc_active = "c_v_ctrl" in tr and tr["c_v_ctrl"].max() > tr["c_v_ctrl"].min()
    if pc_active:
        # The passivity controller at work (docs/theory.md §4.1): the virtual
        # damping it applied, on its own axis.
        cv = ax[1].twinx()
        cv.plot(t, tr["c_v_ctrl"], color="C7", lw=0.8)
        cv.set_ylabel(r"virtual damping $c_v$ [N·s/m]", color="C7")
        cv.set_ylim(bottom=0.0)

    ax[2].plot(t, 1e3 * tr["x_p"], color="C0", lw=1.0, label=r"$x_p$ plant")
    ax[2].plot(t, 1e3 * tr["x_v"], color="C2", lw=0.8, ls="--", label=r"$x_v$ virtual mass")
    walls = res.scenario.data.get("wall", [])
    for w in walls:
        ax[2].axhline(1e3 * w["position"], color="k", lw=1.0, ls=":", label="wall")
    pl = tr["m_payload"].to_numpy() > 0
    if pl.any():
        lo, hi = ax[2].get_ylim()
        ax[2].fill_between(t, lo, hi, where=pl, color="0.85", step="mid", label="payload attached")
        ax[2].set_ylim(lo, hi)
    ax[2].set_ylabel("position [mm]")
    ax[2].legend(loc="upper right", fontsize=8)

    w0 = s["initial_storage_j"]
    ax[3].plot(t, tr["supply_j"], color="C0", lw=1.2, label=r"$\int P_{total}\,dt$ (eq. 3)")
    ax[3].plot(t, tr["storage_j"], color="C1", lw=0.9, label=r"$W - W(0)$ (eq. 34)")
    ax[3].plot(t, tr["controller_j"] + tr["discretisation_j"], color="C2", lw=0.9, label=r"$D + E_{disc}$")
    if pc_active:
        # What the passivity observer saw (docs/theory.md §4.1), where it acts.
        ax[3].plot(t, tr["e_port_ctrl"], color="C7", lw=0.9, ls=":", label=r"$E_{port}$ (controller's observer)")
    ax[3].axhline(-w0 - s["passivity_tolerance_j"], color="C3", lw=1.0, ls="--", label=r"$-W(0)$ − tol (passivity bound)")
    verdict = "passive" if s["passive"] else "NOT passive"
    ax[3].set_title(f"energy ledger: min ∫P_total = {_g(s['supply_energy_min_j'], '.4g')} J, {verdict}", fontsize=9)
    ax[3].set_ylabel("energy [J]")
    ax[3].set_xlabel("time [s]")
    ax[3].legend(loc="upper left", fontsize=8)
    for a in ax:
        a.grid(True, lw=0.3)
    if path is not None:
        fig.savefig(path, dpi=110)
    return fig


def plot_arm_result(res, path: str | Path | None = None):
    """2-DOF run: per axis (pitch, reach) amplified torque tracking, error,
    joint position with the virtual system, valve command; then the energy
    ledger of the whole arm (n-DOF supply rate, docs/theory.md §8)."""
    import numpy as np

    tr, s = res.trace, res.summary
    t = tr["t"].to_numpy()
    fig = plt.figure(figsize=(12, 12), constrained_layout=True)
    gs = fig.add_gridspec(5, 2)
    rho = s["rho"]
    pl = tr["payload_mass"].to_numpy() > 0
    scale = {"pitch": (np.degrees, "deg"), "reach": (lambda x: 1e3 * np.asarray(x), "mm")}
    for j, ax_s in enumerate(s["axes"]):
        name, fu = ax_s["name"], ax_s["force_unit"]
        col = "theta" if name == "pitch" else "r"
        conv, pu = scale[name]
        a0 = fig.add_subplot(gs[0, j])
        a0.plot(t, tr[f"rho_tau_h_{name}"], color="C1", lw=1.2, label=rf"$\rho\,\tau_h$ ($\rho$ = {rho:g})")
        a0.plot(t, tr[f"tau_a_{name}"], color="C0", lw=0.9, label=r"$\tau_a = J_a^T F_a$")
        a0.set_ylabel(f"{name} [{fu}]")
        a0.legend(loc="upper right", fontsize=8)
        a0.set_title(f"{name}: rms(τ_a − ρτ_h)/rms(ρτ_h) = {_g(ax_s['force_tracking_rms_ratio'], '.3f')}", fontsize=9)
        a1 = fig.add_subplot(gs[1, j], sharex=a0)
        a1.plot(t, tr[f"tau_a_{name}"] - tr[f"rho_tau_h_{name}"], color="C3", lw=0.8)
        a1.axhline(0, color="k", lw=0.5)
        a1.set_ylabel(rf"$\tau_a - \rho\tau_h$ [{fu}]")
        a2 = fig.add_subplot(gs[2, j], sharex=a0)
        a2.plot(t, conv(tr[col]), color="C0", lw=1.0, label=f"{col} plant")
        a2.plot(t, conv(tr[f"q_v_{name}"]), color="C2", lw=0.8, ls="--", label=f"{col} virtual")
        if pl.any():
            lo, hi = a2.get_ylim()
            a2.fill_between(t, lo, hi, where=pl, color="0.85", step="mid", label="payload attached")
            a2.set_ylim(lo, hi)
        a2.set_ylabel(f"{col} [{pu}]")
        a2.legend(loc="upper right", fontsize=8)
        a3 = fig.add_subplot(gs[3, j], sharex=a0)
        a3.plot(t, tr[f"u_{name}"], color="C4", lw=0.8, label="u")
        a3.plot(t, tr[f"spool_{name}"], color="C5", lw=0.6, ls=":", label="spool")
        a3.set_ylabel("valve [-]")
        a3.legend(loc="upper right", fontsize=8)
        for a in (a0, a1, a2, a3):
            a.grid(True, lw=0.3)
    a4 = fig.add_subplot(gs[4, :])
    a4.plot(t, tr["supply_j"], color="C0", lw=1.2, label=r"$\int \dot q^T((1+\rho)\tau_h + \tau_{env})\,dt$")
    a4.plot(t, tr["storage_j"], color="C1", lw=0.9, label=r"$W - W(0)$")
    a4.plot(t, tr["controller_j"] + tr["discretisation_j"], color="C2", lw=0.9, label=r"$D + E_{disc}$")
    if (tr["wall_fx"].abs() + tr["wall_fy"].abs()).to_numpy().any():
        a4b = a4.twinx()
        a4b.plot(t, np.hypot(tr["wall_fx"], tr["wall_fy"]), color="0.5", lw=0.6, label="|wall force| [N]")
        a4b.set_ylabel("wall force [N]")
    a4.axhline(-s["w0_j"] - s["passivity_tolerance_j"], color="C3", lw=1.0, ls="--", label=r"$-W(0)$ − tol")
    verdict = "passive" if s["passive"] else "NOT passive"
    a4.set_title(
        f"{s['scenario']}: {s['controller']} at {s['controller_rate_hz']:g} Hz — energy ledger: "
        f"min ∫P_total = {_g(s['min_supply_j'], '.4g')} J, {verdict}",
        fontsize=9,
    )
    a4.set_ylabel("energy [J]")
    a4.set_xlabel("time [s]")
    a4.legend(loc="upper left", fontsize=8)
    a4.grid(True, lw=0.3)
    if path is not None:
        fig.savefig(path, dpi=110)
    return fig
