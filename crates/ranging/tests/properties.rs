//! Property tests: generated patterns, distortion round trips, projector–camera triangulation, and the
//! rig reader on bad input.
#![allow(clippy::unwrap_used)]

use glam::DVec3;
use mlfm_ranging::{Device, Orientation, Pattern, Rig, de_bruijn, de_bruijn_stripes};
use proptest::prelude::*;

fn rig_json(distortion: [f64; 5], rotation: [f64; 3], translation: [f64; 3], pattern: &str) -> String {
    format!(
        r#"{{"camera": {{"width": 640, "height": 480, "fx": 575, "fy": 570, "cx": 319.5, "cy": 239.5, "skew": 0.001, "distortion": {:?}}},
            "projector": {{"width": 1024, "height": 768, "fx": 1400, "fy": 1400, "cx": 511.5, "cy": 383.5, "distortion": {:?}}},
            "projector_from_camera": {{"rotation_vector": {:?}, "translation_mm": {:?}}},
            "pattern": {pattern}}}"#,
        distortion,
        distortion.map(|d| d * 0.5),
        rotation,
        translation
    )
}

const GENERATED: &str =
    r#"{"orientation": "vertical", "stripe_width_px": 4, "offset_px": 8, "de_bruijn": {"colors": 7, "window": 4}}"#;

proptest! {
    /// De Bruijn B(k, n) holds every word of length n exactly once (cyclically).
    #[test]
    fn de_bruijn_holds_every_word_once(k in 2usize..6, n in 1usize..5) {
        let s = de_bruijn(k, n);
        prop_assert_eq!(s.len(), k.pow(n as u32));
        let mut seen = std::collections::HashSet::new();
        for i in 0..s.len() {
            let word: Vec<usize> = (0..n).map(|j| s[(i + j) % s.len()]).collect();
            prop_assert!(seen.insert(word));
        }
    }

    /// Generated stripes: unique windows, no equal neighbours, the documented length.
    #[test]
    fn generated_patterns_have_unique_windows(k in 3usize..8, window in 2usize..5) {
        let stripes = de_bruijn_stripes(k, window).unwrap();
        prop_assert_eq!(stripes.len(), (k - 1).pow(window as u32 - 1) + window - 1);
        let p = Pattern::generated(Orientation::Vertical, 4, 0, k, window).unwrap();
        prop_assert!(p.validate(window).is_ok());
    }

    /// Distortion round trip: the undistorted ray of a projected point points at it.
    #[test]
    fn project_then_ray(x in -0.5f64..0.5, y in -0.4f64..0.4, k1 in -0.3f64..0.3, k2 in -0.1f64..0.1,
                        p1 in -0.005f64..0.005, p2 in -0.005f64..0.005) {
        let d = Device { skew: 0.001, distortion: [k1, k2, p1, p2, 0.0], ..Device::pinhole(640, 480, 575.0, 570.0, 319.5, 239.5) };
        let p = DVec3::new(x, y, 1.0) * 600.0;
        let r = d.ray(d.project(p));
        prop_assert!((r - DVec3::new(x, y, 1.0)).length() < 1e-9, "{r} vs {x} {y}");
    }

    /// Undistortion by Newton's method from a nearby pixel's result lands where the fixed-point
    /// iteration does, and on the projected point.
    #[test]
    fn normalise_near_agrees(x in -0.5f64..0.5, y in -0.4f64..0.4, k1 in -0.3f64..0.3, k2 in -0.1f64..0.1,
                             p1 in -0.005f64..0.005, p2 in -0.005f64..0.005, dx in -8.0f64..8.0, dy in -8.0f64..8.0) {
        let d = Device { skew: 0.001, distortion: [k1, k2, p1, p2, 0.0], ..Device::pinhole(640, 480, 575.0, 570.0, 319.5, 239.5) };
        let pixel = d.project(DVec3::new(x, y, 1.0));
        let near = d.normalise(pixel + glam::DVec2::new(dx, dy));
        let n = d.normalise_near(pixel, near);
        prop_assert!((n - d.normalise(pixel)).length() < 1e-10, "{n} vs {}", d.normalise(pixel));
        prop_assert!((n - glam::DVec2::new(x, y)).length() < 1e-9, "{n} vs {x} {y}");
    }

    /// Undistortion along a line, each pixel started from the last one's result and inverse Jacobian,
    /// lands where the fixed-point iteration does for every pixel of the line.
    #[test]
    fn normalise_along_agrees(x in -0.5f64..0.5, y in -0.4f64..0.4, k1 in -0.3f64..0.3, k2 in -0.1f64..0.1,
                              p1 in -0.005f64..0.005, p2 in -0.005f64..0.005,
                              steps in prop::collection::vec(-12.0f64..12.0, 1..12)) {
        let d = Device { skew: 0.001, distortion: [k1, k2, p1, p2, 0.0], ..Device::pinhole(640, 480, 575.0, 570.0, 319.5, 239.5) };
        let mut pixel = d.project(DVec3::new(x, y, 1.0));
        let mut last = None;
        for step in steps {
            let n = d.normalise_along(pixel, &mut last);
            prop_assert!((n - d.normalise(pixel)).length() < 1e-10, "{n} vs {} at {pixel}", d.normalise(pixel));
            pixel.x += step;
        }
    }

    /// Triangulation round trip for points both devices see, with distortion.
    #[test]
    fn triangulate_round_trip(x in -120f64..120.0, y in -90f64..90.0, z in 350f64..900.0, k1 in -0.2f64..0.2) {
        let rig = Rig::parse_json(&rig_json([k1, 0.01, 0.001, -0.001, 0.0], [0.0, -0.2, 0.0], [-120.0, 0.0, 10.0], GENERATED)).unwrap();
        let p = DVec3::new(x, y, z);
        let column = rig.projector_coordinate(p).unwrap();
        let back = rig.triangulate(rig.camera.project(p), column, 200.0, 1500.0).unwrap();
        prop_assert!(back.distance(p) < 1e-4, "{back} vs {p}");
    }

    /// The rig reader never panics on arbitrary text.
    #[test]
    fn rig_reader_never_panics(text in ".{0,300}") {
        let _ = Rig::parse_json(&text);
    }
}

#[test]
fn bad_rigs_are_explained() {
    let ok = rig_json([0.0; 5], [0.0, -0.2, 0.0], [-120.0, 0.0, 10.0], GENERATED);
    assert!(Rig::parse_json(&ok).is_ok());
    let err = |text: &str| Rig::parse_json(text).unwrap_err();
    assert!(err(&ok.replace("\"fx\": 575", "\"fx\": -5")).contains("camera: focal lengths must be positive"));
    assert!(err(&ok.replace("\"fy\": 570, ", "")).contains("camera: missing field \"fy\""));
    assert!(err(&ok.replace("[-120.0, 0.0, 10.0]", "[0.0, 0.0, 0.0]")).contains("baseline"));
    let repeated = r##"{"orientation": "vertical", "stripe_width_px": 8, "colors": ["#FF0000", "#00FF00", "#0000FF", "#FF0000", "#00FF00", "#0000FF"]}"##;
    assert!(err(&rig_json([0.0; 5], [0.0, -0.2, 0.0], [-120.0, 0.0, 10.0], repeated)).contains("repeat"));
    let neighbours =
        r##"{"orientation": "vertical", "stripe_width_px": 8, "colors": ["#FF0000", "#FF0000", "#0000FF"]}"##;
    assert!(err(&rig_json([0.0; 5], [0.0, -0.2, 0.0], [-120.0, 0.0, 10.0], neighbours)).contains("same colour"));
    let wide = r#"{"orientation": "vertical", "stripe_width_px": 30, "de_bruijn": {"colors": 7, "window": 4}}"#;
    assert!(err(&rig_json([0.0; 5], [0.0, -0.2, 0.0], [-120.0, 0.0, 10.0], wide)).contains("beyond the projector"));
    assert!(err("{").contains("JSON"));
    let file = std::env::temp_dir().join(format!("mlfm-rig-missing-{}.json", std::process::id()));
    let e = Rig::read(&file).unwrap_err().to_string();
    assert!(e.contains("mlfm-rig-missing") && e.contains("cannot read"), "{e}");
}

#[test]
fn stripes_and_edges_agree() {
    let p = Pattern::generated(Orientation::Horizontal, 6, 10, 5, 3).unwrap();
    for i in 0..p.colors.len() {
        let centre = p.edge(i) + 3.0;
        assert_eq!(p.stripe_at(centre), Some(i));
        assert_eq!(p.stripe_at(p.edge(i) + 0.01), Some(i));
    }
    assert_eq!(p.stripe_at(p.edge(0) - 0.01), None);
    assert_eq!(p.stripe_at(p.edge(p.colors.len()) + 0.01), None);
}

/// A small capture: a ball in front of a wall. Lit pixels carry the stripe their true point projects
/// to, the ball casts a shadow on the wall, and the stripes show in the image.
#[test]
fn simulated_capture_is_consistent() {
    use glam::DVec2;
    use mlfm_ranging::CaptureParams;
    let rig = Rig::parse_json(
        r#"{"camera": {"width": 320, "height": 240, "fx": 300, "fy": 300, "cx": 159.5, "cy": 119.5},
            "projector": {"width": 1024, "height": 768, "fx": 1400, "fy": 1400, "cx": 511.5, "cy": 383.5},
            "projector_from_camera": {"rotation_vector": [0, 0.2, 0], "translation_mm": [-120, 0, 10]},
            "pattern": {"orientation": "vertical", "stripe_width_px": 24, "offset_px": 0,
                        "de_bruijn": {"colors": 5, "window": 3}}}"#,
    )
    .unwrap();
    let capture = ball_and_wall(&rig, &CaptureParams::default());
    let (mut lit, mut shadow) = (0, 0);
    for y in 0..240 {
        for x in 0..320 {
            let i = y * 320 + x;
            let z = capture.depth[i] as f64;
            assert!(z > 0.0);
            let p = rig.camera.ray(DVec2::new(x as f64, y as f64)) * z;
            let s = capture.stripe[i];
            if s >= 0 {
                lit += 1;
                let c = rig.projector_coordinate(p).unwrap();
                assert_eq!(rig.pattern.stripe_at(c), Some(s as usize), "pixel ({x}, {y})");
            } else if z > 550.0 && rig.pattern.stripe_at(rig.projector_coordinate(p).unwrap()).is_some() {
                shadow += 1; // a wall point inside the stripes yet unlit: the ball's shadow
            }
        }
    }
    assert!(lit > 20000 && shadow > 400, "lit {lit}, shadow {shadow}");
    let reds: Vec<u8> = capture.rgb.iter().map(|c| c[0]).collect();
    assert!(reds.iter().max().unwrap() - reds.iter().min().unwrap() > 100);
    // decoded from the image and the rig alone: most lit pixels get a depth within a few mm
    let params = mlfm_ranging::DecodeParams { window: 3, ..Default::default() };
    let decoded = mlfm_ranging::decode(&rig, &capture.rgb, &params).unwrap();
    let (error, coverage) = mlfm_ranging::depth_error(&decoded, &capture.depth, &capture.stripe);
    println!("decoded: coverage {coverage:.3}, mean error {error:.2} mm");
    assert!(coverage > 0.85 && error < 1.5, "coverage {coverage}, error {error} mm");
    // the issue's figures over each surface that both devices see
    // (a 320×240 camera of f = 300 px: one pixel is 8.7 mm of depth on the wall, hence a wider std)
    for (name, surface, min_coverage, max_std, max_gross) in [
        ("ball", (|l: u8| l > 0 && l < 32) as fn(u8) -> bool, 0.65, 1.2, 0.03),
        ("wall", |l: u8| l >= 32, 0.9, 1.5, 0.005),
    ] {
        let s = mlfm_ranging::score(&decoded, &capture.depth, &capture.stripe, &capture.label, surface);
        println!("{name}: {s}");
        assert!(s.coverage() >= min_coverage, "{name}: {s:?}");
        assert!(s.mean_mm.abs() <= 0.3 && s.std_mm <= max_std, "{name}: {s:?}");
        assert!(s.gross_fraction() <= max_gross, "{name}: {s:?}");
    }
    assert!(mlfm_ranging::decode(&rig, &capture.rgb[1..], &params).is_err());
}

proptest! {
    /// Decoding never panics on arbitrary images.
    #[test]
    fn decoding_arbitrary_images_never_panics(pixels in proptest::collection::vec(proptest::array::uniform3(0u8..), 48 * 32)) {
        let rig = Rig::parse_json(&format!(
            r#"{{"camera": {{"width": 48, "height": 32, "fx": 50, "fy": 50, "cx": 23.5, "cy": 15.5}},
                "projector": {{"width": 1024, "height": 768, "fx": 1400, "fy": 1400, "cx": 511.5, "cy": 383.5}},
                "projector_from_camera": {{"rotation_vector": [0, 0.2, 0], "translation_mm": [-120, 0, 10]}},
                "pattern": {GENERATED}}}"#
        )).unwrap();
        for identity in [mlfm_ranging::Identity::Windows, mlfm_ranging::Identity::MultiPassDp] {
            let params = mlfm_ranging::DecodeParams { identity, ..Default::default() };
            let decoded = mlfm_ranging::decode(&rig, &pixels, &params).unwrap();
            prop_assert!(decoded.depth.iter().all(|z| z.is_finite() && *z >= 0.0));
            // the rows on rayon's threads: the same output
            let parallel = mlfm_ranging::DecodeParams { parallel: true, ..params };
            prop_assert_eq!(mlfm_ranging::decode(&rig, &pixels, &parallel).unwrap(), decoded);
        }
    }
}

/// The reference rig and scene ([`mlfm_ranging::example`]: 640×480, 8-px stripes, 6 colours, window
/// 4, a hand over a desk at 470–520 mm): the issue's figures, measured (docs/RANGING.md). The desk meets the targets
/// (≥ 95 % decoded, mean within ±0.15 mm, std ≤ 1.1 mm, ≤ 0.5 % gross); the hand does not yet
/// (outline pixels at grazing angles): its bounds here are today's figures with a margin.
#[test]
fn a_hand_over_a_desk_decodes_with_the_measured_accuracy() {
    use mlfm_kinematics::HandShape;
    use mlfm_models::{HandModel, Scene};
    use mlfm_ranging::{CaptureParams, DecodeParams, decode, example, score, simulate};
    let rig = Rig::parse_json(example::RIG_JSON).unwrap();
    let model = HandModel::new(&HandShape::default()).unwrap();
    let skinned = model.skin.skin(&model.kinematics.forward(&example::hand_pose()));
    let desk = example::desk();
    let scene = Scene::default().with_skin(&model.skin, &skinned).unwrap().with_plane(desk);
    let capture = simulate(&rig, &scene, &CaptureParams::default());
    let decoded = decode(&rig, &capture.rgb, &DecodeParams::default()).unwrap();
    // the rows on rayon's threads give the same output bit for bit
    let parallel = DecodeParams { parallel: true, ..DecodeParams::default() };
    assert!(decode(&rig, &capture.rgb, &parallel).unwrap() == decoded, "the parallel decode differs");
    let hand = score(&decoded, &capture.depth, &capture.stripe, &capture.label, |l| l > 0 && l < 32);
    let desk = score(&decoded, &capture.depth, &capture.stripe, &capture.label, |l| l >= 32);
    println!("hand {hand:?}\ndesk {desk:?}");
    assert!(desk.coverage() >= 0.95 && desk.mean_mm.abs() <= 0.15 && desk.std_mm <= 1.1, "{desk:?}");
    assert!(desk.gross_fraction() <= 0.005, "{desk:?}");
    assert!(hand.seen > 10_000, "{hand:?}");
    assert!(hand.coverage() >= 0.88 && hand.mean_mm.abs() <= 0.2 && hand.std_mm <= 1.0, "{hand:?}");
    assert!(hand.gross_fraction() <= 0.015, "{hand:?}");
    // Zhang et al.'s multi-pass dynamic programming instead of the window votes: more of the hand
    // (91.9 % measured against 89.8 %), a few more gross errors (1.59 % against 1.12 %), the desk alike
    let params = DecodeParams { identity: mlfm_ranging::Identity::MultiPassDp, ..DecodeParams::default() };
    let dp = decode(&rig, &capture.rgb, &params).unwrap();
    let dp_hand = score(&dp, &capture.depth, &capture.stripe, &capture.label, |l| l > 0 && l < 32);
    let dp_desk = score(&dp, &capture.depth, &capture.stripe, &capture.label, |l| l >= 32);
    println!("multi-pass DP: hand {dp_hand:?}\ndesk {dp_desk:?}");
    assert!(dp_hand.coverage() >= hand.coverage() + 0.01 && dp_hand.gross_fraction() <= 0.02, "{dp_hand:?}");
    // without the fill along the stripes, less of the hand has depth (81.4 % measured), and what the
    // fill adds is no worse than the rest: the gross errors do not grow
    let unfilled = DecodeParams { fill_along_stripes: (0, 0.0), ..DecodeParams::default() };
    let raw = decode(&rig, &capture.rgb, &unfilled).unwrap();
    let raw_hand = score(&raw, &capture.depth, &capture.stripe, &capture.label, |l| l > 0 && l < 32);
    println!("without the fill: hand {raw_hand:?}");
    assert!(hand.coverage() >= raw_hand.coverage() + 0.05, "{raw_hand:?}");
    assert!(hand.gross_fraction() <= raw_hand.gross_fraction() + 0.001, "{raw_hand:?}");
    // identities passed on from the row above or below: a few more pixels, but more of them wrong
    // (90.3 % decoded and 1.44 % gross against 89.8 % and 1.12 % measured), so off by default
    let propagated = DecodeParams { propagate_identities: true, ..DecodeParams::default() };
    let prop = decode(&rig, &capture.rgb, &propagated).unwrap();
    let prop_hand = score(&prop, &capture.depth, &capture.stripe, &capture.label, |l| l > 0 && l < 32);
    println!("with identities propagated: hand {prop_hand:?}");
    assert!(prop_hand.gross_fraction() > hand.gross_fraction() + 0.001, "{prop_hand:?}");
    assert!(dp_desk.coverage() >= 0.95 && dp_desk.gross_fraction() <= 0.005, "{dp_desk:?}");
}

/// The ball-and-wall scene of [`simulated_capture_is_consistent`] through `rig`, with `params`.
fn ball_and_wall(rig: &Rig, params: &mlfm_ranging::CaptureParams) -> mlfm_ranging::Capture {
    use glam::DAffine3;
    use mlfm_kinematics::Segment;
    use mlfm_models::{EllipsoidSpec, Plane, PosedEllipsoid, PosedEllipsoids, Scene};
    let spec = EllipsoidSpec { segment: Segment::Palm, center: DVec3::ZERO, radii: DVec3::splat(40.0) };
    let camera_from_unit = DAffine3::from_translation(DVec3::new(0.0, 0.0, 420.0)) * spec.segment_from_unit();
    let ball = PosedEllipsoid { spec, camera_from_unit, unit_from_camera: camera_from_unit.inverse() };
    let scene = Scene::default()
        .with_ellipsoids(PosedEllipsoids { items: vec![ball] })
        .with_plane(Plane::through(DVec3::new(0.0, 0.0, 560.0), DVec3::NEG_Z));
    mlfm_ranging::simulate(rig, &scene, params)
}

/// Horizontal stripes (a projector below the camera: a vertical baseline) decode along image columns
/// as well as vertical ones along rows: the same scene, the same figures within the same bounds.
#[test]
fn horizontal_stripes_decode_like_vertical_ones() {
    use mlfm_ranging::{CaptureParams, DecodeParams, decode, score};
    let rig_for = |orientation: &str, rotation: &str, translation: &str| {
        Rig::parse_json(&format!(
            r#"{{"camera": {{"width": 320, "height": 240, "fx": 300, "fy": 300, "cx": 159.5, "cy": 119.5}},
                "projector": {{"width": 1024, "height": 1024, "fx": 1400, "fy": 1400, "cx": 511.5, "cy": 511.5}},
                "projector_from_camera": {{"rotation_vector": {rotation}, "translation_mm": {translation}}},
                "pattern": {{"orientation": "{orientation}", "stripe_width_px": 24, "offset_px": 0,
                            "de_bruijn": {{"colors": 5, "window": 3}}}}}}"#
        ))
        .unwrap()
    };
    let vertical = rig_for("vertical", "[0, 0.2, 0]", "[-120, 0, 10]");
    let horizontal = rig_for("horizontal", "[-0.2, 0, 0]", "[0, -120, 10]");
    let params = DecodeParams { window: 3, ..Default::default() };
    let mut figures = Vec::new();
    for rig in [&vertical, &horizontal] {
        let capture = ball_and_wall(rig, &CaptureParams::default());
        let decoded = decode(rig, &capture.rgb, &params).unwrap();
        let parallel = DecodeParams { parallel: true, ..params.clone() };
        assert!(decode(rig, &capture.rgb, &parallel).unwrap() == decoded, "the parallel decode differs");
        let ball = score(&decoded, &capture.depth, &capture.stripe, &capture.label, |l| l > 0 && l < 32);
        let wall = score(&decoded, &capture.depth, &capture.stripe, &capture.label, |l| l >= 32);
        println!("{:?}: ball {ball}\n          wall {wall}", rig.pattern.orientation);
        assert!(ball.seen > 1500 && wall.seen > 15000, "{ball:?} {wall:?}");
        assert!(ball.coverage() >= 0.8 && ball.mean_mm.abs() <= 0.3 && ball.std_mm <= 1.2, "{ball:?}");
        assert!(wall.coverage() >= 0.9 && wall.mean_mm.abs() <= 0.3 && wall.std_mm <= 1.5, "{wall:?}");
        assert!(ball.gross_fraction() <= 0.04 && wall.gross_fraction() <= 0.005, "{ball:?} {wall:?}");
        figures.push((ball.coverage(), wall.coverage()));
    }
    // the two orientations see the scene alike: coverage within a few per cent
    assert!((figures[0].1 - figures[1].1).abs() < 0.05, "{figures:?}");
}

/// A rig written by `to_json` (explicit colours, the least unique window, the crosstalk) reads back
/// unchanged.
#[test]
fn rig_json_round_trip() {
    let mut rig = Rig::parse_json(mlfm_ranging::example::RIG_JSON).unwrap();
    rig.color_crosstalk = Some(glam::DMat3::from_cols(
        DVec3::new(0.9, 0.2, 0.05),
        DVec3::new(0.25, 0.8, 0.2),
        DVec3::new(0.05, 0.3, 0.85),
    ));
    let back = Rig::parse_json(&rig.to_json()).unwrap();
    assert_eq!(back.pattern, rig.pattern);
    assert_eq!(back.camera, rig.camera);
    assert_eq!(back.projector, rig.projector);
    assert!(back.projector_from_camera.abs_diff_eq(rig.projector_from_camera, 1e-12));
    assert!(back.color_crosstalk.unwrap().abs_diff_eq(rig.color_crosstalk.unwrap(), 1e-15));
    // a singular or malformed crosstalk is refused, naming the field
    for bad in [r#"[[1,0,0],[0,1,0],[1,1,0]]"#, r#"[[1,0],[0,1]]"#, r#""red""#] {
        let text = mlfm_ranging::example::RIG_JSON.replacen('{', &format!(r#"{{"color_crosstalk": {bad}, "#), 1);
        let e = Rig::parse_json(&text).unwrap_err();
        assert!(e.contains("color_crosstalk"), "{e}");
    }
}

/// Strong colour crosstalk (a camera whose filters overlap much more than the default's) misreads
/// stripe colours; the crosstalk calibrated from one capture of the pattern on a plain wall recovers
/// the simulated mixing and most of the decoding. Two cameras: off-diagonal responses up to 0.3 (the
/// uncalibrated decoder still reads a quarter of the desk: refinement from no crosstalk finds it) and
/// up to 0.4 (it reads almost nothing: the clustering bootstrap finds it). Bounds: the figures
/// measured (docs/RANGING.md) with a margin; the hand stays below the desk because the skin's tint
/// acts after the mixing in the simulator (`albedo ⊙ (M c)`), which unmixing cannot undo.
#[test]
fn crosstalk_calibrated_from_a_plain_wall() {
    use glam::DMat3;
    use mlfm_kinematics::HandShape;
    use mlfm_models::{HandModel, Plane, Scene};
    use mlfm_ranging::{CaptureParams, DecodeParams, calibrate_crosstalk, decode, example, score, simulate};
    let rig = Rig::parse_json(example::RIG_JSON).unwrap();
    let model = HandModel::new(&HandShape::default()).unwrap();
    let skinned = model.skin.skin(&model.kinematics.forward(&example::hand_pose()));
    let scene = Scene::default().with_skin(&model.skin, &skinned).unwrap().with_plane(example::desk());
    // (crosstalk, least calibrated hand coverage)
    let cameras = [
        (DMat3::from_cols(DVec3::new(0.8, 0.25, 0.05), DVec3::new(0.22, 0.75, 0.25), DVec3::new(0.04, 0.3, 0.75)), 0.6),
        (DMat3::from_cols(DVec3::new(0.75, 0.35, 0.08), DVec3::new(0.3, 0.7, 0.35), DVec3::new(0.06, 0.4, 0.7)), 0.4),
    ];
    for (strong, least_hand) in cameras {
        let params = CaptureParams { crosstalk: strong, ..CaptureParams::default() };
        // the calibration capture: a plain wall (white paper) at 500 mm, another seed of noise
        let wall =
            Scene::default().with_plane(Plane::through(DVec3::new(0.0, 0.0, 500.0), DVec3::new(0.0, -0.1, -1.0)));
        let plain = simulate(&rig, &wall, &CaptureParams { desk_albedo: [0.8, 0.8, 0.78], seed: 9, ..params.clone() });
        let fit = calibrate_crosstalk(&rig, &plain.rgb, &DecodeParams::default()).unwrap();
        println!("fit {fit:?}");
        let truth = strong / ((strong.x_axis.x + strong.y_axis.y + strong.z_axis.z) / 3.0);
        for j in 0..3 {
            let (a, b) = (fit.crosstalk.col(j), truth.col(j));
            assert!((a - b).length() < 0.05 * b.length(), "column {j}: {a} vs {b}");
        }
        assert!(fit.pixels > 30_000 && fit.colors >= 4 && fit.rms < 0.03, "{fit:?}");
        // the hand over the desk under the same camera, decoded without and with the calibration
        let capture = simulate(&rig, &scene, &params);
        let calibrated = Rig { color_crosstalk: Some(fit.crosstalk), ..rig.clone() };
        let mut scores = Vec::new();
        for r in [&rig, &calibrated] {
            let decoded = decode(r, &capture.rgb, &DecodeParams::default()).unwrap();
            let hand = score(&decoded, &capture.depth, &capture.stripe, &capture.label, |l| l > 0 && l < 32);
            let desk = score(&decoded, &capture.depth, &capture.stripe, &capture.label, |l| l >= 32);
            println!("calibrated {}: hand {hand}\n                  desk {desk}", r.color_crosstalk.is_some());
            scores.push((hand, desk));
        }
        let ((hand0, desk0), (hand1, desk1)) = (scores[0], scores[1]);
        assert!(desk1.coverage() >= 0.95 && desk1.gross_fraction() <= 0.01, "{desk1:?}");
        assert!(desk1.mean_mm.abs() <= 0.15 && desk1.std_mm <= 1.1, "{desk1:?}");
        assert!(desk1.coverage() > desk0.coverage() + 0.5, "{desk0:?} -> {desk1:?}");
        assert!(hand1.coverage() >= least_hand && hand1.coverage() > hand0.coverage() + 0.25, "{hand0:?} -> {hand1:?}");
        assert!(hand1.gross_fraction() < hand0.gross_fraction(), "{hand0:?} -> {hand1:?}");
    }
    // a capture that is not of the pattern on a surface is refused with a reason
    let dark = vec![[3u8, 2, 4]; 640 * 480];
    let e = calibrate_crosstalk(&rig, &dark, &DecodeParams::default()).unwrap_err();
    assert!(e.contains("plain"), "{e}");
    assert!(calibrate_crosstalk(&rig, &dark[1..], &DecodeParams::default()).is_err());
}
