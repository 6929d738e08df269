//! The multi-level tracker (§IV, Fig. 4): per frame, bottom-up,
//! 1. **skeletal level** — the contour fingertips against the model fingers' image-extremal outline
//!    points (a contour tip is where a finger's outline reaches furthest, which for a curled finger is
//!    not its anatomical tip), residuals in the image (mm at the model point's depth), the hand moved
//!    rigidly: five image points cannot say how twenty finger joints bend; with fewer than four tips
//!    paired, only shifted across the image (`rigid_min_tips`);
//! 2. **ellipsoid level** — finger-silhouette pixels against the nearest visible ellipsoid outline
//!    point (eq. 13 Jacobians through the point's segment), plus a *free-space* term: outline points
//!    that project where the depth map sees the desk are pulled to the nearest pixel that does not
//!    ([`crate::freespace`]); all joints free;
//! 3. **polygon level** — random surface samples against the nearest camera-facing skin vertex,
//!    point-to-plane, plus a *model-to-data depth* term: the skin's visible vertices (a coarse z-buffer)
//!    against the measured depth at their pixels; first rigidly, then all joints;
//!
//! each minimised by SCG from the level before, joint limits as SCG's box, every pairing re-drawn after
//! each SCG iteration. SCG runs on variables scaled to millimetres of motion (each angle times its lever
//! arm): on mixed millimetres and radians it needed 4–5 times the iterations. The levels accumulate
//! (earlier terms carried at `carry_weight`). A weak prior pulls toward the motion prediction
//! (constant velocity, damped by half).
//!
//! **Robust loss.** Every data term is Huber's (`huber_mm`, quadratic up to it, linear beyond), so
//! flying pixels, what the wrist cut left of a forearm, desk pixels at a touching fingertip and wrong
//! pairings pull with a bounded force. Fingertips further than `tip_gate_mm` (in the image) from every
//! model tip are not paired; the data→model terms never see the desk (segmented away) and the
//! model→data terms only pixels that stand above it.
//!
//! **Start and recovery.** Without a current pose (first frame, after a loss) the hand is initialised
//! from the segmented hand alone: the palm faces the typing surface's plane, its long axis from the
//! samples' centroid toward the mean of the fingertips (or the principal axis of the hand pointing
//! away from where the arm leaves the image; the reversed axis is tried only then), the wrist 0.45
//! hand lengths behind the centroid, fingers in a relaxed curl; yaw −20°, 0°, +20°. Each start is fitted
//! twice (first with a 4× wider fingertip gate), and the best [`Tracker::fit_score`] wins (data-to-model
//! distance plus 2 mm per fingertip the model does not explain). A tracked frame scoring above
//! `lost_error_mm` is re-initialised on the spot; the better is kept, and a frame still above it is
//! lost (the next one starts from scratch).

use std::time::Instant;

use glam::{DMat3, DVec2, DVec3};
use mlfm_features::{FeatureExtractor, FeatureParams, Features, SurfacePlane};
use mlfm_kinematics::{
    DOF_COUNT, Dof, Finger, HandFrames, HandPose, JointLimits, PinholeCamera, Segment, SegmentWrenches,
};
use mlfm_models::{
    HandModel, PosedEllipsoids, SilhouetteParams, SilhouettePoint, SkinQuery, SkinnedMesh, SurfaceHit,
    visible_silhouette_into,
};
use mlfm_scg::{Bounds, Control, Objective, Scg, ScgParams};

use crate::freespace::FreeSpace;

/// Settings of the [`Tracker`].
#[derive(Debug, Clone, PartialEq)]
pub struct TrackerParams {
    /// Feature extraction.
    pub features: FeatureParams,
    /// SCG iterations of the skeletal, ellipsoid and polygon levels.
    pub iterations: [usize; 3],
    /// Huber threshold of every data term (mm).
    pub huber_mm: f64,
    /// Measured fingertips further than this from every model fingertip are left unpaired (mm).
    pub tip_gate_mm: f64,
    /// Weight of the earlier levels' terms inside a later level ...
    pub carry_weight: f64,
    /// ... but of the fingertips in the polygon level: a contour tip only says where the finger's
    /// outline ends in the image, which the samples and the depth say better once they are near (a
    /// pressing finger's outline ends at its nail, not its tip).
    pub polygon_tip_weight: f64,
    /// Weight of the free-space term (model outline over pixels that see the desk) in levels 2 and 3.
    pub free_weight: f64,
    /// Free space is where the measurement lies less than this above the plane (mm; the
    /// segmentation's margin; 2 mm was tried and made the suite worse: desk noise became "hand").
    pub free_below_mm: f64,
    /// Weight of the model-to-data depth term (visible skin vs the measured depth) in level 3.
    pub depth_weight: f64,
    /// Temporal prior: mm² per rad² on the joint angles, per mm² on the translation, and mm² per rad²
    /// on the global rotation.
    pub prior: [f64; 3],
    /// A tracked frame scoring this many times the stream's median of the last 15 frames (and above
    /// 2 mm) is suspicious: a re-initialisation competes with it.
    pub suspicious_ratio: f64,
    /// `(ratio, frames)`: this many tracked frames in a row scoring more than `ratio` times the
    /// stream's median (and above 1 mm) are suspicious too: a track that went wrong gradually, or
    /// by less than `suspicious_ratio`, is tried against a restart before the median of the last 15
    /// frames takes the worse scores for usual. The count starts again after each restart tried.
    /// `frames` 0: off.
    pub degraded: (f64, usize),
    /// The motion prediction adds this fraction of the last frame-to-frame change of the hand's
    /// pose (its position and orientation) ...
    pub velocity_damping: f64,
    /// ... and this fraction of the fingers' joint angles': a finger's stroke reverses within a few
    /// frames (down to the key, back up), so its last change foretells the next less than the hand's
    /// glides do (docs/TRACKER.md, "The motion prediction").
    pub finger_velocity_damping: f64,
    /// A frame whose mean data-to-model distance exceeds this (mm) is re-initialised / lost.
    pub lost_error_mm: f64,
    /// A re-initialisation replaces a suspicious tracked pose only if its data-to-model distance
    /// (without the fingertip term) is at most this much (mm) above the tracked pose's: a restart
    /// that explains more fingertips but fits the depth worse has explained false tips.
    pub restart_depth_margin_mm: f64,
    /// Fewer hand pixels than this: no hand in the frame.
    pub min_hand_pixels: usize,
    /// The ellipsoid level matches the whole hand outline (except where it touches the image border)
    /// instead of the finger silhouettes between clefts only.
    pub whole_contour: bool,
    /// Contour fingertips whose outline borders unknown depth instead of measured background
    /// ([`mlfm_features::Fingertip::backed`]) are not fitted to: the finger may go on under the
    /// unmeasured pixels. They still count as fingers seen in the score and the starts
    /// (docs/TRACKER.md).
    pub backed_tips_only: bool,
    /// Fingertips paired at their outline's end ([`mlfm_features::Fingertip::outline_end`]: past an
    /// unmeasured rim, the middle of it) instead of at their contour pixel — for depth that loses a
    /// rim of every fingertip, such as mlfm-ranging's colour-stripe decoding (docs/TRACKER.md).
    pub tips_at_outline_end: bool,
    /// Weight of a prior tying each finger's DIP flexion to two thirds of its PIP flexion (mm² per
    /// rad²; the coupling of natural flexion, Rijpkema & Girard 1991, Lee & Kunii 1995): where a
    /// pressing finger's distal phalanx hides under its middle one, nothing else says how it bends
    /// (docs/TRACKER.md). 0: none.
    pub dip_pip_coupling: f64,
    /// Weight of a prior keeping each finger's CMC twist near its rest (mm² per rad²): in typing the
    /// metacarpals hardly rotate, and without it a curled little finger is fitted with a twisted
    /// metacarpal and an abducted MCP instead of a flexed one (docs/TRACKER.md). 0: none.
    pub cmc_twist_prior: f64,
    /// Pair every surface sample with its nearest front-facing vertex by a full search at every
    /// re-pairing. Off (the default), a sample walks the mesh from its last vertex to the nearest
    /// front-facing vertex around it after a fit's first pairing, and only samples left farther than
    /// the Huber radius, or whose vertex turned away, are searched again (docs/TRACKER.md).
    pub exact_surface_pairs: bool,
    /// Fit the polygon level once more from the other bend of the most curled finger among
    /// straighter ones whose tip no measured fingertip explains (its MCP instead of its PIP and DIP,
    /// which look the same from the camera when the tip hides under the finger), keeping the better
    /// score (docs/TRACKER.md).
    pub refit_hidden_finger: bool,
    /// The skeletal level moves the hand rigidly only when at least this many fingertips are paired;
    /// with fewer it only shifts the hand across the image (its distance from the camera and its
    /// rotation kept): from three points' image positions a rigid pose is the perspective-three-point
    /// problem, as many equations as unknowns and up to four solutions, and with contour tips a few
    /// pixels off the fit flew to one of them (docs/TRACKER.md). 0: always rigid.
    pub rigid_min_tips: usize,
    /// The skeletal level holds each paired tip's distance along its camera ray where the level
    /// started: two image coordinates per tip do not say how far it is, and a rigid fit to them alone
    /// slid good starts along the rays (from starts 1.9 mm off along them, 13.9 mm after 16
    /// iterations; docs/TRACKER.md).
    pub skeletal_holds_depth: bool,
    /// Within the segmentation's band over the plane (`features.segment.above_plane_mm`) the depth
    /// map cannot tell a fingertip from the surface: a model point over a band pixel, less than the
    /// band plus this much above the measured point, is not pulled out of it as free space and is
    /// paired with its depth like a hand pixel (mm: the sensor's noise, about 3 σ at 0.5 m). 0: band
    /// pixels are free space and have no depth for the model.
    pub band_noise_mm: f64,
}

impl Default for TrackerParams {
    fn default() -> Self {
        TrackerParams {
            features: FeatureParams::default(),
            iterations: [25, 15, 20],
            huber_mm: 5.0,
            tip_gate_mm: 40.0,
            carry_weight: 0.3,
            polygon_tip_weight: 0.1,
            free_weight: 1.0,
            depth_weight: 1.0,
            free_below_mm: 5.0,
            prior: [1.0, 0.0, 2.0],
            lost_error_mm: 8.0,
            restart_depth_margin_mm: 1.0,
            velocity_damping: 0.5,
            finger_velocity_damping: 0.35,
            suspicious_ratio: 2.5,
            degraded: (1.5, 3),
            min_hand_pixels: 1500,
            whole_contour: false,
            backed_tips_only: true,
            tips_at_outline_end: false,
            dip_pip_coupling: 30.0,
            cmc_twist_prior: 30.0,
            exact_surface_pairs: false,
            refit_hidden_finger: true,
            rigid_min_tips: 4,
            skeletal_holds_depth: true,
            band_noise_mm: 3.0,
        }
    }
}

/// What happened to a frame.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum FrameStatus {
    /// Fitted from the previous frame.
    Tracked,
    /// Fitted from a fresh initialisation (first frame or after a loss).
    Initialised,
    /// Tracking failed in this frame and a fresh initialisation did better.
    Recovered,
    /// A fit was made but its error is above `lost_error_mm`.
    Lost,
    /// No hand found.
    NoHand,
}

impl FrameStatus {
    /// Lower-case name.
    pub fn name(self) -> &'static str {
        match self {
            FrameStatus::Tracked => "tracked",
            FrameStatus::Initialised => "initialised",
            FrameStatus::Recovered => "recovered",
            FrameStatus::Lost => "lost",
            FrameStatus::NoHand => "no hand",
        }
    }
}

/// The outcome of one frame.
#[derive(Debug, Clone)]
pub struct FrameFit {
    /// The fitted pose (`None` without a hand).
    pub pose: Option<HandPose>,
    /// Its fingertips thumb..little.
    pub fingertips: Option<[DVec3; 5]>,
    /// Mean distance of the surface samples to the fitted skin surface (mm).
    pub error_mm: Option<f64>,
    /// The fit's [`Tracker::fit_score`] (mm).
    pub score: Option<f64>,
    /// What happened.
    pub status: FrameStatus,
    /// Milliseconds per stage: features, skeletal, ellipsoid, polygon, total.
    pub ms: [(&'static str, f64); 5],
    /// The objective after each SCG iteration of each level (the last fit made).
    pub traces: [Vec<f64>; 3],
    /// The features of the frame.
    pub features: Features,
}

/// Which terms an objective evaluation includes, and their weights.
#[derive(Debug, Clone, Copy)]
struct Weights {
    tips: f64,
    silhouette: f64,
    surface: f64,
    free: f64,
    depth: f64,
}

/// A measured silhouette pixel paired with a model outline point.
#[derive(Debug, Clone, Copy)]
struct SilPair {
    segment: Segment,
    local: DVec3,
    /// The measured point in 3D, when known (fingertips): the residual is then the full 3D one.
    point: Option<DVec3>,
    /// (u − cx)/fx, (v − cy)/fy of the measured pixel.
    ray: DVec2,
}

/// The multi-level objective.
struct MultiLevel<'a> {
    model: &'a HandModel,
    camera: &'a PinholeCamera,
    weights: Weights,
    huber: f64,
    tips: Vec<(Finger, (DVec2, Option<DVec3>))>,
    tip_pairs: Vec<SilPair>,
    /// Per tip (in `tips`' order), the depth its model point had at the first pairing, when the
    /// tips' depths are held (the skeletal level: image positions do not say how far a tip is).
    tip_depths: Option<Vec<f64>>,
    /// Whether the tips' depths are held (set by the skeletal level when asked).
    hold_tip_depths: bool,
    /// See [`TrackerParams::band_noise_mm`].
    band_noise_mm: f64,
    sil_pixels: &'a [DVec2],
    sil_pairs: Vec<SilPair>,
    free_space: &'a FreeSpace,
    free_pairs: Vec<SilPair>,
    samples: &'a [DVec3],
    /// (vertex, its unit outward normal at pairing time) per sample.
    surface_pairs: Vec<(u32, DVec3)>,
    /// The frame's depth and typing surface, for the model-to-data depth term.
    depth: &'a [u16],
    plane: Option<SurfacePlane>,
    above_plane_mm: f64,
    /// (vertex, measured depth at its pixel) of the skin's visible vertices over the hand.
    depth_pairs: Vec<(u32, f64)>,
    zbuffer: Vec<(f32, u32)>,
    normals: Vec<DVec3>,
    front_vertices: Vec<DVec3>,
    front_index: Vec<u32>,
    prediction: HandPose,
    prior: [f64; DOF_COUNT],
    /// Weight of the DIP–PIP coupling prior (mm² per rad²; [`TrackerParams::dip_pip_coupling`]).
    coupling: f64,
    /// Weight of the CMC twist prior (mm² per rad²; [`TrackerParams::cmc_twist_prior`]).
    twist_prior: f64,
    /// The skin's vertex neighbours, for the samples' walk to their nearest vertex (none: exact pairing
    /// every time).
    adjacency: Option<&'a VertexRows>,
    /// The triangles around each vertex, for the normals (`None`: scattered from every triangle).
    incidence: Option<&'a VertexRows>,
    /// Normals scratch: each triangle's (unnormalised) normal.
    triangle_normals: Vec<DVec3>,
    /// Re-pairing scratch: the samples to pair by a full search.
    exact_samples: Vec<usize>,
    /// +1 when the skin's triangles wind outward, −1 inward (skinning keeps it: from the rest mesh)
    orientation: f64,
    frames: HandFrames,
    skinned: SkinnedMesh,
    /// Whether every vertex of `skinned` is at `state` (else only `paired_vertices` are).
    skin_complete: bool,
    /// The vertices the value and the gradient read (the surface and depth pairs'), set at each
    /// re-pairing; between re-pairings only these are skinned.
    paired_vertices: Option<Vec<u32>>,
    ellipsoids: PosedEllipsoids,
    outline: Vec<SilhouettePoint>,
    grid: PixelGrid,
    /// The state `frames` and `skinned` were computed for (NaN before the first [`MultiLevel::set`]).
    state: [f64; DOF_COUNT],
}

/// Lists of items per vertex in compressed rows: vertex `k`'s items are `items[starts[k]..starts[k + 1]]`.
#[derive(Debug, Clone, Default)]
struct VertexRows {
    starts: Vec<u32>,
    items: Vec<u32>,
}

impl VertexRows {
    /// From (vertex, item) pairs sorted by vertex, every vertex below `vertices`.
    fn from_sorted(vertices: usize, pairs: Vec<(u32, u32)>) -> VertexRows {
        let mut starts = vec![0u32; vertices + 1];
        for (a, _) in &pairs {
            starts[*a as usize + 1] += 1;
        }
        for i in 0..vertices {
            starts[i + 1] += starts[i];
        }
        VertexRows { starts, items: pairs.into_iter().map(|(_, b)| b).collect() }
    }

    /// Each vertex's neighbours along the mesh's edges, once each.
    fn adjacency(vertices: usize, triangles: &[[u32; 3]]) -> VertexRows {
        let mut pairs: Vec<(u32, u32)> = Vec::with_capacity(triangles.len() * 6);
        for t in triangles {
            for (a, b) in [(t[0], t[1]), (t[1], t[2]), (t[2], t[0])] {
                pairs.push((a, b));
                pairs.push((b, a));
            }
        }
        pairs.retain(|(a, b)| (*a as usize) < vertices && (*b as usize) < vertices);
        pairs.sort_unstable();
        pairs.dedup();
        VertexRows::from_sorted(vertices, pairs)
    }

    /// The triangles around each vertex in increasing order, a triangle that names a vertex twice
    /// listed twice: summing their normals in this order gives what adding each triangle's normal to
    /// its corners does, bit for bit.
    fn incidence(vertices: usize, triangles: &[[u32; 3]]) -> VertexRows {
        let mut pairs: Vec<(u32, u32)> = Vec::with_capacity(triangles.len() * 3);
        for (i, t) in triangles.iter().enumerate() {
            pairs.extend(t.iter().filter(|k| (**k as usize) < vertices).map(|k| (*k, i as u32)));
        }
        // stable: each vertex's triangles stay in increasing order
        pairs.sort_by_key(|p| p.0);
        VertexRows::from_sorted(vertices, pairs)
    }

    fn row(&self, k: usize) -> &[u32] {
        match (self.starts.get(k), self.starts.get(k + 1)) {
            (Some(&a), Some(&b)) => &self.items[a as usize..b as usize],
            _ => &[],
        }
    }
}

/// Image points bucketed in square cells, for exact nearest-point queries: the query's own cell, then
/// rings of cells around it whose boxes lie nearer than the best so far, until every cell not yet
/// searched lies farther.
#[derive(Debug, Clone, Default)]
struct PixelGrid {
    origin: DVec2,
    cols: usize,
    rows: usize,
    /// start of each cell's run in `cell_points` (len cells + 1)
    starts: Vec<u32>,
    /// the points in cell order (in their original order within a cell)
    cell_points: Vec<DVec2>,
    /// the original index of each of `cell_points`
    cell_ids: Vec<u32>,
    /// building scratch: the present points with their index and cell
    scratch: Vec<(DVec2, u32, u32)>,
    fill: Vec<u32>,
}

impl PixelGrid {
    const CELL: f64 = 16.0;

    /// Indexes the present points (`None` entries are skipped but keep their index).
    fn build(&mut self, points: impl Iterator<Item = Option<DVec2>>) {
        self.scratch.clear();
        self.scratch
            .extend(points.enumerate().filter_map(|(i, p)| p.filter(|p| p.is_finite()).map(|p| (p, i as u32, 0))));
        let (mut lo, mut hi) = (DVec2::splat(f64::INFINITY), DVec2::splat(f64::NEG_INFINITY));
        for (p, _, _) in &self.scratch {
            lo = lo.min(*p);
            hi = hi.max(*p);
        }
        self.starts.clear();
        self.cell_points.clear();
        self.cell_ids.clear();
        if self.scratch.is_empty() {
            self.cols = 0;
            self.rows = 0;
            return;
        }
        self.origin = lo;
        self.cols = (((hi.x - lo.x) / Self::CELL) as usize + 1).min(4096);
        self.rows = (((hi.y - lo.y) / Self::CELL) as usize + 1).min(4096);
        self.starts.resize(self.cols * self.rows + 1, 0);
        for (p, _, cell) in &mut self.scratch {
            let c = (((p.x - lo.x) / Self::CELL) as usize).min(self.cols - 1);
            let r = (((p.y - lo.y) / Self::CELL) as usize).min(self.rows - 1);
            *cell = (r * self.cols + c) as u32;
            self.starts[*cell as usize + 1] += 1;
        }
        for i in 1..self.starts.len() {
            self.starts[i] += self.starts[i - 1];
        }
        self.fill.clear();
        self.fill.extend_from_slice(&self.starts);
        self.cell_points.resize(self.scratch.len(), DVec2::ZERO);
        self.cell_ids.resize(self.scratch.len(), 0);
        for (p, i, cell) in &self.scratch {
            let at = &mut self.fill[*cell as usize];
            self.cell_points[*at as usize] = *p;
            self.cell_ids[*at as usize] = *i;
            *at += 1;
        }
    }

    /// The original index of the point nearest `q` (the first of equally near ones in a cell).
    fn nearest(&self, q: DVec2) -> Option<usize> {
        if self.cell_points.is_empty() {
            return None;
        }
        let rel = (q - self.origin) / Self::CELL;
        let (cols, rows) = (self.cols as i64, self.rows as i64);
        // the cell nearest q (q may lie outside the grid)
        let c0 = (rel.x.floor() as i64).clamp(0, cols - 1);
        let r0 = (rel.y.floor() as i64).clamp(0, rows - 1);
        let (ox, oy) = (self.origin.x, self.origin.y);
        let (mut best, mut best_at) = (f64::INFINITY, usize::MAX);
        // scans cell (c, r) unless the grid ends there or its box lies farther than the best so far
        let scan = |c: i64, r: i64, best: &mut f64, best_at: &mut usize| {
            if r < 0 || c < 0 || r >= rows || c >= cols {
                return;
            }
            let (x0, y0) = (ox + c as f64 * Self::CELL, oy + r as f64 * Self::CELL);
            let dx = (x0 - q.x).max(q.x - (x0 + Self::CELL)).max(0.0);
            let dy = (y0 - q.y).max(q.y - (y0 + Self::CELL)).max(0.0);
            if dx * dx + dy * dy > *best {
                return;
            }
            let cell = r as usize * self.cols + c as usize;
            let run = self.starts[cell] as usize..self.starts[cell + 1] as usize;
            for (k, p) in run.clone().zip(&self.cell_points[run]) {
                let d = p.distance_squared(q);
                if d < *best {
                    (*best, *best_at) = (d, k);
                }
            }
        };
        scan(c0, r0, &mut best, &mut best_at);
        for ring in 1..=cols.max(rows) {
            // the distance from q to the cells beyond the previous ring, on the sides where the grid
            // goes on: nothing there can be nearer
            let reach = ring - 1;
            let mut beyond = f64::INFINITY;
            if c0 - reach > 0 {
                beyond = beyond.min(q.x - (ox + (c0 - reach) as f64 * Self::CELL));
            }
            if c0 + reach < cols - 1 {
                beyond = beyond.min(ox + (c0 + reach + 1) as f64 * Self::CELL - q.x);
            }
            if r0 - reach > 0 {
                beyond = beyond.min(q.y - (oy + (r0 - reach) as f64 * Self::CELL));
            }
            if r0 + reach < rows - 1 {
                beyond = beyond.min(oy + (r0 + reach + 1) as f64 * Self::CELL - q.y);
            }
            if beyond == f64::INFINITY || best <= beyond * beyond {
                break;
            }
            for c in c0 - ring..=c0 + ring {
                scan(c, r0 - ring, &mut best, &mut best_at);
                scan(c, r0 + ring, &mut best, &mut best_at);
            }
            for r in r0 - ring + 1..r0 + ring {
                scan(c0 - ring, r, &mut best, &mut best_at);
                scan(c0 + ring, r, &mut best, &mut best_at);
            }
        }
        self.cell_ids.get(best_at).map(|i| *i as usize)
    }
}

/// Mean of points (zero for none).
fn centroid(points: &[DVec3]) -> DVec3 {
    points.iter().copied().sum::<DVec3>() / points.len().max(1) as f64
}

/// The first segment of a finger (its metacarpal), whose outline is the palm's.
fn first_segment(finger: Finger) -> Segment {
    Segment::ALL[1 + if finger == Finger::Thumb { 0 } else { 4 * finger.index() - 1 }]
}

/// What one frame gives the objective.
struct FrameData<'a> {
    sil_pixels: &'a [DVec2],
    free_space: &'a FreeSpace,
    samples: &'a [DVec3],
    depth: &'a [u16],
    plane: Option<SurfacePlane>,
    above_plane_mm: f64,
}

impl<'a> MultiLevel<'a> {
    /// An objective over one frame's data, pairings empty until the first [`MultiLevel::repair`].
    #[allow(clippy::too_many_arguments)]
    fn new(
        model: &'a HandModel,
        camera: &'a PinholeCamera,
        data: FrameData<'a>,
        weights: Weights,
        huber: f64,
        tips: &[(Finger, (DVec2, Option<DVec3>))],
        prediction: HandPose,
        prior: [f64; DOF_COUNT],
    ) -> MultiLevel<'a> {
        MultiLevel {
            model,
            camera,
            weights,
            huber,
            tips: tips.to_vec(),
            tip_pairs: Vec::new(),
            tip_depths: None,
            hold_tip_depths: false,
            band_noise_mm: 0.0,
            sil_pixels: data.sil_pixels,
            sil_pairs: Vec::new(),
            free_space: data.free_space,
            free_pairs: Vec::new(),
            samples: data.samples,
            surface_pairs: Vec::new(),
            depth: data.depth,
            plane: data.plane,
            above_plane_mm: data.above_plane_mm,
            depth_pairs: Vec::new(),
            zbuffer: Vec::new(),
            normals: Vec::new(),
            front_vertices: Vec::new(),
            front_index: Vec::new(),
            prediction,
            prior,
            coupling: 0.0,
            twist_prior: 0.0,
            orientation: model.skin.rest.volume().signum(),
            adjacency: None,
            incidence: None,
            triangle_normals: Vec::new(),
            exact_samples: Vec::new(),
            frames: HandFrames::default(),
            skinned: SkinnedMesh::default(),
            skin_complete: false,
            paired_vertices: None,
            ellipsoids: PosedEllipsoids::default(),
            outline: Vec::new(),
            grid: PixelGrid::default(),
            state: [f64::NAN; DOF_COUNT],
        }
    }
}

fn distal(finger: Finger) -> Segment {
    Segment::ALL[match finger {
        Finger::Thumb => 3,
        f => 3 + 4 * f.index(),
    }]
}

impl MultiLevel<'_> {
    fn set(&mut self, x: &[f64]) {
        // SCG asks for the value and the gradient at one point in separate calls, and again after each
        // re-pairing: the frames and the skin depend on the state alone
        if self.state.as_slice() == x {
            return;
        }
        let mut pose = HandPose::default();
        pose.0.copy_from_slice(x);
        self.model.kinematics.forward_into(&pose, &mut self.frames);
        if self.weights.surface > 0.0 || self.weights.depth > 0.0 {
            match &self.paired_vertices {
                Some(paired) => self.model.skin.skin_vertices_into(&self.frames, paired, &mut self.skinned),
                None => self.model.skin.skin_into(&self.frames, &mut self.skinned),
            }
            self.skin_complete = self.paired_vertices.is_none();
        }
        self.state = pose.0;
    }

    /// Huber cost and its derivative over e (divided by e: the factor on the residual vector).
    fn rho(&self, e: f64) -> (f64, f64) {
        let h = self.huber;
        if e <= h { (e * e, 2.0) } else { (2.0 * h * e - h * h, 2.0 * h / e.max(1e-12)) }
    }

    /// Re-pairs the fingertips, the silhouette pixels and the surface samples at the current state.
    fn repair(&mut self) {
        if (self.weights.surface > 0.0 || self.weights.depth > 0.0) && !self.skin_complete {
            // the pairing looks at the whole skin
            self.model.skin.skin_into(&self.frames, &mut self.skinned);
            self.skin_complete = true;
        }
        let need_outline = (self.weights.tips > 0.0 && !self.tips.is_empty())
            || (self.weights.silhouette > 0.0 && !self.sil_pixels.is_empty())
            || self.weights.free > 0.0;
        if need_outline {
            self.model.ellipsoids.pose_into(&self.frames, &mut self.ellipsoids);
            visible_silhouette_into(&self.ellipsoids, self.camera, &SilhouetteParams::default(), &mut self.outline);
        }
        if self.weights.free > 0.0 {
            // every visible outline point over free space is pulled to the nearest occupied pixel
            self.free_pairs.clear();
            for o in &self.outline {
                // over the band the surface may be the finger's own last millimetres
                if let (Some(plane), Some((_, h))) = (self.plane, self.measured_at(o.pixel))
                    && self.within_band(plane.height(o.position), h)
                {
                    continue;
                }
                if let Some(q) = self.free_space.nearest_occupied(o.pixel) {
                    let ray =
                        DVec2::new((q.x - self.camera.cx) / self.camera.fx, (q.y - self.camera.cy) / self.camera.fy);
                    self.free_pairs.push(SilPair { segment: o.segment, local: o.local, ray, point: None });
                }
            }
        }
        let c = self.camera;
        let to_pixel = |q: &DVec2| DVec2::new(q.x * c.fx + c.cx, q.y * c.fy + c.cy);
        if self.weights.tips > 0.0 {
            // a contour fingertip is where the finger's outline reaches furthest along the finger in the
            // image, which for a curled finger is not the anatomical tip: pair with that outline point
            self.tip_pairs.clear();
            for (finger, q) in &self.tips {
                let tip = self.frames.fingertip(*finger);
                let base = self.frames.camera_from(Segment::ALL[first_segment(*finger).index() + 1]).translation;
                let dir = (c.project(tip) - c.project(base)).normalize_or_zero();
                let best = self
                    .outline
                    .iter()
                    .filter(|o| o.segment.finger() == Some(*finger) && o.segment != first_segment(*finger))
                    .max_by(|a, b| a.pixel.dot(dir).total_cmp(&b.pixel.dot(dir)));
                let pair = match best {
                    Some(o) if o.pixel.dot(dir) > c.project(tip).dot(dir) - 15.0 => {
                        SilPair { segment: o.segment, local: o.local, ray: q.0, point: None }
                    }
                    _ => SilPair {
                        segment: distal(*finger),
                        local: self.frames.to_local(distal(*finger), tip),
                        ray: q.0,
                        point: None,
                    },
                };
                self.tip_pairs.push(pair);
            }
            if self.hold_tip_depths {
                // each tip's depth where its model point was at the level's first pairing: the residual
                // is then the image offset at that depth plus the point's move along its ray
                let depths = match self.tip_depths.take() {
                    Some(d) if d.len() == self.tip_pairs.len() => d,
                    _ => self.tip_pairs.iter().map(|p| self.frames.point(p.segment, p.local).z).collect(),
                };
                for (p, z) in self.tip_pairs.iter_mut().zip(&depths) {
                    p.point = Some(DVec3::new(p.ray.x * z, p.ray.y * z, *z));
                }
                self.tip_depths = Some(depths);
            }
        }
        if self.weights.silhouette > 0.0 && !self.sil_pixels.is_empty() {
            self.sil_pairs.clear();
            self.grid.build(self.outline.iter().map(|o| (o.segment != Segment::Palm).then_some(o.pixel)));
            for q in self.sil_pixels {
                if let Some(i) = self.grid.nearest(to_pixel(q)) {
                    let b = &self.outline[i];
                    self.sil_pairs.push(SilPair { segment: b.segment, local: b.local, ray: *q, point: None });
                }
            }
        }
        if self.weights.surface > 0.0 && !self.samples.is_empty() {
            // only the skin facing the camera can have produced a depth sample; each sample pairs with
            // the nearest such vertex and costs its distance to the vertex's tangent plane (point to
            // plane: the vertex spacing leaves no bias and the surface can slide under the samples)
            self.compute_normals();
            let front = |k: usize, v: &[DVec3], n: &[DVec3]| n[k].dot(v[k]) < 0.0;
            // after the first pairing of a fit each sample walks the mesh from its last vertex to the
            // nearest front-facing one around it (the pose moves little between re-pairings); the
            // samples whose vertex no longer faces the camera, or that are left beyond the Huber
            // radius, are paired by a full search
            let mut exact = std::mem::take(&mut self.exact_samples);
            exact.clear();
            if let (Some(adjacency), true) = (self.adjacency, self.surface_pairs.len() == self.samples.len()) {
                let (v, n) = (&self.skinned.vertices, &self.normals);
                for (i, s) in self.samples.iter().enumerate() {
                    let mut k = self.surface_pairs[i].0 as usize;
                    if !front(k, v, n) {
                        exact.push(i);
                        continue;
                    }
                    let mut d = v[k].distance_squared(*s);
                    loop {
                        let mut next = k;
                        for &m in adjacency.row(k) {
                            let m = m as usize;
                            let dm = v[m].distance_squared(*s);
                            if dm < d && front(m, v, n) {
                                (d, next) = (dm, m);
                            }
                        }
                        if next == k {
                            break;
                        }
                        k = next;
                    }
                    if d > self.huber * self.huber {
                        exact.push(i);
                    }
                    self.surface_pairs[i] = (k as u32, n[k].normalize_or_zero());
                }
            } else {
                self.surface_pairs.clear();
                self.surface_pairs.resize(self.samples.len(), (0, DVec3::ZERO));
                exact.extend(0..self.samples.len());
            }
            if !exact.is_empty() {
                self.front_index.clear();
                self.front_vertices.clear();
                for (k, p) in self.skinned.vertices.iter().enumerate() {
                    if front(k, &self.skinned.vertices, &self.normals) {
                        self.front_index.push(k as u32);
                        self.front_vertices.push(*p);
                    }
                }
                if exact.len() <= BRUTE_FORCE_SAMPLES && !self.front_vertices.is_empty() {
                    // a few samples: a scan of the front vertices costs less than indexing them
                    for &i in &exact {
                        let s = self.samples[i];
                        let mut best = (f64::INFINITY, 0usize);
                        for (j, p) in self.front_vertices.iter().enumerate() {
                            let d = p.distance_squared(s);
                            if d < best.0 {
                                best = (d, j);
                            }
                        }
                        let k = self.front_index[best.1];
                        self.surface_pairs[i] = (k, self.normals[k as usize].normalize_or_zero());
                    }
                } else if let Ok(query) = SkinQuery::vertices_only(&self.front_vertices) {
                    for &i in &exact {
                        let k = self.front_index[query.nearest_vertex(self.samples[i]) as usize];
                        self.surface_pairs[i] = (k, self.normals[k as usize].normalize_or_zero());
                    }
                } else {
                    self.surface_pairs.clear();
                }
            }
            self.exact_samples = exact;
        }
        if self.weights.depth > 0.0 {
            self.pair_depth();
        }
        if self.weights.surface > 0.0 || self.weights.depth > 0.0 {
            let mut paired = self.paired_vertices.take().unwrap_or_default();
            paired.clear();
            paired.extend(self.surface_pairs.iter().map(|p| p.0).chain(self.depth_pairs.iter().map(|p| p.0)));
            self.paired_vertices = Some(paired);
        }
    }

    /// The model point of a pair and its residual: 3D when the measured point is known, else lateral
    /// (mm at the model point's depth, z = 0).
    fn residual(&self, pair: &SilPair) -> (DVec3, DVec3) {
        let q = self.frames.point(pair.segment, pair.local);
        match pair.point {
            Some(m) => (q, q - m),
            None => (q, DVec3::new(q.x - pair.ray.x * q.z, q.y - pair.ray.y * q.z, 0.0)),
        }
    }

    fn pairs_value(&self, pairs: &[SilPair]) -> f64 {
        pairs.iter().map(|p| self.rho(self.residual(p).1.length()).0).sum::<f64>() / pairs.len().max(1) as f64
    }

    fn pairs_gradient(&self, pairs: &[SilPair], weight: f64, wrenches: &mut SegmentWrenches) {
        let scale = weight / pairs.len().max(1) as f64;
        for pair in pairs {
            let (q, r) = self.residual(pair);
            let (_, d) = self.rho(r.length());
            // d|r|²/dq: the lateral residual's depends on q.z through the ray
            let dq = match pair.point {
                Some(_) => r,
                None => DVec3::new(r.x, r.y, -pair.ray.x * r.x - pair.ray.y * r.y),
            } * (d * scale);
            wrenches.add(pair.segment, q, dq);
        }
    }

    /// Outward vertex normals of the skinned mesh into `normals`: the sum of the normals of the
    /// triangles around each vertex (area-weighted), not normalised — the front test needs only their
    /// sign; the pairs normalise the few they keep.
    fn compute_normals(&mut self) {
        let v = &self.skinned.vertices;
        let tris = &self.model.skin.rest.triangles;
        self.normals.clear();
        let orientation = self.orientation;
        if let Some(incidence) = self.incidence.filter(|i| i.starts.len() == v.len() + 1) {
            // each triangle's normal once, then gathered per vertex (no scattered read-modify-write)
            self.triangle_normals.clear();
            self.triangle_normals.extend(tris.iter().map(|t| {
                let [a, b, c] = t.map(|k| v.get(k as usize).copied().unwrap_or(DVec3::ZERO));
                (b - a).cross(c - a)
            }));
            let normals = &self.triangle_normals;
            self.normals.extend((0..v.len()).map(|k| {
                let mut n = DVec3::ZERO;
                for &t in incidence.row(k) {
                    n += normals[t as usize];
                }
                n * orientation
            }));
            return;
        }
        self.normals.resize(v.len(), DVec3::ZERO);
        for t in tris {
            let [a, b, c] = t.map(|k| v[k as usize]);
            let n = (b - a).cross(c - a);
            for k in t {
                self.normals[*k as usize] += n;
            }
        }
        for n in &mut self.normals {
            *n *= orientation;
        }
    }

    /// The depth measured at the pixel `pixel` falls in (pixel centres at whole coordinates) and the
    /// height of that point over the plane, if there is a measurement and a plane.
    fn measured_at(&self, pixel: DVec2) -> Option<(f64, f64)> {
        let (plane, c) = (self.plane?, self.camera);
        if !(pixel.x >= -0.5 && pixel.y >= -0.5) {
            return None;
        }
        let (u, row) = ((pixel.x + 0.5) as usize, (pixel.y + 0.5) as usize);
        if u >= c.width || row >= c.height {
            return None;
        }
        let d = self.depth.get(row * c.width + u).copied().unwrap_or(0) as f64;
        (d > 0.0).then(|| (d, plane.height(c.unproject(u as f64, row as f64, d))))
    }

    /// Whether a model point `model_height` over the plane may be what a pixel measured at `measured`
    /// sees although the segmentation gave it to the surface: the measured point inside the band over
    /// the plane, the model point less than the band plus `band_noise_mm` above it (the finger's own
    /// lowest millimetres).
    fn within_band(&self, model_height: f64, measured: f64) -> bool {
        self.band_noise_mm > 0.0
            && measured <= self.above_plane_mm
            && model_height - measured < self.above_plane_mm + self.band_noise_mm
    }

    /// Signed distance of a sample to its vertex's tangent plane.
    fn plane_residual(&self, sample: DVec3, pair: &(u32, DVec3)) -> f64 {
        pair.1.dot(self.skinned.vertices[pair.0 as usize] - sample)
    }

    /// Model-to-data depth pairs: the skin's vertices that face the camera and are nearest in their
    /// 4×4-pixel cell (a coarse z-buffer), over pixels that see the hand (a measurement standing above
    /// the plane), each with the measured depth there. This is the direction the samples lack: where the
    /// model is, the measurement must agree.
    fn pair_depth(&mut self) {
        const CELL: usize = 8;
        let c = self.camera;
        if self.weights.surface <= 0.0 {
            self.compute_normals();
        }
        let v = &self.skinned.vertices;
        let (gw, gh) = (c.width.div_ceil(CELL), c.height.div_ceil(CELL));
        self.zbuffer.clear();
        self.zbuffer.resize(gw * gh, (f32::INFINITY, u32::MAX));
        for (k, p) in v.iter().enumerate() {
            if p.z <= 1.0 {
                continue;
            }
            let px = c.project(*p);
            if px.x < 0.0 || px.y < 0.0 || px.x >= c.width as f64 || px.y >= c.height as f64 {
                continue;
            }
            // (through i64: one conversion instruction, where one to usize takes several)
            let cell = (px.y as i64 as usize / CELL) * gw + px.x as i64 as usize / CELL;
            // the nearest front-facing vertex of each cell (the facing test only for a nearer one)
            if (p.z as f32) < self.zbuffer[cell].0 && self.normals[k].dot(*p) < 0.0 {
                self.zbuffer[cell] = (p.z as f32, k as u32);
            }
        }
        self.depth_pairs.clear();
        let Some(plane) = self.plane else { return };
        for (z, k) in &self.zbuffer {
            if *k == u32::MAX {
                continue;
            }
            if !z.is_finite() {
                continue;
            }
            let Some((d, h)) = self.measured_at(c.project(v[*k as usize])) else { continue };
            if h > self.above_plane_mm || self.within_band(plane.height(v[*k as usize]), h) {
                self.depth_pairs.push((*k, d));
            }
        }
    }

    fn prior_value(&self, x: &[f64]) -> f64 {
        let temporal: f64 =
            x.iter().zip(&self.prediction.0).zip(&self.prior).map(|((a, b), w)| w * (a - b) * (a - b)).sum();
        let c = self.coupling;
        let coupling: f64 = if c > 0.0 {
            COUPLED
                .iter()
                .map(|(pip, dip)| {
                    let e = x[dip.index()] - DIP_OF_PIP * x[pip.index()];
                    c * e * e
                })
                .sum()
        } else {
            0.0
        };
        let t = self.twist_prior;
        let twist: f64 = TWISTS.iter().map(|d| t * x[d.index()] * x[d.index()]).sum();
        temporal + coupling + twist
    }

    fn prior_gradient(&self, x: &[f64], grad: &mut [f64; DOF_COUNT]) {
        for i in 0..DOF_COUNT {
            grad[i] = 2.0 * self.prior[i] * (x[i] - self.prediction.0[i]);
        }
        let c = self.coupling;
        if c > 0.0 {
            for (pip, dip) in COUPLED {
                let e = x[dip.index()] - DIP_OF_PIP * x[pip.index()];
                grad[dip.index()] += 2.0 * c * e;
                grad[pip.index()] -= 2.0 * c * e * DIP_OF_PIP;
            }
        }
        for d in TWISTS {
            grad[d.index()] += 2.0 * self.twist_prior * x[d.index()];
        }
    }
}

impl Objective for MultiLevel<'_> {
    fn value(&mut self, x: &[f64]) -> f64 {
        self.set(x);
        let mut total = self.prior_value(x);
        let w = self.weights;
        if w.tips > 0.0 && !self.tip_pairs.is_empty() {
            total += w.tips * self.pairs_value(&self.tip_pairs);
        }
        if w.silhouette > 0.0 && !self.sil_pairs.is_empty() {
            total += w.silhouette * self.pairs_value(&self.sil_pairs);
        }
        if w.depth > 0.0 && !self.depth_pairs.is_empty() {
            let s: f64 = self
                .depth_pairs
                .iter()
                .map(|(k, d)| self.rho((self.skinned.vertices[*k as usize].z - d).abs()).0)
                .sum();
            total += w.depth * s / self.depth_pairs.len() as f64;
        }
        if w.free > 0.0 && !self.free_pairs.is_empty() {
            // normalised by the whole outline: the more of it lies over free space, the higher the cost
            total += w.free * self.pairs_value(&self.free_pairs) * self.free_pairs.len() as f64
                / self.outline.len().max(1) as f64;
        }
        if w.surface > 0.0 && !self.surface_pairs.is_empty() {
            let s: f64 = self
                .samples
                .iter()
                .zip(&self.surface_pairs)
                .map(|(m, pair)| self.rho(self.plane_residual(*m, pair).abs()).0)
                .sum();
            total += w.surface * s / self.surface_pairs.len() as f64;
        }
        total
    }

    fn gradient(&mut self, x: &[f64], g: &mut [f64]) {
        self.set(x);
        let mut grad = [0.0; DOF_COUNT];
        self.prior_gradient(x, &mut grad);
        // every term's Jᵀ r gathered per segment, the chains walked once at the end
        let mut wrenches = SegmentWrenches::default();
        let w = self.weights;
        if w.tips > 0.0 && !self.tip_pairs.is_empty() {
            self.pairs_gradient(&self.tip_pairs, w.tips, &mut wrenches);
        }
        if w.silhouette > 0.0 && !self.sil_pairs.is_empty() {
            self.pairs_gradient(&self.sil_pairs, w.silhouette, &mut wrenches);
        }
        if w.depth > 0.0 && !self.depth_pairs.is_empty() {
            let scale = w.depth / self.depth_pairs.len() as f64;
            for (k, d) in &self.depth_pairs {
                let e = self.skinned.vertices[*k as usize].z - d;
                let (_, f) = self.rho(e.abs());
                let r = DVec3::new(0.0, 0.0, e * f * scale);
                self.model.skin.accumulate_vertex_wrench(&self.skinned, *k as usize, r, &mut wrenches);
            }
        }
        if w.free > 0.0 && !self.free_pairs.is_empty() {
            let weight = w.free * self.free_pairs.len() as f64 / self.outline.len().max(1) as f64;
            self.pairs_gradient(&self.free_pairs, weight, &mut wrenches);
        }
        if w.surface > 0.0 && !self.surface_pairs.is_empty() {
            let scale = w.surface / self.surface_pairs.len() as f64;
            for (m, pair) in self.samples.iter().zip(&self.surface_pairs) {
                let e = self.plane_residual(*m, pair);
                let (_, d) = self.rho(e.abs());
                let r = pair.1 * (e * d * scale);
                self.model.skin.accumulate_vertex_wrench(&self.skinned, pair.0 as usize, r, &mut wrenches);
            }
        }
        self.frames.accumulate_wrenches(&wrenches, &mut grad);
        g.copy_from_slice(&grad);
    }
}

/// Up to this many samples left for a full search are paired by scanning the front-facing vertices
/// rather than by indexing them (measured: docs/TRACKER.md).
const BRUTE_FORCE_SAMPLES: usize = 4;

/// The fingers' CMC twists, which the twist prior keeps near the rest.
const TWISTS: [Dof; 4] = [Dof::IndexCmcTwist, Dof::MiddleCmcTwist, Dof::RingCmcTwist, Dof::LittleCmcTwist];

/// The fingers' PIP and DIP flexions, which the coupling prior ties.
const COUPLED: [(Dof, Dof); 4] = [
    (Dof::IndexPipFlexion, Dof::IndexDipFlexion),
    (Dof::MiddlePipFlexion, Dof::MiddleDipFlexion),
    (Dof::RingPipFlexion, Dof::RingDipFlexion),
    (Dof::LittlePipFlexion, Dof::LittleDipFlexion),
];

/// DIP flexion about two thirds of PIP flexion (Rijpkema & Girard 1991; Lee & Kunii 1995).
const DIP_OF_PIP: f64 = 2.0 / 3.0;

/// An objective over variables scaled by `scale` (y = x ⊙ scale).
struct Scaled<'a> {
    inner: MultiLevel<'a>,
    scale: [f64; DOF_COUNT],
    x: [f64; DOF_COUNT],
}

impl Scaled<'_> {
    fn unscale(&mut self, y: &[f64]) -> [f64; DOF_COUNT] {
        for ((x, y), s) in self.x.iter_mut().zip(y).zip(&self.scale) {
            *x = y / s;
        }
        self.x
    }
}

impl Objective for Scaled<'_> {
    fn value(&mut self, y: &[f64]) -> f64 {
        let x = self.unscale(y);
        self.inner.value(&x)
    }

    fn gradient(&mut self, y: &[f64], g: &mut [f64]) {
        let x = self.unscale(y);
        self.inner.gradient(&x, g);
        for (g, s) in g.iter_mut().zip(&self.scale) {
            *g /= s;
        }
    }
}

/// Lever arms (mm of fingertip motion per radian) of every DoF of a hand, 1 for the translation.
fn lever_arms(shape: &mlfm_kinematics::HandShape) -> [f64; DOF_COUNT] {
    use mlfm_kinematics::Bone;
    let len = |f: Finger, b: Bone| shape.bone_length(f, b).unwrap_or(0.0);
    let mut s = [1.0; DOF_COUNT];
    for r in &mut s[3..6] {
        *r = 0.5 * shape.hand_length_mm;
    }
    let thumb = Finger::Thumb;
    let (tm, tp, td) = (len(thumb, Bone::Metacarpal), len(thumb, Bone::Proximal), len(thumb, Bone::Distal));
    s[6] = tm + tp + td;
    s[7] = 0.5 * (tp + td);
    s[8] = tp + td;
    s[9] = td;
    for f in [Finger::Index, Finger::Middle, Finger::Ring, Finger::Little] {
        let d = f.first_dof();
        let (p, m, t) = (len(f, Bone::Proximal), len(f, Bone::Middle), len(f, Bone::Distal));
        s[d] = 10.0; // twist about the finger's own axis moves its surface little
        s[d + 1] = p + m + t;
        s[d + 2] = p + m + t;
        s[d + 3] = m + t;
        s[d + 4] = t;
    }
    s.map(|v| v.max(1.0))
}

/// The fingertip pairing, in the image (contour tips have no reliable depth): labelled tips by label
/// (or by the labels reversed, thumb for little, when those pair more tips within the gate);
/// otherwise the assignment of measured tips to model fingers of least total lateral distance (mm at
/// the model tip's depth; every injective one is tried, at most 7 × 5), pairs beyond the gate dropped.
/// Returns each paired finger with the measured tip's normalised image coordinates; with
/// `backed_only`, not the pairs of tips whose outline borders unknown depth
/// ([`mlfm_features::Fingertip::backed`]), which still take part in the pairing. A measured tip is
/// at its contour pixel, or with `at_outline_end` at [`mlfm_features::Fingertip::outline_end`].
fn pair_fingertips(
    features: &Features,
    camera: &PinholeCamera,
    model_tips: &[DVec3; 5],
    gate: f64,
    backed_only: bool,
    at_outline_end: bool,
) -> Vec<(Finger, (DVec2, Option<DVec3>))> {
    // every tip takes part in the pairing (labels need all five); the unbacked ones' pairs are
    // dropped after it
    let measured: Vec<(Option<Finger>, DVec2, Option<DVec3>, bool)> = features
        .fingertips
        .iter()
        .map(|t| {
            let (u, v) = if at_outline_end { t.outline_end } else { (t.pixel.0 as f64, t.pixel.1 as f64) };
            let q = DVec2::new((u - camera.cx) / camera.fx, (v - camera.cy) / camera.fy);
            (t.label, q, t.position, t.backed || !backed_only)
        })
        .collect();
    let lateral = |f: usize, q: DVec2| {
        let p = model_tips[f];
        DVec2::new(p.x - q.x * p.z, p.y - q.y * p.z).length()
    };
    let labelled = measured.len() == 5 && measured.iter().all(|(l, ..)| l.is_some());
    let within = |f: Finger, q: DVec2| lateral(f.index(), q) < gate;
    if labelled {
        let reversed = |f: Finger| Finger::ALL[4 - f.index()];
        let count = |map: &dyn Fn(Finger) -> Finger| {
            measured.iter().filter(|(l, q, ..)| l.is_some_and(|f| within(map(f), *q))).count()
        };
        // the contour's order is sure, which end is the thumb is not (edge-on or palm up, the
        // thumb–index gap need not be the widest): the other way round when it pairs more tips
        let flip = count(&reversed) > count(&|f| f);
        return measured
            .iter()
            .filter(|(.., keep)| *keep)
            .filter_map(|(l, q, p, _)| l.map(|f| (if flip { reversed(f) } else { f }, (*q, *p))))
            .filter(|(f, q)| within(*f, q.0))
            .collect();
    }
    let m: Vec<(DVec2, Option<DVec3>, bool)> = measured.iter().map(|(_, q, p, keep)| (*q, *p, *keep)).take(7).collect();
    let cost: Vec<[f64; 5]> = m.iter().map(|q| std::array::from_fn(|f| lateral(f, q.0))).collect();
    // depth-first over assignments, each measured tip to a free finger or to none
    let mut best: (f64, Vec<Option<usize>>) = (f64::INFINITY, vec![None; m.len()]);
    let mut current = vec![None; m.len()];
    fn search(
        i: usize,
        used: u8,
        total: f64,
        cost: &[[f64; 5]],
        gate: f64,
        current: &mut Vec<Option<usize>>,
        best: &mut (f64, Vec<Option<usize>>),
    ) {
        if total >= best.0 {
            return;
        }
        if i == cost.len() {
            *best = (total, current.clone());
            return;
        }
        for f in 0..5 {
            if used & (1 << f) == 0 && cost[i][f] < gate {
                current[i] = Some(f);
                search(i + 1, used | (1 << f), total + cost[i][f], cost, gate, current, best);
            }
        }
        current[i] = None;
        search(i + 1, used, total + gate, cost, gate, current, best);
    }
    search(0, 0, 0.0, &cost, gate, &mut current, &mut best);
    best.1
        .iter()
        .zip(&m)
        .filter(|(_, (.., keep))| *keep)
        .filter_map(|(f, (q, p, _))| f.map(|f| (Finger::ALL[f], (*q, *p))))
        .collect()
}

/// Whether a tracked frame's score `error` is suspicious (a restart is to compete with the tracked
/// pose): above [`TrackerParams::lost_error_mm`]; or, with at least five `recent` scores, above
/// [`TrackerParams::suspicious_ratio`] times their median (and 2 mm); or the last of
/// [`TrackerParams::degraded`]`.1` frames in a row above `degraded.0` times it (and 1 mm).
/// `degraded_run` counts those frames; it starts again at a suspicious frame.
fn is_suspicious(
    error: f64,
    recent: &std::collections::VecDeque<f64>,
    degraded_run: &mut usize,
    params: &TrackerParams,
) -> bool {
    let mut usual: Vec<f64> = recent.iter().copied().collect();
    usual.sort_by(|a, b| a.total_cmp(b));
    let known = usual.len() >= 5;
    let typical = usual.get(usual.len() / 2).copied().unwrap_or(params.lost_error_mm);
    let (degraded_ratio, degraded_frames) = params.degraded;
    let degraded = known && error > (degraded_ratio * typical).max(1.0);
    *degraded_run = if degraded { *degraded_run + 1 } else { 0 };
    let suspicious = error > params.lost_error_mm
        || (known && error > (params.suspicious_ratio * typical).max(2.0))
        || (degraded_frames > 0 && *degraded_run >= degraded_frames);
    if suspicious {
        *degraded_run = 0;
    }
    suspicious
}

/// The motion prediction from the last two poses: each parameter goes on by a damped part of its
/// last change ([`TrackerParams::velocity_damping`] for the hand's pose,
/// [`TrackerParams::finger_velocity_damping`] for the joints), within the joint limits.
fn predict(prev: &HandPose, before: &HandPose, params: &TrackerParams, limits: &JointLimits) -> HandPose {
    let mut p = *prev;
    for (i, dof) in Dof::ALL.iter().enumerate() {
        let damping = if dof.is_global() { params.velocity_damping } else { params.finger_velocity_damping };
        p.0[i] += damping * (prev.0[i] - before.0[i]);
    }
    limits.clamp(&p)
}

/// The per-stream tracker.
pub struct Tracker {
    model: HandModel,
    limits: JointLimits,
    params: TrackerParams,
    extractor: FeatureExtractor,
    camera: PinholeCamera,
    previous: Option<HandPose>,
    before_previous: Option<HandPose>,
    silhouette_pixels: Vec<DVec2>,
    free_space: FreeSpace,
    frame_depth: Vec<u16>,
    previous_centroid: DVec3,
    recent_scores: std::collections::VecDeque<f64>,
    degraded_run: usize,
    scale: [f64; DOF_COUNT],
    scg: Scg,
    adjacency: VertexRows,
    incidence: VertexRows,
}

impl Tracker {
    /// A tracker for this model and camera.
    pub fn new(model: HandModel, camera: PinholeCamera, params: TrackerParams) -> Tracker {
        let scale = lever_arms(model.kinematics.shape());
        let adjacency = VertexRows::adjacency(model.skin.rest.vertices.len(), &model.skin.rest.triangles);
        let incidence = VertexRows::incidence(model.skin.rest.vertices.len(), &model.skin.rest.triangles);
        Tracker {
            extractor: FeatureExtractor::new(params.features.clone()),
            model,
            limits: JointLimits::default(),
            params,
            camera,
            previous: None,
            before_previous: None,
            silhouette_pixels: Vec::new(),
            free_space: FreeSpace::default(),
            frame_depth: Vec::new(),
            previous_centroid: DVec3::ZERO,
            recent_scores: Default::default(),
            degraded_run: 0,
            scale,
            scg: Scg::new(DOF_COUNT),
            adjacency,
            incidence,
        }
    }

    /// The hand model.
    pub fn model(&self) -> &HandModel {
        &self.model
    }

    /// The camera.
    pub fn camera(&self) -> &PinholeCamera {
        &self.camera
    }

    /// The feature extraction settings (to make a [`FeatureExtractor`] for [`Tracker::track_features`]).
    pub fn feature_params(&self) -> &mlfm_features::FeatureParams {
        &self.params.features
    }

    /// Forgets the current pose (the next frame initialises).
    pub fn reset(&mut self) {
        self.previous = None;
        self.before_previous = None;
        self.recent_scores.clear();
        self.degraded_run = 0;
    }

    /// Tracks one depth frame (u16 mm, the camera's size).
    pub fn track(&mut self, depth: &[u16]) -> Result<FrameFit, mlfm_features::Error> {
        let t0 = Instant::now();
        let features = self.extractor.extract(depth, &self.camera)?;
        let ms_features = t0.elapsed().as_secs_f64() * 1e3;
        Ok(self.track_features(depth, features, ms_features))
    }

    /// [`Tracker::track`] with the frame's features extracted elsewhere (another thread, while this one
    /// fits the previous frame) by a [`FeatureExtractor`] made from [`Tracker::feature_params`] that
    /// sees every frame in order; `ms_features` is what that took. Gives the same fit as `track`.
    pub fn track_features(&mut self, depth: &[u16], features: Features, ms_features: f64) -> FrameFit {
        // the total includes the extraction
        let now = Instant::now();
        let t0 = now.checked_sub(std::time::Duration::from_secs_f64(ms_features.clamp(0.0, 1e9) / 1e3)).unwrap_or(now);
        let mut fit = FrameFit {
            pose: None,
            fingertips: None,
            error_mm: None,
            score: None,
            status: FrameStatus::NoHand,
            ms: [("features", ms_features), ("skeletal", 0.0), ("ellipsoid", 0.0), ("polygon", 0.0), ("total", 0.0)],
            traces: Default::default(),
            features: Features::default(),
        };
        if features.mask_area < self.params.min_hand_pixels || features.samples.len() < 20 {
            self.reset();
            fit.ms[4].1 = t0.elapsed().as_secs_f64() * 1e3;
            fit.features = features;
            return fit;
        }
        self.prepare(&features, depth);
        let mut ms = [0.0; 3];
        let (pose, error, status, traces) = match self.previous {
            Some(prev) => {
                let prediction = match self.before_previous {
                    Some(pp) => predict(&prev, &pp, &self.params, &self.limits),
                    None => prev,
                };
                let (poses, traces) = self.fit_levels(&features, &prediction, &prediction, 1.0, &mut ms);
                let (pose, error) = {
                    let pose = poses[2];
                    let error = self.fit_score(&pose, &features);
                    self.refit_hidden_finger(&features, pose, error, &prediction, &mut ms)
                };
                if is_suspicious(error, &self.recent_scores, &mut self.degraded_run, &self.params) {
                    // the previous pose moved with the hand's centroid is one more start
                    let mut moved = prev;
                    moved.set_translation(prev.translation() + centroid(&features.samples) - self.previous_centroid);
                    let (p2, e2, t2) = self.initialise_from(&features, &[moved], &mut ms);
                    // a restart that explains more fingertips but fits the depth clearly worse than the
                    // tracked pose has explained false tips (a notched outline), not found the hand
                    let depth_fit =
                        |pose: &HandPose, score: f64| score - 2.0 * self.unexplained_tips(pose, &features) as f64;
                    let fits_depth =
                        depth_fit(&p2, e2) <= depth_fit(&pose, error) + self.params.restart_depth_margin_mm;
                    if e2 < error && fits_depth {
                        let status =
                            if e2 > self.params.lost_error_mm { FrameStatus::Lost } else { FrameStatus::Recovered };
                        (p2, e2, status, t2)
                    } else if error > self.params.lost_error_mm {
                        (pose, error, FrameStatus::Lost, traces)
                    } else {
                        (pose, error, FrameStatus::Tracked, traces)
                    }
                } else {
                    (pose, error, FrameStatus::Tracked, traces)
                }
            }
            None => {
                let (p, e, t) = self.initialise_from(&features, &[], &mut ms);
                let status = if e > self.params.lost_error_mm { FrameStatus::Lost } else { FrameStatus::Initialised };
                (p, e, status, t)
            }
        };
        if status == FrameStatus::Lost {
            self.reset();
        } else {
            if status != FrameStatus::Tracked {
                // a fresh start: no velocity across it
                self.previous = None;
            }
            self.before_previous = self.previous;
            self.previous = Some(pose);
            self.previous_centroid = centroid(&features.samples);
            self.recent_scores.push_back(error);
            if self.recent_scores.len() > 15 {
                self.recent_scores.pop_front();
            }
        }
        let frames = self.model.kinematics.forward(&pose);
        fit.pose = Some(pose);
        fit.fingertips = Some(frames.fingertips);
        // the reported error is the data-to-model distance alone (the score adds unexplained tips)
        fit.error_mm = Some(error - 2.0 * self.unexplained_tips(&pose, &features) as f64);
        fit.score = Some(error);
        fit.status = status;
        fit.traces = traces;
        fit.ms[1].1 = ms[0];
        fit.ms[2].1 = ms[1];
        fit.ms[3].1 = ms[2];
        fit.ms[4].1 = t0.elapsed().as_secs_f64() * 1e3;
        fit.features = features;
        fit
    }

    /// Mean distance from the samples to the skin surface at `pose` (E3D).
    pub fn surface_error(&self, pose: &HandPose, samples: &[DVec3]) -> f64 {
        if samples.is_empty() {
            return 0.0;
        }
        let frames = self.model.kinematics.forward(pose);
        let skinned = self.model.skin.skin(&frames);
        let Ok(query) = SkinQuery::new(&skinned, &self.model.skin.rest) else { return f64::INFINITY };
        let mut hits: Vec<SurfaceHit> = Vec::new();
        query.nearest_surface_points(samples, &mut hits);
        hits.iter().zip(samples).map(|(h, s)| h.point.distance(*s)).sum::<f64>() / samples.len() as f64
    }

    /// Runs the three levels from `start`; `prior_scale` scales the temporal prior.
    fn fit_levels(
        &mut self,
        features: &Features,
        start: &HandPose,
        prediction: &HandPose,
        prior_scale: f64,
        ms: &mut [f64; 3],
    ) -> ([HandPose; 3], [Vec<f64>; 3]) {
        let levels = [
            Weights { tips: 1.0, silhouette: 0.0, surface: 0.0, free: 0.0, depth: 0.0 },
            Weights {
                tips: self.params.carry_weight,
                silhouette: 1.0,
                surface: 0.0,
                free: self.params.free_weight,
                depth: 0.0,
            },
            Weights {
                tips: self.params.polygon_tip_weight,
                silhouette: self.params.carry_weight,
                surface: 1.0,
                free: self.params.free_weight,
                depth: self.params.depth_weight,
            },
        ];
        let mut x = self.limits.clamp(start).0;
        let mut traces: [Vec<f64>; 3] = Default::default();
        let model_tips = self.model.kinematics.forward(&HandPose(x)).fingertips;
        let tips = self.pair_tips(features, &model_tips, self.params.backed_tips_only);
        let mut poses = [HandPose(x); 3];
        for (level, weights) in levels.iter().enumerate() {
            let started = Instant::now();
            // level 1 moves the hand rigidly: five image points cannot say how 20 finger joints bend
            // (a free fit reaches them with any posture, often unbent and too high); level 3 first
            // rigidly (a wide basin), then everything
            let iterations = self.params.iterations[level];
            let mut trace = Vec::new();
            if level != 1 {
                // the polygon level's rigid stage gets half its iterations
                let rigid = if level == 2 { iterations.div_ceil(2) } else { iterations };
                let (pose, t) = self.fit(features, &tips, &x, prediction, prior_scale, *weights, rigid, true);
                x = pose.0;
                trace = t;
            }
            if level != 0 {
                let (pose, t) = self.fit(features, &tips, &x, prediction, prior_scale, *weights, iterations, false);
                trace.extend(t);
                x = pose.0;
            }
            let pose = HandPose(x);
            poses[level] = pose;
            traces[level] = trace;
            ms[level] += started.elapsed().as_secs_f64() * 1e3;
        }
        (poses, traces)
    }

    /// A curled finger whose tip no measured fingertip explains can bend at its MCP or at its PIP and
    /// DIP and look the same from the camera; the polygon level fitted again from the other bend (a
    /// quarter radian moved from the PIP to the MCP, the DIP following two thirds of it) for the most
    /// curled such finger, kept when it scores better.
    fn refit_hidden_finger(
        &mut self,
        features: &Features,
        pose: HandPose,
        error: f64,
        prediction: &HandPose,
        ms: &mut [f64; 3],
    ) -> (HandPose, f64) {
        if !self.params.refit_hidden_finger {
            return (pose, error);
        }
        let model_tips = self.model.kinematics.forward(&pose).fingertips;
        let tips = self.pair_tips(features, &model_tips, self.params.backed_tips_only);
        let curled = [Finger::Index, Finger::Middle, Finger::Ring, Finger::Little]
            .into_iter()
            .filter(|f| !tips.iter().any(|(g, _)| g == f))
            .map(|f| (f, pose.0[f.first_dof() + 3]))
            .filter(|(_, pip)| *pip > 0.8)
            .max_by(|a, b| a.1.total_cmp(&b.1));
        let Some((finger, _)) = curled else { return (pose, error) };
        // a finger curled among straighter ones (a press), not a fist
        let mut others: Vec<f64> = [Finger::Index, Finger::Middle, Finger::Ring, Finger::Little]
            .into_iter()
            .filter(|f| *f != finger)
            .map(|f| pose.0[f.first_dof() + 3])
            .collect();
        others.sort_by(|a, b| a.total_cmp(b));
        if others[1] > 0.8 {
            return (pose, error);
        }
        let started = Instant::now();
        let d = finger.first_dof();
        let mut alt = pose;
        alt.0[d + 2] += 0.25;
        alt.0[d + 3] -= 0.25;
        alt.0[d + 4] -= 0.25 * DIP_OF_PIP;
        let alt = self.limits.clamp(&alt);
        let weights = Weights {
            tips: self.params.polygon_tip_weight,
            silhouette: self.params.carry_weight,
            surface: 1.0,
            free: self.params.free_weight,
            depth: self.params.depth_weight,
        };
        let (fitted, _) = self.fit(features, &tips, &alt.0, prediction, 1.0, weights, self.params.iterations[2], false);
        let e = self.fit_score(&fitted, features);
        ms[2] += started.elapsed().as_secs_f64() * 1e3;
        if e < error { (fitted, e) } else { (pose, error) }
    }

    /// Fits a single level (or any weighting of the terms) from `x0`.
    #[allow(clippy::too_many_arguments)]
    fn fit(
        &mut self,
        features: &Features,
        tips: &[(Finger, (DVec2, Option<DVec3>))],
        x0: &[f64; DOF_COUNT],
        prediction: &HandPose,
        prior_scale: f64,
        weights: Weights,
        iterations: usize,
        rigid: bool,
    ) -> (HandPose, Vec<f64>) {
        let [w_angle, w_translation, w_rotation] = self.params.prior;
        let mut prior = [w_angle * prior_scale; DOF_COUNT];
        for i in 0..3 {
            prior[i] = w_translation * prior_scale;
            prior[3 + i] = w_rotation * prior_scale;
        }
        let data = FrameData {
            sil_pixels: &self.silhouette_pixels,
            free_space: &self.free_space,
            samples: &features.samples,
            depth: &self.frame_depth,
            plane: features.plane,
            above_plane_mm: self.params.features.segment.above_plane_mm,
        };
        let mut objective =
            MultiLevel::new(&self.model, &self.camera, data, weights, self.params.huber_mm, tips, *prediction, prior);
        objective.coupling = self.params.dip_pip_coupling;
        objective.hold_tip_depths = self.params.skeletal_holds_depth
            && weights.tips > 0.0
            && weights.silhouette == 0.0
            && weights.surface == 0.0;
        objective.band_noise_mm = self.params.band_noise_mm;
        objective.twist_prior = self.params.cmc_twist_prior;
        if !self.params.exact_surface_pairs {
            objective.adjacency = Some(&self.adjacency);
        }
        objective.incidence = Some(&self.incidence);
        let x = *x0;
        objective.set(&x);
        objective.repair();
        // a rigid stage moves only the global pose: the fingers are boxed at their current angles
        let (mut lower, mut upper) = (self.limits.lower, self.limits.upper);
        if rigid {
            lower[6..].copy_from_slice(&x[6..]);
            upper[6..].copy_from_slice(&x[6..]);
            // the skeletal level with fewer than `rigid_min_tips` tips: their image positions cannot
            // fix a rigid pose (three give as many equations as unknowns, with up to four solutions),
            // so the hand only shifts across the image, its distance and rotation kept
            if weights.surface == 0.0 && weights.silhouette == 0.0 && tips.len() < self.params.rigid_min_tips {
                lower[2..6].copy_from_slice(&x[2..6]);
                upper[2..6].copy_from_slice(&x[2..6]);
            }
        }
        // SCG runs on variables scaled to millimetres of motion (angle × lever arm): conjugate
        // directions on mm and radians mixed converge many times slower
        let scale = self.scale;
        let scaled = |v: &[f64; DOF_COUNT]| std::array::from_fn::<f64, DOF_COUNT, _>(|i| v[i] * scale[i]);
        let Ok(bounds) = Bounds::new(scaled(&lower).to_vec(), scaled(&upper).to_vec()) else {
            return (HandPose(x), Vec::new());
        };
        let params = ScgParams { max_iterations: iterations, gradient_tolerance: 1e-7, ..ScgParams::default() };
        let mut y = scaled(&x);
        let mut wrapped = Scaled { inner: objective, scale, x: [0.0; DOF_COUNT] };
        let result = self.scg.minimize_with_callback(&mut wrapped, &mut y, Some(&bounds), &params, |state, o| {
            let x = o.unscale(state.x);
            o.inner.set(&x);
            o.inner.repair();
            Control::ObjectiveChanged
        });
        let x: [f64; DOF_COUNT] = std::array::from_fn(|i| y[i] / scale[i]);
        let trace = result.map(|r| r.trace).unwrap_or_default();
        let mut pose = HandPose(x);
        self.limits.clamp_in_place(&mut pose);
        (pose, trace)
    }

    /// Candidate starts from the segmented hand alone (see the module documentation) and the `extra`
    /// ones, each fitted; the one of least data-to-model error wins.
    fn initialise_from(
        &mut self,
        features: &Features,
        extra: &[HandPose],
        ms: &mut [f64; 3],
    ) -> (HandPose, f64, [Vec<f64>; 3]) {
        let mut best: Option<(HandPose, f64, [Vec<f64>; 3])> = None;
        let starts = self.initial_poses(features);
        let from_mask = starts.len();
        for (k, start) in starts.into_iter().chain(extra.iter().copied()).enumerate() {
            let mut pose = start;
            let mut traces = Default::default();
            // two passes: the first pairs fingertips with a wide gate (a start from the mask can be a
            // few centimetres off), the second with the tracking gate from a pose already near. An
            // `extra` start (the previous pose moved with the hand) is near already: both passes use
            // the tracking gate, since a wide one lets five contour tips labelled one finger off pull
            // it away (docs/TRACKER.md)
            let gate = self.params.tip_gate_mm;
            for pass in 0..2 {
                let wide = pass == 0 && k < from_mask;
                self.params.tip_gate_mm = if wide { 4.0 * gate } else { gate };
                let (p, t) = self.fit_levels(features, &pose, &pose, 0.1, ms);
                pose = p[2];
                traces = t;
            }
            self.params.tip_gate_mm = gate;
            let error = self.fit_score(&pose, features);
            if best.as_ref().is_none_or(|b| error < b.1) {
                best = Some((pose, error, traces));
            }
        }
        best.unwrap_or((HandPose::default(), f64::INFINITY, Default::default()))
    }

    /// How well a fitted pose explains the frame (mm, lower is better): the samples' mean distance to
    /// the skin plus 2 mm for every measured fingertip no model fingertip comes near (a hand turned
    /// the wrong way round can cover the samples well, not the tips).
    pub fn fit_score(&self, pose: &HandPose, features: &Features) -> f64 {
        self.surface_error(pose, &features.samples) + 2.0 * self.unexplained_tips(pose, features) as f64
    }

    /// [`pair_fingertips`] with the tracker's camera, gate and tip reading.
    fn pair_tips(
        &self,
        features: &Features,
        model_tips: &[DVec3; 5],
        backed_only: bool,
    ) -> Vec<(Finger, (DVec2, Option<DVec3>))> {
        let p = &self.params;
        pair_fingertips(features, &self.camera, model_tips, p.tip_gate_mm, backed_only, p.tips_at_outline_end)
    }

    /// Measured fingertips no model fingertip comes near (within the tracking gate, in the image).
    fn unexplained_tips(&self, pose: &HandPose, features: &Features) -> usize {
        let model_tips = self.model.kinematics.forward(pose).fingertips;
        let paired = self.pair_tips(features, &model_tips, false).len();
        features.fingertips.len().saturating_sub(paired)
    }

    /// The candidate starting poses of an initialisation (see the module documentation).
    pub fn initial_poses(&self, features: &Features) -> Vec<HandPose> {
        let samples = &features.samples;
        let n = samples.len().max(1) as f64;
        let centroid = samples.iter().copied().sum::<DVec3>() / n;
        // the palm faces the plane; without one, the camera (palm away from it)
        let up = features.plane.map(|p| p.normal).unwrap_or(DVec3::NEG_Z);
        let flat = |v: DVec3| (v - up * v.dot(up)).normalize_or_zero();
        // principal axis of the samples in the plane
        let mut cov = DMat3::ZERO;
        for s in samples {
            let d = flat(*s - centroid) * (*s - centroid).length();
            cov += DMat3::from_cols(d * d.x, d * d.y, d * d.z);
        }
        let mut axis = flat(DVec3::X);
        for _ in 0..30 {
            axis = (cov * axis).normalize_or_zero();
        }
        let tips: Vec<DVec3> = features.fingertips.iter().filter_map(|t| t.position).collect();
        if !tips.is_empty() {
            let toward = tips.iter().copied().sum::<DVec3>() / tips.len() as f64 - centroid;
            if axis.dot(toward) < 0.0 {
                axis = -axis;
            }
        } else {
            // away from the image border the arm crosses: the contour's border pixels
            let (w, h) = (self.camera.width as u32, self.camera.height as u32);
            let border: Vec<DVec2> = features
                .contour
                .iter()
                .filter(|(x, y)| *x <= 2 || *y <= 2 || *x + 3 >= w || *y + 3 >= h)
                .map(|(x, y)| DVec2::new(*x as f64, *y as f64))
                .collect();
            if !border.is_empty() {
                let b = border.iter().copied().sum::<DVec2>() / border.len() as f64;
                let c = self.camera.project(centroid);
                let a = self.camera.project(centroid + axis * 50.0) - c;
                if a.dot(b - c) > 0.0 {
                    axis = -axis;
                }
            }
        }
        let length = self.model.kinematics.shape().hand_length_mm;
        let thickness = 0.25 * self.model.kinematics.shape().hand_breadth_mm;
        let mut posture = HandPose::default();
        for f in [Finger::Index, Finger::Middle, Finger::Ring, Finger::Little] {
            let d = f.first_dof();
            posture.0[d + 2] = 0.3;
            posture.0[d + 3] = 0.5;
            posture.0[d + 4] = 0.3;
        }
        posture[Dof::ThumbMcpFlexion] = 0.2;
        let mut out = Vec::new();
        // the reversed axis only when no fingertip tells the direction
        let flips: &[bool] = if tips.is_empty() { &[false, true] } else { &[false] };
        let starts = [(0.0, false), (-20f64, false), (20.0, false), (0.0, true)];
        for (yaw, flip) in starts.into_iter().filter(|(_, f)| flips.contains(f)) {
            let fwd0 = if flip { -axis } else { axis };
            let fwd = DMat3::from_axis_angle(up, yaw.to_radians()) * fwd0;
            let z = -up;
            let y = z.cross(fwd);
            let rotation = DMat3::from_cols(fwd, y, z);
            let mut p = posture;
            p.set_rotation_vector(mlfm_kinematics::so3::log(rotation));
            // the samples' centroid lies on the back of the hand, about the middle of its length
            p.set_translation(centroid - fwd * 0.45 * length - up * thickness);
            out.push(self.limits.clamp(&p));
        }
        out
    }

    /// Fits only the polygon level from `start` for `iterations` (the paper's single-level baseline,
    /// Fig. 11), with the same prior; returns the pose and its trace.
    pub fn fit_polygon_only(
        &mut self,
        features: &Features,
        start: &HandPose,
        iterations: usize,
    ) -> (HandPose, Vec<f64>) {
        let weights = Weights { tips: 0.0, silhouette: 0.0, surface: 1.0, free: 0.0, depth: 0.0 };
        self.fit(features, &[], &start.0, start, 1.0, weights, iterations, false)
    }

    /// Fits the three levels from `start` (prior toward `start`) with the given iterations; returns the
    /// pose after each level and each level's trace (for the Fig. 11 comparison).
    pub fn fit_levels_from(
        &mut self,
        features: &Features,
        depth: &[u16],
        start: &HandPose,
        iterations: [usize; 3],
    ) -> ([HandPose; 3], [Vec<f64>; 3]) {
        let saved = self.params.iterations;
        self.params.iterations = iterations;
        self.prepare(features, depth);
        let mut ms = [0.0; 3];
        let out = self.fit_levels(features, start, start, 1.0, &mut ms);
        self.params.iterations = saved;
        out
    }

    /// The frame's silhouette pixels as normalised image coordinates, and its free-space map.
    fn prepare(&mut self, features: &Features, depth: &[u16]) {
        let (mut x0, mut y0, mut x1, mut y1) = (usize::MAX, usize::MAX, 0, 0);
        for (u, v) in &features.contour {
            (x0, y0, x1, y1) = (x0.min(*u as usize), y0.min(*v as usize), x1.max(*u as usize), y1.max(*v as usize));
        }
        self.frame_depth.clear();
        self.frame_depth.extend_from_slice(depth);
        self.free_space.compute(depth, &self.camera, features.plane, self.params.free_below_mm, (x0, y0, x1, y1), 60);
        let c = &self.camera;
        self.silhouette_pixels.clear();
        if self.params.whole_contour {
            // the whole outline but where it touches the image border (the arm leaves there)
            let (w, h) = (c.width as u32, c.height as u32);
            for (u, v) in features.contour.iter().step_by(3) {
                if *u > 2 && *v > 2 && u + 3 < w && v + 3 < h {
                    self.silhouette_pixels.push(DVec2::new((*u as f64 - c.cx) / c.fx, (*v as f64 - c.cy) / c.fy));
                }
            }
        } else {
            for s in &features.silhouettes {
                for (u, v) in &s.pixels {
                    self.silhouette_pixels.push(DVec2::new((*u as f64 - c.cx) / c.fx, (*v as f64 - c.cy) / c.fy));
                }
            }
        }
    }
}

#[cfg(test)]
#[allow(clippy::unwrap_used)]
mod tests {
    use super::*;
    use crate::synth::{Synth, SynthParams};
    use mlfm_kinematics::HandShape;
    use mlfm_models::DepthImage;

    /// The grid's nearest point is the brute-force nearest, inside, outside and far from the points.
    #[test]
    fn pixel_grid_is_exact() {
        let mut rng = crate::synth::Rng::new(9);
        let points: Vec<Option<DVec2>> = (0..300)
            .map(|i| (i % 7 != 0).then(|| DVec2::new(rng.range(100.0, 400.0), rng.range(50.0, 300.0))))
            .collect();
        let mut grid = PixelGrid::default();
        grid.build(points.iter().copied());
        for _ in 0..2000 {
            let q = DVec2::new(rng.range(0.0, 640.0), rng.range(0.0, 480.0));
            let brute = points
                .iter()
                .enumerate()
                .filter_map(|(i, p)| p.map(|p| (p.distance_squared(q), i)))
                .min_by(|a, b| a.0.total_cmp(&b.0))
                .map(|b| b.1);
            let found = grid.nearest(q);
            let d = |i: Option<usize>| i.and_then(|i| points[i]).map(|p| p.distance_squared(q));
            assert_eq!(d(found), d(brute), "query {q}");
        }
    }

    /// The mesh adjacency lists each edge's ends as each other's neighbours, once, and no vertex as its own.
    #[test]
    fn adjacency_lists_the_edges_both_ways() {
        let model = HandModel::new(&HandShape::default()).unwrap();
        let mesh = &model.skin.rest;
        let adjacency = VertexRows::adjacency(mesh.vertices.len(), &mesh.triangles);
        for t in &mesh.triangles {
            for (a, b) in [(t[0], t[1]), (t[1], t[2]), (t[2], t[0])] {
                assert_eq!(adjacency.row(a as usize).iter().filter(|n| **n == b).count(), 1);
                assert_eq!(adjacency.row(b as usize).iter().filter(|n| **n == a).count(), 1);
            }
        }
        for k in 0..mesh.vertices.len() {
            assert!(!adjacency.row(k).contains(&(k as u32)));
            assert!(!adjacency.row(k).is_empty(), "vertex {k} has no neighbour");
        }
        assert!(adjacency.row(mesh.vertices.len()).is_empty());
    }

    /// The vertex normals gathered around each vertex are the scattered ones, bit for bit.
    #[test]
    fn gathered_normals_are_the_scattered_ones() {
        let synth = Synth::new(&SynthParams { text: "j".into(), ..SynthParams::default() }).unwrap();
        let model = HandModel::new(&HandShape::default()).unwrap();
        let tracker = Tracker::new(model, synth.camera, TrackerParams::default());
        let depth = vec![0u16; synth.camera.width * synth.camera.height];
        let data = FrameData {
            sil_pixels: &[],
            free_space: &tracker.free_space,
            samples: &[],
            depth: &depth,
            plane: None,
            above_plane_mm: 5.0,
        };
        let weights = Weights { tips: 0.0, silhouette: 0.0, surface: 1.0, free: 0.0, depth: 0.0 };
        let pose = synth.poses[5];
        let mut o = MultiLevel::new(&tracker.model, &tracker.camera, data, weights, 5.0, &[], pose, [1.0; DOF_COUNT]);
        o.set(&pose.0);
        o.compute_normals();
        let scattered = o.normals.clone();
        o.incidence = Some(&tracker.incidence);
        o.compute_normals();
        assert_eq!(o.normals.len(), scattered.len());
        assert!(o.normals.iter().zip(&scattered).all(|(a, b)| a == b));
        // area-weighted sums, not normalised: every vertex has triangles of some area around it
        assert!(scattered.iter().all(|n| n.length() > 1e-9 && (n.normalize_or_zero().length() - 1.0).abs() < 1e-9));
    }

    /// The suspicion rule: a jump well above the stream's usual score at once; a smaller rise only when
    /// it lasts `degraded.1` frames, then counted again from the restart; nothing without five scores.
    #[test]
    fn the_fingers_strokes_are_foretold_less_than_the_hands_glides() {
        let params = TrackerParams::default();
        let limits = JointLimits::default();
        let mut before = HandPose::default();
        before.0[Dof::MiddlePipFlexion.index()] = 0.4;
        let mut prev = before;
        prev.set_translation(before.translation() + DVec3::new(10.0, 0.0, 0.0));
        prev.0[Dof::MiddlePipFlexion.index()] = 0.6;
        let p = predict(&prev, &before, &params, &limits);
        let moved = p.translation() - prev.translation();
        assert!((moved.x - 10.0 * params.velocity_damping).abs() < 1e-12, "{moved}");
        let bent = p.0[Dof::MiddlePipFlexion.index()] - 0.6;
        assert!((bent - 0.2 * params.finger_velocity_damping).abs() < 1e-12, "{bent}");
        assert!(params.finger_velocity_damping < params.velocity_damping);
        // a prediction stays within the joint limits
        prev.0[Dof::MiddlePipFlexion.index()] = limits.upper[Dof::MiddlePipFlexion.index()];
        before.0[Dof::MiddlePipFlexion.index()] = limits.upper[Dof::MiddlePipFlexion.index()] - 0.5;
        let p = predict(&prev, &before, &params, &limits);
        assert!(p.0[Dof::MiddlePipFlexion.index()] <= limits.upper[Dof::MiddlePipFlexion.index()]);
    }

    #[test]
    fn a_lasting_rise_of_the_score_is_suspicious() {
        let params = TrackerParams::default();
        assert_eq!(params.degraded, (1.5, 3));
        let recent: std::collections::VecDeque<f64> = [0.7, 0.72, 0.68, 0.75, 0.7, 0.71].into_iter().collect();
        let mut run = 0;
        let rule = |e: f64, run: &mut usize| is_suspicious(e, &recent, run, &params);
        // within the usual: never
        assert!((0..10).all(|_| !rule(0.9, &mut run)));
        // a jump above 2.5× (and 2 mm): at once
        assert!(rule(2.1, &mut run));
        // 1.3 mm (1.8×): the third in a row, then three more after that restart
        let seen: Vec<bool> = (0..6).map(|_| rule(1.3, &mut run)).collect();
        assert_eq!(seen, [false, false, true, false, false, true]);
        // a usual frame between breaks the run
        let seen: Vec<bool> = [1.3, 1.3, 0.8, 1.3, 1.3].iter().map(|&e| rule(e, &mut run)).collect();
        assert_eq!(seen, [false, false, false, false, false]);
        // off
        let off = TrackerParams { degraded: (1.5, 0), ..TrackerParams::default() };
        let mut run = 0;
        assert!((0..10).all(|_| !is_suspicious(1.3, &recent, &mut run, &off)));
        // fewer than five scores: only the loss threshold
        let short: std::collections::VecDeque<f64> = [0.7, 0.7].into_iter().collect();
        let mut run = 0;
        assert!((0..10).all(|_| !is_suspicious(5.0, &short, &mut run, &params)));
        assert!(is_suspicious(params.lost_error_mm + 0.1, &short, &mut run, &params));
    }

    #[test]
    fn five_labels_taken_from_the_wrong_end_are_read_reversed() {
        use mlfm_features::Fingertip;
        let camera = PinholeCamera::vga();
        // five model tips 20 mm apart across the image at 500 mm
        let model_tips: [DVec3; 5] = std::array::from_fn(|f| DVec3::new(-40.0 + 20.0 * f as f64, 0.0, 500.0));
        let tip = |f: usize, label: Finger| {
            let px = camera.project(model_tips[f] + DVec3::new(1.0, 1.0, 0.0));
            Fingertip {
                pixel: (px.x as u32, px.y as u32),
                position: None,
                angle: 0.5,
                contour_index: 10 * f,
                label: Some(label),
                backed: true,
                outline_end: ((px.x as u32) as f64, (px.y as u32) as f64),
            }
        };
        let features = |reversed: bool| Features {
            fingertips: (0..5).map(|f| tip(f, Finger::ALL[if reversed { 4 - f } else { f }])).collect(),
            ..Features::default()
        };
        for reversed in [false, true] {
            let pairs = pair_fingertips(&features(reversed), &camera, &model_tips, 40.0, false, false);
            assert_eq!(pairs.len(), 5, "reversed {reversed}");
            for (finger, (q, _)) in &pairs {
                // each measured tip paired with the model tip it lies beside
                let p = model_tips[finger.index()];
                assert!(DVec2::new(p.x - q.x * p.z, p.y - q.y * p.z).length() < 3.0, "{finger:?}");
            }
        }
        // labels one finger off (a drifting track) stay as they are: 20 mm is within the gate
        let mut shifted = features(false);
        for (f, t) in shifted.fingertips.iter_mut().enumerate() {
            t.label = Some(Finger::ALL[(f + 1) % 5]);
        }
        let pairs = pair_fingertips(&shifted, &camera, &model_tips, 40.0, false, false);
        assert!(pairs.iter().any(|(f, _)| *f == Finger::Index) && pairs.len() == 4, "{pairs:?}");
        // at their outline's end, the tips are read there (8 px up: 7 mm at 500 mm), else at the pixel
        let mut ended = features(false);
        for t in &mut ended.fingertips {
            t.outline_end.1 -= 8.0;
        }
        let dy = |at_end: bool| {
            let pairs = pair_fingertips(&ended, &camera, &model_tips, 40.0, false, at_end);
            assert_eq!(pairs.len(), 5);
            pairs.iter().map(|(f, (q, _))| q.y * model_tips[f.index()].z - model_tips[f.index()].y).sum::<f64>() / 5.0
        };
        // (the contour pixel lies 1 mm beside the model tip, to a pixel)
        assert!(dy(false).abs() < 2.0, "{}", dy(false));
        assert!((dy(true) - dy(false) + 8.0 * 500.0 / camera.fy).abs() < 1e-9, "{} {}", dy(true), dy(false));
    }

    /// The multi-level objective's analytic gradient matches central differences (every term).
    #[test]
    fn gradient_matches_differences() {
        let synth = Synth::new(&SynthParams { text: "j".into(), ..SynthParams::default() }).unwrap();
        let mut clean = DepthImage::default();
        let depth = synth.render_frame(5, &mut clean);
        let model = HandModel::new(&HandShape::default()).unwrap();
        let mut tracker = Tracker::new(model, synth.camera, TrackerParams::default());
        let features = tracker.extractor.extract(&depth, &synth.camera).unwrap();
        tracker.prepare(&features, &depth);
        let mut pose = synth.poses[5];
        pose.0[13] += 0.1;
        pose.0[4] += 0.05;
        let model_tips = tracker.model.kinematics.forward(&pose).fingertips;
        let tips = pair_fingertips(&features, &synth.camera, &model_tips, 40.0, true, false);
        for weights in [
            Weights { tips: 1.0, silhouette: 0.0, surface: 0.0, free: 0.0, depth: 0.0 },
            Weights { tips: 0.0, silhouette: 1.0, surface: 0.0, free: 0.0, depth: 0.0 },
            Weights { tips: 0.0, silhouette: 0.0, surface: 1.0, free: 0.0, depth: 0.0 },
            Weights { tips: 0.0, silhouette: 0.0, surface: 0.0, free: 1.0, depth: 0.0 },
            Weights { tips: 0.0, silhouette: 0.0, surface: 0.0, free: 0.0, depth: 1.0 },
        ] {
            let data = FrameData {
                sil_pixels: &tracker.silhouette_pixels,
                free_space: &tracker.free_space,
                samples: &features.samples,
                depth: &tracker.frame_depth,
                plane: features.plane,
                above_plane_mm: 5.0,
            };
            let mut o =
                MultiLevel::new(&tracker.model, &tracker.camera, data, weights, 5.0, &tips, pose, [1.0; DOF_COUNT]);
            // the coupling and twist priors too (the pose's fingers are bent away from the coupling and
            // the generator's metacarpals twisted)
            o.coupling = 30.0;
            o.twist_prior = 30.0;
            let x = pose.0;
            o.set(&x);
            o.repair();
            let mut g = [0.0; DOF_COUNT];
            o.gradient(&x, &mut g);
            for i in 0..DOF_COUNT {
                let h = if i < 3 { 1e-3 } else { 1e-6 };
                let (mut a, mut b) = (x, x);
                a[i] += h;
                b[i] -= h;
                let fd = (o.value(&a) - o.value(&b)) / (2.0 * h);
                assert!(
                    (fd - g[i]).abs() <= 1e-3 * (1.0 + fd.abs()),
                    "{weights:?} dof {i}: analytic {} vs differences {fd}",
                    g[i]
                );
            }
        }
    }
}
