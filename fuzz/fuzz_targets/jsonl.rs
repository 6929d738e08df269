//! The JSON-lines readers (tracks.jsonl, events.jsonl, groundtruth.jsonl) on arbitrary text.
#![no_main]

use libfuzzer_sys::fuzz_target;
use mlfm_tracker::sequence::{parse_events, parse_groundtruth, parse_tracks};

fuzz_target!(|text: &str| {
    if let Ok(tracks) = parse_tracks(text) {
        for t in tracks {
            assert!(t.fingertips.is_none_or(|f| f.iter().all(|p| p.is_finite())));
        }
    }
    let _ = parse_events(text);
    let _ = parse_groundtruth(text);
});
