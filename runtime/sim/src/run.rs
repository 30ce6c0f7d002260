//! The simulation loop.

use crate::scenario::Scenario;
use kinematics::RobotChain;
use kinematics::{DlsParams, Joints, Limiter, Secondary, dls};
use nalgebra::{Isometry3, Point2, Point3, Vector2, Vector6};
use rt_config::{CellConfig, ConfigError};
use scene::{Lighting, Renderer, Target};
use servo::visibility::in_image;
use servo::{CameraModel, ServoSettings};
use servo::{
    Correspondence, DepthMode, LossGuard, MatchState, MotionNoise, PathTask, PinholeCamera, PointFeature, TargetMotion,
    Task, Twist, interaction_matrix,
};
use std::time::Instant;
use thiserror::Error;
use vision::DetectorConfig;
use vision::{EdgeDetector, Frame, GreyView};

/// Why a simulation could not run.
#[derive(Debug, Error)]
pub enum SimError {
    /// A bad scenario or cell file.
    #[error(transparent)]
    Config(#[from] ConfigError),
    /// The robot description was refused.
    #[error("robot: {0}")]
    Kinematics(#[from] kinematics::KinematicsError),
    /// The servo task was refused.
    #[error("servo: {0}")]
    Servo(#[from] servo::ServoError),
    /// The vision pipeline was refused.
    #[error("vision: {0}")]
    Vision(#[from] vision::VisionError),
    /// The renderer was refused.
    #[error("scene: {0}")]
    Scene(#[from] scene::SceneError),
    /// The target is not fully seen where it must be.
    #[error("scenario {scenario}: at the {pose} pose {what}")]
    NotSeen {
        /// The scenario.
        scenario: String,
        /// Which pose: "start" or "goal".
        pose: &'static str,
        /// What the camera cannot see.
        what: String,
    },
}

/// Choices of a run beyond the scenario.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Options {
    /// Exact projections instead of detected corners.
    pub ideal_features: bool,
    /// Overrides the scenario's feedforward choice.
    pub compensation: Option<bool>,
    /// Vision threads (1: serial).
    pub threads: usize,
}

impl Default for Options {
    fn default() -> Self {
        Self { ideal_features: false, compensation: None, threads: 1 }
    }
}

/// One vision frame of the run.
#[derive(Clone, Debug, PartialEq)]
pub struct Sample {
    /// Simulated time, s.
    pub t: f64,
    /// The features the servo saw, px (the exact ones with ideal features); empty when lost.
    pub measured: Vec<Point2<f64>>,
    /// Exact projections of the model points, px.
    pub truth: Vec<Point2<f64>>,
    /// Largest feature error the servo saw, px (NaN when lost).
    pub error_px: f64,
    /// Largest error of the exact projections from the exact desired ones, px.
    pub true_error_px: f64,
    /// Joint positions, rad.
    pub q: Joints,
    /// Commanded camera twist (camera frame).
    pub twist: Twist,
    /// Whether every feature was matched.
    pub matched: bool,
    /// Whether the servo acted on them (not while lost, nor until they are back for a while).
    pub active: bool,
}

/// Everything a run recorded.
#[derive(Clone, Debug)]
pub struct Trace {
    /// The scenario's name.
    pub scenario: String,
    /// Image size.
    pub size: (usize, usize),
    /// Desired features as the servo has them, px.
    pub desired: Vec<Point2<f64>>,
    /// Exact desired projections, px.
    pub desired_truth: Vec<Point2<f64>>,
    /// One entry per vision frame.
    pub samples: Vec<Sample>,
    /// Joint ranges, rad.
    pub joint_ranges: [(f64, f64); 6],
    /// Final translation error of the target pose in the camera frame, m.
    pub final_translation_error_m: f64,
    /// Final rotation error, rad.
    pub final_rotation_error_rad: f64,
    /// Whether the feedforward was on.
    pub compensation: bool,
    /// Whether features were exact.
    pub ideal_features: bool,
    /// Error threshold of convergence, px.
    pub converged_px: f64,
    /// Start of the steady state, s.
    pub steady_state_after_s: f64,
    /// Wall time of the servo law per frame, µs.
    pub servo_us: Vec<f64>,
    /// Wall time of the whole run, s.
    pub wall_s: f64,
    /// What the run must stay within.
    pub bounds: crate::scenario::Bounds,
}

/// Runs `scenario` in the cell `cell`, with the secondary tasks its servo settings ask for.
pub fn simulate(scenario: &Scenario, cell: &CellConfig, options: &Options) -> Result<Trace, SimError> {
    let secondary = Secondary::configured(scenario.servo_config(cell).joint_limit_avoidance.as_ref());
    simulate_with(scenario, cell, options, secondary)
}

/// Runs `scenario` in the cell `cell` with the secondary tasks `secondary` beside the visual
/// one (in place of those of the servo settings).
pub fn simulate_with(
    scenario: &Scenario,
    cell: &CellConfig,
    options: &Options,
    mut secondary: Secondary,
) -> Result<Trace, SimError> {
    let wall = Instant::now();
    let (width, height, camera) = match &scenario.camera {
        Some(c) => (c.width, c.height, c.intrinsics.model()),
        None => (cell.camera.width, cell.camera.height, cell.camera.model()),
    };
    let chain = cell.robot.chain()?.with_tool(cell.robot.hand_eye.isometry());
    let limiter = Limiter::new(*chain.limits(), 1.0 / scenario.run.cycle_hz)?;
    let servo_config = scenario.servo_config(cell);
    let compensation = options.compensation.unwrap_or(scenario.run.compensation);
    let depth_mode = if scenario.run.depth == "desired" { DepthMode::Desired } else { DepthMode::Current };
    let estimate_depth = scenario.run.depth == "estimated";

    let target = Target::polygon(scenario.target_polygon())?;
    let model = target.points();
    let n = model.len();
    let lighting = Lighting {
        gradient: scenario.target.gradient,
        noise_sigma: scenario.target.noise_sigma,
        seed: scenario.run.seed,
        ..Lighting::default()
    };
    let mut eyes = Eyes::new(camera, width, height, lighting, cell, options, n)?;

    let mut q = Joints::from_iterator(cell.robot.home_deg.iter().map(|d| d.to_radians()));
    let w_m_c0 = chain.forward(&q);
    let c0_m_o = scenario.start_pose();
    let target_at = |t: f64| w_m_c0 * scenario.displacement(t) * c0_m_o;
    let goal = scenario.goal_pose();

    let desired_truth = project_all(&camera, &goal, &model);
    check_inside(&desired_truth, width, height, scenario, "goal")?;
    check_inside(&project_all(&camera, &c0_m_o, &model), width, height, scenario, "start")?;
    // Teach by showing: the desired features are what vision sees at the goal pose, so any
    // bias of the detector is the same in the current and the desired image.
    let desired = eyes.see(&target, &goal, &model, &desired_truth).ok_or_else(|| SimError::NotSeen {
        scenario: scenario.name.clone(),
        pose: "goal",
        what: format!("vision does not find all {n} corners of the target"),
    })?;
    let desired_features: Vec<PointFeature> =
        desired.iter().zip(&model).map(|(px, p)| PointFeature { n: camera.normalise(*px), z: (goal * p).z }).collect();
    // A straight path: the desired features travel from where the servo first acts to the
    // goal, and the law tracks them.
    let mut task = PathTask::new(
        Task::new(desired_features.clone(), servo_config.gain(), servo_config.interaction_at(), depth_mode)?,
        servo_config.approach(),
    )?;
    // The operator's hint for acquisition: where the target appears at the start.
    eyes.acquire(&project_all(&camera, &c0_m_o, &model));

    let dls_params = DlsParams::default();
    let mut motion = TargetMotion::new(
        n,
        MotionNoise {
            measurement: scenario.run.measurement_px / camera.fx,
            acceleration_change: scenario.run.acceleration_change_px / camera.fx,
        },
    );
    let cycles = (scenario.run.duration_s * scenario.run.cycle_hz).round() as u64;
    let frame_period = 1.0 / scenario.run.vision_hz;
    let dt = limiter.dt();
    let (mut qd, mut qd_target) = (Joints::zeros(), Joints::zeros());
    let mut next_frame = 0.0f64;
    let mut last_frame: Option<(f64, Joints)> = None;
    let mut samples = Vec::with_capacity((scenario.run.duration_s / frame_period) as usize + 2);
    let mut servo_us = Vec::with_capacity(samples.capacity());
    let mut current = desired_features.clone();
    // Back in action after 10 good frames in a row (90 ms at 110 Hz).
    let mut guard = LossGuard::new(10);
    let mut errors = vec![Vector2::zeros(); n];
    let mut camera_rate = vec![Vector2::zeros(); n];
    let plane: Vec<Point2<f64>> = model.iter().map(|p| Point2::new(p.x, p.y)).collect();
    let (mut normalised, mut depths) = (vec![Point2::origin(); n], vec![0.0; n]);
    for k in 0..cycles {
        let t = k as f64 * dt;
        if t + 1e-9 >= next_frame {
            next_frame += frame_period;
            let w_m_c = chain.forward(&q);
            let c_m_o = w_m_c.inverse() * target_at(t);
            let truth = project_all(&camera, &c_m_o, &model);
            let seen = eyes.see(&target, &c_m_o, &model, &truth);
            let error_px = seen.as_ref().map_or(f64::NAN, |m| max_distance(m, &desired));
            let act = guard.update(seen.is_some());
            let started = Instant::now();
            let mut twist = Twist::zeros();
            if let Some(measured) = seen.as_ref().filter(|_| act) {
                for (i, (c, px)) in current.iter_mut().zip(measured).enumerate() {
                    *c = PointFeature { n: camera.normalise(*px), z: (c_m_o * model[i]).z };
                    errors[i] = c.n - desired_features[i].n;
                }
                if estimate_depth {
                    for (n, c) in normalised.iter_mut().zip(&current) {
                        *n = c.n;
                    }
                    if servo::planar_depths(&plane, &normalised, &mut depths).is_ok() {
                        for (c, z) in current.iter_mut().zip(&depths) {
                            c.z = *z;
                        }
                    }
                }
                if compensation {
                    // The camera's own share of the error rate, from the joints' mean velocity
                    // since the last frame (what the encoders tell).
                    let (since, v) = match last_frame {
                        Some((t0, q0)) if t > t0 => (t - t0, chain.tool_twist(&q, &((q - q0) / (t - t0)))),
                        _ => (0.0, Vector6::zeros()),
                    };
                    for (r, c) in camera_rate.iter_mut().zip(&current) {
                        *r = interaction_matrix(c.n.x, c.n.y, c.z) * v;
                    }
                    motion.update(&errors, &camera_rate, since);
                }
                let out = task.compute(&current, t, compensation.then(|| motion.rate()))?;
                twist = out.twist;
                qd_target = dls::solve_tool_at(&chain, &q, &twist, &dls_params).qd;
                // Beside the task, within what leaves the error norm's decrease alone.
                qd_target += secondary.joint_velocity(&chain, &q, &out.gradient, error_px);
            } else {
                // Feature loss (or not yet back for long enough): ramp to zero (the limiter
                // bounds the deceleration) and hold.
                qd_target = Joints::zeros();
                motion.reset();
                // Back in action, a new path from wherever the features are then.
                task.reset();
            }
            servo_us.push(started.elapsed().as_secs_f64() * 1e6);
            last_frame = Some((t, q));
            samples.push(Sample {
                t,
                true_error_px: max_distance(&truth, &desired_truth),
                error_px,
                matched: seen.is_some(),
                active: act && seen.is_some(),
                measured: seen.unwrap_or_default(),
                truth,
                q,
                twist,
            });
        }
        let (next, _) = limiter.limit(&q, &qd, &qd_target);
        qd = next;
        q += qd * dt;
    }
    let final_pose = chain.forward(&q).inverse() * target_at(cycles as f64 * dt);
    let delta = final_pose * goal.inverse();
    Ok(Trace {
        scenario: scenario.name.clone(),
        size: (width, height),
        desired,
        desired_truth,
        samples,
        joint_ranges: chain.limits().map(|l| (l.min, l.max)),
        final_translation_error_m: (final_pose.translation.vector - goal.translation.vector).norm(),
        final_rotation_error_rad: delta.rotation.angle(),
        compensation,
        ideal_features: options.ideal_features,
        converged_px: scenario.run.converged_px,
        steady_state_after_s: scenario.run.steady_state_after_s.unwrap_or(scenario.run.duration_s * 2.0 / 3.0),
        servo_us,
        wall_s: wall.elapsed().as_secs_f64(),
        bounds: scenario.bounds,
    })
}

/// What the servo sees: exact projections, or the corners vision finds in the rendered image
/// matched to the model points.
struct Eyes {
    ideal: bool,
    renderer: Renderer,
    detector: Option<EdgeDetector>,
    image: Vec<u8>,
    corners: Vec<Point2<f64>>,
    matcher: Correspondence,
    matched: Vec<Point2<f64>>,
    size: (usize, usize),
}

impl Eyes {
    fn new(
        camera: PinholeCamera,
        width: usize,
        height: usize,
        lighting: Lighting,
        cell: &CellConfig,
        options: &Options,
        points: usize,
    ) -> Result<Self, SimError> {
        let renderer = Renderer::new(camera, width, height, lighting)?;
        let params = cell.vision.detector_params();
        let max_corners = params.corners.max_corners;
        let detector = if options.ideal_features {
            None
        } else {
            let mut d = EdgeDetector::new(params, options.threads)?;
            d.prepare(width, height);
            Some(d)
        };
        // A feature moves less than this between frames once its velocity is predicted.
        let gate = (0.03 * (width as f64).hypot(height as f64)).max(8.0);
        Ok(Self {
            ideal: options.ideal_features,
            renderer,
            detector,
            image: vec![0; width * height],
            corners: Vec::with_capacity(max_corners),
            matcher: Correspondence::new(points, gate, max_corners),
            matched: vec![Point2::origin(); points],
            size: (width, height),
        })
    }

    fn acquire(&mut self, reference: &[Point2<f64>]) {
        self.matcher.acquire(reference);
    }

    /// The features at pose `c_m_o`, or None when not all are seen.
    fn see(
        &mut self,
        target: &Target,
        c_m_o: &Isometry3<f64>,
        model: &[Point3<f64>],
        truth: &[Point2<f64>],
    ) -> Option<Vec<Point2<f64>>> {
        let (w, h) = self.size;
        let inside = |p: &Point2<f64>| in_image(*p, w, h, 0.0);
        let in_front = model.iter().all(|p| (c_m_o * p).z > 0.0);
        if self.ideal {
            return (in_front && truth.iter().all(inside)).then(|| truth.to_vec());
        }
        if !self.matcher.acquired() {
            // The goal image: tracks start at the exact projections, the detected corners
            // nearest them become the desired features.
            self.matcher.acquire(truth);
        }
        self.renderer.render(target, c_m_o, &mut self.image);
        let detector = self.detector.as_mut().expect("detector when not ideal");
        let view = GreyView::new(&self.image, w, h, w).expect("rendered size is valid");
        let features = detector.detect(Frame::Grey(view)).expect("prepared size");
        self.corners.clear();
        self.corners.extend(features.corners.iter().map(|c| Point2::new(c.x as f64, c.y as f64)));
        let state = self.matcher.update(&self.corners, &mut self.matched);
        if state != MatchState::Matched {
            tracing::debug!(?state, "features lost");
        }
        (state == MatchState::Matched).then(|| self.matched.clone())
    }
}

fn project_all(camera: &PinholeCamera, c_m_o: &Isometry3<f64>, model: &[Point3<f64>]) -> Vec<Point2<f64>> {
    model.iter().map(|p| camera.project(&(c_m_o * p)).unwrap_or(Point2::new(f64::NAN, f64::NAN))).collect()
}

fn check_inside(
    px: &[Point2<f64>],
    w: usize,
    h: usize,
    scenario: &Scenario,
    pose: &'static str,
) -> Result<(), SimError> {
    match px.iter().position(|p| !in_image(*p, w, h, 0.0)) {
        None => Ok(()),
        Some(i) => Err(SimError::NotSeen {
            scenario: scenario.name.clone(),
            pose,
            what: format!(
                "target point {} projects to ({:.1}, {:.1}) px, outside the {w}x{h} image",
                i + 1,
                px[i].x,
                px[i].y
            ),
        }),
    }
}

fn max_distance(a: &[Point2<f64>], b: &[Point2<f64>]) -> f64 {
    a.iter().zip(b).map(|(p, q)| (p - q).norm()).fold(0.0, f64::max)
}
