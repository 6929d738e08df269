//! `mlfm`: the virtual-keyboard hand tracker's command line.

use std::path::{Path, PathBuf};
use std::time::Instant;

use anyhow::{Context, Result};
use clap::{Parser, Subcommand};
use mlfm_features::{FeatureExtractor, FeatureParams, Features, read_camera_json, read_depth_png};
use mlfm_kinematics::{Finger, Side};
use mlfm_models::{HandModel, PinholeCamera};
use mlfm_tracker::pipeline::{TrackOptions, evaluate, track_sequence};

/// `println!` that ends the program quietly when stdout is closed (`mlfm ... | head`), instead of
/// panicking on the broken pipe; other write errors are reported on stderr.
macro_rules! out {
    ($($arg:tt)*) => {{
        use std::io::Write as _;
        if let Err(e) = writeln!(std::io::stdout(), $($arg)*) {
            if e.kind() == std::io::ErrorKind::BrokenPipe {
                std::process::exit(0);
            }
            eprintln!("mlfm: error: cannot write to stdout: {e}");
            std::process::exit(1);
        }
    }};
}

#[derive(Parser)]
#[command(name = "mlfm", version, about = "Multi-level feature matching hand tracker for a virtual keyboard")]
struct Cli {
    #[command(subcommand)]
    command: Command,
}

#[derive(Subcommand)]
enum Command {
    /// Run the whole pipeline on a built-in synthetic typing sequence (no files needed).
    Demo {
        /// Where to write the demo's pictures.
        #[arg(long, default_value = "mlfm-demo")]
        out: PathBuf,
        /// Where the depth comes from: `stripes` (the default), the paper's sensing path — every frame
        /// a simulated colour-stripe capture decoded by mlfm-ranging (about 40 s on two cores;
        /// docs/RANGING.md) —, or `direct`, the rendered depth through a depth-sensor noise model
        /// (a few seconds).
        #[arg(long, default_value = "stripes")]
        ranging: String,
    },
    /// Track a depth sequence (shared sequence format) and detect key presses.
    Track {
        /// The sequence folder (camera.json, depth/, optional keyboard.json).
        seq: PathBuf,
        /// Output folder: tracks.jsonl, events.jsonl, text.txt, overlays.
        #[arg(long)]
        out: PathBuf,
        /// Which hand.
        #[arg(long, default_value = "right")]
        hand: String,
        /// Hand length in mm (wrist crease to middle fingertip); default: estimated from the first
        /// frames.
        #[arg(long)]
        hand_length: Option<f64>,
        /// Hand breadth in mm (across the knuckles), with --hand-length; default: 84/189 of the length.
        #[arg(long)]
        hand_breadth: Option<f64>,
        /// A measured hand: a JSON file of the model's shape (side, length, breadth and every finger's
        /// base, direction and bone lengths, docs/CONVENTIONS.md), or an object holding one under
        /// "shape" (the generator's synth.json); replaces --hand-length and --hand-breadth.
        #[arg(long, conflicts_with_all = ["hand_length", "hand_breadth"])]
        hand_shape: Option<PathBuf>,
        /// Keep the published proportions of the fingers' bones: no estimate of the metacarpals'
        /// lengths from the first frames (docs/TRACKER.md).
        #[arg(long)]
        fixed_proportions: bool,
        /// Pair each contour fingertip at its outline's end: where the pixels past it have no depth
        /// and the background is measured again within 8 px, the middle of that stretch — for depth
        /// that loses a rim of every fingertip, as colour-stripe decoding (`mlfm range`) does
        /// (docs/TRACKER.md).
        #[arg(long)]
        tips_at_outline_end: bool,
        /// Write an overlay PNG every N frames (0: none).
        #[arg(long, default_value_t = 0)]
        overlay: usize,
        /// Leave the per-stage milliseconds out of tracks.jsonl ("ms": {}), so that two runs on the
        /// same input write byte-identical files.
        #[arg(long)]
        no_timings: bool,
        /// 1: read, extract and fit in turn; 2: read and extract the next frame on a second thread
        /// while fitting this one (the same output; on the 2-vCPU build machine no faster, the two
        /// threads slow each other down — docs/TRACKER.md).
        #[arg(long, default_value_t = 1)]
        threads: usize,
        /// Fill dropout blobs on the hand up to about this size (mm) on every frame; 0: never. Without
        /// it, frames whose hand mask encloses dropouts are filled at 6 mm (docs/FEATURES.md,
        /// segmentation).
        #[arg(long)]
        fill_dropouts_mm: Option<f64>,
        /// Follow a recording that is still being written (a live sensor's recorder writing
        /// depth/NNNNNN.png in order): track each new frame as it comes, and stop when none has come
        /// for this many seconds. tracks.jsonl, events.jsonl and text.txt grow as the frames come.
        #[arg(long, value_name = "SECONDS")]
        follow: Option<f64>,
    },
    /// Evaluate a tracking output folder against the sequence's ground truth.
    Eval {
        /// The sequence folder (groundtruth.jsonl, events.jsonl).
        seq: PathBuf,
        /// The output folder of `mlfm track`.
        dir: PathBuf,
    },
    /// Score the feature extraction (fingertips found, their 3D error, false ones) against a
    /// sequence's groundtruth.jsonl.
    EvalFeatures {
        /// The sequence folder (camera.json, depth/, groundtruth.jsonl).
        seq: PathBuf,
        /// Also list, frame by frame, each visible extended fingertip that was missed and each false
        /// fingertip, with its pixel.
        #[arg(long)]
        list: bool,
    },
    /// Decode a colour-stripe capture (8-bit RGB PNG or JPEG) to a 16-bit depth PNG (mm) with the rig.
    ///
    /// Given a sequence folder instead of an image, decodes every color/NNNNNN.png (or .jpg) into
    /// OUT/depth/NNNNNN.png and writes OUT/camera.json (the shared sequence format; with lens
    /// distortion or skew, the depth is resampled to the camera's ideal pinhole image).
    Range {
        /// The camera image, or a sequence folder with color/.
        capture: PathBuf,
        /// The rig (shared/docs/rig-format.md).
        #[arg(long)]
        rig: PathBuf,
        /// The depth PNG to write, or for a sequence the output sequence folder (may be the same).
        #[arg(long)]
        out: PathBuf,
        /// How stripes are identified: `windows` (the pattern's unique windows; fast) or
        /// `multi-pass-dp` (Zhang et al.'s ordered alignment; more of a hand, four times the time:
        /// docs/RANGING.md).
        #[arg(long, value_enum, default_value_t = IdentityArg::Windows)]
        identity: IdentityArg,
        /// Write depth only where the decoder's confidence is at least this (0–1): 1 keeps the
        /// triangulated stripe edges alone, 0.5 adds what lies between two edges, 0.4 what is
        /// extrapolated beyond a surface's last edge, 0.3 (or 0, the default: everything) the gaps
        /// filled along the stripes (docs/RANGING.md).
        #[arg(long, default_value_t = 0.0)]
        min_confidence: f32,
    },
    /// Calibrate a rig's colour crosstalk from a capture of its pattern on a plain matte surface (a
    /// wall, a sheet of paper filling much of the image; 8-bit RGB PNG or JPEG) and write the rig with
    /// it ("color_crosstalk", which `mlfm range` then undoes before reading the stripe colours).
    CalibrateColors {
        /// The capture of the pattern on a plain surface.
        capture: PathBuf,
        /// The rig (shared/docs/rig-format.md).
        #[arg(long)]
        rig: PathBuf,
        /// The rig file to write (may be the same as --rig).
        #[arg(long)]
        out: PathBuf,
    },
    /// Extract the features of one depth frame (16-bit PNG, mm) and draw or print them.
    Features {
        /// The depth frame.
        depth: PathBuf,
        /// The camera intrinsics (Open3D layout, as in the sequence format).
        #[arg(long)]
        camera: PathBuf,
        /// Write an overlay PNG: contour grey, fingertips boxed red (orange where the outline borders
        /// unknown depth), clefts blue, silhouettes dotted.
        #[arg(long)]
        out: Option<PathBuf>,
        /// Print the features as JSON.
        #[arg(long)]
        json: bool,
        /// Fill dropout blobs on the hand up to about this size (mm); 0: never; without it, when the
        /// hand's mask encloses dropouts (as `track`).
        #[arg(long)]
        fill_dropouts_mm: Option<f64>,
    },
}

/// `mlfm demo --ranging`.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum DemoRanging {
    Direct,
    Stripes,
}

/// `mlfm range --identity`.
#[derive(Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum)]
enum IdentityArg {
    Windows,
    MultiPassDp,
}

/// Errors end the program with one line naming the file and what is wrong, and exit code 1.
fn main() -> std::process::ExitCode {
    match run(Cli::parse()) {
        Ok(()) => std::process::ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("mlfm: error: {e:#}");
            std::process::ExitCode::FAILURE
        }
    }
}

fn run(cli: Cli) -> Result<()> {
    match cli.command {
        Command::Demo { out, ranging } => {
            let ranging = match ranging.as_str() {
                "direct" => DemoRanging::Direct,
                "stripes" => DemoRanging::Stripes,
                other => anyhow::bail!("--ranging must be direct or stripes, got {other:?}"),
            };
            demo(&out, ranging)
        }
        Command::Features { depth, camera, out, json, fill_dropouts_mm } => {
            features(&depth, &camera, out.as_deref(), json, fill_parameter(fill_dropouts_mm)?)
        }
        Command::Track {
            seq,
            out,
            hand,
            hand_length,
            hand_breadth,
            hand_shape,
            fixed_proportions,
            tips_at_outline_end,
            overlay,
            no_timings,
            threads,
            fill_dropouts_mm,
            follow,
        } => {
            anyhow::ensure!((1..=64).contains(&threads), "--threads must be 1..64, got {threads}");
            let follow = follow
                .map(|s| {
                    anyhow::ensure!(
                        s.is_finite() && s > 0.0 && s <= 86_400.0,
                        "--follow must be more than 0 and at most 86400 seconds, got {s}"
                    );
                    Ok(std::time::Duration::from_secs_f64(s))
                })
                .transpose()?;
            let hand_shape = hand_shape.as_deref().map(read_hand_shape).transpose()?;
            let mut options = TrackOptions {
                timings: !no_timings,
                threads,
                hand_shape,
                finger_lengths: !fixed_proportions,
                follow,
                ..TrackOptions::default()
            };
            fill_parameter(fill_dropouts_mm)?.apply(&mut options.params.features.segment);
            options.params.tips_at_outline_end = tips_at_outline_end;
            track(&seq, &out, &hand, (hand_length, hand_breadth), overlay, options)
        }
        Command::Eval { seq, dir } => eval(&seq, &dir),
        Command::EvalFeatures { seq, list } => eval_features(&seq, list),
        Command::Range { capture, rig, out, identity, min_confidence } => {
            let identity = match identity {
                IdentityArg::Windows => mlfm_ranging::Identity::Windows,
                IdentityArg::MultiPassDp => mlfm_ranging::Identity::MultiPassDp,
            };
            if !(0.0..=1.0).contains(&min_confidence) {
                anyhow::bail!("--min-confidence must lie within 0 and 1, got {min_confidence}");
            }
            let params = mlfm_ranging::DecodeParams { identity, parallel: true, ..Default::default() };
            range(&capture, &rig, &out, &params, min_confidence)
        }
        Command::CalibrateColors { capture, rig, out } => calibrate_colors(&capture, &rig, &out),
    }
}

/// `mlfm demo`: a short synthetic typing sequence made in memory, through the tracker and the key
/// detector, with honest figures against the generator's truth.
/// A progress bar on standard error when it is a terminal (nothing in a log or a pipe).
fn progress(what: &str, i: usize, n: usize) {
    use std::io::IsTerminal;
    if std::io::stderr().is_terminal() {
        let filled = i * 30 / n.max(1);
        eprint!("\r[{}{}] {i}/{n} {what} ", "#".repeat(filled), " ".repeat(30 - filled.min(30)));
    }
}

/// Ends a [`progress`] bar's line.
fn progress_done() {
    use std::io::IsTerminal;
    if std::io::stderr().is_terminal() {
        eprintln!();
    }
}

fn demo(out: &Path, ranging: DemoRanging) -> Result<()> {
    use mlfm_tracker::keyboard::{KeyDetector, character_error_rate, knuckles, typed_text};
    use mlfm_tracker::synth::{Synth, SynthParams};
    use mlfm_tracker::{DetectorParams, FrameStatus, Tracker, TrackerParams};
    std::fs::create_dir_all(out).with_context(|| format!("{}: cannot create the output folder", out.display()))?;
    out!("mlfm demo: a synthetic right hand (perturbed from the tracker's model, with a forearm) types");
    match ranging {
        DemoRanging::Direct => {
            out!("\"hello\" over a desk; depth through a depth-sensor noise model (the default, `--ranging stripes`:");
            out!("through the colour stripes, the paper's sensor, docs/RANGING.md). Per frame: features -> skeletal,");
        }
        DemoRanging::Stripes => {
            out!("\"hello\" over a desk; every frame a simulated colour-stripe capture (projector 120 mm beside the");
            out!(
                "camera), decoded into depth by mlfm-ranging from the image and the rig alone. Per frame: features -> skeletal,"
            );
        }
    }
    out!(
        "ellipsoid, polygon levels -> key detection. The tracker sees only the depth, the intrinsics and the keyboard."
    );
    let params = SynthParams { text: "hello".into(), seed: 7, ..SynthParams::default() };
    let synth = Synth::new(&params).map_err(anyhow::Error::msg)?;
    // the depth frames, and with the stripes the capture of the frame shown
    let show = synth.len() / 2;
    let (frames, shown_capture): (Vec<Vec<u16>>, Option<Vec<[u8; 3]>>) = match ranging {
        DemoRanging::Direct => {
            let mut clean = mlfm_models::DepthImage::default();
            ((0..synth.len()).map(|i| synth.render_frame(i, &mut clean)).collect(), None)
        }
        DemoRanging::Stripes => {
            use rayon::prelude::*;
            let rig = synth.rig().map_err(anyhow::Error::msg)?;
            let t = Instant::now();
            let done = std::sync::atomic::AtomicUsize::new(0);
            let captures: Vec<(Vec<[u8; 3]>, Vec<u16>)> = (0..synth.len())
                .into_par_iter()
                .map(|i| {
                    let c = synth.capture_frame(i, &rig);
                    let n = done.fetch_add(1, std::sync::atomic::Ordering::Relaxed) + 1;
                    progress("captures simulated and decoded", n, synth.len());
                    c
                })
                .collect();
            progress_done();
            out!("{} captures simulated and decoded in {:.1} s", synth.len(), t.elapsed().as_secs_f64());
            let shown = captures.get(show).map(|c| c.0.clone());
            (captures.into_iter().map(|c| c.1).collect(), shown)
        }
    };
    // the hand's size and its knuckles from its first frames, as `mlfm track` does
    let first: Vec<Vec<u16>> = frames.iter().take(mlfm_tracker::pipeline::ESTIMATE_FRAMES).cloned().collect();
    let t = Instant::now();
    // depth decoded from colour stripes loses a rim of every fingertip: tips at their outline's end
    let params = TrackerParams { tips_at_outline_end: matches!(ranging, DemoRanging::Stripes), ..Default::default() };
    let options = mlfm_tracker::pipeline::TrackOptions { params: params.clone(), ..Default::default() };
    let (length, _) = mlfm_tracker::pipeline::estimate_hand_length(&first, &synth.camera, &options)?;
    let base = mlfm_tracker::pipeline::hand_shape(Side::Right, length)?;
    let (shape, fits) = mlfm_tracker::pipeline::estimate_finger_lengths(&first, &synth.camera, &options, &base)?;
    let factors: Vec<String> = fits.iter().map(|f| format!("{:.3}", f.factor)).collect();
    out!(
        "hand length estimated {length:.0} mm, metacarpals of index..little × {} in {:.1} s (the generating hand: {:.0} mm)",
        factors.join(" "),
        t.elapsed().as_secs_f64(),
        synth.shape.hand_length_mm
    );
    let model = HandModel::new(&shape)?;
    let mut tracker = Tracker::new(model, synth.camera, params);
    let mut detector = KeyDetector::new(synth.keyboard, DetectorParams::default());
    let (mut tip_errors, mut e3d, mut ms) = (Vec::new(), Vec::new(), Vec::new());
    let mut presses = Vec::new();
    let mut poses = Vec::new();
    let mut stages: Vec<Vec<f64>> = vec![Vec::new(); 5];
    for (i, depth) in frames.iter().enumerate() {
        let fit = tracker.track(depth)?;
        ms.push(fit.ms[4].1);
        for (k, (_, v)) in fit.ms.iter().enumerate() {
            stages[k].push(*v);
        }
        let usable = !matches!(fit.status, FrameStatus::Lost | FrameStatus::NoHand);
        let knuckles = fit.pose.filter(|_| usable).map(|p| knuckles(&tracker.model().kinematics.forward(&p)));
        presses.extend(detector.push_with_knuckles(i, fit.fingertips.as_ref().filter(|_| usable), knuckles.as_ref()));
        poses.push(fit.pose.filter(|_| usable));
        if let (Some(tips), true) = (fit.fingertips, usable) {
            let truth = synth.frames(i).fingertips;
            tip_errors.extend((0..5).map(|f| tips[f].distance(truth[f])));
        }
        if let Some(e) = fit.error_mm.filter(|_| usable) {
            e3d.push(e);
        }
        if i == show {
            let png = out.join("depth.png");
            mlfm_tracker::sequence::write_depth_png(&png, depth, synth.camera.width, synth.camera.height)?;
            let overlay = mlfm_tracker::pipeline::draw_overlay(depth, &synth.camera, tracker.model(), &fit);
            let path = out.join("overlay.png");
            overlay.save(&path).with_context(|| format!("{}: cannot write", path.display()))?;
            if let Some(rgb) = &shown_capture {
                let (w, h) = (synth.camera.width as u32, synth.camera.height as u32);
                let img = image::RgbImage::from_fn(w, h, |x, y| image::Rgb(rgb[(y * w + x) as usize]));
                let path = out.join("color.png");
                img.save(&path).with_context(|| format!("{}: cannot write", path.display()))?;
            }
        }
        progress("frames tracked", i + 1, synth.len());
    }
    progress_done();
    presses.extend(detector.finish());
    ms.sort_by(|a, b| a.total_cmp(b));
    let median_ms = ms.get(ms.len() / 2).copied().unwrap_or(f64::NAN);
    let per_stage: Vec<String> = ["features", "skeletal", "ellipsoid", "polygon", "total"]
        .iter()
        .zip(stages.iter_mut())
        .map(|(name, v)| {
            v.sort_by(|a, b| a.total_cmp(b));
            format!("{name} {:.1}", v.get(v.len() / 2).copied().unwrap_or(f64::NAN))
        })
        .collect();
    let mean = |v: &[f64]| if v.is_empty() { f64::NAN } else { v.iter().sum::<f64>() / v.len() as f64 };
    let typed = typed_text(&presses);
    let truth: String = synth.events.iter().map(|e| e.key).collect();
    let tp = presses
        .iter()
        .filter(|p| synth.events.iter().any(|e| e.key == p.key && e.frame.abs_diff(p.frame) <= 3))
        .count();
    let precision = if presses.is_empty() { 0.0 } else { tp as f64 / presses.len() as f64 };
    let recall = tp as f64 / synth.events.len().max(1) as f64;
    let f1 = if precision + recall > 0.0 { 2.0 * precision * recall / (precision + recall) } else { 0.0 };
    let cer = character_error_rate(&typed, &truth);
    let corrected = mlfm_tracker::words::WordModel::english().correct_text(&typed);
    out!("typed {typed:?} (word-corrected {corrected:?}), truth {truth:?}");
    out!("median ms per frame by stage: {}", per_stage.join(", "));
    out!(
        "{} frames: mean fingertip error {:.1} mm, mean data-to-model distance {:.2} mm, key F1 {f1:.2}, CER {cer:.2}, \
         median {median_ms:.1} ms per frame",
        synth.len(),
        mean(&tip_errors),
        mean(&e3d)
    );
    // Fig. 10: the tracked hand over the keyboard at the first press
    if let Some(p) = presses.first()
        && let Some(Some(pose)) = poses.get(p.frame)
    {
        let path = out.join("keyboard.png");
        mlfm_tracker::pipeline::draw_keyboard_view(tracker.model(), pose, &synth.keyboard, Some(p.key), 640, 400)?
            .save(&path)
            .with_context(|| format!("{}: cannot write", path.display()))?;
    }
    out!(
        "wrote {}, {} and {}{}",
        out.join("depth.png").display(),
        out.join("overlay.png").display(),
        out.join("keyboard.png").display(),
        if shown_capture.is_some() {
            format!(" (the capture: {})", out.join("color.png").display())
        } else {
            String::new()
        }
    );
    let num = |x: f64| if x.is_finite() { format!("{x:.3}") } else { "null".into() };
    out!(
        "{{\"frames\": {}, \"fingertip_mean_mm\": {}, \"e3d_mm\": {}, \"key_f1\": {}, \"cer\": {}, \"ms_per_frame\": {}}}",
        synth.len(),
        num(mean(&tip_errors)),
        num(mean(&e3d)),
        num(f1),
        num(cer),
        num(median_ms)
    );
    Ok(())
}

/// The features over a grey depth image: contour grey, fingertips boxed red (orange when not backed by
/// measured background), clefts boxed blue, silhouette points yellow.
fn draw_features(depth: &[u16], camera: &PinholeCamera, f: &Features) -> image::RgbImage {
    let mut img = image::RgbImage::from_fn(camera.width as u32, camera.height as u32, |x, y| {
        let z = depth[y as usize * camera.width + x as usize] as f64;
        let g = if z > 0.0 { (255.0 * (1.0 - (z - 400.0) / 200.0)).clamp(20.0, 255.0) as u8 } else { 0 };
        image::Rgb([g / 2, g / 2, g / 2])
    });
    let (w, h) = (camera.width as i64, camera.height as i64);
    let mut put = |x: i64, y: i64, c: [u8; 3]| {
        if x >= 0 && y >= 0 && x < w && y < h {
            img.put_pixel(x as u32, y as u32, image::Rgb(c));
        }
    };
    for (x, y) in &f.contour {
        put(*x as i64, *y as i64, [230, 230, 230]);
    }
    for s in &f.silhouettes {
        for (x, y) in &s.pixels {
            put(*x as i64, *y as i64, [250, 220, 40]);
        }
    }
    let boxes = f
        .fingertips
        .iter()
        .map(|t| (t.pixel, if t.backed { [255, 40, 40] } else { [255, 160, 0] }))
        .chain(f.clefts.iter().map(|c| (*c, [60, 120, 255])));
    for ((x, y), color) in boxes {
        for d in -4i64..=4 {
            for (dx, dy) in [(d, -4), (d, 4), (-4, d), (4, d)] {
                put(x as i64 + dx, y as i64 + dy, color);
            }
        }
    }
    img
}

/// `mlfm features`: one frame's features, drawn and/or printed.
fn features(depth_path: &Path, camera_path: &Path, out: Option<&Path>, json: bool, fill: Fill) -> Result<()> {
    let camera = read_camera_json(camera_path)?;
    let depth = read_depth_png(depth_path, &camera)?;
    let t = Instant::now();
    let mut params = FeatureParams::default();
    fill.apply(&mut params.segment);
    let f = FeatureExtractor::new(params).extract(&depth, &camera)?;
    let ms = t.elapsed().as_secs_f64() * 1e3;
    if let Some(path) = out {
        draw_features(&depth, &camera, &f).save(path).with_context(|| format!("cannot write {}", path.display()))?;
    }
    if json {
        let tips: Vec<serde_json::Value> = f
            .fingertips
            .iter()
            .map(|t| serde_json::json!({"pixel": [t.pixel.0, t.pixel.1], "position_mm": t.position.map(|p| p.to_array()), "angle_deg": t.angle.to_degrees(), "label": t.label.map(|f| f.name()), "backed": t.backed, "outline_end": [t.outline_end.0, t.outline_end.1]}))
            .collect();
        let cut_json = |c: &mlfm_features::WristCut| serde_json::json!({"center_px": [c.center.0, c.center.1], "axis": [c.axis.0, c.axis.1], "limit_px": c.limit});
        let value = serde_json::json!({
            "mask_area": f.mask_area,
            "filled_dropouts": f.filled_dropouts,
            "plane": f.plane.map(|p| serde_json::json!({"normal": p.normal.to_array(), "offset_mm": p.offset, "inlier_fraction": p.inlier_fraction})),
            "wrist_cut": f.wrist.as_ref().map(cut_json),
            "arm_cuts": f.arm_cuts.iter().map(cut_json).collect::<Vec<_>>(),
            "k": f.k,
            "contour_length": f.contour.len(),
            "fingertips": tips,
            "clefts": f.clefts.iter().map(|c| [c.0, c.1]).collect::<Vec<_>>(),
            "silhouette_points": f.silhouettes.iter().map(|s| s.points.len()).collect::<Vec<_>>(),
            "samples": f.samples.len(),
            "ms": ms,
        });
        out!("{value}");
    } else {
        out!(
            "{}: hand {} px, {} fingertips, {} clefts, {} silhouettes, {:.2} ms",
            depth_path.display(),
            f.mask_area,
            f.fingertips.len(),
            f.clefts.len(),
            f.silhouettes.len(),
            ms
        );
    }
    Ok(())
}

/// `--fill-dropouts-mm`: absent, the segmentation's own choice (when the mask encloses dropouts);
/// 0, never; otherwise always, at that size.
struct Fill(Option<f64>);

impl Fill {
    fn apply(&self, params: &mut mlfm_features::SegmentParams) {
        match self.0 {
            None => {}
            Some(0.0) => params.fill_unknown = mlfm_features::FillUnknown::Never,
            Some(mm) => {
                params.fill_unknown = mlfm_features::FillUnknown::Always;
                params.fill_unknown_mm = mm;
            }
        }
    }
}

/// `--fill-dropouts-mm`, checked.
fn fill_parameter(mm: Option<f64>) -> Result<Fill> {
    if let Some(mm) = mm {
        anyhow::ensure!(mm.is_finite() && (0.0..=50.0).contains(&mm), "--fill-dropouts-mm must be 0..50, got {mm}");
    }
    Ok(Fill(mm))
}

/// A hand shape from a JSON file: the shape itself, or an object holding it under "shape".
fn read_hand_shape(path: &Path) -> Result<mlfm_kinematics::HandShape> {
    let text = std::fs::read_to_string(path).with_context(|| format!("{}: cannot read", path.display()))?;
    let value: serde_json::Value =
        serde_json::from_str(&text).with_context(|| format!("{}: not JSON", path.display()))?;
    let value = value.get("shape").cloned().unwrap_or(value);
    let shape: mlfm_kinematics::HandShape = serde_json::from_value(value).with_context(|| {
        format!("{}: not a hand shape (side, hand_length_mm, hand_breadth_mm, fingers)", path.display())
    })?;
    shape.validate().with_context(|| format!("{}: not a valid hand shape", path.display()))?;
    Ok(shape)
}

/// `mlfm track`.
fn track(
    seq: &Path,
    out: &Path,
    hand: &str,
    (hand_length, hand_breadth): (Option<f64>, Option<f64>),
    overlay: usize,
    options: TrackOptions,
) -> Result<()> {
    use std::io::IsTerminal;
    let side = match hand {
        "right" => Side::Right,
        "left" => Side::Left,
        other => anyhow::bail!("--hand must be right or left, got {other:?}"),
    };
    if let Some(l) = hand_length {
        anyhow::ensure!(l.is_finite() && (100.0..=300.0).contains(&l), "--hand-length must be 100..300 mm, got {l}");
    }
    if let Some(b) = hand_breadth {
        anyhow::ensure!(hand_length.is_some(), "--hand-breadth needs --hand-length (alone, both are estimated)");
        anyhow::ensure!(b.is_finite() && (40.0..=150.0).contains(&b), "--hand-breadth must be 40..150 mm, got {b}");
    }
    let options = TrackOptions {
        side,
        hand_length_mm: hand_length,
        hand_breadth_mm: hand_breadth,
        overlay_every: overlay,
        ..options
    };
    let shape_given = options.hand_shape.is_some();
    let terminal = std::io::stderr().is_terminal();
    if let Some(patience) = options.follow {
        eprintln!(
            "mlfm: following {}: tracking its frames as they come; stops when none has come for {:.1} s",
            seq.join("depth").display(),
            patience.as_secs_f64()
        );
    }
    let summary = track_sequence(seq, out, &options, |i, n, fps| {
        if terminal {
            let filled = i * 30 / n.max(1);
            eprint!("\r[{}{}] {i}/{n} frames, {fps:.1} fps ", "#".repeat(filled), " ".repeat(30 - filled));
        }
    })?;
    if terminal {
        eprintln!();
    }
    for (n, why) in &summary.skipped {
        eprintln!("mlfm: skipped frame {n}: {why}");
    }
    if summary.skipped_frames > summary.skipped.len() {
        eprintln!(
            "mlfm: … and {} more skipped frames (tracks.jsonl names each)",
            summary.skipped_frames - summary.skipped.len()
        );
    }
    let stages: Vec<String> = summary.stage_median_ms.iter().map(|(k, v)| format!("{k} {v:.2}")).collect();
    out!(
        "{}: {} frames in {:.1} s ({:.1} fps), {} skipped, {} without a hand or lost, {} re-initialisations; \
         mean data-to-model error {:.2} mm; median ms per frame: {}{}",
        seq.display(),
        summary.frames,
        summary.seconds,
        summary.frames as f64 / summary.seconds.max(1e-9),
        summary.skipped_frames,
        summary.lost,
        summary.recoveries,
        summary.mean_error_mm,
        stages.join(", "),
        if summary.keyboard_estimated { " (no keyboard.json: keyboard placed under the hand)" } else { "" }
    );
    let metacarpals = if summary.finger_fits.is_empty() {
        String::new()
    } else {
        let factors: Vec<String> = summary.finger_fits.iter().map(|f| format!("{:.3}", f.factor)).collect();
        format!("; metacarpals of index..little × {} estimated", factors.join(" "))
    };
    out!(
        "hand {:.0} × {:.0} mm ({}{metacarpals}; {})",
        summary.hand_length_mm,
        summary.hand_breadth_mm,
        match (hand_length, hand_breadth) {
            _ if shape_given => "the shape given",
            (None, _) => "length estimated from the first frames, breadth in proportion",
            (Some(_), None) => "length given, breadth in proportion",
            (Some(_), Some(_)) => "given",
        },
        out.join("hand_shape.json").display()
    );
    out!("typed: {:?} (word-corrected: {:?})", summary.text, summary.corrected_text);
    out!("wrote {}", out.display());
    Ok(())
}

/// `mlfm eval`.
fn eval_features(seq: &Path, list: bool) -> Result<()> {
    let e = mlfm_tracker::feature_eval::evaluate_features(seq)?;
    if list {
        // one line per event, in frame order
        let mut lines: Vec<(usize, String)> = e
            .missed
            .iter()
            .map(|(n, f, (x, y))| (*n, format!("frame {n}: missed the {} tip at pixel ({x:.0}, {y:.0})", f.name())))
            .chain(
                e.false_detections.iter().map(|(n, (x, y))| (*n, format!("frame {n}: false tip at pixel ({x}, {y})"))),
            )
            .collect();
        lines.sort_by_key(|l| l.0);
        for (_, line) in lines {
            out!("{line}");
        }
    }
    let rates = e.found_rate_per_finger();
    // a rate or an error over no extended tip is no number: said so, not printed as NaN
    let percent = |r: f64| if r.is_finite() { format!("{:.1} %", 100.0 * r) } else { "none extended".to_string() };
    let mm = |v: f64| if v.is_finite() { format!("{v:.2}") } else { "–".to_string() };
    out!("frames {}; per finger: tip visible, found; visible and extended, found", e.frames);
    for f in Finger::ALL {
        let i = f.index();
        out!(
            "  {:<7} {:5} {:5}   {:5} {:5}  ({})",
            f.name(),
            e.visible[i],
            e.visible_found[i],
            e.extended[i],
            e.extended_found[i],
            percent(rates[i])
        );
    }
    let [mean, median, p95] = e.error_stats();
    out!(
        "{}; 3D error mean {} median {} p95 {} mm; false tips {} ({:.1} per 100 frames) of {} detections; labels right {} of {}; extraction median {:.2} ms",
        if e.found_rate().is_finite() {
            format!("extended tips found {:.1} %", 100.0 * e.found_rate())
        } else {
            "no extended tip in view".to_string()
        },
        mm(mean),
        mm(median),
        mm(p95),
        e.false_tips,
        e.false_per_100_frames(),
        e.detections,
        e.labels_right,
        e.labelled,
        e.ms_median
    );
    out!("{}", e.to_json());
    Ok(())
}

fn eval(seq: &Path, dir: &Path) -> Result<()> {
    let e = evaluate(seq, dir)?;
    out!("frames {} (tracked {})", e.frames, e.tracked);
    for f in Finger::ALL {
        let s = e.per_finger[f.index()];
        out!("  {:<7} fingertip error mean {:6.2} median {:6.2} p95 {:6.2} mm", f.name(), s[0], s[1], s[2]);
    }
    out!("  all     fingertip error mean {:6.2} median {:6.2} p95 {:6.2} mm", e.all[0], e.all[1], e.all[2]);
    out!(
        "E3D {:.2} mm; keys {} of {} detected right, {} true; typed {:?}, truth {:?}",
        e.e3d_mm,
        e.keys.0,
        e.keys.1,
        e.keys.2,
        e.texts.0,
        e.texts.1
    );
    if let Some((text, cer)) = &e.corrected {
        out!("CER {:.3}; word-corrected {text:?}, CER {cer:.3}", e.cer);
    }
    out!("wrote {}", dir.join("success.png").display());
    out!("{}", e.to_json());
    Ok(())
}

/// `mlfm range`: one capture to one depth frame.
fn range(
    capture: &Path,
    rig_path: &Path,
    out: &Path,
    params: &mlfm_ranging::DecodeParams,
    min_confidence: f32,
) -> Result<()> {
    let rig = mlfm_ranging::Rig::read(rig_path)?;
    if capture.is_dir() {
        return range_sequence(capture, &rig, rig_path, out, params, min_confidence);
    }
    let t = Instant::now();
    let depth = decode_capture(capture, &rig, rig_path, params, min_confidence)?;
    mlfm_tracker::sequence::write_depth_png(out, &depth, rig.camera.width, rig.camera.height)?;
    let known = depth.iter().filter(|z| **z > 0).count();
    out!(
        "{}: {known} of {} pixels with depth in {:.0} ms; wrote {}",
        capture.display(),
        depth.len(),
        t.elapsed().as_secs_f64() * 1e3,
        out.display()
    );
    Ok(())
}

/// `mlfm calibrate-colors PLAIN --rig RIG --out RIG2`.
fn calibrate_colors(capture: &Path, rig_path: &Path, out: &Path) -> Result<()> {
    let mut rig = mlfm_ranging::Rig::read(rig_path)?;
    let pixels = read_capture(capture, &rig)?;
    let fit = mlfm_ranging::calibrate_crosstalk(&rig, &pixels, &mlfm_ranging::DecodeParams::default())
        .map_err(|e| anyhow::anyhow!("{}: {e}", capture.display()))?;
    let m = fit.crosstalk;
    out!(
        "{}: {} pixels in {} stripe colours, {} rounds, residual {:.4}",
        capture.display(),
        fit.pixels,
        fit.colors,
        fit.rounds,
        fit.rms
    );
    out!("crosstalk (rows: camera R, G, B; columns: projector R, G, B):");
    for r in 0..3 {
        out!("  {:7.4} {:7.4} {:7.4}", m.col(0)[r], m.col(1)[r], m.col(2)[r]);
    }
    rig.color_crosstalk = Some(m);
    // written whole to a temporary file first: a failed write leaves the old rig intact
    let tmp = out.with_extension("json.tmp");
    std::fs::write(&tmp, rig.to_json() + "\n").with_context(|| format!("{}: cannot write", tmp.display()))?;
    std::fs::rename(&tmp, out).with_context(|| format!("{}: cannot write", out.display()))?;
    out!("wrote {}", out.display());
    Ok(())
}

/// An 8-bit RGB capture of the rig camera's size, as pixels.
fn read_capture(capture: &Path, rig: &mlfm_ranging::Rig) -> Result<Vec<[u8; 3]>> {
    let image = image::open(capture).with_context(|| format!("{}: not a readable image", capture.display()))?;
    let image::DynamicImage::ImageRgb8(rgb) = image else {
        anyhow::bail!("{}: expected an 8-bit RGB image, got {:?}", capture.display(), image.color());
    };
    if (rgb.width() as usize, rgb.height() as usize) != (rig.camera.width, rig.camera.height) {
        anyhow::bail!(
            "{}: image is {}×{}, the rig's camera {}×{}",
            capture.display(),
            rgb.width(),
            rgb.height(),
            rig.camera.width,
            rig.camera.height
        );
    }
    Ok(rgb.pixels().map(|p| p.0).collect())
}

/// One capture decoded to u16 mm on the rig camera's own (distorted) pixels.
fn decode_capture(
    capture: &Path,
    rig: &mlfm_ranging::Rig,
    rig_path: &Path,
    params: &mlfm_ranging::DecodeParams,
    min_confidence: f32,
) -> Result<Vec<u16>> {
    let pixels = read_capture(capture, rig)?;
    let decoded =
        mlfm_ranging::decode(rig, &pixels, params).map_err(|e| anyhow::anyhow!("{}: {e}", rig_path.display()))?;
    Ok(decoded
        .depth
        .iter()
        .zip(&decoded.confidence)
        .map(|(z, c)| if *c >= min_confidence { z.round().clamp(0.0, 65535.0) as u16 } else { 0 })
        .collect())
}

/// `mlfm range SEQ --rig RIG --out OUT`: color/ → OUT/depth/ + OUT/camera.json. A frame that cannot
/// be decoded is reported and skipped; the others are written; the exit status says whether any was.
fn range_sequence(
    seq: &Path,
    rig: &mlfm_ranging::Rig,
    rig_path: &Path,
    out: &Path,
    params: &mlfm_ranging::DecodeParams,
    min_confidence: f32,
) -> Result<()> {
    let color = seq.join("color");
    let entries =
        std::fs::read_dir(&color).with_context(|| format!("{}: cannot list the captures", color.display()))?;
    let mut frames: Vec<(usize, PathBuf)> = entries
        .filter_map(|e| e.ok())
        .filter_map(|e| {
            let name = e.file_name().into_string().ok()?;
            let stem = name.strip_suffix(".png").or_else(|| name.strip_suffix(".jpg"))?;
            (stem.len() == 6 && stem.bytes().all(|b| b.is_ascii_digit()))
                .then(|| Some((stem.parse().ok()?, e.path())))?
        })
        .collect();
    frames.sort();
    if frames.is_empty() {
        anyhow::bail!("{}: no captures (expected color/000000.png, ...)", color.display());
    }
    let depth_dir = out.join("depth");
    std::fs::create_dir_all(&depth_dir).with_context(|| format!("{}: cannot create", depth_dir.display()))?;
    // the sequence's camera: the rig camera as an ideal pinhole (camera.json has no distortion)
    let c = &rig.camera;
    let camera = PinholeCamera::new(c.width, c.height, c.fx, c.fy, c.cx, c.cy)
        .map_err(|e| anyhow::anyhow!("{}: the camera: {e}", rig_path.display()))?;
    let fps = std::fs::read_to_string(seq.join("camera.json"))
        .ok()
        .and_then(|t| serde_json::from_str::<serde_json::Value>(&t).ok())
        .and_then(|v| v.get("fps").and_then(|f| f.as_f64()))
        .filter(|f| f.is_finite() && *f > 0.0)
        .unwrap_or(30.0);
    let ideal = c.distortion == [0.0; 5] && c.skew == 0.0;
    // per ideal pixel, the rig camera's pixel that sees along the same ray
    let source: Option<Vec<Option<usize>>> = (!ideal).then(|| {
        (0..c.width * c.height)
            .map(|i| {
                let (u, v) = ((i % c.width) as f64, (i / c.width) as f64);
                let ray = glam::DVec3::new((u - c.cx) / c.fx, (v - c.cy) / c.fy, 1.0);
                let q = c.project(ray);
                let (x, y) = (q.x.round(), q.y.round());
                (x >= 0.0 && y >= 0.0 && x < c.width as f64 && y < c.height as f64)
                    .then(|| y as usize * c.width + x as usize)
            })
            .collect()
    });
    let t = Instant::now();
    let (mut written, mut skipped) = (0usize, Vec::new());
    for (n, path) in &frames {
        match decode_capture(path, rig, rig_path, params, min_confidence) {
            Ok(depth) => {
                let depth = match &source {
                    Some(source) => source.iter().map(|s| s.map_or(0, |s| depth[s])).collect(),
                    None => depth,
                };
                mlfm_tracker::sequence::write_depth_png(
                    &mlfm_tracker::sequence::depth_path(out, *n),
                    &depth,
                    c.width,
                    c.height,
                )?;
                written += 1;
            }
            Err(e) => {
                // named on stdout as it goes; the one-line error at the end names the first
                out!("skipped: {e:#}");
                skipped.push((*n, format!("{e:#}")));
            }
        }
    }
    let camera_path = out.join("camera.json");
    std::fs::write(&camera_path, mlfm_tracker::sequence::camera_json(&camera, fps))
        .with_context(|| format!("{}: cannot write", camera_path.display()))?;
    // what the tracker and the evaluation read beside the frames
    if out != seq {
        for name in ["keyboard.json", "groundtruth.jsonl", "events.jsonl"] {
            if seq.join(name).exists() {
                std::fs::copy(seq.join(name), out.join(name))
                    .with_context(|| format!("{}: cannot copy", out.join(name).display()))?;
            }
        }
    }
    out!(
        "{}: {written} captures decoded in {:.1} s{}; wrote {}",
        seq.display(),
        t.elapsed().as_secs_f64(),
        if ideal { "" } else { " (resampled to the ideal pinhole camera)" },
        out.display()
    );
    if let Some((_, first)) = skipped.first() {
        anyhow::bail!(
            "{} of {} captures could not be decoded (the others are written), the first: {first}",
            skipped.len(),
            frames.len()
        );
    }
    Ok(())
}
