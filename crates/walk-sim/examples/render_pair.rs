//! Renders the stereo pair of HRP-2 standing on a terrain and writes it as PGM images:
//! `cargo run --release -p walk-sim --example render_pair -- [TERRAIN] [OUT_DIR]`.

use std::io::Write;
use std::time::Instant;

use walk_sim::camera::{GrayImage, StereoHead};
use walk_sim::sim::SimSettings;
use walk_sim::standing::standing_hrp2;
use walk_sim::terrain::Terrain;

fn write_pgm(path: &std::path::Path, img: &GrayImage) -> std::io::Result<()> {
    let mut f = std::fs::File::create(path)?;
    write!(f, "P5\n{} {}\n255\n", img.width, img.height)?;
    f.write_all(&img.data)
}

fn main() {
    let args: Vec<String> = std::env::args().collect();
    let name = args.get(1).cloned().unwrap_or_else(|| "gravel".into());
    let out = std::path::PathBuf::from(args.get(2).cloned().unwrap_or_else(|| ".".into()));
    let urdf = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../../models/hrp2/hrp2.urdf");
    let result = Terrain::by_name(&name, 3)
        .map_err(walk_sim::SimError::from)
        .and_then(|t| standing_hrp2(urdf, t, SimSettings::default()))
        .and_then(|(sim, _)| {
            let t = Instant::now();
            let pair = sim.render_stereo(&StereoHead::default())?;
            println!(
                "rendered {}×{} pair in {:.1} ms",
                pair.intrinsics.width,
                pair.intrinsics.height,
                t.elapsed().as_secs_f64() * 1e3
            );
            Ok(pair)
        });
    match result {
        Ok(pair) => {
            for (view, side) in [(&pair.left, "left"), (&pair.right, "right")] {
                let path = out.join(format!("{name}_{side}.pgm"));
                if let Err(e) = write_pgm(&path, &view.image) {
                    eprintln!("{}: {e}", path.display());
                    std::process::exit(1);
                }
            }
        }
        Err(e) => {
            eprintln!("{e}");
            std::process::exit(1);
        }
    }
}
