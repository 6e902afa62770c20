//! Solver settings (builder style).

use super::HqpError;

/// Settings of [`Workspace::solve`](super::Workspace::solve), built with chained setters:
///
/// ```
/// use sot_hqp::solver::Settings;
/// let s = Settings::default().max_iterations(200).damping(1e-6).warm_start(true);
/// assert_eq!(s.get_max_iterations(), 200);
/// ```
#[derive(Debug, Clone, PartialEq)]
pub struct Settings {
    pub(crate) max_iterations: usize,
    pub(crate) damping: f64,
    pub(crate) rank_tolerance: f64,
    pub(crate) primal_tolerance: f64,
    pub(crate) dual_tolerance: f64,
    pub(crate) warm_start: bool,
    pub(crate) compare_level_data: bool,
    pub(crate) cold_start_guess: bool,
}

impl Default for Settings {
    fn default() -> Self {
        Self {
            max_iterations: 1000,
            damping: 0.0,
            rank_tolerance: 1e-9,
            primal_tolerance: 1e-9,
            dual_tolerance: 1e-10,
            warm_start: true,
            compare_level_data: true,
            cold_start_guess: true,
        }
    }
}

impl Settings {
    /// Most eHQP solves (active-set iterations) before [`Status::IterationLimit`](super::Status).
    pub fn max_iterations(mut self, n: usize) -> Self {
        self.max_iterations = n;
        self
    }
    /// Damping μ ≥ 0: each level solves the damped least squares `‖A y − b‖² + μ²‖y‖²` in the
    /// directions it owns (Escande et al. 2014, Sec. 6). `0` (default) gives the exact lexicographic optimum.
    pub fn damping(mut self, mu: f64) -> Self {
        self.damping = mu;
        self
    }
    /// Relative threshold below which a projected row counts as dependent on higher-priority rows.
    pub fn rank_tolerance(mut self, tol: f64) -> Self {
        self.rank_tolerance = tol;
        self
    }
    /// Constraint-violation threshold (scaled by the row norm) of the primal steps.
    pub fn primal_tolerance(mut self, tol: f64) -> Self {
        self.primal_tolerance = tol;
        self
    }
    /// Threshold on (row-norm scaled) Lagrange multipliers of the dual check.
    pub fn dual_tolerance(mut self, tol: f64) -> Self {
        self.dual_tolerance = tol;
        self
    }
    /// Start from the previous call's active set when the shape matches (default `true`).
    pub fn warm_start(mut self, on: bool) -> Self {
        self.warm_start = on;
        self
    }
    /// Whether a level refilled between solves (`clear` and `push_*`) is compared with the rows of
    /// the previous solve, so that identical rows keep their factorisation (default `true`).
    /// With `false` only a level passed again unmodified (or a clone of it) keeps it, and the
    /// comparison and the copy of every refilled level's rows kept for it are skipped: for
    /// callers that refill their levels with new data at every call (a control loop).
    pub fn compare_level_data(mut self, on: bool) -> Self {
        self.compare_level_data = on;
        self
    }
    /// Whether a cold start guesses level 0's active inequality rows by a dual active-set
    /// method on the least-distance problem of level 1's objective, when level 1 is tall and of
    /// full column rank (default `true`): the guessed rows enter in one factorisation instead
    /// of one HCOD update each, and the active-set loop checks the guess like any other active
    /// set (same solution). `false` keeps the one-row-at-a-time cold start.
    pub fn cold_start_guess(mut self, on: bool) -> Self {
        self.cold_start_guess = on;
        self
    }
    /// The iteration limit.
    pub fn get_max_iterations(&self) -> usize {
        self.max_iterations
    }
    /// The damping μ.
    pub fn get_damping(&self) -> f64 {
        self.damping
    }

    pub(crate) fn validate(&self) -> Result<(), HqpError> {
        let positive = [
            ("rank_tolerance", self.rank_tolerance),
            ("primal_tolerance", self.primal_tolerance),
            ("dual_tolerance", self.dual_tolerance),
        ];
        for (name, value) in positive {
            if !(value.is_finite() && value > 0.0) {
                return Err(HqpError::InvalidSetting { name, value });
            }
        }
        if !(self.damping.is_finite() && self.damping >= 0.0) {
            return Err(HqpError::InvalidSetting {
                name: "damping",
                value: self.damping,
            });
        }
        if self.max_iterations == 0 {
            return Err(HqpError::InvalidSetting {
                name: "max_iterations",
                value: 0.0,
            });
        }
        Ok(())
    }
}
