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
    let model = HandModel::new(&HandShape::default())?;
    let mut tracker = Tracker::new(model, seq.camera, TrackerParams::default());
    let depth = seq.read_depth(frame)?;
    let fit = tracker.track(&depth)?;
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
    let mean = samples.iter().map(|s| s.z).sum::<f64>() / samples.len() as f64;
    println!("samples mean z {mean:.1}; fitted pose {:?}", fit.pose.map(|p| p.0.map(|x| (x * 100.0).round() / 100.0)));
    println!("truth pose {:?}", truth.0.map(|x| (x * 100.0).round() / 100.0));
    println!("plane {:?}", fit.features.plane);
    for (dt, dr) in [(0.0, 0.0), (10.0, 0.0), (0.0, 0.1), (20.0, 0.1)] {
        let mut start = truth;
        start.set_translation(truth.translation() + glam::DVec3::new(dt, -dt, dt * 0.5));
        start.set_rotation_vector(truth.rotation_vector() + glam::DVec3::new(dr, -dr, 0.0));
        let (p, trace) = tracker.fit_polygon_only(&fit.features, &start, 100);
        println!(
            "from truth + {dt} mm, {dr} rad: {:.2} -> {:.2} mm after {} its, r {:?}",
            tracker.surface_error(&start, samples),
            tracker.surface_error(&p, samples),
            trace.len(),
            p.rotation_vector()
        );
    }
    Ok(())
}
