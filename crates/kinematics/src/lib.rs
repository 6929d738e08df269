//! The 30-DoF kinematic chain of the human hand (Du & Charbon, HSI 2008, §II.A–B, eq. 1, 2, 10–12).
//!
//! - [`HandPose`]: the state vector, a `[f64; 30]` read by name through [`Dof`]
//!   (`pose[Dof::IndexMcpFlexion]`); the layout table is in the [`Dof`] docs and docs/CONVENTIONS.md.
//! - [`HandShape`]: bone lengths from hand length and breadth (Buchholz et al. 1992), per-bone overrides.
//! - [`JointLimits`]: published ranges of motion, [`JointLimits::clamp`].
//! - [`HandKinematics`]: the chain built for a shape; [`HandKinematics::forward`] gives [`HandFrames`]:
//!   every joint's `camera_from_joint`, the fingertips, any attached point.
//! - [`HandFrames::jacobian_at`]: the analytic 3×30 Jacobian ([`PointJacobian`]) of any point attached
//!   to a [`Segment`], global rotation included.
//! - [`so3`]: rotation vectors (exponential map, logarithm, left Jacobian).
//! - [`PinholeCamera`]: the pinhole intrinsics every crate shares.
//!
//! Frames: the camera frame is OpenCV's (x right, y down, z forward), millimetres; the global pose is
//! `camera_from_wrist`. The wrist (palm) frame has x distal along the hand, z out of the palm, y ulnar for
//! a right hand (radial for a left one, which is the mirror image).
//!
//! ```
//! use mlfm_kinematics::{Dof, Finger, HandKinematics, HandPose, HandShape, JointLimits, Segment};
//!
//! let kin = HandKinematics::new(&HandShape::default())?;
//! let mut pose = HandPose::default();
//! pose[Dof::WristTz] = 500.0;
//! pose[Dof::IndexMcpFlexion] = 0.6;
//! let pose = JointLimits::default().clamp(&pose);
//! let frames = kin.forward(&pose);
//! let tip = frames.fingertip(Finger::Index);
//! let jac = frames.jacobian_at(Segment::IndexDistal, tip);
//! // bending the MCP moves the fingertip; the little finger's joints do not
//! assert!(jac.column(Dof::IndexMcpFlexion).length() > 50.0);
//! assert_eq!(jac.column(Dof::LittlePipFlexion).length(), 0.0);
//! # Ok::<(), mlfm_kinematics::Error>(())
//! ```
//!
//! `examples/skeleton_png.rs` draws the skeleton (docs/img/skeleton.png); `benches/kinematics.rs` times
//! forward kinematics and Jacobians.

mod camera;
mod chain;
mod error;
mod fk;
mod jacobian;
mod limits;
mod pose;
mod shape;
pub mod so3;

pub use camera::PinholeCamera;
pub use chain::{HandKinematics, JOINT_COUNT, MAX_CHAIN, SEGMENT_COUNT, Segment};
pub use error::Error;
pub use fk::HandFrames;
pub use jacobian::{AttachedPoint, PointJacobian, SegmentWrenches};
pub use limits::JointLimits;
pub use pose::{DOF_COUNT, Dof, Finger, HandPose};
pub use shape::{
    BUCHHOLZ_LENGTH_RATIOS, Bone, CMC_Y_OF_BREADTH, DEFAULT_HAND_BREADTH_MM, DEFAULT_HAND_LENGTH_MM, FingerShape,
    HandShape, MCP_Y_OF_BREADTH, Side, THUMB_REST_ANGLES, THUMB_TM_OF_SIZE,
};
