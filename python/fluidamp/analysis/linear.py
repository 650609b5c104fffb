"""Linearised closed loop of a scenario about an operating point.

Plant (continuous time, deviations from the operating point):

    (M_p + m_pl) v̇_p = F_h + F_a + F_env − c v_p − k_w x_p − b_w v_p
    Ḟ_a = g_u s − K v_p                      (fluid spring, eq. 5-8, 9)
    s̈ = ω_s²(u − s) − 2ζ_s ω_s ṡ             (spool; s = u for an ideal spool)

with K the fluid-spring stiffness and g_u the valve's force-rate gain per
unit spool opening at the operating point (K·γ_q for the controller's own
model, the orifice linearisation at the operating chamber pressures for the
truth plant), c the viscous friction, k_w, b_w a wall's contact stiffness
and damping when in contact, and F_h either an input (``human="force"``) or
the arm impedance F_h = k_h(x_h − x_p) + b_h(v_h − v_p) with the intended
motion (x_h, v_h) as input. F_env is an extra external force on the tool
(the ledger's F_env also counts friction, walls and payloads; the port
analysis can move those out of the plant with ``environment="bare"``).

Controller: the frozen Jacobian of the Rust update (law.py), sampled every
T_s = N h, its command applied d = sensors.loop_delay/h plant ticks after
the sample and held (ZOH), exactly as the runner orders it
(docs/conventions.md). Exogenous inputs are held over each period.

Coulomb friction is left out by default: it is a memoryless passive
nonlinearity (sector [0, ∞)), and its tanh slope at v = 0 (coulomb /
coulomb_velocity = 2·10⁴ N·s/m on the reference rig) would be a damper that
only exists within ±1 mm/s and would hide every instability of a moving tool.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from functools import cached_property

import numpy as np
import scipy.linalg
from fluidamp.analysis.law import CoordinationLaw, Frozen, HydraulicModel

P_ATM = 101_325.0


@dataclass(frozen=True)
class OperatingPoint:
    """A static equilibrium of the closed loop (SI, absolute values).

    At rest the virtual mass is at rest and the shape law's error is zero,
    so F_a = F_d = ρ F_h and (1 + ρ) F_h + F_env = 0.
    """

    x_p: float
    f_h: float
    f_a: float
    x_h: float
    m_payload: float
    walls: tuple  # indices of the walls in contact
    p1: float
    p2: float


def _motion_at(m: dict, t: float) -> tuple[float, float]:
    """human.rs Motion::at."""
    x, v = m["offset"], 0.0
    if m["ramp_delta"] != 0.0 and t > m["ramp_start"]:
        span = max(m["ramp_end"] - m["ramp_start"], 1e-12)
        if t >= m["ramp_end"]:
            x += m["ramp_delta"]
        else:
            x += m["ramp_delta"] * (t - m["ramp_start"]) / span
            v += m["ramp_delta"] / span
    if m["amplitude"] != 0.0 and t >= m["sine_start"]:
        w = 2 * math.pi * m["frequency_hz"]
        ph = w * (t - m["sine_start"])
        x += m["amplitude"] * math.sin(ph)
        v += m["amplitude"] * w * math.cos(ph)
    return x, v


def _wall_force(w: dict, x: float) -> float:
    side = 1.0 if w["side"] == "above" else -1.0
    pen = side * (x - w["position"])
    return -side * w["stiffness"] * pen if pen > 0 else 0.0


def operating_point(data: dict, *, contact: bool = False, payload: bool | float = False, x_h: float | None = None) -> OperatingPoint:
    """The equilibrium the linearisation is taken about.

    Free (``contact=False``): the tool at rest at ``plant.x0``, where the run
    starts. In contact: the equilibrium with the operator's intended
    position at ``x_h`` (default: the motion's offset plus its ramp, i.e.
    where the hand pushes on average), which must put the tool into a wall.
    ``payload``: True adds every payload's mass, or a mass in kg.
    """
    p = data["plant"]
    rho = data["controller"]["rho"]
    g = p["gravity"]
    if payload is True:
        m_pl = sum(pl["mass"] for pl in data.get("payload", []))
    else:
        m_pl = float(payload or 0.0)
    walls = data.get("wall", [])
    x0 = p["x0"]

    def f_static(x):
        return -(p["m_p"] + m_pl) * g + sum(_wall_force(w, x) for w in walls)

    hum = data["human"]
    if not contact:
        x_op = x0
        f_h = -f_static(x0) / (1.0 + rho)
        xh = _motion_at(hum["motion"], 0.0)[0] if hum["kind"] == "impedance" else float("nan")
        in_contact = ()
    else:
        if not walls:
            raise ValueError(f"{data['name']}: contact=True but the scenario has no wall")
        if hum["kind"] != "impedance":
            raise ValueError("contact=True needs an impedance operator to hold the tool against the wall")
        k_h, b_h, m = hum["stiffness"], hum["damping"], hum["motion"]
        # The runner's preload: at rest at x0 at t = 0 with F_a = ρ F_h.
        xh0, vh0 = _motion_at(m, 0.0)
        preload = -f_static(x0) / (1.0 + rho) - k_h * (xh0 - x0) - b_h * vh0
        xh = m["offset"] + m["ramp_delta"] if x_h is None else x_h
        # (1+ρ)(preload + k_h(x_h − x)) + F_static(x) = 0 is monotone in x: bisect.
        def res(x):
            return (1.0 + rho) * (preload + k_h * (xh - x)) + f_static(x)

        half = p["cylinder"]["stroke"] / 2
        lo, hi = -half, half
        if res(lo) * res(hi) > 0:
            raise ValueError("no static equilibrium inside the stroke for this intended position")
        for _ in range(200):
            mid = 0.5 * (lo + hi)
            if res(lo) * res(mid) <= 0:
                hi = mid
            else:
                lo = mid
        x_op = 0.5 * (lo + hi)
        in_contact = tuple(i for i, w in enumerate(walls) if _wall_force(w, x_op) != 0.0)
        if not in_contact:
            raise ValueError(f"intended position x_h = {xh:g} m does not push the tool into a wall")
        f_h = preload + k_h * (xh - x_op)
    f_a = rho * f_h
    # Truth-plant chamber pressures where the run starts (runner.rs equilibrium):
    # p2 = p2_init and p1 from F_a. Only the valve's linearised gain needs them.
    c, v = p["cylinder"], p["valve"]
    p2 = v["p2_init"]
    p1 = (f_a + p2 * c["a2"]) / c["a1"]
    return OperatingPoint(x_p=x_op, f_h=f_h, f_a=f_a, x_h=xh, m_payload=m_pl, walls=in_contact, p1=p1, p2=p2)


# ----------------------------------------------------------------------- plant
@dataclass
class Plant:
    """Continuous-time linear plant: ẋ = A x + B [u; w], y = C x + D [u; w]."""

    a: np.ndarray
    b: np.ndarray
    c: np.ndarray
    d: np.ndarray
    states: list
    inputs: list  # "u" first, then the exogenous inputs
    outputs: list
    gamma_ref: float  # [m/s per unit u]: controller command u = ẋ_I,cmd / gamma_ref

    def rows(self, names):
        return [self.outputs.index(n) for n in names]


def _beta_eff(beta, air, p):
    if air == 0.0:
        return beta
    p_abs = max(p + P_ATM, 1e3)
    return beta / (1.0 + air * beta * P_ATM / (p_abs * p_abs))


def plant_model(data: dict, op: OperatingPoint, *, human: str = "scenario", environment: str = "scenario",
                coulomb: str = "omit", valve_gain: str | float = "model") -> Plant:
    """The continuous-time plant linearised at ``op``.

    human: "scenario" (the file's operator), "force" (a force source F_h
    as input: the human port). environment: "scenario" keeps viscous
    friction, payload mass and walls in contact in the plant; "bare" leaves
    only the tool's own mass (what the ledger's supply rate sees as the
    tool). coulomb: "omit" or "slope" (tanh slope at v = 0).

    valve_gain: "model" (default) takes the truth valve's gain equal to the
    controller's γ_q: that is the gain at load-matched chamber pressures
    (Q1/A1 = −Q2/A2, the assumption behind eq. 10), which the truth plant's
    pressure-sum mode settles to whenever the tool moves. "mean", "pos",
    "neg" use the orifice linearisation at the run's initial pressures
    (p2 = p2_init), averaged over or per flow direction — 2-3 % above γ_q on
    the reference rig, a transient the sum mode removes; a number sets the
    ratio to γ_q directly.
    """
    p = data["plant"]
    cyl, fl, vl = p["cylinder"], p["fluid"], p["valve"]
    model = HydraulicModel.from_scenario(data)
    x = op.x_p
    bare = environment == "bare"
    if environment not in ("scenario", "bare"):
        raise ValueError(f"environment {environment!r}: 'scenario' or 'bare'")

    # Fluid spring and valve gain.
    gq_pos, gq_neg = model.gamma_q(True, op.f_a), model.gamma_q(False, op.f_a)
    gamma_ref = gq_pos
    if p["kind"] == "hydraulic_ideal":
        # F_a = K(x_I)(x_I − x_p): Ḟ_a = (K + K'Δ) ẋ_I − K v_p, ẋ_I = γ_q(sgn u) u.
        x_i = model.x_i_from(op.f_a, x)
        k_spring = model.stiffness_at(x_i)
        dk = model.dstiffness_dx(x_i) * (x_i - x)
        g_pos, g_neg = (k_spring + dk) * gq_pos, (k_spring + dk) * gq_neg
    elif p["kind"] == "hydraulic":
        v1 = cyl["a1"] * (cyl["l10"] + x)
        v2 = cyl["a2"] * (cyl["l20"] - x)
        b1 = _beta_eff(fl["beta"], fl["air_fraction"], op.p1)
        b2 = _beta_eff(fl["beta"], fl["air_fraction"], op.p2)
        k_spring = b1 * cyl["a1"] ** 2 / v1 + b2 * cyl["a2"] ** 2 / v2
        ps, pt, kv = vl["p_s"], vl["p_t"], vl["k_v"]
        # ∂Ḟ_a/∂s of the orifice flows (valve.rs four_way), per flow direction
        g_pos = kv * (b1 * cyl["a1"] / v1 * math.sqrt(max(ps - op.p1, 0.0)) + b2 * cyl["a2"] / v2 * math.sqrt(max(op.p2 - pt, 0.0)))
        g_neg = kv * (b1 * cyl["a1"] / v1 * math.sqrt(max(op.p1 - pt, 0.0)) + b2 * cyl["a2"] / v2 * math.sqrt(max(ps - op.p2, 0.0)))
    else:
        raise ValueError(f"plant kind {p['kind']!r}: the linearisation covers the hydraulic plants only")
    # The controller divides its speed command by γ_q(sgn cmd), so what the
    # loop sees is the ratio of the plant's gain to the controller's per
    # direction; "mean" averages the two directions of a small oscillation.
    r_pos, r_neg = g_pos / (k_spring * gq_pos), g_neg / (k_spring * gq_neg)
    if valve_gain == "model":
        ratio = 1.0 if p["kind"] == "hydraulic" else 0.5 * (r_pos + r_neg)
    elif valve_gain == "mean":
        ratio = 0.5 * (r_pos + r_neg)
    elif valve_gain == "pos":
        ratio = r_pos
    elif valve_gain == "neg":
        ratio = r_neg
    else:
        ratio = float(valve_gain)
    g_u = ratio * k_spring * gamma_ref

    m_tot = p["m_p"] + (0.0 if bare else op.m_payload)
    c_fr = 0.0 if bare else p["friction"]["viscous"]
    if coulomb == "slope" and not bare:
        c_fr += p["friction"]["coulomb"] / p["friction"]["coulomb_velocity"]
    k_w = b_w = 0.0
    if not bare:
        for i in op.walls:
            k_w += data["wall"][i]["stiffness"]
            b_w += data["wall"][i]["damping"]

    hum = data["human"]
    if human == "scenario":
        human = hum["kind"]
    if human == "impedance":
        if hum["kind"] != "impedance":
            raise ValueError("human='impedance' needs an impedance operator in the scenario")
        k_h, b_h = hum["stiffness"], hum["damping"]
        exo = ["x_h", "v_h", "f_env"]
    elif human == "force":
        k_h = b_h = 0.0
        exo = ["f_h", "f_env"]
    else:
        raise ValueError(f"human {human!r}: 'scenario', 'impedance' or 'force'")

    # the model-consistent plant (plant/ideal.rs) has no spool: ẋ_I = γ_q u
    spool = vl["spool_bandwidth_hz"] > 0.0 and p["kind"] == "hydraulic"
    states = ["x_p", "v_p", "f_a"] + (["s", "s_dot"] if spool else [])
    n = len(states)
    inputs = ["u"] + exo
    a = np.zeros((n, n))
    b = np.zeros((n, len(inputs)))
    a[0, 1] = 1.0
    a[1, 0] = -(k_h + k_w) / m_tot
    a[1, 1] = -(b_h + c_fr + b_w) / m_tot
    a[1, 2] = 1.0 / m_tot
    a[2, 1] = -k_spring
    ie = inputs.index("f_env")
    b[1, ie] = 1.0 / m_tot
    if human == "impedance":
        b[1, inputs.index("x_h")] = k_h / m_tot
        b[1, inputs.index("v_h")] = b_h / m_tot
    else:
        b[1, inputs.index("f_h")] = 1.0 / m_tot
    if spool:
        w = 2 * math.pi * vl["spool_bandwidth_hz"]
        z = vl["spool_damping"]
        a[2, 3] = g_u
        a[3, 4] = 1.0
        a[4, 3] = -w * w
        a[4, 4] = -2 * z * w
        b[4, 0] = w * w
    else:
        b[2, 0] = g_u

    outputs = ["x_p", "v_p", "f_a", "f_h"]
    c = np.zeros((4, n))
    d = np.zeros((4, len(inputs)))
    c[0, 0] = c[1, 1] = c[2, 2] = 1.0
    if human == "impedance":
        c[3, 0], c[3, 1] = -k_h, -b_h
        d[3, inputs.index("x_h")] = k_h
        d[3, inputs.index("v_h")] = b_h
    else:
        d[3, inputs.index("f_h")] = 1.0
    return Plant(a, b, c, d, states, inputs, outputs, gamma_ref)


# ------------------------------------------------------------- discretisation
_PADE13 = (64764752532480000.0, 32382376266240000.0, 7771770303897600.0, 1187353796428800.0, 129060195264000.0,
           10559470521600.0, 670442572800.0, 33522128640.0, 1323241920.0, 40840800.0, 960960.0, 16380.0, 182.0, 1.0)


def expm(a: np.ndarray) -> np.ndarray:
    """Matrix exponential by scaling and squaring with the [13/13] Padé
    approximant (Higham 2005). scipy.linalg.expm gives the same to
    rounding (tested) but takes ~20 ms on these small, stiff matrices
    (‖A T‖ ≈ 7·10³ from the fluid spring), which the stability maps call
    thousands of times; this takes ~0.1 ms."""
    b = _PADE13
    nrm = np.linalg.norm(a, 1)
    s = max(0, int(math.ceil(math.log2(nrm / 5.371920351148152)))) if nrm > 0 else 0
    a = a / 2.0**s
    eye = np.eye(a.shape[0])
    a2 = a @ a
    a4 = a2 @ a2
    a6 = a4 @ a2
    u = a @ (a6 @ (b[13] * a6 + b[11] * a4 + b[9] * a2) + b[7] * a6 + b[5] * a4 + b[3] * a2 + b[1] * eye)
    v = a6 @ (b[12] * a6 + b[10] * a4 + b[8] * a2) + b[6] * a6 + b[4] * a4 + b[2] * a2 + b[0] * eye
    r = np.linalg.solve(v - u, v + u)
    for _ in range(s):
        r = r @ r
    return r


def _zoh(a: np.ndarray, b: np.ndarray, tau: float) -> tuple[np.ndarray, np.ndarray]:
    """(e^{Aτ}, ∫₀^τ e^{Aσ} dσ B) from one block exponential (Van Loan)."""
    n, m = b.shape
    blk = np.zeros((n + m, n + m))
    blk[:n, :n] = a * tau
    blk[:n, n:] = b * tau
    # diagonal balancing first (metres against 7·10⁶ N/m): exact similarity, better rounding
    bal, (d, _) = scipy.linalg.matrix_balance(blk, permute=False, separate=True)
    e = d[:, None] * expm(bal) / d[None, :]
    return e[:n, :n], e[:n, n:]


@dataclass
class Discrete:
    """Discrete closed loop X⁺ = A X + B w, z = C X + D w."""

    a: np.ndarray
    b: np.ndarray
    c: np.ndarray
    d: np.ndarray
    states: list
    inputs: list
    outputs: list
    ts: float


def close_loop_discrete(pl: Plant, ctrl, n_ticks: int, h: float, delay_ticks: int, *, measurement_inputs: bool = False) -> Discrete:
    """Samples ``pl`` every T = N h with the controller ``ctrl`` =
    (A_c, B_c, C_c, D_c, names) [speed command, m/s] and a loop delay of
    ``delay_ticks`` plant steps: the command computed at t_k is applied
    from t_k + d h and held until the next one is applied (runner.rs).

    With d = mN + r (0 ≤ r < N), on [t_k, t_k + r h) the command of period
    k − m − 1 acts and on [t_k + r h, t_{k+1}) that of period k − m: the
    delay line keeps the last m (+1 if r > 0) commands.

    ``measurement_inputs`` adds inputs n_x_p, n_f_a, n_f_h added to the
    sampled measurements (sensor errors, or the sampled part of a
    continuous excitation in :func:`sampled_data_response`).
    """
    ac, bc, cc, dc, cnames = ctrl
    t = n_ticks * h
    m, r = divmod(delay_ticks, n_ticks)
    n_del = m + (1 if r > 0 else 0)
    npl, nc = pl.a.shape[0], ac.shape[0]
    bu = pl.b[:, :1] / pl.gamma_ref  # plant input: speed command [m/s] → u
    bw = pl.b[:, 1:]
    meas = pl.rows(["x_p", "f_a", "f_h"])
    cm, dmw = pl.c[meas], pl.d[meas][:, 1:]
    in_names = list(pl.inputs[1:])
    if measurement_inputs:
        bw = np.hstack([bw, np.zeros((npl, 3))])
        dmw = np.hstack([dmw, np.eye(3)])
        in_names += ["n_x_p", "n_f_a", "n_f_h"]
    nw = bw.shape[1]
    phi, _ = _zoh(pl.a, bu, t)
    # input during the first r h of the period, propagated to the period's end
    phi_r, g_r = _zoh(pl.a, bu, r * h)
    phi_rest, g_new = _zoh(pl.a, bu, t - r * h)
    g_old = phi_rest @ g_r
    _, g_w = _zoh(pl.a, bw, t)

    n = npl + nc + n_del
    A = np.zeros((n, n))
    B = np.zeros((n, nw))
    # command of this period: c_k = C_c ξ + D_c (C_m x + D_mw w)
    cx = np.zeros((1, n))
    cx[0, :npl] = dc @ cm
    cx[0, npl:npl + nc] = cc
    cw = dc @ dmw
    iq = npl + nc  # first delay state: c_{k−1}

    def applied(j):
        """Row vector and w-coefficient of the command of period k − j."""
        if j == 0:
            return cx, cw
        v = np.zeros((1, n))
        v[0, iq + j - 1] = 1.0
        return v, np.zeros((1, nw))

    unx, unw = applied(m)
    A[:npl, :npl] = phi
    A[:npl] += g_new @ unx
    B[:npl] = g_w + g_new @ unw
    if r > 0:
        uox, uow = applied(m + 1)
        A[:npl] += g_old @ uox
        B[:npl] += g_old @ uow
    A[npl:npl + nc, :npl] = bc @ cm
    A[npl:npl + nc, npl:npl + nc] = ac
    B[npl:npl + nc] = bc @ dmw
    if n_del:
        A[iq] = cx[0]
        B[iq] = cw[0]
        for j in range(1, n_del):
            A[iq + j, iq + j - 1] = 1.0

    # Outputs at t_k, plus the energy-consistent average velocity over the
    # hold (x_p(t_{k+1}) − x_p(t_k))/T: for a force held over the period,
    # ∫ F v dt = F · T · v̄ exactly, so passivity in discrete time with v̄ is
    # passivity of the sampled-data loop for held forces.
    zc = np.zeros((len(pl.outputs), n))
    zc[:, :npl] = pl.c
    zd = np.hstack([pl.d[:, 1:], np.zeros((len(pl.outputs), nw - (pl.d.shape[1] - 1)))])
    ix = pl.outputs.index("x_p")
    vbar_c = (A[ix] - np.eye(n)[ix]) / t
    vbar_d = B[ix] / t
    C = np.vstack([zc, vbar_c[None, :], cx / pl.gamma_ref])
    D = np.vstack([zd, vbar_d[None, :], cw / pl.gamma_ref])
    states = list(pl.states) + [f"ctrl_{s}" for s in cnames] + [f"u_del{j + 1}" for j in range(n_del)]
    outputs = list(pl.outputs) + ["v_p_avg", "u"]
    return Discrete(A, B, C, D, states, in_names, outputs, t)


def sampled_data_response(pl: Plant, ctrl, n_ticks: int, h: float, delay_ticks: int, inp: str, out: str, freqs) -> np.ndarray:
    """Fundamental-harmonic response of the sampled-data loop to a
    continuous sinusoid e^{jωt} on plant input ``inp``, at plant output
    ``out`` (continuous), for each frequency in ``freqs`` [Hz].

    With the loop in steady state, the plant's forced response
    (jωI − A)⁻¹B e^{jωt} is sampled by the sensors as Ŷ e^{jωkT}; the
    sampled loop answers with commands Û e^{jωkT}, whose held, delayed
    staircase has the fundamental Û e^{−jωdh}(1 − e^{−jωT})/(jωT). Only the
    fundamental of the output carries mean power against a sinusoidal
    input, so Re of this response is the sign of the mean power the port
    takes in: the exact positive-realness test for a continuous force,
    where the held-force discrete model is an approximation that is good
    well below Nyquist.
    """
    d = close_loop_discrete(pl, ctrl, n_ticks, h, delay_ticks, measurement_inputs=True)
    t = n_ticks * h
    ni = [d.inputs.index(k) for k in ("n_x_p", "n_f_a", "n_f_h")]
    iu = d.outputs.index("u")
    bn, dn = d.b[:, ni], d.d[iu, ni] * pl.gamma_ref  # command [m/s] per measurement disturbance
    cu = d.c[iu] * pl.gamma_ref
    meas = pl.rows(["x_p", "f_a", "f_h"])
    j_in = pl.inputs.index(inp)
    o = pl.outputs.index(out)
    bu = pl.b[:, 0] / pl.gamma_ref
    n = pl.a.shape[0]
    nd = d.a.shape[0]
    res = np.empty(len(freqs), dtype=complex)
    for i, f in enumerate(freqs):
        w = 2 * np.pi * f
        xf = np.linalg.solve(1j * w * np.eye(n) - pl.a, pl.b[:, j_in])
        yf = pl.c[meas] @ xf + pl.d[meas, j_in]
        z = np.exp(1j * w * t)
        uhat = cu @ np.linalg.solve(z * np.eye(nd) - d.a, bn @ yf) + dn @ yf
        hold = np.exp(-1j * w * delay_ticks * h) * (1 - np.exp(-1j * w * t)) / (1j * w * t)
        xu = np.linalg.solve(1j * w * np.eye(n) - pl.a, bu) * uhat * hold
        res[i] = pl.c[o] @ (xf + xu) + pl.d[o, j_in]
    return res


# ------------------------------------------------------- continuous controller
def controller_ct(law: CoordinationLaw, frozen: Frozen):
    """The law's continuous-time limit (T_s → 0): observer with a triple
    error pole at −ω_o, M_v v̇_v = F_d − F_a − c_v v_v (the implicit
    update's K T_s T_p terms vanish), first-order lead and band-pass
    filters. (A, B, C, D, names), inputs y = [x_p, F_a, F_h], output ẋ_I,cmd."""
    w = law.omega_o
    k, c_g, lam, rho = frozen.k, frozen.c_g, law.lam, law.rho
    kk = law.k_f / k
    names = ["obs_x", "obs_v", "obs_bias", "v_v"]
    use_lead = law.lead != 0.0 and law.lead_bandwidth > 0.0
    if use_lead:
        names.append("lead_acc")
    if law.resonance_gain != 0.0:
        names += ["bp_low", "bp_out"]
    n = len(names)
    ix = {s: i for i, s in enumerate(names)}
    A = np.zeros((n, n))
    B = np.zeros((n, 3))
    C = np.zeros((1, n))
    D = np.zeros((1, 3))
    aw = law.force_weight / law.m_p  # a_known = aw (F_h + F_a)
    # observer: e = x_p − x̂
    A[0, 0], A[0, 1], B[0, 0] = -3 * w, 1.0, 3 * w
    A[1, 0], A[1, 2], B[1, 0] = -3 * w * w, 1.0, 3 * w * w
    B[1, 1] += aw
    B[1, 2] += aw
    A[2, 0], B[2, 0] = -w**3, w**3
    # virtual mass
    iv = ix["v_v"]
    A[iv, iv] = -law.c_v / law.m_v
    B[iv, 1] = -1.0 / law.m_v
    B[iv, 2] = rho / law.m_v
    # command
    C[0, iv] = c_g - lam + kk * law.b
    C[0, 1] = lam - kk * law.b
    D[0, 1] = -kk
    D[0, 2] = kk * rho
    # lead: ẍ_I = (c_g − λ) v̇_v + λ (a_known + bias)
    xdd_x = (c_g - lam) * A[iv] + lam * np.eye(n)[ix["obs_bias"]]
    xdd_y = (c_g - lam) * B[iv] + lam * np.array([0.0, aw, aw])
    if law.lead != 0.0:
        if use_lead:
            il = ix["lead_acc"]
            A[il] = law.lead_bandwidth * xdd_x
            A[il, il] -= law.lead_bandwidth
            B[il] = law.lead_bandwidth * xdd_y
            C[0, il] += law.lead
        else:
            C[0] += law.lead * xdd_x
            D[0] += law.lead * xdd_y
    if law.resonance_gain != 0.0:
        lo, hi = 2 * math.pi * law.bp_lo_hz, 2 * math.pi * law.bp_hi_hz
        i1, i2 = ix["bp_low"], ix["bp_out"]
        A[i1, i1], B[i1, 1] = -lo, lo
        A[i2, i1], A[i2, i2], B[i2, 1] = -hi, -hi, hi
        C[0, i2] += law.resonance_gain / k
    return A, B, C, D, names


def close_loop_continuous(pl: Plant, ctrl) -> tuple:
    """Continuous closed loop of ``pl`` with a continuous controller (no delay)."""
    ac, bc, cc, dc, cnames = ctrl
    npl, nc = pl.a.shape[0], ac.shape[0]
    bu = pl.b[:, :1] / pl.gamma_ref
    bw = pl.b[:, 1:]
    meas = pl.rows(["x_p", "f_a", "f_h"])
    cm, dmw = pl.c[meas], pl.d[meas][:, 1:]
    n = npl + nc
    A = np.zeros((n, n))
    B = np.zeros((n, bw.shape[1]))
    cx = np.hstack([dc @ cm, cc])
    cw = dc @ dmw
    A[:npl, :npl] = pl.a
    A[:npl] += bu @ cx
    B[:npl] = bw + bu @ cw
    A[npl:, :npl] = bc @ cm
    A[npl:, npl:] = ac
    B[npl:] = bc @ dmw
    C = np.vstack([np.hstack([pl.c, np.zeros((pl.c.shape[0], nc))]), cx / pl.gamma_ref])
    D = np.vstack([pl.d[:, 1:], cw / pl.gamma_ref])
    states = list(pl.states) + [f"ctrl_{s}" for s in cnames]
    return A, B, C, D, states, list(pl.inputs[1:]), list(pl.outputs) + ["u"]


# ------------------------------------------------------------------ the model
@dataclass
class LinearModel:
    """A scenario's closed loop linearised about an operating point.

    ``.dt``: the sampled loop (period T_s, delay, ZOH) as a discrete
    ``control.StateSpace``; ``.ct``: the same plant with the law's
    continuous-time limit; ``.plant_ct``, ``.controller_dt``: the parts.
    Inputs are named ``x_h``, ``v_h``, ``f_env`` (impedance operator) or
    ``f_h``, ``f_env`` (force source); outputs ``v_p``, ``f_a``, ``x_p``,
    ``f_h``, ``u`` and, in discrete time, ``v_p_avg`` (mean velocity over
    the hold, the energy-consistent output for held forces).
    """

    data: dict
    op: OperatingPoint
    law: CoordinationLaw
    frozen: Frozen
    plant: Plant
    n_ticks: int
    h: float
    delay_ticks: int
    options: dict = field(default_factory=dict)

    @property
    def ts(self) -> float:
        return self.n_ticks * self.h

    @cached_property
    def controller(self):
        return self.law.linear(self.frozen)

    @cached_property
    def discrete(self) -> Discrete:
        return close_loop_discrete(self.plant, self.controller, self.n_ticks, self.h, self.delay_ticks)

    @cached_property
    def continuous(self):
        return close_loop_continuous(self.plant, controller_ct(self.law, self.frozen))

    @property
    def dt(self):
        import control

        d = self.discrete
        return control.ss(d.a, d.b, d.c, d.d, self.ts, inputs=d.inputs, outputs=d.outputs, states=d.states,
                          name=f"{self.data['name']}_dt")

    @property
    def ct(self):
        import control

        a, b, c, d, st, ins, outs = self.continuous
        return control.ss(a, b, c, d, inputs=ins, outputs=outs, states=st, name=f"{self.data['name']}_ct")

    @property
    def plant_ct(self):
        import control

        p = self.plant
        return control.ss(p.a, p.b, p.c, p.d, inputs=p.inputs, outputs=p.outputs, states=p.states, name="plant")

    @property
    def controller_dt(self):
        """Inputs [x_p, f_a, f_h] (deviations), output the valve command u."""
        import control

        ac, bc, cc, dc, names = self.controller
        g = self.plant.gamma_ref
        return control.ss(ac, bc, cc / g, dc / g, self.ts, inputs=["x_p", "f_a", "f_h"], outputs=["u"], states=names,
                          name="controller")

    def eigenvalues(self) -> np.ndarray:
        """Eigenvalues of the sampled closed loop (z-plane)."""
        return np.linalg.eigvals(self.discrete.a)

    @property
    def spectral_radius(self) -> float:
        return float(np.max(np.abs(self.eigenvalues())))

    def margins(self) -> dict:
        """Spectral radius, and the least damping ratio and slowest decay
        rate of the closed-loop modes mapped by s = ln(z)/T_s."""
        return mode_margins(self.eigenvalues(), self.ts)


def mode_margins(z: np.ndarray, ts: float) -> dict:
    """Spectral radius and, over the modes mapped to s = ln(z)/T_s, the
    least damping ratio (and its frequency) and the slowest decay rate.
    Deadbeat modes (z = 0: delay line, pure sample delays) have no s
    equivalent and are skipped; modes at z = 1 (a free tool's position, when
    nothing holds it) are integrators, counted apart, not as damping −1."""
    z = np.asarray(z, dtype=complex)
    z = z[np.abs(z) > 1e-12]
    integ = np.abs(z - 1.0) < 1e-9
    s = np.log(z[~integ]) / ts
    zeta = -s.real / np.abs(s)
    i = int(np.argmin(zeta))
    return {
        "spectral_radius": float(np.max(np.abs(z))),
        "min_damping": float(zeta[i]),
        "least_damped_hz": float(abs(s[i].imag) / (2 * math.pi)),
        "min_decay_rate": float(np.min(-s.real)),
        "integrators": int(np.count_nonzero(integ)),
        "stable": bool(np.all(np.abs(z[~integ]) < 1.0)),
    }


def linearise(scenario, *, contact: bool = False, payload: bool | float = False, x_h: float | None = None,
              human: str = "scenario", environment: str = "scenario", coulomb: str = "omit",
              valve_gain: str | float = "model") -> LinearModel:
    """Linearises ``scenario`` (a :class:`fluidamp.Scenario` or its ``.data``).

    >>> lm = fluidamp.analysis.linearise(sc)            # free motion at x0
    >>> lm.dt, lm.ct                                    # control.StateSpace
    >>> lm.margins()["spectral_radius"] < 1

    See :func:`operating_point` and :func:`plant_model` for the options.
    """
    data = scenario.data if hasattr(scenario, "data") else scenario
    law = CoordinationLaw.from_scenario(data)
    op = operating_point(data, contact=contact, payload=payload, x_h=x_h)
    pl = plant_model(data, op, human=human, environment=environment, coulomb=coulomb, valve_gain=valve_gain)
    h = data["sim"]["step"]
    n_ticks = round((1.0 / data["controller"]["rate_hz"]) / h)
    delay = round(data["sensors"]["loop_delay"] / h)
    return LinearModel(data, op, law, law.frozen_at(op.x_p, op.f_a), pl, n_ticks, h, delay,
                       dict(contact=contact, payload=payload, human=human, environment=environment, coulomb=coulomb,
                            valve_gain=valve_gain))
