//! Key detection again on the tracks of finished `mlfm track` runs, for trying detector settings
//! without tracking again: `redetect SUITE CASE...` reads SUITE/CASE (the sequence) and SUITE/CASE.out
//! (its tracks), writes the new events and text into a copy under the temporary folder, and prints
//! each case's key precision, recall, F1 and CER. `MLFM_CONTACT_SAMPLES=0` switches the learnt contact
//! level off, `MLFM_CONTACT_PRIOR=N` sets its prior samples and `MLFM_MAX_OFFSET=MM` its bound;
//! `MLFM_MIN_DESCENT=MM` and `MLFM_TOUCH=MM` replace the least descent into a contact and the touch
//! height. The knuckles come from each line's pose through a model of `MLFM_HAND_LENGTH` mm (default
//! 189; what `mlfm track` printed as the hand's size) unless the run wrote its `hand_shape.json`, as
//! `mlfm track` takes them from its own model.
use std::path::Path;

use mlfm_tracker::keyboard::{KeyDetector, knuckles, typed_text};
use mlfm_tracker::pipeline::evaluate;
use mlfm_tracker::sequence::{KeyEvent, Sequence, read_tracks, write_lines};

fn main() -> anyhow::Result<()> {
    let args: Vec<String> = std::env::args().skip(1).collect();
    let (suite, cases) = args.split_first().ok_or_else(|| anyhow::anyhow!("usage: redetect SUITE CASE..."))?;
    let mut params = mlfm_tracker::DetectorParams::default();
    if let Some(n) = std::env::var("MLFM_CONTACT_SAMPLES").ok().and_then(|s| s.parse().ok()) {
        params.contact_samples = n;
    }
    if let Some(x) = std::env::var("MLFM_MIN_DESCENT").ok().and_then(|s| s.parse().ok()) {
        params.min_descent_mm = x;
    }
    if let Some(n) = std::env::var("MLFM_CONTACT_PRIOR").ok().and_then(|s| s.parse().ok()) {
        params.contact_prior = n;
    }
    if let Some(x) = std::env::var("MLFM_MAX_OFFSET").ok().and_then(|s| s.parse().ok()) {
        params.max_contact_offset_mm = x;
    }
    if let Some(x) = std::env::var("MLFM_TOUCH").ok().and_then(|s| s.parse().ok()) {
        params.touch_mm = x;
    }
    let length = std::env::var("MLFM_HAND_LENGTH").ok().and_then(|s| s.parse().ok()).unwrap_or(189.0);
    let model =
        mlfm_models::HandModel::new(&mlfm_tracker::pipeline::hand_shape(mlfm_kinematics::Side::Right, length)?)?;
    let (mut sum_f1, mut sum_cer, mut sum_tip) = (0.0, 0.0, 0.0);
    for case in cases {
        let seq = Path::new(suite).join(case);
        let out = std::env::temp_dir().join("mlfm-redetect").join(case);
        std::fs::create_dir_all(&out)?;
        std::fs::copy(Path::new(suite).join(format!("{case}.out")).join("tracks.jsonl"), out.join("tracks.jsonl"))?;
        // the knuckles through the model the run tracked with, when it wrote its shape
        let shape_path = Path::new(suite).join(format!("{case}.out")).join("hand_shape.json");
        let own = std::fs::read_to_string(&shape_path)
            .ok()
            .and_then(|t| serde_json::from_str::<mlfm_kinematics::HandShape>(&t).ok())
            .and_then(|shape| mlfm_models::HandModel::new(&shape).ok());
        let model = own.as_ref().unwrap_or(&model);
        let sequence = Sequence::open(&seq)?;
        let keyboard = sequence.keyboard.ok_or_else(|| anyhow::anyhow!("{}: no keyboard.json", seq.display()))?;
        let fps = sequence.fps;
        let mut detector = KeyDetector::new(keyboard, params.clone());
        let mut presses = Vec::new();
        for t in read_tracks(&out.join("tracks.jsonl"))? {
            let knuckles = t.pose.map(|p| knuckles(&model.kinematics.forward(&p)));
            presses.extend(detector.push_with_knuckles(t.frame, t.fingertips.as_ref(), knuckles.as_ref()));
        }
        presses.extend(detector.finish());
        let lines: Vec<String> = presses
            .iter()
            .map(|p| {
                KeyEvent { frame: p.frame, t: p.frame as f64 / fps, key: p.key, finger: p.finger, hand: "right".into() }
                    .to_json()
            })
            .collect();
        write_lines(&out.join("events.jsonl"), lines)?;
        std::fs::write(out.join("text.txt"), format!("{}\n", typed_text(&presses)))?;
        let e = evaluate(&seq, &out)?;
        println!(
            "{case:20} tip {:5.2} mm  P {:.3} R {:.3} F1 {:.3} CER {:.3} typed {:?}",
            e.all[0], e.prf.0, e.prf.1, e.prf.2, e.cer, e.texts.0
        );
        sum_f1 += e.prf.2;
        sum_cer += e.cer;
        sum_tip += e.all[0];
    }
    let n = cases.len() as f64;
    println!("mean tip {:.2} mm F1 {:.3} CER {:.3}", sum_tip / n, sum_f1 / n, sum_cer / n);
    Ok(())
}
