//! A pinhole device (camera or projector) with Bouguet's / OpenCV's radial–tangential distortion
//! `[k1, k2, p1, p2, k3]` and skew `alpha_c`, as calibration toolboxes print them.

use glam::{DVec2, DVec3};

/// Intrinsics of one device, in pixels, for images of `width`×`height`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Device {
    /// Image width the intrinsics belong to.
    pub width: usize,
    /// Image height.
    pub height: usize,
    /// Focal length along x (px).
    pub fx: f64,
    /// Focal length along y (px).
    pub fy: f64,
    /// Principal point x (px).
    pub cx: f64,
    /// Principal point y (px).
    pub cy: f64,
    /// Skew coefficient (Bouguet's `alpha_c`, multiplies fx).
    pub skew: f64,
    /// `[k1, k2, p1, p2, k3]` on normalised coordinates.
    pub distortion: [f64; 5],
}

impl Device {
    /// An ideal pinhole device.
    pub fn pinhole(width: usize, height: usize, fx: f64, fy: f64, cx: f64, cy: f64) -> Device {
        Device { width, height, fx, fy, cx, cy, skew: 0.0, distortion: [0.0; 5] }
    }

    /// Whether every number is finite and the focal lengths positive; the error says what is wrong.
    pub fn validate(&self) -> Result<(), String> {
        if self.width == 0 || self.height == 0 || self.width > 1 << 15 || self.height > 1 << 15 {
            return Err(format!("image size {}×{} is not positive or too large", self.width, self.height));
        }
        let numbers = [self.fx, self.fy, self.cx, self.cy, self.skew];
        if numbers.iter().chain(&self.distortion).any(|v| !v.is_finite()) {
            return Err("intrinsics and distortion must be finite numbers".into());
        }
        if self.fx <= 0.0 || self.fy <= 0.0 {
            return Err(format!("focal lengths must be positive, got fx {} fy {}", self.fx, self.fy));
        }
        Ok(())
    }

    /// Distorts normalised coordinates (x/z, y/z).
    pub fn distort(&self, n: DVec2) -> DVec2 {
        let [k1, k2, p1, p2, k3] = self.distortion;
        let r2 = n.length_squared();
        let radial = 1.0 + r2 * (k1 + r2 * (k2 + r2 * k3));
        DVec2::new(
            n.x * radial + 2.0 * p1 * n.x * n.y + p2 * (r2 + 2.0 * n.x * n.x),
            n.y * radial + p1 * (r2 + 2.0 * n.y * n.y) + 2.0 * p2 * n.x * n.y,
        )
    }

    /// Pixel of a point in the device's frame (z > 0), distortion applied.
    pub fn project(&self, p: DVec3) -> DVec2 {
        let d = self.distort(DVec2::new(p.x / p.z, p.y / p.z));
        DVec2::new(self.fx * (d.x + self.skew * d.y) + self.cx, self.fy * d.y + self.cy)
    }

    /// The normalised coordinates of a pixel with the lens's distortion still in them.
    fn distorted_coordinates(&self, pixel: DVec2) -> DVec2 {
        let y = (pixel.y - self.cy) / self.fy;
        DVec2::new((pixel.x - self.cx) / self.fx - self.skew * y, y)
    }

    /// Undistorted normalised coordinates of a pixel (the distortion inverted by fixed-point
    /// iteration, as OpenCV's `undistortPoints` does; converges for the distortions of real lenses).
    pub fn normalise(&self, pixel: DVec2) -> DVec2 {
        let distorted = self.distorted_coordinates(pixel);
        if self.distortion == [0.0; 5] {
            return distorted;
        }
        let mut n = distorted;
        for _ in 0..40 {
            let error = self.distort(n) - distorted;
            n -= error;
            if error.length_squared() < 1e-24 {
                break;
            }
        }
        n
    }

    /// [`Device::normalise`] by Newton's method started from `guess` (the result for a pixel nearby:
    /// one or two steps then reach the fixed-point iteration's precision, where that iteration takes
    /// ten to forty); the fixed-point iteration where Newton's does not converge in eight steps.
    pub fn normalise_near(&self, pixel: DVec2, guess: DVec2) -> DVec2 {
        // a line of one pixel whose last result is the guess
        let distorted = self.distorted_coordinates(pixel);
        let normalised = if guess.is_finite() { guess } else { distorted };
        let mut last = Some(Undistorted { distorted, normalised, inverse: [1.0, 0.0, 0.0, 1.0], change: None });
        self.normalise_along(pixel, &mut last)
    }

    /// [`Device::normalise_near`] along a line of pixels: Newton's method started from the last
    /// pixel's result moved by the inverse Jacobian it ended with (the first Newton step, without
    /// evaluating the distortion there again), that inverse taken as changing along the line as it
    /// did from the pixel before (its mean over the step: a second-order start), which leaves one
    /// step to the same precision (a residual under 1e-12) for almost every pixel; `last` is
    /// updated. The fixed-point iteration where Newton's does not converge in eight steps.
    pub fn normalise_along(&self, pixel: DVec2, last: &mut Option<Undistorted>) -> DVec2 {
        let distorted = self.distorted_coordinates(pixel);
        if self.distortion == [0.0; 5] {
            return distorted;
        }
        let before = *last;
        let (mut n, mut inverse) = match before {
            Some(u) => {
                let d = distorted - u.distorted;
                // the inverse Jacobian taken as changing linearly along the line, as it did from
                // the pixel before that one: its mean over the step (a second-order start, which
                // leaves one Newton step where the first-order one left two)
                let mean = match u.change {
                    Some((step, change)) => {
                        let ratio = 0.5 * d.dot(step) / step.length_squared();
                        if ratio.is_finite() && ratio.abs() <= 2.0 {
                            std::array::from_fn(|k| u.inverse[k] + ratio * change[k])
                        } else {
                            u.inverse
                        }
                    }
                    None => u.inverse,
                };
                (u.normalised + times(mean, d), u.inverse)
            }
            None => (distorted, [1.0, 0.0, 0.0, 1.0]),
        };
        for _ in 0..8 {
            if !n.is_finite() {
                break;
            }
            let error = self.distort(n) - distorted;
            if error.length_squared() < 1e-24 {
                let change =
                    before.map(|u| (distorted - u.distorted, std::array::from_fn(|k| inverse[k] - u.inverse[k])));
                *last = Some(Undistorted { distorted, normalised: n, inverse, change });
                return n;
            }
            let [a, b, c, d] = self.distortion_jacobian(n);
            let det = a * d - b * c;
            if !det.is_finite() || det.abs() < 1e-12 {
                break;
            }
            let inv_det = 1.0 / det;
            inverse = [d * inv_det, -b * inv_det, -c * inv_det, a * inv_det];
            n -= times(inverse, error);
        }
        *last = None;
        self.normalise(pixel)
    }

    /// The Jacobian of [`Device::distort`] at `n`, row-major.
    fn distortion_jacobian(&self, n: DVec2) -> [f64; 4] {
        let [k1, k2, p1, p2, k3] = self.distortion;
        let (x, y) = (n.x, n.y);
        let r2 = x * x + y * y;
        let radial = 1.0 + r2 * (k1 + r2 * (k2 + r2 * k3));
        let dradial = k1 + r2 * (2.0 * k2 + 3.0 * r2 * k3);
        let cross = 2.0 * x * y * dradial + 2.0 * p1 * x + 2.0 * p2 * y;
        [
            radial + 2.0 * x * x * dradial + 2.0 * p1 * y + 6.0 * p2 * x,
            cross,
            cross,
            radial + 2.0 * y * y * dradial + 6.0 * p1 * y + 2.0 * p2 * x,
        ]
    }

    /// The viewing ray of a pixel in the device's frame, scaled to z = 1.
    pub fn ray(&self, pixel: DVec2) -> DVec3 {
        let n = self.normalise(pixel);
        DVec3::new(n.x, n.y, 1.0)
    }
}

/// A row-major 2×2 matrix times a vector.
fn times(m: [f64; 4], v: DVec2) -> DVec2 {
    DVec2::new(m[0] * v.x + m[1] * v.y, m[2] * v.x + m[3] * v.y)
}

/// A pixel undistorted by [`Device::normalise_along`], kept to start the next one along the line:
/// its normalised distorted coordinates, the undistorted result, and the inverse of the distortion's
/// Jacobian (row-major) at the last Newton step.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Undistorted {
    distorted: DVec2,
    normalised: DVec2,
    inverse: [f64; 4],
    /// The step in distorted coordinates from the pixel before, and the change of the inverse
    /// Jacobian over it.
    change: Option<(DVec2, [f64; 4])>,
}
