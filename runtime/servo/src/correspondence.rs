//! Correspondence between detected corners and the target's model points.
//!
//! Each model point is a track. A track predicts where its point will be in the next frame
//! (constant velocity in the image) and claims the nearest unclaimed corner within a gate;
//! corners are claimed one to one, closest pairs first, so extra corners (outliers) are simply
//! left over. Tracking frame to frame is what survives large rotations: the order never has to
//! be guessed again from one image. Acquisition starts the tracks at reference positions (the
//! expected image of the target: a taught image or the projection at an approximate pose). A
//! frame where a point has no corner in its gate, or where the matched points' winding order
//! flips, is a loss: the caller slows down and holds, and the tracks wait where they were.

use nalgebra::{Point2, Vector2};

/// The outcome of one frame.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum MatchState {
    /// Every model point matched.
    Matched,
    /// Some points had no corner in their gate.
    Missing {
        /// How many points.
        count: usize,
    },
    /// The matched points wind the other way round from the reference: a mismatch.
    Flipped,
    /// No reference yet: `acquire` first.
    NotAcquired,
}

/// Tracks of the model points across frames.
#[derive(Clone, Debug)]
pub struct Correspondence {
    position: Vec<Point2<f64>>,
    velocity: Vec<Vector2<f64>>,
    gate: f64,
    acquired: bool,
    winding: f64,
    pairs: Vec<(f64, u32, u32)>,
    claimed: Vec<bool>,
    assigned: Vec<Option<Point2<f64>>>,
}

impl Correspondence {
    /// Tracks for `points` model points, a gate of `gate_px` pixels around each prediction, and
    /// room for up to `max_corners` detected corners per frame (preallocated).
    pub fn new(points: usize, gate_px: f64, max_corners: usize) -> Self {
        Self {
            position: vec![Point2::origin(); points],
            velocity: vec![Vector2::zeros(); points],
            gate: gate_px,
            acquired: false,
            winding: 0.0,
            pairs: Vec::with_capacity(points * max_corners),
            claimed: vec![false; max_corners],
            assigned: vec![None; points],
        }
    }

    /// Starts (or restarts) the tracks at `reference`, one position per model point, at rest.
    pub fn acquire(&mut self, reference: &[Point2<f64>]) {
        assert_eq!(reference.len(), self.position.len(), "one reference position per model point");
        self.position.copy_from_slice(reference);
        self.velocity.iter_mut().for_each(|v| *v = Vector2::zeros());
        self.winding = winding(reference);
        self.acquired = true;
    }

    /// Whether tracks have been started.
    pub fn acquired(&self) -> bool {
        self.acquired
    }

    /// The last matched positions.
    pub fn positions(&self) -> &[Point2<f64>] {
        &self.position
    }

    /// Matches this frame's `corners` (pixels, at most `max_corners`; extra ones are ignored);
    /// on `Matched`, `out` holds the pixel of each model point and the tracks move on.
    pub fn update(&mut self, corners: &[Point2<f64>], out: &mut [Point2<f64>]) -> MatchState {
        if !self.acquired {
            return MatchState::NotAcquired;
        }
        let corners = &corners[..corners.len().min(self.claimed.len())];
        let gate2 = self.gate * self.gate;
        self.pairs.clear();
        for (t, (p, v)) in self.position.iter().zip(&self.velocity).enumerate() {
            let predicted = p + v;
            for (c, corner) in corners.iter().enumerate() {
                let d2 = (corner - predicted).norm_squared();
                if d2 <= gate2 {
                    self.pairs.push((d2, t as u32, c as u32));
                }
            }
        }
        self.pairs.sort_unstable_by(|a, b| a.0.total_cmp(&b.0).then(a.1.cmp(&b.1)).then(a.2.cmp(&b.2)));
        self.claimed[..corners.len()].iter_mut().for_each(|c| *c = false);
        self.assigned.iter_mut().for_each(|a| *a = None);
        for &(_, t, c) in &self.pairs {
            let (t, c) = (t as usize, c as usize);
            if self.assigned[t].is_none() && !self.claimed[c] {
                self.assigned[t] = Some(corners[c]);
                self.claimed[c] = true;
            }
        }
        let missing = self.assigned.iter().filter(|a| a.is_none()).count();
        if missing > 0 {
            // The tracks stay where they were seen last, at rest, to be found there again.
            self.velocity.iter_mut().for_each(|v| *v = Vector2::zeros());
            return MatchState::Missing { count: missing };
        }
        for (o, a) in out.iter_mut().zip(&self.assigned) {
            *o = a.expect("all assigned");
        }
        if self.position.len() >= 3 && winding(out) * self.winding < 0.0 {
            self.velocity.iter_mut().for_each(|v| *v = Vector2::zeros());
            return MatchState::Flipped;
        }
        for ((p, v), o) in self.position.iter_mut().zip(self.velocity.iter_mut()).zip(out.iter()) {
            *v = o - *p;
            *p = *o;
        }
        MatchState::Matched
    }
}

/// Signed area of the polygon through the points in order (its sign is the winding).
fn winding(points: &[Point2<f64>]) -> f64 {
    let n = points.len();
    (0..n).map(|i| points[i].x * points[(i + 1) % n].y - points[(i + 1) % n].x * points[i].y).sum()
}

/// Whether the servo may act on the features: it stops at the first frame without all of
/// them and resumes only after `resume_after` frames in a row with all of them, so a target at
/// the edge of view does not make the arm start and stop frame by frame.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct LossGuard {
    resume_after: u32,
    matched_in_a_row: u32,
    lost_frames: u64,
}

impl LossGuard {
    /// A guard that resumes after `resume_after` good frames (at least 1).
    pub fn new(resume_after: u32) -> Self {
        let resume_after = resume_after.max(1);
        Self { resume_after, matched_in_a_row: resume_after, lost_frames: 0 }
    }

    /// Records one frame; true when the servo may act on it.
    pub fn update(&mut self, matched: bool) -> bool {
        if matched {
            self.matched_in_a_row = self.matched_in_a_row.saturating_add(1);
        } else {
            self.matched_in_a_row = 0;
            self.lost_frames += 1;
        }
        self.matched_in_a_row >= self.resume_after
    }

    /// Frames without all features so far.
    pub fn lost_frames(&self) -> u64 {
        self.lost_frames
    }
}
