//! Fault-injection scenarios (scenarios/faults/*.toml): with the
//! supervisor, every fault latches the safe valve command, the tool comes
//! to rest, and the energy delivered to the operator after the fault stays
//! below a stated bound.

use fluidamp_core::control::status;
use fluidamp_sim::ScenarioText;
use fluidamp_sim::faults::{cause_names, FaultReport};
use fluidamp_sim::runner::RunResult;
use fluidamp_sim::Scenario;

const CASES: [(&str, &str, u32); 4] = [
    ("load_cell_nan", include_str!("../../../../scenarios/faults/load_cell_nan.toml"), status::NONFINITE_INPUT),
    ("stuck_encoder", include_str!("../../../../scenarios/faults/stuck_encoder.toml"), status::STUCK),
    ("supply_drop", include_str!("../../../../scenarios/faults/supply_drop.toml"), status::SUPPLY_LOST),
    ("late_sample", include_str!("../../../../scenarios/faults/late_sample.toml"), status::DEADLINE),
];

/// Fault onset in every scenario [s].
const T_FAULT: f64 = 1.0;

/// What followed the scenario's one injected fault: the library's report
/// (summary.json `faults`, fluidamp_sim::faults::report).
fn after(sc: &Scenario, r: &RunResult<1>) -> FaultReport {
    let reps = fluidamp_sim::faults::scenario_report(sc, &r.trace);
    assert_eq!(reps.len(), 1, "{reps:?}");
    let rep = reps.into_iter().next().unwrap();
    assert_eq!(rep.injected_at_s, Some(T_FAULT));
    rep
}

/// Came to rest within the last 0.5 s of the run at the latest.
fn at_rest(r: &RunResult<1>, a: &FaultReport) -> bool {
    a.at_rest_at_s.is_some_and(|t| t <= r.sim_time_s - 0.5)
}

fn scenario(text: &str, name: &str) -> Scenario {
    Scenario::from_toml(text, name).unwrap()
}

/// Stated bound on the energy the tool may give the operator after a
/// fault [J]: its kinetic energy at the fault plus the work gravity does on
/// it while it comes to rest (M_p g Δx). A passive tool that stops cannot
/// return more than the energy it held; the controller must add none.
fn energy_bound(sc: &Scenario, a: &FaultReport) -> f64 {
    a.kinetic_energy_at_onset_j + sc.plant.m_p * sc.plant.gravity * a.travel_after_m
}

#[test]
fn every_fault_latches_the_safe_valve_and_the_tool_comes_to_rest() {
    for (name, text, want) in CASES {
        let sc = scenario(text, name);
        let r = sc.run();
        assert!(r.diverged_at.is_none(), "{name}: diverged");
        let a = after(&sc, &r);
        let t_det = a.detected_at_s.unwrap_or_else(|| panic!("{name}: fault not detected"));
        assert!(a.cause.split('+').any(|c| c == cause_names(want)), "{name}: cause {}, wanted {}", a.cause, cause_names(want));
        // Detection latency: the same update for NaN and the late sample;
        // the supply within the 20 ms fall to p_s_min; the stuck encoder
        // once the commanded travel exceeds stuck_displacement. That one is
        // slow (150 ms with the reference gains) because the law, seeing the
        // tool stand still, itself stops commanding much motion: slow to
        // convict the encoder, and harmless meanwhile (energy bound below).
        let latency = a.detection_latency_s.unwrap();
        assert!((latency - (t_det - T_FAULT)).abs() < 1e-12);
        let allowed = match name {
            "stuck_encoder" => 0.25,
            "supply_drop" => 0.02,
            _ => 1e-9,
        };
        assert!(latency <= allowed, "{name}: detected {latency} s after the fault");
        // From one control period after detection on, the applied valve
        // command is the safe one and stays so (latched to the run's end).
        let safe = a.safe_state_at_s.unwrap_or_else(|| panic!("{name}: valve never stays closed"));
        assert!(safe <= t_det + 1e-3, "{name}: valve closed for good only at t = {safe}");
        assert_eq!(a.episode_end_s, r.sim_time_s, "{name}: fault not latched to the end");
        // At rest: the locked cylinder holds the tool.
        assert!(at_rest(&r, &a), "{name}: not at rest in the last 0.5 s (at rest from {:?} s)", a.at_rest_at_s);
        assert!(a.travel_after_m < 2e-3, "{name}: travelled {} m after the fault", a.travel_after_m);
        let bound = energy_bound(&sc, &a);
        println!(
            "{name}: detected after {:.1} ms, cause {}; energy to operator {:.3} J <= bound {:.3} J (KE {:.3} J + M g dx); travel {:.2} mm",
            latency * 1e3, a.cause, a.energy_to_operator_j, bound, a.kinetic_energy_at_onset_j, a.travel_after_m * 1e3
        );
        assert!(a.energy_to_operator_j <= bound, "{name}: {} J delivered, bound {bound} J", a.energy_to_operator_j);
        // summary.json carries the same report.
        assert_eq!(sc.summary(&r).faults, vec![a], "{name}");
    }
}

#[test]
fn without_the_supervisor_a_stuck_encoder_or_a_supply_loss_is_not_survived() {
    // The same faults with the bare law: it keeps driving the valve on
    // wrong information, and the tool does not come to rest.
    for (name, text, _) in &CASES[1..3] {
        let mut sc = scenario(text, name);
        sc.supervisor = None;
        let r = sc.run();
        let a = after(&sc, &r);
        assert!(a.detected_at_s.is_none() && a.cause.is_empty(), "{name}: {a:?}");
        assert!(!at_rest(&r, &a) || a.travel_after_m > 5e-3, "{name}: the bare law came to rest too (at rest from {:?} s, travel {} m)", a.at_rest_at_s, a.travel_after_m);
    }
}

/// The supervisor table of the fault scenarios, on the shipped rigs.
fn rig_supervisor() -> Option<fluidamp_sim::faults::SupervisorSpec> {
    scenario(CASES[0].1, "load_cell_nan.toml").supervisor
}

#[test]
fn no_false_alarm_in_normal_operation() {
    // Fig. 5 (free motion, 9.7 kg payload on and off) and Fig. 6 (wall
    // contact) with every check on: not one fault in either run.
    for (name, text) in [
        ("hydraulic_free_load.toml", include_str!("../../../../scenarios/hydraulic_free_load.toml")),
        ("hydraulic_wall.toml", include_str!("../../../../scenarios/hydraulic_wall.toml")),
    ] {
        let mut sc = scenario(text, name);
        sc.supervisor = rig_supervisor();
        let r = sc.run();
        assert!(r.diverged_at.is_none());
        let first = r.trace.column("t").unwrap().iter().zip(r.trace.column("status").unwrap()).find(|(_, s)| (**s as u32) & status::FAULTS != 0);
        assert!(first.is_none(), "{name}: false alarm {first:?}");
    }
}

#[test]
fn the_load_cell_check_of_a_pneumatic_rig_uses_its_cylinder_and_absolute_pressures() {
    // Fig. 7's rig, whose F_a is measured through the chamber pressures
    // (eq. 11): the check's force (p1 − p_atm)A1 − (p2 − p_atm)A2 is the
    // same function of the same readings, equal to rounding, so a 10 N
    // tolerance never trips. (With a hydraulic cylinder's areas and gauge
    // pressures it tripped at 2 ms, the two forces ≈ 30 N apart at rest.)
    let mut sc = scenario(&include_str!("../../../../scenarios/pneumatic_free_load.toml").replace("duration = 10.0", "duration = 3.0"), "pneumatic_free_load.toml");
    sc.supervisor = Some(fluidamp_sim::faults::SupervisorSpec { force_tolerance: 10.0, pressures: true, ..Default::default() });
    let (a1, a2, p_ref) = sc.force_check_geometry();
    assert_eq!((a1, a2, p_ref), (sc.plant.pneumatic.a1, sc.plant.pneumatic.a2, sc.plant.pneumatic.p_atm));
    let r = sc.run();
    let bits: u32 = r.trace.column("status").unwrap().iter().fold(0, |b, s| b | *s as u32);
    assert_eq!(bits & status::FAULTS, 0, "{}", cause_names(bits));
    // ... and the check is live: a 30 N drift of the load cell trips it.
    sc.sensors.fault = vec![fluidamp_sim::faults::SensorFaultSpec { kind: fluidamp_sim::faults::FaultKind::Offset, channel: Some(fluidamp_sim::faults::ChannelName::FA), start: 1.0, duration: 0.0, value: 30.0 }];
    let a = after(&sc, &sc.run());
    assert_eq!(a.cause, "force_mismatch");
    assert!(a.detection_latency_s.is_some_and(|t| t < 0.01), "{a:?}");
}

#[test]
fn reenable_is_refused_during_the_fault_then_resumes_with_a_rho_ramp() {
    use serde_json::json;
    let sc = scenario(CASES[0].1, "load_cell_nan.toml");
    let mut v: serde_json::Value = serde_json::from_str(&sc.to_json()).unwrap();
    v["duration"] = json!(3.0);
    v["sensors"]["fault"][0]["duration"] = json!(0.2); // NaN over [1.0, 1.2) s
    v["supervisor"]["reenable_at"] = json!([1.1, 1.5]); // first press too early
    let sc = Scenario::from_json(&v.to_string(), "reenable").unwrap();
    let r = sc.run();
    assert!(r.diverged_at.is_none());
    let tr = &r.trace;
    let bits = |t: f64| {
        let i = tr.column("t").unwrap().iter().position(|&x| x >= t).unwrap();
        tr.column("status").unwrap()[i] as u32
    };
    assert!(bits(1.05) & status::FAULT != 0);
    assert!(bits(1.3) & status::FAULT != 0, "the press at 1.1 s must have been refused");
    assert!(bits(1.6) & status::FAULT == 0 && bits(1.6) & status::RAMPING != 0, "running and ramping after 1.5 s");
    assert!(bits(2.1) & (status::FAULTS | status::RAMPING) == 0, "ramp over after 0.5 s");
    // The report: one episode, from the NaN at 1.0 s to the accepted press at 1.5 s.
    let a = after(&sc, &r);
    assert_eq!(a.cause, "nonfinite_input");
    // (released within a few controller periods of the press, not at the refused one)
    assert!(a.episode_end_s >= 1.5 && a.episode_end_s < 1.505, "episode ended at {} s", a.episode_end_s);
    // Tracking is back: F_a follows rho F_h over the last 0.5 s.
    let (mut e2, mut r2) = (0.0, 0.0);
    for i in 0..tr.len() {
        if tr.column("t").unwrap()[i] >= 2.5 {
            let e = tr.column("f_a").unwrap()[i] - tr.column("rho_f_h").unwrap()[i];
            e2 += e * e;
            r2 += tr.column("rho_f_h").unwrap()[i] * tr.column("rho_f_h").unwrap()[i];
        }
    }
    let ratio = (e2 / r2).sqrt();
    assert!(ratio < 0.2, "force tracking after re-enable {ratio}");
    // What the ρ ramp does on a vertical axis: with rho_start = 0 the
    // operator first carries the whole weight, so the tool sinks towards
    // the hand until the amplification is back (docs/scenarios.md).
    let i = tr.column("t").unwrap().iter().position(|&x| x >= 1.5).unwrap();
    let j = tr.column("t").unwrap().iter().position(|&x| x >= 2.0).unwrap();
    let sink = tr.column("x_p").unwrap()[i] - tr.column("x_p").unwrap()[i..j].iter().cloned().fold(f64::INFINITY, f64::min);
    println!("re-enable: tool sank {:.1} mm during the rho ramp; force tracking afterwards {ratio:.3}", sink * 1e3);
    assert!(sink < 0.1, "sank {sink} m");
}

#[test]
fn a_drifting_load_cell_is_caught_by_the_chamber_pressures() {
    // Redundant force measurement: the load cell reads 500 N too much from
    // t = 1 s; the pressures say otherwise, and after force_samples
    // consecutive disagreements the valve closes.
    use serde_json::json;
    let sc = scenario(CASES[0].1, "load_cell_nan.toml");
    let mut v: serde_json::Value = serde_json::from_str(&sc.to_json()).unwrap();
    v["sensors"]["fault"][0]["kind"] = json!("offset");
    v["sensors"]["fault"][0]["value"] = json!(500.0);
    let sc = Scenario::from_json(&v.to_string(), "offset").unwrap();
    let r = sc.run();
    let a = after(&sc, &r);
    assert!(a.detected_at_s.is_some(), "drift not detected");
    assert!(a.cause.split('+').any(|c| c == "force_mismatch"), "cause {}", a.cause);
    // force_samples = 3 updates at 1 kHz.
    let latency = a.detection_latency_s.unwrap();
    assert!(latency <= 3e-3 + 1e-9, "detected after {latency} s");
    assert!(at_rest(&r, &a) && a.energy_to_operator_j <= energy_bound(&sc, &a));
}

#[test]
fn fault_tables_are_validated_with_key_paths() {
    let text = CASES[0].1;
    let e = Scenario::from_toml(&text.replace("channel = \"f_a\"", "channel = \"f_z\""), "f.toml").unwrap_err();
    assert_eq!(e.key, "sensors.fault[0].channel", "{e}");
    let e = Scenario::from_toml(&text.replace("start = 1.0                # s", "start = -1.0"), "f.toml").unwrap_err();
    assert_eq!(e.key, "sensors.fault[0].start", "{e}");
    let e = Scenario::from_toml(&text.replace("deadline_tolerance = 0.25", "deadline_tolerance = 3.0"), "f.toml").unwrap_err();
    assert_eq!(e.key, "supervisor.deadline_tolerance", "{e}");
    let e = Scenario::from_toml(&text.replace("f_a_range = [-4000.0, 4000.0]", "f_a_range = [4000.0, -4000.0]"), "f.toml").unwrap_err();
    assert_eq!(e.key, "supervisor.f_a_range", "{e}");
    let e = Scenario::from_toml(&text.replace("u_safe = 0.0", "u_save = 0.0"), "f.toml").unwrap_err();
    assert_eq!(e.key, "supervisor.u_save", "{e}");
    let late = CASES[3].1;
    let e = Scenario::from_toml(&late.replace("kind = \"late\"", "kind = \"late\"\nchannel = \"x_p\""), "f.toml").unwrap_err();
    assert_eq!(e.key, "sensors.fault[0].channel", "{e}");
}

