//! keyboard.json's parser on arbitrary text: an error, or a keyboard whose queries give finite values
//! and that writes itself back to text that parses to the same keyboard.
#![no_main]

#[path = "../checks.rs"]
mod checks;

libfuzzer_sys::fuzz_target!(|bytes: &[u8]| checks::keyboard_json(bytes));
