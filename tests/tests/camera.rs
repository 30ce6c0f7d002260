//! GenICam through Aravis against an implementation we did not write: Aravis's own fake GigE
//! Vision camera (`arv-fake-gv-camera-0.8`, from Debian's aravis-tools) on 127.0.0.1,
//! discovered, configured and read back, and streaming to files; a bad id, a format the
//! camera lacks and an exposure outside its range refused precisely.

use ravs_tests::{ravs, scratch, text};
use std::process::{Child, Command, Stdio};
use std::sync::Mutex;
use std::time::{Duration, Instant};

/// The fake camera listens on the GigE Vision port of 127.0.0.1: one at a time.
static ONE_CAMERA: Mutex<()> = Mutex::new(());

const ID: &str = "Aravis-Fake-GV01";

/// The fake camera, killed when dropped.
struct FakeCamera(Child);

impl FakeCamera {
    fn start() -> Self {
        let child = Command::new("arv-fake-gv-camera-0.8")
            .args(["-i", "127.0.0.1"])
            .stdout(Stdio::null())
            .stderr(Stdio::null())
            .spawn()
            .expect("arv-fake-gv-camera-0.8 (Debian's aravis-tools; .ci/install-deps installs it)");
        let cam = FakeCamera(child);
        // Discovery is the readiness signal: poll it, bounded.
        let deadline = Instant::now() + Duration::from_secs(20);
        loop {
            let o = ravs(&["camera", "list", "--json"]);
            if text(&o).0.contains(ID) {
                return cam;
            }
            assert!(Instant::now() < deadline, "the fake camera never answered discovery");
        }
    }
}

impl Drop for FakeCamera {
    fn drop(&mut self) {
        let _ = self.0.kill();
        let _ = self.0.wait();
    }
}

fn cell_file(dir: &std::path::Path, genicam: &str, size: (usize, usize)) -> std::path::PathBuf {
    let mut cell: String = rt_config::DEMO.to_string();
    cell = cell.replace("source = \"synthetic\"", "source = \"genicam\"");
    let mut out = String::new();
    for line in cell.lines() {
        let line = if line.starts_with("width = ") && out.contains("[camera]") && !out.contains("[camera.") {
            format!("width = {}", size.0)
        } else if line.starts_with("height = ") && out.contains("[camera]") && !out.contains("[camera.") {
            format!("height = {}", size.1)
        } else {
            line.to_string()
        };
        out.push_str(&line);
        out.push('\n');
    }
    out.push_str(&format!("\n[camera.genicam]\n{genicam}\n"));
    let path = dir.join("cell.toml");
    std::fs::write(&path, out).unwrap();
    path
}

#[test]
fn the_fake_camera_is_found_configured_read_back_and_grabbed() {
    let _one = ONE_CAMERA.lock().unwrap_or_else(|e| e.into_inner());
    let _cam = FakeCamera::start();
    let dir = scratch("genicam");

    let o = ravs(&["camera", "list", "--json"]);
    let list: serde_json::Value = serde_json::from_str(&text(&o).0).unwrap();
    let fake = list.as_array().unwrap().iter().find(|c| c["id"] == ID).expect("listed");
    assert_eq!(fake["interface"], "GigEVision", "{fake}");
    assert_eq!(fake["address"], "127.0.0.1", "{fake}");
    assert_eq!(fake["vendor"], "Aravis", "{fake}");

    let cfg = cell_file(
        &dir,
        &format!(
            "id = \"{ID}\"\npixel_format = \"Mono8\"\nexposure_us = 5000\ngain_db = 2\noffset_x = 16\noffset_y = 8\n"
        ),
        (320, 240),
    );
    let out = dir.join("frames");
    let o = ravs(&[
        "camera",
        "grab",
        ID,
        "--count",
        "3",
        "--out",
        out.to_str().unwrap(),
        "--config",
        cfg.to_str().unwrap(),
    ]);
    let (stdout, stderr) = text(&o);
    assert!(o.status.success(), "grab: {stdout}{stderr}");
    let csv = std::fs::read_to_string(out.join("frames.csv")).unwrap();
    let rows: Vec<Vec<&str>> = csv.lines().skip(1).map(|l| l.split(',').collect()).collect();
    assert_eq!(rows.len(), 3, "{csv}");
    let ids: Vec<u64> = rows.iter().map(|r| r[2].parse().unwrap()).collect();
    assert!(ids.windows(2).all(|w| w[1] > w[0]), "frame ids increase: {ids:?}");
    for r in &rows {
        assert_eq!((r[5], r[6], r[7]), ("320", "240", "Mono8"), "{r:?}");
        let img = image::open(out.join(r[1])).unwrap().to_luma8();
        assert_eq!(img.dimensions(), (320, 240));
        // The fake camera's pattern: not a flat frame.
        let (lo, hi) = img.pixels().fold((255, 0), |(lo, hi), p| (lo.min(p[0]), hi.max(p[0])));
        assert!(hi > lo + 50, "a pattern, not a flat frame: {lo}..{hi}");
    }

    // Read back with `show`: what grab set is what the camera holds.
    let o = ravs(&["camera", "show", ID, "--json"]);
    let shown: serde_json::Value = serde_json::from_str(&text(&o).0).unwrap();
    let feature = |n: &str| {
        shown["features"]
            .as_array()
            .unwrap()
            .iter()
            .find(|f| f["name"] == n)
            .map(|f| f["value"].as_str().unwrap().to_string())
    };
    assert_eq!(feature("Width").as_deref(), Some("320"), "{shown}");
    assert_eq!(feature("Height").as_deref(), Some("240"), "{shown}");
    assert_eq!(feature("OffsetX").as_deref(), Some("16"), "{shown}");
    assert_eq!(feature("ExposureTime").as_deref(), Some("5000 µs"), "{shown}");
    assert_eq!(feature("Gain").as_deref(), Some("2"), "{shown}");
    assert_eq!(feature("PixelFormat").as_deref(), Some("Mono8"), "{shown}");

    // Refusals: one precise line each, a non-zero exit.
    let refused = |genicam: &str, size, want: &[&str]| {
        let cfg = cell_file(&dir, genicam, size);
        let o = ravs(&["camera", "grab", ID, "--out", out.to_str().unwrap(), "--config", cfg.to_str().unwrap()]);
        let (_, stderr) = text(&o);
        assert!(!o.status.success(), "{genicam}: should fail");
        for w in want {
            assert!(stderr.contains(w), "{genicam}: {w:?} not in {stderr}");
        }
    };
    refused(&format!("id = \"{ID}\"\nexposure_us = 5"), (320, 240), &["ExposureTime = 5 refused", "10..=10000000 µs"]);
    refused(
        &format!("id = \"{ID}\"\npixel_format = \"Mono12\""),
        (320, 240),
        &["PixelFormat = Mono12 refused", "Mono8"],
    );
    refused(&format!("id = \"{ID}\"\ngain_db = 20"), (320, 240), &["Gain = 20 refused", "0..=10"]);
    refused(&format!("id = \"{ID}\""), (2048, 4000), &["Height = 4000 refused", "..=2048"]);
    refused(
        &format!("id = \"{ID}\"\ntrigger = \"line2\""),
        (320, 240),
        &["TriggerSource = Line2 refused", "offers Line0, Software"],
    );
    let o = ravs(&["camera", "show", "no-such-camera"]);
    assert!(!o.status.success());
    assert!(text(&o).1.contains("no GenICam camera \"no-such-camera\" (found: Aravis-Fake-GV01"), "{}", text(&o).1);
}
