//! Feature extraction against a sequence's ground truth: how often each visible fingertip is found,
//! how far its 3D position lies from the true one, and how many candidates are not fingertips
//! (`mlfm eval-features`).
//!
//! Which true fingertips count, per frame and finger, from the ground truth and the frame itself:
//!
//! - **visible**: the tip projects inside the image and the nearest depth measured around its pixel
//!   (the second smallest valid one in a 5×5 window: at a tip, half the window is the desk behind it)
//!   lies between 25 mm nearer and 5 mm farther than the tip — the finger's own skin over its centre
//!   line, not a finger or thumb in front of it;
//! - **apart**: no other finger's last two phalanges pass within a finger's width of the tip in the
//!   image (see [`apart`]); a tip that is not apart is not counted at all;
//! - **extended**: visible, apart, nearly straight (the straight distance from the finger's first joint — MCP,
//!   the thumb's TM — to the tip at least 85 % of the length along its bones), and with its last
//!   phalanx within 30° of the image plane (not pointing into the desk or at the camera). Only then is
//!   the true tip the outline's extremal point that k-curvature finds; a finger that presses down
//!   shows the camera the top of its last joint instead, a phalanx length away from the tip along the
//!   view. These are the fingertips the extraction's targets are about.
//!
//! A detected fingertip belongs to the finger whose last two phalanges (the centre line PIP → DIP →
//! tip; the thumb's MCP → IP → tip), projected, pass nearest its pixel, within a finger's width
//! ([`FINGER_WIDTH_MM`] at the tip's depth), one detection per finger (nearest pairs first). A
//! detection that belongs to no finger is a false fingertip. The 3D error is measured to the true
//! tip, for the extended fingers.

use std::path::Path;

use anyhow::{Result, bail};
use glam::DVec3;
use mlfm_features::{FeatureExtractor, FeatureParams, Features};
use mlfm_kinematics::{Finger, PinholeCamera};

use crate::sequence::{GroundTruthFrame, Sequence, read_groundtruth};

/// A finger's width (mm): a detection belongs to a finger whose last two phalanges pass within it in
/// the image, and a tip stands apart when no other finger's do.
pub const FINGER_WIDTH_MM: f64 = 16.0;

/// The figures of [`evaluate_features`].
#[derive(Debug, Clone, Default)]
pub struct FeatureEvaluation {
    /// Frames with both a depth frame and ground truth.
    pub frames: usize,
    /// Per finger (thumb..little): frames where its tip is visible, and where it was found.
    pub visible: [usize; 5],
    /// Per finger: frames where its tip is visible and a detection belongs to it.
    pub visible_found: [usize; 5],
    /// Per finger: frames where its tip is visible and the finger extended, and where it was found.
    pub extended: [usize; 5],
    /// Per finger: frames where it is visible and extended and a detection belongs to it.
    pub extended_found: [usize; 5],
    /// 3D errors (mm) of the found extended fingertips that had a 3D position.
    pub errors_mm: Vec<f64>,
    /// Detections matching no true fingertip.
    pub false_tips: usize,
    /// Detections in all.
    pub detections: usize,
    /// Labelled detections that belong to a finger.
    pub labelled: usize,
    /// Labelled detections whose label is the finger they belong to.
    pub labels_right: usize,
    /// Median extraction time per frame (ms, one core).
    pub ms_median: f64,
    /// The visible extended fingertips no detection belongs to: frame, finger and the true tip's pixel.
    pub missed: Vec<(usize, Finger, (f64, f64))>,
    /// The false fingertips: frame and pixel.
    pub false_detections: Vec<(usize, (u32, u32))>,
}

impl FeatureEvaluation {
    /// Fraction of the visible extended fingertips found, over all fingers.
    pub fn found_rate(&self) -> f64 {
        let (n, k): (usize, usize) = (self.extended.iter().sum(), self.extended_found.iter().sum());
        if n == 0 { f64::NAN } else { k as f64 / n as f64 }
    }

    /// Per finger, the fraction of its visible extended tip's frames where it was found.
    pub fn found_rate_per_finger(&self) -> [f64; 5] {
        std::array::from_fn(|f| {
            if self.extended[f] == 0 { f64::NAN } else { self.extended_found[f] as f64 / self.extended[f] as f64 }
        })
    }

    /// Mean, median and p95 of the 3D errors (mm).
    pub fn error_stats(&self) -> [f64; 3] {
        let mut v = self.errors_mm.clone();
        if v.is_empty() {
            return [f64::NAN; 3];
        }
        v.sort_by(f64::total_cmp);
        let mean = v.iter().sum::<f64>() / v.len() as f64;
        let p95 = v[((v.len() as f64 * 0.95).ceil() as usize).clamp(1, v.len()) - 1];
        [mean, v[v.len() / 2], p95]
    }

    /// False fingertips per 100 frames.
    pub fn false_per_100_frames(&self) -> f64 {
        100.0 * self.false_tips as f64 / self.frames.max(1) as f64
    }

    /// The one-line JSON summary.
    pub fn to_json(&self) -> serde_json::Value {
        let r = |x: f64| {
            if x.is_finite() { serde_json::json!((x * 1000.0).round() / 1000.0) } else { serde_json::Value::Null }
        };
        let rates = self.found_rate_per_finger();
        let per_finger: serde_json::Map<String, serde_json::Value> = Finger::ALL
            .iter()
            .map(|f| {
                let i = f.index();
                (
                    f.name().to_string(),
                    serde_json::json!({
                        "visible": self.visible[i],
                        "visible_found": self.visible_found[i],
                        "extended": self.extended[i],
                        "extended_found": self.extended_found[i],
                        "found_rate": r(rates[i]),
                    }),
                )
            })
            .collect();
        let [mean, median, p95] = self.error_stats();
        serde_json::json!({
            "frames": self.frames,
            "found_rate": r(self.found_rate()),
            "per_finger": per_finger,
            "error_mm": {"mean": r(mean), "median": r(median), "p95": r(p95)},
            "false_tips": self.false_tips,
            "false_per_100_frames": r(self.false_per_100_frames()),
            "detections": self.detections,
            "labelled": self.labelled,
            "labels_right": self.labels_right,
            "ms_median": r(self.ms_median),
        })
    }
}

/// The sequence format's names of finger `f`'s joints from its first (MCP; the thumb's TM) outward.
fn joint_names(f: Finger) -> [&'static str; 3] {
    match f {
        Finger::Thumb => ["thumb_tm", "thumb_mcp", "thumb_ip"],
        Finger::Index => ["index_mcp", "index_pip", "index_dip"],
        Finger::Middle => ["middle_mcp", "middle_pip", "middle_dip"],
        Finger::Ring => ["ring_mcp", "ring_pip", "ring_dip"],
        Finger::Little => ["little_mcp", "little_pip", "little_dip"],
    }
}

/// The ground truth's joints of finger `f` from its first joint to the tip.
fn chain(gt: &GroundTruthFrame, f: Finger) -> Option<Vec<DVec3>> {
    let mut points = Vec::with_capacity(4);
    for name in joint_names(f) {
        points.push(gt.joints.iter().find(|(k, _)| k == name)?.1);
    }
    points.push(gt.fingertips[f.index()]);
    Some(points)
}

/// Whether the true tip `tip` is visible in `depth` (see the module's documentation).
fn visible(tip: DVec3, depth: &[u16], camera: &PinholeCamera) -> bool {
    let q = camera.project(tip);
    if !(tip.z > 0.0 && q.x >= 0.0 && q.y >= 0.0 && q.x < camera.width as f64 && q.y < camera.height as f64) {
        return false;
    }
    let (u, v) = (q.x as i64, q.y as i64);
    let mut around: Vec<u16> = Vec::with_capacity(25);
    for y in v - 2..=v + 2 {
        for x in u - 2..=u + 2 {
            if x >= 0 && y >= 0 && (x as usize) < camera.width && (y as usize) < camera.height {
                let d = depth[y as usize * camera.width + x as usize];
                if d > 0 {
                    around.push(d);
                }
            }
        }
    }
    if around.is_empty() {
        return false;
    }
    // the nearest surfaces around the pixel (the second nearest, against a stray value): at a tip
    // seen end-on half the window is the desk behind it
    around.sort_unstable();
    let z = around[1.min(around.len() - 1)] as f64;
    z >= tip.z - 25.0 && z <= tip.z + 5.0
}

/// Whether finger `f`'s tip stands apart in the image: no other finger's last two phalanges (their
/// centre lines projected) pass within a finger's width (16 mm at the tip's depth) of the tip's
/// pixel. Fingers stacked along the view — a hand seen edge-on — share one outline, which no
/// silhouette feature can split.
fn apart(gt: &GroundTruthFrame, f: Finger, camera: &PinholeCamera) -> bool {
    let tip = gt.fingertips[f.index()];
    let q = camera.project(tip);
    let width_px = FINGER_WIDTH_MM * camera.fx / tip.z.max(1.0);
    Finger::ALL.iter().filter(|g| **g != f).all(|g| {
        let Some(points) = chain(gt, *g) else { return true };
        points[1..].windows(2).all(|w| {
            let (a, b) = (camera.project(w[0]), camera.project(w[1]));
            let e = b - a;
            let t = if e.length_squared() > 0.0 { ((q - a).dot(e) / e.length_squared()).clamp(0.0, 1.0) } else { 0.0 };
            q.distance(a + e * t) > width_px
        })
    })
}

/// Whether finger `f` is extended as the image shows it (see the module's documentation).
fn extended(gt: &GroundTruthFrame, f: Finger) -> bool {
    let Some(points) = chain(gt, f) else { return false };
    let along: f64 = points.windows(2).map(|w| w[0].distance(w[1])).sum();
    let (base, tip) = (points[0], points[points.len() - 1]);
    if along <= 0.0 || base.distance(tip) < 0.85 * along {
        return false;
    }
    let last = (tip - points[points.len() - 2]).normalize_or_zero();
    let ray = tip.normalize_or_zero();
    last.dot(ray).abs() <= 0.5
}

/// Distance in the image from pixel `q` to finger `points`' last two phalanges, projected.
fn to_distal_chain(q: glam::DVec2, points: &[DVec3], camera: &PinholeCamera) -> f64 {
    points[points.len() - 3..]
        .windows(2)
        .map(|w| {
            let (a, b) = (camera.project(w[0]), camera.project(w[1]));
            let e = b - a;
            let t = if e.length_squared() > 0.0 { ((q - a).dot(e) / e.length_squared()).clamp(0.0, 1.0) } else { 0.0 };
            q.distance(a + e * t)
        })
        .fold(f64::INFINITY, f64::min)
}

/// Assigns detections to fingers (nearest pairs first): a detection belongs to a finger whose last
/// two phalanges pass within a finger's width ([`FINGER_WIDTH_MM`] at the tip's depth) of its pixel
/// in the image. Per detection, the finger it belongs to.
fn match_tips(features: &Features, gt: &GroundTruthFrame, camera: &PinholeCamera) -> Vec<Option<usize>> {
    let chains: Vec<Option<Vec<DVec3>>> = Finger::ALL.iter().map(|f| chain(gt, *f)).collect();
    let mut pairs: Vec<(f64, usize, usize)> = Vec::new();
    for (d, tip) in features.fingertips.iter().enumerate() {
        let q = glam::DVec2::new(tip.pixel.0 as f64, tip.pixel.1 as f64);
        for (f, points) in chains.iter().enumerate() {
            let Some(points) = points else { continue };
            let tip_z = gt.fingertips[f].z;
            if tip_z <= 0.0 {
                continue;
            }
            let distance = to_distal_chain(q, points, camera);
            if distance <= FINGER_WIDTH_MM * camera.fx / tip_z {
                pairs.push((distance, d, f));
            }
        }
    }
    pairs.sort_by(|a, b| a.0.total_cmp(&b.0));
    let mut of_detection = vec![None; features.fingertips.len()];
    let mut taken = [false; 5];
    for (_, d, f) in pairs {
        if of_detection[d].is_none() && !taken[f] {
            of_detection[d] = Some(f);
            taken[f] = true;
        }
    }
    of_detection
}

/// Runs the feature extraction (default settings, frames in order, as `mlfm track` does) over a
/// sequence and scores it against groundtruth.jsonl.
pub fn evaluate_features(seq_dir: &Path) -> Result<FeatureEvaluation> {
    let seq = Sequence::open(seq_dir)?;
    let truth_path = seq_dir.join("groundtruth.jsonl");
    if !truth_path.exists() {
        bail!("{}: no ground truth to evaluate against", truth_path.display());
    }
    let truth = read_groundtruth(&truth_path)?;
    let by_frame: std::collections::HashMap<usize, &GroundTruthFrame> = truth.iter().map(|g| (g.frame, g)).collect();
    let camera = seq.camera;
    let mut extractor = FeatureExtractor::new(FeatureParams::default());
    let mut features = Features::default();
    let mut eval = FeatureEvaluation::default();
    let mut ms = Vec::new();
    for &n in &seq.frames {
        let depth = seq.read_depth(n)?;
        let t = std::time::Instant::now();
        extractor.extract_into(&depth, &camera, &mut features)?;
        ms.push(t.elapsed().as_secs_f64() * 1e3);
        let Some(gt) = by_frame.get(&n) else { continue };
        eval.frames += 1;
        let matched = match_tips(&features, gt, &camera);
        eval.detections += features.fingertips.len();
        eval.false_tips += matched.iter().filter(|m| m.is_none()).count();
        for (tip, m) in features.fingertips.iter().zip(&matched) {
            if m.is_none() {
                eval.false_detections.push((n, tip.pixel));
            }
        }
        for (tip, m) in features.fingertips.iter().zip(&matched) {
            if let (Some(label), Some(f)) = (tip.label, m) {
                eval.labelled += 1;
                eval.labels_right += usize::from(label.index() == *f);
            }
        }
        for f in Finger::ALL {
            let i = f.index();
            if !visible(gt.fingertips[i], &depth, &camera) || !apart(gt, f, &camera) {
                continue;
            }
            let found = matched.iter().position(|m| *m == Some(i));
            eval.visible[i] += 1;
            eval.visible_found[i] += usize::from(found.is_some());
            if extended(gt, f) {
                eval.extended[i] += 1;
                if found.is_none() {
                    let q = camera.project(gt.fingertips[i]);
                    eval.missed.push((n, f, (q.x, q.y)));
                }
                if let Some(d) = found {
                    eval.extended_found[i] += 1;
                    if let Some(p) = features.fingertips[d].position {
                        eval.errors_mm.push(p.distance(gt.fingertips[i]));
                    }
                }
            }
        }
    }
    ms.sort_by(f64::total_cmp);
    eval.ms_median = ms.get(ms.len() / 2).copied().unwrap_or(f64::NAN);
    Ok(eval)
}

#[cfg(test)]
mod tests {
    use mlfm_features::Fingertip;

    use super::*;

    /// A flat hand 500 mm away, fingers straight along −y in the image plane, 20 mm apart.
    fn flat_hand() -> GroundTruthFrame {
        let mut joints = Vec::new();
        let mut fingertips = [DVec3::ZERO; 5];
        for f in Finger::ALL {
            let x = -40.0 + 20.0 * f.index() as f64;
            for (k, name) in joint_names(f).iter().enumerate() {
                joints.push((name.to_string(), DVec3::new(x, -30.0 * k as f64, 500.0)));
            }
            fingertips[f.index()] = DVec3::new(x, -90.0, 500.0);
        }
        GroundTruthFrame { frame: 0, fingertips, joints, pose: None }
    }

    fn detection(camera: &PinholeCamera, at: DVec3) -> Fingertip {
        let q = camera.project(at);
        Fingertip {
            pixel: (q.x as u32, q.y as u32),
            position: Some(at),
            angle: 0.5,
            contour_index: 0,
            label: None,
            backed: true,
            outline_end: ((q.x as u32) as f64, (q.y as u32) as f64),
        }
    }

    #[test]
    fn a_flat_hand_is_extended_apart_and_matched_by_pixel() {
        let camera = PinholeCamera::vga();
        let gt = flat_hand();
        for f in Finger::ALL {
            assert!(extended(&gt, f), "{f:?}");
            assert!(apart(&gt, f, &camera), "{f:?}");
        }
        let mut features = Features::default();
        // the middle tip seen 3 mm off, and a candidate on the palm, far from every finger's end
        features.fingertips.push(detection(&camera, gt.fingertips[2] + DVec3::new(0.0, 3.0, 0.0)));
        features.fingertips.push(detection(&camera, DVec3::new(0.0, 60.0, 500.0)));
        assert_eq!(match_tips(&features, &gt, &camera), vec![Some(2), None]);
    }

    #[test]
    fn a_curled_finger_or_one_pointing_at_the_camera_is_not_extended() {
        let mut gt = flat_hand();
        // the index's last phalanx turned straight down the view
        let dip = gt.joints.iter().find(|(k, _)| k == "index_dip").map(|(_, p)| *p).unwrap_or_default();
        gt.fingertips[1] = dip + DVec3::new(0.0, 0.0, 30.0);
        assert!(!extended(&gt, Finger::Index));
        // the ring curled back toward its base
        gt.fingertips[3] = DVec3::new(20.0, 0.0, 500.0);
        assert!(!extended(&gt, Finger::Ring));
        assert!(extended(&gt, Finger::Middle));
    }

    #[test]
    fn fingers_stacked_along_the_view_are_not_apart() {
        let camera = PinholeCamera::vga();
        let mut gt = flat_hand();
        // the index right behind the middle finger
        for (name, p) in gt.joints.iter_mut() {
            if name.starts_with("index") {
                *p = DVec3::new(0.0, p.y, 520.0);
            }
        }
        gt.fingertips[1] = DVec3::new(0.0, -90.0, 520.0);
        assert!(!apart(&gt, Finger::Index, &camera));
        assert!(!apart(&gt, Finger::Middle, &camera));
        assert!(apart(&gt, Finger::Little, &camera));
    }
}
