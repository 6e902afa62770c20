//! Sizes and settings of a [`StackOfTasks`](super::StackOfTasks).

use crate::solver::Settings as SolverSettings;

use super::StackError;

/// Which variables the HQP is written in (Sec. 2.3 and 2.4).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Formulation {
    /// Variables `(q̈, τ, f)`: dynamics (1) ≺ contacts (3) ≺ forces (4) ≺ tasks (5) ≺ regularisation.
    Full,
    /// Variables `(u, f)` (Mansard 2012): (6) ≺ forces (4) ≺ tasks (7) ≺ regularisation, τ by (8).
    Condensed,
}

/// Capacities fixed at construction: every buffer of the stack is sized from them once.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Capacity {
    /// Most point contacts at once (default 8: two feet of four corners).
    pub max_contacts: usize,
    /// Most friction-pyramid faces per contact (default 8).
    pub max_friction_faces: usize,
    /// Most tasks (default 24).
    pub max_tasks: usize,
    /// Most distinct task priorities (default 8).
    pub max_task_levels: usize,
    /// Most rows in one task level (default 64).
    pub max_rows_per_task_level: usize,
}

impl Default for Capacity {
    fn default() -> Self {
        Self {
            max_contacts: 8,
            max_friction_faces: 8,
            max_tasks: 24,
            max_task_levels: 8,
            max_rows_per_task_level: 64,
        }
    }
}

/// Settings of the stack, built with chained setters.
#[derive(Debug, Clone, PartialEq)]
pub struct StackSettings {
    pub(crate) formulation: Formulation,
    pub(crate) rank_tolerance: f64,
    pub(crate) torque_weight: f64,
    pub(crate) force_weight: f64,
    pub(crate) solver: SolverSettings,
}

impl Default for StackSettings {
    fn default() -> Self {
        Self {
            formulation: Formulation::Condensed,
            rank_tolerance: 1e-9,
            torque_weight: 1.0,
            force_weight: 0.1,
            solver: SolverSettings::default(),
        }
    }
}

impl StackSettings {
    /// The formulation (default: [`Formulation::Condensed`], the fast path).
    pub fn formulation(mut self, f: Formulation) -> Self {
        self.formulation = f;
        self
    }
    /// Relative rank tolerance of the decomposition of `J_c B`: a pivot `|R_kk| ≤ tol·|R_00|`
    /// ends the rank (default 1e-9).
    pub fn rank_tolerance(mut self, tol: f64) -> Self {
        self.rank_tolerance = tol;
        self
    }
    /// Weights of the last level `w_τ τ = 0`, `w_f f = 0` (defaults 1 and 0.1). Both formulations
    /// end with it, so their optimum is the same unique point.
    pub fn regularisation(mut self, torque_weight: f64, force_weight: f64) -> Self {
        self.torque_weight = torque_weight;
        self.force_weight = force_weight;
        self
    }
    /// Settings of the HQP solver.
    pub fn solver(mut self, s: SolverSettings) -> Self {
        self.solver = s;
        self
    }
    /// The formulation.
    pub fn get_formulation(&self) -> Formulation {
        self.formulation
    }

    pub(crate) fn validate(&self) -> Result<(), StackError> {
        let ok = |x: f64| x.is_finite() && x > 0.0;
        if !ok(self.rank_tolerance) || self.rank_tolerance >= 1.0 {
            return Err(StackError::InvalidParameter {
                what: format!("rank tolerance {} (need 0 < tol < 1)", self.rank_tolerance),
            });
        }
        if !ok(self.torque_weight) || !ok(self.force_weight) {
            return Err(StackError::InvalidParameter {
                what: format!(
                    "regularisation weights {} and {} (need > 0)",
                    self.torque_weight, self.force_weight
                ),
            });
        }
        Ok(())
    }
}
