//! Depth rendering by ray casting: the z-depth image of a posed hand (its skin mesh through parry3d's
//! BVH, or its ellipsoids analytically) plus planes (a desk), for any pinhole camera, with a per-pixel
//! label of what was hit.
//!
//! Labels: 0 = nothing; `1 + segment index` for the hand (the segment of the nearest ellipsoid, or for
//! the skin the dominant segment of the hit triangle's first vertex); [`PLANE_LABEL`]` + k` for plane k.

use glam::{DVec3, Vec3};
use parry3d::query::{Ray, RayCast};
use parry3d::shape::TriMesh;

use crate::{Error, PinholeCamera, PosedEllipsoids, SkinModel, SkinnedMesh};

/// Label of the first plane (planes k get `PLANE_LABEL + k`).
pub const PLANE_LABEL: u8 = 32;

/// A plane `n·x = d` (camera frame, mm; `n` unit).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Plane {
    /// Unit normal.
    pub normal: DVec3,
    /// Offset: points with `normal·x = offset` lie on the plane.
    pub offset: f64,
}

impl Plane {
    /// The plane through `point` with normal `normal` (normalised here).
    pub fn through(point: DVec3, normal: DVec3) -> Plane {
        let n = normal.normalize();
        Plane { normal: n, offset: n.dot(point) }
    }
}

/// What to render.
#[derive(Debug, Clone, Default)]
pub struct Scene {
    /// A skinned mesh as a parry3d trimesh, with each triangle's label.
    pub mesh: Option<(TriMesh, Vec<u8>)>,
    /// Analytic ellipsoids (labelled by their segments).
    pub ellipsoids: Option<PosedEllipsoids>,
    /// Planes.
    pub planes: Vec<Plane>,
}

impl Scene {
    /// A scene with the skinned hand.
    pub fn with_skin(mut self, model: &SkinModel, skinned: &SkinnedMesh) -> Result<Scene, Error> {
        let vertices: Vec<Vec3> = skinned.vertices.iter().map(|v| v.as_vec3()).collect();
        let labels = model
            .rest
            .triangles
            .iter()
            .map(|t| {
                let inf = &model.influences[t[0] as usize];
                1 + inf.segments[0].index() as u8
            })
            .collect();
        let mesh = TriMesh::new(vertices, model.rest.triangles.clone()).map_err(|e| Error::Mesh(format!("{e:?}")))?;
        self.mesh = Some((mesh, labels));
        Ok(self)
    }

    /// A scene with analytic ellipsoids.
    pub fn with_ellipsoids(mut self, ellipsoids: PosedEllipsoids) -> Scene {
        self.ellipsoids = Some(ellipsoids);
        self
    }

    /// A scene with one more plane.
    pub fn with_plane(mut self, plane: Plane) -> Scene {
        self.planes.push(plane);
        self
    }

    /// The nearest hit of the ray `origin + t·dir` (any origin, e.g. a projector's centre; `dir`
    /// need not be unit) with `t` in (0, `t_max`): its parameter, label (as in [`render`]) and unit
    /// surface normal facing the ray.
    pub fn cast(&self, origin: DVec3, dir: DVec3, t_max: f64) -> Option<Hit> {
        self.cast_within(None, origin, dir, t_max)
    }
}

/// Axis-aligned boxes around a [`Scene`]'s objects (camera frame, mm), to reject the rays that miss
/// them before the exact tests: [`Scene::bounds`], [`Scene::cast_bounded`]. Most rays of a capture
/// meet only the desk.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct SceneBounds {
    /// The mesh's box (padded for its f32 vertices).
    pub mesh: Option<(DVec3, DVec3)>,
    /// Each ellipsoid's box, in the order of [`Scene::ellipsoids`].
    pub ellipsoids: Vec<(DVec3, DVec3)>,
}

/// Whether the ray `origin + t·dir` meets the box `lo..hi` for some `t` in (0, `t_max`) (slab test;
/// a ray parallel to a slab meets it when its origin lies inside).
pub fn ray_meets_box(origin: DVec3, dir: DVec3, t_max: f64, (lo, hi): (DVec3, DVec3)) -> bool {
    let (mut t0, mut t1) = (0.0f64, t_max);
    for axis in 0..3 {
        let (o, d, l, h) = (origin[axis], dir[axis], lo[axis], hi[axis]);
        if d == 0.0 {
            if o < l || o > h {
                return false;
            }
            continue;
        }
        let (a, b) = ((l - o) / d, (h - o) / d);
        let (near, far) = if a < b { (a, b) } else { (b, a) };
        t0 = t0.max(near);
        t1 = t1.min(far);
        if t0 > t1 {
            return false;
        }
    }
    true
}

impl Scene {
    /// The boxes of the scene's mesh and ellipsoids (see [`Scene::cast_bounded`]).
    pub fn bounds(&self) -> SceneBounds {
        let mesh = self.mesh.as_ref().map(|(mesh, _)| {
            let aabb = mesh.local_aabb();
            let (lo, hi) = (aabb.mins.as_dvec3(), aabb.maxs.as_dvec3());
            // parry casts in f32: a margin well past its rounding at these distances
            let pad = DVec3::splat(1e-3 + 1e-5 * lo.abs().max(hi.abs()).max_element());
            (lo - pad, hi + pad)
        });
        let ellipsoids = self
            .ellipsoids
            .iter()
            .flat_map(|e| &e.items)
            .map(|e| {
                // the unit sphere mapped by A reaches |row i of A| along axis i from its centre
                let m = e.camera_from_unit.matrix3.transpose();
                let c = e.camera_from_unit.translation;
                let half = DVec3::new(m.x_axis.length(), m.y_axis.length(), m.z_axis.length());
                let pad = DVec3::splat(1e-6 * (1.0 + c.abs().max_element() + half.max_element()));
                (c - half - pad, c + half + pad)
            })
            .collect();
        SceneBounds { mesh, ellipsoids }
    }

    /// [`Scene::cast`], testing an object only when the ray meets its box in `bounds` (which must be
    /// this scene's [`Scene::bounds`]): the same hit, faster when most rays miss the objects.
    pub fn cast_bounded(&self, bounds: &SceneBounds, origin: DVec3, dir: DVec3, t_max: f64) -> Option<Hit> {
        self.cast_within(Some(bounds), origin, dir, t_max)
    }

    /// [`Scene::cast`], each object tested only when the ray meets its box in `bounds`, if given.
    fn cast_within(&self, bounds: Option<&SceneBounds>, origin: DVec3, dir: DVec3, t_max: f64) -> Option<Hit> {
        let mut best = self.cast_planes(origin, dir, t_max);
        let mut limit = best.map_or(t_max, |h| h.t);
        let meets = |b: Option<&(DVec3, DVec3)>, limit: f64| b.is_none_or(|b| ray_meets_box(origin, dir, limit, *b));
        if let Some(ellipsoids) = &self.ellipsoids {
            for (k, e) in ellipsoids.items.iter().enumerate() {
                if !meets(bounds.and_then(|b| b.ellipsoids.get(k)), limit) {
                    continue;
                }
                if let Some(hit) = ellipsoid_hit(e, origin, dir, limit) {
                    limit = hit.t;
                    best = Some(hit);
                }
            }
        }
        if let Some(mesh) = &self.mesh
            && meets(bounds.and_then(|b| b.mesh.as_ref()), limit)
            && let Some(hit) = mesh_hit(mesh, origin, dir, limit)
        {
            best = Some(hit);
        }
        best
    }
}

/// The hit of a ray with one ellipsoid before `limit`.
fn ellipsoid_hit(e: &crate::PosedEllipsoid, origin: DVec3, dir: DVec3, limit: f64) -> Option<Hit> {
    let t = e.ray_hit(origin, dir, 1e-9, limit)?;
    // the normal: the unit sphere's, mapped by the inverse transpose
    let s = e.unit_from_camera.transform_point3(origin + dir * t);
    let n = (e.unit_from_camera.matrix3.transpose() * s).normalize_or_zero();
    let n = if n.dot(dir) > 0.0 { -n } else { n };
    Some(Hit { t, label: 1 + e.spec.segment.index() as u8, normal: n })
}

/// The hit of a ray with the labelled mesh before `limit`.
fn mesh_hit((mesh, labels): &(TriMesh, Vec<u8>), origin: DVec3, dir: DVec3, limit: f64) -> Option<Hit> {
    let ray = Ray::new(origin.as_vec3(), dir.as_vec3());
    let max = if limit.is_finite() { limit as f32 } else { f32::MAX };
    let hit = mesh.cast_local_ray_and_get_normal(&ray, max, true)?;
    let t = hit.time_of_impact as f64;
    if t > 1e-6 && t < limit {
        let tri = hit.feature.unwrap_face() as usize;
        let n = hit.normal.as_dvec3().normalize_or_zero();
        let n = if n.dot(dir) > 0.0 { -n } else { n };
        Some(Hit { t, label: labels.get(tri % labels.len().max(1)).copied().unwrap_or(1), normal: n })
    } else {
        None
    }
}

impl Scene {
    /// The nearest hit among the planes only (see [`Scene::cast`]).
    pub fn cast_planes(&self, origin: DVec3, dir: DVec3, t_max: f64) -> Option<Hit> {
        let mut best: Option<Hit> = None;
        let mut limit = t_max;
        for (k, plane) in self.planes.iter().enumerate() {
            let denom = plane.normal.dot(dir);
            if denom.abs() > 1e-12 {
                let t = (plane.offset - plane.normal.dot(origin)) / denom;
                if t > 1e-9 && t < limit {
                    limit = t;
                    let n = if denom > 0.0 { -plane.normal } else { plane.normal };
                    best = Some(Hit { t, label: PLANE_LABEL + k as u8, normal: n });
                }
            }
        }
        best
    }
}

/// A ray's hit in a [`Scene`].
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Hit {
    /// Ray parameter.
    pub t: f64,
    /// What was hit (labels as in [`render`]).
    pub label: u8,
    /// Unit surface normal, facing the ray's origin.
    pub normal: DVec3,
}

/// A depth image (mm, 0 = nothing hit) and its labels, row-major.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct DepthImage {
    /// Width in pixels.
    pub width: usize,
    /// Height in pixels.
    pub height: usize,
    /// z-depth per pixel (mm), 0 where nothing was hit.
    pub depth: Vec<f32>,
    /// Label per pixel.
    pub labels: Vec<u8>,
}

/// Renders `scene` through `camera` into `out` (resized as needed; no allocation when the size is
/// unchanged). With `parallel`, rows are spread over rayon's threads.
pub fn render_into(scene: &Scene, camera: &PinholeCamera, parallel: bool, out: &mut DepthImage) {
    let (w, h) = (camera.width, camera.height);
    out.width = w;
    out.height = h;
    out.depth.resize(w * h, 0.0);
    out.labels.resize(w * h, 0);
    // pixel rectangle that can see the hand: project its bounding box (if entirely in front)
    let hand_box = hand_pixel_box(scene, camera);
    let render_row = |row: usize, depth: &mut [f32], labels: &mut [u8]| {
        for col in 0..w {
            let dir = camera.ray(col as f64, row as f64);
            let in_box = hand_box.is_some_and(|(c0, c1, r0, r1)| col >= c0 && col <= c1 && row >= r0 && row <= r1);
            let hit = if in_box {
                scene.cast(DVec3::ZERO, dir, f64::INFINITY)
            } else {
                scene.cast_planes(DVec3::ZERO, dir, f64::INFINITY)
            };
            let (best, label) = hit.map_or((f64::INFINITY, 0), |h| (h.t, h.label));
            // dir has z = 1, so the ray parameter is the z-depth
            depth[col] = if best.is_finite() { best as f32 } else { 0.0 };
            labels[col] = if best.is_finite() { label } else { 0 };
        }
    };
    if parallel {
        use rayon::prelude::*;
        out.depth
            .par_chunks_mut(w)
            .zip(out.labels.par_chunks_mut(w))
            .enumerate()
            .for_each(|(row, (d, l))| render_row(row, d, l));
    } else {
        for (row, (d, l)) in out.depth.chunks_mut(w).zip(out.labels.chunks_mut(w)).enumerate() {
            render_row(row, d, l);
        }
    }
}

/// Renders `scene` through `camera`.
pub fn render(scene: &Scene, camera: &PinholeCamera, parallel: bool) -> DepthImage {
    let mut out = DepthImage::default();
    render_into(scene, camera, parallel, &mut out);
    out
}

/// Inclusive pixel rectangle (col0, col1, row0, row1) covering the hand, or the whole image when part of
/// the hand is behind the camera plane.
fn hand_pixel_box(scene: &Scene, camera: &PinholeCamera) -> Option<(usize, usize, usize, usize)> {
    let bounds = scene.bounds();
    let (lo, hi) = bounds
        .mesh
        .iter()
        .chain(&bounds.ellipsoids)
        .fold((DVec3::INFINITY, DVec3::NEG_INFINITY), |(lo, hi), (a, b)| (lo.min(*a), hi.max(*b)));
    if !lo.is_finite() {
        return None;
    }
    let full = Some((0, camera.width - 1, 0, camera.height - 1));
    if lo.z <= 1e-6 {
        return full;
    }
    let (mut u0, mut u1, mut v0, mut v1) = (f64::INFINITY, f64::NEG_INFINITY, f64::INFINITY, f64::NEG_INFINITY);
    for i in 0..8 {
        let p = DVec3::new(
            if i & 1 == 0 { lo.x } else { hi.x },
            if i & 2 == 0 { lo.y } else { hi.y },
            if i & 4 == 0 { lo.z } else { hi.z },
        );
        let px = camera.project(p);
        u0 = u0.min(px.x);
        u1 = u1.max(px.x);
        v0 = v0.min(px.y);
        v1 = v1.max(px.y);
    }
    let clamp = |v: f64, max: usize| v.clamp(0.0, max as f64) as usize;
    if u1 < 0.0 || v1 < 0.0 || u0 > (camera.width - 1) as f64 || v0 > (camera.height - 1) as f64 {
        return None;
    }
    Some((
        clamp(u0.floor() - 1.0, camera.width - 1),
        clamp(u1.ceil() + 1.0, camera.width - 1),
        clamp(v0.floor() - 1.0, camera.height - 1),
        clamp(v1.ceil() + 1.0, camera.height - 1),
    ))
}
