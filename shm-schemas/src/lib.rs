//! The shared-memory layouts of ravs: frames, feature sets, robot state and operator commands.
//!
//! Every type is `#[repr(C)]` and [`ZeroCopySend`]: no pointers, no `Drop`, fixed capacity, so
//! a sample in shared memory is readable by any process (and any language) built against the
//! same [`SCHEMA_VERSION`]. Fields another process fills in are never trusted: formats and
//! kinds are plain integers read through checked accessors, and every header carries the
//! schema version, which each process checks when it connects.

#![warn(missing_docs)]
use iceoryx2::prelude::*;
use thiserror::Error;

/// Version of these layouts; bump on any change of a type below.
pub const SCHEMA_VERSION: u32 = 8;
/// Most corners one feature set carries.
pub const MAX_CORNERS: usize = 256;
/// Most edge points one feature set carries (a subsample of the chains when there are more).
pub const MAX_EDGE_POINTS: usize = 4096;
/// Most desired point features an operator command carries.
pub const MAX_DESIRED: usize = 16;
/// Joints of the arm.
pub const JOINTS: usize = 6;

/// A sample that cannot be used.
#[derive(Debug, Error, Clone, PartialEq, Eq)]
pub enum SchemaError {
    /// The peer was built against other layouts.
    #[error(
        "shared-memory schema mismatch: this process speaks version {ours}, the peer version {theirs}; rebuild both from the same ravs"
    )]
    Version {
        /// The schema this process speaks.
        ours: u32,
        /// The schema of the peer's sample.
        theirs: u32,
    },
    /// A field holds a value outside its set.
    #[error("{field} = {value} is not a valid value")]
    BadValue {
        /// The field.
        field: &'static str,
        /// The value it holds.
        value: u32,
    },
    /// A frame header disagrees with its payload.
    #[error("frame {sequence}: {what}")]
    Frame {
        /// The frame's sequence number.
        sequence: u64,
        /// What disagrees.
        what: String,
    },
}

/// The value numbered `value` in `all`, counting from 1 (the closed sets' integer values: 0
/// is never one, so a field never filled in is refused).
fn numbered<T: Copy>(all: &[T], value: u32) -> Option<T> {
    all.get((value as usize).wrapping_sub(1)).copied()
}

/// Checks a peer's schema version against ours.
pub fn check_schema(theirs: u32) -> Result<(), SchemaError> {
    if theirs == SCHEMA_VERSION { Ok(()) } else { Err(SchemaError::Version { ours: SCHEMA_VERSION, theirs }) }
}

/// Pixel layout of a frame.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
#[repr(u32)]
pub enum PixelFormat {
    /// 8-bit grey, one byte per pixel.
    Grey8 = 1,
    /// 8-bit interleaved RGB, three bytes per pixel.
    Rgb8 = 3,
}

impl PixelFormat {
    /// Bytes per pixel.
    pub fn bytes_per_pixel(self) -> usize {
        self as usize
    }
}

/// The user header of a frame sample; the payload is the pixel bytes. The default (all zero,
/// schema 0) fails validation, so a frame whose header was never filled in is rejected.
#[derive(Clone, Copy, Debug, Default, PartialEq, ZeroCopySend)]
#[repr(C)]
pub struct FrameHeader {
    /// [`SCHEMA_VERSION`] of the writer.
    pub schema: u32,
    /// [`PixelFormat`] as its integer value.
    pub format: u32,
    /// Frame counter of the camera, +1 per frame (gaps mean drops).
    pub sequence: u64,
    /// Capture time, CLOCK_MONOTONIC nanoseconds.
    pub capture_ns: u64,
    /// Exposure time, microseconds.
    pub exposure_us: u32,
    /// Width, pixels.
    pub width: u32,
    /// Height, pixels.
    pub height: u32,
    /// Bytes from one row to the next.
    pub stride: u32,
    /// The camera's own timestamp, ns on its clock (0: the source has none).
    pub camera_ns: u64,
    /// The camera's frame id (GigE Vision block id; 0: the source has none).
    pub camera_frame_id: u64,
    /// CLOCK_MONOTONIC when the frame reached the host (from a real camera; else the
    /// capture time).
    pub arrival_ns: u64,
    /// Frames the source lost so far before shared memory (GenICam blocks that arrived
    /// incomplete, damaged V4L2 buffers, frames of the wrong size); 0 for sources that lose none.
    pub frames_lost: u64,
}

impl FrameHeader {
    /// The pixel format, if the field holds a known one.
    pub fn pixel_format(&self) -> Result<PixelFormat, SchemaError> {
        match self.format {
            1 => Ok(PixelFormat::Grey8),
            3 => Ok(PixelFormat::Rgb8),
            value => Err(SchemaError::BadValue { field: "frame format", value }),
        }
    }

    /// Checks the schema and that the header agrees with a payload of `payload_len` bytes.
    pub fn validate(&self, payload_len: usize) -> Result<PixelFormat, SchemaError> {
        check_schema(self.schema)?;
        let format = self.pixel_format()?;
        let bad = |what: String| Err(SchemaError::Frame { sequence: self.sequence, what });
        let (w, h, stride) = (self.width as usize, self.height as usize, self.stride as usize);
        if w == 0 || h == 0 {
            return bad(format!("size {w}x{h} is empty"));
        }
        let row = w * format.bytes_per_pixel();
        if stride < row {
            return bad(format!("stride {stride} is smaller than a row of {row} bytes"));
        }
        let needed = stride * (h - 1) + row;
        if payload_len < needed {
            return bad(format!(
                "payload of {payload_len} bytes is shorter than the {needed} that {w}x{h} at stride {stride} need"
            ));
        }
        Ok(format)
    }
}

/// A corner in a feature set.
#[derive(Clone, Copy, Debug, Default, PartialEq, ZeroCopySend)]
#[repr(C)]
pub struct CornerSample {
    /// Sub-pixel column.
    pub x: f32,
    /// Sub-pixel row.
    pub y: f32,
    /// Corner response.
    pub response: f32,
}

/// An edge point in a feature set.
#[derive(Clone, Copy, Debug, Default, PartialEq, ZeroCopySend)]
#[repr(C)]
pub struct EdgePointSample {
    /// Sub-pixel column.
    pub x: f32,
    /// Sub-pixel row.
    pub y: f32,
}

/// When each stage of one frame finished, CLOCK_MONOTONIC nanoseconds.
#[derive(Clone, Copy, Debug, Default, PartialEq, ZeroCopySend)]
#[repr(C)]
pub struct StageTimestamps {
    /// The camera captured the frame.
    pub capture_ns: u64,
    /// Vision received it.
    pub received_ns: u64,
    /// Edges were done.
    pub edges_ns: u64,
    /// Corners were done.
    pub corners_ns: u64,
    /// The feature set was published.
    pub published_ns: u64,
}

/// The features of one frame.
#[derive(Clone, Copy, Debug, PartialEq, ZeroCopySend)]
#[repr(C)]
pub struct FeatureSet {
    /// [`SCHEMA_VERSION`] of the writer.
    pub schema: u32,
    /// Corners used in `corners`.
    pub corner_count: u32,
    /// Sequence number of the frame these features come from.
    pub frame_sequence: u64,
    /// Stage times.
    pub times: StageTimestamps,
    /// Hysteresis thresholds applied, 1/16 Sobel units.
    pub threshold_low: u32,
    /// High threshold.
    pub threshold_high: u32,
    /// Number of edge chains.
    pub chain_count: u32,
    /// Number of closed chains.
    pub closed_chain_count: u32,
    /// Edge pixels in all chains.
    pub edge_pixel_count: u32,
    /// Points used in `edge_points`.
    pub edge_point_count: u32,
    /// Frames vision skipped so far because a newer one was waiting (newest wins).
    pub frames_dropped: u32,
    /// Frames vision refused so far (header disagreeing with payload, or another schema).
    pub frames_rejected: u32,
    /// Frames vision processed so far, this one included: its own rate is the change of this
    /// over the change of `times.published_ns` (the camera's is `frame_sequence`'s).
    pub frames_processed: u64,
    /// The camera's [`FrameHeader::frames_lost`] on this set's frame.
    pub camera_frames_lost: u64,
    /// Corners, strongest first.
    pub corners: [CornerSample; MAX_CORNERS],
    /// Edge points, chain by chain (evenly subsampled when the chains hold more).
    pub edge_points: [EdgePointSample; MAX_EDGE_POINTS],
}

impl FeatureSet {
    /// A set with nothing in it (schema filled in).
    pub const fn empty() -> Self {
        Self {
            schema: SCHEMA_VERSION,
            corner_count: 0,
            frame_sequence: 0,
            times: StageTimestamps { capture_ns: 0, received_ns: 0, edges_ns: 0, corners_ns: 0, published_ns: 0 },
            threshold_low: 0,
            threshold_high: 0,
            chain_count: 0,
            closed_chain_count: 0,
            edge_pixel_count: 0,
            edge_point_count: 0,
            frames_dropped: 0,
            frames_rejected: 0,
            frames_processed: 0,
            camera_frames_lost: 0,
            corners: [CornerSample { x: 0.0, y: 0.0, response: 0.0 }; MAX_CORNERS],
            edge_points: [EdgePointSample { x: 0.0, y: 0.0 }; MAX_EDGE_POINTS],
        }
    }

    /// The corners in use; at most [`MAX_CORNERS`] whatever the count field says.
    pub fn corners(&self) -> &[CornerSample] {
        &self.corners[..(self.corner_count as usize).min(MAX_CORNERS)]
    }

    /// The edge points in use.
    pub fn edge_points(&self) -> &[EdgePointSample] {
        &self.edge_points[..(self.edge_point_count as usize).min(MAX_EDGE_POINTS)]
    }

    /// The camera's and vision's counters this set carries, with their times.
    pub fn counters(&self) -> FeatureCounters {
        FeatureCounters {
            frame: self.frame_sequence,
            capture_ns: self.times.capture_ns,
            processed: self.frames_processed,
            published_ns: self.times.published_ns,
        }
    }
}

/// The camera's and vision's own counters in one feature set, from which their rates follow
/// (not from how many sets a reader happened to see).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct FeatureCounters {
    /// The camera's frame counter (the frame these features come from).
    pub frame: u64,
    /// When that frame was captured, ns.
    pub capture_ns: u64,
    /// Vision's count of frames processed.
    pub processed: u64,
    /// When vision published the set, ns.
    pub published_ns: u64,
}

impl FeatureCounters {
    /// The camera's and vision's rates, frames a second, from `earlier` to these; None over no
    /// time or where a counter went back (a restarted process).
    ///
    /// ```
    /// let mut a = shm_schemas::FeatureSet::empty();
    /// (a.frame_sequence, a.times.capture_ns, a.frames_processed, a.times.published_ns) = (60, 0, 50, 0);
    /// let mut b = a;
    /// (b.frame_sequence, b.times.capture_ns, b.frames_processed, b.times.published_ns) = (120, 1_000_000_000, 100, 1_000_000_000);
    /// assert_eq!(b.counters().rates_since(&a.counters()), (Some(60.0), Some(50.0)));
    /// ```
    pub fn rates_since(&self, earlier: &FeatureCounters) -> (Option<f64>, Option<f64>) {
        let rate = |a: u64, b: u64, from_ns: u64, to_ns: u64| {
            (to_ns > from_ns && b >= a).then(|| (b - a) as f64 * 1e9 / (to_ns - from_ns) as f64)
        };
        (
            rate(earlier.frame, self.frame, earlier.capture_ns, self.capture_ns),
            rate(earlier.processed, self.processed, earlier.published_ns, self.published_ns),
        )
    }

    /// Whether a counter went back since `earlier`: the camera or vision started again.
    pub fn restarted_since(&self, earlier: &FeatureCounters) -> bool {
        self.frame < earlier.frame || self.processed < earlier.processed
    }
}

/// What control is doing: one explicit state machine (see `docs/control.md`). Control
/// starts in [`Mode::Disabled`], after a restart and after a fault reset too; only an
/// operator's command moves the arm.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
#[repr(u32)]
pub enum Mode {
    /// Drives not in Operation enabled: nothing can move.
    Disabled = 1,
    /// Drives enabled, zero velocity (also while ramping down from Servo or Jog).
    Hold = 2,
    /// The IBVS law drives the arm.
    Servo = 3,
    /// The operator's jog drives the arm, as long as it is renewed (the deadman).
    Jog = 4,
    /// Decelerating to zero within the limits: an operator's stop, or a fault.
    QuickStop = 5,
    /// At rest on a fault, waiting for a reset.
    Fault = 6,
}

impl Mode {
    /// The mode of an integer field.
    pub fn from_u32(value: u32) -> Result<Self, SchemaError> {
        numbered(&Self::ALL, value).ok_or(SchemaError::BadValue { field: "robot mode", value })
    }

    /// Every mode, in the order of their values (from 1).
    pub const ALL: [Mode; 6] = [Mode::Disabled, Mode::Hold, Mode::Servo, Mode::Jog, Mode::QuickStop, Mode::Fault];

    /// The mode as an operator reads it.
    pub fn name(self) -> &'static str {
        match self {
            Mode::Disabled => "disabled",
            Mode::Hold => "hold",
            Mode::Servo => "servo",
            Mode::Jog => "jog",
            Mode::QuickStop => "quick stop",
            Mode::Fault => "fault",
        }
    }
}

/// Fault bits of [`RobotState::faults`].
pub mod faults {
    /// The newest features are older than the staleness limit.
    pub const STALE_FEATURES: u32 = 1 << 0;
    /// Features were lost (not enough points matched).
    pub const FEATURES_LOST: u32 = 1 << 1;
    /// The bus lost its working counter.
    pub const BUS: u32 = 1 << 2;
    /// A drive reported a fault.
    pub const DRIVE: u32 = 1 << 3;
    /// Near a singularity: motion slowed or stopped.
    pub const SINGULARITY: u32 = 1 << 4;
    /// A joint limit shaped the motion.
    pub const JOINT_LIMIT: u32 = 1 << 5;
    /// The cell's enable input (`control.enable_input`) is off: the drives may not be enabled.
    pub const ENABLE_INPUT_OFF: u32 = 1 << 6;

    /// Every bit with its name in plain words.
    pub const NAMED: [(u32, &str); 7] = [
        (STALE_FEATURES, "stale features"),
        (FEATURES_LOST, "features lost"),
        (BUS, "bus fault"),
        (DRIVE, "drive fault"),
        (SINGULARITY, "near a singularity"),
        (JOINT_LIMIT, "at a joint limit"),
        (ENABLE_INPUT_OFF, "enable input off"),
    ];

    /// The names of the bits set in `bits`.
    ///
    /// ```
    /// use shm_schemas::faults;
    /// assert_eq!(faults::names(faults::BUS | faults::DRIVE).collect::<Vec<_>>(), ["bus fault", "drive fault"]);
    /// ```
    pub fn names(bits: u32) -> impl Iterator<Item = &'static str> {
        NAMED.into_iter().filter(move |(b, _)| bits & b != 0).map(|(_, n)| n)
    }
}

/// A latency histogram over fixed buckets, counted since the process started: what the
/// metrics endpoint exposes as a Prometheus histogram without sampling the states.
#[derive(Clone, Copy, Debug, PartialEq, ZeroCopySend)]
#[repr(C)]
pub struct LatencyHistogram {
    /// Observations at or under each bound of [`LatencyHistogram::BOUNDS_NS`] and above the
    /// previous one; the last bucket holds those above every bound.
    pub counts: [u64; LatencyHistogram::BUCKETS],
    /// Sum of the observations, nanoseconds.
    pub sum_ns: u64,
}

impl LatencyHistogram {
    /// Buckets: one per bound and one above them.
    pub const BUCKETS: usize = 13;
    /// Upper bounds of the buckets, nanoseconds: 10 µs to 20 ms around a 1 ms cycle.
    pub const BOUNDS_NS: [u64; Self::BUCKETS - 1] = [
        10_000, 20_000, 50_000, 100_000, 200_000, 300_000, 500_000, 750_000, 1_000_000, 2_000_000, 5_000_000,
        20_000_000,
    ];
    /// No observations.
    pub const EMPTY: Self = Self { counts: [0; Self::BUCKETS], sum_ns: 0 };

    /// Counts one observation of `ns` nanoseconds (no allocation: the control cycle calls it).
    pub fn record(&mut self, ns: u64) {
        let bucket = Self::BOUNDS_NS.iter().position(|&b| ns <= b).unwrap_or(Self::BUCKETS - 1);
        self.counts[bucket] += 1;
        self.sum_ns = self.sum_ns.saturating_add(ns);
    }

    /// Observations in all.
    pub fn count(&self) -> u64 {
        self.counts.iter().sum()
    }
}

/// The state control publishes.
#[derive(Clone, Copy, Debug, PartialEq, ZeroCopySend)]
#[repr(C)]
pub struct RobotState {
    /// [`SCHEMA_VERSION`] of the writer.
    pub schema: u32,
    /// [`Mode`] as its integer value.
    pub mode: u32,
    /// Counter of published states.
    pub sequence: u64,
    /// When this state was taken, CLOCK_MONOTONIC nanoseconds.
    pub time_ns: u64,
    /// Joint positions, radians (DH joint space).
    pub joint_positions: [f64; JOINTS],
    /// Joint velocities, rad/s.
    pub joint_velocities: [f64; JOINTS],
    /// Feature error, pixels (infinity norm).
    pub servo_error_px: f64,
    /// Sequence of the frame whose features were used last.
    pub feature_frame_sequence: u64,
    /// Age of those features when used, nanoseconds.
    pub feature_age_ns: u64,
    /// [`faults`] bits.
    pub faults: u32,
    /// Which slave (1-based) the bus or drive fault is on, 0 for none.
    pub fault_slave: u32,
    /// Cycles that ended after the next should have begun.
    pub cycle_overruns: u64,
    /// Cycles whose working counter was wrong since the drives were first enabled.
    pub bus_lost_cycles: u64,
    /// 99th percentile of the cycle's wake-up latency, ns (updated every 1000 cycles).
    pub wakeup_latency_p99_ns: u64,
    /// 99th percentile of the bus round trip, ns (0 without a bus; every 1000 cycles).
    pub bus_roundtrip_p99_ns: u64,
    /// Cycles whose working counter was wrong in the bus's first second (its start-up).
    pub bus_startup_lost_cycles: u64,
    /// Each drive's CiA 402 state (`cia402::State` as its integer value; 0 without a bus).
    pub drive_states: [u16; JOINTS],
    /// Each drive's last error code (0x603F; 0 for none).
    pub drive_error_codes: [u16; JOINTS],
    /// The result of the last operator command control took.
    pub last_command: CommandResult,
    /// This cycle's wake-up latency, ns.
    pub wakeup_latency_ns: u64,
    /// Every cycle's wake-up latency since control started.
    pub wakeup_latency: LatencyHistogram,
    /// Every bus round trip since control started (empty without a bus).
    pub bus_roundtrip: LatencyHistogram,
    /// The goal's image points, px (the first `desired_count`), as the law holds them.
    pub desired_px: [[f32; 2]; MAX_DESIRED],
    /// Points in `desired_px`.
    pub desired_count: u32,
    /// Keeps `camera_velocity` aligned (always 0).
    pub reserved: u32,
    /// The camera twist the law asks for while servoing: vx vy vz (m/s), wx wy wz (rad/s), in
    /// the camera frame; zero otherwise.
    pub camera_velocity: [f64; 6],
}

impl RobotState {
    /// A disabled state at rest at `q` (schema filled in).
    pub const fn disabled(q: [f64; JOINTS]) -> Self {
        Self {
            schema: SCHEMA_VERSION,
            mode: Mode::Disabled as u32,
            sequence: 0,
            time_ns: 0,
            joint_positions: q,
            joint_velocities: [0.0; JOINTS],
            servo_error_px: 0.0,
            feature_frame_sequence: 0,
            feature_age_ns: 0,
            faults: 0,
            fault_slave: 0,
            cycle_overruns: 0,
            bus_lost_cycles: 0,
            wakeup_latency_p99_ns: 0,
            bus_roundtrip_p99_ns: 0,
            bus_startup_lost_cycles: 0,
            drive_states: [0; JOINTS],
            drive_error_codes: [0; JOINTS],
            last_command: CommandResult::NONE,
            wakeup_latency_ns: 0,
            wakeup_latency: LatencyHistogram::EMPTY,
            bus_roundtrip: LatencyHistogram::EMPTY,
            desired_px: [[0.0; 2]; MAX_DESIRED],
            desired_count: 0,
            reserved: 0,
            camera_velocity: [0.0; 6],
        }
    }

    /// The mode, if the field holds a known one.
    pub fn mode(&self) -> Result<Mode, SchemaError> {
        Mode::from_u32(self.mode)
    }
}

/// What an operator asks for.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
#[repr(u32)]
pub enum CommandKind {
    /// Enable the drives: Disabled -> Hold.
    Enable = 1,
    /// Ramp to zero, then disable the drives: -> Disabled.
    Disable = 2,
    /// Servo on the features: Hold -> Servo.
    Start = 3,
    /// Ramp to zero and hold: Servo or Jog -> Hold.
    Hold = 4,
    /// Quick stop: decelerate to zero within the limits, then disable: -> QuickStop -> Disabled.
    Stop = 5,
    /// Clear a fault: Fault -> Disabled (the drives are not enabled again).
    Reset = 6,
    /// The current features become the desired ones.
    Teach = 7,
    /// The desired features from the target's pose in the camera frame (`pose`).
    SetDesiredPose = 8,
    /// The desired features in pixels (`desired`, `desired_count`).
    SetDesiredFeatures = 9,
    /// A constant gain λ (`values[0]`).
    SetGain = 10,
    /// Jog at `values` (joint rad/s, or camera twist m/s and rad/s by `jog_frame`) for
    /// [`JOG_VALID_NS`]; a jog not renewed in time ramps to zero.
    Jog = 11,
}

impl CommandKind {
    /// Every kind, in the order of their values.
    pub const ALL: [CommandKind; 11] = [
        CommandKind::Enable,
        CommandKind::Disable,
        CommandKind::Start,
        CommandKind::Hold,
        CommandKind::Stop,
        CommandKind::Reset,
        CommandKind::Teach,
        CommandKind::SetDesiredPose,
        CommandKind::SetDesiredFeatures,
        CommandKind::SetGain,
        CommandKind::Jog,
    ];

    /// The kind of an integer field.
    pub fn from_u32(value: u32) -> Result<Self, SchemaError> {
        numbered(&Self::ALL, value).ok_or(SchemaError::BadValue { field: "command kind", value })
    }

    /// Whether the command carries values (a goal, a gain, a jog) besides its kind.
    pub fn takes_payload(self) -> bool {
        matches!(
            self,
            CommandKind::SetDesiredPose | CommandKind::SetDesiredFeatures | CommandKind::SetGain | CommandKind::Jog
        )
    }

    /// The command as `ravs cmd` names it.
    pub fn name(self) -> &'static str {
        match self {
            CommandKind::Enable => "enable",
            CommandKind::Disable => "disable",
            CommandKind::Start => "start",
            CommandKind::Hold => "hold",
            CommandKind::Stop => "stop",
            CommandKind::Reset => "reset",
            CommandKind::Teach => "teach",
            CommandKind::SetDesiredPose => "target",
            CommandKind::SetDesiredFeatures => "features",
            CommandKind::SetGain => "gain",
            CommandKind::Jog => "jog",
        }
    }
}

/// How long one jog command moves the arm, ns: the deadman's period.
pub const JOG_VALID_NS: u64 = 100_000_000;

/// The frame of a jog's velocities.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
#[repr(u32)]
pub enum JogFrame {
    /// Joint velocities, rad/s.
    Joint = 0,
    /// The camera's twist in its own frame: vx, vy, vz (m/s), wx, wy, wz (rad/s).
    Camera = 1,
}

impl JogFrame {
    /// The frame as a recording names it.
    pub fn name(self) -> &'static str {
        match self {
            JogFrame::Joint => "joint",
            JogFrame::Camera => "camera",
        }
    }
}

/// An operator command.
#[derive(Clone, Copy, Debug, PartialEq, ZeroCopySend)]
#[repr(C)]
pub struct OperatorCommand {
    /// [`SCHEMA_VERSION`] of the writer.
    pub schema: u32,
    /// [`CommandKind`] as its integer value.
    pub kind: u32,
    /// Identifies the command: its result carries the same number (unique per sender; see
    /// [`OperatorCommand::new`]).
    pub sequence: u64,
    /// Desired features in use, for `SetDesiredFeatures`.
    pub desired_count: u32,
    /// [`JogFrame`] of a jog, as its integer value.
    pub jog_frame: u32,
    /// Desired features, pixels (x, y).
    pub desired: [[f32; 2]; MAX_DESIRED],
    /// The target's pose in the camera frame for `SetDesiredPose`: translation (m), then the
    /// rotation as θu (rad).
    pub pose: [f64; 6],
    /// `SetGain`: λ in `values[0]`; `Jog`: the six velocities.
    pub values: [f64; 6],
}

impl OperatorCommand {
    /// A command of `kind` with no payload (schema filled in) and `sequence`.
    pub const fn new(kind: CommandKind, sequence: u64) -> Self {
        Self {
            schema: SCHEMA_VERSION,
            kind: kind as u32,
            sequence,
            desired_count: 0,
            jog_frame: JogFrame::Joint as u32,
            desired: [[0.0; 2]; MAX_DESIRED],
            pose: [0.0; 6],
            values: [0.0; 6],
        }
    }

    /// The kind, if the field holds a known one.
    pub fn kind(&self) -> Result<CommandKind, SchemaError> {
        CommandKind::from_u32(self.kind)
    }

    /// The jog frame, if the field holds a known one.
    pub fn jog_frame(&self) -> Result<JogFrame, SchemaError> {
        match self.jog_frame {
            0 => Ok(JogFrame::Joint),
            1 => Ok(JogFrame::Camera),
            value => Err(SchemaError::BadValue { field: "jog frame", value }),
        }
    }
}

/// Why control refused a command (0 in [`CommandResult::outcome`] is accepted).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
#[repr(u32)]
pub enum Refusal {
    /// The drives are not enabled (send enable first).
    NotEnabled = 1,
    /// A fault is active (reset first).
    FaultActive = 2,
    /// There are no fresh features (camera or vision not running, or the target not seen).
    NoFeatures = 3,
    /// A point of the target would be behind the camera.
    BehindCamera = 4,
    /// A point of the target would be outside the image.
    OutsideImage = 5,
    /// A jog beyond a joint's limits (its speed, or towards a limit it stands at).
    BeyondLimits = 6,
    /// A value is not a number (NaN or infinite).
    NotANumber = 7,
    /// A value is out of its range.
    OutOfRange = 8,
    /// Not in this mode (the reason says which one is needed).
    WrongMode = 9,
    /// The command is not one control knows, or not of this schema.
    Malformed = 10,
    /// The law has no such option (e.g. the hold law cannot be taught).
    Unsupported = 11,
    /// The cell's enable input is off (close the enable chain first).
    EnableInputOff = 12,
}

impl Refusal {
    /// The refusal of an integer field (None for 0, accepted, or an unknown value).
    pub fn from_u32(value: u32) -> Option<Self> {
        numbered(&Self::ALL, value)
    }

    /// Every refusal, in the order of their values (from 1).
    pub const ALL: [Refusal; 12] = [
        Refusal::NotEnabled,
        Refusal::FaultActive,
        Refusal::NoFeatures,
        Refusal::BehindCamera,
        Refusal::OutsideImage,
        Refusal::BeyondLimits,
        Refusal::NotANumber,
        Refusal::OutOfRange,
        Refusal::WrongMode,
        Refusal::Malformed,
        Refusal::Unsupported,
        Refusal::EnableInputOff,
    ];

    /// The refusal as a recording, the HMI and its API name it.
    pub fn name(self) -> &'static str {
        match self {
            Refusal::NotEnabled => "not enabled",
            Refusal::FaultActive => "fault active",
            Refusal::NoFeatures => "no features",
            Refusal::BehindCamera => "behind camera",
            Refusal::OutsideImage => "outside image",
            Refusal::BeyondLimits => "beyond limits",
            Refusal::NotANumber => "not a number",
            Refusal::OutOfRange => "out of range",
            Refusal::WrongMode => "wrong mode",
            Refusal::Malformed => "malformed",
            Refusal::Unsupported => "unsupported",
            Refusal::EnableInputOff => "enable input off",
        }
    }
}

/// Bytes of a result's reason text (UTF-8, zero padded).
pub const REASON_BYTES: usize = 112;

/// What control did with one operator command.
#[derive(Clone, Copy, Debug, PartialEq, ZeroCopySend)]
#[repr(C)]
pub struct CommandResult {
    /// [`SCHEMA_VERSION`] of the writer.
    pub schema: u32,
    /// [`CommandKind`] of the command, as its integer value (0: no command yet).
    pub kind: u32,
    /// The command's sequence.
    pub sequence: u64,
    /// 0 accepted, else a [`Refusal`] as its integer value.
    pub outcome: u32,
    /// Bytes of `reason` in use.
    pub reason_len: u32,
    /// Why it was refused (or what accepting it does), UTF-8.
    pub reason: [u8; REASON_BYTES],
}

impl CommandResult {
    /// No command taken yet.
    pub const NONE: Self =
        Self { schema: SCHEMA_VERSION, kind: 0, sequence: 0, outcome: 0, reason_len: 0, reason: [0; REASON_BYTES] };

    /// The result `outcome` of command `kind` number `sequence`, with `reason` written in place
    /// (nothing allocated: control writes it on its cycle), cut at a character boundary to fit.
    pub fn new(kind: u32, sequence: u64, outcome: Option<Refusal>, reason: std::fmt::Arguments<'_>) -> Self {
        /// Writes into the reason bytes, dropping what does not fit.
        struct Fill<'a>(&'a mut [u8; REASON_BYTES], usize);
        impl std::fmt::Write for Fill<'_> {
            fn write_str(&mut self, s: &str) -> std::fmt::Result {
                let room = REASON_BYTES - self.1;
                let mut n = s.len().min(room);
                while !s.is_char_boundary(n) {
                    n -= 1;
                }
                self.0[self.1..self.1 + n].copy_from_slice(&s.as_bytes()[..n]);
                self.1 += n;
                Ok(())
            }
        }
        let mut r = Self { kind, sequence, outcome: outcome.map_or(0, |o| o as u32), ..Self::NONE };
        let mut fill = Fill(&mut r.reason, 0);
        let _ = std::fmt::Write::write_fmt(&mut fill, reason);
        r.reason_len = fill.1 as u32;
        r
    }

    /// The command's kind, if the field holds a known one.
    pub fn kind(&self) -> Result<CommandKind, SchemaError> {
        CommandKind::from_u32(self.kind)
    }

    /// Why it was refused (None when accepted or unknown).
    pub fn refusal(&self) -> Option<Refusal> {
        Refusal::from_u32(self.outcome)
    }

    /// Whether the command was accepted.
    pub fn accepted(&self) -> bool {
        self.outcome == 0
    }

    /// The reason text (empty when it is not valid UTF-8).
    pub fn reason(&self) -> &str {
        let n = (self.reason_len as usize).min(REASON_BYTES);
        std::str::from_utf8(&self.reason[..n]).unwrap_or("")
    }
}

/// One command control took, whole, with what it did with it: control's log of commands
/// (`<commands>.log`), which a recorder reads. Control publishes it, so it stays readable
/// after the sender exited.
#[derive(Clone, Copy, Debug, PartialEq, ZeroCopySend)]
#[repr(C)]
pub struct CommandRecord {
    /// When control answered the command (its cycle's clock), ns: the cycle that took it, or
    /// for a command the law answers, the cycle that passed the law's answer on.
    pub answered_ns: u64,
    /// The command as the operator sent it.
    pub command: OperatorCommand,
    /// Control's answer.
    pub result: CommandResult,
}
