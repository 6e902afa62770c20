//! The task interface: a task turns the robot state into rows `lower ≤ c·y ≤ upper` over the
//! joint accelerations `y = q̈` (Eq. 5: `J q̈ = ë* − J̇ q̇`) or over the actuated torques `y = τ`.
//! Tasks know nothing of the solver, of the formulation or of other tasks (the TSID lesson).

use std::any::Any;

use nalgebra::DMatrix;
use sot_dynamics::{Data, Model};

use super::StackError;

/// The space a task's rows are written in.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum RowSpace {
    /// Rows over the joint accelerations q̈ (nv columns).
    Acceleration,
    /// Rows over the actuated joint torques τ (n_a columns).
    Torque,
}

/// What a task may read in [`Task::update`]: the model, the dynamics terms of this cycle
/// (`compute_all_terms` has run: placements, velocities, drifts with q̈ = 0, world Jacobians,
/// CoM terms), the state and the controller time.
#[derive(Debug, Clone, Copy)]
pub struct TaskContext<'a> {
    /// The robot model.
    pub model: &'a Model,
    /// The dynamics terms of this cycle.
    pub data: &'a Data,
    /// Configuration (nq).
    pub q: &'a [f64],
    /// Velocity (nv).
    pub v: &'a [f64],
    /// Controller time in seconds (interpolation tasks and force ramps are timed against it).
    pub t: f64,
}

/// The rows a task emits in one cycle: a buffer sized once (see [`Task::max_rows`]).
#[derive(Debug, Clone)]
pub struct TaskRows {
    cols: usize,
    cap: usize,
    rows: usize,
    a: Vec<f64>,
    lower: Vec<f64>,
    upper: Vec<f64>,
    unit: Vec<Option<usize>>,
}

impl TaskRows {
    /// A buffer of `cap` rows over `cols` columns.
    pub fn new(cols: usize, cap: usize) -> Self {
        Self {
            cols,
            cap,
            rows: 0,
            a: vec![0.0; cols * cap],
            lower: vec![0.0; cap],
            upper: vec![0.0; cap],
            unit: vec![None; cap],
        }
    }

    /// Removes every row (keeps the buffers).
    pub fn clear(&mut self) {
        self.rows = 0;
    }

    fn check(&self, lower: f64, upper: f64) -> Result<(), StackError> {
        if self.rows == self.cap {
            return Err(StackError::CapacityExceeded {
                what: "rows of a task",
                capacity: self.cap,
            });
        }
        if lower.is_nan() || upper.is_nan() || lower == f64::INFINITY || upper == f64::NEG_INFINITY
        {
            return Err(StackError::NonFinite {
                what: format!("task row bounds [{lower}, {upper}]"),
            });
        }
        Ok(())
    }

    /// Appends `lower ≤ c·y ≤ upper` (equality when `lower == upper`) and returns the zeroed
    /// coefficient row `c` to fill. `lower > upper` is replaced by the equality at their midpoint.
    pub fn push(&mut self, lower: f64, upper: f64) -> Result<&mut [f64], StackError> {
        self.check(lower, upper)?;
        let i = self.rows;
        let (lower, upper) = ordered(lower, upper);
        self.lower[i] = lower;
        self.upper[i] = upper;
        self.unit[i] = None;
        self.rows += 1;
        let row = &mut self.a[i * self.cols..(i + 1) * self.cols];
        row.fill(0.0);
        Ok(row)
    }

    /// Appends the equality `c·y = b` and returns the zeroed row `c` to fill.
    pub fn push_eq(&mut self, b: f64) -> Result<&mut [f64], StackError> {
        if !b.is_finite() {
            return Err(StackError::NonFinite {
                what: format!("task reference ({b})"),
            });
        }
        self.push(b, b)
    }

    /// Appends the one-variable row `lower ≤ y[var] ≤ upper`.
    pub fn push_unit(&mut self, var: usize, lower: f64, upper: f64) -> Result<(), StackError> {
        if var >= self.cols {
            return Err(StackError::InvalidParameter {
                what: format!("row variable {var} >= {} columns", self.cols),
            });
        }
        let row = self.push(lower, upper)?;
        row[var] = 1.0;
        let i = self.rows - 1;
        self.unit[i] = Some(var);
        Ok(())
    }

    /// Appends, for every `k` with `mask[k]`, the row `J[k, :] y = rhs[k]` (`J` has `cols` columns).
    pub fn push_masked(
        &mut self,
        jac: &DMatrix<f64>,
        mask: &[bool],
        rhs: &[f64],
    ) -> Result<(), StackError> {
        for (k, _) in mask.iter().enumerate().filter(|(_, m)| **m) {
            let row = self.push_eq(rhs[k])?;
            for (c, r) in row.iter_mut().enumerate() {
                *r = jac[(k, c)];
            }
        }
        Ok(())
    }

    /// Rows pushed since the last [`TaskRows::clear`].
    pub fn rows(&self) -> usize {
        self.rows
    }
    /// Number of columns (nv or n_a).
    pub fn cols(&self) -> usize {
        self.cols
    }
    /// Coefficients of row `i`.
    pub fn row(&self, i: usize) -> &[f64] {
        &self.a[i * self.cols..(i + 1) * self.cols]
    }
    /// Lower bound of row `i`.
    pub fn lower(&self, i: usize) -> f64 {
        self.lower[i]
    }
    /// Upper bound of row `i`.
    pub fn upper(&self, i: usize) -> f64 {
        self.upper[i]
    }
    /// `Some(var)` when row `i` is `y[var]` alone.
    pub fn unit(&self, i: usize) -> Option<usize> {
        self.unit[i]
    }
}

fn ordered(lower: f64, upper: f64) -> (f64, f64) {
    if lower > upper {
        let m = 0.5 * (lower + upper);
        (m, m)
    } else {
        (lower, upper)
    }
}

/// A task of the stack. Implementations resolve names in [`Task::prepare`] (called once when
/// the task is added) and write their rows in [`Task::update`] (every cycle, allocation-free).
pub trait Task: Any + Send {
    /// Resolves frame and joint names against `model` and sizes internal buffers.
    fn prepare(&mut self, model: &Model) -> Result<(), StackError>;
    /// The most rows [`Task::update`] will push (valid after `prepare`).
    fn max_rows(&self) -> usize;
    /// The space of the rows (default: joint accelerations).
    fn space(&self) -> RowSpace {
        RowSpace::Acceleration
    }
    /// Writes this cycle's rows into `rows` (cleared by the caller).
    fn update(&mut self, ctx: &TaskContext<'_>, rows: &mut TaskRows) -> Result<(), StackError>;
    /// For typed access by name ([`StackOfTasks::task_mut`](super::StackOfTasks::task_mut)).
    fn as_any(&self) -> &dyn Any;
    /// For typed access by name.
    fn as_any_mut(&mut self) -> &mut dyn Any;
}

/// Resolves a frame name to its id.
pub(crate) fn frame_id(model: &Model, name: &str) -> Result<usize, StackError> {
    model
        .frame_id(name)
        .ok_or_else(|| StackError::UnknownFrame(name.to_string()))
}

macro_rules! impl_any {
    () => {
        fn as_any(&self) -> &dyn std::any::Any {
            self
        }
        fn as_any_mut(&mut self) -> &mut dyn std::any::Any {
            self
        }
    };
}
pub(crate) use impl_any;
