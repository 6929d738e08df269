//! The metacarpals' estimate of one sequence as a picture: `knuckles SEQ OUT.png` estimates the hand's
//! length and the metacarpals of index..little from the first frames as `mlfm track` does, and draws
//! each finger's parabola through its three mean fit scores (relative to the unchanged model's)
//! against the metacarpal's factor, with a short vertical mark at the factor chosen and, when the
//! sequence has the generator's synth.json, a long one at the generating hand's own (docs/TRACKER.md,
//! "The knuckles").
use anyhow::Context;
use mlfm_kinematics::{Bone, HandShape};
use mlfm_tracker::pipeline::{
    ESTIMATE_FRAMES, TrackOptions, estimate_finger_lengths, estimate_hand_length, hand_shape,
};
use mlfm_tracker::plot::{LinePlot, Series};
use mlfm_tracker::sequence::Sequence;
use std::path::PathBuf;

fn main() -> anyhow::Result<()> {
    let mut args = std::env::args().skip(1);
    let (Some(seq_dir), Some(out)) = (args.next().map(PathBuf::from), args.next().map(PathBuf::from)) else {
        anyhow::bail!("usage: knuckles SEQ OUT.png");
    };
    let seq = Sequence::open(&seq_dir)?;
    let frames: Vec<Vec<u16>> =
        seq.frames.iter().take(ESTIMATE_FRAMES).filter_map(|n| seq.read_depth(*n).ok()).collect();
    let options = TrackOptions::default();
    let (length, _) = estimate_hand_length(&frames, &seq.camera, &options)?;
    let base = hand_shape(options.side, length)?;
    let (_, fits) = estimate_finger_lengths(&frames, &seq.camera, &options, &base)?;
    let truth: Option<HandShape> = std::fs::read_to_string(seq_dir.join("synth.json"))
        .ok()
        .and_then(|t| serde_json::from_str::<serde_json::Value>(&t).ok())
        .and_then(|v| serde_json::from_value(v["shape"].clone()).ok());
    let colors = [[200, 40, 40], [40, 140, 40], [40, 80, 200], [200, 130, 0]];
    let delta = 0.05;
    // the truth's mark spans the plot's height, clipped to the scores' range below
    const TRUTH_MARK: f64 = 1e3;
    let mut series = Vec::new();
    let mut top: f64 = 0.01;
    for (fit, color) in fits.iter().zip(colors) {
        let [low, centre, high] = fit.scores.map(|s| s - fit.scores[1]);
        // the parabola through (1 − δ, low), (1, centre), (1 + δ, high), drawn over 0.93–1.07
        let at = |x: f64| {
            let t = (x - 1.0) / delta;
            centre + t * (high - low) / 2.0 + t * t * (low - 2.0 * centre + high) / 2.0
        };
        let points: Vec<(f64, f64)> = (0..=56).map(|i| 0.93 + i as f64 * 0.0025).map(|x| (x, at(x))).collect();
        top = points.iter().fold(top, |m, p| m.max(p.1.abs()));
        let metacarpal = |s: &HandShape| s.bone_length(fit.finger, Bone::Metacarpal).unwrap_or(f64::NAN);
        let name = match &truth {
            Some(t) => {
                format!("{} x{:.3}, true x{:.3}", fit.finger.name(), fit.factor, metacarpal(t) / metacarpal(&base))
            }
            None => format!("{} x{:.3}", fit.finger.name(), fit.factor),
        };
        series.push(Series { points, color, name });
        let y = at(fit.factor);
        series.push(Series {
            points: vec![(fit.factor, y - 0.004), (fit.factor, y + 0.004)],
            color,
            name: String::new(),
        });
        if let Some(t) = &truth {
            let x = (metacarpal(t) / metacarpal(&base)).clamp(0.93, 1.07);
            series.push(Series { points: vec![(x, -TRUTH_MARK), (x, TRUTH_MARK)], color, name: String::new() });
        }
    }
    let top = (top * 1.1 * 50.0).ceil() / 50.0;
    for s in &mut series {
        for p in &mut s.points {
            p.1 = p.1.clamp(-top, top);
        }
    }
    let plot = LinePlot {
        x_range: (0.93, 1.07),
        y_range: (-top, top),
        x_ticks: vec![0.93, 0.95, 0.97, 1.0, 1.03, 1.05, 1.07],
        y_ticks: (0..=2).map(|i| -top + i as f64 * top).collect(),
        series,
        x_label: "metacarpal length factor".into(),
        y_label: "mean fit score minus the unchanged model's, mm".into(),
    };
    plot.render(640, 400).save(&out).with_context(|| format!("{}: cannot write", out.display()))?;
    println!("hand length {length:.1} mm; wrote {}", out.display());
    Ok(())
}
