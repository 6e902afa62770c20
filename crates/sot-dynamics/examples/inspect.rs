//! Prints the model's dimensions and every algorithm's output for one state as JSON.
//!
//! ```text
//! cargo run --release -p sot-dynamics --example inspect -- \
//!     --urdf models/hrp2/hrp2.urdf --free-flyer --state STATE.json
//! ```
//! STATE.json: `{"q": [...], "v": [...], "a": [...], "tau": [...]}` (Pinocchio conventions).
//! Bad input exits with status 1 and a one-line message.

use std::path::PathBuf;
use std::process::ExitCode;

use clap::Parser;
use nalgebra::DMatrix;
use serde_json::{Value, json};
use sot_dynamics::{Data, Model, ReferenceFrame, RootJoint, algorithm};

#[derive(Parser)]
#[command(about = "Evaluate sot-dynamics algorithms on one state and print JSON")]
struct Args {
    /// URDF file (a `<stem>.dynamics.toml` sidecar beside it is read if present).
    #[arg(long)]
    urdf: PathBuf,
    /// Attach the root link with a free-flyer joint instead of welding it to the world.
    #[arg(long)]
    free_flyer: bool,
    /// JSON file with `q`, `v`, `a`, `tau`.
    #[arg(long)]
    state: PathBuf,
}

#[derive(serde::Deserialize)]
#[serde(deny_unknown_fields)]
struct State {
    q: Vec<f64>,
    v: Vec<f64>,
    a: Vec<f64>,
    tau: Vec<f64>,
}

fn rows(m: &DMatrix<f64>) -> Vec<f64> {
    (0..m.nrows())
        .flat_map(|r| (0..m.ncols()).map(move |c| m[(r, c)]))
        .collect()
}

fn run(args: &Args) -> Result<Value, String> {
    let root = if args.free_flyer {
        RootJoint::FreeFlyer
    } else {
        RootJoint::Fixed
    };
    let model = Model::from_urdf_file(&args.urdf, root).map_err(|e| e.to_string())?;
    let text = std::fs::read_to_string(&args.state)
        .map_err(|e| format!("cannot read {}: {e}", args.state.display()))?;
    let s: State =
        serde_json::from_str(&text).map_err(|e| format!("{}: {e}", args.state.display()))?;
    let mut data = Data::new(&model);
    let e = |e: sot_dynamics::DynamicsError| e.to_string();
    let mass_matrix = rows(&algorithm::crba(&model, &mut data, &s.q).map_err(e)?.clone());
    let nle = algorithm::nonlinear_effects(&model, &mut data, &s.q, &s.v)
        .map_err(e)?
        .as_slice()
        .to_vec();
    let rnea = algorithm::rnea(&model, &mut data, &s.q, &s.v, &s.a)
        .map_err(e)?
        .as_slice()
        .to_vec();
    let aba = algorithm::aba(&model, &mut data, &s.q, &s.v, &s.tau)
        .map_err(e)?
        .as_slice()
        .to_vec();
    algorithm::compute_all_terms(&model, &mut data, &s.q, &s.v).map_err(e)?;
    let jcom: Vec<f64> = (0..3)
        .flat_map(|r| (0..model.nv).map(move |c| (r, c)))
        .map(|(r, c)| data.jcom[(r, c)])
        .collect();
    let mut frames = serde_json::Map::new();
    let mut j = DMatrix::zeros(6, model.nv);
    for (id, f) in model.frames().iter().enumerate() {
        let m = data.o_m_f[id];
        let qn = m.quaternion();
        algorithm::frame_jacobian(&model, &data, id, ReferenceFrame::LocalWorldAligned, &mut j)
            .map_err(e)?;
        let key = format!("{}@{:?}", f.name, f.kind);
        frames.insert(
            key,
            json!({
                "placement": {"translation": m.translation.as_slice(), "quaternion": [qn.i, qn.j, qn.k, qn.w]},
                "jacobian_local_world_aligned": rows(&j),
            }),
        );
    }
    Ok(json!({
        "nq": model.nq,
        "nv": model.nv,
        "joint_names": &model.joint_names()[1..],
        "mass": model.total_mass(),
        "mass_matrix": mass_matrix,
        "nle": nle,
        "rnea": rnea,
        "aba": aba,
        "com": data.com.as_slice(),
        "com_jacobian": jcom,
        "frames": frames,
    }))
}

fn main() -> ExitCode {
    let args = Args::parse();
    match run(&args) {
        Ok(v) => {
            use std::io::Write;
            // A closed pipe (e.g. `| head`) is not an error worth a panic.
            let _ = writeln!(std::io::stdout(), "{v}");
            ExitCode::SUCCESS
        }
        Err(msg) => {
            eprintln!("error: {msg}");
            ExitCode::FAILURE
        }
    }
}
