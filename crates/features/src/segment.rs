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
    /// Fill pixels without a measurement (depth 0) that a closing of the mask by a square of this
    /// half-size (mm at the desk's distance) would add: dropout blobs on the hand (a saturated or
    /// absorbing spot, a specular patch) no longer notch its outline or sever a finger, while measured
    /// background stays background. 0 (the default) turns it off: at the suite's heavier noise the
    /// fill also closes finger gaps that the sensor dropped (docs/FEATURES.md has the figures); for a
    /// sensor with blob dropouts on the skin, 8 mm.
    pub fill_unknown_mm: f64,
    /// Cut a forearm that enters from the image border at the wrist.
    pub cut_forearm: bool,
    /// The wrist line lies this many palm radii from the palm's centre toward the border.
    pub wrist_of_palm_radius: f64,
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
            fill_unknown_mm: 0.0,
            cut_forearm: true,
            wrist_of_palm_radius: 1.1,
            seed: 0x6d6c_666d,
        }
    }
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

/// A per-stream segmenter that keeps its buffers and its plane between frames.
#[derive(Debug, Clone)]
pub struct Segmenter {
    params: SegmentParams,
    plane: Option<SurfacePlane>,
    frames_since_fit: usize,
    rng: u64,
    mask: Vec<u8>,
    labels: Vec<u32>,
    stack: Vec<u32>,
    valid: Vec<u32>,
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
            stack: Vec::new(),
            valid: Vec::new(),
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
        self.mask.clear();
        self.mask.resize(w * h, 0);
        for (v, (row, out)) in depth.chunks_exact(w).zip(self.mask.chunks_exact_mut(w)).enumerate() {
            let row_term = b * v as f64 + c;
            for (u, (&d, m)) in row.iter().zip(out.iter_mut()).enumerate() {
                let in_range = d >= lo && d <= hi;
                let above = offset.is_none_or(|off| d as f64 * (a * u as f64 + row_term) - off > margin);
                *m = u8::from(in_range && above);
            }
        }
        if self.params.majority_filter {
            majority_3x3(&mut self.mask, &mut self.labels, w, h);
        }
        if self.params.fill_unknown_mm > 0.0 {
            // the desk's distance along the optical axis sets the pixels per mm
            let z0 = self.plane.map_or(500.0, |p| (p.offset / p.normal.z).abs()).clamp(100.0, 5000.0);
            let r = (self.params.fill_unknown_mm * camera.fx.min(camera.fy) / z0).round() as usize;
            if r > 0 {
                fill_unknown(&mut self.mask, depth, &mut self.labels, w, h, r.min(64));
            }
        }
        let (mut area, mut first) = self.keep_largest_component(w, h);
        if self.params.cut_forearm && area > 0 && self.cut_forearm(depth, w, h) {
            // the cut may leave crumbs of the arm: take the hand's component again
            (area, first) = self.keep_largest_component(w, h);
        }
        Ok(Segmentation { mask: &self.mask, area, pixels: &self.labels[first..first + area], plane: self.plane })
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
    /// maximum of the mask's chamfer distance transform (the largest inscribed disc, which is the palm's);
    /// the arm's axis runs from there to the mean of the mask's border pixels; pixels beyond the line
    /// across that axis at `wrist_of_palm_radius` palm radii are removed. Returns whether it ran (and so
    /// used `labels` as scratch: the component must be taken again).
    fn cut_forearm(&mut self, depth: &[u16], w: usize, h: usize) -> bool {
        let on_border = |i: usize| {
            let (x, y) = (i % w, i / w);
            x == 0 || y == 0 || x + 1 == w || y + 1 == h
        };
        let (mut bx, mut by, mut nb) = (0.0, 0.0, 0usize);
        for (i, m) in self.mask.iter().enumerate() {
            if *m != 0 && on_border(i) {
                bx += (i % w) as f64;
                by += (i / w) as f64;
                nb += 1;
            }
        }
        if nb == 0 {
            return false;
        }
        // chamfer (3-4) distance transform of the mask, two passes, in `labels` as u32
        self.labels.clear();
        self.labels.extend(self.mask.iter().map(|m| if *m != 0 { u32::MAX / 2 } else { 0 }));
        let d = &mut self.labels;
        for y in 0..h {
            for x in 0..w {
                let i = y * w + x;
                if d[i] == 0 {
                    continue;
                }
                let mut v = d[i];
                // outside the image counts as background
                if x == 0 || y == 0 || x + 1 == w {
                    v = v.min(3);
                }
                if x > 0 {
                    v = v.min(d[i - 1] + 3);
                }
                if y > 0 {
                    v = v.min(d[i - w] + 3);
                    if x > 0 {
                        v = v.min(d[i - w - 1] + 4);
                    }
                    if x + 1 < w {
                        v = v.min(d[i - w + 1] + 4);
                    }
                }
                d[i] = v;
            }
        }
        // the palm is the widest part in millimetres, not in pixels (a forearm nearer the camera, in a
        // tilted view, can be wider in the image: the distance times the depth compares in mm), and it
        // lies more than two of its radii from where the arm crosses the border (a foreshortened palm
        // can be as narrow as the arm)
        let mut best = (0u32, 0usize);
        let mut best_mm = 0.0f64;
        let (ex, ey) = (bx / nb as f64, by / nb as f64);
        for y in (0..h).rev() {
            for x in (0..w).rev() {
                let i = y * w + x;
                if d[i] == 0 {
                    continue;
                }
                let mut v = d[i];
                if x + 1 == w || y + 1 == h {
                    v = v.min(3);
                }
                if x + 1 < w {
                    v = v.min(d[i + 1] + 3);
                }
                if y + 1 < h {
                    v = v.min(d[i + w] + 3);
                    if x + 1 < w {
                        v = v.min(d[i + w + 1] + 4);
                    }
                    if x > 0 {
                        v = v.min(d[i + w - 1] + 4);
                    }
                }
                d[i] = v;
                let mm = v as f64 * depth[i].max(1) as f64;
                let from_border = (x as f64 - ex).hypot(y as f64 - ey);
                if mm > best_mm && from_border > 2.0 * v as f64 / 3.0 {
                    best_mm = mm;
                    best = (v, i);
                }
            }
        }
        let radius = best.0 as f64 / 3.0;
        let (cx, cy) = ((best.1 % w) as f64, (best.1 / w) as f64);
        let (ax, ay) = (bx / nb as f64 - cx, by / nb as f64 - cy);
        let len = ax.hypot(ay);
        if len < 1e-9 || radius < 1.0 {
            return true; // `labels` was used for the distance transform
        }
        let (ax, ay) = (ax / len, ay / len);
        let limit = self.params.wrist_of_palm_radius * radius;
        for (i, m) in self.mask.iter_mut().enumerate() {
            if *m != 0 && ((i % w) as f64 - cx) * ax + ((i / w) as f64 - cy) * ay > limit {
                *m = 0;
            }
        }
        true
    }

    /// Keeps the largest 8-connected component of the mask; returns its area and where its pixels start
    /// in `labels`. Visited pixels are
    /// marked in the mask itself (2), and each component's pixels listed once, so the work is
    /// proportional to the mask, not the image, after one pass over it.
    fn keep_largest_component(&mut self, w: usize, h: usize) -> (usize, usize) {
        self.labels.clear(); // the component pixels, component after component
        let mut best = (0usize, 0usize); // (size, start in labels)
        for start in 0..w * h {
            if self.mask[start] != 1 {
                continue;
            }
            let first = self.labels.len();
            self.stack.clear();
            self.stack.push(start as u32);
            self.mask[start] = 2;
            while let Some(i) = self.stack.pop() {
                self.labels.push(i);
                let (x, y) = ((i as usize % w) as i64, (i as usize / w) as i64);
                for (dx, dy) in NEIGHBOURS_8 {
                    let (nx, ny) = (x + dx, y + dy);
                    if nx < 0 || ny < 0 || nx >= w as i64 || ny >= h as i64 {
                        continue;
                    }
                    let n = ny as usize * w + nx as usize;
                    if self.mask[n] == 1 {
                        self.mask[n] = 2;
                        self.stack.push(n as u32);
                    }
                }
            }
            let size = self.labels.len() - first;
            if size > best.0 {
                best = (size, first);
            }
        }
        for m in self.mask.iter_mut() {
            *m = 0;
        }
        for &i in &self.labels[best.1..best.1 + best.0] {
            self.mask[i as usize] = 1;
        }
        best
    }
}

/// The 8 neighbours, clockwise in image coordinates (y down) starting east.
pub(crate) const NEIGHBOURS_8: [(i64, i64); 8] = [(1, 0), (1, 1), (0, 1), (-1, 1), (-1, 0), (-1, -1), (0, -1), (1, -1)];

/// 3×3 majority filter of a 0/1 mask in place (`scratch` is reused): a pixel is set when at least 5 of
/// the 9 around it are. Column sums of three rows slide down the image; each row reads them 3 wide.
/// Closing of `mask` by a (2r+1)² square inside the mask's bounding box grown by r, keeping only the
/// added pixels where `depth` is 0. Outside the image counts as mask for the erosion, so that a hand
/// or arm touching the border is not eaten there. Sliding-window counts: O(1) per pixel and pass.
fn fill_unknown(mask: &mut [u8], depth: &[u16], scratch: &mut Vec<u32>, w: usize, h: usize, r: usize) {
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

fn majority_3x3(mask: &mut [u8], scratch: &mut Vec<u32>, w: usize, h: usize) {
    if w < 3 || h < 3 {
        return;
    }
    // scratch holds 3 rows of the original mask (a ring: the filter writes in place) and column sums
    scratch.clear();
    scratch.resize(4 * w, 0);
    let (ring, sums) = scratch.split_at_mut(3 * w);
    for x in 0..w {
        ring[x] = 0;
        ring[w + x] = mask[x] as u32;
    }
    for y in 0..h {
        // row r lives in ring slot (r + 1) % 3: rows y − 1 and y are there, row y + 1 (zeros past the
        // end) comes in now, read before this pass overwrites it
        let next = (y + 2) % 3;
        for x in 0..w {
            ring[next * w + x] = if y + 1 < h { mask[(y + 1) * w + x] as u32 } else { 0 };
        }
        for x in 0..w {
            sums[x] = ring[x] + ring[w + x] + ring[2 * w + x];
        }
        let row = &mut mask[y * w..(y + 1) * w];
        for x in 0..w {
            let left = if x > 0 { sums[x - 1] } else { 0 };
            let right = if x + 1 < w { sums[x + 1] } else { 0 };
            row[x] = u8::from(left + sums[x] + right >= 5);
        }
    }
}
