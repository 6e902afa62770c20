//! `cargo xtask sim`: one closed-loop walk with a progress bar and a summary table.

use std::path::{Path, PathBuf};

use clap::Args;
use indicatif::{ProgressBar, ProgressStyle};
use rough_walk::walk::{
    BlindGround, Goal, LIMIT_EXCESS_TOLERANCE, TILTED_TOUCHDOWN, Walk, WalkOutcome, WalkReport,
    WalkSettings,
};
use walk_sim::terrain::{TERRAIN_NAMES, TerrainSpec};

/// The walk's options, shared by `cargo xtask sim` and `cargo xtask sweep`.
#[derive(Args, Clone, Debug)]
pub struct WalkArgs {
    /// Terrain: a generator name (flat, gravel, rough, obstacles, slope, stairs) or a TOML spec file.
    #[arg(long, default_value = "gravel")]
    pub(crate) terrain: String,
    /// Distance to walk (m).
    #[arg(long, conflicts_with = "duration")]
    distance: Option<f64>,
    /// Time to walk (s).
    #[arg(long)]
    duration: Option<f64>,
    /// Walking speed (m/s).
    #[arg(long, default_value_t = 0.2)]
    speed: f64,
    /// Walking direction relative to the robot's forward axis (degrees, positive left).
    #[arg(long, default_value_t = 0.0)]
    direction: f64,
    /// Robot URDF (free-flyer, with sole, IMU and camera frames).
    #[arg(long)]
    model: Option<PathBuf>,
    /// Blind mode: land towards flat ground (no stereo reconstruction).
    #[arg(long)]
    pub(crate) no_vision: bool,
    /// Follow the pattern generator in open loop (no foot compliance).
    #[arg(long)]
    no_compliance: bool,
    /// Leave wall-clock figures out of the log (same seed and flags give the same bytes).
    #[arg(long)]
    deterministic: bool,
    /// Give the controller the simulator's base state instead of the estimator's.
    #[arg(long)]
    ground_truth_base: bool,
    /// Control rate of the stack of tasks (Hz): 1000 (default) or 200 like the paper.
    #[arg(long, default_value_t = 1000.0)]
    control_rate: f64,
    /// Blind mode's ground-height error (m, positive: the ground is met late): a robustness
    /// test of the landing.
    #[arg(long, default_value_t = 0.0, allow_hyphen_values = true)]
    blind_ground_error: f64,
    /// The flat ground the blind landing aims at (and the vision landing where the map is
    /// unsure): `stance`, the more loaded standing sole's height, step by step; `start`, the
    /// horizontal plane the walk began on, throughout (the paper's pattern generator).
    #[arg(long, value_enum, default_value_t = BlindGroundArg::Stance)]
    pub(crate) blind_ground: BlindGroundArg,
    /// Stance contacts from the hull of the sensed points instead of the rigid sole's four
    /// corners held where they entered (`ControllerSettings::rigid_stance = None`).
    #[arg(long)]
    sensed_stance: bool,
    /// Time constant of the stack's joint-limit level (s;
    /// `ControllerSettings::joint_limit_horizon`). 0.01 holds the joints within millimetres of
    /// a radian of their URDF limits but completes fewer walks.
    #[arg(long, value_name = "HORIZON_S", default_value_t = 0.05)]
    joint_limit_horizon: f64,
    /// Leave the joints unbounded (walk-sim does not stop them at their URDF limits either).
    #[arg(long)]
    no_joint_limits: bool,
    /// Leave out the posture level on the chest, head and arms
    /// (`ControllerSettings::upper_body_posture = None`).
    #[arg(long)]
    no_upper_body_posture: bool,
    /// walk-mpc's state feedback in [0, 1] (`WalkConfig::com_feedback`): 0 plans in open loop.
    #[arg(long, value_name = "GAIN", default_value_t = 0.3)]
    com_feedback: f64,
}

/// `--blind-ground` values.
#[derive(Clone, Copy, Debug, PartialEq, Eq, clap::ValueEnum)]
pub enum BlindGroundArg {
    /// [`BlindGround::StanceSole`].
    Stance,
    /// [`BlindGround::WalkStart`].
    Start,
}

/// Arguments of `cargo xtask sim`.
#[derive(Args, Debug)]
pub struct SimArgs {
    #[command(flatten)]
    walk: WalkArgs,
    /// Seed of the terrain (for generator names) and of the sensor noise.
    #[arg(long, default_value_t = 1)]
    seed: u64,
    /// MCAP log to write (default target/walks/TERRAIN-seedN.mcap).
    #[arg(long)]
    out: Option<PathBuf>,
    /// No progress bar.
    #[arg(long)]
    quiet: bool,
}

fn terrain_spec(name: &str, seed: u64, root: &Path) -> Result<TerrainSpec, String> {
    if TERRAIN_NAMES.contains(&name) {
        return TerrainSpec::by_name(name, seed).map_err(|e| e.to_string());
    }
    let path = if Path::new(name).exists() {
        PathBuf::from(name)
    } else {
        root.join(name)
    };
    TerrainSpec::load(&path).map(|l| l.spec).map_err(|e| {
        format!(
            "terrain `{name}`: {e} (names: {})",
            TERRAIN_NAMES.join(", ")
        )
    })
}

/// The walk's settings from the command line, for `seed`, without a log.
pub fn walk_settings(a: &WalkArgs, seed: u64, root: &Path) -> Result<WalkSettings, String> {
    let spec = terrain_spec(&a.terrain, seed, root)?;
    let urdf = a
        .model
        .clone()
        .unwrap_or_else(|| root.join("models/hrp2/hrp2.urdf"));
    let mut s = WalkSettings::new(urdf, spec);
    s.goal = match (a.distance, a.duration) {
        (_, Some(d)) => Goal::Duration(d),
        (Some(m), None) => Goal::Distance(m),
        (None, None) => Goal::Distance(3.0),
    };
    s.speed = a.speed;
    s.direction_deg = a.direction;
    s.vision = !a.no_vision;
    s.controller.compliance = !a.no_compliance;
    s.controller.ground_truth_base = a.ground_truth_base;
    if !(a.control_rate.is_finite() && a.control_rate >= 100.0 && a.control_rate <= 1000.0) {
        return Err(format!(
            "control rate {} Hz (need 100 to 1000)",
            a.control_rate
        ));
    }
    s.controller.control_period = 1.0 / a.control_rate;
    s.seed = seed;
    s.deterministic = a.deterministic;
    s.blind_ground_error = a.blind_ground_error;
    s.blind_ground = match a.blind_ground {
        BlindGroundArg::Stance => BlindGround::StanceSole,
        BlindGroundArg::Start => BlindGround::WalkStart,
    };
    s.controller.joint_limit_horizon = (!a.no_joint_limits).then_some(a.joint_limit_horizon);
    if a.no_upper_body_posture {
        s.controller.upper_body_posture = None;
    }
    s.controller.walk.com_feedback = a.com_feedback;
    if a.sensed_stance {
        s.controller.rigid_stance = None;
    }
    Ok(s)
}

/// Runs the walk; `Err` carries the message for a non-zero exit.
pub fn run(a: SimArgs, root: &Path) -> Result<(), String> {
    let mut s = walk_settings(&a.walk, a.seed, root)?;
    let out = a.out.clone().unwrap_or_else(|| {
        root.join(format!(
            "target/walks/{}-seed{}.mcap",
            s.terrain.name(),
            a.seed
        ))
    });
    if let Some(dir) = out.parent().filter(|d| !d.as_os_str().is_empty()) {
        std::fs::create_dir_all(dir)
            .map_err(|e| format!("cannot create {}: {e}", dir.display()))?;
    }
    s.log = Some(out);
    let expected = match s.goal {
        Goal::Distance(m) => m / s.speed.max(1e-3),
        Goal::Duration(d) => d,
    } + s.stand_before
        + s.stand_after
        + 2.0;
    let walk = Walk::new(s).map_err(|e| e.to_string())?;
    let bar = if a.quiet {
        ProgressBar::hidden()
    } else {
        ProgressBar::new((expected * 10.0) as u64)
    };
    bar.set_style(
        ProgressStyle::with_template("{bar:40.cyan/blue} sim {msg} [{elapsed_precise}]")
            .map_err(|e| e.to_string())?,
    );
    let report = walk
        .run(|p| {
            bar.set_position((p.sim_time * 10.0) as u64);
            bar.set_message(format!(
                "{:6.2} s  {:5.2} m  {:3} steps  {:4.2}× real time",
                p.sim_time, p.distance, p.steps, p.real_time_factor
            ));
        })
        .map_err(|e| e.to_string())?;
    bar.finish();
    print_summary(&report);
    match report.outcome {
        WalkOutcome::Completed => Ok(()),
        WalkOutcome::Fell { time, reason } => {
            Err(format!("the robot fell at {time:.3} s: {reason}"))
        }
    }
}

fn ms(d: std::time::Duration) -> String {
    format!("{:.3} ms", d.as_secs_f64() * 1e3)
}

/// Largest and mean peak impact force over the steps of a walk (N); `None` without a step.
pub fn peak_impacts(r: &WalkReport) -> Option<(f64, f64)> {
    if r.steps.is_empty() {
        return None;
    }
    let max = r.steps.iter().map(|s| s.peak_impact).fold(0.0, f64::max);
    let mean = r.steps.iter().map(|s| s.peak_impact).sum::<f64>() / r.steps.len() as f64;
    Some((max, mean))
}

fn print_summary(r: &WalkReport) {
    let outcome = match &r.outcome {
        WalkOutcome::Completed => "no (walk completed)".to_string(),
        WalkOutcome::Fell { time, reason } => format!("YES at {time:.3} s: {reason}"),
    };
    let cases = |n: usize| r.steps.iter().filter(|s| s.case_contacts() == n).count();
    let tilted_label = format!("touchdowns on a sole tilted ≥ {TILTED_TOUCHDOWN}° (largest tilt)");
    let rows: Vec<(&str, String)> = vec![
        ("distance walked", format!("{:.3} m", r.distance)),
        ("mean speed", format!("{:.3} m/s", r.mean_speed)),
        ("steps", format!("{}", r.steps.len())),
        ("fell", outcome),
        (
            "touchdown cases 1 / 2 / ≥3 contacts",
            format!(
                "{} / {} / {} (open loop: {})",
                cases(1),
                cases(2),
                cases(3),
                cases(0)
            ),
        ),
        (&tilted_label, {
            let max = r.steps.iter().map(|s| s.tilt).fold(0.0, f64::max);
            format!("{} ({max:.1}°)", r.tilted_touchdowns())
        }),
        ("peak impact force (max, mean over steps)", {
            let (max, mean) = peak_impacts(r).unwrap_or((0.0, 0.0));
            format!("{max:.0} N, {mean:.0} N")
        }),
        (
            "collision: mean sole speed at first contact, mean / max peak",
            {
                let (speed, mean, max) = r.collisions(usize::MAX).map_or((0.0, 0.0, 0.0), |c| {
                    (c.mean_contact_speed, c.mean_peak, c.max_peak)
                });
                format!("{speed:.3} m/s, {mean:.0} N / {max:.0} N")
            },
        ),
        ("CoM tracking RMS (x-y)", format!("{:.4} m", r.com_rms)),
        (
            "min planned-ZMP margin in contact hull",
            format!(
                "{:.4} m at {:.3} s; ≥ 1 cm inside in {:.2} % of ticks",
                r.min_zmp_margin,
                r.min_zmp_margin_time,
                100.0 * r.zmp_inside_fraction
            ),
        ),
        (
            "CoP ≥ 5 mm inside hull",
            format!("{:.2} % of ticks", 100.0 * r.cop_inside_fraction),
        ),
        ("max foot slip", format!("{:.4} m", r.max_slip)),
        (
            "estimator drift (max base error)",
            format!("{:.4} m", r.estimator_drift),
        ),
        ("joints beyond their URDF position limits", {
            let e = &r.joint_limit_excess;
            if e.worst > 0.0 {
                format!(
                    "worst {:.3} rad ({} at {:.3} s); > {} rad in {:.1} % of ticks",
                    e.worst,
                    e.joint,
                    e.time,
                    LIMIT_EXCESS_TOLERANCE,
                    100.0 * e.fraction_beyond
                )
            } else {
                "none".into()
            }
        }),
        (
            "controller time per cycle (median / p99 / max)",
            format!(
                "{} / {} / {}",
                ms(r.controller.median),
                ms(r.controller.p99),
                ms(r.controller.max)
            ),
        ),
        (
            "real-time factor",
            format!(
                "{:.2}× ({:.1} s simulated in {:.1} s)",
                r.real_time_factor, r.sim_time, r.wall_time
            ),
        ),
        (
            "loop thread: simulator / stack (HQP) / MPC / compliance / vision / log",
            format!(
                "{:.3} / {:.3} ({:.3}) / {:.3} / {:.3} / {:.3} / {:.3} s",
                r.stages.simulator.as_secs_f64(),
                r.stages.stack.as_secs_f64(),
                r.stages.hqp.as_secs_f64(),
                r.stages.pattern_generator.as_secs_f64(),
                r.stages.compliance.as_secs_f64(),
                r.stages.vision.as_secs_f64(),
                r.stages.logging.as_secs_f64()
            ),
        ),
        (
            "vision: frames, render / stereo (worker) / ICP+fusion",
            format!(
                "{} frames, {:.3} / {:.3} / {:.3} s",
                r.stages.vision_frames,
                r.stages.vision_parts[0].as_secs_f64(),
                r.stages.vision_parts[1].as_secs_f64(),
                r.stages.vision_parts[2].as_secs_f64()
            ),
        ),
        (
            "MCAP log",
            r.log
                .as_ref()
                .map(|p| p.display().to_string())
                .unwrap_or_else(|| "-".into()),
        ),
    ];
    let w = rows
        .iter()
        .map(|(k, _)| k.chars().count())
        .max()
        .unwrap_or(0);
    println!();
    for (k, v) in rows {
        println!("  {k:<w$}  {v}");
    }
    if !r.steps.is_empty() {
        println!();
        println!(
            "  step  foot   lift-off  touchdown  contacts  case   tilt  peak force  contact speed  collision"
        );
        for (i, s) in r.steps.iter().enumerate() {
            println!(
                "  {:>4}  {:<5}  {:>7.3}s  {:>8.3}s  {:>8}  {:>4}  {:>4.1}°  {:>8.0} N  {:>9.3} m/s  {:>7.0} N",
                i + 1,
                format!("{:?}", s.record.side),
                s.record.lift_off,
                s.record.touchdown,
                s.record.contacts,
                s.case_contacts(),
                s.tilt,
                s.peak_impact,
                s.contact_speed,
                s.collision_peak
            );
        }
    }
}
