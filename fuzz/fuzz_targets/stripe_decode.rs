//! The stripe decoder on arbitrary images: the first two bytes choose the size (16–63 × 8–47), the
//! rest are the RGB pixels (repeated to fill). Decoding returns per-pixel depth that is finite and
//! non-negative, or an error; never a panic.
#![no_main]

#[path = "../checks.rs"]
mod checks;

libfuzzer_sys::fuzz_target!(|bytes: &[u8]| checks::stripe_decode(bytes));
