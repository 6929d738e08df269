//! The stripe decoder on arbitrary images: the first two bytes choose the size (16–63 × 8–47), the
//! rest are the RGB pixels (repeated to fill). Decoding returns per-pixel depth that is finite and
//! non-negative, or an error; never a panic.
#![no_main]

use libfuzzer_sys::fuzz_target;
use mlfm_ranging::{DecodeParams, Rig, decode};

fuzz_target!(|bytes: &[u8]| {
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
});
