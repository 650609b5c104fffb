//! Loader of the gzipped reference trajectories in
//! tests/data/hydraulic-open-loop/ (header t,u,x_p,v_p,p1,p2,f_a,q1,f_ext).
//! Kept gzipped: 4.7 MB instead of 12.5 MB, lossless, and flate2 is a
//! dev-dependency only.

use std::io::Read;

/// One reference file as columns, SI units.
#[derive(Debug, Clone, Default)]
pub struct RefData {
    pub t: Vec<f64>,
    pub u: Vec<f64>,
    pub x_p: Vec<f64>,
    pub v_p: Vec<f64>,
    pub p1: Vec<f64>,
    pub p2: Vec<f64>,
    pub f_a: Vec<f64>,
    pub q1: Vec<f64>,
    pub f_ext: Vec<f64>,
}

impl RefData {
    /// `tool` is "hopsan" or "rumoca", `case` "A" or "B".
    pub fn load(tool: &str, case: &str) -> RefData {
        let path = format!("{}/tests/data/hydraulic-open-loop/{tool}_case_{case}.csv.gz", env!("CARGO_MANIFEST_DIR"));
        let file = std::fs::File::open(&path).unwrap_or_else(|e| panic!("{path}: {e}"));
        let mut text = String::new();
        flate2::read::GzDecoder::new(file).read_to_string(&mut text).unwrap_or_else(|e| panic!("{path}: {e}"));
        let mut lines = text.lines();
        assert_eq!(lines.next(), Some("t,u,x_p,v_p,p1,p2,f_a,q1,f_ext"), "{path}: unexpected header");
        let mut d = RefData::default();
        for (i, line) in lines.enumerate() {
            let v: Vec<f64> = line.split(',').map(|s| s.parse().unwrap_or_else(|e| panic!("{path}:{}: {e}", i + 2))).collect();
            assert_eq!(v.len(), 9, "{path}:{}", i + 2);
            for (col, x) in [&mut d.t, &mut d.u, &mut d.x_p, &mut d.v_p, &mut d.p1, &mut d.p2, &mut d.f_a, &mut d.q1, &mut d.f_ext].into_iter().zip(v) {
                col.push(x);
            }
        }
        d
    }

    pub fn len(&self) -> usize {
        self.t.len()
    }
}

/// Largest absolute differences of x_p [m], v_p [m/s], p1, p2 [Pa], f_a [N].
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct MaxErr {
    pub x_p: f64,
    pub v_p: f64,
    pub p1: f64,
    pub p2: f64,
    pub f_a: f64,
}

impl MaxErr {
    /// Folds one sample's differences in.
    pub fn add(&mut self, d: &RefData, i: usize, x_p: f64, v_p: f64, p1: f64, p2: f64, f_a: f64) {
        self.x_p = self.x_p.max((x_p - d.x_p[i]).abs());
        self.v_p = self.v_p.max((v_p - d.v_p[i]).abs());
        self.p1 = self.p1.max((p1 - d.p1[i]).abs());
        self.p2 = self.p2.max((p2 - d.p2[i]).abs());
        self.f_a = self.f_a.max((f_a - d.f_a[i]).abs());
    }

    /// Between two reference files.
    pub fn between(a: &RefData, b: &RefData) -> MaxErr {
        let mut e = MaxErr::default();
        for i in 0..a.len() {
            e.add(b, i, a.x_p[i], a.v_p[i], a.p1[i], a.p2[i], a.f_a[i]);
        }
        e
    }

    /// Each error divided by its tolerance: ≤ 1 everywhere passes.
    pub fn worst_ratio(&self, tol: &MaxErr) -> f64 {
        (self.x_p / tol.x_p).max(self.v_p / tol.v_p).max(self.p1 / tol.p1).max(self.p2 / tol.p2).max(self.f_a / tol.f_a)
    }
}

impl std::fmt::Display for MaxErr {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(
            f,
            "x_p {:.3e} m, v_p {:.3e} m/s, p1 {:.3e} Pa, p2 {:.3e} Pa, f_a {:.3e} N",
            self.x_p,
            self.v_p,
            self.p1,
            self.p2,
            self.f_a
        )
    }
}
