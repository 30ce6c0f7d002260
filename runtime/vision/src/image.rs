//! Stride-aware views of input frames and the compact planes the pipeline writes.

use crate::error::VisionError;

/// Smallest supported side of a frame, in pixels.
pub const MIN_SIDE: usize = 16;
/// Largest supported side of a frame, in pixels.
pub const MAX_SIDE: usize = 8192;

fn check_layout(
    len: usize,
    width: usize,
    height: usize,
    stride: usize,
    bytes_per_pixel: usize,
) -> Result<(), VisionError> {
    if !(MIN_SIDE..=MAX_SIDE).contains(&width) || !(MIN_SIDE..=MAX_SIDE).contains(&height) {
        return Err(VisionError::SizeOutOfRange { width, height, min: MIN_SIDE, max: MAX_SIDE });
    }
    let row_bytes = width * bytes_per_pixel;
    if stride < row_bytes {
        return Err(VisionError::StrideTooSmall { stride, row_bytes });
    }
    let needed = stride * (height - 1) + row_bytes;
    if len < needed {
        return Err(VisionError::BufferTooSmall { len, needed, width, height, stride });
    }
    Ok(())
}

/// An 8-bit image of `C` interleaved channels borrowed from someone else's buffer, rows
/// `stride` bytes apart.
#[derive(Clone, Copy, Debug)]
pub struct View<'a, const C: usize> {
    data: &'a [u8],
    width: usize,
    height: usize,
    stride: usize,
}

/// A grey view.
pub type GreyView<'a> = View<'a, 1>;
/// An interleaved RGB view.
pub type RgbView<'a> = View<'a, 3>;

impl<'a, const C: usize> View<'a, C> {
    /// Checks the size range and that `data` holds `height` rows of `width` pixels.
    pub fn new(data: &'a [u8], width: usize, height: usize, stride: usize) -> Result<Self, VisionError> {
        check_layout(data.len(), width, height, stride, C)?;
        Ok(Self { data, width, height, stride })
    }

    /// Width in pixels.
    pub fn width(&self) -> usize {
        self.width
    }

    /// Height in pixels.
    pub fn height(&self) -> usize {
        self.height
    }

    /// Bytes between rows.
    pub fn stride(&self) -> usize {
        self.stride
    }

    /// The bytes the frame covers: `height - 1` strides and one row.
    pub fn bytes(&self) -> &'a [u8] {
        &self.data[..self.stride * (self.height - 1) + C * self.width]
    }

    /// Row `y`, exactly `C * width` bytes long.
    pub fn row(&self, y: usize) -> &'a [u8] {
        &self.data[y * self.stride..y * self.stride + C * self.width]
    }
}

/// A frame handed to the detector.
#[derive(Clone, Copy, Debug)]
pub enum Frame<'a> {
    /// 8-bit grey.
    Grey(GreyView<'a>),
    /// 8-bit RGB, converted to grey with BT.601 weights.
    Rgb(RgbView<'a>),
}

impl Frame<'_> {
    /// Width and height in pixels.
    pub fn size(&self) -> (usize, usize) {
        match self {
            Frame::Grey(v) => (v.width(), v.height()),
            Frame::Rgb(v) => (v.width(), v.height()),
        }
    }
}

/// A compact row-major image the pipeline owns; resizing keeps the allocation when it fits.
#[derive(Clone, Debug, Default)]
pub struct Plane<T> {
    data: Vec<T>,
    width: usize,
    height: usize,
}

impl<T: Copy + Default> Plane<T> {
    /// A zeroed plane.
    pub fn new(width: usize, height: usize) -> Self {
        Self { data: vec![T::default(); width * height], width, height }
    }

    /// Wraps existing row-major pixels; `None` if the length does not match.
    pub fn from_vec(width: usize, height: usize, data: Vec<T>) -> Option<Self> {
        (data.len() == width * height).then_some(Self { data, width, height })
    }

    /// Changes the size; contents are unspecified afterwards. Allocates only to grow.
    pub fn resize(&mut self, width: usize, height: usize) {
        self.width = width;
        self.height = height;
        grow(&mut self.data, width * height, T::default());
    }

    /// Width in pixels.
    pub fn width(&self) -> usize {
        self.width
    }

    /// Height in pixels.
    pub fn height(&self) -> usize {
        self.height
    }

    /// All pixels, row-major.
    pub fn as_slice(&self) -> &[T] {
        &self.data
    }

    /// All pixels, row-major, writable.
    pub fn as_mut_slice(&mut self) -> &mut [T] {
        &mut self.data
    }

    /// Row `y`.
    pub fn row(&self, y: usize) -> &[T] {
        &self.data[y * self.width..(y + 1) * self.width]
    }

    /// Pixel at column `x`, row `y`.
    pub fn get(&self, x: usize, y: usize) -> T {
        self.data[y * self.width + x]
    }

    /// Sets the pixel at column `x`, row `y`.
    pub fn set(&mut self, x: usize, y: usize, v: T) {
        self.data[y * self.width + x] = v;
    }

    /// Consumes the plane, giving back its pixels.
    pub fn into_vec(self) -> Vec<T> {
        self.data
    }
}

/// Resizes `v` to `n` values like `Vec::resize`, and asks the kernel to back a new allocation
/// with huge pages. Frame-sized buffers are read in short pieces of many rows (Harris tiles)
/// and at scattered pixels (hysteresis, chains): with 4 KiB pages each row is a page of its
/// own, and the walks to translate them stalled those reads.
pub(crate) fn grow<T: Clone>(v: &mut Vec<T>, n: usize, fill: T) {
    if n > v.capacity() {
        v.reserve_exact(n - v.len());
        advise_huge_pages(v.as_ptr().cast(), v.capacity() * std::mem::size_of::<T>());
    }
    v.resize(n, fill);
}

/// Marks the 2 MiB pages inside `len` bytes from `ptr` for transparent huge pages (a hint:
/// without them, or elsewhere than Linux, nothing changes).
fn advise_huge_pages(ptr: *const u8, len: usize) {
    #[cfg(target_os = "linux")]
    {
        const HUGE: usize = 2 << 20;
        let start = (ptr as usize).next_multiple_of(HUGE);
        let end = (ptr as usize + len) / HUGE * HUGE;
        if end > start {
            // SAFETY: madvise with MADV_HUGEPAGE changes no contents and no mapping; the range
            // lies within this allocation. A failure (THP off) only leaves 4 KiB pages.
            unsafe { libc::madvise(start as *mut libc::c_void, end - start, libc::MADV_HUGEPAGE) };
        }
    }
    #[cfg(not(target_os = "linux"))]
    let _ = (ptr, len);
}

#[cfg(all(test, target_os = "linux"))]
mod tests {
    use super::grow;

    /// The VmFlags of the mapping of this process that holds `addr`, from /proc/self/smaps.
    fn vm_flags(addr: usize) -> String {
        let smaps = std::fs::read_to_string("/proc/self/smaps").unwrap();
        let mut inside = false;
        for line in smaps.lines() {
            // A mapping's line starts with its range, "start-end" in hex; its fields follow.
            let range = line.split_whitespace().next().and_then(|r| r.split_once('-'));
            if let Some((a, b)) =
                range.and_then(|(a, b)| Some((usize::from_str_radix(a, 16).ok()?, usize::from_str_radix(b, 16).ok()?)))
            {
                inside = (a..b).contains(&addr);
            } else if inside && line.starts_with("VmFlags:") {
                return line.to_string();
            }
        }
        panic!("no mapping holds {addr:#x}");
    }

    #[test]
    fn frame_sized_buffers_are_advised_for_huge_pages_and_small_ones_not() {
        let mut big: Vec<u16> = Vec::new();
        grow(&mut big, 8 << 20, 7);
        assert!(big.len() == 8 << 20 && big.iter().all(|&v| v == 7));
        if !std::path::Path::new("/sys/kernel/mm/transparent_hugepage").exists() {
            return; // a kernel without transparent huge pages: the advice has nothing to set
        }
        // The middle of 16 MiB always lies in an aligned 2 MiB page of it.
        let middle = big.as_ptr() as usize + (8 << 20);
        assert!(vm_flags(middle).split_whitespace().any(|f| f == "hg"), "{}", vm_flags(middle));
        // Growing within the capacity keeps the buffer (and its advice).
        let ptr = big.as_ptr();
        big.truncate(1);
        grow(&mut big, 8 << 20, 3);
        assert!(big.as_ptr() == ptr && big[1] == 3 && big[0] == 7);
        // Under 2 MiB no whole huge page fits: nothing is advised.
        let mut small: Vec<u8> = Vec::new();
        grow(&mut small, 1 << 20, 0);
        assert!(!vm_flags(small.as_ptr() as usize + (1 << 19)).split_whitespace().any(|f| f == "hg"));
    }
}
