//! The shared-memory layouts of ravs: frames, feature sets, robot state and operator commands.
//!
//! Every type is `#[repr(C)]` and [`ZeroCopySend`]: no pointers, no `Drop`, fixed capacity, so
//! a sample in shared memory is readable by any process (and any language) built against the
//! same [`SCHEMA_VERSION`]. Fields another process fills in are never trusted: formats and
//! kinds are plain integers read through checked accessors, and every header carries the
//! schema version, which each process checks when it connects.

use iceoryx2::prelude::*;
use thiserror::Error;

/// Version of these layouts; bump on any change of a type below.
pub const SCHEMA_VERSION: u32 = 4;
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
    Version { ours: u32, theirs: u32 },
    /// A field holds a value outside its set.
    #[error("{field} = {value} is not a valid value")]
    BadValue { field: &'static str, value: u32 },
    /// A frame header disagrees with its payload.
    #[error("frame {sequence}: {what}")]
    Frame { sequence: u64, what: String },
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
}

/// What control is doing.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
#[repr(u32)]
pub enum Mode {
    /// Holding position (waiting, or after a stop).
    Hold = 1,
    /// Servoing on the features.
    Servo = 2,
    /// Decelerating to zero after a fault.
    QuickStop = 3,
    /// Stopped on a fault, waiting for a reset.
    Fault = 4,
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
    /// Cycles whose working counter was wrong before the drives were first all enabled.
    pub bus_startup_lost_cycles: u64,
}

impl RobotState {
    /// A holding state at rest at `q` (schema filled in).
    pub const fn holding(q: [f64; JOINTS]) -> Self {
        Self {
            schema: SCHEMA_VERSION,
            mode: Mode::Hold as u32,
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
        }
    }

    /// The mode, if the field holds a known one.
    pub fn mode(&self) -> Result<Mode, SchemaError> {
        match self.mode {
            1 => Ok(Mode::Hold),
            2 => Ok(Mode::Servo),
            3 => Ok(Mode::QuickStop),
            4 => Ok(Mode::Fault),
            value => Err(SchemaError::BadValue { field: "robot mode", value }),
        }
    }
}

/// What an operator asks for.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
#[repr(u32)]
pub enum CommandKind {
    /// Start servoing.
    Start = 1,
    /// Ramp to zero and hold.
    Stop = 2,
    /// Hold where you are.
    Hold = 3,
    /// Replace the desired features.
    SetDesiredFeatures = 4,
    /// Replace the desired camera pose relative to the target.
    SetDesiredPose = 5,
    /// Clear a fault and re-enable.
    Reset = 6,
}

/// An operator command.
#[derive(Clone, Copy, Debug, PartialEq, ZeroCopySend)]
#[repr(C)]
pub struct OperatorCommand {
    /// [`SCHEMA_VERSION`] of the writer.
    pub schema: u32,
    /// [`CommandKind`] as its integer value.
    pub kind: u32,
    /// Counter of commands from this operator.
    pub sequence: u64,
    /// Desired features in use, for `SetDesiredFeatures`.
    pub desired_count: u32,
    /// Padding kept zero, so the layout has no implicit holes.
    pub reserved: u32,
    /// Desired features, pixels (x, y).
    pub desired: [[f32; 2]; MAX_DESIRED],
    /// Desired camera pose for `SetDesiredPose`: translation (m) then unit quaternion (x, y, z, w).
    pub desired_pose: [f64; 7],
}

impl OperatorCommand {
    /// A command of `kind` with no payload (schema filled in, sequence 0).
    pub const fn new(kind: CommandKind) -> Self {
        Self {
            schema: SCHEMA_VERSION,
            kind: kind as u32,
            sequence: 0,
            desired_count: 0,
            reserved: 0,
            desired: [[0.0; 2]; MAX_DESIRED],
            desired_pose: [0.0; 7],
        }
    }

    /// The kind, if the field holds a known one.
    pub fn kind(&self) -> Result<CommandKind, SchemaError> {
        match self.kind {
            1 => Ok(CommandKind::Start),
            2 => Ok(CommandKind::Stop),
            3 => Ok(CommandKind::Hold),
            4 => Ok(CommandKind::SetDesiredFeatures),
            5 => Ok(CommandKind::SetDesiredPose),
            6 => Ok(CommandKind::Reset),
            value => Err(SchemaError::BadValue { field: "command kind", value }),
        }
    }
}
