//! The cart-table / linear inverted pendulum model with the CoM jerk as control, Eq. (9)-(12).

use crate::error::WalkError;

/// Position, velocity and acceleration of the CoM along one horizontal axis (x̂_k of Eq. 9).
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct AxisState {
    /// Position (m).
    pub pos: f64,
    /// Velocity (m/s).
    pub vel: f64,
    /// Acceleration (m/s²).
    pub acc: f64,
}

impl AxisState {
    /// Exact integration of a constant jerk over `tau` seconds: Eq. (9) with T = `tau`.
    #[inline]
    pub fn integrate(&self, jerk: f64, tau: f64) -> AxisState {
        let t2 = tau * tau;
        AxisState {
            pos: self.pos + self.vel * tau + self.acc * t2 / 2.0 + jerk * t2 * tau / 6.0,
            vel: self.vel + self.acc * tau + jerk * t2 / 2.0,
            acc: self.acc + jerk * tau,
        }
    }

    /// The ZMP of the cart-table model, Eq. (10): `x_z = x − (z_c / g) ẍ`.
    #[inline]
    pub fn zmp(&self, height_over_gravity: f64) -> f64 {
        self.pos - height_over_gravity * self.acc
    }
}

/// Prediction matrices over a horizon of N samples (Eq. 11-12 and the position/acceleration
/// analogues), row-major, built by recursing Eq. (9)-(10) rather than from the printed closed
/// forms (the printed corner of `P_vu` is a typo: entry (i, j) is (1 + 2(i − j)) T²/2).
#[derive(Clone, Debug)]
pub struct Prediction {
    n: usize,
    period: f64,
    height_over_gravity: f64,
    /// N×3 free responses and N×N (lower-triangular Toeplitz) jerk responses.
    pps: Vec<f64>,
    ppu: Vec<f64>,
    pvs: Vec<f64>,
    pvu: Vec<f64>,
    pas: Vec<f64>,
    pau: Vec<f64>,
    pzs: Vec<f64>,
    pzu: Vec<f64>,
}

impl Prediction {
    /// Builds the matrices for `n` samples of period `period`, CoM height `com_height` and
    /// gravity `gravity`.
    pub fn new(n: usize, period: f64, com_height: f64, gravity: f64) -> Result<Self, WalkError> {
        if n == 0 {
            return Err(WalkError::InvalidConfig {
                what: "horizon must have at least one sample".into(),
            });
        }
        for (v, what) in [
            (period, "sampling period"),
            (com_height, "CoM height"),
            (gravity, "gravity"),
        ] {
            if !(v.is_finite() && v > 0.0) {
                return Err(WalkError::InvalidConfig {
                    what: format!("{what} must be finite and positive, got {v}"),
                });
            }
        }
        let hg = com_height / gravity;
        let mut p = Prediction {
            n,
            period,
            height_over_gravity: hg,
            pps: vec![0.0; 3 * n],
            ppu: vec![0.0; n * n],
            pvs: vec![0.0; 3 * n],
            pvu: vec![0.0; n * n],
            pas: vec![0.0; 3 * n],
            pau: vec![0.0; n * n],
            pzs: vec![0.0; 3 * n],
            pzu: vec![0.0; n * n],
        };
        // Free response: propagate each unit initial state through Eq. (9) with zero jerk.
        for c in 0..3 {
            let mut s = AxisState {
                pos: (c == 0) as u8 as f64,
                vel: (c == 1) as u8 as f64,
                acc: (c == 2) as u8 as f64,
            };
            for i in 0..n {
                s = s.integrate(0.0, period);
                p.pps[3 * i + c] = s.pos;
                p.pvs[3 * i + c] = s.vel;
                p.pas[3 * i + c] = s.acc;
                p.pzs[3 * i + c] = s.zmp(hg);
            }
        }
        // Forced response: a unit jerk at sample j, zero state; the result is Toeplitz.
        for j in 0..n {
            let mut s = AxisState::default();
            for i in j..n {
                s = s.integrate(if i == j { 1.0 } else { 0.0 }, period);
                p.ppu[n * i + j] = s.pos;
                p.pvu[n * i + j] = s.vel;
                p.pau[n * i + j] = s.acc;
                p.pzu[n * i + j] = s.zmp(hg);
            }
        }
        Ok(p)
    }

    /// Horizon length N.
    pub fn horizon(&self) -> usize {
        self.n
    }
    /// Sampling period T.
    pub fn period(&self) -> f64 {
        self.period
    }
    /// z_c / g.
    pub fn height_over_gravity(&self) -> f64 {
        self.height_over_gravity
    }
    /// Row `i` (sample k+1+i) of `P_ps` (3 entries).
    #[inline]
    pub fn pps(&self, i: usize) -> &[f64] {
        &self.pps[3 * i..3 * i + 3]
    }
    /// Row `i` of `P_pu` (N entries).
    #[inline]
    pub fn ppu(&self, i: usize) -> &[f64] {
        &self.ppu[self.n * i..self.n * (i + 1)]
    }
    /// Row `i` of `P_vs`, Eq. (11).
    #[inline]
    pub fn pvs(&self, i: usize) -> &[f64] {
        &self.pvs[3 * i..3 * i + 3]
    }
    /// Row `i` of `P_vu`, Eq. (11).
    #[inline]
    pub fn pvu(&self, i: usize) -> &[f64] {
        &self.pvu[self.n * i..self.n * (i + 1)]
    }
    /// Row `i` of `P_as`.
    #[inline]
    pub fn pas(&self, i: usize) -> &[f64] {
        &self.pas[3 * i..3 * i + 3]
    }
    /// Row `i` of `P_au`.
    #[inline]
    pub fn pau(&self, i: usize) -> &[f64] {
        &self.pau[self.n * i..self.n * (i + 1)]
    }
    /// Row `i` of `P_zs`, Eq. (12).
    #[inline]
    pub fn pzs(&self, i: usize) -> &[f64] {
        &self.pzs[3 * i..3 * i + 3]
    }
    /// Row `i` of `P_zu`, Eq. (12).
    #[inline]
    pub fn pzu(&self, i: usize) -> &[f64] {
        &self.pzu[self.n * i..self.n * (i + 1)]
    }
}

#[inline]
pub(crate) fn dot3(row: &[f64], s: &AxisState) -> f64 {
    row[0] * s.pos + row[1] * s.vel + row[2] * s.acc
}
