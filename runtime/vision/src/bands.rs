//! Splitting a frame into horizontal bands of rows for the worker threads.

use std::ops::Range;

/// Row bands: `count` consecutive ranges of `rows` rows (the last may be shorter).
#[derive(Clone, Copy, Debug)]
pub(crate) struct Bands {
    pub rows: usize,
    pub count: usize,
    pub height: usize,
}

impl Bands {
    /// About `per_thread` bands per thread, at least 16 rows each (fewer bands on small frames).
    pub fn new(height: usize, threads: usize, per_thread: usize) -> Self {
        let wanted = (threads * per_thread).max(1);
        let rows = height.div_ceil(wanted).max(16).min(height);
        Self { rows, count: height.div_ceil(rows), height }
    }

    /// The rows of band `b`.
    pub fn range(&self, b: usize) -> Range<usize> {
        b * self.rows..((b + 1) * self.rows).min(self.height)
    }
}

/// Row index `y` clamped into `0..n` (replicated border).
#[inline]
pub(crate) fn clamp_row(y: isize, n: usize) -> usize {
    y.clamp(0, n as isize - 1) as usize
}

/// Columns filtered together in the vectorised passes: four AVX2 vectors of f32.
pub(crate) const BLOCK: usize = 32;

/// Taps of the widest window any pass uses (σ at most 10: radius 30).
pub(crate) const MAX_TAPS: usize = 61;

/// Distance in values between the slots of a ring of rows `width` values long. Not a multiple
/// of 4 KiB in bytes (for any value size up to 8), so the rows a vertical pass reads at one
/// column fall in different L1 sets: at 4096 columns, unpadded rows made the Gaussian's 19 rows
/// collide in one 12-way set.
pub(crate) fn ring_stride(width: usize) -> usize {
    width.next_multiple_of(16) + 16
}

/// Blocks of 32 columns over columns 1 ..= w - 2 of a row `w` wide (the 3x3 kernels' interior):
/// the end of the whole blocks from column 1, and the start of one more ending at column
/// w - 2 where they fall short of it (it overlaps the one before).
#[cfg(target_arch = "x86_64")]
pub(crate) fn blocks_to_edge(w: usize) -> (usize, Option<usize>) {
    let end = 1 + w.saturating_sub(2) / 32 * 32;
    (end, (end > 1 && end < w - 1).then(|| w - 33))
}
