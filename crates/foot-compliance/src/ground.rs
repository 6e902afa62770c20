//! The ground the foot lands on, as seen by the controller: height and normal at (x, y)
//! with a confidence (Sec. 4.2). Implemented by stereo-tsdf's reconstruction; [`FlatGround`]
//! is the paper's blind case.

use nalgebra::{Point2, Vector2, Vector3};

use crate::geometry::SoleGeometry;

/// What the ground model knows at one (x, y).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct GroundSample {
    /// Ground height z (world, m).
    pub height: f64,
    /// Unit ground normal (world).
    pub normal: Vector3<f64>,
    /// Confidence in [0, 1] (1: certain).
    pub confidence: f64,
}

/// A rectangle on the sole plane, used to query the ground under a foot.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct FootRect {
    /// Centre in the sole frame.
    pub center: Point2<f64>,
    /// Half length (x) and half width (y).
    pub half_extents: Vector2<f64>,
}

impl FootRect {
    /// The bounding rectangle of a sole.
    pub fn from_sole(sole: &SoleGeometry) -> Self {
        let (center, half_extents) = sole.bounding_half_extents();
        Self {
            center,
            half_extents,
        }
    }
}

/// Height and normal of the ground at world (x, y), with confidence.
pub trait GroundModel {
    /// The ground at (x, y), or `None` where the model knows nothing.
    fn sample(&self, x: f64, y: f64) -> Option<GroundSample>;

    /// The highest ground under `rect` placed at (x, y, yaw), from a `samples` × `samples`
    /// grid spanning the rectangle (corners included; `samples` is at least 2). The returned
    /// normal is the one at the highest sample; the confidence is the smallest one met,
    /// scaled by the fraction of samples the model knew. `None` when it knew none.
    /// Allocation-free.
    fn max_height_under(
        &self,
        rect: &FootRect,
        x: f64,
        y: f64,
        yaw: f64,
        samples: usize,
    ) -> Option<GroundSample> {
        let n = samples.max(2);
        let (s, c) = yaw.sin_cos();
        let mut best: Option<GroundSample> = None;
        let mut min_conf = f64::INFINITY;
        let mut known = 0usize;
        for i in 0..n {
            let u = -1.0 + 2.0 * i as f64 / (n - 1) as f64;
            for j in 0..n {
                let v = -1.0 + 2.0 * j as f64 / (n - 1) as f64;
                let lx = rect.center.x + u * rect.half_extents.x;
                let ly = rect.center.y + v * rect.half_extents.y;
                let wx = x + c * lx - s * ly;
                let wy = y + s * lx + c * ly;
                if let Some(g) = self.sample(wx, wy) {
                    if !(g.height.is_finite() && g.confidence.is_finite()) {
                        continue;
                    }
                    known += 1;
                    min_conf = min_conf.min(g.confidence);
                    if best.is_none_or(|b| g.height > b.height) {
                        best = Some(g);
                    }
                }
            }
        }
        best.map(|b| GroundSample {
            confidence: min_conf.clamp(0.0, 1.0) * known as f64 / (n * n) as f64,
            ..b
        })
    }
}

impl<G: GroundModel + ?Sized> GroundModel for &G {
    fn sample(&self, x: f64, y: f64) -> Option<GroundSample> {
        (**self).sample(x, y)
    }
    fn max_height_under(
        &self,
        rect: &FootRect,
        x: f64,
        y: f64,
        yaw: f64,
        samples: usize,
    ) -> Option<GroundSample> {
        (**self).max_height_under(rect, x, y, yaw, samples)
    }
}

/// Horizontal flat ground at a fixed height, known with full confidence: the paper's blind
/// case (the pattern generator's assumption).
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct FlatGround {
    /// Ground height z (m).
    pub height: f64,
}

impl FlatGround {
    /// Flat ground at `height`.
    pub fn new(height: f64) -> Self {
        Self { height }
    }
}

impl GroundModel for FlatGround {
    fn sample(&self, _x: f64, _y: f64) -> Option<GroundSample> {
        Some(GroundSample {
            height: self.height,
            normal: Vector3::z(),
            confidence: 1.0,
        })
    }
    fn max_height_under(
        &self,
        _rect: &FootRect,
        x: f64,
        y: f64,
        _yaw: f64,
        _samples: usize,
    ) -> Option<GroundSample> {
        self.sample(x, y)
    }
}
