//! Fixed-step integrators over a fixed-size state (no allocation).
//!
//! Every integrator is generic over the state length `K` (a const
//! generic): the 1-DOF runner uses [`State`] = `[f64; NX]`, the 2-DOF arm
//! (arm/runner.rs) a longer array. Only the first `n` entries are advanced.
//! Monomorphised for `K = NX` the code is what it was before the parameter
//! existed, so the 1-DOF stepping loop costs the same.

/// Largest plant state any 1-DOF model here uses.
pub const NX: usize = 14;
/// Plant state vector of the 1-DOF models; models use the first `n` entries.
pub type State = [f64; NX];

/// A right-hand side dx/dt = f(t, x) on a state of length `K` (default
/// [`NX`]). Closures are one; a struct that implements it with
/// `#[inline(always)]` gets its body inlined into every stage of the
/// integrator (a closure body called four times is usually left out of
/// line, and its stage states then go through memory).
pub trait Rhs<const K: usize = NX> {
    fn eval(&mut self, t: f64, x: &[f64; K], d: &mut [f64; K]);
}

impl<F: FnMut(f64, &[f64; K], &mut [f64; K]), const K: usize> Rhs<K> for F {
    #[inline(always)]
    fn eval(&mut self, t: f64, x: &[f64; K], d: &mut [f64; K]) {
        self(t, x, d)
    }
}

/// One classical Runge-Kutta 4 step of `dx/dt = f(t, x)` over `h`, in place.
#[inline]
pub fn rk4<F: FnMut(f64, &[f64; K], &mut [f64; K]), const K: usize>(mut f: F, t: f64, x: &mut [f64; K], h: f64, n: usize) {
    rk4_rhs(&mut f, t, x, h, n)
}

/// [`rk4`] for any [`Rhs`].
#[inline(always)]
pub fn rk4_rhs<F: Rhs<K>, const K: usize>(f: &mut F, t: f64, x: &mut [f64; K], h: f64, n: usize) {
    let mut f = move |t: f64, x: &[f64; K], d: &mut [f64; K]| f.eval(t, x, d);
    let mut k1 = [0.0; K];
    let mut k2 = [0.0; K];
    let mut k3 = [0.0; K];
    let mut k4 = [0.0; K];
    let mut tmp = [0.0; K];
    f(t, x, &mut k1);
    for i in 0..n {
        tmp[i] = x[i] + 0.5 * h * k1[i];
    }
    f(t + 0.5 * h, &tmp, &mut k2);
    for i in 0..n {
        tmp[i] = x[i] + 0.5 * h * k2[i];
    }
    f(t + 0.5 * h, &tmp, &mut k3);
    for i in 0..n {
        tmp[i] = x[i] + h * k3[i];
    }
    f(t + h, &tmp, &mut k4);
    for i in 0..n {
        x[i] += h / 6.0 * (k1[i] + 2.0 * k2[i] + 2.0 * k3[i] + k4[i]);
    }
}

/// One step of Heun's method (explicit trapezoid, second order, two
/// evaluations at t and t + h) of `dx/dt = f(t, x)` over `h`, in place.
#[inline]
pub fn rk2<F: FnMut(f64, &[f64; K], &mut [f64; K]), const K: usize>(mut f: F, t: f64, x: &mut [f64; K], h: f64, n: usize) {
    rk2_rhs(&mut f, t, x, h, n)
}

/// [`rk2`] for any [`Rhs`].
#[inline(always)]
pub fn rk2_rhs<F: Rhs<K>, const K: usize>(f: &mut F, t: f64, x: &mut [f64; K], h: f64, n: usize) {
    let mut k1 = [0.0; K];
    let mut k2 = [0.0; K];
    let mut tmp = [0.0; K];
    f.eval(t, x, &mut k1);
    for i in 0..n {
        tmp[i] = x[i] + h * k1[i];
    }
    f.eval(t + h, &tmp, &mut k2);
    for i in 0..n {
        x[i] += 0.5 * h * (k1[i] + k2[i]);
    }
}

/// Which fixed-step integrator advances the plant (docs/numerics.md
/// compares them against converged reference solutions).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Integrator {
    /// Classical Runge-Kutta 4: four derivative evaluations per step,
    /// fourth order, stable for |λh| ≲ 2.8 (the rig's 96 Hz fluid-spring
    /// mode has |λ| ≈ 600 1/s, so up to h ≈ 4 ms).
    Rk4,
    /// Heun's method: two evaluations per step, second order, stable for
    /// real |λh| < 2. Half the cost of RK4 for a 100× larger error at the
    /// same step (docs/numerics.md).
    Rk2,
    /// Implicit trapezoid (Crank-Nicolson), second order and A-stable, no
    /// numerical damping of the lightly damped fluid-spring mode. Solved by
    /// simplified Newton with a forward-difference Jacobian taken once per
    /// step: n + 1 evaluations for the Jacobian, one per iteration, and an
    /// n×n LU. For stiff regimes (valve port near zero pressure drop).
    Trapezoid,
}

/// An integrator with whatever scratch it needs between steps (none for
/// the explicit ones), so that stepping never allocates.
#[derive(Debug, Clone)]
pub struct Stepper {
    pub integrator: Integrator,
    /// Newton iterations of the last implicit step (diagnostics).
    pub newton_iters: u32,
}

impl Stepper {
    pub fn new(integrator: Integrator) -> Self {
        Self { integrator, newton_iters: 0 }
    }

    /// One step of `dx/dt = f(t, x)` over `h` on the first `n` states, in place.
    #[inline(always)]
    pub fn step<F: FnMut(f64, &[f64; K], &mut [f64; K]), const K: usize>(&mut self, f: F, t: f64, x: &mut [f64; K], h: f64, n: usize) {
        self.step_rhs(f, t, x, h, n)
    }

    /// [`Stepper::step`] for any [`Rhs`].
    #[inline(always)]
    pub fn step_rhs<F: Rhs<K>, const K: usize>(&mut self, mut f: F, t: f64, x: &mut [f64; K], h: f64, n: usize) {
        match self.integrator {
            Integrator::Rk4 => rk4_rhs(&mut f, t, x, h, n),
            Integrator::Rk2 => rk2_rhs(&mut f, t, x, h, n),
            Integrator::Trapezoid => self.newton_iters = trapezoid_rhs(&mut f, t, x, h, n),
        }
    }
}

/// Largest Newton iteration count of the trapezoid step.
const TRAPEZOID_MAX_ITERS: u32 = 4;

/// One implicit-trapezoid step, y = x + h/2 (f(t, x) + f(t + h, y)), in
/// place; returns the Newton iterations used.
///
/// Newton on G(y) = y − x − h/2 (f0 + f(y)) with J_G = I − h/2 ∂f/∂x taken
/// at (t, x) by forward differences (simplified Newton: the Jacobian of the
/// start of the step serves all iterations, which converges linearly at a
/// rate O(h) and costs one evaluation per iteration). The difference
/// increment of state j is 1.5e-8·max(|x_j|, 1e-3): √ε relative, with a
/// floor that suits SI states (m, m/s, Pa, J) starting at zero. Iterations
/// stop when every update is below 1e-13 of max(|y_j|, 1e-3).
pub fn trapezoid<F: FnMut(f64, &[f64; K], &mut [f64; K]), const K: usize>(mut f: F, t: f64, x: &mut [f64; K], h: f64, n: usize) -> u32 {
    trapezoid_rhs(&mut f, t, x, h, n)
}

/// [`trapezoid`] for any [`Rhs`].
pub fn trapezoid_rhs<F: Rhs<K>, const K: usize>(f: &mut F, t: f64, x: &mut [f64; K], h: f64, n: usize) -> u32 {
    let mut f = move |t: f64, x: &[f64; K], d: &mut [f64; K]| f.eval(t, x, d);
    let mut f0 = [0.0; K];
    f(t, x, &mut f0);
    // Jacobian of G at the start of the step, J_G = I − h/2 ∂f/∂x (row-major).
    let mut jg = [[0.0; K]; K];
    let mut xp = *x;
    let mut fp = [0.0; K];
    for j in 0..n {
        let dx = 1.5e-8 * x[j].abs().max(1e-3);
        xp[j] = x[j] + dx;
        f(t, &xp, &mut fp);
        xp[j] = x[j];
        for i in 0..n {
            jg[i][j] = -0.5 * h * (fp[i] - f0[i]) / dx;
        }
        jg[j][j] += 1.0;
    }
    let mut piv = [0usize; K];
    lu_factor(&mut jg, &mut piv, n);
    // Predictor: explicit Euler.
    let mut y = *x;
    for i in 0..n {
        y[i] = x[i] + h * f0[i];
    }
    let mut fy = [0.0; K];
    let mut iters = 0;
    while iters < TRAPEZOID_MAX_ITERS {
        iters += 1;
        f(t + h, &y, &mut fy);
        let mut r = [0.0; K];
        for i in 0..n {
            r[i] = -(y[i] - x[i] - 0.5 * h * (f0[i] + fy[i]));
        }
        lu_solve(&jg, &piv, &mut r, n);
        let mut done = true;
        for i in 0..n {
            y[i] += r[i];
            if r[i].abs() > 1e-13 * y[i].abs().max(1e-3) {
                done = false;
            }
        }
        if done {
            break;
        }
    }
    x[..n].copy_from_slice(&y[..n]);
    iters
}

/// In-place LU factorisation with partial pivoting of the leading n×n block.
#[allow(clippy::needless_range_loop)] // the textbook index loops over the leading n×n block
fn lu_factor<const K: usize>(a: &mut [[f64; K]; K], piv: &mut [usize; K], n: usize) {
    for k in 0..n {
        let mut p = k;
        for i in k + 1..n {
            if a[i][k].abs() > a[p][k].abs() {
                p = i;
            }
        }
        piv[k] = p;
        a.swap(k, p);
        let d = a[k][k];
        if d == 0.0 {
            continue; // singular column: leave it, the solve then yields inf and the step is flagged by the caller
        }
        for i in k + 1..n {
            let l = a[i][k] / d;
            a[i][k] = l;
            for j in k + 1..n {
                a[i][j] -= l * a[k][j];
            }
        }
    }
}

/// Solves A z = b with the factors of [`lu_factor`], b overwritten by z.
#[allow(clippy::needless_range_loop)] // the textbook index loops over the leading n entries
fn lu_solve<const K: usize>(lu: &[[f64; K]; K], piv: &[usize; K], b: &mut [f64; K], n: usize) {
    // The factors' rows are in the final pivot order: permute b first.
    for k in 0..n {
        b.swap(k, piv[k]);
    }
    for k in 0..n {
        for i in k + 1..n {
            b[i] -= lu[i][k] * b[k];
        }
    }
    for k in (0..n).rev() {
        let mut s = b[k];
        for j in k + 1..n {
            s -= lu[k][j] * b[j];
        }
        b[k] = s / lu[k][k];
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn rk4_is_fourth_order_on_harmonic_oscillator() {
        let err = |h: f64| {
            let mut x = [0.0; NX];
            x[0] = 1.0;
            let n = (1.0 / h).round() as usize;
            for k in 0..n {
                rk4(|_, x, d| { d[0] = x[1]; d[1] = -x[0]; }, k as f64 * h, &mut x, h, 2);
            }
            (x[0] - 1.0f64.cos()).abs()
        };
        let ratio = err(0.02) / err(0.01);
        assert!((14.0..18.0).contains(&ratio), "error ratio {ratio}, 16 expected for 4th order");
    }

    #[test]
    fn rk2_is_second_order_on_harmonic_oscillator() {
        let err = |h: f64| {
            let mut x = [0.0; NX];
            x[0] = 1.0;
            let n = (1.0 / h).round() as usize;
            for k in 0..n {
                rk2(|_, x, d| { d[0] = x[1]; d[1] = -x[0]; }, k as f64 * h, &mut x, h, 2);
            }
            (x[0] - 1.0f64.cos()).abs()
        };
        let ratio = err(0.02) / err(0.01);
        assert!((3.6..4.4).contains(&ratio), "error ratio {ratio}, 4 expected for 2nd order");
    }

    #[test]
    fn lu_solves_a_system_that_needs_pivoting() {
        let mut a = [[0.0; NX]; NX];
        let m = [[0.0, 2.0, 1.0], [1.0, 1.0, 0.0], [3.0, 0.0, 1.0]];
        for i in 0..3 {
            a[i][..3].copy_from_slice(&m[i]);
        }
        let z = [1.0, -2.0, 0.5];
        let mut b = [0.0; NX];
        for i in 0..3 {
            b[i] = (0..3).map(|j| m[i][j] * z[j]).sum();
        }
        let mut piv = [0; NX];
        lu_factor(&mut a, &mut piv, 3);
        lu_solve(&a, &piv, &mut b, 3);
        for i in 0..3 {
            assert!((b[i] - z[i]).abs() < 1e-14, "{:?}", &b[..3]);
        }
    }

    #[test]
    fn trapezoid_is_second_order_and_keeps_oscillator_amplitude() {
        let run = |h: f64| {
            let mut x = [0.0; NX];
            x[0] = 1.0;
            let n = (1.0 / h).round() as usize;
            for k in 0..n {
                trapezoid(|_, x, d| { d[0] = x[1]; d[1] = -x[0]; }, k as f64 * h, &mut x, h, 2);
            }
            x
        };
        let err = |h: f64| (run(h)[0] - 1.0f64.cos()).abs();
        let ratio = err(0.02) / err(0.01);
        assert!((3.6..4.4).contains(&ratio), "error ratio {ratio}, 4 expected for 2nd order");
        // A-stable without damping: the energy of an undamped oscillator stays.
        let x = run(0.3);
        assert!((x[0] * x[0] + x[1] * x[1] - 1.0).abs() < 1e-9);
    }

    #[test]
    fn trapezoid_is_stable_far_beyond_rk4_on_a_stiff_decay() {
        // λh = −50: RK4 explodes, the trapezoid decays (|R| = 24/26 < 1).
        let lam = -5e4;
        let h = 1e-3;
        let mut a = [0.0; NX];
        let mut b = [0.0; NX];
        a[0] = 1.0;
        b[0] = 1.0;
        for k in 0..20 {
            trapezoid(|_, x, d| d[0] = lam * x[0], k as f64 * h, &mut a, h, 1);
            rk4(|_, x, d| d[0] = lam * x[0], k as f64 * h, &mut b, h, 1);
        }
        assert!(a[0].abs() < 1.0);
        assert!(b[0].abs() > 1e10);
    }

    #[test]
    fn integrators_take_any_state_length_and_agree_with_the_default_one() {
        // The same oscillator in the first two entries of a 14- and a
        // 30-long state: bit-identical results from every integrator.
        let f14 = |_: f64, x: &State, d: &mut State| { d[0] = x[1]; d[1] = -x[0]; };
        let f30 = |_: f64, x: &[f64; 30], d: &mut [f64; 30]| { d[0] = x[1]; d[1] = -x[0]; };
        for integ in [Integrator::Rk4, Integrator::Rk2, Integrator::Trapezoid] {
            let (mut a, mut b) = ([0.0; NX], [0.0; 30]);
            a[0] = 1.0;
            b[0] = 1.0;
            let (mut sa, mut sb) = (Stepper::new(integ), Stepper::new(integ));
            for k in 0..100 {
                sa.step(f14, k as f64 * 0.01, &mut a, 0.01, 2);
                sb.step(f30, k as f64 * 0.01, &mut b, 0.01, 2);
            }
            assert_eq!((a[0], a[1]), (b[0], b[1]), "{integ:?}");
            assert!(b[2..].iter().all(|v| *v == 0.0));
        }
    }
}
