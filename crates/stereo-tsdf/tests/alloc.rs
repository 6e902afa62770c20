//! After setup, the per-frame hot paths allocate nothing: bilateral filter, ray cast, ICP and
//! the integration of a frame whose blocks already exist (counting global allocator).

use std::alloc::{GlobalAlloc, Layout, System};
use std::sync::atomic::{AtomicUsize, Ordering};
use stereo_tsdf::synthetic::{Terrain, head_pose, render_depth};
use stereo_tsdf::{
    BilateralFilter, Icp, IcpSettings, Image, PinholeCamera, SurfacePrediction, TsdfSettings,
    TsdfVolume,
};

struct Counting;
static ALLOCS: AtomicUsize = AtomicUsize::new(0);

unsafe impl GlobalAlloc for Counting {
    unsafe fn alloc(&self, l: Layout) -> *mut u8 {
        ALLOCS.fetch_add(1, Ordering::Relaxed);
        unsafe { System.alloc(l) }
    }
    unsafe fn dealloc(&self, p: *mut u8, l: Layout) {
        unsafe { System.dealloc(p, l) }
    }
    unsafe fn realloc(&self, p: *mut u8, l: Layout, n: usize) -> *mut u8 {
        ALLOCS.fetch_add(1, Ordering::Relaxed);
        unsafe { System.realloc(p, l, n) }
    }
}

#[global_allocator]
static GLOBAL: Counting = Counting;

fn count<R>(f: impl FnOnce() -> R) -> (R, usize) {
    let before = ALLOCS.load(Ordering::SeqCst);
    let r = f();
    (r, ALLOCS.load(Ordering::SeqCst) - before)
}

#[test]
fn hot_paths_do_not_allocate_after_setup() {
    // one thread: rayon's own bookkeeping is not what is measured here
    rayon::ThreadPoolBuilder::new()
        .num_threads(1)
        .build_global()
        .ok();
    let cam = PinholeCamera::new(150.0, 150.0, 79.5, 59.5, 160, 120).unwrap();
    let terrain = Terrain::rough();
    let pose = head_pose(0.0, 0.0);
    let depth = render_depth(&terrain, &cam, &pose);
    let filter = BilateralFilter::new(1.5, 0.02).unwrap();
    let mut filtered = Image::filled(0, 0, 0.0);
    filter.apply(&depth, &mut filtered);
    let mut vol = TsdfVolume::new(TsdfSettings::default()).unwrap();
    vol.integrate(&filtered, &cam, &pose).unwrap();
    let mut pred = SurfacePrediction::new(cam);
    vol.raycast(&cam, &pose, &mut pred);
    let icp = Icp::new(IcpSettings::default()).unwrap();
    icp.align(&filtered, &cam, &pred, &pose).unwrap();

    let (_, n) = count(|| filter.apply(&depth, &mut filtered));
    assert_eq!(n, 0, "bilateral filter allocated {n} times");
    let (_, n) = count(|| vol.integrate(&filtered, &cam, &pose).unwrap());
    assert_eq!(n, 0, "integration allocated {n} times");
    let (_, n) = count(|| vol.raycast(&cam, &pose, &mut pred));
    assert_eq!(n, 0, "ray cast allocated {n} times");
    let (r, n) = count(|| icp.align(&filtered, &cam, &pred, &pose).unwrap());
    assert_eq!(n, 0, "ICP allocated {n} times");
    assert!(r.correspondences > 1000);
    let (q, n) = count(|| vol.height_at(1.2, 0.0));
    assert!(q.is_some());
    assert_eq!(n, 0, "height query allocated {n} times");
}
