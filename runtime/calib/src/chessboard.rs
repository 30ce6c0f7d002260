//! Finding the chessboard's inner corners in a grey image.
//!
//! 1. Candidates: Harris corners on the lightly smoothed image (the vision pipeline's).
//! 2. X-junctions only: on circles around a candidate the intensity must alternate dark,
//!    light, dark, light (an inner corner), which an outer L-corner or a blob never does.
//! 3. Sub-pixel: the point where every gradient in a small window is orthogonal to the
//!    direction towards it (OpenCV's cornerSubPix criterion), iterated.
//! 4. The grid: from the candidate nearest the centre, neighbours are predicted along the two
//!    lattice directions and matched, growing the grid until it stops; it must be exactly the
//!    board's size.
//! 5. Order: rows along the board's long side when the board's sides differ, the winding of
//!    the model's axes, and the first corner's diagonal square black, so the order (and hence
//!    the board pose) is the same in every view.

use crate::board::Board;
use crate::error::CalibError;
use nalgebra::{Matrix2, Point2, Vector2};
use std::collections::{HashMap, VecDeque};
use vision::{CornerParams, DetectorParams, EdgeDetector, Frame, GreyView};

/// The narrowest reduced image searched.
const COARSE_WIDTH: usize = 320;

/// Finds the `board`'s inner corners in `img` (`width` x `height`, rows packed), ordered row by
/// row as [`Board::corners`]; an error says why the view was not usable.
///
/// A large image is searched first at a reduced size, 1/2, 1/4... (at least [`COARSE_WIDTH`]
/// wide), the corners found there refined in the full image. When the reduced image shows no
/// board (one small in the frame), the next larger size is searched, up to the full image.
pub fn find_chessboard(img: &[u8], width: usize, height: usize, board: &Board) -> Result<Vec<Point2<f64>>, CalibError> {
    if img.len() != width * height {
        return Err(CalibError::NotFound(format!("image: {} bytes for {width}x{height}", img.len())));
    }
    let mut factor = 1;
    while width / (2 * factor) >= COARSE_WIDTH && height / (2 * factor) >= 16 {
        factor *= 2;
    }
    let sample = |p: Point2<f64>| bilinear(img, width, height, p);
    while factor > 1 {
        let (small, w, h) = shrink(img, width, height, factor);
        if let Ok(coarse) = find_at_one_scale(&small, w, h, board) {
            let centre = (factor as f64 - 1.0) / 2.0;
            let fine: Vec<Point2<f64>> = coarse
                .iter()
                .map(|c| {
                    refine(
                        img,
                        width,
                        height,
                        Point2::new(c.x * factor as f64 + centre, c.y * factor as f64 + centre),
                        5,
                    )
                })
                .collect();
            // The refined corners must still be X-junctions, distinct, and in the same order.
            let distinct = fine.iter().enumerate().all(|(i, p)| fine[..i].iter().all(|q| (q - p).norm() > 2.0));
            if distinct && fine.iter().all(|&p| is_inner_corner(&sample, p)) {
                return Ok(fine);
            }
        }
        factor /= 2;
    }
    find_at_one_scale(img, width, height, board)
}

/// `img` reduced by `factor` in both directions, each pixel the rounded mean of its block.
fn shrink(img: &[u8], width: usize, height: usize, factor: usize) -> (Vec<u8>, usize, usize) {
    let (w, h) = (width / factor, height / factor);
    let mut sums = vec![0u32; w];
    let mut out = vec![0u8; w * h];
    let area = (factor * factor) as u32;
    for (y, row) in out.chunks_exact_mut(w).enumerate() {
        sums.fill(0);
        for line in img[y * factor * width..].chunks_exact(width).take(factor) {
            for (s, block) in sums.iter_mut().zip(line.chunks_exact(factor)) {
                *s += block.iter().map(|&v| v as u32).sum::<u32>();
            }
        }
        for (o, s) in row.iter_mut().zip(&sums) {
            *o = ((s + area / 2) / area) as u8;
        }
    }
    (out, w, h)
}

/// The whole search at the image's own size.
fn find_at_one_scale(img: &[u8], width: usize, height: usize, board: &Board) -> Result<Vec<Point2<f64>>, CalibError> {
    let view = GreyView::new(img, width, height, width).map_err(|e| CalibError::NotFound(format!("image: {e}")))?;
    let params = DetectorParams {
        sigma: 1.0,
        chains: false,
        corners: CornerParams {
            window_sigma: 1.5,
            nms_radius: 4,
            quality: 0.01,
            max_corners: 4 * board.cols * board.rows + 64,
            ..CornerParams::default()
        },
        ..DetectorParams::default()
    };
    let mut det = EdgeDetector::new(params, 1).map_err(|e| CalibError::NotFound(e.to_string()))?;
    let features = det.detect(Frame::Grey(view)).map_err(|e| CalibError::NotFound(e.to_string()))?;
    let sample = |p: Point2<f64>| bilinear(img, width, height, p);
    // Refined first: the circle test needs the junction at its centre, where Harris on a
    // blurred, foreshortened corner is not quite.
    let mut candidates: Vec<Point2<f64>> = Vec::new();
    for c in features.corners {
        let p = refine(img, width, height, Point2::new(c.x as f64, c.y as f64), 5);
        if is_inner_corner(&sample, p) && candidates.iter().all(|q| (q - p).norm() > 2.0) {
            candidates.push(p);
        }
    }
    let need = board.cols * board.rows;
    if candidates.len() < need {
        return Err(CalibError::NotFound(format!(
            "{} chessboard corners found, the {}x{} board has {need}",
            candidates.len(),
            board.cols,
            board.rows
        )));
    }
    let grid = grow(&candidates)?;
    order(&grid, &candidates, board, &sample)
}

/// `img` (`w` x `h`, any pixel type) at sub-pixel `p`, bilinearly, clamped to the image.
pub(crate) fn bilinear<T: Copy + Into<f64>>(img: &[T], w: usize, h: usize, p: Point2<f64>) -> f64 {
    let x = p.x.clamp(0.0, (w - 1) as f64 - 1e-9);
    let y = p.y.clamp(0.0, (h - 1) as f64 - 1e-9);
    let (x0, y0) = (x.floor() as usize, y.floor() as usize);
    let (fx, fy) = (x - x0 as f64, y - y0 as f64);
    let at = |xx: usize, yy: usize| img[yy.min(h - 1) * w + xx.min(w - 1)].into();
    (at(x0, y0) * (1.0 - fx) + at(x0 + 1, y0) * fx) * (1.0 - fy)
        + (at(x0, y0 + 1) * (1.0 - fx) + at(x0 + 1, y0 + 1) * fx) * fy
}

/// An X-junction on both circles the search uses (radii 4 and 7 px).
fn is_inner_corner(sample: &impl Fn(Point2<f64>) -> f64, p: Point2<f64>) -> bool {
    [4.0, 7.0].iter().all(|&r| is_x_junction(sample, p, r))
}

/// Four alternations of dark and light on a circle of radius `r` with enough contrast.
fn is_x_junction(sample: &impl Fn(Point2<f64>) -> f64, p: Point2<f64>, r: f64) -> bool {
    const N: usize = 32;
    let v: Vec<f64> = (0..N)
        .map(|k| {
            let a = std::f64::consts::TAU * k as f64 / N as f64;
            sample(p + Vector2::new(a.cos(), a.sin()) * r)
        })
        .collect();
    let (lo, hi) = v.iter().fold((f64::MAX, f64::MIN), |(l, h), &x| (l.min(x), h.max(x)));
    if hi - lo < 20.0 {
        return false;
    }
    // Classes with a dead band, so noise on a narrow (foreshortened) sector adds no flips.
    let (dark, light) = (lo + 0.35 * (hi - lo), lo + 0.65 * (hi - lo));
    let classes: Vec<bool> = v.iter().filter(|&&x| x <= dark || x >= light).map(|&x| x >= light).collect();
    let n = classes.len();
    n >= N / 2 && (0..n).filter(|&k| classes[k] != classes[(k + 1) % n]).count() == 4
}

/// Largest refinement window half-width.
pub(crate) const MAX_HALF: usize = 24;

/// cornerSubPix: q = (Σ g gᵀ)⁻¹ Σ g gᵀ p over a window around q, iterated. Every window
/// point is q plus whole pixels, so one patch of the image sampled at q's sub-pixel offset
/// gives all the central differences.
fn refine(img: &[u8], w: usize, h: usize, start: Point2<f64>, half: i32) -> Point2<f64> {
    refine_with(&|p| bilinear(img, w, h, p), start, half)
}

/// [`refine`] over any image, given as its bilinear `sample`r.
pub(crate) fn refine_with(sample: &impl Fn(Point2<f64>) -> f64, start: Point2<f64>, half: i32) -> Point2<f64> {
    let half = half.clamp(1, MAX_HALF as i32);
    const SIDE: usize = 2 * MAX_HALF + 3;
    let side = 2 * half as usize + 3;
    let mut weights = [0.0; SIDE * SIDE];
    let spread = 2.0 * (half as f64 / 1.5).powi(2);
    for dy in -half..=half {
        for dx in -half..=half {
            weights[(dy + half) as usize * SIDE + (dx + half) as usize] = (-(dx * dx + dy * dy) as f64 / spread).exp();
        }
    }
    let mut patch = [0.0; SIDE * SIDE];
    let mut q = start;
    for _ in 0..20 {
        let r = half + 1;
        for (k, v) in patch.chunks_exact_mut(SIDE).take(side).enumerate() {
            for (l, p) in v.iter_mut().take(side).enumerate() {
                *p = sample(q + Vector2::new(l as f64 - r as f64, k as f64 - r as f64));
            }
        }
        let at = |dx: i32, dy: i32| patch[(dy + r) as usize * SIDE + (dx + r) as usize];
        let (mut a, mut b) = (Matrix2::<f64>::zeros(), Vector2::<f64>::zeros());
        for dy in -half..=half {
            for dx in -half..=half {
                // Skip the centre, where the gradient of an X-junction is ill-defined.
                if dx.abs() <= 1 && dy.abs() <= 1 {
                    continue;
                }
                let p = q + Vector2::new(dx as f64, dy as f64);
                let g = Vector2::new(at(dx + 1, dy) - at(dx - 1, dy), at(dx, dy + 1) - at(dx, dy - 1)) * 0.5;
                let ggt = g * g.transpose() * weights[(dy + half) as usize * SIDE + (dx + half) as usize];
                a += ggt;
                b += ggt * p.coords;
            }
        }
        let Some(inv) = a.try_inverse() else { return q };
        let next = Point2::from(inv * b);
        let moved = (next - q).norm();
        if !next.x.is_finite() || (next - start).norm() > half as f64 {
            return start;
        }
        q = next;
        if moved < 1e-3 {
            break;
        }
    }
    q
}

/// Grows a lattice over the candidates: (i, j) -> candidate index.
fn grow(c: &[Point2<f64>]) -> Result<HashMap<(i32, i32), usize>, CalibError> {
    let centre = c.iter().fold(Vector2::zeros(), |s, p| s + p.coords) / c.len() as f64;
    let seed = (0..c.len())
        .min_by(|&a, &b| (c[a].coords - centre).norm().total_cmp(&(c[b].coords - centre).norm()))
        .expect("candidates");
    let mut near: Vec<usize> = (0..c.len()).filter(|&k| k != seed).collect();
    near.sort_by(|&a, &b| (c[a] - c[seed]).norm().total_cmp(&(c[b] - c[seed]).norm()));
    let u = c[near[0]] - c[seed];
    let v = near
        .iter()
        .map(|&k| c[k] - c[seed])
        .find(|d| (d.normalize().dot(&u.normalize())).abs() < 0.5)
        .ok_or_else(|| CalibError::NotFound("no second lattice direction around the board's centre".into()))?;
    let mut grid: HashMap<(i32, i32), usize> = HashMap::new();
    let mut used = vec![false; c.len()];
    grid.insert((0, 0), seed);
    used[seed] = true;
    let mut queue = VecDeque::from([(0, 0)]);
    while let Some((i, j)) = queue.pop_front() {
        for (di, dj) in [(1, 0), (-1, 0), (0, 1), (0, -1)] {
            let key = (i + di, j + dj);
            if grid.contains_key(&key) {
                continue;
            }
            let here = c[grid[&(i, j)]];
            // The step: from the neighbour behind when there is one (perspective bends it).
            let step = match grid.get(&(i - di, j - dj)) {
                Some(&back) => here - c[back],
                None => u * di as f64 + v * dj as f64,
            };
            let predicted = here + step;
            let tolerance = 0.3 * step.norm();
            let best = (0..c.len())
                .filter(|&k| !used[k])
                .min_by(|&a, &b| (c[a] - predicted).norm().total_cmp(&(c[b] - predicted).norm()));
            if let Some(k) = best.filter(|&k| (c[k] - predicted).norm() < tolerance) {
                grid.insert(key, k);
                used[k] = true;
                queue.push_back(key);
            }
        }
    }
    Ok(grid)
}

fn order(
    grid: &HashMap<(i32, i32), usize>,
    c: &[Point2<f64>],
    board: &Board,
    sample: &impl Fn(Point2<f64>) -> f64,
) -> Result<Vec<Point2<f64>>, CalibError> {
    let (imin, imax) = grid.keys().fold((i32::MAX, i32::MIN), |(a, b), k| (a.min(k.0), b.max(k.0)));
    let (jmin, jmax) = grid.keys().fold((i32::MAX, i32::MIN), |(a, b), k| (a.min(k.1), b.max(k.1)));
    let (ni, nj) = ((imax - imin + 1) as usize, (jmax - jmin + 1) as usize);
    let fits = |a: usize, b: usize| (a == board.cols && b == board.rows) || (a == board.rows && b == board.cols);
    if !fits(ni, nj) || grid.len() != ni * nj {
        return Err(CalibError::NotFound(format!(
            "found a {ni}x{nj} grid of {} corners, the board is {}x{}",
            grid.len(),
            board.cols,
            board.rows
        )));
    }
    let at = |i: i32, j: i32| c[grid[&(i, j)]];
    // Every way to lay the board's (column, row) onto the lattice: axes swapped or not, each
    // direction either way.
    for swap in [false, true] {
        let (ncol, nrow) = if swap { (nj, ni) } else { (ni, nj) };
        if ncol != board.cols || nrow != board.rows {
            continue;
        }
        for (sc, sr) in [(1, 1), (-1, 1), (1, -1), (-1, -1)] {
            let key = |col: usize, row: usize| {
                let (a, b) = (
                    if sc > 0 { col as i32 } else { (ncol - 1 - col) as i32 },
                    if sr > 0 { row as i32 } else { (nrow - 1 - row) as i32 },
                );
                if swap { (imin + b, jmin + a) } else { (imin + a, jmin + b) }
            };
            let p = |col, row| {
                let (i, j) = key(col, row);
                at(i, j)
            };
            let (o, u, v) = (p(0, 0), p(1, 0) - p(0, 0), p(0, 1) - p(0, 0));
            // The model's x, y axes keep their winding in the image (the board seen from
            // its front) ...
            if u.x * v.y - u.y * v.x <= 0.0 {
                continue;
            }
            // ... and the first corner's diagonal squares are the black ones.
            let dark = sample(o - (u + v) * 0.5) + sample(o + (u + v) * 0.5);
            let light = sample(o + (u - v) * 0.5) + sample(o - (u - v) * 0.5);
            if dark < light {
                return Ok((0..board.rows)
                    .flat_map(|row| (0..board.cols).map(move |col| (col, row)))
                    .map(|(col, row)| p(col, row))
                    .collect());
            }
        }
    }
    Err(CalibError::NotFound(
        "the corner grid has the board's size but no ordering matches its colours (mirrored or not a chessboard)"
            .into(),
    ))
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::synthetic::render_view;
    use nalgebra::{Isometry3, Point3, Translation3, UnitQuaternion, Vector3};
    use scene::Lighting;
    use servo::PinholeCamera;

    /// A 1280x960 view of the 9x6 board, `distance` m away, and its corners' true pixels.
    fn view(distance: f64) -> (Vec<u8>, Vec<Point2<f64>>) {
        let camera = PinholeCamera { k1: -0.1, ..PinholeCamera::ideal(1000.0, 1000.0, 639.5, 479.5).unwrap() };
        let board = Board::new(9, 6, 0.025).unwrap();
        let centre = Vector3::new(4.0 * 0.025, 2.5 * 0.025, 0.0);
        let rot = UnitQuaternion::from_scaled_axis(Vector3::new(0.3, -0.2, 0.1));
        let pose = Isometry3::from_parts(Translation3::from(Vector3::new(0.01, -0.01, distance) - rot * centre), rot);
        let lighting = Lighting { gradient: 0.3, noise_sigma: 2.0, seed: 3, ..Lighting::default() };
        let img = render_view(camera, 1280, 960, &board, &pose, lighting, 0.8).unwrap();
        let truth =
            board.corners().iter().map(|m| camera.project(&(pose * Point3::new(m.x, m.y, 0.0))).unwrap()).collect();
        (img, truth)
    }

    fn worst(found: &[Point2<f64>], truth: &[Point2<f64>]) -> f64 {
        found.iter().zip(truth).map(|(a, b)| (a - b).norm()).fold(0.0, f64::max)
    }

    #[test]
    fn a_large_view_is_found_reduced_and_refined_at_full_size() {
        let board = Board::new(9, 6, 0.025).unwrap();
        let (img, truth) = view(0.4);
        let (small, w, h) = shrink(&img, 1280, 960, 4);
        assert!(find_at_one_scale(&small, w, h, &board).is_ok(), "the quarter-size image shows the board");
        let full = find_at_one_scale(&img, 1280, 960, &board).unwrap();
        let found = find_chessboard(&img, 1280, 960, &board).unwrap();
        assert!(worst(&found, &truth) < 0.5, "{}", worst(&found, &truth));
        // Refined in the full image, the corners are those of a full-size search.
        assert!(worst(&found, &full) < 0.01, "{}", worst(&found, &full));
    }

    #[test]
    fn a_board_too_small_for_the_reduced_image_is_found_at_full_size() {
        let board = Board::new(9, 6, 0.025).unwrap();
        // Squares of about 14 px: 7 px at half size, too small for the X-junction circles.
        let (img, truth) = view(1.8);
        let (small, w, h) = shrink(&img, 1280, 960, 2);
        assert!(find_at_one_scale(&small, w, h, &board).is_err(), "the half-size image should not show the board");
        let found = find_chessboard(&img, 1280, 960, &board).unwrap();
        assert!(worst(&found, &truth) < 0.5, "{}", worst(&found, &truth));
    }

    #[test]
    fn shrinking_averages_blocks() {
        let img: Vec<u8> = (0..16).map(|v| v as u8 * 10).collect();
        assert_eq!(shrink(&img, 4, 4, 2), (vec![25, 45, 105, 125], 2, 2));
    }
}
