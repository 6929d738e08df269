//! A simulated colour-stripe capture of a hand over a desk, decoded, as docs/img/stripes_capture.png:
//! top the camera image and the decoded stripe labels (black: unknown), bottom the decoded depth (grey
//! by depth, black unknown) and the error map against the truth (blue −3 mm, white 0, red +3 mm,
//! magenta more than 5 mm off). Prints the figures for the hand and the desk.

use mlfm_kinematics::HandShape;
use mlfm_models::{HandModel, Scene};
use mlfm_ranging::{CaptureParams, DecodeParams, Rig, decode, depth_error, simulate};

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let rig_text = mlfm_ranging::example::RIG_JSON;
    let rig = Rig::parse_json(rig_text)?;
    let model = HandModel::new(&HandShape::default())?;
    let frames = model.kinematics.forward(&mlfm_ranging::example::hand_pose());
    let skinned = model.skin.skin(&frames);
    let desk = mlfm_ranging::example::desk();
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
    for (name, surface) in [("hand", (|l: u8| l > 0 && l < 32) as fn(u8) -> bool), ("desk", |l: u8| l >= 32)] {
        let s = mlfm_ranging::score(&decoded, &capture.depth, &capture.stripe, &capture.label, surface);
        println!("{name}: {s}");
    }
    println!(
        "decoded in {ms:.0} ms: {:.1} % of the lit pixels have depth, mean |error| {error:.2} mm; \
         {wrong} of {labelled} labelled pixels carry a wrong stripe",
        100.0 * coverage
    );
    let (w, h) = (capture.width as u32, capture.height as u32);
    let stripe_colour = |s: i32| {
        let v = (s as u32 * 53 % 200 + 40) as u8;
        image::Rgb([v, 255 - v, (s as u32 * 97 % 255) as u8])
    };
    // 2 × 2: the capture | the decoded stripe labels (black unknown) / the decoded depth (grey, black
    // unknown) | the error map (decoded − true: blue −3 mm … white 0 … red +3 mm, magenta beyond 5 mm)
    let img = image::RgbImage::from_fn(2 * w, 2 * h, |x, y| {
        let (panel, x, y) = ((x / w) + 2 * (y / h), x % w, y % h);
        let i = (y * w + x) as usize;
        let z = decoded.depth[i] as f64;
        match panel {
            0 => image::Rgb(capture.rgb[i]),
            1 => {
                if decoded.stripe[i] < 0 {
                    image::Rgb([0, 0, 0])
                } else {
                    stripe_colour(decoded.stripe[i])
                }
            }
            2 => {
                if z <= 0.0 {
                    image::Rgb([0, 0, 0])
                } else {
                    let g = (255.0 * (1.0 - (z - 420.0) / 160.0)).clamp(30.0, 255.0) as u8;
                    image::Rgb([g, g, g])
                }
            }
            _ => {
                if z <= 0.0 || capture.depth[i] <= 0.0 {
                    image::Rgb([0, 0, 0])
                } else {
                    let e = z - capture.depth[i] as f64;
                    if e.abs() > 5.0 {
                        image::Rgb([255, 0, 255])
                    } else {
                        let t = (e / 3.0).clamp(-1.0, 1.0);
                        let (r, b) = if t > 0.0 { (255.0, 255.0 * (1.0 - t)) } else { (255.0 * (1.0 + t), 255.0) };
                        let g = 255.0 * (1.0 - t.abs());
                        image::Rgb([r as u8, g as u8, b as u8])
                    }
                }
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
