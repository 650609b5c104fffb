"""The open-loop hydraulic reference rig (case A) in plain numpy/Python, for
the speed comparison of ``make bench``.

Same plant, input and integrator as the Rust code it is compared with:
``crates/fluidamp-sim/src/plant/hydraulic.rs`` (chamber pressures, the
orifice law of ``plant/valve/``, 4-way valve, ideal spool), ``src/reference.rs`` (case
A's u(t) and f_ext(t), events picked by the middle of the step) and RK4 of
``src/integrate.rs``. Written the way a numpy user would write it: the state
is an ndarray, the right-hand side returns one. ``python_floats`` is the
same thing on plain floats (no numpy), usually faster for a 6-state system.
SI units throughout.
"""

from __future__ import annotations

import math
import time

import numpy as np

A1, A2 = 4.91e-4, 3.78e-4
L10 = L20 = 0.12
BETA = 1.0e9
P_S, P_T = 6.895e6, 0.0
K_V = 8.9e-8
DP_REG = 1.0e3
P_CAV = -0.95e5
M, C = 20.0, 50.0
P1_0 = 2.9e6
P2_0 = P1_0 * A1 / A2


def u_of(t: float, t_event: float) -> float:
    if t_event < 0.1:
        return 0.0
    if t_event < 0.6:
        return 0.2
    return 0.3 * math.sin(2.0 * math.pi * 2.0 * (t - 0.6))


def f_ext_of(t_event: float) -> float:
    return 0.0 if t_event < 1.0 else -300.0


def orifice(k: float, dp: float) -> float:
    a = abs(dp)
    if a >= DP_REG:
        return math.copysign(k * math.sqrt(a), dp)
    x = dp / DP_REG
    return k * math.sqrt(DP_REG) * x * (5.0 - x * x) * 0.25


def four_way(s: float, p1: float, p2: float) -> tuple[float, float]:
    if s >= 0.0:
        k = K_V * s
        return orifice(k, P_S - p1), -orifice(k, p2 - P_T)
    k = -K_V * s
    return -orifice(k, p1 - P_T), orifice(k, P_S - p2)


def rhs_numpy(t: float, x: np.ndarray, t_event: float) -> np.ndarray:
    """dx/dt for x = [x_p, v_p, p1, p2, spool, spool rate] (ideal spool)."""
    x_p, v_p, p1, p2 = x[0], x[1], x[2], x[3]
    u = u_of(t, t_event)
    q1, q2 = four_way(u, p1, p2)
    v1 = A1 * max(L10 + x_p, 0.01 * L10)
    v2 = A2 * max(L20 - x_p, 0.01 * L20)
    dp1 = BETA / v1 * (q1 - A1 * v_p)
    dp2 = BETA / v2 * (q2 + A2 * v_p)
    if p1 <= P_CAV and dp1 < 0.0:
        dp1 = 0.0
    if p2 <= P_CAV and dp2 < 0.0:
        dp2 = 0.0
    f_a = p1 * A1 - p2 * A2
    return np.array([v_p, (f_a + f_ext_of(t_event) - C * v_p) / M, dp1, dp2, 0.0, 0.0])


def simulate_numpy(n_steps: int, h: float) -> np.ndarray:
    x = np.array([0.0, 0.0, P1_0, P2_0, 0.0, 0.0])
    for k in range(n_steps):
        t = k * h
        te = t + 0.5 * h
        k1 = rhs_numpy(t, x, te)
        k2 = rhs_numpy(t + 0.5 * h, x + 0.5 * h * k1, te)
        k3 = rhs_numpy(t + 0.5 * h, x + 0.5 * h * k2, te)
        k4 = rhs_numpy(t + h, x + h * k3, te)
        x = x + h / 6.0 * (k1 + 2.0 * k2 + 2.0 * k3 + k4)
        x[2] = max(x[2], P_CAV)
        x[3] = max(x[3], P_CAV)
    return x


def rhs_floats(t: float, x: tuple, t_event: float) -> tuple:
    x_p, v_p, p1, p2 = x
    u = u_of(t, t_event)
    q1, q2 = four_way(u, p1, p2)
    v1 = A1 * max(L10 + x_p, 0.01 * L10)
    v2 = A2 * max(L20 - x_p, 0.01 * L20)
    dp1 = BETA / v1 * (q1 - A1 * v_p)
    dp2 = BETA / v2 * (q2 + A2 * v_p)
    if p1 <= P_CAV and dp1 < 0.0:
        dp1 = 0.0
    if p2 <= P_CAV and dp2 < 0.0:
        dp2 = 0.0
    f_a = p1 * A1 - p2 * A2
    return (v_p, (f_a + f_ext_of(t_event) - C * v_p) / M, dp1, dp2)


def simulate_floats(n_steps: int, h: float) -> tuple:
    x = (0.0, 0.0, P1_0, P2_0)
    hh = 0.5 * h
    for k in range(n_steps):
        t = k * h
        te = t + hh
        k1 = rhs_floats(t, x, te)
        k2 = rhs_floats(t + hh, tuple(a + hh * b for a, b in zip(x, k1)), te)
        k3 = rhs_floats(t + hh, tuple(a + hh * b for a, b in zip(x, k2)), te)
        k4 = rhs_floats(t + h, tuple(a + h * b for a, b in zip(x, k3)), te)
        x = tuple(a + h / 6.0 * (b + 2.0 * c + 2.0 * d + e) for a, b, c, d, e in zip(x, k1, k2, k3, k4))
        x = (x[0], x[1], max(x[2], P_CAV), max(x[3], P_CAV))
    return x


def time_median(fn, repeats: int) -> tuple[float, object]:
    times, out = [], None
    for _ in range(repeats):
        t0 = time.perf_counter()
        out = fn()
        times.append(time.perf_counter() - t0)
    return float(np.median(times)), out


if __name__ == "__main__":
    n, h = 20_000, 1e-5
    t, x = time_median(lambda: simulate_numpy(n, h), 3)
    print(f"numpy: {t / n * 1e9:.0f} ns/step, x_end = {x[:4]}")
    t, x = time_median(lambda: simulate_floats(n, h), 3)
    print(f"floats: {t / n * 1e9:.0f} ns/step, x_end = {x}")
