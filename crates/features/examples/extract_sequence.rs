//! Times the feature extraction over a sequence's depth frames, in order, with one extractor (as
//! `mlfm track` runs it), and prints the median and percentiles per frame (one core).
//!
//! `cargo run --release -p mlfm-features --example extract_sequence -- SEQ [REPEATS]`

use std::path::PathBuf;
use std::time::Instant;

use mlfm_features::{FeatureExtractor, FeatureParams, Features, read_camera_json, read_depth_png};

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let mut args = std::env::args().skip(1);
    let seq = PathBuf::from(args.next().ok_or("usage: extract_sequence SEQ [REPEATS]")?);
    let repeats: usize = args.next().map(|s| s.parse()).transpose()?.unwrap_or(3);
    let camera = read_camera_json(&seq.join("camera.json"))?;
    let mut paths: Vec<PathBuf> =
        std::fs::read_dir(seq.join("depth"))?.map(|e| e.map(|e| e.path())).collect::<Result<_, _>>()?;
    paths.sort();
    let frames: Vec<Vec<u16>> = paths.iter().map(|p| read_depth_png(p, &camera)).collect::<Result<_, _>>()?;
    let mut ms = Vec::new();
    let mut out = Features::default();
    for _ in 0..repeats {
        let mut extractor = FeatureExtractor::new(FeatureParams::default());
        for depth in &frames {
            let t = Instant::now();
            extractor.extract_into(depth, &camera, &mut out)?;
            ms.push(t.elapsed().as_secs_f64() * 1e3);
        }
    }
    ms.sort_by(f64::total_cmp);
    let at = |q: f64| ms[((ms.len() - 1) as f64 * q).round() as usize];
    println!(
        "{} frames × {repeats}: median {:.3} ms, p10 {:.3}, p90 {:.3}, max {:.3}",
        frames.len(),
        at(0.5),
        at(0.1),
        at(0.9),
        at(1.0)
    );
    Ok(())
}
