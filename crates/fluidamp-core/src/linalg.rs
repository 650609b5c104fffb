//! Small dense linear algebra for n-DOF controllers: fixed-size arrays,
//! no heap, no panics. N is the number of degrees of freedom (2 for the
//! paper's rig), so Gaussian elimination is as fast as anything fancier.

// Index loops over the N×N arrays read like the equations they implement.
#![allow(clippy::needless_range_loop)]

/// y = A x.
#[inline]
pub fn mat_vec<const N: usize>(a: &[[f64; N]; N], x: &[f64; N]) -> [f64; N] {
    let mut y = [0.0; N];
    for i in 0..N {
        let mut s = 0.0;
        for j in 0..N {
            s += a[i][j] * x[j];
        }
        y[i] = s;
    }
    y
}

/// y = Aᵀ x.
#[inline]
pub fn mat_t_vec<const N: usize>(a: &[[f64; N]; N], x: &[f64; N]) -> [f64; N] {
    let mut y = [0.0; N];
    for j in 0..N {
        let mut s = 0.0;
        for i in 0..N {
            s += a[i][j] * x[i];
        }
        y[j] = s;
    }
    y
}

/// Aᵀ.
#[inline]
pub fn transpose<const N: usize>(a: &[[f64; N]; N]) -> [[f64; N]; N] {
    let mut t = [[0.0; N]; N];
    for i in 0..N {
        for j in 0..N {
            t[i][j] = a[j][i];
        }
    }
    t
}

/// xᵀ A x.
#[inline]
pub fn quad_form<const N: usize>(a: &[[f64; N]; N], x: &[f64; N]) -> f64 {
    dot(x, &mat_vec(a, x))
}

/// xᵀ y.
#[inline]
pub fn dot<const N: usize>(x: &[f64; N], y: &[f64; N]) -> f64 {
    let mut s = 0.0;
    for i in 0..N {
        s += x[i] * y[i];
    }
    s
}

/// Solves A x = b by Gaussian elimination with partial pivoting.
/// `None` if A is singular to working precision or not finite.
pub fn solve<const N: usize>(a: &[[f64; N]; N], b: &[f64; N]) -> Option<[f64; N]> {
    let mut m = *a;
    let mut x = *b;
    let mut scale = 0.0f64;
    for row in m.iter() {
        for v in row.iter() {
            scale = scale.max(v.abs());
        }
    }
    if !(scale.is_finite() && scale > 0.0) {
        return None;
    }
    for c in 0..N {
        let mut p = c;
        for r in c + 1..N {
            if m[r][c].abs() > m[p][c].abs() {
                p = r;
            }
        }
        if m[p][c].abs() <= 1e-14 * scale {
            return None;
        }
        m.swap(c, p);
        x.swap(c, p);
        for r in c + 1..N {
            let f = m[r][c] / m[c][c];
            for k in c..N {
                m[r][k] -= f * m[c][k];
            }
            x[r] -= f * x[c];
        }
    }
    for c in (0..N).rev() {
        let mut s = x[c];
        for k in c + 1..N {
            s -= m[c][k] * x[k];
        }
        x[c] = s / m[c][c];
    }
    if x.iter().all(|v| v.is_finite()) {
        Some(x)
    } else {
        None
    }
}

/// Whether a symmetric matrix is positive definite (Cholesky succeeds).
pub fn is_spd<const N: usize>(a: &[[f64; N]; N]) -> bool {
    let mut l = [[0.0; N]; N];
    for i in 0..N {
        for j in 0..=i {
            if !(a[i][j].is_finite()) || (a[i][j] - a[j][i]).abs() > 1e-12 * (a[i][j].abs() + a[j][i].abs()) {
                return false;
            }
            let mut s = a[i][j];
            for k in 0..j {
                s -= l[i][k] * l[j][k];
            }
            if i == j {
                if s <= 0.0 {
                    return false;
                }
                l[i][i] = libm::sqrt(s);
            } else {
                l[i][j] = s / l[j][j];
            }
        }
    }
    true
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn solve_recovers_a_known_solution_and_refuses_singular() {
        let a = [[4.0, 1.0, 0.5], [1.0, 3.0, -0.2], [0.0, 2.0, 5.0]];
        let x = [1.0, -2.0, 0.25];
        let b = mat_vec(&a, &x);
        let y = solve(&a, &b).unwrap();
        for i in 0..3 {
            assert!((y[i] - x[i]).abs() < 1e-14);
        }
        assert!(solve(&[[1.0, 2.0], [2.0, 4.0]], &[1.0, 1.0]).is_none());
        assert!(solve(&[[f64::NAN, 0.0], [0.0, 1.0]], &[1.0, 1.0]).is_none());
        // pivoting: a zero leading entry is fine
        let y = solve(&[[0.0, 1.0], [1.0, 0.0]], &[3.0, 4.0]).unwrap();
        assert_eq!(y, [4.0, 3.0]);
    }

    #[test]
    fn transpose_product_and_spd() {
        let a = [[1.0, 2.0], [3.0, 4.0]];
        assert_eq!(mat_t_vec(&a, &[1.0, 1.0]), [4.0, 6.0]);
        assert!(is_spd(&[[2.0, -1.0], [-1.0, 2.0]]));
        assert!(!is_spd(&[[1.0, 2.0], [2.0, 1.0]]));
        assert!(!is_spd(&[[1.0, 0.1], [0.0, 1.0]]));
    }
}
