//! The whole per-frame extraction (§III): segmentation, contour, k-curvature fingertips and clefts,
//! fingertips in 3D, finger silhouettes between clefts, and random surface samples, with one
//! [`FeatureExtractor`] per stream that reuses its buffers.

use glam::{DVec2, DVec3};
use mlfm_kinematics::{Finger, PinholeCamera};

use crate::curvature::{CurvatureParams, Extremum, ExtremumKind, k_curvature_extrema, k_for_area};
use crate::lift::lift;
use crate::{ContourTracer, Error, SegmentParams, Segmenter, SurfacePlane, WristCut};

/// Settings of [`FeatureExtractor`].
#[derive(Debug, Clone, PartialEq)]
pub struct FeatureParams {
    /// Segmentation.
    pub segment: SegmentParams,
    /// k-curvature.
    pub curvature: CurvatureParams,
    /// A finger silhouette shorter than this many k is dropped (too little to locate a finger).
    pub min_silhouette_of_k: f64,
    /// A finger silhouette is cropped to this many k on each side of its tip.
    pub max_silhouette_of_k: f64,
    /// Keep every this-many-th contour point of a silhouette.
    pub silhouette_step: usize,
    /// Depth for lifting is read this fraction of k inside the hand.
    pub inset_of_k: f64,
    /// Random surface samples per frame.
    pub samples: usize,
    /// Seed of the samples' generator.
    pub sample_seed: u64,
    /// A fingertip's outline is backed ([`Fingertip::backed`]) when measured background lies within
    /// this many pixels of it.
    pub backing_radius_px: u32,
    /// How far past a fingertip, over unmeasured pixels, [`Fingertip::outline_end`] looks for the
    /// background measured again (pixels).
    pub unmeasured_reach_px: u32,
    /// A peak or valley closer than this many k to the line the forearm was cut at is the cut's
    /// corner, not a fingertip or a cleft.
    pub wrist_margin_of_k: f64,
}

impl Default for FeatureParams {
    fn default() -> Self {
        FeatureParams {
            segment: SegmentParams::default(),
            curvature: CurvatureParams::default(),
            min_silhouette_of_k: 1.0,
            max_silhouette_of_k: 2.5,
            silhouette_step: 3,
            inset_of_k: 0.25,
            samples: 256,
            sample_seed: 0x5eed,
            backing_radius_px: 4,
            unmeasured_reach_px: 8,
            wrist_margin_of_k: 0.25,
        }
    }
}

/// A detected fingertip (a k-curvature peak).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Fingertip {
    /// Its contour pixel.
    pub pixel: (u32, u32),
    /// Camera-frame position (mm) on the finger's centre line, `None` where no depth could be read
    /// around it.
    pub position: Option<DVec3>,
    /// Its k-angle (radians).
    pub angle: f64,
    /// Index into the contour.
    pub contour_index: usize,
    /// Which finger, when all five are visible (see [`label_fingertips`]); `None` otherwise.
    pub label: Option<Finger>,
    /// Whether the outline here is seen against measured background (see [`outline_backed`]): where
    /// it borders unknown depth instead (a projector's or emitter's shadow, skin too oblique to
    /// measure), the contour ends where the measurement does, not necessarily where the finger does.
    pub backed: bool,
    /// Where the finger's outline ends, as well as the depth says (image coordinates, pixel centres
    /// at whole numbers): the contour pixel itself, or, where the pixels beyond it (outward along the
    /// k-curvature bisector) have no measurement and a measured one follows within
    /// [`FeatureParams::unmeasured_reach_px`], the middle between the contour pixel and that measured
    /// one (see [`outline_end`]).
    pub outline_end: (f64, f64),
}

/// One finger's silhouette: contour points between the clefts around a fingertip, in 3D.
#[derive(Debug, Clone, PartialEq)]
pub struct FingerSilhouette {
    /// The fingertip it belongs to (index into [`Features::fingertips`]).
    pub fingertip: usize,
    /// Down-sampled contour pixels.
    pub pixels: Vec<(u32, u32)>,
    /// Their camera-frame positions (mm), one per pixel that had depth around it.
    pub points: Vec<DVec3>,
}

/// Everything extracted from one frame.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct Features {
    /// Hand pixels.
    pub mask_area: usize,
    /// Whether dropouts on the hand were filled ([`crate::SegmentParams::fill_unknown`]).
    pub filled_dropouts: bool,
    /// The typing surface.
    pub plane: Option<SurfacePlane>,
    /// Where a forearm entering from the image border was cut off, if one was.
    pub wrist: Option<WristCut>,
    /// Where other arms entering the image were cut off (see [`crate::SegmentParams::arm_min_width_mm`]).
    pub arm_cuts: Vec<WristCut>,
    /// The ordered hand contour.
    pub contour: Vec<(u32, u32)>,
    /// The k used.
    pub k: usize,
    /// Fingertip candidates, in contour order (unlabelled).
    pub fingertips: Vec<Fingertip>,
    /// Interdigital clefts (contour pixels).
    pub clefts: Vec<(u32, u32)>,
    /// Finger silhouettes.
    pub silhouettes: Vec<FingerSilhouette>,
    /// Random 3D samples of the hand's surface.
    pub samples: Vec<DVec3>,
}

/// Per-stream feature extraction.
#[derive(Debug, Clone)]
pub struct FeatureExtractor {
    params: FeatureParams,
    segmenter: Segmenter,
    tracer: ContourTracer,
    extrema: Vec<Extremum>,
    coarse: Vec<Extremum>,
    scratch: Vec<u16>,
    hand_pixels: Vec<u32>,
    rng: u64,
}

impl FeatureExtractor {
    /// An extractor with these settings.
    pub fn new(params: FeatureParams) -> FeatureExtractor {
        FeatureExtractor {
            segmenter: Segmenter::new(params.segment.clone()),
            rng: params.sample_seed | 1,
            params,
            tracer: ContourTracer::default(),
            extrema: Vec::new(),
            coarse: Vec::new(),
            scratch: Vec::new(),
            hand_pixels: Vec::new(),
        }
    }

    /// Extracts the features of one depth frame (u16 mm) into `out`.
    pub fn extract_into(&mut self, depth: &[u16], camera: &PinholeCamera, out: &mut Features) -> Result<(), Error> {
        let (w, h) = (camera.width, camera.height);
        let seg = self.segmenter.segment(depth, camera)?;
        out.mask_area = seg.area;
        out.plane = seg.plane;
        out.filled_dropouts = seg.filled;
        out.wrist = seg.wrist;
        out.arm_cuts.clear();
        out.arm_cuts.extend_from_slice(seg.arm_cuts);
        // the hand's pixels with a depth, row-major: the component's pixel list, filtered
        self.hand_pixels.clear();
        self.hand_pixels.extend(seg.pixels.iter().filter(|&&i| depth[i as usize] != 0));
        out.contour.clear();
        out.contour.extend_from_slice(self.tracer.trace(self.segmenter.mask(), w, h));
        out.k = k_for_area(out.mask_area, &self.params.curvature);
        k_curvature_extrema(&out.contour, out.k, (w, h), &self.params.curvature, &mut self.extrema);
        let factor = self.params.curvature.coarse_k_factor;
        if factor > 0.0 {
            // the coarser scale's peaks where the fine one has nothing within k (see CurvatureParams)
            let coarse_k = (out.k as f64 * factor).round() as usize;
            k_curvature_extrema(&out.contour, coarse_k, (w, h), &self.params.curvature, &mut self.coarse);
            let n = out.contour.len();
            let fine = self.extrema.len();
            for &e in &self.coarse {
                let taken = self.extrema[..fine].iter().any(|f| {
                    let d = f.index.abs_diff(e.index);
                    d.min(n - d) <= out.k
                });
                if e.kind == ExtremumKind::Peak && !taken {
                    self.extrema.push(e);
                }
            }
            self.extrema.sort_by_key(|e| e.index);
        }
        let k = out.k as f64;
        let inset = self.params.inset_of_k * k;
        let radius = (0.15 * k).round().max(1.0) as i64;
        out.fingertips.clear();
        out.clefts.clear();
        let wrist_margin = self.params.wrist_margin_of_k * k;
        for e in &self.extrema {
            // the corners where the wrist's cut meets the outline (another arm's removal follows
            // that arm's surface up to the hand and leaves no corner of its own)
            if out.wrist.is_some_and(|cut| cut.distance(e.pixel) < wrist_margin) {
                continue;
            }
            match e.kind {
                ExtremumKind::Peak => {
                    // the depth read inside is the finger's near skin; its centre line lies one finger
                    // radius further along the ray (radius from the silhouette's width at ±k/2)
                    let n = out.contour.len();
                    let half = (out.k / 2).max(1);
                    let (a, b) = (out.contour[(e.index + n - half) % n], out.contour[(e.index + half) % n]);
                    let width_px = DVec2::new(a.0 as f64 - b.0 as f64, a.1 as f64 - b.1 as f64).length();
                    let position =
                        lift(depth, self.segmenter.mask(), camera, e.pixel, e.inward, inset, radius, &mut self.scratch)
                            .map(|p| {
                                let radius_mm = 0.5 * width_px * p.z / camera.fx;
                                p + p.normalize() * radius_mm
                            });
                    out.fingertips.push(Fingertip {
                        pixel: e.pixel,
                        position,
                        angle: e.angle,
                        contour_index: e.index,
                        label: None,
                        backed: outline_backed(
                            depth,
                            self.segmenter.mask(),
                            camera,
                            out.plane,
                            self.params.segment.above_plane_mm,
                            e.pixel,
                            self.params.backing_radius_px,
                        ),
                        outline_end: outline_end(depth, camera, e.pixel, -e.inward, self.params.unmeasured_reach_px),
                    });
                }
                ExtremumKind::Valley => out.clefts.push(e.pixel),
            }
        }
        label_fingertips(&mut out.fingertips, out.contour.len());
        self.silhouettes(depth, camera, out);
        self.samples(depth, camera, out);
        Ok(())
    }

    /// Extracts the features of one depth frame.
    pub fn extract(&mut self, depth: &[u16], camera: &PinholeCamera) -> Result<Features, Error> {
        let mut out = Features::default();
        self.extract_into(depth, camera, &mut out)?;
        Ok(out)
    }

    /// The contour between the clefts (valleys) around each fingertip, cropped and down-sampled.
    fn silhouettes(&mut self, depth: &[u16], camera: &PinholeCamera, out: &mut Features) {
        out.silhouettes.clear();
        let n = out.contour.len();
        if n == 0 {
            return;
        }
        let k = out.k as f64;
        let max_half = (self.params.max_silhouette_of_k * k).round() as usize;
        let min_len = (self.params.min_silhouette_of_k * k).round() as usize;
        let valleys: Vec<usize> =
            self.extrema.iter().filter(|e| e.kind == ExtremumKind::Valley).map(|e| e.index).collect();
        let step = self.params.silhouette_step.max(1);
        let inset = self.params.inset_of_k * k;
        let radius = (0.15 * k).round().max(1.0) as i64;
        for (f, tip) in out.fingertips.iter().enumerate() {
            let t = tip.contour_index;
            // distance along the contour to the nearest valley before and after the tip
            let before =
                valleys.iter().map(|v| (t + n - v) % n).filter(|d| *d > 0).min().unwrap_or(max_half).min(max_half);
            let after =
                valleys.iter().map(|v| (v + n - t) % n).filter(|d| *d > 0).min().unwrap_or(max_half).min(max_half);
            if before + after < min_len {
                continue;
            }
            let mut sil = FingerSilhouette { fingertip: f, pixels: Vec::new(), points: Vec::new() };
            let mut offset = 0;
            while offset <= before + after {
                let i = (t + n - before + offset) % n;
                let pixel = out.contour[i];
                // inward at this point: toward the contour's local centre (the midpoint of ±k/2 neighbours)
                let half = (out.k / 2).max(1);
                let (a, b) = (out.contour[(i + n - half) % n], out.contour[(i + half) % n]);
                let mid = DVec2::new((a.0 + b.0) as f64 * 0.5, (a.1 + b.1) as f64 * 0.5);
                let inward = (mid - DVec2::new(pixel.0 as f64, pixel.1 as f64)).normalize_or_zero();
                sil.pixels.push(pixel);
                if let Some(p) =
                    lift(depth, self.segmenter.mask(), camera, pixel, inward, inset, radius, &mut self.scratch)
                {
                    sil.points.push(p);
                }
                offset += step;
            }
            out.silhouettes.push(sil);
        }
    }

    fn next(&mut self) -> u64 {
        self.rng ^= self.rng >> 12;
        self.rng ^= self.rng << 25;
        self.rng ^= self.rng >> 27;
        self.rng.wrapping_mul(0x2545_F491_4F6C_DD1D)
    }

    /// Draws the surface samples of the last extracted frame again (the polygon level re-draws every
    /// iteration); `depth` and `camera` must be that frame's.
    pub fn redraw_samples(&mut self, depth: &[u16], camera: &PinholeCamera, out: &mut Features) {
        self.samples(depth, camera, out);
    }

    fn samples(&mut self, depth: &[u16], camera: &PinholeCamera, out: &mut Features) {
        out.samples.clear();
        if self.hand_pixels.is_empty() || depth.len() != camera.width * camera.height {
            return;
        }
        for _ in 0..self.params.samples {
            let r = self.next();
            let i = self.hand_pixels[(r % self.hand_pixels.len() as u64) as usize] as usize;
            out.samples.push(camera.unproject((i % camera.width) as f64, (i / camera.width) as f64, depth[i] as f64));
        }
    }
}

/// Whether the hand's outline at contour pixel `at` is seen against measured background: within
/// `radius` pixels lies a pixel outside `mask` (the hand) with a depth that stands less than
/// `above_plane_mm` over `plane` (the typing surface; without a plane, any depth at least 10 mm behind
/// the pixel's own). A contour against unknown depth says where the measurement stops, not where the
/// hand does: structured light leaves the projector's shadow and skin too oblique to read unmeasured
/// beside a finger, and the mask then ends inside it.
pub fn outline_backed(
    depth: &[u16],
    mask: &[u8],
    camera: &PinholeCamera,
    plane: Option<SurfacePlane>,
    above_plane_mm: f64,
    at: (u32, u32),
    radius: u32,
) -> bool {
    let (w, h) = (camera.width as i64, camera.height as i64);
    if depth.len() != camera.width * camera.height || mask.len() != depth.len() {
        return false;
    }
    let (u0, v0, r) = (at.0 as i64, at.1 as i64, radius as i64);
    if u0 >= w || v0 >= h {
        return false;
    }
    let own = depth[(v0 * w + u0) as usize] as f64;
    for v in (v0 - r).max(0)..=(v0 + r).min(h - 1) {
        for u in (u0 - r).max(0)..=(u0 + r).min(w - 1) {
            let i = (v * w + u) as usize;
            if mask[i] != 0 || depth[i] == 0 {
                continue;
            }
            let z = depth[i] as f64;
            let background = match plane {
                Some(p) => p.height(camera.unproject(u as f64, v as f64, z)) < above_plane_mm,
                None => own > 0.0 && z > own + 10.0,
            };
            if background {
                return true;
            }
        }
    }
    false
}

/// Where an outline that ends at contour pixel `at` ends as well as the depth says: stepping a pixel at
/// a time from `at` along `outward` (a unit vector), when the first steps find no measurement and a
/// measured pixel follows within `reach` steps, the middle between `at` and that pixel; otherwise
/// `at` (the pixel beyond is measured, or the unmeasured stretch runs past `reach` or off the image).
/// A depth sensor leaves a rim of a surface unmeasured where the surface turns away or the pattern
/// cannot be read there (a colour-stripe decoder loses the rows across a fingertip's rounded end, a
/// time-of-flight camera the mixed pixels of an edge): the outline lies somewhere in that stretch,
/// and its middle is off by at most half of it either way.
pub fn outline_end(depth: &[u16], camera: &PinholeCamera, at: (u32, u32), outward: DVec2, reach: u32) -> (f64, f64) {
    let start = DVec2::new(at.0 as f64, at.1 as f64);
    let (w, h) = (camera.width, camera.height);
    if depth.len() != w * h || !outward.is_finite() || outward.length_squared() < 1e-12 {
        return (start.x, start.y);
    }
    let dir = outward.normalize();
    for step in 1..=reach {
        let p = start + dir * step as f64;
        let (u, v) = ((p.x + 0.5).floor(), (p.y + 0.5).floor());
        if u < 0.0 || v < 0.0 || u >= w as f64 || v >= h as f64 {
            break;
        }
        if depth[v as usize * w + u as usize] != 0 {
            if step == 1 {
                break;
            }
            let end = start + dir * (0.5 * step as f64);
            return (end.x, end.y);
        }
    }
    (start.x, start.y)
}

/// Labels five fingertips thumb..little by their order along the contour. The five lie on one stretch
/// of the contour (the longest gap between consecutive tips is the palm and wrist); of its two ends, the
/// thumb is the one farther from its neighbouring tip (the thumb–index gap is the hand's widest), which
/// holds for either hand and the palm facing the camera or away. With any other count, no labels: the
/// tracker assigns them.
pub fn label_fingertips(tips: &mut [Fingertip], contour_len: usize) {
    for t in tips.iter_mut() {
        t.label = None;
    }
    if tips.len() != 5 || contour_len == 0 {
        return;
    }
    let mut order: Vec<usize> = (0..5).collect();
    order.sort_by_key(|i| tips[*i].contour_index);
    // rotate so the largest gap along the contour (wrap-around included) falls between last and first
    let gap = |a: usize, b: usize| (tips[b].contour_index + contour_len - tips[a].contour_index) % contour_len;
    let widest = (0..5).max_by_key(|k| gap(order[*k], order[(k + 1) % 5])).unwrap_or(4);
    order.rotate_left((widest + 1) % 5);
    let dist = |a: usize, b: usize| {
        let (p, q) = (tips[a].pixel, tips[b].pixel);
        (p.0 as f64 - q.0 as f64).hypot(p.1 as f64 - q.1 as f64)
    };
    if dist(order[4], order[3]) > dist(order[0], order[1]) {
        order.reverse();
    }
    for (finger, i) in Finger::ALL.iter().zip(order) {
        tips[i].label = Some(*finger);
    }
}
