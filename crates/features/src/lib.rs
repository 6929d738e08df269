//! Features of a typing hand in a depth map (Du & Charbon, HSI 2008, §III), from any sensor's depth
//! (u16 mm) and pinhole intrinsics. In progress (issue 5): segmentation, the contour and its k-curvature.
//!
//! - [`Segmenter`]: the paper's depth threshold, removal of the typing surface by a robust plane fit,
//!   the largest 8-connected component; per-stream state reusing its buffers.
//! - [`ContourTracer`]: the 8-connected outer boundary as an ordered closed contour.
//! - [`k_curvature_extrema`]: k-curvature peaks (fingertip candidates) and valleys (clefts), k scaled to
//!   the hand ([`k_for_area`]), convexity by the turn's sign, non-maximum suppression.
//! - [`FeatureExtractor`]: the whole frame — fingertips lifted to 3D (median depth a little inside the
//!   hand), finger silhouettes between clefts (cropped, down-sampled, in 3D), random surface samples.
//! - [`read_camera_json`], [`read_depth_png`]: the sequence format's camera and depth frames.
//! - [`label_fingertips`]: thumb..little by contour order when all five are visible.
//! - to come: the accuracy targets measured on synthetic sequences (mlfm-tracker's generator).
//!
//! ```
//! use mlfm_features::{ContourTracer, SegmentParams, Segmenter};
//! use mlfm_kinematics::PinholeCamera;
//!
//! // a 40×30 frame: a desk at 600 mm with a 10×8 block standing 50 mm above it
//! let camera = PinholeCamera::new(40, 30, 50.0, 50.0, 19.5, 14.5)?;
//! let mut depth = vec![600u16; 40 * 30];
//! for y in 10..18 {
//!     for x in 15..25 {
//!         depth[y * 40 + x] = 550;
//!     }
//! }
//! let mut segmenter = Segmenter::new(SegmentParams::default());
//! let seg = segmenter.segment(&depth, &camera)?;
//! // the 3×3 majority filter that cleans sensor speckle rounds off the four corners
//! assert_eq!(seg.area, 80 - 4);
//! let mask = seg.mask.to_vec();
//! let contour = ContourTracer::default().trace(&mask, 40, 30).to_vec();
//! assert_eq!(contour.len(), 2 * (10 + 8) - 4 - 4);
//! # Ok::<(), Box<dyn std::error::Error>>(())
//! ```

mod contour;
mod curvature;
mod error;
mod extract;
mod io;
mod lift;
mod segment;

pub use contour::ContourTracer;
pub use curvature::{CurvatureParams, Extremum, ExtremumKind, k_curvature_extrema, k_for_area};
pub use error::Error;
pub use extract::{
    FeatureExtractor, FeatureParams, Features, FingerSilhouette, Fingertip, label_fingertips, outline_backed,
    outline_end,
};
pub use io::{decode_depth_png, parse_camera_json, read_camera_json, read_depth_png};
pub use segment::{FillUnknown, SegmentParams, Segmentation, Segmenter, SurfacePlane, WristCut};
