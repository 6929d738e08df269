//! The depth PNG decoder on arbitrary bytes, against a 64×48 camera (the seed corpus holds valid
//! 64×48 16-bit PNGs, so mutations reach the pixel decoding): an error or the right number of pixels.
#![no_main]

use libfuzzer_sys::fuzz_target;
use mlfm_kinematics::PinholeCamera;

fuzz_target!(|bytes: &[u8]| {
    let Ok(camera) = PinholeCamera::new(64, 48, 60.0, 60.0, 31.5, 23.5) else { return };
    if let Ok(depth) = mlfm_features::decode_depth_png(bytes, &camera) {
        assert_eq!(depth.len(), 64 * 48);
    }
});
