//! The sequence format, the generator and the whole `track` → `eval` path on a short synthetic
//! sequence, with bad input.
#![allow(clippy::unwrap_used)]

use mlfm_tracker::pipeline::{TrackOptions, evaluate, track_sequence};
use mlfm_tracker::sequence::{Sequence, read_events, read_groundtruth};
use mlfm_tracker::synth::{MotionKind, Synth, SynthParams};

fn temp(name: &str) -> std::path::PathBuf {
    let dir = std::env::temp_dir().join(format!("mlfm-test-{name}-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    dir
}

#[test]
fn generator_presses_touch_the_keys_and_differ_from_the_model() {
    let synth = Synth::new(&SynthParams { text: "j k".into(), ..SynthParams::default() }).unwrap();
    assert_eq!(synth.events.iter().map(|e| e.key).collect::<String>(), "j k");
    for e in &synth.events {
        let tip = synth.frames(e.frame).fingertip(e.finger);
        assert!(synth.keyboard.height(tip) <= 0.5, "tip {} mm over the desk", synth.keyboard.height(tip));
        assert_eq!(synth.keyboard.key_at(tip), Some(e.key));
        // the frame before did not touch yet
        let before = synth.frames(e.frame - 1).fingertip(e.finger);
        assert!(synth.keyboard.height(before) > 0.5);
    }
    // the generating hand is another hand
    assert!((synth.shape.hand_length_mm - 189.0).abs() > 0.01 || (synth.shape.hand_breadth_mm - 84.0).abs() > 0.01);
    assert!(Synth::new(&SynthParams { text: "é".into(), ..SynthParams::default() }).is_err());
    assert!(Synth::new(&SynthParams { hand_scale: f64::NAN, ..SynthParams::default() }).is_err());
    assert!(
        Synth::new(&SynthParams { text: String::new(), kind: MotionKind::Static, ..SynthParams::default() }).is_ok()
    );
}

#[test]
fn no_finger_but_the_pressing_one_reaches_into_the_desk() {
    // the little finger's far keys: the hand lowers for them, and its neighbours flex in sympathy
    let synth = Synth::new(&SynthParams { text: "qaz".into(), seed: 5, ..SynthParams::default() }).unwrap();
    let pressing = |frame: usize| {
        // the finger of the press nearest in time
        synth.events.iter().min_by_key(|e| e.frame.abs_diff(frame)).map(|e| e.finger)
    };
    let mut lowest_other = f64::INFINITY;
    for frame in 0..synth.len() {
        let frames = synth.frames(frame);
        for f in mlfm_kinematics::Finger::ALL {
            if Some(f) != pressing(frame) {
                lowest_other = lowest_other.min(synth.keyboard.height(frames.fingertip(f)));
            }
        }
    }
    assert_eq!(synth.events.len(), 3);
    // 3 mm of clearance at the press poses; the blends between them may dip a little below
    assert!(lowest_other > 1.0, "a finger that does not press went to {lowest_other:.2} mm over the desk");
}

#[test]
fn a_fist_forming_over_the_desk_keeps_its_skin_out_of_it() {
    // curling from the hover, the fingers sweep their tips and knuckles down toward the desk
    let synth = Synth::new(&SynthParams { kind: MotionKind::Fist, seed: 3, ..SynthParams::default() }).unwrap();
    let mut lowest = f64::INFINITY;
    for frame in 0..synth.len() {
        let skinned = synth.hand.skin.skin(&synth.frames(frame));
        lowest = skinned.vertices.iter().map(|v| synth.keyboard.height(*v)).fold(lowest, f64::min);
    }
    assert!(synth.len() > 30);
    assert!(lowest > -1e-6, "the fist's skin went to {lowest:.2} mm over the desk");
}

#[test]
fn a_little_finger_press_whose_tip_hides_is_found() {
    // `a` with the right hand's little finger: seen from the camera the pressing finger ends at its
    // PIP knuckle, its tip hidden under it; the fit must bend it at the MCP to reach the key. Found
    // means a press of the little finger at each of its contacts (which key it lands on is the
    // contact point's accuracy: its tracked tip lies a few mm farther from the typist, docs/TRACKER.md)
    let synth = Synth::new(&SynthParams { text: "aka".into(), seed: 5, ..SynthParams::default() }).unwrap();
    let seq = temp("aka");
    synth.write(&seq, |_, _| {}).unwrap();
    let truth = read_events(&seq.join("events.jsonl")).unwrap();
    let little: Vec<usize> =
        truth.iter().filter(|e| e.finger == mlfm_kinematics::Finger::Little).map(|e| e.frame).collect();
    assert_eq!(little.len(), 2);
    let mut found = Vec::new();
    for refit in [true, false] {
        let out = temp(if refit { "aka-refit" } else { "aka-plain" });
        // the published proportions: with the metacarpals estimated (the default) this hand's second
        // `a` is tracked at 5.7 mm, just over the touch height, with the refit or without
        // (docs/TRACKER.md, "The knuckles")
        let mut options = TrackOptions { finger_lengths: false, ..TrackOptions::default() };
        options.params.refit_hidden_finger = refit;
        track_sequence(&seq, &out, &options, |_, _, _| {}).unwrap();
        let eval = evaluate(&seq, &out).unwrap();
        let events = read_events(&out.join("events.jsonl")).unwrap();
        let pressed = little
            .iter()
            .filter(|f| {
                events.iter().any(|e| e.finger == mlfm_kinematics::Finger::Little && e.frame.abs_diff(**f) <= 3)
            })
            .count();
        println!(
            "refit {refit}: typed {:?}, key precision / recall {:?}, little presses found {pressed}",
            eval.texts.0, eval.prf
        );
        found.push((pressed, eval.texts.0.clone()));
        let _ = std::fs::remove_dir_all(&out);
    }
    let _ = std::fs::remove_dir_all(&seq);
    assert_eq!(found[0].0, 2, "with the refit: {found:?}");
    assert!(found[1].0 < 2, "without it: {found:?}");
    assert!(found[0].1.ends_with("ka"), "{found:?}");
}

#[test]
fn write_track_eval_and_survive_bad_frames() {
    let seq = temp("seq");
    let out = temp("out");
    let synth = Synth::new(&SynthParams { text: "j".into(), seed: 3, ..SynthParams::default() }).unwrap();
    synth.write(&seq, |_, _| {}).unwrap();
    let opened = Sequence::open(&seq).unwrap();
    assert_eq!(opened.frames.len(), synth.len());
    assert!(opened.keyboard.is_some());
    assert_eq!(read_groundtruth(&seq.join("groundtruth.jsonl")).unwrap().len(), synth.len());
    assert_eq!(read_events(&seq.join("events.jsonl")).unwrap().len(), 1);
    // damage: one frame unreadable, one missing
    std::fs::write(seq.join("depth/000003.png"), b"not a png").unwrap();
    std::fs::remove_file(seq.join("depth/000004.png")).unwrap();
    let summary = track_sequence(&seq, &out, &TrackOptions::default(), |_, _, _| {}).unwrap();
    assert_eq!(summary.skipped.len(), 2, "{:?}", summary.skipped);
    assert!(summary.skipped[0].1.contains("000003.png"), "{}", summary.skipped[0].1);
    let lines = std::fs::read_to_string(out.join("tracks.jsonl")).unwrap();
    assert_eq!(lines.lines().count(), synth.len());
    let eval = evaluate(&seq, &out).unwrap();
    assert_eq!(eval.frames, synth.len());
    assert!(eval.tracked > 0 && eval.all[0].is_finite());
    // honest tolerances for one short sequence (the suite's figures are in docs/RESULTS.md): the
    // generating hand differs from the model, two frames are missing
    println!("{}", eval.to_json());
    let success_15 = eval.success.iter().find(|s| s.0 == 15.0).map_or(0.0, |s| s.1);
    assert!(eval.all[1] < 8.0, "median fingertip error {} mm", eval.all[1]);
    assert!(success_15 > 0.8, "frames under 15 mm: {success_15}");
    assert_eq!(eval.keys.2, 1);
    assert!(out.join("success.png").exists());
    // bad camera.json: a clear error naming the file
    std::fs::write(seq.join("camera.json"), r#"{"width": 640, "height": -1}"#).unwrap();
    let err = format!("{:#}", Sequence::open(&seq).unwrap_err());
    assert!(err.contains("camera.json") && err.contains("height"), "{err}");
    let err = format!("{:#}", Sequence::open(&seq.join("nowhere")).unwrap_err());
    assert!(err.contains("nowhere"), "{err}");
    let _ = std::fs::remove_dir_all(&seq);
    let _ = std::fs::remove_dir_all(&out);
}

#[test]
fn a_recording_still_being_written_is_followed_frame_by_frame() {
    // a live sensor's recorder writes depth/NNNNNN.png one after the other, at its frame rate; the
    // run starts before the first frame, meets frames half written, and one frame the recorder
    // dropped; it must track exactly what a run over the finished folder tracks
    let recorded = temp("follow-src");
    let synth = Synth::new(&SynthParams { text: "j".into(), seed: 3, ..SynthParams::default() }).unwrap();
    synth.write(&recorded, |_, _| {}).unwrap();
    let dropped = 7;
    std::fs::remove_file(recorded.join(format!("depth/{dropped:06}.png"))).unwrap();
    let (live, live_out, done_out) = (temp("follow-live"), temp("follow-live-out"), temp("follow-done-out"));
    std::fs::create_dir_all(live.join("depth")).unwrap();
    for name in ["camera.json", "keyboard.json"] {
        std::fs::copy(recorded.join(name), live.join(name)).unwrap();
    }
    // the hand's size given: no estimate to wait for the first 40 frames, so the run meets each frame
    // as it is written (the recorder is slower than the tracker)
    let options = TrackOptions {
        timings: false,
        hand_length_mm: Some(synth.shape.hand_length_mm),
        finger_lengths: false,
        ..TrackOptions::default()
    };
    let frames = synth.len();
    let recorder = {
        let (recorded, live) = (recorded.clone(), live.clone());
        std::thread::spawn(move || {
            std::thread::sleep(std::time::Duration::from_millis(150));
            for n in (0..frames).filter(|n| *n != dropped) {
                let name = format!("depth/{n:06}.png");
                let bytes = std::fs::read(recorded.join(&name)).unwrap();
                if n % 5 == 2 {
                    // caught half written
                    std::fs::write(live.join(&name), &bytes[..bytes.len() / 2]).unwrap();
                    std::thread::sleep(std::time::Duration::from_millis(150));
                }
                std::fs::write(live.join(&name), &bytes).unwrap();
                std::thread::sleep(std::time::Duration::from_millis(60));
            }
        })
    };
    let follow = TrackOptions { follow: Some(std::time::Duration::from_millis(1500)), ..options.clone() };
    let followed = track_sequence(&live, &live_out, &follow, |_, _, _| {}).unwrap();
    recorder.join().unwrap();
    let finished = track_sequence(&recorded, &done_out, &options, |_, _, _| {}).unwrap();
    assert_eq!(followed.frames, frames - 1);
    assert_eq!(followed.skipped.len(), 1, "{:?}", followed.skipped);
    assert_eq!(followed.skipped[0].0, dropped);
    let read = |dir: &std::path::Path, name: &str, seq: &std::path::Path| {
        std::fs::read_to_string(dir.join(name)).unwrap().replace(seq.to_str().unwrap(), "SEQ")
    };
    for name in ["tracks.jsonl", "events.jsonl", "text.txt", "hand_shape.json"] {
        assert_eq!(read(&live_out, name, &live), read(&done_out, name, &recorded), "{name}");
    }
    assert_eq!(followed.text, finished.text);
    for dir in [recorded, live, live_out, done_out] {
        let _ = std::fs::remove_dir_all(&dir);
    }
}

#[test]
fn the_skeletal_level_only_shifts_the_hand_with_three_fingertips() {
    // three fingertips' image positions are the perspective-three-point problem: the rigid fit keeps
    // the hand's distance and rotation and only shifts it across the image; with five it is free
    use mlfm_tracker::{Tracker, TrackerParams};
    let synth = Synth::new(&SynthParams { text: "j".into(), seed: 3, ..SynthParams::default() }).unwrap();
    let depth = synth.render_frame(0, &mut mlfm_models::DepthImage::default());
    let shape = mlfm_tracker::pipeline::hand_shape(mlfm_kinematics::Side::Right, 189.0).unwrap();
    let mut tracker =
        Tracker::new(mlfm_models::HandModel::new(&shape).unwrap(), synth.camera, TrackerParams::default());
    let fitted = tracker.track(&depth).unwrap().pose.unwrap();
    let mut extractor = mlfm_features::FeatureExtractor::new(tracker.feature_params().clone());
    let features = extractor.extract(&depth, &synth.camera).unwrap();
    assert_eq!(features.fingertips.len(), 5);
    let mut start = fitted;
    start.set_translation(fitted.translation() + glam::DVec3::new(12.0, -8.0, 0.0));
    let moved = |features: &mlfm_features::Features, tracker: &mut Tracker| {
        let (levels, _) = tracker.fit_levels_from(features, &depth, &start, [25, 0, 0]);
        levels[0]
    };
    let five = moved(&features, &mut tracker);
    let mut three = features.clone();
    three.fingertips.truncate(3);
    let shifted = moved(&three, &mut tracker);
    assert_eq!(shifted.0[2..6], start.0[2..6], "distance and rotation kept with three tips");
    assert!(shifted.0[6..] == start.0[6..]);
    let lateral = |p: &mlfm_kinematics::HandPose| (p.translation() - fitted.translation()).truncate().length();
    assert!(lateral(&shifted) < 0.5 * lateral(&start), "shifted back toward the fit: {}", lateral(&shifted));
    assert!(five.0[2..6] != start.0[2..6], "with five tips the hand turns and moves in depth too");
}

#[test]
fn the_skeletal_level_holds_the_tips_depths() {
    // two image coordinates per fingertip do not say how far it is: from starts near the truth the
    // rigid fit to them alone slid the hand along the camera rays (docs/TRACKER.md), so the level
    // holds each tip's depth where it started and moves the hand across the image only as far as the
    // tips ask
    use mlfm_tracker::{Tracker, TrackerParams};
    let synth = Synth::new(&SynthParams { text: "hello".into(), seed: 1, ..SynthParams::default() }).unwrap();
    let model = mlfm_models::HandModel::new(&mlfm_kinematics::HandShape::default()).unwrap();
    let mut clean = mlfm_models::DepthImage::default();
    let mut along_ray = |held: bool| {
        let params = TrackerParams { skeletal_holds_depth: held, ..TrackerParams::default() };
        let mut tracker = Tracker::new(model.clone(), synth.camera, params.clone());
        let mut extractor = mlfm_features::FeatureExtractor::new(params.features.clone());
        let (mut start_error, mut fitted_error, mut n) = (0.0, 0.0, 0);
        for i in (12..synth.len()).step_by(4) {
            let depth = synth.render_frame(i, &mut clean);
            let features = extractor.extract(&depth, &synth.camera).unwrap();
            let start = synth.poses[i - 3];
            let truth = synth.frames(i).fingertips;
            let before = model.kinematics.forward(&start).fingertips;
            if (0..5).map(|k| before[k].distance(truth[k])).sum::<f64>() / 5.0 > 12.0 {
                continue; // a glide between keys: too far for the tips' pairing to say much
            }
            let (levels, _) = tracker.fit_levels_from(&features, &depth, &start, [16, 0, 0]);
            let after = model.kinematics.forward(&levels[0]).fingertips;
            for k in 0..5 {
                let ray = truth[k].normalize();
                start_error += (before[k] - truth[k]).dot(ray).abs();
                fitted_error += (after[k] - truth[k]).dot(ray).abs();
            }
            n += 5;
        }
        assert!(n >= 20, "{n} tips");
        (start_error / n as f64, fitted_error / n as f64)
    };
    let (start, held) = along_ray(true);
    let (_, free) = along_ray(false);
    assert!(held < start + 1.5, "held: {start:.1} → {held:.1} mm along the rays");
    assert!(free > held + 3.0, "free: {start:.1} → {free:.1} mm, held {held:.1} mm");
}

#[test]
fn the_knuckles_are_estimated_from_the_first_frames() {
    use mlfm_kinematics::{Bone, Finger, Side};
    use mlfm_tracker::pipeline::{estimate_finger_lengths, estimate_hand_length, hand_shape};
    // a perturbed hand (every bone ±6 %, the skin's ellipsoids ±8 %) typing; the metacarpals of
    // index..little estimated on top of the estimated length, against the generator's own
    let synth = Synth::new(&SynthParams { text: "hello".into(), seed: 5, ..SynthParams::default() }).unwrap();
    let mut clean = mlfm_models::DepthImage::default();
    let frames: Vec<Vec<u16>> = (0..synth.len().min(30)).map(|i| synth.render_frame(i, &mut clean)).collect();
    let options = TrackOptions::default();
    let (length, _) = estimate_hand_length(&frames, &synth.camera, &options).unwrap();
    let base = hand_shape(Side::Right, length).unwrap();
    let (shape, fits) = estimate_finger_lengths(&frames, &synth.camera, &options, &base).unwrap();
    assert_eq!(fits.len(), 4);
    let metacarpal = |s: &mlfm_kinematics::HandShape, f: Finger| s.bone_length(f, Bone::Metacarpal).unwrap_or(0.0);
    let (mut before, mut after) = (0.0, 0.0);
    for fit in &fits {
        let truth = metacarpal(&synth.shape, fit.finger) / metacarpal(&base, fit.finger);
        let estimate = metacarpal(&shape, fit.finger) / metacarpal(&base, fit.finger);
        assert!((estimate - fit.factor).abs() < 1e-12 && (0.95 - 1e-9..=1.05 + 1e-9).contains(&estimate), "{fit:?}");
        println!("{:?}: true ×{truth:.3}, estimated ×{estimate:.3}, scores {:?}", fit.finger, fit.scores);
        before += (truth - 1.0).abs() / 4.0;
        after += (truth - estimate).abs() / 4.0;
    }
    println!("mean metacarpal error {:.1} % → {:.1} %", 100.0 * before, 100.0 * after);
    assert!(after < 0.75 * before, "mean metacarpal error {before:.4} → {after:.4}");
    // nothing else changes
    for f in Finger::ALL {
        for bone in [Bone::Proximal, Bone::Middle, Bone::Distal] {
            assert_eq!(shape.bone_length(f, bone), base.bone_length(f, bone));
        }
    }
    assert_eq!(metacarpal(&shape, Finger::Thumb), metacarpal(&base, Finger::Thumb));
}

#[test]
fn a_left_hand_is_tracked_as_the_mirror_image_of_a_right_one() {
    use mlfm_kinematics::Side;
    use mlfm_tracker::pipeline::{estimate_finger_lengths, estimate_hand_length, hand_shape};
    use mlfm_tracker::{Tracker, TrackerParams};
    // the generator types with a right hand; its frames mirrored left to right (and the principal
    // point with them) show a left hand, whose truth is the right one's with x negated
    let synth = Synth::new(&SynthParams { text: "hij".into(), seed: 2, ..SynthParams::default() }).unwrap();
    let mut clean = mlfm_models::DepthImage::default();
    let right: Vec<Vec<u16>> = (0..synth.len()).map(|i| synth.render_frame(i, &mut clean)).collect();
    let w = synth.camera.width;
    let mut mirrored_camera = synth.camera;
    mirrored_camera.cx = (w - 1) as f64 - synth.camera.cx;
    let left: Vec<Vec<u16>> =
        right.iter().map(|d| d.chunks(w).flat_map(|row| row.iter().rev().copied()).collect()).collect();
    let mut means = Vec::new();
    for (side, frames, camera) in [(Side::Right, &right, synth.camera), (Side::Left, &left, mirrored_camera)] {
        let options = TrackOptions { side, ..TrackOptions::default() };
        let (length, _) = estimate_hand_length(frames, &camera, &options).unwrap();
        let (shape, _) =
            estimate_finger_lengths(frames, &camera, &options, &hand_shape(side, length).unwrap()).unwrap();
        let mut tracker = Tracker::new(mlfm_models::HandModel::new(&shape).unwrap(), camera, TrackerParams::default());
        let (mut sum, mut n) = (0.0, 0usize);
        for (i, depth) in frames.iter().enumerate() {
            let fit = tracker.track(depth).unwrap();
            let Some(tips) = fit.fingertips else { continue };
            for (tip, truth) in tips.iter().zip(synth.frames(i).fingertips) {
                let truth = if side == Side::Left { glam::DVec3::new(-truth.x, truth.y, truth.z) } else { truth };
                sum += tip.distance(truth);
                n += 1;
            }
        }
        assert!(n >= 5 * frames.len() * 9 / 10, "{side:?}: {n} tips tracked of {}", 5 * frames.len());
        println!("{side:?}: hand length {length:.1} mm, fingertip mean {:.2} mm", sum / n as f64);
        means.push(sum / n as f64);
    }
    // the same images up to the mirror: the same accuracy, to the tracker's chaos
    assert!(means[1] < 6.0 && (means[1] - means[0]).abs() < 1.5, "right / left fingertip means {means:?}");
}

#[test]
fn another_sensors_camera_is_tracked_as_well_as_the_default_one() {
    use mlfm_kinematics::{PinholeCamera, Side};
    use mlfm_tracker::pipeline::{estimate_finger_lengths, estimate_hand_length, hand_shape};
    use mlfm_tracker::{Tracker, TrackerParams};
    // a Kinect v2's depth camera (512×424, fx = fy = 365 px): the hand 0.63× as many pixels across as
    // in the default 640×480 one (fx = 575 px), the same scene and motion
    let kinect = PinholeCamera::new(512, 424, 365.0, 365.0, 255.5, 211.5).unwrap();
    let mut means = Vec::new();
    for camera in [PinholeCamera::vga(), kinect] {
        let synth = Synth::new(&SynthParams { text: "hij".into(), seed: 2, camera, ..SynthParams::default() }).unwrap();
        let mut clean = mlfm_models::DepthImage::default();
        let frames: Vec<Vec<u16>> = (0..synth.len()).map(|i| synth.render_frame(i, &mut clean)).collect();
        assert_eq!(frames[0].len(), camera.width * camera.height);
        let options = TrackOptions::default();
        let (length, _) = estimate_hand_length(&frames, &camera, &options).unwrap();
        let (shape, _) =
            estimate_finger_lengths(&frames, &camera, &options, &hand_shape(Side::Right, length).unwrap()).unwrap();
        let mut tracker = Tracker::new(mlfm_models::HandModel::new(&shape).unwrap(), camera, TrackerParams::default());
        let (mut sum, mut n) = (0.0, 0usize);
        for (i, depth) in frames.iter().enumerate() {
            let Some(tips) = tracker.track(depth).unwrap().fingertips else { continue };
            for (tip, truth) in tips.iter().zip(synth.frames(i).fingertips) {
                sum += tip.distance(truth);
                n += 1;
            }
        }
        assert!(
            n >= 5 * frames.len() * 9 / 10,
            "{}×{}: {n} tips tracked of {}",
            camera.width,
            camera.height,
            5 * frames.len()
        );
        println!(
            "{}×{}: hand length {length:.1} mm, fingertip mean {:.2} mm",
            camera.width,
            camera.height,
            sum / n as f64
        );
        means.push(sum / n as f64);
    }
    assert!(means[1] < 6.0 && means[1] - means[0] < 1.5, "640×480 / 512×424 fingertip means {means:?}");
}

#[test]
fn the_generator_refuses_a_camera_it_cannot_render() {
    use mlfm_kinematics::PinholeCamera;
    let tiny = PinholeCamera { width: 32, height: 24, ..PinholeCamera::vga() };
    let e = Synth::new(&SynthParams { camera: tiny, ..SynthParams::default() }).err().unwrap();
    assert!(e.contains("32×24"), "{e}");
    let nan = PinholeCamera { fx: f64::NAN, ..PinholeCamera::vga() };
    let e = Synth::new(&SynthParams { camera: nan, ..SynthParams::default() }).err().unwrap();
    assert!(e.contains("camera"), "{e}");
}
