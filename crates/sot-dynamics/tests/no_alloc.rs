//! After `Data::new`, the algorithms allocate nothing (counting global allocator).

use std::alloc::{GlobalAlloc, Layout, System};
use std::sync::atomic::{AtomicUsize, Ordering};

use nalgebra::DMatrix;
use sot_dynamics::{Data, Model, ReferenceFrame, RootJoint, algorithm, configuration};

struct Counting;
static ALLOCS: AtomicUsize = AtomicUsize::new(0);

unsafe impl GlobalAlloc for Counting {
    unsafe fn alloc(&self, l: Layout) -> *mut u8 {
        ALLOCS.fetch_add(1, Ordering::SeqCst);
        unsafe { System.alloc(l) }
    }
    unsafe fn dealloc(&self, p: *mut u8, l: Layout) {
        unsafe { System.dealloc(p, l) }
    }
    unsafe fn realloc(&self, p: *mut u8, l: Layout, n: usize) -> *mut u8 {
        ALLOCS.fetch_add(1, Ordering::SeqCst);
        unsafe { System.realloc(p, l, n) }
    }
}

#[global_allocator]
static A: Counting = Counting;

#[test]
fn algorithms_do_not_allocate() {
    let root = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../..");
    let model =
        Model::from_urdf_file(root.join("models/hrp2/hrp2.urdf"), RootJoint::FreeFlyer).unwrap();
    let mut data = Data::new(&model);
    let q = configuration::neutral(&model);
    let v: Vec<f64> = (0..model.nv).map(|i| 0.01 * i as f64).collect();
    let tau = vec![0.5; model.nv];
    let mut j = DMatrix::zeros(6, model.nv);
    let mut b = DMatrix::zeros(model.nv, model.nv);
    let mut x = vec![1.0; model.nv];
    let mut qn = vec![0.0; model.nq];
    let frame = model.frame_id("r_sole").unwrap();
    let before = ALLOCS.load(Ordering::SeqCst);
    for _ in 0..3 {
        algorithm::forward_kinematics(&model, &mut data, &q, &v, &tau).unwrap();
        algorithm::update_frame_placements(&model, &mut data);
        algorithm::rnea(&model, &mut data, &q, &v, &tau).unwrap();
        algorithm::nonlinear_effects(&model, &mut data, &q, &v).unwrap();
        algorithm::crba(&model, &mut data, &q).unwrap();
        algorithm::aba(&model, &mut data, &q, &v, &tau).unwrap();
        algorithm::center_of_mass(&model, &mut data, &q, Some(&v)).unwrap();
        algorithm::com_jacobian(&model, &mut data, &q).unwrap();
        algorithm::compute_all_terms(&model, &mut data, &q, &v).unwrap();
        for rf in [
            ReferenceFrame::Local,
            ReferenceFrame::World,
            ReferenceFrame::LocalWorldAligned,
        ] {
            algorithm::frame_jacobian(&model, &data, frame, rf, &mut j).unwrap();
            algorithm::frame_classical_acceleration(&model, &data, frame, rf).unwrap();
        }
        algorithm::cholesky::decompose(&model, &mut data).unwrap();
        algorithm::cholesky::compute_b(&model, &data, &mut b).unwrap();
        algorithm::cholesky::solve(&model, &data, &mut x).unwrap();
        algorithm::cholesky::mul_b_inv_t(&model, &data, &mut x).unwrap();
        configuration::integrate(&model, &q, &v, &mut qn).unwrap();
    }
    assert_eq!(
        ALLOCS.load(Ordering::SeqCst) - before,
        0,
        "an algorithm allocated"
    );
}
