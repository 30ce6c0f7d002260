//! The camera as a replay of an MCAP recording (`camera.source = "replay"`): its frames, in
//! order, at the recorded pace or each once vision published the features of the one before.

use crate::error::CellError;
use ipc::clock::now_ns;
use ipc::services::{LatestSubscriber, newest};
use ipc::{FramePublisher, Services};
use record::{RecordedFrame, Recording};
use rt_config::{ReplayConfig, ReplayPace};
use shm_schemas::{FeatureSet, PixelFormat};
use std::time::Duration;

/// How long a `vision` pace waits for vision before it sends the next frame anyway.
const VISION_WAIT: Duration = Duration::from_secs(2);

/// A recording being played.
pub struct Replay {
    frames: Vec<RecordedFrame>,
    next: usize,
    pace: ReplayPace,
    repeat: bool,
    features: LatestSubscriber<FeatureSet>,
    /// The sequence of the frame sent last, and when.
    sent: Option<(u64, u64)>,
    /// The recording's capture time of the first frame of this pass, and when it was sent.
    origin: (u64, u64),
    finished: bool,
}

impl Replay {
    /// Reads the recording and checks its frames fit the camera's service.
    pub fn open(
        c: &ReplayConfig,
        services: &Services,
        size: (usize, usize),
        format: PixelFormat,
    ) -> Result<Self, CellError> {
        let image = |message: String| CellError::Image { file: c.file.display().to_string(), message };
        let r = Recording::open(&c.file)?;
        if r.frames.is_empty() {
            return Err(image("holds no frames (recorded with --frames none?)".into()));
        }
        for (i, f) in r.frames.iter().enumerate() {
            if f.format != format || f.width > size.0 || f.height > size.1 {
                return Err(image(format!(
                    "frame {i} is {}x{} {:?}: the camera is configured for {:?} up to {}x{}",
                    f.width, f.height, f.format, format, size.0, size.1
                )));
            }
        }
        tracing::info!(file = %c.file.display(), frames = r.frames.len(), pace = ?c.pace, "replaying");
        Ok(Self {
            frames: r.frames,
            next: 0,
            pace: c.pace,
            repeat: c.repeat,
            features: services.feature_subscriber()?,
            sent: None,
            origin: (0, 0),
            finished: false,
        })
    }

    /// Sends the next frame when its time comes (waiting at most 100 ms, so the caller can
    /// look at its shutdown flag); returns whether it sent one.
    pub fn step(&mut self, publisher: &mut FramePublisher) -> Result<bool, CellError> {
        if self.next == self.frames.len() {
            if !self.repeat {
                if !self.finished {
                    self.finished = true;
                    tracing::info!(frames = self.frames.len(), "replay finished: no more frames");
                }
                std::thread::sleep(Duration::from_millis(100));
                return Ok(false);
            }
            self.next = 0;
        }
        let f = &self.frames[self.next];
        if self.next == 0 {
            self.origin = (f.capture_ns, now_ns());
        }
        if !self.due(f.capture_ns)? {
            return Ok(false);
        }
        let f = &self.frames[self.next];
        let sequence =
            publisher.publish(f.width, f.height, f.format, 0, now_ns(), |px| px.copy_from_slice(&f.pixels))?;
        self.sent = Some((sequence, now_ns()));
        self.next += 1;
        Ok(true)
    }

    /// Whether the frame captured at `capture_ns` is to be sent now; waits up to 100 ms for it.
    fn due(&mut self, capture_ns: u64) -> Result<bool, CellError> {
        let wait_until = now_ns() + 100_000_000;
        match self.pace {
            ReplayPace::Recorded => {
                let at = self.origin.1 + capture_ns.saturating_sub(self.origin.0);
                realtime::sleep_until(at.min(wait_until));
                Ok(now_ns() >= at)
            }
            ReplayPace::Vision => {
                let Some((sequence, sent_ns)) = self.sent else { return Ok(true) };
                let mut skipped = 0;
                loop {
                    if let Some(f) = newest(&self.features, &mut skipped)?
                        && f.frame_sequence >= sequence
                    {
                        return Ok(true);
                    }
                    let now = now_ns();
                    if now.saturating_sub(sent_ns) > VISION_WAIT.as_nanos() as u64 {
                        tracing::warn!(
                            sequence,
                            "replay: no features from vision for frame {sequence} within {VISION_WAIT:?}: sending the next"
                        );
                        return Ok(true);
                    }
                    if now >= wait_until {
                        return Ok(false);
                    }
                    std::thread::sleep(Duration::from_micros(200));
                }
            }
        }
    }
}
