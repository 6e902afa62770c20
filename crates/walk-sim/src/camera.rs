//! The stereo head: two pinhole cameras on the model's head frames, rendering the textured
//! terrain by ray casting (rayon over rows), with Lambertian shading, photometric noise and
//! ground-truth depth.
//!
//! Camera frames follow the optical convention: z along the optical axis, x to the right of
//! the image, y down. A pixel (u, v) looks along ((u − cx)/fx, (v − cy)/fy, 1). The robot's own
//! body is not rendered (the HRP-2 head looks over it at the ground ahead).

use nalgebra::{Isometry3, Vector3};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use rayon::prelude::*;

use crate::error::SimError;
use crate::sim::Simulator;
use crate::terrain::Terrain;

/// Pinhole intrinsics (pixels).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Intrinsics {
    /// Image width.
    pub width: usize,
    /// Image height.
    pub height: usize,
    /// Focal length along x.
    pub fx: f64,
    /// Focal length along y.
    pub fy: f64,
    /// Principal point x.
    pub cx: f64,
    /// Principal point y.
    pub cy: f64,
}

impl Intrinsics {
    /// A camera of the given size with horizontal field of view `hfov_deg` and square pixels.
    pub fn from_fov(width: usize, height: usize, hfov_deg: f64) -> Self {
        let fx = 0.5 * width as f64 / (0.5 * hfov_deg.to_radians()).tan();
        Self {
            width,
            height,
            fx,
            fy: fx,
            cx: 0.5 * (width as f64 - 1.0),
            cy: 0.5 * (height as f64 - 1.0),
        }
    }
}

impl Default for Intrinsics {
    /// 640×480, 65° horizontal field of view (fx = fy ≈ 502.4 px).
    fn default() -> Self {
        Self::from_fov(640, 480, 65.0)
    }
}

/// The stereo head's settings.
#[derive(Clone, Debug, PartialEq)]
pub struct StereoHead {
    /// Left camera optical frame in the model.
    pub left_frame: String,
    /// Right camera optical frame in the model.
    pub right_frame: String,
    /// Intrinsics of both cameras.
    pub intrinsics: Intrinsics,
    /// Direction towards the light (world), normalised when used.
    pub light: Vector3<f64>,
    /// Ambient fraction in [0, 1].
    pub ambient: f64,
    /// Photometric noise standard deviation (gray levels, 0–255 scale).
    pub noise_std: f64,
    /// Largest rendered distance (m); farther pixels are black with infinite depth.
    pub max_range: f64,
}

impl Default for StereoHead {
    fn default() -> Self {
        Self {
            left_frame: "left_camera_optical".into(),
            right_frame: "right_camera_optical".into(),
            intrinsics: Intrinsics::default(),
            light: Vector3::new(0.3, 0.2, 1.0),
            ambient: 0.25,
            noise_std: 2.0,
            max_range: 20.0,
        }
    }
}

/// A grayscale image, row-major.
#[derive(Clone, Debug, PartialEq)]
pub struct GrayImage {
    /// Width (px).
    pub width: usize,
    /// Height (px).
    pub height: usize,
    /// Intensities, `data[v * width + u]`.
    pub data: Vec<u8>,
}

/// One rendered camera view.
#[derive(Clone, Debug, PartialEq)]
pub struct CameraView {
    /// Image.
    pub image: GrayImage,
    /// Ground-truth depth along the optical axis (m; +inf where nothing is hit), row-major.
    pub depth: Vec<f32>,
    /// Camera pose in the world (optical frame).
    pub pose: Isometry3<f64>,
}

/// A rendered stereo pair.
#[derive(Clone, Debug, PartialEq)]
pub struct StereoPair {
    /// Left view.
    pub left: CameraView,
    /// Right view.
    pub right: CameraView,
    /// Intrinsics of both views.
    pub intrinsics: Intrinsics,
    /// Baseline (m): distance between the optical centres.
    pub baseline: f64,
    /// Simulated time of the capture (s).
    pub time: f64,
}

/// Renders one view of a terrain from a camera pose.
pub fn render_view(
    terrain: &Terrain,
    pose: &Isometry3<f64>,
    head: &StereoHead,
    seed: u64,
) -> CameraView {
    let k = head.intrinsics;
    let light = if head.light.norm() > 0.0 {
        head.light.normalize()
    } else {
        Vector3::z()
    };
    let mut image = vec![0u8; k.width * k.height];
    let mut depth = vec![f32::INFINITY; k.width * k.height];
    let origin = pose.translation.vector;
    image
        .par_chunks_mut(k.width.max(1))
        .zip(depth.par_chunks_mut(k.width.max(1)))
        .enumerate()
        .for_each(|(v, (row, drow))| {
            let mut rng =
                ChaCha8Rng::seed_from_u64(seed ^ (v as u64).wrapping_mul(0x9E37_79B9_7F4A_7C15));
            for u in 0..k.width {
                let d_cam = Vector3::new((u as f64 - k.cx) / k.fx, (v as f64 - k.cy) / k.fy, 1.0);
                let dir = pose.rotation * d_cam;
                let len = dir.norm();
                let mut g = 0.0;
                if let Some((t, n)) = terrain.cast_ray(origin, dir / len, head.max_range) {
                    let p = origin + dir / len * t;
                    let shade = head.ambient + (1.0 - head.ambient) * n.dot(&light).max(0.0);
                    // Pixel footprint on the surface: range / focal, stretched by the incidence.
                    let cos_i = n.dot(&(-dir / len)).abs().max(0.2);
                    let footprint = t / k.fx / cos_i;
                    g = 255.0 * terrain.albedo_filtered(p, footprint) * shade;
                    drow[u] = (t / len) as f32;
                }
                if head.noise_std > 0.0 {
                    let u1: f64 = rng.random_range(f64::MIN_POSITIVE..1.0);
                    let u2: f64 = rng.random();
                    g += head.noise_std
                        * (-2.0 * u1.ln()).sqrt()
                        * (std::f64::consts::TAU * u2).cos();
                }
                row[u] = g.round().clamp(0.0, 255.0) as u8;
            }
        });
    CameraView {
        image: GrayImage {
            width: k.width,
            height: k.height,
            data: image,
        },
        depth,
        pose: *pose,
    }
}

/// What a stereo capture takes from the simulator's state at its instant: both camera poses,
/// the photometric noise seed and the time. The terrain never changes, so rendering it later,
/// for example on another thread while the simulation goes on, gives the pair
/// [`Simulator::render_stereo`] gives at that instant, bit for bit.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct StereoCapture {
    /// Left optical frame in the world.
    pub left_pose: Isometry3<f64>,
    /// Right optical frame in the world.
    pub right_pose: Isometry3<f64>,
    /// Seed of the photometric noise (the left view's; the right one derives from it).
    pub seed: u64,
    /// Simulated time of the capture (s).
    pub time: f64,
}

impl StereoCapture {
    /// Renders both views of `terrain` (in parallel).
    pub fn render(&self, terrain: &Terrain, head: &StereoHead) -> StereoPair {
        let (left, right) = rayon::join(
            || render_view(terrain, &self.left_pose, head, self.seed),
            || render_view(terrain, &self.right_pose, head, self.seed ^ 0xA5A5_A5A5),
        );
        StereoPair {
            baseline: (self.left_pose.translation.vector - self.right_pose.translation.vector)
                .norm(),
            left,
            right,
            intrinsics: head.intrinsics,
            time: self.time,
        }
    }
}

impl Simulator {
    /// The stereo capture of the head frames at the current state (render it with
    /// [`StereoCapture::render`]).
    pub fn stereo_capture(&self, head: &StereoHead) -> Result<StereoCapture, SimError> {
        Ok(StereoCapture {
            left_pose: self.frame_placement(&head.left_frame)?,
            right_pose: self.frame_placement(&head.right_frame)?,
            seed: self
                .steps()
                .wrapping_mul(2)
                .wrapping_add(self.settings().noise.seed),
            time: self.time(),
        })
    }

    /// Renders the stereo pair seen from the head frames at the current state.
    pub fn render_stereo(&self, head: &StereoHead) -> Result<StereoPair, SimError> {
        Ok(self.stereo_capture(head)?.render(self.terrain(), head))
    }
}
