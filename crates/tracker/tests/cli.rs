//! The `mlfm` binary on bad input: a non-zero exit with one line naming the file and what is wrong,
//! and, for `track`, skipped frames with the output of the others kept; the same input gives the
//! same events, text and poses.
#![allow(clippy::unwrap_used)]

use std::path::{Path, PathBuf};
use std::process::Command;

use mlfm_tracker::sequence::camera_json;
use mlfm_tracker::synth::{MotionKind, Synth, SynthParams};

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
    // a given length alone: the breadth in the default proportion; with a breadth, that breadth
    let (_, stdout, _) = mlfm(&["track", s(&seq), "--out", s(&dir.join("o7")), "--hand-length", "189"]);
    assert!(stdout.contains("hand 189 × 84 mm (length given, breadth in proportion; metacarpals"), "{stdout}");
    // the shape it tracked with, written and read back: the same model, nothing estimated
    let written = dir.join("o7").join("hand_shape.json");
    let (ok, stdout, stderr) = mlfm(&["track", s(&seq), "--out", s(&dir.join("o8")), "--hand-shape", s(&written)]);
    assert!(ok, "{stderr}");
    assert!(stdout.contains("(the shape given;"), "{stdout}");
    let read = |p: &Path| serde_json::from_str::<serde_json::Value>(&std::fs::read_to_string(p).unwrap()).unwrap();
    assert_eq!(read(&written), read(&dir.join("o8").join("hand_shape.json")));
    // bad shapes: a clear error naming the file
    let bad = dir.join("bad_shape.json");
    fails_with(&["track", s(&seq), "--out", s(&dir.join("o9")), "--hand-shape", s(&bad)], &["bad_shape.json", "read"]);
    std::fs::write(&bad, r#"{"side": "right", "hand_length_mm": 189}"#).unwrap();
    fails_with(
        &["track", s(&seq), "--out", s(&dir.join("o9")), "--hand-shape", s(&bad)],
        &["bad_shape.json", "not a hand shape"],
    );
    let mut shape = read(&written);
    shape["fingers"][1]["lengths_mm"][2] = serde_json::json!(-4.0);
    std::fs::write(&bad, shape.to_string()).unwrap();
    fails_with(&["track", s(&seq), "--out", s(&dir.join("o9")), "--hand-shape", s(&bad)], &["bad_shape.json", "index"]);
    fails_with(
        &["track", s(&seq), "--out", s(&dir.join("o9")), "--hand-shape", s(&written), "--hand", "left"],
        &["right hand", "left"],
    );
    // a usage error (clap's exit code 2)
    let (ok, _, stderr) =
        mlfm(&["track", s(&seq), "--out", s(&dir.join("o9")), "--hand-shape", s(&written), "--hand-length", "189"]);
    assert!(!ok && stderr.contains("--hand-length"), "{stderr}");
    let breadth = format!("{:.1}", synth.shape.hand_breadth_mm);
    let (ok, stdout, stderr) =
        mlfm(&["track", s(&seq), "--out", s(&dir.join("o5")), "--hand-length", &length, "--hand-breadth", &breadth]);
    assert!(ok, "{stderr}");
    assert!(stdout.contains(&format!("× {:.0} mm (given;", synth.shape.hand_breadth_mm)), "{stdout}");
    fails_with(&["track", s(&seq), "--out", s(&dir.join("o6")), "--hand-breadth", "84"], &["--hand-length"]);
    fails_with(
        &["track", s(&seq), "--out", s(&dir.join("o6")), "--hand-length", "189", "--hand-breadth=-3"],
        &["--hand-breadth", "-3"],
    );
    for bad in ["--follow=0", "--follow=NaN", "--follow=-2"] {
        fails_with(&["track", s(&seq), "--out", s(&dir.join("o6")), bad], &["--follow"]);
    }
    // determinism: with --no-timings every output is byte-identical, whatever the thread count
    let quiet: Vec<PathBuf> = (3..=4).map(|k| dir.join(format!("o{k}"))).collect();
    for (out, threads) in quiet.iter().zip(["1", "2"]) {
        let status = Command::new(env!("CARGO_BIN_EXE_mlfm"))
            .args(["track", s(&seq), "--out", s(out), "--hand-length", &length, "--no-timings", "--threads", threads])
            .env("RAYON_NUM_THREADS", threads)
            .output()
            .unwrap();
        assert!(status.status.success());
    }
    for name in ["tracks.jsonl", "events.jsonl", "text.txt"] {
        assert_eq!(std::fs::read(quiet[0].join(name)).unwrap(), std::fs::read(quiet[1].join(name)).unwrap(), "{name}");
    }
    // and with timings they differ only there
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
    assert_eq!(strip(&runs[0]), strip(&quiet[0]));
    let _ = std::fs::remove_dir_all(&dir);
}

/// A run stopped by SIGKILL mid-sequence leaves only whole lines in tracks.jsonl.
#[test]
fn killed_track_leaves_whole_lines() {
    let dir = temp("kill");
    let seq = dir.join("seq");
    let synth = Synth::new(&SynthParams { text: "jk".into(), seed: 22, ..SynthParams::default() }).unwrap();
    synth.write(&seq, |_, _| {}).unwrap();
    let out = dir.join("out");
    let mut child = Command::new(env!("CARGO_BIN_EXE_mlfm"))
        .args(["track", s(&seq), "--out", s(&out), "--hand-length", "189"])
        .stdout(std::process::Stdio::null())
        .stderr(std::process::Stdio::null())
        .spawn()
        .unwrap();
    let tracks = out.join("tracks.jsonl");
    let started = std::time::Instant::now();
    while std::fs::read_to_string(&tracks).map_or(0, |t| t.lines().count()) < 5 {
        assert!(started.elapsed().as_secs() < 120, "no progress");
        std::thread::sleep(std::time::Duration::from_millis(20));
    }
    child.kill().unwrap();
    child.wait().unwrap();
    let text = std::fs::read_to_string(&tracks).unwrap();
    assert!(text.ends_with('\n'), "a half-written last line");
    let lines: Vec<&str> = text.lines().collect();
    assert!(lines.len() >= 5 && lines.len() < synth.len(), "{} lines", lines.len());
    for (k, line) in lines.iter().enumerate() {
        let v: serde_json::Value = serde_json::from_str(line).unwrap();
        assert_eq!(v["frame"].as_u64(), Some(k as u64));
    }
    // what was written is readable by the evaluation
    assert!(mlfm_tracker::sequence::read_tracks(&tracks).is_ok());
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn eval_reports_bad_files() {
    let dir = temp("eval");
    let seq = dir.join("seq");
    let synth = Synth::new(&SynthParams { text: "k".into(), seed: 23, ..SynthParams::default() }).unwrap();
    synth.write(&seq, |_, _| {}).unwrap();
    let out = dir.join("out");
    fails_with(&["eval", s(&seq), s(&out)], &["tracks.jsonl", "cannot read"]);
    std::fs::create_dir_all(&out).unwrap();
    std::fs::write(out.join("tracks.jsonl"), "{\"frame\": 0, \"fingertips_mm\": null}\n{\"frame\": 1, \"finger")
        .unwrap();
    std::fs::write(out.join("events.jsonl"), "").unwrap();
    fails_with(&["eval", s(&seq), s(&out)], &["tracks.jsonl:2", "not valid JSON"]);
    std::fs::write(out.join("tracks.jsonl"), "{\"fingertips_mm\": null}\n").unwrap();
    fails_with(&["eval", s(&seq), s(&out)], &["tracks.jsonl:1", "frame"]);
    std::fs::write(out.join("tracks.jsonl"), "{\"frame\": 0, \"fingertips_mm\": {\"thumb\": [1, 2]}}\n").unwrap();
    fails_with(&["eval", s(&seq), s(&out)], &["tracks.jsonl:1"]);
    std::fs::write(out.join("tracks.jsonl"), "").unwrap();
    std::fs::write(out.join("events.jsonl"), "{\"frame\": 3, \"key\": \"kk\", \"finger\": \"index\"}\n").unwrap();
    fails_with(&["eval", s(&out), s(&out)], &["camera.json", "cannot read"]);
    std::fs::copy(seq.join("camera.json"), out.join("camera.json")).unwrap();
    fails_with(&["eval", s(&out), s(&out)], &["groundtruth.jsonl", "cannot read"]);
    fails_with(&["eval", s(&seq), s(&out)], &["events.jsonl:1", "one character"]);
    std::fs::write(seq.join("groundtruth.jsonl"), "[1, 2, 3]\n").unwrap();
    fails_with(&["eval", s(&seq), s(&out)], &["groundtruth.jsonl:1", "frame"]);
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn eval_features_scores_a_sequence_and_reports_bad_files() {
    let dir = temp("eval_features");
    let seq = dir.join("seq");
    let params = SynthParams { text: "g".into(), seed: 29, kind: MotionKind::Spread, ..SynthParams::default() };
    Synth::new(&params).unwrap().write(&seq, |_, _| {}).unwrap();
    let (ok, stdout, stderr) = mlfm(&["eval-features", s(&seq)]);
    assert!(ok, "{stderr}");
    let last = stdout.lines().last().unwrap_or_default();
    let summary: serde_json::Value = serde_json::from_str(last).unwrap();
    // the flat hand's fingers: most found, within the 4 mm goal, few false candidates (the goal of 2
    // per 100 frames is not met on every seed: 0.7 on seed 11 and 4.3 on this one, 12.1 before the
    // corners of the wrist's cut were taken out; docs/FEATURES.md)
    assert!(summary["found_rate"].as_f64().is_some_and(|r| r > 0.5), "{last}");
    assert!(summary["false_per_100_frames"].as_f64().is_some_and(|r| r <= 6.0), "{last}");
    assert!(summary["error_mm"]["mean"].as_f64().is_some_and(|e| e <= 4.0), "{last}");
    std::fs::write(seq.join("groundtruth.jsonl"), "{\"frame\": 0}\n").unwrap();
    fails_with(&["eval-features", s(&seq)], &["groundtruth.jsonl:1"]);
    std::fs::remove_file(seq.join("groundtruth.jsonl")).unwrap();
    fails_with(&["eval-features", s(&seq)], &["groundtruth.jsonl", "no ground truth"]);
    fails_with(&["eval-features", s(&dir.join("nowhere"))], &["nowhere", "not a sequence folder"]);
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn range_reports_bad_files() {
    let dir = temp("range");
    let rig = dir.join("rig.json");
    let good_rig = r#"{"camera": {"width": 64, "height": 48, "fx": 60, "fy": 60, "cx": 31.5, "cy": 23.5},
        "projector": {"width": 256, "height": 192, "fx": 350, "fy": 350, "cx": 127.5, "cy": 95.5},
        "projector_from_camera": {"rotation_vector": [0, 0.2, 0], "translation_mm": [-120, 0, 10]},
        "pattern": {"orientation": "vertical", "stripe_width_px": 2, "offset_px": 0,
                    "de_bruijn": {"colors": 6, "window": 4}}}"#;
    std::fs::write(&rig, good_rig).unwrap();
    let out = dir.join("depth.png");
    let missing = dir.join("missing.png");
    fails_with(&["range", s(&missing), "--rig", s(&rig), "--out", s(&out)], &["missing.png"]);
    let junk = dir.join("junk.png");
    std::fs::write(&junk, b"\x89PNG\r\n\x1a\n truncated").unwrap();
    fails_with(&["range", s(&junk), "--rig", s(&rig), "--out", s(&out)], &["junk.png", "readable"]);
    let gray = dir.join("gray16.png");
    image::ImageBuffer::<image::Luma<u16>, Vec<u16>>::new(64, 48).save(&gray).unwrap();
    fails_with(&["range", s(&gray), "--rig", s(&rig), "--out", s(&out)], &["gray16.png", "8-bit RGB"]);
    let small = dir.join("small.png");
    image::RgbImage::new(32, 24).save(&small).unwrap();
    fails_with(&["range", s(&small), "--rig", s(&rig), "--out", s(&out)], &["small.png", "32", "64"]);
    let capture = dir.join("capture.png");
    image::RgbImage::from_fn(64, 48, |x, _| image::Rgb([(x * 40 % 256) as u8, 0, 255])).save(&capture).unwrap();
    let bad_rig = dir.join("bad_rig.json");
    std::fs::write(&bad_rig, good_rig.replace(r#""fy": 60, "#, "")).unwrap();
    fails_with(&["range", s(&capture), "--rig", s(&bad_rig), "--out", s(&out)], &["bad_rig.json", "fy"]);
    std::fs::write(&bad_rig, good_rig.replace(r#""fx": 60"#, r#""fx": NaN"#)).unwrap();
    fails_with(&["range", s(&capture), "--rig", s(&bad_rig), "--out", s(&out)], &["bad_rig.json", "JSON"]);
    for bad in ["--min-confidence=1.5", "--min-confidence=-0.1", "--min-confidence=NaN"] {
        fails_with(
            &["range", s(&capture), "--rig", s(&rig), "--out", s(&out), bad],
            &["--min-confidence", "within 0 and 1"],
        );
    }
    let blocker = dir.join("file");
    std::fs::write(&blocker, b"x").unwrap();
    let unwritable = blocker.join("depth.png");
    fails_with(&["range", s(&capture), "--rig", s(&rig), "--out", s(&unwritable)], &["file/depth.png"]);
    // colour calibration: the same readers, and a capture that shows no pattern on a surface is
    // refused with a reason, the rig file untouched
    let calibrated = dir.join("calibrated.json");
    fails_with(&["calibrate-colors", s(&missing), "--rig", s(&rig), "--out", s(&calibrated)], &["missing.png"]);
    fails_with(
        &["calibrate-colors", s(&gray), "--rig", s(&rig), "--out", s(&calibrated)],
        &["gray16.png", "8-bit RGB"],
    );
    fails_with(&["calibrate-colors", s(&capture), "--rig", s(&bad_rig), "--out", s(&calibrated)], &["bad_rig.json"]);
    fails_with(
        &["calibrate-colors", s(&capture), "--rig", s(&rig), "--out", s(&calibrated)],
        &["capture.png", "plain"],
    );
    assert!(!calibrated.exists());
    // and a capture it can read decodes to a 16-bit PNG of the camera's size
    let (ok, _, err) = mlfm(&["range", s(&capture), "--rig", s(&rig), "--out", s(&out)]);
    assert!(ok, "{err}");
    let depth = image::open(&out).unwrap();
    assert_eq!((depth.width(), depth.height(), depth.color()), (64, 48, image::ColorType::L16));
    // the sequence form: color/ → depth/ + camera.json; an unreadable capture is named and skipped,
    // the others written, the exit status non-zero
    let seq = dir.join("seq");
    fails_with(&["range", s(&dir), "--rig", s(&rig), "--out", s(&seq)], &["color", "cannot list"]);
    std::fs::create_dir_all(seq.join("color")).unwrap();
    fails_with(&["range", s(&seq), "--rig", s(&rig), "--out", s(&seq)], &["color", "no captures"]);
    std::fs::copy(&capture, seq.join("color/000000.png")).unwrap();
    std::fs::copy(&capture, seq.join("color/000002.png")).unwrap();
    std::fs::write(seq.join("color/000001.png"), b"junk").unwrap();
    let decoded = dir.join("decoded");
    fails_with(&["range", s(&seq), "--rig", s(&rig), "--out", s(&decoded)], &["000001.png", "1 of 3"]);
    assert!(decoded.join("depth/000000.png").exists() && decoded.join("depth/000002.png").exists());
    assert!(!decoded.join("depth/000001.png").exists());
    let camera = mlfm_features::read_camera_json(&decoded.join("camera.json")).unwrap();
    assert_eq!((camera.width, camera.height, camera.fx, camera.cx), (64, 48, 60.0, 31.5));
    std::fs::remove_file(seq.join("color/000001.png")).unwrap();
    let (ok, _, err) = mlfm(&["range", s(&seq), "--rig", s(&rig), "--out", s(&seq)]);
    assert!(ok, "{err}");
    assert!(seq.join("depth/000002.png").exists() && seq.join("camera.json").exists());
    // a camera with lens distortion: the depth is resampled to its ideal pinhole image
    let distorted = dir.join("distorted.json");
    std::fs::write(
        &distorted,
        good_rig.replace(r#""cy": 23.5}"#, r#""cy": 23.5, "distortion": [-0.2, 0.05, 0, 0, 0]}"#),
    )
    .unwrap();
    let (ok, stdout, err) = mlfm(&["range", s(&seq), "--rig", s(&distorted), "--out", s(&decoded)]);
    assert!(ok && stdout.contains("resampled"), "{stdout}{err}");
    let depth = image::open(decoded.join("depth/000000.png")).unwrap();
    assert_eq!((depth.width(), depth.height()), (64, 48));
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn demo_and_track_report_unwritable_folders() {
    let dir = temp("unwritable");
    let blocker = dir.join("file");
    std::fs::write(&blocker, b"x").unwrap();
    fails_with(&["demo", "--out", s(&blocker.join("demo"))], &["file/demo", "cannot create"]);
    fails_with(&["demo", "--out", s(&dir.join("d")), "--ranging", "laser"], &["--ranging"]);
    fails_with(&["track", s(&dir.join("nothing")), "--out", s(&dir.join("o"))], &["nothing", "not a sequence folder"]);
    fails_with(&["track", s(&dir), "--out", s(&dir.join("o")), "--hand-length", "NaN"], &["--hand-length"]);
    fails_with(&["track", s(&dir), "--out", s(&dir.join("o")), "--hand", "both"], &["--hand"]);
    let _ = std::fs::remove_dir_all(&dir);
}

/// `mlfm features --json | head -c 1`: the closed pipe ends the program quietly, without a panic.
#[test]
fn closed_stdout_is_not_a_panic() {
    let dir = temp("pipe");
    let synth = Synth::new(&SynthParams { text: "j".into(), seed: 24, ..SynthParams::default() }).unwrap();
    synth.write(&dir.join("seq"), |_, _| {}).unwrap();
    let depth = mlfm_tracker::sequence::depth_path(&dir.join("seq"), 10);
    let camera = dir.join("seq/camera.json");
    let mut child = Command::new(env!("CARGO_BIN_EXE_mlfm"))
        .args(["features", s(&depth), "--camera", s(&camera), "--json"])
        .stdout(std::process::Stdio::piped())
        .stderr(std::process::Stdio::piped())
        .spawn()
        .unwrap();
    // close our end of stdout at once: the program's writes then fail with a broken pipe
    drop(child.stdout.take());
    let out = child.wait_with_output().unwrap();
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert!(!stderr.contains("panicked"), "{stderr}");
    assert!(out.status.code().is_some(), "killed by a signal: {:?}", out.status);
    let _ = std::fs::remove_dir_all(&dir);
}
