//! The depth PNG decoder on arbitrary bytes, against a 64×48 camera (the seed corpus holds valid
//! 64×48 16-bit PNGs, so mutations reach the pixel decoding): an error or the right number of pixels.
#![no_main]

#[path = "../checks.rs"]
mod checks;

libfuzzer_sys::fuzz_target!(|bytes: &[u8]| checks::depth_png(bytes));
