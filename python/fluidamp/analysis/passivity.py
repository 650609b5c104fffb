"""Passivity of the amplifier at its ports, from the linearised loop.

The supply rate of eq. 3 is P_total = ((1+ρ)F_h + F_env) v_p. For the
sampled loop with forces held over each period (ZOH), the energy put in
over a period is exactly F·(x_p(t_{k+1}) − x_p(t_k)) = F T v̄_k, so the
discrete-time admittances use the mean velocity over the hold, v̄
(``v_p_avg``), as output: their positive realness is passivity of the
sampled-data loop for held forces, up to the Nyquist frequency π/T_s.

Ports (``linearise(..., human="force")``):

* human port  Y_h = v̄/((1+ρ)F_h): what the operator's amplified force sees;
* environment port  Y_e = v̄/F_env.

With ``environment="bare"`` the tool is only its own mass: friction,
payloads and walls are part of F_env, as in the simulator's ledger. With
``environment="scenario"`` they stay in the plant as a passive
termination of the environment port.

For both ports at once, the 2×2 map (f1, f2) = ((1+ρ)F_h, F_env) → (v̄, v̄)
has G + Gᴴ = [[2 Re Y_h, Y_e + Ȳ_h], [Ȳ_e + Y_h, 2 Re Y_e]] with
determinant −|Y_h − Y_e|²: it is positive semidefinite only where
Y_h = Y_e, i.e. where the tool answers to the total force F_total alone, as
the target dynamics (eq. 2, 49) do. The implemented law drops Ḟ_a*
(docs/theory.md §3), observes v_p and samples, so Y_h ≠ Y_e somewhere and
the strict two-port test fails for every gain; ``two_port_mismatch``
reports max |Y_h − Y_e| / max |Y_h| as the size of that departure.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from fluidamp.analysis.linear import LinearModel, linearise, sampled_data_response


@dataclass
class PRVerdict:
    """Result of a positive-realness check of a SISO admittance."""

    passive: bool  # stable (poles inside the unit circle / left half plane, or simple at z = 1 / s = 0) and Re Y ≥ 0
    stable: bool
    min_re: float  # min Re Y over the sweep [m/(N s)]
    f_min_re: float  # where [Hz]
    max_abs: float  # max |Y| over the sweep, the scale of min_re
    freqs: np.ndarray
    y: np.ndarray

    @property
    def relative_min_re(self) -> float:
        return self.min_re / self.max_abs


def frequency_grid(ts: float | None, f_lo: float = 0.01, n: int = 2000, f_hi: float | None = None) -> np.ndarray:
    """Log grid from f_lo to Nyquist (discrete) or to f_hi (continuous) [Hz]."""
    top = f_hi if f_hi is not None else 0.5 / ts * (1 - 1e-9)
    return np.logspace(np.log10(f_lo), np.log10(top), n)


def freq_response(a, b, c, d, freqs, ts=None) -> np.ndarray:
    """Frequency response of a state-space model at ``freqs`` [Hz], shape (len(freqs), ny, nu)."""
    n = a.shape[0]
    w = 2 * np.pi * np.asarray(freqs)
    lam = np.exp(1j * w * ts) if ts else 1j * w
    # one Hessenberg reduction, then a triangular-ish solve per frequency would be
    # faster; n is ~15 so a dense solve is fine
    out = np.empty((len(w), c.shape[0], b.shape[1]), dtype=complex)
    eye = np.eye(n)
    for i, l in enumerate(lam):
        out[i] = c @ np.linalg.solve(l * eye - a, b) + d
    return out


def _stable(a, ts) -> bool:
    ev = np.linalg.eigvals(a)
    if ts:
        inside = np.abs(ev) < 1 - 1e-12
        on_one = np.abs(ev - 1) < 1e-9  # a free tool's position: a lossless integrator
        return bool(np.all(inside | on_one) and np.count_nonzero(on_one) <= 1)
    left = ev.real < -1e-12
    at0 = np.abs(ev) < 1e-9
    return bool(np.all(left | at0) and np.count_nonzero(at0) <= 1)


def positive_real(sys, freqs=None, *, tol: float = 1e-9) -> PRVerdict:
    """Frequency-sweep positive-realness check of a SISO ``control.StateSpace``
    (continuous or discrete): stable, and Re Y ≥ −tol·max|Y| on the grid
    (up to Nyquist for discrete systems)."""
    ts = sys.dt if sys.isdtime() else None
    if ts is True:
        raise ValueError("discrete system without a sampling period")
    if freqs is None:
        freqs = frequency_grid(ts, f_hi=None if ts else 1e4)
    a, b, c, d = (np.asarray(m) for m in (sys.A, sys.B, sys.C, sys.D))
    y = freq_response(a, b, c, d, freqs, ts)[:, 0, 0]
    i = int(np.argmin(y.real))
    mx = float(np.max(np.abs(y)))
    stable = _stable(a, ts)
    return PRVerdict(stable and y.real[i] >= -tol * mx, stable, float(y.real[i]), float(freqs[i]), mx, np.asarray(freqs), y)


def _drop_unobservable_integrators(a, b, c, d, ts):
    """Deflates modes at z = 1 (s = 0) that the output does not see (a free
    tool's absolute position, with the observer's position estimate moving
    along): they carry no energy at the port but make the passivity LMI
    singular."""
    target = 1.0 if ts else 0.0
    while True:
        ev, vec = np.linalg.eig(a)
        k = [i for i in range(len(ev)) if abs(ev[i] - target) < 1e-9]
        hit = None
        for i in k:
            v = np.real_if_close(vec[:, i])
            if np.iscomplexobj(v):
                continue
            v = v / np.linalg.norm(v)
            if np.linalg.norm(c @ v) < 1e-9 * max(1.0, np.linalg.norm(c)):
                hit = v
                break
        if hit is None:
            return a, b, c, d
        q, _ = np.linalg.qr(np.column_stack([hit, np.eye(len(hit))]))
        q = q[:, : len(hit)]
        at, bt, ct = q.T @ a @ q, q.T @ b, c @ q
        a, b, c = at[1:, 1:], bt[1:], ct[:, 1:]


def _equilibrate(a, b, c):
    """Diagonal state scaling (similarity, so passivity is unchanged) that
    balances the matrix norms: the plant mixes metres, newtons and
    7·10⁶ N/m, which the SDP solver does not like."""
    import scipy.linalg

    n = a.shape[0]
    blk = np.zeros((n + 1, n + 1))
    blk[:n, :n] = a
    blk[:n, n] = np.abs(b).sum(axis=1)
    blk[n, :n] = np.abs(c).sum(axis=0)
    _, (s, _) = scipy.linalg.matrix_balance(blk, permute=False, separate=True)
    t = s[:n] / s[n]
    return a * (1 / t)[:, None] * t[None, :], b / t[:, None], c * t[None, :]


def ispassive(sys) -> bool | None:
    """``control.ispassive`` (an LMI solved by cvxopt) after removing
    unobservable integrators and equilibrating the state scaling, with the
    solver's status: True when cvxopt found a storage matrix P (status
    ``optimal``), False when it proved the LMI infeasible (``primal
    infeasible``), None when it did not converge (``unknown``), which
    ``control.ispassive`` alone would report as passive."""
    import control
    import cvxopt.solvers

    ts = sys.dt if sys.isdtime() else None
    a, b, c, d = (np.asarray(m, dtype=float) for m in (sys.A, sys.B, sys.C, sys.D))
    a, b, c, d = _drop_unobservable_integrators(a, b, c, d, ts)
    a, b, c = _equilibrate(a, b, c)
    red = control.ss(a, b, c, d, ts) if ts else control.ss(a, b, c, d)
    # python-control returns only the solution vector; the status is read
    # from the one sdp call it makes
    status = []
    sdp = cvxopt.solvers.sdp

    def _sdp(*args, **kw):
        sol = sdp(*args, **kw)
        status.append(sol["status"])
        return sol

    cvxopt.solvers.sdp = _sdp
    try:
        verdict = bool(control.ispassive(red))
    finally:
        cvxopt.solvers.sdp = sdp
    if status and status[-1] not in ("optimal", "primal infeasible"):
        return None
    return verdict


# ----------------------------------------------------------------- the ports
def port_model(scenario, *, environment: str = "bare", **kw) -> LinearModel:
    """The loop with the operator replaced by a force source (inputs f_h, f_env)."""
    return linearise(scenario, human="force", environment=environment, **kw)


def _siso(lm: LinearModel, inp: str, scale: float, discrete: bool):
    import control

    if discrete:
        d = lm.discrete
        i, o = d.inputs.index(inp), d.outputs.index("v_p_avg")
        return control.ss(d.a, d.b[:, [i]] * scale, d.c[[o]], d.d[[o]][:, [i]] * scale, lm.ts)
    a, b, c, dd, _, ins, outs = lm.continuous
    i, o = ins.index(inp), outs.index("v_p")
    return control.ss(a, b[:, [i]] * scale, c[[o]], dd[[o]][:, [i]] * scale)


def human_admittance(lm: LinearModel, discrete: bool = True):
    """Y_h = v̄/((1+ρ)F_h) as a SISO ``control.StateSpace`` (or v_p/((1+ρ)F_h) in continuous time)."""
    return _siso(lm, "f_h", 1.0 / (1.0 + lm.law.rho), discrete)


def environment_admittance(lm: LinearModel, discrete: bool = True):
    """Y_e = v̄/F_env."""
    return _siso(lm, "f_env", 1.0, discrete)


def continuous_force_admittance(lm: LinearModel, port: str = "human", freqs=None) -> PRVerdict:
    """Re Y for a *continuous* sinusoidal force (the operator's force is not
    held between samples): the fundamental-harmonic response of the
    sampled-data loop (:func:`fluidamp.analysis.linear.sampled_data_response`),
    scaled to the port's supply: Y_h = v_p/((1+ρ)F_h), Y_e = v_p/F_env.
    Stability is that of the sampled loop."""
    if freqs is None:
        freqs = frequency_grid(lm.ts)
    inp, scale = ("f_h", 1.0 / (1.0 + lm.law.rho)) if port == "human" else ("f_env", 1.0)
    y = scale * sampled_data_response(lm.plant, lm.controller, lm.n_ticks, lm.h, lm.delay_ticks, inp, "v_p", freqs)
    stable = _stable(lm.discrete.a, lm.ts)
    i = int(np.argmin(y.real))
    mx = float(np.max(np.abs(y)))
    return PRVerdict(stable and y.real[i] >= -1e-9 * mx, stable, float(y.real[i]), float(freqs[i]), mx, np.asarray(freqs), y)


@dataclass
class PortReport:
    human: PRVerdict
    environment: PRVerdict
    two_port_mismatch: float  # max |Y_h − Y_e| / max |Y_h| over the sweep
    ispassive_human: bool | None  # None: not asked (use_lmi=False) or the LMI solver did not converge
    ispassive_environment: bool | None


def port_report(scenario, *, environment: str = "bare", use_lmi: bool = True, freqs=None, **kw) -> PortReport:
    """Human- and environment-port positive realness of the sampled loop
    (discrete, up to Nyquist), with ``control.ispassive`` as a second opinion."""
    lm = port_model(scenario, environment=environment, **kw)
    yh, ye = human_admittance(lm), environment_admittance(lm)
    if freqs is None:
        freqs = frequency_grid(lm.ts)
    vh, ve = positive_real(yh, freqs), positive_real(ye, freqs)
    mism = float(np.max(np.abs(vh.y - ve.y)) / vh.max_abs)
    lh = le = None
    if use_lmi:
        lh, le = ispassive(yh), ispassive(ye)
    return PortReport(vh, ve, mism, lh, le)


def plot_admittance(items, path=None, title: str = ""):
    """Re Y(jω) against frequency for one or more (label, PRVerdict), on a
    symmetric-log axis so that small negative excursions show."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(2, 1, figsize=(9, 7.5), sharex=True, constrained_layout=True)
    styles = ["-", "--", ":"]
    for i, (label, v) in enumerate(items):
        kw = dict(color=f"C{i // 3}", ls=styles[i % 3]) if len(items) % 3 == 0 else {}
        ax[0].semilogx(v.freqs, v.y.real, lw=1.2, label=f"{label}: min Re Y = {v.min_re:.3g} at {v.f_min_re:.3g} Hz", **kw)
        ax[1].semilogx(v.freqs, np.degrees(np.angle(v.y)), lw=1.0, **kw)
    scale = max(float(np.max(np.abs(v.y))) for _, v in items)
    ax[0].set_yscale("symlog", linthresh=scale * 1e-4)
    ax[0].axhline(0, color="k", lw=0.6)
    ax[0].set_ylabel("Re Y [m/(N·s)]")
    ax[0].legend(fontsize=7, loc="lower left")
    ax[1].axhline(90, color="k", lw=0.5, ls=":")
    ax[1].axhline(-90, color="k", lw=0.5, ls=":")
    ax[1].set_ylabel("phase of Y [deg] (passive: within ±90)")
    ax[1].set_xlabel("frequency [Hz] (to Nyquist)")
    if title:
        ax[0].set_title(title, fontsize=9)
    if path is not None:
        fig.savefig(path, dpi=120)
    return fig
