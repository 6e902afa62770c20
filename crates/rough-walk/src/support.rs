//! The stance support of a foot from flickering contact reports.
//!
//! On gravel a simulator (or a force-sensing sole) reports one or two loaded points per foot,
//! and which ones changes from tick to tick: the solver's force distribution between the stones
//! under a rigid sole is not unique. The sole nevertheless rests on all of them. A
//! [`ContactMemory`] keeps every point seen within the last `hold` seconds (points within
//! `merge_radius` of each other, across ticks, are one point), and the stance support is the
//! convex hull of what it remembers: the polygon the foot really stands on.
//!
//! A sole that rocks between stones is supported by different triangles of that polygon in
//! turn, and the moments it can take are those of the smallest of them. While fewer than three
//! points carry the foot at once, the support given to the stack is therefore the hull scaled
//! about its centroid by [`MemorySettings::rocking_scale`]; a foot steadily loaded on three or
//! more points (flat ground, a firm landing) gets the whole hull.

use crate::geometry::convex_hull;

/// Settings of the contact memory.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct MemorySettings {
    /// How long a point is kept after it was last reported (s).
    pub hold: f64,
    /// Points closer than this on the sole plane are one point (m).
    pub merge_radius: f64,
    /// Reports with a smaller normal force are ignored (N).
    pub min_force: f64,
    /// Reports farther than this from the sole plane are ignored (m).
    pub plane_tolerance: f64,
    /// Scale of the hull about its centroid while the foot rocks (fewer than three loaded
    /// points per tick), in (0, 1].
    pub rocking_scale: f64,
    /// Time constant of the filtered "three or more loaded points" indicator (s).
    pub steadiness_time: f64,
}

impl Default for MemorySettings {
    fn default() -> Self {
        Self {
            hold: 0.5,
            merge_radius: 0.005,
            min_force: 1.0,
            plane_tolerance: 0.01,
            rocking_scale: 0.3,
            steadiness_time: 0.05,
        }
    }
}

#[derive(Clone, Copy, Debug, PartialEq)]
struct Remembered {
    xy: [f64; 2],
    last_seen: f64,
    seen: u32,
}

/// Recently reported contact points of one sole, in the sole frame.
#[derive(Clone, Debug)]
pub struct ContactMemory {
    settings: MemorySettings,
    points: Vec<Remembered>,
    xy: Vec<[f64; 2]>,
    hull: Vec<[f64; 2]>,
    support: Vec<[f64; 2]>,
    accepted: usize,
    steadiness: f64,
    rocking: bool,
    last_update: f64,
}

/// Most points a memory keeps (the oldest go first beyond it).
pub const MAX_REMEMBERED: usize = 64;

impl ContactMemory {
    /// An empty memory.
    pub fn new(settings: MemorySettings) -> Self {
        Self {
            settings,
            points: Vec::with_capacity(MAX_REMEMBERED),
            xy: Vec::with_capacity(MAX_REMEMBERED),
            hull: Vec::with_capacity(3 * MAX_REMEMBERED), // sort buffer + hull scratch
            support: Vec::with_capacity(2 * MAX_REMEMBERED),
            accepted: 0,
            steadiness: 0.0,
            rocking: true,
            last_update: f64::NAN,
        }
    }

    /// Forgets everything (the foot lifted off).
    pub fn clear(&mut self) {
        self.points.clear();
        self.hull.clear();
        self.support.clear();
        self.accepted = 0;
        self.steadiness = 0.0;
        self.rocking = true;
        self.last_update = f64::NAN;
    }

    /// Records one report at time `t`: the point and its normal force in the sole frame.
    pub fn observe(&mut self, t: f64, point_sole: [f64; 3], normal_force: f64) {
        let s = self.settings;
        if !(point_sole.iter().all(|v| v.is_finite()) && normal_force.is_finite())
            || normal_force < s.min_force
            || point_sole[2].abs() > s.plane_tolerance
        {
            return;
        }
        self.accepted += 1;
        let p = [point_sole[0], point_sole[1]];
        let r2 = s.merge_radius * s.merge_radius;
        if let Some(m) = self
            .points
            .iter_mut()
            .find(|m| (m.xy[0] - p[0]).powi(2) + (m.xy[1] - p[1]).powi(2) < r2)
        {
            // A running mean keeps a point that jitters by less than the radius in place.
            let w = 1.0 / f64::from(m.seen.saturating_add(1).min(20));
            m.xy[0] += w * (p[0] - m.xy[0]);
            m.xy[1] += w * (p[1] - m.xy[1]);
            m.last_seen = t;
            m.seen = m.seen.saturating_add(1);
            return;
        }
        if self.points.len() == MAX_REMEMBERED
            && let Some(k) = (0..self.points.len()).min_by(|&a, &b| {
                self.points[a]
                    .last_seen
                    .total_cmp(&self.points[b].last_seen)
            })
        {
            self.points.swap_remove(k);
        }
        self.points.push(Remembered {
            xy: p,
            last_seen: t,
            seen: 1,
        });
    }

    /// Ends the tick at time `t`: drops the points not reported since `t - hold`, recomputes
    /// the hull, filters the steadiness and scales the support.
    pub fn update(&mut self, t: f64) {
        let s = self.settings;
        self.points.retain(|m| t - m.last_seen <= s.hold);
        self.xy.clear();
        self.xy.extend(self.points.iter().map(|m| m.xy));
        convex_hull(&self.xy, &mut self.hull);
        // The filter starts at its first sample (a fresh stance is not rocking because of
        // the filter's own rise time).
        let a = if !self.last_update.is_finite() || s.steadiness_time <= 0.0 {
            1.0
        } else {
            ((t - self.last_update).max(0.0) / s.steadiness_time).min(1.0)
        };
        self.last_update = t;
        let steady = if self.accepted >= 3 { 1.0 } else { 0.0 };
        self.accepted = 0;
        self.steadiness += a * (steady - self.steadiness);
        // Hysteresis between the two supports.
        if self.rocking && self.steadiness > 0.7 {
            self.rocking = false;
        } else if !self.rocking && self.steadiness < 0.3 {
            self.rocking = true;
        }
        self.support.clear();
        self.support.extend_from_slice(&self.hull);
        let n = self.support.len();
        if self.rocking && n >= 3 {
            let k = s.rocking_scale.clamp(1e-3, 1.0);
            let c = self
                .support
                .iter()
                .fold([0.0, 0.0], |a, h| [a[0] + h[0], a[1] + h[1]]);
            let c = [c[0] / n as f64, c[1] / n as f64];
            for h in &mut self.support {
                h[0] = c[0] + k * (h[0] - c[0]);
                h[1] = c[1] + k * (h[1] - c[1]);
            }
        }
    }

    /// The support for the stack: the hull, scaled while the foot rocks.
    pub fn support(&self) -> &[[f64; 2]] {
        &self.support
    }

    /// Whether the foot is rocking (fewer than three loaded points per tick, filtered).
    pub fn is_rocking(&self) -> bool {
        self.rocking
    }

    /// Number of remembered points.
    pub fn len(&self) -> usize {
        self.points.len()
    }

    /// Whether nothing is remembered.
    pub fn is_empty(&self) -> bool {
        self.points.is_empty()
    }

    /// The support: the counter-clockwise hull of the remembered points (sole x-y), after the
    /// last [`update`](Self::update). Fewer than three points are given as they are.
    pub fn hull(&self) -> &[[f64; 2]] {
        &self.hull
    }

    /// The settings.
    pub fn settings(&self) -> &MemorySettings {
        &self.settings
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::geometry::signed_margin;

    #[test]
    fn flickering_corners_make_the_whole_polygon() {
        let corners = [[0.1, 0.05], [-0.1, 0.05], [-0.1, -0.05], [0.1, -0.05]];
        let mut m = ContactMemory::new(MemorySettings::default());
        // Two of the four corners per tick, a different pair each tick, with 1 mm jitter.
        for k in 0..40 {
            let t = k as f64 * 1e-3;
            for j in 0..2 {
                let c = corners[(k + 2 * j) % 4];
                let e = 1e-3 * ((k * 7 + j) % 3) as f64 - 1e-3;
                m.observe(t, [c[0] + e, c[1] - e, 0.0], 100.0);
            }
            m.update(t);
        }
        assert_eq!(m.len(), 4, "jittering reports of a corner are one point");
        assert_eq!(m.hull().len(), 4);
        assert!(signed_margin(m.hull(), [0.0, 0.0]) > 0.045);
        // Two points per tick: the foot rocks, the support is the scaled hull.
        assert!(m.is_rocking());
        let k = MemorySettings::default().rocking_scale;
        let margin = signed_margin(m.support(), [0.0, 0.0]);
        assert!((margin - k * 0.05).abs() < 2e-3, "support margin {margin}");
        // Four loaded points per tick: steady, the whole hull.
        for k in 40..200 {
            let t = k as f64 * 1e-3;
            for c in corners {
                m.observe(t, [c[0], c[1], 0.0], 100.0);
            }
            m.update(t);
        }
        assert!(!m.is_rocking());
        assert_eq!(m.support(), m.hull());
    }

    #[test]
    fn a_fresh_stance_on_three_loaded_points_is_steady_from_its_first_tick() {
        // The steadiness filter starts at its first sample: a foot landed flat gets its whole
        // hull at once, not the rocking support for the filter's rise time.
        let corners = [[0.1, 0.05], [-0.1, 0.05], [-0.1, -0.05], [0.1, -0.05]];
        for cleared in [false, true] {
            let mut m = ContactMemory::new(MemorySettings::default());
            if cleared {
                m.observe(0.0, [0.0, 0.0, 0.0], 100.0);
                m.update(0.0);
                m.clear();
            }
            for c in corners {
                m.observe(1.0, [c[0], c[1], 0.0], 100.0);
            }
            m.update(1.0);
            assert!(!m.is_rocking(), "cleared {cleared}");
            assert_eq!(m.support(), m.hull());
        }
        // One loaded point per tick from the first tick: rocking.
        let mut m = ContactMemory::new(MemorySettings::default());
        for k in 0..20 {
            let t = k as f64 * 1e-3;
            let c = corners[k % 4];
            m.observe(t, [c[0], c[1], 0.0], 100.0);
            m.update(t);
            assert!(m.is_rocking());
        }
    }

    #[test]
    fn points_expire_after_hold_and_unloaded_reports_are_ignored() {
        let s = MemorySettings::default();
        let mut m = ContactMemory::new(s);
        m.observe(0.0, [0.1, 0.0, 0.0], 50.0);
        m.observe(0.0, [0.0, 0.1, 0.0], 0.1); // unloaded
        m.observe(0.0, [0.0, -0.1, 0.05], 50.0); // off the sole plane
        m.update(0.0);
        assert_eq!(m.len(), 1);
        m.update(s.hold * 0.9);
        assert_eq!(m.len(), 1);
        m.update(s.hold * 1.1);
        assert!(m.is_empty());
    }
}
