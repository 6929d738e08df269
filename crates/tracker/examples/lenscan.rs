//! The hand-length estimate on synthetic sequences: `lenscan SEQ...` prints, per sequence, the
//! generator's hand length and breadth (synth.json), the estimate from the first 40 frames and its
//! error, and with `LENSCAN_CURVE=1` every (length: mean score) tried.
use std::path::Path;

use mlfm_tracker::pipeline::{TrackOptions, estimate_hand_length};
use mlfm_tracker::sequence::Sequence;

fn main() -> anyhow::Result<()> {
    let curve = std::env::var_os("LENSCAN_CURVE").is_some();
    for dir in std::env::args().skip(1) {
        let seq = Sequence::open(Path::new(&dir))?;
        let synth: serde_json::Value =
            serde_json::from_str(&std::fs::read_to_string(Path::new(&dir).join("synth.json"))?)?;
        let truth = synth["shape"]["hand_length_mm"].as_f64().unwrap_or(f64::NAN);
        let breadth = synth["shape"]["hand_breadth_mm"].as_f64().unwrap_or(f64::NAN);
        let frames: Vec<Vec<u16>> = seq.frames.iter().take(40).filter_map(|n| seq.read_depth(*n).ok()).collect();
        let (length, tried) = estimate_hand_length(&frames, &seq.camera, &TrackOptions::default())?;
        // the generating hand's breadth against the tracker's proportion (84 / 189 of the length)
        let proportion = breadth / truth * 189.0 / 84.0;
        println!(
            "{dir}: true {truth:.1} mm (breadth {breadth:.1}, {proportion:.3}× the proportion) estimate {length:.1} ({:+.1} %)",
            100.0 * (length / truth - 1.0)
        );
        if curve {
            let list: Vec<String> = tried.iter().map(|(l, s)| format!("{l:.1}:{s:.3}")).collect();
            println!("  {}", list.join(" "));
        }
    }
    Ok(())
}
