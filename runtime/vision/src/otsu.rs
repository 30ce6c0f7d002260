//! Histograms and Otsu's thresholds: the classic two classes and the paper's three classes,
//! which give the low and the high hysteresis threshold in one pass.

/// Number of bins of every histogram.
pub const BINS: usize = 1024;
/// Bins [`Histogram::add_nonzero`] counts in vector lanes rather than one by one.
const LOW_BINS: usize = 8;
/// Blocks of 16 values whose higher bins the AVX2 form packs before it counts them.
const PACK_BLOCKS: usize = 64;

/// For each mask of 8 16-bit lanes, the byte shuffle that moves the masked lanes to the front
/// in order (the rest are zeroed).
#[cfg(target_arch = "x86_64")]
const PACK: [[u8; 16]; 256] = {
    let mut table = [[0x80u8; 16]; 256];
    let mut m = 0;
    while m < 256 {
        let (mut k, mut lane) = (0, 0);
        while lane < 8 {
            if (m >> lane) & 1 == 1 {
                table[m][2 * k] = 2 * lane as u8;
                table[m][2 * k + 1] = 2 * lane as u8 + 1;
                k += 1;
            }
            lane += 1;
        }
        m += 1;
    }
    table
};

/// Magnitude histograms put `value >> BIN_SHIFT` in a bin: 2 Sobel units per bin.
pub const BIN_SHIFT: u32 = 5;

/// A histogram of `u16` values in [`BINS`] bins of width `1 << shift` (the top bin takes the rest).
#[derive(Clone, Debug)]
pub struct Histogram {
    counts: Box<[u32; BINS]>,
    shift: u32,
    /// Whether over one in [`DENSE`] of the vector forms' last stretch of blocks held a value
    /// above the low bins: the next stretch then packs every block's, with no branch on
    /// whether there are any (a hint; the counts never depend on it).
    dense: bool,
}

/// A stretch where more than one block in `DENSE` holds a rare value packs the next stretch's
/// without a branch: on a detailed frame (BSDS 167083) about half the blocks hold one, and the
/// branch on each mispredicted as often as not; on a sparse one it is almost never taken.
const DENSE: usize = 8;

/// Runs the block macro `$block` over `$blocks` in the loop for a dense stretch (`$block!(b,
/// true)`: no branch on rare values) or the one for a sparse stretch, as `$dense` says.
macro_rules! by_density {
    ($dense:expr, $blocks:expr, $block:ident) => {
        if $dense {
            for b in $blocks {
                $block!(b, true);
            }
        } else {
            for b in $blocks {
                $block!(b, false);
            }
        }
    };
}

impl Default for Histogram {
    fn default() -> Self {
        Self::new(BIN_SHIFT)
    }
}

impl Histogram {
    /// An empty histogram with bins `1 << shift` wide.
    pub fn new(shift: u32) -> Self {
        Self { counts: Box::new([0; BINS]), shift, dense: false }
    }

    /// Empties every bin.
    pub fn clear(&mut self) {
        self.counts.fill(0);
    }

    /// Counts one value.
    #[inline]
    pub fn add(&mut self, v: u16) {
        self.counts[((v >> self.shift) as usize).min(BINS - 1)] += 1;
    }

    /// Counts every non-zero value of `values` (the survivors of non-maximum suppression).
    pub fn add_nonzero(&mut self, values: &[u16]) {
        let done = self.add_nonzero_blocks(values);
        for &v in values[done..].iter().filter(|&&v| v != 0) {
            self.add(v);
        }
    }

    /// The vectorised part of [`Self::add_nonzero`]: whole blocks of 16 values; returns how
    /// many values it counted. Most survivors are weak, in the lowest bins (99% below bin 8 at
    /// 4096x2160 on BSDS image 3096), and a scatter per survivor cost 5 ns, its loop branch
    /// mispredicted at every block. So every lane's bin is compared with each of the
    /// [`LOW_BINS`] lowest and counted in vector lanes, zeros taken back out of bin 0, and
    /// only the higher bins are counted one by one, packed first (on a detailed frame such as
    /// BSDS 167083, 60% of the survivors are there).
    fn add_nonzero_blocks(&mut self, values: &[u16]) -> usize {
        #[cfg(target_arch = "x86_64")]
        if crate::avx512() {
            // SAFETY: the CPU has AVX-512F/BW, which imply AVX2 (checked at run time).
            let done = unsafe { self.add_nonzero_blocks_512(values) };
            // SAFETY: as above.
            return done + unsafe { self.add_nonzero_blocks_256(&values[done..]) };
        } else if crate::avx2() {
            // SAFETY: the CPU has the features `crate::avx2` checks (at run time).
            return unsafe { self.add_nonzero_blocks_256(values) };
        }
        self.add_nonzero_blocks_portable(values)
    }

    /// [`Self::add_nonzero_blocks`] with AVX-512: blocks of 32 values, the [`LOW_BINS`] lowest
    /// bins counted all at once. Each 32-bit lane holds a 4-bit counter per low bin for each of
    /// its two 16-bit values: a survivor in bin b adds 1 << 4b, looked up in a table of 16
    /// (zeros and higher bins look up 0). The counters take 15 blocks, then move into byte
    /// counters, which take 17 of those. About 13 instructions per 32 values, against 25 per
    /// 16 for the compare per bin in AVX2.
    #[cfg(target_arch = "x86_64")]
    #[target_feature(enable = "avx512f,avx512bw,bmi1,bmi2,lzcnt,popcnt")]
    fn add_nonzero_blocks_512(&mut self, values: &[u16]) -> usize {
        use std::arch::x86_64::*;
        const NIBBLE_BLOCKS: usize = 15;
        const BYTE_ROUNDS: usize = 17;
        const _: () = assert!(LOW_BINS == 8, "eight 4-bit counters per 32-bit lane");
        let full = values.len() / 32 * 32;
        let mut low = [0u32; LOW_BINS];
        let shift = _mm_cvtsi32_si128(self.shift as i32);
        let top = _mm512_set1_epi16((BINS - 1) as i16);
        let (floor, none) = (_mm512_set1_epi16(LOW_BINS as i16 - 1), _mm512_set1_epi16(LOW_BINS as i16));
        // Entry b < 8 is bin b's counter increment; entries 8 to 15 add nothing.
        let increments =
            _mm512_setr_epi32(1, 1 << 4, 1 << 8, 1 << 12, 1 << 16, 1 << 20, 1 << 24, 1 << 28, 0, 0, 0, 0, 0, 0, 0, 0);
        let nibbles = _mm512_set1_epi32(0x0F0F_0F0F);
        // The higher bins of a round's blocks, packed (16 lanes of slack for the last store),
        // then counted one by one.
        let mut packed = [0u32; 32 * NIBBLE_BLOCKS + 16];
        for group in values[..full].chunks(32 * NIBBLE_BLOCKS * BYTE_ROUNDS) {
            // Byte counters: bins 0, 2, 4, 6 and 1, 3, 5, 7 of the even and the odd values.
            let mut bytes = [_mm512_setzero_si512(); 4];
            for round in group.chunks(32 * NIBBLE_BLOCKS) {
                let (mut even, mut odd) = (_mm512_setzero_si512(), _mm512_setzero_si512());
                let (mut n, mut rare_blocks) = (0, 0);
                // One block: `$dense` packs its rare values whether there are any or not (no
                // branch), else only where there are. A macro, so that each loop below has
                // its own copy, and a branching stretch's blocks pay nothing for the other.
                macro_rules! block {
                    ($block:expr, $dense:literal) => {{
                        let block: &[u16] = $block;
                        // SAFETY: a load of the block's 32 values.
                        let v = unsafe { _mm512_loadu_si512(block.as_ptr().cast()) };
                        let bin = _mm512_min_epu16(_mm512_srl_epi16(v, shift), top);
                        let counted = _mm512_mask_cmple_epu16_mask(_mm512_test_epi16_mask(v, v), bin, floor);
                        let index = _mm512_mask_mov_epi16(none, counted, bin);
                        // The table lookup reads the low 4 bits of each 32-bit lane: the even value's.
                        even = _mm512_add_epi32(even, _mm512_permutexvar_epi32(index, increments));
                        odd =
                            _mm512_add_epi32(odd, _mm512_permutexvar_epi32(_mm512_srli_epi32::<16>(index), increments));
                        let rare = _mm512_cmpgt_epi16_mask(bin, floor);
                        if $dense || rare != 0 {
                            rare_blocks += if $dense { (rare != 0) as usize } else { 1 };
                            // Each half's rare bins, widened to 32 bits and compressed to its
                            // front: no branch per survivor (see the AVX2 form). The halves one
                            // by one: an array of the two masks went through memory, and its
                            // load waited on the mask's store (a failed forward).
                            let (lo, hi) = (rare as u16, (rare >> 16) as u16);
                            let mut pack = |m: u16, half: __m512i| {
                                let front = _mm512_maskz_compress_epi32(m, half);
                                // SAFETY: the store writes the 16 lanes of `packed[n..n + 16]`
                                // (n is at most 32 × 14 + 16 here). A mask of none stores zeros
                                // there and counts none.
                                unsafe { _mm512_storeu_si512(packed[n..n + 16].as_mut_ptr().cast(), front) };
                                n += m.count_ones() as usize;
                            };
                            pack(lo, _mm512_cvtepu16_epi32(_mm512_castsi512_si256(bin)));
                            pack(hi, _mm512_cvtepu16_epi32(_mm512_extracti64x4_epi64::<1>(bin)));
                        }
                    }};
                }
                by_density!(self.dense, round.chunks_exact(32), block);
                for &b in &packed[..n] {
                    self.counts[b as usize] += 1;
                }
                self.dense = rare_blocks * DENSE > round.len() / 32;
                for (k, n) in [even, odd].into_iter().enumerate() {
                    bytes[2 * k] = _mm512_add_epi8(bytes[2 * k], _mm512_and_si512(n, nibbles));
                    bytes[2 * k + 1] =
                        _mm512_add_epi8(bytes[2 * k + 1], _mm512_and_si512(_mm512_srli_epi32::<4>(n), nibbles));
                }
            }
            // Byte i of a 32-bit lane counts bin 2i (low nibbles) or 2i + 1 (high ones).
            let (byte, word) = (_mm512_set1_epi32(0x00FF_00FF), _mm512_set1_epi32(0xFFFF));
            for (k, b) in bytes.into_iter().enumerate() {
                let (bytes02, bytes13) = (_mm512_and_si512(b, byte), _mm512_and_si512(_mm512_srli_epi32::<8>(b), byte));
                for (i, v) in [
                    (0, _mm512_and_si512(bytes02, word)),
                    (1, _mm512_and_si512(bytes13, word)),
                    (2, _mm512_srli_epi32::<16>(bytes02)),
                    (3, _mm512_srli_epi32::<16>(bytes13)),
                ] {
                    low[2 * i + k % 2] += _mm512_reduce_add_epi32(v) as u32;
                }
            }
        }
        for (c, l) in self.counts.iter_mut().zip(low) {
            *c += l;
        }
        full
    }

    /// [`Self::add_nonzero_blocks`] in AVX2: blocks of 16 values.
    #[cfg(target_arch = "x86_64")]
    #[target_feature(enable = "avx2,fma,bmi1,bmi2,lzcnt,popcnt")]
    fn add_nonzero_blocks_256(&mut self, values: &[u16]) -> usize {
        use std::arch::x86_64::*;
        // Lane counters are u16 and gain at most one per block.
        const FLUSH: usize = 1 << 15;
        let full = values.len() / 16 * 16;
        let mut low = [0u32; LOW_BINS];
        let mut zeros = 0u32;
        let lane_sum = |v: __m256i| -> u32 {
            let mut lanes = [0u16; 16];
            // SAFETY: this function enables AVX2 and FMA (its caller checked the CPU); the store writes `lanes`.
            unsafe { _mm256_storeu_si256(lanes.as_mut_ptr().cast(), v) };
            lanes.iter().map(|&c| c as u32).sum()
        };
        for part in values[..full].chunks(16 * FLUSH) {
            // SAFETY: this function enables AVX2 and FMA (its caller checked the CPU); each load reads one block of
            // 16 values of `part`, each store writes the 16 lanes of `bins`.
            unsafe {
                let shift = _mm_cvtsi32_si128(self.shift as i32);
                let (zero, top) = (_mm256_setzero_si256(), _mm256_set1_epi16((BINS - 1) as i16));
                let floor = _mm256_set1_epi16(LOW_BINS as i16 - 1);
                let mut zero_lanes = zero;
                let mut low_lanes = [zero; LOW_BINS];
                // The higher bins of a stretch of blocks, packed (8 lanes of slack for the
                // last store), then counted one by one.
                let mut packed = [0u16; 16 * PACK_BLOCKS + 8];
                for stretch in part.chunks(16 * PACK_BLOCKS) {
                    let (mut n, mut rare_blocks) = (0, 0);
                    // One block, each loop below its own copy (as in the AVX-512 form).
                    macro_rules! block {
                        ($block:expr, $dense:literal) => {{
                            let block: &[u16] = $block;
                            let v = _mm256_loadu_si256(block.as_ptr().cast());
                            let bin = _mm256_min_epu16(_mm256_srl_epi16(v, shift), top);
                            // A true compare is -1 in every lane bit: subtracting it counts one.
                            zero_lanes = _mm256_sub_epi16(zero_lanes, _mm256_cmpeq_epi16(v, zero));
                            for (k, c) in low_lanes.iter_mut().enumerate() {
                                *c = _mm256_sub_epi16(*c, _mm256_cmpeq_epi16(bin, _mm256_set1_epi16(k as i16)));
                            }
                            // Bins are at most 1023, so the signed compare is right.
                            let rare = _mm256_cmpgt_epi16(bin, floor);
                            let any = _mm256_testz_si256(rare, rare) == 0;
                            if $dense || any {
                                rare_blocks += if $dense { any as usize } else { 1 };
                                // One mask bit per lane, then each half's rare bins shuffled to
                                // its front: no branch per survivor, which on a detailed frame
                                // (most blocks hold one or two) mispredicted at every block.
                                let (lo, hi) = (_mm256_castsi256_si128(rare), _mm256_extracti128_si256::<1>(rare));
                                let mask = _mm_movemask_epi8(_mm_packs_epi16(lo, hi)) as usize;
                                let halves = [_mm256_castsi256_si128(bin), _mm256_extracti128_si256::<1>(bin)];
                                for (half, m) in halves.into_iter().zip([mask & 0xFF, mask >> 8]) {
                                    let order = _mm_loadu_si128(PACK[m].as_ptr().cast());
                                    _mm_storeu_si128(
                                        packed[n..n + 8].as_mut_ptr().cast(),
                                        _mm_shuffle_epi8(half, order),
                                    );
                                    n += m.count_ones() as usize;
                                }
                            }
                        }};
                    }
                    by_density!(self.dense, stretch.chunks_exact(16), block);
                    for &b in &packed[..n] {
                        self.counts[b as usize] += 1;
                    }
                    self.dense = rare_blocks * DENSE > stretch.len() / 16;
                }
                zeros += lane_sum(zero_lanes);
                for (l, c) in low.iter_mut().zip(low_lanes) {
                    *l += lane_sum(c);
                }
            }
        }
        // Zeros fall in bin 0 too, and are not survivors.
        low[0] -= zeros;
        for (c, l) in self.counts.iter_mut().zip(low) {
            *c += l;
        }
        full
    }

    /// The portable form of [`Self::add_nonzero_blocks`]: a block's non-zero lanes as a bit
    /// mask, each survivor counted into one of four interleaved sub-histograms, so repeated
    /// increments of one bin do not wait on each other.
    fn add_nonzero_blocks_portable(&mut self, values: &[u16]) -> usize {
        let mut sub = [[0u32; BINS]; 4];
        let mut k = 0usize;
        let chunks = values.chunks_exact(16);
        let full = values.len() - chunks.remainder().len();
        for block in chunks {
            let mut mask = block.iter().enumerate().fold(0u32, |m, (i, &v)| m | (((v != 0) as u32) << i));
            while mask != 0 {
                let v = block[mask.trailing_zeros() as usize];
                sub[k & 3][((v >> self.shift) as usize).min(BINS - 1)] += 1;
                k += 1;
                mask &= mask - 1;
            }
        }
        for (i, c) in self.counts.iter_mut().enumerate() {
            *c += sub[0][i] + sub[1][i] + sub[2][i] + sub[3][i];
        }
        full
    }

    /// Sets the counts to the sum of `parts` (same bin width), e.g. the per-band histograms.
    pub fn set_sum(&mut self, parts: &[Histogram]) {
        self.set_sum_of(parts.iter());
    }

    /// [`Self::set_sum`] over histograms held elsewhere (each band's scratch).
    pub fn set_sum_of<'a>(&mut self, parts: impl Iterator<Item = &'a Histogram>) {
        self.clear();
        for part in parts {
            self.merge(part);
        }
    }

    /// Adds the counts of `other` (same bin width).
    pub fn merge(&mut self, other: &Histogram) {
        debug_assert_eq!(self.shift, other.shift);
        for (a, b) in self.counts.iter_mut().zip(other.counts.iter()) {
            *a += b;
        }
    }

    /// The bin counts.
    pub fn counts(&self) -> &[u32] {
        &self.counts[..]
    }

    /// The bin counts, writable (e.g. to fill from a histogram computed elsewhere).
    pub fn counts_mut(&mut self) -> &mut [u32] {
        &mut self.counts[..]
    }

    /// Bin width as a shift.
    pub fn shift(&self) -> u32 {
        self.shift
    }

    /// Total number of values counted.
    pub fn total(&self) -> u64 {
        self.counts.iter().map(|&c| c as u64).sum()
    }

    /// The smallest value `v` such that at least `fraction` of the counts lie in bins below
    /// `v`'s bin: the lower edge of the bin where the cumulative fraction is reached.
    pub fn quantile(&self, fraction: f64) -> u32 {
        let target = (fraction * self.total() as f64).ceil() as u64;
        let mut acc = 0u64;
        for (i, &c) in self.counts.iter().enumerate() {
            acc += c as u64;
            if acc >= target {
                return ((i + 1) as u32) << self.shift;
            }
        }
        (BINS as u32) << self.shift
    }

    /// Lowest value of bin `bin`.
    pub fn bin_start(&self, bin: usize) -> u32 {
        (bin as u32) << self.shift
    }
}

/// Occupied range of `counts`: first and last non-empty bin.
fn occupied(counts: &[u32]) -> Option<(usize, usize)> {
    let lo = counts.iter().position(|&c| c > 0)?;
    let hi = counts.iter().rposition(|&c| c > 0)?;
    Some((lo, hi))
}

/// Otsu's two-class threshold: the last bin of the lower class, maximising the between-class
/// variance. `None` when fewer than two bins are occupied.
pub fn otsu2(counts: &[u32]) -> Option<usize> {
    let (lo, hi) = occupied(counts)?;
    if lo == hi {
        return None;
    }
    let (n, s): (f64, f64) =
        counts.iter().enumerate().fold((0.0, 0.0), |(n, s), (i, &c)| (n + c as f64, s + i as f64 * c as f64));
    let (mut n0, mut s0) = (0.0, 0.0);
    let mut best = (f64::MIN, lo);
    for (t, &c) in counts.iter().enumerate().take(hi).skip(lo) {
        n0 += c as f64;
        s0 += t as f64 * c as f64;
        let (n1, s1) = (n - n0, s - s0);
        // Σ ω_k μ_k² up to constants: S0²/N0 + S1²/N1.
        let v = s0 * s0 / n0 + s1 * s1 / n1;
        if v > best.0 {
            best = (v, t);
        }
    }
    Some(best.1)
}

/// Otsu's three-class thresholds: the last bins (t1, t2) of the lowest and the middle class,
/// t1 < t2, maximising the between-class variance. `None` when fewer than three bins are occupied.
pub fn otsu3(counts: &[u32]) -> Option<(usize, usize)> {
    let (lo, hi) = occupied(counts)?;
    let occupied_bins = counts[lo..=hi].iter().filter(|&&c| c > 0).count();
    if occupied_bins < 3 {
        return None;
    }
    // Cumulative count and first moment over [lo, i].
    let len = hi - lo + 1;
    let mut cn = [0f64; BINS];
    let mut cs = [0f64; BINS];
    let (mut n, mut s) = (0.0, 0.0);
    for i in 0..len {
        n += counts[lo + i] as f64;
        s += (lo + i) as f64 * counts[lo + i] as f64;
        cn[i] = n;
        cs[i] = s;
    }
    let (nt, st) = (n, s);
    let mut best = (f64::MIN, 0usize, 1usize);
    for t1 in 0..len - 2 {
        let (n0, s0) = (cn[t1], cs[t1]);
        if n0 == 0.0 {
            continue;
        }
        let v0 = s0 * s0 / n0;
        for t2 in t1 + 1..len - 1 {
            let (n1, s1) = (cn[t2] - n0, cs[t2] - s0);
            let (n2, s2) = (nt - cn[t2], st - cs[t2]);
            if n1 == 0.0 || n2 == 0.0 {
                continue;
            }
            let v = v0 + s1 * s1 / n1 + s2 * s2 / n2;
            if v > best.0 {
                best = (v, t1, t2);
            }
        }
    }
    Some((lo + best.1, lo + best.2))
}

#[cfg(test)]
mod tests {
    use super::*;

    fn between_class_variance(counts: &[u32], cuts: &[usize]) -> f64 {
        let total: f64 = counts.iter().map(|&c| c as f64).sum();
        let mean: f64 = counts.iter().enumerate().map(|(i, &c)| i as f64 * c as f64).sum::<f64>() / total;
        let mut edges = vec![0usize];
        edges.extend(cuts.iter().map(|c| c + 1));
        edges.push(counts.len());
        edges
            .windows(2)
            .map(|w| {
                let n: f64 = counts[w[0]..w[1]].iter().map(|&c| c as f64).sum();
                if n == 0.0 {
                    return 0.0;
                }
                let m: f64 = (w[0]..w[1]).map(|i| i as f64 * counts[i] as f64).sum::<f64>() / n;
                n / total * (m - mean) * (m - mean)
            })
            .sum()
    }

    fn trimodal() -> Vec<u32> {
        let mut c = vec![0u32; 64];
        for (centre, height) in [(8usize, 900u32), (30, 300), (50, 120)] {
            for (i, v) in c.iter_mut().enumerate() {
                let d = i as f64 - centre as f64;
                *v += (height as f64 * (-d * d / 8.0).exp()) as u32;
            }
        }
        c
    }

    #[test]
    fn otsu3_separates_three_modes() {
        let c = trimodal();
        let (t1, t2) = otsu3(&c).unwrap();
        assert!((12..26).contains(&t1), "t1 {t1}");
        assert!((34..46).contains(&t2), "t2 {t2}");
    }

    #[test]
    fn otsu3_matches_exhaustive_search() {
        let c = trimodal();
        let (t1, t2) = otsu3(&c).unwrap();
        let got = between_class_variance(&c, &[t1, t2]);
        let mut best = 0f64;
        for a in 0..62 {
            for b in a + 1..63 {
                best = best.max(between_class_variance(&c, &[a, b]));
            }
        }
        assert!((got - best).abs() <= 1e-9 * best, "{got} vs {best}");
    }

    #[test]
    fn otsu2_matches_exhaustive_search() {
        let c = trimodal();
        let t = otsu2(&c).unwrap();
        let got = between_class_variance(&c, &[t]);
        let best = (0..63).map(|a| between_class_variance(&c, &[a])).fold(0.0, f64::max);
        assert!((got - best).abs() <= 1e-9 * best);
    }

    #[test]
    fn degenerate_histograms_give_none() {
        let mut c = vec![0u32; 16];
        assert_eq!(otsu3(&c), None);
        c[3] = 10;
        assert_eq!(otsu2(&c), None);
        c[9] = 5;
        assert_eq!(otsu3(&c), None);
        assert_eq!(otsu2(&c), Some(3));
    }

    /// The AVX2 blocks where the CPU has them, else the portable ones again.
    fn avx2_blocks(h: &mut Histogram, values: &[u16]) -> usize {
        #[cfg(target_arch = "x86_64")]
        if crate::avx2() {
            // SAFETY: the CPU has the features `crate::avx2` checks (at run time).
            return unsafe { h.add_nonzero_blocks_256(values) };
        }
        h.add_nonzero_blocks_portable(values)
    }

    /// The AVX-512 blocks where the CPU has them, else the portable ones again.
    fn avx512_blocks(h: &mut Histogram, values: &[u16]) -> usize {
        #[cfg(target_arch = "x86_64")]
        if crate::avx512() {
            // SAFETY: the CPU has AVX-512 F and BW (checked just above).
            return unsafe { h.add_nonzero_blocks_512(values) };
        }
        h.add_nonzero_blocks_portable(values)
    }

    #[test]
    fn add_nonzero_counts_like_add_of_each_nonzero_value() {
        let mut rng = ravs_tests::Rng(77);
        // Runs of zeros, weak values in the low bins, strong ones above, the top bin's
        // overflow, and more blocks than a lane counter holds (65536 x 16 + a remainder).
        let values: Vec<u16> = (0..(1 << 20) + 37)
            .map(|i| match rng.below(10) {
                _ if (i / 40) % 3 == 0 => 0,
                0..=3 => 0,
                4..=7 => rng.below(40) as u16,
                8 => rng.below(5000) as u16,
                _ => u16::MAX - rng.below(3) as u16,
            })
            .collect();
        let mut slow = Histogram::new(2);
        for &v in values.iter().filter(|&&v| v > 0) {
            slow.add(v);
        }
        let mut fast = Histogram::new(2);
        fast.add_nonzero(&values);
        assert_eq!(fast.counts(), slow.counts());
        // Each vectorised form on its own (add_nonzero takes the widest the CPU has).
        type Blocks = fn(&mut Histogram, &[u16]) -> usize;
        let forms: [(&str, Blocks); 3] =
            [("portable", Histogram::add_nonzero_blocks_portable), ("avx2", avx2_blocks), ("avx-512", avx512_blocks)];
        for (form, blocks) in forms {
            let mut h = Histogram::new(2);
            let done = blocks(&mut h, &values);
            for &v in values[done..].iter().filter(|&&v| v != 0) {
                h.add(v);
            }
            assert_eq!(h.counts(), slow.counts(), "{form}");
        }
        assert!(slow.counts()[0] > 0, "values below one bin width land in bin 0");
        assert!(slow.counts()[BINS - 1] > 0, "the top bin takes the overflow");
        // Every form against `add` of each value, on values with no zeros.
        let each_form_counts = |values: &[u16], what: &str| {
            let mut want = Histogram::new(2);
            values.iter().for_each(|&v| want.add(v));
            for (form, blocks) in forms {
                let mut h = Histogram::new(2);
                let done = blocks(&mut h, values);
                values[done..].iter().for_each(|&v| h.add(v));
                assert_eq!(h.counts(), want.counts(), "{what}, {form}");
            }
        };
        // Every lane in a higher bin, block after block: each stretch's (or round's) packed
        // bins fill their buffer.
        let strong: Vec<u16> =
            (0..32 * 15 * 17 * 2 + 16 * PACK_BLOCKS * 3 + 21).map(|i| 40 + (i % 300) as u16).collect();
        each_form_counts(&strong, "all in higher bins");
        // Stretches where every block holds a higher bin, then stretches where few do (one
        // value in 401), again and again: each vector form packs the first without a branch
        // and branches on the second, and switches at every change.
        let mixed: Vec<u16> = (0..40_000)
            .map(|i| match (i / 3000) % 2 {
                0 => 40 + (i % 300) as u16,
                _ if i % 401 == 0 => 500,
                _ => 1 + (i % 20) as u16,
            })
            .collect();
        each_form_counts(&mixed, "dense and sparse stretches in turn");
        #[cfg(target_arch = "x86_64")]
        for (form, blocks, present) in
            [("avx2", avx2_blocks as Blocks, crate::avx2()), ("avx-512", avx512_blocks, crate::avx512())]
        {
            if present {
                let mut h = Histogram::new(2);
                blocks(&mut h, &mixed[..3000]);
                assert!(h.dense, "{form}: a dense stretch sets the hint");
                blocks(&mut h, &mixed[3000..6000]);
                assert!(!h.dense, "{form}: a sparse stretch clears it");
            }
        }
        // Every lane in the same low bin, block after block: each lane counter reaches its
        // limit before it is moved on.
        for bin in [0u16, 1, 7] {
            let same = vec![4 * bin + 1; 32 * 15 * 17 * 3 + 40];
            let mut h = Histogram::new(2);
            h.add_nonzero(&same);
            assert_eq!(h.counts()[bin as usize], same.len() as u32, "all in bin {bin}");
            assert_eq!(h.total(), same.len() as u64);
        }
    }

    #[test]
    fn quantile_is_the_upper_edge_of_the_bin_reaching_the_fraction() {
        let mut h = Histogram::new(2);
        for v in 0..100u16 {
            h.add(v);
        }
        // 70 values are below 70; bin 17 holds 68..71, so its upper edge is 72.
        assert_eq!(h.quantile(0.7), 72);
        assert_eq!(h.total(), 100);
    }
}
