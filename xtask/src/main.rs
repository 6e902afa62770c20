//! `cargo xtask <command>`: the workspace's user-facing entry points.
//!
//! The alias lives in `.cargo/config.toml`; every command is a subcommand here.

use std::path::{Path, PathBuf};
use std::process::{Command, ExitCode};

use clap::{Parser, Subcommand};

mod sim;
mod sweep;

#[derive(Parser)]
#[command(
    name = "cargo xtask",
    about = "Workspace tasks for the rough-walk project"
)]
struct Cli {
    #[command(subcommand)]
    command: Task,
}

#[derive(Subcommand)]
enum Task {
    /// Regenerate reference fixtures with the Python reference tools (Pinocchio, ...).
    ///
    /// Creates a virtual environment under `.venv/` from `scripts/reference/requirements.txt`
    /// and runs every `scripts/reference/*/make_fixtures.py`. The Rust tests never need this:
    /// the fixtures are committed.
    Fixtures {
        /// Only run the fixture scripts whose folder name contains this string.
        #[arg(long)]
        only: Option<String>,
    },
    /// Walk the simulated HRP-2 over a terrain with the full closed loop (pattern generator,
    /// stack of tasks, foot compliance, stereo reconstruction) and log it to MCAP.
    ///
    /// Exit status 0 for a completed walk, 1 for a fall or an error.
    Sim(sim::SimArgs),
    /// The same walk over several seeds without logs: one line per walk (outcome, steps,
    /// distance, peak impact force) and a total, to measure the closed loop's robustness.
    ///
    /// `--compare-blind` walks each seed with vision and blind and compares their peak impact
    /// forces (Sec. 4.2); `--reseed` gives a terrain spec file each seed. Exit status 0 when
    /// every walk completes, 1 otherwise.
    Sweep(sweep::SweepArgs),
}

fn workspace_root() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR"))
        .parent()
        .map(Path::to_path_buf)
        .unwrap_or_else(|| PathBuf::from("."))
}

fn run(cmd: &mut Command) -> Result<(), String> {
    let status = cmd
        .status()
        .map_err(|e| format!("cannot start {:?}: {e}", cmd.get_program()))?;
    if status.success() {
        Ok(())
    } else {
        Err(format!("{:?} failed with {status}", cmd.get_program()))
    }
}

fn fixtures(only: Option<&str>) -> Result<(), String> {
    let root = workspace_root();
    let venv = root.join(".venv");
    let python = venv.join("bin").join("python");
    if !python.exists() {
        run(Command::new("python3").args(["-m", "venv"]).arg(&venv))?;
    }
    run(Command::new(&python)
        .args(["-m", "pip", "install", "--quiet", "-r"])
        .arg(root.join("scripts/reference/requirements.txt")))?;
    let dir = root.join("scripts/reference");
    let mut scripts: Vec<PathBuf> = std::fs::read_dir(&dir)
        .map_err(|e| format!("cannot read {}: {e}", dir.display()))?
        .filter_map(|e| e.ok().map(|e| e.path().join("make_fixtures.py")))
        .filter(|p| p.exists())
        .filter(|p| only.is_none_or(|s| p.to_string_lossy().contains(s)))
        .collect();
    scripts.sort();
    for script in scripts {
        println!("running {}", script.display());
        run(Command::new(&python).arg(&script).current_dir(&root))?;
    }
    Ok(())
}

fn main() -> ExitCode {
    let cli = Cli::parse();
    let result = match cli.command {
        Task::Fixtures { only } => fixtures(only.as_deref()),
        Task::Sim(args) => sim::run(args, &workspace_root()),
        Task::Sweep(args) => sweep::run(args, &workspace_root()),
    };
    match result {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("error: {e}");
            ExitCode::FAILURE
        }
    }
}
