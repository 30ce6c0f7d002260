//! `ravs edges`, `ravs eval bsds` and `ravs bench vision` as a user runs them.

use ravs_tests::{ravs, scratch, shared, text};

fn val_image() -> std::path::PathBuf {
    shared().join("bsds500/val/images/3096.jpg")
}

#[test]
fn edges_writes_binary_map_corners_and_overlay_of_the_input_size() {
    let d = scratch("edges");
    let (out, csv, ov) = (d.join("e.png"), d.join("c.csv"), d.join("o.png"));
    let o = ravs(&[
        "edges",
        val_image().to_str().unwrap(),
        "--out",
        out.to_str().unwrap(),
        "--corners",
        csv.to_str().unwrap(),
        "--overlay",
        ov.to_str().unwrap(),
    ]);
    assert!(o.status.success(), "{:?}", text(&o));
    let src = image::open(val_image()).unwrap();
    let e = image::open(&out).unwrap().to_luma8();
    assert_eq!((e.width(), e.height()), (src.width(), src.height()));
    assert!(e.as_raw().iter().all(|&v| v == 0 || v == 255));
    let edges = e.as_raw().iter().filter(|&&v| v == 255).count();
    assert!(edges > 500 && edges < e.as_raw().len() / 5, "{edges} edge pixels");
    let corners = std::fs::read_to_string(&csv).unwrap();
    let mut lines = corners.lines();
    assert_eq!(lines.next(), Some("x,y,response"));
    let rows: Vec<Vec<f64>> = lines.map(|l| l.split(',').map(|v| v.parse().unwrap()).collect()).collect();
    assert!(rows.len() > 10);
    assert!(rows.iter().all(|r| r.len() == 3
        && r[0] >= 0.0
        && r[0] < src.width() as f64
        && r[1] >= 0.0
        && r[1] < src.height() as f64));
    assert!(rows.windows(2).all(|w| w[0][2] >= w[1][2]), "strongest first");
    assert_eq!(image::open(&ov).unwrap().width(), src.width());
}

#[test]
fn a_run_that_looks_for_a_gpu_prints_nothing_when_all_goes_well() {
    // Mesa's device-selection layer had libwayland print "error: XDG_RUNTIME_DIR is invalid or
    // not set" twice on every run without that variable (systemd services, ssh sessions).
    let d = scratch("quiet");
    let o = std::process::Command::new(ravs_tests::ravs_binary())
        .args(["edges", val_image().to_str().unwrap(), "--out", d.join("e.png").to_str().unwrap(), "--device", "auto"])
        .env("RAVS_LOG", "warn")
        .env_remove("XDG_RUNTIME_DIR")
        .env_remove("NODEVICE_SELECT")
        .output()
        .unwrap();
    assert!(o.status.success(), "{:?}", text(&o));
    assert_eq!(text(&o).1, "", "stderr of a run without errors");
}

#[test]
fn every_detector_runs_and_they_differ() {
    let d = scratch("detectors");
    let mut maps = Vec::new();
    // A textured photograph: on a smooth one two threshold rules can happen to agree (there
    // BFS-Canny and FT's fixed 20/50 mark the same pixels).
    let textured = shared().join("bsds500/val/images/101085.jpg");
    for det in ["bfs-canny", "bfs-canny-linear", "bfs-canny-grey", "ft", "at", "kirsch"] {
        let out = d.join(format!("{det}.png"));
        let o = ravs(&[
            "edges",
            textured.to_str().unwrap(),
            "--out",
            out.to_str().unwrap(),
            "--detector",
            det,
            "--threads",
            "1",
        ]);
        assert!(o.status.success(), "{det}: {:?}", text(&o));
        maps.push(image::open(&out).unwrap().to_luma8().into_raw());
    }
    for i in 0..maps.len() {
        for j in i + 1..maps.len() {
            assert_ne!(maps[i], maps[j], "detectors {i} and {j} gave the same map");
        }
    }
}

#[test]
fn directory_run_reports_bad_files_and_processes_the_rest() {
    let d = scratch("dir");
    let input = d.join("in");
    std::fs::create_dir_all(&input).unwrap();
    std::fs::copy(val_image(), input.join("good.jpg")).unwrap();
    std::fs::write(input.join("broken.png"), b"\x89PNG\r\n\x1a\nnot really").unwrap();
    let tiny = image::GrayImage::new(8, 8);
    tiny.save(input.join("tiny.png")).unwrap();
    let out = d.join("out");
    let o = ravs(&["edges", input.to_str().unwrap(), "--out", out.to_str().unwrap()]);
    let (stdout, stderr) = text(&o);
    assert!(!o.status.success());
    assert!(out.join("good.png").exists());
    assert!(stderr.contains("broken.png: not a readable image"), "{stderr}");
    assert!(stderr.contains("tiny.png: image is 8x8, each side must be 16..=8192 pixels"), "{stderr}");
    assert!(stdout.contains("1 of 3 images processed"), "{stdout}");
}

#[test]
fn colour_options_change_the_map_and_a_bad_chroma_is_refused() {
    let (d, img) = (scratch("colour"), val_image());
    let mut maps = Vec::new();
    for opts in [&[][..], &["--colour", "rgb"], &["--colour", "grey"], &["--chroma", "1"]] {
        let out = d.join(format!("{}.png", maps.len()));
        let mut args = vec!["edges", img.to_str().unwrap(), "--out", out.to_str().unwrap(), "--threads", "1"];
        args.extend(opts);
        let o = ravs(&args);
        assert!(o.status.success(), "{opts:?}: {:?}", text(&o));
        maps.push(image::open(&out).unwrap().to_luma8().into_raw());
    }
    for i in 0..maps.len() {
        for j in i + 1..maps.len() {
            assert_ne!(maps[i], maps[j], "colour options {i} and {j} gave the same map");
        }
    }
    let o = ravs(&["edges", img.to_str().unwrap(), "--out", d.join("x.png").to_str().unwrap(), "--chroma", "9"]);
    assert!(!o.status.success());
    assert!(text(&o).1.contains("parameter `chroma` = 9 is invalid: expected 0 to 8"), "{:?}", text(&o));
}

#[test]
fn missing_input_and_empty_directory_are_clear_errors() {
    let d = scratch("missing");
    let o = ravs(&["edges", d.join("nope.png").to_str().unwrap(), "--out", d.join("x.png").to_str().unwrap()]);
    assert!(!o.status.success());
    assert!(text(&o).1.contains("nope.png: no such file or directory"), "{:?}", text(&o));
    let o = ravs(&["edges", d.to_str().unwrap(), "--out", d.join("o").to_str().unwrap()]);
    assert!(!o.status.success());
    assert!(text(&o).1.contains("no image files"), "{:?}", text(&o));
}

#[test]
fn eval_of_given_maps_reproduces_the_official_test_case() {
    let c = shared().join("bsds500/conformance");
    let d = scratch("evalpred");
    let json = d.join("r.json");
    let o = ravs(&[
        "eval",
        "bsds",
        "--pred",
        c.join("png").to_str().unwrap(),
        "--gt",
        c.join("groundTruth").to_str().unwrap(),
        "--nthresh",
        "5",
        "--out",
        json.to_str().unwrap(),
    ]);
    let (stdout, stderr) = text(&o);
    assert!(o.status.success(), "{stderr}");
    assert!(stdout.contains("ODS") && stdout.contains("OIS") && stdout.contains("AP"), "{stdout}");
    let r: serde_json::Value = serde_json::from_str(&std::fs::read_to_string(&json).unwrap()).unwrap();
    let expected: Vec<f64> = std::fs::read_to_string(c.join("expected/eval_bdry.txt"))
        .unwrap()
        .split_whitespace()
        .map(|v| v.parse().unwrap())
        .collect();
    let s = &r["summary"];
    let got = [&s["ods"]["f"], &s["ois"]["f"], &s["ap"]].map(|v| v.as_f64().unwrap());
    for (g, e) in got.iter().zip([expected[3], expected[6], expected[7]]) {
        assert!((g - e).abs() <= 0.005, "{g} vs {e}");
    }
    assert_eq!(r["images"].as_array().unwrap().len(), 5);
}

#[test]
fn eval_of_a_detector_on_images_writes_per_image_csv() {
    let c = shared().join("bsds500/conformance");
    let d = scratch("evaldet");
    // The default and the paper's two other baselines.
    for detector in ["bfs-canny", "edps", "iboa-canny"] {
        let csv = d.join(format!("{detector}.csv"));
        let o = ravs(&[
            "eval",
            "bsds",
            "--images",
            c.join("images").to_str().unwrap(),
            "--gt",
            c.join("groundTruth").to_str().unwrap(),
            "--detector",
            detector,
            "--out",
            csv.to_str().unwrap(),
        ]);
        assert!(o.status.success(), "{detector}: {:?}", text(&o));
        let body = std::fs::read_to_string(&csv).unwrap();
        let lines: Vec<&str> = body.lines().collect();
        assert_eq!(lines[0], "image,best_threshold,recall,precision,f,ep,nfcd,ecd");
        assert_eq!(lines.len(), 6);
        for l in &lines[1..] {
            let f: Vec<&str> = l.split(',').collect();
            let fm: f64 = f[4].parse().unwrap();
            assert!(fm > 0.2 && fm < 1.0, "{detector}: {l}");
            let (ep, nfcd, ecd): (usize, usize, usize) =
                (f[5].parse().unwrap(), f[6].parse().unwrap(), f[7].parse().unwrap());
            assert!(ep > 0 && ecd <= nfcd && nfcd <= ep, "{detector}: {l}");
        }
    }
}

#[test]
fn eval_paper_prints_every_detector_of_the_paper_and_serial_against_parallel() {
    let c = shared().join("bsds500/conformance");
    let d = scratch("evalpaper");
    let json = d.join("paper.json");
    let o = ravs(&[
        "eval",
        "paper",
        "--images",
        c.join("images").to_str().unwrap(),
        "--gt",
        c.join("groundTruth").to_str().unwrap(),
        "--size",
        "256x256",
        "--size",
        "320x240",
        "--frames",
        "2",
        "--rounds",
        "1",
        "--json",
        json.to_str().unwrap(),
    ]);
    let (stdout, stderr) = text(&o);
    assert!(o.status.success(), "{stdout}{stderr}");
    let r: serde_json::Value = serde_json::from_str(&std::fs::read_to_string(&json).unwrap()).unwrap();
    assert_eq!(r["images"], 5);
    let names: Vec<&str> = r["detectors"].as_array().unwrap().iter().map(|d| d["name"].as_str().unwrap()).collect();
    assert_eq!(names, ["BFS-Canny-IED", "IBOA-Canny", "KCHLDT", "EDPS", "FT", "AT"]);
    for det in r["detectors"].as_array().unwrap() {
        let v = |k: &str| det[k].as_f64().unwrap_or_else(|| panic!("{k} of {det}"));
        assert!(v("ods") > 0.4 && v("ods") < 1.0 && v("ois") >= v("ods") - 1e-9, "{det}");
        assert!(v("ep") > v("nfcd") && v("nfcd") >= v("ecd") && v("ecd") > 0.0, "{det}");
        assert!((v("ecd_per_ep") - v("ecd") / v("ep")).abs() < 1e-9, "{det}");
        assert!(v("ms_per_image") > 0.0, "{det}");
        assert!(stdout.contains(det["name"].as_str().unwrap()), "{stdout}");
    }
    assert_eq!(r["detectors"][0]["paper_ms"], 30.28);
    let sizes = r["sizes"].as_array().unwrap();
    assert_eq!(sizes.iter().map(|s| s["size"].as_str().unwrap()).collect::<Vec<_>>(), ["256x256", "320x240"]);
    for s in sizes {
        let stages = s["stages"].as_array().unwrap();
        let names: Vec<&str> = stages.iter().map(|t| t[0].as_str().unwrap()).collect();
        assert_eq!(names.last(), Some(&"total"), "{s}");
        assert!(names.contains(&"hysteresis") && s["edge_pixels"].as_u64().unwrap() > 100, "{s}");
        assert!(stages.iter().all(|t| t[1].as_f64().unwrap() >= 0.0 && t[2].as_f64().unwrap() >= 0.0), "{s}");
    }
    assert!(stdout.contains("serial (1 thread) against parallel"), "{stdout}");
}

#[test]
fn eval_names_a_bad_ground_truth_file_and_goes_on() {
    let c = shared().join("bsds500/conformance");
    let d = scratch("evalbad");
    let gt = d.join("gt");
    std::fs::create_dir_all(&gt).unwrap();
    for id in ["2018", "3063", "5096", "6046"] {
        std::fs::copy(c.join(format!("groundTruth/{id}.mat")), gt.join(format!("{id}.mat"))).unwrap();
    }
    std::fs::write(gt.join("8068.mat"), b"MATLAB 5.0 MAT-file, but truncated").unwrap();
    let o = ravs(&[
        "eval",
        "bsds",
        "--pred",
        c.join("png").to_str().unwrap(),
        "--gt",
        gt.to_str().unwrap(),
        "--nthresh",
        "5",
    ]);
    let (stdout, stderr) = text(&o);
    assert!(!o.status.success());
    assert!(stderr.contains("8068.mat: not a MATLAB 5 .mat file"), "{stderr}");
    assert!(stdout.contains("(4 images)"), "{stdout}");
}

#[test]
fn bench_vision_json_has_the_documented_shape() {
    let o =
        ravs(&["bench", "vision", "--size", "64x48", "--size", "100x80", "--frames", "3", "--threads", "1", "--json"]);
    assert!(o.status.success(), "{:?}", text(&o));
    let v: serde_json::Value = serde_json::from_slice(&o.stdout).unwrap();
    let list = v.as_array().unwrap();
    assert_eq!(list.len(), 2);
    assert_eq!(list[0]["size"], "64x48");
    assert_eq!(list[0]["threads"], 1);
    for stage in ["gaussian", "gradient", "nms", "thresholds", "hysteresis", "chains", "corners"] {
        let s = &list[1]["stages"][stage];
        assert!(
            s["median_ms"].as_f64().unwrap() >= 0.0
                && s["p99_ms"].as_f64().unwrap() >= s["median_ms"].as_f64().unwrap(),
            "{stage}"
        );
    }
    assert!(list[1]["total"]["median_ms"].as_f64().unwrap() > 0.0);
    // Which kernels ran, chosen at run time, and how detailed the frame was.
    assert!(["avx-512", "avx2", "portable"].contains(&list[1]["simd"].as_str().unwrap()), "{}", list[1]);
    assert!(list[1]["edge_pixels"].as_u64().unwrap() > 0, "{}", list[1]);
    assert!(list[1]["corners"].as_u64().unwrap() > 0, "{}", list[1]);
    // The edges alone, for a comparison with an edge detector: the same edges, no corners.
    let o = ravs(&["bench", "vision", "--size", "100x80", "--frames", "3", "--threads", "1", "--json", "--no-corners"]);
    assert!(o.status.success(), "{:?}", text(&o));
    let edges_only: serde_json::Value = serde_json::from_slice(&o.stdout).unwrap();
    assert_eq!(edges_only[0]["corners"], 0, "{}", edges_only[0]);
    assert_eq!(edges_only[0]["edge_pixels"], list[1]["edge_pixels"]);
    let bad = ravs(&["bench", "vision", "--size", "64by48"]);
    assert!(!bad.status.success());
    assert!(text(&bad).1.contains("expected WxH"), "{:?}", text(&bad));
}

#[test]
fn a_report_into_a_reader_that_has_gone_ends_quietly() {
    use std::os::unix::process::ExitStatusExt;
    // The pipe's reader is closed before ravs starts, as `| head -1` closes it after a line:
    // every write fails, with no race on when.
    let (reader, writer) = std::io::pipe().unwrap();
    drop(reader);
    let o = std::process::Command::new(ravs_tests::ravs_binary())
        .args(["bench", "vision", "--size", "64x48", "--frames", "2", "--threads", "1", "--json"])
        .env("RAVS_LOG", "warn")
        .stdout(writer)
        .stderr(std::process::Stdio::piped())
        .output()
        .unwrap();
    assert_eq!(o.status.signal(), Some(rustix::process::Signal::PIPE.as_raw()), "{:?}", o.status);
    assert_eq!(String::from_utf8_lossy(&o.stderr), "", "no panic, no backtrace");
}

#[test]
fn the_opencv_baseline_blurs_with_the_detectors_sigma() {
    // It blurred with σ 2 against ravs's 3 for a while unnoticed: the comparison must do the
    // same smoothing on both sides.
    let bench =
        |name: &str| std::fs::read_to_string(format!("{}/../bench/{name}", env!("CARGO_MANIFEST_DIR"))).unwrap();
    let rounds = bench("vision-rounds.sh");
    let line = rounds.lines().find_map(|l| l.strip_prefix("sigma=")).expect("a sigma= line in bench/vision-rounds.sh");
    let sigma: f32 = line.trim().parse().unwrap();
    assert_eq!(sigma, vision::DetectorParams::default().sigma);
    let runs: Vec<&str> = rounds.lines().filter(|l| l.contains("opencv_baseline.py")).collect();
    assert!(!runs.is_empty() && runs.iter().all(|l| l.contains("--sigma \"$sigma\"")), "{runs:?}");
    // Both scripts measure through it, never around it.
    for name in ["vision.sh", "vision-native.sh"] {
        let script = bench(name);
        assert!(script.lines().any(|l| l == ". bench/vision-rounds.sh"), "bench/{name} sources bench/vision-rounds.sh");
        assert!(!script.contains("opencv_baseline.py"), "bench/{name} runs the baseline itself");
    }
}

#[test]
fn config_check_accepts_profiles_and_names_the_bad_key() {
    let o = ravs(&["config", "check"]);
    let (stdout, stderr) = text(&o);
    assert!(o.status.success(), "{stderr}");
    assert!(stdout.contains("built-in demo profile: valid") && stdout.contains("640x480"), "{stdout}");
    let d = scratch("config");
    let shown = ravs(&["config", "show", "kr16"]);
    assert!(shown.status.success());
    let good = d.join("kr16.toml");
    std::fs::write(&good, &shown.stdout).unwrap();
    let o = ravs(&["config", "check", good.to_str().unwrap()]);
    assert!(o.status.success() && text(&o).0.contains("4096x2160"), "{:?}", text(&o));
    let bad = d.join("bad.toml");
    std::fs::write(&bad, String::from_utf8_lossy(&shown.stdout).replace("cycle_us = 1000", "cycle_us = 5")).unwrap();
    let o = ravs(&["config", "check", bad.to_str().unwrap()]);
    assert!(!o.status.success());
    assert!(text(&o).1.contains("bad.toml: `bus.cycle_us` = 5: expected 125..=10000 µs"), "{:?}", text(&o));
    let o = ravs(&["config", "show", "ur5"]);
    assert!(!o.status.success() && text(&o).1.contains("no profile `ur5`"));
    // The bus chain is checked too: an object ravs does not know needs its length, a model
    // that names a missing ESI file is refused naming it.
    let demo = rt_config::DEMO;
    let mut chain = String::new();
    for j in 1..=6 {
        chain += &format!("[[bus.slaves]]\njoint = {j}\nmodel = \"x\"\n");
    }
    let unknown = d.join("unknown.toml");
    let model = "[bus.models.x]\nvendor = 1\nproduct = 2\nrevision = 3\ntx = [\"0x6041\", \"0x6064\", \"0x2001\"]\n";
    std::fs::write(&unknown, format!("{demo}\n{model}{chain}")).unwrap();
    let o = ravs(&["config", "check", unknown.to_str().unwrap()]);
    let err = text(&o).1;
    assert!(
        !o.status.success() && err.contains("bus.models.x.tx[2]: object 0x2001 is not a CiA 402 object ravs knows"),
        "{err}"
    );
    let esi = d.join("esi.toml");
    std::fs::write(&esi, format!("{demo}\n[bus.models.x]\nesi = \"missing.xml\"\nesi_device = \"D\"\n{chain}"))
        .unwrap();
    let o = ravs(&["config", "check", esi.to_str().unwrap()]);
    let err = text(&o).1;
    assert!(!o.status.success() && err.contains("bus.models.x.esi:") && err.contains("missing.xml"), "{err}");
}

#[test]
fn edges_device_gpu_matches_cpu_and_auto_falls_back_when_no_adapter_opens() {
    let d = ravs_tests::scratch("edges-device");
    let img = val_image();
    let run = |device: &str, backend: Option<&str>, out: &str| {
        let mut c = std::process::Command::new(ravs_tests::ravs_binary());
        c.args([
            "edges",
            img.to_str().unwrap(),
            "--colour",
            "grey",
            "--device",
            device,
            "--out",
            d.join(out).to_str().unwrap(),
            "--corners",
            d.join(format!("{out}.csv")).to_str().unwrap(),
        ]);
        c.env("RAVS_LOG", "info");
        if let Some(b) = backend {
            c.env("WGPU_BACKEND", b);
        }
        c.output().unwrap()
    };
    let read = |name: &str| std::fs::read(d.join(name)).unwrap();
    assert!(run("cpu", None, "cpu.png").status.success());
    let o = run("gpu", None, "gpu.png");
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    assert_eq!(read("gpu.png"), read("cpu.png"), "GPU edge map equals the CPU's");
    assert_eq!(read("gpu.png.csv"), read("cpu.png.csv"), "GPU corners equal the CPU's");
    // Metal on Linux: no adapter at all.
    let o = run("gpu", Some("metal"), "none.png");
    assert!(!o.status.success());
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(err.contains("no GPU adapter"), "{err}");
    let o = run("auto", Some("metal"), "auto.png");
    let log = String::from_utf8_lossy(&o.stderr);
    assert!(o.status.success(), "{log}");
    assert!(log.contains("vision runs on the CPU"), "one line says why: {log}");
    assert_eq!(read("auto.png"), read("cpu.png"));
}
