//! Sub-pixel peaks: where a sampled maximum really lies, from its two neighbours (the edge
//! points of the chains, the corners of Harris).

/// Offset in [-0.5, 0.5] of the peak of the parabola through (-1, a), (0, b), (1, c).
#[inline]
pub fn parabola_peak(a: f32, b: f32, c: f32) -> f32 {
    let d = a - 2.0 * b + c;
    if d >= 0.0 {
        return 0.0;
    }
    (0.5 * (a - c) / d).clamp(-0.5, 0.5)
}
