//! Colour-stripe structured-light ranging (Du & Charbon, HSI 2008, §II.C, after Forster 2005; decoding
//! after Zhang, Curless & Seitz 2002). In progress (issue 4). What exists:
//!
//! - [`Device`]: a pinhole camera or projector with Bouguet's / OpenCV's radial–tangential distortion
//!   and skew, projection and undistorted rays;
//! - [`Rig`]: the rig JSON of `shared/docs/rig-format.md` (errors name the file and the field), and
//!   triangulation of a camera pixel with the projector coordinate it sees (distortion of both devices
//!   handled);
//! - [`Pattern`], [`de_bruijn_stripes`]: colour-stripe slides, generated (unique windows, no equal
//!   neighbours) or given as a colour list, validated.
//!
//! - [`simulate`]: the camera image of a scene lit by the projector — projector shadows, ambient,
//!   albedo, colour crosstalk, defocus, shot and read noise, gamma, 8 bits — with the true depth and
//!   stripe per pixel.
//!
//! - [`decode`]: depth from the image and the rig alone — the rig's colour crosstalk undone when
//!   calibrated, colour classification by the brightest channel, runs along image rows (vertical
//!   stripes) or columns (horizontal stripes), stripe identity by window votes (short groups by
//!   depth, the rest by the neighbouring lines), sub-pixel edges, triangulation, interpolation and
//!   extrapolation, streaks removed; [`score`] against a simulated capture's truth (docs/RANGING.md
//!   has the figures).
//! - [`calibrate_crosstalk`]: the projector-to-camera colour crosstalk from one capture of the
//!   pattern on a plain surface, kept in the rig ([`Rig::color_crosstalk`], [`Rig::to_json`]).
//! - [`example`]: the reference rig and scene of the docs, the tests and the benchmark.
//!
//! ```
//! use glam::DVec3;
//! use mlfm_ranging::Rig;
//!
//! let rig = Rig::parse_json(r#"{
//!   "camera": {"width": 640, "height": 480, "fx": 575, "fy": 575, "cx": 319.5, "cy": 239.5},
//!   "projector": {"width": 1024, "height": 768, "fx": 1400, "fy": 1400, "cx": 511.5, "cy": 383.5},
//!   "projector_from_camera": {"rotation_vector": [0, -0.2, 0], "translation_mm": [-120, 0, 10]},
//!   "pattern": {"orientation": "vertical", "stripe_width_px": 4, "offset_px": 0,
//!               "de_bruijn": {"colors": 7, "window": 4}}}"#)?;
//! let point = DVec3::new(20.0, -10.0, 500.0);
//! let column = rig.projector_coordinate(point).unwrap();
//! let pixel = rig.camera.project(point);
//! let back = rig.triangulate(pixel, column, 200.0, 1500.0).unwrap();
//! assert!(back.distance(point) < 1e-6);
//! # Ok::<(), String>(())
//! ```

mod calibrate;
mod decode;
mod device;
mod error;
pub mod example;
mod pattern;
mod rig;
mod simulate;

pub use calibrate::{CrosstalkFit, calibrate_crosstalk};
pub use decode::{DecodeParams, DecodeScore, Decoded, FILLED_CONFIDENCE, Identity, decode, depth_error, score};
pub use device::{Device, Undistorted};
pub use error::Error;
pub use pattern::{Orientation, PALETTE, Pattern, de_bruijn, de_bruijn_stripes, parse_hex_color};
pub use rig::Rig;
pub use simulate::{Capture, CaptureParams, simulate};
