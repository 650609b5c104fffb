//! Fixed-step integrators over a fixed-size state (no allocation).

/// Largest plant state any model here uses.
pub const NX: usize = 14;
/// Plant state vector; models use the first `n` entries.
pub type State = [f64; NX];

/// One classical Runge-Kutta 4 step of `dx/dt = f(t, x)` over `h`, in place.
#[inline]
pub fn rk4<F: FnMut(f64, &State, &mut State)>(mut f: F, t: f64, x: &mut State, h: f64, n: usize) {
    let mut k1 = [0.0; NX];
    let mut k2 = [0.0; NX];
    let mut k3 = [0.0; NX];
    let mut k4 = [0.0; NX];
    let mut tmp = [0.0; NX];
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
}
