//! The figures of a run, as the paper and ViSP report them.

use crate::run::Trace;
use nalgebra::Point2;
use serde::Serialize;

/// What a run achieved.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct Metrics {
    /// Scenario name.
    pub scenario: String,
    /// Whether the error the servo sees ends, and stays, below the threshold.
    pub converged: bool,
    /// Time from which the error stays below the threshold, s (None: never).
    pub time_to_converge_s: Option<f64>,
    /// Vision frames (servo iterations) until then.
    pub iterations: Option<usize>,
    /// Largest feature error at the end, as the servo sees it, px.
    pub final_error_px: f64,
    /// Largest error of the exact projections at the end, px.
    pub final_true_error_px: f64,
    /// Final error of the target's position in the camera frame, mm.
    pub final_translation_error_mm: f64,
    /// Final error of its orientation, degrees.
    pub final_rotation_error_deg: f64,
    /// How far any feature went past its goal along its initial error, px.
    pub overshoot_px: f64,
    /// Largest distance of a feature's image path from the straight line to its goal, px.
    pub max_path_deviation_px: f64,
    /// The same, feature by feature, px.
    pub path_deviation_px: Vec<f64>,
    /// Length of each feature's image path over its straight start-to-goal distance (None
    /// for a feature that starts within a pixel of its goal).
    pub path_length_ratio: Vec<Option<f64>>,
    /// The scenario's bounds the run went beyond, in words; empty when it kept them.
    pub bounds_exceeded: Vec<String>,
    /// Smallest distance of a feature to the image border over the run, px.
    pub min_border_distance_px: f64,
    /// Smallest distance of a joint to its limit, degrees.
    pub joint_limit_margin_deg: f64,
    /// RMS of the feature error in the steady state, px.
    pub steady_state_rms_px: f64,
    /// Vision frames where features were lost.
    pub lost_frames: usize,
    /// Median servo-law time per frame (correspondence excluded), µs.
    pub servo_median_us: f64,
    /// Vision frames simulated.
    pub frames: usize,
    /// Whether the feedforward was on.
    pub compensation: bool,
    /// Whether features were exact projections.
    pub ideal_features: bool,
    /// Wall time of the run, s.
    pub wall_s: f64,
}

impl Metrics {
    /// The figures of `trace`.
    pub fn of(trace: &Trace) -> Self {
        let s = &trace.samples;
        let below = |e: f64| e.is_finite() && e < trace.converged_px;
        let first_stay =
            s.iter().rposition(|x| !below(x.error_px)).map_or(Some(0), |i| (i + 1 < s.len()).then_some(i + 1));
        let converged = first_stay.is_some() && !s.is_empty();
        let last = s.last();
        let (w, h) = trace.size;
        let (mut overshoot, mut border) = (0.0f64, f64::INFINITY);
        let (mut deviations, mut ratios) = (Vec::new(), Vec::new());
        if let Some(first) = s.first() {
            for (i, (&start, &goal)) in first.truth.iter().zip(&trace.desired_truth).enumerate() {
                let e0 = start - goal;
                let along = (e0.norm() > 1.0).then(|| e0 / e0.norm());
                let (mut deviation, mut length) = (0.0f64, 0.0);
                for (k, x) in s.iter().enumerate() {
                    let p = x.truth[i];
                    if let Some(u) = along {
                        overshoot = overshoot.max(-(p - goal).dot(&u));
                    }
                    deviation = deviation.max(distance_to_segment(p, start, goal));
                    border = border.min(p.x).min(p.y).min((w - 1) as f64 - p.x).min((h - 1) as f64 - p.y);
                    if k > 0 {
                        length += (p - s[k - 1].truth[i]).norm();
                    }
                }
                deviations.push(deviation);
                ratios.push(along.map(|_| length / e0.norm()));
            }
        }
        let deviation = deviations.iter().copied().fold(0.0, f64::max);
        let longest = ratios.iter().flatten().copied().fold(1.0, f64::max);
        let mut exceeded = Vec::new();
        if let Some(b) = trace.bounds.max_path_deviation_px.filter(|&b| deviation > b) {
            exceeded.push(format!("a feature went {deviation:.2} px from its straight line (bound {b} px)"));
        }
        if let Some(b) = trace.bounds.max_path_length_ratio.filter(|&b| longest > b) {
            exceeded.push(format!("a feature's path is {longest:.3} times its straight line (bound {b})"));
        }
        if let Some(b) = trace.bounds.max_overshoot_px.filter(|&b| overshoot > b) {
            exceeded.push(format!("a feature passed its goal by {overshoot:.3} px (bound {b} px)"));
        }
        let margin = s
            .iter()
            .flat_map(|x| x.q.iter().zip(&trace.joint_ranges).map(|(q, (lo, hi))| (q - lo).min(hi - q)))
            .fold(f64::INFINITY, f64::min)
            .to_degrees();
        let (mut sum, mut count) = (0.0, 0usize);
        for x in s.iter().filter(|x| x.t >= trace.steady_state_after_s && x.matched) {
            for (p, d) in x.measured.iter().zip(&trace.desired) {
                sum += (p - d).norm_squared();
                count += 1;
            }
        }
        let mut servo = trace.servo_us.clone();
        servo.sort_by(f64::total_cmp);
        Self {
            scenario: trace.scenario.clone(),
            converged,
            time_to_converge_s: first_stay.filter(|_| converged).map(|i| s[i].t),
            iterations: first_stay.filter(|_| converged),
            final_error_px: last.map_or(f64::NAN, |x| x.error_px),
            final_true_error_px: last.map_or(f64::NAN, |x| x.true_error_px),
            final_translation_error_mm: trace.final_translation_error_m * 1e3,
            final_rotation_error_deg: trace.final_rotation_error_rad.to_degrees(),
            overshoot_px: overshoot.max(0.0),
            max_path_deviation_px: deviation,
            path_deviation_px: deviations,
            path_length_ratio: ratios,
            bounds_exceeded: exceeded,
            min_border_distance_px: border,
            joint_limit_margin_deg: margin,
            steady_state_rms_px: if count > 0 { (sum / count as f64).sqrt() } else { f64::NAN },
            lost_frames: s.iter().filter(|x| !x.matched).count(),
            servo_median_us: servo.get(servo.len() / 2).copied().unwrap_or(f64::NAN),
            frames: s.len(),
            compensation: trace.compensation,
            ideal_features: trace.ideal_features,
            wall_s: trace.wall_s,
        }
    }

    /// The table a person reads.
    pub fn table(&self) -> String {
        let opt = |v: Option<f64>, unit: &str| v.map_or("never".to_string(), |v| format!("{v:.3} {unit}"));
        let rows: Vec<(&str, String)> = vec![
            (
                "scenario",
                format!(
                    "{} ({} features, compensation {})",
                    self.scenario,
                    if self.ideal_features { "ideal" } else { "detected" },
                    if self.compensation { "on" } else { "off" }
                ),
            ),
            ("converged", self.converged.to_string()),
            ("time to converge", opt(self.time_to_converge_s, "s")),
            ("iterations", self.iterations.map_or("-".into(), |i| i.to_string())),
            ("final error (servo)", format!("{:.3} px", self.final_error_px)),
            ("final error (exact)", format!("{:.3} px", self.final_true_error_px)),
            (
                "final pose error",
                format!("{:.2} mm, {:.3} deg", self.final_translation_error_mm, self.final_rotation_error_deg),
            ),
            ("overshoot", format!("{:.3} px", self.overshoot_px)),
            ("max path deviation", format!("{:.2} px", self.max_path_deviation_px)),
            (
                "per feature",
                self.path_deviation_px.iter().map(|d| format!("{d:.1}")).collect::<Vec<_>>().join(", ") + " px",
            ),
            (
                "path / straight line",
                self.path_length_ratio
                    .iter()
                    .map(|r| r.map_or("-".to_string(), |r| format!("{r:.3}")))
                    .collect::<Vec<_>>()
                    .join(", "),
            ),
            ("min border distance", format!("{:.1} px", self.min_border_distance_px)),
            ("joint-limit margin", format!("{:.1} deg", self.joint_limit_margin_deg)),
            ("steady-state RMS", format!("{:.3} px", self.steady_state_rms_px)),
            ("lost frames", self.lost_frames.to_string()),
            ("servo law per frame", format!("{:.1} µs median", self.servo_median_us)),
            ("frames / wall time", format!("{} / {:.2} s", self.frames, self.wall_s)),
        ];
        let mut rows: String = rows.iter().map(|(k, v)| format!("{k:<22} {v}\n")).collect();
        for e in &self.bounds_exceeded {
            rows += &format!("{:<22} {e}\n", "BOUND EXCEEDED");
        }
        rows
    }
}

fn distance_to_segment(p: Point2<f64>, a: Point2<f64>, b: Point2<f64>) -> f64 {
    let ab = b - a;
    let len2 = ab.norm_squared();
    let t = if len2 > 0.0 { ((p - a).dot(&ab) / len2).clamp(0.0, 1.0) } else { 0.0 };
    (p - (a + ab * t)).norm()
}
