//! Estimating how a moving target moves the features, for a feedforward term.
//!
//! The error obeys ė = L v + ∂e/∂t: the camera's own motion (L v, known from the joint
//! encoders) plus what the target's motion adds. Per error coordinate a Kalman filter with the
//! state (e, ∂e/∂t) predicts e from the camera-induced rate and the estimated target rate, and
//! corrects both with the measured error; ∂e/∂t follows a random walk. Every coordinate has the
//! same model and noise, so one 2x2 covariance and one gain serve them all. The control law
//! then adds −L⁺ ∂ê/∂t to −λ L⁺ e and a target moving at constant velocity is followed without
//! a lag error.

use nalgebra::{Matrix2, Vector2};

/// Noise figures of the filter.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct MotionNoise {
    /// Standard deviation of the error measurement (normalised image units).
    pub measurement: f64,
    /// How fast the target-induced rate may change: its random walk's standard deviation per
    /// √s (normalised units per second per √s).
    pub rate_change: f64,
}

impl Default for MotionNoise {
    fn default() -> Self {
        // About 0.2 px of detection noise at f = 1000 px; rates that wander by 0.05 /s per √s.
        Self { measurement: 2e-4, rate_change: 0.05 }
    }
}

/// The estimator of the target-induced error rate ∂e/∂t, one per feature coordinate.
#[derive(Clone, Debug)]
pub struct TargetMotion {
    noise: MotionNoise,
    error: Vec<Vector2<f64>>,
    rate: Vec<Vector2<f64>>,
    covariance: Matrix2<f64>,
    primed: bool,
}

impl TargetMotion {
    /// An estimator for `points` point features.
    pub fn new(points: usize, noise: MotionNoise) -> Self {
        Self {
            noise,
            error: vec![Vector2::zeros(); points],
            rate: vec![Vector2::zeros(); points],
            covariance: Matrix2::zeros(),
            primed: false,
        }
    }

    /// Forgets everything (after a feature loss: the rate before it says nothing now).
    pub fn reset(&mut self) {
        self.primed = false;
        self.rate.iter_mut().for_each(|r| *r = Vector2::zeros());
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
            // Unknown rate: a wide prior, so the first frames set it.
            self.covariance = Matrix2::new(r, 0.0, 0.0, 1.0);
            self.primed = true;
            return;
        }
        let f = Matrix2::new(1.0, dt, 0.0, 1.0);
        let q = self.noise.rate_change * self.noise.rate_change * dt;
        let process = Matrix2::new(q * dt * dt / 3.0, q * dt / 2.0, q * dt / 2.0, q);
        let p = f * self.covariance * f.transpose() + process;
        let s = p[(0, 0)] + r;
        let gain = Vector2::new(p[(0, 0)] / s, p[(1, 0)] / s);
        self.covariance = (Matrix2::identity() - gain * Vector2::new(1.0, 0.0).transpose()) * p;
        for ((e, x), (z, u)) in self.error.iter_mut().zip(self.rate.iter_mut()).zip(error.iter().zip(camera_rate)) {
            let predicted = *e + (u + *x) * dt;
            let innovation = z - predicted;
            *e = predicted + innovation * gain[0];
            *x += innovation * gain[1];
        }
    }
}
