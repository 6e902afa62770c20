//! Ground reconstruction from a stereo head (Ramos et al. 2014, Sec. 4.1): ELAS disparity,
//! depth with a bilateral filter, projective point-to-plane ICP, KinectFusion TSDF fusion in a
//! block-sparse volume, ray casting, and ground-height queries for foot landing (Sec. 4.2).
//!
#![doc = include_str!("../README.md")]
#![warn(missing_docs)]
// `!(x > 0.0)` is used on purpose: it is also true for NaN.
#![allow(clippy::neg_cmp_op_on_partial_ord)]

pub mod camera;
mod cpu;
pub mod depth;
pub mod elas;
pub mod error;
pub mod icp;
pub mod image;
pub mod pfm;
pub mod pipeline;
pub mod synthetic;
pub mod tsdf;

pub use camera::{PinholeCamera, StereoCalibration};
pub use depth::{BilateralFilter, disparity_to_depth};
pub use elas::{DisparityMap, Elas, ElasReport, ElasSettings, INVALID_DISPARITY, SupportPoint};
pub use error::{Result, StereoTsdfError};
pub use icp::{Icp, IcpReport, IcpSettings, IcpStatus};
pub use image::{GrayImage, Image};
pub use pipeline::{FrameReport, GroundMapper, GroundMapperSettings};
pub use tsdf::{
    FootprintHeight, IntegrationReport, SurfacePrediction, TsdfSettings, TsdfVolume, fuse,
    measurement_weight, psi,
};
