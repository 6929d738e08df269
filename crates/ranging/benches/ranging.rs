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
    let rig = Rig::parse_json(mlfm_ranging::example::RIG_JSON).unwrap_or_else(|e| panic!("{e}"));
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
