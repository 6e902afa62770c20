//! The vision loop of Sec. 4: the simulated stereo head renders a pair, ELAS gives the
//! disparity, depth is bilateral-filtered, the kinematic camera pose (in the estimator's world
//! frame) is refined by ICP against the TSDF's ray-cast prediction, the frame is fused, and the
//! fused surface is the [`GroundModel`] that sets the landing height (Sec. 4.2).

use std::sync::{Arc, mpsc};
use std::time::{Duration, Instant};

use foot_compliance::{GroundModel, GroundSample};
use nalgebra::{Isometry3, Vector3};
use stereo_tsdf::{
    BilateralFilter, Elas, ElasSettings, GrayImage, Icp, IcpSettings, IcpStatus, Image,
    PinholeCamera, StereoCalibration, SurfacePrediction, TsdfSettings, TsdfVolume,
    disparity_to_depth,
};
use walk_sim::camera::{Intrinsics, StereoCapture, StereoHead, StereoPair};
use walk_sim::sim::Simulator;
use walk_sim::terrain::Terrain;

use crate::controller::Controller;
use crate::error::RoughWalkError;

/// Settings of the vision loop.
#[derive(Clone, Debug, PartialEq)]
pub struct VisionSettings {
    /// Image width (px); default 320.
    pub width: usize,
    /// Image height (px); default 240.
    pub height: usize,
    /// Horizontal field of view (degrees); default 65.
    pub hfov_deg: f64,
    /// Frame rate (Hz); default 5.
    pub rate: f64,
    /// Largest disparity searched (px).
    pub max_disparity: i32,
    /// TSDF voxel size (m).
    pub voxel_size: f64,
    /// TSDF truncation (m).
    pub truncation: f64,
    /// Refine the kinematic camera pose by ICP once the map holds a surface.
    pub icp: bool,
    /// Fused weight at which the confidence reaches 1/2.
    pub half_confidence_weight: f64,
    /// Depths beyond this are not fused (m).
    pub max_depth: f64,
    /// How far below the fused surface the ground model puts the ground for the landing (m).
    /// The landing aims at the highest sample under the sole, and the highest of 25 noisy
    /// samples overestimates the ground (by about 1 cm at 320×240 on flat ground); a foot
    /// that reaches its target above the real ground lands late, and walk-mpc cannot wait
    /// for it. Default 0.01.
    pub landing_margin: f64,
    /// Time from a capture to the fusion of its frame (s), shorter than the frame period.
    /// Rendering, ELAS, depth and filtering run on a worker thread meanwhile, beside the
    /// control loop, as a real stereo pipeline runs beside the controller; the map (and the
    /// landings that read it) see the frame this much later. 0 processes each frame in the
    /// tick of its capture, on the loop's thread. The result does not depend on the threads'
    /// timing. Default 0.15 s (at 0.1 s the loop still waited for the worker in most frames).
    pub latency: f64,
}

impl Default for VisionSettings {
    fn default() -> Self {
        Self {
            width: 320,
            height: 240,
            hfov_deg: 65.0,
            rate: 5.0,
            max_disparity: 64,
            voxel_size: 0.01,
            truncation: 0.04,
            icp: true,
            half_confidence_weight: 0.5,
            max_depth: 2.5,
            landing_margin: 0.01,
            latency: 0.15,
        }
    }
}

/// Share of each frame's ICP correction taken into [`TsdfGround::map_offset`] (a first-order
/// filter: time constant about 0.6 s at 5 Hz). Gravel with vision, 2 m, seeds 0-9, before the
/// map fell back to the blind model: 2 walks complete; with each frame's own correction 1,
/// without the offset none (those two measured before ICP was made deterministic; the crate
/// README, ninth session). With the fallback (tenth session), 4 complete; the gain was not
/// measured again.
const OFFSET_GAIN: f64 = 0.3;

/// The fused map as a ground model: height and normal from the TSDF, confidence from its weight.
///
/// The map and the base estimator's frame part: each frame is fused at its ICP-refined pose,
/// while the estimator's frame drifts (on gravel its height rises by about 2 mm a step), so a
/// region fused a few steps before a foot lands there reads centimetres low in the estimator's
/// frame. Queries come in the estimator's frame and are shifted by the recent ICP corrections at
/// the ground under the camera ([`TsdfGround::map_offset`]), and the heights back.
pub struct TsdfGround {
    volume: TsdfVolume,
    half_weight: f64,
    landing_margin: f64,
    /// Map point minus estimator point at the ground under the camera (m).
    map_offset: Vector3<f64>,
}

impl GroundModel for TsdfGround {
    /// The fused surface lowered by [`VisionSettings::landing_margin`], in the estimator's frame.
    fn sample(&self, x: f64, y: f64) -> Option<GroundSample> {
        let (mx, my) = self.xy_to_map(x, y);
        let (h, n, w) = self.volume.height_at(mx, my)?;
        Some(GroundSample {
            height: self.height_from_map(h) - self.landing_margin,
            normal: n,
            confidence: w / (w + self.half_weight),
        })
    }
}

impl TsdfGround {
    /// Height and confidence at `(x, y)` (estimator's frame) without the normal (cheaper than
    /// [`GroundModel::sample`]; for the log's reconstruction grid).
    pub fn height_at(&self, x: f64, y: f64) -> Option<(f64, f64)> {
        let (mx, my) = self.xy_to_map(x, y);
        let (h, w) = self.volume.height_and_weight_at(mx, my)?;
        Some((self.height_from_map(h), w / (w + self.half_weight)))
    }

    /// An estimator-frame (x, y) in the map's frame.
    fn xy_to_map(&self, x: f64, y: f64) -> (f64, f64) {
        (x + self.map_offset.x, y + self.map_offset.y)
    }

    /// A map height in the estimator's frame.
    fn height_from_map(&self, h: f64) -> f64 {
        h - self.map_offset.z
    }

    /// Map point minus estimator point at the ground under the camera (m): each ICP correction
    /// `T` (fused pose = `T` × kinematic pose) applied to that ground point, minus the point,
    /// filtered over the frames (30% of each correction is taken in). Zero until ICP first
    /// corrects a pose.
    pub fn map_offset(&self) -> Vector3<f64> {
        self.map_offset
    }

    /// The TSDF volume.
    pub fn volume(&self) -> &TsdfVolume {
        &self.volume
    }
}

/// One processed frame (for the log).
pub struct VisionFrame<'a> {
    /// The rendered pair.
    pub pair: &'a StereoPair,
    /// Kinematic camera pose (estimated world frame).
    pub kinematic_pose: Isometry3<f64>,
    /// Camera pose used for fusion (after ICP).
    pub fused_pose: Isometry3<f64>,
    /// ICP status, if it ran.
    pub icp: Option<IcpStatus>,
    /// Fraction of pixels with a valid depth.
    pub valid_depth: f64,
}

/// The part of a frame that needs no map: rendering the capture, ELAS, depth and the
/// bilateral filter.
struct FrontEnd {
    head: StereoHead,
    terrain: Arc<Terrain>,
    calib: StereoCalibration,
    elas: Elas,
    filter: BilateralFilter,
    depth: Image<f32>,
}

/// A front end's output.
struct FrontFrame {
    pair: StereoPair,
    filtered: Image<f32>,
    render: Duration,
    stereo: Duration,
}

impl FrontEnd {
    fn process(&mut self, capture: &StereoCapture) -> Result<FrontFrame, RoughWalkError> {
        let t0 = Instant::now();
        let pair = capture.render(&self.terrain, &self.head);
        let t1 = Instant::now();
        let left = GrayImage::from_vec(
            pair.left.image.width,
            pair.left.image.height,
            pair.left.image.data.clone(),
        )?;
        let right = GrayImage::from_vec(
            pair.right.image.width,
            pair.right.image.height,
            pair.right.image.data.clone(),
        )?;
        let disparity = self.elas.compute(&left, &right)?;
        disparity_to_depth(disparity, &self.calib, &mut self.depth)?;
        let (w, h) = self.depth.size();
        let mut filtered = Image::filled(w, h, 0.0);
        self.filter.apply(&self.depth, &mut filtered);
        Ok(FrontFrame {
            pair,
            filtered,
            render: t1 - t0,
            stereo: t1.elapsed(),
        })
    }
}

/// Where the front end runs.
enum FrontRunner {
    /// In the capture's tick, on the loop's thread (no latency).
    Inline {
        front: Box<FrontEnd>,
        done: Option<Box<Result<FrontFrame, RoughWalkError>>>,
    },
    /// On a worker thread; captures go out, frames come back in order.
    Worker {
        captures: Option<mpsc::Sender<StereoCapture>>,
        frames: mpsc::Receiver<Result<FrontFrame, RoughWalkError>>,
        thread: Option<std::thread::JoinHandle<()>>,
    },
}

impl FrontRunner {
    fn new(front: FrontEnd, threaded: bool) -> Result<Self, RoughWalkError> {
        if !threaded {
            return Ok(Self::Inline {
                front: Box::new(front),
                done: None,
            });
        }
        let (ctx, crx) = mpsc::channel::<StereoCapture>();
        let (ftx, frx) = mpsc::channel();
        let mut front = front;
        let thread = std::thread::Builder::new()
            .name("rough-walk-vision".into())
            .spawn(move || {
                for capture in crx {
                    if ftx.send(front.process(&capture)).is_err() {
                        break;
                    }
                }
            })
            .map_err(|e| RoughWalkError::VisionWorker(format!("could not start: {e}")))?;
        Ok(Self::Worker {
            captures: Some(ctx),
            frames: frx,
            thread: Some(thread),
        })
    }

    fn submit(&mut self, capture: StereoCapture) -> Result<(), RoughWalkError> {
        match self {
            Self::Inline { front, done } => *done = Some(Box::new(front.process(&capture))),
            Self::Worker { captures, .. } => captures
                .as_ref()
                .and_then(|c| c.send(capture).ok())
                .ok_or_else(worker_gone)?,
        }
        Ok(())
    }

    /// The frame of the oldest submitted capture (waits for the worker).
    fn receive(&mut self) -> Result<FrontFrame, RoughWalkError> {
        match self {
            Self::Inline { done, .. } => *done.take().ok_or_else(worker_gone)?,
            Self::Worker { frames, .. } => frames.recv().map_err(|_| worker_gone())?,
        }
    }
}

impl Drop for FrontRunner {
    fn drop(&mut self) {
        if let Self::Worker {
            captures, thread, ..
        } = self
        {
            // Closing the channel ends the worker's loop.
            captures.take();
            if let Some(t) = thread.take() {
                let _ = t.join();
            }
        }
    }
}

fn worker_gone() -> RoughWalkError {
    RoughWalkError::VisionWorker("stopped before returning a frame (it panicked)".into())
}

/// A capture whose frame is not fused yet.
struct Pending {
    due: f64,
    kinematic: Isometry3<f64>,
    /// The estimated height of the lower sole at the capture: the ground under the camera.
    ground_z: f64,
}

/// The vision pipeline and its buffers.
pub struct Vision {
    camera: PinholeCamera,
    front: FrontRunner,
    head: StereoHead,
    latency: f64,
    pending: Option<Pending>,
    icp: Icp,
    use_icp: bool,
    filtered: Image<f32>,
    prediction: SurfacePrediction,
    /// Half-resolution camera and depth of ICP: every second pixel of each row and column, as
    /// ICP sampled before, so the ray-cast prediction it matches against needs a quarter of
    /// the rays.
    icp_camera: PinholeCamera,
    icp_depth: Image<f32>,
    ground: TsdfGround,
    period: f64,
    next: f64,
    left_frame: usize,
    pair: Option<StereoPair>,
    frames: u64,
    /// Largest distance between the kinematic and the ICP camera pose (m).
    pub max_icp_correction: f64,
    /// Wall-clock totals: rendering, ELAS + depth + filter (on the worker thread when
    /// [`VisionSettings::latency`] > 0), ICP + fusion.
    pub timing: [Duration; 3],
}

impl Vision {
    /// Sets the pipeline up for the simulator's stereo head.
    pub fn new(s: &VisionSettings, sim: &Simulator) -> Result<Self, RoughWalkError> {
        if !(s.rate.is_finite() && s.rate > 0.0 && s.rate <= 100.0) {
            return Err(RoughWalkError::InvalidSetting {
                what: format!("vision rate {} Hz (need 0 < rate ≤ 100)", s.rate),
            });
        }
        if !(s.landing_margin.is_finite() && s.landing_margin >= 0.0) {
            return Err(RoughWalkError::InvalidSetting {
                what: format!("vision landing margin {} m (need ≥ 0)", s.landing_margin),
            });
        }
        if !(s.latency.is_finite() && s.latency >= 0.0 && s.latency < 1.0 / s.rate) {
            return Err(RoughWalkError::InvalidSetting {
                what: format!(
                    "vision latency {} s (need 0 ≤ latency < the frame period {} s)",
                    s.latency,
                    1.0 / s.rate
                ),
            });
        }
        let intrinsics = Intrinsics::from_fov(s.width, s.height, s.hfov_deg);
        let head = StereoHead {
            intrinsics,
            ..StereoHead::default()
        };
        let lp = sim.frame_placement(&head.left_frame)?;
        let rp = sim.frame_placement(&head.right_frame)?;
        let baseline = (lp.translation.vector - rp.translation.vector).norm();
        let k = intrinsics;
        let camera = PinholeCamera::new(k.fx, k.fy, k.cx, k.cy, k.width, k.height)?;
        let calib = StereoCalibration::new(camera, baseline)?;
        // Pixel (2u, 2v) of the full image is pixel (u, v) of the half-resolution one.
        let icp_camera = PinholeCamera::new(
            0.5 * k.fx,
            0.5 * k.fy,
            0.5 * k.cx,
            0.5 * k.cy,
            k.width.div_ceil(2),
            k.height.div_ceil(2),
        )?;
        let left_frame = sim
            .model()
            .frame_id(&head.left_frame)
            .ok_or_else(|| RoughWalkError::MissingFrame(head.left_frame.clone()))?;
        let mut tsdf = TsdfSettings::default().with_resolution(s.voxel_size, s.truncation);
        // Only the ground ahead matters for landing: fuse up to `max_depth`.
        tsdf.max_depth = s.max_depth as f32;
        tsdf.max_blocks = 20_000;
        let front = FrontEnd {
            head: head.clone(),
            terrain: sim.shared_terrain(),
            calib,
            elas: Elas::new(ElasSettings::robotics().with_disparity_range(0, s.max_disparity)),
            filter: BilateralFilter::new(1.5, 0.02)?,
            depth: Image::filled(s.width, s.height, 0.0),
        };
        Ok(Self {
            camera,
            front: FrontRunner::new(front, s.latency > 0.0)?,
            head,
            latency: s.latency,
            pending: None,
            icp: Icp::new(IcpSettings {
                stride: 1,
                max_iterations: 8,
                // Only roll, pitch and height: on near-flat ground the along-track and yaw
                // directions are weakly observed, and six free directions slid the camera
                // 3-6.5 cm along the walk (stereo-tsdf's measurement); the kinematic prior
                // keeps them.
                free_directions: [true, true, false, false, false, true],
                ..IcpSettings::default()
            })?,
            use_icp: s.icp,
            filtered: Image::filled(s.width, s.height, 0.0),
            prediction: SurfacePrediction::new(icp_camera),
            icp_camera,
            icp_depth: Image::filled(s.width.div_ceil(2), s.height.div_ceil(2), 0.0),
            ground: TsdfGround {
                volume: TsdfVolume::new(tsdf)?,
                half_weight: s.half_confidence_weight,
                landing_margin: s.landing_margin,
                map_offset: Vector3::zeros(),
            },
            period: 1.0 / s.rate,
            next: 0.0,
            left_frame,
            pair: None,
            frames: 0,
            max_icp_correction: 0.0,
            timing: [Duration::ZERO; 3],
        })
    }

    /// The fused ground model.
    pub fn ground(&self) -> &TsdfGround {
        &self.ground
    }

    /// The camera model.
    pub fn camera(&self) -> &PinholeCamera {
        &self.camera
    }

    /// Frames fused so far.
    pub fn frames(&self) -> u64 {
        self.frames
    }

    /// Captures a frame when one is due, and fuses the frame captured `latency` ago; returns
    /// the fused frame for logging.
    pub fn maybe_capture(
        &mut self,
        sim: &Simulator,
        controller: &Controller,
    ) -> Result<Option<VisionFrame<'_>>, RoughWalkError> {
        let t = sim.time();
        if self.pending.is_none() && t + 1e-9 >= self.next {
            self.next += self.period;
            // Kinematic camera pose in the controller's (estimated) world frame, at the capture.
            let kinematic =
                crate::estimator::to_iso(&controller.stack().data().o_m_f[self.left_frame]);
            self.front.submit(sim.stereo_capture(&self.head)?)?;
            let e = controller.estimator();
            self.pending = Some(Pending {
                due: t + self.latency,
                kinematic,
                ground_z: e
                    .sole_pose(0)
                    .translation
                    .z
                    .min(e.sole_pose(1).translation.z),
            });
        }
        let Some(p) = self.pending.as_ref().filter(|p| t + 1e-9 >= p.due) else {
            return Ok(None);
        };
        let (kinematic, ground_z) = (p.kinematic, p.ground_z);
        self.pending = None;
        let front = self.front.receive()?;
        let t2 = Instant::now();
        self.filtered = front.filtered;
        let pair = front.pair;
        let valid = self.filtered.data().iter().filter(|d| **d > 0.0).count() as f64
            / self.filtered.data().len().max(1) as f64;
        // ICP starts from the kinematic pose (its prior on the weakly observed directions);
        // starting from the last correction instead compounds ICP's drift frame by frame.
        let mut pose = kinematic;
        let mut status = None;
        if self.use_icp && self.frames > 0 {
            self.ground
                .volume
                .raycast(&self.icp_camera, &kinematic, &mut self.prediction);
            if self.prediction.density() > 0.05 {
                let (w, h) = self.icp_depth.size();
                for v in 0..h {
                    for u in 0..w {
                        self.icp_depth.set(u, v, self.filtered.at(2 * u, 2 * v));
                    }
                }
                let r = self.icp.align(
                    &self.icp_depth,
                    &self.icp_camera,
                    &self.prediction,
                    &kinematic,
                )?;
                status = Some(r.status);
                // The last iterate of a spent budget is kept too (as KinectFusion runs a fixed
                // number of iterations): on gravel ICP rarely meets its tolerance in 8, and
                // fusing those frames at the kinematic pose left the map and the estimator
                // 1-3 cm apart. Each correction also moves the map's offset, measured at the
                // ground under the camera.
                if r.status != IcpStatus::TooFewCorrespondences {
                    pose = r.pose;
                    let ground = nalgebra::Point3::new(
                        kinematic.translation.x,
                        kinematic.translation.y,
                        ground_z,
                    );
                    let d = (pose * kinematic.inverse() * ground).coords - ground.coords;
                    self.ground.map_offset += OFFSET_GAIN * (d - self.ground.map_offset);
                    self.max_icp_correction = self
                        .max_icp_correction
                        .max((pose.translation.vector - kinematic.translation.vector).norm());
                }
            }
        }
        self.ground
            .volume
            .integrate(&self.filtered, &self.camera, &pose)?;
        self.ground
            .volume
            .retain_within(&nalgebra::Point3::from(pose.translation.vector), 4.0);
        self.frames += 1;
        self.timing[0] += front.render;
        self.timing[1] += front.stereo;
        self.timing[2] += t2.elapsed();
        if std::env::var_os("ROUGH_WALK_VISION_DEBUG").is_some() {
            eprintln!(
                "vision frame {}: blocks {}, {:?}, ICP {:?}, correction {:.4} m",
                self.frames,
                self.ground.volume.block_count(),
                t2.elapsed(),
                status,
                (pose.translation.vector - kinematic.translation.vector).norm()
            );
        }
        self.pair = Some(pair);
        let pair = self.pair.as_ref().expect("just set");
        Ok(Some(VisionFrame {
            pair,
            kinematic_pose: kinematic,
            fused_pose: pose,
            icp: status,
            valid_depth: valid,
        }))
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use stereo_tsdf::synthetic::{Appearance, Terrain as Synthetic, head_pose, render_view};

    #[test]
    fn ground_queries_are_shifted_by_the_map_offset() {
        // Flat ground at 0 fused from its exact depth: the map reads 0.
        let camera = PinholeCamera::new(120.0, 120.0, 63.5, 47.5, 128, 96).unwrap();
        let pose = head_pose(0.0, 0.0);
        let (_, depth) = render_view(
            &Synthetic::flat(0.0),
            &camera,
            &pose,
            &Appearance::default(),
        );
        let mut volume = TsdfVolume::new(TsdfSettings::default()).unwrap();
        volume.integrate(&depth, &camera, &pose).unwrap();
        let mut g = TsdfGround {
            volume,
            half_weight: 0.5,
            landing_margin: 0.0,
            map_offset: Vector3::zeros(),
        };
        // Somewhere the camera saw.
        let (x, y) = (1.2, 0.0);
        let h0 = g.sample(x, y).expect("seen").height;
        assert!(h0.abs() < 0.01, "{h0}");
        // The estimator's frame 2 cm above the map's (a map point is an estimator point
        // 2 cm lower): the same ground reads 2 cm higher in the estimator's frame.
        g.map_offset = Vector3::new(0.01, 0.0, -0.02);
        let h = g.sample(x, y).unwrap().height;
        assert!((h - h0 - 0.02).abs() < 2e-3, "{h} against {h0}");
        let (hl, _) = g.height_at(x, y).unwrap();
        assert!((hl - h).abs() < 1e-9);
    }
}
