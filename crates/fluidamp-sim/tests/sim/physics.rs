//! Physics tests of the truth plant, the ledger and the scenario loader.

use fluidamp_core::hydraulic::HydraulicModel;
use fluidamp_sim::ScenarioText;
use fluidamp_sim::integrate::{rk4, NX};
use fluidamp_sim::plant::valve::{FourWay, Spool};
use fluidamp_sim::plant::{ActuatorPlant, HydraulicPlant};
use fluidamp_sim::Scenario;

const FREE_LOAD: &str = include_str!("../../../../scenarios/hydraulic_free_load.toml");

fn rig_plant(spool: Option<f64>) -> HydraulicPlant {
    HydraulicPlant {
        a1: 4.91e-4, a2: 3.78e-4, l10: 0.12, l20: 0.12, beta: 1e9, air_fraction: 0.0,
        p_s: 6.895e6, p_t: 0.0, p_cav: -0.95e5,
        valve: FourWay { k_v: 8.9e-8, dp_reg: 1e3, spool: Spool { omega: spool, zeta: 0.7 } }.into(), p2_init: 3.5e6,
    }
}

fn model() -> HydraulicModel {
    HydraulicModel::new(4.91e-4, 3.78e-4, 0.12, 0.12, 1e9, 6.895e6, 0.0, 8.9e-8).unwrap()
}

/// Open loop: mass m with viscous damping c and a constant load force, valve at u.
fn open_loop(p: &HydraulicPlant, u: f64, f_load: f64, c: f64, t_end: f64) -> ([f64; NX], f64) {
    let m = 20.0;
    let mut x = [0.0; NX];
    p.init(0.0, -f_load, &mut x[2..]);
    let h = 1e-5;
    let n = (t_end / h) as usize;
    for k in 0..n {
        rk4(
            |_, s, d| {
                let f_a = p.force(s[0], &s[2..]);
                d[0] = s[1];
                d[1] = (f_a + f_load - c * s[1]) / m;
                p.derivatives(s[0], s[1], &s[2..], u, &mut d[2..]);
            },
            k as f64 * h,
            &mut x,
            h,
            2 + <HydraulicPlant as ActuatorPlant>::N,
        );
        p.project(&mut x[2..]);
    }
    let f_a = p.force(x[0], &x[2..]);
    (x, f_a)
}

#[test]
fn gamma_q_eq10_matches_truth_steady_velocity() {
    // Constant command and load: the truth plant settles to the speed eq. 10 predicts.
    let p = rig_plant(None);
    let m = model();
    for &(u, f_load) in &[(0.3, -800.0), (0.5, 400.0), (-0.4, -600.0), (-0.2, 300.0)] {
        let (x, f_a) = open_loop(&p, u, f_load, 3000.0, 0.3);
        let predicted = m.gamma_q(u >= 0.0, f_a) * u;
        let rel = (x[1] - predicted).abs() / predicted.abs();
        assert!(rel < 2e-3, "u={u} load={f_load}: v={} predicted {predicted} (rel {rel})", x[1]);
    }
}

#[test]
fn valve_opens_cap_pressure_rises_rod_extends() {
    let p = rig_plant(Some(2.0 * std::f64::consts::PI * 100.0));
    // First the cap pressure rises (within the first milliseconds, before
    // the mass has moved much), then the rod extends.
    let (x0, _) = open_loop(&p, 0.0, 0.0, 50.0, 0.002);
    let (x1, _) = open_loop(&p, 0.2, 0.0, 50.0, 0.002);
    assert!(x1[2] > x0[2] + 1e5, "cap pressure must rise: {} vs {}", x1[2], x0[2]);
    assert!(x1[3] < x0[3], "rod pressure must fall");
    let (x2, _) = open_loop(&p, 0.2, 0.0, 50.0, 0.05);
    assert!(x2[0] > 1e-3 && x2[1] > 0.0, "rod must extend: x={} v={}", x2[0], x2[1]);
    let (xr, _) = open_loop(&p, -0.2, 0.0, 50.0, 0.002);
    assert!(xr[2] < x0[2] - 1e5, "negative command drains the cap side");
    let (xr, _) = open_loop(&p, -0.2, 0.0, 50.0, 0.05);
    assert!(xr[0] < -1e-3, "negative command retracts");
}

#[test]
fn hydraulic_mode_matches_fluid_spring_stiffness() {
    // Closed valve: the mass rings on K(x_I) of eq. 7 at √(K/m) (≈ 96 Hz).
    let p = rig_plant(None);
    let m = 20.0;
    let mut x = [0.0; NX];
    p.init(0.0, 0.0, &mut x[2..]);
    x[1] = 0.01;
    let h = 1e-6;
    let mut crossings = vec![];
    let mut last = x[1];
    for k in 0..200_000 {
        rk4(|_, s, d| { d[0] = s[1]; d[1] = p.force(s[0], &s[2..]) / m; p.derivatives(s[0], s[1], &s[2..], 0.0, &mut d[2..]); }, k as f64 * h, &mut x, h, 6);
        if last > 0.0 && x[1] <= 0.0 {
            crossings.push(k as f64 * h);
        }
        last = x[1];
    }
    let period = (crossings[crossings.len() - 1] - crossings[0]) / (crossings.len() - 1) as f64;
    let expected = 2.0 * std::f64::consts::PI / (model().stiffness(0.0) / m).sqrt();
    assert!((period / expected - 1.0).abs() < 2e-3, "period {period} vs {expected}");
}

fn scenario(overrides: &[(&str, serde_json::Value)]) -> Scenario {
    let sc = Scenario::from_toml(FREE_LOAD, "hydraulic_free_load.toml").unwrap();
    let mut v: serde_json::Value = serde_json::from_str(&sc.to_json()).unwrap();
    for (path, val) in overrides {
        let mut node = &mut v;
        for part in path.split('.') {
            node = node.get_mut(part).unwrap();
        }
        *node = val.clone();
    }
    Scenario::from_json(&v.to_string(), "test").unwrap()
}

/// The paper's structure (λ = 0, no virtual damper or passivity controller,
/// m_v = 2 kg, the valve modelled as the paper assumes it: ideal and
/// immediate, so the implicit update's horizon is one period) with plain
/// gains: every controller gain pinned, so the shipped file's tuning can
/// change without moving these tests.
fn paper_law_gains() -> Vec<(&'static str, serde_json::Value)> {
    use serde_json::json;
    vec![
        ("controller.m_v", json!(2.0)),
        ("controller.valve_model", json!({"spool_bandwidth_hz": 0.0, "loop_delay": 0.0})),
        ("controller.accel_weight", json!(0.0)),
        ("controller.observer_spring_fusion_hz", json!(0.0)),
        ("controller.lambda", json!(0.0)),
        ("controller.b", json!(400.0)),
        ("controller.k_f", json!(100.0)),
        ("controller.c_v", json!(0.0)),
        ("controller.po_damping", json!(0.0)),
        ("controller.observer_bandwidth", json!(300.0)),
        ("controller.observer_force_weight", json!(1.0)),
    ]
}

#[test]
fn ledger_closes_on_model_consistent_lossless_plant() {
    // Plant = the controller's model (ideal actuator + linear spring, no spool,
    // no friction): S = W − W0 − D − E_disc must close to integration accuracy,
    // with sampling, noise, gravity and the payload events all on.
    use serde_json::json;
    let sc = scenario(&[
        ("plant.kind", json!("hydraulic_ideal")),
        ("plant.friction.viscous", json!(0.0)),
        ("plant.friction.coulomb", json!(0.0)),
        ("duration", json!(4.0)),
        // The shipped tuning saturates the valve for a few ms at each payload
        // event (1.6 % of ticks); with those transients RK4 at 1e-4 s closes
        // the ledger to 1.3e-6 relative (measured; 2e-10 without the lead that
        // causes the saturation), at 1e-5 s to 1.5e-10: integration error.
        ("sim.step", json!(1e-5)),
    ]);
    let r = sc.run();
    let s = sc.summary(&r);
    assert!(s.diverged_at_s.is_none());
    assert!(s.ledger_closure_rel_error <= 1e-6, "closure {}", s.ledger_closure_rel_error);
    // and the terms are not trivially zero
    assert!(r.ledger.supply.energy.abs() > 1e-3 && r.ledger.discretisation.abs() > 1e-4);
}

#[test]
fn implicit_virtual_mass_is_stable_where_explicit_is_not() {
    // √(K/m_v)·T_s ≈ 1.9 at 1 kHz with m_v = 2 kg: forward Euler is at its
    // stability edge, backward Euler on the mass + spring is not.
    use serde_json::json;
    let run = |disc: &str| {
        let mut o = paper_law_gains();
        o.extend([("plant.kind", json!("hydraulic_ideal")), ("duration", json!(3.0)), ("payload", json!([]))]);
        o.push(("controller.discretisation", json!(disc)));
        let sc = scenario(&o);
        sc.summary(&sc.run())
    };
    let imp = run("implicit");
    let exp = run("explicit");
    assert!(imp.force_tracking_rms_ratio < 0.06, "implicit {}", imp.force_tracking_rms_ratio);
    assert!(exp.force_tracking_rms_ratio > 10.0 * imp.force_tracking_rms_ratio, "explicit {} vs implicit {}", exp.force_tracking_rms_ratio, imp.force_tracking_rms_ratio);
}

#[test]
fn runs_are_deterministic_for_a_seed() {
    use serde_json::json;
    let a = scenario(&[("duration", json!(0.5))]).run();
    let b = scenario(&[("duration", json!(0.5))]).run();
    let c = scenario(&[("duration", json!(0.5)), ("seed", json!(99))]).run();
    assert_eq!(a.trace.column("f_a").unwrap(), b.trace.column("f_a").unwrap());
    assert_ne!(a.trace.column("f_a").unwrap(), c.trace.column("f_a").unwrap());
}

#[test]
fn unknown_key_is_named_with_its_path() {
    let bad = FREE_LOAD.replace("k_v = 8.9e-8", "k_vv = 8.9e-8");
    let e = Scenario::from_toml(&bad, "rig.toml").unwrap_err();
    assert_eq!(e.key, "plant.valve.k_vv");
    assert!(e.message.contains("unknown field `k_vv`"), "{e}");
    assert!(e.to_string().starts_with("rig.toml"), "{e}");
}

#[test]
fn bad_value_is_named() {
    let bad = FREE_LOAD.replace("m_p = 20.0", "m_p = -20.0");
    let e = Scenario::from_toml(&bad, "rig.toml").unwrap_err();
    assert_eq!(e.key, "plant.m_p");
    let bad = FREE_LOAD.replace("rate_hz = 1000.0", "rate_hz = 3000.0");
    let e = Scenario::from_toml(&bad, "rig.toml").unwrap_err();
    assert_eq!(e.key, "controller.rate_hz", "{e}");
    let bad = FREE_LOAD.replace("beta = 1.0e9", "beta = \"stiff\"");
    let e = Scenario::from_toml(&bad, "rig.toml").unwrap_err();
    assert_eq!(e.key, "plant.fluid.beta", "{e}");
    for bad_step in ["max_step = 2.5e-4", "max_step = 1.0e-2", "max_step = -1.0e-4"] {
        let bad = FREE_LOAD.replace("max_step = 5.0e-4", bad_step);
        let e = Scenario::from_toml(&bad, "rig.toml").unwrap_err();
        assert_eq!(e.key, "sim.max_step", "{bad_step}: {e}");
    }
    let bad = FREE_LOAD.replace("po_energy = 0.5", "po_energy = 0.0");
    assert_eq!(Scenario::from_toml(&bad, "rig.toml").unwrap_err().key, "controller.po_energy");
    let bad = FREE_LOAD.replace("[controller.valve_model]", "[controller.valve_model]\nplan_periods = 0\n#");
    let e = Scenario::from_toml(&bad, "rig.toml").unwrap_err();
    assert_eq!(e.key, "controller.valve_model.plan_periods", "{e}");
}

#[test]
fn paper_law_tracks_on_truth_plant_with_ideal_spool_and_not_with_100hz_spool() {
    // The measured limit of the paper's structure (λ = 0, no lead) at 1 kHz:
    // the implicit virtual mass tracks within 5 % on the truth plant when the
    // spool is ideal; the 100 Hz spool of the reference rig destabilises it.
    use serde_json::json;
    let o = |bw: f64| {
        let mut o = paper_law_gains();
        o.push(("plant.valve.spool_bandwidth_hz", json!(bw)));
        let sc = scenario(&o);
        sc.summary(&sc.run())
    };
    let ideal = o(0.0);
    let real = o(100.0);
    assert!(ideal.force_tracking_rms_ratio < 0.05, "ideal spool {}", ideal.force_tracking_rms_ratio);
    assert!(ideal.max_abs_v_e_m_s < 0.02, "ideal spool v_e {}", ideal.max_abs_v_e_m_s);
    assert!(real.force_tracking_rms_ratio > 1.0, "100 Hz spool {}", real.force_tracking_rms_ratio);
    assert!(!real.stable, "100 Hz spool: {}", real.stability);
}

#[test]
fn the_valve_in_the_model_makes_the_paper_law_work_on_the_100hz_spool() {
    // The same gains as above on the reference rig's 100 Hz spool and
    // 0.1 ms loop delay, with only the controller's valve model changed
    // from ideal and immediate to the rig's own (the datasheet spool and
    // the known delay: the command is planned through the spool and the
    // virtual mass pushed by the force the valve will deliver): stable and
    // tracking within 10 % (against > 100 % above). Passive with the
    // passivity controller as the safety net (docs/theory.md §4.5): without
    // it the loop leaks a little energy through the delay, with it none.
    use serde_json::json;
    let mut o = paper_law_gains();
    o.retain(|(k, _)| *k != "controller.valve_model");
    o.push(("plant.valve.spool_bandwidth_hz", json!(100.0)));
    let sc = scenario(&o);
    let bare = sc.summary(&sc.run());
    assert!(bare.stable, "stability {} (A = {} N)", bare.stability, bare.max_oscillation_n);
    assert!(bare.force_tracking_rms_ratio < 0.10, "{}", bare.force_tracking_rms_ratio);
    o.retain(|(k, _)| *k != "controller.po_damping");
    o.push(("controller.po_damping", json!(400.0)));
    let sc = scenario(&o);
    let net = sc.summary(&sc.run());
    assert!(net.passive && net.stable, "with the passivity controller: passive {} ({} J), {}", net.passive, net.supply_energy_min_j, net.stability);
    assert!(net.force_tracking_rms_ratio < 0.10, "{}", net.force_tracking_rms_ratio);
}

fn quiet(extra: &[(&'static str, serde_json::Value)]) -> Scenario {
    use serde_json::json;
    let mut ov = vec![
        ("sensors.x_p.quantum", json!(0.0)),
        ("sensors.f_a.noise_std", json!(0.0)),
        ("sensors.f_h.noise_std", json!(0.0)),
        ("sensors.pressure.noise_std", json!(0.0)),
        ("duration", json!(4.0)),
    ];
    ov.extend_from_slice(extra);
    scenario(&ov)
}

/// Merged steps (`sim.max_step`, runner.rs) at the shipped 0.5 ms, on
/// Fig. 5 with quiet sensors: the closed loop is then smooth, so what
/// differs from a 1e-5 s solution is integration error, not an encoder
/// quantum that flipped. Over 4 s, payload attach included, it stays within
/// a quarter of the two reference tools' agreement (≈ 2 µm,
/// 0.3 mm/s, 0.05 bar), in under a third of the steps. Measured 0.25 µm,
/// 0.003 mm/s, 0.0009 bar, 0.04 N (docs/numerics.md).
#[test]
fn merged_steps_stay_within_a_quarter_of_the_tools_agreement() {
    use serde_json::json;
    let shipped = Scenario::from_toml(FREE_LOAD, "hydraulic_free_load.toml").unwrap();
    assert_eq!(shipped.sim.max_step, 5e-4, "the test measures the shipped setting");
    let merged = quiet(&[]).run();
    let fine = quiet(&[("sim.step", json!(1e-5)), ("sim.max_step", json!(0.0))]).run();
    let (a, b) = (&merged.trace, &fine.trace);
    assert_eq!(a.column("t").unwrap().len(), b.column("t").unwrap().len());
    let worst = |x: &[f64], y: &[f64]| x.iter().zip(y).map(|(p, q)| (p - q).abs()).fold(0.0, f64::max);
    let (dx, dv) = (worst(a.column("x_p").unwrap(), b.column("x_p").unwrap()), worst(a.column("v_p").unwrap(), b.column("v_p").unwrap()));
    let dp = worst(a.column("p1").unwrap(), b.column("p1").unwrap()).max(worst(a.column("p2").unwrap(), b.column("p2").unwrap()));
    let df = worst(a.column("f_a").unwrap(), b.column("f_a").unwrap());
    assert!(dx < 0.5e-6 && dv < 0.075e-3 && dp < 1250.0 && df < 0.5, "dx {dx:e} m, dv {dv:e} m/s, dp {dp} Pa, dF {df} N");
    assert!(a.column("t").unwrap().iter().zip(b.column("t").unwrap()).all(|(p, q)| (p - q).abs() < 1e-9), "rows at the same instants");
    assert!(merged.plant_steps < 40_000 / 3, "{} steps for 40 000 ticks", merged.plant_steps);
}

/// A fast spool bounds the merged step by its own response (1/ω,
/// `Spool::max_step`): with a 1 kHz spool on Fig. 5 (quiet sensors) the
/// merged run takes every tick and its force error is the 1e-5 s
/// solution's. Measured: 0.036349 against 0.036350; with merged 0.5 ms
/// steps (ωh = 3.1) it was 0.03826, 5 % off, and a wall run 38 % off.
#[test]
fn merged_steps_resolve_a_fast_spool() {
    use serde_json::json;
    let spool = ("plant.valve.spool_bandwidth_hz", json!(1000.0));
    let merged = quiet(&[spool.clone()]);
    let fine = quiet(&[spool, ("sim.step", json!(1e-5)), ("sim.max_step", json!(0.0))]);
    let (rm, rf) = (merged.run(), fine.run());
    assert_eq!(rm.plant_steps, 40_000, "one step per 1e-4 s tick");
    let (em, ef) = (merged.summary(&rm).force_tracking_rms_ratio, fine.summary(&rf).force_tracking_rms_ratio);
    assert!((em / ef - 1.0).abs() < 1e-3, "merged {em} vs fine {ef}");
}

/// Where the valve saturates against a stall (a hard push into the wall:
/// the cap chamber sits at supply pressure with the port open), the
/// orifice's laminar band makes the pressure mode stiff; the plant's bound
/// (HydraulicPlant::max_stable_step) then refuses to merge, and the merged
/// run keeps the unmerged one's ledger. Measured: closure 0.55990 against
/// 0.55986, 52 982 steps instead of the 30 000 events alone would allow;
/// with the bound disabled, 0.5855 (not tested: it needs a code change).
#[test]
fn merging_is_refused_where_the_valve_stalls_at_supply_pressure() {
    use serde_json::json;
    const WALL: &str = include_str!("../../../../scenarios/hydraulic_wall.toml");
    let push = |max_step: f64| {
        let sc = Scenario::from_toml(WALL, "hydraulic_wall.toml").unwrap();
        let mut v: serde_json::Value = serde_json::from_str(&sc.to_json()).unwrap();
        v["human"]["stiffness"] = json!(1e5);
        v["sim"]["max_step"] = json!(max_step);
        let sc = Scenario::from_json(&v.to_string(), "test").unwrap();
        let r = sc.run();
        (sc.summary(&r), r.plant_steps)
    };
    let (base, n_base) = push(0.0);
    let (merged, n_merged) = push(5e-4);
    assert!(base.valve_saturation_fraction > 0.2, "the case saturates: {}", base.valve_saturation_fraction);
    assert_eq!(n_base, 100_000);
    assert!(n_merged > 40_000 && n_merged < n_base, "{n_merged}");
    // The stiff operator saturates the valve 36 % of the time, where the
    // ledger's closure is large (0.50) and the merged steps that remain away
    // from saturation move it by 1.3 % (0.4926 vs 0.4990, with the designed
    // gains); a 1e-12 change of the mass moves it by 0.02 %.
    assert!((merged.ledger_closure_rel_error / base.ledger_closure_rel_error - 1.0).abs() < 0.03, "{} vs {}", merged.ledger_closure_rel_error, base.ledger_closure_rel_error);
    assert!((merged.force_tracking_rms_ratio / base.force_tracking_rms_ratio - 1.0).abs() < 1e-3);
}

/// The bound itself: mid-stroke at working pressures a merged step of
/// milliseconds is stable; a chamber 2 kPa from supply with the valve half
/// open allows less than the base step; a closed valve, the spool's own
/// bound.
#[test]
fn hydraulic_stable_step_bound() {
    let p = rig_plant(Some(628.3));
    let mid = [3.4e6, 3.5e6, 0.4, 0.0];
    assert!(p.max_stable_step(0.0, &mid, 0.4) > 1e-3);
    let near_supply = [p.p_s - 2e3, 3.5e6, 0.5, 0.0];
    assert!(p.max_stable_step(0.0, &near_supply, 0.5) < 1e-4);
    let closed = [p.p_s - 2e3, 3.5e6, 0.0, 0.0];
    // A closed valve: no pressure bound, only the spool's own (1/ω).
    assert_eq!(p.max_stable_step(0.0, &closed, 0.0), 1.0 / 628.3);
}
