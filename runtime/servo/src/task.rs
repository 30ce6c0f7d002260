//! The visual-servoing task: desired features, how the interaction matrix is formed, the gain,
//! and the control law v = −λ L⁺ e.

use crate::Twist;
use crate::error::{ServoError, bad};
use crate::feature::{PointFeature, interaction_matrix};
use crate::gain::Gain;
use nalgebra::{Matrix6, Vector2, Vector6};

/// Where the interaction matrix is evaluated.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Default)]
pub enum InteractionAt {
    /// At the current features (and depths).
    Current,
    /// At the desired features (constant over the motion).
    Desired,
    /// The mean of the two, (L(s) + L(s*)) / 2: the usual best compromise.
    #[default]
    Mean,
}

/// Which depth the current-feature interaction matrix uses.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Default)]
pub enum DepthMode {
    /// The depth given with each current feature (known or estimated).
    #[default]
    Current,
    /// The depth at the desired pose for every feature.
    Desired,
}

/// What one step of the law produced.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct TaskOutput {
    /// The camera twist to apply.
    pub twist: Twist,
    /// The gain used.
    pub gain: f64,
    /// Infinity norm of the error, normalised units.
    pub error_inf: f64,
    /// Euclidean norm of the error, normalised units.
    pub error_norm: f64,
    /// Rank of the stacked interaction matrix (below 6: some motion is unobservable).
    pub rank: usize,
    /// L(s)ᵀ e: the gradient of ½‖e‖² over the camera twist (L at the current features), for
    /// a secondary task that must leave the error's decrease alone (the large projection
    /// operator).
    pub gradient: nalgebra::Vector6<f64>,
}

/// An IBVS task over point features: v = −λ L⁺ e, the camera twist that drives the error
/// `e` between current and desired features to zero.
///
/// ```
/// use nalgebra::Point2;
/// use servo::{DepthMode, Gain, InteractionAt, PointFeature, Task};
/// let at = |x: f64, y: f64| PointFeature { n: Point2::new(x, y), z: 0.5 };
/// let desired = vec![at(-0.1, -0.1), at(0.1, -0.1), at(0.1, 0.1), at(-0.1, 0.1)];
/// let task = Task::new(desired.clone(), Gain::Constant(0.5), InteractionAt::Mean, DepthMode::Current).unwrap();
/// // The same square seen 0.05 to the right in the image: the camera must move right.
/// let current: Vec<_> = desired.iter().map(|f| PointFeature { n: f.n + nalgebra::Vector2::new(0.05, 0.0), ..*f }).collect();
/// let out = task.compute(&current).unwrap();
/// assert!(out.twist[0] > 0.0 && out.twist[1].abs() < 1e-9, "{:?}", out.twist);
/// assert_eq!(out.rank, 6);
/// // At the goal, no motion.
/// assert!(task.compute(&desired).unwrap().twist.norm() < 1e-12);
/// ```
#[derive(Clone, Debug, PartialEq)]
pub struct Task {
    desired: Vec<PointFeature>,
    gain: Gain,
    at: InteractionAt,
    depth: DepthMode,
}

impl Task {
    /// A task towards `desired` (at least three points for a full-rank 6-DOF task).
    pub fn new(
        desired: Vec<PointFeature>,
        gain: Gain,
        at: InteractionAt,
        depth: DepthMode,
    ) -> Result<Self, ServoError> {
        gain.validate()?;
        if desired.len() < 3 {
            return Err(bad("desired features", desired.len() as f64, "at least 3 points"));
        }
        for (index, f) in desired.iter().enumerate() {
            if !(f.z.is_finite() && f.z > 0.0) {
                return Err(ServoError::BehindCamera { index, depth: f.z });
            }
        }
        Ok(Self { desired, gain, at, depth })
    }

    /// The desired features.
    pub fn desired(&self) -> &[PointFeature] {
        &self.desired
    }

    /// Replaces the desired features by as many others (an operator's new goal); nothing
    /// allocates. Refused, and the goal kept, when the count differs or a point is not in
    /// front of the camera.
    pub fn set_desired(&mut self, desired: &[PointFeature]) -> Result<(), ServoError> {
        if desired.len() != self.desired.len() {
            return Err(ServoError::FeatureCount { current: desired.len(), desired: self.desired.len() });
        }
        if let Some((index, f)) = desired.iter().enumerate().find(|(_, f)| !(f.z.is_finite() && f.z > 0.0)) {
            return Err(ServoError::BehindCamera { index, depth: f.z });
        }
        self.desired.copy_from_slice(desired);
        Ok(())
    }

    /// The gain.
    pub fn gain(&self) -> Gain {
        self.gain
    }

    /// Replaces the gain (checked first; refused, and the gain kept, when invalid).
    pub fn set_gain(&mut self, gain: Gain) -> Result<(), ServoError> {
        gain.validate()?;
        self.gain = gain;
        Ok(())
    }

    /// The camera twist for the `current` features, paired one to one with the desired ones.
    pub fn compute(&self, current: &[PointFeature]) -> Result<TaskOutput, ServoError> {
        self.compute_with_feedforward(current, None)
    }

    /// Like [`Task::compute`], adding −L⁺ ∂e/∂t for the target-induced error rate of each
    /// feature (normalised units per second; see [`crate::feedforward`]).
    pub fn compute_with_feedforward(
        &self,
        current: &[PointFeature],
        rate: Option<&[Vector2<f64>]>,
    ) -> Result<TaskOutput, ServoError> {
        if current.len() != self.desired.len() {
            return Err(ServoError::FeatureCount { current: current.len(), desired: self.desired.len() });
        }
        if let Some(r) = rate.filter(|r| r.len() != current.len()) {
            return Err(ServoError::FeatureCount { current: r.len(), desired: self.desired.len() });
        }
        // L⁺ e = (LᵀL)⁺ Lᵀ e, accumulated two rows at a time: no matrix of 2n rows is built.
        let mut ltl = Matrix6::<f64>::zeros();
        let mut lte = Vector6::<f64>::zeros();
        let mut ltf = Vector6::<f64>::zeros();
        let mut gradient = Vector6::<f64>::zeros();
        let (mut inf, mut sq) = (0.0f64, 0.0f64);
        for (index, (c, d)) in current.iter().zip(&self.desired).enumerate() {
            let zc = match self.depth {
                DepthMode::Current => c.z,
                DepthMode::Desired => d.z,
            };
            if !(zc.is_finite() && zc > 0.0) {
                return Err(ServoError::BehindCamera { index, depth: zc });
            }
            let l = match self.at {
                InteractionAt::Current => interaction_matrix(c.n.x, c.n.y, zc),
                InteractionAt::Desired => interaction_matrix(d.n.x, d.n.y, d.z),
                InteractionAt::Mean => {
                    (interaction_matrix(c.n.x, c.n.y, zc) + interaction_matrix(d.n.x, d.n.y, d.z)) * 0.5
                }
            };
            let e = c.n - d.n;
            inf = inf.max(e.x.abs()).max(e.y.abs());
            sq += e.norm_squared();
            ltl += l.transpose() * l;
            lte += l.transpose() * e;
            // The error moves by the matrix at the current features, whatever the law uses.
            gradient += interaction_matrix(c.n.x, c.n.y, zc).transpose() * e;
            if let Some(r) = rate {
                ltf += l.transpose() * r[index];
            }
        }
        let svd = ltl.svd(true, true);
        let rank = svd.singular_values.iter().filter(|&&s| s > 1e-12 * svd.singular_values.max()).count();
        let pinv = svd
            .pseudo_inverse(1e-12 * svd.singular_values.max().max(f64::MIN_POSITIVE))
            .expect("u and v were computed");
        let gain = self.gain.value(inf);
        let twist = -(pinv * (lte * gain + ltf));
        Ok(TaskOutput { twist, gain, error_inf: inf, error_norm: sq.sqrt(), rank, gradient })
    }
}
