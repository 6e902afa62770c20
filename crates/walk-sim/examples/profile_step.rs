//! Steps per second of HRP-2 standing, measured like `bench_mujoco.py` measures MuJoCo
//! (settle 0.5 s, then the best of 3 runs of 5000 steps), for side-by-side runs:
//! `cargo run --release -p walk-sim --example profile_step -- [flat|gravel] [TOL] [MAX_SWEEPS]`.

use std::time::Instant;

use walk_sim::contact::{PgsSettings, SolveStatus};
use walk_sim::sim::SimSettings;
use walk_sim::standing::standing_hrp2;
use walk_sim::terrain::Terrain;

fn main() {
    let args: Vec<String> = std::env::args().collect();
    let name = args.get(1).cloned().unwrap_or_else(|| "flat".into());
    let d = PgsSettings::default();
    let tol: f64 = args
        .get(2)
        .map_or(d.tolerance, |s| s.parse().unwrap_or(d.tolerance));
    let sweeps: usize = args
        .get(3)
        .map_or(d.max_iterations, |s| s.parse().unwrap_or(d.max_iterations));
    let urdf = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../../models/hrp2/hrp2.urdf");
    let terrain = match Terrain::by_name(&name, 3) {
        Ok(t) => t,
        Err(e) => {
            eprintln!("{e}");
            std::process::exit(1);
        }
    };
    let settings =
        SimSettings::default().pgs(PgsSettings::default().tolerance(tol).max_iterations(sweeps));
    let (mut sim, pd) = match standing_hrp2(urdf, terrain, settings) {
        Ok(x) => x,
        Err(e) => {
            eprintln!("{e}");
            std::process::exit(1);
        }
    };
    let mut tau = vec![0.0; sim.n_actuated()];
    let mut run = |sim: &mut walk_sim::Simulator, n: usize| -> (f64, u64) {
        let mut sweeps = 0u64;
        let t = Instant::now();
        for _ in 0..n {
            pd.torques(sim, &mut tau);
            if let Err(e) = sim.step(&tau) {
                eprintln!("{e}");
                std::process::exit(1);
            }
            if let SolveStatus::Converged { iterations }
            | SolveStatus::MaxIterations { iterations, .. } = sim.solver_status()
            {
                sweeps += iterations as u64;
            }
        }
        (t.elapsed().as_secs_f64(), sweeps)
    };
    run(&mut sim, 500);
    let feet0: Vec<_> = ["r_sole", "l_sole"]
        .iter()
        .filter_map(|f| sim.frame_placement(f).ok())
        .map(|p| p.translation.vector)
        .collect();
    let n = 5000;
    let mut best = f64::INFINITY;
    let mut total_sweeps = 0;
    for _ in 0..3 {
        let (t, s) = run(&mut sim, n);
        best = best.min(t);
        total_sweeps += s;
    }
    let drift = ["r_sole", "l_sole"]
        .iter()
        .filter_map(|f| sim.frame_placement(f).ok())
        .zip(&feet0)
        .map(|(p, p0)| (p.translation.vector - p0).norm())
        .fold(0.0, f64::max);
    println!(
        "{{\"terrain\": \"{name}\", \"steps_per_s\": {:.0}, \"us_per_step\": {:.2}, \"contacts\": {}, \"mean_sweeps\": {:.1}, \"feet_drift_m\": {drift:.2e}}}",
        n as f64 / best,
        best / n as f64 * 1e6,
        sim.num_contacts(),
        total_sweeps as f64 / (3 * n) as f64
    );
}
