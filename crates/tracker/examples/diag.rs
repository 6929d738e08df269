//! Diagnostics on one frame of a synthetic sequence: the data-to-model error of the tracker's model at
//! the generator's true pose against the fitted pose.
use std::path::Path;

use mlfm_kinematics::{HandPose, HandShape};
use mlfm_models::HandModel;
use mlfm_tracker::sequence::{Sequence, read_groundtruth};
use mlfm_tracker::{Tracker, TrackerParams};

fn main() -> anyhow::Result<()> {
    let dir = std::env::args().nth(1).unwrap_or("/tmp/seq1".into());
    let frame: usize = std::env::args().nth(2).and_then(|s| s.parse().ok()).unwrap_or(0);
    let seq = Sequence::open(Path::new(&dir))?;
    let gt = read_groundtruth(&Path::new(&dir).join("groundtruth.jsonl"))?;
    // MLFM_HAND_LENGTH: the hand length `mlfm track` printed (it estimates one from the first frames)
    let shape = match std::env::var("MLFM_HAND_LENGTH").ok().and_then(|s| s.parse().ok()) {
        Some(length) => mlfm_tracker::pipeline::hand_shape(mlfm_kinematics::Side::Right, length)?,
        None => HandShape::default(),
    };
    let model = HandModel::new(&shape)?;
    let mut tracker = Tracker::new(model, seq.camera, TrackerParams::default());
    // with a third argument, track from `from` up to `frame` first (the state the frame is seen in)
    let from: Option<usize> = std::env::args().nth(3).and_then(|s| s.parse().ok());
    let mut previous: Option<HandPose> = None;
    if let Some(from) = from {
        for n in from..frame {
            let fit = tracker.track(&seq.read_depth(n)?)?;
            previous = fit.pose;
            let tips = fit.features.fingertips.len();
            let score = fit.pose.map(|p| tracker.fit_score(&p, &fit.features));
            println!("frame {n}: {:?} E3D {:?} score {:?} tips {tips}", fit.status, fit.error_mm, score);
        }
    }
    let depth = seq.read_depth(frame)?;
    let fit = tracker.track(&depth)?;
    println!(
        "frame {frame}: {:?} E3D {:?} score {:?} tips {} labels {:?}",
        fit.status,
        fit.error_mm,
        fit.pose.map(|p| tracker.fit_score(&p, &fit.features)),
        fit.features.fingertips.len(),
        fit.features.fingertips.iter().map(|t| t.label.map(|l| l.name())).collect::<Vec<_>>()
    );
    let truth = HandPose::try_from_slice(gt[frame].pose.as_deref().unwrap_or(&[]))?;
    let samples = &fit.features.samples;
    println!(
        "fitted: error {:.2}  status {:?}",
        tracker.surface_error(&fit.pose.unwrap_or_default(), samples),
        fit.status
    );
    println!("truth pose: error {:.2}", tracker.surface_error(&truth, samples));
    let frames = tracker.model().kinematics.forward(&truth);
    println!("truth-pose tips (tracker model) {:?}", frames.fingertips.map(|p| p.z.round()));
    println!("gt tips {:?}", gt[frame].fingertips.map(|p| p.z.round()));
    println!("fitted tips {:?}", fit.fingertips.map(|t| t.map(|p| p.z.round())));
    if let Some(tips) = fit.fingertips {
        let err: Vec<f64> =
            (0..5).map(|i| ((tips[i] - gt[frame].fingertips[i]).length() * 10.0).round() / 10.0).collect();
        println!("fitted tip errors (3D, mm) {err:?}");
    }
    let mean = samples.iter().map(|s| s.z).sum::<f64>() / samples.len() as f64;
    println!("samples mean z {mean:.1}; fitted pose {:?}", fit.pose.map(|p| p.0.map(|x| (x * 100.0).round() / 100.0)));
    println!("truth pose {:?}", truth.0.map(|x| (x * 100.0).round() / 100.0));
    println!("plane {:?}", fit.features.plane);
    // model depth minus measured depth: red where the model is nearer the camera, blue farther
    for (name, pose) in [("fitted", fit.pose.unwrap_or_default()), ("truth", truth)] {
        let frames = tracker.model().kinematics.forward(&pose);
        let skinned = tracker.model().skin.skin(&frames);
        let scene = mlfm_models::Scene::default().with_skin(&tracker.model().skin, &skinned)?;
        let r = mlfm_models::render(&scene, &seq.camera, true);
        let img = image::RgbImage::from_fn(640, 480, |x, y| {
            let i = (y * 640 + x) as usize;
            let (m, d) = (r.depth[i] as f64, depth[i] as f64);
            if m > 0.0 && d > 0.0 {
                let e = ((m - d) * 8.0).clamp(-255.0, 255.0);
                if e < 0.0 { image::Rgb([(-e) as u8, 0, 0]) } else { image::Rgb([0, 0, e as u8]) }
            } else if m > 0.0 {
                image::Rgb([0, 255, 0])
            } else {
                let g = if d > 0.0 { 60 } else { 0 };
                image::Rgb([g, g, g])
            }
        });
        img.save(format!("/tmp/diff_{name}.png"))?;
    }
    let kin0 = tracker.model().kinematics.clone();
    // the previous frame's pose as the start (what tracking does, less the velocity), and it with the
    // true fingers or the true global pose: which part the fit cannot reach
    if let Some(prev) = previous {
        let mut fingers_true = truth;
        fingers_true.0[..6].copy_from_slice(&prev.0[..6]);
        let mut global_true = prev;
        global_true.0[..6].copy_from_slice(&truth.0[..6]);
        for (name, start) in
            [("previous", prev), ("previous + true fingers", fingers_true), ("previous + true global", global_true)]
        {
            let (levels, _) = tracker.fit_levels_from(&fit.features, &depth, &start, [25, 15, 20]);
            let f = kin0.forward(&levels[2]);
            let tips: Vec<f64> =
                (0..5).map(|i| (f.fingertips[i].distance(gt[frame].fingertips[i]) * 10.0).round() / 10.0).collect();
            println!(
                "from {name}: score per level {:?}, tips after {:?}",
                levels.map(|l| (tracker.fit_score(&l, &fit.features) * 100.0).round() / 100.0),
                tips
            );
        }
    }
    for start in tracker.initial_poses(&fit.features) {
        let (levels, _) = tracker.fit_levels_from(&fit.features, &depth, &start, [25, 15, 15]);
        let tips = |pose: &HandPose| {
            let f = kin0.forward(pose);
            (0..5).map(|i| f.fingertips[i].distance(gt[frame].fingertips[i])).sum::<f64>() / 5.0
        };
        println!(
            "init start: translation off by {:?}, rotation off by {:.3} rad, tips {:.1} -> after MLFM {:.2} mm (tips {:.1})",
            (start.translation() - truth.translation()).to_array().map(|x| x.round()),
            (start.rotation_vector() - truth.rotation_vector()).length(),
            tips(&start),
            tracker.surface_error(&levels[2], samples),
            tips(&levels[2])
        );
    }
    let offsets = [
        (glam::DVec3::ZERO, 0.0),
        (glam::DVec3::X * 10.0, 0.0),
        (glam::DVec3::Y * 10.0, 0.0),
        (glam::DVec3::Z * 10.0, 0.0),
        (glam::DVec3::ZERO, 0.1),
    ];
    for (dt, dr) in offsets {
        let mut start = truth;
        start.set_translation(truth.translation() + dt);
        start.set_rotation_vector(truth.rotation_vector() + glam::DVec3::new(dr, -dr, 0.0));
        let (p, trace) = tracker.fit_polygon_only(&fit.features, &start, 100);
        let kin = HandModel::new(&HandShape::default())?.kinematics;
        let tip_error = |pose: &HandPose| {
            let f = kin.forward(pose);
            (0..5).map(|i| f.fingertips[i].distance(gt[frame].fingertips[i])).sum::<f64>() / 5.0
        };
        println!(
            "from truth + {dt} mm, {dr} rad: polygon only {:.2} -> {:.2} mm after {} its, tips {:.1} mm",
            tracker.surface_error(&start, samples),
            tracker.surface_error(&p, samples),
            trace.len(),
            tip_error(&p)
        );
        let (levels, _) = tracker.fit_levels_from(&fit.features, &depth, &start, [25, 15, 15]);
        let e: Vec<String> = levels
            .iter()
            .map(|l| format!("{:.2} mm (tips {:.1})", tracker.surface_error(l, samples), tip_error(l)))
            .collect();
        println!("   mlfm: {}", e.join(" -> "));
    }
    Ok(())
}
