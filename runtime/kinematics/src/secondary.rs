//! Secondary tasks beside the visual one: what the arm should also do with the freedom the
//! feature error leaves it (keep off its joint limits, a preferred posture, a cell's own wish).
//!
//! A [`SecondaryTask`] says which joint velocity it wants; [`Secondary`] sums the tasks,
//! projects the sum on the error norm's null space ([`crate::dls::on_error_norm`], the large
//! projection operator) so the error decreases as fast as without them, and fades them out as
//! the error vanishes, so the goal is reached exactly. The built-in task is
//! [`JointLimitAvoidance`] (`servo.joint_limit_avoidance` in the cell file); a program that
//! builds its own law adds its own tasks with [`Secondary::with`].

use crate::dls::{joint_limit_avoidance, on_error_norm};
use crate::{Chain, Joints, Twist};

/// A wish for the arm's motion beside the visual task, as joint velocities.
///
/// ```
/// use kinematics::{Chain, Joints, secondary::{Secondary, SecondaryTask}};
/// /// Turns the wrist (joint 6) towards zero.
/// struct WristHome;
/// impl SecondaryTask for WristHome {
///     fn name(&self) -> &str { "wrist home" }
///     fn joint_velocity(&mut self, _: &Chain, q: &Joints) -> Joints {
///         Joints::new(0.0, 0.0, 0.0, 0.0, 0.0, -0.5 * q[5])
///     }
/// }
/// let chain = kinematics::kr16::chain();
/// let mut beside = Secondary::new(20.0).with(WristHome);
/// let q = Joints::new(0.0, -1.2, 1.5, 0.0, 0.8, 0.6);
/// // A feature error whose gradient is the tool's z translation: the wrist's turn about the
/// // tool's axis does not change it, so the wish passes whole.
/// let gradient = nalgebra::Vector6::new(0.0, 0.0, 1.0, 0.0, 0.0, 0.0);
/// let v = beside.joint_velocity(&chain, &q, &gradient, 100.0);
/// assert!(v[5] < 0.0);
/// // At the goal, nothing.
/// assert_eq!(beside.joint_velocity(&chain, &q, &gradient, 0.0), Joints::zeros());
/// ```
pub trait SecondaryTask: Send {
    /// What the task is, for logs.
    fn name(&self) -> &str;
    /// The joint velocity the task wants at `q`, rad/s, before the projection beside the
    /// visual task. Called once per feature set: it must not allocate.
    fn joint_velocity(&mut self, chain: &Chain, q: &Joints) -> Joints;
}

/// Pulls each joint towards the middle of its range: −gain · 2 (q − mid) / range².
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct JointLimitAvoidance {
    /// The pull's gain.
    pub gain: f64,
}

impl SecondaryTask for JointLimitAvoidance {
    fn name(&self) -> &str {
        "joint-limit avoidance"
    }

    fn joint_velocity(&mut self, chain: &Chain, q: &Joints) -> Joints {
        joint_limit_avoidance(q, chain.limits(), self.gain)
    }
}

/// The secondary tasks of a law, projected beside its visual task.
pub struct Secondary {
    tasks: Vec<Box<dyn SecondaryTask>>,
    fade_px: f64,
}

impl Secondary {
    /// No task yet; tasks fade out below a feature error of `fade_px` pixels.
    pub fn new(fade_px: f64) -> Self {
        Self { tasks: Vec::new(), fade_px: fade_px.max(f64::MIN_POSITIVE) }
    }

    /// The tasks the cell file asks for: joint-limit avoidance when
    /// `servo.joint_limit_avoidance` is set.
    pub fn configured(avoidance: Option<&rt_config::JointLimitAvoidance>) -> Self {
        match avoidance {
            Some(a) => Self::new(a.fade_px).with(JointLimitAvoidance { gain: a.gain }),
            None => Self::new(rt_config::JointLimitAvoidance::DEFAULT_FADE_PX),
        }
    }

    /// Adds `task`.
    pub fn with(mut self, task: impl SecondaryTask + 'static) -> Self {
        self.tasks.push(Box::new(task));
        self
    }

    /// The tasks' names.
    pub fn names(&self) -> impl Iterator<Item = &str> {
        self.tasks.iter().map(|t| t.name())
    }

    /// The joint velocity the tasks add at `q`: their sum, projected on the error norm's null
    /// space (`error_gradient` is L(s)ᵀe, over the tool twist) and faded out smoothly as the
    /// feature error `error_px` falls below the fade. Zero without tasks.
    pub fn joint_velocity(&mut self, chain: &Chain, q: &Joints, error_gradient: &Twist, error_px: f64) -> Joints {
        if self.tasks.is_empty() {
            return Joints::zeros();
        }
        let wish = self.tasks.iter_mut().fold(Joints::zeros(), |sum, t| sum + t.joint_velocity(chain, q));
        let gradient = chain.jacobian_tool(q).transpose() * error_gradient;
        // An error not known (NaN) is no error to make room for.
        let f = if error_px.is_finite() { (error_px / self.fade_px).clamp(0.0, 1.0) } else { 0.0 };
        on_error_norm(&gradient, &wish) * (f * f * (3.0 - 2.0 * f))
    }
}

impl std::fmt::Debug for Secondary {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Secondary")
            .field("tasks", &self.names().collect::<Vec<_>>())
            .field("fade_px", &self.fade_px)
            .finish()
    }
}
