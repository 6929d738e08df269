//! The JSON-lines readers (tracks.jsonl, events.jsonl, groundtruth.jsonl) on arbitrary text.
#![no_main]

#[path = "../checks.rs"]
mod checks;

libfuzzer_sys::fuzz_target!(|bytes: &[u8]| checks::jsonl(bytes));
