//! Free space: pixels where the depth map sees the typing surface (or background) and nothing above
//! it. A model that projects there contradicts the measurement — this is the model→data direction that
//! the data→model terms (samples, silhouettes) lack: they say where the hand is, not where it is not.
//!
//! Per frame, in a window around the hand, every free pixel gets its nearest occupied pixel (anything
//! standing above the plane, or without a measurement — unknown is not evidence of free space) by a
//! two-pass propagation of nearest seeds over the 8-neighbourhood (Danielsson's 8SSEDT; exact up to
//! rare sub-pixel cases).

use glam::{DVec2, DVec3};
use mlfm_features::SurfacePlane;
use mlfm_kinematics::PinholeCamera;

const NONE: u32 = u32::MAX;

/// No seed yet: a coordinate so far away that any seed is nearer.
const FAR: i32 = 1 << 24;

/// The free-space map of one frame.
#[derive(Debug, Clone, Default)]
pub struct FreeSpace {
    x0: usize,
    y0: usize,
    w: usize,
    h: usize,
    /// Per window pixel: index (in the window) of its nearest occupied pixel, itself when occupied.
    nearest: Vec<u32>,
    /// Scratch of the propagation: per padded window pixel, the window coordinates of its nearest
    /// occupied pixel so far ([`FAR`] for none yet).
    seeds: Vec<[i32; 2]>,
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
        *self = FreeSpace {
            x0,
            y0,
            w,
            h,
            nearest: std::mem::take(&mut self.nearest),
            seeds: std::mem::take(&mut self.seeds),
            valid: true,
        };
        // the propagation runs on seed coordinates in a window padded by one pixel of "no seed" on
        // every side, so that no neighbour needs a bounds test and no distance a division
        let pw = w + 2;
        self.seeds.clear();
        self.seeds.resize(pw * (h + 2), [FAR, FAR]);
        let mut any = false;
        // the camera rays' x and y per column and per row (what `unproject` computes, hoisted)
        let column_rays: Vec<f64> = (0..w).map(|x| ((x0 + x) as f64 - camera.cx) / camera.fx).collect();
        for y in 0..h {
            let v = y0 + y;
            let ray_y = (v as f64 - camera.cy) / camera.fy;
            let row = &depth[v * camera.width + x0..][..w];
            let out = &mut self.seeds[(y + 1) * pw + 1..][..w];
            for (x, ((z, s), ray_x)) in row.iter().zip(out.iter_mut()).zip(&column_rays).enumerate() {
                let occupied = *z == 0 || plane.height(DVec3::new(*ray_x, ray_y, 1.0) * f64::from(*z)) > above_plane_mm;
                if occupied {
                    *s = [x as i32, y as i32];
                    any = true;
                }
            }
        }
        if !any {
            self.valid = false;
            return;
        }
        // squared distance from window pixel (x, y) to a seed (far for "no seed": never nearer)
        let d2 = |s: [i32; 2], x: i32, y: i32| {
            let (dx, dy) = (i64::from(s[0] - x), i64::from(s[1] - y));
            dx * dx + dy * dy
        };
        let seeds = &mut self.seeds;
        // one relaxation: take the neighbour's seed when strictly nearer (ties keep the current one)
        let relax = |seeds: &mut [[i32; 2]], i: usize, j: usize, x: i32, y: i32| {
            let cand = seeds[j];
            if cand[0] != FAR && (seeds[i][0] == FAR || d2(cand, x, y) < d2(seeds[i], x, y)) {
                seeds[i] = cand;
            }
        };
        for y in 0..h {
            let row = (y + 1) * pw;
            for x in 0..w {
                let i = row + x + 1;
                let (xi, yi) = (x as i32, y as i32);
                // left, up-left, up, up-right
                for j in [i - 1, i - pw - 1, i - pw, i - pw + 1] {
                    relax(seeds, i, j, xi, yi);
                }
            }
            for x in (0..w).rev() {
                let i = row + x + 1;
                relax(seeds, i, i + 1, x as i32, y as i32);
            }
        }
        for y in (0..h).rev() {
            let row = (y + 1) * pw;
            for x in (0..w).rev() {
                let i = row + x + 1;
                let (xi, yi) = (x as i32, y as i32);
                // right, down-right, down, down-left
                for j in [i + 1, i + pw + 1, i + pw, i + pw - 1] {
                    relax(seeds, i, j, xi, yi);
                }
            }
            for x in 0..w {
                let i = row + x + 1;
                relax(seeds, i, i - 1, x as i32, y as i32);
            }
        }
        self.nearest.clear();
        self.nearest.extend((0..h).flat_map(|y| {
            let seeds = &self.seeds[(y + 1) * pw + 1..][..w];
            seeds.iter().map(move |s| if s[0] == FAR { NONE } else { s[1] as u32 * w as u32 + s[0] as u32 })
        }));
    }

    /// For an image point on free space, the nearest occupied pixel; `None` when the point is on
    /// occupied or unknown space (or the map is empty). Points outside the window are measured from
    /// the window's nearest border pixel.
    pub fn nearest_occupied(&self, p: DVec2) -> Option<DVec2> {
        if !self.valid || !p.is_finite() {
            return None;
        }
        let x = (p.x.round() - self.x0 as f64).clamp(0.0, (self.w - 1) as f64) as usize;
        let y = (p.y.round() - self.y0 as f64).clamp(0.0, (self.h - 1) as f64) as usize;
        let i = y * self.w + x;
        let n = self.nearest[i];
        if n == NONE || n as usize == i {
            return None;
        }
        Some(DVec2::new((self.x0 + n as usize % self.w) as f64, (self.y0 + n as usize / self.w) as f64))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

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
}
