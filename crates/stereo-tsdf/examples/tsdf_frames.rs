//! Synthetic 640x480 depth frames of the rough test terrain for the Open3D side-by-side
//! (scripts/reference/stereo-tsdf/open3d_tsdf.py), and our timings and errors on them.
//!
//! `tsdf_frames render --out DIR [--frames N] [--sigma-disp PX]` writes `depth_XXX.pfm`
//! (z-depth in m, 0 = none; stereo-like noise σ_z = z² σ_d / (fx B)) and `poses.txt`
//! (row-major `T_world_camera` per line, 12 numbers).
//! `tsdf_frames bench --dir DIR` integrates them all and prints per-frame medians of
//! integration and ray casting (640x480 and 320x240) and the height errors over the area ahead.

use nalgebra::{Isometry3, Matrix3, Rotation3, Translation3, UnitQuaternion};
use std::time::Instant;
use stereo_tsdf::pfm::{read_pfm, write_pfm};
use stereo_tsdf::synthetic::{Terrain, head_pose, render_depth};
use stereo_tsdf::{Image, PinholeCamera, SurfacePrediction, TsdfSettings, TsdfVolume};

fn camera() -> PinholeCamera {
    PinholeCamera::new(525.0, 525.0, 319.5, 239.5, 640, 480).unwrap()
}

fn gauss(k: u64) -> f64 {
    let mix = |mut x: u64| {
        x = x.wrapping_add(0x9E37_79B9_7F4A_7C15);
        x = (x ^ (x >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
        x = (x ^ (x >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
        x ^ (x >> 31)
    };
    let a = mix(k);
    let b = mix(a);
    let u1 = ((a >> 11) as f64 + 0.5) / (1u64 << 53) as f64;
    let u2 = (b >> 11) as f64 / (1u64 << 53) as f64;
    (-2.0 * u1.ln()).sqrt() * (std::f64::consts::TAU * u2).cos()
}

fn arg(args: &[String], name: &str) -> Option<String> {
    args.iter()
        .position(|a| a == name)
        .and_then(|i| args.get(i + 1).cloned())
}

fn median(mut v: Vec<f64>) -> f64 {
    v.sort_by(f64::total_cmp);
    v[v.len() / 2]
}

fn main() -> Result<(), String> {
    let args: Vec<String> = std::env::args().collect();
    let cam = camera();
    let terrain = Terrain::rough();
    match args.get(1).map(String::as_str) {
        Some("render") => {
            let out = arg(&args, "--out").ok_or("--out DIR missing")?;
            let n: usize = arg(&args, "--frames")
                .map_or(Ok(10), |s| s.parse())
                .map_err(|e| format!("{e}"))?;
            let sigma_d: f64 = arg(&args, "--sigma-disp")
                .map_or(Ok(0.15), |s| s.parse())
                .map_err(|e| format!("{e}"))?;
            std::fs::create_dir_all(&out).map_err(|e| e.to_string())?;
            let mut poses = String::new();
            for k in 0..n {
                let pose = head_pose(0.03 * k as f64, 0.01 * ((k % 3) as f64 - 1.0));
                let mut d = render_depth(&terrain, &cam, &pose);
                let fb = cam.fx * 0.12;
                for (i, z) in d.data_mut().iter_mut().enumerate() {
                    if *z > 0.0 {
                        let zz = *z as f64;
                        *z = (zz + zz * zz / fb * sigma_d * gauss((k * 1_000_000 + i) as u64))
                            as f32;
                    }
                }
                write_pfm(format!("{out}/depth_{k:03}.pfm"), &d).map_err(|e| e.to_string())?;
                let m = pose.to_homogeneous();
                for r in 0..3 {
                    for c in 0..4 {
                        poses.push_str(&format!("{:.12} ", m[(r, c)]));
                    }
                }
                poses.push('\n');
            }
            std::fs::write(format!("{out}/poses.txt"), poses).map_err(|e| e.to_string())?;
            println!("wrote {n} frames to {out}");
        }
        Some("bench") => {
            let dir = arg(&args, "--dir").ok_or("--dir DIR missing")?;
            let text =
                std::fs::read_to_string(format!("{dir}/poses.txt")).map_err(|e| e.to_string())?;
            let poses: Vec<Isometry3<f64>> = text
                .lines()
                .map(|l| {
                    let v: Vec<f64> = l.split_whitespace().map(|x| x.parse().unwrap()).collect();
                    let r = Matrix3::new(v[0], v[1], v[2], v[4], v[5], v[6], v[8], v[9], v[10]);
                    let rot =
                        UnitQuaternion::from_rotation_matrix(&Rotation3::from_matrix_unchecked(r));
                    Isometry3::from_parts(Translation3::new(v[3], v[7], v[11]), rot)
                })
                .collect();
            let depths: Vec<Image<f32>> = (0..poses.len())
                .map(|k| read_pfm(format!("{dir}/depth_{k:03}.pfm")).unwrap())
                .collect();
            let mut vol = TsdfVolume::new(TsdfSettings::default()).unwrap();
            let mut t_int = Vec::new();
            for (d, p) in depths.iter().zip(&poses) {
                let t = Instant::now();
                vol.integrate(d, &cam, p).map_err(|e| e.to_string())?;
                t_int.push(t.elapsed().as_secs_f64() * 1e3);
            }
            let last = *poses.last().unwrap();
            let mut pred = SurfacePrediction::new(cam);
            let mut t_rc = Vec::new();
            for _ in 0..7 {
                let t = Instant::now();
                vol.raycast(&cam, &last, &mut pred);
                t_rc.push(t.elapsed().as_secs_f64() * 1e3);
            }
            let cam2 = cam.downscaled(2);
            let mut pred2 = SurfacePrediction::new(cam2);
            let mut t_rc2 = Vec::new();
            for _ in 0..7 {
                let t = Instant::now();
                vol.raycast(&cam2, &last, &mut pred2);
                t_rc2.push(t.elapsed().as_secs_f64() * 1e3);
            }
            // errors over the area ahead x in [0.9, 1.9], y in [-0.4, 0.4]
            let ahead = |x: f64, y: f64| (0.9..=1.9).contains(&x) && (-0.4..=0.4).contains(&y);
            let (mut s1, mut s2, mut n) = (0.0, 0.0, 0);
            for v in &pred.vertices {
                if v[0].is_nan() || !ahead(v[0] as f64, v[1] as f64) {
                    continue;
                }
                let e = v[2] as f64 - terrain.height(v[0] as f64, v[1] as f64);
                s1 += e;
                s2 += e * e;
                n += 1;
            }
            let (rc_bias, rc_rms) = (s1 / n as f64, (s2 / n as f64).sqrt());
            // FNV-1a over the bits of the outputs (stderr): equal digests, identical outputs
            let mut digest = [0xcbf2_9ce4_8422_2325u64; 3];
            let mut eat = |k: usize, x: f32| {
                digest[k] = (digest[k] ^ x.to_bits() as u64).wrapping_mul(0x100_0000_01b3);
            };
            for (k, p) in [&pred, &pred2].into_iter().enumerate() {
                for x in p.vertices.iter().chain(&p.normals).flatten() {
                    eat(k, *x);
                }
            }
            let (mut h1, mut h2, mut hn) = (0.0, 0.0, 0);
            for i in 0..=100 {
                for j in 0..=80 {
                    let (x, y) = (0.9 + 0.01 * i as f64, -0.4 + 0.01 * j as f64);
                    if let Some((h, nrm, c)) = vol.height_at(x, y) {
                        for q in [h, nrm.x, nrm.y, nrm.z, c] {
                            eat(2, q as f32);
                        }
                        let e = h - terrain.height(x, y);
                        h1 += e;
                        h2 += e * e;
                        hn += 1;
                    }
                }
            }
            println!(
                "ours: frames {} blocks {} integrate_ms {:.2} raycast640_ms {:.2} raycast320_ms {:.2} raycast_bias_mm {:.2} raycast_rms_mm {:.2} height_bias_mm {:.2} height_rms_mm {:.2} height_coverage {:.3} threads {}",
                poses.len(),
                vol.block_count(),
                median(t_int),
                median(t_rc),
                median(t_rc2),
                1e3 * rc_bias,
                1e3 * rc_rms,
                1e3 * h1 / hn as f64,
                1e3 * (h2 / hn as f64).sqrt(),
                hn as f64 / (101.0 * 81.0),
                rayon::current_num_threads()
            );
            eprintln!(
                "digest: raycast640 {:016x} raycast320 {:016x} heights {:016x}",
                digest[0], digest[1], digest[2]
            );
        }
        _ => {
            return Err(
                "usage: tsdf_frames render --out DIR [--frames N] | bench --dir DIR".into(),
            );
        }
    }
    Ok(())
}
