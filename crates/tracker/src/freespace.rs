//! Free space: pixels where the depth map sees the typing surface (or background) and nothing above
//! it. A model that projects there contradicts the measurement — this is the model→data direction that
//! the data→model terms (samples, silhouettes) lack: they say where the hand is, not where it is not.
//!
//! Per frame, in a window around the hand, a free pixel is paired with its nearest occupied pixel
//! (anything standing above the plane, or without a measurement — unknown is not evidence of free
//! space), exactly in the Euclidean distance: the first pass of the separable transform of Felzenszwalb
//! and Huttenlocher (the nearest occupied pixel down each column) for the whole window, and the
//! second (the least over the columns along the row) only for the pixels asked about, outwards from
//! the pixel's column until no farther column can be nearer: the model's outline asks about a few
//! hundred pixels near the hand, where the whole row's lower envelope of parabolas cost more.

use glam::DVec2;
use mlfm_features::SurfacePlane;
use mlfm_kinematics::PinholeCamera;

/// No occupied pixel in a column.
const NO_ROW: i32 = -1;

/// The free-space map of one frame.
#[derive(Debug, Clone, Default)]
pub struct FreeSpace {
    x0: usize,
    y0: usize,
    w: usize,
    h: usize,
    /// Per window pixel, the row of the nearest occupied pixel in its column ([`NO_ROW`]: none; in
    /// no column once any column has one).
    column_nearest: Vec<i32>,
    valid: bool,
}

impl FreeSpace {
    /// Computes the map for a frame in the window `bbox` (x0, y0, x1, y1 inclusive, clipped to the
    /// image) grown by `margin` pixels. Without a plane there is no evidence of free space: the map is
    /// empty and [`FreeSpace::nearest_occupied`] says nothing.
    pub fn compute(
        &mut self,
        depth: &[u16],
        camera: &PinholeCamera,
        plane: Option<SurfacePlane>,
        above_plane_mm: f64,
        bbox: (usize, usize, usize, usize),
        margin: usize,
    ) {
        self.valid = false;
        let Some(plane) = plane else { return };
        if depth.len() != camera.width * camera.height || camera.width == 0 || camera.height == 0 {
            return;
        }
        let x0 = bbox.0.saturating_sub(margin);
        let y0 = bbox.1.saturating_sub(margin);
        let x1 = (bbox.2 + margin).min(camera.width - 1);
        let y1 = (bbox.3 + margin).min(camera.height - 1);
        if x1 < x0 || y1 < y0 {
            return;
        }
        let (w, h) = (x1 - x0 + 1, y1 - y0 + 1);
        *self = FreeSpace { x0, y0, w, h, column_nearest: std::mem::take(&mut self.column_nearest), valid: true };
        // occupancy per pixel: z = 0, or the point z·ray above the plane by more than the margin, i.e.
        // z·(n·ray) > offset + margin with n·ray = n_x·ray_x + n_y·ray_y + n_z split into a column and a
        // row term
        let column_terms: Vec<f64> =
            (0..w).map(|x| plane.normal.x * ((x0 + x) as f64 - camera.cx) / camera.fx).collect();
        let threshold = plane.offset + above_plane_mm;
        // pass 1, down the columns (row by row, all columns at once): per pixel the row of the nearest
        // occupied pixel in its column, from above, then from below
        let n = w * h;
        self.column_nearest.clear();
        self.column_nearest.resize(n, NO_ROW);
        let mut last = vec![NO_ROW; w];
        let mut any = false;
        for y in 0..h {
            let v = y0 + y;
            let row_term = plane.normal.y * (v as f64 - camera.cy) / camera.fy + plane.normal.z;
            let row = &depth[v * camera.width + x0..][..w];
            let out = &mut self.column_nearest[y * w..][..w];
            for (((z, o), l), c) in row.iter().zip(out.iter_mut()).zip(last.iter_mut()).zip(&column_terms) {
                let occupied = *z == 0 || f64::from(*z) * (c + row_term) > threshold;
                if occupied {
                    *l = y as i32;
                    any = true;
                }
                *o = *l;
            }
        }
        if !any {
            self.valid = false;
            return;
        }
        last.fill(NO_ROW);
        for y in (0..h).rev() {
            let yi = y as i32;
            let out = &mut self.column_nearest[y * w..][..w];
            for (o, l) in out.iter_mut().zip(last.iter_mut()) {
                if *o == yi {
                    *l = yi;
                } else if *l != NO_ROW && (*o == NO_ROW || *l - yi < yi - *o) {
                    // below is strictly nearer (ties keep the one above)
                    *o = *l;
                }
            }
        }
    }

    /// For an image point on free space, the nearest occupied pixel; `None` when the point is on
    /// occupied or unknown space (or the map is empty). Points outside the window are measured from
    /// the window's nearest border pixel.
    pub fn nearest_occupied(&self, p: DVec2) -> Option<DVec2> {
        if !self.valid || !p.is_finite() {
            return None;
        }
        let x = (round(p.x) - self.x0 as f64).clamp(0.0, (self.w - 1) as f64) as usize;
        let y = (round(p.y) - self.y0 as f64).clamp(0.0, (self.h - 1) as f64) as usize;
        // along the row, outwards from the point's column: each column's nearest occupied row is
        // known, and a column farther than the best distance so far cannot beat it; among equally
        // near pixels the one of the least column (as the lower envelope of Felzenszwalb and
        // Huttenlocher's transform takes it)
        let rows = &self.column_nearest[y * self.w..][..self.w];
        if rows[x] == y as i32 {
            return None;
        }
        let (xi, yi, w) = (x as i64, y as i64, self.w as i64);
        let mut best: Option<(i64, i64)> = None;
        let consider = |q: i64, best: &mut Option<(i64, i64)>| {
            let r = rows[q as usize];
            if r != NO_ROW {
                let d2 = (q - xi) * (q - xi) + (i64::from(r) - yi) * (i64::from(r) - yi);
                if best.is_none_or(|(b, bq)| d2 < b || (d2 == b && q < bq)) {
                    *best = Some((d2, q));
                }
            }
        };
        for d in 0..w {
            if best.is_some_and(|(b, _)| d * d > b) || (xi - d < 0 && xi + d >= w) {
                break;
            }
            if xi - d >= 0 {
                consider(xi - d, &mut best);
            }
            if d > 0 && xi + d < w {
                consider(xi + d, &mut best);
            }
        }
        let (_, q) = best?;
        Some(DVec2::new((self.x0 + q as usize) as f64, (self.y0 + rows[q as usize] as usize) as f64))
    }
}

/// `x.round()` (halves away from zero) for a finite `x`, without the library call `round` compiles to
/// on baseline x86-64: the same value for |x| < 2⁵², and beyond that a value past every image border
/// (which the callers clamp).
fn round(x: f64) -> f64 {
    let x = x.clamp(-1e15, 1e15);
    let t = x as i64 as f64;
    let frac = x - t;
    t + f64::from(u8::from(frac >= 0.5)) - f64::from(u8::from(frac <= -0.5))
}

#[cfg(test)]
mod tests {
    use glam::DVec3;

    use super::*;

    #[test]
    fn round_matches_the_library_round() {
        let mut values =
            vec![0.0, -0.0, 0.5, -0.5, 1.5, -1.5, 2.5, 0.49999999999999994, -0.49999999999999994, 1e14 + 0.5];
        values.extend((-2000..2000).map(|k| k as f64 * 0.25 + 0.001 * (k % 7) as f64));
        for x in values {
            assert_eq!(round(x), x.round(), "{x}");
        }
    }

    #[test]
    fn nearest_occupied_pixel_is_exact_on_a_block() {
        let camera = PinholeCamera::new(40, 30, 50.0, 50.0, 19.5, 14.5).unwrap_or_else(|e| panic!("{e}"));
        let mut depth = vec![600u16; 40 * 30];
        for y in 10..18 {
            for x in 15..25 {
                depth[y * 40 + x] = 550;
            }
        }
        let plane = SurfacePlane { normal: DVec3::NEG_Z, offset: -600.0, inlier_fraction: 1.0 };
        let mut fs = FreeSpace::default();
        fs.compute(&depth, &camera, Some(plane), 5.0, (15, 10, 24, 17), 10);
        assert_eq!(fs.nearest_occupied(DVec2::new(20.0, 12.0)), None);
        assert_eq!(fs.nearest_occupied(DVec2::new(30.0, 12.0)), Some(DVec2::new(24.0, 12.0)));
        assert_eq!(fs.nearest_occupied(DVec2::new(10.0, 5.0)), Some(DVec2::new(15.0, 10.0)));
        // brute force over the whole window
        for y in 0..30 {
            for x in 0..35 {
                if let Some(q) = fs.nearest_occupied(DVec2::new(x as f64, y as f64)) {
                    let d = q.distance(DVec2::new(x as f64, y as f64));
                    let best = (10..18)
                        .flat_map(|v| (15..25).map(move |u| (u as f64 - x as f64).hypot(v as f64 - y as f64)))
                        .fold(f64::INFINITY, f64::min);
                    assert!((d - best).abs() < 1e-9, "({x}, {y}): {d} vs {best}");
                }
            }
        }
        fs.compute(&depth, &camera, None, 5.0, (15, 10, 24, 17), 10);
        assert_eq!(fs.nearest_occupied(DVec2::new(30.0, 12.0)), None);
    }

    proptest::proptest! {
        /// On random scenes (scattered occupied pixels, unknown ones, a window that clips them), each
        /// free pixel's nearest occupied pixel is at the brute-force least distance.
        #[test]
        fn nearest_occupied_pixel_is_exact_on_random_scenes(
            cells in proptest::collection::vec(0u8..20, 48 * 36),
            window in (0usize..20, 0usize..15, 25usize..48, 18usize..36),
            margin in 0usize..6,
        ) {
            let (w, h) = (48, 36);
            let camera = PinholeCamera::new(w, h, 50.0, 50.0, 23.5, 17.5).unwrap_or_else(|e| panic!("{e}"));
            // 0: desk (free), 1: above it, 2: no measurement
            let depth: Vec<u16> = cells.iter().map(|c| match c { 0 => 0, 1 => 550, _ => 600 }).collect();
            let plane = SurfacePlane { normal: DVec3::NEG_Z, offset: -600.0, inlier_fraction: 1.0 };
            let mut fs = FreeSpace::default();
            fs.compute(&depth, &camera, Some(plane), 5.0, window, margin);
            let (x0, y0) = (window.0.saturating_sub(margin), window.1.saturating_sub(margin));
            let (x1, y1) = ((window.2 + margin).min(w - 1), (window.3 + margin).min(h - 1));
            let occupied: Vec<(usize, usize)> = (y0..=y1)
                .flat_map(|y| (x0..=x1).map(move |x| (x, y)))
                .filter(|(x, y)| depth[y * w + x] != 600)
                .collect();
            for y in y0..=y1 {
                for x in x0..=x1 {
                    let got = fs.nearest_occupied(DVec2::new(x as f64, y as f64));
                    if depth[y * w + x] != 600 || occupied.is_empty() {
                        proptest::prop_assert_eq!(got, None);
                        continue;
                    }
                    let best = occupied
                        .iter()
                        .map(|(u, v)| (*u as f64 - x as f64).hypot(*v as f64 - y as f64))
                        .fold(f64::INFINITY, f64::min);
                    let q = got.unwrap_or_else(|| panic!("({x}, {y}): no nearest"));
                    proptest::prop_assert!(depth[q.y as usize * w + q.x as usize] != 600);
                    let d = q.distance(DVec2::new(x as f64, y as f64));
                    proptest::prop_assert!((d - best).abs() < 1e-9, "({}, {}): {} vs {}", x, y, d, best);
                    // among equally near ones, the least column, then the least row
                    let first = occupied
                        .iter()
                        .min_by_key(|(u, v)| ((*u as i64 - x as i64).pow(2) + (*v as i64 - y as i64).pow(2), *u, *v))
                        .map(|(u, v)| DVec2::new(*u as f64, *v as f64));
                    proptest::prop_assert_eq!(Some(q), first, "({}, {})", x, y);
                }
            }
        }
    }
}
