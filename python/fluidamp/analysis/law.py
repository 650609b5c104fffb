"""The coordination controller as the Rust core runs it, in Python.

A line-by-line mirror of ``crates/fluidamp-core/src/control/coordination.rs``,
``estimator.rs`` and the parts of ``hydraulic.rs`` the update uses, so that
the linearisation is taken of exactly the law that runs on the rig. Two modes:

* nonlinear (``frozen=None``): K(x_I), γ_q(sgn u, F_a) and γ1 from the
  measurements, the anti-windup clip and the command saturation, as in Rust;
  ``tests/test_analysis.py`` replays a simulator trace through it and
  checks it reproduces the Rust controller's v_v, v̂_p and u;
* frozen (``frozen=Frozen(...)``): K, γ_q/γ1 held at an operating point,
  no clip, no saturation, and the output is the ideal-actuator speed
  command ẋ_I,cmd [m/s] instead of u. The update is then linear and
  homogeneous in the state deviations and the measurement deviations, so
  evaluating it on unit vectors gives its Jacobian exactly. The terms the
  freezing drops (∂K/∂F_a, ∂γ/∂F_a) multiply quantities that vanish at an
  equilibrium (v_v, v̂_p, F_a − F_d), so the Jacobian is the exact one.
  The passivity controller (``po_damping``) is frozen too: the observer's
  energy states are not perturbed, so its damping is taken fully on
  (c_v + po_damping), as at rest with no energy credit.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace

import numpy as np

# State vector of the controller, in this order.
STATE_NAMES = ("obs_x", "obs_v", "obs_bias", "obs_a_known", "v_v", "lead_acc", "bp_low", "bp_out", "e_port", "po_x", "po_f", "delta", "xdot_i", "f_a_prev")
NC = len(STATE_NAMES)


def _lp_gain_hz(f_hz: float, ts: float) -> float:
    """Gain 1 − exp(−2π f T_s) of a first-order low-pass at f [Hz] (coordination.rs, low_pass_gain_hz)."""
    return 1.0 - math.exp(-2.0 * math.pi * f_hz * ts)


@dataclass(frozen=True)
class HydraulicModel:
    """The controller's actuator model (hydraulic.rs), SI."""

    a1: float
    a2: float
    l10: float
    l20: float
    beta: float
    p_s: float
    p_t: float
    k_v: float

    def _lengths(self, x):
        return max(self.l10 + x, 0.01 * self.l10), max(self.l20 - x, 0.01 * self.l20)

    def stiffness_at(self, x_i: float) -> float:
        """K(x_I) = β(A1/(L10 + x_I) + A2/(L20 − x_I)), eq. 7 [N/m]."""
        c1, c2 = self._lengths(x_i)
        return self.beta * (self.a1 / c1 + self.a2 / c2)

    def dstiffness_dx(self, x_i: float) -> float:
        c1, c2 = self._lengths(x_i)
        return self.beta * (-self.a1 / (c1 * c1) + self.a2 / (c2 * c2))

    def x_i_from(self, f_a: float, x_p: float) -> float:
        """x_I with K(x_I)(x_I − x_p) = F_a: the closed-form small root of hydraulic.rs."""
        a, b = self.l10 + x_p, self.l20 - x_p
        qa = self.beta * (self.a2 - self.a1) + f_a
        qb = self.beta * (self.a1 * b + self.a2 * a) - f_a * (b - a)
        fab = f_a * a * b
        disc = qb * qb + 4.0 * qa * fab
        den = qb + math.copysign(math.sqrt(max(disc, 0.0)), qb)
        delta = 2.0 * fab / den if den != 0.0 else 0.0
        lo1, lo2 = 0.01 * self.l10, 0.01 * self.l20
        if disc >= 0.0 and math.isfinite(delta) and a >= lo1 and b >= lo2 and a + delta >= lo1 and b - delta >= lo2:
            return x_p + delta
        x_i = x_p + f_a / self.stiffness_at(x_p)  # Newton fallback, as in Rust
        for _ in range(3):
            k = self.stiffness_at(x_i)
            g = k * (x_i - x_p) - f_a
            x_i -= g / (k + self.dstiffness_dx(x_i) * (x_i - x_p))
        return x_i

    def stiffness(self, f_a: float, x_p: float) -> float:
        return self.stiffness_at(self.x_i_from(f_a, x_p))

    def gamma_q(self, u_nonneg: bool, f_a: float) -> float:
        """Loaded velocity gain, eq. 10 with a tank pressure [m/s per unit u]."""
        a1, a2 = self.a1, self.a2
        den = a1**3 + a2**3
        if u_nonneg:
            load, unloaded = a1 * self.p_s - a2 * self.p_t - f_a, a1 * self.p_s - a2 * self.p_t
        else:
            load, unloaded = a2 * self.p_s - a1 * self.p_t + f_a, a2 * self.p_s - a1 * self.p_t
        return self.k_v * math.sqrt(max(load, 0.01 * abs(unloaded)) / den)

    def gamma_1(self, u_nonneg: bool, f_a: float, x_p: float) -> float:
        """γ1 = [1 + Δ K'/(2K)] γ_q, eq. 27."""
        x_i = self.x_i_from(f_a, x_p)
        c1, c2 = self._lengths(x_i)
        r1, r2 = 1.0 / c1, 1.0 / c2
        k = self.beta * (self.a1 * r1 + self.a2 * r2)
        dk = self.beta * (self.a2 * r2 * r2 - self.a1 * r1 * r1)
        return (1.0 + (x_i - x_p) / (2.0 * k) * dk) * self.gamma_q(u_nonneg, f_a)

    @classmethod
    def from_scenario(cls, data: dict) -> "HydraulicModel":
        p = data["plant"]
        c, v = p["cylinder"], p["valve"]
        return cls(c["a1"], c["a2"], c["l10"], c["l20"], p["fluid"]["beta"], v["p_s"], v["p_t"], v["k_v"])


@dataclass(frozen=True)
class Frozen:
    """Model coefficients held at an operating point: K [N/m] and c_g = γ_q/γ1 [-]."""

    k: float
    c_g: float


@dataclass(frozen=True)
class CoordinationLaw:
    """Parameters of the coordination controller (CoordinationParams in Rust)."""

    model: HydraulicModel
    rho: float
    m_v: float
    b: float
    k_f: float
    lam: float
    m_p: float  # observer's nominal plant inertia
    omega_o: float  # observer bandwidth [rad/s]
    force_weight: float
    ts: float
    implicit: bool = True
    lead: float = 0.0
    lead_bandwidth: float = 0.0
    resonance_gain: float = 0.0
    bp_lo_hz: float = 5.0
    bp_hi_hz: float = 40.0
    c_v: float = 0.0
    horizon: float = 0.0
    horizon_correction_hz: float = 0.0
    po_damping: float = 0.0
    po_energy: float = 1.0

    @classmethod
    def from_scenario(cls, data: dict) -> "CoordinationLaw":
        c = data["controller"]
        if c["kind"] != "coordination":
            raise ValueError(f"controller kind {c['kind']!r}: the analysis models the coordination controller only")
        # T_s as the runner has it: a whole number of plant steps.
        h = data["sim"]["step"]
        ts = round((1.0 / c["rate_hz"]) / h) * h
        return cls(
            model=HydraulicModel.from_scenario(data),
            rho=c["rho"], m_v=c["m_v"], b=c["b"], k_f=c["k_f"], lam=c["lambda"],
            m_p=data["plant"]["m_p"], omega_o=c["observer_bandwidth"], force_weight=c["observer_force_weight"],
            ts=ts, implicit=c["discretisation"] == "implicit", lead=c["lead"], lead_bandwidth=c["lead_bandwidth"],
            resonance_gain=c["resonance_gain"], bp_lo_hz=c["bp_lo_hz"], bp_hi_hz=c["bp_hi_hz"],
            c_v=c["c_v"], horizon=c["horizon"], horizon_correction_hz=c["horizon_correction_hz"], po_damping=c["po_damping"], po_energy=c["po_energy"],
        )

    def with_(self, **kw) -> "CoordinationLaw":
        return replace(self, **kw)

    # ---------------------------------------------------------------- state
    def init(self, x_p: float, f_a: float, f_h: float) -> np.ndarray:
        """State for a tool at rest (Coordination::init, ObserverState::at_rest)."""
        a_known = self.force_weight * (f_h + f_a) / self.m_p
        return np.array([x_p, 0.0, -a_known, a_known, 0.0, 0.0, f_a, 0.0, 0.0, x_p, self.rho * f_h - f_a, 0.0, 0.0, f_a])

    def frozen_at(self, x_p: float, f_a: float) -> Frozen:
        m = self.model
        k = max(m.stiffness(f_a, x_p), 1.0)
        c_g = m.gamma_q(True, f_a) / m.gamma_1(True, f_a, x_p)
        return Frozen(k, c_g)

    # --------------------------------------------------------------- update
    def update(self, st: np.ndarray, x_p: float, f_a: float, f_h: float, dt: float | None = None, frozen: Frozen | None = None):
        """One control period. Returns (new state, out) with out a dict of
        u (nonlinear mode) or cmd [m/s] (frozen mode), v_v, v_hat, f_d."""
        ts = self.ts if dt is None else dt
        x, v, bias, a_known, v_v_old, lead_acc, bp_low, bp_out, e_port, po_x, po_f_old, delta, xdot_i_old, f_a_old = st
        # estimator.rs: predict with the known and bias accelerations, correct from the encoder
        a = a_known + bias
        x_pred = x + ts * v + 0.5 * ts * ts * a
        v_pred = v + ts * a
        p = math.exp(-self.omega_o * ts)
        q = 1.0 - p
        alpha, beta, gamma = 1.0 - p**3, 1.5 * q * q * (1.0 + p), q**3
        e = x_p - x_pred
        x = x_pred + alpha * e
        v = v_pred + beta * e / ts
        bias = bias + gamma * e / (ts * ts)
        a_known = self.force_weight * (f_h + f_a) / self.m_p
        v_hat = v

        f_d = self.rho * f_h
        m = self.model
        if frozen is None:
            k = max(m.stiffness(f_a, x_p), 1.0)
            gq_pos = m.gamma_q(True, f_a)
            c_g = 1.0 / (m.gamma_1(True, f_a, x_p) / gq_pos)
        else:
            k, c_g = frozen.k, frozen.c_g
        # passivity observer/controller: E_port = ∫(ρF_h − F_a) dx_p
        po_f = f_d - f_a
        e_port = e_port + 0.5 * (po_f + po_f_old) * (x_p - po_x)
        c_v = self.c_v
        if frozen is not None:
            c_v += self.po_damping  # frozen: fully on (module docstring)
        elif self.po_damping > 0.0:
            c_v += self.po_damping * min(max((self.po_energy - e_port) / self.po_energy, 0.0), 1.0)
        kk = self.k_f / k
        c1 = c_g - self.lam + kk * self.b
        c0 = self.lam * v_hat - kk * (f_a - f_d + self.b * v_hat)
        if self.horizon_correction_hz > 0.0:
            # prediction bias correction (coordination.rs, horizon_correction_hz)
            a_c = _lp_gain_hz(self.horizon_correction_hz, ts)
            k_delta_raw = (f_a - f_a_old) / ts + k * ((x_p - po_x) / ts - xdot_i_old)
            k_delta = k * delta + a_c * (k_delta_raw - k * delta)
            delta = k_delta / k
        if self.implicit:
            tp = self.horizon if self.horizon > 0.0 else ts
            v_v = (self.m_v * v_v_old + ts * (f_d - f_a) - k * ts * tp * (c0 + delta - v_hat)) / (self.m_v + ts * c_v + k * ts * tp * c1)
        else:
            v_v = (self.m_v * v_v_old + ts * (f_d - f_a)) / (self.m_v + ts * c_v)
        if frozen is None:
            gq_neg = m.gamma_q(False, f_a)
            v_v = min(max(v_v, -gq_neg / c_g), gq_pos / c_g)
        xdot_i = c0 + c1 * v_v
        a_v = (v_v - v_v_old) / ts
        a_p = a_known + bias
        xddot_i = (c_g - self.lam) * a_v + self.lam * a_p
        if self.lead_bandwidth > 0.0:
            lead_acc = lead_acc + (1.0 - math.exp(-self.lead_bandwidth * ts)) * (xddot_i - lead_acc)
        else:
            lead_acc = xddot_i
        cmd = xdot_i + self.lead * lead_acc
        if self.resonance_gain != 0.0:
            a_lo = _lp_gain_hz(self.bp_lo_hz, ts)
            a_hi = _lp_gain_hz(self.bp_hi_hz, ts)
            bp_low = bp_low + a_lo * (f_a - bp_low)
            bp_out = bp_out + a_hi * ((f_a - bp_low) - bp_out)
            cmd += self.resonance_gain / k * bp_out
        out = {"v_v": v_v, "v_hat": v_hat, "f_d": f_d}
        if frozen is None:
            gq = gq_pos if cmd >= 0.0 else gq_neg
            out["u"] = min(max(cmd / gq, -1.0), 1.0)
        else:
            out["cmd"] = cmd
        return np.array([x, v, bias, a_known, v_v, lead_acc, bp_low, bp_out, e_port, x_p, po_f, delta, xdot_i, f_a]), out

    def used_states(self) -> list[int]:
        """Indices of the states that exist for these gains: the band-pass
        states are frozen (never updated) when the resonance damping is off,
        so they would show as spurious eigenvalues at z = 1; the lead filter
        state is dead when there is no lead."""
        idx = [0, 1, 2, 3, 4]
        if self.lead != 0.0 and self.lead_bandwidth > 0.0:
            idx.append(5)
        if self.resonance_gain != 0.0:
            idx += [6, 7]
        if self.horizon_correction_hz > 0.0 and self.implicit:
            idx += [9, 11, 12, 13]
        return idx

    def linear(self, frozen: Frozen):
        """(A_c, B_c, C_c, D_c, names) of the frozen update over the used
        states: ξ⁺ = A_c ξ + B_c y, ẋ_I,cmd = C_c ξ + D_c y, with
        y = [x_p, F_a, F_h] deviations from the operating point."""
        idx = self.used_states()
        n = len(idx)
        ac = np.zeros((n, n))
        bc = np.zeros((n, 3))
        cc = np.zeros((1, n))
        dc = np.zeros((1, 3))
        for col, i in enumerate(idx):
            e = np.zeros(NC)
            e[i] = 1.0
            s, o = self.update(e, 0.0, 0.0, 0.0, frozen=frozen)
            ac[:, col], cc[0, col] = s[idx], o["cmd"]
        for j in range(3):
            y = np.zeros(3)
            y[j] = 1.0
            s, o = self.update(np.zeros(NC), *y, frozen=frozen)
            bc[:, j], dc[0, j] = s[idx], o["cmd"]
        return ac, bc, cc, dc, [STATE_NAMES[i] for i in idx]
