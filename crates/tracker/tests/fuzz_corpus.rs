//! The fuzz targets' checks (fuzz/checks.rs) over the committed seed corpus and every input a fuzzer
//! ever crashed (fuzz/regressions/<target>/), on every `cargo test` and on stable Rust.
#![allow(clippy::unwrap_used)]

#[path = "../../../fuzz/checks.rs"]
mod checks;

use std::path::Path;

fn run(target: &str, check: fn(&[u8])) {
    let root = Path::new(env!("CARGO_MANIFEST_DIR")).join("../../fuzz");
    let mut inputs = 0;
    for folder in ["corpus", "regressions"] {
        let Ok(entries) = std::fs::read_dir(root.join(folder).join(target)) else { continue };
        for entry in entries {
            let path = entry.unwrap().path();
            let bytes = std::fs::read(&path).unwrap();
            check(&bytes);
            // and a few truncations and bit flips of it
            for cut in [0, 1, 2, bytes.len() / 2, bytes.len().saturating_sub(1)] {
                check(&bytes[..cut.min(bytes.len())]);
            }
            for k in (0..bytes.len()).step_by(bytes.len() / 16 + 1) {
                let mut flipped = bytes.clone();
                flipped[k] ^= 0x5a;
                check(&flipped);
            }
            inputs += 1;
        }
    }
    assert!(inputs > 0, "no seed inputs for {target}");
}

#[test]
fn depth_png() {
    run("depth_png", checks::depth_png);
}

#[test]
fn camera_json() {
    run("camera_json", checks::camera_json);
}

#[test]
fn keyboard_json() {
    run("keyboard_json", checks::keyboard_json);
}

#[test]
fn rig_json() {
    run("rig_json", checks::rig_json);
}

#[test]
fn jsonl() {
    run("jsonl", checks::jsonl);
}

#[test]
fn stripe_decode() {
    run("stripe_decode", checks::stripe_decode);
}

#[test]
fn features() {
    run("features", checks::features);
}
