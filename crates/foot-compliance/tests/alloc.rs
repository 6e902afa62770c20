//! The per-tick call allocates nothing after setup: a counting global allocator over whole
//! landings (swing, first contact, complying, touchdown, next lift-off).

mod common;

use std::alloc::{GlobalAlloc, Layout, System};
use std::cell::Cell;
use std::sync::atomic::{AtomicUsize, Ordering};

use common::{Bench, KnownTerrain, Terrain, run};
use foot_compliance::{
    FlatGround, FootLanding, Footprint, LandingEvent, LandingSettings, SoleGeometry, flat_pose,
};
use nalgebra::Point3;

struct Counting;
static ALLOCS: AtomicUsize = AtomicUsize::new(0);

thread_local! {
    // Only this test's thread counts: the harness's own threads may allocate meanwhile.
    static COUNT_HERE: Cell<bool> = const { Cell::new(false) };
}

fn count() {
    if COUNT_HERE.try_with(Cell::get).unwrap_or(false) {
        ALLOCS.fetch_add(1, Ordering::Relaxed);
    }
}

unsafe impl GlobalAlloc for Counting {
    unsafe fn alloc(&self, layout: Layout) -> *mut u8 {
        count();
        unsafe { System.alloc(layout) }
    }
    unsafe fn dealloc(&self, ptr: *mut u8, layout: Layout) {
        unsafe { System.dealloc(ptr, layout) }
    }
    unsafe fn realloc(&self, ptr: *mut u8, layout: Layout, new_size: usize) -> *mut u8 {
        count();
        unsafe { System.realloc(ptr, layout, new_size) }
    }
}

#[global_allocator]
static GLOBAL: Counting = Counting;

#[test]
fn update_allocates_nothing_after_setup() {
    let step = Footprint {
        x: 0.25,
        y: 0.0,
        yaw: 0.0,
        lift_off_time: 0.0,
        touchdown_time: 0.8,
    };
    // Stone under the heel (one contact, Eq. 17), then a step edge (two contacts, Eq. 18-19).
    let mut foot = FootLanding::new(
        "left_sole",
        SoleGeometry::hrp2(),
        LandingSettings::default(),
        &flat_pose(0.0, 0.0, 0.0, 0.0),
    )
    .unwrap();
    let mut bench = Bench::new(Terrain::Flat(0.0), flat_pose(0.0, 0.0, 0.0, 0.0));
    bench.stone = Some(Point3::new(0.15, -0.02, 0.015));
    let terrain = Terrain::Step {
        x_edge: 0.22,
        near: 0.0,
        far: -0.03,
    };
    let mut bench2 = Bench::new(terrain, flat_pose(0.0, 0.0, 0.0, 0.0));
    let mut foot2 = foot.clone();
    let ground = FlatGround::new(0.0);
    let known = KnownTerrain(terrain);
    foot.schedule_step(step).unwrap();
    foot2.schedule_step(step).unwrap();

    let mut touchdowns = 0;
    // The counter works: one allocation on this thread is seen.
    COUNT_HERE.with(|c| c.set(true));
    let probe = ALLOCS.load(Ordering::Relaxed);
    drop(std::hint::black_box(vec![1u8; 16]));
    assert_eq!(ALLOCS.load(Ordering::Relaxed) - probe, 1);
    let before = ALLOCS.load(Ordering::Relaxed);
    run(&mut foot, &mut bench, &ground, 0.0, 2000, |_, plan, _| {
        if let Some(LandingEvent::Touchdown(_)) = plan.event {
            touchdowns += 1;
        }
    });
    run(&mut foot2, &mut bench2, &known, 0.0, 3000, |_, plan, _| {
        if let Some(LandingEvent::Touchdown(_)) = plan.event {
            touchdowns += 1;
        }
    });
    let after = ALLOCS.load(Ordering::Relaxed);
    COUNT_HERE.with(|c| c.set(false));
    assert_eq!(touchdowns, 2);
    assert_eq!(after - before, 0, "allocations in 5000 ticks");
}
