"""Figures in the layout of the paper's Figs. 5-8, plus the energy ledger:
one column of panels per axis (from the per-axis trace columns), the
ledger of the whole rig underneath."""

from __future__ import annotations

from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402


def _col(tr, base: str, axes: list, i: int):
    """Axis i's column `base` (bare on a one-axis rig, `base_<axis>` on several)."""
    return tr[base] if len(axes) == 1 else tr[f"{base}_{axes[i]['name']}"]


def _g(v, spec: str) -> str:
    """A summary figure for a title; "n/a" where the summary has none (a run
    that diverged or ended before metric_start)."""
    return "n/a" if v is None else format(v, spec)


def plot_result(res, path: str | Path | None = None):
    """Per axis: actuator force vs. ρ F_h, force error, motion with the
    virtual mass, valve; then the energy ledger (eq. 3-4, 34-36). A streamed
    run is drawn from its bounded copy (``Result.figure_trace``)."""
    tr = res.figure_trace if hasattr(res, "figure_trace") else res.trace
    s = res.summary
    axes = s["axes"]
    n = len(axes)
    t = tr["t"].to_numpy()
    rho = s["rho"]
    fig = plt.figure(figsize=(9 if n == 1 else 6 * n, 12), constrained_layout=True)
    gs = fig.add_gridspec(5, n)
    pl = tr["m_payload"].to_numpy() > 0
    walls = res.scenario.data.get("wall", []) if n == 1 and res.scenario is not None else []
    for i, ax_s in enumerate(axes):
        c = lambda base: _col(tr, base, axes, i)  # noqa: E731
        rotary = ax_s["position_unit"] == "rad"
        fu = ax_s["force_unit"]
        conv, pu = (np.degrees, "deg") if rotary else ((lambda x: 1e3 * np.asarray(x)), "mm")
        label = "" if n == 1 else f"{ax_s['name']}: "
        a0 = fig.add_subplot(gs[0, i])
        a0.plot(t, c("rho_f_h"), color="C1", lw=1.2, label=rf"$\rho F_h$ ($\rho$ = {rho:g})")
        f_act = c("f_a") if n == 1 else c("tau_a")
        a0.plot(t, f_act, color="C0", lw=0.9, label=r"$F_a$ actuator" if n == 1 else r"$\tau_a = J_a^T F_a$")
        a0.set_ylabel(f"{label}force [{fu}]")
        a0.legend(loc="upper right", fontsize=8)
        a0.set_title(f"{label}rms(F_a − ρF_h)/rms(ρF_h) = {_g(ax_s['force_tracking_rms_ratio'], '.3f')}", fontsize=9)
        a1 = fig.add_subplot(gs[1, i], sharex=a0)
        a1.plot(t, f_act - c("rho_f_h"), color="C3", lw=0.8)
        a1.set_ylabel(rf"$F_a - \rho F_h$ [{fu}]")
        a1.axhline(0, color="k", lw=0.5)
        cv_col = c("c_v_ctrl")
        if cv_col.max() > cv_col.min():
            # The passivity controller at work (docs/theory.md §4.1): the
            # virtual damping it applied, on its own axis.
            cv = a1.twinx()
            cv.plot(t, cv_col, color="C7", lw=0.8)
            cv.set_ylabel(r"virtual damping $c_v$ [N·s/m]", color="C7")
            cv.set_ylim(bottom=0.0)
        a2 = fig.add_subplot(gs[2, i], sharex=a0)
        a2.plot(t, conv(c("x_p")), color="C0", lw=1.0, label="plant")
        a2.plot(t, conv(c("x_v")), color="C2", lw=0.8, ls="--", label="virtual mass")
        for w in walls:
            a2.axhline(1e3 * w["position"], color="k", lw=1.0, ls=":", label="wall")
        if pl.any():
            lo, hi = a2.get_ylim()
            a2.fill_between(t, lo, hi, where=pl, color="0.85", step="mid", label="payload attached")
            a2.set_ylim(lo, hi)
        a2.set_ylabel(f"{label}position [{pu}]")
        a2.legend(loc="upper right", fontsize=8)
        a3 = fig.add_subplot(gs[3, i], sharex=a0)
        a3.plot(t, c("u"), color="C4", lw=0.8, label="u")
        a3.plot(t, c("spool"), color="C5", lw=0.6, ls=":", label="spool")
        a3.set_ylabel("valve [-]")
        a3.legend(loc="upper right", fontsize=8)
        for a in (a0, a1, a2, a3):
            a.grid(True, lw=0.3)
    a4 = fig.add_subplot(gs[4, :])
    a4.plot(t, tr["supply_j"], color="C0", lw=1.2, label=r"$\int P_{total}\,dt$ (eq. 3)")
    a4.plot(t, tr["storage_j"], color="C1", lw=0.9, label=r"$W - W(0)$ (eq. 34)")
    a4.plot(t, tr["controller_j"] + tr["discretisation_j"], color="C2", lw=0.9, label=r"$D + E_{disc}$")
    if n == 1 and tr["c_v_ctrl"].max() > tr["c_v_ctrl"].min():
        # What the passivity observer saw (docs/theory.md §4.1), where it acts.
        a4.plot(t, tr["e_port_ctrl"], color="C7", lw=0.9, ls=":", label=r"$E_{port}$ (controller's observer)")
    if s.get("initial_storage_j") is not None:  # (a workbench recording does not carry W(0))
        a4.axhline(-s["initial_storage_j"] - s["passivity_tolerance_j"], color="C3", lw=1.0, ls="--", label=r"$-W(0)$ − tol (passivity bound)")
    verdict = {True: "passive", False: "NOT passive", None: "passivity bound not recorded"}[s.get("passive")]
    stab = s.get("stability")
    if stab and stab != "stable":
        # A passive run that rings is not a good run: say so where it is seen.
        verdict += f", {stab} (±{_g(s.get('max_oscillation_n'), '.3g')})"
    if s.get("impacts"):
        verdict += f", {s['impacts']} impacts (peak error {_g(s.get('impact_peak_error_n'), '.3g')} N)"
    if s.get("fault_excused_s"):
        verdict += f", judged without {_g(s['fault_excused_s'], '.2g')} s of fault"
    if s.get("virtual_stop_fraction"):
        verdict += f", held at a virtual end stop {100 * s['virtual_stop_fraction']:.0f} %"
    m_v = f", $m_v$ = {s['m_v']:g} kg" if n == 1 else ""
    a4.set_title(
        f"{s['scenario']}: {s['controller']} at {s['control_rate_hz']:g} Hz{m_v} — energy ledger: "
        f"min ∫P_total = {_g(s['supply_energy_min_j'], '.4g')} J, {verdict}",
        fontsize=9,
    )
    a4.set_ylabel("energy [J]")
    a4.set_xlabel("time [s]")
    a4.legend(loc="upper left", fontsize=8)
    a4.grid(True, lw=0.3)
    if path is not None:
        fig.savefig(path, dpi=110)
    return fig


def plot_plant(res, path: str | Path | None = None, measured=None):
    """Open-loop run (fluidamp.plant): valve command and spool, forces, motion,
    chamber pressures, energy. ``measured`` (a DataFrame with ``t`` and any of
    x_p, f_a, p1, p2) is drawn over the simulated signals."""
    tr = res.trace
    t = tr["t"].to_numpy()
    fig, ax = plt.subplots(5, 1, figsize=(9, 11), sharex=True, constrained_layout=True)
    ax[0].plot(t, tr["u"], color="C4", lw=0.9, label="u command")
    ax[0].plot(t, tr["spool"], color="C5", lw=0.8, ls=":", label="spool")
    ax[0].set_ylabel("valve [-]")
    ax[0].set_title(f"{res.scenario.name}: open loop", fontsize=9)
    ax[1].plot(t, tr["f_a"], color="C0", lw=0.9, label=r"$F_a$ actuator")
    ax[1].plot(t, tr["f_h"], color="C1", lw=0.9, label=r"$F_h$ operator")
    if tr["f_ext"].abs().max() > 0:
        ax[1].plot(t, tr["f_ext"], color="C3", lw=0.8, label=r"$f_{ext}$")
    ax[1].set_ylabel("force [N]")
    ax[2].plot(t, 1e3 * tr["x_p"], color="C0", lw=1.0, label=r"$x_p$")
    ax[2].set_ylabel("position [mm]")
    ax[3].plot(t, 1e-5 * tr["p1"], color="C0", lw=0.9, label=r"$p_1$")
    ax[3].plot(t, 1e-5 * tr["p2"], color="C1", lw=0.9, label=r"$p_2$")
    ax[3].set_ylabel("pressure [bar]")
    if measured is not None:
        tm = measured["t"].to_numpy()
        for a, col, k in ((ax[1], "f_a", 1.0), (ax[2], "x_p", 1e3), (ax[3], "p1", 1e-5), (ax[3], "p2", 1e-5)):
            if col in measured:
                a.plot(tm, k * measured[col].to_numpy(), color="k", lw=0.5, alpha=0.6, label=f"{col} measured")
    ax[4].plot(t, tr["supply_j"], color="C0", lw=1.2, label=r"$\int P_{total}\,dt$ (eq. 3)")
    ax[4].plot(t, tr["storage_j"], color="C1", lw=0.9, label=r"$W - W(0)$ (plant and fluid spring)")
    ax[4].plot(t, tr["friction_j"], color="C2", lw=0.9, label="friction loss")
    ax[4].set_ylabel("energy [J]")
    ax[4].set_xlabel("time [s]")
    for a in ax:
        a.grid(True, lw=0.3)
        a.legend(loc="upper right", fontsize=8)
    if path is not None:
        fig.savefig(path, dpi=110)
    return fig
