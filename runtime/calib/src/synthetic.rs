//! Rendered chessboard views with known truth: the board drawn by [`scene`] through a camera
//! with distortion, blurred, with a lighting gradient and sensor noise.

use crate::board::Board;
use nalgebra::{Isometry3, Point2, Point3, Translation3, UnitQuaternion, Vector3};
use rand::RngExt;
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use rand_distr::{Distribution, Normal};
use scene::{Lighting, Renderer, SceneError, Target};
use servo::PinholeCamera;

/// The board's black squares as a target: square (i, j) of the (cols+1) x (rows+1) squares
/// spans [(i−1)s, is] x [(j−1)s, js] and is black when i + j is even, so the square outside
/// the first inner corner is black.
pub fn board_target(board: &Board) -> Result<Target, SceneError> {
    let s = board.square;
    let mut squares = Vec::new();
    for j in 0..=board.rows {
        for i in 0..=board.cols {
            if (i + j) % 2 == 0 {
                let (x0, y0) = ((i as f64 - 1.0) * s, (j as f64 - 1.0) * s);
                squares.push(vec![
                    Point2::new(x0, y0),
                    Point2::new(x0 + s, y0),
                    Point2::new(x0 + s, y0 + s),
                    Point2::new(x0, y0 + s),
                ]);
            }
        }
    }
    // Squares touch only at corners, so the even-odd rule of the target inks each once.
    Target::new(squares)
}

/// Renders the board at pose `c_t_b` (board in camera frame); `blur` is a Gaussian σ in px.
pub fn render_view(
    camera: PinholeCamera,
    width: usize,
    height: usize,
    board: &Board,
    c_t_b: &Isometry3<f64>,
    lighting: Lighting,
    blur: f64,
) -> Result<Vec<u8>, SceneError> {
    let target = board_target(board)?;
    let mut r = Renderer::new(camera, width, height, Lighting { noise_sigma: 0.0, ..lighting })?;
    let mut img = vec![0u8; width * height];
    r.render(&target, c_t_b, &mut img);
    let mut f: Vec<f64> = img.iter().map(|&v| v as f64).collect();
    if blur > 0.0 {
        gaussian(&mut f, width, height, blur);
    }
    // Noise after the blur, as a sensor adds it.
    let mut rng = ChaCha8Rng::seed_from_u64(lighting.seed);
    let normal = Normal::new(0.0, lighting.noise_sigma.max(0.0)).map_err(|_| SceneError::Bad {
        name: "noise_sigma".into(),
        value: lighting.noise_sigma.to_string(),
        expected: "a standard deviation >= 0",
    })?;
    Ok(f.iter().map(|&v| (v + normal.sample(&mut rng)).round().clamp(0.0, 255.0) as u8).collect())
}

fn gaussian(f: &mut [f64], w: usize, h: usize, sigma: f64) {
    let r = (3.0 * sigma).ceil() as isize;
    let k: Vec<f64> = (-r..=r).map(|i| (-(i * i) as f64 / (2.0 * sigma * sigma)).exp()).collect();
    let sum: f64 = k.iter().sum();
    let k: Vec<f64> = k.iter().map(|v| v / sum).collect();
    let mut tmp = vec![0.0; f.len()];
    for y in 0..h {
        for x in 0..w {
            tmp[y * w + x] = (-r..=r)
                .map(|i| f[y * w + (x as isize + i).clamp(0, w as isize - 1) as usize] * k[(i + r) as usize])
                .sum();
        }
    }
    for y in 0..h {
        for x in 0..w {
            f[y * w + x] = (-r..=r)
                .map(|i| tmp[(y as isize + i).clamp(0, h as isize - 1) as usize * w + x] * k[(i + r) as usize])
                .sum();
        }
    }
}

/// `count` board poses (in the camera frame) from a seeded spread of tilts and distances, each
/// keeping every inner corner at least `margin` px inside the `width` x `height` image.
pub fn sample_board_poses(
    camera: &PinholeCamera,
    board: &Board,
    width: f64,
    height: f64,
    count: usize,
    margin: f64,
    seed: u64,
) -> Vec<Isometry3<f64>> {
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let mut unit = move || rng.random::<f64>();
    let plane = board.corners();
    let centre =
        Vector3::new((board.cols - 1) as f64 * board.square / 2.0, (board.rows - 1) as f64 * board.square / 2.0, 0.0);
    // Distances where the board spans about half the image.
    let extent = (board.cols as f64 * board.square).max(board.rows as f64 * board.square);
    let near = camera.fx * extent / (0.9 * width);
    let mut poses = Vec::new();
    for _ in 0..100_000 {
        if poses.len() == count {
            break;
        }
        let tilt = Vector3::new(unit() - 0.5, unit() - 0.5, (unit() - 0.5) * 0.6) * 1.2;
        let rot = UnitQuaternion::from_scaled_axis(tilt);
        let t =
            Vector3::new((unit() - 0.5) * 0.3 * extent, (unit() - 0.5) * 0.25 * extent, near * (1.0 + unit() * 0.9))
                - rot * centre;
        let pose = Isometry3::from_parts(Translation3::from(t), rot);
        let inside = plane.iter().all(|m| {
            camera
                .project(&(pose * Point3::new(m.x, m.y, 0.0)))
                .is_some_and(|p| p.x > margin && p.y > margin && p.x < width - margin && p.y < height - margin)
        });
        if inside {
            poses.push(pose);
        }
    }
    poses
}
