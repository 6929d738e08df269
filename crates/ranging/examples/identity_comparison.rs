//! The two stripe-identity methods of the decoder on the reference capture (docs/RANGING.md): the
//! window votes (the default) and Zhang et al.'s multi-pass dynamic programming, scored against the
//! truth over the hand and the desk, with the decoding time.
//!
//! `cargo run --release -p mlfm-ranging --example identity_comparison`

use mlfm_kinematics::HandShape;
use mlfm_models::{HandModel, Scene};
use mlfm_ranging::{CaptureParams, DecodeParams, Identity, Rig, decode, example, score, simulate};

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let rig = Rig::parse_json(example::RIG_JSON)?;
    let model = HandModel::new(&HandShape::default())?;
    let skinned = model.skin.skin(&model.kinematics.forward(&example::hand_pose()));
    let scene = Scene::default().with_skin(&model.skin, &skinned)?.with_plane(example::desk());
    for seed in [1, 2, 3] {
        let capture = simulate(&rig, &scene, &CaptureParams { seed, ..CaptureParams::default() });
        for identity in [Identity::Windows, Identity::MultiPassDp] {
            let params = DecodeParams { identity, ..DecodeParams::default() };
            let mut times = Vec::new();
            let mut decoded = decode(&rig, &capture.rgb, &params)?;
            for _ in 0..5 {
                let t = std::time::Instant::now();
                decoded = decode(&rig, &capture.rgb, &params)?;
                times.push(t.elapsed().as_secs_f64() * 1e3);
            }
            times.sort_by(f64::total_cmp);
            let hand = score(&decoded, &capture.depth, &capture.stripe, &capture.label, |l| l > 0 && l < 32);
            let desk = score(&decoded, &capture.depth, &capture.stripe, &capture.label, |l| l >= 32);
            println!("seed {seed} {identity:?} ({:.0} ms):\n  hand {hand}\n  desk {desk}", times[2]);
        }
    }
    Ok(())
}
