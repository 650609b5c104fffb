"""Calibration of a rig from an open-loop log (`fluidamp fit`).

The log is a table with time ``t`` [s], the inputs that drove the rig
(``u``, and ``f_h`` / ``f_ext`` where there were any; fluidamp.plant) and
any of the measured channels ``x_p`` [m], ``f_a`` [N], ``p1``, ``p2`` [Pa].
The named scenario parameters are fitted by nonlinear least squares
(scipy.optimize.least_squares, trust-region reflective, on the open-loop
simulation) to every logged channel at once, each channel's residual
divided by its sensor's standard deviation from the scenario's
``[sensors]`` table (noise and quantisation, √(σ² + q²/12)), so that the
channels weigh by their precision.

Confidence intervals are the linearised ones: the covariance
s² (JᵀJ)⁻¹ of the Jacobian J at the optimum, scaled by the residual
variance s² = Σr²/(N − p); the interval is ±1.96 standard deviations
(95 % for Gaussian, independent residuals; correlated residuals, e.g.
model error, make it optimistic).
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import pandas as pd

from fluidamp.plant import InputTableError, read_table, simulate_plant
from fluidamp.scenario import Scenario, load_scenario

#: Measured channels a log may hold, and the sensor table each one's noise comes from.
CHANNELS = {"x_p": "x_p", "f_a": "f_a", "p1": "pressure", "p2": "pressure"}


@dataclass
class FitResult:
    """A fitted rig.

    Attributes
    ----------
    scenario : Scenario
        The rig with the fitted values.
    params : dict
        Per parameter: ``start``, ``value``, ``std``, ``ci95`` (low, high).
    channels : list of str
        The logged channels fitted.
    rms : dict
        Per channel, the rms residual [channel unit] at the start and at the optimum.
    info : dict
        Evaluations, optimiser status, wall time [s], residual variance.
    """

    scenario: Scenario
    params: dict
    channels: list
    rms: dict
    info: dict
    log: pd.DataFrame = field(repr=False)
    fitted_trace: pd.DataFrame = field(repr=False)

    def report(self) -> str:
        lines = [f"{'parameter':32s} {'start':>12s} {'fitted':>12s} {'95 % interval':>27s}"]
        for k, p in self.params.items():
            lo, hi = p["ci95"]
            lines.append(f"{k:32s} {p['start']:12.5g} {p['value']:12.5g}   [{lo:11.5g}, {hi:11.5g}]")
        for c in self.channels:
            r0, r1 = self.rms[c]
            lines.append(f"rms residual {c}: {r0:.4g} -> {r1:.4g}")
        i = self.info
        lines.append(f"{i['nfev']} simulations, {i['wall_time_s']:.1f} s ({i['message']})")
        return "\n".join(lines)

    def plot(self, path: str | Path | None = None):
        """Measured against fitted, one panel per channel."""
        import matplotlib

        matplotlib.use("Agg")
        import matplotlib.pyplot as plt

        scale = {"x_p": (1e3, "x_p [mm]"), "f_a": (1.0, "F_a [N]"), "p1": (1e-5, "p1 [bar]"), "p2": (1e-5, "p2 [bar]")}
        n = len(self.channels)
        fig, ax = plt.subplots(n + 1, 1, figsize=(9, 2.4 * (n + 1)), sharex=True, constrained_layout=True)
        t = self.log["t"].to_numpy()
        ax[0].plot(t, self.log["u"] if "u" in self.log else np.zeros_like(t), color="C4", lw=0.8)
        ax[0].set_ylabel("u [-]")
        ax[0].set_title(f"{self.scenario.name}: measured against fitted ({', '.join(self.params)})", fontsize=9)
        for a, c in zip(ax[1:], self.channels):
            k, label = scale[c]
            a.plot(t, k * self.log[c].to_numpy(), color="k", lw=0.6, alpha=0.7, label="measured")
            a.plot(t, k * _at(self.fitted_trace, c, t), color="C0", lw=0.9, label="fitted")
            a.set_ylabel(label)
            a.legend(loc="upper right", fontsize=8)
        for a in ax:
            a.grid(True, lw=0.3)
        ax[-1].set_xlabel("time [s]")
        if path is not None:
            fig.savefig(path, dpi=110)
        return fig


def _at(trace: pd.DataFrame, col: str, t: np.ndarray) -> np.ndarray:
    return np.interp(t, trace["t"].to_numpy(), trace[col].to_numpy())


def _get(data: dict, path: str, source: str):
    node = data
    for p in path.split("."):
        key = int(p) if p.isdigit() else p
        try:
            node = node[key]
        except (KeyError, IndexError, TypeError):
            raise ValueError(f"{source}: `{path}`: no such key") from None
    return node


def _sigma(sc: Scenario, channel: str) -> float:
    s = sc.data["sensors"][CHANNELS[channel]]
    sigma = math.sqrt(s["noise_std"] ** 2 + s["quantum"] ** 2 / 12.0)
    if sigma <= 0:
        raise ValueError(f"{sc.source}: `sensors.{CHANNELS[channel]}`: noise_std and quantum are 0, so channel {channel} has no weight; set its noise_std")
    return sigma


def fit(rig, log, params: list[str], *, u_hold: str = "zoh", channels: list[str] | None = None, max_nfev: int = 200) -> FitResult:
    """Fits ``params`` (dotted scenario keys, e.g. ``plant.fluid.beta``) of
    ``rig`` (a Scenario, a file or a shipped name) to ``log`` (a DataFrame
    or a CSV path; module docs). Starts from the rig's values; each
    parameter is searched within 1/5 to 5 times its start (positive
    parameters only)."""
    from scipy.optimize import least_squares

    sc = rig if isinstance(rig, Scenario) else load_scenario(rig)
    src = str(log) if isinstance(log, (str, Path)) else "<log>"
    df = read_table(log)
    if not params:
        raise ValueError("--params: name at least one scenario key, e.g. plant.fluid.beta")
    if len(set(params)) != len(params):
        raise ValueError("--params: a key is named twice")
    chans = [c for c in CHANNELS if c in df.columns] if channels is None else list(channels)
    if not chans:
        raise InputTableError(f"{src}: no measured channel to fit; log one of {', '.join(CHANNELS)}")
    for c in chans:
        if c not in CHANNELS:
            raise ValueError(f"channel {c!r}: use any of {', '.join(CHANNELS)}")
        if c not in df.columns:
            raise InputTableError(f"{src}: no column `{c}`")
        if not np.isfinite(df[c].to_numpy(float)).all():
            raise InputTableError(f"{src}: column `{c}` has empty or non-finite values")
    p0 = np.array([float(_get(sc.data, k, sc.source)) for k in params])
    for k, v in zip(params, p0):
        if not (v > 0):
            raise ValueError(f"{sc.source}: `{k}` = {v}: only positive parameters are fitted (the search is relative to the start value)")
    sc.with_overrides(dict(zip(params, p0)))  # the keys exist and validate
    t = df["t"].to_numpy(float)
    meas = {c: df[c].to_numpy(float) for c in chans}
    sig = {c: _sigma(sc, c) for c in chans}

    def trace_at(theta):
        s = sc.with_overrides({k: float(v) for k, v in zip(params, p0 * theta)})
        res = simulate_plant(s, df, u_hold=u_hold)
        if res.diverged_at is not None:
            return None
        return res.trace

    def residuals(theta):
        tr = trace_at(theta)
        if tr is None:
            # A diverged trial: a large, finite residual steers the search away.
            return np.full(len(t) * len(chans), 1e6)
        return np.concatenate([(_at(tr, c, t) - meas[c]) / sig[c] for c in chans])

    t0 = time.perf_counter()
    r0 = residuals(np.ones(len(params)))
    sol = least_squares(residuals, np.ones(len(params)), bounds=(0.2, 5.0), x_scale=1.0, diff_step=1e-6, max_nfev=max_nfev, method="trf")
    wall = time.perf_counter() - t0
    n, m = sol.fun.size, len(params)
    s2 = float(sol.fun @ sol.fun) / max(n - m, 1)
    jtj = sol.jac.T @ sol.jac
    try:
        cov = s2 * np.linalg.inv(jtj)
        std = np.sqrt(np.maximum(np.diag(cov), 0.0)) * p0
    except np.linalg.LinAlgError:
        std = np.full(m, np.inf)
    value = p0 * sol.x
    fitted = sc.with_overrides({k: float(v) for k, v in zip(params, value)})
    out = {k: {"start": float(a), "value": float(v), "std": float(e), "ci95": (float(v - 1.96 * e), float(v + 1.96 * e))} for k, a, v, e in zip(params, p0, value, std)}
    nch = len(t)
    rms = {c: (float(np.sqrt(np.mean((r0[i * nch:(i + 1) * nch] * sig[c]) ** 2))), float(np.sqrt(np.mean((sol.fun[i * nch:(i + 1) * nch] * sig[c]) ** 2)))) for i, c in enumerate(chans)}
    info = {"nfev": int(sol.nfev), "status": int(sol.status), "message": sol.message, "wall_time_s": wall, "residual_variance": s2, "samples": int(nch)}
    return FitResult(fitted, out, chans, rms, info, df, simulate_plant(fitted, df, u_hold=u_hold).trace)


def _format(v: float) -> str:
    return f"{v:.7g}".replace("e+0", "e").replace("e+", "e").replace("e-0", "e-")


def write_fitted(res: FitResult, original: str | Path, out: str | Path) -> Path:
    """Writes ``original`` with only the fitted values replaced (comments
    and layout kept; a key the file left at its default is added to its
    table), and checks that the result loads."""
    import tomlkit

    doc = tomlkit.parse(Path(original).read_text())
    for key, p in res.params.items():
        parts = key.split(".")
        node = doc
        for part in parts[:-1]:
            k = int(part) if part.isdigit() else part
            if isinstance(k, str) and k not in node:
                node[k] = tomlkit.table()
            node = node[k]
        last = parts[-1]
        text = _format(p["value"])
        new = tomlkit.parse(f"x = {text}")["x"]
        if last in node:
            old = node[last]
            comment = old.trivia.comment
            if comment:
                # Keep the comment's column where the new number allows it.
                pad = len(old.as_string()) + len(old.trivia.comment_ws) - len(text)
                new.trivia.comment_ws = " " * max(1, pad)
                new.trivia.comment = comment
        node[last] = new
    out = Path(out)
    out.parent.mkdir(parents=True, exist_ok=True)
    tmp = out.with_name(out.name + ".tmp")
    tmp.write_text(tomlkit.dumps(doc))
    try:
        load_scenario(tmp)
    except Exception:
        tmp.unlink()
        raise
    tmp.replace(out)
    return out


def excitation(duration: float = 4.0, rate_hz: float = 1000.0, u_slow: float = 0.15, f_slow_hz: float = 0.5, u_chirp: float = 0.05, chirp_hz: tuple = (2.0, 150.0)) -> pd.DataFrame:
    """A valve-command table for an identification run: a slow sine (large
    strokes, so friction and valve gain show) plus a logarithmic chirp
    (the fluid-spring resonance and the spool's bandwidth), zero-mean so the
    tool stays near mid stroke; held at the controller rate ``rate_hz``."""
    t = np.arange(int(round(duration * rate_hz)) + 1) / rate_hz
    f0, f1 = chirp_hz
    k = math.log(f1 / f0) / duration
    phase = 2 * np.pi * f0 * (np.exp(k * t) - 1.0) / k
    u = u_slow * np.sin(2 * np.pi * f_slow_hz * t) + u_chirp * np.sin(phase)
    return pd.DataFrame({"t": t, "u": u})


def measured_log(res) -> pd.DataFrame:
    """A log as a rig would record it from an open-loop run made with
    ``simulate_plant(..., measure=True)``: the inputs and what the sensors read."""
    tr = res.trace
    out = tr[["t", "u", "f_h", "f_ext"]].copy()
    for c in CHANNELS:
        out[c] = tr[f"{c}_meas"]
    return out
