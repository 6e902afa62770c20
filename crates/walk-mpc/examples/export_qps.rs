//! Exports the QPs of a steady walk (the ones the `mpc` bench solves) to JSON for the DAQP /
//! quadprog side-by-side in scripts/reference/walk-mpc/.
//!
//! ```sh
//! cargo run --release -p walk-mpc --example export_qps -- /tmp/walk-mpc-qps.json
//! ```
use serde_json::json;
use walk_mpc::*;

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let path = std::env::args()
        .nth(1)
        .unwrap_or_else(|| "walk-mpc-qps.json".into());
    let mut pg = DefaultMpc::standing(WalkConfig::default(), 0.0, 0.0, 0.0)?;
    pg.set_command(VelocityCommand::new(0.2, 0.0, 0.1))?;
    let mut qps = Vec::new();
    let mut last = 0;
    for _ in 0..11000 {
        let it = pg.tick()?.status.iterations;
        if it != last && pg.reference().time > 3.0 {
            let qp = pg.last_qp();
            let x = pg.last_solution();
            let big = |v: f64| if v.is_finite() { v } else { v.signum() * 1e30 };
            qps.push(json!({
                "n": qp.n_vars(), "m": qp.n_rows(),
                "H": qp.h, "g": qp.g, "A": qp.a,
                "lower": qp.lower.iter().map(|v| big(*v)).collect::<Vec<_>>(),
                "upper": qp.upper.iter().map(|v| big(*v)).collect::<Vec<_>>(),
                "x": x,
                "objective": qp.objective(x),
            }));
        }
        last = it;
    }
    std::fs::write(&path, serde_json::to_string(&json!({ "qps": qps }))?)?;
    println!("{} QPs written to {path}", qps.len());
    Ok(())
}
