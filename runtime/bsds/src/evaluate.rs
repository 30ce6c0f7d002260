//! Per-image counts at each threshold and their collection into ODS, OIS and AP, following
//! `evaluation_bdry_image.m` and `collect_eval_bdry.m` of the official benchmark.

use crate::correspond::correspond;
use crate::map::BinaryMap;
use crate::thin::thin;
use serde::Serialize;

/// The benchmark's thresholds: `linspace(1/(n+1), 1-1/(n+1), n)` as MATLAB computes it.
pub fn thresholds(n: usize) -> Vec<f64> {
    let (a, b) = (1.0 / (n as f64 + 1.0), 1.0 - 1.0 / (n as f64 + 1.0));
    if n == 1 {
        return vec![b];
    }
    (0..n).map(|i| if i + 1 == n { b } else { a + i as f64 * (b - a) / (n as f64 - 1.0) }).collect()
}

/// Match counts of one image at each threshold.
#[derive(Clone, Debug, Default, PartialEq, Serialize)]
pub struct ImageCounts {
    /// Thresholds applied to the soft map.
    pub thresholds: Vec<f64>,
    /// Human boundary pixels matched, summed over annotators.
    pub cnt_r: Vec<u64>,
    /// Human boundary pixels, summed over annotators.
    pub sum_r: Vec<u64>,
    /// Machine pixels matched to any annotator.
    pub cnt_p: Vec<u64>,
    /// Machine pixels.
    pub sum_p: Vec<u64>,
}

/// Evaluates one soft boundary map (values in [0, 1], row-major) against the annotators' maps.
pub fn evaluate_image(
    pb: &[f64],
    width: usize,
    height: usize,
    gts: &[BinaryMap],
    nthresh: usize,
    max_dist: f64,
    thin_pb: bool,
) -> ImageCounts {
    let th = thresholds(nthresh);
    let mut out = ImageCounts { thresholds: th.clone(), ..Default::default() };
    let sum_gt: u64 = gts.iter().map(|g| g.count() as u64).sum();
    let mut last: Option<(BinaryMap, u64, u64)> = None;
    for &t in &th {
        let mut bmap = BinaryMap { width, height, data: pb.iter().map(|&v| v >= t).collect() };
        if thin_pb {
            thin(&mut bmap);
        }
        // Binary maps give the same thresholded map again and again: match it once.
        let (cnt_r, cnt_p) = match &last {
            Some((prev, r, p)) if prev.data == bmap.data => (*r, *p),
            _ => {
                let mut acc = vec![false; bmap.data.len()];
                let mut cnt_r = 0u64;
                for g in gts {
                    let c = correspond(&bmap, g, max_dist);
                    for (a, m) in acc.iter_mut().zip(&c.matched1) {
                        *a |= *m;
                    }
                    cnt_r += c.pairs as u64;
                }
                (cnt_r, acc.iter().filter(|&&a| a).count() as u64)
            }
        };
        out.cnt_r.push(cnt_r);
        out.sum_r.push(sum_gt);
        out.cnt_p.push(cnt_p);
        out.sum_p.push(bmap.count() as u64);
        last = Some((bmap, cnt_r, cnt_p));
    }
    out
}

/// Precision, recall and F at a threshold.
#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize)]
pub struct ThresholdScore {
    /// The threshold.
    pub threshold: f64,
    /// Recall.
    pub recall: f64,
    /// Precision.
    pub precision: f64,
    /// F-measure.
    pub f: f64,
}

/// The best threshold of one image (interpolated as the benchmark does).
#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize)]
pub struct ImageScore {
    /// 1-based index of the image in the evaluated list.
    pub index: usize,
    /// Best score over thresholds.
    pub best: ThresholdScore,
}

/// The benchmark's summary of a set of images.
#[derive(Clone, Debug, Default, PartialEq, Serialize)]
pub struct Summary {
    /// Optimal dataset scale: best interpolated F of the summed counts.
    pub ods: ThresholdScore,
    /// Optimal image scale: counts at each image's best threshold, summed.
    pub ois: ThresholdScore,
    /// Average precision: area under the interpolated P(R) curve.
    pub ap: f64,
    /// Dataset P/R/F at each threshold.
    pub per_threshold: Vec<ThresholdScore>,
    /// Each image's best threshold.
    pub per_image: Vec<ImageScore>,
}

/// 2PR / (P + R), 0 when both are 0.
pub fn fmeasure(r: f64, p: f64) -> f64 {
    let s = p + r;
    2.0 * p * r / if s == 0.0 { 1.0 } else { s }
}

fn ratio(c: u64, s: u64) -> f64 {
    c as f64 / if s == 0 { 1.0 } else { s as f64 }
}

/// Best F over thresholds, interpolating 100 points between consecutive thresholds.
fn max_f(t: &[f64], r: &[f64], p: &[f64]) -> ThresholdScore {
    let mut best = ThresholdScore { threshold: t[0], recall: r[0], precision: p[0], f: fmeasure(r[0], p[0]) };
    for i in 1..t.len() {
        for k in 0..100 {
            let d = k as f64 / 99.0;
            let tt = t[i] * d + t[i - 1] * (1.0 - d);
            let rr = r[i] * d + r[i - 1] * (1.0 - d);
            let pp = p[i] * d + p[i - 1] * (1.0 - d);
            let f = fmeasure(rr, pp);
            if f > best.f {
                best = ThresholdScore { threshold: tt, recall: rr, precision: pp, f };
            }
        }
    }
    best
}

/// Area under the precision-recall curve: P interpolated at R = 0, 0.01, ..., 1 between the
/// distinct recalls (the last threshold of each), 0 outside their range.
fn average_precision(r: &[f64], p: &[f64]) -> f64 {
    let mut pts: Vec<(f64, f64)> = Vec::new();
    let mut order: Vec<usize> = (0..r.len()).collect();
    order.sort_by(|&a, &b| r[a].total_cmp(&r[b]).then(a.cmp(&b)));
    for i in order {
        match pts.last_mut() {
            Some(last) if last.0 == r[i] => *last = (r[i], p[i]),
            _ => pts.push((r[i], p[i])),
        }
    }
    if pts.len() < 2 {
        return 0.0;
    }
    let mut area = 0.0;
    for k in 0..=100 {
        let ri = k as f64 * 0.01;
        if ri < pts[0].0 || ri > pts[pts.len() - 1].0 {
            continue;
        }
        let j = pts.partition_point(|q| q.0 < ri).max(1).min(pts.len() - 1);
        let (a, b) = (pts[j - 1], pts[j]);
        area += a.1 + (b.1 - a.1) * (ri - a.0) / (b.0 - a.0);
    }
    area * 0.01
}

/// Collects per-image counts (all at the same thresholds) into the benchmark summary.
pub fn collect(images: &[ImageCounts]) -> Summary {
    let Some(first) = images.first() else { return Summary::default() };
    let t = &first.thresholds;
    let n = t.len();
    let (mut cr, mut sr, mut cp, mut sp) = (vec![0u64; n], vec![0u64; n], vec![0u64; n], vec![0u64; n]);
    let (mut cr_max, mut sr_max, mut cp_max, mut sp_max) = (0u64, 0u64, 0u64, 0u64);
    let mut per_image = Vec::with_capacity(images.len());
    for (idx, im) in images.iter().enumerate() {
        let r: Vec<f64> = (0..n).map(|k| ratio(im.cnt_r[k], im.sum_r[k])).collect();
        let p: Vec<f64> = (0..n).map(|k| ratio(im.cnt_p[k], im.sum_p[k])).collect();
        per_image.push(ImageScore { index: idx + 1, best: max_f(t, &r, &p) });
        // OIS takes each image's counts at its best (uninterpolated) threshold, first on ties.
        let f: Vec<f64> = (0..n).map(|k| fmeasure(r[k], p[k])).collect();
        let best = (0..n).fold(0, |b, k| if f[k] > f[b] { k } else { b });
        cr_max += im.cnt_r[best];
        sr_max += im.sum_r[best];
        cp_max += im.cnt_p[best];
        sp_max += im.sum_p[best];
        for k in 0..n {
            cr[k] += im.cnt_r[k];
            sr[k] += im.sum_r[k];
            cp[k] += im.cnt_p[k];
            sp[k] += im.sum_p[k];
        }
    }
    let r: Vec<f64> = (0..n).map(|k| ratio(cr[k], sr[k])).collect();
    let p: Vec<f64> = (0..n).map(|k| ratio(cp[k], sp[k])).collect();
    let per_threshold = (0..n)
        .map(|k| ThresholdScore { threshold: t[k], recall: r[k], precision: p[k], f: fmeasure(r[k], p[k]) })
        .collect();
    let (ro, po) = (ratio(cr_max, sr_max), ratio(cp_max, sp_max));
    Summary {
        ods: max_f(t, &r, &p),
        ois: ThresholdScore { threshold: f64::NAN, recall: ro, precision: po, f: fmeasure(ro, po) },
        ap: average_precision(&r, &p),
        per_threshold,
        per_image,
    }
}
