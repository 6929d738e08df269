//! The polygon level (eq. 6): a watertight skin mesh generated from the hand shape, linear-blend-skinning
//! weights over the segments, skinning for any pose, and the Jacobian of any skinned vertex.
//!
//! The mesh is built at the skin's rest pose ([`SkinModel::rest_pose`]: fingers straight and slightly
//! spread, so neighbours do not fuse) from the blended ellipsoid field (see `implicit`), with the cell size
//! chosen so the mesh has 1,000–4,000 vertices for any hand size. Weights come from the distances to the
//! ellipsoids: `w_i ∝ exp(−(d_i − d_min)/τ)` over the nearest ellipsoid's segment and its kinematic
//! neighbours (parent, children; the metacarpals among themselves), at most four, so a vertex near a joint
//! blends smoothly between the two bones and no vertex follows a neighbouring finger.

use glam::{DAffine3, DVec3};
use mlfm_kinematics::{DOF_COUNT, Dof, HandFrames, HandKinematics, HandPose, SEGMENT_COUNT, Segment, SegmentWrenches};

use crate::implicit::{HandField, PALM_GROUP, ellipsoid_distance, project_onto_surface, surface_nets};
use crate::{EllipsoidModel, Error, PosedEllipsoids, TriangleMesh};

/// At most this many segments influence a vertex.
pub const MAX_INFLUENCES: usize = 4;
/// Weight falloff τ as a fraction of hand breadth (8.4 mm at 84 mm): broad enough that linear blend
/// skinning folds no triangle at 90° of MCP and PIP flexion (a test checks it).
pub const WEIGHT_FALLOFF_OF_BREADTH: f64 = 0.10;
/// Blend radius of the smooth minimum along a finger, as a fraction of hand breadth (5 mm at 84 mm).
pub const JOINT_BLEND_OF_BREADTH: f64 = 0.06;
/// Blend radius in the palm and between palm and fingers, fraction of hand breadth (6 mm at 84 mm).
pub const PALM_BLEND_OF_BREADTH: f64 = 0.07;
/// Target vertex count of the generated mesh (accepted range 1,000–4,000).
pub const TARGET_VERTICES: usize = 2500;

/// The segments blending with one vertex and their weights (summing to 1; unused slots weigh 0).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Influences {
    /// Segments.
    pub segments: [Segment; MAX_INFLUENCES],
    /// Weights.
    pub weights: [f64; MAX_INFLUENCES],
    /// Number of used slots.
    pub count: usize,
}

/// The skinned polygon model of one hand shape.
#[derive(Debug, Clone)]
pub struct SkinModel {
    rest_pose: HandPose,
    /// `segment_from_camera` at the rest pose, per segment (`(T_i^rest)⁻¹`).
    rest_inverse: [DAffine3; SEGMENT_COUNT],
    /// The mesh at the rest pose.
    pub rest: TriangleMesh,
    /// Per-vertex influences.
    pub influences: Vec<Influences>,
}

/// A skinned pose: vertex positions and the per-segment blend transforms `T_i T_i^rest⁻¹`.
#[derive(Debug, Clone, Default)]
pub struct SkinnedMesh {
    /// Vertex positions (camera frame, mm).
    pub vertices: Vec<DVec3>,
    /// `T_i(θ) · T_i^rest⁻¹` per segment.
    pub transforms: Vec<DAffine3>,
}

/// The skin's rest pose: the rest of `mlfm-kinematics` with the fingers spread a little (so the mesh
/// separates them) at the camera origin.
pub fn skin_rest_pose() -> HandPose {
    let mut pose = HandPose::default();
    pose[Dof::IndexMcpAbduction] = 0.25;
    pose[Dof::RingMcpAbduction] = 0.25;
    pose[Dof::LittleMcpAbduction] = 0.34;
    pose
}

fn neighbours(a: Segment, b: Segment) -> bool {
    let metacarpal = |s: Segment| PALM_GROUP[1..].contains(&s);
    a == b
        || HandKinematics::parent_segment(a) == Some(b)
        || HandKinematics::parent_segment(b) == Some(a)
        || (metacarpal(a) && metacarpal(b))
}

impl SkinModel {
    /// Generates the skin of a hand: mesh, weights. Fails only if no cell size gives a watertight mesh
    /// within the vertex budget (which would be a bug for any valid shape).
    pub fn new(kinematics: &HandKinematics, ellipsoids: &EllipsoidModel) -> Result<SkinModel, Error> {
        let rest_pose = skin_rest_pose();
        let frames = kinematics.forward(&rest_pose);
        let posed = ellipsoids.pose(&frames);
        let hb = kinematics.shape().hand_breadth_mm;
        let field =
            HandField { ellipsoids: &posed, k_joint: JOINT_BLEND_OF_BREADTH * hb, k_palm: PALM_BLEND_OF_BREADTH * hb };
        let (lo, hi) = bounds(&posed);
        let mut h = 0.045 * hb;
        let mut mesh = TriangleMesh::default();
        for _ in 0..8 {
            mesh = surface_nets(&field, lo - DVec3::splat(2.0 * h), hi + DVec3::splat(2.0 * h), h);
            let n = mesh.vertices.len();
            if (1000..=4000).contains(&n) && mesh.is_watertight() {
                break;
            }
            // vertex count scales with the inverse square of the cell size; a non-manifold cell is
            // cured by a slightly different grid
            h *= if (1000..=4000).contains(&n) { 0.97 } else { (n as f64 / TARGET_VERTICES as f64).sqrt() };
        }
        let n = mesh.vertices.len();
        if !(1000..=4000).contains(&n) || !mesh.is_watertight() {
            return Err(Error::Mesh(format!(
                "{n} vertices, {} triangles, edge defects {:?}",
                mesh.triangles.len(),
                mesh.edge_defects()
            )));
        }
        project_onto_surface(&field, &mut mesh, h);
        let tau = WEIGHT_FALLOFF_OF_BREADTH * hb;
        let influences = mesh.vertices.iter().map(|v| weights(&posed, *v, tau)).collect();
        let mut rest_inverse = [DAffine3::IDENTITY; SEGMENT_COUNT];
        for s in Segment::ALL {
            rest_inverse[s.index()] = frames.camera_from(s).inverse();
        }
        Ok(SkinModel { rest_pose, rest_inverse, rest: mesh, influences })
    }

    /// This skin `factor` times the size, for `kinematics` (the chain scaled by the same factor): the
    /// rest mesh scaled about the origin, the same triangles and weights ([`crate::HandModel::scaled`]).
    pub fn scaled(&self, kinematics: &HandKinematics, factor: f64) -> SkinModel {
        let frames = kinematics.forward(&self.rest_pose);
        let mut rest_inverse = [DAffine3::IDENTITY; SEGMENT_COUNT];
        for s in Segment::ALL {
            rest_inverse[s.index()] = frames.camera_from(s).inverse();
        }
        let rest = TriangleMesh {
            vertices: self.rest.vertices.iter().map(|v| *v * factor).collect(),
            triangles: self.rest.triangles.clone(),
        };
        SkinModel { rest_pose: self.rest_pose, rest_inverse, rest, influences: self.influences.clone() }
    }

    /// The pose at which the mesh was generated (skinning it returns the rest mesh exactly).
    pub fn rest_pose(&self) -> HandPose {
        self.rest_pose
    }

    /// Skins the mesh for forward-kinematics frames (eq. 6) into `out`.
    pub fn skin_into(&self, frames: &HandFrames, out: &mut SkinnedMesh) {
        self.set_transforms(frames, out);
        out.vertices.clear();
        let transforms = &out.transforms;
        out.vertices.extend(self.rest.vertices.iter().zip(&self.influences).map(|(v, inf)| blend(transforms, inf, *v)));
    }

    /// [`SkinModel::skin_into`] for the listed vertices only: `out`'s transforms are set for `frames`
    /// and the listed vertices moved, bit for bit as a whole skinning places them; the others keep
    /// their previous positions. An `out` without a position for every vertex is skinned whole.
    pub fn skin_vertices_into(&self, frames: &HandFrames, vertices: &[u32], out: &mut SkinnedMesh) {
        if out.vertices.len() != self.rest.vertices.len() {
            self.skin_into(frames, out);
            return;
        }
        self.set_transforms(frames, out);
        for &k in vertices {
            let k = k as usize;
            if let (Some(v), Some(inf)) = (self.rest.vertices.get(k), self.influences.get(k)) {
                out.vertices[k] = blend(&out.transforms, inf, *v);
            }
        }
    }

    fn set_transforms(&self, frames: &HandFrames, out: &mut SkinnedMesh) {
        out.transforms.clear();
        out.transforms.extend(Segment::ALL.iter().map(|s| frames.camera_from(*s) * self.rest_inverse[s.index()]));
    }

    /// Skins the mesh for forward-kinematics frames.
    pub fn skin(&self, frames: &HandFrames) -> SkinnedMesh {
        let mut out = SkinnedMesh::default();
        self.skin_into(frames, &mut out);
        out
    }

    /// The 3×30 Jacobian of skinned vertex `vertex` (rows x, y, z): the weighted sum of the Jacobians of
    /// the vertex's copies carried rigidly by each influencing segment.
    pub fn vertex_jacobian(&self, frames: &HandFrames, skinned: &SkinnedMesh, vertex: usize) -> [[f64; DOF_COUNT]; 3] {
        let mut rows = [[0.0; DOF_COUNT]; 3];
        let inf = &self.influences[vertex];
        let rest = self.rest.vertices[vertex];
        for k in 0..inf.count {
            let s = inf.segments[k];
            let p = skinned.transforms[s.index()].transform_point3(rest);
            let dense = frames.jacobian_at(s, p).to_dense();
            for (row, d) in rows.iter_mut().zip(dense.iter()) {
                for (a, b) in row.iter_mut().zip(d.iter()) {
                    *a += inf.weights[k] * b;
                }
            }
        }
        rows
    }

    /// `gradient += J_vᵀ r` for skinned vertex `vertex` (for a squared residual `r`, pass `2r`).
    pub fn accumulate_vertex_gradient(
        &self,
        frames: &HandFrames,
        skinned: &SkinnedMesh,
        vertex: usize,
        r: DVec3,
        gradient: &mut [f64; DOF_COUNT],
    ) {
        let inf = &self.influences[vertex];
        let rest = self.rest.vertices[vertex];
        for k in 0..inf.count {
            let s = inf.segments[k];
            let p = skinned.transforms[s.index()].transform_point3(rest);
            frames.jacobian_at(s, p).accumulate_transpose(r * inf.weights[k], gradient);
        }
    }

    /// [`SkinModel::accumulate_vertex_gradient`] into per-segment sums, which
    /// [`HandFrames::accumulate_wrenches`] turns into the gradient once for all vertices added.
    pub fn accumulate_vertex_wrench(
        &self,
        skinned: &SkinnedMesh,
        vertex: usize,
        r: DVec3,
        wrenches: &mut SegmentWrenches,
    ) {
        let inf = &self.influences[vertex];
        let rest = self.rest.vertices[vertex];
        for k in 0..inf.count {
            let s = inf.segments[k];
            let p = skinned.transforms[s.index()].transform_point3(rest);
            wrenches.add(s, p, r * inf.weights[k]);
        }
    }
}

/// A rest vertex `v` moved by the weighted blend of its segments' transforms (linear blend skinning).
#[inline]
fn blend(transforms: &[DAffine3], inf: &Influences, v: DVec3) -> DVec3 {
    if inf.count == 1 {
        return transforms[inf.segments[0].index()].transform_point3(v);
    }
    let mut m = glam::DMat3::ZERO;
    let mut t = DVec3::ZERO;
    for k in 0..inf.count {
        let a = &transforms[inf.segments[k].index()];
        m += a.matrix3 * inf.weights[k];
        t += a.translation * inf.weights[k];
    }
    m * v + t
}

/// Axis-aligned bounds of posed ellipsoids.
fn bounds(posed: &PosedEllipsoids) -> (DVec3, DVec3) {
    let mut lo = DVec3::splat(f64::INFINITY);
    let mut hi = DVec3::splat(f64::NEG_INFINITY);
    for e in &posed.items {
        let m = e.camera_from_unit.matrix3;
        // half-extent along each world axis: the norm of the matrix row
        let ext = DVec3::new(m.row(0).length(), m.row(1).length(), m.row(2).length());
        lo = lo.min(e.camera_from_unit.translation - ext);
        hi = hi.max(e.camera_from_unit.translation + ext);
    }
    (lo, hi)
}

/// Skinning weights of a rest vertex.
fn weights(posed: &PosedEllipsoids, v: DVec3, tau: f64) -> Influences {
    let d: Vec<f64> = posed.items.iter().map(|e| ellipsoid_distance(e, v)).collect();
    let nearest = (0..d.len()).min_by(|a, b| d[*a].total_cmp(&d[*b])).unwrap_or(0);
    let near_segment = Segment::ALL[nearest];
    let mut candidates: Vec<(Segment, f64)> = Segment::ALL
        .iter()
        .filter(|s| neighbours(near_segment, **s))
        .map(|s| (*s, (-(d[s.index()] - d[nearest]) / tau).exp()))
        .filter(|(_, w)| *w > 1e-3)
        .collect();
    candidates.sort_by(|a, b| b.1.total_cmp(&a.1));
    candidates.truncate(MAX_INFLUENCES);
    let total: f64 = candidates.iter().map(|c| c.1).sum();
    let mut out = Influences {
        segments: [Segment::Palm; MAX_INFLUENCES],
        weights: [0.0; MAX_INFLUENCES],
        count: candidates.len(),
    };
    for (k, (s, w)) in candidates.into_iter().enumerate() {
        out.segments[k] = s;
        out.weights[k] = w / total;
    }
    out
}
