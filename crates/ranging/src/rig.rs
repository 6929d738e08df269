//! The projector–camera rig of shared/docs/rig-format.md: two devices, `projector_from_camera`, the
//! pattern; and triangulation of a camera pixel with the projector coordinate it sees.

use glam::{DAffine3, DMat3, DVec2, DVec3};
use mlfm_kinematics::so3;

use crate::{Device, Error, Orientation, Pattern, parse_hex_color};

/// A calibrated rig.
#[derive(Debug, Clone, PartialEq)]
pub struct Rig {
    /// The colour camera.
    pub camera: Device,
    /// The projector.
    pub projector: Device,
    /// `X_projector = R X_camera + t` (mm).
    pub projector_from_camera: DAffine3,
    /// The slide.
    pub pattern: Pattern,
    /// The projector-to-camera colour crosstalk, when calibrated ([`crate::calibrate_crosstalk`]):
    /// column j is the camera's linear RGB response to the projector's primary j (red, green, blue),
    /// up to one scale. JSON (an extension of the rig format): `"color_crosstalk"`, three rows
    /// (camera red, green, blue) of three numbers. `None`: the camera's channels are taken as the
    /// projector's.
    pub color_crosstalk: Option<DMat3>,
}

/// The optional `"color_crosstalk"` of a rig: three rows of three finite numbers, invertible.
fn crosstalk(v: &serde_json::Value) -> Result<Option<DMat3>, String> {
    let Some(c) = v.get("color_crosstalk") else { return Ok(None) };
    let bad = || "\"color_crosstalk\" must be three rows of three finite numbers".to_string();
    let rows = c.as_array().filter(|r| r.len() == 3).ok_or_else(bad)?;
    let mut m = [[0.0; 3]; 3];
    for (row, r) in m.iter_mut().zip(rows) {
        let r = r.as_array().filter(|r| r.len() == 3).ok_or_else(bad)?;
        for (x, v) in row.iter_mut().zip(r) {
            *x = v.as_f64().filter(|x| x.is_finite()).ok_or_else(bad)?;
        }
    }
    // rows in the file, columns in the matrix
    let m = DMat3::from_cols_array_2d(&m).transpose();
    let scale = m.x_axis.length() * m.y_axis.length() * m.z_axis.length();
    if !(scale > 0.0 && m.determinant().abs() > 1e-6 * scale) {
        return Err("\"color_crosstalk\" is singular: the camera could not tell the projector's colours apart".into());
    }
    Ok(Some(m))
}

fn field<'a>(v: &'a serde_json::Value, key: &str) -> Result<&'a serde_json::Value, String> {
    v.get(key).ok_or_else(|| format!("missing field \"{key}\""))
}

fn number(v: &serde_json::Value, key: &str) -> Result<f64, String> {
    field(v, key)?.as_f64().filter(|x| x.is_finite()).ok_or_else(|| format!("\"{key}\" must be a finite number"))
}

fn numbers<const N: usize>(v: &serde_json::Value, key: &str) -> Result<[f64; N], String> {
    let a =
        field(v, key)?.as_array().filter(|a| a.len() == N).ok_or_else(|| format!("\"{key}\" must hold {N} numbers"))?;
    let mut out = [0.0; N];
    for (o, x) in out.iter_mut().zip(a) {
        *o = x
            .as_f64()
            .filter(|x| x.is_finite())
            .ok_or_else(|| format!("\"{key}\" holds a value that is not a finite number"))?;
    }
    Ok(out)
}

fn size(v: &serde_json::Value, key: &str) -> Result<usize, String> {
    field(v, key)?
        .as_u64()
        .filter(|n| *n > 0 && *n <= 1 << 15)
        .map(|n| n as usize)
        .ok_or_else(|| format!("\"{key}\" must be a positive integer"))
}

fn device(v: &serde_json::Value, name: &str) -> Result<Device, String> {
    let d = field(v, name)?;
    let in_device = |e: String| format!("{name}: {e}");
    let skew = if d.get("skew").is_some() { number(d, "skew").map_err(in_device)? } else { 0.0 };
    let distortion =
        if d.get("distortion").is_some() { numbers::<5>(d, "distortion").map_err(in_device)? } else { [0.0; 5] };
    let device = Device {
        width: size(d, "width").map_err(in_device)?,
        height: size(d, "height").map_err(in_device)?,
        fx: number(d, "fx").map_err(in_device)?,
        fy: number(d, "fy").map_err(in_device)?,
        cx: number(d, "cx").map_err(in_device)?,
        cy: number(d, "cy").map_err(in_device)?,
        skew,
        distortion,
    };
    device.validate().map_err(in_device)?;
    Ok(device)
}

fn pattern(v: &serde_json::Value) -> Result<Pattern, String> {
    let p = field(v, "pattern")?;
    let in_pattern = |e: String| format!("pattern: {e}");
    let orientation = match field(p, "orientation").map_err(in_pattern)?.as_str() {
        Some("vertical") => Orientation::Vertical,
        Some("horizontal") => Orientation::Horizontal,
        other => return Err(format!("pattern: \"orientation\" must be \"vertical\" or \"horizontal\", got {other:?}")),
    };
    let width = size(p, "stripe_width_px").map_err(in_pattern)?;
    let offset = p.get("offset_px").map_or(Ok(0), |o| {
        o.as_u64().map(|o| o as usize).ok_or("pattern: \"offset_px\" must be a non-negative integer".to_string())
    })?;
    if let Some(g) = p.get("de_bruijn") {
        let k = size(g, "colors").map_err(in_pattern)?;
        let window = size(g, "window").map_err(in_pattern)?;
        return Pattern::generated(orientation, width, offset, k, window).map_err(in_pattern);
    }
    let colors = field(p, "colors")
        .map_err(in_pattern)?
        .as_array()
        .ok_or("pattern: \"colors\" must be a list of \"#RRGGBB\"")?
        .iter()
        .map(|c| c.as_str().ok_or("a colour is not a string".to_string()).and_then(parse_hex_color))
        .collect::<Result<Vec<_>, _>>()
        .map_err(in_pattern)?;
    let window = p.get("window").and_then(|w| w.as_u64()).map_or(3, |w| w as usize);
    let pattern = Pattern { orientation, stripe_width_px: width, offset_px: offset, colors };
    pattern.validate(window).map_err(in_pattern)?;
    Ok(pattern)
}

impl Rig {
    /// Parses the text of a rig JSON; the error says what is wrong.
    pub fn parse_json(text: &str) -> Result<Rig, String> {
        let v: serde_json::Value = serde_json::from_str(text).map_err(|e| format!("not valid JSON: {e}"))?;
        let camera = device(&v, "camera")?;
        let projector = device(&v, "projector")?;
        let t = field(&v, "projector_from_camera")?;
        let r = numbers::<3>(t, "rotation_vector").map_err(|e| format!("projector_from_camera: {e}"))?;
        let tr = numbers::<3>(t, "translation_mm").map_err(|e| format!("projector_from_camera: {e}"))?;
        let rotation = so3::exp(DVec3::from_array(r));
        let projector_from_camera = DAffine3 { matrix3: rotation, translation: DVec3::from_array(tr) };
        let pattern = pattern(&v)?;
        let extent = match pattern.orientation {
            Orientation::Vertical => projector.width,
            Orientation::Horizontal => projector.height,
        };
        let end = pattern.offset_px + pattern.colors.len() * pattern.stripe_width_px;
        if end > extent {
            return Err(format!(
                "pattern: {} stripes of {} px from {} end at {end}, beyond the projector's {extent} px",
                pattern.colors.len(),
                pattern.stripe_width_px,
                pattern.offset_px
            ));
        }
        if DVec3::from_array(tr).length() < 1.0 {
            return Err("projector_from_camera: a baseline under 1 mm cannot triangulate".into());
        }
        let color_crosstalk = crosstalk(&v)?;
        Ok(Rig { camera, projector, projector_from_camera, pattern, color_crosstalk })
    }

    /// Reads a rig file; errors name it.
    pub fn read(path: &std::path::Path) -> Result<Rig, Error> {
        let text = std::fs::read_to_string(path)
            .map_err(|e| Error::File { path: path.display().to_string(), what: format!("cannot read: {e}") })?;
        Rig::parse_json(&text).map_err(|what| Error::File { path: path.display().to_string(), what })
    }

    /// The projector's coordinate along the coded axis (pixels) of a camera-frame point, `None` behind
    /// the projector.
    pub fn projector_coordinate(&self, p_camera: DVec3) -> Option<f64> {
        let p = self.projector_from_camera.transform_point3(p_camera);
        if p.z <= 1e-9 {
            return None;
        }
        let px = self.projector.project(p);
        Some(match self.pattern.orientation {
            Orientation::Vertical => px.x,
            Orientation::Horizontal => px.y,
        })
    }

    /// The camera-frame point on the viewing ray of camera pixel `pixel` whose projector coordinate is
    /// `coordinate` (a stripe edge or centre), between `z_min` and `z_max` mm; `None` where the ray
    /// never meets it there. Distortion of both devices is handled: the ray is undistorted; without
    /// projector distortion the stripe's points form a plane, met in closed form; with it, the
    /// projector coordinate along the ray is solved for by regula falsi (it is monotonic along a ray
    /// over the depths a rig sees, except where the ray is parallel to the stripe planes).
    pub fn triangulate(&self, pixel: DVec2, coordinate: f64, z_min: f64, z_max: f64) -> Option<DVec3> {
        let ray = self.camera.ray(pixel);
        self.triangulate_ray(ray, coordinate, z_min, z_max)
    }

    /// [`Rig::triangulate`] for a camera ray already undistorted (any length, positive z).
    pub fn triangulate_ray(&self, ray: DVec3, coordinate: f64, z_min: f64, z_max: f64) -> Option<DVec3> {
        let ray = ray / ray.z;
        let plane = self.coordinate_plane(coordinate);
        let denominator = plane.0.dot(ray);
        let plane_z = (denominator.abs() > 1e-12).then(|| plane.1 / denominator);
        if self.projector.distortion.iter().all(|k| *k == 0.0) {
            return self.on_plane(ray, plane, z_min, z_max);
        }
        // With distortion, the plane's depth seeds a bracket of ±5 % for the iteration below (the
        // whole range when that bracket holds no root)
        let f = |z: f64| self.projector_coordinate(ray * z).map(|c| c - coordinate);
        if let Some(z0) = plane_z.filter(|z| z.is_finite() && *z > 0.0) {
            let (lo, hi) = ((0.95 * z0).max(z_min), (1.05 * z0).min(z_max));
            if lo < hi
                && let (Some(a), Some(b)) = (f(lo), f(hi))
                && a.signum() != b.signum()
            {
                return self.solve_along(ray, &f, lo, hi, a, b);
            }
        }
        let (lo, hi) = (z_min, z_max);
        let (flo, fhi) = (f(lo)?, f(hi)?);
        if flo.signum() == fhi.signum() {
            return None;
        }
        self.solve_along(ray, &f, lo, hi, flo, fhi)
    }

    /// The plane (through the projector's centre, skew included) of the points whose projector
    /// coordinate is `coordinate`, ignoring projector distortion: `(n, d)` with `n · X = d` for camera
    /// points `X` (scaled so that a ray `(x, y, 1)` meets it at depth `d / (n · ray)`).
    pub(crate) fn coordinate_plane(&self, coordinate: f64) -> (DVec3, f64) {
        let p = &self.projector;
        let normal_in_projector = match self.pattern.orientation {
            Orientation::Vertical => DVec3::new(p.fx, p.fx * p.skew, -(coordinate - p.cx)),
            Orientation::Horizontal => DVec3::new(0.0, p.fy, -(coordinate - p.cy)),
        };
        let r = self.projector_from_camera.matrix3;
        let t = self.projector_from_camera.translation;
        (r.transpose() * normal_in_projector, -normal_in_projector.dot(t))
    }

    /// Where ray `(x, y, 1)` meets `plane` ([`Rig::coordinate_plane`]) between `z_min` and `z_max` mm
    /// in front of the projector: exact for a projector without distortion.
    pub(crate) fn on_plane(&self, ray: DVec3, plane: (DVec3, f64), z_min: f64, z_max: f64) -> Option<DVec3> {
        let denominator = plane.0.dot(ray);
        let z = (denominator.abs() > 1e-12).then(|| plane.1 / denominator)?;
        let point = ray * z;
        let in_front = self.projector_from_camera.transform_point3(point).z > 1e-9;
        (z >= z_min && z <= z_max && in_front).then_some(point)
    }

    /// The root of `f` (projector coordinate minus the sought one along `ray` at depth z) in a bracket.
    fn solve_along(
        &self,
        ray: DVec3,
        f: &impl Fn(f64) -> Option<f64>,
        lo: f64,
        hi: f64,
        flo: f64,
        fhi: f64,
    ) -> Option<DVec3> {
        let (mut lo, mut hi, mut flo, mut fhi) = (lo, hi, flo, fhi);
        // regula falsi with the Illinois step (the coordinate is smooth in z: a few steps where
        // bisection takes sixty), the bracket kept so it cannot leave [z_min, z_max]
        let mut side = 0i8;
        for _ in 0..100 {
            let z = (lo * fhi - hi * flo) / (fhi - flo);
            let z = if z.is_finite() && z > lo && z < hi { z } else { 0.5 * (lo + hi) };
            let fz = f(z)?;
            if fz == 0.0 || hi - lo < 1e-7 {
                return Some(ray * z);
            }
            if fz.signum() == flo.signum() {
                lo = z;
                flo = fz;
                if side == -1 {
                    fhi *= 0.5;
                }
                side = -1;
            } else {
                hi = z;
                fhi = fz;
                if side == 1 {
                    flo *= 0.5;
                }
                side = 1;
            }
            if fz.abs() < 1e-9 {
                return Some(ray * z);
            }
        }
        Some(ray * (0.5 * (lo + hi)))
    }

    /// The rig's JSON (shared/docs/rig-format.md, the pattern as an explicit colour list, with
    /// `"color_crosstalk"` when calibrated): what [`Rig::parse_json`] reads back.
    pub fn to_json(&self) -> String {
        let device = |d: &crate::Device| {
            serde_json::json!({"width": d.width, "height": d.height, "fx": d.fx, "fy": d.fy, "cx": d.cx, "cy": d.cy,
                "skew": d.skew, "distortion": d.distortion})
        };
        let orientation = match self.pattern.orientation {
            Orientation::Vertical => "vertical",
            Orientation::Horizontal => "horizontal",
        };
        let colors: Vec<String> =
            self.pattern.colors.iter().map(|c| format!("#{:02X}{:02X}{:02X}", c[0], c[1], c[2])).collect();
        // the least window whose colours are unique: what the reader validates the list with
        let window = (2..=self.pattern.colors.len()).find(|n| self.pattern.validate(*n).is_ok()).unwrap_or(3);
        let mut v = serde_json::json!({
            "camera": device(&self.camera),
            "projector": device(&self.projector),
            "projector_from_camera": {
                "rotation_vector": so3::log(self.projector_from_camera.matrix3).to_array(),
                "translation_mm": self.projector_from_camera.translation.to_array(),
            },
            "pattern": {"orientation": orientation, "stripe_width_px": self.pattern.stripe_width_px,
                "offset_px": self.pattern.offset_px, "colors": colors, "window": window},
        });
        if let Some(m) = self.color_crosstalk {
            let rows = m.transpose().to_cols_array_2d();
            v["color_crosstalk"] = serde_json::json!(rows);
        }
        serde_json::to_string_pretty(&v).unwrap_or_default()
    }

    /// The camera from projector transform.
    pub fn camera_from_projector(&self) -> DAffine3 {
        self.projector_from_camera.inverse()
    }
}
