//! Profiles load; bad files are refused with the file, the key and the allowed range.

use kinematics::RobotChain;
use rt_config::{CameraSource, ConfigError, DEMO, KR16, load, parse};
use servo::{CameraModel, ServoSettings};
use vision::DetectorConfig;

#[test]
fn shipped_profiles_are_valid_and_complete() {
    for (text, name) in [(DEMO, "demo"), (KR16, "kr16")] {
        let c = parse(text, name).unwrap();
        assert_eq!(c.cell.name, name);
        assert_eq!(c.camera.source, CameraSource::Synthetic);
        assert_eq!(c.robot.joints.len(), 6);
        assert_eq!(c.services.frames, "ravs/frames");
        c.robot.chain().unwrap();
        c.vision.detector_params();
        c.camera.model().validate().unwrap();
        c.servo.gain().validate().unwrap();
    }
    assert_eq!(rt_config::demo().bus.interface, "ravs-bus0");
}

#[test]
fn kr16_profile_is_the_kinematics_kr16() {
    let c = parse(KR16, "kr16").unwrap();
    let chain = c.robot.chain().unwrap();
    let reference = kinematics::kr16::chain();
    for (a, b) in chain.links().iter().zip(reference.links()) {
        assert!(
            (a.a - b.a).abs() < 1e-12
                && (a.alpha - b.alpha).abs() < 1e-12
                && (a.d - b.d).abs() < 1e-12
                && (a.offset - b.offset).abs() < 1e-12,
            "{a:?} vs {b:?}"
        );
    }
    for (a, b) in chain.limits().iter().zip(reference.limits()) {
        for (x, y) in [(a.min, b.min), (a.max, b.max), (a.velocity, b.velocity), (a.acceleration, b.acceleration)] {
            assert!((x - y).abs() < 1e-12, "{a:?} vs {b:?}");
        }
    }
    // The camera sits 10 cm out along the flange's z axis.
    let q = kinematics::Joints::zeros();
    let d = chain.forward(&q).translation.vector - chain.flange(&q).translation.vector;
    assert!((d - nalgebra::Vector3::new(0.1, 0.0, 0.0)).norm() < 1e-12, "{d}");
}

#[test]
fn vision_section_maps_onto_the_detector() {
    let text = DEMO.replace(
        "corners = { max_corners = 64, quality = 0.05 }",
        "corners = { max_corners = 7, response = \"shi-tomasi\" }\ndetector_extra = 1",
    );
    // Unknown keys are refused...
    let e = parse(&text, "x.toml").unwrap_err().to_string();
    assert!(e.starts_with("x.toml: ") && e.contains("unknown field `detector_extra`"), "{e}");
    // ...and known ones reach the detector.
    let c = parse(&DEMO.replace("corners = { max_corners = 64, quality = 0.05 }", "corners = { max_corners = 7, response = \"shi-tomasi\" }\nmin_component = 12\ncolour = \"lab\"\nchroma = 1.5"), "x").unwrap();
    let p = c.vision.detector_params();
    assert_eq!(p.corners.max_corners, 7);
    assert_eq!(p.corners.response, vision::CornerResponse::ShiTomasi);
    assert_eq!(p.min_component, 12);
    assert_eq!(p.sigma, 1.5);
    assert_eq!(p.colour, vision::Colour::Lab { chroma: 1.5 });
    let c =
        parse(&DEMO.replace("detector = \"bfs-canny\"", "detector = \"bfs-canny\"\ncolour = \"rgb\""), "x").unwrap();
    assert_eq!(c.vision.detector_params().colour, vision::Colour::Rgb);
}

fn error(replace: &str, with: &str) -> String {
    assert!(DEMO.contains(replace), "profile lacks {replace:?}");
    parse(&DEMO.replace(replace, with), "cell.toml").unwrap_err().to_string()
}

#[test]
fn a_value_outside_a_closed_set_names_the_key_the_value_and_the_allowed_ones() {
    assert_eq!(error("law = \"ibvs\"", "law = \"pbvs\""), "cell.toml: `control.law` = \"pbvs\": expected hold or ibvs");
    assert_eq!(
        error("law = \"ibvs\"", "law = \"ibvs\"\nstart = \"servo\""),
        "cell.toml: `control.start` = \"servo\": expected disabled or hold"
    );
    assert_eq!(
        error("interaction = \"mean\"", "interaction = \"average\""),
        "cell.toml: `servo.interaction` = \"average\": expected one of current, desired, mean"
    );
    // Inside an inline table, the key names the table too.
    assert_eq!(
        error("corners = { max_corners = 64, quality = 0.05 }", "corners = { max_corners = 64, response = \"fast\" }"),
        "cell.toml: `vision.corners.response` = \"fast\": expected harris or shi-tomasi"
    );
    assert_eq!(
        error("device = \"auto\"", "device = \"tpu\""),
        "cell.toml: `vision.device` = \"tpu\": expected one of auto, gpu, cpu"
    );
}

#[test]
fn out_of_range_values_name_file_key_and_range() {
    assert_eq!(
        error("rate_hz = 60.0", "rate_hz = 0.0"),
        "cell.toml: `camera.rate_hz` = 0: expected frames per second in [0.1, 1000]"
    );
    assert_eq!(error("width = 640", "width = 9000"), "cell.toml: `camera.width` = 9000: expected 16..=4096 pixels");
    assert_eq!(
        error("detector = \"bfs-canny\"", "detector = \"sobel\""),
        format!("cell.toml: `vision.detector` = \"sobel\": expected one of {}", vision::Preset::names())
    );
    assert_eq!(
        error("detector = \"bfs-canny\"", "detector = \"bfs-canny\"\ncolour = \"hsv\""),
        "cell.toml: `vision.colour` = \"hsv\": expected one of grey, rgb, lab"
    );
    assert_eq!(
        error("detector = \"bfs-canny\"", "detector = \"bfs-canny\"\nchroma = -1.0"),
        "cell.toml: `vision.chroma` = -1: expected a weight in [0, 8]"
    );
    assert_eq!(
        error("min_deg = -155.0", "min_deg = 40.0"),
        "cell.toml: `robot.joints[1].max_deg` = 35: expected a number above min_deg (40)"
    );
    assert_eq!(
        error("home_deg = [0.0, -90.0", "home_deg = [0.0, -170.0"),
        "cell.toml: `robot.home_deg[1]` = -170: expected a position within joint 1's range [-155, 35]"
    );
    assert_eq!(
        error("slope_at_zero = 30.0", "slope_at_zero = -1.0"),
        "cell.toml: `servo.gain.slope_at_zero` = -1: expected a positive number"
    );
    assert_eq!(
        error("interaction = \"mean\"", "interaction = \"mean\"\npath = { kind = \"straight\", duration_s = 0.0 }"),
        "cell.toml: `servo.path.duration_s` = 0: expected a duration in (0, 600] s"
    );
    assert_eq!(
        error("interaction = \"mean\"", "interaction = \"mean\"\njoint_limit_avoidance = { gain = 3.0 }"),
        "cell.toml: `servo.joint_limit_avoidance.gain` = 3: expected a gain in (0, 1] (a stronger pull can carry the features out of view)"
    );
    assert_eq!(
        error("law = \"ibvs\"", "law = \"ibvs\"\nenable_input = \"enable\""),
        "cell.toml: `control.enable_input` = \"enable\": expected one of the chain's inputs: none is named in bus.slaves[].inputs"
    );
    let io = format!("{DEMO}\n[[bus.slaves]]\nrole = \"io\"\ninputs = {{ enable = 1 }}\noutputs = {{ brake = 2 }}\n");
    let drives: String = (1..=6).map(|j| format!("[[bus.slaves]]\njoint = {j}\n")).collect();
    let with_io = |control: &str| parse(&format!("{io}{drives}").replace("law = \"ibvs\"", control), "cell.toml");
    assert!(with_io("law = \"ibvs\"\nenable_input = \"enable\"\nbrake_release_output = \"brake\"").is_ok());
    assert_eq!(
        with_io("law = \"ibvs\"\nbrake_release_output = \"enable\"").unwrap_err().to_string(),
        "cell.toml: `control.brake_release_output` = \"enable\": expected one of the chain's outputs: \"brake\""
    );
    assert_eq!(
        error("interface = \"ravs-bus0\"", "interface = \"a-very-long-interface\""),
        "cell.toml: `bus.interface` = \"a-very-long-interface\": expected 1 to 15 characters of letters, digits, '-', '_', '/', '.'"
    );
    assert_eq!(error("cycle_us = 1000", "cycle_us = 50"), "cell.toml: `bus.cycle_us` = 50: expected 125..=10000 µs");
    assert_eq!(error("mode = \"csp\"", "mode = \"torque\""), "cell.toml: `bus.mode` = \"torque\": expected csp or csv");
    assert_eq!(
        error("drive = \"ethercat\"", "drive = \"canopen\""),
        "cell.toml: `bus.drive` = \"canopen\": expected simulated or ethercat"
    );
    assert_eq!(
        error("control = { cpus = [1], priority = 80 }", "control = { cpus = [1], priority = 120 }"),
        "cell.toml: `processes.control.priority` = 120: expected 0 (normal scheduling) or a SCHED_FIFO priority 1..=99"
    );
    assert_eq!(
        error("cy = 239.5 }", "cy = 239.5, skew = 900.0 }"),
        "cell.toml: `camera.intrinsics.skew` = 900: expected at most fx in size (pixel axes within 45° of square) in [-800, 800]"
    );
    assert_eq!(
        error("source = \"synthetic\"", "source = \"images\""),
        "cell.toml: `camera.images` = []: expected at least one image file or directory when source = \"images\""
    );
}

#[test]
fn structural_errors_name_the_problem() {
    let e = error("source = \"synthetic\"", "source = \"webcam\"");
    assert!(
        e.starts_with("cell.toml: ") && e.contains("webcam") && e.contains("synthetic") && e.contains("genicam"),
        "{e}"
    );
    let e = error("rate_hz = 60.0", "rate_hz = \"fast\"");
    assert!(e.contains("rate_hz") || e.contains("float"), "{e}");
    let e = error("[servo]\n", "[servo]\nspeed = 1\n");
    assert!(e.contains("unknown field `speed`"), "{e}");
    let six = DEMO.rfind("[[robot.joints]]").unwrap();
    let five = format!("{}{}", &DEMO[..six], &DEMO[DEMO[six..].find("\n[robot]").unwrap() + six..]);
    assert_eq!(
        parse(&five, "cell.toml").unwrap_err().to_string(),
        "cell.toml: `robot.joints` = 5 joints: expected exactly 6 [[robot.joints]] tables, base to flange"
    );
    let missing = std::path::Path::new("/nonexistent/ravs.toml");
    assert!(matches!(load(missing), Err(ConfigError::Io { ref file, .. }) if file == "/nonexistent/ravs.toml"));
}

/// The refusal of the demo cell with `extra` appended.
fn chain_error(extra: &str) -> String {
    rt_config::parse(&format!("{}\n{extra}", rt_config::DEMO), "cell.toml").unwrap_err().to_string()
}

#[test]
fn a_chain_is_refused_naming_the_slave_key() {
    let drives: String = (1..=6).map(|j| format!("[[bus.slaves]]\njoint = {j}\n")).collect();
    let e = chain_error(&format!("[[bus.slaves]]\nrole = \"coupler\"\ninputs = {{ enable = 1 }}\n{drives}"));
    assert!(e.contains("`bus.slaves[0].inputs.enable` = 1: expected no inputs: a coupler has no named I/O"), "{e}");
    let e = chain_error(&format!("[[bus.slaves]]\nrole = \"io\"\noutputs = {{ brake = 0 }}\n{drives}"));
    assert!(e.contains("`bus.slaves[0].outputs.brake` = 0: expected a channel 1..=64"), "{e}");
    let io = "[[bus.slaves]]\nrole = \"io\"\ninputs = { enable = 1 }\n[[bus.slaves]]\nrole = \"io\"\ninputs = { enable = 2 }\n";
    let e = chain_error(&format!("{io}{drives}"));
    assert!(e.contains("`bus.slaves[1].inputs.enable` = \"enable\": expected a signal name no other I/O"), "{e}");
    let e = chain_error(&format!("[[bus.slaves]]\njoint = 1\nmodel = \"nope\"\n{drives}"));
    assert!(e.contains("`bus.slaves[0].model` = \"nope\": expected one of bus.models: none is defined"), "{e}");
    let e = chain_error("[[bus.slaves]]\njoint = 1\n[[bus.slaves]]\njoint = 1\n");
    assert!(e.contains("`bus.slaves[1].joint` = 1: expected a joint no other drive moves (slave 1 moves it)"), "{e}");
    let e = chain_error(&format!(
        "[bus.models.m]\nvendor = 1\nproduct = 2\nrevision = 3\nstartup = [{{ object = \"0x6060\", type = \"i8\", value = 300 }}]\n{drives}"
    ));
    assert!(e.contains("`bus.models.m.startup[0].value` = 300: expected a value of type i8"), "{e}");
    let e = chain_error("[bus.models.m]\nvendor = 1\nproduct = 2\nrevision = 3\nrx = [\"6040\"]\n");
    assert!(e.contains("\"6040\": expected an object \"0xINDEX\" or \"0xINDEX:SUB/BITS\""), "{e}");
}

#[test]
fn a_real_camera_is_refused_naming_its_key() {
    let cam = |source: &str, table: &str| {
        let text = DEMO.replace("source = \"synthetic\"", &format!("source = \"{source}\"")) + table;
        parse(&text, "cell.toml").map(|_| ()).map_err(|e| e.to_string())
    };
    assert_eq!(
        cam("genicam", "").unwrap_err(),
        "cell.toml: `camera.genicam` = missing: expected a [camera.genicam] table with the camera's id when source = \"genicam\""
    );
    assert_eq!(
        cam("v4l2", "").unwrap_err(),
        "cell.toml: `camera.v4l2` = missing: expected a [camera.v4l2] table when source = \"v4l2\""
    );
    assert!(cam("genicam", "\n[camera.genicam]\nid = \"cam\"\nexposure_us = \"auto\"\ngain_db = 3.5\n").is_ok());
    assert!(cam("v4l2", "\n[camera.v4l2]\ndevice = \"/dev/video2\"\npixel_format = \"MJPG\"\n").is_ok());
    let refused = [
        ("exposure_us = 0", "`camera.genicam.exposure_us` = 0"),
        ("exposure_us = \"manual\"", "\"auto\" or a number"),
        ("pixel_format = \"Mono14\"", "`camera.genicam.pixel_format` = \"Mono14\": expected one of Mono8, Mono10"),
        ("trigger = \"line4\"", "`camera.genicam.trigger` = \"line4\""),
        ("binning = [1, 32]", "`camera.genicam.binning[1]` = 32: expected 1..=16"),
        ("packet_size = 100", "`camera.genicam.packet_size` = 100: expected 576..=16384"),
        ("buffers = 1", "`camera.genicam.buffers` = 1: expected 2..=256"),
    ];
    for (line, want) in refused {
        let e = cam("genicam", &format!("\n[camera.genicam]\nid = \"cam\"\n{line}\n")).unwrap_err();
        assert!(e.contains(want), "{line}: {e}");
    }
    let e = cam("v4l2", "\n[camera.v4l2]\npixel_format = \"H264\"\n").unwrap_err();
    assert!(e.contains("`camera.v4l2.pixel_format` = \"H264\": expected one of YUYV, MJPG, GREY"), "{e}");
}
