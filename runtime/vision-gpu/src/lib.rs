//! The BFS-Canny + Harris pipeline of [`vision`] in WGSL compute shaders, through wgpu (Vulkan,
//! Metal, DX12, GL).
//!
//! [`GpuDetector`] computes what [`vision::EdgeDetector`] computes: the same edge map pixel for
//! pixel and the same corners, because every stage uses the CPU path's arithmetic (integers up
//! to the magnitudes; Harris in the same f32 operations, none fused).
//! Threshold selection runs on the host from the device's histograms (4 KiB), in the CPU path's
//! f64 arithmetic; edge chains are traced on the host from the compact list of edge pixels.
//! [`Detector`] picks the device (`auto`, `gpu`, `cpu`) and falls back to the CPU path
//! whenever the GPU cannot run a frame, so vision never stops because the GPU did.

#![warn(missing_docs)]
pub mod context;
pub mod detector;
pub mod error;
pub mod select;

pub use context::{AdapterKind, Gpu, skip_display_probe};
pub use detector::GpuDetector;
pub use error::GpuError;
pub use select::{Detector, DeviceChoice};
