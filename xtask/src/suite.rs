//! The regression suite: fixed synthetic sequences, the tracker on each, figures against a committed
//! baseline (`xtask/baseline.jsonl`), and per-stage timing.

use std::path::{Path, PathBuf};

use anyhow::{Context, Result, bail};
use mlfm_tracker::pipeline::{Evaluation, TrackOptions, TrackSummary, evaluate, track_sequence};
use mlfm_tracker::synth::{MotionKind, Synth, SynthParams};

/// One sequence of the suite.
pub(crate) struct Case {
    pub(crate) name: &'static str,
    pub(crate) params: SynthParams,
    /// An adverse condition (issue 10): its goals are reported beside the baseline comparison.
    pub(crate) adverse: bool,
    /// Through the colour-stripe path (`cargo xtask synth --ranging stripes`): simulated captures
    /// decoded into the depth the tracker reads.
    pub(crate) stripes: bool,
}

/// The fixed suite: typing with noise 1 and 2, hands 0.9× and 1.1×, a hand that leaves and returns.
pub(crate) fn cases() -> Vec<Case> {
    let typing = |text: &str, seed, noise, hand_scale, kind| SynthParams {
        text: text.into(),
        seed,
        noise,
        hand_scale,
        kind,
        ..SynthParams::default()
    };
    let case = |name, params| Case { name, params, adverse: false, stripes: false };
    let adverse = |name, params| Case { name, params, adverse: true, stripes: false };
    let hello = |seed| typing("hello world", seed, 1, 1.0, MotionKind::Typing);
    vec![
        case("hello-noise1", hello(1)),
        case("fox-noise2", typing("the quick brown fox", 2, 2, 1.0, MotionKind::Typing)),
        case("small-hand", typing("jumps over", 3, 1, 0.9, MotionKind::Typing)),
        case("large-hand", typing("the lazy dog", 4, 1, 1.1, MotionKind::Typing)),
        adverse("leaves-and-returns", typing("typing", 5, 1, 1.0, MotionKind::Occlusion)),
        adverse("no-hand-frames", typing("hello world", 31, 1, 1.0, MotionKind::Absent)),
        adverse("noise-3mm", SynthParams { sigma_mm: Some(3.0), ..hello(34) }),
        adverse("holes-20pct", SynthParams { holes: 0.2, ..hello(33) }),
        adverse("fist", typing("", 36, 1, 1.0, MotionKind::Fist)),
        adverse("fast-1m-s", SynthParams { glide_mm_s: 1000.0, ..typing("qpzmqp", 35, 1, 1.0, MotionKind::Typing) }),
        adverse("crossing-forearm", SynthParams { crossing_arm: true, ..hello(32) }),
        // the paper's whole sensing path: the demo's motion through the stripes (docs/RANGING.md)
        Case {
            name: "stripes-hello",
            params: SynthParams { text: "hello".into(), seed: 7, ..SynthParams::default() },
            adverse: false,
            stripes: true,
        },
    ]
}

/// A held-out typing sequence: `text` typed at sensor-noise level `noise` by a hand scaled `hand_scale`.
fn held_out(name: &'static str, text: &str, seed: u64, noise: u8, hand_scale: f64) -> Case {
    Case {
        name,
        params: SynthParams { text: text.into(), seed, noise, hand_scale, ..SynthParams::default() },
        adverse: false,
        stripes: false,
    }
}

/// Sequences kept out of the suite, to check that what a change gains on the suite is not a fit to
/// it: longer texts (26–37 presses each), other seeds and hand sizes, one at noise 2. No baseline:
/// `cargo xtask heldout` prints their figures.
pub(crate) fn heldout_cases() -> Vec<Case> {
    vec![
        held_out("v1", "pack my box with five dozen jugs", 11, 1, 1.0),
        held_out("v2", "sphinx of black quartz judge my vow", 12, 1, 0.95),
        held_out("v3", "how vexingly quick daft zebras jump", 13, 1, 1.05),
        held_out("v4", "the five boxing wizards jump quickly", 14, 2, 1.0),
        held_out("v5", "waltz bad nymph for quick jigs vex", 15, 1, 0.92),
        held_out("v6", "jackdaws love my big sphinx of quartz", 16, 1, 1.08),
    ]
}

/// A second held-out set (`cargo xtask heldout --set 2`): other texts, seeds 41–46, hands 0.90–1.10×,
/// two at noise 2.
pub(crate) fn second_heldout_cases() -> Vec<Case> {
    vec![
        held_out("w1", "bright vixens jump dozy fowl quack", 41, 1, 0.97),
        held_out("w2", "quick zephyrs blow vexing daft jim", 42, 2, 1.03),
        held_out("w3", "two driven jocks help fax my big quiz", 43, 1, 0.90),
        held_out("w4", "five quacking zephyrs jolt my wax bed", 44, 1, 1.10),
        held_out("w5", "the jay pig fox zebra and my wolves quack", 45, 2, 0.95),
        held_out("w6", "crazy fredrick bought many very exquisite opal jewels", 46, 1, 1.05),
    ]
}

/// A third held-out set (`cargo xtask heldout --set 3`): the suite's adverse conditions again with
/// other seeds and texts (seeds 51–64), two or three draws of each, so that issue 10's goals are read
/// over more than the suite's one sequence per condition. Their goals are printed as the suite's are.
pub(crate) fn adverse_heldout_cases() -> Vec<Case> {
    let typing = |text: &str, seed| SynthParams { text: text.into(), seed, ..SynthParams::default() };
    let fast = |text, seed| SynthParams { glide_mm_s: 1000.0, ..typing(text, seed) };
    let holes = |text, seed| SynthParams { holes: 0.2, ..typing(text, seed) };
    let noisy = |text, seed| SynthParams { sigma_mm: Some(3.0), ..typing(text, seed) };
    let kind = |text, seed, kind| SynthParams { kind, ..typing(text, seed) };
    let adverse = |name, params| Case { name, params, adverse: true, stripes: false };
    vec![
        adverse("x1-fast", fast("qpzmqp", 51)),
        adverse("x2-fast", fast("pqazml", 52)),
        adverse("x3-fast", fast("zpqmap", 53)),
        adverse("x4-holes", holes("hello world", 54)),
        adverse("x5-holes", holes("quiet lamp", 55)),
        adverse("x6-holes", holes("zebra", 56)),
        adverse("x7-noise-3mm", noisy("hello world", 57)),
        adverse("x8-noise-3mm", noisy("polka quiz", 58)),
        adverse("x9-noise-3mm", noisy("maple", 59)),
        adverse("x10-leaves", kind("typing", 60, MotionKind::Occlusion)),
        adverse("x11-leaves", kind("open zoo", 61, MotionKind::Occlusion)),
        adverse("x12-crossing", SynthParams { crossing_arm: true, ..typing("hello world", 62) }),
        adverse("x13-absent", kind("open zoo", 63, MotionKind::Absent)),
        adverse("x14-fist", kind("", 64, MotionKind::Fist)),
    ]
}

/// A fourth held-out set (`cargo xtask heldout --set 4`): the palm turned, a hand rolling about its
/// long axis from palm down to palm up and back (`--kind wave`; seeds 71–76, hands 0.90–1.10×, one
/// at noise 2). Figures only: the rolling hand grazes the desk, which the generator does not count
/// as presses, so the keys are not judged.
pub(crate) fn palm_turn_cases() -> Vec<Case> {
    let wave = |name, seed, noise, hand_scale| Case {
        name,
        params: SynthParams {
            text: String::new(),
            seed,
            noise,
            hand_scale,
            kind: MotionKind::Wave,
            ..SynthParams::default()
        },
        adverse: false,
        stripes: false,
    };
    vec![
        wave("p1", 71, 1, 1.0),
        wave("p2", 72, 1, 0.92),
        wave("p3", 73, 2, 1.05),
        wave("p4", 74, 1, 0.97),
        wave("p5", 75, 1, 1.10),
        wave("p6", 76, 1, 0.90),
    ]
}

/// The adverse goals of issue 10 for one outcome: (goal, met). A failed track or eval (a panic, a
/// NaN that tracks.jsonl's reader rejects) fails the run before this.
pub(crate) fn goals(e: &Evaluation) -> Vec<(String, bool)> {
    let reacquired = e.reacquisition_max();
    vec![
        (
            format!("acquired within 5 frames of the hand coming into view (acquisitions: {:?})", e.acquisitions),
            reacquired.is_some_and(|m| m <= 5) || e.acquisitions.is_empty(),
        ),
        if e.keys.1 == 0 {
            ("key precision in view ≥ 0.95: nothing detected, nothing to judge".to_string(), true)
        } else {
            (
                format!("key precision in view ≥ 0.95 ({:.3} of {} detected)", e.precision_in_view, e.keys.1),
                e.precision_in_view >= 0.95,
            )
        },
        (
            format!("no fingertips reported while no hand is in view ({} frames did)", e.phantom_frames),
            e.phantom_frames == 0,
        ),
    ]
}

/// What a case measured.
pub(crate) struct Outcome {
    pub(crate) name: &'static str,
    pub(crate) eval: Evaluation,
    pub(crate) summary: TrackSummary,
    pub(crate) adverse: bool,
}

/// Generates (if absent) and tracks every case under `dir`.
pub(crate) fn run(dir: &Path, log: impl FnMut(&str)) -> Result<Vec<Outcome>> {
    run_cases(dir, &TrackOptions::default(), |_| true, log)
}

/// [`run`] for the cases `select` picks, tracked with `options`.
pub(crate) fn run_cases(
    dir: &Path,
    options: &TrackOptions,
    select: impl Fn(&Case) -> bool,
    log: impl FnMut(&str),
) -> Result<Vec<Outcome>> {
    run_list(cases().into_iter().filter(|c| select(c)).collect(), dir, options, log)
}

/// Generates (if absent) and tracks `list` under `dir`.
pub(crate) fn run_list(
    list: Vec<Case>,
    dir: &Path,
    options: &TrackOptions,
    mut log: impl FnMut(&str),
) -> Result<Vec<Outcome>> {
    let mut out = Vec::new();
    for case in list {
        let seq = dir.join(case.name);
        if !seq.join("groundtruth.jsonl").exists() {
            let synth = Synth::new(&case.params).map_err(anyhow::Error::msg)?;
            synth.write_as(&seq, case.stripes, |_, _| {})?;
        }
        let result = dir.join(format!("{}.out", case.name));
        // depth decoded from colour stripes loses a rim of every fingertip (docs/TRACKER.md)
        let mut options = options.clone();
        options.params.tips_at_outline_end |= case.stripes;
        let summary = track_sequence(&seq, &result, &options, |_, _, _| {})?;
        let eval = evaluate(&seq, &result)?;
        log(&format!("{}: {}", case.name, eval.to_json()));
        if case.adverse {
            for (goal, met) in goals(&eval) {
                log(&format!("{}: goal {}: {goal}", case.name, if met { "met" } else { "NOT MET" }));
            }
        }
        out.push(Outcome { name: case.name, eval, summary, adverse: case.adverse });
    }
    Ok(out)
}

/// The figures compared with the baseline, and how much worse each may get: (name, value, tolerance,
/// higher is better).
fn figures(e: &Evaluation) -> Vec<(&'static str, f64, f64, bool)> {
    vec![
        ("fingertip_mean_mm", e.all[0], 1.0, false),
        ("fingertip_p95_mm", e.all[2], 3.0, false),
        ("e3d_mm", e.e3d_mm, 0.3, false),
        ("success_15mm", e.success.iter().find(|s| s.0 == 15.0).map_or(0.0, |s| s.1), 0.03, true),
        ("key_f1", e.prf.2, 0.1, true),
        ("cer", e.cer, 0.1, false),
    ]
}

/// The baseline file's lines for these outcomes.
pub(crate) fn baseline_lines(outcomes: &[Outcome]) -> Vec<String> {
    outcomes
        .iter()
        .map(|o| {
            let mut m = serde_json::Map::new();
            m.insert("case".into(), o.name.into());
            for (k, v, _, _) in figures(&o.eval) {
                let v = if v.is_finite() { (v * 1000.0).round() / 1000.0 } else { 1e9 };
                m.insert(k.into(), serde_json::json!(v));
            }
            serde_json::Value::Object(m).to_string()
        })
        .collect()
}

/// Compares with the baseline; returns the regressions (empty = pass).
pub(crate) fn compare(outcomes: &[Outcome], baseline: &Path) -> Result<Vec<String>> {
    let text = std::fs::read_to_string(baseline).with_context(|| {
        format!("{}: cannot read the baseline (run `cargo xtask regress --update`)", baseline.display())
    })?;
    let mut regressions = Vec::new();
    for o in outcomes {
        let line = text
            .lines()
            .filter_map(|l| serde_json::from_str::<serde_json::Value>(l).ok())
            .find(|v| v.get("case").and_then(|c| c.as_str()) == Some(o.name));
        let Some(base) = line else {
            regressions.push(format!("{}: not in the baseline", o.name));
            continue;
        };
        for (k, v, tol, higher) in figures(&o.eval) {
            let Some(b) = base.get(k).and_then(|b| b.as_f64()) else {
                bail!("{}: case {} has no {k}", baseline.display(), o.name);
            };
            let v = if v.is_finite() { v } else { 1e9 };
            let worse = if higher { b - v } else { v - b };
            if worse > tol {
                regressions.push(format!("{}: {k} {v:.3} against baseline {b:.3} (tolerance {tol})", o.name));
            }
        }
    }
    Ok(regressions)
}

/// The suite's working folder.
pub(crate) fn work_dir() -> PathBuf {
    std::env::var_os("MLFM_SUITE_DIR").map(PathBuf::from).unwrap_or_else(|| PathBuf::from("target/mlfm-suite"))
}
