//! Benchmark: decoding one simulated 640×480 colour-stripe capture of a hand over a desk, on one core
//! and with the rows on rayon's threads.
//!
//! `cargo bench -p mlfm-ranging`

use std::hint::black_box;

use mlfm_kinematics::HandShape;
use mlfm_models::{HandModel, Scene};
use mlfm_ranging::{Capture, CaptureParams, DecodeParams, Rig, decode, simulate};

fn main() {
    divan::main();
}

/// The reference rig and scene ([`mlfm_ranging::example`]).
fn capture() -> (Rig, Capture) {
    capture_through(mlfm_ranging::example::RIG_JSON)
}

/// The reference scene through the rig of `rig_json`.
fn capture_through(rig_json: &str) -> (Rig, Capture) {
    let rig = Rig::parse_json(rig_json).unwrap_or_else(|e| panic!("{e}"));
    let model = HandModel::new(&HandShape::default()).unwrap_or_else(|e| panic!("{e}"));
    let frames = model.kinematics.forward(&mlfm_ranging::example::hand_pose());
    let skinned = model.skin.skin(&frames);
    let desk = mlfm_ranging::example::desk();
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

#[divan::bench]
fn decode_640x480_rayon(bencher: divan::Bencher) {
    let (rig, capture) = capture();
    let params = DecodeParams { parallel: true, ..DecodeParams::default() };
    bencher.bench_local(|| decode(&rig, black_box(&capture.rgb), &params).map(|d| d.depth.len()));
}

/// The reference rig with a camera lens's radial–tangential distortion, as every real one has.
#[divan::bench]
fn decode_640x480_distorted_camera(bencher: divan::Bencher) {
    let rig_json = mlfm_ranging::example::RIG_JSON.replace(
        r#""cx": 319.5, "cy": 239.5}"#,
        r#""cx": 319.5, "cy": 239.5, "distortion": [-0.2, 0.05, 0.001, -0.001, 0]}"#,
    );
    assert_ne!(rig_json, mlfm_ranging::example::RIG_JSON, "the camera's entry moved");
    let (rig, capture) = capture_through(&rig_json);
    let params = DecodeParams::default();
    bencher.bench_local(|| decode(&rig, black_box(&capture.rgb), &params).map(|d| d.depth.len()));
}
