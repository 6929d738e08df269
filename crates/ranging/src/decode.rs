//! Decoding a colour-stripe capture from the image and the rig alone (vertical stripes: along image
//! rows, which a horizontal baseline makes the epipolar direction to first order).
//!
//! 1. **Colour classification robust to albedo and crosstalk**: undo the camera gamma, divide each
//!    pixel by its brightest channel (the surface's albedo and the light's falloff scale all channels
//!    alike), and threshold each channel at half: one of the seven binary colours. Pixels whose
//!    brightest channel is under `min_signal` (shadow, black outside the slide), or whose colour the
//!    slide never shows (a blurred mix at a stripe edge), are unknown.
//! 2. **Segments**: runs of one colour along a row, split at the colour edges; runs shorter than
//!    `min_run_px` are dropped (blur mixes colours at edges).
//! 3. **Stripe identity by windows and votes**: every `window` consecutive segments whose colours form
//!    a window of the pattern (unique by construction) vote for their stripe indices; a segment takes
//!    the index most windows give it. A missing, occluded or misread stripe only spoils the windows
//!    that contain it; the others still vote. Runs no window identifies (a finger narrower than a
//!    window) take the index of the overlapping run of their colour in the row above or below, in a
//!    pass down and a pass up (stripes run along columns). (In place of Zhang et al.'s multi-pass
//!    dynamic programming: the windows are unique, so a vote needs no search; consecutive runs must
//!    be consecutive stripes for an edge, checked next.)
//! 4. **Edges to sub-pixel**: between consecutive segments whose indices are consecutive stripes, the
//!    colour edge lies where the colour changes fastest — the peak of the colour gradient, refined by a
//!    parabola through its three samples; its projector coordinate is the stripe edge's.
//! 5. **Triangulation**: each edge through [`Rig::triangulate`] (distortion handled) to z-depth,
//!    written at its pixel; pixels between two edges of one surface (depths within `max_step_mm`)
//!    are interpolated with a lower confidence.

use glam::DVec2;

use crate::{Orientation, Rig};

/// Settings of [`decode`].
#[derive(Debug, Clone, PartialEq)]
pub struct DecodeParams {
    /// Camera gamma to undo.
    pub gamma: f64,
    /// Least brightest-channel value (linear, 0–1) that counts as lit.
    pub min_signal: f64,
    /// Shortest colour run kept (px).
    pub min_run_px: usize,
    /// Window length of the pattern.
    pub window: usize,
    /// Depth range searched (mm).
    pub z_range: (f64, f64),
    /// Neighbouring edges further apart in depth are not interpolated between (mm).
    pub max_step_mm: f64,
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
        }
    }
}

/// A decoded depth map.
#[derive(Debug, Clone, PartialEq)]
pub struct Decoded {
    /// z-depth (mm), 0 where unknown.
    pub depth: Vec<f32>,
    /// Confidence 0–1 (1 at a triangulated edge, 0.5 interpolated, 0 unknown).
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

/// Decodes an 8-bit RGB capture (`rgb`, the rig camera's size) to z-depth.
pub fn decode(rig: &Rig, rgb: &[[u8; 3]], params: &DecodeParams) -> Result<Decoded, String> {
    let (w, h) = (rig.camera.width, rig.camera.height);
    if rgb.len() != w * h {
        return Err(format!("the image has {} pixels, the rig's camera {}×{}", rgb.len(), w, h));
    }
    if rig.pattern.orientation != Orientation::Vertical {
        return Err("only vertical stripes are decoded so far".into());
    }
    let n = params.window.max(2);
    let codes: Vec<u8> = rig.pattern.colors.iter().map(|c| code_of(*c)).collect();
    let used: u16 = codes.iter().map(|c| 1u16 << c).fold(0, |a, b| a | b);
    let mut windows = std::collections::HashMap::new();
    for (i, win) in codes.windows(n).enumerate() {
        windows.insert(win.to_vec(), i);
    }
    let linear = |v: u8| (v as f64 / 255.0).powf(params.gamma);
    let mut out = Decoded { depth: vec![0.0; w * h], confidence: vec![0.0; w * h], stripe: vec![-1; w * h] };
    let mut colors: Vec<Option<u8>> = Vec::with_capacity(w);
    type Row = (Vec<(usize, usize, u8)>, Vec<Option<usize>>, Vec<[f64; 3]>);
    let mut rows: Vec<Row> = Vec::with_capacity(h);
    let mut lin: Vec<[f64; 3]> = Vec::with_capacity(w);
    for y in 0..h {
        let row = &rgb[y * w..(y + 1) * w];
        lin.clear();
        lin.extend(row.iter().map(|p| [linear(p[0]), linear(p[1]), linear(p[2])]));
        colors.clear();
        // a colour the slide never shows is a blurred transition between two stripes: unknown
        colors.extend(lin.iter().map(|c| classify(*c, params.min_signal).filter(|k| used & (1 << k) != 0)));
        // segments: (start, end exclusive, colour)
        let mut segments: Vec<(usize, usize, u8)> = Vec::new();
        let mut x = 0;
        while x < w {
            let Some(c) = colors[x] else {
                x += 1;
                continue;
            };
            let start = x;
            while x < w && colors[x] == Some(c) {
                x += 1;
            }
            if x - start >= params.min_run_px {
                segments.push((start, x, c));
            }
        }
        // votes for stripe indices: segment k at position j of a window starting at stripe i is i + j
        let mut votes: Vec<std::collections::HashMap<usize, usize>> = vec![Default::default(); segments.len()];
        for k in 0..segments.len().saturating_sub(n - 1) {
            // a window must be contiguous: no gap wider than a few pixels between its segments
            let contiguous = (k..k + n - 1).all(|j| segments[j + 1].0 <= segments[j].1 + 3);
            if !contiguous {
                continue;
            }
            let key: Vec<u8> = segments[k..k + n].iter().map(|s| s.2).collect();
            if let Some(i) = windows.get(&key) {
                for j in 0..n {
                    *votes[k + j].entry(i + j).or_insert(0) += 1;
                }
            }
        }
        let index: Vec<Option<usize>> =
            votes.iter().map(|v| v.iter().max_by_key(|(_, c)| **c).map(|(i, _)| *i)).collect();
        rows.push((segments, index, lin.clone()));
    }
    // stripes run along columns: a run no window identified (a finger narrower than a window) takes
    // the index of the run of its colour that overlaps it in the row above, or below (down, then up)
    for pass in 0..2 {
        let order: Vec<usize> = if pass == 0 { (1..h).collect() } else { (0..h.saturating_sub(1)).rev().collect() };
        for y in order {
            let from = if pass == 0 { y - 1 } else { y + 1 };
            let (before, after) = if from < y { rows.split_at_mut(y) } else { rows.split_at_mut(from) };
            let (src, dst) = if from < y { (&before[from], &mut after[0]) } else { (&after[0], &mut before[y]) };
            for k in 0..dst.0.len() {
                if dst.1[k].is_some() {
                    continue;
                }
                let (a, b, c) = dst.0[k];
                let found = src.0.iter().zip(&src.1).find_map(|(s, i)| {
                    let overlap = b.min(s.1).saturating_sub(a.max(s.0));
                    (s.2 == c && 2 * overlap >= (b - a).min(s.1 - s.0)).then_some(*i).flatten()
                });
                dst.1[k] = found;
            }
        }
    }
    for (y, (segments, index, lin)) in rows.iter().enumerate() {
        for (k, s) in segments.iter().enumerate() {
            if let Some(i) = index[k] {
                for x in s.0..s.1 {
                    out.stripe[y * w + x] = i as i32;
                }
            }
        }
        // edges between consecutive stripes
        let mut edges: Vec<(f64, f64)> = Vec::new(); // (x, depth)
        for k in 0..segments.len().saturating_sub(1) {
            let (Some(a), Some(b)) = (index[k], index[k + 1]) else { continue };
            if b != a + 1 || segments[k + 1].0 > segments[k].1 + 3 {
                continue;
            }
            // the fastest colour change between the two runs' inner ends
            let (lo, hi) = (segments[k].1.saturating_sub(2), (segments[k + 1].0 + 2).min(w - 1));
            let grad = |x: usize| -> f64 {
                if x == 0 || x + 1 >= w {
                    return 0.0;
                }
                (0..3).map(|c| (lin[x + 1][c] - lin[x - 1][c]).abs()).sum()
            };
            let Some(peak) = (lo.max(1)..hi.max(lo.max(1) + 1)).max_by(|p, q| grad(*p).total_cmp(&grad(*q))) else {
                continue;
            };
            let (g0, g1, g2) = (grad(peak.saturating_sub(1)), grad(peak), grad(peak + 1));
            let denom = g0 - 2.0 * g1 + g2;
            let shift = if denom.abs() > 1e-12 { (0.5 * (g0 - g2) / denom).clamp(-0.5, 0.5) } else { 0.0 };
            let xe = peak as f64 + shift;
            let coordinate = rig.pattern.edge(b);
            if let Some(p) = rig.triangulate(DVec2::new(xe, y as f64), coordinate, params.z_range.0, params.z_range.1) {
                edges.push((xe, p.z));
                let xi = xe.round().clamp(0.0, (w - 1) as f64) as usize;
                out.depth[y * w + xi] = p.z as f32;
                out.confidence[y * w + xi] = 1.0;
            }
        }
        // between two edges of one surface: interpolate
        for pair in edges.windows(2) {
            let ((xa, za), (xb, zb)) = (pair[0], pair[1]);
            if (za - zb).abs() > params.max_step_mm || xb - xa > 12.0 {
                continue;
            }
            let (a, b) = (xa.round() as usize + 1, xb.round() as usize);
            for x in a..b.min(w) {
                if out.confidence[y * w + x] == 0.0 {
                    let t = (x as f64 - xa) / (xb - xa);
                    out.depth[y * w + x] = (za + (zb - za) * t) as f32;
                    out.confidence[y * w + x] = 0.5;
                }
            }
        }
    }
    Ok(out)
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
