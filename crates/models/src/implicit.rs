//! The skin's implicit surface and its meshing: a field blended from the ellipsoids at the skin's rest
//! pose, meshed by surface nets (Gibson 1998: one vertex per cell crossed by the surface, one quad per
//! crossed grid edge), then each vertex pulled onto the surface by Newton steps.
//!
//! Blending (smooth minimum, Quílez's polynomial form): within one finger's chain (metacarpal and
//! phalanges) with a small radius, so joints are smooth; among the palm's ellipsoids with a larger one;
//! between each finger and the palm with the larger one; but between two fingers only a hard minimum, so
//! neighbouring fingers never grow webbing.

use glam::DVec3;
use mlfm_kinematics::{Finger, Segment};

use crate::PosedEllipsoids;

/// Smooth minimum of `a` and `b` with blend radius `k`.
pub(crate) fn smin(a: f64, b: f64, k: f64) -> f64 {
    let h = (k - (a - b).abs()).max(0.0) / k;
    a.min(b) - h * h * k * 0.25
}

/// Approximate signed distance to one posed ellipsoid (Taubin's first-order `F/|∇F|`).
pub(crate) fn ellipsoid_distance(e: &crate::PosedEllipsoid, p: DVec3) -> f64 {
    let q = e.unit_from_camera.transform_point3(p);
    let n = q.length();
    if n < 1e-12 {
        return -e.spec.radii.min_element();
    }
    let grad = e.unit_from_camera.matrix3.transpose() * (q / n);
    (n - 1.0) / grad.length()
}

/// The blended field (negative inside the hand).
pub(crate) struct HandField<'a> {
    pub(crate) ellipsoids: &'a PosedEllipsoids,
    /// Blend radius along a finger's chain (mm).
    pub(crate) k_joint: f64,
    /// Blend radius in the palm and between palm and fingers (mm).
    pub(crate) k_palm: f64,
}

/// Segments of a finger's chain, metacarpal first.
pub(crate) fn chain(finger: Finger) -> &'static [Segment] {
    use Segment::*;
    match finger {
        Finger::Thumb => &[ThumbMetacarpal, ThumbProximal, ThumbDistal],
        Finger::Index => &[IndexMetacarpal, IndexProximal, IndexMiddle, IndexDistal],
        Finger::Middle => &[MiddleMetacarpal, MiddleProximal, MiddleMiddle, MiddleDistal],
        Finger::Ring => &[RingMetacarpal, RingProximal, RingMiddle, RingDistal],
        Finger::Little => &[LittleMetacarpal, LittleProximal, LittleMiddle, LittleDistal],
    }
}

/// The palm's segments: the carpus and the five metacarpals.
pub(crate) const PALM_GROUP: [Segment; 6] = [
    Segment::Palm,
    Segment::ThumbMetacarpal,
    Segment::IndexMetacarpal,
    Segment::MiddleMetacarpal,
    Segment::RingMetacarpal,
    Segment::LittleMetacarpal,
];

impl HandField<'_> {
    pub(crate) fn value(&self, p: DVec3) -> f64 {
        // each ellipsoid's distance once (the metacarpals take part in the palm and in their finger)
        let mut distances = [f64::INFINITY; mlfm_kinematics::SEGMENT_COUNT];
        for (d, e) in distances.iter_mut().zip(&self.ellipsoids.items) {
            *d = ellipsoid_distance(e, p);
        }
        let d = |s: Segment| distances[s.index()];
        let palm = PALM_GROUP.iter().map(|s| d(*s)).reduce(|a, b| smin(a, b, self.k_palm)).unwrap_or(f64::INFINITY);
        Finger::ALL
            .iter()
            .map(|f| {
                let finger =
                    chain(*f).iter().map(|s| d(*s)).reduce(|a, b| smin(a, b, self.k_joint)).unwrap_or(f64::INFINITY);
                smin(palm, finger, self.k_palm)
            })
            .fold(f64::INFINITY, f64::min)
    }

    fn gradient(&self, p: DVec3, h: f64) -> DVec3 {
        let dx = DVec3::X * h;
        let dy = DVec3::Y * h;
        let dz = DVec3::Z * h;
        DVec3::new(
            self.value(p + dx) - self.value(p - dx),
            self.value(p + dy) - self.value(p - dy),
            self.value(p + dz) - self.value(p - dz),
        ) / (2.0 * h)
    }
}

/// A triangle mesh: vertices and counter-clockwise (outward) triangles.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct TriangleMesh {
    /// Vertex positions (mm).
    pub vertices: Vec<DVec3>,
    /// Triangles as vertex indices, counter-clockwise seen from outside.
    pub triangles: Vec<[u32; 3]>,
}

/// Meshes the zero level of `field` inside the box `[lo, hi]` with cells of size `h`: each vertex at the
/// mean of its cell's edge crossings (linear interpolation; [`project_onto_surface`] refines them).
pub(crate) fn surface_nets(field: &HandField<'_>, lo: DVec3, hi: DVec3, h: f64) -> TriangleMesh {
    let dims = ((hi - lo) / h).ceil().as_uvec3() + glam::UVec3::splat(1);
    let (nx, ny, nz) = (dims.x as usize, dims.y as usize, dims.z as usize);
    let at = |i: usize, j: usize, k: usize| lo + DVec3::new(i as f64, j as f64, k as f64) * h;
    let idx = |i: usize, j: usize, k: usize| (k * ny + j) * nx + i;
    let mut values = vec![0.0; nx * ny * nz];
    for k in 0..nz {
        for j in 0..ny {
            for i in 0..nx {
                values[idx(i, j, k)] = field.value(at(i, j, k));
            }
        }
    }
    remove_ambiguities(&mut values, nx, ny, nz);
    // one vertex per crossed cell, at the mean of its edge crossings
    let cell = |i: usize, j: usize, k: usize| (k * (ny - 1) + j) * (nx - 1) + i;
    let mut cell_vertex = vec![u32::MAX; (nx - 1) * (ny - 1) * (nz - 1)];
    let mut mesh = TriangleMesh::default();
    const CORNERS: [(usize, usize, usize); 8] =
        [(0, 0, 0), (1, 0, 0), (0, 1, 0), (1, 1, 0), (0, 0, 1), (1, 0, 1), (0, 1, 1), (1, 1, 1)];
    const EDGES: [(usize, usize); 12] =
        [(0, 1), (2, 3), (4, 5), (6, 7), (0, 2), (1, 3), (4, 6), (5, 7), (0, 4), (1, 5), (2, 6), (3, 7)];
    for k in 0..nz - 1 {
        for j in 0..ny - 1 {
            for i in 0..nx - 1 {
                let v: [f64; 8] = CORNERS.map(|(a, b, c)| values[idx(i + a, j + b, k + c)]);
                let inside = v.iter().filter(|x| **x < 0.0).count();
                if inside == 0 || inside == 8 {
                    continue;
                }
                let mut sum = DVec3::ZERO;
                let mut count = 0.0;
                for (a, b) in EDGES {
                    if (v[a] < 0.0) != (v[b] < 0.0) {
                        let t = v[a] / (v[a] - v[b]);
                        let pa = DVec3::new(CORNERS[a].0 as f64, CORNERS[a].1 as f64, CORNERS[a].2 as f64);
                        let pb = DVec3::new(CORNERS[b].0 as f64, CORNERS[b].1 as f64, CORNERS[b].2 as f64);
                        sum += pa + (pb - pa) * t;
                        count += 1.0;
                    }
                }
                cell_vertex[cell(i, j, k)] = mesh.vertices.len() as u32;
                mesh.vertices.push(at(i, j, k) + sum / count * h);
            }
        }
    }
    // one quad per crossed grid edge, from the four cells around it
    let quad = |cells: [(usize, usize, usize); 4], outward_positive: bool, mesh: &mut TriangleMesh| {
        let q = cells.map(|(a, b, c)| cell_vertex[cell(a, b, c)]);
        if q.contains(&u32::MAX) {
            return;
        }
        let q = if outward_positive { q } else { [q[3], q[2], q[1], q[0]] };
        // split along the shorter diagonal
        let d02 = mesh.vertices[q[0] as usize].distance_squared(mesh.vertices[q[2] as usize]);
        let d13 = mesh.vertices[q[1] as usize].distance_squared(mesh.vertices[q[3] as usize]);
        if d02 <= d13 {
            mesh.triangles.push([q[0], q[1], q[2]]);
            mesh.triangles.push([q[0], q[2], q[3]]);
        } else {
            mesh.triangles.push([q[0], q[1], q[3]]);
            mesh.triangles.push([q[1], q[2], q[3]]);
        }
    };
    for k in 1..nz - 1 {
        for j in 1..ny - 1 {
            for i in 0..nx - 1 {
                let (a, b) = (values[idx(i, j, k)], values[idx(i + 1, j, k)]);
                if (a < 0.0) != (b < 0.0) {
                    // x edge: around it in (y, z)
                    quad([(i, j - 1, k - 1), (i, j, k - 1), (i, j, k), (i, j - 1, k)], a < 0.0, &mut mesh);
                }
            }
        }
    }
    for k in 1..nz - 1 {
        for j in 0..ny - 1 {
            for i in 1..nx - 1 {
                let (a, b) = (values[idx(i, j, k)], values[idx(i, j + 1, k)]);
                if (a < 0.0) != (b < 0.0) {
                    // y edge: around it in (z, x)
                    quad([(i - 1, j, k - 1), (i - 1, j, k), (i, j, k), (i, j, k - 1)], a < 0.0, &mut mesh);
                }
            }
        }
    }
    for k in 0..nz - 1 {
        for j in 1..ny - 1 {
            for i in 1..nx - 1 {
                let (a, b) = (values[idx(i, j, k)], values[idx(i, j, k + 1)]);
                if (a < 0.0) != (b < 0.0) {
                    // z edge: around it in (x, y)
                    quad([(i - 1, j - 1, k), (i, j - 1, k), (i, j, k), (i - 1, j, k)], a < 0.0, &mut mesh);
                }
            }
        }
    }
    mesh
}

/// Pulls every vertex of a mesh from [`surface_nets`] with cells of size `h` onto the field's zero level
/// (two Newton steps along the field's gradient), never further than a quarter cell so no triangle
/// folds. Separate from the meshing, which may be repeated for another cell size, because it costs as
/// much as it and the topology does not depend on it.
pub(crate) fn project_onto_surface(field: &HandField<'_>, mesh: &mut TriangleMesh, h: f64) {
    for v in &mut mesh.vertices {
        let start = *v;
        for _ in 0..2 {
            let g = field.gradient(*v, 0.05 * h);
            let g2 = g.length_squared();
            if g2 > 1e-12 {
                *v -= g * (field.value(*v) / g2);
            }
        }
        let moved = *v - start;
        if moved.length() > 0.25 * h {
            *v = start + moved.normalize() * 0.25 * h;
        }
    }
}

/// Makes every grid face and cell topologically unambiguous, so surface nets yields a 2-manifold: a face
/// whose inside corners are diagonal (a saddle), or a cell whose inside or outside corners fall apart into
/// several edge-connected groups, would put two sheets through one vertex. The corner of the smallest
/// |value| in such a configuration is flipped to the other side (a change of the surface below one
/// cell), until none is left.
fn remove_ambiguities(values: &mut [f64], nx: usize, ny: usize, nz: usize) {
    // the grid offsets of a cell's corners, in the order of `corners` below
    const CORNER_OFFSETS: [(usize, usize, usize); 8] =
        [(0, 0, 0), (1, 0, 0), (0, 1, 0), (1, 1, 0), (0, 0, 1), (1, 0, 1), (0, 1, 1), (1, 1, 1)];
    let idx = |i: usize, j: usize, k: usize| (k * ny + j) * nx + i;
    const CUBE_EDGES: [(usize, usize); 12] =
        [(0, 1), (2, 3), (4, 5), (6, 7), (0, 2), (1, 3), (4, 6), (5, 7), (0, 4), (1, 5), (2, 6), (3, 7)];
    // a cell is looked at again only when one of its corners flipped since it was last looked at:
    // with the same corners it is as unambiguous as it was (the first pass looks at every cell)
    let (cx, cy, cz) = (nx - 1, ny - 1, nz - 1);
    let mut dirty = vec![true; cx * cy * cz];
    let mark = |dirty: &mut [bool], (i, j, k): (usize, usize, usize)| {
        for k in k.saturating_sub(1)..=k.min(cz - 1) {
            for j in j.saturating_sub(1)..=j.min(cy - 1) {
                for i in i.saturating_sub(1)..=i.min(cx - 1) {
                    dirty[(k * cy + j) * cx + i] = true;
                }
            }
        }
    };
    for _pass in 0..16 {
        let mut changed = false;
        for k in 0..nz - 1 {
            for j in 0..ny - 1 {
                for i in 0..nx - 1 {
                    let cell = (k * cy + j) * cx + i;
                    if !std::mem::replace(&mut dirty[cell], false) {
                        continue;
                    }
                    let corners: [usize; 8] = [
                        idx(i, j, k),
                        idx(i + 1, j, k),
                        idx(i, j + 1, k),
                        idx(i + 1, j + 1, k),
                        idx(i, j, k + 1),
                        idx(i + 1, j, k + 1),
                        idx(i, j + 1, k + 1),
                        idx(i + 1, j + 1, k + 1),
                    ];
                    let inside: [bool; 8] = corners.map(|c| values[c] < 0.0);
                    let n_in = inside.iter().filter(|b| **b).count();
                    if n_in == 0 || n_in == 8 {
                        continue;
                    }
                    // faces of the cell as corner quadruples in cyclic order
                    const FACES: [[usize; 4]; 6] =
                        [[0, 1, 3, 2], [4, 5, 7, 6], [0, 1, 5, 4], [2, 3, 7, 6], [0, 2, 6, 4], [1, 3, 7, 5]];
                    let saddle = FACES.iter().any(|f| {
                        let s = f.map(|c| inside[c]);
                        s[0] == s[2] && s[1] == s[3] && s[0] != s[1]
                    });
                    let split = |side: bool| {
                        // number of edge-connected groups among corners on `side`
                        let mut group = [usize::MAX; 8];
                        let mut groups = 0;
                        for start in 0..8 {
                            if inside[start] != side || group[start] != usize::MAX {
                                continue;
                            }
                            // (each corner goes on the stack once: eight places)
                            let (mut stack, mut top) = ([0usize; 8], 1);
                            stack[0] = start;
                            group[start] = groups;
                            while top > 0 {
                                top -= 1;
                                let c = stack[top];
                                for (a, b) in CUBE_EDGES {
                                    let other = if a == c {
                                        b
                                    } else if b == c {
                                        a
                                    } else {
                                        continue;
                                    };
                                    if inside[other] == side && group[other] == usize::MAX {
                                        group[other] = groups;
                                        stack[top] = other;
                                        top += 1;
                                    }
                                }
                            }
                            groups += 1;
                        }
                        groups > 1
                    };
                    if saddle || split(true) || split(false) {
                        let weakest = (0..8)
                            .min_by(|a, b| values[corners[*a]].abs().total_cmp(&values[corners[*b]].abs()))
                            .unwrap_or(0);
                        let c = corners[weakest];
                        values[c] = if values[c] < 0.0 { 1e-9 } else { -1e-9 };
                        changed = true;
                        let (a, b, d) = CORNER_OFFSETS[weakest];
                        mark(&mut dirty, (i + a, j + b, k + d));
                    }
                }
            }
        }
        if !changed {
            return;
        }
    }
}

impl TriangleMesh {
    /// True when every edge is shared by exactly two triangles with opposite orientations (a closed,
    /// consistently oriented 2-manifold surface) and no triangle is degenerate.
    pub fn is_watertight(&self) -> bool {
        let mut edges = std::collections::HashMap::with_capacity(self.triangles.len() * 3);
        for t in &self.triangles {
            if t[0] == t[1] || t[1] == t[2] || t[0] == t[2] {
                return false;
            }
            for (a, b) in [(t[0], t[1]), (t[1], t[2]), (t[2], t[0])] {
                *edges.entry((a, b)).or_insert(0u32) += 1;
            }
        }
        edges.iter().all(|(&(a, b), &n)| n == 1 && edges.get(&(b, a)) == Some(&1))
    }

    /// Counts of (edges used twice in one direction, edges without a reverse twin).
    pub fn edge_defects(&self) -> (usize, usize) {
        let mut edges = std::collections::HashMap::with_capacity(self.triangles.len() * 3);
        for t in &self.triangles {
            for (a, b) in [(t[0], t[1]), (t[1], t[2]), (t[2], t[0])] {
                *edges.entry((a, b)).or_insert(0u32) += 1;
            }
        }
        let doubled = edges.values().filter(|n| **n > 1).count();
        let lonely = edges.keys().filter(|(a, b)| !edges.contains_key(&(*b, *a))).count();
        (doubled, lonely)
    }

    /// Signed volume (positive for an outward-oriented closed mesh), mm³.
    pub fn volume(&self) -> f64 {
        self.triangles
            .iter()
            .map(|t| {
                let [a, b, c] = t.map(|i| self.vertices[i as usize]);
                a.dot(b.cross(c)) / 6.0
            })
            .sum()
    }
}
