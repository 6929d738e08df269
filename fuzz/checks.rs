//! The checks behind the fuzz targets, one function per target, shared with the workspace's tests:
//! `crates/tracker/tests/fuzz_corpus.rs` runs them over `fuzz/corpus/<target>/` and
//! `fuzz/regressions/<target>/` on every `cargo test`, so an input a fuzzer once crashed stays a test.
//! Each function may return early on inputs it cannot use; it panics only on a real defect.
#![allow(dead_code)] // each fuzz target uses one of these

use mlfm_features::{FeatureExtractor, FeatureParams};
use mlfm_kinematics::PinholeCamera;
use mlfm_ranging::{DecodeParams, Rig, decode};
use mlfm_tracker::keyboard::Keyboard;
use mlfm_tracker::sequence::{parse_events, parse_groundtruth, parse_tracks};

/// The depth PNG decoder on arbitrary bytes, against a 64×48 camera (the seed corpus holds valid
/// 64×48 16-bit PNGs, so mutations reach the pixel decoding): an error or the right number of pixels.
pub(crate) fn depth_png(bytes: &[u8]) {
    let Ok(camera) = PinholeCamera::new(64, 48, 60.0, 60.0, 31.5, 23.5) else { return };
    if let Ok(depth) = mlfm_features::decode_depth_png(bytes, &camera) {
        assert_eq!(depth.len(), 64 * 48);
    }
}

/// camera.json's parser on arbitrary text: an error, or intrinsics that are finite and positive.
pub(crate) fn camera_json(bytes: &[u8]) {
    let Ok(text) = std::str::from_utf8(bytes) else { return };
    if let Ok(camera) = mlfm_features::parse_camera_json(text) {
        assert!(camera.width > 0 && camera.height > 0);
        assert!(camera.fx.is_finite() && camera.fy.is_finite() && camera.fx > 0.0 && camera.fy > 0.0);
        assert!(camera.cx.is_finite() && camera.cy.is_finite());
    }
}

/// keyboard.json's parser on arbitrary text: an error, or a keyboard whose queries give finite values
/// and that writes itself back to text that parses again.
pub(crate) fn keyboard_json(bytes: &[u8]) {
    let Ok(text) = std::str::from_utf8(bytes) else { return };
    if let Ok(k) = Keyboard::parse_json(text) {
        assert!(k.normal().is_finite());
        let centre = k.key_center('g').unwrap_or_default();
        assert!(centre.is_finite());
        assert!(k.height(centre).is_finite());
        let _ = k.key_at(centre);
        assert!(Keyboard::parse_json(&k.to_json()).is_ok());
    }
}

/// The rig parser (shared/docs/rig-format.md) on arbitrary text: an error, or a rig whose projections
/// and triangulations never panic.
pub(crate) fn rig_json(bytes: &[u8]) {
    let Ok(text) = std::str::from_utf8(bytes) else { return };
    if let Ok(rig) = Rig::parse_json(text) {
        let p = glam::DVec3::new(10.0, -5.0, 500.0);
        if let Some(coordinate) = rig.projector_coordinate(p) {
            let pixel = rig.camera.project(p);
            let _ = rig.triangulate(pixel, coordinate, 100.0, 2000.0);
        }
    }
}

/// The JSON-lines readers (tracks.jsonl, events.jsonl, groundtruth.jsonl) on arbitrary text.
pub(crate) fn jsonl(bytes: &[u8]) {
    let Ok(text) = std::str::from_utf8(bytes) else { return };
    if let Ok(tracks) = parse_tracks(text) {
        for t in tracks {
            assert!(t.fingertips.is_none_or(|f| f.iter().all(|p| p.is_finite())));
        }
    }
    let _ = parse_events(text);
    let _ = parse_groundtruth(text);
}

/// The stripe decoder on arbitrary images: the first two bytes choose the size (16–63 × 8–47), the
/// rest are the RGB pixels (repeated to fill). Decoding returns per-pixel depth that is finite and
/// non-negative, or an error.
pub(crate) fn stripe_decode(bytes: &[u8]) {
    let [a, b, rest @ ..] = bytes else { return };
    if rest.len() < 3 {
        return;
    }
    let (width, height) = (16 + *a as usize % 48, 8 + *b as usize % 40);
    let f = width as f64 * 0.9;
    let rig = format!(
        r#"{{"camera": {{"width": {width}, "height": {height}, "fx": {f}, "fy": {f}, "cx": {}, "cy": {}}},
            "projector": {{"width": 256, "height": 192, "fx": 350, "fy": 350, "cx": 127.5, "cy": 95.5}},
            "projector_from_camera": {{"rotation_vector": [0, 0.2, 0], "translation_mm": [-120, 0, 10]}},
            "pattern": {{"orientation": "vertical", "stripe_width_px": 2, "offset_px": 0,
                        "de_bruijn": {{"colors": 6, "window": 4}}}}}}"#,
        (width as f64 - 1.0) / 2.0,
        (height as f64 - 1.0) / 2.0
    );
    let Ok(rig) = Rig::parse_json(&rig) else { return };
    let pixels: Vec<[u8; 3]> = (0..width * height)
        .map(|i| {
            let k = (i * 3) % (rest.len() - rest.len() % 3);
            [rest[k], rest[k + 1], rest[k + 2]]
        })
        .collect();
    if let Ok(decoded) = decode(&rig, &pixels, &DecodeParams::default()) {
        assert_eq!(decoded.depth.len(), width * height);
        assert!(decoded.depth.iter().all(|z| z.is_finite() && *z >= 0.0));
    }
}

/// The feature extractor on arbitrary depth maps: the first bytes choose the size (8–95 × 8–71) and
/// how the rest become millimetres (raw little-endian u16, or 300 + 2·byte so that most maps hold
/// plausible near depths, or 0/65535 runs); the map is repeated to fill. Extraction, with the default
/// settings and with the dropout fill, returns features whose 3D points are finite, or an error.
pub(crate) fn features(bytes: &[u8]) {
    let [a, b, mode, rest @ ..] = bytes else { return };
    if rest.is_empty() {
        return;
    }
    let (width, height) = (8 + *a as usize % 88, 8 + *b as usize % 64);
    let f = width as f64 * 0.9;
    let Ok(camera) = PinholeCamera::new(width, height, f, f, (width as f64 - 1.0) / 2.0, (height as f64 - 1.0) / 2.0)
    else {
        return;
    };
    let depth: Vec<u16> = (0..width * height)
        .map(|i| match mode % 3 {
            0 => {
                let k = (2 * i) % (rest.len().max(2) - rest.len() % 2).max(1);
                u16::from_le_bytes([rest[k % rest.len()], rest[(k + 1) % rest.len()]])
            }
            1 => 300 + 2 * rest[i % rest.len()] as u16,
            _ => match rest[i % rest.len()] {
                0..=63 => 0,
                64..=127 => u16::MAX,
                v => 400 + v as u16,
            },
        })
        .collect();
    // the defaults, and with the dropout fill on
    let mut filled = FeatureParams::default();
    filled.segment.fill_unknown = mlfm_features::FillUnknown::Always;
    filled.segment.fill_unknown_mm = 8.0;
    for params in [FeatureParams::default(), filled] {
        let mut extractor = FeatureExtractor::new(params);
        if let Ok(features) = extractor.extract(&depth, &camera) {
            for tip in &features.fingertips {
                assert!(tip.position.is_none_or(|p| p.is_finite()), "{tip:?}");
            }
            assert!(features.samples.iter().all(|p| p.is_finite()));
        }
    }
}
