//! The IBVS law behind [`crate::control::Law`]: the corners of each feature set are matched to
//! the target's model points, the task gives a camera twist, damped least squares turns it
//! into joint velocities. Runs at the vision rate on the servo thread (on each new feature
//! set); the cycle only reads the last result. Nothing allocates per feature set.

use crate::error::CellError;
use crate::law::{Law, LawOutput};
use kinematics::RobotChain;
use kinematics::{Chain, DlsParams, Joints, dls};
use nalgebra::{Point2, Point3};
use rt_config::{CameraSource, CellConfig};
use servo::{CameraModel, ServoSettings};
use servo::{Correspondence, DepthMode, LossGuard, MatchState, PinholeCamera, PointFeature, Task};
use shm_schemas::{CommandKind, CommandResult, FeatureSet, MAX_CORNERS, OperatorCommand, Refusal, faults};

/// Image-based visual servoing on a square target's four corners.
pub struct IbvsLaw {
    chain: Chain,
    camera: PinholeCamera,
    task: Task,
    matcher: Correspondence,
    guard: LossGuard,
    corners: Vec<Point2<f64>>,
    matched: Vec<Point2<f64>>,
    current: Vec<PointFeature>,
    desired_px: Vec<Point2<f64>>,
    plane: [Point2<f64>; 4],
    normalised: [Point2<f64>; 4],
    depths: [f64; 4],
    params: DlsParams,
    /// The target's corners in its own frame.
    model: [Point3<f64>; 4],
    /// The image size, px.
    size: (usize, usize),
    /// Whether the last feature set's corners were matched to the target (teach needs it).
    tracked: bool,
    /// The feature set's edge points (the sides the corners are refined from).
    edges: Vec<Point2<f64>>,
    /// Joint-limit avoidance beside the task: (gain, fade px), when configured.
    avoidance: Option<(f64, f64)>,
}

/// A refined corner moves at most this far from the detected one, px.
const REFINE_MAX_SHIFT_PX: f64 = 5.0;

/// A goal's corners must lie this far inside the image, px: features at the border are
/// lost at the first disturbance.
const GOAL_MARGIN_PX: f64 = 8.0;
/// The largest constant gain an operator may set, 1/s.
const MAX_GAIN: f64 = 10.0;

impl IbvsLaw {
    /// The law for the cell: the goal and target of `[control]`, the gain of `[servo]`, the
    /// camera of `[camera]` on the flange at `robot.hand_eye`.
    pub fn new(cell: &CellConfig) -> Result<Self, CellError> {
        let camera = cell.camera.model();
        let chain = cell.robot.chain()?.with_tool(cell.robot.hand_eye.isometry());
        let h = cell.control.target_square_m / 2.0;
        let model = [(-h, -h), (h, -h), (h, h), (-h, h)].map(|(x, y)| Point3::new(x, y, 0.0));
        let goal = cell.control.desired.isometry();
        let project = |pose: &nalgebra::Isometry3<f64>| {
            model
                .iter()
                .map(|p| camera.project(&(pose * p)).unwrap_or(Point2::new(f64::NAN, f64::NAN)))
                .collect::<Vec<_>>()
        };
        let desired_px = project(&goal);
        let desired: Vec<PointFeature> = model
            .iter()
            .zip(&desired_px)
            .map(|(p, px)| PointFeature { n: camera.normalise(*px), z: (goal * p).z })
            .collect();
        // No depth sensor: depths are estimated from the image (the target is planar).
        let task = Task::new(desired.clone(), cell.servo.gain(), cell.servo.interaction_at(), DepthMode::Current)
            .map_err(|e| {
                CellError::Config(rt_config::ConfigError::Invalid {
                    file: "cell".into(),
                    key: "control.desired".into(),
                    value: format!("{:?}", cell.control.desired),
                    expected: format!("a goal where the target is seen: {e}"),
                })
            })?;
        if let rt_config::PathConfig::Straight { duration_s } = cell.servo.path {
            // Refused rather than ignored: the cycle does not yet tell the law when the
            // operator's start engages it, and a path's clock must start there.
            return Err(CellError::Config(rt_config::ConfigError::Invalid {
                file: "cell".into(),
                key: "servo.path".into(),
                value: format!("{{ kind = \"straight\", duration_s = {duration_s} }}"),
                expected: "{ kind = \"direct\" } in the control process (straight paths run in ravs sim)".into(),
            }));
        }
        let diagonal = (cell.camera.width as f64).hypot(cell.camera.height as f64);
        let mut matcher = Correspondence::new(4, (0.03 * diagonal).max(8.0), MAX_CORNERS);
        // Where the target is expected first: where the synthetic scene puts it, or (a real
        // camera) near the goal image.
        let hint = match cell.camera.source {
            CameraSource::Synthetic => project(&cell.camera.synthetic.pose.isometry()),
            CameraSource::Images | CameraSource::Genicam | CameraSource::V4l2 => desired_px.clone(),
        };
        matcher.acquire(&hint);
        Ok(Self {
            chain,
            camera,
            task,
            matcher,
            guard: LossGuard::new(10),
            corners: Vec::with_capacity(MAX_CORNERS),
            matched: vec![Point2::origin(); 4],
            current: desired,
            desired_px,
            plane: model.map(|p| Point2::new(p.x, p.y)),
            normalised: [Point2::origin(); 4],
            depths: [cell.control.desired.translation_m[2]; 4],
            params: DlsParams::default(),
            model,
            size: (cell.camera.width, cell.camera.height),
            tracked: false,
            edges: Vec::with_capacity(shm_schemas::MAX_EDGE_POINTS),
            avoidance: cell.servo.joint_limit_avoidance.map(|a| (a.gain, a.fade_px)),
        })
    }
}

impl IbvsLaw {
    /// Takes `desired` (with their pixels) as the goal, or says why not.
    fn set_goal(&mut self, desired: &[PointFeature; 4], pixels: &[Point2<f64>; 4]) -> Result<(), (Refusal, String)> {
        self.task.set_desired(desired).map_err(|e| (Refusal::BehindCamera, e.to_string()))?;
        self.desired_px.copy_from_slice(pixels);
        Ok(())
    }

    /// The operator's command, or why it is refused.
    fn take(&mut self, c: &OperatorCommand) -> Result<String, (Refusal, String)> {
        let nan = |what: &str| (Refusal::NotANumber, format!("{what} is not a number"));
        match c.kind() {
            Ok(CommandKind::Teach) => {
                if !self.tracked {
                    return Err((Refusal::NoFeatures, "the target's four corners are not tracked now".into()));
                }
                let pixels: [Point2<f64>; 4] = std::array::from_fn(|i| self.matched[i]);
                let desired: [PointFeature; 4] =
                    std::array::from_fn(|i| PointFeature { n: self.camera.normalise(pixels[i]), z: self.depths[i] });
                self.set_goal(&desired, &pixels)?;
                Ok("the current features are the goal".into())
            }
            Ok(CommandKind::SetDesiredPose) => {
                if c.pose.iter().any(|v| !v.is_finite()) {
                    return Err(nan("the pose"));
                }
                let t = nalgebra::Translation3::new(c.pose[0], c.pose[1], c.pose[2]);
                let r =
                    nalgebra::UnitQuaternion::from_scaled_axis(nalgebra::Vector3::new(c.pose[3], c.pose[4], c.pose[5]));
                let pose = nalgebra::Isometry3::from_parts(t, r);
                let mut pixels = [Point2::origin(); 4];
                let mut desired = [PointFeature { n: Point2::origin(), z: 1.0 }; 4];
                let (w, h) = self.size;
                servo::project_visible(
                    &self.camera,
                    &self.model,
                    &pose,
                    w,
                    h,
                    GOAL_MARGIN_PX,
                    &mut pixels,
                    &mut desired,
                )
                .map_err(|e| {
                    let r = match e {
                        servo::Invisible::Behind { .. } => Refusal::BehindCamera,
                        servo::Invisible::Outside { .. } => Refusal::OutsideImage,
                    };
                    (r, e.to_string())
                })?;
                self.set_goal(&desired, &pixels)?;
                Ok(format!(
                    "goal: the target {:.3} m ahead, corners from ({:.1}, {:.1}) to ({:.1}, {:.1}) px",
                    c.pose[2], pixels[0].x, pixels[0].y, pixels[2].x, pixels[2].y
                ))
            }
            Ok(CommandKind::SetDesiredFeatures) => {
                if c.desired_count != 4 {
                    return Err((
                        Refusal::OutOfRange,
                        format!("{} desired points: the target has 4 corners", c.desired_count),
                    ));
                }
                let (w, h) = self.size;
                let mut pixels = [Point2::origin(); 4];
                for (i, p) in c.desired[..4].iter().enumerate() {
                    let (x, y) = (p[0] as f64, p[1] as f64);
                    if !(x.is_finite() && y.is_finite()) {
                        return Err(nan(&format!("desired point {}", i + 1)));
                    }
                    if !servo::visibility::in_image(Point2::new(x, y), w, h, GOAL_MARGIN_PX) {
                        return Err((
                            Refusal::OutsideImage,
                            format!(
                                "desired point {} at ({x:.1}, {y:.1}) px is outside the {w}x{h} image less {GOAL_MARGIN_PX} px",
                                i + 1
                            ),
                        ));
                    }
                    pixels[i] = Point2::new(x, y);
                }
                // Depths of the goal are not in pixels: those of the configured goal stay.
                let desired: [PointFeature; 4] = std::array::from_fn(|i| PointFeature {
                    n: self.camera.normalise(pixels[i]),
                    z: self.task.desired()[i].z,
                });
                self.set_goal(&desired, &pixels)?;
                Ok("goal: the four desired points".into())
            }
            Ok(CommandKind::SetGain) => {
                let g = c.values[0];
                if !g.is_finite() {
                    return Err(nan("the gain"));
                }
                if !(g > 0.0 && g <= MAX_GAIN) {
                    return Err((Refusal::OutOfRange, format!("gain {g}: expected a number in (0, {MAX_GAIN}]")));
                }
                self.task.set_gain(servo::Gain::Constant(g)).map_err(|e| (Refusal::OutOfRange, e.to_string()))?;
                Ok(format!("gain λ = {g}"))
            }
            _ => Err((Refusal::Malformed, format!("command kind {} is not the law's", c.kind))),
        }
    }
}

impl Law for IbvsLaw {
    fn servoes(&self) -> bool {
        true
    }

    fn command(&mut self, c: &OperatorCommand) -> CommandResult {
        // The servo thread answers at the vision rate, not on the cycle: a reason may allocate.
        match self.take(c) {
            Ok(what) => CommandResult::new(c.kind, c.sequence, None, format_args!("{what}")),
            Err((r, why)) => CommandResult::new(c.kind, c.sequence, Some(r), format_args!("{why}")),
        }
    }

    fn on_features(&mut self, f: &FeatureSet, q: &Joints) -> LawOutput {
        self.corners.clear();
        self.corners.extend(f.corners().iter().map(|c| Point2::new(c.x as f64, c.y as f64)));
        let state = self.matcher.update(&self.corners, &mut self.matched);
        self.tracked = state == MatchState::Matched;
        if self.tracked {
            // The corners from the target's sides: Harris's peak sits inside each corner.
            self.edges.clear();
            self.edges.extend(f.edge_points().iter().map(|p| Point2::new(p.x as f64, p.y as f64)));
            servo::refine::refine_corners(
                &mut self.matched,
                &self.edges,
                &servo::refine::RefineParams::default(),
                REFINE_MAX_SHIFT_PX,
            );
        }
        let act = self.guard.update(self.tracked);
        let lost = LawOutput { faults: faults::FEATURES_LOST, ..LawOutput::HOLD };
        if state != MatchState::Matched || !act {
            return lost;
        }
        let error_px = self.matched.iter().zip(&self.desired_px).map(|(m, d)| (m - d).norm()).fold(0.0, f64::max);
        for ((c, n), px) in self.current.iter_mut().zip(self.normalised.iter_mut()).zip(&self.matched) {
            c.n = self.camera.normalise(*px);
            *n = c.n;
        }
        // On a degenerate view the last good depths stay.
        if servo::planar_depths(&self.plane, &self.normalised, &mut self.depths).is_ok() {
            for (c, z) in self.current.iter_mut().zip(&self.depths) {
                c.z = *z;
            }
        }
        let Ok(out) = self.task.compute(&self.current) else {
            return LawOutput { error_px, ..lost };
        };
        let s = dls::solve_tool_at(&self.chain, q, &out.twist, &self.params);
        let faults = if s.state == kinematics::SingularityState::Clear { 0 } else { faults::SINGULARITY };
        let pull = self.avoidance.map_or(Joints::zeros(), |a| {
            dls::limit_pull_beside_task(&self.chain, q, &out.gradient, error_px, a) * s.scale
        });
        LawOutput { velocity: s.qd + pull, error_px, servoing: true, faults }
    }
}

#[cfg(test)]
mod tests {
    #[test]
    fn a_straight_path_is_refused_naming_its_key_and_joint_limit_avoidance_is_taken() {
        let mut cell = rt_config::demo();
        cell.servo.path = rt_config::PathConfig::Straight { duration_s: 3.0 };
        let e = super::IbvsLaw::new(&cell).err().expect("a straight path is refused").to_string();
        assert!(e.contains("servo.path") && e.contains("ravs sim"), "{e}");
        cell.servo.path = rt_config::PathConfig::Direct;
        cell.servo.joint_limit_avoidance = Some(rt_config::JointLimitAvoidance { gain: 0.5, fade_px: 20.0 });
        assert!(super::IbvsLaw::new(&cell).is_ok());
    }
}
