//! The planar target: polygons in the plane z = 0 of the target frame; their vertices are the
//! feature points a servo task uses.

use nalgebra::{Point2, Point3};
use thiserror::Error;

/// Why a target or a renderer was refused.
#[derive(Debug, Error, Clone, PartialEq)]
pub enum SceneError {
    /// A parameter out of its range.
    #[error("`{name}` = {value}: expected {expected}")]
    Bad {
        /// The parameter.
        name: String,
        /// Its value.
        value: String,
        /// What it must be.
        expected: &'static str,
    },
}

pub(crate) fn bad(name: impl Into<String>, value: impl std::fmt::Display, expected: &'static str) -> SceneError {
    SceneError::Bad { name: name.into(), value: value.to_string(), expected }
}

/// Dark polygons on a light plane.
#[derive(Clone, Debug, PartialEq)]
pub struct Target {
    polygons: Vec<Vec<Point2<f64>>>,
    /// Bounding box of each polygon: (min x, min y, max x, max y).
    boxes: Vec<[f64; 4]>,
    /// Every polygon's edges, for the coverage of a pixel.
    edges: Vec<Edge>,
    /// Grey level of the polygons.
    pub ink: u8,
    /// Grey level of the plane around them.
    pub paper: u8,
}

impl Target {
    /// One convex or simple polygon (vertices in metres, in order); at least three vertices,
    /// finite, no two equal, and a non-zero area.
    pub fn polygon(vertices: Vec<Point2<f64>>) -> Result<Self, SceneError> {
        Self::new(vec![vertices])
    }

    /// A square of `side` metres centred on the origin, vertices counter-clockwise seen from +z
    /// starting at (−s/2, −s/2): ViSP's four-point target when `side` is 0.2.
    pub fn square(side: f64) -> Result<Self, SceneError> {
        if !(side.is_finite() && side > 0.0) {
            return Err(bad("side", side, "a positive length in metres"));
        }
        let h = side / 2.0;
        Self::polygon(vec![Point2::new(-h, -h), Point2::new(h, -h), Point2::new(h, h), Point2::new(-h, h)])
    }

    /// Several polygons, each checked as [`Target::polygon`] does.
    pub fn new(polygons: Vec<Vec<Point2<f64>>>) -> Result<Self, SceneError> {
        if polygons.is_empty() {
            return Err(bad("polygons", 0, "at least one polygon"));
        }
        for (i, p) in polygons.iter().enumerate() {
            if p.len() < 3 {
                return Err(bad(format!("polygon {}", i + 1), format!("{} vertices", p.len()), "at least 3 vertices"));
            }
            if let Some(v) = p.iter().find(|v| !(v.x.is_finite() && v.y.is_finite())) {
                return Err(bad(
                    format!("polygon {} vertex", i + 1),
                    format!("({}, {})", v.x, v.y),
                    "finite coordinates",
                ));
            }
            if signed_area(p).abs() < 1e-12 {
                return Err(bad(
                    format!("polygon {} area", i + 1),
                    signed_area(p).abs(),
                    "a polygon with a non-zero area",
                ));
            }
            for (a, va) in p.iter().enumerate() {
                if p[a + 1..].iter().any(|vb| (va - vb).norm() < 1e-9) {
                    return Err(bad(
                        format!("polygon {} vertex {}", i + 1, a + 1),
                        format!("({}, {})", va.x, va.y),
                        "distinct vertices",
                    ));
                }
            }
        }
        let boxes = polygons
            .iter()
            .map(|p| {
                p.iter().fold([f64::MAX, f64::MAX, f64::MIN, f64::MIN], |b, v| {
                    [b[0].min(v.x), b[1].min(v.y), b[2].max(v.x), b[3].max(v.y)]
                })
            })
            .collect();
        let edges = polygons
            .iter()
            .flat_map(|p| p.iter().zip(p.iter().cycle().skip(1)))
            .map(|(&a, &b)| Edge {
                a,
                b,
                bounds: [a.x.min(b.x), a.y.min(b.y), a.x.max(b.x), a.y.max(b.y)],
                slope: (b.x - a.x) / (b.y - a.y),
            })
            .collect();
        Ok(Self { polygons, boxes, edges, ink: 30, paper: 210 })
    }

    /// The polygons.
    pub fn polygons(&self) -> &[Vec<Point2<f64>>] {
        &self.polygons
    }

    /// The feature points: every vertex, polygon by polygon, in the target frame (z = 0).
    pub fn points(&self) -> Vec<Point3<f64>> {
        self.polygons.iter().flatten().map(|v| Point3::new(v.x, v.y, 0.0)).collect()
    }

    /// The box [min x, min y, max x, max y] holding every polygon, in the target plane.
    pub fn bounds(&self) -> [f64; 4] {
        self.boxes.iter().fold([f64::MAX, f64::MAX, f64::MIN, f64::MIN], |b, v| {
            [b[0].min(v[0]), b[1].min(v[1]), b[2].max(v[2]), b[3].max(v[3])]
        })
    }

    /// Whether the plane point (x, y) is inked (even-odd rule over all polygons).
    pub fn inked(&self, x: f64, y: f64) -> bool {
        let mut edges = &self.edges[..];
        let mut inside = false;
        for (p, b) in self.polygons.iter().zip(&self.boxes) {
            let own;
            (own, edges) = edges.split_at(p.len());
            if x >= b[0] && y >= b[1] && x <= b[2] && y <= b[3] {
                // Crossing number: a ray towards +x crosses the boundary an odd number of
                // times inside. Without branches on the point: which side of an edge a
                // pixel corner lies on is as good as random to the branch predictor.
                inside ^= own
                    .iter()
                    .fold(false, |c, e| c ^ (((e.a.y > y) != (e.b.y > y)) & (x < e.a.x + (y - e.a.y) * e.slope)));
            }
        }
        inside
    }
}

/// Twice the signed area over two: positive for counter-clockwise vertices.
pub(crate) fn signed_area(p: &[Point2<f64>]) -> f64 {
    let n = p.len();
    (0..n).map(|i| p[i].x * p[(i + 1) % n].y - p[(i + 1) % n].x * p[i].y).sum::<f64>() / 2.0
}

/// One polygon edge with its bounding box, for the coverage of a pixel.
#[derive(Clone, Debug, PartialEq)]
struct Edge {
    a: Point2<f64>,
    b: Point2<f64>,
    /// min x, min y, max x, max y.
    bounds: [f64; 4],
    /// dx/dy, for where a horizontal line crosses it.
    slope: f64,
}

impl Target {
    /// The fraction of a pixel that is inked, from its footprint on the plane (corners `tl`,
    /// `tr`, `bl`, `br`). Where one polygon edge crosses the footprint from side to side (nearly
    /// every pixel on an edge), it is the exact share of the footprint's quadrilateral on the
    /// edge's inked side; where a vertex or several edges are in it, the share of n x n samples
    /// ([`Target::inked_samples`]).
    pub(crate) fn coverage(&self, corners: [Point2<f64>; 4], n: usize) -> f64 {
        let [tl, tr, bl, br] = corners;
        let sampled = || self.inked_samples(corners, n) as f64 / (n * n) as f64;
        let lo = (tl.x.min(tr.x).min(bl.x).min(br.x), tl.y.min(tr.y).min(bl.y).min(br.y));
        let hi = (tl.x.max(tr.x).max(bl.x).max(br.x), tl.y.max(tr.y).max(bl.y).max(br.y));
        // The footprint in order around it, and each corner's side of the splitting edge.
        let quad = [tl, tr, br, bl];
        let mut split: Option<[f64; 4]> = None;
        for e in &self.edges {
            let b = &e.bounds;
            if b[0] > hi.0 || b[2] < lo.0 || b[1] > hi.1 || b[3] < lo.1 {
                continue;
            }
            let d = e.b - e.a;
            let f = quad.map(|p| d.perp(&(p - e.a)));
            if f.iter().all(|&v| v > 0.0) || f.iter().all(|&v| v <= 0.0) {
                // Its line misses the footprint.
                continue;
            }
            // Its line stands for it only where the edge runs past the footprint at both ends.
            let along = quad.map(|p| (p - e.a).dot(&d));
            if split.is_some() || !along.iter().all(|&t| t > 0.0 && t < d.norm_squared()) {
                return sampled();
            }
            split = Some(f);
        }
        let Some(f) = split else {
            // No edge crosses it: all ink or all paper.
            let c = Point2::from((tl.coords + tr.coords + bl.coords + br.coords) / 4.0);
            return self.inked(c.x, c.y) as u8 as f64;
        };
        // The part of the quadrilateral on the positive side (Sutherland–Hodgman against one
        // line), by the shoelace formula.
        let mut part = [Point2::origin(); 6];
        let mut k = 0;
        for i in 0..4 {
            let j = (i + 1) % 4;
            if f[i] > 0.0 {
                part[k] = quad[i];
                k += 1;
            }
            if (f[i] > 0.0) != (f[j] > 0.0) {
                part[k] = quad[i] + (quad[j] - quad[i]) * (f[i] / (f[i] - f[j]));
                k += 1;
            }
        }
        let area = |p: &[Point2<f64>]| {
            (0..p.len()).map(|i| p[i].coords.perp(&p[(i + 1) % p.len()].coords)).sum::<f64>().abs() / 2.0
        };
        let whole = area(&quad);
        if whole.is_nan() || whole <= 0.0 {
            return sampled();
        }
        let positive = (area(&part[..k]) / whole).clamp(0.0, 1.0);
        // Which side is ink: that of the corner farthest from the line, tested.
        let far = (0..4).max_by(|&a, &b| f[a].abs().total_cmp(&f[b].abs())).expect("four corners");
        if self.inked(quad[far].x, quad[far].y) == (f[far] > 0.0) { positive } else { 1.0 - positive }
    }

    /// How many of the n x n samples over a pixel are inked sample
    /// (i, j) sits at fractions ((i + ½)/n, (j + ½)/n) of its footprint, interpolated
    /// bilinearly between the corners.
    pub(crate) fn inked_samples(&self, [tl, tr, bl, br]: [Point2<f64>; 4], n: usize) -> u32 {
        let at = |s: usize| (s as f64 + 0.5) / n as f64;
        let mut total = 0;
        for sy in 0..n {
            let (l, r) = (tl + (bl - tl) * at(sy), tr + (br - tr) * at(sy));
            for sx in 0..n {
                let p = l + (r - l) * at(sx);
                total += self.inked(p.x, p.y) as u32;
            }
        }
        total
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::{RngExt, SeedableRng};

    #[test]
    fn a_pixels_coverage_is_its_inked_share_as_fine_sampling_finds_it() {
        // A non-convex polygon and a triangle in it (a hole, by the even-odd rule).
        let t = Target::new(vec![
            vec![
                Point2::new(0.0, 0.0),
                Point2::new(4.0, 0.3),
                Point2::new(3.0, 3.0),
                Point2::new(1.8, 1.2),
                Point2::new(0.2, 3.1),
            ],
            vec![Point2::new(1.0, 0.6), Point2::new(2.0, 0.7), Point2::new(1.4, 1.3)],
        ])
        .unwrap();
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(5);
        let (mut split, mut worst) = (0, 0.0f64);
        for _ in 0..20_000 {
            // A small skewed footprint anywhere over the target.
            let o = Point2::new(rng.random_range(-0.2..4.2), rng.random_range(-0.2..3.3));
            let s = rng.random_range(0.01..0.08);
            let skew = |r: &mut rand_chacha::ChaCha8Rng| {
                nalgebra::Vector2::new(r.random_range(-0.2..0.2), r.random_range(-0.2..0.2)) * s
            };
            let (tl, tr) = (o, o + nalgebra::Vector2::new(s, 0.0) + skew(&mut rng));
            let bl = o + nalgebra::Vector2::new(0.0, s) + skew(&mut rng);
            let br = tr + (bl - tl) + skew(&mut rng) * 0.1;
            let c = t.coverage([tl, tr, bl, br], 16);
            let fine = t.inked_samples([tl, tr, bl, br], 64) as f64 / 4096.0;
            split += (c > 0.0 && c < 1.0) as u32;
            worst = worst.max((c - fine).abs());
        }
        // 64x64 samples place an edge to 1/64 of the footprint.
        assert!(worst < 1.0 / 48.0, "coverage off fine sampling by {worst}");
        assert!(split > 500, "only {split} footprints on an edge");
    }
}
