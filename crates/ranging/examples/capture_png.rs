//! A simulated colour-stripe capture of a typing hand over a desk, with its true stripe labels, as
//! docs/img/stripes_capture.png (left: the camera image; middle: the true stripe index, shadows black;
//! right: the decoded depth, grey by depth, red where it is more than 5 mm off, black unknown).

use glam::DVec3;
use mlfm_kinematics::{Dof, Finger, HandPose, HandShape};
use mlfm_models::{HandModel, Plane, Scene};
use mlfm_ranging::{CaptureParams, DecodeParams, Rig, decode, depth_error, simulate};

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let rig_text = r#"{"camera": {"width": 640, "height": 480, "fx": 575, "fy": 575, "cx": 319.5, "cy": 239.5},
            "projector": {"width": 1024, "height": 768, "fx": 1400, "fy": 1400, "cx": 511.5, "cy": 383.5},
            "projector_from_camera": {"rotation_vector": [0, 0.2, 0], "translation_mm": [-120, 0, 10]},
            "pattern": {"orientation": "vertical", "stripe_width_px": 8, "offset_px": 0,
                        "de_bruijn": {"colors": 6, "window": 4}}}"#;
    let rig = Rig::parse_json(rig_text)?;
    let model = HandModel::new(&HandShape::default())?;
    let mut pose = HandPose::default();
    pose.set_translation(DVec3::new(0.0, 70.0, 470.0));
    pose.set_rotation_vector(DVec3::new(0.2, 0.0, -std::f64::consts::FRAC_PI_2));
    for f in [Finger::Index, Finger::Middle, Finger::Ring, Finger::Little] {
        pose.0[f.first_dof() + 2] = 0.35;
        pose.0[f.first_dof() + 3] = 0.5;
    }
    pose[Dof::ThumbMcpFlexion] = 0.3;
    let frames = model.kinematics.forward(&pose);
    let skinned = model.skin.skin(&frames);
    let desk = Plane::through(DVec3::new(0.0, 0.0, 520.0), DVec3::new(0.0, -0.3, -1.0));
    let scene = Scene::default().with_skin(&model.skin, &skinned)?.with_plane(desk);
    let t = std::time::Instant::now();
    let capture = simulate(&rig, &scene, &CaptureParams::default());
    println!("simulated 640×480 in {:.0} ms", t.elapsed().as_secs_f64() * 1e3);
    let t = std::time::Instant::now();
    let decoded = decode(&rig, &capture.rgb, &DecodeParams::default())?;
    let ms = t.elapsed().as_secs_f64() * 1e3;
    let (error, coverage) = depth_error(&decoded, &capture.depth, &capture.stripe);
    let wrong = (0..capture.stripe.len())
        .filter(|i| {
            decoded.stripe[*i] >= 0 && capture.stripe[*i] >= 0 && (decoded.stripe[*i] - capture.stripe[*i]).abs() > 0
        })
        .count();
    let labelled = decoded.stripe.iter().filter(|s| **s >= 0).count();
    println!(
        "decoded in {ms:.0} ms: {:.1} % of the lit pixels have depth, mean |error| {error:.2} mm; \
         {wrong} of {labelled} labelled pixels carry a wrong stripe",
        100.0 * coverage
    );
    let (w, h) = (capture.width as u32, capture.height as u32);
    let img = image::RgbImage::from_fn(3 * w, h, |x, y| {
        if x < w {
            image::Rgb(capture.rgb[(y * w + x) as usize])
        } else if x >= 2 * w {
            let i = (y * w + x - 2 * w) as usize;
            let z = decoded.depth[i] as f64;
            if z <= 0.0 {
                image::Rgb([0, 0, 0])
            } else {
                let e = (z - capture.depth[i] as f64).abs();
                let g = (255.0 * (1.0 - (z - 420.0) / 160.0)).clamp(30.0, 255.0) as u8;
                if e > 5.0 { image::Rgb([255, 0, 0]) } else { image::Rgb([g, g, g]) }
            }
        } else {
            let s = capture.stripe[(y * w + x - w) as usize];
            if s < 0 {
                image::Rgb([0, 0, 0])
            } else {
                let v = (s as u32 * 53 % 200 + 40) as u8;
                image::Rgb([v, 255 - v, (s as u32 * 97 % 255) as u8])
            }
        }
    });
    let out = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../../docs/img/stripes_capture.png");
    img.save(&out)?;
    // the capture alone and its rig, for `mlfm range`
    let dir = std::env::temp_dir();
    let (w, h) = (capture.width as u32, capture.height as u32);
    image::RgbImage::from_fn(w, h, |x, y| image::Rgb(capture.rgb[(y * w + x) as usize]))
        .save(dir.join("mlfm_capture.png"))?;
    std::fs::write(dir.join("mlfm_rig.json"), rig_text)?;
    println!("wrote {} and {}", dir.join("mlfm_capture.png").display(), dir.join("mlfm_rig.json").display());
    println!("wrote {}", out.display());
    Ok(())
}
