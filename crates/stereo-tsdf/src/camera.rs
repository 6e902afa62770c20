//! Pinhole intrinsics and the rectified stereo calibration.
//!
//! Camera frame: x right, y down, z forward (optical axis); pixel `(u, v)` has its centre at
//! integer coordinates.

use crate::error::{Result, StereoTsdfError, positive};
use nalgebra::{Point3, Vector3};

/// Pinhole intrinsics `K = [fx 0 cx; 0 fy cy; 0 0 1]` of a `width x height` image.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PinholeCamera {
    /// Focal length along u, pixels.
    pub fx: f64,
    /// Focal length along v, pixels.
    pub fy: f64,
    /// Principal point u, pixels.
    pub cx: f64,
    /// Principal point v, pixels.
    pub cy: f64,
    /// Image width, pixels.
    pub width: usize,
    /// Image height, pixels.
    pub height: usize,
}

impl PinholeCamera {
    /// Checked constructor (focal lengths > 0, finite principal point, non-empty image).
    pub fn new(fx: f64, fy: f64, cx: f64, cy: f64, width: usize, height: usize) -> Result<Self> {
        positive("fx", fx)?;
        positive("fy", fy)?;
        if !cx.is_finite() || !cy.is_finite() {
            return Err(StereoTsdfError::NonFinite {
                what: "principal point",
            });
        }
        if width == 0 || height == 0 {
            return Err(StereoTsdfError::ImageTooSmall {
                width,
                height,
                min: 1,
            });
        }
        Ok(Self {
            fx,
            fy,
            cx,
            cy,
            width,
            height,
        })
    }

    /// `K⁻¹ [u v 1]ᵀ`: the ray through pixel `(u, v)` with unit z.
    #[inline]
    pub fn ray(&self, u: f64, v: f64) -> Vector3<f64> {
        Vector3::new((u - self.cx) / self.fx, (v - self.cy) / self.fy, 1.0)
    }

    /// Back-projects pixel `(u, v)` at z-depth `depth`.
    #[inline]
    pub fn back_project(&self, u: f64, v: f64, depth: f64) -> Point3<f64> {
        Point3::from(self.ray(u, v) * depth)
    }

    /// Projects a camera-frame point to `(u, v)`; `None` behind the camera.
    #[inline]
    pub fn project(&self, p: &Point3<f64>) -> Option<(f64, f64)> {
        (p.z > 1e-9).then(|| (self.fx * p.x / p.z + self.cx, self.fy * p.y / p.z + self.cy))
    }

    /// The same camera at `1 / factor` resolution (pixel centres kept consistent).
    pub fn downscaled(&self, factor: usize) -> Self {
        let s = factor.max(1) as f64;
        Self {
            fx: self.fx / s,
            fy: self.fy / s,
            cx: (self.cx + 0.5) / s - 0.5,
            cy: (self.cy + 0.5) / s - 0.5,
            width: self.width / factor.max(1),
            height: self.height / factor.max(1),
        }
    }
}

/// A rectified stereo rig: both cameras share `camera`, the right one sits `baseline` metres
/// along the left camera's +x axis.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct StereoCalibration {
    /// Shared intrinsics of the rectified pair.
    pub camera: PinholeCamera,
    /// Baseline in metres (> 0).
    pub baseline: f64,
}

impl StereoCalibration {
    /// Checked constructor.
    pub fn new(camera: PinholeCamera, baseline: f64) -> Result<Self> {
        positive("baseline", baseline)?;
        Ok(Self { camera, baseline })
    }

    /// Z-depth of disparity `d` (pixels): `fx * B / d`.
    #[inline]
    pub fn depth_from_disparity(&self, d: f64) -> f64 {
        self.camera.fx * self.baseline / d
    }

    /// Disparity of z-depth `z`: `fx * B / z`.
    #[inline]
    pub fn disparity_from_depth(&self, z: f64) -> f64 {
        self.camera.fx * self.baseline / z
    }
}
