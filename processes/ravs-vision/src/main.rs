//! `ravs-vision`: features from the newest frame.

fn main() -> std::process::ExitCode {
    // SAFETY: the first statement of main: no other thread exists yet.
    unsafe { vision_gpu::skip_display_probe() };
    cell::process_main(
        "ravs-vision",
        "Detect edges and corners on each frame and publish the features",
        |cell, shutdown, count| cell::vision::run(cell, shutdown, count).map(|_| ()),
    )
}
