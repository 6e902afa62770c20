//! Rigid contact with Coulomb friction at the velocity level, solved by projected Gauss-Seidel.
//!
//! Time stepping (Stewart–Trinkle / Moreau): with M̃ = M + dt·D (implicit joint damping),
//! the post-step velocity is v⁺ = v_free + M̃⁻¹ Jᵀ λ, where λ stacks one impulse per contact
//! point in its contact frame (normal, tangent 1, tangent 2). The contact velocities are
//! u = W λ + c with the Delassus matrix W = J M̃⁻¹ Jᵀ and c = J v_free + b (b: stabilisation).
//! Each contact must satisfy Signorini and Coulomb's law exactly (not the convex relaxation,
//! which makes sliding bodies hover):
//!
//! * 0 ≤ λₙ ⟂ uₙ ≥ 0,
//! * ‖λₜ‖ ≤ μ λₙ, and uₜ = 0 if ‖λₜ‖ < μ λₙ, else λₜ = −μ λₙ uₜ / ‖uₜ‖.
//!
//! The solver sweeps the contacts (block Gauss-Seidel): for each one it updates λₙ with the
//! normal row, then λₜ with the 2×2 tangential block, and projects λₜ on the friction disc.
//! It is warm-started with the impulses of the previous step (matched by body and position).

use nalgebra::{DMatrix, DVector};

/// Settings of the projected Gauss-Seidel solver.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct PgsSettings {
    /// Maximum number of sweeps over all contacts.
    pub max_iterations: usize,
    /// Stop when the largest impulse change of a sweep is below `tolerance · (1 + ‖λ‖∞)`.
    pub tolerance: f64,
}

impl Default for PgsSettings {
    fn default() -> Self {
        Self {
            max_iterations: 100,
            tolerance: 1e-6,
        }
    }
}

impl PgsSettings {
    /// Sets the maximum number of sweeps.
    pub fn max_iterations(mut self, n: usize) -> Self {
        self.max_iterations = n;
        self
    }
    /// Sets the relative stopping tolerance.
    pub fn tolerance(mut self, tol: f64) -> Self {
        self.tolerance = tol;
        self
    }
}

/// Outcome of one contact solve.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum SolveStatus {
    /// No contacts: nothing to solve.
    NoContact,
    /// The impulse change fell below the tolerance after `iterations` sweeps.
    Converged {
        /// Sweeps used.
        iterations: usize,
    },
    /// The sweep limit was reached; `change` is the last sweep's largest impulse change.
    MaxIterations {
        /// Sweeps used.
        iterations: usize,
        /// Largest impulse change in the last sweep (N·s).
        change: f64,
    },
}

/// Solves u = W λ + c for Coulomb contact impulses λ (3 per contact: n, t1, t2).
///
/// `lambda` holds the warm start on entry and the solution on exit. `mu[i]` is the friction
/// coefficient of contact i. Allocation-free.
pub fn solve_pgs(
    w: &DMatrix<f64>,
    c: &DVector<f64>,
    mu: &[f64],
    lambda: &mut DVector<f64>,
    settings: &PgsSettings,
) -> SolveStatus {
    let nc = mu.len();
    if nc == 0 {
        return SolveStatus::NoContact;
    }
    let n = 3 * nc;
    debug_assert!(w.nrows() >= n && c.len() >= n && lambda.len() >= n);
    // Sanitize the warm start so it is feasible.
    for i in 0..nc {
        let k = 3 * i;
        lambda[k] = lambda[k].max(0.0);
        project_disc(lambda, k, mu[i]);
    }
    let mut change = 0.0;
    for it in 1..=settings.max_iterations {
        change = 0.0_f64;
        let mut lmax = 0.0_f64;
        for i in 0..nc {
            let k = 3 * i;
            // Contact velocity u_i = W_i· λ + c_i.
            // W is symmetric: read its columns k..k+3 (contiguous) instead of rows.
            let mut u = [c[k], c[k + 1], c[k + 2]];
            let (c0, c1, c2) = (w.column(k), w.column(k + 1), w.column(k + 2));
            for j in 0..n {
                let l = lambda[j];
                u[0] += c0[j] * l;
                u[1] += c1[j] * l;
                u[2] += c2[j] * l;
            }
            let old = [lambda[k], lambda[k + 1], lambda[k + 2]];
            // Normal: λn ← max(0, λn − un / Wnn).
            let wnn = w[(k, k)];
            let ln = (old[0] - u[0] / wnn).max(0.0);
            let dln = ln - old[0];
            // Tangential velocity with the updated normal impulse and zero tangential impulse.
            let (a, b, d) = (w[(k + 1, k + 1)], w[(k + 1, k + 2)], w[(k + 2, k + 2)]);
            let u1 = u[1] + w[(k + 1, k)] * dln - a * old[1] - b * old[2];
            let u2 = u[2] + w[(k + 2, k)] * dln - b * old[1] - d * old[2];
            let (l1, l2) = coulomb_tangent(a, b, d, u1, u2, mu[i] * ln);
            lambda[k] = ln;
            lambda[k + 1] = l1;
            lambda[k + 2] = l2;
            for r in 0..3 {
                change = change.max((lambda[k + r] - old[r]).abs());
                lmax = lmax.max(lambda[k + r].abs());
            }
        }
        if change <= settings.tolerance * (1.0 + lmax) {
            return SolveStatus::Converged { iterations: it };
        }
    }
    SolveStatus::MaxIterations {
        iterations: settings.max_iterations,
        change,
    }
}

/// The tangential impulse of one contact under Coulomb's law, given the 2×2 tangential block
/// [[a, b], [b, d]] of W, the tangential velocity `ũ` at zero tangential impulse and the disc
/// radius r = μ λₙ: sticking λ = −W⁻¹ũ if it lies in the disc; otherwise the sliding impulse
/// on the circle with the resulting velocity ũ + Wλ exactly opposite to λ, i.e.
/// λ = −(W + αI)⁻¹ ũ with α > 0 such that ‖λ‖ = r (Newton on 1/‖λ(α)‖ − 1/r, monotone).
fn coulomb_tangent(a: f64, b: f64, d: f64, u1: f64, u2: f64, r: f64) -> (f64, f64) {
    if r <= 0.0 {
        return (0.0, 0.0);
    }
    let det = a * d - b * b;
    if det > 1e-14 * (a * d).max(1e-300) {
        let (l1, l2) = (-(d * u1 - b * u2) / det, -(a * u2 - b * u1) / det);
        if l1 * l1 + l2 * l2 <= r * r {
            return (l1, l2);
        }
    }
    // Eigen-decomposition of the symmetric 2×2 block.
    let tr = 0.5 * (a + d);
    let disc = (0.25 * (a - d) * (a - d) + b * b).sqrt();
    let (e1, e2) = (tr + disc, (tr - disc).max(0.0));
    let (c, s) = if b.abs() > 1e-300 || (a - d).abs() > 1e-300 {
        let ang = 0.5 * (2.0 * b).atan2(a - d);
        (ang.cos(), ang.sin())
    } else {
        (1.0, 0.0)
    };
    // ũ in the eigenbasis.
    let (p1, p2) = (c * u1 + s * u2, -s * u1 + c * u2);
    let mut alpha = 0.0_f64;
    for _ in 0..50 {
        let (d1, d2) = (e1 + alpha, e2 + alpha);
        let n2 = if d1 > 0.0 {
            p1 * p1 / (d1 * d1)
        } else {
            f64::INFINITY
        } + if d2 > 0.0 {
            p2 * p2 / (d2 * d2)
        } else if p2 == 0.0 {
            0.0
        } else {
            f64::INFINITY
        };
        if !n2.is_finite() {
            alpha = alpha.max(1e-12 * (1.0 + tr)) * 2.0 + 1e-12;
            continue;
        }
        let n = n2.sqrt();
        let psi = 1.0 / n - 1.0 / r;
        let dpsi = (p1 * p1 / (d1 * d1 * d1) + p2 * p2 / (d2 * d2 * d2)) / (n2 * n);
        let step = psi / dpsi;
        alpha = (alpha - step).max(0.0);
        if step.abs() <= 1e-14 * (1.0 + alpha) {
            break;
        }
    }
    let (q1, q2) = (-p1 / (e1 + alpha), -p2 / (e2 + alpha));
    // Back to the contact tangents, scaled exactly onto the circle.
    let (l1, l2) = (c * q1 - s * q2, s * q1 + c * q2);
    let n = (l1 * l1 + l2 * l2).sqrt();
    if n > 0.0 {
        (l1 * r / n, l2 * r / n)
    } else {
        (0.0, 0.0)
    }
}

#[inline]
fn project_disc(lambda: &mut DVector<f64>, k: usize, mu: f64) {
    let r = mu * lambda[k];
    let t = (lambda[k + 1] * lambda[k + 1] + lambda[k + 2] * lambda[k + 2]).sqrt();
    if t > r {
        let s = if t > 0.0 { r / t } else { 0.0 };
        lambda[k + 1] *= s;
        lambda[k + 2] *= s;
    }
}
