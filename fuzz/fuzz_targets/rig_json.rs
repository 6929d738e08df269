//! The rig parser (docs/RIG.md) on arbitrary text: an error, or a rig whose projections and
//! triangulations never panic.
#![no_main]

use libfuzzer_sys::fuzz_target;
use mlfm_ranging::Rig;

fuzz_target!(|text: &str| {
    if let Ok(rig) = Rig::parse_json(text) {
        let p = glam::DVec3::new(10.0, -5.0, 500.0);
        if let Some(coordinate) = rig.projector_coordinate(p) {
            let pixel = rig.camera.project(p);
            let _ = rig.triangulate(pixel, coordinate, 100.0, 2000.0);
        }
    }
});
