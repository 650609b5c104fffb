//! A controller update allocates nothing: counted by a global allocator
//! that tallies the calls made on the current thread (tests run in
//! parallel threads, so a global count would see the others').
#![allow(unsafe_code)] // implementing GlobalAlloc is unsafe by definition

use std::alloc::{GlobalAlloc, Layout, System};
use std::cell::Cell;

use fluidamp_core::actuator::Sensed;
use fluidamp_core::control::{Controller, Coordination, CoordinationParams, Discretisation, ForceCheck, ForceTracking, ForceTrackingParams, Range, Supervised, SupervisorParams};
use fluidamp_core::estimator::ObserverParams;
use fluidamp_core::hydraulic::HydraulicModel;

struct Counting;

thread_local! {
    // const-initialised, no destructor: touching it never allocates.
    static ALLOCS: Cell<u64> = const { Cell::new(0) };
}

unsafe impl GlobalAlloc for Counting {
    unsafe fn alloc(&self, layout: Layout) -> *mut u8 {
        let _ = ALLOCS.try_with(|c| c.set(c.get() + 1));
        unsafe { System.alloc(layout) }
    }
    unsafe fn dealloc(&self, ptr: *mut u8, layout: Layout) {
        unsafe { System.dealloc(ptr, layout) }
    }
    unsafe fn realloc(&self, ptr: *mut u8, layout: Layout, new_size: usize) -> *mut u8 {
        let _ = ALLOCS.try_with(|c| c.set(c.get() + 1));
        unsafe { System.realloc(ptr, layout, new_size) }
    }
}

#[global_allocator]
static GLOBAL: Counting = Counting;

fn allocations() -> u64 {
    ALLOCS.with(|c| c.get())
}

const TS: f64 = 1e-3;

fn law() -> Coordination<HydraulicModel> {
    let m = HydraulicModel::new(4.91e-4, 3.78e-4, 0.12, 0.12, 1e9, 6.895e6, 0.0, 8.9e-8).unwrap();
    let obs = ObserverParams::new(20.0, 300.0).unwrap();
    Coordination::new(CoordinationParams::new(m, 3.0, 2.0, 400.0, 100.0, 0.9, obs, TS, Discretisation::Implicit).unwrap())
}

/// Samples that exercise every branch: motion, saturation, NaN, ±∞, bad dt.
fn sample(k: u32) -> (Sensed, f64) {
    let t = k as f64 * TS;
    let mut s = Sensed { x_p: 0.05 * (3.0 * t).sin(), f_a: 200.0 * (5.0 * t).cos(), f_h: 80.0 * (2.0 * t).sin(), p1: 4e6, p2: 3.5e6, p_s: 6.9e6 };
    let mut dt = TS;
    match k % 97 {
        13 => s.f_a = f64::NAN,
        29 => s.x_p = f64::INFINITY,
        41 => dt = -1.0,
        53 => s.f_h = 1e300,
        _ => {}
    }
    (s, dt)
}

#[test]
fn coordination_update_allocates_nothing() {
    let c = law();
    let mut st = c.init(&sample(0).0);
    let before = allocations();
    let mut acc = 0.0;
    for k in 1..20_000 {
        let (s, dt) = sample(k);
        acc += c.update(&mut st, &s, dt).u;
    }
    assert_eq!(allocations() - before, 0);
    assert!(acc.is_finite());
}

#[test]
fn supervised_update_and_reenable_allocate_nothing() {
    let mut p = SupervisorParams::new(TS);
    p.f_a = Range::new(-4000.0, 4000.0);
    p.max_rate_x_p = 2.0;
    p.stale_samples = 20;
    p.stuck_displacement = 2e-3;
    p.p_s_min = Some(5e6);
    p.force_check = Some(ForceCheck { a1: 4.91e-4, a2: 3.78e-4, p_ref: 0.0, tolerance: 100.0, samples: 3 });
    let c = Supervised::new(law(), p).unwrap();
    let mut st = c.init(&sample(0).0);
    let before = allocations();
    let mut acc = 0.0;
    for k in 1..20_000 {
        let (s, dt) = sample(k);
        acc += c.update(&mut st, &s, dt).u;
        if k % 500 == 0 {
            let _ = c.reenable(&mut st, &s);
        }
    }
    assert_eq!(allocations() - before, 0);
    assert!(acc.is_finite());
}

#[test]
fn the_counter_counts() {
    // Guard against a counter that silently reads zero.
    let before = allocations();
    let v: Vec<u64> = Vec::with_capacity(16);
    assert!(allocations() > before);
    drop(v);
}

#[test]
fn force_tracking_update_allocates_nothing_bare_and_supervised() {
    let m = HydraulicModel::new(4.91e-4, 3.78e-4, 0.12, 0.12, 1e9, 6.895e6, 0.0, 8.9e-8).unwrap();
    let obs = ObserverParams::new(20.0, 1000.0).unwrap();
    let p = ForceTrackingParams::new(m, 3.0, 300.0, 1e5, 1.0, obs, TS).unwrap().with_lead(1e-3, 100.0).unwrap();
    let bare = ForceTracking::new(p);
    let sup = Supervised::new(ForceTracking::new(p), SupervisorParams::new(TS)).unwrap();
    let mut a = bare.init(&sample(0).0);
    let mut b = sup.init(&sample(0).0);
    let before = allocations();
    let mut acc = 0.0;
    for k in 1..20_000 {
        let (s, dt) = sample(k);
        acc += bare.update(&mut a, &s, dt).u + sup.update(&mut b, &s, dt).u;
    }
    assert_eq!(allocations() - before, 0);
    assert!(acc.is_finite());
}
