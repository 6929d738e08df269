//! The depth-sequence format (shared/docs/sequence-format.md), version 1: reading a sequence folder
//! and writing every file of it. Every error names the file and what is wrong.

use std::io::Write;
use std::path::{Path, PathBuf};

use anyhow::{Context, Result, anyhow, bail};
use glam::DVec3;
use mlfm_features::{read_camera_json, read_depth_png};
use mlfm_kinematics::{Finger, PinholeCamera};

use crate::keyboard::Keyboard;

/// A sequence folder opened for reading: its camera, frame rate, frames and keyboard.
#[derive(Debug, Clone)]
pub struct Sequence {
    /// The folder.
    pub dir: PathBuf,
    /// Intrinsics from camera.json.
    pub camera: PinholeCamera,
    /// Frames per second (camera.json's optional "fps", else 30).
    pub fps: f64,
    /// Frame numbers found in depth/ (sorted; gaps are missing frames).
    pub frames: Vec<usize>,
    /// keyboard.json, when present.
    pub keyboard: Option<Keyboard>,
}

impl Sequence {
    /// Opens a sequence folder: camera.json (required), depth/NNNNNN.png (at least one), keyboard.json
    /// (optional). Files other than six-digit PNGs in depth/ are ignored.
    pub fn open(dir: &Path) -> Result<Sequence> {
        if !dir.is_dir() {
            bail!("{}: not a sequence folder (no such directory)", dir.display());
        }
        let camera_path = dir.join("camera.json");
        let camera = read_camera_json(&camera_path)?;
        let fps = std::fs::read_to_string(&camera_path)
            .ok()
            .and_then(|t| serde_json::from_str::<serde_json::Value>(&t).ok())
            .and_then(|v| v.get("fps").and_then(|f| f.as_f64()))
            .unwrap_or(30.0);
        if !(fps.is_finite() && fps > 0.0 && fps <= 10_000.0) {
            bail!("{}: \"fps\" must be a positive number, got {fps}", camera_path.display());
        }
        let depth_dir = dir.join("depth");
        let frames = frame_numbers(dir)?;
        if frames.is_empty() {
            bail!("{}: no frames (expected depth/000000.png, ...)", depth_dir.display());
        }
        let keyboard_path = dir.join("keyboard.json");
        let keyboard = if keyboard_path.exists() {
            let text = std::fs::read_to_string(&keyboard_path)
                .with_context(|| format!("{}: cannot read", keyboard_path.display()))?;
            Some(Keyboard::parse_json(&text).map_err(|e| anyhow!("{}: {e}", keyboard_path.display()))?)
        } else {
            None
        };
        Ok(Sequence { dir: dir.to_path_buf(), camera, fps, frames, keyboard })
    }

    /// The path of frame `n`'s depth PNG.
    pub fn depth_path(&self, n: usize) -> PathBuf {
        depth_path(&self.dir, n)
    }

    /// Reads frame `n` (u16 mm, the camera's size).
    pub fn read_depth(&self, n: usize) -> Result<Vec<u16>> {
        Ok(read_depth_png(&self.depth_path(n), &self.camera)?)
    }
}

/// The frame numbers in `<dir>/depth/` (its six-digit PNGs), sorted.
pub fn frame_numbers(dir: &Path) -> Result<Vec<usize>> {
    let depth_dir = dir.join("depth");
    let entries =
        std::fs::read_dir(&depth_dir).with_context(|| format!("{}: cannot list the frames", depth_dir.display()))?;
    let mut frames: Vec<usize> = entries
        .filter_map(|e| e.ok())
        .filter_map(|e| {
            let name = e.file_name().into_string().ok()?;
            let stem = name.strip_suffix(".png")?;
            (stem.len() == 6 && stem.bytes().all(|b| b.is_ascii_digit())).then(|| stem.parse().ok())?
        })
        .collect();
    frames.sort_unstable();
    Ok(frames)
}

/// `<dir>/depth/NNNNNN.png`.
pub fn depth_path(dir: &Path, n: usize) -> PathBuf {
    dir.join("depth").join(format!("{n:06}.png"))
}

/// Writes a 16-bit grayscale depth PNG (mm).
pub fn write_depth_png(path: &Path, depth: &[u16], width: usize, height: usize) -> Result<()> {
    let image = image::ImageBuffer::<image::Luma<u16>, Vec<u16>>::from_raw(width as u32, height as u32, depth.to_vec())
        .ok_or_else(|| anyhow!("{}: {} depth values for a {width}×{height} image", path.display(), depth.len()))?;
    image.save(path).with_context(|| format!("{}: cannot write", path.display()))
}

/// The camera.json text (Open3D layout, column-major, plus "fps").
pub fn camera_json(camera: &PinholeCamera, fps: f64) -> String {
    serde_json::json!({
        "width": camera.width,
        "height": camera.height,
        "intrinsic_matrix": [camera.fx, 0.0, 0.0, 0.0, camera.fy, 0.0, camera.cx, camera.cy, 1.0],
        "fps": fps,
    })
    .to_string()
}

/// Five fingertips as the format's `{"thumb": [x,y,z], ...}` object.
pub fn fingertips_json(tips: &[DVec3; 5]) -> serde_json::Value {
    let mut map = serde_json::Map::new();
    for f in Finger::ALL {
        map.insert(f.name().into(), serde_json::json!(round3(tips[f.index()])));
    }
    serde_json::Value::Object(map)
}

/// Coordinates rounded to a micrometre (the files stay readable).
pub fn round3(p: DVec3) -> [f64; 3] {
    let r = |x: f64| (x * 1000.0).round() / 1000.0;
    [r(p.x), r(p.y), r(p.z)]
}

/// Parses a `{"thumb": [..], ...}` object.
pub fn parse_fingertips(v: &serde_json::Value) -> Result<[DVec3; 5], String> {
    let mut tips = [DVec3::ZERO; 5];
    for f in Finger::ALL {
        let a = v
            .get(f.name())
            .and_then(|a| a.as_array())
            .filter(|a| a.len() == 3)
            .ok_or_else(|| format!("fingertip \"{}\" missing or not 3 numbers", f.name()))?;
        let xs: Vec<f64> = a.iter().filter_map(|x| x.as_f64()).collect();
        if xs.len() != 3 || xs.iter().any(|x| !x.is_finite()) {
            return Err(format!("fingertip \"{}\" holds a value that is not a finite number", f.name()));
        }
        tips[f.index()] = DVec3::new(xs[0], xs[1], xs[2]);
    }
    Ok(tips)
}

/// One line of groundtruth.jsonl.
#[derive(Debug, Clone, PartialEq)]
pub struct GroundTruthFrame {
    /// Frame number.
    pub frame: usize,
    /// Fingertips thumb..little (mm).
    pub fingertips: [DVec3; 5],
    /// Named joints (mm), optional in the file.
    pub joints: Vec<(String, DVec3)>,
    /// The true pose of the generating hand, when the generator wrote it (an extension).
    pub pose: Option<Vec<f64>>,
}

/// One key press (events.jsonl).
#[derive(Debug, Clone, PartialEq)]
pub struct KeyEvent {
    /// Frame of the first contact.
    pub frame: usize,
    /// Its time (s).
    pub t: f64,
    /// The key (`' '` for space).
    pub key: char,
    /// The finger.
    pub finger: Finger,
    /// "right" or "left".
    pub hand: String,
}

impl KeyEvent {
    /// The events.jsonl line.
    pub fn to_json(&self) -> String {
        serde_json::json!({"frame": self.frame, "t": (self.t * 1e4).round() / 1e4, "key": self.key.to_string(),
            "finger": self.finger.name(), "hand": self.hand})
        .to_string()
    }
}

/// Reads a JSON-lines file, one parsed value per non-empty line; errors name the file and line.
/// Parses JSON lines (blank lines skipped); an error starts with the 1-based line number.
fn parse_jsonl<T>(text: &str, parse: impl Fn(&serde_json::Value) -> Result<T, String>) -> Result<Vec<T>, String> {
    let mut out = Vec::new();
    for (i, line) in text.lines().enumerate() {
        if line.trim().is_empty() {
            continue;
        }
        let v: serde_json::Value = serde_json::from_str(line).map_err(|e| format!("{}: not valid JSON: {e}", i + 1))?;
        out.push(parse(&v).map_err(|e| format!("{}: {e}", i + 1))?);
    }
    Ok(out)
}

fn read_text(path: &Path) -> Result<String> {
    std::fs::read_to_string(path).with_context(|| format!("{}: cannot read", path.display()))
}

fn frame_of(v: &serde_json::Value) -> Result<usize, String> {
    v.get("frame").and_then(|f| f.as_u64()).map(|f| f as usize).ok_or_else(|| "missing or invalid \"frame\"".into())
}

/// Reads groundtruth.jsonl.
pub fn read_groundtruth(path: &Path) -> Result<Vec<GroundTruthFrame>> {
    parse_groundtruth(&read_text(path)?).map_err(|e| anyhow!("{}:{e}", path.display()))
}

/// Parses the text of a groundtruth.jsonl; an error starts with the line number.
pub fn parse_groundtruth(text: &str) -> Result<Vec<GroundTruthFrame>, String> {
    parse_jsonl(text, |v| {
        let frame = frame_of(v)?;
        let fingertips = parse_fingertips(v.get("fingertips_mm").ok_or("missing \"fingertips_mm\"")?)?;
        let joints = v
            .get("joints_mm")
            .and_then(|j| j.as_object())
            .map(|m| {
                m.iter()
                    .filter_map(|(k, a)| {
                        let xs: Vec<f64> = a.as_array()?.iter().filter_map(|x| x.as_f64()).collect();
                        (xs.len() == 3).then(|| (k.clone(), DVec3::new(xs[0], xs[1], xs[2])))
                    })
                    .collect()
            })
            .unwrap_or_default();
        let pose = v.get("pose").and_then(|p| p.as_array()).map(|a| a.iter().filter_map(|x| x.as_f64()).collect());
        Ok(GroundTruthFrame { frame, fingertips, joints, pose })
    })
}

/// Reads an events.jsonl (ground truth or the tracker's).
pub fn read_events(path: &Path) -> Result<Vec<KeyEvent>> {
    parse_events(&read_text(path)?).map_err(|e| anyhow!("{}:{e}", path.display()))
}

/// Parses the text of an events.jsonl; an error starts with the line number.
pub fn parse_events(text: &str) -> Result<Vec<KeyEvent>, String> {
    parse_jsonl(text, |v| {
        let frame = frame_of(v)?;
        let key = v.get("key").and_then(|k| k.as_str()).ok_or("missing \"key\"")?;
        let mut chars = key.chars();
        let (Some(key), None) = (chars.next(), chars.next()) else {
            return Err(format!("\"key\" must be one character, got {key:?}"));
        };
        let finger = v
            .get("finger")
            .and_then(|f| f.as_str())
            .and_then(Finger::from_name)
            .ok_or("missing or unknown \"finger\"")?;
        let t = v.get("t").and_then(|t| t.as_f64()).unwrap_or(f64::NAN);
        let hand = v.get("hand").and_then(|h| h.as_str()).unwrap_or("right").to_string();
        Ok(KeyEvent { frame, t, key, finger, hand })
    })
}

/// Writes lines to a file, creating it.
pub fn write_lines(path: &Path, lines: impl IntoIterator<Item = String>) -> Result<()> {
    let file = std::fs::File::create(path).with_context(|| format!("{}: cannot create", path.display()))?;
    let mut w = std::io::BufWriter::new(file);
    for line in lines {
        writeln!(w, "{line}").with_context(|| format!("{}: cannot write", path.display()))?;
    }
    w.flush().with_context(|| format!("{}: cannot write", path.display()))
}

/// One line of the tracker's tracks.jsonl.
#[derive(Debug, Clone, PartialEq)]
pub struct TrackRecord {
    /// Frame number.
    pub frame: usize,
    /// Fitted fingertips, `None` when the hand was not found.
    pub fingertips: Option<[DVec3; 5]>,
    /// The fitted pose.
    pub pose: Option<[f64; 30]>,
    /// Mean data-to-model distance (mm).
    pub error_mm: Option<f64>,
    /// Per-stage milliseconds.
    pub ms: Vec<(&'static str, f64)>,
    /// What happened (an extension: "tracked", "initialised", "recovered", "no hand", "skipped: …").
    pub status: String,
}

impl TrackRecord {
    /// The tracks.jsonl line.
    pub fn to_json(&self) -> String {
        let ms: serde_json::Map<String, serde_json::Value> =
            self.ms.iter().map(|(k, v)| (k.to_string(), serde_json::json!((v * 1e3).round() / 1e3))).collect();
        serde_json::json!({
            "frame": self.frame,
            "fingertips_mm": self.fingertips.as_ref().map(fingertips_json),
            "pose": self.pose.map(|p| p.iter().map(|x| (x * 1e6).round() / 1e6).collect::<Vec<_>>()),
            "error_mm": self.error_mm.map(|e| (e * 1e3).round() / 1e3),
            "ms": ms,
            "status": self.status,
        })
        .to_string()
    }
}

/// What [`read_tracks`] reads of one tracks.jsonl line.
#[derive(Debug, Clone, PartialEq)]
pub struct TrackLine {
    /// Frame number.
    pub frame: usize,
    /// Fitted fingertips (`None` when the tracker had no hand).
    pub fingertips: Option<[DVec3; 5]>,
    /// The fitted pose (`None` when the tracker had no hand).
    pub pose: Option<mlfm_kinematics::HandPose>,
    /// Mean data-to-model distance (mm).
    pub error_mm: Option<f64>,
    /// Total milliseconds (0 when absent).
    pub ms_total: f64,
}

/// Reads tracks.jsonl.
pub fn read_tracks(path: &Path) -> Result<Vec<TrackLine>> {
    parse_tracks(&read_text(path)?).map_err(|e| anyhow!("{}:{e}", path.display()))
}

/// Parses the text of a tracks.jsonl; an error starts with the line number.
pub fn parse_tracks(text: &str) -> Result<Vec<TrackLine>, String> {
    parse_jsonl(text, |v| {
        let frame = frame_of(v)?;
        let tips = match v.get("fingertips_mm") {
            None | Some(serde_json::Value::Null) => None,
            Some(t) => Some(parse_fingertips(t)?),
        };
        let pose = match v.get("pose") {
            None | Some(serde_json::Value::Null) => None,
            Some(serde_json::Value::Array(a)) if a.len() == 30 && a.iter().all(|x| x.as_f64().is_some()) => {
                let mut pose = mlfm_kinematics::HandPose::default();
                for (x, a) in pose.0.iter_mut().zip(a) {
                    *x = a.as_f64().unwrap_or(f64::NAN);
                }
                Some(pose)
            }
            Some(_) => return Err("\"pose\" must be null or 30 numbers (a NaN is written as null)".into()),
        };
        let error = match v.get("error_mm") {
            None | Some(serde_json::Value::Null) => None,
            Some(e) => Some(e.as_f64().ok_or("\"error_mm\" must be a number or null")?),
        };
        let ms: f64 = v
            .get("ms")
            .and_then(|m| m.as_object())
            .map(|m| m.get("total").and_then(|t| t.as_f64()).unwrap_or(0.0))
            .unwrap_or(0.0);
        Ok(TrackLine { frame, fingertips: tips, pose, error_mm: error, ms_total: ms })
    })
}
