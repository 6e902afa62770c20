//! Writes the standing scenario (placed state, PD gains, terrain heights around the feet) as
//! JSON, for the side-by-side MuJoCo benchmark in scripts/reference/walk-sim/bench_mujoco.py.
//!
//! `cargo run --release -p walk-sim --example export_standing -- TERRAIN OUT.json`

use walk_sim::sim::SimSettings;
use walk_sim::standing::standing_hrp2;
use walk_sim::terrain::Terrain;

fn main() {
    let args: Vec<String> = std::env::args().collect();
    if args.len() != 3 {
        eprintln!("usage: export_standing TERRAIN OUT.json");
        std::process::exit(2);
    }
    let urdf = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../../models/hrp2/hrp2.urdf");
    let terrain = match Terrain::by_name(&args[1], 3) {
        Ok(t) => t,
        Err(e) => {
            eprintln!("{e}");
            std::process::exit(1);
        }
    };
    let (sim, pd) = match standing_hrp2(urdf, terrain, SimSettings::default()) {
        Ok(x) => x,
        Err(e) => {
            eprintln!("{e}");
            std::process::exit(1);
        }
    };
    let model = sim.model();
    // Joint names in configuration order (skipping universe and root).
    let mut names: Vec<(usize, String)> = model
        .joint_names()
        .iter()
        .filter_map(|n| model.joint_id(n).map(|j| (j, n.clone())))
        .filter(|(j, _)| *j > 0 && model.idx_v(*j) >= 6)
        .map(|(j, n)| (model.idx_q(j), n))
        .collect();
    names.sort();
    let (x0, y0, dx, nx, ny) = (-0.6, -0.5, 0.005, 241, 201);
    let mut heights = Vec::with_capacity(nx * ny);
    for iy in 0..ny {
        for ix in 0..nx {
            heights.push(
                sim.terrain()
                    .height(x0 + dx * ix as f64, y0 + dx * iy as f64),
            );
        }
    }
    // Bounded solids near the feet (gravel stones) as boxes: centre, quaternion (w, x, y, z), half extents.
    let boxes: Vec<serde_json::Value> = sim
        .terrain()
        .solids()
        .into_iter()
        .filter_map(|s| match s {
            walk_sim::terrain::Solid::Cuboid { pose, half_extents } => {
                let t = pose.translation.vector;
                let q = pose.rotation.into_inner();
                (t.x.abs() < 0.6 && t.y.abs() < 0.5).then(|| serde_json::json!({"pos": [t.x, t.y, t.z], "quat": [q.w, q.i, q.j, q.k], "half": [half_extents.x, half_extents.y, half_extents.z]}))
            }
            _ => None,
        })
        .collect();
    let out = serde_json::json!({
        "boxes": boxes,
        "terrain": args[1],
        "joint_names": names.iter().map(|n| n.1.clone()).collect::<Vec<_>>(),
        "q": sim.q().as_slice(),
        "q_ref": pd.q_ref,
        "kp": pd.kp,
        "kd": pd.kd,
        "friction": sim.settings().friction,
        "heightfield": {"x0": x0, "y0": y0, "dx": dx, "nx": nx, "ny": ny, "heights": heights},
    });
    if let Err(e) = std::fs::write(&args[2], out.to_string()) {
        eprintln!("cannot write {}: {e}", args[2]);
        std::process::exit(1);
    }
}
