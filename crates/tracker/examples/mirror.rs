//! The fit's own error, apart from the hand's shape: `mirror SEED NOISE` generates a typing sequence
//! (`hello world`, or `TEXT=...`) but renders it with the tracker's own model at the generator's hand
//! length (no bone or skin perturbation), tracks it with that model and prints, per finger, the mean
//! fingertip error, the mean height error over the keyboard plane, the mean error in the wrist's frame,
//! and the lowest tracked height around each true press. A diagnostic only — a mirror by design, not
//! an evaluation (`mlfm eval` and `cargo xtask regress` are). `PERTURBED=1` renders the generator's own
//! hand as usual, for comparison; `P_DEPTH`, `P_FREE`, `P_COUPLE`, `P_TWIST`, `P_PTIP`, `P_CARRY`,
//! `P_HUBER` set the tracker's depth, free-space, DIP–PIP and CMC-twist weights, the polygon level's
//! fingertip weight, the carried levels' weight and the Huber radius.
use mlfm_kinematics::{Finger, Side};
use mlfm_models::{DepthImage, HandModel};
use mlfm_tracker::synth::{Synth, SynthParams};
use mlfm_tracker::{FrameStatus, Tracker, TrackerParams};
fn main() -> anyhow::Result<()> {
    let seed: u64 = std::env::args().nth(1).and_then(|s| s.parse().ok()).unwrap_or(1);
    let noise: u8 = std::env::args().nth(2).and_then(|s| s.parse().ok()).unwrap_or(1);
    let mirror = std::env::var_os("PERTURBED").is_none();
    let text = std::env::var("TEXT").unwrap_or("hello world".into());
    let mut synth =
        Synth::new(&SynthParams { text, seed, noise, ..SynthParams::default() }).map_err(anyhow::Error::msg)?;
    let l = synth.shape.hand_length_mm;
    let shape = mlfm_tracker::pipeline::hand_shape(Side::Right, l)?;
    let model = HandModel::new(&shape)?;
    if mirror {
        synth.hand = model.clone();
    }
    let ev = |k: &str, d: f64| std::env::var(k).ok().and_then(|s| s.parse().ok()).unwrap_or(d);
    let d0 = TrackerParams::default();
    let params = TrackerParams {
        dip_pip_coupling: ev("P_COUPLE", d0.dip_pip_coupling),
        cmc_twist_prior: ev("P_TWIST", d0.cmc_twist_prior),
        free_weight: ev("P_FREE", d0.free_weight),
        depth_weight: ev("P_DEPTH", d0.depth_weight),
        polygon_tip_weight: ev("P_PTIP", d0.polygon_tip_weight),
        carry_weight: ev("P_CARRY", d0.carry_weight),
        huber_mm: ev("P_HUBER", d0.huber_mm),
        ..d0
    };
    let mut tracker = Tracker::new(model.clone(), synth.camera, params);
    let kb = synth.keyboard;
    let mut clean = DepthImage::default();
    let (mut dh, mut e, mut n) = ([0.0; 5], [0.0; 5], 0usize);
    let mut dl = [glam::DVec3::ZERO; 5];
    let mut heights: Vec<[f64; 5]> = Vec::new();
    for i in 0..synth.len() {
        let depth = synth.render_frame(i, &mut clean);
        let fit = tracker.track(&depth)?;
        if matches!(fit.status, FrameStatus::Lost | FrameStatus::NoHand) {
            heights.push([f64::NAN; 5]);
            continue;
        }
        let Some(tips) = fit.fingertips else {
            heights.push([f64::NAN; 5]);
            continue;
        };
        heights.push(std::array::from_fn(|k| kb.height(tips[k])));
        let truth = synth.frames(i);
        let r = truth.camera_from_wrist.matrix3;
        for f in Finger::ALL {
            let k = f.index();
            let d = tips[k] - truth.fingertips[k];
            dh[k] += kb.height(tips[k]) - kb.height(truth.fingertips[k]);
            e[k] += d.length();
            dl[k] += r.transpose() * d;
        }
        n += 1;
    }
    let n = n as f64;
    println!("seed {seed} noise {noise} mirror {mirror} frames {n}");
    for f in Finger::ALL {
        let k = f.index();
        let b = dl[k] / n;
        println!(
            "{:7} |e| {:5.2}  dh {:+5.2}  bias(wrist frame) [{:+5.2} {:+5.2} {:+5.2}]",
            f.name(),
            e[k] / n,
            dh[k] / n,
            b.x,
            b.y,
            b.z
        );
    }
    println!("mean |e| {:.2}", e.iter().sum::<f64>() / 5.0 / n);
    let mut lows = Vec::new();
    for ev in &synth.events {
        let k = ev.finger.index();
        let lo = (ev.frame.saturating_sub(2)..(ev.frame + 3).min(heights.len()))
            .map(|x| heights[x][k])
            .filter(|h| h.is_finite())
            .fold(f64::INFINITY, f64::min);
        lows.push(format!("{}{:.1}", &ev.finger.name()[..1], lo));
    }
    println!("contact lows: {}", lows.join(" "));
    Ok(())
}
