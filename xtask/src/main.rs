//! Developer tasks for mlfm (`cargo xtask <task>`): synthetic sequences, regression runs, benchmarks.

mod soak;
mod suite;

use std::path::{Path, PathBuf};

use anyhow::{Context, Result, bail};
use clap::{Parser, Subcommand};
use mlfm_tracker::synth::{MotionKind, Synth, SynthParams};

#[derive(Parser)]
#[command(name = "cargo xtask", about = "mlfm developer tasks")]
struct Cli {
    #[command(subcommand)]
    task: Task,
}

#[derive(Subcommand)]
enum Task {
    /// Generate a synthetic typing sequence in the sequence format (with ground truth).
    Synth {
        /// The text the hand types.
        #[arg(long, default_value = "hello world")]
        text: String,
        /// Output folder (created).
        #[arg(long)]
        out: PathBuf,
        /// Seed of the hand's perturbation, the scene, the motion and the noise.
        #[arg(long, default_value_t = 1)]
        seed: u64,
        /// Sensor noise level: 0 none, 1 realistic, 2 twice as bad.
        #[arg(long, default_value_t = 1)]
        noise: u8,
        /// Size of the generating hand relative to the default 189 × 84 mm.
        #[arg(long, default_value_t = 1.0)]
        hand_scale: f64,
        /// How depth is made: `direct` (rendered + sensor noise) or `stripes` (simulated colour-stripe
        /// captures kept in color/, decoded by mlfm-ranging into depth/).
        #[arg(long, default_value = "direct")]
        ranging: String,
        /// typing | static | wave | occlusion | absent | fist | spread.
        #[arg(long, default_value = "typing")]
        kind: String,
        /// The sensor's noise σ at 500 mm (mm), instead of 1.1 mm × the noise level.
        #[arg(long)]
        sigma: Option<f64>,
        /// Fraction of the hand's pixels removed in blobs (0–0.9).
        #[arg(long, default_value_t = 0.0)]
        holes: f64,
        /// The other forearm lies across the whole image.
        #[arg(long)]
        crossing_arm: bool,
        /// Mean speed of the hand's glides between keys (mm/s).
        #[arg(long, default_value_t = 600.0)]
        glide_speed: f64,
        /// The depth camera: an Open3D intrinsics JSON like a sequence's camera.json (another
        /// sensor's size and focal lengths); default the 640×480 camera, fx = fy = 575 px
        #[arg(long)]
        camera: Option<PathBuf>,
    },
    /// Generate the fixed suite (target/mlfm-suite), track it, compare with xtask/baseline.jsonl.
    Regress {
        /// Rewrite the baseline with this run's figures.
        #[arg(long)]
        update: bool,
    },
    /// Generate the held-out sequences (target/mlfm-heldout: longer texts, other seeds and hands), track
    /// them and print their figures and means; no baseline, nothing fails on them.
    Heldout {
        /// Which set: 1 (v1–v6, seeds 11–16) or 2 (w1–w6, seeds 41–46, other texts and hands), for
        /// a second opinion on a change that moves one set's figures by a press or two; 3 (x1–x14,
        /// seeds 51–64): the suite's adverse conditions drawn again, with issue 10's goals; 4 (p1–p6,
        /// seeds 71–76): the palm turned over and back, fingertip figures only.
        #[arg(long, default_value_t = 1)]
        set: u8,
    },
    /// Per-stage and end-to-end median milliseconds on the typing cases, one thread and two, as JSON
    /// lines.
    Bench,
    /// A long run through the `mlfm track` binary: resident memory and per-frame time over many
    /// frames (a generated sequence played back and forth), as a JSON line and a picture.
    Soak {
        /// Frames to track.
        #[arg(long, default_value_t = 10_000)]
        frames: usize,
        /// `mlfm track --threads`.
        #[arg(long, default_value_t = 1)]
        threads: usize,
        /// Where to write the picture.
        #[arg(long, default_value = "docs/img/soak.png")]
        out: PathBuf,
    },
    /// The Fig. 11 analog: fingertip error against SCG iterations, MLFM and the polygon level alone
    /// from the same starts, as docs/img/convergence.png.
    Figures {
        /// Where to write the picture.
        #[arg(long, default_value = "docs/img/convergence.png")]
        out: PathBuf,
    },
}

fn main() -> std::process::ExitCode {
    match run(Cli::parse()) {
        Ok(()) => std::process::ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("xtask: error: {e:#}");
            std::process::ExitCode::FAILURE
        }
    }
}

fn run(cli: Cli) -> Result<()> {
    match cli.task {
        Task::Regress { update } => regress(update),
        Task::Heldout { set } => heldout(set),
        Task::Bench => bench(),
        Task::Soak { frames, threads, out } => soak::soak(frames, threads, &out),
        Task::Figures { out } => figures(&out),
        Task::Synth {
            text,
            out,
            seed,
            noise,
            hand_scale,
            ranging,
            kind,
            sigma,
            holes,
            crossing_arm,
            glide_speed,
            camera,
        } => {
            let Some(kind) = MotionKind::parse(&kind) else {
                bail!("--kind must be typing, static, wave, occlusion, absent or fist, got {kind:?}");
            };
            let stripes = match ranging.as_str() {
                "direct" => false,
                "stripes" => true,
                other => bail!("--ranging must be direct or stripes, got {other:?}"),
            };
            let params = SynthParams {
                text,
                seed,
                noise,
                hand_scale,
                kind,
                sigma_mm: sigma,
                holes,
                crossing_arm,
                glide_mm_s: glide_speed,
                camera: match &camera {
                    Some(path) => mlfm_features::read_camera_json(path)?,
                    None => mlfm_kinematics::PinholeCamera::vga(),
                },
                ..SynthParams::default()
            };
            let synth = Synth::new(&params).map_err(anyhow::Error::msg)?;
            let t = std::time::Instant::now();
            synth.write_as(&out, stripes, |i, n| {
                if i % 10 == 0 || i == n {
                    eprint!("\rsynth: frame {i}/{n}");
                }
            })?;
            eprintln!();
            println!(
                "wrote {} frames, {} key presses to {} in {:.1} s (hand {:.0} × {:.0} mm)",
                synth.len(),
                synth.events.len(),
                out.display(),
                t.elapsed().as_secs_f64(),
                synth.shape.hand_length_mm,
                synth.shape.hand_breadth_mm
            );
            Ok(())
        }
    }
}

const BASELINE: &str = "xtask/baseline.jsonl";

fn regress(update: bool) -> Result<()> {
    let dir = suite::work_dir();
    let t = std::time::Instant::now();
    let outcomes = suite::run(&dir, |line| println!("{line}"))?;
    if update {
        std::fs::write(BASELINE, suite::baseline_lines(&outcomes).join("\n") + "\n")
            .with_context(|| format!("{BASELINE}: cannot write"))?;
        println!(
            "regress: baseline {BASELINE} rewritten ({} cases, {:.0} s)",
            outcomes.len(),
            t.elapsed().as_secs_f64()
        );
        write_results(&dir, &outcomes)?;
        return Ok(());
    }
    let regressions = suite::compare(&outcomes, Path::new(BASELINE))?;
    if regressions.is_empty() {
        println!(
            "regress: {} cases, no regression against {BASELINE} ({:.0} s)",
            outcomes.len(),
            t.elapsed().as_secs_f64()
        );
        Ok(())
    } else {
        for r in &regressions {
            eprintln!("regression: {r}");
        }
        bail!("{} regressions against {BASELINE}", regressions.len())
    }
}

fn heldout(set: u8) -> Result<()> {
    let cases = match set {
        1 => suite::heldout_cases(),
        2 => suite::second_heldout_cases(),
        3 => suite::adverse_heldout_cases(),
        4 => suite::palm_turn_cases(),
        _ => bail!("--set {set}: there are held-out sets 1, 2, 3 and 4"),
    };
    let default = match set {
        1 => "target/mlfm-heldout",
        2 => "target/mlfm-heldout2",
        3 => "target/mlfm-heldout3",
        _ => "target/mlfm-heldout4",
    };
    let dir = std::env::var_os("MLFM_HELDOUT_DIR").map(std::path::PathBuf::from).unwrap_or_else(|| default.into());
    let t = std::time::Instant::now();
    let options = mlfm_tracker::pipeline::TrackOptions::default();
    let outcomes = suite::run_list(cases, &dir, &options, |line| println!("{line}"))?;
    let n = outcomes.len().max(1) as f64;
    let mean =
        |f: &dyn Fn(&mlfm_tracker::pipeline::Evaluation) -> f64| outcomes.iter().map(|o| f(&o.eval)).sum::<f64>() / n;
    if outcomes.iter().all(|o| o.eval.keys.2 == 0) {
        // nothing typed in truth (the palm-turn set): the key figures would judge nothing
        println!(
            "heldout: {} sequences in {:.0} s: no true key presses; fingertip mean {:.2} mm, frames < 15 mm {:.1} %",
            outcomes.len(),
            t.elapsed().as_secs_f64(),
            mean(&|e| e.all[0]),
            100.0 * mean(&|e| e.success_at(15.0)),
        );
    } else {
        println!(
            "heldout: {} sequences in {:.0} s: mean key F1 {:.3}, precision {:.3}, recall {:.3}, CER {:.3}, fingertip mean {:.2} mm",
            outcomes.len(),
            t.elapsed().as_secs_f64(),
            mean(&|e| e.prf.2),
            mean(&|e| e.prf.0),
            mean(&|e| e.prf.1),
            mean(&|e| e.cer),
            mean(&|e| e.all[0]),
        );
    }
    let adverse: Vec<_> = outcomes.iter().filter(|o| o.adverse).collect();
    if !adverse.is_empty() {
        let goals: Vec<Vec<(String, bool)>> = adverse.iter().map(|o| suite::goals(&o.eval)).collect();
        let met = goals.iter().flatten().filter(|g| g.1).count();
        let precision_met = adverse.iter().filter(|o| o.eval.keys.1 == 0 || o.eval.precision_in_view >= 0.95).count();
        println!(
            "heldout: adverse goals met {met} of {}; key precision in view ≥ 0.95 in {precision_met} of {} sequences",
            goals.iter().map(Vec::len).sum::<usize>(),
            adverse.len()
        );
    }
    Ok(())
}

fn bench() -> Result<()> {
    // the typing cases, tracked with one thread and with extraction pipelined on a second
    let dir = suite::work_dir();
    for threads in [1usize, 2] {
        let options = mlfm_tracker::pipeline::TrackOptions { threads, ..Default::default() };
        for o in suite::run_cases(&dir, &options, |c| !c.adverse && !c.stripes, |_| {})? {
            let stages: serde_json::Map<String, serde_json::Value> = o
                .summary
                .stage_median_ms
                .iter()
                .map(|(k, v)| (k.to_string(), serde_json::json!((v * 1000.0).round() / 1000.0)))
                .collect();
            println!(
                "{}",
                serde_json::json!({"case": o.name, "threads": threads, "frames": o.summary.frames,
                    "median_ms": stages,
                    "wall_ms_per_frame": (o.summary.seconds * 1e3 / o.summary.frames.max(1) as f64 * 100.0).round() / 100.0,
                    "fps": (o.summary.frames as f64 / o.summary.seconds * 10.0).round() / 10.0})
            );
        }
    }
    Ok(())
}

/// Fingertip error (mean of five, mm) of the tracker's model at `pose` against the truth.
fn tip_error(model: &mlfm_models::HandModel, pose: &mlfm_kinematics::HandPose, truth: &[glam::DVec3; 5]) -> f64 {
    let frames = model.kinematics.forward(pose);
    (0..5).map(|f| frames.fingertips[f].distance(truth[f])).sum::<f64>() / 5.0
}

fn figures(out: &Path) -> Result<()> {
    use mlfm_tracker::plot::{LinePlot, Series};
    use mlfm_tracker::{Tracker, TrackerParams};
    let budgets = [4usize, 8, 12, 16, 24, 32, 48, 64];
    let (mut mlfm, mut single) = (vec![0.0; budgets.len()], vec![0.0; budgets.len()]);
    let mut frames = 0usize;
    let model = mlfm_models::HandModel::new(&mlfm_kinematics::HandShape::default())?;
    // three typing sequences (three perturbed hands), every third frame from the twelfth: a few frames
    // of one sequence let single hard frames decide where the curves cross
    for seed in [1, 2, 3] {
        let params = SynthParams { text: "hello world".into(), seed, ..SynthParams::default() };
        let synth = Synth::new(&params).map_err(anyhow::Error::msg)?;
        let mut tracker = Tracker::new(model.clone(), synth.camera, TrackerParams::default());
        let mut clean = mlfm_models::DepthImage::default();
        for i in (12..synth.len()).step_by(3) {
            let depth = synth.render_frame(i, &mut clean);
            let features = tracker.track(&depth)?.features;
            // the same start for both: the true pose 100 ms earlier (a tracking step's worth of motion)
            let start = synth.poses[i - 3];
            let truth = synth.frames(i).fingertips;
            for (b, k) in budgets.iter().enumerate() {
                let q = levels_budget(*k);
                let (levels, _) = tracker.fit_levels_from(&features, &depth, &start, [q, q, q]);
                mlfm[b] += tip_error(&model, &levels[2], &truth);
                let (pose, _) = tracker.fit_polygon_only(&features, &start, *k);
                single[b] += tip_error(&model, &pose, &truth);
            }
            frames += 1;
        }
    }
    for v in mlfm.iter_mut().chain(single.iter_mut()) {
        *v /= frames.max(1) as f64;
    }
    for (b, k) in budgets.iter().enumerate() {
        println!(
            "{{\"iterations\": {k}, \"mlfm_iterations\": {}, \"mlfm_fingertip_mm\": {:.3}, \"polygon_only_fingertip_mm\": {:.3}}}",
            mlfm_iterations(*k),
            mlfm[b],
            single[b]
        );
    }
    let max = (mlfm.iter().chain(&single).cloned().fold(0.0, f64::max) / 5.0).ceil().max(1.0) * 5.0;
    let curve =
        |e: &[f64], ran: &dyn Fn(usize) -> usize| budgets.iter().zip(e).map(|(k, e)| (ran(*k) as f64, *e)).collect();
    let plot = LinePlot {
        x_range: (0.0, 64.0),
        y_range: (0.0, max),
        x_ticks: vec![0.0, 16.0, 32.0, 48.0, 64.0],
        y_ticks: (0..=5).map(|t| t as f64 * max / 5.0).collect(),
        series: vec![
            Series { points: curve(&mlfm, &mlfm_iterations), color: [200, 40, 40], name: "MLFM (three levels)".into() },
            Series { points: curve(&single, &|k| k), color: [40, 80, 200], name: "polygon level alone".into() },
        ],
        x_label: "SCG iterations".into(),
        y_label: "mean fingertip error, mm".into(),
    };
    plot.render(640, 400).save(out).with_context(|| format!("{}: cannot write", out.display()))?;
    println!(
        "wrote {} (red: MLFM, blue: polygon level alone; x: SCG iterations, y: mean fingertip error mm, {frames} frames of 3 sequences)",
        out.display(),
    );
    Ok(())
}

/// Iterations per level for MLFM at a budget of `k` SCG iterations in all: the skeletal, ellipsoid and
/// polygon levels q each, the polygon level's rigid stage q / 2 (rounded up) before them, 3.5 q ≤ k.
fn levels_budget(k: usize) -> usize {
    (2 * k / 7).max(1)
}

/// The SCG iterations MLFM runs in all at a budget of `k` (see [`levels_budget`]): each curve is
/// drawn at the iterations it actually ran.
fn mlfm_iterations(k: usize) -> usize {
    let q = levels_budget(k);
    3 * q + q.div_ceil(2)
}

/// docs/RESULTS.md from a suite run (written by `regress --update`), with the first case's success curve.
fn write_results(dir: &Path, outcomes: &[suite::Outcome]) -> Result<()> {
    let mut md = String::from(
        "# Results on the synthetic suite\n\n\
         Regenerated by `cargo xtask regress --update` (this file, `xtask/baseline.jsonl`, \
         `docs/img/success_hello.png`) and `cargo xtask figures` (`docs/img/convergence.png`). The \
         sequences are the generator's (`mlfm_tracker::synth`): a perturbed hand with a forearm, sensor \
         noise, a tilted desk; the tracker sees depth, camera.json and keyboard.json only, and \
         estimates the hand's length itself. Targets of issues 7 and 8 in brackets.\n\n\
         | case | frames | hand mm (est.) | fingertip mean / median / p95 mm [3 / – / 8] | < 15 mm [≥ 98 %] | E3D mm [≤ 1] | keys P / R / F1 [≥ 0.99] | CER [≤ 1 %] / word-corrected | typed / word-corrected | ms/frame [≤ 10] |\n\
         |---|---|---|---|---|---|---|---|---|---|\n",
    );
    for o in outcomes {
        let e = &o.eval;
        let s15 = e.success_at(15.0);
        md += &format!(
            "| {} | {} | {:.0} | {:.1} / {:.1} / {:.1} | {:.1} % | {:.2} | {:.2} / {:.2} / {:.2} | {:.0} % / {} | `{}` / `{}` (truth `{}`) | {:.0} |\n",
            o.name,
            e.frames,
            o.summary.hand_length_mm,
            e.all[0],
            e.all[1],
            e.all[2],
            100.0 * s15,
            e.e3d_mm,
            e.prf.0,
            e.prf.1,
            e.prf.2,
            100.0 * e.cer,
            e.corrected.as_ref().map_or("–".to_string(), |c| format!("{:.0} %", 100.0 * c.1)),
            e.texts.0,
            e.corrected.as_ref().map_or("", |c| c.0.as_str()),
            e.texts.1,
            e.ms_per_frame
        );
    }
    md += "\nFingertip figures and the success rate are over the frames with the whole hand (five tips and \
           the wrist) in view. `stripes-hello` is the demo's motion through the colour stripes: simulated \
           captures decoded into the depth the tracker reads (docs/RANGING.md). The cases from \
           `leaves-and-returns` to `crossing-forearm` are the adverse conditions of issue 10; their goals (no panic or NaN — a failed run fails the suite —, acquisition within 5 frames of \
           the hand coming into view, key precision ≥ 0.95 over presses detected in view, no fingertips \
           while no hand is in view):\n\n\
           | case | in view / absent frames | acquisitions (frames to < 15 mm) | key precision in view | phantom frames | goals |\n\
           |---|---|---|---|---|---|\n";
    for o in outcomes.iter().filter(|o| o.adverse) {
        let e = &o.eval;
        let goals = suite::goals(e);
        let met = goals.iter().filter(|g| g.1).count();
        let acquisitions: Vec<String> =
            e.acquisitions.iter().map(|a| a.map_or("never".to_string(), |a| a.to_string())).collect();
        let precision = if e.keys.1 == 0 {
            "— (none detected)".to_string()
        } else {
            format!("{:.2} ({} detected)", e.precision_in_view, e.keys.1)
        };
        md += &format!(
            "| {} | {} / {} | {} | {precision} | {} | {met} of {} met |\n",
            o.name,
            e.in_view,
            e.absent,
            acquisitions.join(", "),
            e.phantom_frames,
            goals.len()
        );
    }
    md += "\nPer-stage medians: `cargo xtask bench` (JSON lines, one thread and two; the figures above are with one).\n\n\
           ## Pictures\n\n\
           Success curve of the first case (fraction of frames whose worst fingertip is below τ mm, τ = 0..50):\n\n\
           ![success](img/success_hello.png)\n\n\
           Fig. 11 analog, mean fingertip error against SCG iterations from the same starts (the true pose \
           100 ms earlier, applied to the tracker's model; 99 frames of three typing sequences), red MLFM, \
           blue the polygon level alone, each at the iterations it ran (MLFM's summed over its levels, at \
           most the baseline's) — MLFM is ahead but for 0.1–0.4 mm around 16–24 iterations, and at 63 \
           iterations 4.3 mm against the baseline's 6.4 (docs/TRACKER.md; `cargo xtask figures` prints the \
           numbers):\n\n\
           ![convergence](img/convergence.png)\n\n\
           Fig. 9 analog (`mlfm demo`, `mlfm track --overlay`): the fitted model over the depth image — \
           visible ellipsoid outline green, skeleton yellow, model fingertips red, measured fingertips cyan:\n\n\
           ![overlay](img/tracking_overlay.png)\n\n\
           Fig. 10 analog: the tracked hand over the virtual keyboard at a detected press, the key in red:\n\n\
           ![keyboard](img/keyboard_view.png)\n";
    std::fs::write("docs/RESULTS.md", md).context("docs/RESULTS.md: cannot write")?;
    if let Some(first) = outcomes.first() {
        let from = dir.join(format!("{}.out", first.name)).join("success.png");
        std::fs::copy(&from, "docs/img/success_hello.png")
            .with_context(|| format!("cannot copy {} to docs/img/success_hello.png", from.display()))?;
    }
    println!("regress: wrote docs/RESULTS.md");
    Ok(())
}
