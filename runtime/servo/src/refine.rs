//! Corners of a polygonal target refined from its edges: each side's line is fitted (total
//! least squares) to the edge points along it, away from the corners, and adjacent lines are
//! intersected. A corner detector's response peaks inside the corner (by about its window's
//! size, more with more blur), while a straight edge's gradient peak sits on the edge itself:
//! the intersection has no such bias, so the servo converges to the pose asked for, not to one
//! a little closer. Nothing allocates: each side is one pass over the points.

use nalgebra::{Point2, Vector2};

/// How the edge points of a side are chosen.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct RefineParams {
    /// Largest distance of a point from the side's line through the detected corners, px.
    pub band_px: f64,
    /// Points closer than this fraction of the side's length to either end are left out
    /// (the corner's rounding).
    pub trim: f64,
    /// Fewest points a side needs for its line.
    pub min_points: usize,
}

impl Default for RefineParams {
    fn default() -> Self {
        Self { band_px: 3.0, trim: 0.15, min_points: 8 }
    }
}

/// A line as a point on it and a unit direction.
#[derive(Clone, Copy, Debug, PartialEq)]
struct Line {
    point: Point2<f64>,
    direction: Vector2<f64>,
}

/// The line fitted to the points of `points` near the segment `a`-`b` (see [`RefineParams`]);
/// None when too few lie there.
fn side_line(a: Point2<f64>, b: Point2<f64>, points: &[Point2<f64>], p: &RefineParams) -> Option<Line> {
    let along = b - a;
    let length = along.norm();
    if length.is_nan() || length <= 1.0 {
        return None;
    }
    let u = along / length;
    let normal = Vector2::new(-u.y, u.x);
    let (mut n, mut sx, mut sy, mut sxx, mut sxy, mut syy) = (0usize, 0.0, 0.0, 0.0, 0.0, 0.0);
    for q in points {
        let d = q - a;
        let t = d.dot(&u) / length;
        if t < p.trim || t > 1.0 - p.trim || d.dot(&normal).abs() > p.band_px {
            continue;
        }
        // Sums relative to `a`: the covariance stays well conditioned far from the origin.
        n += 1;
        sx += d.x;
        sy += d.y;
        sxx += d.x * d.x;
        sxy += d.x * d.y;
        syy += d.y * d.y;
    }
    if n < p.min_points {
        return None;
    }
    let k = n as f64;
    let (mx, my) = (sx / k, sy / k);
    let (cxx, cxy, cyy) = (sxx / k - mx * mx, sxy / k - mx * my, syy / k - my * my);
    // The principal direction of the 2x2 covariance.
    let angle = 0.5 * (2.0 * cxy).atan2(cxx - cyy);
    let direction = Vector2::new(angle.cos(), angle.sin());
    Some(Line { point: a + Vector2::new(mx, my), direction })
}

/// Where two lines cross; None when they are (nearly) parallel.
fn intersect(l: &Line, m: &Line) -> Option<Point2<f64>> {
    let cross = l.direction.perp(&m.direction);
    if cross.abs() < 1e-6 {
        return None;
    }
    let t = (m.point - l.point).perp(&m.direction) / cross;
    Some(l.point + l.direction * t)
}

/// Refines the corners of a convex polygon, given in order around it, in place from `points`
/// (the edge points of the frame). A corner moves only when both its sides have a line and
/// the new corner is within `max_shift_px` of the detected one; how many moved is returned.
///
/// ```
/// use nalgebra::Point2;
/// use servo::refine::{refine_corners, RefineParams};
/// // A 100 px square whose detected corners sit 2 px inside the true ones.
/// let mut edge = Vec::new();
/// for i in 0..=100 {
///     let t = i as f64;
///     edge.extend([Point2::new(t, 0.0), Point2::new(100.0, t), Point2::new(t, 100.0), Point2::new(0.0, t)]);
/// }
/// let mut corners = [Point2::new(2.0, 2.0), Point2::new(98.0, 2.0), Point2::new(98.0, 98.0), Point2::new(2.0, 98.0)];
/// assert_eq!(refine_corners(&mut corners, &edge, &RefineParams::default(), 5.0), 4);
/// assert!((corners[2] - Point2::new(100.0, 100.0)).norm() < 1e-9);
/// ```
pub fn refine_corners(
    corners: &mut [Point2<f64>],
    points: &[Point2<f64>],
    p: &RefineParams,
    max_shift_px: f64,
) -> usize {
    const MAX: usize = 16;
    let n = corners.len();
    if !(3..=MAX).contains(&n) {
        return 0;
    }
    let mut lines = [None; MAX];
    for i in 0..n {
        lines[i] = side_line(corners[i], corners[(i + 1) % n], points, p);
    }
    let mut moved = 0;
    for i in 0..n {
        // Corner i joins side i-1 (from the corner before) and side i.
        let (before, after) = (lines[(i + n - 1) % n], lines[i]);
        if let (Some(l), Some(m)) = (before, after)
            && let Some(c) = intersect(&l, &m)
            && (c - corners[i]).norm() <= max_shift_px
        {
            corners[i] = c;
            moved += 1;
        }
    }
    moved
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Edge points of a rotated square of side `s` around `c`, with `noise` px of jitter.
    fn square(c: Point2<f64>, s: f64, angle: f64, noise: f64, seed: u64) -> (Vec<Point2<f64>>, [Point2<f64>; 4]) {
        let (cs, sn) = (angle.cos(), angle.sin());
        let at = |x: f64, y: f64| c + Vector2::new(cs * x - sn * y, sn * x + cs * y);
        let h = s / 2.0;
        let corners = [at(-h, -h), at(h, -h), at(h, h), at(-h, h)];
        let mut state = seed;
        let mut jitter = || {
            state ^= state << 13;
            state ^= state >> 7;
            state ^= state << 17;
            ((state >> 11) as f64 / (1u64 << 53) as f64 - 0.5) * 2.0 * noise
        };
        let mut pts = Vec::new();
        for k in 0..4 {
            let (a, b) = (corners[k], corners[(k + 1) % 4]);
            for i in 0..=(s as usize) {
                let t = i as f64 / s;
                pts.push(a + (b - a) * t + Vector2::new(jitter(), jitter()));
            }
        }
        // Clutter far from the sides is not taken.
        pts.extend((0..50).map(|i| Point2::new(500.0 + i as f64, 500.0)));
        (pts, corners)
    }

    #[test]
    fn inward_corners_move_onto_the_intersection_of_the_sides() {
        let (pts, truth) = square(Point2::new(320.0, 240.0), 180.0, 0.3, 0.2, 7);
        let centre = Point2::new(320.0, 240.0);
        // Detected 1.5 px inside, along the diagonals.
        let mut corners = truth.map(|t| t + (centre - t).normalize() * 1.5);
        assert_eq!(refine_corners(&mut corners, &pts, &RefineParams::default(), 5.0), 4);
        for (c, t) in corners.iter().zip(&truth) {
            assert!((c - t).norm() < 0.1, "{c} against {t}");
        }
    }

    #[test]
    fn a_side_without_points_leaves_its_corners_alone() {
        let (pts, truth) = square(Point2::new(320.0, 240.0), 180.0, 0.0, 0.0, 1);
        let kept: Vec<_> = pts.into_iter().filter(|p| p.y > truth[0].y + 1.0).collect();
        let mut corners = truth.map(|t| t + Vector2::new(0.5, 0.5));
        let before = corners;
        // The top side (corners 0 and 1) has no points: only corners 2 and 3 move.
        assert_eq!(refine_corners(&mut corners, &kept, &RefineParams::default(), 5.0), 2);
        assert_eq!((corners[0], corners[1]), (before[0], before[1]));
        assert!((corners[2] - truth[2]).norm() < 1e-9 && (corners[3] - truth[3]).norm() < 1e-9);
        // Too far a shift is not taken either.
        let mut far = truth.map(|t| t + Vector2::new(0.5, 0.5));
        assert_eq!(refine_corners(&mut far, &kept, &RefineParams::default(), 0.1), 0);
    }
}
