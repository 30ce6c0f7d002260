//! The mock refuses bad arguments precisely (and `cargo test` builds it for the mock-bus tests
//! in `tests/`).

use std::process::Command;

fn run(args: &[&str]) -> (i32, String) {
    let o = Command::new(env!("CARGO_BIN_EXE_ravs-mock-slave"))
        .args(args)
        .env("RUST_LOG", "error")
        .output()
        .expect("run ravs-mock-slave");
    (o.status.code().unwrap_or(-1), String::from_utf8_lossy(&o.stderr).into_owned())
}

#[test]
fn bad_arguments_and_a_missing_interface_are_refused() {
    let (code, err) = run(&["--interface", "lo", "--slaves", "0"]);
    assert_eq!(code, 2, "{err}");
    assert!(err.contains("--slaves 0: 0 slaves, out of range 1..=64"), "{err}");
    let (code, err) = run(&["--interface", "lo", "--slaves", "drive,servo"]);
    assert!(code == 2 && err.contains("unknown slave profile \"servo\": expected one of drive, drive-b"), "{err}");
    let (code, err) = run(&["--interface", "lo", "--drop", "1.5"]);
    assert!(code == 2 && err.contains("--drop and --delay-fraction must be in 0..=1"), "{err}");
    let (code, err) = run(&["--interface", "lo", "--wrong-identity", "7"]);
    assert!(code == 2 && err.contains("--wrong-identity must be 1..=6"), "{err}");
    let (code, err) = run(&["--interface", "ravs-nosuch9"]);
    assert!(code == 1 && err.contains("ravs-nosuch9") && err.contains("no network interface"), "{err}");
}
