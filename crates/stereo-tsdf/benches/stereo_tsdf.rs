//! Hot paths of the ground reconstruction, per 640x480 frame unless stated.

use criterion::{Criterion, criterion_group, criterion_main};
use std::hint::black_box;
use stereo_tsdf::synthetic::{Appearance, Terrain, head_pose, render_depth, render_stereo};
use stereo_tsdf::{
    BilateralFilter, Elas, ElasSettings, Icp, IcpSettings, Image, PinholeCamera, StereoCalibration,
    SurfacePrediction, TsdfSettings, TsdfVolume, disparity_to_depth,
};

fn benches(c: &mut Criterion) {
    let cam = PinholeCamera::new(525.0, 525.0, 319.5, 239.5, 640, 480).unwrap();
    let calib = StereoCalibration::new(cam, 0.12).unwrap();
    let terrain = Terrain::rough();
    let pose = head_pose(0.0, 0.0);
    let frame = render_stereo(
        &terrain,
        &calib,
        &pose,
        &Appearance {
            noise_sigma: 1.0,
            ..Default::default()
        },
    );
    let mut elas = Elas::new(ElasSettings::robotics().with_disparity_range(0, 64));
    c.bench_function("elas_disparity_640x480_d64", |b| {
        b.iter(|| {
            elas.compute(black_box(&frame.left), black_box(&frame.right))
                .unwrap();
        })
    });
    // the closed loop's resolution and range (crates/rough-walk: 320x240, disparities 0..64)
    let calib_half = StereoCalibration::new(cam.downscaled(2), 0.12).unwrap();
    let frame_half = render_stereo(
        &terrain,
        &calib_half,
        &pose,
        &Appearance {
            noise_sigma: 1.0,
            ..Default::default()
        },
    );
    let mut elas_half = Elas::new(ElasSettings::robotics().with_disparity_range(0, 64));
    c.bench_function("elas_disparity_320x240_d64", |b| {
        b.iter(|| {
            elas_half
                .compute(black_box(&frame_half.left), black_box(&frame_half.right))
                .unwrap();
        })
    });
    let disp = elas.compute(&frame.left, &frame.right).unwrap().clone();
    let mut depth = Image::filled(0, 0, 0.0);
    disparity_to_depth(&disp, &calib, &mut depth).unwrap();
    let filter = BilateralFilter::new(1.5, 0.02).unwrap();
    let mut filtered = Image::filled(0, 0, 0.0);
    c.bench_function("bilateral_640x480_r3", |b| {
        b.iter(|| filter.apply(black_box(&depth), &mut filtered))
    });
    filter.apply(&depth, &mut filtered);

    // a volume holding a few frames, then one more frame per iteration
    let exact: Vec<_> = (0..4)
        .map(|k| {
            let p = head_pose(0.03 * k as f64, 0.0);
            (render_depth(&terrain, &cam, &p), p)
        })
        .collect();
    let mut vol = TsdfVolume::new(TsdfSettings::default()).unwrap();
    for (d, p) in &exact[..3] {
        vol.integrate(d, &cam, p).unwrap();
    }
    let (d3, p3) = &exact[3];
    c.bench_function("tsdf_integrate_640x480", |b| {
        b.iter(|| vol.integrate(black_box(d3), &cam, p3).unwrap())
    });
    let cam_half = cam.downscaled(2);
    let d3_half = render_depth(&terrain, &cam_half, p3);
    c.bench_function("tsdf_integrate_320x240", |b| {
        b.iter(|| vol.integrate(black_box(&d3_half), &cam_half, p3).unwrap())
    });
    let mut pred = SurfacePrediction::new(cam);
    c.bench_function("raycast_640x480", |b| {
        b.iter(|| vol.raycast(&cam, black_box(p3), &mut pred))
    });
    let cam2 = cam.downscaled(2);
    let mut pred2 = SurfacePrediction::new(cam2);
    c.bench_function("raycast_320x240", |b| {
        b.iter(|| vol.raycast(&cam2, black_box(p3), &mut pred2))
    });
    vol.raycast(&cam2, p3, &mut pred2);
    let d2 = render_depth(&terrain, &cam2, &head_pose(0.04, 0.01));
    let icp = Icp::new(IcpSettings {
        max_iterations: 1,
        ..Default::default()
    })
    .unwrap();
    c.bench_function("icp_iteration_320x240", |b| {
        b.iter(|| icp.align(black_box(&d2), &cam2, &pred2, p3).unwrap())
    });
}

criterion_group! {
    name = group;
    config = Criterion::default().sample_size(10).warm_up_time(std::time::Duration::from_millis(500)).measurement_time(std::time::Duration::from_secs(3));
    targets = benches
}
criterion_main!(group);
