//! Benchmark: decoding one simulated 640×480 colour-stripe capture of a hand over a desk (one core).
//!
//! `cargo bench -p mlfm-ranging`

use std::hint::black_box;

use glam::DVec3;
use mlfm_kinematics::{Dof, Finger, HandPose, HandShape};
use mlfm_models::{HandModel, Plane, Scene};
use mlfm_ranging::{Capture, CaptureParams, DecodeParams, Rig, decode, simulate};

fn main() {
    divan::main();
}

/// The rig and scene of `examples/capture_png.rs`.
fn capture() -> (Rig, Capture) {
    let rig = Rig::parse_json(
        r#"{"camera": {"width": 640, "height": 480, "fx": 575, "fy": 575, "cx": 319.5, "cy": 239.5},
            "projector": {"width": 1024, "height": 768, "fx": 1400, "fy": 1400, "cx": 511.5, "cy": 383.5},
            "projector_from_camera": {"rotation_vector": [0, 0.2, 0], "translation_mm": [-120, 0, 10]},
            "pattern": {"orientation": "vertical", "stripe_width_px": 8, "offset_px": 0,
                        "de_bruijn": {"colors": 6, "window": 4}}}"#,
    )
    .unwrap_or_else(|e| panic!("{e}"));
    let model = HandModel::new(&HandShape::default()).unwrap_or_else(|e| panic!("{e}"));
    let mut pose = HandPose::default();
    pose.set_translation(DVec3::new(0.0, 70.0, 470.0));
    pose.set_rotation_vector(DVec3::new(0.2, 0.0, -std::f64::consts::FRAC_PI_2));
    for f in [Finger::Index, Finger::Middle, Finger::Ring, Finger::Little] {
        pose.0[f.first_dof() + 2] = 0.35;
        pose.0[f.first_dof() + 3] = 0.5;
    }
    pose[Dof::ThumbMcpFlexion] = 0.3;
    let frames = model.kinematics.forward(&pose);
    let skinned = model.skin.skin(&frames);
    let desk = Plane::through(DVec3::new(0.0, 0.0, 520.0), DVec3::new(0.0, -0.3, -1.0));
    let scene = Scene::default().with_skin(&model.skin, &skinned).unwrap_or_else(|e| panic!("{e}")).with_plane(desk);
    let capture = simulate(&rig, &scene, &CaptureParams::default());
    (rig, capture)
}

#[divan::bench]
fn decode_640x480(bencher: divan::Bencher) {
    let (rig, capture) = capture();
    let params = DecodeParams::default();
    bencher.bench_local(|| decode(&rig, black_box(&capture.rgb), &params).map(|d| d.depth.len()));
}
