//! ELAS disparity of a rectified PNG pair, written as a Middlebury PFM (invalid = +inf).
//!
//! `cargo run --release -p stereo-tsdf --example disparity -- --left L.png --right R.png
//!  --max-disp N [--min-disp M] [--preset robotics|middlebury] --out D.pfm`

use clap::Parser;
use std::process::ExitCode;
use stereo_tsdf::pfm::write_pfm;
use stereo_tsdf::{Elas, ElasSettings, GrayImage, Image};

#[derive(Parser)]
#[command(about = "ELAS disparity of a rectified pair")]
struct Args {
    /// Left (reference) image, PNG.
    #[arg(long)]
    left: String,
    /// Right image, PNG.
    #[arg(long)]
    right: String,
    /// Largest disparity searched.
    #[arg(long)]
    max_disp: i32,
    /// Smallest disparity searched.
    #[arg(long, default_value_t = 0)]
    min_disp: i32,
    /// Parameter preset.
    #[arg(long, default_value = "middlebury")]
    preset: String,
    /// Output PFM.
    #[arg(long)]
    out: String,
    /// Timed repetitions (the median is printed).
    #[arg(long, default_value_t = 5)]
    repeat: usize,
}

fn run(a: &Args) -> Result<(), String> {
    let left = GrayImage::load_png(&a.left).map_err(|e| e.to_string())?;
    let right = GrayImage::load_png(&a.right).map_err(|e| e.to_string())?;
    let base = match a.preset.as_str() {
        "robotics" => ElasSettings::robotics(),
        "middlebury" => ElasSettings::middlebury(),
        p => return Err(format!("unknown preset {p:?} (robotics|middlebury)")),
    };
    let mut elas = Elas::new(base.with_disparity_range(a.min_disp, a.max_disp));
    let mut times = Vec::new();
    let mut stages: [Vec<f64>; 5] = Default::default();
    let mut disp = None;
    for _ in 0..a.repeat.max(1) {
        let t = std::time::Instant::now();
        let d = elas.compute(&left, &right).map_err(|e| e.to_string())?;
        times.push(t.elapsed().as_secs_f64() * 1e3);
        disp = Some(d.clone());
        for (s, ms) in stages.iter_mut().zip(elas.report().stage_ms) {
            s.push(ms);
        }
    }
    let disp = disp.expect("at least one run");
    times.sort_by(f64::total_cmp);
    let out = Image::from_vec(
        disp.width(),
        disp.height(),
        disp.data()
            .iter()
            .map(|&d| if d >= 0.0 { d } else { f32::INFINITY })
            .collect(),
    )
    .map_err(|e| e.to_string())?;
    write_pfm(&a.out, &out).map_err(|e| e.to_string())?;
    let r = elas.report();
    println!(
        "disparity {}x{} range [{}, {}]: median {:.2} ms over {} runs (min {:.2} ms), {} support points, density {:.4}, {} threads",
        disp.width(),
        disp.height(),
        a.min_disp,
        a.max_disp,
        times[times.len() / 2],
        times.len(),
        times[0],
        r.support_points,
        r.density,
        rayon::current_num_threads()
    );
    let stage_medians = stages.map(|mut s| {
        s.sort_by(f64::total_cmp);
        s[s.len() / 2]
    });
    println!(
        "stages (median, ms): descriptors, support, triangulation+grid, dense, post = {:.1?}",
        stage_medians
    );
    Ok(())
}

fn main() -> ExitCode {
    let args = match Args::try_parse() {
        Ok(a) => a,
        Err(e) => {
            let _ = e.print();
            return ExitCode::from(2);
        }
    };
    match run(&args) {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("error: {e}");
            ExitCode::FAILURE
        }
    }
}
