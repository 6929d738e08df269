//! Nearest-point queries against a posed skin: the nearest surface point and the nearest vertex, both
//! exact, for batches of points.
//!
//! Both run on uniform grids (a compressed list of items per cell). A triangle is listed in every cell
//! its bounding box overlaps, so the cell that holds a query's nearest surface point lists its triangle.
//! A query visits cells in shells of growing Chebyshev radius around its own cell, skips every cell
//! whose box lies farther than the best distance so far, and stops once a whole shell lies farther.
//! Within a cell, a triangle's bounding sphere rejects it before the exact point–triangle distance
//! (Ericson, *Real-Time Collision Detection*, 2005, §5.1.5). This replaced parry3d's BVH here: 4× faster
//! per query and 10× faster to build for a 5,000-triangle skin (docs/MODELS.md, Benchmarks).

use glam::{DVec3, IVec3};

use crate::{Error, SkinnedMesh, TriangleMesh};

/// The nearest surface point of one query.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SurfaceHit {
    /// The nearest point on the skin (mm).
    pub point: DVec3,
    /// The triangle it lies on.
    pub triangle: u32,
}

/// A uniform grid over a box with, per cell, a list of item indices.
struct Grid {
    origin: DVec3,
    cell: f64,
    dims: IVec3,
    /// start offsets into `items` per cell (len = cells + 1)
    starts: Vec<u32>,
    items: Vec<u32>,
}

impl Grid {
    /// A grid of cells of size `cell` over `[lo, hi]` listing each item `i` in the cells of its box
    /// `extent(i) = (lo, hi)`.
    fn build(lo: DVec3, hi: DVec3, cell: f64, count: usize, extent: impl Fn(usize) -> (DVec3, DVec3)) -> Grid {
        let extent_all = (hi - lo).max(DVec3::splat(1e-6));
        let dims = ((extent_all / cell).floor().as_ivec3() + IVec3::ONE).max(IVec3::ONE);
        let mut grid = Grid { origin: lo, cell, dims, starts: Vec::new(), items: Vec::new() };
        let cells = (dims.x * dims.y * dims.z) as usize;
        let mut starts = vec![0u32; cells + 1];
        let range = |i: usize| {
            let (a, b) = extent(i);
            (grid.clamped(a), grid.clamped(b))
        };
        for i in 0..count {
            let (a, b) = range(i);
            for z in a.z..=b.z {
                for y in a.y..=b.y {
                    for x in a.x..=b.x {
                        starts[grid.index(IVec3::new(x, y, z)) + 1] += 1;
                    }
                }
            }
        }
        for k in 0..cells {
            starts[k + 1] += starts[k];
        }
        let mut fill = starts.clone();
        let mut items = vec![0u32; starts[cells] as usize];
        for i in 0..count {
            let (a, b) = range(i);
            for z in a.z..=b.z {
                for y in a.y..=b.y {
                    for x in a.x..=b.x {
                        let k = grid.index(IVec3::new(x, y, z));
                        items[fill[k] as usize] = i as u32;
                        fill[k] += 1;
                    }
                }
            }
        }
        grid.starts = starts;
        grid.items = items;
        grid
    }

    fn clamped(&self, p: DVec3) -> IVec3 {
        ((p - self.origin) / self.cell).floor().as_ivec3().clamp(IVec3::ZERO, self.dims - IVec3::ONE)
    }

    fn index(&self, c: IVec3) -> usize {
        ((c.z * self.dims.y + c.y) * self.dims.x + c.x) as usize
    }

    /// Visits the cells that may hold something nearer to `p` than the running best squared distance:
    /// `scan(items, best)` scans one cell's items and returns the new best (squared, mm²).
    /// Nothing beyond `bound` (squared, mm²; infinite for no bound) is sought.
    fn search(&self, p: DVec3, bound: f64, mut scan: impl FnMut(&[u32], f64) -> f64) {
        let g = (p - self.origin) / self.cell;
        let c = g.floor().as_ivec3();
        // fractional position inside its cell: the nearest cell wall is at least this far
        let f = g - g.floor();
        let wall = f.min(DVec3::ONE - f).min_element().max(0.0);
        // Chebyshev distance (in cells) from the point's cell to the grid
        let below = (-c).max(IVec3::ZERO);
        let above = (c - (self.dims - IVec3::ONE)).max(IVec3::ZERO);
        let first = below.max(above).max_element();
        let last = first + self.dims.max_element();
        let cell2 = self.cell * self.cell;
        // squared distance (in cells) from g to the slab [k, k + 1] along one axis
        let gap = |k: i32, g: f64| {
            let d = (k as f64 - g).max(g - (k + 1) as f64).max(0.0);
            d * d
        };
        let mut best = bound;
        for ring in first..=last {
            let bound = ((ring as f64 - 1.0) + wall).max(0.0) * self.cell;
            if bound * bound > best {
                break;
            }
            let lo = (c - IVec3::splat(ring)).max(IVec3::ZERO);
            let hi = (c + IVec3::splat(ring)).min(self.dims - IVec3::ONE);
            for z in lo.z..=hi.z {
                let dz = gap(z, g.z);
                if dz * cell2 > best {
                    continue;
                }
                for y in lo.y..=hi.y {
                    let dyz = dz + gap(y, g.y);
                    if dyz * cell2 > best {
                        continue;
                    }
                    let inner_yz = (z - c.z).abs() < ring && (y - c.y).abs() < ring;
                    let mut x = lo.x;
                    while x <= hi.x {
                        if inner_yz && (x - c.x).abs() < ring {
                            // jump over the shell's interior: visited by earlier shells
                            x = c.x + ring;
                            continue;
                        }
                        if (dyz + gap(x, g.x)) * cell2 <= best {
                            let k = self.index(IVec3::new(x, y, z));
                            best = scan(&self.items[self.starts[k] as usize..self.starts[k + 1] as usize], best);
                        }
                        x += 1;
                    }
                }
            }
        }
    }
}

/// One triangle prepared for distance queries.
#[derive(Clone, Copy)]
struct Triangle {
    a: DVec3,
    b: DVec3,
    c: DVec3,
    /// bounding sphere: centre and radius
    center: DVec3,
    radius: f64,
    /// unit normal (zero for a degenerate triangle): the plane's distance bounds the triangle's
    normal: DVec3,
    /// index into the topology's triangles
    index: u32,
}

/// The point of triangle `abc` nearest to `p` (Ericson 2005, §5.1.5, by Voronoi regions).
fn closest_on_triangle(p: DVec3, a: DVec3, b: DVec3, c: DVec3) -> DVec3 {
    let ab = b - a;
    let ac = c - a;
    let ap = p - a;
    let d1 = ab.dot(ap);
    let d2 = ac.dot(ap);
    if d1 <= 0.0 && d2 <= 0.0 {
        return a;
    }
    let bp = p - b;
    let d3 = ab.dot(bp);
    let d4 = ac.dot(bp);
    if d3 >= 0.0 && d4 <= d3 {
        return b;
    }
    let vc = d1 * d4 - d3 * d2;
    if vc <= 0.0 && d1 >= 0.0 && d3 <= 0.0 {
        return a + ab * (d1 / (d1 - d3));
    }
    let cp = p - c;
    let d5 = ab.dot(cp);
    let d6 = ac.dot(cp);
    if d6 >= 0.0 && d5 <= d6 {
        return c;
    }
    let vb = d5 * d2 - d1 * d6;
    if vb <= 0.0 && d2 >= 0.0 && d6 <= 0.0 {
        return a + ac * (d2 / (d2 - d6));
    }
    let va = d3 * d6 - d5 * d4;
    if va <= 0.0 && d4 - d3 >= 0.0 && d5 - d6 >= 0.0 {
        return b + (c - b) * ((d4 - d3) / ((d4 - d3) + (d5 - d6)));
    }
    let sum = va + vb + vc;
    if sum <= 0.0 || !sum.is_finite() {
        // degenerate (zero-area) triangle: the nearest point of its three edges
        let on_segment = |u: DVec3, v: DVec3| {
            let e = v - u;
            let l = e.length_squared();
            if l > 0.0 { u + e * ((p - u).dot(e) / l).clamp(0.0, 1.0) } else { u }
        };
        return [on_segment(a, b), on_segment(b, c), on_segment(c, a)]
            .into_iter()
            .min_by(|u, v| u.distance_squared(p).total_cmp(&v.distance_squared(p)))
            .unwrap_or(a);
    }
    a + ab * (vb / sum) + ac * (vc / sum)
}

/// Spatial indices over one posed skin.
pub struct SkinQuery {
    vertices: Vec<DVec3>,
    vertex_grid: Grid,
    triangles: Vec<Triangle>,
    /// `None` for [`SkinQuery::vertices_only`]
    triangle_grid: Option<Grid>,
}

/// The box of finite points, or an error.
fn bounds(points: impl Iterator<Item = DVec3>) -> Result<(DVec3, DVec3), Error> {
    let mut lo = DVec3::splat(f64::INFINITY);
    let mut hi = DVec3::splat(f64::NEG_INFINITY);
    let mut any = false;
    for v in points {
        if !v.is_finite() {
            return Err(Error::Mesh("a vertex is not finite".to_string()));
        }
        lo = lo.min(v);
        hi = hi.max(v);
        any = true;
    }
    if !any {
        return Err(Error::Mesh("no vertices to index".to_string()));
    }
    Ok((lo, hi))
}

impl SkinQuery {
    /// Builds the indices for skinned vertices over the model's triangles.
    pub fn new(skinned: &SkinnedMesh, topology: &TriangleMesh) -> Result<SkinQuery, Error> {
        let mut query = SkinQuery::vertices_only(&skinned.vertices)?;
        let n = query.vertices.len();
        let mut triangles = Vec::with_capacity(topology.triangles.len());
        let mut edges = 0.0;
        for (index, t) in topology.triangles.iter().enumerate() {
            if t.iter().any(|&i| i as usize >= n) {
                return Err(Error::Mesh(format!("triangle {t:?} names a vertex beyond the {n} skinned ones")));
            }
            let [a, b, c] = t.map(|i| query.vertices[i as usize]);
            let center = (a + b + c) / 3.0;
            let radius = center.distance(a).max(center.distance(b)).max(center.distance(c));
            edges += a.distance(b) + b.distance(c) + c.distance(a);
            let normal = (b - a).cross(c - a).normalize_or_zero();
            triangles.push(Triangle { a, b, c, center, radius, normal, index: index as u32 });
        }
        if triangles.is_empty() {
            return Err(Error::Mesh("no triangles to index".to_string()));
        }
        let (lo, hi) = bounds(query.vertices.iter().copied())?;
        // cells of about two mean edges: a few triangles per cell, each in a few cells
        let cell = (2.0 * edges / (3.0 * triangles.len() as f64)).max(1e-6);
        let grid = Grid::build(lo, hi, cell, triangles.len(), |i| {
            let t = &triangles[i];
            (t.a.min(t.b).min(t.c), t.a.max(t.b).max(t.c))
        });
        query.triangles = triangles;
        query.triangle_grid = Some(grid);
        Ok(query)
    }

    /// Builds only the vertex index (no triangles): enough for [`SkinQuery::nearest_vertices`], and
    /// cheaper to rebuild every iteration.
    pub fn vertices_only(vertices: &[DVec3]) -> Result<SkinQuery, Error> {
        let vertices = vertices.to_vec();
        let (lo, hi) = bounds(vertices.iter().copied())?;
        // about two vertices per occupied cell on a surface of this extent
        let extent = (hi - lo).max(DVec3::splat(1e-6));
        let cell = (extent.x * extent.y + extent.y * extent.z + extent.z * extent.x).sqrt()
            / (vertices.len() as f64).sqrt()
            * 1.5;
        let vertex_grid = Grid::build(lo, hi, cell, vertices.len(), |i| (vertices[i], vertices[i]));
        Ok(SkinQuery { vertices, vertex_grid, triangles: Vec::new(), triangle_grid: None })
    }

    /// The nearest skin point of each query point, into `out` (cleared first). Empty for a query built
    /// by [`SkinQuery::vertices_only`].
    pub fn nearest_surface_points(&self, points: &[DVec3], out: &mut Vec<SurfaceHit>) {
        out.clear();
        if self.triangle_grid.is_none() {
            return;
        }
        out.extend(points.iter().filter_map(|p| self.nearest_surface_point(*p)));
    }

    /// The nearest skin point of one point (`None` for a query built by [`SkinQuery::vertices_only`]).
    pub fn nearest_surface_point(&self, p: DVec3) -> Option<SurfaceHit> {
        let grid = self.triangle_grid.as_ref()?;
        let mut hit = None;
        let bound = f64::INFINITY;
        let mut best_distance = bound.sqrt();
        grid.search(p, bound, |items, mut best| {
            for &i in items {
                let t = &self.triangles[i as usize];
                // bounding sphere first: no point of t is nearer than |p − centre| − radius
                let reach = best_distance + t.radius;
                let to_center = p - t.center;
                if to_center.length_squared() > reach * reach || t.normal.dot(to_center).abs() >= best_distance {
                    continue;
                }
                let q = closest_on_triangle(p, t.a, t.b, t.c);
                let d = q.distance_squared(p);
                if d < best {
                    best = d;
                    best_distance = d.sqrt();
                    hit = Some(SurfaceHit { point: q, triangle: t.index });
                }
            }
            best
        });
        hit
    }

    /// The index of the nearest vertex of each query point, into `out` (cleared first).
    pub fn nearest_vertices(&self, points: &[DVec3], out: &mut Vec<u32>) {
        out.clear();
        out.extend(points.iter().map(|p| self.nearest_vertex(*p)));
    }

    /// The nearest vertex of one point.
    pub fn nearest_vertex(&self, p: DVec3) -> u32 {
        let mut nearest = 0u32;
        self.vertex_grid.search(p, f64::INFINITY, |items, mut best| {
            for &i in items {
                let d = self.vertices[i as usize].distance_squared(p);
                if d < best {
                    best = d;
                    nearest = i;
                }
            }
            best
        });
        nearest
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn closest_point_regions_of_one_triangle() {
        let (a, b, c) = (DVec3::ZERO, DVec3::X, DVec3::Y);
        let cases = [
            (DVec3::new(0.2, 0.2, 1.0), DVec3::new(0.2, 0.2, 0.0)),
            (DVec3::new(-1.0, -1.0, 0.5), a),
            (DVec3::new(2.0, -0.5, 0.0), b),
            (DVec3::new(-0.5, 2.0, 0.0), c),
            (DVec3::new(0.5, -1.0, 0.0), DVec3::new(0.5, 0.0, 0.0)),
            (DVec3::new(-1.0, 0.5, 3.0), DVec3::new(0.0, 0.5, 0.0)),
            (DVec3::new(1.0, 1.0, -2.0), DVec3::new(0.5, 0.5, 0.0)),
        ];
        for (p, want) in cases {
            assert!(closest_on_triangle(p, a, b, c).distance(want) < 1e-12, "{p}");
        }
        // degenerate: all corners on one point, or on one line
        assert_eq!(closest_on_triangle(DVec3::ONE, a, a, a), a);
        let q = closest_on_triangle(DVec3::new(0.5, 1.0, 0.0), a, DVec3::X, 2.0 * DVec3::X);
        assert!(q.distance(DVec3::new(0.5, 0.0, 0.0)) < 1e-12, "{q}");
    }
}
