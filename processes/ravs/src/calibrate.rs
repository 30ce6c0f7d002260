//! `ravs calibrate`: camera intrinsics from chessboard images, the camera's pose on the flange,
//! and a renderer of views with known truth to try (and test) both.

use crate::load::image_files;
use crate::progress::bar;
use anyhow::{Context, Result, bail};
use calib::plane::View as PlaneView;
use calib::{
    Board, CalibrationOptions, CameraFile, HandEyeMethod, board_poses_in_board_plane, calibrate_in_board_plane,
    find_chessboard, hand_eye,
};
use clap::{Args, Subcommand, ValueEnum};
use nalgebra::{Isometry3, Point2, Point3, Vector3};
use std::path::{Path, PathBuf};
use std::process::ExitCode;

/// Calibration subcommands.
#[derive(Subcommand)]
pub enum CalibrateCommand {
    /// Intrinsics and distortion from chessboard views.
    Camera(CameraArgs),
    /// The camera's pose on the flange (eye in hand) from robot poses and chessboard views.
    HandEye(HandEyeArgs),
    /// Undistort images with a camera file (a precomputed remap).
    Undistort(UndistortArgs),
    /// Render chessboard views with known intrinsics, distortion and poses (and the robot
    /// poses of a camera on a flange), to try or test the two above.
    Render(RenderArgs),
}

/// The board, as `--board 9x6 --square 0.025`.
#[derive(Args, Clone)]
pub struct BoardArgs {
    /// Inner corners, COLSxROWS.
    #[arg(long, default_value = "9x6", value_parser = parse_board)]
    board: (usize, usize),
    /// Side of a square, m.
    #[arg(long, default_value_t = 0.025)]
    square: f64,
}

impl BoardArgs {
    fn board(&self) -> Result<Board> {
        Ok(Board::new(self.board.0, self.board.1, self.square)?)
    }
}

fn parse_board(s: &str) -> Result<(usize, usize), String> {
    let (c, r) = s.split_once(['x', 'X']).ok_or_else(|| format!("`{s}`: expected COLSxROWS, e.g. 9x6"))?;
    Ok((
        c.parse().map_err(|_| format!("`{c}` is not a whole number"))?,
        r.parse().map_err(|_| format!("`{r}` is not a whole number"))?,
    ))
}

/// Arguments of `ravs calibrate camera`.
#[derive(Args)]
pub struct CameraArgs {
    /// Directory of views (PNG or JPEG).
    #[arg(long)]
    images: PathBuf,
    #[command(flatten)]
    board: BoardArgs,
    /// The camera file to write (TOML; its `intrinsics` table is a cell's `camera.intrinsics`).
    #[arg(long)]
    out: PathBuf,
    /// Also write OpenCV's calibration YAML.
    #[arg(long)]
    opencv: Option<PathBuf>,
    /// Write each view with the corners the calibration used (green; re-found in the board plane
    /// unless `--plane-rounds 0`) and the reprojected ones (red).
    #[arg(long)]
    overlay: Option<PathBuf>,
    /// Estimate k3 too.
    #[arg(long)]
    k3: bool,
    /// Estimate skew too (pixel axes not at right angles).
    #[arg(long)]
    skew: bool,
    /// Do not estimate tangential distortion (p1, p2 stay 0).
    #[arg(long)]
    no_tangential: bool,
    /// Rounds of re-finding the corners in the board plane of the calibration so far (0: the
    /// detected corners only).
    #[arg(long, default_value_t = 2)]
    plane_rounds: usize,
    /// Print the result and timings as JSON instead of the table.
    #[arg(long)]
    json: bool,
}

/// Hand-eye methods.
#[derive(Clone, Copy, ValueEnum)]
pub enum Method {
    /// Tsai-Lenz.
    Tsai,
    /// Park-Martin.
    Park,
    /// Daniilidis (dual quaternions).
    Daniilidis,
}

/// Arguments of `ravs calibrate hand-eye`.
#[derive(Args)]
pub struct HandEyeArgs {
    /// Flange poses: CSV `image,x_m,y_m,z_m,rx_deg,ry_deg,rz_deg` (rotation as θu), one per view.
    #[arg(long)]
    poses: PathBuf,
    /// Directory of the views named in the poses file.
    #[arg(long)]
    images: PathBuf,
    /// The camera file from `ravs calibrate camera` (or an imported OpenCV YAML).
    #[arg(long)]
    camera: PathBuf,
    #[command(flatten)]
    board: BoardArgs,
    /// The solver.
    #[arg(long, value_enum, default_value = "tsai")]
    method: Method,
    /// Where to write the camera's pose on the flange (a cell's `robot.hand_eye`).
    #[arg(long)]
    out: PathBuf,
    /// Rounds of re-finding the corners in the board plane of the poses so far (0: the
    /// detected corners only).
    #[arg(long, default_value_t = 2)]
    plane_rounds: usize,
    /// Print the result as JSON.
    #[arg(long)]
    json: bool,
}

/// Arguments of `ravs calibrate undistort`.
#[derive(Args)]
pub struct UndistortArgs {
    /// The camera file (TOML or OpenCV YAML).
    #[arg(long)]
    camera: PathBuf,
    /// Directory of images of the camera's size.
    #[arg(long)]
    images: PathBuf,
    /// Output directory (PNG, same names).
    #[arg(long)]
    out: PathBuf,
}

/// Arguments of `ravs calibrate render`.
#[derive(Args)]
pub struct RenderArgs {
    /// Output directory.
    #[arg(long)]
    out: PathBuf,
    /// Image size WxH.
    #[arg(long, default_value = "640x480", value_parser = parse_board)]
    size: (usize, usize),
    /// Views.
    #[arg(long, default_value_t = 15)]
    views: usize,
    #[command(flatten)]
    board: BoardArgs,
    /// Sensor noise, grey levels.
    #[arg(long, default_value_t = 2.0)]
    noise: f64,
    /// Gaussian blur, px.
    #[arg(long, default_value_t = 0.8)]
    blur: f64,
    /// Seed.
    #[arg(long, default_value_t = 1)]
    seed: u64,
}

/// Runs a calibration subcommand.
pub fn run(c: CalibrateCommand) -> Result<ExitCode> {
    match c {
        CalibrateCommand::Camera(a) => camera(a),
        CalibrateCommand::HandEye(a) => hand_eye_cmd(a),
        CalibrateCommand::Render(a) => render(a),
        CalibrateCommand::Undistort(a) => undistort(a),
    }
}

/// One file's detection: its size, the corners or why it was skipped, and its grey pixels.
struct Detected {
    file: PathBuf,
    size: (usize, usize),
    corners: Result<Vec<Point2<f64>>, String>,
    grey: Option<image::GrayImage>,
}

impl Detected {
    /// The view as the board-plane refinement takes it, where the board was found.
    fn plane_view(&self) -> Option<PlaneView<'_>> {
        match (&self.corners, &self.grey) {
            (Ok(corners), Some(g)) => {
                Some(PlaneView { pixels: g.as_raw(), width: self.size.0, height: self.size.1, corners })
            }
            _ => None,
        }
    }
}

/// Detects the board in each file.
fn detect_all(files: &[PathBuf], board: &Board, detect_ms: &mut Vec<f64>) -> Vec<Detected> {
    let pb = bar(files.len(), "detecting");
    let out = files
        .iter()
        .map(|f| {
            pb.inc(1);
            match image::open(f) {
                Ok(img) => {
                    let g = img.to_luma8();
                    let (w, h) = (g.width() as usize, g.height() as usize);
                    let t = std::time::Instant::now();
                    let corners = find_chessboard(g.as_raw(), w, h, board).map_err(|e| e.to_string());
                    detect_ms.push(t.elapsed().as_secs_f64() * 1e3);
                    Detected { file: f.clone(), size: (w, h), corners, grey: Some(g) }
                }
                Err(e) => Detected {
                    file: f.clone(),
                    size: (0, 0),
                    corners: Err(format!("unreadable image: {e}")),
                    grey: None,
                },
            }
        })
        .collect();
    pb.finish_and_clear();
    out
}

fn name(p: &Path) -> String {
    p.file_name().map(|n| n.to_string_lossy().into_owned()).unwrap_or_default()
}

fn camera(a: CameraArgs) -> Result<ExitCode> {
    let board = a.board.board()?;
    let files = image_files(&a.images)?;
    let mut detect_ms = Vec::new();
    let found = detect_all(&files, &board, &mut detect_ms);
    let sizes: Vec<(usize, usize)> = found.iter().filter(|v| v.corners.is_ok()).map(|v| v.size).collect();
    if let Some(s) = sizes.iter().find(|s| **s != sizes[0]) {
        bail!(
            "views of different sizes ({}x{} and {}x{}): calibrate one camera mode at a time",
            sizes[0].0,
            sizes[0].1,
            s.0,
            s.1
        );
    }
    let used: Vec<&Detected> = found.iter().filter(|v| v.corners.is_ok()).collect();
    for d in &found {
        if let Err(why) = &d.corners {
            eprintln!("skipped {}: {why}", name(&d.file));
        }
    }
    if used.len() < 3 {
        bail!("{} usable views of {} (need at least 3; see the skipped ones above)", used.len(), found.len());
    }
    let options =
        CalibrationOptions { tangential: !a.no_tangential, k3: a.k3, skew: a.skew, ..CalibrationOptions::default() };
    let started = std::time::Instant::now();
    let plane_views: Vec<PlaneView<'_>> =
        used.iter().map(|d| d.plane_view().expect("a usable view was read")).collect();
    let (c, views) = calibrate_in_board_plane(&board, &plane_views, &options, a.plane_rounds)?;
    let calibrate_ms = started.elapsed().as_secs_f64() * 1e3;
    let (w, h) = used[0].size;
    let mut file = CameraFile::new(&c.camera, w, h);
    file.rms_px = Some(c.rms);
    file.views = Some(used.len());
    std::fs::write(&a.out, file.to_toml()).with_context(|| format!("writing {}", a.out.display()))?;
    if let Some(y) = &a.opencv {
        std::fs::write(y, file.to_opencv_yaml()).with_context(|| format!("writing {}", y.display()))?;
    }
    if a.json {
        detect_ms.sort_by(f64::total_cmp);
        let k = c.camera;
        println!(
            "{}",
            serde_json::to_string_pretty(&serde_json::json!({
                "views": used.len(), "skipped": found.len() - used.len(), "used": used.iter().map(|v| name(&v.file)).collect::<Vec<_>>(), "width": w, "height": h,
                "fx": k.fx, "fy": k.fy, "cx": k.cx, "cy": k.cy, "skew": k.skew, "k1": k.k1, "k2": k.k2, "p1": k.p1, "p2": k.p2, "k3": k.k3,
                "std_dev": {"fx": c.std_dev[0], "fy": c.std_dev[1], "cx": c.std_dev[2], "cy": c.std_dev[3], "skew": c.std_dev[9]},
                "rms_px": c.rms, "detect_ms_median": detect_ms[detect_ms.len() / 2], "calibrate_ms": calibrate_ms,
            }))?
        );
        return Ok(ExitCode::SUCCESS);
    }
    println!("{:<28} {:>8}", "view", "RMS px");
    for (i, v) in used.iter().enumerate() {
        println!(
            "{:<28} {:>8.3}{}",
            name(&v.file),
            c.view_rms[i],
            if c.outliers.contains(&i) { "  outlier" } else { "" }
        );
    }
    let k = c.camera;
    let s = c.std_dev;
    println!("\n{} views, RMS {:.3} px ({} LM iterations)", used.len(), c.rms, c.iterations);
    println!(
        "fx {:.3} ± {:.3}  fy {:.3} ± {:.3}  cx {:.3} ± {:.3}  cy {:.3} ± {:.3}",
        k.fx, s[0], k.fy, s[1], k.cx, s[2], k.cy, s[3]
    );
    if a.skew {
        println!("skew {:.4} ± {:.4}", k.skew, s[9]);
    }
    println!(
        "k1 {:.5} ± {:.5}  k2 {:.5} ± {:.5}  p1 {:.6} ± {:.6}  p2 {:.6} ± {:.6}  k3 {:.5} ± {:.5}",
        k.k1, s[4], k.k2, s[5], k.p1, s[6], k.p2, s[7], k.k3, s[8]
    );
    println!("wrote {}", a.out.display());
    if let Some(y) = &a.opencv {
        println!("wrote {}", y.display());
    }
    if let Some(dir) = &a.overlay {
        std::fs::create_dir_all(dir)?;
        let plane = board.corners();
        for (i, v) in used.iter().enumerate() {
            let mut img = image::open(&v.file)?.to_rgb8();
            let mut cross = |p: Point2<f64>, colour: [u8; 3]| {
                for d in -4i64..=4 {
                    for (x, y) in
                        [(p.x.round() as i64 + d, p.y.round() as i64), (p.x.round() as i64, p.y.round() as i64 + d)]
                    {
                        if x >= 0 && y >= 0 && (x as u32) < img.width() && (y as u32) < img.height() {
                            img.put_pixel(x as u32, y as u32, image::Rgb(colour));
                        }
                    }
                }
            };
            for (m, d) in plane.iter().zip(&views[i]) {
                cross(*d, [0, 220, 0]);
                if let Some(p) = k.project(&(c.poses[i] * Point3::new(m.x, m.y, 0.0))) {
                    cross(p, [230, 0, 0]);
                }
            }
            img.save(dir.join(name(&v.file)).with_extension("png"))?;
        }
        println!("wrote overlays into {}", dir.display());
    }
    Ok(ExitCode::SUCCESS)
}

fn load_camera(p: &Path) -> Result<CameraFile> {
    let text = std::fs::read_to_string(p).with_context(|| format!("{}: cannot read", p.display()))?;
    let origin = p.display().to_string();
    Ok(if text.trim_start().starts_with("%YAML") {
        CameraFile::from_opencv_yaml(&text, &origin)?
    } else {
        CameraFile::from_toml(&text, &origin)?
    })
}

fn pose_row(line: &str, file: &str, n: usize) -> Result<(String, Isometry3<f64>)> {
    let f: Vec<&str> = line.split(',').map(str::trim).collect();
    if f.len() != 7 {
        bail!("{file}:{n}: {} fields, expected 7 (image,x_m,y_m,z_m,rx_deg,ry_deg,rz_deg)", f.len());
    }
    let v: Vec<f64> = f[1..]
        .iter()
        .map(|x| x.parse::<f64>().map_err(|_| anyhow::anyhow!("{file}:{n}: `{x}` is not a number")))
        .collect::<Result<_>>()?;
    Ok((
        f[0].to_string(),
        Isometry3::new(Vector3::new(v[0], v[1], v[2]), Vector3::new(v[3], v[4], v[5]).map(f64::to_radians)),
    ))
}

fn hand_eye_cmd(a: HandEyeArgs) -> Result<ExitCode> {
    let board = a.board.board()?;
    let camera = load_camera(&a.camera)?.camera()?;
    let csv = std::fs::read_to_string(&a.poses).with_context(|| format!("{}: cannot read", a.poses.display()))?;
    let file = a.poses.display().to_string();
    let rows: Vec<(String, Isometry3<f64>)> = csv
        .lines()
        .enumerate()
        .filter(|(i, l)| !(l.trim().is_empty() || (*i == 0 && l.starts_with("image"))))
        .map(|(i, l)| pose_row(l, &file, i + 1))
        .collect::<Result<_>>()?;
    let files = image_files(&a.images)?;
    let mut detect_ms = Vec::new();
    if rows.len() != files.len() {
        bail!(
            "{} poses in {} for {} images in {}: one pose per view",
            rows.len(),
            file,
            files.len(),
            a.images.display()
        );
    }
    let found = detect_all(&files, &board, &mut detect_ms);
    let (mut flange, mut views) = (Vec::new(), Vec::new());
    for d in &found {
        let n = name(&d.file);
        let pose = rows
            .iter()
            .find(|(img, _)| *img == n)
            .map(|(_, p)| *p)
            .with_context(|| format!("{file}: no pose for image {n}"))?;
        match &d.corners {
            Ok(_) => {
                flange.push(pose);
                views.push(d.plane_view().expect("a usable view was read"));
            }
            Err(why) => eprintln!("skipped {n}: {why}"),
        }
    }
    let boards = board_poses_in_board_plane(&camera, &board, &views, a.plane_rounds)?;
    let method = match a.method {
        Method::Tsai => HandEyeMethod::Tsai,
        Method::Park => HandEyeMethod::Park,
        Method::Daniilidis => HandEyeMethod::Daniilidis,
    };
    let r = hand_eye(&flange, &boards, method)?;
    let t = r.transform.translation.vector;
    let u = r.transform.rotation.scaled_axis().map(f64::to_degrees);
    if a.json {
        println!(
            "{}",
            serde_json::to_string_pretty(&serde_json::json!({
                "method": method_name(a.method), "views": views.len(), "translation_m": [t.x, t.y, t.z], "theta_u_deg": [u.x, u.y, u.z],
                "rotation_residual_deg": r.rotation_residual_deg, "translation_residual_m": r.translation_residual_m,
            }))?
        );
    } else {
        println!(
            "{} views; camera on the flange: translation ({:.4}, {:.4}, {:.4}) m, θu ({:.3}, {:.3}, {:.3})°",
            views.len(),
            t.x,
            t.y,
            t.z,
            u.x,
            u.y,
            u.z
        );
        println!(
            "residuals over the motions: {:.3}° rotation, {:.2} mm translation (RMS)",
            r.rotation_residual_deg,
            r.translation_residual_m * 1e3
        );
    }
    let out = format!(
        "# The camera on the flange (fTc), for robot.hand_eye in a cell file; {} from {} views.\n# Residuals: {:.3} deg, {:.2} mm (RMS over the motions).\ntranslation_m = [{:?}, {:?}, {:?}]\ntheta_u_deg = [{:?}, {:?}, {:?}]\n",
        method_name(a.method),
        views.len(),
        r.rotation_residual_deg,
        r.translation_residual_m * 1e3,
        t.x,
        t.y,
        t.z,
        u.x,
        u.y,
        u.z
    );
    std::fs::write(&a.out, out).with_context(|| format!("writing {}", a.out.display()))?;
    if !a.json {
        println!("wrote {}", a.out.display());
    }
    Ok(ExitCode::SUCCESS)
}

fn render(a: RenderArgs) -> Result<ExitCode> {
    let board = a.board.board()?;
    let (w, h) = a.size;
    let f = 1.25 * w as f64;
    let truth = servo::PinholeCamera {
        fx: f,
        fy: f * 1.004,
        cx: w as f64 / 2.0 + 3.2,
        cy: h as f64 / 2.0 - 2.1,
        skew: 0.0,
        k1: -0.21,
        k2: 0.06,
        p1: 0.0008,
        p2: -0.0005,
        k3: 0.0,
    };
    let poses = calib::synthetic::sample_board_poses(&truth, &board, w as f64, h as f64, a.views, 30.0, a.seed);
    if poses.len() < a.views {
        bail!(
            "only {} of {} views keep the {}x{} board inside a {w}x{h} image",
            poses.len(),
            a.views,
            board.cols,
            board.rows
        );
    }
    std::fs::create_dir_all(&a.out)?;
    // A camera on a flange: its pose there, and the board fixed in the robot's base frame.
    let hand_eye = Isometry3::new(Vector3::new(0.03, -0.02, 0.1), Vector3::new(0.1, -0.2, 0.3));
    let board_in_base = Isometry3::new(Vector3::new(1.2, 0.1, 0.0), Vector3::new(3.1, 0.0, 0.2));
    let mut csv = String::from("image,x_m,y_m,z_m,rx_deg,ry_deg,rz_deg\n");
    let pb = bar(poses.len(), "rendering");
    for (i, pose) in poses.iter().enumerate() {
        let lighting = scene::Lighting {
            gradient: 0.3,
            noise_sigma: a.noise,
            seed: a.seed.wrapping_mul(1000) + i as u64,
            ..scene::Lighting::default()
        };
        let img = calib::synthetic::render_view(truth, w, h, &board, pose, lighting, a.blur)?;
        let file = format!("view_{:02}.png", i + 1);
        image::save_buffer(a.out.join(&file), &img, w as u32, h as u32, image::ExtendedColorType::L8)?;
        let flange = board_in_base * pose.inverse() * hand_eye.inverse();
        let (t, u) = (flange.translation.vector, flange.rotation.scaled_axis().map(f64::to_degrees));
        csv.push_str(&format!("{file},{:?},{:?},{:?},{:?},{:?},{:?}\n", t.x, t.y, t.z, u.x, u.y, u.z));
        pb.inc(1);
    }
    pb.finish_and_clear();
    let mut file = CameraFile::new(&truth, w, h);
    file.views = Some(poses.len());
    std::fs::write(a.out.join("truth.toml"), file.to_toml())?;
    let (t, u) = (hand_eye.translation.vector, hand_eye.rotation.scaled_axis().map(f64::to_degrees));
    std::fs::write(
        a.out.join("hand_eye_truth.toml"),
        format!("translation_m = [{:?}, {:?}, {:?}]\ntheta_u_deg = [{:?}, {:?}, {:?}]\n", t.x, t.y, t.z, u.x, u.y, u.z),
    )?;
    std::fs::write(a.out.join("poses.csv"), csv)?;
    println!("wrote {} views, truth.toml, hand_eye_truth.toml and poses.csv into {}", poses.len(), a.out.display());
    Ok(ExitCode::SUCCESS)
}

fn method_name(m: Method) -> &'static str {
    match m {
        Method::Tsai => "Tsai-Lenz",
        Method::Park => "Park-Martin",
        Method::Daniilidis => "Daniilidis",
    }
}

fn undistort(a: UndistortArgs) -> Result<ExitCode> {
    let file = load_camera(&a.camera)?;
    let camera = file.camera()?;
    let remap = calib::Remap::new(&camera, file.width, file.height);
    std::fs::create_dir_all(&a.out)?;
    let files = image_files(&a.images)?;
    let mut failed = 0;
    for f in &files {
        let img = match image::open(f) {
            Ok(i) => i.to_luma8(),
            Err(e) => {
                eprintln!("skipped {}: unreadable image: {e}", name(f));
                failed += 1;
                continue;
            }
        };
        if (img.width() as usize, img.height() as usize) != (file.width, file.height) {
            eprintln!(
                "skipped {}: {}x{}, the camera file is for {}x{}",
                name(f),
                img.width(),
                img.height(),
                file.width,
                file.height
            );
            failed += 1;
            continue;
        }
        let mut out = vec![0u8; file.width * file.height];
        remap.apply(img.as_raw(), &mut out, 0);
        image::save_buffer(
            a.out.join(name(f)).with_extension("png"),
            &out,
            file.width as u32,
            file.height as u32,
            image::ExtendedColorType::L8,
        )?;
    }
    println!("undistorted {} of {} images into {}", files.len() - failed, files.len(), a.out.display());
    Ok(if failed == 0 { ExitCode::SUCCESS } else { ExitCode::FAILURE })
}
