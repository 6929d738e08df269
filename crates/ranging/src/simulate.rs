//! The camera image of a scene lit by the rig's projector (for tests, xtask and the demo; a decoder
//! must never see anything but the image and the rig).
//!
//! Per camera pixel: its undistorted viewing ray meets the scene (mlfm-models' ray caster) at X; X is
//! lit when the ray from the projector's centre to X meets nothing nearer (projector shadows); the
//! projected colour is the pattern's stripe at X's projector coordinate (black outside the stripes).
//! Radiance per channel: `albedo ⊙ (crosstalk · stripe · cos θ + ambient)` with θ the angle between
//! the surface normal and the direction to the projector; then a Gaussian defocus blur, shot noise
//! (variance ∝ signal) and read noise, gamma and 8-bit quantisation. The ground truth comes along:
//! z-depth and the stripe index per pixel.

use glam::{DMat3, DVec2, DVec3};
use mlfm_models::{PLANE_LABEL, Scene};

use crate::{Orientation, Rig};

/// Settings of [`simulate`].
#[derive(Debug, Clone, PartialEq)]
pub struct CaptureParams {
    /// Ambient light (fraction of the projector's full white).
    pub ambient: f64,
    /// Skin reflectance per channel (RGB): skin reflects red more than green and blue.
    pub skin_albedo: [f64; 3],
    /// Desk reflectance per channel.
    pub desk_albedo: [f64; 3],
    /// Projector-to-camera colour crosstalk (rows: camera channel, columns: projector channel).
    pub crosstalk: DMat3,
    /// Defocus blur σ (camera pixels).
    pub blur_px: f64,
    /// Shot noise: standard deviation at full signal (fraction of full scale), scaling as √signal.
    pub shot_noise: f64,
    /// Read noise standard deviation (fraction of full scale).
    pub read_noise: f64,
    /// Camera gamma (the encoded value is `linear^(1/gamma)`).
    pub gamma: f64,
    /// Seed of the noise.
    pub seed: u64,
    /// Rays per pixel along each axis (n × n over the pixel's area, averaged): 1 samples the centre
    /// only.
    pub samples_per_axis: usize,
}

impl Default for CaptureParams {
    fn default() -> Self {
        CaptureParams {
            ambient: 0.08,
            skin_albedo: [0.85, 0.6, 0.5],
            desk_albedo: [0.5, 0.55, 0.6],
            crosstalk: DMat3::from_cols(
                DVec3::new(0.90, 0.08, 0.02),
                DVec3::new(0.10, 0.82, 0.10),
                DVec3::new(0.02, 0.12, 0.88),
            ),
            blur_px: 0.7,
            shot_noise: 0.02,
            read_noise: 0.005,
            gamma: 2.2,
            seed: 1,
            samples_per_axis: 3,
        }
    }
}

/// A simulated capture with its ground truth.
#[derive(Debug, Clone, PartialEq)]
pub struct Capture {
    /// Image width (the rig camera's).
    pub width: usize,
    /// Image height.
    pub height: usize,
    /// 8-bit RGB, row-major.
    pub rgb: Vec<[u8; 3]>,
    /// True z-depth (mm), 0 where the ray meets nothing.
    pub depth: Vec<f32>,
    /// True stripe index per pixel, `-1` where no stripe lights the surface (shadow, outside).
    pub stripe: Vec<i32>,
    /// What the pixel's ray hit, labelled as `mlfm_models::render` does: 0 nothing, `1 + segment` the
    /// hand, [`PLANE_LABEL`]` + k` plane k.
    pub label: Vec<u8>,
}

fn splitmix(state: &mut u64) -> f64 {
    *state = state.wrapping_add(0x9E37_79B9_7F4A_7C15);
    let mut z = *state;
    z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
    z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
    ((z ^ (z >> 31)) >> 11) as f64 / (1u64 << 53) as f64
}

fn gaussian(state: &mut u64) -> f64 {
    let (u, v) = (splitmix(state).max(1e-300), splitmix(state));
    (-2.0 * u.ln()).sqrt() * (std::f64::consts::TAU * v).cos()
}

/// Separable Gaussian blur of a linear RGB image in place.
fn blur(img: &mut [DVec3], w: usize, h: usize, sigma: f64) {
    if sigma <= 0.05 || w == 0 || h == 0 {
        return;
    }
    let r = (3.0 * sigma).ceil() as i64;
    let kernel: Vec<f64> = (-r..=r).map(|i| (-(i * i) as f64 / (2.0 * sigma * sigma)).exp()).collect();
    let sum: f64 = kernel.iter().sum();
    let kernel: Vec<f64> = kernel.iter().map(|k| k / sum).collect();
    let mut tmp = vec![DVec3::ZERO; w * h];
    for y in 0..h {
        for x in 0..w {
            let mut acc = DVec3::ZERO;
            for (k, weight) in kernel.iter().enumerate() {
                let xx = (x as i64 + k as i64 - r).clamp(0, w as i64 - 1) as usize;
                acc += img[y * w + xx] * *weight;
            }
            tmp[y * w + x] = acc;
        }
    }
    for y in 0..h {
        for x in 0..w {
            let mut acc = DVec3::ZERO;
            for (k, weight) in kernel.iter().enumerate() {
                let yy = (y as i64 + k as i64 - r).clamp(0, h as i64 - 1) as usize;
                acc += tmp[yy * w + x] * *weight;
            }
            img[y * w + x] = acc;
        }
    }
}

/// The capture of `scene` (camera frame, mm) through `rig`.
pub fn simulate(rig: &Rig, scene: &Scene, params: &CaptureParams) -> Capture {
    let (w, h) = (rig.camera.width, rig.camera.height);
    let projector_centre = rig.camera_from_projector().translation;
    let mut linear = vec![DVec3::ZERO; w * h];
    let mut depth = vec![0f32; w * h];
    let mut stripe = vec![-1i32; w * h];
    let mut label = vec![0u8; w * h];
    // most rays meet only the desk: the objects' boxes reject them before the exact tests
    let bounds = scene.bounds();
    // the light reaching the camera along the ray through (sub)pixel (u, v): radiance, and what the
    // ray met (camera-frame point, label, stripe lighting it)
    let radiance = |u: f64, v: f64| -> (DVec3, Option<(DVec3, u8, Option<usize>)>) {
        let dir = rig.camera.ray(DVec2::new(u, v));
        let Some(hit) = scene.cast_bounded(&bounds, DVec3::ZERO, dir, f64::INFINITY) else {
            return (DVec3::ZERO, None);
        };
        let p = dir * hit.t;
        let albedo = DVec3::from_array(if hit.label >= PLANE_LABEL { params.desk_albedo } else { params.skin_albedo });
        let mut light = DVec3::splat(params.ambient);
        let mut lit_by = None;
        // lit by the projector when nothing lies between its centre and the point
        let to_point = p - projector_centre;
        let distance = to_point.length();
        let seen = scene
            .cast_bounded(&bounds, projector_centre, to_point / distance, distance * (1.0 - 1e-4) - 0.05)
            .is_none();
        if seen && let Some(coordinate) = rig.projector_coordinate(p) {
            let in_image = match rig.pattern.orientation {
                Orientation::Vertical => coordinate > -0.5 && coordinate < rig.projector.width as f64 - 0.5,
                Orientation::Horizontal => coordinate > -0.5 && coordinate < rig.projector.height as f64 - 0.5,
            };
            if let Some(s) = rig.pattern.stripe_at(coordinate).filter(|_| in_image) {
                lit_by = Some(s);
                let c = rig.pattern.colors[s];
                let projected = DVec3::new(c[0] as f64, c[1] as f64, c[2] as f64) / 255.0;
                let cosine = hit.normal.dot(-to_point / distance).max(0.0);
                light += params.crosstalk * projected * cosine;
            }
        }
        (albedo * light, Some((p, hit.label, lit_by)))
    };
    let n = params.samples_per_axis.max(1);
    for y in 0..h {
        for x in 0..w {
            let i = y * w + x;
            // the truth at the pixel's centre
            let (centre, met) = radiance(x as f64, y as f64);
            if let Some((p, l, s)) = met {
                depth[i] = p.z as f32;
                label[i] = l;
                stripe[i] = s.map_or(-1, |s| s as i32);
            }
            // the pixel's light: its area, sampled n × n (a sensor integrates; a single ray per pixel
            // would put every edge at a pixel boundary)
            linear[i] = if n == 1 {
                centre
            } else {
                let mut sum = DVec3::ZERO;
                for sy in 0..n {
                    for sx in 0..n {
                        // with n odd the middle sample is the pixel's centre, already cast
                        if n % 2 == 1 && sx == n / 2 && sy == n / 2 {
                            sum += centre;
                            continue;
                        }
                        let (du, dv) = ((sx as f64 + 0.5) / n as f64 - 0.5, (sy as f64 + 0.5) / n as f64 - 0.5);
                        sum += radiance(x as f64 + du, y as f64 + dv).0;
                    }
                }
                sum / (n * n) as f64
            };
        }
    }
    blur(&mut linear, w, h, params.blur_px);
    let mut state = params.seed ^ 0x0571_71e5;
    let rgb = linear
        .iter()
        .map(|v| {
            let channel = |c: f64, state: &mut u64| {
                let c = c.clamp(0.0, 1.0);
                let noisy = c + params.shot_noise * c.sqrt() * gaussian(state) + params.read_noise * gaussian(state);
                (noisy.clamp(0.0, 1.0).powf(1.0 / params.gamma) * 255.0).round() as u8
            };
            [channel(v.x, &mut state), channel(v.y, &mut state), channel(v.z, &mut state)]
        })
        .collect();
    Capture { width: w, height: h, rgb, depth, stripe, label }
}
