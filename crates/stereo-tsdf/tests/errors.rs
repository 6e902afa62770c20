//! Bad input gets a typed error (or `None` for queries), never a panic or a hang.

use nalgebra::{Isometry3, Translation3};
use stereo_tsdf::synthetic::head_pose;
use stereo_tsdf::*;

#[test]
fn bad_settings_and_inputs_are_rejected() {
    assert!(TsdfVolume::new(TsdfSettings::default().with_resolution(0.0, 0.04)).is_err());
    assert!(TsdfVolume::new(TsdfSettings::default().with_resolution(1e-6, 0.04)).is_err());
    assert!(TsdfVolume::new(TsdfSettings::default().with_resolution(0.01, f64::NAN)).is_err());
    assert!(TsdfVolume::new(TsdfSettings::default().with_max_blocks(0)).is_err());
    assert!(BilateralFilter::new(f64::INFINITY, 0.02).is_err());
    assert!(BilateralFilter::new(1e6, 0.02).is_err());
    assert!(BilateralFilter::new(1.5, -1.0).is_err());
    assert!(PinholeCamera::new(f64::NAN, 1.0, 0.0, 0.0, 10, 10).is_err());
    assert!(PinholeCamera::new(100.0, 100.0, 0.0, 0.0, 0, 10).is_err());
    let cam = PinholeCamera::new(100.0, 100.0, 31.5, 23.5, 64, 48).unwrap();
    assert!(StereoCalibration::new(cam, 0.0).is_err());
    assert!(Image::from_vec(4, 4, vec![0u8; 15]).is_err());
    assert!(GrayImage::from_f32(4, 4, &[0.0; 3], 255.0).is_err());
    assert!(matches!(
        GrayImage::load_png("/nonexistent.png"),
        Err(StereoTsdfError::Io { .. })
    ));

    let mut elas = Elas::new(ElasSettings {
        candidate_stepsize: 1000,
        ..ElasSettings::robotics().with_disparity_range(0, 16)
    });
    let img = GrayImage::filled(64, 48, 100);
    assert!(matches!(
        elas.compute(&img, &img),
        Err(StereoTsdfError::InvalidParameter { .. })
    ));
    let mut elas = Elas::new(ElasSettings::robotics().with_disparity_range(0, 16));
    assert!(matches!(
        elas.compute(&GrayImage::filled(8, 8, 0), &GrayImage::filled(8, 8, 0)),
        Err(StereoTsdfError::ImageTooSmall { .. })
    ));
    // a textureless pair is not an error: nothing is matched
    let d = elas.compute(&img, &img).unwrap();
    assert!(d.data().iter().all(|&x| x < 0.0));

    let mut vol = TsdfVolume::new(TsdfSettings::default()).unwrap();
    let depth = Image::filled(64, 48, 1.0f32);
    assert!(matches!(
        vol.integrate(&Image::filled(10, 10, 1.0), &cam, &head_pose(0.0, 0.0)),
        Err(StereoTsdfError::SizeMismatch { .. })
    ));
    let nan_pose = Isometry3::from_parts(
        Translation3::new(f64::NAN, 0.0, 0.0),
        head_pose(0.0, 0.0).rotation,
    );
    assert!(matches!(
        vol.integrate(&depth, &cam, &nan_pose),
        Err(StereoTsdfError::NonFinite { .. })
    ));
    // NaN depths are ignored, not propagated
    let mut nan_depth = depth.clone();
    nan_depth.data_mut()[100] = f32::NAN;
    vol.integrate(&nan_depth, &cam, &head_pose(0.0, 0.0))
        .unwrap();
    let mut pred = SurfacePrediction::new(cam);
    vol.raycast(&cam, &nan_pose, &mut pred); // returns, nothing found
    assert!(vol.height_at(f64::NAN, 0.0).is_none());
    assert!(vol.max_height_under([1.0, 0.0], 0.0, [1e9, 1e9]).is_none());
    assert!(
        vol.max_height_under([1.0, 0.0], f64::NAN, [0.1, 0.1])
            .is_none()
    );
    let icp = Icp::new(IcpSettings::default()).unwrap();
    assert!(
        icp.align(&Image::filled(3, 3, 1.0), &cam, &pred, &head_pose(0.0, 0.0))
            .is_err()
    );
    assert!(
        Icp::new(IcpSettings {
            max_distance: -1.0,
            ..Default::default()
        })
        .is_err()
    );
}
