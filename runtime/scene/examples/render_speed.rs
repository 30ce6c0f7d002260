//! The synthetic camera's cost per frame at a size: the exact render against the fast one
//! (precomputed paper and noise, the target's ink and outline redrawn), alternating, medians of
//! the rounds, in wall time and in CPU time of the whole process (all rayon threads). `cargo run --release -p scene --example render_speed [WIDTH HEIGHT FRAMES]`
//! (default 4096 2160 30, the kr16 profile's camera).

use nalgebra::{Isometry3, Vector3};
use scene::{Lighting, Renderer, Target};
use servo::PinholeCamera;
use std::time::Instant;

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let arg = |i: usize, d: usize| std::env::args().nth(i).and_then(|s| s.parse().ok()).unwrap_or(d);
    let (w, h, frames) = (arg(1, 4096), arg(2, 2160), arg(3, 30));
    let f = 3200.0 * w as f64 / 4096.0;
    let camera = PinholeCamera::ideal(f, f, (w as f64 - 1.0) / 2.0, (h as f64 - 1.0) / 2.0)?;
    let lighting = Lighting { noise_sigma: 1.0, ..Lighting::default() };
    let target = Target::square(0.1)?;
    let mut exact = Renderer::new(camera, w, h, lighting)?;
    let mut fast = Renderer::new(camera, w, h, lighting)?;
    let mut img = vec![0u8; w * h];
    // The demo's target 0.6 m ahead, turned a little, moving from frame to frame.
    let pose =
        |k: usize| Isometry3::new(Vector3::new(0.02 + 0.001 * k as f64, -0.01, 0.6), Vector3::new(0.05, -0.04, 0.17));
    fast.render_fast(&target, &pose(0), &mut img); // the backdrop is made on the first frame
    let cpu = || {
        let t = rustix::time::clock_gettime(rustix::time::ClockId::ProcessCPUTime);
        t.tv_sec as f64 * 1e3 + t.tv_nsec as f64 / 1e6
    };
    let (mut e, mut q, mut ec, mut qc) = (Vec::new(), Vec::new(), Vec::new(), Vec::new());
    for k in 0..frames {
        let (t, c) = (Instant::now(), cpu());
        exact.render(&target, &pose(k), &mut img);
        e.push(t.elapsed().as_secs_f64() * 1e3);
        ec.push(cpu() - c);
        let (t, c) = (Instant::now(), cpu());
        assert!(fast.render_fast(&target, &pose(k), &mut img));
        q.push(t.elapsed().as_secs_f64() * 1e3);
        qc.push(cpu() - c);
    }
    let median = |v: &mut Vec<f64>| {
        v.sort_by(f64::total_cmp);
        v[v.len() / 2]
    };
    let (me, mq, mec, mqc) = (median(&mut e), median(&mut q), median(&mut ec), median(&mut qc));
    let threads = rayon::current_num_threads();
    println!(
        "{w}x{h}, {threads} threads, {frames} frames each, alternating: exact {me:.2} ms ({mec:.2} ms CPU), \
         fast {mq:.2} ms ({mqc:.2} ms CPU), {:.1}x in wall time",
        me / mq
    );
    Ok(())
}
