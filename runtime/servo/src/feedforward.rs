//! Estimating how a moving target moves the features, for a feedforward term.
//!
//! The error obeys ė = L v + ∂e/∂t: the camera's own motion (L v, known from the joint
//! encoders) plus what the target's motion adds. Per error coordinate a Kalman filter with the
//! state (e, ∂e/∂t, ∂²e/∂t²) predicts e from the camera-induced rate and the estimated target
//! rate and acceleration, and corrects all three with the measured error; the acceleration
//! follows a random walk (a constant-acceleration model, white jerk). A target on a line is
//! followed without a lag error, and one that swings (a sine, a conveyor's start and stop)
//! with a lag of the order of its jerk, not of its acceleration as a constant-velocity model
//! leaves. Every coordinate has the same model and noise, so one 3x3 covariance and one gain
//! serve them all. The control law then adds −L⁺ ∂ê/∂t to −λ L⁺ e.

use nalgebra::{Matrix3, Vector2, Vector3};

/// Noise figures of the filter.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct MotionNoise {
    /// Standard deviation of the error measurement (normalised image units).
    pub measurement: f64,
    /// How fast the target-induced acceleration may change: its random walk's standard
    /// deviation per √s (normalised units per s² per √s).
    pub acceleration_change: f64,
}

impl Default for MotionNoise {
    fn default() -> Self {
        // About 0.2 px of detection noise at f = 1000 px; accelerations that wander by
        // 0.5 /s² per √s (a 3 cm sine of 4 s at 0.5 m swings by about 0.15 /s³).
        Self { measurement: 2e-4, acceleration_change: 0.5 }
    }
}

/// The estimator of the target-induced error rate ∂e/∂t, one per feature coordinate.
#[derive(Clone, Debug)]
pub struct TargetMotion {
    noise: MotionNoise,
    error: Vec<Vector2<f64>>,
    rate: Vec<Vector2<f64>>,
    acceleration: Vec<Vector2<f64>>,
    covariance: Matrix3<f64>,
    primed: bool,
}

impl TargetMotion {
    /// An estimator for `points` point features.
    pub fn new(points: usize, noise: MotionNoise) -> Self {
        Self {
            noise,
            error: vec![Vector2::zeros(); points],
            rate: vec![Vector2::zeros(); points],
            acceleration: vec![Vector2::zeros(); points],
            covariance: Matrix3::zeros(),
            primed: false,
        }
    }

    /// Forgets everything (after a feature loss: the motion before it says nothing now).
    pub fn reset(&mut self) {
        self.primed = false;
        self.rate.iter_mut().for_each(|r| *r = Vector2::zeros());
        self.acceleration.iter_mut().for_each(|a| *a = Vector2::zeros());
    }

    /// The estimated target-induced rate of each feature's error.
    pub fn rate(&self) -> &[Vector2<f64>] {
        &self.rate
    }

    /// Takes the measured `error` of each feature and the rate `camera_rate` (L v) the camera's
    /// motion caused over the `dt` seconds since the previous call.
    pub fn update(&mut self, error: &[Vector2<f64>], camera_rate: &[Vector2<f64>], dt: f64) {
        assert_eq!(error.len(), self.error.len(), "one error per feature");
        let r = self.noise.measurement * self.noise.measurement;
        if !(self.primed && dt.is_finite() && dt > 0.0) {
            self.error.copy_from_slice(error);
            self.rate.iter_mut().for_each(|x| *x = Vector2::zeros());
            self.acceleration.iter_mut().for_each(|x| *x = Vector2::zeros());
            // Unknown motion: a wide prior, so the first frames set it.
            self.covariance = Matrix3::from_diagonal(&Vector3::new(r, 1.0, 100.0));
            self.primed = true;
            return;
        }
        let f = Matrix3::new(1.0, dt, dt * dt / 2.0, 0.0, 1.0, dt, 0.0, 0.0, 1.0);
        // White jerk of density q, integrated over the step.
        let q = self.noise.acceleration_change * self.noise.acceleration_change;
        let (d2, d3) = (dt * dt, dt * dt * dt);
        let process = Matrix3::new(
            d2 * d3 / 20.0,
            d2 * d2 / 8.0,
            d3 / 6.0,
            d2 * d2 / 8.0,
            d3 / 3.0,
            d2 / 2.0,
            d3 / 6.0,
            d2 / 2.0,
            dt,
        ) * q;
        let p = f * self.covariance * f.transpose() + process;
        let s = p[(0, 0)] + r;
        let gain = Vector3::new(p[(0, 0)], p[(1, 0)], p[(2, 0)]) / s;
        self.covariance = (Matrix3::identity() - gain * Vector3::x().transpose()) * p;
        let states = self.error.iter_mut().zip(self.rate.iter_mut()).zip(self.acceleration.iter_mut());
        for ((((e, x), a), z), u) in states.zip(error).zip(camera_rate) {
            let predicted = *e + (u + *x) * dt + *a * (dt * dt / 2.0);
            *x += *a * dt;
            let innovation = z - predicted;
            *e = predicted + innovation * gain[0];
            *x += innovation * gain[1];
            *a += innovation * gain[2];
        }
    }
}
