//! Heap allocations per step of HRP-2 standing (counting global allocator).

use std::alloc::{GlobalAlloc, Layout, System};
use std::sync::atomic::{AtomicUsize, Ordering};

use walk_sim::sim::SimSettings;
use walk_sim::standing::standing_hrp2;
use walk_sim::terrain::Terrain;

struct Counting;
static ALLOCS: AtomicUsize = AtomicUsize::new(0);

unsafe impl GlobalAlloc for Counting {
    unsafe fn alloc(&self, layout: Layout) -> *mut u8 {
        ALLOCS.fetch_add(1, Ordering::Relaxed);
        unsafe { System.alloc(layout) }
    }
    unsafe fn dealloc(&self, ptr: *mut u8, layout: Layout) {
        unsafe { System.dealloc(ptr, layout) }
    }
    unsafe fn realloc(&self, ptr: *mut u8, layout: Layout, new_size: usize) -> *mut u8 {
        ALLOCS.fetch_add(1, Ordering::Relaxed);
        unsafe { System.realloc(ptr, layout, new_size) }
    }
}

#[global_allocator]
static GLOBAL: Counting = Counting;

fn allocations_per_step(terrain: &str) -> f64 {
    let urdf =
        std::path::PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../../models/hrp2/hrp2.urdf");
    let (mut sim, pd) = standing_hrp2(
        urdf,
        Terrain::by_name(terrain, 3).unwrap(),
        SimSettings::default(),
    )
    .unwrap();
    let mut tau = vec![0.0; sim.n_actuated()];
    for _ in 0..200 {
        pd.torques(&sim, &mut tau);
        sim.step(&tau).unwrap();
    }
    let n = 500;
    let before = ALLOCS.load(Ordering::Relaxed);
    for _ in 0..n {
        pd.torques(&sim, &mut tau);
        sim.step(&tau).unwrap();
    }
    (ALLOCS.load(Ordering::Relaxed) - before) as f64 / n as f64
}

#[test]
fn standing_steps_allocate_only_in_parry_manifolds() {
    let flat = allocations_per_step("flat");
    let gravel = allocations_per_step("gravel");
    println!("allocations per step: flat {flat:.2}, gravel {gravel:.2}");
    // parry's half-space manifold rebuilds its point list each call (one Vec per touching box);
    // everything of walk-sim's own is preallocated.
    assert!(flat <= 2.0, "flat: {flat} allocations per step");
    assert!(gravel <= 80.0, "gravel: {gravel} allocations per step");
}
