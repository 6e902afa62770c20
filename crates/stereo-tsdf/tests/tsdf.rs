//! TSDF sign, band, zero crossing, ray casting and ground queries on exact synthetic depth.

use nalgebra::{Point3, Vector3};
use stereo_tsdf::synthetic::{Step, Terrain, head_pose, render_depth};
use stereo_tsdf::{PinholeCamera, SurfacePrediction, TsdfSettings, TsdfVolume};

fn cam() -> PinholeCamera {
    PinholeCamera::new(150.0, 150.0, 79.5, 59.5, 160, 120).unwrap()
}

#[test]
fn psi_sign_and_band_on_a_plane() {
    let terrain = Terrain::flat(0.0);
    let pose = head_pose(0.0, 0.0);
    let depth = render_depth(&terrain, &cam(), &pose);
    let mut vol = TsdfVolume::new(TsdfSettings::default()).unwrap();
    let r = vol.integrate(&depth, &cam(), &pose).unwrap();
    assert!(r.blocks_updated > 0 && r.blocks_total == r.blocks_allocated);
    let mu = vol.settings().truncation;
    let vs = vol.settings().voxel_size;
    // a column of voxels at a point the camera sees frontally-ish
    let (x, y) = (1.3 + 0.5 * vs, 0.5 * vs);
    let mut seen_pos = 0;
    let mut seen_neg = 0;
    for k in -8..=8 {
        let z = (k as f64 + 0.5) * vs;
        let (f, w) = vol.voxel_at(&Point3::new(x, y, z));
        // along the ray η ≈ (z / sin(elevation)) i.e. |η| ≥ z: positive above, negative below
        if z > 0.0 && w > 0.0 {
            assert!(
                f > 0.0,
                "free space above the plane must be positive (z = {z}, F = {f})"
            );
            seen_pos += 1;
        }
        if z < 0.0 && w > 0.0 {
            assert!(
                f < 0.0,
                "behind the plane must be negative (z = {z}, F = {f})"
            );
            assert!(f >= -1.0);
            seen_neg += 1;
        }
        if z < -mu {
            // |η| ≥ |z| > μ behind the surface: no update at all
            assert_eq!(
                w, 0.0,
                "no update deeper than μ behind the surface (z = {z})"
            );
        }
        if z > mu {
            assert!(
                w == 0.0 || f == 1.0,
                "truncated to 1 in front (z = {z}, F = {f})"
            );
        }
    }
    assert!(seen_pos >= 3 && seen_neg >= 1, "{seen_pos} {seen_neg}");
    // the zero crossing is the plane, unbiased to well under a voxel
    for &(x, y) in &[(1.0, 0.0), (1.3, 0.2), (1.6, -0.2), (1.2, 0.1)] {
        let (h, n, c) = vol.height_at(x, y).expect("observed");
        assert!(h.abs() < 0.5e-3, "height {h} at ({x}, {y})");
        assert!(n.z > 0.999, "normal {n:?}");
        assert!(c > 0.0);
        // the normal-free query is the same column search
        assert_eq!(vol.height_and_weight_at(x, y), Some((h, c)));
    }
    assert!(vol.height_at(10.0, 0.0).is_none());
    assert!(vol.height_and_weight_at(10.0, 0.0).is_none());
    assert!(vol.height_and_weight_at(f64::NAN, 0.0).is_none());
}

#[test]
fn step_edge_has_both_levels_and_the_foot_sees_the_top() {
    let terrain = Terrain {
        base: 0.0,
        steps: vec![Step {
            x0: 1.3,
            height: 0.06,
            width: 0.002,
        }],
        bumps: vec![],
    };
    let pose = head_pose(0.0, 0.0);
    let depth = render_depth(&terrain, &cam(), &pose);
    let mut vol = TsdfVolume::new(TsdfSettings::default()).unwrap();
    vol.integrate(&depth, &cam(), &pose).unwrap();
    let (h_low, ..) = vol.height_at(1.1, 0.0).unwrap();
    let (h_high, ..) = vol.height_at(1.5, 0.0).unwrap();
    assert!(h_low.abs() < 1e-3, "{h_low}");
    assert!((h_high - 0.06).abs() < 1e-3, "{h_high}");
    // the riser faces the camera: F changes sign across it horizontally at mid height
    let (f_front, w1) = vol.voxel_at(&Point3::new(1.275, 0.005, 0.035));
    let (f_back, w2) = vol.voxel_at(&Point3::new(1.315, 0.005, 0.035));
    assert!(
        w1 > 0.0 && w2 > 0.0 && f_front > 0.0 && f_back < 0.0,
        "{f_front} {f_back}"
    );
    // foot rectangles: across the edge it reads the top, before the edge the floor
    let across = vol.max_height_under([1.3, 0.0], 0.0, [0.12, 0.06]).unwrap();
    assert!((across.max_height - 0.06).abs() < 2e-3, "{across:?}");
    assert!(across.coverage > 0.8);
    let before = vol.max_height_under([1.05, 0.0], 0.3, [0.1, 0.05]).unwrap();
    assert!(before.max_height.abs() < 2e-3, "{before:?}");
}

#[test]
fn raycast_reproduces_the_depth_it_was_built_from() {
    let terrain = Terrain::rough();
    let pose = head_pose(0.0, 0.0);
    let depth = render_depth(&terrain, &cam(), &pose);
    let mut vol = TsdfVolume::new(TsdfSettings::default()).unwrap();
    vol.integrate(&depth, &cam(), &pose).unwrap();
    let mut pred = SurfacePrediction::new(cam());
    vol.raycast(&cam(), &pose, &mut pred);
    let d = pred.depth();
    let (mut n, mut sum, mut sum2, mut n_gt) = (0, 0.0, 0.0, 0);
    for i in 0..d.data().len() {
        let (a, b) = (d.data()[i], depth.data()[i]);
        if b > 0.0 {
            n_gt += 1;
        }
        if a > 0.0 && b > 0.0 {
            let e = (a - b) as f64;
            sum += e;
            sum2 += e * e;
            n += 1;
        }
    }
    let (bias, rms) = (sum / n as f64, (sum2 / n as f64).sqrt());
    assert!(n as f64 > 0.9 * n_gt as f64, "{n} of {n_gt}");
    assert!(bias.abs() < 1e-3 && rms < 3e-3, "bias {bias} rms {rms}");
    // normals point towards the camera (the gradient of F points into free space)
    let c = pose.translation.vector;
    let (mut facing, mut total) = (0, 0);
    for (v, nrm) in pred.vertices.iter().zip(&pred.normals) {
        if v[0].is_nan() {
            continue;
        }
        let nn = Vector3::new(nrm[0] as f64, nrm[1] as f64, nrm[2] as f64);
        let to_cam = c - Vector3::new(v[0] as f64, v[1] as f64, v[2] as f64);
        total += 1;
        if nn.dot(&to_cam) > 0.0 {
            facing += 1;
        }
    }
    assert!(
        facing as f64 > 0.999 * total as f64,
        "{facing} of {total} normals face the camera"
    );
}

#[test]
fn memory_stays_bounded_while_walking() {
    let terrain = Terrain::rough();
    let settings = TsdfSettings::default().with_max_blocks(1500);
    let mut vol = TsdfVolume::new(settings).unwrap();
    for k in 0..6 {
        let pose = head_pose(0.3 * k as f64, 0.0);
        let depth = render_depth(&terrain, &cam(), &pose);
        let r = vol.integrate(&depth, &cam(), &pose).unwrap();
        assert!(r.blocks_total <= 1500);
    }
    // the ground ahead of the last pose is still there
    assert!(vol.height_at(1.5 + 1.3, 0.0).is_some());
    vol.retain_within(&Point3::new(2.8, 0.0, 0.0), 0.5);
    assert!(vol.height_at(2.8, 0.0).is_some());
    assert!(vol.height_at(1.9, 0.0).is_none());
}
