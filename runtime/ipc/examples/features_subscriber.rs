//! A subscriber to a running cell's features, as a tool beside the cell does it (it is one
//! more reader of the shared memory and slows nothing): start the demo with `ravs run`, then
//! `cargo run --release -p ipc --example features_subscriber [SECONDS]`. Prints each second
//! the camera's and vision's rates and the newest corners.

use ipc::Services;
use std::time::{Duration, Instant};

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let seconds: f64 = std::env::args().nth(1).map_or(Ok(5.0), |s| s.parse())?;
    // The demo profile's service names; a cell of your own: rt_config::load("cell.toml").
    let cell = rt_config::demo();
    let services = Services::open("example-subscriber", &cell)?;
    let features = services.feature_subscriber()?;
    let (start, mut last_print, mut skipped) = (Instant::now(), Instant::now(), 0u64);
    let mut first = None;
    while start.elapsed().as_secs_f64() < seconds {
        if let Some(f) = ipc::services::newest(&features, &mut skipped)? {
            shm_schemas::check_schema(f.schema)?;
            let since = *first.get_or_insert(f.counters());
            if last_print.elapsed() >= Duration::from_secs(1) {
                // The processes' own rates, from their counters in the set.
                let (camera, vision) = f.counters().rates_since(&since);
                let fps = |r: Option<f64>| r.map_or("-".into(), |r| format!("{r:.1}"));
                println!(
                    "frame {}: camera {} fps, vision {} fps, {} corners, first at {:?}",
                    f.frame_sequence,
                    fps(camera),
                    fps(vision),
                    f.corner_count,
                    f.corners().first().map(|c| (c.x, c.y))
                );
                last_print = Instant::now();
            }
        }
        std::thread::sleep(Duration::from_millis(5));
    }
    if first.is_none() {
        println!("no feature sets in {seconds} s: is a cell running (`ravs run`)?");
    }
    Ok(())
}
