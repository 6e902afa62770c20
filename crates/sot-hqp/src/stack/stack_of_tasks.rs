//! [`StackOfTasks`]: contacts and tasks by name, both formulations, one `compute` per cycle.

use crate::solver::kernels::{add_combination, apply_reflectors_rows, axpy as kaxpy, dot as kdot};
use std::time::{Duration, Instant};

use nalgebra::{DMatrix, Vector3};
use sot_dynamics::{Data, Model, ReferenceFrame, algorithm};

use super::StackError;
use super::cod::KernelDecomposition;
use super::contact::PointContact;
use super::settings::{Capacity, Formulation, StackSettings};
use super::task::{RowSpace, Task, TaskContext, TaskRows};
use crate::solver::{Level, Status, Workspace};

/// What a level of the stack holds (for the per-level report of [`Output`]).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum LevelKind {
    /// Eq. (1) (full) or its unactuated rows (6) (condensed).
    Dynamics,
    /// Eq. (3), `J_c q̈ + J̇_c q̇ = 0` (condensed: the residual of `δ_c`, solved in closed form).
    ContactAcceleration,
    /// Eq. (4) with the maximum normal force and the friction pyramids.
    ContactForces,
    /// The tasks of one priority.
    Task {
        /// The priority given to `add_task`.
        priority: usize,
    },
    /// The last level `w_τ τ = 0`, `w_f f = 0`.
    Regularisation,
}

/// Squared violation of one level at the returned solution.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct LevelOutcome {
    /// The level.
    pub kind: LevelKind,
    /// `Σ dist(row·x, [lower, upper])²` over its rows.
    pub violation_sq: f64,
}

/// The result of one control cycle (owned by the stack, overwritten by the next cycle).
#[derive(Debug, Clone, PartialEq)]
pub struct Output {
    /// Torques of the actuated joints (n_a).
    pub tau: Vec<f64>,
    /// Joint accelerations (nv).
    pub ddq: Vec<f64>,
    /// Reaction force (world axes) at each contact, in the order of [`StackOfTasks::contact_names`].
    pub contact_forces: Vec<Vector3<f64>>,
    /// Per-level violation in priority order.
    pub levels: Vec<LevelOutcome>,
    /// Numerical rank of `J_c B` (condensed formulation; `None` for the full one): eight
    /// coplanar sole corners give 24 rows of rank 12.
    pub contact_rank: Option<usize>,
    /// Solver status.
    pub status: Status,
    /// Solver iterations.
    pub iterations: usize,
    /// Time in the HQP solver.
    pub solve_time: Duration,
    /// Time of the whole cycle (dynamics, tasks, assembly, solve, torque).
    pub total_time: Duration,
}

/// Position of `name` among the slot `names`; `what` ("task", "contact") names the kind in
/// the error.
fn slot_index<'a>(
    mut names: impl Iterator<Item = &'a str>,
    name: &str,
    what: &'static str,
) -> Result<usize, StackError> {
    names
        .position(|n| n == name)
        .ok_or_else(|| StackError::UnknownName {
            what,
            name: name.to_string(),
        })
}

struct TaskSlot {
    name: String,
    priority: usize,
    task: Box<dyn Task>,
    rows: TaskRows,
}

struct ContactSlot {
    name: String,
    contact: PointContact,
}

/// The levels and solver workspace of one formulation.
struct Assembly {
    n: usize,
    levels: Vec<Level>,
    ws: Workspace,
    used: usize,
}

impl Assembly {
    fn new(n: usize, caps: &[usize]) -> Self {
        Self {
            n,
            levels: caps.iter().map(|&c| Level::with_capacity(n, c)).collect(),
            ws: Workspace::new(n, caps),
            used: 0,
        }
    }
}

/// The assemblies of one formulation, one per problem size `n`. An exactly sized problem is
/// solved faster; when the size of a cycle has no assembly yet (the rank of `J_c B` differs from
/// the prediction), the smallest larger one is used, padded with zero columns (whose least-norm
/// value is 0). Sizes are added between cycles, when contacts change; `compute` never allocates.
struct Pool {
    caps: Vec<usize>,
    by_size: Vec<Assembly>,
}

impl Pool {
    fn new(max_n: usize, caps: Vec<usize>) -> Self {
        let by_size = vec![Assembly::new(max_n, &caps)];
        Self { caps, by_size }
    }

    fn max_n(&self) -> usize {
        self.by_size[0].n
    }

    fn ensure(&mut self, n: usize) {
        if n <= self.max_n() && !self.by_size.iter().any(|a| a.n == n) {
            self.by_size.push(Assembly::new(n, &self.caps));
        }
    }

    /// The smallest assembly with at least `n` variables.
    fn pick(&self, n: usize) -> usize {
        let mut best = 0;
        for (i, a) in self.by_size.iter().enumerate() {
            if a.n >= n && a.n < self.by_size[best].n {
                best = i;
            }
        }
        best
    }
}

/// The inverse-dynamics stack of tasks (Sec. 2 and 3.3): point contacts and tasks added and
/// removed by name between cycles, levels `dynamics ≺ contacts ≺ forces ≺ tasks by priority ≺
/// regularisation`, solved by the HQP in the full `(q̈, τ, f)` or the condensed `(u, f)` variables.
/// Every buffer is sized at construction from a [`Capacity`]; [`StackOfTasks::compute`]
/// allocates nothing.
pub struct StackOfTasks {
    model: Model,
    data: Data,
    settings: StackSettings,
    cap: Capacity,
    nv: usize,
    na: usize,
    off: usize,
    contacts: Vec<ContactSlot>,
    tasks: Vec<TaskSlot>,
    /// Contacts and tasks kept out of the problem with their storage (see `park_contact`).
    parked_contacts: Vec<ContactSlot>,
    parked_tasks: Vec<TaskSlot>,
    priorities: Vec<usize>,
    jc: Vec<f64>,
    drift: Vec<f64>,
    jac6: DMatrix<f64>,
    full: Pool,
    cond: Pool,
    kd: KernelDecomposition,
    b_dense: DMatrix<f64>,
    bv: Vec<f64>,
    bitv: Vec<f64>,
    bq: Vec<f64>,
    bdelta: Vec<f64>,
    tau0: Vec<f64>,
    col: Vec<f64>,
    ybuf: Vec<f64>,
    nu: usize,
    row: Vec<f64>,
    output: Output,
}

impl std::fmt::Debug for StackOfTasks {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("StackOfTasks")
            .field("nv", &self.nv)
            .field("formulation", &self.settings.formulation)
            .field("contacts", &self.contact_names().collect::<Vec<_>>())
            .field("tasks", &self.task_names().collect::<Vec<_>>())
            .finish()
    }
}

impl StackOfTasks {
    /// A stack for `model` with buffers sized by `capacity`.
    pub fn new(
        model: Model,
        capacity: Capacity,
        settings: StackSettings,
    ) -> Result<Self, StackError> {
        settings.validate()?;
        if capacity.max_task_levels == 0 || capacity.max_tasks == 0 {
            return Err(StackError::InvalidParameter {
                what: "capacity: max_task_levels and max_tasks must be ≥ 1".into(),
            });
        }
        let nv = model.nv;
        let na = model.n_actuated();
        let off = nv - na;
        let mc = 3 * capacity.max_contacts;
        let force_rows = capacity.max_contacts * (1 + capacity.max_friction_faces);
        let tail = capacity.max_rows_per_task_level.max(na + mc);
        let n_tail = capacity.max_task_levels + 1;
        let mut full_caps = vec![nv, mc, force_rows];
        full_caps.extend(std::iter::repeat_n(tail, n_tail));
        let mut cond_caps = vec![off, force_rows];
        cond_caps.extend(std::iter::repeat_n(tail, n_tail));
        let n_full = nv + na + mc;
        let n_cond = nv + mc;
        let data = Data::new(&model);
        let max_levels = full_caps.len();
        let mut sot = Self {
            data,
            settings,
            cap: capacity,
            nv,
            na,
            off,
            contacts: Vec::with_capacity(capacity.max_contacts),
            tasks: Vec::with_capacity(capacity.max_tasks),
            parked_contacts: Vec::with_capacity(capacity.max_contacts),
            parked_tasks: Vec::with_capacity(capacity.max_tasks),
            priorities: Vec::with_capacity(capacity.max_task_levels + 1),
            jc: vec![0.0; mc * nv],
            drift: vec![0.0; mc],
            jac6: DMatrix::zeros(6, nv),
            full: Pool::new(n_full, full_caps),
            cond: Pool::new(n_cond, cond_caps),
            kd: KernelDecomposition::new(nv, mc),
            b_dense: DMatrix::zeros(nv, nv),
            bv: vec![0.0; nv * nv],
            bitv: vec![0.0; nv * nv],
            bq: vec![0.0; nv * nv],
            bdelta: vec![0.0; nv],
            tau0: vec![0.0; na],
            col: vec![0.0; nv],
            ybuf: vec![0.0; mc],
            nu: nv,
            row: vec![0.0; n_full.max(n_cond)],
            output: Output {
                tau: vec![0.0; na],
                ddq: vec![0.0; nv],
                contact_forces: Vec::with_capacity(capacity.max_contacts),
                levels: Vec::with_capacity(max_levels + 1),
                contact_rank: None,
                status: Status::Optimal,
                iterations: 0,
                solve_time: Duration::ZERO,
                total_time: Duration::ZERO,
            },
            model,
        };
        sot.ensure_sizes();
        Ok(sot)
    }

    /// Rank of `J_c` predicted from the contact points per body: 3 for one point, 5 for two,
    /// 6 for three or more (not collinear), at most nv.
    fn predicted_contact_rank(&self) -> usize {
        let mut rank = 0;
        for (i, s) in self.contacts.iter().enumerate() {
            let joint = s.contact.joint;
            if self.contacts[..i].iter().any(|o| o.contact.joint == joint) {
                continue;
            }
            let k = self
                .contacts
                .iter()
                .filter(|o| o.contact.joint == joint)
                .count();
            rank += match k {
                1 => 3,
                2 => 5,
                _ => 6,
            };
        }
        rank.min(self.nv)
    }

    /// Adds the exactly sized assemblies for the current contact set (between cycles).
    fn ensure_sizes(&mut self) {
        let nc3 = self.nc3();
        self.full.ensure(self.nv + self.na + nc3);
        let r = self.predicted_contact_rank();
        self.cond.ensure(self.nv - r + nc3);
    }

    /// How many problem sizes (of both formulations) have a workspace. A new size, met the
    /// first time a set of contacts has a new count or rank, gets one between cycles: the only
    /// allocation of a loop that changes contacts through parking.
    pub fn prepared_sizes(&self) -> usize {
        self.full.by_size.len() + self.cond.by_size.len()
    }

    /// The model.
    pub fn model(&self) -> &Model {
        &self.model
    }
    /// The dynamics terms of the last cycle.
    pub fn data(&self) -> &Data {
        &self.data
    }
    /// The capacities.
    pub fn capacity(&self) -> &Capacity {
        &self.cap
    }
    /// The settings.
    pub fn settings(&self) -> &StackSettings {
        &self.settings
    }
    /// The formulation used by the next [`StackOfTasks::compute`].
    pub fn formulation(&self) -> Formulation {
        self.settings.formulation
    }
    /// Switches formulation (both are sized at construction).
    pub fn set_formulation(&mut self, f: Formulation) {
        self.settings.formulation = f;
    }
    /// The result of the last cycle.
    pub fn output(&self) -> &Output {
        &self.output
    }

    // ---------------------------------------------------------------- tasks

    /// Adds `task` under `name` at `priority` (0 is the highest task priority; tasks of the same
    /// priority share one level). Resolves its frames and joints now.
    pub fn add_task<T: Task>(
        &mut self,
        name: &str,
        priority: usize,
        task: T,
    ) -> Result<(), StackError> {
        self.add_boxed_task(name, priority, Box::new(task))
    }

    /// [`StackOfTasks::add_task`] for a boxed task.
    pub fn add_boxed_task(
        &mut self,
        name: &str,
        priority: usize,
        task: Box<dyn Task>,
    ) -> Result<(), StackError> {
        if self.tasks.len() == self.cap.max_tasks {
            return Err(StackError::CapacityExceeded {
                what: "tasks",
                capacity: self.cap.max_tasks,
            });
        }
        let slot = self.new_task_slot(name, priority, task)?;
        self.check_level_room(priority, slot.rows_capacity(), None)?;
        self.tasks.push(slot);
        self.update_priorities();
        Ok(())
    }

    /// Adds `task` under `name` at `priority`, parked: registered (frames resolved, storage
    /// kept) but out of the problem until [`StackOfTasks::unpark_task`].
    pub fn add_parked_task<T: Task>(
        &mut self,
        name: &str,
        priority: usize,
        task: T,
    ) -> Result<(), StackError> {
        let slot = self.new_task_slot(name, priority, Box::new(task))?;
        self.parked_tasks.push(slot);
        Ok(())
    }

    fn new_task_slot(
        &self,
        name: &str,
        priority: usize,
        mut task: Box<dyn Task>,
    ) -> Result<TaskSlot, StackError> {
        if self
            .tasks
            .iter()
            .chain(&self.parked_tasks)
            .any(|s| s.name == name)
        {
            return Err(StackError::DuplicateName {
                what: "task",
                name: name.to_string(),
            });
        }
        task.prepare(&self.model)?;
        let rows = task.max_rows();
        if rows > self.cap.max_rows_per_task_level {
            return Err(StackError::CapacityExceeded {
                what: "rows per task level",
                capacity: self.cap.max_rows_per_task_level,
            });
        }
        let cols = match task.space() {
            RowSpace::Acceleration => self.nv,
            RowSpace::Torque => self.na,
        };
        Ok(TaskSlot {
            name: name.to_string(),
            priority,
            task,
            rows: TaskRows::new(cols, rows),
        })
    }

    fn check_level_room(
        &self,
        priority: usize,
        rows: usize,
        except: Option<usize>,
    ) -> Result<(), StackError> {
        let used: usize = self
            .tasks
            .iter()
            .enumerate()
            .filter(|(i, s)| s.priority == priority && Some(*i) != except)
            .map(|(_, s)| s.rows_capacity())
            .sum();
        if used + rows > self.cap.max_rows_per_task_level {
            return Err(StackError::CapacityExceeded {
                what: "rows per task level",
                capacity: self.cap.max_rows_per_task_level,
            });
        }
        let new_level = !self
            .tasks
            .iter()
            .enumerate()
            .any(|(i, s)| s.priority == priority && Some(i) != except);
        let levels = self.priorities.len() + usize::from(new_level);
        if levels > self.cap.max_task_levels {
            return Err(StackError::CapacityExceeded {
                what: "task levels",
                capacity: self.cap.max_task_levels,
            });
        }
        Ok(())
    }

    fn update_priorities(&mut self) {
        self.priorities.clear();
        for s in &self.tasks {
            if !self.priorities.contains(&s.priority) {
                self.priorities.push(s.priority);
            }
        }
        self.priorities.sort_unstable();
    }

    fn task_index(&self, name: &str) -> Result<usize, StackError> {
        slot_index(self.tasks.iter().map(|s| s.name.as_str()), name, "task")
    }

    /// Removes the task `name` and returns it.
    pub fn remove_task(&mut self, name: &str) -> Result<Box<dyn Task>, StackError> {
        let i = self.task_index(name)?;
        let slot = self.tasks.remove(i);
        self.update_priorities();
        Ok(slot.task)
    }

    /// Moves the task `name` to another priority.
    pub fn set_task_priority(&mut self, name: &str, priority: usize) -> Result<(), StackError> {
        let i = self.task_index(name)?;
        self.check_level_room(priority, self.tasks[i].rows_capacity(), Some(i))?;
        self.tasks[i].priority = priority;
        self.update_priorities();
        Ok(())
    }

    /// The task `name` as its concrete type.
    pub fn task<T: Task>(&self, name: &str) -> Result<&T, StackError> {
        let i = self.task_index(name)?;
        self.tasks[i]
            .task
            .as_any()
            .downcast_ref::<T>()
            .ok_or_else(|| StackError::WrongTaskType(name.to_string()))
    }

    /// The task `name` (in the stack or parked) as its concrete type, to change its reference
    /// or target.
    pub fn task_mut<T: Task>(&mut self, name: &str) -> Result<&mut T, StackError> {
        let slot = match self.tasks.iter().position(|s| s.name == name) {
            Some(i) => &mut self.tasks[i],
            None => {
                let i = self.parked_task_index(name)?;
                &mut self.parked_tasks[i]
            }
        };
        slot.task
            .as_any_mut()
            .downcast_mut::<T>()
            .ok_or_else(|| StackError::WrongTaskType(name.to_string()))
    }

    fn parked_task_index(&self, name: &str) -> Result<usize, StackError> {
        slot_index(
            self.parked_tasks.iter().map(|s| s.name.as_str()),
            name,
            "task",
        )
    }

    /// Takes the task `name` out of the problem but keeps it, with its storage, for
    /// [`StackOfTasks::unpark_task`]: a controller that switches the same tasks on and off
    /// (a swing task, the extremes' z-tasks) registers them once and then allocates nothing.
    pub fn park_task(&mut self, name: &str) -> Result<(), StackError> {
        let i = self.task_index(name)?;
        let slot = self.tasks.remove(i);
        self.parked_tasks.push(slot);
        self.update_priorities();
        Ok(())
    }

    /// Puts the parked task `name` back into the problem at its priority.
    pub fn unpark_task(&mut self, name: &str) -> Result<(), StackError> {
        let i = self.parked_task_index(name)?;
        let (priority, rows) = {
            let s = &self.parked_tasks[i];
            (s.priority, s.rows_capacity())
        };
        self.check_level_room(priority, rows, None)?;
        let slot = self.parked_tasks.swap_remove(i);
        self.tasks.push(slot);
        self.update_priorities();
        Ok(())
    }

    /// Whether a task `name` is parked.
    pub fn is_task_parked(&self, name: &str) -> bool {
        self.parked_tasks.iter().any(|s| s.name == name)
    }

    /// Whether a task `name` is in the stack.
    pub fn has_task(&self, name: &str) -> bool {
        self.tasks.iter().any(|s| s.name == name)
    }

    /// Task names in insertion order.
    pub fn task_names(&self) -> impl Iterator<Item = &str> {
        self.tasks.iter().map(|s| s.name.as_str())
    }

    // ---------------------------------------------------------------- contacts

    /// Adds a point contact under `name`.
    pub fn add_contact(&mut self, name: &str, contact: PointContact) -> Result<(), StackError> {
        if self.contacts.len() == self.cap.max_contacts {
            return Err(StackError::CapacityExceeded {
                what: "contacts",
                capacity: self.cap.max_contacts,
            });
        }
        let slot = self.new_contact_slot(name, contact)?;
        self.contacts.push(slot);
        self.ensure_sizes();
        Ok(())
    }

    /// Adds a point contact under `name`, parked: registered (frame resolved, storage kept)
    /// but out of the problem until [`StackOfTasks::unpark_contact`].
    pub fn add_parked_contact(
        &mut self,
        name: &str,
        contact: PointContact,
    ) -> Result<(), StackError> {
        let slot = self.new_contact_slot(name, contact)?;
        self.parked_contacts.push(slot);
        Ok(())
    }

    fn new_contact_slot(
        &self,
        name: &str,
        mut contact: PointContact,
    ) -> Result<ContactSlot, StackError> {
        if self
            .contacts
            .iter()
            .chain(&self.parked_contacts)
            .any(|s| s.name == name)
        {
            return Err(StackError::DuplicateName {
                what: "contact",
                name: name.to_string(),
            });
        }
        if contact.faces() > self.cap.max_friction_faces {
            return Err(StackError::CapacityExceeded {
                what: "friction faces",
                capacity: self.cap.max_friction_faces,
            });
        }
        contact.prepare(&self.model)?;
        Ok(ContactSlot {
            name: name.to_string(),
            contact,
        })
    }

    fn contact_index(&self, name: &str) -> Result<usize, StackError> {
        slot_index(
            self.contacts.iter().map(|s| s.name.as_str()),
            name,
            "contact",
        )
    }

    /// Removes the contact `name` and returns it.
    pub fn remove_contact(&mut self, name: &str) -> Result<PointContact, StackError> {
        let i = self.contact_index(name)?;
        let slot = self.contacts.remove(i);
        self.ensure_sizes();
        Ok(slot.contact)
    }

    /// Removes every contact whose name starts with `prefix` (e.g. all the points of one sole,
    /// named `"l_sole/…"`) and returns how many were removed. Allocates nothing.
    pub fn remove_contacts_with_prefix(&mut self, prefix: &str) -> usize {
        let before = self.contacts.len();
        self.contacts.retain(|s| !s.name.starts_with(prefix));
        let removed = before - self.contacts.len();
        if removed > 0 {
            self.ensure_sizes();
        }
        removed
    }

    /// The contact `name`.
    pub fn contact(&self, name: &str) -> Result<&PointContact, StackError> {
        let i = self.contact_index(name)?;
        Ok(&self.contacts[i].contact)
    }

    /// The contact `name` (in the stack or parked), to move its point, ramp its force or
    /// change its normal. Its frame cannot change.
    pub fn contact_mut(&mut self, name: &str) -> Result<&mut PointContact, StackError> {
        if let Some(i) = self.contacts.iter().position(|s| s.name == name) {
            return Ok(&mut self.contacts[i].contact);
        }
        let i = self.parked_contact_index(name)?;
        Ok(&mut self.parked_contacts[i].contact)
    }

    fn parked_contact_index(&self, name: &str) -> Result<usize, StackError> {
        slot_index(
            self.parked_contacts.iter().map(|s| s.name.as_str()),
            name,
            "contact",
        )
    }

    /// Takes the contact `name` out of the problem but keeps it, with its storage, for
    /// [`StackOfTasks::unpark_contact`] (after [`PointContact::set_point`] if it is reused
    /// for another point of its frame). Registering a foot's contacts once and parking and
    /// unparking them allocates nothing, except the first time the problem takes a new size.
    pub fn park_contact(&mut self, name: &str) -> Result<(), StackError> {
        let i = self.contact_index(name)?;
        let slot = self.contacts.remove(i);
        self.parked_contacts.push(slot);
        self.ensure_sizes();
        Ok(())
    }

    /// Parks every contact whose name starts with `prefix`; returns how many.
    pub fn park_contacts_with_prefix(&mut self, prefix: &str) -> usize {
        let mut n = 0;
        let mut i = 0;
        while i < self.contacts.len() {
            if self.contacts[i].name.starts_with(prefix) {
                let slot = self.contacts.remove(i);
                self.parked_contacts.push(slot);
                n += 1;
            } else {
                i += 1;
            }
        }
        if n > 0 {
            self.ensure_sizes();
        }
        n
    }

    /// Puts the parked contact `name` back into the problem.
    pub fn unpark_contact(&mut self, name: &str) -> Result<(), StackError> {
        let i = self.parked_contact_index(name)?;
        if self.contacts.len() == self.cap.max_contacts {
            return Err(StackError::CapacityExceeded {
                what: "contacts",
                capacity: self.cap.max_contacts,
            });
        }
        let slot = self.parked_contacts.swap_remove(i);
        self.contacts.push(slot);
        self.ensure_sizes();
        Ok(())
    }

    /// Whether a contact `name` is parked.
    pub fn is_contact_parked(&self, name: &str) -> bool {
        self.parked_contacts.iter().any(|s| s.name == name)
    }

    /// Whether a contact `name` is in the stack.
    pub fn has_contact(&self, name: &str) -> bool {
        self.contacts.iter().any(|s| s.name == name)
    }

    /// Contact names, in the order of [`Output::contact_forces`].
    pub fn contact_names(&self) -> impl Iterator<Item = &str> {
        self.contacts.iter().map(|s| s.name.as_str())
    }

    /// The force of the last cycle at the contact `name`.
    pub fn contact_force(&self, name: &str) -> Result<Vector3<f64>, StackError> {
        let i = self.contact_index(name)?;
        Ok(self
            .output
            .contact_forces
            .get(i)
            .copied()
            .unwrap_or_else(Vector3::zeros))
    }

    // ---------------------------------------------------------------- cycle

    /// One control cycle at time `t` for the state `(q, v)`: dynamics terms, contact terms,
    /// task rows, assembly, HQP solve, torque. Allocation-free.
    pub fn compute(&mut self, t: f64, q: &[f64], v: &[f64]) -> Result<&Output, StackError> {
        let start = Instant::now();
        if !t.is_finite() {
            return Err(StackError::NonFinite {
                what: "time".into(),
            });
        }
        algorithm::compute_all_terms(&self.model, &mut self.data, q, v)?;
        self.contact_terms()?;
        let ctx = TaskContext {
            model: &self.model,
            data: &self.data,
            q,
            v,
            t,
        };
        for slot in &mut self.tasks {
            slot.rows.clear();
            slot.task.update(&ctx, &mut slot.rows)?;
        }
        let solve_time = match self.settings.formulation {
            Formulation::Full => self.solve_full(t)?,
            Formulation::Condensed => self.solve_condensed(t)?,
        };
        self.output.solve_time = solve_time;
        self.output.total_time = start.elapsed();
        Ok(&self.output)
    }

    fn contact_terms(&mut self) -> Result<(), StackError> {
        let (m, d, nv) = (&self.model, &self.data, self.nv);
        let lwa = ReferenceFrame::LocalWorldAligned;
        for (i, s) in self.contacts.iter().enumerate() {
            let c = &s.contact;
            algorithm::point_jacobian(m, d, c.joint, &c.placement, lwa, &mut self.jac6)?;
            let acc = algorithm::point_classical_acceleration(m, d, c.joint, &c.placement, lwa)?;
            let mut fb = Vector3::zeros();
            if let Some(f) = c.feedback {
                let vel = algorithm::point_velocity(m, d, c.joint, &c.placement, lwa)?;
                let pos = d.o_m_i[c.joint].mul(&c.placement).translation;
                fb = f.kp * (pos - f.anchor) + f.kd * vel.linear;
            }
            for k in 0..3 {
                let r = 3 * i + k;
                for col in 0..nv {
                    self.jc[r * nv + col] = self.jac6[(k, col)];
                }
                self.drift[r] = acc.linear[k] + fb[k];
            }
        }
        Ok(())
    }

    fn nc3(&self) -> usize {
        3 * self.contacts.len()
    }

    /// Pushes the rows of Eq. (4) and friction, forces starting at column `f0`.
    fn push_force_rows(
        contacts: &[ContactSlot],
        t: f64,
        level: &mut Level,
        row: &mut [f64],
        f0: usize,
    ) -> Result<(), StackError> {
        for (i, s) in contacts.iter().enumerate() {
            s.contact.force_rows(t, |c, lo, up| {
                row.fill(0.0);
                row[f0 + 3 * i..f0 + 3 * i + 3].copy_from_slice(&c);
                level.push_ineq(row, lo, up)?;
                Ok(())
            })?;
        }
        Ok(())
    }

    fn solve_full(&mut self, t: f64) -> Result<Duration, StackError> {
        let (nv, na, off) = (self.nv, self.na, self.off);
        let nc3 = self.nc3();
        let idx = self.full.pick(nv + na + nc3);
        let a = &mut self.full.by_size[idx];
        let n = a.n;
        let f0 = nv + na;
        let row = &mut self.row[..n];
        for l in &mut a.levels {
            l.clear();
        }
        // (1): A q̈ − Sᵀ τ − J_cᵀ f = −b.
        let m = &self.data.mass_matrix;
        for r in 0..nv {
            row.fill(0.0);
            for c in 0..nv {
                row[c] = m[(r, c)];
            }
            if r >= off {
                row[nv + r - off] = -1.0;
            }
            for k in 0..nc3 {
                row[f0 + k] = -self.jc[k * nv + r];
            }
            a.levels[0].push_eq(row, -self.data.nle[r])?;
        }
        // (3): J_c q̈ = −J̇_c q̇.
        for k in 0..nc3 {
            row.fill(0.0);
            row[..nv].copy_from_slice(&self.jc[k * nv..(k + 1) * nv]);
            a.levels[1].push_eq(row, -self.drift[k])?;
        }
        // (4) and friction.
        Self::push_force_rows(&self.contacts, t, &mut a.levels[2], row, f0)?;
        // Tasks.
        for (li, &p) in self.priorities.iter().enumerate() {
            let level = &mut a.levels[3 + li];
            for s in self.tasks.iter().filter(|s| s.priority == p) {
                let base = match s.task.space() {
                    RowSpace::Acceleration => 0,
                    RowSpace::Torque => nv,
                };
                let tr = &s.rows;
                for i in 0..tr.rows() {
                    if let Some(var) = tr.unit(i) {
                        level.push_bound(base + var, tr.lower(i), tr.upper(i))?;
                    } else {
                        row.fill(0.0);
                        row[base..base + tr.cols()].copy_from_slice(tr.row(i));
                        level.push_ineq(row, tr.lower(i), tr.upper(i))?;
                    }
                }
            }
        }
        // Regularisation.
        let reg = 3 + self.priorities.len();
        let (wt, wf) = (self.settings.torque_weight, self.settings.force_weight);
        for k in 0..na {
            row.fill(0.0);
            row[nv + k] = wt;
            a.levels[reg].push_eq(row, 0.0)?;
        }
        for k in 0..nc3 {
            row.fill(0.0);
            row[f0 + k] = wf;
            a.levels[reg].push_eq(row, 0.0)?;
        }
        a.used = reg + 1;
        let clock = Instant::now();
        let sol = a.ws.solve(&a.levels[..a.used], &self.settings.solver)?;
        let elapsed = clock.elapsed();
        let out = &mut self.output;
        out.ddq.copy_from_slice(&sol.x[..nv]);
        out.tau.copy_from_slice(&sol.x[nv..nv + na]);
        out.contact_forces.clear();
        for i in 0..self.contacts.len() {
            let f = &sol.x[f0 + 3 * i..f0 + 3 * i + 3];
            out.contact_forces.push(Vector3::new(f[0], f[1], f[2]));
        }
        out.status = sol.status;
        out.iterations = sol.iterations;
        out.contact_rank = None;
        out.levels.clear();
        for (k, rep) in sol.levels.iter().enumerate() {
            let kind = match k {
                0 => LevelKind::Dynamics,
                1 => LevelKind::ContactAcceleration,
                2 => LevelKind::ContactForces,
                k if k == reg => LevelKind::Regularisation,
                k => LevelKind::Task {
                    priority: self.priorities[k - 3],
                },
            };
            out.levels.push(LevelOutcome {
                kind,
                violation_sq: rep.violation_sq,
            });
        }
        Ok(elapsed)
    }

    /// The condensed terms: `G = J_c B`, its rank-revealing decomposition, `δ_c`, `V`, and the
    /// products `B V`, `B δ_c`, `B⁻ᵀ V`, `τ₀ = S(b + B⁻ᵀ δ_c)`.
    fn condense(&mut self) -> Result<(), StackError> {
        let (nv, off) = (self.nv, self.off);
        let nc3 = self.nc3();
        let (m, d) = (&self.model, &self.data);
        // Dense B (lower triangular, column-major): the products below are contiguous loops.
        algorithm::cholesky::compute_b(m, d, &mut self.b_dense)?;
        // B row-major (row i non-zero on the ancestors of i, columns ≤ i).
        let b = self.b_dense.as_slice();
        for i in 0..nv {
            for c in 0..=i {
                self.bq[i * nv + c] = b[c * nv + i];
            }
            self.bq[i * nv + i + 1..(i + 1) * nv].fill(0.0);
        }
        // G = J_c B, row k = Σ_i J_c[k, i] B[i, ..] over the non-zeros of the contact row.
        self.kd.set_rows(nc3);
        for k in 0..nc3 {
            let jk = &self.jc[k * nv..(k + 1) * nv];
            let g = self.kd.row_mut(k);
            g.fill(0.0);
            add_combination(jk, &self.bq, nv, nv, g);
        }
        self.kd.factor(self.settings.rank_tolerance);
        let r = self.kd.rank();
        self.nu = nv - r;
        // B Q = B H_0 ⋯ H_{r−1}: its columns r.. are B V, its first r give B δ_c with
        // δ_c = −G⁺ J̇_c q̇ = Q[:, ..r] w.
        let (hv, hbeta) = self.kd.reflectors();
        apply_reflectors_rows(hv, nv, hbeta, r, nv, &mut self.bq, nv, nv, false);
        for k in 0..nc3 {
            self.ybuf[k] = -self.drift[k];
        }
        let w = self.kd.pinv_coords(&self.ybuf[..nc3]);
        for i in 0..nv {
            let row = &self.bq[i * nv..(i + 1) * nv];
            self.bdelta[i] = kdot(&row[..r], w);
            self.bv[i * nv..i * nv + nv - r].copy_from_slice(&row[r..]);
        }
        // B⁻ᵀ = A B: B⁻ᵀ V = A (B V) and B⁻ᵀ δ_c = A (B δ_c), row by row over the non-zeros of
        // A (symmetric: column i is row i).
        let nu = self.nu;
        let a = d.mass_matrix.as_slice();
        for i in 0..nv {
            let ai = &a[i * nv..(i + 1) * nv];
            let (out, rest) = (&mut self.bitv[i * nv..i * nv + nu], &self.bv);
            out.fill(0.0);
            add_combination(ai, rest, nv, nu, out);
            // b + B⁻ᵀ δ_c: its unactuated part is Eq. (6)'s right-hand side, the rest τ₀.
            self.col[i] = d.nle[i] + kdot(ai, &self.bdelta);
        }
        self.tau0.copy_from_slice(&self.col[off..]);
        Ok(())
    }

    fn solve_condensed(&mut self, t: f64) -> Result<Duration, StackError> {
        algorithm::cholesky::decompose(&self.model, &mut self.data)?;
        self.condense()?;
        let (nv, na, off, nu) = (self.nv, self.na, self.off, self.nu);
        let nc3 = self.nc3();
        let idx = self.cond.pick(nu + nc3);
        let a = &mut self.cond.by_size[idx];
        let n = a.n;
        let f0 = nu;
        let row = &mut self.row[..n];
        for l in &mut a.levels {
            l.clear();
        }
        // (6): S̄ (B⁻ᵀ V u − J_cᵀ f) = −S̄ (b + B⁻ᵀ δ_c).
        for r in 0..off {
            row.fill(0.0);
            row[..nu].copy_from_slice(&self.bitv[r * nv..r * nv + nu]);
            for k in 0..nc3 {
                row[f0 + k] = -self.jc[k * nv + r];
            }
            a.levels[0].push_eq(row, -self.col[r])?;
        }
        Self::push_force_rows(&self.contacts, t, &mut a.levels[1], row, f0)?;
        // Tasks, (7).
        for (li, &p) in self.priorities.iter().enumerate() {
            let level = &mut a.levels[2 + li];
            for s in self.tasks.iter().filter(|s| s.priority == p) {
                let tr = &s.rows;
                let space = s.task.space();
                for i in 0..tr.rows() {
                    row.fill(0.0);
                    let shift = match space {
                        RowSpace::Acceleration => {
                            accel_row(tr, i, &self.bv, &self.bdelta, nv, nu, row)
                        }
                        RowSpace::Torque => torque_row(
                            tr.row(i),
                            &self.bitv,
                            &self.jc,
                            &self.tau0,
                            (nv, off, nu, nc3, f0),
                            row,
                        ),
                    };
                    level.push_ineq(row, tr.lower(i) - shift, tr.upper(i) - shift)?;
                }
            }
        }
        // Regularisation over the same physical quantities as the full formulation.
        let reg = 2 + self.priorities.len();
        let (wt, wf) = (self.settings.torque_weight, self.settings.force_weight);
        for k in 0..na {
            row.fill(0.0);
            for (r, b) in row[..nu].iter_mut().zip(&self.bitv[(off + k) * nv..]) {
                *r = wt * b;
            }
            for c in 0..nc3 {
                row[f0 + c] = -wt * self.jc[c * nv + off + k];
            }
            a.levels[reg].push_eq(row, -wt * self.tau0[k])?;
        }
        for c in 0..nc3 {
            row.fill(0.0);
            row[f0 + c] = wf;
            a.levels[reg].push_eq(row, 0.0)?;
        }
        a.used = reg + 1;
        let clock = Instant::now();
        let sol = a.ws.solve(&a.levels[..a.used], &self.settings.solver)?;
        let elapsed = clock.elapsed();
        let x = &sol.x;
        let out = &mut self.output;
        // q̈ = B(δ_c + V u).
        for i in 0..nv {
            let bvi = &self.bv[i * nv..i * nv + nu];
            out.ddq[i] = self.bdelta[i] + kdot(bvi, &x[..nu]);
        }
        // (8): τ = S(b + B⁻ᵀ(δ_c + V u) − J_cᵀ f).
        for k in 0..na {
            let bi = &self.bitv[(off + k) * nv..(off + k) * nv + nu];
            let mut tk = self.tau0[k] + kdot(bi, &x[..nu]);
            for c in 0..nc3 {
                tk -= self.jc[c * nv + off + k] * x[f0 + c];
            }
            out.tau[k] = tk;
        }
        out.contact_forces.clear();
        for i in 0..self.contacts.len() {
            let f = &x[f0 + 3 * i..f0 + 3 * i + 3];
            out.contact_forces.push(Vector3::new(f[0], f[1], f[2]));
        }
        out.status = sol.status;
        out.iterations = sol.iterations;
        out.contact_rank = Some(self.kd.rank());
        out.levels.clear();
        // The contact residual ‖J_c q̈ + J̇_c q̇‖², solved in closed form by δ_c.
        let mut contact_sq = 0.0;
        for k in 0..nc3 {
            let jr = &self.jc[k * nv..(k + 1) * nv];
            let e = kdot(jr, &out.ddq) + self.drift[k];
            contact_sq += e * e;
        }
        for (k, rep) in sol.levels.iter().enumerate() {
            let kind = match k {
                0 => LevelKind::Dynamics,
                1 => LevelKind::ContactForces,
                k if k == reg => LevelKind::Regularisation,
                k => LevelKind::Task {
                    priority: self.priorities[k - 2],
                },
            };
            if k == 1 {
                out.levels.push(LevelOutcome {
                    kind: LevelKind::ContactAcceleration,
                    violation_sq: contact_sq,
                });
            }
            out.levels.push(LevelOutcome {
                kind,
                violation_sq: rep.violation_sq,
            });
        }
        Ok(elapsed)
    }
}

/// Row (7) of an acceleration row `c·q̈` in `u`: `(c B V) u`, returning the shift `c·B δ_c`.
fn accel_row(
    tr: &TaskRows,
    i: usize,
    bv: &[f64],
    bdelta: &[f64],
    nv: usize,
    nu: usize,
    row: &mut [f64],
) -> f64 {
    if let Some(var) = tr.unit(i) {
        row[..nu].copy_from_slice(&bv[var * nv..var * nv + nu]);
        return bdelta[var];
    }
    add_combination(tr.row(i), bv, nv, nu, &mut row[..nu]);
    kdot(tr.row(i), bdelta)
}

/// A torque row `c·τ` in `(u, f)` by Eq. (8), returning the shift `c·τ₀`.
fn torque_row(
    c: &[f64],
    bitv: &[f64],
    jc: &[f64],
    tau0: &[f64],
    (nv, off, nu, nc3, f0): (usize, usize, usize, usize, usize),
    row: &mut [f64],
) -> f64 {
    let mut shift = 0.0;
    for (k, &ck) in c.iter().enumerate() {
        if ck == 0.0 {
            continue;
        }
        kaxpy(
            ck,
            &bitv[(off + k) * nv..(off + k) * nv + nu],
            &mut row[..nu],
        );
        for j in 0..nc3 {
            row[f0 + j] -= ck * jc[j * nv + off + k];
        }
        shift += ck * tau0[k];
    }
    shift
}

impl TaskSlot {
    fn rows_capacity(&self) -> usize {
        self.task.max_rows()
    }
}
