//! Fidelity of the hydraulic truth plant against two independent
//! simulators of the same open-loop rig (tests/data/hydraulic-open-loop/,
//! README there): a converged Modelica solution (rumoca, BDF at 1e-9) and
//! Hopsan 2.24 (TLM at 1e-5 s).
//!
//! The rig: the reference rig's cylinder and valve (docs/reference_rig.md) on a 20 kg mass with 50 N·s/m
//! viscous friction, no Coulomb friction, no gravity, from p1 = 2.9 MPa,
//! p2 = p1 A1/A2, spool closed; u(t) and f_ext(t) as in
//! `fluidamp_sim::reference`. Case A has an ideal spool, case B a 100 Hz,
//! ζ = 0.7 second-order spool.
//!
//! Tolerances against the converged files. The two tools agree to about
//! 1.25 µm, 0.2 mm/s, 0.04 bar, 2.7 N (Hopsan's first-order step error);
//! this plant solves the same equations, so what is left is our integrator
//! error and rumoca's own 1e-9 tolerance (the orifice's laminar region,
//! |Δp| < dp_reg = 1 kPa, is never entered: Δp stays above 11 bar). The
//! tolerances below are 100× tighter than the two tools' agreement: 20 nm,
//! 2 µm/s, 50 Pa, 0.05 N (measured at the default step: 0.2 nm, 0.12 µm/s,
//! 2.4 Pa, 1.5 mN, docs/numerics.md). They still catch a one-step shift of
//! an input event (≈ 1 µm) or any change of the physics.

use crate::common::refdata::{MaxErr, RefData};
use fluidamp_sim::integrate::Integrator;
use fluidamp_sim::reference::{Case, ReferenceInput, DURATION, SAMPLE};
use fluidamp_sim::scenario::SimSpec;

/// 100× below the Hopsan–rumoca agreement (module docs).
const TOL: MaxErr = MaxErr { x_p: 2e-8, v_p: 2e-6, p1: 50.0, p2: 50.0, f_a: 0.05 };

/// Hopsan vs rumoca, maximum absolute differences over 0–2 s (the data's README).
fn hopsan_vs_rumoca(case: Case) -> MaxErr {
    match case {
        Case::A => MaxErr { x_p: 1.25e-6, v_p: 0.205e-3, p1: 0.026e5, p2: 0.043e5, f_a: 2.7 },
        Case::B => MaxErr { x_p: 0.64e-6, v_p: 0.18e-3, p1: 0.023e5, p2: 0.035e5, f_a: 2.2 },
    }
}

/// Drives the plant through a reference case with `integrator` at step `h`
/// and returns the largest differences to `data` at the samples where the
/// step grid meets the 1e-4 s sample grid.
fn max_err(case: Case, integrator: Integrator, h: f64, data: &RefData) -> MaxErr {
    let rig = case.rig();
    let n_steps = (DURATION / h).round() as usize;
    let every = if h <= SAMPLE { (SAMPLE / h).round() as usize } else { 1 };
    let mut e = MaxErr::default();
    let mut compared = 0;
    rig.simulate(&ReferenceInput, integrator, rig.rest(), h, n_steps, every, |k, _t, x, _u| {
        let s = k as f64 * h / SAMPLE;
        let i = s.round() as usize;
        if (s - i as f64).abs() > 1e-6 {
            return;
        }
        let f_a = x[2] * rig.actuator.a1 - x[3] * rig.actuator.a2;
        e.add(data, i, x[0], x[1], x[2], x[3], f_a);
        compared += 1;
    });
    assert!(compared * (h.max(SAMPLE) / SAMPLE).round() as usize >= data.len() - 1, "compared only {compared} samples");
    e
}

fn check_case(case: Case) {
    let sim = SimSpec::default();
    let integrator = sim.integrator.integrator();
    let rumoca = RefData::load("rumoca", case.name());
    let hopsan = RefData::load("hopsan", case.name());
    assert_eq!(rumoca.len(), 20001);
    // The input the plant sees is the data's, including at the event samples.
    for i in 0..rumoca.len() {
        let t = rumoca.t[i];
        let r = fluidamp_sim::openloop::OpenLoopInput::at(&ReferenceInput, t, t + 0.5 * SAMPLE);
        assert!((r.u - rumoca.u[i]).abs() < 1e-12 && r.f_ext == rumoca.f_ext[i], "input at t = {t}: {r:?}");
    }
    let e = max_err(case, integrator, sim.step, &rumoca);
    println!("case {} ({:?}, h = {:e}) vs rumoca: {e}", case.name(), integrator, sim.step);
    assert!(e.worst_ratio(&TOL) <= 1.0, "case {}: {e} exceeds {TOL}", case.name());
    // The agreement with Hopsan is then Hopsan's own error: within 5 % of
    // the README's Hopsan-vs-rumoca figures.
    let eh = max_err(case, integrator, sim.step, &hopsan);
    println!("case {} vs hopsan: {eh}", case.name());
    let mut lim = hopsan_vs_rumoca(case);
    for v in [&mut lim.x_p, &mut lim.v_p, &mut lim.p1, &mut lim.p2, &mut lim.f_a] {
        *v *= 1.05;
    }
    assert!(eh.worst_ratio(&lim) <= 1.0, "case {}: vs Hopsan {eh}, limit {lim}", case.name());
}

#[test]
fn case_a_ideal_spool_matches_converged_solution() {
    check_case(Case::A);
}

#[test]
fn case_b_100hz_spool_matches_converged_solution() {
    check_case(Case::B);
}

#[test]
fn the_two_reference_tools_agree_as_documented() {
    // Guards the copied data against corruption and documents the scale.
    for case in [Case::A, Case::B] {
        let e = MaxErr::between(&RefData::load("hopsan", case.name()), &RefData::load("rumoca", case.name()));
        let r = e.worst_ratio(&hopsan_vs_rumoca(case));
        assert!((0.9..=1.03).contains(&r), "case {}: {e}", case.name());
    }
}

#[test]
fn implicit_trapezoid_also_matches_at_a_fine_step() {
    // The alternative integrator is second order: at 2 µs it meets the same
    // tolerances (docs/numerics.md has the error-versus-cost table).
    let rumoca = RefData::load("rumoca", "A");
    let e = max_err(Case::A, Integrator::Trapezoid, 2e-6, &rumoca);
    assert!(e.worst_ratio(&TOL) <= 1.0, "{e}");
}

#[test]
fn orifice_regularisation_is_invisible_at_the_default() {
    // dp_reg = 1 kPa against an exact √Δp law (dp_reg → 0): the pressure
    // drops here stay above 11 bar, where the orifice law is the exact
    // square root (plant/valve/mod.rs), so the two runs agree to rounding.
    let run = |reg: f64| {
        let mut rig = Case::A.rig();
        rig.actuator.valve.dp_reg = reg;
        let mut xs = Vec::new();
        rig.simulate(&ReferenceInput, Integrator::Rk4, rig.rest(), 1e-4, 20000, 1, |_, _, x, _| xs.push(*x));
        xs
    };
    let (a, b) = (run(1e3), run(1e-9));
    let mut d = MaxErr::default();
    for (xa, xb) in a.iter().zip(&b) {
        d.x_p = d.x_p.max((xa[0] - xb[0]).abs());
        d.v_p = d.v_p.max((xa[1] - xb[1]).abs());
        d.p1 = d.p1.max((xa[2] - xb[2]).abs());
        d.p2 = d.p2.max((xa[3] - xb[3]).abs());
    }
    assert!(d.x_p < 1e-12 && d.v_p < 1e-10 && d.p1 < 1e-3 && d.p2 < 1e-3, "{d}");
}

#[test]
fn heun_at_hopsans_step_is_far_inside_hopsans_error() {
    // The cheap option: two evaluations per step. At Hopsan's 1e-5 s it is
    // ≈ 150× closer to the converged solution than Hopsan (docs/numerics.md).
    for case in [Case::A, Case::B] {
        let rumoca = RefData::load("rumoca", case.name());
        let e = max_err(case, Integrator::Rk2, 1e-5, &rumoca);
        let mut lim = hopsan_vs_rumoca(case);
        for v in [&mut lim.x_p, &mut lim.v_p, &mut lim.p1, &mut lim.p2, &mut lim.f_a] {
            *v /= 20.0;
        }
        assert!(e.worst_ratio(&lim) <= 1.0, "case {}: {e} vs {lim}", case.name());
    }
}
