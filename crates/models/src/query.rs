//! Nearest-point queries against a posed skin: the nearest surface point (to within micrometres) and
//! the nearest vertex (exactly), for batches of points.
//!
//! Both run on uniform grids (a compressed list of items per cell). A triangle is listed in every cell
//! its box and its plane meet, so the cell that holds a query's nearest surface point lists its
//! triangle. A query scans its own cell, then those of the 26 neighbours whose box
//! lies nearer than the best distance so far, then shells of growing Chebyshev radius until a whole
//! shell lies farther. Each cell's triangles are screened eight at a time: their exact point–triangle
//! distances in f32, branch-free, one vector instruction serving all eight (AVX2 where the CPU has
//! it, chosen at run time through [`pulp`]). The triangle of least screened distance is confirmed in
//! f64 and its exact nearest point returned (Ericson, *Real-Time Collision Detection*, 2005, §5.1.5).
//! docs/MODELS.md has the measurements behind these choices.

use glam::{DVec3, IVec3, Vec3};

use crate::{Error, SkinnedMesh, TriangleMesh};

/// The nearest surface point of one query.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SurfaceHit {
    /// The nearest point on the skin (mm).
    pub point: DVec3,
    /// The triangle it lies on.
    pub triangle: u32,
}

/// What [`Grid::search`] does with one cell: scans its entries (a range of the grid's items) with the
/// best squared distance so far and returns the new best. A trait rather than a closure so that it
/// is always inlined, into the vectorised copies too.
trait CellScan {
    fn scan(&mut self, entries: std::ops::Range<usize>, best: f64) -> f64;
}

impl<F: FnMut(std::ops::Range<usize>, f64) -> f64> CellScan for F {
    fn scan(&mut self, entries: std::ops::Range<usize>, best: f64) -> f64 {
        self(entries, best)
    }
}

/// The screening of one nearest-surface query: the entry of least f32 distance so far.
struct TriangleScan<'a> {
    entries: &'a Entries,
    /// the query relative to the grid origin
    g: Vec3,
    slack: f32,
    /// squared f32 distance of `entry`
    nearest: f32,
    entry: usize,
}

impl CellScan for TriangleScan<'_> {
    #[inline(always)]
    fn scan(&mut self, entries: std::ops::Range<usize>, _best: f64) -> f64 {
        for block in entries.start / LANES..entries.end / LANES {
            let squared = block_distances(&self.entries.blocks[block], self.g);
            // most blocks hold nothing nearer: one vector comparison tells
            let mut any = false;
            for d in squared {
                any |= d < self.nearest;
            }
            if any {
                for (l, d) in squared.into_iter().enumerate() {
                    if d < self.nearest {
                        (self.nearest, self.entry) = (d, block * LANES + l);
                    }
                }
            }
        }
        // no entry of a cell beyond this has an f32 distance below the nearest's
        let reach = self.nearest.sqrt() as f64 + self.slack as f64;
        reach * reach
    }
}

/// An item that pads a cell's list: never an index.
const PADDING: u32 = u32::MAX;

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
    /// `extent(i) = (lo, hi)` that `touches(i, cell_lo)` accepts; each cell's list is padded with
    /// [`PADDING`] to a multiple of `pad`.
    fn build(
        lo: DVec3,
        hi: DVec3,
        cell: f64,
        pad: usize,
        count: usize,
        extent: impl Fn(usize) -> (DVec3, DVec3),
        touches: impl Fn(usize, DVec3) -> bool,
    ) -> Grid {
        let extent_all = (hi - lo).max(DVec3::splat(1e-6));
        let dims = ((extent_all / cell).floor().as_ivec3() + IVec3::ONE).max(IVec3::ONE);
        let mut grid = Grid { origin: lo, cell, dims, starts: Vec::new(), items: Vec::new() };
        let cells = (dims.x * dims.y * dims.z) as usize;
        // (cell, item) pairs in one pass, then counted and placed
        let mut pairs: Vec<(u32, u32)> = Vec::with_capacity(count * 4);
        for i in 0..count {
            let (a, b) = extent(i);
            let (a, b) = (grid.clamped(a), grid.clamped(b));
            for z in a.z..=b.z {
                for y in a.y..=b.y {
                    for x in a.x..=b.x {
                        let c = IVec3::new(x, y, z);
                        if a == b || touches(i, grid.origin + c.as_dvec3() * cell) {
                            pairs.push((grid.index(c) as u32, i as u32));
                        }
                    }
                }
            }
        }
        let mut starts = vec![0u32; cells + 1];
        for &(k, _) in &pairs {
            starts[k as usize + 1] += 1;
        }
        for k in 0..cells {
            starts[k + 1] = starts[k] + (starts[k + 1] as usize).next_multiple_of(pad) as u32;
        }
        let mut fill = starts.clone();
        let mut items = vec![PADDING; starts[cells] as usize];
        for &(k, i) in &pairs {
            items[fill[k as usize] as usize] = i;
            fill[k as usize] += 1;
        }
        grid.starts = starts;
        grid.items = items;
        grid
    }

    fn clamped(&self, p: DVec3) -> IVec3 {
        // truncation is the floor for the non-negative, and both clamp to 0 below (no libm call where
        // the CPU baseline lacks a rounding instruction)
        ((p - self.origin) / self.cell).as_ivec3().clamp(IVec3::ZERO, self.dims - IVec3::ONE)
    }

    fn index(&self, c: IVec3) -> usize {
        ((c.z * self.dims.y + c.y) * self.dims.x + c.x) as usize
    }

    /// Visits the cells that may hold something nearer to `p` than the running best squared distance:
    /// `scan(entries, best)` scans one cell's entries (a range of `items`) and returns the new best
    /// (squared, mm²).
    #[inline(always)]
    fn search(&self, p: DVec3, scan: &mut impl CellScan) {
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
        let mut best = f64::INFINITY;
        let mut first = first;
        if first == 0 {
            // inside the grid: the own cell and its 26 neighbours without the general walk, the
            // neighbours that may hold something nearer picked by one comparison each
            let own = self.index(c);
            best = scan.scan(self.starts[own] as usize..self.starts[own + 1] as usize, best);
            // squared distances (mm²) to the slabs one cell below, at and above along each axis
            // (infinite beyond the grid)
            let slabs = |f: f64, c: i32, dim: i32| {
                let below = if c > 0 { f * f * cell2 } else { f64::INFINITY };
                let above = if c + 1 < dim { (1.0 - f) * (1.0 - f) * cell2 } else { f64::INFINITY };
                [below, 0.0, above]
            };
            let (sx, sy, sz) =
                (slabs(f.x, c.x, self.dims.x), slabs(f.y, c.y, self.dims.y), slabs(f.z, c.z, self.dims.z));
            let (step_y, step_z) = (self.dims.x as isize, (self.dims.x * self.dims.y) as isize);
            for (dz, gz) in sz.into_iter().enumerate() {
                for (dy, gy) in sy.into_iter().enumerate() {
                    let gyz = gz + gy;
                    if gyz > best || gyz == f64::INFINITY {
                        continue;
                    }
                    for (dx, gx) in sx.into_iter().enumerate() {
                        if gyz + gx > best || gx == f64::INFINITY || (dx, dy, dz) == (1, 1, 1) {
                            continue;
                        }
                        let k =
                            own as isize + (dz as isize - 1) * step_z + (dy as isize - 1) * step_y + dx as isize - 1;
                        let k = k as usize;
                        best = scan.scan(self.starts[k] as usize..self.starts[k + 1] as usize, best);
                    }
                }
            }
            first = 2;
        }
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
                            best = scan.scan(self.starts[k] as usize..self.starts[k + 1] as usize, best);
                        }
                        x += 1;
                    }
                }
            }
        }
    }
}

/// One triangle in f64.
#[derive(Clone, Copy)]
struct Triangle {
    a: DVec3,
    b: DVec3,
    c: DVec3,
    /// unit normal (zero for a degenerate triangle)
    normal: DVec3,
    /// index into the topology's triangles
    index: u32,
}

/// The point of triangle `abc` nearest to `p` (Ericson 2005, §5.1.5, by Voronoi regions).
#[inline(always)]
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

/// Whether the plane of triangle `abc` meets the cube `[lo, lo + size]` (one of Akenine-Möller's
/// separating axes, "Fast 3D triangle-box overlap testing", 2001): with the caller's box overlap, a
/// superset of the cells the triangle meets that leaves out most a slanted triangle's box spans
/// (the other nine axes cost more to build than they save in queries: docs/MODELS.md). The cube is
/// grown by a relative 1e-9 so that rounding only ever keeps a triangle in a cell it barely misses.
fn plane_meets_box(a: DVec3, b: DVec3, c: DVec3, lo: DVec3, size: f64) -> bool {
    let half = DVec3::splat(size * 0.5);
    let center = lo + half;
    let half = half * (1.0 + 1e-9) + DVec3::splat(1e-12);
    let normal = (b - a).cross(c - a);
    normal.dot(a - center).abs() <= half.dot(normal.abs())
}

/// Spatial indices over one posed skin.
pub struct SkinQuery {
    vertices: Vec<DVec3>,
    vertex_grid: Grid,
    triangles: Vec<Triangle>,
    /// `None` for [`SkinQuery::vertices_only`]
    triangle_grid: Option<Grid>,
    /// the triangle grid's entries screened in f32
    entries: Entries,
}

/// The triangle grid's entries in f32, in blocks of [`LANES`] in the order of the grid's item list so
/// that one cell's entries are contiguous: each entry's triangle with the quantities its distance
/// needs, coordinates relative to the grid origin. Field `f` of entry `i` is `blocks[i / LANES][f][i % LANES]`.
#[derive(Default)]
struct Entries {
    blocks: Vec<[[f32; LANES]; FIELDS]>,
    /// the largest coordinate magnitude of a vertex relative to the grid origin (mm)
    extent: f64,
}

/// Fields of [`Entries`]: corner `a`, edges `ab` and `ac`, unit normal, `1/|ab|²`, `1/|ac|²`,
/// `1/|bc|²`, and the barycentric solve `ab·ab`, `ab·ac`, `ac·ac`, `1/(ab·ab ac·ac − (ab·ac)²)`.
const AX: usize = 0;
const NX: usize = 9;
const INV_AB: usize = 12;
const INV_AC: usize = 13;
const INV_BC: usize = 14;
const D00: usize = 15;
const D01: usize = 16;
const D11: usize = 17;
const INV_DEN: usize = 18;
const FIELDS: usize = 19;

impl Entries {
    /// `items.len()` must be a multiple of [`LANES`].
    fn new(triangles: &[Triangle], items: &[u32], origin: DVec3) -> Entries {
        // a zero-length edge gets a zero inverse (its distance is then its end's); a zero-area
        // triangle a NaN barycentric inverse, which fails the inside test (its distance is then its
        // edges', which is exact for it)
        let inv = |x: f64| if x > 0.0 { (1.0 / x) as f32 } else { 0.0 };
        // each triangle's fields once (it is listed in several cells)
        let mut extent = 0f64;
        let fields: Vec<[f32; FIELDS]> = triangles
            .iter()
            .map(|t| {
                let a = t.a - origin;
                let (ab, ac) = (t.b - t.a, t.c - t.a);
                extent = extent.max(a.abs().max_element()).max((t.b - origin).abs().max_element());
                extent = extent.max((t.c - origin).abs().max_element());
                let (d00, d01, d11) = (ab.dot(ab), ab.dot(ac), ac.dot(ac));
                let den = d00 * d11 - d01 * d01;
                let mut f = [0f32; FIELDS];
                let coordinates =
                    [a.x, a.y, a.z, ab.x, ab.y, ab.z, ac.x, ac.y, ac.z, t.normal.x, t.normal.y, t.normal.z];
                for (slot, v) in f.iter_mut().zip(coordinates) {
                    *slot = v as f32;
                }
                f[INV_AB] = inv(d00);
                f[INV_AC] = inv(d11);
                f[INV_BC] = inv((t.c - t.b).length_squared());
                f[D00] = d00 as f32;
                f[D01] = d01 as f32;
                f[D11] = d11 as f32;
                f[INV_DEN] = if den > 0.0 { (1.0 / den) as f32 } else { f32::NAN };
                f
            })
            .collect();
        // padding: a triangle infinitely far away whose plane is too
        let mut padding = [0f32; FIELDS];
        padding[AX..AX + 3].fill(1e30);
        padding[NX] = 1.0;
        let mut blocks = vec![[[0f32; LANES]; FIELDS]; items.len().div_ceil(LANES)];
        for (block, items) in blocks.iter_mut().zip(items.chunks(LANES)) {
            for (l, &t) in items.iter().enumerate() {
                let f = fields.get(t as usize).unwrap_or(&padding);
                for (field, v) in block.iter_mut().zip(f) {
                    field[l] = *v;
                }
            }
        }
        Entries { blocks, extent }
    }
}

/// Squared distances in f32 from `g` (relative to the grid origin) to the triangles of one block of
/// entries. Branch-free so that it runs several entries per instruction: the distance to the plane
/// where `g` projects inside the triangle, else the least distance to its three edges. Rounding only
/// moves the result by about `(|g| + extent)·2⁻²⁴`: `g − a` carries that absolute error and everything
/// after it works on millimetre-sized differences.
#[inline(always)]
fn block_distances(block: &[[f32; LANES]; FIELDS], g: Vec3) -> [f32; LANES] {
    // a branch-free min (f32::min also orders NaN, which costs vector instructions)
    let min = |a: f32, b: f32| if a < b { a } else { b };
    let unit = |t: f32| t.clamp(0.0, 1.0);
    let [ax, ay, az, bx, by, bz, cx, cy, cz, nx, ny, nz, iab, iac, ibc, d00, d01, d11, iden] = block;
    let mut d = [0f32; LANES];
    for j in 0..LANES {
        let (px, py, pz) = (g.x - ax[j], g.y - ay[j], g.z - az[j]);
        let d1 = bx[j] * px + by[j] * py + bz[j] * pz;
        let d2 = cx[j] * px + cy[j] * py + cz[j] * pz;
        let v = (d11[j] * d1 - d01[j] * d2) * iden[j];
        let w = (d00[j] * d2 - d01[j] * d1) * iden[j];
        let inside = v >= 0.0 && w >= 0.0 && v + w <= 1.0;
        let plane = nx[j] * px + ny[j] * py + nz[j] * pz;
        // edge ab
        let t = unit(d1 * iab[j]);
        let (ux, uy, uz) = (px - t * bx[j], py - t * by[j], pz - t * bz[j]);
        let e_ab = ux * ux + uy * uy + uz * uz;
        // edge ac
        let t = unit(d2 * iac[j]);
        let (ux, uy, uz) = (px - t * cx[j], py - t * cy[j], pz - t * cz[j]);
        let e_ac = ux * ux + uy * uy + uz * uz;
        // edge bc, from b = a + ab
        let (qx, qy, qz) = (px - bx[j], py - by[j], pz - bz[j]);
        let (ex, ey, ez) = (cx[j] - bx[j], cy[j] - by[j], cz[j] - bz[j]);
        let t = unit((ex * qx + ey * qy + ez * qz) * ibc[j]);
        let (ux, uy, uz) = (qx - t * ex, qy - t * ey, qz - t * ez);
        let e_bc = ux * ux + uy * uy + uz * uz;
        d[j] = if inside { plane * plane } else { min(min(e_ab, e_ac), e_bc) };
    }
    d
}

/// Entries screened together: each cell's list is padded to a multiple.
const LANES: usize = 8;

/// [`SkinQuery::nearest_surface_points`] as one operation that [`pulp`] compiles for each instruction
/// set and runs with the best the CPU has.
struct SurfaceBatch<'a> {
    query: &'a SkinQuery,
    points: &'a [DVec3],
    out: &'a mut Vec<SurfaceHit>,
}

impl pulp::WithSimd for SurfaceBatch<'_> {
    type Output = ();

    #[inline(always)]
    fn with_simd<S: pulp::Simd>(self, _simd: S) {
        for &p in self.points {
            if let Some(hit) = self.query.screened_nearest_surface_point(p) {
                self.out.push(hit);
            }
        }
    }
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
            edges += a.distance(b) + b.distance(c) + c.distance(a);
            let normal = (b - a).cross(c - a).normalize_or_zero();
            triangles.push(Triangle { a, b, c, normal, index: index as u32 });
        }
        if triangles.is_empty() {
            return Err(Error::Mesh("no triangles to index".to_string()));
        }
        let (lo, hi) = bounds(query.vertices.iter().copied())?;
        // cells of one and a half mean edges: two or three blocks of entries per cell (measured
        // against one to three: docs/MODELS.md)
        let cell = (1.5 * edges / (3.0 * triangles.len() as f64)).max(1e-6);
        let grid = Grid::build(
            lo,
            hi,
            cell,
            LANES,
            triangles.len(),
            |i| {
                let t = &triangles[i];
                (t.a.min(t.b).min(t.c), t.a.max(t.b).max(t.c))
            },
            |i, cell_lo| {
                let t = &triangles[i];
                plane_meets_box(t.a, t.b, t.c, cell_lo, cell)
            },
        );
        query.entries = Entries::new(&triangles, &grid.items, grid.origin);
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
        let vertex_grid = Grid::build(lo, hi, cell, 1, vertices.len(), |i| (vertices[i], vertices[i]), |_, _| true);
        Ok(SkinQuery { vertices, vertex_grid, triangles: Vec::new(), triangle_grid: None, entries: Entries::default() })
    }

    /// The nearest skin point of each query point, into `out` (cleared first). Empty for a query built
    /// by [`SkinQuery::vertices_only`].
    pub fn nearest_surface_points(&self, points: &[DVec3], out: &mut Vec<SurfaceHit>) {
        out.clear();
        if self.triangle_grid.is_none() {
            return;
        }
        // compiled again for the widest vector instructions the CPU has (AVX2 and FMA on x86-64,
        // chosen at run time)
        pulp::Arch::new().dispatch(SurfaceBatch { query: self, points, out });
    }

    /// The nearest skin point of one point (`None` for a query built by [`SkinQuery::vertices_only`]
    /// or a point that is not finite).
    ///
    /// The point returned is the exact nearest point of its triangle. Triangles are screened in f32,
    /// so its distance may exceed the least distance to the skin by `2·6·10⁻⁶·(|p − o|∞ + e + 1)` mm
    /// at most (`o` the corner of the skin's box, `e` its extent): about 3 µm for points near a hand.
    pub fn nearest_surface_point(&self, p: DVec3) -> Option<SurfaceHit> {
        struct One<'a>(&'a SkinQuery, DVec3);
        impl pulp::WithSimd for One<'_> {
            type Output = Option<SurfaceHit>;

            #[inline(always)]
            fn with_simd<S: pulp::Simd>(self, _simd: S) -> Option<SurfaceHit> {
                self.0.screened_nearest_surface_point(self.1)
            }
        }
        pulp::Arch::new().dispatch(One(self, p))
    }

    #[inline(always)]
    fn screened_nearest_surface_point(&self, p: DVec3) -> Option<SurfaceHit> {
        let grid = self.triangle_grid.as_ref()?;
        if !p.is_finite() {
            return None;
        }
        let g = (p - grid.origin).as_vec3();
        // what f32 rounding may move a distance by (mm), with a margin of about a hundred
        let slack = ((g.abs().max_element() as f64 + self.entries.extent + 1.0) * 6e-6) as f32;
        let mut scan = TriangleScan { entries: &self.entries, g, slack, nearest: f32::INFINITY, entry: usize::MAX };
        grid.search(p, &mut scan);
        // confirm in f64: a screened distance off by more than rounding (a triangle too thin for f32)
        // sends the query to the exact search
        let t = &self.triangles[*grid.items.get(scan.entry)? as usize];
        let q = closest_on_triangle(p, t.a, t.b, t.c);
        if (q.distance(p) - scan.nearest.sqrt() as f64).abs() <= slack as f64 {
            return Some(SurfaceHit { point: q, triangle: t.index });
        }
        self.nearest_surface_point_exact(p)
    }

    /// The nearest skin point of one point by exact f64 distances to every triangle the walk meets:
    /// the reference for the screened search and its fallback.
    fn nearest_surface_point_exact(&self, p: DVec3) -> Option<SurfaceHit> {
        let grid = self.triangle_grid.as_ref()?;
        let mut hit = None;
        grid.search(p, &mut |entries: std::ops::Range<usize>, mut best: f64| {
            for &i in &grid.items[entries] {
                let Some(t) = self.triangles.get(i as usize) else { continue };
                let q = closest_on_triangle(p, t.a, t.b, t.c);
                let d = q.distance_squared(p);
                if d < best {
                    best = d;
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
        let items = &self.vertex_grid.items;
        self.vertex_grid.search(p, &mut |entries: std::ops::Range<usize>, mut best: f64| {
            for &i in &items[entries] {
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

    fn query_of(vertices: Vec<DVec3>, triangles: Vec<[u32; 3]>) -> SkinQuery {
        let skinned = SkinnedMesh { vertices: vertices.clone(), transforms: Vec::new() };
        SkinQuery::new(&skinned, &TriangleMesh { vertices, triangles }).unwrap_or_else(|e| panic!("{e}"))
    }

    /// The screened search against exact f64 distances to every triangle, within the documented bound.
    fn check_against_brute_force(query: &SkinQuery, points: &[DVec3]) {
        let mut hits = Vec::new();
        query.nearest_surface_points(points, &mut hits);
        assert_eq!(hits.len(), points.len());
        let corner = query.triangle_grid.as_ref().map_or(DVec3::ZERO, |g| g.origin);
        for (p, hit) in points.iter().zip(&hits) {
            let brute = query
                .triangles
                .iter()
                .map(|t| closest_on_triangle(*p, t.a, t.b, t.c).distance(*p))
                .fold(f64::INFINITY, f64::min);
            let bound = 2.0 * 6e-6 * ((*p - corner).abs().max_element() + query.entries.extent + 1.0);
            let d = hit.point.distance(*p);
            assert!(d >= brute - 1e-9 && d <= brute + bound, "{p}: {d} vs {brute} (bound {bound})");
            let t = &query.triangles[hit.triangle as usize];
            assert!(closest_on_triangle(*p, t.a, t.b, t.c).distance(hit.point) < 1e-12);
        }
    }

    #[test]
    fn screened_search_agrees_with_exact_distances() {
        // a bumpy sheet of 2 × 24 × 24 triangles, and points above, below, beyond its edges and far off
        let n = 25;
        let height = |x: f64, y: f64| 3.0 * (x * 0.3).sin() * (y * 0.2).cos();
        let vertices: Vec<DVec3> = (0..n * n)
            .map(|k| {
                let (x, y) = ((k % n) as f64 * 2.0, (k / n) as f64 * 2.0);
                DVec3::new(x, y, 400.0 + height(x, y))
            })
            .collect();
        let mut triangles = Vec::new();
        for y in 0..n - 1 {
            for x in 0..n - 1 {
                let k = (y * n + x) as u32;
                triangles.push([k, k + 1, k + n as u32]);
                triangles.push([k + 1, k + n as u32 + 1, k + n as u32]);
            }
        }
        let query = query_of(vertices, triangles);
        let points: Vec<DVec3> = (0..2000)
            .map(|k| {
                let f = k as f64;
                let spread = if k % 10 == 0 { 400.0 } else { 60.0 };
                DVec3::new(
                    ((f * 0.618_034).fract() - 0.2) * spread,
                    ((f * 0.754_878).fract() - 0.2) * spread,
                    400.0 + ((f * 0.569_840).fract() - 0.5) * if k % 3 == 0 { 40.0 } else { 8.0 },
                )
            })
            .collect();
        check_against_brute_force(&query, &points);
    }

    #[test]
    fn degenerate_and_thin_triangles() {
        // a zero-area triangle (a repeated corner), a collinear one, a sliver, and a normal one
        let v = vec![
            DVec3::new(0.0, 0.0, 500.0),
            DVec3::new(10.0, 0.0, 500.0),
            DVec3::new(20.0, 0.0, 500.0),
            DVec3::new(10.0, 1e-7, 500.0),
            DVec3::new(0.0, 10.0, 505.0),
            DVec3::new(10.0, 10.0, 505.0),
        ];
        let query = query_of(v, vec![[0, 1, 1], [0, 1, 2], [0, 2, 3], [0, 4, 5]]);
        let points: Vec<DVec3> = (0..400)
            .map(|k| {
                let f = k as f64;
                DVec3::new(
                    (f * 0.618_034).fract() * 30.0 - 5.0,
                    (f * 0.754_878).fract() * 16.0 - 3.0,
                    495.0 + (f * 0.5698).fract() * 14.0,
                )
            })
            .collect();
        check_against_brute_force(&query, &points);
        // not finite: no answer
        assert_eq!(query.nearest_surface_point(DVec3::new(f64::NAN, 0.0, 0.0)), None);
    }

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
