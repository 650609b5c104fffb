//! A bare-metal-style consumer of fluidamp-core: no `std`, no `alloc`, its
//! own panic handler. It builds only while fluidamp-core stays that way.
#![no_std]

use fluidamp_core::actuator::Sensed;
use fluidamp_core::valve::{SpoolModel, ValveModel};
use fluidamp_core::control::{Controller, Coordination, CoordinationParams, Discretisation, Output, Supervised, SupervisorParams};
use fluidamp_core::estimator::ObserverParams;
use fluidamp_core::hydraulic::HydraulicModel;

/// A target has no unwinder and nowhere to print: stop here. Defining this
/// is what makes the build fail if `std` (which brings its own) is linked.
#[panic_handler]
fn panic(_: &core::panic::PanicInfo) -> ! {
    loop {}
}

/// Builds the reference-rig controller under supervision, runs `n`
/// updates on a fixed sample and returns the last valve command (NaN if
/// the parameters were rejected). Exported so the linker keeps the whole
/// update path in the library.
#[no_mangle]
pub extern "C" fn fluidamp_nostd_check(n: u32) -> f64 {
    let Ok(model) = HydraulicModel::new(4.91e-4, 3.78e-4, 0.12, 0.12, 1.0e9, 6.895e6, 0.0, 8.9e-8) else {
        return f64::NAN;
    };
    let Ok(obs) = ObserverParams::new(20.0, 300.0) else {
        return f64::NAN;
    };
    let Ok(valve) = SpoolModel::from_hz(100.0, 0.7).and_then(|s| ValveModel::new(s, 1e-4, 1e-3, 2, 0.0)) else {
        return f64::NAN;
    };
    let Ok(p) = CoordinationParams::new(model, 3.0, 2.0, 400.0, 100.0, 0.9, obs, 1e-3, Discretisation::Implicit).and_then(|p| p.with_valve(valve)) else {
        return f64::NAN;
    };
    let Ok(ctrl) = Supervised::new(Coordination::new(p), SupervisorParams::new(1e-3)) else {
        return f64::NAN;
    };
    let s = Sensed::new(0.0, 150.0, 50.0);
    let mut st = ctrl.init(&s);
    let mut u = 0.0;
    for _ in 0..n {
        u = ctrl.update(&mut st, &s, 1e-3).u;
    }
    u
}

/// The supervised hydraulic controller the C ABI ships.
pub type Ctrl = Supervised<Coordination<HydraulicModel>>;

/// One supervised update, as its own symbol: `make bench` links a
/// Cortex-M4F image from this entry alone and measures the code it reaches
/// and the deepest stack along its calls (bench/controller_bound.py).
#[no_mangle]
#[inline(never)]
pub fn fluidamp_nostd_update(ctrl: &Ctrl, st: &mut <Ctrl as Controller>::State, s: &Sensed, dt: f64) -> Output {
    ctrl.update(st, s, dt)
}
