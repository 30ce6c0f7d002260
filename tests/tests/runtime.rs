//! The three processes over real shared memory: frames intact at every size, start order,
//! crashes and restarts, malformed frames.

use iceoryx2::prelude::PortFactory;
use ipc::clock::now_ns;
use ipc::{FramePublisher, Services};
use kinematics::RobotChain;
use ravs_tests::{MockBus, Proc, Rng, ravs, ravs_binary, scratch, text};
use shm_schemas::{FeatureSet, FrameHeader, PixelFormat, Refusal, RobotState, SCHEMA_VERSION, faults};
use std::path::{Path, PathBuf};
use std::process::Command;
use std::time::{Duration, Instant};
use vision::DetectorConfig;

/// The demo cell with this test's own service names and `changes` applied to its text, on
/// the simulated drive (the closed-loop test puts it on its own mock bus).
fn config(dir: &Path, test: &str, changes: &[(&str, &str)]) -> (PathBuf, rt_config::CellConfig) {
    let mut text = rt_config::DEMO.replacen("drive = \"ethercat\"", "drive = \"simulated\"", 1);
    for (from, to) in changes {
        assert!(text.contains(from), "demo profile lacks {from:?}");
        text = text.replacen(from, to, 1);
    }
    let p = std::process::id();
    text.push_str(&rt_config::services_under(&format!("t{p}/{test}")));
    let path = dir.join("cell.toml");
    std::fs::write(&path, &text).unwrap();
    (path.clone(), rt_config::load(&path).unwrap())
}

fn until<T>(what: &str, timeout: Duration, mut f: impl FnMut() -> Option<T>) -> T {
    let deadline = Instant::now() + timeout;
    loop {
        if let Some(v) = f() {
            return v;
        }
        assert!(Instant::now() < deadline, "timed out waiting for {what}");
        std::thread::sleep(Duration::from_millis(1));
    }
}

/// A test image with corners: random rectangles on a gradient.
fn picture(w: usize, h: usize, channels: usize, seed: u64) -> Vec<u8> {
    let mut rng = Rng(seed);
    let rects: Vec<(usize, usize, usize, usize, u8)> = (0..12)
        .map(|_| {
            let (x, y) = (rng.below(w as u64) as usize, rng.below(h as u64) as usize);
            (
                x,
                y,
                x + 1 + rng.below((w / 3).max(2) as u64) as usize,
                y + 1 + rng.below((h / 3).max(2) as u64) as usize,
                rng.below(256) as u8,
            )
        })
        .collect();
    let mut img = vec![0u8; w * h * channels];
    for y in 0..h {
        for x in 0..w {
            let mut v = ((x * 97 / w.max(1)) + (y * 61 / h.max(1))) as u8;
            for &(x0, y0, x1, y1, g) in &rects {
                if x >= x0 && x < x1 && y >= y0 && y < y1 {
                    v = g;
                }
            }
            for c in 0..channels {
                img[(y * w + x) * channels + c] = v.wrapping_add((c * 40) as u8);
            }
        }
    }
    img
}

#[test]
fn frames_of_every_size_reach_vision_intact_and_features_match() {
    for (w, h, rgb) in [(16usize, 16usize, false), (640, 480, false), (4096, 2160, true)] {
        let d = scratch(&format!("frames-{w}x{h}"));
        let channels = if rgb { 3 } else { 1 };
        let pixels = picture(w, h, channels, w as u64);
        let file = d.join("frame.png");
        let colour = if rgb { image::ExtendedColorType::Rgb8 } else { image::ExtendedColorType::L8 };
        image::save_buffer(&file, &pixels, w as u32, h as u32, colour).unwrap();
        let (cx, cy) = (format!("cx = {}", (w as f64 - 1.0) / 2.0), format!("cy = {}", (h as f64 - 1.0) / 2.0));
        let (path, cell) = config(
            &d,
            &format!("f{w}"),
            &[
                (
                    "source = \"synthetic\"",
                    &format!("source = \"images\"\nimages = [{:?}]", file.display().to_string()),
                ),
                ("rate_hz = 60.0", "rate_hz = 20.0"),
                ("width = 640", &format!("width = {w}")),
                ("height = 480", &format!("height = {h}")),
                ("format = \"grey\"", if rgb { "format = \"rgb\"" } else { "format = \"grey\"" }),
                ("cx = 319.5", &cx),
                ("cy = 239.5", &cy),
            ],
        );
        let observer = Services::open("test-observer", &cell).unwrap();
        let frames = observer.frames().unwrap().subscriber_builder().create().unwrap();
        let features = observer.feature_subscriber().unwrap();
        let vision = Proc::start("ravs-vision", &path, d.join("vision.log"));
        let camera = Proc::start("ravs-camera", &path, d.join("camera.log"));
        let sample = until("a frame", Duration::from_secs(60), || frames.receive().unwrap());
        let header: FrameHeader = *sample.user_header();
        let format = if rgb { PixelFormat::Rgb8 } else { PixelFormat::Grey8 };
        assert_eq!(
            (header.width as usize, header.height as usize, header.stride as usize, header.format),
            (w, h, w * channels, format as u32)
        );
        assert_eq!(header.schema, SCHEMA_VERSION);
        assert!(sample.payload() == &pixels[..], "{w}x{h}: the frame in shared memory differs from the image");
        drop(sample);
        let set: FeatureSet =
            until("features", Duration::from_secs(60), || features.receive().unwrap().map(|s| *s.payload()));
        // The same detection here, on the same pixels, must give the same corners.
        let mut det = vision::EdgeDetector::new(cell.vision.detector_params(), 1).unwrap();
        let input = if rgb {
            vision::Frame::Rgb(vision::RgbView::new(&pixels, w, h, w * 3).unwrap())
        } else {
            vision::Frame::Grey(vision::GreyView::new(&pixels, w, h, w).unwrap())
        };
        let mine = det.detect(input).unwrap();
        let theirs: Vec<(f32, f32)> = set.corners().iter().map(|c| (c.x, c.y)).collect();
        let expected: Vec<(f32, f32)> =
            mine.corners.iter().take(shm_schemas::MAX_CORNERS).map(|c| (c.x, c.y)).collect();
        assert_eq!(theirs, expected, "{w}x{h}: corners differ");
        assert_eq!(set.edge_pixel_count as usize, mine.points.len());
        assert!(set.times.capture_ns <= set.times.received_ns && set.times.received_ns <= set.times.published_ns);
        assert!(camera.terminate().success());
        assert!(vision.terminate().success());
    }
}

/// The robot states of a running cell, read as an observer.
struct States {
    sub: ipc::services::LatestSubscriber<RobotState>,
    last: Option<RobotState>,
    /// A log to show when a wait times out (the mock bus's).
    log: Option<PathBuf>,
}

impl States {
    fn new(observer: &Services) -> Self {
        Self { sub: observer.state_subscriber().unwrap(), last: None, log: None }
    }

    /// The first state that `want` accepts within `timeout`; a timeout says the last state
    /// seen (and the log, if any).
    fn until(&mut self, what: &str, timeout: Duration, want: &dyn Fn(&RobotState) -> bool) -> RobotState {
        let deadline = Instant::now() + timeout;
        loop {
            while let Some(s) = self.sub.receive().unwrap() {
                let s = *s.payload();
                self.last = Some(s);
                if want(&s) {
                    return s;
                }
            }
            if Instant::now() > deadline {
                let log = self.log.as_ref().map(|l| std::fs::read_to_string(l).unwrap_or_default()).unwrap_or_default();
                panic!("timed out waiting for {what}; last state {:?}\n{log}", self.last);
            }
            std::thread::sleep(Duration::from_millis(1));
        }
    }
}

/// Sends `kind` to the running cell and wants it accepted. A start refused for want of fresh
/// features is sent again for up to 10 s, as an operator would: on a busy machine the
/// features can be stale for a moment (a bus reconfiguration holds the cycle, the camera is
/// starved), and that refusal is right.
fn operate(op: &mut ipc::Operator, kind: shm_schemas::CommandKind) {
    let deadline = Instant::now() + Duration::from_secs(10);
    loop {
        let c = op.command(kind);
        let r = op.send(c, Duration::from_secs(10)).unwrap();
        if r.accepted() {
            return;
        }
        let stale = r.refusal() == Some(Refusal::NoFeatures);
        assert!(stale && Instant::now() < deadline, "{kind:?} refused: {}", r.reason());
        std::thread::sleep(Duration::from_millis(20));
    }
}

fn fresh(s: &RobotState) -> bool {
    s.faults & faults::STALE_FEATURES == 0
}

#[test]
fn a_crashed_vision_or_camera_makes_control_hold_and_a_restart_resumes_the_flow() {
    let d = scratch("crash");
    let (path, cell) = config(&d, "crash", &[]);
    let observer = Services::open("test-observer", &cell).unwrap();
    let states = observer.state_subscriber().unwrap();
    let next = |pred: &dyn Fn(&RobotState) -> bool| {
        until("a robot state", Duration::from_secs(60), || {
            states.receive().unwrap().map(|s| *s.payload()).filter(|s| pred(s))
        })
    };
    // Consumers first, producer last.
    let vision = Proc::start("ravs-vision", &path, d.join("vision.log"));
    let mut control = Proc::start("ravs-control", &path, d.join("control.log"));
    let mut camera = Proc::start("ravs-camera", &path, d.join("camera.log"));
    let first = next(&fresh);
    assert_eq!(first.schema, SCHEMA_VERSION);
    assert_eq!(first.mode, shm_schemas::Mode::Disabled as u32, "control starts disabled");
    // The operator enables the drives and starts the servo.
    let mut op = ipc::Operator::new(&observer).unwrap();
    operate(&mut op, shm_schemas::CommandKind::Enable);
    next(&|s| s.mode == shm_schemas::Mode::Hold as u32);
    operate(&mut op, shm_schemas::CommandKind::Start);
    next(&|s| s.mode == shm_schemas::Mode::Servo as u32 && s.joint_velocities.iter().any(|v| *v != 0.0));
    let period_ns = (1e9 / cell.camera.rate_hz) as u64;
    // SIGKILL vision: control must call the features stale within two frame periods of the
    // last ones (plus scheduling slack on a shared machine) and hold.
    vision.kill();
    let killed = now_ns();
    let stale = next(&|s| !fresh(s));
    assert!(
        stale.time_ns.saturating_sub(killed) <= 2 * period_ns + 15_000_000,
        "stale after {} ms",
        (stale.time_ns - killed) as f64 / 1e6
    );
    // Still servoing in mode, but holding: stale features move nothing.
    assert_eq!(stale.mode, shm_schemas::Mode::Servo as u32);
    // Holding: the joints ramp to rest within their acceleration limits (under 0.5 s here).
    let still = next(&|s| s.joint_velocities.iter().all(|v| *v == 0.0));
    assert!(
        !fresh(&still) && still.time_ns - stale.time_ns < 1_000_000_000,
        "not at rest {} ms after going stale",
        (still.time_ns - stale.time_ns) / 1_000_000
    );
    assert!(camera.running() && control.running(), "camera and control keep running");
    let vision = Proc::start("ravs-vision", &path, d.join("vision2.log"));
    let back = next(&fresh);
    assert!(back.feature_frame_sequence > first.feature_frame_sequence);
    // Same for the camera: it restarts from sequence 0, vision goes on with the new one.
    camera.signal(rustix::process::Signal::KILL);
    let _ = camera.child.wait();
    let stale = next(&|s| !fresh(s));
    assert!(stale.time_ns >= back.time_ns);
    let camera = Proc::start("ravs-camera", &path, d.join("camera2.log"));
    next(&|s| fresh(s) && s.feature_frame_sequence < back.feature_frame_sequence);
    assert!(camera.terminate().success());
    assert!(vision.terminate().success());
    assert!(control.terminate().success());
}

#[test]
fn malformed_frames_are_rejected_counted_and_logged_and_vision_goes_on() {
    let d = scratch("malformed");
    let (path, cell) = config(&d, "bad", &[]);
    let vision = Proc::start("ravs-vision", &path, d.join("vision.log"));
    let services = Services::open("test-camera", &cell).unwrap();
    let features = services.feature_subscriber().unwrap();
    let mut camera = FramePublisher::new(&services).unwrap();
    until("vision's frame subscriber and listener", Duration::from_secs(30), || {
        (services.frames().unwrap().dynamic_config().number_of_subscribers() > 0
            && services.frame_events().unwrap().dynamic_config().number_of_listeners() > 0)
            .then_some(())
    });
    let good = FrameHeader {
        schema: SCHEMA_VERSION,
        format: PixelFormat::Grey8 as u32,
        sequence: 0,
        capture_ns: now_ns(),
        exposure_us: 100,
        width: 64,
        height: 48,
        stride: 64,
        ..FrameHeader::default()
    };
    let bad = [
        (FrameHeader { stride: 32, ..good }, 64 * 48, "stride 32 is smaller than a row of 64 bytes"),
        (FrameHeader { height: 480, ..good }, 64 * 48, "shorter than the 30720 that 64x480 at stride 64 need"),
        (FrameHeader { format: 7, ..good }, 64 * 48, "frame format = 7 is not a valid value"),
        (FrameHeader { schema: 99, ..good }, 64 * 48, "the peer version 99"),
    ];
    let picture = picture(64, 48, 1, 3);
    let rejected = || std::fs::read_to_string(&vision.log).unwrap().matches("frame rejected").count();
    for (k, (header, bytes, _)) in bad.iter().enumerate() {
        camera.publish_raw(*header, *bytes, |p| p.copy_from_slice(&picture)).unwrap();
        // One at a time: each must be seen, not overwritten by the next (newest wins).
        until("vision's rejection in its log", Duration::from_secs(30), || (rejected() > k).then_some(()));
    }
    let seq = camera.publish(64, 48, PixelFormat::Grey8, 100, now_ns(), |p| p.copy_from_slice(&picture)).unwrap();
    let set: FeatureSet = until("features of the good frame", Duration::from_secs(30), || {
        features.receive().unwrap().map(|s| *s.payload()).filter(|s| s.frame_sequence == seq)
    });
    assert_eq!(set.frames_rejected, 4);
    assert!(set.corner_count > 0);
    let log_file = vision.log.clone();
    let status = vision.terminate();
    assert!(status.success());
    let log = std::fs::read_to_string(log_file).unwrap();
    for (_, _, why) in &bad {
        assert!(log.contains(why), "log lacks {why:?}:\n{log}");
    }
    assert_eq!(log.matches("frame rejected").count(), 4, "{log}");
}

#[test]
fn ravs_run_starts_all_three_shows_status_and_stops_them() {
    let d = scratch("run");
    let (path, _) = config(&d, "run", &[]);
    let o = Command::new(ravs_binary())
        .args(["run", "--start", "--seconds", "6", "--config", path.to_str().unwrap()])
        .env("RAVS_LOG", "info")
        .output()
        .unwrap();
    let (out, err) = (String::from_utf8_lossy(&o.stdout), String::from_utf8_lossy(&o.stderr));
    assert!(o.status.success(), "{out}\n{err}");
    assert!(
        out.lines().any(|l| l.starts_with("camera ")
            && l.contains(" fps, vision ")
            && l.contains(" fps | camera-to-features ")
            && l.contains("| control ")
            && l.contains(" px")),
        "{out}"
    );
    // --start: the operator's enable and start, so the demo servoes by itself.
    assert!(err.contains("--start: servoing"), "{err}");
    assert!(out.lines().any(|l| l.contains("| control servo |")), "{out}");
    // The summary's counts are the processes' own (from the last feature set), not what the
    // launcher's sampling saw: they agree with what camera and vision log as they stop, within
    // 1% (at least 3 frames: those published between the last sample and the stop).
    let number_after = |text: &str, key: &str| -> u64 {
        let at = text.rfind(key).unwrap_or_else(|| panic!("no {key:?} in {text}")) + key.len();
        text[at..].split(|c: char| !c.is_ascii_digit()).next().and_then(|n| n.parse().ok()).unwrap()
    };
    let last = out.lines().last().unwrap();
    let (camera, vision) = (number_after(last, "the camera published "), number_after(last, "vision processed "));
    let (published, processed) = (number_after(&err, "published="), number_after(&err, "processed="));
    assert!(camera > 100 && vision > 50, "{last}");
    let close = |a: u64, b: u64| a.abs_diff(b) as f64 <= (0.01 * b as f64).max(3.0);
    assert!(close(camera, published), "summary {camera} against the camera's own {published}: {last}\n{err}");
    assert!(close(vision, processed), "summary {vision} against vision's own {processed}: {last}\n{err}");
}

#[test]
fn the_demo_cell_servoes_on_the_mock_bus_and_stops_and_recovers_on_a_bus_fault() {
    // Synthetic camera rendering from the pose control publishes, vision, and the IBVS law in
    // control, whose cycle drives the mock's CiA 402 drives through SOEM: the loop closes
    // through shared memory and EtherCAT frames.
    let d = scratch("closed-loop");
    // 250 bad cycles before a bus fault instead of the demo's 10: with both vCPUs busy, this
    // VM's host takes them away for up to ~40 ms (cyclictest at SCHED_FIFO 80 under load),
    // and this test is about the loop and a real fault, not the tolerance (tests/bus.rs).
    let (path, cell) = config(&d, "loop", &[("fault_cycles = 10", "fault_cycles = 250")]);
    let text = std::fs::read_to_string(&path)
        .unwrap()
        .replacen("drive = \"simulated\"", "drive = \"ethercat\"", 1)
        .replacen("interface = \"ravs-bus0\"", &format!("interface = \"ravs-loop{}0\"", std::process::id() % 10000), 1);
    std::fs::write(&path, text).unwrap();
    assert_eq!(cell.control.law, rt_config::LawKind::Ibvs);
    let bus = MockBus::up("loop", &["--config", path.to_str().unwrap()]);
    let observer = Services::open("test-observer", &cell).unwrap();
    let control = Proc::start("ravs-control", &path, d.join("control.log"));
    let vision = Proc::start("ravs-vision", &path, d.join("vision.log"));
    let camera = Proc::start("ravs-camera", &path, d.join("camera.log"));
    let servo = |s: &shm_schemas::RobotState| s.mode == shm_schemas::Mode::Servo as u32;
    let mut states = States { log: Some(bus.log.clone()), ..States::new(&observer) };
    let mut state =
        |what: &str, timeout: Duration, want: &dyn Fn(&RobotState) -> bool| states.until(what, timeout, want);
    // Nothing moves until the operator enables the drives and starts the servo.
    let disabled = state("control up, disabled", Duration::from_secs(60), &|s| {
        s.mode == shm_schemas::Mode::Disabled as u32 && fresh(s)
    });
    let mut op = ipc::Operator::new(&observer).unwrap();
    operate(&mut op, shm_schemas::CommandKind::Enable);
    let held = state("drives enabled, holding", Duration::from_secs(10), &|s| {
        s.mode == shm_schemas::Mode::Hold as u32 && fresh(s)
    });
    assert_eq!(held.joint_positions, disabled.joint_positions, "enabling moved the arm");
    operate(&mut op, shm_schemas::CommandKind::Start);
    let servoing = state("servoing", Duration::from_secs(60), &|s| servo(s) && s.servo_error_px > 5.0);
    let done = state("convergence below 0.5 px", Duration::from_secs(90), &|s| servo(s) && s.servo_error_px < 0.5);
    let moved = (0..6).map(|j| (done.joint_positions[j] - servoing.joint_positions[j]).abs()).fold(0.0, f64::max);
    assert!(moved > 0.01, "the arm hardly moved: {moved} rad");
    let figures = state("bus figures", Duration::from_secs(5), &|s| s.bus_roundtrip_p99_ns > 0);
    assert_eq!(figures.faults & (shm_schemas::faults::BUS | shm_schemas::faults::DRIVE), 0);
    // Pull the cable in front of drive 5: control stops and holds, saying where.
    bus.inject("unplug 5");
    let stopped = state("bus fault", Duration::from_secs(5), &|s| s.mode == shm_schemas::Mode::Fault as u32);
    assert!(stopped.faults & shm_schemas::faults::BUS != 0 && stopped.fault_slave == 5, "{stopped:?}");
    assert!(stopped.joint_velocities.iter().all(|v| *v == 0.0));
    // Back in, and the operator's reset: the bus is configured again and servoing resumes.
    bus.inject("plug 5");
    operate(&mut op, shm_schemas::CommandKind::Reset);
    // After a reset the drives stay disabled: the operator enables and starts again.
    state("disabled after the reset", Duration::from_secs(20), &|s| {
        s.mode == shm_schemas::Mode::Disabled as u32 && s.faults & shm_schemas::faults::BUS == 0
    });
    operate(&mut op, shm_schemas::CommandKind::Enable);
    // The bus was configured again, which held the cycle: start once the features are fresh.
    state("holding after enable, features fresh", Duration::from_secs(10), &|s| {
        s.mode == shm_schemas::Mode::Hold as u32 && fresh(s)
    });
    operate(&mut op, shm_schemas::CommandKind::Start);
    state("servoing after the reset", Duration::from_secs(20), &|s| {
        servo(s) && s.faults & shm_schemas::faults::BUS == 0
    });
    assert!(camera.terminate().success());
    assert!(vision.terminate().success());
    assert!(control.terminate().success());
}

#[test]
fn ravs_run_reports_a_process_that_dies_and_stops_the_others() {
    // The camera's image source is missing: the camera exits at start, the launcher says so
    // and ends with an error instead of going on (or restarting it) silently.
    let d = scratch("run-fail");
    let missing = d.join("no-such-dir");
    let (path, _) = config(
        &d,
        "runfail",
        &[("source = \"synthetic\"", &format!("source = \"images\"\nimages = [{:?}]", missing.display().to_string()))],
    );
    let o = Command::new(ravs_binary())
        .args(["run", "--seconds", "30", "--config", path.to_str().unwrap()])
        .env("RAVS_LOG", "warn")
        .output()
        .unwrap();
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(!o.status.success());
    assert!(err.contains("ravs-camera exited on its own") && err.contains("stopping the others"), "{err}");
    assert!(err.contains("no-such-dir"), "the camera says what it could not read: {err}");
}

#[test]
fn a_slow_law_runs_beside_the_cycle_and_never_delays_it() {
    use cell::law::{CycleView, Law, LawOutput};
    use std::sync::atomic::{AtomicU64, Ordering};
    use std::sync::{Arc, Mutex};
    /// A law that takes 20 ms per feature set (its sleep stands for the computation): in the
    /// cycle, each call would hold the 1 ms cycle up for 20 cycles.
    struct Slow {
        calls: Arc<AtomicU64>,
        threads: Arc<Mutex<Vec<String>>>,
    }
    impl Law for Slow {
        fn on_features(&mut self, _: &FeatureSet, _: &CycleView) -> LawOutput {
            std::thread::sleep(Duration::from_millis(20));
            self.threads.lock().unwrap().push(std::thread::current().name().unwrap_or("").to_string());
            self.calls.fetch_add(1, Ordering::SeqCst);
            let velocity = kinematics::Joints::new(0.05, 0.0, 0.0, 0.0, 0.0, 0.0);
            LawOutput { velocity, error_px: 1.0, servoing: true, ..LawOutput::HOLD }
        }
        fn servoes(&self) -> bool {
            true
        }
    }
    let d = scratch("slow-law");
    // The normal scheduler: the test process shares the machine with the other tests.
    let (_, cell) =
        config(&d, "slow-law", &[("control = { cpus = [1], priority = 80 }", "control = { cpus = [], priority = 0 }")]);
    let vision = Services::open("test-vision", &cell).unwrap();
    let features = vision.feature_publisher().unwrap();
    let ready = vision.feature_notifier().unwrap();
    let states = vision.state_subscriber().unwrap();
    let (calls, threads) = (Arc::new(AtomicU64::new(0)), Arc::new(Mutex::new(Vec::new())));
    let mut law = Slow { calls: Arc::clone(&calls), threads: Arc::clone(&threads) };
    let shutdown = ipc::Shutdown::install().unwrap();
    const CYCLES: u64 = 2000;
    let started = Instant::now();
    let (servoed, elapsed) = std::thread::scope(|s| {
        let control = s.spawn(|| cell::control::run(&cell, &shutdown, &mut law, Some(CYCLES)));
        let mut set = FeatureSet::empty();
        let (mut servoed, mut cycle) = (false, 0);
        let mut op = ipc::Operator::new(&vision).unwrap();
        let mut mode = 0;
        while !control.is_finished() {
            // The next feature set once the law took the last one, or 100 cycles on (one sent
            // before the servo thread listened is not taken).
            let (before, sent_at) = (calls.load(Ordering::SeqCst), cycle);
            set.frame_sequence += 1;
            set.times.capture_ns = now_ns();
            features.send_copy(set).unwrap();
            ready.notify().unwrap();
            // The operator's enable, then start once the law's output is fresh (a start before
            // is refused, and sent again with the next set).
            let kind = match shm_schemas::Mode::from_u32(mode) {
                Ok(shm_schemas::Mode::Disabled) => Some(shm_schemas::CommandKind::Enable),
                Ok(shm_schemas::Mode::Hold) if calls.load(Ordering::SeqCst) > 0 => {
                    Some(shm_schemas::CommandKind::Start)
                }
                _ => None,
            };
            if let Some(k) = kind
                && !control.is_finished()
            {
                let c = op.command(k);
                let _ = op.send(c, Duration::from_millis(200));
            }
            while calls.load(Ordering::SeqCst) == before && cycle < sent_at + 100 && !control.is_finished() {
                if let Some(st) = states.receive().unwrap() {
                    cycle = st.sequence;
                    mode = st.mode;
                    servoed |= st.mode == shm_schemas::Mode::Servo as u32 && st.joint_velocities[0] > 0.0;
                }
                std::thread::yield_now();
            }
        }
        assert_eq!(control.join().unwrap().unwrap(), CYCLES);
        (servoed, started.elapsed())
    });
    let n = calls.load(Ordering::SeqCst);
    // 2000 cycles of 1 ms while the law ran about every 20 ms: in the cycle it would have taken
    // 20 ms for each of its calls, 40 s in all.
    assert!(elapsed < Duration::from_secs(8), "{CYCLES} cycles took {elapsed:?} beside {n} law calls");
    assert!(n >= 20, "the law ran {n} times in {elapsed:?}");
    assert!(threads.lock().unwrap().iter().all(|t| t == "servo"), "{:?}", threads.lock().unwrap());
    assert!(servoed, "the law's command never moved the arm");
}

/// `ravs cmd start`, sent again while it is refused for want of fresh features (see
/// [`operate`]); the last refusal's exit code and reason, if it never succeeded.
fn start(config: &Path) -> Result<(), String> {
    let deadline = Instant::now() + Duration::from_secs(10);
    loop {
        let (code, _, err) = cmd(config, &["start"]);
        if code == 0 {
            return Ok(());
        }
        if code != 2 || !err.contains("(NoFeatures)") || Instant::now() > deadline {
            return Err(format!("start exited {code}: {err}"));
        }
        std::thread::sleep(Duration::from_millis(20));
    }
}

/// `ravs cmd ARGS` against the cell at `config`: (exit code, stdout, stderr).
fn cmd(config: &Path, args: &[&str]) -> (i32, String, String) {
    let o = Command::new(ravs_binary())
        .arg("cmd")
        .args(args)
        .arg("--config")
        .arg(config)
        .env("RAVS_LOG", "warn")
        .output()
        .unwrap();
    let (out, err) = ravs_tests::text(&o);
    (o.status.code().unwrap_or(-1), out, err)
}

#[test]
fn the_operator_commands_every_motion_and_control_starts_disabled_also_after_a_restart() {
    use shm_schemas::Mode;
    let d = scratch("operator");
    let (path, cell) = config(&d, "operator", &[]);
    let observer = Services::open("test-observer", &cell).unwrap();
    let mut states = States::new(&observer);
    let mut next =
        |what: &str, timeout: Duration, pred: &dyn Fn(&RobotState) -> bool| states.until(what, timeout, pred);
    let mode = |m: Mode| move |s: &RobotState| s.mode == m as u32;
    let vision = Proc::start("ravs-vision", &path, d.join("vision.log"));
    let camera = Proc::start("ravs-camera", &path, d.join("camera.log"));
    let control = Proc::start("ravs-control", &path, d.join("control.log"));
    // Start: disabled, features fresh, and nothing moves for a second.
    let first = next("fresh features", Duration::from_secs(60), &|s| fresh(s));
    assert_eq!(first.mode, Mode::Disabled as u32);
    let later = next("a second on", Duration::from_secs(5), &|s| s.time_ns > first.time_ns + 1_000_000_000);
    assert_eq!(
        (later.mode, later.joint_positions),
        (Mode::Disabled as u32, first.joint_positions),
        "moved while disabled"
    );
    // Refusals name their reason, exit 2, and move nothing.
    let (code, _, err) = cmd(&path, &["start"]);
    assert_eq!(code, 2, "{err}");
    assert!(err.contains("start: refused (not enabled): the drives are not enabled: enable first"), "{err}");
    let status = Command::new(ravs_binary()).args(["status", "--json", "--config"]).arg(&path).output().unwrap();
    let json: serde_json::Value = serde_json::from_slice(&status.stdout).unwrap();
    assert_eq!(json["mode"], "disabled", "{json}");
    assert!(json["camera_fps"].as_f64().unwrap() > 30.0 && json["vision_fps"].as_f64().unwrap() > 30.0, "{json}");
    assert_eq!(json["last_command"]["command"], "start");
    assert_eq!(json["last_command"]["accepted"], false);
    // Enable: hold, still not moving; start: converge.
    assert_eq!(cmd(&path, &["enable"]).0, 0);
    let held = next("hold", Duration::from_secs(10), &mode(Mode::Hold));
    for bad in [
        vec!["jog", "0", "100", "0", "0", "0", "0"],
        vec!["gain", "NaN"],
        vec!["gain", "50"],
        vec!["target", "0", "0", "-0.4", "0", "0", "0"],
        vec!["target", "0.5", "0", "0.4", "0", "0", "0"],
        vec!["features", "1", "2", "3", "4", "5", "6", "7", "8"],
    ] {
        let (code, _, err) = cmd(&path, &bad);
        assert_eq!(code, 2, "{bad:?} accepted: {err}");
        assert!(err.contains("refused (") && err.len() > 30, "{bad:?}: no reason in {err:?}");
    }
    let after = next("states after the refusals", Duration::from_secs(5), &|s| s.time_ns > held.time_ns + 200_000_000);
    assert_eq!(after.joint_positions, held.joint_positions, "a refused command moved the arm");
    start(&path).unwrap();
    next("servoing", Duration::from_secs(10), &|s| s.mode == Mode::Servo as u32 && s.servo_error_px > 5.0);
    // Hold mid-motion: the joints ramp to zero within their acceleration limits.
    next("speed", Duration::from_secs(10), &|s| s.joint_velocities.iter().any(|v| v.abs() > 0.01));
    assert_eq!(cmd(&path, &["hold"]).0, 0);
    let limits = *cell.robot.chain().unwrap().limits();
    let mut before = next("holding", Duration::from_secs(5), &mode(Mode::Hold));
    loop {
        let s = next("the ramp down", Duration::from_secs(5), &|_| true);
        let cycles = s.sequence - before.sequence;
        for (j, l) in limits.iter().enumerate() {
            let dv = (s.joint_velocities[j] - before.joint_velocities[j]).abs();
            assert!(
                dv <= l.acceleration * 1e-3 * cycles as f64 + 1e-9,
                "joint {}: {dv} rad/s in {cycles} cycles",
                j + 1
            );
        }
        before = s;
        if s.joint_velocities.iter().all(|v| *v == 0.0) {
            break;
        }
    }
    assert_eq!(before.mode, Mode::Hold as u32);
    assert!(before.servo_error_px > 0.5, "held mid-motion, not at the goal: {before:?}");
    // Teach then start: already at the goal, it holds still.
    assert_eq!(cmd(&path, &["teach"]).0, 0);
    start(&path).unwrap();
    let taught =
        next("servo on the taught goal", Duration::from_secs(5), &|s| s.mode == Mode::Servo as u32 && fresh(s));
    let settled = next("a second of it", Duration::from_secs(5), &|s| s.time_ns > taught.time_ns + 1_000_000_000);
    assert!(settled.servo_error_px < 0.5, "{settled:?}");
    let drift = (0..6).map(|j| (settled.joint_positions[j] - taught.joint_positions[j]).abs()).fold(0.0, f64::max);
    assert!(drift < 2e-3, "taught goal, yet the arm moved {drift} rad");
    // A goal pose: converges to it within 0.5 px and 1 mm.
    let goal = (nalgebra::Vector3::new(0.02, 0.01, 0.45), 10.0f64);
    let (code, out, err) = cmd(&path, &["target", "0.02", "0.01", "0.45", "0", "0", "10"]);
    assert_eq!(code, 0, "{out}{err}");
    let done = next("convergence on the pose", Duration::from_secs(60), &|s| {
        s.mode == Mode::Servo as u32
            && fresh(s)
            && s.servo_error_px < 0.5
            && s.joint_velocities.iter().all(|v| v.abs() < 1e-3)
    });
    let chain = cell.robot.chain().unwrap().with_tool(cell.robot.hand_eye.isometry());
    let home = kinematics::Joints::from_iterator(cell.robot.home_deg.iter().map(|d| d.to_radians()));
    let world_target = chain.forward(&home) * cell.camera.synthetic.pose.isometry();
    let c_m_o = chain.forward(&kinematics::Joints::from_row_slice(&done.joint_positions)).inverse() * world_target;
    let miss = (c_m_o.translation.vector - goal.0).norm();
    assert!(miss < 1e-3, "the target is {miss} m from where it was asked: {c_m_o:?}");
    let angle = c_m_o.rotation.angle().to_degrees();
    assert!((angle - goal.1).abs() < 0.5, "rotation {angle}° against {}°", goal.1);
    // Jog with the deadman: one jog (100 ms) moves, then ramps to zero by itself.
    assert_eq!(cmd(&path, &["hold"]).0, 0);
    next("at rest", Duration::from_secs(5), &|s| {
        s.mode == Mode::Hold as u32 && s.joint_velocities.iter().all(|v| *v == 0.0)
    });
    let (code, _, err) = cmd(&path, &["jog", "0", "0", "0", "0", "0", "0.5"]);
    assert_eq!(code, 0, "{err}");
    let jogging = next("jog", Duration::from_secs(2), &|s| s.mode == Mode::Jog as u32 && s.joint_velocities[5] > 0.0);
    let stopped =
        next("the deadman", Duration::from_secs(2), &|s| s.mode == Mode::Hold as u32 && s.joint_velocities[5] == 0.0);
    // 100 ms of jog, then the ramp from 0.5 rad/s at the joint's acceleration, and slack for a
    // busy machine: the deadman acted long before a second.
    assert!(
        stopped.time_ns - jogging.time_ns < 1_000_000_000,
        "{} ms",
        (stopped.time_ns - jogging.time_ns) / 1_000_000
    );
    // Stop: quick stop, then disabled.
    start(&path).unwrap();
    assert_eq!(cmd(&path, &["stop"]).0, 0);
    next("disabled after the stop", Duration::from_secs(5), &mode(Mode::Disabled));
    // Restart control (as systemd would after a crash): disabled, and it stays so.
    assert_eq!(cmd(&path, &["enable"]).0, 0);
    next("hold", Duration::from_secs(5), &mode(Mode::Hold));
    control.kill();
    let control = Proc::start("ravs-control", &path, d.join("control2.log"));
    let again = next("the restarted control", Duration::from_secs(30), &|s| s.sequence < 100 && fresh(s));
    assert_eq!(again.mode, Mode::Disabled as u32, "a restarted control enabled the drives");
    let on = next("two seconds of it", Duration::from_secs(5), &|s| s.time_ns > again.time_ns + 2_000_000_000);
    assert_eq!((on.mode, on.joint_positions), (Mode::Disabled as u32, again.joint_positions));
    assert!(camera.terminate().success());
    assert!(vision.terminate().success());
    assert!(control.terminate().success());
}

#[test]
fn a_straight_path_sets_off_from_rest_at_the_operators_start_and_reaches_the_goal() {
    use shm_schemas::Mode;
    let d = scratch("straight");
    let straight = "interaction = \"mean\"\npath = { kind = \"straight\", duration_s = 2.0 }";
    let (path, _) = config(&d, "straight", &[("interaction = \"mean\"", straight)]);
    let observer = Services::open("test-observer", &rt_config::load(&path).unwrap()).unwrap();
    let mut states = States::new(&observer);
    let vision = Proc::start("ravs-vision", &path, d.join("vision.log"));
    let camera = Proc::start("ravs-camera", &path, d.join("camera.log"));
    let control = Proc::start("ravs-control", &path, d.join("control.log"));
    states.until("fresh features", Duration::from_secs(60), &|s| fresh(s));
    assert_eq!(cmd(&path, &["enable"]).0, 0);
    states.until("hold", Duration::from_secs(10), &|s| s.mode == Mode::Hold as u32);
    start(&path).unwrap();
    let started = states.until("servoing", Duration::from_secs(10), &|s| s.mode == Mode::Servo as u32);
    let speed = |s: &RobotState| s.joint_velocities.iter().fold(0.0f64, |m, v| m.max(v.abs()));
    // Minimum jerk over 2 s: in its first 0.1 s the path runs at under 4% of its peak speed;
    // plain IBVS starts at its peak (as fast as the acceleration limit lets it get there).
    let (first, peak) = (std::cell::Cell::new(0.0f64), std::cell::Cell::new(0.0f64));
    let done = states.until("convergence along the path", Duration::from_secs(60), &|s| {
        if s.time_ns < started.time_ns + 100_000_000 {
            first.set(first.get().max(speed(s)));
        }
        peak.set(peak.get().max(speed(s)));
        s.mode == Mode::Servo as u32 && fresh(s) && s.servo_error_px < 0.5 && speed(s) < 1e-3
    });
    assert!(peak.get() > 0.01, "the arm hardly moved: {done:?}");
    assert!(first.get() < 0.25 * peak.get(), "set off at {} rad/s, peak {} rad/s", first.get(), peak.get());
    assert!(camera.terminate().success());
    assert!(vision.terminate().success());
    assert!(control.terminate().success());
}

/// One HTTP/1.1 request to `addr`: the status code and the body.
fn http(addr: &str, method: &str, path: &str, headers: &[(&str, &str)]) -> (u16, String) {
    use std::io::{Read, Write};
    let mut s = std::net::TcpStream::connect(addr).unwrap_or_else(|e| panic!("{addr}: {e}"));
    let mut request = format!("{method} {path} HTTP/1.1\r\nHost: {addr}\r\nConnection: close\r\nContent-Length: 0\r\n");
    for (k, v) in headers {
        request += &format!("{k}: {v}\r\n");
    }
    s.write_all(format!("{request}\r\n").as_bytes()).unwrap();
    let mut answer = String::new();
    s.read_to_string(&mut answer).unwrap();
    let status = answer.get(9..12).and_then(|c| c.parse().ok()).unwrap_or_else(|| panic!("not HTTP: {answer:?}"));
    (status, answer.split_once("\r\n\r\n").map_or("", |(_, b)| b).to_string())
}

/// A running `ravs hmi`, killed when dropped (a failed test leaves none behind).
struct Server(std::process::Child);

impl Drop for Server {
    fn drop(&mut self) {
        let _ = self.0.kill();
        let _ = self.0.wait();
    }
}

/// `ravs hmi` on `bind` for the cell `config`, and the address it serves on (from its first
/// line on stderr).
fn hmi(config: &Path, bind: &str) -> (Server, String) {
    use std::io::BufRead;
    let mut child = Command::new(ravs_binary())
        .args(["hmi", "--config", config.to_str().unwrap(), "--bind", bind])
        .stderr(std::process::Stdio::piped())
        .spawn()
        .unwrap();
    let mut line = String::new();
    std::io::BufReader::new(child.stderr.take().unwrap()).read_line(&mut line).unwrap();
    let addr = line.split("http://").nth(1).and_then(|r| r.split('/').next()).unwrap_or_else(|| panic!("{line:?}"));
    (Server(child), addr.to_string())
}

/// The samples of an OpenMetrics text as Prometheus's own Python client parses it (strictly:
/// a malformed exposition fails), keyed `name{label="value",...}` with labels sorted.
fn parsed_by_prometheus(text: &str) -> std::collections::HashMap<String, f64> {
    use std::io::Write;
    let script = r#"
import json, sys
from prometheus_client.openmetrics.parser import text_string_to_metric_families
out = {}
for family in text_string_to_metric_families(sys.stdin.read()):
    for s in family.samples:
        labels = ",".join('%s="%s"' % kv for kv in sorted(s.labels.items()))
        out[s.name + ("{%s}" % labels if labels else "")] = s.value
print(json.dumps(out))
"#;
    // Debian's Python, where python3-prometheus-client installs (a python3 earlier on PATH,
    // such as pyenv's, would not see it).
    let mut p = Command::new("/usr/bin/python3")
        .args(["-c", script])
        .stdin(std::process::Stdio::piped())
        .stdout(std::process::Stdio::piped())
        .stderr(std::process::Stdio::piped())
        .spawn()
        .expect("/usr/bin/python3 with python3-prometheus-client (.ci/install-deps)");
    p.stdin.take().unwrap().write_all(text.as_bytes()).unwrap();
    let o = p.wait_with_output().unwrap();
    assert!(
        o.status.success(),
        "the Prometheus parser refused /metrics: {}\n{text}",
        String::from_utf8_lossy(&o.stderr)
    );
    serde_json::from_slice(&o.stdout).unwrap()
}

#[test]
fn the_hmi_serves_metrics_prometheus_parses_agreeing_with_status_and_takes_commands() {
    let d = scratch("hmi");
    let (path, _cell) = config(&d, "hmi", &[]);
    let control = Proc::start("ravs-control", &path, d.join("control.log"));
    let vision = Proc::start("ravs-vision", &path, d.join("vision.log"));
    let camera = Proc::start("ravs-camera", &path, d.join("camera.log"));
    let (server, addr) = hmi(&path, "127.0.0.1:0");
    let scrape = || {
        let (status, body) = http(&addr, "GET", "/metrics", &[]);
        assert_eq!(status, 200, "{body}");
        parsed_by_prometheus(&body)
    };
    // Up, with a rate from a whole second of the camera's own counters.
    let m = until("metrics with control up and the camera's rate", Duration::from_secs(60), || {
        let m = scrape();
        (m.get("ravs_control_up") == Some(&1.0) && m.contains_key("ravs_frames_per_second{process=\"camera\"}"))
            .then_some(m)
    });
    let status =
        Command::new(ravs_binary()).args(["status", "--json", "--config", path.to_str().unwrap()]).output().unwrap();
    assert!(status.status.success(), "{}", String::from_utf8_lossy(&status.stderr));
    let status: serde_json::Value = serde_json::from_slice(&status.stdout).unwrap();
    // Disabled and at rest: the same mode and joints as `ravs status`, the same rates within
    // what a second's window can differ by.
    assert_eq!(status["mode"], "disabled");
    assert_eq!(m["ravs_mode{mode=\"disabled\"}"], 1.0);
    assert_eq!(m["ravs_mode{mode=\"servo\"}"], 0.0);
    for j in 0..6 {
        let deg = status["joint_positions_deg"][j].as_f64().unwrap();
        let rad = m[&format!("ravs_joint_position_radians{{joint=\"{}\"}}", j + 1)];
        assert!((rad.to_degrees() - deg).abs() < 1e-6, "joint {}: {rad} rad against {deg}°", j + 1);
        assert!(m[&format!("ravs_joint_limit_min_radians{{joint=\"{}\"}}", j + 1)] < rad);
    }
    let fps = status["camera_fps"].as_f64().unwrap();
    let scraped = m["ravs_frames_per_second{process=\"camera\"}"];
    assert!((scraped - fps).abs() <= 0.1 * fps, "camera {scraped} fps scraped, {fps} from ravs status");
    assert!(m["ravs_camera_frames_total"] > 0.0 && m["ravs_vision_frames_processed_total"] > 0.0);
    // The synthetic camera loses nothing (the lossy GenICam camera's count: tests/camera.rs).
    assert_eq!(m["ravs_camera_frames_lost_total"], 0.0);
    // Every cycle is in the wake-up histogram: its count grows at about 1 kHz.
    let cycles = m["ravs_cycle_wakeup_latency_seconds_count"];
    assert!(cycles >= 1000.0, "{cycles} cycles counted");
    assert_eq!(m["ravs_cycle_wakeup_latency_seconds_bucket{le=\"+Inf\"}"], cycles);
    assert!(m["ravs_camera_to_features_seconds_count"] > 0.0);
    assert!(m.contains_key("ravs_vision_stage_seconds_count{stage=\"edges\"}"));
    // Commands over loopback need no token; an unknown one is refused with the list.
    let (code, body) = http(&addr, "POST", "/api/command/fly", &[]);
    assert_eq!(code, 404, "{body}");
    assert!(body.contains("enable, disable, start"), "{body}");
    let (code, body) = http(&addr, "POST", "/api/command/enable", &[]);
    assert_eq!((code, body.contains("\"accepted\":true")), (200, true), "{body}");
    until("hold in the metrics", Duration::from_secs(10), || {
        (scrape()["ravs_mode{mode=\"hold\"}"] == 1.0).then_some(())
    });
    let (_, state) = http(&addr, "GET", "/api/state", &[]);
    assert!(state.contains("\"mode\":\"hold\""), "{state}");
    drop(server);

    // Beyond loopback: no token in the cell file, no server; with one, commands need it.
    let o = ravs(&["hmi", "--config", path.to_str().unwrap(), "--bind", "0.0.0.0:0"]);
    assert!(!o.status.success());
    assert!(String::from_utf8_lossy(&o.stderr).contains("not a loopback address"), "{:?}", text(&o));
    let token = "hmi-test-token-0123456789";
    let mut cell = std::fs::read_to_string(&path).unwrap();
    cell += &format!("\n[hmi]\ntoken = \"{token}\"\n");
    let with_token = d.join("cell-token.toml");
    std::fs::write(&with_token, cell).unwrap();
    let (server, addr) = hmi(&with_token, "0.0.0.0:0");
    let addr = addr.replace("0.0.0.0", "127.0.0.1");
    let (code, body) = http(&addr, "POST", "/api/command/disable", &[]);
    assert_eq!(code, 401, "{body}");
    let (code, _) = http(&addr, "POST", "/api/command/disable", &[("Authorization", "Bearer not-the-token-at-all")]);
    assert_eq!(code, 401);
    assert_eq!(scrape_mode(&addr), "hold", "a refused command changed nothing");
    let bearer = format!("Bearer {token}");
    let (code, body) = http(&addr, "POST", "/api/command/disable", &[("Authorization", &bearer)]);
    assert_eq!((code, body.contains("\"accepted\":true")), (200, true), "{body}");
    let cookie = format!("ravs_token={token}");
    let (code, body) = http(&addr, "POST", "/api/command/enable", &[("Cookie", &cookie)]);
    assert_eq!(code, 200, "{body}");
    drop(server);
    assert!(camera.terminate().success());
    assert!(vision.terminate().success());
    assert!(control.terminate().success());
}

/// The mode `/api/state` shows.
fn scrape_mode(addr: &str) -> String {
    let (_, state) = http(addr, "GET", "/api/state", &[]);
    let v: serde_json::Value = serde_json::from_str(&state).unwrap_or_else(|e| panic!("{e}: {state}"));
    v["mode"].as_str().unwrap_or("?").to_string()
}

/// Debian's chromedriver on a free port, stopped when dropped with the browsers it started
/// (a test that fails never closes its session, and chromium outlived the driver).
struct Chromedriver(std::process::Child, u16);

impl Chromedriver {
    fn start() -> Self {
        use std::io::BufRead;
        let port = std::net::TcpListener::bind("127.0.0.1:0").unwrap().local_addr().unwrap().port();
        use std::os::unix::process::CommandExt;
        let mut child = Command::new("chromedriver")
            .arg(format!("--port={port}"))
            // Its own process group, which the browsers join: one signal stops them all.
            .process_group(0)
            .stdout(std::process::Stdio::piped())
            .stderr(std::process::Stdio::null())
            .spawn()
            .expect("chromedriver (Debian's chromium-driver; .ci/install-deps)");
        // It says when it listens.
        let mut out = std::io::BufReader::new(child.stdout.take().unwrap());
        let mut line = String::new();
        while !line.contains("started successfully") {
            line.clear();
            assert!(out.read_line(&mut line).unwrap() > 0, "chromedriver exited");
        }
        Self(child, port)
    }
}

impl Drop for Chromedriver {
    fn drop(&mut self) {
        if let Some(group) = rustix::process::Pid::from_raw(self.0.id() as i32) {
            let _ = rustix::process::kill_process_group(group, rustix::process::Signal::KILL);
        }
        let _ = self.0.wait();
    }
}

/// A page value from `script` (a JS expression), polled until `ok` holds, within `timeout`.
async fn page_until(
    b: &fantoccini::Client,
    what: &str,
    script: &str,
    timeout: Duration,
    ok: impl Fn(&serde_json::Value) -> bool,
) -> serde_json::Value {
    let deadline = Instant::now() + timeout;
    loop {
        let v = b.execute(&format!("return {script};"), vec![]).await.unwrap();
        if ok(&v) {
            return v;
        }
        assert!(Instant::now() < deadline, "timed out waiting for {what}: last {v}");
        tokio::time::sleep(Duration::from_millis(50)).await;
    }
}

#[test]
fn the_hmi_page_in_a_real_browser_shows_the_cell_live_and_commands_it() {
    let d = scratch("hmi-page");
    let (path, _cell) = config(&d, "hmipage", &[]);
    let control = Proc::start("ravs-control", &path, d.join("control.log"));
    let vision = Proc::start("ravs-vision", &path, d.join("vision.log"));
    let camera = Proc::start("ravs-camera", &path, d.join("camera.log"));
    let (_server, addr) = hmi(&path, "127.0.0.1:0");
    let driver = Chromedriver::start();
    let rt = tokio::runtime::Builder::new_current_thread().enable_all().build().unwrap();
    rt.block_on(async {
        let mut caps = serde_json::Map::new();
        let args =
            ["--headless=new", "--no-sandbox", "--disable-gpu", "--disable-dev-shm-usage", "--window-size=1400,1400"];
        caps.insert("goog:chromeOptions".into(), serde_json::json!({ "binary": "/usr/bin/chromium", "args": args }));
        let b = fantoccini::ClientBuilder::new(hyper_util::client::legacy::connect::HttpConnector::new())
            .capabilities(caps)
            .connect(&format!("http://127.0.0.1:{}", driver.1))
            .await
            .expect("a WebDriver session with chromium");
        b.goto(&format!("http://{addr}/")).await.unwrap();
        let num = |v: &serde_json::Value| v.as_str().and_then(|s| s.parse::<u64>().ok()).unwrap_or(0);
        // The live image updates: views keep arriving.
        let first =
            num(&page_until(&b, "live views", "document.body.dataset.views", Duration::from_secs(30), |v| num(v) >= 3)
                .await);
        page_until(&b, "more views", "document.body.dataset.views", Duration::from_secs(10), |v| num(v) >= first + 5)
            .await;
        page_until(&b, "mode disabled", "document.body.dataset.mode", Duration::from_secs(10), |v| v == "disabled")
            .await;
        let click = |css: &'static str| {
            let b = b.clone();
            async move { b.find(fantoccini::Locator::Css(css)).await.unwrap().click().await.unwrap() }
        };
        // The buttons send commands and the mode shown follows.
        click("button[data-command=enable]").await;
        page_until(&b, "mode hold", "document.body.dataset.mode", Duration::from_secs(10), |v| v == "hold").await;
        click("button[data-command=start]").await;
        page_until(&b, "mode servo", "document.body.dataset.mode", Duration::from_secs(10), |v| v == "servo").await;
        // The goal's four points and the camera velocity the law asks for reach the page.
        let moving =
            "(s => s !== null && s.desired_px.length === 4 && Math.hypot(...s.camera_velocity) > 0)(live.state)";
        page_until(&b, "the goal and a camera velocity", moving, Duration::from_secs(10), |v| v == true).await;
        // The error plot moves while the demo converges: its last minute falls by half.
        let falling = "(h => h.length > 20 && h[h.length - 1][1] < 0.5 * h[0][1])(window.__history)";
        page_until(&b, "the feature error to halve", falling, Duration::from_secs(30), |v| v == true).await;
        click("button[data-command=hold]").await;
        page_until(&b, "mode hold again", "document.body.dataset.mode", Duration::from_secs(10), |v| v == "hold").await;
        // The target form: a pose that is not a number is refused with the field; one behind
        // the camera is refused by control with its reason.
        let field = |name: &'static str, value: &'static str| {
            let b = b.clone();
            async move {
                let e = b.find(fantoccini::Locator::Css(&format!("#target input[name={name}]"))).await.unwrap();
                e.clear().await.unwrap();
                e.send_keys(value).await.unwrap();
            }
        };
        field("x", "abc").await;
        click("#target button[type=submit]").await;
        let refused =
            page_until(&b, "a refused target", "document.body.dataset.result || ''", Duration::from_secs(10), |v| {
                v.as_str().is_some_and(|s| s.contains("pose: value 1"))
            })
            .await;
        assert!(refused.as_str().unwrap().starts_with("target:"), "{refused}");
        field("x", "0").await;
        field("z", "-0.5").await;
        click("#target button[type=submit]").await;
        let refused =
            page_until(&b, "control's refusal", "document.body.dataset.result || ''", Duration::from_secs(10), |v| {
                v.as_str().is_some_and(|s| s.starts_with("target: refused (") && s.len() > 30)
            })
            .await;
        // Named as control named it, then its reason.
        let behind = format!("target: refused ({}): ", Refusal::BehindCamera.name());
        assert!(refused.as_str().unwrap().starts_with(&behind), "{refused}");
        eprintln!("the page showed: {refused}");
        // The jog pad moves joint 1 only while held: pressed 800 ms, it moved; let go, it stops.
        let q1 = || async {
            let (_, state) = http(&addr, "GET", "/api/state", &[]);
            let v: serde_json::Value = serde_json::from_str(&state).unwrap();
            (v["joint_positions_rad"][0].as_f64().unwrap(), v["joint_velocities_rad_s"][0].as_f64().unwrap())
        };
        let (before, _) = q1().await;
        let button = b.find(fantoccini::Locator::Id("jog-1plus")).await.unwrap();
        use fantoccini::actions::{InputSource, MouseActions, PointerAction};
        let press = MouseActions::new("mouse".into())
            .then(PointerAction::MoveToElement { element: button, duration: None, x: 0.0, y: 0.0 })
            .then(PointerAction::Down { button: fantoccini::actions::MOUSE_BUTTON_LEFT })
            .pause(Duration::from_millis(800))
            .then(PointerAction::Up { button: fantoccini::actions::MOUSE_BUTTON_LEFT });
        b.perform_actions(press).await.unwrap();
        let released = Instant::now();
        let (after, _) = q1().await;
        assert!(after - before > 0.01, "joint 1 moved {} rad while held", after - before);
        // Stopped within the jog's 100 ms validity and the ramp down (a starved machine may add
        // its scheduling delay: 2 s is the bound here).
        let deadline = released + Duration::from_secs(2);
        loop {
            let (_, v) = q1().await;
            if v == 0.0 {
                break;
            }
            assert!(Instant::now() < deadline, "joint 1 still at {v} rad/s 2 s after release");
            tokio::time::sleep(Duration::from_millis(20)).await;
        }
        let (stopped, _) = q1().await;
        let (later, _) = q1().await;
        assert_eq!(stopped, later, "joint 1 still creeping after the release");
        // No error on the page from the start, and a picture of it for the record.
        let errors = b.execute("return window.__errors;", vec![]).await.unwrap();
        assert_eq!(errors, serde_json::json!([]), "the page reported errors");
        let png = b.screenshot().await.unwrap();
        let shot = std::path::Path::new(env!("CARGO_TARGET_TMPDIR")).join("hmi-page.png");
        std::fs::write(&shot, png).unwrap();
        eprintln!("screenshot of the page: {}", shot.display());
        b.close().await.unwrap();
    });
    assert!(camera.terminate().success());
    assert!(vision.terminate().success());
    assert!(control.terminate().success());
}

/// Foxglove's own MCAP reader (the `mcap` package from PyPI, in the virtual environment that
/// .ci/install-deps makes) reads `file` as ravs's reader did: the same topics with Foxglove's
/// image schema, the same counts in the summary and in the messages, log times rising, the same
/// commands, and every image's size and pixels.
fn foxglove_reads_the_same(file: &Path, rec: &record::Recording) {
    let root = Path::new(env!("CARGO_MANIFEST_DIR")).join("..");
    let python = root.join("target/test-venv/bin/python");
    let o = Command::new(&python)
        .arg(root.join("tests/scripts/read_mcap.py"))
        .arg(file)
        .output()
        .unwrap_or_else(|e| panic!("{}: {e} (.ci/install-deps makes it)", python.display()));
    assert!(o.status.success(), "Foxglove's reader refused the file: {}", String::from_utf8_lossy(&o.stderr));
    let theirs: serde_json::Value = serde_json::from_slice(&o.stdout).unwrap();
    let t = &theirs["topics"];
    assert_eq!(t[record::topic::FRAMES]["schema"], "foxglove.RawImage", "{t}");
    assert_eq!(theirs["chunk_compression"], serde_json::json!(["zstd"]), "ravs record's default codec");
    let counts = [
        (record::topic::FRAMES, rec.frames.len()),
        (record::topic::FEATURES, rec.features.len()),
        (record::topic::STATE, rec.states),
        (record::topic::COMMANDS, rec.commands.len()),
    ];
    for (topic, n) in counts {
        assert_eq!(t[topic]["count"], n, "{topic}: messages");
        assert_eq!(theirs["channel_message_counts"][topic], n, "{topic}: in the summary");
        assert_eq!((&t[topic]["message_encoding"], &t[topic]["rising"]), (&"json".into(), &true.into()), "{topic}");
    }
    assert_eq!(theirs["message_count"], counts.iter().map(|c| c.1).sum::<usize>());
    let commands: Vec<&serde_json::Value> = rec.commands.iter().map(|c| &c["command"]).collect();
    assert_eq!(theirs["commands"].as_array().unwrap().iter().collect::<Vec<_>>(), commands);
    for f in &rec.frames {
        let i = &theirs["images"][f.sequence.to_string()];
        assert_eq!((&i["width"], &i["height"], &i["encoding"]), (&f.width.into(), &f.height.into(), &"mono8".into()));
        assert_eq!(i["crc32"], crc32fast::hash(&f.pixels), "frame {}: pixels", f.sequence);
    }
}

#[test]
fn a_recording_of_the_demo_replayed_gives_the_same_feature_sets_frame_for_frame() {
    let d = scratch("record");
    let (path, _cell) = config(&d, "record", &[]);
    let control = Proc::start("ravs-control", &path, d.join("control.log"));
    let vision = Proc::start("ravs-vision", &path, d.join("vision.log"));
    let camera = Proc::start("ravs-camera", &path, d.join("camera.log"));
    let file = d.join("run.mcap");
    let observer = Services::open("test-observer", &_cell).unwrap();
    let features = observer.feature_subscriber().unwrap();
    let mut skipped = 0;
    until("features", Duration::from_secs(60), || ipc::services::newest(&features, &mut skipped).unwrap());
    // Recording until told to stop (a fixed --seconds could end before a starved machine
    // got the command below sent).
    let recorder = Command::new(ravs_binary())
        .args(["record", "--config", path.to_str().unwrap(), "--out", file.to_str().unwrap()])
        .env("RAVS_LOG", "warn")
        .stdout(std::process::Stdio::piped())
        .stderr(std::process::Stdio::piped())
        .spawn()
        .unwrap();
    // An operator's command while recording, to be found in the file (the recorder creates
    // the file once it subscribed). Sent with `ravs cmd`, which exits with its sample as soon
    // as control answers: the recorder reads control's log of commands, not the queue, so a
    // starved recorder still finds it (it missed it twice in CI when it read the queue).
    until("the recorder's file", Duration::from_secs(30), || file.exists().then_some(()));
    let (code, out, err) = cmd(&path, &["enable"]);
    assert_eq!(code, 0, "ravs cmd enable: {out}{err}");
    // Then 150 more frames through vision (2.5 s at 60 Hz) before the stop, so that the file
    // holds a run.
    let from = until("features", Duration::from_secs(30), || {
        ipc::services::newest(&features, &mut skipped).unwrap().map(|f| f.frame_sequence)
    });
    until("150 more frames", Duration::from_secs(60), || {
        ipc::services::newest(&features, &mut skipped).unwrap().filter(|f| f.frame_sequence >= from + 150).map(|_| ())
    });
    let pid = rustix::process::Pid::from_raw(recorder.id() as i32).unwrap();
    rustix::process::kill_process(pid, rustix::process::Signal::TERM).unwrap();
    let o = recorder.wait_with_output().unwrap();
    assert!(o.status.success(), "{:?}", text(&o));
    assert!(camera.terminate().success());
    assert!(vision.terminate().success());
    assert!(control.terminate().success());
    let rec = record::Recording::open(&file).unwrap();
    assert!(
        rec.frames.len() >= 30 && rec.features.len() >= 30,
        "{} frames, {} feature sets",
        rec.frames.len(),
        rec.features.len()
    );
    assert!(rec.states >= 100, "{} states", rec.states);
    let enable: Vec<_> = rec.commands.iter().filter(|c| c["command"] == "enable").collect();
    assert!(
        enable.len() == 1 && enable[0]["accepted"] == true && enable[0]["reason"].is_string(),
        "one accepted enable, with control's answer: {:?}",
        rec.commands
    );
    foxglove_reads_the_same(&file, &rec);

    // Played back as the camera, as fast as vision takes the frames, over and over: the test's
    // observer takes only the newest feature set, and a busy machine makes it miss some in one
    // pass, so the passes go on until every recorded frame has been compared.
    let replay = scratch("replay");
    let source =
        format!("source = \"replay\"\nreplay = {{ file = \"{}\", pace = \"vision\", repeat = true }}", file.display());
    let (path, cell) = config(&replay, "replay", &[("source = \"synthetic\"", &source)]);
    let observer = Services::open("test-observer", &cell).unwrap();
    let features = observer.feature_subscriber().unwrap();
    let mut vision = Proc::start("ravs-vision", &path, replay.join("vision.log"));
    let mut camera = Proc::start("ravs-camera", &path, replay.join("camera.log"));
    // Replayed frame s is recorded frame s mod n: its features, where the recording holds them.
    let recorded: std::collections::HashMap<u64, &serde_json::Value> =
        rec.features.iter().map(|f| (f["frame_sequence"].as_u64().unwrap(), f)).collect();
    let both = rec.frames.iter().filter(|f| recorded.contains_key(&f.sequence)).count();
    let (mut compared, mut seen) = (std::collections::HashSet::new(), std::collections::HashSet::new());
    let mut skipped = 0;
    until("every recorded frame replayed and compared", Duration::from_secs(120), || {
        // A replay that cannot start (say, a file it cannot read) fails here with its reason.
        camera.assert_running();
        vision.assert_running();
        let f = ipc::services::newest(&features, &mut skipped).unwrap()?;
        if seen.insert(f.frame_sequence) {
            let k = f.frame_sequence as usize % rec.frames.len();
            if let Some(want) = rec.frames.get(k).and_then(|fr| recorded.get(&fr.sequence)) {
                let got = record::features_json(&f);
                for key in ["thresholds", "chains", "closed_chains", "edge_pixels"] {
                    assert_eq!(got[key], want[key], "replayed frame {k}: {key}");
                }
                // Positions are f32 in shared memory: compared as such (JSON's decimal text
                // of an f32 need not read back as the same f64).
                let f32s = |v: &serde_json::Value| -> Vec<f32> {
                    v.as_array()
                        .unwrap()
                        .iter()
                        .flat_map(|p| p.as_array().unwrap())
                        .map(|x| x.as_f64().unwrap() as f32)
                        .collect()
                };
                for key in ["corners", "edge_points"] {
                    assert_eq!(f32s(&got[key]), f32s(&want[key]), "replayed frame {k}: {key}");
                }
                compared.insert(k);
            }
        }
        (compared.len() == both).then_some(())
    });
    assert!(camera.terminate().success());
    assert!(vision.terminate().success());
    eprintln!(
        "all {both} frames recorded with their features compared, in {} replayed feature sets ({} frames)",
        seen.len(),
        rec.frames.len()
    );
}
