//! k-curvature along the contour (the paper's Fig. 5): at contour point `P_i`, the angle between
//! `P_{i−k} − P_i` and `P_{i+k} − P_i`. Sharp convex points are fingertip candidates (peaks), sharp
//! concave points interdigital clefts (valleys); convex and concave are told apart by the sign of the
//! turn relative to the contour's orientation (the paper's sign-change test). Candidates are thinned by
//! non-maximum suppression over ±k; points near the image border (where a forearm or the wrist is cut)
//! are never candidates.

use glam::DVec2;

/// Settings of [`k_curvature_extrema`].
#[derive(Debug, Clone, PartialEq)]
pub struct CurvatureParams {
    /// k as a fraction of the hand's size in pixels (the square root of its area): 0.18 gives k ≈ 24 px
    /// for a hand of 18,000 px, about one and a half finger widths.
    pub k_of_size: f64,
    /// Smallest k (contour points).
    pub k_min: usize,
    /// A peak is sharper than this (radians; 60°).
    pub max_peak_angle: f64,
    /// A valley is sharper than this (radians; 90°).
    pub max_valley_angle: f64,
    /// Points this close to the image border (pixels) are not candidates.
    pub border_px: u32,
    /// A second, coarser scale: peaks of the k-curvature at this many times k join those at k where
    /// neither a peak nor a valley at k lies within k along the contour (a protrusion too broad to be
    /// sharper than `max_peak_angle` at k: a thumb turned toward the camera). 0 turns it off.
    pub coarse_k_factor: f64,
}

impl Default for CurvatureParams {
    fn default() -> Self {
        CurvatureParams {
            k_of_size: 0.18,
            k_min: 4,
            max_peak_angle: 60f64.to_radians(),
            max_valley_angle: 90f64.to_radians(),
            border_px: 3,
            coarse_k_factor: 1.6,
        }
    }
}

/// What a curvature extremum is.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum ExtremumKind {
    /// A convex sharp point: a fingertip candidate.
    Peak,
    /// A concave sharp point: an interdigital cleft.
    Valley,
}

/// One extremum of the k-curvature.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Extremum {
    /// Index into the contour.
    pub index: usize,
    /// Pixel.
    pub pixel: (u32, u32),
    /// The k-angle there (radians; small is sharp).
    pub angle: f64,
    /// Peak or valley.
    pub kind: ExtremumKind,
    /// Unit direction from the point into the hand (the bisector of the two k-vectors).
    pub inward: DVec2,
}

/// The k used for a hand of `area` pixels.
pub fn k_for_area(area: usize, params: &CurvatureParams) -> usize {
    ((area as f64).sqrt() * params.k_of_size).round().max(params.k_min as f64) as usize
}

/// Finds the peaks and valleys of the k-curvature of a closed contour, in contour order, into `out`.
pub fn k_curvature_extrema(
    contour: &[(u32, u32)],
    k: usize,
    image_size: (usize, usize),
    params: &CurvatureParams,
    out: &mut Vec<Extremum>,
) {
    out.clear();
    let n = contour.len();
    if n < 2 * k + 3 || k == 0 {
        return;
    }
    let p = |i: usize| {
        let (x, y) = contour[i % n];
        DVec2::new(x as f64, y as f64)
    };
    // orientation of the contour: the sign of its shoelace area
    let area2: f64 = (0..n).map(|i| p(i).perp_dot(p(i + 1))).sum();
    let orientation = area2.signum();
    let (w, h) = (image_size.0 as u32, image_size.1 as u32);
    let near_border = |(x, y): (u32, u32)| {
        x < params.border_px || y < params.border_px || x + params.border_px >= w || y + params.border_px >= h
    };
    // cosine of the angle and convexity at every point (the angle itself, an acos, only for the
    // extrema: the cosine orders the same way, larger = sharper)
    let sample = |i: usize| {
        let c = p(i);
        let a = p(i + n - k) - c;
        let b = p(i + k) - c;
        let cos = (a.dot(b) / (a.length() * b.length()).max(1e-12)).clamp(-1.0, 1.0);
        // turning from P_{i−k} through P_i to P_{i+k}: same sense as the contour = convex
        let turn = (c - p(i + n - k)).perp_dot(p(i + k) - c);
        (cos, turn * orientation > 0.0)
    };
    let cosines: Vec<(f64, bool)> = (0..n).map(sample).collect();
    let (peak_cos, valley_cos) = (params.max_peak_angle.cos(), params.max_valley_angle.cos());
    for i in 0..n {
        let (cos, convex) = cosines[i];
        let (kind, limit) = if convex { (ExtremumKind::Peak, peak_cos) } else { (ExtremumKind::Valley, valley_cos) };
        if cos < limit || near_border(contour[i]) {
            continue;
        }
        // non-maximum suppression: the sharpest of its kind within ±k (ties to the first)
        let sharpest = (1..=k).all(|d| {
            let (before, after) = (cosines[(i + n - d) % n], cosines[(i + d) % n]);
            let worse = |o: (f64, bool), strict: bool| o.1 != convex || if strict { o.0 < cos } else { o.0 <= cos };
            worse(before, true) && worse(after, false)
        });
        if sharpest {
            let a = (p(i + n - k) - p(i)).normalize_or_zero();
            let b = (p(i + k) - p(i)).normalize_or_zero();
            let (angle, inward) = (cos.acos(), (a + b).normalize_or_zero());
            out.push(Extremum { index: i, pixel: contour[i], angle, kind, inward });
        }
    }
}
