//! The stereo head: ground-truth depth lies on the terrain, the two views agree, noise has
//! the configured level.

use std::path::PathBuf;

use nalgebra::{Point3, Vector3};
use walk_sim::camera::{Intrinsics, StereoHead};
use walk_sim::sim::{SimSettings, Simulator};
use walk_sim::terrain::Terrain;

fn sim_on(terrain: &str) -> Simulator {
    let urdf = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../../models/hrp2/hrp2.urdf");
    let mut sim = Simulator::from_urdf(
        urdf,
        Terrain::by_name(terrain, 2).unwrap(),
        SimSettings::default(),
    )
    .unwrap();
    sim.place_on_ground().unwrap();
    sim
}

fn head(noise: f64) -> StereoHead {
    StereoHead {
        intrinsics: Intrinsics::from_fov(160, 120, 65.0),
        noise_std: noise,
        ..StereoHead::default()
    }
}

#[test]
fn depth_back_projects_onto_the_terrain_surface() {
    let sim = sim_on("rough");
    let pair = sim.render_stereo(&head(0.0)).unwrap();
    let k = pair.intrinsics;
    let mut hits = 0;
    for view in [&pair.left, &pair.right] {
        for v in 0..k.height {
            for u in 0..k.width {
                let z = view.depth[v * k.width + u] as f64;
                if !z.is_finite() {
                    continue;
                }
                let p_cam = Point3::new(
                    (u as f64 - k.cx) / k.fx * z,
                    (v as f64 - k.cy) / k.fy * z,
                    z,
                );
                let p = view.pose * p_cam;
                let h = sim.terrain().height(p.x, p.y);
                assert!(
                    (p.z - h).abs() < 1e-5 * (1.0 + z),
                    "pixel ({u}, {v}): z {} vs terrain {h}",
                    p.z
                );
                hits += 1;
            }
        }
    }
    // The head looks down at the ground: most pixels see it.
    assert!(hits > k.width * k.height, "{hits} ground pixels");
    // Optical axis tilted towards the ground; baseline as in the model.
    let axis = pair.left.pose.rotation * Vector3::z();
    assert!(axis.z < -0.3, "optical axis {axis:?}");
    assert!(
        (pair.baseline - 0.144).abs() < 1e-9,
        "baseline {}",
        pair.baseline
    );
}

#[test]
fn left_and_right_views_agree_on_corresponding_pixels() {
    let sim = sim_on("gravel");
    let pair = sim.render_stereo(&head(0.0)).unwrap();
    let k = pair.intrinsics;
    let right_inv = pair.right.pose.inverse();
    let (mut n, mut diff, mut depth_err) = (0usize, 0.0, 0.0_f64);
    for v in (0..k.height).step_by(3) {
        for u in (0..k.width).step_by(3) {
            let z = pair.left.depth[v * k.width + u] as f64;
            if !z.is_finite() {
                continue;
            }
            let p = pair.left.pose
                * Point3::new(
                    (u as f64 - k.cx) / k.fx * z,
                    (v as f64 - k.cy) / k.fy * z,
                    z,
                );
            let pr = right_inv * p;
            let (ur, vr) = (k.fx * pr.x / pr.z + k.cx, k.fy * pr.y / pr.z + k.cy);
            let (ui, vi) = (ur.round() as isize, vr.round() as isize);
            if ui < 0
                || vi < 0
                || ui >= k.width as isize
                || vi >= k.height as isize
                || (ur - ui as f64).abs() > 0.1
                || (vr - vi as f64).abs() > 0.1
            {
                continue;
            }
            let idx = vi as usize * k.width + ui as usize;
            let zr = pair.right.depth[idx] as f64;
            if (zr - pr.z).abs() > 1e-3 {
                continue; // occluded in the right view
            }
            depth_err = depth_err.max((zr - pr.z).abs());
            diff += (pair.left.image.data[v * k.width + u] as f64
                - pair.right.image.data[idx] as f64)
                .abs();
            n += 1;
        }
    }
    assert!(n > 50, "only {n} correspondences");
    let mean = diff / n as f64;
    println!(
        "stereo: {n} correspondences, mean |I_L − I_R| = {mean:.2}, max depth error {depth_err:.2e}"
    );
    // Lambertian shading is view-independent; only sub-pixel offsets (≤ 0.1 px) differ.
    assert!(mean < 4.0, "mean intensity difference {mean}");
}

#[test]
fn photometric_noise_has_the_configured_level() {
    let sim = sim_on("flat");
    let clean = sim.render_stereo(&head(0.0)).unwrap();
    let noisy = sim.render_stereo(&head(3.0)).unwrap();
    let (mut s2, mut n) = (0.0, 0);
    for (a, b) in clean.left.image.data.iter().zip(&noisy.left.image.data) {
        if *a > 10 && *a < 245 {
            s2 += (*a as f64 - *b as f64).powi(2);
            n += 1;
        }
    }
    let std = (s2 / n as f64).sqrt();
    assert!((std - 3.0).abs() < 0.3, "noise std {std}");
    // The image has texture for matching.
    let mean = clean.left.image.data.iter().map(|&x| x as f64).sum::<f64>()
        / clean.left.image.data.len() as f64;
    let var = clean
        .left
        .image
        .data
        .iter()
        .map(|&x| (x as f64 - mean).powi(2))
        .sum::<f64>()
        / clean.left.image.data.len() as f64;
    assert!(var.sqrt() > 15.0, "texture contrast {}", var.sqrt());
}

#[test]
fn a_capture_rendered_later_on_another_thread_is_the_pair_of_its_instant() {
    let mut sim = sim_on("gravel");
    let head = head(2.0);
    let now = sim.render_stereo(&head).unwrap();
    let capture = sim.stereo_capture(&head).unwrap();
    // The robot moves on (no torque: it sags) before the capture is rendered.
    let tau = vec![0.0; sim.model().nv - 6];
    for _ in 0..50 {
        sim.step(&tau).unwrap();
    }
    let terrain = sim.shared_terrain();
    let h = head.clone();
    let later = std::thread::spawn(move || capture.render(&terrain, &h))
        .join()
        .unwrap();
    assert_eq!(later, now);
    // And the head did move meanwhile, so a render from the current state would differ.
    assert_ne!(
        sim.stereo_capture(&head).unwrap().left_pose,
        capture.left_pose
    );
}
