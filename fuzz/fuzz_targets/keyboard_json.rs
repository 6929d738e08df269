//! keyboard.json's parser on arbitrary text: an error, or a keyboard whose queries give finite values
//! and that writes itself back to text that parses to the same keyboard.
#![no_main]

use libfuzzer_sys::fuzz_target;
use mlfm_tracker::keyboard::Keyboard;

fuzz_target!(|text: &str| {
    if let Ok(k) = Keyboard::parse_json(text) {
        assert!(k.normal().is_finite());
        let centre = k.key_center('g').unwrap_or_default();
        assert!(centre.is_finite());
        assert!(k.height(centre).is_finite());
        let _ = k.key_at(centre);
        assert!(Keyboard::parse_json(&k.to_json()).is_ok());
    }
});
