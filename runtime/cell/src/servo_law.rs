//! The IBVS law behind [`crate::control::Law`]: the corners of each feature set are matched to
//! the target's model points, the task gives a camera twist, damped least squares turns it
//! into joint velocities. Runs at the vision rate on the servo thread (on each new feature
//! set); the cycle only reads the last result. Nothing allocates per feature set.

use crate::control::{Law, LawOutput};
use crate::error::CellError;
use kinematics::{Chain, DlsParams, Joints, dls};
use nalgebra::{Point2, Point3};
use rt_config::{CameraSource, CellConfig};
use servo::{Correspondence, DepthMode, LossGuard, MatchState, PinholeCamera, PointFeature, Task};
use shm_schemas::{FeatureSet, MAX_CORNERS, faults};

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
}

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
        let diagonal = (cell.camera.width as f64).hypot(cell.camera.height as f64);
        let mut matcher = Correspondence::new(4, (0.03 * diagonal).max(8.0), MAX_CORNERS);
        // Where the target is expected first: where the synthetic scene puts it, or (a real
        // camera) near the goal image.
        let hint = match cell.camera.source {
            CameraSource::Synthetic => project(&cell.camera.synthetic.pose.isometry()),
            CameraSource::Images => desired_px.clone(),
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
        })
    }
}

impl Law for IbvsLaw {
    fn on_features(&mut self, f: &FeatureSet, q: &Joints) -> LawOutput {
        self.corners.clear();
        self.corners.extend(f.corners().iter().map(|c| Point2::new(c.x as f64, c.y as f64)));
        let state = self.matcher.update(&self.corners, &mut self.matched);
        let act = self.guard.update(state == MatchState::Matched);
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
        LawOutput { velocity: s.qd, error_px, servoing: true, faults }
    }
}
