//! Terrain generators, specs, ground-truth queries and typed errors.

use walk_sim::error::TerrainError;
use walk_sim::terrain::{Extent, Solid, TERRAIN_NAMES, Terrain, TerrainSpec};

#[test]
fn every_generator_builds_and_knows_its_ground() {
    for name in TERRAIN_NAMES {
        let t = Terrain::by_name(name, 11).unwrap();
        let g = t.ground(0.0, 0.0);
        assert!(g.height.is_finite(), "{name}");
        assert!((g.normal.norm() - 1.0).abs() < 1e-9, "{name}");
        assert!(g.normal.z > 0.5, "{name}");
    }
}

#[test]
fn flat_and_slope_heights_are_analytic() {
    let flat = Terrain::by_name("flat", 0).unwrap();
    assert_eq!(flat.height(1.3, -0.4), 0.0);
    let slope = Terrain::new(&TerrainSpec::Slope {
        seed: 0,
        angle_deg: 12.0,
        start_x: Some(0.5),
    })
    .unwrap();
    let t = 12f64.to_radians().tan();
    for x in [-1.0, 0.2, 0.5, 0.9, 2.5] {
        let expected = (t * (x - 0.5)).max(0.0);
        let g = slope.ground(x, 0.3);
        assert!(
            (g.height - expected).abs() < 1e-12,
            "x = {x}: {} vs {expected}",
            g.height
        );
        if x > 0.6 {
            assert!((g.normal.x + 12f64.to_radians().sin()).abs() < 1e-12);
        }
    }
}

#[test]
fn stairs_have_the_specified_risers() {
    let spec = TerrainSpec::Stairs {
        seed: 0,
        start_x: 1.0,
        step_height: 0.08,
        step_depth: 0.25,
        steps: 3,
        width: 1.0,
    };
    let t = Terrain::new(&spec).unwrap();
    for (x, h) in [
        (0.9, 0.0),
        (1.1, 0.08),
        (1.3, 0.16),
        (1.6, 0.24),
        (3.0, 0.24),
    ] {
        assert!((t.height(x, 0.0) - h).abs() < 1e-12, "x = {x}");
        assert!((t.ground(x, 0.0).normal.z - 1.0).abs() < 1e-12);
    }
}

#[test]
fn rough_heightfield_matches_its_data_at_grid_vertices_and_amplitude() {
    let dir = std::env::temp_dir().join(format!("walk-sim-rough-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let spec = TerrainSpec::Rough {
        seed: 5,
        extent: Extent {
            x: [-0.5, 0.5],
            y: [-0.3, 0.3],
        },
        amplitude: 0.02,
        wavelength: 0.3,
        resolution: 0.02,
        heights_file: Some("rough.heights".into()),
    };
    let path = dir.join("rough.toml");
    spec.save(&path).unwrap();
    let loaded = Terrain::load(&path).unwrap();
    let generated = Terrain::new(&spec).unwrap();
    let text = std::fs::read_to_string(dir.join("rough.heights")).unwrap();
    let rows: Vec<Vec<f64>> = text
        .lines()
        .map(|l| l.split_whitespace().map(|v| v.parse().unwrap()).collect())
        .collect();
    assert_eq!(rows.len(), 31);
    assert_eq!(rows[0].len(), 51);
    let mut peak: f64 = 0.0;
    for (iy, row) in rows.iter().enumerate().step_by(3) {
        for (ix, h) in row.iter().enumerate().step_by(5) {
            let (x, y) = (-0.5 + 0.02 * ix as f64, -0.3 + 0.02 * iy as f64);
            // Interior vertices only (the border is shared with the floor).
            if ix > 0 && iy > 0 && ix < 50 && iy < 30 {
                assert!(
                    (loaded.height(x, y) - h).abs() < 1e-9,
                    "({x}, {y}): {} vs {h}",
                    loaded.height(x, y)
                );
                assert!((generated.height(x, y) - h).abs() < 2e-6);
            }
            peak = peak.max(h.abs());
        }
    }
    assert!(peak <= 0.02 + 1e-9 && peak > 0.01);
    std::fs::remove_dir_all(&dir).ok();
}

#[test]
fn gravel_stones_are_within_spec_and_seeded() {
    let spec = TerrainSpec::Gravel {
        seed: 9,
        extent: Extent {
            x: [0.0, 0.5],
            y: [0.0, 0.5],
        },
        stone_min: 0.005,
        stone_max: 0.03,
        coverage: 0.35,
    };
    let a = Terrain::new(&spec).unwrap();
    let b = Terrain::new(&spec).unwrap();
    let mut covered = 0;
    let n = 60;
    for i in 0..n {
        for j in 0..n {
            let (x, y) = (
                0.5 * (i as f64 + 0.5) / n as f64,
                0.5 * (j as f64 + 0.5) / n as f64,
            );
            let h = a.height(x, y);
            assert_eq!(h, b.height(x, y));
            // Stones protrude at most half their 3 cm size.
            assert!((0.0..=0.015 + 1e-12).contains(&h), "height {h}");
            covered += (h > 0.0) as usize;
        }
    }
    let frac = covered as f64 / (n * n) as f64;
    assert!(frac > 0.15 && frac < 0.45, "covered fraction {frac}");
    let mut spec10 = spec.clone();
    if let TerrainSpec::Gravel { seed, .. } = &mut spec10 {
        *seed = 10;
    }
    let c = Terrain::new(&spec10).unwrap();
    assert!((0..50).any(|i| c.height(0.01 * i as f64, 0.2) != a.height(0.01 * i as f64, 0.2)));
}

#[test]
fn obstacles_are_on_the_walking_line_and_2_to_5_cm_high() {
    let t = Terrain::by_name("obstacles", 4).unwrap();
    let mut tallest: f64 = 0.0;
    let mut x = 0.0;
    while x < 4.0 {
        tallest = tallest.max(
            t.height(x, 0.0)
                .max(t.height(x, 0.05))
                .max(t.height(x, -0.05)),
        );
        assert!(t.height(x, 0.6) == 0.0);
        x += 0.002;
    }
    assert!((0.02..=0.05 + 1e-9).contains(&tallest), "tallest {tallest}");
}

#[test]
fn specs_round_trip_through_toml() {
    for name in TERRAIN_NAMES {
        let spec = TerrainSpec::by_name(name, 42).unwrap();
        let back = TerrainSpec::from_toml_str(&spec.to_toml_string()).unwrap();
        assert_eq!(spec, back, "{name}");
    }
}

#[test]
fn bad_specs_are_typed_errors() {
    assert!(
        matches!(Terrain::by_name("lava", 0), Err(TerrainError::UnknownTerrain(n)) if n == "lava")
    );
    assert!(matches!(
        TerrainSpec::from_toml_str("kind = \"flat\"\nseed = \"x\""),
        Err(TerrainError::MalformedSpec(_))
    ));
    assert!(matches!(
        TerrainSpec::from_toml_str("kind = \"volcano\"\nseed = 1"),
        Err(TerrainError::MalformedSpec(_))
    ));
    assert!(matches!(
        TerrainSpec::from_toml_str("kind = \"slope\"\nseed = 1\nangle_deg = 45.0"),
        Err(TerrainError::InvalidParameter {
            name: "angle_deg",
            ..
        })
    ));
    assert!(matches!(
        TerrainSpec::from_toml_str(
            "kind = \"stairs\"\nseed = 1\nstart_x = 0.0\nstep_height = 0.2\nstep_depth = 0.3\nsteps = 3\nwidth = 1.0"
        ),
        Err(TerrainError::InvalidParameter {
            name: "step_height",
            ..
        })
    ));
    assert!(matches!(
        Terrain::load("/nonexistent/terrain.toml"),
        Err(TerrainError::Io { .. })
    ));
}

#[test]
fn committed_datasets_load() {
    let dir = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../../datasets/terrains");
    let mut n = 0;
    for entry in std::fs::read_dir(&dir).unwrap() {
        let p = entry.unwrap().path();
        if p.extension().is_some_and(|e| e == "toml") {
            let t = Terrain::load(&p).unwrap();
            assert!(t.height(0.0, 0.0).is_finite());
            n += 1;
        }
    }
    assert!(n >= 6);
}

#[test]
fn mesh_samples_the_true_height() {
    let t = Terrain::by_name("stairs", 0).unwrap();
    let m = t.mesh(
        &Extent {
            x: [0.0, 2.0],
            y: [-0.2, 0.2],
        },
        0.05,
    );
    assert_eq!(m.vertices.len(), 41 * 9);
    assert_eq!(m.triangles.len(), 2 * 40 * 8);
    for v in &m.vertices {
        assert_eq!(v[2], t.height(v[0], v[1]));
    }
}

#[test]
fn solids_list_the_stones_and_steps_exactly() {
    use walk_sim::terrain::Solid;
    let stairs = Terrain::by_name("stairs", 0).unwrap();
    let solids = stairs.solids();
    assert_eq!(solids.len(), 4);
    for (k, s) in solids.iter().enumerate() {
        let Solid::Cuboid { pose, half_extents } = s else {
            panic!("steps are boxes")
        };
        let top = pose.translation.vector.z + half_extents.z;
        assert!((top - 0.07 * (k + 1) as f64).abs() < 1e-12);
    }
    // Every stone top is the terrain height at its centre (or below a taller neighbour).
    let gravel = Terrain::new(&TerrainSpec::Gravel {
        seed: 2,
        extent: Extent {
            x: [0.0, 0.3],
            y: [0.0, 0.3],
        },
        stone_min: 0.005,
        stone_max: 0.03,
        coverage: 0.3,
    })
    .unwrap();
    let stones = gravel.solids();
    assert!(stones.len() > 50);
    for s in &stones {
        let Solid::Cuboid { pose, half_extents } = s else {
            panic!("stones are boxes")
        };
        let c = pose.translation.vector;
        assert!(gravel.height(c.x, c.y) >= c.z + half_extents.z - 1e-12);
    }
    let obstacles = Terrain::by_name("obstacles", 4).unwrap().solids();
    assert_eq!(obstacles.len(), 6);
}

#[test]
fn a_reseeded_spec_keeps_its_parameters_and_moves_its_obstacle() {
    let spec = TerrainSpec::from_toml_str(
        "kind = \"obstacles\"\nseed = 1\ncount = 1\nx_range = [1.4, 1.8]\nlane = 0.1\n\
         height_min = 0.02\nheight_max = 0.03\n",
    )
    .unwrap();
    let again = spec.clone().with_seed(1);
    assert_eq!(again, spec);
    let other = spec.clone().with_seed(2);
    assert_eq!(other.seed(), 2);
    assert_eq!(other.clone().with_seed(1), spec);
    // A box or a wedge.
    let place = |s: &TerrainSpec| match Terrain::new(s).unwrap().solids().as_slice() {
        [Solid::Cuboid { pose, .. } | Solid::ConvexHull { pose, .. }] => pose.translation.vector,
        other => panic!("one obstacle expected: {other:?}"),
    };
    let (a, b) = (place(&spec), place(&other));
    assert!((a - b).norm() > 1e-6, "{a:?} {b:?}");
    assert!((1.4..=1.8).contains(&b.x), "{b:?}");
}
