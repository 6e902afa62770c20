//! Writes the benchmark problems (a), (b) and the 100-step sequence (c) as PROBLEM.json files, so
//! that `scripts/reference/sot-hqp/bench_daqp.py` solves exactly the data of `benches/hqp.rs`.
//!
//! `cargo run --release -p sot-hqp --example export_bench -- OUT_DIR`

#[path = "../benches/shared/problems.rs"]
mod problems;

use serde_json::{Value, json};
use sot_hqp::solver::{Level, RowKind};

fn finite_or_null(v: f64) -> Value {
    if v.is_finite() { json!(v) } else { Value::Null }
}

/// A level as PROBLEM.json: equalities, inequalities and bounds (bounds on a variable bounded
/// twice in one level are written as inequality rows).
fn level_json(l: &Level) -> Value {
    let n = l.n_vars();
    let (mut ea, mut eb) = (Vec::new(), Vec::new());
    let (mut ia, mut il, mut iu) = (Vec::new(), Vec::new(), Vec::new());
    let (mut bl, mut bu) = (vec![Value::Null; n], vec![Value::Null; n]);
    let mut bounded = vec![false; n];
    for i in 0..l.rows() {
        match l.kind(i) {
            RowKind::Equality => {
                ea.push(l.row(i).to_vec());
                eb.push(l.lower(i));
            }
            RowKind::Bound(var) if !bounded[var] => {
                bounded[var] = true;
                bl[var] = finite_or_null(l.lower(i));
                bu[var] = finite_or_null(l.upper(i));
            }
            _ => {
                ia.push(l.row(i).to_vec());
                il.push(finite_or_null(l.lower(i)));
                iu.push(finite_or_null(l.upper(i)));
            }
        }
    }
    let mut out = serde_json::Map::new();
    if !ea.is_empty() {
        out.insert("eq".into(), json!({"A": ea, "b": eb}));
    }
    if !ia.is_empty() {
        out.insert("ineq".into(), json!({"A": ia, "lower": il, "upper": iu}));
    }
    if bounded.iter().any(|&b| b) {
        out.insert("bounds".into(), json!({"lower": bl, "upper": bu}));
    }
    Value::Object(out)
}

fn write(dir: &std::path::Path, name: &str, levels: &[Level]) -> std::io::Result<()> {
    let v = json!({"n": levels[0].n_vars(), "levels": levels.iter().map(level_json).collect::<Vec<_>>()});
    std::fs::write(dir.join(name), v.to_string())
}

fn main() -> std::io::Result<()> {
    let dir = std::path::PathBuf::from(
        std::env::args()
            .nth(1)
            .unwrap_or_else(|| "target/sot-hqp-bench".into()),
    );
    std::fs::create_dir_all(&dir)?;
    write(&dir, "a_tsid_shape.json", &problems::tsid_shape(1))?;
    write(
        &dir,
        "b_inverse_dynamics.json",
        &problems::inverse_dynamics(2, 0.0),
    )?;
    for step in 0..100 {
        let t = 0.001 * step as f64 * 10.0;
        write(
            &dir,
            &format!("c_sequence_{step:03}.json"),
            &problems::inverse_dynamics(2, t),
        )?;
    }
    println!("wrote 102 problems to {}", dir.display());
    Ok(())
}
