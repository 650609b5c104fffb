//! Servo valves as parts: the [`Valve`] a hydraulic cylinder
//! ([`super::HydraulicPlant`]) or motor ([`super::HydraulicMotorPlant`])
//! takes between its supply, its tank and its two chambers, the orifice law
//! and the spool the valve kinds share, and the registry of the kinds a
//! scenario names in `valve.kind`.
//!
//! A new valve is one file in this folder, `impl Valve for` its type, and
//! one line in the registry below (README, "Extending"). Every
//! kind takes the scenario's valve table (`k_v`, `dp_reg`, the spool) as
//! [`ValveParams`]; a valve that needs keys of its own adds them there.

/// Turbulent orifice flow q = k·sgn(Δp)·√|Δp| [m³/s], exact for
/// |Δp| ≥ `dp_reg` [Pa]; below it a cubic x(5 − x²)/4 in x = Δp/dp_reg
/// that joins the square-root law with the same value and slope (C¹) and
/// has a finite slope 1.25 k/√dp_reg at Δp = 0, as a real orifice that
/// turns laminar there. One square root on the usual path: the orifice is
/// on the critical path of every derivative evaluation (docs/numerics.md).
/// It is `k` times [`orifice_root`].
#[inline(always)]
pub fn orifice(k: f64, dp: f64, dp_reg: f64) -> f64 {
    k * orifice_root(dp, dp_reg)
}

/// The orifice law per unit gain, q/k: sgn(Δp)·√|Δp| for |Δp| ≥ `dp_reg`,
/// √dp_reg · x(5 − x²)/4 with x = Δp/dp_reg below. Branches on the sign
/// instead of a copysign after the root, so that on the usual path (a
/// port with more than `dp_reg` across it, the branch predicted) only the
/// square root lies between Δp and the flow.
#[inline(always)]
pub fn orifice_root(dp: f64, dp_reg: f64) -> f64 {
    if dp >= dp_reg {
        dp.sqrt()
    } else if dp <= -dp_reg {
        -(-dp).sqrt()
    } else {
        let x = dp / dp_reg;
        dp_reg.sqrt() * x * (5.0 - x * x) * 0.25
    }
}

/// Second-order spool: s̈ = ω²(u − s) − 2ζω ṡ, position limited to ±1 by
/// the sleeve (the command is already within ±1).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Spool {
    /// Natural frequency ω [rad/s]; `None` is an ideal spool (s = u).
    pub omega: Option<f64>,
    /// Damping ratio ζ [-].
    pub zeta: f64,
}

impl Spool {
    /// A spool of bandwidth `hz` [Hz] (ω = 2π·hz; 0 = ideal) and damping `zeta`,
    /// as the scenario files give it.
    pub fn from_hz(hz: f64, zeta: f64) -> Self {
        Self { omega: (hz > 0.0).then_some(2.0 * core::f64::consts::PI * hz), zeta }
    }

    /// The longest step [s] that resolves the spool's own response, 1/ω
    /// (RK4's local error on its mode ≈ (ωh)⁵/120 ≤ 1 %); any step for an
    /// ideal spool. Longer merged steps are stable on the pressure mode but
    /// not accurate on a fast spool: at ωh = 3.1 (a 1 kHz spool, 0.5 ms) a
    /// wall run's force error came out 0.106 against 0.077 converged
    /// (docs/numerics.md).
    #[inline]
    pub fn max_step(&self) -> f64 {
        self.omega.map_or(f64::INFINITY, |w| 1.0 / w)
    }

    /// (ṡ, s̈) for spool position `s`, velocity `sd`, command `u`.
    #[inline(always)]
    pub fn derivatives(&self, s: f64, sd: f64, u: f64) -> (f64, f64) {
        match self.omega {
            Some(w) => (sd, w * w * (u - s) - 2.0 * self.zeta * w * sd),
            None => (0.0, 0.0),
        }
    }
}

/// The pressures a valve connects [Pa, gauge]: the two chambers, supply and tank.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Pressures {
    pub p1: f64,
    pub p2: f64,
    pub p_s: f64,
    pub p_t: f64,
}

/// What a scenario's valve table gives every valve kind [SI].
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ValveParams {
    /// Flow gain per land at full opening [m³/(s·√Pa)].
    pub k_v: f64,
    /// Pressure drop below which orifice flow turns laminar [Pa].
    pub dp_reg: f64,
    /// Spool dynamics.
    pub spool: Spool,
}

/// A servo valve between supply, tank and the two chambers of an
/// actuator: its own states (a spool, ...), the opening they give, the
/// flows at an opening and pressures, and the stiffness those flows put on
/// the chamber pressures. It is on the hot path of every derivative
/// evaluation: the plants take it as a type parameter, so that each
/// implementation is compiled into them.
pub trait Valve: Copy + core::fmt::Debug + PartialEq {
    /// Number of its own states; the plant keeps them after the chamber pressures.
    const N: usize;
    /// The valve the scenario's valve table describes.
    fn from_params(p: &ValveParams) -> Self;
    /// Its states at rest, closed.
    fn init(&self, xv: &mut [f64]);
    /// Opening s ∈ [−1, 1] at its states `xv` under command `u` [-].
    fn opening(&self, xv: &[f64], u: f64) -> f64;
    /// Time derivatives of its states under command `u`.
    fn derivatives(&self, xv: &[f64], u: f64, d: &mut [f64]);
    /// The flows into chamber 1 (cap) and chamber 2 (rod) at opening `s`,
    /// each times a weight: (w1·q1, w2·q2) [m³/s × w]. A plant passes its
    /// β_i/V_i, which it has before the pressures' root is taken, so that
    /// the weight stays off the path from the pressure to its rate.
    fn flows_weighted(&self, s: f64, p: &Pressures, w1: f64, w2: f64) -> (f64, f64);
    /// The flows (q1, q2) [m³/s] at opening `s`.
    #[inline(always)]
    fn flows(&self, s: f64, p: &Pressures) -> (f64, f64) {
        self.flows_weighted(s, p, 1.0, 1.0)
    }
    /// The longest step [s] an explicit integrator can take against the
    /// stiffest pressure mode of chambers of stiffness `beta_over_v`
    /// (largest β/V_i) [Pa/m³] on this valve at opening `s` and command `u`,
    /// `extra_rate` [1/s] being any other rate of the same chambers
    /// (leakage): h ≤ 2/λ (RK4's real-axis limit is 2.79), and no longer
    /// than its spool resolves ([`Spool::max_step`]).
    fn max_stable_step(&self, beta_over_v: f64, s: f64, u: f64, p: &Pressures, extra_rate: f64) -> f64;
}

/// The valve kinds, one line each: `module::Type = "name"` declares the
/// file plant/valve/module.rs, and makes `Type` the valve of `valve.kind =
/// "name"` through [`AnyValve`], the type the scenarios build their plants
/// with. The first line is the default kind.
macro_rules! registry {
    ($($module:ident :: $ty:ident = $name:literal,)+) => {
        $(pub mod $module;)+
        $(pub use $module::$ty;)+

        /// The valve a scenario's `valve.kind` names (the registry above).
        #[derive(Debug, Clone, Copy, PartialEq)]
        pub enum AnyValve {
            $($ty($ty),)+
        }

        impl AnyValve {
            /// Every `valve.kind` a scenario may name; the first is the default.
            pub const KINDS: &'static [&'static str] = &[$($name),+];

            /// The valve of kind `kind` with parameters `p`; None for an unknown kind.
            pub fn new(kind: &str, p: &ValveParams) -> Option<Self> {
                match kind {
                    $($name => Some(Self::$ty(<$ty as Valve>::from_params(p))),)+
                    _ => None,
                }
            }
        }

        $(impl From<$ty> for AnyValve {
            fn from(v: $ty) -> Self {
                Self::$ty(v)
            }
        })+

        /// Each call goes to the kind's own; with one kind registered the
        /// match is compiled away, with several it is one predicted branch.
        impl Valve for AnyValve {
            // The most any kind needs; a kind with fewer leaves the rest at 0.
            const N: usize = {
                let mut n = 0;
                $(if <$ty as Valve>::N > n {
                    n = <$ty as Valve>::N;
                })+
                n
            };
            /// The default (first) kind.
            fn from_params(p: &ValveParams) -> Self {
                Self::new(Self::KINDS[0], p).expect("the first kind is registered")
            }
            fn init(&self, xv: &mut [f64]) {
                xv[..Self::N].fill(0.0);
                match self {
                    $(Self::$ty(v) => v.init(xv),)+
                }
            }
            #[inline(always)]
            fn opening(&self, xv: &[f64], u: f64) -> f64 {
                match self {
                    $(Self::$ty(v) => v.opening(xv, u),)+
                }
            }
            #[inline(always)]
            fn derivatives(&self, xv: &[f64], u: f64, d: &mut [f64]) {
                match self {
                    $(Self::$ty(v) => {
                        v.derivatives(xv, u, d);
                        d[<$ty as Valve>::N..Self::N].fill(0.0);
                    })+
                }
            }
            #[inline(always)]
            fn flows_weighted(&self, s: f64, p: &Pressures, w1: f64, w2: f64) -> (f64, f64) {
                match self {
                    $(Self::$ty(v) => v.flows_weighted(s, p, w1, w2),)+
                }
            }
            fn max_stable_step(&self, beta_over_v: f64, s: f64, u: f64, p: &Pressures, extra_rate: f64) -> f64 {
                match self {
                    $(Self::$ty(v) => v.max_stable_step(beta_over_v, s, u, p, extra_rate),)+
                }
            }
        }
    };
}

registry! {
    four_way::FourWay = "four_way",
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn orifice_is_sqrt_law_away_from_zero_and_odd() {
        let (k, reg) = (8.9e-8, 1e3);
        for &dp in &[1e5, 2e6, 6.8e6] {
            let q = orifice(k, dp, reg);
            assert!((q / (k * dp.sqrt()) - 1.0).abs() < 1e-4);
            assert_eq!(orifice(k, -dp, reg), -q);
        }
        assert_eq!(orifice(k, 0.0, reg), 0.0);
    }

    #[test]
    fn orifice_regularisation_is_c1_and_monotone() {
        let (k, reg) = (8.9e-8, 1e3);
        // value and slope meet at the joint
        let below = orifice(k, reg * (1.0 - 1e-9), reg);
        let above = orifice(k, reg, reg);
        assert!((below / above - 1.0).abs() < 1e-8);
        let slope = |dp: f64| (orifice(k, dp + 1e-3, reg) - orifice(k, dp - 1e-3, reg)) / 2e-3;
        let exact = 0.5 * k / reg.sqrt();
        assert!((slope(reg - 0.01) / exact - 1.0).abs() < 1e-4);
        assert!((slope(reg + 0.01) / exact - 1.0).abs() < 1e-4);
        assert!((slope(0.0) / (1.25 * k / reg.sqrt()) - 1.0).abs() < 1e-6);
        let mut last = f64::NEG_INFINITY;
        for i in -300..=300 {
            let q = orifice(k, i as f64 * 10.0, reg);
            assert!(q > last);
            last = q;
        }
    }
}
