//! Whole-sequence runs: [`track_sequence`] (what `mlfm track` does) and [`evaluate`] (`mlfm eval`).

use std::path::Path;
use std::time::Instant;

use anyhow::{Context, Result};
use glam::{DVec2, DVec3};
use mlfm_kinematics::{Bone, Finger, HandPose, HandShape, PinholeCamera, Side};
use mlfm_models::{HandModel, SilhouetteParams, visible_silhouette_into};

use crate::keyboard::{DetectorParams, KeyDetector, KeyPress, Keyboard, character_error_rate, knuckles, typed_text};
use crate::plot::{LinePlot, Series};
use crate::sequence::{KeyEvent, Sequence, TrackLine, TrackRecord, read_events, read_groundtruth, read_tracks};
use crate::track::{FrameFit, FrameStatus, Tracker, TrackerParams};
use mlfm_features::{FeatureExtractor, Features};

/// A frame read and its features extracted: depth, features, extraction ms.
type Produced = (Vec<u16>, Features, f64);

/// Options of [`track_sequence`].
#[derive(Debug, Clone)]
pub struct TrackOptions {
    /// Which hand.
    pub side: Side,
    /// Hand length (mm, wrist crease to the middle fingertip) of the tracker's model; `None`:
    /// estimated from the first frames ([`estimate_hand_length`]).
    pub hand_length_mm: Option<f64>,
    /// Hand breadth (mm, across the knuckles) with a given length; `None`: in the default proportion
    /// to it (84 / 189). Without a length it is not used.
    pub hand_breadth_mm: Option<f64>,
    /// A measured hand (every bone length and the palm layout, e.g. from a calibration); when given,
    /// it replaces the length, breadth and their estimate, and its side must be `side`.
    pub hand_shape: Option<HandShape>,
    /// Estimate the metacarpal lengths of index to little from the first frames
    /// ([`estimate_finger_lengths`]) on top of the hand's length; not with a given `hand_shape`.
    pub finger_lengths: bool,
    /// Write an overlay PNG every this many frames (0 = none).
    pub overlay_every: usize,
    /// Tracker settings.
    pub params: TrackerParams,
    /// Key-press detection settings.
    pub detector: DetectorParams,
    /// Threads: 1 reads, extracts and fits in turn; 2 (or more) reads and extracts the next frame on a
    /// second thread while this one fits (the same outputs, about the extraction's share faster).
    pub threads: usize,
    /// Write per-stage milliseconds into tracks.jsonl (`false`: `"ms": {}`, so that two runs on the
    /// same input give byte-identical files).
    pub timings: bool,
    /// Follow a recording that is still being written: after the frames there at the start, wait
    /// for each next frame (depth/NNNNNN.png, written in order) and track it as it comes, until none
    /// has come for this long. A frame the recorder skipped (a later one is there) is skipped as a
    /// missing one; a frame that does not decode yet (half written) is read again until it does, or
    /// until a later frame is there. `None`: the frames there at the start.
    pub follow: Option<std::time::Duration>,
}

impl Default for TrackOptions {
    fn default() -> Self {
        TrackOptions {
            side: Side::Right,
            hand_length_mm: None,
            hand_breadth_mm: None,
            hand_shape: None,
            finger_lengths: true,
            overlay_every: 0,
            params: TrackerParams::default(),
            detector: DetectorParams::default(),
            timings: true,
            threads: 1,
            follow: None,
        }
    }
}

/// What a tracking run did.
#[derive(Debug, Clone, Default)]
pub struct TrackSummary {
    /// Frames read.
    pub frames: usize,
    /// Frames skipped (missing or unreadable), with the reason: the first 1,000 (every skipped frame's
    /// reason is in its tracks.jsonl line).
    pub skipped: Vec<(usize, String)>,
    /// How many frames were skipped.
    pub skipped_frames: usize,
    /// Frames without a hand or lost.
    pub lost: usize,
    /// Re-initialisations after the first.
    pub recoveries: usize,
    /// Mean data-to-model error over fitted frames (mm).
    pub mean_error_mm: f64,
    /// Median milliseconds per frame (features + fit).
    pub median_ms: f64,
    /// Median milliseconds per stage.
    pub stage_median_ms: Vec<(&'static str, f64)>,
    /// The typed text.
    pub text: String,
    /// The typed text with each word corrected (text_corrected.txt, see [`crate::words`]).
    pub corrected_text: String,
    /// Wall-clock seconds.
    pub seconds: f64,
    /// Whether the keyboard was estimated (no keyboard.json).
    pub keyboard_estimated: bool,
    /// The hand length the model was built with (given or estimated, mm).
    pub hand_length_mm: f64,
    /// The hand breadth the model was built with (given, or in the default proportion to the length;
    /// mm).
    pub hand_breadth_mm: f64,
    /// The shape the model was built with (given, or estimated: written to `hand_shape.json`).
    pub hand_shape: Option<HandShape>,
    /// What the metacarpals' estimate found ([`estimate_finger_lengths`]); empty when it did not run.
    pub finger_fits: Vec<BoneFit>,
}

/// The median of a stream of positive durations in fixed memory: counts in logarithmic bins 0.5 %
/// wide from 1 µs to 1,000 s (4,200 bins), so that a run of any length keeps its memory flat. The
/// median is the geometric centre of its bin (within 0.25 %).
#[derive(Debug, Clone)]
struct StreamMedian {
    counts: Vec<u32>,
    n: u64,
}

impl StreamMedian {
    const LOW_MS: f64 = 1e-3;
    const STEP: f64 = 1.005;
    const BINS: usize = 4200;

    fn new() -> StreamMedian {
        StreamMedian { counts: vec![0; Self::BINS], n: 0 }
    }

    fn push(&mut self, ms: f64) {
        if !ms.is_finite() {
            return;
        }
        let bin = ((ms.max(Self::LOW_MS) / Self::LOW_MS).ln() / Self::STEP.ln()).floor();
        let bin = (bin.max(0.0) as usize).min(Self::BINS - 1);
        self.counts[bin] = self.counts[bin].saturating_add(1);
        self.n += 1;
    }

    /// The median (NaN when empty).
    fn median(&self) -> f64 {
        if self.n == 0 {
            return f64::NAN;
        }
        let half = self.n / 2 + 1;
        let mut seen = 0u64;
        for (bin, c) in self.counts.iter().enumerate() {
            seen += *c as u64;
            if seen >= half {
                return Self::LOW_MS * Self::STEP.powf(bin as f64 + 0.5);
            }
        }
        f64::NAN
    }
}

fn median(v: &mut [f64]) -> f64 {
    if v.is_empty() {
        return f64::NAN;
    }
    v.sort_by(|a, b| a.total_cmp(b));
    v[v.len() / 2]
}

/// The default hand (189 × 84 mm) scaled to a hand length.
pub fn hand_shape(side: Side, hand_length_mm: f64) -> Result<HandShape> {
    Ok(HandShape::from_dimensions(side, hand_length_mm, hand_length_mm * 84.0 / 189.0)?)
}

/// Estimates the hand's length from the first frames: models of 0.85–1.15× the default length are
/// each tracked over up to `FRAMES` frames that show a hand, and the length whose fits explain the
/// frames best (least mean [`Tracker::fit_score`]) wins; then refined at ±3.5 % and ±1.75 % around it,
/// and last to the least of the parabola through the best and its two neighbours. Returns the length
/// and every (length, score) tried.
pub fn estimate_hand_length(
    frames: &[Vec<u16>],
    camera: &PinholeCamera,
    options: &TrackOptions,
) -> Result<(f64, Vec<(f64, f64)>)> {
    const FRAMES: usize = 4;
    // each length's score is its own tracker's over the same frames: the lengths of a rung are scored
    // in parallel (rayon), the same numbers as one after another
    let score_of = |length: f64| -> Result<f64> {
        let model = HandModel::new(&hand_shape(options.side, length)?)?;
        let mut tracker = Tracker::new(model, *camera, options.params.clone());
        let (mut total, mut used) = (0.0, 0);
        for depth in frames {
            let Ok(fit) = tracker.track(depth) else { continue };
            let Some(score) = fit.score else { continue };
            total += score;
            used += 1;
            if used == FRAMES {
                break;
            }
        }
        Ok(if used == 0 { f64::INFINITY } else { total / used as f64 })
    };
    let score_all = |lengths: &[f64]| -> Result<Vec<(f64, f64)>> {
        use rayon::prelude::*;
        lengths.par_iter().map(|&l| score_of(l).map(|s| (l, s))).collect()
    };
    let mut tried: Vec<(f64, f64)> = Vec::new();
    let mut best = (189.0, f64::INFINITY);
    let ladder = [0.85, 0.925, 1.0, 1.075, 1.15].map(|factor| 189.0 * factor);
    for (l, s) in score_all(&ladder)? {
        tried.push((l, s));
        if s < best.1 {
            best = (l, s);
        }
    }
    if best.1.is_finite() {
        for step in [0.035, 0.0175] {
            let centre = best.0;
            for (l, s) in score_all(&[centre * (1.0 - step), centre * (1.0 + step)])? {
                tried.push((l, s));
                if s < best.1 {
                    best = (l, s);
                }
            }
        }
        best.0 = parabola_vertex(&tried, best.0);
    } else {
        best.0 = 189.0;
    }
    Ok((best.0, tried))
}

/// The least of the parabola through the tried length `best` and its nearest tried neighbours on
/// either side (lengths and scores), kept between those neighbours; `best` itself where it has no
/// neighbour on a side or the three do not curve upward. The scores come from a handful of frames
/// and the lengths from a fixed ladder: a vertex between the rungs moves smoothly with the scores,
/// where the least of three rungs jumps a whole step on a small change.
fn parabola_vertex(tried: &[(f64, f64)], best: f64) -> f64 {
    let Some(&(_, fb)) = tried.iter().find(|t| t.0 == best) else { return best };
    let below = tried.iter().filter(|t| t.0 < best && t.1.is_finite()).max_by(|a, b| a.0.total_cmp(&b.0));
    let above = tried.iter().filter(|t| t.0 > best && t.1.is_finite()).min_by(|a, b| a.0.total_cmp(&b.0));
    let (Some(&(a, fa)), Some(&(c, fc))) = (below, above) else { return best };
    let b = best;
    // the vertex of the interpolating parabola (divided differences)
    let (d1, d2) = ((fb - fa) / (b - a), (fc - fb) / (c - b));
    let curvature = (d2 - d1) / (c - a);
    if curvature.is_nan() || curvature <= 0.0 || !fb.is_finite() {
        return best;
    }
    let vertex = 0.5 * (a + b) - d1 / (2.0 * curvature);
    vertex.clamp(a, c)
}

/// How many of a sequence's first frames the hand's estimates read.
pub const ESTIMATE_FRAMES: usize = 40;

/// One finger's estimate of [`estimate_finger_lengths`]: the factor on its metacarpal's length and
/// the mean fit scores at 1 − δ, 1 and 1 + δ.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct BoneFit {
    /// The finger.
    pub finger: Finger,
    /// The factor applied to the metacarpal's length.
    pub factor: f64,
    /// Mean [`Tracker::fit_score`] at the three factors tried (mm).
    pub scores: [f64; 3],
}

/// Estimates the metacarpal lengths of index to little from the first frames, on top of `shape`
/// (the hand's length): where the knuckles sit along the palm. The frames are tracked with `shape`,
/// and every third frame with a fit is fitted again by the polygon level from that fit's pose with
/// models whose one finger has its metacarpal δ = 5 % shorter and longer. Each finger's factor is
/// the least of the parabola through the three mean fit scores ([`Tracker::fit_score`]), kept
/// within 1 ± δ (the better end where the three do not curve upward; unlike [`parabola_vertex`],
/// which keeps an end that scores least, the vertex counts wherever it falls in the range). The
/// thumb and the phalanges are left in the published proportions: their scores did not agree with
/// the generator's truth (docs/TRACKER.md, "The knuckles"). Returns the shape and what each finger scored.
pub fn estimate_finger_lengths(
    frames: &[Vec<u16>],
    camera: &PinholeCamera,
    options: &TrackOptions,
    shape: &HandShape,
) -> Result<(HandShape, Vec<BoneFit>)> {
    use rayon::prelude::*;
    const DELTA: f64 = 0.05;
    const EVERY: usize = 3;
    const REFIT_ITERATIONS: usize = 12;
    const MIN_FRAMES: usize = 4;
    let mut tracker = Tracker::new(HandModel::new(shape)?, *camera, options.params.clone());
    let mut kept = Vec::new();
    for (i, depth) in frames.iter().enumerate() {
        let Ok(fit) = tracker.track(depth) else { continue };
        if let (Some(pose), true) = (fit.pose, i % EVERY == 0) {
            kept.push((depth, fit.features, pose));
        }
    }
    if kept.len() < MIN_FRAMES {
        return Ok((*shape, Vec::new()));
    }
    let fingers = [Finger::Index, Finger::Middle, Finger::Ring, Finger::Little];
    let with_metacarpal = |base: &HandShape, finger: Finger, factor: f64| -> Result<HandShape> {
        let mut out = *base;
        let length = out.fingers[finger.index()].lengths_mm[Bone::Metacarpal.index()];
        out.set_bone_length(finger, Bone::Metacarpal, length * factor)?;
        Ok(out)
    };
    let mut candidates = vec![*shape];
    for finger in fingers {
        for factor in [1.0 - DELTA, 1.0 + DELTA] {
            candidates.push(with_metacarpal(shape, finger, factor)?);
        }
    }
    // each candidate's score is its own tracker's over the same frames and starts, in parallel
    let scores: Vec<f64> = candidates
        .par_iter()
        .map(|candidate| -> Result<f64> {
            let mut tracker = Tracker::new(HandModel::new(candidate)?, *camera, options.params.clone());
            let mut total = 0.0;
            for (depth, features, pose) in &kept {
                let (levels, _) = tracker.fit_levels_from(features, depth, pose, [0, 0, REFIT_ITERATIONS]);
                total += tracker.fit_score(&levels[2], features);
            }
            Ok(total / kept.len() as f64)
        })
        .collect::<Result<_>>()?;
    let centre = scores[0];
    let mut out = *shape;
    let mut fits = Vec::new();
    for (i, finger) in fingers.into_iter().enumerate() {
        let (low, high) = (scores[1 + 2 * i], scores[2 + 2 * i]);
        let curvature = low - 2.0 * centre + high;
        let factor = if !(low.is_finite() && centre.is_finite() && high.is_finite()) {
            1.0
        } else if curvature > 0.0 {
            (1.0 + DELTA * (low - high) / (2.0 * curvature)).clamp(1.0 - DELTA, 1.0 + DELTA)
        } else if low < high {
            1.0 - DELTA
        } else {
            1.0 + DELTA
        };
        out = with_metacarpal(&out, finger, factor)?;
        fits.push(BoneFit { finger, factor, scores: [low, centre, high] });
    }
    Ok((out, fits))
}

/// A keyboard placed under the hand's rest position when the sequence has none: on the fitted typing
/// surface, key J under the index fingertip, rows along the hand's breadth (toward the little finger
/// for a right hand), the typist behind the wrist.
pub fn estimate_keyboard(
    model: &HandModel,
    pose: &HandPose,
    plane_normal: DVec3,
    plane_offset: f64,
) -> Option<Keyboard> {
    let frames = model.kinematics.forward(pose);
    let up = plane_normal.normalize();
    let onto = |p: DVec3| p - up * (up.dot(p) - plane_offset);
    let flat = |v: DVec3| (v - up * v.dot(up)).normalize_or_zero();
    let r = frames.camera_from_wrist.matrix3;
    let forward = flat(r.x_axis);
    let side = if model.kinematics.shape().side == Side::Right { 1.0 } else { -1.0 };
    let row = flat(r.y_axis * side);
    let col = -forward;
    let pitch = 19.05;
    let j = onto(frames.fingertip(Finger::Index));
    Keyboard::new(pitch, j - (row * 6.25 + col * 1.0) * pitch, row, col).ok()
}

/// A JSON-lines output written line by line: each frame's lines are complete on disk when the next
/// frame starts, so a run that stops (an error, a kill) leaves whole lines behind.
struct LineFile {
    path: std::path::PathBuf,
    writer: std::io::BufWriter<std::fs::File>,
}

impl LineFile {
    fn create(path: std::path::PathBuf) -> Result<LineFile> {
        let file = std::fs::File::create(&path).with_context(|| format!("{}: cannot create", path.display()))?;
        Ok(LineFile { path, writer: std::io::BufWriter::new(file) })
    }

    fn push(&mut self, line: &str) -> Result<()> {
        use std::io::Write;
        writeln!(self.writer, "{line}")
            .and_then(|_| self.writer.flush())
            .with_context(|| format!("{}: cannot write", self.path.display()))
    }
}

/// Writes `text` to `path` through a temporary file and a rename, so that the file is always whole.
fn write_whole(path: &Path, text: &str) -> Result<()> {
    let tmp = path.with_extension("tmp");
    std::fs::write(&tmp, text).with_context(|| format!("{}: cannot write", tmp.display()))?;
    std::fs::rename(&tmp, path).with_context(|| format!("{}: cannot write", path.display()))
}

/// Opens the sequence; following a recording, waits (up to the patience) for its first frame.
fn open_followed(dir: &Path, follow: Option<std::time::Duration>) -> Result<Sequence> {
    let Some(patience) = follow else { return Sequence::open(dir) };
    let started = Instant::now();
    while started.elapsed() < patience && !crate::sequence::frame_numbers(dir).is_ok_and(|f| !f.is_empty()) {
        std::thread::sleep(FrameFeed::LIST);
    }
    Sequence::open(dir)
}

/// Where the frame numbers come from: the frames in depth/ at the start, or with
/// [`TrackOptions::follow`] every next one a recorder writes, until none has come for a while.
#[derive(Debug, Clone)]
struct FrameFeed {
    dir: std::path::PathBuf,
    /// The last frame number known to be there (or skipped by the recorder).
    last: usize,
    follow: Option<std::time::Duration>,
    /// When the last new frame was seen.
    seen: Instant,
}

impl FrameFeed {
    /// How often a follow run looks for frame `n` on disk, and lists the folder for later ones.
    const POLL: std::time::Duration = std::time::Duration::from_millis(2);
    const LIST: std::time::Duration = std::time::Duration::from_millis(100);
    /// How many frame numbers past a missing one are looked at for a recorder that dropped it.
    const AHEAD: usize = 64;
    /// How often a run waiting for a frame lists the whole folder (a recorder that dropped more).
    const LIST_ALL: std::time::Duration = std::time::Duration::from_secs(1);

    fn new(dir: &Path, last: usize, follow: Option<std::time::Duration>) -> FrameFeed {
        FrameFeed { dir: dir.to_path_buf(), last, follow, seen: Instant::now() }
    }

    /// Whether a frame numbered above `n` is in depth/: one of the next [`FrameFeed::AHEAD`] (a look
    /// at each), or with `list`, any (the folder listed, which grows with the recording).
    fn later_than(&self, n: usize, list: bool) -> bool {
        (1..=Self::AHEAD).any(|k| crate::sequence::depth_path(&self.dir, n + k).exists())
            || (list && crate::sequence::frame_numbers(&self.dir).is_ok_and(|f| f.last().is_some_and(|l| *l > n)))
    }

    /// Whether frame `n` (the one after the last) is to be tracked: it is there, or the recorder
    /// skipped it (a later one is there). `false`: the end of the run.
    fn wait(&mut self, n: usize) -> bool {
        if n <= self.last {
            return true;
        }
        let Some(patience) = self.follow else { return false };
        let path = crate::sequence::depth_path(&self.dir, n);
        let (mut looked, mut listed): (Option<Instant>, Option<Instant>) = (None, None);
        loop {
            let look = looked.is_none_or(|t| t.elapsed() >= Self::LIST);
            let list = listed.is_none_or(|t| t.elapsed() >= Self::LIST_ALL);
            if path.exists() || (look && self.later_than(n, list)) {
                self.last = n;
                self.seen = Instant::now();
                return true;
            }
            if look {
                looked = Some(Instant::now());
            }
            if look && list {
                listed = Some(Instant::now());
            }
            if self.seen.elapsed() >= patience {
                return false;
            }
            std::thread::sleep(Self::POLL);
        }
    }

    /// Reads frame `n`; following a recording, a frame that does not decode is read again until it
    /// does, until a later frame is there (the recorder has moved on: it stays unreadable), or until
    /// it has not decoded for the patience.
    fn read(&self, seq: &Sequence, n: usize) -> Result<Vec<u16>> {
        let began = Instant::now();
        loop {
            let error = match seq.read_depth(n) {
                Ok(depth) => return Ok(depth),
                Err(e) => e,
            };
            if self.follow.is_none_or(|p| began.elapsed() >= p) {
                return Err(error);
            }
            if self.later_than(n, true) {
                // the recorder has moved on: a read after that is the frame's last word
                return seq.read_depth(n);
            }
            std::thread::sleep(Self::LIST);
        }
    }
}

/// Tracks a sequence folder into `out` (created): tracks.jsonl, events.jsonl, text.txt and overlays.
/// Frames that are missing or unreadable are skipped and reported. Every output is written as the
/// frames go (tracks.jsonl and events.jsonl line by line, text.txt whole after each key press), so
/// what was done is on disk even when a later frame fails or the run is stopped; memory stays flat
/// over any length of sequence. `progress(done, total, fps)` after each frame.
pub fn track_sequence(
    seq_dir: &Path,
    out: &Path,
    options: &TrackOptions,
    mut progress: impl FnMut(usize, usize, f64),
) -> Result<TrackSummary> {
    let mut seq = open_followed(seq_dir, options.follow)?;
    std::fs::create_dir_all(out).with_context(|| format!("{}: cannot create the output folder", out.display()))?;
    if let Some(shape) = &options.hand_shape {
        shape.validate()?;
        anyhow::ensure!(
            shape.side == options.side,
            "the hand shape is a {} hand, the tracking is asked for a {} one",
            shape.side.name(),
            options.side.name()
        );
    }
    let mut feed = FrameFeed::new(seq_dir, seq.frames.last().copied().unwrap_or(0), options.follow);
    let estimates = options.hand_shape.is_none() && (options.hand_length_mm.is_none() || options.finger_lengths);
    if options.follow.is_some() && estimates {
        // the estimates look at the first frames: a run started with the recording waits for them
        let wanted = seq.frames[0] + ESTIMATE_FRAMES - 1;
        for n in feed.last + 1..=wanted {
            if !feed.wait(n) {
                break;
            }
        }
        seq.frames = crate::sequence::frame_numbers(seq_dir)?;
    }
    // the first frames, read once for the estimates
    let first_frames = || -> Vec<Vec<u16>> {
        seq.frames.iter().take(ESTIMATE_FRAMES).filter_map(|n| seq.read_depth(*n).ok()).collect()
    };
    let mut frames: Option<Vec<Vec<u16>>> = None;
    let hand_length_mm = match (options.hand_length_mm, &options.hand_shape) {
        (_, Some(shape)) => shape.hand_length_mm,
        (Some(l), None) => l,
        (None, None) => estimate_hand_length(frames.get_or_insert_with(first_frames), &seq.camera, options)?.0,
    };
    let mut shape = match (options.hand_length_mm, options.hand_breadth_mm, &options.hand_shape) {
        (_, _, Some(shape)) => *shape,
        (Some(length), Some(breadth), None) => HandShape::from_dimensions(options.side, length, breadth)?,
        _ => hand_shape(options.side, hand_length_mm)?,
    };
    let mut finger_fits = Vec::new();
    if options.finger_lengths && options.hand_shape.is_none() {
        (shape, finger_fits) =
            estimate_finger_lengths(frames.get_or_insert_with(first_frames), &seq.camera, options, &shape)?;
    }
    drop(frames);
    write_whole(
        &out.join("hand_shape.json"),
        &(serde_json::to_string_pretty(&shape).context("the hand shape")? + "\n"),
    )?;
    let hand_breadth_mm = shape.hand_breadth_mm;
    let model = HandModel::new(&shape)?;
    let mut tracker = Tracker::new(model, seq.camera, options.params.clone());
    let last = *seq.frames.last().unwrap_or(&0);
    feed.last = feed.last.max(last);
    let mut summary = TrackSummary { keyboard_estimated: seq.keyboard.is_none(), ..TrackSummary::default() };
    let mut detector = seq.keyboard.map(|k| KeyDetector::new(k, options.detector.clone()));
    let mut tracks = LineFile::create(out.join("tracks.jsonl"))?;
    let mut events = LineFile::create(out.join("events.jsonl"))?;
    write_whole(&out.join("text.txt"), "\n")?;
    let mut presses: Vec<KeyPress> = Vec::new();
    // the poses of the last frames: a press is reported up to a few frames after its own
    let mut recent: std::collections::VecDeque<(usize, HandPose)> = std::collections::VecDeque::new();
    let mut views = 0usize;
    // running figures for the summary, in fixed memory
    let (mut error_sum, mut error_count) = (0.0, 0usize);
    let mut stages: Vec<StreamMedian> = vec![StreamMedian::new(); 5];
    let start = Instant::now();
    let mut initialised = 0usize;
    let hand = if options.side == Side::Right { "right" } else { "left" };
    // writes the new presses: events.jsonl lines, text.txt, and (with overlays) a Fig. 10 view of the
    // first ten
    let mut emit = |new: Vec<KeyPress>,
                    presses: &mut Vec<KeyPress>,
                    recent: &std::collections::VecDeque<(usize, HandPose)>,
                    detector: &KeyDetector,
                    model: &HandModel|
     -> Result<()> {
        if new.is_empty() {
            return Ok(());
        }
        for p in &new {
            let event = KeyEvent {
                frame: p.frame,
                t: p.frame as f64 / seq.fps,
                key: p.key,
                finger: p.finger,
                hand: hand.into(),
            };
            events.push(&event.to_json())?;
            if options.overlay_every > 0
                && views < 10
                && let Some((_, pose)) = recent.iter().find(|(f, _)| *f == p.frame)
            {
                let path = out.join(format!("keyboard_{:06}.png", p.frame));
                draw_keyboard_view(model, pose, detector.keyboard(), Some(p.key), 640, 400)?
                    .save(&path)
                    .with_context(|| format!("{}: cannot write", path.display()))?;
                views += 1;
            }
        }
        presses.extend(new);
        write_whole(&out.join("text.txt"), &format!("{}\n", typed_text(presses)))
    };
    // reading and feature extraction (the producer) run one frame ahead of the fit on another thread
    // when `options.threads` > 1; the producer sees the frames in order either way, so the outputs
    // are the same
    let mut extractor = FeatureExtractor::new(tracker.feature_params().clone());
    let camera = seq.camera;
    let seq_ref = &seq;
    let feed_ref = &feed;
    let produce = move |n: usize, extractor: &mut FeatureExtractor| -> Result<Produced, String> {
        let depth = feed_ref.read(seq_ref, n).map_err(|e| format!("{e:#}"))?;
        let t = Instant::now();
        let features =
            extractor.extract(&depth, &camera).map_err(|e| format!("{}: {e}", seq_ref.depth_path(n).display()))?;
        Ok((depth, features, t.elapsed().as_secs_f64() * 1e3))
    };
    let mut last_skip = String::new();
    let mut consume = |n: usize, produced: Result<Produced, String>| -> Result<()> {
        let fit = match produced {
            Ok((depth, features, ms_features)) => Some((tracker.track_features(&depth, features, ms_features), depth)),
            Err(why) => {
                summary.skipped_frames += 1;
                if summary.skipped.len() < 1000 {
                    summary.skipped.push((n, why.clone()));
                }
                last_skip = why;
                None
            }
        };
        let Some((fit, depth)) = fit else {
            if let Some(d) = detector.as_mut() {
                let new = d.push(n, None);
                emit(new, &mut presses, &recent, d, tracker.model())?;
            }
            let record = TrackRecord {
                frame: n,
                fingertips: None,
                pose: None,
                error_mm: None,
                ms: Vec::new(),
                status: format!("skipped: {last_skip}"),
            };
            tracks.push(&record.to_json())?;
            return Ok(());
        };
        summary.frames += 1;
        match fit.status {
            FrameStatus::Lost | FrameStatus::NoHand => summary.lost += 1,
            FrameStatus::Initialised | FrameStatus::Recovered => initialised += 1,
            FrameStatus::Tracked => {}
        }
        if let Some(e) = fit.error_mm.filter(|_| fit.status != FrameStatus::Lost) {
            error_sum += e;
            error_count += 1;
        }
        for (k, (_, v)) in fit.ms.iter().enumerate() {
            stages[k].push(*v);
        }
        let usable = fit.status != FrameStatus::Lost && fit.status != FrameStatus::NoHand;
        if detector.is_none()
            && usable
            && let (Some(pose), Some(plane)) = (fit.pose, fit.features.plane)
            && let Some(k) = estimate_keyboard(tracker.model(), &pose, plane.normal, plane.offset)
        {
            write_whole(&out.join("keyboard.json"), &(k.to_json() + "\n"))?;
            detector = Some(KeyDetector::new(k, options.detector.clone()));
        }
        if let Some(pose) = fit.pose.filter(|_| usable) {
            recent.push_back((n, pose));
            if recent.len() > 16 {
                recent.pop_front();
            }
        }
        if let Some(d) = detector.as_mut() {
            let knuckles = fit.pose.filter(|_| usable).map(|p| knuckles(&tracker.model().kinematics.forward(&p)));
            let new = d.push_with_knuckles(n, fit.fingertips.as_ref().filter(|_| usable), knuckles.as_ref());
            emit(new, &mut presses, &recent, d, tracker.model())?;
        }
        if options.overlay_every > 0 && n.is_multiple_of(options.overlay_every) {
            let path = out.join(format!("overlay_{n:06}.png"));
            draw_overlay(&depth, tracker.camera(), tracker.model(), &fit)
                .save(&path)
                .with_context(|| format!("{}: cannot write", path.display()))?;
        }
        let record = TrackRecord {
            frame: n,
            fingertips: fit.fingertips.filter(|_| usable),
            pose: fit.pose.filter(|_| usable).map(|p| p.0),
            error_mm: fit.error_mm,
            ms: if options.timings { fit.ms.to_vec() } else { Vec::new() },
            status: fit.status.name().to_string(),
        };
        tracks.push(&record.to_json())?;
        progress(n + 1, (n + 1).max(last + 1), summary.frames as f64 / start.elapsed().as_secs_f64().max(1e-9));
        Ok(())
    };
    if options.threads > 1 {
        std::thread::scope(|scope| -> Result<()> {
            let (tx, rx) = std::sync::mpsc::sync_channel(2);
            let mut feed = feed.clone();
            scope.spawn(move || {
                let mut n = 0;
                while feed.wait(n) {
                    if tx.send((n, produce(n, &mut extractor))).is_err() {
                        break;
                    }
                    n += 1;
                }
            });
            for (n, produced) in rx {
                consume(n, produced)?;
            }
            Ok(())
        })?;
    } else {
        let mut feed = feed.clone();
        let mut n = 0;
        while feed.wait(n) {
            let produced = produce(n, &mut extractor);
            consume(n, produced)?;
            n += 1;
        }
    }
    if let Some(d) = detector.as_mut() {
        let new = d.finish();
        emit(new, &mut presses, &recent, d, tracker.model())?;
    }
    summary.recoveries = initialised.saturating_sub(1);
    summary.hand_length_mm = hand_length_mm;
    summary.hand_breadth_mm = hand_breadth_mm;
    summary.hand_shape = Some(shape);
    summary.finger_fits = finger_fits;
    summary.mean_error_mm = error_sum / error_count.max(1) as f64;
    summary.median_ms = stages[4].median();
    summary.stage_median_ms = ["features", "skeletal", "ellipsoid", "polygon", "total"]
        .iter()
        .zip(stages.iter())
        .map(|(name, v)| (*name, v.median()))
        .collect();
    summary.text = typed_text(&presses);
    // whole-word correction once the text is complete (crate::words): text.txt stays the raw text
    summary.corrected_text = crate::words::WordModel::english().correct_text(&summary.text);
    write_whole(&out.join("text_corrected.txt"), &format!("{}\n", summary.corrected_text))?;
    summary.seconds = start.elapsed().as_secs_f64();
    Ok(summary)
}

/// The fitted model over the depth image (Fig. 9 analog): depth in grey, the model's visible ellipsoid
/// outline green, its skeleton yellow, its fingertips red, the measured fingertips boxed cyan.
pub fn draw_overlay(depth: &[u16], camera: &PinholeCamera, model: &HandModel, fit: &FrameFit) -> image::RgbImage {
    let (w, h) = (camera.width, camera.height);
    let mut img = image::RgbImage::from_fn(w as u32, h as u32, |x, y| {
        let z = depth.get(y as usize * w + x as usize).copied().unwrap_or(0) as f64;
        let g = if z > 0.0 { (255.0 * (1.0 - (z - 350.0) / 350.0)).clamp(20.0, 230.0) as u8 } else { 0 };
        image::Rgb([g / 2, g / 2, g / 2])
    });
    let put = |img: &mut image::RgbImage, x: f64, y: f64, c: [u8; 3]| {
        let (x, y) = (x.round() as i64, y.round() as i64);
        if x >= 0 && y >= 0 && (x as usize) < w && (y as usize) < h {
            img.put_pixel(x as u32, y as u32, image::Rgb(c));
        }
    };
    for t in &fit.features.fingertips {
        for d in -5i64..=5 {
            for (dx, dy) in [(d, -5), (d, 5), (-5, d), (5, d)] {
                put(&mut img, (t.pixel.0 as i64 + dx) as f64, (t.pixel.1 as i64 + dy) as f64, [40, 230, 230]);
            }
        }
        // past an unmeasured rim, a line to where the outline ends (Fingertip::outline_end)
        let (a, b) = (DVec2::new(t.pixel.0 as f64, t.pixel.1 as f64), DVec2::new(t.outline_end.0, t.outline_end.1));
        let steps = a.distance(b).ceil() as usize;
        for s in 1..=steps {
            let q = a.lerp(b, s as f64 / steps as f64);
            put(&mut img, q.x, q.y, [40, 230, 230]);
        }
    }
    let Some(pose) = fit.pose else { return img };
    let frames = model.kinematics.forward(&pose);
    let ellipsoids = model.ellipsoids.pose(&frames);
    let mut outline = Vec::new();
    visible_silhouette_into(
        &ellipsoids,
        camera,
        &SilhouetteParams { samples_per_ellipsoid: 64, ..Default::default() },
        &mut outline,
    );
    for p in &outline {
        put(&mut img, p.pixel.x, p.pixel.y, [60, 230, 60]);
    }
    let joints = frames.named_joints();
    let wrist = frames.camera_from_wrist.translation;
    for f in Finger::ALL {
        let mut chain: Vec<DVec3> = vec![wrist];
        chain.extend(joints.iter().filter(|(name, _)| name.starts_with(f.name())).map(|(_, p)| *p));
        chain.push(frames.fingertip(f));
        for pair in chain.windows(2) {
            let (a, b) = (camera.project(pair[0]), camera.project(pair[1]));
            let steps = a.distance(b).ceil().max(1.0) as usize;
            for s in 0..=steps {
                let q = a.lerp(b, s as f64 / steps as f64);
                put(&mut img, q.x, q.y, [240, 220, 40]);
            }
        }
        let t = camera.project(frames.fingertip(f));
        for dy in -2..=2 {
            for dx in -2..=2 {
                put(&mut img, t.x + dx as f64, t.y + dy as f64, [255, 40, 40]);
            }
        }
    }
    img
}

/// The evaluation's figures.
#[derive(Debug, Clone, Default)]
pub struct Evaluation {
    /// Frames with ground truth.
    pub frames: usize,
    /// Frames where the tracker gave fingertips.
    pub tracked: usize,
    /// Per finger (thumb..little): mean, median, p95 fingertip error (mm) over tracked in-view frames.
    pub per_finger: [[f64; 3]; 5],
    /// Over all fingers: mean, median, p95.
    pub all: [f64; 3],
    /// Fraction of the in-view frames (untracked ones fail) with max fingertip error below τ, τ = 0..50.
    pub success: Vec<(f64, f64)>,
    /// Mean data-to-model distance reported by the tracker (mm).
    pub e3d_mm: f64,
    /// Key presses: true positives, detected, true.
    pub keys: (usize, usize, usize),
    /// Precision, recall, F1.
    pub prf: (f64, f64, f64),
    /// Character error rate of the typed text against the true text.
    pub cer: f64,
    /// The typed and the true text.
    pub texts: (String, String),
    /// text_corrected.txt and its character error rate, when the output has one.
    pub corrected: Option<(String, f64)>,
    /// Median ms per frame (from tracks.jsonl).
    pub ms_per_frame: f64,
    /// Frames whose whole hand (five fingertips and the wrist) projects inside the image; the
    /// fingertip figures and the success curve are over these.
    pub in_view: usize,
    /// Frames where nothing of the hand is in view.
    pub absent: usize,
    /// Frames where nothing of the hand is in view but the tracker reported fingertips.
    pub phantom_frames: usize,
    /// Per acquisition (the first frame in view, and each return into view after frames out of it):
    /// frames until the tracker's mean fingertip error is below 15 mm (`None`: never, in that stretch).
    pub acquisitions: Vec<Option<usize>>,
    /// Key precision over the detected presses in frames with the whole hand in view.
    pub precision_in_view: f64,
}

fn stats(v: &mut [f64]) -> [f64; 3] {
    if v.is_empty() {
        return [f64::NAN; 3];
    }
    v.sort_by(|a, b| a.total_cmp(b));
    let mean = v.iter().sum::<f64>() / v.len() as f64;
    let p95 = v[((v.len() as f64 * 0.95).ceil() as usize).clamp(1, v.len()) - 1];
    [mean, v[v.len() / 2], p95]
}

/// A detected press matches a true one with the same key within this many frames.
pub const MATCH_FRAMES: usize = 3;

/// Evaluates the tracker's output folder against a sequence's ground truth; writes success.png there.
pub fn evaluate(seq_dir: &Path, out: &Path) -> Result<Evaluation> {
    let camera = mlfm_features::read_camera_json(&seq_dir.join("camera.json"))?;
    let truth = read_groundtruth(&seq_dir.join("groundtruth.jsonl"))?;
    // how much of the hand the camera sees, per ground-truth frame: 6 = all five tips and the wrist
    let inside = |p: &DVec3| {
        let q = camera.project(*p);
        p.z > 0.0 && q.x >= 0.0 && q.y >= 0.0 && q.x < camera.width as f64 && q.y < camera.height as f64
    };
    let seen = |gt: &crate::sequence::GroundTruthFrame| {
        let wrist = gt.joints.iter().find(|(k, _)| k == "wrist").map(|(_, p)| *p);
        let tips = gt.fingertips.iter().filter(|p| inside(p)).count();
        let total = 5 + usize::from(wrist.is_some());
        (tips + usize::from(wrist.is_some_and(|w| inside(&w))), total)
    };
    let view: std::collections::HashMap<usize, (usize, usize)> = truth.iter().map(|gt| (gt.frame, seen(gt))).collect();
    let in_view = |frame: usize| view.get(&frame).is_some_and(|(n, total)| n == total);
    let tracks = read_tracks(&out.join("tracks.jsonl"))?;
    let true_events =
        if seq_dir.join("events.jsonl").exists() { read_events(&seq_dir.join("events.jsonl"))? } else { Vec::new() };
    let events = read_events(&out.join("events.jsonl"))?;
    let by_frame: std::collections::HashMap<usize, &TrackLine> = tracks.iter().map(|t| (t.frame, t)).collect();
    let mut per_finger: [Vec<f64>; 5] = Default::default();
    let mut max_errors = Vec::new();
    let mut e3d = Vec::new();
    let mut ms = Vec::new();
    let mut tracked = 0;
    let (mut n_in_view, mut absent, mut phantom) = (0, 0, 0);
    let mut acquisitions: Vec<Option<usize>> = Vec::new();
    // the acquisition being timed: (its first frame, whether it has succeeded)
    let mut acquiring: Option<(usize, bool)> = None;
    for gt in &truth {
        let track = by_frame.get(&gt.frame);
        let tips = track.and_then(|t| t.fingertips);
        let (n, _) = view[&gt.frame];
        if n == 0 {
            absent += 1;
            phantom += usize::from(tips.is_some());
        }
        if !in_view(gt.frame) {
            if let Some((_, false)) = acquiring {
                acquisitions.push(None);
            }
            acquiring = None;
            continue;
        }
        n_in_view += 1;
        let mean_error = tips.map(|t| (0..5).map(|f| t[f].distance(gt.fingertips[f])).sum::<f64>() / 5.0);
        let state = acquiring.get_or_insert((gt.frame, false));
        if !state.1 && mean_error.is_some_and(|e| e < 15.0) {
            acquisitions.push(Some(gt.frame - state.0));
            state.1 = true;
        }
        if let Some(t) = track {
            if let Some(e) = t.error_mm {
                e3d.push(e);
            }
            ms.push(t.ms_total);
        }
        match tips {
            Some(tips) => {
                tracked += 1;
                let mut worst: f64 = 0.0;
                for f in 0..5 {
                    let e = tips[f].distance(gt.fingertips[f]);
                    per_finger[f].push(e);
                    worst = worst.max(e);
                }
                max_errors.push(worst);
            }
            None => max_errors.push(f64::INFINITY),
        }
    }
    if let Some((_, false)) = acquiring {
        acquisitions.push(None);
    }
    let mut all: Vec<f64> = per_finger.iter().flatten().copied().collect();
    let mut eval = Evaluation {
        frames: truth.len(),
        tracked,
        in_view: n_in_view,
        absent,
        phantom_frames: phantom,
        acquisitions,
        ..Evaluation::default()
    };
    for (out, errors) in eval.per_finger.iter_mut().zip(per_finger.iter_mut()) {
        *out = stats(errors);
    }
    eval.all = stats(&mut all);
    eval.success = (0..=50)
        .map(|tau| {
            let tau = tau as f64;
            (tau, max_errors.iter().filter(|e| **e < tau).count() as f64 / max_errors.len().max(1) as f64)
        })
        .collect();
    eval.e3d_mm = e3d.iter().sum::<f64>() / e3d.len().max(1) as f64;
    eval.ms_per_frame = median(&mut ms);
    // key presses: greedy matching in time order
    let mut used = vec![false; true_events.len()];
    let mut tp = 0;
    let (mut tp_in_view, mut detected_in_view) = (0, 0);
    for e in &events {
        let visible = in_view(e.frame);
        detected_in_view += usize::from(visible);
        if let Some(j) = (0..true_events.len())
            .filter(|j| {
                !used[*j] && true_events[*j].key == e.key && true_events[*j].frame.abs_diff(e.frame) <= MATCH_FRAMES
            })
            .min_by_key(|j| true_events[*j].frame.abs_diff(e.frame))
        {
            used[j] = true;
            tp += 1;
            tp_in_view += usize::from(visible);
        }
    }
    eval.precision_in_view = if detected_in_view == 0 { 1.0 } else { tp_in_view as f64 / detected_in_view as f64 };
    eval.keys = (tp, events.len(), true_events.len());
    let precision = if events.is_empty() {
        if true_events.is_empty() { 1.0 } else { 0.0 }
    } else {
        tp as f64 / events.len() as f64
    };
    let recall = if true_events.is_empty() { 1.0 } else { tp as f64 / true_events.len() as f64 };
    let f1 = if precision + recall > 0.0 { 2.0 * precision * recall / (precision + recall) } else { 0.0 };
    eval.prf = (precision, recall, f1);
    let typed: String = events.iter().map(|e| e.key).collect();
    let truth_text: String = true_events.iter().map(|e| e.key).collect();
    eval.cer = character_error_rate(&typed, &truth_text);
    let corrected_path = out.join("text_corrected.txt");
    if corrected_path.exists() {
        let text = std::fs::read_to_string(&corrected_path)
            .with_context(|| format!("{}: cannot read", corrected_path.display()))?;
        let text = text.trim_end_matches('\n').to_string();
        let cer = character_error_rate(&text, &truth_text);
        eval.corrected = Some((text, cer));
    }
    eval.texts = (typed, truth_text);
    let plot = LinePlot {
        x_range: (0.0, 50.0),
        y_range: (0.0, 1.0),
        x_ticks: vec![0.0, 10.0, 20.0, 30.0, 40.0, 50.0],
        y_ticks: vec![0.0, 0.2, 0.4, 0.6, 0.8, 1.0],
        series: vec![Series { points: eval.success.clone(), color: [200, 40, 40], name: String::new() }],
        x_label: "tau: largest fingertip error, mm".into(),
        y_label: "fraction of frames under tau".into(),
    };
    let path = out.join("success.png");
    plot.render(640, 400).save(&path).with_context(|| format!("{}: cannot write", path.display()))?;
    Ok(eval)
}

impl Evaluation {
    /// The slowest acquisition (frames), `None` when one never succeeded or there was none.
    pub fn reacquisition_max(&self) -> Option<usize> {
        self.acquisitions.iter().try_fold(0usize, |m, a| a.map(|a| m.max(a)))
    }

    /// The fraction of in-view frames whose worst fingertip is below `tau` mm (a τ of the success
    /// curve: 0..50 in whole millimetres; NaN for any other).
    pub fn success_at(&self, tau: f64) -> f64 {
        self.success.iter().find(|s| s.0 == tau).map_or(f64::NAN, |s| s.1)
    }

    /// The one-line JSON summary.
    pub fn to_json(&self) -> serde_json::Value {
        let r = |x: f64| {
            if x.is_finite() { serde_json::json!((x * 1000.0).round() / 1000.0) } else { serde_json::Value::Null }
        };
        let fingers: serde_json::Map<String, serde_json::Value> = Finger::ALL
            .iter()
            .map(|f| {
                let s = self.per_finger[f.index()];
                (f.name().to_string(), serde_json::json!({"mean": r(s[0]), "median": r(s[1]), "p95": r(s[2])}))
            })
            .collect();
        serde_json::json!({
            "frames": self.frames,
            "tracked": self.tracked,
            "fingertip_mean_mm": r(self.all[0]),
            "fingertip_median_mm": r(self.all[1]),
            "fingertip_p95_mm": r(self.all[2]),
            "per_finger": fingers,
            "success_15mm": r(self.success_at(15.0)),
            "e3d_mm": r(self.e3d_mm),
            "key_precision": r(self.prf.0),
            "key_recall": r(self.prf.1),
            "key_f1": r(self.prf.2),
            "cer": r(self.cer),
            "cer_corrected": self.corrected.as_ref().map_or(serde_json::Value::Null, |c| r(c.1)),
            "typed": self.texts.0,
            "truth": self.texts.1,
            "ms_per_frame": r(self.ms_per_frame),
            "in_view": self.in_view,
            "absent": self.absent,
            "phantom_frames": self.phantom_frames,
            "acquisition_frames": self.acquisitions,
            "reacquisition_max_frames": self.reacquisition_max().map_or(serde_json::Value::Null, |m| m.into()),
            "key_precision_in_view": r(self.precision_in_view),
        })
    }
}

/// The Fig. 10 analog: the fitted hand over the virtual keyboard seen from behind and above the typist's
/// hand (a virtual camera, not the sensor's), keys drawn on the typing surface, `pressed` highlighted.
pub fn draw_keyboard_view(
    model: &HandModel,
    pose: &HandPose,
    keyboard: &Keyboard,
    pressed: Option<char>,
    width: usize,
    height: usize,
) -> Result<image::RgbImage> {
    use mlfm_models::{Plane, Scene, SkinnedMesh, render};
    let up = keyboard.normal();
    let frames = model.kinematics.forward(pose);
    // look at the middle between the keyboard's centre and the index fingertip, from the typist's side
    let centre = (keyboard.origin
        + (keyboard.row_dir * 4.75 + keyboard.col_dir * 1.0) * keyboard.pitch_mm
        + frames.fingertip(Finger::Index))
        * 0.5;
    let eye = centre + up * 230.0 + keyboard.col_dir * 190.0;
    let z = (centre - eye).normalize();
    let x = (keyboard.row_dir - z * keyboard.row_dir.dot(z)).normalize();
    let y = z.cross(x);
    let view = |p: DVec3| {
        let d = p - eye;
        DVec3::new(d.dot(x), d.dot(y), d.dot(z))
    };
    let skinned = model.skin.skin(&frames);
    let moved = SkinnedMesh { vertices: skinned.vertices.iter().map(|v| view(*v)).collect(), transforms: Vec::new() };
    let normal = DVec3::new(up.dot(x), up.dot(y), up.dot(z));
    let scene =
        Scene::default().with_skin(&model.skin, &moved)?.with_plane(Plane::through(view(keyboard.origin), normal));
    let f = 1.1 * width as f64;
    let camera = PinholeCamera::new(width, height, f, f, 0.5 * width as f64, 0.5 * height as f64)?;
    let r = render(&scene, &camera, true);
    let img = image::RgbImage::from_fn(width as u32, height as u32, |u, v| {
        let i = v as usize * width + u as usize;
        let d = r.depth[i] as f64;
        if d <= 0.0 {
            return image::Rgb([235, 235, 240]);
        }
        let p_view = camera.unproject(u as f64, v as f64, d);
        let p = eye + x * p_view.x + y * p_view.y + z * p_view.z;
        if r.labels[i] >= mlfm_models::PLANE_LABEL {
            let e = p - keyboard.origin;
            let (ku, kv) = (e.dot(keyboard.row_dir) / keyboard.pitch_mm, e.dot(keyboard.col_dir) / keyboard.pitch_mm);
            return match keyboard.key_at(p) {
                Some(k) => {
                    let cell = crate::keyboard::key_cells().into_iter().find(|c| c.key == k);
                    let edge = cell.is_some_and(|c| (ku - c.u).abs() > 0.5 * c.width - 0.06 || (kv - c.v).abs() > 0.44);
                    if edge {
                        image::Rgb([90, 90, 100])
                    } else if Some(k) == pressed {
                        image::Rgb([230, 70, 60])
                    } else {
                        image::Rgb([200, 200, 210])
                    }
                }
                None => image::Rgb([150, 150, 160]),
            };
        }
        // the hand: shaded by its depth's slope (a cheap normal)
        let at =
            |uu: u32, vv: u32| r.depth[(vv as usize).min(height - 1) * width + (uu as usize).min(width - 1)] as f64;
        let dx = at(u + 1, v) - d;
        let dy = at(u, v + 1) - d;
        let light = (1.0 - 0.08 * (dx + dy)).clamp(0.35, 1.0);
        image::Rgb([(235.0 * light) as u8, (180.0 * light) as u8, (150.0 * light) as u8])
    });
    Ok(img)
}

#[cfg(test)]
mod stream_median_tests {
    use super::*;

    #[test]
    fn stream_median_is_within_a_quarter_percent() {
        let mut m = StreamMedian::new();
        assert!(m.median().is_nan());
        let mut v: Vec<f64> = (1..=1001).map(|k| 0.37 * k as f64).collect();
        for x in &v {
            m.push(*x);
        }
        m.push(f64::NAN);
        let exact = median(&mut v);
        assert!((m.median() / exact - 1.0).abs() < 0.0026, "{} vs {exact}", m.median());
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn parabola_vertex_between_the_tried_lengths() {
        // scores on an exact parabola with its least at 193 mm: found from any three rungs around it
        let f = |l: f64| 0.6 + 0.002 * (l - 193.0) * (l - 193.0);
        let tried: Vec<(f64, f64)> = [160.65, 189.0, 192.3, 195.6, 217.35].iter().map(|&l| (l, f(l))).collect();
        assert!((parabola_vertex(&tried, 192.3) - 193.0).abs() < 1e-9);
        // unevenly spaced rungs
        let tried: Vec<(f64, f64)> = [174.8, 189.0, 203.2].iter().map(|&l| (l, f(l))).collect();
        assert!((parabola_vertex(&tried, 189.0) - 193.0).abs() < 1e-9);
        // the best at the end of the ladder, or scores that do not curve upward: the best itself
        assert_eq!(parabola_vertex(&tried, 203.2), 203.2);
        let flat = [(185.0, 1.0), (189.0, 1.0), (193.0, 1.0)];
        assert_eq!(parabola_vertex(&flat, 189.0), 189.0);
        // an unscored neighbour is no neighbour
        let gap = [(185.0, f64::INFINITY), (189.0, 0.7), (193.0, 0.75)];
        assert_eq!(parabola_vertex(&gap, 189.0), 189.0);
        // a lopsided triple keeps the vertex between the neighbours
        let lopsided = [(185.0, 0.7), (189.0, 0.69), (193.0, 5.0)];
        let v = parabola_vertex(&lopsided, 189.0);
        assert!((185.0..=189.0).contains(&v), "{v}");
    }
}
