//! Calibration files: ravs's camera TOML (what rt-config's `camera.intrinsics` holds, plus
//! the image size and the fit's figures) and OpenCV's calibration YAML (`camera_matrix`,
//! `distortion_coefficients`), read and written, so existing calibrations come along.

use crate::error::CalibError;
use rt_config::Intrinsics;
use serde::{Deserialize, Serialize};
use servo::CameraModel;
use servo::PinholeCamera;

/// A camera calibration file.
#[derive(Clone, Debug, Deserialize, Serialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct CameraFile {
    /// Image width, px.
    pub width: usize,
    /// Image height, px.
    pub height: usize,
    /// The intrinsics and distortion, as `camera.intrinsics` in a cell file.
    pub intrinsics: Intrinsics,
    /// RMS reprojection error of the calibration, px (absent for imported files).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub rms_px: Option<f64>,
    /// Views used.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub views: Option<usize>,
}

impl CameraFile {
    /// A file for `camera` at `width` x `height`.
    pub fn new(camera: &PinholeCamera, width: usize, height: usize) -> Self {
        let c = camera;
        Self {
            width,
            height,
            intrinsics: Intrinsics {
                fx: c.fx,
                fy: c.fy,
                cx: c.cx,
                cy: c.cy,
                skew: c.skew,
                k1: c.k1,
                k2: c.k2,
                p1: c.p1,
                p2: c.p2,
                k3: c.k3,
            },
            rms_px: None,
            views: None,
        }
    }

    /// The camera model.
    pub fn camera(&self) -> Result<PinholeCamera, CalibError> {
        let c = self.intrinsics.model();
        c.validate().map_err(|e| CalibError::Inconsistent(e.to_string()))?;
        Ok(c)
    }

    /// As TOML.
    pub fn to_toml(&self) -> String {
        toml::to_string(self).expect("plain data serialises")
    }

    /// From TOML; `origin` names the file in errors.
    pub fn from_toml(text: &str, origin: &str) -> Result<Self, CalibError> {
        let f: CameraFile = toml::from_str(text).map_err(|e| CalibError::Inconsistent(format!("{origin}: {e}")))?;
        f.camera().map_err(|e| CalibError::Inconsistent(format!("{origin}: {e}")))?;
        Ok(f)
    }

    /// As OpenCV's FileStorage YAML.
    pub fn to_opencv_yaml(&self) -> String {
        let i = self.intrinsics;
        format!(
            "%YAML:1.0\n---\nimage_width: {}\nimage_height: {}\ncamera_matrix: !!opencv-matrix\n   rows: 3\n   cols: 3\n   dt: d\n   data: [ {:?}, {:?}, {:?}, 0., {:?}, {:?}, 0., 0., 1. ]\ndistortion_coefficients: !!opencv-matrix\n   rows: 1\n   cols: 5\n   dt: d\n   data: [ {:?}, {:?}, {:?}, {:?}, {:?} ]\n",
            self.width, self.height, i.fx, i.skew, i.cx, i.fy, i.cy, i.k1, i.k2, i.p1, i.p2, i.k3
        )
    }

    /// From OpenCV's FileStorage YAML (the dialect no YAML crate reads: `%YAML:1.0`,
    /// `!!opencv-matrix`): `image_width`, `image_height`, `camera_matrix` (3x3) and
    /// `distortion_coefficients` (4, 5 or more; k1 k2 p1 p2 [k3]).
    pub fn from_opencv_yaml(text: &str, origin: &str) -> Result<Self, CalibError> {
        let bad = |what: String| CalibError::Inconsistent(format!("{origin}: {what}"));
        let scalar = |key: &str| -> Result<usize, CalibError> {
            let line = text
                .lines()
                .find(|l| l.trim_start().starts_with(&format!("{key}:")))
                .ok_or_else(|| bad(format!("no `{key}`")))?;
            line.split_once(':')
                .map(|(_, v)| v.trim())
                .and_then(|v| v.parse().ok())
                .ok_or_else(|| bad(format!("`{key}` is not a whole number")))
        };
        let matrix = |key: &str| -> Result<Vec<f64>, CalibError> {
            let start = text.find(&format!("{key}:")).ok_or_else(|| bad(format!("no `{key}`")))?;
            let rest = &text[start..];
            let open = rest
                .find("data:")
                .and_then(|d| rest[d..].find('[').map(|b| d + b + 1))
                .ok_or_else(|| bad(format!("`{key}` has no `data: [...]`")))?;
            let close = rest[open..].find(']').ok_or_else(|| bad(format!("`{key}` data is not closed")))?;
            rest[open..open + close]
                .split(',')
                .map(|v| {
                    v.trim().parse::<f64>().map_err(|_| bad(format!("`{key}` holds {:?}, not a number", v.trim())))
                })
                .collect()
        };
        let k = matrix("camera_matrix")?;
        if k.len() != 9 {
            return Err(bad(format!("camera_matrix has {} values, expected 9", k.len())));
        }
        let d = matrix("distortion_coefficients")?;
        if d.len() < 4 {
            return Err(bad(format!(
                "distortion_coefficients has {} values, expected at least 4 (k1 k2 p1 p2 [k3])",
                d.len()
            )));
        }
        if [k[3], k[6], k[7]].iter().any(|v| *v != 0.0) || k[8] != 1.0 {
            return Err(bad(format!(
                "camera_matrix's last row is {:?} and its [1][0] {}, expected [0, 0, 1] and 0",
                &k[6..],
                k[3]
            )));
        }
        let f = Self {
            width: scalar("image_width")?,
            height: scalar("image_height")?,
            intrinsics: Intrinsics {
                fx: k[0],
                fy: k[4],
                cx: k[2],
                cy: k[5],
                skew: k[1],
                k1: d[0],
                k2: d[1],
                p1: d[2],
                p2: d[3],
                k3: d.get(4).copied().unwrap_or(0.0),
            },
            rms_px: None,
            views: None,
        };
        f.camera().map_err(|e| bad(e.to_string()))?;
        Ok(f)
    }
}
