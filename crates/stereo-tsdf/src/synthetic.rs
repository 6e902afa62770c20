//! A small renderer of textured heightfields for tests and benchmarks: pinhole cameras,
//! procedural albedo fixed to the ground, Lambertian shading, exact z-depth.
//!
//! World frame: z up. Cameras use the optical frame (x right, y down, z forward); a pose is
//! `T_world_camera`.

use crate::camera::{PinholeCamera, StereoCalibration};
use crate::image::{GrayImage, Image};
use nalgebra::{Isometry3, Point3, Translation3, UnitQuaternion, Vector3};
use rayon::prelude::*;

/// A step of the ground: height `height` for `x > x0` (smoothed over `width` metres).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Step {
    /// Position of the edge along x, m.
    pub x0: f64,
    /// Height gained after the edge, m.
    pub height: f64,
    /// Width of the smoothed edge, m (a few mm).
    pub width: f64,
}

/// A smooth stone: `height * exp(-r² / 2 radius²)` around `(cx, cy)`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Bump {
    /// Centre x, m.
    pub cx: f64,
    /// Centre y, m.
    pub cy: f64,
    /// Gaussian radius, m.
    pub radius: f64,
    /// Peak height, m.
    pub height: f64,
}

/// A heightfield `z = h(x, y)`: a base plane plus steps and bumps.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct Terrain {
    /// Height of the base plane, m.
    pub base: f64,
    /// Steps along x.
    pub steps: Vec<Step>,
    /// Stones.
    pub bumps: Vec<Bump>,
}

impl Terrain {
    /// A flat ground at height `base`.
    pub fn flat(base: f64) -> Self {
        Self {
            base,
            ..Default::default()
        }
    }

    /// Ground with a 5 cm step at x = 1.2 m and a few stones: every pose direction observable.
    pub fn rough() -> Self {
        Self {
            base: 0.0,
            steps: vec![Step {
                x0: 1.3,
                height: 0.05,
                width: 0.004,
            }],
            bumps: vec![
                Bump {
                    cx: 0.9,
                    cy: 0.25,
                    radius: 0.06,
                    height: 0.04,
                },
                Bump {
                    cx: 1.1,
                    cy: -0.3,
                    radius: 0.08,
                    height: 0.05,
                },
                Bump {
                    cx: 1.6,
                    cy: 0.1,
                    radius: 0.07,
                    height: 0.04,
                },
                Bump {
                    cx: 0.7,
                    cy: -0.05,
                    radius: 0.05,
                    height: 0.03,
                },
            ],
        }
    }

    /// Height at `(x, y)`.
    pub fn height(&self, x: f64, y: f64) -> f64 {
        let mut z = self.base;
        for s in &self.steps {
            let t = ((x - s.x0) / s.width.max(1e-6) + 0.5).clamp(0.0, 1.0);
            z += s.height * t * t * (3.0 - 2.0 * t);
        }
        for b in &self.bumps {
            let r2 = (x - b.cx).powi(2) + (y - b.cy).powi(2);
            let q = r2 / (2.0 * b.radius * b.radius);
            if q < 40.0 {
                z += b.height * (-q).exp();
            }
        }
        z
    }

    /// Upward unit normal at `(x, y)` (central differences of `h`).
    pub fn normal(&self, x: f64, y: f64) -> Vector3<f64> {
        let e = 5e-4;
        let hx = (self.height(x + e, y) - self.height(x - e, y)) / (2.0 * e);
        let hy = (self.height(x, y + e) - self.height(x, y - e)) / (2.0 * e);
        Vector3::new(-hx, -hy, 1.0).normalize()
    }

    /// An upper bound of the height.
    pub fn max_height(&self) -> f64 {
        self.base
            + self.steps.iter().map(|s| s.height.max(0.0)).sum::<f64>()
            + self.bumps.iter().map(|b| b.height.max(0.0)).sum::<f64>()
    }

    /// First intersection of the ray `o + t r` (t > 0) with the ground.
    pub fn intersect(&self, o: &Point3<f64>, r: &Vector3<f64>) -> Option<Point3<f64>> {
        if r.z >= -1e-9 {
            return None;
        }
        let top = self.max_height() + 1e-3;
        let mut t = if o.z > top { (o.z - top) / -r.z } else { 0.0 };
        let dt = 0.002 / r.norm();
        let f = |t: f64| {
            let p = o + r * t;
            p.z - self.height(p.x, p.y)
        };
        let mut prev = f(t);
        if prev < 0.0 {
            return None;
        }
        // step by a fraction of the clearance above the ground (at least 2 mm along the ray):
        // the terrain's slopes are moderate except at step risers, which are half-spaces
        let vert = -r.z;
        for _ in 0..200_000 {
            let t2 = t + (0.3 * prev / vert).max(dt);
            let cur = f(t2);
            if cur <= 0.0 {
                let (mut a, mut b) = (t, t2);
                for _ in 0..24 {
                    let m = 0.5 * (a + b);
                    if f(m) > 0.0 { a = m } else { b = m }
                }
                return Some(o + r * (0.5 * (a + b)));
            }
            prev = cur;
            t = t2;
            if prev > 50.0 {
                return None;
            }
        }
        None
    }
}

/// Appearance of the rendered ground.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Appearance {
    /// Seed of the albedo pattern.
    pub texture_seed: u64,
    /// Direction towards the light (world), normalised internally.
    pub light: Vector3<f64>,
    /// Ambient fraction of the shading.
    pub ambient: f64,
    /// Standard deviation of additive image noise, grey levels.
    pub noise_sigma: f64,
    /// Seed of the image noise (change it per frame).
    pub noise_seed: u64,
}

impl Default for Appearance {
    fn default() -> Self {
        Self {
            texture_seed: 7,
            light: Vector3::new(0.3, 0.2, 1.0),
            ambient: 0.35,
            noise_sigma: 0.0,
            noise_seed: 1,
        }
    }
}

#[inline]
fn splitmix(mut x: u64) -> u64 {
    x = x.wrapping_add(0x9E37_79B9_7F4A_7C15);
    x = (x ^ (x >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
    x = (x ^ (x >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
    x ^ (x >> 31)
}

#[inline]
fn lattice(seed: u64, i: i64, j: i64) -> f64 {
    let h = splitmix(seed ^ splitmix((i as u64).wrapping_mul(0x1F1F_1F1F) ^ (j as u64) << 32));
    (h >> 11) as f64 / (1u64 << 53) as f64
}

fn value_noise(seed: u64, x: f64, y: f64) -> f64 {
    let (fx, fy) = (x.floor(), y.floor());
    let (i, j) = (fx as i64, fy as i64);
    let s = |t: f64| t * t * (3.0 - 2.0 * t);
    let (tx, ty) = (s(x - fx), s(y - fy));
    let a = lattice(seed, i, j);
    let b = lattice(seed, i + 1, j);
    let c = lattice(seed, i, j + 1);
    let d = lattice(seed, i + 1, j + 1);
    (a * (1.0 - tx) + b * tx) * (1.0 - ty) + (c * (1.0 - tx) + d * tx) * ty
}

/// Albedo in [0.1, 0.9] at ground point `(x, y)`: three octaves of value noise (1.2, 3 and
/// 9 cm cells).
pub fn albedo(seed: u64, x: f64, y: f64) -> f64 {
    let n = 0.5 * value_noise(seed, x / 0.012, y / 0.012)
        + 0.3 * value_noise(seed ^ 0xA5, x / 0.03, y / 0.03)
        + 0.2 * value_noise(seed ^ 0x5A, x / 0.09, y / 0.09);
    0.1 + 0.8 * n
}

/// Standard normal sample from a hash (Box-Muller).
fn gauss(seed: u64, k: u64) -> f64 {
    let a = splitmix(seed ^ splitmix(k));
    let b = splitmix(a);
    let u1 = ((a >> 11) as f64 + 0.5) / (1u64 << 53) as f64;
    let u2 = (b >> 11) as f64 / (1u64 << 53) as f64;
    (-2.0 * u1.ln()).sqrt() * (std::f64::consts::TAU * u2).cos()
}

/// Renders the view of `camera` at pose `T_world_camera` (2x2 supersampled); returns the image
/// and the exact z-depth of each pixel centre (0 where the ray misses the ground).
pub fn render_view(
    terrain: &Terrain,
    camera: &PinholeCamera,
    pose: &Isometry3<f64>,
    look: &Appearance,
) -> (GrayImage, Image<f32>) {
    let (w, h) = (camera.width, camera.height);
    let light = look.light.normalize();
    let o = Point3::from(pose.translation.vector);
    let shade = |u: f64, v: f64| -> (f64, f64) {
        let r = pose.rotation * camera.ray(u, v);
        match terrain.intersect(&o, &r) {
            Some(p) => {
                let n = terrain.normal(p.x, p.y);
                let lam = look.ambient + (1.0 - look.ambient) * n.dot(&light).max(0.0);
                let z = (pose.inverse() * p).z;
                (albedo(look.texture_seed, p.x, p.y) * lam, z)
            }
            None => (0.0, 0.0),
        }
    };
    let mut pix = vec![(0u8, 0f32); w * h];
    pix.par_chunks_mut(w).enumerate().for_each(|(v, row)| {
        for (u, px) in row.iter_mut().enumerate() {
            let mut acc = 0.0;
            for (du, dv) in [(-0.25, -0.25), (0.25, -0.25), (-0.25, 0.25), (0.25, 0.25)] {
                acc += shade(u as f64 + du, v as f64 + dv).0;
            }
            let (_, z) = shade(u as f64, v as f64);
            let mut g = 255.0 * acc / 4.0;
            if look.noise_sigma > 0.0 {
                g += look.noise_sigma * gauss(look.noise_seed, (v * w + u) as u64);
            }
            *px = (g.round().clamp(0.0, 255.0) as u8, z as f32);
        }
    });
    let img = GrayImage::from_vec(w, h, pix.iter().map(|p| p.0).collect()).expect("sized");
    let depth = Image::from_vec(w, h, pix.iter().map(|p| p.1).collect()).expect("sized");
    (img, depth)
}

/// A rendered rectified stereo frame with exact left depth and disparity.
#[derive(Debug, Clone)]
pub struct StereoFrame {
    /// Left image.
    pub left: GrayImage,
    /// Right image.
    pub right: GrayImage,
    /// Exact left z-depth (0 = no ground).
    pub depth: Image<f32>,
    /// Exact left disparity (`fx B / z`, -1 = no ground).
    pub disparity: Image<f32>,
}

/// Renders the rectified pair of `calib` with the left camera at `pose` (`T_world_camera`).
pub fn render_stereo(
    terrain: &Terrain,
    calib: &StereoCalibration,
    pose: &Isometry3<f64>,
    look: &Appearance,
) -> StereoFrame {
    let right_pose = pose * Translation3::new(calib.baseline, 0.0, 0.0);
    let (left, depth) = render_view(terrain, &calib.camera, pose, look);
    let mut look_r = *look;
    look_r.noise_seed = splitmix(look.noise_seed ^ 0xDEAD);
    let (right, _) = render_view(terrain, &calib.camera, &right_pose, &look_r);
    let disparity = Image::from_vec(
        depth.width(),
        depth.height(),
        depth
            .data()
            .iter()
            .map(|&z| {
                if z > 0.0 {
                    calib.disparity_from_depth(z as f64) as f32
                } else {
                    -1.0
                }
            })
            .collect(),
    )
    .expect("sized");
    StereoFrame {
        left,
        right,
        depth,
        disparity,
    }
}

/// `T_world_camera` of an optical-frame camera at `eye` looking at `target` (`up` = world z
/// projects upwards in the image).
pub fn look_at(eye: Point3<f64>, target: Point3<f64>, up: Vector3<f64>) -> Isometry3<f64> {
    let z = (target - eye).normalize();
    let x = z.cross(&up).normalize();
    let y = z.cross(&x);
    let m = nalgebra::Matrix3::from_columns(&[x, y, z]);
    let rot = UnitQuaternion::from_matrix(&m);
    Isometry3::from_parts(Translation3::from(eye.coords), rot)
}

/// The robot-like head pose used by tests: 1.2 m high at `(x, y)`, looking 1.3 m ahead.
pub fn head_pose(x: f64, y: f64) -> Isometry3<f64> {
    look_at(
        Point3::new(x, y, 1.2),
        Point3::new(x + 1.3, y, 0.0),
        Vector3::z(),
    )
}

/// Exact z-depth of `camera` at `pose` (one ray per pixel centre, 0 = no ground).
pub fn render_depth(
    terrain: &Terrain,
    camera: &PinholeCamera,
    pose: &Isometry3<f64>,
) -> Image<f32> {
    let (w, h) = (camera.width, camera.height);
    let o = Point3::from(pose.translation.vector);
    let inv = pose.inverse();
    let mut z = vec![0f32; w * h];
    z.par_chunks_mut(w).enumerate().for_each(|(v, row)| {
        for (u, px) in row.iter_mut().enumerate() {
            let r = pose.rotation * camera.ray(u as f64, v as f64);
            if let Some(p) = terrain.intersect(&o, &r) {
                *px = (inv * p).z as f32;
            }
        }
    });
    Image::from_vec(w, h, z).expect("sized")
}
