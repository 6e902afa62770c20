//! The benchmark problems of issue 3, shared by `benches/hqp.rs` and `examples/export_bench.rs` (kept under `benches/shared/` so cargo does not take it for a bench target)
//! (which writes them as PROBLEM.json for the DAQP side-by-side).
#![allow(dead_code)]

use sot_hqp::solver::Level;

/// A small deterministic generator (PCG-style LCG), so the problems need no dependency.
pub struct Lcg(u64);

impl Lcg {
    pub fn new(seed: u64) -> Self {
        Self(seed.wrapping_mul(0x9E37_79B9_7F4A_7C15).wrapping_add(1))
    }
    /// Uniform in [-1, 1].
    pub fn uniform(&mut self) -> f64 {
        self.0 = self
            .0
            .wrapping_mul(6364136223846793005)
            .wrapping_add(1442695040888963407);
        ((self.0 >> 11) as f64 / (1u64 << 53) as f64) * 2.0 - 1.0
    }
}

fn dot(a: &[f64], b: &[f64]) -> f64 {
    a.iter().zip(b).map(|(x, y)| x * y).sum()
}

/// (a) The TSID solver-test shape: 60 variables; level 0 holds 36 equalities and 40 two-sided
/// inequalities (a feasible point exists), level 1 a 60-row least-squares cost pulling outside.
pub fn tsid_shape(seed: u64) -> Vec<Level> {
    let (n, neq, nin) = (60, 36, 40);
    let mut rng = Lcg::new(seed);
    let x0: Vec<f64> = (0..n).map(|_| rng.uniform()).collect();
    let mut a = vec![0.0; n];
    let mut hard = Level::with_capacity(n, neq + nin);
    for _ in 0..neq {
        a.iter_mut().for_each(|v| *v = rng.uniform());
        hard.push_eq(&a, dot(&a, &x0)).unwrap();
    }
    for _ in 0..nin {
        a.iter_mut().for_each(|v| *v = rng.uniform());
        let s = dot(&a, &x0);
        hard.push_ineq(
            &a,
            s - 1.0 - rng.uniform().abs(),
            s + 0.2 * rng.uniform().abs(),
        )
        .unwrap();
    }
    let mut cost = Level::with_capacity(n, n);
    for _ in 0..n {
        a.iter_mut().for_each(|v| *v = rng.uniform());
        cost.push_eq(&a, dot(&a, &x0) + 3.0 * rng.uniform())
            .unwrap();
    }
    vec![hard, cost]
}

/// Sizes of (b).
pub const NQ: usize = 36;
pub const NTAU: usize = 30;
pub const NCONTACT: usize = 8;
pub const NF: usize = 3 * NCONTACT;
pub const NVAR: usize = NQ + NTAU + NF;

/// (b) A 4-level inverse-dynamics-shaped problem in `(q̈, τ, f)`, 36 + 30 + 24 = 90 variables:
/// level 0: dynamics `M q̈ − Sᵀτ − J_cᵀ f = −h` (36 rows, Eq. 1) and contact accelerations
/// `J_c q̈ = −J̇_c q̇` (24 rows, Eq. 3); level 1: `0 ≤ f_n ≤ f_max` (8) and the linearised friction
/// pyramids `|f_t| ≤ μ f_n` (32); level 2: a 9-row CoM + foot task; level 3: a 30-row posture
/// task. `t` moves right-hand sides and data slowly (for the warm-started sequence (c)).
pub fn inverse_dynamics(seed: u64, t: f64) -> Vec<Level> {
    let mut rng = Lcg::new(seed);
    let n = NVAR;
    let (iq, itau, if_) = (0, NQ, NQ + NTAU);
    // M = B Bᵀ / NQ + I (SPD), J_c and task Jacobians dense random, slowly varying with t.
    let wobble = |rng: &mut Lcg| 1.0 + 0.01 * (t * (1.0 + 0.3 * rng.uniform())).sin();
    let b: Vec<f64> = (0..NQ * NQ).map(|_| rng.uniform()).collect();
    let mut m = vec![0.0; NQ * NQ];
    for i in 0..NQ {
        for j in 0..NQ {
            let s: f64 = (0..NQ).map(|k| b[i * NQ + k] * b[j * NQ + k]).sum();
            m[i * NQ + j] = s / NQ as f64 + if i == j { 1.0 } else { 0.0 };
        }
    }
    let jc: Vec<f64> = (0..NF * NQ)
        .map(|_| rng.uniform() * wobble(&mut rng))
        .collect();
    // A nominal consistent state: f_n ≈ weight / 8 inside the cones.
    let qdd0: Vec<f64> = (0..NQ).map(|_| 0.1 * rng.uniform()).collect();
    let tau0: Vec<f64> = (0..NTAU).map(|_| rng.uniform()).collect();
    let mu = 0.7;
    let mut f0 = [0.0; NF];
    for c in 0..NCONTACT {
        f0[3 * c + 2] = 1.0 + 0.3 * rng.uniform();
        f0[3 * c] = 0.3 * mu * f0[3 * c + 2] * rng.uniform();
        f0[3 * c + 1] = 0.3 * mu * f0[3 * c + 2] * rng.uniform();
    }
    let mut row = vec![0.0; n];
    let mut hard = Level::with_capacity(n, NQ + NF);
    for i in 0..NQ {
        row.fill(0.0);
        row[iq..iq + NQ].copy_from_slice(&m[i * NQ..(i + 1) * NQ]);
        if i >= 6 {
            row[itau + i - 6] = -1.0;
        }
        for k in 0..NF {
            row[if_ + k] = -jc[k * NQ + i];
        }
        let mut rhs = 0.0;
        for j in 0..NQ {
            rhs += m[i * NQ + j] * qdd0[j];
        }
        if i >= 6 {
            rhs -= tau0[i - 6];
        }
        for k in 0..NF {
            rhs -= jc[k * NQ + i] * f0[k];
        }
        hard.push_eq(&row, rhs + 0.01 * (0.5 * t + i as f64).sin())
            .unwrap();
    }
    for k in 0..NF {
        row.fill(0.0);
        row[iq..iq + NQ].copy_from_slice(&jc[k * NQ..(k + 1) * NQ]);
        let rhs = dot(&jc[k * NQ..(k + 1) * NQ], &qdd0);
        hard.push_eq(&row, rhs).unwrap();
    }
    let mut contact = Level::with_capacity(n, 5 * NCONTACT);
    let f_max = 2.0;
    for c in 0..NCONTACT {
        let (fx, fy, fz) = (if_ + 3 * c, if_ + 3 * c + 1, if_ + 3 * c + 2);
        contact.push_bound(fz, 0.0, f_max).unwrap();
        for (var, sign) in [(fx, 1.0), (fx, -1.0), (fy, 1.0), (fy, -1.0)] {
            row.fill(0.0);
            row[var] = sign;
            row[fz] = -mu;
            contact.push_ineq(&row, f64::NEG_INFINITY, 0.0).unwrap();
        }
    }
    // CoM (3) + foot (6) task asking for accelerations away from the nominal one.
    let mut task = Level::with_capacity(n, 9);
    for i in 0..9 {
        row.fill(0.0);
        for j in 0..NQ {
            row[iq + j] = rng.uniform() * wobble(&mut rng);
        }
        let rhs = dot(&row[..NQ], &qdd0) + 4.0 * rng.uniform() + 0.2 * (t + i as f64).sin();
        task.push_eq(&row, rhs).unwrap();
    }
    let mut posture = Level::with_capacity(n, NTAU);
    for j in 0..NTAU {
        row.fill(0.0);
        row[iq + 6 + j] = 1.0;
        posture
            .push_eq(
                &row,
                0.3 * rng.uniform() + 0.05 * (0.7 * t + j as f64).cos(),
            )
            .unwrap();
    }
    vec![hard, contact, task, posture]
}

/// Row capacities of a hierarchy.
pub fn capacities(levels: &[Level]) -> Vec<usize> {
    levels.iter().map(|l| l.capacity()).collect()
}
