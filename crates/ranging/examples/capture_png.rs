//! A simulated colour-stripe capture of a typing hand over a desk, with its true stripe labels, as
//! docs/img/stripes_capture.png (left: the camera image; right: stripe index, shadows black).

use glam::DVec3;
use mlfm_kinematics::{Dof, Finger, HandPose, HandShape};
use mlfm_models::{HandModel, Plane, Scene};
use mlfm_ranging::{CaptureParams, Rig, simulate};

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let rig = Rig::parse_json(
        r#"{"camera": {"width": 640, "height": 480, "fx": 575, "fy": 575, "cx": 319.5, "cy": 239.5},
            "projector": {"width": 1024, "height": 768, "fx": 1400, "fy": 1400, "cx": 511.5, "cy": 383.5},
            "projector_from_camera": {"rotation_vector": [0, 0.2, 0], "translation_mm": [-120, 0, 10]},
            "pattern": {"orientation": "vertical", "stripe_width_px": 4, "offset_px": 74,
                        "de_bruijn": {"colors": 7, "window": 4}}}"#,
    )?;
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
    let (w, h) = (capture.width as u32, capture.height as u32);
    let img = image::RgbImage::from_fn(2 * w, h, |x, y| {
        if x < w {
            image::Rgb(capture.rgb[(y * w + x) as usize])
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
    println!("wrote {}", out.display());
    Ok(())
}
