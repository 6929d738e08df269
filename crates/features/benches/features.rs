//! Benchmark: the whole feature extraction of a rendered 640×480 frame (one core): a clean frame of
//! the hand alone, and a sensor-like one — a forearm running off the image's bottom, noise of
//! σ 1.1 mm, dropouts along depth edges — as `mlfm track` sees them.
//!
//! `cargo bench -p mlfm-features`

use std::hint::black_box;

use glam::DVec3;
use mlfm_features::{FeatureExtractor, FeatureParams, Features};
use mlfm_kinematics::{Finger, HandPose, HandShape, PinholeCamera, Segment};
use mlfm_models::{EllipsoidSpec, HandModel, Plane, PosedEllipsoid, PosedEllipsoids, Scene, render};

fn main() {
    divan::main();
}

fn frame() -> (Vec<u16>, PinholeCamera) {
    scene(false)
}

/// The hand over a desk, with a forearm, noise and edge dropouts when `sensor_like`.
fn scene(sensor_like: bool) -> (Vec<u16>, PinholeCamera) {
    let hand = HandModel::new(&HandShape::default()).unwrap_or_else(|e| panic!("{e}"));
    let mut pose = HandPose::default();
    pose.set_translation(DVec3::new(0.0, 90.0, 480.0));
    pose.set_rotation_vector(DVec3::new(0.0, 0.0, -std::f64::consts::FRAC_PI_2));
    for f in [Finger::Index, Finger::Middle, Finger::Ring, Finger::Little] {
        pose.0[f.first_dof() + 1] = 0.12;
        pose.0[f.first_dof() + 2] = 0.15;
    }
    let frames = hand.kinematics.forward(&pose);
    let skin = hand.skin.skin(&frames);
    let desk = Plane { normal: DVec3::new(0.0, -0.34, 0.94).normalize(), offset: 560.0 };
    let camera = PinholeCamera::vga();
    let mut scene = Scene::default().with_skin(&hand.skin, &skin).unwrap_or_else(|e| panic!("{e}")).with_plane(desk);
    if sensor_like {
        // a forearm: an ellipsoid along the hand's −x from the wrist
        let wrist = frames.camera_from_wrist;
        let radii = DVec3::new(200.0, 30.0, 24.0);
        let camera_from_unit = glam::DAffine3 {
            matrix3: wrist.matrix3 * glam::DMat3::from_diagonal(radii),
            translation: wrist.transform_point3(DVec3::new(-190.0, 0.0, 0.0)),
        };
        let arm = PosedEllipsoid {
            spec: EllipsoidSpec { segment: Segment::Palm, center: DVec3::ZERO, radii },
            camera_from_unit,
            unit_from_camera: camera_from_unit.inverse(),
        };
        scene = scene.with_ellipsoids(PosedEllipsoids { items: vec![arm] });
    }
    let image = render(&scene, &camera, true);
    let (w, h) = (camera.width, camera.height);
    let mut rng = 0x6d6c_666du64;
    let mut uniform = move || {
        rng ^= rng << 13;
        rng ^= rng >> 7;
        rng ^= rng << 17;
        (rng >> 11) as f64 / (1u64 << 53) as f64
    };
    let depth = (0..w * h)
        .map(|i| {
            let z = f64::from(image.depth[i]);
            if !sensor_like || z <= 0.0 {
                return z.round() as u16;
            }
            // a depth edge nearby: dropped half the time
            let (x, y) = (i % w, i / w);
            let edge = [(1i64, 0i64), (-1, 0), (0, 1), (0, -1)].iter().any(|(dx, dy)| {
                let (u, v) = (x as i64 + dx, y as i64 + dy);
                u >= 0 && v >= 0 && (u as usize) < w && (v as usize) < h && {
                    let n = f64::from(image.depth[v as usize * w + u as usize]);
                    n <= 0.0 || (n - z).abs() > 15.0
                }
            });
            if edge && uniform() < 0.5 {
                return 0;
            }
            // σ 1.1 mm at 500 mm, growing with z², by Box–Muller
            let (u1, u2) = (uniform().max(1e-300), uniform());
            let n = (-2.0 * u1.ln()).sqrt() * (std::f64::consts::TAU * u2).cos();
            (z + 1.1 * (z / 500.0).powi(2) * n).round() as u16
        })
        .collect();
    (depth, camera)
}

#[divan::bench]
fn extract_640x480(bencher: divan::Bencher) {
    let (depth, camera) = frame();
    let mut extractor = FeatureExtractor::new(FeatureParams::default());
    let mut out = Features::default();
    bencher.bench_local(|| {
        extractor.extract_into(black_box(&depth), &camera, &mut out).unwrap_or_else(|e| panic!("{e}"));
        black_box(out.fingertips.len())
    });
}

#[divan::bench]
fn extract_640x480_sensor_like(bencher: divan::Bencher) {
    let (depth, camera) = scene(true);
    let mut extractor = FeatureExtractor::new(FeatureParams::default());
    let mut out = Features::default();
    bencher.bench_local(|| {
        extractor.extract_into(black_box(&depth), &camera, &mut out).unwrap_or_else(|e| panic!("{e}"));
        black_box(out.fingertips.len())
    });
}
