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
    for y in 0..h {
        for x in 0..w {
            let i = y * w + x;
            let dir = rig.camera.ray(DVec2::new(x as f64, y as f64));
            let Some(hit) = scene.cast(DVec3::ZERO, dir, f64::INFINITY) else { continue };
            let p = dir * hit.t;
            depth[i] = p.z as f32;
            let albedo =
                DVec3::from_array(if hit.label >= PLANE_LABEL { params.desk_albedo } else { params.skin_albedo });
            let mut light = DVec3::splat(params.ambient);
            // lit by the projector when nothing lies between its centre and the point
            let to_point = p - projector_centre;
            let distance = to_point.length();
            let seen = scene.cast(projector_centre, to_point / distance, distance * (1.0 - 1e-4) - 0.05).is_none();
            if seen && let Some(coordinate) = rig.projector_coordinate(p) {
                let in_image = match rig.pattern.orientation {
                    Orientation::Vertical => coordinate > -0.5 && coordinate < rig.projector.width as f64 - 0.5,
                    Orientation::Horizontal => coordinate > -0.5 && coordinate < rig.projector.height as f64 - 0.5,
                };
                if let Some(s) = rig.pattern.stripe_at(coordinate).filter(|_| in_image) {
                    stripe[i] = s as i32;
                    let c = rig.pattern.colors[s];
                    let projected = DVec3::new(c[0] as f64, c[1] as f64, c[2] as f64) / 255.0;
                    let cosine = hit.normal.dot(-to_point / distance).max(0.0);
                    light += params.crosstalk * projected * cosine;
                }
            }
            linear[i] = albedo * light;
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
    Capture { width: w, height: h, rgb, depth, stripe }
}
