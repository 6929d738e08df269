//! The ellipsoid level (eq. 3–5): one ellipsoid per segment — the 15 thumb and finger bones, four
//! metacarpal ellipsoids and a carpal one that together form the palm — and their quadrics for any pose.
//!
//! An ellipsoid lives in its segment's frame (x along the bone, y across it, z toward the palm) with a
//! centre and three radii; posed, it is the unit sphere mapped by `A = M C L` (eq. 4–5): `M` the segment's
//! `camera_from_segment`, `C` the translation to the centre, `L = diag(a, b, c)`. Radii scale with the hand:
//! lengths with the bones, widths and thicknesses with hand breadth (docs/MODELS.md lists the numbers).

use glam::{DAffine3, DMat3, DMat4, DVec3, DVec4};
use mlfm_kinematics::{Bone, Finger, HandFrames, HandShape, SEGMENT_COUNT, Segment};

/// Phalanx breadth as a fraction of hand breadth, per finger (thumb..little) and bone (metacarpal,
/// proximal, middle, distal). Finger metacarpals are the palm's ellipsoids and use [`PALM_BREADTH_OF_SPACING`].
pub const BREADTH_OF_HAND_BREADTH: [[f64; 4]; 5] = [
    [0.30, 0.26, 0.0, 0.24],
    [0.0, 0.24, 0.215, 0.19],
    [0.0, 0.245, 0.22, 0.195],
    [0.0, 0.225, 0.205, 0.18],
    [0.0, 0.20, 0.185, 0.165],
];
/// Phalanx thickness (dorsal–palmar) relative to its breadth.
pub const THICKNESS_OF_BREADTH: f64 = 0.9;
/// Half-length of a phalanx ellipsoid relative to half the bone: > 1 so neighbours overlap across the
/// joint and a bent finger shows no gap. The distal one is shifted to end exactly at the fingertip.
pub const JOINT_OVERLAP: f64 = 1.15;
/// Palm (metacarpal) ellipsoid breadth relative to the spacing of neighbouring MCP joints.
pub const PALM_BREADTH_OF_SPACING: f64 = 1.3;
/// Palm thickness as a fraction of hand breadth.
pub const PALM_THICKNESS_OF_BREADTH: f64 = 0.34;
/// Carpal ellipsoid: centre x and radii (x of hand length; y, z of hand breadth).
pub const CARPAL_OF_SIZE: [f64; 4] = [0.07, 0.09, 0.33, 0.16];

/// One ellipsoid in its segment's frame.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct EllipsoidSpec {
    /// The segment carrying it.
    pub segment: Segment,
    /// Centre in the segment frame (mm).
    pub center: DVec3,
    /// Radii along the segment frame's x, y, z (mm).
    pub radii: DVec3,
}

impl EllipsoidSpec {
    /// `C L`: the unit sphere to the segment frame.
    pub fn segment_from_unit(&self) -> DAffine3 {
        DAffine3 { matrix3: DMat3::from_diagonal(self.radii), translation: self.center }
    }
}

/// The hand's ellipsoids, one per [`Segment`], in [`Segment::ALL`] order.
#[derive(Debug, Clone, PartialEq)]
pub struct EllipsoidModel {
    /// The ellipsoids.
    pub ellipsoids: Vec<EllipsoidSpec>,
}

impl EllipsoidModel {
    /// Ellipsoids sized for a hand shape.
    pub fn new(shape: &HandShape) -> EllipsoidModel {
        let hb = shape.hand_breadth_mm;
        let hl = shape.hand_length_mm;
        let mut ellipsoids = Vec::with_capacity(SEGMENT_COUNT);
        for segment in Segment::ALL {
            let spec = match segment.finger() {
                None => {
                    let [cx, rx, ry, rz] = CARPAL_OF_SIZE;
                    EllipsoidSpec {
                        segment,
                        center: DVec3::new(cx * hl, 0.0, 0.0),
                        radii: DVec3::new(rx * hl, ry * hb, rz * hb),
                    }
                }
                Some(finger) => {
                    let bone = bone_of(segment);
                    let length = shape.bone_length(finger, bone).unwrap_or(0.0);
                    if finger != Finger::Thumb && bone == Bone::Metacarpal {
                        let spacing = mcp_spacing(shape, finger);
                        EllipsoidSpec {
                            segment,
                            center: DVec3::new(0.5 * length, 0.0, 0.0),
                            radii: DVec3::new(
                                0.5 * length * JOINT_OVERLAP,
                                0.5 * spacing * PALM_BREADTH_OF_SPACING,
                                0.5 * PALM_THICKNESS_OF_BREADTH * hb,
                            ),
                        }
                    } else {
                        let breadth = BREADTH_OF_HAND_BREADTH[finger.index()][bone.index()] * hb;
                        let half = 0.5 * length * JOINT_OVERLAP;
                        // the distal one ends exactly at the fingertip and overlaps its joint instead
                        let center = if bone == Bone::Distal { length - half } else { 0.5 * length };
                        EllipsoidSpec {
                            segment,
                            center: DVec3::new(center, 0.0, 0.0),
                            radii: DVec3::new(half, 0.5 * breadth, 0.5 * breadth * THICKNESS_OF_BREADTH),
                        }
                    }
                }
            };
            ellipsoids.push(spec);
        }
        EllipsoidModel { ellipsoids }
    }

    /// The ellipsoids posed by forward kinematics (reusing `out`'s storage).
    pub fn pose_into(&self, frames: &HandFrames, out: &mut PosedEllipsoids) {
        out.items.clear();
        out.items.extend(self.ellipsoids.iter().map(|spec| {
            let camera_from_unit = frames.camera_from(spec.segment) * spec.segment_from_unit();
            PosedEllipsoid { spec: *spec, camera_from_unit, unit_from_camera: camera_from_unit.inverse() }
        }));
    }

    /// The ellipsoids posed by forward kinematics.
    pub fn pose(&self, frames: &HandFrames) -> PosedEllipsoids {
        let mut out = PosedEllipsoids::default();
        self.pose_into(frames, &mut out);
        out
    }
}

/// The bone a finger segment is.
pub(crate) fn bone_of(segment: Segment) -> Bone {
    let i = segment.index();
    match i {
        0 => Bone::Metacarpal,
        1 => Bone::Metacarpal,
        2 => Bone::Proximal,
        3 => Bone::Distal,
        _ => [Bone::Metacarpal, Bone::Proximal, Bone::Middle, Bone::Distal][(i - 4) % 4],
    }
}

/// Distance between a finger's MCP and its nearest neighbour's (the palm ellipsoids' width).
fn mcp_spacing(shape: &HandShape, finger: Finger) -> f64 {
    let mcp = |f: usize| {
        let s = &shape.fingers[f];
        DVec3::from_array(s.base_mm) + DVec3::from_array(s.direction) * s.lengths_mm[0]
    };
    let f = finger.index();
    let neighbours = [f.checked_sub(1).filter(|n| *n >= 1), Some(f + 1).filter(|n| *n <= 4)];
    neighbours.iter().flatten().map(|n| mcp(f).distance(mcp(*n))).fold(f64::INFINITY, f64::min)
}

/// One ellipsoid at a pose.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PosedEllipsoid {
    /// Its specification.
    pub spec: EllipsoidSpec,
    /// `A = M C L`: unit sphere to camera.
    pub camera_from_unit: DAffine3,
    /// `A⁻¹`.
    pub unit_from_camera: DAffine3,
}

impl PosedEllipsoid {
    /// The quadric `Q = A⁻ᵀ D A⁻¹`, `D = diag(1, 1, 1, −1)` (eq. 4): `XᵀQX = 0` on the surface, `< 0` inside.
    pub fn quadric(&self) -> DMat4 {
        let inv = DMat4::from(self.unit_from_camera);
        inv.transpose() * DMat4::from_diagonal(DVec4::new(1.0, 1.0, 1.0, -1.0)) * inv
    }

    /// `XᵀQX` for a camera-frame point (0 on the surface).
    pub fn implicit(&self, p: DVec3) -> f64 {
        self.unit_from_camera.transform_point3(p).length_squared() - 1.0
    }

    /// The nearest ray parameter `t ∈ (t_min, t_max)` where `origin + t·dir` meets the surface.
    pub fn ray_hit(&self, origin: DVec3, dir: DVec3, t_min: f64, t_max: f64) -> Option<f64> {
        self.unit_ray_hit(self.unit_from_camera.transform_point3(origin), dir, t_min, t_max)
    }

    /// [`PosedEllipsoid::ray_hit`] for a ray from the camera centre (the origin), whose start in the
    /// unit frame is the translation of `unit_from_camera`: the same result without transforming it.
    pub fn ray_hit_from_camera(&self, dir: DVec3, t_min: f64, t_max: f64) -> Option<f64> {
        self.unit_ray_hit(self.unit_from_camera.translation, dir, t_min, t_max)
    }

    /// The ray test with its origin `o` already in the unit frame.
    #[inline]
    fn unit_ray_hit(&self, o: DVec3, dir: DVec3, t_min: f64, t_max: f64) -> Option<f64> {
        let d = self.unit_from_camera.transform_vector3(dir);
        let a = d.length_squared();
        let b = o.dot(d);
        let c = o.length_squared() - 1.0;
        let disc = b * b - a * c;
        if disc < 0.0 || a == 0.0 {
            return None;
        }
        let s = disc.sqrt();
        // numerically stable roots
        let q = -(b + b.signum() * s);
        let (mut t0, mut t1) = if q != 0.0 { (q / a, c / q) } else { (-b / a, -b / a) };
        if t0 > t1 {
            std::mem::swap(&mut t0, &mut t1);
        }
        [t0, t1].into_iter().find(|t| *t > t_min && *t < t_max)
    }

    /// Centre and bounding radius (for quick rejection).
    pub fn bounding_sphere(&self) -> (DVec3, f64) {
        let m = self.camera_from_unit.matrix3;
        (self.camera_from_unit.translation, m.x_axis.length().max(m.y_axis.length()).max(m.z_axis.length()))
    }
}

/// All ellipsoids of the hand at one pose.
#[derive(Debug, Clone, Default)]
pub struct PosedEllipsoids {
    /// In [`Segment::ALL`] order.
    pub items: Vec<PosedEllipsoid>,
}
