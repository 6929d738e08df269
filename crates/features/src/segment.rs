//! Hand segmentation: the paper's depth threshold, then removal of the typing surface — its dominant
//! plane fitted robustly (RANSAC over sampled pixels, refined by least squares, refreshed every few
//! frames) — keeping what stands above it by a margin, and the largest 8-connected component.

use glam::{DMat3, DVec3};
use mlfm_kinematics::PinholeCamera;

use crate::Error;

/// Settings of [`Segmenter`].
#[derive(Debug, Clone, PartialEq)]
pub struct SegmentParams {
    /// Depths below this are not the hand (mm).
    pub min_depth_mm: u16,
    /// Depths beyond this are background (mm): the paper's threshold.
    pub max_depth_mm: u16,
    /// A pixel belongs to the surface plane within this distance (mm).
    pub plane_inlier_mm: f64,
    /// The hand is what stands at least this far above the plane (mm); a fingertip touching the desk
    /// keeps its pixels down to this height.
    pub above_plane_mm: f64,
    /// RANSAC hypotheses per fit.
    pub ransac_iterations: usize,
    /// Pixels sampled to score a hypothesis.
    pub ransac_samples: usize,
    /// Refit the plane every this many frames (the desk does not move); at once while none is known or
    /// when the current one no longer fits the frame.
    pub refit_every: usize,
    /// A plane needs this fraction of the sampled pixels as inliers to count.
    pub min_plane_fraction: f64,
    /// Clean the thresholded mask with a 3×3 majority filter: removes the spurs that flying pixels
    /// and speckle leave on the outline and fills the notches of dropouts at depth edges, which would
    /// otherwise make false k-curvature peaks.
    pub majority_filter: bool,
    /// The majority filter leaves out a measured pixel that would join two separate parts of the
    /// mask around it (Yokoi's 8-connectivity number of its 3×3 ring ≥ 2): the seam of background
    /// between two fingers that touch in the image stays open, where the filter would bridge it
    /// (a seam one pixel wide always has 6 of 9 set around it).
    pub majority_keeps_seams: bool,
    /// A pixel of the thresholded mask whose depth differs by more than this (mm) from that of every
    /// measured 4-neighbour is a flying pixel — a depth edge's mix of the two sides, standing alone
    /// between them — and leaves the mask before the majority filter, which then treats it as the
    /// measured background it stands in for (a seam between two fingers stays open across it).
    /// Infinite: off.
    pub flying_pixel_mm: f64,
    /// When to fill pixels without a measurement (depth 0) that a closing of the mask by a square of
    /// half-size `fill_unknown_mm` (mm at the desk's distance) would add: dropout blobs on the hand (a
    /// saturated or absorbing spot, a specular patch) then no longer notch its outline or sever a
    /// finger, while measured background stays background. The fill also closes a gap between two
    /// fingers that the sensor dropped whole, so by default ([`FillUnknown::WhenEnclosed`]) it runs
    /// only on frames whose mask encloses dropouts (docs/FEATURES.md has the figures).
    pub fill_unknown: FillUnknown,
    /// Half-size of the fill's closing (mm at the desk's distance).
    pub fill_unknown_mm: f64,
    /// [`FillUnknown::WhenEnclosed`] fills when the unknown pixels that the mask encloses (holes in
    /// it, touching neither measured background nor the mask's box) exceed this fraction of its area.
    pub fill_enclosed_fraction: f64,
    /// Cut a forearm that enters from the image border at the wrist.
    pub cut_forearm: bool,
    /// The wrist line lies this many palm radii from the palm's centre toward the border.
    pub wrist_of_palm_radius: f64,
    /// Where the mask crosses the image border in two or more places at least this wide (mm), more
    /// than one arm enters the image (the other forearm lying across it, say): the palm lies more
    /// than two of its radii from each, the arm nearest the palm is cut at the wrist as a lone one
    /// is, and every other one at the same distance from the palm toward its own crossing, by a fill
    /// from its border pixels through the pixels beyond that line whose depth runs on without a step
    /// (a finger over the arm stays).
    pub arm_min_width_mm: f64,
    /// The largest depth step between neighbouring pixels of one arm in that fill (mm).
    pub arm_step_mm: u16,
    /// Seed of the sampling.
    pub seed: u64,
}

impl Default for SegmentParams {
    fn default() -> Self {
        SegmentParams {
            min_depth_mm: 100,
            max_depth_mm: 1500,
            plane_inlier_mm: 4.0,
            above_plane_mm: 5.0,
            ransac_iterations: 64,
            ransac_samples: 1500,
            refit_every: 30,
            min_plane_fraction: 0.2,
            majority_filter: true,
            majority_keeps_seams: true,
            flying_pixel_mm: 20.0,
            fill_unknown: FillUnknown::WhenEnclosed,
            fill_unknown_mm: 6.0,
            fill_enclosed_fraction: 0.02,
            cut_forearm: true,
            wrist_of_palm_radius: 1.1,
            arm_min_width_mm: 40.0,
            arm_step_mm: 10,
            seed: 0x6d6c_666d,
        }
    }
}

/// When [`Segmenter::segment`] fills dropouts on the hand ([`SegmentParams::fill_unknown`]).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum FillUnknown {
    /// Never.
    Never,
    /// On frames where the mask encloses unknown pixels beyond [`SegmentParams::fill_enclosed_fraction`]
    /// of its area. A hand's mask has no holes of its own (a ring of thumb and finger encloses
    /// measured desk, not unknown pixels), so enclosed dropouts are blobs lost on the skin, and the
    /// sensor that drops them inside the outline drops them across it too. Sensors that lose only
    /// the pixels along depth edges (the outline, the gaps between fingers) enclose next to none.
    WhenEnclosed,
    /// On every frame.
    Always,
}

/// A plane `normal·x = offset` in the camera frame, `normal` unit and pointing toward the camera.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SurfacePlane {
    /// Unit normal, toward the camera (negative z component).
    pub normal: DVec3,
    /// Offset.
    pub offset: f64,
    /// Fraction of the scored pixels within the inlier distance.
    pub inlier_fraction: f64,
}

impl SurfacePlane {
    /// Height of a camera-frame point above the plane (mm, positive toward the camera).
    pub fn height(&self, p: DVec3) -> f64 {
        self.normal.dot(p) - self.offset
    }
}

/// The line the forearm was cut at (pixels): the hand keeps the pixels `x` with
/// `(x − center)·axis ≤ limit`; `axis` is a unit vector toward the image border the arm crosses.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct WristCut {
    /// The palm's centre (pixels).
    pub center: (f64, f64),
    /// Unit direction from the palm toward where the arm leaves the image.
    pub axis: (f64, f64),
    /// The line's distance from `center` along `axis` (pixels).
    pub limit: f64,
}

impl WristCut {
    /// How far pixel `(x, y)` lies on the hand's side of the cut (pixels; negative beyond it).
    pub fn distance(&self, (x, y): (u32, u32)) -> f64 {
        self.limit - ((x as f64 - self.center.0) * self.axis.0 + (y as f64 - self.center.1) * self.axis.1)
    }
}

/// An inclusive pixel box; empty when `x0 > x1`.
#[derive(Debug, Clone, Copy, PartialEq)]
struct Rect {
    x0: usize,
    y0: usize,
    x1: usize,
    y1: usize,
}

impl Rect {
    const EMPTY: Rect = Rect { x0: usize::MAX, y0: usize::MAX, x1: 0, y1: 0 };

    fn is_empty(&self) -> bool {
        self.x0 > self.x1 || self.y0 > self.y1
    }

    fn include(&mut self, x: usize, y: usize) {
        self.x0 = self.x0.min(x);
        self.y0 = self.y0.min(y);
        self.x1 = self.x1.max(x);
        self.y1 = self.y1.max(y);
    }

    fn width(&self) -> usize {
        self.x1 + 1 - self.x0
    }
}

/// A per-stream segmenter that keeps its buffers and its plane between frames.
#[derive(Debug, Clone)]
pub struct Segmenter {
    params: SegmentParams,
    plane: Option<SurfacePlane>,
    frames_since_fit: usize,
    rng: u64,
    mask: Vec<u8>,
    labels: Vec<u32>,
    /// connected-component labelling: runs, the first run of each row, union–find parents, sizes
    runs: Vec<Run>,
    /// rows of the majority filter
    bytes: Vec<u8>,
    row_starts: Vec<u32>,
    parent: Vec<u32>,
    sizes: Vec<usize>,
    valid: Vec<u32>,
    /// per pixel, the interval of depths that are hand (`low > high`: none), for the plane and
    /// camera of `interval_key`
    low: Vec<u16>,
    high: Vec<u16>,
    /// per row, which end of its intervals is the same for all (see [`RowKind`])
    row_kinds: Vec<RowKind>,
    interval_key: Option<[u64; 9]>,
    /// [`FillUnknown::WhenEnclosed`]: frames since the last enclosure test and since the last fill
    frames_since_enclosure_test: usize,
    frames_since_fill: usize,
    /// the unknown-pixel flood of [`enclosed_unknown`]
    flood: Vec<u8>,
    stack: Vec<u32>,
    /// the last frame's wrist cut, where it removed pixels
    wrist: Option<WristCut>,
    /// the last frame's cuts of other arms, where they removed pixels
    arm_cuts: Vec<WristCut>,
    /// where the mask crosses the image border
    crossings: Vec<Crossing>,
    /// the means (box coordinates) of the crossings the palm must stay away from
    targets: Vec<(f64, f64)>,
    /// the other arms' removal
    arms: ArmScratch,
}

/// Buffers of [`remove_arm`].
#[derive(Debug, Clone, Default)]
struct ArmScratch {
    /// the fill: pixel and the depth it carries
    stack: Vec<(u32, u16)>,
    /// the pixels it reached
    reached: Vec<u32>,
    /// their offsets across the arm
    offsets: Vec<f64>,
    /// the pixels of other arms removed this frame: background to the palm's distance transform
    gone: Vec<u32>,
}

/// The result of one frame.
#[derive(Debug, Clone, Copy)]
pub struct Segmentation<'a> {
    /// 1 for hand pixels, 0 elsewhere, row-major.
    pub mask: &'a [u8],
    /// Hand pixels.
    pub area: usize,
    /// Indices of the hand pixels (row-major), `area` of them.
    pub pixels: &'a [u32],
    /// The typing surface, if one was found.
    pub plane: Option<SurfacePlane>,
    /// Whether dropouts on the hand were filled ([`SegmentParams::fill_unknown`]).
    pub filled: bool,
    /// Where the forearm was cut off ([`SegmentParams::cut_forearm`]), if it was.
    pub wrist: Option<WristCut>,
    /// Where other arms entering the image were cut off ([`SegmentParams::arm_min_width_mm`]).
    pub arm_cuts: &'a [WristCut],
}

impl Segmenter {
    /// A segmenter with these settings.
    pub fn new(params: SegmentParams) -> Segmenter {
        let rng = params.seed | 1;
        Segmenter {
            params,
            plane: None,
            frames_since_fit: usize::MAX,
            rng,
            mask: Vec::new(),
            labels: Vec::new(),
            runs: Vec::new(),
            bytes: Vec::new(),
            row_starts: Vec::new(),
            parent: Vec::new(),
            sizes: Vec::new(),
            valid: Vec::new(),
            low: Vec::new(),
            high: Vec::new(),
            row_kinds: Vec::new(),
            interval_key: None,
            frames_since_enclosure_test: usize::MAX,
            frames_since_fill: usize::MAX,
            flood: Vec::new(),
            stack: Vec::new(),
            wrist: None,
            arm_cuts: Vec::new(),
            crossings: Vec::new(),
            targets: Vec::new(),
            arms: ArmScratch::default(),
        }
    }

    fn next(&mut self) -> u64 {
        // xorshift64*
        self.rng ^= self.rng >> 12;
        self.rng ^= self.rng << 25;
        self.rng ^= self.rng >> 27;
        self.rng.wrapping_mul(0x2545_F491_4F6C_DD1D)
    }

    /// The current surface plane.
    pub fn plane(&self) -> Option<SurfacePlane> {
        self.plane
    }

    /// Segments one depth frame (u16 mm, 0 = no measurement).
    pub fn segment(&mut self, depth: &[u16], camera: &PinholeCamera) -> Result<Segmentation<'_>, Error> {
        let (w, h) = (camera.width, camera.height);
        if depth.len() != w * h {
            return Err(Error::FrameSize { got: depth.len(), width: w, height: h });
        }
        if self.plane.is_none()
            || self.frames_since_fit >= self.params.refit_every
            || !self.plane_still_fits(depth, camera)
        {
            self.fit_plane(depth, camera);
            self.frames_since_fit = 0;
        }
        self.frames_since_fit += 1;
        let (lo, hi) = (self.params.min_depth_mm, self.params.max_depth_mm);
        let margin = self.params.above_plane_mm;
        // height above the plane of pixel (u, v) at depth z is z·(n·ray(u, v)) − d, and n·ray is linear
        // in u and v: a·u + b·v + c
        let (a, b, c, offset) = match self.plane {
            Some(pl) => {
                let n = pl.normal;
                let c = n.z - n.x * camera.cx / camera.fx - n.y * camera.cy / camera.fy;
                (n.x / camera.fx, n.y / camera.fy, c, Some(pl.offset))
            }
            None => (0.0, 0.0, 0.0, None),
        };
        // without a plane everything in range stands "above" it
        let (b, c, off, margin) = match offset {
            Some(off) => (b, c, off, margin),
            None => (0.0, 1.0, f64::NEG_INFINITY, 0.0),
        };
        // Per pixel, the depths that pass — in range and `z·(a·u + b·v + c) − offset > margin` — are
        // one interval (the test is monotone in z, rounding included), so a map of intervals, made
        // again only when the plane or the camera changes, turns the per-frame test into two u16
        // comparisons per pixel.
        let key = [a, b, c, off, margin, f64::from(lo), f64::from(hi), w as f64, h as f64].map(f64::to_bits);
        if self.interval_key != Some(key) {
            self.interval_key = Some(key);
            self.low.clear();
            self.high.clear();
            for v in 0..h {
                let row_term = b * v as f64 + c;
                let mut hint = 0u16;
                for u in 0..w {
                    let (l, h) = passing_depths(a * u as f64 + row_term, off, margin, lo, hi, hint);
                    // the boundary is the end that is not lo or hi
                    hint = if l > lo { l } else { h };
                    self.low.push(l);
                    self.high.push(h);
                }
            }
            // in a row where every non-empty interval ends at `hi` (< u16::MAX), an empty one can be
            // written as starting past it and the high map is not read; where every one starts at
            // `lo` (> 0), an empty one can be written as ending before it and the low map is not
            // read. Which of the two depends on the plane's orientation; one of them holds for most
            // rows of a desk in view, often all.
            self.row_kinds.clear();
            for (low, high) in self.low.chunks_exact_mut(w).zip(self.high.chunks_exact_mut(w)) {
                let kind = if hi < u16::MAX && low.iter().zip(&*high).all(|(l, h)| l > h || *h == hi) {
                    for (l, h) in low.iter_mut().zip(&*high) {
                        if *l > *h {
                            *l = u16::MAX;
                        }
                    }
                    RowKind::EndsAtFar
                } else if lo > 0 && low.iter().zip(&*high).all(|(l, h)| l > h || *l == lo) {
                    for (l, h) in low.iter().zip(high.iter_mut()) {
                        if *l > *h {
                            *h = 0;
                        }
                    }
                    RowKind::StartsAtNear
                } else {
                    RowKind::General
                };
                self.row_kinds.push(kind);
            }
        }
        // every pixel is written by the test below
        self.mask.resize(w * h, 0);
        // the box of the thresholded pixels: every later pass runs inside it (the hand is a fraction
        // of the image)
        let mut rect = Rect::EMPTY;
        for (v, (((row, out), low), high)) in depth
            .chunks_exact(w)
            .zip(self.mask.chunks_exact_mut(w))
            .zip(self.low.chunks_exact(w))
            .zip(self.high.chunks_exact(w))
            .enumerate()
        {
            // the OR of the row's mask, with the test (one pass, vectorised)
            let mut any = 0u8;
            match self.row_kinds[v] {
                RowKind::EndsAtFar => {
                    for u in 0..w {
                        out[u] = u8::from((row[u] >= low[u]) & (row[u] <= hi));
                        any |= out[u];
                    }
                }
                RowKind::StartsAtNear => {
                    for u in 0..w {
                        out[u] = u8::from((row[u] >= lo) & (row[u] <= high[u]));
                        any |= out[u];
                    }
                }
                RowKind::General => {
                    for u in 0..w {
                        out[u] = u8::from((row[u] >= low[u]) & (row[u] <= high[u]));
                        any |= out[u];
                    }
                }
            }
            if any != 0 {
                let first = first_set(out).unwrap_or(0);
                let last = last_set(out).unwrap_or(0);
                rect.include(first, v);
                rect.include(last, v);
            }
        }
        if self.params.flying_pixel_mm.is_finite() && !rect.is_empty() {
            drop_flying_pixels(&mut self.mask, depth, w, h, rect, self.params.flying_pixel_mm);
        }
        if self.params.majority_filter {
            rect = majority_3x3(&mut self.mask, depth, self.params.majority_keeps_seams, &mut self.bytes, w, h, rect);
        }
        let fill = self.params.fill_unknown_mm > 0.0
            && !rect.is_empty()
            && match self.params.fill_unknown {
                FillUnknown::Never => false,
                FillUnknown::Always => true,
                FillUnknown::WhenEnclosed => {
                    // tested on every frame of a stream that filled within the last second or so, on
                    // every eighth frame of one that did not (the test costs a tenth of the
                    // extraction; a sensor's dropouts do not change from frame to frame)
                    self.frames_since_enclosure_test = self.frames_since_enclosure_test.saturating_add(1);
                    self.frames_since_fill = self.frames_since_fill.saturating_add(1);
                    let mut fill = false;
                    if self.frames_since_fill <= ENCLOSURE_TEST_EVERY_FRAME_AFTER_FILL
                        || self.frames_since_enclosure_test >= ENCLOSURE_TEST_EVERY
                    {
                        self.frames_since_enclosure_test = 0;
                        let (enclosed, area) =
                            enclosed_unknown(&self.mask, depth, w, rect, &mut self.flood, &mut self.stack);
                        fill = enclosed as f64 > self.params.fill_enclosed_fraction * area as f64;
                        if fill {
                            self.frames_since_fill = 0;
                        }
                    }
                    fill
                }
            };
        if fill {
            // the holes first, whatever their size (a blob wider than the closing stays open to it,
            // and a hole in the palm would move its inscribed disc onto the forearm)
            if self.params.fill_unknown == FillUnknown::Always {
                enclosed_unknown(&self.mask, depth, w, rect, &mut self.flood, &mut self.stack);
            }
            let pw = rect.width() + 2;
            for y in 0..rect.y1 + 1 - rect.y0 {
                for x in 0..rect.width() {
                    if self.flood[(y + 1) * pw + x + 1] == ENCLOSED {
                        self.mask[(rect.y0 + y) * w + rect.x0 + x] = 1;
                    }
                }
            }
            // the desk's distance along the optical axis sets the pixels per mm
            let z0 = self.plane.map_or(500.0, |p| (p.offset / p.normal.z).abs()).clamp(100.0, 5000.0);
            let r = (self.params.fill_unknown_mm * camera.fx.min(camera.fy) / z0).round() as usize;
            if r > 0 {
                fill_unknown(&mut self.mask, depth, &mut self.labels, w, h, r.min(64));
            }
        }
        if fill {
            // the fill reaches at most its square's half-size beyond the mask
            rect = Rect::EMPTY;
            for (v, row) in self.mask.chunks_exact(w).enumerate() {
                if let (Some(first), Some(last)) = (first_set(row), last_set(row)) {
                    rect.include(first, v);
                    rect.include(last, v);
                }
            }
        }
        // from here on, only the component's box holds mask pixels
        let (mut area, mut first, rect) = self.keep_largest_component(w, rect);
        self.wrist = None;
        self.arm_cuts.clear();
        self.arms.gone.clear();
        let focal = 0.5 * (camera.fx + camera.fy);
        if self.params.cut_forearm && area > 0 {
            let mut cut = self.cut_forearm(depth, w, h, focal, rect, true);
            let mut rect = rect;
            if cut == Cut::ArmsRemoved {
                // the other arms are gone: the hand's component, its own arm cut at its palm
                (_, _, rect) = self.keep_largest_component(w, rect);
                cut = self.cut_forearm(depth, w, h, focal, rect, false);
                if cut == Cut::NotRun {
                    cut = Cut::Ran;
                }
            }
            if cut != Cut::NotRun {
                // the cut may leave crumbs of the arm: take the hand's component again
                (area, first, _) = self.keep_largest_component(w, rect);
            }
        }
        Ok(Segmentation {
            mask: &self.mask,
            area,
            pixels: &self.labels[first..first + area],
            plane: self.plane,
            filled: fill,
            wrist: self.wrist,
            arm_cuts: &self.arm_cuts,
        })
    }

    /// The mask of the last [`Segmenter::segment`] (1 for hand pixels, 0 elsewhere, row-major).
    pub fn mask(&self) -> &[u8] {
        &self.mask
    }

    /// Whether the current plane still holds a fair share of this frame's pixels (a moved camera or desk
    /// triggers a refit at once): scored on 200 sampled pixels.
    fn plane_still_fits(&mut self, depth: &[u16], camera: &PinholeCamera) -> bool {
        let Some(plane) = self.plane else {
            return false;
        };
        let (lo, hi) = (self.params.min_depth_mm, self.params.max_depth_mm);
        let (mut valid, mut inliers) = (0usize, 0usize);
        for _ in 0..200 {
            let i = (self.next() % depth.len().max(1) as u64) as usize;
            let d = depth[i];
            if (lo..=hi).contains(&d) {
                valid += 1;
                let p = camera.unproject((i % camera.width) as f64, (i / camera.width) as f64, d as f64);
                if plane.height(p).abs() < self.params.plane_inlier_mm {
                    inliers += 1;
                }
            }
        }
        valid > 0 && inliers as f64 >= 0.5 * self.params.min_plane_fraction * valid as f64
    }

    /// RANSAC over sampled valid pixels, then a least-squares refit on the inliers.
    fn fit_plane(&mut self, depth: &[u16], camera: &PinholeCamera) {
        let w = camera.width;
        let (lo, hi) = (self.params.min_depth_mm, self.params.max_depth_mm);
        self.valid.clear();
        self.valid.extend((0..depth.len() as u32).filter(|&i| (lo..=hi).contains(&depth[i as usize])));
        if self.valid.len() < 3 {
            self.plane = None;
            return;
        }
        let point =
            |i: u32| camera.unproject((i as usize % w) as f64, (i as usize / w) as f64, depth[i as usize] as f64);
        let samples: Vec<DVec3> = (0..self.params.ransac_samples)
            .map(|_| {
                let k = (self.next() % self.valid.len() as u64) as usize;
                point(self.valid[k])
            })
            .collect();
        let tol = self.params.plane_inlier_mm;
        let mut best: Option<(usize, DVec3, f64)> = None;
        for _ in 0..self.params.ransac_iterations {
            let pick = [0, 1, 2].map(|_| samples[(self.next() % samples.len() as u64) as usize]);
            let n = (pick[1] - pick[0]).cross(pick[2] - pick[0]);
            if n.length_squared() < 1e-6 {
                continue;
            }
            let n = n.normalize();
            let d = n.dot(pick[0]);
            let count = samples.iter().filter(|p| (n.dot(**p) - d).abs() < tol).count();
            if best.is_none_or(|b| count > b.0) {
                best = Some((count, n, d));
            }
        }
        let Some((count, n, d)) = best else {
            self.plane = None;
            return;
        };
        let fraction = count as f64 / samples.len() as f64;
        if fraction < self.params.min_plane_fraction {
            self.plane = None;
            return;
        }
        // least squares on the inliers: centroid and the covariance's weakest direction
        let inliers: Vec<DVec3> = samples.into_iter().filter(|p| (n.dot(*p) - d).abs() < tol).collect();
        let centroid = inliers.iter().copied().sum::<DVec3>() / inliers.len() as f64;
        let mut cov = DMat3::ZERO;
        for p in &inliers {
            let q = *p - centroid;
            cov += DMat3::from_cols(q * q.x, q * q.y, q * q.z);
        }
        // power iteration on (trace·I − C) finds C's smallest eigenvector
        let shifted = DMat3::from_diagonal(DVec3::splat(cov.x_axis.x + cov.y_axis.y + cov.z_axis.z)) - cov;
        let mut normal = n;
        for _ in 0..50 {
            normal = (shifted * normal).normalize_or(n);
        }
        if normal.z > 0.0 {
            normal = -normal;
        }
        self.plane = Some(SurfacePlane { normal, offset: normal.dot(centroid), inlier_fraction: fraction });
    }

    /// Cuts a forearm entering from the image border at the wrist: the palm's centre and radius are the
    /// maximum over the mask of a chamfer distance transform to what is measured not to stand above the
    /// plane, within the mask's box (the largest inscribed disc, which is the palm's; dropouts and the
    /// rims the majority filter cleared around them do not end it);
    /// the arm's axis runs from there to the mean of the mask's border pixels; pixels beyond the line
    /// across that axis at `wrist_of_palm_radius` palm radii are removed. Returns whether it ran (and so
    /// used `labels` as scratch: the component must be taken again).
    fn cut_forearm(&mut self, depth: &[u16], w: usize, h: usize, focal: f64, rect: Rect, others: bool) -> Cut {
        if rect.is_empty() {
            return Cut::NotRun;
        }
        // the mask's pixels on the image border (only where the mask's box touches it)
        let (mut bx, mut by, mut nb) = (0.0, 0.0, 0usize);
        let mut border = |x: usize, y: usize| {
            if self.mask[y * w + x] != 0 {
                bx += x as f64;
                by += y as f64;
                nb += 1;
            }
        };
        for x in rect.x0..=rect.x1 {
            if rect.y0 == 0 {
                border(x, 0);
            }
            if rect.y1 + 1 == h && h > 1 {
                border(x, h - 1);
            }
        }
        for y in rect.y0.max(1)..=rect.y1.min(h.saturating_sub(2)) {
            if rect.x0 == 0 {
                border(0, y);
            }
            if rect.x1 + 1 == w && w > 1 {
                border(w - 1, y);
            }
        }
        if nb == 0 {
            return Cut::NotRun;
        }
        // the arms that cross the border: with two or more, the palm keeps away from each, and the
        // one nearest it is the hand's own (box coordinates in `targets`)
        border_crossings(&self.mask, depth, w, h, &mut self.crossings);
        let min_width = self.params.arm_min_width_mm;
        self.crossings.retain(|c| c.width_mm(focal) >= min_width);
        self.targets.clear();
        if self.crossings.len() >= 2 {
            self.targets.extend(self.crossings.iter().map(|c| {
                let (x, y) = c.mean();
                (x - rect.x0 as f64, y - rect.y0 as f64)
            }));
        } else {
            self.crossings.clear();
            self.targets.push((bx / nb as f64 - rect.x0 as f64, by / nb as f64 - rect.y0 as f64));
        }
        // chamfer (3-4) distance transform of the mask inside its box, two passes, in `labels` as
        // u32, with a frame of background around the box: the box's edges act as the image's
        // (outside it, the mask is empty) without a test per pixel
        let (rw, rh) = (rect.width(), rect.y1 + 1 - rect.y0);
        let pw = rw + 2;
        self.labels.clear();
        self.labels.resize(pw * (rh + 2), 0);
        const FAR: u32 = u32::MAX / 2;
        for y in 0..rh {
            let row = &self.mask[(rect.y0 + y) * w + rect.x0..=(rect.y0 + y) * w + rect.x1];
            let depth_row = &depth[(rect.y0 + y) * w + rect.x0..=(rect.y0 + y) * w + rect.x1];
            let out = &mut self.labels[(y + 1) * pw + 1..(y + 1) * pw + 1 + rw];
            // distances to what is measured not to stand above the desk: neither a dropout nor the
            // rim the majority filter cleared around it says the hand ends there (a palm whose
            // dropouts run into one another and out to its outline stays open to the fill, and would
            // lose to the arm)
            let v = rect.y0 + y;
            let (lo, hi) = (self.params.min_depth_mm, self.params.max_depth_mm);
            let low = &self.low[v * w + rect.x0..=v * w + rect.x1];
            let high = &self.high[v * w + rect.x0..=v * w + rect.x1];
            let kind = self.row_kinds[v];
            for (k, ((d, m), z)) in out.iter_mut().zip(row).zip(depth_row).enumerate() {
                let stands = match kind {
                    RowKind::EndsAtFar => *z >= low[k] && *z <= hi,
                    RowKind::StartsAtNear => *z >= lo && *z <= high[k],
                    RowKind::General => *z >= low[k] && *z <= high[k],
                };
                *d = if *m != 0 || *z == 0 || stands { FAR } else { 0 };
            }
            // the forward pass sees no right neighbour: the image's edge there is background
            out[rw - 1] = out[rw - 1].min(3);
        }
        // the other arms removed before: background, not pixels that stand above the desk
        for &i in &self.arms.gone {
            let (x, y) = (i as usize % w, i as usize / w);
            if (rect.x0..=rect.x1).contains(&x) && (rect.y0..=rect.y1).contains(&y) {
                self.labels[(y - rect.y0 + 1) * pw + x - rect.x0 + 1] = 0;
            }
        }
        let d = &mut self.labels;
        let image_width = w;
        for y in 1..=rh {
            let (done, rest) = d.split_at_mut(y * pw);
            let above = &done[(y - 1) * pw..y * pw];
            let row = &mut rest[..pw];
            // the finished row's terms first: no dependency along the row, so this vectorises
            // (background stays 0: min(0, ·) = 0)
            for ((r, a), (al, ar)) in
                row[1..=rw].iter_mut().zip(&above[1..=rw]).zip(above[..rw].iter().zip(&above[2..]))
            {
                *r = (*r).min(a + 3).min(al + 4).min(ar + 4);
            }
            // then the one along the row
            let mut left = 0u32;
            for r in &mut row[1..=rw] {
                if *r != 0 {
                    left = (*r).min(left + 3);
                    *r = left;
                } else {
                    left = 0;
                }
            }
        }
        // the palm is the widest part in millimetres, not in pixels (a forearm nearer the camera, in a
        // tilted view, can be wider in the image: the distance times the depth compares in mm), and it
        // lies more than two of its radii from where the arm crosses the border (a foreshortened palm
        // can be as narrow as the arm)
        let mut best = (0u32, 0usize);
        // distance × depth, exact in integers
        let mut best_mm = 0u64;
        let targets = &self.targets;
        for y in (1..=rh).rev() {
            let depth_row = &depth[(rect.y0 + y - 1) * image_width + rect.x0..][..rw];
            let (head, tail) = d.split_at_mut((y + 1) * pw);
            let below = &tail[..pw];
            let row = &mut head[y * pw..];
            for ((r, b), (bl, br)) in
                row[1..=rw].iter_mut().zip(&below[1..=rw]).zip(below[..rw].iter().zip(&below[2..]))
            {
                *r = (*r).min(b + 3).min(bl + 4).min(br + 4);
            }
            let mut right = 0u32;
            for r in row[1..=rw].iter_mut().rev() {
                if *r != 0 {
                    right = (*r).min(right + 3);
                    *r = right;
                } else {
                    right = 0;
                }
            }
            // the palm candidate, in the order of a single right-to-left pass; a mask pixel without a
            // depth (a dropout the fill or the majority filter joined) takes the nearest measured one
            // to its right in the row (a palm full of dropouts must not lose to the arm)
            let mut measured = 0u16;
            let mask_row = &self.mask[(rect.y0 + y - 1) * image_width + rect.x0..][..rw];
            for x in (1..=rw).rev() {
                let v = row[x];
                if v == 0 || mask_row[x - 1] == 0 {
                    continue;
                }
                if depth_row[x - 1] != 0 {
                    measured = depth_row[x - 1];
                }
                let mm = u64::from(v) * u64::from(measured.max(1));
                let (bx, by) = (x - 1, y - 1);
                if mm > best_mm
                    && targets.iter().all(|(ex, ey)| far_from(bx as f64 - ex, by as f64 - ey, 2.0 * v as f64 / 3.0))
                {
                    best_mm = mm;
                    best = (v, by * rw + bx);
                }
            }
        }
        let w = rw;
        let radius = best.0 as f64 / 3.0;
        let (cx, cy) = ((best.1 % w + rect.x0) as f64, (best.1 / w + rect.y0) as f64);
        // toward the border's mean, or the nearest arm's crossing
        let own = self
            .crossings
            .iter()
            .enumerate()
            .map(|(i, c)| {
                let (x, y) = c.mean();
                (i, (x - cx).hypot(y - cy))
            })
            .min_by(|a, b| a.1.total_cmp(&b.1))
            .map(|(i, _)| i);
        let (tx, ty) = match own {
            Some(i) => self.crossings[i].mean(),
            None => (bx / nb as f64, by / nb as f64),
        };
        let (ax, ay) = (tx - cx, ty - cy);
        let len = ax.hypot(ay);
        if len < 1e-9 || radius < 1.0 {
            return Cut::Ran; // `labels` was used for the distance transform
        }
        let (ax, ay) = (ax / len, ay / len);
        let limit = self.params.wrist_of_palm_radius * radius;
        if others {
            // the other arms first, each cut at the same distance toward its own crossing where its
            // depth runs on from the border without a step; then the palm again without them
            let mut any = false;
            for i in 0..self.crossings.len() {
                if Some(i) == own {
                    continue;
                }
                let c = self.crossings[i];
                let (x, y) = c.mean();
                let (ox, oy) = (x - cx, y - cy);
                let len = ox.hypot(oy);
                if len < 1e-9 {
                    continue;
                }
                let cut = WristCut { center: (cx, cy), axis: (ox / len, oy / len), limit };
                let step = self.params.arm_step_mm;
                if remove_arm(&mut self.mask, depth, image_width, h, &c, &cut, step, rect, &mut self.arms) {
                    self.arm_cuts.push(cut);
                    any = true;
                }
            }
            if any {
                return Cut::ArmsRemoved;
            }
        }
        let mut removed = false;
        for y in rect.y0..=rect.y1 {
            let row = &mut self.mask[y * image_width + rect.x0..=y * image_width + rect.x1];
            // beyond the line: (x − cx)·ax + (y − cy)·ay > limit, a run at one end of the row (or all
            // or none of it when the line runs along the row); the test itself decides its ends
            let beyond = |k: usize| ((rect.x0 + k) as f64 - cx) * ax + (y as f64 - cy) * ay > limit;
            let n = row.len();
            if ax.abs() < 1e-12 {
                if beyond(0) {
                    removed |= row.iter().any(|&m| m != 0);
                    row.fill(0);
                }
                continue;
            }
            // the first k where the test turns, from the line's crossing, nudged to where the test
            // itself agrees (rounding)
            let cross = (cx + (limit - (y as f64 - cy) * ay) / ax - rect.x0 as f64).floor();
            let mut k = cross.clamp(0.0, n as f64) as usize;
            if ax > 0.0 {
                // beyond for x past the crossing
                while k > 0 && beyond(k - 1) {
                    k -= 1;
                }
                while k < n && !beyond(k) {
                    k += 1;
                }
                removed |= row[k..].iter().any(|&m| m != 0);
                row[k..].fill(0);
            } else {
                // beyond for x before the crossing
                while k < n && beyond(k) {
                    k += 1;
                }
                while k > 0 && !beyond(k - 1) {
                    k -= 1;
                }
                removed |= row[..k].iter().any(|&m| m != 0);
                row[..k].fill(0);
            }
        }
        if removed {
            self.wrist = Some(WristCut { center: (cx, cy), axis: (ax, ay), limit });
        }
        Cut::Ran
    }

    /// Keeps the largest 8-connected component of the mask (the first in row-major order among equals);
    /// returns its area and where its pixels (row-major) start in `labels`. Labels runs, not pixels:
    /// each row's runs of mask pixels, joined by union–find to the runs of the row above that touch
    /// them (overlapping or diagonal), so the work is proportional to the runs after one slice search
    /// per row.
    /// Also returns the component's box.
    fn keep_largest_component(&mut self, w: usize, rect: Rect) -> (usize, usize, Rect) {
        self.labels.clear();
        self.runs.clear();
        if rect.is_empty() {
            return (0, 0, Rect::EMPTY);
        }
        // runs (row, first x, last x), row by row; `row_starts[k]`: the first run of row rect.y0 + k
        self.row_starts.clear();
        for y in rect.y0..=rect.y1 {
            self.row_starts.push(self.runs.len() as u32);
            let row = &self.mask[y * w..(y + 1) * w];
            let mut x = rect.x0;
            while x <= rect.x1 {
                let Some(k) = first_set(&row[x..=rect.x1]) else { break };
                let start = x + k;
                let len = first_clear(&row[start..=rect.x1]).unwrap_or(rect.x1 + 1 - start);
                self.runs.push(Run { y: y as u32, x0: start as u32, x1: (start + len - 1) as u32 });
                x = start + len + 1;
            }
        }
        self.row_starts.push(self.runs.len() as u32);
        // union–find over the runs; a root is the component's first run in row-major order
        self.parent.clear();
        self.parent.extend(0..self.runs.len() as u32);
        fn root(parent: &mut [u32], mut i: u32) -> u32 {
            while parent[i as usize] != i {
                let p = parent[i as usize];
                parent[i as usize] = parent[p as usize]; // path halving
                i = p;
            }
            i
        }
        for k in 1..self.row_starts.len() - 1 {
            let (above, here) = (
                self.row_starts[k - 1] as usize..self.row_starts[k] as usize,
                self.row_starts[k] as usize..self.row_starts[k + 1] as usize,
            );
            let mut a = above.start;
            for b in here {
                let run = self.runs[b];
                // runs above that end before this one's left diagonal cannot touch it or later ones
                while a < above.end && self.runs[a].x1 + 1 < run.x0 {
                    a += 1;
                }
                let mut j = a;
                while j < above.end && self.runs[j].x0 <= run.x1 + 1 {
                    let (ra, rb) = (root(&mut self.parent, j as u32), root(&mut self.parent, b as u32));
                    if ra != rb {
                        // the earlier run becomes the root
                        let (lo, hi) = (ra.min(rb), ra.max(rb));
                        self.parent[hi as usize] = lo;
                    }
                    j += 1;
                }
            }
        }
        // sizes per root; the largest, the first among equals
        self.sizes.clear();
        self.sizes.resize(self.runs.len(), 0);
        for i in 0..self.runs.len() {
            let r = root(&mut self.parent, i as u32);
            self.sizes[r as usize] += (self.runs[i].x1 - self.runs[i].x0 + 1) as usize;
        }
        let mut best = (0usize, u32::MAX);
        for (i, &size) in self.sizes.iter().enumerate() {
            if size > best.0 {
                best = (size, i as u32);
            }
        }
        for y in rect.y0..=rect.y1 {
            self.mask[y * w + rect.x0..=y * w + rect.x1].fill(0);
        }
        if best.0 == 0 {
            return (0, 0, Rect::EMPTY);
        }
        let mut component = Rect::EMPTY;
        for i in 0..self.runs.len() {
            if root(&mut self.parent, i as u32) == best.1 {
                let Run { y, x0, x1 } = self.runs[i];
                let row = y as usize * w;
                self.mask[row + x0 as usize..=row + x1 as usize].fill(1);
                self.labels.extend(row as u32 + x0..=row as u32 + x1);
                component.include(x0 as usize, y as usize);
                component.include(x1 as usize, y as usize);
            }
        }
        (best.0, 0, component)
    }
}

/// `hypot(dx, dy) > r`, decided from the squares where they are clear by far more than their
/// rounding, so that `hypot` (slow) is called only at a near tie and the answer is always its own.
/// What [`Segmenter::cut_forearm`] did.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Cut {
    /// Nothing (no arm enters the image): `labels` still holds the component.
    NotRun,
    /// It ran (`labels` was its scratch).
    Ran,
    /// It removed other arms entering the image and left the hand's own to cut.
    ArmsRemoved,
}

/// A run of mask pixels along the image's border (perimeter positions, see [`perimeter_pixel`]).
#[derive(Debug, Clone, Copy)]
struct Crossing {
    /// First and last position, inclusive (`first > last` when the run wraps past position 0).
    first: usize,
    last: usize,
    pixels: usize,
    sum: (f64, f64),
    /// measured depths: their sum and count
    depth_sum: f64,
    measured: usize,
}

impl Crossing {
    fn mean(&self) -> (f64, f64) {
        (self.sum.0 / self.pixels as f64, self.sum.1 / self.pixels as f64)
    }

    /// The width across the arm (mm at its mean measured depth; 0 with none measured).
    fn width_mm(&self, focal: f64) -> f64 {
        if self.measured == 0 || focal <= 0.0 {
            return 0.0;
        }
        self.pixels as f64 * (self.depth_sum / self.measured as f64) / focal
    }
}

/// Position `p` of the image border, clockwise from the top-left corner: the top row left to right,
/// the right column down, the bottom row right to left, the left column up (`2w + 2h − 4` positions;
/// `w, h ≥ 2`).
fn perimeter_pixel(p: usize, w: usize, h: usize) -> (usize, usize) {
    if p < w {
        (p, 0)
    } else if p < w + h - 1 {
        (w - 1, p - w + 1)
    } else if p < 2 * w + h - 2 {
        (2 * w + h - 3 - p, h - 1)
    } else {
        (0, 2 * w + 2 * h - 4 - p)
    }
}

/// The runs of mask pixels along the image's border, in perimeter order (a run through the top-left
/// corner is one).
fn border_crossings(mask: &[u8], depth: &[u16], w: usize, h: usize, out: &mut Vec<Crossing>) {
    out.clear();
    if w < 2 || h < 2 {
        return;
    }
    let n = 2 * w + 2 * h - 4;
    let mut open: Option<Crossing> = None;
    for p in 0..n {
        let (x, y) = perimeter_pixel(p, w, h);
        let i = y * w + x;
        if mask[i] == 0 {
            if let Some(c) = open.take() {
                out.push(c);
            }
            continue;
        }
        let c =
            open.get_or_insert(Crossing { first: p, last: p, pixels: 0, sum: (0.0, 0.0), depth_sum: 0.0, measured: 0 });
        c.last = p;
        c.pixels += 1;
        c.sum.0 += x as f64;
        c.sum.1 += y as f64;
        if depth[i] != 0 {
            c.depth_sum += f64::from(depth[i]);
            c.measured += 1;
        }
    }
    if let Some(c) = open.take() {
        // through the corner: the run that ends the perimeter goes on into the one that starts it
        match out.first_mut() {
            Some(f) if f.first == 0 && c.last == n - 1 && c.first != 0 => {
                f.first = c.first;
                f.pixels += c.pixels;
                f.sum.0 += c.sum.0;
                f.sum.1 += c.sum.1;
                f.depth_sum += c.depth_sum;
                f.measured += c.measured;
            }
            _ => out.push(c),
        }
    }
}

/// The 8-neighbours of pixel `i` that lie in a `w`×`h` image, as indices (the first `n` of the array).
/// A pixel off the image's edge, the usual case, takes its eight without a test.
#[inline]
fn neighbours_in(i: usize, w: usize, h: usize) -> ([usize; 8], usize) {
    let (x, y) = (i % w, i / w);
    if x > 0 && y > 0 && x + 1 < w && y + 1 < h {
        return ([i + 1, i + w + 1, i + w, i + w - 1, i - 1, i - w - 1, i - w, i - w + 1], 8);
    }
    let mut out = [0; 8];
    let mut n = 0;
    for (dx, dy) in NEIGHBOURS_8 {
        let (qx, qy) = (x as i64 + dx, y as i64 + dy);
        if qx >= 0 && qy >= 0 && qx < w as i64 && qy < h as i64 {
            out[n] = qy as usize * w + qx as usize;
            n += 1;
        }
    }
    (out, n)
}

/// Removes from `mask` the pixels beyond `cut` that a fill from `crossing`'s border pixels reaches
/// through pixels beyond it, stepping between 8-neighbours whose depths differ by at most `step_mm`
/// (a pixel without a depth passes on the depth it was reached with). Returns whether any went.
#[allow(clippy::too_many_arguments)]
fn remove_arm(
    mask: &mut [u8],
    depth: &[u16],
    w: usize,
    h: usize,
    crossing: &Crossing,
    cut: &WristCut,
    step_mm: u16,
    rect: Rect,
    scratch: &mut ArmScratch,
) -> bool {
    let ArmScratch { stack, reached: removed, offsets, gone } = scratch;
    const REACHED: u8 = 2;
    let beyond = |x: usize, y: usize| cut.distance((x as u32, y as u32)) < 0.0;
    let n = 2 * w + 2 * h - 4;
    stack.clear();
    let mut p = crossing.first;
    loop {
        let (x, y) = perimeter_pixel(p, w, h);
        let i = y * w + x;
        if mask[i] == 1 && beyond(x, y) {
            mask[i] = REACHED;
            stack.push((i as u32, depth[i]));
        }
        if p == crossing.last {
            break;
        }
        p = (p + 1) % n;
    }
    removed.clear();
    while let Some((i, carried)) = stack.pop() {
        removed.push(i);
        let (near, n) = neighbours_in(i as usize, w, h);
        for &q in &near[..n] {
            let (qx, qy) = (q % w, q / w);
            if mask[q] != 1 || !beyond(qx, qy) {
                continue;
            }
            let d = depth[q];
            if d == 0 {
                mask[q] = REACHED;
                stack.push((q as u32, carried));
            } else if carried == 0 || d.abs_diff(carried) <= step_mm {
                mask[q] = REACHED;
                stack.push((q as u32, d));
            }
        }
    }
    if removed.is_empty() {
        return false;
    }
    // what the fill reached off the arm's band stays (a finger resting on the arm joins it without
    // a step): the band runs from the crossing along the reached pixels' principal axis, across
    // their offsets from it but the outer hundredth on each side, and 8 pixels more
    let m = removed.len() as f64;
    let (mut sx, mut sy) = (0.0, 0.0);
    for &i in removed.iter() {
        sx += (i as usize % w) as f64;
        sy += (i as usize / w) as f64;
    }
    let (mx, my) = (sx / m.max(1.0), sy / m.max(1.0));
    let (mut cxx, mut cxy, mut cyy) = (0.0, 0.0, 0.0);
    for &i in removed.iter() {
        let (dx, dy) = ((i as usize % w) as f64 - mx, (i as usize / w) as f64 - my);
        cxx += dx * dx;
        cxy += dx * dy;
        cyy += dy * dy;
    }
    // the principal axis of the 2×2 covariance
    let angle = 0.5 * (2.0 * cxy).atan2(cxx - cyy);
    let (ux, uy) = (angle.cos(), angle.sin());
    let (ox, oy) = crossing.mean();
    let offset = |x: usize, y: usize| (x as f64 - ox) * uy - (y as f64 - oy) * ux;
    offsets.clear();
    offsets.extend(removed.iter().map(|&i| offset(i as usize % w, i as usize / w)));
    let k = offsets.len() / 100;
    let lo = *offsets.select_nth_unstable_by(k, f64::total_cmp).1 - 8.0;
    let top = offsets.len() - 1 - k;
    let hi = *offsets.select_nth_unstable_by(top, f64::total_cmp).1 + 8.0;
    let in_band = |x: usize, y: usize| (lo..=hi).contains(&offset(x, y));
    removed.retain(|&i| {
        let keep = in_band(i as usize % w, i as usize / w);
        if !keep {
            mask[i as usize] = 1;
        }
        keep
    });
    // on this side of the cut, the band goes on where the depth fits the arm's surface as measured
    // beyond it — per pixel of offset across the band a depth, plus one slope along it (least
    // squares) —, within `step_mm`: the stretch of a crossing arm under the wrist, while the hand
    // over it, nearer the camera, stays
    let along = |x: usize, y: usize| (x as f64 - ox) * ux + (y as f64 - oy) * uy;
    let bins = (hi - lo).ceil().max(0.0) as usize + 1;
    let bin = |x: usize, y: usize| ((offset(x, y) - lo).max(0.0) as usize).min(bins - 1);
    // per bin: count, Σz, Σa, Σza, Σa²
    let mut sums = vec![[0.0f64; 5]; bins];
    for &i in removed.iter() {
        let (x, y) = (i as usize % w, i as usize / w);
        let z = f64::from(depth[i as usize]);
        if z == 0.0 {
            continue;
        }
        let a = along(x, y);
        let s = &mut sums[bin(x, y)];
        s[0] += 1.0;
        s[1] += z;
        s[2] += a;
        s[3] += z * a;
        s[4] += a * a;
    }
    let (mut num, mut den) = (0.0, 0.0);
    for s in &sums {
        if s[0] > 0.0 {
            num += s[3] - s[1] * s[2] / s[0];
            den += s[4] - s[2] * s[2] / s[0];
        }
    }
    let slope = if den > 1e-9 { num / den } else { 0.0 };
    let fits = |x: usize, y: usize, z: u16| {
        let s = &sums[bin(x, y)];
        if s[0] < 1.0 || !in_band(x, y) {
            return false;
        }
        z == 0 || (f64::from(z) - (s[1] - slope * s[2]) / s[0] - slope * along(x, y)).abs() <= f64::from(step_mm)
    };
    stack.clear();
    stack.extend(removed.iter().map(|&i| (i, 0)));
    while let Some((i, _)) = stack.pop() {
        let (near, n) = neighbours_in(i as usize, w, h);
        for &q in &near[..n] {
            if mask[q] == 1 && fits(q % w, q / w, depth[q]) {
                mask[q] = REACHED;
                stack.push((q as u32, 0));
                removed.push(q as u32);
            }
        }
    }
    let any = !removed.is_empty();
    for &i in removed.iter() {
        mask[i as usize] = 0;
    }
    gone.extend_from_slice(removed);
    // the arm's own outline, where the depth steps at its grazing sides, would stay as a line along
    // it: two peels of the band (a pixel with three or more of its neighbours in the image empty;
    // the image's edge does not peel: another arm's crossing stays for its own cut)
    let (x0, y0, x1, y1) = (rect.x0, rect.y0, rect.x1, rect.y1);
    for _ in 0..2 {
        removed.clear();
        for y in y0..=y1 {
            // the row's runs of mask pixels, found sixteen bytes at a time (the box can span the image)
            let row = &mask[y * w + x0..=y * w + x1];
            let mut k = 0;
            while let Some(start) = first_set(&row[k..]).map(|s| k + s) {
                let end = first_clear(&row[start..]).map_or(row.len(), |e| start + e);
                for x in x0 + start..x0 + end {
                    let i = y * w + x;
                    let (near, n) = neighbours_in(i, w, h);
                    let empty = near[..n].iter().filter(|&&q| mask[q] == 0).count();
                    if empty >= 3 && in_band(x, y) {
                        removed.push(i as u32);
                    }
                }
                k = end;
            }
        }
        for &i in removed.iter() {
            mask[i as usize] = 0;
        }
        gone.extend_from_slice(removed);
    }
    any
}

fn far_from(dx: f64, dy: f64, r: f64) -> bool {
    let (d2, r2) = (dx * dx + dy * dy, r * r);
    if d2 > r2 * (1.0 + 1e-9) {
        true
    } else if d2 < r2 * (1.0 - 1e-9) {
        false
    } else {
        dx.hypot(dy) > r
    }
}

/// A run of mask pixels in one row (inclusive).
#[derive(Debug, Clone, Copy)]
struct Run {
    y: u32,
    x0: u32,
    x1: u32,
}

/// The index of the first non-zero byte, sixteen at a time (a byte loop with an early exit does not
/// vectorise).
pub(crate) fn first_set(bytes: &[u8]) -> Option<usize> {
    let mut chunks = bytes.chunks_exact(16);
    let mut at = 0;
    for chunk in chunks.by_ref() {
        let v = u128::from_le_bytes(chunk.try_into().unwrap_or([0; 16]));
        if v != 0 {
            return Some(at + v.trailing_zeros() as usize / 8);
        }
        at += 16;
    }
    chunks.remainder().iter().position(|m| *m != 0).map(|k| at + k)
}

/// The index of the first zero byte, sixteen at a time: a zero byte is where subtracting one from
/// every byte borrows from a byte whose top bit was clear (the lowest such flag is exact; borrows
/// only add flags above it).
pub(crate) fn first_clear(bytes: &[u8]) -> Option<usize> {
    const ONES: u128 = u128::from_le_bytes([1; 16]);
    const HIGHS: u128 = u128::from_le_bytes([0x80; 16]);
    let mut chunks = bytes.chunks_exact(16);
    let mut at = 0;
    for chunk in chunks.by_ref() {
        let v = u128::from_le_bytes(chunk.try_into().unwrap_or([0; 16]));
        let zero = v.wrapping_sub(ONES) & !v & HIGHS;
        if zero != 0 {
            return Some(at + zero.trailing_zeros() as usize / 8);
        }
        at += 16;
    }
    chunks.remainder().iter().position(|m| *m == 0).map(|k| at + k)
}

/// The index of the last non-zero byte, sixteen at a time.
pub(crate) fn last_set(bytes: &[u8]) -> Option<usize> {
    let mut chunks = bytes.rchunks_exact(16);
    let mut end = bytes.len();
    for chunk in chunks.by_ref() {
        let v = u128::from_le_bytes(chunk.try_into().unwrap_or([0; 16]));
        if v != 0 {
            return Some(end - 1 - v.leading_zeros() as usize / 8);
        }
        end -= 16;
    }
    chunks.remainder().iter().rposition(|m| *m != 0)
}

/// Which end the depth intervals of one row share, so that its test reads one map instead of two.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum RowKind {
    /// every non-empty interval ends at the far limit (`low` marks an empty one `u16::MAX`)
    EndsAtFar,
    /// every non-empty interval starts at the near limit (`high` marks an empty one 0)
    StartsAtNear,
    /// both maps
    General,
}

/// The depths `z` (u16, mm) in `lo..=hi` with `z·slope − offset > margin`, as an inclusive interval
/// (`low > high` when none), evaluated with exactly that floating-point expression: the product
/// rounds monotonically in `z`, so the passing depths form one half-line, whose end is walked to from
/// `hint` (the neighbouring pixel's end: a step or two away) and checked against the expression
/// itself. A hint more than a few steps off is replaced by the quotient's estimate.
fn passing_depths(slope: f64, offset: f64, margin: f64, lo: u16, hi: u16, hint: u16) -> (u16, u16) {
    let passes = |z: u32| f64::from(z) * slope - offset > margin;
    let none = (1, 0);
    if lo > hi || slope.is_nan() {
        return none;
    }
    let (lo, hi) = (u32::from(lo), u32::from(hi));
    let quotient = |round: fn(f64) -> f64| {
        let x = round((offset + margin) / slope);
        if x.is_nan() { lo } else { x.clamp(f64::from(lo), f64::from(hi)) as u32 }
    };
    // walks from `z` to the boundary; `None` if that takes more than `budget` steps
    let walk = |mut z: u32, budget: u32| -> Option<u32> {
        let mut steps = 0;
        if slope > 0.0 {
            // passing from some z up: the smallest passing z in lo..=hi (hi + 1: none)
            while z > lo && passes(z - 1) {
                z -= 1;
                steps += 1;
                if steps > budget {
                    return None;
                }
            }
            while z <= hi && !passes(z) {
                z += 1;
                steps += 1;
                if steps > budget {
                    return None;
                }
            }
        } else {
            // passing up to some z: the largest passing z in lo..=hi (lo − 1, as u32::MAX for 0: none)
            while z < hi && passes(z + 1) {
                z += 1;
                steps += 1;
                if steps > budget {
                    return None;
                }
            }
            while z >= lo && !passes(z) {
                if z == 0 {
                    return Some(u32::MAX);
                }
                z -= 1;
                steps += 1;
                if steps > budget {
                    return None;
                }
            }
        }
        Some(z)
    };
    if slope > 0.0 {
        let hint = u32::from(hint).clamp(lo, hi);
        let z = walk(hint, 8).or_else(|| walk(quotient(f64::floor), u32::MAX)).unwrap_or(hi + 1);
        if z > hi { none } else { (z as u16, hi as u16) }
    } else if slope < 0.0 {
        let hint = u32::from(hint).clamp(lo, hi);
        let z = walk(hint, 8).or_else(|| walk(quotient(f64::ceil), u32::MAX)).unwrap_or(u32::MAX);
        if z == u32::MAX || z < lo { none } else { (lo as u16, z as u16) }
    } else if passes(lo) {
        (lo as u16, hi as u16)
    } else {
        none
    }
}

/// The unknown pixels (depth 0, not in the mask) that `mask` encloses inside its box `rect` — their
/// 4-connected groups touch neither a measured pixel outside the mask (8-neighbours) nor the box's
/// border — and the mask's area there. `flood` holds the box with a frame of one pixel around it
/// (row-major, `rect.width() + 2` wide) and marks them [`ENCLOSED`]; `stack` is scratch.
fn enclosed_unknown(
    mask: &[u8],
    depth: &[u16],
    w: usize,
    rect: Rect,
    flood: &mut Vec<u8>,
    stack: &mut Vec<u32>,
) -> (usize, usize) {
    if rect.is_empty() {
        return (0, 0);
    }
    let (bw, bh) = (rect.width(), rect.y1 + 1 - rect.y0);
    let pw = bw + 2;
    // the frame counts as open ground, as measured background does
    flood.clear();
    flood.resize(pw * (bh + 2), OPEN);
    let (mut area, mut unknown) = (0usize, 0usize);
    for y in 0..bh {
        let start = (rect.y0 + y) * w + rect.x0;
        let (m, d) = (&mask[start..start + bw], &depth[start..start + bw]);
        let out = &mut flood[(y + 1) * pw + 1..(y + 1) * pw + 1 + bw];
        // counted per row in u32 (vectorises)
        let (mut a, mut u) = (0u32, 0u32);
        for ((o, m), d) in out.iter_mut().zip(m).zip(d) {
            let is_mask = u8::from(*m != 0);
            let is_unknown = (1 - is_mask) & u8::from(*d == 0);
            // mask 0, unknown UNKNOWN, measured background OPEN
            *o = is_unknown * UNKNOWN + (1 - is_mask) * (1 - is_unknown) * OPEN;
            a += u32::from(is_mask);
            u += u32::from(is_unknown);
        }
        area += a as usize;
        unknown += u as usize;
    }
    if unknown == 0 {
        return (0, area);
    }
    let pw_i = pw as isize;
    let around: [isize; 8] = [1, -1, pw_i, -pw_i, pw_i + 1, pw_i - 1, -pw_i + 1, -pw_i - 1];
    let mut enclosed = 0;
    for start in pw..flood.len() - pw {
        if flood[start] != UNKNOWN {
            continue;
        }
        let mut open = false;
        flood[start] = FLOODED;
        stack.clear();
        stack.push(start as u32);
        let mut next = 0;
        // the group stays in `stack` (a queue read from `next`) to be marked afterwards
        while next < stack.len() {
            let k = stack[next] as usize;
            next += 1;
            for (j, off) in around.iter().enumerate() {
                let q = (k as isize + off) as usize;
                let v = flood[q];
                open |= v == OPEN;
                if v == UNKNOWN && j < 4 {
                    flood[q] = FLOODED;
                    stack.push(q as u32);
                }
            }
        }
        if !open {
            enclosed += stack.len();
            for &k in stack.iter() {
                flood[k as usize] = ENCLOSED;
            }
        }
    }
    (enclosed, area)
}

/// [`FillUnknown::WhenEnclosed`] tests a stream that has not filled for a while every this many
/// frames, and one that filled within this many frames every frame.
const ENCLOSURE_TEST_EVERY: usize = 8;
const ENCLOSURE_TEST_EVERY_FRAME_AFTER_FILL: usize = 30;

/// Marks of [`enclosed_unknown`]'s `flood` (0 is a mask pixel): not yet flooded, measured background
/// or the frame, enclosed, flooded.
const UNKNOWN: u8 = 1;
const OPEN: u8 = 2;
const ENCLOSED: u8 = 3;
const FLOODED: u8 = 4;

/// The 8 neighbours, clockwise in image coordinates (y down) starting east.
pub(crate) const NEIGHBOURS_8: [(i64, i64); 8] = [(1, 0), (1, 1), (0, 1), (-1, 1), (-1, 0), (-1, -1), (0, -1), (1, -1)];

/// Closing of `mask` by a (2r+1)² square inside the mask's bounding box grown by r, keeping only the
/// added pixels where `depth` is 0. Outside the image counts as mask for the erosion, so that a hand
/// or arm touching the border is not eaten there. Sliding-window counts: O(1) per pixel and pass.
fn fill_unknown(mask: &mut [u8], depth: &[u16], scratch: &mut Vec<u32>, w: usize, h: usize, r: usize) {
    let (mut x0, mut y0, mut x1, mut y1) = (usize::MAX, usize::MAX, 0, 0);
    for (y, row) in mask.chunks_exact(w.max(1)).take(h).enumerate() {
        if let (Some(first), Some(last)) = (first_set(row), last_set(row)) {
            (x0, y0, x1, y1) = (x0.min(first), y0.min(y), x1.max(last), y);
        }
    }
    if x0 == usize::MAX {
        return;
    }
    let (x0, y0, x1, y1) = (x0.saturating_sub(r), y0.saturating_sub(r), (x1 + r).min(w - 1), (y1 + r).min(h - 1));
    let (bw, bh) = (x1 - x0 + 1, y1 - y0 + 1);
    // which sides of the box are the image's border
    let border = [x0 == 0, x1 == w - 1, y0 == 0, y1 == h - 1];
    // box counts of a bw×bh image `src` into `dst`; beyond the box, 0, or with `image_border` 1 where
    // that is outside the image. Both passes run along rows (prefix sums across, running column sums
    // down), what lies beyond the box added as counts.
    let box_count = |src: &[u32], dst: &mut [u32], rows: &mut [u32], prefix: &mut Vec<u32>, image_border: bool| {
        let [left, right, top, bottom] = border.map(|b| u32::from(image_border && b));
        // across: rows[y][x] = the sum over x − r ..= x + r
        for (s, out) in src.chunks_exact(bw).zip(rows.chunks_exact_mut(bw)) {
            prefix.clear();
            prefix.push(0);
            let mut acc = 0;
            for v in s {
                acc += v;
                prefix.push(acc);
            }
            for (x, o) in out.iter_mut().enumerate() {
                let (a, b) = (x.saturating_sub(r), (x + r + 1).min(bw));
                let beyond = left * r.saturating_sub(x) as u32 + right * (x + r + 1).saturating_sub(bw) as u32;
                *o = prefix[b] - prefix[a] + beyond;
            }
        }
        // down: dst[y] = the sum of rows y − r ..= y + r, a whole row beyond the box counting `side`
        let side = 2 * r as u32 + 1;
        prefix.clear();
        prefix.resize(bw, 0);
        for row in rows.chunks_exact(bw).take(r + 1) {
            for (c, v) in prefix.iter_mut().zip(row) {
                *c += v;
            }
        }
        for y in 0..bh {
            let beyond = side * (top * r.saturating_sub(y) as u32 + bottom * (y + r + 1).saturating_sub(bh) as u32);
            for (d, c) in dst[y * bw..(y + 1) * bw].iter_mut().zip(prefix.iter()) {
                *d = c + beyond;
            }
            if y + r + 1 < bh {
                for (c, v) in prefix.iter_mut().zip(&rows[(y + r + 1) * bw..(y + r + 2) * bw]) {
                    *c += v;
                }
            }
            if y >= r {
                for (c, v) in prefix.iter_mut().zip(&rows[(y - r) * bw..(y - r + 1) * bw]) {
                    *c -= v;
                }
            }
        }
    };
    let n = bw * bh;
    scratch.clear();
    scratch.resize(3 * n, 0);
    let (src, rest) = scratch.split_at_mut(n);
    let (dst, rows) = rest.split_at_mut(n);
    for y in 0..bh {
        for x in 0..bw {
            src[y * bw + x] = u32::from(mask[(y0 + y) * w + x0 + x] != 0);
        }
    }
    // dilation (any mask pixel in the square), then erosion of the dilation (all of the square)
    let mut prefix = Vec::with_capacity(bw.max(bh) + 1);
    box_count(src, dst, rows, &mut prefix, false);
    for (s, d) in src.iter_mut().zip(dst.iter()) {
        *s = u32::from(*d > 0);
    }
    box_count(src, dst, rows, &mut prefix, true);
    let full = ((2 * r + 1) * (2 * r + 1)) as u32;
    // a pixel next to measured background is left alone: that is the dropout along a depth edge (the
    // outline's own), not a blob on the hand
    let beside_background = |x: usize, y: usize| {
        (y.saturating_sub(1)..(y + 2).min(h))
            .any(|v| (x.saturating_sub(1)..(x + 2).min(w)).any(|u| mask[v * w + u] == 0 && depth[v * w + u] != 0))
    };
    let mut fill = Vec::new();
    for y in 0..bh {
        for x in 0..bw {
            let i = (y0 + y) * w + x0 + x;
            if dst[y * bw + x] == full && mask[i] == 0 && depth[i] == 0 && !beside_background(x0 + x, y0 + y) {
                fill.push(i);
            }
        }
    }
    for i in fill {
        mask[i] = 1;
    }
}

/// Takes out of `mask` (inside its box `rect`) each pixel with a measured 4-neighbour whose depths all
/// differ from its own by more than `step_mm` ([`SegmentParams::flying_pixel_mm`]). The test reads
/// the depths only, so the mask is written in place; a neighbour beyond the image is unmeasured.
fn drop_flying_pixels(mask: &mut [u8], depth: &[u16], w: usize, h: usize, rect: Rect, step_mm: f64) {
    if w == 0 || h == 0 || rect.is_empty() {
        return;
    }
    // depths are whole millimetres: |a − b| ≤ step is |a − b| ≤ ⌊step⌋
    let step = step_mm.max(0.0).min(f64::from(u16::MAX)).floor() as u16;
    let (x0, x1, y1) = (rect.x0, rect.x1.min(w - 1), rect.y1.min(h - 1));
    for y in rect.y0..=y1 {
        let row = &depth[y * w..(y + 1) * w];
        // run by run of mask pixels, each run's start found 16 bytes at a time (most of the box is desk)
        let mut x = x0;
        while x <= x1 {
            let Some(skip) = first_set(&mask[y * w + x..=y * w + x1]) else { break };
            x += skip;
            while x <= x1 && mask[y * w + x] != 0 {
                let (i, z) = (y * w + x, row[x]);
                let near = |d: u16| d != 0 && d.abs_diff(z) <= step;
                // nearly every pixel has a near neighbour in its row: the column is read only when not
                let (left, right) = (x.checked_sub(1).map(|u| row[u]), row.get(x + 1).copied());
                if !(left.is_some_and(near) || right.is_some_and(near)) {
                    let up = y.checked_sub(1).map(|v| depth[v * w + x]);
                    let down = (y + 1 < h).then(|| depth[i + w]);
                    if !(up.is_some_and(near) || down.is_some_and(near))
                        && [left, right, up, down].into_iter().flatten().any(|d| d != 0)
                    {
                        mask[i] = 0;
                    }
                }
                x += 1;
            }
        }
    }
}

/// Yokoi's 8-connectivity number of pixel `x` of row `r1` (rows `r0` above and `r2` below; zeros
/// beyond the ends): the number of separate 8-connected parts of the mask in its 3×3 ring (0 for a
/// pixel inside the mask or alone).
fn connectivity_8(r0: &[u8], r1: &[u8], r2: &[u8], x: usize) -> u32 {
    let at = |r: &[u8], dx: i64| -> u32 {
        let i = x as i64 + dx;
        u32::from(i >= 0 && (i as usize) < r.len() && r[i as usize] != 0)
    };
    // the ring from east, clockwise in image coordinates (y down), as complements
    let ring =
        [at(r1, 1), at(r2, 1), at(r2, 0), at(r2, -1), at(r1, -1), at(r0, -1), at(r0, 0), at(r0, 1)].map(|v| 1 - v);
    (0..4).map(|k| 2 * k).map(|k| ring[k] - ring[k] * ring[(k + 1) % 8] * ring[(k + 2) % 8]).sum()
}

/// 3×3 majority filter of a 0/1 mask in place (`scratch` is reused): a pixel is set when at least 5 of
/// the 9 around it are. Column sums of three rows slide down the image; each row reads them 3 wide.
/// Only the box `rect` (the mask is empty outside it) is filtered: a pixel outside it sees at most 3
/// set pixels, so it stays unset.
/// Returns the box of what remains.
fn majority_3x3(
    mask: &mut [u8],
    depth: &[u16],
    keep_seams: bool,
    scratch: &mut Vec<u8>,
    image_width: usize,
    image_height: usize,
    rect: Rect,
) -> Rect {
    if image_width < 3 || image_height < 3 || rect.is_empty() {
        return rect;
    }
    // the box as its own image: beyond it, zeros
    let (x0, y0) = (rect.x0, rect.y0);
    let (w, h) = (rect.width(), rect.y1 + 1 - rect.y0);
    let at = |x: usize, y: usize| (y0 + y) * image_width + x0 + x;
    // scratch holds 3 rows of the original mask (a ring: the filter writes in place) and the column
    // sums with a zero on either side; all u8 (at most 9), so the passes vectorise
    scratch.clear();
    scratch.resize(4 * w + 2, 0);
    let mut out = Rect::EMPTY;
    let (ring, sums) = scratch.split_at_mut(3 * w);
    ring[w..2 * w].copy_from_slice(&mask[at(0, 0)..at(0, 0) + w]);
    for y in 0..h {
        // row r lives in ring slot (r + 1) % 3: rows y − 1 and y are there, row y + 1 (zeros past the
        // end) comes in now, read before this pass overwrites it
        let next = (y + 2) % 3;
        if y + 1 < h {
            ring[next * w..(next + 1) * w].copy_from_slice(&mask[at(0, y + 1)..at(0, y + 1) + w]);
        } else {
            ring[next * w..(next + 1) * w].fill(0);
        }
        let (r0, rest) = ring.split_at(w);
        let (r1, r2) = rest.split_at(w);
        for (((s, a), b), c) in sums[1..=w].iter_mut().zip(r0).zip(r1).zip(r2) {
            *s = a + b + c;
        }
        // the rows above, at and below y, in order (row r lives in slot (r + 1) % 3)
        let slots = [r0, r1, r2];
        let (above, here, below) = (slots[y % 3], slots[(y + 1) % 3], slots[(y + 2) % 3]);
        let depth_row = &depth[at(0, y)..at(0, y) + w];
        let row = &mut mask[at(0, y)..at(0, y) + w];
        // the vote alone first (no branch: this vectorises) ...
        for ((m, s), (s1, s2)) in row.iter_mut().zip(&sums[..w]).zip(sums[1..=w].iter().zip(&sums[2..])) {
            *m = u8::from(s + s1 + s2 >= 5);
        }
        // ... then, for the pixels it adds, the seams: a measured pixel outside the mask that would
        // join two separate parts of it around it stays out, the seam of background between two
        // fingers that touch in the image (dropouts, depth 0, are still filled: the sensor's own
        // gaps). Sixteen pixels at a time skip where the vote added none.
        if keep_seams {
            for (k, (chunk, was)) in row.chunks_mut(16).zip(here.chunks(16)).enumerate() {
                if chunk.iter().zip(was).fold(0u8, |a, (m, h)| a | (m & !h)) == 0 {
                    continue;
                }
                for (j, (m, h)) in chunk.iter_mut().zip(was).enumerate() {
                    let x = 16 * k + j;
                    if *m != 0 && *h == 0 && depth_row[x] != 0 && connectivity_8(above, here, below, x) >= 2 {
                        *m = 0;
                    }
                }
            }
        }
        if row.iter().fold(0, |a, m| a | m) != 0 {
            let first = first_set(row).unwrap_or(0);
            let last = last_set(row).unwrap_or(0);
            out.include(x0 + first, y0 + y);
            out.include(x0 + last, y0 + y);
        }
    }
    out
}

#[cfg(test)]
mod tests {
    use proptest::prelude::*;

    use super::*;

    /// The closing as it was first written (per-pixel window sums, columns walked down): the
    /// reference the row-wise passes must match.
    fn fill_unknown_reference(mask: &mut [u8], depth: &[u16], scratch: &mut Vec<u32>, w: usize, h: usize, r: usize) {
        let (mut x0, mut y0, mut x1, mut y1) = (usize::MAX, usize::MAX, 0, 0);
        for (i, m) in mask.iter().enumerate() {
            if *m != 0 {
                let (x, y) = (i % w, i / w);
                (x0, y0, x1, y1) = (x0.min(x), y0.min(y), x1.max(x), y1.max(y));
            }
        }
        if x0 == usize::MAX {
            return;
        }
        let (x0, y0, x1, y1) = (x0.saturating_sub(r), y0.saturating_sub(r), (x1 + r).min(w - 1), (y1 + r).min(h - 1));
        let (bw, bh) = (x1 - x0 + 1, y1 - y0 + 1);
        // which sides of the box are the image's border
        let border = [x0 == 0, x1 == w - 1, y0 == 0, y1 == h - 1];
        // box counts of a bw×bh image `src` into `dst`; beyond the box, 0, or with `image_border` 1 where
        // that is outside the image
        let box_count = |src: &[u32], dst: &mut [u32], rows: &mut [u32], image_border: bool| {
            let outside_x = |x: i64| u32::from(image_border && ((x < 0 && border[0]) || (x >= bw as i64 && border[1])));
            let outside_y = |y: i64| u32::from(image_border && ((y < 0 && border[2]) || (y >= bh as i64 && border[3])));
            let at = |x: i64, y: i64| -> u32 {
                if y < 0 || y >= bh as i64 {
                    outside_y(y)
                } else if x < 0 || x >= bw as i64 {
                    outside_x(x)
                } else {
                    src[y as usize * bw + x as usize]
                }
            };
            // horizontal sums per row, then vertical sums of those
            for y in 0..bh as i64 {
                let mut sum: u32 = (-(r as i64)..=r as i64).map(|dx| at(dx, y)).sum();
                for x in 0..bw as i64 {
                    rows[y as usize * bw + x as usize] = sum;
                    sum = sum + at(x + r as i64 + 1, y) - at(x - r as i64, y);
                }
            }
            let side = 2 * r as u32 + 1;
            let row_at = |x: usize, y: i64| -> u32 {
                if y < 0 || y >= bh as i64 { outside_y(y) * side } else { rows[y as usize * bw + x] }
            };
            for x in 0..bw {
                let mut sum: u32 = (-(r as i64)..=r as i64).map(|dy| row_at(x, dy)).sum();
                for y in 0..bh as i64 {
                    dst[y as usize * bw + x] = sum;
                    sum = sum + row_at(x, y + r as i64 + 1) - row_at(x, y - r as i64);
                }
            }
        };
        let n = bw * bh;
        scratch.clear();
        scratch.resize(3 * n, 0);
        let (src, rest) = scratch.split_at_mut(n);
        let (dst, rows) = rest.split_at_mut(n);
        for y in 0..bh {
            for x in 0..bw {
                src[y * bw + x] = u32::from(mask[(y0 + y) * w + x0 + x] != 0);
            }
        }
        // dilation (any mask pixel in the square), then erosion of the dilation (all of the square)
        box_count(src, dst, rows, false);
        for (s, d) in src.iter_mut().zip(dst.iter()) {
            *s = u32::from(*d > 0);
        }
        box_count(src, dst, rows, true);
        let full = ((2 * r + 1) * (2 * r + 1)) as u32;
        // a pixel next to measured background is left alone: that is the dropout along a depth edge (the
        // outline's own), not a blob on the hand
        let beside_background = |x: usize, y: usize| {
            (y.saturating_sub(1)..(y + 2).min(h))
                .any(|v| (x.saturating_sub(1)..(x + 2).min(w)).any(|u| mask[v * w + u] == 0 && depth[v * w + u] != 0))
        };
        let mut fill = Vec::new();
        for y in 0..bh {
            for x in 0..bw {
                let i = (y0 + y) * w + x0 + x;
                if dst[y * bw + x] == full && mask[i] == 0 && depth[i] == 0 && !beside_background(x0 + x, y0 + y) {
                    fill.push(i);
                }
            }
        }
        for i in fill {
            mask[i] = 1;
        }
    }

    proptest! {
        #[test]
        fn closing_by_rows_matches_the_reference(
            w in 1usize..40,
            h in 1usize..40,
            r in 0usize..6,
            seed in any::<u64>(),
            density in 0.0f64..1.0,
        ) {
            // random blobs of mask and of unknown depth, often touching the border
            let mut state = seed;
            let mut next = || {
                state = state.wrapping_mul(6364136223846793005).wrapping_add(1442695040888963407);
                (state >> 33) as f64 / (1u64 << 31) as f64
            };
            let mask: Vec<u8> = (0..w * h).map(|_| u8::from(next() < density)).collect();
            let depth: Vec<u16> = (0..w * h).map(|_| if next() < 0.5 { 0 } else { 500 }).collect();
            let (mut a, mut b) = (mask.clone(), mask);
            let mut scratch = Vec::new();
            fill_unknown(&mut a, &depth, &mut scratch, w, h, r);
            fill_unknown_reference(&mut b, &depth, &mut scratch, w, h, r);
            prop_assert_eq!(a, b);
        }
    }

    proptest! {
        #[test]
        fn first_and_last_set_bytes_as_a_plain_search(
            bytes in proptest::collection::vec(prop_oneof![3 => Just(0u8), 1 => Just(1u8), 1 => any::<u8>()], 0..100),
        ) {
            prop_assert_eq!(first_set(&bytes), bytes.iter().position(|m| *m != 0));
            prop_assert_eq!(last_set(&bytes), bytes.iter().rposition(|m| *m != 0));
            prop_assert_eq!(first_clear(&bytes), bytes.iter().position(|m| *m == 0));
        }
    }

    /// Yokoi's number says "two parts or more" exactly where a search over the ring finds them, for
    /// all 256 rings.
    #[test]
    fn connectivity_number_counts_the_parts_of_the_ring() {
        let ring = [(1i64, 0i64), (1, 1), (0, 1), (-1, 1), (-1, 0), (-1, -1), (0, -1), (1, -1)];
        for bits in 0u32..256 {
            let set = |k: usize| bits >> k & 1 == 1;
            // rows above, at and below the pixel (x = 1 of three)
            let mut rows = [[0u8; 3]; 3];
            for (k, (dx, dy)) in ring.iter().enumerate() {
                rows[(1 + dy) as usize][(1 + dx) as usize] = u8::from(set(k));
            }
            let mut part = [usize::MAX; 8];
            let mut parts = 0;
            for s in (0..8).filter(|k| set(*k)) {
                if part[s] != usize::MAX {
                    continue;
                }
                part[s] = parts;
                let mut stack = vec![s];
                while let Some(a) = stack.pop() {
                    for b in (0..8).filter(|k| set(*k)) {
                        let near = (ring[a].0 - ring[b].0).abs() <= 1 && (ring[a].1 - ring[b].1).abs() <= 1;
                        if part[b] == usize::MAX && near {
                            part[b] = parts;
                            stack.push(b);
                        }
                    }
                }
                parts += 1;
            }
            let n = connectivity_8(&rows[0], &rows[1], &rows[2], 1);
            assert_eq!(n >= 2, parts >= 2, "ring {bits:08b}: Yokoi {n}, parts {parts}");
        }
    }

    /// Two fingers touching in the image with a seam of measured background one pixel wide between
    /// them: the majority filter bridges it (6 of 9 set around each of its pixels) unless it keeps
    /// seams. (Where such a seam steps diagonally the fingers already touch as 8-connected pixels.)
    #[test]
    fn the_majority_filter_keeps_a_seam_between_touching_fingers() {
        let (w, h) = (12, 8);
        // columns 0–4 and 6–10 set, the seam at x = 5
        let seam_x = |_y: usize| 5;
        let mask: Vec<u8> = (0..w * h).map(|i| u8::from(i % w != seam_x(i / w) && (i % w) < 11)).collect();
        let depth = vec![500u16; w * h];
        let rect = Rect { x0: 0, y0: 0, x1: w - 1, y1: h - 1 };
        let mut scratch = Vec::new();
        for keep in [false, true] {
            let mut m = mask.clone();
            majority_3x3(&mut m, &depth, keep, &mut scratch, w, h, rect);
            let open = (1..h - 1).all(|y| m[y * w + seam_x(y)] == 0);
            assert_eq!(open, keep, "keep_seams {keep}: seam {}", if open { "open" } else { "bridged" });
        }
        // a dropout (depth 0) is the sensor's own gap: filled either way
        let mut m = mask.clone();
        majority_3x3(&mut m, &vec![0u16; w * h], true, &mut scratch, w, h, rect);
        assert!((1..h - 1).all(|y| m[y * w + seam_x(y)] == 1));
    }

    /// A flying pixel in that seam (a depth between the fingers' and the desk's, so it stands above the
    /// desk) bridges it through the majority filter unless it is dropped first; nothing of the
    /// fingers themselves is dropped.
    #[test]
    fn a_flying_pixel_in_a_seam_is_dropped_and_the_seam_stays_open() {
        let (w, h) = (12, 8);
        let seam = |i: usize| i % w == 5 || i % w == 11;
        let (fly_x, fly_y) = (5, 4);
        let depth: Vec<u16> = (0..w * h)
            .map(|i| {
                if (i % w, i / w) == (fly_x, fly_y) {
                    470
                } else if seam(i) {
                    540
                } else {
                    400
                }
            })
            .collect();
        // thresholded: fingers and the flying pixel stand above the desk
        let mask: Vec<u8> = (0..w * h).map(|i| u8::from(depth[i] < 535)).collect();
        let rect = Rect { x0: 0, y0: 0, x1: w - 1, y1: h - 1 };
        let mut scratch = Vec::new();
        for drop in [false, true] {
            let mut m = mask.clone();
            if drop {
                drop_flying_pixels(&mut m, &depth, w, h, rect, 20.0);
                let gone: Vec<usize> = (0..w * h).filter(|i| m[*i] != mask[*i]).collect();
                assert_eq!(gone, vec![fly_y * w + fly_x], "only the flying pixel goes");
            }
            majority_3x3(&mut m, &depth, true, &mut scratch, w, h, rect);
            let open = (1..h - 1).all(|y| m[y * w + 5] == 0);
            assert_eq!(open, drop, "dropped {drop}: seam {}", if open { "open" } else { "bridged" });
        }
    }

    proptest! {
        /// A smooth surface with noise well under the step keeps every pixel, dropouts or not.
        #[test]
        fn a_smooth_noisy_surface_loses_no_pixel(
            w in 2usize..40,
            h in 2usize..40,
            slope in -3.0f64..3.0,
            noise in proptest::collection::vec(-4i32..=4, 1..50),
            drop in proptest::collection::vec(proptest::bool::weighted(0.2), 1..31),
        ) {
            let depth: Vec<u16> = (0..w * h)
                .map(|i| {
                    if drop[i % drop.len()] {
                        0
                    } else {
                        (450.0 + slope * (i % w) as f64 + f64::from(noise[i % noise.len()])).round() as u16
                    }
                })
                .collect();
            // the thresholded mask: every measured pixel
            let measured: Vec<u8> = depth.iter().map(|d| u8::from(*d != 0)).collect();
            let mut mask = measured.clone();
            drop_flying_pixels(&mut mask, &depth, w, h, Rect { x0: 0, y0: 0, x1: w - 1, y1: h - 1 }, 20.0);
            prop_assert!(mask == measured);
        }
    }

    /// The passing depths by testing every u16.
    fn brute_force(slope: f64, offset: f64, margin: f64, lo: u16, hi: u16) -> (u16, u16) {
        let passing: Vec<u16> = (lo..=hi).filter(|&z| f64::from(z) * slope - offset > margin).collect();
        match (passing.first(), passing.last()) {
            (Some(&l), Some(&h)) => {
                assert_eq!(passing.len(), usize::from(h - l) + 1, "not one interval");
                (l, h)
            }
            _ => (1, 0),
        }
    }

    proptest! {
        #[test]
        fn passing_depths_match_every_depth_tested(
            slope in prop_oneof![-2.0f64..2.0, -1e-3f64..1e-3, Just(0.0), Just(1e-300), Just(-1e-300)],
            offset in prop_oneof![-2000.0f64..2000.0, Just(f64::NEG_INFINITY), Just(f64::INFINITY)],
            margin in 0.0f64..20.0,
            lo in 0u16..2000,
            span in 0u16..3000,
            hint in any::<u16>(),
        ) {
            let hi = lo.saturating_add(span);
            let want = brute_force(slope, offset, margin, lo, hi);
            let got = passing_depths(slope, offset, margin, lo, hi, hint);
            let empty = |(l, h): (u16, u16)| l > h;
            prop_assert!(got == want || (empty(got) && empty(want)), "got {got:?}, want {want:?}");
        }
    }

    #[test]
    fn passing_depths_of_a_desk_plane_row_by_row() {
        // a tilted desk 500 mm away seen by a VGA camera: every pixel of the map against brute force
        let camera = PinholeCamera::vga();
        let n = DVec3::new(0.0, -0.34, -0.94).normalize();
        let offset = n.dot(DVec3::new(0.0, 0.0, 500.0));
        let (a, b) = (n.x / camera.fx, n.y / camera.fy);
        let c = n.z - n.x * camera.cx / camera.fx - n.y * camera.cy / camera.fy;
        for v in (0..camera.height).step_by(7) {
            let mut hint = 0;
            for u in 0..camera.width {
                let slope = a * u as f64 + (b * v as f64 + c);
                let got = passing_depths(slope, offset, 5.0, 100, 1500, hint);
                hint = if got.0 > 100 { got.0 } else { got.1 };
                assert_eq!(got, brute_force(slope, offset, 5.0, 100, 1500), "pixel ({u}, {v})");
            }
        }
    }
}
