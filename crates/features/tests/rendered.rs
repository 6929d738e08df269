//! Features of rendered hands (a shape other than the model's default) with 1 mm sensor noise: how
//! often each extended finger's tip is found and how far its 3D position is from the true fingertip.

use glam::DVec3;
use mlfm_features::{FeatureExtractor, FeatureParams};
use mlfm_kinematics::{Bone, Finger, HandPose, HandShape, PinholeCamera, Side};
use mlfm_models::{HandModel, Plane, Scene, render};

struct Rng(u64);
impl Rng {
    fn uniform(&mut self) -> f64 {
        self.0 = self.0.wrapping_add(0x9E37_79B9_7F4A_7C15);
        let mut z = self.0;
        z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
        ((z ^ (z >> 31)) >> 11) as f64 / (1u64 << 53) as f64
    }
    fn normal(&mut self) -> f64 {
        let (u, v) = (self.uniform().max(1e-300), self.uniform());
        (-2.0 * u.ln()).sqrt() * (std::f64::consts::TAU * v).cos()
    }
}

#[test]
fn extended_fingertips_are_found_and_located_in_3d() {
    let mut shape = HandShape::from_dimensions(Side::Right, 195.0, 86.0).unwrap_or_else(|e| panic!("{e}"));
    let l = shape.bone_length(Finger::Middle, Bone::Distal).unwrap_or(20.0);
    shape.set_bone_length(Finger::Middle, Bone::Distal, l * 1.05).unwrap_or_else(|e| panic!("{e}"));
    let hand = HandModel::new(&shape).unwrap_or_else(|e| panic!("{e}"));
    let camera = PinholeCamera::vga();
    let mut rng = Rng(5);
    let mut extractor = FeatureExtractor::new(FeatureParams::default());
    let (mut found, mut expected, mut false_tips, mut errors) = (0, 0, 0, Vec::new());
    let (mut labelled, mut labelled_right) = (0, 0);
    let frames = 20;
    for _ in 0..frames {
        let mut pose = HandPose::default();
        pose.set_translation(DVec3::new(
            rng.uniform() * 40.0 - 20.0,
            80.0 + rng.uniform() * 20.0,
            450.0 + rng.uniform() * 80.0,
        ));
        pose.set_rotation_vector(DVec3::new(
            0.15 * rng.normal(),
            0.1 * rng.normal(),
            -std::f64::consts::FRAC_PI_2 + 0.15 * rng.normal(),
        ));
        for f in [Finger::Index, Finger::Middle, Finger::Ring, Finger::Little] {
            pose.0[f.first_dof() + 1] = 0.1 + 0.1 * rng.uniform(); // spread
            pose.0[f.first_dof() + 2] = 0.2 * rng.uniform();
            pose.0[f.first_dof() + 3] = 0.2 * rng.uniform();
        }
        // a fixed desk tilted 20° toward the camera; the hand hovers 12 mm above it at its lowest point
        let normal = DVec3::new(0.0, -0.34, 0.94).normalize();
        let desk = Plane { normal, offset: 560.0 };
        let rest_skin = hand.skin.skin(&hand.kinematics.forward(&pose));
        let farthest = rest_skin.vertices.iter().map(|v| normal.dot(*v)).fold(f64::NEG_INFINITY, f64::max);
        pose.set_translation(pose.translation() + normal * (desk.offset - 12.0 - farthest));
        let frames_k = hand.kinematics.forward(&pose);
        let skin = hand.skin.skin(&frames_k);
        let image = render(
            &Scene::default().with_skin(&hand.skin, &skin).unwrap_or_else(|e| panic!("{e}")).with_plane(desk),
            &camera,
            true,
        );
        let depth: Vec<u16> =
            image.depth.iter().map(|z| if *z > 0.0 { (*z as f64 + rng.normal()).round() as u16 } else { 0 }).collect();
        let features = extractor.extract(&depth, &camera).unwrap_or_else(|e| panic!("{e}"));
        for f in [Finger::Index, Finger::Middle, Finger::Ring, Finger::Little] {
            let truth = frames_k.fingertip(f);
            let px = camera.project(truth);
            expected += 1;
            let best = features.fingertips.iter().filter_map(|t| t.position.map(|p| (t.pixel, p))).min_by(|a, b| {
                let d = |t: &((u32, u32), DVec3)| (t.0.0 as f64 - px.x).hypot(t.0.1 as f64 - px.y);
                d(a).total_cmp(&d(b))
            });
            if let Some((pixel, p)) = best
                && (pixel.0 as f64 - px.x).hypot(pixel.1 as f64 - px.y) < 15.0
            {
                found += 1;
                errors.push(p.distance(truth));
            }
        }
        // labels, where given, name the finger whose true tip is nearest
        for t in &features.fingertips {
            if let Some(label) = t.label {
                labelled += 1;
                let nearest = Finger::ALL
                    .iter()
                    .min_by(|a, b| {
                        let d = |f: &Finger| {
                            let p = camera.project(frames_k.fingertip(*f));
                            (t.pixel.0 as f64 - p.x).hypot(t.pixel.1 as f64 - p.y)
                        };
                        d(a).total_cmp(&d(b))
                    })
                    .copied();
                labelled_right += usize::from(nearest == Some(label));
            }
        }
        // candidates near no true fingertip (thumb included) are false
        let truths: Vec<_> = Finger::ALL.iter().map(|f| camera.project(frames_k.fingertip(*f))).collect();
        false_tips += features
            .fingertips
            .iter()
            .filter(|t| truths.iter().all(|p| (t.pixel.0 as f64 - p.x).hypot(t.pixel.1 as f64 - p.y) >= 15.0))
            .count();
    }
    let rate = found as f64 / expected as f64;
    let mean = errors.iter().sum::<f64>() / errors.len().max(1) as f64;
    println!(
        "extended fingertips found {found}/{expected} ({:.1}%), mean 3D error {mean:.2} mm, {false_tips} false candidates in {frames} frames",
        100.0 * rate
    );
    println!("labels: {labelled_right} of {labelled} right");
    assert_eq!(labelled_right, labelled, "wrong fingertip labels");
    assert!(labelled >= 4 * frames, "too few frames labelled: {labelled}");
    // the targets: ≥ 98 % found, mean error ≤ 4 mm, ≤ 2 false fingertips per 100 frames
    assert!(rate >= 0.98, "found {found} of {expected}");
    assert!(mean <= 4.0, "mean 3D fingertip error {mean:.2} mm");
    assert!(false_tips * 50 <= frames, "{false_tips} false fingertips in {frames} frames");
}

/// The default model's hand, fingers spread a little, pointing up the image 500 mm from the VGA camera.
fn spread_hand_upright() -> (HandModel, PinholeCamera, mlfm_kinematics::HandFrames) {
    let hand = HandModel::new(&HandShape::default()).unwrap_or_else(|e| panic!("{e}"));
    let mut pose = HandPose::default();
    pose.set_translation(DVec3::new(0.0, 60.0, 500.0));
    pose.set_rotation_vector(DVec3::new(0.0, 0.0, -std::f64::consts::FRAC_PI_2));
    for f in [Finger::Index, Finger::Middle, Finger::Ring, Finger::Little] {
        pose.0[f.first_dof() + 1] = 0.12;
    }
    let frames = hand.kinematics.forward(&pose);
    (hand, PinholeCamera::vga(), frames)
}

#[test]
fn a_forearm_entering_from_the_border_is_cut_at_the_wrist() {
    use mlfm_models::{EllipsoidSpec, PosedEllipsoid, PosedEllipsoids};
    let (hand, camera, frames) = spread_hand_upright();
    let skin = hand.skin.skin(&frames);
    // a forearm: an ellipsoid along the hand's −x from the wrist, running off the image's bottom
    let wrist = frames.camera_from_wrist;
    let arm_from_unit = glam::DAffine3 {
        matrix3: wrist.matrix3 * glam::DMat3::from_diagonal(DVec3::new(200.0, 30.0, 24.0)),
        translation: wrist.transform_point3(DVec3::new(-190.0, 0.0, 0.0)),
    };
    let arm = PosedEllipsoid {
        spec: EllipsoidSpec {
            segment: mlfm_kinematics::Segment::Palm,
            center: DVec3::ZERO,
            radii: DVec3::new(200.0, 30.0, 24.0),
        },
        camera_from_unit: arm_from_unit,
        unit_from_camera: arm_from_unit.inverse(),
    };
    let desk = Plane { normal: DVec3::new(0.0, -0.34, 0.94).normalize(), offset: 560.0 };
    let scene = |with_arm: bool| {
        let s = Scene::default().with_skin(&hand.skin, &skin).unwrap_or_else(|e| panic!("{e}")).with_plane(desk);
        if with_arm { s.with_ellipsoids(PosedEllipsoids { items: vec![arm] }) } else { s }
    };
    let to_depth = |img: mlfm_models::DepthImage| img.depth.iter().map(|z| z.round() as u16).collect::<Vec<u16>>();
    let with_arm = to_depth(render(&scene(true), &camera, true));
    let without = to_depth(render(&scene(false), &camera, true));
    let mut extractor = FeatureExtractor::new(FeatureParams::default());
    let hand_only = extractor.extract(&without, &camera).unwrap_or_else(|e| panic!("{e}"));
    let mut extractor = FeatureExtractor::new(FeatureParams::default());
    let cut = extractor.extract(&with_arm, &camera).unwrap_or_else(|e| panic!("{e}"));
    let mut uncut_params = FeatureParams::default();
    uncut_params.segment.cut_forearm = false;
    let uncut = FeatureExtractor::new(uncut_params).extract(&with_arm, &camera).unwrap_or_else(|e| panic!("{e}"));
    println!(
        "hand alone {} px, with forearm uncut {} px, cut {} px",
        hand_only.mask_area, uncut.mask_area, cut.mask_area
    );
    // the arm is gone (no pixel left on the image border) and the hand is kept
    assert!(uncut.mask_area > hand_only.mask_area + 5000);
    assert!(
        cut.contour
            .iter()
            .all(|(x, y)| *x > 0 && *y > 0 && (*x as usize) < camera.width - 1 && (*y as usize) < camera.height - 1)
    );
    assert!(
        (cut.mask_area as f64) > 0.85 * hand_only.mask_area as f64
            && (cut.mask_area as f64) < 1.15 * hand_only.mask_area as f64
    );
    assert_eq!(cut.fingertips.len(), 5);
    // the cut is reported, and none of its corners is taken for a fingertip or a cleft
    assert!(hand_only.wrist.is_none() && uncut.wrist.is_none());
    let wrist = cut.wrist.unwrap_or_else(|| panic!("no wrist cut reported"));
    let margin = FeatureParams::default().wrist_margin_of_k * cut.k as f64;
    assert!(cut.contour.iter().any(|p| wrist.distance(*p) < 1.5), "the contour does not run along the cut");
    assert!(
        cut.fingertips.iter().map(|t| t.pixel).chain(cut.clefts.iter().copied()).all(|p| wrist.distance(p) >= margin)
    );
}

#[test]
fn another_forearm_across_the_image_is_cut_away_on_both_sides() {
    use mlfm_models::{EllipsoidSpec, PosedEllipsoid, PosedEllipsoids};
    let (hand, camera, frames) = spread_hand_upright();
    let skin = hand.skin.skin(&frames);
    let ellipsoid = |camera_from_unit: glam::DAffine3, radii: DVec3| PosedEllipsoid {
        spec: EllipsoidSpec { segment: mlfm_kinematics::Segment::Palm, center: DVec3::ZERO, radii },
        camera_from_unit,
        unit_from_camera: camera_from_unit.inverse(),
    };
    // the hand's own forearm, running off the image's bottom
    let wrist = frames.camera_from_wrist;
    let radii = DVec3::new(200.0, 30.0, 24.0);
    let own = ellipsoid(
        glam::DAffine3 {
            matrix3: wrist.matrix3 * glam::DMat3::from_diagonal(radii),
            translation: wrist.transform_point3(DVec3::new(-190.0, 0.0, 0.0)),
        },
        radii,
    );
    // the other forearm, lying on the desk under the wrist from the image's left edge to its right
    let normal = DVec3::new(0.0, -0.34, 0.94).normalize();
    let desk = Plane { normal, offset: 560.0 };
    let height = desk.offset - normal.dot(wrist.translation);
    let radii = DVec3::new(420.0, 34.0, 28.0);
    let across = DVec3::X;
    let axes = glam::DMat3::from_cols(across, normal.cross(across), normal);
    let other = ellipsoid(
        glam::DAffine3 {
            matrix3: axes * glam::DMat3::from_diagonal(radii),
            translation: wrist.translation + normal * (height - radii.z),
        },
        radii,
    );
    let scene = |arms: Vec<PosedEllipsoid>| {
        Scene::default()
            .with_skin(&hand.skin, &skin)
            .unwrap_or_else(|e| panic!("{e}"))
            .with_plane(desk)
            .with_ellipsoids(PosedEllipsoids { items: arms })
    };
    let to_depth = |img: mlfm_models::DepthImage| img.depth.iter().map(|z| z.round() as u16).collect::<Vec<u16>>();
    let one_arm = to_depth(render(&scene(vec![own]), &camera, true));
    let two_arms = to_depth(render(&scene(vec![own, other]), &camera, true));
    let alone =
        FeatureExtractor::new(FeatureParams::default()).extract(&one_arm, &camera).unwrap_or_else(|e| panic!("{e}"));
    let cut =
        FeatureExtractor::new(FeatureParams::default()).extract(&two_arms, &camera).unwrap_or_else(|e| panic!("{e}"));
    // the lone-arm rule on the same frame: one cut toward the mean of all border pixels
    let mut lone_params = FeatureParams::default();
    lone_params.segment.arm_min_width_mm = f64::INFINITY;
    let lone = FeatureExtractor::new(lone_params).extract(&two_arms, &camera).unwrap_or_else(|e| panic!("{e}"));
    println!(
        "hand with its arm cut {} px; with the other arm across, cut per arm {} px, by the lone-arm rule {} px",
        alone.mask_area, cut.mask_area, lone.mask_area
    );
    assert!(alone.arm_cuts.is_empty());
    assert_eq!(cut.arm_cuts.len(), 2, "both sides of the other arm are cut");
    assert!(lone.mask_area as f64 > 1.3 * alone.mask_area as f64, "the lone-arm rule keeps much of the other arm");
    assert!(
        (cut.mask_area as f64) > 0.85 * alone.mask_area as f64 && (cut.mask_area as f64) < 1.1 * alone.mask_area as f64,
        "the hand is kept and the other arm is gone"
    );
    assert!(
        cut.contour
            .iter()
            .all(|(x, y)| *x > 0 && *y > 0 && (*x as usize) < camera.width - 1 && (*y as usize) < camera.height - 1),
        "no pixel left on the image border"
    );
    assert_eq!(cut.fingertips.len(), alone.fingertips.len());
    // the palm is found where it is without the other arm, and the wrist cut with it
    let (a, c) =
        (alone.wrist.unwrap_or_else(|| panic!("no wrist cut")), cut.wrist.unwrap_or_else(|| panic!("no wrist cut")));
    let moved = (a.center.0 - c.center.0).hypot(a.center.1 - c.center.1);
    assert!(moved < 0.25 * a.limit, "palm centre moved {moved:.1} px");
    // the same fingertips, no new one where the other arm was cut away
    for (a, c) in alone.fingertips.iter().zip(&cut.fingertips) {
        let (d, e) = (a.pixel.0 as f64 - c.pixel.0 as f64, a.pixel.1 as f64 - c.pixel.1 as f64);
        assert!(d.hypot(e) <= 3.0, "fingertip at {:?} alone, {:?} with the other arm", a.pixel, c.pixel);
    }
}
