//! Reading the shared sequence format (shared/docs/sequence-format.md): `camera.json` in Open3D's
//! `PinholeCameraIntrinsic` layout and 16-bit depth PNGs in millimetres. Every error names the file.

use std::path::Path;

use mlfm_kinematics::PinholeCamera;

use crate::Error;

fn file_error(path: &Path, what: impl Into<String>) -> Error {
    Error::File { path: path.display().to_string(), what: what.into() }
}

/// Reads `camera.json`: `{"width", "height", "intrinsic_matrix": [fx, 0, 0, 0, fy, 0, cx, cy, 1]}`
/// (column-major, as Open3D writes it; an optional `"fps"` is ignored here).
pub fn read_camera_json(path: &Path) -> Result<PinholeCamera, Error> {
    let text = std::fs::read_to_string(path).map_err(|e| file_error(path, format!("cannot read: {e}")))?;
    parse_camera_json(&text).map_err(|what| file_error(path, what))
}

/// Parses the text of a `camera.json`; the error says what is wrong.
pub fn parse_camera_json(text: &str) -> Result<PinholeCamera, String> {
    let v: serde_json::Value = serde_json::from_str(text).map_err(|e| format!("not valid JSON: {e}"))?;
    let dim = |key: &str| -> Result<usize, String> {
        let n = v.get(key).ok_or_else(|| format!("missing field \"{key}\""))?;
        n.as_u64()
            .filter(|n| *n > 0 && *n <= 1 << 15)
            .map(|n| n as usize)
            .ok_or_else(|| format!("\"{key}\" must be a positive integer ≤ 32768, got {n}"))
    };
    let (width, height) = (dim("width")?, dim("height")?);
    let m = v.get("intrinsic_matrix").ok_or("missing field \"intrinsic_matrix\"")?;
    let m: Vec<f64> = m
        .as_array()
        .filter(|a| a.len() == 9)
        .ok_or("\"intrinsic_matrix\" must be an array of 9 numbers")?
        .iter()
        .map(|x| {
            x.as_f64().filter(|x| x.is_finite()).ok_or("\"intrinsic_matrix\" holds a value that is not a finite number")
        })
        .collect::<Result<_, _>>()?;
    if m[8] != 1.0 || m[2] != 0.0 || m[5] != 0.0 {
        return Err(format!(
            "\"intrinsic_matrix\" is not a pinhole matrix (column-major [fx,0,0, s,fy,0, cx,cy,1]): {m:?}"
        ));
    }
    if m[3] != 0.0 {
        return Err(format!("\"intrinsic_matrix\" has skew {} (not supported)", m[3]));
    }
    PinholeCamera::new(width, height, m[0], m[4], m[6], m[7]).map_err(|e| format!("impossible intrinsics: {e}"))
}

/// Reads a 16-bit grayscale depth PNG (mm, 0 = no measurement) of the camera's size.
pub fn read_depth_png(path: &Path, camera: &PinholeCamera) -> Result<Vec<u16>, Error> {
    let bytes = std::fs::read(path).map_err(|e| file_error(path, format!("cannot read: {e}")))?;
    decode_depth_png(&bytes, camera).map_err(|what| file_error(path, what))
}

/// Decodes the bytes of a depth PNG; the error says what is wrong.
pub fn decode_depth_png(bytes: &[u8], camera: &PinholeCamera) -> Result<Vec<u16>, String> {
    let reader = || image::ImageReader::with_format(std::io::Cursor::new(bytes), image::ImageFormat::Png);
    // the header first: a wrong size is reported before anything is allocated for the pixels
    let (width, height) = reader().into_dimensions().map_err(|e| format!("not a readable PNG: {e}"))?;
    if (width as usize, height as usize) != (camera.width, camera.height) {
        return Err(format!("image is {width}×{height}, camera.json says {}×{}", camera.width, camera.height));
    }
    let image = reader().decode().map_err(|e| format!("not a readable PNG: {e}"))?;
    let image::DynamicImage::ImageLuma16(depth) = image else {
        return Err(format!("expected a 16-bit grayscale PNG (depth in mm), got {:?}", image.color()));
    };
    Ok(depth.into_raw())
}
