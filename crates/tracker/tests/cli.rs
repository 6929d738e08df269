//! The `mlfm` binary on bad input: a non-zero exit with one line naming the file and what is wrong,
//! and, for `track`, skipped frames with the output of the others kept; the same input gives the
//! same events, text and poses.
#![allow(clippy::unwrap_used)]

use std::path::{Path, PathBuf};
use std::process::Command;

use mlfm_tracker::sequence::camera_json;
use mlfm_tracker::synth::{Synth, SynthParams};

fn temp(name: &str) -> PathBuf {
    let dir = std::env::temp_dir().join(format!("mlfm-cli-{name}-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).unwrap();
    dir
}

/// Runs `mlfm` and returns (success, stdout, stderr).
fn mlfm(args: &[&str]) -> (bool, String, String) {
    let out = Command::new(env!("CARGO_BIN_EXE_mlfm")).args(args).output().unwrap();
    (out.status.success(), String::from_utf8_lossy(&out.stdout).into(), String::from_utf8_lossy(&out.stderr).into())
}

/// Asserts a failure whose stderr is one `mlfm: error:` line containing every `needle`.
fn fails_with(args: &[&str], needles: &[&str]) {
    let (ok, _, err) = mlfm(args);
    assert!(!ok, "{args:?} succeeded");
    let lines: Vec<&str> = err.lines().collect();
    assert_eq!(lines.len(), 1, "{args:?}: stderr {err:?}");
    assert!(lines[0].starts_with("mlfm: error: "), "{err}");
    for n in needles {
        assert!(lines[0].contains(n), "{args:?}: {err:?} lacks {n:?}");
    }
}

fn s(p: &Path) -> &str {
    p.to_str().unwrap()
}

#[test]
fn features_reports_bad_files() {
    let dir = temp("features");
    let camera = dir.join("camera.json");
    std::fs::write(&camera, camera_json(&mlfm_models::PinholeCamera::vga(), 30.0)).unwrap();
    let missing = dir.join("missing.png");
    fails_with(&["features", s(&missing), "--camera", s(&camera)], &["missing.png", "cannot read"]);
    let junk = dir.join("junk.png");
    std::fs::write(&junk, b"\x89PNG\r\n\x1a\n truncated").unwrap();
    fails_with(&["features", s(&junk), "--camera", s(&camera)], &["junk.png", "PNG"]);
    let eight = dir.join("eight.png");
    image::GrayImage::new(640, 480).save(&eight).unwrap();
    fails_with(&["features", s(&eight), "--camera", s(&camera)], &["eight.png", "16-bit"]);
    let small = dir.join("small.png");
    image::ImageBuffer::<image::Luma<u16>, Vec<u16>>::new(320, 240).save(&small).unwrap();
    fails_with(&["features", s(&small), "--camera", s(&camera)], &["small.png", "320", "640"]);
    let bad_camera = dir.join("bad_camera.json");
    std::fs::write(&bad_camera, r#"{"width": 640, "intrinsic_matrix": [575, 0, 0, 0, 575, 0, 319.5, 239.5, 1]}"#)
        .unwrap();
    fails_with(&["features", s(&small), "--camera", s(&bad_camera)], &["bad_camera.json", "height"]);
    std::fs::write(&bad_camera, r#"{"width": 640, "height": 480, "intrinsic_matrix": [NaN]}"#).unwrap();
    fails_with(&["features", s(&small), "--camera", s(&bad_camera)], &["bad_camera.json", "JSON"]);
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn track_skips_bad_frames_keeps_output_and_repeats_itself() {
    let dir = temp("track");
    let seq = dir.join("seq");
    let synth = Synth::new(&SynthParams { text: "j".into(), seed: 21, ..SynthParams::default() }).unwrap();
    synth.write(&seq, |_, _| {}).unwrap();
    let length = format!("{:.1}", synth.shape.hand_length_mm);
    // an unwritable output folder: below a file
    let blocker = dir.join("file");
    std::fs::write(&blocker, b"x").unwrap();
    fails_with(&["track", s(&seq), "--out", s(&blocker.join("out")), "--hand-length", &length], &["file"]);
    // a keyboard.json with a missing field
    let kb = std::fs::read_to_string(seq.join("keyboard.json")).unwrap();
    std::fs::write(seq.join("keyboard.json"), r#"{"layout": "ansi-qwerty", "pitch_mm": 19.05}"#).unwrap();
    fails_with(
        &["track", s(&seq), "--out", s(&dir.join("o0")), "--hand-length", &length],
        &["keyboard.json", "origin_mm"],
    );
    std::fs::write(seq.join("keyboard.json"), kb).unwrap();
    // a truncated frame is skipped, reported, and the other frames are tracked and written
    let runs: Vec<PathBuf> = (1..=2).map(|k| dir.join(format!("o{k}"))).collect();
    std::fs::write(seq.join("depth/000002.png"), b"\x89PNG\r\n\x1a\n").unwrap();
    for out in &runs {
        let (ok, stdout, stderr) = mlfm(&["track", s(&seq), "--out", s(out), "--hand-length", &length]);
        assert!(ok, "{stderr}");
        assert!(stdout.contains("1 skipped"), "{stdout}");
        assert!(stderr.contains("000002.png"), "{stderr}");
        let tracks = std::fs::read_to_string(out.join("tracks.jsonl")).unwrap();
        assert_eq!(tracks.lines().count(), synth.len());
        for line in tracks.lines() {
            let v: serde_json::Value = serde_json::from_str(line).unwrap();
            let pose = v["pose"].as_array().map(|p| p.iter().all(|x| x.as_f64().is_some_and(f64::is_finite)));
            assert!(pose.unwrap_or(true), "{line}");
        }
    }
    // determinism: events and text byte-identical, tracks identical but for the timings
    for name in ["events.jsonl", "text.txt"] {
        assert_eq!(std::fs::read(runs[0].join(name)).unwrap(), std::fs::read(runs[1].join(name)).unwrap(), "{name}");
    }
    let strip = |p: &Path| -> Vec<serde_json::Value> {
        std::fs::read_to_string(p.join("tracks.jsonl"))
            .unwrap()
            .lines()
            .map(|l| {
                let mut v: serde_json::Value = serde_json::from_str(l).unwrap();
                v.as_object_mut().unwrap().remove("ms");
                v
            })
            .collect()
    };
    assert_eq!(strip(&runs[0]), strip(&runs[1]));
    let _ = std::fs::remove_dir_all(&dir);
}
