//! Oracle experiment on a synthetic sequence: `oracle SEQ LENGTH` tracks it with the tracker's model
//! at that hand length and prints the mean fit score and the fingertip errors (mean of five, then per
//! finger); with `ORACLE_ALL=1` also with the generator's own bone lengths on that model's palm, and
//! with the generator's whole shape (synth.json) — what the hand's length and shape are worth.
use std::path::Path;

use mlfm_kinematics::HandShape;
use mlfm_models::HandModel;
use mlfm_tracker::sequence::{Sequence, read_groundtruth};
use mlfm_tracker::{FrameStatus, Tracker, TrackerParams};

fn run(
    seq: &Sequence,
    gt: &[mlfm_tracker::sequence::GroundTruthFrame],
    shape: &HandShape,
) -> anyhow::Result<([f64; 6], f64)> {
    let mut tracker = Tracker::new(HandModel::new(shape)?, seq.camera, TrackerParams::default());
    let (mut sums, mut n, mut score, mut scored) = ([0.0; 6], 0usize, 0.0, 0usize);
    for &f in &seq.frames {
        let fit = tracker.track(&seq.read_depth(f)?)?;
        if matches!(fit.status, FrameStatus::Lost | FrameStatus::NoHand) {
            continue;
        }
        if let Some(s) = fit.score {
            score += s;
            scored += 1;
        }
        let (Some(tips), Some(g)) = (fit.fingertips, gt.get(f)) else { continue };
        if g.pose.is_none() {
            continue;
        }
        for k in 0..5 {
            let e = tips[k].distance(g.fingertips[k]);
            sums[k] += e;
            sums[5] += e / 5.0;
        }
        n += 1;
    }
    Ok((sums.map(|s| s / n.max(1) as f64), score / scored.max(1) as f64))
}

fn main() -> anyhow::Result<()> {
    let dir = std::env::args().nth(1).unwrap_or("/tmp/seq1".into());
    let length: f64 = std::env::args().nth(2).and_then(|s| s.parse().ok()).unwrap_or(189.0);
    let seq = Sequence::open(Path::new(&dir))?;
    let gt = read_groundtruth(&Path::new(&dir).join("groundtruth.jsonl"))?;
    let synth: serde_json::Value = serde_json::from_str(&std::fs::read_to_string(Path::new(&dir).join("synth.json"))?)?;
    let truth: HandShape = serde_json::from_value(synth["shape"].clone())?;
    let scaled = match std::env::var("ORACLE_BREADTH").ok().and_then(|s| s.parse::<f64>().ok()) {
        Some(b) => HandShape::from_dimensions(mlfm_kinematics::Side::Right, length, b)?,
        None => mlfm_tracker::pipeline::hand_shape(mlfm_kinematics::Side::Right, length)?,
    };
    // the true bone lengths on the tracker's palm (bases and directions of the scaled model)
    let mut lengths_only = scaled;
    for (f, t) in lengths_only.fingers.iter_mut().zip(truth.fingers.iter()) {
        f.lengths_mm = t.lengths_mm;
    }
    let all = std::env::var("ORACLE_ALL").is_ok();
    let list: Vec<(&str, &HandShape)> = if all {
        vec![("scaled", &scaled), ("true lengths", &lengths_only), ("true shape", &truth)]
    } else {
        vec![("scaled", &scaled)]
    };
    for (name, shape) in list {
        let (e, score) = run(&seq, &gt, shape)?;
        println!(
            "{name:13} score {score:.4} mean {:.2}  thumb..little {:.2} {:.2} {:.2} {:.2} {:.2}",
            e[5], e[0], e[1], e[2], e[3], e[4]
        );
    }
    Ok(())
}
