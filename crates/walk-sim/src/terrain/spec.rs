//! Terrain specifications: small TOML files that, with their seed, regenerate a terrain exactly.

use std::path::{Path, PathBuf};

use serde::{Deserialize, Serialize};

use crate::error::TerrainError;

/// Axis-aligned rectangle of the ground plane, `[x_min, x_max] × [y_min, y_max]` (m).
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct Extent {
    /// `[x_min, x_max]`.
    pub x: [f64; 2],
    /// `[y_min, y_max]`.
    pub y: [f64; 2],
}

impl Default for Extent {
    fn default() -> Self {
        Self {
            x: [-1.0, 4.0],
            y: [-1.0, 1.0],
        }
    }
}

/// One terrain, as written in `datasets/terrains/*.toml`.
///
/// The `kind` field selects the generator. Every generated element is a function of the
/// spec (including `seed`), so a spec regenerates its terrain bit for bit; the `rough`
/// heightfield may additionally be stored as data (`heights_file`, relative to the spec).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(tag = "kind", rename_all = "snake_case", deny_unknown_fields)]
pub enum TerrainSpec {
    /// The plane z = 0.
    Flat {
        /// Seed of the albedo texture.
        seed: u64,
    },
    /// Flat ground covered by box-shaped stones of random size and yaw.
    Gravel {
        /// Seed of stones and texture.
        seed: u64,
        /// Region covered by stones.
        extent: Extent,
        /// Smallest stone size (largest horizontal side, m), ≥ 0.005.
        stone_min: f64,
        /// Largest stone size (m), ≤ 0.03.
        stone_max: f64,
        /// Fraction of the ground covered by stones, (0, 0.9].
        coverage: f64,
    },
    /// Smooth random heightfield of amplitude ±`amplitude` (like Fig. 6 of the paper).
    Rough {
        /// Seed of heights and texture.
        seed: u64,
        /// Region of the heightfield (flat floor at the lowest height outside).
        extent: Extent,
        /// Peak height |z| (m), ≤ 0.1.
        amplitude: f64,
        /// Dominant horizontal wavelength of the relief (m).
        wavelength: f64,
        /// Grid spacing of the heightfield (m).
        resolution: f64,
        /// Optional heightfield data (whitespace-separated heights, one grid row of constant y per line,
        /// x increasing along a line, rows from y_min to y_max), relative to the spec file.
        #[serde(default, skip_serializing_if = "Option::is_none")]
        heights_file: Option<String>,
    },
    /// Boxes and wedges placed on the walking line (the x axis), like Fig. 8.
    Obstacles {
        /// Seed of placement, sizes and texture.
        seed: u64,
        /// Number of obstacles.
        count: usize,
        /// `[x_start, x_end]` along the walking line where obstacles are placed.
        x_range: [f64; 2],
        /// Half-width of the lane (|y| ≤ lane) where obstacles are centred.
        lane: f64,
        /// Smallest obstacle height (m), ≥ 0.02.
        height_min: f64,
        /// Largest obstacle height (m), ≤ 0.05.
        height_max: f64,
    },
    /// Flat up to `start_x`, then a plane rising along +x at `angle_deg`.
    Slope {
        /// Seed of the texture.
        seed: u64,
        /// Inclination (degrees), in [0, 30]; the paper's limit is 5–15.
        angle_deg: f64,
        /// Where the incline starts; `None`: the whole ground is the inclined plane through the origin.
        #[serde(default, skip_serializing_if = "Option::is_none")]
        start_x: Option<f64>,
    },
    /// A staircase rising along +x.
    Stairs {
        /// Seed of the texture.
        seed: u64,
        /// x of the first riser.
        start_x: f64,
        /// Riser height (m), in [0.05, 0.10].
        step_height: f64,
        /// Tread depth (m).
        step_depth: f64,
        /// Number of steps (the last one is a long landing).
        steps: usize,
        /// Width of the staircase along y (centred on y = 0).
        width: f64,
    },
}

/// Names accepted by [`TerrainSpec::by_name`].
pub const TERRAIN_NAMES: [&str; 6] = ["flat", "gravel", "rough", "obstacles", "slope", "stairs"];

impl TerrainSpec {
    /// The default spec of a generator by name, with the given seed.
    pub fn by_name(name: &str, seed: u64) -> Result<Self, TerrainError> {
        Ok(match name {
            "flat" => Self::Flat { seed },
            "gravel" => Self::Gravel {
                seed,
                extent: Extent::default(),
                stone_min: 0.005,
                stone_max: 0.03,
                coverage: 0.35,
            },
            "rough" => Self::Rough {
                seed,
                extent: Extent::default(),
                amplitude: 0.02,
                wavelength: 0.4,
                resolution: 0.02,
                heights_file: None,
            },
            "obstacles" => Self::Obstacles {
                seed,
                count: 6,
                x_range: [0.5, 3.5],
                lane: 0.1,
                height_min: 0.02,
                height_max: 0.05,
            },
            "slope" => Self::Slope {
                seed,
                angle_deg: 10.0,
                start_x: Some(0.5),
            },
            "stairs" => Self::Stairs {
                seed,
                start_x: 0.6,
                step_height: 0.07,
                step_depth: 0.3,
                steps: 4,
                width: 1.2,
            },
            other => return Err(TerrainError::UnknownTerrain(other.to_owned())),
        })
    }

    /// The generator name (`kind` in TOML).
    pub fn name(&self) -> &'static str {
        match self {
            Self::Flat { .. } => "flat",
            Self::Gravel { .. } => "gravel",
            Self::Rough { .. } => "rough",
            Self::Obstacles { .. } => "obstacles",
            Self::Slope { .. } => "slope",
            Self::Stairs { .. } => "stairs",
        }
    }

    /// The seed of the spec.
    pub fn seed(&self) -> u64 {
        match *self {
            Self::Flat { seed }
            | Self::Gravel { seed, .. }
            | Self::Rough { seed, .. }
            | Self::Obstacles { seed, .. }
            | Self::Slope { seed, .. }
            | Self::Stairs { seed, .. } => seed,
        }
    }

    /// The same spec with another seed (a sweep over the terrains of one spec file). A
    /// `rough` spec with a `heights_file` keeps the file's heights whatever its seed.
    pub fn with_seed(mut self, new_seed: u64) -> Self {
        match &mut self {
            Self::Flat { seed }
            | Self::Gravel { seed, .. }
            | Self::Rough { seed, .. }
            | Self::Obstacles { seed, .. }
            | Self::Slope { seed, .. }
            | Self::Stairs { seed, .. } => *seed = new_seed,
        }
        self
    }

    /// Parses and validates a TOML spec.
    pub fn from_toml_str(text: &str) -> Result<Self, TerrainError> {
        let spec: Self =
            toml::from_str(text).map_err(|e| TerrainError::MalformedSpec(e.to_string()))?;
        spec.validate()?;
        Ok(spec)
    }

    /// The TOML text of this spec.
    pub fn to_toml_string(&self) -> String {
        // Serialising plain numbers, strings and arrays cannot fail.
        toml::to_string(self).unwrap_or_default()
    }

    /// Checks every parameter range.
    pub fn validate(&self) -> Result<(), TerrainError> {
        fn check(
            name: &'static str,
            v: f64,
            ok: bool,
            reason: &'static str,
        ) -> Result<(), TerrainError> {
            if v.is_finite() && ok {
                Ok(())
            } else {
                Err(TerrainError::InvalidParameter {
                    name,
                    value: v,
                    reason,
                })
            }
        }
        fn extent(e: &Extent) -> Result<(), TerrainError> {
            for (name, r) in [("extent.x", e.x), ("extent.y", e.y)] {
                check(name, r[0], r[0].is_finite(), "finite bounds")?;
                check(
                    name,
                    r[1],
                    r[1] > r[0] && r[1] - r[0] <= 200.0,
                    "max > min, span ≤ 200 m",
                )?;
            }
            Ok(())
        }
        match self {
            Self::Flat { .. } => Ok(()),
            Self::Gravel {
                extent: e,
                stone_min,
                stone_max,
                coverage,
                ..
            } => {
                extent(e)?;
                check("stone_min", *stone_min, *stone_min >= 0.005, "≥ 0.005 m")?;
                check(
                    "stone_max",
                    *stone_max,
                    *stone_max >= *stone_min && *stone_max <= 0.03,
                    "stone_min ≤ stone_max ≤ 0.03 m",
                )?;
                check(
                    "coverage",
                    *coverage,
                    *coverage > 0.0 && *coverage <= 0.9,
                    "in (0, 0.9]",
                )?;
                let area = (e.x[1] - e.x[0]) * (e.y[1] - e.y[0]);
                check(
                    "extent",
                    area,
                    area * coverage / (stone_min * stone_min * 0.5) <= 2.0e6,
                    "at most 2e6 stones",
                )
            }
            Self::Rough {
                extent: e,
                amplitude,
                wavelength,
                resolution,
                ..
            } => {
                extent(e)?;
                check(
                    "amplitude",
                    *amplitude,
                    *amplitude >= 0.0 && *amplitude <= 0.1,
                    "in [0, 0.1] m",
                )?;
                check("wavelength", *wavelength, *wavelength >= 0.05, "≥ 0.05 m")?;
                check(
                    "resolution",
                    *resolution,
                    *resolution >= 0.005 && *resolution <= *wavelength,
                    "in [0.005 m, wavelength]",
                )?;
                let n = ((e.x[1] - e.x[0]) / resolution) * ((e.y[1] - e.y[0]) / resolution);
                check(
                    "resolution",
                    *resolution,
                    n <= 4.0e6,
                    "at most 4e6 grid points",
                )
            }
            Self::Obstacles {
                count,
                x_range,
                lane,
                height_min,
                height_max,
                ..
            } => {
                check("count", *count as f64, *count <= 1000, "≤ 1000")?;
                check(
                    "x_range",
                    x_range[1],
                    x_range[1] > x_range[0] && x_range[0].is_finite(),
                    "x_end > x_start",
                )?;
                check("lane", *lane, *lane >= 0.0 && *lane <= 10.0, "in [0, 10] m")?;
                check("height_min", *height_min, *height_min >= 0.02, "≥ 0.02 m")?;
                check(
                    "height_max",
                    *height_max,
                    *height_max >= *height_min && *height_max <= 0.05,
                    "height_min ≤ height_max ≤ 0.05 m",
                )
            }
            Self::Slope {
                angle_deg, start_x, ..
            } => {
                check(
                    "angle_deg",
                    *angle_deg,
                    (0.0..=30.0).contains(angle_deg),
                    "in [0, 30] degrees",
                )?;
                if let Some(x) = start_x {
                    check("start_x", *x, x.is_finite(), "finite")?;
                }
                Ok(())
            }
            Self::Stairs {
                start_x,
                step_height,
                step_depth,
                steps,
                width,
                ..
            } => {
                check("start_x", *start_x, start_x.is_finite(), "finite")?;
                check(
                    "step_height",
                    *step_height,
                    (0.05..=0.10).contains(step_height),
                    "in [0.05, 0.10] m",
                )?;
                check(
                    "step_depth",
                    *step_depth,
                    *step_depth >= 0.1 && *step_depth <= 2.0,
                    "in [0.1, 2] m",
                )?;
                check(
                    "steps",
                    *steps as f64,
                    (1..=50).contains(steps),
                    "in [1, 50]",
                )?;
                check(
                    "width",
                    *width,
                    *width > 0.0 && *width <= 20.0,
                    "in (0, 20] m",
                )
            }
        }
    }

    /// Loads a spec (and its heightfield data, if any) from a TOML file.
    pub fn load(path: impl AsRef<Path>) -> Result<LoadedSpec, TerrainError> {
        let path = path.as_ref();
        let text = std::fs::read_to_string(path).map_err(|source| TerrainError::Io {
            path: path.to_owned(),
            source,
        })?;
        let spec = Self::from_toml_str(&text)?;
        let heights = match &spec {
            Self::Rough {
                heights_file: Some(file),
                extent,
                resolution,
                ..
            } => {
                let data_path = path.parent().unwrap_or(Path::new(".")).join(file);
                let (nx, ny) = super::generate::rough_grid(extent, *resolution);
                Some(read_heights(&data_path, nx, ny)?)
            }
            _ => None,
        };
        Ok(LoadedSpec { spec, heights })
    }

    /// Saves the spec as TOML; a `rough` spec with `heights_file` also writes its heightfield
    /// (regenerated from the seed) next to it.
    pub fn save(&self, path: impl AsRef<Path>) -> Result<(), TerrainError> {
        let path = path.as_ref();
        self.validate()?;
        let io = |source| TerrainError::Io {
            path: path.to_owned(),
            source,
        };
        std::fs::write(path, self.to_toml_string()).map_err(io)?;
        if let Self::Rough {
            heights_file: Some(file),
            ..
        } = self
        {
            let data_path = path.parent().unwrap_or(Path::new(".")).join(file);
            let (nx, _ny, h) = super::generate::rough_heights(self);
            let mut text = String::with_capacity(h.len() * 10);
            for row in h.chunks(nx) {
                let line: Vec<String> = row.iter().map(|v| format!("{v:.6}")).collect();
                text.push_str(&line.join(" "));
                text.push('\n');
            }
            std::fs::write(&data_path, text).map_err(|source| TerrainError::Io {
                path: data_path.clone(),
                source,
            })?;
        }
        Ok(())
    }
}

/// A spec read from disk, with its heightfield data when the spec names a data file.
#[derive(Clone, Debug)]
pub struct LoadedSpec {
    /// The spec.
    pub spec: TerrainSpec,
    /// Heights (row-major, rows of constant y), when loaded from `heights_file`.
    pub heights: Option<Vec<f64>>,
}

fn read_heights(path: &PathBuf, nx: usize, ny: usize) -> Result<Vec<f64>, TerrainError> {
    let text = std::fs::read_to_string(path).map_err(|source| TerrainError::Io {
        path: path.clone(),
        source,
    })?;
    let bad = |reason: String| TerrainError::MalformedHeightfield {
        path: path.clone(),
        reason,
    };
    let mut h = Vec::with_capacity(nx * ny);
    let mut rows = 0;
    for (i, line) in text.lines().filter(|l| !l.trim().is_empty()).enumerate() {
        let before = h.len();
        for tok in line.split_whitespace() {
            let v: f64 = tok
                .parse()
                .map_err(|_| bad(format!("line {}: `{tok}` is not a number", i + 1)))?;
            if !v.is_finite() {
                return Err(bad(format!("line {}: non-finite height", i + 1)));
            }
            h.push(v);
        }
        if h.len() - before != nx {
            return Err(bad(format!(
                "line {} has {} values, expected {nx}",
                i + 1,
                h.len() - before
            )));
        }
        rows += 1;
    }
    if rows != ny {
        return Err(bad(format!("{rows} rows, expected {ny}")));
    }
    Ok(h)
}
