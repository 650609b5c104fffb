//! Events inside a step: contact onsets and releases, located; payload
//! switches, known in advance. Either is a kink or a jump of the
//! right-hand side, and a fixed-step integrator that steps over one drops
//! to first order in that step (the error then scales with h, not h⁴). So
//! a step holds its contact set (the right-hand side stays smooth: each
//! contact's spring-damper branch, or none, continued past its kink), ends
//! at the first switch, and the rest of the step goes on from there
//! (docs/numerics.md, "Events").
//!
//! The switch of a contact is the root, in the sub-step length τ, of the
//! rig's contact margin at the end of a trial step of τ from the step's
//! start (re-stepping; the margin is smooth in τ because the contact set is
//! held). The Illinois variant of regula falsi keeps a bracket [a, b], the
//! start's side at a, the switched side at b, until b − a ≤ [`TOL`] × the
//! step; the step then ends at b, just past the switch, so the next one
//! starts in the new contact set. Landing b − τ* past the root costs an
//! error of the acceleration jump times (b − τ*), ~1e-9 h: far below RK4's
//! own local error at any step used here.

/// Bracket width at which a switch counts as located, relative to the step.
pub const TOL: f64 = 1e-9;

/// Trial steps allowed to locate one switch (Illinois converges
/// superlinearly: about ten reach [`TOL`] from a step).
const MAX_ITERS: usize = 60;

/// Switches located in one step at most; past that the rest of the step
/// is taken with the contact set of its start (a contact chattering at its
/// kink would otherwise cost a root search each time).
const MAX_EVENTS: usize = 8;

/// What one stepped interval needs of its rig: the contact set at a state,
/// the margin from it, the payload switches (all the rig's [`StepEvents`]
/// on the step data it holds now), and a step of any length.
pub trait Stepping<const K: usize> {
    /// The model whose events end a step.
    type Events: StepEvents<K>;
    /// That model and its step data as they are now.
    fn events(&self) -> (&Self::Events, &<Self::Events as StepEvents<K>>::Step);
    /// The contact set at `x`.
    #[inline(always)]
    fn contacts(&mut self, x: &[f64; K]) -> u32 {
        let (m, st) = self.events();
        m.contacts(st, x)
    }
    /// How far `x` is from leaving `contacts` (≥ 0 in it, ≤ 0 past a switch).
    #[inline]
    fn margin(&mut self, contacts: u32, x: &[f64; K]) -> f64 {
        let (m, st) = self.events();
        m.contact_margin(st, contacts, x)
    }
    /// The first payload switch in (t0, t1).
    #[inline(always)]
    fn payload_switch(&mut self, t0: f64, t1: f64) -> Option<f64> {
        self.events().0.payload_switch(t0, t1)
    }
    /// One integrator step of `x` from `t` over `h` with `contacts` held;
    /// `whole` when it is the full interval the caller asked for (stage
    /// data made for it apply).
    fn step(&mut self, t: f64, h: f64, x: &mut [f64; K], contacts: u32, whole: bool);
}

/// What a model of K states says of the events that end a step: the
/// contact set at a state, how far a state is from leaving it, and the
/// payload switches. Defaults: no contacts and no payloads. The open-loop
/// driver's mechanics and the runner's rigs both are one (openloop.rs's
/// `Mechanics`, rig/mod.rs's `RigModel`).
pub trait StepEvents<const K: usize> {
    /// What stays fixed during one step: the payload set, and the contact
    /// set where it is held ([`StepEvents::hold_contacts`]); plain data.
    type Step: Copy;
    /// The step whose payload switching time is `t_event` [s], contacts
    /// judged at each evaluated state until held.
    fn step(&self, t_event: f64) -> Self::Step;
    /// Which contacts (walls, end stops) push at `x`, one bit each: the
    /// set a step holds.
    #[inline(always)]
    fn contacts(&self, _st: &Self::Step, _x: &[f64; K]) -> u32 {
        0
    }
    /// How far `x` is from leaving the contact set `contacts`: ≥ 0 while
    /// it is that set, ≤ 0 past a switch, continuous in `x` (its root is
    /// the switch [`advance`] locates).
    #[inline(always)]
    fn contact_margin(&self, _st: &Self::Step, _contacts: u32, _x: &[f64; K]) -> f64 {
        f64::INFINITY
    }
    /// Holds the contact set `contacts` in `st` for the evaluations of
    /// one step; a fresh step judges contacts at each state.
    #[inline(always)]
    fn hold_contacts(&self, _st: &mut Self::Step, _contacts: u32) {}
    /// The first payload attach or detach time in (t0, t1) [s]: a step
    /// ends there.
    #[inline(always)]
    fn payload_switch(&self, _t0: f64, _t1: f64) -> Option<f64> {
        None
    }
}

/// Advances `x` from `t` over `h` in steps that end at every payload
/// switch and every located contact switch; `contacts` is the contact set
/// at `x` ([`Stepping::contacts`]), the one at the end is returned (the
/// next step's, so that a runner evaluates it once a step). Without an
/// event inside, this is one step of `h` (`whole`).
#[inline(always)]
pub fn advance<S: Stepping<K>, const K: usize>(s: &mut S, t: f64, h: f64, x: &mut [f64; K], mut contacts: u32) -> u32 {
    let t_end = t + h;
    let tol = TOL * h;
    let mut ta = t;
    let mut events = 0;
    loop {
        // A switch within the tolerance of either end is taken at that end.
        let tb = match s.payload_switch(ta + tol, t_end - tol) {
            Some(ts) => ts,
            None => t_end,
        };
        let whole = ta == t && tb == t_end;
        let tau = if whole { h } else { tb - ta };
        // The state at the start of this part, for a root search.
        let x0 = *x;
        s.step(ta, tau, x, contacts, whole);
        let c1 = s.contacts(x);
        if c1 == contacts || events >= MAX_EVENTS {
            if tb == t_end {
                return c1;
            }
            ta = tb;
            contacts = c1;
            continue;
        }
        events += 1;
        let (b, xb, cb) = locate(s, ta, &x0, contacts, tau, *x, c1, tol);
        *x = xb;
        ta += b;
        contacts = cb;
        if b >= tau && tb == t_end {
            return cb;
        }
    }
}

/// The first contact switch in a step of `tau` from (`ta`, `x0`), which
/// the trial step `x1` (set `c1`) shows: (its sub-step length b, the state
/// there, its contact set), b at most `tol` past the switch.
#[allow(clippy::too_many_arguments)]
#[inline(never)] // rare: kept out of the stepping loop
fn locate<S: Stepping<K>, const K: usize>(s: &mut S, ta: f64, x0: &[f64; K], contacts: u32, tau: f64, x1: [f64; K], c1: u32, tol: f64) -> (f64, [f64; K], u32) {
    let (mut a, mut fa) = (0.0, s.margin(contacts, x0));
    let (mut b, mut fb, mut xb, mut cb) = (tau, s.margin(contacts, &x1), x1, c1);
    // Which end the last two iterates replaced (Illinois: halve the
    // other end's value when one end is kept twice).
    let mut last = 0i8;
    for _ in 0..MAX_ITERS {
        if b - a <= tol {
            break;
        }
        let mut c = if fa > fb { a + fa / (fa - fb) * (b - a) } else { 0.5 * (a + b) };
        if !(c > a && c < b) {
            c = 0.5 * (a + b);
        }
        let mut xc = *x0;
        s.step(ta, c, &mut xc, contacts, false);
        let cc = s.contacts(&xc);
        let fc = s.margin(contacts, &xc);
        if cc != contacts {
            (b, fb, xb, cb) = (c, fc, xc, cc);
            if last == -1 {
                fa *= 0.5;
            }
            last = -1;
        } else {
            (a, fa) = (c, fc);
            if last == 1 {
                fb *= 0.5;
            }
            last = 1;
        }
    }
    (b, xb, cb)
}
