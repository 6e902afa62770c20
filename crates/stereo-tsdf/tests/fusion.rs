//! The whole chain on a noisy rendered stereo sequence: ELAS -> depth -> bilateral -> TSDF.
//! Fusing N frames must bring the ground-height RMS error over the area ahead to <= 5 mm at
//! 1 cm voxels and below the error of a single frame.

use stereo_tsdf::synthetic::{Appearance, Terrain, head_pose, render_stereo};
use stereo_tsdf::{
    BilateralFilter, Elas, ElasSettings, Image, PinholeCamera, StereoCalibration, TsdfSettings,
    TsdfVolume, disparity_to_depth,
};

fn height_rms(vol: &TsdfVolume, terrain: &Terrain) -> (f64, f64, f64) {
    let (mut n, mut tot, mut s2, mut s1) = (0, 0, 0.0, 0.0);
    let mut x = 1.0;
    while x <= 1.9 {
        let mut y = -0.3;
        while y <= 0.3 {
            tot += 1;
            if let Some((h, _, _)) = vol.height_at(x, y) {
                let e = h - terrain.height(x, y);
                s2 += e * e;
                s1 += e;
                n += 1;
            }
            y += 0.02;
        }
        x += 0.02;
    }
    ((s2 / n as f64).sqrt(), s1 / n as f64, n as f64 / tot as f64)
}

#[test]
fn fusing_a_noisy_stereo_sequence_beats_one_frame_and_reaches_5mm() {
    let cam = PinholeCamera::new(240.0, 240.0, 127.5, 95.5, 256, 192).unwrap();
    let calib = StereoCalibration::new(cam, 0.12).unwrap();
    let terrain = Terrain::rough();
    let mut elas = Elas::new(ElasSettings::robotics().with_disparity_range(0, 48));
    let filter = BilateralFilter::new(1.5, 0.02).unwrap();
    let mut vol = TsdfVolume::new(TsdfSettings::default()).unwrap();
    let (mut depth, mut filtered) = (Image::filled(0, 0, 0.0), Image::filled(0, 0, 0.0));
    let mut single = None;
    let frames = 6;
    for k in 0..frames {
        let pose = head_pose(0.04 * k as f64, 0.01 * (k % 2) as f64);
        let look = Appearance {
            noise_sigma: 2.0,
            noise_seed: 100 + k as u64,
            ..Default::default()
        };
        let frame = render_stereo(&terrain, &calib, &pose, &look);
        let disp = elas.compute(&frame.left, &frame.right).unwrap();
        disparity_to_depth(disp, &calib, &mut depth).unwrap();
        filter.apply(&depth, &mut filtered);
        vol.integrate(&filtered, &cam, &pose).unwrap();
        if k == 0 {
            single = Some(height_rms(&vol, &terrain));
        }
    }
    let (rms1, bias1, cov1) = single.unwrap();
    let (rms, bias, cov) = height_rms(&vol, &terrain);
    eprintln!(
        "one frame: rms {rms1:.4} bias {bias1:.4} coverage {cov1:.3}; {frames} frames: rms {rms:.4} bias {bias:.4} coverage {cov:.3}"
    );
    assert!(cov > 0.95, "coverage {cov}");
    assert!(rms <= 0.005, "fused RMS {rms}");
    assert!(rms < rms1, "fused {rms} vs single {rms1}");
}

#[test]
fn ground_mapper_corrects_a_kinematic_height_error_with_icp() {
    use nalgebra::{Translation3, UnitQuaternion, Vector3};
    use stereo_tsdf::{GroundMapper, GroundMapperSettings};
    let cam = PinholeCamera::new(240.0, 240.0, 127.5, 95.5, 256, 192).unwrap();
    let calib = StereoCalibration::new(cam, 0.12).unwrap();
    let terrain = Terrain::rough();
    let settings = GroundMapperSettings {
        elas: ElasSettings::robotics().with_disparity_range(0, 48),
        ..Default::default()
    };
    let mut mapper = GroundMapper::new(calib, settings).unwrap();
    for k in 0..3 {
        let truth = head_pose(0.04 * k as f64, 0.0);
        // the kinematic estimate of later frames is 15 mm low and pitched by 0.5 degree
        let kin = if k == 0 {
            truth
        } else {
            nalgebra::Isometry3::from_parts(
                Translation3::from(truth.translation.vector - Vector3::new(0.0, 0.0, 0.015)),
                UnitQuaternion::from_scaled_axis(Vector3::new(0.0, 0.0087, 0.0)) * truth.rotation,
            )
        };
        let frame = render_stereo(
            &terrain,
            &calib,
            &truth,
            &Appearance {
                noise_sigma: 1.0,
                noise_seed: 7 + k as u64,
                ..Default::default()
            },
        );
        let r = mapper.process(&frame.left, &frame.right, &kin).unwrap();
        if k > 0 {
            let icp = r.icp.expect("ICP runs after the first frame");
            let dz = r.pose.translation.vector.z - truth.translation.vector.z;
            let ang = (r.pose.rotation.inverse() * truth.rotation)
                .angle()
                .to_degrees();
            eprintln!(
                "frame {k}: {:?} corr {} dz {dz:.4} angle {ang:.3} deg icp pose err {:?} deg {} eig {:?}",
                icp.status,
                icp.correspondences,
                (icp.pose.translation.vector - truth.translation.vector).as_slice(),
                icp.degenerate,
                icp.eigenvalues.as_slice()
            );
            assert!(dz.abs() < 3e-3, "height after ICP off by {dz}");
            assert!(ang < 0.2, "rotation after ICP off by {ang} deg");
        }
    }
    let (h, n, c) = mapper.height_at(1.1, -0.3).unwrap();
    assert!((h - terrain.height(1.1, -0.3)).abs() < 5e-3, "{h}");
    assert!(n.z > 0.9 && c > 0.0);
}
