//! Projective point-to-plane ICP (step 2 of Sec. 4.1; KinectFusion Sec. 3.5) between a filtered
//! depth map and the surface ray cast from the model, started at the kinematic pose.
//!
//! The increment `ξ = (ω, υ)` acts about the current camera centre `c`:
//! `p ↦ exp(ω)(p − c) + c + υ`, residual `r = nᵀ(p − q)` for the measured point `p` and the
//! predicted vertex `q` with normal `n`, Jacobian `[((p − c) × n)ᵀ, nᵀ]`, Huber weights.
//! Directions whose eigenvalue of `JᵀWJ` (rotations scaled by the mean range) is below
//! `degeneracy_ratio × λ_max` are not observable (on flat ground: yaw and the two horizontal
//! translations); the update is restricted to the observable subspace so the kinematic prior
//! is kept there.

use crate::camera::PinholeCamera;
use crate::error::{Result, StereoTsdfError, positive};
use crate::image::Image;
use crate::tsdf::SurfacePrediction;
use nalgebra::{
    Isometry3, Matrix6, Point3, SymmetricEigen, Translation3, UnitQuaternion, Vector3, Vector6,
};
use rayon::prelude::*;

/// Settings of [`Icp`].
#[derive(Debug, Clone, PartialEq)]
pub struct IcpSettings {
    /// Gauss-Newton iterations at most.
    pub max_iterations: usize,
    /// Correspondences farther apart are rejected, m.
    pub max_distance: f64,
    /// Huber threshold of the point-to-plane residual, m.
    pub huber_delta: f64,
    /// Relative eigenvalue below which a direction is degenerate.
    pub degeneracy_ratio: f64,
    /// Stop when the scaled increment is below this (m / rad·m).
    pub tolerance: f64,
    /// Pixel stride over the measured depth.
    pub stride: usize,
    /// Fewer correspondences fail the alignment.
    pub min_correspondences: usize,
    /// Directions ICP may correct, `(ω_x, ω_y, ω_z, υ_x, υ_y, υ_z)` in world axes about the
    /// camera centre; the others keep the kinematic prior (and count as degenerate). With
    /// `[true, true, false, false, false, true]` only roll, pitch and height are estimated.
    pub free_directions: [bool; 6],
}

impl Default for IcpSettings {
    fn default() -> Self {
        Self {
            max_iterations: 15,
            max_distance: 0.08,
            huber_delta: 0.01,
            degeneracy_ratio: 2e-4,
            tolerance: 1e-5,
            stride: 1,
            min_correspondences: 100,
            free_directions: [true; 6],
        }
    }
}

/// How an alignment ended.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum IcpStatus {
    /// The increment fell below the tolerance.
    Converged,
    /// The iteration budget ran out.
    MaxIterations,
    /// Too few correspondences: the initial pose is returned.
    TooFewCorrespondences,
}

/// Result of [`Icp::align`].
#[derive(Debug, Clone, PartialEq)]
pub struct IcpReport {
    /// Termination.
    pub status: IcpStatus,
    /// Estimated `T_world_camera`.
    pub pose: Isometry3<f64>,
    /// Iterations run.
    pub iterations: usize,
    /// Correspondences of the last iteration.
    pub correspondences: usize,
    /// RMS point-to-plane residual of the last iteration, m.
    pub rms_residual: f64,
    /// Eigenvalues of the scaled `JᵀWJ` (ascending).
    pub eigenvalues: Vector6<f64>,
    /// Matching eigenvectors (columns) in the scaled `(L ω, υ)` coordinates.
    pub eigenvectors: Matrix6<f64>,
    /// Number of degenerate directions (the first columns of `eigenvectors`).
    pub degenerate: usize,
}

/// Rows of the depth image summed together before the blocks' sums are added in order.
const ROWS_PER_BLOCK: usize = 4;

/// Projective point-to-plane ICP with its buffers.
pub struct Icp {
    settings: IcpSettings,
    /// The normal equations of each block of rows, summed in block order afterwards so that
    /// the result does not depend on how rayon splits the work (a parallel `reduce` adds the
    /// partial sums in a different order from run to run, and a closed-loop walk amplifies
    /// the last bits). Grown on the first call for an image size, reused after.
    blocks: std::sync::Mutex<Vec<Normal6>>,
}

#[derive(Clone, Copy)]
struct Normal6 {
    a: [f64; 21],
    b: [f64; 6],
    r2: f64,
    n: usize,
    range: f64,
}

impl Normal6 {
    fn zero() -> Self {
        Self {
            a: [0.0; 21],
            b: [0.0; 6],
            r2: 0.0,
            n: 0,
            range: 0.0,
        }
    }
    fn add(mut self, o: &Self) -> Self {
        for i in 0..21 {
            self.a[i] += o.a[i];
        }
        for i in 0..6 {
            self.b[i] += o.b[i];
        }
        self.r2 += o.r2;
        self.n += o.n;
        self.range += o.range;
        self
    }
}

impl Icp {
    /// An aligner with `settings`.
    pub fn new(settings: IcpSettings) -> Result<Self> {
        positive("max_distance", settings.max_distance)?;
        positive("huber_delta", settings.huber_delta)?;
        positive("degeneracy_ratio", settings.degeneracy_ratio)?;
        if settings.stride == 0 {
            return Err(StereoTsdfError::InvalidParameter {
                name: "stride",
                value: 0.0,
                reason: "must be >= 1",
            });
        }
        Ok(Self {
            settings,
            blocks: std::sync::Mutex::new(Vec::new()),
        })
    }

    /// The settings.
    pub fn settings(&self) -> &IcpSettings {
        &self.settings
    }

    /// Aligns `depth` (seen by `camera`) to `prediction`, starting from `initial =
    /// T_world_camera` (the kinematic pose).
    pub fn align(
        &self,
        depth: &Image<f32>,
        camera: &PinholeCamera,
        prediction: &SurfacePrediction,
        initial: &Isometry3<f64>,
    ) -> Result<IcpReport> {
        if depth.size() != (camera.width, camera.height) {
            return Err(StereoTsdfError::SizeMismatch {
                left: depth.size(),
                right: (camera.width, camera.height),
            });
        }
        if !initial.translation.vector.iter().all(|x| x.is_finite()) {
            return Err(StereoTsdfError::NonFinite {
                what: "initial pose",
            });
        }
        let s = &self.settings;
        let mut pose = *initial;
        let mut report = IcpReport {
            status: IcpStatus::MaxIterations,
            pose,
            iterations: 0,
            correspondences: 0,
            rms_residual: f64::NAN,
            eigenvalues: Vector6::zeros(),
            eigenvectors: Matrix6::identity(),
            degenerate: 0,
        };
        for it in 0..s.max_iterations {
            let sys = self.build(depth, camera, prediction, &pose);
            report.iterations = it + 1;
            report.correspondences = sys.n;
            if sys.n < s.min_correspondences {
                report.status = IcpStatus::TooFewCorrespondences;
                report.pose = *initial;
                return Ok(report);
            }
            report.rms_residual = (sys.r2 / sys.n as f64).sqrt();
            let l = (sys.range / sys.n as f64).max(1e-3);
            let mut a = Matrix6::zeros();
            let mut k = 0;
            for i in 0..6 {
                for j in i..6 {
                    a[(i, j)] = sys.a[k];
                    a[(j, i)] = sys.a[k];
                    k += 1;
                }
            }
            let mut b = Vector6::from_column_slice(&sys.b);
            // scale rotations by the mean range so both blocks are in metres
            let mut scale = Vector6::repeat(1.0);
            for i in 0..3 {
                scale[i] = 1.0 / l;
            }
            for i in 0..6 {
                for j in 0..6 {
                    a[(i, j)] *= scale[i] * scale[j];
                }
                b[i] *= scale[i];
            }
            for i in 0..6 {
                if !s.free_directions[i] {
                    for j in 0..6 {
                        a[(i, j)] = 0.0;
                        a[(j, i)] = 0.0;
                    }
                    b[i] = 0.0;
                }
            }
            let eig = SymmetricEigen::new(a);
            let mut order: [usize; 6] = [0, 1, 2, 3, 4, 5];
            order.sort_by(|&i, &j| eig.eigenvalues[i].total_cmp(&eig.eigenvalues[j]));
            let lmax = eig.eigenvalues[order[5]].max(1e-300);
            let mut step = Vector6::zeros();
            let mut degenerate = 0;
            for (rank, &i) in order.iter().enumerate() {
                let lam = eig.eigenvalues[i];
                let vec = eig.eigenvectors.column(i);
                report.eigenvalues[rank] = lam;
                report.eigenvectors.set_column(rank, &vec);
                if lam < s.degeneracy_ratio * lmax {
                    degenerate += 1;
                    continue;
                }
                step -= vec * (vec.dot(&b) / lam);
            }
            report.degenerate = degenerate;
            let norm = step.norm();
            // unscale: ω = L^{-1} ω'
            let omega = Vector3::new(step[0], step[1], step[2]) * (1.0 / l);
            let ups = Vector3::new(step[3], step[4], step[5]);
            let c = pose.translation.vector;
            let dr = UnitQuaternion::from_scaled_axis(omega);
            pose = Isometry3::from_parts(Translation3::from(c + ups), dr * pose.rotation);
            if norm < s.tolerance {
                report.status = IcpStatus::Converged;
                break;
            }
        }
        report.pose = pose;
        Ok(report)
    }

    fn build(
        &self,
        depth: &Image<f32>,
        camera: &PinholeCamera,
        pred: &SurfacePrediction,
        pose: &Isometry3<f64>,
    ) -> Normal6 {
        let s = &self.settings;
        let (w, h) = depth.size();
        let pinv = pred.pose.inverse();
        let (pw, ph) = (pred.camera.width, pred.camera.height);
        let c = pose.translation.vector;
        let d = depth.data();
        let rows: usize = h.div_ceil(s.stride);
        let mut blocks = self
            .blocks
            .lock()
            .unwrap_or_else(std::sync::PoisonError::into_inner);
        blocks.resize(rows.div_ceil(ROWS_PER_BLOCK), Normal6::zero());
        blocks.par_iter_mut().enumerate().for_each(|(block, acc)| {
            *acc = Normal6::zero();
            let first = block * ROWS_PER_BLOCK;
            for v in (first..(first + ROWS_PER_BLOCK).min(rows)).map(|r| r * s.stride) {
                for u in (0..w).step_by(s.stride) {
                    let z = d[v * w + u];
                    if !(z > 0.0 && z.is_finite()) {
                        continue;
                    }
                    let p = pose * camera.back_project(u as f64, v as f64, z as f64);
                    let Some((x, y)) = pred.camera.project(&(pinv * p)) else {
                        continue;
                    };
                    let (xi, yi) = (x.round(), y.round());
                    if xi < 0.0 || yi < 0.0 || xi >= pw as f64 || yi >= ph as f64 {
                        continue;
                    }
                    let k = yi as usize * pw + xi as usize;
                    let q = pred.vertices[k];
                    if q[0].is_nan() {
                        continue;
                    }
                    let nq = pred.normals[k];
                    let q = Point3::new(q[0] as f64, q[1] as f64, q[2] as f64);
                    let n = Vector3::new(nq[0] as f64, nq[1] as f64, nq[2] as f64);
                    if (p - q).norm() > s.max_distance {
                        continue;
                    }
                    let r = n.dot(&(p - q));
                    let arm = p.coords - c;
                    let jr = arm.cross(&n);
                    let j = [jr.x, jr.y, jr.z, n.x, n.y, n.z];
                    let wgt = if r.abs() <= s.huber_delta {
                        1.0
                    } else {
                        s.huber_delta / r.abs()
                    };
                    let mut kk = 0;
                    for a in 0..6 {
                        for b in a..6 {
                            acc.a[kk] += wgt * j[a] * j[b];
                            kk += 1;
                        }
                        acc.b[a] += wgt * j[a] * r;
                    }
                    acc.r2 += r * r;
                    acc.n += 1;
                    acc.range += arm.norm();
                }
            }
        });
        blocks.iter().fold(Normal6::zero(), |a, b| a.add(b))
    }
}
