//! Visible silhouettes of the ellipsoids (eq. 7–8, 13): the outline points of each ellipsoid seen from
//! the camera, with those hidden by a nearer ellipsoid removed.
//!
//! Two projections:
//! - [`Projection::Orthographic`], the paper's pseudo-orthographic one: viewing rays parallel to the
//!   camera's z axis. Substituting `X = (u, v, z, 1)` in `XᵀQX = 0` gives a quadratic in z whose
//!   discriminant vanishes on the outline (eq. 8). On the unit sphere of `A = M C L` this is the great
//!   circle orthogonal to `A⁻¹ e_z`. Image pixels follow by weak perspective about the hand's depth
//!   `Z₀`: `u = f_x x / Z₀ + c_x` — exact only as the hand's depth extent shrinks against `Z₀`.
//! - [`Projection::Perspective`]: the exact pinhole outline. The viewing ray from the camera centre `O`
//!   is tangent where `OᵀQX = 0` (the polar plane of `O`); on the unit sphere, the circle `s·o = 1` with
//!   `o = A⁻¹ O`. Pixels by the pinhole model. At 500 mm the two outlines differ by up to a few pixels
//!   at the hand's edges (docs/MODELS.md), so the tracker uses this one.
//!
//! Every point carries its camera-frame position, its segment and its coordinates in that segment's
//! frame (eq. 13), so the tracker takes its Jacobian through `mlfm-kinematics`.

use glam::{DVec2, DVec3};
use mlfm_kinematics::Segment;

use crate::{PinholeCamera, PosedEllipsoids};

/// How outlines are computed and projected.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Projection {
    /// Exact pinhole outline (tangent rays through the camera centre).
    Perspective,
    /// The paper's pseudo-orthographic outline (rays along z), projected by weak perspective about the
    /// depth `z0_mm`.
    Orthographic {
        /// Depth of the weak-perspective plane (mm), usually the hand's mean depth.
        z0_mm: f64,
    },
}

/// One visible outline point.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SilhouettePoint {
    /// Camera-frame position (mm), on the ellipsoid's surface.
    pub position: DVec3,
    /// The segment it moves with.
    pub segment: Segment,
    /// Its coordinates in that segment's frame (eq. 13).
    pub local: DVec3,
    /// Index of its ellipsoid in [`PosedEllipsoids::items`].
    pub ellipsoid: usize,
    /// Its image position (pixels) under the chosen projection.
    pub pixel: DVec2,
}

/// Settings of [`visible_silhouette_into`].
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SilhouetteParams {
    /// Outline samples per ellipsoid (before removing hidden ones).
    pub samples_per_ellipsoid: usize,
    /// The projection.
    pub projection: Projection,
    /// Skip these segments' ellipsoids as outline sources (they still occlude), e.g. the carpal one whose
    /// outline is cut by the wrist.
    pub skip: &'static [Segment],
}

impl Default for SilhouetteParams {
    fn default() -> Self {
        SilhouetteParams { samples_per_ellipsoid: 32, projection: Projection::Perspective, skip: &[] }
    }
}

/// Two unit vectors orthogonal to `n` and to each other.
fn basis(n: DVec3) -> (DVec3, DVec3) {
    let a = n.any_orthonormal_vector();
    (a, n.cross(a).normalize())
}

/// The visible outline of the posed ellipsoids, written into `out` (cleared first; no allocation once
/// it has grown).
pub fn visible_silhouette_into(
    ellipsoids: &PosedEllipsoids,
    camera: &PinholeCamera,
    params: &SilhouetteParams,
    out: &mut Vec<SilhouettePoint>,
) {
    out.clear();
    let n = params.samples_per_ellipsoid.max(3);
    let items = &ellipsoids.items;
    // bounding spheres once per call: (centre, radius², nearest possible distance from the camera)
    let count = items.len().min(MAX_ELLIPSOIDS);
    let mut spheres = [(DVec3::ZERO, 0.0, 0.0); MAX_ELLIPSOIDS];
    let mut cones = [(DVec3::Z, 0.0, 1.0, 0.0); MAX_ELLIPSOIDS];
    for k in 0..count {
        let (c, r) = items[k].bounding_sphere();
        spheres[k] = (c, r * r, c.length() - r);
        let d = c.length();
        // direction to the centre, sine and cosine of the angular radius, farthest distance
        let sin = (r / d.max(1e-12)).min(1.0);
        cones[k] = (c / d.max(1e-12), sin, (1.0 - sin * sin).sqrt(), d + r);
    }
    for (i, e) in items.iter().enumerate() {
        if params.skip.contains(&e.spec.segment) {
            continue;
        }
        // the outline as a circle on the unit sphere: centre c, radius rho, plane basis (u1, u2)
        let (c, rho, normal) = match params.projection {
            Projection::Perspective => {
                let o = e.unit_from_camera.translation; // A⁻¹ applied to the camera centre (origin)
                let d2 = o.length_squared();
                if d2 <= 1.0 {
                    continue; // the camera is inside this ellipsoid: no outline
                }
                (o / d2, (1.0 - 1.0 / d2).sqrt(), o / d2.sqrt())
            }
            Projection::Orthographic { .. } => {
                let w = e.unit_from_camera.transform_vector3(DVec3::Z).normalize();
                (DVec3::ZERO, 1.0, w)
            }
        };
        let (u1, u2) = basis(normal);
        // the ellipsoids that can hide any part of this one: their bounding cones from the camera overlap
        // (perspective) and they reach nearer than this one's far side
        let mut occluders = [0usize; MAX_ELLIPSOIDS];
        let mut n_occluders = 0;
        for j in 0..count {
            if j == i {
                continue;
            }
            let can_hide = match params.projection {
                Projection::Perspective => {
                    // the angle between the axes at most the sum of the angular radii: its cosine at
                    // least cos(a_i + a_j) (any angle when that sum reaches π)
                    let (di, sin_i, cos_i, far_i) = cones[i.min(count - 1)];
                    let (dj, sin_j, cos_j, _) = cones[j];
                    let cos_sum = cos_i * cos_j - sin_i * sin_j;
                    let sum_below_pi = sin_i * cos_j + cos_i * sin_j > 0.0 || cos_sum > 0.0;
                    (!sum_below_pi || di.dot(dj) >= cos_sum - 1e-9) && spheres[j].2 < far_i
                }
                Projection::Orthographic { .. } => {
                    let (ci, ri2, _) = spheres[i.min(count - 1)];
                    let (cj, rj2, _) = spheres[j];
                    let lateral = (ci - cj).truncate().length();
                    lateral <= ri2.sqrt() + rj2.sqrt() + 1e-9
                }
            };
            if can_hide || i >= count {
                occluders[n_occluders] = j;
                n_occluders += 1;
            }
        }
        let occluders = &occluders[..n_occluders];
        // walk the circle by rotating (cos, sin) one step at a time: no trigonometry per sample
        let (step_s, step_c) = (std::f64::consts::TAU / n as f64).sin_cos();
        let (mut co, mut s) = (1.0f64, 0.0f64);
        for _ in 0..n {
            let unit = c + (u1 * co + u2 * s) * rho;
            (co, s) = (co * step_c - s * step_s, s * step_c + co * step_s);
            let position = e.camera_from_unit.transform_point3(unit);
            if hidden(items, &spheres[..count], occluders, position, params.projection) {
                continue;
            }
            let pixel = match params.projection {
                Projection::Perspective => camera.project(position),
                Projection::Orthographic { z0_mm } => {
                    DVec2::new(camera.fx * position.x / z0_mm + camera.cx, camera.fy * position.y / z0_mm + camera.cy)
                }
            };
            let local = e.spec.center + e.spec.radii * unit;
            out.push(SilhouettePoint { position, segment: e.spec.segment, local, ellipsoid: i, pixel });
        }
    }
}

/// At most this many ellipsoids take part in the occlusion test (the hand has 20).
const MAX_ELLIPSOIDS: usize = 64;

/// True when the line of sight to `p` meets one of the candidate `occluders` before `p`.
fn hidden(
    items: &[crate::PosedEllipsoid],
    spheres: &[(DVec3, f64, f64)],
    occluders: &[usize],
    p: DVec3,
    projection: Projection,
) -> bool {
    // ray from the camera side toward p: origin + t·dir, p at t = 1
    let (origin, dir) = match projection {
        Projection::Perspective => (DVec3::ZERO, p),
        Projection::Orthographic { .. } => (p - DVec3::Z * 1e4, DVec3::Z * 1e4),
    };
    let dir_len2 = dir.length_squared();
    let p_dist = p.length();
    occluders.iter().any(|&j| {
        if let Some(&(center, radius2, nearest)) = spheres.get(j) {
            // entirely behind p (perspective), or its bounding sphere misses the line of sight
            if matches!(projection, Projection::Perspective) && nearest > p_dist {
                return false;
            }
            let t = ((center - origin).dot(dir) / dir_len2).clamp(0.0, 1.0);
            if (origin + dir * t).distance_squared(center) > radius2 {
                return false;
            }
        }
        match projection {
            Projection::Perspective => items[j].ray_hit_from_camera(dir, 0.0, 1.0 - 1e-9).is_some(),
            Projection::Orthographic { .. } => items[j].ray_hit(origin, dir, 0.0, 1.0 - 1e-9).is_some(),
        }
    })
}
