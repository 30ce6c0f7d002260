//! `ravs-camera`: publishes frames into shared memory.

fn main() -> std::process::ExitCode {
    cell::process_main(
        "ravs-camera",
        "Publish camera frames (synthetic or from images) into shared memory",
        |cell, shutdown, count| cell::camera::run(cell, shutdown, count).map(|_| ()),
    )
}
