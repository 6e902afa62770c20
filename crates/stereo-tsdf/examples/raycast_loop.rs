//! Ray casts of the criterion bench's volume in a loop, for profiling (`perf record`) and for
//! before/after pairs of builds: the median and minimum wall time of N casts and a digest of
//! the outputs (equal digests, identical vertices and normals).
//!
//! `cargo run --release -p stereo-tsdf --example raycast_loop -- [N] [half]` (N = 50; `half`:
//! 320x240 instead of 640x480). Threads: `RAYON_NUM_THREADS`.

use stereo_tsdf::synthetic::{Terrain, head_pose, render_depth};
use stereo_tsdf::{PinholeCamera, SurfacePrediction, TsdfSettings, TsdfVolume};

fn main() -> Result<(), String> {
    let args: Vec<String> = std::env::args().collect();
    let n: usize = args
        .get(1)
        .map_or(Ok(50), |s| s.parse())
        .map_err(|e| format!("N: {e}"))?
        .max(1);
    let half = args.get(2).is_some_and(|s| s == "half");
    // the volume of benches/stereo_tsdf.rs: four exact frames of the rough terrain
    let cam =
        PinholeCamera::new(525.0, 525.0, 319.5, 239.5, 640, 480).map_err(|e| e.to_string())?;
    let terrain = Terrain::rough();
    let mut vol = TsdfVolume::new(TsdfSettings::default()).map_err(|e| e.to_string())?;
    let mut pose = head_pose(0.0, 0.0);
    for k in 0..4 {
        pose = head_pose(0.03 * k as f64, 0.0);
        vol.integrate(&render_depth(&terrain, &cam, &pose), &cam, &pose)
            .map_err(|e| e.to_string())?;
    }
    let cam = if half { cam.downscaled(2) } else { cam };
    let mut pred = SurfacePrediction::new(cam);
    vol.raycast(&cam, &pose, &mut pred);
    let mut ms: Vec<f64> = (0..n)
        .map(|_| {
            let t = std::time::Instant::now();
            vol.raycast(&cam, &pose, &mut pred);
            t.elapsed().as_secs_f64() * 1e3
        })
        .collect();
    ms.sort_by(f64::total_cmp);
    // FNV-1a over the bits of the vertices and normals
    let mut digest = 0xcbf2_9ce4_8422_2325u64;
    for x in pred.vertices.iter().chain(&pred.normals).flatten() {
        digest = (digest ^ x.to_bits() as u64).wrapping_mul(0x100_0000_01b3);
    }
    println!(
        "{}x{} casts {n} median {:.2} min {:.2} ms density {:.4} digest {digest:016x} threads {}",
        cam.width,
        cam.height,
        ms[n / 2],
        ms[0],
        pred.density(),
        rayon::current_num_threads()
    );
    Ok(())
}
