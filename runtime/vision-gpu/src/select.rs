//! Which device runs a frame: the GPU when asked for and able, the CPU path otherwise.

use crate::context::{AdapterKind, Gpu};
use crate::detector::GpuDetector;
use crate::error::GpuError;
use vision::{DetectorParams, EdgeDetector, Features, Frame, VisionError};

/// The device the user asked for.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Default)]
pub enum DeviceChoice {
    /// A discrete or integrated GPU when there is one, else the CPU (one log line says why).
    #[default]
    Auto,
    /// Any GPU adapter, software ones included; failing to open one is an error.
    Gpu,
    /// The CPU path.
    Cpu,
}

impl DeviceChoice {
    /// Every choice with its name, as users spell it.
    pub const ALL: [(DeviceChoice, &'static str); 3] =
        [(DeviceChoice::Auto, "auto"), (DeviceChoice::Gpu, "gpu"), (DeviceChoice::Cpu, "cpu")];

    /// The choice called `name`.
    pub fn from_name(name: &str) -> Option<Self> {
        Self::ALL.iter().find(|(_, n)| *n == name).map(|(c, _)| *c)
    }
}

/// A detector on the chosen device, with the CPU path always ready to take a frame over.
pub struct Detector {
    cpu: EdgeDetector,
    gpu: Option<GpuDetector>,
    gpu_frames: u64,
    cpu_frames: u64,
    fallbacks: u64,
    last_error: Option<String>,
}

impl Detector {
    /// A detector for `params` on `choice`; the CPU path uses `threads` workers (0: one per
    /// core). `Gpu` fails when no adapter opens; `Auto` then runs on the CPU.
    pub fn new(params: DetectorParams, threads: usize, choice: DeviceChoice) -> Result<Self, GpuError> {
        let cpu = EdgeDetector::new(params, threads)?;
        let gpu = match choice {
            DeviceChoice::Cpu => None,
            DeviceChoice::Gpu => Some(GpuDetector::new(Gpu::open(AdapterKind::Any)?, params)?),
            DeviceChoice::Auto => match Gpu::open(AdapterKind::Hardware).and_then(|g| GpuDetector::new(g, params)) {
                Ok(g) => Some(g),
                Err(e) => {
                    tracing::info!("vision runs on the CPU: {e}");
                    None
                }
            },
        };
        Ok(Self { cpu, gpu, gpu_frames: 0, cpu_frames: 0, fallbacks: 0, last_error: None })
    }

    /// Where frames run now: the adapter, or "cpu".
    pub fn device(&self) -> String {
        match &self.gpu {
            Some(g) => format!("gpu: {}", g.gpu().describe()),
            None => "cpu".into(),
        }
    }

    /// Worker threads of the CPU path.
    pub fn threads(&self) -> usize {
        self.cpu.threads()
    }

    /// Whether frames go to the GPU first.
    pub fn on_gpu(&self) -> bool {
        self.gpu.is_some()
    }

    /// The GPU detector, when there is one.
    pub fn gpu(&self) -> Option<&GpuDetector> {
        self.gpu.as_ref()
    }

    /// Frames the GPU ran, frames the CPU ran, and frames the GPU failed (then run on the CPU).
    pub fn counts(&self) -> (u64, u64, u64) {
        (self.gpu_frames, self.cpu_frames, self.fallbacks)
    }

    /// Why the GPU last failed a frame.
    pub fn last_error(&self) -> Option<&str> {
        self.last_error.as_deref()
    }

    /// Sizes the buffers of both paths for `width` x `height` frames.
    pub fn prepare(&mut self, width: usize, height: usize) {
        self.cpu.prepare(width, height);
        if let Some(g) = &mut self.gpu
            && let Err(e) = g.prepare(width, height, width * height * 3)
        {
            tracing::warn!("GPU cannot take {width}x{height} frames, vision runs on the CPU: {e}");
            self.gpu = None;
        }
    }

    /// Runs one frame: on the GPU if there is one and it succeeds, else on the CPU. A GPU
    /// failure is logged (once per distinct reason) and counted; a lost device is given up for
    /// good, anything else only for this frame.
    pub fn detect(&mut self, frame: Frame<'_>) -> Result<Features<'_>, VisionError> {
        if let Some(g) = &mut self.gpu {
            // On the CPU path's workers: the host's part (the chains) runs in parallel there.
            match self.cpu.install(|| g.run(frame)) {
                Ok(()) => {
                    self.gpu_frames += 1;
                    return Ok(self.gpu.as_ref().expect("just ran").features());
                }
                Err(GpuError::Vision(e)) => return Err(e),
                Err(e) => {
                    self.fallbacks += 1;
                    let text = e.to_string();
                    if self.last_error.as_deref() != Some(text.as_str()) {
                        tracing::warn!(fallbacks = self.fallbacks, "GPU frame failed, the CPU path takes it: {text}");
                    }
                    self.last_error = Some(text);
                    if matches!(e, GpuError::Lost(_)) {
                        tracing::error!("GPU device lost: vision continues on the CPU");
                        self.gpu = None;
                    }
                }
            }
        }
        self.cpu_frames += 1;
        self.cpu.detect(frame)
    }
}
