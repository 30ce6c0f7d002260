//! Straight feature paths: instead of closing the whole error at once, the desired features
//! travel from where the servo first saw them to their goal along straight image lines, with a
//! minimum-jerk time law, and the law tracks them: v = −λ L⁺ (s − s_d(t)) + L⁺ ṡ_d(t).
//!
//! Plain IBVS bends the paths: with the mean interaction matrix each point of ViSP's four-point
//! case first hooks sideways (20 px from its straight line in the textbook run, more under the
//! arm's limits). A tracked straight path keeps every point within the tracking error of its
//! line, which is what keeps features in view (Mezouar and Chaumette, "Path planning for robust
//! image-based control", IEEE T-RA 18(4), 2002, plan such paths; here the path is the straight
//! one, planned once, and its depth interpolated between the start's and the goal's).

use crate::error::{ServoError, bad};
use crate::feature::PointFeature;
use crate::gain::Gain;
use crate::task::{Task, TaskOutput};
use nalgebra::{Point2, Vector2};

/// How the desired features approach their goal.
#[derive(Clone, Copy, Debug, PartialEq, Default)]
pub enum Approach {
    /// The goal at once: plain IBVS.
    #[default]
    Direct,
    /// Along straight image lines, over `duration_s` seconds.
    Straight {
        /// How long the travel from start to goal takes, s.
        duration_s: f64,
    },
}

impl Approach {
    /// Checks the duration.
    pub fn validate(&self) -> Result<(), ServoError> {
        match *self {
            Approach::Straight { duration_s }
                if !(duration_s.is_finite() && duration_s > 0.0 && duration_s <= 600.0) =>
            {
                Err(bad("path duration_s", duration_s, "a duration in (0, 600] s"))
            }
            _ => Ok(()),
        }
    }
}

/// Minimum-jerk progress along a path of `duration` seconds at time `t` from its start, with
/// its rate: φ(τ) = 10τ³ − 15τ⁴ + 6τ⁵, starting and ending at rest with no acceleration.
fn progress(t: f64, duration: f64) -> (f64, f64) {
    let tau = (t / duration).clamp(0.0, 1.0);
    let phi = tau * tau * tau * (10.0 + tau * (-15.0 + 6.0 * tau));
    let rate = if (0.0..1.0).contains(&tau) { 30.0 * tau * tau * (1.0 - tau) * (1.0 - tau) / duration } else { 0.0 };
    (phi, rate)
}

/// A straight path of the desired features, from the features where it began to the goal.
///
/// ```
/// use nalgebra::Point2;
/// use servo::{PointFeature, StraightPath};
/// let at = |x: f64, y: f64, z: f64| PointFeature { n: Point2::new(x, y), z };
/// let goal = [at(0.0, 0.0, 1.0), at(0.1, 0.0, 1.0)];
/// let mut path = StraightPath::new(&goal, 2.0).unwrap();
/// path.begin(&[at(0.2, 0.2, 2.0), at(0.3, 0.2, 2.0)], 10.0);
/// let (mut desired, mut rate) = ([goal[0]; 2], [nalgebra::Vector2::zeros(); 2]);
/// path.at(11.0, &mut desired, &mut rate);
/// // Half-way in time, half-way along each straight line (and in depth), at full speed.
/// assert!((desired[0].n - Point2::new(0.1, 0.1)).norm() < 1e-12 && (desired[0].z - 1.5).abs() < 1e-12);
/// assert!(rate[0].x < 0.0 && rate[0].y < 0.0);
/// path.at(12.5, &mut desired, &mut rate);
/// assert_eq!(desired[1].n, goal[1].n);
/// assert_eq!(rate[1], nalgebra::Vector2::zeros());
/// ```
#[derive(Clone, Debug, PartialEq)]
pub struct StraightPath {
    start: Vec<PointFeature>,
    goal: Vec<PointFeature>,
    duration: f64,
    /// When the path began; None until [`StraightPath::begin`].
    began: Option<f64>,
}

impl StraightPath {
    /// A path to `goal` that takes `duration_s` seconds once begun.
    pub fn new(goal: &[PointFeature], duration_s: f64) -> Result<Self, ServoError> {
        Approach::Straight { duration_s }.validate()?;
        Ok(Self { start: goal.to_vec(), goal: goal.to_vec(), duration: duration_s, began: None })
    }

    /// Starts the path at time `t` from the features `from` (as many as the goal's); nothing
    /// allocates.
    pub fn begin(&mut self, from: &[PointFeature], t: f64) {
        assert_eq!(from.len(), self.goal.len(), "a path's start has as many features as its goal");
        self.start.copy_from_slice(from);
        self.began = Some(t);
    }

    /// A new goal (as many features); the next motion begins a new path to it.
    pub fn set_goal(&mut self, goal: &[PointFeature]) {
        assert_eq!(goal.len(), self.goal.len(), "a path's goal keeps its feature count");
        self.goal.copy_from_slice(goal);
        self.began = None;
    }

    /// The goal.
    pub fn goal(&self) -> &[PointFeature] {
        &self.goal
    }

    /// Forgets the start: the next motion begins a new path (after a loss, or a new goal).
    pub fn reset(&mut self) {
        self.began = None;
    }

    /// Whether a path is under way (begun and not reset).
    pub fn begun(&self) -> bool {
        self.began.is_some()
    }

    /// The desired features at time `t` and their rate (normalised units per second); the goal
    /// itself, at rest, before the path begins and after it ends.
    pub fn at(&self, t: f64, desired: &mut [PointFeature], rate: &mut [Vector2<f64>]) {
        let (phi, dphi) = self.began.map_or((1.0, 0.0), |t0| progress(t - t0, self.duration));
        for ((d, r), (s, g)) in desired.iter_mut().zip(rate.iter_mut()).zip(self.start.iter().zip(&self.goal)) {
            let step = g.n - s.n;
            *d = PointFeature { n: Point2::from(s.n.coords + step * phi), z: s.z + (g.z - s.z) * phi };
            *r = step * dphi;
        }
    }
}

/// A [`Task`] whose desired features approach their goal as its [`Approach`] says: the goal at
/// once, or along a [`StraightPath`] that begins at the first [`PathTask::compute`] after
/// [`PathTask::reset`] (the law engaged, the features found again, a new goal). Nothing
/// allocates after construction.
///
/// ```
/// use nalgebra::Point2;
/// use servo::{Approach, DepthMode, Gain, InteractionAt, PathTask, PointFeature, Task};
/// let at = |x: f64, y: f64| PointFeature { n: Point2::new(x, y), z: 0.5 };
/// let goal = vec![at(-0.1, -0.1), at(0.1, -0.1), at(0.1, 0.1), at(-0.1, 0.1)];
/// let task = Task::new(goal.clone(), Gain::Constant(1.0), InteractionAt::Mean, DepthMode::Current).unwrap();
/// let mut law = PathTask::new(task, Approach::Straight { duration_s: 2.0 }).unwrap();
/// let far: Vec<_> = goal.iter().map(|f| PointFeature { n: f.n + nalgebra::Vector2::new(0.2, 0.0), ..*f }).collect();
/// // The path begins where the features are: no error, no motion at its start.
/// assert!(law.compute(&far, 5.0, None).unwrap().twist.norm() < 1e-12);
/// // Then the desired features move towards the goal, and the camera follows them.
/// assert!(law.compute(&far, 6.0, None).unwrap().twist[0].abs() > 0.0);
/// assert_eq!(law.goal(), &goal[..]);
/// ```
#[derive(Clone, Debug, PartialEq)]
pub struct PathTask {
    task: Task,
    path: Option<StraightPath>,
    /// The path's desired features now, and their rate.
    desired: Vec<PointFeature>,
    path_rate: Vec<Vector2<f64>>,
    /// ∂e/∂t besides the camera's share: the target's, less the path's.
    rate: Vec<Vector2<f64>>,
}

impl PathTask {
    /// `task` towards its desired features, approached as `approach` says.
    pub fn new(task: Task, approach: Approach) -> Result<Self, ServoError> {
        let path = match approach {
            Approach::Direct => None,
            Approach::Straight { duration_s } => Some(StraightPath::new(task.desired(), duration_s)?),
        };
        let n = task.desired().len();
        Ok(Self {
            desired: task.desired().to_vec(),
            task,
            path,
            path_rate: vec![Vector2::zeros(); n],
            rate: vec![Vector2::zeros(); n],
        })
    }

    /// The goal: where the features end.
    pub fn goal(&self) -> &[PointFeature] {
        self.path.as_ref().map_or(self.task.desired(), |p| p.goal())
    }

    /// A new goal (as many features, all in front of the camera); refused, and the goal
    /// kept, otherwise. A path under way begins again from where the features are next.
    pub fn set_goal(&mut self, goal: &[PointFeature]) -> Result<(), ServoError> {
        self.task.set_desired(goal)?;
        if let Some(p) = self.path.as_mut() {
            p.set_goal(goal);
        }
        Ok(())
    }

    /// Replaces the gain (refused, and kept, when invalid).
    pub fn set_gain(&mut self, gain: Gain) -> Result<(), ServoError> {
        self.task.set_gain(gain)
    }

    /// The next [`PathTask::compute`] begins a new path from the features it is given.
    pub fn reset(&mut self) {
        if let Some(p) = self.path.as_mut() {
            p.reset();
        }
    }

    /// The camera twist for `current` at time `t` (s, any fixed origin), with the
    /// target-induced error rate `target_rate` when it is compensated.
    pub fn compute(
        &mut self,
        current: &[PointFeature],
        t: f64,
        target_rate: Option<&[Vector2<f64>]>,
    ) -> Result<TaskOutput, ServoError> {
        let Some(path) = self.path.as_mut() else {
            return self.task.compute_with_feedforward(current, target_rate);
        };
        if let Some(n) =
            [Some(current.len()), target_rate.map(<[_]>::len)].into_iter().flatten().find(|&n| n != self.desired.len())
        {
            return Err(ServoError::FeatureCount { current: n, desired: self.desired.len() });
        }
        if !path.begun() {
            path.begin(current, t);
        }
        path.at(t, &mut self.desired, &mut self.path_rate);
        self.task.set_desired(&self.desired)?;
        // e = s − s_d(t): the path's own motion is part of the error's rate.
        for (i, (r, p)) in self.rate.iter_mut().zip(&self.path_rate).enumerate() {
            *r = target_rate.map_or(Vector2::zeros(), |t| t[i]) - p;
        }
        self.task.compute_with_feedforward(current, Some(&self.rate))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_time_law_starts_and_ends_at_rest_and_is_monotonic() {
        let (mut last, d) = (0.0, 3.0);
        for i in 0..=300 {
            let (phi, rate) = progress(i as f64 * 0.01, d);
            assert!(phi >= last && rate >= 0.0, "at {i}");
            last = phi;
        }
        assert_eq!(progress(0.0, d), (0.0, 0.0));
        assert_eq!(progress(d, d), (1.0, 0.0));
        // The rate is the derivative of the progress.
        let (a, _) = progress(1.0, d);
        let (b, _) = progress(1.0 + 1e-6, d);
        assert!(((b - a) / 1e-6 - progress(1.0, d).1).abs() < 1e-5);
    }

    #[test]
    fn bad_durations_are_refused() {
        let goal = [PointFeature { n: Point2::origin(), z: 1.0 }; 3];
        for d in [0.0, -1.0, f64::NAN, 1e6] {
            assert!(StraightPath::new(&goal, d).unwrap_err().to_string().contains("duration_s"), "{d}");
        }
    }
}
