//! The feature extractor on arbitrary depth maps: the first bytes choose the size (8–95 × 8–71) and
//! how the rest become millimetres (raw little-endian u16, or 300 + 2·byte so that most maps hold
//! plausible near depths, or 0/65535 runs); the map is repeated to fill. Extraction returns features
//! whose 3D points are finite, or an error; never a panic.
#![no_main]

use libfuzzer_sys::fuzz_target;
use mlfm_features::{FeatureExtractor, FeatureParams};
use mlfm_kinematics::PinholeCamera;

fuzz_target!(|bytes: &[u8]| {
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
    let mut extractor = FeatureExtractor::new(FeatureParams::default());
    if let Ok(features) = extractor.extract(&depth, &camera) {
        for tip in &features.fingertips {
            assert!(tip.position.is_none_or(|p| p.is_finite()), "{tip:?}");
        }
        assert!(features.samples.iter().all(|p| p.is_finite()));
    }
});
