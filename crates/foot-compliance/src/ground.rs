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

/// The `primary` model where it is sure, the `fallback` elsewhere: a reconstruction that
/// falls back to the blind case ([`FlatGround`] at the stance height) where it has seen too
/// little, instead of the swing's own lift-off height.
///
/// A foot rectangle is answered by one model as a whole: the primary's highest sample when
/// its confidence reaches `min_confidence`, else the fallback's.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct FallbackGround<P, F> {
    /// The model asked first.
    pub primary: P,
    /// The model asked where the primary's confidence is below `min_confidence`.
    pub fallback: F,
    /// Least confidence of the primary's answers that are kept, in [0, 1].
    pub min_confidence: f64,
}

impl<P: GroundModel, F: GroundModel> FallbackGround<P, F> {
    fn pick(&self, primary: Option<GroundSample>) -> bool {
        primary.is_some_and(|g| g.confidence >= self.min_confidence && g.height.is_finite())
    }
}

impl<P: GroundModel, F: GroundModel> GroundModel for FallbackGround<P, F> {
    fn sample(&self, x: f64, y: f64) -> Option<GroundSample> {
        let p = self.primary.sample(x, y);
        if self.pick(p) {
            p
        } else {
            self.fallback.sample(x, y)
        }
    }

    fn max_height_under(
        &self,
        rect: &FootRect,
        x: f64,
        y: f64,
        yaw: f64,
        samples: usize,
    ) -> Option<GroundSample> {
        let p = self.primary.max_height_under(rect, x, y, yaw, samples);
        if self.pick(p) {
            p
        } else {
            self.fallback.max_height_under(rect, x, y, yaw, samples)
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A step: `high` for x > 0 with confidence `conf`, unknown for x < -1.
    struct Step {
        high: f64,
        conf: f64,
    }

    impl GroundModel for Step {
        fn sample(&self, x: f64, _y: f64) -> Option<GroundSample> {
            (x >= -1.0).then(|| GroundSample {
                height: if x > 0.0 { self.high } else { 0.0 },
                normal: Vector3::z(),
                confidence: self.conf,
            })
        }
    }

    fn rect() -> FootRect {
        FootRect {
            center: Point2::origin(),
            half_extents: Vector2::new(0.1, 0.05),
        }
    }

    #[test]
    fn the_fallback_answers_where_the_primary_is_unsure_or_blind() {
        let ground = |conf| FallbackGround {
            primary: Step { high: 0.03, conf },
            fallback: FlatGround::new(-0.02),
            min_confidence: 0.5,
        };
        // Sure: the primary's step, whose highest sample under a rectangle across it is 3 cm.
        let sure = ground(0.9);
        assert_eq!(sure.sample(0.5, 0.0).unwrap().height, 0.03);
        let under = sure.max_height_under(&rect(), 0.0, 0.0, 0.0, 5).unwrap();
        assert_eq!((under.height, under.confidence), (0.03, 0.9));
        // Blind there: the fallback's.
        assert_eq!(sure.sample(-2.0, 0.0).unwrap().height, -0.02);
        // Unsure: the fallback's, for single samples and for rectangles.
        let unsure = ground(0.4);
        assert_eq!(unsure.sample(0.5, 0.0).unwrap().height, -0.02);
        let under = unsure.max_height_under(&rect(), 0.0, 0.0, 0.0, 5).unwrap();
        assert_eq!((under.height, under.confidence), (-0.02, 1.0));
        // A rectangle half outside the primary's map scales its confidence below the bar.
        let edge = sure.max_height_under(&rect(), -1.02, 0.0, 0.0, 5).unwrap();
        assert_eq!(edge.height, -0.02);
    }
}
