//! `cargo run --release -p sot-hqp --example solve -- PROBLEM.json`
//!
//! Reads a hierarchy (format of issue 3):
//! `{"n": N, "levels": [{"eq": {"A": [[..]], "b": [..]}, "ineq": {"A": [[..]], "lower": [..],
//! "upper": [..]}, "bounds": {"lower": [..], "upper": [..]}}, ...]}`, every part optional, `null`
//! for an infinite bound; prints `{"x", "violations", "status", "iterations"}` as JSON.
//! Malformed input exits non-zero with a one-line message.

use serde_json::{Value, json};
use sot_hqp::solver::{Level, Settings, Status, Workspace};

fn number(v: &Value, what: &str, inf: f64) -> Result<f64, String> {
    match v {
        Value::Null => Ok(inf),
        Value::Number(x) => x.as_f64().ok_or_else(|| format!("{what}: not a number")),
        _ => Err(format!("{what}: expected a number or null, got {v}")),
    }
}

fn vector(v: &Value, what: &str, inf: f64) -> Result<Vec<f64>, String> {
    v.as_array()
        .ok_or_else(|| format!("{what}: expected a list"))?
        .iter()
        .enumerate()
        .map(|(i, x)| number(x, &format!("{what}[{i}]"), inf))
        .collect()
}

fn matrix(v: &Value, what: &str, n: usize) -> Result<Vec<Vec<f64>>, String> {
    let rows = v
        .as_array()
        .ok_or_else(|| format!("{what}: expected a list of rows"))?;
    rows.iter()
        .enumerate()
        .map(|(i, r)| {
            let r = vector(r, &format!("{what}[{i}]"), f64::NAN)?;
            if r.len() != n {
                return Err(format!(
                    "{what}[{i}]: {} entries, expected n = {n}",
                    r.len()
                ));
            }
            if r.iter().any(|x| x.is_nan()) {
                return Err(format!("{what}[{i}]: null coefficient"));
            }
            Ok(r)
        })
        .collect()
}

fn parse(text: &str) -> Result<(usize, Vec<Level>), String> {
    let root: Value = serde_json::from_str(text).map_err(|e| format!("invalid JSON: {e}"))?;
    let n = root
        .get("n")
        .and_then(Value::as_u64)
        .ok_or("missing or invalid \"n\"")? as usize;
    let specs = root
        .get("levels")
        .and_then(Value::as_array)
        .ok_or("missing or invalid \"levels\"")?;
    let mut levels = Vec::with_capacity(specs.len());
    for (k, spec) in specs.iter().enumerate() {
        let part = |name: &str| spec.get(name).filter(|v| !v.is_null());
        let mut eq = (Vec::new(), Vec::new());
        if let Some(e) = part("eq") {
            eq.0 = matrix(
                e.get("A").unwrap_or(&Value::Null),
                &format!("levels[{k}].eq.A"),
                n,
            )?;
            eq.1 = vector(
                e.get("b").unwrap_or(&Value::Null),
                &format!("levels[{k}].eq.b"),
                f64::NAN,
            )?;
            if eq.0.len() != eq.1.len() {
                return Err(format!(
                    "levels[{k}].eq: {} rows but {} entries in b",
                    eq.0.len(),
                    eq.1.len()
                ));
            }
        }
        let mut ineq = (Vec::new(), Vec::new(), Vec::new());
        if let Some(e) = part("ineq") {
            let w = format!("levels[{k}].ineq");
            ineq.0 = matrix(e.get("A").unwrap_or(&Value::Null), &format!("{w}.A"), n)?;
            let m = ineq.0.len();
            ineq.1 = match e.get("lower") {
                Some(v) => vector(v, &format!("{w}.lower"), f64::NEG_INFINITY)?,
                None => vec![f64::NEG_INFINITY; m],
            };
            ineq.2 = match e.get("upper") {
                Some(v) => vector(v, &format!("{w}.upper"), f64::INFINITY)?,
                None => vec![f64::INFINITY; m],
            };
            if ineq.1.len() != m || ineq.2.len() != m {
                return Err(format!(
                    "{w}: {m} rows but {} lower and {} upper bounds",
                    ineq.1.len(),
                    ineq.2.len()
                ));
            }
        }
        let mut bounds = (Vec::new(), Vec::new());
        if let Some(e) = part("bounds") {
            let w = format!("levels[{k}].bounds");
            bounds.0 = match e.get("lower") {
                Some(v) => vector(v, &format!("{w}.lower"), f64::NEG_INFINITY)?,
                None => vec![f64::NEG_INFINITY; n],
            };
            bounds.1 = match e.get("upper") {
                Some(v) => vector(v, &format!("{w}.upper"), f64::INFINITY)?,
                None => vec![f64::INFINITY; n],
            };
            if bounds.0.len() != n || bounds.1.len() != n {
                return Err(format!("{w}: lower and upper need n = {n} entries"));
            }
        }
        let n_bounds = (0..bounds.0.len())
            .filter(|&j| bounds.0[j].is_finite() || bounds.1[j].is_finite())
            .count();
        let mut level = Level::with_capacity(n, eq.0.len() + ineq.0.len() + n_bounds);
        let err = |e: sot_hqp::solver::HqpError| format!("levels[{k}]: {e}");
        for (a, b) in eq.0.iter().zip(&eq.1) {
            level.push_eq(a, *b).map_err(err)?;
        }
        for ((a, l), u) in ineq.0.iter().zip(&ineq.1).zip(&ineq.2) {
            level.push_ineq(a, *l, *u).map_err(err)?;
        }
        for j in 0..bounds.0.len() {
            if bounds.0[j].is_finite() || bounds.1[j].is_finite() {
                level.push_bound(j, bounds.0[j], bounds.1[j]).map_err(err)?;
            }
        }
        levels.push(level);
    }
    Ok((n, levels))
}

fn run() -> Result<String, String> {
    let path = std::env::args().nth(1).ok_or("usage: solve PROBLEM.json")?;
    let text = std::fs::read_to_string(&path).map_err(|e| format!("cannot read {path}: {e}"))?;
    let (n, levels) = parse(&text)?;
    let caps: Vec<usize> = levels.iter().map(|l| l.rows()).collect();
    let mut ws = Workspace::new(n, &caps);
    let sol = ws
        .solve(&levels, &Settings::default())
        .map_err(|e| e.to_string())?;
    let status = match sol.status {
        Status::Optimal => "optimal",
        Status::Infeasible { .. } => "infeasible",
        Status::IterationLimit => "iteration_limit",
    };
    let out = json!({
        "x": sol.x,
        "violations": sol.violations().collect::<Vec<_>>(),
        "status": status,
        "iterations": sol.iterations,
    });
    Ok(out.to_string())
}

fn main() {
    match run() {
        Ok(s) => println!("{s}"),
        Err(e) => {
            eprintln!("error: {e}");
            std::process::exit(1);
        }
    }
}
