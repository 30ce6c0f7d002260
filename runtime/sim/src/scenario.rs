//! Scenario files: the camera, the target, the start and goal poses of the target in the
//! camera frame, the target's motion, the servo settings and the run's length, in TOML.

use nalgebra::{Isometry3, Point2, Translation3, Vector3};
use rt_config::validate::{self, Failure, fail, in_range, positive};
use rt_config::{ConfigError, Intrinsics, Pose, ServoConfig};
use serde::Deserialize;
use std::path::Path;

/// The built-in scenarios: (name, TOML).
pub const BUILT_IN: [(&str, &str); 6] = [
    ("A", include_str!("../scenarios/A.toml")),
    ("B", include_str!("../scenarios/B.toml")),
    ("C", include_str!("../scenarios/C.toml")),
    ("visp-4pts", include_str!("../scenarios/visp-4pts.toml")),
    ("track-line", include_str!("../scenarios/track-line.toml")),
    ("track-sine", include_str!("../scenarios/track-sine.toml")),
];

/// A scenario as written in its file.
#[derive(Clone, Debug, Deserialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct Scenario {
    /// Short name.
    pub name: String,
    /// What it shows.
    #[serde(default)]
    pub description: String,
    /// Timing and options of the run.
    #[serde(default)]
    pub run: RunConfig,
    /// The camera; the cell's when absent.
    pub camera: Option<CameraConfig>,
    /// The target.
    pub target: TargetConfig,
    /// Pose of the target in the camera frame at the start (cMo).
    pub start: Pose,
    /// Pose of the target in the camera frame at the goal (c*Mo).
    pub goal: Pose,
    /// How the target moves; still when absent.
    pub motion: Option<Motion>,
    /// Servo gain and interaction matrix; the cell's when absent.
    pub servo: Option<ServoConfig>,
    /// What a run must stay within.
    #[serde(default)]
    pub bounds: Bounds,
}

/// What a run of a scenario must stay within; a run beyond one is reported as failed.
#[derive(Clone, Copy, Debug, Default, Deserialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct Bounds {
    /// The largest distance of any feature from its straight start-to-goal line, px.
    pub max_path_deviation_px: Option<f64>,
    /// The longest feature path, as a multiple of its straight start-to-goal distance.
    pub max_path_length_ratio: Option<f64>,
    /// How far any feature may pass its goal along its start-to-goal direction, px.
    pub max_overshoot_px: Option<f64>,
}

/// Timing and options.
#[derive(Clone, Debug, Deserialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct RunConfig {
    /// Simulated time, s.
    #[serde(default = "default_duration")]
    pub duration_s: f64,
    /// Vision frame rate, Hz.
    #[serde(default = "default_vision_hz")]
    pub vision_hz: f64,
    /// Joint integration (bus cycle) rate, Hz.
    #[serde(default = "default_cycle_hz")]
    pub cycle_hz: f64,
    /// Depth in the interaction matrix: `current` (known), `estimated` (from the image, by
    /// the target's homography) or `desired`.
    #[serde(default = "default_depth")]
    pub depth: String,
    /// Feedforward of the estimated target motion.
    #[serde(default)]
    pub compensation: bool,
    /// Feedforward filter: detection noise of a feature, px.
    #[serde(default = "default_measurement_px")]
    pub measurement_px: f64,
    /// Feedforward filter: how fast the target-induced feature acceleration may change,
    /// px/s² per √s.
    #[serde(default = "default_acceleration_change")]
    pub acceleration_change_px: f64,
    /// Error below which the run counts as converged, px.
    #[serde(default = "default_converged")]
    pub converged_px: f64,
    /// Start of the steady state for the tracking RMS, s; the last third of the run if absent.
    pub steady_state_after_s: Option<f64>,
    /// Seed of the sensor noise.
    #[serde(default = "default_seed")]
    pub seed: u64,
}

impl Default for RunConfig {
    fn default() -> Self {
        Self {
            duration_s: default_duration(),
            vision_hz: default_vision_hz(),
            cycle_hz: default_cycle_hz(),
            depth: default_depth(),
            compensation: false,
            measurement_px: default_measurement_px(),
            acceleration_change_px: default_acceleration_change(),
            converged_px: default_converged(),
            steady_state_after_s: None,
            seed: default_seed(),
        }
    }
}

fn default_duration() -> f64 {
    8.0
}
fn default_vision_hz() -> f64 {
    110.0
}
fn default_cycle_hz() -> f64 {
    1000.0
}
fn default_depth() -> String {
    "current".into()
}
fn default_measurement_px() -> f64 {
    0.3
}
fn default_acceleration_change() -> f64 {
    400.0
}
fn default_converged() -> f64 {
    0.5
}
fn default_seed() -> u64 {
    1
}

/// The scenario's camera.
#[derive(Clone, Copy, Debug, Deserialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct CameraConfig {
    /// Image width, px.
    pub width: usize,
    /// Image height, px.
    pub height: usize,
    /// Intrinsics and distortion.
    pub intrinsics: Intrinsics,
}

/// The target: a square or a polygon, dark on a light plane.
#[derive(Clone, Debug, Deserialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct TargetConfig {
    /// Side of a square target, m.
    pub square_m: Option<f64>,
    /// Vertices of a polygon target, m, in order.
    pub polygon_m: Option<Vec<[f64; 2]>>,
    /// Sensor noise, grey levels (standard deviation).
    #[serde(default)]
    pub noise_sigma: f64,
    /// Brightness change across the image, as a fraction.
    #[serde(default)]
    pub gradient: f64,
}

/// How the target moves, in the axes of the camera frame at the start.
#[derive(Clone, Copy, Debug, Deserialize, PartialEq)]
#[serde(tag = "kind", rename_all = "lowercase", deny_unknown_fields)]
pub enum Motion {
    /// Constant velocity from `start_s` on.
    Line {
        /// Velocity, m/s.
        velocity_mps: [f64; 3],
        /// When it starts moving, s.
        #[serde(default)]
        start_s: f64,
    },
    /// x(t) = amplitude · sin(2π (t − start) / period) from `start_s` on.
    Sine {
        /// Amplitude, m.
        amplitude_m: [f64; 3],
        /// Period, s.
        period_s: f64,
        /// When it starts moving, s.
        #[serde(default)]
        start_s: f64,
    },
}

impl Motion {
    /// The target's displacement at time `t`, in the start camera frame's axes.
    pub fn displacement(&self, t: f64) -> Vector3<f64> {
        match *self {
            Motion::Line { velocity_mps, start_s } => Vector3::from(velocity_mps) * (t - start_s).max(0.0),
            Motion::Sine { amplitude_m, period_s, start_s } => {
                Vector3::from(amplitude_m) * (std::f64::consts::TAU * (t - start_s).max(0.0) / period_s).sin()
            }
        }
    }
}

impl Scenario {
    /// The servo settings the run uses: the scenario's, or the cell's when it has none.
    pub fn servo_config<'a>(&'a self, cell: &'a rt_config::CellConfig) -> &'a ServoConfig {
        self.servo.as_ref().unwrap_or(&cell.servo)
    }

    /// Parses and checks a scenario; `origin` names it in errors.
    pub fn parse(text: &str, origin: &str) -> Result<Self, ConfigError> {
        let s: Scenario = toml::from_str(text)
            .map_err(|e| ConfigError::Parse { file: origin.to_string(), message: e.to_string() })?;
        s.check().map_err(|f| ConfigError::invalid(origin, f))?;
        Ok(s)
    }

    /// Reads a scenario file.
    pub fn load(path: &Path) -> Result<Self, ConfigError> {
        let text = std::fs::read_to_string(path)
            .map_err(|e| ConfigError::Io { file: path.display().to_string(), message: e.to_string() })?;
        Self::parse(&text, &path.display().to_string())
    }

    /// A built-in scenario by name.
    pub fn built_in(name: &str) -> Option<Self> {
        BUILT_IN.iter().find(|(n, _)| *n == name).map(|(n, text)| {
            Self::parse(text, &format!("built-in scenario {n}")).expect("built-in scenarios are valid")
        })
    }

    /// The TOML of a built-in scenario (to start a variant from).
    pub fn built_in_text(name: &str) -> String {
        BUILT_IN.iter().find(|(n, _)| *n == name).map(|(_, t)| t.to_string()).unwrap_or_default()
    }

    /// The names of the built-in scenarios, comma-separated.
    pub fn names() -> String {
        BUILT_IN.iter().map(|(n, _)| *n).collect::<Vec<_>>().join(", ")
    }

    /// The target's polygon vertices, m.
    pub fn target_polygon(&self) -> Vec<Point2<f64>> {
        match (&self.target.square_m, &self.target.polygon_m) {
            (Some(side), _) => {
                let h = side / 2.0;
                vec![Point2::new(-h, -h), Point2::new(h, -h), Point2::new(h, h), Point2::new(-h, h)]
            }
            (None, Some(p)) => p.iter().map(|v| Point2::new(v[0], v[1])).collect(),
            (None, None) => unreachable!("checked: one of square_m and polygon_m"),
        }
    }

    /// Start pose cMo.
    pub fn start_pose(&self) -> Isometry3<f64> {
        self.start.isometry()
    }

    /// Goal pose c*Mo.
    pub fn goal_pose(&self) -> Isometry3<f64> {
        self.goal.isometry()
    }

    /// The target's displacement at `t` as a translation in the start camera frame.
    pub fn displacement(&self, t: f64) -> Translation3<f64> {
        Translation3::from(self.motion.map(|m| m.displacement(t)).unwrap_or_else(Vector3::zeros))
    }

    fn check(&self) -> Result<(), Failure> {
        if self.name.is_empty() || self.name.len() > 64 {
            fail("name", format!("{:?}", self.name), "1 to 64 characters")?;
        }
        let r = &self.run;
        in_range("run.duration_s", r.duration_s, 0.01, 3600.0, "seconds")?;
        in_range("run.cycle_hz", r.cycle_hz, 100.0, 10_000.0, "a cycle rate in Hz")?;
        in_range("run.vision_hz", r.vision_hz, 1.0, r.cycle_hz, "a frame rate in Hz, at most run.cycle_hz")?;
        if !matches!(r.depth.as_str(), "current" | "estimated" | "desired") {
            fail("run.depth", format!("{:?}", r.depth), "\"current\", \"estimated\" or \"desired\"")?;
        }
        in_range("run.measurement_px", r.measurement_px, 1e-6, 100.0, "pixels")?;
        in_range("run.acceleration_change_px", r.acceleration_change_px, 1e-6, 1e7, "px/s² per √s")?;
        in_range("run.converged_px", r.converged_px, 1e-6, 1000.0, "pixels")?;
        if let Some(t) = r.steady_state_after_s {
            in_range("run.steady_state_after_s", t, 0.0, r.duration_s, "seconds within the run")?;
        }
        if let Some(c) = &self.camera {
            for (k, v) in [("camera.width", c.width), ("camera.height", c.height)] {
                if !(vision::MIN_SIDE..=4096).contains(&v) {
                    fail(k, v, format!("{}..=4096 pixels", vision::MIN_SIDE))?;
                }
            }
            validate::intrinsics("camera.intrinsics", &c.intrinsics, c.width, c.height)?;
        }
        let t = &self.target;
        match (t.square_m, &t.polygon_m) {
            (Some(_), Some(_)) | (None, None) => fail(
                "target",
                "a square and a polygon, or neither",
                "exactly one of target.square_m and target.polygon_m",
            )?,
            (Some(side), None) => positive("target.square_m", side)?,
            (None, Some(p)) => {
                if let Err(e) = scene::Target::polygon(p.iter().map(|v| Point2::new(v[0], v[1])).collect()) {
                    fail("target.polygon_m", format!("{} vertices", p.len()), format!("a simple polygon: {e}"))?;
                }
            }
        }
        in_range("target.noise_sigma", t.noise_sigma, 0.0, 64.0, "a standard deviation in grey levels")?;
        in_range("target.gradient", t.gradient, -1.0, 1.0, "a fraction")?;
        validate::target_pose("start", &self.start)?;
        validate::target_pose("goal", &self.goal)?;
        match self.motion {
            Some(Motion::Line { velocity_mps, start_s }) => {
                for (i, v) in velocity_mps.iter().enumerate() {
                    in_range(&format!("motion.velocity_mps[{i}]"), *v, -10.0, 10.0, "m/s")?;
                }
                in_range("motion.start_s", start_s, 0.0, r.duration_s, "seconds within the run")?;
            }
            Some(Motion::Sine { amplitude_m, period_s, start_s }) => {
                for (i, v) in amplitude_m.iter().enumerate() {
                    in_range(&format!("motion.amplitude_m[{i}]"), *v, -10.0, 10.0, "m")?;
                }
                in_range("motion.period_s", period_s, 0.01, 3600.0, "seconds")?;
                in_range("motion.start_s", start_s, 0.0, r.duration_s, "seconds within the run")?;
            }
            None => {}
        }
        if let Some(s) = &self.servo {
            validate::servo("servo", s)?;
        }
        if let Some(d) = self.bounds.max_path_deviation_px {
            in_range("bounds.max_path_deviation_px", d, 0.0, 1e5, "pixels")?;
        }
        if let Some(r) = self.bounds.max_path_length_ratio {
            in_range("bounds.max_path_length_ratio", r, 1.0, 1e3, "a ratio of at least 1")?;
        }
        if let Some(o) = self.bounds.max_overshoot_px {
            in_range("bounds.max_overshoot_px", o, 0.0, 1e5, "pixels")?;
        }
        Ok(())
    }
}
