//! camera.json's parser on arbitrary text: an error, or intrinsics that are finite and positive.
#![no_main]

use libfuzzer_sys::fuzz_target;

fuzz_target!(|text: &str| {
    if let Ok(camera) = mlfm_features::parse_camera_json(text) {
        assert!(camera.width > 0 && camera.height > 0);
        assert!(camera.fx.is_finite() && camera.fy.is_finite() && camera.fx > 0.0 && camera.fy > 0.0);
        assert!(camera.cx.is_finite() && camera.cy.is_finite());
    }
});
