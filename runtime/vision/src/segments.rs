//! Segment maxima of magnitude rows: the maximum of each [`SEGMENT`] columns, which the fused
//! pass makes once and both the Harris tile bounds and the hysteresis seed search read.

/// Columns of one segment of the magnitude maxima the tile bounds are built from.
pub const SEGMENT: usize = 16;

/// The maximum of each [`SEGMENT`] columns of one magnitude row (the last segment may be
/// shorter). Inlined, so that it takes the instruction set of the fused pass's form that
/// calls it (`pmaxuw` needs SSE4.1; AVX2 takes 16 lanes at once).
#[inline(always)]
pub fn segment_maxima(mag: &[u16], out: &mut [u16]) {
    // Whole segments as fixed-size arrays, whose maximum vectorises.
    let whole = mag.chunks_exact(SEGMENT);
    let rest = whole.remainder();
    let n = whole.len();
    for (o, seg) in out.iter_mut().zip(whole) {
        let seg: &[u16; SEGMENT] = seg.try_into().expect("SEGMENT values");
        *o = seg.iter().fold(0, |a, &v| a.max(v));
    }
    if !rest.is_empty() {
        out[n] = rest.iter().fold(0, |a, &v| a.max(v));
    }
}
