//! Depth from disparity and the bilateral filter of step (1) of Sec. 4.1.
//!
//! Depth maps are z-depth in metres; a sample is valid when finite and `> 0` (invalid = 0).

use crate::camera::StereoCalibration;
use crate::cpu::avx2_available;
use crate::error::{Result, StereoTsdfError, positive};
use crate::image::Image;
use rayon::prelude::*;

/// Writes `Z = fx B / d` for every valid disparity (`d > 0`), 0 elsewhere.
pub fn disparity_to_depth(
    disparity: &Image<f32>,
    calib: &StereoCalibration,
    depth: &mut Image<f32>,
) -> Result<()> {
    let (w, h) = disparity.size();
    if (w, h) != (calib.camera.width, calib.camera.height) {
        return Err(StereoTsdfError::SizeMismatch {
            left: (w, h),
            right: (calib.camera.width, calib.camera.height),
        });
    }
    depth.resize(w, h, 0.0);
    let k = (calib.camera.fx * calib.baseline) as f32;
    depth
        .data_mut()
        .par_iter_mut()
        .zip(disparity.data().par_iter())
        .for_each(|(z, &d)| *z = if d > 0.0 && d.is_finite() { k / d } else { 0.0 });
    Ok(())
}

/// Edge-preserving bilateral filter of a depth map (Tomasi and Manduchi 1998; KinectFusion
/// Eq. 2): `D'(u) = Σ N_σs(‖u − q‖) N_σr(|D(u) − D(q)|) D(q) / Σ (...)` over valid `q`.
#[derive(Debug, Clone, PartialEq)]
pub struct BilateralFilter {
    sigma_space: f32,
    sigma_range: f32,
    radius: usize,
    spatial: Vec<f32>,
    range_lut: Vec<f32>,
}

const RANGE_LUT: usize = 256;
/// The range kernel is tabulated over `|ΔD| / σr` in `[0, RANGE_CUT)`; beyond it the weight is 0.
const RANGE_CUT: f32 = 3.0;
/// Stand-in depth of invalid neighbours: far outside the range kernel, finite so `0 * FAR = 0`.
const FAR: f32 = 1.0e18;

impl BilateralFilter {
    /// `sigma_space` in pixels, `sigma_range` in metres; the window radius is `ceil(2 σs)`.
    pub fn new(sigma_space: f64, sigma_range: f64) -> Result<Self> {
        positive("sigma_space", sigma_space)?;
        positive("sigma_range", sigma_range)?;
        if sigma_space > 50.0 {
            return Err(StereoTsdfError::InvalidParameter {
                name: "sigma_space",
                value: sigma_space,
                reason: "at most 50 pixels",
            });
        }
        let radius = (2.0 * sigma_space).ceil() as usize;
        let n = 2 * radius + 1;
        let mut spatial = vec![0f32; n * n];
        for dy in 0..n {
            for dx in 0..n {
                let (x, y) = (dx as f64 - radius as f64, dy as f64 - radius as f64);
                spatial[dy * n + dx] =
                    (-(x * x + y * y) / (2.0 * sigma_space * sigma_space)).exp() as f32;
            }
        }
        // one extra entry, 0, for differences beyond the cut
        let range_lut = (0..=RANGE_LUT)
            .map(|i| {
                let t = (i as f32 + 0.5) / RANGE_LUT as f32 * RANGE_CUT;
                if i == RANGE_LUT {
                    0.0
                } else {
                    (-0.5 * t * t).exp()
                }
            })
            .collect();
        Ok(Self {
            sigma_space: sigma_space as f32,
            sigma_range: sigma_range as f32,
            radius,
            spatial,
            range_lut,
        })
    }

    /// Spatial σ in pixels.
    pub fn sigma_space(&self) -> f32 {
        self.sigma_space
    }

    /// Range σ in metres.
    pub fn sigma_range(&self) -> f32 {
        self.sigma_range
    }

    /// Weight of a neighbour at pixel offset `(dx, dy)` with depth difference `dz` (the
    /// product of the tabulated Gaussians).
    pub fn weight(&self, dx: i32, dy: i32, dz: f32) -> f32 {
        let r = self.radius as i32;
        if dx.abs() > r || dy.abs() > r {
            return 0.0;
        }
        let n = 2 * self.radius + 1;
        let s = self.spatial[(dy + r) as usize * n + (dx + r) as usize];
        let t = dz.abs() / self.sigma_range;
        if t >= RANGE_CUT {
            return 0.0;
        }
        s * self.range_lut[(t * (RANGE_LUT as f32 / RANGE_CUT)) as usize]
    }

    /// Filters `input` into `output` (resized as needed; invalid input stays invalid).
    pub fn apply(&self, input: &Image<f32>, output: &mut Image<f32>) {
        self.apply_with(input, output, true);
    }

    /// [`BilateralFilter::apply`]; `simd`: 8 pixels at a time with AVX2 where the CPU has it
    /// (the same sums; `false` is for the test that checks this).
    fn apply_with(&self, input: &Image<f32>, output: &mut Image<f32>, simd: bool) {
        let (w, h) = input.size();
        output.resize(w, h, 0.0);
        let src = input.data();
        let r = self.radius;
        let n = 2 * r + 1;
        let inv = RANGE_LUT as f32 / (RANGE_CUT * self.sigma_range);
        let simd = simd && avx2_available();
        output
            .data_mut()
            .par_chunks_mut(w)
            .enumerate()
            .for_each(|(v, row)| {
                // the pixels whose whole window row lies inside the image, 8 at a time
                let mut vector_end = 0;
                #[cfg(target_arch = "x86_64")]
                if simd {
                    let mut u = r;
                    while u + 8 + r <= w {
                        // SAFETY: AVX2 is available; r <= u and u + 8 + r <= w
                        unsafe { self.apply8_avx2(src, w, h, v, u, inv, &mut row[u..u + 8]) };
                        u += 8;
                    }
                    vector_end = u;
                }
                let _ = simd;
                for (u, out) in row.iter_mut().enumerate() {
                    if u >= r && u < vector_end {
                        continue;
                    }
                    let z0 = src[v * w + u];
                    if !(z0 > 0.0 && z0.is_finite()) {
                        *out = 0.0;
                        continue;
                    }
                    let (mut num, mut den) = (0f32, 0f32);
                    let v0 = v.saturating_sub(r);
                    let v1 = (v + r).min(h - 1);
                    let u0 = u.saturating_sub(r);
                    let u1 = (u + r).min(w - 1);
                    for vv in v0..=v1 {
                        let srow = &src[vv * w..vv * w + w];
                        let krow = &self.spatial[(vv + r - v) * n..(vv + r - v + 1) * n];
                        let krow = &krow[u0 + r - u..=u1 + r - u];
                        for (&z, &ks) in srow[u0..=u1].iter().zip(krow) {
                            // branch-free: invalid neighbours get an out-of-table difference
                            let zq = if z > 0.0 && z < FAR { z } else { FAR };
                            let idx = (((zq - z0).abs() * inv) as usize).min(RANGE_LUT);
                            let wgt = ks * self.range_lut[idx];
                            num += wgt * zq;
                            den += wgt;
                        }
                    }
                    *out = num / den;
                }
            });
    }

    /// [`BilateralFilter::apply`] for the 8 pixels `u..u + 8` of row `v`, whose windows lie
    /// inside the image horizontally (`r <= u`, `u + 8 + r <= w`): the same taps in the same
    /// order per lane (no FMA; the table index clamped before the truncation, which gives the
    /// same index), so the same sums.
    ///
    /// # Safety
    /// The CPU must support AVX2.
    #[cfg(target_arch = "x86_64")]
    #[target_feature(enable = "avx2")]
    #[allow(clippy::too_many_arguments)]
    unsafe fn apply8_avx2(
        &self,
        src: &[f32],
        w: usize,
        h: usize,
        v: usize,
        u: usize,
        inv: f32,
        out: &mut [f32],
    ) {
        use std::arch::x86_64::*;
        let r = self.radius;
        let n = 2 * r + 1;
        assert!(u >= r && u + 8 + r <= w && out.len() == 8 && src.len() >= w * h);
        assert!(self.range_lut.len() == RANGE_LUT + 1);
        // SAFETY (loads): 8 floats of row v (or vv) from u (or u - r + dx <= w - 8)
        let z0 = unsafe { _mm256_loadu_ps(src.as_ptr().add(v * w + u)) };
        let zero = _mm256_setzero_ps();
        let far = _mm256_set1_ps(FAR);
        let abs_mask = _mm256_castsi256_ps(_mm256_set1_epi32(i32::MAX));
        let inv = _mm256_set1_ps(inv);
        let top = _mm256_set1_ps(RANGE_LUT as f32);
        let (mut num, mut den) = (zero, zero);
        let v0 = v.saturating_sub(r);
        let v1 = (v + r).min(h - 1);
        for vv in v0..=v1 {
            let krow = &self.spatial[(vv + r - v) * n..(vv + r - v + 1) * n];
            let base = src.as_ptr().wrapping_add(vv * w + u - r);
            for (dx, &ks) in krow.iter().enumerate() {
                let z = unsafe { _mm256_loadu_ps(base.add(dx)) };
                let valid = _mm256_and_ps(
                    _mm256_cmp_ps::<_CMP_GT_OQ>(z, zero),
                    _mm256_cmp_ps::<_CMP_LT_OQ>(z, far),
                );
                let zq = _mm256_blendv_ps(far, z, valid);
                let diff = _mm256_and_ps(_mm256_sub_ps(zq, z0), abs_mask);
                let idx = _mm256_cvttps_epi32(_mm256_min_ps(_mm256_mul_ps(diff, inv), top));
                // SAFETY: every index is in 0..=RANGE_LUT, inside the table
                let lut = unsafe { _mm256_i32gather_ps::<4>(self.range_lut.as_ptr(), idx) };
                let wgt = _mm256_mul_ps(_mm256_set1_ps(ks), lut);
                num = _mm256_add_ps(num, _mm256_mul_ps(wgt, zq));
                den = _mm256_add_ps(den, wgt);
            }
        }
        // invalid centres (not > 0, or not finite) give 0
        let centre_ok = _mm256_and_ps(
            _mm256_cmp_ps::<_CMP_GT_OQ>(z0, zero),
            _mm256_cmp_ps::<_CMP_LT_OQ>(_mm256_and_ps(z0, abs_mask), _mm256_set1_ps(f32::INFINITY)),
        );
        let res = _mm256_and_ps(_mm256_div_ps(num, den), centre_ok);
        // SAFETY: 8 floats into `out`
        unsafe { _mm256_storeu_ps(out.as_mut_ptr(), res) };
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::camera::PinholeCamera;

    #[test]
    fn depth_is_fx_b_over_d() {
        let cam = PinholeCamera::new(500.0, 500.0, 1.5, 0.5, 4, 2).unwrap();
        let calib = StereoCalibration::new(cam, 0.1).unwrap();
        let d = Image::from_vec(4, 2, vec![50.0, -1.0, 25.0, 0.0, 10.0, 100.0, 5.0, 1.0]).unwrap();
        let mut z = Image::filled(0, 0, 0.0);
        disparity_to_depth(&d, &calib, &mut z).unwrap();
        assert_eq!(z.data(), &[1.0, 0.0, 2.0, 0.0, 5.0, 0.5, 10.0, 50.0]);
    }

    #[test]
    fn vector_and_scalar_bilateral_agree() {
        // steps, noise, invalid pixels (0, NaN, inf) and a border strip: every lane case
        let (w, h) = (61, 23);
        let mut z = Image::filled(w, h, 0.0f32);
        let mut x = 7u32;
        for v in 0..h {
            for u in 0..w {
                x = x.wrapping_mul(1_664_525).wrapping_add(1_013_904_223);
                let base = if (u / 9 + v / 7) % 2 == 0 { 1.0 } else { 1.3 };
                let d = match x >> 28 {
                    0 => 0.0,
                    1 if u % 5 == 0 => f32::NAN,
                    1 if u % 5 == 1 => f32::INFINITY,
                    _ => base + (x >> 8) as f32 / (1u32 << 24) as f32 * 0.03,
                };
                z.set(u, v, d);
            }
        }
        for sigma in [1.0, 1.5, 3.0] {
            let f = BilateralFilter::new(sigma, 0.02).unwrap();
            let (mut a, mut b) = (Image::filled(0, 0, 0.0), Image::filled(0, 0, 0.0));
            f.apply_with(&z, &mut a, true);
            f.apply_with(&z, &mut b, false);
            let bits = |i: &Image<f32>| i.data().iter().map(|x| x.to_bits()).collect::<Vec<_>>();
            assert_eq!(bits(&a), bits(&b), "sigma {sigma}");
        }
    }

    #[test]
    fn bilateral_matches_the_direct_sum_and_keeps_edges() {
        let (w, h) = (24, 16);
        let mut z = Image::filled(w, h, 0.0f32);
        for v in 0..h {
            for u in 0..w {
                let base = if u < 12 { 1.0 } else { 1.5 };
                let noise = ((u * 7 + v * 13) % 11) as f32 * 1e-3;
                z.set(u, v, base + noise);
            }
        }
        z.set(3, 3, 0.0); // invalid
        let f = BilateralFilter::new(1.5, 0.02).unwrap();
        let mut out = Image::filled(0, 0, 0.0);
        f.apply(&z, &mut out);
        // direct evaluation of the defining sum at a few pixels
        for (u, v) in [(5usize, 5usize), (11, 8), (12, 8), (0, 0)] {
            let (mut num, mut den) = (0f64, 0f64);
            for vv in 0..h as i32 {
                for uu in 0..w as i32 {
                    let q = z.at(uu as usize, vv as usize);
                    if q <= 0.0 {
                        continue;
                    }
                    let wgt = f.weight(uu - u as i32, vv - v as i32, q - z.at(u, v)) as f64;
                    num += wgt * q as f64;
                    den += wgt;
                }
            }
            assert!(((num / den) as f32 - out.at(u, v)).abs() < 1e-5);
        }
        assert_eq!(out.at(3, 3), 0.0);
        // the 0.5 m edge survives: no mixing across it
        assert!((out.at(11, 8) - 1.0).abs() < 0.011);
        assert!((out.at(12, 8) - 1.5).abs() < 0.011);
        // the noise is reduced
        let var = |img: &Image<f32>| {
            let vals: Vec<f32> = (2..10)
                .flat_map(|v| (2..10).map(move |u| (u, v)))
                .filter(|&(u, v)| !(u == 3 && v == 3))
                .map(|(u, v)| img.at(u, v))
                .collect();
            let m = vals.iter().sum::<f32>() / vals.len() as f32;
            vals.iter().map(|x| (x - m).powi(2)).sum::<f32>() / vals.len() as f32
        };
        assert!(var(&out) < 0.5 * var(&z));
    }
}
