//! One camera: opened, configured through its features, streaming.

use crate::{CameraError, CameraInfo, discover};
use aravis::prelude::*;
use aravis::{AcquisitionMode, Auto as ArvAuto, BufferStatus};
use pixfmt::{Grabbed, Next};
use rt_config::{Auto, GenicamConfig, Trigger, TriggerEdge};

/// What the camera reports after configuration: the values it holds, read back.
#[derive(Clone, Debug, PartialEq, serde::Serialize)]
pub struct Applied {
    /// The camera.
    pub camera: CameraInfo,
    /// `PixelFormat`.
    pub pixel_format: String,
    /// `OffsetX`, `OffsetY`, `Width`, `Height`.
    pub region: [i32; 4],
    /// `BinningHorizontal`, `BinningVertical` (1, 1 where the camera has none).
    pub binning: [i32; 2],
    /// Exposure time, µs (the camera's current value when it runs its own).
    pub exposure_us: f64,
    /// Whether the camera runs its exposure itself.
    pub exposure_auto: bool,
    /// Gain in the camera's unit (dB with SFNC `Gain`, raw steps with `GainRaw`).
    pub gain: f64,
    /// Whether the camera runs its gain itself.
    pub gain_auto: bool,
    /// Frames per second the camera runs at in free run.
    pub frame_rate: f64,
    /// The trigger as configured.
    pub trigger: String,
    /// GigE Vision stream packet size, bytes (None on USB3 Vision).
    pub packet_size: Option<u32>,
    /// Bytes per frame.
    pub payload: usize,
}

/// Frame counts since the camera was opened.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct Stats {
    /// Complete frames handed out.
    pub frames: u64,
    /// Frames that arrived incomplete (missing packets, wrong size, ...) and were dropped.
    pub incomplete: u64,
    /// Waits of the configured timeout with no frame.
    pub timeouts: u64,
    /// Frames the camera sent while no buffer was free (counted by Aravis).
    pub underruns: u64,
}

/// An open, configured, streaming camera.
pub struct Camera {
    info: CameraInfo,
    cam: aravis::Camera,
    stream: aravis::Stream,
    timeout_us: u64,
    software: bool,
    stats: Stats,
    /// The buffer handed out last, given back to the stream at the next call.
    held: Option<aravis::Buffer>,
}

impl Camera {
    /// Opens the camera `cfg.id` names, applies `cfg` with a region of `width` x `height` and
    /// `rate_hz` frames per second (free run and software trigger), and starts streaming.
    pub fn open(
        cfg: &GenicamConfig,
        width: usize,
        height: usize,
        rate_hz: f64,
    ) -> Result<(Camera, Applied), CameraError> {
        let (info, cam) = discover::open(&cfg.id)?;
        let name = info.id.clone();
        let err = |what| CameraError::aravis(&name, what);
        let s = Settings { cam: &cam, name: &name };
        s.pixel_format(crate::format(cfg.pixel_format).name())?;
        if cfg.binning != [1, 1] {
            s.binning(cfg.binning)?;
        }
        s.region([cfg.offset_x as i32, cfg.offset_y as i32, width as i32, height as i32])?;
        if let Some(e) = cfg.exposure_us {
            s.automatic(&EXPOSURE, e)?;
        }
        if let Some(g) = cfg.gain_db {
            s.automatic(&GAIN, g)?;
        }
        let software = s.trigger(cfg.trigger, cfg.trigger_edge, rate_hz)?;
        let packet_size = s.transport(cfg.packet_size, cfg.packet_delay_ns)?;
        cam.set_acquisition_mode(AcquisitionMode::Continuous).map_err(err("AcquisitionMode = Continuous"))?;
        let payload = cam.payload().map_err(err("PayloadSize"))? as usize;
        let stream = cam.create_stream().map_err(err("stream"))?;
        for _ in 0..cfg.buffers {
            stream.push_buffer(aravis::Buffer::new_allocate(payload));
        }
        let region = cam.region().map_err(err("region"))?;
        let binning = if cfg.binning == [1, 1] { (1, 1) } else { cam.binning().map_err(err("binning"))? };
        let applied = Applied {
            camera: info.clone(),
            pixel_format: cam.pixel_format_as_string().map_err(err("PixelFormat"))?.to_string(),
            region: [region.0, region.1, region.2, region.3],
            binning: [binning.0, binning.1],
            exposure_us: cam.exposure_time().map_err(err("ExposureTime"))?,
            exposure_auto: cfg.exposure_us == Some(Auto::Auto),
            gain: cam.gain().unwrap_or(f64::NAN),
            gain_auto: cfg.gain_db == Some(Auto::Auto),
            frame_rate: cam.frame_rate().unwrap_or(f64::NAN),
            trigger: match cfg.trigger {
                Trigger::Free | Trigger::Software => cfg.trigger.to_string(),
                line => format!("{line} {}", cfg.trigger_edge),
            },
            packet_size,
            payload,
        };
        cam.start_acquisition().map_err(err("AcquisitionStart"))?;
        tracing::info!(camera = %name, ?applied, "camera streaming");
        let timeout_us = cfg.timeout_ms * 1000;
        Ok((Camera { info, cam, stream, timeout_us, software, stats: Stats::default(), held: None }, applied))
    }

    /// The camera.
    pub fn info(&self) -> &CameraInfo {
        &self.info
    }

    /// Frame counts so far.
    pub fn stats(&self) -> Stats {
        let (_, _, underruns) = self.stream.statistics();
        Stats { underruns, ..self.stats }
    }

    /// Waits up to the configured timeout for the next frame (triggering it first in
    /// software-trigger mode); gives the previous one back to the stream.
    pub fn next_frame(&mut self) -> Result<Next<'_>, CameraError> {
        if let Some(b) = self.held.take() {
            self.stream.push_buffer(b);
        }
        if self.software {
            self.cam.software_trigger().map_err(CameraError::aravis(&self.info.id, "TriggerSoftware"))?;
        }
        let Some(buffer) = self.stream.timeout_pop_buffer(self.timeout_us) else {
            self.stats.timeouts += 1;
            return Ok(Next::Timeout);
        };
        let status = buffer.status();
        if status != BufferStatus::Success {
            self.stream.push_buffer(buffer);
            self.stats.incomplete += 1;
            return Ok(Next::Incomplete(status_name(status)));
        }
        let code = buffer.image_pixel_format().raw();
        let format = pixfmt::Format::from_pfnc(code)
            .ok_or_else(|| CameraError::Format { camera: self.info.id.clone(), code })?;
        let (width, height) = (buffer.image_width() as usize, buffer.image_height() as usize);
        let (pad_x, _) = buffer.image_padding();
        let (camera_ns, frame_id) = (buffer.timestamp(), buffer.frame_id());
        self.stats.frames += 1;
        let held = self.held.insert(buffer);
        let (ptr, len) = held.data();
        // SAFETY: Aravis filled the buffer's `len` bytes and no longer writes to it: it is off
        // the stream until `held` is pushed back, which the `&mut self` of the next call
        // orders after every use of this borrow.
        let data = unsafe { std::slice::from_raw_parts(ptr, len) };
        let stride = format.row_bytes(width) + pad_x.max(0) as usize;
        Ok(Next::Frame(Grabbed { data, width, height, stride, format, camera_ns, frame_id }))
    }

    /// Whether the camera still answers (reads a feature over its control channel).
    pub fn answers(&self) -> bool {
        self.cam.payload().is_ok()
    }
}

impl Drop for Camera {
    fn drop(&mut self) {
        // A camera that went away cannot be stopped; nothing else to do then.
        let _ = self.cam.stop_acquisition();
    }
}

fn status_name(s: BufferStatus) -> &'static str {
    match s {
        BufferStatus::Timeout => "timeout",
        BufferStatus::MissingPackets => "missing packets",
        BufferStatus::WrongPacketId => "wrong packet id",
        BufferStatus::SizeMismatch => "size mismatch",
        BufferStatus::Filling => "still filling",
        BufferStatus::Aborted => "aborted",
        BufferStatus::PayloadNotSupported => "payload not supported",
        BufferStatus::Cleared => "cleared",
        _ => "unknown status",
    }
}

type Query<T> = fn(&aravis::Camera) -> Result<T, glib::Error>;

/// A setting the camera can run itself or hold at a value, by the Aravis calls for it.
struct Automatic {
    /// The feature, and the one of its automatic mode.
    feature: &'static str,
    auto_feature: &'static str,
    /// Its key in `[camera.genicam]`, and the unit of its values.
    key: &'static str,
    unit: &'static str,
    available: Query<bool>,
    auto_available: Query<bool>,
    set_auto: fn(&aravis::Camera, ArvAuto) -> Result<(), glib::Error>,
    bounds: Query<(f64, f64)>,
    set: fn(&aravis::Camera, f64) -> Result<(), glib::Error>,
    get: Query<f64>,
}

const EXPOSURE: Automatic = Automatic {
    feature: "ExposureTime",
    auto_feature: "ExposureAuto",
    key: "exposure_us",
    unit: " µs",
    available: |c| c.is_exposure_time_available(),
    auto_available: |c| c.is_exposure_auto_available(),
    set_auto: |c, a| c.set_exposure_time_auto(a),
    bounds: |c| c.exposure_time_bounds(),
    set: |c, v| c.set_exposure_time(v),
    get: |c| c.exposure_time(),
};

const GAIN: Automatic = Automatic {
    feature: "Gain",
    auto_feature: "GainAuto",
    key: "gain_db",
    unit: "",
    available: |c| c.is_gain_available(),
    auto_available: |c| c.is_gain_auto_available(),
    set_auto: |c, a| c.set_gain_auto(a),
    bounds: |c| c.gain_bounds(),
    set: |c, v| c.set_gain(v),
    get: |c| c.gain(),
};

/// Setting features one by one, each read back.
struct Settings<'a> {
    cam: &'a aravis::Camera,
    name: &'a str,
}

impl Settings<'_> {
    fn refused(&self, feature: &'static str, value: impl std::fmt::Display, why: impl Into<String>) -> CameraError {
        CameraError::Refused { camera: self.name.into(), feature, value: value.to_string(), why: why.into() }
    }

    fn missing(&self, feature: &'static str, what: impl Into<String>) -> CameraError {
        CameraError::Missing { camera: self.name.into(), feature, what: what.into() }
    }

    fn pixel_format(&self, want: &str) -> Result<(), CameraError> {
        let f = "PixelFormat";
        let available: Vec<String> = self
            .cam
            .dup_available_pixel_formats_as_strings()
            .map_err(|e| self.refused(f, want, e.message()))?
            .iter()
            .map(|s| s.to_string())
            .collect();
        if !available.iter().any(|a| a == want) {
            return Err(self.refused(f, want, format!("the camera offers {}", available.join(", "))));
        }
        self.cam.set_pixel_format_from_string(want).map_err(|e| self.refused(f, want, e.message()))?;
        let got = self.cam.pixel_format_as_string().map_err(|e| self.refused(f, want, e.message()))?;
        if got != want {
            return Err(self.refused(f, want, format!("the camera kept {got}")));
        }
        Ok(())
    }

    fn binning(&self, [x, y]: [u32; 2]) -> Result<(), CameraError> {
        if !self.cam.is_binning_available().unwrap_or(false) {
            return Err(self.missing("BinningHorizontal", format!("binning = [{x}, {y}]")));
        }
        let (bx, by) = (self.cam.x_binning_bounds(), self.cam.y_binning_bounds());
        for (feature, v, b) in [("BinningHorizontal", x, bx), ("BinningVertical", y, by)] {
            if let Ok((lo, hi)) = b
                && !(lo..=hi).contains(&(v as i32))
            {
                return Err(self.refused(feature, v, format!("the camera takes {lo}..={hi}")));
            }
        }
        self.cam.set_binning(x as i32, y as i32).map_err(|e| self.refused("BinningHorizontal", x, e.message()))?;
        let got = self.cam.binning().map_err(|e| self.refused("BinningHorizontal", x, e.message()))?;
        if got != (x as i32, y as i32) {
            return Err(self.refused("BinningHorizontal", format!("[{x}, {y}]"), format!("the camera kept {got:?}")));
        }
        Ok(())
    }

    fn region(&self, [x, y, w, h]: [i32; 4]) -> Result<(), CameraError> {
        let c = self.cam;
        type Bounds = Result<(i32, i32), glib::Error>;
        let checks: [(&'static str, i32, Bounds); 4] = [
            ("Width", w, c.width_bounds()),
            ("Height", h, c.height_bounds()),
            ("OffsetX", x, if x == 0 { Ok((0, 0)) } else { c.x_offset_bounds() }),
            ("OffsetY", y, if y == 0 { Ok((0, 0)) } else { c.y_offset_bounds() }),
        ];
        for (feature, v, bounds) in checks {
            let (lo, hi) = bounds.map_err(|e| self.refused(feature, v, e.message()))?;
            // Offsets' bounds depend on the size: the sensor less the region.
            let sensor = c.sensor_size().ok();
            let hi = match (feature, sensor) {
                ("OffsetX", Some((sw, _))) => hi.max(sw - w),
                ("OffsetY", Some((_, sh))) => hi.max(sh - h),
                _ => hi,
            };
            if !(lo..=hi).contains(&v) {
                let what = if feature.starts_with("Offset") { "camera.genicam.offset" } else { "camera.width/height" };
                return Err(self.refused(feature, v, format!("the camera takes {lo}..={hi} ({what})")));
            }
        }
        c.set_region(x, y, w, h).map_err(|e| self.refused("Width", w, e.message()))?;
        let got = c.region().map_err(|e| self.refused("Width", w, e.message()))?;
        if got != (x, y, w, h) {
            return Err(self.refused(
                "Width",
                format!("region {w}x{h} at ({x}, {y})"),
                format!("the camera kept {}x{} at ({}, {}) (its increments?)", got.2, got.3, got.0, got.1),
            ));
        }
        Ok(())
    }

    /// Sets one of the settings a camera can run itself: its automatic mode on or off, and a
    /// value within its bounds, read back.
    fn automatic(&self, a: &Automatic, want: Auto) -> Result<(), CameraError> {
        let c = self.cam;
        let auto = (a.auto_available)(c).unwrap_or(false);
        let Auto::Value(v) = want else {
            if !auto {
                return Err(self.missing(a.auto_feature, format!("{} = \"auto\"", a.key)));
            }
            return (a.set_auto)(c, ArvAuto::Continuous)
                .map_err(|e| self.refused(a.auto_feature, "Continuous", e.message()));
        };
        if !(a.available)(c).unwrap_or(false) {
            return Err(self.missing(a.feature, format!("{} = {v}", a.key)));
        }
        if auto {
            (a.set_auto)(c, ArvAuto::Off).map_err(|e| self.refused(a.auto_feature, "Off", e.message()))?;
        }
        let (lo, hi) = (a.bounds)(c).map_err(|e| self.refused(a.feature, v, e.message()))?;
        if !(lo..=hi).contains(&v) {
            return Err(self.refused(a.feature, v, format!("the camera takes {lo}..={hi}{}", a.unit)));
        }
        (a.set)(c, v).map_err(|e| self.refused(a.feature, v, e.message()))?;
        let got = (a.get)(c).map_err(|e| self.refused(a.feature, v, e.message()))?;
        close(got, v)
            .then_some(())
            .ok_or_else(|| self.refused(a.feature, v, format!("the camera holds {got}{}", a.unit)))
    }

    /// Returns whether each frame needs a software trigger.
    fn trigger(&self, t: Trigger, edge: TriggerEdge, rate_hz: f64) -> Result<bool, CameraError> {
        let c = self.cam;
        let source = match t {
            Trigger::Free => {
                c.clear_triggers().map_err(|e| self.refused("TriggerMode", "Off", e.message()))?;
                let f = "AcquisitionFrameRate";
                if !c.is_frame_rate_available().unwrap_or(false) {
                    return Err(self.missing(f, format!("rate_hz = {rate_hz} in free run")));
                }
                let (lo, hi) = c.frame_rate_bounds().map_err(|e| self.refused(f, rate_hz, e.message()))?;
                if !(lo..=hi).contains(&rate_hz) {
                    return Err(self.refused(f, rate_hz, format!("the camera takes {lo}..={hi} Hz (camera.rate_hz)")));
                }
                c.set_frame_rate(rate_hz).map_err(|e| self.refused(f, rate_hz, e.message()))?;
                let got = c.frame_rate().map_err(|e| self.refused(f, rate_hz, e.message()))?;
                return close(got, rate_hz)
                    .then_some(false)
                    .ok_or_else(|| self.refused(f, rate_hz, format!("the camera holds {got} Hz")));
            }
            // A camera without software triggering lacks the source, refused below.
            Trigger::Software => "Software",
            Trigger::Line0 => "Line0",
            Trigger::Line1 => "Line1",
            Trigger::Line2 => "Line2",
            Trigger::Line3 => "Line3",
        };
        let sources: Vec<String> =
            c.dup_available_trigger_sources().map(|v| v.iter().map(|s| s.to_string()).collect()).unwrap_or_default();
        if !sources.iter().any(|s| s == source) {
            return Err(self.refused("TriggerSource", source, format!("the camera offers {}", sources.join(", "))));
        }
        c.set_trigger(source).map_err(|e| self.refused("TriggerSource", source, e.message()))?;
        if t != Trigger::Software {
            let activation = match edge {
                TriggerEdge::Rising => "RisingEdge",
                TriggerEdge::Falling => "FallingEdge",
            };
            c.set_string("TriggerActivation", activation)
                .map_err(|e| self.refused("TriggerActivation", activation, e.message()))?;
        }
        let got = c.trigger_source().map_err(|e| self.refused("TriggerSource", source, e.message()))?;
        if got != source {
            return Err(self.refused("TriggerSource", source, format!("the camera kept {got}")));
        }
        Ok(t == Trigger::Software)
    }

    /// GigE Vision packet size and delay; returns the packet size in use.
    fn transport(&self, size: Option<u32>, delay_ns: Option<u64>) -> Result<Option<u32>, CameraError> {
        let c = self.cam;
        if !c.is_gv_device() {
            if size.is_some() || delay_ns.is_some() {
                return Err(self.missing("GevSCPSPacketSize", "packet_size and packet_delay_ns (GigE Vision only)"));
            }
            return Ok(None);
        }
        let f = "GevSCPSPacketSize";
        match size {
            Some(p) => {
                c.gv_set_packet_size(p as i32).map_err(|e| self.refused(f, p, e.message()))?;
                let got = c.gv_get_packet_size().map_err(|e| self.refused(f, p, e.message()))?;
                if got != p {
                    return Err(self.refused(f, p, format!("the camera holds {got} bytes")));
                }
            }
            // The largest packet the path carries without fragmenting, found by Aravis.
            None => c.gv_auto_packet_size().map_err(|e| self.refused(f, "auto", e.message()))?,
        }
        if let Some(d) = delay_ns {
            c.gv_set_packet_delay(d as i64).map_err(|e| self.refused("GevSCPD", d, e.message()))?;
        }
        Ok(Some(c.gv_get_packet_size().map_err(|e| self.refused(f, "read back", e.message()))?))
    }
}

/// Read back within the camera's rounding: 1% or one unit.
fn close(got: f64, want: f64) -> bool {
    (got - want).abs() <= (0.01 * want.abs()).max(1.0)
}
