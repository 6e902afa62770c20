//! Pushing rows within capacity and solving within the sized shape allocate nothing.

use std::alloc::{GlobalAlloc, Layout, System};
use std::cell::Cell;
use std::sync::atomic::{AtomicUsize, Ordering};

use sot_hqp::solver::{Level, Settings, Workspace};

struct Counting;
static ALLOCATIONS: AtomicUsize = AtomicUsize::new(0);

thread_local! {
    /// Only the test's own thread is counted (the test harness allocates on others).
    static COUNTING: Cell<bool> = const { Cell::new(false) };
}

fn count() {
    if COUNTING.with(|c| c.get()) {
        ALLOCATIONS.fetch_add(1, Ordering::SeqCst);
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

/// Deterministic pseudo-random numbers in [-1, 1] without allocating.
fn next(state: &mut u64) -> f64 {
    *state = state
        .wrapping_mul(6364136223846793005)
        .wrapping_add(1442695040888963407);
    ((*state >> 11) as f64 / (1u64 << 53) as f64) * 2.0 - 1.0
}

fn fill(levels: &mut [Level], seed: u64, row: &mut [f64]) {
    let mut s = seed;
    let n = row.len();
    for (k, level) in levels.iter_mut().enumerate() {
        level.clear();
        for i in 0..level.capacity() {
            for a in row.iter_mut() {
                *a = next(&mut s);
            }
            match (k + i) % 4 {
                0 => level.push_eq(row, next(&mut s)).unwrap(),
                1 => level.push_ineq(row, -0.5, 0.5 + next(&mut s)).unwrap(),
                2 => level.push_bound(i % n, -0.2, f64::INFINITY).unwrap(),
                _ => level
                    .push_ineq(row, f64::NEG_INFINITY, 0.1 * next(&mut s))
                    .unwrap(),
            }
        }
    }
}

#[test]
fn solve_and_push_allocate_nothing() {
    let n = 30;
    let caps = [12, 10, 8, 15];
    let mut levels: Vec<Level> = caps.iter().map(|&c| Level::with_capacity(n, c)).collect();
    let mut row = vec![0.0; n];
    let mut ws = Workspace::new(n, &caps);
    let settings = Settings::default();
    fill(&mut levels, 1, &mut row);
    ws.solve(&levels, &settings).unwrap();

    COUNTING.with(|c| c.set(true));
    let before = ALLOCATIONS.load(Ordering::SeqCst);
    let mut iterations = 0;
    for seed in 2..20 {
        fill(&mut levels, seed, &mut row);
        iterations += ws.solve(&levels, &settings).unwrap().iterations;
        // Fewer levels, then the full shape again (cold, since the shape changed).
        iterations += ws.solve(&levels[..2], &settings).unwrap().iterations;
        iterations += ws.solve(&levels, &settings).unwrap().iterations;
        // A level with fewer rows.
        levels[1].clear();
        iterations += ws.solve(&levels, &settings).unwrap().iterations;
    }
    let after = ALLOCATIONS.load(Ordering::SeqCst);
    COUNTING.with(|c| c.set(false));
    assert!(
        iterations > 72,
        "the solves did work: {iterations} iterations"
    );
    assert_eq!(after - before, 0, "allocations during push and solve");
}

#[path = "../benches/shared/problems.rs"]
mod problems;

/// The benchmark shapes, cold (benchmark (a) with the cold-start guess, and without it: 15
/// rows enter level 0 one at a time, each a tall-level update of level 1) and warm along the
/// changing sequence (c), allocate nothing.
#[test]
fn benchmark_solves_with_updates_allocate_nothing() {
    let a = problems::tsid_shape(1);
    let seq: Vec<Vec<Level>> = (0..5)
        .map(|s| problems::inverse_dynamics(2, 0.01 * s as f64))
        .collect();
    let mut wa = Workspace::new(a[0].n_vars(), &problems::capacities(&a));
    let mut wc = Workspace::new(problems::NVAR, &problems::capacities(&seq[0]));
    let settings = Settings::default();
    wa.solve(&a, &settings).unwrap();
    wa.reset_warm_start();
    wa.solve(&a, &settings.clone().cold_start_guess(false))
        .unwrap();
    wc.solve(&seq[0], &settings).unwrap();

    COUNTING.with(|c| c.set(true));
    let before = ALLOCATIONS.load(Ordering::SeqCst);
    let mut iterations = 0;
    let fresh = settings.clone().compare_level_data(false);
    let one_at_a_time = settings.clone().cold_start_guess(false);
    for (s, levels) in seq.iter().enumerate() {
        wa.reset_warm_start();
        iterations += wa.solve(&a, &settings).unwrap().iterations;
        wa.reset_warm_start();
        iterations += wa.solve(&a, &one_at_a_time).unwrap().iterations;
        // Half of the sequence without the data comparison.
        let cs = if s % 2 == 0 { &settings } else { &fresh };
        iterations += wc.solve(levels, cs).unwrap().iterations;
    }
    let after = ALLOCATIONS.load(Ordering::SeqCst);
    COUNTING.with(|c| c.set(false));
    assert!(
        iterations >= 5 * (2 + 16),
        "the solves did work: {iterations} iterations"
    );
    assert_eq!(after - before, 0, "allocations during the solves");
}
