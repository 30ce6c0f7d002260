//! Edge pixels as bits, for tracing: a stretch of a map's rows at one bit a pixel.
//!
//! Tracing steps from pixel to pixel and tests its eight neighbours at each step. On the map
//! itself (a byte a pixel: 8.8 MB at 4096x2160) those tests went out to the last-level cache,
//! and marking the traced pixels wrote the map, which then had to be restored. As bits the
//! same rows are an eighth of that size (a band of a 4K frame fits the core's own cache), and
//! tracing clears its own copy: the map is only read.
//!
//! Pixel x of a row is bit x + 1 of its words: a zero column each side, so that every pixel's
//! 3x3 neighbourhood is in bounds; the rows above and below a stretch read as no edge.

use crate::hysteresis::{edge_bits, edge_mask};

/// A stretch of rows of a map's edge pixels, a bit each (see the module's doc), over words
/// that hold every row's [`row_words`] in turn.
pub(crate) struct EdgeBits<'a> {
    words: &'a mut [u64],
    /// Words a row ([`row_words`]).
    stride: usize,
    /// Pixels a row.
    width: usize,
    /// Rows.
    rows: usize,
}

impl<'a> EdgeBits<'a> {
    /// The stretch over `words`: as many rows of `width` pixels as they hold.
    pub(crate) fn new(words: &'a mut [u64], width: usize) -> Self {
        let stride = row_words(width);
        Self { rows: words.len() / stride, words, stride, width }
    }

    /// The edge pixels of `map`'s rows (as many as the stretch has): every word is written.
    pub(crate) fn fill(&mut self, map: &[u8]) {
        for (out, row) in self.words.chunks_exact_mut(self.stride).zip(map.chunks_exact(self.width)) {
            row_bits(row, out);
        }
    }

    /// Adds the pixels of `list` (`y * width + x` in raster order, `base` being the stretch's
    /// first).
    pub(crate) fn fill_listed(&mut self, list: &[u32], base: usize) {
        for (x, y) in raster(list, self.width, base) {
            let (word, bit) = self.at(x, y);
            self.words[word] |= bit;
        }
    }

    /// Whether no pixel is set.
    pub(crate) fn is_clear(&self) -> bool {
        self.words.iter().all(|&w| w == 0)
    }

    /// Pixels a row.
    pub(crate) fn width(&self) -> usize {
        self.width
    }

    /// Rows.
    pub(crate) fn rows(&self) -> usize {
        self.rows
    }

    /// Words a row.
    pub(crate) fn stride(&self) -> usize {
        self.stride
    }

    /// Word `j` of row `y`, writable (pixel 64j + b - 1 is bit b).
    #[inline(always)]
    pub(crate) fn word_mut(&mut self, y: usize, j: usize) -> &mut u64 {
        &mut self.words[y * self.stride + j]
    }

    /// Clears pixel (x, y) and says whether it was set. `x` and `y` may be one beyond the
    /// stretch on either side (as `usize::MAX` for -1), where no pixel is set.
    #[inline(always)]
    pub(crate) fn take(&mut self, x: usize, y: usize) -> bool {
        if y >= self.rows {
            return false;
        }
        let (word, bit) = self.at(x, y);
        let was = self.words[word] & bit != 0;
        self.words[word] &= !bit;
        was
    }

    /// The word holding pixel (x, y) (`x` may be -1, as `usize::MAX`, or `width`) and the
    /// pixel's bit in it.
    #[inline(always)]
    fn at(&self, x: usize, y: usize) -> (usize, u64) {
        let sx = x.wrapping_add(1);
        (y * self.stride + sx / 64, 1 << (sx % 64))
    }

    /// Row y's pixels x - 1, x and x + 1 as bits 0, 1 and 2. `y` may be one beyond the
    /// stretch on either side (as `usize::MAX` for -1), where no pixel is set.
    #[inline(always)]
    pub(crate) fn three(&self, x: usize, y: usize) -> u32 {
        if y >= self.rows {
            return 0;
        }
        // Bits x .. x + 2 as stored are pixels x - 1 .. x + 1.
        let at = y * self.stride + x / 64;
        let pair = (self.words[at + 1] as u128) << 64 | self.words[at] as u128;
        (pair >> (x % 64)) as u32 & 7
    }
}

/// The pixels `y * width + x` of `list`, in raster order and at least `base`, as (x, y) from
/// `base` on: rows counted off as the list goes down them, not divided out (a division a pixel
/// cost a sparse frame's chains 1.2x).
pub(crate) fn raster(list: &[u32], width: usize, base: usize) -> impl Iterator<Item = (usize, usize)> + '_ {
    let (mut y, mut row) = (0, base);
    list.iter().map(move |&p| {
        let p = p as usize;
        debug_assert!(p >= row, "a list out of raster order");
        while p >= row + width {
            (y, row) = (y + 1, row + width);
        }
        (p - row, y)
    })
}

/// Words a row of `width` pixels takes: its pixels, the guard columns, and one word of slack,
/// which the three-bit reads of [`EdgeBits::three`] may touch.
pub(crate) fn row_words(width: usize) -> usize {
    (width + 2).div_ceil(64) + 1
}

/// The edge pixels of the map row `row` as a stretch's row stores them, into all of `out`
/// ([`row_words`] of them).
pub(crate) fn row_bits(row: &[u8], out: &mut [u64]) {
    let blocks = row.chunks_exact(64);
    let tail = edge_bits(blocks.remainder());
    let mut carry = 0;
    let mut j = 0;
    for m in blocks.map(|b| edge_mask(b.try_into().expect("64 pixels"))).chain(std::iter::once(tail)) {
        // Pixel x is bit x + 1: each word takes the last pixel of the one before.
        out[j] = (m << 1) | carry;
        carry = m >> 63;
        j += 1;
    }
    out[j] = carry;
    out[j + 1..].fill(0);
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::hysteresis::EDGE;
    use ravs_tests::Rng;

    #[test]
    fn the_bits_hold_the_maps_edge_pixels_and_every_neighbourhood_reads_them() {
        let mut rng = Rng(0xb175);
        // Widths around a word's length, so that pixels fall on every word boundary.
        for w in [1, 2, 62, 63, 64, 65, 126, 127, 128, 130, 200] {
            let h = 5;
            let map: Vec<u8> = (0..w * h).map(|_| if rng.below(3) == 0 { EDGE } else { 0 }).collect();
            let at = |x: isize, y: isize| {
                (0..w as isize).contains(&x) && (0..h as isize).contains(&y) && map[y as usize * w + x as usize] == EDGE
            };
            let list: Vec<u32> = (0..w * h).filter(|&p| map[p] == EDGE).map(|p| p as u32).collect();
            // Words left dirty: fill must write every one.
            let mut words = vec![u64::MAX; row_words(w) * h];
            let mut clear = vec![0; row_words(w) * h];
            let (mut filled, mut listed) = (EdgeBits::new(&mut words, w), EdgeBits::new(&mut clear, w));
            assert_eq!((filled.rows(), filled.width()), (h, w));
            filled.fill(&map);
            listed.fill_listed(&list, 0);
            assert_eq!(filled.words, listed.words, "width {w}");
            for y in 0..h {
                for x in 0..w {
                    for dy in -1..=1 {
                        let want = (0..3).fold(0, |m, k| m | (at(x as isize + k - 1, y as isize + dy) as u32) << k);
                        let row = (y as isize + dy) as usize;
                        assert_eq!(filled.three(x, row), want, "width {w}, pixel ({x}, {y}), row {dy}");
                    }
                }
            }
            // Taking clears a pixel once; beyond the stretch nothing is set.
            for (x, y) in [(0, 0), (w - 1, h - 1), (w / 2, 2)] {
                assert_eq!(filled.take(x, y), at(x as isize, y as isize));
                assert!(!filled.take(x, y));
            }
            for (x, y) in [(usize::MAX, 0), (w, 0), (0, usize::MAX), (0, h)] {
                assert!(!filled.take(x, y), "width {w}: beyond, ({x}, {y})");
            }
            for p in &list {
                filled.take(*p as usize % w, *p as usize / w);
            }
            assert!(filled.is_clear());
        }
    }

    #[test]
    fn a_list_in_raster_order_gives_its_pixels_columns_and_rows() {
        let list = [0, 5, 6, 13, 14, 40, 41];
        let got: Vec<_> = raster(&list, 7, 0).collect();
        assert_eq!(got, [(0, 0), (5, 0), (6, 0), (6, 1), (0, 2), (5, 5), (6, 5)]);
        // From a stretch that starts at row 2.
        let got: Vec<_> = raster(&list[4..], 7, 14).collect();
        assert_eq!(got, [(0, 0), (5, 3), (6, 3)]);
    }
}
