//! Finding cameras: every interface Aravis knows (GigE Vision, USB3 Vision, and its fake one
//! where enabled).

use std::sync::Mutex;

/// One camera as discovery reports it.
#[derive(Clone, Debug, PartialEq, Eq, serde::Serialize)]
pub struct CameraInfo {
    /// Aravis's name for it ("Vendor-Model-Serial"), what `camera.genicam.id` takes.
    pub id: String,
    /// Vendor.
    pub vendor: String,
    /// Model.
    pub model: String,
    /// Serial number.
    pub serial: String,
    /// "GigEVision", "USB3Vision" or "Fake".
    pub interface: String,
    /// Its address: IP for GigE Vision, the bus path for USB.
    pub address: String,
}

/// Aravis's device list is global state; one caller at a time.
static DISCOVERY: Mutex<()> = Mutex::new(());

/// The cameras that answer now.
pub fn list() -> Vec<CameraInfo> {
    let _one = DISCOVERY.lock().unwrap_or_else(|e| e.into_inner());
    let text = |p: *const std::ffi::c_char| {
        if p.is_null() {
            String::new()
        } else {
            // SAFETY: Aravis returns NUL-terminated strings it owns, valid until the next
            // update of the device list, which the lock above keeps from happening meanwhile.
            unsafe { std::ffi::CStr::from_ptr(p) }.to_string_lossy().into_owned()
        }
    };
    // SAFETY: the device-list calls touch Aravis's global list only, serialised by the lock;
    // the index stays below the count just read.
    unsafe {
        aravis_sys::arv_update_device_list();
        (0..aravis_sys::arv_get_n_devices())
            .map(|i| CameraInfo {
                id: text(aravis_sys::arv_get_device_id(i)),
                vendor: text(aravis_sys::arv_get_device_vendor(i)),
                model: text(aravis_sys::arv_get_device_model(i)),
                serial: text(aravis_sys::arv_get_device_serial_nbr(i)),
                interface: text(aravis_sys::arv_get_device_protocol(i)),
                address: text(aravis_sys::arv_get_device_address(i)),
            })
            .collect()
    }
}

/// Opens the camera `id` names (see [`find`]).
pub(crate) fn open(id: &str) -> Result<(CameraInfo, aravis::Camera), crate::CameraError> {
    let info = find(id)?;
    let cam = aravis::Camera::new(Some(&info.id)).map_err(crate::CameraError::aravis(&info.id, "open"))?;
    Ok((info, cam))
}

/// The camera `id` names: its Aravis name, its address or its serial number.
pub(crate) fn find(id: &str) -> Result<CameraInfo, crate::CameraError> {
    let all = list();
    all.iter().find(|c| c.id == id || c.address == id || c.serial == id).cloned().ok_or_else(|| {
        crate::CameraError::NotFound {
            id: id.into(),
            found: if all.is_empty() {
                "none".into()
            } else {
                all.iter().map(|c| c.id.as_str()).collect::<Vec<_>>().join(", ")
            },
        }
    })
}
