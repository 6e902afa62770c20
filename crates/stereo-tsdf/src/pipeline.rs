//! The per-frame chain of Sec. 4.1 in one object: images → ELAS disparity → depth → bilateral
//! filter (1) → ICP against the predicted surface (2) → TSDF integration (3) → ray cast of the
//! next prediction (4), and the ground queries of Sec. 4.2.

use crate::camera::{PinholeCamera, StereoCalibration};
use crate::depth::{BilateralFilter, disparity_to_depth};
use crate::elas::{Elas, ElasReport, ElasSettings};
use crate::error::{Result, StereoTsdfError};
use crate::icp::{Icp, IcpReport, IcpSettings, IcpStatus};
use crate::image::{GrayImage, Image};
use crate::tsdf::{
    FootprintHeight, IntegrationReport, SurfacePrediction, TsdfSettings, TsdfVolume,
};
use nalgebra::{Isometry3, Vector3};

/// Settings of a [`GroundMapper`].
#[derive(Debug, Clone, PartialEq)]
pub struct GroundMapperSettings {
    /// Stereo matcher.
    pub elas: ElasSettings,
    /// Bilateral filter σ (pixels).
    pub bilateral_sigma_space: f64,
    /// Bilateral filter σ (metres).
    pub bilateral_sigma_range: f64,
    /// ICP (run at half resolution against the previous prediction).
    pub icp: IcpSettings,
    /// Whether ICP corrects the kinematic pose at all.
    pub use_icp: bool,
    /// ICP corrections larger than this (m) are rejected and the kinematic pose kept.
    pub max_icp_correction: f64,
    /// Volume.
    pub tsdf: TsdfSettings,
}

impl Default for GroundMapperSettings {
    fn default() -> Self {
        Self {
            elas: ElasSettings::robotics(),
            bilateral_sigma_space: 1.5,
            bilateral_sigma_range: 0.02,
            // walking on ground: kinematics keep x, y and yaw well, stereo ICP corrects the
            // height, roll and pitch (the directions a near-flat ground observes)
            icp: IcpSettings {
                stride: 2,
                free_directions: [true, true, false, false, false, true],
                ..IcpSettings::default()
            },
            use_icp: true,
            max_icp_correction: 0.05,
            tsdf: TsdfSettings::default(),
        }
    }
}

/// What one frame did.
#[derive(Debug, Clone, PartialEq)]
pub struct FrameReport {
    /// Stereo counts.
    pub elas: ElasReport,
    /// ICP outcome (`None` on the first frame or with ICP off).
    pub icp: Option<IcpReport>,
    /// The pose the frame was integrated with (`T_world_camera`).
    pub pose: Isometry3<f64>,
    /// Volume counts.
    pub integration: IntegrationReport,
}

/// Stereo ground reconstruction with its buffers (sized on the first frame).
pub struct GroundMapper {
    calib: StereoCalibration,
    settings: GroundMapperSettings,
    elas: Elas,
    filter: BilateralFilter,
    icp: Icp,
    volume: TsdfVolume,
    depth: Image<f32>,
    filtered: Image<f32>,
    icp_camera: PinholeCamera,
    prediction: SurfacePrediction,
    has_prediction: bool,
}

impl GroundMapper {
    /// A mapper for the rectified rig `calib`.
    pub fn new(calib: StereoCalibration, settings: GroundMapperSettings) -> Result<Self> {
        let filter = BilateralFilter::new(
            settings.bilateral_sigma_space,
            settings.bilateral_sigma_range,
        )?;
        let icp = Icp::new(settings.icp.clone())?;
        let volume = TsdfVolume::new(settings.tsdf.clone())?;
        let icp_camera = calib.camera.downscaled(2);
        Ok(Self {
            calib,
            elas: Elas::new(settings.elas.clone()),
            settings,
            filter,
            icp,
            volume,
            depth: Image::filled(0, 0, 0.0),
            filtered: Image::filled(0, 0, 0.0),
            prediction: SurfacePrediction::new(icp_camera),
            icp_camera,
            has_prediction: false,
        })
    }

    /// The fused volume.
    pub fn volume(&self) -> &TsdfVolume {
        &self.volume
    }

    /// The last filtered depth map.
    pub fn filtered_depth(&self) -> &Image<f32> {
        &self.filtered
    }

    /// Processes one rectified 8-bit pair taken at the kinematic pose `kinematic_pose`
    /// (`T_world_camera` of the left camera).
    pub fn process(
        &mut self,
        left: &GrayImage,
        right: &GrayImage,
        kinematic_pose: &Isometry3<f64>,
    ) -> Result<FrameReport> {
        let cam = self.calib.camera;
        if left.size() != (cam.width, cam.height) {
            return Err(StereoTsdfError::SizeMismatch {
                left: left.size(),
                right: (cam.width, cam.height),
            });
        }
        let disp = self.elas.compute(left, right)?;
        disparity_to_depth(disp, &self.calib, &mut self.depth)?;
        self.filter.apply(&self.depth, &mut self.filtered);
        let mut pose = *kinematic_pose;
        let mut icp_report = None;
        if self.settings.use_icp && self.has_prediction {
            // the prediction is cast at the kinematic pose of this frame
            self.volume
                .raycast(&self.icp_camera, kinematic_pose, &mut self.prediction);
            let r = self
                .icp
                .align(&self.filtered, &cam, &self.prediction, kinematic_pose)?;
            let shift = (r.pose.translation.vector - kinematic_pose.translation.vector).norm();
            if r.status != IcpStatus::TooFewCorrespondences
                && shift <= self.settings.max_icp_correction
            {
                pose = r.pose;
            }
            icp_report = Some(r);
        }
        let integration = self.volume.integrate(&self.filtered, &cam, &pose)?;
        self.has_prediction = true;
        Ok(FrameReport {
            elas: self.elas.report(),
            icp: icp_report,
            pose,
            integration,
        })
    }

    /// Same as [`GroundMapper::process`] for float images (`scale` maps them to 0..255).
    pub fn process_f32(
        &mut self,
        left: &[f32],
        right: &[f32],
        scale: f32,
        kinematic_pose: &Isometry3<f64>,
    ) -> Result<FrameReport> {
        let (w, h) = (self.calib.camera.width, self.calib.camera.height);
        let l = GrayImage::from_f32(w, h, left, scale)?;
        let r = GrayImage::from_f32(w, h, right, scale)?;
        self.process(&l, &r, kinematic_pose)
    }

    /// See [`TsdfVolume::height_at`].
    pub fn height_at(&self, x: f64, y: f64) -> Option<(f64, Vector3<f64>, f64)> {
        self.volume.height_at(x, y)
    }

    /// See [`TsdfVolume::max_height_under`].
    pub fn max_height_under(
        &self,
        center: [f64; 2],
        yaw: f64,
        half_extents: [f64; 2],
    ) -> Option<FootprintHeight> {
        self.volume.max_height_under(center, yaw, half_extents)
    }
}
