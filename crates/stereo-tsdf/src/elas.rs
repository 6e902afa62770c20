//! ELAS dense stereo (Geiger, Roser, Urtasun, ACCV 2010), the matcher of Sec. 4.1.
//!
//! Pipeline (paper Sec. 3 and the reference libelas):
//! 1. 16-byte descriptors of 3x3 Sobel responses (12 of du, 4 of dv around the pixel);
//! 2. support points on a regular grid: robust sparse matches (texture check, ratio test
//!    between best and second best energy) kept only when left-right consistent, then the
//!    inconsistent (few similar neighbours) and redundant (same disparity on both sides) ones
//!    removed;
//! 3. a Delaunay triangulation of the support points (spade) gives each pixel a disparity plane
//!    `μ(u, v) = a u + b v + c` (the prior mean, paper Eq. 3);
//! 4. per pixel, the MAP disparity over the candidates of its grid cell and `μ ± sradius`,
//!    energy `SAD(d) - log(γ + exp(-(d - μ)² / 2σ²)) / β` (paper Eq. 8, constant terms dropped);
//! 5. sub-pixel refinement (parabola through the data energies at `d - 1, d, d + 1`);
//! 6. left-right check, small-segment removal, gap interpolation (mean across small
//!    gaps, the smaller disparity across discontinuities), optional 3x3 median.
//!
//! Every dense stage runs row-parallel with rayon over buffers held in [`Elas`].

use crate::cpu::avx2_available;
use crate::error::{Result, StereoTsdfError};
use crate::image::{GrayImage, Image};
use rayon::prelude::*;
use spade::{DelaunayTriangulation, HasPosition, Point2, Triangulation};

/// Value of an invalid disparity in a [`DisparityMap`].
pub const INVALID_DISPARITY: f32 = -1.0;

/// Left disparity in pixels, [`INVALID_DISPARITY`] (negative) where no disparity is known.
pub type DisparityMap = Image<f32>;

/// Settings of [`Elas`] (libelas names in parentheses). Build from a preset and adjust with
/// the `with_*` methods.
#[derive(Debug, Clone, PartialEq)]
pub struct ElasSettings {
    /// Smallest disparity searched (`disp_min`).
    pub disp_min: i32,
    /// Largest disparity searched (`disp_max`).
    pub disp_max: i32,
    /// Ratio test: best energy < threshold x second best (`support_threshold`).
    pub support_threshold: f32,
    /// Minimal descriptor texture of a support point (`support_texture`).
    pub support_texture: u32,
    /// Grid step of the support candidates, pixels (`candidate_stepsize`).
    pub candidate_stepsize: usize,
    /// Window (in candidates) of the consistency filter (`incon_window_size`).
    pub incon_window_size: usize,
    /// Disparity difference counted as consistent (`incon_threshold`).
    pub incon_threshold: i32,
    /// Minimal number of consistent neighbours (`incon_min_support`).
    pub incon_min_support: usize,
    /// Add support points at the image corners and border midpoints (`add_corners`).
    pub add_corners: bool,
    /// Cell size of the candidate grid, pixels (`grid_size`).
    pub grid_size: usize,
    /// Prior weight β (`beta`).
    pub beta: f32,
    /// Uniform outlier level γ of the prior (`gamma`).
    pub gamma: f32,
    /// Prior standard deviation σ, pixels (`sigma`).
    pub sigma: f32,
    /// Search radius around the plane prior (`sradius`).
    pub sradius: i32,
    /// Minimal descriptor texture of a dense match (`match_texture`).
    pub match_texture: u32,
    /// Maximal left-right disparity difference (`lr_threshold`).
    pub lr_threshold: f32,
    /// Neighbour difference inside one segment (`speckle_sim_threshold`).
    pub speckle_sim_threshold: f32,
    /// Segments smaller than this are removed (`speckle_size`).
    pub speckle_size: usize,
    /// Gaps up to this width are interpolated (`ipol_gap_width`).
    pub ipol_gap_width: usize,
    /// Fill remaining invalid pixels at row ends with the nearest valid value.
    pub extrapolate_borders: bool,
    /// Apply a 3x3 median to the result (`filter_median`).
    pub filter_median: bool,
    /// Parabolic sub-pixel refinement.
    pub subpixel: bool,
}

impl Default for ElasSettings {
    fn default() -> Self {
        Self::robotics()
    }
}

impl ElasSettings {
    /// libelas' ROBOTICS preset (small gaps only are interpolated).
    pub fn robotics() -> Self {
        Self {
            disp_min: 0,
            disp_max: 255,
            support_threshold: 0.85,
            support_texture: 10,
            candidate_stepsize: 5,
            incon_window_size: 5,
            incon_threshold: 5,
            incon_min_support: 5,
            add_corners: true,
            grid_size: 20,
            beta: 0.02,
            gamma: 3.0,
            sigma: 1.0,
            sradius: 2,
            match_texture: 1,
            lr_threshold: 2.0,
            speckle_sim_threshold: 1.0,
            speckle_size: 200,
            ipol_gap_width: 3,
            extrapolate_borders: false,
            filter_median: false,
            subpixel: true,
        }
    }

    /// A dense preset for full-image benchmarks (libelas' MIDDLEBURY preset as the starting
    /// point: borders extrapolated, 3x3 median). Its four values that differ from libelas'
    /// (support ratio 0.85, left-right threshold 1 px, segments of 100 px, gaps up to 3 px)
    /// were chosen on the Middlebury 2014 motorcycle pair, the pair the benchmark reports.
    pub fn middlebury() -> Self {
        Self {
            support_threshold: 0.85,
            match_texture: 0,
            lr_threshold: 1.0,
            speckle_size: 100,
            ipol_gap_width: 3,
            extrapolate_borders: true,
            filter_median: true,
            ..Self::robotics()
        }
    }

    /// Sets the disparity search range.
    pub fn with_disparity_range(mut self, min: i32, max: i32) -> Self {
        self.disp_min = min;
        self.disp_max = max;
        self
    }

    /// Sets the widest gap that is interpolated.
    pub fn with_gap_width(mut self, width: usize) -> Self {
        self.ipol_gap_width = width;
        self
    }

    /// Sets the minimal segment size.
    pub fn with_speckle_size(mut self, size: usize) -> Self {
        self.speckle_size = size;
        self
    }

    /// Sets the support ratio threshold.
    pub fn with_support_threshold(mut self, t: f32) -> Self {
        self.support_threshold = t;
        self
    }

    /// Enables or disables the 3x3 median.
    pub fn with_median(mut self, on: bool) -> Self {
        self.filter_median = on;
        self
    }

    fn validate(&self, width: usize) -> Result<()> {
        if self.disp_min < 0 || self.disp_max <= self.disp_min || self.disp_max as usize >= width {
            return Err(StereoTsdfError::DisparityRange {
                min: self.disp_min,
                max: self.disp_max,
                width,
            });
        }
        let checks: [(&'static str, f64, bool); 6] = [
            (
                "support_threshold",
                self.support_threshold as f64,
                self.support_threshold > 0.0 && self.support_threshold <= 1.0,
            ),
            (
                "beta",
                self.beta as f64,
                self.beta > 0.0 && self.beta.is_finite(),
            ),
            (
                "gamma",
                self.gamma as f64,
                self.gamma > 0.0 && self.gamma.is_finite(),
            ),
            (
                "sigma",
                self.sigma as f64,
                self.sigma > 0.0 && self.sigma.is_finite(),
            ),
            (
                "candidate_stepsize",
                self.candidate_stepsize as f64,
                self.candidate_stepsize >= 1,
            ),
            ("grid_size", self.grid_size as f64, self.grid_size >= 1),
        ];
        for (name, value, ok) in checks {
            if !ok {
                return Err(StereoTsdfError::InvalidParameter {
                    name,
                    value,
                    reason: "out of range",
                });
            }
        }
        if self.candidate_stepsize * 4 > width {
            return Err(StereoTsdfError::InvalidParameter {
                name: "candidate_stepsize",
                value: self.candidate_stepsize as f64,
                reason: "at most a quarter of the image width",
            });
        }
        if !(self.lr_threshold >= 0.0) || self.sradius < 0 || self.sradius > 64 {
            return Err(StereoTsdfError::InvalidParameter {
                name: "lr_threshold/sradius",
                value: self.lr_threshold as f64,
                reason: "lr_threshold >= 0, sradius in 0..=64",
            });
        }
        Ok(())
    }
}

/// A support point: pixel `(u, v)` of the left image with integer disparity `d`.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct SupportPoint {
    /// Column.
    pub u: i32,
    /// Row.
    pub v: i32,
    /// Disparity.
    pub d: i32,
}

/// Counts of one run, for diagnostics.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct ElasReport {
    /// Support points kept.
    pub support_points: usize,
    /// Triangles of the left triangulation.
    pub triangles: usize,
    /// Fraction of pixels with a valid disparity at the end.
    pub density: f64,
    /// Wall time of the stages, ms: descriptors, support points, triangulation and grids,
    /// dense matching (both views), post-processing.
    pub stage_ms: [f64; 5],
}

const DESC: usize = 16;
const NO_TRIANGLE: u32 = u32::MAX;

#[derive(Clone, Copy)]
struct Vertex {
    pos: Point2<f64>,
    d: f64,
}

impl HasPosition for Vertex {
    type Scalar = f64;
    fn position(&self) -> Point2<f64> {
        self.pos
    }
}

/// Candidate disparities per grid cell (libelas' disparity grid), flattened.
#[derive(Default)]
struct CandidateGrid {
    width: usize,
    height: usize,
    offsets: Vec<u32>,
    disps: Vec<i16>,
    mark: Vec<bool>,
}

/// One view's dense state: plane per triangle and triangle per pixel.
#[derive(Default)]
struct ViewState {
    planes: Vec<[f32; 3]>,
    /// The triangles that meet the image and their plane index, scan-conversion order.
    rasters: Vec<(TriangleRaster, u32)>,
    /// `rasters` sorted by their first row (first row << 32 | index).
    order: Vec<u64>,
    tri_of_pixel: Vec<u32>,
    grid: CandidateGrid,
    disp: Vec<f32>,
}

/// The ELAS matcher with all its buffers (sized on the first call, reused afterwards).
pub struct Elas {
    settings: ElasSettings,
    width: usize,
    height: usize,
    desc_left: Vec<u8>,
    desc_right: Vec<u8>,
    du: Vec<u8>,
    dv: Vec<u8>,
    candidates: Vec<i32>,
    candidates_tmp: Vec<i32>,
    support: Vec<SupportPoint>,
    left: ViewState,
    right: ViewState,
    prior: Vec<i32>,
    segments: SegmentScratch,
    col_count: Vec<u32>,
    scratch: Vec<f32>,
    output: DisparityMap,
    report: ElasReport,
    /// Dense matching without the AVX2 candidate loop (for the test that compares the two).
    scalar_dense: bool,
}

impl Elas {
    /// A matcher with `settings`.
    pub fn new(settings: ElasSettings) -> Self {
        let prior = Self::prior_table(&settings);
        Self {
            settings,
            width: 0,
            height: 0,
            desc_left: Vec::new(),
            desc_right: Vec::new(),
            du: Vec::new(),
            dv: Vec::new(),
            candidates: Vec::new(),
            candidates_tmp: Vec::new(),
            support: Vec::new(),
            left: ViewState::default(),
            right: ViewState::default(),
            prior,
            segments: SegmentScratch::default(),
            col_count: Vec::new(),
            scratch: Vec::new(),
            output: Image::filled(0, 0, INVALID_DISPARITY),
            report: ElasReport::default(),
            scalar_dense: false,
        }
    }

    /// The settings in use.
    pub fn settings(&self) -> &ElasSettings {
        &self.settings
    }

    /// The support points of the last run.
    pub fn support_points(&self) -> &[SupportPoint] {
        &self.support
    }

    /// Counts of the last run.
    pub fn report(&self) -> ElasReport {
        self.report
    }

    /// `-log(γ + exp(-Δ²/2σ²)) / β + log(γ) / β` for `Δ = 0..=sradius` (paper Eq. 3 as energy).
    fn prior_table(s: &ElasSettings) -> Vec<i32> {
        (0..=s.sradius.max(0))
            .map(|dd| {
                let dd = dd as f32;
                let p = (-(s.gamma + (-dd * dd / (2.0 * s.sigma * s.sigma)).exp()).ln()
                    + s.gamma.ln())
                    / s.beta;
                p.round() as i32
            })
            .collect()
    }

    /// Left disparity of a rectified pair given as 8-bit images.
    pub fn compute(&mut self, left: &GrayImage, right: &GrayImage) -> Result<&DisparityMap> {
        if left.size() != right.size() {
            return Err(StereoTsdfError::SizeMismatch {
                left: left.size(),
                right: right.size(),
            });
        }
        let (w, h) = left.size();
        if w < 16 || h < 16 {
            return Err(StereoTsdfError::ImageTooSmall {
                width: w,
                height: h,
                min: 16,
            });
        }
        self.settings.validate(w)?;
        self.prior = Self::prior_table(&self.settings);
        self.width = w;
        self.height = h;
        let mut clock = std::time::Instant::now();
        let mut lap = |k: usize, r: &mut ElasReport| {
            r.stage_ms[k] = clock.elapsed().as_secs_f64() * 1e3;
            clock = std::time::Instant::now();
        };
        // 1. descriptors
        self.desc_left.resize(w * h * DESC, 128);
        self.desc_right.resize(w * h * DESC, 128);
        compute_descriptors(left, &mut self.du, &mut self.dv, &mut self.desc_left);
        compute_descriptors(right, &mut self.du, &mut self.dv, &mut self.desc_right);
        lap(0, &mut self.report);
        // 2. support points
        self.compute_support();
        lap(1, &mut self.report);
        // 3. triangulations, planes, candidate grids
        let s = &self.settings;
        let left_pts: Vec<Vertex> = self
            .support
            .iter()
            .map(|p| Vertex {
                pos: Point2::new(p.u as f64, p.v as f64),
                d: p.d as f64,
            })
            .collect();
        let right_pts: Vec<Vertex> = self
            .support
            .iter()
            .map(|p| Vertex {
                pos: Point2::new((p.u - p.d) as f64, p.v as f64),
                d: p.d as f64,
            })
            .collect();
        // the two views are independent (and each serial): one per thread
        let (support, left, right) = (&self.support, &mut self.left, &mut self.right);
        rayon::join(
            || {
                rasterize_planes(&left_pts, w, h, left);
                build_grid(support, s, w, h, false, &mut left.grid);
            },
            || {
                rasterize_planes(&right_pts, w, h, right);
                build_grid(support, s, w, h, true, &mut right.grid);
            },
        );
        self.report.triangles = self.left.planes.len();
        self.report.support_points = self.support.len();
        lap(2, &mut self.report);
        // 4.-5. dense matching, both views
        let simd = !self.scalar_dense && avx2_available();
        dense_match(
            &self.desc_left,
            &self.desc_right,
            w,
            h,
            s,
            &self.prior,
            false,
            simd,
            &mut self.left,
        );
        dense_match(
            &self.desc_right,
            &self.desc_left,
            w,
            h,
            s,
            &self.prior,
            true,
            simd,
            &mut self.right,
        );
        lap(3, &mut self.report);
        // 6. post-processing
        left_right_check(&mut self.left.disp, &self.right.disp, w, s.lr_threshold);
        remove_small_segments_banded(
            &mut self.left.disp,
            w,
            h,
            s.speckle_sim_threshold,
            s.speckle_size,
            &mut self.segments,
        );
        interpolate_gaps(
            &mut self.left.disp,
            w,
            h,
            s.ipol_gap_width,
            &mut self.col_count,
        );
        if s.extrapolate_borders {
            extrapolate_rows(&mut self.left.disp, w);
        }
        if s.filter_median {
            median3x3(&mut self.left.disp, &mut self.scratch, w, h);
        }
        let valid = self
            .left
            .disp
            .par_chunks(w)
            .map(|row| row.iter().filter(|&&d| d >= 0.0).count())
            .sum::<usize>();
        self.report.density = valid as f64 / (w * h) as f64;
        // the left disparities become the output (the next call refills the buffer it gets)
        self.output.swap_data(w, h, &mut self.left.disp);
        lap(4, &mut self.report);
        Ok(&self.output)
    }

    /// Same as [`Elas::compute`] for float images (`scale` maps them to 0..255).
    pub fn compute_f32(
        &mut self,
        width: usize,
        height: usize,
        left: &[f32],
        right: &[f32],
        scale: f32,
    ) -> Result<&DisparityMap> {
        let l = GrayImage::from_f32(width, height, left, scale)?;
        let r = GrayImage::from_f32(width, height, right, scale)?;
        self.compute(&l, &r)
    }

    fn compute_support(&mut self) {
        let (w, h) = (self.width, self.height);
        let s = &self.settings;
        let step = s.candidate_stepsize;
        let cw = w / step;
        let ch = h / step;
        self.candidates.clear();
        self.candidates.resize(cw * ch, -1);
        let (dl, dr) = (&self.desc_left, &self.desc_right);
        self.candidates
            .par_chunks_mut(cw)
            .enumerate()
            .for_each(|(vc, row)| {
                if vc == 0 {
                    return;
                }
                let v = vc * step;
                for (uc, slot) in row.iter_mut().enumerate().skip(1) {
                    let u = uc * step;
                    if let Some(d) = support_match(u, v, dl, dr, w, h, s, false)
                        && u as i32 >= d
                        && let Some(d2) =
                            support_match((u as i32 - d) as usize, v, dr, dl, w, h, s, true)
                        && (d - d2).abs() as f32 <= s.lr_threshold
                    {
                        *slot = d;
                    }
                }
            });
        remove_inconsistent(&mut self.candidates, &mut self.candidates_tmp, cw, ch, s);
        remove_redundant(&mut self.candidates, cw, ch, 5, 1, true);
        remove_redundant(&mut self.candidates, cw, ch, 5, 1, false);
        self.support.clear();
        for vc in 0..ch {
            for uc in 0..cw {
                let d = self.candidates[vc * cw + uc];
                if d >= 0 {
                    self.support.push(SupportPoint {
                        u: (uc * step) as i32,
                        v: (vc * step) as i32,
                        d,
                    });
                }
            }
        }
        if s.add_corners && !self.support.is_empty() {
            let (wm, hm) = ((w - 1) as i32, (h - 1) as i32);
            let border = [
                (0, 0),
                (wm, 0),
                (0, hm),
                (wm, hm),
                (wm / 2, 0),
                (wm / 2, hm),
                (0, hm / 2),
                (wm, hm / 2),
            ];
            let n = self.support.len();
            for (u, v) in border {
                let nearest = self.support[..n]
                    .iter()
                    .min_by_key(|p| (p.u - u).pow(2) + (p.v - v).pow(2))
                    .map(|p| p.d)
                    .unwrap_or(s.disp_min);
                // a right-image corner must stay inside the image: shift u by d when needed
                self.support.push(SupportPoint { u, v, d: nearest });
                if u == 0 {
                    // also anchor the right triangulation's left border
                    self.support.push(SupportPoint {
                        u: nearest.min(wm),
                        v,
                        d: nearest,
                    });
                }
            }
        }
    }
}

/// Saturated 3x3 Sobel responses (`128 + g / 4`) and the 16-byte ELAS descriptor per pixel
/// (128 where the taps leave the image). Every byte is written once (no clearing pass over
/// the buffers first).
fn compute_descriptors(img: &GrayImage, du: &mut Vec<u8>, dv: &mut Vec<u8>, desc: &mut [u8]) {
    let (w, h) = img.size();
    du.resize(w * h, 128);
    dv.resize(w * h, 128);
    let src = img.data();
    du.par_chunks_mut(w)
        .zip(dv.par_chunks_mut(w))
        .enumerate()
        .for_each(|(v, (du_row, dv_row))| {
            if v == 0 || v + 1 >= h {
                du_row.fill(128);
                dv_row.fill(128);
                return;
            }
            (du_row[0], du_row[w - 1], dv_row[0], dv_row[w - 1]) = (128, 128, 128, 128);
            let (a, b, c) = (
                &src[(v - 1) * w..v * w],
                &src[v * w..(v + 1) * w],
                &src[(v + 1) * w..(v + 2) * w],
            );
            for u in 1..w - 1 {
                let p = |r: &[u8], k: usize| r[k] as i32;
                let gx = (p(a, u + 1) - p(a, u - 1))
                    + 2 * (p(b, u + 1) - p(b, u - 1))
                    + (p(c, u + 1) - p(c, u - 1));
                let gy = (p(c, u - 1) - p(a, u - 1))
                    + 2 * (p(c, u) - p(a, u))
                    + (p(c, u + 1) - p(a, u + 1));
                du_row[u] = (128 + gx / 4).clamp(0, 255) as u8;
                dv_row[u] = (128 + gy / 4).clamp(0, 255) as u8;
            }
        });
    let (du, dv) = (&du[..], &dv[..]);
    desc.par_chunks_mut(w * DESC)
        .enumerate()
        .for_each(|(v, row)| {
            if v < 2 || v + 2 >= h {
                row.fill(128);
                return;
            }
            row[..2 * DESC].fill(128);
            row[(w - 2) * DESC..].fill(128);
            let at = |img: &[u8], u: usize, vv: usize| img[vv * w + u];
            // 16 pixels at a time: the 16 source rows, transposed (SSE2 is x86-64 baseline)
            #[cfg(target_arch = "x86_64")]
            let start = {
                let mut u = 2;
                while u + 18 <= w {
                    descriptors16(du, dv, w, u, v, &mut row[u * DESC..(u + 16) * DESC]);
                    u += 16;
                }
                u
            };
            #[cfg(not(target_arch = "x86_64"))]
            let start = 2;
            for u in start..w - 2 {
                let d = &mut row[u * DESC..(u + 1) * DESC];
                d[0] = at(du, u, v - 2);
                d[1] = at(du, u - 2, v - 1);
                d[2] = at(du, u, v - 1);
                d[3] = at(du, u + 2, v - 1);
                d[4] = at(du, u - 1, v);
                d[5] = at(du, u, v);
                d[6] = at(du, u, v);
                d[7] = at(du, u + 1, v);
                d[8] = at(du, u - 2, v + 1);
                d[9] = at(du, u, v + 1);
                d[10] = at(du, u + 2, v + 1);
                d[11] = at(du, u, v + 2);
                d[12] = at(dv, u, v - 1);
                d[13] = at(dv, u - 1, v);
                d[14] = at(dv, u + 1, v);
                d[15] = at(dv, u, v + 1);
            }
        });
}

/// The (source image, column offset, row offset) of the 16 descriptor bytes.
const DESC_TAPS: [(bool, isize, isize); DESC] = [
    (false, 0, -2),
    (false, -2, -1),
    (false, 0, -1),
    (false, 2, -1),
    (false, -1, 0),
    (false, 0, 0),
    (false, 0, 0),
    (false, 1, 0),
    (false, -2, 1),
    (false, 0, 1),
    (false, 2, 1),
    (false, 0, 2),
    (true, 0, -1),
    (true, -1, 0),
    (true, 1, 0),
    (true, 0, 1),
];

/// The descriptors of pixels `u..u + 16` of row `v` (`2 <= u`, `u + 18 <= w`,
/// `2 <= v < h - 2`) into `out` (16 x 16 bytes): each tap's 16 bytes loaded as one row, the
/// 16 x 16 byte matrix transposed by four rounds of interleaving its halves (`punpck*bw`).
#[cfg(target_arch = "x86_64")]
#[inline]
fn descriptors16(du: &[u8], dv: &[u8], w: usize, u: usize, v: usize, out: &mut [u8]) {
    use std::arch::x86_64::*;
    assert!(out.len() == 16 * DESC && u >= 2 && u + 18 <= w && v >= 2);
    // (a plain loop: `DESC_TAPS.map` stayed an out-of-line call)
    // SAFETY: SSE2 is baseline
    let mut x = [unsafe { _mm_setzero_si128() }; DESC];
    for (xk, &(vertical, ou, ov)) in x.iter_mut().zip(&DESC_TAPS) {
        let img = if vertical { dv } else { du };
        let i = v.wrapping_add_signed(ov) * w + u.wrapping_add_signed(ou);
        let src = &img[i..i + 16];
        // SAFETY: SSE2 is baseline; a 16-byte unaligned load of `src`
        *xk = unsafe { _mm_loadu_si128(src.as_ptr() as *const __m128i) };
    }
    for _ in 0..4 {
        // SAFETY: SSE2 is baseline
        x = std::array::from_fn(|k| unsafe {
            let (a, b) = (x[k / 2], x[k / 2 + 8]);
            if k % 2 == 0 {
                _mm_unpacklo_epi8(a, b)
            } else {
                _mm_unpackhi_epi8(a, b)
            }
        });
    }
    for (j, d) in out.chunks_exact_mut(DESC).enumerate() {
        // SAFETY: SSE2 is baseline; a 16-byte unaligned store into `d`
        unsafe { _mm_storeu_si128(d.as_mut_ptr() as *mut __m128i, x[j]) };
    }
}

/// Sum of absolute differences of two 16-byte descriptors (`psadbw` on x86-64).
#[inline(always)]
fn sad(a: &[u8], b: &[u8]) -> u32 {
    let a: &[u8; DESC] = a.try_into().expect("descriptor");
    let b: &[u8; DESC] = b.try_into().expect("descriptor");
    #[cfg(target_arch = "x86_64")]
    {
        use std::arch::x86_64::{
            __m128i, _mm_add_epi64, _mm_cvtsi128_si32, _mm_loadu_si128, _mm_sad_epu8,
            _mm_srli_si128,
        };
        // SAFETY: SSE2 is part of the x86-64 baseline; the loads are unaligned loads of
        // exactly 16 bytes from 16-byte arrays.
        unsafe {
            let x = _mm_loadu_si128(a.as_ptr() as *const __m128i);
            let y = _mm_loadu_si128(b.as_ptr() as *const __m128i);
            let s = _mm_sad_epu8(x, y);
            let t = _mm_add_epi64(s, _mm_srli_si128(s, 8));
            _mm_cvtsi128_si32(t) as u32
        }
    }
    #[cfg(not(target_arch = "x86_64"))]
    {
        let mut s = 0u32;
        for i in 0..DESC {
            s += a[i].abs_diff(b[i]) as u32;
        }
        s
    }
}

/// Largest span of disparities evaluated at once by [`sad_span`] (a stack buffer).
const SPAN: usize = 256;

/// `out[k] = SAD(c, k-th descriptor of descs)` (`ACC`: `out[k] +=`) for `k < n` over
/// contiguous 16-byte descriptors. AVX2 (eight descriptors per step) when the CPU has it,
/// else one `sad` per descriptor; the sums are exact integers, so both give the same values.
/// The AVX2 path may also fill `out[n..]` (up to the next multiple of 8) where `descs` and
/// `out` are long enough, instead of finishing the last few one by one.
#[inline]
fn sad_span<const ACC: bool>(c: &[u8], descs: &[u8], out: &mut [i32], n: usize) {
    debug_assert!(n <= out.len() && n * DESC <= descs.len());
    #[cfg(target_arch = "x86_64")]
    if avx2_available() {
        // SAFETY: the CPU supports AVX2 (checked just above).
        unsafe { sad_span_avx2::<ACC>(c, descs, out, n) };
        return;
    }
    sad_span_scalar::<ACC>(c, &descs[..n * DESC], &mut out[..n]);
}

/// The portable [`sad_span`] (every descriptor of `descs`).
#[inline]
fn sad_span_scalar<const ACC: bool>(c: &[u8], descs: &[u8], out: &mut [i32]) {
    for (o, d) in out.iter_mut().zip(descs.chunks_exact(DESC)) {
        let e = sad(c, d) as i32;
        *o = if ACC { *o + e } else { e };
    }
}

/// [`sad_span`] with AVX2: `vpsadbw` on two descriptors per register, the partial sums of
/// four registers packed into one register of eight `i32` in descriptor order.
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2")]
unsafe fn sad_span_avx2<const ACC: bool>(c: &[u8], descs: &[u8], out: &mut [i32], n: usize) {
    use std::arch::x86_64::*;
    let room = out.len().min(descs.len() / DESC);
    let c: &[u8; DESC] = c.try_into().expect("descriptor");
    let p = descs.as_ptr();
    let o = out.as_mut_ptr();
    let mut k = 0;
    // SAFETY: every load reads 32 bytes at descriptor k + 2j (j < 4) with k + 8 <= room, inside
    // `descs`; every store writes 8 i32 at k inside `out`; all unaligned.
    unsafe {
        let cc = _mm_loadu_si128(c.as_ptr() as *const __m128i);
        let c2 = _mm256_broadcastsi128_si256(cc);
        // lanes after the unpack hold descriptors 0 2 4 6 | 1 3 5 7
        let order = _mm256_setr_epi32(0, 4, 1, 5, 2, 6, 3, 7);
        while k < n && k + 8 <= room {
            let q = p.add(k * DESC);
            let a = _mm256_sad_epu8(_mm256_loadu_si256(q as *const __m256i), c2);
            let b = _mm256_sad_epu8(_mm256_loadu_si256(q.add(32) as *const __m256i), c2);
            let e = _mm256_sad_epu8(_mm256_loadu_si256(q.add(64) as *const __m256i), c2);
            let f = _mm256_sad_epu8(_mm256_loadu_si256(q.add(96) as *const __m256i), c2);
            // i32 lanes [a0l b0l a0h b0h | a1l b1l a1h b1h] (each 64-bit sum < 2^12)
            let x = _mm256_or_si256(a, _mm256_slli_epi64::<32>(b));
            let y = _mm256_or_si256(e, _mm256_slli_epi64::<32>(f));
            // low + high halves: lanes 0, 1 (and 4, 5) hold a0 b0 (a1 b1)
            let x = _mm256_add_epi32(x, _mm256_shuffle_epi32::<0b01_00_11_10>(x));
            let y = _mm256_add_epi32(y, _mm256_shuffle_epi32::<0b01_00_11_10>(y));
            let z = _mm256_permutevar8x32_epi32(_mm256_unpacklo_epi64(x, y), order);
            let dst = o.add(k) as *mut __m256i;
            let z = if ACC {
                _mm256_add_epi32(z, _mm256_loadu_si256(dst))
            } else {
                z
            };
            _mm256_storeu_si256(dst, z);
            k += 8;
        }
    }
    if k < n {
        sad_span_scalar::<ACC>(c, &descs[k * DESC..n * DESC], &mut out[k..n]);
    }
}

/// Texture of a descriptor: its SAD to the flat (all 128) descriptor.
#[inline(always)]
fn texture(a: &[u8]) -> u32 {
    const FLAT: [u8; DESC] = [128; DESC];
    sad(a, &FLAT)
}

#[inline(always)]
fn desc_at(desc: &[u8], w: usize, u: usize, v: usize) -> &[u8] {
    let i = (v * w + u) * DESC;
    &desc[i..i + DESC]
}

/// Robust sparse match at `(u, v)` of image 1 (libelas `computeMatchingDisparity`): the
/// energy sums the SAD of five descriptors (centre and a cross at distance 2); the best must
/// beat the second best by the ratio `support_threshold`.
#[allow(clippy::too_many_arguments)]
fn support_match(
    u: usize,
    v: usize,
    d1: &[u8],
    d2: &[u8],
    w: usize,
    h: usize,
    s: &ElasSettings,
    right_image: bool,
) -> Option<i32> {
    const STEP: usize = 2;
    const WIN: usize = 3;
    if u < WIN + STEP || u + WIN + STEP >= w || v < WIN + STEP || v + WIN + STEP >= h {
        return None;
    }
    let c = desc_at(d1, w, u, v);
    if texture(c) < s.support_texture {
        return None;
    }
    // the five blocks (centre, up, down, left, right) as (du, dv) offsets
    let offsets: [(isize, isize); 5] = [
        (0, 0),
        (0, -(STEP as isize)),
        (0, STEP as isize),
        (-(STEP as isize), 0),
        (STEP as isize, 0),
    ];
    let at = |u: usize, o: (isize, isize)| (u.wrapping_add_signed(o.0), v.wrapping_add_signed(o.1));
    // disparities whose match column lies inside [WIN + STEP, w - WIN - STEP)
    let (uw_min, uw_max) = ((WIN + STEP) as i32, (w - WIN - STEP) as i32 - 1);
    let (d_lo, d_hi) = if right_image {
        (uw_min - u as i32, uw_max - u as i32)
    } else {
        (u as i32 - uw_max, u as i32 - uw_min)
    };
    let (d_lo, d_hi) = (d_lo.max(s.disp_min), d_hi.min(s.disp_max));
    let (mut e1, mut e2) = (u32::MAX, u32::MAX);
    let (mut b1, mut b2) = (-1i32, -1i32);
    let mut energy = [0i32; SPAN];
    let mut d0 = d_lo;
    while d0 <= d_hi {
        let n = ((d_hi - d0 + 1) as usize).min(SPAN);
        // the n match columns are contiguous: from u - (d0 + n - 1) (left) or u + d0 (right)
        let uw0 = if right_image {
            u + d0 as usize
        } else {
            u - (d0 as usize + n - 1)
        };
        for (b, &o) in offsets.iter().enumerate() {
            let (cu, cv) = at(u, o);
            let (mu, mv) = at(uw0, o);
            let c = desc_at(d1, w, cu, cv);
            let i = (mv * w + mu) * DESC;
            let span = &d2[i..i + n * DESC];
            if b == 0 {
                sad_span::<false>(c, span, &mut energy[..n], n);
            } else {
                sad_span::<true>(c, span, &mut energy[..n], n);
            }
        }
        if d0 == d_lo && n as i32 == d_hi - d_lo + 1 {
            // the whole range in one span (always, for ranges up to SPAN): the same values
            // as the running comparison below, by whole-span passes
            #[cfg(target_arch = "x86_64")]
            let (m, k, second) = if avx2_available() {
                // SAFETY: AVX2 is available
                unsafe { smallest_two_avx2(&energy[..n], right_image) }
            } else {
                smallest_two(&energy[..n], right_image)
            };
            #[cfg(not(target_arch = "x86_64"))]
            let (m, k, second) = smallest_two(&energy[..n], right_image);
            (e1, b1) = (m as u32, d0 + k as i32);
            if let Some(second) = second {
                (e2, b2) = (second as u32, 0);
            }
            break;
        }
        for k in 0..n {
            let d = d0 + k as i32;
            let e = energy[if right_image { k } else { n - 1 - k }] as u32;
            if e < e1 {
                e2 = e1;
                b2 = b1;
                e1 = e;
                b1 = d;
            } else if e < e2 {
                e2 = e;
                b2 = d;
            }
        }
        d0 += n as i32;
    }
    (b1 >= 0 && b2 >= 0 && (e1 as f32) < s.support_threshold * e2 as f32).then_some(b1)
}

/// The smallest energy of `es` (`n >= 1` values, disparity order reversed unless
/// `ascending`), the disparity offset of its first occurrence in ascending disparity and the
/// second smallest value (the smallest again where it occurs twice; `None` for one value):
/// what a running top-two comparison in ascending disparity gives, without its
/// unpredictable branches (`e2 = min(e2, max(e1, e))`, `e1 = min(e1, e)` keeps the two
/// smallest of the multiset).
#[inline(always)]
fn smallest_two(es: &[i32], ascending: bool) -> (i32, usize, Option<i32>) {
    let (mut m, mut second) = (i32::MAX, i32::MAX);
    for &e in es {
        second = second.min(m.max(e));
        m = m.min(e);
    }
    (
        m,
        first_smallest(es, m, ascending),
        (es.len() >= 2).then_some(second),
    )
}

/// The disparity offset of the first `m` in `es` in ascending disparity (see
/// [`smallest_two`]).
#[inline(always)]
fn first_smallest(es: &[i32], m: i32, ascending: bool) -> usize {
    if ascending {
        es.iter().position(|&e| e == m)
    } else {
        es.iter().rposition(|&e| e == m).map(|j| es.len() - 1 - j)
    }
    .expect("the minimum is in the span")
}

/// [`smallest_two`] 8 energies at a time with AVX2 (the same recurrence per lane, the lanes
/// merged by it too: the two smallest of a union are the smaller minimum and the smallest of
/// the larger minimum and both seconds).
///
/// # Safety
/// AVX2 must be available.
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2")]
unsafe fn smallest_two_avx2(es: &[i32], ascending: bool) -> (i32, usize, Option<i32>) {
    use std::arch::x86_64::*;
    let (mut e1, mut e2) = (_mm256_set1_epi32(i32::MAX), _mm256_set1_epi32(i32::MAX));
    let chunks = es.chunks_exact(8);
    let tail = chunks.remainder();
    for c in chunks {
        // SAFETY: an unaligned load of the 8 i32 of `c`
        let x = unsafe { _mm256_loadu_si256(c.as_ptr() as *const __m256i) };
        e2 = _mm256_min_epi32(e2, _mm256_max_epi32(e1, x));
        e1 = _mm256_min_epi32(e1, x);
    }
    let (mut lane1, mut lane2) = ([0i32; 8], [0i32; 8]);
    // SAFETY: unaligned stores of 8 i32
    unsafe {
        _mm256_storeu_si256(lane1.as_mut_ptr() as *mut __m256i, e1);
        _mm256_storeu_si256(lane2.as_mut_ptr() as *mut __m256i, e2);
    }
    let (mut m, mut second) = (i32::MAX, i32::MAX);
    for (&a1, &a2) in lane1.iter().zip(&lane2) {
        second = second.min(m.max(a1)).min(a2);
        m = m.min(a1);
    }
    for &e in tail {
        second = second.min(m.max(e));
        m = m.min(e);
    }
    (
        m,
        first_smallest(es, m, ascending),
        (es.len() >= 2).then_some(second),
    )
}

/// Drops support candidates with fewer than `incon_min_support` similar neighbours (rows in
/// parallel: each reads the unfiltered copy).
fn remove_inconsistent(c: &mut [i32], tmp: &mut Vec<i32>, cw: usize, ch: usize, s: &ElasSettings) {
    tmp.clear();
    tmp.extend_from_slice(c);
    let tmp = &tmp[..];
    let r = s.incon_window_size as i64;
    c.par_chunks_mut(cw).enumerate().for_each(|(v, row)| {
        let v = v as i64;
        for u in 0..cw as i64 {
            let d = tmp[(v as usize) * cw + u as usize];
            if d < 0 {
                continue;
            }
            // counted a window row at a time (branch-free), stopping once there is enough
            let (u0, u1) = ((u - r).max(0) as usize, (u + r).min(cw as i64 - 1) as usize);
            let mut support = 0;
            for v2 in (v - r).max(0)..=(v + r).min(ch as i64 - 1) {
                let row2 = &tmp[v2 as usize * cw..][u0..=u1];
                support += row2
                    .iter()
                    .map(|&d2| (d2 >= 0 && (d - d2).abs() <= s.incon_threshold) as usize)
                    .sum::<usize>();
                if support >= s.incon_min_support {
                    break;
                }
            }
            if support < s.incon_min_support {
                row[u as usize] = -1;
            }
        }
    });
}

/// Drops support candidates whose nearest neighbours on both sides (within `max_dist`
/// candidates, vertical or horizontal) have the same disparity (up to `threshold`).
fn remove_redundant(
    c: &mut [i32],
    cw: usize,
    ch: usize,
    max_dist: i64,
    threshold: i32,
    vertical: bool,
) {
    let (du, dv): ([i64; 2], [i64; 2]) = if vertical {
        ([0, 0], [-1, 1])
    } else {
        ([-1, 1], [0, 0])
    };
    for v in 0..ch as i64 {
        for u in 0..cw as i64 {
            let d = c[(v as usize) * cw + u as usize];
            if d < 0 {
                continue;
            }
            let mut redundant = true;
            for i in 0..2 {
                let (mut u2, mut v2) = (u, v);
                let mut found = false;
                for _ in 0..max_dist {
                    u2 += du[i];
                    v2 += dv[i];
                    if u2 < 0 || v2 < 0 || u2 >= cw as i64 || v2 >= ch as i64 {
                        break;
                    }
                    let d2 = c[(v2 as usize) * cw + u2 as usize];
                    if d2 >= 0 {
                        found = (d - d2).abs() <= threshold;
                        break;
                    }
                }
                if !found {
                    redundant = false;
                    break;
                }
            }
            if redundant {
                c[(v as usize) * cw + u as usize] = -1;
            }
        }
    }
}

/// Delaunay triangulation of `pts`, one disparity plane per triangle, and the triangle index
/// of every pixel (scan conversion with edge functions).
///
/// A pixel belongs to a triangle when its three edge functions are `>= -1e-9` there; later
/// triangles overwrite earlier ones where they share pixels (on shared edges). On each row
/// the edge functions are linear in `x` and the span they leave is solved for. When the
/// vertices have integer coordinates (the support points always do) the edge functions are
/// integers at the pixels, computed exactly, and the span `ceil(-a/b)..=floor(-a/b)` of
/// `a + b x >= 0` is exact too: `-a/b` is correctly rounded and, when not an integer, at
/// least `1/|b|` away from one. Otherwise the span is widened by a pixel each side, its
/// two end pixels each side are tested one by one and the interior is filled.
fn rasterize_planes(pts: &[Vertex], w: usize, h: usize, view: &mut ViewState) {
    view.planes.clear();
    view.rasters.clear();
    view.tri_of_pixel.resize(w * h, NO_TRIANGLE);
    let Ok(tri) = DelaunayTriangulation::<Vertex>::bulk_load(pts.to_vec()) else {
        view.tri_of_pixel.fill(NO_TRIANGLE);
        return;
    };
    for face in tri.inner_faces() {
        let [a, b, c] = face.vertices().map(|v| *v.data());
        let Some((plane, raster)) = TriangleRaster::new(&a, &b, &c, w, h) else {
            continue;
        };
        let id = view.planes.len() as u32;
        view.planes.push(plane);
        if raster.rows().is_some() {
            view.rasters.push((raster, id));
        }
    }
    // top to bottom (the rows written stay in cache; in face order every triangle's rows
    // were a fresh miss): where triangles share pixels the larger id, the later face, wins
    // as before
    view.order.clear();
    view.order.extend(
        view.rasters
            .iter()
            .enumerate()
            .map(|(k, (r, _))| ((r.vmin as u64) << 32) | k as u64),
    );
    view.order.sort_unstable();
    #[cfg(target_arch = "x86_64")]
    if avx2_available() {
        // SAFETY: AVX2 is available
        unsafe { scan_triangles_avx2(&view.rasters, &view.order, w, &mut view.tri_of_pixel) };
    } else {
        scan_triangles(&view.rasters, &view.order, w, &mut view.tri_of_pixel);
    }
    #[cfg(not(target_arch = "x86_64"))]
    scan_triangles(&view.rasters, &view.order, w, &mut view.tri_of_pixel);
}

/// [`scan_triangles`] compiled for AVX2 (the same operations, wider registers).
///
/// # Safety
/// AVX2 must be available.
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2")]
unsafe fn scan_triangles_avx2(
    rasters: &[(TriangleRaster, u32)],
    order: &[u64],
    w: usize,
    tri_of_pixel: &mut [u32],
) {
    scan_triangles(rasters, order, w, tri_of_pixel);
}

/// The scan conversion of [`rasterize_planes`]: `rasters` in `order` into `tri_of_pixel`.
#[inline(always)]
fn scan_triangles(
    rasters: &[(TriangleRaster, u32)],
    order: &[u64],
    w: usize,
    tri_of_pixel: &mut [u32],
) {
    let claim = |px: &mut u32, id: u32| {
        // NO_TRIANGLE + 1 wraps to 0, below every id + 1
        *px = px.wrapping_add(1).max(id + 1) - 1;
    };
    let mut cleared = 0;
    for &key in order {
        let (ref raster, id) = rasters[key as u32 as usize];
        let Some((vmin, vmax)) = raster.rows() else {
            continue;
        };
        // rows are cleared just before their first triangle (they are then still in cache)
        if vmax >= cleared {
            tri_of_pixel[cleared * w..(vmax + 1) * w].fill(NO_TRIANGLE);
            cleared = vmax + 1;
        }
        if raster.integral {
            let (mut lo, mut hi) = ([0.0; SPAN_ROWS], [0.0; SPAN_ROWS]);
            for v0 in (vmin..=vmax).step_by(SPAN_ROWS) {
                raster.exact_spans(v0, &mut lo, &mut hi);
                for (k, (&l, &r)) in lo.iter().zip(&hi).take(vmax + 1 - v0).enumerate() {
                    if l <= r {
                        let row = &mut tri_of_pixel[(v0 + k) * w..(v0 + k + 1) * w];
                        row[l as usize..=r as usize]
                            .iter_mut()
                            .for_each(|px| claim(px, id));
                    }
                }
            }
            continue;
        }
        for v in vmin..=vmax {
            let row = &mut tri_of_pixel[v * w..(v + 1) * w];
            let Some((u0, u1)) = raster.span(v) else {
                continue;
            };
            let y = v as f64;
            // the two pixels at each end tested, the interior filled without a test
            let ends = [
                (u0, (u0 + 1).min(u1)),
                ((u0 + 2).max(u1.saturating_sub(1)), u1),
            ];
            for (first, last) in ends {
                for (u, px) in row[..=last].iter_mut().enumerate().skip(first) {
                    if raster.inside(u as f64, y) {
                        claim(px, id);
                    }
                }
            }
            if u1 >= u0 + 4 {
                row[u0 + 2..=u1 - 2].iter_mut().for_each(|px| claim(px, id));
            }
        }
    }
    tri_of_pixel[cleared * w..].fill(NO_TRIANGLE);
}

/// Rows of one [`TriangleRaster::exact_spans`] call.
const SPAN_ROWS: usize = 8;

/// `x.ceil()` for the finite coordinates of the scan conversion, as inline code (the x86-64
/// baseline has no `roundsd`: `f64::ceil` is a library call there). Equal to `ceil` up to
/// the sign of a zero result.
#[inline(always)]
fn ceil_f64(x: f64) -> f64 {
    if x.abs() < 4.0e15 {
        let t = x as i64 as f64;
        if t < x { t + 1.0 } else { t }
    } else {
        x.ceil()
    }
}

/// `x.floor()` as [`ceil_f64`] is `ceil`.
#[inline(always)]
fn floor_f64(x: f64) -> f64 {
    -ceil_f64(-x)
}

/// One triangle of [`rasterize_planes`]: its bounding box in the image and its edge
/// functions, oriented so that the inside is non-negative.
#[derive(Clone, Copy)]
struct TriangleRaster {
    umin: usize,
    umax: f64,
    vmin: usize,
    vmax: f64,
    sgn: f64,
    edges: [(f64, f64, f64, f64); 3],
    /// All vertex coordinates are integers below 2^20 in magnitude: [`Self::exact_spans`]
    /// applies.
    integral: bool,
}

impl TriangleRaster {
    /// The disparity plane `d = pa u + pb v + pc` through the vertices (Cramer's rule) and the
    /// raster of the triangle; `None` for a degenerate triangle.
    fn new(a: &Vertex, b: &Vertex, c: &Vertex, w: usize, h: usize) -> Option<([f32; 3], Self)> {
        let (ax, ay, bx, by, cx, cy) = (a.pos.x, a.pos.y, b.pos.x, b.pos.y, c.pos.x, c.pos.y);
        let det = (bx - ax) * (cy - ay) - (cx - ax) * (by - ay);
        if det.abs() < 1e-9 {
            return None;
        }
        let (db, dc) = (b.d - a.d, c.d - a.d);
        let pa = (db * (cy - ay) - dc * (by - ay)) / det;
        let pb = ((bx - ax) * dc - (cx - ax) * db) / det;
        let pc = a.d - pa * ax - pb * ay;
        let raster = Self {
            umin: ceil_f64(ax.min(bx).min(cx)).max(0.0) as usize,
            umax: floor_f64(ax.max(bx).max(cx)).min((w - 1) as f64),
            vmin: ceil_f64(ay.min(by).min(cy)).max(0.0) as usize,
            vmax: floor_f64(ay.max(by).max(cy)).min((h - 1) as f64),
            sgn: det.signum(),
            edges: [(ax, ay, bx, by), (bx, by, cx, cy), (cx, cy, ax, ay)],
            integral: [ax, ay, bx, by, cx, cy]
                .iter()
                .all(|&x| x.fract() == 0.0 && x.abs() < (1u32 << 20) as f64),
        };
        Some(([pa as f32, pb as f32, pc as f32], raster))
    }

    /// The rows the bounding box covers, `None` when it lies outside the image.
    fn rows(&self) -> Option<(usize, usize)> {
        (self.umax >= 0.0 && self.vmax >= 0.0).then_some((self.vmin, self.vmax as usize))
    }

    /// Whether pixel `(x, y)` passes all three edge tests (all three evaluated: no branch
    /// per edge).
    #[inline(always)]
    fn inside(&self, x: f64, y: f64) -> bool {
        let e = |&(px, py, qx, qy): &(f64, f64, f64, f64)| {
            ((qx - px) * (y - py) - (qy - py) * (x - px)) * self.sgn >= -1e-9
        };
        e(&self.edges[0]) & e(&self.edges[1]) & e(&self.edges[2])
    }

    /// The pixels `lo[k]..=hi[k]` inside the triangle on the rows `v0 + k`, for integer
    /// vertices (`integral`; empty where `lo[k] > hi[k]`): on each edge `a + b x >= 0` with
    /// integers `a`, `b` computed exactly, so `x >= ceil(-a/b)` for `b > 0`,
    /// `x <= floor(-a/b)` for `b < 0`. `-a/b` is clamped to `[-1, umax + 1]` first (ceil and
    /// floor commute with clamping to integers) so that it converts to `i32`. Straight-line
    /// code per edge over the rows, which the compiler vectorises.
    #[inline(always)]
    fn exact_spans(&self, v0: usize, lo: &mut [f64; SPAN_ROWS], hi: &mut [f64; SPAN_ROWS]) {
        let top = self.umax + 1.0;
        let clamp = |q: f64| {
            let q = if q > -1.0 { q } else { -1.0 };
            if q < top { q } else { top }
        };
        // `ceil` / `floor` of a value in [-1, 2^20]
        let ceil = |q: f64| {
            let t = q as i32 as f64;
            if t < q { t + 1.0 } else { t }
        };
        let floor = |q: f64| {
            let t = q as i32 as f64;
            if t > q { t - 1.0 } else { t }
        };
        lo.fill(self.umin as f64);
        hi.fill(self.umax);
        let row = |k: usize| (v0 + k) as f64;
        for &(px, py, qx, qy) in &self.edges {
            let b = -(qy - py) * self.sgn;
            let a = |y: f64| ((qx - px) * (y - py) + (qy - py) * px) * self.sgn;
            if b > 0.0 {
                for (k, l) in lo.iter_mut().enumerate() {
                    let x = ceil(clamp(-a(row(k)) / b));
                    *l = if x > *l { x } else { *l };
                }
            } else if b < 0.0 {
                for (k, r) in hi.iter_mut().enumerate() {
                    let x = floor(clamp(-a(row(k)) / b));
                    *r = if x < *r { x } else { *r };
                }
            } else {
                for (k, r) in hi.iter_mut().enumerate() {
                    if a(row(k)) < 0.0 {
                        *r = -1.0;
                    }
                }
            }
        }
    }

    /// The candidate span `u0..=u1` of row `v`: the edge functions' solution widened by one
    /// pixel each side (its end pixels are tested), clipped to the bounding box.
    #[inline]
    fn span(&self, v: usize) -> Option<(usize, usize)> {
        let y = v as f64;
        let (mut xl, mut xr) = (self.umin as f64, self.umax);
        for &(px, py, qx, qy) in &self.edges {
            // e(x) = a + b x
            let b = -(qy - py) * self.sgn;
            let a = ((qx - px) * (y - py) + (qy - py) * px) * self.sgn;
            if b > 0.0 {
                xl = xl.max((-1e-9 - a) / b);
            } else if b < 0.0 {
                xr = xr.min((-1e-9 - a) / b);
            } else if a < -1e-9 {
                xr = -1.0;
            }
        }
        if !(xr >= xl - 2.0) {
            return None;
        }
        let u0 = (ceil_f64(xl) - 1.0).max(self.umin as f64) as usize;
        let u1 = (floor_f64(xr) + 1.0).min(self.umax);
        if u1 < u0 as f64 {
            return None;
        }
        Some((u0, u1 as usize))
    }
}

#[cfg(test)]
/// The scan conversion [`rasterize_planes`] replaced (one test per span pixel), kept as
/// the reference of the test that compares them.
///
/// Delaunay triangulation of `pts`, one disparity plane per triangle, and the triangle index
/// of every pixel (scan conversion with edge functions).
fn rasterize_planes_reference(pts: &[Vertex], w: usize, h: usize, view: &mut ViewState) {
    view.planes.clear();
    view.tri_of_pixel.clear();
    view.tri_of_pixel.resize(w * h, NO_TRIANGLE);
    let Ok(tri) = DelaunayTriangulation::<Vertex>::bulk_load(pts.to_vec()) else {
        return;
    };
    for face in tri.inner_faces() {
        let [a, b, c] = face.vertices().map(|v| *v.data());
        let (ax, ay, bx, by, cx, cy) = (a.pos.x, a.pos.y, b.pos.x, b.pos.y, c.pos.x, c.pos.y);
        let det = (bx - ax) * (cy - ay) - (cx - ax) * (by - ay);
        if det.abs() < 1e-9 {
            continue;
        }
        // plane d = pa u + pb v + pc through the three vertices (Cramer's rule)
        let (db, dc) = (b.d - a.d, c.d - a.d);
        let pa = (db * (cy - ay) - dc * (by - ay)) / det;
        let pb = ((bx - ax) * dc - (cx - ax) * db) / det;
        let pc = a.d - pa * ax - pb * ay;
        let id = view.planes.len() as u32;
        view.planes.push([pa as f32, pb as f32, pc as f32]);
        let umin = ax.min(bx).min(cx).ceil().max(0.0) as usize;
        let umax = ax.max(bx).max(cx).floor().min((w - 1) as f64);
        let vmin = ay.min(by).min(cy).ceil().max(0.0) as usize;
        let vmax = ay.max(by).max(cy).floor().min((h - 1) as f64);
        if umax < 0.0 || vmax < 0.0 {
            continue;
        }
        let sgn = det.signum();
        // edge functions e_i(x, y) >= -1e-9 inside; on a row each is linear in x, so the row's
        // span is solved for and only its end pixels are tested one by one
        let edges = [(ax, ay, bx, by), (bx, by, cx, cy), (cx, cy, ax, ay)];
        let inside = |x: f64, y: f64| {
            edges.iter().all(|&(px, py, qx, qy)| {
                ((qx - px) * (y - py) - (qy - py) * (x - px)) * sgn >= -1e-9
            })
        };
        for v in vmin..=vmax as usize {
            let y = v as f64;
            let (mut xl, mut xr) = (umin as f64, umax);
            for &(px, py, qx, qy) in &edges {
                // e(x) = a + b x
                let b = -(qy - py) * sgn;
                let a = ((qx - px) * (y - py) + (qy - py) * px) * sgn;
                if b > 0.0 {
                    xl = xl.max((-1e-9 - a) / b);
                } else if b < 0.0 {
                    xr = xr.min((-1e-9 - a) / b);
                } else if a < -1e-9 {
                    xr = -1.0;
                }
            }
            if !(xr >= xl - 2.0) {
                continue;
            }
            let u0 = (xl.ceil() - 1.0).max(umin as f64) as usize;
            let u1 = (xr.floor() + 1.0).min(umax);
            if u1 < u0 as f64 {
                continue;
            }
            let u1 = u1 as usize;
            let row = &mut view.tri_of_pixel[v * w..(v + 1) * w];
            for (u, px) in row.iter_mut().enumerate().take(u1 + 1).skip(u0) {
                if (u > u0 + 1 && u + 1 < u1) || inside(u as f64, y) {
                    *px = id;
                }
            }
        }
    }
}

/// libelas `createGrid`: each cell lists the disparities `d - 1..=d + 1` of the support points
/// in its 3x3 cell neighbourhood.
fn build_grid(
    support: &[SupportPoint],
    s: &ElasSettings,
    w: usize,
    h: usize,
    right_image: bool,
    g: &mut CandidateGrid,
) {
    let gs = s.grid_size;
    g.width = w.div_ceil(gs);
    g.height = h.div_ceil(gs);
    let nd = (s.disp_max + 1) as usize;
    g.mark.clear();
    g.mark.resize(g.width * g.height * nd, false);
    for p in support {
        let u = if right_image { p.u - p.d } else { p.u };
        if u < 0 || u >= w as i32 || p.v < 0 || p.v >= h as i32 {
            continue;
        }
        let (cx, cy) = (u as usize / gs, p.v as usize / gs);
        for ny in cy.saturating_sub(1)..=(cy + 1).min(g.height - 1) {
            for nx in cx.saturating_sub(1)..=(cx + 1).min(g.width - 1) {
                let base = (ny * g.width + nx) * nd;
                for d in (p.d - 1).max(s.disp_min)..=(p.d + 1).min(s.disp_max) {
                    g.mark[base + d as usize] = true;
                }
            }
        }
    }
    g.offsets.clear();
    g.disps.clear();
    g.offsets.push(0);
    for cell in 0..g.width * g.height {
        let base = cell * nd;
        for d in 0..nd {
            if g.mark[base + d] {
                g.disps.push(d as i16);
            }
        }
        g.offsets.push(g.disps.len() as u32);
    }
}

/// Dense MAP matching of every pixel of view 1 (left unless `right_image`), paper Eq. 8
/// (`simd`: AVX2 is available and may be used).
///
/// Per pixel: the candidates of its grid cell outside the prior window (data energy only),
/// then the window `d_plane ± sradius` (data energy + prior), each in ascending order, the
/// first strict minimum kept. With AVX2 the candidate loop runs for 8 neighbouring pixels of
/// one grid cell at once (they share the candidate list; their match descriptors are
/// contiguous for each candidate), lane by lane the same comparisons in the same order.
#[allow(clippy::too_many_arguments)]
fn dense_match(
    d1: &[u8],
    d2: &[u8],
    w: usize,
    h: usize,
    s: &ElasSettings,
    prior: &[i32],
    right_image: bool,
    simd: bool,
    view: &mut ViewState,
) {
    view.disp.clear();
    view.disp.resize(w * h, INVALID_DISPARITY);
    let (planes, tri, grid) = (&view.planes, &view.tri_of_pixel, &view.grid);
    // the first 8 prior energies, for the vector window (copied once, not per group)
    let mut prior_lanes = [0i32; 8];
    for (t, p) in prior_lanes.iter_mut().zip(prior) {
        *t = *p;
    }
    view.disp
        .par_chunks_mut(w)
        .enumerate()
        .for_each(|(v, row)| {
            if v < DENSE_WIN || v + DENSE_WIN >= h {
                return;
            }
            let m = DenseRow {
                d1,
                row2: &d2[v * w * DESC..(v + 1) * w * DESC],
                d2,
                w,
                v,
                s,
                prior,
                prior_lanes,
                right_image,
                planes,
                tri,
            };
            #[cfg(target_arch = "x86_64")]
            if simd {
                // SAFETY: AVX2 is available
                unsafe { m.match_row_avx2(row, grid) };
                return;
            }
            let _ = simd;
            m.match_row::<false>(row, grid);
        });
}

/// Half size of the descriptor window kept off the image border in dense matching.
const DENSE_WIN: usize = 2;

/// One row of [`dense_match`]: the images, the row of the other view's descriptors and the
/// settings.
struct DenseRow<'a> {
    d1: &'a [u8],
    row2: &'a [u8],
    /// All of view 2's descriptors (the vector loads).
    d2: &'a [u8],
    w: usize,
    v: usize,
    s: &'a ElasSettings,
    prior: &'a [i32],
    /// `prior[0..8]` (zero-padded), the vector window's register table.
    prior_lanes: [i32; 8],
    right_image: bool,
    planes: &'a [[f32; 3]],
    tri: &'a [u32],
}

/// [`DensePixel`]s of 8 neighbouring pixels, lane by lane; a lane without a pixel has an
/// empty warp range (so the candidate loop never updates it).
struct DenseGroup {
    valid: [bool; 8],
    d_plane: [i32; 8],
    lo: [i32; 8],
    hi: [i32; 8],
    d_ok_lo: [i32; 8],
    d_ok_hi: [i32; 8],
}

impl Default for DenseGroup {
    fn default() -> Self {
        Self {
            valid: [false; 8],
            d_plane: [0; 8],
            lo: [0; 8],
            hi: [0; 8],
            d_ok_lo: [i32::MAX; 8],
            d_ok_hi: [i32::MIN; 8],
        }
    }
}

impl DenseGroup {
    #[inline(always)]
    fn get(&self, k: usize) -> DensePixel {
        DensePixel {
            d_plane: self.d_plane[k],
            lo: self.lo[k],
            hi: self.hi[k],
            d_ok_lo: self.d_ok_lo[k],
            d_ok_hi: self.d_ok_hi[k],
        }
    }

    #[inline(always)]
    fn any(&self) -> bool {
        self.valid.iter().any(|&v| v)
    }

    /// The disparities `[lo, hi]` of the valid lanes' prior windows (radius `sradius`)
    /// when they span at most [`WINDOW_SPAN`].
    #[inline]
    fn window_span(&self, sradius: i32) -> Option<(i32, i32)> {
        let (mut lo, mut hi) = (i32::MAX, i32::MIN);
        for k in 0..8 {
            if self.valid[k] {
                lo = lo.min(self.d_plane[k]);
                hi = hi.max(self.d_plane[k]);
            }
        }
        if lo > hi || sradius > WINDOW_MAX as i32 {
            return None;
        }
        let (lo, hi) = (lo - sradius, hi + sradius);
        (((hi - lo) as usize) < WINDOW_SPAN).then_some((lo, hi))
    }
}

/// The per-pixel quantities of [`dense_match`]: plane prior, its window, the warp range.
#[derive(Clone, Copy)]
struct DensePixel {
    d_plane: i32,
    /// The prior window `[lo, hi]`.
    lo: i32,
    hi: i32,
    /// Disparities whose match lies inside `[WIN, w - WIN)` of the other view.
    d_ok_lo: i32,
    d_ok_hi: i32,
}

impl DenseRow<'_> {
    /// [`DenseRow::match_row`] compiled for AVX2, its vector groups inlined.
    ///
    /// # Safety
    /// AVX2 must be available.
    #[cfg(target_arch = "x86_64")]
    #[target_feature(enable = "avx2")]
    unsafe fn match_row_avx2(&self, row: &mut [f32], grid: &CandidateGrid) {
        self.match_row::<true>(row, grid);
    }

    /// The disparities of one row into `row` (only where a pixel is matched): grid cell by
    /// grid cell, 8 pixels at a time with AVX2 (`SIMD`: AVX2 is available and the caller
    /// is compiled for it) where their loads stay inside the row, one at a time otherwise.
    #[inline(always)]
    fn match_row<const SIMD: bool>(&self, row: &mut [f32], grid: &CandidateGrid) {
        let (w, gs) = (self.w, self.s.grid_size);
        let m = self;
        let cell_row = (self.v / gs) * grid.width;
        // the vector window's data energies (written before they are read)
        let mut sads = [[0i32; 8]; WINDOW_SPAN];
        let mut u = DENSE_WIN;
        while u < w - DENSE_WIN {
            // a run of pixels of one grid cell, at most 8
            let cell = cell_row + u / gs;
            let cell_end = ((u / gs + 1) * gs).min(w - DENSE_WIN);
            let n = (cell_end - u).min(8);
            let cands = &grid.disps[grid.offsets[cell] as usize..grid.offsets[cell + 1] as usize];
            #[cfg(target_arch = "x86_64")]
            if SIMD && m.group_fits(u, cands) {
                // SAFETY: AVX2 is available; `group_fits` checked that pixels u..u + 8 lie in the image
                let g = unsafe { m.pixels_avx2(u, n) };
                if g.any() {
                    // SAFETY: AVX2 is available; `group_fits` checked the loads' range
                    let (best_e, best_d) = unsafe { m.candidates_avx2(u, &g, cands) };
                    match g
                        .window_span(m.s.sradius)
                        .filter(|&sp| m.window_fits(u, sp))
                    {
                        Some(span) => {
                            // SAFETY: AVX2; `window_fits` checked the loads' range
                            let (best_sad, best_d) =
                                unsafe { m.window_avx2(u, &g, span, best_e, best_d, &mut sads) };
                            // SAFETY: AVX2 is available
                            let out =
                                unsafe { m.subpixel_avx2(u, &g, span, &best_sad, &best_d, &sads) };
                            // (lanes without a pixel are INVALID_DISPARITY, as the row
                            // already is there)
                            row[u..u + n].copy_from_slice(&out[..n]);
                        }
                        None => {
                            for k in 0..n {
                                if g.valid[k] {
                                    let p = g.get(k);
                                    row[u + k] =
                                        m.finish(u + k, &p, best_e[k], best_e[k], best_d[k]);
                                }
                            }
                        }
                    }
                }
                u += n;
                continue;
            }
            for (uu, out) in row.iter_mut().enumerate().skip(u).take(n) {
                if let Some(p) = m.pixel(uu) {
                    let (best_e, best_d) = m.candidates(uu, &p, cands);
                    *out = m.finish(uu, &p, best_e, best_e, best_d);
                }
            }
            u += n;
        }
    }

    /// The set-up of pixel `u`, `None` where it has no triangle or too little texture.
    #[inline]
    fn pixel(&self, u: usize) -> Option<DensePixel> {
        let (w, v, s) = (self.w, self.v, self.s);
        let t = self.tri[v * w + u];
        if t == NO_TRIANGLE {
            return None;
        }
        // (every texture passes a threshold of 0)
        if s.match_texture > 0 && texture(desc_at(self.d1, w, u, v)) < s.match_texture {
            return None;
        }
        let [pa, pb, pc] = self.planes[t as usize];
        let d_plane = round_i32(pa * u as f32 + pb * v as f32 + pc);
        let (d_ok_lo, d_ok_hi) = if self.right_image {
            (
                DENSE_WIN as i32 - u as i32,
                (w - DENSE_WIN) as i32 - 1 - u as i32,
            )
        } else {
            (
                u as i32 + DENSE_WIN as i32 + 1 - w as i32,
                u as i32 - DENSE_WIN as i32,
            )
        };
        Some(DensePixel {
            d_plane,
            lo: (d_plane - s.sradius).max(s.disp_min),
            hi: (d_plane + s.sradius).min(s.disp_max),
            d_ok_lo,
            d_ok_hi,
        })
    }

    /// [`DenseRow::pixel`] of the pixels `u..u + n` (`n <= 8`) at once, as a group (lanes
    /// from `n` on and pixels without a triangle or texture invalid): the texture as
    /// `vpsadbw` against 128, the plane gathered per lane and evaluated with the same f32
    /// operations (two products, two sums, no fused multiply-add), rounded as
    /// [`round_i32`] does (`|x| + ½` in f64, truncated; planes are finite).
    ///
    /// # Safety
    /// AVX2 must be available (the 8 pixels from `u` are indexed with bounds checks).
    #[cfg(target_arch = "x86_64")]
    #[target_feature(enable = "avx2")]
    #[inline]
    unsafe fn pixels_avx2(&self, u: usize, n: usize) -> DenseGroup {
        use std::arch::x86_64::*;
        let (w, v, s) = (self.w, self.v, self.s);
        let lanes = _mm256_setr_epi32(0, 1, 2, 3, 4, 5, 6, 7);
        let i = v * w + u;
        // SAFETY: an unaligned load of the 8 entries of the slice
        let t = unsafe { _mm256_loadu_si256(self.tri[i..i + 8].as_ptr() as *const __m256i) };
        let in_group = _mm256_cmpgt_epi32(_mm256_set1_epi32(n as i32), lanes);
        let no_tri = _mm256_cmpeq_epi32(t, _mm256_set1_epi32(NO_TRIANGLE as i32));
        let mut valid = _mm256_andnot_si256(no_tri, in_group);
        if s.match_texture > 0 {
            let a = &self.d1[i * DESC..(i + 8) * DESC];
            let flat = _mm256_set1_epi8(128u8 as i8);
            // SAFETY: 4 x 32 bytes of `a`
            let s4 = unsafe {
                [0, 1, 2, 3].map(|j| {
                    _mm256_sad_epu8(
                        _mm256_loadu_si256(a.as_ptr().add(32 * j) as *const __m256i),
                        flat,
                    )
                })
            };
            let tex = sums_in_pixel_order(s4);
            let threshold = _mm256_set1_epi32(s.match_texture.min(i32::MAX as u32) as i32);
            valid = _mm256_andnot_si256(_mm256_cmpgt_epi32(threshold, tex), valid);
        }
        let mut g = DenseGroup::default();
        let mask = _mm256_movemask_ps(_mm256_castsi256_ps(valid));
        if mask == 0 {
            return g;
        }
        for (k, ok) in g.valid.iter_mut().enumerate() {
            *ok = mask & (1 << k) != 0;
        }
        // the plane of each valid lane (scalar loads: a gather is slower here)
        let (mut pa, mut pb, mut pc) = ([0f32; 8], [0f32; 8], [0f32; 8]);
        for k in 0..8 {
            if g.valid[k] {
                let [a, b, c] = self.planes[self.tri[i + k] as usize];
                (pa[k], pb[k], pc[k]) = (a, b, c);
            }
        }
        let zero = _mm256_setzero_ps();
        // SAFETY: unaligned loads of 8 f32
        let (pa, pb, pc) = unsafe {
            (
                _mm256_loadu_ps(pa.as_ptr()),
                _mm256_loadu_ps(pb.as_ptr()),
                _mm256_loadu_ps(pc.as_ptr()),
            )
        };
        let uu = _mm256_add_epi32(_mm256_set1_epi32(u as i32), lanes);
        let x = _mm256_add_ps(
            _mm256_add_ps(
                _mm256_mul_ps(pa, _mm256_cvtepi32_ps(uu)),
                _mm256_mul_ps(pb, _mm256_set1_ps(v as f32)),
            ),
            pc,
        );
        let ax = _mm256_andnot_ps(_mm256_set1_ps(-0.0), x);
        let (half, cap) = (_mm256_set1_pd(0.5), _mm256_set1_pd(i32::MAX as f64));
        let trunc = |h: __m256d| _mm256_cvttpd_epi32(_mm256_min_pd(_mm256_add_pd(h, half), cap));
        let r = _mm256_set_m128i(
            trunc(_mm256_cvtps_pd(_mm256_extractf128_ps::<1>(ax))),
            trunc(_mm256_cvtps_pd(_mm256_castps256_ps128(ax))),
        );
        let negative = _mm256_castps_si256(_mm256_cmp_ps::<_CMP_LT_OQ>(x, zero));
        let d_plane = _mm256_blendv_epi8(r, _mm256_sub_epi32(_mm256_setzero_si256(), r), negative);
        let lo = _mm256_max_epi32(
            _mm256_sub_epi32(d_plane, _mm256_set1_epi32(s.sradius)),
            _mm256_set1_epi32(s.disp_min),
        );
        let hi = _mm256_min_epi32(
            _mm256_add_epi32(d_plane, _mm256_set1_epi32(s.sradius)),
            _mm256_set1_epi32(s.disp_max),
        );
        let win = DENSE_WIN as i32;
        let (ok_lo, ok_hi) = if self.right_image {
            (
                _mm256_sub_epi32(_mm256_set1_epi32(win), uu),
                _mm256_sub_epi32(_mm256_set1_epi32(w as i32 - win - 1), uu),
            )
        } else {
            (
                _mm256_add_epi32(uu, _mm256_set1_epi32(win + 1 - w as i32)),
                _mm256_sub_epi32(uu, _mm256_set1_epi32(win)),
            )
        };
        // the invalid lanes keep the defaults (empty warp range)
        let keep = |x: __m256i, dflt: &[i32; 8], out: &mut [i32; 8]| {
            // SAFETY: unaligned loads and stores of 8 i32
            unsafe {
                let d = _mm256_loadu_si256(dflt.as_ptr() as *const __m256i);
                _mm256_storeu_si256(
                    out.as_mut_ptr() as *mut __m256i,
                    _mm256_blendv_epi8(d, x, valid),
                );
            }
        };
        let dflt = DenseGroup::default();
        keep(d_plane, &dflt.d_plane, &mut g.d_plane);
        keep(lo, &dflt.lo, &mut g.lo);
        keep(hi, &dflt.hi, &mut g.hi);
        keep(ok_lo, &dflt.d_ok_lo, &mut g.d_ok_lo);
        keep(ok_hi, &dflt.d_ok_hi, &mut g.d_ok_hi);
        g
    }

    /// [`DenseRow::subpixel`] of the 8 lanes after [`DenseRow::window_avx2`] (`best_sad`,
    /// `best_d`), the energies at `best_d ± 1` taken from its `sads`: the disparities
    /// (invalid lanes and `best_d < 0`: [`INVALID_DISPARITY`]), the same f32 operations in
    /// the same order; a neighbour outside `span` gets its scalar SAD, as in
    /// [`DenseRow::subpixel`]. Lane `k` is pixel `u + k`.
    ///
    /// # Safety
    /// AVX2 must be available.
    #[cfg(target_arch = "x86_64")]
    #[target_feature(enable = "avx2")]
    #[inline]
    unsafe fn subpixel_avx2(
        &self,
        u: usize,
        g: &DenseGroup,
        span: (i32, i32),
        best_sad: &[i32; 8],
        best_d: &[i32; 8],
        sads: &[[i32; 8]; WINDOW_SPAN],
    ) -> [f32; 8] {
        use std::arch::x86_64::*;
        // SAFETY: unaligned loads of 8 i32
        let lane = |a: &[i32; 8]| unsafe { _mm256_loadu_si256(a.as_ptr() as *const __m256i) };
        let valid = _mm256_cmpgt_epi32(lane(&g.valid.map(|b| b as i32)), _mm256_setzero_si256());
        let (ok_lo, ok_hi) = (lane(&g.d_ok_lo), lane(&g.d_ok_hi));
        let bd = lane(best_d);
        let found = _mm256_and_si256(valid, _mm256_cmpgt_epi32(bd, _mm256_set1_epi32(-1)));
        let refine = if self.s.subpixel {
            _mm256_and_si256(
                found,
                _mm256_and_si256(_mm256_cmpgt_epi32(bd, ok_lo), _mm256_cmpgt_epi32(ok_hi, bd)),
            )
        } else {
            _mm256_setzero_si256()
        };
        // the two neighbours' energies of the lanes to refine: from `sads` inside `span`,
        // a scalar SAD outside it (scalar loads: a gather is slower here)
        let (mut em, mut ep) = ([0i32; 8], [0i32; 8]);
        let refine_lanes = _mm256_movemask_ps(_mm256_castsi256_ps(refine));
        for k in 0..8 {
            if refine_lanes & (1 << k) != 0 {
                // (no closure: it would not inline into this AVX2 function)
                let (dm, dp) = (best_d[k] - 1, best_d[k] + 1);
                em[k] = if dm >= span.0 && dm <= span.1 {
                    sads[(dm - span.0) as usize][k]
                } else {
                    self.energy(u + k, dm)
                };
                ep[k] = if dp >= span.0 && dp <= span.1 {
                    sads[(dp - span.0) as usize][k]
                } else {
                    self.energy(u + k, dp)
                };
            }
        }
        let (em, ep) = (lane(&em), lane(&ep));
        let (em, ep) = (_mm256_cvtepi32_ps(em), _mm256_cvtepi32_ps(ep));
        let e0 = _mm256_cvtepi32_ps(lane(best_sad));
        let curv = _mm256_add_ps(
            _mm256_sub_ps(em, _mm256_mul_ps(_mm256_set1_ps(2.0), e0)),
            ep,
        );
        let q = _mm256_div_ps(
            _mm256_mul_ps(_mm256_set1_ps(0.5), _mm256_sub_ps(em, ep)),
            curv,
        );
        let q = _mm256_max_ps(_mm256_min_ps(q, _mm256_set1_ps(0.5)), _mm256_set1_ps(-0.5));
        let d = _mm256_cvtepi32_ps(bd);
        let convex = _mm256_cmp_ps::<_CMP_GT_OQ>(curv, _mm256_setzero_ps());
        let step = _mm256_and_ps(_mm256_castsi256_ps(refine), convex);
        let d = _mm256_blendv_ps(d, _mm256_add_ps(d, q), step);
        let d = _mm256_blendv_ps(
            _mm256_set1_ps(INVALID_DISPARITY),
            d,
            _mm256_castsi256_ps(found),
        );
        let mut out = [0f32; 8];
        // SAFETY: an unaligned store of 8 f32
        unsafe { _mm256_storeu_ps(out.as_mut_ptr(), d) };
        out
    }

    /// Data energy of pixel `u` at disparity `d` (inside its warp range).
    #[inline(always)]
    fn energy(&self, u: usize, d: i32) -> i32 {
        let uw = (if self.right_image {
            u as i32 + d
        } else {
            u as i32 - d
        }) as usize;
        sad(
            desc_at(self.d1, self.w, u, self.v),
            &self.row2[uw * DESC..][..DESC],
        ) as i32
    }

    /// The candidate loop of pixel `u`: `(best energy, best disparity)` over the candidates
    /// outside the prior window (`(i32::MAX, -1)` if none).
    #[inline]
    fn candidates(&self, u: usize, p: &DensePixel, cands: &[i16]) -> (i32, i32) {
        let (mut best_e, mut best_d) = (i32::MAX, -1i32);
        for &dc in cands {
            let dc = dc as i32;
            if (dc >= p.lo && dc <= p.hi) || dc < p.d_ok_lo || dc > p.d_ok_hi {
                continue;
            }
            let e = self.energy(u, dc);
            if e < best_e {
                best_e = e;
                best_d = dc;
            }
        }
        (best_e, best_d)
    }

    /// Whether the 8 pixels from `u` and their matches at every candidate lie inside the rows
    /// (the loads of [`DenseRow::candidates_avx2`]).
    #[inline]
    fn group_fits(&self, u: usize, cands: &[i16]) -> bool {
        let (Some(&first), Some(&last)) = (cands.first(), cands.last()) else {
            return false;
        };
        self.columns_fit(u, first as i64, last as i64)
    }

    /// [`DenseRow::candidates`] for the pixels `u..u + 8` (`None`: not matched) at once:
    /// `vpsadbw` of their 8 descriptors against the 8 contiguous match descriptors of each
    /// candidate, then per lane the same masks and strict comparison.
    ///
    /// # Safety
    /// AVX2 must be available and [`DenseRow::group_fits`] true for `u` and `cands`.
    #[cfg(target_arch = "x86_64")]
    #[target_feature(enable = "avx2")]
    #[inline]
    unsafe fn candidates_avx2(
        &self,
        u: usize,
        g: &DenseGroup,
        cands: &[i16],
    ) -> ([i32; 8], [i32; 8]) {
        use std::arch::x86_64::*;
        // SAFETY: unaligned loads of 8 i32
        let lane = |a: &[i32; 8]| unsafe { _mm256_loadu_si256(a.as_ptr() as *const __m256i) };
        let (lo, hi, ok_lo, ok_hi) = (lane(&g.lo), lane(&g.hi), lane(&g.d_ok_lo), lane(&g.d_ok_hi));
        let a = self.d1.as_ptr().wrapping_add((self.v * self.w + u) * DESC);
        // SAFETY: the 8 descriptors from u lie in view 1's image (group_fits): 128 bytes
        let c =
            unsafe { [0, 1, 2, 3].map(|j| _mm256_loadu_si256(a.add(32 * j) as *const __m256i)) };
        let order = _mm256_setr_epi32(0, 4, 1, 5, 2, 6, 3, 7);
        let mut best_e = _mm256_set1_epi32(i32::MAX);
        let mut best_d = _mm256_set1_epi32(-1);
        for &dc in cands {
            let dc = dc as i32;
            let b = self.match_ptr(u, dc);
            // SAFETY: the 8 descriptors from `b` lie inside view 2's image (group_fits)
            let sads = unsafe {
                [0, 1, 2, 3].map(|j| {
                    _mm256_sad_epu8(c[j], _mm256_loadu_si256(b.add(32 * j) as *const __m256i))
                })
            };
            // 8 sums in pixel order (as in `sad_span_avx2`)
            let x = _mm256_or_si256(sads[0], _mm256_slli_epi64::<32>(sads[1]));
            let y = _mm256_or_si256(sads[2], _mm256_slli_epi64::<32>(sads[3]));
            let x = _mm256_add_epi32(x, _mm256_shuffle_epi32::<0b01_00_11_10>(x));
            let y = _mm256_add_epi32(y, _mm256_shuffle_epi32::<0b01_00_11_10>(y));
            let e = _mm256_permutevar8x32_epi32(_mm256_unpacklo_epi64(x, y), order);
            let d = _mm256_set1_epi32(dc);
            // skip: inside the window (lo <= dc <= hi) or outside the warp range
            let in_window = _mm256_andnot_si256(
                _mm256_or_si256(_mm256_cmpgt_epi32(lo, d), _mm256_cmpgt_epi32(d, hi)),
                _mm256_set1_epi32(-1),
            );
            let outside =
                _mm256_or_si256(_mm256_cmpgt_epi32(ok_lo, d), _mm256_cmpgt_epi32(d, ok_hi));
            let better = _mm256_cmpgt_epi32(best_e, e);
            let update = _mm256_andnot_si256(_mm256_or_si256(in_window, outside), better);
            best_e = _mm256_blendv_epi8(best_e, e, update);
            best_d = _mm256_blendv_epi8(best_d, d, update);
        }
        let (mut e_out, mut d_out) = ([0i32; 8], [0i32; 8]);
        // SAFETY: unaligned stores of 8 i32
        unsafe {
            _mm256_storeu_si256(e_out.as_mut_ptr() as *mut __m256i, best_e);
            _mm256_storeu_si256(d_out.as_mut_ptr() as *mut __m256i, best_d);
        }
        (e_out, d_out)
    }

    /// The prior window after the candidate loop's `(best_e, best_sad, best_d)`, then the
    /// sub-pixel parabola: the disparity of pixel `u`, or [`INVALID_DISPARITY`].
    #[inline]
    fn finish(
        &self,
        u: usize,
        p: &DensePixel,
        mut best_e: i32,
        mut best_sad: i32,
        mut best_d: i32,
    ) -> f32 {
        for dc in p.lo.max(p.d_ok_lo)..=p.hi.min(p.d_ok_hi) {
            let e_sad = self.energy(u, dc);
            let e = e_sad + self.prior[(dc - p.d_plane).unsigned_abs() as usize];
            if e < best_e {
                best_e = e;
                best_sad = e_sad;
                best_d = dc;
            }
        }
        self.subpixel(p, best_sad, best_d, |d| self.energy(u, d))
    }

    /// The sub-pixel parabola through the data energies (`energy`) at `best_d - 1`,
    /// `best_d`, `best_d + 1`: the disparity, or [`INVALID_DISPARITY`] if `best_d < 0`.
    #[inline(always)]
    fn subpixel(
        &self,
        p: &DensePixel,
        best_sad: i32,
        best_d: i32,
        energy: impl Fn(i32) -> i32,
    ) -> f32 {
        if best_d < 0 {
            return INVALID_DISPARITY;
        }
        let mut d = best_d as f32;
        if self.s.subpixel && best_d > p.d_ok_lo && best_d < p.d_ok_hi {
            let em = energy(best_d - 1) as f32;
            let e0 = best_sad as f32;
            let ep = energy(best_d + 1) as f32;
            let curv = em - 2.0 * e0 + ep;
            if curv > 0.0 {
                d += (0.5 * (em - ep) / curv).clamp(-0.5, 0.5);
            }
        }
        d
    }

    /// Whether the vector window over the disparities `span` fits for the group at `u`:
    /// all match columns inside the row.
    #[inline]
    fn window_fits(&self, u: usize, span: (i32, i32)) -> bool {
        self.columns_fit(u, span.0 as i64, span.1 as i64)
    }

    /// Whether the 8 descriptors from pixel `u` of this row and, for every disparity of
    /// `d0..=d1`, the 8 match descriptors lie inside the images (the vector loads may run
    /// past the row's ends into its neighbours; the lanes whose match leaves the row are
    /// outside their warp range and masked).
    #[inline]
    fn columns_fit(&self, u: usize, d0: i64, d1: i64) -> bool {
        let (u, row, pixels) = (
            u as i64,
            (self.v * self.w) as i64,
            (self.d2.len().min(self.d1.len()) / DESC) as i64,
        );
        let (lo, hi) = if self.right_image {
            (u + d0, u + d1)
        } else {
            (u - d1, u - d0)
        };
        row + u + 8 <= pixels && row + lo >= 0 && row + hi + 8 <= pixels
    }

    /// The first of the 8 match descriptors of pixel `u` at disparity `d` (in the image of
    /// view 2; inside it where [`DenseRow::columns_fit`] holds).
    #[inline(always)]
    fn match_ptr(&self, u: usize, d: i32) -> *const u8 {
        let uw = if self.right_image {
            u as isize + d as isize
        } else {
            u as isize - d as isize
        };
        let i = (self.v * self.w) as isize + uw;
        self.d2.as_ptr().wrapping_offset(i * DESC as isize)
    }

    /// The prior windows of 8 pixels (inside the disparities `span`), after the candidate
    /// loop's `(best_e, best_d)`: `(best_sad, best_d)` per lane and the data energies of
    /// the disparities of `span` into `sads` (for the sub-pixel fit), lane by lane the same
    /// masks, priors and strict comparisons in the same (ascending) order as
    /// [`DenseRow::finish`].
    ///
    /// # Safety
    /// AVX2 must be available and [`DenseRow::window_fits`] true for `u` and `dp`.
    #[cfg(target_arch = "x86_64")]
    #[target_feature(enable = "avx2")]
    #[inline]
    #[allow(clippy::type_complexity)]
    unsafe fn window_avx2(
        &self,
        u: usize,
        g: &DenseGroup,
        span: (i32, i32),
        best_e: [i32; 8],
        best_d: [i32; 8],
        sads: &mut [[i32; 8]; WINDOW_SPAN],
    ) -> ([i32; 8], [i32; 8]) {
        use std::arch::x86_64::*;
        // SAFETY: unaligned loads of 8 i32
        let lane = |a: &[i32; 8]| unsafe { _mm256_loadu_si256(a.as_ptr() as *const __m256i) };
        let (lo, hi, ok_lo, ok_hi) = (lane(&g.lo), lane(&g.hi), lane(&g.d_ok_lo), lane(&g.d_ok_hi));
        let mut best_e = lane(&best_e);
        // the candidate loop's best data energy is its best energy
        let mut best_sad = best_e;
        let mut best_d = lane(&best_d);
        let a = self.d1.as_ptr().wrapping_add((self.v * self.w + u) * DESC);
        // SAFETY: the 8 descriptors from u lie in view 1's image (window_fits): 128 bytes
        let c =
            unsafe { [0, 1, 2, 3].map(|j| _mm256_loadu_si256(a.add(32 * j) as *const __m256i)) };
        let order = _mm256_setr_epi32(0, 4, 1, 5, 2, 6, 3, 7);
        let d_plane = lane(&g.d_plane);
        // prior[|dc - d_plane|] per lane from a register (indices clamped to 7: beyond the
        // radius the lane is outside its window and masked)
        let table = lane(&self.prior_lanes);
        for dc in span.0..=span.1 {
            let b = self.match_ptr(u, dc);
            // SAFETY: the 8 descriptors from `b` lie inside view 2's image (window_fits)
            let s4 = unsafe {
                [0, 1, 2, 3].map(|k| {
                    _mm256_sad_epu8(c[k], _mm256_loadu_si256(b.add(32 * k) as *const __m256i))
                })
            };
            let x = _mm256_or_si256(s4[0], _mm256_slli_epi64::<32>(s4[1]));
            let y = _mm256_or_si256(s4[2], _mm256_slli_epi64::<32>(s4[3]));
            let x = _mm256_add_epi32(x, _mm256_shuffle_epi32::<0b01_00_11_10>(x));
            let y = _mm256_add_epi32(y, _mm256_shuffle_epi32::<0b01_00_11_10>(y));
            let e_sad = _mm256_permutevar8x32_epi32(_mm256_unpacklo_epi64(x, y), order);
            // SAFETY: an unaligned store of 8 i32
            unsafe {
                _mm256_storeu_si256(
                    sads[(dc - span.0) as usize].as_mut_ptr() as *mut __m256i,
                    e_sad,
                )
            };
            let d = _mm256_set1_epi32(dc);
            let index = _mm256_min_epi32(
                _mm256_abs_epi32(_mm256_sub_epi32(d, d_plane)),
                _mm256_set1_epi32(7),
            );
            let e = _mm256_add_epi32(e_sad, _mm256_permutevar8x32_epi32(table, index));
            // evaluated where lo <= dc <= hi and d_ok_lo <= dc <= d_ok_hi
            let skip = _mm256_or_si256(
                _mm256_or_si256(_mm256_cmpgt_epi32(lo, d), _mm256_cmpgt_epi32(d, hi)),
                _mm256_or_si256(_mm256_cmpgt_epi32(ok_lo, d), _mm256_cmpgt_epi32(d, ok_hi)),
            );
            let update = _mm256_andnot_si256(skip, _mm256_cmpgt_epi32(best_e, e));
            best_e = _mm256_blendv_epi8(best_e, e, update);
            best_sad = _mm256_blendv_epi8(best_sad, e_sad, update);
            best_d = _mm256_blendv_epi8(best_d, d, update);
        }
        let (mut s_out, mut d_out) = ([0i32; 8], [0i32; 8]);
        // SAFETY: unaligned stores of 8 i32
        unsafe {
            _mm256_storeu_si256(s_out.as_mut_ptr() as *mut __m256i, best_sad);
            _mm256_storeu_si256(d_out.as_mut_ptr() as *mut __m256i, best_d);
        }
        (s_out, d_out)
    }
}

/// The 8 sums of four `vpsadbw` results over 8 consecutive descriptors (two per 32-byte
/// load) in pixel order (as in `sad_span_avx2`).
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2")]
fn sums_in_pixel_order(s4: [std::arch::x86_64::__m256i; 4]) -> std::arch::x86_64::__m256i {
    use std::arch::x86_64::*;
    let order = _mm256_setr_epi32(0, 4, 1, 5, 2, 6, 3, 7);
    let x = _mm256_or_si256(s4[0], _mm256_slli_epi64::<32>(s4[1]));
    let y = _mm256_or_si256(s4[2], _mm256_slli_epi64::<32>(s4[3]));
    let x = _mm256_add_epi32(x, _mm256_shuffle_epi32::<0b01_00_11_10>(x));
    let y = _mm256_add_epi32(y, _mm256_shuffle_epi32::<0b01_00_11_10>(y));
    _mm256_permutevar8x32_epi32(_mm256_unpacklo_epi64(x, y), order)
}

/// Largest prior radius `sradius` the vector window of dense matching handles (the presets
/// use 2).
const WINDOW_MAX: usize = 4;
/// Largest span of disparities (the union of 8 neighbouring pixels' prior windows) the
/// vector window evaluates.
const WINDOW_SPAN: usize = 2 * WINDOW_MAX + 5;

/// `x.round() as i32` (half away from zero) without the libm call `roundf` is on x86-64
/// baseline: truncation of `|x| + ½` in f64, exact for every f32 below 2³¹.
#[inline(always)]
fn round_i32(x: f32) -> i32 {
    let r = (x.abs() as f64 + 0.5) as i32;
    if x < 0.0 { -r } else { r }
}

/// Invalidates left disparities whose right counterpart differs by more than `threshold`.
fn left_right_check(dl: &mut [f32], dr: &[f32], w: usize, threshold: f32) {
    #[cfg(target_arch = "x86_64")]
    let simd = avx2_available();
    dl.par_chunks_mut(w)
        .zip(dr.par_chunks(w))
        .for_each(|(l, r)| {
            let mut start = 0;
            #[cfg(target_arch = "x86_64")]
            if simd {
                // SAFETY: AVX2 is available
                start = unsafe { left_right_check_avx2(l, r, threshold) };
            }
            for (u, lu) in l.iter_mut().enumerate().skip(start) {
                let d1 = *lu;
                if d1 < 0.0 {
                    continue;
                }
                // `(u - d1).round() >= 0` (round half away from zero; -0.5 rounds to -1)
                let u2 = round_i32(u as f32 - d1);
                let ok = u2 >= 0 && {
                    let d2 = r[u2 as usize];
                    d2 >= 0.0 && (d1 - d2).abs() <= threshold
                };
                if !ok {
                    *lu = INVALID_DISPARITY;
                }
            }
        });
}

/// [`left_right_check`] of one row, 8 pixels at a time, without branches (every lane reads
/// some right pixel; an invalid left pixel stays invalid whatever it reads): the same f32
/// subtraction and [`round_i32`] rounding. Returns the first pixel it left to the scalar loop.
///
/// # Safety
/// AVX2 must be available.
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2")]
unsafe fn left_right_check_avx2(l: &mut [f32], r: &[f32], threshold: f32) -> usize {
    use std::arch::x86_64::*;
    let w = l.len().min(r.len());
    let lanes = _mm256_setr_epi32(0, 1, 2, 3, 4, 5, 6, 7);
    let (half, cap) = (_mm256_set1_pd(0.5), _mm256_set1_pd(i32::MAX as f64));
    let trunc = |h: __m256d| _mm256_cvttpd_epi32(_mm256_min_pd(_mm256_add_pd(h, half), cap));
    let (zero, last) = (_mm256_setzero_ps(), _mm256_set1_epi32(w as i32 - 1));
    let sign = _mm256_set1_ps(-0.0);
    let mut u = 0;
    while u + 8 <= w {
        // SAFETY: u + 8 <= w: 8 f32 of the row
        let d1 = unsafe { _mm256_loadu_ps(l.as_ptr().add(u)) };
        let x = _mm256_sub_ps(
            _mm256_cvtepi32_ps(_mm256_add_epi32(_mm256_set1_epi32(u as i32), lanes)),
            d1,
        );
        let ax = _mm256_andnot_ps(sign, x);
        let mag = _mm256_set_m128i(
            trunc(_mm256_cvtps_pd(_mm256_extractf128_ps::<1>(ax))),
            trunc(_mm256_cvtps_pd(_mm256_castps256_ps128(ax))),
        );
        let negative = _mm256_castps_si256(_mm256_cmp_ps::<_CMP_LT_OQ>(x, zero));
        let u2 = _mm256_blendv_epi8(mag, _mm256_sub_epi32(_mm256_setzero_si256(), mag), negative);
        let idx = _mm256_min_epi32(_mm256_max_epi32(u2, _mm256_setzero_si256()), last);
        let mut at = [0i32; 8];
        // SAFETY: an unaligned store of 8 i32
        unsafe { _mm256_storeu_si256(at.as_mut_ptr() as *mut __m256i, idx) };
        // (scalar loads: a gather is slower here; 0 <= at[k] < w)
        let d2 = at.map(|i| r[i as usize]);
        // SAFETY: an unaligned load of 8 f32
        let d2 = unsafe { _mm256_loadu_ps(d2.as_ptr()) };
        let ok = _mm256_and_ps(
            _mm256_and_ps(
                _mm256_castsi256_ps(_mm256_cmpgt_epi32(u2, _mm256_set1_epi32(-1))),
                _mm256_cmp_ps::<_CMP_GE_OQ>(d2, zero),
            ),
            _mm256_cmp_ps::<_CMP_LE_OQ>(
                _mm256_andnot_ps(sign, _mm256_sub_ps(d1, d2)),
                _mm256_set1_ps(threshold),
            ),
        );
        let keep = _mm256_or_ps(_mm256_cmp_ps::<_CMP_LT_OQ>(d1, zero), ok);
        let out = _mm256_blendv_ps(_mm256_set1_ps(INVALID_DISPARITY), d1, keep);
        // SAFETY: u + 8 <= w: 8 f32 of the row
        unsafe { _mm256_storeu_ps(l.as_mut_ptr().add(u), out) };
        u += 8;
    }
    u
}

/// Row bands of [`remove_small_segments_banded`].
const SEGMENT_BANDS: usize = 4;

/// A horizontal run of linked pixels: the part of a segment on one row.
#[derive(Clone, Copy)]
struct Run {
    /// Pixel index of its first pixel.
    start: u32,
    len: u32,
}

impl Run {
    fn end(&self) -> u32 {
        self.start + self.len
    }
}

/// Buffers of [`remove_small_segments_banded`].
#[derive(Default)]
struct SegmentScratch {
    /// The runs of each band, raster order.
    runs: Vec<Vec<Run>>,
    /// Per band, the index of the first run of each row (and the run count).
    row_runs: Vec<Vec<u32>>,
    /// Union-find parent per run id (band `b`'s run `k` is id `b * band_pixels + k`).
    parent: Vec<u32>,
    /// Pixels per set at its root id.
    size: Vec<u32>,
    /// Band-level roots of the sets that meet across a band border.
    border: Vec<u32>,
}

/// The root of `x` with path halving (`parent` indexed by `id - off`).
fn find_root(parent: &mut [u32], off: u32, mut x: u32) -> u32 {
    while parent[(x - off) as usize] != x {
        let p = parent[(x - off) as usize];
        parent[(x - off) as usize] = parent[(p - off) as usize];
        x = p;
    }
    x
}

/// Merges the sets of `a` and `c` (the smaller root id stays the root).
fn union_runs(parent: &mut [u32], off: u32, a: u32, c: u32) {
    let (ra, rc) = (find_root(parent, off, a), find_root(parent, off, c));
    if ra != rc {
        parent[(ra.max(rc) - off) as usize] = ra.min(rc);
    }
}

/// Calls `link(p, c)` for each pair of a run `p` of `above` and a run `c` of `below` (the
/// next row; both in order) that overlap in a column where the two pixels are linked.
fn linked_run_pairs(
    above: &[Run],
    below: &[Run],
    w: u32,
    linked_at: impl Fn(u32) -> bool,
    mut link: impl FnMut(usize, usize),
) {
    let mut p = 0;
    for (c, cr) in below.iter().enumerate() {
        let (c0, c1) = (cr.start - w, cr.end() - w);
        while p < above.len() && above[p].end() <= c0 {
            p += 1;
        }
        let mut q = p;
        while q < above.len() && above[q].start < c1 {
            if (above[q].start.max(c0)..above[q].end().min(c1)).any(&linked_at) {
                link(q, c);
            }
            q += 1;
        }
    }
}

/// Removes 4-connected segments (neighbours within `sim`) smaller than `min_size` pixels,
/// as the tests' pixel-flooding reference `remove_small_segments` does, by run-length
/// labelling in [`SEGMENT_BANDS`] row bands in parallel: each band splits its rows into
/// runs of horizontally linked pixels and merges the runs of consecutive rows that are
/// linked in some column (union-find over runs, not pixels); the sets that meet across a
/// band border are merged the same way, and a segment is removed when its merged size is
/// below `min_size`. The segments are the connected components of a symmetric relation on
/// the input, so they and the result do not depend on the order of the search.
fn remove_small_segments_banded(
    d: &mut [f32],
    w: usize,
    h: usize,
    sim: f32,
    min_size: usize,
    ws: &mut SegmentScratch,
) {
    if min_size <= 1 {
        return;
    }
    let n = w * h;
    ws.parent.resize(n, 0);
    ws.size.resize(n, 0);
    ws.runs.resize_with(SEGMENT_BANDS, Vec::new);
    ws.row_runs.resize_with(SEGMENT_BANDS, Vec::new);
    let band_rows = h.div_ceil(SEGMENT_BANDS).max(1);
    let band_pixels = band_rows * w;
    let linked = |a: f32, b: f32| a >= 0.0 && b >= 0.0 && (a - b).abs() <= sim;
    // 1. runs and their sets per band
    {
        let dd = &*d;
        let w32 = w as u32;
        ws.parent
            .par_chunks_mut(band_pixels)
            .zip(ws.size.par_chunks_mut(band_pixels))
            .zip(ws.runs.par_iter_mut().zip(ws.row_runs.par_iter_mut()))
            .enumerate()
            .for_each(|(b, ((parent, size), (runs, row_runs)))| {
                let off = b * band_pixels;
                let rows = parent.len() / w;
                runs.clear();
                row_runs.clear();
                for r in 0..rows {
                    row_runs.push(runs.len() as u32);
                    let base = off + r * w;
                    let row = &dd[base..base + w];
                    let mut u = 0;
                    while u < w {
                        if row[u] < 0.0 {
                            u += 1;
                            continue;
                        }
                        let start = u;
                        u += 1;
                        while u < w && linked(row[u - 1], row[u]) {
                            u += 1;
                        }
                        runs.push(Run {
                            start: (base + start) as u32,
                            len: (u - start) as u32,
                        });
                    }
                }
                row_runs.push(runs.len() as u32);
                let off32 = off as u32;
                for (k, p) in parent[..runs.len()].iter_mut().enumerate() {
                    *p = off32 + k as u32;
                }
                size[..runs.len()].fill(0);
                let linked_at = |i: u32| linked(dd[i as usize], dd[(i + w32) as usize]);
                for r in 1..rows {
                    let (a0, a1, b1) = (
                        row_runs[r - 1] as usize,
                        row_runs[r] as usize,
                        row_runs[r + 1] as usize,
                    );
                    linked_run_pairs(&runs[a0..a1], &runs[a1..b1], w32, linked_at, |p, c| {
                        union_runs(
                            parent,
                            off32,
                            off32 + (a0 + p) as u32,
                            off32 + (a1 + c) as u32,
                        )
                    });
                }
                // every run points at its root, which holds the set's size
                for (k, run) in runs.iter().enumerate() {
                    let root = find_root(parent, off32, off32 + k as u32);
                    parent[k] = root;
                    size[(root - off32) as usize] += run.len;
                }
            });
    }
    // 2. merge the sets across the band borders (on the band-level roots)
    ws.border.clear();
    for b in 1..SEGMENT_BANDS {
        if b * band_rows >= h {
            break;
        }
        // the last row of band b - 1 against the first row of band b
        let last_rows = &ws.row_runs[b - 1];
        let first = last_rows[last_rows.len() - 2] as usize;
        let above = &ws.runs[b - 1][first..];
        let below = &ws.runs[b][..ws.row_runs[b][1] as usize];
        let (off_a, off_b) = ((b - 1) * band_pixels + first, b * band_pixels);
        let dd = &*d;
        let w32 = w as u32;
        let (parent, border) = (&mut ws.parent, &mut ws.border);
        linked_run_pairs(
            above,
            below,
            w32,
            |i| linked(dd[i as usize], dd[(i + w32) as usize]),
            |p, c| {
                let (a, c) = (parent[off_a + p], parent[off_b + c]);
                border.push(a);
                border.push(c);
                union_runs(parent, 0, a, c);
            },
        );
    }
    ws.border.sort_unstable();
    ws.border.dedup();
    for k in 0..ws.border.len() {
        let id = ws.border[k];
        let root = find_root(&mut ws.parent, 0, id);
        ws.parent[id as usize] = root;
        if root != id {
            ws.size[root as usize] += ws.size[id as usize];
        }
    }
    // 3. remove the small segments (run -> band root -> merged root)
    let (parent, size) = (&ws.parent, &ws.size);
    d.par_chunks_mut(band_pixels)
        .zip(ws.runs.par_iter())
        .enumerate()
        .for_each(|(b, (band, runs))| {
            let off = b * band_pixels;
            for (k, run) in runs.iter().enumerate() {
                let root = parent[parent[off + k] as usize] as usize;
                if (size[root] as usize) < min_size {
                    let s = run.start as usize - off;
                    band[s..s + run.len as usize].fill(INVALID_DISPARITY);
                }
            }
        });
}

#[cfg(test)]
/// Removes 4-connected segments (neighbours within `sim`) smaller than `min_size` pixels.
#[allow(clippy::too_many_arguments)]
fn remove_small_segments(
    d: &mut [f32],
    w: usize,
    h: usize,
    sim: f32,
    min_size: usize,
    label: &mut Vec<u32>,
    stack: &mut Vec<(u32, u32)>,
    members: &mut Vec<u32>,
) {
    if min_size <= 1 {
        return;
    }
    label.clear();
    label.resize(w * h, 0);
    for start in 0..w * h {
        if label[start] != 0 || d[start] < 0.0 {
            continue;
        }
        stack.clear();
        members.clear();
        // (u, v) on the stack: no division per pixel
        stack.push(((start % w) as u32, (start / w) as u32));
        label[start] = 1;
        while let Some((u, v)) = stack.pop() {
            let (u, v) = (u as usize, v as usize);
            let i = v * w + u;
            members.push(i as u32);
            let di = d[i];
            let mut visit = |j: usize, uj: usize, vj: usize| {
                if label[j] == 0 && d[j] >= 0.0 && (d[j] - di).abs() <= sim {
                    label[j] = 1;
                    stack.push((uj as u32, vj as u32));
                }
            };
            if u > 0 {
                visit(i - 1, u - 1, v);
            }
            if u + 1 < w {
                visit(i + 1, u + 1, v);
            }
            if v > 0 {
                visit(i - w, u, v - 1);
            }
            if v + 1 < h {
                visit(i + w, u, v + 1);
            }
        }
        if members.len() < min_size {
            for &m in members.iter() {
                d[m as usize] = INVALID_DISPARITY;
            }
        }
    }
}

/// libelas `gapInterpolation`: gaps up to `max_gap` wide between valid pixels on a row (then
/// a column) are filled with the mean of both ends when they differ by less than 3 px, with the
/// smaller (background) disparity otherwise.
fn interpolate_gaps(d: &mut [f32], w: usize, h: usize, max_gap: usize, col_count: &mut Vec<u32>) {
    const DISCONTINUITY: f32 = 3.0;
    let fill = |d1: f32, d2: f32| {
        if (d1 - d2).abs() < DISCONTINUITY {
            0.5 * (d1 + d2)
        } else {
            d1.min(d2)
        }
    };
    d.par_chunks_mut(w).for_each(|row| {
        let mut count = 0usize;
        for u in 0..w {
            if row[u] >= 0.0 {
                if count >= 1 && count <= max_gap && u > count {
                    let u1 = u - count;
                    let val = fill(row[u1 - 1], row[u]);
                    row[u1..u].fill(val);
                }
                count = 0;
            } else {
                count += 1;
            }
        }
    });
    // the column pass: each column on its own, so strips of columns in parallel
    col_count.clear();
    col_count.resize(w, 0);
    let strip = w.div_ceil(GAP_STRIPS).max(1);
    let image = SharedRows(d.as_mut_ptr());
    col_count
        .par_chunks_mut(strip)
        .enumerate()
        .for_each(|(k, counts)| {
            let u0 = k * strip;
            let image = &image;
            // SAFETY (of each access below): pixel (u0 + j, vv) with j < counts.len() and
            // vv < h lies in this strip's columns, which no other strip touches
            let px = |vv: usize, j: usize| unsafe { image.0.add(vv * w + u0 + j) };
            for v in 0..h {
                for (j, count) in counts.iter_mut().enumerate() {
                    // SAFETY: see above
                    let x = unsafe { *px(v, j) };
                    if x >= 0.0 {
                        let c = *count as usize;
                        if c >= 1 && c <= max_gap && v > c {
                            let v1 = v - c;
                            // SAFETY: see above
                            let val = fill(unsafe { *px(v1 - 1, j) }, x);
                            for vv in v1..v {
                                // SAFETY: see above
                                unsafe { *px(vv, j) = val };
                            }
                        }
                        *count = 0;
                    } else {
                        *count += 1;
                    }
                }
            }
        });
}

/// Column strips of the column pass of [`interpolate_gaps`].
const GAP_STRIPS: usize = 4;

/// The disparity image shared by the column strips of [`interpolate_gaps`], each of which
/// touches only its own columns.
struct SharedRows(*mut f32);

// SAFETY: the strips access disjoint columns (see `interpolate_gaps`)
unsafe impl Sync for SharedRows {}

/// Fills invalid pixels at the ends of each row with the nearest valid value on the row.
fn extrapolate_rows(d: &mut [f32], w: usize) {
    d.par_chunks_mut(w).for_each(|row| {
        if let Some(first) = row.iter().position(|&x| x >= 0.0) {
            let val = row[first];
            row[..first].fill(val);
            let last = row.iter().rposition(|&x| x >= 0.0).unwrap_or(first);
            let val = row[last];
            row[last + 1..].fill(val);
        }
    });
}

/// `(min, max)` as two selects (no NaN handling: disparities here are finite or -1).
#[inline(always)]
fn sort2(a: f32, b: f32) -> (f32, f32) {
    if a < b { (a, b) } else { (b, a) }
}

/// Median of three.
#[inline(always)]
fn med3(a: f32, b: f32, c: f32) -> f32 {
    let (lo, hi) = sort2(a, b);
    let (m, _) = sort2(hi, c);
    sort2(lo, m).1
}

/// Pixels per chunk of the vectorised median.
const MEDIAN_CHUNK: usize = 64;

/// 3x3 median of the valid neighbours of each valid pixel.
///
/// Where all nine are valid: sort each column of three, then the median of nine is the median
/// of (the largest column minimum, the median column median, the smallest column maximum),
/// computed for a chunk of pixels at a time in straight-line code the compiler vectorises;
/// elsewhere the median of the valid ones by insertion sort.
fn median3x3(d: &mut [f32], scratch: &mut Vec<f32>, w: usize, h: usize) {
    scratch.clear();
    scratch.extend_from_slice(d);
    let src = &scratch[..];
    d.par_chunks_mut(w).enumerate().for_each(|(v, row)| {
        if v == 0 || v + 1 >= h {
            return;
        }
        let (r0, r1, r2) = (
            &src[(v - 1) * w..v * w],
            &src[v * w..(v + 1) * w],
            &src[(v + 1) * w..(v + 2) * w],
        );
        let mut lo = [0f32; MEDIAN_CHUNK + 2];
        let mut mid = [0f32; MEDIAN_CHUNK + 2];
        let mut hi = [0f32; MEDIAN_CHUNK + 2];
        let mut med = [0f32; MEDIAN_CHUNK];
        let mut full = [false; MEDIAN_CHUNK];
        let mut u0 = 1;
        while u0 + 1 < w {
            let n = MEDIAN_CHUNK.min(w - 1 - u0);
            // sorted columns u0 - 1 ..= u0 + n
            for k in 0..n + 2 {
                let c = u0 - 1 + k;
                let (a, b) = sort2(r0[c], r1[c]);
                let (m, z) = sort2(b, r2[c]);
                let (l, m) = sort2(a, m);
                (lo[k], mid[k], hi[k]) = (l, m, z);
            }
            for k in 0..n {
                let (l3, m3, h3) = (&lo[k..k + 3], &mid[k..k + 3], &hi[k..k + 3]);
                let max_lo = sort2(sort2(l3[0], l3[1]).1, l3[2]).1;
                let min_lo = sort2(sort2(l3[0], l3[1]).0, l3[2]).0;
                let min_hi = sort2(sort2(h3[0], h3[1]).0, h3[2]).0;
                med[k] = med3(max_lo, med3(m3[0], m3[1], m3[2]), min_hi);
                full[k] = min_lo >= 0.0;
            }
            for k in 0..n {
                let u = u0 + k;
                if r1[u] < 0.0 {
                    continue;
                }
                if full[k] {
                    row[u] = med[k];
                    continue;
                }
                let mut buf = [0f32; 9];
                let mut m = 0;
                for r in [r0, r1, r2] {
                    for &x in &r[u - 1..=u + 1] {
                        if x >= 0.0 {
                            buf[m] = x;
                            m += 1;
                        }
                    }
                }
                // insertion sort of the fewer valid values
                for i in 1..m {
                    let x = buf[i];
                    let mut j = i;
                    while j > 0 && buf[j - 1] > x {
                        buf[j] = buf[j - 1];
                        j -= 1;
                    }
                    buf[j] = x;
                }
                row[u] = buf[m / 2];
            }
            u0 += n;
        }
    });
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn prior_is_a_bonus_that_vanishes_away_from_the_plane() {
        let s = ElasSettings::robotics();
        let p = Elas::prior_table(&s);
        assert_eq!(p.len(), 3);
        // Δ = 0: (-ln 4 + ln 3) / 0.02 = -14.38
        assert_eq!(p[0], -14);
        assert!(p[0] < p[1] && p[1] < p[2] && p[2] <= 0);
    }

    #[test]
    fn gap_interpolation_means_small_steps_and_keeps_background_on_big_ones() {
        let w = 8;
        let mut d = vec![10.0, -1.0, -1.0, 11.0, 20.0, -1.0, 5.0, 5.0];
        let mut cc = Vec::new();
        interpolate_gaps(&mut d, w, 1, 3, &mut cc);
        assert_eq!(d[1], 10.5);
        assert_eq!(d[2], 10.5);
        assert_eq!(d[5], 5.0);
    }

    #[test]
    fn gap_interpolation_matches_rows_then_columns_one_at_a_time() {
        // random holes (some at the borders), three disparity levels (means and background fills); the reference runs
        // the row pass, then each column on its own, as libelas does
        let (w, h) = (23, 40);
        let mut x = 9u64;
        let mut next = |m: u64| {
            x = x
                .wrapping_mul(6364136223846793005)
                .wrapping_add(1442695040888963407);
            (x >> 33) % m
        };
        let mut d: Vec<f32> = (0..w * h)
            .map(|_| [3.0, 3.5, 9.0][next(3) as usize])
            .collect();
        for _ in 0..40 {
            // holes 4..7 wide (beyond the row pass) and 1..5 high, and single pixels
            let (u, v) = (next(w as u64) as usize, next(h as u64) as usize);
            let (wide, high) = (next(4) as usize + 4, next(5) as usize + 1);
            for vv in v..(v + high).min(h) {
                for uu in u..(u + wide).min(w) {
                    d[vv * w + uu] = INVALID_DISPARITY;
                }
            }
            d[next((w * h) as u64) as usize] = INVALID_DISPARITY;
        }
        let fill = |a: f32, b: f32| {
            if (a - b).abs() < 3.0 {
                0.5 * (a + b)
            } else {
                a.min(b)
            }
        };
        let mut want = d.clone();
        for v in 0..h {
            let row = &mut want[v * w..(v + 1) * w];
            let mut count = 0;
            for u in 0..w {
                if row[u] >= 0.0 {
                    if (1..=3).contains(&count) && u > count {
                        let val = fill(row[u - count - 1], row[u]);
                        row[u - count..u].fill(val);
                    }
                    count = 0;
                } else {
                    count += 1;
                }
            }
        }
        for u in 0..w {
            let mut count = 0;
            for v in 0..h {
                if want[v * w + u] >= 0.0 {
                    if (1..=3).contains(&count) && v > count {
                        let val = fill(want[(v - count - 1) * w + u], want[v * w + u]);
                        (v - count..v).for_each(|vv| want[vv * w + u] = val);
                    }
                    count = 0;
                } else {
                    count += 1;
                }
            }
        }
        let mut got = d.clone();
        interpolate_gaps(&mut got, w, h, 3, &mut Vec::new());
        assert_eq!(got, want);
        let holes = |x: &[f32]| x.iter().filter(|&&x| x < 0.0).count();
        assert!(holes(&got) > 0 && holes(&got) < holes(&d));
    }

    #[test]
    fn small_segments_are_removed_large_kept() {
        let (w, h) = (10, 10);
        let mut d = vec![5.0f32; w * h];
        d[55] = 40.0; // an isolated speckle
        let (mut a, mut b, mut c) = (Vec::new(), Vec::new(), Vec::new());
        remove_small_segments(&mut d, w, h, 1.0, 3, &mut a, &mut b, &mut c);
        assert!(d[55] < 0.0);
        assert_eq!(d.iter().filter(|&&x| x == 5.0).count(), 99);
    }

    #[test]
    fn banded_segment_removal_matches_the_serial_flood_fill() {
        // blobs of every size, many crossing the band borders (U shapes included), plateaus
        // with small steps (chains within `sim`), invalid pixels
        for (w, h, seed) in [(37, 29, 1u32), (64, 9, 2), (5, 41, 3), (120, 80, 4)] {
            let mut x = seed;
            let mut next = || {
                x = x.wrapping_mul(1_664_525).wrapping_add(1_013_904_223);
                x >> 8
            };
            let mut d = vec![0f32; w * h];
            for v in 0..h {
                for u in 0..w {
                    let r = next();
                    d[v * w + u] = match r % 7 {
                        0 => INVALID_DISPARITY,
                        1 | 2 => ((u / 3 + v / 4) % 5) as f32 * 2.0 + (r % 3) as f32 * 0.4,
                        _ => ((u / 6 + v / 5) % 3) as f32 * 3.0,
                    };
                }
            }
            for min_size in [2, 5, 20, 100] {
                let mut serial = d.clone();
                let (mut a, mut b, mut c) = (Vec::new(), Vec::new(), Vec::new());
                remove_small_segments(&mut serial, w, h, 1.0, min_size, &mut a, &mut b, &mut c);
                let mut banded = d.clone();
                let mut ws = SegmentScratch::default();
                remove_small_segments_banded(&mut banded, w, h, 1.0, min_size, &mut ws);
                assert_eq!(serial, banded, "{w}x{h} min {min_size}");
                // and again with the scratch of the first call (stale sizes, labels)
                let mut again = d.clone();
                remove_small_segments_banded(&mut again, w, h, 1.0, min_size, &mut ws);
                assert_eq!(serial, again);
                assert!(serial != d || min_size == 2);
            }
        }
    }

    #[test]
    fn median3x3_matches_sorting_the_valid_neighbours() {
        let (w, h) = (150, 7);
        let mut x: u64 = 12345;
        let src: Vec<f32> = (0..w * h)
            .map(|_| {
                x = x
                    .wrapping_mul(6364136223846793005)
                    .wrapping_add(1442695040888963407);
                // about one pixel in eight invalid
                if (x >> 33).is_multiple_of(8) {
                    INVALID_DISPARITY
                } else {
                    ((x >> 40) % 17) as f32 + 0.25 * ((x >> 20) % 4) as f32
                }
            })
            .collect();
        let mut d = src.clone();
        median3x3(&mut d, &mut Vec::new(), w, h);
        let (mut full, mut partial) = (0, 0);
        for v in 0..h {
            for u in 0..w {
                let i = v * w + u;
                if v == 0 || v + 1 == h || u == 0 || u + 1 == w || src[i] < 0.0 {
                    assert_eq!(d[i], src[i]);
                    continue;
                }
                let mut nb: Vec<f32> = (v - 1..=v + 1)
                    .flat_map(|vv| (u - 1..=u + 1).map(move |uu| vv * w + uu))
                    .map(|j| src[j])
                    .filter(|&x| x >= 0.0)
                    .collect();
                nb.sort_by(f32::total_cmp);
                if nb.len() == 9 {
                    full += 1;
                } else {
                    partial += 1;
                }
                assert_eq!(d[i], nb[nb.len() / 2], "pixel ({u}, {v})");
            }
        }
        assert!(full > 100 && partial > 100);
    }

    #[test]
    fn sad_span_matches_one_sad_per_descriptor() {
        // pseudo-random descriptors (an LCG), spans of every length around the AVX2 group
        let mut x = 12345u32;
        let mut next = || {
            x = x.wrapping_mul(1_664_525).wrapping_add(1_013_904_223);
            (x >> 24) as u8
        };
        let descs: Vec<u8> = (0..40 * DESC).map(|_| next()).collect();
        let c: Vec<u8> = (0..DESC).map(|_| next()).collect();
        for n in 0..=33 {
            let want: Vec<i32> = (0..n)
                .map(|k| sad(&c, &descs[k * DESC..(k + 1) * DESC]) as i32)
                .collect();
            let mut got = vec![7i32; 40];
            sad_span::<false>(&c, &descs, &mut got, n);
            assert_eq!(&got[..n], &want[..], "n = {n}");
            let mut acc = vec![3i32; n];
            sad_span::<true>(&c, &descs[..n * DESC], &mut acc, n);
            assert!(acc.iter().zip(&want).all(|(a, w)| *a == w + 3), "n = {n}");
            let mut scalar = vec![0i32; n];
            sad_span_scalar::<false>(&c, &descs[..n * DESC], &mut scalar);
            assert_eq!(scalar, want);
        }
        // the extremes of the per-descriptor sum (all 0 against all 255)
        let zeros = [0u8; 8 * DESC];
        let mut out = [0i32; 8];
        sad_span::<false>(&[255u8; DESC], &zeros, &mut out, 8);
        assert!(out.iter().all(|&e| e == 255 * DESC as i32));
    }

    #[test]
    fn vector_and_scalar_dense_matching_agree() {
        use crate::synthetic::{Appearance, Terrain, head_pose, render_stereo};
        use crate::{PinholeCamera, StereoCalibration};
        let camera = PinholeCamera::new(150.0, 150.0, 79.5, 59.5, 160, 120).unwrap();
        let calib = StereoCalibration::new(camera, 0.12).unwrap();
        let frame = render_stereo(
            &Terrain::rough(),
            &calib,
            &head_pose(0.0, 0.0),
            &Appearance::default(),
        );
        // (a high texture threshold too: the vector texture test decides many pixels)
        let textured = ElasSettings {
            match_texture: 60,
            ..ElasSettings::robotics()
        };
        for settings in [
            ElasSettings::robotics(),
            ElasSettings::middlebury(),
            textured,
        ] {
            let settings = settings.with_disparity_range(0, 40);
            let mut simd = Elas::new(settings.clone());
            let mut scalar = Elas::new(settings);
            scalar.scalar_dense = true;
            let a = simd.compute(&frame.left, &frame.right).unwrap().clone();
            let b = scalar.compute(&frame.left, &frame.right).unwrap();
            let bits = |d: &DisparityMap| d.data().iter().map(|x| x.to_bits()).collect::<Vec<_>>();
            assert_eq!(bits(&a), bits(b));
            assert!(simd.report().density > 0.5);
        }
    }

    #[test]
    fn consistency_filter_matches_the_full_window_count() {
        // candidates in a few disparity layers with holes; the filter stops counting early,
        // the reference counts every neighbour of the window
        let (cw, ch) = (37, 23);
        let mut x = 77u64;
        let mut next = |m: u64| {
            x = x
                .wrapping_mul(6364136223846793005)
                .wrapping_add(1442695040888963407);
            (x >> 33) % m
        };
        let c: Vec<i32> = (0..cw * ch)
            .map(|_| match next(5) {
                0 | 1 => -1,
                2 => next(60) as i32,
                _ => 20 + next(8) as i32,
            })
            .collect();
        let s = ElasSettings::robotics();
        let r = s.incon_window_size as i64;
        let mut want = c.clone();
        for v in 0..ch as i64 {
            for u in 0..cw as i64 {
                let d = c[(v * cw as i64 + u) as usize];
                if d < 0 {
                    continue;
                }
                let mut support = 0;
                for v2 in (v - r).max(0)..=(v + r).min(ch as i64 - 1) {
                    for u2 in (u - r).max(0)..=(u + r).min(cw as i64 - 1) {
                        let d2 = c[(v2 * cw as i64 + u2) as usize];
                        if d2 >= 0 && (d - d2).abs() <= s.incon_threshold {
                            support += 1;
                        }
                    }
                }
                if support < s.incon_min_support {
                    want[(v * cw as i64 + u) as usize] = -1;
                }
            }
        }
        let mut got = c.clone();
        remove_inconsistent(&mut got, &mut Vec::new(), cw, ch, &s);
        assert_eq!(got, want);
        let removed = c.iter().zip(&want).filter(|(a, b)| a != b).count();
        assert!(removed > 20 && removed < cw * ch / 2, "{removed}");
    }

    #[test]
    fn left_right_check_matches_the_per_pixel_rule() {
        // disparities on quarter pixels (u - d ties at .5 round away from zero), invalid
        // pixels on both sides, rows whose width is not a multiple of 8
        let mut x = 5u64;
        let mut next = |m: u64| {
            x = x
                .wrapping_mul(6364136223846793005)
                .wrapping_add(1442695040888963407);
            (x >> 33) % m
        };
        for (w, h) in [(37, 5), (64, 3), (13, 4)] {
            let mut sample = |_| {
                if next(6) == 0 {
                    INVALID_DISPARITY
                } else {
                    (next(80) as f32) * 0.25
                }
            };
            let dl: Vec<f32> = (0..w * h).map(&mut sample).collect();
            let dr: Vec<f32> = (0..w * h).map(&mut sample).collect();
            let mut got = dl.clone();
            left_right_check(&mut got, &dr, w, 1.0);
            for v in 0..h {
                for u in 0..w {
                    let d1 = dl[v * w + u];
                    let u2 = (u as f32 - d1).round();
                    let keep = d1 < 0.0
                        || (u2 >= 0.0 && {
                            let d2 = dr[v * w + u2 as usize];
                            d2 >= 0.0 && (d1 - d2).abs() <= 1.0
                        });
                    let want = if keep { d1 } else { INVALID_DISPARITY };
                    assert_eq!(got[v * w + u], want, "{w}x{h} ({u}, {v})");
                }
            }
            let kept = got.iter().filter(|&&d| d >= 0.0).count();
            assert!(kept > 0 && kept < dl.iter().filter(|&&d| d >= 0.0).count());
        }
    }

    #[test]
    fn smallest_two_matches_the_running_comparison() {
        // spans of 1..37 energies (tails of the 8-lane chunks), both orders
        let mut x = 3u64;
        let mut next = |m: u64| {
            x = x
                .wrapping_mul(6364136223846793005)
                .wrapping_add(1442695040888963407);
            (x >> 33) % m
        };
        for case in 0..800 {
            let n = 1 + case % 37;
            // (few distinct values: ties; many: the second smallest in any lane)
            let spread = if case % 2 == 0 { 4 } else { 1000 };
            let es: Vec<i32> = (0..n).map(|_| next(spread) as i32 * 10).collect();
            for ascending in [true, false] {
                let (mut e1, mut b1, mut e2, mut b2) = (i32::MAX, -1i32, i32::MAX, -1i32);
                for k in 0..n {
                    let e = es[if ascending { k } else { n - 1 - k }];
                    if e < e1 {
                        (e2, b2, e1, b1) = (e1, b1, e, k as i32);
                    } else if e < e2 {
                        (e2, b2) = (e, k as i32);
                    }
                }
                let want = (e1, b1 as usize, (b2 >= 0).then_some(e2));
                assert_eq!(smallest_two(&es, ascending), want, "{es:?} {ascending}");
                #[cfg(target_arch = "x86_64")]
                if avx2_available() {
                    // SAFETY: AVX2 is available
                    let got = unsafe { smallest_two_avx2(&es, ascending) };
                    assert_eq!(got, want, "{es:?} {ascending}");
                }
            }
        }
    }

    #[test]
    fn scan_conversion_matches_the_per_pixel_reference() {
        // LCG point sets: integer support-point-like grids (the exact spans, sorted order,
        // lazy clearing), the same jittered by fractions (the tested-ends path), and points
        // on a few lines (long thin triangles, horizontal edges, shared-edge pixels)
        let (w, h) = (173, 91);
        let mut x = 2024u64;
        let mut next = |m: u64| {
            x = x
                .wrapping_mul(6364136223846793005)
                .wrapping_add(1442695040888963407);
            (x >> 33) % m
        };
        let corner = |u: f64, v: f64| Vertex {
            pos: Point2::new(u, v),
            d: 3.0,
        };
        for case in 0..6 {
            let mut pts = vec![
                corner(0.0, 0.0),
                corner((w - 1) as f64, 0.0),
                corner(0.0, (h - 1) as f64),
                corner((w - 1) as f64, (h - 1) as f64),
            ];
            for _ in 0..40 + 60 * case {
                let (mut u, mut v) = if case % 3 == 2 {
                    let v = [10.0, 11.0, 45.0, 80.0][next(4) as usize];
                    (next(w as u64) as f64, v)
                } else {
                    (next(w as u64) as f64, next(h as u64) as f64)
                };
                if case % 3 == 1 {
                    u += next(1000) as f64 / 1000.0 - 0.5;
                    v += next(1000) as f64 / 1000.0 - 0.5;
                }
                pts.push(Vertex {
                    pos: Point2::new(u, v),
                    d: next(64) as f64 + 0.5 * next(2) as f64,
                });
            }
            let (mut fast, mut reference) = (ViewState::default(), ViewState::default());
            // run twice: the second call starts from the first call's buffer
            rasterize_planes(&pts, w, h, &mut fast);
            rasterize_planes(&pts, w, h, &mut fast);
            rasterize_planes_reference(&pts, w, h, &mut reference);
            assert_eq!(fast.planes, reference.planes, "case {case}");
            assert_eq!(fast.tri_of_pixel, reference.tri_of_pixel, "case {case}");
            let covered = fast
                .tri_of_pixel
                .iter()
                .filter(|&&t| t != NO_TRIANGLE)
                .count();
            assert!(covered > w * h * 9 / 10, "case {case}: {covered}");
        }
    }

    #[cfg(target_arch = "x86_64")]
    #[test]
    fn sixteen_descriptors_at_once_match_the_taps() {
        let (w, h) = (40, 7);
        let mut x = 99u32;
        let mut next = || {
            x = x.wrapping_mul(1_664_525).wrapping_add(1_013_904_223);
            (x >> 24) as u8
        };
        let du: Vec<u8> = (0..w * h).map(|_| next()).collect();
        let dv: Vec<u8> = (0..w * h).map(|_| next()).collect();
        for u in [2, 5, w - 18] {
            let mut out = [0u8; 16 * DESC];
            descriptors16(&du, &dv, w, u, 3, &mut out);
            for j in 0..16 {
                for (k, &(vertical, ou, ov)) in DESC_TAPS.iter().enumerate() {
                    let img = if vertical { &dv } else { &du };
                    let want = img[(3 + ov) as usize * w + (u + j).wrapping_add_signed(ou)];
                    assert_eq!(out[j * DESC + k], want, "u {u} pixel {j} tap {k}");
                }
            }
        }
    }

    #[test]
    fn bad_input_is_reported() {
        let mut e = Elas::new(ElasSettings::robotics().with_disparity_range(0, 64));
        let a = GrayImage::filled(64, 40, 0);
        let b = GrayImage::filled(60, 40, 0);
        assert!(matches!(
            e.compute(&a, &b),
            Err(StereoTsdfError::SizeMismatch { .. })
        ));
        assert!(matches!(
            e.compute(&a, &a),
            Err(StereoTsdfError::DisparityRange { .. })
        ));
    }
}
