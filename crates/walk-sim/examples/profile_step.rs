//! Times HRP-2 standing steps: `cargo run --release -p walk-sim --example profile_step -- [flat|gravel]`.
use std::time::Instant;
use walk_sim::sim::SimSettings;
use walk_sim::standing::standing_hrp2;
use walk_sim::terrain::Terrain;

fn main() {
    let name = std::env::args().nth(1).unwrap_or_else(|| "flat".into());
    let urdf = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../../models/hrp2/hrp2.urdf");
    let d = walk_sim::contact::PgsSettings::default();
    let tol: f64 = std::env::args()
        .nth(2)
        .map_or(d.tolerance, |s| s.parse().expect("tolerance"));
    let iters_max: usize = std::env::args()
        .nth(3)
        .map_or(d.max_iterations, |s| s.parse().expect("iterations"));
    let settings = SimSettings::default().pgs(
        walk_sim::contact::PgsSettings::default()
            .tolerance(tol)
            .max_iterations(iters_max),
    );
    let (mut sim, pd) =
        standing_hrp2(urdf, Terrain::by_name(&name, 3).expect("terrain"), settings).expect("sim");
    let feet0: Vec<_> = ["r_sole", "l_sole"]
        .iter()
        .map(|f| sim.frame_placement(f).expect("frame").translation.vector)
        .collect();
    let mut tau = vec![0.0; sim.n_actuated()];
    let n = 5000;
    let mut iters = 0u64;
    let t = Instant::now();
    for _ in 0..n {
        pd.torques(&sim, &mut tau);
        sim.step(&tau).expect("step");
        if let walk_sim::contact::SolveStatus::Converged { iterations }
        | walk_sim::contact::SolveStatus::MaxIterations { iterations, .. } = sim.solver_status()
        {
            iters += iterations as u64;
        }
    }
    let dt = t.elapsed().as_secs_f64();
    let drift = ["r_sole", "l_sole"]
        .iter()
        .zip(&feet0)
        .map(|(f, p0)| (sim.frame_placement(f).expect("frame").translation.vector - p0).norm())
        .fold(0.0, f64::max);
    println!("feet drift over {:.1} s: {drift:.2e} m", n as f64 * 1e-3);
    println!(
        "{name}: {:.1} µs/step ({:.0} steps/s), {} contacts, mean PGS sweeps {:.1}",
        dt / n as f64 * 1e6,
        n as f64 / dt,
        sim.num_contacts(),
        iters as f64 / n as f64
    );
}
