//! Projective point-to-plane ICP recovers a known pose error; on flat ground it keeps the
//! kinematic prior in the unobservable directions.

use nalgebra::{Isometry3, Translation3, UnitQuaternion, Vector3};
use stereo_tsdf::synthetic::{Terrain, head_pose, render_depth};
use stereo_tsdf::{
    Icp, IcpSettings, IcpStatus, PinholeCamera, SurfacePrediction, TsdfSettings, TsdfVolume,
};

fn cam() -> PinholeCamera {
    PinholeCamera::new(150.0, 150.0, 79.5, 59.5, 160, 120).unwrap()
}

/// The kinematic pose: the true one with a world-frame error (rotation about the camera centre).
fn perturb(t: &Isometry3<f64>, rot: Vector3<f64>, trans: Vector3<f64>) -> Isometry3<f64> {
    Isometry3::from_parts(
        Translation3::from(t.translation.vector + trans),
        UnitQuaternion::from_scaled_axis(rot) * t.rotation,
    )
}

fn setup(terrain: &Terrain) -> (TsdfVolume, Isometry3<f64>, stereo_tsdf::Image<f32>) {
    let mut vol = TsdfVolume::new(TsdfSettings::default()).unwrap();
    for x in [0.0, 0.05] {
        let p = head_pose(x, 0.0);
        vol.integrate(&render_depth(terrain, &cam(), &p), &cam(), &p)
            .unwrap();
    }
    let truth = head_pose(0.1, 0.03);
    let depth = render_depth(terrain, &cam(), &truth);
    (vol, truth, depth)
}

/// (rotation error angle, translation error) between two poses.
fn error(a: &Isometry3<f64>, b: &Isometry3<f64>) -> (f64, Vector3<f64>) {
    (
        (a.rotation.inverse() * b.rotation).angle(),
        a.translation.vector - b.translation.vector,
    )
}

/// Rough ground seen from a kinematic pose off the true one in all six directions: the
/// prediction from the kinematic pose, the kinematic pose, the true pose and the true depth.
fn rough_problem() -> (
    SurfacePrediction,
    Isometry3<f64>,
    Isometry3<f64>,
    stereo_tsdf::Image<f32>,
) {
    let (vol, truth, depth) = setup(&Terrain::rough());
    let kin = perturb(
        &truth,
        Vector3::new(0.012, -0.01, 0.015),
        Vector3::new(0.02, -0.015, 0.01),
    );
    let mut pred = SurfacePrediction::new(cam());
    vol.raycast(&cam(), &kin, &mut pred);
    (pred, kin, truth, depth)
}

#[test]
fn icp_recovers_all_six_on_rough_ground() {
    let (pred, kin, truth, depth) = rough_problem();
    let icp = Icp::new(IcpSettings::default()).unwrap();
    let r = icp.align(&depth, &cam(), &pred, &kin).unwrap();
    let (ang0, tr0) = error(&kin, &truth);
    let (ang, tr) = error(&r.pose, &truth);
    eprintln!(
        "rough: {:?} it {} corr {} rms {:.2e} eig {:?} deg {}; err {:.4} deg {:?} (from {:.3} deg {:?})",
        r.status,
        r.iterations,
        r.correspondences,
        r.rms_residual,
        r.eigenvalues.as_slice(),
        r.degenerate,
        ang.to_degrees(),
        tr.as_slice(),
        ang0.to_degrees(),
        tr0.as_slice()
    );
    assert_eq!(r.degenerate, 0, "all six directions observable");
    assert!(
        ang.to_degrees() < 0.05,
        "rotation error {} deg",
        ang.to_degrees()
    );
    assert!(tr.norm() < 2e-3, "translation error {tr:?}");
    assert!(r.rms_residual < 2e-3);
    assert_ne!(r.status, IcpStatus::TooFewCorrespondences);
}

#[test]
fn icp_on_flat_ground_fixes_height_roll_pitch_and_keeps_the_prior_elsewhere() {
    let terrain = Terrain::flat(0.0);
    let (vol, truth, depth) = setup(&terrain);
    // error in every direction
    let kin = perturb(
        &truth,
        Vector3::new(0.01, -0.012, 0.02),
        Vector3::new(0.02, -0.015, 0.012),
    );
    let mut pred = SurfacePrediction::new(cam());
    vol.raycast(&cam(), &kin, &mut pred);
    let icp = Icp::new(IcpSettings::default()).unwrap();
    let r = icp.align(&depth, &cam(), &pred, &kin).unwrap();
    eprintln!(
        "flat: {:?} it {} eig {:?} deg {}",
        r.status,
        r.iterations,
        r.eigenvalues.as_slice(),
        r.degenerate
    );
    assert_eq!(r.degenerate, 3, "yaw, x, y unobservable on a plane");
    // height recovered, horizontal position kept at the prior
    let t = r.pose.translation.vector;
    assert!(
        (t.z - truth.translation.vector.z).abs() < 1e-3,
        "height {}",
        t.z
    );
    assert!(
        (t.x - kin.translation.vector.x).abs() < 1e-3
            && (t.y - kin.translation.vector.y).abs() < 1e-3
    );
    // the optical axis' tilt w.r.t. the ground (roll and pitch) is recovered: the camera's
    // world z axis components match the truth
    let up_est = r.pose.rotation.inverse() * Vector3::z();
    let up_true = truth.rotation.inverse() * Vector3::z();
    assert!(
        (up_est - up_true).norm() < 1e-3,
        "{up_est:?} vs {up_true:?}"
    );
    // yaw stays at the prior: the applied rotation has no vertical component
    let applied = (r.pose.rotation * kin.rotation.inverse()).scaled_axis();
    assert!(applied.z.abs() < 1e-4, "applied rotation {applied:?}");
    assert!(applied.xy().norm() > 1e-3, "roll/pitch corrected");
}

#[test]
fn icp_reports_too_few_correspondences() {
    let vol = TsdfVolume::new(TsdfSettings::default()).unwrap();
    let mut pred = SurfacePrediction::new(cam());
    let pose = head_pose(0.0, 0.0);
    vol.raycast(&cam(), &pose, &mut pred);
    let depth = render_depth(&Terrain::flat(0.0), &cam(), &pose);
    let r = Icp::new(IcpSettings::default())
        .unwrap()
        .align(&depth, &cam(), &pred, &pose)
        .unwrap();
    assert_eq!(r.status, IcpStatus::TooFewCorrespondences);
    assert_eq!(r.pose, pose);
}

#[test]
fn icp_gives_the_same_bits_however_rayon_splits_the_work() {
    // A closed loop amplifies the last bits of every pose it fuses (rough-walk's walks with
    // vision differed from run to run), so the normal equations are summed in a fixed order.
    let (pred, kin, _, depth) = rough_problem();
    let icp = Icp::new(IcpSettings::default()).unwrap();
    let serial = rayon::ThreadPoolBuilder::new()
        .num_threads(1)
        .build()
        .unwrap()
        .install(|| icp.align(&depth, &cam(), &pred, &kin).unwrap());
    let pool = rayon::ThreadPoolBuilder::new()
        .num_threads(4)
        .build()
        .unwrap();
    for run in 0..20 {
        let r = pool.install(|| icp.align(&depth, &cam(), &pred, &kin).unwrap());
        assert_eq!(r.iterations, serial.iterations, "run {run}");
        assert!(
            r.pose.to_homogeneous() == serial.pose.to_homogeneous(),
            "run {run}: {:?} against {:?}",
            r.pose,
            serial.pose
        );
    }
}
