//! The simulator's stepping loop allocates nothing: a run allocates its
//! trace and command queue up front, so the number of allocations must not
//! depend on how many steps it takes. Counted by a global allocator that
//! tallies the calls made on the current thread (tests run in parallel
//! threads). Reads runner.rs; changes nothing in it.
#![allow(unsafe_code)] // implementing GlobalAlloc is unsafe by definition

use std::alloc::{GlobalAlloc, Layout, System};
use std::cell::Cell;

use fluidamp_sim::ScenarioText;
use fluidamp_sim::Scenario;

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

fn allocations_of(f: impl FnOnce()) -> u64 {
    let before = ALLOCS.with(|c| c.get());
    f();
    ALLOCS.with(|c| c.get()) - before
}

/// Allocations of one run of `text` lasting `duration` seconds.
fn run_allocations(text: &str, duration: f64) -> u64 {
    let mut sc = Scenario::from_toml(text, "scenario").unwrap();
    sc.duration = duration;
    allocations_of(|| {
        let r = sc.run();
        assert!(r.diverged_at.is_none());
        std::hint::black_box(r);
    })
}

#[test]
fn stepping_loop_allocates_nothing() {
    // The reference scenario (payload events, noise, delay, recording on),
    // and a fault scenario (injected faults, supervisor, supply-drop plant).
    for (name, text) in [
        ("hydraulic_free_load", include_str!("../../../scenarios/hydraulic_free_load.toml")),
        ("hydraulic_wall", include_str!("../../../scenarios/hydraulic_wall.toml")),
        ("faults/supply_drop", include_str!("../../../scenarios/faults/supply_drop.toml")),
        ("faults/stuck_encoder", include_str!("../../../scenarios/faults/stuck_encoder.toml")),
    ] {
        let short = run_allocations(text, 0.05);
        let long = run_allocations(text, 2.0);
        assert_eq!(short, long, "{name}: {short} allocations for 0.05 s, {long} for 2 s: the loop allocates");
        assert!(short > 0, "the counter must see the up-front allocations");
    }
}

#[test]
fn arm_stepping_loop_allocates_nothing() {
    // The one runner on the 2-DOF rig, both shipped scenarios.
    use fluidamp_sim::arm::ArmScenario;
    use fluidamp_sim::controller::Coupled;
    for (name, text) in [
        ("hydraulic_2dof_free_load", include_str!("../../../scenarios/hydraulic_2dof_free_load.toml")),
        ("hydraulic_2dof_wall", include_str!("../../../scenarios/hydraulic_2dof_wall.toml")),
    ] {
        let n = |duration: f64| {
            let mut sc = ArmScenario::from_toml(text, name).unwrap();
            sc.duration = duration;
            let (rig, ctrl, cfg) = (sc.rig(sc.pitch_plant(), sc.reach_plant()), Coupled(sc.controller().expect("a coordination table")), sc.run_config());
            allocations_of(|| {
                std::hint::black_box(fluidamp_sim::runner::run(rig, &ctrl, &cfg));
            })
        };
        let (short, long) = (n(0.05), n(1.0));
        assert_eq!(short, long, "{name}: {short} allocations for 0.05 s, {long} for 1 s: the loop allocates");
        assert!(short > 0);
    }
}
