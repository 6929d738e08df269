//! The feature extractor on arbitrary depth maps: the first bytes choose the size (8–95 × 8–71) and
//! how the rest become millimetres (raw little-endian u16, or 300 + 2·byte so that most maps hold
//! plausible near depths, or 0/65535 runs); the map is repeated to fill. Extraction returns features
//! whose 3D points are finite, or an error; never a panic.
#![no_main]

#[path = "../checks.rs"]
mod checks;

libfuzzer_sys::fuzz_target!(|bytes: &[u8]| checks::features(bytes));
