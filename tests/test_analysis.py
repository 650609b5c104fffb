"""fluidamp.analysis: the linearisation against python-control/scipy and the
simulator, positive realness against control.ispassive, stability
predictions against simulated probes, and the design helper.

Tolerances are stated where they are asserted; the figures behind them are
in docs/analysis.md.
"""

import math

import numpy as np
import pytest

control = pytest.importorskip("control")
pytest.importorskip("cvxopt")

import fluidamp  # noqa: E402
from fluidamp.analysis import linearise  # noqa: E402
from fluidamp.analysis.law import CoordinationLaw  # noqa: E402
from fluidamp.analysis.linear import _zoh, expm  # noqa: E402
from fluidamp.analysis import passivity as pv  # noqa: E402
from fluidamp.analysis import stability as st  # noqa: E402

from conftest import ROOT  # noqa: E402

SC = ROOT / "scenarios"
QUIET = {
    "sensors.x_p.quantum": 0.0,
    "sensors.f_a.noise_std": 0.0,
    "sensors.f_h.noise_std": 0.0,
    "sensors.pressure.noise_std": 0.0,
}


def load(name, **ov):
    sc = fluidamp.load_scenario(SC / f"{name}.toml")
    return sc.with_overrides(ov) if ov else sc


#: The blended reference-rig gains these stability and design tests were
#: measured with (lambda = 0.99, b = 2000 N s/m, k_f = 150 1/s, m_v = 2 kg,
#: one-period horizon, filtered 1 ms lead), every controller gain pinned so
#: the tests check the analysis against known boundaries whatever the
#: shipped file's tuning.
PINNED = {
    "controller.b": 2000.0, "controller.k_f": 150.0, "controller.lambda": 0.99, "controller.m_v": 2.0,
    "controller.observer_bandwidth": 1000.0, "controller.observer_force_weight": 0.3, "controller.horizon": 0.0,
    "controller.lead": 1.0e-3, "controller.lead_bandwidth": 100.0, "controller.c_v": 30.0,
    "controller.po_damping": 0.0, "controller.horizon_correction_hz": 0.0,
}


def load_pinned(**ov):
    return load("hydraulic_free_load", **{**PINNED, **ov})


# --------------------------------------------------------------- the law mirror
@pytest.mark.parametrize(
    "name,ov",
    [
        ("hydraulic_free_load", {"controller.resonance_gain": 50.0}),  # blend, lead + filter, band-pass, c_v, force weight
        ("hydraulic_wall_ideal_valve", {}),  # lambda = 0, no lead
        ("hydraulic_free_load", {"controller.discretisation": "explicit", "controller.lead_bandwidth": 0.0}),
        ("hydraulic_free_load", {"controller.horizon": 2e-3, "sensors.loop_delay": 1.2e-3}),
    ],
)
def test_python_law_replays_the_rust_controller_bit_for_bit(name, ov):
    # Feed the simulator's own samples (noise off, so the trace is what the
    # controller read) through the Python mirror: v_v, v̂_p and the applied
    # command must be the Rust values. The linearisation is taken of this
    # mirror, so this is what "matches the Rust law exactly" rests on.
    sc = load(name, duration=0.4, **{"sim.record_rate_hz": 1e4}, **QUIET, **ov)
    tr = fluidamp.simulate(sc).trace.iloc[:-1]
    law = CoordinationLaw.from_scenario(sc.data)
    n = round(law.ts / sc.data["sim"]["step"])
    d = round(sc.data["sensors"]["loop_delay"] / sc.data["sim"]["step"])
    x, fa, fh = tr.x_p.to_numpy(), tr.f_a.to_numpy(), tr.f_h.to_numpy()
    s = law.init(x[0], fa[0], fh[0])
    worst = 0.0
    for k in range(0, len(tr) - n - d, n):
        s, o = law.update(s, x[k], fa[k], fh[k])
        worst = max(worst, abs(o["v_v"] - tr.v_v[k]), abs(o["v_hat"] - tr.v_p_hat[k]), abs(o["u"] - tr.u[k + d]))
    assert worst <= 1e-12, worst
    assert np.max(np.abs(tr.u)) > 1e-3  # the replay was not trivial


def test_own_expm_matches_scipy():
    import scipy.linalg

    # exp(A T) of the plant is ill-conditioned (cond 5e7: its modes span
    # 1e7 in magnitude), so two correct implementations may differ by
    # ~cond·eps = 1e-8; measured 2e-10 (docs/test_margins.md)
    a = linearise(load("hydraulic_free_load")).plant.a * 1e-3
    e = scipy.linalg.expm(a)
    assert np.max(np.abs(expm(a) - e)) <= 1e-8 * np.max(np.abs(e))


# ------------------------------------------------- against python-control/scipy
def test_open_valve_closed_plant_is_the_mass_spring_damper():
    # With the valve shut the fluid spring K holds the tool: the plant from
    # F_h to x_p must be 1/(M s² + c s + K + k_h) with the arm impedance
    # added (F_h input: k_h = b_h = 0). Compared with python-control's tf
    # and, discretised, with control.c2d and scipy's cont2discrete.
    from scipy.signal import cont2discrete

    sc = load("hydraulic_free_load_ideal_valve", **{"plant.gravity": 0.0})
    lm = linearise(sc, human="force")
    p = lm.plant_ct
    g = p[p.output_labels.index("x_p"), p.input_labels.index("f_h")]
    m, c = sc.data["plant"]["m_p"], sc.data["plant"]["friction"]["viscous"]
    k = lm.plant.a[2, 1] * -1.0  # K at the operating point
    assert k == pytest.approx(7.2417e6, rel=1e-4)
    ref = control.tf([1.0], [m, c, k])
    w = np.logspace(0, 4, 50)
    np.testing.assert_allclose(g(1j * w), ref(1j * w), rtol=1e-10)
    # poles: the mass-spring-damper's, plus s = 0 for F_a + K x_p, which
    # stays constant with the valve shut and cancels in the transfer function
    pg = np.sort_complex(control.poles(g))
    assert np.min(np.abs(pg)) < 1e-9
    np.testing.assert_allclose(pg[np.abs(pg) > 1e-9], np.sort_complex(control.poles(ref)), rtol=1e-10)
    ts = 1e-3
    gd = control.c2d(g, ts, "zoh")
    ref_d = control.c2d(ref, ts, "zoh")
    zs = np.exp(1j * w * ts)
    np.testing.assert_allclose(gd(zs), ref_d(zs), rtol=1e-6, atol=1e-9 * np.max(np.abs(ref_d(zs))))
    # our ZOH (Van Loan + own expm) against scipy's
    phi, gam = _zoh(lm.plant.a, lm.plant.b, ts)
    ad, bd, *_ = cont2discrete((lm.plant.a, lm.plant.b, lm.plant.c, lm.plant.d), ts, method="zoh")
    np.testing.assert_allclose(phi, ad, rtol=1e-8, atol=1e-12 * np.max(np.abs(ad)))
    np.testing.assert_allclose(gam, bd, rtol=1e-8, atol=1e-12 * np.max(np.abs(bd)))


def test_sampled_loop_equals_python_control_interconnection_when_delay_is_whole_periods():
    # Hand-built: the plant discretised by control.c2d, the controller as its
    # own discrete StateSpace, a one-period delay z⁻¹ on the command, closed
    # by control.interconnect. At 10 kHz the 0.1 ms loop delay is exactly
    # one period, so this is the same loop lm.dt is.
    sc = load("hydraulic_free_load", **{"controller.rate_hz": 1e4})
    lm = linearise(sc)
    assert lm.n_ticks == 1 and lm.delay_ticks == 1
    plant = control.c2d(lm.plant_ct, lm.ts, "zoh")
    plant = control.ss(plant.A, plant.B, plant.C, plant.D, lm.ts, inputs=lm.plant.inputs, outputs=lm.plant.outputs, name="p")
    ctrl = lm.controller_dt
    ctrl = control.ss(ctrl.A, ctrl.B, ctrl.C, ctrl.D, lm.ts, inputs=["x_p", "f_a", "f_h"], outputs=["u_cmd"], name="c")
    delay = control.ss([[0.0]], [[1.0]], [[1.0]], [[0.0]], lm.ts, inputs=["u_cmd"], outputs=["u"], name="d")
    cl = control.interconnect([plant, ctrl, delay], inplist=["p.x_h", "p.v_h", "p.f_env"], outlist=["p.v_p", "p.f_a"],
                              inputs=["x_h", "v_h", "f_env"], outputs=["v_p", "f_a"])
    ours = lm.dt
    np.testing.assert_allclose(np.sort_complex(np.linalg.eigvals(cl.A)), np.sort_complex(lm.eigenvalues()), atol=1e-9)
    zs = np.exp(1j * 2 * np.pi * np.logspace(-1, 3.5, 40) * lm.ts)
    for o in ("v_p", "f_a"):
        for i in ("x_h", "f_env"):
            a = cl[cl.output_labels.index(o), cl.input_labels.index(i)](zs)
            b = ours[ours.output_labels.index(o), ours.input_labels.index(i)](zs)
            np.testing.assert_allclose(a, b, rtol=1e-6, atol=1e-9 * np.max(np.abs(b)))


def test_sampled_loop_equals_a_plant_step_replay_of_the_runner_order():
    # The general case (1 kHz: the command lands one plant tick into the
    # 10-tick period) against an independent time-domain replay of
    # runner.rs's order of operations with the linear plant at its 0.1 ms
    # step: sample, update, queue for n + d, apply the newest due command,
    # integrate. Equal to rounding at every controller sample.
    sc = load("hydraulic_free_load", **{"sensors.loop_delay": 3e-4})
    lm = linearise(sc)
    pl, n_t, d = lm.plant, lm.n_ticks, lm.delay_ticks
    assert (n_t, d) == (10, 3)
    phi, gu = _zoh(pl.a, pl.b[:, :1] / pl.gamma_ref, lm.h)
    _, gw = _zoh(pl.a, pl.b[:, 1:], lm.h)
    ac, bc, cc, dc, _ = lm.controller
    meas = pl.rows(["x_p", "f_a", "f_h"])
    x, xi = np.zeros(pl.a.shape[0]), np.zeros(ac.shape[0])
    w = np.array([1e-3, 0.0, 0.0])  # 1 mm intended-position step
    queue, ua, rec = [], 0.0, []
    for n in range(4000):
        if n % n_t == 0:
            y = pl.c[meas] @ x + pl.d[meas][:, 1:] @ w
            queue.append((n + d, (cc @ xi + dc @ y)[0]))
            xi = ac @ xi + bc @ y
            rec.append(x[[1, 2]].copy())
        while queue and queue[0][0] <= n:
            ua = queue.pop(0)[1]
        x = phi @ x + gu[:, 0] * ua + gw @ w
    D = lm.discrete
    X = np.zeros(D.a.shape[0])
    ours = []
    for _ in rec:
        ours.append(X[[1, 2]].copy())
        X = D.a @ X + D.b @ w
    rec, ours = np.array(rec), np.array(ours)
    scale = np.max(np.abs(rec), axis=0)
    assert np.all(np.max(np.abs(ours - rec), axis=0) <= 1e-9 * scale), (np.max(np.abs(ours - rec), axis=0), scale)


# ----------------------------------------------------- against the simulator
def _force_step(name, rate, df=0.2, duration=0.3, **ov):
    sc = load(name)
    h = sc.data["sim"]["step"]
    t1 = 0.02
    base = {
        "duration": duration, "payload": [], "wall": [], "plant.gravity": 0.0, "plant.friction.coulomb": 0.0,
        # the force reaches df one plant step before a sample, so the
        # controller and the held-input linear model see it at the same sample
        "human": {"kind": "force", "times": [0.0, t1 - h, t1], "forces": [0.0, 0.0, df]},
        "controller.rate_hz": rate, "sim.record_rate_hz": 1.0 / h, **QUIET,
    }
    base.update(ov)
    sc = sc.with_overrides(base)
    tr = fluidamp.simulate(sc).trace.iloc[:-1]
    lm = linearise(sc)
    n = int(round(duration / lm.ts))
    t = np.arange(n) * lm.ts
    u = np.zeros((2, n))
    u[0, t >= t1 - 1e-12] = df
    y = control.forced_response(lm.dt, T=t, U=u).outputs
    idx = np.arange(n) * lm.n_ticks
    out = {}
    for col in ("v_p", "f_a", "x_p"):
        lin = y[lm.dt.output_labels.index(col)]
        sim = tr[col].to_numpy()[idx] - {"f_a": lm.op.f_a, "x_p": lm.op.x_p}.get(col, 0.0)
        out[col] = np.max(np.abs(lin - sim)) / np.max(np.abs(sim))
    return out


def _load_matched_p2(sc):
    # rod pressure at which the flows of a positive opening match
    # (Q1/A1 = −Q2/A2) with F_a = 0: where the truth valve's gain is γ_q
    c, v = sc.data["plant"]["cylinder"], sc.data["plant"]["valve"]
    r = c["a1"] / c["a2"]
    return v["p_s"] / (r * r + 1.0 / r)


def test_small_signal_force_step_matches_truth_plant_ideal_spool():
    # Truth plant (chamber pressures, orifices), ideal spool, 1 kHz: a 0.2 N
    # handle-force step. Tolerance: 1 % of the peak for v_p and x_p, 2 % for
    # F_a (measured 0.01 %, 0.01 %, 0.7 %).
    p2 = _load_matched_p2(load("hydraulic_free_load_ideal_valve"))
    err = _force_step("hydraulic_free_load_ideal_valve", 1000.0, **{"plant.valve.p2_init": p2})
    assert err["v_p"] < 0.01 and err["x_p"] < 0.01 and err["f_a"] < 0.02, err


def test_small_signal_force_step_matches_truth_plant_100hz_spool():
    # Reference rig with its 100 Hz spool at 10 kHz (stable, its ≈ 121 Hz
    # hydraulic mode damped by ζ ≈ 0.004). Tolerance 1 % for v_p and x_p,
    # 10 % for F_a (measured 0.04 %, 0.01 %, 5 %): the lightly damped mode
    # rings through both flow directions, and the truth valve's gain differs
    # by 3 % between them, which no linear model has.
    p2 = _load_matched_p2(load("hydraulic_free_load"))
    err = _force_step("hydraulic_free_load", 10000.0, **{**PINNED, "plant.valve.p2_init": p2})
    assert err["v_p"] < 0.01 and err["x_p"] < 0.01 and err["f_a"] < 0.10, err


def test_small_signal_force_step_matches_model_plant():
    # The controller's own plant model (plant.kind = hydraulic_ideal): the
    # linear model is its exact small-signal version, 0.1 % / 1 %. Pinned
    # gains: the shipped tuning's 2 ms lead and horizon compensate the 100 Hz
    # spool, and on this lag-free plant they over-lead into an oscillation
    # (the nonlinear run of the shipped file on it rings at 2.3 force error).
    err = _force_step("hydraulic_free_load", 5000.0, **{**PINNED, "plant.kind": "hydraulic_ideal"})
    assert err["v_p"] < 1e-3 and err["x_p"] < 1e-3 and err["f_a"] < 0.01, err


# -------------------------------------------------------------- passivity
#: The sweep's resolution, relative to max|Y|: positive_real's tolerance.
#: Y is evaluated at each frequency by a dense solve; on the ports whose
#: true min Re Y is 0 (the bare ideal-valve environment port at Nyquist)
#: it returns |min Re Y| ≤ 1e-17·max|Y|, so 1e-9 is conservative.
SWEEP_RESOLUTION = 1e-9

KNOWN_PASSIVE = [
    control.tf([1.0], [1.0, 1.0]),  # damper-like admittance 1/(s+1)
    control.tf([1.0, 2.0], [1.0, 1.0]),  # lead with positive real part
    control.tf([1.0, 0.0], [1.0, 0.5, 4.0]),  # mass-spring-damper velocity admittance s/(s² + 0.5 s + 4)
    control.tf([2.0, 1.0], [1.0, 3.0, 2.0]),
]
KNOWN_ACTIVE = [
    control.tf([1.0], [1.0, 2.0, 1.0]),  # 1/(s+1)²: phase beyond −90° above 1 rad/s
    control.tf([1.0, -1.0], [1.0, 1.0]),  # Re = −1 at ω = 0
    control.tf([1.0, 0.0], [1.0, -0.1, 4.0]),  # negative damping: unstable
    control.tf([1.0], [1.0, 1.0, 1.0]),
]


@pytest.mark.parametrize("g", KNOWN_PASSIVE + KNOWN_ACTIVE)
def test_sweep_verdict_matches_ispassive_continuous(g):
    # Both methods decisive: the grid stops two decades short of where the
    # passive ones' Re Y tends to 0 (ω → 0 or ∞), so their least Re Y is
    # ≥ 6e-7·max|Y| (600x the sweep's 1e-9 threshold), the active ones' ≤ −0.125;
    # and the LMI ends with a certificate either way (pv.ispassive not None).
    s = control.ss(g)
    sweep = pv.positive_real(s, np.logspace(-2, 2, 3000))
    assert abs(sweep.relative_min_re) >= 10 * SWEEP_RESOLUTION or not sweep.stable
    assert sweep.passive == control.ispassive(s) == pv.ispassive(s) == (g in KNOWN_PASSIVE)


@pytest.mark.parametrize("g", KNOWN_PASSIVE + KNOWN_ACTIVE[:2] + KNOWN_ACTIVE[3:])
def test_sweep_verdict_matches_ispassive_discrete(g):
    # Discrete passivity needs feedthrough (D + Dᵀ ≥ BᵀPB), so compare on
    # the bilinear (Tustin) map, which preserves positive realness. A
    # strictly proper G maps to Re Y = 0 exactly at Nyquist, a verdict on
    # the threshold; + 0.1 (a parallel damper) keeps the passive ones at
    # Re Y ≥ 0.1, decisively, and the active ones still reach ≤ −0.02.
    s = control.ss(control.c2d(g + 0.1, 0.05, "tustin"))
    sweep = pv.positive_real(s)
    assert abs(sweep.min_re) >= 0.01
    assert sweep.passive == control.ispassive(s) == pv.ispassive(s) == (g in KNOWN_PASSIVE)


def _theory_law(with_rate_feedforward: bool):
    # Hand-built continuous law of docs/theory.md §3 with exact v_p, λ = 0:
    # states v_p, v_v, z = F_a − F_a*, inputs (1+ρ)F_h and F_env, output v_p.
    # With the Ḟ_a* feed-forward ż = −K v_E − k_f z: the storage argument
    # says passive. Without it ż also gets −ρḞ_h + b v̇_E: F_h is fed
    # through ż, which python-control cannot take as a derivative, so use
    # F_a as the state then: Ḟ_a = K(ẋ_I − v_p) with ẋ_I = v_v − (k_f/K)(F_a − ρF_h + b v_E).
    m_p, m_v, rho, b, k_f, K = 20.0, 2.0, 3.0, 400.0, 200.0, 7.24e6
    s1 = 1.0 / (1.0 + rho)  # input scaled to the amplified force
    if with_rate_feedforward:
        # m_p v̇_p = F_total − b v_E + z ; m_v v̇_v = b v_E − z ; ż = −K v_E − k_f z
        A = [[-b / m_p, b / m_p, 1 / m_p], [b / m_v, -b / m_v, -1 / m_v], [-K, K, -k_f]]
        B = [[1 / m_p], [0.0], [0.0]]
    else:
        # m_p v̇_p = F_h + F_a ; m_v v̇_v = ρF_h − F_a ; Ḟ_a = K(v_v − v_p) − k_f(F_a − ρF_h + b(v_p − v_v))
        A = [[0.0, 0.0, 1 / m_p], [0.0, 0.0, -1 / m_v], [-K - k_f * b, K + k_f * b, -k_f]]
        B = [[s1 / m_p], [rho * s1 / m_v], [k_f * rho * s1]]
    return control.ss(A, B, [[1.0, 0.0, 0.0]], [[0.0]])


def test_theory_law_is_passive_only_with_the_rate_feedforward():
    # Known passive (the storage function of theory.md §3) and known
    # non-passive (the same law without Ḟ_a*, as implemented) systems built
    # by hand: sweep and LMI agree on both.
    full, impl = _theory_law(True), _theory_law(False)
    # up to 1 kHz: the passive law's Re Y tends to 0 above (strictly proper),
    # which would put its least Re Y (3.5e-10·max|Y| at 10 kHz) on the
    # sweep's threshold; below 1 kHz it is ≥ 4.7e-7·max|Y|, the other's −2.3e-3
    f = np.logspace(-1, 3, 4000)
    assert pv.positive_real(full, f).passive and pv.ispassive(full)
    r = pv.positive_real(impl, f)
    assert not r.passive and not pv.ispassive(impl)
    assert 100 < r.f_min_re < 1000  # at the shape mode √(K/M_E) ≈ 318 Hz


#: Ports compared: the shipped hydraulic rigs (bare tool), and one built to
#: be decisively passive: the ideal-valve rig with 500 N·s/m of viscous
#: friction kept in the plant (environment="scenario"), whose environment
#: port has Re Y ≥ +6.6e-5·max|Y| (its minimum, at Nyquist).
PORT_CASES = [
    ("hydraulic_free_load", {}, "bare"),
    ("hydraulic_free_load_ideal_valve", {}, "bare"),
    ("hydraulic_wall", {}, "bare"),
    ("hydraulic_wall_ideal_valve", {}, "bare"),
    ("hydraulic_free_load_ideal_valve", {"plant.friction.viscous": 500.0}, "scenario"),
]


def test_port_verdicts_sweep_and_lmi_agree_where_both_are_decisive():
    # Two methods, compared only where each is decisive: the sweep when
    # |min Re Y| ≥ 10× its resolution, the LMI when cvxopt converged to a
    # certificate either way (pv.ispassive is None otherwise; on
    # hydraulic_free_load_ideal_valve's human port, min Re Y = −8.8e-4·max|Y|,
    # it stops at status "unknown", which control.ispassive alone calls
    # passive). Margins of every port: docs/analysis.md.
    decided = []
    for name, ov, env in PORT_CASES:
        r = pv.port_report(load(name, **ov), environment=env)
        for v, lmi in ((r.human, r.ispassive_human), (r.environment, r.ispassive_environment)):
            if lmi is None or abs(v.relative_min_re) < 10 * SWEEP_RESOLUTION:
                continue
            assert v.passive == lmi, (name, ov, v.relative_min_re, lmi)
            decided.append(v.passive)
    # the comparison has teeth: decisive cases of both verdicts
    assert decided.count(True) >= 1 and decided.count(False) >= 4, decided


def test_continuous_force_admittance_predicts_the_ledger():
    # Drive the bare tool (no friction, payload, gravity) through the
    # operator's impedance with a 1e-5 m intended sine and compare the mean
    # of P_total with ½(1+ρ)²|F_h|² Re Y_h from the sampled-data response.
    # Model plant so that the valve gain is γ_q in both directions. At 3 Hz
    # Re Y_h > 0 (passive: the ledger says so); at 43 Hz Re Y_h < 0 and the
    # ledger's ∫P_total goes negative. Tolerance 3 % on Re Y (measured < 0.5 %).
    sc = load("hydraulic_free_load_ideal_valve", **{"plant.kind": "hydraulic_ideal"})
    lm = pv.port_model(sc)
    rho = lm.law.rho
    for f, sign in ((3.0, +1), (43.0, -1)):
        yc = pv.continuous_force_admittance(lm, "human", np.array([f])).y[0]
        dur = 4.0 if f < 10 else 1.0
        pr = sc.with_overrides({
            "duration": dur, "payload": [], "wall": [], "plant.gravity": 0.0, "plant.friction.coulomb": 0.0,
            "plant.friction.viscous": 0.0, "human.motion": {"amplitude": 1e-5, "frequency_hz": f},
            "sim.record_rate_hz": 1e4, **QUIET,
        })
        res = fluidamp.simulate(pr)
        tr = res.trace.iloc[:-1]
        t = tr.t.to_numpy()
        m = t > dur / 2
        e = np.exp(-2j * np.pi * f * t[m])
        fh = 2 * np.mean(tr.f_h.to_numpy()[m] * e)
        vp = 2 * np.mean(tr.v_p.to_numpy()[m] * e)
        y_sim = vp / ((1 + rho) * fh)
        assert abs(y_sim.real - yc.real) < 0.03 * abs(yc.real), (f, y_sim, yc)
        assert np.sign(yc.real) == sign
        assert res.summary["passive"] == (sign > 0)


# -------------------------------------------------------------- stability
def test_reference_rig_boundary_at_1khz_predicted_and_simulated():
    # 100 Hz spool, blended law, 1 kHz: m_v = 3 kg unstable, 5 kg stable, in
    # the eigenvalues and in the small-signal simulated probe alike.
    sc = load_pinned()
    for m_v, stable in ((3.0, False), (5.0, True)):
        ov = {"controller.m_v": m_v}
        assert st.predicted(sc, ov)["stable"] is stable
        assert st.simulated(sc, ov)["stable"] is stable


def test_predicted_decay_rate_matches_probe_where_well_damped():
    # Reference rig at 5 kHz with m_v = 5 kg: slowest mode decays at
    # ≈ 6–9 /s; the probe's envelope must decay at the predicted rate of
    # the slowest mode within 15 % (measured 2 % free, < 1 % with payload).
    sc = load_pinned()
    ov = {"controller.rate_hz": 5000.0, "controller.m_v": 5.0}
    p, s = st.predicted(sc, ov), st.simulated(sc, ov)
    for case in ("free", "payload"):
        g_pred = -p["cases"][case]["min_decay_rate"]
        g_sim = s["cases"][case].growth_rate
        assert g_pred < 0 and abs(g_sim - g_pred) < 0.15 * abs(g_pred), (case, g_pred, g_sim)


def test_stability_map_shape():
    sc = load_pinned()
    m = st.stability_map(sc, "controller.m_v", [1.0, 5.0], "controller.rate_hz", [1000.0, 5000.0])
    assert m["min_damping"].shape == (2, 2)
    assert m["min_damping"][0, 0] < 0 < m["min_damping"][1, 1]


# ------------------------------------------------------------------ design
def test_design_recommendation_is_stable_and_next_smaller_is_not():
    # Reference rig (100 Hz spool) at 1 kHz, margin ζ ≥ 0 (plain stability,
    # so that "next smaller fails the margin" means "predicted unstable"):
    # the recommendation must be stable in the simulated probe, and the
    # next-smaller candidate, with its own best gains, unstable there too.
    from fluidamp.analysis.design import design

    sc = load_pinned()
    res = design(sc, 1000.0, margin=0.0, candidates=(0.5, 0.7, 1.0, 1.5, 2.0))
    assert res.recommended is not None and res.recommended.m_v == 1.0
    assert res.next_smaller.m_v == 0.7 and not res.next_smaller.meets
    assert res.checks["recommended_probe"]["stable"]
    assert not res.checks["next_smaller_probe"]["stable"]
    run = res.checks["run"]
    assert run["diverged_at_s"] is None and run["passive"] and run["force_tracking_rms_ratio"] < 0.07


def test_design_ideal_spool_has_no_lower_bound_on_m_v():
    # Why the "next smaller is unstable" half cannot hold for an ideal spool:
    # the implicit update is stable for any m_v (its K T_s² term dominates
    # the denominator), so the smallest candidate already meets the margin.
    from fluidamp.analysis.design import design

    sc = load("hydraulic_free_load_ideal_valve")
    res = design(sc, 1000.0, candidates=(0.01, 0.05), check=False)
    assert res.recommended.m_v == 0.01 and res.next_smaller is None
    assert st.predicted(sc, {"controller.m_v": 1e-4})["stable"]


def test_design_cli_writes_a_loadable_scenario(tmp_path):
    import subprocess
    import sys

    import tomli_w

    rig = tmp_path / "rig.toml"
    rig.write_text(tomli_w.dumps(load_pinned().data))
    out = tmp_path / "rig_5k.toml"
    r = subprocess.run([sys.executable, "-m", "fluidamp.cli", "design", str(rig), "--rate", "5000",
                        "--margin", "0.02", "--out", str(out)], capture_output=True, text=True)
    assert r.returncode == 0, r.stderr
    assert "recommended: m_v = 0.7 kg" in r.stdout and "next-smaller m_v = 0.5 kg" in r.stdout
    sc = fluidamp.load_scenario(out)
    assert sc.data["controller"]["rate_hz"] == 5000.0 and sc.data["controller"]["m_v"] == 0.7
    assert st.predicted(sc)["min_damping"] >= 0.02
