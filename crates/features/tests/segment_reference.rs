//! The segmentation against a plain reference: per-pixel threshold against the fitted plane, flying
//! pixels dropped by their 4-neighbours' depths, a 3×3 majority vote counted pixel by pixel, the
//! largest 8-connected component by flood fill, the forearm cut by a whole-image chamfer transform,
//! the component again — the straightforward forms of what `Segmenter` does with interval maps,
//! boxes and run labelling. The masks must be equal, bit for bit.

use mlfm_features::{FillUnknown, SegmentParams, Segmenter, SurfacePlane};
use mlfm_kinematics::PinholeCamera;
use proptest::prelude::*;

const NEIGHBOURS: [(i64, i64); 8] = [(1, 0), (1, 1), (0, 1), (-1, 1), (-1, 0), (-1, -1), (0, -1), (1, -1)];

fn threshold(depth: &[u16], camera: &PinholeCamera, plane: Option<SurfacePlane>, params: &SegmentParams) -> Vec<u8> {
    let (w, h) = (camera.width, camera.height);
    let mut mask = vec![0u8; w * h];
    for v in 0..h {
        for u in 0..w {
            let d = depth[v * w + u];
            let in_range = d >= params.min_depth_mm && d <= params.max_depth_mm;
            let above = plane.is_none_or(|pl| {
                let n = pl.normal;
                let (a, b) = (n.x / camera.fx, n.y / camera.fy);
                let c = n.z - n.x * camera.cx / camera.fx - n.y * camera.cy / camera.fy;
                let row_term = b * v as f64 + c;
                d as f64 * (a * u as f64 + row_term) - pl.offset > params.above_plane_mm
            });
            mask[v * w + u] = u8::from(in_range && above);
        }
    }
    mask
}

fn majority(mask: &[u8], depth: &[u16], keep_seams: bool, w: usize, h: usize) -> Vec<u8> {
    let at =
        |u: i64, v: i64| u >= 0 && v >= 0 && u < w as i64 && v < h as i64 && mask[v as usize * w + u as usize] != 0;
    let mut out = vec![0u8; w * h];
    for y in 0..h as i64 {
        for x in 0..w as i64 {
            let mut n = 0;
            for dy in -1..=1 {
                for dx in -1..=1 {
                    n += u32::from(at(x + dx, y + dy));
                }
            }
            let i = y as usize * w + x as usize;
            // a seam: a measured pixel outside the mask whose ring holds two or more 8-connected parts
            // of it (counted by a search over the ring, not by a formula)
            let seam = keep_seams && mask[i] == 0 && depth[i] != 0 && {
                let ring: Vec<(i64, i64)> = [(1, 0), (1, 1), (0, 1), (-1, 1), (-1, 0), (-1, -1), (0, -1), (1, -1)]
                    .into_iter()
                    .filter(|(dx, dy)| at(x + dx, y + dy))
                    .collect();
                let mut part = vec![usize::MAX; ring.len()];
                let mut parts = 0;
                for s in 0..ring.len() {
                    if part[s] != usize::MAX {
                        continue;
                    }
                    part[s] = parts;
                    let mut stack = vec![s];
                    while let Some(a) = stack.pop() {
                        for b in 0..ring.len() {
                            let near = (ring[a].0 - ring[b].0).abs() <= 1 && (ring[a].1 - ring[b].1).abs() <= 1;
                            if part[b] == usize::MAX && near {
                                part[b] = parts;
                                stack.push(b);
                            }
                        }
                    }
                    parts += 1;
                }
                parts >= 2
            };
            out[i] = u8::from(n >= 5 && !seam);
        }
    }
    out
}

/// The largest 8-connected component, the first found in row-major order among equals.
fn largest(mask: &[u8], w: usize, h: usize) -> Vec<u8> {
    let mut label = vec![0u32; w * h];
    let (mut best, mut next) = ((0usize, 0u32), 0u32);
    for s in 0..w * h {
        if mask[s] == 0 || label[s] != 0 {
            continue;
        }
        next += 1;
        label[s] = next;
        let (mut stack, mut size) = (vec![s], 0);
        while let Some(i) = stack.pop() {
            size += 1;
            let (x, y) = ((i % w) as i64, (i / w) as i64);
            for (dx, dy) in NEIGHBOURS {
                let (u, v) = (x + dx, y + dy);
                if u >= 0 && v >= 0 && u < w as i64 && v < h as i64 {
                    let n = v as usize * w + u as usize;
                    if mask[n] != 0 && label[n] == 0 {
                        label[n] = next;
                        stack.push(n);
                    }
                }
            }
        }
        if size > best.0 {
            best = (size, next);
        }
    }
    label.iter().map(|l| u8::from(*l == best.1 && best.1 != 0)).collect()
}

/// The previous implementation's forearm cut, over the whole image.
/// `stands`: the thresholded pixels (before the majority vote); the distances run to pixels inside the
/// component's box that are measured and do not stand above the plane (dropouts, and what stands
/// above it but is not the component, are passed through), and to everything outside the box.
fn cut_forearm(mask: &mut [u8], stands: &[u8], depth: &[u16], w: usize, h: usize, wrist_of_palm_radius: f64) {
    let on_border = |i: usize| {
        let (x, y) = (i % w, i / w);
        x == 0 || y == 0 || x + 1 == w || y + 1 == h
    };
    let (mut bx, mut by, mut nb) = (0.0, 0.0, 0usize);
    for (i, m) in mask.iter().enumerate() {
        if *m != 0 && on_border(i) {
            bx += (i % w) as f64;
            by += (i / w) as f64;
            nb += 1;
        }
    }
    if nb == 0 {
        return;
    }
    let (mut x0, mut y0, mut x1, mut y1) = (w, h, 0, 0);
    for (i, m) in mask.iter().enumerate() {
        if *m != 0 {
            (x0, y0, x1, y1) = (x0.min(i % w), y0.min(i / w), x1.max(i % w), y1.max(i / w));
        }
    }
    let in_box = |i: usize| (x0..=x1).contains(&(i % w)) && (y0..=y1).contains(&(i / w));
    let mut d: Vec<u32> = (0..w * h)
        .map(|i| {
            let open = mask[i] != 0 || depth[i] == 0 || stands[i] != 0;
            if in_box(i) && open { u32::MAX / 2 } else { 0 }
        })
        .collect();
    for y in 0..h {
        for x in 0..w {
            let i = y * w + x;
            if d[i] == 0 {
                continue;
            }
            let mut v = d[i];
            if x == 0 || y == 0 || x + 1 == w {
                v = v.min(3);
            }
            if x > 0 {
                v = v.min(d[i - 1] + 3);
            }
            if y > 0 {
                v = v.min(d[i - w] + 3);
                if x > 0 {
                    v = v.min(d[i - w - 1] + 4);
                }
                if x + 1 < w {
                    v = v.min(d[i - w + 1] + 4);
                }
            }
            d[i] = v;
        }
    }
    let (mut best, mut best_mm) = ((0u32, 0usize), 0.0f64);
    let (ex, ey) = (bx / nb as f64, by / nb as f64);
    for y in (0..h).rev() {
        // the nearest measured depth of a mask pixel to the right in the row
        let mut measured = 0u16;
        for x in (0..w).rev() {
            let i = y * w + x;
            if d[i] == 0 {
                continue;
            }
            let mut v = d[i];
            if x + 1 == w || y + 1 == h {
                v = v.min(3);
            }
            if x + 1 < w {
                v = v.min(d[i + 1] + 3);
            }
            if y + 1 < h {
                v = v.min(d[i + w] + 3);
                if x + 1 < w {
                    v = v.min(d[i + w + 1] + 4);
                }
                if x > 0 {
                    v = v.min(d[i + w - 1] + 4);
                }
            }
            d[i] = v;
            if mask[i] == 0 {
                continue;
            }
            if depth[i] != 0 {
                measured = depth[i];
            }
            let mm = v as f64 * measured.max(1) as f64;
            if mm > best_mm && (x as f64 - ex).hypot(y as f64 - ey) > 2.0 * v as f64 / 3.0 {
                best_mm = mm;
                best = (v, i);
            }
        }
    }
    let radius = best.0 as f64 / 3.0;
    let (cx, cy) = ((best.1 % w) as f64, (best.1 / w) as f64);
    let (ax, ay) = (bx / nb as f64 - cx, by / nb as f64 - cy);
    let len = ax.hypot(ay);
    if len < 1e-9 || radius < 1.0 {
        return;
    }
    let (ax, ay) = (ax / len, ay / len);
    let limit = wrist_of_palm_radius * radius;
    for (i, m) in mask.iter_mut().enumerate() {
        if *m != 0 && ((i % w) as f64 - cx) * ax + ((i / w) as f64 - cy) * ay > limit {
            *m = 0;
        }
    }
}

/// The mask less its flying pixels: those with a measured 4-neighbour and none within `step_mm`.
fn without_flying_pixels(mask: &[u8], depth: &[u16], w: usize, h: usize, step_mm: f64) -> Vec<u8> {
    let mut out = mask.to_vec();
    for y in 0..h as i64 {
        for x in 0..w as i64 {
            let i = y as usize * w + x as usize;
            if mask[i] == 0 {
                continue;
            }
            let measured: Vec<f64> = [(1, 0), (-1, 0), (0, 1), (0, -1)]
                .into_iter()
                .filter(|(dx, dy)| x + dx >= 0 && y + dy >= 0 && x + dx < w as i64 && y + dy < h as i64)
                .map(|(dx, dy)| depth[(y + dy) as usize * w + (x + dx) as usize])
                .filter(|d| *d != 0)
                .map(f64::from)
                .collect();
            if !measured.is_empty() && measured.iter().all(|d| (d - f64::from(depth[i])).abs() > step_mm) {
                out[i] = 0;
            }
        }
    }
    out
}

fn reference(depth: &[u16], camera: &PinholeCamera, plane: Option<SurfacePlane>, params: &SegmentParams) -> Vec<u8> {
    let (w, h) = (camera.width, camera.height);
    let stands = threshold(depth, camera, plane, params);
    let mut mask = stands.clone();
    if params.flying_pixel_mm.is_finite() {
        mask = without_flying_pixels(&mask, depth, w, h, params.flying_pixel_mm);
    }
    if params.majority_filter && w >= 3 && h >= 3 {
        mask = majority(&mask, depth, params.majority_keeps_seams, w, h);
    }
    mask = largest(&mask, w, h);
    if params.cut_forearm && mask.iter().any(|m| *m != 0) {
        cut_forearm(&mut mask, &stands, depth, w, h, params.wrist_of_palm_radius);
        mask = largest(&mask, w, h);
    }
    mask
}

/// A tilted desk with blobs standing on it (discs at random heights, one of them an "arm" running
/// off an edge), sensor-like noise and dropouts.
fn scene(
    w: usize,
    h: usize,
    blobs: &[(f64, f64, f64, f64)],
    arm: Option<(usize, f64)>,
    noise: &[i8],
    drop: &[bool],
) -> (Vec<u16>, PinholeCamera) {
    let camera =
        PinholeCamera { width: w, height: h, fx: w as f64, fy: w as f64, cx: w as f64 / 2.0, cy: h as f64 / 2.0 };
    let mut depth = vec![0u16; w * h];
    for y in 0..h {
        for x in 0..w {
            let i = y * w + x;
            // desk: 500 mm at the top row, nearer toward the bottom (a tilted view)
            let mut z = 500.0 - 60.0 * y as f64 / h as f64;
            for (cx, cy, r, height) in blobs {
                if (x as f64 - cx * w as f64).powi(2) + (y as f64 - cy * h as f64).powi(2) <= (r * w as f64).powi(2) {
                    z = z.min(500.0 - 60.0 * y as f64 / h as f64 - height);
                }
            }
            if let Some((side, pos)) = arm {
                let (along, across) = match side % 4 {
                    0 => (x as f64, y as f64 - pos * h as f64),
                    1 => (y as f64, x as f64 - pos * w as f64),
                    2 => ((w - 1 - x) as f64, y as f64 - pos * h as f64),
                    _ => ((h - 1 - y) as f64, x as f64 - pos * w as f64),
                };
                if across.abs() < 0.12 * w as f64 && along < 0.45 * w as f64 {
                    z = z.min(420.0);
                }
            }
            z += noise[i % noise.len()] as f64 * 0.5;
            depth[i] = if drop[i % drop.len()] { 0 } else { z.round() as u16 };
        }
    }
    (depth, camera)
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 256, ..ProptestConfig::default() })]

    #[test]
    fn segmentation_equals_the_plain_reference(
        w in 8usize..90,
        h in 8usize..70,
        blobs in proptest::collection::vec((0.0f64..1.0, 0.0f64..1.0, 0.02f64..0.3, 2.0f64..80.0), 0..5),
        arm in proptest::option::of((0usize..4, 0.1f64..0.9)),
        noise in proptest::collection::vec(-12i8..12, 1..64),
        drop in proptest::collection::vec(proptest::bool::weighted(0.05), 1..97),
        majority_filter in any::<bool>(),
        majority_keeps_seams in any::<bool>(),
        flying_pixel_mm in prop_oneof![Just(f64::INFINITY), 2.0f64..40.0],
        cut_forearm in any::<bool>(),
        frames in 1usize..4,
    ) {
        let (depth, camera) = scene(w, h, &blobs, arm, &noise, &drop);
        // (the dropout fill has no reference here: tests/properties.rs covers it; nor the cut of
        // several arms: `cutting_several_arms_only_removes_pixels` below)
        let params = SegmentParams {
            majority_filter,
            majority_keeps_seams,
            flying_pixel_mm,
            cut_forearm,
            fill_unknown: FillUnknown::Never,
            arm_min_width_mm: f64::INFINITY,
            ..SegmentParams::default()
        };
        let mut segmenter = Segmenter::new(params.clone());
        // a few frames in a row: the maps and boxes kept between frames must not leak
        for _ in 0..frames {
            let seg = segmenter.segment(&depth, &camera).map_err(|e| TestCaseError::fail(e.to_string()))?;
            let want = reference(&depth, &camera, seg.plane, &params);
            prop_assert_eq!(seg.area, want.iter().filter(|m| **m != 0).count());
            prop_assert!(seg.mask == &want[..], "masks differ");
            let mut pixels = seg.pixels.to_vec();
            pixels.sort_unstable();
            let listed: Vec<u32> = (0..want.len() as u32).filter(|i| want[*i as usize] != 0).collect();
            prop_assert_eq!(pixels, listed);
        }
    }

    #[test]
    fn cutting_several_arms_only_removes_pixels(
        w in 8usize..90,
        h in 8usize..70,
        blobs in proptest::collection::vec((0.0f64..1.0, 0.0f64..1.0, 0.02f64..0.3, 2.0f64..80.0), 0..5),
        arm in proptest::option::of((0usize..4, 0.1f64..0.9)),
        across in proptest::option::of((0.1f64..0.9, 0.03f64..0.2, 2.0f64..60.0)),
        noise in proptest::collection::vec(-12i8..12, 1..64),
        drop in proptest::collection::vec(proptest::bool::weighted(0.05), 1..97),
        arm_min_width_mm in 0.0f64..80.0,
    ) {
        let (mut depth, camera) = scene(w, h, &blobs, arm, &noise, &drop);
        // another arm lying across the whole image (a band of rows), lower than the hand
        if let Some((at, half, height)) = across {
            for y in 0..h {
                if ((y as f64 / h as f64) - at).abs() < half {
                    for x in 0..w {
                        let z = (500.0 - 60.0 * y as f64 / h as f64 - height).round() as u16;
                        let d = &mut depth[y * w + x];
                        if *d == 0 || z < *d {
                            *d = z;
                        }
                    }
                }
            }
        }
        let params = SegmentParams { fill_unknown: FillUnknown::Never, arm_min_width_mm, ..SegmentParams::default() };
        let uncut_params = SegmentParams { cut_forearm: false, ..params.clone() };
        let mut segmenter = Segmenter::new(params);
        let seg = segmenter.segment(&depth, &camera).map_err(|e| TestCaseError::fail(e.to_string()))?;
        let mut uncut = Segmenter::new(uncut_params);
        let whole = uncut.segment(&depth, &camera).map_err(|e| TestCaseError::fail(e.to_string()))?;
        // a subset of the uncut component, one 8-connected component itself, listed exactly
        prop_assert!(seg.mask.iter().zip(whole.mask).all(|(m, u)| *m <= *u && *m <= 1));
        prop_assert!(largest(seg.mask, w, h) == seg.mask, "not one component");
        prop_assert_eq!(seg.area, seg.mask.iter().filter(|m| **m != 0).count());
        let mut pixels = seg.pixels.to_vec();
        pixels.sort_unstable();
        let listed: Vec<u32> = (0..seg.mask.len() as u32).filter(|i| seg.mask[*i as usize] != 0).collect();
        prop_assert_eq!(pixels, listed);
        for cut in seg.arm_cuts.iter().chain(&seg.wrist) {
            prop_assert!(cut.limit.is_finite() && cut.center.0.is_finite() && cut.center.1.is_finite());
            prop_assert!((cut.axis.0.hypot(cut.axis.1) - 1.0).abs() < 1e-9);
        }
    }
}
