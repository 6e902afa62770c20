//! The control loop allocates nothing after setup: `tick` (interpolation, QP build and the
//! allocation-free solvers, warm starts included), `set_command` and `touchdown`.
use std::alloc::{GlobalAlloc, Layout, System};
use std::sync::atomic::{AtomicUsize, Ordering};
use walk_mpc::solver::{DualActiveSetSolver, HqpSolver};
use walk_mpc::*;

struct Counting;
static ALLOCS: AtomicUsize = AtomicUsize::new(0);
thread_local! {
    // Count only on the test's own thread (the harness allocates on others).
    static COUNTING: std::cell::Cell<bool> = const { std::cell::Cell::new(false) };
}

fn count() {
    if COUNTING.with(|c| c.get()) {
        ALLOCS.fetch_add(1, Ordering::Relaxed);
    }
}

unsafe impl GlobalAlloc for Counting {
    unsafe fn alloc(&self, l: Layout) -> *mut u8 {
        count();
        unsafe { System.alloc(l) }
    }
    unsafe fn dealloc(&self, p: *mut u8, l: Layout) {
        unsafe { System.dealloc(p, l) }
    }
    unsafe fn realloc(&self, p: *mut u8, l: Layout, n: usize) -> *mut u8 {
        count();
        unsafe { System.realloc(p, l, n) }
    }
}

#[global_allocator]
static GLOBAL: Counting = Counting;

fn walk_without_allocating<S: QpSolver>(mut pg: HerdtMpc<S>) {
    pg.set_command(VelocityCommand::new(0.2, 0.0, 0.1)).unwrap();
    for _ in 0..500 {
        pg.tick().unwrap();
    }
    COUNTING.with(|c| c.set(true));
    let before = ALLOCS.load(Ordering::Relaxed);
    let mut iterations = 0;
    for k in 0..6000 {
        if k == 2000 {
            pg.set_command(VelocityCommand::new(0.1, 0.05, -0.2))
                .unwrap();
        }
        let r = *pg.tick().unwrap();
        if let SupportKind::Single { support } = r.support.kind
            && r.support.time_in_phase >= r.support.duration.unwrap() - 1e-9
        {
            pg.touchdown(Touchdown {
                side: support.other(),
                pose: r.steps[0].pose,
            })
            .unwrap();
        }
        iterations = r.status.iterations;
    }
    let after = ALLOCS.load(Ordering::Relaxed);
    COUNTING.with(|c| c.set(false));
    assert_eq!(after - before, 0);
    assert!(iterations > 60);
}

#[test]
fn control_loop_allocates_nothing() {
    let cfg = WalkConfig::default().with_touchdown(TouchdownMode::External);
    let (n, m) = cfg.qp_dimensions();
    walk_without_allocating(
        HerdtMpc::new(cfg.clone(), HqpSolver::new(n, m), 0.0, 0.0, 0.0).unwrap(),
    );
    walk_without_allocating(
        HerdtMpc::new(cfg.clone(), DualActiveSetSolver::new(n, m), 0.0, 0.0, 0.0).unwrap(),
    );
    // The default generator (dual active set, warm-started, behind `MpcSolver`).
    walk_without_allocating(DefaultMpc::standing(cfg, 0.0, 0.0, 0.0).unwrap());
}
