//! The reference setup of the docs, the tests and the benchmark: a VGA camera and an XGA projector
//! 120 mm to its right, 8-px stripes of 6 colours (window 4), a hand in a typing pose 470 mm away over
//! a desk tilted toward the camera (about 520 mm).

use glam::DVec3;
use mlfm_kinematics::{Dof, Finger, HandPose};
use mlfm_models::Plane;

/// The rig as `shared/docs/rig-format.md` JSON.
pub const RIG_JSON: &str = r#"{"camera": {"width": 640, "height": 480, "fx": 575, "fy": 575, "cx": 319.5, "cy": 239.5},
    "projector": {"width": 1024, "height": 768, "fx": 1400, "fy": 1400, "cx": 511.5, "cy": 383.5},
    "projector_from_camera": {"rotation_vector": [0, 0.2, 0], "translation_mm": [-120, 0, 10]},
    "pattern": {"orientation": "vertical", "stripe_width_px": 8, "offset_px": 0,
                "de_bruijn": {"colors": 6, "window": 4}}}"#;

/// The hand's pose: palm down, fingers bent a little, the thumb in.
pub fn hand_pose() -> HandPose {
    let mut pose = HandPose::default();
    pose.set_translation(DVec3::new(0.0, 70.0, 470.0));
    pose.set_rotation_vector(DVec3::new(0.2, 0.0, -std::f64::consts::FRAC_PI_2));
    for f in [Finger::Index, Finger::Middle, Finger::Ring, Finger::Little] {
        pose.0[f.first_dof() + 2] = 0.35;
        pose.0[f.first_dof() + 3] = 0.5;
    }
    pose[Dof::ThumbMcpFlexion] = 0.3;
    pose
}

/// The desk.
pub fn desk() -> Plane {
    Plane::through(DVec3::new(0.0, 0.0, 520.0), DVec3::new(0.0, -0.3, -1.0))
}
