//! The ray cast eight rays at a time (AVX2 + FMA, f32 lanes), in two phases per image row:
//!
//! 1. **March**: each lane marches one pixel's ray with the steps of [`super::RayMarch`]
//!    (block jumps across unallocated blocks and blocks without a negative voxel, μ/2 in
//!    unobserved voxels, `max(0.8 F μ, s/2)` in observed positive ones) until its first negative
//!    voxel sample; a lane that is done is refilled with the next pixel of the row at once, so
//!    the chains of dependent loads (block slot, then voxel) of three such groups of eight stay
//!    in flight together.
//! 2. **Hit**: the rays that met a negative voxel are refined eight at a time: the trilinear F at
//!    the sample and at a second point: the last positive sample if it is within two voxels,
//!    else half a voxel back (the walk back's first step), or, where the trilinear F is still
//!    positive at the sample, half a voxel on (the scalar march's next step); the linear zero
//!    crossing between them where their signs differ, else the walk back on in half-voxel
//!    steps; the normal from the gradient of the crossing's trilinear cell (reused from one of
//!    the cells above where it is one of them).
//!
//! Every ray whose refinement is not one of these two common cases (a walk back, a miss, an
//! unobserved corner of the second cell, ...) is cast again on the scalar path from its start,
//! so the outcome per pixel is the scalar march's up to f32 rounding of the ray arithmetic.
//! Corners are gathered (`vpgatherdd`) through a per-cast table of block offsets over the
//! allocated box, with the block's `has_negative` flag in the lowest bit.

use super::{BLOCK_SIDE, RANGE_TILE};
use std::arch::x86_64::*;

/// The constants of one cast, shared by all rows.
pub(super) struct CastContext<'a> {
    /// Per-block entries over the allocated box (power-of-two sides): `-1` unallocated, else
    /// `(offset of the block's first F in f32 units) << 1 | has_negative`.
    pub table: &'a [i32],
    /// Block key of the table's first entry.
    pub lo: [i32; 3],
    /// log2 of the table's sides (x, y; z is whatever is left).
    pub bits: [u32; 3],
    /// The block storage as f32 (F at even offsets from an entry, W at odd).
    pub base: *const f32,
    /// The `[t_min, t_max]` range image, `tw` tiles a row.
    pub range: &'a [[f32; 2]],
    pub tw: usize,
    pub width: usize,
    /// Camera centre (world).
    pub o: [f32; 3],
    /// World ray of pixel `(u, v)` before normalisation: `rot_x · (u − cx)/fx + rot_y · (v −
    /// cy)/fy + rot_z` (columns of the rotation).
    pub rot: [[f32; 3]; 3],
    pub cx: f32,
    pub cy: f32,
    pub inv_fx: f32,
    pub inv_fy: f32,
    pub vs: f32,
    pub mu: f32,
    pub near: f32,
    pub far: f32,
}

// SAFETY (for the whole context): `base` points into the volume's block vector, alive and
// unchanged for the cast (the volume is borrowed immutably), and every table entry plus a
// voxel offset stays inside it.
unsafe impl Sync for CastContext<'_> {}

/// Per-lane exclusive prefix counts of the set bits of an 8-bit mask: lane `i` of entry `m`
/// is the number of set bits of `m` below bit `i`.
const PREFIX: [[i32; 8]; 256] = {
    let mut t = [[0i32; 8]; 256];
    let mut m = 0;
    while m < 256 {
        let mut i = 0;
        let mut c = 0;
        while i < 8 {
            t[m][i] = c;
            if (m >> i) & 1 == 1 {
                c += 1;
            }
            i += 1;
        }
        m += 1;
    }
    t
};

/// Rays of a row waiting for their hit phase (structure of arrays): fewer than 8 between
/// batches, plus at most 8 from each of the three groups.
struct Candidates {
    u: [i32; 32],
    t: [f32; 32],
    prev: [f32; 32],
    t1: [f32; 32],
    n: usize,
}

/// Eight rays being marched: per lane its parameter `t`, end `t1`, last positive sample
/// (NaN: none), unit direction and its inverse, pixel, whether it holds a ray; and the lanes
/// to refill before the next step.
struct Group {
    t: __m256,
    t1: __m256,
    prev: __m256,
    d: [__m256; 3],
    inv_d: [__m256; 3],
    u: __m256i,
    live: __m256i,
    refill: u32,
}

impl Group {
    #[inline(always)]
    fn new() -> Self {
        // SAFETY: AVX is enabled wherever this inlines (cast_row)
        unsafe {
            Self {
                t: _mm256_setzero_ps(),
                t1: _mm256_set1_ps(-1.0),
                prev: _mm256_set1_ps(f32::NAN),
                d: [_mm256_setzero_ps(); 3],
                inv_d: [_mm256_setzero_ps(); 3],
                u: _mm256_setzero_si256(),
                live: _mm256_setzero_si256(),
                refill: 0xFF,
            }
        }
    }

    /// Gives the lanes to refill the next pixels of the row (from `next`); a lane past the
    /// row's end goes idle.
    #[inline(always)]
    unsafe fn refill(
        &mut self,
        c: &CastContext<'_>,
        next: &mut i32,
        y: f32,
        range_row: &[[f32; 2]],
    ) {
        if self.refill == 0 {
            return;
        }
        unsafe {
            let refill = self.refill;
            let prefix = _mm256_loadu_si256(PREFIX[refill as usize].as_ptr() as *const __m256i);
            let un = _mm256_add_epi32(_mm256_set1_epi32(*next), prefix);
            *next += refill.count_ones() as i32;
            let bit = _mm256_setr_epi32(1, 2, 4, 8, 16, 32, 64, 128);
            let sel =
                _mm256_cmpeq_epi32(_mm256_and_si256(_mm256_set1_epi32(refill as i32), bit), bit);
            let valid = _mm256_and_si256(
                sel,
                _mm256_cmpgt_epi32(_mm256_set1_epi32(c.width as i32), un),
            );
            let dn = ray_dir(c, un, y);
            let tile = _mm256_slli_epi32::<1>(_mm256_srli_epi32::<2>(un));
            let rp = range_row.as_ptr() as *const f32;
            let vm = _mm256_castsi256_ps(valid);
            let r0 = _mm256_mask_i32gather_ps::<4>(_mm256_setzero_ps(), rp, tile, vm);
            let r1 = _mm256_mask_i32gather_ps::<4>(_mm256_set1_ps(-1.0), rp.add(1), tile, vm);
            let t0n = _mm256_max_ps(r0, _mm256_set1_ps(c.near));
            let t1n = _mm256_min_ps(r1, _mm256_set1_ps(c.far));
            let s = _mm256_castsi256_ps(sel);
            self.t = _mm256_blendv_ps(self.t, t0n, s);
            self.t1 = _mm256_blendv_ps(self.t1, t1n, s);
            self.prev = _mm256_blendv_ps(self.prev, _mm256_set1_ps(f32::NAN), s);
            for ((d, inv), dn) in self.d.iter_mut().zip(self.inv_d.iter_mut()).zip(dn) {
                *d = _mm256_blendv_ps(*d, dn, s);
                *inv = _mm256_blendv_ps(*inv, _mm256_div_ps(_mm256_set1_ps(1.0), dn), s);
            }
            self.u = _mm256_blendv_epi8(self.u, un, sel);
            self.live = _mm256_or_si256(_mm256_andnot_si256(sel, self.live), valid);
            self.refill = 0;
        }
    }

    /// One march step of every live lane; returns the lanes that met a negative voxel (their
    /// `t` and `prev` left at that sample) and marks them and the finished ones for refill.
    #[inline(always)]
    unsafe fn step(&mut self, c: &CastContext<'_>, bs: f32) -> u32 {
        unsafe {
            let vs = c.vs;
            let nan = _mm256_set1_ps(f32::NAN);
            let (t, d) = (self.t, &self.d);
            let ok = _mm256_and_si256(
                self.live,
                _mm256_castps_si256(_mm256_cmp_ps::<_CMP_LE_OQ>(t, self.t1)),
            );
            let p = point(c, d, t);
            let inv_vs = _mm256_set1_ps(1.0 / vs);
            let g = voxels_of(&p, inv_vs);
            let key = block_keys(&g);
            let e = entries(c, key, ok);
            let alloc = _mm256_cmpgt_epi32(e, _mm256_set1_epi32(-1));
            let hasneg = _mm256_and_si256(
                alloc,
                _mm256_cmpeq_epi32(
                    _mm256_and_si256(e, _mm256_set1_epi32(1)),
                    _mm256_set1_epi32(1),
                ),
            );
            let (f, wt) = gather_fw(c, e, voxel_offset(g), hasneg);
            let hn = _mm256_castsi256_ps(hasneg);
            let seen = _mm256_and_ps(hn, _mm256_cmp_ps::<_CMP_GT_OQ>(wt, _mm256_setzero_ps()));
            let pos = _mm256_and_ps(seen, _mm256_cmp_ps::<_CMP_GE_OQ>(f, _mm256_setzero_ps()));
            let neg = _mm256_and_ps(seen, _mm256_cmp_ps::<_CMP_LT_OQ>(f, _mm256_setzero_ps()));
            let unseen = _mm256_andnot_ps(seen, hn);
            // jump to the block exit (lanes without a negative-holding block)
            let mut t_exit = _mm256_set1_ps(f32::INFINITY);
            for k in 0..3 {
                let up = _mm256_cmp_ps::<_CMP_GT_OQ>(d[k], _mm256_setzero_ps());
                let dn = _mm256_cmp_ps::<_CMP_LT_OQ>(d[k], _mm256_setzero_ps());
                let kk = _mm256_sub_epi32(key[k], _mm256_castps_si256(up)); // key + 1 where up
                let edge = _mm256_mul_ps(_mm256_cvtepi32_ps(kk), _mm256_set1_ps(bs));
                let tk = _mm256_mul_ps(_mm256_sub_ps(edge, _mm256_set1_ps(c.o[k])), self.inv_d[k]);
                let tk = _mm256_blendv_ps(_mm256_set1_ps(f32::INFINITY), tk, _mm256_or_ps(up, dn));
                t_exit = _mm256_min_ps(tk, t_exit);
            }
            let t_jump = _mm256_max_ps(
                _mm256_add_ps(t_exit, _mm256_set1_ps(1e-3 * vs)),
                _mm256_add_ps(t, _mm256_set1_ps(0.05 * vs)),
            );
            let t_pos = _mm256_add_ps(
                t,
                _mm256_max_ps(
                    _mm256_mul_ps(f, _mm256_set1_ps(0.8 * c.mu)),
                    _mm256_set1_ps(0.5 * vs),
                ),
            );
            let t_unseen = _mm256_add_ps(t, _mm256_set1_ps(0.5 * c.mu));
            let okf = _mm256_castsi256_ps(ok);
            let mut tn = _mm256_blendv_ps(t_jump, t_unseen, unseen);
            tn = _mm256_blendv_ps(tn, t_pos, pos);
            tn = _mm256_blendv_ps(tn, t, neg);
            let pn = _mm256_blendv_ps(nan, t, pos);
            let pn = _mm256_blendv_ps(pn, self.prev, neg);
            self.t = _mm256_blendv_ps(t, tn, okf);
            self.prev = _mm256_blendv_ps(self.prev, pn, okf);
            let done = _mm256_andnot_si256(ok, self.live);
            let hit = mask_of(_mm256_castps_si256(neg)); // neg implies ok
            self.refill = mask_of(done) | hit;
            hit
        }
    }
}

/// The unit world ray of pixels `u` of row `v` (same operations in both phases).
#[inline(always)]
unsafe fn ray_dir(c: &CastContext<'_>, u: __m256i, y: f32) -> [__m256; 3] {
    unsafe {
        let x = _mm256_mul_ps(
            _mm256_sub_ps(_mm256_cvtepi32_ps(u), _mm256_set1_ps(c.cx)),
            _mm256_set1_ps(c.inv_fx),
        );
        let mut d = [_mm256_setzero_ps(); 3];
        for (k, dk) in d.iter_mut().enumerate() {
            let a = c.rot[1][k] * y + c.rot[2][k];
            *dk = _mm256_fmadd_ps(_mm256_set1_ps(c.rot[0][k]), x, _mm256_set1_ps(a));
        }
        let n2 = _mm256_fmadd_ps(
            d[2],
            d[2],
            _mm256_fmadd_ps(d[1], d[1], _mm256_mul_ps(d[0], d[0])),
        );
        let inv = _mm256_div_ps(_mm256_set1_ps(1.0), _mm256_sqrt_ps(n2));
        [
            _mm256_mul_ps(d[0], inv),
            _mm256_mul_ps(d[1], inv),
            _mm256_mul_ps(d[2], inv),
        ]
    }
}

/// Table index of block keys `k` and a mask of the keys outside the table.
#[inline(always)]
unsafe fn table_index(c: &CastContext<'_>, k: [__m256i; 3]) -> (__m256i, __m256i) {
    unsafe {
        let rx = _mm256_sub_epi32(k[0], _mm256_set1_epi32(c.lo[0]));
        let ry = _mm256_sub_epi32(k[1], _mm256_set1_epi32(c.lo[1]));
        let rz = _mm256_sub_epi32(k[2], _mm256_set1_epi32(c.lo[2]));
        let out = _mm256_or_si256(
            _mm256_or_si256(
                _mm256_and_si256(rx, _mm256_set1_epi32(!((1i32 << c.bits[0]) - 1))),
                _mm256_and_si256(ry, _mm256_set1_epi32(!((1i32 << c.bits[1]) - 1))),
            ),
            _mm256_and_si256(rz, _mm256_set1_epi32(!((1i32 << c.bits[2]) - 1))),
        );
        let idx = _mm256_or_si256(
            _mm256_or_si256(
                rx,
                _mm256_sll_epi32(ry, _mm_cvtsi32_si128(c.bits[0] as i32)),
            ),
            _mm256_sll_epi32(rz, _mm_cvtsi32_si128((c.bits[0] + c.bits[1]) as i32)),
        );
        let outside = _mm256_xor_si256(
            _mm256_cmpeq_epi32(out, _mm256_setzero_si256()),
            _mm256_set1_epi32(-1),
        );
        (idx, outside)
    }
}

/// Table entries of block keys `k` for the lanes of `lanes` (`-1` elsewhere).
#[inline(always)]
unsafe fn entries(c: &CastContext<'_>, k: [__m256i; 3], lanes: __m256i) -> __m256i {
    unsafe {
        let (idx, outside) = table_index(c, k);
        let m = _mm256_andnot_si256(outside, lanes);
        _mm256_mask_i32gather_epi32::<4>(_mm256_set1_epi32(-1), c.table.as_ptr(), idx, m)
    }
}

/// Index of voxel `g & 7` inside its block, times two (the `[F, W]` pairs).
#[inline(always)]
unsafe fn voxel_offset(g: [__m256i; 3]) -> __m256i {
    unsafe {
        let m = _mm256_set1_epi32(BLOCK_SIDE as i32 - 1);
        let x = _mm256_and_si256(g[0], m);
        let y = _mm256_slli_epi32::<3>(_mm256_and_si256(g[1], m));
        let z = _mm256_slli_epi32::<6>(_mm256_and_si256(g[2], m));
        _mm256_slli_epi32::<1>(_mm256_or_si256(_mm256_or_si256(x, y), z))
    }
}

/// `(F, W)` of the voxels at `entry` + `vox` for the lanes of `lanes` (0 elsewhere).
#[inline(always)]
unsafe fn gather_fw(
    c: &CastContext<'_>,
    entry: __m256i,
    vox: __m256i,
    lanes: __m256i,
) -> (__m256, __m256) {
    unsafe {
        let off = _mm256_add_epi32(_mm256_srai_epi32::<1>(entry), vox);
        // each [F, W] pair as one 64-bit element, lanes (0, 1, 4, 5) and (2, 3, 6, 7), so that
        // the in-lane shuffles below leave F and W in lane order
        let perm = _mm256_setr_epi32(0, 1, 4, 5, 2, 3, 6, 7);
        let off = _mm256_permutevar8x32_epi32(off, perm);
        let m = _mm256_permutevar8x32_epi32(lanes, perm);
        let z = _mm256_setzero_si256();
        let base = c.base as *const i64;
        let a = _mm256_mask_i32gather_epi64::<4>(
            z,
            base,
            _mm256_castsi256_si128(off),
            _mm256_cvtepi32_epi64(_mm256_castsi256_si128(m)),
        );
        let b = _mm256_mask_i32gather_epi64::<4>(
            z,
            base,
            _mm256_extracti128_si256::<1>(off),
            _mm256_cvtepi32_epi64(_mm256_extracti128_si256::<1>(m)),
        );
        let (a, b) = (_mm256_castsi256_ps(a), _mm256_castsi256_ps(b));
        (
            _mm256_shuffle_ps::<0b10_00_10_00>(a, b),
            _mm256_shuffle_ps::<0b11_01_11_01>(a, b),
        )
    }
}

/// `b − a` (the gradient's differences).
#[inline(always)]
unsafe fn sub(a: __m256, b: __m256) -> __m256 {
    unsafe { _mm256_sub_ps(b, a) }
}

/// Voxel of points `p`: `floor(p / s)`.
#[inline(always)]
unsafe fn voxels_of(p: &[__m256; 3], inv_vs: __m256) -> [__m256i; 3] {
    unsafe {
        [
            _mm256_cvttps_epi32(_mm256_floor_ps(_mm256_mul_ps(p[0], inv_vs))),
            _mm256_cvttps_epi32(_mm256_floor_ps(_mm256_mul_ps(p[1], inv_vs))),
            _mm256_cvttps_epi32(_mm256_floor_ps(_mm256_mul_ps(p[2], inv_vs))),
        ]
    }
}

/// Block keys of voxels `g`.
#[inline(always)]
unsafe fn block_keys(g: &[__m256i; 3]) -> [__m256i; 3] {
    unsafe {
        [
            _mm256_srai_epi32::<3>(g[0]),
            _mm256_srai_epi32::<3>(g[1]),
            _mm256_srai_epi32::<3>(g[2]),
        ]
    }
}

#[inline(always)]
unsafe fn point(c: &CastContext<'_>, d: &[__m256; 3], t: __m256) -> [__m256; 3] {
    unsafe {
        [
            _mm256_fmadd_ps(d[0], t, _mm256_set1_ps(c.o[0])),
            _mm256_fmadd_ps(d[1], t, _mm256_set1_ps(c.o[1])),
            _mm256_fmadd_ps(d[2], t, _mm256_set1_ps(c.o[2])),
        ]
    }
}

/// The base voxel of the trilinear cells containing `p` and the fractional positions.
#[inline(always)]
unsafe fn cell_base(c: &CastContext<'_>, p: &[__m256; 3]) -> ([__m256i; 3], [__m256; 3]) {
    unsafe {
        let inv = _mm256_set1_ps(1.0 / c.vs);
        let half = _mm256_set1_ps(0.5);
        let mut fr = [_mm256_setzero_ps(); 3];
        let mut g0 = [_mm256_setzero_si256(); 3];
        for k in 0..3 {
            let q = _mm256_fmsub_ps(p[k], inv, half);
            let gf = _mm256_floor_ps(q);
            fr[k] = _mm256_sub_ps(q, gf);
            g0[k] = _mm256_cvttps_epi32(gf);
        }
        (g0, fr)
    }
}

/// Lanes whose cells have the same base voxel.
#[inline(always)]
unsafe fn same_cell(a: &[__m256i; 3], b: &[__m256i; 3]) -> __m256 {
    unsafe {
        _mm256_castsi256_ps(_mm256_and_si256(
            _mm256_and_si256(
                _mm256_cmpeq_epi32(a[0], b[0]),
                _mm256_cmpeq_epi32(a[1], b[1]),
            ),
            _mm256_cmpeq_epi32(a[2], b[2]),
        ))
    }
}

/// A cell's corners, fractional position, base voxel and observed lanes (see [`cell`]).
type Cell = ([__m256; 8], [__m256; 3], [__m256i; 3], __m256i);

/// The eight corner F of the trilinear cells containing `p`, the fractional positions, the
/// base voxels, and the lanes whose eight corners are all observed (within `lanes`).
#[inline(always)]
unsafe fn cell(c: &CastContext<'_>, p: &[__m256; 3], lanes: __m256i) -> Cell {
    unsafe {
        let (g0, fr) = cell_base(c, p);
        let (fs, obs) = corners(c, &g0, lanes);
        (fs, fr, g0, obs)
    }
}

/// The eight corner F of the cells with base voxels `g0` and the lanes (within `lanes`)
/// whose corners are all observed.
#[inline(always)]
unsafe fn corners(
    c: &CastContext<'_>,
    g0: &[__m256i; 3],
    lanes: __m256i,
) -> ([__m256; 8], __m256i) {
    unsafe {
        let g0 = *g0;
        let one = _mm256_set1_epi32(1);
        let g1 = [
            _mm256_add_epi32(g0[0], one),
            _mm256_add_epi32(g0[1], one),
            _mm256_add_epi32(g0[2], one),
        ];
        // the corners' blocks: corner `ci` of a lane lies in block key0 + (ci ∩ cross), cross
        // the axes along which the cell leaves its base block; a block beyond the base is
        // gathered only for the lanes that cross all of ci's axes (and only if there are any),
        // the others take the entry of a corner with fewer axes
        let key0 = block_keys(&g0);
        let seven = _mm256_set1_epi32(BLOCK_SIDE as i32 - 1);
        let cross = [
            _mm256_cmpeq_epi32(_mm256_and_si256(g0[0], seven), seven),
            _mm256_cmpeq_epi32(_mm256_and_si256(g0[1], seven), seven),
            _mm256_cmpeq_epi32(_mm256_and_si256(g0[2], seven), seven),
        ];
        let lane_bits = mask_of(lanes);
        let cross_bits = [mask_of(cross[0]), mask_of(cross[1]), mask_of(cross[2])];
        let mut ent = [_mm256_set1_epi32(-1); 8];
        ent[0] = entries(c, key0, lanes);
        for ci in 1..8usize {
            let mut all = lanes;
            let mut bits = lane_bits;
            let mut key = key0;
            for k in 0..3 {
                if ci >> k & 1 == 1 {
                    all = _mm256_and_si256(all, cross[k]);
                    bits &= cross_bits[k];
                    key[k] = _mm256_add_epi32(key0[k], one);
                }
            }
            let mut e = if bits != 0 {
                entries(c, key, all)
            } else {
                _mm256_set1_epi32(-1)
            };
            for k in 0..3 {
                if ci >> k & 1 == 1 {
                    e = _mm256_blendv_epi8(ent[ci & !(1 << k)], e, cross[k]);
                }
            }
            ent[ci] = e;
        }
        let mut fs = [_mm256_setzero_ps(); 8];
        let mut obs = lanes;
        for (ci, f) in fs.iter_mut().enumerate() {
            let g = [
                if ci & 1 == 0 { g0[0] } else { g1[0] },
                if ci & 2 == 0 { g0[1] } else { g1[1] },
                if ci & 4 == 0 { g0[2] } else { g1[2] },
            ];
            let e = ent[ci];
            let alloc = _mm256_cmpgt_epi32(e, _mm256_set1_epi32(-1));
            let (fv, wv) = gather_fw(c, e, voxel_offset(g), alloc);
            *f = fv;
            let seen = _mm256_castps_si256(_mm256_cmp_ps::<_CMP_GT_OQ>(wv, _mm256_setzero_ps()));
            obs = _mm256_and_si256(obs, _mm256_and_si256(alloc, seen));
        }
        (fs, obs)
    }
}

#[inline(always)]
unsafe fn lerp(a: __m256, b: __m256, t: __m256) -> __m256 {
    unsafe { _mm256_fmadd_ps(_mm256_sub_ps(b, a), t, a) }
}

#[inline(always)]
unsafe fn trilinear(f: &[__m256; 8], fr: &[__m256; 3]) -> __m256 {
    unsafe {
        lerp(
            lerp(lerp(f[0], f[1], fr[0]), lerp(f[2], f[3], fr[0]), fr[1]),
            lerp(lerp(f[4], f[5], fr[0]), lerp(f[6], f[7], fr[0]), fr[1]),
            fr[2],
        )
    }
}

#[inline(always)]
fn mask_of(m: __m256i) -> u32 {
    // SAFETY: AVX is enabled wherever this inlines (the target-feature functions below)
    unsafe { _mm256_movemask_ps(_mm256_castsi256_ps(m)) as u32 }
}

/// Casts the rays of row `v` into `vrow`/`nrow` (NaN where nothing is hit; every pixel is
/// written once);
/// `scalar(u)` casts pixel `u` on the scalar path (the uncommon refinements).
///
/// # Safety
/// The CPU must have AVX2 and FMA; `c` must describe the volume as [`CastContext`] says.
#[target_feature(enable = "avx2,fma")]
pub(super) unsafe fn cast_row(
    c: &CastContext<'_>,
    v: usize,
    vrow: &mut [[f32; 3]],
    nrow: &mut [[f32; 3]],
    scalar: &mut dyn FnMut(usize) -> Option<([f32; 3], [f32; 3])>,
) {
    // SAFETY: AVX2 and FMA are enabled (the caller's contract); loads, stores and gathers stay
    // inside the arrays, the row and the context's storage
    unsafe { cast_row_impl(c, v, vrow, nrow, scalar) }
}

#[inline(always)]
unsafe fn cast_row_impl(
    c: &CastContext<'_>,
    v: usize,
    vrow: &mut [[f32; 3]],
    nrow: &mut [[f32; 3]],
    scalar: &mut dyn FnMut(usize) -> Option<([f32; 3], [f32; 3])>,
) {
    unsafe {
        let y = (v as f32 - c.cy) * c.inv_fy;
        let range_row = &c.range[(v / RANGE_TILE) * c.tw..(v / RANGE_TILE + 1) * c.tw];
        let vs = c.vs;
        let bs = vs * BLOCK_SIDE as f32;
        let mut cand = Candidates {
            u: [0; 32],
            t: [0.0; 32],
            prev: [0.0; 32],
            t1: [0.0; 32],
            n: 0,
        };
        // three groups of eight lanes, stepped in turn: their chains of dependent loads
        // overlap in the CPU
        let mut groups = [Group::new(), Group::new(), Group::new()];
        let mut next: i32 = 0;
        loop {
            for g in groups.iter_mut() {
                g.refill(c, &mut next, y, range_row);
            }
            if mask_of(_mm256_or_si256(
                _mm256_or_si256(groups[0].live, groups[1].live),
                groups[2].live,
            )) == 0
            {
                break;
            }
            for g in groups.iter_mut() {
                let hit = g.step(c, bs);
                // lanes that ended without meeting a negative voxel: no surface
                let mut done = g.refill & !hit & mask_of(g.live);
                if done != 0 {
                    let mut lanes_u = [0i32; 8];
                    _mm256_storeu_si256(lanes_u.as_mut_ptr() as *mut __m256i, g.u);
                    while done != 0 {
                        let i = done.trailing_zeros() as usize;
                        done &= done - 1;
                        let px = lanes_u[i] as usize;
                        vrow[px] = [f32::NAN; 3];
                        nrow[px] = [f32::NAN; 3];
                    }
                }
                if hit != 0 {
                    let mut lanes_t = [0f32; 8];
                    let mut lanes_prev = [0f32; 8];
                    let mut lanes_t1 = [0f32; 8];
                    let mut lanes_u = [0i32; 8];
                    _mm256_storeu_ps(lanes_t.as_mut_ptr(), g.t);
                    _mm256_storeu_ps(lanes_prev.as_mut_ptr(), g.prev);
                    _mm256_storeu_ps(lanes_t1.as_mut_ptr(), g.t1);
                    _mm256_storeu_si256(lanes_u.as_mut_ptr() as *mut __m256i, g.u);
                    let mut m = hit;
                    while m != 0 {
                        let i = m.trailing_zeros() as usize;
                        m &= m - 1;
                        let n = cand.n;
                        cand.u[n] = lanes_u[i];
                        cand.t[n] = lanes_t[i];
                        cand.prev[n] = lanes_prev[i];
                        cand.t1[n] = lanes_t1[i];
                        cand.n += 1;
                    }
                }
            }
            while cand.n >= 8 {
                // the batch's pixels are < w
                hit_batch(c, y, &cand, 0, 8, vrow, nrow, scalar);
                let n = cand.n - 8;
                cand.u.copy_within(8..8 + n, 0);
                cand.t.copy_within(8..8 + n, 0);
                cand.prev.copy_within(8..8 + n, 0);
                cand.t1.copy_within(8..8 + n, 0);
                cand.n = n;
            }
        }
        if cand.n > 0 {
            hit_batch(c, y, &cand, 0, cand.n, vrow, nrow, scalar);
        }
    }
}

/// The hit phase of candidates `i0..i0 + n` (n ≤ 8).
#[allow(clippy::too_many_arguments)]
#[target_feature(enable = "avx2,fma")]
unsafe fn hit_batch(
    c: &CastContext<'_>,
    y: f32,
    cand: &Candidates,
    i0: usize,
    n: usize,
    vrow: &mut [[f32; 3]],
    nrow: &mut [[f32; 3]],
    scalar: &mut dyn FnMut(usize) -> Option<([f32; 3], [f32; 3])>,
) {
    let vs = c.vs;
    let idx = _mm256_setr_epi32(0, 1, 2, 3, 4, 5, 6, 7);
    let lanes = _mm256_cmpgt_epi32(_mm256_set1_epi32(n as i32), idx);
    // SAFETY: the arrays hold 32 entries and i0 + 8 <= 32
    let (u, t, tp, t1) = unsafe {
        (
            _mm256_loadu_si256(cand.u.as_ptr().add(i0) as *const __m256i),
            _mm256_loadu_ps(cand.t.as_ptr().add(i0)),
            _mm256_loadu_ps(cand.prev.as_ptr().add(i0)),
            _mm256_loadu_ps(cand.t1.as_ptr().add(i0)),
        )
    };
    let u = _mm256_and_si256(u, lanes);
    let d = unsafe { ray_dir(c, u, y) };
    let zero = _mm256_setzero_ps();
    // the sample's trilinear F
    let (fa_c, fr_a, g_a, obs_a) = unsafe { cell(c, &point(c, &d, t), lanes) };
    let f_a = unsafe { trilinear(&fa_c, &fr_a) };
    let obs_a = _mm256_castsi256_ps(obs_a);
    let case_n = _mm256_and_ps(obs_a, _mm256_cmp_ps::<_CMP_LT_OQ>(f_a, zero));
    let case_p = _mm256_andnot_ps(case_n, obs_a);
    // N: back to the last positive sample (within two voxels); P: on by half a voxel, where
    // the scalar march's next sample must meet a negative voxel again
    // W: without a positive sample that close, the walk back's first step, half a voxel back
    // (at most to the last positive sample less half a voxel, or μ + one voxel, never before
    // `near`, as the scalar refinement)
    let h = _mm256_set1_ps(0.5 * vs);
    let has_prev = _mm256_cmp_ps::<_CMP_ORD_Q>(tp, tp);
    let t_min = _mm256_max_ps(
        _mm256_blendv_ps(
            _mm256_sub_ps(t, _mm256_set1_ps(c.mu + vs)),
            _mm256_sub_ps(tp, h),
            has_prev,
        ),
        _mm256_set1_ps(c.near),
    );
    let t_on = _mm256_add_ps(t, h);
    let t_back = _mm256_sub_ps(t, h);
    let cond_n = _mm256_and_ps(
        case_n,
        _mm256_cmp_ps::<_CMP_LE_OQ>(_mm256_sub_ps(t, tp), _mm256_set1_ps(2.0 * vs)),
    );
    let cond_w = _mm256_and_ps(
        _mm256_andnot_ps(cond_n, case_n),
        _mm256_cmp_ps::<_CMP_GE_OQ>(t_back, t_min),
    );
    let t2 = _mm256_blendv_ps(_mm256_blendv_ps(t_on, tp, cond_n), t_back, cond_w);
    let p2 = unsafe { point(c, &d, t2) };
    let cond_p = {
        let inv_vs = _mm256_set1_ps(1.0 / vs);
        let g = unsafe { voxels_of(&p2, inv_vs) };
        let key = unsafe { block_keys(&g) };
        let m = _mm256_and_ps(case_p, _mm256_cmp_ps::<_CMP_LE_OQ>(t2, t1));
        let e = unsafe { entries(c, key, _mm256_castps_si256(m)) };
        let hasneg = _mm256_and_si256(
            _mm256_cmpgt_epi32(e, _mm256_set1_epi32(-1)),
            _mm256_cmpeq_epi32(
                _mm256_and_si256(e, _mm256_set1_epi32(1)),
                _mm256_set1_epi32(1),
            ),
        );
        let (f, wt) = unsafe { gather_fw(c, e, voxel_offset(g), hasneg) };
        _mm256_and_ps(
            _mm256_and_ps(
                _mm256_castsi256_ps(hasneg),
                _mm256_cmp_ps::<_CMP_GT_OQ>(wt, zero),
            ),
            _mm256_cmp_ps::<_CMP_LT_OQ>(f, zero),
        )
    };
    let second = _mm256_or_ps(_mm256_or_ps(cond_n, cond_p), cond_w);
    let (fb_c, fr_b, g_b, obs_b) = unsafe { cell(c, &p2, _mm256_castps_si256(second)) };
    let f_b = unsafe { trilinear(&fb_c, &fr_b) };
    // (ta, fa) the positive end, (tb, fb) the negative one
    let ta = _mm256_blendv_ps(t, tp, case_n);
    let tb = _mm256_blendv_ps(t2, t, case_n);
    let fa = _mm256_blendv_ps(f_a, f_b, case_n);
    let fb = _mm256_blendv_ps(f_b, f_a, case_n);
    let obs_b = _mm256_castsi256_ps(obs_b);
    let hit_np = _mm256_and_ps(
        _mm256_and_ps(_mm256_or_ps(cond_n, cond_p), obs_b),
        _mm256_and_ps(
            _mm256_cmp_ps::<_CMP_GT_OQ>(fa, zero),
            _mm256_cmp_ps::<_CMP_LT_OQ>(fb, zero),
        ),
    );
    let w_pos = _mm256_cmp_ps::<_CMP_GT_OQ>(f_b, zero);
    let hit_w = _mm256_and_ps(_mm256_and_ps(cond_w, obs_b), w_pos);
    let ts_np = _mm256_fmadd_ps(
        _mm256_sub_ps(tb, ta),
        _mm256_div_ps(fa, _mm256_sub_ps(fa, fb)),
        ta,
    );
    let ts_w = _mm256_fmadd_ps(h, _mm256_div_ps(f_b, _mm256_sub_ps(f_b, f_a)), t_back);
    let mut ts = _mm256_blendv_ps(ts_np, ts_w, hit_w);
    let mut hit = _mm256_or_ps(hit_np, hit_w);
    // the other negative samples walk (on) back in half-voxel steps to a positive trilinear F:
    // from the sample where the bracket with the last positive one failed, from the first step
    // back where that was negative
    let on_w = _mm256_andnot_ps(w_pos, _mm256_and_ps(cond_w, obs_b));
    let mut walk = _mm256_or_ps(_mm256_andnot_ps(hit_np, cond_n), on_w);
    let (mut tn, mut fneg) = (
        _mm256_blendv_ps(t, t_back, cond_w),
        _mm256_blendv_ps(f_a, f_b, cond_w),
    );
    // the cell where each walk found its crossing (the normal's cell is often that one)
    let mut found_c = fa_c;
    let mut found_g = g_a;
    let mut found_any = _mm256_setzero_ps();
    while _mm256_movemask_ps(walk) != 0 {
        let tw = _mm256_sub_ps(tn, h);
        let active = _mm256_and_ps(walk, _mm256_cmp_ps::<_CMP_GE_OQ>(tw, t_min));
        let (wc, wfr, wg, wobs) =
            unsafe { cell(c, &point(c, &d, tw), _mm256_castps_si256(active)) };
        let fw = unsafe { trilinear(&wc, &wfr) };
        let seen = _mm256_castsi256_ps(wobs);
        let found = _mm256_and_ps(seen, _mm256_cmp_ps::<_CMP_GT_OQ>(fw, zero));
        let t_hit = _mm256_fmadd_ps(h, _mm256_div_ps(fw, _mm256_sub_ps(fw, fneg)), tw);
        ts = _mm256_blendv_ps(ts, t_hit, found);
        hit = _mm256_or_ps(hit, found);
        for (k, x) in found_c.iter_mut().enumerate() {
            *x = _mm256_blendv_ps(*x, wc[k], found);
        }
        let fi = _mm256_castps_si256(found);
        for (k, x) in found_g.iter_mut().enumerate() {
            *x = _mm256_blendv_epi8(*x, wg[k], fi);
        }
        found_any = _mm256_or_ps(found_any, found);
        walk = _mm256_andnot_ps(found, seen);
        tn = tw;
        fneg = fw;
    }
    let ps = unsafe { point(c, &d, ts) };
    // the normal's cell: the first sample's, the bracket's other end's or the walk's where it
    // is one of those (all their corners observed there), else gathered
    let (g_c, fr) = unsafe { cell_base(c, &ps) };
    let obs_a = _mm256_castps_si256(obs_a);
    let eq_a = _mm256_and_ps(unsafe { same_cell(&g_c, &g_a) }, _mm256_castsi256_ps(obs_a));
    let eq_b = _mm256_and_ps(
        unsafe { same_cell(&g_c, &g_b) },
        _mm256_and_ps(second, obs_b),
    );
    let eq_w = _mm256_and_ps(unsafe { same_cell(&g_c, &found_g) }, found_any);
    let mut cc = fa_c;
    for k in 0..8 {
        cc[k] = _mm256_blendv_ps(cc[k], fb_c[k], eq_b);
        cc[k] = _mm256_blendv_ps(cc[k], found_c[k], eq_w);
    }
    let known = _mm256_or_ps(_mm256_or_ps(eq_a, eq_b), eq_w);
    let need = _mm256_andnot_ps(known, hit);
    let mut obs_c = _mm256_castps_si256(known);
    if _mm256_movemask_ps(need) != 0 {
        let (gc, gobs) = unsafe { corners(c, &g_c, _mm256_castps_si256(need)) };
        for k in 0..8 {
            cc[k] = _mm256_blendv_ps(cc[k], gc[k], need);
        }
        obs_c = _mm256_or_si256(obs_c, gobs);
    }
    let (fx, fy, fz) = (fr[0], fr[1], fr[2]);
    let gx = unsafe {
        lerp(
            lerp(sub(cc[0], cc[1]), sub(cc[2], cc[3]), fy),
            lerp(sub(cc[4], cc[5]), sub(cc[6], cc[7]), fy),
            fz,
        )
    };
    let gy = unsafe {
        lerp(
            lerp(sub(cc[0], cc[2]), sub(cc[1], cc[3]), fx),
            lerp(sub(cc[4], cc[6]), sub(cc[5], cc[7]), fx),
            fz,
        )
    };
    let gz = unsafe {
        lerp(
            lerp(sub(cc[0], cc[4]), sub(cc[1], cc[5]), fx),
            lerp(sub(cc[2], cc[6]), sub(cc[3], cc[7]), fx),
            fy,
        )
    };
    let n2 = _mm256_fmadd_ps(gz, gz, _mm256_fmadd_ps(gy, gy, _mm256_mul_ps(gx, gx)));
    let nrm = _mm256_sqrt_ps(n2);
    let good = _mm256_and_ps(
        _mm256_castsi256_ps(obs_c),
        _mm256_cmp_ps::<_CMP_GT_OQ>(nrm, _mm256_set1_ps(1e-12)),
    );
    let inv = _mm256_div_ps(_mm256_set1_ps(1.0), nrm);
    let mut out = [[0f32; 8]; 7];
    let vals = [
        ps[0],
        ps[1],
        ps[2],
        _mm256_mul_ps(gx, inv),
        _mm256_mul_ps(gy, inv),
        _mm256_mul_ps(gz, inv),
    ];
    for (o, x) in out.iter_mut().zip(vals) {
        // SAFETY: 8-float arrays
        unsafe { _mm256_storeu_ps(o.as_mut_ptr(), x) };
    }
    let hit_m = mask_of(_mm256_castps_si256(hit));
    let good_m = mask_of(_mm256_castps_si256(good));
    for (i, &px) in cand.u[i0..i0 + n].iter().enumerate() {
        let px = px as usize;
        let (p, nv) = if hit_m >> i & 1 == 1 {
            if good_m >> i & 1 == 1 {
                (
                    [out[0][i], out[1][i], out[2][i]],
                    [out[3][i], out[4][i], out[5][i]],
                )
            } else {
                ([f32::NAN; 3], [f32::NAN; 3])
            }
        } else {
            scalar(px).unwrap_or(([f32::NAN; 3], [f32::NAN; 3]))
        };
        vrow[px] = p;
        nrow[px] = nv;
    }
}
