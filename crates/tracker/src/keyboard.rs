//! The virtual keyboard (§V, Fig. 10): an ANSI QWERTY layout lying on the typing surface
//! (`keyboard.json` of shared/docs/sequence-format.md) and key presses detected from tracked fingertip
//! trajectories.
//!
//! Detection ([`KeyDetector`]), per finger, on the fingertip's height over the keyboard's plane:
//! - contact when the height falls (moving toward the surface) below `touch_mm` after the finger was *armed* (above `release_mm`,
//!   or `rearm_mm` above its lowest, since its last press — hysteresis, so one press is one event and
//!   noise near the surface does not bounce, while a fingertip tracked a few millimetres low still
//!   re-arms when it lifts);
//! - the finger must have come down by itself: its height fell by at least `min_descent_mm`
//!   (`thumb_min_descent_mm` for the thumb, which hovers lower over the space bar) over the last
//!   `descent_frames` frames more than the hand fell with it. The hand's descent, given the knuckles
//!   ([`KeyDetector::push_with_knuckles`]), is the larger of the finger's own knuckle's descent (a
//!   whole hand that lowers moves its knuckles) and the lower of the middle two descents of the
//!   other four fingertips (fingers curling together, a fist forming over the desk: at least three
//!   others come down as far). Without the knuckles it is the upper of those middle two, which a
//!   press's two neighbours dragged along in sympathy can reach, so that some presses go unseen;
//! - when several fingers touch in the same frame, only the one that descended most is taken, unless
//!   another descended nearly as much (`simultaneous_ratio`); a finger that touches within
//!   `min_interval_frames` after another finger's press and descended less is taken as dragged along,
//!   and so is one whose press still waits for its key (below) when another finger touches in the
//!   next frame having descended more than it by that ratio, or when another of the four fingers
//!   comes down by itself more than it by that ratio, touching or not, in the frame of its contact
//!   (the contact is not taken) or in the next (fingers are
//!   enslaved to a neighbour's press through shared flexor tendons, and a pressing fingertip can be
//!   tracked millimetres short of the surface — the little finger's most of all; the thumb moves apart
//!   from them and neither withdraws nor is withdrawn this way): its press is withdrawn;
//! - a few frames without a hand (up to `descent_frames`) do not reset the trajectories;
//! - a finger's next press needs `min_interval_frames` since its last (debouncing double taps);
//! - the key is the cell under the fingertip projected onto the plane, at the lower of the contact
//!   frame and the next (a fingertip still coming down is not yet over its key), or the nearest key
//!   when the contact lies at most `edge_margin` pitches past the layout's edge (where a real keyboard
//!   has keys such as `[` that this layout leaves out); the event carries the contact frame and is
//!   reported one frame later;
//! - each finger's *contact level* is learnt from its own presses: a tracked fingertip sits a few
//!   millimetres above or below the true one, the same for a finger over many frames (a model
//!   finger a little shorter, thicker or thinner than the hand's), so a press of a finger whose tip
//!   is tracked 6 mm high bottoms out at +6 mm, not at 0. The lowest height of every detected press
//!   (until the finger lifts again) is kept; the finger's level is the median of its last
//!   `contact_samples` such heights together with `contact_prior` samples at 0 mm, clamped to
//!   ±`max_contact_offset_mm`, and `touch_mm` and `release_mm` count from that level; a bottom beyond
//!   ±`max_contact_offset_mm` is no bias of the fit but a fit gone wrong (a fingertip 21 mm into the
//!   desk on the frame of a re-initialisation), and teaches nothing. Only detected
//!   presses teach it, so a finger that merely hovers never lowers its own threshold to its hover
//!   height; the price is that a finger tracked more than `touch_mm` high from its first press on is
//!   never found, nothing ever teaching it.

use glam::DVec3;
use mlfm_kinematics::Finger;

/// One key's centre in pitch units (along the row from Q, across rows toward the typist) and width.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct KeyCell {
    /// The key's character (`' '` for space).
    pub key: char,
    /// Centre along the row (pitch units from Q).
    pub u: f64,
    /// Centre across rows (pitch units from Q's row, toward the typist).
    pub v: f64,
    /// Width in pitch units (1, or 6.25 for space).
    pub width: f64,
}

const ROWS: [(&str, f64, f64); 4] =
    [("1234567890", -0.5, -1.0), ("qwertyuiop", 0.0, 0.0), ("asdfghjkl;", 0.25, 1.0), ("zxcvbnm,./", 0.75, 2.0)];

/// Every key of the ANSI QWERTY layout of the sequence format.
pub fn key_cells() -> Vec<KeyCell> {
    let mut keys: Vec<KeyCell> = ROWS
        .iter()
        .flat_map(|(chars, u0, v)| {
            chars.chars().enumerate().map(move |(i, key)| KeyCell { key, u: u0 + i as f64, v: *v, width: 1.0 })
        })
        .collect();
    keys.push(KeyCell { key: ' ', u: 4.875, v: 3.0, width: 6.25 });
    keys
}

/// A keyboard lying on a plane (`keyboard.json`).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Keyboard {
    /// Key pitch (mm).
    pub pitch_mm: f64,
    /// Centre of key Q on the typing surface (camera frame, mm).
    pub origin: DVec3,
    /// Unit vector along a row, Q toward W.
    pub row_dir: DVec3,
    /// Unit vector across rows, Q's row toward A's (toward the typist).
    pub col_dir: DVec3,
}

impl Keyboard {
    /// A keyboard from its placement; `row_dir` and `col_dir` are normalised and must be orthogonal.
    pub fn new(pitch_mm: f64, origin: DVec3, row_dir: DVec3, col_dir: DVec3) -> Result<Keyboard, String> {
        let finite = origin.is_finite() && row_dir.is_finite() && col_dir.is_finite();
        if !(pitch_mm.is_finite() && pitch_mm > 1.0 && pitch_mm < 100.0) {
            return Err(format!("\"pitch_mm\" must be between 1 and 100 mm, got {pitch_mm}"));
        }
        if !finite || row_dir.length() < 1e-9 || col_dir.length() < 1e-9 {
            return Err("\"origin_mm\", \"row_dir\", \"col_dir\" must be finite, the directions non-zero".into());
        }
        let (row_dir, col_dir) = (row_dir.normalize(), col_dir.normalize());
        if row_dir.dot(col_dir).abs() > 0.02 {
            return Err(format!(
                "\"row_dir\" and \"col_dir\" must be orthogonal (their angle is {:.1}°)",
                row_dir.dot(col_dir).acos().to_degrees()
            ));
        }
        Ok(Keyboard { pitch_mm, origin, row_dir, col_dir })
    }

    /// The surface normal pointing toward the camera (negative z).
    pub fn normal(&self) -> DVec3 {
        let n = self.col_dir.cross(self.row_dir).normalize();
        if n.z > 0.0 { -n } else { n }
    }

    /// Height of a point over the typing surface (mm, positive toward the camera).
    pub fn height(&self, p: DVec3) -> f64 {
        (p - self.origin).dot(self.normal())
    }

    /// Camera-frame centre of a key, `None` for a character not on the layout.
    pub fn key_center(&self, key: char) -> Option<DVec3> {
        let key = key.to_ascii_lowercase();
        key_cells()
            .into_iter()
            .find(|c| c.key == key)
            .map(|c| self.origin + (self.row_dir * c.u + self.col_dir * c.v) * self.pitch_mm)
    }

    /// The key whose cell lies under `p` (projected onto the plane), if any.
    pub fn key_at(&self, p: DVec3) -> Option<char> {
        self.key_within(p, 0.0)
    }

    /// The key whose cell lies under `p`, or else the nearest key whose cell is at most `margin`
    /// pitches away (a contact just past the layout's edge, where a real keyboard has keys this layout
    /// leaves out, goes to the edge key), if any.
    pub fn key_within(&self, p: DVec3, margin: f64) -> Option<char> {
        let d = p - self.origin;
        let (u, v) = (d.dot(self.row_dir) / self.pitch_mm, d.dot(self.col_dir) / self.pitch_mm);
        // distance (pitches) from the point to each cell, 0 inside
        let outside = |c: &KeyCell| {
            let du = ((u - c.u).abs() - 0.5 * c.width).max(0.0);
            let dv = ((v - c.v).abs() - 0.5).max(0.0);
            du.hypot(dv)
        };
        key_cells()
            .into_iter()
            .map(|c| (outside(&c), c.key))
            .filter(|(e, _)| *e <= margin.max(0.0))
            .min_by(|a, b| a.0.total_cmp(&b.0))
            .map(|(_, k)| k)
    }

    /// Parses the text of a `keyboard.json`; the error says what is wrong.
    pub fn parse_json(text: &str) -> Result<Keyboard, String> {
        let v: serde_json::Value = serde_json::from_str(text).map_err(|e| format!("not valid JSON: {e}"))?;
        match v.get("layout").and_then(|l| l.as_str()) {
            Some("ansi-qwerty") => {}
            Some(other) => return Err(format!("unknown \"layout\" {other:?} (only \"ansi-qwerty\")")),
            None => return Err("missing field \"layout\"".into()),
        }
        let pitch = v.get("pitch_mm").and_then(|p| p.as_f64()).ok_or("missing or non-numeric \"pitch_mm\"")?;
        let vec3 = |key: &str| -> Result<DVec3, String> {
            let a = v.get(key).and_then(|a| a.as_array()).ok_or_else(|| format!("missing field \"{key}\""))?;
            let xs: Vec<f64> = a.iter().filter_map(|x| x.as_f64()).collect();
            if xs.len() != 3 || a.len() != 3 {
                return Err(format!("\"{key}\" must be an array of 3 numbers"));
            }
            Ok(DVec3::new(xs[0], xs[1], xs[2]))
        };
        Keyboard::new(pitch, vec3("origin_mm")?, vec3("row_dir")?, vec3("col_dir")?)
    }

    /// The `keyboard.json` text.
    pub fn to_json(&self) -> String {
        serde_json::json!({
            "layout": "ansi-qwerty",
            "pitch_mm": self.pitch_mm,
            "origin_mm": self.origin.to_array(),
            "row_dir": self.row_dir.to_array(),
            "col_dir": self.col_dir.to_array(),
        })
        .to_string()
    }
}

/// Settings of [`KeyDetector`] (see the module documentation).
#[derive(Debug, Clone, PartialEq)]
pub struct DetectorParams {
    /// Contact below this height (mm): the segmentation's band over the plane
    /// (`mlfm_features::SegmentParams::above_plane_mm`), inside which the sensor cannot tell a
    /// fingertip from the surface.
    pub touch_mm: f64,
    /// Re-armed above this height (mm) ...
    pub release_mm: f64,
    /// ... or after rising this much from its lowest since the last press (mm).
    pub rearm_mm: f64,
    /// Least descent into a contact (mm) ...
    pub min_descent_mm: f64,
    /// ... for the thumb, which hovers lower over the space bar and travels less to press it, and whose
    /// knuckle (its MCP) comes down with the tap, a turn at its TM joint: about 0.4 of the tip's
    /// descent, which the hand's descent takes off (mm).
    pub thumb_min_descent_mm: f64,
    /// ... over this many frames.
    pub descent_frames: usize,
    /// Simultaneous contacts are kept when they descended at least this fraction of the deepest one.
    pub simultaneous_ratio: f64,
    /// Least frames between two presses of one finger.
    pub min_interval_frames: usize,
    /// How many of a finger's last presses set its contact level (0: the level stays at the plane).
    pub contact_samples: usize,
    /// Samples at 0 mm added to a finger's presses when taking the median (the prior).
    pub contact_prior: usize,
    /// The contact level stays within this distance of the plane (mm).
    pub max_contact_offset_mm: f64,
    /// A contact this many pitches past the layout's edge still presses the nearest edge key.
    pub edge_margin: f64,
}

impl Default for DetectorParams {
    fn default() -> Self {
        DetectorParams {
            touch_mm: 5.0,
            release_mm: 7.5,
            rearm_mm: 4.0,
            min_descent_mm: 6.0,
            thumb_min_descent_mm: 4.0,
            descent_frames: 6,
            simultaneous_ratio: 0.8,
            min_interval_frames: 3,
            contact_samples: 6,
            contact_prior: 1,
            max_contact_offset_mm: 8.0,
            edge_margin: 0.5,
        }
    }
}

/// One detected key press.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct KeyPress {
    /// Frame of the contact.
    pub frame: usize,
    /// The key.
    pub key: char,
    /// The finger.
    pub finger: Finger,
}

/// Key-press detection over a stream of fingertip positions.
#[derive(Debug, Clone)]
pub struct KeyDetector {
    keyboard: Keyboard,
    params: DetectorParams,
    history: [Vec<f64>; 5],
    armed: [bool; 5],
    last_press: [Option<usize>; 5],
    last_descent: [f64; 5],
    lost_frames: usize,
    /// Presses waiting for their key: contact frame, fingertip, its height, the finger's descent.
    pending: [Option<(usize, DVec3, f64, f64)>; 5],
    lowest: [f64; 5],
    /// The lowest height since the last press, while the finger has not lifted from it.
    bottom: [Option<f64>; 5],
    /// The lowest heights of the last presses (newest last).
    contacts: [Vec<f64>; 5],
    /// Each finger's knuckle heights over the last frames (empty while knuckles are not given).
    knuckle_history: [Vec<f64>; 5],
}

impl KeyDetector {
    /// A detector for this keyboard.
    pub fn new(keyboard: Keyboard, params: DetectorParams) -> KeyDetector {
        KeyDetector {
            keyboard,
            params,
            history: Default::default(),
            armed: [false; 5],
            last_press: [None; 5],
            last_descent: [0.0; 5],
            lost_frames: 0,
            pending: [None; 5],
            lowest: [f64::INFINITY; 5],
            bottom: [None; 5],
            contacts: Default::default(),
            knuckle_history: Default::default(),
        }
    }

    /// A finger's contact level (mm over the plane; see the module documentation).
    pub fn contact_level(&self, finger: Finger) -> f64 {
        let p = &self.params;
        let mut levels: Vec<f64> = self.contacts[finger.index()].clone();
        if levels.is_empty() {
            return 0.0;
        }
        levels.extend(std::iter::repeat_n(0.0, p.contact_prior));
        levels.sort_by(|a, b| a.total_cmp(b));
        let n = levels.len();
        let median = if n % 2 == 1 { levels[n / 2] } else { 0.5 * (levels[n / 2 - 1] + levels[n / 2]) };
        let bound = p.max_contact_offset_mm.abs();
        if bound.is_finite() { median.clamp(-bound, bound) } else { median }
    }

    /// Closes the bottom of finger `f`'s last press into its contact samples.
    fn close_bottom(&mut self, f: usize) {
        let bound = self.params.max_contact_offset_mm.abs();
        if let Some(b) = self.bottom[f].take().filter(|b| b.abs() <= bound) {
            let samples = &mut self.contacts[f];
            samples.push(b);
            let keep = self.params.contact_samples;
            if samples.len() > keep {
                samples.drain(..samples.len() - keep);
            }
        }
    }

    /// The keyboard.
    pub fn keyboard(&self) -> &Keyboard {
        &self.keyboard
    }

    /// Feeds frame `frame`'s fingertips (thumb..little; `None` when the hand is lost) and returns the
    /// presses that started in the frame before (their key is taken from the lower of the fingertip's
    /// two positions, so an event comes one frame after its contact; [`KeyDetector::finish`] ends a
    /// stream). Without the knuckles the hand's descent is told from the other fingertips alone
    /// ([`KeyDetector::push_with_knuckles`] is what `mlfm track` uses).
    pub fn push(&mut self, frame: usize, fingertips: Option<&[DVec3; 5]>) -> Vec<KeyPress> {
        self.push_with_knuckles(frame, fingertips, None)
    }

    /// [`KeyDetector::push`] with each finger's knuckle as well (thumb..little: the MCP joint centres,
    /// [`knuckles`]), from which the hand's own descent at each finger is known.
    pub fn push_with_knuckles(
        &mut self,
        frame: usize,
        fingertips: Option<&[DVec3; 5]>,
        knuckles: Option<&[DVec3; 5]>,
    ) -> Vec<KeyPress> {
        let Some(tips) = fingertips.filter(|t| t.iter().all(|p| p.is_finite())) else {
            // a frame without a hand says nothing about contacts: the trajectories carry on after it
            let flushed = self.finish();
            self.lost_frames += 1;
            if self.lost_frames > self.params.descent_frames {
                for h in self.history.iter_mut().chain(&mut self.knuckle_history) {
                    h.clear();
                }
                self.armed = [false; 5];
            }
            return flushed;
        };
        self.lost_frames = 0;
        let mut presses = Vec::new();
        let p = &self.params;
        let mut candidates: Vec<(usize, f64)> = Vec::new();
        let mut descents = [0.0; 5];
        let mut falling = [false; 5];
        for (f, tip) in tips.iter().enumerate() {
            let hist = &mut self.history[f];
            descents[f] = descend(hist, self.keyboard.height(*tip), p.descent_frames);
            falling[f] = hist.len() < 2 || hist[hist.len() - 1] < hist[hist.len() - 2];
        }
        // the knuckles' descents over the same frames (a gap in them restarts their history)
        let mut knuckle_descents = [None; 5];
        match knuckles.filter(|k| k.iter().all(|q| q.is_finite())) {
            Some(k) => {
                for (f, q) in k.iter().enumerate() {
                    let height = self.keyboard.height(*q);
                    knuckle_descents[f] = Some(descend(&mut self.knuckle_history[f], height, p.descent_frames));
                }
            }
            None => self.knuckle_history.iter_mut().for_each(Vec::clear),
        }
        // each finger's own descent: what the hand did not do with it (module documentation)
        let own: [f64; 5] = std::array::from_fn(|f| {
            let mut others: [f64; 4] = std::array::from_fn(|k| descents[if k < f { k } else { k + 1 }]);
            others.sort_by(|a, b| a.total_cmp(b));
            let (lower, upper) = (others[1], others[2]);
            let hand_descent = match knuckle_descents[f] {
                Some(k) => k.max(lower),
                None => upper,
            };
            descents[f] - hand_descent.max(0.0)
        });
        let levels: [f64; 5] = std::array::from_fn(|f| self.contact_level(Finger::ALL[f]));
        let (rearm_mm, release_mm) = (p.rearm_mm, p.release_mm);
        for (f, tip) in tips.iter().enumerate() {
            let h = self.keyboard.height(*tip);
            // the bottom of the last press, until the finger lifts from it
            if let Some(b) = self.bottom[f] {
                if h > b + rearm_mm || h > levels[f] + release_mm {
                    self.close_bottom(f);
                } else {
                    self.bottom[f] = Some(b.min(h));
                }
            }
        }
        let p = self.params.clone();
        for (f, tip) in tips.iter().enumerate() {
            let h = self.keyboard.height(*tip);
            // re-armed above the release height, or having risen `rearm_mm` from its lowest since the
            // last press (a tracked fingertip's height can be biased by millimetres)
            if h > levels[f] + p.release_mm || h > self.lowest[f] + p.rearm_mm {
                self.armed[f] = true;
            }
            self.lowest[f] = self.lowest[f].min(h);
            // (below by more than rounding: a tip held at the touch height itself hovers)
            if self.armed[f] && falling[f] && h < levels[f] + p.touch_mm - 1e-9 {
                let descent = own[f];
                let spaced = self.last_press[f].is_none_or(|l| frame >= l + p.min_interval_frames);
                let need = if f == Finger::Thumb.index() { p.thumb_min_descent_mm } else { p.min_descent_mm };
                if descent >= need && spaced {
                    candidates.push((f, descent));
                }
            }
        }
        let deepest = candidates.iter().map(|c| c.1).fold(0.0, f64::max);
        // another of the four fingers (not the thumb) came down on its own more than `descent` by the
        // simultaneous ratio this frame, touching or not: the finger was enslaved by its press
        let thumb = Finger::Thumb.index();
        let outdone = |f: usize, descent: f64| {
            f != thumb && (0..5).any(|g| g != f && g != thumb && descent < p.simultaneous_ratio * own[g])
        };
        // presses of the last frame take their key now, from the lower of the two fingertip positions
        // (a fingertip still coming down is not yet over the key it lands on), unless another finger's
        // contact in this frame shows the finger was dragged along by it, or another finger (not the
        // thumb, which moves apart from them) came down more than it by the ratio on its own, touching
        // or not: a finger enslaved by a neighbour's press, the neighbour's tip tracked short of the
        // surface
        for (f, here) in tips.iter().copied().enumerate() {
            let Some((at, tip, height, descent)) = self.pending[f].take() else { continue };
            let dragged = candidates
                .iter()
                .any(|&(g, d)| g != f && d >= p.simultaneous_ratio * deepest && descent < p.simultaneous_ratio * d);
            if dragged || outdone(f, descent) {
                continue;
            }
            let position = if self.keyboard.height(here) < height { here } else { tip };
            if let Some(key) = self.keyboard.key_within(position, p.edge_margin) {
                presses.push(KeyPress { frame: at, key, finger: Finger::ALL[f] });
            }
        }
        for (f, descent) in candidates {
            // nor one that another finger outdid on its own in this frame (as a press waiting for its
            // key can be found to be in the next: above)
            if descent < p.simultaneous_ratio * deepest || outdone(f, descent) {
                continue;
            }
            // a finger dragged down by one that pressed just before, and descended less, is not a press
            let dragged = (0..5).any(|g| {
                g != f
                    && self.last_press[g].is_some_and(|l| frame < l + p.min_interval_frames)
                    && self.last_descent[g] * p.simultaneous_ratio > descent
            });
            self.armed[f] = false;
            if dragged {
                continue;
            }
            self.last_press[f] = Some(frame);
            self.last_descent[f] = descent;
            self.lowest[f] = f64::INFINITY;
            let height = self.keyboard.height(tips[f]);
            self.close_bottom(f);
            if height.is_finite() {
                self.bottom[f] = Some(height);
            }
            self.pending[f] = Some((frame, tips[f], height, descent));
        }
        presses
    }

    /// The presses still waiting for their key (call at the end of a stream).
    pub fn finish(&mut self) -> Vec<KeyPress> {
        let mut presses = Vec::new();
        for f in 0..5 {
            if let Some((at, tip, _, _)) = self.pending[f].take()
                && let Some(key) = self.keyboard.key_within(tip, self.params.edge_margin)
            {
                presses.push(KeyPress { frame: at, key, finger: Finger::ALL[f] });
            }
        }
        presses
    }
}

/// Appends height `h` to a trajectory kept to its last `frames + 1` heights and returns how far it came
/// down over them (its highest less `h`).
fn descend(history: &mut Vec<f64>, h: f64, frames: usize) -> f64 {
    history.push(h);
    if history.len() > frames + 1 {
        history.remove(0);
    }
    history.iter().cloned().fold(f64::MIN, f64::max) - h
}

/// The knuckles [`KeyDetector::push_with_knuckles`] takes, from a hand's frames: the MCP joint centre
/// of each finger, thumb..little.
pub fn knuckles(frames: &mlfm_kinematics::HandFrames) -> [DVec3; 5] {
    let joints = frames.named_joints();
    let at = |name: &str| joints.iter().find(|(n, _)| *n == name).map_or(DVec3::NAN, |j| j.1);
    ["thumb_mcp", "index_mcp", "middle_mcp", "ring_mcp", "little_mcp"].map(at)
}

/// The text typed by a list of presses (in order).
pub fn typed_text(presses: &[KeyPress]) -> String {
    presses.iter().map(|p| p.key).collect()
}

/// Levenshtein distance between two strings (characters).
pub fn edit_distance(a: &str, b: &str) -> usize {
    let b: Vec<char> = b.chars().collect();
    let mut row: Vec<usize> = (0..=b.len()).collect();
    for (i, ca) in a.chars().enumerate() {
        let mut prev = row[0];
        row[0] = i + 1;
        for j in 0..b.len() {
            let cur = row[j + 1];
            row[j + 1] = if ca == b[j] { prev } else { 1 + prev.min(row[j]).min(row[j + 1]) };
            prev = cur;
        }
    }
    row[b.len()]
}

/// Character error rate of `typed` against `truth`: edit distance over the truth's length.
pub fn character_error_rate(typed: &str, truth: &str) -> f64 {
    let n = truth.chars().count();
    if n == 0 {
        return if typed.is_empty() { 0.0 } else { 1.0 };
    }
    edit_distance(typed, truth) as f64 / n as f64
}

/// The touch-typing finger of a key for a right hand that types the whole layout: columns of the
/// right half by the standard assignment (index y/u h/j n/m, middle i k ,, ring o l ., little p ; /),
/// the left half mirrored (the hand moves over it), space with the thumb. `None` off the layout.
pub fn finger_for_key(key: char) -> Option<Finger> {
    let key = key.to_ascii_lowercase();
    if key == ' ' {
        return Some(Finger::Thumb);
    }
    let column = ROWS.iter().find_map(|(chars, _, _)| chars.chars().position(|c| c == key))?;
    Some(match column {
        0 | 9 => Finger::Little,
        1 | 8 => Finger::Ring,
        2 | 7 => Finger::Middle,
        _ => Finger::Index,
    })
}

#[cfg(test)]
#[allow(clippy::unwrap_used)]
mod tests {
    use super::*;

    fn flat() -> Keyboard {
        Keyboard::new(19.05, DVec3::new(-100.0, 0.0, 500.0), DVec3::X, DVec3::Y).unwrap()
    }

    #[test]
    fn key_cells_round_trip() {
        let kb = flat();
        for c in key_cells() {
            let p = kb.key_center(c.key).unwrap();
            assert_eq!(kb.key_at(p), Some(c.key));
            assert!(kb.height(p).abs() < 1e-9);
        }
        assert_eq!(kb.key_at(kb.origin + DVec3::new(-30.0, 0.0, 0.0)), None);
        // just past the right end of the top row (where '[' would be): 'p' with the edge margin
        let past_p = kb.key_center('p').unwrap() + DVec3::X * (0.8 * kb.pitch_mm);
        assert_eq!(kb.key_at(past_p), None);
        assert_eq!(kb.key_within(past_p, 0.5), Some('p'));
        assert_eq!(kb.key_within(past_p + DVec3::X * kb.pitch_mm, 0.5), None);
        // inside a cell the margin changes nothing
        assert_eq!(kb.key_within(kb.key_center('g').unwrap(), 0.5), Some('g'));
        let parsed = Keyboard::parse_json(&kb.to_json()).unwrap();
        assert!((parsed.origin - kb.origin).length() < 1e-9);
    }

    #[test]
    fn bad_keyboard_json_is_explained() {
        let bad = r#"{"layout": "ansi-qwerty", "pitch_mm": 19.05, "origin_mm": [0,0,1], "row_dir": [1,0,0], "col_dir": [1,0.1,0]}"#;
        assert!(Keyboard::parse_json(bad).unwrap_err().contains("orthogonal"));
        assert!(Keyboard::parse_json("{").unwrap_err().contains("JSON"));
        assert!(Keyboard::parse_json(r#"{"layout": "dvorak"}"#).unwrap_err().contains("dvorak"));
    }

    #[test]
    fn cer_counts_edits() {
        assert_eq!(edit_distance("hello", "hallo"), 1);
        assert_eq!(edit_distance("", "abc"), 3);
        assert!((character_error_rate("helo world", "hello world") - 1.0 / 11.0).abs() < 1e-12);
    }
}
