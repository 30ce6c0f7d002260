//! `ravs-vision`: features from the newest frame.

fn main() -> std::process::ExitCode {
    cell::process_main("ravs-vision", "Detect edges and corners on each frame and publish the features", |cell, shutdown, count| cell::vision::run(cell, shutdown, count).map(|_| ()))
}
