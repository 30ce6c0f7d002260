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
        Ok(Self { polygons, boxes, ink: 30, paper: 210 })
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
        self.polygons.iter().zip(&self.boxes).fold(false, |inside, (p, b)| {
            inside ^ (x >= b[0] && y >= b[1] && x <= b[2] && y <= b[3] && contains(p, x, y))
        })
    }
}

/// Twice the signed area over two: positive for counter-clockwise vertices.
pub(crate) fn signed_area(p: &[Point2<f64>]) -> f64 {
    let n = p.len();
    (0..n).map(|i| p[i].x * p[(i + 1) % n].y - p[(i + 1) % n].x * p[i].y).sum::<f64>() / 2.0
}

fn contains(p: &[Point2<f64>], x: f64, y: f64) -> bool {
    // Crossing number: a ray towards +x crosses the boundary an odd number of times inside.
    let mut inside = false;
    let mut j = p.len() - 1;
    for i in 0..p.len() {
        let (a, b) = (p[i], p[j]);
        if (a.y > y) != (b.y > y) && x < a.x + (y - a.y) * (b.x - a.x) / (b.y - a.y) {
            inside = !inside;
        }
        j = i;
    }
    inside
}
