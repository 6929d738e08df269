//! Captures for trying `mlfm calibrate-colors` by hand: a camera whose colour filters overlap much
//! (off-diagonal responses up to 0.3), the reference rig and hand of [`mlfm_ranging::example`].
//! Writes into the folder given (default `crosstalk-captures/`): `rig.json` (uncalibrated),
//! `plain.png` (the pattern on a plain wall) and `hand.png` (the hand over the desk).
//!
//! ```text
//! cargo run --release -p mlfm-ranging --example crosstalk_captures -- DIR
//! mlfm calibrate-colors DIR/plain.png --rig DIR/rig.json --out DIR/rig_calibrated.json
//! mlfm range DIR/hand.png --rig DIR/rig.json --out DIR/depth_uncalibrated.png
//! mlfm range DIR/hand.png --rig DIR/rig_calibrated.json --out DIR/depth_calibrated.png
//! ```

use glam::{DMat3, DVec3};
use mlfm_kinematics::HandShape;
use mlfm_models::{HandModel, Plane, Scene};
use mlfm_ranging::{CaptureParams, Rig, example, simulate};

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let dir = std::path::PathBuf::from(std::env::args().nth(1).unwrap_or_else(|| "crosstalk-captures".into()));
    std::fs::create_dir_all(&dir)?;
    let rig = Rig::parse_json(example::RIG_JSON)?;
    std::fs::write(dir.join("rig.json"), rig.to_json() + "\n")?;
    let crosstalk =
        DMat3::from_cols(DVec3::new(0.8, 0.25, 0.05), DVec3::new(0.22, 0.75, 0.25), DVec3::new(0.04, 0.3, 0.75));
    let params = CaptureParams { crosstalk, ..CaptureParams::default() };
    let save = |name: &str, rgb: &[[u8; 3]]| -> Result<(), Box<dyn std::error::Error>> {
        let (w, h) = (rig.camera.width as u32, rig.camera.height as u32);
        let img = image::RgbImage::from_fn(w, h, |x, y| image::Rgb(rgb[(y * w + x) as usize]));
        img.save(dir.join(name))?;
        Ok(())
    };
    let wall = Scene::default().with_plane(Plane::through(DVec3::new(0.0, 0.0, 500.0), DVec3::new(0.0, -0.1, -1.0)));
    let plain = simulate(&rig, &wall, &CaptureParams { desk_albedo: [0.8, 0.8, 0.78], seed: 9, ..params.clone() });
    save("plain.png", &plain.rgb)?;
    let model = HandModel::new(&HandShape::default())?;
    let skinned = model.skin.skin(&model.kinematics.forward(&example::hand_pose()));
    let scene = Scene::default().with_skin(&model.skin, &skinned)?.with_plane(example::desk());
    save("hand.png", &simulate(&rig, &scene, &params).rgb)?;
    println!("wrote {}/rig.json, plain.png, hand.png", dir.display());
    Ok(())
}
