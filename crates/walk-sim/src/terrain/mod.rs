//! Terrains: seeded generators, TOML specs, true height and normal, albedo texture, mesh.
//!
//! A [`Terrain`] is a union of solids (half-spaces, a parry heightfield, a parry compound of
//! cuboids and wedges). Its surface at (x, y) is the highest point of that union on the
//! vertical line through (x, y), found by an exact ray cast (parry's, or a grid walk over the
//! upright boxes when there are many of them).

mod generate;
mod grid;
mod spec;

use std::path::Path;

use nalgebra::Vector3;
use parry3d_f64::math::{Pose, Vector};
use parry3d_f64::query::Ray;

pub use spec::{Extent, LoadedSpec, TERRAIN_NAMES, TerrainSpec};

use crate::error::TerrainError;
pub(crate) use generate::Part;

/// The true ground at a point (x, y).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct GroundSample {
    /// Height z of the surface.
    pub height: f64,
    /// Outward unit normal of the surface there.
    pub normal: Vector3<f64>,
}

/// One bounded solid of a terrain (a stone, an obstacle, a step), for logging and for
/// rebuilding the terrain in other tools.
#[derive(Clone, Debug, PartialEq)]
pub enum Solid {
    /// A box: world pose of its centre and half extents.
    Cuboid {
        /// Pose of the box centre (world).
        pose: nalgebra::Isometry3<f64>,
        /// Half side lengths.
        half_extents: Vector3<f64>,
    },
    /// A convex polyhedron (a wedge): world pose and vertices in that frame.
    ConvexHull {
        /// Pose of the vertex frame (world).
        pose: nalgebra::Isometry3<f64>,
        /// Vertices.
        vertices: Vec<Vector3<f64>>,
    },
}

/// A triangle mesh of the terrain surface (for logging and visualisation).
#[derive(Clone, Debug, Default, PartialEq)]
pub struct TerrainMesh {
    /// Vertex positions (m, world frame).
    pub vertices: Vec<[f64; 3]>,
    /// Triangles, counter-clockwise seen from above.
    pub triangles: Vec<[u32; 3]>,
    /// Albedo in [0, 1] per vertex.
    pub albedo: Vec<f32>,
}

/// A generated terrain: collision solids, ground-truth queries, and an albedo texture.
#[derive(Clone)]
pub struct Terrain {
    spec: TerrainSpec,
    parts: Vec<Part>,
    z_min: f64,
    z_max: f64,
    /// The upright boxes (stones, obstacles) bucketed for ray casts.
    grid: Option<grid::BoxGrid>,
}

impl std::fmt::Debug for Terrain {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Terrain")
            .field("spec", &self.spec)
            .field("parts", &self.parts.len())
            .field("z_range", &[self.z_min, self.z_max])
            .finish()
    }
}

impl Terrain {
    /// Builds the terrain of a validated spec.
    pub fn new(spec: &TerrainSpec) -> Result<Self, TerrainError> {
        spec.validate()?;
        Ok(Self::from_parts(
            spec.clone(),
            generate::build_parts(spec, None),
        ))
    }

    /// Builds the default terrain of a generator name (`flat`, `gravel`, ...) with a seed.
    pub fn by_name(name: &str, seed: u64) -> Result<Self, TerrainError> {
        Self::new(&TerrainSpec::by_name(name, seed)?)
    }

    /// Loads a terrain from a TOML spec file (and its heightfield data file, if named).
    pub fn load(path: impl AsRef<Path>) -> Result<Self, TerrainError> {
        let LoadedSpec { spec, heights } = TerrainSpec::load(path)?;
        let parts = generate::build_parts(&spec, heights.as_deref());
        Ok(Self::from_parts(spec, parts))
    }

    fn from_parts(spec: TerrainSpec, parts: Vec<Part>) -> Self {
        let mut z_min = f64::INFINITY;
        let mut z_max = f64::NEG_INFINITY;
        for p in &parts {
            if p.shape.as_halfspace().is_some() {
                // Half-spaces are unbounded; their height near the origin region is bounded by
                // the slope limit over a 200 m span, which the height query covers below.
                z_min = z_min.min(p.pose.translation.z);
                z_max = z_max.max(p.pose.translation.z);
            } else {
                let aabb = p.shape.compute_aabb(&p.pose);
                z_min = z_min.min(aabb.mins.z);
                z_max = z_max.max(aabb.maxs.z);
            }
        }
        let grid = grid::BoxGrid::build(&parts);
        Self {
            spec,
            parts,
            z_min,
            z_max,
            grid,
        }
    }

    /// The spec this terrain was built from.
    pub fn spec(&self) -> &TerrainSpec {
        &self.spec
    }

    pub(crate) fn parts(&self) -> &[Part] {
        &self.parts
    }

    /// The bounded solids (stones, obstacles, steps), in world coordinates. The unbounded
    /// ground (planes) and the `rough` heightfield are not listed: sample them with
    /// [`Self::ground`] or [`Self::mesh`].
    pub fn solids(&self) -> Vec<Solid> {
        let mut out = Vec::new();
        let mut push = |pose: Pose, shape: &dyn parry3d_f64::shape::Shape| {
            let iso = pose_from_parry(&pose);
            if let Some(c) = shape.as_cuboid() {
                out.push(Solid::Cuboid {
                    pose: iso,
                    half_extents: from_parry(c.half_extents),
                });
            } else if let Some(c) = shape.as_convex_polyhedron() {
                out.push(Solid::ConvexHull {
                    pose: iso,
                    vertices: c.points().iter().map(|p| from_parry(*p)).collect(),
                });
            }
        };
        for p in &self.parts {
            if let Some(compound) = p.shape.as_compound() {
                for (sub, shape) in compound.shapes() {
                    push(p.pose * *sub, &**shape);
                }
            } else {
                push(p.pose, &*p.shape);
            }
        }
        out
    }

    /// Highest z of the bounded solids (stones, obstacles, heightfield, steps) and plane offsets.
    pub fn z_max(&self) -> f64 {
        self.z_max
    }

    /// Casts a ray against the terrain: (distance along `dir`, outward normal) of the first hit.
    #[inline]
    pub fn cast_ray(
        &self,
        origin: Vector3<f64>,
        dir: Vector3<f64>,
        max_dist: f64,
    ) -> Option<(f64, Vector3<f64>)> {
        let Some(grid) = &self.grid else {
            return self.cast_parts(origin, dir, max_dist, |_| true);
        };
        let best = self.cast_parts(origin, dir, max_dist, |i| !grid.covers(i));
        match grid.cast(origin, dir, best.map_or(max_dist, |b| b.0)) {
            Some(hit) if best.is_none_or(|b| hit.0 < b.0) => Some(hit),
            _ => best,
        }
    }

    /// The first hit among the parts `keep` selects, through parry (the whole terrain for the
    /// grid's test reference).
    #[inline]
    fn cast_parts(
        &self,
        origin: Vector3<f64>,
        dir: Vector3<f64>,
        max_dist: f64,
        keep: impl Fn(usize) -> bool,
    ) -> Option<(f64, Vector3<f64>)> {
        let ray = Ray::new(to_parry(origin), to_parry(dir));
        let mut best: Option<(f64, Vector)> = None;
        for (i, p) in self.parts.iter().enumerate() {
            if !keep(i) {
                continue;
            }
            if let Some(hit) =
                p.shape
                    .cast_ray_and_get_normal(&p.pose, &ray, best.map_or(max_dist, |b| b.0), true)
                && best.is_none_or(|b| hit.time_of_impact < b.0)
            {
                best = Some((hit.time_of_impact, hit.normal));
            }
        }
        best.map(|(t, n)| (t, from_parry(n)))
    }

    /// The true surface height and normal at (x, y): the top of the terrain's solids there.
    pub fn ground(&self, x: f64, y: f64) -> GroundSample {
        // Start above everything: bounded parts are below z_max; inclined planes rise at most
        // tan(30°)·|x| (spec limit), which the margin covers.
        let top = self.z_max.max(0.0) + 1.0 + 0.6 * (x.abs() + y.abs());
        match self.cast_ray(
            Vector3::new(x, y, top),
            Vector3::new(0.0, 0.0, -1.0),
            f64::MAX,
        ) {
            Some((t, n)) => GroundSample {
                height: top - t,
                normal: n,
            },
            None => GroundSample {
                height: f64::NEG_INFINITY,
                normal: Vector3::z(),
            },
        }
    }

    /// The true surface height at (x, y).
    pub fn height(&self, x: f64, y: f64) -> f64 {
        self.ground(x, y).height
    }

    /// Procedural albedo in [0.05, 0.95] at a surface point: multi-octave value noise seeded by
    /// the spec's seed, with features from 5 mm to 25 cm so stereo matching has texture at every
    /// distance the head sees.
    pub fn albedo(&self, p: Vector3<f64>) -> f64 {
        albedo(self.spec.seed(), p, 0.0)
    }

    /// The albedo averaged over a pixel footprint of `footprint` metres: octaves fade out
    /// between three footprints and two (the Nyquist limit), a mip-map in closed form, so
    /// rendered images do not alias and keep the texture a camera pixel resolves.
    pub fn albedo_filtered(&self, p: Vector3<f64>, footprint: f64) -> f64 {
        albedo(self.spec.seed(), p, footprint)
    }

    /// A mesh of the surface sampled on a regular grid of spacing `step` over `extent`.
    pub fn mesh(&self, extent: &Extent, step: f64) -> TerrainMesh {
        if !(step.is_finite() && step > 0.0) {
            return TerrainMesh::default();
        }
        let nx = (((extent.x[1] - extent.x[0]) / step).ceil() as usize + 1).clamp(2, 4096);
        let ny = (((extent.y[1] - extent.y[0]) / step).ceil() as usize + 1).clamp(2, 4096);
        let mut mesh = TerrainMesh::default();
        for iy in 0..ny {
            let y = extent.y[0] + (extent.y[1] - extent.y[0]) * iy as f64 / (ny - 1) as f64;
            for ix in 0..nx {
                let x = extent.x[0] + (extent.x[1] - extent.x[0]) * ix as f64 / (nx - 1) as f64;
                let z = self.height(x, y);
                mesh.vertices.push([x, y, z]);
                mesh.albedo.push(self.albedo(Vector3::new(x, y, z)) as f32);
            }
        }
        for iy in 0..ny - 1 {
            for ix in 0..nx - 1 {
                let a = (iy * nx + ix) as u32;
                let b = a + 1;
                let c = a + nx as u32;
                let d = c + 1;
                mesh.triangles.push([a, b, d]);
                mesh.triangles.push([a, d, c]);
            }
        }
        mesh
    }
}

pub(crate) fn to_parry(v: Vector3<f64>) -> Vector {
    Vector::new(v.x, v.y, v.z)
}

pub(crate) fn from_parry(v: Vector) -> Vector3<f64> {
    Vector3::new(v.x, v.y, v.z)
}

pub(crate) fn pose_from_parry(p: &Pose) -> nalgebra::Isometry3<f64> {
    let q = p.rotation;
    nalgebra::Isometry3::from_parts(
        nalgebra::Translation3::from(from_parry(p.translation)),
        nalgebra::UnitQuaternion::from_quaternion(nalgebra::Quaternion::new(q.w, q.x, q.y, q.z)),
    )
}

pub(crate) fn pose_to_parry(p: &nalgebra::Isometry3<f64>) -> Pose {
    let q = p.rotation.into_inner();
    Pose::from_parts(
        to_parry(p.translation.vector),
        parry3d_f64::math::Rotation::from_xyzw(q.i, q.j, q.k, q.w),
    )
}

fn hash3(seed: u64, x: i64, y: i64, z: i64) -> f64 {
    // One multiply per coordinate, then the splitmix64 finaliser.
    let mut h = seed
        ^ (x as u64).wrapping_mul(0x9E37_79B9_7F4A_7C15)
        ^ (y as u64).wrapping_mul(0xC2B2_AE3D_27D4_EB4F)
        ^ (z as u64).wrapping_mul(0x1656_67B1_9E37_79F9);
    h = (h ^ (h >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
    h = (h ^ (h >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
    h ^= h >> 31;
    (h >> 11) as f64 / (1u64 << 53) as f64
}

fn value_noise(seed: u64, p: Vector3<f64>) -> f64 {
    let f = p.map(f64::floor);
    let t = p - f;
    let s = t.map(|u| u * u * (3.0 - 2.0 * u));
    let (x, y, z) = (f.x as i64, f.y as i64, f.z as i64);
    let mut acc = 0.0;
    for (dx, wx) in [(0, 1.0 - s.x), (1, s.x)] {
        for (dy, wy) in [(0, 1.0 - s.y), (1, s.y)] {
            for (dz, wz) in [(0, 1.0 - s.z), (1, s.z)] {
                acc += wx * wy * wz * hash3(seed, x + dx, y + dy, z + dz);
            }
        }
    }
    acc
}

pub(crate) fn albedo(seed: u64, p: Vector3<f64>, footprint: f64) -> f64 {
    const WAVELENGTHS: [f64; 5] = [0.25, 0.09, 0.035, 0.013, 0.005];
    const WEIGHTS: [f64; 5] = [0.30, 0.25, 0.20, 0.15, 0.10];
    let mut v = 0.0;
    for (k, (l, w)) in WAVELENGTHS.iter().zip(WEIGHTS).enumerate() {
        // Fade from full weight at λ = 3 footprints to the octave's mean (0.5) at λ = 2, the
        // sampling limit: what a pixel integrating over its footprint still resolves.
        let keep = if footprint > 0.0 {
            (l / footprint - 2.0).clamp(0.0, 1.0)
        } else {
            1.0
        };
        let n = if keep > 0.0 {
            value_noise(seed.wrapping_add(k as u64 * 7919), p / *l)
        } else {
            0.5
        };
        v += w * (0.5 + keep * (n - 0.5));
    }
    // Stretch the (roughly bell-shaped) sum so the texture has contrast.
    (0.5 + 2.2 * (v - 0.5)).clamp(0.05, 0.95)
}
