//! The adapter, device and queue the pipeline runs on.

use crate::error::GpuError;
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::{Arc, Mutex};

/// Which adapters are acceptable.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum AdapterKind {
    /// A discrete or integrated GPU only (what `--device auto` wants).
    Hardware,
    /// Any adapter, software rasterisers such as Mesa's lavapipe included (`--device gpu`).
    Any,
}

/// An open device with what the pipeline needs to know about it.
pub struct Gpu {
    /// The device.
    pub device: wgpu::Device,
    /// Its queue.
    pub queue: wgpu::Queue,
    /// The adapter's name, type, backend and driver.
    pub info: wgpu::AdapterInfo,
    /// Whether per-pass timestamps are available.
    pub timestamps: bool,
    lost: Arc<AtomicBool>,
    lost_reason: Arc<Mutex<String>>,
    uncaptured: Arc<Mutex<Option<String>>>,
}

/// Turns off Mesa's device-selection Vulkan layer for this process, unless the user set
/// `NODEVICE_SELECT` already. The layer orders GPUs by the display they drive, which a
/// headless pipeline never uses ([`Gpu::open`] ranks adapters by type), and to find that
/// display it connects to Wayland: under systemd or ssh, without `XDG_RUNTIME_DIR`,
/// libwayland then prints "error: XDG_RUNTIME_DIR is invalid or not set" on every run that
/// looks for a GPU, an error that is none.
///
/// # Safety
/// It sets an environment variable: no other thread may be running.
pub unsafe fn skip_display_probe() {
    if std::env::var_os("NODEVICE_SELECT").is_none() {
        // SAFETY: the caller guarantees that this process has no other thread yet.
        unsafe { std::env::set_var("NODEVICE_SELECT", "1") };
    }
}

/// Bindings one shader stage uses (see pipeline.wgsl).
pub(crate) const STORAGE_BUFFERS: u32 = 18;

impl Gpu {
    /// Opens the best adapter of `kind`: discrete before integrated before anything else.
    /// `WGPU_BACKEND` and `WGPU_ADAPTER_NAME` narrow the choice as in every wgpu program.
    pub fn open(kind: AdapterKind) -> Result<Self, GpuError> {
        let mut desc = wgpu::InstanceDescriptor::new_without_display_handle();
        desc.backends = wgpu::Backends::from_env().unwrap_or(wgpu::Backends::PRIMARY);
        let instance = wgpu::Instance::new(desc);
        let adapters = pollster::block_on(instance.enumerate_adapters(wgpu::Backends::all()));
        let wanted = std::env::var("WGPU_ADAPTER_NAME").ok().map(|s| s.to_lowercase());
        let rank = |t: wgpu::DeviceType| match t {
            wgpu::DeviceType::DiscreteGpu => 0,
            wgpu::DeviceType::IntegratedGpu => 1,
            wgpu::DeviceType::VirtualGpu => 2,
            wgpu::DeviceType::Other => 3,
            wgpu::DeviceType::Cpu => 4,
        };
        let seen: Vec<String> = adapters.iter().map(|a| describe(&a.get_info())).collect();
        let adapter = adapters
            .into_iter()
            .filter(|a| {
                let i = a.get_info();
                let hardware = matches!(i.device_type, wgpu::DeviceType::DiscreteGpu | wgpu::DeviceType::IntegratedGpu);
                (kind == AdapterKind::Any || hardware)
                    && wanted.as_ref().is_none_or(|w| i.name.to_lowercase().contains(w))
            })
            .min_by_key(|a| rank(a.get_info().device_type))
            .ok_or_else(|| {
                let want = if kind == AdapterKind::Hardware { "a discrete or integrated GPU" } else { "any adapter" };
                let seen = if seen.is_empty() { "none".to_string() } else { seen.join("; ") };
                GpuError::NoAdapter(format!("wanted {want}, found {seen}"))
            })?;
        let info = adapter.get_info();
        let name = describe(&info);
        let limits = adapter.limits();
        if limits.max_storage_buffers_per_shader_stage < STORAGE_BUFFERS {
            return Err(GpuError::Limit {
                adapter: name,
                what: "max_storage_buffers_per_shader_stage",
                have: limits.max_storage_buffers_per_shader_stage as u64,
                need: STORAGE_BUFFERS as u64,
            });
        }
        let timestamps = adapter.features().contains(wgpu::Features::TIMESTAMP_QUERY);
        let features = if timestamps { wgpu::Features::TIMESTAMP_QUERY } else { wgpu::Features::empty() };
        let (device, queue) = pollster::block_on(adapter.request_device(&wgpu::DeviceDescriptor {
            label: Some("ravs vision"),
            required_features: features,
            required_limits: limits,
            experimental_features: wgpu::ExperimentalFeatures::disabled(),
            memory_hints: wgpu::MemoryHints::Performance,
            trace: wgpu::Trace::Off,
        }))
        .map_err(|e| GpuError::Device { adapter: name.clone(), reason: e.to_string() })?;
        let lost = Arc::new(AtomicBool::new(false));
        let lost_reason = Arc::new(Mutex::new(String::new()));
        let (l, r) = (lost.clone(), lost_reason.clone());
        device.set_device_lost_callback(move |reason, message| {
            if let Ok(mut s) = r.lock() {
                *s = format!("{reason:?}: {message}");
            }
            l.store(true, Ordering::Release);
        });
        // Errors outside every error scope (out of memory, internal) fail the frame they
        // happen in instead of panicking, wgpu's default.
        let uncaptured = Arc::new(Mutex::new(None));
        let u = uncaptured.clone();
        device.on_uncaptured_error(Arc::new(move |e: wgpu::Error| {
            if let Ok(mut s) = u.lock() {
                *s = Some(e.to_string());
            }
        }));
        tracing::info!(adapter = %name, timestamps, "GPU device open");
        Ok(Self { device, queue, info, timestamps, lost, lost_reason, uncaptured })
    }

    /// The adapter in one line: name, type, backend, driver.
    pub fn describe(&self) -> String {
        describe(&self.info)
    }

    /// Whether the device can no longer be used, and why.
    pub fn lost(&self) -> Option<String> {
        self.lost.load(Ordering::Acquire).then(|| self.lost_reason.lock().map(|s| s.clone()).unwrap_or_default())
    }

    /// An error the device reported outside any error scope since the last call.
    pub fn take_uncaptured(&self) -> Option<String> {
        self.uncaptured.lock().ok().and_then(|mut s| s.take())
    }

    /// Destroys the device, as a driver reset would: for exercising the fallback.
    pub fn destroy(&self) {
        self.device.destroy();
        // wgpu reports the loss of a destroyed device only when it is dropped; say it now.
        if let Ok(mut s) = self.lost_reason.lock() {
            *s = "the device was destroyed".into();
        }
        self.lost.store(true, Ordering::Release);
    }
}

fn describe(i: &wgpu::AdapterInfo) -> String {
    let driver =
        [i.driver.as_str(), i.driver_info.as_str()].into_iter().filter(|s| !s.is_empty()).collect::<Vec<_>>().join(" ");
    format!("{} ({:?}, {:?}, {driver})", i.name, i.device_type, i.backend)
}
