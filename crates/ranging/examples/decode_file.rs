//! Decodes one capture PNG with a rig file and prints, for a band of rows, how far each step got
//! (classified pixels, colour runs, matched windows, triangulated edges): a diagnostic for rigs and
//! patterns that do not decode.

use glam::DVec2;
use mlfm_ranging::{DecodeParams, Rig, decode};

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let args: Vec<String> = std::env::args().collect();
    let (image, rig) =
        (args.get(1).ok_or("usage: decode_file CAPTURE.png RIG.json [ROW X0 X1]")?, args.get(2).ok_or("rig")?);
    let rig = Rig::read(std::path::Path::new(rig))?;
    let img = image::open(image)?.to_rgb8();
    let pixels: Vec<[u8; 3]> = img.pixels().map(|p| p.0).collect();
    let decoded = decode(&rig, &pixels, &DecodeParams::default())?;
    let w = rig.camera.width;
    let row: usize = args.get(3).and_then(|s| s.parse().ok()).unwrap_or(rig.camera.height / 2);
    let x0: usize = args.get(4).and_then(|s| s.parse().ok()).unwrap_or(0);
    let x1: usize = args.get(5).and_then(|s| s.parse().ok()).unwrap_or(w);
    let known = decoded.depth.iter().filter(|z| **z > 0.0).count();
    println!("{known} of {} pixels with depth", decoded.depth.len());
    for x in x0..x1 {
        let i = row * w + x;
        let p = pixels[i];
        println!(
            "x {x}: rgb {:?} stripe {} depth {:.1} conf {:.1} ray {:?}",
            p,
            decoded.stripe[i],
            decoded.depth[i],
            decoded.confidence[i],
            rig.camera.ray(DVec2::new(x as f64, row as f64)).truncate()
        );
    }
    Ok(())
}
