//! Hysteresis by connected runs, for frames with many candidate pixels.
//!
//! The breadth-first search of [`crate::hysteresis`] follows each edge wherever it goes, so on
//! a detailed frame most of its time is spent waiting for rows below that the raster scan has
//! not reached yet. Here a band is read once, in raster order: each row's candidates (at or
//! above the low threshold) become runs of consecutive pixels, found 64 at a time from bit
//! masks; runs that touch (8-connected) in consecutive rows are joined by union-find; and the
//! components holding a strong pixel (at or above the high threshold) are the edges. That is
//! the set the search marks, pixel for pixel; only the order of the list differs.

use std::ops::Range;

/// Pixels one mask word covers.
const WORD: usize = 64;

/// One band's runs and their components, reused frame after frame.
#[derive(Default)]
pub(crate) struct Runs {
    /// Columns [start, end) of each run, row after row, left to right.
    spans: Vec<(u32, u32)>,
    /// Union-find parent of each run; a root is its own parent and the smallest index of its
    /// component.
    parent: Vec<u32>,
    /// Per run: whether it holds a strong pixel; at a root, whether its component does.
    strong: Vec<bool>,
    /// Index of each row's first run, and the end of the last row's.
    row_start: Vec<u32>,
    /// Candidate and strong masks of the current row.
    cand: Vec<u64>,
    high: Vec<u64>,
    /// Touching runs of two rows, found before they are joined.
    pairs: Vec<(u32, u32)>,
    /// A row's runs on strong components, found before they are handed over.
    kept: Vec<u32>,
}

impl Runs {
    /// Room for a band of `rows` rows of `w` pixels: at most one run every two pixels, and one
    /// more a row. Only reserved (the pages are touched as runs are made), so no frame of this
    /// size allocates again.
    pub(crate) fn fit(&mut self, w: usize, rows: usize) {
        let most = rows * (w.div_ceil(2) + 1);
        self.spans.reserve_exact(most.saturating_sub(self.spans.len()));
        self.parent.reserve_exact(most.saturating_sub(self.parent.len()));
        self.strong.reserve_exact(most.saturating_sub(self.strong.len()));
        self.row_start.reserve_exact((rows + 1).saturating_sub(self.row_start.len()));
        self.cand.resize(w.div_ceil(WORD), 0);
        // Two rows' runs, and one row's.
        self.pairs.resize(2 * (w.div_ceil(2) + 1), (0, 0));
        self.kept.resize(w.div_ceil(2) + 1, 0);
        self.high.resize(w.div_ceil(WORD), 0);
    }

    /// The root of run `i`'s component, halving the path on the way.
    #[inline(always)]
    fn root(&mut self, mut i: u32) -> u32 {
        while self.parent[i as usize] != i {
            let up = self.parent[self.parent[i as usize] as usize];
            self.parent[i as usize] = up;
            i = up;
        }
        i
    }

    /// Joins the components of runs `a` and `b` under the smaller root.
    #[inline(always)]
    fn union(&mut self, a: u32, b: u32) {
        let (ra, rb) = (self.root(a), self.root(b));
        if ra != rb {
            let (lo, hi) = (ra.min(rb), ra.max(rb));
            self.parent[hi as usize] = lo;
            self.strong[lo as usize] |= self.strong[hi as usize];
        }
    }

    /// Appends the runs of one row from its masks; `w` is its width.
    #[inline(always)]
    fn push_row(&mut self, w: usize) {
        // A run still open at the end of the previous word: its start and strength.
        let mut open: Option<(usize, bool)> = None;
        for k in 0..self.cand.len() {
            let (mut c, s, base) = (self.cand[k], self.high[k], k * WORD);
            if let Some((start, strong)) = open {
                // The open run goes on through this word's low ones.
                let ones = (!c).trailing_zeros() as usize;
                if ones == WORD {
                    open = Some((start, strong || s != 0));
                    continue;
                }
                let below = (1u64 << ones) - 1;
                self.push(start, base + ones, strong || s & below != 0);
                c &= !below;
                open = None;
            }
            while c != 0 {
                let a = c.trailing_zeros() as usize;
                // The first 0 at or after bit a ends the run.
                let b = (!(c | ((1u64 << a) - 1))).trailing_zeros() as usize;
                let from_a = !((1u64 << a) - 1);
                if b == WORD {
                    open = Some((base + a, s & from_a != 0));
                    break;
                }
                let upto_b = (1u64 << b) - 1;
                self.push(base + a, base + b, s & from_a & upto_b != 0);
                c &= !upto_b;
            }
        }
        if let Some((start, strong)) = open {
            self.push(start, w, strong);
        }
    }

    /// Appends run [start, end), its own component.
    #[inline(always)]
    fn push(&mut self, start: usize, end: usize, strong: bool) {
        let i = self.spans.len() as u32;
        self.spans.push((start as u32, end as u32));
        self.parent.push(i);
        self.strong.push(strong);
    }

    /// Joins each run of `cur` with the runs of `prev` (the row above) it touches.
    #[inline(always)]
    fn join(&mut self, prev: Range<usize>, cur: Range<usize>) {
        // The touching pairs first, without a branch on either test (the runs' lengths make
        // both unpredictable), then their unions.
        let (mut i, mut j, mut n) = (prev.start, cur.start, 0);
        let spans = &self.spans;
        while i < prev.end && j < cur.end {
            let ((p0, p1), (c0, c1)) = (spans[i], spans[j]);
            // 8-connected: the columns [p0, p1) and [c0, c1) overlap once widened by one.
            self.pairs[n] = (i as u32, j as u32);
            n += (p0 <= c1 && c0 <= p1) as usize;
            let step = p1 < c1;
            i += step as usize;
            j += !step as usize;
        }
        for k in 0..n {
            let (a, b) = self.pairs[k];
            self.union(a, b);
        }
    }

    /// Finds the runs of candidates of rows `rows` of `nms` (`w` pixels a row) and their
    /// components: candidates are at or above `low`, strong pixels at or above `high`.
    pub(crate) fn find(&mut self, nms: &[u16], w: usize, rows: Range<usize>, (low, high): (u16, u16)) {
        self.spans.clear();
        self.parent.clear();
        self.strong.clear();
        self.row_start.clear();
        self.row_start.push(0);
        // A strong pixel is a seed even below `low`, as in the search.
        let low = low.min(high);
        let mut prev = 0..0;
        for y in rows {
            let row = &nms[y * w..(y + 1) * w];
            row_masks_any(row, low, high, &mut self.cand, &mut self.high);
            let start = self.spans.len();
            self.push_row(w);
            let cur = start..self.spans.len();
            self.row_start.push(cur.end as u32);
            self.join(prev, cur.clone());
            prev = cur;
        }
    }

    /// Calls `edge(r, start, end)` for each run of a component with a strong pixel, in raster
    /// order: columns [start, end) of the `r`th row [`Runs::find`] was given.
    #[inline(always)]
    pub(crate) fn for_each_edge(&mut self, mut edge: impl FnMut(usize, usize, usize)) {
        for r in 0..self.row_start.len() - 1 {
            let runs = self.row_start[r] as usize..self.row_start[r + 1] as usize;
            // The row's runs on strong components first, listed without a branch on whether
            // each is (about half are, unpredictably), then handed over.
            let mut n = 0;
            for i in runs {
                // Parents come before their children, so one pass in order flattens every path.
                let root = self.parent[self.parent[i] as usize];
                self.parent[i] = root;
                self.kept[n] = i as u32;
                n += self.strong[root as usize] as usize;
            }
            for &i in &self.kept[..n] {
                let (x0, x1) = self.spans[i as usize];
                edge(r, x0 as usize, x1 as usize);
            }
        }
    }
}

/// [`row_masks`] in AVX-512 or AVX2 where the CPU has it (chosen at run time).
fn row_masks_any(row: &[u16], low: u16, high: u16, cand: &mut [u64], strong: &mut [u64]) {
    #[cfg(target_arch = "x86_64")]
    if crate::avx512() {
        // SAFETY: the CPU has AVX-512 F and BW (checked just above).
        return unsafe { row_masks_512(row, low, high, cand, strong) };
    } else if crate::avx2() {
        // SAFETY: the CPU has the features `crate::avx2` checks (at run time).
        return unsafe { row_masks_256(row, low, high, cand, strong) };
    }
    row_masks(row, low, high, cand, strong)
}

/// Bit i of `cand[i / 64]` is whether `row[i] >= low`, of `high[i / 64]` whether `row[i] >=
/// high`.
#[inline(always)]
fn row_masks(row: &[u16], low: u16, high: u16, cand: &mut [u64], strong: &mut [u64]) {
    for ((chunk, c), s) in row.chunks(WORD).zip(cand.iter_mut()).zip(strong.iter_mut()) {
        (*c, *s) = (0, 0);
        for (i, &v) in chunk.iter().enumerate() {
            *c |= ((v >= low) as u64) << i;
            *s |= ((v >= high) as u64) << i;
        }
    }
}

/// [`row_masks`] in AVX2: 16 compares at once, packed to bytes and gathered by `movemask`.
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2,fma,bmi1,bmi2,lzcnt,popcnt")]
fn row_masks_256(row: &[u16], low: u16, high: u16, cand: &mut [u64], strong: &mut [u64]) {
    use std::arch::x86_64::*;
    let whole = row.len() / WORD;
    let (lv, hv) = (_mm256_set1_epi16(low as i16), _mm256_set1_epi16(high as i16));
    for k in 0..whole {
        let chunk: &[u16; WORD] = row[k * WORD..][..WORD].try_into().expect("WORD values");
        let (mut c, mut s) = (0u64, 0u64);
        for half in 0..2 {
            // SAFETY: this function enables AVX2 (its caller checked the CPU); each load reads
            // 16 values inside `chunk`.
            unsafe {
                let load = |i: usize| _mm256_loadu_si256(chunk[half * 32 + i..][..16].as_ptr().cast());
                let (a, b) = (load(0), load(16));
                // Unsigned v >= t as max(v, t) == v; packing keeps 0 and -1 (saturating), and
                // the permutation undoes its interleaving of the two 128-bit lanes.
                let bits = |t: __m256i| {
                    let ge = |v: __m256i| _mm256_cmpeq_epi16(_mm256_max_epu16(v, t), v);
                    let packed = _mm256_permute4x64_epi64::<0b11_01_10_00>(_mm256_packs_epi16(ge(a), ge(b)));
                    (_mm256_movemask_epi8(packed) as u32 as u64) << (32 * half)
                };
                c |= bits(lv);
                s |= bits(hv);
            }
        }
        (cand[k], strong[k]) = (c, s);
    }
    row_masks(&row[whole * WORD..], low, high, &mut cand[whole..], &mut strong[whole..]);
}

/// [`row_masks`] in AVX-512: an unsigned compare of 32 values gives their 32 mask bits.
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx512f,avx512bw,bmi1,bmi2,lzcnt,popcnt")]
fn row_masks_512(row: &[u16], low: u16, high: u16, cand: &mut [u64], strong: &mut [u64]) {
    use std::arch::x86_64::*;
    let whole = row.len() / WORD;
    let (lv, hv) = (_mm512_set1_epi16(low as i16), _mm512_set1_epi16(high as i16));
    for k in 0..whole {
        let chunk: &[u16; WORD] = row[k * WORD..][..WORD].try_into().expect("WORD values");
        // SAFETY: this function enables AVX-512 F and BW (its caller checked the CPU); each
        // load reads 32 values inside `chunk`.
        let (a, b) = unsafe {
            (_mm512_loadu_si512(chunk[..32].as_ptr().cast()), _mm512_loadu_si512(chunk[32..].as_ptr().cast()))
        };
        let bits = |t: __m512i| _mm512_cmpge_epu16_mask(a, t) as u64 | (_mm512_cmpge_epu16_mask(b, t) as u64) << 32;
        (cand[k], strong[k]) = (bits(lv), bits(hv));
    }
    row_masks(&row[whole * WORD..], low, high, &mut cand[whole..], &mut strong[whole..]);
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn masks_and_runs_match_the_pixels() {
        let mut rng = ravs_tests::Rng(29);
        // Lengths around whole words; rows all candidates, none, and mixed with long runs.
        for w in [1, 63, 64, 65, 130, 256, 1000] {
            for kind in 0..4 {
                let row: Vec<u16> = (0..w)
                    .map(|x| match kind {
                        0 => 50,
                        1 => 10,
                        // Values with the top bit set: the compares are unsigned.
                        2 => rng.below(2) as u16 * 32768 + rng.below(120) as u16,
                        _ if (x / 70) % 2 == 0 => 40 + rng.below(80) as u16,
                        _ => rng.below(100) as u16,
                    })
                    .collect();
                let (low, high) = (40, 100);
                let mut runs = Runs::default();
                runs.fit(w, 1);
                row_masks(&row, low, high, &mut runs.cand, &mut runs.high);
                #[cfg(target_arch = "x86_64")]
                if crate::avx2() {
                    let (mut c, mut s) = (vec![0; runs.cand.len()], vec![0; runs.high.len()]);
                    // SAFETY: the CPU has the features `crate::avx2` checks (just above).
                    unsafe { row_masks_256(&row, low, high, &mut c, &mut s) };
                    assert_eq!((&c, &s), (&runs.cand, &runs.high), "avx2, width {w}, kind {kind}");
                }
                #[cfg(target_arch = "x86_64")]
                if crate::avx512() {
                    let (mut c, mut s) = (vec![0; runs.cand.len()], vec![0; runs.high.len()]);
                    // SAFETY: the CPU has AVX-512 F and BW (checked just above).
                    unsafe { row_masks_512(&row, low, high, &mut c, &mut s) };
                    assert_eq!((&c, &s), (&runs.cand, &runs.high), "avx-512, width {w}, kind {kind}");
                }
                runs.push_row(w);
                // The runs, widened to pixels, are the candidates; each strong where one is.
                let mut covered = vec![false; w];
                for (i, &(a, b)) in runs.spans.iter().enumerate() {
                    assert!(
                        a < b && (a == 0 || row[a as usize - 1] < low) && (b as usize == w || row[b as usize] < low)
                    );
                    let px = &row[a as usize..b as usize];
                    assert!(px.iter().all(|&v| v >= low), "width {w}: run {a}..{b}");
                    assert_eq!(runs.strong[i], px.iter().any(|&v| v >= high), "width {w}: run {a}..{b}");
                    covered[a as usize..b as usize].fill(true);
                }
                let want: Vec<bool> = row.iter().map(|&v| v >= low).collect();
                assert_eq!(covered, want, "width {w}, kind {kind}");
            }
        }
    }
}
