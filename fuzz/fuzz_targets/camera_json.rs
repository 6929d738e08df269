//! camera.json's parser on arbitrary text: an error, or intrinsics that are finite and positive.
#![no_main]

#[path = "../checks.rs"]
mod checks;

libfuzzer_sys::fuzz_target!(|bytes: &[u8]| checks::camera_json(bytes));
