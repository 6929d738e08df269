//! The MLFM tracker (Du & Charbon, HSI 2008, §IV–V), the virtual keyboard, the sequence format and the
//! `mlfm` command line.
//!
//! - [`Tracker`]: the multi-level tracker — skeletal, ellipsoid and polygon levels bottom-up per frame,
//!   temporal prediction, automatic start, failure detection and recovery.
//! - [`keyboard`]: the ANSI QWERTY layout on a plane, key-press detection from fingertip trajectories,
//!   typed text and its character error rate.
//! - [`sequence`]: reading and writing the depth-sequence format.
//! - [`freespace`]: where the depth map sees the desk — the model must not project there.
//! - [`pipeline`]: whole-sequence tracking (`mlfm track`) and evaluation (`mlfm eval`).
//! - [`plot`]: minimal PNG line plots.
//! - [`synth`]: the synthetic typing-sequence generator (a perturbed hand, a forearm, sensor noise).

pub mod feature_eval;
pub mod freespace;
pub mod keyboard;
pub mod pipeline;
pub mod plot;
pub mod sequence;
pub mod synth;
mod track;
pub mod words;

pub use keyboard::{DetectorParams, KeyDetector, KeyPress, Keyboard, finger_for_key};
pub use track::{FrameFit, FrameStatus, Tracker, TrackerParams};
