//! ELAS on rendered heightfield pairs with exact ground truth.

use stereo_tsdf::synthetic::{Appearance, Terrain, head_pose, render_stereo};
use stereo_tsdf::{Elas, ElasSettings, PinholeCamera, StereoCalibration};

fn calib() -> StereoCalibration {
    let cam = PinholeCamera::new(300.0, 300.0, 159.5, 119.5, 320, 240).unwrap();
    StereoCalibration::new(cam, 0.12).unwrap()
}

/// (bad-2 rate over estimated pixels, density over ground-truth pixels, bad-1 rate).
fn score(est: &[f32], gt: &[f32], w: usize) -> (f64, f64, f64) {
    let (mut n_gt, mut n_est, mut bad2, mut bad1) = (0, 0, 0, 0);
    for (i, (&e, &g)) in est.iter().zip(gt).enumerate() {
        // skip the left strip that the right camera cannot see
        if g < 0.0 || (i % w) as f32 <= g {
            continue;
        }
        n_gt += 1;
        if e >= 0.0 {
            n_est += 1;
            if (e - g).abs() > 2.0 {
                bad2 += 1;
            }
            if (e - g).abs() > 1.0 {
                bad1 += 1;
            }
        }
    }
    (
        bad2 as f64 / n_est as f64,
        n_est as f64 / n_gt as f64,
        bad1 as f64 / n_est as f64,
    )
}

#[test]
fn elas_on_rough_ground_is_accurate_and_dense() {
    let c = calib();
    let frame = render_stereo(
        &Terrain::rough(),
        &c,
        &head_pose(0.0, 0.0),
        &Appearance {
            noise_sigma: 1.0,
            ..Default::default()
        },
    );
    let mut elas = Elas::new(ElasSettings::robotics().with_disparity_range(0, 64));
    let t = std::time::Instant::now();
    let d = elas.compute(&frame.left, &frame.right).unwrap().clone();
    let dt = t.elapsed();
    let (bad2, density, bad1) = score(d.data(), frame.disparity.data(), 320);
    eprintln!(
        "robotics: bad-2 {:.4} bad-1 {:.4} density {:.4} support {} in {dt:?}",
        bad2,
        bad1,
        density,
        elas.report().support_points
    );
    assert!(bad2 < 0.02, "bad-2 {bad2}");
    assert!(density > 0.9, "density {density}");
    assert!(elas.report().support_points > 100);
}

#[test]
fn pfm_round_trips_with_inf() {
    use stereo_tsdf::Image;
    use stereo_tsdf::pfm::{decode_pfm, encode_pfm};
    let img = Image::from_vec(3, 2, vec![1.0, f32::INFINITY, 2.5, -1.0, 0.0, 7.25]).unwrap();
    let bytes = encode_pfm(&img);
    assert!(bytes.starts_with(b"Pf\n3 2\n-1.0\n"));
    // bottom row first
    assert_eq!(&bytes[12..16], &(-1.0f32).to_le_bytes());
    assert_eq!(decode_pfm(&bytes).unwrap(), img);
    assert!(decode_pfm(b"P5\n1 1\n").is_err());
    assert!(decode_pfm(b"Pf\n2 2\n-1.0\n\0\0\0\0").is_err());
}
