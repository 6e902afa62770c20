//! Block-sparse TSDF volume: KinectFusion integration (step 3 of Sec. 4.1), ray casting of the
//! zero crossing (step 4) and the ground queries of Sec. 4.2.
//!
//! Voxels of size `s` have centres at `(i + ½) s`; they live in blocks of 8³ voxels found
//! through a hash map, allocated only where the truncation band of a measurement passes, so the
//! memory follows the observed surface. A block budget bounds it as the robot walks: the blocks
//! farthest from the camera are evicted first.
//!
//! Sign convention (the correction of the printed Ψ): `η = D_k(x) − λ⁻¹‖t_{g,k} − p‖` is
//! positive in free space, `F = Ψ(η) = min(1, η/μ)` for `η ≥ −μ`, no update otherwise.

use crate::camera::PinholeCamera;
use crate::cpu::avx2_available;
use crate::error::{Result, StereoTsdfError, positive};
use crate::image::Image;
use nalgebra::{Isometry3, Point3, Vector3};
use rayon::prelude::*;
use std::collections::HashMap;
use std::hash::{BuildHasherDefault, Hasher};

#[cfg(target_arch = "x86_64")]
mod cast_avx2;

/// Voxels per block side.
pub const BLOCK_SIDE: usize = 8;
const BLOCK_VOXELS: usize = BLOCK_SIDE * BLOCK_SIDE * BLOCK_SIDE;

/// `Ψ(η) = min(1, η/μ)` for `η ≥ −μ`, `None` (no update) otherwise (corrected Sec. 4.1 Ψ).
#[inline]
pub fn psi(eta: f32, mu: f32) -> Option<f32> {
    (eta >= -mu).then(|| fmin(eta / mu, 1.0))
}

/// The running weighted average of Sec. 4.1:
/// `F_k = (W_{k−1} F_{k−1} + W_D F_D) / (W_{k−1} + W_D)`, `W_k = W_{k−1} + W_D` (then capped).
#[inline]
pub fn fuse(f: f32, w: f32, f_new: f32, w_new: f32, max_weight: f32) -> (f32, f32) {
    let ws = w + w_new;
    ((w * f + w_new * f_new) / ws, fmin(ws, max_weight))
}

/// `min` as one `minss` (`f32::min`'s NaN handling costs a few instructions more); a NaN
/// in `a` or `b` may come out.
#[inline(always)]
fn fmin(a: f32, b: f32) -> f32 {
    if a < b { a } else { b }
}

/// `max` as one `maxss`; see [`fmin`].
#[inline(always)]
fn fmax(a: f32, b: f32) -> f32 {
    if a > b { a } else { b }
}

/// The measurement weight `W_D ∝ cos θ / D` (θ between the pixel ray and the surface normal).
#[inline]
pub fn measurement_weight(cos_theta: f32, depth: f32) -> f32 {
    cos_theta.abs() / depth
}

/// Settings of a [`TsdfVolume`].
#[derive(Debug, Clone, PartialEq)]
pub struct TsdfSettings {
    /// Voxel edge, m.
    pub voxel_size: f64,
    /// Truncation distance μ, m.
    pub truncation: f64,
    /// Cap of the accumulated weight (∞ = the plain running average).
    pub max_weight: f32,
    /// Largest number of 8³ blocks kept (4 KiB each).
    pub max_blocks: usize,
    /// Depths outside `[min_depth, max_depth]` are ignored, m.
    pub min_depth: f32,
    /// See `min_depth`.
    pub max_depth: f32,
    /// Pixel stride of the block allocation pass; 0 = automatic (a quarter of a block's
    /// footprint at `max_depth`, at least 1).
    pub allocation_stride: usize,
}

impl Default for TsdfSettings {
    fn default() -> Self {
        Self {
            voxel_size: 0.01,
            truncation: 0.04,
            max_weight: f32::INFINITY,
            // 3 m x 2 m x 0.5 m at 1 cm is 37.5 k blocks at full occupancy; a ground surface
            // needs a few thousand.
            max_blocks: 40_000,
            min_depth: 0.2,
            max_depth: 5.0,
            allocation_stride: 0,
        }
    }
}

impl TsdfSettings {
    /// Sets the voxel size and truncation.
    pub fn with_resolution(mut self, voxel_size: f64, truncation: f64) -> Self {
        self.voxel_size = voxel_size;
        self.truncation = truncation;
        self
    }

    /// Sets the block budget.
    pub fn with_max_blocks(mut self, n: usize) -> Self {
        self.max_blocks = n;
        self
    }

    /// Sets the weight cap.
    pub fn with_max_weight(mut self, w: f32) -> Self {
        self.max_weight = w;
        self
    }

    fn validate(&self) -> Result<()> {
        positive("voxel_size", self.voxel_size)?;
        positive("truncation", self.truncation)?;
        if self.voxel_size < 1e-3 || self.truncation < self.voxel_size {
            return Err(StereoTsdfError::InvalidParameter {
                name: "voxel_size/truncation",
                value: self.voxel_size,
                reason: "voxel_size >= 1 mm and truncation >= voxel_size",
            });
        }
        positive("max_depth", self.max_depth as f64)?;
        if !(self.max_weight > 0.0) {
            return Err(StereoTsdfError::InvalidParameter {
                name: "max_weight",
                value: self.max_weight as f64,
                reason: "must be > 0",
            });
        }
        if self.max_blocks == 0 {
            return Err(StereoTsdfError::InvalidParameter {
                name: "max_blocks",
                value: 0.0,
                reason: "must be >= 1",
            });
        }
        Ok(())
    }
}

/// A multiplicative hash for packed block keys.
#[derive(Default)]
pub(crate) struct KeyHasher(u64);

impl Hasher for KeyHasher {
    fn finish(&self) -> u64 {
        self.0
    }
    fn write(&mut self, bytes: &[u8]) {
        for &b in bytes {
            self.0 = (self.0 ^ b as u64).wrapping_mul(0x100_0000_01B3);
        }
    }
    fn write_u64(&mut self, x: u64) {
        let h = (x ^ (x >> 29)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
        self.0 = h ^ (h >> 32);
    }
}

type BlockMap = HashMap<u64, u32, BuildHasherDefault<KeyHasher>>;

const KEY_BIAS: i64 = 1 << 20;

#[inline]
fn pack(k: [i32; 3]) -> u64 {
    let f = |x: i32| ((x as i64 + KEY_BIAS) as u64) & 0x1F_FFFF;
    (f(k[0]) << 42) | (f(k[1]) << 21) | f(k[2])
}

/// One 8³ block: signed distance `F` and weight `W` of each voxel side by side (one cache
/// line per sample), x fastest.
#[derive(Clone)]
struct Block {
    key: [i32; 3],
    stamp: u64,
    /// Some observed voxel has `F < 0`; a block without one holds no zero crossing of the
    /// trilinear field inside it, so the ray cast crosses it in one jump.
    has_negative: bool,
    voxels: [[f32; 2]; BLOCK_VOXELS],
}

/// Counts of one integration.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct IntegrationReport {
    /// Blocks touched by this frame.
    pub blocks_updated: usize,
    /// Blocks newly allocated.
    pub blocks_allocated: usize,
    /// Blocks evicted to keep within the budget.
    pub blocks_evicted: usize,
    /// Blocks held afterwards.
    pub blocks_total: usize,
}

/// A ray-cast surface: world-frame vertices and normals per pixel (NaN = no surface), plus the
/// view it was cast from (the prediction ICP aligns to).
#[derive(Debug, Clone)]
pub struct SurfacePrediction {
    /// Camera of the prediction.
    pub camera: PinholeCamera,
    /// `T_world_camera` of the prediction.
    pub pose: Isometry3<f64>,
    /// World vertices, row-major.
    pub vertices: Vec<[f32; 3]>,
    /// World unit normals, row-major.
    pub normals: Vec<[f32; 3]>,
    /// Scratch of the ray cast: the `[t_min, t_max]` of the surface blocks per pixel tile.
    range: Vec<[f32; 2]>,
    /// Scratch of the vector ray cast: block entries over the allocated box.
    #[cfg_attr(not(target_arch = "x86_64"), allow(dead_code))]
    table: Vec<i32>,
    /// Scratch of the ray cast: the range image of the second half of the blocks.
    range_half: Vec<[f32; 2]>,
}

/// Rays the ray cast advances alternately per row.
const RAYS_IN_FLIGHT: usize = 2;

/// Pixel tile side of the ray cast's range image.
const RANGE_TILE: usize = 4;

impl SurfacePrediction {
    /// An empty prediction buffer.
    pub fn new(camera: PinholeCamera) -> Self {
        let n = camera.width * camera.height;
        Self {
            camera,
            pose: Isometry3::identity(),
            vertices: vec![[f32::NAN; 3]; n],
            normals: vec![[f32::NAN; 3]; n],
            range: Vec::with_capacity(
                camera.width.div_ceil(RANGE_TILE) * camera.height.div_ceil(RANGE_TILE),
            ),
            table: Vec::new(),
            range_half: Vec::new(),
        }
    }

    /// The z-depth image of the vertices in the prediction camera (0 = none).
    pub fn depth(&self) -> Image<f32> {
        let inv = self.pose.inverse();
        let data = self
            .vertices
            .iter()
            .map(|v| {
                if v[0].is_nan() {
                    0.0
                } else {
                    (inv * Point3::new(v[0] as f64, v[1] as f64, v[2] as f64)).z as f32
                }
            })
            .collect();
        Image::from_vec(self.camera.width, self.camera.height, data).expect("sized")
    }

    /// Fraction of pixels with a surface.
    pub fn density(&self) -> f64 {
        self.vertices.iter().filter(|v| !v[0].is_nan()).count() as f64
            / self.vertices.len().max(1) as f64
    }
}

/// The maximum height under a foot rectangle.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct FootprintHeight {
    /// Highest reconstructed point under the rectangle, m (world z).
    pub max_height: f64,
    /// Fraction of the rectangle's samples with a reconstructed surface.
    pub coverage: f64,
    /// Mean weight (confidence) of those samples.
    pub mean_confidence: f64,
}

/// The fused TSDF model `{F_k, W_k}` (Sec. 4.1) with its block index.
pub struct TsdfVolume {
    settings: TsdfSettings,
    blocks: Vec<Block>,
    index: BlockMap,
    frame: u64,
    weights: Vec<f32>,
    bounds: Option<([i32; 3], [i32; 3])>,
    evict_scratch: Vec<(f32, u32)>,
    dense: DenseIndex,
    /// Scratch of the allocation pass: block keys per sampled row of a band, and their counts.
    alloc_keys: Vec<[i32; 3]>,
    alloc_counts: Vec<u32>,
}

/// Sampled rows per parallel band of the allocation pass.
const ALLOC_BAND: usize = 32;

/// Block slots of a dense grid over the allocated box, [`NO_BLOCK`] where none: the ray
/// cast's block look-up is an index computation instead of a hash probe. Disabled (empty)
/// when the box would need more than [`DENSE_MAX_CELLS`] slots; the hash map serves then.
#[derive(Default)]
struct DenseIndex {
    lo: [i32; 3],
    dims: [usize; 3],
    slots: Vec<u32>,
}

const NO_BLOCK: u32 = u32::MAX;
/// 4 M slots (16 MiB): a box of 160³ blocks (13 m a side at 1 cm voxels).
const DENSE_MAX_CELLS: usize = 1 << 22;

impl DenseIndex {
    #[inline(always)]
    fn get(&self, key: [i32; 3]) -> Option<u32> {
        let x = key[0].wrapping_sub(self.lo[0]) as u32 as usize;
        let y = key[1].wrapping_sub(self.lo[1]) as u32 as usize;
        let z = key[2].wrapping_sub(self.lo[2]) as u32 as usize;
        if x >= self.dims[0] || y >= self.dims[1] || z >= self.dims[2] {
            return None;
        }
        let i = self.slots[(z * self.dims[1] + y) * self.dims[0] + x];
        (i != NO_BLOCK).then_some(i)
    }
}

/// An integer triple as two words (a bijection), compared in registers: comparing the
/// `[i32; 3]` itself went through the stack, a 64-bit load of three fresh 32-bit stores that
/// the CPU cannot forward (a stall on every ray step).
#[inline(always)]
fn triple_id(k: [i32; 3]) -> (u64, u32) {
    (
        (k[0] as u32 as u64) | ((k[1] as u32 as u64) << 32),
        k[2] as u32,
    )
}

/// Read-only voxel access with a one-block cache.
struct Reader<'a> {
    vol: &'a TsdfVolume,
    /// [`triple_id`] of the cached block's key.
    key: (u64, u32),
    block: Option<&'a Block>,
    /// The last trilinear cell: [`triple_id`] of its base voxel, corner `F` and `W`
    /// (`W[0] = 0`: unobserved).
    cell_g: (u64, u32),
    cell_f: [f32; 8],
    cell_w: [f32; 8],
}

impl<'a> Reader<'a> {
    fn new(vol: &'a TsdfVolume) -> Self {
        Self {
            vol,
            key: triple_id([i32::MIN; 3]),
            block: None,
            cell_g: triple_id([i32::MIN; 3]),
            cell_f: [0.0; 8],
            cell_w: [0.0; 8],
        }
    }

    #[inline(always)]
    fn block(&mut self, key: [i32; 3]) -> Option<&'a Block> {
        let id = triple_id(key);
        if id != self.key {
            self.key = id;
            self.block = self.vol.lookup(key);
        }
        self.block
    }

    /// `(F, W)` of global voxel `g` (W = 0: unobserved).
    #[inline]
    fn voxel(&mut self, g: [i32; 3]) -> (f32, f32) {
        const SHIFT: u32 = BLOCK_SIDE.trailing_zeros();
        const MASK: i32 = BLOCK_SIDE as i32 - 1;
        let key = [g[0] >> SHIFT, g[1] >> SHIFT, g[2] >> SHIFT];
        match self.block(key) {
            Some(b) => {
                let i = (((g[2] & MASK) as usize * BLOCK_SIDE + (g[1] & MASK) as usize)
                    * BLOCK_SIDE)
                    + (g[0] & MASK) as usize;
                (b.voxels[i][0], b.voxels[i][1])
            }
            None => (1.0, 0.0),
        }
    }

    /// The 8 corner samples `(F, W)` of the voxel cell containing `p` and the fractional
    /// position; `None` if a corner is unobserved.
    #[inline]
    fn cell(&mut self, p: &Vector3<f64>) -> Option<([f32; 8], [f32; 8], Vector3<f32>)> {
        let inv = 1.0 / self.vol.settings.voxel_size;
        let q = p * inv - Vector3::repeat(0.5);
        let g = [ifloor(q.x), ifloor(q.y), ifloor(q.z)];
        let f = Vector3::new(
            (q.x - g[0] as f64) as f32,
            (q.y - g[1] as f64) as f32,
            (q.z - g[2] as f64) as f32,
        );
        let id = triple_id(g);
        if id == self.cell_g {
            return (self.cell_w[0] > 0.0).then_some((self.cell_f, self.cell_w, f));
        }
        let r = self.fetch_cell(g);
        self.cell_g = id;
        match r {
            Some((fs, ws)) => {
                (self.cell_f, self.cell_w) = (fs, ws);
                Some((fs, ws, f))
            }
            None => {
                self.cell_w[0] = 0.0;
                None
            }
        }
    }

    /// The 8 corner samples of the cell with base voxel `g`; `None` if one is unobserved.
    #[inline]
    fn fetch_cell(&mut self, g: [i32; 3]) -> Option<([f32; 8], [f32; 8])> {
        let (mut fs, mut ws) = ([0f32; 8], [0f32; 8]);
        const MASK: i32 = BLOCK_SIDE as i32 - 1;
        if (g[0] & MASK) < MASK && (g[1] & MASK) < MASK && (g[2] & MASK) < MASK {
            // all eight corners in one block
            const SHIFT: u32 = BLOCK_SIDE.trailing_zeros();
            let b = self.block([g[0] >> SHIFT, g[1] >> SHIFT, g[2] >> SHIFT])?;
            let base = (((g[2] & MASK) as usize * BLOCK_SIDE + (g[1] & MASK) as usize)
                * BLOCK_SIDE)
                + (g[0] & MASK) as usize;
            const S: usize = BLOCK_SIDE;
            const OFF: [usize; 8] = [0, 1, S, S + 1, S * S, S * S + 1, S * S + S, S * S + S + 1];
            #[cfg(target_arch = "x86_64")]
            {
                use std::arch::x86_64::*;
                // the corners come in x-adjacent pairs, 16 bytes [F W F W] each: four loads,
                // F and W de-interleaved, one test of the eight weights (`!(w <= 0)`)
                let pairs = [OFF[0], OFF[2], OFF[4], OFF[6]].map(|o| {
                    let pair = &b.voxels[base + o..base + o + 2];
                    // SAFETY: SSE2 is baseline; 16-byte unaligned load of two [f32; 2]
                    unsafe { _mm_loadu_ps(pair.as_ptr() as *const f32) }
                });
                // SAFETY: SSE2 shuffles, compares and stores into 8-float arrays
                unsafe {
                    let f_lo = _mm_shuffle_ps::<0b10_00_10_00>(pairs[0], pairs[1]);
                    let f_hi = _mm_shuffle_ps::<0b10_00_10_00>(pairs[2], pairs[3]);
                    let w_lo = _mm_shuffle_ps::<0b11_01_11_01>(pairs[0], pairs[1]);
                    let w_hi = _mm_shuffle_ps::<0b11_01_11_01>(pairs[2], pairs[3]);
                    let zero = _mm_setzero_ps();
                    let observed = _mm_and_ps(_mm_cmpnle_ps(w_lo, zero), _mm_cmpnle_ps(w_hi, zero));
                    if _mm_movemask_ps(observed) != 0b1111 {
                        return None;
                    }
                    _mm_storeu_ps(fs.as_mut_ptr(), f_lo);
                    _mm_storeu_ps(fs.as_mut_ptr().add(4), f_hi);
                    _mm_storeu_ps(ws.as_mut_ptr(), w_lo);
                    _mm_storeu_ps(ws.as_mut_ptr().add(4), w_hi);
                }
                return Some((fs, ws));
            }
            #[cfg(not(target_arch = "x86_64"))]
            {
                for c in 0..8 {
                    let [tsdf, w] = b.voxels[base + OFF[c]];
                    if w <= 0.0 {
                        return None;
                    }
                    fs[c] = tsdf;
                    ws[c] = w;
                }
                return Some((fs, ws));
            }
        }
        // the cell crosses a block face: look up each of its (2, 4 or 8) blocks once,
        // not once per corner (the one-block cache alternated between them)
        const SHIFT: u32 = BLOCK_SIDE.trailing_zeros();
        let key = [g[0] >> SHIFT, g[1] >> SHIFT, g[2] >> SHIFT];
        let cross = [
            ((g[0] & MASK) == MASK) as i32,
            ((g[1] & MASK) == MASK) as i32,
            ((g[2] & MASK) == MASK) as i32,
        ];
        let mut blocks: [Option<&'a Block>; 8] = [None; 8];
        for (j, slot) in blocks.iter_mut().enumerate() {
            let j = j as i32;
            let (dx, dy, dz) = (j & 1, (j >> 1) & 1, (j >> 2) & 1);
            if dx <= cross[0] && dy <= cross[1] && dz <= cross[2] {
                // an unallocated block: its corners are unobserved
                *slot = Some(self.vol.lookup([key[0] + dx, key[1] + dy, key[2] + dz])?);
            }
        }
        for c in 0..8 {
            let corner = [g[0] + (c & 1), g[1] + ((c >> 1) & 1), g[2] + ((c >> 2) & 1)];
            let j = ((corner[2] >> SHIFT) - key[2]) * 4
                + ((corner[1] >> SHIFT) - key[1]) * 2
                + ((corner[0] >> SHIFT) - key[0]);
            let b = blocks[j as usize].expect("looked up above");
            let i = (((corner[2] & MASK) as usize * BLOCK_SIDE + (corner[1] & MASK) as usize)
                * BLOCK_SIDE)
                + (corner[0] & MASK) as usize;
            let [tsdf, w] = b.voxels[i];
            if w <= 0.0 {
                return None;
            }
            fs[c as usize] = tsdf;
            ws[c as usize] = w;
        }
        Some((fs, ws))
    }

    /// Normalised analytic gradient of the trilinear F at `p` (points into free space).
    #[inline]
    fn normal(&mut self, p: &Vector3<f64>) -> Option<Vector3<f64>> {
        let (c, _, f) = self.cell(p)?;
        let lerp = |a: f32, b: f32, t: f32| a + (b - a) * t;
        // d/dx: differences along x, interpolated in y and z; likewise for y and z
        let gx = lerp(
            lerp(c[1] - c[0], c[3] - c[2], f.y),
            lerp(c[5] - c[4], c[7] - c[6], f.y),
            f.z,
        );
        let gy = lerp(
            lerp(c[2] - c[0], c[3] - c[1], f.x),
            lerp(c[6] - c[4], c[7] - c[5], f.x),
            f.z,
        );
        let gz = lerp(
            lerp(c[4] - c[0], c[5] - c[1], f.x),
            lerp(c[6] - c[2], c[7] - c[3], f.x),
            f.y,
        );
        let g = Vector3::new(gx as f64, gy as f64, gz as f64);
        let n = g.norm();
        (n > 1e-12).then(|| g / n)
    }

    /// Trilinear F at world point `p`; `None` if a corner voxel is unobserved.
    #[inline]
    fn tsdf_at(&mut self, p: &Vector3<f64>) -> Option<f32> {
        let (c, _, f) = self.cell(p)?;
        let lerp = |a: f32, b: f32, t: f32| a + (b - a) * t;
        Some(lerp(
            lerp(lerp(c[0], c[1], f.x), lerp(c[2], c[3], f.x), f.y),
            lerp(lerp(c[4], c[5], f.x), lerp(c[6], c[7], f.x), f.y),
            f.z,
        ))
    }

    /// Trilinear `(F, W)` at world point `p`; `None` if a corner voxel is unobserved.
    #[inline]
    fn trilinear(&mut self, p: &Vector3<f64>) -> Option<(f32, f32)> {
        let (c, w, f) = self.cell(p)?;
        let tri = |v: &[f32; 8]| {
            let lerp = |a: f32, b: f32, t: f32| a + (b - a) * t;
            lerp(
                lerp(lerp(v[0], v[1], f.x), lerp(v[2], v[3], f.x), f.y),
                lerp(lerp(v[4], v[5], f.x), lerp(v[6], v[7], f.x), f.y),
                f.z,
            )
        };
        Some((tri(&c), tri(&w)))
    }
}

impl TsdfVolume {
    /// An empty volume.
    pub fn new(settings: TsdfSettings) -> Result<Self> {
        settings.validate()?;
        Ok(Self {
            settings,
            blocks: Vec::new(),
            index: BlockMap::default(),
            frame: 0,
            weights: Vec::new(),
            bounds: None,
            evict_scratch: Vec::new(),
            dense: DenseIndex::default(),
            alloc_keys: Vec::new(),
            alloc_counts: Vec::new(),
        })
    }

    /// The block holding block key `key`, if allocated.
    #[inline(always)]
    fn lookup(&self, key: [i32; 3]) -> Option<&Block> {
        let i = if self.dense.slots.is_empty() {
            self.index.get(&pack(key)).copied()
        } else {
            self.dense.get(key)
        };
        i.map(|i| &self.blocks[i as usize])
    }

    /// Rebuilds the dense block index over the allocated box (after blocks were added or
    /// removed); left empty (hash look-ups) when the box is too large.
    fn rebuild_dense(&mut self) {
        let d = &mut self.dense;
        d.slots.clear();
        d.dims = [0; 3];
        let Some((lo, hi)) = self.bounds else {
            return;
        };
        let dims = [0, 1, 2].map(|k| (hi[k] as i64 - lo[k] as i64 + 1) as usize);
        let n = dims[0].saturating_mul(dims[1]).saturating_mul(dims[2]);
        if n > DENSE_MAX_CELLS {
            return;
        }
        d.lo = lo;
        d.dims = dims;
        d.slots.resize(n, NO_BLOCK);
        for (i, b) in self.blocks.iter().enumerate() {
            let [x, y, z] = [0, 1, 2].map(|k| (b.key[k] - lo[k]) as usize);
            d.slots[(z * dims[1] + y) * dims[0] + x] = i as u32;
        }
    }

    /// The settings.
    pub fn settings(&self) -> &TsdfSettings {
        &self.settings
    }

    /// Number of allocated blocks.
    pub fn block_count(&self) -> usize {
        self.blocks.len()
    }

    /// Frames integrated so far.
    pub fn frames(&self) -> u64 {
        self.frame
    }

    /// `(F, W)` of the voxel containing world point `p` (W = 0: unobserved).
    pub fn voxel_at(&self, p: &Point3<f64>) -> (f32, f32) {
        let g = p.coords / self.settings.voxel_size;
        Reader::new(self).voxel([g.x.floor() as i32, g.y.floor() as i32, g.z.floor() as i32])
    }

    /// Trilinearly interpolated `(F, W)` at world point `p`, `None` where unobserved.
    pub fn sample(&self, p: &Point3<f64>) -> Option<(f32, f32)> {
        Reader::new(self).trilinear(&p.coords)
    }

    /// Drops every block whose centre is farther than `radius` from `center` (horizontal
    /// distance), e.g. the ground left behind the robot.
    pub fn retain_within(&mut self, center: &Point3<f64>, radius: f64) {
        let bs = self.settings.voxel_size * BLOCK_SIDE as f64;
        let n = self.blocks.len();
        let mut i = 0;
        while i < self.blocks.len() {
            let k = self.blocks[i].key;
            let cx = (k[0] as f64 + 0.5) * bs - center.x;
            let cy = (k[1] as f64 + 0.5) * bs - center.y;
            if cx * cx + cy * cy > radius * radius {
                self.remove_block(i);
            } else {
                i += 1;
            }
        }
        if self.blocks.len() < n {
            self.recompute_bounds();
            self.rebuild_dense();
        }
    }

    fn remove_block(&mut self, i: usize) {
        let key = self.blocks[i].key;
        self.index.remove(&pack(key));
        self.blocks.swap_remove(i);
        if i < self.blocks.len() {
            let moved = self.blocks[i].key;
            self.index.insert(pack(moved), i as u32);
        }
    }

    fn recompute_bounds(&mut self) {
        let mut bounds = None;
        for b in &self.blocks {
            grow_bounds(&mut bounds, b.key);
        }
        self.bounds = bounds;
    }

    /// The axis-aligned box of all allocated blocks (world, m).
    pub fn bounds(&self) -> Option<(Point3<f64>, Point3<f64>)> {
        let bs = self.settings.voxel_size * BLOCK_SIDE as f64;
        self.bounds.map(|(lo, hi)| {
            (
                Point3::new(lo[0] as f64, lo[1] as f64, lo[2] as f64) * bs,
                Point3::new(hi[0] as f64 + 1.0, hi[1] as f64 + 1.0, hi[2] as f64 + 1.0) * bs,
            )
        })
    }

    /// Integrates depth map `depth` (z-depth, m; invalid ≤ 0) seen by `camera` at
    /// `pose = T_world_camera` (step 3 of Sec. 4.1).
    pub fn integrate(
        &mut self,
        depth: &Image<f32>,
        camera: &PinholeCamera,
        pose: &Isometry3<f64>,
    ) -> Result<IntegrationReport> {
        self.integrate_with(depth, camera, pose, true)
    }

    /// [`TsdfVolume::integrate`]; `simd`: the voxel rows with AVX2 where the CPU has it (the
    /// same arithmetic, so the same volume; `false` is for the test that checks this).
    fn integrate_with(
        &mut self,
        depth: &Image<f32>,
        camera: &PinholeCamera,
        pose: &Isometry3<f64>,
        simd: bool,
    ) -> Result<IntegrationReport> {
        let (w, h) = depth.size();
        if (w, h) != (camera.width, camera.height) {
            return Err(StereoTsdfError::SizeMismatch {
                left: (w, h),
                right: (camera.width, camera.height),
            });
        }
        if !pose.translation.vector.iter().all(|x| x.is_finite())
            || !pose.rotation.coords.iter().all(|x| x.is_finite())
        {
            return Err(StereoTsdfError::NonFinite {
                what: "camera pose",
            });
        }
        self.frame += 1;
        let frame = self.frame;
        let s = self.settings.clone();
        let (zmin, zmax) = (s.min_depth, s.max_depth);
        let d = depth.data();
        // per-pixel weight cos θ / D, θ from the depth map's own normal
        self.weights.clear();
        self.weights.resize(w * h, 0.0);
        let cam = *camera;
        let (ifx, ify) = (1.0 / cam.fx as f32, 1.0 / cam.fy as f32);
        let (cxf, cyf) = (cam.cx as f32, cam.cy as f32);
        self.weights
            .par_chunks_mut(w)
            .enumerate()
            .for_each(|(v, row)| {
                for u in 0..w {
                    let z = d[v * w + u];
                    if !(z >= zmin && z <= zmax) {
                        continue;
                    }
                    let at = |uu: usize, vv: usize| {
                        if uu < w && vv < h {
                            d[vv * w + uu]
                        } else {
                            0.0
                        }
                    };
                    let (zl, zr, zu, zd) = (
                        at(u.wrapping_sub(1), v),
                        at(u + 1, v),
                        at(u, v.wrapping_sub(1)),
                        at(u, v + 1),
                    );
                    let ok = |q: f32| q >= zmin && q <= zmax && (q - z).abs() < 0.05 * z + 0.02;
                    // back-projection in f32 (differences of mm over metres: 1e-4 relative)
                    let bp = |du: f32, dv: f32, z: f32| {
                        Vector3::new(
                            (u as f32 + du - cxf) * ifx * z,
                            (v as f32 + dv - cyf) * ify * z,
                            z,
                        )
                    };
                    let p = bp(0.0, 0.0, z);
                    let dx = if ok(zr) {
                        bp(1.0, 0.0, zr) - p
                    } else if ok(zl) {
                        p - bp(-1.0, 0.0, zl)
                    } else {
                        continue;
                    };
                    let dy = if ok(zd) {
                        bp(0.0, 1.0, zd) - p
                    } else if ok(zu) {
                        p - bp(0.0, -1.0, zu)
                    } else {
                        continue;
                    };
                    let n = dx.cross(&dy);
                    let nn2 = n.norm_squared() * p.norm_squared();
                    if !(nn2 > 1e-30) {
                        continue;
                    }
                    let cos = n.dot(&p) / nn2.sqrt();
                    row[u] = measurement_weight(cos, z);
                }
            });
        // allocate the blocks the truncation band passes through
        let vs = s.voxel_size;
        let bs = vs * BLOCK_SIDE as f64;
        let mu = s.truncation;
        let mut report = IntegrationReport::default();
        let stride = if s.allocation_stride == 0 {
            ((cam.fx.min(cam.fy) * bs / (4.0 * s.max_depth as f64)) as usize).max(1)
        } else {
            s.allocation_stride
        };
        let samples = ((2.0 * mu) / (0.25 * bs)).ceil().max(1.0) as usize;
        let rot_wc = pose.rotation.to_rotation_matrix();
        let inv_bs = 1.0 / bs;
        let origin_b = pose.translation.vector * inv_bs;
        // the keys along each sampled row in parallel (duplicates within a row dropped),
        // then their blocks found or allocated serially, in the same order as one serial scan
        let cols = w.div_ceil(stride);
        let per_row = cols * (samples + 1);
        let n_rows = h.div_ceil(stride);
        self.alloc_keys.resize(ALLOC_BAND * per_row, [0; 3]);
        self.alloc_counts.resize(ALLOC_BAND, 0);
        let mut last_key = [i32::MIN; 3];
        let mut recent = [[i32::MIN; 3]; 256];
        for band in (0..n_rows).step_by(ALLOC_BAND) {
            let nb = ALLOC_BAND.min(n_rows - band);
            self.alloc_keys[..nb * per_row]
                .par_chunks_mut(per_row)
                .zip(self.alloc_counts[..nb].par_iter_mut())
                .enumerate()
                .for_each(|(r, (keys, count))| {
                    let v = (band + r) * stride;
                    let mut n = 0;
                    let mut last = [i32::MIN; 3];
                    let mut seen = [[i32::MIN; 3]; 64];
                    for u in (0..w).step_by(stride) {
                        let z = d[v * w + u];
                        if !(z >= zmin && z <= zmax) {
                            continue;
                        }
                        // world ray (per metre of z-depth) in block units
                        let ray = (rot_wc * cam.ray(u as f64, v as f64)) * inv_bs;
                        for k in 0..=samples {
                            let zz = z as f64 - mu + 2.0 * mu * k as f64 / samples as f64;
                            if zz <= 0.0 {
                                continue;
                            }
                            let p = origin_b + ray * zz;
                            let key = [ifloor(p.x), ifloor(p.y), ifloor(p.z)];
                            if key == last {
                                continue;
                            }
                            last = key;
                            let slot =
                                (pack(key).wrapping_mul(0x9E37_79B9_7F4A_7C15) >> 58) as usize;
                            if seen[slot] == key {
                                continue;
                            }
                            seen[slot] = key;
                            keys[n] = key;
                            n += 1;
                        }
                    }
                    *count = n as u32;
                });
            for r in 0..nb {
                let n = self.alloc_counts[r] as usize;
                for &key in &self.alloc_keys[r * per_row..r * per_row + n] {
                    if key == last_key {
                        continue;
                    }
                    last_key = key;
                    let packed = pack(key);
                    // neighbouring rows cross the same blocks: a small direct-mapped cache of
                    // the keys already stamped this frame skips most hash look-ups
                    let slot = (packed.wrapping_mul(0x9E37_79B9_7F4A_7C15) >> 56) as usize;
                    if recent[slot] == key {
                        continue;
                    }
                    recent[slot] = key;
                    let idx = match self.index.get(&packed) {
                        Some(&i) => i as usize,
                        // never allocate more than 1.5x the budget within one frame
                        None if self.blocks.len() >= s.max_blocks + s.max_blocks / 2 => continue,
                        None => {
                            let i = self.blocks.len();
                            self.blocks.push(Block {
                                key,
                                stamp: 0,
                                has_negative: false,
                                voxels: [[1.0, 0.0]; BLOCK_VOXELS],
                            });
                            self.index.insert(packed, i as u32);
                            grow_bounds(&mut self.bounds, key);
                            report.blocks_allocated += 1;
                            i
                        }
                    };
                    let b = &mut self.blocks[idx];
                    if b.stamp != frame {
                        b.stamp = frame;
                        report.blocks_updated += 1;
                    }
                }
            }
        }
        // integrate every touched block in parallel (f32 inner loop)
        let inv = pose.inverse();
        let rot = inv.rotation.to_rotation_matrix();
        let ax = (rot * Vector3::x() * vs).cast::<f32>();
        let ay = (rot * Vector3::y() * vs).cast::<f32>();
        let az = (rot * Vector3::z() * vs).cast::<f32>();
        let ctx = RowContext {
            depth: d,
            weights: &self.weights[..],
            width: w,
            height: h,
            fx: cam.fx as f32,
            fy: cam.fy as f32,
            cx: cam.cx as f32,
            cy: cam.cy as f32,
            mu: mu as f32,
            max_weight: s.max_weight,
            ax: [ax.x, ax.y, ax.z],
        };
        let simd = simd && avx2_available();
        self.blocks
            .par_iter_mut()
            .filter(|b| b.stamp == frame)
            .for_each(|b| {
                let origin = Point3::new(
                    (b.key[0] * BLOCK_SIDE as i32) as f64 + 0.5,
                    (b.key[1] * BLOCK_SIDE as i32) as f64 + 0.5,
                    (b.key[2] * BLOCK_SIDE as i32) as f64 + 0.5,
                ) * vs;
                let c0 = (inv * origin).coords.cast::<f32>();
                for k in 0..BLOCK_SIDE {
                    for j in 0..BLOCK_SIDE {
                        let row0 = c0 + az * k as f32 + ay * j as f32;
                        let base = (k * BLOCK_SIDE + j) * BLOCK_SIDE;
                        let row: &mut [[f32; 2]; BLOCK_SIDE] = (&mut b.voxels
                            [base..base + BLOCK_SIDE])
                            .try_into()
                            .expect("a row of a block");
                        #[cfg(target_arch = "x86_64")]
                        if simd {
                            // SAFETY: AVX2 is available (checked by `avx2_available`).
                            unsafe { ctx.integrate_row_avx2([row0.x, row0.y, row0.z], row) };
                            continue;
                        }
                        ctx.integrate_row([row0.x, row0.y, row0.z], row);
                    }
                }
                b.has_negative = b
                    .voxels
                    .iter()
                    .fold(false, |acc, &[f, w]| acc | ((f < 0.0) & (w > 0.0)));
            });
        // bounded memory: evict the blocks farthest from the camera
        if self.blocks.len() > s.max_blocks {
            let c = pose.translation.vector;
            self.evict_scratch.clear();
            for (i, b) in self.blocks.iter().enumerate() {
                let bc = (Vector3::new(b.key[0] as f64, b.key[1] as f64, b.key[2] as f64)
                    + Vector3::repeat(0.5))
                    * bs;
                self.evict_scratch
                    .push(((bc - c).norm_squared() as f32, i as u32));
            }
            let excess = self.blocks.len() - s.max_blocks;
            self.evict_scratch
                .select_nth_unstable_by(excess - 1, |a, b| b.0.total_cmp(&a.0));
            let mut doomed: Vec<u32> = self.evict_scratch[..excess].iter().map(|x| x.1).collect();
            doomed.sort_unstable_by(|a, b| b.cmp(a));
            for i in doomed {
                self.remove_block(i as usize);
            }
            report.blocks_evicted = excess;
            self.recompute_bounds();
        }
        if report.blocks_allocated > 0 || report.blocks_evicted > 0 {
            self.rebuild_dense();
        }
        report.blocks_total = self.blocks.len();
        Ok(report)
    }

    /// Ray casts the zero crossing (step 4 of Sec. 4.1) into `out` for `camera` at `pose`.
    pub fn raycast(
        &self,
        camera: &PinholeCamera,
        pose: &Isometry3<f64>,
        out: &mut SurfacePrediction,
    ) {
        self.raycast_with(camera, pose, out, true)
    }

    /// Fills `table` with the vector ray cast's block entries (see
    /// [`cast_avx2::CastContext::table`]); `None` (scalar cast) without a dense index, when
    /// the box needs more than [`DENSE_MAX_CELLS`] entries at power-of-two sides, or when the
    /// block storage is too large for 32-bit gather offsets.
    #[cfg(target_arch = "x86_64")]
    fn cast_table(&self, table: &mut Vec<i32>) -> Option<([i32; 3], [u32; 3])> {
        let (lo, hi) = self.bounds?;
        let bits = [0, 1, 2].map(|k| {
            ((hi[k] as i64 - lo[k] as i64 + 1) as u64)
                .next_power_of_two()
                .trailing_zeros()
        });
        if bits.iter().sum::<u32>() > DENSE_MAX_CELLS.trailing_zeros() {
            return None;
        }
        let stride = std::mem::size_of::<Block>() / 4;
        let first = std::mem::offset_of!(Block, voxels) / 4;
        if (self.blocks.len() * stride + first + 2 * BLOCK_VOXELS) >= (1 << 30) {
            return None;
        }
        table.clear();
        table.resize(1 << bits.iter().sum::<u32>(), -1);
        for (i, b) in self.blocks.iter().enumerate() {
            let [x, y, z] = [0, 1, 2].map(|k| (b.key[k] - lo[k]) as usize);
            let e = ((i * stride + first) as i32) << 1 | b.has_negative as i32;
            table[(z << (bits[0] + bits[1])) | (y << bits[0]) | x] = e;
        }
        Some((lo, bits))
    }

    /// [`TsdfVolume::raycast`]; `simd`: eight rays at a time with AVX2 where the CPU has it
    /// (`false` is for the test that compares both).
    fn raycast_with(
        &self,
        camera: &PinholeCamera,
        pose: &Isometry3<f64>,
        out: &mut SurfacePrediction,
        simd: bool,
    ) {
        let (w, h) = (camera.width, camera.height);
        out.camera = *camera;
        out.pose = *pose;
        // (the rows are cleared to NaN in parallel below)
        out.vertices.resize(w * h, [f32::NAN; 3]);
        out.normals.resize(w * h, [f32::NAN; 3]);
        if self.blocks.is_empty() {
            out.vertices.fill([f32::NAN; 3]);
            out.normals.fill([f32::NAN; 3]);
            return;
        }
        let vs = self.settings.voxel_size;
        let mu = self.settings.truncation;
        let bs = vs * BLOCK_SIDE as f64;
        let o = pose.translation.vector;
        let (near, far) = (
            self.settings.min_depth as f64,
            self.settings.max_depth as f64 * 1.5,
        );
        // the ray parameter range of the blocks holding a surface, per tile of pixels
        // (InfiniTAM's range image): a ray starts at its tile's nearest surface block, so no
        // time goes into the empty space in front of it
        let (tw, th) = (w.div_ceil(RANGE_TILE), h.div_ceil(RANGE_TILE));
        let empty = [f32::INFINITY, f32::NEG_INFINITY];
        out.range.clear();
        out.range.resize(tw * th, empty);
        out.range_half.clear();
        out.range_half.resize(tw * th, empty);
        let inv = pose.inverse();
        // the smallest z-component of a unit pixel ray is at an image corner; rays sample
        // only t >= near, so z >= near · that
        let (wl, hl) = (w as f64 - 1.0, h as f64 - 1.0);
        let dz_min = [(0.0, 0.0), (wl, 0.0), (0.0, hl), (wl, hl)]
            .map(|(u, v)| 1.0 / camera.ray(u, v).norm())
            .into_iter()
            .fold(1.0, f64::min);
        let z_clip = 0.99 * near * dz_min;
        let half_diagonal = 0.5 * 3f64.sqrt() * bs;
        let splat = |blocks: &[Block], range: &mut [[f32; 2]]| {
            for b in blocks.iter().filter(|b| b.has_negative) {
                let lo = Vector3::new(b.key[0] as f64, b.key[1] as f64, b.key[2] as f64) * bs;
                let closest = Vector3::new(
                    o.x.clamp(lo.x, lo.x + bs),
                    o.y.clamp(lo.y, lo.y + bs),
                    o.z.clamp(lo.z, lo.z + bs),
                );
                let t_lo = (closest - o).norm();
                if t_lo > far {
                    continue;
                }
                // no ray samples in front of z_clip: a block wholly behind it is never met (the
                // ground under and behind the robot), one crossing it may be met anywhere
                let centre = inv * Point3::from(lo + Vector3::repeat(0.5 * bs));
                if centre.z + half_diagonal < z_clip {
                    continue;
                }
                let (mut t_hi, mut all_ahead, mut any_ahead) = (0.0f64, true, false);
                let (mut u0, mut u1, mut v0, mut v1) = (f64::MAX, f64::MIN, f64::MAX, f64::MIN);
                for c in 0..8 {
                    let corner = lo
                        + Vector3::new(
                            (c & 1) as f64 * bs,
                            ((c >> 1) & 1) as f64 * bs,
                            ((c >> 2) & 1) as f64 * bs,
                        );
                    t_hi = t_hi.max((corner - o).norm());
                    let pc = inv * Point3::from(corner);
                    if pc.z >= z_clip {
                        any_ahead = true;
                        let (u, v) = (
                            camera.fx * pc.x / pc.z + camera.cx,
                            camera.fy * pc.y / pc.z + camera.cy,
                        );
                        u0 = u0.min(u);
                        u1 = u1.max(u);
                        v0 = v0.min(v);
                        v1 = v1.max(v);
                    } else {
                        all_ahead = false;
                    }
                }
                if t_hi < near || !any_ahead {
                    continue;
                }
                let (tx0, tx1, ty0, ty1) = if all_ahead {
                    if u1 < -1.0 || v1 < -1.0 || u0 > w as f64 || v0 > h as f64 {
                        continue;
                    }
                    let tile = |x: f64, n: usize| ((x.max(0.0) as usize).min(n - 1)) / RANGE_TILE;
                    (
                        tile(u0 - 1.0, w),
                        tile(u1 + 1.0, w),
                        tile(v0 - 1.0, h),
                        tile(v1 + 1.0, h),
                    )
                } else {
                    (0, tw - 1, 0, th - 1)
                };
                let (a, z) = ((t_lo - vs) as f32, (t_hi + vs) as f32);
                for ty in ty0..=ty1 {
                    for r in &mut range[ty * tw + tx0..=ty * tw + tx1] {
                        r[0] = r[0].min(a);
                        r[1] = r[1].max(z);
                    }
                }
            }
        };
        // the blocks in two halves in parallel, then the two images merged (min and max do
        // not depend on the order)
        let mid = self.blocks.len() / 2;
        let (ra, rb) = (&mut out.range, &mut out.range_half);
        rayon::join(
            || splat(&self.blocks[..mid], ra),
            || splat(&self.blocks[mid..], rb),
        );
        for (a, b) in out.range.iter_mut().zip(&out.range_half) {
            a[0] = a[0].min(b[0]);
            a[1] = a[1].max(b[1]);
        }
        let range = &out.range[..];
        let lim = MarchLimits {
            vs,
            mu,
            bs,
            stop_at_back_face: true,
        };
        // the ray of pixel (u, v), if its tile holds a surface block in range
        let ray_of = |u: usize, v: usize| {
            let [r0, r1] = range[(v / RANGE_TILE) * tw + u / RANGE_TILE];
            let (t0, t1) = ((r0 as f64).max(near), (r1 as f64).min(far));
            if !(t0 < t1) {
                return None;
            }
            let dir = (pose.rotation * camera.ray(u as f64, v as f64)).normalize();
            Some(RayMarch::new(o, dir, t0, t1, near, vs))
        };
        #[cfg(target_arch = "x86_64")]
        if simd
            && crate::cpu::avx2_fma_available()
            && let Some((lo, bits)) = self.cast_table(&mut out.table)
        {
            let rot = pose.rotation.to_rotation_matrix();
            let m = rot.matrix();
            let ctx = cast_avx2::CastContext {
                table: &out.table,
                lo,
                bits,
                base: self.blocks.as_ptr() as *const f32,
                range,
                tw,
                width: w,
                o: [o.x as f32, o.y as f32, o.z as f32],
                rot: [0, 1, 2].map(|c| [0, 1, 2].map(|r| m[(r, c)] as f32)),
                cx: camera.cx as f32,
                cy: camera.cy as f32,
                inv_fx: (1.0 / camera.fx) as f32,
                inv_fy: (1.0 / camera.fy) as f32,
                vs: vs as f32,
                mu: mu as f32,
                near: near as f32,
                far: far as f32,
            };
            out.vertices
                .par_chunks_mut(w)
                .zip(out.normals.par_chunks_mut(w))
                .enumerate()
                .for_each(|(v, (vrow, nrow))| {
                    // (cast_row writes every pixel)
                    let mut rd = Reader::new(self);
                    let mut scalar = |u: usize| {
                        let mut ray = ray_of(u, v)?;
                        loop {
                            if let Some(hit) = ray.step(&mut rd, &lim) {
                                return hit.map(|(p, n)| {
                                    (
                                        [p.x as f32, p.y as f32, p.z as f32],
                                        [n.x as f32, n.y as f32, n.z as f32],
                                    )
                                });
                            }
                        }
                    };
                    // SAFETY: AVX2 and FMA detected; the context describes this volume
                    unsafe { cast_avx2::cast_row(&ctx, v, vrow, nrow, &mut scalar) };
                });
            return;
        }
        let _ = simd;
        out.vertices
            .par_chunks_mut(w)
            .zip(out.normals.par_chunks_mut(w))
            .enumerate()
            .for_each(|(v, (vrow, nrow))| {
                vrow.fill([f32::NAN; 3]);
                nrow.fill([f32::NAN; 3]);
                let ray_of = |u: usize| ray_of(u, v);
                // two rays in flight, stepped alternately (each with its own caches); a
                // finished one is replaced by the next pixel's
                let mut rd: [Reader<'_>; RAYS_IN_FLIGHT] =
                    std::array::from_fn(|_| Reader::new(self));
                let mut slots: [Option<(usize, RayMarch)>; RAYS_IN_FLIGHT] =
                    std::array::from_fn(|_| None);
                let mut next = 0;
                loop {
                    for slot in slots.iter_mut() {
                        while slot.is_none() && next < w {
                            *slot = ray_of(next).map(|r| (next, r));
                            next += 1;
                        }
                    }
                    if slots.iter().all(Option::is_none) {
                        break;
                    }
                    for (slot, rd) in slots.iter_mut().zip(rd.iter_mut()) {
                        let Some((u, ray)) = slot else {
                            continue;
                        };
                        if let Some(hit) = ray.step(rd, &lim) {
                            if let Some((p, n)) = hit {
                                vrow[*u] = [p.x as f32, p.y as f32, p.z as f32];
                                nrow[*u] = [n.x as f32, n.y as f32, n.z as f32];
                            }
                            *slot = None;
                        }
                    }
                }
            });
    }

    /// Height, upward normal and confidence (the fused weight W) of the reconstructed ground at
    /// world `(x, y)`: the first + → − zero crossing of F going down from the top of the
    /// volume.
    pub fn height_at(&self, x: f64, y: f64) -> Option<(f64, Vector3<f64>, f64)> {
        let mut rd = Reader::new(self);
        self.height_with(&mut rd, x, y)
    }

    /// Height and fused weight at world `(x, y)` like [`height_at`](Self::height_at), without
    /// the normal: one column search instead of five (for maps and logs sampled on a grid).
    pub fn height_and_weight_at(&self, x: f64, y: f64) -> Option<(f64, f64)> {
        if !x.is_finite() || !y.is_finite() {
            return None;
        }
        let mut rd = Reader::new(self);
        self.surface_height(&mut rd, x, y)
    }

    fn height_with(&self, rd: &mut Reader<'_>, x: f64, y: f64) -> Option<(f64, Vector3<f64>, f64)> {
        if !x.is_finite() || !y.is_finite() {
            return None;
        }
        let vs = self.settings.voxel_size;
        let (z, wgt) = self.surface_height(rd, x, y)?;
        // the normal of the height field from the neighbouring heights (2 voxels away), more
        // robust on a noisy surface than the TSDF gradient
        let e = 2.0 * vs;
        let mut hz = |dx: f64, dy: f64| self.surface_height(rd, x + dx, y + dy).map(|c| c.0);
        let gx = match (hz(e, 0.0), hz(-e, 0.0)) {
            (Some(a), Some(b)) => (a - b) / (2.0 * e),
            (Some(a), None) => (a - z) / e,
            (None, Some(b)) => (z - b) / e,
            _ => 0.0,
        };
        let gy = match (hz(0.0, e), hz(0.0, -e)) {
            (Some(a), Some(b)) => (a - b) / (2.0 * e),
            (Some(a), None) => (a - z) / e,
            (None, Some(b)) => (z - b) / e,
            _ => 0.0,
        };
        Some((z, Vector3::new(-gx, -gy, 1.0).normalize(), wgt))
    }

    /// Height and weight of the first + → − crossing going down at `(x, y)`: the trilinear
    /// zero crossing, or where a trilinear corner is unobserved, the column of voxel centres.
    fn surface_height(&self, rd: &mut Reader<'_>, x: f64, y: f64) -> Option<(f64, f64)> {
        let (lo, hi) = self.bounds()?;
        if !(x >= lo.x && x <= hi.x && y >= lo.y && y <= hi.y) {
            return None;
        }
        let vs = self.settings.voxel_size;
        let mu = self.settings.truncation;
        let bs = vs * BLOCK_SIDE as f64;
        let o = Vector3::new(x, y, hi.z);
        let dir = -Vector3::z();
        if let Some((p, _)) = march(rd, &o, &dir, 0.0, hi.z - lo.z, 0.0, vs, mu, bs, false)
            && let Some((_, wgt)) = rd.trilinear(&p)
        {
            return Some((p.z, wgt as f64));
        }
        column_crossing(rd, x, y, lo.z, hi.z, vs)
    }

    /// Highest reconstructed point under a foot rectangle centred at world `center = (x, y)`,
    /// rotated by `yaw`, with half sizes `half_extents = (along, across)` (m); sampled every
    /// voxel. `None` where nothing under it is reconstructed.
    pub fn max_height_under(
        &self,
        center: [f64; 2],
        yaw: f64,
        half_extents: [f64; 2],
    ) -> Option<FootprintHeight> {
        let vs = self.settings.voxel_size;
        // a foot, not a field: at most 10 m a side (and finite)
        if !(half_extents[0] >= 0.0
            && half_extents[1] >= 0.0
            && half_extents[0] <= 10.0
            && half_extents[1] <= 10.0
            && yaw.is_finite())
        {
            return None;
        }
        let n0 = (2.0 * half_extents[0] / vs).ceil() as usize + 1;
        let n1 = (2.0 * half_extents[1] / vs).ceil() as usize + 1;
        let (c, s) = (yaw.cos(), yaw.sin());
        let mut rd = Reader::new(self);
        let (mut max_h, mut hits, mut conf) = (f64::NEG_INFINITY, 0usize, 0.0);
        for i in 0..n0 {
            let a = -half_extents[0] + 2.0 * half_extents[0] * i as f64 / (n0 - 1).max(1) as f64;
            for j in 0..n1 {
                let b =
                    -half_extents[1] + 2.0 * half_extents[1] * j as f64 / (n1 - 1).max(1) as f64;
                let x = center[0] + c * a - s * b;
                let y = center[1] + s * a + c * b;
                if let Some((z, _, wgt)) = self.height_with(&mut rd, x, y) {
                    max_h = max_h.max(z);
                    hits += 1;
                    conf += wgt;
                }
            }
        }
        (hits > 0).then(|| FootprintHeight {
            max_height: max_h,
            coverage: hits as f64 / (n0 * n1) as f64,
            mean_confidence: conf / hits as f64,
        })
    }
}

/// Bilinear depth at `(u, v)` when the four neighbours are valid and within 2 % of each other
/// (no interpolation across depth discontinuities).
#[inline]
fn bilinear_depth(d: &[f32], w: usize, h: usize, u: f32, v: f32) -> Option<f32> {
    let (u0, v0) = (u as usize, v as usize); // u, v >= 0
    let (u1, v1) = ((u0 + 1).min(w - 1), (v0 + 1).min(h - 1));
    let (a, b, c, e) = (
        d[v0 * w + u0],
        d[v0 * w + u1],
        d[v1 * w + u0],
        d[v1 * w + u1],
    );
    let lo = fmin(fmin(a, b), fmin(c, e));
    let hi = fmax(fmax(a, b), fmax(c, e));
    if !(lo > 0.0) || hi - lo > 0.02 * lo {
        return None;
    }
    let (fu, fv) = (u - u0 as f32, v - v0 as f32);
    Some((a * (1.0 - fu) + b * fu) * (1.0 - fv) + (c * (1.0 - fu) + e * fu) * fv)
}

/// What the integration of one row of 8 voxels reads: the frame, its per-pixel weights, the
/// intrinsics, μ, the weight cap and the camera-frame step `ax` between voxels of a row.
struct RowContext<'a> {
    depth: &'a [f32],
    weights: &'a [f32],
    width: usize,
    height: usize,
    fx: f32,
    fy: f32,
    cx: f32,
    cy: f32,
    mu: f32,
    max_weight: f32,
    ax: [f32; 3],
}

impl RowContext<'_> {
    /// Integrates the row of 8 voxels whose first centre is `row0` (camera frame).
    #[inline]
    fn integrate_row(&self, row0: [f32; 3], row: &mut [[f32; 2]; BLOCK_SIDE]) {
        let (d, weights, w, h) = (self.depth, self.weights, self.width, self.height);
        let (wmax, hmax) = ((w - 1) as f32, (h - 1) as f32);
        let (mu32, max_w, ax) = (self.mu, self.max_weight, self.ax);
        // project the row of 8 voxels first (straight-line code the compiler vectorises),
        // then update the ones that land in the image
        let (mut us, mut vs_, mut zs) = ([0f32; 8], [0f32; 8], [0f32; 8]);
        let mut inside = [false; 8];
        for i in 0..BLOCK_SIDE {
            let x = row0[0] + ax[0] * i as f32;
            let y = row0[1] + ax[1] * i as f32;
            let z = row0[2] + ax[2] * i as f32;
            let iz = 1.0 / z;
            let uf = self.fx * x * iz + self.cx;
            let vf = self.fy * y * iz + self.cy;
            inside[i] = (z > 1e-4) & (uf >= 0.0) & (vf >= 0.0) & (uf <= wmax) & (vf <= hmax);
            (us[i], vs_[i], zs[i]) = (uf, vf, z);
        }
        for i in 0..BLOCK_SIDE {
            if !inside[i] {
                continue;
            }
            let (uf, vf) = (us[i], vs_[i]);
            let pix = (vf + 0.5) as usize * w + (uf + 0.5) as usize;
            let wd = weights[pix];
            if wd <= 0.0 {
                continue;
            }
            // η = D(x) − λ⁻¹‖t − p‖; with x the (sub-pixel) projection of p, λ⁻¹‖t − p‖ is
            // the z-depth of p in the camera. The bilinear D is within 2 % of the nearest
            // pixel's (or is that pixel's), so far from the band the nearest one decides: no
            // update more than μ behind, Ψ = 1 more than μ in front
            let dn = d[pix];
            let eta_n = dn - zs[i];
            let slack = 0.0201 * dn; // 2 % and a margin for rounding
            if eta_n + slack < -mu32 {
                continue;
            }
            let f_new = if eta_n - slack >= mu32 {
                1.0
            } else {
                let dm = bilinear_depth(d, w, h, uf, vf).unwrap_or(dn);
                let Some(f_new) = psi(dm - zs[i], mu32) else {
                    continue;
                };
                f_new
            };
            let [f, wt] = row[i];
            let (f, wt) = fuse(f, wt, f_new, wd, max_w);
            row[i] = [f, wt];
        }
    }

    /// [`RowContext::integrate_row`] with AVX2, all 8 voxels at once and without branches:
    /// the same IEEE operations in the same order (no FMA; `minps`/`maxps` are
    /// [`fmin`]/[`fmax`]), masked gathers of the weight, depth and bilinear corners, and a
    /// blend of the updated voxels, so the same values.
    ///
    /// # Safety
    /// The CPU must support AVX2.
    #[cfg(target_arch = "x86_64")]
    #[target_feature(enable = "avx2")]
    unsafe fn integrate_row_avx2(&self, row0: [f32; 3], row: &mut [[f32; 2]; BLOCK_SIDE]) {
        use std::arch::x86_64::*;
        let (w, h) = (self.width, self.height);
        debug_assert!(self.depth.len() >= w * h && self.weights.len() >= w * h);
        debug_assert!(w * h < i32::MAX as usize);
        let ps = _mm256_set1_ps;
        let lane = _mm256_setr_ps(0.0, 1.0, 2.0, 3.0, 4.0, 5.0, 6.0, 7.0);
        let x = _mm256_add_ps(ps(row0[0]), _mm256_mul_ps(ps(self.ax[0]), lane));
        let y = _mm256_add_ps(ps(row0[1]), _mm256_mul_ps(ps(self.ax[1]), lane));
        let z = _mm256_add_ps(ps(row0[2]), _mm256_mul_ps(ps(self.ax[2]), lane));
        let iz = _mm256_div_ps(ps(1.0), z);
        let uf = _mm256_add_ps(
            _mm256_mul_ps(_mm256_mul_ps(ps(self.fx), x), iz),
            ps(self.cx),
        );
        let vf = _mm256_add_ps(
            _mm256_mul_ps(_mm256_mul_ps(ps(self.fy), y), iz),
            ps(self.cy),
        );
        let zero = _mm256_setzero_ps();
        let inside = _mm256_and_ps(
            _mm256_and_ps(
                _mm256_cmp_ps::<_CMP_GT_OQ>(z, ps(1e-4)),
                _mm256_cmp_ps::<_CMP_GE_OQ>(uf, zero),
            ),
            _mm256_and_ps(
                _mm256_and_ps(
                    _mm256_cmp_ps::<_CMP_GE_OQ>(vf, zero),
                    _mm256_cmp_ps::<_CMP_LE_OQ>(uf, ps((w - 1) as f32)),
                ),
                _mm256_cmp_ps::<_CMP_LE_OQ>(vf, ps((h - 1) as f32)),
            ),
        );
        if _mm256_movemask_ps(inside) == 0 {
            return;
        }
        let wi = _mm256_set1_epi32(w as i32);
        // nearest pixel (u, v in [0, w - 1] x [0, h - 1] where inside)
        let pu = _mm256_cvttps_epi32(_mm256_add_ps(uf, ps(0.5)));
        let pv = _mm256_cvttps_epi32(_mm256_add_ps(vf, ps(0.5)));
        let pix = _mm256_add_epi32(_mm256_mullo_epi32(pv, wi), pu);
        let dp = self.depth.as_ptr();
        // SAFETY (all gathers): a lane is read only where its mask is set, and every masked
        // lane's index is a pixel inside the w x h image (inside: 0 <= u <= w - 1,
        // 0 <= v <= h - 1; the bilinear corners are clamped to the image)
        let wd = unsafe { _mm256_mask_i32gather_ps::<4>(zero, self.weights.as_ptr(), pix, inside) };
        // !(wd <= 0)
        let m1 = _mm256_and_ps(inside, _mm256_cmp_ps::<_CMP_NLE_UQ>(wd, zero));
        let dn = unsafe { _mm256_mask_i32gather_ps::<4>(zero, dp, pix, m1) };
        let eta_n = _mm256_sub_ps(dn, z);
        let slack = _mm256_mul_ps(ps(0.0201), dn);
        let mu = ps(self.mu);
        let neg_mu = ps(-self.mu);
        let behind = _mm256_cmp_ps::<_CMP_LT_OQ>(_mm256_add_ps(eta_n, slack), neg_mu);
        let m2 = _mm256_andnot_ps(behind, m1);
        let in_front = _mm256_cmp_ps::<_CMP_GE_OQ>(_mm256_sub_ps(eta_n, slack), mu);
        let need = _mm256_andnot_ps(in_front, m2);
        let mut f_new = ps(1.0);
        let mut update = _mm256_and_ps(m2, in_front);
        if _mm256_movemask_ps(need) != 0 {
            // bilinear depth (`bilinear_depth`), the nearest pixel's where it declines
            let u0 = _mm256_cvttps_epi32(uf);
            let v0 = _mm256_cvttps_epi32(vf);
            let one_i = _mm256_set1_epi32(1);
            let u1 = _mm256_min_epi32(_mm256_add_epi32(u0, one_i), _mm256_set1_epi32(w as i32 - 1));
            let v1 = _mm256_min_epi32(_mm256_add_epi32(v0, one_i), _mm256_set1_epi32(h as i32 - 1));
            let r0 = _mm256_mullo_epi32(v0, wi);
            let r1 = _mm256_mullo_epi32(v1, wi);
            let (a, b, c, e) = unsafe {
                (
                    _mm256_mask_i32gather_ps::<4>(zero, dp, _mm256_add_epi32(r0, u0), need),
                    _mm256_mask_i32gather_ps::<4>(zero, dp, _mm256_add_epi32(r0, u1), need),
                    _mm256_mask_i32gather_ps::<4>(zero, dp, _mm256_add_epi32(r1, u0), need),
                    _mm256_mask_i32gather_ps::<4>(zero, dp, _mm256_add_epi32(r1, u1), need),
                )
            };
            let lo = _mm256_min_ps(_mm256_min_ps(a, b), _mm256_min_ps(c, e));
            let hi = _mm256_max_ps(_mm256_max_ps(a, b), _mm256_max_ps(c, e));
            // lo > 0 && !(hi - lo > 0.02 lo)
            let valid = _mm256_and_ps(
                _mm256_cmp_ps::<_CMP_GT_OQ>(lo, zero),
                _mm256_cmp_ps::<_CMP_NGT_UQ>(_mm256_sub_ps(hi, lo), _mm256_mul_ps(ps(0.02), lo)),
            );
            let fu = _mm256_sub_ps(uf, _mm256_cvtepi32_ps(u0));
            let fv = _mm256_sub_ps(vf, _mm256_cvtepi32_ps(v0));
            let one = ps(1.0);
            let (gu, gv) = (_mm256_sub_ps(one, fu), _mm256_sub_ps(one, fv));
            let top = _mm256_add_ps(_mm256_mul_ps(a, gu), _mm256_mul_ps(b, fu));
            let bottom = _mm256_add_ps(_mm256_mul_ps(c, gu), _mm256_mul_ps(e, fu));
            let bil = _mm256_add_ps(_mm256_mul_ps(top, gv), _mm256_mul_ps(bottom, fv));
            let dm = _mm256_blendv_ps(dn, bil, valid);
            // Ψ: η ≥ −μ, min(η/μ, 1)
            let eta = _mm256_sub_ps(dm, z);
            let ok = _mm256_cmp_ps::<_CMP_GE_OQ>(eta, neg_mu);
            let psi = _mm256_min_ps(_mm256_div_ps(eta, mu), one);
            f_new = _mm256_blendv_ps(psi, f_new, in_front);
            update = _mm256_or_ps(update, _mm256_and_ps(need, ok));
        }
        if _mm256_movemask_ps(update) == 0 {
            return;
        }
        // the row's (F, W) pairs, de-interleaved into natural lane order
        let p = row.as_mut_ptr() as *mut f32;
        // SAFETY: `row` is 8 pairs of f32: 64 bytes, two unaligned 32-byte loads and stores
        let (v0, v1) = unsafe { (_mm256_loadu_ps(p), _mm256_loadu_ps(p.add(8))) };
        // lanes [0 1 4 5 | 2 3 6 7] after the shuffle; the permutation is its own inverse
        let order = _mm256_setr_epi32(0, 1, 4, 5, 2, 3, 6, 7);
        let f = _mm256_permutevar8x32_ps(_mm256_shuffle_ps::<0b10_00_10_00>(v0, v1), order);
        let wt = _mm256_permutevar8x32_ps(_mm256_shuffle_ps::<0b11_01_11_01>(v0, v1), order);
        // `fuse`
        let ws = _mm256_add_ps(wt, wd);
        let f_fused = _mm256_div_ps(
            _mm256_add_ps(_mm256_mul_ps(wt, f), _mm256_mul_ps(wd, f_new)),
            ws,
        );
        let w_fused = _mm256_min_ps(ws, ps(self.max_weight));
        let f = _mm256_permutevar8x32_ps(_mm256_blendv_ps(f, f_fused, update), order);
        let wt = _mm256_permutevar8x32_ps(_mm256_blendv_ps(wt, w_fused, update), order);
        unsafe {
            _mm256_storeu_ps(p, _mm256_unpacklo_ps(f, wt));
            _mm256_storeu_ps(p.add(8), _mm256_unpackhi_ps(f, wt));
        }
    }
}

/// First observed + → − crossing going down the column of voxel centres at `(x, y)`, linearly
/// interpolated; returns the height and the weight there.
fn column_crossing(
    rd: &mut Reader<'_>,
    x: f64,
    y: f64,
    z_lo: f64,
    z_hi: f64,
    vs: f64,
) -> Option<(f64, f64)> {
    let (gx, gy) = (ifloor(x / vs), ifloor(y / vs));
    let (k_lo, k_hi) = (ifloor(z_lo / vs), ifloor(z_hi / vs));
    let mut above: Option<(i32, f32, f32)> = None;
    for k in (k_lo..=k_hi).rev() {
        let (f, w) = rd.voxel([gx, gy, k]);
        if w <= 0.0 {
            above = None;
            continue;
        }
        if f < 0.0 {
            if let Some((ka, fa, wa)) = above {
                let za = (ka as f64 + 0.5) * vs;
                let z = za - vs * fa as f64 / (fa as f64 - f as f64);
                return Some((z, 0.5 * (wa + w) as f64));
            }
        } else {
            above = Some((k, f, w));
        }
    }
    None
}

/// `floor(x)` as an integer without a libm call (x86-64 baseline has no `roundsd`) nor a
/// branch: truncation of `x + 2²⁰`, exact for |x| < 2²⁰ voxels (10 km at 1 cm) up to the
/// rounding of the sum (points within 2⁻³² of a voxel face may land on either side).
/// The truncation is one `cvttsd2si` on x86-64 (the saturating `as i32` adds a NaN and
/// range clamp to every call, on the ray march's critical path); the two differ only outside
/// that range (there `cvttsd2si` gives `i32::MIN`), where neither is a floor.
#[inline(always)]
fn ifloor(x: f64) -> i32 {
    const OFFSET: f64 = (1 << 20) as f64;
    #[cfg(target_arch = "x86_64")]
    let t = {
        use std::arch::x86_64::{_mm_cvttsd_si32, _mm_set_sd};
        // SAFETY: SSE2 is part of the x86-64 baseline.
        unsafe { _mm_cvttsd_si32(_mm_set_sd(x + OFFSET)) }
    };
    #[cfg(not(target_arch = "x86_64"))]
    let t = (x + OFFSET) as i32;
    t.wrapping_sub(1 << 20)
}

type Bounds = Option<([i32; 3], [i32; 3])>;

fn grow_bounds(bounds: &mut Bounds, k: [i32; 3]) {
    *bounds = Some(match *bounds {
        None => (k, k),
        Some((lo, hi)) => (
            [lo[0].min(k[0]), lo[1].min(k[1]), lo[2].min(k[2])],
            [hi[0].max(k[0]), hi[1].max(k[1]), hi[2].max(k[2])],
        ),
    });
}

/// Outcome of refining a negative voxel sample into a zero crossing.
enum Refine {
    /// The crossing, at this ray parameter.
    Hit(f64),
    /// The trilinear F is still positive here (the crossing is just ahead).
    Positive,
    /// No observed + → − crossing within reach behind this sample.
    Miss,
}

/// From a sample at `t` whose voxel is negative, finds the + → − crossing of the trilinear
/// F: between `prev` (the last positive sample) and `t` when it is close, else by walking
/// back in half-voxel steps (at most to `prev`, or μ + one voxel behind, never before `t_lo`).
#[allow(clippy::too_many_arguments)]
#[inline]
fn refine(
    rd: &mut Reader<'_>,
    o: &Vector3<f64>,
    dir: &Vector3<f64>,
    t: f64,
    prev: Option<f64>,
    t_lo: f64,
    vs: f64,
    mu: f64,
) -> Refine {
    let h = 0.5 * vs;
    let Some(fb) = rd.tsdf_at(&(o + dir * t)) else {
        return Refine::Miss;
    };
    if fb >= 0.0 {
        return Refine::Positive;
    }
    if let Some(tp) = prev
        && t - tp <= 2.0 * vs
        && let Some(fa) = rd.tsdf_at(&(o + dir * tp))
        && fa > 0.0
    {
        return Refine::Hit(tp + (t - tp) * fa as f64 / (fa as f64 - fb as f64));
    }
    let t_min = prev.map_or(t - mu - vs, |tp| tp - h).max(t_lo);
    let (mut tn, mut fneg) = (t, fb);
    loop {
        let ta = tn - h;
        if ta < t_min {
            return Refine::Miss;
        }
        match rd.tsdf_at(&(o + dir * ta)) {
            None => return Refine::Miss,
            Some(fa) if fa > 0.0 => {
                return Refine::Hit(ta + h * fa as f64 / (fa as f64 - fneg as f64));
            }
            Some(fa) => (tn, fneg) = (ta, fa),
        }
    }
}

/// Marches `o + t dir` over `[t0, t1]` to the first + → − crossing of F (looking back for
/// its positive side at most to `t_lo`); returns the
/// interpolated point and the normal (the TSDF gradient, evaluated at the hit only).
///
/// Blocks that are not allocated, or hold no negative voxel (so no crossing inside them), are
/// crossed in one jump to their exit; in observed free space the step is 0.8 F μ (F is at
/// most the distance to the surface over μ), half a voxel near it; trilinear samples are
/// taken only once a negative voxel is met.
#[allow(clippy::too_many_arguments)]
#[inline]
fn march(
    rd: &mut Reader<'_>,
    o: &Vector3<f64>,
    dir: &Vector3<f64>,
    t0: f64,
    t1: f64,
    t_lo: f64,
    vs: f64,
    mu: f64,
    bs: f64,
    stop_at_back_face: bool,
) -> Option<(Vector3<f64>, Vector3<f64>)> {
    let lim = MarchLimits {
        vs,
        mu,
        bs,
        stop_at_back_face,
    };
    let mut ray = RayMarch::new(*o, *dir, t0, t1, t_lo, vs);
    loop {
        if let Some(hit) = ray.step(rd, &lim) {
            return hit;
        }
    }
}

/// The constants of a march: voxel size, truncation μ, block side, whether a back face
/// ends the ray.
struct MarchLimits {
    vs: f64,
    mu: f64,
    bs: f64,
    stop_at_back_face: bool,
}

/// The state of one [`march`] between two of its steps, so that the ray cast can advance two
/// rays alternately: each step is a chain of dependent loads, and two independent chains
/// overlap in the CPU where one stalls on its own.
struct RayMarch {
    o: Vector3<f64>,
    dir: Vector3<f64>,
    inv_dir: Vector3<f64>,
    inv_vs: f64,
    t: f64,
    t1: f64,
    t_lo: f64,
    /// The last positive voxel sample.
    prev: Option<f64>,
    /// Whether the ray is in front of a surface (came through observed positive space)
    /// rather than in unknown space.
    in_front: bool,
}

impl RayMarch {
    #[inline]
    fn new(o: Vector3<f64>, dir: Vector3<f64>, t0: f64, t1: f64, t_lo: f64, vs: f64) -> Self {
        Self {
            o,
            dir,
            inv_dir: dir.map(|d| 1.0 / d),
            inv_vs: 1.0 / vs,
            t: t0,
            t1,
            t_lo,
            prev: None,
            in_front: false,
        }
    }

    /// One step of the march: `None` while it goes on, `Some(result)` at its end.
    #[allow(clippy::option_option)]
    #[inline(always)]
    fn step(
        &mut self,
        rd: &mut Reader<'_>,
        lim: &MarchLimits,
    ) -> Option<Option<(Vector3<f64>, Vector3<f64>)>> {
        const SHIFT: u32 = BLOCK_SIDE.trailing_zeros();
        const MASK: i32 = BLOCK_SIDE as i32 - 1;
        let (o, dir, t) = (&self.o, &self.dir, self.t);
        let (vs, mu, bs) = (lim.vs, lim.mu, lim.bs);
        if !(t <= self.t1) {
            return Some(None);
        }
        let p = o + dir * t;
        let g = [
            ifloor(p.x * self.inv_vs),
            ifloor(p.y * self.inv_vs),
            ifloor(p.z * self.inv_vs),
        ];
        let key = [g[0] >> SHIFT, g[1] >> SHIFT, g[2] >> SHIFT];
        let block = rd.block(key);
        let Some(b) = block.filter(|b| b.has_negative) else {
            // empty, or no crossing inside: jump to where the ray leaves the block
            self.prev = None;
            self.in_front = block.is_some();
            let mut t_exit = f64::INFINITY;
            for k in 0..3 {
                let edge = if dir[k] > 0.0 {
                    (key[k] + 1) as f64 * bs
                } else if dir[k] < 0.0 {
                    key[k] as f64 * bs
                } else {
                    continue;
                };
                let t_k = (edge - o[k]) * self.inv_dir[k];
                // `t_exit.min(t_k)` as one select (same result, NaN included)
                t_exit = if t_k < t_exit { t_k } else { t_exit };
            }
            let (a, b) = (t_exit + 1e-4 * vs, t + 0.05 * vs);
            self.t = if a > b { a } else { b };
            return None;
        };
        let i = (((g[2] & MASK) as usize * BLOCK_SIDE + (g[1] & MASK) as usize) * BLOCK_SIDE)
            + (g[0] & MASK) as usize;
        let [f, wgt] = b.voxels[i];
        if wgt <= 0.0 {
            // unobserved: the observed band is at least μ thick in front of a surface, so a
            // μ/2 step cannot jump over its positive half
            self.prev = None;
            self.in_front = false;
            self.t = t + 0.5 * mu;
            return None;
        }
        if f >= 0.0 {
            self.prev = Some(t);
            self.in_front = true;
            // (F is finite: the select is `max`)
            let step = 0.8 * f as f64 * mu;
            self.t = t + if step > 0.5 * vs { step } else { 0.5 * vs };
            return None;
        }
        match refine(rd, o, dir, t, self.prev, self.t_lo, vs, mu) {
            Refine::Hit(ts) => {
                let ps = o + dir * ts;
                return Some(rd.normal(&ps).map(|n| (ps, n)));
            }
            Refine::Positive => {
                self.prev = Some(t);
                self.in_front = true;
            }
            Refine::Miss => {
                // entered behind a surface (a back face)
                if !self.in_front && lim.stop_at_back_face {
                    return Some(None);
                }
                self.prev = None;
                self.in_front = false;
            }
        }
        self.t = t + 0.5 * vs;
        None
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn psi_is_signed_truncated_and_null_far_behind() {
        let mu = 0.04;
        assert_eq!(psi(0.0, mu), Some(0.0));
        assert_eq!(psi(0.02, mu), Some(0.5));
        assert_eq!(psi(0.5, mu), Some(1.0));
        assert_eq!(psi(-0.02, mu), Some(-0.5));
        assert_eq!(psi(-0.04, mu), Some(-1.0));
        assert_eq!(psi(-0.0401, mu), None);
    }

    #[test]
    fn running_average_matches_the_batch_weighted_mean() {
        let fs = [0.3f32, -0.2, 0.9, 0.1];
        let ws = [0.5f32, 2.0, 0.25, 1.0];
        let (mut f, mut w) = (1.0f32, 0.0f32);
        for (&a, &b) in fs.iter().zip(&ws) {
            (f, w) = fuse(f, w, a, b, f32::INFINITY);
        }
        let num: f32 = fs.iter().zip(&ws).map(|(a, b)| a * b).sum();
        let den: f32 = ws.iter().sum();
        assert!((f - num / den).abs() < 1e-6);
        assert!((w - den).abs() < 1e-6);
        let (_, wc) = fuse(0.0, 9.5, 1.0, 1.0, 10.0);
        assert_eq!(wc, 10.0);
    }

    #[test]
    fn weight_is_cos_over_depth() {
        assert!((measurement_weight(0.5, 2.0) - 0.25).abs() < 1e-7);
        assert!((measurement_weight(-1.0, 4.0) - 0.25).abs() < 1e-7);
    }

    #[test]
    fn keys_pack_uniquely() {
        let a = pack([-1, 0, 0]);
        let b = pack([0, -1, 0]);
        let c = pack([0, 0, -1]);
        let d = pack([1, 2, 3]);
        assert!(a != b && b != c && a != c && d != a);
    }

    fn rough_volume() -> (TsdfVolume, PinholeCamera, Isometry3<f64>) {
        use crate::synthetic::{Terrain, head_pose, render_depth};
        let cam = PinholeCamera::new(150.0, 150.0, 79.5, 59.5, 160, 120).unwrap();
        let terrain = Terrain::rough();
        let mut vol = TsdfVolume::new(TsdfSettings::default()).unwrap();
        for k in 0..3 {
            let pose = head_pose(0.05 * k as f64, 0.0);
            vol.integrate(&render_depth(&terrain, &cam, &pose), &cam, &pose)
                .unwrap();
        }
        (vol, cam, head_pose(0.07, 0.02))
    }

    #[test]
    fn vector_and_scalar_integration_give_the_same_volume() {
        use crate::synthetic::{Terrain, head_pose, render_depth};
        // noisy depth (a step and stones; a hash of the pixel index as noise), so voxels land
        // in every branch: behind, in front, in the band, bilinear declined at edges
        let cam = PinholeCamera::new(150.0, 150.0, 79.5, 59.5, 160, 120).unwrap();
        let terrain = Terrain::rough();
        let mut vols = [true, false].map(|_| TsdfVolume::new(TsdfSettings::default()).unwrap());
        for k in 0..4 {
            let pose = head_pose(0.04 * k as f64, 0.01 * k as f64);
            let mut depth = render_depth(&terrain, &cam, &pose);
            for (i, z) in depth.data_mut().iter_mut().enumerate() {
                let x = (i as u64 + 7 * k as u64).wrapping_mul(0x9E37_79B9_7F4A_7C15) >> 40;
                if *z > 0.0 {
                    *z += 0.004 * ((x % 1000) as f32 / 500.0 - 1.0);
                }
            }
            for (vol, simd) in vols.iter_mut().zip([true, false]) {
                vol.integrate_with(&depth, &cam, &pose, simd).unwrap();
            }
        }
        let [a, b] = &vols;
        assert_eq!(a.blocks.len(), b.blocks.len());
        let mut updated = 0;
        for (ba, bb) in a.blocks.iter().zip(&b.blocks) {
            assert_eq!(ba.key, bb.key);
            assert_eq!(ba.has_negative, bb.has_negative);
            for (va, vb) in ba.voxels.iter().zip(&bb.voxels) {
                assert_eq!(va.map(f32::to_bits), vb.map(f32::to_bits));
                updated += (va[1] > 0.0) as usize;
            }
        }
        assert!(updated > 10_000, "{updated} voxels observed");
    }

    #[test]
    fn dense_index_and_hash_map_find_the_same_blocks() {
        let (mut vol, cam, pose) = rough_volume();
        assert!(!vol.dense.slots.is_empty());
        for b in &vol.blocks {
            assert!(std::ptr::eq(vol.lookup(b.key).unwrap(), b));
        }
        let mut a = SurfacePrediction::new(cam);
        vol.raycast(&cam, &pose, &mut a);
        // the hash map alone (what a volume too large for the dense index uses)
        vol.dense = DenseIndex::default();
        let mut b = SurfacePrediction::new(cam);
        vol.raycast(&cam, &pose, &mut b);
        assert!(a.density() > 0.5);
        for (p, q) in a.vertices.iter().zip(&b.vertices) {
            assert!(p == q || (p[0].is_nan() && q[0].is_nan()));
        }
    }

    #[test]
    fn cell_fetch_matches_the_corner_voxels() {
        // every base voxel of the blocks' neighbourhood, so cells inside one block and cells
        // crossing one, two or three block faces (and into unallocated blocks)
        let (vol, _, _) = rough_volume();
        let mut rd = Reader::new(&vol);
        let mut reference = Reader::new(&vol);
        let (mut crossing, mut observed) = (0, 0);
        for b in vol.blocks.iter().step_by(7) {
            for z in -1..BLOCK_SIDE as i32 {
                for y in -1..BLOCK_SIDE as i32 {
                    for x in -1..BLOCK_SIDE as i32 {
                        let s = BLOCK_SIDE as i32;
                        let g = [b.key[0] * s + x, b.key[1] * s + y, b.key[2] * s + z];
                        let want = (0..8)
                            .map(|c| {
                                reference.voxel([
                                    g[0] + (c & 1),
                                    g[1] + ((c >> 1) & 1),
                                    g[2] + ((c >> 2) & 1),
                                ])
                            })
                            .collect::<Vec<_>>();
                        let want = want.iter().all(|&(_, w)| w > 0.0).then(|| {
                            (
                                std::array::from_fn::<f32, 8, _>(|c| want[c].0),
                                std::array::from_fn::<f32, 8, _>(|c| want[c].1),
                            )
                        });
                        let got = rd.fetch_cell(g);
                        assert_eq!(got, want, "cell {g:?}");
                        if got.is_some() {
                            observed += 1;
                            if [x, y, z].iter().any(|&c| c == -1 || c == s - 1) {
                                crossing += 1;
                            }
                        }
                    }
                }
            }
        }
        assert!(
            crossing > 1000 && observed > 10 * crossing / 9,
            "{crossing} {observed}"
        );
    }

    #[test]
    fn range_image_loses_no_surface_against_a_full_length_march() {
        let (vol, cam, pose) = rough_volume();
        let mut pred = SurfacePrediction::new(cam);
        vol.raycast(&cam, &pose, &mut pred);
        let s = &vol.settings;
        let (vs, mu) = (s.voxel_size, s.truncation);
        let (near, far) = (s.min_depth as f64, s.max_depth as f64 * 1.5);
        let mut rd = Reader::new(&vol);
        let (mut both, mut differ) = (0, 0);
        for v in 0..cam.height {
            for u in 0..cam.width {
                let dir = (pose.rotation * cam.ray(u as f64, v as f64)).normalize();
                let full = march(
                    &mut rd,
                    &pose.translation.vector,
                    &dir,
                    near,
                    far,
                    near,
                    vs,
                    mu,
                    vs * BLOCK_SIDE as f64,
                    true,
                );
                let got = pred.vertices[v * cam.width + u];
                match full {
                    Some((p, _)) if !got[0].is_nan() => {
                        both += 1;
                        let e =
                            (p - Vector3::new(got[0] as f64, got[1] as f64, got[2] as f64)).norm();
                        assert!(e < 1e-3, "pixel ({u}, {v}) off by {e} m");
                    }
                    None if got[0].is_nan() => {}
                    _ => differ += 1,
                }
            }
        }
        assert!(both > cam.width * cam.height / 2);
        assert!(differ * 1000 <= both, "{differ} of {both} pixels differ");
    }

    #[test]
    fn vector_and_scalar_ray_casts_agree() {
        if !crate::cpu::avx2_fma_available() {
            return;
        }
        let (vol, cam, pose) = rough_volume();
        for cam in [
            cam,
            PinholeCamera::new(300.0, 300.0, 159.5, 119.5, 320, 240).unwrap(),
        ] {
            let (mut a, mut b) = (SurfacePrediction::new(cam), SurfacePrediction::new(cam));
            vol.raycast_with(&cam, &pose, &mut a, true);
            vol.raycast_with(&cam, &pose, &mut b, false);
            let (mut both, mut differ, mut worst, mut worst_n, mut far) = (0, 0, 0f64, 1f64, 0);
            for i in 0..a.vertices.len() {
                let (va, vb) = (a.vertices[i], b.vertices[i]);
                match (va[0].is_nan(), vb[0].is_nan()) {
                    (true, true) => {}
                    (false, false) => {
                        both += 1;
                        let e = (0..3)
                            .map(|k| (va[k] - vb[k]) as f64)
                            .map(|x| x * x)
                            .sum::<f64>();
                        worst = worst.max(e.sqrt());
                        far += (e.sqrt() > 1e-5) as usize;
                        let (na, nb) = (a.normals[i], b.normals[i]);
                        let dot = (0..3).map(|k| (na[k] * nb[k]) as f64).sum::<f64>();
                        worst_n = worst_n.min(dot);
                        far += (dot < 0.999) as usize;
                    }
                    _ => differ += 1,
                }
            }
            assert!(both > cam.width * cam.height / 2);
            assert!(differ * 1000 <= both, "{differ} of {both} pixels differ");
            // f32 ray arithmetic: the same samples up to rounding, so the same crossing to 10 µm;
            // a sample that rounds across a step boundary moves it within its bracket only
            // (and its normal with it where it lands in the next trilinear cell)
            assert!(
                far * 1000 <= both,
                "{far} of {both} hits moved by more than 10 µm or turned"
            );
            assert!(worst < 1e-3, "vertex off by {worst} m");
            assert!(worst_n > 0.9, "normals differ: cos {worst_n}");
        }
    }
}
