//! Hand shape: bone lengths and the palm layout, from hand length and breadth through published ratios.
//!
//! Segment lengths (joint centre to joint centre; the distal phalanx to the fingertip at the skin) are the
//! coefficients of hand length of Buchholz, Armstrong & Goldstein, "Anthropometric data for describing the
//! kinematics of the human hand", *Ergonomics* 35(3):261–273, 1992 (Table of segment lengths / hand
//! length). Hand length is wrist crease to the tip of the middle finger, hand breadth the metacarpal
//! breadth across the MCP heads. The palm layout (where the CMC and MCP joints sit) is this crate's model,
//! scaled by length and breadth; docs/CONVENTIONS.md lists every number.
//!
//! All coordinates here are in the *right-hand* wrist frame (x distal, y ulnar, z palmar, origin at the
//! wrist joint centre); a left hand is built as the mirror image (y negated) by
//! [`crate::HandKinematics`].

use serde::{Deserialize, Serialize};

use crate::{Error, Finger};

/// Which hand.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Default, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Side {
    /// The right hand (the default).
    #[default]
    Right,
    /// The left hand: the mirror image of the right one.
    Left,
}

impl Side {
    /// `"right"` or `"left"`, as in the sequence format.
    pub const fn name(self) -> &'static str {
        match self {
            Side::Right => "right",
            Side::Left => "left",
        }
    }
}

/// A bone of a finger, proximal first. The thumb has no middle phalanx.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Bone {
    /// The metacarpal, CMC (TM for the thumb) to MCP.
    Metacarpal,
    /// The proximal phalanx, MCP to PIP (IP for the thumb).
    Proximal,
    /// The middle phalanx, PIP to DIP (absent in the thumb).
    Middle,
    /// The distal phalanx, DIP (IP) to the fingertip at the skin.
    Distal,
}

impl Bone {
    /// Position in a finger's `lengths_mm` array.
    pub const fn index(self) -> usize {
        self as usize
    }
}

/// Default adult hand length, wrist crease to middle fingertip (mm).
pub const DEFAULT_HAND_LENGTH_MM: f64 = 189.0;
/// Default adult hand breadth across the metacarpal heads (mm).
pub const DEFAULT_HAND_BREADTH_MM: f64 = 84.0;

/// Buchholz et al. (1992): segment length / hand length, per finger: metacarpal, proximal, middle,
/// distal (the thumb's middle entry is 0: it has no middle phalanx).
pub const BUCHHOLZ_LENGTH_RATIOS: [[f64; 4]; 5] = [
    [0.251, 0.196, 0.0, 0.158],   // thumb
    [0.374, 0.265, 0.143, 0.097], // index
    [0.373, 0.277, 0.170, 0.108], // middle
    [0.336, 0.259, 0.165, 0.107], // ring
    [0.295, 0.206, 0.117, 0.093], // little
];

/// Palm layout (this crate's model): lateral position of the CMC joints of index..little as a fraction
/// of hand breadth (y, ulnar positive, right hand).
pub const CMC_Y_OF_BREADTH: [f64; 4] = [-0.20, -0.067, 0.067, 0.20];
/// Palm layout: lateral position of the MCP joint centres of index..little, fraction of hand breadth.
pub const MCP_Y_OF_BREADTH: [f64; 4] = [-0.345, -0.115, 0.115, 0.345];
/// Palm layout: thumb TM joint centre as (x of hand length, y of breadth, z of breadth).
pub const THUMB_TM_OF_SIZE: [f64; 3] = [0.04, -0.24, 0.10];
/// Thumb rest direction: angle of the metacarpal from the hand's long axis toward the radial side (rad,
/// 40°) and out of the palm plane toward the palm (rad, 20°).
pub const THUMB_REST_ANGLES: [f64; 2] = [40.0 * std::f64::consts::PI / 180.0, 20.0 * std::f64::consts::PI / 180.0];

/// Geometry of one finger in the right-hand wrist frame.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct FingerShape {
    /// Position of the CMC (thumb: TM) joint centre, mm.
    pub base_mm: [f64; 3],
    /// Unit direction of the metacarpal at rest (CMC toward MCP).
    pub direction: [f64; 3],
    /// Bone lengths in mm, indexed by [`Bone::index`]; the thumb's middle entry is 0 and unused.
    pub lengths_mm: [f64; 4],
}

/// The shape of a hand: which side, its overall size and the geometry of every finger.
///
/// Fields are public so a calibrated user can set any of them; [`crate::HandKinematics::new`] checks
/// them with [`HandShape::validate`].
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct HandShape {
    /// Right or left.
    pub side: Side,
    /// Hand length, wrist crease to the tip of the middle finger (mm).
    pub hand_length_mm: f64,
    /// Hand breadth across the metacarpal heads (mm).
    pub hand_breadth_mm: f64,
    /// Thumb..little, in [`Finger::ALL`] order.
    pub fingers: [FingerShape; 5],
}

impl Default for HandShape {
    /// A right adult hand, 189 mm long, 84 mm broad.
    fn default() -> Self {
        // The default dimensions are valid, so this cannot fail.
        HandShape::from_dimensions(Side::Right, DEFAULT_HAND_LENGTH_MM, DEFAULT_HAND_BREADTH_MM)
            .unwrap_or_else(|_| unreachable!("default hand dimensions are valid"))
    }
}

impl HandShape {
    /// A hand of the given length and breadth (mm), every length scaled by the published ratios.
    ///
    /// Lengths must lie in 80–350 mm and breadths in 40–160 mm.
    pub fn from_dimensions(side: Side, hand_length_mm: f64, hand_breadth_mm: f64) -> Result<HandShape, Error> {
        if !(80.0..=350.0).contains(&hand_length_mm) {
            return Err(Error::HandSize { what: "hand length", value: hand_length_mm, min: 80.0, max: 350.0 });
        }
        if !(40.0..=160.0).contains(&hand_breadth_mm) {
            return Err(Error::HandSize { what: "hand breadth", value: hand_breadth_mm, min: 40.0, max: 160.0 });
        }
        let hl = hand_length_mm;
        let hb = hand_breadth_mm;
        let middle = BUCHHOLZ_LENGTH_RATIOS[2];
        // The middle finger's chain from its CMC to the tip spans the hand length less the carpus.
        let cmc_x = hl * (1.0 - middle.iter().sum::<f64>());
        let mut fingers = [FingerShape { base_mm: [0.0; 3], direction: [1.0, 0.0, 0.0], lengths_mm: [0.0; 4] }; 5];
        for (i, shape) in fingers.iter_mut().enumerate() {
            let ratios = BUCHHOLZ_LENGTH_RATIOS[i];
            shape.lengths_mm = ratios.map(|r| r * hl);
            if i == 0 {
                let [ax, ay, az] = THUMB_TM_OF_SIZE;
                shape.base_mm = [ax * hl, ay * hb, az * hb];
                let [radial, palmar] = THUMB_REST_ANGLES;
                shape.direction = [palmar.cos() * radial.cos(), -palmar.cos() * radial.sin(), palmar.sin()];
            } else {
                let base_y = CMC_Y_OF_BREADTH[i - 1] * hb;
                let dy = MCP_Y_OF_BREADTH[i - 1] * hb - base_y;
                let len = shape.lengths_mm[0];
                let dx = (len * len - dy * dy).max(0.0).sqrt();
                shape.base_mm = [cmc_x, base_y, 0.0];
                shape.direction = [dx / len, dy / len, 0.0];
            }
        }
        Ok(HandShape { side, hand_length_mm, hand_breadth_mm, fingers })
    }

    /// The same proportions scaled by `factor` (a hand `factor` times the size).
    pub fn scaled(&self, factor: f64) -> Result<HandShape, Error> {
        let mut out = *self;
        out.hand_length_mm *= factor;
        out.hand_breadth_mm *= factor;
        for f in &mut out.fingers {
            f.base_mm = f.base_mm.map(|v| v * factor);
            f.lengths_mm = f.lengths_mm.map(|v| v * factor);
        }
        out.validate()?;
        Ok(out)
    }

    /// The length of one bone; `None` for the thumb's middle phalanx.
    pub fn bone_length(&self, finger: Finger, bone: Bone) -> Option<f64> {
        if finger == Finger::Thumb && bone == Bone::Middle {
            return None;
        }
        Some(self.fingers[finger.index()].lengths_mm[bone.index()])
    }

    /// Overrides one bone's length (mm), e.g. from a calibration.
    pub fn set_bone_length(&mut self, finger: Finger, bone: Bone, length_mm: f64) -> Result<(), Error> {
        if finger == Finger::Thumb && bone == Bone::Middle {
            return Err(Error::NoSuchBone { finger: finger.name() });
        }
        check_length(finger, bone, length_mm)?;
        self.fingers[finger.index()].lengths_mm[bone.index()] = length_mm;
        Ok(())
    }

    /// Checks every number: finite, the hand's length within 80–350 mm and breadth within 40–160 mm
    /// (as [`HandShape::from_dimensions`] takes them), bone lengths within 1–200 mm, unit metacarpal
    /// directions.
    pub fn validate(&self) -> Result<(), Error> {
        if !(80.0..=350.0).contains(&self.hand_length_mm) {
            return Err(Error::HandSize { what: "hand length", value: self.hand_length_mm, min: 80.0, max: 350.0 });
        }
        if !(40.0..=160.0).contains(&self.hand_breadth_mm) {
            return Err(Error::HandSize { what: "hand breadth", value: self.hand_breadth_mm, min: 40.0, max: 160.0 });
        }
        for (finger, shape) in Finger::ALL.iter().zip(&self.fingers) {
            for bone in [Bone::Metacarpal, Bone::Proximal, Bone::Middle, Bone::Distal] {
                if *finger == Finger::Thumb && bone == Bone::Middle {
                    continue;
                }
                check_length(*finger, bone, shape.lengths_mm[bone.index()])?;
            }
            if shape.base_mm.iter().any(|v| !v.is_finite() || v.abs() > 500.0) {
                return Err(Error::BadGeometry { finger: finger.name(), what: "base position outside ±500 mm" });
            }
            let [x, y, z] = shape.direction;
            let n = (x * x + y * y + z * z).sqrt();
            if !n.is_finite() || (n - 1.0).abs() > 1e-6 {
                return Err(Error::BadGeometry {
                    finger: finger.name(),
                    what: "metacarpal direction is not a unit vector",
                });
            }
        }
        Ok(())
    }
}

fn check_length(finger: Finger, bone: Bone, length_mm: f64) -> Result<(), Error> {
    if (1.0..=200.0).contains(&length_mm) {
        Ok(())
    } else {
        Err(Error::BoneLength { finger: finger.name(), bone, value: length_mm })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn default_hand_has_the_published_lengths() {
        let s = HandShape::default();
        let idx_prox = s.bone_length(Finger::Index, Bone::Proximal).unwrap_or(0.0);
        assert!((idx_prox - 0.265 * 189.0).abs() < 1e-9);
        assert_eq!(s.bone_length(Finger::Thumb, Bone::Middle), None);
        // The middle finger from the wrist along x reaches close to the hand length (its metacarpal is
        // nearly parallel to x).
        let m = &s.fingers[2];
        let reach = m.base_mm[0] + m.direction[0] * m.lengths_mm[0] + m.lengths_mm[1..].iter().sum::<f64>();
        assert!((reach - 189.0).abs() < 1.0, "reach {reach}");
        s.validate().unwrap_or_else(|e| panic!("{e}"));
    }

    #[test]
    fn scaling_scales_every_length() {
        let s = HandShape::default();
        let big = s.scaled(1.1).unwrap_or_else(|e| panic!("{e}"));
        for (a, b) in s.fingers.iter().zip(&big.fingers) {
            for (x, y) in a.lengths_mm.iter().zip(&b.lengths_mm) {
                assert!((y - 1.1 * x).abs() < 1e-9);
            }
        }
    }

    #[test]
    fn bad_sizes_are_errors() {
        assert!(HandShape::from_dimensions(Side::Right, f64::NAN, 84.0).is_err());
        assert!(HandShape::from_dimensions(Side::Right, 189.0, 1000.0).is_err());
        let mut s = HandShape::default();
        assert!(s.set_bone_length(Finger::Thumb, Bone::Middle, 20.0).is_err());
        assert!(s.set_bone_length(Finger::Index, Bone::Distal, -1.0).is_err());
        assert!(s.set_bone_length(Finger::Index, Bone::Distal, 21.0).is_ok());
        // a shape read from a file: its overall size is checked too
        for (length, breadth) in [(f64::NAN, 84.0), (189.0, f64::INFINITY), (10.0, 84.0), (189.0, 0.0)] {
            let shape = HandShape { hand_length_mm: length, hand_breadth_mm: breadth, ..HandShape::default() };
            assert!(shape.validate().is_err(), "{length} × {breadth}");
        }
    }
}
