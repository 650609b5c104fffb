//! The workbench's closed loop (`fluidamp workbench`, crates/fluidamp-wasm):
//! a one-axis scenario's truth plant and controller on the one runner
//! ([`Stepping`]), stepped piece by piece while an operator drags the
//! handle. Each piece is an [`Input`]: the tick it ends on, the intended
//! hand position x_h at its end (linear from the previous piece's end in
//! between: the scenario's operator arm, stiffness and damping, pulls the
//! handle towards it), the payload and the wall during the piece.
//!
//! [`replay`] runs a recorded input sequence natively: the page and the
//! native simulator compute the same numbers from the same inputs. Pieces
//! that end on controller ticks, as the page's do, with the hand held and
//! nothing changed, are one run of the scenario (a merged step,
//! `sim.max_step`, ends at the piece's end, and never crosses a controller
//! tick anyway).
//!
//! The workbench runs the scenario's controller without its `[supervisor]`
//! and injected sensor faults, and replaces the scenario's timed payloads,
//! walls and hand motion by the operator's (an open-loop force profile by
//! the reference operator's arm, [`REFERENCE_ARM`]).

use crate::controller::{RigController, Single};
use crate::human::{Human, Motion};
use crate::mechanics::{Payload, Wall};
use crate::plant::ActuatorPlant;
use crate::rig::axis::AXIS_NX;
use crate::rig::AxisRig;
use crate::runner::Stepping;
use crate::scenario::{ControllerVisitor, HumanSpec, ImpedanceSpec, RigVisitor, Scenario};
use crate::stability::{classify, Rules, Verdict};
use crate::trace::Trace;
use fluidamp_core::actuator::ActuatorModel;
use fluidamp_core::control::Reenable;
use serde::{Deserialize, Serialize};

/// Operator arm (stiffness [N/m], damping [N·s/m]) where the scenario's
/// operator is a force profile: the reference operator's.
pub const REFERENCE_ARM: (f64, f64) = (2000.0, 100.0);

/// Longest workbench session [s] (the trace is kept whole: about 0.2 MB per
/// simulated second at 1 kHz recording).
pub const SESSION_S: f64 = 600.0;

/// A wall the operator placed: one-sided contact (mechanics.rs).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct WallInput {
    /// Surface position [m].
    pub position: f64,
    /// Contact stiffness [N/m] and damping [N·s/m].
    pub stiffness: f64,
    pub damping: f64,
    /// The wall stands above the tool (blocks motion towards +x).
    pub above: bool,
}

/// One piece of a workbench session.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Input {
    /// Plant tick the piece ends on (from the start of the session).
    pub tick: u64,
    /// Intended hand position at the end of the piece [m].
    pub x_h: f64,
    /// Payload mass attached during the piece [kg]; 0 = none.
    #[serde(default)]
    pub payload: f64,
    /// Wall during the piece, if any.
    #[serde(default)]
    pub wall: Option<WallInput>,
}

/// A running workbench session, whatever the plant and controller.
pub trait Bench {
    /// Steps through one piece (a piece ending at or before the tick reached is a no-op).
    fn apply(&mut self, input: &Input);
    /// The rows recorded so far (`fluidamp run`'s trace columns).
    fn trace(&self) -> &Trace;
    /// Plant tick reached.
    fn tick(&self) -> usize;
    /// Whether the session has ended (its length reached, or diverged).
    fn done(&self) -> bool;
    /// Time the state diverged [s], if it did.
    fn diverged_at(&self) -> Option<f64>;
    /// W(0) [J] and the passivity verdict's tolerance [J] (summary.json's
    /// `initial_storage_j`, `passivity_tolerance_j`): passive while
    /// ∫P_total ≥ −W(0) − tolerance.
    fn passivity_bound(&self) -> (f64, f64);
    /// The lowest ∫P_total so far [J].
    fn supply_min(&self) -> f64;
}

struct Session<P: ActuatorPlant, C: RigController<1>> {
    run: Stepping<AxisRig<P>, C, 1, AXIS_NX>,
    h: f64,
    x_h: f64,
}

impl<P: ActuatorPlant, C: RigController<1>> Bench for Session<P, C> {
    fn apply(&mut self, input: &Input) {
        let n0 = self.run.tick();
        let n1 = input.tick as usize;
        if n1 <= n0 || self.run.done() {
            return;
        }
        let (t0, t1) = (n0 as f64 * self.h, n1 as f64 * self.h);
        let x_h0 = self.x_h;
        let rig = self.run.rig_mut();
        if let Human::Impedance { motion, .. } = &mut rig.human {
            *motion = Motion { offset: x_h0, ramp_delta: input.x_h - x_h0, ramp_start: t0, ramp_end: t1, ..Motion::default() };
        }
        rig.axis.payloads[0] = (input.payload > 0.0).then_some(Payload { mass: input.payload, attach: 0.0, detach: f64::INFINITY });
        rig.axis.walls[0] = input.wall.map(|w| Wall { position: w.position, side: if w.above { 1.0 } else { -1.0 }, stiffness: w.stiffness, damping: w.damping });
        // rig_mut rebuilt the step from the rig before these changes: once more after them.
        let _ = self.run.rig_mut();
        self.run.advance(n1);
        self.x_h = input.x_h;
    }
    fn trace(&self) -> &Trace {
        self.run.trace()
    }
    fn tick(&self) -> usize {
        self.run.tick()
    }
    fn done(&self) -> bool {
        self.run.done()
    }
    fn diverged_at(&self) -> Option<f64> {
        self.run.diverged_at()
    }
    fn passivity_bound(&self) -> (f64, f64) {
        let l = self.run.ledger();
        (l.w0, l.tolerance())
    }
    fn supply_min(&self) -> f64 {
        self.run.ledger().supply.min_energy
    }
}

/// The scenario as the workbench runs it: a session of [`SESSION_S`], the
/// operator an arm at rest at x0, no timed payloads or walls.
pub fn workbench_scenario(sc: &Scenario) -> Scenario {
    let mut s = sc.clone();
    s.duration = SESSION_S;
    s.payload.clear();
    s.wall.clear();
    let (stiffness, damping) = match &s.human {
        HumanSpec::Impedance(i) => (i.stiffness, i.damping),
        HumanSpec::Force(_) => REFERENCE_ARM,
    };
    s.human = HumanSpec::Impedance(ImpedanceSpec { stiffness, damping, motion: Motion { offset: s.plant.x0, ..Motion::default() } });
    s
}

/// A session of the one-axis scenario `sc` ([`workbench_scenario`] of it):
/// its rig and controller as `Scenario::run` builds them, without the supervisor.
pub fn start(sc: &Scenario) -> Box<dyn Bench> {
    struct Rig<'a>(&'a Scenario);
    impl RigVisitor for Rig<'_> {
        type Out = Box<dyn Bench>;
        fn visit<P: ActuatorPlant + 'static, A: ActuatorModel + Copy + 'static>(self, rig: AxisRig<P>, model: A) -> Box<dyn Bench> {
            self.0.controller_with(model, self.0.controller_period(), Begin { sc: self.0, rig })
        }
    }
    struct Begin<'a, P> {
        sc: &'a Scenario,
        rig: AxisRig<P>,
    }
    impl<P: ActuatorPlant + 'static> ControllerVisitor for Begin<'_, P> {
        type Out = Box<dyn Bench>;
        fn visit<C: Reenable + 'static>(self, ctrl: C) -> Box<dyn Bench> {
            let cfg = self.sc.run_config();
            Box::new(Session { run: Stepping::new(self.rig, Single(ctrl), &cfg), h: cfg.h, x_h: self.sc.plant.x0 })
        }
    }
    let sc = workbench_scenario(sc);
    sc.visit_rig(Rig(&sc))
}

/// Runs a recorded session natively: the trace the page recorded from the same inputs.
pub fn replay(sc: &Scenario, inputs: &[Input]) -> Trace {
    let mut b = start(sc);
    for i in inputs {
        b.apply(i);
    }
    b.trace().clone()
}

/// The stability verdict (stability.rs, the default rules) of the last
/// `window_s` seconds of the session's trace.
pub fn verdict(b: &dyn Bench, window_s: f64) -> Verdict {
    let tr = b.trace();
    let col = |name: &str| tr.column(name).unwrap_or(&[]);
    let t = col("t");
    let from = t.partition_point(|&x| x < t.last().copied().unwrap_or(0.0) - window_s);
    let (fa, rf) = (&col("f_a")[from..], &col("rho_f_h")[from..]);
    let err: Vec<f64> = fa.iter().zip(rf).map(|(a, r)| a - r).collect();
    let bits: Vec<u32> = col("status")[from..].iter().map(|&x| x as u32).collect();
    let contact = tr.in_contact(from);
    classify(&t[from..], &err, rf, Some(&bits), Some(&contact), b.diverged_at().is_some(), 0.0, &Rules::default())
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::scenario::ScenarioText;

    fn scenario() -> Scenario {
        let text = std::fs::read_to_string(concat!(env!("CARGO_MANIFEST_DIR"), "/../../scenarios/hydraulic_free_load.toml")).unwrap();
        Scenario::from_toml(&text, "hydraulic_free_load.toml").unwrap()
    }

    #[test]
    fn pieces_with_the_hand_held_are_one_run() {
        // The operator's hand held at x0 through pieces of different
        // lengths, each ending on a controller tick (a merged step,
        // `sim.max_step`, never crosses one): the same bits as the
        // workbench scenario run in one go.
        let sc = scenario();
        let every = (sc.controller_period() / sc.sim.step).round() as u64;
        let mut short = workbench_scenario(&sc);
        short.duration = 0.5;
        let whole = short.run().trace;
        let mut b = start(&sc);
        let h = sc.sim.step;
        let end = (0.5 / h).round() as u64;
        let mut n = 0;
        for k in 0.. {
            n = (n + every * (1 + (k % 13))).min(end);
            b.apply(&Input { tick: n, x_h: sc.plant.x0, payload: 0.0, wall: None });
            if n == end {
                break;
            }
        }
        let got = b.trace();
        assert_eq!(got.len() + 1, whole.len()); // `run` adds the closing row
        for (name, _, v) in whole.columns() {
            assert_eq!(&v[..got.len()], got.column(name).unwrap(), "{name}");
        }
    }

    #[test]
    fn a_drag_against_a_wall_with_a_payload_is_passive() {
        let sc = scenario();
        let h = sc.sim.step;
        let ticks_per_ms = (1e-3 / h).round() as u64;
        let inputs: Vec<Input> = (1..=1500u64)
            .map(|k| {
                let t = k as f64 * 1e-3;
                let wall = (t > 0.6).then_some(WallInput { position: 0.03, stiffness: 1e6, damping: 1e3, above: true });
                Input { tick: k * ticks_per_ms, x_h: 0.05 * (t / 0.5).min(1.0), payload: if t > 0.3 { 20.0 } else { 0.0 }, wall }
            })
            .collect();
        let mut b = start(&sc);
        for i in &inputs {
            b.apply(i);
        }
        assert!(b.diverged_at().is_none());
        let (w0, tol) = b.passivity_bound();
        assert!(b.supply_min() >= -w0 - tol);
        let tr = b.trace();
        let x = tr.column("x_p").unwrap();
        let last = *x.last().unwrap();
        assert!(last > 0.02 && last < 0.0305, "x_p = {last}");
        assert_eq!(*tr.column("m_payload").unwrap().last().unwrap(), 20.0);
        assert_eq!(replay(&sc, &inputs), *tr);
        let _ = verdict(b.as_ref(), 0.5);
    }
}
