//! The control loop allocates nothing after setup: a counting global allocator armed only
//! around `Controller::step`, over a flat walk with its lift-offs, landings and stop. The one
//! exception is the stack's workspace for a problem size it meets for the first time (a
//! contact set of a new count or rank), prepared once per size.

use std::alloc::{GlobalAlloc, Layout, System};
use std::sync::atomic::{AtomicBool, AtomicUsize, Ordering};

use foot_compliance::FlatGround;
use rough_walk::controller::{Controller, ControllerSettings, Sensors};
use rough_walk::walk::stand_on_terrain;
use walk_mpc::VelocityCommand;
use walk_sim::sim::{SimSettings, Simulator};
use walk_sim::terrain::{Terrain, TerrainSpec};

struct Counting;
static ALLOCS: AtomicUsize = AtomicUsize::new(0);
static ARMED: AtomicBool = AtomicBool::new(false);

unsafe impl GlobalAlloc for Counting {
    unsafe fn alloc(&self, layout: Layout) -> *mut u8 {
        if ARMED.load(Ordering::Relaxed) {
            ALLOCS.fetch_add(1, Ordering::Relaxed);
        }
        unsafe { System.alloc(layout) }
    }
    unsafe fn dealloc(&self, ptr: *mut u8, layout: Layout) {
        unsafe { System.dealloc(ptr, layout) }
    }
    unsafe fn realloc(&self, ptr: *mut u8, layout: Layout, new_size: usize) -> *mut u8 {
        if ARMED.load(Ordering::Relaxed) {
            ALLOCS.fetch_add(1, Ordering::Relaxed);
        }
        unsafe { System.realloc(ptr, layout, new_size) }
    }
}

#[global_allocator]
static GLOBAL: Counting = Counting;

#[test]
fn control_cycles_allocate_nothing_over_a_walk() {
    // The counter counts.
    ARMED.store(true, Ordering::Relaxed);
    let probe = std::hint::black_box(vec![1u8; 16]);
    ARMED.store(false, Ordering::Relaxed);
    assert!(ALLOCS.swap(0, Ordering::Relaxed) > 0 && probe.len() == 16);
    walk_allocating_nothing(ControllerSettings::default());
    // Without the joint-limit and upper-body posture levels and walk-mpc's state feedback.
    let mut open = ControllerSettings {
        joint_limit_horizon: None,
        upper_body_posture: None,
        ..ControllerSettings::default()
    };
    open.walk.com_feedback = 0.0;
    walk_allocating_nothing(open);
}

/// Walks 9 s on flat ground and asserts that no control cycle allocates (beyond the first
/// cycles of a new problem size).
fn walk_allocating_nothing(settings: ControllerSettings) {
    let urdf = concat!(env!("CARGO_MANIFEST_DIR"), "/../../models/hrp2/hrp2.urdf");
    let terrain = Terrain::new(&TerrainSpec::by_name("flat", 0).unwrap()).unwrap();
    let mut sim = Simulator::from_urdf(urdf, terrain, SimSettings::default()).unwrap();
    let q_ref = walk_sim::standing::half_sitting(sim.model());
    let mut q = q_ref.clone();
    let soles = [
        sim.model().frame_id(&settings.frames.soles[0]).unwrap(),
        sim.model().frame_id(&settings.frames.soles[1]).unwrap(),
    ];
    stand_on_terrain(sim.model(), sim.terrain(), &mut q, soles).unwrap();
    let nv = sim.model().nv;
    sim.set_state(&q, &vec![0.0; nv]).unwrap();
    sim.place_on_ground().unwrap();
    let (q0, v0) = (sim.q().as_slice().to_vec(), sim.v().as_slice().to_vec());
    let mut controller = Controller::new(sim.model(), &q0, &v0, &q_ref, settings).unwrap();
    let ground = FlatGround::new(controller.estimator().sole_pose(0).translation.z);
    let mut enc = sim.encoders();
    let mut tau = vec![0.0; sim.n_actuated()];
    let (mut cycles, mut touchdowns) = (0usize, 0usize);
    let (mut new_size_cycles, mut other_allocs) = (0usize, 0usize);
    let mut first = None;
    for k in 0..9000 {
        let t = sim.time();
        if k == 500 {
            controller
                .set_command(VelocityCommand::new(0.2, 0.0, 0.0))
                .unwrap();
        }
        if k == 7000 {
            controller.set_command(VelocityCommand::default()).unwrap();
        }
        sim.read_encoders(&mut enc);
        let imu = sim.imu().unwrap();
        let sensors = Sensors {
            encoders: &enc,
            imu: &imu,
            feet: sim.foot_contacts(),
            ground_truth: None,
        };
        let sizes = controller.stack().prepared_sizes();
        ALLOCS.store(0, Ordering::Relaxed);
        ARMED.store(true, Ordering::Relaxed);
        let out = controller.step(t, &sensors, &ground).unwrap();
        ARMED.store(false, Ordering::Relaxed);
        tau.copy_from_slice(out);
        let n = ALLOCS.load(Ordering::Relaxed);
        cycles += 1;
        if controller.stack().prepared_sizes() > sizes {
            new_size_cycles += 1;
        } else if n > 0 {
            other_allocs += n;
            if first.is_none() {
                first = Some((t, n, format!("{:?}", controller.events())));
            }
        }
        touchdowns += controller
            .events()
            .iter()
            .filter(|e| matches!(e, rough_walk::controller::ControlEvent::Touchdown(_)))
            .count();
        sim.step(&tau).unwrap();
    }
    assert!(touchdowns >= 6, "{touchdowns} touchdowns");
    assert_eq!(
        other_allocs, 0,
        "{other_allocs} allocations in {cycles} control cycles; first at {first:?}"
    );
    // New sizes are rare: the same contact sets recur step after step.
    assert!(
        new_size_cycles <= 10,
        "{new_size_cycles} cycles met a new problem size"
    );
}
