//! The binary refuses a bad configuration with the file, key and range (and makes `cargo test`
//! build it for the end-to-end tests in `tests/`).

use std::process::Command;

#[test]
fn a_bad_config_is_refused_with_a_precise_message() {
    let dir = std::env::temp_dir().join(format!("ravs-vision-cli-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let file = dir.join("bad.toml");
    std::fs::write(&file, rt_config::DEMO.replace("width = 640", "width = 9000")).unwrap();
    let o = Command::new(env!("CARGO_BIN_EXE_ravs-vision")).arg("--config").arg(&file).output().unwrap();
    assert!(!o.status.success());
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(err.contains("bad.toml: `camera.width` = 9000: expected 16..=4096 pixels"), "{err}");
}
