//! A camera's settings as they stand, with their ranges, changing nothing.

use crate::{CameraError, discover};
use aravis::prelude::*;

/// One feature: its current value and what the camera allows.
#[derive(Clone, Debug, PartialEq, serde::Serialize)]
pub struct Feature {
    /// The GenICam feature (or the setting Aravis maps to the camera's own feature).
    pub name: &'static str,
    /// Its value now.
    pub value: String,
    /// Its range or choices ("" where the camera does not say).
    pub range: String,
}

/// The features ravs sets on the camera `id` names, as they stand.
pub fn show(id: &str) -> Result<(crate::CameraInfo, Vec<Feature>), CameraError> {
    let (info, cam) = discover::open(id)?;
    let mut out = Vec::new();
    let mut add = |name, value: Result<String, glib::Error>, range: Result<String, glib::Error>| {
        if let Ok(value) = value {
            out.push(Feature { name, value, range: range.unwrap_or_default() });
        }
    };
    let span = |b: Result<(f64, f64), glib::Error>| b.map(|(lo, hi)| format!("{lo}..={hi}"));
    let ispan = |b: Result<(i32, i32), glib::Error>| b.map(|(lo, hi)| format!("{lo}..={hi}"));
    add(
        "PixelFormat",
        cam.pixel_format_as_string().map(|s| s.to_string()),
        cam.dup_available_pixel_formats_as_strings()
            .map(|v| v.iter().map(|s| s.to_string()).collect::<Vec<_>>().join(", ")),
    );
    let region = cam.region();
    let part = |i: usize| region.as_ref().map(|r| [r.0, r.1, r.2, r.3][i].to_string()).map_err(|e| e.clone());
    add("OffsetX", part(0), ispan(cam.x_offset_bounds()));
    add("OffsetY", part(1), ispan(cam.y_offset_bounds()));
    add("Width", part(2), ispan(cam.width_bounds()));
    add("Height", part(3), ispan(cam.height_bounds()));
    if cam.is_binning_available().unwrap_or(false) {
        add("Binning", cam.binning().map(|(x, y)| format!("{x}x{y}")), ispan(cam.x_binning_bounds()));
    }
    add("ExposureTime", cam.exposure_time().map(|v| format!("{v} µs")), span(cam.exposure_time_bounds()));
    if cam.is_exposure_auto_available().unwrap_or(false) {
        add("ExposureAuto", cam.exposure_time_auto().map(|a| format!("{a:?}")), Ok("Off, Once, Continuous".into()));
    }
    if cam.is_gain_available().unwrap_or(false) {
        add("Gain", cam.gain().map(|v| v.to_string()), span(cam.gain_bounds()));
    }
    if cam.is_frame_rate_available().unwrap_or(false) {
        add("AcquisitionFrameRate", cam.frame_rate().map(|v| format!("{v} Hz")), span(cam.frame_rate_bounds()));
    }
    add(
        "TriggerSource",
        cam.trigger_source().map(|s| s.to_string()),
        cam.dup_available_trigger_sources().map(|v| v.iter().map(|s| s.to_string()).collect::<Vec<_>>().join(", ")),
    );
    add("TriggerMode", cam.string("TriggerMode").map(|s| s.to_string()), Ok("On, Off".into()));
    if cam.is_gv_device() {
        add("GevSCPSPacketSize", cam.gv_get_packet_size().map(|v| format!("{v} B")), Ok(String::new()));
        add("GevSCPD", cam.gv_get_packet_delay().map(|v| format!("{v} ns")), Ok(String::new()));
    }
    add("PayloadSize", cam.payload().map(|v| format!("{v} B")), Ok(String::new()));
    Ok((info, out))
}

/// The camera's region size, frame rate and pixel format now, for tools that use a camera as
/// it is set.
pub fn current(id: &str) -> Result<(usize, usize, f64, String), CameraError> {
    let (info, cam) = discover::open(id)?;
    let err = |what| CameraError::aravis(&info.id, what);
    let (_, _, w, h) = cam.region().map_err(err("region"))?;
    let rate = cam.frame_rate().map_err(err("AcquisitionFrameRate"))?;
    let format = cam.pixel_format_as_string().map_err(err("PixelFormat"))?.to_string();
    Ok((w as usize, h as usize, rate, format))
}
