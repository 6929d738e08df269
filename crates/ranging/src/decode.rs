//! Decoding a colour-stripe capture from the image and the rig alone. Vertical stripes are read along
//! image rows (a horizontal baseline makes them the epipolar direction to first order), horizontal
//! stripes along image columns (a vertical baseline): the steps below say "row" for a line of either.
//!
//! 1. **Colour classification robust to albedo and crosstalk**: undo the camera gamma and, for a rig
//!    with a calibrated crosstalk ([`crate::calibrate_crosstalk`]), the mixing of the projector's
//!    primaries in the camera's channels (its inverse, negative parts clipped); divide each
//!    pixel by its brightest channel (the surface's albedo and the light's falloff scale all channels
//!    alike), and threshold each channel at half: one of the seven binary colours. Pixels whose
//!    brightest channel is under `min_signal` (shadow, black outside the slide), or whose colour the
//!    slide never shows (a blurred mix at a stripe edge), are unknown.
//! 2. **Segments**: runs of one colour along a row, split at the colour edges; runs shorter than
//!    `min_run_px` are dropped (blur mixes colours at edges).
//! 3. **Stripe identity by windows and votes**: every `window` consecutive segments whose colours form
//!    a window of the pattern (unique by construction) vote for their stripe indices; a segment takes
//!    the index most windows give it. A missing, occluded or misread stripe only spoils the windows
//!    that contain it; the others still vote. With [`DecodeParams::propagate_identities`], runs no
//!    window identifies (a finger narrower than a window) take the index of the overlapping run of
//!    their colour in the row above or below, in a pass down and a pass up (stripes run along
//!    columns). (In place of Zhang et al.'s multi-pass
//!    dynamic programming: the windows are unique, so a vote needs no search; consecutive runs must
//!    be consecutive stripes for an edge, checked next.)
//! 4. **Edges to sub-pixel**: between consecutive segments whose indices are consecutive stripes, the
//!    colour edge lies where the colour changes fastest — the peak of the colour gradient, refined by a
//!    parabola through its three samples; its projector coordinate is the stripe edge's.
//! 5. **Triangulation**: each edge through [`Rig::triangulate`] (distortion handled) to z-depth,
//!    written at its pixel; pixels between two edges of one surface (depths within `max_step_mm`)
//!    are interpolated with a lower confidence.
//! 6. **Along the stripes**: short gaps left between decoded pixels down a stripe (a line whose runs
//!    were misread) are interpolated from the pixels above and below on one surface, with the
//!    lowest confidence ([`DecodeParams::fill_along_stripes`]).

use glam::{DVec2, DVec3};
use rayon::prelude::*;

use crate::{Orientation, Rig, Undistorted};

/// Settings of [`decode`].
#[derive(Debug, Clone, PartialEq)]
pub struct DecodeParams {
    /// Camera gamma to undo.
    pub gamma: f64,
    /// Least brightest-channel value (linear, 0–1) that counts as lit.
    pub min_signal: f64,
    /// Shortest colour run kept (px; at least 2 is used: a single pixel between two colours is their
    /// blurred mix, and the edge search assumes runs of two pixels or more).
    pub min_run_px: usize,
    /// Window length read (longer where the pattern repeats windows of this length).
    pub window: usize,
    /// Depth range searched (mm).
    pub z_range: (f64, f64),
    /// Neighbouring edges further apart in depth are not interpolated between (mm).
    pub max_step_mm: f64,
    /// How runs get their stripe identities.
    pub identity: Identity,
    /// `(pixels, mm)`: gaps of at most this many pixels without depth along the stripes (across the
    /// lines) between two decoded pixels at most this far apart in depth are interpolated
    /// (confidence [`FILLED_CONFIDENCE`]); 0 pixels: off.
    pub fill_along_stripes: (usize, f64),
    /// A run no window identified takes the identity of the overlapping run of its colour in the
    /// row above or below. Off by default since the fill along the stripes: half of the pixels it
    /// added were more than 5 mm off (docs/RANGING.md).
    pub propagate_identities: bool,
    /// Decode the rows on rayon's threads (the same output).
    pub parallel: bool,
}

/// How [`decode`] identifies the stripes of a row's colour runs.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Identity {
    /// Votes of the pattern's unique windows, short groups by depth (module documentation).
    Windows,
    /// Zhang, Curless & Seitz's multi-pass dynamic programming (3DPVT 2002), in the discrete form
    /// of a classified capture: the row's runs aligned to the pattern's stripes in order, a run
    /// matching a stripe of its colour, each match that continues a chain of adjacent runs on
    /// consecutive stripes scoring +1 and each chain's start −0.5; the best monotonic alignment, then
    /// again on the runs left over (a surface out of order: a finger before the desk), three passes.
    /// For comparison (docs/RANGING.md); not the default.
    MultiPassDp,
}

impl Default for DecodeParams {
    fn default() -> Self {
        DecodeParams {
            gamma: 2.2,
            min_signal: 0.06,
            min_run_px: 2,
            window: 4,
            z_range: (150.0, 2000.0),
            max_step_mm: 15.0,
            identity: Identity::Windows,
            fill_along_stripes: (6, 5.0),
            propagate_identities: false,
            parallel: false,
        }
    }
}

/// A decoded depth map.
#[derive(Debug, Clone, PartialEq)]
pub struct Decoded {
    /// z-depth (mm), 0 where unknown.
    pub depth: Vec<f32>,
    /// Confidence 0–1: 1 at a triangulated edge, 0.5 interpolated between two edges, 0.4 extrapolated
    /// beyond a surface's last edge, [`FILLED_CONFIDENCE`] (0.3) interpolated along a stripe, 0 unknown.
    pub confidence: Vec<f32>,
    /// Stripe index per pixel, -1 unknown.
    pub stripe: Vec<i32>,
}

/// The binary colour (bit 0 red, 1 green, 2 blue) of a linear RGB value, `None` if too dark.
fn classify(c: [f64; 3], min_signal: f64) -> Option<u8> {
    let max = c[0].max(c[1]).max(c[2]);
    if max < min_signal {
        return None;
    }
    Some((0..3).filter(|k| c[*k] / max > 0.5).map(|k| 1u8 << k).sum())
}

fn code_of(rgb: [u8; 3]) -> u8 {
    (0..3).filter(|k| rgb[*k] >= 128).map(|k| 1u8 << k).sum()
}

/// Buffers reused from row to row (one set per thread).
#[derive(Default)]
struct RowScratch {
    /// Each pixel's colour class.
    classes: Vec<u8>,
    /// A bit per pixel where the class changes.
    changes: Vec<u64>,
    /// Per run, the first stripe of the window starting there.
    starts: Vec<u32>,
    /// Per run, the index of the edge with the next run (u32::MAX: none).
    pair_edges: Vec<u32>,
    /// The row's edges: (x, depth).
    edges: Vec<(f64, f64)>,
    /// The row in linear light.
    lin: Vec<[f64; 3]>,
    /// The colour gradient along the row.
    gradient: Vec<f64>,
}

/// One colour run along a row.
#[derive(Debug, Clone, Copy)]
struct Run {
    /// First pixel and one past the last.
    start: usize,
    end: usize,
    /// Binary colour.
    color: u8,
    /// Stripe index, once known.
    index: Option<usize>,
}

/// Votes for a run's stripe index: (index, votes). A run lies in at most `window` windows, so it
/// gets at most that many distinct indices; beyond [`VOTES`] of them (windows longer than that) the
/// later ones are dropped.
#[derive(Default, Clone, Copy)]
struct Votes {
    len: u8,
    items: [(u32, u32); VOTES],
}

const VOTES: usize = 8;

impl Votes {
    fn add(&mut self, index: usize) {
        let items = &mut self.items[..self.len as usize];
        match items.iter_mut().find(|(i, _)| *i as usize == index) {
            Some(v) => v.1 += 1,
            None if (self.len as usize) < VOTES => {
                self.items[self.len as usize] = (index as u32, 1);
                self.len += 1;
            }
            None => {}
        }
    }

    /// The most voted index (the first among equals).
    fn best(&self) -> Option<usize> {
        let mut best: Option<(u32, u32)> = None;
        for &(i, n) in &self.items[..self.len as usize] {
            if best.is_none_or(|b| n > b.1) {
                best = Some((i, n));
            }
        }
        best.map(|b| b.0 as usize)
    }
}

/// The pattern's windows of `n` colours (3 bits each, packed) → their first stripe: a direct table
/// for windows of up to 18 bits, a hash map beyond.
enum WindowIndex {
    Table(Vec<u32>),
    Map(std::collections::HashMap<u64, usize>),
}

impl WindowIndex {
    fn new(codes: &[u8], n: usize) -> WindowIndex {
        let keys = codes.windows(n).map(|win| pack(win.iter().copied()));
        if 3 * n <= 18 {
            let mut table = vec![u32::MAX; 1 << (3 * n)];
            for (i, key) in keys.enumerate() {
                table[key as usize] = i as u32;
            }
            WindowIndex::Table(table)
        } else {
            WindowIndex::Map(keys.enumerate().map(|(i, key)| (key, i)).collect())
        }
    }

    fn get(&self, key: u64) -> Option<usize> {
        match self {
            WindowIndex::Table(t) => t.get(key as usize).filter(|i| **i != u32::MAX).map(|i| *i as usize),
            WindowIndex::Map(m) => m.get(&key).copied(),
        }
    }
}

/// Triangulation of camera pixels with stripe edges: each edge's plane built once per decode when
/// the projector has no distortion (the same arithmetic as [`Rig::triangulate`]), else through it.
struct EdgePlanes<'a> {
    rig: &'a Rig,
    z_range: (f64, f64),
    /// per edge `i` (between stripes `i − 1` and `i`), its plane; empty with projector distortion
    planes: Vec<(DVec3, f64)>,
    /// The camera has no distortion: a pixel's ray in closed form.
    pinhole_camera: bool,
    /// `(1 / fx, 1 / fy)` of the camera.
    inverse_focal: (f64, f64),
}

impl<'a> EdgePlanes<'a> {
    fn new(rig: &'a Rig, z_range: (f64, f64)) -> EdgePlanes<'a> {
        let planes = if rig.projector.distortion.iter().all(|k| *k == 0.0) {
            (0..=rig.pattern.colors.len()).map(|i| rig.coordinate_plane(rig.pattern.edge(i))).collect()
        } else {
            Vec::new()
        };
        let pinhole_camera = rig.camera.distortion == [0.0; 5];
        let inverse_focal = (1.0 / rig.camera.fx, 1.0 / rig.camera.fy);
        EdgePlanes { rig, z_range, planes, pinhole_camera, inverse_focal }
    }

    /// The depth of camera pixel `pixel` on edge `i`'s plane: in closed form for a camera without
    /// distortion (what [`crate::Device::ray`] and [`Rig::on_plane`] compute, with the plane's and
    /// the projector's products affine along the line: [`EdgePlanes::along_form`]); with
    /// distortion, the ray undistorted by Newton's method started from `near` (the last edge's
    /// along the line, [`crate::Device::normalise_along`], updated here).
    ///
    /// The pixel is at `along` on line `line` of `lines`; `across` is [`EdgePlanes::line_term`] of
    /// that line (the division the whole line shares, done once per line).
    #[inline(always)]
    fn depth(
        &self,
        lines: Lines,
        along: f64,
        line: usize,
        across: f64,
        i: usize,
        near: &mut Option<Undistorted>,
    ) -> Option<f64> {
        let m = &self.rig.projector_from_camera;
        // the projector's z of a camera point: this row of the transform
        let to_projector_z = DVec3::new(m.matrix3.x_axis.z, m.matrix3.y_axis.z, m.matrix3.z_axis.z);
        if self.pinhole_camera
            && let Some(&(normal, d)) = self.planes.get(i)
        {
            // `normal · ray` and `to_projector_z · ray` are affine in `along` along a line: no
            // division for the ray
            let denominator = self.along_form(normal, lines, across, along);
            if denominator.abs() <= 1e-12 {
                return None;
            }
            let z = d / denominator;
            let in_front = z * self.along_form(to_projector_z, lines, across, along) + m.translation.z > 1e-9;
            return (z >= self.z_range.0 && z <= self.z_range.1 && in_front).then_some(z);
        }
        let camera = &self.rig.camera;
        let ray = if self.pinhole_camera {
            // (pixel.x − cx) / fx − skew · ny and ny = (pixel.y − cy) / fy, one of them the line's
            if lines.transposed {
                let ny = (along - camera.cy) / camera.fy;
                DVec3::new(across - camera.skew * ny, ny, 1.0)
            } else {
                let ny = across;
                DVec3::new((along - camera.cx) / camera.fx - camera.skew * ny, ny, 1.0)
            }
        } else {
            let n = camera.normalise_along(lines.pixel(along, line), near);
            DVec3::new(n.x, n.y, 1.0)
        };
        let Some(&(normal, d)) = self.planes.get(i) else {
            return self
                .rig
                .triangulate_ray(ray, self.rig.pattern.edge(i), self.z_range.0, self.z_range.1)
                .map(|p| p.z);
        };
        let denominator = normal.dot(ray);
        if denominator.abs() <= 1e-12 {
            return None;
        }
        let z = d / denominator;
        let in_front = to_projector_z.dot(ray * z) + m.translation.z > 1e-9;
        (z >= self.z_range.0 && z <= self.z_range.1 && in_front).then_some(z)
    }

    /// `v · (x, y, 1)` for the undistorted ray `(x, y, 1)` of the pixel at `along` on a line whose
    /// [`EdgePlanes::line_term`] is `across` (camera without distortion), as `α · along + β`: with
    /// the reciprocals of the focal lengths, no division.
    #[inline(always)]
    fn along_form(&self, v: DVec3, lines: Lines, across: f64, along: f64) -> f64 {
        let camera = &self.rig.camera;
        if lines.transposed {
            // x = across − skew · y, y = (along − cy) / fy
            let a = (v.y - v.x * camera.skew) * self.inverse_focal.1;
            a * along + (v.x * across + v.z - a * camera.cy)
        } else {
            // x = (along − cx) / fx − skew · y, y = across
            let a = v.x * self.inverse_focal.0;
            a * along + ((v.y - v.x * camera.skew) * across + v.z - a * camera.cx)
        }
    }

    /// The part of a pixel's normalised coordinates that a whole line shares (camera without
    /// distortion): `(y − cy) / fy` of an image row, `(x − cx) / fx` of an image column.
    fn line_term(&self, lines: Lines, line: usize) -> f64 {
        let camera = &self.rig.camera;
        if lines.transposed { (line as f64 - camera.cx) / camera.fx } else { (line as f64 - camera.cy) / camera.fy }
    }

    /// The camera-frame point of an undistorted camera ray (`(x, y, 1)`) on edge `i`'s plane, within
    /// the depth range.
    fn triangulate_ray(&self, ray: DVec3, i: usize) -> Option<DVec3> {
        match self.planes.get(i) {
            Some(plane) => self.rig.on_plane(ray, *plane, self.z_range.0, self.z_range.1),
            None => self.rig.triangulate_ray(ray, self.rig.pattern.edge(i), self.z_range.0, self.z_range.1),
        }
    }
}

/// `x.round()` for `x ≥ 0` (halves up) as an index, without the library call `round` compiles to on
/// x86-64 before SSE4.1; `x + 0.5` is exact for the pixel coordinates this takes.
fn round_up_half(x: f64) -> usize {
    // through i64: one conversion instruction, where one to usize takes several
    (x + 0.5) as i64 as usize
}

/// Colours (3 bits each) packed into a key, the first in the highest bits.
fn pack(colors: impl Iterator<Item = u8>) -> u64 {
    colors.fold(0u64, |key, c| key << 3 | c as u64)
}

/// Per brightest byte `m` of a pixel: the least byte whose linear value exceeds half of `m`'s (a
/// channel at or above it counts as lit, as [`classify`] decides), and whether `m` is lit at all.
fn byte_thresholds(table: &[f64], min_signal: f64) -> [(u8, bool); 256] {
    let mut out = [(0u8, false); 256];
    // for an increasing table (any positive gamma) the least passing byte only moves up with m (a
    // brighter maximum needs a brighter channel): the search for each m starts where the last ended
    let increasing = table.windows(2).all(|p| p[0] < p[1]);
    let mut t = 0;
    for m in 0..256 {
        let max = table[m];
        let lit = max >= min_signal;
        // classify: c / max > 0.5; the table is increasing, so the bytes that pass form a tail
        let from = if increasing { t } else { 0 };
        t = (from..256).find(|&v| table[v] / max > 0.5).unwrap_or(256);
        out[m] = (t.min(255) as u8, lit && t < 256);
    }
    out
}

/// The lines a capture is decoded along: image rows for vertical stripes, image columns for
/// horizontal ones (the decoder then works on the transposed image).
#[derive(Debug, Clone, Copy)]
struct Lines {
    /// Pixels per line.
    len: usize,
    /// Lines.
    count: usize,
    /// Lines are image columns.
    transposed: bool,
}

impl Lines {
    /// The image pixel at position `along` of line `line`.
    fn pixel(&self, along: f64, line: usize) -> DVec2 {
        if self.transposed { DVec2::new(line as f64, along) } else { DVec2::new(along, line as f64) }
    }
}

/// `src` (`w` wide, `h` tall, row-major) transposed: `h` wide, `w` tall.
fn transpose<T: Copy + Default>(src: &[T], w: usize, h: usize) -> Vec<T> {
    let mut out = vec![T::default(); w * h];
    // in tiles, so that both sides stay in cache
    const TILE: usize = 32;
    for y0 in (0..h).step_by(TILE) {
        for x0 in (0..w).step_by(TILE) {
            for y in y0..(y0 + TILE).min(h) {
                for x in x0..(x0 + TILE).min(w) {
                    out[x * h + y] = src[y * w + x];
                }
            }
        }
    }
    out
}

/// Decodes an 8-bit RGB capture (`rgb`, the rig camera's size) to z-depth. Vertical stripes are read
/// along image rows, horizontal ones along columns (a vertical baseline); the rig's colour crosstalk
/// ([`Rig::color_crosstalk`], from [`crate::calibrate_crosstalk`]), when it has one, is undone first.
pub fn decode(rig: &Rig, rgb: &[[u8; 3]], params: &DecodeParams) -> Result<Decoded, String> {
    let (w, h) = (rig.camera.width, rig.camera.height);
    if rgb.len() != w * h {
        return Err(format!("the image has {} pixels, the rig's camera {}×{}", rgb.len(), w, h));
    }
    match rig.pattern.orientation {
        Orientation::Vertical => Ok(decode_lines(rig, rgb, Lines { len: w, count: h, transposed: false }, params)),
        Orientation::Horizontal => {
            let lines = Lines { len: h, count: w, transposed: true };
            let decoded = decode_lines(rig, &transpose(rgb, w, h), lines, params);
            Ok(Decoded {
                depth: transpose(&decoded.depth, h, w),
                confidence: transpose(&decoded.confidence, h, w),
                stripe: transpose(&decoded.stripe, h, w),
            })
        }
    }
}

/// [`decode`] along `lines` of `rgb` (one line after the other, `lines.len` pixels each); the output
/// in the same layout.
fn decode_lines(rig: &Rig, rgb: &[[u8; 3]], lines: Lines, params: &DecodeParams) -> Decoded {
    let (w, h) = (lines.len, lines.count);
    // the window read: the one asked for, or longer where the pattern repeats windows of that length
    // (a user's colour list validated with a longer window)
    let mut n = params.window.max(2);
    while n < rig.pattern.colors.len() && rig.pattern.validate(n).is_err() {
        n += 1;
    }
    let codes: Vec<u8> = rig.pattern.colors.iter().map(|c| code_of(*c)).collect();
    let used: u16 = codes.iter().map(|c| 1u16 << c).fold(0, |a, b| a | b);
    let windows = WindowIndex::new(&codes, n);
    // gamma undone by table: 256 values
    let table: [f64; 256] = std::array::from_fn(|v| (v as f64 / 255.0).powf(params.gamma));
    // the projector's colour from the camera's: the crosstalk undone (negative parts are noise)
    let unmix = rig.color_crosstalk.map(|m| m.inverse());
    let linear = |p: [u8; 3]| {
        let c = [table[p[0] as usize], table[p[1] as usize], table[p[2] as usize]];
        match unmix {
            None => c,
            Some(u) => (u * glam::DVec3::from_array(c)).max(glam::DVec3::ZERO).to_array(),
        }
    };
    // without a crosstalk to undo, a pixel's class follows from its bytes alone: the brightest byte
    // and a threshold per brightest byte (the same decision as `classify` on the linear values)
    let thresholds = class_thresholds(&table, params.min_signal);
    // a colour the slide never shows is a blurred transition between two stripes: unknown (0; no
    // pixel classifies as 0, black, since its brightest channel always passes)
    let shown = shown_classes(used);
    // the same thresholds as one ratio, where one reproduces them (a power-law gamma)
    let ratio = threshold_ratio(&thresholds);
    // with a crosstalk to undo, from the linear values
    let class_unmixed = |p: [u8; 3]| classify(linear(p), params.min_signal).map_or(0, |c| shown[c as usize]);
    let mut out = Decoded { depth: vec![0.0; w * h], confidence: vec![0.0; w * h], stripe: vec![-1; w * h] };
    let min_run = params.min_run_px.max(2);
    let key_mask = if 3 * n >= 64 { u64::MAX } else { (1u64 << (3 * n)) - 1 };
    let centre = |i: usize| rig.pattern.edge(i) + 0.5 * rig.pattern.stripe_width_px as f64;
    let edges = EdgePlanes::new(rig, params.z_range);
    // each row's colour runs and their stripe identities (rows apart)
    let runs_of_row = |y: usize, scratch: &mut RowScratch, runs: &mut Vec<Run>| {
        let RowScratch { classes, changes, starts, .. } = scratch;
        let row = &rgb[y * w..(y + 1) * w];
        // each pixel's colour, then a bit per pixel where it differs from the one before (without a
        // branch per pixel: stripes change every few pixels), then the runs between those bits
        classes.clear();
        // (the crosstalk's branch outside the loop)
        if let (None, Some((ratio, dark))) = (unmix, ratio) {
            classes_by_ratio(row, ratio, dark, used as u8, classes);
        } else if unmix.is_none() {
            classes_by_table(row, &thresholds, &shown, classes);
        } else {
            classes.extend(row.iter().map(|p| class_unmixed(*p)));
        }
        changes.clear();
        changes.extend((0..w.div_ceil(64)).map(|k| {
            let (lo, hi) = (64 * k, (64 * k + 64).min(w));
            let from = lo.max(1);
            // a byte per pixel (a loop the compiler vectorises), then eight bytes of 0 or 1 packed
            // into eight bits by one multiplication (byte i lands on bit 56 + i, no carries)
            let mut differs = [0u8; 64];
            let (now, before) = (&classes[from..hi], &classes[from - 1..hi - 1]);
            for ((d, a), b) in differs[from - lo..hi - lo].iter_mut().zip(now).zip(before) {
                *d = (a != b) as u8;
            }
            differs.chunks_exact(8).enumerate().fold(0u64, |bits, (g, bytes)| {
                let x = u64::from_le_bytes(bytes.try_into().unwrap_or([0; 8]));
                bits | (x.wrapping_mul(0x0102_0408_1020_4080) >> 56) << (8 * g)
            })
        }));
        // (at most a run per change and one more: allocated once)
        runs.clear();
        runs.reserve(changes.iter().map(|word| word.count_ones() as usize).sum::<usize>() + 1);
        let mut start = 0;
        let mut close = |end: usize, start: usize| {
            let color = classes[start];
            if color != 0 && end - start >= min_run {
                runs.push(Run { start, end, color, index: None });
            }
        };
        for (word_index, word) in changes.iter().enumerate() {
            let mut word = *word;
            while word != 0 {
                let x = word_index * 64 + word.trailing_zeros() as usize;
                close(x, start);
                start = x;
                word &= word - 1;
            }
        }
        if w > 0 {
            close(w, start);
        }
        if params.identity == Identity::MultiPassDp {
            multi_pass_dp(&codes, runs);
            return;
        }
        // votes: run k at position j of a window starting at stripe i is stripe i + j
        // the first stripe of the window of runs starting at each run, u32::MAX for none; a window
        // must be contiguous: no gap wider than a few pixels between its runs (the key and the
        // contiguous stretch roll along the row)
        starts.clear();
        starts.resize(runs.len(), u32::MAX);
        let (mut key, mut stretch) = (0u64, 0usize);
        for k in 0..runs.len() {
            key = (key << 3 | runs[k].color as u64) & key_mask;
            stretch = if k > 0 && runs[k].start <= runs[k - 1].end + 3 { stretch + 1 } else { 1 };
            if stretch >= n
                && let Some(i) = windows.get(key)
            {
                starts[k + 1 - n] = i as u32;
            }
        }
        // run r is stripe i + (r − k) of each window starting at run k that holds it; in the order
        // of the windows, the first among equals kept
        for (r, run) in runs.iter_mut().enumerate() {
            let lo = (r + 1).saturating_sub(n);
            let candidates = starts[lo..=r]
                .iter()
                .enumerate()
                .filter(|(_, start)| **start != u32::MAX)
                .map(|(j, start)| *start as usize + r - (lo + j));
            // most runs' windows all agree: their index without the tally
            let mut agreed = candidates.clone();
            let first = agreed.next();
            if agreed.all(|i| Some(i) == first) {
                run.index = first;
                continue;
            }
            let mut votes = Votes::default();
            for i in candidates {
                votes.add(i);
            }
            run.index = votes.best();
        }
        identify_short_groups(rig, &edges, lines, &codes, runs, y, centre, params);
    };
    // every row's runs first where identities go from row to row; else each row's runs are read
    // just before its depths (below), with its pixels still in cache
    let runs_of = |scratch: &mut RowScratch, y: usize| {
        let mut runs = Vec::new();
        runs_of_row(y, scratch, &mut runs);
        runs
    };
    let mut rows: Vec<Vec<Run>> = match (params.propagate_identities, params.parallel) {
        (false, _) => Vec::new(),
        (true, true) => (0..h).into_par_iter().map_init(RowScratch::default, runs_of).collect(),
        (true, false) => {
            let mut scratch = RowScratch::default();
            (0..h).map(|y| runs_of(&mut scratch, y)).collect()
        }
    };
    // stripes run along columns: a run still unknown takes the index of the run of its colour that
    // overlaps it in the row above, or below (down, then up), when asked
    let passes = if params.propagate_identities { 2 } else { 0 };
    for pass in 0..passes {
        let order: Vec<usize> = if pass == 0 { (1..h).collect() } else { (0..h.saturating_sub(1)).rev().collect() };
        for y in order {
            let from = if pass == 0 { y - 1 } else { y + 1 };
            let (before, after) = if from < y { rows.split_at_mut(y) } else { rows.split_at_mut(from) };
            let (src, dst) = if from < y { (&before[from], &mut after[0]) } else { (&after[0], &mut before[y]) };
            for k in 0..dst.len() {
                let run = dst[k];
                if run.index.is_some() {
                    continue;
                }
                let Some(index) = src.iter().find_map(|s| {
                    let overlap = run.end.min(s.end).saturating_sub(run.start.max(s.start));
                    (s.color == run.color && 2 * overlap >= (run.end - run.start).min(s.end - s.start))
                        .then_some(s.index)
                        .flatten()
                }) else {
                    continue;
                };
                // an adjacent identified run of this row must be the neighbouring stripe (else the run
                // above belongs to another surface: a finger over the desk)
                let left = (k > 0 && dst[k - 1].end + 3 >= run.start).then(|| dst[k - 1].index).flatten();
                let right = (k + 1 < dst.len() && run.end + 3 >= dst[k + 1].start).then(|| dst[k + 1].index).flatten();
                if left.is_some_and(|l| l + 1 != index) || right.is_some_and(|r| r != index + 1) {
                    continue;
                }
                dst[k].index = Some(index);
            }
        }
    }
    let edge_planes = &edges;
    // each row's edges triangulated, the depths between and beyond them (rows apart)
    let depth_of_row = |y: usize, runs: &[Run], out: (&mut [f32], &mut [f32], &mut [i32]), scratch: &mut RowScratch| {
        let (depth_row, confidence_row, stripe_row) = out;
        let RowScratch { edges, lin, gradient, pair_edges, .. } = scratch;
        let row = &rgb[y * w..(y + 1) * w];
        for r in runs {
            if let Some(i) = r.index {
                stripe_row[r.start..r.end].fill(i as i32);
            }
        }
        // edges between consecutive stripes
        edges.clear();
        // the colour gradient along the row (central differences of linear light, 0 at the ends)
        gradient.resize(w, 0.0);
        if let Some(g) = gradient.first_mut() {
            *g = 0.0;
        }
        if let Some(g) = gradient.last_mut() {
            *g = 0.0;
        }
        let inner = gradient.get_mut(1..w.saturating_sub(1)).unwrap_or_default();
        if unmix.is_none() {
            // linear light is a table look-up per byte: no row of it needed, each pixel's looked up
            // once and kept for the gradient two pixels on
            let lin = |p: [u8; 3]| [table[p[0] as usize], table[p[1] as usize], table[p[2] as usize]];
            if let [first, second, rest @ ..] = row {
                let (mut a, mut m) = (lin(*first), lin(*second));
                for (g, p) in inner.iter_mut().zip(rest) {
                    let b = lin(*p);
                    *g = (b[0] - a[0]).abs() + (b[1] - a[1]).abs() + (b[2] - a[2]).abs();
                    (a, m) = (m, b);
                }
            }
        } else {
            lin.clear();
            lin.extend(row.iter().map(|p| linear(*p)));
            for (g, pair) in inner.iter_mut().zip(lin.windows(3)) {
                let (a, b) = (pair[0], pair[2]);
                *g = (b[0] - a[0]).abs() + (b[1] - a[1]).abs() + (b[2] - a[2]).abs();
            }
        }
        let grad = |x: usize| gradient[x];
        // the last edge's undistorted ray: where the next one's undistortion starts
        let mut near: Option<Undistorted> = None;
        let across = edge_planes.line_term(lines, y);
        pair_edges.clear();
        pair_edges.resize(runs.len(), u32::MAX);
        for (k, pair) in runs.windows(2).enumerate() {
            let (Some(a), Some(b)) = (pair[0].index, pair[1].index) else { continue };
            if b != a + 1 || pair[1].start > pair[0].end + 3 {
                continue;
            }
            // the fastest colour change between the two runs: from the first's last pixel to the
            // second's first (a wider search reaches the next edge when stripes are 2–3 px wide)
            let (lo, hi) = (pair[0].end.saturating_sub(1).max(1), pair[1].start.min(w - 2));
            // (the last of equal maxima)
            let (mut peak, mut g_peak) = (lo, grad(lo));
            for x in lo + 1..=hi {
                // (selects, not a branch: which of two or three pixels wins is a coin toss)
                let g = grad(x);
                let later = g >= g_peak;
                peak = if later { x } else { peak };
                g_peak = if later { g } else { g_peak };
            }
            let (g0, g1, g2) = (grad(peak.saturating_sub(1)), g_peak, grad(peak + 1));
            let denom = g0 - 2.0 * g1 + g2;
            let shift = if denom.abs() > 1e-12 { (0.5 * (g0 - g2) / denom).clamp(-0.5, 0.5) } else { 0.0 };
            let xe = peak as i64 as f64 + shift;
            if let Some(z) = edge_planes.depth(lines, xe, y, across, b, &mut near) {
                pair_edges[k] = edges.len() as u32;
                edges.push((xe, z));
                let xi = round_up_half(xe.max(0.0)).min(w - 1);
                depth_row[xi] = z as f32;
                confidence_row[xi] = 1.0;
            }
        }
        // beyond the last edge of a surface, over the rest of that run (a hand's outline, a shadow's):
        // extrapolate along the slope of the last two edges of the surface (flat after a single one)
        // and the bend of the last three
        let same_surface = |a: (f64, f64), b: (f64, f64)| (a.1 - b.1).abs() <= params.max_step_mm && b.0 - a.0 <= 12.0;
        for (k, r) in runs.iter().enumerate() {
            if r.index.is_none() {
                continue;
            }
            // the edge with the run before is this run's left end, the one with the run after its
            // right end (each on its side of the run's middle): an edge can lie a pixel or two past
            // the run, where a blurred mix of the two colours separates them
            let mid = 0.5 * (r.start + r.end) as i64 as f64;
            let before = k.checked_sub(1).map_or(u32::MAX, |j| pair_edges[j]);
            let [left, right] = [before, pair_edges[k]].map(|e| (e != u32::MAX).then_some(e as usize));
            let left = left.filter(|e| edges[*e].0 < mid);
            let right = right.filter(|e| edges[*e].0 >= mid);
            let slope = |k: usize, towards: isize| {
                let j = k as isize - towards;
                if j >= 0 && (j as usize) < edges.len() {
                    let (a, b) = (edges[k], edges[j as usize]);
                    let (a, b) = if a.0 < b.0 { (a, b) } else { (b, a) };
                    if same_surface(a, b) {
                        return (b.1 - a.1) / (b.0 - a.0).max(1e-6);
                    }
                }
                0.0
            };
            // the bend of the last three edges of the surface: Newton's second divided difference,
            // with the abscissa of the second-last edge (none with fewer than three): a straight
            // extrapolation to an outline stays in front of a surface curving away from the camera
            // (a bend held to one sign was biased on a plane; both signs are not)
            let bend = |k: usize, towards: isize| -> (f64, f64) {
                let (j1, j2) = (k as isize - towards, k as isize - 2 * towards);
                let at = |j: isize| (j >= 0 && (j as usize) < edges.len()).then(|| edges[j as usize]);
                let (Some(e1), Some(e2)) = (at(j1), at(j2)) else { return (0.0, 0.0) };
                let e0 = edges[k];
                let one_surface = |a: (f64, f64), b: (f64, f64)| {
                    let (a, b) = if a.0 < b.0 { (a, b) } else { (b, a) };
                    same_surface(a, b)
                };
                if !one_surface(e0, e1) || !one_surface(e1, e2) {
                    return (0.0, 0.0);
                }
                let f01 = (e1.1 - e0.1) / (e1.0 - e0.0);
                let f12 = (e2.1 - e1.1) / (e2.0 - e1.0);
                let c = (f12 - f01) / (e2.0 - e0.0);
                if c.is_finite() { (c, e1.0) } else { (0.0, 0.0) }
            };
            let mut fill = |from: (f64, f64), s: f64, (c, x1): (f64, f64), xs: std::ops::Range<usize>| {
                for x in xs {
                    // (a steep slope carried over a few pixels can leave the depth range: no depth)
                    // (through i64: one conversion instruction, where one from usize takes several)
                    let xf = x as i64 as f64;
                    let z = from.1 + s * (xf - from.0) + c * (xf - from.0) * (xf - x1);
                    if confidence_row[x] == 0.0 && z >= params.z_range.0 && z <= params.z_range.1 {
                        depth_row[x] = z as f32;
                        confidence_row[x] = 0.4;
                    }
                }
            };
            match (left, right) {
                // only a left edge: the run runs on to its end
                (Some(k), None) => fill(edges[k], slope(k, 1), bend(k, 1), (round_up_half(edges[k].0) + 1)..r.end),
                // only a right edge: from the run's start
                (None, Some(k)) => fill(edges[k], slope(k, -1), bend(k, -1), r.start..round_up_half(edges[k].0).min(w)),
                _ => {}
            }
        }
        // between two edges of one surface: interpolate
        for pair in edges.windows(2) {
            let ((xa, za), (xb, zb)) = (pair[0], pair[1]);
            if (za - zb).abs() > params.max_step_mm || xb - xa > 12.0 {
                continue;
            }
            let (a, b) = (round_up_half(xa) + 1, round_up_half(xb));
            let b = b.min(w).max(a);
            let (depth, confidence) = (&mut depth_row[a..b], &mut confidence_row[a..b]);
            let slope = (zb - za) / (xb - xa);
            for (k, (z, c)) in depth.iter_mut().zip(confidence.iter_mut()).enumerate() {
                let empty = *c == 0.0;
                *z = if empty { (za + slope * ((a + k) as i64 as f64 - xa)) as f32 } else { *z };
                *c = if empty { 0.5 } else { *c };
            }
        }
    };
    // a row's runs (read now, or read above) and its depths
    let row_of = |y: usize, out: (&mut [f32], &mut [f32], &mut [i32]), (scratch, runs): &mut (RowScratch, Vec<Run>)| {
        if rows.is_empty() {
            runs_of_row(y, scratch, runs);
            depth_of_row(y, runs, out, scratch);
        } else {
            depth_of_row(y, &rows[y], out, scratch);
        }
    };
    if params.parallel {
        let Decoded { depth, confidence, stripe } = &mut out;
        depth
            .par_chunks_mut(w)
            .zip(confidence.par_chunks_mut(w))
            .zip(stripe.par_chunks_mut(w))
            .enumerate()
            .for_each_init(Default::default, |scratch, (y, ((d, c), s))| row_of(y, (d, c, s), scratch));
    } else {
        let mut scratch = Default::default();
        let Decoded { depth, confidence, stripe } = &mut out;
        for (y, ((d, c), s)) in depth.chunks_mut(w).zip(confidence.chunks_mut(w)).zip(stripe.chunks_mut(w)).enumerate()
        {
            row_of(y, (d, c, s), &mut scratch);
        }
    }
    remove_row_streaks(&mut out, w, h, params.max_step_mm, params.parallel);
    let (gap, step) = params.fill_along_stripes;
    fill_along_stripes(&mut out, w, h, gap, step);
    out
}

/// [`byte_thresholds`] as the classification reads them: a threshold of 256 for a dark brightest
/// byte (no channel passes, class 0, unknown).
fn class_thresholds(table: &[f64; 256], min_signal: f64) -> [u16; 256] {
    let thresholds = byte_thresholds(table, min_signal);
    std::array::from_fn(|m| if thresholds[m].1 { thresholds[m].0 as u16 } else { 256 })
}

/// Per class, itself where the slide shows that colour (`used`, a bit per colour), else 0 (unknown).
fn shown_classes(used: u16) -> [u8; 8] {
    std::array::from_fn(|c| if used & (1 << c) != 0 { c as u8 } else { 0 })
}

/// Each pixel's colour class from its bytes: each channel against its brightest byte's threshold
/// ([`class_thresholds`]), the colours the slide never shows unknown (0).
fn classes_by_table(row: &[[u8; 3]], thresholds: &[u16; 256], shown: &[u8; 8], classes: &mut Vec<u8>) {
    classes.extend(row.iter().map(|p| {
        let t = thresholds[p[0].max(p[1]).max(p[2]) as usize];
        let c = (p[0] as u16 >= t) as usize | ((p[1] as u16 >= t) as usize) << 1 | ((p[2] as u16 >= t) as usize) << 2;
        shown[c]
    }));
}

/// The thresholds of [`byte_thresholds`] (256: a dark brightest byte) as one ratio and a darkness
/// limit, where they are that: channel byte `v` of a pixel whose brightest byte is `m` passes when
/// `v · 2²⁴ > ratio · m`, and the pixel is lit when `m ≥ dark` — for every byte exactly what the
/// table says (checked here), or `None`.
fn threshold_ratio(thresholds: &[u16; 256]) -> Option<(u32, u32)> {
    let dark = thresholds.iter().position(|t| *t < 256)?;
    if thresholds[dark..].iter().any(|t| *t >= 256) {
        return None;
    }
    // the least passing byte of the ratio's test, ⌊ratio · m / 2²⁴⌋ + 1, is t(m) for ratio in
    // [⌈(t − 1) · 2²⁴ / m⌉, ⌈t · 2²⁴ / m⌉ − 1]: the intersection over the lit bytes
    let (mut lo, mut hi) = (0u64, u64::MAX);
    for (m, t) in thresholds.iter().enumerate().skip(dark.max(1)) {
        let (m, t) = (m as u64, *t as u64);
        if t == 0 || t > m {
            return None;
        }
        lo = lo.max(((t - 1) << 24).div_ceil(m));
        hi = hi.min((t << 24).div_ceil(m) - 1);
    }
    // (a lit black, m = 0, passes every channel: not this form)
    (lo <= hi && dark >= 1 && lo < 1 << 24).then_some((lo as u32, dark as u32))
}

/// Each pixel's colour class as [`threshold_ratio`] decides it: arithmetic the compiler vectorises
/// (through [`pulp`], with the widest vectors the CPU has), no table; the colours the slide never
/// shows (`used`, a bit per colour) unknown (0).
fn classes_by_ratio(row: &[[u8; 3]], ratio: u32, dark: u32, used: u8, classes: &mut Vec<u8>) {
    struct Op<'a>(&'a [[u8; 3]], u32, u32, u8, &'a mut Vec<u8>);
    impl pulp::WithSimd for Op<'_> {
        type Output = ();
        #[inline(always)]
        fn with_simd<S: pulp::Simd>(self, _simd: S) {
            let Op(row, ratio, dark, used, classes) = self;
            classes.resize(row.len(), 0);
            for (class, p) in classes.iter_mut().zip(row) {
                let [r, g, b] = p.map(u32::from);
                let m = r.max(g).max(b);
                let limit = ratio * m;
                let c =
                    ((r << 24) > limit) as u32 | (((g << 24) > limit) as u32) << 1 | (((b << 24) > limit) as u32) << 2;
                let c = if m >= dark { c } else { 0 };
                *class = (c * ((used as u32 >> c) & 1)) as u8;
            }
        }
    }
    pulp::Arch::new().dispatch(Op(row, ratio, dark, used, classes))
}

/// Step 6 of the module documentation: pixels left without depth between decoded ones along the
/// stripes (across the lines: a line whose colour runs were misread, a run with no edge of its own)
/// — at most `max_gap` of them between two decoded pixels at most `max_step` mm apart in depth —
/// interpolated along the stripe (confidence [`FILLED_CONFIDENCE`]). Rows in order, the last decoded
/// row of each column kept; the fill writes only rows already passed, so what it reads is the decoded
/// map.
fn fill_along_stripes(out: &mut Decoded, w: usize, h: usize, max_gap: usize, max_step: f64) {
    // (compiled again for the widest vectors the CPU has)
    struct Op<'a>(&'a mut Decoded, usize, usize, usize, f64);
    impl pulp::WithSimd for Op<'_> {
        type Output = ();
        #[inline(always)]
        fn with_simd<S: pulp::Simd>(self, _simd: S) {
            let Op(out, w, h, max_gap, max_step) = self;
            fill_along_stripes_inline(out, w, h, max_gap, max_step)
        }
    }
    pulp::Arch::new().dispatch(Op(out, w, h, max_gap, max_step))
}

#[inline(always)]
fn fill_along_stripes_inline(out: &mut Decoded, w: usize, h: usize, max_gap: usize, max_step: f64) {
    if max_gap == 0 || w == 0 || h >= u32::MAX as usize {
        return;
    }
    // per column the last decoded row (u32::MAX: none yet), and per pixel of a row whether a gap of
    // 1..=max_gap rows ends there: one pass without a branch, then the few gaps
    let max_gap = max_gap.min(u32::MAX as usize - 1) as u32;
    let mut last = vec![u32::MAX; w];
    let mut gaps = vec![0u8; w.next_multiple_of(8)];
    for y in 0..h {
        let y32 = y as u32;
        let row = &out.depth[y * w..(y + 1) * w];
        for ((z, last), gap) in row.iter().zip(last.iter_mut()).zip(gaps.iter_mut()) {
            let decoded = *z > 0.0;
            let a = *last;
            let span = y32.wrapping_sub(a);
            *gap = (decoded & (a != u32::MAX) & (span >= 2) & (span - 1 <= max_gap)) as u8;
            *last = if decoded { y32 } else { a };
        }
        for g in 0..w.div_ceil(8) {
            let mut word = u64::from_le_bytes(gaps[8 * g..8 * g + 8].try_into().unwrap_or([0; 8]));
            while word != 0 {
                let byte = word.trailing_zeros() as usize / 8;
                word &= !(0xff << (8 * byte));
                let x = 8 * g + byte;
                // the row before this one: the previous decoded row of the column is the last before
                // the gap, which `last` no longer holds (it holds y)
                let mut a = y - 1;
                while out.depth[a * w + x] <= 0.0 {
                    a -= 1;
                }
                let (z, za) = (out.depth[y * w + x], out.depth[a * w + x]);
                if f64::from((z - za).abs()) > max_step {
                    continue;
                }
                let span = (y - a) as f32;
                for k in 1..y - a {
                    let i = (a + k) * w + x;
                    out.depth[i] = za + (z - za) * (k as f32 / span);
                    out.confidence[i] = FILLED_CONFIDENCE;
                }
            }
        }
    }
}

/// Confidence of a depth interpolated along the stripes (step 6 of the module documentation,
/// [`DecodeParams::fill_along_stripes`]).
pub const FILLED_CONFIDENCE: f32 = 0.3;

/// [`Identity::MultiPassDp`]: stripe identities of a row's runs by ordered alignment to the pattern.
fn multi_pass_dp(codes: &[u8], runs: &mut [Run]) {
    let big = codes.len();
    let mut left: Vec<usize> = (0..runs.len()).collect();
    // score[k][i]: the best alignment of runs left[..=k] with run k on stripe i; from[k][i] where it
    // came from (none: a chain's start after the best alignment of everything before)
    let mut score = Vec::new();
    let mut from: Vec<Option<(usize, usize)>> = Vec::new();
    let mut best_before = Vec::new();
    for _pass in 0..3 {
        let m = left.len();
        if m < 2 {
            break;
        }
        const NONE: f64 = f64::NEG_INFINITY;
        score.clear();
        score.resize(m * big, NONE);
        from.clear();
        from.resize(m * big, None);
        // best_before[k][i]: the best score with runs < k on stripes < i, and where (prefix maximum)
        best_before.clear();
        best_before.resize((m + 1) * (big + 1), (0.0f64, None::<(usize, usize)>));
        for k in 0..m {
            let r = runs[left[k]];
            for i in 0..big {
                if codes[i] != r.color {
                    continue;
                }
                // a chain's start: after the best of everything before, minus its cost
                let (b, at) = best_before[k * (big + 1) + i];
                let mut s = b - 0.5;
                let mut f = at;
                // or a continuation: the previous run, adjacent, on the previous stripe
                if k > 0 && i > 0 {
                    let prev = runs[left[k - 1]];
                    let c = score[(k - 1) * big + i - 1];
                    if prev.end + 3 >= r.start && c > NONE && c + 1.0 > s {
                        s = c + 1.0;
                        f = Some((k - 1, i - 1));
                    }
                }
                score[k * big + i] = s;
                from[k * big + i] = f;
            }
            // the prefix maxima for row k + 1
            for i in 0..big {
                let here = (score[k * big + i], Some((k, i)));
                let up = best_before[k * (big + 1) + i + 1];
                let left_cell = best_before[(k + 1) * (big + 1) + i];
                let mut best = if up.0 >= left_cell.0 { up } else { left_cell };
                if here.0 > best.0 {
                    best = here;
                }
                best_before[(k + 1) * (big + 1) + i + 1] = best;
            }
        }
        // back from the best end
        let (total, mut at) = best_before[m * (big + 1) + big];
        if total <= 0.0 {
            break;
        }
        let mut matched = vec![false; m];
        while let Some((k, i)) = at {
            // a run is identified when its chain holds another run (lone matches are chance)
            let f = from[k * big + i];
            let continues = f.is_some_and(|(pk, pi)| pk + 1 == k && pi + 1 == i);
            let continued = matched.get(k + 1).copied().unwrap_or(false) && runs[left[k + 1]].index == Some(i + 1);
            if continues || continued {
                runs[left[k]].index = Some(i);
                matched[k] = true;
            }
            at = f;
        }
        left = left.into_iter().zip(&matched).filter(|(_, m)| !**m).map(|(k, _)| k).collect();
    }
}

/// A wrong stripe identity (a window read across an occlusion, a propagation from another surface)
/// puts a whole run at a wrong depth, one row tall: a decoded pixel whose depth differs by more than
/// `max_step` from the median of the decoded ones within two rows above and below it (at least two
/// of them) is made unknown.
fn remove_row_streaks(out: &mut Decoded, w: usize, h: usize, max_step: f64, parallel: bool) {
    let empty = vec![0f32; w];
    if parallel {
        let depth = out.depth.clone();
        let row = |yy: usize| &depth[yy * w..(yy + 1) * w];
        out.depth.par_chunks_mut(w).zip(out.confidence.par_chunks_mut(w)).enumerate().for_each_init(
            Vec::new,
            |cleared, (y, (d, c))| {
                let near = |yy: Option<usize>| yy.filter(|yy| *yy < h).map_or(empty.as_slice(), row);
                let rows = [near(y.checked_sub(2)), near(y.checked_sub(1)), near(Some(y + 1)), near(Some(y + 2))];
                streaks_of_row(row(y), rows, max_step, cleared);
                for x in cleared.iter() {
                    (d[*x], c[*x]) = (0.0, 0.0);
                }
            },
        );
        return;
    }
    // the depths as they were before this pass, for the two rows above (the rows below are not
    // changed yet)
    let mut before: [Vec<f32>; 2] = [Vec::new(), Vec::new()];
    let mut cleared = Vec::new();
    for y in 0..h {
        let row_of = |yy: usize| &out.depth[yy * w..(yy + 1) * w];
        let above = |k: usize| if y >= k { before[(y - k) % 2].as_slice() } else { empty.as_slice() };
        let below = |k: usize| if y + k < h { row_of(y + k) } else { empty.as_slice() };
        let z_row = row_of(y);
        streaks_of_row(z_row, [above(2), above(1), below(1), below(2)], max_step, &mut cleared);
        // this row as it was, for the two rows below
        let slot = &mut before[y % 2];
        slot.clear();
        slot.extend_from_slice(z_row);
        for x in cleared.iter() {
            out.depth[y * w + x] = 0.0;
            out.confidence[y * w + x] = 0.0;
        }
    }
}

/// The pixels of `z_row` [`remove_row_streaks`] clears, given the rows two and one above and one and
/// two below (zeros beyond the image), into `cleared`.
fn streaks_of_row(z_row: &[f32], rows: [&[f32]; 4], max_step: f64, cleared: &mut Vec<usize>) {
    // (a struct per kernel, not one generic wrapper taking a closure: a closure stays a function of
    // its own, compiled without AVX2 — tried: the streak check and the fill lost their vectors)
    struct Op<'a>(&'a [f32], [&'a [f32]; 4], f64, &'a mut Vec<usize>);
    impl pulp::WithSimd for Op<'_> {
        type Output = ();
        #[inline(always)]
        fn with_simd<S: pulp::Simd>(self, _simd: S) {
            streaks_of_row_inline(self.0, self.1, self.2, self.3)
        }
    }
    pulp::Arch::new().dispatch(Op(z_row, rows, max_step, cleared))
}

#[inline(always)]
fn streaks_of_row_inline(z_row: &[f32], rows: [&[f32]; 4], max_step: f64, cleared: &mut Vec<usize>) {
    cleared.clear();
    let n = z_row.len();
    let rows = rows.map(|r| &r[..n]);
    // `|z − median| as f64 > max_step` as a test in f32: against the greatest f32 not above max_step
    let mut step = max_step as f32;
    if f64::from(step) > max_step {
        step = step.next_down();
    }
    // (depths are never NaN: `f32::min` and `max` would add the branches NaN needs)
    let min = |a: f32, b: f32| if a < b { a } else { b };
    let max = |a: f32, b: f32| if a > b { a } else { b };
    // most decoded pixels have all four neighbours decoded: their test (the median of four: the mean
    // of the middle two) without a branch, in blocks of 64 with a bit per pixel to clear and one per
    // pixel to look at again (a neighbour unknown)
    for base in (0..n).step_by(64) {
        let end = (base + 64).min(n);
        // per pixel 1: clear, 2: look again (a flag array the loop can fill in vector registers)
        let mut flags = [0u8; 64];
        let zs = &z_row[base..end];
        let [r0, r1, r2, r3] = rows.map(|r| &r[base..end]);
        for (j, f) in flags[..end - base].iter_mut().enumerate() {
            let z = zs[j];
            let [a, b, c, d] = [r0[j], r1[j], r2[j], r3[j]];
            let (lo, hi) = (min(min(a, b), min(c, d)), max(max(a, b), max(c, d)));
            let median = 0.5 * (a + b + c + d - lo - hi);
            let decoded = z > 0.0;
            let all = lo > 0.0;
            let far = (z - median).abs() > step;
            *f = (decoded & all & far) as u8 | ((decoded & !all) as u8) << 1;
        }
        // eight flags at a time: most blocks have none
        for (g, group) in flags.chunks_exact(8).enumerate() {
            let mut word = u64::from_le_bytes(group.try_into().unwrap_or([0; 8]));
            while word != 0 {
                let byte = word.trailing_zeros() as usize / 8;
                let flag = (word >> (8 * byte)) as u8;
                word &= !(0xff << (8 * byte));
                let x = base + 8 * g + byte;
                if flag & 1 == 1 {
                    cleared.push(x);
                    continue;
                }
                let z = z_row[x];
                let mut around = [0f32; 4];
                let mut count = 0;
                for v in [rows[0][x], rows[1][x], rows[2][x], rows[3][x]] {
                    if v > 0.0 {
                        around[count] = v;
                        count += 1;
                    }
                }
                let median = match count {
                    2 => 0.5 * (around[0] + around[1]),
                    3 => {
                        let [a, b, c] = [around[0], around[1], around[2]];
                        a.min(b).max(a.max(b).min(c))
                    }
                    _ => continue,
                };
                if ((z - median) as f64).abs() > max_step {
                    cleared.push(x);
                }
            }
        }
    }
}

/// Identities for groups of adjacent runs shorter than a window (a finger crossed by two or three
/// stripes) that no window identified: the stripe sequences with the group's colours are few and
/// far apart in depth (a pair of colours recurs every ~`k²` stripes), so the one whose depth lies
/// near the row's identified surfaces — from 250 mm in front of the nearest to 30 mm behind it —
/// is taken when it is the only one.
#[allow(clippy::too_many_arguments)]
fn identify_short_groups(
    rig: &Rig,
    edges: &EdgePlanes,
    lines: Lines,
    codes: &[u8],
    runs: &mut [Run],
    y: usize,
    centre: impl Fn(usize) -> f64,
    params: &DecodeParams,
) {
    // depth of each identified run, at its centre
    let depth_of = |r: &Run| {
        let i = r.index?;
        let x = 0.5 * (r.start + r.end - 1) as f64;
        rig.triangulate(lines.pixel(x, y), centre(i), params.z_range.0, params.z_range.1).map(|p| p.z)
    };
    // only rows with such a group need the depths of their identified runs
    let group_exists =
        runs.windows(2).any(|p| p[0].index.is_none() && p[1].index.is_none() && p[1].start <= p[0].end + 3);
    if !group_exists {
        return;
    }
    // the runs identified before this pass, their depths computed when first needed (NaN: not yet,
    // None: no depth)
    let identified: Vec<Option<usize>> = runs.iter().map(|r| r.index).collect();
    let mut depths: Vec<Option<f64>> = vec![Some(f64::NAN); runs.len()];
    let mut depth_at = |j: usize, runs: &[Run]| -> Option<f64> {
        if depths[j].is_some_and(f64::is_nan) {
            depths[j] = identified[j].and_then(|i| depth_of(&Run { index: Some(i), ..runs[j] }));
        }
        depths[j]
    };
    let mut k = 0;
    while k < runs.len() {
        if runs[k].index.is_some() {
            k += 1;
            continue;
        }
        // the group: unidentified runs, each within 3 px of the next
        let mut end = k + 1;
        while end < runs.len() && runs[end].index.is_none() && runs[end].start <= runs[end - 1].end + 3 {
            end += 1;
        }
        let m = end - k;
        if m >= 2 {
            let x_mid = 0.5 * (runs[k].start + runs[end - 1].end) as f64;
            // the nearest run (by its centre) with a depth: the first one on either side, the left one
            // among equals (runs are in x order)
            let centre_distance = |r: &Run| (0.5 * (r.start + r.end) as f64 - x_mid).abs();
            let left = (0..k).rev().find_map(|j| depth_at(j, runs).map(|z| (centre_distance(&runs[j]), z)));
            let right = (end..runs.len()).find_map(|j| depth_at(j, runs).map(|z| (centre_distance(&runs[j]), z)));
            let z_ref = match (left, right) {
                (Some(l), Some(r)) => {
                    if l.0 <= r.0 {
                        l.1
                    } else {
                        r.1
                    }
                }
                (Some(l), None) => l.1,
                (None, Some(r)) => r.1,
                // no run of the row has a depth
                (None, None) => return,
            };
            let boundary_ray = rig.camera.ray(lines.pixel(runs[k].end as f64 - 0.5, y));
            let mut found: Option<usize> = None;
            let mut count = 0;
            for i in 0..codes.len().saturating_sub(m - 1) {
                if (0..m).any(|j| codes[i + j] != runs[k + j].color) {
                    continue;
                }
                let Some(p) = edges.triangulate_ray(boundary_ray, i + 1) else {
                    continue;
                };
                if p.z >= z_ref - 250.0 && p.z <= z_ref + 30.0 {
                    found = Some(i);
                    count += 1;
                }
            }
            if let (Some(i), 1) = (found, count) {
                for j in 0..m {
                    runs[k + j].index = Some(i + j);
                }
            }
        }
        k = end;
    }
}

/// Mean absolute depth error (mm) of a decoded map against the truth over pixels both know, and the
/// fraction of truly-lit pixels decoded.
pub fn depth_error(decoded: &Decoded, truth: &[f32], lit: &[i32]) -> (f64, f64) {
    let (mut sum, mut n, mut lit_n, mut lit_decoded) = (0.0, 0usize, 0usize, 0usize);
    for (i, (z, t)) in decoded.depth.iter().zip(truth).enumerate() {
        if lit.get(i).is_some_and(|s| *s >= 0) {
            lit_n += 1;
            if *z > 0.0 {
                lit_decoded += 1;
            }
        }
        if *z > 0.0 && *t > 0.0 {
            sum += (z - t).abs() as f64;
            n += 1;
        }
    }
    (sum / n.max(1) as f64, lit_decoded as f64 / lit_n.max(1) as f64)
}

/// A decoded map scored against a simulated capture's truth, over the pixels of one surface (the hand,
/// say) that both devices see (a true stripe lights them): the figures.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct DecodeScore {
    /// Pixels of the surface that both devices see.
    pub seen: usize,
    /// Of those, the ones decoded (a depth).
    pub decoded: usize,
    /// Signed mean error (decoded − true, mm) over the decoded ones without gross errors.
    pub mean_mm: f64,
    /// Standard deviation of the error (mm) over the same.
    pub std_mm: f64,
    /// Decoded pixels more than 5 mm off.
    pub gross: usize,
}

impl std::fmt::Display for DecodeScore {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(
            f,
            "{} px seen by both devices, {:.1} % decoded; error mean {:+.3} mm, std {:.3} mm (within 5 mm), \
             {:.2} % gross (> 5 mm)",
            self.seen,
            100.0 * self.coverage(),
            self.mean_mm,
            self.std_mm,
            100.0 * self.gross_fraction()
        )
    }
}

impl DecodeScore {
    /// Fraction of the seen pixels decoded.
    pub fn coverage(&self) -> f64 {
        self.decoded as f64 / self.seen.max(1) as f64
    }

    /// Fraction of the decoded pixels more than 5 mm off.
    pub fn gross_fraction(&self) -> f64 {
        self.gross as f64 / self.decoded.max(1) as f64
    }
}

/// Scores `decoded` against a capture's truth over the pixels where `surface(label)` holds and a true
/// stripe lies (`truth_stripe >= 0`).
pub fn score(
    decoded: &Decoded,
    truth_depth: &[f32],
    truth_stripe: &[i32],
    labels: &[u8],
    surface: impl Fn(u8) -> bool,
) -> DecodeScore {
    let mut s = DecodeScore::default();
    let (mut sum, mut sum2, mut n) = (0.0, 0.0, 0usize);
    for i in 0..decoded.depth.len().min(truth_depth.len()).min(truth_stripe.len()).min(labels.len()) {
        if !surface(labels[i]) || truth_stripe[i] < 0 || truth_depth[i] <= 0.0 {
            continue;
        }
        s.seen += 1;
        if decoded.depth[i] <= 0.0 {
            continue;
        }
        s.decoded += 1;
        let e = (decoded.depth[i] - truth_depth[i]) as f64;
        if e.abs() > 5.0 {
            s.gross += 1;
        } else {
            sum += e;
            sum2 += e * e;
            n += 1;
        }
    }
    if n > 0 {
        s.mean_mm = sum / n as f64;
        s.std_mm = (sum2 / n as f64 - s.mean_mm * s.mean_mm).max(0.0).sqrt();
    }
    s
}

#[cfg(test)]
mod tests {
    use proptest::prelude::*;

    use super::*;

    #[test]
    fn byte_thresholds_are_each_bytes_least_passing_byte() {
        for gamma in [0.0, -1.0, 0.5, 1.0, 1.8, 2.2, 2.4, 3.0, f64::NAN] {
            let table: [f64; 256] = std::array::from_fn(|v| (v as f64 / 255.0).powf(gamma));
            let fast = byte_thresholds(&table, 0.04);
            for (m, (t, lit)) in fast.iter().enumerate() {
                let max = table[m];
                let full = (0..256).find(|&v| table[v] / max > 0.5).unwrap_or(256);
                assert_eq!((*t, *lit), (full.min(255) as u8, max >= 0.04 && full < 256), "gamma {gamma}, byte {m}");
            }
        }
    }

    #[test]
    fn classes_by_ratio_are_the_tables_classes() {
        for gamma in [0.5, 1.0, 1.8, 2.2, 2.4, 3.0] {
            for min_signal in [0.0, 0.01, 0.06, 0.3] {
                let table: [f64; 256] = std::array::from_fn(|v| (v as f64 / 255.0).powf(gamma));
                let thresholds = class_thresholds(&table, min_signal);
                let Some((ratio, dark)) = threshold_ratio(&thresholds) else {
                    // a power law with a dark limit above black always has one
                    assert!(min_signal <= 0.0, "gamma {gamma}, min_signal {min_signal}: no ratio");
                    continue;
                };
                // every (channel byte, brightest byte) pair in every channel decides a class bit
                let row: Vec<[u8; 3]> = (0..=255u8)
                    .flat_map(|m| (0..=m).flat_map(move |v| [[v, m, 0], [0, v, m], [m, 0, v], [v, v, m]]))
                    .collect();
                for used in [0b1111_1110u16, 0b0111_1110, 0b1010_1010] {
                    let shown = shown_classes(used);
                    let (mut by_table, mut by_ratio) = (Vec::new(), Vec::new());
                    classes_by_table(&row, &thresholds, &shown, &mut by_table);
                    classes_by_ratio(&row, ratio, dark, used as u8, &mut by_ratio);
                    let first = by_table.iter().zip(&by_ratio).position(|(a, b)| a != b);
                    assert_eq!(
                        first,
                        None,
                        "gamma {gamma}, min_signal {min_signal}: pixel {:?}",
                        first.map(|i| row[i])
                    );
                }
            }
        }
    }

    proptest! {
        /// On any map the fill keeps every decoded pixel as it was, writes only pixels that had no
        /// depth, and each value it writes lies between the two decoded depths above and below it in
        /// its column, at most `max_gap` rows apart in between and at most `max_step` apart in depth.
        #[test]
        fn the_fill_only_interpolates_short_gaps_between_decoded_pixels(
            w in 1usize..6,
            h in 1usize..12,
            seed in prop::collection::vec(prop_oneof![2 => Just(0.0f32), 3 => 400.0f32..420.0], 72),
            max_gap in 0usize..5,
            max_step in 0.0f64..15.0,
        ) {
            let depth: Vec<f32> = seed.iter().take(w * h).copied().chain(std::iter::repeat(0.0)).take(w * h).collect();
            let mut d = Decoded {
                depth: depth.clone(),
                confidence: depth.iter().map(|z| if *z > 0.0 { 1.0 } else { 0.0 }).collect(),
                stripe: vec![-1; w * h],
            };
            fill_along_stripes(&mut d, w, h, max_gap, max_step);
            for x in 0..w {
                for y in 0..h {
                    let i = y * w + x;
                    if depth[i] > 0.0 {
                        prop_assert_eq!(d.depth[i], depth[i]);
                        prop_assert_eq!(d.confidence[i], 1.0);
                        continue;
                    }
                    if d.depth[i] == 0.0 {
                        prop_assert_eq!(d.confidence[i], 0.0);
                        continue;
                    }
                    prop_assert_eq!(d.confidence[i], FILLED_CONFIDENCE);
                    let above = (0..y).rev().find(|&v| depth[v * w + x] > 0.0);
                    let below = (y + 1..h).find(|&v| depth[v * w + x] > 0.0);
                    let (Some(a), Some(b)) = (above, below) else {
                        return Err(TestCaseError::fail(format!("filled ({x}, {y}) without decoded pixels on both sides")));
                    };
                    prop_assert!(b - a - 1 <= max_gap);
                    let (za, zb) = (depth[a * w + x], depth[b * w + x]);
                    prop_assert!(f64::from((za - zb).abs()) <= max_step);
                    prop_assert!(d.depth[i] >= za.min(zb) - 1e-3 && d.depth[i] <= za.max(zb) + 1e-3);
                }
            }
        }
    }

    /// One column of a decoded map with the given depths (0: unknown), confidence 1 where known.
    fn column(depths: &[f32]) -> Decoded {
        Decoded {
            depth: depths.to_vec(),
            confidence: depths.iter().map(|z| if *z > 0.0 { 1.0 } else { 0.0 }).collect(),
            stripe: vec![-1; depths.len()],
        }
    }

    #[test]
    fn gaps_along_a_stripe_are_interpolated_only_when_short_and_on_one_surface() {
        // a gap of three between 500 and 504 mm: filled linearly, at the fill's confidence
        let mut d = column(&[500.0, 0.0, 0.0, 0.0, 504.0]);
        fill_along_stripes(&mut d, 1, 5, 6, 5.0);
        assert_eq!(d.depth, vec![500.0, 501.0, 502.0, 503.0, 504.0]);
        assert_eq!(d.confidence, vec![1.0, FILLED_CONFIDENCE, FILLED_CONFIDENCE, FILLED_CONFIDENCE, 1.0]);
        // too long a gap, a step between two surfaces, a gap open at the end: left unknown
        for (depths, gap) in [
            (vec![500.0, 0.0, 0.0, 0.0, 504.0], 2),
            (vec![500.0, 0.0, 0.0, 520.0, 0.0], 6),
            (vec![0.0, 0.0, 500.0, 0.0, 0.0], 6),
        ] {
            let mut d = column(&depths);
            fill_along_stripes(&mut d, 1, depths.len(), gap, 5.0);
            assert_eq!(d.depth, depths);
        }
        // columns apart: each its own, read along the stripes (down the columns of a row-major map)
        let mut d = Decoded {
            depth: vec![500.0, 600.0, 0.0, 0.0, 502.0, 620.0],
            confidence: vec![1.0, 1.0, 0.0, 0.0, 1.0, 1.0],
            stripe: vec![-1; 6],
        };
        fill_along_stripes(&mut d, 2, 3, 6, 5.0);
        assert_eq!(d.depth, vec![500.0, 600.0, 501.0, 0.0, 502.0, 620.0]);
    }
}
