//! Renders a planar target (dark polygons on a light plane) as a pinhole camera with
//! distortion sees it from a pose: anti-aliased, with an optional lighting gradient and seeded
//! sensor noise. The synthetic camera and the simulator both use it, so what the simulator
//! shows the vision pipeline is what the camera process publishes.

#![warn(missing_docs)]
pub mod render;
mod stream;
pub mod target;

pub use render::{Lighting, Renderer};
pub use target::{SceneError, Target};
