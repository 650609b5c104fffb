//! Recorded time series, one column per signal, SI units.

use crate::ledger::{Ledger, LedgerSample};
use fluidamp_core::control::Output;

macro_rules! trace_columns {
    ($($name:ident : $doc:literal),* $(,)?) => {
        /// A run's recorded signals (struct of arrays).
        #[derive(Debug, Clone, Default)]
        pub struct Trace {
            $(#[doc = $doc] pub $name: Vec<f64>,)*
        }
        impl Trace {
            /// Column names with units, in a stable order.
            pub const COLUMNS: &'static [(&'static str, &'static str)] = &[$((stringify!($name), $doc)),*];
            pub fn with_capacity(n: usize) -> Self {
                Self { $($name: Vec::with_capacity(n),)* }
            }
            /// (name, values) for every column.
            pub fn columns(&self) -> Vec<(&'static str, &Vec<f64>)> {
                vec![$((stringify!($name), &self.$name)),*]
            }
        }
    };
}

trace_columns! {
    t: "time [s]",
    x_p: "plant position [m]",
    v_p: "plant velocity [m/s]",
    f_a: "actuator force [N]",
    f_h: "human force [N]",
    rho_f_h: "desired force rho*F_h [N]",
    f_d_ctrl: "desired force the controller computed from measured F_h [N]",
    f_env: "environment force incl. gravity, friction, payload, walls [N]",
    f_wall: "wall contact force [N]",
    m_payload: "attached payload mass [kg]",
    u: "applied valve command [-]",
    spool: "spool position [-]",
    p1: "cap-chamber pressure [Pa]",
    p2: "rod-chamber pressure [Pa]",
    q1: "flow into the cap chamber [m^3/s]",
    x_v: "virtual-mass position [m]",
    v_v: "virtual-mass velocity [m/s]",
    v_e: "coordination error v_p - v_v [m/s]",
    v_p_hat: "controller's velocity estimate [m/s]",
    c_v_ctrl: "virtual damping the controller applied: c_v plus the passivity controller's share [N*s/m]",
    e_port_ctrl: "passivity observer's port energy int (rho F_h - F_a) dx_p from the measurements [J]",
    supply_j: "integral of P_total [J]",
    storage_j: "W - W(0) [J]",
    controller_j: "controller term D [J]",
    discretisation_j: "virtual-mass discretisation energy E_disc [J]",
    friction_j: "energy removed by friction [J]",
    closure_j: "ledger closure residual [J]",
    status: "controller status bits [-]",
}

impl Trace {
    /// One row: the physical sample, the ledger, and the held controller output.
    pub fn push(&mut self, s: &LedgerSample, l: &Ledger, out: &Output) {
        self.t.push(s.t);
        self.x_p.push(s.x_p);
        self.v_p.push(s.v_p);
        self.f_a.push(s.f_a);
        self.f_h.push(s.f_h);
        self.rho_f_h.push(s.rho * s.f_h);
        self.f_d_ctrl.push(out.f_d);
        self.f_env.push(s.f_env);
        self.f_wall.push(s.f_wall);
        self.m_payload.push(s.m_payload);
        self.u.push(s.u);
        self.spool.push(s.spool);
        self.p1.push(s.p1);
        self.p2.push(s.p2);
        self.q1.push(s.q1);
        self.x_v.push(s.x_v);
        self.v_v.push(s.v_v);
        self.v_e.push(s.v_p - s.v_v);
        self.v_p_hat.push(out.v_p_hat);
        self.c_v_ctrl.push(out.c_v);
        self.e_port_ctrl.push(out.e_port);
        self.supply_j.push(l.supply.energy);
        self.storage_j.push(l.w - l.w0);
        self.controller_j.push(l.controller);
        self.discretisation_j.push(l.discretisation);
        self.friction_j.push(l.friction);
        self.closure_j.push(l.closure);
        self.status.push(out.status as f64);
    }

    pub fn len(&self) -> usize {
        self.t.len()
    }

    pub fn is_empty(&self) -> bool {
        self.t.is_empty()
    }
}
