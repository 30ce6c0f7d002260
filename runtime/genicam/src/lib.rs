//! GigE Vision and USB3 Vision cameras through Aravis: [`list`] finds them, [`Camera::open`]
//! opens one by its name or serial number and applies a [`rt_config::GenicamConfig`] through
//! the camera's GenICam features (each read back, a refusal naming the feature, the value and
//! the camera's range), and [`Camera::next_frame`] hands out complete frames with the camera's
//! timestamp and frame id, counting and dropping incomplete ones.
//!
//! Aravis picks the feature a camera names a setting by (SFNC `ExposureTime` or the older
//! `ExposureTimeAbs`, `Gain` or `GainRaw`), so cameras of either generation work.

#![warn(missing_docs)]

mod camera;
mod discover;
mod error;
mod show;

pub use camera::{Applied, Camera, Stats};
pub use discover::{CameraInfo, list};
pub use error::CameraError;
pub use pixfmt::{Grabbed, Next};
pub use show::{Feature, current, show};

/// The pixel format a configuration names, as the converter knows it.
pub fn format(f: rt_config::SensorFormat) -> pixfmt::Format {
    use pixfmt::{BayerOrder as B, Format as F};
    use rt_config::SensorFormat as S;
    match f {
        S::Mono8 => F::Mono8,
        S::Mono10 => F::Mono10,
        S::Mono12 => F::Mono12,
        S::Mono16 => F::Mono16,
        S::Mono10p => F::Mono10p,
        S::Mono12p => F::Mono12p,
        S::Mono10Packed => F::Mono10Packed,
        S::Mono12Packed => F::Mono12Packed,
        S::BayerRG8 => F::Bayer(B::Rg),
        S::BayerGB8 => F::Bayer(B::Gb),
        S::BayerGR8 => F::Bayer(B::Gr),
        S::BayerBG8 => F::Bayer(B::Bg),
        S::Rgb8 => F::Rgb8,
    }
}
