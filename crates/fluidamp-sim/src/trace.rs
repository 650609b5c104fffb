//! Recorded time series, one column per signal, SI units, from one column
//! registry ([`REGISTRY`]: name, unit, description) for every rig.
//!
//! A column is global (time, energies, status), per axis (joint space,
//! or the axis' actuator in its own coordinate) or per handle coordinate
//! (operator force, walls). On a one-axis rig the names are the bare ones
//! (`x_p`, `f_a`, ...) and the handle is the axis; on a rig of several axes
//! a per-axis column is `{name}_{axis}` (`f_a_pitch`, `x_p_reach`) and a
//! handle column `{name}_{x|y}`. A new signal is one registry entry.

use crate::rig::AxisInfo;

/// Per-axis values of one row.
#[derive(Debug, Clone, Copy, Default)]
pub struct AxisRow {
    pub q: f64,
    pub qd: f64,
    pub tau_h: f64,
    pub rho_tau_h: f64,
    pub tau_a: f64,
    pub tau_env: f64,
    pub x_a: f64,
    pub f_a: f64,
    pub f_d: f64,
    pub u: f64,
    pub spool: f64,
    pub p1: f64,
    pub p2: f64,
    pub q1: f64,
    pub x_v: f64,
    pub v_v: f64,
    pub v_hat: f64,
    pub c_v: f64,
    pub e_port: f64,
}

/// Per-handle-coordinate values of one row.
#[derive(Debug, Clone, Copy, Default)]
pub struct HandleRow {
    pub p: f64,
    pub pd: f64,
    pub f_h: f64,
    pub f_wall: f64,
}

/// One recorded instant.
#[derive(Debug, Clone, Copy, Default)]
pub struct Row<'a> {
    pub t: f64,
    pub m_payload: f64,
    pub supply: f64,
    pub storage: f64,
    pub controller: f64,
    pub discretisation: f64,
    pub friction: f64,
    pub closure: f64,
    pub kinetic: f64,
    pub virtual_kinetic: f64,
    pub fluid: f64,
    pub status: f64,
    pub axes: &'a [AxisRow],
    pub handle: &'a [HandleRow],
}

/// Where a column lives.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Scope {
    /// One column; `both` = false: only on rigs of several axes.
    Global { both: bool },
    /// One column per axis; `both` = false: only on rigs of several axes
    /// (on one axis it repeats another column, e.g. x_a = x_p).
    Axis { both: bool },
    /// One column per handle coordinate; on one axis only where `both`.
    Handle { both: bool },
}

/// A registry entry.
#[derive(Debug, Clone, Copy)]
pub struct Column {
    pub name: &'static str,
    /// Unit on a prismatic axis (and of every global/handle column), and on a revolute one.
    pub unit: &'static str,
    pub unit_rotary: &'static str,
    pub doc: &'static str,
    pub scope: Scope,
    get: fn(&Row, usize) -> f64,
}

const fn g(name: &'static str, unit: &'static str, doc: &'static str, get: fn(&Row, usize) -> f64) -> Column {
    Column { name, unit, unit_rotary: unit, doc, scope: Scope::Global { both: true }, get }
}
const fn g_multi(name: &'static str, unit: &'static str, doc: &'static str, get: fn(&Row, usize) -> f64) -> Column {
    Column { name, unit, unit_rotary: unit, doc, scope: Scope::Global { both: false }, get }
}
const fn a(name: &'static str, unit: &'static str, unit_rotary: &'static str, doc: &'static str, get: fn(&Row, usize) -> f64) -> Column {
    Column { name, unit, unit_rotary, doc, scope: Scope::Axis { both: true }, get }
}
const fn a_multi(name: &'static str, unit: &'static str, unit_rotary: &'static str, doc: &'static str, get: fn(&Row, usize) -> f64) -> Column {
    Column { name, unit, unit_rotary, doc, scope: Scope::Axis { both: false }, get }
}
const fn h(name: &'static str, unit: &'static str, both: bool, doc: &'static str, get: fn(&Row, usize) -> f64) -> Column {
    Column { name, unit, unit_rotary: unit, doc, scope: Scope::Handle { both }, get }
}

/// Every column, in trace order.
pub const REGISTRY: &[Column] = &[
    g("t", "s", "time", |r, _| r.t),
    a("x_p", "m", "rad", "plant (joint) position", |r, i| r.axes[i].q),
    a("v_p", "m/s", "rad/s", "plant (joint) velocity", |r, i| r.axes[i].qd),
    a("f_a", "N", "N", "actuator force, in the actuator's own coordinate (true)", |r, i| r.axes[i].f_a),
    a("f_h", "N", "N*m", "human force on the axis, tau_h = J_h^T f_h (true)", |r, i| r.axes[i].tau_h),
    a("rho_f_h", "N", "N*m", "desired force rho*F_h (rho*tau_h)", |r, i| r.axes[i].rho_tau_h),
    a("f_d_ctrl", "N", "N", "desired actuator force the controller computed from the measurements", |r, i| r.axes[i].f_d),
    a("f_env", "N", "N*m", "environment force incl. gravity, friction, payload, walls (all but operator and actuators)", |r, i| r.axes[i].tau_env),
    h("f_wall", "N", true, "wall contact force (on the handle)", |r, i| r.handle[i].f_wall),
    g("m_payload", "kg", "attached payload mass", |r, _| r.m_payload),
    a("u", "-", "-", "applied valve command", |r, i| r.axes[i].u),
    a("spool", "-", "-", "spool position", |r, i| r.axes[i].spool),
    a("p1", "Pa", "Pa", "cap-chamber (port-1) pressure", |r, i| r.axes[i].p1),
    a("p2", "Pa", "Pa", "rod-chamber (port-2) pressure", |r, i| r.axes[i].p2),
    a("q1", "m^3/s", "m^3/s", "flow into the cap chamber (port 1)", |r, i| r.axes[i].q1),
    a("x_v", "m", "rad", "virtual-mass position", |r, i| r.axes[i].x_v),
    a("v_v", "m/s", "rad/s", "virtual-mass velocity", |r, i| r.axes[i].v_v),
    a("v_e", "m/s", "rad/s", "coordination error v_p - v_v", |r, i| r.axes[i].qd - r.axes[i].v_v),
    a("v_p_hat", "m/s", "rad/s", "controller's velocity estimate", |r, i| r.axes[i].v_hat),
    a("c_v_ctrl", "N*s/m", "N*s/m", "virtual damping the controller applied: c_v plus the passivity controller's share", |r, i| r.axes[i].c_v),
    a("e_port_ctrl", "J", "J", "passivity observer's port energy int (rho F_h - F_a) dx_p from the measurements", |r, i| r.axes[i].e_port),
    g("supply_j", "J", "integral of P_total", |r, _| r.supply),
    g("storage_j", "J", "W - W(0)", |r, _| r.storage),
    g("controller_j", "J", "controller term D", |r, _| r.controller),
    g("discretisation_j", "J", "virtual-mass discretisation energy E_disc", |r, _| r.discretisation),
    g("friction_j", "J", "energy removed by friction", |r, _| r.friction),
    g("closure_j", "J", "ledger closure residual S - (W - W0 - D - E_disc)", |r, _| r.closure),
    g("status", "-", "controller status bits", |r, _| r.status),
    a_multi("x_a", "m", "m", "actuator coordinate (cylinder L(theta) - l_mid, rack r - r_mid)", |r, i| r.axes[i].x_a),
    a_multi("tau_a", "N", "N*m", "actuator force on the joint J_a^T F_a (true)", |r, i| r.axes[i].tau_a),
    h("handle", "m", false, "handle position (world frame)", |r, i| r.handle[i].p),
    h("handle_v", "m/s", false, "handle velocity", |r, i| r.handle[i].pd),
    h("handle_f_h", "N", false, "operator force on the handle (true)", |r, i| r.handle[i].f_h),
    g_multi("kinetic_j", "J", "kinetic energy of the rig's own inertia 1/2 qd^T M qd", |r, _| r.kinetic),
    g_multi("virtual_kinetic_j", "J", "virtual kinetic energy 1/2 qd_v^T M_v qd_v", |r, _| r.virtual_kinetic),
    g_multi("fluid_j", "J", "fluid-spring storage by the controller's model, all actuators", |r, _| r.fluid),
];

/// The columns of a rig with axes `axes`: (name, unit, description, registry index, axis index).
pub fn layout(axes: &[AxisInfo]) -> Vec<(String, &'static str, &'static str, usize, usize)> {
    let one = axes.len() == 1;
    let mut out = Vec::new();
    for (k, c) in REGISTRY.iter().enumerate() {
        match c.scope {
            Scope::Global { both } => {
                if both || !one {
                    out.push((c.name.to_string(), c.unit, c.doc, k, 0));
                }
            }
            Scope::Axis { both } | Scope::Handle { both } => {
                let per_axis = matches!(c.scope, Scope::Axis { .. });
                let unit = |ax: &AxisInfo| if per_axis && ax.rotary { c.unit_rotary } else { c.unit };
                if one && both {
                    out.push((c.name.to_string(), unit(&axes[0]), c.doc, k, 0));
                } else if !one {
                    for (i, ax) in axes.iter().enumerate() {
                        out.push((format!("{}_{}", c.name, if per_axis { ax.name } else { ax.handle }), unit(ax), c.doc, k, i));
                    }
                }
            }
        }
    }
    out
}

/// A run's recorded signals (struct of arrays).
#[derive(Debug, Clone)]
pub struct Trace {
    names: Vec<String>,
    units: Vec<&'static str>,
    docs: Vec<&'static str>,
    getters: Vec<(fn(&Row, usize) -> f64, usize)>,
    data: Vec<Vec<f64>>,
}

/// Equal names, units and values (the getters follow from the names).
impl PartialEq for Trace {
    fn eq(&self, o: &Self) -> bool {
        self.names == o.names && self.units == o.units && self.data == o.data
    }
}

impl Trace {
    /// The trace of a rig with axes `axes`, room for `n` rows in every
    /// column (pushing within it never allocates).
    pub fn new(axes: &[AxisInfo], n: usize) -> Self {
        let l = layout(axes);
        Self {
            names: l.iter().map(|c| c.0.clone()).collect(),
            units: l.iter().map(|c| c.1).collect(),
            docs: l.iter().map(|c| c.2).collect(),
            getters: l.iter().map(|c| (REGISTRY[c.3].get, c.4)).collect(),
            data: l.iter().map(|_| Vec::with_capacity(n)).collect(),
        }
    }

    /// Appends one row.
    #[inline]
    pub fn push(&mut self, r: &Row) {
        for (col, (get, i)) in self.data.iter_mut().zip(&self.getters) {
            col.push(get(r, *i));
        }
    }

    pub fn len(&self) -> usize {
        self.data.first().map_or(0, |c| c.len())
    }

    pub fn is_empty(&self) -> bool {
        self.len() == 0
    }

    /// Room for `rows` rows in every column, no more (a streamed run's chunk).
    pub fn shrink_to(&mut self, rows: usize) {
        for c in &mut self.data {
            c.shrink_to(rows);
        }
    }

    /// Drops every row, keeping the columns and their room (a streamed
    /// run's trace after each chunk is handed out: no new allocation).
    pub fn clear(&mut self) {
        for c in &mut self.data {
            c.clear();
        }
    }

    /// The values of column `name`.
    pub fn column(&self, name: &str) -> Option<&[f64]> {
        self.names.iter().position(|c| c == name).map(|i| self.data[i].as_slice())
    }

    /// Whether a wall touches the tool in each row from `from` on
    /// ([`in_contact`] of the trace's columns).
    pub fn in_contact(&self, from: usize) -> Vec<bool> {
        in_contact(self.names.iter().map(String::as_str).zip(self.data.iter().map(Vec::as_slice)), from, self.len())
    }

    /// (name, unit, values) for every column.
    pub fn columns(&self) -> impl Iterator<Item = (&str, &'static str, &[f64])> {
        self.names.iter().zip(&self.units).zip(&self.data).map(|((n, u), v)| (n.as_str(), *u, v.as_slice()))
    }

    /// (name, "description [unit]") for every column.
    pub fn descriptions(&self) -> Vec<(String, String)> {
        self.names.iter().zip(&self.docs).zip(&self.units).map(|((n, d), u)| (n.clone(), format!("{d} [{u}]"))).collect()
    }

    /// The trace as owned (name, unit, values) triples.
    pub fn into_columns(self) -> Vec<(String, String, Vec<f64>)> {
        self.names.into_iter().zip(self.units).zip(self.data).map(|((n, u), v)| (n, u.to_string(), v)).collect()
    }
}

/// Whether a wall touches the tool in each of rows `from..len` of a
/// trace's (name, values) columns: any `f_wall` column (`f_wall_x`,
/// `f_wall_y` on the arm) non-zero. The stability verdict's impacts
/// (stability.rs) read it, in a run and in a sweep's re-classification.
pub fn in_contact<'a>(cols: impl Iterator<Item = (&'a str, &'a [f64])>, from: usize, len: usize) -> Vec<bool> {
    let walls: Vec<&[f64]> = cols.filter(|(n, _)| *n == "f_wall" || n.starts_with("f_wall_")).map(|(_, d)| d).collect();
    (from..len).map(|k| walls.iter().any(|w| w[k] != 0.0)).collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn names_are_unique_on_one_and_two_axes() {
        let one = [AxisInfo { name: "x", rotary: false, handle: "x" }];
        let two = [AxisInfo { name: "pitch", rotary: true, handle: "x" }, AxisInfo { name: "reach", rotary: false, handle: "y" }];
        for axes in [&one[..], &two[..]] {
            let l = layout(axes);
            for (i, c) in l.iter().enumerate() {
                assert!(l[i + 1..].iter().all(|d| d.0 != c.0), "{}", c.0);
            }
        }
        let l = layout(&two);
        assert!(l.iter().any(|c| c.0 == "x_p_pitch" && c.1 == "rad"));
        assert!(l.iter().any(|c| c.0 == "f_h_pitch" && c.1 == "N*m"));
        assert!(l.iter().any(|c| c.0 == "handle_f_h_y" && c.1 == "N"));
    }

    #[test]
    fn one_axis_columns_keep_their_names_and_order() {
        let l = layout(&[AxisInfo { name: "x", rotary: false, handle: "x" }]);
        let names: Vec<&str> = l.iter().map(|c| c.0.as_str()).collect();
        assert_eq!(
            &names[..],
            &[
                "t", "x_p", "v_p", "f_a", "f_h", "rho_f_h", "f_d_ctrl", "f_env", "f_wall", "m_payload", "u", "spool", "p1", "p2", "q1", "x_v", "v_v", "v_e",
                "v_p_hat", "c_v_ctrl", "e_port_ctrl", "supply_j", "storage_j", "controller_j", "discretisation_j", "friction_j", "closure_j", "status"
            ]
        );
    }
}
