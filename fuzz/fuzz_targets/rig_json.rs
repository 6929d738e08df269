//! The rig parser (docs/RIG.md) on arbitrary text: an error, or a rig whose projections and
//! triangulations never panic.
#![no_main]

#[path = "../checks.rs"]
mod checks;

libfuzzer_sys::fuzz_target!(|bytes: &[u8]| checks::rig_json(bytes));
