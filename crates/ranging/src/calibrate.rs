//! Colour calibration from a capture of a plain surface: the projector-to-camera colour crosstalk.
//!
//! A camera's colour filters and a projector's primaries overlap: a projected green reaches the
//! camera's red and blue channels too, so a cyan stripe on skin may read as green, or a magenta one as
//! red. With the camera's linear response to the projector's primaries as the columns of a matrix `M`
//! (Caspi, Kiryati & Shamir, "Range imaging with adaptive color structured light", PAMI 1998, model the
//! capture the same way), a pixel lit by stripe colour `c` (0/1 per primary) sees
//! `s · albedo ⊙ (M c) + ambient`, and `M⁻¹` undoes the mixing before the colours are classified.
//!
//! `M` comes from one capture of the pattern on a plain, matte surface (a wall, a sheet of paper)
//! filling much of the image, in two steps:
//!
//! 1. **Bootstrap without decoding** (strong crosstalk defeats the uncalibrated decoder): the lit
//!    pixels inside stripes (both neighbours along the coded axis of the same chromaticity) are
//!    clustered by chromaticity (k-means, k the pattern's number of colours, farthest-point seeds);
//!    the clusters are named by the pattern's own code — of all assignments of the pattern's colours
//!    to the clusters, the one under which most runs of clusters along the lines form windows of
//!    the pattern; `M` and an ambient term are fitted to the clusters' mean linear RGB.
//! 2. **Refinement by decoding**: the capture is decoded with the current `M`, each stripe colour's
//!    mean linear RGB is taken over the pixels inside identified stripes, and `M` fitted again;
//!    repeated until it settles.
//!
//! The surface's albedo and the light's falloff multiply every colour alike on average, so they drop
//! out with the scale of `M`, which is fixed by a mean diagonal of one.

use glam::{DMat3, DMat4, DVec3, DVec4};

use crate::{DecodeParams, Orientation, Rig, decode};

/// What [`calibrate_crosstalk`] found.
#[derive(Debug, Clone, PartialEq)]
pub struct CrosstalkFit {
    /// Column j: the camera's linear RGB response to projector primary j, scaled to a mean diagonal
    /// of one.
    pub crosstalk: DMat3,
    /// The ambient light's linear RGB on the surface, in the same scale.
    pub ambient: DVec3,
    /// Pixels inside identified stripes the fit used.
    pub pixels: usize,
    /// Distinct stripe colours among them.
    pub colors: usize,
    /// Root-mean-square residual of the colour means (linear, the scale of `crosstalk`).
    pub rms: f64,
    /// Decode–fit rounds run.
    pub rounds: usize,
}

/// Fits the rig's colour crosstalk to `plain`, a capture (the rig camera's size, 8-bit RGB) of the
/// pattern on a plain matte surface. Errors: a capture of another size, too few decodable stripes,
/// or stripe colours that do not determine the crosstalk (fewer than three independent ones).
pub fn calibrate_crosstalk(rig: &Rig, plain: &[[u8; 3]], params: &DecodeParams) -> Result<CrosstalkFit, String> {
    let (w, h) = (rig.camera.width, rig.camera.height);
    let table: Vec<f64> = (0..=255u8).map(|v| (v as f64 / 255.0).powf(params.gamma)).collect();
    let linear = |p: [u8; 3]| DVec3::new(table[p[0] as usize], table[p[1] as usize], table[p[2] as usize]);
    if plain.len() != w * h {
        return Err(format!("the image has {} pixels, the rig's camera {}×{}", plain.len(), w, h));
    }
    // refined from two starts — the rig's own crosstalk (none: the camera's channels as the
    // projector's), and the bootstrap — the fit over more identified pixels wins
    let mut fits = Vec::new();
    let mut errors = Vec::new();
    match refine(rig, plain, &linear, params, None) {
        Ok(fit) => fits.push(fit),
        Err(e) => errors.push(e),
    }
    match bootstrap(rig, plain, &linear, params).and_then(|b| refine(rig, plain, &linear, params, Some(b))) {
        Ok(fit) => fits.push(fit),
        Err(e) => errors.push(e),
    }
    fits.into_iter().max_by_key(|f| f.pixels).ok_or_else(|| errors.join("; "))
}

/// Step 2 of [`calibrate_crosstalk`] from `start` (`None`: the rig's own crosstalk).
fn refine(
    rig: &Rig,
    plain: &[[u8; 3]],
    linear: &impl Fn([u8; 3]) -> DVec3,
    params: &DecodeParams,
    start: Option<CrosstalkFit>,
) -> Result<CrosstalkFit, String> {
    let (w, h) = (rig.camera.width, rig.camera.height);
    let mut current = rig.clone();
    if let Some(s) = &start {
        current.color_crosstalk = Some(s.crosstalk);
    }
    let mut last = start;
    for round in 1..=8 {
        let decoded = decode(&current, plain, params)?;
        // per binary colour (bit 0 red, 1 green, 2 blue): sum of linear RGB and count, over pixels
        // whose neighbours along the coded axis lie in the same stripe (edge pixels mix two colours)
        let mut sums = [(DVec3::ZERO, 0usize); 8];
        let step = match rig.pattern.orientation {
            Orientation::Vertical => 1,
            Orientation::Horizontal => w,
        };
        for y in 0..h {
            for x in 0..w {
                let i = y * w + x;
                let s = decoded.stripe[i];
                let inside = match rig.pattern.orientation {
                    Orientation::Vertical => x > 0 && x + 1 < w,
                    Orientation::Horizontal => y > 0 && y + 1 < h,
                };
                if s < 0 || !inside || decoded.stripe[i - step] != s || decoded.stripe[i + step] != s {
                    continue;
                }
                let c = rig.pattern.colors[s as usize];
                let code = (0..3).filter(|k| c[*k] >= 128).map(|k| 1usize << k).sum::<usize>();
                sums[code].0 += linear(plain[i]);
                sums[code].1 += 1;
            }
        }
        let pixels: usize = sums.iter().map(|s| s.1).sum();
        if pixels < 500.max(w * h / 100) || last.as_ref().is_some_and(|l| pixels < l.pixels / 2) {
            // a decode that identifies little keeps the previous fit
            break;
        }
        let Ok((crosstalk, ambient, rms, colors)) = fit_means(&sums) else { break };
        let settled = last.as_ref().is_some_and(|l| (l.crosstalk - crosstalk).abs_diff_eq(DMat3::ZERO, 1e-4));
        last = Some(CrosstalkFit { crosstalk, ambient, pixels, colors, rms, rounds: round });
        if settled {
            break;
        }
        current.color_crosstalk = Some(crosstalk);
    }
    last.ok_or_else(|| {
        "too few pixels lie inside decoded stripes: the calibration capture must show the pattern on a plain \
         matte surface filling much of the image"
            .to_string()
    })
}

/// Step 1 of [`calibrate_crosstalk`]: the fit to chromaticity clusters named by the pattern's code.
fn bootstrap(
    rig: &Rig,
    plain: &[[u8; 3]],
    linear: &impl Fn([u8; 3]) -> DVec3,
    params: &DecodeParams,
) -> Result<CrosstalkFit, String> {
    let (w, h) = (rig.camera.width, rig.camera.height);
    let codes: Vec<usize> = rig
        .pattern
        .colors
        .iter()
        .map(|c| (0..3).filter(|k| c[*k] >= 128).map(|k| 1usize << k).sum::<usize>())
        .collect();
    let mut distinct: Vec<usize> = codes.clone();
    distinct.sort_unstable();
    distinct.dedup();
    let k = distinct.len();
    if !(2..=7).contains(&k) || distinct.contains(&0) {
        return Err(format!("a pattern of {k} colours (or with black stripes) cannot be calibrated"));
    }
    // lines along the coded axis: (length, count, index of pixel `a` on line `l`)
    let (len, count) = match rig.pattern.orientation {
        Orientation::Vertical => (w, h),
        Orientation::Horizontal => (h, w),
    };
    let at = |a: usize, l: usize| match rig.pattern.orientation {
        Orientation::Vertical => l * w + a,
        Orientation::Horizontal => a * w + l,
    };
    let chroma = |p: [u8; 3]| {
        let c = linear(p);
        let sum = c.x + c.y + c.z;
        (c.max_element() >= params.min_signal && sum > 0.0).then(|| c / sum)
    };
    // interior pixels: both neighbours along the line lit and of nearly the same chromaticity
    let interior = |a: usize, l: usize| -> Option<DVec3> {
        if a == 0 || a + 1 >= len {
            return None;
        }
        let c = chroma(plain[at(a, l)])?;
        let near = |b: usize| chroma(plain[at(b, l)]).is_some_and(|d| d.distance(c) < 0.06);
        (near(a - 1) && near(a + 1)).then_some(c)
    };
    let mut sample = Vec::new();
    let stride = (len * count / 60_000).max(1);
    let mut i = 0;
    while i < len * count {
        let (l, a) = (i / len, i % len);
        if let Some(c) = interior(a, l) {
            sample.push(c);
        }
        i += stride;
    }
    if sample.len() < 500 {
        return Err(format!(
            "only {} sampled pixels lie inside lit stripes: the calibration capture must show the pattern \
             on a plain matte surface filling much of the image",
            sample.len()
        ));
    }
    let centroids = kmeans(&sample, k);
    let nearest = |c: DVec3| {
        (0..k)
            .min_by(|&a, &b| c.distance_squared(centroids[a]).total_cmp(&c.distance_squared(centroids[b])))
            .unwrap_or(0)
    };
    // cluster runs along every fourth line (at most 120 lines), split where a gap exceeds 3 px
    let mut sequences: Vec<Vec<usize>> = Vec::new();
    let line_step = (count / 120).max(4).min(count.max(1));
    for l in (0..count).step_by(line_step) {
        let mut seq: Vec<usize> = Vec::new();
        let (mut run, mut gap) = (usize::MAX, 0usize);
        for a in 0..len {
            let Some(c) = interior(a, l) else {
                gap += 1;
                if gap > 5 && !seq.is_empty() {
                    sequences.push(std::mem::take(&mut seq));
                    run = usize::MAX;
                }
                continue;
            };
            gap = 0;
            // an interior pixel is a run of three already
            let label = nearest(c);
            if label != run {
                run = label;
                seq.push(label);
            }
        }
        if !seq.is_empty() {
            sequences.push(seq);
        }
    }
    // the naming of clusters by pattern colours under which most cluster windows are pattern windows
    let n = params.window.max(2);
    let pack = |colors: &mut dyn Iterator<Item = usize>| colors.fold(0u64, |key, c| key << 3 | c as u64);
    let windows: std::collections::HashSet<u64> = codes.windows(n).map(|win| pack(&mut win.iter().copied())).collect();
    let mut best: (usize, Vec<usize>) = (0, Vec::new());
    for naming in permutations(k) {
        let named: Vec<usize> = naming.iter().map(|&j| distinct[j]).collect();
        let hits: usize = sequences
            .iter()
            .map(|seq| seq.windows(n).filter(|win| windows.contains(&pack(&mut win.iter().map(|&c| named[c])))).count())
            .sum();
        if hits > best.0 {
            best = (hits, named);
        }
    }
    let (hits, named) = best;
    if hits < 20 {
        return Err(format!(
            "the capture's colours form only {hits} windows of the pattern: is it the pattern on a plain surface?"
        ));
    }
    // each cluster's mean linear RGB, under its pattern colour
    let mut sums = [(DVec3::ZERO, 0usize); 8];
    let mut i = 0;
    while i < len * count {
        let (l, a) = (i / len, i % len);
        if let Some(c) = interior(a, l) {
            let code = named[nearest(c)];
            sums[code].0 += linear(plain[at(a, l)]);
            sums[code].1 += 1;
        }
        i += stride;
    }
    let (crosstalk, ambient, rms, colors) = fit_means(&sums)?;
    Ok(CrosstalkFit { crosstalk, ambient, pixels: sums.iter().map(|s| s.1).sum(), colors, rms, rounds: 1 })
}

/// Every permutation of `0..k` (Heap's algorithm).
fn permutations(k: usize) -> Vec<Vec<usize>> {
    let mut a: Vec<usize> = (0..k).collect();
    let mut out = vec![a.clone()];
    let mut c = vec![0usize; k];
    let mut i = 1;
    while i < k {
        if c[i] < i {
            if i % 2 == 0 {
                a.swap(0, i)
            } else {
                a.swap(c[i], i)
            }
            out.push(a.clone());
            c[i] += 1;
            i = 1;
        } else {
            c[i] = 0;
            i += 1;
        }
    }
    out
}

/// k-means of points (Lloyd, 30 rounds at most), seeded by farthest points from the mean: the
/// centroids.
fn kmeans(points: &[DVec3], k: usize) -> Vec<DVec3> {
    let mean = points.iter().copied().sum::<DVec3>() / points.len().max(1) as f64;
    let mut centroids: Vec<DVec3> = Vec::with_capacity(k);
    let farthest = |from: &[DVec3]| {
        points
            .iter()
            .copied()
            .max_by(|a, b| {
                let da = from.iter().map(|c| a.distance_squared(*c)).fold(f64::INFINITY, f64::min);
                let db = from.iter().map(|c| b.distance_squared(*c)).fold(f64::INFINITY, f64::min);
                da.total_cmp(&db)
            })
            .unwrap_or(mean)
    };
    centroids.push(farthest(&[mean]));
    while centroids.len() < k {
        let next = farthest(&centroids);
        centroids.push(next);
    }
    let mut assignment = vec![usize::MAX; points.len()];
    for _ in 0..30 {
        let mut changed = false;
        let mut sums = vec![(DVec3::ZERO, 0usize); k];
        for (p, a) in points.iter().zip(assignment.iter_mut()) {
            let j = (0..k)
                .min_by(|&x, &y| p.distance_squared(centroids[x]).total_cmp(&p.distance_squared(centroids[y])))
                .unwrap_or(0);
            changed |= *a != j;
            *a = j;
            sums[j].0 += *p;
            sums[j].1 += 1;
        }
        for (c, (sum, n)) in centroids.iter_mut().zip(&sums) {
            if *n > 0 {
                *c = *sum / *n as f64;
            }
        }
        if !changed {
            break;
        }
    }
    centroids
}

/// Least squares of `mean_c = M c + b` over the colours present, weighted by their pixel counts:
/// (M scaled to a mean diagonal of one, b in that scale, rms residual, colours used). Without four
/// independent `[c, 1]` (three colours, say) `b` is taken as zero.
fn fit_means(sums: &[(DVec3, usize); 8]) -> Result<(DMat3, DVec3, f64, usize), String> {
    let present: Vec<(DVec3, DVec3, f64)> = (1..8)
        .filter(|&code| sums[code].1 >= 20)
        .map(|code| {
            let c = DVec3::new((code & 1) as f64, (code >> 1 & 1) as f64, (code >> 2 & 1) as f64);
            (c, sums[code].0 / sums[code].1 as f64, sums[code].1 as f64)
        })
        .collect();
    // normal equations with the ambient column: A = Σ n x xᵀ, x = [c, 1]
    let mut a = DMat4::ZERO;
    let mut rhs = [DVec4::ZERO; 3];
    for &(c, mean, n) in &present {
        let x = c.extend(1.0);
        a += DMat4::from_cols(x * x.x, x * x.y, x * x.z, x * x.w) * n;
        for (k, r) in rhs.iter_mut().enumerate() {
            *r += x * mean[k] * n;
        }
    }
    let scale = a.col(3).w.max(1.0);
    let (m, b) = if a.determinant().abs() > 1e-9 * scale.powi(4) {
        let inv = a.inverse();
        // per camera channel k, its row of M and its ambient
        let rows = rhs.map(|r| inv * r);
        let m = DMat3::from_cols(rows[0].truncate(), rows[1].truncate(), rows[2].truncate()).transpose();
        (m, DVec3::new(rows[0].w, rows[1].w, rows[2].w))
    } else {
        // no ambient: A₃ = Σ n c cᵀ
        let mut a3 = DMat3::ZERO;
        let mut r3 = [DVec3::ZERO; 3];
        for &(c, mean, n) in &present {
            a3 += DMat3::from_cols(c * c.x, c * c.y, c * c.z) * n;
            for (k, r) in r3.iter_mut().enumerate() {
                *r += c * mean[k] * n;
            }
        }
        if a3.determinant().abs() <= 1e-9 * scale.powi(3) {
            return Err(format!(
                "the decoded stripes show {} colours, which do not determine the crosstalk of three primaries",
                present.len()
            ));
        }
        let inv = a3.inverse();
        let rows = r3.map(|r| inv * r);
        (DMat3::from_cols(rows[0], rows[1], rows[2]).transpose(), DVec3::ZERO)
    };
    let diagonal = (m.x_axis.x + m.y_axis.y + m.z_axis.z) / 3.0;
    let det_scale = m.x_axis.length() * m.y_axis.length() * m.z_axis.length();
    if !(diagonal > 0.0 && m.is_finite() && m.determinant().abs() > 1e-6 * det_scale) {
        return Err("the fitted crosstalk is singular: the capture does not tell the projector's colours apart".into());
    }
    let (m, b) = (m / diagonal, b / diagonal);
    let mut sq = 0.0;
    let mut total = 0.0;
    for &(c, mean, n) in &present {
        sq += ((mean / diagonal) - (m * c + b)).length_squared() * n;
        total += n;
    }
    Ok((m, b, (sq / total.max(1.0)).sqrt(), present.len()))
}
