//! Writes the default spec of every terrain generator to a folder (default `datasets/terrains`).
//!
//! `cargo run --release -p walk-sim --example write_terrains -- [DIR]`

use walk_sim::terrain::{TERRAIN_NAMES, TerrainSpec};

fn main() {
    let dir = std::env::args()
        .nth(1)
        .unwrap_or_else(|| "datasets/terrains".into());
    if let Err(e) = std::fs::create_dir_all(&dir) {
        eprintln!("cannot create {dir}: {e}");
        std::process::exit(1);
    }
    for name in TERRAIN_NAMES {
        let mut spec = TerrainSpec::by_name(name, 1).expect("known name");
        if let TerrainSpec::Rough { heights_file, .. } = &mut spec {
            *heights_file = Some("rough.heights".into());
        }
        let path = std::path::Path::new(&dir).join(format!("{name}.toml"));
        if let Err(e) = spec.save(&path) {
            eprintln!("{e}");
            std::process::exit(1);
        }
        println!("wrote {}", path.display());
    }
}
