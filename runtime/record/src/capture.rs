//! `ravs record`: the running cell's frames, feature sets, states and the commands control
//! took into a [`Recorder`], as one more participant in its shared memory.

use crate::{Compression, Counts, RecordError, Recorder};
use std::path::Path;
use std::time::{Duration, Instant};

/// Which frames to keep.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Frames {
    /// Every frame the recorder sees.
    Every,
    /// Every n-th frame by the camera's sequence.
    Nth(u64),
    /// None (features, states and commands only).
    None,
}

/// Robot states kept: one in this many (control publishes 1000 a second).
pub const STATE_EVERY: u64 = 10;

/// What a capture did.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct Summary {
    /// Messages written.
    pub counts: Counts,
    /// Frames the camera sent between two the recorder took (it was busy writing).
    pub frames_missed: u64,
}

/// Records the cell `cell` into `out` (chunks stored as `compression` says) until `seconds`
/// passed or `stop` says so.
pub fn capture(
    cell: &rt_config::CellConfig,
    out: &Path,
    compression: Compression,
    frames: Frames,
    seconds: Option<f64>,
    stop: &dyn Fn() -> bool,
) -> Result<Summary, CaptureError> {
    let services = ipc::Services::open("record", cell)?;
    let frame_sub = services.frame_subscriber()?;
    let features = services.feature_subscriber()?;
    let states = services.state_subscriber()?;
    // Control's log, not the command queue: control publishes it, so a command is there to
    // read after its sender exited (`ravs cmd` exits with its sample).
    let commands = services.command_log_subscriber()?;
    let mut rec = Recorder::create(out, compression)?;
    let started = Instant::now();
    let (mut last_frame, mut last_set, mut last_state) = (None::<u64>, None, None::<u64>);
    let mut missed = 0;
    let mut skipped = 0;
    let iox = |what: &str, e: &dyn std::fmt::Debug| ipc::IpcError::iceoryx(what, e);
    // Every command control took since the last look, each one kept.
    let drain = |rec: &mut Recorder| -> Result<(), CaptureError> {
        while let Some(c) = commands.receive().map_err(|e| iox("command log receive", &e))? {
            rec.command(c.payload())?;
        }
        Ok(())
    };
    while !stop() && seconds.is_none_or(|s| started.elapsed().as_secs_f64() < s) {
        while let Some(sample) = frame_sub.receive().map_err(|e| iox("frame receive", &e))? {
            let h = *sample.user_header();
            if let Some(l) = last_frame {
                missed += h.sequence.saturating_sub(l + 1);
            }
            last_frame = Some(h.sequence);
            let keep = match frames {
                Frames::Every => true,
                Frames::Nth(n) => h.sequence.is_multiple_of(n),
                Frames::None => false,
            };
            if keep && h.validate(sample.payload().len()).is_ok() {
                rec.frame(&h, sample.payload())?;
            }
        }
        if let Some(f) = ipc::services::newest(&features, &mut skipped)?
            && last_set != Some((f.frame_sequence, f.frames_processed))
        {
            last_set = Some((f.frame_sequence, f.frames_processed));
            rec.features(&f)?;
        }
        if let Some(s) = ipc::services::newest(&states, &mut skipped)?
            && last_state.is_none_or(|l| s.sequence >= l + STATE_EVERY || s.sequence < l)
        {
            last_state = Some(s.sequence);
            rec.state(&s)?;
        }
        drain(&mut rec)?;
        std::thread::sleep(Duration::from_millis(1));
    }
    // A command taken just before the stop is in the log still: each one counts.
    drain(&mut rec)?;
    Ok(Summary { counts: rec.finish()?, frames_missed: missed })
}

/// Why a capture failed.
#[derive(Debug, thiserror::Error)]
pub enum CaptureError {
    /// Shared memory.
    #[error(transparent)]
    Ipc(#[from] ipc::IpcError),
    /// The file.
    #[error(transparent)]
    Record(#[from] RecordError),
}
