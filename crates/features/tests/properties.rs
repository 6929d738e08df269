//! Property tests: contour tracing on random blobs, segmentation on arbitrary and synthetic depth maps.

use std::collections::HashSet;

use glam::{DVec2, DVec3};
use mlfm_features::{ContourTracer, Error, SegmentParams, Segmenter};
use mlfm_kinematics::PinholeCamera;
use proptest::prelude::*;

/// A random filled blob: a union of discs, holes filled, reduced to its largest 8-connected component.
fn blob(w: usize, h: usize, discs: &[(f64, f64, f64)]) -> Vec<u8> {
    let mut m = vec![0u8; w * h];
    for y in 0..h {
        for x in 0..w {
            if discs.iter().any(|(cx, cy, r)| (x as f64 - cx).powi(2) + (y as f64 - cy).powi(2) <= r * r) {
                m[y * w + x] = 1;
            }
        }
    }
    // keep the largest 8-connected component
    let mut label = vec![0u32; w * h];
    let mut best = (0, 0u32);
    let mut next = 0;
    for s in 0..w * h {
        if m[s] == 0 || label[s] != 0 {
            continue;
        }
        next += 1;
        let mut stack = vec![s];
        label[s] = next;
        let mut size = 0;
        while let Some(i) = stack.pop() {
            size += 1;
            let (x, y) = ((i % w) as i64, (i / w) as i64);
            for dy in -1..=1 {
                for dx in -1..=1 {
                    let (nx, ny) = (x + dx, y + dy);
                    if nx >= 0 && ny >= 0 && nx < w as i64 && ny < h as i64 {
                        let n = ny as usize * w + nx as usize;
                        if m[n] != 0 && label[n] == 0 {
                            label[n] = next;
                            stack.push(n);
                        }
                    }
                }
            }
        }
        if size > best.0 {
            best = (size, next);
        }
    }
    for i in 0..w * h {
        m[i] = u8::from(label[i] == best.1 && best.1 != 0);
    }
    m
}

/// Background pixels 4-connected to the outside of the image.
fn exterior(mask: &[u8], w: usize, h: usize) -> Vec<bool> {
    let mut ext = vec![false; w * h];
    let mut stack: Vec<usize> = (0..w * h)
        .filter(|&i| {
            let (x, y) = (i % w, i / w);
            (x == 0 || y == 0 || x == w - 1 || y == h - 1) && mask[i] == 0
        })
        .collect();
    for &i in &stack {
        ext[i] = true;
    }
    while let Some(i) = stack.pop() {
        let (x, y) = ((i % w) as i64, (i / w) as i64);
        for (dx, dy) in [(1, 0), (-1, 0), (0, 1), (0, -1)] {
            let (nx, ny) = (x + dx, y + dy);
            if nx >= 0 && ny >= 0 && nx < w as i64 && ny < h as i64 {
                let n = ny as usize * w + nx as usize;
                if mask[n] == 0 && !ext[n] {
                    ext[n] = true;
                    stack.push(n);
                }
            }
        }
    }
    ext
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(200))]

    #[test]
    fn tracing_a_random_blob_gives_a_closed_8_connected_contour_through_every_boundary_pixel(
        discs in proptest::collection::vec((0.0..48.0f64, 0.0..36.0f64, 0.5..9.0f64), 1..6)
    ) {
        let (w, h) = (48usize, 36usize);
        let mask = blob(w, h, &discs);
        let contour = ContourTracer::default().trace(&mask, w, h).to_vec();
        let area = mask.iter().filter(|m| **m != 0).count();
        if area == 0 {
            prop_assert!(contour.is_empty());
            return Ok(());
        }
        prop_assert!(!contour.is_empty());
        // every step (and the closing one) moves to an 8-neighbour
        for k in 0..contour.len() {
            let (a, b) = (contour[k], contour[(k + 1) % contour.len()]);
            let (dx, dy) = ((a.0 as i64 - b.0 as i64).abs(), (a.1 as i64 - b.1 as i64).abs());
            prop_assert!(dx <= 1 && dy <= 1 && (contour.len() == 1 || dx + dy > 0), "step {k}: {a:?} -> {b:?}");
            prop_assert!(mask[a.1 as usize * w + a.0 as usize] != 0);
        }
        // every pixel of the blob that touches the exterior (4-neighbour, or the image edge) is on it
        let ext = exterior(&mask, w, h);
        let on: HashSet<(u32, u32)> = contour.iter().copied().collect();
        for y in 0..h {
            for x in 0..w {
                if mask[y * w + x] == 0 {
                    continue;
                }
                let touches = [(1i64, 0i64), (-1, 0), (0, 1), (0, -1)].iter().any(|(dx, dy)| {
                    let (nx, ny) = (x as i64 + dx, y as i64 + dy);
                    nx < 0 || ny < 0 || nx >= w as i64 || ny >= h as i64 || ext[ny as usize * w + nx as usize]
                });
                if touches {
                    prop_assert!(on.contains(&(x as u32, y as u32)), "boundary pixel ({x}, {y}) missed");
                }
            }
        }
    }

    #[test]
    fn segmentation_never_panics_on_any_depth_content(depth in proptest::collection::vec(any::<u16>(), 24 * 16)) {
        let camera = PinholeCamera::new(24, 16, 20.0, 20.0, 11.5, 7.5).unwrap_or_else(|e| panic!("{e}"));
        let mut seg = Segmenter::new(SegmentParams::default());
        let s = seg.segment(&depth, &camera).unwrap_or_else(|e| panic!("{e}"));
        prop_assert!(s.area <= depth.len());
        let mask = s.mask.to_vec();
        let _ = ContourTracer::default().trace(&mask, 24, 16);
    }
}

#[test]
fn degenerate_frames_are_handled() {
    let camera = PinholeCamera::new(32, 24, 30.0, 30.0, 15.5, 11.5).unwrap_or_else(|e| panic!("{e}"));
    let mut seg = Segmenter::new(SegmentParams::default());
    for fill in [0u16, 65535, 500] {
        let s = seg.segment(&vec![fill; 32 * 24], &camera).unwrap_or_else(|e| panic!("{e}"));
        // a flat wall is all plane: nothing stands above it
        assert!(fill != 500 || s.area == 0);
        assert!(fill != 0 || s.area == 0);
    }
    let mut one = vec![0u16; 32 * 24];
    one[5] = 400;
    // one pixel is speckle to the majority filter, and a component of its own without it
    let s = seg.segment(&one, &camera).unwrap_or_else(|e| panic!("{e}"));
    assert_eq!(s.area, 0);
    let mut raw = Segmenter::new(SegmentParams { majority_filter: false, ..SegmentParams::default() });
    let s = raw.segment(&one, &camera).unwrap_or_else(|e| panic!("{e}"));
    assert_eq!(s.area, 1);
    assert_eq!(ContourTracer::default().trace(s.mask, 32, 24), &[(5, 0)]);
    assert_eq!(
        seg.segment(&[0u16; 10], &camera).map(|s| s.area),
        Err(Error::FrameSize { got: 10, width: 32, height: 24 })
    );
}

#[test]
fn a_bump_on_a_tilted_desk_is_segmented_and_the_desk_removed() {
    // a desk tilted 20° about the camera's x axis, 550 mm away on the axis; a 30 mm box standing on it
    // over a disc of radius 60 mm, touching the image's bottom border like a forearm would
    let camera = PinholeCamera::vga();
    let normal = DVec3::new(0.0, -(20f64.to_radians()).sin(), -(20f64.to_radians()).cos());
    let on_axis = DVec3::new(0.0, 0.0, 550.0);
    let mut depth = vec![0u16; camera.width * camera.height];
    let mut expected = 0;
    for v in 0..camera.height {
        for u in 0..camera.width {
            let ray = camera.ray(u as f64, v as f64);
            let t = normal.dot(on_axis) / normal.dot(ray);
            let p = ray * t;
            let lateral = p - on_axis - normal * normal.dot(p - on_axis);
            let lifted = if lateral.length() < 60.0 {
                expected += 1;
                let t2 = (normal.dot(on_axis) + 30.0) / normal.dot(ray);
                ray * t2
            } else {
                p
            };
            depth[v * camera.width + u] = lifted.z.round() as u16;
        }
    }
    let mut seg = Segmenter::new(SegmentParams::default());
    let s = seg.segment(&depth, &camera).unwrap_or_else(|e| panic!("{e}"));
    let plane = s.plane.unwrap_or_else(|| panic!("no plane found"));
    assert!(plane.normal.dot(normal) > 0.999, "normal {} vs {normal}", plane.normal);
    // the lifted disc's image shrinks a little (it is nearer); allow the 1 mm quantisation at its rim
    let ratio = s.area as f64 / expected as f64;
    assert!((0.9..=1.05).contains(&ratio), "area {} vs {expected}", s.area);
}

/// A hand-like mask: a palm disc and five capsule fingers fanned out, the wrist cut by the bottom border.
fn hand_mask(w: usize, h: usize, tips: &mut Vec<(f64, f64)>) -> Vec<u8> {
    let palm = (160.0, 170.0, 48.0);
    let mut m = vec![0u8; w * h];
    let fingers: Vec<((f64, f64), (f64, f64))> = [-62.0f64, -25.0, 0.0, 22.0, 45.0]
        .iter()
        .zip([55.0, 80.0, 88.0, 80.0, 62.0])
        .map(|(deg, len)| {
            let d = (deg.to_radians().sin(), -deg.to_radians().cos());
            let base = (palm.0 + d.0 * 30.0, palm.1 + d.1 * 30.0);
            let tip = (palm.0 + d.0 * (palm.2 + len), palm.1 + d.1 * (palm.2 + len));
            (base, tip)
        })
        .collect();
    tips.clear();
    for y in 0..h {
        for x in 0..w {
            let (px, py) = (x as f64, y as f64);
            let in_palm = (px - palm.0).powi(2) + (py - palm.1).powi(2) <= palm.2 * palm.2;
            let in_wrist = (px - palm.0).abs() < 30.0 && py > palm.1;
            let in_finger = fingers.iter().any(|(a, b)| {
                let (abx, aby) = (b.0 - a.0, b.1 - a.1);
                let t = (((px - a.0) * abx + (py - a.1) * aby) / (abx * abx + aby * aby)).clamp(0.0, 1.0);
                (px - a.0 - t * abx).powi(2) + (py - a.1 - t * aby).powi(2) <= 8.0 * 8.0
            });
            if in_palm || in_wrist || in_finger {
                m[y * w + x] = 1;
            }
        }
    }
    for (a, b) in &fingers {
        let len = ((b.0 - a.0).powi(2) + (b.1 - a.1).powi(2)).sqrt();
        tips.push((b.0 + (b.0 - a.0) / len * 8.0, b.1 + (b.1 - a.1) / len * 8.0));
    }
    m
}

#[test]
fn k_curvature_finds_five_fingertips_and_the_clefts_between_them() {
    use mlfm_features::{CurvatureParams, ExtremumKind, k_curvature_extrema, k_for_area};
    let (w, h) = (320usize, 240usize);
    let mut tips = Vec::new();
    let mask = hand_mask(w, h, &mut tips);
    let area = mask.iter().filter(|m| **m != 0).count();
    let contour = ContourTracer::default().trace(&mask, w, h).to_vec();
    let params = CurvatureParams::default();
    let mut extrema = Vec::new();
    k_curvature_extrema(&contour, k_for_area(area, &params), (w, h), &params, &mut extrema);
    let peaks: Vec<_> = extrema.iter().filter(|e| e.kind == ExtremumKind::Peak).collect();
    let valleys: Vec<_> = extrema.iter().filter(|e| e.kind == ExtremumKind::Valley).collect();
    assert_eq!(peaks.len(), 5, "peaks {peaks:?}");
    for (tx, ty) in &tips {
        let nearest = peaks
            .iter()
            .map(|p| ((p.pixel.0 as f64 - tx).powi(2) + (p.pixel.1 as f64 - ty).powi(2)).sqrt())
            .fold(f64::INFINITY, f64::min);
        assert!(nearest <= 3.0, "tip ({tx:.0}, {ty:.0}) found {nearest:.1} px away");
    }
    assert!(valleys.len() >= 4, "valleys {valleys:?}");
    // peaks point into the hand: the inward direction at a tip points back toward the palm
    for p in &peaks {
        let to_palm = glam::DVec2::new(160.0 - p.pixel.0 as f64, 170.0 - p.pixel.1 as f64).normalize();
        assert!(p.inward.dot(to_palm) > 0.8);
    }
}

#[test]
fn camera_json_is_read_and_nonsense_is_refused() {
    use mlfm_features::parse_camera_json;
    let ok =
        r#"{"width": 640, "height": 480, "intrinsic_matrix": [575.0, 0, 0, 0, 575.0, 0, 319.5, 239.5, 1], "fps": 30}"#;
    let c = parse_camera_json(ok).unwrap_or_else(|e| panic!("{e}"));
    assert_eq!((c.width, c.height, c.fx, c.cy), (640, 480, 575.0, 239.5));
    for bad in [
        "",
        "{}",
        r#"{"width": 640, "height": 480}"#,
        r#"{"width": -1, "height": 480, "intrinsic_matrix": [575, 0, 0, 0, 575, 0, 319.5, 239.5, 1]}"#,
        r#"{"width": 640, "height": 480, "intrinsic_matrix": [575, 0, 0, 0, 575, 0, 319.5, 239.5]}"#,
        r#"{"width": 640, "height": 480, "intrinsic_matrix": [0, 0, 0, 0, 575, 0, 319.5, 239.5, 1]}"#,
        r#"{"width": 640, "height": 480, "intrinsic_matrix": [575, 0, 0, 0, 575, 0, 319.5, 239.5, 2]}"#,
    ] {
        assert!(parse_camera_json(bad).is_err(), "accepted {bad:?}");
    }
}

proptest! {
    #[test]
    fn arbitrary_bytes_never_decode_into_a_wrong_frame(bytes in proptest::collection::vec(any::<u8>(), 0..512)) {
        let camera = PinholeCamera::new(8, 8, 10.0, 10.0, 3.5, 3.5).unwrap_or_else(|e| panic!("{e}"));
        if let Ok(d) = mlfm_features::decode_depth_png(&bytes, &camera) {
            prop_assert_eq!(d.len(), 64);
        }
        let _ = mlfm_features::parse_camera_json(&String::from_utf8_lossy(&bytes));
    }
}

/// The dropout fill's default ([`mlfm_features::FillUnknown::WhenEnclosed`]) on a flat desk 500 mm
/// away with a 30 mm high "hand" (a palm and two fingers, VGA): blobs of unknown pixels on the palm
/// (holes in the mask) make the frame filled, and a notch blob on the outline is closed with them; a
/// gap between the two fingers that the sensor dropped whole (open to the desk at the tips) is not
/// filled on a frame without enclosed dropouts, and `Never` leaves the blobs alone.
#[test]
fn dropouts_are_filled_only_where_the_mask_encloses_them() {
    use mlfm_features::FillUnknown;
    let camera = PinholeCamera::vga();
    let (w, h) = (camera.width, camera.height);
    let palm = |x: usize, y: usize| (260..380).contains(&x) && (240..340).contains(&y);
    // fingers 14 px wide, 2 px apart, from the palm's top edge up to row 160
    let finger = |x: usize, y: usize| (160..240).contains(&y) && ((290..304).contains(&x) || (306..320).contains(&x));
    let gap = |x: usize, y: usize| (160..240).contains(&y) && (304..306).contains(&x);
    let blob =
        |x: usize, y: usize, cx: f64, cy: f64, r: f64| (x as f64 - cx).powi(2) + (y as f64 - cy).powi(2) <= r * r;
    let frame = |blobs: bool| -> Vec<u16> {
        let mut d = vec![500u16; w * h];
        for y in 0..h {
            for x in 0..w {
                if palm(x, y) || finger(x, y) {
                    d[y * w + x] = 470;
                }
                if gap(x, y) {
                    d[y * w + x] = 0;
                }
                // blobs on the palm (and one biting into its right edge) lost by the sensor
                let inside = [(300.0, 280.0), (330.0, 300.0), (350.0, 260.0), (290.0, 320.0)];
                if blobs && (inside.iter().any(|&(cx, cy)| blob(x, y, cx, cy, 6.0)) || blob(x, y, 380.0, 290.0, 6.0)) {
                    d[y * w + x] = 0;
                }
            }
        }
        d
    };
    let count = |mask: &[u8], test: &dyn Fn(usize, usize) -> bool| {
        (0..w * h).filter(|&i| mask[i] != 0 && test(i % w, i / w)).count()
    };
    // blobs: filled, the mask without holes on the palm, the notch closed
    let mut seg = Segmenter::new(SegmentParams::default());
    let s = seg.segment(&frame(true), &camera).unwrap_or_else(|e| panic!("{e}"));
    assert!(s.filled);
    assert_eq!(count(s.mask, &|x, y| blob(x, y, 300.0, 280.0, 5.0) || blob(x, y, 330.0, 300.0, 5.0)), 2 * 81);
    assert!(count(s.mask, &|x, y| blob(x, y, 377.0, 290.0, 2.0)) > 0, "the notch at the outline is closed");
    // no blobs: not filled, the gap between the fingers stays out of the mask
    let mut seg = Segmenter::new(SegmentParams::default());
    let s = seg.segment(&frame(false), &camera).unwrap_or_else(|e| panic!("{e}"));
    assert!(!s.filled);
    // (the majority filter closes the gap's last row at the palm, as it does any 1–2 px notch)
    assert_eq!(count(s.mask, &|x, y| gap(x, y) && y < 238), 0);
    // never: the blobs stay holes
    let mut seg = Segmenter::new(SegmentParams { fill_unknown: FillUnknown::Never, ..SegmentParams::default() });
    let s = seg.segment(&frame(true), &camera).unwrap_or_else(|e| panic!("{e}"));
    assert!(!s.filled);
    assert_eq!(count(s.mask, &|x, y| blob(x, y, 300.0, 280.0, 5.0)), 0);
}

/// A 30 mm box on a flat desk 500 mm away (VGA) with a 12-pixel band of unknown depth along its left
/// side, as a projector to the right leaves in its shadow: its outline is backed by the desk on the
/// right and not on the left (unless the window reaches past the band), and measured pixels beside it
/// that stand above the plane (hand the mask left out) do not back it.
#[test]
fn an_outline_is_backed_by_measured_desk_and_not_by_a_shadow() {
    let camera = PinholeCamera::vga();
    let (w, h) = (camera.width, camera.height);
    let (x0, x1, y0, y1) = (280usize, 360usize, 200usize, 300usize);
    let mut depth = vec![500u16; w * h];
    let mut mask = vec![0u8; w * h];
    for v in y0..=y1 {
        for u in x0..=x1 {
            depth[v * w + u] = 470;
            mask[v * w + u] = 1;
        }
        for u in x0 - 12..x0 {
            depth[v * w + u] = 0;
        }
    }
    let plane = mlfm_features::SurfacePlane { normal: DVec3::NEG_Z, offset: -500.0, inlier_fraction: 1.0 };
    let backed = |at: (u32, u32), radius: u32, plane: Option<mlfm_features::SurfacePlane>| {
        mlfm_features::outline_backed(&depth, &mask, &camera, plane, 5.0, at, radius)
    };
    let (left, right) = ((x0 as u32, 250u32), (x1 as u32, 250u32));
    assert!(backed(right, 3, Some(plane)));
    assert!(backed(right, 3, None), "without a plane the desk is still 30 mm behind");
    assert!(!backed(left, 3, Some(plane)));
    assert!(!backed(left, 3, None));
    // a wider window reaches past the shadow
    assert!(backed(left, 13, Some(plane)));
    // measured pixels standing above the plane (another part of the hand, unmasked) are no background
    let mut raised = depth.clone();
    for v in y0..=y1 {
        for u in x1 + 1..x1 + 8 {
            raised[v * w + u] = 470;
        }
    }
    assert!(!mlfm_features::outline_backed(&raised, &mask, &camera, Some(plane), 5.0, right, 3));
    // nonsense sizes and pixels off the image are not backed, never a panic
    assert!(!mlfm_features::outline_backed(&depth[1..], &mask, &camera, Some(plane), 5.0, right, 3));
    assert!(!backed((w as u32, 0), 3, Some(plane)));
}

proptest! {
    #[test]
    fn outline_backing_never_panics_on_any_depth_or_mask(
        depth in proptest::collection::vec(any::<u16>(), 24 * 16),
        mask in proptest::collection::vec(0u8..2, 24 * 16),
        u in 0u32..40, v in 0u32..30, radius in 0u32..40,
    ) {
        let camera = PinholeCamera::new(24, 16, 20.0, 20.0, 11.5, 7.5).unwrap_or_else(|e| panic!("{e}"));
        let plane = mlfm_features::SurfacePlane { normal: DVec3::NEG_Z, offset: -500.0, inlier_fraction: 1.0 };
        let backed = mlfm_features::outline_backed(&depth, &mask, &camera, Some(plane), 5.0, (u, v), radius);
        // a pixel off the image has no outline to back
        if u >= 24 || v >= 16 {
            prop_assert!(!backed);
        }
        let _ = mlfm_features::outline_backed(&depth, &mask, &camera, None, 5.0, (u, v), radius);
    }
}

/// A finger's end seen by a depth that lost a rim of it: a strip of fingertip measured up to row 200,
/// three rows without depth above it, then the desk. The outline's end is the middle between the
/// contour pixel and the desk's first measured pixel; where the pixel past the contour is measured,
/// or the unmeasured stretch runs past the reach or off the image, it is the contour pixel.
#[test]
fn an_outline_ends_in_the_middle_of_the_unmeasured_rim_beyond_it() {
    let camera = PinholeCamera::vga();
    let w = camera.width;
    let mut depth = vec![520u16; w * camera.height];
    for v in 197..200 {
        for u in 300..320 {
            depth[v * w + u] = 0;
        }
    }
    for v in 200..300 {
        for u in 300..320 {
            depth[v * w + u] = 480;
        }
    }
    let up = DVec2::new(0.0, -1.0);
    let end = |at: (u32, u32), dir: DVec2, reach: u32| mlfm_features::outline_end(&depth, &camera, at, dir, reach);
    // three unmeasured rows, the desk measured at row 196: the middle of 200..196
    assert_eq!(end((310, 200), up, 8), (310.0, 198.0));
    // the direction need not be a unit vector
    assert_eq!(end((310, 200), up * 3.0, 8), (310.0, 198.0));
    // the desk past the reach: nothing known of where the outline ends
    assert_eq!(end((310, 200), up, 3), (310.0, 200.0));
    // measured right beside the contour pixel (the strip's side against the desk)
    assert_eq!(end((319, 250), DVec2::X, 8), (319.0, 250.0));
    // off the image, no direction, a depth of another size
    assert_eq!(end((0, 0), DVec2::NEG_X, 8), (0.0, 0.0));
    assert_eq!(end((310, 200), DVec2::ZERO, 8), (310.0, 200.0));
    assert_eq!(mlfm_features::outline_end(&depth[1..], &camera, (310, 200), up, 8), (310.0, 200.0));
}

proptest! {
    #[test]
    fn an_outline_end_lies_within_half_the_reach_and_never_panics(
        depth in proptest::collection::vec(prop_oneof![Just(0u16), any::<u16>()], 24 * 16),
        u in 0u32..40, v in 0u32..30, dx in -2.0f64..2.0, dy in -2.0f64..2.0, reach in 0u32..40,
    ) {
        let camera = PinholeCamera::new(24, 16, 20.0, 20.0, 11.5, 7.5).unwrap_or_else(|e| panic!("{e}"));
        let (x, y) = mlfm_features::outline_end(&depth, &camera, (u, v), DVec2::new(dx, dy), reach);
        prop_assert!(x.is_finite() && y.is_finite());
        let moved = (x - u as f64).hypot(y - v as f64);
        prop_assert!(moved <= 0.5 * reach as f64 + 1e-9, "moved {moved} with reach {reach}");
    }
}
