//! Physics tests of the pneumatic plants, the ledger on the pneumatic
//! model, and the pneumatic scenario tables.

use fluidamp_core::pneumatic::{Iso6358, PneumaticModel};
use fluidamp_sim::ScenarioText;
use fluidamp_sim::integrate::{rk4, NX};
use fluidamp_sim::plant::pneumatic::Thermal;
use fluidamp_sim::plant::valve::Spool;
use fluidamp_sim::plant::{ActuatorPlant, PneumaticPlant};
use fluidamp_sim::Scenario;
use serde_json::json;

const FREE_LOAD: &str = include_str!("../../../../scenarios/pneumatic_free_load.toml");
const CONTACTS: &str = include_str!("../../../../scenarios/pneumatic_hard_contacts.toml");

fn scenario(text: &str, overrides: &[(&str, serde_json::Value)]) -> Scenario {
    let sc = Scenario::from_toml(text, "pneumatic.toml").unwrap();
    let mut v: serde_json::Value = serde_json::from_str(&sc.to_json()).unwrap();
    for (path, val) in overrides {
        let mut node = &mut v;
        for part in path.split('.') {
            node = node.get_mut(part).unwrap_or_else(|| panic!("no key {path}"));
        }
        *node = val.clone();
    }
    Scenario::from_json(&v.to_string(), "test").unwrap()
}

#[test]
fn ledger_closes_on_model_consistent_isothermal_plant() {
    // Plant = the controller's model (isothermal air masses driven by the
    // model's valve gains through its linear air spring, eq. 20-23, no spool,
    // no friction): S = W − W0 − D − E_disc must close to integration
    // accuracy, with sampling, pressure noise, gravity and both signs of u.
    // The wall's force has a kink at contact onset and release; located
    // (events.rs) the contact case closes to 2.8e-8 at h = 1e-4 s (2.2e-9 at
    // 5e-5 s; stepped over it was 1.8e-6, second order).
    for (text, name, step) in [(FREE_LOAD, "free load", 1e-4), (CONTACTS, "hard contacts", 1e-4)] {
        let sc = scenario(
            text,
            &[
                ("plant.kind", json!("pneumatic_ideal")),
                ("plant.friction.viscous", json!(0.0)),
                ("plant.friction.coulomb", json!(0.0)),
                ("plant.friction.stribeck", json!(0.0)),
                ("duration", json!(4.0)),
                ("sim.step", json!(step)),
            ],
        );
        let r = sc.run();
        let s = sc.summary(&r);
        assert!(s.diverged_at_s.is_none(), "{name}");
        assert!(s.ledger_closure_rel_error <= 1e-6, "{name}: closure {}", s.ledger_closure_rel_error);
        // and the terms are not trivially zero
        assert!(r.ledger.supply.energy.abs() > 1e-3 && r.ledger.controller.abs() > 1e-4, "{name}: S {} D {}", r.ledger.supply.energy, r.ledger.controller);
        assert!(s.passive, "{name}");
    }
}

fn rig(thermal: Thermal) -> (PneumaticPlant, PneumaticModel) {
    let a1 = std::f64::consts::PI * 0.016 * 0.016;
    let a2 = a1 - std::f64::consts::PI * 0.006 * 0.006;
    let valve = Iso6358::new(2.7e-8, 0.3, 0.999).unwrap();
    let plant = PneumaticPlant {
        a1, a2, l10: 0.111, l20: 0.113, r_gas: 287.05, kappa: 1.4, t_supply: 293.15, p_atm: 101_325.0, p_s: 6.71325e5,
        valve, leakage: 0.0, spool: Spool { omega: None, zeta: 0.7 }, thermal, p2_init: 5e5,
    };
    let model = PneumaticModel::new(a1, a2, 0.111, 0.113, 293.15, 101_325.0, 6.71325e5, valve).unwrap();
    (plant, model)
}

#[test]
fn gamma_i_eq22_predicts_the_truth_plant_speed() {
    // Isothermal truth plant, ideal spool, constant command, a mass on a
    // damper: the piston settles to a speed; the model's ẋ_I = γ_I u (eq. 22)
    // evaluated at the measured pressures predicts it, because in steady
    // motion the compression barely changes.
    let (p, model) = rig(Thermal::Polytropic { n: 1.0 });
    for &u in &[0.02f64, -0.02, 0.05, -0.05] {
        let (m, c) = (4.3, 300.0);
        let mut x = [0.0; NX];
        p.init(-0.05 * u.signum(), 0.0, &mut x[2..]);
        x[0] = -0.05 * u.signum();
        let h = 2e-5;
        for k in 0..(0.25 / h) as usize {
            rk4(
                |_, s, d| {
                    d[0] = s[1];
                    d[1] = (p.force(s[0], &s[2..]) - c * s[1]) / m;
                    p.derivatives(s[0], s[1], &s[2..], u, &mut d[2..]);
                },
                k as f64 * h,
                &mut x,
                h,
                2 + PneumaticPlant::N,
            );
        }
        let (p1, p2) = p.pressures(x[0], &x[2..]);
        let predicted = model.gamma_i(u >= 0.0, p1, p2, x[0]) * u;
        let rel = (x[1] - predicted).abs() / predicted.abs();
        assert!(rel < 0.05, "u={u}: v={} predicted {predicted} (rel {rel})", x[1]);
    }
}

#[test]
fn pneumatic_keys_are_validated_and_named() {
    let bad = FREE_LOAD.replace("b = 0.3                    #", "b = 1.3                    #");
    let e = Scenario::from_toml(&bad, "rig.toml").unwrap_err();
    assert_eq!(e.key, "plant.pneumatic.valve.b", "{e}");
    let bad = FREE_LOAD.replace("n = 1.0                    #", "n = 1.6                    #");
    let e = Scenario::from_toml(&bad, "rig.toml").unwrap_err();
    assert_eq!(e.key, "plant.pneumatic.n", "{e}");
    let bad = FREE_LOAD.replace("thermal = \"energy\"", "thermal = \"adiabatic\"");
    let e = Scenario::from_toml(&bad, "rig.toml").unwrap_err();
    assert_eq!(e.key, "plant.pneumatic.thermal", "{e}");
    let bad = FREE_LOAD.replace("c = 2.7e-8", "cc = 2.7e-8");
    let e = Scenario::from_toml(&bad, "rig.toml").unwrap_err();
    assert_eq!(e.key, "plant.pneumatic.valve.cc", "{e}");
    let bad = FREE_LOAD.replace("p_s = 6.71325e5", "p_s = 9.0e4");
    let e = Scenario::from_toml(&bad, "rig.toml").unwrap_err();
    assert_eq!(e.key, "plant.pneumatic.valve.p_s", "{e}");
    // A hydraulic table on a pneumatic plant would be silently ignored: rejected.
    let bad = FREE_LOAD.replace("[plant.pneumatic]\n", "[plant.cylinder]\na1 = 8e-4\n\n[plant.pneumatic]\n");
    let e = Scenario::from_toml(&bad, "rig.toml").unwrap_err();
    assert_eq!(e.key, "plant.cylinder", "{e}");
    // and the other way round
    let hyd = include_str!("../../../../scenarios/hydraulic_free_load.toml");
    let bad = format!("{hyd}\n[plant.pneumatic]\nn = 1.2\n");
    let e = Scenario::from_toml(&bad, "rig.toml");
    assert!(e.is_err(), "a pneumatic table on a hydraulic plant must be rejected");
}

#[test]
fn actuator_force_is_measured_from_the_pressures() {
    // With noise on the pressure transducers only, the controller's F_a is
    // eq. 11 of the noisy pressures: the force-tracking error picks up
    // their noise, and a noiseless run is different.
    let quiet = scenario(FREE_LOAD, &[("duration", json!(1.0)), ("sensors.pressure.noise_std", json!(0.0))]).run();
    let noisy = scenario(FREE_LOAD, &[("duration", json!(1.0)), ("sensors.pressure.noise_std", json!(2000.0))]).run();
    assert!(quiet.trace.column("u").unwrap() != noisy.trace.column("u").unwrap(), "pressure noise must reach the command");
    // The load-cell channel is unused: its noise changes nothing.
    let lc = scenario(FREE_LOAD, &[("duration", json!(1.0)), ("sensors.pressure.noise_std", json!(0.0)), ("sensors.f_a.noise_std", json!(50.0))]).run();
    assert!(quiet.trace.column("u").unwrap() == lc.trace.column("u").unwrap(), "load-cell noise must not reach the command");
}

#[test]
fn adiabatic_chambers_run_with_the_isothermal_controller() {
    // The controller assumes isothermal air; the truth may be isentropic
    // (n = 1.4) or adiabatic (energy equation, h = 0). Short runs stay
    // stable and passive (the full figures are in README).
    for th in [json!({"thermal": "polytropic", "n": 1.4}), json!({"thermal": "energy", "heat_transfer": 0.0})] {
        let mut o = vec![("duration", json!(3.0))];
        let keys: Vec<(String, serde_json::Value)> = th.as_object().unwrap().iter().map(|(k, v)| (format!("plant.pneumatic.{k}"), v.clone())).collect();
        for (k, v) in &keys {
            o.push((k.as_str(), v.clone()));
        }
        let sc = scenario(FREE_LOAD, &o);
        let s = sc.summary(&sc.run());
        assert!(s.diverged_at_s.is_none() && s.passive, "{th}: {s:?}");
        assert!(s.force_tracking_rms_ratio < 0.1, "{th}: {}", s.force_tracking_rms_ratio);
    }
}
