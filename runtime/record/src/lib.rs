//! A run of the cell in an MCAP file (the `mcap` crate; zstd chunks or none), readable in
//! Foxglove: camera frames as `foxglove.RawImage`, feature sets, robot states and the commands
//! control took as JSON messages with their JSON schemas, each stamped with its capture or
//! publication time. [`Recording`] reads one back, so that `camera.source = "replay"` can feed
//! its frames to vision again.
#![deny(missing_docs)]

pub mod capture;

use base64::Engine;
use serde_json::{Value, json};
use shm_schemas::{CommandRecord, FeatureSet, FrameHeader, JogFrame, PixelFormat, Refusal, RobotState};
use std::collections::BTreeMap;
use std::io::{BufWriter, Write};
use std::path::{Path, PathBuf};

/// The recording's topics.
pub mod topic {
    /// Camera frames (`foxglove.RawImage`).
    pub const FRAMES: &str = "/camera/image";
    /// Vision's feature sets.
    pub const FEATURES: &str = "/vision/features";
    /// Control's robot state.
    pub const STATE: &str = "/control/state";
    /// The commands control took, each with its outcome.
    pub const COMMANDS: &str = "/control/commands";
}

/// Why a recording could not be written or read.
#[derive(Debug, thiserror::Error)]
pub enum RecordError {
    /// The file could not be created, written or read.
    #[error("{file}: {message}")]
    Io {
        /// The file.
        file: PathBuf,
        /// What went wrong.
        message: String,
    },
    /// A message in the file is not what its topic holds.
    #[error("{file}: message {index} on {topic}: {what}")]
    Message {
        /// The file.
        file: PathBuf,
        /// Its position among the topic's messages.
        index: usize,
        /// The topic.
        topic: String,
        /// What was wrong.
        what: String,
    },
}

/// The JSON schema of `foxglove.RawImage` (the fields Foxglove reads).
const RAW_IMAGE_SCHEMA: &str = r#"{"title":"foxglove.RawImage","type":"object","properties":{
"timestamp":{"type":"object","properties":{"sec":{"type":"integer"},"nsec":{"type":"integer"}}},
"frame_id":{"type":"string"},"width":{"type":"integer"},"height":{"type":"integer"},
"encoding":{"type":"string"},"step":{"type":"integer"},
"data":{"type":"string","contentEncoding":"base64"}}}"#;

/// A schema for one of ravs's own messages: an object whose fields are documented in
/// `shm-schemas` (the recording is for reading back and for Foxglove's raw message view).
fn ravs_schema(title: &str) -> String {
    json!({ "title": title, "type": "object", "description": "see shm-schemas in the ravs repository" }).to_string()
}

/// Nanoseconds as Foxglove's `{sec, nsec}`.
fn stamp(ns: u64) -> Value {
    json!({ "sec": ns / 1_000_000_000, "nsec": ns % 1_000_000_000 })
}

/// How the recording's chunks are stored.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub enum Compression {
    /// As they are: the least CPU, the largest file.
    None,
    /// Zstandard at its fastest level (Foxglove's default codec); camera frames shrink several
    /// times.
    #[default]
    Zstd,
}

impl Compression {
    /// Every choice, as `ravs record --compression` names them.
    pub const NAMES: [&str; 2] = ["zstd", "none"];

    /// The choice named `name` (one of [`Compression::NAMES`]).
    pub fn from_name(name: &str) -> Option<Self> {
        match name {
            "zstd" => Some(Self::Zstd),
            "none" => Some(Self::None),
            _ => None,
        }
    }
}

/// A recording being written.
pub struct Recorder {
    writer: mcap::Writer<BufWriter<std::fs::File>>,
    file: PathBuf,
    channels: [u16; 4],
    counts: [u64; 4],
}

/// How many messages of each topic a recording holds.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct Counts {
    /// Frames.
    pub frames: u64,
    /// Feature sets.
    pub features: u64,
    /// Robot states.
    pub states: u64,
    /// Operator commands.
    pub commands: u64,
}

impl Recorder {
    /// Creates `file` (replacing one that exists), its chunks stored as `compression` says.
    pub fn create(file: &Path, compression: Compression) -> Result<Self, RecordError> {
        let io = |e: &dyn std::fmt::Display| RecordError::Io { file: file.into(), message: e.to_string() };
        let out = std::fs::File::create(file).map_err(|e| io(&e))?;
        let codec = match compression {
            Compression::None => None,
            Compression::Zstd => Some(mcap::Compression::Zstd),
        };
        // Level 1 and no compression threads: the recorder shares the cell's cores with vision.
        let mut writer = mcap::WriteOptions::new()
            .compression(codec)
            .compression_level(1)
            .compression_threads(0)
            .create(BufWriter::new(out))
            .map_err(|e| io(&e))?;
        let mut channel = |topic: &str, schema: &str, data: &str| -> Result<u16, RecordError> {
            let id = writer.add_schema(schema, "jsonschema", data.as_bytes()).map_err(|e| io(&e))?;
            writer.add_channel(id, topic, "json", &BTreeMap::new()).map_err(|e| io(&e))
        };
        let channels = [
            channel(topic::FRAMES, "foxglove.RawImage", RAW_IMAGE_SCHEMA)?,
            channel(topic::FEATURES, "ravs.FeatureSet", &ravs_schema("ravs.FeatureSet"))?,
            channel(topic::STATE, "ravs.RobotState", &ravs_schema("ravs.RobotState"))?,
            channel(topic::COMMANDS, "ravs.CommandRecord", &ravs_schema("ravs.CommandRecord"))?,
        ];
        Ok(Self { writer, file: file.into(), channels, counts: [0; 4] })
    }

    fn write(&mut self, which: usize, time_ns: u64, message: &Value) -> Result<(), RecordError> {
        let header = mcap::records::MessageHeader {
            channel_id: self.channels[which],
            sequence: self.counts[which] as u32,
            log_time: time_ns,
            publish_time: time_ns,
        };
        self.counts[which] += 1;
        let bytes = serde_json::to_vec(message).expect("JSON of plain values");
        self.writer
            .write_to_known_channel(&header, &bytes)
            .map_err(|e| RecordError::Io { file: self.file.clone(), message: e.to_string() })
    }

    /// A camera frame, stamped with its capture time.
    pub fn frame(&mut self, h: &FrameHeader, pixels: &[u8]) -> Result<(), RecordError> {
        let encoding = if h.format == PixelFormat::Rgb8 as u32 { "rgb8" } else { "mono8" };
        let message = json!({
            "timestamp": stamp(h.capture_ns),
            "frame_id": "camera",
            "width": h.width,
            "height": h.height,
            "encoding": encoding,
            "step": h.stride,
            "data": base64::engine::general_purpose::STANDARD.encode(pixels),
            "sequence": h.sequence,
        });
        self.write(0, h.capture_ns, &message)
    }

    /// A feature set, stamped with its publication time.
    pub fn features(&mut self, f: &FeatureSet) -> Result<(), RecordError> {
        self.write(1, f.times.published_ns, &features_json(f))
    }

    /// A robot state, stamped with its time.
    pub fn state(&mut self, s: &RobotState) -> Result<(), RecordError> {
        let message = json!({
            "timestamp": stamp(s.time_ns),
            "sequence": s.sequence,
            "mode": s.mode().map_or("unknown", |m| m.name()),
            "faults": shm_schemas::faults::names(s.faults).collect::<Vec<_>>(),
            "joint_positions_rad": s.joint_positions,
            "joint_velocities_rad_s": s.joint_velocities,
            "feature_error_px": s.servo_error_px,
            "camera_velocity": s.camera_velocity,
            "drive_states": s.drive_states,
        });
        self.write(2, s.time_ns, &message)
    }

    /// A command control took, whole with its outcome, stamped with when control answered it.
    pub fn command(&mut self, r: &CommandRecord) -> Result<(), RecordError> {
        let (c, result) = (&r.command, &r.result);
        let desired = &c.desired[..(c.desired_count as usize).min(c.desired.len())];
        let message = json!({
            "timestamp": stamp(r.answered_ns),
            "command": c.kind().map_or("?", |k| k.name()),
            "sequence": c.sequence,
            "accepted": result.accepted(),
            "refusal": result.refusal().map(Refusal::name),
            "reason": result.reason(),
            "pose": c.pose,
            "values": c.values,
            "desired_px": desired,
            "jog_frame": c.jog_frame().map_or("?", JogFrame::name),
        });
        self.write(3, r.answered_ns, &message)
    }

    /// Messages written so far.
    pub fn counts(&self) -> Counts {
        let c = self.counts;
        Counts { frames: c[0], features: c[1], states: c[2], commands: c[3] }
    }

    /// Writes the summary and closes the file.
    pub fn finish(mut self) -> Result<Counts, RecordError> {
        let counts = self.counts();
        let io = |e: &dyn std::fmt::Display| RecordError::Io { file: self.file.clone(), message: e.to_string() };
        self.writer.finish().map_err(|e| io(&e))?;
        let mut out = self.writer.into_inner();
        out.flush().map_err(|e| io(&e))?;
        Ok(counts)
    }
}

/// A feature set as the recording holds it.
pub fn features_json(f: &FeatureSet) -> Value {
    json!({
        "timestamp": stamp(f.times.published_ns),
        "frame_sequence": f.frame_sequence,
        "capture_ns": f.times.capture_ns,
        "thresholds": [f.threshold_low, f.threshold_high],
        "chains": f.chain_count,
        "closed_chains": f.closed_chain_count,
        "edge_pixels": f.edge_pixel_count,
        "corners": f.corners().iter().map(|c| [c.x, c.y, c.response]).collect::<Vec<_>>(),
        "edge_points": f.edge_points().iter().map(|p| [p.x, p.y]).collect::<Vec<_>>(),
    })
}

/// One recorded frame.
#[derive(Clone, Debug, PartialEq)]
pub struct RecordedFrame {
    /// Width, pixels.
    pub width: usize,
    /// Height, pixels.
    pub height: usize,
    /// Its pixel format.
    pub format: PixelFormat,
    /// When it was captured, ns (the recording's clock).
    pub capture_ns: u64,
    /// The camera's sequence number.
    pub sequence: u64,
    /// Its pixels, rows packed.
    pub pixels: Vec<u8>,
}

/// A recording read back: its frames in order and the JSON of its other messages.
#[derive(Debug, Default)]
pub struct Recording {
    /// The frames.
    pub frames: Vec<RecordedFrame>,
    /// The feature sets, as [`features_json`] wrote them.
    pub features: Vec<Value>,
    /// Robot states.
    pub states: usize,
    /// Operator commands.
    pub commands: Vec<Value>,
}

impl Recording {
    /// Reads `file` (all of it: replays of a desk-sized problem fit in memory).
    pub fn open(file: &Path) -> Result<Self, RecordError> {
        let io = |e: &dyn std::fmt::Display| RecordError::Io { file: file.into(), message: e.to_string() };
        let bytes = std::fs::read(file).map_err(|e| io(&e))?;
        let mut r = Recording::default();
        for m in mcap::MessageStream::new(&bytes).map_err(|e| io(&e))? {
            let m = m.map_err(|e| io(&format!("not a readable MCAP file: {e}")))?;
            let topic = m.channel.topic.as_str();
            let index = match topic {
                topic::FRAMES => r.frames.len(),
                topic::FEATURES => r.features.len(),
                topic::COMMANDS => r.commands.len(),
                _ => 0,
            };
            let bad = |what: String| RecordError::Message { file: file.into(), index, topic: topic.into(), what };
            let value = || serde_json::from_slice::<Value>(&m.data).map_err(|e| bad(format!("not JSON: {e}")));
            match topic {
                topic::FRAMES => r.frames.push(frame(&value()?).map_err(bad)?),
                topic::FEATURES => r.features.push(value()?),
                topic::STATE => r.states += 1,
                topic::COMMANDS => r.commands.push(value()?),
                _ => {}
            }
        }
        Ok(r)
    }
}

/// A frame from its `foxglove.RawImage` JSON.
fn frame(v: &Value) -> Result<RecordedFrame, String> {
    let int = |k: &str| v[k].as_u64().ok_or_else(|| format!("{k} is not a whole number"));
    let (width, height, step) = (int("width")? as usize, int("height")? as usize, int("step")? as usize);
    let format = match v["encoding"].as_str() {
        Some("mono8") => PixelFormat::Grey8,
        Some("rgb8") => PixelFormat::Rgb8,
        other => return Err(format!("encoding {other:?}: expected mono8 or rgb8")),
    };
    let data = v["data"].as_str().ok_or("data is not a string")?;
    let pixels =
        base64::engine::general_purpose::STANDARD.decode(data).map_err(|e| format!("data is not base64: {e}"))?;
    let row = width * format.bytes_per_pixel();
    if step != row || pixels.len() != row * height {
        return Err(format!("{} bytes with step {step} for {width}x{height} {format:?}", pixels.len()));
    }
    let t = &v["timestamp"];
    let capture_ns = t["sec"].as_u64().unwrap_or(0) * 1_000_000_000 + t["nsec"].as_u64().unwrap_or(0);
    Ok(RecordedFrame { width, height, format, capture_ns, sequence: v["sequence"].as_u64().unwrap_or(0), pixels })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn frames_features_and_commands_come_back_as_written_and_a_broken_file_is_refused() {
        let dir = std::env::temp_dir().join(format!("ravs-record-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        for compression in [Compression::None, Compression::Zstd] {
            let file = dir.join(format!("run-{compression:?}.mcap"));
            let mut r = Recorder::create(&file, compression).unwrap();
            let (w, h) = (8u32, 4u32);
            let pixels: Vec<u8> = (0..w * h).map(|i| (i * 7) as u8).collect();
            let header = FrameHeader {
                format: PixelFormat::Grey8 as u32,
                sequence: 41,
                capture_ns: 1_500_000_000,
                width: w,
                height: h,
                stride: w,
                ..FrameHeader::default()
            };
            r.frame(&header, &pixels).unwrap();
            let mut f = FeatureSet::empty();
            f.frame_sequence = 41;
            f.edge_pixel_count = 12;
            r.features(&f).unwrap();
            let mut target = shm_schemas::OperatorCommand::new(shm_schemas::CommandKind::SetDesiredPose, 9);
            target.pose = [0.0, 0.0, -0.2, 0.0, 0.0, 0.0];
            let refused = shm_schemas::CommandResult::new(
                target.kind,
                9,
                Some(shm_schemas::Refusal::BehindCamera),
                format_args!("point 1 behind the camera"),
            );
            r.command(&CommandRecord { answered_ns: 2_000_000_000, command: target, result: refused }).unwrap();
            assert_eq!(r.finish().unwrap(), Counts { frames: 1, features: 1, states: 0, commands: 1 });
            let back = Recording::open(&file).unwrap();
            assert_eq!(back.frames.len(), 1);
            let got = &back.frames[0];
            assert_eq!((got.width, got.height, got.sequence, got.capture_ns), (8, 4, 41, 1_500_000_000));
            assert_eq!(got.pixels, pixels);
            assert_eq!(back.features[0]["edge_pixels"], 12);
            // The command whole, with control's answer.
            let c = &back.commands[0];
            assert_eq!((&c["command"], &c["sequence"], &c["accepted"]), (&"target".into(), &9.into(), &false.into()));
            assert_eq!((&c["refusal"], &c["reason"]), (&"behind camera".into(), &"point 1 behind the camera".into()));
            assert_eq!(c["pose"][2], -0.2);
            assert_eq!((&c["timestamp"]["sec"], &c["desired_px"]), (&2.into(), &serde_json::json!([])));
            // Cut short: a precise error, not a crash.
            let bytes = std::fs::read(&file).unwrap();
            std::fs::write(&file, &bytes[..bytes.len() / 2]).unwrap();
            let e = Recording::open(&file).unwrap_err().to_string();
            assert!(e.contains(".mcap: "), "{e}");
        }
        std::fs::remove_dir_all(&dir).unwrap();
    }
}
